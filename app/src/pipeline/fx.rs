//! Every fixed-point format of the pipeline, in one place (STYLE §4).
//!
//! The pipeline is integer only so that a clip gives bit-identical results on
//! the x86 simulator and an ARM board. Values that carry a unit are small
//! newtypes over the `fixed` crate (1.28) so that mixing them is a type error:
//!
//! | type        | inner     | Q format | meaning                                   |
//! |-------------|-----------|----------|-------------------------------------------|
//! | [`Px`]      | `I16F16`  | Q16.16   | a sub-pixel coordinate at working resolution |
//! | [`Flow`]    | 2×`I10F6` | Q10.6    | a displacement `(u, v)` in px, ±512 px, 1/64 px steps |
//! | [`Weight`]  | `U0F16`+1 | Q0.16 (0..=65536 in `u32`) | an interpolation weight in `0..=1` |
//!
//! Inside the flow kernel two more formats are used, named here so that no
//! other module shifts by a magic number:
//!
//! * warp offsets are `i32` in Q.[`WARP_FRAC_BITS`] (1/256 px), in the pixel
//!   units of the pyramid level being solved;
//! * bilinear warp weights are Q.[`LERP_FRAC_BITS`] (1/128), so that the
//!   horizontal blend of two 8-bit pixels fits an `i16`/`u16` lane;
//! * warped grey values are `i16` in Q.[`SAMPLE_FRAC_BITS`] (1/64 grey level).
//!
//! Conversions round to nearest (ties away from zero) and saturate; they
//! never wrap.

use fixed::types::{I10F6, I16F16};

/// Fractional bits of the per-level warp offsets used inside the flow kernel.
pub const WARP_FRAC_BITS: u32 = 8;
/// One pixel in Q.[`WARP_FRAC_BITS`]: 1.0 px.
pub const WARP_ONE: i32 = 1 << WARP_FRAC_BITS;
/// Fractional bits of a bilinearly warped grey value in the flow kernel
/// (`255 << 6` = 16320 fits `i16`).
pub const SAMPLE_FRAC_BITS: u32 = 6;
/// Fractional bits of the bilinear weights of the flow kernel's warp.
pub const LERP_FRAC_BITS: u32 = 7;
/// Fractional bits of a [`Flow`] component.
pub const FLOW_FRAC_BITS: u32 = 6;
/// Fractional bits of a [`Weight`].
pub const WEIGHT_FRAC_BITS: u32 = 16;

/// Rounds `x / 2^shift` to nearest, ties away from zero (`shift` in 1..63).
#[inline]
pub fn round_shift_i64(x: i64, shift: u32) -> i64 {
    let half = 1i64 << (shift - 1);
    if x >= 0 {
        (x + half) >> shift
    } else {
        -((-x + half) >> shift)
    }
}

/// Rounds `x / 2^shift` to nearest, ties towards +∞ (`shift` in 1..63):
/// branch-free, for hot loops.
#[inline]
pub fn round_half_up_shift_i64(x: i64, shift: u32) -> i64 {
    (x + (1i64 << (shift - 1))) >> shift
}

/// A reciprocal `2^62 / den` for dividing many numerators by one positive
/// denominator with a multiply: [`Recip::divide`] is within 1 of
/// `num / den` rounded, for `|num| < 2^62` and `den` in `1..2^62`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Recip(i64);

impl Recip {
    const SHIFT: u32 = 62;

    /// The reciprocal of `den` (clamped to at least 1).
    #[inline]
    pub fn new(den: i64) -> Recip {
        Recip((1i64 << Self::SHIFT) / den.max(1))
    }

    /// `num / den`, rounded (ties towards +∞; the truncated reciprocal can
    /// make it one less than the exact rounding), saturated to `i64`.
    #[inline]
    pub fn divide(self, num: i64) -> i64 {
        let p = i128::from(num) * i128::from(self.0) + (1i128 << (Self::SHIFT - 1));
        i64::try_from(p >> Self::SHIFT).unwrap_or(if num < 0 { i64::MIN } else { i64::MAX })
    }
}

