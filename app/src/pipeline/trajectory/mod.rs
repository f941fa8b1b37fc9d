//! Point trajectories, first stage (Lu & Jiang §2.2.2, Fig. 4): the
//! dynamic-programming error correction that gives every point its initial
//! trajectory from the associated parts and the flow, and the part
//! segments refined by the trajectories of their end points.
//!
//! # Points
//!
//! A point lives on one associated [`Part`] and is given by its *local*
//! coordinates in that part's frame: `u` along the segment (proximal = 0,
//! distal = 1, Q12) and `w` across it (signed distance, Q4 px, positive to
//! the left of proximal → distal). [`seed_points`] draws points on the
//! foreground of the first frame where the person is seen (a seeded
//! SplitMix64, so the same clip gives the same points) and hangs each on
//! the nearest part; [`end_point_seeds`] gives each part's two ends.
//!
//! # The trellis of Fig. 4
//!
//! In frame `n` a point has up to `S + 1` candidate positions (`S` =
//! [`TrajParams::steps`]): slot 0 is where the part detection of frame `n`
//! puts it (the white nodes), slot `s ≥ 1` is the detection of frame
//! `n − s` carried `s` frames by the flow (blue nodes for `s = 1`, red for
//! more). An edge joins every candidate of frame `n` to every candidate of
//! frame `n + 1` and weighs their Euclidean distance (integer square root of
//! Q4 squared distances); the trajectory is the shortest path, found by DP
//! over `(S + 1)` states per frame. A wrong jump of the detection in a few
//! frames is bypassed through the predictions; a run of up to `S` bad or
//! missing detections is bridged. A frame with no candidate at all (the
//! part missing for more than `S` frames) ends the path, and a new one
//! starts at the next detection (the person left and came back).
//!
//! # Weighing the flow against the detections (choice)
//!
//! The paper's shortest path and its energy trust the flow: a path that
//! follows the flow is short, and the flow-fit term outweighs the prior
//! (λ3 = 1/8). That is right where the flow is exact and the detections
//! noisy, and wrong where a trained network localises a wrist to a pixel
//! while the stored 8-px flow sees a fifth of its motion: the shortest
//! path then cuts every turn of a fast limb short through the lagging
//! predictions, and the refinement pulls it further (jumping_jacks_a's
//! wrists fell from 0.93/0.99 to 0.45/0.56 PCK). [`track_points`] therefore
//! first estimates the clip's detection noise `σ_d` and flow error `σ_f`
//! from the detections' own flow residuals ([`noise_levels`]: a random
//! walk driven by the flow, observed with noise, gives residuals whose
//! lag-1 covariance is `−σ_d²`), then makes each prediction step cost
//! `3 σ_f` in the DP (a detection is bypassed only when the detour it
//! forces is longer than the flow's own error explains) and sets λ3 to
//! `σ_f² / σ_d²` (the MAP weight of that model; never below the pinned
//! λ3, at most 16). With an exact flow `σ_f ≈ 0` and the paper's
//! behaviour is unchanged ([`TrajParams::adaptive`] off gives it
//! exactly).
//!
//! The energy refinement of §2.2.2 (flow fit, λ1 smoothness, λ2 Delaunay
//! rigidity, λ3 prior, λ4 `g`) is in [`refine`], which pins the discrete
//! energy and its weights.
//!
//! # Refined parts
//!
//! [`refine_parts`] runs the DP for the two end points of every part, then
//! the energy refinement, and returns the segments between them; frames
//! where the part was missing but a prediction bridges the gap get a
//! segment too. These are the parts the pipeline reports (`parts` in
//! report.json) and measures the physio numbers on. On the synthetic clips of `tests/tests/associate.rs`
//! (seeds 2–3, noisy candidates, exact skeleton flow) the mean PCK@0.2 goes
//! from 0.829 (association) to 0.942 (DP trajectories) and 0.943
//! (refined). Through the whole pipeline (landmark detector, recorder
//! flow; `cargo run --release -p kinogram-sim --example assoc_vs_raw`),
//! raw → associated → refined: jumping_jacks_a 0.995 / 0.995 / 0.995
//! (0.948 refined before the noise weighting), taiji_hybrik 0.990 / 0.990
//! / 0.991 (0.953), bicep_curl 0.981 / 0.981 / 0.983 (0.998),
//! jhmdb_catch_goalkeeping 0.430 / 0.468 / 0.485 (0.285, raw 0.352),
//! davis_dance-twirl 0.357 / 0.354 / 0.358 (0.223; before the landmark
//! detector's second look at a jump 0.264 / 0.256 / 0.262, below raw);
//! synthetic seeds 1–2, six exercises × front/side: mean 0.916 / 0.917 /
//! 0.924 (seed 1 alone 0.901 / 0.902 / 0.910), refined at or above raw on
//! all 24 (seed 1 alone, before the noise weighting: mean 0.923 but two
//! below raw). The
//! estimates on the real clips: `σ_d` 0.7–2.6 px, `σ_f` 3.2–5.5 px.
//!
//! Integer only; each DP is linear in frames, `O(N · (S + 1)²)`.

