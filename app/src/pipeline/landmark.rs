//! Body-part candidates from the pose-landmark network (MediaPipe BlazePose
//! GHUM lite, run by the integer engine of [`super::nn`]): the default
//! [`PartDetector`], feeding the association of §2.2.1.
//!
//! Per frame: choose a square crop — the previous frame's landmarks while
//! tracking (MediaPipe's rule) as long as their hip centre stays near the
//! foreground box, the followed person ([`super::follow`]); else the
//! foreground box; else the tracked person off the box (a panning camera
//! puts the box on the background); else the whole frame letterboxed; else
//! a search tile — and resample it to 256×256 RGB in integer arithmetic
//! ([`super::nn::crop`]), run the network, map its 33 body landmarks back
//! to working pixels in Q4, and turn them into the parts of DESIGN.md:
//! shoulders, elbows, wrists, hips, knees and ankles directly; neck and
//! pelvis as the midpoints of the shoulders and hips; head_top = nose +
//! 0.6 × (nose − neck) (the rule the real clips' truth uses). A segment's
//! score is the lower visibility of its two ends; the network's left/right
//! becomes a [`SideHint`], the association still decides. A pose-presence
//! score under [`LandmarkParams::min_presence`] gives no candidates. The
//! crop is not rotated (see [`super::nn::crop`]). This detector reports
//! the network only; [`super::combined`] adds the classical candidates
//! where it is unsure. [`LandmarkParams::net`] picks lite or full.
//!
//! # Search tiles (choice)
//!
//! MediaPipe finds the person with a detector network; the vendored
//! package's detector needs sparse tensors, so this detector searches with
//! the landmark network itself. A person a third to a half of the frame
//! tall is too small for it in the letterboxed frame: in
//! jhmdb_catch_goalkeeping's first frames (a goalkeeper at the right edge,
//! the camera panning, the foreground box on the goal) the letterbox gives
//! presence 0.01–0.33 and the box crop nothing. [`search_tiles`] squares of
//! two thirds of the frame's shorter side, overlapping by half (6 on
//! 320×240), give the person presence 0.59–1.00 — and a torso in the
//! trees 0.87, whose legs are at 0.03–0.07. So a tile is taken only for a
//! whole body (`whole_body`), and the first search of a clip tries every
//! tile at once (the most body-like wins); when none passes, the most
//! body-like one (`body_score`) is tried first in the next frame, then
//! one tile a frame in turn.
//!
//! A tile is a coarse detection, not a person-centred crop: where it holds
//! a person (presence ≥ [`LandmarkParams::min_presence`]) the network is
//! run again on the crop its landmarks give ([`crop_from_landmarks`]), as
//! MediaPipe's detector box only leads to the landmark network's first
//! crop, and the second answer is kept when it is at least as body-like.
//! In jhmdb_catch_goalkeeping's frame 0 the best tile sees the goalkeeper
//! at body score 0.39 (ankles unsure, so no whole body and no parts); its
//! landmarks' crop sees her at 0.99. A search costs up to 12 extra
//! inferences once and up to two a frame while nobody is found.
//!
//! # A second look at a jump (choice)
//!
//! The network can answer a nearly identical crop quite differently. In
//! the demo clip's arm raise (`kinogram-sim demo`), with both hands
//! overhead, the lite network puts both upper arms on the head in a few
//! frames and swaps the arms in others, while the same scene drawn
//! straight from the generator (without the clip file's YCbCr rounding)
//! is read right; the tracking crop then carries the bad answer into the
//! next frames, and the association can only choose between bad
//! candidates. So when the tracking crop's answer moves some limb point
//! more than a third of the torso from the last frame ([`jumped`]), the
//! network looks again in the foreground-box crop; where the two answers
//! disagree by as much, the one that moved the limbs less
//! ([`limb_drift`]) is kept. A true fast motion is read alike in both
//! crops and costs one inference more; a glitch rarely repeats in a crop
//! of another size and place.
//!
//! There is no second look in the frame after one that won. The box
//! answer is then the last frame's answer, and where the two crops hold
//! two steady opinions (a hold with the arms overhead: on `synth
//! --exercise arm-raise --seed 11` both crops swap the arms, the box
//! crop 14–19 px off the wrists, the tracking crop 6–7 px), the box
//! answer would win every frame at drift 0 against the tracking crop's
//! 82 px, although the tracking crop, taken from the box answer, is the
//! one to trust. Without this rule that clip's PCK fell from 0.970 to
//! 0.940 and failed the follow gate (`--test follow`).
//!
//! Measured (`assoc_vs_raw --real --synth --seeds 1,2`, raw / associated
//! / trajectories, without → with the second look): the 24 synthetic
//! calibration clips 0.911 / 0.914 / 0.924 → 0.916 / 0.917 / 0.924, no
//! clip's trajectories below its raw detections (2 of 29 before:
//! jumping_jacks_a, davis_dance-twirl); arm raise from the front raw
//! 0.938 → 0.985 (seed 1) and 0.963 → 0.981 (seed 2). After the
//! trajectories the side views' swaps rise (knee raise's legs 33.3 / 26.1
//! % → 35.9 / 37.0 %, side bend's arms 5.1 → 14.1 % on seed 1) while the
//! side bend's PCK rises (seed 1, 0.822 → 0.835).
//! On the shared real clips (not used to choose): davis_dance-twirl
//! 0.262 → 0.358 after the trajectories, jumping_jacks_a 0.996 → 0.995,
//! the other three unchanged. The full network (`--model full`, same
//! clips): synthetic 0.942 / 0.942 / 0.949 → 0.945 / 0.944 / 0.951, the
//! knee raise's leg swaps seen from the side 17.1 / 10.1 % → 0.0 / 1.7 %,
//! arm raise seed 1 from the front 0.990 → 0.977 after the trajectories;
//! report.json on the real clips jumping_jacks_a 0.999, taiji_hybrik
//! 0.991, bicep_curl 0.983, jhmdb_catch_goalkeeping 0.495 → 0.493,
//! davis_dance-twirl 0.615 → 0.577. On the demo clip the arm raise's left
//! shoulder maximum is 142.2° (179.6° without; truth 151.8°) and the
//! report's PCK 0.972 (0.967).
//!
//! # Which leg is near, seen from the side (measured, not solved)
//!
//! Seen exactly from the side, the two legs of a standing patient coincide
//! (the synthetic truth's ankles 0–3 px apart), so which leg rises in an
//! alternating knee raise is told only by which one the network names,
//! and it names the raised leg the near one. On `synth --exercise
//! knee-raise --view side --seed 1` (`render_candidates` with
//! `RC_HINTS=1`) lite names the raised far leg right for its first 10
//! frames, then wrong for the next 27 of the raise; on 3 repetitions the
//! third raise is named wrong nearly throughout, and seeds 2 and 3 have
//! runs of 22–35 wrong frames; the full network has runs of 7–27. Its depth
//! output (the landmarks' z) follows its names, so it tells nothing more.
//! Keeping the last frame's names when an answer is the last one with a
//! chain's sides exchanged (tried) fixed the first raise of seed 1 but not
//! the ones named wrong from their start: knee-raise side swaps 35.9 →
//! 26.5 % on seed 1 and 37.0 → 42.9 % on seed 2, jhmdb_catch_goalkeeping
//! 0.485 → 0.463. The association can only follow these names across the
//! rests where the legs coincide, which is why side views keep their side
//! swaps (see [`super::associate`]).
//!
//! Measured with the foreground in front of it, on every frame of the
//! shared clips (`cargo test --release -p kinogram-sim --test
//! landmark_detector -- --nocapture`), PCK@0.2: jumping_jacks_a 0.995
//! (0.996 without the second look at a jump), taiji_hybrik 0.990 (0.989),
//! bicep_curl 0.981 (agreement with MediaPipe heavy, whose output is their
//! truth), jhmdb_catch_goalkeeping 0.430 (accuracy against human labels,
//! the person found in 40 of 40 frames; 0.388 without the second look at
//! a tile, 0.352 without the tiles; in report.json, after the association
//! and the end-point trajectories, 0.485 — MediaPipe's own runtime with
//! the same lite model gets 0.497 there), davis_dance-twirl 0.357 (0.264;
//! agreement; a twirling dancer under a panning camera). Inferences: 169
//! for jumping_jacks_a's 159 frames, 461 for taiji_hybrik's 412, 67 for
//! bicep_curl's 67 and 151 for davis_dance-twirl's 90 (the extra ones are
//! second looks at jumps and, where the tracking crop loses the person,
//! other crops). Heap
//! 4,888,172 bytes (engine, weights, crop buffer).

