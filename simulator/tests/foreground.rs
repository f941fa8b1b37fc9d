//! Foreground IoU against exact masks: synthetic clips (gated, ≥ 0.9) and
//! the real DAVIS `dance-twirl` clip (measured, not gated; its camera pans).
//!
//! Run in release: `cargo test --release -p kinogram-sim --test foreground
//! -- --nocapture`. Set `KINOGRAM_FG_OVERLAY=/tmp/fg` to also write mask
//! overlays of the real clips (every 20th frame) as PNG there. Real clips
//! are skipped when `../shared/data/real` is absent.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use kinogram::pipeline::background::{Foreground, ForegroundFrame, ForegroundParams};
use kinogram::pipeline::image::Downscaler;
use kinogram_hal::{Fps, FrameBuf, FrameSource};
use kinogram_sim::imagedir::ImageDirSource;
use kinogram_sim::synth::{SynthOptions, SyntheticScene};

fn real() -> std::path::PathBuf {
    kinogram_sim::shared_dir().join("data/real")
}

/// Serialises the tests of this file, so the allocation count of
/// [`step_does_not_allocate`] sees no other test's allocations.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

#[derive(Debug, Default)]
struct Score {
    sum: f64,
    frames: usize,
    worst: f64,
}

impl Score {
    fn add(&mut self, iou: f64) {
        if self.frames == 0 || iou < self.worst {
            self.worst = iou;
        }
        self.sum += iou;
        self.frames += 1;
    }

    fn mean(&self) -> f64 {
        self.sum / self.frames.max(1) as f64
    }
}

fn iou(pred: &[u8], truth: &[u8]) -> f64 {
    let (mut inter, mut uni) = (0u64, 0u64);
    for (&p, &t) in pred.iter().zip(truth) {
        let (p, t) = (p != 0, t != 0);
        inter += u64::from(p && t);
        uni += u64::from(p || t);
    }
    if uni == 0 {
        1.0
    } else {
        inter as f64 / uni as f64
    }
}

/// Runs the foreground over `src`; `truth(index, mask)` fills the true mask
/// (same size as the frames) and returns false when there is none.
/// `overlay` writes every 20th frame's overlay there.
fn run<S: FrameSource>(
    mut src: S,
    mut truth: impl FnMut(usize, &mut [u8]) -> bool,
    overlay: Option<&Path>,
) -> (Score, Vec<f64>)
where
    S::Error: std::fmt::Debug,
{
    let fmt = src.format();
    let (w, h) = (fmt.width as usize, fmt.height as usize);
    let down = Downscaler::new(w, h, w, h);
    assert_eq!(down.factor(), 1, "masks are compared at the frame size");
    let mut buf = FrameBuf::new(fmt);
    let mut work = down.new_frame(buf.has_rgb());
    let mut fg = Foreground::new(w, h, ForegroundParams::default());
    let mut out = ForegroundFrame::new(w, h);
    let mut mask = vec![0u8; w * h];
    let mut score = Score::default();
    let mut per_frame = Vec::new();
    while let Some(info) = src.read_frame(&mut buf).expect("frame") {
        let index = usize::try_from(info.index).expect("index");
        down.downscale_mut(&buf, &mut work);
        fg.step(&work, &mut out);
        if std::env::var_os("FG_DEBUG").is_some() {
            let known = (0..w * h).filter(|&i| fg.is_known(i % w, i / w)).count();
            eprintln!("{index} {:?} area {} known {known}", out.status, out.area);
        }
        let has_truth = truth(index, &mut mask);
        if has_truth {
            let v = iou(&out.mask, &mask);
            score.add(v);
            per_frame.push(v);
        }
        if let Some(dir) = overlay {
            if index % 20 == 0 {
                write_overlay(dir, index, &buf, &out, has_truth.then_some(&mask[..]));
            }
        }
    }
    (score, per_frame)
}

