//! Scoring a `report.json` against a `truth.json` (both formats fixed in
//! DESIGN.md): sub-action boundaries and body-part positions. This is what
//! `kinogram-sim eval REPORT TRUTH` prints, as pretty JSON of [`Evaluation`].
//!
//! # Boundaries
//!
//! - The *predicted* boundaries are the `start` of every report segment except
//!   the first (which starts the clip at frame 0), sorted. The *true* ones are
//!   the truth's `boundaries`.
//! - Tolerance, in frames: `tol = max(2, s × fps)` with `s = 0.1 s` (the main
//!   score) and `s = 0.3 s` (a looser one); `fps` is the truth's. A predicted
//!   boundary `p` can match a true one `t` when `|p − t| <= tol` (so exactly
//!   `tol` frames off matches, one more does not).
//! - Matching is one-to-one and maximum. Both lists are swept in ascending
//!   order: if the two current points are within `tol` they are matched and
//!   both advance, otherwise the smaller one advances. This is optimal: when
//!   the smaller point `a` is farther than `tol` from the other list's current
//!   point `b`, it is farther from every later point of that list too (they
//!   are `>= b`), and every earlier point of that list has already been
//!   matched or passed over because it was too far from a point `<= a`; so `a`
//!   can match nothing still free. When `a` and `b` are within `tol`, any
//!   maximum matching can be changed to contain `(a, b)` without losing a pair
//!   (the usual exchange argument for intervals on a line). A test checks the
//!   sweep against a general bipartite matching.
//! - `precision = matched / predicted`, `recall = matched / true`,
//!   `F1 = 2PR / (P + R)` (0 when `P + R = 0`). Conventions for empty sets: no
//!   true and no predicted boundary gives `P = R = F1 = 1`; exactly one of the
//!   two sets empty gives `P = R = F1 = 0`.
//! - Chance level (`chance_f1`): the F1 that `k` evenly spaced boundaries get
//!   at the same tolerance, with `k` the number of *true* boundaries, placed at
//!   `round(i·N / (k+1))` for `i = 1..k`, `N` the number of frames. It needs
//!   only the truth, so it is given even when the report has no segments (with
//!   `k = 0` it is 1 by the convention above).
//! - A report without `segments` gets `null` (not zero) for `n_pred`,
//!   `matched`, `precision`, `recall` and `f1`, and `"segments"` in `missing`.
//!
//! # Joints (PCK@0.2)
//!
//! - Frames where the truth's `neck` or `pelvis` is `null` (or absent) are
//!   skipped entirely, for every joint, and counted in `skipped_frames`. In
//!   every other frame each of the 15 truth joints that is not `null` counts
//!   once, and it is *correct* when the predicted point is within (`<=`)
//!   `0.2 × |neck − pelvis|` of it, both taken from the truth of that frame.
//! - Predicted joints come from the part segments (proximal → distal):
//!   `head_top` = head end, `neck` = torso start, `pelvis` = torso end;
//!   shoulder = `upper_arm_i` start, elbow = mean of `upper_arm_i` end and
//!   `lower_arm_i` start (only one of them if the other is `null`), wrist =
//!   `lower_arm_i` end; hip, knee, ankle likewise from `upper_leg_i` and
//!   `lower_leg_i`. A joint whose parts are missing (no `parts` at all, the
//!   name absent, or `null` in that frame) is a miss.
//! - Limb index 1/2 is not left/right. For each of the two chains (arms:
//!   shoulder, elbow, wrist; legs: hip, knee, ankle) one mapping, `"1=left"`
//!   (`_1` is `_l`, `_2` is `_r`) or `"1=right"`, is chosen for the whole clip:
//!   the one with the least total error, summed over counted frames and the
//!   chain's six truth joints that are present, of the distance to the mapped
//!   prediction. A missing prediction for a present truth joint costs a fixed
//!   error, the true neck–pelvis distance of that frame (five times the PCK
//!   radius, so worse than any correct joint, and the same whichever side it
//!   falls on when both sides are present, so it does not bias the choice). On
//!   a tie the clip mapping is `"1=left"`.
//! - `pck` uses the clip mappings. `pck_per_frame_mapping` is the same score
//!   with the mapping chosen again in every frame, per chain, by the same least
//!   error (a tie in a frame keeps the clip's mapping).
//! - `side_swap_rate`, per chain: among the counted frames where a swap of
//!   that chain is observable — some joint of the chain has both truth sides
//!   present and more than two PCK radii apart, so no prediction is correct
//!   for both (in a side view the two arms at rest are not) — the fraction
//!   whose own mapping differs from the clip's; `overall` pools both chains'
//!   frames.
//! - `per_joint` gives the PCK of each truth joint name under the clip
//!   mappings, with its counts. A rate over zero items is `null`.

use std::collections::BTreeMap;
use std::path::Path;

use kinogram::report::Report;
use serde::Serialize;

use crate::error::SimError;
use crate::truth::{Truth, JOINT_NAMES};

/// The PCK radius as a fraction of the true neck–pelvis distance.
pub const PCK_FRACTION: f64 = 0.2;

/// Boundary tolerances are never below this many frames.
pub const MIN_TOLERANCE_FRAMES: f64 = 2.0;

/// Slack for the `<=` tolerance test, so `fps × s` that lands a hair under a
/// whole number of frames still admits that number.
const TOLERANCE_SLACK: f64 = 1e-9;

/// The ten part names of DESIGN.md.
const PART_NAMES: [&str; 10] = [
    "head",
    "torso",
    "upper_arm_1",
    "upper_arm_2",
    "lower_arm_1",
    "lower_arm_2",
    "upper_leg_1",
    "upper_leg_2",
    "lower_leg_1",
    "lower_leg_2",
];

/// Index of `neck` and `pelvis` in [`JOINT_NAMES`].
const NECK: usize = 1;
const PELVIS: usize = 2;
/// First index of each chain's six joints (`_l` then `_r`) in [`JOINT_NAMES`].
const CHAIN_BASE: [usize; 2] = [3, 9];
/// Upper and lower part name stems of each chain.
const CHAIN_PARTS: [(&str, &str); 2] = [("upper_arm", "lower_arm"), ("upper_leg", "lower_leg")];

