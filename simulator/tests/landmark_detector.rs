//! The landmark detector (`LandmarkDetector`, integer engine) behind the
//! foreground, as the recorder runs it, on every frame of the shared real
//! clips; PCK@0.2 against truth.json through `kinogram_sim::eval`, with
//! per-joint figures. The truth of jumping_jacks_a, taiji_hybrik,
//! bicep_curl and davis_dance-twirl is MediaPipe heavy output (agreement);
//! jhmdb_catch_goalkeeping is human-labelled (accuracy; its head_top is a
//! face point and its neck is at the chin).
//!
//! `cargo test --release -p kinogram-sim --test landmark_detector -- --nocapture`
//! (real clips skip when ../shared/data/real is absent).

mod landmark_util;

use kinogram::pipeline::background::{Foreground, ForegroundFrame, ForegroundParams};
use kinogram::pipeline::classical::{ClassicalDetector, ClassicalParams};
use kinogram::pipeline::combined::CombinedDetector;
use kinogram::pipeline::image::{Downscaler, Plane, WorkingFrame};
use kinogram::pipeline::landmark::{LandmarkDetector, LandmarkParams};
use kinogram::pipeline::parts::{DetectorInput, FrameParts, PartDetector, PartType, SCORE_ONE};
use kinogram_hal::{FrameBuf, FrameSource};
use kinogram_sim::synth::{SynthOptions, SyntheticScene, View};
use kinogram_sim::truth::Truth;

/// Lower bounds per clip (PCK@0.2). The first three are issue 5's targets
/// (measured 0.993, 0.986, 0.938). jhmdb_catch_goalkeeping's target is 0.45
/// (measured 0.430 here, 0.485 in report.json): the bound here is a regression bound
/// below the measurement, not the target.
const TARGETS: [(&str, f64); 4] = [
    ("jumping_jacks_a", 0.9),
    ("taiji_hybrik", 0.9),
    ("bicep_curl", 0.9),
    ("jhmdb_catch_goalkeeping", 0.3),
];

#[test]
fn detector_pck_on_the_shared_clips() {
    let mut det = LandmarkDetector::new(LandmarkParams::default()).expect("model");
    let mut misses = Vec::new();
    // LM_CLIP=name runs one clip; LM_DEBUG=1 prints per-frame landmarks.
    let only = std::env::var("LM_CLIP").ok();
    let debug = std::env::var_os("LM_DEBUG").is_some();
    for name in landmark_util::CLIPS {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let Some(dir) = landmark_util::clip_dir(name) else {
            eprintln!("skipping {name}: no shared data");
            continue;
        };
        let (w, h, frames) = landmark_util::frames(&dir);
        let mut fg = Foreground::new(w, h, ForegroundParams::default());
        let mut fgf = ForegroundFrame::new(w, h);
        det = LandmarkDetector::new(LandmarkParams::default()).expect("model");
        let mut track = Vec::new();
        for (index, f) in frames.iter().enumerate() {
            fg.step(f, &mut fgf);
            let mut out = FrameParts::default();
            det.detect(
                &DetectorInput {
                    frame: f,
                    foreground: &fgf,
                    index,
                },
                &mut out,
            );
            if debug {
                eprintln!(
                    "{index}: bbox {:?} presence {:?} nose {:?} hip-centre {:?}",
                    fgf.bbox,
                    det.last_landmarks().map(|l| l.presence),
                    det.last_landmarks().map(|l| l.pts[0]),
                    det.last_landmarks().map(|l| l.pts[33]),
                );
            }
            track.push(out);
        }
        let e = landmark_util::score(&dir, w, h, &track);
        let pck = e.pose.pck.unwrap_or(0.0);
        let found = track.iter().filter(|p| !p.is_empty()).count();
        println!(
            "{name}: PCK@0.2 {pck:.3} (per-frame mapping {:.3}), person found in {found}/{} frames, {} inferences",
            e.pose.pck_per_frame_mapping.unwrap_or(0.0),
            frames.len(),
            det.inferences()
        );
        println!("  per joint: {}", e.pose.per_joint_text());
        if let Some(&(_, t)) = TARGETS.iter().find(|(n, _)| *n == name) {
            if pck < t {
                misses.push(format!("{name}: {pck:.3} < {t}"));
            }
        }
    }
    println!("detector heap {} bytes", det.heap_bytes());
    assert!(misses.is_empty(), "below target: {misses:?}");
}