pub mod refine;

use super::clip::{ClipMotion, ClipWindow};
use super::depict::PartPoints;
use super::parts::{FrameTrack, Part, PartSeg, Pt, COORD_ONE};
use super::rng::SplitMix64;

/// Q12: `u = 1` (the distal end).
pub const U_ONE: i32 = 1 << 12;
/// Largest number of prediction steps.
pub const MAX_STEPS: usize = 8;

/// Parameters of the initial trajectories.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrajParams {
    /// Prediction steps `S` (1..=[`MAX_STEPS`]): how many frames back a
    /// detection is carried by the flow.
    pub steps: usize,
    /// Block Gauss–Seidel sweeps of the energy refinement in
    /// [`track_points`] (0: the DP trajectories as they are). Three by
    /// default: on the refinement bench three sweeps already end below the
    /// energy of 1000 gradient steps (see [`refine`]), and each further
    /// sweep costs as much as the first.
    pub sweeps: usize,
    /// Weights of the refinement energy.
    pub energy: refine::RefineParams,
    /// Weigh the flow against the detections by the clip's own noise
    /// levels ([`NoiseLevels`]) in [`track_points`]: a prediction-node
    /// cost in the DP and a larger λ3 where the flow is the worse of the
    /// two. Off: the DP is the plain shortest path and λ3 is
    /// `energy.lambda3`.
    pub adaptive: bool,
}

impl Default for TrajParams {
    fn default() -> Self {
        Self {
            steps: 3,
            sweeps: 3,
            energy: refine::RefineParams::default(),
            adaptive: true,
        }
    }
}

/// A point on a part, in the part's local frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PointSeed {
    /// The part it lives on.
    pub part: Part,
    /// Along the segment, Q12 (0 = proximal, [`U_ONE`] = distal).
    pub u: i32,
    /// Across the segment, Q4 px, positive to the left of proximal → distal.
    pub w: i32,
}

/// One point's trajectory: a position per frame, `None` where the point is
/// not tracked (before its part is first seen, or in a long gap).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Trajectory {
    /// Where the point was seeded.
    pub seed: PointSeed,
    /// One entry per frame.
    pub points: Vec<Option<Pt>>,
}

/// Integer square root of a non-negative `i64`.
#[inline]
fn isqrt(x: i64) -> i64 {
    i64::try_from(u64::try_from(x).unwrap_or(0).isqrt()).unwrap_or(i64::MAX)
}

/// Where `seed` lies on the segment `(a, b)`.
pub fn place(seed: &PointSeed, a: Pt, b: Pt) -> Pt {
    let (dx, dy) = (i64::from(b.x - a.x), i64::from(b.y - a.y));
    let len = isqrt(dx * dx + dy * dy).max(1);
    let (u, w) = (i64::from(seed.u), i64::from(seed.w));
    // Left normal of (dx, dy) in image coordinates (y down): (dy, -dx).
    let x = i64::from(a.x) + ((u * dx) >> 12) + w * dy / len;
    let y = i64::from(a.y) + ((u * dy) >> 12) - w * dx / len;
    Pt::new(
        i32::try_from(x).unwrap_or(a.x),
        i32::try_from(y).unwrap_or(a.y),
    )
}

