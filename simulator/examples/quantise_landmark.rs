//! Calibrates and quantises the landmark network: runs the float reference
//! (`kinogram::nnref`) over calibration crops, then writes the integer
//! model `models/pose_landmark_lite.kgq` that the pipeline loads.
//!
//! Calibration crops (the int-vs-float gate is measured on every frame of
//! the shared clips, so only every 10th frame of them is used here):
//! - every 10th frame of each shared real clip, letterboxed whole and, once
//!   the float net has seen it, cropped the tracking way around its own
//!   landmarks;
//! - 16 frames each of three synthetic clips (seed 1: arm-raise + squat
//!   front view; side view; clutter and noise), cropped the same two ways.
//!
//! `cargo run --release -p kinogram-sim --example quantise_landmark -- [--model lite|full] [OUT]`
//! (default lite; OUT defaults to the model's `.kgq` under `models/`)

use std::path::{Path, PathBuf};

use kinogram::config::LandmarkModel;
use kinogram::nnref::quantise::{quantise, Calibration};
use kinogram::nnref::{landmarks_of, FloatNet};
use kinogram::pipeline::image::{Downscaler, WorkingFrame};
use kinogram::pipeline::landmark::crop_from_landmarks;
use kinogram::pipeline::nn::crop::CROP;
use kinogram::pipeline::nn::engine::Engine;
use kinogram_hal::{FrameBuf, FrameSource};

mod nnlab;
use kinogram_sim::synth::{Exercise, SynthOptions, SyntheticScene, View};

fn observe(net: &mut FloatNet, cal: &mut Calibration, f: &WorkingFrame, buf: &mut [u8]) {
    let Some(rgb) = f.rgb.as_ref() else { return };
    let crop = nnlab::letterboxed(f, buf);
    let (raw, flag) = cal.observe(net, buf);
    if flag > 0.5 {
        let tight = crop_from_landmarks(&landmarks_of(&crop, &raw, flag));
        tight.sample_mut(rgb, buf);
        cal.observe(net, buf);
    }
}

fn main() -> anyhow::Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let model = match args.iter().position(|a| a == "--model") {
        Some(i) => {
            let m = args.get(i + 1).cloned().unwrap_or_default();
            args.drain(i..(i + 2).min(args.len()));
            LandmarkModel::parse(&m)
                .ok_or_else(|| anyhow::anyhow!("--model '{m}': expected lite or full"))?
                .net()
        }
        None => LandmarkModel::default().net(),
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = args
        .first()
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join(model.kgq().0));
    let (name, tflite) = model.tflite();
    let mut net = FloatNet::new(name, tflite)?;
    let mut cal = Calibration::new(&net);
    let mut buf = vec![0u8; CROP * CROP * 3];
    // KINOGRAM_CALIB_CACHE=FILE keeps the ranges between runs (the float
    // passes take minutes); the file is a JSON list of maxima.
    let real = kinogram_sim::shared_dir().join("data/real");
    let cache = std::env::var_os("KINOGRAM_CALIB_CACHE").map(PathBuf::from);
    if let Some(c) = cache.as_ref().filter(|c| c.is_file()) {
        cal.max_abs = serde_json::from_str(&std::fs::read_to_string(c)?)?;
        cal.frames = 1;
    } else {
        for (clip, dir) in nnlab::clip_dirs() {
            nnlab::each_frame(&dir, 10, 0, usize::MAX, |_, work| {
                observe(&mut net, &mut cal, work, &mut buf);
                Ok(())
            })?;
            eprintln!("{clip}: {} crops so far", cal.frames);
        }
        let synth = [
            SynthOptions {
                exercises: vec![Exercise::ArmRaise, Exercise::Squat],
                seed: 1,
                ..SynthOptions::default()
            },
            SynthOptions {
                view: View::Side,
                seed: 1,
                ..SynthOptions::default()
            },
            SynthOptions {
                clutter: true,
                noise: 4.0,
                seed: 1,
                ..SynthOptions::default()
            },
        ];
        for opts in &synth {
            let scene = SyntheticScene::new(opts)?;
            let fmt = scene.format();
            let down = Downscaler::new(
                fmt.width as usize,
                fmt.height as usize,
                fmt.width as usize,
                fmt.height as usize,
            );
            let mut fb = FrameBuf::new(fmt);
            let mut work = down.new_frame(true);
            let n = scene.frame_count();
            for k in 0..16 {
                scene.render_frame(k * n / 16, &mut fb)?;
                down.downscale_mut(&fb, &mut work);
                observe(&mut net, &mut cal, &work, &mut buf);
            }
        }
        if let Some(c) = &cache {
            std::fs::write(c, serde_json::to_string(&cal.max_abs)?)?;
        }
    }
    eprintln!("calibrated on {} crops", cal.frames);
    let q = quantise(&net, &cal).map_err(|e| anyhow::anyhow!(e))?;
    let bytes = q.to_bytes();
    let engine = Engine::new(q)?;
    std::fs::write(&out, &bytes)?;
    let mut engine = engine;
    // A quick held-out check: frames 5, 15, 25, ... of jumping_jacks_a.
    let dir = real.join("jumping_jacks_a/frames");
    if dir.is_dir() {
        let (mut d, mut n) = (0.0f64, 0u32);
        nnlab::each_frame(&dir, 10, 5, 80, |_, work| {
            nnlab::letterboxed(work, &mut buf);
            let (raw, _) = net.run(&buf);
            engine.run(&buf);
            let q = engine.landmarks();
            for k in 0..33 {
                let dx = f64::from(q[5 * k]) / 256.0 - f64::from(raw[5 * k]);
                let dy = f64::from(q[5 * k + 1]) / 256.0 - f64::from(raw[5 * k + 1]);
                d += (dx * dx + dy * dy).sqrt();
                n += 1;
            }
            Ok(())
        })?;
        eprintln!(
            "held-out check: int vs float {:.3} px mean over {} landmarks",
            d / f64::from(n.max(1)),
            n
        );
    }
    eprintln!(
        "wrote {} ({} bytes); arena {} bytes, engine heap {} bytes",
        out.display(),
        bytes.len(),
        engine.arena_bytes(),
        engine.heap_bytes()
    );
    Ok(())
}
