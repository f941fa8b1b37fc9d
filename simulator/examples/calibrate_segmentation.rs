//! Calibrates the census alignment of the streamline segmentation (§2.1) on
//! synthetic clips, as the module doc of `pipeline::segment` describes:
//! records every exercise once (default options and `--noise 4 --shake 2`),
//! then scores each `(onset_shift, offset_shift)` by the mean boundary F1 at
//! 0.1 s. Run: `cargo run --release -p kinogram-sim --example calibrate_segmentation`.

use kinogram::pipeline::segment::{
    find_boundaries, segments_from_boundaries, CurveParams, PeakParams, SegmentParams,
};
use kinogram::recorder::Recorder;
use kinogram::report::{InputInfo, MemoryJson, Report};
use kinogram::summarize::Summary;
use kinogram_hal::{FrameBuf, FrameSource};
use kinogram_sim::eval::evaluate;
use kinogram_sim::run::sim_board;
use kinogram_sim::synth::{Exercise, SynthOptions, SyntheticScene};
use kinogram_sim::truth::Truth;

fn record(opts: &SynthOptions, sp: &SegmentParams) -> anyhow::Result<(Recorder, Truth)> {
    let mut scene = SyntheticScene::new(opts)?;
    let truth = scene.truth().clone();
    let fmt = scene.format();
    let mut rec = Recorder::with_params(&sim_board(), fmt, sp)?;
    let mut buf = FrameBuf::new(fmt);
    while let Some(info) = scene.read_frame(&mut buf)? {
        rec.push(&buf, info)?;
    }
    Ok((rec, truth))
}

fn f1(rec: &Recorder, truth: &Truth, cp: &CurveParams) -> anyhow::Result<f64> {
    let frames = rec.records().len();
    let (mut curve, mut scratch, mut b) = (Vec::new(), Vec::new(), Vec::new());
    rec.streamlines()
        .curve(frames, cp, &mut curve, &mut scratch);
    find_boundaries(
        &curve,
        &PeakParams::for_fps(rec.input().fps.millis()),
        &mut scratch,
        &mut b,
    );
    let summary = Summary {
        frames,
        segments: Some(segments_from_boundaries(&b, frames)),
        segmentation_curve: None,
    };
    let input = InputInfo {
        width: 0,
        height: 0,
        fps: truth.fps,
        frames,
    };
    let memory = MemoryJson {
        peak_heap_bytes: 0,
        budget_bytes: 0,
    };
    let e = evaluate(&Report::new(input, &summary, memory), truth).map_err(anyhow::Error::msg)?;
    Ok(e.boundaries.at_0_1s.f1.unwrap_or(0.0))
}

fn main() -> anyhow::Result<()> {
    let mut overall = (f64::MIN, 0, CurveParams::default());
    for still in [38, 77, 128] {
        let sp = SegmentParams {
            still_speed_q8: still,
            ..SegmentParams::default()
        };
        let mut clips = Vec::new();
        for (noise, shake) in [(0.0, 0.0), (4.0, 2.0)] {
            for ex in Exercise::ALL {
                let opts = SynthOptions {
                    exercises: vec![ex],
                    noise,
                    shake,
                    ..SynthOptions::default()
                };
                clips.push((format!("{ex} n{noise} s{shake}"), record(&opts, &sp)?));
            }
        }
        let mut best = (f64::MIN, CurveParams::default());
        for window in [2, 3, 4] {
            for onset in -6..=0 {
                for offset in 0..=6 {
                    let cp = CurveParams {
                        census_window: window,
                        onset_shift: onset,
                        offset_shift: offset,
                        ..CurveParams::default()
                    };
                    let mut sum = 0.0;
                    for (_, (rec, truth)) in &clips {
                        sum += f1(rec, truth, &cp)?;
                    }
                    let mean = sum / clips.len() as f64;
                    if mean > best.0 {
                        best = (mean, cp);
                    }
                }
            }
        }
        println!(
            "still_speed_q8 {still}: best {:?} mean F1 {:.3}",
            best.1, best.0
        );
        for (name, (rec, truth)) in &clips {
            println!("  {name:28} F1 {:.3}", f1(rec, truth, &best.1)?);
        }
        if best.0 > overall.0 {
            overall = (best.0, still, best.1);
        }
    }
    println!(
        "best overall: still_speed_q8 {} {:?} mean F1 {:.3}",
        overall.1, overall.2, overall.0
    );
    Ok(())
}
