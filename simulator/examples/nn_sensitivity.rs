//! Which layers of the landmark network need more than 8-bit weights:
//! fake-quantises (in float) the weights of one class of layers to 8 bits
//! per output channel and prints the mean landmark shift in crop pixels
//! over frames 5, 15, ..., 75 of jumping_jacks_a.
//!
//! `cargo run --release -p kinogram-sim --example nn_sensitivity`

use kinogram::nnref::FloatNet;
use kinogram::pipeline::nn::crop::CROP;
use kinogram::pipeline::nn::tflite::OpKind;
use kinogram::pipeline::nn::LITE_TFLITE;

mod nnlab;

/// Which layers to fake-quantise: (op index, kind, taps, output rows).
type Pick = dyn Fn(usize, &OpKind, usize, usize) -> bool;

fn fake_quant(net: &mut FloatNet, pick: &Pick) {
    let ops = net.ops.clone();
    for (i, op) in ops.iter().enumerate() {
        let dw = matches!(op.kind, OpKind::DepthwiseConv2d { .. });
        if !matches!(op.kind, OpKind::Conv2d { .. }) && !dw {
            continue;
        }
        let k = net.shapes[op.inputs[1]][1] * net.shapes[op.inputs[1]][2];
        if !pick(i, &op.kind, k, net.hwc(op.output).0) {
            continue;
        }
        let oc = net.hwc(op.output).2;
        let w = net.consts[op.inputs[1]].as_mut().expect("w");
        nnlab::round_per_channel(w, oc, dw, 127.0);
    }
}

fn main() -> anyhow::Result<()> {
    let base = FloatNet::new("lite", LITE_TFLITE)?;
    let dir = kinogram_sim::shared_dir().join("data/real/jumping_jacks_a/frames");
    let mut crops = Vec::new();
    nnlab::each_frame(&dir, 10, 5, 80, |_, work| {
        let mut buf = vec![0u8; CROP * CROP * 3];
        nnlab::letterboxed(work, &mut buf);
        crops.push(buf);
        Ok(())
    })?;
    let mut b = base.clone();
    let refs: Vec<Vec<f32>> = crops.iter().map(|c| b.run(c).0).collect();
    let n_ops = base.ops.len();
    let _ = n_ops;
    let classes: Vec<(&str, Box<Pick>)> = vec![
        ("all but heads", Box::new(|_, _, k, _| k != 4)),
        ("output >= 8 rows", Box::new(|_, _, k, h| k != 4 && h >= 8)),
        (
            "output >= 16 rows",
            Box::new(|_, _, k, h| k != 4 && h >= 16),
        ),
        (
            "output >= 32 rows",
            Box::new(|_, _, k, h| k != 4 && h >= 32),
        ),
    ];
    for (name, pick) in &classes {
        let mut net = base.clone();
        fake_quant(&mut net, pick.as_ref());
        let mut d = 0.0f64;
        for (c, r) in crops.iter().zip(&refs) {
            let (q, _) = net.run(c);
            for k in 0..33 {
                let dx = f64::from(q[5 * k] - r[5 * k]);
                let dy = f64::from(q[5 * k + 1] - r[5 * k + 1]);
                d += (dx * dx + dy * dy).sqrt();
            }
        }
        println!("{name}: {:.3} px", d / (33 * crops.len()) as f64);
    }
    Ok(())
}