use super::background::{BBox, ForegroundFrame};
use super::image::Plane;
use super::nn::crop::{Crop, CROP};
use super::nn::engine::{sigmoid_q15, Engine};
use super::nn::model::OUT_FRAC;
use super::nn::{LoadError, Net};
use super::parts::{
    Candidate, DetectorInput, FrameParts, PartDetector, PartType, Pt, SideHint, COORD_ONE,
    SCORE_ONE,
};

/// Landmarks of the body the parts use (MediaPipe's 33-point topology).
pub const N_LANDMARKS: usize = 33;
/// Points kept per frame: the 33 body landmarks and the two alignment
/// points (33: hip centre, 34: the end of the body-radius vector) that
/// MediaPipe's tracking derives the next crop from.
pub const N_POINTS: usize = 35;
/// MediaPipe landmark indices.
pub mod idx {
    /// Nose.
    pub const NOSE: usize = 0;
    /// Left shoulder (the person's left).
    pub const L_SHOULDER: usize = 11;
    /// Right shoulder.
    pub const R_SHOULDER: usize = 12;
    /// Left elbow.
    pub const L_ELBOW: usize = 13;
    /// Right elbow.
    pub const R_ELBOW: usize = 14;
    /// Left wrist.
    pub const L_WRIST: usize = 15;
    /// Right wrist.
    pub const R_WRIST: usize = 16;
    /// Left hip.
    pub const L_HIP: usize = 23;
    /// Right hip.
    pub const R_HIP: usize = 24;
    /// Left knee.
    pub const L_KNEE: usize = 25;
    /// Right knee.
    pub const R_KNEE: usize = 26;
    /// Left ankle.
    pub const L_ANKLE: usize = 27;
    /// Right ankle.
    pub const R_ANKLE: usize = 28;
}

