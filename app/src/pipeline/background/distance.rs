//! The foreground term of §2.2.2: a chamfer 3-4 distance transform of the
//! mask followed by a separable binomial blur (the paper's "Gaussian filtered
//! distance transform of the object foreground map").
//!
//! Distances are in chamfer units: 3 per axial step, 4 per diagonal step, so
//! `d / 3` approximates the Euclidean distance in pixels (error ≤ 8 %).

/// The value of every pixel of `g` when the mask is empty: "infinitely far".
pub const G_EMPTY: u16 = u16::MAX;

/// Chamfer 3-4 distance to the nearest non-zero pixel of `mask` (`w × h`,
/// row-major), written to `dist`; 0 on the mask, [`G_EMPTY`] everywhere if
/// the mask is empty. Two raster passes (forward, backward), saturating.
pub fn chamfer34(mask: &[u8], w: usize, h: usize, dist: &mut [u16]) {
    let n = w * h;
    debug_assert!(mask.len() >= n && dist.len() >= n);
    let mut any = false;
    for (d, &m) in dist[..n].iter_mut().zip(&mask[..n]) {
        *d = if m != 0 {
            any = true;
            0
        } else {
            G_EMPTY
        };
    }
    if !any || n == 0 {
        return;
    }
    chamfer_passes(dist, w, h);
}

/// The two raster passes of [`chamfer34`] over `dist` (`w × h`, not
/// empty), which holds 0 on the mask and [`G_EMPTY`] elsewhere.
fn chamfer_passes(dist: &mut [u16], w: usize, h: usize) {
    // Forward: neighbours above and to the left.
    for x in 1..w {
        dist[x] = dist[x].min(dist[x - 1].saturating_add(3));
    }
    for y in 1..h {
        let (above, rest) = dist.split_at_mut(y * w);
        let up = &above[(y - 1) * w..];
        let cur = &mut rest[..w];
        let mut v = cur[0].min(up[0].saturating_add(3));
        if w > 1 {
            v = v.min(up[1].saturating_add(4));
        }
        cur[0] = v;
        for x in 1..w {
            let mut v = cur[x]
                .min(cur[x - 1].saturating_add(3))
                .min(up[x].saturating_add(3))
                .min(up[x - 1].saturating_add(4));
            if x + 1 < w {
                v = v.min(up[x + 1].saturating_add(4));
            }
            cur[x] = v;
        }
    }
    // Backward: neighbours below and to the right.
    let last = (h - 1) * w;
    for x in (0..w - 1).rev() {
        dist[last + x] = dist[last + x].min(dist[last + x + 1].saturating_add(3));
    }
    for y in (0..h - 1).rev() {
        let (head, below) = dist.split_at_mut((y + 1) * w);
        let dn = &below[..w];
        let cur = &mut head[y * w..];
        let mut v = cur[w - 1].min(dn[w - 1].saturating_add(3));
        if w > 1 {
            v = v.min(dn[w - 2].saturating_add(4));
        }
        cur[w - 1] = v;
        for x in (0..w - 1).rev() {
            let mut v = cur[x]
                .min(cur[x + 1].saturating_add(3))
                .min(dn[x].saturating_add(3))
                .min(dn[x + 1].saturating_add(4));
            if x > 0 {
                v = v.min(dn[x - 1].saturating_add(4));
            }
            cur[x] = v;
        }
    }
}

/// One pass of the binomial kernel `[1 4 6 4 1] / 16` along a line of `len`
/// samples `stride` apart starting at `src[0]`, borders replicated, rounded
/// half up. Variance 1 px² per pass, so `k` passes approximate a Gaussian
/// of σ = √k px.
#[inline]
fn binomial_line(src: &[u16], dst: &mut [u16], len: usize, stride: usize) {
    if len == 0 {
        return;
    }
    let at = |i: isize| -> u32 {
        let last = isize::try_from(len).unwrap_or(isize::MAX) - 1;
        let c = usize::try_from(i.clamp(0, last)).unwrap_or(0);
        u32::from(src[c * stride])
    };
    for i in 0..len {
        let k = isize::try_from(i).unwrap_or(isize::MAX);
        let s = at(k - 2) + 4 * at(k - 1) + 6 * at(k) + 4 * at(k + 1) + at(k + 2);
        dst[i * stride] = u16::try_from((s + 8) >> 4).unwrap_or(u16::MAX);
    }
}

