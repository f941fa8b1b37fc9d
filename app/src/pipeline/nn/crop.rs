//! The square person crop the landmark network sees: an axis-aligned
//! square of the working frame, resampled bilinearly to 256×256 RGB in
//! integer arithmetic, and the inverse map from crop pixels back to working
//! pixels.
//!
//! Coordinates are continuous (pixel `i` spans `[i, i + 1)`), so a crop
//! point `u` maps to `left + u · side / 256`. Parts of the square outside
//! the frame are black, as MediaPipe's letterbox pads them. The crop is not
//! rotated (MediaPipe rotates it by the hip–shoulder angle; an upright
//! patient at a physio station needs no rotation, and an unrotated crop
//! keeps the map a pure scale and shift).

use super::super::image::Plane;
use super::super::parts::{Pt, COORD_ONE};

/// Side of the network input.
pub const CROP: usize = 256;
/// Fraction bits of the sampling position.
const FRAC: u32 = 16;

/// A square window of the working frame, in Q4 working pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Crop {
    /// Left edge, Q4.
    pub left: i32,
    /// Top edge, Q4.
    pub top: i32,
    /// Side, Q4 (at least one pixel).
    pub side: i32,
}

impl Crop {
    /// The square of side `side` (Q4) centred on `c`.
    pub fn centred(c: Pt, side: i32) -> Self {
        let side = side.max(COORD_ONE);
        Self {
            left: c.x - side / 2,
            top: c.y - side / 2,
            side,
        }
    }

    /// The whole `w`×`h` frame, letterboxed: the square of side
    /// `max(w, h)` centred on the frame.
    pub fn letterbox(w: usize, h: usize) -> Self {
        let wq = i32::try_from(w).unwrap_or(i32::MAX / 64) * COORD_ONE;
        let hq = i32::try_from(h).unwrap_or(i32::MAX / 64) * COORD_ONE;
        Self::centred(Pt::new(wq / 2, hq / 2), wq.max(hq))
    }

    /// The working-pixel point (Q4) of crop point `(u, v)` given in crop
    /// pixels with `frac` fraction bits.
    pub fn to_frame(&self, u: i32, v: i32, frac: u32) -> Pt {
        let s = i64::from(self.side);
        let map = |p: i32, o: i32| {
            let num = i64::from(p) * s;
            let den = (CROP as i64) << frac;
            let q = num.div_euclid(den) + i64::from((2 * num.rem_euclid(den)) >= den);
            i32::try_from(i64::from(o) + q).unwrap_or(if q < 0 { i32::MIN } else { i32::MAX })
        };
        Pt::new(map(u, self.left), map(v, self.top))
    }

    /// Resamples the crop of `rgb` (3 channels) into `dst` (256×256×3).
    /// Does nothing when `rgb` is not a 3-channel plane or `dst` is short.
    pub fn sample_mut(&self, rgb: &Plane, dst: &mut [u8]) {
        if rgb.channels() != 3 || dst.len() < CROP * CROP * 3 {
            return;
        }
        let (w, h) = (rgb.width() as i64, rgb.height() as i64);
        let src = rgb.data();
        // Sample position of output pixel u, in source index space, Q16:
        // left + (u + 0.5) · side / 256 − 0.5, with the Q4 inputs widened.
        let one = 1i64 << FRAC;
        let q4 = i64::from(COORD_ONE);
        let step = (i64::from(self.side) << FRAC) / (q4 * CROP as i64);
        let x0 = (i64::from(self.left) << FRAC) / q4 + step / 2 - one / 2;
        let y0 = (i64::from(self.top) << FRAC) / q4 + step / 2 - one / 2;
        let px = |x: i64, y: i64, c: usize| -> i64 {
            if x < 0 || y < 0 || x >= w || y >= h {
                return 0;
            }
            usize::try_from(y * w + x)
                .ok()
                .and_then(|i| src.get(i * 3 + c))
                .map_or(0, |&v| i64::from(v))
        };
        for v in 0..CROP {
            let sy = y0 + step * v as i64;
            let (iy, fy) = (sy >> FRAC, (sy & (one - 1)) >> 8);
            for u in 0..CROP {
                let sx = x0 + step * u as i64;
                let (ix, fx) = (sx >> FRAC, (sx & (one - 1)) >> 8);
                let d = (v * CROP + u) * 3;
                for c in 0..3 {
                    let top = px(ix, iy, c) * (256 - fx) + px(ix + 1, iy, c) * fx;
                    let bot = px(ix, iy + 1, c) * (256 - fx) + px(ix + 1, iy + 1, c) * fx;
                    let val = (top * (256 - fy) + bot * fy + (1 << 15)) >> 16;
                    dst[d + c] = u8::try_from(val.clamp(0, 255)).unwrap_or(u8::MAX);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn letterbox_maps_corners_back() {
        let c = Crop::letterbox(180, 320);
        assert_eq!(c.side, 320 * 16);
        assert_eq!(c.left, (90 - 160) * 16);
        let p = c.to_frame(0, 0, 0);
        assert_eq!(p, Pt::new(-70 * 16, 0));
        let p = c.to_frame(256, 256, 0);
        assert_eq!(p, Pt::new(250 * 16, 320 * 16));
        let p = c.to_frame(128 << 8, 64 << 8, 8);
        assert_eq!(p, Pt::new(90 * 16, 80 * 16));
    }

    #[test]
    fn identity_crop_copies_pixels() {
        let mut p = Plane::new(256, 256, 3);
        for (i, v) in p.data_mut().iter_mut().enumerate() {
            *v = u8::try_from(i * 7 % 251).expect("< 251");
        }
        let c = Crop::letterbox(256, 256);
        let mut out = vec![0u8; CROP * CROP * 3];
        c.sample_mut(&p, &mut out);
        assert_eq!(&out[..], p.data());
    }

    #[test]
    fn outside_is_black() {
        let mut p = Plane::new(100, 200, 3);
        p.data_mut().fill(200);
        let c = Crop::letterbox(100, 200);
        let mut out = vec![0u8; CROP * CROP * 3];
        c.sample_mut(&p, &mut out);
        assert_eq!(out[128 * 3 * CROP], 0);
        assert_eq!(out[(128 * CROP + 128) * 3], 200);
    }
}
