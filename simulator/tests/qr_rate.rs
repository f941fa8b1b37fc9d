//! Decode rate of patient cards (issue 11's closing-note number): synthetic
//! frames of a room with a person at each board's camera resolution, with
//! `--noise 4` on the room and σ = 4 on the card, the card at 0.5–2 m
//! equivalent size (the geometry of `kinogram::patient`'s module doc) in
//! random hand-held poses (anywhere in the frame, roll ±15°, yaw ±20°,
//! pitch ±15°), one decode attempt each, and whether any of four attempts
//! reads a card held for a second (the idle loop's rate; the card sways a
//! little between them). Prints one line per resolution and distance, with
//! how many were read by the grid fit and how many had no finder triple;
//! asserts that no wrong code is read. Ignored by default (about five
//! minutes in release):
//!
//! `cargo test --release -p kinogram-sim --test qr_rate -- --ignored --nocapture`
//!
//! `QR_TRIALS` (default 200) sets the trials per cell, `QR_SEED` (default
//! 1) the first seed. Seed 0 is kept for calibration.

use std::time::Instant;

use kinogram::patient::{module_px, LumaPlane, PatientCode, QrReader, Seen, CODE_COUNT};
use kinogram_hal::{FrameBuf, FrameSource};
use kinogram_sim::qrscene::{random_pose, PatientCard};
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};

fn env(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A few rooms (scene seeds) at a few moments each.
fn rooms(w: u32, h: u32, seed: u64) -> Vec<FrameBuf> {
    let mut out = Vec::new();
    for s in 0..3 {
        let scene = SyntheticScene::new(&SynthOptions {
            exercises: parse_exercises("arm-raise,squat").expect("exercises"),
            width: w,
            height: h,
            noise: 4.0,
            seed: seed * 10 + s,
            ..SynthOptions::default()
        })
        .expect("scene");
        let n = scene.frame_count();
        for k in 0..4 {
            let mut buf = FrameBuf::new(scene.format());
            scene.render_frame(n * k / 4 + 7, &mut buf).expect("frame");
            out.push(buf);
        }
    }
    out
}

fn plane(b: &FrameBuf) -> LumaPlane<'_> {
    LumaPlane {
        width: b.width() as usize,
        height: b.height() as usize,
        stride: b.width() as usize,
        bytes: &b.luma,
    }
}

