//! Criterion benches of the network's hot integer kernels
//! (`app/src/pipeline/nn/kernels.rs`): a 1×1 conv 64×64×48 → 64×64×96 and a
//! 3×3 depthwise conv on 128×128×24, stride 1, SAME, `i8` activations (and
//! the same two with `i16` activations). Run by hand:
//! `cargo bench -p kinogram --bench nn_kernels`.
//!
//! Measured (load average 6–11 on 2 cores, criterion medians): conv 4.3 ms
//! (`i8`) / 5.3 ms (`i16`) for 18.9 M MACs, depthwise 4.4 / 3.9 ms for
//! 3.5 M MACs; best of 200 calls in one process 1.73 / 1.76 / 1.57 /
//! 1.36 ms (10.9, 10.7, 2.3, 2.6 GMAC/s). With the `wide` 4-pixel ×
//! 8-channel conv kernel (load average ≈ 5.5, not side by side with the
//! above): conv 3.24 ms (`i8`) / 3.53 ms (`i16`). See the table in
//! `pipeline/nn/kernels.rs`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use kinogram::pipeline::nn::kernels::{
    conv2d, conv2d_output_shape, depthwise_conv2d, depthwise_output_shape, ConvFilter, ConvParams,
    DepthwiseFilter, FusedActivation, OutputStage, Requant, Shape, Window,
};

/// Deterministic pseudo-random bytes.
fn noise(n: usize, seed: u64) -> Vec<i8> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            i8::from_le_bytes([s.to_le_bytes()[7]])
        })
        .collect()
}

fn requants(n: usize) -> Vec<Requant> {
    // About 1/256 · (1 + i/n): a typical conv output multiplier.
    (0..n)
        .map(|i| {
            let m = (1i64 << 30)
                + (1i64 << 30) * i64::try_from(i).unwrap_or(0) / i64::try_from(n).unwrap_or(1);
            Requant::new(
                i32::try_from(m.min(i64::from(i32::MAX))).unwrap_or(i32::MAX),
                39,
            )
            .expect("valid")
        })
        .collect()
}

fn relu6_stage() -> OutputStage {
    OutputStage::from_activation::<i8>(FusedActivation::Relu6, 0.03, -128).expect("valid")
}

fn bench_conv1x1(c: &mut Criterion) {
    let in_shape = Shape::new(64, 64, 48);
    let filter = ConvFilter::from_ohwi(&noise(96 * 48, 2), 96, 1, 1, 48).expect("valid");
    let p = ConvParams {
        window: Window::default(),
        input_zero_point: -5,
        output: relu6_stage(),
    };
    let out_shape = conv2d_output_shape(&p, in_shape, &filter).expect("valid");
    let input = noise(64 * 64 * 48, 1);
    let bias: Vec<i32> = (0..96).map(|i| i * 37 - 1700).collect();
    let rq = requants(96);
    let mut out = vec![0i8; 64 * 64 * 96];
    // 18.9 M multiply-adds per call.
    c.bench_function("conv1x1 64x64x48->96 i8", |b| {
        b.iter(|| {
            conv2d(
                &p,
                black_box(&input),
                in_shape,
                &filter,
                &bias,
                &rq,
                &mut out,
                out_shape,
            )
            .expect("valid")
        })
    });
    let input16: Vec<i16> = input.iter().map(|&v| i16::from(v) * 200).collect();
    let p16 = ConvParams {
        input_zero_point: 0,
        output: OutputStage::default(),
        ..p
    };
    let mut out16 = vec![0i16; 64 * 64 * 96];
    c.bench_function("conv1x1 64x64x48->96 i16", |b| {
        b.iter(|| {
            conv2d(
                &p16,
                black_box(&input16),
                in_shape,
                &filter,
                &bias,
                &rq,
                &mut out16,
                out_shape,
            )
            .expect("valid")
        })
    });
}

fn bench_depthwise(c: &mut Criterion) {
    let in_shape = Shape::new(128, 128, 24);
    let filter = DepthwiseFilter::from_hwc(&noise(9 * 24, 4), 3, 3, 24).expect("valid");
    let p = ConvParams {
        window: Window::default(),
        input_zero_point: 3,
        output: relu6_stage(),
    };
    let out_shape = depthwise_output_shape(&p, in_shape, &filter).expect("valid");
    let input = noise(128 * 128 * 24, 3);
    let bias: Vec<i32> = (0..24).map(|i| i * 91 - 1000).collect();
    let rq = requants(24);
    let mut out = vec![0i8; 128 * 128 * 24];
    // 3.54 M multiply-adds per call.
    c.bench_function("depthwise3x3 128x128x24 i8", |b| {
        b.iter(|| {
            depthwise_conv2d(
                &p,
                black_box(&input),
                in_shape,
                &filter,
                &bias,
                &rq,
                &mut out,
                out_shape,
            )
            .expect("valid")
        })
    });
    let input16: Vec<i16> = input.iter().map(|&v| i16::from(v) * 200).collect();
    let p16 = ConvParams {
        input_zero_point: 0,
        output: OutputStage::default(),
        ..p
    };
    let mut out16 = vec![0i16; 128 * 128 * 24];
    c.bench_function("depthwise3x3 128x128x24 i16", |b| {
        b.iter(|| {
            depthwise_conv2d(
                &p16,
                black_box(&input16),
                in_shape,
                &filter,
                &bias,
                &rq,
                &mut out16,
                out_shape,
            )
            .expect("valid")
        })
    });
}

criterion_group!(benches, bench_conv1x1, bench_depthwise);
criterion_main!(benches);