/// Rounds `num / den` to nearest, ties away from zero; `den > 0`.
#[inline]
pub fn div_round_i64(num: i64, den: i64) -> i64 {
    debug_assert!(den > 0, "divisor must be positive");
    if num >= 0 {
        (num + den / 2) / den
    } else {
        -((-num + den / 2) / den)
    }
}

/// Saturates an `i64` into `i16`.
#[inline]
fn sat_i16(x: i64) -> i16 {
    i16::try_from(x).unwrap_or(if x < 0 { i16::MIN } else { i16::MAX })
}

/// Saturates an `i64` into `i32`.
#[inline]
pub fn sat_i32(x: i64) -> i32 {
    i32::try_from(x).unwrap_or(if x < 0 { i32::MIN } else { i32::MAX })
}

/// A sub-pixel coordinate at working resolution, Q16.16 (`I16F16`).
///
/// Pixel `x` covers `[x - 0.5, x + 0.5)`; integer values are pixel centres.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Hash)]
pub struct Px(I16F16);

impl Px {
    /// 0 px.
    pub const ZERO: Px = Px(I16F16::ZERO);
    /// 0.5 px (`0x8000` = 32768 / 65536).
    pub const HALF: Px = Px(I16F16::from_bits(0x8000));

    /// The pixel centre `x`, saturating outside ±32767.
    #[inline]
    pub fn from_int(x: i32) -> Px {
        Px(I16F16::from_bits(sat_i32(i64::from(x) << 16)))
    }

    /// `num / den` px rounded to the nearest 1/65536 px; `den > 0`.
    #[inline]
    pub fn from_ratio(num: i64, den: i64) -> Px {
        Px(I16F16::from_bits(sat_i32(div_round_i64(num << 16, den))))
    }

    /// From raw Q16.16 bits.
    #[inline]
    pub const fn from_bits(bits: i32) -> Px {
        Px(I16F16::from_bits(bits))
    }

    /// The raw Q16.16 bits.
    #[inline]
    pub const fn to_bits(self) -> i32 {
        self.0.to_bits()
    }

    /// Rounded to the nearest pixel (ties away from zero).
    #[inline]
    pub fn round_to_i32(self) -> i32 {
        sat_i32(round_shift_i64(i64::from(self.to_bits()), 16))
    }

    /// The sum, saturating.
    #[inline]
    pub fn saturating_add(self, other: Px) -> Px {
        Px(self.0.saturating_add(other.0))
    }
}

/// An interpolation weight in `0..=1`, Q0.16 held in a `u32` so that 1.0
/// (65536) is representable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Hash)]
pub struct Weight(u32);

impl Weight {
    /// 0.
    pub const ZERO: Weight = Weight(0);
    /// 1.0 (`65536`).
    pub const ONE: Weight = Weight(1 << WEIGHT_FRAC_BITS);

    /// From raw Q0.16 bits, clamped to `0..=65536`.
    #[inline]
    pub fn from_bits(bits: u32) -> Weight {
        Weight(bits.min(Self::ONE.0))
    }

    /// The raw Q0.16 bits (`0..=65536`).
    #[inline]
    pub const fn to_bits(self) -> u32 {
        self.0
    }

    /// `1 - self`.
    #[inline]
    pub fn complement(self) -> Weight {
        Weight(Self::ONE.0 - self.0)
    }
}

/// A displacement `(u, v)` in working-resolution pixels, each Q10.6
/// (`I10F6`, range ±512 px, step 1/64 px): pixel `p` of the earlier frame is
/// at `p + (u, v)` in the later one. Four bytes, so a flow grid stays small
/// in the per-frame state (DESIGN "Per-frame state").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct Flow {
    u: I10F6,
    v: I10F6,
}

