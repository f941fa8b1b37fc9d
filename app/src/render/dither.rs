//! Error diffusion for the grey panels and the thermal printer.
//!
//! A scene is rasterised in colour ([`super::raster`]), composited over
//! white, reduced to luma, and diffused to the output's levels with
//! Floyd–Steinberg weights (7, 3, 5, 1 of 16) on a serpentine scan (left to
//! right on even rows, right to left on odd ones, which avoids the
//! "worm" artefacts of a one-way scan). Levels are 0, 85, 170, 255 for a
//! 4-grey panel and 0, 255 for 1-bit panels and the printer. Flat areas at
//! exactly a level (the layout draws text, arrows and outlines at the grey
//! levels) carry no error and stay clean; only the ghosts' photographs and
//! anti-aliased edges turn into dot patterns.
//!
//! The output goes into any embedded-graphics `DrawTarget<Color = Gray2>`
//! (such as the panel's [`EinkFrame`]), or into a [`PrintRaster`].

use embedded_graphics_core::pixelcolor::Gray2;
use embedded_graphics_core::prelude::{DrawTarget, Point};
use embedded_graphics_core::Pixel;
use kinogram_hal::{EinkFrame, PrintRaster, Size};

use crate::pipeline::thumbs::ThumbRing;

use super::raster::{luma_over_white, rasterize, RasterError};
use super::Scene;

/// The grey levels of an output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Levels {
    /// Black, dark grey, light grey, white.
    Four,
    /// Black and white.
    Two,
}

impl Levels {
    /// Nearest level to `v` (8-bit luma, may be out of range): its index in
    /// 0..=3 (Two uses 0 and 3) and its luma.
    fn quantise(self, v: i32) -> (u8, i32) {
        match self {
            Levels::Four => {
                let i = ((v + 42) / 85).clamp(0, 3);
                (i as u8, i * 85)
            }
            Levels::Two => {
                if v >= 128 {
                    (3, 255)
                } else {
                    (0, 0)
                }
            }
        }
    }
}

/// Diffuses `luma` (`w × h`, row-major) to `levels`, calling `put(x, y,
/// level)` once per pixel with the level 0 (black) ..= 3 (white).
pub fn diffuse(
    luma: &[u8],
    w: usize,
    h: usize,
    levels: Levels,
    mut put: impl FnMut(usize, usize, u8),
) {
    if w == 0 || luma.len() < w * h {
        return;
    }
    // Error rows in 1/16 units, with one guard cell each side.
    let mut cur = vec![0i32; w + 2];
    let mut next = vec![0i32; w + 2];
    for y in 0..h {
        next.fill(0);
        let ltr = y % 2 == 0;
        for i in 0..w {
            let x = if ltr { i } else { w - 1 - i };
            let v = i32::from(luma[y * w + x]) + cur[x + 1] / 16;
            let (level, q) = levels.quantise(v);
            put(x, y, level);
            let e = v - q;
            // Forward is +1 on even rows, -1 on odd ones.
            let (fwd, bwd) = if ltr { (x + 2, x) } else { (x, x + 2) };
            cur[fwd] += e * 7;
            next[bwd] += e * 3;
            next[x + 1] += e * 5;
            next[fwd] += e;
        }
        std::mem::swap(&mut cur, &mut next);
    }
}

/// Dithers `luma` into `target` (which is `w × h` or larger).
pub fn dither_into<D>(
    luma: &[u8],
    w: usize,
    h: usize,
    levels: Levels,
    target: &mut D,
) -> Result<(), D::Error>
where
    D: DrawTarget<Color = Gray2>,
{
    let mut px = Vec::with_capacity(w * h);
    diffuse(luma, w, h, levels, |x, y, l| {
        px.push(Pixel(Point::new(x as i32, y as i32), Gray2::new(l)));
    });
    target.draw_iter(px)
}

