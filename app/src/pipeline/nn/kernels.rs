//! Integer kernels of the pose-landmark network (issue 5): CONV_2D,
//! DEPTHWISE_CONV_2D, ADD, MAX_POOL_2D, PAD, RESIZE_BILINEAR and LOGISTIC on
//! NHWC tensors of batch 1, in caller-owned slices.
//!
//! The network is MediaPipe's BlazePose GHUM lite landmark model; it is not
//! part of Lu & Jiang's method (the paper uses "a trained detector" for its
//! body parts, §2.2.1) but it is what feeds that section. These kernels are
//! its arithmetic; the graph executor that calls them lives beside this file.
//!
//! # Quantisation scheme
//!
//! A real value `r` of a tensor is stored as `q` with `r = scale · (q − zp)`:
//!
//! * **activations** are `i8` with a per-tensor scale and a zero point in
//!   `-128..=127`, or `i16` for the tensors that need the precision, then
//!   *symmetric* (zero point 0, as in TFLite's 16×8 scheme). Every kernel is
//!   generic over the [`QuantValue`] of its input(s) and output, so an `i8`
//!   layer can feed an `i16` one with no separate conversion. In general the
//!   rule is that `q − zp` must fit an `i16` (checked, [`KernelError::Param`]);
//! * **weights** are `i8`, symmetric (zero point 0), one scale per output
//!   channel (`s_w[o]`), or `i16` of up to 12 bits ([`ConvFilter::from_ohwi_i16`],
//!   [`DepthwiseFilter::from_hwc_i16`]): every weight is widened to `i16`
//!   for the dot products anyway, so finer weights cost no time; the
//!   packing refuses an `i16` filter unless each `i32` lane's `Σ |w|` is at
//!   most [`MAX_LANE_ABS_SUM`];
//! * **biases** are `i32` in units of `s_in · s_w[o]`;
//! * **accumulators** are `i32` lanes inside the dot products (each lane
//!   sums products of `|q − zp| ≤ 2^15` with weights whose `Σ |w|` is at
//!   most [`MAX_LANE_ABS_SUM`], so below `2^31`). A whole conv dot product
//!   is summed in `i32` when `max|q − zp| · max_o Σ|w[o]| ≤ 2^30` — always
//!   for `i8` activations; for `i16` ones `max|q|` is that call's input's
//!   own largest value (one pass over it), against a sum kept in
//!   [`ConvFilter`] — and in `i64` otherwise, so no intermediate ever
//!   overflows (both paths are exact: the choice never changes a bit);
//! * **requantisation** maps an accumulator to the output by a [`Requant`]:
//!   a Q31 multiplier `m ∈ [2^30, 2^31)` and a right shift `s ∈ 1..=62`, so
//!   `out = (acc · m + 2^(s−1)) >> s` — one rounding, round half up, the
//!   arithmetic of TFLite's single-rounding `MultiplyByQuantizedMultiplier`
//!   written out in `i64` (or `i128` for accumulators beyond `i32`). The
//!   result is saturated, offset by the output zero point and clamped to the
//!   fused activation's range, which [`OutputStage`] holds in the quantised
//!   domain (RELU and RELU6 are clamps there). Inside [`conv2d`] and
//!   [`depthwise_conv2d`] the `i32`-accumulator case runs in an equivalent
//!   *lane form* (`LaneRequant`): bias, rounding term and zero point are
//!   folded into per-channel constants once per call, so each output is
//!   one `u32 × u32 → u64` product, an add, a logical shift and an `i16`
//!   clamp, which vectorises on baseline SSE2 and NEON; it gives the same
//!   bits as the scalar formula (proptest `lane_requant_is_the_scalar_form`,
//!   and `conv_kernels_are_the_scalar_form` for whole convolutions).
//!
//! [`quantize_multiplier`] turns a real multiplier into a [`Requant`] and the
//! `from_*` constructors compute clamp ranges and ADD parameters; they run
//! once when the model is loaded and are the only code here that touches a
//! float. Each does IEEE-exact operations only (products, quotients,
//! `round`, scaling by powers of two), which give the same bits on every
//! platform; there is no `exp` or `log`. The sigmoid tables are built in
//! integer arithmetic for the same reason.
//!
//! # Choices
//!
//! * The input zero point is subtracted while the conv patch is gathered into
//!   an `i16` row (once per output pixel: `K` subtractions against `K · O`
//!   multiply-adds). That replaces TFLite's precomputed per-channel weight
//!   sums (`acc − zp · Σw`): it costs under 1/O of the work, keeps the zero
//!   padding of SAME convolutions exact at the borders, where the weight sum
//!   would have to be taken over the taps that are inside, and it yields the
//!   `i16 × i16` products that compilers turn into `pmaddwd`/`smlal`.
//! * Conv dot products whose sum fits `i32` (the *narrow* case below; every
//!   conv of the engine's model) run in `conv_block`: 4 output pixels × 8
//!   output channels at a time, the patch entries taken in pairs. A pair
//!   `(x[2p], x[2p+1])` of a pixel is broadcast to the four `i32` lanes of a
//!   vector and multiplied with `[w[o][2p], w[o][2p+1]]` of four output
//!   channels by `wide`'s `i16x8::dot`, which is `pmaddwd` on SSE2,
//!   `smull` + `addp` on NEON and a scalar loop elsewhere (integer: the same
//!   bits on each; no `unsafe` or `std::arch` here). [`ConvFilter`] packs
//!   the weights in that pair order at load time. This outer-product form
//!   needs no horizontal reduction per output, which made the old 16-lane
//!   reduction slow for few input channels (8 → 32 at 128×128: 1.76 → 0.87
//!   ms); it is what LLVM would not form from plain Rust (see below).
//!   Loading the 4 pixels' pairs as one vector and shuffling, instead of 4
//!   scalar broadcasts, made no difference (measured as below). Dot
//!   products that may exceed `i32` run through the same blocks over the
//!   filter's chunks of pairs, each short enough that every output's
//!   `Σ |w|` in it is at most [`MAX_LANE_ABS_SUM`] (so its `i32` partial
//!   sum is exact), and the chunks are summed in `i64`.
//!   Depthwise convs accumulate 8 channels at a time over the taps (16 or
//!   2×8 channels were vectorised lane by lane and ran 2× slower).
//! * Requantisation: the scalar `(acc + bias)·m + 2^(s−1) >> s`, clamp,
//!   cost about 14 instructions an output (an `i64` product, a variable
//!   shift, two compares), which was most of the time of the small 1×1
//!   convs and of the depthwise ones. Rewritten as `((acc ⊕ 2^31)·m + C) >>
//!   s + k` (see `LaneRequant`) it needs no signed 64-bit product, no
//!   bias add and no `i32` clamp (the clamp runs on `i16`: `packssdw`,
//!   `pmaxsw`, `pminsw`), and compiles to 8-lane SSE2 code, about 8
//!   instructions an output with per-lane shifts (for 524 K outputs of 32
//!   channels: 10.1 M → 4.5 M instructions counted by valgrind, best of 40
//!   1.3 → 0.6 ms, against the best branch-free scalar form, in a scratch
//!   harness outside the repository). Tried and dropped: clamping the
//!   accumulator first (`i32` min/max cost 4 SSE2 instructions each) and
//!   making the shift uniform by scaling (the multiplier has no spare bit).
//!   A 1×1 conv over unpadded `i16` pixels (zero point 0) reads the input
//!   pixel in place instead of copying it into a patch.
//! * Tried and dropped for the 1×1 convs before `wide` (same bits,
//!   slower): an outer-product kernel in plain Rust (LLVM forms `pmaddwd`
//!   only from full reductions, so every 4 products cost 2 `pmaddwd` and
//!   shuffles; 1.2–4× slower except at 8 input channels), 2 pixels per
//!   weight row, 2 outputs per step and rows of a constant length (each
//!   1.1–3× slower: the compiler stopped using `pmaddwd` or spilled).
//! * Tried and dropped with `wide` (same bits; per-operator bests of the
//!   `landmark` bench, variants switched at run time in one process,
//!   3 interleaved rounds): requantising a 4-pixel × 8-channel block
//!   transposed, one channel's 4 pixels per vector so that its shift is a
//!   single `psrlq` count (1×1 convs 8.4 → 9.6 ms: the per-channel splats
//!   and two transposes cost more than the per-lane shifts they save), and
//!   a depthwise kernel over 4 pixels × 8 channels with two taps
//!   interleaved per `dot` (depthwise 6.4 → 6.5–6.6 ms alone, 7.1 ms with
//!   the block requantisation: its time is the requantisation and the
//!   loads, not the multiplies).
//! * Padding: SAME as TFLite (`out = ceil(in / stride)`, the total pad
//!   `max((out − 1)·stride + k − in, 0)` split with the smaller half at the
//!   top/left), VALID, or [`Padding::Explicit`] rows and columns on each
//!   side, so that a PAD that feeds a conv can be folded into it.
//!   MAX_POOL ignores padded positions.
//! * RESIZE_BILINEAR uses TFLite's source coordinates exactly (rational
//!   arithmetic, then a Q.[`RESIZE_FRAC_BITS`] fraction), with `align_corners`
//!   and `half_pixel_centers` as TFLite defines them.
//!
//! # Tolerances (tested against an `f64` reference that dequantises,
//! computes and requantises with round-half-up)
//!
//! | kernel | max difference |
//! |---|---|
//! | conv2d, depthwise_conv2d, requantize | 1 LSB (0 except within `2^-23` LSB of a tie) |
//! | add | 1 LSB |
//! | max_pool2d, pad | exact |
//! | resize_bilinear | 1 LSB |
//! | [`LogisticI8`] | 1 LSB (the table is within `2^-26` of the exact sigmoid) |
//! | [`LogisticI16`] | 1 LSB (interpolation error ≤ 0.1 LSB of Q15) |
//!
//! No kernel allocates, panics on bad input or uses `unsafe`; shapes and
//! buffer lengths are checked once per call and the inner loops run over
//! `chunks_exact` slices without bounds checks.
//!
//! # Speed
//!
//! `cargo bench -p kinogram --bench nn_kernels`, on this 2-core machine
//! while other jobs kept the load average between 6 and 11 (criterion
//! medians; in brackets the best of 200 back-to-back calls in one process,
//! closer to an idle core), measured before the lane-form requantisation
//! (for its effect see the side-by-side figures in the `engine` and `nn`
//! module docs; a run after it at load average ≈ 7, not side by side, gave
//! medians of 7.3 / 6.3 / 4.6 / 4.9 ms; with the `wide` conv kernel, at
//! load average ≈ 5.5, `cargo bench -p kinogram --bench nn_kernels --
//! conv1x1` gave medians of 3.24 ms (`i8`) and 3.53 ms (`i16`) for the two
//! 1×1 convs; the side-by-side speed-up of the whole model is in the
//! `engine` doc):
//!
//! | kernel | MACs | median | (best) | GMAC/s at best |
//! |---|---|---|---|---|
//! | 1×1 conv 64×64×48 → 96, `i8` | 18.9 M | 4.3 ms | (1.73 ms) | 10.9 |
//! | 1×1 conv 64×64×48 → 96, `i16` | 18.9 M | 5.3 ms | (1.76 ms) | 10.7 |
//! | 3×3 depthwise 128×128×24, `i8` | 3.5 M | 4.4 ms | (1.57 ms; 1.48 with a shared shift) | 2.3 |
//! | 3×3 depthwise 128×128×24, `i16` | 3.5 M | 3.9 ms | (1.36 ms) | 2.6 |
//!
//! ADD of 128×128×24 `i16` (or `i8`) tensors: best 0.52 ms (0.59 for
//! `i8`), 1.3 ns per element, with the split `i32` evaluation described at
//! [`AddParams`]; the plain `i64` formula took 2.8 ms (scalar on SSE2).
//!
//! Built with `-C target-cpu=x86-64-v3` (AVX2; best of 200 in the same
//! conditions): conv 11.3 GMAC/s (unchanged: it is bound by the per-output
//! work at K = 48), depthwise 2.8 GMAC/s, and the `i64` ADD 0.30 ms. The
//! results are the same bits either way.
//!
//! The lite model (counted from its graph) has 49 1×1 convs with 141 M
//! MACs, 5 other convs with 15.6 M, 34 depthwise convs with 41 M MACs over
//! 3.5 M outputs, 25 ADDs over 1.9 M elements, and 2.3 M elements of
//! PAD / RESIZE / MAX_POOL output. At the rates above that is roughly
//! 13 ms of 1×1 convs, 15–18 ms of depthwise convs (the requantisation of
//! their 3.5 M outputs is the larger part), 2.5 ms of ADD and 2 ms of the
//! rest on one baseline x86-64 core under this load.

use thiserror::Error;
use wide::bytemuck::cast;
use wide::{i16x8, i32x4};

/// Largest conv patch (`kh · kw · in_channels`, rounded up to 16) that
/// [`ConvFilter`] accepts; it bounds the `i32` lane accumulators (see the
/// module doc) and sizes the patch buffer on the stack (8 KiB).
pub const MAX_PATCH: usize = 4096;

/// Largest `Σ |w|` over the weights that one `i32` lane accumulates (a
/// conv dot-product lane, or one depthwise channel over its taps): with
/// `|q − zp| ≤ 2^15` every lane stays below `2^31`. Always met by `i8`
/// weights (at most 256 per lane, `256 · 128 = 2^15`); checked when `i16`
/// weights are packed.
pub const MAX_LANE_ABS_SUM: i64 = (1 << 16) - 1;

/// Largest depthwise kernel (`kh · kw`): 256 products of at most `2^22`
/// keep the `i32` accumulator below `2^30`.
pub const MAX_DEPTHWISE_TAPS: usize = 256;

/// Lanes of the dot products: 16 `i32`s, one 512-bit or four 128-bit vectors.
const LANES: usize = 16;

/// Fractional bits of the bilinear-resize weights along each axis.
pub const RESIZE_FRAC_BITS: u32 = 20;

/// Why a kernel refused its arguments.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum KernelError {
    /// A buffer does not have the length its shape implies.
    #[error("{kernel}: buffer `{buffer}` has {got} elements, {want} expected")]
    BufferLen {
        /// The kernel that checked.
        kernel: &'static str,
        /// Which argument.
        buffer: &'static str,
        /// Its length.
        got: usize,
        /// The length its shape implies.
        want: usize,
    },
    /// The output shape is not what the input shape and parameters give.
    #[error("{kernel}: output shape {got:?}, expected {want:?}")]
    OutputShape {
        /// The kernel that checked.
        kernel: &'static str,
        /// The shape passed.
        got: Shape,
        /// The shape the parameters give.
        want: Shape,
    },
    /// A parameter is outside what the kernel supports.
    #[error("{kernel}: {what}")]
    Param {
        /// The kernel (or helper) that checked.
        kernel: &'static str,
        /// What is wrong.
        what: &'static str,
    },
}

fn param(kernel: &'static str, what: &'static str) -> KernelError {
    KernelError::Param { kernel, what }
}

fn check_len(
    kernel: &'static str,
    buffer: &'static str,
    got: usize,
    want: usize,
) -> Result<(), KernelError> {
    if got == want {
        Ok(())
    } else {
        Err(KernelError::BufferLen {
            kernel,
            buffer,
            got,
            want,
        })
    }
}

/// The shape of an NHWC tensor of batch 1: `h` rows of `w` pixels of `c`
/// channels, channels contiguous.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Shape {
    /// Rows.
    pub h: usize,
    /// Pixels per row.
    pub w: usize,
    /// Channels per pixel.
    pub c: usize,
}

impl Shape {
    /// A shape of `h × w × c`.
    pub const fn new(h: usize, w: usize, c: usize) -> Self {
        Self { h, w, c }
    }

    /// Number of elements, `None` on overflow.
    pub fn len(&self) -> Option<usize> {
        self.h.checked_mul(self.w)?.checked_mul(self.c)
    }

    /// True when some dimension is zero.
    pub fn is_empty(&self) -> bool {
        self.h == 0 || self.w == 0 || self.c == 0
    }
}

fn shape_len(kernel: &'static str, s: Shape) -> Result<usize, KernelError> {
    s.len().ok_or(param(kernel, "tensor size overflows usize"))
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for i8 {}
    impl Sealed for i16 {}
}

/// An activation element type: `i8` or `i16`.
pub trait QuantValue: Copy + Default + Ord + sealed::Sealed + 'static {
    /// Smallest value, as `i32`.
    const MIN: i32;
    /// Largest value, as `i32`.
    const MAX: i32;
    /// True for 16-bit values, whose dot products are summed in `i64`.
    const WIDE: bool;
    /// The value as `i32`.
    fn get(self) -> i32;
    /// `v` clamped to the type's range.
    fn saturate(v: i32) -> Self;
    /// `v`, which the caller has clamped to the type's range.
    fn narrow(v: i32) -> Self;
    /// `(q − zp) · w` for a zero point accepted by [`QuantValue`]'s rule
    /// and a weight in `-128..=127`, exact.
    fn centred_mul(q: Self, zp: i16, w: i16) -> i32;
    /// The slice itself when `Self` is `i16` (a conv patch can then be read
    /// in place), else `None`.
    fn as_i16(s: &[Self]) -> Option<&[i16]>;
}

impl QuantValue for i8 {
    const MIN: i32 = i8::MIN as i32;
    const MAX: i32 = i8::MAX as i32;
    const WIDE: bool = false;
    #[inline(always)]
    fn get(self) -> i32 {
        i32::from(self)
    }
    #[inline(always)]
    #[allow(clippy::cast_possible_truncation)] // clamped to the i8 range first
    fn saturate(v: i32) -> Self {
        v.clamp(-128, 127) as i8
    }
    #[inline(always)]
    #[allow(clippy::cast_possible_truncation)] // in range by contract
    fn narrow(v: i32) -> Self {
        v as i8
    }
    #[inline(always)]
    fn centred_mul(q: Self, zp: i16, w: i16) -> i32 {
        // |q − zp| ≤ 255 and |w| ≤ 128: the product fits an i16 exactly
        // (one 16-bit multiply per lane).
        i32::from((i16::from(q) - zp).wrapping_mul(w))
    }
    #[inline(always)]
    fn as_i16(_: &[Self]) -> Option<&[i16]> {
        None
    }
}

