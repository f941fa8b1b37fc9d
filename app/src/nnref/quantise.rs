//! Post-training quantisation of the float landmark network into the
//! integer [`QModel`] the pipeline runs.
//!
//! - Activations: symmetric `i16`, one scale per tensor, the calibrated
//!   maximum |value| at [`ACT_CALIB`] (12 bits + sign), clamped at
//!   [`ACT_MAX`]. The input keeps its bytes (scale 1/255). MAX_POOL and
//!   RESIZE outputs take their input's scale (they only reorder and average).
//! - Weights: symmetric per output channel, max |w| → [`WEIGHT_MAX`]
//!   (12 bits), or 32767 in the layers with fewer than [`WIDE_BELOW_ROWS`]
//!   output rows; stored as `i16`; biases at `s_x · s_w`. A full conv's
//!   channel whose `Σ |q|` would pass [`NARROW_ABS_SUM`] gets a coarser
//!   scale, so the kernels' `i32` dot products stay exact (only the 576-input
//!   projections of the 8×8 block, which otherwise ran 1.8× slower in
//!   `i64`). Tried and dropped: one power-of-two requantisation per layer
//!   (per-tensor `i16` weights, requantised by a rounding shift that
//!   vectorises, 4× faster requantisation in a stand-alone test): 2.9 px
//!   from float, and with the rule "no channel coarser than 10 bits" only
//!   the cheap projection convs qualified and ran slower (their larger
//!   weight sums left the `i32` path).
//! - Requantisation: TFLite's multiplier in `[2^30, 2^31)` and a right
//!   shift, per output channel.
//! - The landmark and pose-flag convolutions become `Head`s writing `i32`
//!   in Q[`OUT_FRAC`]; their RESHAPE and LOGISTIC are left to the caller.
//! - PAD folds into the convolution it feeds.
#![allow(clippy::float_arithmetic)]
#![allow(clippy::needless_range_loop)]

use super::FloatNet;
use crate::pipeline::nn::model::{
    QConv, QHead, QModel, QOp, QTensor, ACT_CALIB, ACT_MAX, OUT_FRAC, VERSION,
};
use crate::pipeline::nn::tflite::{pad_before, Act, OpKind};

/// Layers whose output has fewer rows than this get 16-bit weights.
pub const WIDE_BELOW_ROWS: usize = 8;

/// Largest `Σ |w|` of a 12-bit full conv's output channel: with
/// activations within ±[`ACT_MAX`] every dot product stays below 2^30
/// (`2^30 / 8191` is 131,088; the margin covers the weights' rounding).
pub const NARROW_ABS_SUM: f64 = 130_000.0;

/// Largest |weight| of the other layers: 12 bits with sign. The kernels
/// widen every weight to `i16` anyway (their dot products are `i16 × i16`),
/// so 12 bits cost no time over 8, and they keep every lane's weight sum
/// within `kernels::MAX_LANE_ABS_SUM` for these filters. Measured with the
/// `nn_int_error` example (float net, only the weights rounded, every 16th
/// frame of the shared clips): 3.32 px from float at 127 (8 bits), 1.97
/// at 255, 0.77 at 511, 0.21 at 2047.
pub const WEIGHT_MAX: i32 = 2047;

/// Largest |value| seen per tensor of a [`FloatNet`].
#[derive(Debug, Clone)]
pub struct Calibration {
    /// Per tensor index of the float net.
    pub max_abs: Vec<f32>,
    /// Crops observed.
    pub frames: usize,
}

impl Calibration {
    /// An empty calibration for `net`.
    pub fn new(net: &FloatNet) -> Self {
        Self {
            max_abs: vec![0.0; net.shapes.len()],
            frames: 0,
        }
    }

    /// Runs `net` on one 256×256 RGB crop and widens the ranges; returns
    /// the landmark values and the pose flag, as [`FloatNet::run`].
    pub fn observe(&mut self, net: &mut FloatNet, rgb: &[u8]) -> (Vec<f32>, f32) {
        let m = &mut self.max_abs;
        net.run_observed(rgb, |t, v| {
            let a = v.iter().fold(0.0f32, |a, &x| a.max(x.abs()));
            m[t] = m[t].max(a);
        });
        self.frames += 1;
        (
            net.values[net.landmarks].clone(),
            net.values[net.pose_flag][0],
        )
    }
}

