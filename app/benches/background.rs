//! Time of one `Foreground::step` at 320×240 on a textured wall with a
//! moving figure (clip-only model, after 30 warm-up frames).
//!
//! `cargo bench -p kinogram --bench background`

use criterion::{criterion_group, criterion_main, Criterion};
use kinogram::pipeline::background::{Foreground, ForegroundFrame, ForegroundParams};
use kinogram::pipeline::image::{luma_of, Plane, WorkingFrame};

const W: usize = 320;
const H: usize = 240;

/// A tiled wall, a floor, and a "person" (torso, head, one swinging arm)
/// whose arm angle depends on `t`.
fn frame(t: usize) -> WorkingFrame {
    let mut rgb = Plane::new(W, H, 3);
    let mut luma = Plane::new(W, H, 1);
    let arm = i64::try_from(t % 40).unwrap_or(0) - 20;
    for y in 0..H {
        for x in 0..W {
            let (xi, yi) = (i64::try_from(x).unwrap_or(0), i64::try_from(y).unwrap_or(0));
            let tile = u8::from((x / 12 + y / 12) % 2 == 0);
            let mut c = if y > 190 {
                [160, 112, 70]
            } else {
                [180 + 10 * tile, 186 + 8 * tile, 196]
            };
            let torso = (140..180).contains(&x) && (60..200).contains(&y);
            let head = (xi - 160).pow(2) + (yi - 45).pow(2) < 225;
            let arm_px = (180..240).contains(&x) && (yi - 70 - arm * (xi - 180) / 30).abs() < 5;
            if torso || arm_px {
                c = [196, 52, 46];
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
    let mut out = ForegroundFrame::new(W, H);
    for f in frames.iter().cycle().take(30) {
        fg.step(f, &mut out);
    }
    let mut k = 0;
    c.bench_function("foreground_step_320x240", |b| {
        b.iter(|| {
            fg.step(&frames[k % frames.len()], &mut out);
            k += 1;
            out.area
        });
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