impl Flow {
    /// No motion.
    pub const ZERO: Flow = Flow {
        u: I10F6::ZERO,
        v: I10F6::ZERO,
    };
    /// One pixel in Q10.6 bits: 1.0 px (`64`).
    pub const ONE_PX_BITS: i16 = 1 << FLOW_FRAC_BITS;

    /// From raw Q10.6 bits.
    #[inline]
    pub const fn from_bits(u: i16, v: i16) -> Flow {
        Flow {
            u: I10F6::from_bits(u),
            v: I10F6::from_bits(v),
        }
    }

    /// The raw Q10.6 bits `(u, v)`.
    #[inline]
    pub const fn to_bits(self) -> (i16, i16) {
        (self.u.to_bits(), self.v.to_bits())
    }

    /// Whole pixels `(u, v)`, saturating.
    #[inline]
    pub fn from_int(u: i32, v: i32) -> Flow {
        let b = |x: i32| sat_i16(i64::from(x) << FLOW_FRAC_BITS);
        Flow::from_bits(b(u), b(v))
    }

    /// From a kernel warp offset in Q.[`WARP_FRAC_BITS`] pixels of pyramid
    /// level `level` (one level-`level` pixel is `2^level` working pixels),
    /// rounded to nearest and saturated.
    #[inline]
    pub fn from_level_warp(u: i32, v: i32, level: u32) -> Flow {
        let conv = |x: i32| {
            let x = i64::from(x) << level.min(16);
            sat_i16(round_shift_i64(x, WARP_FRAC_BITS - FLOW_FRAC_BITS))
        };
        Flow::from_bits(conv(u), conv(v))
    }

    /// The displacement in Q.[`WARP_FRAC_BITS`] working pixels (exact).
    #[inline]
    pub fn to_warp(self) -> (i32, i32) {
        let s = |x: I10F6| i32::from(x.to_bits()) << (WARP_FRAC_BITS - FLOW_FRAC_BITS);
        (s(self.u), s(self.v))
    }

    /// `(u, v)` as `f32`, for file writers and tests outside the pipeline
    /// (a conversion, not arithmetic: exact, since 16 bits fit in `f32`).
    #[inline]
    pub fn to_f32(self) -> (f32, f32) {
        (self.u.to_num::<f32>(), self.v.to_num::<f32>())
    }

