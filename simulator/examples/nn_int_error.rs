//! Where the integer landmark engine departs from the float reference:
//! runs both on every STEP-th frame of the shared real clips (letterboxed
//! whole) and prints
//!
//! - per clip: the int-vs-float landmark distance (33 body landmarks, 256-px
//!   crop space), and the same for the float net with only its weights
//!   rounded as the quantiser rounds them (12 bits per output channel, 16
//!   bits in the layers the quantiser widens);
//! - per operator: the relative RMS error of the integer tensor against the
//!   float one, and the landmark distance when the integer engine runs up to
//!   that operator and the float net takes over from there (`hybrid`): the
//!   steps of that curve are the layers where the error enters.
//!
//! The quantised model is rebuilt from the calibration cache, so the figures
//! are those of the model that `quantise_landmark` writes from it.
//!
//! `KINOGRAM_CALIB_CACHE=/tmp/calib.json cargo run --release -p kinogram-sim
//! --example nn_int_error [STEP=8] [HYBRID_EVERY=1]`
#![allow(clippy::cast_precision_loss, clippy::cast_possible_truncation)]

use std::path::PathBuf;

use kinogram::nnref::quantise::{quantise_mapped, Calibration, WEIGHT_MAX, WIDE_BELOW_ROWS};
use kinogram::nnref::FloatNet;
use kinogram::pipeline::nn::crop::CROP;
use kinogram::pipeline::nn::engine::Engine;
use kinogram::pipeline::nn::tflite::OpKind;
use kinogram::pipeline::nn::LITE_TFLITE;

mod nnlab;

fn px(a: &[f32], b: &[f32]) -> f64 {
    (0..33)
        .map(|k| {
            let dx = f64::from(a[5 * k] - b[5 * k]);
            let dy = f64::from(a[5 * k + 1] - b[5 * k + 1]);
            (dx * dx + dy * dy).sqrt()
        })
        .sum::<f64>()
        / 33.0
}

/// The float net with its conv weights rounded as the quantiser does.
fn weights_rounded(base: &FloatNet) -> FloatNet {
    weights_rounded_with(base, &|_, _, _| None)
}

/// Per conv op (index, output rows, depthwise): `Some(max |q|)` overrides
/// the quantiser's choice, `Some(0.0)` keeps float.
type Choose = dyn Fn(usize, usize, bool) -> Option<f32>;

/// [`weights_rounded`] with some layers' weight ranges chosen by `choose`.
fn weights_rounded_with(base: &FloatNet, choose: &Choose) -> FloatNet {
    let mut net = base.clone();
    let heads: Vec<usize> = [net.landmarks, net.pose_flag]
        .iter()
        .filter_map(|&t| {
            let mut t = t;
            loop {
                let op = net.ops.iter().find(|o| o.output == t)?;
                match op.kind {
                    OpKind::Reshape | OpKind::Logistic => t = op.inputs[0],
                    _ => return Some(t),
                }
            }
        })
        .collect();
    for (i, op) in base.ops.clone().into_iter().enumerate() {
        let dw = matches!(op.kind, OpKind::DepthwiseConv2d { .. });
        if !matches!(op.kind, OpKind::Conv2d { .. }) && !dw {
            continue;
        }
        let (oh, _, oc) = net.hwc(op.output);
        let qmax = if heads.contains(&op.output) || oh < WIDE_BELOW_ROWS {
            32767.0
        } else {
            choose(i, oh, dw).unwrap_or(WEIGHT_MAX as f32)
        };
        if qmax == 0.0 {
            continue;
        }
        let w = net.consts[op.inputs[1]].as_mut().expect("weights");
        nnlab::round_per_channel(w, oc, dw, qmax);
    }
    net
}

