//! Trajectory refinement (§2.2.2): the energy of the paper minimised in
//! fixed point by block Gauss–Seidel (an exact banded solve along each
//! trajectory), with plain gradient descent on the same energy as the
//! baseline.
//!
//! # The discrete energy (pinned)
//!
//! For trajectories `k` with initial (DP) positions `x⁰_{n,k}`, frames `n`
//! where `x⁰` exists, per axis (the energy separates in x and y):
//!
//! ```text
//! E = Σ_k Σ_n  (x_{n+1,k} − x_{n,k} − f_{n,k})²                      flow fit
//!   + λ1 Σ_k Σ_n (x_{n−1,k} − 2 x_{n,k} + x_{n+1,k})²                 smoothness
//!   + λ2 Σ_{(k,m)} Σ_n ((x_{n+1,k} − x_{n,k}) − (x_{n+1,m} − x_{n,m}))²  rigidity
//!   + λ3 Σ_k Σ_n (x_{n,k} − x⁰_{n,k})²                                prior
//!   + λ4 Σ_k Σ_n ∇g(x⁰_{n,k}) · (x_{n,k} − x⁰_{n,k})                  foreground
//! ```
//!
//! A term is present only where every position it names exists. Choices
//! where the paper is vague: the flow `f_{n,k}` is sampled once at the DP
//! estimate `x⁰_{n,k}` and `g` is linearised there (central differences of
//! [`ClipMotion::g_plane`], in `g` units = 3 per pixel of distance), which
//! makes `E` a convex quadratic, so block Gauss–Seidel decreases it
//! monotonically; the rigidity pairs `(k, m)` are the Delaunay edges of the
//! seeding frame's points (the `delaunator` crate) **between points of the
//! same part**. The paper's update rule is not the gradient of its energy
//! (its λ2 term is first order in time); this module minimises the energy
//! above exactly as written.
//!
//! Weights are Q8 ([`RefineParams`]): λ1 = 1, λ2 = 1/2, λ3 = 1/8, λ4 = 1/8
//! by default. Positions are Q8 pixels (i64) inside, the energy an `i128`
//! in units of `1/256 · (1/256 px)²`.
//!
//! # Solvers
//!
//! [`Refinement::gauss_seidel`] visits the trajectories in order and sets
//! each one, with the others fixed, to the exact minimiser of `E` over that
//! trajectory: a symmetric pentadiagonal system per axis, solved by banded
//! elimination in Q24 (`i128`). The new block is kept only if `E` did not
//! rise (a fixed-point guard), so `E` never rises. [`Refinement::gradient_descent`]
//! is the baseline: `x ← x − δ ∇E` with a fixed step.
//!
//! # Numbers
//!
//! `cargo bench -p kinogram --bench trajectory` (200 DP trajectories × 450
//! frames, 453 same-part Delaunay edges; one run, side by side, this
//! machine at load ≈ 10): gradient descent for 1000 iterations with the
//! best fixed step of those tried (3000 / 2^24; 3500 diverges) reaches
//! E = 5.178·10^11 from 1.088·10^13; block Gauss–Seidel reaches
//! 4.992·10^11 in 3 sweeps, criterion median 185 ms against 11.1 s for
//! the 1000 gradient steps (≈ 1/60 of the time). Tests (`cargo test --release
//! -p kinogram --lib refine`): the energy never rises over 10 sweeps, 10
//! sweeps beat 1000 gradient steps at every step size tried, and 200
//! sweeps land within 1/16 px of the f64 optimum (conjugate gradients).

// Index loops over frames and axes mirror the energy's notation.
#![allow(clippy::needless_range_loop)]

use super::Trajectory;
use crate::pipeline::background::Roi;
use crate::pipeline::clip::ClipMotion;
use crate::pipeline::parts::Pt;

/// Weights of the energy, Q8 (256 = 1.0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RefineParams {
    /// λ1, second-order smoothness.
    pub lambda1: i64,
    /// λ2, rigidity of Delaunay neighbours on the same part.
    pub lambda2: i64,
    /// λ3, prior to the DP estimate.
    pub lambda3: i64,
    /// λ4, foreground penalty (linearised `g`).
    pub lambda4: i64,
}

impl Default for RefineParams {
    fn default() -> Self {
        Self {
            lambda1: 256,
            lambda2: 128,
            lambda3: 32,
            lambda4: 32,
        }
    }
}

