//! Dense coarse optical flow between consecutive working frames (the
//! "dense coarse optical flow" step of the data flow). Streamlines over this
//! field segment the clip into sub-actions (§2.1), and its short-term
//! predictions bridge wrong part detections in the error-correction trellis
//! (§2.2.2, Fig. 4).
//!
//! Meaning: pixel `p` of the earlier frame is at `p + (u, v)` in the later
//! one. The result is a [`FlowField`]: one [`Flow`] (two `i16`, Q10.6) per
//! node of a grid `patch_stride << finest_level` working pixels apart (4 px
//! by default: 80×60 nodes, 19 200 bytes at 320×240; 8 px at 160×120 is the
//! 1.2 KiB of DESIGN's per-frame budget), sampled bilinearly anywhere with
//! [`FlowField::sample`] or per pixel with [`FlowField::write_dense`].
//!
//! # Method
//!
//! A DIS-style (Kroeger et al., ECCV 2016; OpenCV `DISOpticalFlow`)
//! coarse-to-fine patch search in integer arithmetic:
//!
//! 1. Both frames go into a pyramid of 2×2 box reductions (`levels` levels,
//!    none smaller than two patches). The earlier frame gets
//!    central-difference gradients on every level used; the later frame is
//!    padded by replicating its border so patches may follow motion out of
//!    the frame.
//! 2. On each level, from the coarsest down to `finest_level`,
//!    [`PATCH`]×[`PATCH`] patches sit on a grid `patch_stride` px apart.
//!    Each starts from the bilinearly upsampled field of the coarser level
//!    and runs inverse-compositional Gauss–Newton steps: the 2×2 Hessian
//!    comes from the earlier frame's gradients (accumulated during the first
//!    step), and every step only warps the later frame bilinearly — one shift
//!    per patch, so the weights are constants and the 8-wide rows run in
//!    16-bit SIMD lanes (SSE2 / NEON by autovectorisation, no `unsafe`).
//!    A Tikhonov term `regularization` × area keeps the solve defined on
//!    flat patches (no division by zero: a blank frame gives zero flow), and
//!    an edge only moves along its normal.
//! 3. Densification is a variational step on the grid instead of DIS'
//!    per-pixel blend plus variational refinement: red-black Gauss–Seidel
//!    sweeps on `Σ (u - d)ᵀ H (u - d) + α Σ |u_i - u_j|²` with each patch's
//!    own vector `d` and structure tensor `H` as the data term. Textured
//!    patches keep their vector, edges their normal component, and
//!    textureless regions (the sky and the dark coat of `camera.png`) become
//!    the harmonic interpolation of their surroundings, which reproduces
//!    translations and affine motion exactly. Patches too flat to measure or
//!    pushed out of the frame get no data weight.
//!
//! Why this and not pyramidal Lucas–Kanade per point: the patches *are* LK
//! windows on a grid, but a dense field needs what DIS adds — every patch
//! initialised from the whole coarser field (large and affine motion) and
//! textureless regions filled from their surroundings. Point-wise LK drifts
//! there (OpenCV's random-point LK: 0.15 px on translate_small, 0.37 on
//! affine, over tracked points only). Compared with OpenCV's DIS-FAST, which
//! solves at 1/4 resolution and densifies per pixel, this solves at full
//! working resolution on a 4-px grid and smooths on the grid, which is both
//! more accurate and faster:
//!
//! | pair (320×240)  | this (EPE px) | DIS-FAST | DIS-MEDIUM | gate |
//! |-----------------|---------------|----------|------------|------|
//! | translate_small | 0.065         | 0.251    | 0.067      | ≤ 0.26 |
//! | translate_large | 0.075         | 0.102    | 0.069      | ≤ 0.11 |
//! | affine          | 0.191         | 0.382    | 0.158      | ≤ 0.39 |
//! | layer fg / bg   | 0.076 / 0.033 | 0.302 / 0.107 | 0.035 / 0.016 | ≤ 0.31 / 0.11 |
//!
//! Mean end-point error over valid pixels of the dense field
//! (`simulator/tests/flow_accuracy.rs`; OpenCV 5.1 figures from
//! `/work/shared/peers/flow_bench.txt`). Time per pair, one core, same
//! machine and run (`bench/flow_vs_opencv.sh 300 7`, medians of per-round
//! medians, grid plus dense field, 2-vCPU shared VM): 2.56 ms against
//! DIS-FAST 2.76 ms (0.93×) and DIS-ULTRAFAST 1.37 ms at load average 6.8,
//! faster than DIS-FAST in each of the 7 rounds; 1.56 against 2.21 / 1.02 ms
//! (0.71×) in a quieter run. The grid alone takes about 0.35 ms less; the
//! dense field is for files and tests, the pipeline samples the grid.
//!
//! # Fixed point
//!
//! Warp offsets are Q.8 level pixels, bilinear weights Q.7, warped samples
//! Q.6 grey levels in `i16` lanes, stored vectors [`Flow`] (Q10.6); the
//! formats live in [`super::fx`]. All kernel sums fit `i32` for [`PATCH`] = 8
//! and 8-bit input (bounds at each sum); the 2×2 solves use `i64` with one
//! reciprocal per patch ([`Recip`]). Every buffer is allocated by
//! [`FlowEstimator::new`]; [`FlowEstimator::estimate_mut`] allocates nothing.

use super::fx::{
    div_round_i64, sat_i32, Flow, Px, Recip, Weight, LERP_FRAC_BITS, SAMPLE_FRAC_BITS,
    WARP_FRAC_BITS, WARP_ONE, WEIGHT_FRAC_BITS,
};
use super::image::GrayView;

/// Side of the square patches in pixels of their pyramid level.
pub const PATCH: usize = 8;
/// Fractional bits of the smoothing's precomputed update matrices.
const SMOOTH_FRAC_BITS: u32 = 24;
/// From the solve's units (2× slope gradients, Q.6 samples: 1/32 px) to Q.8.
const STEP_SCALE: i64 = 1 << (WARP_FRAC_BITS + 1 - SAMPLE_FRAC_BITS);
/// How far (level px) a patch may reach past the frame's edge before its
/// vector gets no weight in the smoothing.
const OUTSIDE_TOLERANCE: usize = PATCH / 4;
/// Replicated border around every level of the later frame, in level pixels.
const PAD: usize = 2 * PATCH;
const AREA: usize = PATCH * PATCH;
/// Largest Gauss–Newton step per iteration, in level pixels (2.0 px): keeps a
/// step on a nearly singular Hessian from throwing the patch away.
const MAX_STEP: i32 = 2 * WARP_ONE;
/// The structure tensors are stored over `2^TENSOR_SHIFT` (16) so that the
/// smoothing's 2×2 solve stays inside `i64`.
const TENSOR_SHIFT: u32 = 4;