/// The network's body landmarks of one frame, in working pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Landmarks {
    /// Positions, Q4 working pixels.
    pub pts: [Pt; N_POINTS],
    /// Visibility, Q15 ([`SCORE_ONE`] = 1.0).
    pub vis: [u16; N_POINTS],
    /// Pose presence, Q15.
    pub presence: u16,
}

impl Default for Landmarks {
    fn default() -> Self {
        Self {
            pts: [Pt::default(); N_POINTS],
            vis: [0; N_POINTS],
            presence: 0,
        }
    }
}

fn mid(a: Pt, b: Pt) -> Pt {
    Pt::new((a.x + b.x) / 2, (a.y + b.y) / 2)
}

/// Writes the parts of `l` into `out` (cleared first).
pub fn parts_from_landmarks(l: &Landmarks, out: &mut FrameParts) {
    use idx::*;
    out.clear();
    let p = |i: usize| l.pts[i];
    let v = |i: usize| l.vis[i];
    let neck = mid(p(L_SHOULDER), p(R_SHOULDER));
    let neck_v = v(L_SHOULDER).min(v(R_SHOULDER));
    let pelvis = mid(p(L_HIP), p(R_HIP));
    let pelvis_v = v(L_HIP).min(v(R_HIP));
    let nose = p(NOSE);
    // head_top = nose + 0.6 (nose − neck) = nose + 3 (nose − neck) / 5.
    let head_top = Pt::new(
        nose.x + (3 * (nose.x - neck.x)) / 5,
        nose.y + (3 * (nose.y - neck.y)) / 5,
    );
    let seg = |a: Pt, b: Pt, s: u16, side: SideHint| Candidate {
        proximal: a,
        distal: b,
        score: s,
        side,
    };
    out.list_mut(PartType::Head).insert(seg(
        neck,
        head_top,
        neck_v.min(v(NOSE)),
        SideHint::Unknown,
    ));
    out.list_mut(PartType::Torso).insert(seg(
        neck,
        pelvis,
        neck_v.min(pelvis_v),
        SideHint::Unknown,
    ));
    let limbs = [
        (PartType::UpperArm, L_SHOULDER, L_ELBOW, SideHint::Left),
        (PartType::UpperArm, R_SHOULDER, R_ELBOW, SideHint::Right),
        (PartType::LowerArm, L_ELBOW, L_WRIST, SideHint::Left),
        (PartType::LowerArm, R_ELBOW, R_WRIST, SideHint::Right),
        (PartType::UpperLeg, L_HIP, L_KNEE, SideHint::Left),
        (PartType::UpperLeg, R_HIP, R_KNEE, SideHint::Right),
        (PartType::LowerLeg, L_KNEE, L_ANKLE, SideHint::Left),
        (PartType::LowerLeg, R_KNEE, R_ANKLE, SideHint::Right),
    ];
    for (t, a, b, side) in limbs {
        out.list_mut(t)
            .insert(seg(p(a), p(b), v(a).min(v(b)), side));
    }
}

