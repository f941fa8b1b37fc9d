//! Time of one frame of foreground + classical part detector at 320×240,
//! of the detector alone, and of the detector without its colour model, on a textured wall with a stick-and-box
//! figure swinging its arms and legs (clip-only foreground model, after 30
//! warm-up frames).
//!
//! `cargo bench -p kinogram --bench detector` (OpenCV DIS-FAST on the flow
//! pair, the yardstick: `bench/flow_vs_opencv.sh`).

use criterion::{criterion_group, criterion_main, Criterion};
use kinogram::pipeline::background::{Foreground, ForegroundFrame, ForegroundParams};
use kinogram::pipeline::classical::{ClassicalDetector, ClassicalParams};
use kinogram::pipeline::image::{luma_of, Plane, WorkingFrame};
use kinogram::pipeline::parts::{DetectorInput, FrameParts, PartDetector};

const W: usize = 320;
const H: usize = 240;

/// Distance from `(x, y)` to the segment `a → b`, squared, in pixels².
fn seg_d2(x: i64, y: i64, a: (i64, i64), b: (i64, i64)) -> i64 {
    let (vx, vy) = (b.0 - a.0, b.1 - a.1);
    let (wx, wy) = (x - a.0, y - a.1);
    let l2 = (vx * vx + vy * vy).max(1);
    let t = (wx * vx + wy * vy).clamp(0, l2);
    let px = a.0 + vx * t / l2 - x;
    let py = a.1 + vy * t / l2 - y;
    px * px + py * py
}

/// A tiled wall, a floor, and a figure whose arms and legs swing with `t`.
fn frame(t: usize) -> WorkingFrame {
    let mut rgb = Plane::new(W, H, 3);
    let mut luma = Plane::new(W, H, 1);
    let s = i64::try_from(t % 40).unwrap_or(0) - 20;
    let arms = [
        ((140, 70), (120 - s, 100), (110 - s, 130 - s)),
        ((180, 70), (200 + s, 100), (210 + s, 130 - s)),
    ];
    let legs = [
        ((152, 130), (148 - s / 4, 175), (146, 220)),
        ((168, 130), (172 + s / 4, 175), (174, 220)),
    ];
    for y in 0..H {
        for x in 0..W {
            let (xi, yi) = (i64::try_from(x).unwrap_or(0), i64::try_from(y).unwrap_or(0));
            let tile = u8::from((x / 12 + y / 12) % 2 == 0);
            let mut c = if y > 222 {
                [160, 112, 70]
            } else {
                [180 + 10 * tile, 186 + 8 * tile, 196]
            };
            let torso = (142..178).contains(&x) && (66..134).contains(&y);
            let head = (xi - 160).pow(2) + (yi - 50).pow(2) < 150;
            let arm = arms
                .iter()
                .any(|&(a, b, c)| seg_d2(xi, yi, a, b) < 20 || seg_d2(xi, yi, b, c) < 12);
            let leg = legs
                .iter()
                .any(|&(a, b, c)| seg_d2(xi, yi, a, b) < 40 || seg_d2(xi, yi, b, c) < 25);
            if torso || arm {
                c = [196, 52, 46];
            } else if leg {
                c = [40, 44, 90];
            } else if head {
                c = [234, 192, 160];
            }
            let i = y * W + x;
            rgb.data_mut()[3 * i..3 * i + 3].copy_from_slice(&c);
            luma.data_mut()[i] = luma_of(c[0], c[1], c[2]);
        }
    }
    WorkingFrame {
        luma,
        rgb: Some(rgb),
    }
}

fn bench(c: &mut Criterion) {
    let frames: Vec<WorkingFrame> = (0..40).map(frame).collect();
    let mut fg = Foreground::new(W, H, ForegroundParams::default());
    let mut det = ClassicalDetector::new(W, H, ClassicalParams::default());
    let mut out = ForegroundFrame::new(W, H);
    let mut parts = FrameParts::default();
    for f in frames.iter().cycle().take(30) {
        fg.step(f, &mut out);
    }
    let mut k = 0;
    c.bench_function("foreground_and_detector_320x240", |b| {
        b.iter(|| {
            let f = &frames[k % frames.len()];
            fg.step(f, &mut out);
            det.detect(
                &DetectorInput {
                    frame: f,
                    foreground: &out,
                    index: k,
                },
                &mut parts,
            );
            k += 1;
            parts.is_empty()
        });
    });
    // The detector alone, on stored foregrounds of the same frames.
    let mut fgs = Vec::new();
    for f in &frames {
        fg.step(f, &mut out);
        fgs.push(out.clone());
    }
    alone(c, "detector_320x240", &mut det, &frames, &fgs);
    // The silhouette alone (no colour model), for the colour's cost.
    let mut plain = ClassicalDetector::new(
        W,
        H,
        ClassicalParams {
            colour_weight: 0,
            ..ClassicalParams::default()
        },
    );
    alone(
        c,
        "detector_silhouette_only_320x240",
        &mut plain,
        &frames,
        &fgs,
    );
}

/// Times `det` alone over `frames` with their stored foregrounds `fgs`.
fn alone(
    c: &mut Criterion,
    name: &str,
    det: &mut ClassicalDetector,
    frames: &[WorkingFrame],
    fgs: &[ForegroundFrame],
) {
    let mut parts = FrameParts::default();
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            let i = k % frames.len();
            det.detect(
                &DetectorInput {
                    frame: &frames[i],
                    foreground: &fgs[i],
                    index: k,
                },
                &mut parts,
            );
            k += 1;
            parts.is_empty()
        });
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