/// Tuning of [`FlowEstimator`]. Sizes are in pixels of the pyramid level
/// they apply to. The defaults were chosen on the shared test pairs (module
/// docs) for speed at an accuracy well inside the gates: more work on the
/// output level (`finest_iterations: 4`, `finest_smoothing_passes: 4`,
/// `finest_smoothness: 4096`, `smoothing_passes: 4`) gives 0.043 / 0.058 /
/// 0.174 px on the three camera pairs (but 0.134 / 0.051 on layer, whose
/// motion boundary prefers less smoothing) for about 35% more time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FlowParams {
    /// Pyramid levels including the working resolution (level 0). Fewer are
    /// used when a level would be smaller than a patch plus one pixel.
    pub levels: usize,
    /// The level whose grid is the output: 0 = working resolution. The grid
    /// spacing at working resolution is `patch_stride << finest_level`.
    pub finest_level: usize,
    /// Distance between patch centres, level pixels (≥ 1).
    pub patch_stride: usize,
    /// Most Gauss–Newton steps per patch on the levels above the output one.
    pub iterations: usize,
    /// Most Gauss–Newton steps per patch on the output level, which starts
    /// from a good initialisation and has the most patches.
    pub finest_iterations: usize,
    /// Patches whose mean squared central difference (`trace H / area`) is
    /// below this are not searched: they keep their initial vector and get
    /// no weight in the smoothing (saves time in flat regions).
    pub min_texture: u32,
    /// A patch stops early once a step is at most this long (Q.8 px, |du|+|dv|).
    pub stop_step: i32,
    /// Tikhonov weight added to the Hessian diagonal, per patch pixel, in
    /// squared central-difference units (grey levels² · 4).
    pub regularization: u32,
    /// Weight α of the smoothness term between neighbouring nodes, in
    /// structure-tensor units (sum over a patch of squared central
    /// differences, over 16).
    pub smoothness: u32,
    /// The smoothness weight on the output level, which starts from the
    /// already smoothed coarser field and can trust its data more.
    pub finest_smoothness: u32,
    /// Smoothing passes (two red-black sweeps each) per level above the
    /// output one.
    pub smoothing_passes: usize,
    /// Smoothing passes on the output level.
    pub finest_smoothing_passes: usize,
    /// Extra sweeps on the coarsest level, where textureless regions are
    /// filled from their surroundings.
    pub coarse_smoothing_passes: usize,
}

impl Default for FlowParams {
    fn default() -> Self {
        Self {
            levels: 4,
            finest_level: 0,
            patch_stride: 4,
            iterations: 4,
            finest_iterations: 2,
            min_texture: 4,
            stop_step: 8,
            regularization: 16,
            smoothness: 4096,
            finest_smoothness: 1024,
            smoothing_passes: 3,
            finest_smoothing_passes: 1,
            coarse_smoothing_passes: 20,
        }
    }
}

/// What [`FlowEstimator::estimate_mut`] and [`FlowField::write_dense`]
/// refuse: inputs that do not have the planned shape (a caller's error,
/// reported instead of panicking).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FlowError {
    /// A frame is not `width × height` (or its buffer is too short).
    #[error("frame is {got_width}x{got_height} ({got_len} bytes), the estimator is for {width}x{height}")]
    FrameSize {
        /// Planned width.
        width: usize,
        /// Planned height.
        height: usize,
        /// The frame's width.
        got_width: usize,
        /// The frame's height.
        got_height: usize,
        /// The frame's buffer length.
        got_len: usize,
    },
    /// The output field's grid is not the estimator's (use
    /// [`FlowEstimator::new_field`]), or a dense buffer has the wrong length.
    #[error("flow field shape does not match: expected {expected}, got {got}")]
    FieldShape {
        /// Expected cells (grid nodes or pixels).
        expected: usize,
        /// Provided cells.
        got: usize,
    },
}

/// A flow grid: one [`Flow`] per node, node `(i, j)` centred at working pixel
/// `(i * spacing + (spacing - 1) / 2, j * spacing + (spacing - 1) / 2)`,
/// i.e. at the centre of the `spacing × spacing` cell it stands for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FlowField {
    cols: usize,
    rows: usize,
    spacing: usize,
    data: Vec<Flow>,
}

impl FlowField {
    /// A zero field of `cols × rows` nodes `spacing` working pixels apart
    /// (all ≥ 1).
    pub fn new(cols: usize, rows: usize, spacing: usize) -> Self {
        let (cols, rows, spacing) = (cols.max(1), rows.max(1), spacing.max(1));
        Self {
            cols,
            rows,
            spacing,
            data: vec![Flow::ZERO; cols * rows],
        }
    }

    /// Nodes per row.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Node rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Working pixels between nodes.
    pub fn spacing(&self) -> usize {
        self.spacing
    }

    /// The vectors, row-major.
    pub fn vectors(&self) -> &[Flow] {
        &self.data
    }

    /// The vectors, row-major, mutable.
    pub fn vectors_mut(&mut self) -> &mut [Flow] {
        &mut self.data
    }

    /// The vector of node `(i, j)`; `i < cols`, `j < rows`.
    pub fn at(&self, i: usize, j: usize) -> Flow {
        self.data[j * self.cols + i]
    }

    /// Working-pixel position of node `(i, j)`'s centre.
    pub fn node_position(&self, i: usize, j: usize) -> (Px, Px) {
        let s = i64::try_from(self.spacing).unwrap_or(i64::MAX);
        let c = |k: usize| {
            let k = i64::try_from(k).unwrap_or(i64::MAX);
            Px::from_ratio(2 * k * s + s - 1, 2)
        };
        (c(i), c(j))
    }

    /// Grid coordinate (Q16) of working coordinate `p` (Q16) along an axis
    /// with `n` nodes, clamped to `[0, n - 1]`, split into node and weight.
    #[inline]
    fn axis(&self, p: Px, n: usize) -> (usize, usize, Weight) {
        let s = i64::try_from(self.spacing).unwrap_or(1);
        // g = (p - (s - 1) / 2) / s, in Q16.
        let g = div_round_i64(2 * i64::from(p.to_bits()) - ((s - 1) << 16), 2 * s);
        let last = i64::try_from(n - 1).unwrap_or(0);
        let g = g.clamp(0, last << 16);
        let i0 = usize::try_from(g >> 16).unwrap_or(0);
        let w = Weight::from_bits(u32::try_from(g & 0xFFFF).unwrap_or(0));
        (i0, (i0 + 1).min(n - 1), w)
    }