    /// Bilinear blend of four corner vectors: `f00` at (0,0), `f10` at (1,0),
    /// `f01` at (0,1), `f11` at (1,1), at fractional position `(wx, wy)`,
    /// rounded to nearest, ties up (within 1/2 LSB of the exact value).
    #[inline]
    pub fn bilerp(f00: Flow, f10: Flow, f01: Flow, f11: Flow, wx: Weight, wy: Weight) -> Flow {
        let (ax, ay) = (i64::from(wx.complement().0), i64::from(wy.complement().0));
        let (bx, by) = (i64::from(wx.0), i64::from(wy.0));
        let w = [ax * ay, bx * ay, ax * by, bx * by];
        let blend = |c: [i16; 4]| {
            let s: i64 = c.iter().zip(w).map(|(&c, w)| i64::from(c) * w).sum();
            sat_i16(round_half_up_shift_i64(s, 2 * WEIGHT_FRAC_BITS))
        };
        Flow::from_bits(
            blend([
                f00.u.to_bits(),
                f10.u.to_bits(),
                f01.u.to_bits(),
                f11.u.to_bits(),
            ]),
            blend([
                f00.v.to_bits(),
                f10.v.to_bits(),
                f01.v.to_bits(),
                f11.v.to_bits(),
            ]),
        )
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::float_arithmetic, clippy::cast_possible_truncation)]
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn constants_have_their_decimal_values() {
        assert_eq!(Px::HALF.0.to_num::<f64>(), 0.5);
        assert_eq!(Weight::ONE.to_bits(), 65536);
        assert_eq!(Flow::from_bits(Flow::ONE_PX_BITS, 0).to_f32(), (1.0, 0.0));
        assert_eq!(WARP_ONE, 256);
        // The kernel's lane bounds: a 7-bit blend of 8-bit pixels fits i16,
        // and the two rounded-down halves of the vertical blend give Q.6.
        assert!(255 << LERP_FRAC_BITS <= i32::from(i16::MAX));
        assert_eq!(2 * LERP_FRAC_BITS + 8 - 16, SAMPLE_FRAC_BITS);
        assert_eq!(Px::from_int(3).to_bits(), 3 << 16);
    }

    #[test]
    fn rounding_is_to_nearest_away_from_zero() {
        assert_eq!(round_shift_i64(3, 1), 2);
        assert_eq!(round_shift_i64(-3, 1), -2);
        assert_eq!(round_shift_i64(5, 2), 1);
        assert_eq!(div_round_i64(-7, 2), -4);
        assert_eq!(Px::from_bits(0x18000).round_to_i32(), 2);
    }

    #[test]
    fn flow_saturates_instead_of_wrapping() {
        assert_eq!(
            Flow::from_int(100_000, -100_000).to_bits(),
            (i16::MAX, i16::MIN)
        );
        assert_eq!(Flow::from_level_warp(i32::MAX, 0, 3).to_bits().0, i16::MAX);
    }

    proptest! {
        #[test]
        fn level_warp_matches_f64(u in -60_000i32..60_000, v in -60_000i32..60_000, level in 0u32..3) {
            let f = Flow::from_level_warp(u, v, level);
            let exact = |x: i32| f64::from(x) * f64::from(1u32 << level) / 256.0 * 64.0;
            let (bu, bv) = f.to_bits();
            prop_assert!((f64::from(bu) - exact(u)).abs() <= 0.5 + 1e-9 || exact(u).abs() > 32767.0);
            prop_assert!((f64::from(bv) - exact(v)).abs() <= 0.5 + 1e-9 || exact(v).abs() > 32767.0);
        }

        #[test]
        fn recip_matches_f64(num in -(1i64 << 56)..(1i64 << 56), den in 1i64..(1i64 << 44)) {
            let exact = (num as f64 / den as f64).round();
            let got = Recip::new(den).divide(num) as f64;
            prop_assert!((got - exact).abs() <= 1.0 + exact.abs() * 1e-15, "{} vs {}", got, exact);
        }

        #[test]
        fn warp_round_trip(u in any::<i16>(), v in any::<i16>()) {
            let f = Flow::from_bits(u, v);
            let (wu, wv) = f.to_warp();
            prop_assert_eq!(Flow::from_level_warp(wu, wv, 0), f);
        }

        #[test]
        fn px_ratio_matches_f64(num in -1_000_000i64..1_000_000, den in 1i64..1000) {
            let p = Px::from_ratio(num, den);
            let exact = num as f64 / den as f64 * 65536.0;
            prop_assume!(exact.abs() < 2_147_483_000.0);
            prop_assert!((f64::from(p.to_bits()) - exact).abs() <= 0.5 + 1e-6);
        }

        #[test]
        fn bilerp_matches_f64(c in proptest::array::uniform8(any::<i16>()), wx in 0u32..=65536, wy in 0u32..=65536) {
            let f = |i: usize| Flow::from_bits(c[2 * i], c[2 * i + 1]);
            let r = Flow::bilerp(f(0), f(1), f(2), f(3), Weight::from_bits(wx), Weight::from_bits(wy));
            let (x, y) = (f64::from(wx) / 65536.0, f64::from(wy) / 65536.0);
            let exact = |k: usize| {
                f64::from(c[k]) * (1.0 - x) * (1.0 - y) + f64::from(c[2 + k]) * x * (1.0 - y)
                    + f64::from(c[4 + k]) * (1.0 - x) * y + f64::from(c[6 + k]) * x * y
            };
            let (ru, rv) = r.to_bits();
            prop_assert!((f64::from(ru) - exact(0)).abs() <= 1.0);
            prop_assert!((f64::from(rv) - exact(1)).abs() <= 1.0);
        }
    }
}
