//! Criterion bench of one 256×256 inference of the integer landmark engine
//! (the vendored, quantised BlazePose lite model) on a fixed pseudo-random
//! crop (the engine's work does not depend on the pixels), plus the crop
//! resampling. Before the timed runs it prints a per-operator-kind profile
//! (best of 15 runs per operator, summed by kind: on a loaded machine the
//! best run is the one that did not wait for a core; every operator with
//! `LM_PROFILE_OPS=1`; `LM_KGQ=FILE` profiles another quantised model). Run by hand:
//! `cargo bench -p kinogram --bench landmark`;
//! `bench/mediapipe_landmark.sh` times it next to MediaPipe's runtime.

use std::collections::BTreeMap;
use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use kinogram::pipeline::image::Plane;
use kinogram::pipeline::nn::crop::{Crop, CROP};
use kinogram::pipeline::nn::engine::Engine;
use kinogram::pipeline::nn::lite_engine;
use kinogram::pipeline::nn::model::QModel;

/// Prints, per operator kind, the count, MACs (or elements) and the summed
/// per-operator median time.
fn profile(engine: &mut Engine, rgb: &[u8]) {
    const RUNS: usize = 15;
    let n = engine.op_count();
    let mut t = vec![Vec::with_capacity(RUNS); n];
    for _ in 0..RUNS {
        engine.load_input(rgb);
        for (k, tk) in t.iter_mut().enumerate() {
            let s = Instant::now();
            engine.run_op(k);
            tk.push(s.elapsed().as_nanos());
        }
    }
    let mut by: BTreeMap<&str, (usize, usize, u128)> = BTreeMap::new();
    let mut total = 0;
    for (k, tk) in t.iter_mut().enumerate() {
        tk.sort_unstable();
        let med = tk[0];
        let (label, macs) = engine.op_label(k);
        if std::env::var_os("LM_PROFILE_OPS").is_some() {
            let io = engine
                .op_shapes(k)
                .map(|(x, y)| format!("{}x{}x{} -> {}x{}x{}", x.h, x.w, x.c, y.h, y.w, y.c))
                .unwrap_or_default();
            eprintln!(
                "# op {k:>3} {label:<14} {io:<24} {macs:>10} {:>8.3} ms",
                med as f64 / 1e6
            );
        }
        let e = by.entry(label).or_default();
        e.0 += 1;
        e.1 += macs;
        e.2 += med;
        total += med;
    }
    eprintln!("# per-op profile (sum of per-op bests of {RUNS} runs)");
    eprintln!("# kind           ops   MACs/elems      ms   share");
    for (label, (count, macs, ns)) in &by {
        eprintln!(
            "# {label:<14} {count:>4} {macs:>12} {:>8.2} {:>6.1}%",
            *ns as f64 / 1e6,
            100.0 * *ns as f64 / total.max(1) as f64
        );
    }
    eprintln!(
        "# total                            {:>8.2}",
        total as f64 / 1e6
    );
}

fn bench(c: &mut Criterion) {
    // LM_KGQ=FILE: profile another quantised model (e.g. a previous one)
    // with this engine.
    let mut engine = match std::env::var_os("LM_KGQ") {
        Some(f) => {
            let bytes = std::fs::read(&f).expect("LM_KGQ file");
            let m = QModel::from_bytes("LM_KGQ", &bytes).expect("model");
            Engine::new(m).expect("engine")
        }
        None => lite_engine().expect("vendored model"),
    };
    let mut rgb = vec![0u8; CROP * CROP * 3];
    let mut s = 0x9e37_79b9_u32;
    for v in &mut rgb {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        *v = s.to_le_bytes()[0];
    }
    profile(&mut engine, &rgb);
    c.bench_function("landmark_lite_inference_256", |b| {
        b.iter(|| {
            engine.run(black_box(&rgb));
            black_box(engine.landmarks()[0])
        })
    });
    let mut frame = Plane::new(320, 240, 3);
    for (d, &v) in frame.data_mut().iter_mut().zip(rgb.iter().cycle()) {
        *d = v;
    }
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
