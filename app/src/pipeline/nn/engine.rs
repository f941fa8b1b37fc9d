//! The integer inference engine: runs a [`QModel`] on a 256×256 RGB crop
//! with `i16` activations, 12-bit (`i16`) per-output-channel weights and `i32`
//! accumulators, in one arena allocated at construction.
//!
//! Construction validates the whole model once (every tensor index, weight
//! length, output shape, shift, and biases that fit the kernels' `i32`) and
//! plans the arena: each activation tensor gets an offset, reused once its
//! last reader has run (greedy first fit in execution order). After that
//! [`Engine::run`] neither allocates nor fails.
//!
//! Construction also packs every layer whose weights fit the kernels'
//! `i32` lanes ([`kernels::MAX_LANE_ABS_SUM`]: the `i8` and 12-bit ones) for [`kernels`] (the `nnk`
//! kernels: [`kernels::conv2d`] for CONV_2D — its 4-pixel × 8-channel
//! blocks through `wide`'s `i16x8::dot` (`pmaddwd` / `smull`) —, [`kernels::depthwise_conv2d`] and
//! [`kernels::add`]), with the model's multipliers, shifts and clamps
//! taken over unchanged: the same single-rounding requantisation as the
//! loops of this file (an output hash is pinned by a test in [`super`]). The 16-bit-weight layers of the 4×4 and
//! 2×2 blocks, the heads, MAX_POOL and the ×2 RESIZE keep the loops of this
//! file (under 3 % of the time). Every operation is integer: the results do
//! not depend on the platform or the build profile.
//!
//! Per-op profile (`LM_CRITERION=1 bench/mediapipe_landmark.sh 30 5`,
//! which runs `cargo bench -p kinogram --bench landmark` on one core; sum
//! of per-operator bests of 15 runs; this 2-core machine at load average
//! 4–7, so absolute times are inflated). Columns: the 16-lane kernels
//! before the lane-form requantisation, after it, and after the `wide`
//! conv kernel of [`kernels`] (4 pixels × 8 channels per block through
//! `i16x8::dot`); the last two were two runs 45 minutes apart at load
//! ≈ 4 and ≈ 5.5, not side by side (for that see the ratios below). Same
//! output bits throughout.
//!
//! | kind | ops | MACs | 16-lane ms | lane-form ms | `wide` ms |
//! |---|---|---|---|---|---|
//! | 1×1 conv | 31 | 116 M | 22.85 | 12.94 | 8.17 |
//! | 1×1 conv, 16-bit weights | 7 | 2.4 M | 1.35 | 1.01 | 0.91 |
//! | first 3×3 conv | 1 | 10.6 M | 4.22 | 1.88 | 1.23 |
//! | depthwise | 17 | 25.6 M | 11.74 | 6.51 | 5.88 |
//! | depthwise, 16-bit weights | 7 | 0.1 M | 0.12 | 0.09 | 0.08 |
//! | ADD | 16 | 0.17 M elements | 0.44 | 0.34 | 0.31 |
//! | heads, MAX_POOL | 4 | 0.15 M | 0.10 | 0.07 | 0.07 |
//! | total | | | 40.83 | 22.85 | 16.65 |
//!
//! (The lane-form column is a re-run of that build; the session that
//! wrote it measured 27.62 ms total at load ≈ 7.) Side by side in one run
//! (`LM_BASE=<the lane-form build's landmark_time> LM_CRITERION=1
//! bench/mediapipe_landmark.sh 30 5`, load ≈ 5.5, medians of 5 rounds of
//! 30): this engine 41.5 ms, MediaPipe lite 31.1 ms, ratio 1.33; the
//! lane-form build 57.2 ms (1.84), a 1.38× speed-up. A second run at load
//! ≈ 7.2: 73.4 ms against 56.2 ms, ratio 1.31; the lane-form build 96.6 ms
//! (1.72), 1.32×. The gate (≤ 1.5×) is met in both; rounds on this
//! shared machine vary by ±30 %.
//!
//! The slowest 1×1 convs per MAC are still the expansions from few
//! channels (8 → 32 at 128×128: 0.87 ms for 4.2 M MACs, against 0.32 ms
//! for 7.1 M MACs of 576 → 192 at 8×8), now because each output's
//! requantisation outweighs its 8–16 MACs; the depthwise convs are bound
//! the same way. What was tried and dropped is listed in [`kernels`].

use super::kernels::{
    self, AddParams, ConvFilter, ConvParams, DepthwiseFilter, OutputStage, Padding, Requant, Shape,
    Window,
};
use super::model::{QConv, QHead, QModel, QOp, QTensor, OUT_FRAC};

/// A model that the engine refuses, with the reason.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("quantised model op {op}: {what}")]
pub struct EngineError {
    /// Operator index (or the tensor count for graph-level problems).
    pub op: usize,
    /// What was wrong.
    pub what: String,
}

/// The integer engine with its arena.
#[derive(Debug, Clone)]
pub struct Engine {
    model: QModel,
    /// Per operator: its parameters packed for [`kernels`], or
    /// [`Packed::Own`] for the loops in this file.
    packed: Vec<Packed>,
    /// Arena offset of each tensor.
    offset: Vec<usize>,
    arena: Vec<i16>,
    /// Accumulator scratch of the 16-bit layers (largest channel count).
    acc64: Vec<i64>,

    out0: Vec<i32>,
    out1: Vec<i32>,
}

/// An operator packed for [`kernels`] at load time.
#[derive(Debug, Clone)]
enum Packed {
    /// Run by the loops in this file (16-bit weights, heads, pools, resize).
    Own,
    /// CONV_2D run by [`kernels::conv2d`].
    Conv(Box<PackedConv<ConvFilter>>),
    /// DEPTHWISE_CONV_2D run by [`kernels::depthwise_conv2d`].
    Depthwise(Box<PackedConv<DepthwiseFilter>>),