/// The landmarks [`jumped`] and [`limb_drift`] compare: shoulders,
/// elbows, wrists, hips, knees and ankles.
pub const LIMB_POINTS: [usize; 12] = [
    idx::L_SHOULDER,
    idx::R_SHOULDER,
    idx::L_ELBOW,
    idx::R_ELBOW,
    idx::L_WRIST,
    idx::R_WRIST,
    idx::L_HIP,
    idx::R_HIP,
    idx::L_KNEE,
    idx::R_KNEE,
    idx::L_ANKLE,
    idx::R_ANKLE,
];

/// Sum over [`LIMB_POINTS`] of how far each moved from `a` to `b`, Q4 px.
pub fn limb_drift(a: &Landmarks, b: &Landmarks) -> i64 {
    LIMB_POINTS
        .iter()
        .map(|&k| a.pts[k].dist(b.pts[k]))
        .fold(0i64, i64::saturating_add)
}

/// Whether some point of [`LIMB_POINTS`] moved more than a third of `a`'s
/// torso (shoulder centre to hip centre) from `a` to `b`: a glitch of the
/// network, or a fast limb, worth a second look (see the module doc).
pub fn jumped(a: &Landmarks, b: &Landmarks) -> bool {
    let torso = mid(a.pts[idx::L_SHOULDER], a.pts[idx::R_SHOULDER])
        .dist(mid(a.pts[idx::L_HIP], a.pts[idx::R_HIP]));
    LIMB_POINTS
        .iter()
        .any(|&k| a.pts[k].dist(b.pts[k]).saturating_mul(3) > torso)
}

/// The crop MediaPipe's tracking takes from the previous landmarks: a square
/// centred on the hip centre (point 33) with side 2.5 × the distance to
/// point 34 (twice the body radius, enlarged by MediaPipe's 1.25).
pub fn crop_from_landmarks(l: &Landmarks) -> Crop {
    let (c, e) = (l.pts[33], l.pts[34]);
    let d2 = u64::try_from(c.dist2(e)).unwrap_or(0);
    let r = i32::try_from(d2.isqrt()).unwrap_or(i32::MAX / 4);
    Crop::centred(c, r.saturating_mul(5) / 2)
}

/// Whether the landmarks' hip centre (point 33) lies on the followed
/// person: inside the foreground box grown by half its size on each side
/// (true without a box).
pub fn on_followed(l: &Landmarks, fg: &ForegroundFrame) -> bool {
    let Some(b) = fg.bbox else { return true };
    let (x0, y0) = (i32::from(b.x0) * COORD_ONE, i32::from(b.y0) * COORD_ONE);
    let (x1, y1) = (i32::from(b.x1) * COORD_ONE, i32::from(b.y1) * COORD_ONE);
    let (gx, gy) = ((x1 - x0) / 2, (y1 - y0) / 2);
    let c = l.pts[33];
    (x0 - gx..=x1 + gx).contains(&c.x) && (y0 - gy..=y1 + gy).contains(&c.y)
}

/// Search tiles per frame size: the squares of side `2/3 · min(w, h)` on a
/// grid of half-side steps (the last one flush with the far edge), 6 on a
/// 320×240 frame. A person a third to a half of the frame tall is too
/// small for the network in the letterboxed frame (jhmdb_catch_goalkeeping's
/// first frames: presence 0.01) and fills such a tile (0.59–1.00).
pub fn search_tiles(w: usize, h: usize) -> usize {
    let (nx, ny) = tile_grid(w, h);
    nx * ny
}

/// Tile `k` (modulo [`search_tiles`]) of the `w`×`h` frame, rows first.
pub fn search_tile(w: usize, h: usize, k: usize) -> Crop {
    let (nx, ny) = tile_grid(w, h);
    let k = k % (nx * ny).max(1);
    let side = tile_side(w, h);
    let at = |i: usize, n: usize, len: usize| {
        let step = (side / 2).max(1);
        if i + 1 == n {
            len.saturating_sub(side)
        } else {
            i * step
        }
    };
    let q = |v: usize| i32::try_from(v).unwrap_or(i32::MAX / 64) * COORD_ONE;
    let (x, y) = (at(k % nx, nx, w), at(k / nx, ny, h));
    Crop::centred(Pt::new(q(x) + q(side) / 2, q(y) + q(side) / 2), q(side))
}