    /// The field at working position `(x, y)`: bilinear between the four
    /// surrounding nodes (exact on nodes, linear in between, clamped to the
    /// outer nodes beyond them), rounded to the nearest 1/64 px.
    pub fn sample(&self, x: Px, y: Px) -> Flow {
        let (i0, i1, wx) = self.axis(x, self.cols);
        let (j0, j1, wy) = self.axis(y, self.rows);
        Flow::bilerp(
            self.at(i0, j0),
            self.at(i1, j0),
            self.at(i0, j1),
            self.at(i1, j1),
            wx,
            wy,
        )
    }

    /// Writes the per-pixel field of a `width × height` frame into `out`
    /// (row-major, `width * height` vectors): pixel `(x, y)` gets
    /// `sample(x, y)`.
    pub fn write_dense(
        &self,
        width: usize,
        height: usize,
        out: &mut [Flow],
    ) -> Result<(), FlowError> {
        if out.len() != width * height {
            return Err(FlowError::FieldShape {
                expected: width * height,
                got: out.len(),
            });
        }
        if width == 0 {
            return Ok(());
        }
        let to_px = |k: usize| Px::from_int(i32::try_from(k).unwrap_or(i32::MAX));
        let one = 1i64 << WEIGHT_FRAC_BITS;
        let half = 1i64 << (2 * WEIGHT_FRAC_BITS - 1);
        // Columns go in chunks of DENSE_CHUNK pixels: their node indices and
        // weights are the same on every row, so they are computed once per
        // chunk (on the stack, no allocation), and each row then blends the
        // vertically interpolated node columns with a branch-free loop.
        let mut first_col = 0;
        while first_col < width {
            let n = DENSE_CHUNK.min(width - first_col);
            let mut node = [0usize; DENSE_CHUNK];
            let mut wgt = [0i64; DENSE_CHUNK];
            for k in 0..n {
                let (i0, _, wx) = self.axis(to_px(first_col + k), self.cols);
                node[k] = i0;
                wgt[k] = i64::from(wx.to_bits());
            }
            let (lo, hi) = (node[0], (node[n - 1] + 1).min(self.cols - 1));
            for y in 0..height {
                let (j0, j1, wy) = self.axis(to_px(y), self.rows);
                let wy = i64::from(wy.to_bits());
                // Vertical blends of node columns lo..=hi, exact (Q.6 · Q16),
                // relative to `lo`; the last one repeats past the grid edge.
                let mut col = [[0i64; 2]; DENSE_CHUNK + 2];
                for (c, i) in col.iter_mut().zip(lo..=hi) {
                    let (a, b) = (self.at(i, j0).to_bits(), self.at(i, j1).to_bits());
                    *c = [
                        i64::from(a.0) * (one - wy) + i64::from(b.0) * wy,
                        i64::from(a.1) * (one - wy) + i64::from(b.1) * wy,
                    ];
                }
                col[hi - lo + 1] = col[hi - lo];
                let row = &mut out[y * width + first_col..][..n];
                for k in 0..n {
                    let (c0, c1) = (col[node[k] - lo], col[node[k] - lo + 1]);
                    let wx = wgt[k];
                    // A convex combination of i16 values (times 2^32), so
                    // the rounded result fits i16 and the casts are exact.
                    #[allow(clippy::cast_possible_truncation)]
                    let u = ((c0[0] * (one - wx) + c1[0] * wx + half) >> 32) as i16;
                    #[allow(clippy::cast_possible_truncation)]
                    let v = ((c0[1] * (one - wx) + c1[1] * wx + half) >> 32) as i16;
                    row[k] = Flow::from_bits(u, v);
                }
            }
            first_col += n;
        }
        Ok(())
    }
}

/// Columns per chunk of [`FlowField::write_dense`].
const DENSE_CHUNK: usize = 256;

/// One pyramid level: both frames, the earlier frame's gradients and the
/// level's patch grid.
#[derive(Debug, Clone)]
struct Level {
    w: usize,
    h: usize,
    prev: Vec<u8>,
    /// The later frame with [`PAD`] replicated pixels on every side
    /// (row stride `w + 2 PAD`), so patches near the border can follow
    /// motion that carries them partly outside.
    next: Vec<u8>,
    /// `prev[x+1] - prev[x-1]` (one-sided at the border): twice the slope.
    gx: Vec<i16>,
    gy: Vec<i16>,
    cols: usize,
    rows: usize,
    /// Current vectors, Q.8 level px.
    flow: Vec<[i32; 2]>,
    /// The patch search's own vectors before smoothing.
    data: Vec<[i32; 2]>,
    /// The patch's structure tensor `(h00, h01, h11)` over
    /// `2^TENSOR_SHIFT`: the data term of the smoothing.
    tensor: Vec<[i64; 3]>,
    /// Per-node smoothing update `(c0, c1, m00, m01, m11)`, see [`smooth`].
    update: Vec<[i32; 5]>,
}

impl Level {
    fn new(w: usize, h: usize, stride: usize) -> Self {
        let (cols, rows) = (w.div_ceil(stride), h.div_ceil(stride));
        let n = cols * rows;
        Self {
            w,
            h,
            prev: vec![0; w * h],
            next: vec![0; (w + 2 * PAD) * (h + 2 * PAD)],
            gx: vec![0; w * h],
            gy: vec![0; w * h],
            cols,
            rows,
            flow: vec![[0; 2]; n],
            data: vec![[0; 2]; n],
            tensor: vec![[0; 3]; n],
            update: vec![[0; 5]; n],
        }
    }
}

/// Estimates the flow between two working frames of a fixed size; every
/// buffer is allocated by [`FlowEstimator::new`], none per call.
#[derive(Debug, Clone)]
pub struct FlowEstimator {
    width: usize,
    height: usize,
    params: FlowParams,
    levels: Vec<Level>,
    finest: usize,
}