    /// ADD.
    Add(AddParams),
}

/// A convolution's kernel arguments.
#[derive(Debug, Clone)]
struct PackedConv<F> {
    params: ConvParams,
    xs: Shape,
    ys: Shape,
    filter: F,
    bias: Vec<i32>,
    requant: Vec<Requant>,
}

fn shape(t: QTensor) -> Shape {
    Shape::new(usize::from(t.h), usize::from(t.w), usize::from(t.c))
}

/// Packs a convolution for [`kernels`]: explicit padding (the rows
/// and columns after the input follow from the recorded output shape),
/// `i32` biases, [`Requant`]s and the output clamp. Checks that the kernel
/// computes exactly the recorded output shape.
fn pack_conv(
    op: usize,
    c: &QConv,
    xs: QTensor,
    ys: QTensor,
    dw: bool,
) -> Result<Packed, EngineError> {
    let kerr = |e: kernels::KernelError| EngineError {
        op,
        what: e.to_string(),
    };
    let (kh, kw) = (usize::from(c.k.0), usize::from(c.k.1));
    let (sh, sw) = (usize::from(c.stride.0), usize::from(c.stride.1));
    let (pt, pl) = (usize::from(c.pad.0), usize::from(c.pad.1));
    let after = |o: u16, k: usize, s: usize, n: u16, before: usize| {
        (usize::from(o).saturating_sub(1) * s + k).saturating_sub(usize::from(n) + before)
    };
    let params = ConvParams {
        window: Window {
            stride_h: sh,
            stride_w: sw,
            padding: Padding::Explicit {
                top: pt,
                bottom: after(ys.h, kh, sh, xs.h, pt),
                left: pl,
                right: after(ys.w, kw, sw, xs.w, pl),
            },
        },
        input_zero_point: 0,
        output: OutputStage {
            zero_point: 0,
            act_min: i32::from(c.lo),
            act_max: i32::from(c.hi),
        },
    };
    let bias = c
        .bias
        .iter()
        .map(|&b| i32::try_from(b))
        .collect::<Result<Vec<i32>, _>>()
        .map_err(|_| EngineError {
            op,
            what: "kernel layer bias beyond i32".into(),
        })?;
    let requant = c
        .mult
        .iter()
        .zip(&c.shift)
        .map(|(&m, &s)| Requant::new(m, u32::from(s)))
        .collect::<Result<Vec<_>, _>>()
        .map_err(kerr)?;
    let (xs, ys) = (shape(xs), shape(ys));
    let got = |want: Shape| -> Result<(), EngineError> {
        if want == ys {
            Ok(())
        } else {
            err(op, format!("kernel output {want:?}, model says {ys:?}"))
        }
    };
    if dw {
        let filter = if c.weights16.is_empty() {
            DepthwiseFilter::from_hwc(&c.weights, kh, kw, ys.c)
        } else {
            DepthwiseFilter::from_hwc_i16(&c.weights16, kh, kw, ys.c)
        }
        .map_err(kerr)?;
        got(kernels::depthwise_output_shape(&params, xs, &filter).map_err(kerr)?)?;
        Ok(Packed::Depthwise(Box::new(PackedConv {
            params,
            xs,
            ys,
            filter,
            bias,
            requant,
        })))
    } else {
        // The model stores [o][ky][kx][i], TFLite's OHWI.
        let filter = if c.weights16.is_empty() {
            ConvFilter::from_ohwi(&c.weights, ys.c, kh, kw, xs.c)
        } else {
            ConvFilter::from_ohwi_i16(&c.weights16, ys.c, kh, kw, xs.c)
        }
        .map_err(kerr)?;
        got(kernels::conv2d_output_shape(&params, xs, &filter).map_err(kerr)?)?;
        Ok(Packed::Conv(Box::new(PackedConv {
            params,
            xs,
            ys,
            filter,
            bias,
            requant,
        })))
    }
}

fn err<T>(op: usize, what: impl Into<String>) -> Result<T, EngineError> {
    Err(EngineError {
        op,
        what: what.into(),
    })
}

/// Output size of a window of `k` with stride `s` and `pad` before, as the
/// quantiser laid it out: `(n + pad_total − k) / s + 1` is checked by the
/// caller against the recorded shape; here only the bound is needed.
fn reach(out: usize, k: usize, s: usize) -> usize {
    (out.saturating_sub(1)) * s + k
}