/// Mask edge in yellow over the dimmed frame, the mask tinted red; with a
/// truth, false positives are magenta and misses cyan.
fn write_overlay(
    dir: &Path,
    index: usize,
    buf: &FrameBuf,
    out: &ForegroundFrame,
    truth: Option<&[u8]>,
) {
    let (w, h) = (out.width, out.height);
    let mut img = image::RgbImage::new(u32::try_from(w).expect("w"), u32::try_from(h).expect("h"));
    for (i, px) in img.pixels_mut().enumerate() {
        let c = if buf.has_rgb() {
            [buf.rgb[3 * i], buf.rgb[3 * i + 1], buf.rgb[3 * i + 2]]
        } else {
            [buf.luma[i]; 3]
        };
        let on = out.mask[i] != 0;
        let (x, y) = (i % w, i / w);
        let edge = on
            && (x == 0
                || y == 0
                || x + 1 == w
                || y + 1 == h
                || out.mask[i - 1] == 0
                || out.mask[i + 1] == 0
                || out.mask[i - w] == 0
                || out.mask[i + w] == 0);
        let t = truth.map(|t| t[i] != 0);
        px.0 = if t == Some(true) && !on {
            [0, 255, 255]
        } else if t == Some(false) && on {
            [255, 0, 255]
        } else if edge {
            [255, 255, 0]
        } else if on {
            [c[0] / 2 + 127, c[1] / 2, c[2] / 2]
        } else {
            [c[0] / 2, c[1] / 2, c[2] / 2]
        };
    }
    std::fs::create_dir_all(dir).expect("overlay dir");
    img.save(dir.join(format!("{index:06}.png")))
        .expect("overlay");
}

fn synthetic(noise: f64, name: &str) -> (Score, Vec<f64>) {
    let opts = SynthOptions {
        noise,
        ..SynthOptions::default()
    };
    let scene = SyntheticScene::new(&opts).expect("scene");
    let truth_scene = SyntheticScene::new(&opts).expect("scene");
    run(
        scene,
        |i, m| {
            truth_scene.render_mask(i, m);
            true
        },
        overlay_dir(name).as_deref(),
    )
}

fn overlay_dir(name: &str) -> Option<PathBuf> {
    std::env::var_os("KINOGRAM_FG_OVERLAY").map(|d| PathBuf::from(d).join(name))
}

#[test]
fn synthetic_default_iou_at_least_0_9() {
    let _serial = serial();
    let (s, per) = synthetic(0.0, "synth_default");
    println!(
        "synthetic default: mean IoU {:.3}, worst {:.3}, {} frames; every 10th: {:?}",
        s.mean(),
        s.worst,
        s.frames,
        per.iter()
            .step_by(10)
            .map(|v| (v * 100.0).round())
            .collect::<Vec<_>>()
    );
    assert!(s.mean() >= 0.9, "mean IoU {:.3}", s.mean());
}

#[test]
fn synthetic_noise_4_iou_at_least_0_9() {
    let _serial = serial();
    let (s, _) = synthetic(4.0, "synth_noise4");
    println!(
        "synthetic noise 4: mean IoU {:.3}, worst {:.3}, {} frames",
        s.mean(),
        s.worst,
        s.frames
    );
    assert!(s.mean() >= 0.9, "mean IoU {:.3}", s.mean());
}

#[test]
fn davis_dance_twirl_iou_is_measured() {
    let _serial = serial();
    let dir = real().join("davis_dance-twirl");
    if !dir.is_dir() {
        eprintln!("skipped: {} is absent", dir.display());
        return;
    }
    let fps = Fps::new(30, 1).expect("fps");
    let src = ImageDirSource::open(&dir.join("frames"), fps).expect("frames");
    let masks = ImageDirSource::open(&dir.join("masks"), fps).expect("masks");
    let files: Vec<PathBuf> = masks.files().to_vec();
    let (s, per) = run(
        src,
        |i, m| {
            let Some(f) = files.get(i) else { return false };
            let img = image::open(f).expect("mask").into_luma8();
            for (d, p) in m.iter_mut().zip(img.pixels()) {
                *d = u8::from(p.0[0] > 127);
            }
            true
        },
        overlay_dir("davis_dance-twirl").as_deref(),
    );
    println!(
        "DAVIS dance-twirl: mean IoU {:.3}, worst {:.3}, {} frames; every 10th: {:?}",
        s.mean(),
        s.worst,
        s.frames,
        per.iter()
            .step_by(10)
            .map(|v| (v * 100.0).round())
            .collect::<Vec<_>>()
    );
    assert!(s.frames > 0);
}

