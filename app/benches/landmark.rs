//! Criterion bench of one 256×256 inference of the integer landmark engine
//! (the vendored, quantised BlazePose lite model) on a fixed pseudo-random
//! crop (the engine's work does not depend on the pixels), plus the crop
//! resampling. Run by hand: `cargo bench -p kinogram --bench landmark`;
//! `bench/mediapipe_landmark.sh` times it next to MediaPipe's runtime.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use kinogram::pipeline::image::Plane;
use kinogram::pipeline::nn::crop::{Crop, CROP};
use kinogram::pipeline::nn::lite_engine;

fn bench(c: &mut Criterion) {
    let mut engine = lite_engine().expect("vendored model");
    let mut rgb = vec![0u8; CROP * CROP * 3];
    let mut s = 0x9e37_79b9_u32;
    for v in &mut rgb {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        *v = s.to_le_bytes()[0];
    }
    c.bench_function("landmark_lite_inference_256", |b| {
        b.iter(|| {
            engine.run(black_box(&rgb));
            black_box(engine.landmarks()[0])
        })
    });
    let mut frame = Plane::new(320, 240, 3);
    frame.data_mut().copy_from_slice(&rgb[..320 * 240 * 3]);
    let crop = Crop::letterbox(320, 240);
    let mut out = vec![0u8; CROP * CROP * 3];
    c.bench_function("landmark_crop_256", |b| {
        b.iter(|| crop.sample_mut(black_box(&frame), &mut out))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