impl FlowEstimator {
    /// Plans the pyramid and grids for `width × height` frames.
    pub fn new(width: usize, height: usize, params: FlowParams) -> Self {
        let stride = params.patch_stride.max(1);
        let mut levels = vec![Level::new(width, height, stride)];
        let (mut w, mut h) = (width, height);
        // A level smaller than two patches across carries no useful motion.
        while levels.len() < params.levels.max(1) && w / 2 >= 2 * PATCH && h / 2 >= 2 * PATCH {
            w /= 2;
            h /= 2;
            levels.push(Level::new(w, h, stride));
        }
        let finest = params.finest_level.min(levels.len() - 1);
        Self {
            width,
            height,
            params,
            levels,
            finest,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &FlowParams {
        &self.params
    }

    /// Pyramid levels actually used.
    pub fn level_count(&self) -> usize {
        self.levels.len()
    }

    /// A zero field with this estimator's output grid.
    pub fn new_field(&self) -> FlowField {
        let lv = &self.levels[self.finest];
        FlowField::new(
            lv.cols,
            lv.rows,
            self.params.patch_stride.max(1) << self.finest,
        )
    }

    fn check(&self, f: &GrayView) -> Result<(), FlowError> {
        if f.width != self.width || f.height != self.height || f.data.len() < f.width * f.height {
            return Err(FlowError::FrameSize {
                width: self.width,
                height: self.height,
                got_width: f.width,
                got_height: f.height,
                got_len: f.data.len(),
            });
        }
        Ok(())
    }

    /// Estimates the motion from `prev` to `next` into `out` (a field from
    /// [`FlowEstimator::new_field`]): pixel `p` of `prev` is at
    /// `p + out.sample(p)` in `next`. Frames of another size or a field of
    /// another shape are refused with an error and leave `out` untouched.
    pub fn estimate_mut(
        &mut self,
        prev: GrayView,
        next: GrayView,
        out: &mut FlowField,
    ) -> Result<(), FlowError> {
        self.check(&prev)?;
        self.check(&next)?;
        let finest = self.finest;
        let (cols, rows) = (self.levels[finest].cols, self.levels[finest].rows);
        let spacing = self.params.patch_stride.max(1) << finest;
        if out.cols != cols || out.rows != rows || out.spacing != spacing {
            return Err(FlowError::FieldShape {
                expected: cols * rows,
                got: out.cols * out.rows,
            });
        }
        if self.width <= PATCH || self.height <= PATCH {
            // Too small for one patch plus its bilinear neighbour: no motion
            // can be measured.
            out.data.fill(Flow::ZERO);
            return Ok(());
        }
        let n = self.width * self.height;
        self.levels[0].prev.copy_from_slice(&prev.data[..n]);
        {
            let lv = &mut self.levels[0];
            let ps = lv.w + 2 * PAD;
            for (y, row) in next.data[..n].chunks_exact(lv.w).enumerate() {
                lv.next[(y + PAD) * ps + PAD..][..lv.w].copy_from_slice(row);
            }
            pad_replicate(&mut lv.next, lv.w, lv.h);
        }
        for l in 1..self.levels.len() {
            let (lo, hi) = self.levels.split_at_mut(l);
            let (src, dst) = (&lo[l - 1], &mut hi[0]);
            downsample(&src.prev, src.w, &mut dst.prev, dst.w, (dst.w, dst.h));
            let (sps, dps) = (src.w + 2 * PAD, dst.w + 2 * PAD);
            downsample(
                &src.next[PAD * sps + PAD..],
                sps,
                &mut dst.next[PAD * dps + PAD..],
                dps,
                (dst.w, dst.h),
            );
            pad_replicate(&mut dst.next, dst.w, dst.h);
        }
        let p = self.params;
        let coarsest = self.levels.len() - 1;
        for l in (finest..=coarsest).rev() {
            let (lo, hi) = self.levels.split_at_mut(l + 1);
            let lv = &mut lo[l];
            gradients(&lv.prev, lv.w, lv.h, &mut lv.gx, &mut lv.gy);
            match hi.first() {
                Some(coarse) => upsample_into(coarse, lv),
                None => lv.flow.fill([0; 2]),
            }
            let iterations = if l == finest {
                p.finest_iterations
            } else {
                p.iterations
            };
            solve_patches(lv, &p, iterations);
            let passes = if l == coarsest {
                p.smoothing_passes + p.coarse_smoothing_passes
            } else if l == finest {
                p.finest_smoothing_passes
            } else {
                p.smoothing_passes
            };
            let alpha = if l == finest {
                p.finest_smoothness
            } else {
                p.smoothness
            };
            smooth(lv, passes, i64::from(alpha));
        }
        let lv = &self.levels[finest];
        let level = u32::try_from(finest).unwrap_or(0);
        for (o, f) in out.data.iter_mut().zip(&lv.flow) {
            *o = Flow::from_level_warp(f[0], f[1], level);
        }
        Ok(())
    }
}

/// 2×2 box reduction with rounding into `dw × dh` pixels of `dst` (row
/// stride `ds`); `src` has stride `sw` and at least `2 dw × 2 dh` pixels.
fn downsample(src: &[u8], sw: usize, dst: &mut [u8], ds: usize, (dw, dh): (usize, usize)) {
    for y in 0..dh {
        let drow = &mut dst[y * ds..][..dw];
        let r0 = &src[2 * y * sw..][..2 * dw];
        let r1 = &src[(2 * y + 1) * sw..][..2 * dw];
        for ((d, a), b) in drow
            .iter_mut()
            .zip(r0.chunks_exact(2))
            .zip(r1.chunks_exact(2))
        {
            let s = u16::from(a[0]) + u16::from(a[1]) + u16::from(b[0]) + u16::from(b[1]);
            // s + 2 <= 1022, so s / 4 <= 255.
            *d = u8::try_from((s + 2) >> 2).unwrap_or(u8::MAX);
        }
    }
}

/// Fills the [`PAD`]-wide frame of a padded `w × h` plane by replicating
/// its outermost pixels.
fn pad_replicate(buf: &mut [u8], w: usize, h: usize) {
    let ps = w + 2 * PAD;
    for y in PAD..PAD + h {
        let row = &mut buf[y * ps..][..ps];
        let (l, r) = (row[PAD], row[PAD + w - 1]);
        row[..PAD].fill(l);
        row[PAD + w..].fill(r);
    }
    let (top, rest) = buf.split_at_mut(PAD * ps);
    let first = &rest[..ps];
    for row in top.chunks_exact_mut(ps) {
        row.copy_from_slice(first);
    }
    let (body, bottom) = buf.split_at_mut((PAD + h) * ps);
    let last = &body[(PAD + h - 1) * ps..];
    for row in bottom.chunks_exact_mut(ps) {
        row.copy_from_slice(last);
    }
}

/// Central differences (one-sided on the border), `|g| <= 255`.
fn gradients(img: &[u8], w: usize, h: usize, gx: &mut [i16], gy: &mut [i16]) {
    for y in 0..h {
        let row = &img[y * w..][..w];
        let up = &img[y.saturating_sub(1) * w..][..w];
        let down = &img[(y + 1).min(h - 1) * w..][..w];
        let gxr = &mut gx[y * w..][..w];
        let gyr = &mut gy[y * w..][..w];
        for x in 1..w - 1 {
            gxr[x] = i16::from(row[x + 1]) - i16::from(row[x - 1]);
        }
        gxr[0] = i16::from(row[1]) - i16::from(row[0]);
        gxr[w - 1] = i16::from(row[w - 1]) - i16::from(row[w - 2]);
        for ((g, &d), &u) in gyr.iter_mut().zip(down).zip(up) {
            *g = i16::from(d) - i16::from(u);
        }
    }
}

/// Bilinear sample (Q.8 vectors) of a `cols × rows` grid at grid coordinate
/// `(gx, gy)` in Q16, clamped to the grid.
fn sample_grid(grid: &[[i32; 2]], cols: usize, rows: usize, gx: i64, gy: i64) -> [i32; 2] {
    let split = |g: i64, n: usize| {
        let last = i64::try_from(n - 1).unwrap_or(0);
        let g = g.clamp(0, last << 16);
        let i0 = usize::try_from(g >> 16).unwrap_or(0);
        (i0, (i0 + 1).min(n - 1), g & 0xFFFF)
    };
    let (i0, i1, wx) = split(gx, cols);
    let (j0, j1, wy) = split(gy, rows);
    let one = 1i64 << 16;
    let w = [
        (one - wx) * (one - wy),
        wx * (one - wy),
        (one - wx) * wy,
        wx * wy,
    ];
    let c = [
        grid[j0 * cols + i0],
        grid[j0 * cols + i1],
        grid[j1 * cols + i0],
        grid[j1 * cols + i1],
    ];
    let blend = |k: usize| {
        let s: i64 = c.iter().zip(w).map(|(v, w)| i64::from(v[k]) * w).sum();
        sat_i32(super::fx::round_shift_i64(s, 32))
    };
    [blend(0), blend(1)]
}

/// Initialises `fine`'s grid from the next coarser level: node `i` of the
/// finer grid sits at coarse grid coordinate `(2i - 1) / 4` (both grids have
/// the same stride in their own pixels), and vectors double.
fn upsample_into(coarse: &Level, fine: &mut Level) {
    for j in 0..fine.rows {
        let gy = (2 * i64::try_from(j).unwrap_or(0) - 1) << 14;
        for i in 0..fine.cols {
            let gx = (2 * i64::try_from(i).unwrap_or(0) - 1) << 14;
            let v = sample_grid(&coarse.flow, coarse.cols, coarse.rows, gx, gy);
            fine.flow[j * fine.cols + i] = [v[0].saturating_mul(2), v[1].saturating_mul(2)];
        }
    }
}

/// Top-left corner of the patch of node `i` along an axis of `len` pixels.
#[inline]
fn patch_origin(i: usize, stride: usize, len: usize) -> usize {
    // Centre of cell i is stride*i + (stride-1)/2; the patch starts
    // (PATCH-1)/2 before it (rounded down), clamped into the level.
    let start = (2 * stride * i + stride).saturating_sub(PATCH) / 2;
    start.min(len - PATCH)
}

/// Sums of `g · e` over the patch at integer offset `(ix, iy)` of `next`
/// (row stride `w`) with bilinear weights `(fx, fy)` in Q.8 (`0..=256`),
/// where `e` is the warped later frame minus the template `t`, both Q.6.
///
/// The lanes are 16-bit, as SSE2 and NEON like them: the horizontal blend
/// `a·128 + (b - a)·fx7` is a convex combination `<= 255·128 = 32640`; the
/// vertical blend takes the high halves of `u16` products with weights
/// `(128 - fy7)·256 <= 32768` (`hi·wy >> 16`), so it is Q.6 (`<= 16320`),
/// rounded down by less than 2/64 of a grey level. The sums are `i32`:
/// `|g| <= 255`, `|e| <= 16320`, 64 terms: `<= 2.7e8`.
#[inline]
fn warp_residual<const WITH_TENSOR: bool>(
    next: &[u8],
    ns: usize,
    (ix, iy): (usize, usize),
    (fx, fy): (i32, i32),
    tpl: &Template,
    tensor: &mut [i32; 3],
) -> (i32, i32) {
    let to_lerp = WARP_FRAC_BITS - LERP_FRAC_BITS;
    let one = 1i16 << LERP_FRAC_BITS;
    let fx = i16::try_from(fx >> to_lerp).unwrap_or(one);
    let fy = u32::try_from(fy >> to_lerp).unwrap_or(0);
    let wy1 = u16::try_from(fy << 8).unwrap_or(u16::MAX);
    let wy0 = u16::try_from((u32::from(one.unsigned_abs()) - fy) << 8).unwrap_or(u16::MAX);
    // Horizontal blends of the PATCH + 1 rows first, then the vertical
    // blends: both products see the same lane types and vectorise alike.
    let mut hz = [[0u16; PATCH]; PATCH + 1];
    for (r, out) in hz.iter_mut().enumerate() {
        let row = &next[(iy + r) * ns + ix..][..PATCH + 1];
        for (c, o) in out.iter_mut().enumerate() {
            let (a, b) = (i16::from(row[c]), i16::from(row[c + 1]));
            // A convex combination of a and b, so in 0..=32640: the cast
            // is exact (and keeps the loop free of branches).
            #[allow(clippy::cast_sign_loss)]
            {
                *o = (a * one + (b - a) * fx) as u16;
            }
        }
    }
    let mut bx = [0i32; PATCH];
    let mut by = [0i32; PATCH];
    let mut hs = [[0i32; PATCH]; 3];
    for r in 0..PATCH {
        let (hi, lo) = (&hz[r], &hz[r + 1]);
        let o = r * tpl.stride;
        let (tr, gxr, gyr) = (
            &tpl.prev[o..o + PATCH],
            &tpl.gx[o..o + PATCH],
            &tpl.gy[o..o + PATCH],
        );
        for c in 0..PATCH {
            // High halves of u16 products (pmulhuw), each <= 16320 and so
            // is their sum, so the casts are exact.
            #[allow(clippy::cast_possible_truncation)]
            let top = ((u32::from(hi[c]) * u32::from(wy0)) >> 16) as u16;
            #[allow(clippy::cast_possible_truncation)]
            let bot = ((u32::from(lo[c]) * u32::from(wy1)) >> 16) as u16;
            let e = (top + bot).cast_signed() - (i16::from(tr[c]) << SAMPLE_FRAC_BITS);
            let (gx, gy) = (i32::from(gxr[c]), i32::from(gyr[c]));
            bx[c] += gx * i32::from(e);
            by[c] += gy * i32::from(e);
            if WITH_TENSOR {
                // The structure tensor rides along on the first step, where
                // the gradients are in vector registers anyway;
                // <= 64 · 255² = 4.2e6 each.
                hs[0][c] += gx * gx;
                hs[1][c] += gx * gy;
                hs[2][c] += gy * gy;
            }
        }
    }
    if WITH_TENSOR {
        *tensor = hs.map(|h| h.iter().sum());
    }
    (bx.iter().sum(), by.iter().sum())
}

/// A patch of the earlier frame in place: its pixels and gradients from the
/// patch's top-left corner on, rows `stride` apart.
#[derive(Debug, Clone, Copy)]
struct Template<'a> {
    prev: &'a [u8],
    gx: &'a [i16],
    gy: &'a [i16],
    stride: usize,
}

/// Integer pixel and Q.8 fraction of a non-negative position, with the
/// integer part at most `last` (the fraction is then up to 1.0 = 256, which
/// the bilinear arithmetic accepts).
#[inline]
fn split_pos(p: i32, last: usize) -> (usize, i32) {
    let i = usize::try_from(p >> WARP_FRAC_BITS).unwrap_or(0);
    let f = p & (WARP_ONE - 1);
    if i > last {
        (last, f + WARP_ONE * i32::try_from(i - last).unwrap_or(1))
    } else {
        (i, f)
    }
}

/// Runs the inverse-compositional search for every patch of `lv`, starting
/// from `lv.flow`, and records the data vectors and confidences.
fn solve_patches(lv: &mut Level, p: &FlowParams, iterations: usize) {
    let min_trace = i64::from(p.min_texture) * i64::try_from(AREA).unwrap_or(64);
    let stride = p.patch_stride.max(1);
    let lambda = i64::from(p.regularization) * i64::try_from(AREA).unwrap_or(64);
    let (w, h) = (lv.w, lv.h);
    // Positions are in the padded later frame. The largest keep the patch
    // inside it; at the very last one the bilinear step starts a pixel
    // earlier with weight 1.0.
    let ps = w + 2 * PAD;
    let last_x = ps - PATCH - 1;
    let last_y = h + 2 * PAD - PATCH - 1;
    let max_x = i32::try_from(ps - PATCH).unwrap_or(0) << WARP_FRAC_BITS;
    let max_y = i32::try_from(h + 2 * PAD - PATCH).unwrap_or(0) << WARP_FRAC_BITS;
    let tol = i32::try_from(OUTSIDE_TOLERANCE).unwrap_or(0) << WARP_FRAC_BITS;
    let lo_ok = (i32::try_from(PAD).unwrap_or(0) << WARP_FRAC_BITS) - tol;
    let hi_x = (i32::try_from(PAD + w - PATCH).unwrap_or(0) << WARP_FRAC_BITS) + tol;
    let hi_y = (i32::try_from(PAD + h - PATCH).unwrap_or(0) << WARP_FRAC_BITS) + tol;
    for j in 0..lv.rows {
        let y0 = patch_origin(j, stride, h);
        for i in 0..lv.cols {
            let x0 = patch_origin(i, stride, w);
            let o = y0 * w + x0;
            let tpl = Template {
                prev: &lv.prev[o..],
                gx: &lv.gx[o..],
                gy: &lv.gy[o..],
                stride: w,
            };
            let node = j * lv.cols + i;
            lv.tensor[node] = [0; 3];
            let (mut a, mut d, mut h01) = (0i64, 0i64, 0i64);
            let mut inv = Recip::new(1);
            let ox = i32::try_from(x0 + PAD).unwrap_or(0) << WARP_FRAC_BITS;
            let oy = i32::try_from(y0 + PAD).unwrap_or(0) << WARP_FRAC_BITS;
            let [mut u, mut v] = lv.flow[node];
            u = u.clamp(-ox, max_x - ox);
            v = v.clamp(-oy, max_y - oy);
            for it in 0..iterations {
                let (px, py) = (ox + u, oy + v);
                let (ix, fx) = split_pos(px, last_x);
                let (iy, fy) = split_pos(py, last_y);
                let at = (ix, iy);
                let mut hs = [0i32; 3];
                let (bx, by) = if it == 0 {
                    let b = warp_residual::<true>(&lv.next, ps, at, (fx, fy), &tpl, &mut hs);
                    let [h00, h, h11] = hs.map(i64::from);
                    if h00 + h11 < min_trace {
                        // Too flat to measure: keep the initial vector, no
                        // weight in the smoothing.
                        break;
                    }
                    lv.tensor[node] = [h00, h, h11].map(|x| x >> TENSOR_SHIFT);
                    (a, d, h01) = (h00 + lambda, h11 + lambda, h);
                    inv = Recip::new(a * d - h01 * h01);
                    b
                } else {
                    warp_residual::<false>(&lv.next, ps, at, (fx, fy), &tpl, &mut hs)
                };
                let (bx, by) = (i64::from(bx), i64::from(by));
                // Gradients are 2× slopes and samples 64× grey levels, so the
                // solve gives steps in 1/32 px; ×8 makes them Q.8.
                let du = inv.divide(STEP_SCALE * (d * bx - h01 * by));
                let dv = inv.divide(STEP_SCALE * (a * by - h01 * bx));
                let du = sat_i32(du).clamp(-MAX_STEP, MAX_STEP);
                let dv = sat_i32(dv).clamp(-MAX_STEP, MAX_STEP);
                let (nu, nv) = (u - du, v - dv);
                u = nu.clamp(-ox, max_x - ox);
                v = nv.clamp(-oy, max_y - oy);
                if (u, v) != (nu, nv) {
                    // The patch left the padded frame: its vector says
                    // nothing, let the smoothing fill it in.
                    lv.tensor[node] = [0; 3];
                    break;
                }
                if du.abs() + dv.abs() <= p.stop_step {
                    break;
                }
            }
            // A patch that ends up more than OUTSIDE_TOLERANCE past the
            // frame's edge compares against replicated border pixels: its
            // vector is a guess, so the smoothing decides it.
            let (px, py) = (ox + u, oy + v);
            if px < lo_ok || py < lo_ok || px > hi_x || py > hi_y {
                lv.tensor[node] = [0; 3];
            }
            lv.flow[node] = [u, v];
            lv.data[node] = [u, v];
        }
    }
}

/// Smoothing of `lv.flow` by `passes` forward+backward Gauss–Seidel sweeps
/// on the quadratic energy
/// `Σ_i (u_i - d_i)ᵀ H_i (u_i - d_i) + α Σ_(i~j) |u_i - u_j|²`,
/// where `d_i` is the patch search's vector, `H_i` its structure tensor and
/// `j` runs over the four neighbours. Textured patches keep their vector,
/// edges keep their normal component, and textureless regions (`H ≈ 0`)
/// become the harmonic interpolation of their surroundings, which
/// reproduces translations and affine motion exactly.
fn smooth(lv: &mut Level, passes: usize, alpha: i64) {
    let (cols, rows) = (lv.cols, lv.rows);
    let alpha = alpha.max(1);
    let neighbours = |node: usize| {
        let (i, j) = (node % cols, node / cols);
        i64::from(
            u8::from(i > 0) + u8::from(i + 1 < cols) + u8::from(j > 0) + u8::from(j + 1 < rows),
        )
    };
    // Each visit solves (H + nα I) u = H d + α Σ u_j. The matrix and H d do
    // not change between sweeps, so the node's update is precomputed as
    // u = c + M Σ u_j with c = (H + nαI)⁻¹ H d (Q.8) and
    // M = α (H + nαI)⁻¹ (Q.SMOOTH_FRAC_BITS, entries <= 1/n): the sweeps
    // need no division. Bounds: H <= 2^22 >> 4, |d| < 2^19, α <= 2^32:
    // products stay below 2^62.
    for node in 0..cols * rows {
        let n = neighbours(node);
        let [h00, h01, h11] = lv.tensor[node];
        let [d0, d1] = [i64::from(lv.data[node][0]), i64::from(lv.data[node][1])];
        let (a, b, d) = (h00 + n * alpha, h01, h11 + n * alpha);
        let inv = Recip::new(a * d - b * b);
        let r0 = h00 * d0 + h01 * d1;
        let r1 = h01 * d0 + h11 * d1;
        let m = |x: i64| sat_i32(inv.divide((alpha * x) << SMOOTH_FRAC_BITS));
        lv.update[node] = [
            sat_i32(inv.divide(d * r0 - b * r1)),
            sat_i32(inv.divide(a * r1 - b * r0)),
            m(d),
            m(-b),
            m(a),
        ];
    }
    let round = 1i64 << (SMOOTH_FRAC_BITS - 1);
    let update = |u: &[i32; 5], sum: [i64; 2]| {
        let [c0, c1, m00, m01, m11] = u.map(i64::from);
        [
            sat_i32(c0 + ((m00 * sum[0] + m01 * sum[1] + round) >> SMOOTH_FRAC_BITS)),
            sat_i32(c1 + ((m01 * sum[0] + m11 * sum[1] + round) >> SMOOTH_FRAC_BITS)),
        ]
    };
    // A node on the grid's rim: only the neighbours that exist.
    let rim = |node: usize, lv: &mut Level| {
        let (i, j) = (node % cols, node / cols);
        let mut sum = [0i64; 2];
        let mut add = |m: usize| {
            sum[0] += i64::from(lv.flow[m][0]);
            sum[1] += i64::from(lv.flow[m][1]);
        };
        if i > 0 {
            add(node - 1);
        }
        if i + 1 < cols {
            add(node + 1);
        }
        if j > 0 {
            add(node - cols);
        }
        if j + 1 < rows {
            add(node + cols);
        }
        lv.flow[node] = update(&lv.update[node], sum);
    };
    // Red-black Gauss–Seidel: nodes of one colour ((i + j) even or odd)
    // only read the other colour, so each half-sweep is a set of independent
    // updates the CPU can overlap.
    for _ in 0..2 * passes {
        for colour in 0..2 {
            for j in 0..rows {
                if j == 0 || j + 1 == rows || cols < 3 {
                    for i in (j + colour) % 2..cols {
                        if (i + j) % 2 == colour {
                            rim(j * cols + i, lv);
                        }
                    }
                    continue;
                }
                let first = 1 + (j + colour + 1) % 2;
                if (j + colour) % 2 == 0 {
                    rim(j * cols, lv);
                }
                for i in (first..cols - 1).step_by(2) {
                    let node = j * cols + i;
                    let f = &lv.flow;
                    let (l, r, u, d) = (f[node - 1], f[node + 1], f[node - cols], f[node + cols]);
                    let sum = [
                        i64::from(l[0]) + i64::from(r[0]) + i64::from(u[0]) + i64::from(d[0]),
                        i64::from(l[1]) + i64::from(r[1]) + i64::from(u[1]) + i64::from(d[1]),
                    ];
                    lv.flow[node] = update(&lv.update[node], sum);
                }
                if (cols - 1 + j) % 2 == colour {
                    rim(j * cols + cols - 1, lv);
                }
            }
        }
    }
}

impl FlowField {
    /// Heap bytes of the field's vectors.
    pub fn heap_bytes(&self) -> usize {
        self.data.capacity() * std::mem::size_of::<Flow>()
    }
}

impl FlowEstimator {
    /// Heap bytes of the pyramids, gradients and per-node scratch.
    pub fn heap_bytes(&self) -> usize {
        self.levels
            .iter()
            .map(|l| {
                l.prev.capacity()
                    + l.next.capacity()
                    + 2 * (l.gx.capacity() + l.gy.capacity())
                    + std::mem::size_of::<[i32; 2]>() * (l.flow.capacity() + l.data.capacity())
                    + std::mem::size_of::<[i64; 3]>() * l.tensor.capacity()
                    + std::mem::size_of::<[i32; 5]>() * l.update.capacity()
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    use super::*;

    /// Deterministic value noise: random grey levels on lattices of 8 and
    /// 3 px, bilinearly interpolated and mixed 3:1 (smooth, textured at two
    /// scales like a photograph, not periodic).
    fn texture(x: i64, y: i64) -> u8 {
        let hash = |i: i64, j: i64, seed: i64| {
            let mut h = (i.wrapping_mul(73_856_093) ^ j.wrapping_mul(19_349_663) ^ seed) as u64;
            h ^= h >> 13;
            h = h.wrapping_mul(0x5bd1_e995);
            h ^= h >> 15;
            (h & 0xFF) as i64
        };
        let octave = |p: i64, seed: i64| {
            let (i, j) = (x.div_euclid(p), y.div_euclid(p));
            let (fx, fy) = (x.rem_euclid(p), y.rem_euclid(p));
            let top = hash(i, j, seed) * (p - fx) + hash(i + 1, j, seed) * fx;
            let bot = hash(i, j + 1, seed) * (p - fx) + hash(i + 1, j + 1, seed) * fx;
            (top * (p - fy) + bot * fy) / (p * p)
        };
        ((3 * octave(8, 1) + octave(5, 2)) / 4) as u8
    }

    fn frame(w: usize, h: usize, dx: i64, dy: i64) -> Vec<u8> {
        let mut f = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                // next(x) = prev(x - d): content moves by +d.
                f[y * w + x] = texture(x as i64 - dx, y as i64 - dy);
            }
        }
        f
    }

    fn view(w: usize, h: usize, d: &[u8]) -> GrayView<'_> {
        GrayView {
            width: w,
            height: h,
            data: d,
        }
    }