impl QuantValue for i16 {
    const MIN: i32 = i16::MIN as i32;
    const MAX: i32 = i16::MAX as i32;
    const WIDE: bool = true;
    #[inline(always)]
    fn get(self) -> i32 {
        i32::from(self)
    }
    #[inline(always)]
    #[allow(clippy::cast_possible_truncation)] // clamped to the i16 range first
    fn saturate(v: i32) -> Self {
        v.clamp(-32768, 32767) as i16
    }
    #[inline(always)]
    #[allow(clippy::cast_possible_truncation)] // in range by contract
    fn narrow(v: i32) -> Self {
        v as i16
    }
    #[inline(always)]
    fn centred_mul(q: Self, zp: i16, w: i16) -> i32 {
        // The zero point of an i16 tensor is 0 (checked), so q − zp = q.
        i32::from(q.wrapping_sub(zp)) * i32::from(w)
    }
    #[inline(always)]
    fn as_i16(s: &[Self]) -> Option<&[i16]> {
        Some(s)
    }
}

/// Checks that `q − zp` fits an `i16` for every `q` of type `T` (the rule
/// that lets the dot products use `i16` operands).
fn check_zero_point<T: QuantValue>(kernel: &'static str, zp: i32) -> Result<(), KernelError> {
    let lo = i32::from(i16::MIN);
    let hi = i32::from(i16::MAX);
    if T::MIN.checked_sub(zp).is_some_and(|v| v >= lo)
        && T::MAX.checked_sub(zp).is_some_and(|v| v <= hi)
    {
        Ok(())
    } else {
        Err(param(
            kernel,
            "zero point out of range (i8: -128..=127, i16: must be 0)",
        ))
    }
}

/// `q − zp` as an `i16`; callers have run [`check_zero_point`].
#[inline(always)]
#[allow(clippy::cast_possible_truncation)] // fits by check_zero_point
fn centre<T: QuantValue>(q: T, zp: i32) -> i16 {
    (q.get() - zp) as i16
}

// ---------------------------------------------------------------------------
// Requantisation
// ---------------------------------------------------------------------------

/// A real multiplier `multiplier / 2^shift` with `multiplier` in
/// `[0, 2^31)` (normalised to `[2^30, 2^31)` by [`quantize_multiplier`])
/// and `shift` in `1..=62`: the Q31 multiplier and right shift of TFLite's
/// quantised kernels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Requant {
    multiplier: i32,
    shift: u32,
}

impl Requant {
    /// The multiplier that maps everything to 0.
    pub const ZERO: Self = Self {
        multiplier: 0,
        shift: 31,
    };

    /// A multiplier of exactly 1.
    pub const ONE: Self = Self {
        multiplier: 1 << 30,
        shift: 30,
    };

    /// `multiplier / 2^shift`; `multiplier` must be non-negative (it is in
    /// `[2^30, 2^31)` when normalised, smaller when it shares the shift of
    /// a larger one, see [`quantize_multipliers_shared`]) and `shift` in
    /// `1..=62`.
    pub fn new(multiplier: i32, shift: u32) -> Result<Self, KernelError> {
        if multiplier >= 0 && (1..=62).contains(&shift) {
            Ok(Self { multiplier, shift })
        } else {
            Err(param(
                "Requant::new",
                "multiplier must be non-negative and shift in 1..=62",
            ))
        }
    }

    /// The Q31 multiplier.
    pub fn multiplier(self) -> i32 {
        self.multiplier
    }

    /// The right shift.
    pub fn shift(self) -> u32 {
        self.shift
    }

    /// `round(x · multiplier / 2^shift)`, ties towards +∞, saturated to
    /// `i64`. Exact for every `x` (an `i64` product when `x` fits `i32`,
    /// else `i128`).
    #[inline(always)]
    pub fn apply(self, x: i64) -> i64 {
        let m = i64::from(self.multiplier);
        let round = 1i64 << (self.shift - 1);
        if let Ok(x32) = i32::try_from(x) {
            // |x · m| < 2^62, so the sum cannot overflow.
            (i64::from(x32) * m + round) >> self.shift
        } else {
            let p = (i128::from(x) * i128::from(m) + i128::from(round)) >> self.shift;
            i64::try_from(p).unwrap_or(if p < 0 { i64::MIN } else { i64::MAX })
        }
    }

    /// [`Requant::apply`] for an `i32` accumulator, result saturated to `i32`.
    #[inline(always)]
    pub fn apply_i32(self, x: i32) -> i32 {
        let v =
            (i64::from(x) * i64::from(self.multiplier) + (1i64 << (self.shift - 1))) >> self.shift;
        saturate_i32(v)
    }
}

#[inline(always)]
#[allow(clippy::cast_possible_truncation)] // clamped to the i32 range first
fn saturate_i32(v: i64) -> i32 {
    v.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
}

/// Splits a finite positive `f64` into `(f, e)` with `x = f · 2^e`,
/// `f ∈ [0.5, 1)`, by reading the IEEE bits (exact, platform independent).
/// Load time only, like [`quantize_multiplier`].
#[allow(clippy::float_arithmetic)]
fn frexp(x: f64) -> (f64, i32) {
    let bits = x.to_bits();
    let exp_field = i32::try_from((bits >> 52) & 0x7ff).unwrap_or(0);
    if exp_field == 0 {
        // Subnormal: scale into the normal range first (exact).
        let (f, e) = frexp_normal(x * f64::from_bits(0x4350_0000_0000_0000)); // 2^54
        return (f, e - 54);
    }
    frexp_normal(x)
}

fn frexp_normal(x: f64) -> (f64, i32) {
    let bits = x.to_bits();
    let exp_field = i32::try_from((bits >> 52) & 0x7ff).unwrap_or(0);
    // Replace the exponent by that of 0.5 (biased 1022).
    let f = f64::from_bits((bits & !(0x7ff << 52)) | (1022 << 52));
    (f, exp_field - 1022)
}

/// Turns a real multiplier into a [`Requant`] (`m / 2^s` nearest to `real`,
/// relative error ≤ 2^-31). Runs at model load time, never per inference.
///
/// Floats are allowed here (the pipeline denies them) because this is the
/// bridge from the model file's float scales to the integer engine, and every
/// operation is IEEE-exact (bit extraction, a scaling by 2^31 and `round`),
/// so the result is the same on every platform.
///
/// Zero and multipliers below `2^-32` give [`Requant::ZERO`] (they turn any
/// accumulator the kernels can produce into less than half an LSB);
/// negative, non-finite or values of `2^30` or more are an error.
#[allow(clippy::float_arithmetic)]
pub fn quantize_multiplier(real: f64) -> Result<Requant, KernelError> {
    const WHAT: &str = "quantize_multiplier";
    if !real.is_finite() || real < 0.0 {
        return Err(param(WHAT, "multiplier must be finite and non-negative"));
    }
    if real == 0.0 {
        return Ok(Requant::ZERO);
    }
    let (f, mut e) = frexp(real);
    // f ∈ [0.5, 1) → m ∈ [2^30, 2^31].
    let mut m = (f * 2_147_483_648.0).round();
    if m >= 2_147_483_648.0 {
        m = 1_073_741_824.0;
        e += 1;
    }
    // real ≈ m · 2^(e − 31), so shift = 31 − e.
    let shift = 31 - e;
    if shift > 62 {
        return Ok(Requant::ZERO);
    }
    if shift < 1 {
        return Err(param(WHAT, "multiplier must be below 2^30"));
    }
    #[allow(clippy::cast_possible_truncation)] // m ∈ [2^30, 2^31), integral
    let multiplier = m as i32;
    Requant::new(multiplier, u32::try_from(shift).unwrap_or(31))
}

/// Per-channel multipliers that share one shift (the kernels need no shared
/// shift any more: their lane-form requantisation vectorises per-channel
/// shifts; this stays for quantisers that want one): the
/// largest real is normalised as by [`quantize_multiplier`], the others are
/// `round(real · 2^shift)`. A channel whose real is `2^-k` of the largest
/// keeps `31 − k` bits, so its outputs are off by at most `|out| · 2^(k−31)`
/// LSB before rounding (`2^-8` LSB for an `i16` output at `k = 8`). Load
/// time; floats as in [`quantize_multiplier`].
#[allow(clippy::float_arithmetic)]
pub fn quantize_multipliers_shared(reals: &[f64]) -> Result<Vec<Requant>, KernelError> {
    const WHAT: &str = "quantize_multipliers_shared";
    let mut max = 0.0f64;
    for &r in reals {
        if !r.is_finite() || r < 0.0 {
            return Err(param(WHAT, "multipliers must be finite and non-negative"));
        }
        max = max.max(r);
    }
    let big = quantize_multiplier(max)?;
    let shift = big.shift();
    let scale = f64::from_bits((1023 + u64::from(shift)) << 52); // 2^shift
    reals
        .iter()
        .map(|&r| {
            #[allow(clippy::cast_possible_truncation)] // ≤ the normalised maximum < 2^31
            let m = (r * scale).round().min(f64::from(i32::MAX)) as i32;
            Requant::new(m, shift)
        })
        .collect()
}

/// The fused activation of a TFLite op.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FusedActivation {
    /// No clamp.
    #[default]
    None,
    /// `max(x, 0)`.
    Relu,
    /// `min(max(x, 0), 6)`.
    Relu6,
}

/// Where an accumulator goes after requantisation: the output zero point and
/// the clamp of the fused activation, both in the output's quantised domain
/// (`act_min ≤ q ≤ act_max`, zero point included, as TFLite's
/// `output_activation_min/max`). The clamp is also limited to the output
/// type's range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputStage {
    /// Output zero point.
    pub zero_point: i32,
    /// Smallest output value.
    pub act_min: i32,
    /// Largest output value.
    pub act_max: i32,
}

impl Default for OutputStage {
    fn default() -> Self {
        Self {
            zero_point: 0,
            act_min: i32::MIN,
            act_max: i32::MAX,
        }
    }
}

impl OutputStage {
    /// The stage of an output of `scale` and `zero_point` with `act` fused,
    /// for element type `T`. Runs at load time; floats as in
    /// [`quantize_multiplier`] (a quotient and a `round`, IEEE-exact).
    #[allow(clippy::float_arithmetic)]
    pub fn from_activation<T: QuantValue>(
        act: FusedActivation,
        scale: f64,
        zero_point: i32,
    ) -> Result<Self, KernelError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(param("OutputStage", "scale must be finite and positive"));
        }
        let quant = |r: f64| -> i32 {
            let q = (r / scale).round() + f64::from(zero_point);
            #[allow(clippy::cast_possible_truncation)] // clamped first
            let v = q.clamp(f64::from(T::MIN), f64::from(T::MAX)) as i32;
            v
        };
        let (act_min, act_max) = match act {
            FusedActivation::None => (T::MIN, T::MAX),
            FusedActivation::Relu => (quant(0.0), T::MAX),
            FusedActivation::Relu6 => (quant(0.0), quant(6.0)),
        };
        Ok(Self {
            zero_point,
            act_min,
            act_max,
        })
    }

    /// `(lo, hi)` clamp for type `T`, and an error when it is empty.
    fn range<T: QuantValue>(&self, kernel: &'static str) -> Result<(i32, i32), KernelError> {
        let lo = self.act_min.max(T::MIN);
        let hi = self.act_max.min(T::MAX);
        if lo <= hi {
            Ok((lo, hi))
        } else {
            Err(param(kernel, "empty activation range"))
        }
    }
}

/// `clamp(rq(acc) + zp, lo, hi)`.
#[inline(always)]
fn finish<O: QuantValue>(acc: i64, rq: Requant, zp: i32, lo: i32, hi: i32) -> O {
    let v = rq.apply(acc).saturating_add(i64::from(zp));
    #[allow(clippy::cast_possible_truncation)] // clamped to [lo, hi] ⊂ i32 first
    let v = v.max(i64::from(lo)).min(i64::from(hi)) as i32;
    O::saturate(v)
}

/// [`finish`] for an `i32` accumulator: one `i64` product, no branches.
#[inline(always)]
fn finish32<O: QuantValue>(acc: i32, rq: Requant, zp: i32, lo: i32, hi: i32) -> O {
    // |acc · m| < 2^62, so neither the sum nor the offset overflows.
    let v = (i64::from(acc) * i64::from(rq.multiplier) + (1i64 << (rq.shift - 1))) >> rq.shift;
    let v = v + i64::from(zp);
    #[allow(clippy::cast_possible_truncation)] // clamped to [lo, hi] ⊂ i32 first
    let v = v.max(i64::from(lo)).min(i64::from(hi)) as i32;
    O::narrow(v)
}

/// [`finish32`] of `acc + bias` for a dot product with `|acc| ≤ 2^30` (the
/// bound of every `i32` accumulator here): `|(acc + bias) · m| < 2^62.6`, and
/// with the rounding term below `2^63`, so the sum needs no saturation.
#[inline(always)]
fn finish_biased<O: QuantValue>(acc: i32, bias: i32, rq: Requant, zp: i32, lo: i32, hi: i32) -> O {
    let x = i64::from(acc) + i64::from(bias);
    let v = (x * i64::from(rq.multiplier) + (1i64 << (rq.shift - 1))) >> rq.shift;
    let v = v + i64::from(zp);
    #[allow(clippy::cast_possible_truncation)] // clamped to [lo, hi] ⊂ i32 first
    let v = v.max(i64::from(lo)).min(i64::from(hi)) as i32;
    O::narrow(v)
}

/// Largest channel count whose requantisation runs in the lane form of
/// [`LaneRequant`] (its constants live on the stack: 24 bytes a channel).
const MAX_LANE_CHANNELS: usize = 1024;

/// [`finish_biased`] for every output channel of one call, rewritten so
/// that it vectorises on baseline SSE2 and on NEON with the same bits.
///
/// For an `i32` accumulator `a`, bias `b`, multiplier `m < 2^31` and shift
/// `s`, let `u = a + 2^31` (as `u32`: the sign bit flipped) and
/// `T = (b − 2^31)·m + 2^(s−1) = K·2^s + C` with `0 ≤ C < 2^s`. Then
/// `(a + b)·m + 2^(s−1) = u·m + C + K·2^s`, so
/// `((a + b)·m + 2^(s−1)) >> s = ((u·m + C) >> s) + K` exactly, where
/// `u·m + C < 2^63 + 2^62` is one `u32 × u32 → u64` product (`pmuludq`,
/// `umull`) and one add, and the shift is a logical one. With the output
/// zero point folded into `k = K + zp`, the result `r` is formed in
/// wrapping `u32` arithmetic, which is exact because `r` is checked to fit
/// an `i32` over the whole accumulator range at set-up
/// ([`LaneRequant::prepare`]); the clamp to `[lo, hi]` runs on `i16`
/// (`packssdw`, `pmaxsw`, `pminsw`), exact because `lo` and `hi` lie in
/// the `i16` range. A proptest checks it against [`finish_biased`].
struct LaneRequant {
    m: [u32; MAX_LANE_CHANNELS],
    s: [u64; MAX_LANE_CHANNELS],
    c: [u64; MAX_LANE_CHANNELS],
    k: [i32; MAX_LANE_CHANNELS],
    n: usize,
    lo: i16,
    hi: i16,
}

impl LaneRequant {
    /// Uninitialised constants (call [`Self::prepare`]).
    fn new() -> Self {
        Self {
            m: [0; MAX_LANE_CHANNELS],
            s: [0; MAX_LANE_CHANNELS],
            c: [0; MAX_LANE_CHANNELS],
            k: [0; MAX_LANE_CHANNELS],
            n: 0,
            lo: 0,
            hi: 0,
        }
    }

    /// Fills the constants of `bias` and `requant` with output zero point
    /// `zp` and clamp `[lo, hi]` (within `i16`), for accumulators
    /// `|a| ≤ bound(o)`. False (use [`finish_biased`]) when there are too
    /// many channels or some `r` could leave the `i32` range.
    fn prepare(
        &mut self,
        bias: &[i32],
        requant: &[Requant],
        (zp, lo, hi): (i32, i32, i32),
        bound: impl Fn(usize) -> i64,
    ) -> bool {
        let n = bias.len();
        let (Ok(lo16), Ok(hi16)) = (i16::try_from(lo), i16::try_from(hi)) else {
            return false;
        };
        if n > MAX_LANE_CHANNELS || requant.len() != n {
            return false;
        }
        for (o, (&b, &rq)) in bias.iter().zip(requant).enumerate() {
            let (m, s) = (i128::from(rq.multiplier), rq.shift);
            let half = 1i128 << (s - 1);
            let r = |a: i128| ((a + i128::from(b)) * m + half) >> s;
            let a_max = i128::from(bound(o).clamp(0, i64::from(i32::MAX)));
            let (lo_r, hi_r) = (r(-a_max) + i128::from(zp), r(a_max) + i128::from(zp));
            if lo_r < i128::from(i32::MIN) || hi_r > i128::from(i32::MAX) {
                return false;
            }
            let t = (i128::from(b) - (1i128 << 31)) * m + half;
            let big_k = t >> s;
            let c = t - (big_k << s);
            let (Ok(m32), Ok(c64)) = (u32::try_from(rq.multiplier), u64::try_from(c)) else {
                return false;
            };
            self.m[o] = m32;
            self.s[o] = u64::from(s);
            self.c[o] = c64;
            // Only the value mod 2^32 matters (wrapping arithmetic).
            #[allow(clippy::cast_possible_truncation)]
            let k = (big_k + i128::from(zp)) as i32;
            self.k[o] = k;
        }
        self.n = n;
        self.lo = lo16;
        self.hi = hi16;
        true
    }