/// The local coordinates of `p` on segment `(a, b)` (`u` clamped to
/// `[−1, 2]`).
pub fn local(p: Pt, a: Pt, b: Pt) -> (i32, i32) {
    let (dx, dy) = (i64::from(b.x - a.x), i64::from(b.y - a.y));
    let (px, py) = (i64::from(p.x - a.x), i64::from(p.y - a.y));
    let len2 = (dx * dx + dy * dy).max(1);
    let len = isqrt(len2).max(1);
    let u = ((px * dx + py * dy) << 12) / len2;
    let w = (px * dy - py * dx) / len;
    (
        i32::try_from(u.clamp(-i64::from(U_ONE), 2 * i64::from(U_ONE))).unwrap_or(0),
        i32::try_from(w).unwrap_or(0),
    )
}

/// Squared distance from `p` to segment `(a, b)`, Q8.
fn seg_dist2(p: Pt, a: Pt, b: Pt) -> i64 {
    let (dx, dy) = (i64::from(b.x - a.x), i64::from(b.y - a.y));
    let (px, py) = (i64::from(p.x - a.x), i64::from(p.y - a.y));
    let len2 = dx * dx + dy * dy;
    if len2 == 0 {
        return px * px + py * py;
    }
    let t = (px * dx + py * dy).clamp(0, len2);
    let (qx, qy) = (px * len2 - t * dx, py * len2 - t * dy);
    // |q|² / len2², kept in range by dividing first.
    let (qx, qy) = (qx / len2, qy / len2);
    qx * qx + qy * qy
}

/// The two ends of every part: 20 seeds.
pub fn end_point_seeds() -> Vec<PointSeed> {
    Part::ALL
        .iter()
        .flat_map(|&part| [0, U_ONE].map(|u| PointSeed { part, u, w: 0 }))
        .collect()
}

/// The frame points are seeded in: the first with an associated torso
/// whose middle lies on the foreground (the person is seen there and the
/// mask agrees), else the first with a torso at all. Under a panning
/// camera the mask can sit on the background while the detector already
/// has the person (jhmdb_catch_goalkeeping's frames 0–11, where seeding
/// in frame 0 hung no point on any part).
pub fn seed_frame<M: ClipMotion + ?Sized>(tracks: &[FrameTrack], motion: &M) -> Option<usize> {
    let torso = |m: usize| tracks[m][Part::Torso.index()];
    let first = (0..tracks.len()).find(|&m| torso(m).is_some())?;
    let on_mask = (first..tracks.len()).find(|&m| {
        torso(m).is_some_and(|(a, b)| {
            let c = |v: i32| usize::try_from(v.div_euclid(COORD_ONE)).ok();
            match (c((a.x + b.x) / 2), c((a.y + b.y) / 2)) {
                (Some(x), Some(y)) => {
                    let (w, h) = motion.size();
                    x < w && y < h && motion.is_foreground(m, x, y)
                }
                _ => false,
            }
        })
    });
    Some(on_mask.unwrap_or(first))
}

/// Up to `count` points on the foreground of the [`seed_frame`], each hung
/// on the nearest part of that frame; drawn by
/// a SplitMix64 seeded with `seed` (at most `64 · count` draws). "On the
/// person" is the foreground within a quarter of the torso's length of a
/// part (about half a body's width): a mask that also holds a shadow, a
/// moved chair or, under a panning camera, the wall would otherwise hang
/// points on the nearest limb from far away.
pub fn seed_points<M: ClipMotion + ?Sized>(
    tracks: &[FrameTrack],
    motion: &M,
    count: usize,
    seed: u64,
) -> Vec<PointSeed> {
    let Some(first) = seed_frame(tracks, motion) else {
        return Vec::new();
    };
    let (w, h) = motion.size();
    let mut rng = SplitMix64::new(seed);
    let mut out = Vec::with_capacity(count);
    if w == 0 || h == 0 {
        return out;
    }
    let (wu, hu) = (u64::try_from(w).unwrap_or(1), u64::try_from(h).unwrap_or(1));
    let reach2 = tracks[first][Part::Torso.index()].map_or(0, |(a, b)| {
        let (dx, dy) = (i64::from(b.x - a.x), i64::from(b.y - a.y));
        (dx * dx + dy * dy) / 16
    });
    let reach2 = reach2.max(i64::from(2 * COORD_ONE) * i64::from(2 * COORD_ONE));
    for _ in 0..count.saturating_mul(64) {
        if out.len() == count {
            break;
        }
        let r = rng.next_u64();
        let (x, y) = (
            usize::try_from(r % wu).unwrap_or(0),
            usize::try_from((r >> 32) % hu).unwrap_or(0),
        );
        if !motion.is_foreground(first, x, y) {
            continue;
        }
        let p = Pt::px(i32::try_from(x).unwrap_or(0), i32::try_from(y).unwrap_or(0));
        let best = Part::ALL
            .iter()
            .filter_map(|&part| {
                let (a, b) = tracks[first][part.index()]?;
                Some((seg_dist2(p, a, b), part, a, b))
            })
            .min_by_key(|c| c.0)
            .filter(|c| c.0 <= reach2);
        if let Some((_, part, a, b)) = best {
            let (u, wv) = local(p, a, b);
            out.push(PointSeed { part, u, w: wv });
        }
    }
    out
}

