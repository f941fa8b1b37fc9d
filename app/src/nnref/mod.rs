//! Float reference interpreter of the pose-landmark network, and the
//! quantiser that turns it into the integer model the pipeline runs.
//!
//! Behind the cargo feature `nn-reference` (off by default) and outside
//! `pipeline/`, because it computes in `f32`: it is the yardstick the
//! integer engine ([`crate::pipeline::nn`]) is measured against, and the
//! tool that calibrates it; the board never runs it. It implements exactly
//! TFLite's reference semantics of the nine operators the file uses
//! (SAME/VALID padding, half-pixel bilinear resize with edge clamping,
//! broadcasting-free ADD, fused ReLU/ReLU6), on NHWC tensors with batch 1,
//! and only the operators that the landmark and pose-flag outputs need.
//!
//! Validation (frames letterboxed whole to 256×256, scored against the
//! clips' MediaPipe-heavy `mediapipe.json`): see
//! `simulator/tests/landmark_float.rs`.
#![allow(clippy::float_arithmetic)]
#![allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]

pub mod quantise;

use crate::pipeline::landmark::{Landmarks, N_POINTS};
use crate::pipeline::nn::crop::Crop;
use crate::pipeline::nn::tflite::{pad_before, Act, DType, Graph, ModelError, OpKind};
use crate::pipeline::parts::SCORE_ONE;

/// Name of the 195-value landmark output (39 × x, y, z, visibility, presence).
pub const LANDMARKS: &str = "Identity";
/// Name of the pose-flag (presence) output, after its sigmoid.
pub const POSE_FLAG: &str = "Identity_1";

/// IEEE binary16 bits to `f32`.
pub fn f16_to_f32(h: u16) -> f32 {
    let sign = if h & 0x8000 != 0 { -1.0f32 } else { 1.0 };
    let exp = i32::from((h >> 10) & 0x1f);
    let man = f32::from(h & 0x3ff);
    match exp {
        0 => sign * man * (2.0f32).powi(-24),
        31 => {
            if man == 0.0 {
                sign * f32::INFINITY
            } else {
                f32::NAN
            }
        }
        e => sign * (1.0 + man / 1024.0) * (2.0f32).powi(e - 15),
    }
}

/// A tensor's constant values as `f32` (FLOAT32 or FLOAT16 data).
fn constant_f32(data: &[u8], dtype: DType) -> Vec<f32> {
    match dtype {
        DType::F16 => data
            .chunks_exact(2)
            .map(|c| f16_to_f32(u16::from_le_bytes([c[0], c[1]])))
            .collect(),
        DType::F32 => data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
        DType::I32 => data
            .chunks_exact(4)
            .map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f32)
            .collect(),
        DType::I64 => data
            .chunks_exact(8)
            .map(|c| {
                let mut b = [0u8; 8];
                b.copy_from_slice(c);
                i64::from_le_bytes(b) as f32
            })
            .collect(),
    }
}

/// Integer constant values (PAD paddings, RESHAPE shapes).
fn constant_i64(data: &[u8], dtype: DType) -> Vec<i64> {
    match dtype {
        DType::I64 => data
            .chunks_exact(8)
            .map(|c| {
                let mut b = [0u8; 8];
                b.copy_from_slice(c);
                i64::from_le_bytes(b)
            })
            .collect(),
        _ => data
            .chunks_exact(4)
            .map(|c| i64::from(i32::from_le_bytes([c[0], c[1], c[2], c[3]])))
            .collect(),
    }
}

/// One operator of the float plan.
#[derive(Debug, Clone)]
pub struct FOp {
    /// What it does.
    pub kind: OpKind,
    /// Input tensors (activations first; constants by index too).
    pub inputs: Vec<usize>,
    /// Output tensor.
    pub output: usize,
    /// PAD: (top, bottom, left, right).
    pub pads: (usize, usize, usize, usize),
}

/// A float network: decoded constants, the pruned op list, one buffer per
/// tensor.
#[derive(Debug, Clone)]
pub struct FloatNet {
    /// Tensor shapes (NHWC, batch dropped to 3-D `[h, w, c]` for
    /// activations; raw shapes kept for constants).
    pub shapes: Vec<Vec<usize>>,
    /// Tensor names.
    pub names: Vec<String>,
    /// Constant values (`Some` for weights and biases).
    pub consts: Vec<Option<Vec<f32>>>,
    /// Activation values of the last run.
    pub values: Vec<Vec<f32>>,
    /// The operators, in order.
    pub ops: Vec<FOp>,
    /// Input tensor.
    pub input: usize,
    /// Landmark output tensor.
    pub landmarks: usize,
    /// Pose-flag output tensor.
    pub pose_flag: usize,
}