impl Engine {
    /// Validates `model` and sizes every buffer.
    pub fn new(model: QModel) -> Result<Self, EngineError> {
        let nt = model.tensors.len();
        let Some(input) = model.tensors.first() else {
            return err(0, "no tensors");
        };
        if (input.h, input.w, input.c) != (256, 256, 3) {
            return err(0, "input is not 256×256×3");
        }
        let t = |op: usize, i: u16| -> Result<QTensor, EngineError> {
            match model.tensors.get(usize::from(i)) {
                Some(t) => Ok(*t),
                None => err(op, format!("tensor {i} out of range ({nt})")),
            }
        };
        let mut produced = vec![false; nt];
        produced[0] = true;
        let mut last_use = vec![0usize; nt];
        let mut max_c = 1usize;
        let mut heads = [false; 2];
        for (k, op) in model.ops.iter().enumerate() {
            let mut read = |i: u16| -> Result<(), EngineError> {
                let i = usize::from(i);
                if !produced.get(i).copied().unwrap_or(false) {
                    return err(k, format!("tensor {i} read before it is written"));
                }
                last_use[i] = k;
                Ok(())
            };
            let write = |produced: &mut Vec<bool>, i: u16| -> Result<(), EngineError> {
                let i = usize::from(i);
                if i == 0 || produced[i] {
                    return err(k, format!("tensor {i} written twice"));
                }
                produced[i] = true;
                Ok(())
            };
            match op {
                QOp::Head(hd) => {
                    let xs = t(k, hd.x)?;
                    read(hd.x)?;
                    let slot = usize::from(hd.slot);
                    if slot > 1 || heads[slot] {
                        return err(k, "bad or repeated head slot");
                    }
                    heads[slot] = true;
                    let n = hd.bias.len();
                    let want = if slot == 0 {
                        model.outputs.0
                    } else {
                        model.outputs.1
                    };
                    if n != usize::from(want)
                        || hd.weights.len() != n * xs.len()
                        || hd.mult.len() != n
                        || hd.shift.len() != n
                        || hd.shift.iter().any(|&s| s == 0 || s > 62)
                    {
                        return err(k, "head lengths or shifts");
                    }
                }
                QOp::Conv(c) | QOp::Depthwise(c) => {
                    let dw = matches!(op, QOp::Depthwise(_));
                    let xs = t(k, c.x)?;
                    read(c.x)?;
                    let (kh, kw) = (usize::from(c.k.0), usize::from(c.k.1));
                    let (sh, sw) = (usize::from(c.stride.0), usize::from(c.stride.1));
                    if kh == 0 || kw == 0 || sh == 0 || sw == 0 {
                        return err(k, "zero kernel or stride");
                    }
                    let ys = t(k, c.y)?;
                    write(&mut produced, c.y)?;
                    let (oh, ow, oc) = (usize::from(ys.h), usize::from(ys.w), usize::from(ys.c));
                    let cin = usize::from(xs.c);
                    let wlen = if dw { kh * kw * oc } else { oc * kh * kw * cin };
                    if dw && cin != oc {
                        return err(k, "depthwise channel mismatch");
                    }
                    let wide = !c.weights16.is_empty();
                    let have = if wide {
                        c.weights16.len()
                    } else {
                        c.weights.len()
                    };
                    if have != wlen
                        || (wide && !c.weights.is_empty())
                        || c.bias.len() != oc
                        || c.mult.len() != oc
                        || c.shift.len() != oc
                    {
                        return err(k, "weight, bias or requantisation length mismatch");
                    }
                    if c.shift.iter().any(|&s| s == 0 || s > 62) || c.mult.iter().any(|&m| m < 0) {
                        return err(k, "shift outside 1..=62 or negative multiplier");
                    }
                    let (ph, pw) = (usize::from(c.pad.0), usize::from(c.pad.1));
                    // Every window starts inside the padded input.
                    if reach(oh, kh, sh) > usize::from(xs.h) + 2 * ph + kh
                        || reach(ow, kw, sw) > usize::from(xs.w) + 2 * pw + kw
                    {
                        return err(k, "output shape does not fit the input");
                    }
                    let taps = if dw { kh * kw } else { kh * kw * cin };
                    for o in 0..oc {
                        if wide {
                            // i64: |x · w| ≤ 2^30 and fewer than 2^20 taps.
                            if taps >= 1 << 20 || c.bias[o].abs() >= 1 << 60 {
                                return err(k, "16-bit layer too large");
                            }
                            continue;
                        }
                        // The kernels sum any i16 input exactly (i32 lanes
                        // of at most 256 products below 2^22, reduced in
                        // i64 when needed); the bias must fit their i32.
                        if i32::try_from(c.bias[o]).is_err() {
                            return err(k, format!("channel {o}: bias beyond i32"));
                        }
                    }
                    max_c = max_c.max(oc);
                }
                QOp::Add { a, b, y, shift, .. } => {
                    let (sa, sb, sy) = (t(k, *a)?, t(k, *b)?, t(k, *y)?);
                    read(*a)?;
                    read(*b)?;
                    write(&mut produced, *y)?;
                    if sa != sy || sb != sy {
                        return err(k, "ADD shapes differ");
                    }
                    if *shift == 0 || *shift > 62 {
                        return err(k, "shift outside 1..=62");
                    }
                }
                QOp::MaxPool {
                    x,
                    y,
                    k: win,
                    stride,
                } => {
                    let (xs, ys) = (t(k, *x)?, t(k, *y)?);
                    read(*x)?;
                    write(&mut produced, *y)?;
                    let ok = win.0 > 0
                        && win.1 > 0
                        && stride.0 > 0
                        && stride.1 > 0
                        && xs.c == ys.c
                        && reach(usize::from(ys.h), usize::from(win.0), usize::from(stride.0))
                            <= usize::from(xs.h)
                        && reach(usize::from(ys.w), usize::from(win.1), usize::from(stride.1))
                            <= usize::from(xs.w);
                    if !ok {
                        return err(k, "MAX_POOL shapes");
                    }
                }
                QOp::Resize2x { x, y } => {
                    let (xs, ys) = (t(k, *x)?, t(k, *y)?);
                    read(*x)?;
                    write(&mut produced, *y)?;
                    if u32::from(ys.h) != 2 * u32::from(xs.h)
                        || u32::from(ys.w) != 2 * u32::from(xs.w)
                        || xs.c != ys.c
                        || xs.h == 0
                        || xs.w == 0
                    {
                        return err(k, "RESIZE is not ×2");
                    }
                }
            }
        }
        if !heads[0] || !heads[1] {
            return err(model.ops.len(), "missing an output head");
        }
        // Arena plan: first fit among the tensors still live at each op.
        let mut offset = vec![0usize; nt];
        let mut live: Vec<(usize, usize, usize)> = vec![(0, input.len(), last_use[0])];
        let mut size = input.len();
        for (k, op) in model.ops.iter().enumerate() {
            let y = match op {
                QOp::Conv(c) | QOp::Depthwise(c) => c.y,
                QOp::Head(_) => continue,
                QOp::Add { y, .. } | QOp::MaxPool { y, .. } | QOp::Resize2x { y, .. } => *y,
            };
            live.retain(|&(_, _, last)| last >= k);
            live.sort_unstable();
            let len = model.tensors[usize::from(y)].len();
            let mut at = 0;
            for &(o, l, _) in &live {
                if at + len <= o {
                    break;
                }
                at = at.max(o + l);
            }
            offset[usize::from(y)] = at;
            live.push((at, len, last_use[usize::from(y)].max(k)));
            size = size.max(at + len);
        }
        let (n0, n1) = (usize::from(model.outputs.0), usize::from(model.outputs.1));
        let mut model = model;
        let mut packed = Vec::with_capacity(model.ops.len());
        let tensors = model.tensors.clone();
        for (k, op) in model.ops.iter_mut().enumerate() {
            let p = match op {
                QOp::Conv(_) | QOp::Depthwise(_) => {
                    let dw = matches!(op, QOp::Depthwise(_));
                    let c = match op {
                        QOp::Conv(c) | QOp::Depthwise(c) => c,
                        _ => continue,
                    };
                    let xs = tensors[usize::from(c.x)];
                    let ys = tensors[usize::from(c.y)];
                    match pack_conv(k, c, xs, ys, dw) {
                        Ok(p) => {
                            // The kernel holds its own (widened) copy.
                            c.weights = Vec::new();
                            c.weights16 = Vec::new();
                            p
                        }
                        // 8-bit layers always fit the kernels; a 16-bit one
                        // whose weight sums or bias do not runs the `i64`
                        // loops of this file.
                        Err(e) if c.weights16.is_empty() => return Err(e),
                        Err(_) => {
                            if !dw {
                                // [o][ky][kx][i] → [ky][kx][i][o]: the loop
                                // then sums outer products across the output
                                // channels.
                                let cin = usize::from(xs.c);
                                c.weights16 = to_tap_major(&c.weights16, c.bias.len(), cin);
                            }
                            Packed::Own
                        }
                    }
                }
                QOp::Add {
                    ma,
                    mb,
                    shift,
                    lo,
                    hi,
                    ..
                } => {
                    if *ma < 0 || *mb < 0 {
                        return err(k, "negative ADD multiplier");
                    }
                    Packed::Add(AddParams {
                        input1_zero_point: 0,
                        input1_multiplier: *ma,
                        input2_zero_point: 0,
                        input2_multiplier: *mb,
                        shift: u32::from(*shift),
                        output_stage: OutputStage {
                            zero_point: 0,
                            act_min: i32::from(*lo),
                            act_max: i32::from(*hi),
                        },
                    })
                }
                _ => Packed::Own,
            };
            packed.push(p);
        }
        Ok(Self {
            packed,
            offset,
            arena: vec![0; size],
            acc64: vec![0; max_c],
            out0: vec![0; n0],
            out1: vec![0; n1],
            model,
        })
    }

