//! The quantised landmark model: the format the board loads directly.
//!
//! Produced once, off the board, by `crate::nnref::quantise` (float
//! calibration over real and synthetic frames) and vendored as
//! `models/pose_landmark_lite.kgq`; serialised with `postcard` (a compact,
//! `no_std`-friendly serde format). Everything in it is an integer:
//!
//! - activations are `i16` with one scale per tensor, symmetric (zero point
//!   0, so zero padding stays exact), at most [`ACT_MAX`] in magnitude after
//!   the calibration maximum maps to [`ACT_CALIB`];
//! - weights are `i16` of 12 bits (max |w| 2047; 16 bits in the blocks
//!   below 8×8), one scale per output channel; biases `i32` on the
//!   accumulator's scale (`i8` weights are still read and run);
//! - every requantisation is `(acc · mult + 2^(shift−1)) >> shift` with
//!   `mult` in `[2^30, 2^31)` (TFLite's fixed-point multiplier);
//! - the two output heads (landmarks, pose flag) stay at accumulator width
//!   and are written as `i32` in Q[`OUT_FRAC`] (crop pixels / logits).
//!
//! PAD operators are folded into the convolution they feed (zero padding is
//! the convolution's own border), RESHAPE and LOGISTIC at the outputs are
//! done by the caller ([`super::engine::sigmoid_q15`]), DEQUANTIZE is done by the
//! quantiser.

use serde::{Deserialize, Serialize};

/// Calibrated maximum |activation| maps to this integer.
pub const ACT_CALIB: i32 = 4095;
/// Activations are clamped to ±this (2× headroom over the calibration).
pub const ACT_MAX: i32 = 8191;
/// Fraction bits of the two `i32` outputs.
pub const OUT_FRAC: u32 = 8;
/// Format version.
pub const VERSION: u32 = 1;

/// An activation tensor, `h × w × c`, row-major with channels innermost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct QTensor {
    /// Rows.
    pub h: u16,
    /// Columns.
    pub w: u16,
    /// Channels.
    pub c: u16,
}

impl QTensor {
    /// Elements.
    pub fn len(&self) -> usize {
        usize::from(self.h) * usize::from(self.w) * usize::from(self.c)
    }

    /// Whether it has no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A convolution (full or depthwise) with its requantisation.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct QConv {
    /// Input tensor.
    pub x: u16,
    /// Output tensor.
    pub y: u16,
    /// Kernel rows and columns.
    pub k: (u8, u8),
    /// Strides (rows, columns).
    pub stride: (u8, u8),
    /// Zero rows above and columns left of the input.
    pub pad: (u8, u8),
    /// 8-bit weights (`i32` accumulators): full `[cout][kh][kw][cin]`,
    /// depthwise `[kh][kw][c]`; empty when [`Self::weights16`] is used.
    pub weights: Vec<i8>,
    /// 16-bit weights, same layout; empty when [`Self::weights`] is used.
    /// The engine runs them in its kernels (`i32` lanes) when their weight
    /// sums allow (the 12-bit layers), else in `i64` loops (the 16-bit
    /// weights of the 4×4 and 2×2 blocks).
    pub weights16: Vec<i16>,
    /// Bias per output channel, on the accumulator's scale.
    pub bias: Vec<i64>,
    /// Requantisation multiplier per output channel.
    pub mult: Vec<i32>,
    /// Requantisation shift per output channel.
    pub shift: Vec<u8>,
    /// Output clamp (fused ReLU / ReLU6 and the [`ACT_MAX`] range).
    pub lo: i16,
    /// Output clamp, upper.
    pub hi: i16,
}

/// An output head: `out[o] = (bias[o] + Σ x · w[o]) · mult[o] >> shift[o]`
/// in Q[`OUT_FRAC`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct QHead {
    /// Input tensor (read flat, `h · w · c` values).
    pub x: u16,
    /// Output slot: 0 landmarks, 1 pose flag.
    pub slot: u16,
    /// Weights `[out][h · w · c]`, per-output-channel scale, max |w| = 32767.
    pub weights: Vec<i16>,
    /// Bias per output, on the accumulator's scale.
    pub bias: Vec<i64>,
    /// Multiplier per output.
    pub mult: Vec<i32>,
    /// Shift per output.
    pub shift: Vec<u8>,
}

/// An operator of the quantised graph.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum QOp {
    /// CONV_2D.
    Conv(QConv),
    /// DEPTHWISE_CONV_2D.
    Depthwise(QConv),
    /// The CONV_2D of an output: its kernel covers the whole input (VALID),
    /// so it is a fully connected layer; `i16` weights, `i64` accumulator.
    Head(QHead),
    /// ADD: `y = (a · ma + b · mb + 2^(shift−1)) >> shift`, clamped.
    Add {
        /// First input.
        a: u16,
        /// Second input.
        b: u16,
        /// Output.
        y: u16,
        /// Multiplier of `a`.
        ma: i32,
        /// Multiplier of `b`.
        mb: i32,
        /// Shift.
        shift: u8,
        /// Clamp, lower.
        lo: i16,
        /// Clamp, upper.
        hi: i16,
    },
    /// MAX_POOL_2D, VALID, same scale in and out.
    MaxPool {
        /// Input.
        x: u16,
        /// Output.
        y: u16,
        /// Window (rows, columns).
        k: (u8, u8),
        /// Strides.
        stride: (u8, u8),
    },
    /// RESIZE_BILINEAR ×2 with half-pixel centres (weights ¼, ¾; edge
    /// clamped), same scale in and out.
    Resize2x {
        /// Input.
        x: u16,
        /// Output.
        y: u16,
    },
}

/// The whole quantised network.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct QModel {
    /// [`VERSION`].
    pub version: u32,
    /// Activation tensors; tensor 0 is the 256×256×3 input, whose integer
    /// values are the RGB bytes (scale 1/255).
    pub tensors: Vec<QTensor>,
    /// Operators in execution order.
    pub ops: Vec<QOp>,
    /// Length of output 0 (195 landmark values) and 1 (the pose flag).
    pub outputs: (u16, u16),
}

impl QModel {
    /// Serialises the model.
    pub fn to_bytes(&self) -> Vec<u8> {
        postcard::to_allocvec(self).unwrap_or_default()
    }

    /// Reads a model; `file` names the bytes in errors.
    pub fn from_bytes(file: &str, bytes: &[u8]) -> Result<Self, QModelError> {
        let m: QModel = postcard::from_bytes(bytes).map_err(|e| QModelError {
            file: file.to_string(),
            what: e.to_string(),
        })?;
        if m.version != VERSION {
            return Err(QModelError {
                file: file.to_string(),
                what: format!("format version {} (expected {VERSION})", m.version),
            });
        }
        Ok(m)
    }
}

/// A quantised model that cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("quantised model {file}: {what}")]
pub struct QModelError {
    /// The file the bytes came from.
    pub file: String,
    /// What was wrong.
    pub what: String,
}