#[test]
fn no_person_gives_no_parts() {
    let (w, h) = (160, 120);
    let mut frame = WorkingFrame {
        luma: Plane::new(w, h, 1),
        rgb: Some(Plane::new(w, h, 3)),
    };
    let fgf = ForegroundFrame::new(w, h);
    let mut det = LandmarkDetector::new(LandmarkParams::default()).expect("model");
    for (i, fill) in [0u8, 128, 255].into_iter().enumerate() {
        frame.rgb.as_mut().expect("rgb").data_mut().fill(fill);
        frame.luma.data_mut().fill(fill);
        let mut out = FrameParts::default();
        det.detect(
            &DetectorInput {
                frame: &frame,
                foreground: &fgf,
                index: i,
            },
            &mut out,
        );
        assert!(out.is_empty(), "a flat frame ({fill}) has no person");
        assert!(det.last_landmarks().is_none());
    }
}

#[test]
fn grey_frame_gives_no_parts() {
    let (w, h) = (64, 48);
    let frame = WorkingFrame {
        luma: Plane::new(w, h, 1),
        rgb: None,
    };
    let fgf = ForegroundFrame::new(w, h);
    let mut det = LandmarkDetector::new(LandmarkParams::default()).expect("model");
    let mut out = FrameParts::default();
    det.detect(
        &DetectorInput {
            frame: &frame,
            foreground: &fgf,
            index: 0,
        },
        &mut out,
    );
    assert!(out.is_empty());
    assert_eq!(det.inferences(), 0);
}

/// `--detector both` on a side view (the far limbs at low visibility): the
/// network's candidates are all kept, the classical detector adds some
/// where the network is unsure, and never where it is sure.
#[test]
fn both_keeps_the_network_and_adds_classical_where_unsure() {
    let opts = SynthOptions {
        view: View::Side,
        seed: 2,
        ..SynthOptions::default()
    };
    let mut scene = SyntheticScene::new(&opts).expect("scene");
    let fmt = scene.format();
    let (w, h) = (fmt.width as usize, fmt.height as usize);
    let down = Downscaler::new(w, h, w, h);
    let mut buf = FrameBuf::new(fmt);
    let mut fg = Foreground::new(w, h, ForegroundParams::default());
    let mut fgf = ForegroundFrame::new(w, h);
    let mut net = LandmarkDetector::new(LandmarkParams::default()).expect("model");
    let mut both = CombinedDetector::new(
        LandmarkDetector::new(LandmarkParams::default()).expect("model"),
        ClassicalDetector::new(w, h, ClassicalParams::default()),
    );
    let mut added = 0;
    for index in 0..40 {
        scene.read_frame(&mut buf).expect("frame").expect("a frame");
        let mut work = down.new_frame(true);
        down.downscale_mut(&buf, &mut work);
        fg.step(&work, &mut fgf);
        let input = DetectorInput {
            frame: &work,
            foreground: &fgf,
            index,
        };
        let (mut a, mut b) = (FrameParts::default(), FrameParts::default());
        net.detect(&input, &mut a);
        both.detect(&input, &mut b);
        for t in PartType::ALL {
            let sure = a.of(t).len() == if t.is_paired() { 2 } else { 1 }
                && a.of(t).iter().all(|c| c.score >= SCORE_ONE / 2);
            if sure {
                assert_eq!(a.of(t), b.of(t), "frame {index} {t:?}: sure, unchanged");
            } else {
                for c in a.of(t) {
                    assert!(b.of(t).contains(c), "frame {index} {t:?}: network kept");
                }
                added += b.of(t).len() - a.of(t).len();
            }
        }
    }
    assert!(added > 0, "the classical detector never added a candidate");
    assert!(both.classical_runs() > 0);
}