/// `passes` separable passes of `[1 4 6 4 1] / 16` over the `w × h` plane
/// `img`, in place, with `tmp` (at least `w * h`) as scratch; borders
/// replicated. Each sweep (horizontal, then vertical) equals
/// `binomial_line` along its lines, within 0.5 LSB of the exact filter of
/// its input (see the proptest against an `f64` reference).
pub fn binomial_blur(img: &mut [u16], tmp: &mut [u16], w: usize, h: usize, passes: u32) {
    let n = w * h;
    if n == 0 {
        return;
    }
    for _ in 0..passes {
        for y in 0..h {
            let r = y * w;
            let (src, dst) = (&img[r..r + w], &mut tmp[r..r + w]);
            if w < 5 {
                binomial_line(src, dst, w, 1);
                continue;
            }
            for x in 2..w - 2 {
                let s = u32::from(src[x - 2])
                    + 4 * u32::from(src[x - 1])
                    + 6 * u32::from(src[x])
                    + 4 * u32::from(src[x + 1])
                    + u32::from(src[x + 2]);
                dst[x] = u16::try_from((s + 8) >> 4).unwrap_or(u16::MAX);
            }
            for x in [0, 1, w - 2, w - 1] {
                dst[x] = tap5(src, w, x);
            }
        }
        for y in 0..h {
            let row = |d: isize| {
                let yy = isize::try_from(y).unwrap_or(0) + d;
                let last = isize::try_from(h).unwrap_or(1) - 1;
                usize::try_from(yy.clamp(0, last)).unwrap_or(0) * w
            };
            let (a, b, c, d, e) = (row(-2), row(-1), row(0), row(1), row(2));
            let dst = &mut img[c..c + w];
            for x in 0..w {
                let s = u32::from(tmp[a + x])
                    + 4 * u32::from(tmp[b + x])
                    + 6 * u32::from(tmp[c + x])
                    + 4 * u32::from(tmp[d + x])
                    + u32::from(tmp[e + x]);
                dst[x] = u16::try_from((s + 8) >> 4).unwrap_or(u16::MAX);
            }
        }
    }
}

/// The `[1 4 6 4 1] / 16` tap at `x` of a line of `len`, borders replicated.
fn tap5(src: &[u16], len: usize, x: usize) -> u16 {
    let at = |d: isize| {
        let i = isize::try_from(x).unwrap_or(0) + d;
        let last = isize::try_from(len).unwrap_or(1) - 1;
        u32::from(src[usize::try_from(i.clamp(0, last)).unwrap_or(0)])
    };
    let s = at(-2) + 4 * at(-1) + 6 * at(0) + 4 * at(1) + at(2);
    u16::try_from((s + 8) >> 4).unwrap_or(u16::MAX)
}

/// Bilinear ×2 enlargement along one axis of `n` half pixels: full pixel
/// `x` sits at half coordinate `x/2 − 1/4`, so it takes 3/4 of its own half
/// pixel (the first index) and 1/4 of the neighbour on its side (the
/// second), borders replicated.
fn half_side(x: usize, n: usize) -> (usize, usize) {
    let k = x / 2;
    let other = if x.is_multiple_of(2) {
        k.saturating_sub(1)
    } else {
        (k + 1).min(n - 1)
    };
    (k, other)
}

/// `g` from a full-resolution mask, computed at half resolution: the mask
/// is reduced by 2×2 OR into `hmask` (`ceil(w/2) · ceil(h/2)`), its chamfer
/// distance (doubled, so still 3 per *full* pixel) blurred by `half_passes`
/// passes there (σ = 2·√half_passes full pixels), and bilinearly enlarged
/// into `g` (`w · h`). `hdist` and `htmp` are half-size scratch. A quarter
/// of the work of the full-resolution transform; within one pixel of it at
/// the mask edge.
#[allow(clippy::too_many_arguments)]
pub fn g_half(
    mask: &[u8],
    w: usize,
    h: usize,
    half_passes: u32,
    hmask: &mut [u8],
    hdist: &mut [u16],
    htmp: &mut [u16],
    g: &mut [u16],
) {
    let (hw, hh) = (w.div_ceil(2), h.div_ceil(2));
    if hw == 0 || hh == 0 {
        return;
    }
    hmask[..hw * hh].fill(0);
    for y in 0..h {
        let hrow = (y / 2) * hw;
        for (x, &m) in mask[y * w..(y + 1) * w].iter().enumerate() {
            hmask[hrow + x / 2] |= m;
        }
    }
    g_from_half(hmask, w, h, half_passes, hdist, htmp, g);
}