    fn run(w: usize, h: usize, a: &[u8], b: &[u8]) -> FlowField {
        let mut est = FlowEstimator::new(w, h, FlowParams::default());
        let mut out = est.new_field();
        est.estimate_mut(view(w, h, a), view(w, h, b), &mut out)
            .unwrap();
        out
    }

    #[test]
    fn integer_shift_is_recovered_within_an_eighth_pixel() {
        let (w, h) = (128, 96);
        let one = i64::from(Flow::ONE_PX_BITS);
        for (dx, dy) in [(3, -2), (-1, 0), (0, 4), (6, 5)] {
            let a = frame(w, h, 0, 0);
            let b = frame(w, h, dx, dy);
            let f = run(w, h, &a, &b);
            // Interior nodes, 5 cells (20 px) from the rim: nearer, coarse
            // levels' patches see content leave the frame. The error of
            // each, in 1/64 px.
            let mut errs = vec![];
            for j in 5..f.rows() - 5 {
                for i in 5..f.cols() - 5 {
                    let (u, v) = f.at(i, j).to_bits();
                    let e = (i64::from(u) - dx * one)
                        .abs()
                        .max((i64::from(v) - dy * one).abs());
                    errs.push(e);
                }
            }
            errs.sort_unstable();
            let n = errs.len();
            let within = errs.iter().filter(|&&e| e <= one / 8).count();
            eprintln!(
                "({dx},{dy}): {within}/{n} within 1/8 px, median {}/64, worst {}/64",
                errs[n / 2],
                errs[n - 1]
            );
            assert_eq!(within, n, "({dx},{dy}): {within}/{n} within 1/8 px");
            assert!(
                errs[n / 2] <= one / 32,
                "({dx},{dy}): median {}/64",
                errs[n / 2]
            );
        }
    }