/// Weight of the flow-fit term (1.0, Q8).
const W_FLOW: i64 = 256;
/// Fractional bits of positions inside the solver (Q8 pixels).
const POS_SHIFT: u32 = 4; // from Q4
/// Fractional bits of the banded elimination.
const ELIM_BITS: u32 = 16;
/// Fractional bits of the gradient-descent step.
const STEP_BITS: u32 = 24;

/// A refinement problem: the DP trajectories, their flow and `g`
/// gradients, and the neighbour graph.
#[derive(Debug, Clone)]
pub struct Refinement {
    params: RefineParams,
    frames: usize,
    points: usize,
    /// `x⁰` per (k, n), Q8 px; `None` where the trajectory is absent.
    x0: Vec<Option<[i64; 2]>>,
    /// Flow at `x⁰`, Q8 px.
    flow: Vec<[i64; 2]>,
    /// ∇g at `x⁰`, `g` units per px.
    grad_g: Vec<[i64; 2]>,
    /// Neighbours of each point.
    adj: Vec<Vec<usize>>,
    /// Each edge once, `(k, m)` with `k < m`.
    edges: Vec<(usize, usize)>,
}

impl Refinement {
    /// Builds the problem from the initial trajectories (all of one clip,
    /// the same length), triangulating their positions in `frame`.
    pub fn new<M: ClipMotion + ?Sized>(
        trajs: &[Trajectory],
        motion: &M,
        frame: usize,
        params: RefineParams,
    ) -> Self {
        let points = trajs.len();
        let frames = trajs.first().map_or(0, |t| t.points.len());
        let mut x0 = vec![None; points * frames];
        let mut flow = vec![[0; 2]; points * frames];
        let mut grad_g = vec![[0; 2]; points * frames];
        let (w, h) = motion.size();
        let mut g = vec![0u16; w * h];
        for n in 0..frames {
            // `g_gradient` reads the 4-neighbourhood of each point's pixel.
            let mut roi = Roi {
                x0: usize::MAX,
                y0: usize::MAX,
                x1: 0,
                y1: 0,
            };
            for p in trajs
                .iter()
                .filter_map(|t| t.points.get(n).copied().flatten())
            {
                let px = |v: i32| usize::try_from((v + 8) >> 4).unwrap_or(0);
                let (x, y) = (px(p.x), px(p.y));
                roi.x0 = roi.x0.min(x.saturating_sub(1));
                roi.y0 = roi.y0.min(y.saturating_sub(1));
                roi.x1 = roi.x1.max(x + 2);
                roi.y1 = roi.y1.max(y + 2);
            }
            if roi.x0 >= roi.x1 {
                continue;
            }
            motion.g_plane_within(n, roi, &mut g);
            for (k, t) in trajs.iter().enumerate() {
                let Some(p) = t.points.get(n).copied().flatten() else {
                    continue;
                };
                let i = k * frames + n;
                x0[i] = Some([i64::from(p.x) << POS_SHIFT, i64::from(p.y) << POS_SHIFT]);
                let f = motion.flow(n, p);
                flow[i] = [i64::from(f.x) << POS_SHIFT, i64::from(f.y) << POS_SHIFT];
                grad_g[i] = g_gradient(&g, w, h, p);
            }
        }
        let edges = delaunay_edges(trajs, frame);
        let mut adj = vec![Vec::new(); points];
        for &(a, b) in &edges {
            adj[a].push(b);
            adj[b].push(a);
        }
        Self {
            params,
            frames,
            points,
            x0,
            flow,
            grad_g,
            adj,
            edges,
        }
    }

    /// The rigidity edges.
    pub fn edges(&self) -> &[(usize, usize)] {
        &self.edges
    }

    /// The starting state: `x⁰` (0 where absent), Q8 px, `[k · frames + n]`.
    pub fn initial(&self) -> Vec<[i64; 2]> {
        self.x0.iter().map(|p| p.unwrap_or([0, 0])).collect()
    }

    /// The state as trajectories (Q4 points, rounded).
    pub fn to_trajectories(&self, x: &[[i64; 2]], seeds: &[Trajectory]) -> Vec<Trajectory> {
        seeds
            .iter()
            .enumerate()
            .map(|(k, t)| Trajectory {
                seed: t.seed,
                points: (0..self.frames)
                    .map(|n| {
                        let i = k * self.frames + n;
                        self.x0[i].map(|_| {
                            let r = |v: i64| {
                                i32::try_from((v + (1 << (POS_SHIFT - 1))) >> POS_SHIFT)
                                    .unwrap_or(0)
                            };
                            Pt::new(r(x[i][0]), r(x[i][1]))
                        })
                    })
                    .collect(),
            })
            .collect()
    }

