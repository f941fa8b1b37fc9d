//! Framing help (issue 11, item 2): whether the whole body is in view,
//! and what to do when it is not — "step back", "move left", "move
//! right", "all in view", or nothing when nobody is in view.
//!
//! Not a stage of Lu & Jiang; it keeps their input usable: every stage
//! after the detector assumes the whole body is in the picture.
//!
//! # Rule
//!
//! The body's extent is the box around the landmarks of the pose network
//! ([`extent_of_landmarks`]: the 33 body points, which the network places
//! also outside the picture when a limb is cut, and the head top, nose +
//! 0.6 × (nose − neck) as in [`super::landmark`]), or around the part
//! candidates of any detector ([`extent_of_parts`]), joined with the
//! foreground box when the two overlap ([`combine`]: joints sit inside the
//! silhouette), or, when no detector found anyone, the foreground box
//! ([`extent_of_box`]). A body shorter than
//! [`FramingParams::min_height_permille`] of the frame (250 ‰) is nobody.
//! The extent is
//! *out* at an edge when it comes closer to it than the margin,
//! [`FramingParams::margin_permille`] of the frame's side (default 20 ‰:
//! 6 px of 320, 5 px of 240 — a wrist or a foot at the very edge is
//! already cut in practice, and the network's points sit on joints, a
//! little inside the silhouette). Then, in order:
//!
//! 1. out at the top or the bottom, or at both sides: **step back** (the
//!    camera is fixed; only distance makes the person smaller);
//! 2. out at one side: **move** away from it — the person's own left or
//!    right when the camera faces the patient
//!    ([`FramingParams::faces_patient`]: the image's left is the person's
//!    right), the image's directions otherwise;
//! 3. else **all in view**.
//!
//! [`LeaveWatch`] turns per-frame advice during a recording into one
//! warning when the person has been out of view (advice other than "all
//! in view", or nobody) for [`LeaveWatch::new`]'s number of frames in a
//! row (the firmware uses half a second), so one bad detection does not
//! warn.
//!
//! Pure and integer-only; nothing allocates.

use super::background::BBox;
use super::landmark::{idx, Landmarks, N_LANDMARKS};
use super::parts::{FrameParts, PartType, Pt, COORD_ONE};

/// What the person in front of the camera should do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Advice {
    /// The body is cut at the top or bottom, or at both sides.
    StepBack,
    /// Move to the left (see [`FramingParams::faces_patient`]).
    MoveLeft,
    /// Move to the right.
    MoveRight,
    /// The whole body is in view.
    AllInView,
}

impl Advice {
    /// The words on the Ready screen.
    pub const fn text(self) -> &'static str {
        match self {
            Self::StepBack => "step back",
            Self::MoveLeft => "move left",
            Self::MoveRight => "move right",
            Self::AllInView => "all in view",
        }
    }
}

/// Settings of [`advise`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FramingParams {
    /// Margin at every edge, per mille of the frame's side there (default
    /// 20).
    pub margin_permille: u32,
    /// The camera faces the person (front view): "left" and "right" are
    /// the person's own, mirrored from the image. Otherwise they are the
    /// image's.
    pub faces_patient: bool,
    /// A body shorter than this, per mille of the frame height, is nobody
    /// (default 250: a patient at a physio station fills most of the
    /// height; the network also "finds" small poses in posters).
    pub min_height_permille: u32,
}

impl Default for FramingParams {
    fn default() -> Self {
        Self {
            margin_permille: 20,
            faces_patient: true,
            min_height_permille: 250,
        }
    }
}

/// A body's box, Q4 working pixels, `x0 ≤ x1`, `y0 ≤ y1` (may reach
/// outside the frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Extent {
    /// Leftmost x.
    pub x0: i32,
    /// Topmost y.
    pub y0: i32,
    /// Rightmost x.
    pub x1: i32,
    /// Lowest y.
    pub y1: i32,
}

impl Extent {
    /// The box around `pts`, `None` when there are none.
    pub fn around(pts: impl IntoIterator<Item = Pt>) -> Option<Self> {
        pts.into_iter().fold(None, |e: Option<Self>, p| {
            Some(match e {
                None => Self {
                    x0: p.x,
                    y0: p.y,
                    x1: p.x,
                    y1: p.y,
                },
                Some(e) => Self {
                    x0: e.x0.min(p.x),
                    y0: e.y0.min(p.y),
                    x1: e.x1.max(p.x),
                    y1: e.y1.max(p.y),
                },
            })
        })
    }
}

