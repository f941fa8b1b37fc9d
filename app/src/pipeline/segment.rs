//! Sub-action segmentation by streamline matching (§2.1 of Lu & Jiang).
//!
//! Each frame seeds points on a jittered grid (a seeded deterministic
//! generator per frame), follows each through the motion field for `L`
//! frames (15, as in the paper), shifts the streamline to start at the origin,
//! projects it to xy and flattens its `L` points into one unit vector of `2L`
//! components. The distance between the sets `F` and `G` of two successive
//! instants is the paper's equation
//!
//! ```text
//! d(F, G) = 1/N Σ_n min_m acos(v_nᵀ u_m) + 1/M Σ_m min_n acos(u_mᵀ v_n)
//! ```
//!
//! computed in integers: unit vectors in Q14, angles in Q12 radians from the
//! chord identity `θ = 2·asin(|u − v| / 2)` with a table (exact to ±1 LSB,
//! and well conditioned near 0 and π where a plain `acos` table is not).
//! The distances over time form the segmentation curve; after a low-pass
//! filter its local maxima above a threshold that adapts to the clip are the
//! sub-action boundaries.
//!
//! Choices the paper leaves open:
//!
//! - **Stillness.** A still streamline has no direction, so its unit vector
//!   would be noise. A streamline is *still* when its speed at its centre
//!   (the displacement over the two steps around point `L/2`) is below an
//!   absolute floor ([`SegmentParams::still_speed_q8`]), or below 1 % of its
//!   own fastest step (so every point of a rigid limb flips at the same
//!   frame, whatever its distance from the joint), or below 25 % of the set's
//!   fast level (the flow bleeds a limb's motion into the still surroundings,
//!   weaker with distance; this keeps that halo out). Two still streamlines
//!   are at distance 0, a still and a moving one at
//!   [`SegmentParams::still_distance`], two moving ones at their angle.
//! - **The census.** Min-matching alone hides a stop: the streamlines still
//!   moving cover the ones that stopped, so the start and end of a pause
//!   barely show in `d`. The curve therefore adds a census term: the step in
//!   the fraction of moving streamlines between the
//!   [`CurveParams::census_window`] sets before and after, worth
//!   `still_distance` for the whole population (a window, because the
//!   fraction of a random seeding is noisy).
//! - **Camera motion.** A hand-held camera moves the whole background. The
//!   streamline *shape* is built from the field minus its global motion (the
//!   per-axis median over a fixed grid of samples), while the point itself
//!   follows the raw field, so the person's motion is measured relative to
//!   the scene.
//! - **Alignment.** `F_s` is the set seeded at frame `s`; it is complete once
//!   the field from frame `s + L − 1` to `s + L` is known. The shape value
//!   `r[s] = d(F_{s−1}, F_s)` belongs to frame `s + L/2`, the centre of the
//!   streamlines, where a reversal's turning point sits. A motion that starts
//!   from rest is seen by the stillness test only a few frames after it
//!   starts (its speed grows from zero), and one that comes to rest a few
//!   frames before it ends, so a census rise is placed
//!   [`CurveParams::onset_shift`] frames before the centre of the first
//!   moving set and a fall [`CurveParams::offset_shift`] after the first
//!   still one; both are calibrated on synthetic clips by
//!   `simulator/examples/calibrate_segmentation.rs` (0 and +3 at 25 fps).
//!   Frames whose value is not defined — the first `L/2 + 1` and the last
//!   `L − L/2` — get 0, so no boundary is found there: a clip must be longer
//!   than `L + 2` frames to be segmented at all.
//!
//! - **Motion energy.** Boundaries are placed on a per-frame motion energy
//!   from the same streamlines ([`StreamlineTracker::centre_energy`]): per
//!   set, the mean excess of each seed's centre speed over a noise floor,
//!   twice the set's 25th-percentile centre speed ([`Energy::Excess`]). The
//!   flow noise of a still background (sensor noise, a shaken camera) adds
//!   to a plain mean speed ([`Energy::Mean`]) on every frame — a rest then
//!   looks half as fast as the motion — but hardly to the excess (a rest at
//!   a fifth of the motion's level). The floor is a low percentile, not the
//!   median, because a person close to the camera covers most seeds: with
//!   the median, the person's own speed set the floor and the energy of a
//!   real jumping-jack clip lost its reversals.
//! - **Where a boundary sits.** Every sub-action boundary is a speed minimum
//!   (a reversal, or the edge of a pause). After peak picking, each boundary
//!   moves to the nearest frame within [`CurveParams::refine_radius`] whose
//!   energy is near the window's low ([`refine`]). A boundary between a
//!   rest and a motion then moves to where the motion's speed extrapolates
//!   to the rest level ([`extrapolate_edges`]): movements from rest follow
//!   the minimum-jerk profile closely, whose speed grows as `(t − t₀)²`, so
//!   the square root of the speed is a line through the onset `t₀`, fitted
//!   on the edge between 20 % and 50 % of the way to the motion's peak. The
//!   first frames of a motion are below the flow's noise, and a motion
//!   foreshortened toward the camera (a front-view squat leaving the
//!   standing pose) shows almost no image motion for its first 4–5 frames;
//!   the line recovers most of that (squat onsets from +5 to within ±2).
//! - **Peaks in the middle of a motion.** A foreshortened motion (a
//!   front-view curl) turns its streamlines' direction part-way through a
//!   move, which the shape term reports as a peak. A boundary whose energy
//!   after refinement is above [`CurveParams::reject_percent`] of the
//!   highest energy within [`CurveParams::reject_radius`] frames is not at a
//!   rest or a reversal and is dropped; two that refine to within the peak
//!   picker's minimum gap merge into the slower one. The calibration's
//!   search keeps the threshold at 60 % or more: the generator holds still
//!   at every reversal, real motion turns without a hold, so a lower one
//!   would fit the generator rather than the motion.
//! - **Which energy.** [`person_speed`] measures the person's speed from the
//!   recorder's stored flow grid and foreground mask (relative to the
//!   camera, above a noise floor); the calibration tries it beside the
//!   tracker's energies (mean and excess, each raw or low-passed by
//!   [`smooth_121`]) and the raw excess wins, so [`crate::summarize`]
//!   refines on it.
//!
//! Calibrated on synthetic clips of seeds 1 and 2
//! (`cargo run --release -p kinogram-sim --example calibrate_segmentation`,
//! mean F1 0.802 there, from 0.742 with the previous design), measured on
//! seed 0 (`bench/segmentation.sh`): boundary F1 at 0.1 s mean 0.91
//! (arm-raise 0.89, bicep-curl 0.58, squat 1.00, jumping-jack 1.00,
//! knee-raise 1.00, side-bend 1.00); with `--noise 4 --shake 2` mean 0.73
//! (0.89, 0.64, 0.50, 0.92, 0.67, 0.75); on the five shared real clips mean
//! 0.54 (bicep_curl 0.80, davis 0.33, jhmdb 0.00, jumping_jacks_a 1.00,
//! taiji 0.57) against an even-spacing chance level of 0.38 and the float
//! reference's 0.67. Seed 3 (`bench/segmentation.sh 3`): mean 0.95 clean
//! (0.96, 0.92, 0.92, 1.00, 1.00, 0.92), 0.76 noisy (0.96, 0.74, 0.42,
//! 0.92, 0.75, 0.75). `... -- ablate DIR FPS` shows each stage's share on
//! one clip folder. Front-view curls stay weakest: the forearm turns toward
//! the camera near the top, so the image motion stops 5–9 frames before
//! the movement does and the hold at the top looks that much wider, which
//! no estimate from image speed recovers; noisy squats lose the
//! extrapolated onsets, whose first frames drown in the flow noise.

use crate::pipeline::clip::ClipMotion;
use crate::pipeline::flow::FlowField;
use crate::pipeline::fx::Px;
use crate::pipeline::parts::{Pt, COORD_ONE};
use crate::pipeline::rng::SplitMix64;
use crate::summarize::Segment;

/// Q12 radians: 4096 = 1 rad.
pub const ANGLE_ONE: u32 = 4096;
/// π in Q12 radians (3.14159… × 4096 = 12867.96).
pub const ANGLE_PI: u32 = 12868;
/// Unit length of a feature component: Q14.
const UNIT: i64 = 1 << 14;

/// A motion field between two consecutive frames.
pub trait MotionField {
    /// Displacement `(dx, dy)` in 1/256 px of the point `(x, y)`, given in
    /// 1/256 px of the working frame: the point moves to `(x + dx, y + dy)`.
    fn displacement_q8(&self, x_q8: i32, y_q8: i32) -> (i32, i32);
}