/// Residual components are clamped to this (Q4, 48 px), so one wild
/// detection cannot dominate the noise estimate.
const RESIDUAL_CAP: i64 = 48 * 16;
/// Smallest detection-noise variance (Q8 = Q4², per point and both axes:
/// 0.5 px per axis).
const MIN_DET_VAR: i64 = 2 * 8 * 8;
/// Prediction-node cost per step, in units of the flow's error σ_f.
const PRED_SIGMAS: i64 = 3;
/// Largest prediction-node cost per step (Q4, 64 px).
const MAX_PRED_COST: i64 = 64 * 16;
/// Largest adaptive λ3 (Q8, 16.0: the banded solve's weights stay below
/// 2^14).
const MAX_LAMBDA3: i64 = 16 * 256;

/// A clip's detection and flow noise, estimated from the detections
/// themselves (see [`noise_levels`]). Variances in Q8 (Q4 pixels squared),
/// summed over both axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NoiseLevels {
    /// Variance of a detection around the true position, `σ_d²`.
    pub detection: i64,
    /// Variance of one frame's flow error, `σ_f²`.
    pub flow: i64,
}

impl NoiseLevels {
    /// Cost of one prediction step in the DP (Q4 px): `3 σ_f`, at most
    /// 64 px. A detection is bypassed when the detour it forces is longer
    /// than what the flow's own error explains.
    pub fn prediction_cost(&self) -> i64 {
        (PRED_SIGMAS * isqrt(self.flow)).min(MAX_PRED_COST)
    }

    /// λ3 (Q8) for the refinement: the flow term has weight 1, so the
    /// prior's weight is `σ_f² / σ_d²` (the MAP weights of a random walk
    /// driven by the flow and observed by the detections), at least
    /// `floor`, at most 16.
    pub fn prior_weight(&self, floor: i64) -> i64 {
        let r = (256 * i128::from(self.flow)) / i128::from(self.detection.max(1));
        i64::try_from(r.min(i128::from(MAX_LAMBDA3)))
            .unwrap_or(MAX_LAMBDA3)
            .max(floor)
    }
}