/// The score of one report against one truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// Frames in the clip (the same in report and truth).
    pub frames: usize,
    /// The truth's frame rate, used for the tolerances.
    pub fps: f64,
    /// Report fields the scores needed but did not find: `"segments"`,
    /// `"parts"` (the whole map), or `"parts.<name>"` for an absent part.
    pub missing: Vec<String>,
    /// Sub-action boundaries.
    pub boundaries: BoundaryEval,
    /// Joint positions.
    pub pose: PoseEval,
}

/// Boundary scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoundaryEval {
    /// True boundaries.
    pub n_true: usize,
    /// Predicted boundaries; `None` without report segments.
    pub n_pred: Option<usize>,
    /// Scores at `max(2 frames, 0.1 s)`.
    pub at_0_1s: ToleranceEval,
    /// Scores at `max(2 frames, 0.3 s)`.
    pub at_0_3s: ToleranceEval,
}

/// Boundary scores at one tolerance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ToleranceEval {
    /// The tolerance in frames (may be fractional).
    pub tol_frames: f64,
    /// Matched pairs; `None` without report segments.
    pub matched: Option<usize>,
    /// Matched / predicted.
    pub precision: Option<f64>,
    /// Matched / true.
    pub recall: Option<f64>,
    /// Harmonic mean of precision and recall.
    pub f1: Option<f64>,
    /// F1 of as many evenly spaced boundaries as there are true ones.
    pub chance_f1: f64,
}

/// How limb index 1/2 maps to the person's left/right.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Mapping {
    /// `_1` is `_l`, `_2` is `_r`.
    #[serde(rename = "1=left")]
    OneLeft,
    /// `_1` is `_r`, `_2` is `_l`.
    #[serde(rename = "1=right")]
    OneRight,
}

/// One value per limb chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct PerChain<T> {
    /// Shoulder, elbow, wrist.
    pub arms: T,
    /// Hip, knee, ankle.
    pub legs: T,
}

/// Frames whose own best mapping differs from the clip's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SwapRate {
    /// `swapped / frames`; `None` when `frames` is 0.
    pub rate: Option<f64>,
    /// Frames whose own mapping differs from the clip's.
    pub swapped: usize,
    /// Counted frames with at least one present truth joint in the chain.
    pub frames: usize,
}

/// Side-swap rates per chain and pooled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SwapRates {
    /// Arm chain.
    pub arms: SwapRate,
    /// Leg chain.
    pub legs: SwapRate,
    /// Both chains' frames pooled.
    pub overall: SwapRate,
}

/// PCK of one joint name.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JointPck {
    /// `correct / counted`; `None` when `counted` is 0.
    pub pck: Option<f64>,
    /// Correct predictions.
    pub correct: usize,
    /// Truth entries counted.
    pub counted: usize,
}

/// Joint scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseEval {
    /// PCK@0.2 with the clip mappings; `None` when no joint counted.
    pub pck: Option<f64>,
    /// PCK@0.2 with the mapping chosen per frame and chain.
    pub pck_per_frame_mapping: Option<f64>,
    /// Truth joints counted.
    pub n_joints_counted: usize,
    /// Of those, correct under the clip mappings.
    pub n_correct: usize,
    /// Of those, correct under the per-frame mappings.
    pub n_correct_per_frame_mapping: usize,
    /// Frames left out because the truth's neck or pelvis is missing.
    pub skipped_frames: usize,
    /// The clip mapping of each chain.
    pub mapping: PerChain<Mapping>,
    /// How often a frame's own best mapping differs from the clip's.
    pub side_swap_rate: SwapRates,
    /// PCK per truth joint name (all 15), under the clip mappings.
    pub per_joint: BTreeMap<String, JointPck>,
}

impl PoseEval {
    /// The per-joint PCK as one line: `"ankle_l 0.93, ankle_r -, ..."`
    /// (`-` where the joint never counted).
    pub fn per_joint_text(&self) -> String {
        let per: Vec<String> = self
            .per_joint
            .iter()
            .map(|(j, p)| format!("{j} {}", p.pck.map_or("-".into(), |v| format!("{v:.2}"))))
            .collect();
        per.join(", ")
    }
}

/// Reads a `report.json`; errors name the file.
pub fn load_report(path: &Path) -> Result<Report, SimError> {
    let name = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| SimError::io(&name, &e))?;
    let r: Report = serde_json::from_str(&text)
        .map_err(|e| SimError::format(&name, format!("not a report.json: {e}")))?;
    if r.kinogram_report != 1 {
        return Err(SimError::format(&name, "kinogram_report must be 1"));
    }
    Ok(r)
}

/// Loads `report` and `truth` and scores one against the other. Errors name
/// the file they concern (a frame-count mismatch names the report).
pub fn eval_files(report: &Path, truth: &Path) -> Result<Evaluation, SimError> {
    let r = load_report(report)?;
    let t = Truth::load(truth)?;
    evaluate(&r, &t)
        .map_err(|m| SimError::format(report.display(), format!("{m} (truth {})", truth.display())))
}

/// Scores `report` against `truth` (see the module doc for every metric).
/// Fails when the two disagree on the number of frames, or a report part does
/// not have one entry per frame.
pub fn evaluate(report: &Report, truth: &Truth) -> Result<Evaluation, String> {
    let n = truth.frames;
    if report.input.frames != n {
        return Err(format!(
            "report has {} frames but the truth has {n}",
            report.input.frames
        ));
    }
    let mut missing = Vec::new();
    if report.segments.is_none() {
        missing.push("segments".to_string());
    }
    match &report.parts {
        None => missing.push("parts".to_string()),
        Some(parts) => {
            for name in PART_NAMES {
                match parts.get(name) {
                    None => missing.push(format!("parts.{name}")),
                    Some(track) if track.len() != n => {
                        return Err(format!(
                            "part {name} has {} entries for {n} frames",
                            track.len()
                        ));
                    }
                    Some(_) => {}
                }
            }
        }
    }
    Ok(Evaluation {
        frames: n,
        fps: truth.fps,
        missing,
        boundaries: boundary_eval(report, truth),
        pose: pose_eval(report, truth),
    })
}

