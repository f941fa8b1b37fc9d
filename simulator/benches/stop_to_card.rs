//! Stop → first card (issue "firmware"): after a 10, 30 or 60 s synthetic
//! recording at 30 fps, 320×240, with the classical detector's candidates
//! stored per frame (set-up, not timed), the time of everything the board
//! does between the stop press and the first card ready for the panel:
//! the whole-clip stages (`summarize`: segmentation, association, physio),
//! the depiction of every card, and the first card laid out and dithered
//! for the e-ink panel (before its refresh). Run by hand, on one core:
//! `taskset -c 1 cargo bench -p kinogram-sim --bench stop_to_card`, next to
//! `bench/flow_vs_opencv.sh` for the yardstick.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use kinogram::pipeline::depict::{depict, DepictInput, DepictParams};
use kinogram::pipeline::segment::SegmentParams;
use kinogram::recorder::Recorder;
use kinogram::render::{dither, layout::layout, Profile, Sheet};
use kinogram::summarize::summarize;
use kinogram_hal::{Fps, FrameBuf, FrameSource};
use kinogram_sim::run::{sim_board, DetectorChoice};
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};

/// A recorder that has seen about `seconds` of exercise at 30 fps.
fn recorded(seconds: u32) -> Recorder {
    let board = sim_board();
    let mut scene = SyntheticScene::new(&SynthOptions {
        exercises: parse_exercises("arm-raise,squat,jumping-jack,bicep-curl,knee-raise,side-bend")
            .expect("exercises"),
        reps: 4,
        fps: Fps { num: 30, den: 1 },
        ..SynthOptions::default()
    })
    .expect("scene");
    let fmt = scene.format();
    let detector = DetectorChoice::Classical.build(&board, fmt);
    let mut rec =
        Recorder::with_stages(&board, fmt, &SegmentParams::default(), detector).expect("budget");
    let mut buf = FrameBuf::new(fmt);
    let frames = u64::from(seconds) * 30;
    while let Some(info) = scene.read_frame(&mut buf).expect("frame") {
        if info.index >= frames || rec.push(&buf, info).is_err() {
            break;
        }
    }
    rec
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("stop_to_first_card");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    for seconds in [10, 30, 60] {
        let rec = recorded(seconds);
        g.bench_function(format!("{seconds}s"), |b| {
            b.iter(|| {
                let s = summarize(&rec);
                let segments = s.segments.clone().unwrap_or_default();
                let input = DepictInput {
                    frames: rec.frames(),
                    working: rec.working_size(),
                    fps_milli: rec.input().fps.millis(),
                    segments: &segments,
                    tracks: s.parts.as_deref().unwrap_or(&[]),
                    points: None,
                    motion: Some(rec.store()),
                    thumbs: Some(rec.thumbs()),
                    time: None,
                    curve: s.segmentation_curve.as_deref(),
                };
                let cards = depict(&input, &DepictParams::default());
                let scene = layout(
                    Sheet::Card(&cards[0]),
                    &Profile::eink(800, 600),
                    Some(rec.thumbs()),
                );
                black_box(dither::eink_frame(&scene, Some(rec.thumbs()), false).expect("frame"))
            });
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