/// Estimates [`NoiseLevels`] from the flow residuals of `seeds` placed on
/// `tracks`: `r_n = d_{n+1} − d_n − f_n(d_n)` for the detections `d` of
/// consecutive frames. With detections `d_n = x_n + v_n` (noise `σ_d`)
/// and true motion `x_{n+1} = x_n + f_n + w_n` (flow error `σ_f`),
/// `E[r_n²] = 2σ_d² + σ_f²` and `E[r_n · r_{n+1}] = −σ_d²` (the shared
/// `v_{n+1}`), so `σ_d² = −mean(r_n · r_{n+1})` (at least 0.5 px per
/// axis) and `σ_f² = mean(r²) − 2σ_d²` (at least 0). A flow that lags a
/// fast limb gives residuals of one sign for several frames: `σ_d²` falls
/// to its floor and `σ_f²` is large. Integer only; linear in frames.
pub fn noise_levels<M: ClipMotion + ?Sized>(
    seeds: &[PointSeed],
    tracks: &[FrameTrack],
    motion: &M,
) -> NoiseLevels {
    let (mut v, mut nv, mut c, mut nc) = (0i64, 0i64, 0i64, 0i64);
    for seed in seeds {
        let mut prev: Option<[i64; 2]> = None;
        for m in 0..tracks.len().saturating_sub(1) {
            let at = |k: usize| tracks[k][seed.part.index()].map(|(a, b)| place(seed, a, b));
            let (Some(d0), Some(d1)) = (at(m), at(m + 1)) else {
                prev = None;
                continue;
            };
            let f = motion.flow(m, d0);
            let r = [
                i64::from(d1.x) - i64::from(d0.x) - i64::from(f.x),
                i64::from(d1.y) - i64::from(d0.y) - i64::from(f.y),
            ]
            .map(|x| x.clamp(-RESIDUAL_CAP, RESIDUAL_CAP));
            v += r[0] * r[0] + r[1] * r[1];
            nv += 1;
            if let Some(p) = prev {
                c += p[0] * r[0] + p[1] * r[1];
                nc += 1;
            }
            prev = Some(r);
        }
    }
    if nv == 0 {
        return NoiseLevels {
            detection: MIN_DET_VAR,
            flow: 0,
        };
    }
    let detection = if nc == 0 { 0 } else { -c / nc }.max(MIN_DET_VAR);
    let flow = (v / nv - 2 * detection).max(0);
    NoiseLevels { detection, flow }
}

/// The DP of Fig. 4 for many points; buffers are sized once and reused.
#[derive(Debug, Clone)]
pub struct TrajectoryDp {
    params: TrajParams,
    /// Cost of each prediction step of a candidate (Q4 px; 0: the plain
    /// shortest path).
    pred_cost: i64,
    /// Per frame, the `S + 1` candidates.
    cands: Vec<[Option<Pt>; MAX_STEPS + 1]>,
    /// Per frame, the best predecessor slot of each slot.
    bp: Vec<[u8; MAX_STEPS + 1]>,
}

impl TrajectoryDp {
    /// A DP with room for `frames` frames.
    pub fn new(params: TrajParams, frames: usize) -> Self {
        let steps = params.steps.clamp(1, MAX_STEPS);
        Self {
            params: TrajParams { steps, ..params },
            pred_cost: 0,
            cands: Vec::with_capacity(frames),
            bp: Vec::with_capacity(frames),
        }
    }

    /// The same DP where a candidate predicted `s` frames by the flow
    /// costs `s · cost` (Q4 px) on top of the path length
    /// ([`NoiseLevels::prediction_cost`]).
    pub fn with_prediction_cost(mut self, cost: i64) -> Self {
        self.pred_cost = cost.max(0);
        self
    }

    /// The initial trajectory of `seed` over the clip.
    pub fn run<M: ClipMotion + ?Sized>(
        &mut self,
        seed: &PointSeed,
        tracks: &[FrameTrack],
        motion: &M,
    ) -> Trajectory {
        let n = tracks.len();
        let s_max = self.params.steps;
        self.cands.clear();
        for (m, tr) in tracks.iter().enumerate() {
            let mut c = [None; MAX_STEPS + 1];
            c[0] = tr[seed.part.index()].map(|(a, b)| place(seed, a, b));
            if m > 0 {
                let prev = self.cands[m - 1];
                for s in 1..=s_max {
                    c[s] = prev[s - 1].map(|p| {
                        let f = motion.flow(m - 1, p);
                        Pt::new(p.x.saturating_add(f.x), p.y.saturating_add(f.y))
                    });
                }
            }
            self.cands.push(c);
        }
        let mut points = vec![None; n];
        // Independent pieces between frames without any candidate.
        let mut m = 0;
        while m < n {
            if self.cands[m].iter().all(Option::is_none) {
                m += 1;
                continue;
            }
            let start = m;
            while m < n && self.cands[m].iter().any(Option::is_some) {
                m += 1;
            }
            self.solve_piece(start, m, &mut points);
        }
        Trajectory {
            seed: *seed,
            points,
        }
    }