#[test]
#[ignore = "prints the decode rate; run by hand (see the module doc)"]
fn decode_rate_per_distance_and_resolution() {
    let trials = env("QR_TRIALS", 200);
    let seed = env("QR_SEED", 1);
    println!("QR decode rate, {trials} trials a cell, seeds from {seed}");
    println!(
        "camera     distance  px/module  read   misread  ms/attempt  any of 4 (1 s)  (diagnostics)"
    );
    for (w, h) in [(320u32, 240u32), (640, 480), (1280, 720)] {
        let rooms = rooms(w, h, seed);
        let mut reader = QrReader::new(w as usize);
        let mut fooled = 0;
        let t0 = Instant::now();
        for r in &rooms {
            if reader.read(&plane(r)) != Seen::None {
                fooled += 1;
            }
        }
        let empty_ms = t0.elapsed().as_secs_f64() * 1e3 / rooms.len() as f64;
        println!(
            "{w}x{h}    no card               {fooled}/{} not None   {empty_ms:.2}",
            rooms.len()
        );
        for d in [0.5, 0.75, 1.0, 1.25, 1.5, 2.0] {
            let (mut read, mut misread, mut by_grid, mut no_triple) = (0u64, 0u64, 0u64, 0u64);
            let mut held = 0u64;
            let mut ms = 0.0;
            for t in 0..trials {
                let k = seed * 1_000_003 + t * 7919 + (d * 100.0) as u64;
                let code = PatientCode::from_number(
                    (k.wrapping_mul(2_654_435_761) % u64::from(CODE_COUNT)) as u32,
                )
                .expect("code");
                let card = PatientCard::new(code.as_str()).expect("card");
                let mut f = rooms[(t as usize) % rooms.len()].clone();
                card.draw(&random_pose(w, h, d, k), &mut f, 4.0, k);
                // One attempt of a fresh reader: no memory of earlier frames.
                reader = QrReader::new(w as usize);
                let t1 = Instant::now();
                let seen = reader.read(&plane(&f));
                ms += t1.elapsed().as_secs_f64() * 1e3;
                let a = reader.last_attempt();
                by_grid += u64::from(a.by_grid);
                no_triple += u64::from(a.triples == 0);
                match seen {
                    Seen::Code(c) if c == code => read += 1,
                    Seen::Code(_) => misread += 1,
                    _ => {}
                }
                // The card held for a second: the idle loop's next three
                // attempts see it swayed a little (±2 px, ±1° roll), with
                // fresh noise; read if any of the four attempts reads it.
                let mut any = seen == Seen::Code(code);
                for a in 1..4u64 {
                    if any {
                        break;
                    }
                    let mut pose = random_pose(w, h, d, k);
                    let j = k.wrapping_mul(31).wrapping_add(a);
                    let u = |s: u64| ((j.wrapping_mul(s) >> 7) % 1001) as f64 / 500.0 - 1.0;
                    pose.center[0] += 2.0 * u(0x9E37_79B9);
                    pose.center[1] += 2.0 * u(0x85EB_CA6B);
                    pose.roll += u(0xC2B2_AE35).to_radians();
                    let mut f = rooms[(t as usize) % rooms.len()].clone();
                    card.draw(&pose, &mut f, 4.0, j);
                    reader = QrReader::new(w as usize);
                    match reader.read(&plane(&f)) {
                        Seen::Code(c) if c == code => any = true,
                        Seen::Code(_) => misread += 1,
                        _ => {}
                    }
                }
                held += u64::from(any);
            }
            println!(
                "{w}x{h}    {d:.2} m    {:>6.2}     {:>5.1} %  {misread}        {:>6.2}      {:>5.1} %    (grid fit {by_grid}, no finder triple {no_triple})",
                module_px(w, d),
                100.0 * read as f64 / trials as f64,
                ms / trials as f64,
                100.0 * held as f64 / trials as f64,
            );
            assert_eq!(misread, 0, "a wrong code was read");
        }
    }
}

#[test]
#[ignore = "diagnostics; run by hand"]
fn where_attempts_fail() {
    let seed = env("QR_SEED", 0);
    let trials = env("QR_TRIALS", 100);
    let w = env("QR_W", 640) as u32;
    let h = env("QR_H", 480) as u32;
    let d = env("QR_CM", 75) as f64 / 100.0;
    let rooms = rooms(w, h, seed);
    let (mut few_hits, mut no_grid, mut failed, mut ok, mut whole_ok) = (0, 0, 0, 0, 0);
    for t in 0..trials {
        let k = seed * 1_000_003 + t * 7919;
        let code = PatientCode::from_number((k % u64::from(CODE_COUNT)) as u32).expect("code");
        let card = PatientCard::new(code.as_str()).expect("card");
        let mut f = rooms[(t as usize) % rooms.len()].clone();
        if env("QR_BG", 0) == 1 {
            f.rgb.fill(90);
            f.luma.fill(90);
        }
        let mut pose = random_pose(w, h, d, k);
        match env("QR_POSE", 9) {
            0 => (pose.roll, pose.yaw, pose.pitch) = (0.0, 0.0, 0.0),
            1 => (pose.yaw, pose.pitch) = (0.0, 0.0),
            2 => pose.roll = 0.0,
            _ => {}
        }
        card.draw(&pose, &mut f, env("QR_SIGMA", 4) as f64, k);
        let mut reader = QrReader::new(w as usize);
        let seen = reader.read(&plane(&f));
        let a = reader.last_attempt();
        if seen == Seen::Code(code) {
            ok += 1;
        } else if a.finder_hits < 3 {
            few_hits += 1;
        } else if a.grids == 0 {
            no_grid += 1;
        } else {
            failed += 1;
        }
        if seen != Seen::Code(code) && env("QR_VERBOSE", 0) == 1 {
            println!("{t}: {a:?} pose {pose:?}");
            // The true corners of the symbol, for the fitted ones.
            let m = kinogram::patient::CARD_QR_MM / 21.0;
            let (x0, y0) = (-74.0 + 11.0, -105.0 + 11.0);
            let truth = [[0.0, 0.0], [21.0, 0.0], [21.0, 21.0], [0.0, 21.0]]
                .map(|c: [f64; 2]| pose.forward([x0 + c[0] * m, y0 + c[1] * m]));
            if let Some(g) = a.grid {
                let err: Vec<String> = g
                    .iter()
                    .zip(truth)
                    .map(|(g, t)| {
                        format!(
                            "({:+.2},{:+.2})",
                            g[0] as f64 / 16.0 - t[0],
                            g[1] as f64 / 16.0 - t[1]
                        )
                    })
                    .collect();
                println!("   fitted − true corners, px: {}", err.join(" "));
            }
        }
        if reader.read_whole(&plane(&f)) == Seen::Code(code) {
            whole_ok += 1;
        }
    }
    println!(
        "{w}x{h} {d} m: ok {ok}, few hits {few_hits}, no grid {no_grid}, decode failed {failed}; decoder on the whole frame: {whole_ok}"
    );
}

