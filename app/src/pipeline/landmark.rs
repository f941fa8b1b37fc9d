//! Body-part candidates from the pose-landmark network (MediaPipe BlazePose
//! GHUM lite, run by the integer engine of [`super::nn`]): the default
//! [`PartDetector`], feeding the association of §2.2.1.
//!
//! Per frame: choose a square crop (the foreground box on the first frame,
//! the previous frame's landmarks after that, the foreground box again when
//! the pose-presence score drops, the whole frame letterboxed when there is
//! no box), resample it to 256×256 RGB in integer arithmetic
//! ([`super::nn::crop`]), run the network, map its 33 body landmarks back
//! to working pixels in Q4, and turn them into the parts of DESIGN.md:
//! shoulders, elbows, wrists, hips, knees and ankles directly; neck and
//! pelvis as the midpoints of the shoulders and hips; head_top = nose +
//! 0.6 × (nose − neck) (the rule the real clips' truth uses). A segment's
//! score is the lower visibility of its two ends; the network's left/right
//! becomes a [`SideHint`], the association still decides. A pose-presence
//! score under [`LandmarkParams::min_presence`] gives no candidates.

use super::nn::crop::{Crop, CROP};
use super::parts::{Candidate, FrameParts, PartType, Pt, SideHint, SCORE_ONE};

/// Landmarks of the body the parts use (MediaPipe's 33-point topology).
pub const N_LANDMARKS: usize = 33;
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
    pub pts: [Pt; N_LANDMARKS],
    /// Visibility, Q15 ([`SCORE_ONE`] = 1.0).
    pub vis: [u16; N_LANDMARKS],
    /// Pose presence, Q15.
    pub presence: u16,
}

impl Default for Landmarks {
    fn default() -> Self {
        Self {
            pts: [Pt::default(); N_LANDMARKS],
            vis: [0; N_LANDMARKS],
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

/// Clamps a Q15 score.
pub fn score_q15(v: i32) -> u16 {
    u16::try_from(v.clamp(0, i32::from(SCORE_ONE))).unwrap_or(SCORE_ONE)
}

/// Side of the 256-pixel network input, re-exported for callers.
pub const INPUT_SIDE: usize = CROP;

/// Maps landmark `k` of the raw network output (`x`, `y` in crop pixels with
/// `frac` fraction bits) through `crop` to working pixels.
pub fn to_frame(crop: &Crop, x: i32, y: i32, frac: u32) -> Pt {
    crop.to_frame(x, y, frac)
}
