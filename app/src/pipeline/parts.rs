//! Body parts: the ten names of DESIGN.md, per-frame scored candidate
//! segments, and the [`PartDetector`] seam that every detector sits behind
//! (the input of §2.2.1).
//!
//! Lu & Jiang detect ten parts per frame — head, torso, four half arms,
//! four half legs — without telling left from right, and let the
//! association over time (§2.2.1) pick, per limb pair, which candidate is
//! limb 1 and which is limb 2. A detector here therefore returns, per
//! [`PartType`], up to [`MAX_CANDIDATES`] scored [`Candidate`] segments
//! (proximal, distal end points), in no particular side order; a
//! [`SideHint`] may carry what a trained network believes, but the
//! association decides.
//!
//! Coordinates are **working-frame pixels in Q4** ([`COORD_ONE`] = 16 per
//! pixel), the frame the flow field and the foreground live in; the report
//! maps them to input pixels with the downscaler's factor. Scores are Q15
//! ([`SCORE_ONE`] = 1.0).

use super::background::{BBox, ForegroundFrame};
use super::image::WorkingFrame;

/// One working pixel in Q4 coordinates.
pub const COORD_ONE: i32 = 16;
/// A score of 1.0 (Q15).
pub const SCORE_ONE: u16 = 1 << 15;
/// Candidates kept per part type and frame.
pub const MAX_CANDIDATES: usize = 4;

/// A point in working pixels, Q4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct Pt {
    /// Column, Q4.
    pub x: i32,
    /// Row, Q4.
    pub y: i32,
}

impl Pt {
    /// The point `(x, y)` in Q4.
    pub const fn new(x: i32, y: i32) -> Self {
        Self { x, y }
    }

    /// The point at whole pixel `(x, y)`.
    pub const fn px(x: i32, y: i32) -> Self {
        Self {
            x: x * COORD_ONE,
            y: y * COORD_ONE,
        }
    }

    /// Squared distance to `o`, in Q8 (Q4 squared).
    pub fn dist2(self, o: Pt) -> i64 {
        let dx = i64::from(self.x - o.x);
        let dy = i64::from(self.y - o.y);
        dx * dx + dy * dy
    }

    /// Distance to `o`, in Q4 (rounded down).
    pub fn dist(self, o: Pt) -> i64 {
        i64::try_from(u64::try_from(self.dist2(o)).unwrap_or(u64::MAX).isqrt()).unwrap_or(i64::MAX)
    }
}

/// The six kinds of part a detector tells apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum PartType {
    /// Neck → head top.
    Head,
    /// Neck → pelvis.
    Torso,
    /// Shoulder → elbow (two per person).
    UpperArm,
    /// Elbow → wrist (two per person).
    LowerArm,
    /// Hip → knee (two per person).
    UpperLeg,
    /// Knee → ankle (two per person).
    LowerLeg,
}

impl PartType {
    /// All six, in index order.
    pub const ALL: [PartType; 6] = [
        PartType::Head,
        PartType::Torso,
        PartType::UpperArm,
        PartType::LowerArm,
        PartType::UpperLeg,
        PartType::LowerLeg,
    ];

    /// Position in [`Self::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Whether the person has two of this part (a limb pair).
    pub const fn is_paired(self) -> bool {
        !matches!(self, PartType::Head | PartType::Torso)
    }

    /// The part type this one hangs from in the kinematic tree, `None` for
    /// the torso (the root). A lower arm hangs from the upper arm of the
    /// same index.
    pub const fn parent(self) -> Option<PartType> {
        match self {
            PartType::Torso => None,
            PartType::Head | PartType::UpperArm | PartType::UpperLeg => Some(PartType::Torso),
            PartType::LowerArm => Some(PartType::UpperArm),
            PartType::LowerLeg => Some(PartType::UpperLeg),
        }
    }
}

/// The ten parts of DESIGN.md, with the association's index 1/2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Part {
    /// `head`: neck → head_top.
    Head,
    /// `torso`: neck → pelvis.
    Torso,
    /// `upper_arm_1`.
    UpperArm1,
    /// `upper_arm_2`.
    UpperArm2,
    /// `lower_arm_1`, hangs from `upper_arm_1`.
    LowerArm1,
    /// `lower_arm_2`, hangs from `upper_arm_2`.
    LowerArm2,
    /// `upper_leg_1`.
    UpperLeg1,
    /// `upper_leg_2`.
    UpperLeg2,
    /// `lower_leg_1`, hangs from `upper_leg_1`.
    LowerLeg1,
    /// `lower_leg_2`, hangs from `upper_leg_2`.
    LowerLeg2,
}