impl MotionField for FlowField {
    fn displacement_q8(&self, x_q8: i32, y_q8: i32) -> (i32, i32) {
        // Q8 position -> Px (Q16); Flow is Q6 -> Q8.
        let f = self.sample(
            Px::from_bits(x_q8.saturating_mul(256)),
            Px::from_bits(y_q8.saturating_mul(256)),
        );
        let (u, v) = f.to_bits();
        (i32::from(u) * 4, i32::from(v) * 4)
    }
}

/// Streamline parameters.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SegmentParams {
    /// Seeds per frame (rounded to a grid of about this many cells).
    pub seeds: usize,
    /// Streamline length `L` in frames (15 in the paper).
    pub length: usize,
    /// Centre speed below which a streamline is still, in 1/256 px per frame.
    pub still_speed_q8: i32,
    /// A streamline is also still when its centre speed is below this
    /// percentage of its own fastest step: a rigid limb's points all flip
    /// at the same frame whatever their distance from the joint.
    pub still_ratio_percent: i32,
    /// A streamline is also still when its centre speed is below this
    /// percentage of the set's fast level (the 90th percentile of the moving
    /// centre speeds): the flow field bleeds a limb's motion into the still
    /// surroundings, weaker with distance, and this keeps that halo out.
    pub still_set_percent: i32,
    /// Distance between a still and a moving streamline, Q12 radians.
    pub still_distance: u32,
    /// The noise floor of [`Energy::Excess`]: this percentage of the
    /// [`Self::excess_floor_rank_percent`] percentile of the set's centre
    /// speeds.
    pub excess_floor_percent: u32,
    /// Percentile of the set's centre speeds that measures the flow noise
    /// of the still background.
    pub excess_floor_rank_percent: u32,
    /// Seed of the per-frame seed generator.
    pub seed: u64,
}

impl Default for SegmentParams {
    fn default() -> Self {
        Self {
            seeds: 768,
            length: 15,
            // 0.3 px per frame.
            still_speed_q8: 77,
            still_ratio_percent: 1,
            still_set_percent: 25,
            // π: a still streamline is as far from a moving one as a reversal.
            still_distance: ANGLE_PI,
            excess_floor_percent: 200,
            excess_floor_rank_percent: 25,
            seed: 0x6b69_6e6f_6772_616d,
        }
    }
}

/// How the per-set record becomes the per-frame curve.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CurveParams {
    /// Shift added to the frame a shape value belongs to (see module doc).
    pub align: i32,
    /// Sets on each side of a census step.
    pub census_window: usize,
    /// Frames from the centre of the first moving set to the start of the
    /// motion (calibrated on synthetic clips).
    pub onset_shift: i32,
    /// Frames from the centre of the first still set to the end of the
    /// motion (calibrated on synthetic clips).
    pub offset_shift: i32,
    /// A boundary moves to the nearest frame within this many frames whose
    /// motion energy is near the window's low (see [`refine`]).
    pub refine_radius: usize,
    /// "Near the low": within this percentage of the window's range above
    /// its rest level.
    pub refine_percent: u32,
    /// The window's rest level is this percentile of its speeds (0: the
    /// minimum).
    pub refine_base_percent: u32,
    /// A refined boundary whose person speed is above this percentage of
    /// the highest speed within [`Self::reject_radius`] frames sits in the
    /// middle of a motion, not at a rest or a reversal, and is dropped
    /// (100 keeps every boundary).
    pub reject_percent: u32,
    /// Half-width of the window of [`Self::reject_percent`], frames.
    pub reject_radius: usize,
    /// Which per-set motion energy [`StreamlineTracker::centre_energy`]
    /// gives.
    pub energy: Energy,
    /// Whether [`StreamlineTracker::centre_energy`] low-passes the energy
    /// ([`smooth_121`]) against the flow's noise.
    pub smooth_energy: bool,
    /// Half-width of the window of [`extrapolate_edges`], frames (0: off).
    pub edge_radius: usize,
    /// The edge's fitted points have a square-root speed between these
    /// percentages of the way from the rest level to the motion's peak.
    pub edge_low_percent: u32,
    /// See [`Self::edge_low_percent`].
    pub edge_high_percent: u32,
    /// A side of a boundary is at rest when its highest speed is at most
    /// this percentage of the other side's.
    pub edge_quiet_percent: u32,
    /// Largest move of a boundary by [`extrapolate_edges`], frames.
    pub edge_max_shift: usize,
}

/// A set's motion energy, from its streamlines' centre speeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Energy {
    /// The mean centre speed of all seeds.
    Mean,
    /// The mean excess of each seed's centre speed over the set's noise
    /// floor ([`SegmentParams::excess_floor_percent`] of a low percentile):
    /// the flow noise of a still background adds to the mean but hardly to
    /// this.
    Excess,
}

impl Default for CurveParams {
    fn default() -> Self {
        // Calibrated on synthetic clips of seeds 1 and 2 (see module doc).
        Self {
            align: 0,
            census_window: 4,
            onset_shift: 0,
            offset_shift: 3,
            refine_radius: 8,
            refine_percent: 10,
            refine_base_percent: 0,
            reject_percent: 60,
            reject_radius: 15,
            energy: Energy::Excess,
            smooth_energy: false,
            edge_radius: 10,
            edge_low_percent: 20,
            edge_high_percent: 50,
            edge_quiet_percent: 30,
            edge_max_shift: 6,
        }
    }
}

/// Side of the grid used to estimate the global (camera) motion.
const GLOBAL_GRID: (usize, usize) = (16, 12);

/// One set of streamlines, all seeded at the same frame.
#[derive(Debug, Clone)]
struct SeedSet {
    /// Frame the set was seeded at.
    start: u64,
    /// Steps taken so far, `0..=L`.
    steps: usize,
    /// Current raw position of each seed, Q8 px.
    pos: Vec<(i32, i32)>,
    /// Per seed, `L` points of the stabilised streamline relative to its
    /// start (x, y interleaved), Q8 px.
    shape: Vec<i32>,
}

/// Feature vectors of one completed set.
#[derive(Debug, Clone, Default)]
struct FeatureSet {
    /// Unit vectors (Q14, `2L` components) of the moving streamlines, packed.
    moving: Vec<i16>,
    /// Number of moving streamlines.
    n_moving: usize,
    /// Number of still streamlines.
    n_still: usize,
}

/// Follows streamlines through the per-frame motion fields and records the
/// raw distance between successive sets: the per-frame part of §2.1.
///
/// Memory is fixed at construction: `L` active sets of `N` seeds, two
/// feature sets and a distance per frame up to `max_frames`.
#[derive(Debug, Clone)]
pub struct StreamlineTracker {
    params: SegmentParams,
    width: usize,
    height: usize,
    grid: (usize, usize),
    sets: Vec<SeedSet>,
    fields_seen: u64,
    previous: FeatureSet,
    current: FeatureSet,
    have_previous: bool,
    global_x: Vec<i32>,
    global_y: Vec<i32>,
    /// `raw[s] = [d(F_{s−1}, F_s) in Q12 radians, moving fraction of F_s in
    /// Q16, mean centre speed of F_s and its mean excess over the noise
    /// floor, both in Q8 px per frame]` for `s >= 1`; `raw[0]` is zero.
    raw: Vec<[u32; 4]>,
    /// Mean centre speed of the set being scored, Q8 px per frame.
    energy: u32,
    /// Mean excess centre speed of the set being scored over its noise
    /// floor (see [`Energy::Excess`]), Q8 px per frame.
    excess: u32,
    max_frames: usize,
    /// Column minima of the angle matrix, `N` entries.
    scratch: Vec<u32>,
    /// Per seed `(centre², fastest step²)` of the set being scored.
    speeds: Vec<(i64, i64)>,
    /// Scratch for the percentile of the centre speeds.
    ranks: Vec<i64>,
}

impl StreamlineTracker {
    /// A tracker for `width × height` working frames that can record up to
    /// `max_frames` frames. `params.length` must be at least 3.
    pub fn new(width: usize, height: usize, params: &SegmentParams, max_frames: usize) -> Self {
        let params = SegmentParams {
            length: params.length.max(3),
            seeds: params.seeds.max(1),
            ..params.clone()
        };
        let l = params.length;
        // A grid of about `seeds` cells with the frame's aspect ratio.
        let cells = u64::try_from(params.seeds * width / height.max(1)).unwrap_or(1);
        let gx = usize::try_from(isqrt_u64(cells)).unwrap_or(1).max(1);
        let gy = (params.seeds / gx).max(1);
        let n = gx * gy;
        let set = SeedSet {
            start: 0,
            steps: 0,
            pos: vec![(0, 0); n],
            shape: vec![0; n * 2 * l],
        };
        // Built twice rather than cloned: a clone would not keep the capacity.
        let features = || FeatureSet {
            moving: Vec::with_capacity(n * 2 * l),
            n_moving: 0,
            n_still: 0,
        };
        Self {
            width,
            height,
            grid: (gx, gy),
            sets: vec![set; l],
            fields_seen: 0,
            previous: features(),
            current: features(),
            have_previous: false,
            global_x: vec![0; GLOBAL_GRID.0 * GLOBAL_GRID.1],
            global_y: vec![0; GLOBAL_GRID.0 * GLOBAL_GRID.1],
            raw: Vec::with_capacity(max_frames),
            energy: 0,
            excess: 0,
            max_frames,
            scratch: Vec::with_capacity(n),
            speeds: Vec::with_capacity(n),
            ranks: Vec::with_capacity(n),
            params,
        }
    }