    /// Shortest path over frames `start..end` (every frame has a candidate).
    fn solve_piece(&mut self, start: usize, end: usize, out: &mut [Option<Pt>]) {
        const UNREACHED: i64 = i64::MAX / 4;
        let ns = self.params.steps + 1;
        self.bp.clear();
        self.bp.resize(end - start, [0; MAX_STEPS + 1]);
        let mut cost = [UNREACHED; MAX_STEPS + 1];
        let node = |j: usize| self.pred_cost * i64::try_from(j).unwrap_or(0);
        for (j, (c, cand)) in cost.iter_mut().zip(&self.cands[start]).take(ns).enumerate() {
            if cand.is_some() {
                *c = node(j);
            }
        }
        for m in start + 1..end {
            let (prev, cur) = (self.cands[m - 1], self.cands[m]);
            let mut next = [UNREACHED; MAX_STEPS + 1];
            for j in 0..ns {
                let Some(q) = cur[j] else { continue };
                for i in 0..ns {
                    let Some(p) = prev[i] else { continue };
                    if cost[i] >= UNREACHED {
                        continue;
                    }
                    let c = cost[i] + isqrt(p.dist2(q)) + node(j);
                    if c < next[j] {
                        next[j] = c;
                        self.bp[m - start][j] = u8::try_from(i).unwrap_or(0);
                    }
                }
            }
            cost = next;
        }
        let mut s = (0..ns).min_by_key(|&s| (cost[s], s)).unwrap_or(0);
        for m in (start..end).rev() {
            out[m] = self.cands[m][s];
            s = usize::from(self.bp[m - start][s]);
        }
    }
}

/// Up to `per_part` points on each part: drawn on the foreground of the
/// [`seed_frame`] (as [`seed_points`], SplitMix64
/// seeded with `seed`, at most `640 · per_part` draws), hung on the nearest
/// part, and kept only on the **distal half** of that part (`u ≥ ½`) until
/// the part has `per_part` of them.
///
/// The distal half is a choice where the paper is vague (its clusters are
/// all of a part's points): the mean of the whole part sits at its middle,
/// so a thigh's arrow in a side-view squat followed the hip's drop rather
/// than the knee's path; the distal half shows where the part's end goes —
/// the hand, the foot, the knee, the hips for the trunk — as the stand-in
/// samples of [`crate::pipeline::depict`] do.
pub fn distal_points<M: ClipMotion + ?Sized>(
    tracks: &[FrameTrack],
    motion: &M,
    per_part: usize,
    seed: u64,
) -> Vec<PointSeed> {
    let mut out = Vec::with_capacity(per_part * Part::ALL.len());
    let mut have = [0usize; 10];
    let draws = seed_points(tracks, motion, per_part.saturating_mul(10 * 64), seed);
    for p in draws {
        let k = p.part.index();
        if p.u >= U_ONE / 2 && have[k] < per_part {
            have[k] += 1;
            out.push(p);
        }
    }
    out
}

/// The trajectories of `seeds` over the clip (§2.2.2): the DP of Fig. 4 for
/// each, then `params.sweeps` sweeps of the energy refinement
/// ([`refine::Refinement`]: Delaunay rigidity between points of one part,
/// triangulated in the first frame with a torso).
pub fn track_points<M: ClipMotion + ?Sized>(
    seeds: &[PointSeed],
    tracks: &[FrameTrack],
    motion: &M,
    params: TrajParams,
) -> Vec<Trajectory> {
    let mut energy = params.energy;
    let mut dp = TrajectoryDp::new(params, tracks.len());
    if params.adaptive {
        let noise = noise_levels(seeds, tracks, motion);
        dp = dp.with_prediction_cost(noise.prediction_cost());
        energy.lambda3 = noise.prior_weight(energy.lambda3);
    }
    let trajs: Vec<Trajectory> = seeds.iter().map(|s| dp.run(s, tracks, motion)).collect();
    if params.sweeps == 0 || trajs.is_empty() {
        return trajs;
    }
    let Some(first) = tracks.iter().position(|t| t[Part::Torso.index()].is_some()) else {
        return trajs;
    };
    let r = refine::Refinement::new(&trajs, motion, first, energy);
    let mut x = r.initial();
    r.gauss_seidel(&mut x, params.sweeps);
    r.to_trajectories(&x, &trajs)
}