    #[test]
    fn identical_frames_give_zero_flow() {
        let (w, h) = (64, 48);
        let a = frame(w, h, 0, 0);
        let f = run(w, h, &a, &a);
        let bad: Vec<_> = f
            .vectors()
            .iter()
            .enumerate()
            .filter(|(_, v)| **v != Flow::ZERO)
            .take(5)
            .collect();
        assert!(bad.is_empty(), "{bad:?}");
    }

    #[test]
    fn blank_frames_give_zero_flow() {
        let (w, h) = (64, 48);
        let a = vec![128u8; w * h];
        let b = vec![0u8; w * h];
        let f = run(w, h, &a, &a);
        assert!(f.vectors().iter().all(|&v| v == Flow::ZERO));
        // Even a brightness jump on a flat frame has no motion to find.
        let f = run(w, h, &a, &b);
        assert!(f.vectors().iter().all(|&v| v == Flow::ZERO));
    }

    #[test]
    fn tiny_frames_do_not_panic() {
        for (w, h) in [(1, 1), (3, 2), (9, 9), (10, 40)] {
            let a = vec![7u8; w * h];
            let f = run(w, h, &a, &a);
            assert!(f.vectors().iter().all(|&v| v == Flow::ZERO));
        }
    }

    #[test]
    fn frames_of_another_size_are_refused() {
        let mut est = FlowEstimator::new(32, 32, FlowParams::default());
        let mut out = est.new_field();
        let a = vec![0u8; 32 * 32];
        let b = vec![0u8; 32 * 16];
        let err = est
            .estimate_mut(view(32, 32, &a), view(32, 16, &b), &mut out)
            .unwrap_err();
        assert!(matches!(err, FlowError::FrameSize { got_height: 16, .. }));
        let mut wrong = FlowField::new(3, 3, 4);
        assert!(matches!(
            est.estimate_mut(view(32, 32, &a), view(32, 32, &a), &mut wrong),
            Err(FlowError::FieldShape { .. })
        ));
        assert!(FlowField::new(2, 2, 4)
            .write_dense(4, 4, &mut [Flow::ZERO; 3])
            .is_err());
    }