    /// Forgets the clip: the tracker is then in the state [`Self::new`]
    /// leaves it in (the same later results, bit for bit), with every
    /// buffer kept.
    pub fn reset(&mut self) {
        for set in &mut self.sets {
            set.start = 0;
            set.steps = 0;
            set.pos.fill((0, 0));
            set.shape.fill(0);
        }
        self.fields_seen = 0;
        for f in [&mut self.previous, &mut self.current] {
            f.moving.clear();
            f.n_moving = 0;
            f.n_still = 0;
        }
        self.have_previous = false;
        self.global_x.fill(0);
        self.global_y.fill(0);
        self.raw.clear();
        self.energy = 0;
        self.excess = 0;
        self.scratch.clear();
        self.speeds.clear();
        self.ranks.clear();
    }

    /// Heap bytes that do not grow with the clip (seed sets, feature sets,
    /// scratch); the per-frame distances add 4 bytes a frame.
    pub fn fixed_bytes(&self) -> usize {
        let sets: usize = self
            .sets
            .iter()
            .map(|s| 8 * s.pos.capacity() + 4 * s.shape.capacity())
            .sum();
        let speeds = 16 * self.speeds.capacity() + 8 * self.ranks.capacity();
        let feats = 2 * (self.previous.moving.capacity() + self.current.moving.capacity());
        sets + feats
            + speeds
            + 4 * (self.global_x.capacity() + self.global_y.capacity() + self.scratch.capacity())
    }

    /// Seeds per set.
    pub fn seeds_per_frame(&self) -> usize {
        self.grid.0 * self.grid.1
    }

    /// The parameters in use.
    pub fn params(&self) -> &SegmentParams {
        &self.params
    }

    /// The per-set record so far: `raw[s] = [d(F_{s−1}, F_s), moving
    /// fraction of F_s (Q16), mean centre speed of F_s and its mean excess
    /// over the set's noise floor (both Q8 px/frame)]`.
    pub fn raw(&self) -> &[[u32; 4]] {
        &self.raw
    }

    /// Takes the motion field from frame `k` to `k + 1`, where `k` counts the
    /// calls from 0. Seeds a new set at frame `k`, advances every active set
    /// one step, and scores the set that this step completes.
    pub fn push_field<F: MotionField>(&mut self, field: &F) {
        let k = self.fields_seen;
        let l = self.params.length;
        let (gx, gy) = self.global_motion(field);
        let slot = usize::try_from(k % l as u64).unwrap_or(0);
        self.seed_set(slot, k);
        let (w_q8, h_q8) = (to_q8(self.width), to_q8(self.height));
        for set in &mut self.sets {
            if set.start > k || set.steps >= l {
                continue;
            }
            let step = set.steps;
            for (i, p) in set.pos.iter_mut().enumerate() {
                let (dx, dy) = field.displacement_q8(p.0, p.1);
                p.0 = (p.0 + dx).clamp(0, w_q8 - 1);
                p.1 = (p.1 + dy).clamp(0, h_q8 - 1);
                let base = i * 2 * l;
                let (px, py) = if step == 0 {
                    (0, 0)
                } else {
                    (
                        set.shape[base + 2 * step - 2],
                        set.shape[base + 2 * step - 1],
                    )
                };
                set.shape[base + 2 * step] = px + dx - gx;
                set.shape[base + 2 * step + 1] = py + dy - gy;
            }
            set.steps += 1;
        }
        self.fields_seen += 1;
        // The set seeded at frame k + 1 − L has just taken its L-th step.
        if let Some(s) = (k + 1).checked_sub(l as u64) {
            let slot = usize::try_from(s % l as u64).unwrap_or(0);
            self.score_completed(slot);
        }
    }

    fn seed_set(&mut self, slot: usize, frame: u64) {
        let (gx, gy) = self.grid;
        let mut rng = SplitMix64::new(self.params.seed ^ frame.wrapping_mul(0xA24B_AED4_963E_E407));
        let set = &mut self.sets[slot];
        set.start = frame;
        set.steps = 0;
        let cell_w = to_q8(self.width) / i32::try_from(gx).unwrap_or(1);
        let cell_h = to_q8(self.height) / i32::try_from(gy).unwrap_or(1);
        let cw = u32::try_from(cell_w.max(1)).unwrap_or(1);
        let ch = u32::try_from(cell_h.max(1)).unwrap_or(1);
        for (i, p) in set.pos.iter_mut().enumerate() {
            let cx = i32::try_from(i % gx).unwrap_or(0);
            let cy = i32::try_from(i / gx).unwrap_or(0);
            let jx = i32::try_from(rng.below(cw)).unwrap_or(0);
            let jy = i32::try_from(rng.below(ch)).unwrap_or(0);
            *p = (cx * cell_w + jx, cy * cell_h + jy);
        }
    }

    /// Per-axis median of the field over a fixed grid: the camera's motion.
    fn global_motion<F: MotionField>(&mut self, field: &F) -> (i32, i32) {
        let (nx, ny) = GLOBAL_GRID;
        for j in 0..ny {
            for i in 0..nx {
                let x = to_q8(self.width) * i32::try_from(2 * i + 1).unwrap_or(1)
                    / i32::try_from(2 * nx).unwrap_or(1);
                let y = to_q8(self.height) * i32::try_from(2 * j + 1).unwrap_or(1)
                    / i32::try_from(2 * ny).unwrap_or(1);
                let (dx, dy) = field.displacement_q8(x, y);
                self.global_x[j * nx + i] = dx;
                self.global_y[j * nx + i] = dy;
            }
        }
        let mid = nx * ny / 2;
        let (_, mx, _) = self.global_x.select_nth_unstable(mid);
        let mx = *mx;
        let (_, my, _) = self.global_y.select_nth_unstable(mid);
        (mx, *my)
    }

    fn score_completed(&mut self, slot: usize) {
        std::mem::swap(&mut self.previous, &mut self.current);
        let l = self.params.length;
        let c = l / 2;
        let still2 = i64::from(self.params.still_speed_q8) * 2;
        let set = &self.sets[slot];
        // Pass 1: each streamline's squared centre speed (over two steps) and
        // fastest single step.
        self.speeds.clear();
        for i in 0..set.pos.len() {
            let sh = &set.shape[i * 2 * l..(i + 1) * 2 * l];
            let point = |k: usize| point_of(sh, k);
            let (a, b) = (point(c - 1), point(c + 1));
            let centre2 = (b.0 - a.0).pow(2) + (b.1 - a.1).pow(2);
            let fastest2 = (0..l)
                .map(|k| {
                    let (p, q) = (point(k), point(k + 1));
                    (q.0 - p.0).pow(2) + (q.1 - p.1).pow(2)
                })
                .max()
                .unwrap_or(0);
            self.speeds.push((centre2, fastest2));
        }
        let total: u64 = self
            .speeds
            .iter()
            .map(|s| isqrt_u64(u64::try_from(s.0).unwrap_or(0)) / 2)
            .sum();
        let count = self.speeds.len().max(1) as u64;
        self.energy = u32::try_from(total / count).unwrap_or(u32::MAX);
        // The noise floor: a low percentile of the set's centre speeds
        // (`excess_floor_rank_percent`: a quarter of the seeds lie on the
        // still background even when the person fills most of the frame)
        // times `excess_floor_percent`.
        self.ranks.clear();
        self.ranks.extend(self.speeds.iter().map(|s| {
            i64::try_from(isqrt_u64(u64::try_from(s.0).unwrap_or(0)) / 2).unwrap_or(i64::MAX)
        }));
        let quiet = if self.ranks.is_empty() {
            0
        } else {
            let k = self.ranks.len() * self.params.excess_floor_rank_percent.min(99) as usize / 100;
            *self.ranks.select_nth_unstable(k).1
        };
        let floor = quiet * i64::from(self.params.excess_floor_percent) / 100;
        let excess_total: u64 = self
            .ranks
            .iter()
            .map(|&v| u64::try_from(v - floor).unwrap_or(0))
            .sum();
        self.excess = u32::try_from(excess_total / count).unwrap_or(u32::MAX);
        // The set's fast level: the 90th percentile of the centre speeds
        // above the absolute threshold.
        self.ranks.clear();
        self.ranks.extend(
            self.speeds
                .iter()
                .map(|s| s.0)
                .filter(|&v| v >= still2 * still2),
        );
        let fast2 = if self.ranks.is_empty() {
            0
        } else {
            let k = self.ranks.len() * 9 / 10;
            *self.ranks.select_nth_unstable(k).1
        };
        let own = i64::from(self.params.still_ratio_percent);
        let of_set = i64::from(self.params.still_set_percent);
        // Pass 2: classify and normalise.
        let f = &mut self.current;
        f.moving.clear();
        f.n_moving = 0;
        f.n_still = 0;
        for (i, &(centre2, fastest2)) in self.speeds.iter().enumerate() {
            let sh = &set.shape[i * 2 * l..(i + 1) * 2 * l];
            let norm2: i64 = sh.iter().map(|&v| i64::from(v) * i64::from(v)).sum();
            let still = centre2 < still2 * still2
                || centre2 * 100 * 100 < 4 * fastest2 * own * own
                || centre2 * 100 * 100 < fast2 * of_set * of_set
                || norm2 == 0;
            if still {
                f.n_still += 1;
                continue;
            }
            let norm = i64::try_from(isqrt_u64(u64::try_from(norm2).unwrap_or(u64::MAX)))
                .unwrap_or(i64::MAX)
                .max(1);
            f.moving.extend(sh.iter().map(|&v| {
                let q = i64::from(v) * UNIT / norm;
                i16::try_from(q.clamp(-UNIT, UNIT - 1)).unwrap_or(0)
            }));
            f.n_moving += 1;
        }
        if self.have_previous {
            if self.raw.is_empty() {
                self.raw.push([0; 4]);
            }
            if self.raw.len() < self.max_frames {
                let d = set_distance(
                    &self.previous,
                    &self.current,
                    2 * l,
                    self.params.still_distance,
                    &mut self.scratch,
                );
                let n = (self.current.n_moving + self.current.n_still).max(1) as u64;
                let moving = (self.current.n_moving as u64) << 16;
                self.raw.push([
                    d,
                    u32::try_from(moving / n).unwrap_or(0),
                    self.energy,
                    self.excess,
                ]);
            }
        }
        self.have_previous = true;
    }