/// Float-only sweep: the landmark shift of weight roundings.
fn sweep(step: usize) -> anyhow::Result<()> {
    let mut net = FloatNet::new("pose_landmark_lite.tflite", LITE_TFLITE)?;
    let mut crops = Vec::new();
    for (clip, dir) in nnlab::clip_dirs() {
        nnlab::each_frame(&dir, step, 0, usize::MAX, |_, work| {
            let mut buf = vec![0u8; CROP * CROP * 3];
            nnlab::letterboxed(work, &mut buf);
            let (raw, _) = net.run(&buf);
            crops.push((clip, buf, raw));
            Ok(())
        })?;
    }
    let score = |n: &FloatNet| -> f64 {
        let mut n = n.clone();
        crops
            .iter()
            .map(|(_, c, r)| px(&n.run(c).0, r))
            .sum::<f64>()
            / crops.len() as f64
    };
    println!("{} crops", crops.len());
    let mode = std::env::args().nth(2).unwrap_or_default();
    if mode == "bits" {
        for q in [127.0, 255.0, 511.0, 2047.0] {
            let n = weights_rounded_with(&net, &move |_, _, _| Some(q));
            println!("all at max {q}: {:.3} px", score(&n));
        }
        for (name, f) in [
            (
                "dw at 16",
                Box::new(|_, _, dw: bool| dw.then_some(32767.0f32)) as Box<Choose>,
            ),
            (
                "conv at 16",
                Box::new(|_, _, dw: bool| (!dw).then_some(32767.0f32)),
            ),
            (
                "rows<=8 at 16",
                Box::new(|_, h: usize, _| (h <= 8).then_some(32767.0f32)),
            ),
            (
                "rows<=16 at 16",
                Box::new(|_, h: usize, _| (h <= 16).then_some(32767.0f32)),
            ),
            (
                "rows<=32 at 16",
                Box::new(|_, h: usize, _| (h <= 32).then_some(32767.0f32)),
            ),
            (
                "rows>=64 at 16",
                Box::new(|_, h: usize, _| (h >= 64).then_some(32767.0f32)),
            ),
            (
                "rows>=128 at 16",
                Box::new(|_, h: usize, _| (h >= 128).then_some(32767.0f32)),
            ),
        ] {
            let n = weights_rounded_with(&net, f.as_ref());
            println!("{name}: {:.3} px", score(&n));
        }
    } else {
        // Each layer alone at 8 bits, the rest float.
        for (i, op) in net.ops.iter().enumerate() {
            let dw = matches!(op.kind, OpKind::DepthwiseConv2d { .. });
            if !matches!(op.kind, OpKind::Conv2d { .. }) && !dw {
                continue;
            }
            let (oh, ow, oc) = net.hwc(op.output);
            if oh < WIDE_BELOW_ROWS {
                continue;
            }
            let n =
                weights_rounded_with(&net, &move |j, _, _| Some(if j == i { 127.0 } else { 0.0 }));
            let ws = &net.shapes[op.inputs[1]];
            println!(
                "layer {i} {} {oh}x{ow}x{oc} k{}x{} cin {}: {:.3} px",
                if dw { "dw" } else { "conv" },
                ws[1],
                ws[2],
                net.hwc(op.inputs[0]).2,
                score(&n)
            );
        }
    }
    let _ = &mut net;
    Ok(())
}