/// The second half of [`g_half`], from a mask already at half resolution
/// (`hmask`, `ceil(w/2) · ceil(h/2)`, non-zero on the person): chamfer
/// distance, blur, enlargement into `g` (`w · h`). The recorder keeps only
/// the packed half-resolution mask per frame and rebuilds `g` with this.
pub fn g_from_half(
    hmask: &[u8],
    w: usize,
    h: usize,
    half_passes: u32,
    hdist: &mut [u16],
    htmp: &mut [u16],
    g: &mut [u16],
) {
    let (hw, hh) = (w.div_ceil(2), h.div_ceil(2));
    if hw == 0 || hh == 0 {
        return;
    }
    chamfer34(&hmask[..hw * hh], hw, hh, &mut hdist[..hw * hh]);
    if hdist[0] == G_EMPTY && hdist.iter().take(hw * hh).all(|&d| d == G_EMPTY) {
        g[..w * h].fill(G_EMPTY);
        return;
    }
    for d in &mut hdist[..hw * hh] {
        *d = d.saturating_mul(2);
    }
    binomial_blur(&mut hdist[..hw * hh], htmp, hw, hh, half_passes);
    for y in 0..h {
        let (ya, yb) = half_side(y, hh);
        let (ra, rb) = (
            &hdist[ya * hw..(ya + 1) * hw],
            &hdist[yb * hw..(yb + 1) * hw],
        );
        for x in 0..w {
            let (xa, xb) = half_side(x, hw);
            let v = 9 * u32::from(ra[xa])
                + 3 * u32::from(ra[xb])
                + 3 * u32::from(rb[xa])
                + u32::from(rb[xb]);
            g[y * w + x] = u16::try_from((v + 8) >> 4).unwrap_or(u16::MAX);
        }
    }
}

/// A rectangle of working pixels, `x0..x1` × `y0..y1` (half-open).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Roi {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// One past the last column.
    pub x1: usize,
    /// One past the last row.
    pub y1: usize,
}