    /// The segmentation curve: one value per frame of a clip of `frames`
    /// frames, Q12 radians, 0 where undefined (see module doc): the
    /// low-passed shape term plus the census of streamlines that stopped or
    /// started. `scratch` is reused.
    pub fn curve(
        &self,
        frames: usize,
        p: &CurveParams,
        out: &mut Vec<u32>,
        scratch: &mut Vec<u32>,
    ) {
        let centre = i64::try_from(self.params.length / 2).unwrap_or(0) + i64::from(p.align);
        let at = |s: usize, shift: i64| -> Option<usize> {
            let t = i64::try_from(s).ok()? + centre + shift;
            usize::try_from(t).ok().filter(|&t| t < frames)
        };
        scratch.clear();
        scratch.resize(frames, 0);
        for (s, v) in self.raw.iter().enumerate().skip(1) {
            if let Some(t) = at(s, 0) {
                scratch[t] = v[0];
            }
        }
        low_pass(scratch, out);
        // The census: a step in the moving fraction between the `w` sets
        // before and the `w` sets after, worth `still_distance` for the whole
        // population. Min-matching alone hides a stop (the streamlines still
        // moving cover the ones that stopped), and the fraction of a random
        // seeding is noisy, hence the window. A start is placed
        // `onset_shift` frames from the first moving set's centre, a stop
        // `offset_shift` from the first still one's (see module doc).
        let w = p.census_window.max(1);
        scratch.clear();
        scratch.resize(frames, 0);
        let n = self.raw.len();
        for s in w + 1..=n.saturating_sub(w) {
            let before: u64 = self.raw[s - w..s].iter().map(|v| u64::from(v[1])).sum();
            let after: u64 = self.raw[s..s + w].iter().map(|v| u64::from(v[1])).sum();
            let step = after.abs_diff(before) / w as u64;
            let shift = if after > before {
                p.onset_shift
            } else {
                p.offset_shift
            };
            if let Some(t) = at(s, i64::from(shift)) {
                let c = (u64::from(self.params.still_distance) * step) >> 16;
                scratch[t] = scratch[t].max(u32::try_from(c).unwrap_or(u32::MAX));
            }
        }
        for (o, &c) in out.iter_mut().zip(scratch.iter()) {
            *o = o.saturating_add(c);
        }
    }
}

impl StreamlineTracker {
    /// The mean centre speed of the set whose centre is frame `t`, Q8 px per
    /// frame, one value per frame of a clip of `frames` frames (0 where no
    /// set is centred): the motion energy of the whole frame, which
    /// [`refine`] takes when no per-frame person speed is at hand.
    pub fn centre_energy(&self, frames: usize, p: &CurveParams, out: &mut Vec<u32>) {
        let centre = i64::try_from(self.params.length / 2).unwrap_or(0) + i64::from(p.align);
        out.clear();
        out.resize(frames, 0);
        for (s, v) in self.raw.iter().enumerate().skip(1) {
            let t = i64::try_from(s).unwrap_or(i64::MAX).saturating_add(centre);
            if let Some(o) = usize::try_from(t).ok().and_then(|t| out.get_mut(t)) {
                *o = match p.energy {
                    Energy::Mean => v[2],
                    Energy::Excess => v[3],
                };
            }
        }
        if p.smooth_energy {
            smooth_121(out);
        }
    }
}

/// Low-pass `[1 2 1] / 4` in place, edges replicated.
pub fn smooth_121(v: &mut [u32]) {
    let n = v.len();
    if n < 2 {
        return;
    }
    let mut previous = v[0];
    for t in 0..n {
        let here = v[t];
        let next = v[(t + 1).min(n - 1)];
        let sum = u64::from(previous) + 2 * u64::from(here) + u64::from(next);
        v[t] = u32::try_from((sum + 2) / 4).unwrap_or(u32::MAX);
        previous = here;
    }
}

/// Parameters of [`person_speed`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SpeedParams {
    /// Spacing of the sample grid, working pixels.
    pub spacing: usize,
    /// Speed below which a sample counts as still (flow noise), Q4 px per
    /// frame.
    pub floor_q4: i32,
}

impl Default for SpeedParams {
    fn default() -> Self {
        Self {
            spacing: 8,
            // 0.25 px per frame.
            floor_q4: 4,
        }
    }
}

/// Scratch of [`person_speed`], reused from clip to clip.
#[derive(Debug, Clone, Default)]
pub struct SpeedScratch {
    samples: Vec<(i32, i32, bool)>,
    axis: Vec<i32>,
}

/// The person's speed per frame, Q4 px per frame summed over two frame
/// pairs (`t − 1 → t` and `t → t + 1`), so that frame `t` is low only when
/// the person rests on both sides of it: on a grid of samples, the mean
/// excess over `p.floor_q4` of the flow relative to the camera (the per-axis
/// median of all samples) over the samples on the person's foreground
/// (all samples when the foreground has fewer than four). Whole-clip, after
/// stop.
pub fn person_speed<M: ClipMotion + ?Sized>(
    clip: &M,
    p: &SpeedParams,
    scratch: &mut SpeedScratch,
    out: &mut Vec<u32>,
) {
    let frames = clip.frames();
    let (w, h) = clip.size();
    let step = p.spacing.max(1);
    out.clear();
    out.resize(frames, 0);
    let q4 = |v: usize| {
        i32::try_from(v)
            .unwrap_or(i32::MAX / 16)
            .saturating_mul(COORD_ONE)
    };
    let mut previous = 0u32;
    for (t, slot) in out.iter_mut().enumerate() {
        let samples = &mut scratch.samples;
        samples.clear();
        for y in (step / 2..h).step_by(step) {
            for x in (step / 2..w).step_by(step) {
                let f = clip.flow(t, Pt::new(q4(x), q4(y)));
                samples.push((f.x, f.y, clip.is_foreground(t, x, y)));
            }
        }
        if samples.is_empty() {
            return;
        }
        let median = |axis: &mut Vec<i32>, pick: fn(&(i32, i32, bool)) -> i32| -> i32 {
            axis.clear();
            axis.extend(samples.iter().map(pick));
            let mid = axis.len() / 2;
            *axis.select_nth_unstable(mid).1
        };
        let gx = median(&mut scratch.axis, |s| s.0);
        let gy = median(&mut scratch.axis, |s| s.1);
        let on_person = samples.iter().filter(|s| s.2).count();
        let use_all = on_person < 4;
        let (mut sum, mut count) = (0u64, 0u64);
        for &(u, v, fg) in samples.iter() {
            if fg || use_all {
                let (du, dv) = (i64::from(u - gx), i64::from(v - gy));
                let m = isqrt_u64(u64::try_from(du * du + dv * dv).unwrap_or(0));
                sum += m.saturating_sub(u64::try_from(p.floor_q4.max(0)).unwrap_or(0));
                count += 1;
            }
        }
        let here = u32::try_from(sum / count.max(1)).unwrap_or(u32::MAX);
        *slot = previous.saturating_add(here);
        previous = here;
    }
}