    fn field(
        cols: usize,
        rows: usize,
        spacing: usize,
        f: impl Fn(usize, usize) -> Flow,
    ) -> FlowField {
        let mut out = FlowField::new(cols, rows, spacing);
        for j in 0..rows {
            for i in 0..cols {
                out.vectors_mut()[j * cols + i] = f(i, j);
            }
        }
        out
    }

    #[test]
    fn sampling_is_exact_on_nodes_and_linear_between() {
        let f = field(4, 3, 4, |i, j| Flow::from_int(10 * i as i32, -(j as i32)));
        for j in 0..3 {
            for i in 0..4 {
                let (x, y) = f.node_position(i, j);
                assert_eq!(f.sample(x, y), f.at(i, j));
            }
        }
        // Node 0 is at 1.5, node 1 at 5.5: x = 2.5 is a quarter of the way.
        let s = f.sample(Px::from_ratio(5, 2), Px::from_ratio(3, 2));
        assert_eq!(s.to_bits(), (10 * 64 / 4, 0));
        let s = f.sample(Px::from_int(7), Px::from_int(5));
        // gx = (7 - 1.5)/4 = 1.375 → 13.75 px; gy = 0.875 → -0.875 px.
        assert_eq!(s.to_bits(), (880, -56));
        // Beyond the outer nodes the field is clamped.
        assert_eq!(f.sample(Px::from_int(-20), Px::from_int(100)), f.at(0, 2));
    }