    /// Bytes of the activation arena and scratch (the memory one inference
    /// needs beyond the weights).
    pub fn arena_bytes(&self) -> usize {
        self.arena.len() * 2 + (self.out0.len() + self.out1.len()) * 4 + self.acc64.len() * 8
    }

    /// Heap bytes held: arena, scratch and the weights.
    pub fn heap_bytes(&self) -> usize {
        let w: usize = self
            .model
            .ops
            .iter()
            .map(|op| match op {
                QOp::Conv(c) | QOp::Depthwise(c) => {
                    c.weights.len() + 2 * c.weights16.len() + 13 * c.bias.len()
                }
                QOp::Head(h) => 2 * h.weights.len() + 13 * h.bias.len(),
                _ => 0,
            })
            .sum();
        let p: usize = self
            .packed
            .iter()
            .map(|p| match p {
                Packed::Conv(c) => c.filter.packed_bytes() + 8 * c.bias.len(),
                Packed::Depthwise(c) => {
                    let (kh, kw) = c.filter.kernel_size();
                    2 * kh * kw * c.filter.channels() + 8 * c.bias.len()
                }
                _ => 0,
            })
            .sum();
        self.arena_bytes() + w + p + self.offset.len() * 8
    }

    /// The landmark output (Q[`OUT_FRAC`]) of the last run.
    pub fn landmarks(&self) -> &[i32] {
        &self.out0
    }

    /// The pose-flag logit (Q[`OUT_FRAC`]) of the last run.
    pub fn pose_flag(&self) -> i32 {
        self.out1.first().copied().unwrap_or(i32::MIN)
    }

    /// Runs on `rgb` (256×256×3 bytes; shorter input leaves zeros).
    pub fn run(&mut self, rgb: &[u8]) {
        self.load_input(rgb);
        for k in 0..self.model.ops.len() {
            self.step(k);
        }
    }

    /// Copies `rgb` into the input tensor: the first half of [`Self::run`],
    /// for profiling with [`Self::run_op`].
    pub fn load_input(&mut self, rgb: &[u8]) {
        let n = self.model.tensors[0].len();
        for (d, &s) in self.arena[..n].iter_mut().zip(rgb) {
            *d = i16::from(s);
        }
    }

    /// The values of tensor `t` as the arena holds them now: those of the
    /// last run once the operator writing `t` has run, until a later
    /// operator reuses its space (empty for an unknown tensor).
    pub fn tensor(&self, t: u16) -> &[i16] {
        let Some(s) = self.model.tensors.get(usize::from(t)) else {
            return &[];
        };
        let o = self.offset[usize::from(t)];
        self.arena.get(o..o + s.len()).unwrap_or(&[])
    }

