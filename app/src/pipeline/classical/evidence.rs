//! Silhouette evidence: the inside depth of the foreground mask (chamfer
//! 3-4 distance to the nearest background pixel, 3 per pixel step) inside
//! the person's box, and the score of a segment sampled over it.
//!
//! A part of half-width `r` lies along its axis at depth ≈ `r`, so a
//! sample scores `min(depth, cap) / cap` (Q8, 256 when at least `cap`
//! deep) and a sample off the mask scores `−out` (Q8). With `cap` near the
//! part's half-width this rewards axes that run along the middle of a limb
//! and penalises segments that leave the silhouette. With a colour table
//! ([`Evidence::build_colour`], [`super::colour`]) a sample on the mask
//! also scores `colour_weight / 256` times its colour's score for the part
//! sampled ([`SampleSpec::class`]).

use crate::pipeline::background::BBox;
use crate::pipeline::image::Plane;
use crate::pipeline::parts::Pt;

use super::colour::{BINS, CLASSES};
use super::geometry::DIR_Q12;
use crate::pipeline::background::quant;

/// Inside-depth map of one frame's mask, over its box.
#[derive(Debug, Clone)]
pub struct Evidence {
    w: usize,
    h: usize,
    /// Box, end exclusive (pixels).
    x0: i32,
    y0: i32,
    x1: i32,
    y1: i32,
    stride: usize,
    depth: Vec<u16>,
    /// Colour bin of each box pixel ([`quant`]).
    bins: Vec<u16>,
    /// Colour score per part and bin, Q8 (`CLASSES × BINS`).
    table: Vec<i16>,
    /// Q8 weight of the colour score; 0 when the frame has no colour.
    colour_w: i32,
}

/// How a segment is sampled and scored.
#[derive(Debug, Clone, Copy)]
pub struct SampleSpec {
    /// Depth (chamfer units, 3 per pixel) at which a sample is fully inside.
    pub cap: u16,
    /// Limb taper: beyond `5/2 · cap` deep the score falls linearly to a
    /// quarter at `5 · cap` (a thin part does not lie deep inside a thick
    /// one); off for the torso and head.
    pub taper: bool,
    /// Q8 penalty of a sample off the mask.
    pub out: i32,
    /// Samples along the segment, at `(i + ½) / n` of its length.
    pub n: usize,
    /// The part type sampled ([`crate::pipeline::parts::PartType::index`]),
    /// whose colour score the samples add.
    pub class: u8,
}

impl Evidence {
    /// A map for `w × h` frames (all buffers allocated here).
    pub fn new(w: usize, h: usize) -> Self {
        Self {
            w,
            h,
            x0: 0,
            y0: 0,
            x1: 0,
            y1: 0,
            stride: 0,
            depth: vec![0; w * h],
            bins: vec![0; w * h],
            table: vec![0; CLASSES * BINS],
            colour_w: 0,
        }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        self.depth.capacity() * 2 + self.bins.capacity() * 2 + self.table.capacity() * 2
    }

    /// The colour score table ([`super::colour::ColourModel::scores`]
    /// writes it).
    pub fn table_mut(&mut self) -> &mut [i16] {
        &mut self.table
    }

    /// Bins the colours of the box of the last [`Self::build`] from `rgb`
    /// (`w × h`, three channels) and weighs their scores by `weight` (Q8);
    /// without colour (`None`, another size) samples score depth only.
    pub fn build_colour(&mut self, rgb: Option<&Plane>, weight: i32) {
        self.colour_w = 0;
        let Some(rgb) = rgb else { return };
        if rgb.width() != self.w || rgb.height() != self.h || rgb.channels() != 3 {
            return;
        }
        let (Ok(x0), Ok(x1), Ok(y0), Ok(y1)) = (
            usize::try_from(self.x0),
            usize::try_from(self.x1),
            usize::try_from(self.y0),
            usize::try_from(self.y1),
        ) else {
            return;
        };
        let data = rgb.data();
        let bw = x1 - x0;
        for y in y0..y1 {
            let row = &mut self.bins[(y - y0) * bw..(y - y0 + 1) * bw];
            for (x, o) in (x0..x1).zip(row) {
                let i = 3 * (y * self.w + x);
                *o = u16::try_from(quant(data[i], data[i + 1], data[i + 2])).unwrap_or(0);
            }
        }
        self.colour_w = weight;
    }