fn hwc(shape: &[usize]) -> (usize, usize, usize) {
    match shape {
        [_, h, w, c] => (*h, *w, *c),
        [_, c] => (1, 1, *c),
        _ => (1, 1, shape.iter().product()),
    }
}

impl FloatNet {
    /// Builds the float plan for the landmark and pose-flag outputs.
    pub fn new(file: &str, bytes: &[u8]) -> Result<Self, ModelError> {
        let g = Graph::parse(file, bytes)?;
        let bad = |what: String| ModelError {
            file: file.to_string(),
            offset: 0,
            what,
        };
        let landmarks = g
            .tensor_named(LANDMARKS)
            .ok_or_else(|| bad(format!("no tensor {LANDMARKS}")))?;
        let pose_flag = g
            .tensor_named(POSE_FLAG)
            .ok_or_else(|| bad(format!("no tensor {POSE_FLAG}")))?;
        let input = *g.inputs.first().ok_or_else(|| bad("no input".into()))?;
        let n = g.tensors.len();
        let mut consts: Vec<Option<Vec<f32>>> = g
            .tensors
            .iter()
            .map(|t| t.data.map(|d| constant_f32(d, t.dtype)))
            .collect();
        let mut ops = Vec::new();
        for i in g.ops_for(&[landmarks, pose_flag]) {
            let op = &g.ops[i];
            let ins: Vec<usize> = op.inputs.iter().flatten().copied().collect();
            let output = op.outputs[0];
            if op.kind == OpKind::Dequantize {
                consts[output] = consts[ins[0]].clone();
                continue;
            }
            let mut pads = (0, 0, 0, 0);
            if op.kind == OpKind::Pad {
                let t = &g.tensors[ins[1]];
                let p = t
                    .data
                    .map(|d| constant_i64(d, t.dtype))
                    .ok_or_else(|| bad("PAD without constant paddings".into()))?;
                let u = |v: i64| usize::try_from(v).unwrap_or(0);
                if p.len() != 8 || p[0] != 0 || p[1] != 0 || p[6] != 0 || p[7] != 0 {
                    return Err(bad(format!("PAD {p:?} is not spatial")));
                }
                pads = (u(p[2]), u(p[3]), u(p[4]), u(p[5]));
            }
            ops.push(FOp {
                kind: op.kind.clone(),
                inputs: ins,
                output,
                pads,
            });
        }
        let shapes: Vec<Vec<usize>> = g.tensors.iter().map(|t| t.shape.clone()).collect();
        let values = (0..n)
            .map(|i| {
                if consts[i].is_none() && ops.iter().any(|o| o.output == i) || i == input {
                    vec![0.0; g.tensors[i].len()]
                } else {
                    Vec::new()
                }
            })
            .collect();
        Ok(Self {
            names: g.tensors.iter().map(|t| t.name.to_string()).collect(),
            shapes,
            consts,
            values,
            ops,
            input,
            landmarks,
            pose_flag,
        })
    }

    /// Shape of tensor `t` as `(h, w, c)`.
    pub fn hwc(&self, t: usize) -> (usize, usize, usize) {
        hwc(&self.shapes[t])
    }

    /// Runs on a 256×256 RGB crop (row-major, 3 bytes a pixel); the input
    /// is `v / 255`. Returns the 195 landmark values and the pose flag.
    pub fn run(&mut self, rgb: &[u8]) -> (Vec<f32>, f32) {
        let inp = &mut self.values[self.input];
        for (d, &s) in inp.iter_mut().zip(rgb) {
            *d = f32::from(s) / 255.0;
        }
        for k in 0..self.ops.len() {
            self.step(k, |_, _| {});
        }
        (
            self.values[self.landmarks].clone(),
            self.values[self.pose_flag][0],
        )
    }