    /// The tensor that operator `k` writes (`None` for a head or an
    /// unknown `k`).
    pub fn op_output(&self, k: usize) -> Option<u16> {
        match self.model.ops.get(k)? {
            QOp::Conv(c) | QOp::Depthwise(c) => Some(c.y),
            QOp::Head(_) => None,
            QOp::Add { y, .. } | QOp::MaxPool { y, .. } | QOp::Resize2x { y, .. } => Some(*y),
        }
    }

    /// Number of operators; [`Self::run`] is [`Self::load_input`] then
    /// [`Self::run_op`] for `0..op_count()`.
    pub fn op_count(&self) -> usize {
        self.model.ops.len()
    }

    /// Runs operator `k` alone (nothing for `k ≥ op_count()`), for
    /// profiling per operator.
    pub fn run_op(&mut self, k: usize) {
        if k < self.model.ops.len() {
            self.step(k);
        }
    }

    /// Input and output shapes of operator `k` (the first input of an
    /// ADD), for profiles.
    pub fn op_shapes(&self, k: usize) -> Option<(QTensor, QTensor)> {
        let t = |i: u16| self.model.tensors.get(usize::from(i)).copied();
        match self.model.ops.get(k)? {
            QOp::Conv(c) | QOp::Depthwise(c) => Some((t(c.x)?, t(c.y)?)),
            QOp::Head(h) => Some((t(h.x)?, t(h.x)?)),
            QOp::Add { a, y, .. } => Some((t(*a)?, t(*y)?)),
            QOp::MaxPool { x, y, .. } | QOp::Resize2x { x, y } => Some((t(*x)?, t(*y)?)),
        }
    }

    /// A short label of operator `k`'s kind (`conv1x1`, `conv3x3`,
    /// `depthwise`, the `/w16` suffix for 16-bit weights, `add`,
    /// `maxpool`, `resize`, `head`), and its multiply-accumulates.
    pub fn op_label(&self, k: usize) -> (&'static str, usize) {
        let t = |i: u16| self.model.tensors[usize::from(i)];
        match self.model.ops.get(k) {
            Some(QOp::Conv(c)) => {
                let wide = !c.weights16.is_empty();
                let macs =
                    t(c.y).len() * usize::from(c.k.0) * usize::from(c.k.1) * usize::from(t(c.x).c);
                let l = match (c.k == (1, 1), wide) {
                    (true, false) => "conv1x1",
                    (true, true) => "conv1x1/w16",
                    (false, false) => "conv_kxk",
                    (false, true) => "conv_kxk/w16",
                };
                (l, macs)
            }
            Some(QOp::Depthwise(c)) => {
                let macs = t(c.y).len() * usize::from(c.k.0) * usize::from(c.k.1);
                let l = if c.weights16.is_empty() {
                    "depthwise"
                } else {
                    "depthwise/w16"
                };
                (l, macs)
            }
            Some(QOp::Head(h)) => ("head", h.weights.len()),
            Some(QOp::Add { y, .. }) => ("add", t(*y).len()),
            Some(QOp::MaxPool { y, .. }) => ("maxpool", t(*y).len()),
            Some(QOp::Resize2x { y, .. }) => ("resize", t(*y).len()),
            None => ("none", 0),
        }
    }