impl Part {
    /// All ten, in index order.
    pub const ALL: [Part; 10] = [
        Part::Head,
        Part::Torso,
        Part::UpperArm1,
        Part::UpperArm2,
        Part::LowerArm1,
        Part::LowerArm2,
        Part::UpperLeg1,
        Part::UpperLeg2,
        Part::LowerLeg1,
        Part::LowerLeg2,
    ];

    /// Position in [`Self::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The name used in `report.json`.
    pub const fn name(self) -> &'static str {
        match self {
            Part::Head => "head",
            Part::Torso => "torso",
            Part::UpperArm1 => "upper_arm_1",
            Part::UpperArm2 => "upper_arm_2",
            Part::LowerArm1 => "lower_arm_1",
            Part::LowerArm2 => "lower_arm_2",
            Part::UpperLeg1 => "upper_leg_1",
            Part::UpperLeg2 => "upper_leg_2",
            Part::LowerLeg1 => "lower_leg_1",
            Part::LowerLeg2 => "lower_leg_2",
        }
    }

    /// Its type.
    pub const fn part_type(self) -> PartType {
        match self {
            Part::Head => PartType::Head,
            Part::Torso => PartType::Torso,
            Part::UpperArm1 | Part::UpperArm2 => PartType::UpperArm,
            Part::LowerArm1 | Part::LowerArm2 => PartType::LowerArm,
            Part::UpperLeg1 | Part::UpperLeg2 => PartType::UpperLeg,
            Part::LowerLeg1 | Part::LowerLeg2 => PartType::LowerLeg,
        }
    }

    /// 0 for index 1 (and unpaired parts), 1 for index 2.
    pub const fn slot(self) -> usize {
        match self {
            Part::UpperArm2 | Part::LowerArm2 | Part::UpperLeg2 | Part::LowerLeg2 => 1,
            _ => 0,
        }
    }

    /// The part of type `t` in slot `slot` (0 or 1; unpaired types ignore it).
    pub const fn of(t: PartType, slot: usize) -> Part {
        match (t, slot) {
            (PartType::Head, _) => Part::Head,
            (PartType::Torso, _) => Part::Torso,
            (PartType::UpperArm, 0) => Part::UpperArm1,
            (PartType::UpperArm, _) => Part::UpperArm2,
            (PartType::LowerArm, 0) => Part::LowerArm1,
            (PartType::LowerArm, _) => Part::LowerArm2,
            (PartType::UpperLeg, 0) => Part::UpperLeg1,
            (PartType::UpperLeg, _) => Part::UpperLeg2,
            (PartType::LowerLeg, 0) => Part::LowerLeg1,
            (PartType::LowerLeg, _) => Part::LowerLeg2,
        }
    }
}

/// What a detector believes about the side of a candidate. Only a hint:
/// the association (§2.2.1) decides the index 1/2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub enum SideHint {
    /// No opinion (the classical detector, the paper's detector).
    #[default]
    Unknown,
    /// The person's left.
    Left,
    /// The person's right.
    Right,
}

/// A candidate segment of one part type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct Candidate {
    /// Proximal end (neck, shoulder, elbow, hip, knee).
    pub proximal: Pt,
    /// Distal end (head top, pelvis, elbow, wrist, knee, ankle).
    pub distal: Pt,
    /// Detector confidence, Q15 ([`SCORE_ONE`] = 1.0).
    pub score: u16,
    /// The detector's side belief.
    pub side: SideHint,
}

/// Up to [`MAX_CANDIDATES`] candidates of one part type, best score first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct CandidateList {
    len: u8,
    items: [Candidate; MAX_CANDIDATES],
}

impl CandidateList {
    /// The candidates, best first.
    pub fn as_slice(&self) -> &[Candidate] {
        &self.items[..usize::from(self.len)]
    }

    /// Number of candidates.
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }

    /// No candidates.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Removes every candidate.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Applies `f` to every candidate (order and scores are the caller's
    /// to keep).
    pub fn map_in_place(&mut self, f: impl Fn(&mut Candidate)) {
        for c in &mut self.items[..usize::from(self.len)] {
            f(c);
        }
    }

    /// Inserts `c` in score order (ties keep insertion order). When the list
    /// is full, `c` replaces the worst candidate if it scores higher, and is
    /// dropped otherwise. Returns whether it was kept.
    pub fn insert(&mut self, c: Candidate) -> bool {
        let n = usize::from(self.len);
        let pos = self.items[..n]
            .iter()
            .position(|o| o.score < c.score)
            .unwrap_or(n);
        if pos >= MAX_CANDIDATES {
            return false;
        }
        let last = n.min(MAX_CANDIDATES - 1);
        self.items.copy_within(pos..last, pos + 1);
        self.items[pos] = c;
        if n < MAX_CANDIDATES {
            self.len += 1;
        }
        true
    }
}