    /// Requantises `acc` (channels `c0..c0 + acc.len()`) into `dst`.
    #[inline(always)]
    fn apply<O: QuantValue>(&self, c0: usize, acc: &[i32], dst: &mut [O]) {
        let n = acc.len().min(dst.len());
        let (m, s, c, k) = (
            &self.m[c0..c0 + n],
            &self.s[c0..c0 + n],
            &self.c[c0..c0 + n],
            &self.k[c0..c0 + n],
        );
        let (a8, a_rest) = acc[..n].as_chunks::<8>();
        let (d8, d_rest) = dst[..n].as_chunks_mut::<8>();
        let (m8, m_rest) = m.as_chunks::<8>();
        let (s8, s_rest) = s.as_chunks::<8>();
        let (c8, c_rest) = c.as_chunks::<8>();
        let (k8, k_rest) = k.as_chunks::<8>();
        for (((((d, a), m), s), c), k) in d8.iter_mut().zip(a8).zip(m8).zip(s8).zip(c8).zip(k8) {
            let mut r = [0i16; 8];
            for t in 0..8 {
                r[t] = self.lane(a[t], m[t], s[t], c[t], k[t]);
            }
            for (d, &v) in d.iter_mut().zip(&r) {
                *d = O::narrow(i32::from(v));
            }
        }
        for (((((d, &a), &m), &s), &c), &k) in d_rest
            .iter_mut()
            .zip(a_rest)
            .zip(m_rest)
            .zip(s_rest)
            .zip(c_rest)
            .zip(k_rest)
        {
            *d = O::narrow(i32::from(self.lane(a, m, s, c, k)));
        }
    }

    /// One lane: see the type's doc.
    #[inline(always)]
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    fn lane(&self, a: i32, m: u32, s: u64, c: u64, k: i32) -> i16 {
        let u = (a as u32) ^ 0x8000_0000;
        let p = u64::from(u) * u64::from(m) + c;
        // s ≤ 62; the low 32 bits of p >> s plus k are r mod 2^32.
        let r = ((p >> (s & 63)) as u32).wrapping_add(k as u32) as i32;
        (r.clamp(i32::from(i16::MIN), i32::from(i16::MAX)) as i16)
            .max(self.lo)
            .min(self.hi)
    }
}

/// Elementwise `out = clamp(rq(q − in_zp) + out.zero_point)`: changes the
/// scale, zero point or type (`i8` ↔ `i16`) of a tensor.
pub fn requantize<I: QuantValue, O: QuantValue>(
    input: &[I],
    input_zero_point: i32,
    rq: Requant,
    out_stage: &OutputStage,
    output: &mut [O],
) -> Result<(), KernelError> {
    const K: &str = "requantize";
    check_len(K, "output", output.len(), input.len())?;
    check_zero_point::<I>(K, input_zero_point)?;
    let (lo, hi) = out_stage.range::<O>(K)?;
    let zp = out_stage.zero_point;
    for (o, &q) in output.iter_mut().zip(input) {
        *o = finish32(q.get() - input_zero_point, rq, zp, lo, hi);
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// Convolution geometry
// ---------------------------------------------------------------------------

/// TFLite padding of a convolution or pool.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Padding {
    /// `out = ceil(in / stride)`, zero padding, the extra row/column (when
    /// the total is odd) at the bottom/right.
    #[default]
    Same,
    /// No padding: `out = (in − k) / stride + 1`.
    Valid,
    /// Explicit zero rows/columns (a PAD folded into the op):
    /// `out = (in + before + after − k) / stride + 1` on each axis.
    Explicit {
        /// Rows above.
        top: usize,
        /// Rows below.
        bottom: usize,
        /// Columns left.
        left: usize,
        /// Columns right.
        right: usize,
    },
}

/// Output size and leading pad of one axis: `(out, pad_before)`. For
/// [`Padding::Explicit`] this is the vertical axis (`top`, `bottom`).
pub fn output_size(
    input: usize,
    kernel: usize,
    stride: usize,
    padding: Padding,
) -> Result<(usize, usize), KernelError> {
    const K: &str = "output_size";
    if kernel == 0 || stride == 0 {
        return Err(param(K, "kernel size and stride must be positive"));
    }
    match padding {
        Padding::Same => {
            let out = input.div_ceil(stride);
            let total = (out.saturating_sub(1) * stride + kernel).saturating_sub(input);
            Ok((out, total / 2))
        }
        Padding::Valid => {
            if input < kernel {
                return Err(param(K, "VALID window larger than the input"));
            }
            Ok(((input - kernel) / stride + 1, 0))
        }
        Padding::Explicit { top, bottom, .. } => {
            let total = input
                .checked_add(top)
                .and_then(|v| v.checked_add(bottom))
                .ok_or(param(K, "padded size overflows"))?;
            if total < kernel {
                return Err(param(K, "window larger than the padded input"));
            }
            Ok(((total - kernel) / stride + 1, top))
        }
    }
}

/// Strides and padding of a windowed op.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// Vertical stride (≥ 1).
    pub stride_h: usize,
    /// Horizontal stride (≥ 1).
    pub stride_w: usize,
    /// Padding rule.
    pub padding: Padding,
}

impl Default for Window {
    fn default() -> Self {
        Self {
            stride_h: 1,
            stride_w: 1,
            padding: Padding::Same,
        }
    }
}

/// Geometry of a windowed op after validation.
#[derive(Debug, Clone, Copy)]
struct Geometry {
    out: Shape,
    pad_t: usize,
    pad_l: usize,
}

impl Window {
    fn geometry(
        &self,
        input: Shape,
        kh: usize,
        kw: usize,
        out_c: usize,
    ) -> Result<Geometry, KernelError> {
        let (oh, pad_t) = output_size(input.h, kh, self.stride_h, self.padding)?;
        let horizontal = match self.padding {
            Padding::Explicit {
                left,
                right,
                top: _,
                bottom: _,
            } => Padding::Explicit {
                top: left,
                bottom: right,
                left: 0,
                right: 0,
            },
            other => other,
        };
        let (ow, pad_l) = output_size(input.w, kw, self.stride_w, horizontal)?;
        Ok(Geometry {
            out: Shape::new(oh, ow, out_c),
            pad_t,
            pad_l,
        })
    }
}

/// Range of kernel taps `k` with `0 ≤ origin + k < size`, where the window
/// starts at `o · stride − pad`: `(k_start, k_end, first input index)`.
#[inline(always)]
fn tap_range(o: usize, stride: usize, pad: usize, k: usize, size: usize) -> (usize, usize, usize) {
    let start = o * stride; // window start + pad
                            // Clamped to k: with explicit padding a window may lie wholly in it.
    let k0 = pad.saturating_sub(start).min(k);
    let k1 = k.min((size + pad).saturating_sub(start));
    let first = (start + k0).saturating_sub(pad);
    (k0, k1.max(k0), first)
}

// ---------------------------------------------------------------------------
// CONV_2D
// ---------------------------------------------------------------------------

/// Conv weights packed at load time: TFLite's OHWI `i8` (or `i16`) filter
/// widened to `i16` in the pair order of `conv_block` (see the field docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConvFilter {
    out_ch: usize,
    kh: usize,
    kw: usize,
    in_ch: usize,
    row: usize,
    /// The weights for [`conv_block`]: per block of [`OUT_BLOCK`]
    /// output channels, per pair of patch entries `(2p, 2p + 1)`, two
    /// vectors `[w[o][2p], w[o][2p + 1]]` for `o = 8b..8b + 4` and
    /// `8b + 4..8b + 8` (zero beyond the patch and the channels).
    pairs: Vec<[[i16; 8]; 2]>,
    /// Pairs per block: `ceil(kh · kw · in_ch / 2)`.
    n_pairs: usize,
    /// Pair ranges over which every output's `Σ |w|` is at most
    /// [`MAX_LANE_ABS_SUM`]: the `i32` partial sums of the `i64` path.
    chunks: Vec<(usize, usize)>,
    /// `max_o Σ |w[o]|`: bounds the dot products.
    max_abs_sum: i64,
}

impl ConvFilter {
    /// Packs an OHWI filter (`out_ch × kh × kw × in_ch`, TFLite's CONV_2D
    /// layout). Allocates; call at load time.
    pub fn from_ohwi(
        data: &[i8],
        out_ch: usize,
        kh: usize,
        kw: usize,
        in_ch: usize,
    ) -> Result<Self, KernelError> {
        Self::pack(data, out_ch, kh, kw, in_ch)
    }

    /// Packs an OHWI filter of `i16` weights (finer than `i8`). The filter
    /// is refused unless, for each row split into 16 interleaved lanes
    /// (every 16th weight), each lane's `Σ |w|` is at most
    /// [`MAX_LANE_ABS_SUM`] — the rule the engine uses to choose these
    /// kernels for a layer. `i8` filters always pass.
    pub fn from_ohwi_i16(
        data: &[i16],
        out_ch: usize,
        kh: usize,
        kw: usize,
        in_ch: usize,
    ) -> Result<Self, KernelError> {
        Self::pack(data, out_ch, kh, kw, in_ch)
    }

    fn pack<W: Copy + Into<i16>>(
        data: &[W],
        out_ch: usize,
        kh: usize,
        kw: usize,
        in_ch: usize,
    ) -> Result<Self, KernelError> {
        const K: &str = "ConvFilter";
        if out_ch == 0 || kh == 0 || kw == 0 || in_ch == 0 {
            return Err(param(K, "filter dimensions must be positive"));
        }
        let patch = Shape::new(kh, kw, in_ch)
            .len()
            .ok_or(param(K, "filter too large"))?;
        let row = patch.div_ceil(LANES) * LANES;
        if row > MAX_PATCH {
            return Err(param(K, "patch (kh·kw·in_ch) above MAX_PATCH"));
        }
        check_len(K, "data", data.len(), out_ch * patch)?;
        let mut weights = vec![0i16; out_ch * row];
        for (dst, src) in weights.chunks_exact_mut(row).zip(data.chunks_exact(patch)) {
            for (d, &s) in dst.iter_mut().zip(src) {
                *d = s.into();
            }
        }
        let mut max_abs_sum = 0i64;
        for r in weights.chunks_exact(row) {
            let mut lanes = [0i64; LANES];
            for chunk in r.chunks_exact(LANES) {
                for (l, &w) in lanes.iter_mut().zip(chunk) {
                    *l += i64::from(w).abs();
                }
            }
            if lanes.iter().any(|&l| l > MAX_LANE_ABS_SUM) {
                return Err(param(K, "a lane's weight sum exceeds MAX_LANE_ABS_SUM"));
            }
            max_abs_sum = max_abs_sum.max(lanes.iter().sum());
        }
        let n_pairs = patch.div_ceil(2);
        let mut pairs = vec![[[0i16; 8]; 2]; out_ch.div_ceil(OUT_BLOCK) * n_pairs];
        for (b, block) in pairs.chunks_exact_mut(n_pairs).enumerate() {
            for (p, v) in block.iter_mut().enumerate() {
                for (o, w) in (b * OUT_BLOCK..out_ch.min((b + 1) * OUT_BLOCK)).zip(0..) {
                    for t in 0..2 {
                        if 2 * p + t < patch {
                            v[w / 4][2 * (w % 4) + t] = weights[o * row + 2 * p + t];
                        }
                    }
                }
            }
        }
        // Greedy chunks; one pair alone sums at most 2 · 2^15 − 2 per
        // output, within the bound.
        let mut chunks = Vec::new();
        let mut sums = vec![0i64; out_ch];
        let mut start = 0;
        for p in 0..n_pairs {
            let pair_sum = |o: usize| {
                let w = |k: usize| weights.get(o * row + k).map_or(0, |&w| i64::from(w).abs());
                w(2 * p) + w(2 * p + 1)
            };
            if (0..out_ch).any(|o| sums[o] + pair_sum(o) > MAX_LANE_ABS_SUM) {
                chunks.push((start, p));
                start = p;
                sums.fill(0);
            }
            for (o, s) in sums.iter_mut().enumerate() {
                *s += pair_sum(o);
            }
        }
        chunks.push((start, n_pairs));
        Ok(Self {
            out_ch,
            kh,
            kw,
            in_ch,
            row,
            pairs,
            n_pairs,
            chunks,
            max_abs_sum,
        })
    }

    /// Output channels.
    pub fn out_channels(&self) -> usize {
        self.out_ch
    }

    /// Input channels.
    pub fn in_channels(&self) -> usize {
        self.in_ch
    }

    /// `(kh, kw)`.
    pub fn kernel_size(&self) -> (usize, usize) {
        (self.kh, self.kw)
    }

    /// Bytes held by the packed weights.
    pub fn packed_bytes(&self) -> usize {
        self.pairs.len() * 32 + self.chunks.len() * 16
    }
}

/// Output channels per block of [`conv_block`]: two `i32x4` accumulators.
const OUT_BLOCK: usize = 8;

/// Output pixels per pass of [`conv_block`] over a weight block: 4 pixels
/// × 2 accumulators + 2 weight vectors + 1 broadcast fill 11 of the 16
/// SSE2 / 32 NEON vector registers.
const PIX_BLOCK: usize = 4;

/// Accumulators of one [`conv_block`] call: per pixel, 8 output channels.
type BlockAcc = [[i32; OUT_BLOCK]; PIX_BLOCK];

/// Dot products of [`PIX_BLOCK`] patches with one block of [`OUT_BLOCK`]
/// filter rows: `xs[p][j]` holds entries `2p, 2p + 1` of pixel `j`'s patch
/// as two `i16`s in one `i32`; it is broadcast to all four lanes and
/// multiplied with `w[p]` by `i16x8::dot` (`pmaddwd` on SSE2, `smull` +
/// `addp` on NEON, a scalar loop elsewhere: the same bits), which adds
/// the two products of a pair into the lane of its output channel.
///
/// Exact in wrapping `i32` when every dot product and every partial sum
/// is at most `2^31` in magnitude — the caller's `narrow` bound
/// (`max|q − zp| · max_o Σ|w[o]| ≤ 2^30`) covers both, since each partial
/// sum is a sum over a subset of one output's terms.
#[inline(always)]
fn conv_block(xs: &[[i32; PIX_BLOCK]], w: &[[[i16; 8]; 2]]) -> BlockAcc {
    let mut acc = [[i32x4::ZERO; 2]; PIX_BLOCK];
    for (x, w) in xs.iter().zip(w) {
        let (w0, w1) = (i16x8::new(w[0]), i16x8::new(w[1]));
        for (a, &xj) in acc.iter_mut().zip(x) {
            let xv: i16x8 = cast(i32x4::splat(xj));
            a[0] += xv.dot(w0);
            a[1] += xv.dot(w1);
        }
    }
    acc.map(cast::<[i32x4; 2], [i32; OUT_BLOCK]>)
}

/// Parameters of [`conv2d`] and [`depthwise_conv2d`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ConvParams {
    /// Strides and padding.
    pub window: Window,
    /// Zero point of the input.
    pub input_zero_point: i32,
    /// Output zero point and fused-activation clamp.
    pub output: OutputStage,
}

/// Output shape of [`conv2d`] for `input`.
pub fn conv2d_output_shape(
    p: &ConvParams,
    input: Shape,
    filter: &ConvFilter,
) -> Result<Shape, KernelError> {
    Ok(p.window
        .geometry(input, filter.kh, filter.kw, filter.out_ch)?
        .out)
}