    fn step(&mut self, k: usize) {
        let Self {
            model,
            packed,
            offset,
            arena,
            acc64,
            out0,
            out1,
            ..
        } = self;
        let op = &model.ops[k];
        let tens = |i: u16| (model.tensors[usize::from(i)], offset[usize::from(i)]);
        // The kernels were handed exactly these shapes and lengths at load
        // time, so they cannot refuse here; a refusal would leave the
        // output as it was.
        match (&packed[k], op) {
            (Packed::Conv(p), QOp::Conv(c)) => {
                let (xs, xo) = tens(c.x);
                let (ys, yo) = tens(c.y);
                let (left, right) = arena.split_at_mut(yo);
                let (y, rest) = right.split_at_mut(ys.len());
                let x = pick(left, rest, yo + ys.len(), xo, xs.len());
                let _ = kernels::conv2d::<i16, i16>(
                    &p.params, x, p.xs, &p.filter, &p.bias, &p.requant, y, p.ys,
                );
                return;
            }
            (Packed::Depthwise(p), QOp::Depthwise(c)) => {
                let (xs, xo) = tens(c.x);
                let (ys, yo) = tens(c.y);
                let (left, right) = arena.split_at_mut(yo);
                let (y, rest) = right.split_at_mut(ys.len());
                let x = pick(left, rest, yo + ys.len(), xo, xs.len());
                let _ = kernels::depthwise_conv2d::<i16, i16>(
                    &p.params, x, p.xs, &p.filter, &p.bias, &p.requant, y, p.ys,
                );
                return;
            }
            (Packed::Add(p), QOp::Add { a, b, y, .. }) => {
                let ((ys, yo), (_, ao), (_, bo)) = (tens(*y), tens(*a), tens(*b));
                let n = ys.len();
                let (left, right) = arena.split_at_mut(yo);
                let (yv, rest) = right.split_at_mut(n);
                let av = pick(left, rest, yo + n, ao, n);
                let bv = pick(left, rest, yo + n, bo, n);
                let _ = kernels::add::<i16, i16, i16>(p, av, bv, yv);
                return;
            }
            _ => {}
        }
        match op {
            QOp::Conv(c) | QOp::Depthwise(c) => {
                let (xs, xo) = tens(c.x);
                let (ys, yo) = tens(c.y);
                let (left, right) = arena.split_at_mut(yo);
                let (y, rest) = right.split_at_mut(ys.len());
                let x = pick(left, rest, yo + ys.len(), xo, xs.len());
                let (lo, hi) = (i32::from(c.lo), i32::from(c.hi));
                let mut store = |i: usize, o: usize, a: i64| {
                    let v = requant_wide(a, c.mult[o], c.shift[o]).clamp(lo, hi);
                    y[i] = i16::try_from(v).unwrap_or(0);
                };
                // Layers whose weights fit the kernels are packed above.
                if matches!(op, QOp::Depthwise(_)) {
                    depthwise(c, &c.weights16, x, xs, ys, acc64, &mut store);
                } else {
                    conv(c, &c.weights16, x, xs, ys, acc64, &mut store);
                }
            }
            QOp::Head(hd) => {
                let (xs, xo) = tens(hd.x);
                let x = &arena[xo..xo + xs.len()];
                let out = if hd.slot == 0 { out0 } else { out1 };
                head(hd, x, out);
            }
            QOp::Add {
                a,
                b,
                y,
                ma,
                mb,
                shift,
                lo,
                hi,
            } => {
                let ((ys, yo), (_, ao), (_, bo)) = (tens(*y), tens(*a), tens(*b));
                let n = ys.len();
                let (left, right) = arena.split_at_mut(yo);
                let (yv, rest) = right.split_at_mut(n);
                let av = pick(left, rest, yo + n, ao, n);
                let bv = pick(left, rest, yo + n, bo, n);
                let round = 1i64 << (shift - 1);
                let (lo, hi) = (i64::from(*lo), i64::from(*hi));
                for ((d, &p), &q) in yv.iter_mut().zip(av).zip(bv) {
                    let v = (i64::from(p) * i64::from(*ma) + i64::from(q) * i64::from(*mb) + round)
                        >> shift;
                    *d = i16::try_from(v.clamp(lo, hi)).unwrap_or(0);
                }
            }
            QOp::MaxPool {
                x,
                y,
                k: win,
                stride,
            } => {
                let ((xs, xo), (ys, yo)) = (tens(*x), tens(*y));
                let (left, right) = arena.split_at_mut(yo);
                let (yv, rest) = right.split_at_mut(ys.len());
                let xv = pick(left, rest, yo + ys.len(), xo, xs.len());
                let (iw, c) = (usize::from(xs.w), usize::from(xs.c));
                let (oh, ow) = (usize::from(ys.h), usize::from(ys.w));
                for oy in 0..oh {
                    for ox in 0..ow {
                        let d = (oy * ow + ox) * c;
                        let dst = &mut yv[d..d + c];
                        dst.fill(i16::MIN);
                        for ky in 0..usize::from(win.0) {
                            for kx in 0..usize::from(win.1) {
                                let sy = oy * usize::from(stride.0) + ky;
                                let sx = ox * usize::from(stride.1) + kx;
                                let s = (sy * iw + sx) * c;
                                for (m, &v) in dst.iter_mut().zip(&xv[s..s + c]) {
                                    *m = (*m).max(v);
                                }
                            }
                        }
                    }
                }
            }
            QOp::Resize2x { x, y } => {
                let ((xs, xo), (ys, yo)) = (tens(*x), tens(*y));
                let (left, right) = arena.split_at_mut(yo);
                let (yv, rest) = right.split_at_mut(ys.len());
                let xv = pick(left, rest, yo + ys.len(), xo, xs.len());
                resize2x(xv, xs, yv);
            }
        }
    }
}

/// The input slice at `off..off+len`, which lies wholly before the output
/// (`left`) or wholly after it (`rest`, starting at `rest_at`).
fn pick<'a>(left: &'a [i16], rest: &'a [i16], rest_at: usize, off: usize, len: usize) -> &'a [i16] {
    if off + len <= left.len() {
        &left[off..off + len]
    } else {
        let o = off - rest_at;
        &rest[o..o + len]
    }
}

fn head(h: &QHead, x: &[i16], out: &mut [i32]) {
    let n = x.len();
    for (o, d) in out.iter_mut().enumerate() {
        let w = &h.weights[o * n..(o + 1) * n];
        let acc = x
            .iter()
            .zip(w)
            .fold(h.bias[o], |s, (&a, &b)| s + i64::from(a) * i64::from(b));
        let v =
            (i128::from(acc) * i128::from(h.mult[o]) + (1i128 << (h.shift[o] - 1))) >> h.shift[o];
        *d = i32::try_from(v).unwrap_or(if v < 0 { i32::MIN } else { i32::MAX });
    }
}

/// `(a · mult + 2^(shift−1)) >> shift`, saturated to `i32`.
#[inline]
fn requant(a: i32, mult: i32, shift: u8) -> i32 {
    let v = (i64::from(a) * i64::from(mult) + (1i64 << (shift - 1))) >> shift;
    i32::try_from(v).unwrap_or(if v < 0 { i32::MIN } else { i32::MAX })
}

/// [`requant`] of a wide accumulator (exact in `i128`; the narrow case
/// stays in `i64`).
#[inline]
fn requant_wide(a: i64, mult: i32, shift: u8) -> i32 {
    match i32::try_from(a) {
        Ok(a) => requant(a, mult, shift),
        Err(_) => {
            let v = (i128::from(a) * i128::from(mult) + (1i128 << (shift - 1))) >> shift;
            i32::try_from(v).unwrap_or(if v < 0 { i32::MIN } else { i32::MAX })
        }
    }
}

/// A weight type with its accumulator for the loops in this file: `i16`
/// → `i64` (the other layers run in [`kernels`]).
trait Weight: Copy {
    /// The accumulator.
    type Acc: Copy;
    /// The bias as an accumulator (validated to fit).
    fn acc(b: i64) -> Self::Acc;
    /// `a + x · w`.
    fn mac(a: Self::Acc, x: i16, w: Self) -> Self::Acc;
    /// Widened.
    fn wide(a: Self::Acc) -> i64;
}

impl Weight for i16 {
    type Acc = i64;
    #[inline]
    fn acc(b: i64) -> i64 {
        b
    }
    #[inline]
    fn mac(a: i64, x: i16, w: i16) -> i64 {
        a + i64::from(i32::from(x) * i32::from(w))
    }
    #[inline]
    fn wide(a: i64) -> i64 {
        a
    }
}