/// The largest [`CurveParams::refine_radius`] that [`refine`] honours.
pub const MAX_REFINE_RADIUS: usize = 16;

/// Moves each boundary to where the motion actually rests, and drops those
/// in the middle of a motion. Every sub-action boundary is a speed minimum
/// (a reversal, or the edge of a pause), but the curve's peaks lag or lead
/// it by an amount that depends on how fast the motion grows from rest.
/// Within `refine_radius` frames of a boundary, the frames whose `speed` is
/// within `refine_percent` of the range between the window's rest level
/// (its `refine_base_percent` percentile) and its maximum above the rest
/// level are at rest; the boundary moves to the one of them nearest to it (ties: the
/// earlier). A boundary whose speed is then above `reject_percent` of the
/// highest speed within `reject_radius` frames is dropped, and of two that
/// land closer than `min_gap` frames the slower stays. Boundaries stay
/// ascending and distinct; `speed` has one value per frame.
pub fn refine(speed: &[u32], p: &CurveParams, min_gap: usize, boundaries: &mut Vec<usize>) {
    let frames = speed.len();
    let r = p.refine_radius.min(MAX_REFINE_RADIUS);
    let mut floor = 0;
    for i in 0..boundaries.len() {
        let b = boundaries[i];
        if b >= frames {
            continue;
        }
        let lo = b.saturating_sub(r).max(floor);
        let hi = (b + r).min(frames - 1);
        if lo > hi {
            floor = b + 1;
            continue;
        }
        let window = &speed[lo..=hi];
        let emax = window.iter().copied().max().unwrap_or(0);
        // The window's rest level: its `refine_base_percent` percentile (the
        // minimum for 0), so that one quiet frame of a noisy energy does not
        // set it. The window fits the stack buffer (`r` is clamped).
        let mut sorted = [0u32; 2 * MAX_REFINE_RADIUS + 1];
        let sorted = &mut sorted[..window.len().min(2 * MAX_REFINE_RADIUS + 1)];
        sorted.copy_from_slice(&window[..sorted.len()]);
        sorted.sort_unstable();
        let k = (sorted.len() * p.refine_base_percent as usize / 100).min(sorted.len() - 1);
        let base = sorted[k];
        let limit = u64::from(base) + u64::from(emax - base) * u64::from(p.refine_percent) / 100;
        let best = (lo..=hi)
            .filter(|&t| u64::from(speed[t]) <= limit)
            .min_by_key(|&t| (t.abs_diff(b), t));
        let next = boundaries.get(i + 1).copied().unwrap_or(usize::MAX);
        if let Some(t) = best.filter(|&t| t < next) {
            boundaries[i] = t;
        }
        floor = boundaries[i] + 1;
    }
    if p.reject_percent < 100 {
        boundaries.retain(|&b| {
            let Some(&v) = speed.get(b) else {
                return true;
            };
            let lo = b.saturating_sub(p.reject_radius);
            let hi = (b + p.reject_radius).min(frames - 1);
            let high = speed[lo..=hi].iter().copied().max().unwrap_or(0);
            u64::from(v) * 100 <= u64::from(high) * u64::from(p.reject_percent)
        });
    }
    // Of two boundaries closer than `min_gap`, the slower one stays.
    let mut kept = 0;
    for i in 0..boundaries.len() {
        let b = boundaries[i];
        if kept > 0 && b - boundaries[kept - 1] < min_gap {
            let a = boundaries[kept - 1];
            if speed.get(b) < speed.get(a) {
                boundaries[kept - 1] = b;
            }
            continue;
        }
        boundaries[kept] = b;
        kept += 1;
    }
    boundaries.truncate(kept);
}

/// Places each boundary between a rest and a motion where the motion's
/// speed extrapolates to the rest level. A movement from rest follows the
/// minimum-jerk profile closely (Flash & Hogan), whose speed grows as
/// `(t − t₀)²`: its square root is a line through the onset `t₀`, while the
/// flow sees the first frames of the motion only as noise. Within
/// `edge_radius` frames, a boundary whose one side is quiet (its highest
/// speed at most `edge_quiet_percent` of the other side's) gets a
/// least-squares line through the square-root speeds of the moving side's
/// edge — the contiguous run from the motion's peak to the boundary,
/// between `edge_low_percent` and `edge_high_percent` of the way from the
/// quiet side's median to the peak — and moves to where that line meets the
/// quiet side's median, if that is at most `edge_max_shift` frames away and
/// strictly between its neighbours. Reversals (both sides moving) stay.
/// Integer only; no allocation.
pub fn extrapolate_edges(speed: &[u32], p: &CurveParams, boundaries: &mut [usize]) {
    let frames = speed.len();
    let r = p.edge_radius.min(MAX_REFINE_RADIUS);
    if r == 0 || frames < 3 {
        return;
    }
    let root = |v: u32| i64::try_from(isqrt_u64(u64::from(v) << 8)).unwrap_or(i64::MAX);
    for i in 0..boundaries.len() {
        let b = boundaries[i];
        if b == 0 || b + 1 >= frames {
            continue;
        }
        let lo = b.saturating_sub(r);
        let hi = (b + r).min(frames - 1);
        let (before, after) = (&speed[lo..b], &speed[b + 1..=hi]);
        let pb = before.iter().copied().max().unwrap_or(0);
        let pa = after.iter().copied().max().unwrap_or(0);
        let quiet = u64::from(p.edge_quiet_percent);
        // `rest`: the quiet side; the moving side's peak index and the step
        // from the peak toward the boundary.
        let (rest, peak_t, onset) = if pa > 0 && u64::from(pb) * 100 <= quiet * u64::from(pa) {
            let tp = b + 1 + after.iter().position(|&v| v == pa).unwrap_or(0);
            (before, tp, true)
        } else if pb > 0 && u64::from(pa) * 100 <= quiet * u64::from(pb) {
            let tp = lo + before.iter().rposition(|&v| v == pb).unwrap_or(0);
            (after, tp, false)
        } else {
            continue;
        };
        let mut sorted = [0u32; MAX_REFINE_RADIUS];
        let sorted = &mut sorted[..rest.len().min(MAX_REFINE_RADIUS)];
        sorted.copy_from_slice(&rest[..sorted.len()]);
        sorted.sort_unstable();
        let s_rest = root(sorted.get(sorted.len() / 2).copied().unwrap_or(0));
        let s_peak = root(speed[peak_t]);
        if s_peak <= s_rest {
            continue;
        }
        let s_lo = s_rest + (s_peak - s_rest) * i64::from(p.edge_low_percent) / 100;
        let s_hi = s_rest + (s_peak - s_rest) * i64::from(p.edge_high_percent) / 100;
        // Least squares of s = α + β·t over the edge's points.
        let (mut n, mut st, mut ss, mut sts, mut stt) = (0i64, 0i64, 0i64, 0i64, 0i64);
        let mut t = peak_t;
        loop {
            let v = root(speed[t]);
            if v < s_lo {
                break;
            }
            if v <= s_hi {
                let ti = i64::try_from(t).unwrap_or(0);
                n += 1;
                st += ti;
                ss += v;
                sts += ti * v;
                stt += ti * ti;
            }
            if t == b {
                break;
            }
            t = if onset { t - 1 } else { t + 1 };
        }
        let num = n * sts - st * ss;
        let den = n * stt - st * st;
        if n < 2 || den == 0 || (onset && num <= 0) || (!onset && num >= 0) {
            continue;
        }
        // t₀ = t̄ + (s_rest − s̄)/β, rounded to the nearest frame.
        let top = st * num + (n * s_rest - ss) * den;
        let bottom = n * num;
        let (top, bottom) = if bottom < 0 {
            (-top, -bottom)
        } else {
            (top, bottom)
        };
        let t0 = (2 * top + bottom).div_euclid(2 * bottom);
        let Ok(t0) = usize::try_from(t0) else {
            continue;
        };
        let prev = if i > 0 { boundaries[i - 1] } else { 0 };
        let next = boundaries.get(i + 1).copied().unwrap_or(frames);
        if t0.abs_diff(b) <= p.edge_max_shift && t0 > prev && t0 < next {
            boundaries[i] = t0;
        }
    }
}

/// Point `k` (0..=L) of a streamline's shape; point 0 is the origin.
fn point_of(shape: &[i32], k: usize) -> (i64, i64) {
    if k == 0 {
        (0, 0)
    } else {
        (i64::from(shape[2 * k - 2]), i64::from(shape[2 * k - 1]))
    }
}

fn to_q8(v: usize) -> i32 {
    i32::try_from(v)
        .unwrap_or(i32::MAX / 256)
        .saturating_mul(256)
}