/// CONV_2D: `output[y][x][o] = clamp(rq[o](Σ (in − zp) · w[o] + bias[o]) +
/// out_zp)` over the `kh × kw × in_ch` window at `(y·stride − pad, x·stride −
/// pad)`, padded with the real value 0.
///
/// `bias` and `requant` have one entry per output channel (`requant[o]` is
/// `s_in · s_w[o] / s_out`). `output` has `out_shape`, which must equal
/// [`conv2d_output_shape`].
#[allow(clippy::too_many_arguments)]
pub fn conv2d<I: QuantValue, O: QuantValue>(
    p: &ConvParams,
    input: &[I],
    in_shape: Shape,
    filter: &ConvFilter,
    bias: &[i32],
    requant: &[Requant],
    output: &mut [O],
    out_shape: Shape,
) -> Result<(), KernelError> {
    const K: &str = "conv2d";
    check_len(K, "input", input.len(), shape_len(K, in_shape)?)?;
    if in_shape.c != filter.in_ch {
        return Err(param(K, "input channels differ from the filter's"));
    }
    let g = p
        .window
        .geometry(in_shape, filter.kh, filter.kw, filter.out_ch)?;
    if g.out != out_shape {
        return Err(KernelError::OutputShape {
            kernel: K,
            got: out_shape,
            want: g.out,
        });
    }
    check_len(K, "output", output.len(), shape_len(K, out_shape)?)?;
    check_len(K, "bias", bias.len(), filter.out_ch)?;
    check_len(K, "requant", requant.len(), filter.out_ch)?;
    check_zero_point::<I>(K, p.input_zero_point)?;
    let (lo, hi) = p.output.range::<O>(K)?;
    let zp_in = p.input_zero_point;
    let zp_out = p.output.zero_point;
    let (c, kw, row) = (in_shape.c, filter.kw, filter.row);
    let (sh, sw) = (p.window.stride_h, p.window.stride_w);
    if out_shape.is_empty() {
        return Ok(());
    }

    // The patch; entries of padded taps and the tail beyond kh·kw·c stay 0.
    let mut patch_buf = [0i16; MAX_PATCH];
    let patch = &mut patch_buf[..row];
    let pixel_taps = filter.kh * kw;
    // The i32 path is exact when every dot product is at most 2^30:
    // |q − zp| ≤ amax and Σ|w| ≤ max_abs_sum bound it (always true for i8
    // activations). For i16 ones amax is this input's own largest |q|,
    // one pass over it: both paths are exact, so the choice never changes
    // a bit.
    let amax = if I::WIDE {
        input
            .iter()
            .map(|&q| (q.get() - zp_in).abs())
            .max()
            .map_or(0, i64::from)
    } else {
        i64::from((I::MAX - zp_in).max(zp_in - I::MIN))
    };
    let narrow = amax.saturating_mul(filter.max_abs_sum) <= 1 << 30;
    let full_window = g.pad_t == 0 && g.pad_l == 0 && p.window.padding == Padding::Valid;
    // A 1×1 window over unpadded `i16` pixels is its own patch: no copy.
    let in_place = if filter.kh == 1 && kw == 1 && g.pad_t == 0 && g.pad_l == 0 && zp_in == 0 {
        I::as_i16(input)
    } else {
        None
    };
    // The patch of output pixel `idx`: the input pixel itself, or `patch`
    // filled from the window (zero at padded taps).
    let gather = |idx: usize, patch: &mut [i16], direct_ok: bool| -> Option<usize> {
        let (oy, ox) = (idx / out_shape.w, idx % out_shape.w);
        let (ky0, ky1, iy0) = tap_range(oy, sh, g.pad_t, filter.kh, in_shape.h);
        let (kx0, kx1, ix0) = tap_range(ox, sw, g.pad_l, kw, in_shape.w);
        // (A 1×1 tap beyond an explicit bottom/right pad is all padding.)
        if direct_ok && ky1 > ky0 && kx1 > kx0 {
            return Some((iy0 * in_shape.w + ix0) * c);
        }
        let partial = !(full_window || (ky0 == 0 && ky1 == filter.kh && kx0 == 0 && kx1 == kw));
        if partial {
            patch[..pixel_taps * c].fill(0);
        }
        let rows = if kx1 > kx0 { ky0..ky1 } else { 0..0 };
        for (ky, iy) in rows.zip(iy0..) {
            let src_row = &input[(iy * in_shape.w + ix0) * c..][..(kx1 - kx0) * c];
            let dst_row = &mut patch[(ky * kw + kx0) * c..][..(kx1 - kx0) * c];
            for (d, &s) in dst_row.iter_mut().zip(src_row) {
                *d = centre(s, zp_in);
            }
        }
        None
    };

    // Blocks of PIX_BLOCK pixels × OUT_BLOCK channels in `conv_block`.
    // Narrow dot products (|acc| ≤ 2^30) are summed whole in i32 and
    // requantised in the lane form; the others in i32 over each of the
    // filter's chunks, then in i64.
    let mut lanes = LaneRequant::new();
    let use_lanes = narrow && lanes.prepare(bias, requant, (zp_out, lo, hi), |_| 1 << 30);
    let np = filter.n_pairs;
    let mut xs_buf = [[0i32; PIX_BLOCK]; MAX_PATCH / 2];
    let xs = &mut xs_buf[..np];
    let n_px = out_shape.h * out_shape.w;
    let oc = filter.out_ch;
    for idx0 in (0..n_px).step_by(PIX_BLOCK) {
        let n = PIX_BLOCK.min(n_px - idx0);
        for j in 0..PIX_BLOCK {
            if j >= n {
                for x in xs.iter_mut() {
                    x[j] = 0;
                }
                continue;
            }
            let direct = gather(idx0 + j, patch, in_place.is_some());
            let src: &[i16] = match (direct, in_place) {
                (Some(at), Some(x)) => &x[at..][..c],
                _ => patch,
            };
            let (src_pairs, odd) = src.as_chunks::<2>();
            for (x, &pair) in xs.iter_mut().zip(src_pairs) {
                x[j] = cast::<[i16; 2], i32>(pair);
            }
            // An odd-length pixel read in place: its last entry pairs with 0.
            if let (Some(&last), Some(x)) = (odd.first(), xs.get_mut(src_pairs.len())) {
                x[j] = cast::<[i16; 2], i32>([last, 0]);
            }
        }
        let dst = &mut output[idx0 * oc..(idx0 + n) * oc];
        for (b, wblock) in filter.pairs.chunks_exact(np).enumerate() {
            let c0 = b * OUT_BLOCK;
            let width = OUT_BLOCK.min(oc - c0);
            if !narrow {
                let mut wide = [[0i64; OUT_BLOCK]; PIX_BLOCK];
                for &(p0, p1) in &filter.chunks {
                    let (Some(x), Some(w)) = (xs.get(p0..p1), wblock.get(p0..p1)) else {
                        continue;
                    };
                    for (s, a) in wide.iter_mut().zip(conv_block(x, w)) {
                        for (s, a) in s.iter_mut().zip(a) {
                            *s += i64::from(a);
                        }
                    }
                }
                for (acc, d) in wide.iter().zip(dst.chunks_exact_mut(oc)) {
                    for (((o, &a), &b), &rq) in d[c0..c0 + width]
                        .iter_mut()
                        .zip(acc)
                        .zip(&bias[c0..])
                        .zip(&requant[c0..])
                    {
                        *o = finish(a + i64::from(b), rq, zp_out, lo, hi);
                    }
                }
                continue;
            }
            let acc = conv_block(xs, wblock);
            for (acc, d) in acc.iter().zip(dst.chunks_exact_mut(oc)) {
                let (acc, d) = (&acc[..width], &mut d[c0..c0 + width]);
                if use_lanes {
                    lanes.apply(c0, acc, d);
                } else {
                    for (((o, &a), &b), &rq) in
                        d.iter_mut().zip(acc).zip(&bias[c0..]).zip(&requant[c0..])
                    {
                        *o = finish_biased(a, b, rq, zp_out, lo, hi);
                    }
                }
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// DEPTHWISE_CONV_2D
// ---------------------------------------------------------------------------

/// Depthwise weights packed at load time: TFLite's `1 × kh × kw × c` `i8`
/// filter (depth multiplier 1) widened to `i16`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DepthwiseFilter {
    kh: usize,
    kw: usize,
    c: usize,
    weights: Vec<i16>,
    /// `Σ |w|` of each channel over its taps: bounds its accumulator.
    abs_sums: Vec<i64>,
    /// A weight outside `-128..=127`: `i16` inputs only.
    wide: bool,
}

impl DepthwiseFilter {
    /// Packs a `kh × kw × c` filter. Allocates; call at load time.
    pub fn from_hwc(data: &[i8], kh: usize, kw: usize, c: usize) -> Result<Self, KernelError> {
        Self::pack(data, kh, kw, c)
    }

    /// Packs a `kh × kw × c` filter of `i16` weights; refused unless every
    /// channel's `Σ |w|` over its taps is at most [`MAX_LANE_ABS_SUM`]. A
    /// filter with a weight beyond the `i8` range runs on `i16` inputs only.
    pub fn from_hwc_i16(data: &[i16], kh: usize, kw: usize, c: usize) -> Result<Self, KernelError> {
        Self::pack(data, kh, kw, c)
    }

    fn pack<W: Copy + Into<i16>>(
        data: &[W],
        kh: usize,
        kw: usize,
        c: usize,
    ) -> Result<Self, KernelError> {
        const K: &str = "DepthwiseFilter";
        if kh == 0 || kw == 0 || c == 0 {
            return Err(param(K, "filter dimensions must be positive"));
        }
        let n = Shape::new(kh, kw, c)
            .len()
            .ok_or(param(K, "filter too large"))?;
        check_len(K, "data", data.len(), n)?;
        let weights: Vec<i16> = data.iter().map(|&w| w.into()).collect();
        let mut sums = vec![0i64; c];
        for tap in weights.chunks_exact(c) {
            for (s, &w) in sums.iter_mut().zip(tap) {
                *s += i64::from(w).abs();
            }
        }
        if sums.iter().any(|&s| s > MAX_LANE_ABS_SUM) {
            return Err(param(K, "a channel's weight sum exceeds MAX_LANE_ABS_SUM"));
        }
        let wide = weights.iter().any(|&w| !(-128..=127).contains(&w));
        Ok(Self {
            kh,
            kw,
            c,
            weights,
            abs_sums: sums,
            wide,
        })
    }

    /// Channels.
    pub fn channels(&self) -> usize {
        self.c
    }

    /// `(kh, kw)`.
    pub fn kernel_size(&self) -> (usize, usize) {
        (self.kh, self.kw)
    }
}

/// Output shape of [`depthwise_conv2d`] for `input`.
pub fn depthwise_output_shape(
    p: &ConvParams,
    input: Shape,
    filter: &DepthwiseFilter,
) -> Result<Shape, KernelError> {
    Ok(p.window
        .geometry(input, filter.kh, filter.kw, filter.c)?
        .out)
}

/// Accumulates one block of `N` channels of one output pixel over the valid
/// taps and writes it out.
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
#[inline(always)]
fn depthwise_block<I: QuantValue, O: QuantValue, const N: usize, const G: usize>(
    input: &[I],
    filter: &DepthwiseFilter,
    c0: usize,
    taps: &[(usize, usize)],
    zp_in: i32,
    bias: &[i32],
    requant: &[Requant],
    lanes: Option<&LaneRequant>,
    dst: &mut [O],
    out: (i32, i32, i32),
) {
    // Fits: check_zero_point accepted it.
    #[allow(clippy::cast_possible_truncation)]
    let zp_in = zp_in as i16;
    // G groups of N lanes. Measured: N = 8, G = 1 vectorises cleanly for
    // i8 and i16; N = 16 or G = 2 made the compiler build vectors lane by
    // lane and ran 2× slower.
    let mut acc = [[0i32; N]; G];
    let width = N * G;
    for &(io, wo) in taps {
        let src = &input[io + c0..][..width];
        let w = &filter.weights[wo + c0..][..width];
        let (src, _) = src.as_chunks::<N>();
        let (w, _) = w.as_chunks::<N>();
        for ((a, sv), wv) in acc.iter_mut().zip(src).zip(w) {
            for l in 0..N {
                // |q − zp| ≤ 2^15 and this channel's Σ|w| ≤ MAX_LANE_ABS_SUM
                // (checked at packing): no overflow.
                a[l] += I::centred_mul(sv[l], zp_in, wv[l]);
            }
        }
    }
    let acc = acc.as_flattened();
    let (zp_out, lo, hi) = out;
    if let Some(lanes) = lanes {
        lanes.apply(c0, acc, dst);
    } else {
        for (((o, &a), &b), &rq) in dst.iter_mut().zip(acc).zip(bias).zip(requant) {
            *o = finish_biased(a, b, rq, zp_out, lo, hi);
        }
    }
}

/// DEPTHWISE_CONV_2D with depth multiplier 1: `output[y][x][c] =
/// clamp(rq[c](Σ_taps (in[..][c] − zp) · w[ky][kx][c] + bias[c]) + out_zp)`,
/// padded with the real value 0. `bias` and `requant` have one entry per
/// channel.
#[allow(clippy::too_many_arguments)]
pub fn depthwise_conv2d<I: QuantValue, O: QuantValue>(
    p: &ConvParams,
    input: &[I],
    in_shape: Shape,
    filter: &DepthwiseFilter,
    bias: &[i32],
    requant: &[Requant],
    output: &mut [O],
    out_shape: Shape,
) -> Result<(), KernelError> {
    const K: &str = "depthwise_conv2d";
    check_len(K, "input", input.len(), shape_len(K, in_shape)?)?;
    if in_shape.c != filter.c {
        return Err(param(K, "input channels differ from the filter's"));
    }
    if filter.kh * filter.kw > MAX_DEPTHWISE_TAPS {
        return Err(param(K, "kernel above MAX_DEPTHWISE_TAPS taps"));
    }
    if filter.wide && !I::WIDE {
        // The i8 product is formed in i16, exact for |w| ≤ 128 only.
        return Err(param(K, "i16 weights beyond the i8 range need i16 input"));
    }
    let g = p
        .window
        .geometry(in_shape, filter.kh, filter.kw, filter.c)?;
    if g.out != out_shape {
        return Err(KernelError::OutputShape {
            kernel: K,
            got: out_shape,
            want: g.out,
        });
    }
    check_len(K, "output", output.len(), shape_len(K, out_shape)?)?;
    check_len(K, "bias", bias.len(), filter.c)?;
    check_len(K, "requant", requant.len(), filter.c)?;
    check_zero_point::<I>(K, p.input_zero_point)?;
    let (lo, hi) = p.output.range::<O>(K)?;
    let out = (p.output.zero_point, lo, hi);
    let zp_in = p.input_zero_point;
    let c = filter.c;
    if out_shape.is_empty() {
        return Ok(());
    }
    let mut offsets = [(0usize, 0usize); MAX_DEPTHWISE_TAPS];
    // Every channel's accumulator is at most max|q − zp| · Σ|w| < 2^31.
    let qmax = i64::from((I::MAX - zp_in).max(zp_in - I::MIN));
    let mut lane_rq = LaneRequant::new();
    let lanes = lane_rq
        .prepare(bias, requant, out, |o| {
            qmax.saturating_mul(filter.abs_sums.get(o).copied().unwrap_or(i64::MAX))
        })
        .then_some(&lane_rq);
    for (idx, dst) in output.chunks_exact_mut(c).enumerate() {
        let (oy, ox) = (idx / out_shape.w, idx % out_shape.w);
        let (ky0, ky1, iy0) = tap_range(oy, p.window.stride_h, g.pad_t, filter.kh, in_shape.h);
        let (kx0, kx1, ix0) = tap_range(ox, p.window.stride_w, g.pad_l, filter.kw, in_shape.w);
        // Offsets of the valid taps in the input and the filter, computed
        // once per pixel for all channel blocks.
        let mut n = 0;
        for (ky, iy) in (ky0..ky1).zip(iy0..) {
            for (kx, ix) in (kx0..kx1).zip(ix0..) {
                if let Some(slot) = offsets.get_mut(n) {
                    *slot = ((iy * in_shape.w + ix) * c, (ky * filter.kw + kx) * c);
                    n += 1;
                }
            }
        }
        let taps = &offsets[..n];
        let mut c0 = 0;
        while c0 + 8 <= c {
            depthwise_block::<I, O, 8, 1>(
                input,
                filter,
                c0,
                taps,
                zp_in,
                &bias[c0..c0 + 8],
                &requant[c0..c0 + 8],
                lanes,
                &mut dst[c0..c0 + 8],
                out,
            );
            c0 += 8;
        }
        while c0 < c {
            depthwise_block::<I, O, 1, 1>(
                input,
                filter,
                c0,
                taps,
                zp_in,
                &bias[c0..=c0],
                &requant[c0..=c0],
                lanes,
                &mut dst[c0..=c0],
                out,
            );
            c0 += 1;
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// ADD
// ---------------------------------------------------------------------------

/// Parameters of [`add`]: `out = clamp(((a − z1)·m1 + (b − z2)·m2 +
/// 2^(shift−1)) >> shift + zp)`, where `m1 / 2^shift ≈ s1 / s_out` and
/// `m2 / 2^shift ≈ s2 / s_out` share one shift (the larger multiplier is
/// normalised to `[2^28, 2^29)`). One product per input and a single
/// rounding, instead of TFLite's three roundings through a common
/// intermediate scale; the error from the multipliers is below
/// `2^-12` LSB. Build with [`AddParams::from_scales`].
///
/// With `shift` in `16..=45` and multipliers below `2^29` (what
/// `from_scales` gives for any ratio of scales between `2^-16` and `2^13`)
/// the kernel evaluates the same formula exactly in `i32`: each multiplier
/// is split as `h·2^15 + l`, the four `i16 × i16` products are summed in
/// two `i32`s and recombined with `⌊(P_h·2^15 + P_l + 2^(s−1)) / 2^s⌋ =
/// (P_h + ⌊P_l / 2^15⌋ + 2^(s−16)) >> (s − 15)`, which vectorises on
/// SSE2 and NEON; otherwise in `i64`. Both give the same bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AddParams {
    /// Zero point of the first input.
    pub input1_zero_point: i32,
    /// Multiplier of the first input, in `[0, 2^31)`.
    pub input1_multiplier: i32,
    /// Zero point of the second input.
    pub input2_zero_point: i32,
    /// Multiplier of the second input, in `[0, 2^31)`.
    pub input2_multiplier: i32,
    /// The shared right shift, `1..=62`.
    pub shift: u32,
    /// Output zero point and fused-activation clamp.
    pub output_stage: OutputStage,
}

impl AddParams {
    /// The parameters for inputs `(s1, z1)`, `(s2, z2)` of types `A`, `B`
    /// and an output of scale `s_out` with `output_stage`. Runs at load
    /// time; floats as in [`quantize_multiplier`] (quotients, scalings by
    /// powers of two and `round`, IEEE-exact).
    #[allow(clippy::float_arithmetic)]
    pub fn from_scales<A: QuantValue, B: QuantValue>(
        (s1, z1): (f64, i32),
        (s2, z2): (f64, i32),
        s_out: f64,
        output_stage: OutputStage,
    ) -> Result<Self, KernelError> {
        const K: &str = "AddParams";
        let ok = |s: f64| s.is_finite() && s > 0.0;
        if !(ok(s1) && ok(s2) && ok(s_out)) {
            return Err(param(K, "scales must be finite and positive"));
        }
        check_zero_point::<A>(K, z1)?;
        check_zero_point::<B>(K, z2)?;
        let (r1, r2) = (s1 / s_out, s2 / s_out);
        let big = quantize_multiplier(r1.max(r2))?;
        if big == Requant::ZERO {
            return Err(param(K, "input scales negligible against the output's"));
        }
        // Normalise the larger multiplier to [2^28, 2^29) rather than
        // [2^30, 2^31): the split-product path of `add` needs m < 2^29.
        let shift = big.shift().saturating_sub(2);
        if shift == 0 {
            return Err(param(K, "input scales above 2^28 times the output's"));
        }
        let scale = f64::from_bits((1023 + u64::from(shift)) << 52); // 2^shift
        let fixed = |r: f64| -> i32 {
            // r · 2^shift ≤ the normalised multiplier < 2^31.
            #[allow(clippy::cast_possible_truncation)]
            let m = (r * scale).round().min(f64::from(i32::MAX)) as i32;
            m
        };
        Ok(Self {
            input1_zero_point: z1,
            input1_multiplier: fixed(r1),
            input2_zero_point: z2,
            input2_multiplier: fixed(r2),
            shift,
            output_stage,
        })
    }
}

/// ADD of two tensors of the same shape (no broadcasting), see
/// [`AddParams`].
pub fn add<A: QuantValue, B: QuantValue, O: QuantValue>(
    p: &AddParams,
    a: &[A],
    b: &[B],
    output: &mut [O],
) -> Result<(), KernelError> {
    const K: &str = "add";
    check_len(K, "b", b.len(), a.len())?;
    check_len(K, "output", output.len(), a.len())?;
    check_zero_point::<A>(K, p.input1_zero_point)?;
    check_zero_point::<B>(K, p.input2_zero_point)?;
    if !(1..=62).contains(&p.shift) || p.input1_multiplier < 0 || p.input2_multiplier < 0 {
        return Err(param(
            K,
            "shift must be in 1..=62 and multipliers non-negative",
        ));
    }
    let (lo, hi) = p.output_stage.range::<O>(K)?;
    let (lo, hi) = (i64::from(lo), i64::from(hi));
    let zp = i64::from(p.output_stage.zero_point);
    let (z1, z2) = (p.input1_zero_point, p.input2_zero_point);
    let (m1, m2) = (
        i64::from(p.input1_multiplier),
        i64::from(p.input2_multiplier),
    );
    let split = (16..=45).contains(&p.shift)
        && p.input1_multiplier < 1 << 29
        && p.input2_multiplier < 1 << 29;
    if split {
        add_split(p, a, b, output, (lo, hi));
        return Ok(());
    }
    let (shift, round) = (p.shift, 1i64 << (p.shift - 1));
    for ((o, &x), &y) in output.iter_mut().zip(a).zip(b) {
        // |q − zp| ≤ 2^15 and m < 2^31: each product is below 2^46, the
        // sum with the rounding term below 2^62.
        let v = (i64::from(x.get() - z1) * m1 + i64::from(y.get() - z2) * m2 + round) >> shift;
        #[allow(clippy::cast_possible_truncation)] // clamped to [lo, hi] ⊂ i32 first
        let v = (v + zp).max(lo).min(hi) as i32;
        *o = O::narrow(v);
    }
    Ok(())
}

/// The `i32` evaluation of [`add`] (see [`AddParams`]); the caller has
/// checked `shift ∈ 16..=45` and both multipliers `< 2^29`.
#[allow(clippy::cast_possible_truncation)] // the halves fit i16: h < 2^14, l < 2^15
fn add_split<A: QuantValue, B: QuantValue, O: QuantValue>(
    p: &AddParams,
    a: &[A],
    b: &[B],
    output: &mut [O],
    (lo, hi): (i64, i64),
) {
    let (lo, hi) = (lo as i32, hi as i32);
    let (z1, z2) = (p.input1_zero_point, p.input2_zero_point);
    let (h1, l1) = (
        i32::from((p.input1_multiplier >> 15) as i16),
        i32::from((p.input1_multiplier & 0x7fff) as i16),
    );
    let (h2, l2) = (
        i32::from((p.input2_multiplier >> 15) as i16),
        i32::from((p.input2_multiplier & 0x7fff) as i16),
    );
    let round_h = 1i32 << (p.shift - 16);
    let down = p.shift - 15;
    let zp = p.output_stage.zero_point;
    for ((o, &x), &y) in output.iter_mut().zip(a).zip(b) {
        // |dx|, |dy| ≤ 2^15: |P_h| < 2^30, |P_l| < 2^31 − 2^16, and the
        // recombined sum below 2^30 + 2^16 + 2^29.
        let dx = i32::from(centre(x, z1));
        let dy = i32::from(centre(y, z2));
        let ph = dx * h1 + dy * h2;
        let pl = dx * l1 + dy * l2;
        let v = ((ph + (pl >> 15) + round_h) >> down) + zp;
        *o = O::narrow(v.max(lo).min(hi));
    }
}

// ---------------------------------------------------------------------------
// MAX_POOL_2D
// ---------------------------------------------------------------------------

/// Parameters of [`max_pool2d`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PoolParams {
    /// Strides and padding.
    pub window: Window,
    /// Window height.
    pub filter_h: usize,
    /// Window width.
    pub filter_w: usize,
    /// Fused-activation clamp (`zero_point` is unused: input and output
    /// share their quantisation, as TFLite requires).
    pub output: OutputStage,
}

impl Default for PoolParams {
    fn default() -> Self {
        Self {
            window: Window {
                stride_h: 2,
                stride_w: 2,
                padding: Padding::Valid,
            },
            filter_h: 2,
            filter_w: 2,
            output: OutputStage::default(),
        }
    }
}

/// Output shape of [`max_pool2d`] for `input`.
pub fn pool_output_shape(p: &PoolParams, input: Shape) -> Result<Shape, KernelError> {
    Ok(p.window
        .geometry(input, p.filter_h, p.filter_w, input.c)?
        .out)
}

/// MAX_POOL_2D: the maximum over the window's positions inside the input
/// (padded positions are ignored), clamped to the activation range.
pub fn max_pool2d<T: QuantValue>(
    p: &PoolParams,
    input: &[T],
    in_shape: Shape,
    output: &mut [T],
    out_shape: Shape,
) -> Result<(), KernelError> {
    const K: &str = "max_pool2d";
    check_len(K, "input", input.len(), shape_len(K, in_shape)?)?;
    let g = p
        .window
        .geometry(in_shape, p.filter_h, p.filter_w, in_shape.c)?;
    if g.out != out_shape {
        return Err(KernelError::OutputShape {
            kernel: K,
            got: out_shape,
            want: g.out,
        });
    }
    check_len(K, "output", output.len(), shape_len(K, out_shape)?)?;
    let (lo, hi) = p.output.range::<T>(K)?;
    let (lo, hi) = (T::narrow(lo), T::narrow(hi));
    let c = in_shape.c;
    if out_shape.is_empty() {
        return Ok(());
    }
    for (idx, dst) in output.chunks_exact_mut(c).enumerate() {
        let (oy, ox) = (idx / out_shape.w, idx % out_shape.w);
        let (ky0, ky1, iy0) = tap_range(oy, p.window.stride_h, g.pad_t, p.filter_h, in_shape.h);
        let (kx0, kx1, ix0) = tap_range(ox, p.window.stride_w, g.pad_l, p.filter_w, in_shape.w);
        // SAME and VALID windows always overlap the input, so at least one
        // tap is inside and `lo` is replaced.
        dst.fill(T::narrow(T::MIN));
        for iy in iy0..iy0 + (ky1 - ky0) {
            for ix in ix0..ix0 + (kx1 - kx0) {
                let src = &input[(iy * in_shape.w + ix) * c..][..c];
                for (d, &v) in dst.iter_mut().zip(src) {
                    *d = (*d).max(v);
                }
            }
        }
        for d in dst.iter_mut() {
            *d = (*d).clamp(lo, hi);
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// PAD
// ---------------------------------------------------------------------------

/// Amounts of a [`pad`]: elements added before and after each axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PadParams {
    /// Rows, columns and channels added before the input's.
    pub before: Shape,
    /// Rows, columns and channels added after the input's.
    pub after: Shape,
}

/// Output shape of [`pad`] for `input`.
pub fn pad_output_shape(p: &PadParams, input: Shape) -> Result<Shape, KernelError> {
    let add = |a: usize, b: usize, c: usize| {
        a.checked_add(b)
            .and_then(|v| v.checked_add(c))
            .ok_or(param("pad", "padded size overflows"))
    };
    Ok(Shape::new(
        add(input.h, p.before.h, p.after.h)?,
        add(input.w, p.before.w, p.after.w)?,
        add(input.c, p.before.c, p.after.c)?,
    ))
}

/// PAD: copies `input` into the middle of `output` and fills the rest with
/// `value` (the quantised real 0, i.e. the zero point, for TFLite's PAD).
pub fn pad<T: QuantValue>(
    p: &PadParams,
    input: &[T],
    in_shape: Shape,
    value: T,
    output: &mut [T],
    out_shape: Shape,
) -> Result<(), KernelError> {
    const K: &str = "pad";
    check_len(K, "input", input.len(), shape_len(K, in_shape)?)?;
    let want = pad_output_shape(p, in_shape)?;
    if want != out_shape {
        return Err(KernelError::OutputShape {
            kernel: K,
            got: out_shape,
            want,
        });
    }
    check_len(K, "output", output.len(), shape_len(K, out_shape)?)?;
    output.fill(value);
    if in_shape.is_empty() {
        return Ok(());
    }
    let (c_in, c_out) = (in_shape.c, out_shape.c);
    for (y, src_row) in input.chunks_exact(in_shape.w * c_in).enumerate() {
        let oy = y + p.before.h;
        let dst_row = &mut output[(oy * out_shape.w + p.before.w) * c_out..][..in_shape.w * c_out];
        for (dst, src) in dst_row
            .chunks_exact_mut(c_out)
            .zip(src_row.chunks_exact(c_in))
        {
            dst[p.before.c..p.before.c + c_in].copy_from_slice(src);
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// RESIZE_BILINEAR
// ---------------------------------------------------------------------------

/// The flags of TFLite's RESIZE_BILINEAR.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ResizeParams {
    /// Map the corner pixels' centres onto each other:
    /// `src = dst · (in − 1) / (out − 1)`.
    pub align_corners: bool,
    /// Sample at pixel centres: `src = (dst + ½) · in / out − ½`.
    /// Without either flag `src = dst · in / out`.
    pub half_pixel_centers: bool,
}

/// One axis of a bilinear sample: the two source indices and the weight of
/// the second in Q.[`RESIZE_FRAC_BITS`].
#[inline(always)]
fn resize_axis(p: &ResizeParams, o: usize, n_in: usize, n_out: usize) -> (usize, usize, i64) {
    // The source coordinate num / den, exactly.
    // Sizes are below 2^20 (checked), so every product stays below 2^42.
    #[allow(clippy::cast_possible_wrap)]
    let (o, n_in, n_out) = (o as i64, n_in as i64, n_out as i64);
    let (num, den) = if p.align_corners && n_out > 1 {
        (o * (n_in - 1), n_out - 1)
    } else if p.half_pixel_centers {
        ((2 * o + 1) * n_in - n_out, 2 * n_out)
    } else {
        (o * n_in, n_out)
    };
    // TFLite clamps the lower index at 0 and the upper at in − 1; with both
    // equal the weight does not matter, so clamping the coordinate to
    // [0, in − 1] is the same.
    let num = num.clamp(0, (n_in - 1) * den);
    let lo = num / den;
    let hi = (lo + 1).min(n_in - 1);
    let rem = num - lo * den;
    let frac = ((rem << (RESIZE_FRAC_BITS + 1)) + den) / (2 * den);
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    // 0 ≤ lo, hi < n_in; frac ≤ 2^RESIZE_FRAC_BITS
    let r = (lo as usize, hi as usize, frac);
    r
}

/// RESIZE_BILINEAR with TFLite's coordinate conventions. Input and output
/// share their quantisation (TFLite requires it), so the raw values are
/// interpolated; weights are Q.[`RESIZE_FRAC_BITS`] per axis, the sum is
/// rounded half up.
pub fn resize_bilinear<T: QuantValue>(
    p: &ResizeParams,
    input: &[T],
    in_shape: Shape,
    output: &mut [T],
    out_shape: Shape,
) -> Result<(), KernelError> {
    const K: &str = "resize_bilinear";
    check_len(K, "input", input.len(), shape_len(K, in_shape)?)?;
    check_len(K, "output", output.len(), shape_len(K, out_shape)?)?;
    if p.align_corners && p.half_pixel_centers {
        return Err(param(
            K,
            "align_corners and half_pixel_centers are exclusive",
        ));
    }
    if in_shape.c != out_shape.c {
        return Err(param(K, "input and output channels differ"));
    }
    if out_shape.is_empty() {
        return Ok(());
    }
    if in_shape.is_empty() {
        return Err(param(K, "empty input"));
    }
    if in_shape.h.max(in_shape.w).max(out_shape.h).max(out_shape.w) > 1 << 20 {
        return Err(param(K, "sizes above 2^20"));
    }
    let one = 1i64 << RESIZE_FRAC_BITS;
    let round = 1i64 << (2 * RESIZE_FRAC_BITS - 1);
    let c = in_shape.c;
    let row_len = in_shape.w * c;
    for (oy, out_row) in output.chunks_exact_mut(out_shape.w * c).enumerate() {
        let (y0, y1, fy) = resize_axis(p, oy, in_shape.h, out_shape.h);
        let r0 = &input[y0 * row_len..][..row_len];
        let r1 = &input[y1 * row_len..][..row_len];
        for (ox, dst) in out_row.chunks_exact_mut(c).enumerate() {
            let (x0, x1, fx) = resize_axis(p, ox, in_shape.w, out_shape.w);
            let w00 = (one - fy) * (one - fx);
            let w01 = (one - fy) * fx;
            let w10 = fy * (one - fx);
            let w11 = fy * fx;
            let (a, b) = (&r0[x0 * c..][..c], &r0[x1 * c..][..c]);
            let (d, e) = (&r1[x0 * c..][..c], &r1[x1 * c..][..c]);
            for ((((o, &v00), &v01), &v10), &v11) in dst.iter_mut().zip(a).zip(b).zip(d).zip(e) {
                // Weights sum to 2^40 and |v| ≤ 2^15: the sum stays below 2^56.
                let s = i64::from(v00.get()) * w00
                    + i64::from(v01.get()) * w01
                    + i64::from(v10.get()) * w10
                    + i64::from(v11.get()) * w11;
                #[allow(clippy::cast_possible_truncation)] // a convex combination of T values
                let v = ((s + round) >> (2 * RESIZE_FRAC_BITS)) as i32;
                *o = T::saturate(v);
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// LOGISTIC
// ---------------------------------------------------------------------------

/// Fractional bits of the sigmoid's fixed-point argument.
const SIG_IN_FRAC: u32 = 24;
/// `log2(e) · 2^30` (1.442 695 040 9).
const LOG2E_Q30: i64 = 1_549_082_005;
/// `ln(2) · 2^30` (0.693 147 180 6).
const LN2_Q30: i64 = 744_261_118;

/// σ(x) in Q30 for `x` in Q24, in integer arithmetic only (so the tables
/// built from it are the same on every platform): `e^-|x|` as
/// `2^-n · e^-(f·ln 2)` with a degree-12 Taylor series in Q30, then one
/// division. Absolute error below `2^-26` (tested).
fn sigmoid_q30(x: i64) -> i64 {
    let one = 1i64 << 30;
    let ax = i64::try_from(x.unsigned_abs().min(32 << SIG_IN_FRAC)).unwrap_or(32 << SIG_IN_FRAC);
    // t = |x| · log2(e) in Q24; |x| ≤ 2^29, so the product is below 2^61.
    let t = (ax * LOG2E_Q30) >> 30;
    let n = t >> SIG_IN_FRAC;
    let f = t & ((1 << SIG_IN_FRAC) - 1);
    // u = f · ln 2 in Q30, in [0, ln 2).
    let u = (f * LN2_Q30) >> SIG_IN_FRAC;
    // e^-u = 1 − u(1 − u/2(1 − u/3(…))).
    let mut r = one;
    for k in (1..=12i64).rev() {
        r = one - ((u * r) >> 30) / k;
    }
    let e = if n >= 62 { 0 } else { r >> n };
    let den = one + e;
    let pos = ((1i64 << 60) + den / 2) / den;
    if x >= 0 {
        pos
    } else {
        one - pos
    }
}

/// The fixed-point argument `x · 2^24` of each input value: `Requant` of
/// `input_scale · 2^24`. Load time; floats as in [`quantize_multiplier`]
/// (a scaling by a power of two, exact).
#[allow(clippy::float_arithmetic)]
fn sigmoid_input(input_scale: f64) -> Result<Requant, KernelError> {
    if !(input_scale.is_finite() && input_scale > 0.0) {
        return Err(param("logistic", "input scale must be finite and positive"));
    }
    quantize_multiplier(input_scale * f64::from(1u32 << SIG_IN_FRAC))
}

/// LOGISTIC for `i8` tensors: a 256-entry table built at load time from the
/// input's scale and zero point. The output has TFLite's fixed quantisation:
/// scale 1/256, zero point −128. Each entry is the exact sigmoid rounded half
/// up (to within `2^-26`, see `sigmoid_q30`), so the result is within 1 LSB
/// of the `f64` reference (0 except at ties).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogisticI8 {
    table: [i8; 256],
}

impl LogisticI8 {
    /// The output scale is `2^OUTPUT_SCALE_LOG2` = 1/256.
    pub const OUTPUT_SCALE_LOG2: i32 = -8;
    /// Output zero point.
    pub const OUTPUT_ZERO_POINT: i32 = -128;

    /// The table for an input of `input_scale` and `input_zero_point`.
    pub fn new(input_scale: f64, input_zero_point: i32) -> Result<Self, KernelError> {
        check_zero_point::<i8>("LogisticI8", input_zero_point)?;
        let rq = sigmoid_input(input_scale)?;
        let mut table = [0i8; 256];
        for (q, t) in (-128i32..=127).zip(table.iter_mut()) {
            let s = sigmoid_q30(rq.apply(i64::from(q - input_zero_point)));
            // round(σ · 256) half up, minus 128.
            #[allow(clippy::cast_possible_truncation)] // s ≤ 2^30, so ≤ 256
            let v = ((s + (1 << 21)) >> 22) as i32 - 128;
            *t = i8::saturate(v);
        }
        Ok(Self { table })
    }

    /// Applies the table elementwise.
    pub fn run(&self, input: &[i8], output: &mut [i8]) -> Result<(), KernelError> {
        check_len("LogisticI8", "output", output.len(), input.len())?;
        for (o, &q) in output.iter_mut().zip(input) {
            *o = self.table[usize::from(q.to_le_bytes()[0] ^ 0x80)];
        }
        Ok(())
    }
}

/// Table step of [`LogisticI16`]: 1/64 (6 bits) over `[-16, 16]`.
const SIG16_STEP_BITS: u32 = 6;
/// Entries of the [`LogisticI16`] table: 32 · 64 + 1.
const SIG16_ENTRIES: usize = (32 << SIG16_STEP_BITS) + 1;

/// LOGISTIC for symmetric `i16` tensors: σ tabulated in Q30 every 1/64 over
/// `[-16, 16]`, interpolated linearly (error ≤ `(1/64)²/8 · max|σ''|` ≈
/// 2.9e-6, 0.1 LSB of the output); output in Q15 (scale 1/32768, zero point
/// 0, 1.0 saturating to 32767). Within 1 LSB of the `f64` reference.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogisticI16 {
    input: Requant,
    table: Vec<i32>,
}

impl LogisticI16 {
    /// The table for an input of `input_scale` (zero point 0). Allocates
    /// 8 KiB; call at load time.
    pub fn new(input_scale: f64) -> Result<Self, KernelError> {
        let input = sigmoid_input(input_scale)?;
        let table = (0..SIG16_ENTRIES)
            .map(|i| {
                let x = (i64::try_from(i).unwrap_or(0) - (16 << SIG16_STEP_BITS))
                    << (SIG_IN_FRAC - SIG16_STEP_BITS);
                i32::try_from(sigmoid_q30(x)).unwrap_or(1 << 30)
            })
            .collect();
        Ok(Self { input, table })
    }

    /// Applies the sigmoid elementwise.
    pub fn run(&self, input: &[i16], output: &mut [i16]) -> Result<(), KernelError> {
        check_len("LogisticI16", "output", output.len(), input.len())?;
        let span = 16i64 << SIG_IN_FRAC;
        let frac_bits = SIG_IN_FRAC - SIG16_STEP_BITS;
        let last = SIG16_ENTRIES - 2;
        for (o, &q) in output.iter_mut().zip(input) {
            let x = self.input.apply(i64::from(q)).clamp(-span, span - 1) + span;
            let idx = usize::try_from(x >> frac_bits).unwrap_or(0).min(last);
            let fr = x & ((1 << frac_bits) - 1);
            let (t0, t1) = match self.table.get(idx..idx + 2) {
                Some(&[a, b]) => (i64::from(a), i64::from(b)),
                _ => (0, 0),
            };
            let v = t0 + (((t1 - t0) * fr) >> frac_bits);
            #[allow(clippy::cast_possible_truncation)] // v ≤ 2^30, so ≤ 2^15
            let r = ((v + (1 << 14)) >> 15) as i32;
            *o = i16::saturate(r);
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(
    clippy::float_arithmetic,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss
)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// round half up, as the kernels do.
    fn round_half_up(x: f64) -> f64 {
        (x + 0.5).floor()
    }

    fn requant_ref(real: f64, zp: i32, lo: i32, hi: i32) -> i32 {
        let v = round_half_up(real) + f64::from(zp);
        v.clamp(f64::from(lo), f64::from(hi)) as i32
    }

    #[test]
    fn multiplier_round_trips() {
        for &r in &[
            1.0,
            0.5,
            0.75,
            1e-3,
            3.3e-5,
            0.999_999_999_9,
            123.456,
            2.0f64.powi(-31),
            2.0f64.powi(29) * 1.5,
        ] {
            let q = quantize_multiplier(r).unwrap();
            let back = f64::from(q.multiplier()) / 2.0f64.powi(i32::try_from(q.shift()).unwrap());
            assert!(((back - r) / r).abs() <= 2.0f64.powi(-31), "{r} -> {q:?}");
            assert!(q.multiplier() >= 1 << 30);
        }
        assert_eq!(quantize_multiplier(0.0).unwrap(), Requant::ZERO);
        assert_eq!(quantize_multiplier(1e-12).unwrap(), Requant::ZERO);
        assert!(quantize_multiplier(2.0f64.powi(30)).is_err());
        assert!(quantize_multiplier(-1.0).is_err());
        assert!(quantize_multiplier(f64::NAN).is_err());
        assert_eq!(quantize_multiplier(1.0).unwrap().apply(12345), 12345);
        assert_eq!(Requant::ONE.apply(-77), -77);
    }

    #[test]
    fn requant_rounds_half_up() {
        let half = quantize_multiplier(0.5).unwrap();
        assert_eq!(half.apply(3), 2); // 1.5 → 2
        assert_eq!(half.apply(-3), -1); // −1.5 → −1
        assert_eq!(half.apply(-4), -2);
        assert_eq!(half.apply_i32(5), 3);
        // i128 path for wide accumulators.
        assert_eq!(half.apply(1 << 40), 1 << 39);
        assert_eq!(half.apply(-(1 << 40) - 1), -(1 << 39));
    }

    proptest! {
        #[test]
        fn multiplier_relative_error(r in 1e-9f64..1e8) {
            let q = quantize_multiplier(r).unwrap();
            let back = f64::from(q.multiplier()) / 2.0f64.powi(i32::try_from(q.shift()).unwrap());
            prop_assert!(((back - r) / r).abs() <= 2.0f64.powi(-31));
        }

        #[test]
        fn requant_matches_f64(x in -(1i64 << 40)..(1i64 << 40), r in 1e-6f64..4.0) {
            let q = quantize_multiplier(r).unwrap();
            let exact = (x as f64) * f64::from(q.multiplier()) / 2.0f64.powi(i32::try_from(q.shift()).unwrap());
            prop_assert_eq!(q.apply(x) as f64, round_half_up(exact));
        }
    }

    #[test]
    fn same_padding_puts_the_extra_pad_bottom_right() {
        // in 4, k 3, stride 2: out 2, total pad 1, before 0.
        assert_eq!(output_size(4, 3, 2, Padding::Same).unwrap(), (2, 0));
        // in 5, k 3, stride 2: out 3, total pad 2, before 1.
        assert_eq!(output_size(5, 3, 2, Padding::Same).unwrap(), (3, 1));
        // in 256, k 3, stride 2: out 128, total 1, before 0.
        assert_eq!(output_size(256, 3, 2, Padding::Same).unwrap(), (128, 0));
        // in 4, k 5, stride 1: out 4, total 4, before 2.
        assert_eq!(output_size(4, 5, 1, Padding::Same).unwrap(), (4, 2));
        assert_eq!(output_size(5, 3, 2, Padding::Valid).unwrap(), (2, 0));
        assert!(output_size(2, 3, 1, Padding::Valid).is_err());
        assert!(output_size(2, 3, 0, Padding::Same).is_err());
    }

    /// A 4×4 single-channel image, 3×3 all-ones filter, stride 2, SAME: the
    /// windows start at rows/cols 0 and 2 (no top/left pad), and the second
    /// window hangs one past the bottom/right edge.
    #[test]
    fn conv_same_stride2_even_input_literal() {
        #[rustfmt::skip]
        let img: [i8; 16] = [
            1, 2, 3, 4,
            5, 6, 7, 8,
            9, 10, 11, 12,
            13, 14, 15, 16,
        ];
        let filter = ConvFilter::from_ohwi(&[1; 9], 1, 3, 3, 1).unwrap();
        let p = ConvParams {
            window: Window {
                stride_h: 2,
                stride_w: 2,
                padding: Padding::Same,
            },
            input_zero_point: 0,
            output: OutputStage::default(),
        };
        let out_shape = conv2d_output_shape(&p, Shape::new(4, 4, 1), &filter).unwrap();
        assert_eq!(out_shape, Shape::new(2, 2, 1));
        let mut out = [0i8; 4];
        conv2d(
            &p,
            &img,
            Shape::new(4, 4, 1),
            &filter,
            &[0],
            &[Requant::ONE],
            &mut out,
            out_shape,
        )
        .unwrap();
        // (0,0): rows 0..3, cols 0..3 = 1+2+3+5+6+7+9+10+11 = 54.
        // (0,1): rows 0..3, cols 2..4 = 3+4+7+8+11+12 = 45.
        // (1,0): rows 2..4, cols 0..3 = 9+10+11+13+14+15 = 72.
        // (1,1): rows 2..4, cols 2..4 = 11+12+15+16 = 54.
        assert_eq!(out, [54, 45, 72, 54]);

        // With a zero point of 3 the padding is the real 0 (q = 3), so the
        // padded taps contribute nothing; q − 3 inside.
        let img3: Vec<i8> = img.iter().map(|&v| v + 3).collect();
        let p3 = ConvParams {
            input_zero_point: 3,
            ..p
        };
        conv2d(
            &p3,
            &img3,
            Shape::new(4, 4, 1),
            &filter,
            &[0],
            &[Requant::ONE],
            &mut out,
            out_shape,
        )
        .unwrap();
        assert_eq!(out, [54, 45, 72, 54]);

        // Depthwise gives the same on one channel.
        let dw = DepthwiseFilter::from_hwc(&[1; 9], 3, 3, 1).unwrap();
        depthwise_conv2d(
            &p3,
            &img3,
            Shape::new(4, 4, 1),
            &dw,
            &[0],
            &[Requant::ONE],
            &mut out,
            out_shape,
        )
        .unwrap();
        assert_eq!(out, [54, 45, 72, 54]);
    }

    /// A PAD folded into a conv: 3×3 input, one zero row above and two
    /// columns right, 2×2 VALID window, stride 1.
    #[test]
    fn explicit_padding_literal() {
        let img: [i8; 9] = [1, 2, 3, 4, 5, 6, 7, 8, 9];
        let filter = ConvFilter::from_ohwi(&[1; 4], 1, 2, 2, 1).unwrap();
        let p = ConvParams {
            window: Window {
                stride_h: 1,
                stride_w: 1,
                padding: Padding::Explicit {
                    top: 1,
                    bottom: 0,
                    left: 0,
                    right: 2,
                },
            },
            ..ConvParams::default()
        };
        let s = conv2d_output_shape(&p, Shape::new(3, 3, 1), &filter).unwrap();
        assert_eq!(s, Shape::new(3, 4, 1));
        let mut out = [0i8; 12];
        conv2d(
            &p,
            &img,
            Shape::new(3, 3, 1),
            &filter,
            &[0],
            &[Requant::ONE],
            &mut out,
            s,
        )
        .unwrap();
        #[rustfmt::skip]
        assert_eq!(out, [
            3, 5, 3, 0,
            12, 16, 9, 0,
            24, 28, 15, 0,
        ]);
        let dw = DepthwiseFilter::from_hwc(&[1; 4], 2, 2, 1).unwrap();
        let mut out2 = [0i8; 12];
        depthwise_conv2d(
            &p,
            &img,
            Shape::new(3, 3, 1),
            &dw,
            &[0],
            &[Requant::ONE],
            &mut out2,
            s,
        )
        .unwrap();
        assert_eq!(out, out2);
    }

    /// Dot products beyond i32: the wide (i64) path.
    #[test]
    fn conv_i16_wide_accumulator() {
        let c = 600;
        let filter = ConvFilter::from_ohwi(&vec![127; c], 1, 1, 1, c).unwrap();
        let input: Vec<i16> = (0..c)
            .map(|i| if i % 50 == 0 { -32768 } else { 32767 })
            .collect();
        let exact: i64 = input.iter().map(|&v| i64::from(v) * 127).sum::<i64>() + 5;
        assert!(exact > i64::from(i32::MAX));
        let rq = quantize_multiplier(1.0 / 131_072.0).unwrap();
        let s = Shape::new(1, 1, c);
        let mut out = [0i16; 1];
        conv2d(
            &ConvParams::default(),
            &input,
            s,
            &filter,
            &[5],
            &[rq],
            &mut out,
            Shape::new(1, 1, 1),
        )
        .unwrap();
        assert_eq!(i64::from(out[0]), (exact + 65536) >> 17);
    }

    /// 5×5 input, 3×3 stride 2 SAME: pad 1 on every side.
    #[test]
    fn depthwise_same_stride2_odd_input_literal() {
        let img: Vec<i8> = (1..=25).collect();
        let dw = DepthwiseFilter::from_hwc(&[1; 9], 3, 3, 1).unwrap();
        let p = ConvParams {
            window: Window {
                stride_h: 2,
                stride_w: 2,
                padding: Padding::Same,
            },
            ..ConvParams::default()
        };
        let s = depthwise_output_shape(&p, Shape::new(5, 5, 1), &dw).unwrap();
        assert_eq!(s, Shape::new(3, 3, 1));
        let mut out = [0i16; 9];
        depthwise_conv2d(
            &p,
            &img,
            Shape::new(5, 5, 1),
            &dw,
            &[0],
            &[Requant::ONE],
            &mut out,
            s,
        )
        .unwrap();
        // (0,0): rows 0..2, cols 0..2 = 1+2+6+7 = 16.
        // (1,1): rows 1..4, cols 1..4 = 9·13 = 117. (2,2): 19+20+24+25 = 88.
        assert_eq!(out[0], 16);
        assert_eq!(out[4], 117);
        assert_eq!(out[8], 88);
        // (0,1): rows 0..2, cols 1..4 = 2+3+4+7+8+9 = 33.
        assert_eq!(out[1], 33);
    }

    #[test]
    fn relu6_is_a_clamp_in_the_quantised_domain() {
        let st = OutputStage::from_activation::<i8>(FusedActivation::Relu6, 0.05, -10).unwrap();
        assert_eq!((st.act_min, st.act_max), (-10, 110));
        let st = OutputStage::from_activation::<i8>(FusedActivation::Relu, 0.05, -10).unwrap();
        assert_eq!((st.act_min, st.act_max), (-10, 127));
        let st = OutputStage::from_activation::<i8>(FusedActivation::Relu6, 0.01, 0).unwrap();
        assert_eq!((st.act_min, st.act_max), (0, 127));
    }

    #[test]
    fn bad_arguments_are_errors() {
        let filter = ConvFilter::from_ohwi(&[1; 9], 1, 3, 3, 1).unwrap();
        let p = ConvParams::default();
        let mut out = [0i8; 16];
        let s = Shape::new(4, 4, 1);
        // Short input.
        assert!(conv2d(
            &p,
            &[0i8; 15],
            s,
            &filter,
            &[0],
            &[Requant::ONE],
            &mut out,
            s
        )
        .is_err());
        // Wrong output shape.
        assert!(conv2d(
            &p,
            &[0i8; 16],
            s,
            &filter,
            &[0],
            &[Requant::ONE],
            &mut out,
            Shape::new(2, 8, 1)
        )
        .is_err());
        // Missing bias.
        assert!(conv2d(
            &p,
            &[0i8; 16],
            s,
            &filter,
            &[],
            &[Requant::ONE],
            &mut out,
            s
        )
        .is_err());
        // i16 with a zero point.
        let p16 = ConvParams {
            input_zero_point: 1,
            ..p
        };
        let mut out16 = [0i16; 16];
        assert!(conv2d(
            &p16,
            &[0i16; 16],
            s,
            &filter,
            &[0],
            &[Requant::ONE],
            &mut out16,
            s
        )
        .is_err());
        // Too large a patch.
        assert!(ConvFilter::from_ohwi(&vec![0; 9 * 512], 1, 3, 3, 512).is_err());
        assert!(ConvFilter::from_ohwi(&[0; 8], 1, 3, 3, 1).is_err());
        // i16 weights: a lane holds every 16th weight of a row; 33 weights
        // of 2047 in one lane exceed MAX_LANE_ABS_SUM, 32 do not.
        let row = |n: usize| -> Vec<i16> {
            (0..16 * n)
                .map(|i| if i % 16 == 3 { 2047 } else { 0 })
                .collect()
        };
        assert!(ConvFilter::from_ohwi_i16(&row(32), 1, 1, 1, 16 * 32).is_ok());
        assert!(ConvFilter::from_ohwi_i16(&row(33), 1, 1, 1, 16 * 33).is_err());
        assert!(ConvFilter::from_ohwi_i16(&[i16::MIN; 2], 1, 1, 1, 2).is_ok());
        // Depthwise: a channel's taps sum; beyond the i8 range, i16 input only.
        assert!(DepthwiseFilter::from_hwc_i16(&[7281; 9], 3, 3, 1).is_ok());
        assert!(DepthwiseFilter::from_hwc_i16(&[7282; 9], 3, 3, 1).is_err());
        let dw = DepthwiseFilter::from_hwc_i16(&[200; 9], 3, 3, 1).unwrap();
        let p = ConvParams {
            window: Window {
                stride_h: 1,
                stride_w: 1,
                padding: Padding::Same,
            },
            input_zero_point: 0,
            output: OutputStage::from_activation::<i8>(FusedActivation::None, 1.0, 0).unwrap(),
        };
        let s = Shape::new(3, 3, 1);
        let mut out = [0i8; 9];
        assert!(
            depthwise_conv2d(&p, &[1i8; 9], s, &dw, &[0], &[Requant::ONE], &mut out, s).is_err()
        );
        let p = ConvParams {
            output: OutputStage::from_activation::<i16>(FusedActivation::None, 1.0, 0).unwrap(),
            ..p
        };
        let mut out16 = [0i16; 9];
        depthwise_conv2d(&p, &[1i16; 9], s, &dw, &[0], &[Requant::ONE], &mut out16, s).unwrap();
        assert_eq!(out16[4], 1800);
    }

    // ---- float references -------------------------------------------------

    /// SplitMix64: test data from one proptest-chosen seed.
    pub(super) struct Rng(pub(super) u64);

    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        }
        /// Uniform in `lo..=hi`.
        pub(super) fn int(&mut self, lo: i32, hi: i32) -> i32 {
            let span = u64::try_from(i64::from(hi) - i64::from(lo) + 1).unwrap();
            lo + i32::try_from(self.next() % span).unwrap()
        }
        /// Uniform in `[lo, hi)`.
        pub(super) fn real(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
        }
    }

    #[derive(Debug, Clone)]
    struct ConvCase {
        h: usize,
        w: usize,
        cin: usize,
        cout: usize,
        k: usize,
        stride: usize,
        padding: Padding,
        input: Vec<i32>,
        weights: Vec<i8>,
        /// 12-bit weights (`i16`), used instead of `weights` when not empty.
        weights16: Vec<i16>,
        bias: Vec<i32>,
        s_in: f64,
        s_w: Vec<f64>,
        s_out: f64,
        zp_in: i32,
        zp_out: i32,
        act: FusedActivation,
    }

    fn conv_case(wide: bool, depthwise: bool) -> impl Strategy<Value = ConvCase> {
        conv_case_w(wide, depthwise, false)
    }

    /// A case; `w16`: 12-bit `i16` weights (max |w| 2047, the quantiser's
    /// `WEIGHT_MAX`), whose lane sums stay within [`MAX_LANE_ABS_SUM`] for
    /// these sizes (at most 32 weights a lane).
    fn conv_case_w(wide: bool, depthwise: bool, w16: bool) -> impl Strategy<Value = ConvCase> {
        conv_case_in(wide, depthwise, w16, 1..9, (1usize..21).boxed())
    }

    /// [`conv_case_w`] with a width range and input-channel strategy.
    fn conv_case_in(
        wide: bool,
        depthwise: bool,
        w16: bool,
        width: std::ops::Range<usize>,
        cin: BoxedStrategy<usize>,
    ) -> impl Strategy<Value = ConvCase> {
        (
            1usize..9,
            width,
            cin,
            1usize..21,
            prop_oneof![Just(1usize), Just(3), Just(5)],
            1usize..3,
            prop_oneof![
                Just(Padding::Same),
                Just(Padding::Valid),
                (0usize..3, 0usize..3, 0usize..3, 0usize..3).prop_map(
                    |(top, bottom, left, right)| {
                        Padding::Explicit {
                            top,
                            bottom,
                            left,
                            right,
                        }
                    }
                )
            ],
            prop_oneof![
                Just(FusedActivation::None),
                Just(FusedActivation::Relu),
                Just(FusedActivation::Relu6)
            ],
            any::<u64>(),
        )
            .prop_filter(
                "VALID needs k ≤ padded size",
                |(h, w, _, _, k, _, pad, _, _)| match *pad {
                    Padding::Same => true,
                    Padding::Valid => *k <= *h && *k <= *w,
                    Padding::Explicit {
                        top,
                        bottom,
                        left,
                        right,
                    } => *k <= *h + top + bottom && *k <= *w + left + right,
                },
            )
            .prop_map(move |(h, w, cin, cout, k, stride, padding, act, seed)| {
                let mut rng = Rng(seed);
                let cout = if depthwise { cin } else { cout };
                let (lo, hi) = if wide { (-32768, 32767) } else { (-128, 127) };
                let zp_in = if wide { 0 } else { rng.int(-128, 127) };
                let zp_out = if wide { 0 } else { rng.int(-128, 127) };
                let input = (0..h * w * cin).map(|_| rng.int(lo, hi)).collect();
                let nw = if depthwise {
                    k * k * cin
                } else {
                    cout * k * k * cin
                };
                let (weights, weights16) = if w16 {
                    (
                        Vec::new(),
                        (0..nw).map(|_| rng.int(-2047, 2047) as i16).collect(),
                    )
                } else {
                    (
                        (0..nw).map(|_| rng.int(-127, 127) as i8).collect(),
                        Vec::new(),
                    )
                };
                let s_in = if wide {
                    1e-4 * rng.real(1.0, 4.0)
                } else {
                    0.02 * rng.real(0.5, 2.0)
                };
                let wscale = if w16 { 0.01 / 16.0 } else { 0.01 };
                let s_w: Vec<f64> = (0..cout).map(|_| wscale * rng.real(0.2, 2.0)).collect();
                let bias = (0..cout).map(|_| rng.int(-20000, 20000 - 1)).collect();
                let taps = if depthwise {
                    (k * k) as f64
                } else {
                    (k * k * cin) as f64
                };
                // An output scale that spreads the results over the range.
                let spread = if wide { 1000.0 } else { 4.0 };
                let s_out = s_in
                    * 0.01
                    * taps.sqrt()
                    * (if wide { 30000.0 } else { 100.0 })
                    * rng.real(0.5, 2.0)
                    / spread;
                ConvCase {
                    h,
                    w,
                    cin,
                    cout,
                    k,
                    stride,
                    padding,
                    input,
                    weights,
                    weights16,
                    bias,
                    s_in,
                    s_w,
                    s_out,
                    zp_in,
                    zp_out,
                    act,
                }
            })
    }

    fn ref_conv(case: &ConvCase, depthwise: bool, qmin: i32, qmax: i32) -> (Shape, Vec<i32>) {
        // TFLite's rule, written out independently of `output_size`.
        let axis = |n: usize, before: usize, after: usize| match case.padding {
            Padding::Valid => ((n - case.k) / case.stride + 1, 0),
            Padding::Same => {
                let out = n.div_ceil(case.stride);
                let total = ((out - 1) * case.stride + case.k).saturating_sub(n);
                (out, total / 2)
            }
            Padding::Explicit { .. } => ((n + before + after - case.k) / case.stride + 1, before),
        };
        let (t, b, l, r) = match case.padding {
            Padding::Explicit {
                top,
                bottom,
                left,
                right,
            } => (top, bottom, left, right),
            _ => (0, 0, 0, 0),
        };
        let (oh, pt) = axis(case.h, t, b);
        let (ow, pl) = axis(case.w, l, r);
        let st = stage(case, qmin, qmax);
        let mut out = vec![0; oh * ow * case.cout];
        for oy in 0..oh {
            for ox in 0..ow {
                for o in 0..case.cout {
                    let mut acc = 0.0f64;
                    for ky in 0..case.k {
                        for kx in 0..case.k {
                            let iy = (oy * case.stride + ky) as isize - pt as isize;
                            let ix = (ox * case.stride + kx) as isize - pl as isize;
                            if iy < 0 || ix < 0 || iy >= case.h as isize || ix >= case.w as isize {
                                continue;
                            }
                            let (iy, ix) = (iy as usize, ix as usize);
                            let chans: Vec<usize> = if depthwise {
                                vec![o]
                            } else {
                                (0..case.cin).collect()
                            };
                            for ci in chans {
                                let x = case.s_in
                                    * f64::from(
                                        case.input[(iy * case.w + ix) * case.cin + ci] - case.zp_in,
                                    );
                                let wi = if depthwise {
                                    (ky * case.k + kx) * case.cin + ci
                                } else {
                                    ((o * case.k + ky) * case.k + kx) * case.cin + ci
                                };
                                let w = if case.weights16.is_empty() {
                                    f64::from(case.weights[wi])
                                } else {
                                    f64::from(case.weights16[wi])
                                };
                                acc += x * case.s_w[o] * w;
                            }
                        }
                    }
                    acc += f64::from(case.bias[o]) * case.s_in * case.s_w[o];
                    out[(oy * ow + ox) * case.cout + o] = requant_ref(
                        acc / case.s_out,
                        case.zp_out,
                        st.act_min.max(qmin),
                        st.act_max.min(qmax),
                    );
                }
            }
        }
        (Shape::new(oh, ow, case.cout), out)
    }

    fn stage(case: &ConvCase, qmin: i32, _qmax: i32) -> OutputStage {
        if qmin == -128 {
            OutputStage::from_activation::<i8>(case.act, case.s_out, case.zp_out).unwrap()
        } else {
            OutputStage::from_activation::<i16>(case.act, case.s_out, case.zp_out).unwrap()
        }
    }

    /// The output stage of `case` for outputs of type `O`.
    fn case_stage<O: QuantValue>(case: &ConvCase) -> OutputStage {
        if O::WIDE {
            OutputStage::from_activation::<i16>(case.act, case.s_out, case.zp_out).unwrap()
        } else {
            OutputStage::from_activation::<i8>(case.act, case.s_out, case.zp_out).unwrap()
        }
    }

    /// The per-channel requantisation of `case`, with one shared shift
    /// when `shared`.
    fn case_requants(case: &ConvCase, shared: bool) -> Vec<Requant> {
        let reals: Vec<f64> = case
            .s_w
            .iter()
            .map(|&sw| case.s_in * sw / case.s_out)
            .collect();
        if shared {
            quantize_multipliers_shared(&reals).unwrap()
        } else {
            reals
                .iter()
                .map(|&r| quantize_multiplier(r).unwrap())
                .collect()
        }
    }

    fn run_conv<I: QuantValue + TryFrom<i32>, O: QuantValue>(
        case: &ConvCase,
        depthwise: bool,
        shared: bool,
    ) -> (Shape, Vec<i32>) {
        let input: Vec<I> = case
            .input
            .iter()
            .map(|&v| I::try_from(v).ok().unwrap())
            .collect();
        let p = ConvParams {
            window: Window {
                stride_h: case.stride,
                stride_w: case.stride,
                padding: case.padding,
            },
            input_zero_point: case.zp_in,
            output: case_stage::<O>(case),
        };
        let rq = case_requants(case, shared);
        let in_shape = Shape::new(case.h, case.w, case.cin);
        if depthwise {
            let f = if case.weights16.is_empty() {
                DepthwiseFilter::from_hwc(&case.weights, case.k, case.k, case.cin)
            } else {
                DepthwiseFilter::from_hwc_i16(&case.weights16, case.k, case.k, case.cin)
            }
            .unwrap();
            let s = depthwise_output_shape(&p, in_shape, &f).unwrap();
            let mut out = vec![O::default(); s.len().unwrap()];
            depthwise_conv2d(&p, &input, in_shape, &f, &case.bias, &rq, &mut out, s).unwrap();
            (s, out.iter().map(|v| v.get()).collect())
        } else {
            let f = if case.weights16.is_empty() {
                ConvFilter::from_ohwi(&case.weights, case.cout, case.k, case.k, case.cin)
            } else {
                ConvFilter::from_ohwi_i16(&case.weights16, case.cout, case.k, case.k, case.cin)
            }
            .unwrap();
            let s = conv2d_output_shape(&p, in_shape, &f).unwrap();
            let mut out = vec![O::default(); s.len().unwrap()];
            conv2d(&p, &input, in_shape, &f, &case.bias, &rq, &mut out, s).unwrap();
            (s, out.iter().map(|v| v.get()).collect())
        }
    }

    /// The case through the scalar requantisation the lane form replaced:
    /// exact `i64` sums, then [`finish`] per output, with the parameters
    /// [`run_conv`] derives.
    #[allow(clippy::needless_range_loop)] // indexes mirror the formula
    fn exact_conv<O: QuantValue>(case: &ConvCase, depthwise: bool, shared: bool) -> Vec<i32> {
        let stage = case_stage::<O>(case);
        let (lo, hi) = stage.range::<O>("exact").unwrap();
        let rq = case_requants(case, shared);
        let window = Window {
            stride_h: case.stride,
            stride_w: case.stride,
            padding: case.padding,
        };
        let g = window
            .geometry(
                Shape::new(case.h, case.w, case.cin),
                case.k,
                case.k,
                case.cout,
            )
            .unwrap();
        let mut out = Vec::new();
        for oy in 0..g.out.h {
            for ox in 0..g.out.w {
                for o in 0..case.cout {
                    let mut acc = 0i64;
                    for ky in 0..case.k {
                        for kx in 0..case.k {
                            let iy = (oy * case.stride + ky) as isize - g.pad_t as isize;
                            let ix = (ox * case.stride + kx) as isize - g.pad_l as isize;
                            if iy < 0 || ix < 0 || iy >= case.h as isize || ix >= case.w as isize {
                                continue;
                            }
                            let (iy, ix) = (iy as usize, ix as usize);
                            let chans: Vec<usize> = if depthwise {
                                vec![o]
                            } else {
                                (0..case.cin).collect()
                            };
                            for ci in chans {
                                let x = case.input[(iy * case.w + ix) * case.cin + ci] - case.zp_in;
                                let wi = if depthwise {
                                    (ky * case.k + kx) * case.cin + ci
                                } else {
                                    ((o * case.k + ky) * case.k + kx) * case.cin + ci
                                };
                                let w = if case.weights16.is_empty() {
                                    i32::from(case.weights[wi])
                                } else {
                                    i32::from(case.weights16[wi])
                                };
                                acc += i64::from(x) * i64::from(w);
                            }
                        }
                    }
                    let v: O = finish(
                        acc + i64::from(case.bias[o]),
                        rq[o],
                        stage.zero_point,
                        lo,
                        hi,
                    );
                    out.push(v.get());
                }
            }
        }
        out
    }

    fn assert_within_one(got: &[i32], want: &[i32]) -> Result<(), TestCaseError> {
        prop_assert_eq!(got.len(), want.len());
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            prop_assert!(
                (g - w).abs() <= 1,
                "element {}: {} vs reference {}",
                i,
                g,
                w
            );
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// The lane form of [`LaneRequant`] is bit-identical to the scalar
        /// [`finish_biased`] it replaced, for 1..20 channels (the 8-wide
        /// blocks and the tail).
        #[test]
        fn lane_requant_is_the_scalar_form(
            chans in proptest::collection::vec(
                (-(1i32 << 30)..=(1i32 << 30), -(1i32 << 29)..(1i32 << 29), 0i32..i32::MAX, 31u32..=62),
                1..20,
            ),
            zp in -300i32..300,
            lo in -32768i32..=32767,
            span in 0i32..70000,
        ) {
            let hi = lo.saturating_add(span).min(32767);
            let acc: Vec<i32> = chans.iter().map(|c| c.0).collect();
            let bias: Vec<i32> = chans.iter().map(|c| c.1).collect();
            let rq: Vec<Requant> = chans.iter().map(|c| Requant::new(c.2, c.3).unwrap()).collect();
            let mut lanes = LaneRequant::new();
            // |a| ≤ 2^30, |b| < 2^29 and m / 2^s < 1 keep r in i32.
            prop_assert!(lanes.prepare(&bias, &rq, (zp, lo, hi), |_| 1 << 30));
            let mut got = vec![0i16; acc.len()];
            lanes.apply(0, &acc, &mut got);
            for (o, &g) in got.iter().enumerate() {
                prop_assert_eq!(g, finish_biased::<i16>(acc[o], bias[o], rq[o], zp, lo, hi), "channel {}", o);
            }
        }

        /// Whole convolutions through the kernels (lane requantisation,
        /// in-place 1×1 patches) against the scalar form: same bits.
        #[test]
        fn conv_kernels_are_the_scalar_form(
            case in conv_case_w(true, false, true),
            dw in conv_case_w(true, true, true),
            case8 in conv_case(false, false),
            dw8 in conv_case(false, true),
            small in conv_case_w(true, false, true),
            small_dw in conv_case_w(true, true, true),
            shift in 3u32..13,
            block_dw in conv_case_in(true, true, true, 4..14, (1usize..4).prop_map(|k| 8 * k).boxed()),
            block_dw8 in conv_case_in(false, true, false, 4..14, (1usize..4).prop_map(|k| 8 * k).boxed()),
        ) {
            // i16 activations of at most 2^(15 − shift): the larger shifts
            // take the narrow (i32) paths, the smaller ones the i64 ones.
            let quiet = |c: &ConvCase| ConvCase {
                input: c.input.iter().map(|&v| v >> shift).collect(),
                ..c.clone()
            };
            let (small, small_dw) = (quiet(&small), quiet(&small_dw));
            // Depthwise layers of 8k channels and rows of 4+ pixels (the
            // engine's shapes).
            let block_dw = quiet(&block_dw);
            prop_assert_eq!(run_conv::<i16, i16>(&block_dw, true, false).1, exact_conv::<i16>(&block_dw, true, false));
            prop_assert_eq!(run_conv::<i8, i8>(&block_dw8, true, false).1, exact_conv::<i8>(&block_dw8, true, false));
            prop_assert_eq!(run_conv::<i16, i16>(&small, false, false).1, exact_conv::<i16>(&small, false, false));
            prop_assert_eq!(run_conv::<i16, i16>(&small_dw, true, false).1, exact_conv::<i16>(&small_dw, true, false));
            prop_assert_eq!(run_conv::<i16, i16>(&case, false, false).1, exact_conv::<i16>(&case, false, false));
            prop_assert_eq!(run_conv::<i16, i16>(&dw, true, false).1, exact_conv::<i16>(&dw, true, false));
            prop_assert_eq!(run_conv::<i16, i16>(&dw, true, true).1, exact_conv::<i16>(&dw, true, true));
            prop_assert_eq!(run_conv::<i8, i8>(&case8, false, false).1, exact_conv::<i8>(&case8, false, false));
            prop_assert_eq!(run_conv::<i8, i16>(&dw8, true, false).1, exact_conv::<i16>(&dw8, true, false));
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]

        #[test]
        fn conv2d_i8_matches_f64(case in conv_case(false, false)) {
            let (s, got) = run_conv::<i8, i8>(&case, false, false);
            let (rs, want) = ref_conv(&case, false, -128, 127);
            prop_assert_eq!(s, rs);
            assert_within_one(&got, &want)?;
        }

        #[test]
        fn conv2d_i16_matches_f64(case in conv_case(true, false)) {
            let (s, got) = run_conv::<i16, i16>(&case, false, false);
            let (rs, want) = ref_conv(&case, false, -32768, 32767);
            prop_assert_eq!(s, rs);
            assert_within_one(&got, &want)?;
        }

        #[test]
        fn depthwise_i8_matches_f64(case in conv_case(false, true)) {
            let (s, got) = run_conv::<i8, i8>(&case, true, false);
            let (rs, want) = ref_conv(&case, true, -128, 127);
            prop_assert_eq!(s, rs);
            assert_within_one(&got, &want)?;
        }

        #[test]
        fn depthwise_i16_matches_f64(case in conv_case(true, true)) {
            let (s, got) = run_conv::<i16, i16>(&case, true, false);
            let (rs, want) = ref_conv(&case, true, -32768, 32767);
            prop_assert_eq!(s, rs);
            assert_within_one(&got, &want)?;
        }

        #[test]
        fn conv2d_i16_weights12_matches_f64(case in conv_case_w(true, false, true)) {
            let (s, got) = run_conv::<i16, i16>(&case, false, false);
            let (rs, want) = ref_conv(&case, false, -32768, 32767);
            prop_assert_eq!(s, rs);
            assert_within_one(&got, &want)?;
        }

        #[test]
        fn depthwise_i16_weights12_matches_f64(case in conv_case_w(true, true, true)) {
            let (s, got) = run_conv::<i16, i16>(&case, true, false);
            let (rs, want) = ref_conv(&case, true, -32768, 32767);
            prop_assert_eq!(s, rs);
            assert_within_one(&got, &want)?;
        }

        #[test]
        fn depthwise_shared_shift_matches_f64(case in conv_case(false, true), wide in any::<bool>()) {
            let (s, got) = if wide {
                run_conv::<i8, i16>(&case, true, true)
            } else {
                run_conv::<i8, i8>(&case, true, true)
            };
            let (rs, want) = if wide {
                ref_conv(&case, true, -32768, 32767)
            } else {
                ref_conv(&case, true, -128, 127)
            };
            prop_assert_eq!(s, rs);
            assert_within_one(&got, &want)?;
        }
    }

    // ---- ADD ---------------------------------------------------------------

    proptest! {
        #[test]
        fn add_i8_matches_f64(seed in any::<u64>(), n in 1usize..200, act in 0usize..3) {
            let mut rng = Rng(seed);
            let (s1, s2) = (0.01 * rng.real(0.2, 5.0), 0.01 * rng.real(0.2, 5.0));
            let s_out = (s1 + s2) * rng.real(0.5, 2.0);
            let (z1, z2, zo) = (rng.int(-128, 127), rng.int(-128, 127), rng.int(-128, 127));
            let act = [FusedActivation::None, FusedActivation::Relu, FusedActivation::Relu6][act];
            let stage = OutputStage::from_activation::<i8>(act, s_out, zo).unwrap();
            let p = AddParams::from_scales::<i8, i8>((s1, z1), (s2, z2), s_out, stage).unwrap();
            let a: Vec<i8> = (0..n).map(|_| rng.int(-128, 127) as i8).collect();
            let b: Vec<i8> = (0..n).map(|_| rng.int(-128, 127) as i8).collect();
            let mut out = vec![0i8; n];
            add(&p, &a, &b, &mut out).unwrap();
            for i in 0..n {
                let r = s1 * f64::from(i32::from(a[i]) - z1) + s2 * f64::from(i32::from(b[i]) - z2);
                let want = requant_ref(r / s_out, zo, stage.act_min, stage.act_max);
                prop_assert!((i32::from(out[i]) - want).abs() <= 1, "{} vs {}", out[i], want);
            }
        }

        #[test]
        fn add_i16_i8_matches_f64(seed in any::<u64>(), n in 1usize..200) {
            let mut rng = Rng(seed);
            let (s1, s2) = (1e-4 * rng.real(0.2, 5.0), 0.01 * rng.real(0.2, 5.0));
            let s_out = 1e-4 * rng.real(1.0, 10.0);
            let z2 = rng.int(-128, 127);
            let stage = OutputStage::from_activation::<i16>(FusedActivation::None, s_out, 0).unwrap();
            let p = AddParams::from_scales::<i16, i8>((s1, 0), (s2, z2), s_out, stage).unwrap();
            let a: Vec<i16> = (0..n).map(|_| rng.int(-32768, 32767) as i16).collect();
            let b: Vec<i8> = (0..n).map(|_| rng.int(-128, 127) as i8).collect();
            let mut out = vec![0i16; n];
            add(&p, &a, &b, &mut out).unwrap();
            for i in 0..n {
                let r = s1 * f64::from(a[i]) + s2 * f64::from(i32::from(b[i]) - z2);
                let want = requant_ref(r / s_out, 0, -32768, 32767);
                prop_assert!((i32::from(out[i]) - want).abs() <= 1, "{} vs {}", out[i], want);
            }
        }
    }

    proptest! {
        /// The i32 split evaluation is bit-identical to the i64 formula,
        /// extremes included.
        #[test]
        fn add_split_is_exact(seed in any::<u64>(), m1 in 0i32..(1 << 29), m2 in 0i32..(1 << 29), shift in 16u32..=45, zo in -100i32..100) {
            let mut rng = Rng(seed);
            let p = AddParams {
                input1_zero_point: 0,
                input1_multiplier: m1,
                input2_zero_point: 0,
                input2_multiplier: m2,
                shift,
                output_stage: OutputStage { zero_point: zo, act_min: i32::MIN, act_max: i32::MAX },
            };
            let mut a: Vec<i16> = (0..64).map(|_| rng.int(-32768, 32767) as i16).collect();
            let mut b: Vec<i16> = (0..64).map(|_| rng.int(-32768, 32767) as i16).collect();
            a.extend([i16::MIN, i16::MIN, i16::MAX, i16::MAX, 0, -1]);
            b.extend([i16::MIN, i16::MAX, i16::MIN, i16::MAX, -1, 0]);
            let mut out = vec![0i16; a.len()];
            add(&p, &a, &b, &mut out).unwrap();
            for i in 0..a.len() {
                let v = (i64::from(a[i]) * i64::from(m1) + i64::from(b[i]) * i64::from(m2) + (1i64 << (shift - 1))) >> shift;
                let want = (v + i64::from(zo)).clamp(-32768, 32767);
                prop_assert_eq!(i64::from(out[i]), want, "element {}", i);
            }
        }
    }

    // ---- MAX_POOL, PAD -----------------------------------------------------

    #[test]
    fn max_pool_2x2_literal() {
        #[rustfmt::skip]
        let img: [i8; 20] = [
            1, 5, -3, 2, 9,
            0, 4, 7, -8, 1,
            3, 3, 3, 3, 3,
            -1, 6, 2, 10, 4,
        ];
        let p = PoolParams::default();
        let s = pool_output_shape(&p, Shape::new(4, 5, 1)).unwrap();
        assert_eq!(s, Shape::new(2, 2, 1)); // VALID drops the last column
        let mut out = [0i8; 4];
        max_pool2d(&p, &img, Shape::new(4, 5, 1), &mut out, s).unwrap();
        assert_eq!(out, [5, 7, 6, 10]);
        // SAME on an odd width: the last window sees one column.
        let ps = PoolParams {
            window: Window {
                padding: Padding::Same,
                ..p.window
            },
            ..p
        };
        let s = pool_output_shape(&ps, Shape::new(4, 5, 1)).unwrap();
        assert_eq!(s, Shape::new(2, 3, 1));
        let mut out = [0i8; 6];
        max_pool2d(&ps, &img, Shape::new(4, 5, 1), &mut out, s).unwrap();
        assert_eq!(out, [5, 7, 9, 6, 10, 4]);
        // A RELU6-like clamp.
        let pc = PoolParams {
            output: OutputStage {
                zero_point: 0,
                act_min: 0,
                act_max: 6,
            },
            ..ps
        };
        max_pool2d(&pc, &img, Shape::new(4, 5, 1), &mut out, s).unwrap();
        assert_eq!(out, [5, 6, 6, 6, 6, 4]);
    }

    proptest! {
        #[test]
        fn max_pool_matches_naive(seed in any::<u64>(), h in 1usize..9, w in 1usize..9, c in 1usize..5, k in 1usize..4, st in 1usize..3, same in any::<bool>()) {
            prop_assume!(same || (k <= h && k <= w));
            let mut rng = Rng(seed);
            let img: Vec<i16> = (0..h * w * c).map(|_| rng.int(-32768, 32767) as i16).collect();
            let p = PoolParams {
                window: Window { stride_h: st, stride_w: st, padding: if same { Padding::Same } else { Padding::Valid } },
                filter_h: k, filter_w: k, output: OutputStage::default(),
            };
            let s = pool_output_shape(&p, Shape::new(h, w, c)).unwrap();
            let mut out = vec![0i16; s.len().unwrap()];
            max_pool2d(&p, &img, Shape::new(h, w, c), &mut out, s).unwrap();
            let pt = if same { ((s.h - 1) * st + k).saturating_sub(h) / 2 } else { 0 };
            let pl = if same { ((s.w - 1) * st + k).saturating_sub(w) / 2 } else { 0 };
            for oy in 0..s.h { for ox in 0..s.w { for ch in 0..c {
                let mut m = i16::MIN;
                for ky in 0..k { for kx in 0..k {
                    let iy = (oy * st + ky) as isize - pt as isize;
                    let ix = (ox * st + kx) as isize - pl as isize;
                    if iy >= 0 && ix >= 0 && (iy as usize) < h && (ix as usize) < w {
                        m = m.max(img[((iy as usize) * w + ix as usize) * c + ch]);
                    }
                }}
                prop_assert_eq!(out[(oy * s.w + ox) * c + ch], m);
            }}}
        }
    }

    #[test]
    fn pad_literal_spatial_and_channels() {
        let img: [i8; 4] = [1, 2, 3, 4]; // 1×2×2
        let p = PadParams {
            before: Shape::new(1, 0, 1),
            after: Shape::new(0, 1, 0),
        };
        let s = pad_output_shape(&p, Shape::new(1, 2, 2)).unwrap();
        assert_eq!(s, Shape::new(2, 3, 3));
        let mut out = [0i8; 18];
        pad(&p, &img, Shape::new(1, 2, 2), -7, &mut out, s).unwrap();
        #[rustfmt::skip]
        let want: [i8; 18] = [
            -7, -7, -7,  -7, -7, -7,  -7, -7, -7,
            -7, 1, 2,    -7, 3, 4,    -7, -7, -7,
        ];
        assert_eq!(out, want);
        assert!(pad(
            &p,
            &img,
            Shape::new(1, 2, 2),
            0,
            &mut out,
            Shape::new(3, 2, 3)
        )
        .is_err());
    }

    // ---- RESIZE_BILINEAR ---------------------------------------------------

    /// TFLite's float reference (`reference_ops::ResizeBilinear`) in f64.
    fn ref_resize(p: &ResizeParams, img: &[i32], si: Shape, so: Shape) -> Vec<i32> {
        let scale = |i: usize, o: usize| {
            if p.align_corners && o > 1 {
                (i as f64 - 1.0) / (o as f64 - 1.0)
            } else {
                i as f64 / o as f64
            }
        };
        let (sy, sx) = (scale(si.h, so.h), scale(si.w, so.w));
        let coord = |v: usize, s: f64, n: usize| {
            let x = if p.half_pixel_centers {
                (v as f64 + 0.5) * s - 0.5
            } else {
                v as f64 * s
            };
            let lo = (x.floor() as isize).max(0) as usize;
            let hi = (x.ceil() as usize).min(n - 1);
            (x, lo, hi)
        };
        let mut out = vec![0; so.len().unwrap()];
        for oy in 0..so.h {
            for ox in 0..so.w {
                for c in 0..so.c {
                    let (y, y0, y1) = coord(oy, sy, si.h);
                    let (x, x0, x1) = coord(ox, sx, si.w);
                    let v = |yy: usize, xx: usize| f64::from(img[(yy * si.w + xx) * si.c + c]);
                    let (dy, dx) = (y - y0 as f64, x - x0 as f64);
                    let r = v(y0, x0) * (1.0 - dy) * (1.0 - dx)
                        + v(y1, x0) * dy * (1.0 - dx)
                        + v(y0, x1) * (1.0 - dy) * dx
                        + v(y1, x1) * dy * dx;
                    out[(oy * so.w + ox) * so.c + c] = round_half_up(r) as i32;
                }
            }
        }
        out
    }

    #[test]
    fn resize_literal_half_pixel_and_align_corners() {
        let img: [i8; 4] = [0, 40, 80, 120]; // 2×2×1
        let mut out = [0i8; 16];
        let hp = ResizeParams {
            align_corners: false,
            half_pixel_centers: true,
        };
        resize_bilinear(
            &hp,
            &img,
            Shape::new(2, 2, 1),
            &mut out,
            Shape::new(4, 4, 1),
        )
        .unwrap();
        // Source x of the output columns: -0.25→0, 0.25, 0.75, 1.25→1.
        #[rustfmt::skip]
        assert_eq!(out, [
            0, 10, 30, 40,
            20, 30, 50, 60,
            60, 70, 90, 100,
            80, 90, 110, 120,
        ]);
        let ac = ResizeParams {
            align_corners: true,
            half_pixel_centers: false,
        };
        let mut out = [0i8; 9];
        resize_bilinear(
            &ac,
            &img,
            Shape::new(2, 2, 1),
            &mut out,
            Shape::new(3, 3, 1),
        )
        .unwrap();
        assert_eq!(out, [0, 20, 40, 40, 60, 80, 80, 100, 120]);
        let plain = ResizeParams::default();
        resize_bilinear(
            &plain,
            &img,
            Shape::new(2, 2, 1),
            &mut out,
            Shape::new(3, 3, 1),
        )
        .unwrap();
        // Source 0, 2/3, 4/3→1: 0, 26.67→27, 40.
        assert_eq!(out[..3], [0, 27, 40]);
        let both = ResizeParams {
            align_corners: true,
            half_pixel_centers: true,
        };
        assert!(resize_bilinear(
            &both,
            &img,
            Shape::new(2, 2, 1),
            &mut out,
            Shape::new(3, 3, 1)
        )
        .is_err());
    }

    proptest! {
        #[test]
        fn resize_matches_f64(seed in any::<u64>(), hi_ in 1usize..7, wi in 1usize..7, ho in 1usize..13, wo in 1usize..13, c in 1usize..4, mode in 0usize..3, wide in any::<bool>()) {
            let mut rng = Rng(seed);
            let p = [ResizeParams::default(), ResizeParams { align_corners: true, half_pixel_centers: false }, ResizeParams { align_corners: false, half_pixel_centers: true }][mode];
            let (si, so) = (Shape::new(hi_, wi, c), Shape::new(ho, wo, c));
            let (lo, hi) = if wide { (-32768, 32767) } else { (-128, 127) };
            let img: Vec<i32> = (0..si.len().unwrap()).map(|_| rng.int(lo, hi)).collect();
            let want = ref_resize(&p, &img, si, so);
            let got: Vec<i32> = if wide {
                let x: Vec<i16> = img.iter().map(|&v| v as i16).collect();
                let mut o = vec![0i16; so.len().unwrap()];
                resize_bilinear(&p, &x, si, &mut o, so).unwrap();
                o.iter().map(|&v| i32::from(v)).collect()
            } else {
                let x: Vec<i8> = img.iter().map(|&v| v as i8).collect();
                let mut o = vec![0i8; so.len().unwrap()];
                resize_bilinear(&p, &x, si, &mut o, so).unwrap();
                o.iter().map(|&v| i32::from(v)).collect()
            };
            assert_within_one(&got, &want)?;
        }
    }

    // ---- LOGISTIC ----------------------------------------------------------

    fn sigmoid(x: f64) -> f64 {
        1.0 / (1.0 + (-x).exp())
    }

    #[test]
    fn sigmoid_q30_is_accurate() {
        let mut worst = 0.0f64;
        for i in -(40 << 10)..=(40 << 10) {
            let x = i64::from(i) << (SIG_IN_FRAC - 10);
            let got = sigmoid_q30(x) as f64 / (1u64 << 30) as f64;
            let want = sigmoid(x as f64 / (1u64 << SIG_IN_FRAC) as f64);
            worst = worst.max((got - want).abs());
        }
        assert!(worst < 2.0f64.powi(-26), "worst error {worst:e}");
        assert_eq!(sigmoid_q30(0), 1 << 29);
    }

    proptest! {
        #[test]
        fn logistic_i8_matches_f64(scale in 0.005f64..0.5, zp in -128i32..=127) {
            let lut = LogisticI8::new(scale, zp).unwrap();
            let input: Vec<i8> = (-128..=127).collect();
            let mut out = vec![0i8; 256];
            lut.run(&input, &mut out).unwrap();
            for (&q, &o) in input.iter().zip(&out) {
                let want = requant_ref(sigmoid(scale * f64::from(i32::from(q) - zp)) * 256.0, -128, -128, 127);
                prop_assert!((i32::from(o) - want).abs() <= 1, "q {}: {} vs {}", q, o, want);
            }
        }

        #[test]
        fn logistic_i16_matches_f64(scale in 1e-5f64..2e-3, seed in any::<u64>()) {
            let lut = LogisticI16::new(scale).unwrap();
            let mut rng = Rng(seed);
            let mut input: Vec<i16> = (0..500).map(|_| rng.int(-32768, 32767) as i16).collect();
            input.extend([i16::MIN, -1, 0, 1, i16::MAX]);
            let mut out = vec![0i16; input.len()];
            lut.run(&input, &mut out).unwrap();
            for (&q, &o) in input.iter().zip(&out) {
                let want = requant_ref(sigmoid(scale * f64::from(q)) * 32768.0, 0, -32768, 32767);
                prop_assert!((i32::from(o) - want).abs() <= 1, "q {}: {} vs {}", q, o, want);
            }
        }
    }
}