// ---------------------------------------------------------------- boundaries

/// `max(2, fps × tenths / 10)` frames.
fn tolerance(fps: f64, tenths_of_second: u32) -> f64 {
    (fps * f64::from(tenths_of_second) / 10.0).max(MIN_TOLERANCE_FRAMES)
}

/// Size of a maximum one-to-one matching between two ascending lists where a
/// pair may match when at most `tol` apart (the sweep of the module doc).
fn match_count(pred: &[usize], truth: &[usize], tol: f64) -> usize {
    let (mut i, mut j, mut matched) = (0, 0, 0);
    while i < pred.len() && j < truth.len() {
        let (p, t) = (pred[i], truth[j]);
        if p.abs_diff(t) as f64 <= tol + TOLERANCE_SLACK {
            matched += 1;
            i += 1;
            j += 1;
        } else if p < t {
            i += 1;
        } else {
            j += 1;
        }
    }
    matched
}

/// Precision, recall and F1 with the empty-set conventions of the module doc.
fn prf(matched: usize, n_pred: usize, n_true: usize) -> (f64, f64, f64) {
    match (n_pred, n_true) {
        (0, 0) => (1.0, 1.0, 1.0),
        (0, _) | (_, 0) => (0.0, 0.0, 0.0),
        _ => {
            let p = matched as f64 / n_pred as f64;
            let r = matched as f64 / n_true as f64;
            let f = if p + r > 0.0 {
                2.0 * p * r / (p + r)
            } else {
                0.0
            };
            (p, r, f)
        }
    }
}

/// `k` boundaries evenly spaced over `n` frames: `round(i·n / (k+1))`.
fn chance_boundaries(k: usize, n: usize) -> Vec<usize> {
    (1..=k)
        .map(|i| ((i * n) as f64 / (k + 1) as f64).round() as usize)
        .collect()
}

fn f1_at(pred: &[usize], truth: &[usize], tol: f64) -> f64 {
    prf(match_count(pred, truth, tol), pred.len(), truth.len()).2
}

fn tolerance_eval(
    pred: Option<&[usize]>,
    truth: &[usize],
    chance: &[usize],
    tol: f64,
) -> ToleranceEval {
    let scored = pred.map(|p| {
        let m = match_count(p, truth, tol);
        (m, prf(m, p.len(), truth.len()))
    });
    ToleranceEval {
        tol_frames: tol,
        matched: scored.map(|s| s.0),
        precision: scored.map(|s| s.1 .0),
        recall: scored.map(|s| s.1 .1),
        f1: scored.map(|s| s.1 .2),
        chance_f1: f1_at(chance, truth, tol),
    }
}

fn boundary_eval(report: &Report, truth: &Truth) -> BoundaryEval {
    let mut true_b = truth.boundaries.clone();
    true_b.sort_unstable();
    let pred = report.segments.as_ref().map(|segs| {
        let mut p: Vec<usize> = segs.iter().skip(1).map(|s| s.start).collect();
        p.sort_unstable();
        p
    });
    let chance = chance_boundaries(true_b.len(), truth.frames);
    BoundaryEval {
        n_true: true_b.len(),
        n_pred: pred.as_ref().map(Vec::len),
        at_0_1s: tolerance_eval(pred.as_deref(), &true_b, &chance, tolerance(truth.fps, 1)),
        at_0_3s: tolerance_eval(pred.as_deref(), &true_b, &chance, tolerance(truth.fps, 3)),
    }
}

// -------------------------------------------------------------------- joints

type Point = [f64; 2];

fn dist(a: Point, b: Point) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn mean(a: Point, b: Point) -> Point {
    [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0]
}

fn start(s: [f64; 4]) -> Point {
    [s[0], s[1]]
}

fn end(s: [f64; 4]) -> Point {
    [s[2], s[3]]
}

/// What one counted frame holds: the truth joints and the predictions.
struct FrameData {
    /// True neck–pelvis distance.
    torso: f64,
    /// Truth joints in [`JOINT_NAMES`] order.
    truth: [Option<Point>; 15],
    /// Predicted head_top, neck, pelvis.
    central: [Option<Point>; 3],
    /// `[chain][index 1/2 as 0/1][proximal, middle, distal]`.
    chains: [[[Option<Point>; 3]; 2]; 2],
}

impl FrameData {
    /// The prediction for truth joint `ji` under `maps` (one per chain).
    fn predicted(&self, ji: usize, maps: [Mapping; 2]) -> Option<Point> {
        if ji < 3 {
            return self.central[ji];
        }
        let chain = (ji - 3) / 6;
        let within = (ji - 3) % 6;
        let (side, pos) = (within / 3, within % 3);
        let idx = match maps[chain] {
            Mapping::OneLeft => side,
            Mapping::OneRight => 1 - side,
        };
        self.chains[chain][idx][pos]
    }

    /// Total error of `chain` under `m` in this frame, and whether the chain
    /// has any present truth joint.
    fn chain_cost(&self, chain: usize, m: Mapping) -> (f64, bool) {
        let mut maps = [Mapping::OneLeft; 2];
        maps[chain] = m;
        let mut cost = 0.0;
        let mut any = false;
        for ji in CHAIN_BASE[chain]..CHAIN_BASE[chain] + 6 {
            if let Some(t) = self.truth[ji] {
                any = true;
                cost += self.predicted(ji, maps).map_or(self.torso, |p| dist(p, t));
            }
        }
        (cost, any)
    }

    /// Whether a swap of `chain` is observable in this frame: some joint of
    /// the chain has both truth sides present and more than two PCK radii
    /// apart, so no prediction can be correct for both.
    fn sides_apart(&self, chain: usize) -> bool {
        let radius = PCK_FRACTION * self.torso;
        let base = CHAIN_BASE[chain];
        (0..3).any(|k| match (self.truth[base + k], self.truth[base + 3 + k]) {
            (Some(l), Some(r)) => dist(l, r) > 2.0 * radius,
            _ => false,
        })
    }
}