    #[test]
    fn dense_matches_sample() {
        let f = field(5, 4, 4, |i, j| {
            Flow::from_bits((i * 37 % 11) as i16 * 20, (j * 13 + i) as i16 * -9)
        });
        let (w, h) = (19, 14);
        let mut d = vec![Flow::ZERO; w * h];
        f.write_dense(w, h, &mut d).unwrap();
        for y in 0..h {
            for x in 0..w {
                assert_eq!(
                    d[y * w + x],
                    f.sample(Px::from_int(x as i32), Px::from_int(y as i32))
                );
            }
        }
    }

    mod props {
        #![allow(clippy::float_arithmetic)]
        use super::*;
        use proptest::prelude::*;

        proptest! {
            #[test]
            fn sample_matches_f64(
                // Flows up to ±128 px: the Q16 weights then add at most
                // 1/8 LSB to the final rounding's 1/2 (corner differences up
                // to 2^14 LSB times a weight error of 2^-17).
                c in proptest::collection::vec(-8192i16..=8192, 2 * 20),
                x in -10i32..(30 << 16), y in -10i32..(30 << 16),
            ) {
                let f = field(5, 4, 6, |i, j| Flow::from_bits(c[2 * (j * 5 + i)], c[2 * (j * 5 + i) + 1]));
                let s = f.sample(Px::from_bits(x), Px::from_bits(y));
                let g = |p: i32, n: usize| ((f64::from(p) / 65536.0 - 2.5) / 6.0).clamp(0.0, (n - 1) as f64);
                let (gx, gy) = (g(x, 5), g(y, 4));
                let (i0, j0) = (gx.floor() as usize, gy.floor() as usize);
                let (i1, j1) = ((i0 + 1).min(4), (j0 + 1).min(3));
                let (wx, wy) = (gx - i0 as f64, gy - j0 as f64);
                for k in 0..2 {
                    let v = |i: usize, j: usize| f64::from(c[2 * (j * 5 + i) + k]);
                    let exact = v(i0, j0) * (1.0 - wx) * (1.0 - wy) + v(i1, j0) * wx * (1.0 - wy)
                        + v(i0, j1) * (1.0 - wx) * wy + v(i1, j1) * wx * wy;
                    let got = if k == 0 { s.to_bits().0 } else { s.to_bits().1 };
                    prop_assert!((f64::from(got) - exact).abs() <= 1.0, "k={} got {} exact {}", k, got, exact);
                }
            }
        }
    }
}