/// Integer square root (floor).
pub fn isqrt_u64(v: u64) -> u64 {
    if v < 2 {
        return v;
    }
    // Newton's method from an over-estimate; converges in a few steps.
    let mut x = 1u64 << (64 - v.leading_zeros()).div_ceil(2);
    loop {
        let y = (x + v / x) / 2;
        if y >= x {
            return x;
        }
        x = y;
    }
}

/// Angle between two unit vectors given their dot product in Q14, in Q12
/// radians: `θ = 2·asin(√((1 − c)/2))`, or `π − 2·asin(√((1 + c)/2))` for
/// `c < 0`, so the table argument stays below `1/√2`.
pub fn angle_from_cos_q14(c: i32) -> u32 {
    let c = i64::from(c.clamp(-(1 << 14), 1 << 14));
    let half = |one_minus: i64| -> u32 {
        let s = isqrt_u64(u64::try_from(one_minus * 8192).unwrap_or(0));
        let idx = usize::try_from(s >> 5)
            .unwrap_or(0)
            .min(CHORD_ANGLE.len() - 2);
        let frac = u32::try_from(s & 31).unwrap_or(0);
        let (a, b) = (u32::from(CHORD_ANGLE[idx]), u32::from(CHORD_ANGLE[idx + 1]));
        a + ((b - a) * frac + 16) / 32
    };
    if c >= 0 {
        half((1 << 14) - c)
    } else {
        ANGLE_PI - half((1 << 14) + c)
    }
}

fn angle(u: &[i16], v: &[i16]) -> u32 {
    let dot: i64 = u
        .iter()
        .zip(v)
        .map(|(&a, &b)| i64::from(a) * i64::from(b))
        .sum();
    angle_from_cos_q14(i32::try_from(dot >> 14).unwrap_or(0))
}

/// The paper's `d(F, G)` with still streamlines (see module doc), Q12 radians.
fn set_distance(
    f: &FeatureSet,
    g: &FeatureSet,
    dim: usize,
    still: u32,
    g_min: &mut Vec<u32>,
) -> u32 {
    let (nf, ng) = (f.n_moving + f.n_still, g.n_moving + g.n_still);
    if nf == 0 || ng == 0 {
        return 0;
    }
    // A still streamline's nearest neighbour is a still one (0) if there is
    // one, else any moving one (`still`). A moving one's is its nearest
    // moving one, or a still one at `still`.
    let mut sum_f: u64 = if g.n_still > 0 {
        0
    } else {
        u64::from(still) * f.n_still as u64
    };
    let mut sum_g: u64 = if f.n_still > 0 {
        0
    } else {
        u64::from(still) * g.n_still as u64
    };
    let cap_f = if g.n_still > 0 { still } else { ANGLE_PI };
    let cap_g = if f.n_still > 0 { still } else { ANGLE_PI };
    g_min.clear();
    g_min.resize(g.n_moving, cap_g);
    for u in f.moving.chunks_exact(dim) {
        let mut row_min = cap_f;
        for (j, v) in g.moving.chunks_exact(dim).enumerate() {
            let a = angle(u, v);
            row_min = row_min.min(a);
            g_min[j] = g_min[j].min(a);
        }
        sum_f += u64::from(row_min);
    }
    sum_g += g_min.iter().map(|&a| u64::from(a)).sum::<u64>();
    let shape = sum_f / nf as u64 + sum_g / ng as u64;
    u32::try_from(shape).unwrap_or(u32::MAX)
}

/// `2·asin(i·32/16384)` in Q12 radians for i = 0..=365 (generated once with
/// f64 `asin`; `chord_angle_table_matches_f64` checks every entry).
const CHORD_ANGLE: [u16; 366] = [
    0, 16, 32, 48, 64, 80, 96, 112, 128, 144, 160, 176, 192, 208, 224, 240, 256, 272, 288, 304,
    320, 336, 352, 368, 384, 400, 416, 432, 448, 464, 480, 496, 512, 528, 544, 560, 576, 593, 609,
    625, 641, 657, 673, 689, 705, 721, 737, 753, 769, 785, 801, 817, 833, 850, 866, 882, 898, 914,
    930, 946, 962, 978, 994, 1011, 1027, 1043, 1059, 1075, 1091, 1107, 1124, 1140, 1156, 1172,
    1188, 1204, 1221, 1237, 1253, 1269, 1285, 1301, 1318, 1334, 1350, 1366, 1383, 1399, 1415, 1431,
    1448, 1464, 1480, 1496, 1513, 1529, 1545, 1561, 1578, 1594, 1610, 1627, 1643, 1659, 1676, 1692,
    1708, 1725, 1741, 1757, 1774, 1790, 1807, 1823, 1839, 1856, 1872, 1889, 1905, 1922, 1938, 1954,
    1971, 1987, 2004, 2020, 2037, 2053, 2070, 2086, 2103, 2120, 2136, 2153, 2169, 2186, 2202, 2219,
    2236, 2252, 2269, 2286, 2302, 2319, 2336, 2352, 2369, 2386, 2402, 2419, 2436, 2452, 2469, 2486,
    2503, 2520, 2536, 2553, 2570, 2587, 2604, 2620, 2637, 2654, 2671, 2688, 2705, 2722, 2739, 2756,
    2773, 2790, 2807, 2824, 2841, 2858, 2875, 2892, 2909, 2926, 2943, 2960, 2977, 2994, 3011, 3029,
    3046, 3063, 3080, 3097, 3114, 3132, 3149, 3166, 3184, 3201, 3218, 3235, 3253, 3270, 3288, 3305,
    3322, 3340, 3357, 3375, 3392, 3410, 3427, 3445, 3462, 3480, 3497, 3515, 3532, 3550, 3568, 3585,
    3603, 3621, 3638, 3656, 3674, 3692, 3709, 3727, 3745, 3763, 3781, 3799, 3817, 3834, 3852, 3870,
    3888, 3906, 3924, 3942, 3960, 3979, 3997, 4015, 4033, 4051, 4069, 4088, 4106, 4124, 4142, 4161,
    4179, 4197, 4216, 4234, 4252, 4271, 4289, 4308, 4326, 4345, 4363, 4382, 4401, 4419, 4438, 4457,
    4475, 4494, 4513, 4532, 4550, 4569, 4588, 4607, 4626, 4645, 4664, 4683, 4702, 4721, 4740, 4759,
    4778, 4798, 4817, 4836, 4855, 4875, 4894, 4913, 4933, 4952, 4972, 4991, 5011, 5030, 5050, 5069,
    5089, 5109, 5128, 5148, 5168, 5188, 5208, 5228, 5248, 5268, 5288, 5308, 5328, 5348, 5368, 5388,
    5408, 5429, 5449, 5469, 5490, 5510, 5531, 5551, 5572, 5592, 5613, 5634, 5654, 5675, 5696, 5717,
    5738, 5759, 5780, 5801, 5822, 5843, 5864, 5885, 5907, 5928, 5949, 5971, 5992, 6014, 6035, 6057,
    6079, 6100, 6122, 6144, 6166, 6188, 6210, 6232, 6254, 6276, 6298, 6321, 6343, 6366, 6388, 6411,
    6433, 6456, 6478, 6501,
];

/// Binomial low-pass `[1 4 6 4 1] / 16` with replicated edges.
pub fn low_pass(curve: &[u32], out: &mut Vec<u32>) {
    const TAPS: [u64; 5] = [1, 4, 6, 4, 1];
    out.clear();
    let n = curve.len();
    for t in 0..n {
        let mut acc = 0u64;
        for (k, &w) in TAPS.iter().enumerate() {
            let i = (t + k).saturating_sub(2).min(n - 1);
            acc += w * u64::from(curve[i]);
        }
        out.push(u32::try_from((acc + 8) / 16).unwrap_or(u32::MAX));
    }
}

/// How peaks of the filtered curve become boundaries.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PeakParams {
    /// Two boundaries are at least this many frames apart.
    pub min_gap: usize,
    /// Peaks below this are noise whatever the clip (Q12 radians).
    pub floor: u32,
    /// The threshold is this percentage of the clip's high level, the 95th
    /// percentile of the filtered curve, so it adapts to how much of the
    /// frame moves and how noisy the field is.
    pub relative_percent: u32,
}

impl PeakParams {
    /// Defaults for a clip at `fps_milli` milli-frames per second: boundaries
    /// at least 0.25 s apart.
    pub fn for_fps(fps_milli: u64) -> Self {
        Self {
            min_gap: usize::try_from(fps_milli / 4000).unwrap_or(1).max(2),
            // 0.005 rad.
            floor: 20,
            relative_percent: 50,
        }
    }
}