#[test]
fn real_clips_run_and_write_overlays() {
    let _serial = serial();
    for name in ["jumping_jacks_a", "taiji_hybrik", "bicep_curl"] {
        let dir = real().join(name).join("frames");
        if !dir.is_dir() {
            eprintln!("skipped: {} is absent", dir.display());
            continue;
        }
        let src = ImageDirSource::open(&dir, Fps::new(30, 1).expect("fps")).expect("frames");
        let (s, _) = run(src, |_, _| false, overlay_dir(name).as_deref());
        assert_eq!(s.frames, 0);
        println!("{name}: ran");
    }
}

#[test]
fn step_does_not_allocate() {
    let _serial = serial();
    let opts = SynthOptions {
        noise: 4.0,
        ..SynthOptions::default()
    };
    let mut scene = SyntheticScene::new(&opts).expect("scene");
    let fmt = scene.format();
    let (w, h) = (fmt.width as usize, fmt.height as usize);
    let down = Downscaler::new(w, h, w, h);
    let mut buf = FrameBuf::new(fmt);
    let mut frames = Vec::new();
    for _ in 0..40 {
        scene.read_frame(&mut buf).expect("frame").expect("a frame");
        let mut work = down.new_frame(true);
        down.downscale_mut(&buf, &mut work);
        frames.push(work);
    }
    let mut fg = Foreground::new(w, h, ForegroundParams::default());
    let mut out = ForegroundFrame::new(w, h);
    fg.learn_idle(&frames[0]);
    let before = kinogram_sim::heap::total_allocated_bytes();
    for f in &frames {
        fg.step(f, &mut out);
    }
    fg.learn_idle(&frames[1]);
    let allocated = kinogram_sim::heap::total_allocated_bytes() - before;
    assert_eq!(
        allocated, 0,
        "step / learn_idle allocated {allocated} bytes"
    );
}

/// Not gated: IoU on other synthetic variants, for the record.
/// `cargo test --release -p kinogram-sim --test foreground -- --ignored --nocapture`
#[test]
#[ignore = "informative, slow"]
fn synthetic_variants_are_measured() {
    let _serial = serial();
    let variants: [(&str, SynthOptions); 6] = [
        (
            "seed 1",
            SynthOptions {
                seed: 1,
                ..SynthOptions::default()
            },
        ),
        (
            "seed 2",
            SynthOptions {
                seed: 2,
                ..SynthOptions::default()
            },
        ),
        (
            "lead_in 2 s",
            SynthOptions {
                lead_in: 2.0,
                ..SynthOptions::default()
            },
        ),
        (
            "two people",
            SynthOptions {
                people: 2,
                ..SynthOptions::default()
            },
        ),
        (
            "clutter",
            SynthOptions {
                clutter: true,
                ..SynthOptions::default()
            },
        ),
        (
            "shake 2",
            SynthOptions {
                shake: 2.0,
                ..SynthOptions::default()
            },
        ),
    ];
    for (name, opts) in variants {
        let scene = SyntheticScene::new(&opts).expect("scene");
        let truth_scene = SyntheticScene::new(&opts).expect("scene");
        let (s, _) = run(
            scene,
            |i, m| {
                truth_scene.render_mask(i, m);
                true
            },
            None,
        );
        println!(
            "synthetic {name}: mean IoU {:.3}, worst {:.3}",
            s.mean(),
            s.worst
        );
    }
}