/// Input row/column range of a window starting at `start` (may be
/// negative through padding), clipped to `0..n`, as kernel offsets.
#[inline]
fn clip(start: isize, k: usize, n: usize) -> (usize, usize) {
    let lo = usize::try_from(-start).unwrap_or(0).min(k);
    let hi = usize::try_from(isize::try_from(n).unwrap_or(isize::MAX) - start)
        .unwrap_or(0)
        .min(k);
    (lo, hi.max(lo))
}

/// `[o][taps·cin]` → `[taps·cin][o]`.
fn to_tap_major<T: Copy + Default>(w: &[T], oc: usize, cin: usize) -> Vec<T> {
    if w.is_empty() || oc == 0 || cin == 0 {
        return w.to_vec();
    }
    let per = w.len() / oc;
    let mut t = vec![T::default(); w.len()];
    for o in 0..oc {
        for k in 0..per {
            t[k * oc + o] = w[o * per + k];
        }
    }
    t
}

/// Full convolution, weights `[ky][kx][i][o]` (see [`to_tap_major`]): per
/// output pixel, the accumulators of all output channels take one outer
/// product per input value, which vectorises across the channels.
fn conv<W: Weight>(
    c: &QConv,
    weights: &[W],
    x: &[i16],
    xs: QTensor,
    ys: QTensor,
    acc: &mut [W::Acc],
    store: &mut impl FnMut(usize, usize, i64),
) {
    let (ih, iw, cin) = (usize::from(xs.h), usize::from(xs.w), usize::from(xs.c));
    let (oh, ow, oc) = (usize::from(ys.h), usize::from(ys.w), usize::from(ys.c));
    let (kh, kw) = (usize::from(c.k.0), usize::from(c.k.1));
    let (sh, sw) = (usize::from(c.stride.0), usize::from(c.stride.1));
    let (ph, pw) = (isize::from(c.pad.0), isize::from(c.pad.1));
    let acc = &mut acc[..oc];
    for oy in 0..oh {
        let y0 = isize::try_from(oy * sh).unwrap_or(0) - ph;
        let (ky0, ky1) = clip(y0, kh, ih);
        for ox in 0..ow {
            let x0 = isize::try_from(ox * sw).unwrap_or(0) - pw;
            let (kx0, kx1) = clip(x0, kw, iw);
            for (a, &b) in acc.iter_mut().zip(&c.bias) {
                *a = W::acc(b);
            }
            for ky in ky0..ky1 {
                let sy = (y0 + isize::try_from(ky).unwrap_or(0)).unsigned_abs();
                for kx in kx0..kx1 {
                    let sx = (x0 + isize::try_from(kx).unwrap_or(0)).unsigned_abs();
                    let xi = (sy * iw + sx) * cin;
                    let wt = (ky * kw + kx) * cin * oc;
                    for (i, &v) in x[xi..xi + cin].iter().enumerate() {
                        let row = &weights[wt + i * oc..wt + (i + 1) * oc];
                        for (a, &w) in acc.iter_mut().zip(row) {
                            *a = W::mac(*a, v, w);
                        }
                    }
                }
            }
            let base = (oy * ow + ox) * oc;
            for (o, &a) in acc.iter().enumerate() {
                store(base + o, o, W::wide(a));
            }
        }
    }
}

fn depthwise<W: Weight>(
    c: &QConv,
    weights: &[W],
    x: &[i16],
    xs: QTensor,
    ys: QTensor,
    acc: &mut [W::Acc],
    store: &mut impl FnMut(usize, usize, i64),
) {
    let (ih, iw, ch) = (usize::from(xs.h), usize::from(xs.w), usize::from(xs.c));
    let (oh, ow) = (usize::from(ys.h), usize::from(ys.w));
    let (kh, kw) = (usize::from(c.k.0), usize::from(c.k.1));
    let (sh, sw) = (usize::from(c.stride.0), usize::from(c.stride.1));
    let (ph, pw) = (isize::from(c.pad.0), isize::from(c.pad.1));
    let acc = &mut acc[..ch];
    for oy in 0..oh {
        let y0 = isize::try_from(oy * sh).unwrap_or(0) - ph;
        let (ky0, ky1) = clip(y0, kh, ih);
        for ox in 0..ow {
            let x0 = isize::try_from(ox * sw).unwrap_or(0) - pw;
            let (kx0, kx1) = clip(x0, kw, iw);
            for (a, &b) in acc.iter_mut().zip(&c.bias) {
                *a = W::acc(b);
            }
            for ky in ky0..ky1 {
                let sy = (y0 + isize::try_from(ky).unwrap_or(0)).unsigned_abs();
                for kx in kx0..kx1 {
                    let sx = (x0 + isize::try_from(kx).unwrap_or(0)).unsigned_abs();
                    let xi = (sy * iw + sx) * ch;
                    let wi = (ky * kw + kx) * ch;
                    for ((a, &v), &w) in acc
                        .iter_mut()
                        .zip(&x[xi..xi + ch])
                        .zip(&weights[wi..wi + ch])
                    {
                        *a = W::mac(*a, v, w);
                    }
                }
            }
            let base = (oy * ow + ox) * ch;
            for (o, &a) in acc.iter().enumerate() {
                store(base + o, o, W::wide(a));
            }
        }
    }
}