#[test]
#[ignore = "diagnostics; run by hand"]
fn perfect_symbols() {
    let px = env("QR_PX", 4) as usize;
    let quiet = env("QR_QUIET", 4) as usize;
    let mut fails = 0;
    for n in 0..200u32 {
        let mul = env("QR_MUL", 5_000_011) as u32;
        let code = PatientCode::from_number(n.wrapping_mul(mul) % CODE_COUNT).expect("code");
        let q = qrcode::QrCode::with_version(
            code.as_str(),
            qrcode::Version::Normal(1),
            qrcode::EcLevel::H,
        )
        .expect("qr");
        let colors = q.to_colors();
        let side = (21 + 2 * quiet) * px + 40;
        let mut luma = vec![90u8; side * side];
        for y in 0..(21 + 2 * quiet) * px {
            for x in 0..(21 + 2 * quiet) * px {
                let (mx, my) = (
                    (x / px) as isize - quiet as isize,
                    (y / px) as isize - quiet as isize,
                );
                let dark = (0..21).contains(&mx)
                    && (0..21).contains(&my)
                    && colors[my as usize * 21 + mx as usize] == qrcode::Color::Dark;
                luma[(y + 20) * side + x + 20] = if dark { 28 } else { 236 };
            }
        }
        let mut r = QrReader::new(side);
        let p = LumaPlane {
            width: side,
            height: side,
            stride: side,
            bytes: &luma,
        };
        if r.read_whole(&p) != Seen::Code(code) {
            fails += 1;
            if fails <= 3 {
                println!("{code}: {:?}", r.last_attempt());
            }
        }
    }
    println!("{px} px/module, quiet {quiet}: {fails}/200 failed");
}

#[test]
#[ignore = "diagnostics; run by hand"]
fn drawn_axis_aligned() {
    use kinogram_sim::qrscene::CardPose;
    let m = env("QR_MILLIPX", 4000) as f64 / 1000.0;
    let off = env("QR_OFF", 0) as f64 / 100.0;
    let mut fails = 0;
    for n in 0..env("QR_N", 100) as u32 {
        let code = PatientCode::from_number(n * 5_000_011 % CODE_COUNT).expect("code");
        let card = PatientCard::new(code.as_str()).expect("card");
        let mut f = FrameBuf::new(kinogram_hal::FrameFormat {
            width: 640,
            height: 480,
            pixel: kinogram_hal::PixelFormat::LumaRgb8,
            fps: kinogram_hal::Fps::new(25, 1).expect("fps"),
        });
        f.rgb.fill(90);
        f.luma.fill(90);
        let mut pose = CardPose::at_distance(640, 1.0, [0.0, 0.0]);
        pose.scale = m / 6.0;
        pose.center = [
            200.0 + 63.0 * pose.scale + off,
            200.0 + 94.0 * pose.scale + off,
        ];
        if env("QR_CX", 0) > 0 {
            pose.center = [
                env("QR_CX", 0) as f64 / 100.0,
                env("QR_CY", 0) as f64 / 100.0,
            ];
        }
        card.draw(&pose, &mut f, 0.0, 1);
        let mut r = QrReader::new(640);
        if r.read_whole(&plane(&f)) != Seen::Code(code) {
            fails += 1;
        }
    }
    println!("{m} px/module, offset {off}: {fails}/100 failed");
}