    fn present(&self, k: usize, n: usize) -> bool {
        n < self.frames && self.x0[k * self.frames + n].is_some()
    }

    /// `E(x)` of the module doc.
    pub fn energy(&self, x: &[[i64; 2]]) -> i128 {
        let mut e = 0i128;
        for k in 0..self.points {
            e += self.own_terms(k, x);
        }
        for &(k, m) in &self.edges {
            e += self.edge_terms(k, m, x);
        }
        e
    }

    /// Flow, smoothness, prior and `g` terms of trajectory `k`.
    fn own_terms(&self, k: usize, x: &[[i64; 2]]) -> i128 {
        let p = &self.params;
        let base = k * self.frames;
        let mut e = 0i128;
        for n in 0..self.frames {
            if !self.present(k, n) {
                continue;
            }
            let i = base + n;
            let x0 = self.x0[i].unwrap_or([0, 0]);
            for a in 0..2 {
                let d = i128::from(x[i][a] - x0[a]);
                e += i128::from(p.lambda3) * d * d;
                e += i128::from(p.lambda4) * 256 * i128::from(self.grad_g[i][a]) * d;
                if self.present(k, n + 1) {
                    let r = i128::from(x[i + 1][a] - x[i][a] - self.flow[i][a]);
                    e += i128::from(W_FLOW) * r * r;
                }
                if n >= 1 && self.present(k, n - 1) && self.present(k, n + 1) {
                    let s = i128::from(x[i - 1][a] - 2 * x[i][a] + x[i + 1][a]);
                    e += i128::from(p.lambda1) * s * s;
                }
            }
        }
        e
    }

    /// Rigidity terms of edge `(k, m)`.
    fn edge_terms(&self, k: usize, m: usize, x: &[[i64; 2]]) -> i128 {
        let (bk, bm) = (k * self.frames, m * self.frames);
        let mut e = 0i128;
        for n in 0..self.frames.saturating_sub(1) {
            if !(self.present(k, n)
                && self.present(k, n + 1)
                && self.present(m, n)
                && self.present(m, n + 1))
            {
                continue;
            }
            for a in 0..2 {
                let r = i128::from(
                    (x[bk + n + 1][a] - x[bk + n][a]) - (x[bm + n + 1][a] - x[bm + n][a]),
                );
                e += i128::from(self.params.lambda2) * r * r;
            }
        }
        e
    }

    /// Every term that involves trajectory `k`.
    fn terms_of(&self, k: usize, x: &[[i64; 2]]) -> i128 {
        let mut e = self.own_terms(k, x);
        for &m in &self.adj[k] {
            e += self.edge_terms(k, m, x);
        }
        e
    }

    /// `sweeps` passes of block Gauss–Seidel over the trajectories.
    pub fn gauss_seidel(&self, x: &mut [[i64; 2]], sweeps: usize) {
        let mut block = Vec::with_capacity(self.frames);
        let mut band = Band::with_capacity(self.frames);
        for _ in 0..sweeps {
            for k in 0..self.points {
                let before = self.terms_of(k, x);
                let base = k * self.frames;
                block.clear();
                block.extend_from_slice(&x[base..base + self.frames]);
                let mut n = 0;
                while n < self.frames {
                    if !self.present(k, n) {
                        n += 1;
                        continue;
                    }
                    let s = n;
                    while n < self.frames && self.present(k, n) {
                        n += 1;
                    }
                    for a in 0..2 {
                        self.solve_run(k, s, n, a, x, &mut band);
                        for (j, v) in band.x.iter().enumerate() {
                            x[base + s + j][a] = *v;
                        }
                    }
                }
                if self.terms_of(k, x) > before {
                    x[base..base + self.frames].copy_from_slice(&block);
                }
            }
        }
    }

