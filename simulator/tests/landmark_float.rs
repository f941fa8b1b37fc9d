//! The float reference interpreter of the landmark network
//! (`kinogram::nnref`, feature `nn-reference`) on the shared real clips,
//! each frame letterboxed whole to 256×256, scored with PCK@0.2 against the
//! clips' truth. The truth of jumping_jacks_a, taiji_hybrik, bicep_curl and
//! davis_dance-twirl is MediaPipe *heavy* output (so this is agreement with a
//! bigger model, not accuracy); jhmdb_catch_goalkeeping has human labels.
//!
//! `cargo test --release -p kinogram-sim --test landmark_float -- --nocapture`
//! (skips when ../shared/data/real is absent).

mod landmark_util;

use kinogram::nnref::{sigmoid, FloatNet};
use kinogram::pipeline::landmark::{parts_from_landmarks, Landmarks, N_LANDMARKS};
use kinogram::pipeline::nn::crop::{Crop, CROP};
use kinogram::pipeline::nn::LITE_TFLITE;
use kinogram::pipeline::parts::{FrameParts, SCORE_ONE};

/// Landmarks of the float network's raw output through `crop`.
pub fn float_landmarks(crop: &Crop, raw: &[f32], flag: f32) -> Landmarks {
    let mut l = Landmarks::default();
    for k in 0..N_LANDMARKS {
        let q = |v: f32| (v * 256.0).round() as i32;
        l.pts[k] = crop.to_frame(q(raw[5 * k]), q(raw[5 * k + 1]), 8);
        l.vis[k] = (sigmoid(raw[5 * k + 3]) * f32::from(SCORE_ONE)) as u16;
    }
    l.presence = (flag * f32::from(SCORE_ONE)) as u16;
    l
}

#[test]
fn float_reference_agrees_with_mediapipe_heavy() {
    let mut net = FloatNet::new("pose_landmark_lite.tflite", LITE_TFLITE).expect("model");
    let mut crop_rgb = vec![0u8; CROP * CROP * 3];
    let mut ran = 0;
    for name in landmark_util::CLIPS {
        let Some(dir) = landmark_util::clip_dir(name) else {
            eprintln!("skipping {name}: no shared data");
            continue;
        };
        let (w, h, frames) = landmark_util::frames(&dir);
        let crop = Crop::letterbox(w, h);
        let mut track = Vec::new();
        let mut presence = 0.0;
        for f in &frames {
            crop.sample_mut(f.rgb.as_ref().expect("rgb"), &mut crop_rgb);
            let (raw, flag) = net.run(&crop_rgb);
            presence += flag;
            let mut fp = FrameParts::default();
            parts_from_landmarks(&float_landmarks(&crop, &raw, flag), &mut fp);
            track.push(fp);
        }
        let e = landmark_util::score(&dir, w, h, &track);
        let pck = e.pose.pck.unwrap_or(0.0);
        println!(
            "{name}: float lite, letterboxed whole frame: PCK@0.2 {pck:.3} over {} joints, mean presence {:.3}",
            e.pose.n_joints_counted,
            presence / frames.len() as f32
        );
        if name == "jumping_jacks_a" {
            assert!(pck > 0.6, "{name}: PCK {pck}");
        }
        ran += 1;
    }
    if ran == 0 {
        eprintln!("no shared clips: skipped");
    }
}