    /// Computes the inside depth of `mask` (`w × h`, nonzero = person) over
    /// `bbox`. Pixels outside the box count as background.
    pub fn build(&mut self, mask: &[u8], bbox: BBox) {
        let x0 = usize::from(bbox.x0).min(self.w);
        let x1 = usize::from(bbox.x1).min(self.w).max(x0);
        let y0 = usize::from(bbox.y0).min(self.h);
        let y1 = usize::from(bbox.y1).min(self.h).max(y0);
        let bw = x1 - x0;
        let bh = y1 - y0;
        self.x0 = i32::try_from(x0).unwrap_or(0);
        self.y0 = i32::try_from(y0).unwrap_or(0);
        self.x1 = i32::try_from(x1).unwrap_or(0);
        self.y1 = i32::try_from(y1).unwrap_or(0);
        self.stride = bw;
        if bw == 0 || bh == 0 || mask.len() < self.w * self.h {
            self.x1 = self.x0;
            self.y1 = self.y0;
            return;
        }
        let d = &mut self.depth[..bw * bh];
        const BIG: u16 = u16::MAX / 2;
        for y in 0..bh {
            let row = &mask[(y0 + y) * self.w + x0..(y0 + y) * self.w + x1];
            for (o, &m) in d[y * bw..(y + 1) * bw].iter_mut().zip(row) {
                *o = if m != 0 { BIG } else { 0 };
            }
        }
        // Forward pass: pixels beyond the box are background (distance 0
        // there), so border pixels start at 3 or 4.
        for y in 0..bh {
            for x in 0..bw {
                let i = y * bw + x;
                if d[i] == 0 {
                    continue;
                }
                let up = if y > 0 { d[i - bw] } else { 0 };
                let left = if x > 0 { d[i - 1] } else { 0 };
                let ul = if x > 0 && y > 0 { d[i - bw - 1] } else { 0 };
                let ur = if x + 1 < bw && y > 0 {
                    d[i - bw + 1]
                } else {
                    0
                };
                let v = (up + 3).min(left + 3).min(ul + 4).min(ur + 4);
                d[i] = d[i].min(v);
            }
        }
        for y in (0..bh).rev() {
            for x in (0..bw).rev() {
                let i = y * bw + x;
                if d[i] == 0 {
                    continue;
                }
                let down = if y + 1 < bh { d[i + bw] } else { 0 };
                let right = if x + 1 < bw { d[i + 1] } else { 0 };
                let dr = if x + 1 < bw && y + 1 < bh {
                    d[i + bw + 1]
                } else {
                    0
                };
                let dl = if x > 0 && y + 1 < bh {
                    d[i + bw - 1]
                } else {
                    0
                };
                let v = (down + 3).min(right + 3).min(dr + 4).min(dl + 4);
                d[i] = d[i].min(v);
            }
        }
    }

    /// Index in the box's maps of the pixel nearest to `p` (Q4).
    #[inline]
    fn index(&self, p: Pt) -> Option<usize> {
        let x = (p.x + 8) >> 4;
        let y = (p.y + 8) >> 4;
        if x < self.x0 || x >= self.x1 || y < self.y0 || y >= self.y1 {
            return None;
        }
        usize::try_from((y - self.y0) * i32::try_from(self.stride).unwrap_or(0) + x - self.x0).ok()
    }

    /// Inside depth at the pixel nearest to `p` (Q4); 0 off the mask.
    #[inline]
    pub fn depth_at(&self, p: Pt) -> u16 {
        self.index(p).map_or(0, |i| self.depth[i])
    }

    /// Whether `p` (Q4) is on the mask.
    #[inline]
    pub fn inside(&self, p: Pt) -> bool {
        self.depth_at(p) > 0
    }

    /// Q8 score of one sample.
    #[inline]
    fn value(&self, p: Pt, spec: &SampleSpec, inv: i32) -> i32 {
        let Some(i) = self.index(p) else {
            return -spec.out;
        };
        let d = self.depth[i];
        if d == 0 {
            return -spec.out;
        }
        let colour = if self.colour_w != 0 {
            let t = usize::from(spec.class) * BINS + usize::from(self.bins[i]);
            self.colour_w * i32::from(self.table.get(t).copied().unwrap_or(0)) / 256
        } else {
            0
        };
        let cap = i32::from(spec.cap.max(1));
        let d = i32::from(d);
        if spec.taper && 2 * d > 5 * cap {
            // 256 at 5/2 cap down to 64 at 5 cap.
            let over = 2 * d - 5 * cap;
            return (256 - over * 192 / (5 * cap)).max(64) + colour;
        }
        ((d.min(cap) * inv + (1 << 15)) >> 16) + colour
    }