    /// The exact minimiser over `x_{s..e, k}` (axis `a`), others fixed,
    /// into `band.x`.
    fn solve_run(&self, k: usize, s: usize, e: usize, a: usize, x: &[[i64; 2]], band: &mut Band) {
        let p = &self.params;
        let len = e - s;
        band.reset(len);
        let base = k * self.frames;
        for j in 0..len {
            let n = s + j;
            let i = base + n;
            let x0 = self.x0[i].map_or(0, |v| v[a]);
            band.d[j] += p.lambda3;
            // ∂/∂x of λ3 (x − x0)² + L x is 2λ3 (x − x0) + L: b = λ3 x0 − L/2.
            band.b[j] += p.lambda3 * x0 - p.lambda4 * 128 * self.grad_g[i][a];
            if j + 1 < len {
                // Transition n → n+1: flow and rigidity, c (Δx − t)².
                let mut c = W_FLOW;
                let mut r = W_FLOW * self.flow[i][a];
                for &m in &self.adj[k] {
                    if self.present(m, n) && self.present(m, n + 1) {
                        let bm = m * self.frames;
                        c += p.lambda2;
                        r += p.lambda2 * (x[bm + n + 1][a] - x[bm + n][a]);
                    }
                }
                band.d[j] += c;
                band.d[j + 1] += c;
                band.u1[j] -= c;
                band.b[j] -= r;
                band.b[j + 1] += r;
            }
            if j >= 1 && j + 1 < len {
                let l = p.lambda1;
                // (x_{j-1} − 2 x_j + x_{j+1})²: rows j-1, j, j+1.
                band.d[j - 1] += l;
                band.d[j] += 4 * l;
                band.d[j + 1] += l;
                band.u1[j - 1] -= 2 * l;
                band.u1[j] -= 2 * l;
                band.u2[j - 1] += l;
            }
        }
        band.solve();
    }

    /// `iters` steps of gradient descent with step `step_q24 / 2^24` (in
    /// units where the Hessian of `E` is in Q8 weights).
    pub fn gradient_descent(&self, x: &mut [[i64; 2]], iters: usize, step_q24: i64) {
        let mut grad = vec![[0i64; 2]; x.len()];
        for _ in 0..iters {
            self.gradient(x, &mut grad);
            for (xi, gi) in x.iter_mut().zip(&grad) {
                for a in 0..2 {
                    xi[a] -= (gi[a] * step_q24) >> STEP_BITS;
                }
            }
        }
    }

    /// `∂E/∂x / 2` into `grad`.
    fn gradient(&self, x: &[[i64; 2]], grad: &mut [[i64; 2]]) {
        let p = &self.params;
        grad.iter_mut().for_each(|g| *g = [0; 2]);
        for k in 0..self.points {
            let base = k * self.frames;
            for n in 0..self.frames {
                if !self.present(k, n) {
                    continue;
                }
                let i = base + n;
                let x0 = self.x0[i].unwrap_or([0, 0]);
                for a in 0..2 {
                    grad[i][a] +=
                        p.lambda3 * (x[i][a] - x0[a]) + p.lambda4 * 128 * self.grad_g[i][a];
                    if self.present(k, n + 1) {
                        let r = (W_FLOW) * (x[i + 1][a] - x[i][a] - self.flow[i][a]);
                        grad[i + 1][a] += r;
                        grad[i][a] -= r;
                    }
                    if n >= 1 && self.present(k, n - 1) && self.present(k, n + 1) {
                        let s = (p.lambda1) * (x[i - 1][a] - 2 * x[i][a] + x[i + 1][a]);
                        grad[i - 1][a] += s;
                        grad[i][a] -= 2 * s;
                        grad[i + 1][a] += s;
                    }
                }
            }
        }
        for &(k, m) in &self.edges {
            let (bk, bm) = (k * self.frames, m * self.frames);
            for n in 0..self.frames.saturating_sub(1) {
                if !(self.present(k, n)
                    && self.present(k, n + 1)
                    && self.present(m, n)
                    && self.present(m, n + 1))
                {
                    continue;
                }
                for a in 0..2 {
                    let r = p.lambda2
                        * ((x[bk + n + 1][a] - x[bk + n][a]) - (x[bm + n + 1][a] - x[bm + n][a]));
                    grad[bk + n + 1][a] += r;
                    grad[bk + n][a] -= r;
                    grad[bm + n + 1][a] -= r;
                    grad[bm + n][a] += r;
                }
            }
        }
    }
}

/// A symmetric pentadiagonal system `H x = b` (diagonal `d`, first and
/// second super-diagonals `u1`, `u2`; weights Q8, `b` in Q8 · Q8 px),
/// with its elimination buffers.
#[derive(Debug, Clone, Default)]
struct Band {
    d: Vec<i64>,
    u1: Vec<i64>,
    u2: Vec<i64>,
    b: Vec<i64>,
    l1: Vec<i64>,
    xs: Vec<i64>,
    x: Vec<i64>,
}

impl Band {
    fn with_capacity(n: usize) -> Self {
        let v = || Vec::with_capacity(n);
        Self {
            d: v(),
            u1: v(),
            u2: v(),
            b: v(),
            l1: v(),
            xs: v(),
            x: v(),
        }
    }

