//! The landmark network with the classical detector behind it: the
//! candidates of §2.2.1 from both detectors ("the network's parts, plus the
//! classical candidates where the network is unsure", issue 5), for
//! `kinogram-sim run --detector both`.
//!
//! Per frame the network runs first ([`LandmarkDetector`]). A part type is
//! *unsure* when the network gives it fewer candidates than the body has
//! (two for a paired part, one for head and torso) or any of them scores
//! below ½ (the visibility MediaPipe itself treats as "not visible"). Only
//! when some type is unsure does the classical detector run
//! ([`ClassicalDetector`]; its per-clip state, such as the stature, advances
//! on those frames only), and its candidates of the unsure types join the
//! network's in score order while the list has room
//! ([`MAX_CANDIDATES`]): a network candidate is never displaced. The
//! classical candidates carry no side hint; the association decides, as
//! for every candidate.
//!
//! # Measured: not the default
//!
//! report.json PCK@0.2, `--detector both` against `landmark` (`kinogram-sim
//! run … --detector D` then `kinogram-sim eval`; measured before the
//! landmark detector's second look at a jump, except where said):
//! - real clips: jumping_jacks_a 0.996 / 0.996, taiji_hybrik 0.991 /
//!   0.991, bicep_curl 0.983 / 0.983, jhmdb_catch_goalkeeping 0.485 /
//!   0.485, davis_dance-twirl 0.263 / 0.262 (one joint more);
//! - synthetic clips (`synth --seed 2`, every exercise; remeasured after
//!   the classical detector learned part colours, `landmark` / `both`):
//!   the six front views are the same to three decimals; the side views,
//!   where the far limbs are at low visibility and the classical
//!   candidates win some frames, split: arm raise 0.965 / 0.961, curl 0.953
//!   / 0.945, jumping jack 0.942 / 0.891 lose; squat 0.811 / 0.831, knee
//!   raise 0.901 / 0.902, side bend 0.846 / 0.853 gain (before the colour
//!   model every side view lost: arm raise 0.924 / 0.964, curl 0.904 /
//!   0.950, squat 0.805 / 0.811, jumping jack 0.880 / 0.933, knee raise
//!   0.866 / 0.904, side bend 0.815 / 0.842, `both` first, and before the
//!   second look at a jump).
//!
//! So the network alone stays the default; `both` is there to measure
//! against, and for clips where the network loses the person.

use super::background::BBox;
use super::classical::ClassicalDetector;
use super::landmark::LandmarkDetector;
use super::parts::{DetectorInput, FrameParts, PartDetector, PartType, MAX_CANDIDATES, SCORE_ONE};

/// The landmark network, backed by the classical detector where it is
/// unsure (see the module doc).
#[derive(Debug, Clone)]
pub struct CombinedDetector {
    landmark: LandmarkDetector,
    classical: ClassicalDetector,
    scratch: FrameParts,
    classical_runs: u64,
}

impl CombinedDetector {
    /// Both detectors; every buffer is theirs, sized by their constructors.
    pub fn new(landmark: LandmarkDetector, classical: ClassicalDetector) -> Self {
        Self {
            landmark,
            classical,
            scratch: FrameParts::default(),
            classical_runs: 0,
        }
    }

    /// Frames on which the classical detector ran.
    pub fn classical_runs(&self) -> u64 {
        self.classical_runs
    }
}

/// Whether the network is unsure of type `t` in `parts`.
fn unsure(parts: &FrameParts, t: PartType) -> bool {
    let want = if t.is_paired() { 2 } else { 1 };
    let c = parts.of(t);
    c.len() < want || c.iter().any(|c| c.score < SCORE_ONE / 2)
}

impl PartDetector for CombinedDetector {
    fn detect(&mut self, input: &DetectorInput<'_>, out: &mut FrameParts) {
        self.landmark.detect(input, out);
        if !PartType::ALL.iter().any(|&t| unsure(out, t)) {
            return;
        }
        self.classical.detect(input, &mut self.scratch);
        self.classical_runs += 1;
        for t in PartType::ALL {
            if unsure(out, t) {
                let list = out.list_mut(t);
                for &c in self.scratch.of(t) {
                    if list.len() < MAX_CANDIDATES {
                        list.insert(c);
                    }
                }
            }
        }
    }

    fn heap_bytes(&self) -> usize {
        self.landmark.heap_bytes() + self.classical.heap_bytes()
    }

    fn name(&self) -> &'static str {
        "both"
    }

    fn reset(&mut self) {
        self.landmark.reset();
        self.classical.reset();
    }

    fn person_beside(&mut self, input: &DetectorInput<'_>, followed: BBox) -> Option<bool> {
        self.landmark.person_beside(input, followed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::parts::{Candidate, Pt, SideHint};

    fn cand(x: i32, score: u16, side: SideHint) -> Candidate {
        Candidate {
            proximal: Pt::px(x, 10),
            distal: Pt::px(x, 30),
            score,
            side,
        }
    }

    #[test]
    fn a_type_is_unsure_when_short_of_candidates_or_below_half() {
        let mut p = FrameParts::default();
        assert!(unsure(&p, PartType::Head));
        p.list_mut(PartType::Head)
            .insert(cand(1, SCORE_ONE / 2, SideHint::Unknown));
        assert!(!unsure(&p, PartType::Head));
        let arms = p.list_mut(PartType::UpperArm);
        arms.insert(cand(1, SCORE_ONE, SideHint::Left));
        assert!(unsure(&p, PartType::UpperArm), "one arm of two");
        p.list_mut(PartType::UpperArm)
            .insert(cand(2, SCORE_ONE / 2 - 1, SideHint::Right));
        assert!(unsure(&p, PartType::UpperArm), "the second arm below ½");
        p.list_mut(PartType::UpperArm).clear();
        p.list_mut(PartType::UpperArm)
            .insert(cand(1, SCORE_ONE, SideHint::Left));
        p.list_mut(PartType::UpperArm)
            .insert(cand(2, SCORE_ONE / 2, SideHint::Right));
        assert!(!unsure(&p, PartType::UpperArm));
    }
}