    /// Runs like [`Self::run`] and calls `seen(tensor, values)` after each
    /// operator (calibration reads the ranges this way).
    pub fn run_observed(&mut self, rgb: &[u8], mut seen: impl FnMut(usize, &[f32])) {
        let inp = &mut self.values[self.input];
        for (d, &s) in inp.iter_mut().zip(rgb) {
            *d = f32::from(s) / 255.0;
        }
        seen(self.input, &self.values[self.input]);
        for k in 0..self.ops.len() {
            self.step(k, &mut seen);
        }
    }

    /// Re-runs the operators after the one that writes tensor `t`
    /// (and every PAD, RESHAPE or DEQUANTIZE, which only move values), from
    /// the values now in [`Self::values`]: a caller that overwrote the
    /// tensors up to `t` sees their effect on the outputs.
    pub fn run_after(&mut self, t: usize) {
        let Some(cut) = self.ops.iter().position(|o| o.output == t) else {
            return;
        };
        for k in 0..self.ops.len() {
            if k > cut || matches!(self.ops[k].kind, OpKind::Pad | OpKind::Reshape) {
                self.step(k, |_, _| {});
            }
        }
    }

    fn val(&self, t: usize) -> &[f32] {
        match &self.consts[t] {
            Some(c) => c,
            None => &self.values[t],
        }
    }