fn tile_side(w: usize, h: usize) -> usize {
    (w.min(h) * 2 / 3).max(1)
}

/// Tiles across and down: half-side steps until one reaches the far edge.
fn tile_grid(w: usize, h: usize) -> (usize, usize) {
    let side = tile_side(w, h);
    let n = |len: usize| {
        if len <= side {
            1
        } else {
            (len - side).div_ceil((side / 2).max(1)) + 1
        }
    };
    (n(w), n(h))
}

/// Whether shoulders and hips, one knee and one ankle are each visible at
/// ½ or more.
fn whole_body(l: &Landmarks) -> bool {
    body_visibility(l) >= SCORE_ONE / 2
}

/// The least of the shoulders' and hips' visibilities, the better knee's
/// and the better ankle's (Q15): [`whole_body`] as a grade.
fn body_visibility(l: &Landmarks) -> u16 {
    use idx::*;
    let v = |i: usize| l.vis[i];
    [
        v(L_SHOULDER),
        v(R_SHOULDER),
        v(L_HIP),
        v(R_HIP),
        v(L_KNEE).max(v(R_KNEE)),
        v(L_ANKLE).max(v(R_ANKLE)),
    ]
    .into_iter()
    .min()
    .unwrap_or(0)
}

/// How much `l` looks like a whole person (Q15): the lower of its presence
/// and [`body_visibility`], so a torso in the trees (legs at 0.03–0.07)
/// ranks below a small person whose ankles are not yet sure (0.39).
fn body_score(l: &Landmarks) -> u16 {
    l.presence.min(body_visibility(l))
}

/// Clamps a Q15 score.
pub fn score_q15(v: i32) -> u16 {
    u16::try_from(v.clamp(0, i32::from(SCORE_ONE))).unwrap_or(SCORE_ONE)
}

/// Settings of the [`LandmarkDetector`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LandmarkParams {
    /// Pose presence (Q15) below which a frame has no candidates and the
    /// tracking crop is dropped (MediaPipe's own threshold is 0.5).
    pub min_presence: u16,
    /// Side of the crop around a foreground box, as a multiple of the box's
    /// longer side, in 1/4 (5 = 1.25×, MediaPipe's ROI enlargement).
    pub box_scale_quarters: i32,
    /// Which vendored network runs.
    pub net: Net,
}

impl Default for LandmarkParams {
    fn default() -> Self {
        Self {
            min_presence: SCORE_ONE / 2,
            box_scale_quarters: 5,
            net: Net::Lite,
        }
    }
}

/// The landmark-network part detector (see the module doc).
#[derive(Debug, Clone)]
pub struct LandmarkDetector {
    engine: Engine,
    params: LandmarkParams,
    rgb: Vec<u8>,
    /// Landmarks of the previous frame while tracking.
    tracked: Option<Landmarks>,
    last: Option<Landmarks>,
    inferences: u64,
    /// The next [`search_tile`] to try while nobody is found.
    search_next: usize,
    /// Whether the clip's first search (every tile at once) is done.
    searched: bool,
    /// Whether the previous frame's answer came from a second look.
    second_won: bool,
}

impl LandmarkDetector {
    /// The detector running the vendored, quantised network
    /// `params.net` (compiled in).
    pub fn new(params: LandmarkParams) -> Result<Self, LoadError> {
        Ok(Self::with_engine(params.net.engine()?, params))
    }

    /// The detector running `engine`.
    pub fn with_engine(engine: Engine, params: LandmarkParams) -> Self {
        Self {
            engine,
            params,
            rgb: vec![0; CROP * CROP * 3],
            tracked: None,
            last: None,
            inferences: 0,
            search_next: 0,
            searched: false,
            second_won: false,
        }
    }

    /// The landmarks of the last frame, `None` when it had no person.
    pub fn last_landmarks(&self) -> Option<&Landmarks> {
        self.last.as_ref()
    }

    /// Network runs so far (one per frame while tracking; when the person
    /// is lost, the tracking crop, the foreground box, the whole frame and
    /// one search tile — every tile on the clip's first search).
    pub fn inferences(&self) -> u64 {
        self.inferences
    }

    /// Runs the network on `crop` of `rgb` into landmarks.
    fn infer(&mut self, rgb: &Plane, crop: &Crop) -> Landmarks {
        crop.sample_mut(rgb, &mut self.rgb);
        self.run_sampled(crop)
    }

