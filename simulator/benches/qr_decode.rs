//! Time per patient-card decode attempt ([`kinogram::patient::QrReader::read`])
//! on one core, at each board's camera resolution (320×240 Zero 2 W and
//! sim, 640×480 Pi 4 + UVC, 1280×720 Pi 5 + CM3), on a synthetic room with
//! a person and `--noise 4`: with no card in view (the common idle case:
//! the pre-check alone, unless it is fooled), and with a card at 0.5 m and
//! at 2 m (1280×720: 2.96 px a module, the grid fit's case) or 1 m (the
//! others). Set-up (rendering) is not timed. Run by hand:
//! `taskset -c 1 cargo bench -p kinogram-sim --bench qr_decode`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use kinogram::patient::{LumaPlane, PatientCode, QrReader};
use kinogram_hal::{FrameBuf, FrameSource};
use kinogram_sim::qrscene::{random_pose, PatientCard};
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};

fn room(width: u32, height: u32) -> FrameBuf {
    let scene = SyntheticScene::new(&SynthOptions {
        exercises: parse_exercises("arm-raise").expect("exercise"),
        width,
        height,
        noise: 4.0,
        seed: 11,
        ..SynthOptions::default()
    })
    .expect("scene");
    let mut buf = FrameBuf::new(scene.format());
    scene.render_frame(40, &mut buf).expect("frame");
    buf
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("qr_attempt");
    g.sample_size(20).measurement_time(Duration::from_secs(4));
    let card =
        PatientCard::new(PatientCode::from_number(99_999).expect("code").as_str()).expect("card");
    for (w, h, far) in [(320u32, 240u32, 1.0), (640, 480, 1.0), (1280, 720, 2.0)] {
        let empty = room(w, h);
        let mut reader = QrReader::new(w as usize);
        let mut cases = vec![("no_card".to_string(), empty.clone())];
        for d in [0.5, far] {
            let mut f = empty.clone();
            card.draw(&random_pose(w, h, d, 5), &mut f, 4.0, 5);
            cases.push((format!("card_{d}m"), f));
        }
        cases.dedup_by(|a, b| a.0 == b.0);
        for (name, f) in &cases {
            let plane = LumaPlane {
                width: w as usize,
                height: h as usize,
                stride: w as usize,
                bytes: &f.luma,
            };
            g.bench_function(format!("{w}x{h}/{name}"), |b| {
                b.iter(|| black_box(reader.read(black_box(&plane))))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