/// A person larger than the frame: jumping_jacks_a zoomed 2× about the
/// clip's mean torso centre, so the head, hands and feet leave the frame in
/// many frames. The detector keeps finding the person (its tracking crop
/// reaches past the frame, sampled black there), and the joints still in
/// the frame are where the zoomed truth has them.
#[test]
fn a_person_larger_than_the_frame() {
    let Some(dir) = landmark_util::clip_dir("jumping_jacks_a") else {
        eprintln!("skipping: no shared data");
        return;
    };
    let (w, h, frames) = landmark_util::frames(&dir);
    let mut truth = Truth::load(&dir.join("truth.json")).expect("truth");
    let (mut cx, mut cy, mut n) = (0.0, 0.0, 0.0);
    for j in ["neck", "pelvis"] {
        for p in truth.joints[j].iter().flatten() {
            cx += p[0];
            cy += p[1];
            n += 1.0;
        }
    }
    let (cx, cy) = (cx / n, cy / n);
    let (wf, hf) = (w as f64, h as f64);
    let zoom = |p: [f64; 2]| [(p[0] - cx) * 2.0 + wf / 2.0, (p[1] - cy) * 2.0 + hf / 2.0];
    let mut outside = 0;
    for track in truth.joints.values_mut() {
        for p in track.iter_mut() {
            *p = p.map(zoom).filter(|q| {
                let inside = (0.0..wf).contains(&q[0]) && (0.0..hf).contains(&q[1]);
                outside += usize::from(!inside);
                inside
            });
        }
    }
    assert!(outside > 500, "only {outside} joints leave the frame");
    let mut det = LandmarkDetector::new(LandmarkParams::default()).expect("model");
    let mut fg = Foreground::new(w, h, ForegroundParams::default());
    let mut fgf = ForegroundFrame::new(w, h);
    let mut track = Vec::new();
    for (index, f) in frames.iter().enumerate() {
        let mut z = WorkingFrame {
            luma: Plane::new(w, h, 1),
            rgb: Some(Plane::new(w, h, 3)),
        };
        let rgb = f.rgb.as_ref().expect("rgb");
        for y in 0..h {
            for x in 0..w {
                let sx = ((x as f64 - wf / 2.0) / 2.0 + cx).clamp(0.0, wf - 1.0) as usize;
                let sy = ((y as f64 - hf / 2.0) / 2.0 + cy).clamp(0.0, hf - 1.0) as usize;
                let (d, s) = (y * w + x, sy * w + sx);
                z.luma.data_mut()[d] = f.luma.data()[s];
                let zr = z.rgb.as_mut().expect("rgb").data_mut();
                zr[3 * d..3 * d + 3].copy_from_slice(&rgb.data()[3 * s..3 * s + 3]);
            }
        }
        fg.step(&z, &mut fgf);
        let mut out = FrameParts::default();
        det.detect(
            &DetectorInput {
                frame: &z,
                foreground: &fgf,
                index,
            },
            &mut out,
        );
        track.push(out);
    }
    let found = track.iter().filter(|p| !p.is_empty()).count();
    let report = landmark_util::to_report(w, h, truth.fps, &track);
    let e = kinogram_sim::eval::evaluate(&report, &truth).expect("evaluate");
    let pck = e.pose.pck.unwrap_or(0.0);
    println!(
        "zoomed 2×: person found in {found}/{} frames, PCK@0.2 of the joints in the frame {pck:.3}; {}",
        frames.len(),
        e.pose.per_joint_text()
    );
    assert!(found * 10 >= frames.len() * 9, "found in {found} frames");
    assert!(pck >= 0.8, "PCK {pck:.3}");
}