/// Half-pixel ×2 bilinear: output `2i` weighs inputs `i−1, i` by ¼, ¾ and
/// `2i+1` weighs `i, i+1` by ¾, ¼, with edges clamped (TFLite's rule).
fn resize2x(x: &[i16], xs: QTensor, y: &mut [i16]) {
    let (ih, iw, c) = (usize::from(xs.h), usize::from(xs.w), usize::from(xs.c));
    let (ow, _) = (2 * iw, 2 * ih);
    let taps = |o: usize, n: usize| -> [(usize, i32); 2] {
        let i = o / 2;
        if o.is_multiple_of(2) {
            [(i.saturating_sub(1), 1), (i, 3)]
        } else {
            [(i, 3), ((i + 1).min(n - 1), 1)]
        }
    };
    for oy in 0..2 * ih {
        let ty = taps(oy, ih);
        for ox in 0..ow {
            let tx = taps(ox, iw);
            let d = (oy * ow + ox) * c;
            for ch in 0..c {
                let mut s = 8i32;
                for &(yy, wy) in &ty {
                    for &(xx, wx) in &tx {
                        s += wy * wx * i32::from(x[(yy * iw + xx) * c + ch]);
                    }
                }
                y[d + ch] = i16::try_from(s >> 4).unwrap_or(0);
            }
        }
    }
}

/// Sigmoid of a Q[`OUT_FRAC`] logit, in Q15 (32768 = 1): a 257-entry table
/// over −8..8 in steps of 1/16, linearly interpolated; saturates outside.
pub fn sigmoid_q15(logit: i32) -> u16 {
    const _: () = assert!(OUT_FRAC == 8);
    let t = logit.saturating_add(2048).clamp(0, 4096);
    let i = usize::try_from(t >> 4).unwrap_or(0);
    let f = t & 15;
    let a = i32::from(SIGMOID[i]);
    let b = i32::from(SIGMOID[(i + 1).min(256)]);
    u16::try_from(a + (((b - a) * f + 8) >> 4)).unwrap_or(u16::MAX)
}

/// round(32768 / (1 + e^(−(i − 128) / 16))) for i in 0..=256.
const SIGMOID: [u16; 257] = [
    11, 12, 12, 13, 14, 15, 16, 17, 18, 19, 21, 22, 23, 25, 26, 28, 30, 32, 34, 36, 38, 41, 43, 46,
    49, 52, 56, 59, 63, 67, 72, 76, 81, 86, 92, 98, 104, 111, 118, 125, 133, 142, 151, 161, 171,
    182, 194, 206, 219, 233, 248, 264, 281, 299, 318, 338, 360, 383, 407, 433, 461, 490, 521, 554,
    589, 627, 666, 708, 753, 800, 851, 904, 961, 1021, 1084, 1152, 1223, 1299, 1379, 1464, 1554,
    1649, 1750, 1856, 1969, 2088, 2213, 2346, 2486, 2633, 2789, 2952, 3124, 3306, 3496, 3696, 3906,
    4126, 4357, 4599, 4851, 5115, 5391, 5678, 5978, 6289, 6613, 6949, 7297, 7658, 8031, 8416, 8813,
    9221, 9641, 10072, 10513, 10964, 11424, 11894, 12371, 12856, 13348, 13845, 14347, 14852, 15361,
    15872, 16384, 16896, 17407, 17916, 18421, 18923, 19420, 19912, 20397, 20874, 21344, 21804,
    22255, 22696, 23127, 23547, 23955, 24352, 24737, 25110, 25471, 25819, 26155, 26479, 26790,
    27090, 27377, 27653, 27917, 28169, 28411, 28642, 28862, 29072, 29272, 29462, 29644, 29816,
    29979, 30135, 30282, 30422, 30555, 30680, 30799, 30912, 31018, 31119, 31214, 31304, 31389,
    31469, 31545, 31616, 31684, 31747, 31807, 31864, 31917, 31968, 32015, 32060, 32102, 32141,
    32179, 32214, 32247, 32278, 32307, 32335, 32361, 32385, 32408, 32430, 32450, 32469, 32487,
    32504, 32520, 32535, 32549, 32562, 32574, 32586, 32597, 32607, 32617, 32626, 32635, 32643,
    32650, 32657, 32664, 32670, 32676, 32682, 32687, 32692, 32696, 32701, 32705, 32709, 32712,
    32716, 32719, 32722, 32725, 32727, 32730, 32732, 32734, 32736, 32738, 32740, 32742, 32743,
    32745, 32746, 32747, 32749, 32750, 32751, 32752, 32753, 32754, 32755, 32756, 32756, 32757,
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[allow(clippy::float_arithmetic, clippy::cast_possible_truncation)]
    fn sigmoid_matches_float() {
        // Within the table (|logit| ≤ 8): interpolation error ≤ 8 of 32768;
        // outside it saturates at the table's ends (≤ 12 off).
        for l in -4000..4000 {
            let f = 32768.0 / (1.0 + (-(f64::from(l) / 256.0)).exp());
            let d = (f64::from(sigmoid_q15(l)) - f).abs();
            let tol = if l.abs() <= 2048 { 8.0 } else { 12.0 };
            assert!(d <= tol, "logit {l}: {} vs {f}", sigmoid_q15(l));
        }
        assert_eq!(sigmoid_q15(i32::MIN), SIGMOID[0]);
        assert_eq!(sigmoid_q15(i32::MAX), SIGMOID[256]);
    }

    #[test]
    fn resize_doubles_a_ramp() {
        let xs = QTensor { h: 1, w: 4, c: 1 };
        let x = [0i16, 16, 32, 48];
        let mut y = [0i16; 16];
        resize2x(&x, xs, &mut y);
        assert_eq!(&y[..8], &[0, 4, 12, 20, 28, 36, 44, 48]);
        assert_eq!(&y[8..], &y[..8]);
    }

    #[test]
    fn requant_rounds_half_up() {
        assert_eq!(requant(3, 1 << 30, 31), 2);
        assert_eq!(requant(-3, 1 << 30, 31), -1);
        assert_eq!(requant(100, 1 << 30, 30), 100);
    }
}