/// The lower-cost mapping; `tie` when equal.
fn best(cost_left: f64, cost_right: f64, tie: Mapping) -> Mapping {
    if cost_right < cost_left {
        Mapping::OneRight
    } else if cost_left < cost_right {
        Mapping::OneLeft
    } else {
        tie
    }
}

fn rate(num: usize, den: usize) -> Option<f64> {
    (den > 0).then(|| num as f64 / den as f64)
}

fn collect_frames(report: &Report, truth: &Truth) -> (Vec<FrameData>, usize) {
    let n = truth.frames;
    let tracks: Vec<Option<&Vec<Option<Point>>>> =
        JOINT_NAMES.iter().map(|j| truth.joint(j)).collect();
    let part = |name: &str, f: usize| -> Option<[f64; 4]> {
        report
            .parts
            .as_ref()
            .and_then(|p| p.get(name))
            .and_then(|t| t.get(f).copied().flatten())
    };
    let mut frames = Vec::with_capacity(n);
    let mut skipped = 0;
    for f in 0..n {
        let mut tj = [None; 15];
        for (slot, track) in tj.iter_mut().zip(&tracks) {
            *slot = track.and_then(|t| t.get(f).copied().flatten());
        }
        let (Some(neck), Some(pelvis)) = (tj[NECK], tj[PELVIS]) else {
            skipped += 1;
            continue;
        };
        let head = part("head", f);
        let torso = part("torso", f);
        let mut chains = [[[None; 3]; 2]; 2];
        for (chain, (upper, lower)) in chains.iter_mut().zip(CHAIN_PARTS) {
            for (k, slot) in chain.iter_mut().enumerate() {
                let u = part(&format!("{upper}_{}", k + 1), f);
                let l = part(&format!("{lower}_{}", k + 1), f);
                let middle = match (u.map(end), l.map(start)) {
                    (Some(a), Some(b)) => Some(mean(a, b)),
                    (a, b) => a.or(b),
                };
                *slot = [u.map(start), middle, l.map(end)];
            }
        }
        frames.push(FrameData {
            torso: dist(neck, pelvis),
            truth: tj,
            central: [head.map(end), torso.map(start), torso.map(end)],
            chains,
        });
    }
    (frames, skipped)
}