/// Local maxima of `smoothed` above the adaptive threshold, at least
/// `min_gap` apart (the higher peak wins), ascending. `scratch` is reused.
pub fn find_boundaries(
    smoothed: &[u32],
    p: &PeakParams,
    scratch: &mut Vec<u32>,
    out: &mut Vec<usize>,
) {
    out.clear();
    scratch.clear();
    scratch.extend(smoothed.iter().copied().filter(|&v| v > 0));
    if scratch.is_empty() {
        return;
    }
    let k = (scratch.len() * 95 / 100).min(scratch.len() - 1);
    let (_, high, _) = scratch.select_nth_unstable(k);
    let high = u64::from(*high);
    let relative = u32::try_from(high * u64::from(p.relative_percent) / 100).unwrap_or(u32::MAX);
    let threshold = p.floor.max(relative);
    let n = smoothed.len();
    for t in 1..n.saturating_sub(1) {
        let v = smoothed[t];
        if v >= threshold && v > smoothed[t - 1] && v >= smoothed[t + 1] {
            out.push(t);
        }
    }
    // Non-maximum suppression, strongest first; ties go to the earlier frame.
    out.sort_by(|&a, &b| smoothed[b].cmp(&smoothed[a]).then(a.cmp(&b)));
    let mut kept = 0;
    for i in 0..out.len() {
        let t = out[i];
        if out[..kept].iter().all(|&s| s.abs_diff(t) >= p.min_gap) {
            out[kept] = t;
            kept += 1;
        }
    }
    out.truncate(kept);
    out.sort_unstable();
}

/// Half-open segments covering `0..frames` split at `boundaries` (ascending,
/// inside `1..frames`).
pub fn segments_from_boundaries(boundaries: &[usize], frames: usize) -> Vec<Segment> {
    let mut segs = Vec::with_capacity(boundaries.len() + 1);
    let mut start = 0;
    for &b in boundaries.iter().filter(|&&b| b > 0 && b < frames) {
        if b > start {
            segs.push(Segment { start, end: b });
            start = b;
        }
    }
    segs.push(Segment { start, end: frames });
    segs
}

#[cfg(test)]
#[allow(
    clippy::float_arithmetic,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]
mod tests {
    use super::*;

    #[test]
    fn chord_angle_table_matches_f64() {
        for (i, &v) in CHORD_ANGLE.iter().enumerate() {
            let s = (i as f64 * 32.0 / 16384.0).min(1.0);
            let want = (2.0 * s.asin() * 4096.0).round();
            assert_eq!(f64::from(v), want, "entry {i}");
        }
    }

    #[test]
    fn angle_is_acos_within_two_lsb() {
        for c in (-16384..=16384).step_by(7) {
            let want = (f64::from(c) / 16384.0).acos() * 4096.0;
            let got = f64::from(angle_from_cos_q14(c));
            assert!((got - want).abs() <= 2.0, "c={c}: {got} vs {want}");
        }
        assert_eq!(angle_from_cos_q14(16384), 0);
        assert_eq!(angle_from_cos_q14(-16384), ANGLE_PI);
    }

    #[test]
    fn isqrt_is_floor_sqrt() {
        for v in [0u64, 1, 2, 3, 4, 15, 16, 17, 1 << 40, u64::MAX] {
            let r = isqrt_u64(v);
            assert!(
                r * r <= v && (r + 1).checked_mul(r + 1).is_none_or(|s| s > v),
                "{v}"
            );
        }
    }

    proptest::proptest! {
        #[test]
        fn angle_matches_f64_reference(c in -16384i32..=16384) {
            let want = (f64::from(c) / 16384.0).acos() * 4096.0;
            proptest::prop_assert!((f64::from(angle_from_cos_q14(c)) - want).abs() <= 2.0);
        }
    }

    /// A rectangle that moves by a scripted velocity over a still scene,
    /// optionally with the whole image shaken.
    struct Scene {
        rect: (i32, i32, i32, i32),
        vel: (i32, i32),
        shake: (i32, i32),
    }

    impl MotionField for Scene {
        fn displacement_q8(&self, x: i32, y: i32) -> (i32, i32) {
            let (x0, y0, x1, y1) = self.rect;
            let inside = x >= x0 * 256 && x < x1 * 256 && y >= y0 * 256 && y < y1 * 256;
            if inside {
                (self.vel.0 + self.shake.0, self.vel.1 + self.shake.1)
            } else {
                self.shake
            }
        }
    }

    /// Velocity (Q8 px/frame) of a script: right for 30 frames (eased), a
    /// 20-frame pause, left for 30 frames, up for 30 frames. Boundaries at
    /// 30, 50, 80 (the turn from left to up).
    fn script(t: usize) -> (i32, i32) {
        let ease = |k: usize, n: usize| -> i32 {
            // Minimum-jerk speed 30 u² (1 − u)², 3 px/frame at its peak,
            // like the synthetic generator the shifts are calibrated on.
            let u = (k as f64 + 0.5) / n as f64;
            (768.0 * 16.0 * u * u * (1.0 - u) * (1.0 - u)) as i32
        };
        match t {
            0..30 => (ease(t, 30), 0),
            30..50 => (0, 0),
            50..80 => (-ease(t - 50, 30), 0),
            80..110 => (0, -ease(t - 80, 30)),
            _ => (0, 0),
        }
    }

    fn run(frames: usize, shake: bool, moving: bool) -> Vec<usize> {
        let params = SegmentParams::default();
        let mut tr = StreamlineTracker::new(160, 120, &params, frames);
        let mut rect = (60, 40, 100, 80);
        for t in 0..frames - 1 {
            let vel = if moving { script(t) } else { (0, 0) };
            let shake = if shake {
                (
                    (((t * 37) % 7) as i32 - 3) * 100,
                    ((t * 53) % 5) as i32 * 100 - 200,
                )
            } else {
                (0, 0)
            };
            tr.push_field(&Scene { rect, vel, shake });
            rect.0 += vel.0 / 256;
            rect.2 += vel.0 / 256;
        }
        let mut smooth = Vec::new();
        tr.curve(
            frames,
            &CurveParams::default(),
            &mut smooth,
            &mut Vec::new(),
        );
        let mut b = Vec::new();
        let peaks = PeakParams::for_fps(25_000);
        find_boundaries(&smooth, &peaks, &mut Vec::new(), &mut b);
        // As `summarize` does: refine on the energy, then extrapolate edges.
        let p = CurveParams::default();
        let mut energy = Vec::new();
        tr.centre_energy(frames, &p, &mut energy);
        refine(&energy, &p, peaks.min_gap, &mut b);
        extrapolate_edges(&energy, &p, &mut b);
        b
    }

    fn feed(tr: &mut StreamlineTracker, frames: usize, offset: usize) {
        let mut rect = (60, 40, 100, 80);
        for t in 0..frames - 1 {
            let vel = script(t + offset);
            tr.push_field(&Scene {
                rect,
                vel,
                shake: (0, 0),
            });
            rect.0 += vel.0 / 256;
            rect.2 += vel.0 / 256;
        }
    }

    #[test]
    fn a_reset_tracker_behaves_like_a_new_one() {
        let params = SegmentParams::default();
        let mut fresh = StreamlineTracker::new(160, 120, &params, 120);
        feed(&mut fresh, 100, 0);
        let mut reused = StreamlineTracker::new(160, 120, &params, 120);
        feed(&mut reused, 60, 20);
        reused.reset();
        feed(&mut reused, 100, 0);
        assert_eq!(fresh.raw(), reused.raw());
    }

    fn assert_near(found: &[usize], truth: &[usize], tol: usize) {
        assert_eq!(found.len(), truth.len(), "found {found:?}, truth {truth:?}");
        for (f, t) in found.iter().zip(truth) {
            assert!(f.abs_diff(*t) <= tol, "found {found:?}, truth {truth:?}");
        }
    }

    #[test]
    fn pauses_and_turns_are_boundaries() {
        assert_near(&run(130, false, true), &[30, 50, 80, 110], 2);
    }

    #[test]
    fn camera_shake_is_removed() {
        assert_near(&run(130, true, true), &[30, 50, 80, 110], 2);
    }

    #[test]
    fn no_motion_no_boundaries() {
        assert!(run(130, false, false).is_empty());
        assert!(run(10, false, false).is_empty());
    }

    /// A clip whose person (the rectangle 40..80 × 30..60) moves right at
    /// `speed(t)` Q4 px per frame while the whole image shifts by `shake`.
    struct Walker {
        frames: usize,
        speed: fn(usize) -> i32,
        shake: (i32, i32),
    }