/// Parts refined by the trajectories of their end points
/// ([`end_point_seeds`] through [`track_points`]): the segment between
/// the two ends of each part, per frame.
pub fn refine_parts<M: ClipMotion + ?Sized>(
    tracks: &[FrameTrack],
    motion: &M,
    params: TrajParams,
) -> Vec<FrameTrack> {
    let trajs = track_points(&end_point_seeds(), tracks, motion, params);
    let mut out: Vec<FrameTrack> = vec![[None; 10]; tracks.len()];
    for (pi, part) in Part::ALL.iter().enumerate() {
        let (a, b) = (&trajs[2 * pi], &trajs[2 * pi + 1]);
        for (m, o) in out.iter_mut().enumerate() {
            let seg: PartSeg = match (a.points[m], b.points[m]) {
                (Some(p), Some(d)) => Some((p, d)),
                _ => None,
            };
            o[part.index()] = seg;
        }
    }
    out
}

/// Point trajectories of a whole clip for the cards (§2.2.2's trajectory
/// clusters, read by §2.3's arrows and particles): one block per
/// sub-action, each with its own points seeded on the distal halves of the
/// parts at the sub-action's first frame with an associated torso
/// ([`distal_points`]), tracked through the sub-action only
/// ([`track_points`] on a [`ClipWindow`]).
///
/// Per sub-action rather than over the whole clip (a choice; the paper
/// seeds once): a card only reads its own sub-action, points seeded at its
/// start are on the person when it starts, and the refinement's working
/// memory (about 100 B per point and frame) is bounded by the longest
/// sub-action instead of the recording. Kept: 12 B per point and frame.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ClipPoints {
    blocks: Vec<PointBlock>,
    /// Per part, the most points any block has.
    max_count: [usize; 10],
}

/// The points of one sub-action.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PointBlock {
    /// The sub-action's first frame; point positions are indexed from it.
    pub start: usize,
    /// Its length in frames.
    pub len: usize,
    /// The trajectories, `len` positions each.
    pub trajectories: Vec<Trajectory>,
    /// Per part, the indices of its trajectories.
    by_part: [Vec<usize>; 10],
}

impl ClipPoints {
    /// Tracks `per_part` points per part through each range of `segments`
    /// (in order, not overlapping), over the associated `tracks` and
    /// `motion` of the clip.
    pub fn track<M: ClipMotion + ?Sized>(
        tracks: &[FrameTrack],
        motion: &M,
        segments: &[core::ops::Range<usize>],
        per_part: usize,
        params: TrajParams,
    ) -> Self {
        let mut out = Self::default();
        for r in segments {
            let (s, e) = (r.start.min(tracks.len()), r.end.min(tracks.len()));
            if e <= s {
                continue;
            }
            let window = ClipWindow::new(motion, s, e - s);
            let local = &tracks[s..e];
            let seed = 0x6B69_6E6F_u64 ^ u64::try_from(s).unwrap_or(0);
            let seeds = distal_points(local, &window, per_part, seed);
            let trajectories = track_points(&seeds, local, &window, params);
            let mut by_part: [Vec<usize>; 10] = Default::default();
            for (k, t) in trajectories.iter().enumerate() {
                by_part[t.seed.part.index()].push(k);
            }
            for (m, b) in out.max_count.iter_mut().zip(&by_part) {
                *m = (*m).max(b.len());
            }
            out.blocks.push(PointBlock {
                start: s,
                len: e - s,
                trajectories,
                by_part,
            });
        }
        out
    }

    /// The blocks, one per sub-action, in order.
    pub fn blocks(&self) -> &[PointBlock] {
        &self.blocks
    }

    /// The block holding frame `t`.
    fn block_at(&self, t: usize) -> Option<&PointBlock> {
        let i = self.blocks.partition_point(|b| b.start + b.len <= t);
        self.blocks.get(i).filter(|b| b.start <= t)
    }
}

impl PartPoints for ClipPoints {
    fn count(&self, part: Part) -> usize {
        self.max_count[part.index()]
    }

    fn point(&self, part: Part, k: usize, t: usize) -> Option<Pt> {
        let b = self.block_at(t)?;
        let &i = b.by_part[part.index()].get(k)?;
        *b.trajectories[i].points.get(t - b.start)?
    }
}

#[cfg(test)]
mod tests;