/// The scene as an e-ink frame: 4 greys, or black and white with `mono`.
pub fn eink_frame(
    scene: &Scene,
    thumbs: Option<&ThumbRing>,
    mono: bool,
) -> Result<EinkFrame, RasterError> {
    let pm = rasterize(scene, thumbs)?;
    let luma = luma_over_white(&pm);
    let (w, h) = (pm.width() as usize, pm.height() as usize);
    let mut frame = EinkFrame::new(Size {
        width: pm.width(),
        height: pm.height(),
    });
    let levels = if mono { Levels::Two } else { Levels::Four };
    let Ok(()) = dither_into(&luma, w, h, levels, &mut frame);
    Ok(frame)
}

/// The scene as a 1-bit print raster (a set bit is a black dot).
pub fn print_raster(scene: &Scene, thumbs: Option<&ThumbRing>) -> Result<PrintRaster, RasterError> {
    let pm = rasterize(scene, thumbs)?;
    let luma = luma_over_white(&pm);
    let (w, h) = (pm.width() as usize, pm.height() as usize);
    let mut r = PrintRaster::new(pm.width(), pm.height());
    diffuse(&luma, w, h, Levels::Two, |x, y, l| {
        r.set(x as u32, y as u32, l == 0);
    });
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pattern(luma: &[u8], w: usize, h: usize, levels: Levels) -> Vec<String> {
        let mut out = vec![vec![' '; w]; h];
        diffuse(luma, w, h, levels, |x, y, l| {
            out[y][x] = [b'#', b'+', b'.', b' '][usize::from(l)] as char;
        });
        out.into_iter().map(|r| r.into_iter().collect()).collect()
    }

    #[test]
    fn flat_levels_stay_flat() {
        for (v, c) in [(0u8, '#'), (85, '+'), (170, '.'), (255, ' ')] {
            let p = pattern(&[v; 36], 6, 6, Levels::Four);
            assert!(p.iter().all(|r| r.chars().all(|ch| ch == c)), "{v}: {p:?}");
        }
    }

    #[test]
    fn half_grey_is_a_checkerboard_in_one_bit() {
        let p = pattern(&[128; 64], 8, 8, Levels::Two);
        // Error diffusion of 50 % settles into alternating dots.
        let dark: usize = p.iter().map(|r| r.matches('#').count()).sum();
        assert_eq!(dark, 32, "{p:#?}");
        for r in &p[1..] {
            assert!(!r.contains("##") && !r.contains("  "), "{p:#?}");
        }
    }

    #[test]
    fn density_follows_the_tone() {
        // A quarter-grey (luma 191) between white and 170 in 4 greys, and a
        // 25 % black in 1 bit.
        let p = pattern(&[191; 400], 20, 20, Levels::Two);
        let dark: usize = p.iter().map(|r| r.matches('#').count()).sum();
        assert!((90..=110).contains(&dark), "{dark}");
        let p = pattern(&[212; 400], 20, 20, Levels::Four);
        let light: usize = p.iter().map(|r| r.matches('.').count()).sum();
        let white: usize = p.iter().map(|r| r.matches(' ').count()).sum();
        assert_eq!(light + white, 400);
        assert!((180..=220).contains(&light), "{light}");
    }

    #[test]
    fn ascii_pattern_of_a_ramp() {
        // A horizontal ramp 0 → 255 over 8 columns, 4 rows, 4 greys: dark on
        // the left, white on the right, levels never out of order by more
        // than one step.
        let luma: Vec<u8> = (0..4)
            .flat_map(|_| (0..8).map(|x| (x * 255 / 7) as u8))
            .collect();
        let p = pattern(&luma, 8, 4, Levels::Four);
        assert_eq!(
            p,
            ["##++..  ", "#+++... ", "##++..  ", "##++... "]
                .map(String::from)
                .to_vec(),
            "{p:#?}"
        );
    }

    #[test]
    fn writes_into_an_eink_frame() {
        let mut f = EinkFrame::new(Size {
            width: 4,
            height: 1,
        });
        dither_into(&[0, 85, 170, 255], 4, 1, Levels::Four, &mut f).unwrap();
        let got: Vec<u8> = (0..4).map(|x| f.get(x, 0).unwrap().level()).collect();
        assert_eq!(got, [0, 1, 2, 3]);
    }
}