/// [`g_from_half`] where only the pixels of `g` inside `roi` are needed:
/// they come out bit-identical to [`g_from_half`]'s, the rest of `g` is
/// left unspecified. The work is done on the half-resolution box that
/// holds the mask and `roi`, widened by the blur's reach: the chamfer
/// transform is exact there (a shortest 3-4 path between two pixels stays
/// in their bounding rectangle, and the box holds every mask pixel), and a
/// pixel more than `2 · half_passes + 2` half pixels inside a box edge that
/// is not a frame edge never sees that edge through the blur or the ×2
/// enlargement. `hdist` and `htmp` are half-size scratch, as there.
#[allow(clippy::too_many_arguments)]
pub fn g_from_half_within(
    hmask: &[u8],
    w: usize,
    h: usize,
    half_passes: u32,
    roi: Roi,
    hdist: &mut [u16],
    htmp: &mut [u16],
    g: &mut [u16],
) {
    let (hw, hh) = (w.div_ceil(2), h.div_ceil(2));
    let (x1, y1) = (roi.x1.min(w), roi.y1.min(h));
    if hw == 0 || hh == 0 || roi.x0 >= x1 || roi.y0 >= y1 {
        return;
    }
    // The box: the mask's bounding box and the roi's half pixels, widened.
    let (mut bx0, mut by0, mut bx1, mut by1) =
        (roi.x0 / 2, roi.y0 / 2, x1.div_ceil(2), y1.div_ceil(2));
    let mut any = false;
    for (y, row) in hmask[..hw * hh].chunks_exact(hw).enumerate() {
        let Some(first) = row.iter().position(|&m| m != 0) else {
            continue;
        };
        let last = row.iter().rposition(|&m| m != 0).unwrap_or(first);
        any = true;
        bx0 = bx0.min(first);
        bx1 = bx1.max(last + 1);
        by0 = by0.min(y);
        by1 = by1.max(y + 1);
    }
    if !any {
        g[..w * h].fill(G_EMPTY);
        return;
    }
    let reach = 2 * usize::try_from(half_passes).unwrap_or(usize::MAX / 4) + 2;
    let (bx0, by0) = (bx0.saturating_sub(reach), by0.saturating_sub(reach));
    let (bx1, by1) = ((bx1 + reach).min(hw), (by1 + reach).min(hh));
    let (bw, bh) = (bx1 - bx0, by1 - by0);
    // The box, compact in `hdist`: 0 on the mask, far elsewhere.
    for (yy, y) in (by0..by1).enumerate() {
        let (src, dst) = (
            &hmask[y * hw + bx0..y * hw + bx1],
            &mut hdist[yy * bw..(yy + 1) * bw],
        );
        for (d, &m) in dst.iter_mut().zip(src) {
            *d = if m != 0 { 0 } else { G_EMPTY };
        }
    }
    chamfer_passes(&mut hdist[..bw * bh], bw, bh);
    for d in &mut hdist[..bw * bh] {
        *d = d.saturating_mul(2);
    }
    binomial_blur(&mut hdist[..bw * bh], htmp, bw, bh, half_passes);
    // The ×2 enlargement of [`g_from_half`], in frame half coordinates.
    let at = |hx: usize, hy: usize| u32::from(hdist[(hy - by0) * bw + (hx - bx0)]);
    for y in roi.y0..y1 {
        let (ya, yb) = half_side(y, hh);
        for x in roi.x0..x1 {
            let (xa, xb) = half_side(x, hw);
            let v = 9 * at(xa, ya) + 3 * at(xb, ya) + 3 * at(xa, yb) + at(xb, yb);
            g[y * w + x] = u16::try_from((v + 8) >> 4).unwrap_or(u16::MAX);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chamfer_on_a_7x7_literal() {
        #[rustfmt::skip]
        let mask = [
            0, 0, 0, 0, 0, 0, 0,
            0, 0, 0, 0, 0, 0, 0,
            0, 0, 0, 0, 0, 0, 0,
            0, 0, 0, 1, 0, 0, 0,
            0, 0, 0, 0, 0, 0, 0,
            0, 0, 0, 0, 0, 0, 0,
            0, 0, 0, 0, 0, 0, 0,
        ];
        #[rustfmt::skip]
        let want: [u16; 49] = [
            12, 11, 10,  9, 10, 11, 12,
            11,  8,  7,  6,  7,  8, 11,
            10,  7,  4,  3,  4,  7, 10,
             9,  6,  3,  0,  3,  6,  9,
            10,  7,  4,  3,  4,  7, 10,
            11,  8,  7,  6,  7,  8, 11,
            12, 11, 10,  9, 10, 11, 12,
        ];
        let mut d = [0u16; 49];
        chamfer34(&mask, 7, 7, &mut d);
        assert_eq!(d, want);
    }

    #[test]
    fn chamfer_is_zero_inside_and_empty_is_far() {
        #[rustfmt::skip]
        let mask = [
            1, 1, 0, 0,
            1, 1, 0, 0,
            0, 0, 0, 0,
        ];
        let mut d = [9u16; 12];
        chamfer34(&mask, 4, 3, &mut d);
        assert_eq!(d, [0, 0, 3, 6, 0, 0, 3, 6, 3, 3, 4, 7]);
        chamfer34(&[0; 12], 4, 3, &mut d);
        assert!(d.iter().all(|&v| v == G_EMPTY));
    }

    #[test]
    fn blur_keeps_constants_and_spreads_an_impulse() {
        let mut img = vec![100u16; 20];
        let mut tmp = vec![0u16; 20];
        binomial_blur(&mut img, &mut tmp, 5, 4, 3);
        assert!(img.iter().all(|&v| v == 100));
        let mut img = vec![0u16; 49];
        img[24] = 256;
        binomial_blur(&mut img, &mut tmp_for(49), 7, 7, 1);
        // Outer product of [1 4 6 4 1]/16 scaled by 256: centre 36·256/256.
        assert_eq!(img[24], 36);
        assert_eq!(img[23], 24);
        assert_eq!(img[22], 6);
        assert_eq!(img[16], 16);
    }

    #[test]
    fn half_resolution_g_is_zero_inside_and_close_to_the_full_one() {
        let (w, h) = (16, 12);
        let mut mask = vec![0u8; w * h];
        for y in 4..8 {
            for x in 6..10 {
                mask[y * w + x] = 1;
            }
        }
        let mut full = vec![0u16; w * h];
        chamfer34(&mask, w, h, &mut full);
        let (mut hm, mut hd, mut ht) = (vec![0u8; 48], vec![0u16; 48], vec![0u16; 48]);
        let mut g = vec![0u16; w * h];
        g_half(&mask, w, h, 0, &mut hm, &mut hd, &mut ht, &mut g);
        assert_eq!(g[5 * w + 7], 0);
        for (a, b) in g.iter().zip(&full) {
            assert!(a.abs_diff(*b) <= 6, "{a} vs {b}");
        }
        let mut g2 = vec![0u16; w * h];
        g_half(&[0; 192], w, h, 1, &mut hm, &mut hd, &mut ht, &mut g2);
        assert!(g2.iter().all(|&v| v == G_EMPTY));
    }

    fn tmp_for(n: usize) -> Vec<u16> {
        vec![0; n]
    }

    #[allow(
        clippy::float_arithmetic,
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss
    )]
    mod reference {
        use super::super::binomial_line;
        use proptest::prelude::*;

        fn line_f64(src: &[u16]) -> Vec<f64> {
            let n = src.len() as isize;
            let at = |i: isize| f64::from(src[i.clamp(0, n - 1) as usize]);
            (0..n)
                .map(|i| {
                    (at(i - 2) + 4.0 * at(i - 1) + 6.0 * at(i) + 4.0 * at(i + 1) + at(i + 2)) / 16.0
                })
                .collect()
        }

        proptest! {
            #[test]
            fn binomial_line_within_one_lsb_of_f64(src in proptest::collection::vec(any::<u16>(), 1..64)) {
                let mut dst = vec![0u16; src.len()];
                binomial_line(&src, &mut dst, src.len(), 1);
                for (got, want) in dst.iter().zip(line_f64(&src)) {
                    prop_assert!((f64::from(*got) - want).abs() <= 1.0, "{got} vs {want}");
                }
            }

            #[test]
            fn blur_2d_within_one_lsb_per_sweep_of_f64(
                w in 1usize..12, h in 1usize..12, seed in any::<u64>()
            ) {
                let mut v = seed | 1;
                let img: Vec<u16> = (0..w * h).map(|_| {
                    v ^= v << 13; v ^= v >> 7; v ^= v << 17;
                    (v % 4000) as u16
                }).collect();
                // Exact separable filter in f64.
                let mut rows = vec![0f64; w * h];
                for y in 0..h {
                    let r: Vec<u16> = img[y * w..(y + 1) * w].to_vec();
                    for (x, v) in line_f64(&r).into_iter().enumerate() { rows[y * w + x] = v; }
                }
                let mut want = vec![0f64; w * h];
                for x in 0..w {
                    let n = h as isize;
                    let at = |i: isize| rows[(i.clamp(0, n - 1) as usize) * w + x];
                    for y in 0..h as isize {
                        want[y as usize * w + x] = (at(y - 2) + 4.0 * at(y - 1) + 6.0 * at(y)
                            + 4.0 * at(y + 1) + at(y + 2)) / 16.0;
                    }
                }
                let mut got = img.clone();
                let mut tmp = vec![0u16; w * h];
                super::super::binomial_blur(&mut got, &mut tmp, w, h, 1);
                for (g, e) in got.iter().zip(&want) {
                    prop_assert!((f64::from(*g) - e).abs() <= 1.0, "{g} vs {e}");
                }
            }

            #[test]
            fn strided_line_matches_contiguous(src in proptest::collection::vec(0u16..5000, 1..40)) {
                let n = src.len();
                let mut wide = vec![0u16; 3 * n];
                for (i, v) in src.iter().enumerate() {
                    wide[3 * i] = *v;
                }
                let mut out = vec![0u16; 3 * n];
                binomial_line(&wide, &mut out, n, 3);
                let want = line_f64(&src);
                for i in 0..n {
                    prop_assert!((f64::from(out[3 * i]) - want[i]).abs() <= 1.0);
                }
            }
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(64))]

            #[test]
            fn within_matches_the_whole_plane_inside_the_roi(
                w in 4usize..48,
                h in 4usize..40,
                passes in 0u32..4,
                blobs in proptest::collection::vec((0usize..48, 0usize..40, 1usize..6), 0..4),
                r in (0usize..48, 0usize..40, 1usize..20, 1usize..20),
            ) {
                let (hw, hh) = (w.div_ceil(2), h.div_ceil(2));
                let mut hmask = vec![0u8; hw * hh];
                for &(bx, by, s) in &blobs {
                    for y in by.min(hh - 1)..(by + s).min(hh) {
                        for x in bx.min(hw - 1)..(bx + s).min(hw) {
                            hmask[y * hw + x] = 1;
                        }
                    }
                }
                let mut hdist = vec![0u16; hw * hh];
                let mut htmp = vec![0u16; hw * hh];
                let mut whole = vec![0u16; w * h];
                super::super::g_from_half(&hmask, w, h, passes, &mut hdist, &mut htmp, &mut whole);
                let roi = super::super::Roi { x0: r.0.min(w - 1), y0: r.1.min(h - 1), x1: r.0 + r.2, y1: r.1 + r.3 };
                let mut part = vec![7u16; w * h];
                super::super::g_from_half_within(&hmask, w, h, passes, roi, &mut hdist, &mut htmp, &mut part);
                for y in roi.y0..roi.y1.min(h) {
                    for x in roi.x0..roi.x1.min(w) {
                        prop_assert_eq!(part[y * w + x], whole[y * w + x], "({}, {})", x, y);
                    }
                }
            }
        }
    }
}