/// The extent of the network's body landmarks and the head top.
pub fn extent_of_landmarks(l: &Landmarks) -> Extent {
    let p = |i: usize| l.pts[i];
    let neck = Pt::new(
        (p(idx::L_SHOULDER).x + p(idx::R_SHOULDER).x) / 2,
        (p(idx::L_SHOULDER).y + p(idx::R_SHOULDER).y) / 2,
    );
    let nose = p(idx::NOSE);
    let head_top = Pt::new(
        nose.x + (3 * (nose.x - neck.x)) / 5,
        nose.y + (3 * (nose.y - neck.y)) / 5,
    );
    let body = l.pts[..N_LANDMARKS].iter().copied();
    Extent::around(body.chain([head_top])).unwrap_or(Extent {
        x0: head_top.x,
        y0: head_top.y,
        x1: head_top.x,
        y1: head_top.y,
    })
}

/// The extent of the best candidates (two of each paired type, one of the
/// head and torso), `None` when there are none.
pub fn extent_of_parts(parts: &FrameParts) -> Option<Extent> {
    let ends = PartType::ALL.into_iter().flat_map(|t| {
        let keep = if t.is_paired() { 2 } else { 1 };
        parts
            .of(t)
            .iter()
            .take(keep)
            .flat_map(|c| [c.proximal, c.distal])
    });
    Extent::around(ends)
}

/// The body's extent from the detector's points and the foreground box:
/// their union when they overlap (the network's points sit on joints, the
/// silhouette reaches further — a shoulder at the frame edge), the points
/// alone when they do not (the box is elsewhere: a poster, a shadow), the
/// box alone without points.
pub fn combine(points: Option<Extent>, fg_box: Option<Extent>) -> Option<Extent> {
    match (points, fg_box) {
        (Some(p), Some(b)) if p.x0 <= b.x1 && b.x0 <= p.x1 && p.y0 <= b.y1 && b.y0 <= p.y1 => {
            Some(Extent {
                x0: p.x0.min(b.x0),
                y0: p.y0.min(b.y0),
                x1: p.x1.max(b.x1),
                y1: p.y1.max(b.y1),
            })
        }
        (Some(p), _) => Some(p),
        (None, b) => b,
    }
}

/// The extent of a foreground box (working pixels, end exclusive).
pub fn extent_of_box(b: BBox) -> Extent {
    Extent {
        x0: i32::from(b.x0) * COORD_ONE,
        y0: i32::from(b.y0) * COORD_ONE,
        x1: i32::from(b.x1) * COORD_ONE,
        y1: i32::from(b.y1) * COORD_ONE,
    }
}

/// The advice for a body of `extent` in a `width × height` working frame;
/// `None` when nobody is in view. See the module doc.
pub fn advise(
    extent: Option<Extent>,
    (width, height): (usize, usize),
    p: &FramingParams,
) -> Option<Advice> {
    let e = extent?;
    let q4 = |v: usize| i32::try_from(v).unwrap_or(i32::MAX / COORD_ONE) * COORD_ONE;
    let (w, h) = (q4(width), q4(height));
    let margin = |side: i32| {
        let m = i64::from(side) * i64::from(p.margin_permille) / 1000;
        i32::try_from(m).unwrap_or(0).max(COORD_ONE)
    };
    let (mx, my) = (margin(w), margin(h));
    let tall = i64::from(h) * i64::from(p.min_height_permille) / 1000;
    if i64::from(e.y1) - i64::from(e.y0) < tall {
        return None;
    }
    // The last pixel's centre is (side − 1) px; "inside" keeps a margin
    // from it.
    let left = e.x0 < mx;
    let right = e.x1 > w - COORD_ONE - mx;
    let top = e.y0 < my;
    let bottom = e.y1 > h - COORD_ONE - my;
    Some(if top || bottom || (left && right) {
        Advice::StepBack
    } else if left {
        // Move toward the image's right: the person's left when facing us.
        if p.faces_patient {
            Advice::MoveLeft
        } else {
            Advice::MoveRight
        }
    } else if right {
        if p.faces_patient {
            Advice::MoveRight
        } else {
            Advice::MoveLeft
        }
    } else {
        Advice::AllInView
    })
}