    /// Sum of the Q8 sample scores of the segment from `p` in direction `k`
    /// over `len` (Q4), sampled by `spec`.
    pub fn segment(&self, p: Pt, k: usize, len: i32, spec: &SampleSpec) -> i32 {
        let n = i32::try_from(spec.n.max(1)).unwrap_or(1);
        let cap = i32::from(spec.cap.max(1));
        let inv = (256 << 16) / cap;
        let (dx, dy) = DIR_Q12[k % DIR_Q12.len()];
        // Step and half-step in Q4 << 12.
        let sx = len * dx / n;
        let sy = len * dy / n;
        let mut ax = (p.x << 12) + sx / 2;
        let mut ay = (p.y << 12) + sy / 2;
        let mut sum = 0;
        for _ in 0..n {
            sum += self.value(Pt::new(ax >> 12, ay >> 12), spec, inv);
            ax += sx;
            ay += sy;
        }
        sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_of_a_bar() {
        let (w, h) = (20, 12);
        let mut mask = vec![0u8; w * h];
        for y in 3..9 {
            for x in 2..18 {
                mask[y * w + x] = 1;
            }
        }
        let mut e = Evidence::new(w, h);
        e.build(
            &mask,
            BBox {
                x0: 2,
                y0: 3,
                x1: 18,
                y1: 9,
            },
        );
        assert_eq!(e.depth_at(Pt::px(10, 3)), 3);
        assert_eq!(e.depth_at(Pt::px(10, 5)), 9);
        assert_eq!(e.depth_at(Pt::px(10, 1)), 0);
        assert_eq!(e.depth_at(Pt::px(-5, 100)), 0);
        let spec = SampleSpec {
            cap: 6,
            out: 256,
            n: 8,
            taper: false,
            class: 1,
        };
        // Along the bar's middle: every sample at least 2 px deep.
        let s = e.segment(Pt::px(4, 5), 8, 16 * 12, &spec);
        assert_eq!(s, 8 * 256);
        // Across, down from above: leaves the mask.
        let s2 = e.segment(Pt::px(10, 0), 0, 16 * 12, &spec);
        assert!(s2 < s / 2);
    }

    #[test]
    fn colour_scores_add_to_the_samples_on_the_mask_only() {
        let (w, h) = (20, 12);
        let mut mask = vec![0u8; w * h];
        let mut rgb = Plane::new(w, h, 3);
        for y in 3..9 {
            for x in 2..18 {
                mask[y * w + x] = 1;
                rgb.data_mut()[3 * (y * w + x)..3 * (y * w + x) + 3]
                    .copy_from_slice(&[200, 30, 30]);
            }
        }
        let mut e = Evidence::new(w, h);
        let bbox = BBox {
            x0: 2,
            y0: 3,
            x1: 18,
            y1: 9,
        };
        e.build(&mask, bbox);
        let red = quant(200, 30, 30);
        e.table_mut()[3 * BINS + red] = 128;
        e.table_mut()[BINS + red] = -128;
        let spec = |class| SampleSpec {
            cap: 6,
            out: 256,
            n: 8,
            taper: false,
            class,
        };
        // No colour yet: depth alone.
        assert_eq!(e.segment(Pt::px(4, 5), 8, 16 * 12, &spec(3)), 8 * 256);
        e.build_colour(Some(&rgb), 64);
        // 64 / 256 of ±128 per sample.
        assert_eq!(
            e.segment(Pt::px(4, 5), 8, 16 * 12, &spec(3)),
            8 * (256 + 32)
        );
        assert_eq!(
            e.segment(Pt::px(4, 5), 8, 16 * 12, &spec(1)),
            8 * (256 - 32)
        );
        // Off the mask a sample is off the mask, whatever its colour.
        assert_eq!(e.segment(Pt::px(4, 0), 8, 16 * 12, &spec(3)), -8 * 256);
        // A frame of another size has no colour.
        e.build_colour(Some(&Plane::new(4, 4, 3)), 64);
        assert_eq!(e.segment(Pt::px(4, 5), 8, 16 * 12, &spec(3)), 8 * 256);
    }

    #[test]
    fn empty_box_is_all_outside() {
        let mut e = Evidence::new(8, 8);
        e.build(
            &[0; 64],
            BBox {
                x0: 5,
                y0: 5,
                x1: 5,
                y1: 5,
            },
        );
        assert_eq!(e.depth_at(Pt::px(5, 5)), 0);
        e.build(
            &[],
            BBox {
                x0: 0,
                y0: 0,
                x1: 8,
                y1: 8,
            },
        );
        assert_eq!(e.depth_at(Pt::px(1, 1)), 0);
    }
}
