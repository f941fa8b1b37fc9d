//! Render time of one 800×600 card (layout + tiny-skia raster, layout +
//! PNG encoding) and of the e-ink dither of an 800×600 raster to 4 greys,
//! side by side in one run. The card: a figure whose four arm parts sweep
//! and whose legs stay still, 40 frames, with a thumbnail ghost pair.
//!
//! `cargo bench -p kinogram --bench render`

use criterion::{criterion_group, criterion_main, Criterion};
use kinogram::pipeline::depict::{depict, DepictInput, DepictParams};
use kinogram::pipeline::image::{Plane, WorkingFrame};
use kinogram::pipeline::parts::{FrameTrack, Part, Pt};
use kinogram::pipeline::thumbs::{ThumbParams, ThumbRing};
use kinogram::render::dither::{diffuse, Levels};
use kinogram::render::layout::layout;
use kinogram::render::raster::{luma_over_white, rasterize, to_png};
use kinogram::render::{Profile, Sheet};
use kinogram::summarize::Segment;

fn tracks() -> Vec<FrameTrack> {
    (0..40i32)
        .map(|t| {
            let mut f: FrameTrack = [None; 10];
            let k = t * 2;
            f[Part::Head.index()] = Some((Pt::px(160, 80), Pt::px(160, 45)));
            f[Part::Torso.index()] = Some((Pt::px(160, 80), Pt::px(160, 160)));
            f[Part::UpperArm1.index()] = Some((Pt::px(145, 85), Pt::px(120 - k / 2, 120 - k)));
            f[Part::LowerArm1.index()] =
                Some((Pt::px(120 - k / 2, 120 - k), Pt::px(110 - k, 150 - 2 * k)));
            f[Part::UpperArm2.index()] = Some((Pt::px(175, 85), Pt::px(200 + k / 2, 120 - k)));
            f[Part::LowerArm2.index()] =
                Some((Pt::px(200 + k / 2, 120 - k), Pt::px(210 + k, 150 - 2 * k)));
            for (leg, x) in [(Part::UpperLeg1, 150), (Part::UpperLeg2, 170)] {
                f[leg.index()] = Some((Pt::px(x, 160), Pt::px(x, 200)));
            }
            f
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let tracks = tracks();
    let mut ring = ThumbRing::new(
        (320, 240),
        &ThumbParams {
            max_frames: 40,
            ..ThumbParams::default()
        },
    );
    let mut rgb = Plane::new(320, 240, 3);
    for (i, v) in rgb.data_mut().iter_mut().enumerate() {
        *v = u8::try_from(i * 7 % 251).unwrap_or(0);
    }
    let frame = WorkingFrame {
        luma: Plane::new(320, 240, 1),
        rgb: Some(rgb),
    };
    for i in 0..40 {
        ring.push(i, &frame);
    }
    let segs = [Segment { start: 0, end: 40 }];
    let input = DepictInput {
        frames: 40,
        working: (320, 240),
        fps_milli: 25_000,
        segments: &segs,
        tracks: &tracks,
        points: None,
        motion: None,
        thumbs: Some(&ring),
        time: None,
        curve: None,
    };
    let card = depict(&input, &DepictParams::default()).remove(0);
    let _ = layout(Sheet::Card(&card), &Profile::png(), Some(&ring)); // parse the fonts once
    let mut g = c.benchmark_group("render");
    g.sample_size(20);
    g.bench_function("card_800x600_raster", |b| {
        b.iter(|| {
            rasterize(
                &layout(Sheet::Card(&card), &Profile::png(), Some(&ring)),
                Some(&ring),
            )
        })
    });
    g.bench_function("card_800x600_png", |b| {
        b.iter(|| {
            to_png(
                &layout(Sheet::Card(&card), &Profile::png(), Some(&ring)),
                Some(&ring),
            )
        })
    });
    let pm = rasterize(
        &layout(Sheet::Card(&card), &Profile::eink(800, 600), Some(&ring)),
        Some(&ring),
    )
    .expect("800x600 rasterises");
    let luma = luma_over_white(&pm);
    g.bench_function("eink_dither_800x600_4grey", |b| {
        b.iter(|| {
            let mut n = 0u32;
            diffuse(&luma, 800, 600, Levels::Four, |_, _, l| n += u32::from(l));
            n
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