/// Warns once per recording when the person stays out of view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LeaveWatch {
    frames: u32,
    out: u32,
    warned: bool,
}

impl LeaveWatch {
    /// Warns after `frames` frames in a row out of view (at least 1).
    pub fn new(frames: u32) -> Self {
        Self {
            frames: frames.max(1),
            out: 0,
            warned: false,
        }
    }

    /// A new recording: may warn again.
    pub fn reset(&mut self) {
        *self = Self::new(self.frames);
    }

    /// Takes one frame's advice; `true` exactly once per recording, on the
    /// frame the person has been out of view long enough.
    pub fn update(&mut self, advice: Option<Advice>) -> bool {
        if advice == Some(Advice::AllInView) {
            self.out = 0;
            return false;
        }
        self.out = self.out.saturating_add(1);
        if self.out >= self.frames && !self.warned {
            self.warned = true;
            return true;
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::parts::{Candidate, SideHint};

    const W: usize = 320;
    const H: usize = 240;

    /// A standing person, hand-made: landmarks in working pixels, centred
    /// at `cx`, feet at `feet`, `tall` pixels from head top to feet.
    fn person(cx: i32, feet: i32, tall: i32) -> Landmarks {
        let mut l = Landmarks::default();
        let at = |dx: i32, up: i32| Pt::px(cx + dx * tall / 100, feet - up * tall / 100);
        // (index, dx, height) in % of the height.
        let pose: [(usize, i32, i32); 13] = [
            (idx::NOSE, 0, 92),
            (idx::L_SHOULDER, 12, 80),
            (idx::R_SHOULDER, -12, 80),
            (idx::L_ELBOW, 15, 62),
            (idx::R_ELBOW, -15, 62),
            (idx::L_WRIST, 16, 46),
            (idx::R_WRIST, -16, 46),
            (idx::L_HIP, 8, 50),
            (idx::R_HIP, -8, 50),
            (idx::L_KNEE, 8, 27),
            (idx::R_KNEE, -8, 27),
            (idx::L_ANKLE, 8, 4),
            (idx::R_ANKLE, -8, 4),
        ];
        // Every other point (eyes, fingers, heels...) on the hip centre.
        l.pts = [at(0, 50); crate::pipeline::landmark::N_POINTS];
        for (i, dx, up) in pose {
            l.pts[i] = at(dx, up);
        }
        l.vis = [crate::pipeline::parts::SCORE_ONE; crate::pipeline::landmark::N_POINTS];
        l.presence = crate::pipeline::parts::SCORE_ONE;
        l
    }

    fn advice(l: &Landmarks) -> Option<Advice> {
        advise(
            Some(extent_of_landmarks(l)),
            (W, H),
            &FramingParams::default(),
        )
    }

    #[test]
    fn centred_and_whole_is_all_in_view() {
        assert_eq!(advice(&person(160, 220, 190)), Some(Advice::AllInView));
        assert_eq!(Advice::AllInView.text(), "all in view");
    }

    #[test]
    fn too_tall_or_cut_at_top_or_bottom_means_step_back() {
        // Taller than the frame.
        assert_eq!(advice(&person(160, 250, 260)), Some(Advice::StepBack));
        // Head cut at the top.
        assert_eq!(advice(&person(160, 200, 205)), Some(Advice::StepBack));
        // Feet below the frame.
        assert_eq!(advice(&person(160, 245, 200)), Some(Advice::StepBack));
        // Arms spread wider than the frame.
        let mut l = person(160, 220, 190);
        l.pts[idx::L_WRIST] = Pt::px(330, 150);
        l.pts[idx::R_WRIST] = Pt::px(-8, 150);
        assert_eq!(advice(&l), Some(Advice::StepBack));
    }

    #[test]
    fn cut_at_one_side_means_move_away_from_it() {
        // Cut at the image's left: move to the image's right, which is the
        // person's left when the camera faces them.
        let l = person(20, 220, 190);
        assert_eq!(advice(&l), Some(Advice::MoveLeft));
        let side = FramingParams {
            faces_patient: false,
            ..FramingParams::default()
        };
        let e = Some(extent_of_landmarks(&l));
        assert_eq!(advise(e, (W, H), &side), Some(Advice::MoveRight));
        // Cut at the image's right.
        assert_eq!(advice(&person(305, 220, 190)), Some(Advice::MoveRight));
        let e = Some(extent_of_landmarks(&person(305, 220, 190)));
        assert_eq!(advise(e, (W, H), &side), Some(Advice::MoveLeft));
    }

    #[test]
    fn the_margin_decides_at_the_edge() {
        // The rightmost point (the left wrist) is 30 px right of the
        // centre; the margin is 2 % of 320 = 6.4 px from the last pixel, 319.
        let inside = person(319 - 7 - 31, 220, 190);
        assert_eq!(advice(&inside), Some(Advice::AllInView));
        let touching = person(319 - 3 - 31, 220, 190);
        assert_eq!(advice(&touching), Some(Advice::MoveRight));
    }

    #[test]
    fn nobody_gives_nothing() {
        assert_eq!(advise(None, (W, H), &FramingParams::default()), None);
        assert_eq!(extent_of_parts(&FrameParts::default()), None);
        // A small pose (a poster): nobody.
        assert_eq!(advice(&person(160, 120, 50)), None);
    }

    #[test]
    fn the_box_widens_overlapping_points_only() {
        let e = |x0: i32, x1: i32| Extent {
            x0: x0 * COORD_ONE,
            y0: 20 * COORD_ONE,
            x1: x1 * COORD_ONE,
            y1: 220 * COORD_ONE,
        };
        let p = FramingParams::default();
        // Joints 9 px from the edge, the silhouette touching it.
        let joined = combine(Some(e(9, 40)), Some(e(0, 45)));
        assert_eq!(advise(joined, (W, H), &p), Some(Advice::MoveLeft));
        assert_eq!(advise(Some(e(9, 40)), (W, H), &p), Some(Advice::AllInView));
        // A box elsewhere is ignored.
        let apart = combine(Some(e(100, 200)), Some(e(0, 40)));
        assert_eq!(apart, Some(e(100, 200)));
        assert_eq!(combine(None, Some(e(0, 40))), Some(e(0, 40)));
    }

    #[test]
    fn parts_and_boxes_give_the_same_rule() {
        let mut parts = FrameParts::default();
        let seg = |a: Pt, b: Pt| Candidate {
            proximal: a,
            distal: b,
            score: 100,
            side: SideHint::Unknown,
        };
        parts
            .list_mut(PartType::Head)
            .insert(seg(Pt::px(160, 60), Pt::px(160, 30)));
        parts
            .list_mut(PartType::LowerLeg)
            .insert(seg(Pt::px(150, 180), Pt::px(150, 238)));
        let e = extent_of_parts(&parts);
        assert_eq!(e.map(|e| e.y1), Some(238 * COORD_ONE));
        assert_eq!(
            advise(e, (W, H), &FramingParams::default()),
            Some(Advice::StepBack)
        );
        let b = BBox {
            x0: 0,
            y0: 30,
            x1: 90,
            y1: 220,
        };
        let e = Some(extent_of_box(b));
        assert_eq!(
            advise(e, (W, H), &FramingParams::default()),
            Some(Advice::MoveLeft)
        );
    }

    #[test]
    fn leave_watch_warns_once_after_a_run_of_frames_out() {
        let mut w = LeaveWatch::new(3);
        let ok = Some(Advice::AllInView);
        let out = Some(Advice::MoveLeft);
        assert!(!w.update(out));
        assert!(!w.update(out));
        assert!(!w.update(ok), "a run broken by a good frame");
        assert!(!w.update(None));
        assert!(!w.update(out));
        assert!(w.update(out), "third frame in a row");
        assert!(!w.update(out), "only once");
        assert!(!w.update(ok));
        for _ in 0..5 {
            assert!(!w.update(None));
        }
        w.reset();
        assert!(!w.update(None));
        assert!(!w.update(None));
        assert!(w.update(None));
    }
}