    /// Runs the network on the crop buffer, sampled from `crop`.
    fn run_sampled(&mut self, crop: &Crop) -> Landmarks {
        self.engine.run(&self.rgb);
        self.inferences += 1;
        let raw = self.engine.landmarks();
        let mut l = Landmarks::default();
        for k in 0..N_POINTS.min(raw.len() / 5) {
            l.pts[k] = crop.to_frame(raw[5 * k], raw[5 * k + 1], OUT_FRAC);
            l.vis[k] = sigmoid_q15(raw[5 * k + 3]);
        }
        l.presence = sigmoid_q15(self.engine.pose_flag());
        l
    }

    /// The crop around the foreground box, or the letterboxed frame.
    fn fresh_crop(&self, fg: &ForegroundFrame) -> Crop {
        match fg.bbox {
            Some(b) => {
                let (x0, y0) = (i32::from(b.x0), i32::from(b.y0));
                let (x1, y1) = (i32::from(b.x1), i32::from(b.y1));
                let c = Pt::new((x0 + x1) * COORD_ONE / 2, (y0 + y1) * COORD_ONE / 2);
                let side = (x1 - x0).max(y1 - y0) * COORD_ONE * self.params.box_scale_quarters / 4;
                Crop::centred(c, side)
            }
            None => Crop::letterbox(fg.width, fg.height),
        }
    }
}

impl PartDetector for LandmarkDetector {
    fn detect(&mut self, input: &DetectorInput<'_>, out: &mut FrameParts) {
        out.clear();
        self.last = None;
        let Some(rgb) = input.frame.rgb.as_ref() else {
            self.tracked = None;
            return;
        };
        // Crops in order until one holds a person: the tracking crop, the
        // foreground box, the whole frame letterboxed (a wrong box — a
        // ball, a moving background — must not hide the person), then one
        // search tile. The tracking crop must stay on the followed person:
        // off the foreground box, the box crop takes over if it holds a
        // person, else the tracked one is kept (a panning camera moves the
        // box onto the background).
        let (w, h) = (input.foreground.width, input.foreground.height);
        let min = self.params.min_presence;
        let mut found = None;
        let mut off_box = None;
        let mut from_tracking = false;
        if let Some(t) = self.tracked {
            let l = self.infer(rgb, &crop_from_landmarks(&t));
            if l.presence >= min {
                if on_followed(&l, input.foreground) {
                    found = Some(l);
                    from_tracking = true;
                } else {
                    off_box = Some(l);
                }
            }
        }
        if found.is_none() && input.foreground.bbox.is_some() {
            let l = self.infer(rgb, &self.fresh_crop(input.foreground));
            found = (l.presence >= min).then_some(l);
        }
        found = found.or(off_box);
        let mut won_now = false;
        // A jump from the tracking crop gets a second look in the box crop
        // (see the module doc): where the two disagree, the answer that
        // moved the limbs less is kept; none right after a second look won.
        if let (Some(t), Some(l), Some(_)) = (self.tracked, found, input.foreground.bbox) {
            if from_tracking && !self.second_won && jumped(&t, &l) {
                let r = self.infer(rgb, &self.fresh_crop(input.foreground));
                won_now =
                    r.presence >= min && jumped(&l, &r) && limb_drift(&t, &r) < limb_drift(&t, &l);
                if won_now {
                    found = Some(r);
                }
            }
        }
        if found.is_none() {
            let l = self.infer(rgb, &Crop::letterbox(w, h));
            found = (l.presence >= min).then_some(l);
        }
        if found.is_none() {
            // Every tile on the first search of a clip (the best whole
            // body wins; without one, the most body-like tile is tried
            // first next frame), one tile a frame after that.
            let tiles = search_tiles(w, h);
            let n = if self.searched { 1 } else { tiles };
            let first = self.search_next;
            let mut likest = (0u16, first);
            let mut best: Option<(u16, Landmarks)> = None;
            for k in (first..first + n).map(|k| k % tiles) {
                let mut l = self.infer(rgb, &search_tile(w, h, k));
                if l.presence >= min {
                    // A tile is a coarse detection: the network sees the
                    // person again in the crop its landmarks give, as
                    // MediaPipe's detector box leads to its first crop.
                    let r = self.infer(rgb, &crop_from_landmarks(&l));
                    if r.presence >= min && body_score(&r) >= body_score(&l) {
                        l = r;
                    }
                }
                let b = body_score(&l);
                if b > likest.0 {
                    likest = (b, k);
                }
                if l.presence >= min && whole_body(&l) && best.is_none_or(|f| f.0 < b) {
                    best = Some((b, l));
                }
            }
            found = best.map(|b| b.1);
            self.search_next = if self.searched || found.is_some() {
                (first + n) % tiles
            } else {
                likest.1
            };
            self.searched = true;
        }
        let Some(l) = found else {
            self.tracked = None;
            return;
        };
        self.tracked = Some(l);
        self.second_won = won_now;
        self.last = Some(l);
        parts_from_landmarks(&l, out);
    }