/// `r = mult · 2^−shift` with `mult` in `[2^30, 2^31)`, `shift` in 1..=62.
fn multiplier(r: f64) -> Result<(i32, u8), String> {
    if !(r.is_finite() && r >= 0.0) {
        return Err(format!("bad multiplier {r}"));
    }
    if r == 0.0 {
        return Ok((0, 1));
    }
    let e = r.log2().floor() as i32;
    let mut shift = 30 - e;
    let mut mult = (r * 2f64.powi(shift)).round();
    if mult >= 2f64.powi(31) {
        mult /= 2.0;
        shift -= 1;
    }
    if shift > 62 {
        mult = (r * 2f64.powi(62)).round();
        shift = 62;
    }
    if shift < 1 {
        return Err(format!("multiplier {r} too large"));
    }
    Ok((mult as i32, shift as u8))
}

/// Quantises `net` with the ranges of `cal`.
pub fn quantise(net: &FloatNet, cal: &Calibration) -> Result<QModel, String> {
    quantise_mapped(net, cal).map(|(m, _)| m)
}

/// Per float tensor: its quantised tensor and scale, if the model holds it.
pub type TensorMap = Vec<Option<(u16, f64)>>;

/// [`quantise`], also giving per float tensor its quantised tensor and
/// scale (real value = scale · integer), `None` for tensors the integer
/// model does not hold (constants, folded PADs, the heads' outputs).
pub fn quantise_mapped(net: &FloatNet, cal: &Calibration) -> Result<(QModel, TensorMap), String> {
    let n = net.shapes.len();
    // Float tensor → quantised tensor index; scale of each.
    let mut qid: Vec<Option<u16>> = vec![None; n];
    let mut scale = vec![0.0f64; n];
    let mut tensors = Vec::new();
    let mut add_tensor = |t: usize, qid: &mut Vec<Option<u16>>| -> Result<u16, String> {
        let (h, w, c) = net.hwc(t);
        let dim = |v: usize| u16::try_from(v).map_err(|_| format!("dimension {v}"));
        let id = u16::try_from(tensors.len()).map_err(|_| "too many tensors".to_string())?;
        tensors.push(QTensor {
            h: dim(h)?,
            w: dim(w)?,
            c: dim(c)?,
        });
        qid[t] = Some(id);
        Ok(id)
    };
    add_tensor(net.input, &mut qid)?;
    scale[net.input] = 1.0 / 255.0;
    let calib_scale = |t: usize| {
        let m = f64::from(cal.max_abs[t]);
        if m > 0.0 {
            m / f64::from(ACT_CALIB)
        } else {
            1.0 / f64::from(ACT_CALIB)
        }
    };
    // Head slots: the conv output that reaches each output through
    // RESHAPE / LOGISTIC.
    let producer = |t: usize| net.ops.iter().find(|o| o.output == t);
    let mut head_of = vec![None; n];
    for (slot, out) in [(0u16, net.landmarks), (1, net.pose_flag)] {
        let mut t = out;
        while let Some(op) = producer(t) {
            match op.kind {
                OpKind::Reshape | OpKind::Logistic => t = op.inputs[0],
                OpKind::Conv2d { .. } => {
                    head_of[t] = Some(slot);
                    break;
                }
                _ => return Err(format!("output {slot} is not a convolution")),
            }
        }
    }
    let mut pad_of: Vec<Option<(usize, usize, usize)>> = vec![None; n];
    let mut ops = Vec::new();
    for op in &net.ops {
        let y = op.output;
        match &op.kind {
            OpKind::Pad => {
                let (top, _, left, _) = op.pads;
                pad_of[y] = Some((op.inputs[0], top, left));
            }
            OpKind::Reshape | OpKind::Logistic => {
                if head_of.iter().all(Option::is_none) {
                    return Err("RESHAPE / LOGISTIC away from the outputs".into());
                }
            }
            OpKind::Conv2d {
                padding,
                stride,
                act,
            }
            | OpKind::DepthwiseConv2d {
                padding,
                stride,
                act,
            } => {
                let dw = matches!(op.kind, OpKind::DepthwiseConv2d { .. });
                let (ih, iw, _) = net.hwc(op.inputs[0]);
                let (oh, ow, oc) = net.hwc(y);
                let ws = &net.shapes[op.inputs[1]];
                let (kh, kw) = (ws[1], ws[2]);
                let (mut pt, mut pl) = pad_before(*padding, (ih, iw), (oh, ow), (kh, kw), *stride);
                let mut xin = op.inputs[0];
                if let Some((src, top, left)) = pad_of[xin] {
                    xin = src;
                    pt += top;
                    pl += left;
                }
                let x = qid[xin].ok_or("conv input not quantised")?;
                let sx = scale[xin];
                let w = net.consts[op.inputs[1]]
                    .as_ref()
                    .ok_or("weights not constant")?;
                let zero = vec![0.0f32; oc];
                let b = match op.inputs.get(2) {
                    Some(&t) => net.consts[t].as_ref().ok_or("bias not constant")?,
                    None => &zero,
                };
                let per = w.len() / oc;
                let ch_w = |o: usize| -> Vec<f32> {
                    if dw {
                        (0..kh * kw).map(|t| w[t * oc + o]).collect()
                    } else {
                        w[o * per..(o + 1) * per].to_vec()
                    }
                };
                let head = head_of[y];
                if let Some(slot) = head {
                    if dw || (kh, kw) != (ih, iw) || (pt, pl) != (0, 0) || (oh, ow) != (1, 1) {
                        return Err(format!("head {} is not fully connected", net.names[y]));
                    }
                    let (mut weights, mut bias, mut mult, mut shift) =
                        (vec![0i16; w.len()], Vec::new(), Vec::new(), Vec::new());
                    for o in 0..oc {
                        let cw = &w[o * per..(o + 1) * per];
                        let m = cw.iter().fold(0.0f32, |a, &v| a.max(v.abs()));
                        let sw = if m > 0.0 { f64::from(m) / 32767.0 } else { 1.0 };
                        for (t, &v) in cw.iter().enumerate() {
                            weights[o * per + t] =
                                (f64::from(v) / sw).round().clamp(-32767.0, 32767.0) as i16;
                        }
                        bias.push((f64::from(b[o]) / (sx * sw)).round() as i64);
                        let (mu, sh) = multiplier(sx * sw * f64::from(1u32 << OUT_FRAC))?;
                        mult.push(mu);
                        shift.push(sh);
                    }
                    ops.push(QOp::Head(QHead {
                        x,
                        slot,
                        weights,
                        bias,
                        mult,
                        shift,
                    }));
                    continue;
                }
                let sy = calib_scale(y);
                // 16-bit weights where 8 bits show in the landmarks: the
                // blocks below 8×8 (measured with the nn_sensitivity
                // example: 2.06 px with every layer at 8 bits, 1.08 px with
                // these at 16).
                let wide = oh < WIDE_BELOW_ROWS;
                let qmax = if wide { 32767.0 } else { f64::from(WEIGHT_MAX) };
                let mut qw16 = vec![0i16; w.len()];
                let (mut bias, mut mult, mut shift) = (Vec::new(), Vec::new(), Vec::new());
                for o in 0..oc {
                    let cw = ch_w(o);
                    let m = cw.iter().fold(0.0f32, |a, &v| a.max(v.abs()));
                    // A channel with (nearly) dead weights but a live bias
                    // gets a coarser weight scale, so its bias still fits
                    // 2^28 accumulator units.
                    let floor = f64::from(b[o].abs()) / (sx * 2f64.powi(28));
                    // A full conv's channel keeps Σ|q| · ACT_MAX ≤ 2^30 (a
                    // few long rows lose a fraction of a bit), so the kernels
                    // sum its dot products in i32 lanes (their fast path).
                    let sum: f64 = cw.iter().map(|&v| f64::from(v.abs())).sum();
                    let narrow = if wide || dw {
                        0.0
                    } else {
                        sum / NARROW_ABS_SUM
                    };
                    let sw = (f64::from(m) / qmax)
                        .max(if wide { 0.0 } else { floor })
                        .max(narrow);
                    let sw = if sw > 0.0 { sw } else { 1.0 };
                    for (t, &v) in cw.iter().enumerate() {
                        let q = (f64::from(v) / sw).round().clamp(-qmax, qmax);
                        let at = if dw { t * oc + o } else { o * per + t };
                        qw16[at] = q as i16;
                    }
                    let acc_scale = sx * sw;
                    let bq = (f64::from(b[o]) / acc_scale).round();
                    if bq.abs() >= 2f64.powi(if wide { 60 } else { 30 }) {
                        return Err(format!("bias of {} overflows", net.names[y]));
                    }
                    bias.push(bq as i64);
                    let (mu, sh) = multiplier(acc_scale / sy)?;
                    mult.push(mu);
                    shift.push(sh);
                }
                let (lo, hi) = clamp_of(*act, sy);
                let u8_of = |v: usize| u8::try_from(v).map_err(|_| format!("{v} exceeds 255"));
                scale[y] = sy;
                let yq = add_tensor(y, &mut qid)?;
                let c = QConv {
                    x,
                    y: yq,
                    k: (u8_of(kh)?, u8_of(kw)?),
                    stride: (u8_of(stride.0)?, u8_of(stride.1)?),
                    pad: (u8_of(pt)?, u8_of(pl)?),
                    weights: Vec::new(),
                    weights16: qw16,
                    bias,
                    mult,
                    shift,
                    lo,
                    hi,
                };
                ops.push(if dw { QOp::Depthwise(c) } else { QOp::Conv(c) });
            }
            OpKind::Add { act } => {
                let (a, b) = (op.inputs[0], op.inputs[1]);
                let (qa, qb) = (
                    qid[a].ok_or("add input not quantised")?,
                    qid[b].ok_or("add input not quantised")?,
                );
                let sy = calib_scale(y);
                let (ra, rb) = (scale[a] / sy, scale[b] / sy);
                let top = ra.max(rb);
                let shift = (30 - top.log2().ceil() as i32).clamp(1, 62);
                let f = 2f64.powi(shift);
                scale[y] = sy;
                let (lo, hi) = clamp_of(*act, sy);
                let yq = add_tensor(y, &mut qid)?;
                ops.push(QOp::Add {
                    a: qa,
                    b: qb,
                    y: yq,
                    ma: (ra * f).round() as i32,
                    mb: (rb * f).round() as i32,
                    shift: shift as u8,
                    lo,
                    hi,
                });
            }
            OpKind::MaxPool2d {
                padding,
                stride,
                filter,
            } => {
                let x = op.inputs[0];
                let (ih, iw, _) = net.hwc(x);
                let (oh, ow, _) = net.hwc(y);
                if pad_before(*padding, (ih, iw), (oh, ow), *filter, *stride) != (0, 0) {
                    return Err("padded MAX_POOL".into());
                }
                let qx = qid[x].ok_or("pool input not quantised")?;
                scale[y] = scale[x];
                let yq = add_tensor(y, &mut qid)?;
                let u = |v: usize| u8::try_from(v).unwrap_or(u8::MAX);
                ops.push(QOp::MaxPool {
                    x: qx,
                    y: yq,
                    k: (u(filter.0), u(filter.1)),
                    stride: (u(stride.0), u(stride.1)),
                });
            }
            OpKind::ResizeBilinear {
                align_corners,
                half_pixel_centers,
            } => {
                let x = op.inputs[0];
                let (ih, iw, _) = net.hwc(x);
                let (oh, ow, _) = net.hwc(y);
                if *align_corners || !*half_pixel_centers || oh != 2 * ih || ow != 2 * iw {
                    return Err("RESIZE other than half-pixel ×2".into());
                }
                let qx = qid[x].ok_or("resize input not quantised")?;
                scale[y] = scale[x];
                let yq = add_tensor(y, &mut qid)?;
                ops.push(QOp::Resize2x { x: qx, y: yq });
            }
            OpKind::Dequantize => {}
        }
    }
    let len = |t: usize| u16::try_from(net.hwc(t).2).unwrap_or(0);
    let map = qid
        .iter()
        .zip(&scale)
        .map(|(q, &s)| q.map(|q| (q, s)))
        .collect();
    Ok((
        QModel {
            version: VERSION,
            tensors,
            ops,
            outputs: (len(net.landmarks), len(net.pose_flag)),
        },
        map,
    ))
}

fn clamp_of(act: Act, sy: f64) -> (i16, i16) {
    let max = ACT_MAX as i16;
    match act {
        Act::None => (-max, max),
        Act::Relu => (0, max),
        Act::Relu6 => (0, ((6.0 / sy).round() as i32).min(ACT_MAX) as i16),
    }
}