    impl ClipMotion for Walker {
        fn frames(&self) -> usize {
            self.frames
        }
        fn size(&self) -> (usize, usize) {
            (160, 120)
        }
        fn flow(&self, t: usize, p: Pt) -> Pt {
            let (x, y) = (usize::try_from(p.x / 16), usize::try_from(p.y / 16));
            let on = self.is_foreground(t, x.unwrap_or(0), y.unwrap_or(0));
            let v = if on && t + 1 < self.frames {
                (self.speed)(t)
            } else {
                0
            };
            Pt::new(v + self.shake.0, self.shake.1)
        }
        fn g_plane(&self, _t: usize, out: &mut [u16]) {
            out.fill(0);
        }
        fn is_foreground(&self, _t: usize, x: usize, y: usize) -> bool {
            (40..80).contains(&x) && (30..60).contains(&y)
        }
    }

    /// Moves (16 Q4 px = 1 px per frame) over frames 10..20 and 30..40.
    fn two_moves(t: usize) -> i32 {
        if (10..20).contains(&t) || (30..40).contains(&t) {
            16
        } else {
            0
        }
    }

    #[test]
    fn person_speed_is_relative_to_the_camera_and_above_the_floor() {
        let mut out = Vec::new();
        for shake in [(0, 0), (40, -24)] {
            let clip = Walker {
                frames: 50,
                speed: two_moves,
                shake,
            };
            person_speed(
                &clip,
                &SpeedParams::default(),
                &mut SpeedScratch::default(),
                &mut out,
            );
            assert_eq!(out.len(), 50);
            // Frame t sums the pairs t − 1 → t and t → t + 1, each 16 − 4.
            for (t, &v) in out.iter().enumerate() {
                let want = 12
                    * (u32::from(two_moves(t.wrapping_sub(1)) > 0) + u32::from(two_moves(t) > 0));
                assert_eq!(v, want, "frame {t}, shake {shake:?}");
            }
        }
        let empty = Walker {
            frames: 0,
            speed: two_moves,
            shake: (0, 0),
        };
        person_speed(
            &empty,
            &SpeedParams::default(),
            &mut SpeedScratch::default(),
            &mut out,
        );
        assert!(out.is_empty());
    }

    #[test]
    fn refine_moves_to_the_rest_and_drops_mid_motion_boundaries() {
        // Rest until 20, a ramp up to 40 at frame 30, down to rest at 40.
        let speed: Vec<u32> = (0..60u32)
            .map(|t| match t {
                20..=30 => (t - 20) * 4,
                31..=40 => (40 - t) * 4,
                _ => 0,
            })
            .collect();
        let p = CurveParams {
            refine_radius: 3,
            refine_percent: 10,
            reject_percent: 50,
            reject_radius: 15,
            ..CurveParams::default()
        };
        // 24 (a late onset) moves back to 21, the last frame within 10 % of
        // its window's range above the low; 30, at the peak, is dropped; 44,
        // at rest, stays.
        let mut b = vec![24, 30, 44];
        refine(&speed, &p, 6, &mut b);
        assert_eq!(b, [21, 44]);
        // Nothing is dropped with reject_percent 100; two boundaries that
        // land closer than min_gap merge into the slower one.
        let keep = CurveParams {
            reject_percent: 100,
            ..p
        };
        let mut b = vec![17, 23];
        refine(&speed, &keep, 6, &mut b);
        assert_eq!(b, [17]);
        let mut b = vec![100];
        refine(&speed, &keep, 6, &mut b);
        assert_eq!(b, [100]);
        refine(&[], &keep, 6, &mut b);
    }

    /// Minimum-jerk speed of a move over `start..start + n` with peak
    /// `peak`, zero elsewhere, plus `noise` on every frame.
    fn min_jerk_speed(frames: usize, start: usize, n: usize, peak: f64, noise: u32) -> Vec<u32> {
        (0..frames)
            .map(|t| {
                let u = (t as f64 - start as f64) / n as f64;
                let v = if (0.0..=1.0).contains(&u) {
                    16.0 * u * u * (1.0 - u) * (1.0 - u) * peak
                } else {
                    0.0
                };
                v.round().max(0.0) as u32 + noise * u32::from(t % 3 == 0)
            })
            .collect()
    }

    #[test]
    fn edges_extrapolate_to_the_onset_and_the_end_of_a_move() {
        let p = CurveParams {
            edge_radius: 10,
            ..CurveParams::default()
        };
        for noise in [0, 2] {
            let speed = min_jerk_speed(100, 30, 30, 60.0, noise);
            // Late onset and early end, as a thresholded speed sees them
            // (inside the edge: the fitted run starts at the boundary).
            let mut b = vec![32, 58];
            extrapolate_edges(&speed, &p, &mut b);
            assert!(b[0].abs_diff(30) <= 1 && b[1].abs_diff(60) <= 1, "{b:?}");
        }
        // A reversal (moving on both sides) stays; so does a boundary the
        // line would move further than `edge_max_shift`.
        let mut speed = min_jerk_speed(100, 30, 30, 60.0, 0);
        let back = min_jerk_speed(100, 60, 30, 60.0, 0);
        for (s, b) in speed.iter_mut().zip(back) {
            *s += b;
        }
        let mut b = vec![60];
        extrapolate_edges(&speed, &p, &mut b);
        assert_eq!(b, [60]);
        let speed = min_jerk_speed(100, 30, 30, 60.0, 0);
        let mut b = vec![24];
        extrapolate_edges(
            &speed,
            &CurveParams {
                edge_max_shift: 2,
                ..p.clone()
            },
            &mut b,
        );
        assert_eq!(b, [24]);
        // Nothing to do on empty or short input.
        extrapolate_edges(&[], &p, &mut b);
        extrapolate_edges(&[1, 2], &p, &mut b);
        assert_eq!(b, [24]);
    }

    /// A rectangle moving right at `vel` over a background whose flow is
    /// noise of up to ±`noise` Q8 px per axis, hashed from the position and
    /// the frame.
    struct NoisyScene {
        rect: (i32, i32, i32, i32),
        vel: i32,
        noise: i32,
        frame: u64,
    }

    impl MotionField for NoisyScene {
        fn displacement_q8(&self, x: i32, y: i32) -> (i32, i32) {
            let (x0, y0, x1, y1) = self.rect;
            if x >= x0 * 256 && x < x1 * 256 && y >= y0 * 256 && y < y1 * 256 {
                return (self.vel, 0);
            }
            let mut h = SplitMix64::new(
                (u64::from(x.unsigned_abs()) << 32 | u64::from(y.unsigned_abs())) ^ self.frame,
            );
            let span = u32::try_from(2 * self.noise + 1).unwrap_or(1);
            let n = |h: &mut SplitMix64| i32::try_from(h.below(span)).unwrap_or(0) - self.noise;
            (n(&mut h), n(&mut h))
        }
    }

    #[test]
    fn excess_energy_ignores_background_noise() {
        // At rest for 40 frames, then moving at 2 px per frame for 40.
        let frames = 80;
        let mut tr = StreamlineTracker::new(160, 120, &SegmentParams::default(), frames);
        for t in 0..frames - 1 {
            tr.push_field(&NoisyScene {
                rect: (60, 40, 100, 80),
                vel: if t >= 40 { 512 } else { 0 },
                noise: 60,
                frame: t as u64,
            });
        }
        let (mut mean, mut excess) = (Vec::new(), Vec::new());
        let p = CurveParams::default();
        tr.centre_energy(
            frames,
            &CurveParams {
                energy: Energy::Mean,
                ..p.clone()
            },
            &mut mean,
        );
        tr.centre_energy(
            frames,
            &CurveParams {
                energy: Energy::Excess,
                ..p
            },
            &mut excess,
        );
        let avg = |v: &[u32]| v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64;
        let (rest_mean, rest_excess) = (avg(&mean[10..35]), avg(&excess[10..35]));
        let (move_mean, move_excess) = (avg(&mean[50..65]), avg(&excess[50..65]));
        assert!(rest_mean > 0.0, "the noise must show in the mean");
        // The rest-to-motion contrast is at least twice as strong.
        assert!(
            rest_excess * move_mean * 2.0 <= rest_mean * move_excess,
            "rest {rest_mean}/{rest_excess}, motion {move_mean}/{move_excess}"
        );
    }

    #[test]
    fn smoothing_keeps_a_constant_and_spreads_a_spike() {
        let mut v = [5u32; 6];
        smooth_121(&mut v);
        assert_eq!(v, [5; 6]);
        let mut v = [0, 0, 8, 0, 0];
        smooth_121(&mut v);
        assert_eq!(v, [0, 2, 4, 2, 0]);
        let mut v = [7u32];
        smooth_121(&mut v);
        assert_eq!(v, [7]);
        smooth_121(&mut []);
    }

    #[test]
    fn segments_cover_the_clip() {
        let s = segments_from_boundaries(&[3, 7], 10);
        assert_eq!(
            s,
            [
                Segment { start: 0, end: 3 },
                Segment { start: 3, end: 7 },
                Segment { start: 7, end: 10 }
            ]
        );
        assert_eq!(
            segments_from_boundaries(&[], 4),
            [Segment { start: 0, end: 4 }]
        );
    }
}
