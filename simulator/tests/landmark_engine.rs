//! The landmark network on every frame of the shared real clips, each frame
//! letterboxed whole to 256×256:
//!
//! - the float reference (`kinogram::nnref`, feature `nn-reference`) scored
//!   with PCK@0.2 against the clips' truth. The truth of jumping_jacks_a,
//!   taiji_hybrik, bicep_curl and davis_dance-twirl is MediaPipe *heavy*
//!   output (agreement with a bigger model, not accuracy);
//!   jhmdb_catch_goalkeeping has human labels (accuracy);
//! - the integer engine against the float one: mean landmark distance in
//!   256-px crop space over the 33 body landmarks, and visibility agreement
//!   (both sides of 0.5). The gate, ≤ 1.5 px and ≥ 98 % over all
//!   frames, is asserted: measured 0.405 px mean (jumping_jacks_a 0.25,
//!   taiji_hybrik 0.34, bicep_curl 0.44, jhmdb 0.92, davis 0.71; worst
//!   frame 2.89) and 99.61 % visibility agreement, with the 12-bit weights
//!   (3.37 px and 96.5 % with 8-bit ones). The full network
//!   (`LM_MODEL=full`): 0.861 px mean (worst frame 6.79), 98.76 %.
//!
//! `cargo test --release -p kinogram-sim --test landmark_engine -- --ignored --nocapture`
//! (skips when ../shared/data/real is absent; about 5 minutes, the float
//! reference is slow, so CI leaves it out). `LM_MODEL=full` measures the
//! full network instead.

mod landmark_util;

use kinogram::nnref::{landmarks_of, sigmoid, FloatNet};
use kinogram::pipeline::landmark::{parts_from_landmarks, N_LANDMARKS};
use kinogram::pipeline::nn::crop::{Crop, CROP};
use kinogram::pipeline::nn::engine::sigmoid_q15;
use kinogram::pipeline::nn::Net;
use kinogram::pipeline::parts::FrameParts;

#[test]
#[ignore = "a measurement of about 5 minutes (the float reference is slow): run with --ignored"]
fn float_reference_and_integer_engine_on_the_shared_clips() {
    // LM_MODEL=full measures the full network instead of lite.
    let model = match std::env::var("LM_MODEL").as_deref() {
        Ok("full") => Net::Full,
        _ => Net::Lite,
    };
    let (name, bytes) = model.tflite();
    let mut net = FloatNet::new(name, bytes).expect("model");
    let mut eng = model.engine().expect("quantised model");
    println!(
        "{model:?} integer engine: arena {} bytes, heap {} bytes",
        eng.arena_bytes(),
        eng.heap_bytes()
    );
    let mut crop_rgb = vec![0u8; CROP * CROP * 3];
    let (mut dist, mut n_pts, mut agree, mut n_vis, mut worst) =
        (0.0f64, 0usize, 0usize, 0usize, 0.0f64);
    let mut frames_run = 0;
    for name in landmark_util::CLIPS {
        let Some(dir) = landmark_util::clip_dir(name) else {
            eprintln!("skipping {name}: no shared data");
            continue;
        };
        let (w, h, frames) = landmark_util::frames(&dir);
        let crop = Crop::letterbox(w, h);
        let mut track = Vec::new();
        let (mut cd, mut cn) = (0.0f64, 0usize);
        for f in &frames {
            crop.sample_mut(f.rgb.as_ref().expect("rgb"), &mut crop_rgb);
            let (raw, flag) = net.run(&crop_rgb);
            eng.run(&crop_rgb);
            let q = eng.landmarks();
            let mut frame_d = 0.0;
            for k in 0..N_LANDMARKS {
                let dx = f64::from(q[5 * k]) / 256.0 - f64::from(raw[5 * k]);
                let dy = f64::from(q[5 * k + 1]) / 256.0 - f64::from(raw[5 * k + 1]);
                let d = (dx * dx + dy * dy).sqrt();
                frame_d += d;
                let fv = sigmoid(raw[5 * k + 3]) > 0.5;
                let iv = sigmoid_q15(q[5 * k + 3]) > 16384;
                agree += usize::from(fv == iv);
                n_vis += 1;
            }
            let fp_flag = flag > 0.5;
            let ip_flag = sigmoid_q15(eng.pose_flag()) > 16384;
            agree += usize::from(fp_flag == ip_flag);
            n_vis += 1;
            worst = worst.max(frame_d / N_LANDMARKS as f64);
            cd += frame_d;
            cn += N_LANDMARKS;
            let mut fp = FrameParts::default();
            parts_from_landmarks(&landmarks_of(&crop, &raw, flag), &mut fp);
            track.push(fp);
        }
        dist += cd;
        n_pts += cn;
        frames_run += frames.len();
        let e = landmark_util::score(&dir, w, h, &track);
        let pck = e.pose.pck.unwrap_or(0.0);
        println!(
            "{name}: float PCK@0.2 {pck:.3} ({} joints); int vs float {:.3} px mean",
            e.pose.n_joints_counted,
            cd / cn.max(1) as f64
        );
        if name == "jumping_jacks_a" {
            assert!(pck > 0.6, "{name}: PCK {pck}");
        }
    }
    if frames_run == 0 {
        eprintln!("no shared clips: skipped");
        return;
    }
    let mean = dist / n_pts as f64;
    let vis = agree as f64 / n_vis as f64;
    println!(
        "int vs float over {frames_run} frames: mean {mean:.3} px (worst frame {worst:.3}), visibility agreement {:.2} %",
        100.0 * vis
    );
    assert!(
        mean <= 1.5,
        "{model:?}: mean landmark difference {mean} px (gate 1.5; lite measured 0.405)"
    );
    assert!(
        vis >= 0.98,
        "{model:?}: visibility agreement {vis} (gate 0.98; lite measured 0.9961)"
    );
}