    fn step(&mut self, k: usize, mut seen: impl FnMut(usize, &[f32])) {
        let op = self.ops[k].clone();
        let (ih, iw, ic) = self.hwc(op.inputs[0]);
        let (oh, ow, oc) = self.hwc(op.output);
        let mut out = std::mem::take(&mut self.values[op.output]);
        {
            let x = self.val(op.inputs[0]);
            match &op.kind {
                OpKind::Conv2d {
                    padding,
                    stride,
                    act,
                } => {
                    let ws = &self.shapes[op.inputs[1]];
                    let (kh, kw) = (ws[1], ws[2]);
                    let w = self.val(op.inputs[1]);
                    let b = op.inputs.get(2).map(|&t| self.val(t));
                    let (pt, pl) = pad_before(*padding, (ih, iw), (oh, ow), (kh, kw), *stride);
                    for oy in 0..oh {
                        for ox in 0..ow {
                            for o in 0..oc {
                                let mut acc = b.map_or(0.0, |b| b[o]);
                                for ky in 0..kh {
                                    let y = (oy * stride.0 + ky) as isize - pt as isize;
                                    if y < 0 || y >= ih as isize {
                                        continue;
                                    }
                                    for kx in 0..kw {
                                        let xx = (ox * stride.1 + kx) as isize - pl as isize;
                                        if xx < 0 || xx >= iw as isize {
                                            continue;
                                        }
                                        let xi = (y as usize * iw + xx as usize) * ic;
                                        let wi = ((o * kh + ky) * kw + kx) * ic;
                                        acc += x[xi..xi + ic]
                                            .iter()
                                            .zip(&w[wi..wi + ic])
                                            .map(|(a, b)| a * b)
                                            .sum::<f32>();
                                    }
                                }
                                out[(oy * ow + ox) * oc + o] = activate(acc, *act);
                            }
                        }
                    }
                }
                OpKind::DepthwiseConv2d {
                    padding,
                    stride,
                    act,
                } => {
                    let ws = &self.shapes[op.inputs[1]];
                    let (kh, kw) = (ws[1], ws[2]);
                    let w = self.val(op.inputs[1]);
                    let b = op.inputs.get(2).map(|&t| self.val(t));
                    let (pt, pl) = pad_before(*padding, (ih, iw), (oh, ow), (kh, kw), *stride);
                    for oy in 0..oh {
                        for ox in 0..ow {
                            for c in 0..oc {
                                let mut acc = b.map_or(0.0, |b| b[c]);
                                for ky in 0..kh {
                                    let y = (oy * stride.0 + ky) as isize - pt as isize;
                                    if y < 0 || y >= ih as isize {
                                        continue;
                                    }
                                    for kx in 0..kw {
                                        let xx = (ox * stride.1 + kx) as isize - pl as isize;
                                        if xx < 0 || xx >= iw as isize {
                                            continue;
                                        }
                                        acc += x[(y as usize * iw + xx as usize) * ic + c]
                                            * w[(ky * kw + kx) * oc + c];
                                    }
                                }
                                out[(oy * ow + ox) * oc + c] = activate(acc, *act);
                            }
                        }
                    }
                }
                OpKind::Add { act } => {
                    let y = self.val(op.inputs[1]);
                    for ((d, a), b) in out.iter_mut().zip(x).zip(y) {
                        *d = activate(a + b, *act);
                    }
                }
                OpKind::MaxPool2d {
                    padding,
                    stride,
                    filter,
                } => {
                    let (pt, pl) = pad_before(*padding, (ih, iw), (oh, ow), *filter, *stride);
                    for oy in 0..oh {
                        for ox in 0..ow {
                            for c in 0..oc {
                                let mut m = f32::NEG_INFINITY;
                                for ky in 0..filter.0 {
                                    for kx in 0..filter.1 {
                                        let y = (oy * stride.0 + ky) as isize - pt as isize;
                                        let xx = (ox * stride.1 + kx) as isize - pl as isize;
                                        if y >= 0 && xx >= 0 && y < ih as isize && xx < iw as isize
                                        {
                                            m = m.max(x[(y as usize * iw + xx as usize) * ic + c]);
                                        }
                                    }
                                }
                                out[(oy * ow + ox) * oc + c] = m;
                            }
                        }
                    }
                }
                OpKind::Pad => {
                    let (t, _, l, _) = op.pads;
                    out.fill(0.0);
                    for y in 0..ih {
                        let d = ((y + t) * ow + l) * oc;
                        out[d..d + iw * ic].copy_from_slice(&x[y * iw * ic..(y + 1) * iw * ic]);
                    }
                }
                OpKind::Reshape | OpKind::Dequantize => out.copy_from_slice(x),
                OpKind::ResizeBilinear {
                    align_corners,
                    half_pixel_centers,
                } => {
                    let scale = |i: usize, o: usize| {
                        if *align_corners && o > 1 {
                            (i - 1) as f32 / (o - 1) as f32
                        } else {
                            i as f32 / o as f32
                        }
                    };
                    let (sy, sx) = (scale(ih, oh), scale(iw, ow));
                    let interp = |v: usize, s: f32, n: usize| {
                        let f = if *half_pixel_centers {
                            (v as f32 + 0.5) * s - 0.5
                        } else {
                            v as f32 * s
                        };
                        let lo = (f.floor() as isize).max(0) as usize;
                        let hi = (f.ceil() as usize).min(n - 1);
                        (f, lo, hi)
                    };
                    for oy in 0..oh {
                        let (fy, y0, y1) = interp(oy, sy, ih);
                        let dy = fy - y0 as f32;
                        for ox in 0..ow {
                            let (fx, x0, x1) = interp(ox, sx, iw);
                            let dx = fx - x0 as f32;
                            for c in 0..oc {
                                let p = |y: usize, xx: usize| x[(y * iw + xx) * ic + c];
                                out[(oy * ow + ox) * oc + c] = p(y0, x0) * (1.0 - dy) * (1.0 - dx)
                                    + p(y1, x0) * dy * (1.0 - dx)
                                    + p(y0, x1) * (1.0 - dy) * dx
                                    + p(y1, x1) * dy * dx;
                            }
                        }
                    }
                }
                OpKind::Logistic => {
                    for (d, &a) in out.iter_mut().zip(x) {
                        *d = 1.0 / (1.0 + (-a).exp());
                    }
                }
            }
        }
        seen(op.output, &out);
        self.values[op.output] = out;
    }
}

fn activate(v: f32, act: Act) -> f32 {
    match act {
        Act::None => v,
        Act::Relu => v.max(0.0),
        Act::Relu6 => v.clamp(0.0, 6.0),
    }
}

/// The float network's raw output (`raw`: 195 values in crop pixels and
/// logits; `flag`: pose presence after its sigmoid) as [`Landmarks`] in
/// working pixels through `crop`.
pub fn landmarks_of(crop: &Crop, raw: &[f32], flag: f32) -> Landmarks {
    let mut l = Landmarks::default();
    for k in 0..N_POINTS {
        let q = |v: f32| (v * 256.0).round() as i32;
        l.pts[k] = crop.to_frame(q(raw[5 * k]), q(raw[5 * k + 1]), 8);
        l.vis[k] = (sigmoid(raw[5 * k + 3]) * f32::from(SCORE_ONE)) as u16;
    }
    l.presence = (flag * f32::from(SCORE_ONE)) as u16;
    l
}

/// The standard sigmoid.
pub fn sigmoid(v: f32) -> f32 {
    1.0 / (1.0 + (-v).exp())
}