/// Every candidate of one frame: one list per [`PartType`]. Fixed size
/// (`6 × (1 + 4 × 20)` bytes and padding), so the recorder can keep one per
/// frame without allocating.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct FrameParts {
    lists: [CandidateList; 6],
}

impl FrameParts {
    /// The candidates of type `t`, best first.
    pub fn of(&self, t: PartType) -> &[Candidate] {
        self.lists[t.index()].as_slice()
    }

    /// The list of type `t`, to fill.
    pub fn list_mut(&mut self, t: PartType) -> &mut CandidateList {
        &mut self.lists[t.index()]
    }

    /// Removes every candidate.
    pub fn clear(&mut self) {
        for l in &mut self.lists {
            l.clear();
        }
    }

    /// Whether no part type has a candidate.
    pub fn is_empty(&self) -> bool {
        self.lists.iter().all(CandidateList::is_empty)
    }
}

/// What a detector sees of one frame.
#[derive(Debug, Clone, Copy)]
pub struct DetectorInput<'a> {
    /// The frame at working resolution (luma, and RGB when the camera gives
    /// colour).
    pub frame: &'a WorkingFrame,
    /// The foreground of this frame (mask, box, `g`).
    pub foreground: &'a ForegroundFrame,
    /// Frame index in the clip, 0-based.
    pub index: usize,
}

/// A per-frame body-part detector: a frame (and its foreground) in, scored
/// candidates out. Detectors may keep state across frames (a tracking crop,
/// colour models learned from the clip), but `detect` must not allocate:
/// every buffer is sized in the constructor.
pub trait PartDetector {
    /// Finds the parts in `input` and writes them into `out` (cleared
    /// first). Finding nothing is an answer: `out` stays empty.
    fn detect(&mut self, input: &DetectorInput<'_>, out: &mut FrameParts);

    /// Heap bytes held by the detector (buffers sized once).
    fn heap_bytes(&self) -> usize;

    /// Short name for the report (`"classical"`, `"landmark"`).
    fn name(&self) -> &'static str;

    /// Forgets what was learned from the current clip (tracking crop,
    /// appearance models) before the next recording. Detectors without
    /// clip state need not override it.
    fn reset(&mut self) {}

    /// Whether a person other than the followed one is in `input`'s frame,
    /// outside the box `followed` (working pixels): asked a few times per
    /// recording, so the cards can say a second person was seen
    /// ([`super::follow`]). Detectors that cannot tell answer `None`, and
    /// the follower's motion rule decides alone.
    fn person_beside(&mut self, _input: &DetectorInput<'_>, _followed: BBox) -> Option<bool> {
        None
    }
}

impl<T: PartDetector + ?Sized> PartDetector for &mut T {
    fn detect(&mut self, input: &DetectorInput<'_>, out: &mut FrameParts) {
        T::detect(self, input, out);
    }

    fn heap_bytes(&self) -> usize {
        T::heap_bytes(self)
    }

    fn name(&self) -> &'static str {
        T::name(self)
    }

    fn reset(&mut self) {
        T::reset(self);
    }

    fn person_beside(&mut self, input: &DetectorInput<'_>, followed: BBox) -> Option<bool> {
        T::person_beside(self, input, followed)
    }
}

/// One part's segment in one frame, after association: `None` where the
/// part was not found.
pub type PartSeg = Option<(Pt, Pt)>;

/// The ten parts of one frame, indexed by [`Part::index`].
pub type FrameTrack = [PartSeg; 10];

#[cfg(test)]
mod tests {
    use super::*;

    fn cand(score: u16) -> Candidate {
        Candidate {
            score,
            ..Candidate::default()
        }
    }

    #[test]
    fn list_keeps_the_best_in_order() {
        let mut l = CandidateList::default();
        for s in [5, 9, 1, 7, 3, 8] {
            l.insert(cand(s));
        }
        let scores: Vec<u16> = l.as_slice().iter().map(|c| c.score).collect();
        assert_eq!(scores, [9, 8, 7, 5]);
        assert!(!l.insert(cand(2)));
        assert!(l.insert(cand(6)));
        let scores: Vec<u16> = l.as_slice().iter().map(|c| c.score).collect();
        assert_eq!(scores, [9, 8, 7, 6]);
    }

    #[test]
    fn names_and_slots_round_trip() {
        for p in Part::ALL {
            assert_eq!(Part::of(p.part_type(), p.slot()), p);
            assert_eq!(Part::ALL[p.index()], p);
        }
        assert_eq!(Part::LowerLeg2.name(), "lower_leg_2");
        assert_eq!(PartType::LowerArm.parent(), Some(PartType::UpperArm));
    }

    #[test]
    fn frame_parts_is_small() {
        assert!(std::mem::size_of::<FrameParts>() <= 600);
    }
}
