//! Criterion benches of the optical-flow kernel on a synthetic 320×240 pair
//! (value-noise texture shifted by (2.25, -1.5) px): the grid estimate alone
//! and with the dense per-pixel field. Run by hand:
//! `cargo bench -p kinogram --bench flow`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use kinogram::pipeline::flow::{FlowEstimator, FlowParams};
use kinogram::pipeline::fx::Flow;
use kinogram::pipeline::image::GrayView;

const W: usize = 320;
const H: usize = 240;

/// Value noise on an 8-px lattice (in 1/4 px units), sampled bilinearly.
fn texture(x4: i64, y4: i64) -> u8 {
    let hash = |i: i64, j: i64| {
        let mut h = (i.wrapping_mul(73_856_093) ^ j.wrapping_mul(19_349_663)).unsigned_abs();
        h ^= h >> 13;
        h = h.wrapping_mul(0x5bd1_e995);
        h ^= h >> 15;
        i64::try_from(h & 0xFF).unwrap_or(0)
    };
    let p = 32; // 8 px in quarter pixels
    let (i, j) = (x4.div_euclid(p), y4.div_euclid(p));
    let (fx, fy) = (x4.rem_euclid(p), y4.rem_euclid(p));
    let top = hash(i, j) * (p - fx) + hash(i + 1, j) * fx;
    let bot = hash(i, j + 1) * (p - fx) + hash(i + 1, j + 1) * fx;
    u8::try_from((top * (p - fy) + bot * fy) / (p * p)).unwrap_or(u8::MAX)
}

fn frames() -> (Vec<u8>, Vec<u8>) {
    let mut a = vec![0u8; W * H];
    let mut b = vec![0u8; W * H];
    for y in 0..H {
        for x in 0..W {
            let (x4, y4) = (
                4 * i64::try_from(x).unwrap_or(0),
                4 * i64::try_from(y).unwrap_or(0),
            );
            a[y * W + x] = texture(x4, y4);
            // Content moves by (+2.25, -1.5) px.
            b[y * W + x] = texture(x4 - 9, y4 + 6);
        }
    }
    (a, b)
}

fn bench_flow(c: &mut Criterion) {
    let (a, b) = frames();
    let va = GrayView {
        width: W,
        height: H,
        data: &a,
    };
    let vb = GrayView {
        width: W,
        height: H,
        data: &b,
    };
    let mut est = FlowEstimator::new(W, H, FlowParams::default());
    let mut field = est.new_field();
    let mut dense = vec![Flow::ZERO; W * H];
    c.bench_function("flow grid 320x240", |bch| {
        bch.iter(|| {
            est.estimate_mut(black_box(va), black_box(vb), &mut field)
                .expect("sizes match");
        })
    });
    c.bench_function("flow grid + dense 320x240", |bch| {
        bch.iter(|| {
            est.estimate_mut(black_box(va), black_box(vb), &mut field)
                .expect("sizes match");
            field.write_dense(W, H, &mut dense).expect("sizes match");
        })
    });
}

criterion_group!(benches, bench_flow);
criterion_main!(benches);