fn pose_eval(report: &Report, truth: &Truth) -> PoseEval {
    let (frames, skipped_frames) = collect_frames(report, truth);

    // Clip mapping per chain: least total error, ties to 1=left.
    let mut clip = [Mapping::OneLeft; 2];
    for (c, m) in clip.iter_mut().enumerate() {
        let (mut left, mut right) = (0.0, 0.0);
        for fd in &frames {
            left += fd.chain_cost(c, Mapping::OneLeft).0;
            right += fd.chain_cost(c, Mapping::OneRight).0;
        }
        *m = best(left, right, Mapping::OneLeft);
    }

    let mut swapped = [0usize; 2];
    let mut eligible = [0usize; 2];
    let mut per_joint = [(0usize, 0usize); 15]; // (correct, counted), clip mapping
    let mut correct_frame_map = 0usize;
    for fd in &frames {
        let mut own = clip;
        for c in 0..2 {
            let (left, any) = fd.chain_cost(c, Mapping::OneLeft);
            let (right, _) = fd.chain_cost(c, Mapping::OneRight);
            own[c] = best(left, right, clip[c]);
            if any && fd.sides_apart(c) {
                eligible[c] += 1;
                if own[c] != clip[c] {
                    swapped[c] += 1;
                }
            }
        }
        let radius = PCK_FRACTION * fd.torso;
        for (ji, t) in fd.truth.iter().enumerate() {
            let Some(t) = *t else { continue };
            let hit = |maps| fd.predicted(ji, maps).is_some_and(|p| dist(p, t) <= radius);
            per_joint[ji].1 += 1;
            if hit(clip) {
                per_joint[ji].0 += 1;
            }
            if hit(own) {
                correct_frame_map += 1;
            }
        }
    }

    let counted: usize = per_joint.iter().map(|j| j.1).sum();
    let correct: usize = per_joint.iter().map(|j| j.0).sum();
    let swap = |c: usize| SwapRate {
        rate: rate(swapped[c], eligible[c]),
        swapped: swapped[c],
        frames: eligible[c],
    };
    let all_swapped = swapped[0] + swapped[1];
    let all_eligible = eligible[0] + eligible[1];
    PoseEval {
        pck: rate(correct, counted),
        pck_per_frame_mapping: rate(correct_frame_map, counted),
        n_joints_counted: counted,
        n_correct: correct,
        n_correct_per_frame_mapping: correct_frame_map,
        skipped_frames,
        mapping: PerChain {
            arms: clip[0],
            legs: clip[1],
        },
        side_swap_rate: SwapRates {
            arms: swap(0),
            legs: swap(1),
            overall: SwapRate {
                rate: rate(all_swapped, all_eligible),
                swapped: all_swapped,
                frames: all_eligible,
            },
        },
        per_joint: JOINT_NAMES
            .iter()
            .zip(per_joint)
            .map(|(name, (c, k))| {
                (
                    name.to_string(),
                    JointPck {
                        pck: rate(c, k),
                        correct: c,
                        counted: k,
                    },
                )
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinogram::report::{InputInfo, MemoryJson, SegmentJson};
    use proptest::prelude::*;

    /// A standing person, left and right far apart (torso 100 px, radius 20),
    /// drifting right by one pixel a frame.
    fn pose(f: usize) -> [Option<Point>; 15] {
        let dx = f as f64;
        let pts: [(f64, f64); 15] = [
            (100.0, 20.0),  // head_top
            (100.0, 50.0),  // neck
            (100.0, 150.0), // pelvis
            (130.0, 60.0),  // shoulder_l
            (150.0, 100.0), // elbow_l
            (160.0, 140.0), // wrist_l
            (70.0, 60.0),   // shoulder_r
            (50.0, 100.0),  // elbow_r
            (40.0, 140.0),  // wrist_r
            (120.0, 150.0), // hip_l
            (125.0, 200.0), // knee_l
            (130.0, 250.0), // ankle_l
            (80.0, 150.0),  // hip_r
            (75.0, 200.0),  // knee_r
            (70.0, 250.0),  // ankle_r
        ];
        pts.map(|(x, y)| Some([x + dx, y]))
    }

    fn truth_with(fps: f64, frames: usize, boundaries: Vec<usize>) -> Truth {
        let mut joints: BTreeMap<String, Vec<Option<Point>>> = BTreeMap::new();
        for f in 0..frames {
            for (i, p) in pose(f).into_iter().enumerate() {
                joints
                    .entry(JOINT_NAMES[i].to_string())
                    .or_default()
                    .push(p);
            }
        }
        Truth {
            kinogram_truth: 1,
            width: 320,
            height: 320,
            fps,
            frames,
            boundaries,
            joints,
        }
    }

    fn truth10() -> Truth {
        truth_with(30.0, 10, vec![4, 7])
    }

    fn empty_report(t: &Truth) -> Report {
        {
            let mut r = Report::new(
                InputInfo {
                    width: t.width,
                    height: t.height,
                    fps: t.fps,
                    frames: t.frames,
                },
                &kinogram::summarize::Summary::default(),
                MemoryJson {
                    peak_heap_bytes: 0,
                    budget_bytes: 0,
                },
            );
            r.parts = None;
            r.parts_source = None;
            r.timing_ms = BTreeMap::new();
            r
        }
    }

    /// Segments whose starts after the first are `starts`.
    fn segments(starts: &[usize], frames: usize) -> Vec<SegmentJson> {
        let mut s = vec![0];
        s.extend_from_slice(starts);
        s.iter()
            .enumerate()
            .map(|(i, &a)| SegmentJson {
                start: a,
                end: s.get(i + 1).copied().unwrap_or(frames),
            })
            .collect()
    }

    /// The truth itself as a report: segments at the true boundaries, parts
    /// from the true joints. A part with one end missing in the truth becomes
    /// a point at the other end (so every present joint is still predicted
    /// exactly); `swap(chain, frame)` puts the right side on index 1.
    fn report_from_truth(t: &Truth, swap: impl Fn(usize, usize) -> bool) -> Report {
        let get = |name: &str, f: usize| t.joint(name).and_then(|tr| tr[f]);
        let seg = |a: Option<Point>, b: Option<Point>| match (a, b) {
            (Some(a), Some(b)) => Some([a[0], a[1], b[0], b[1]]),
            (Some(p), None) | (None, Some(p)) => Some([p[0], p[1], p[0], p[1]]),
            (None, None) => None,
        };
        let mut parts: BTreeMap<String, Vec<Option<[f64; 4]>>> = BTreeMap::new();
        let chains = [
            ("upper_arm", "lower_arm", ["shoulder", "elbow", "wrist"]),
            ("upper_leg", "lower_leg", ["hip", "knee", "ankle"]),
        ];
        for f in 0..t.frames {
            let mut push = |name: String, s| parts.entry(name).or_default().push(s);
            push("head".into(), seg(get("neck", f), get("head_top", f)));
            push("torso".into(), seg(get("neck", f), get("pelvis", f)));
            for (c, (upper, lower, [a, b, w])) in chains.iter().enumerate() {
                for k in 1..=2 {
                    let left = (k == 1) != swap(c, f);
                    let s = if left { "l" } else { "r" };
                    let j = |n: &str| get(&format!("{n}_{s}"), f);
                    push(format!("{upper}_{k}"), seg(j(a), j(b)));
                    push(format!("{lower}_{k}"), seg(j(b), j(w)));
                }
            }
        }
        let mut r = empty_report(t);
        r.segments = Some(segments(&t.boundaries, t.frames));
        r.parts = Some(parts);
        r
    }

    fn close(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() < 1e-12)
    }

    #[test]
    fn perfect_prediction_scores_one() {
        let t = truth10();
        let e = evaluate(&report_from_truth(&t, |_, _| false), &t).unwrap();
        assert!(e.missing.is_empty());
        let b = &e.boundaries;
        assert_eq!((b.n_true, b.n_pred), (2, Some(2)));
        for at in [&b.at_0_1s, &b.at_0_3s] {
            assert_eq!(at.matched, Some(2));
            assert!(close(at.precision, 1.0) && close(at.recall, 1.0) && close(at.f1, 1.0));
        }
        let p = &e.pose;
        assert!(close(p.pck, 1.0) && close(p.pck_per_frame_mapping, 1.0));
        assert_eq!(
            (p.n_joints_counted, p.n_correct, p.skipped_frames),
            (150, 150, 0)
        );
        assert_eq!(p.mapping.arms, Mapping::OneLeft);
        assert_eq!(p.mapping.legs, Mapping::OneLeft);
        assert!(close(p.side_swap_rate.overall.rate, 0.0));
        assert_eq!(p.per_joint.len(), 15);
        assert!(p
            .per_joint
            .values()
            .all(|j| j.counted == 10 && close(j.pck, 1.0)));
    }

    #[test]
    fn whole_clip_swap_is_undone_by_mapping() {
        let t = truth10();
        let e = evaluate(&report_from_truth(&t, |_, _| true), &t).unwrap();
        let p = &e.pose;
        assert!(close(p.pck, 1.0) && close(p.pck_per_frame_mapping, 1.0));
        assert_eq!(p.mapping.arms, Mapping::OneRight);
        assert_eq!(p.mapping.legs, Mapping::OneRight);
        assert_eq!(p.side_swap_rate.arms.swapped, 0);
        assert!(close(p.side_swap_rate.overall.rate, 0.0));
        let json = serde_json::to_value(&e).unwrap();
        assert_eq!(json["pose"]["mapping"]["arms"], "1=right");
        // Only the arms swapped: legs keep 1=left.
        let e = evaluate(&report_from_truth(&t, |c, _| c == 0), &t).unwrap();
        assert_eq!(e.pose.mapping.arms, Mapping::OneRight);
        assert_eq!(e.pose.mapping.legs, Mapping::OneLeft);
        assert!(close(e.pose.pck, 1.0));
    }

    #[test]
    fn swap_where_the_sides_coincide_is_not_counted() {
        // In frames 0-3 the truth's right arm lies 1 px from its left arm
        // (a side view at rest); the report swaps the arms in frames 0-5.
        let mut t = truth10();
        for f in 0..4 {
            for (l, r) in [
                ("shoulder_l", "shoulder_r"),
                ("elbow_l", "elbow_r"),
                ("wrist_l", "wrist_r"),
            ] {
                let p = t.joints[l][f].unwrap();
                t.joints.get_mut(r).unwrap()[f] = Some([p[0] + 1.0, p[1]]);
            }
        }
        let e = evaluate(&report_from_truth(&t, |c, f| c == 0 && f < 6), &t).unwrap();
        let s = &e.pose.side_swap_rate;
        assert_eq!(e.pose.mapping.arms, Mapping::OneLeft);
        // Frames 4 and 5 are swapped where the sides are apart; 0-3 are
        // not observable.
        assert_eq!((s.arms.swapped, s.arms.frames), (2, 6));
        assert_eq!((s.legs.swapped, s.legs.frames), (0, 10));
    }

    #[test]
    fn swap_for_part_of_clip_lowers_clip_pck_only() {
        let t = truth10();
        // Arms swapped in the last 4 of 10 frames.
        let e = evaluate(&report_from_truth(&t, |c, f| c == 0 && f >= 6), &t).unwrap();
        let p = &e.pose;
        assert_eq!(p.mapping.arms, Mapping::OneLeft);
        assert_eq!(p.n_correct, 150 - 6 * 4);
        assert!(close(p.pck, 126.0 / 150.0));
        assert!(close(p.pck_per_frame_mapping, 1.0));
        let s = &p.side_swap_rate;
        assert_eq!((s.arms.swapped, s.arms.frames), (4, 10));
        assert!(close(s.arms.rate, 0.4));
        assert!(close(s.legs.rate, 0.0));
        assert_eq!((s.overall.swapped, s.overall.frames), (4, 20));
        assert!(close(s.overall.rate, 0.2));
        assert!(close(p.per_joint["wrist_r"].pck, 0.6));
        assert!(close(p.per_joint["knee_l"].pck, 1.0));
        // Swapped in the first 6: the clip mapping flips, 4 frames differ.
        let e = evaluate(&report_from_truth(&t, |c, f| c == 0 && f < 6), &t).unwrap();
        assert_eq!(e.pose.mapping.arms, Mapping::OneRight);
        assert!(close(e.pose.side_swap_rate.arms.rate, 0.4));
    }

    /// F1 at both tolerances of one predicted boundary at `p`, truth at 50.
    fn f1_one(fps: f64, p: usize) -> (f64, f64) {
        let t = truth_with(fps, 100, vec![50]);
        let mut r = empty_report(&t);
        r.segments = Some(segments(&[p], 100));
        let b = evaluate(&r, &t).unwrap().boundaries;
        (b.at_0_1s.f1.unwrap(), b.at_0_3s.f1.unwrap())
    }

    #[test]
    fn tolerance_edges_at_10_and_30_fps() {
        // 10 fps: 0.1 s = 1 frame, so the 2-frame floor; 0.3 s = 3 frames.
        assert_eq!(tolerance(10.0, 1), 2.0);
        assert_eq!(tolerance(10.0, 3), 3.0);
        assert_eq!(f1_one(10.0, 52), (1.0, 1.0));
        assert_eq!(f1_one(10.0, 48), (1.0, 1.0));
        assert_eq!(f1_one(10.0, 53), (0.0, 1.0));
        assert_eq!(f1_one(10.0, 47), (0.0, 1.0));
        assert_eq!(f1_one(10.0, 54), (0.0, 0.0));
        // 30 fps: 3 frames and 9 frames.
        assert_eq!(tolerance(30.0, 1), 3.0);
        assert_eq!(tolerance(30.0, 3), 9.0);
        assert_eq!(f1_one(30.0, 53), (1.0, 1.0));
        assert_eq!(f1_one(30.0, 54), (0.0, 1.0));
        assert_eq!(f1_one(30.0, 59), (0.0, 1.0));
        assert_eq!(f1_one(30.0, 41), (0.0, 1.0));
        assert_eq!(f1_one(30.0, 60), (0.0, 0.0));
        // 24 fps: 2.4 frames, so 2 off matches and 3 does not.
        assert_eq!(f1_one(24.0, 52), (1.0, 1.0));
        assert_eq!(f1_one(24.0, 53), (0.0, 1.0));
    }

    #[test]
    fn matching_is_one_to_one() {
        let t = truth_with(30.0, 100, vec![50]);
        let mut r = empty_report(&t);
        r.segments = Some(segments(&[49, 51], 100));
        let at = evaluate(&r, &t).unwrap().boundaries.at_0_1s;
        assert_eq!(at.matched, Some(1));
        assert!(close(at.precision, 0.5) && close(at.recall, 1.0));
        assert!(close(at.f1, 2.0 / 3.0));
        // A greedy "nearest first" would pair 12 with 13 and lose 10.
        assert_eq!(match_count(&[12, 15], &[10, 13], 2.0), 2);
    }

    /// Maximum bipartite matching (Kuhn) as the reference for the sweep.
    fn kuhn(pred: &[usize], truth: &[usize], tol: f64) -> usize {
        fn try_assign(
            p: usize,
            adj: &[Vec<usize>],
            seen: &mut [bool],
            owner: &mut [Option<usize>],
        ) -> bool {
            for &t in &adj[p] {
                if !seen[t] {
                    seen[t] = true;
                    if owner[t].is_none_or(|q| try_assign(q, adj, seen, owner)) {
                        owner[t] = Some(p);
                        return true;
                    }
                }
            }
            false
        }
        let adj: Vec<Vec<usize>> = pred
            .iter()
            .map(|&p| {
                (0..truth.len())
                    .filter(|&j| p.abs_diff(truth[j]) as f64 <= tol)
                    .collect()
            })
            .collect();
        let mut owner = vec![None; truth.len()];
        (0..pred.len())
            .filter(|&p| try_assign(p, &adj, &mut vec![false; truth.len()], &mut owner))
            .count()
    }

    proptest! {
        #[test]
        fn sweep_matching_is_maximum(
            mut pred in proptest::collection::vec(0usize..60, 0..12),
            mut truth in proptest::collection::vec(0usize..60, 0..12),
            tol in 0usize..6,
        ) {
            pred.sort_unstable();
            truth.sort_unstable();
            let tol = tol as f64;
            prop_assert_eq!(match_count(&pred, &truth, tol), kuhn(&pred, &truth, tol));
        }
    }

    #[test]
    fn empty_boundary_sets_follow_the_conventions() {
        assert_eq!(prf(0, 0, 0), (1.0, 1.0, 1.0));
        assert_eq!(prf(0, 0, 3), (0.0, 0.0, 0.0));
        assert_eq!(prf(0, 2, 0), (0.0, 0.0, 0.0));
        // A one-segment report against a truth without boundaries.
        let t = truth_with(30.0, 20, vec![]);
        let mut r = empty_report(&t);
        r.segments = Some(segments(&[], 20));
        let b = evaluate(&r, &t).unwrap().boundaries;
        assert_eq!(b.n_pred, Some(0));
        assert_eq!(b.at_0_1s.f1, Some(1.0));
        assert_eq!(b.at_0_1s.chance_f1, 1.0);
        // Boundaries predicted where there are none.
        r.segments = Some(segments(&[5, 10], 20));
        assert_eq!(evaluate(&r, &t).unwrap().boundaries.at_0_3s.f1, Some(0.0));
    }

    #[test]
    fn chance_boundaries_are_evenly_spaced() {
        assert_eq!(chance_boundaries(2, 100), vec![33, 67]);
        assert_eq!(chance_boundaries(3, 100), vec![25, 50, 75]);
        assert!(chance_boundaries(0, 100).is_empty());
        // Truth at 30, 60: chance at 33 (3 off) and 67 (7 off).
        let t = truth_with(30.0, 100, vec![30, 60]);
        let b = evaluate(&empty_report(&t), &t).unwrap().boundaries;
        assert!((b.at_0_1s.chance_f1 - 0.5).abs() < 1e-12);
        assert!((b.at_0_3s.chance_f1 - 1.0).abs() < 1e-12);
        let t = truth_with(30.0, 100, vec![25, 50, 75]);
        let b = evaluate(&empty_report(&t), &t).unwrap().boundaries;
        assert_eq!(b.at_0_1s.chance_f1, 1.0);
    }

    #[test]
    fn no_segments_gives_null_boundary_scores() {
        let t = truth10();
        let mut r = report_from_truth(&t, |_, _| false);
        r.segments = None;
        let e = evaluate(&r, &t).unwrap();
        assert_eq!(e.missing, ["segments"]);
        let v = serde_json::to_value(&e).unwrap();
        let b = &v["boundaries"];
        assert_eq!(b["n_true"], 2);
        assert!(b["n_pred"].is_null());
        for at in ["at_0_1s", "at_0_3s"] {
            for k in ["matched", "precision", "recall", "f1"] {
                assert!(b[at][k].is_null(), "{at}.{k}");
            }
            assert!(b[at]["chance_f1"].is_number());
        }
        assert!(close(e.pose.pck, 1.0));
    }

    #[test]
    fn missing_parts_count_as_misses() {
        let t = truth10();
        let mut r = report_from_truth(&t, |_, _| false);
        let parts = r.parts.as_mut().unwrap();
        parts.get_mut("lower_arm_1").unwrap()[0] = None;
        parts.get_mut("upper_leg_2").unwrap()[3] = None;
        parts.remove("head");
        let e = evaluate(&r, &t).unwrap();
        assert_eq!(e.missing, ["parts.head"]);
        let pj = &e.pose.per_joint;
        // Wrist lost, elbow still from the upper arm's end.
        assert_eq!((pj["wrist_l"].correct, pj["wrist_l"].counted), (9, 10));
        assert_eq!(pj["elbow_l"].correct, 10);
        // Hip lost, knee still from the lower leg's start.
        assert_eq!(pj["hip_r"].correct, 9);
        assert_eq!(pj["knee_r"].correct, 10);
        assert_eq!(pj["head_top"].correct, 0);
        assert!(pj["head_top"].pck == Some(0.0));
        assert_eq!(e.pose.n_correct, 150 - 1 - 1 - 10);
        // The misses do not flip the mapping.
        assert_eq!(e.pose.mapping.arms, Mapping::OneLeft);
        assert_eq!(e.pose.side_swap_rate.overall.swapped, 0);

        // No parts at all: every joint missed.
        r.parts = None;
        let e = evaluate(&r, &t).unwrap();
        assert_eq!(e.missing, ["parts"]);
        assert_eq!(e.pose.pck, Some(0.0));
        assert_eq!(e.pose.n_joints_counted, 150);
    }

    #[test]
    fn a_missing_prediction_does_not_bias_the_mapping() {
        let t = truth10();
        // Whole clip swapped, and index 2's forearm never found: its wrist
        // costs the same fixed error under either mapping.
        let mut r = report_from_truth(&t, |_, _| true);
        let la = r.parts.as_mut().unwrap().get_mut("lower_arm_2").unwrap();
        la.iter_mut().for_each(|s| *s = None);
        let e = evaluate(&r, &t).unwrap();
        assert_eq!(e.pose.mapping.arms, Mapping::OneRight);
        assert_eq!(e.pose.side_swap_rate.arms.swapped, 0);
        // Index 2 is the left side: wrist_l missed, elbow_l from the upper arm.
        assert_eq!(e.pose.per_joint["wrist_l"].correct, 0);
        assert_eq!(e.pose.per_joint["elbow_l"].correct, 10);
        assert_eq!(e.pose.n_correct, 140);
    }

    #[test]
    fn a_wrong_joint_is_a_miss_at_the_radius_edge() {
        let t = truth10();
        let mut r = report_from_truth(&t, |_, _| false);
        let parts = r.parts.as_mut().unwrap();
        // Radius 20 px: wrist 20 px off still counts, 20.5 px off does not.
        let la = parts.get_mut("lower_arm_1").unwrap();
        la[0].as_mut().unwrap()[3] += 20.0;
        la[1].as_mut().unwrap()[3] += 20.5;
        let e = evaluate(&r, &t).unwrap();
        assert_eq!(e.pose.per_joint["wrist_l"].correct, 9);
    }

    #[test]
    fn frames_without_neck_or_pelvis_are_skipped() {
        let mut t = truth10();
        let r = report_from_truth(&t, |_, _| false);
        t.joints.get_mut("neck").unwrap()[2] = None;
        t.joints.get_mut("pelvis").unwrap()[5] = None;
        t.joints.get_mut("wrist_r").unwrap()[7] = None;
        let e = evaluate(&r, &t).unwrap();
        assert_eq!(e.pose.skipped_frames, 2);
        assert_eq!(e.pose.n_joints_counted, 15 * 8 - 1);
        assert!(close(e.pose.pck, 1.0));
        assert_eq!(e.pose.per_joint["neck"].counted, 8);
        assert_eq!(e.pose.per_joint["wrist_r"].counted, 7);
    }

    #[test]
    fn mismatched_frame_counts_are_an_error() {
        let t = truth10();
        let mut r = report_from_truth(&t, |_, _| false);
        r.input.frames = 11;
        let err = evaluate(&r, &t).unwrap_err();
        assert!(err.contains("11") && err.contains("10"), "{err}");
        let mut r = report_from_truth(&t, |_, _| false);
        r.parts.as_mut().unwrap().get_mut("torso").unwrap().pop();
        assert!(evaluate(&r, &t).unwrap_err().contains("torso"));
    }

    #[test]
    fn evaluation_json_shape() {
        let t = truth10();
        let v = serde_json::to_value(evaluate(&report_from_truth(&t, |_, _| false), &t).unwrap())
            .unwrap();
        let keys = |v: &serde_json::Value| -> Vec<String> {
            v.as_object().unwrap().keys().cloned().collect()
        };
        assert_eq!(keys(&v), ["boundaries", "fps", "frames", "missing", "pose"]);
        assert_eq!(
            keys(&v["boundaries"]),
            ["at_0_1s", "at_0_3s", "n_pred", "n_true"]
        );
        assert_eq!(
            keys(&v["boundaries"]["at_0_1s"]),
            [
                "chance_f1",
                "f1",
                "matched",
                "precision",
                "recall",
                "tol_frames"
            ]
        );
        assert_eq!(
            keys(&v["pose"]),
            [
                "mapping",
                "n_correct",
                "n_correct_per_frame_mapping",
                "n_joints_counted",
                "pck",
                "pck_per_frame_mapping",
                "per_joint",
                "side_swap_rate",
                "skipped_frames"
            ]
        );
        assert_eq!(
            keys(&v["pose"]["side_swap_rate"]),
            ["arms", "legs", "overall"]
        );
        assert_eq!(
            keys(&v["pose"]["side_swap_rate"]["arms"]),
            ["frames", "rate", "swapped"]
        );
        assert_eq!(
            keys(&v["pose"]["per_joint"]["elbow_l"]),
            ["correct", "counted", "pck"]
        );
        assert_eq!(v["pose"]["mapping"]["legs"], "1=left");
    }

    #[test]
    fn eval_files_reads_both_and_names_the_file() {
        let dir = std::env::temp_dir().join(format!("kinogram-eval-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (rp, tp) = (dir.join("report.json"), dir.join("truth.json"));
        let t = truth10();
        std::fs::write(&tp, serde_json::to_string(&t).unwrap()).unwrap();
        let r = report_from_truth(&t, |_, _| false);
        std::fs::write(&rp, serde_json::to_string(&r).unwrap()).unwrap();
        let e = eval_files(&rp, &tp).unwrap();
        assert!(close(e.pose.pck, 1.0));

        let absent = dir.join("absent.json");
        let err = eval_files(&absent, &tp).unwrap_err();
        assert_eq!(err.input, absent.display().to_string());
        let err = eval_files(&rp, &absent).unwrap_err();
        assert_eq!(err.input, absent.display().to_string());
        std::fs::write(&rp, "{\"kinogram_report\": 1}").unwrap();
        let err = eval_files(&rp, &tp).unwrap_err();
        assert_eq!(err.input, rp.display().to_string());
        assert!(err.to_string().contains("not a report.json"), "{err}");

        let mut r11 = r.clone();
        r11.input.frames = 11;
        std::fs::write(&rp, serde_json::to_string(&r11).unwrap()).unwrap();
        let err = eval_files(&rp, &tp).unwrap_err();
        assert_eq!(err.input, rp.display().to_string());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn real_clips_truth_as_report_scores_one() {
        let root = crate::shared_dir().join("data/real");
        if !root.is_dir() {
            eprintln!("skipping: {} is absent", root.display());
            return;
        }
        for clip in crate::REAL_CLIPS {
            let path = root.join(clip).join("truth.json");
            if !path.is_file() {
                eprintln!("skipping {clip}: {} is absent", path.display());
                continue;
            }
            let t = Truth::load(&path).unwrap();
            let e = evaluate(&report_from_truth(&t, |_, _| false), &t).unwrap();
            let b = &e.boundaries;
            assert_eq!(b.at_0_1s.f1, Some(1.0), "{clip}");
            assert_eq!(b.at_0_3s.f1, Some(1.0), "{clip}");
            let p = &e.pose;
            assert!(p.n_joints_counted > 0, "{clip}");
            assert_eq!(p.pck, Some(1.0), "{clip}");
            assert_eq!(p.pck_per_frame_mapping, Some(1.0), "{clip}");
            assert_eq!(p.mapping.arms, Mapping::OneLeft, "{clip}");
            assert_eq!(p.mapping.legs, Mapping::OneLeft, "{clip}");
            assert_eq!(p.side_swap_rate.overall.swapped, 0, "{clip}");
            eprintln!(
                "{clip}: frames {} fps {} n_true {} chance F1 @0.1s (tol {:.2}) {:.3}, \
                 @0.3s (tol {:.2}) {:.3}; joints counted {}, skipped frames {}",
                e.frames,
                e.fps,
                b.n_true,
                b.at_0_1s.tol_frames,
                b.at_0_1s.chance_f1,
                b.at_0_3s.tol_frames,
                b.at_0_3s.chance_f1,
                p.n_joints_counted,
                p.skipped_frames
            );
        }
    }
}