    fn heap_bytes(&self) -> usize {
        self.engine.heap_bytes() + self.rgb.len()
    }

    fn name(&self) -> &'static str {
        "landmark"
    }

    fn reset(&mut self) {
        self.tracked = None;
        self.last = None;
        self.search_next = 0;
        self.searched = false;
        self.second_won = false;
    }

    /// One inference on each side of the frame beside `followed` (when at
    /// least an eighth of the width): a square as tall as the frame centred
    /// on that side, with `followed` (grown by an eighth of its size)
    /// blacked out, so the network cannot find the followed person again.
    /// A second person is a pose there with its hip centre outside
    /// `followed` and a whole body: shoulders and hips, and a knee and an
    /// ankle, each visible at ½ or more (the network also "finds" a torso
    /// in a poster, but not its legs). Without colour the network cannot
    /// look (`None`); with no room beside `followed`, nobody is there.
    fn person_beside(&mut self, input: &DetectorInput<'_>, followed: BBox) -> Option<bool> {
        let rgb = input.frame.rgb.as_ref()?;
        let (w, h) = (input.foreground.width, input.foreground.height);
        let q = |v: usize| i32::try_from(v).unwrap_or(i32::MAX / 64) * COORD_ONE;
        let (wq, hq) = (q(w), q(h));
        let (gx, gy) = (
            i32::from(followed.x1.saturating_sub(followed.x0)) * COORD_ONE / 8,
            i32::from(followed.y1.saturating_sub(followed.y0)) * COORD_ONE / 8,
        );
        let bx0 = i32::from(followed.x0) * COORD_ONE - gx;
        let bx1 = i32::from(followed.x1) * COORD_ONE + gx;
        let (by0, by1) = (
            i32::from(followed.y0) * COORD_ONE - gy,
            i32::from(followed.y1) * COORD_ONE + gy,
        );
        for (a, b) in [(0, bx0), (bx1, wq)] {
            if (b - a) * 8 < wq {
                continue;
            }
            let crop = Crop::centred(Pt::new((a + b) / 2, hq / 2), hq.max(b - a));
            crop.sample_mut(rgb, &mut self.rgb);
            // Crop pixel u covers working x = left + u · side / 256.
            let to_u = |x: i32, o: i32| {
                let u = i64::from(x - o) * CROP as i64 / i64::from(crop.side.max(1));
                usize::try_from(u.clamp(0, CROP as i64)).unwrap_or(0)
            };
            let (u0, u1) = (to_u(bx0, crop.left), to_u(bx1, crop.left));
            let (v0, v1) = (to_u(by0, crop.top), to_u(by1, crop.top));
            for v in v0..v1 {
                self.rgb[3 * (v * CROP + u0)..3 * (v * CROP + u1)].fill(0);
            }
            let l = self.run_sampled(&crop);
            if l.presence >= self.params.min_presence
                && !(bx0..=bx1).contains(&l.pts[33].x)
                && whole_body(&l)
            {
                return Some(true);
            }
        }
        Some(false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A standing body: shoulders at y = 40 px, hips at y = 100 px (a
    /// torso of 60 px), every limb point a little below its parent.
    fn standing() -> Landmarks {
        let mut l = Landmarks::default();
        let px = |x: i32, y: i32| Pt::new(x * COORD_ONE, y * COORD_ONE);
        for (k, x, y) in [
            (idx::L_SHOULDER, 180, 40),
            (idx::R_SHOULDER, 140, 40),
            (idx::L_ELBOW, 185, 70),
            (idx::R_ELBOW, 135, 70),
            (idx::L_WRIST, 186, 95),
            (idx::R_WRIST, 134, 95),
            (idx::L_HIP, 172, 100),
            (idx::R_HIP, 148, 100),
            (idx::L_KNEE, 173, 140),
            (idx::R_KNEE, 147, 140),
            (idx::L_ANKLE, 173, 180),
            (idx::R_ANKLE, 147, 180),
        ] {
            l.pts[k] = px(x, y);
        }
        l
    }

    #[test]
    fn a_third_of_the_torso_in_one_frame_is_a_jump() {
        let a = standing();
        assert!(!jumped(&a, &a));
        assert_eq!(limb_drift(&a, &a), 0);
        // The left wrist 19 px away (under a third of the 60 px torso): no
        // jump; 21 px: a jump.
        let mut b = a;
        b.pts[idx::L_WRIST].y -= 19 * COORD_ONE;
        assert!(!jumped(&a, &b));
        assert_eq!(limb_drift(&a, &b), i64::from(19 * COORD_ONE));
        b.pts[idx::L_WRIST].y -= 2 * COORD_ONE;
        assert!(jumped(&a, &b));
        // Left and right arms exchanged (a side swap of the network): a
        // jump, and far more drift than the arm that really moved.
        let mut swapped = a;
        for (l, r) in [(idx::L_ELBOW, idx::R_ELBOW), (idx::L_WRIST, idx::R_WRIST)] {
            swapped.pts.swap(l, r);
        }
        assert!(jumped(&a, &swapped));
        assert!(limb_drift(&a, &swapped) > limb_drift(&a, &b));
        // The face and the alignment points do not count.
        let mut c = a;
        c.pts[idx::NOSE].x += 100 * COORD_ONE;
        c.pts[33].x += 100 * COORD_ONE;
        assert!(!jumped(&a, &c));
        assert_eq!(limb_drift(&a, &c), 0);
    }

    #[test]
    fn search_tiles_cover_a_320_by_240_frame_in_six_squares() {
        assert_eq!(search_tiles(320, 240), 6);
        let px = |v: i32| v * COORD_ONE;
        let at: Vec<(i32, i32, i32)> = (0..6)
            .map(|k| {
                let c = search_tile(320, 240, k);
                (c.left, c.top, c.side)
            })
            .collect();
        for (k, (x, y)) in [(0, 0), (80, 0), (160, 0), (0, 80), (80, 80), (160, 80)]
            .into_iter()
            .enumerate()
        {
            assert_eq!(at[k], (px(x), px(y), px(160)), "tile {k}");
        }
        // Indices wrap.
        assert_eq!(search_tile(320, 240, 7), search_tile(320, 240, 1));
    }

    #[test]
    fn search_tiles_of_odd_and_tiny_frames_stay_inside() {
        let q = |v: usize| i32::try_from(v).unwrap() * COORD_ONE;
        for (w, h) in [(1, 1), (2, 3), (240, 320), (1280, 720), (17, 400)] {
            let n = search_tiles(w, h);
            assert!(n >= 1, "{w}x{h}");
            for k in 0..n {
                let c = search_tile(w, h, k);
                let (wq, hq) = (q(w), q(h));
                assert!(c.left >= 0 && c.top >= 0, "{w}x{h} tile {k}: {c:?}");
                assert!(
                    c.left + c.side <= wq && c.top + c.side <= hq,
                    "{w}x{h} tile {k}: {c:?}"
                );
            }
            // The last tile reaches the far corner.
            let c = search_tile(w, h, n - 1);
            let s = tile_side(w, h);
            assert_eq!((c.left, c.top), (q(w - s), q(h - s)), "{w}x{h}");
        }
    }

    #[test]
    fn body_score_ranks_a_small_person_above_a_torso_without_legs() {
        let mut person = Landmarks::default();
        let mut torso = Landmarks::default();
        person.presence = 19_300; // 0.59
        torso.presence = 28_500; // 0.87
        for i in [idx::L_SHOULDER, idx::R_SHOULDER, idx::L_HIP, idx::R_HIP] {
            person.vis[i] = 31_000;
            torso.vis[i] = 30_000;
        }
        person.vis[idx::R_KNEE] = 18_700;
        person.vis[idx::R_ANKLE] = 12_800;
        torso.vis[idx::L_KNEE] = 2_300;
        torso.vis[idx::L_ANKLE] = 1_000;
        assert_eq!(body_score(&person), 12_800);
        assert_eq!(body_score(&torso), 1_000);
        assert!(!whole_body(&person) && !whole_body(&torso));
        person.vis[idx::R_ANKLE] = 20_000;
        assert!(whole_body(&person));
        assert_eq!(body_score(&person), 18_700);
    }
}