    fn reset(&mut self, n: usize) {
        for v in [
            &mut self.d,
            &mut self.u1,
            &mut self.u2,
            &mut self.b,
            &mut self.l1,
            &mut self.xs,
            &mut self.x,
        ] {
            v.clear();
            v.resize(n, 0);
        }
    }

    /// Banded elimination without pivoting (H is symmetric positive
    /// definite while λ3 > 0) with factors in Q.[`ELIM_BITS`]; `x` rounded
    /// to Q8 px. Magnitudes (weights < 2^14, `b` < 2^24): the products stay
    /// below 2^62.
    fn solve(&mut self) {
        const E: u32 = ELIM_BITS;
        let n = self.d.len();
        let (d, u1, u2, b, l1) = (
            &mut self.d,
            &mut self.u1,
            &self.u2,
            &mut self.b,
            &mut self.l1,
        );
        // d, u1, l1, b in Q.E; u2 is never updated and stays integral.
        for v in d.iter_mut().chain(u1.iter_mut()).chain(b.iter_mut()) {
            *v <<= E;
        }
        l1.copy_from_slice(u1);
        for i in 0..n {
            let piv = d[i].max(1);
            if i + 1 < n {
                let f = (l1[i] << E) / piv;
                d[i + 1] -= (f * u1[i]) >> E;
                if i + 2 < n {
                    u1[i + 1] -= f * u2[i];
                }
                b[i + 1] -= (f * b[i]) >> E;
            }
            if i + 2 < n {
                let f = (u2[i] << (2 * E)) / piv;
                l1[i + 1] -= (f * u1[i]) >> E;
                d[i + 2] -= f * u2[i];
                b[i + 2] -= (f * b[i]) >> E;
            }
        }
        // Back substitution with x in Q8 px << 8 for precision.
        let xs = &mut self.xs;
        for i in (0..n).rev() {
            let mut r = b[i] << 8;
            if i + 1 < n {
                r -= u1[i] * xs[i + 1];
            }
            if i + 2 < n {
                r -= (u2[i] << E) * xs[i + 2];
            }
            xs[i] = r / d[i].max(1);
        }
        for (o, v) in self.x.iter_mut().zip(xs.iter()) {
            *o = (v + 128) >> 8;
        }
    }
}

/// Central-difference gradient of `g` at the pixel nearest `p`, in `g`
/// units per pixel (halved sums of neighbours); 0 on the border and where
/// `g` is [`crate::pipeline::background::G_EMPTY`].
fn g_gradient(g: &[u16], w: usize, h: usize, p: Pt) -> [i64; 2] {
    let (x, y) = ((p.x + 8) >> 4, (p.y + 8) >> 4);
    let (Ok(x), Ok(y)) = (usize::try_from(x), usize::try_from(y)) else {
        return [0, 0];
    };
    if x == 0 || y == 0 || x + 1 >= w || y + 1 >= h {
        return [0, 0];
    }
    let at = |xx: usize, yy: usize| g[yy * w + xx];
    let empty = crate::pipeline::background::G_EMPTY;
    let v = [at(x - 1, y), at(x + 1, y), at(x, y - 1), at(x, y + 1)];
    if v.contains(&empty) {
        return [0, 0];
    }
    [
        (i64::from(v[1]) - i64::from(v[0])) / 2,
        (i64::from(v[3]) - i64::from(v[2])) / 2,
    ]
}

/// Delaunay edges of the trajectories' positions in `frame`, kept where
/// both ends lie on the same part.
fn delaunay_edges(trajs: &[Trajectory], frame: usize) -> Vec<(usize, usize)> {
    let idx: Vec<usize> = (0..trajs.len())
        .filter(|&k| trajs[k].points.get(frame).copied().flatten().is_some())
        .collect();
    let pts: Vec<delaunator::Point> = idx
        .iter()
        .filter_map(|&k| trajs[k].points[frame])
        .map(|p| delaunator::Point {
            x: f64::from(p.x),
            y: f64::from(p.y),
        })
        .collect();
    let tri = delaunator::triangulate(&pts);
    let mut edges = Vec::new();
    for t in tri.triangles.chunks_exact(3) {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            let (ka, kb) = (idx[a], idx[b]);
            if trajs[ka].seed.part == trajs[kb].seed.part {
                edges.push((ka.min(kb), ka.max(kb)));
            }
        }
    }
    edges.sort_unstable();
    edges.dedup();
    edges
}

#[cfg(test)]
#[path = "refine_tests.rs"]
mod tests;