fn main() -> anyhow::Result<()> {
    if std::env::args().nth(1).as_deref() == Some("sweep") {
        let step = std::env::args()
            .nth(3)
            .map_or(Ok(16), |s| s.parse())
            .unwrap_or(16);
        return sweep(step);
    }
    let step: usize = std::env::args()
        .nth(1)
        .map_or(Ok(8), |s| s.parse())
        .unwrap_or(8);
    let hybrid_every: usize = std::env::args()
        .nth(2)
        .map_or(Ok(1), |s| s.parse())
        .unwrap_or(1);
    let cache = std::env::var_os("KINOGRAM_CALIB_CACHE")
        .map(PathBuf::from)
        .ok_or_else(|| anyhow::anyhow!("set KINOGRAM_CALIB_CACHE to the calibration cache"))?;
    let mut net = FloatNet::new("pose_landmark_lite.tflite", LITE_TFLITE)?;
    let mut cal = Calibration::new(&net);
    cal.max_abs = serde_json::from_str(&std::fs::read_to_string(&cache)?)?;
    cal.frames = 1;
    let (model, map) = quantise_mapped(&net, &cal).map_err(|e| anyhow::anyhow!(e))?;
    let same = model.to_bytes() == kinogram::pipeline::nn::LITE_KGQ;
    println!("model from the cache equals the vendored .kgq: {same}");
    let mut eng = Engine::new(model)?;
    let mut wnet = weights_rounded(&net);
    let nq = map.iter().flatten().map(|&(q, _)| usize::from(q) + 1).max();
    let mut rev = vec![(usize::MAX, 0.0f64); nq.unwrap_or(0)];
    for (ft, m) in map.iter().enumerate() {
        if let Some((q, s)) = *m {
            rev[usize::from(q)] = (ft, s);
        }
    }
    let n_ops = eng.op_count();
    // Per op: Σ err², Σ f², saturated count, hybrid px sum, hybrid frames.
    let mut err2 = vec![0.0f64; n_ops];
    let mut f2 = vec![0.0f64; n_ops];
    let mut sat = vec![0usize; n_ops];
    let mut hyb = vec![0.0f64; n_ops];
    let mut hyb_n = vec![0usize; n_ops];
    let mut buf = vec![0u8; CROP * CROP * 3];
    let (mut all_i, mut all_w, mut all_n) = (0.0, 0.0, 0usize);
    for (clip, dir) in nnlab::clip_dirs() {
        let (mut ci, mut cw, mut cn) = (0.0, 0.0, 0usize);
        nnlab::each_frame(&dir, step, 0, usize::MAX, |_, work| {
            nnlab::letterboxed(work, &mut buf);
            let (raw, _) = net.run(&buf);
            let fvals = net.values.clone();
            let (wraw, _) = wnet.run(&buf);
            eng.load_input(&buf);
            let mut ivals: Vec<(usize, Vec<f32>)> = Vec::new();
            for k in 0..n_ops {
                eng.run_op(k);
                let Some(y) = eng.op_output(k) else { continue };
                let (ft, s) = rev[usize::from(y)];
                let q = eng.tensor(y);
                let f = &fvals[ft];
                let dq: Vec<f32> = q.iter().map(|&v| (f64::from(v) * s) as f32).collect();
                for ((&a, &b), &qi) in dq.iter().zip(f).zip(q) {
                    err2[k] += f64::from(a - b).powi(2);
                    f2[k] += f64::from(b).powi(2);
                    sat[k] += usize::from(qi.unsigned_abs() >= 8191 && (a - b).abs() > 0.0);
                }
                ivals.push((ft, dq));
            }
            let q = eng.landmarks();
            let iraw: Vec<f32> = q.iter().map(|&v| v as f32 / 256.0).collect();
            let d = px(&iraw, &raw);
            let dw = px(&wraw, &raw);
            ci += d;
            cw += dw;
            cn += 1;
            if hybrid_every > 0 && cn % hybrid_every == 0 {
                let mut vi = 0;
                for k in 0..n_ops {
                    if eng.op_output(k).is_none() {
                        continue;
                    }
                    if vi == 0 {
                        net.values.clone_from(&fvals);
                    }
                    // Integer values for ops 0..=k, float after.
                    let (ft, v) = &ivals[vi];
                    net.values[*ft].clone_from(v);
                    vi += 1;
                    if k % 3 != 0 && k + 1 < n_ops {
                        continue;
                    }
                    let mut probe = net.clone();
                    probe.run_after(*ft);
                    hyb[k] += px(&probe.values[probe.landmarks], &raw);
                    hyb_n[k] += 1;
                }
            }
            Ok(())
        })?;
        println!(
            "{clip}: {cn} frames, int vs float {:.3} px, weights-only {:.3} px",
            ci / cn.max(1) as f64,
            cw / cn.max(1) as f64
        );
        all_i += ci;
        all_w += cw;
        all_n += cn;
    }
    println!(
        "all: {all_n} frames, int vs float {:.3} px, weights-only {:.3} px",
        all_i / all_n.max(1) as f64,
        all_w / all_n.max(1) as f64
    );
    println!("op kind shape rel_rms sat hybrid_px");
    for k in 0..n_ops {
        let (label, _) = eng.op_label(k);
        let shape = eng
            .op_shapes(k)
            .map(|(_, y)| format!("{}x{}x{}", y.h, y.w, y.c))
            .unwrap_or_default();
        let h = if hyb_n[k] > 0 {
            format!("{:.3}", hyb[k] / hyb_n[k] as f64)
        } else {
            "-".into()
        };
        println!(
            "{k} {label} {shape} {:.5} {} {h}",
            (err2[k] / f2[k].max(1e-30)).sqrt(),
            sat[k]
        );
    }
    Ok(())
}
