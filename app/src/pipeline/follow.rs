//! The person to follow (issue 11, item 3): of the people the foreground
//! finds, the one who moves most in the first seconds of the recording is
//! the patient; a therapist standing by is ignored, and whether a second
//! person was seen is remembered for the cards.
//!
//! # Method
//!
//! [`Follower::choose`] runs once per frame inside
//! [`super::background::Foreground::step`], on the 4-connected components
//! of the regularised mask, before the foreground keeps one body. Each
//! component carries its count of *moving* pixels (frame difference of the
//! working luma above [`super::background::ForegroundParams::diff_luma`]).
//! The follower keeps up to [`SLOTS`] people as boxes matched from frame to
//! frame by overlap (a component joins the slot its box overlaps most; the
//! slot's box becomes the union of its components). A slot sums the moving
//! pixels of its components, in total and as a decaying recent sum (time
//! constant [`FollowParams::recent_shift`]: 2⁵ = 32 frames).
//!
//! - During the first [`FollowParams::choose_frames`] frames (3 s at
//!   25 fps) the target is the live slot with the largest total motion
//!   (the largest area while nothing has moved), re-decided every frame,
//!   among the slots at least [`FollowParams::min_height_permille`] of the
//!   frame tall (a poster or a hand that moves first is no person).
//! - After that the target is kept: the main component is the eligible one
//!   that overlaps the target's box most, and the box follows it. A frame
//!   without such a component has an empty mask (the patient left the
//!   picture; the therapist is not taken instead). A target unmatched for
//!   [`FollowParams::forget_frames`] is dropped and the person with the
//!   largest *recent* motion is chosen, never one who was seen beside the
//!   followed person after the choice (the therapist stays ignored).
//! - A second person was seen when a slot other than the target, at least
//!   half the target's height and person-sized by the same rule as the
//!   target ([`FollowParams::min_height_permille`] of the frame: a goal post
//!   or a watermark that a shaking camera makes "move" is no person) and
//!   standing (its box no wider than tall: a panning camera turns a row of
//!   spectators into one wide moving band), not stacked above or below it (less than half of its width over the
//!   target's columns), moved in at least [`FollowParams::second_frames`]
//!   frames (`second_min_moving` pixels or more each).
//!
//! A board with the landmark network has a better witness than frame
//! differences: [`BesideWatch`] asks the network, at 0.5, 1.5 and 2.5 s,
//! and at up to [`BESIDE_LOOKS`] more whole-second marks once the rule
//! above suspects someone, whether a whole body stands beside the followed
//! person. Once the network has answered, only its confirmation counts:
//! frame differences also come from a hand-held camera's shake, and in the
//! shaken JHMDB clip a patch of the goal passed the rule above, while on
//! the `synth --people 2` clips it is the network that finds the
//! therapist. A detector that cannot tell leaves the rule above to decide.
//!
//! Choices where the issue is vague: "the first seconds" is 3 s (the
//! foreground's own boot phase); motion is frame differences rather than
//! flow, because the foreground runs before the flow in the recorder and
//! differences are one subtraction per pixel; the therapist is recognised
//! only by moving less, not by appearance.
//!
//! Integer only, fixed size (`SLOTS` slots in the struct), no allocation.
//! Measured effect on the `synth --people 2` clips: see
//! `tests/tests/follow.rs` and the table in the report there.

use super::background::Component;

/// People tracked at once.
pub const SLOTS: usize = 6;

/// Looks for a person beside the followed one at the start of a
/// recording (one a second), and again at most this many once the
/// follower suspects a second person.
pub const BESIDE_LOOKS: usize = 3;

/// When the detector is asked whether a person stands beside the followed
/// one, and whether the cards say a second person was seen (see the
/// module doc). Time is the recorded frame index; nothing here reads a
/// clock.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BesideWatch {
    /// The detector found a person beside the followed one.
    seen: bool,
    /// The detector answered at least once (it can tell).
    answered: bool,
    /// Looks made after the first [`BESIDE_LOOKS`] seconds.
    extra: usize,
}

impl BesideWatch {
    /// Nothing seen, nothing asked.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether to ask the detector in frame `index` of a recording at
    /// `per_second` frames a second (half a second past each whole
    /// second), while the follower does (`suspected`) or does not suspect
    /// a second person. Counts the look.
    pub fn due(&mut self, index: usize, per_second: usize, suspected: bool) -> bool {
        let per_second = per_second.max(1);
        if self.seen || index % per_second != per_second / 2 {
            return false;
        }
        if index < BESIDE_LOOKS * per_second {
            return true;
        }
        if suspected && self.extra < BESIDE_LOOKS {
            self.extra += 1;
            return true;
        }
        false
    }

    /// Takes the detector's answer to a look (`None`: it cannot tell).
    pub fn answer(&mut self, found: Option<bool>) {
        if let Some(found) = found {
            self.answered = true;
            self.seen |= found;
        }
    }

    /// Whether a second person was seen, given the follower's motion rule:
    /// the detector's word when it gave one, else the rule's.
    pub fn second_person(&self, follower: bool) -> bool {
        if self.answered {
            self.seen
        } else {
            follower
        }
    }
}

/// Tuning of the [`Follower`]; frames are recorded frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FollowParams {
    /// Frames from the start during which the target may change (default
    /// 75, 3 s at 25 fps).
    pub choose_frames: u32,
    /// A slot not matched for this many frames is forgotten (default 50).
    pub forget_frames: u32,
    /// The recent motion decays by `1 / 2^recent_shift` per frame
    /// (default 5).
    pub recent_shift: u32,
    /// Frames with motion a second person needs (default 10).
    pub second_frames: u32,
    /// Moving pixels that make a frame count as "moved" for the second
    /// person (default 8).
    pub second_min_moving: u32,
    /// Only people at least this tall, per mille of the frame height, may
    /// become the target or count as a second person (default 300: a patient at a physio station
    /// stands in most of the picture; a poster or a hand of the therapist
    /// that moves before the patient does is not a person). While nobody
    /// is that tall, the largest is followed.
    pub min_height_permille: u32,
}

impl Default for FollowParams {
    fn default() -> Self {
        Self {
            choose_frames: 75,
            forget_frames: 50,
            recent_shift: 5,
            second_frames: 10,
            second_min_moving: 8,
            min_height_permille: 300,
        }
    }
}

/// Box `(x0, y0, x1, y1)`, end exclusive.
type Box4 = (u16, u16, u16, u16);

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct Slot {
    live: bool,
    bbox: Box4,
    /// Moving pixels since the slot appeared.
    total: u64,
    /// Decaying sum of moving pixels.
    recent: u64,
    /// Frames with at least `second_min_moving` moving pixels.
    moving_frames: u32,
    /// Frame of the last match.
    last: u32,
    /// Area at the last match.
    area: u32,
    /// Seen beside the decided target: never becomes the target.
    ignored: bool,
}

fn overlap(a: Box4, b: Box4) -> u32 {
    let w = a.2.min(b.2).saturating_sub(a.0.max(b.0));
    let h = a.3.min(b.3).saturating_sub(a.1.max(b.1));
    u32::from(w) * u32::from(h)
}

fn union(a: Box4, b: Box4) -> Box4 {
    (a.0.min(b.0), a.1.min(b.1), a.2.max(b.2), a.3.max(b.3))
}

/// Chooses and keeps the person to follow; see the module doc.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Follower {
    p: FollowParams,
    slots: [Slot; SLOTS],
    frame: u32,
    target: Option<usize>,
    second: bool,
}

impl Follower {
    /// A follower that has seen nothing.
    pub fn new(params: FollowParams) -> Self {
        Self {
            p: params,
            slots: [Slot::default(); SLOTS],
            frame: 0,
            target: None,
            second: false,
        }
    }

    /// Forgets everyone: the next frame starts a new choice.
    pub fn reset(&mut self) {
        *self = Self::new(self.p);
    }

    /// Whether a second person was seen since the last [`Self::reset`].
    pub fn second_person_seen(&self) -> bool {
        self.second
    }

    /// Whether the choosing phase is over.
    pub fn decided(&self) -> bool {
        self.frame >= self.p.choose_frames && self.target.is_some()
    }

    /// The target's box, when there is a target.
    pub fn target_box(&self) -> Option<Box4> {
        self.target.map(|t| self.slots[t].bbox)
    }

    /// Matches this frame's `comps` (those of at least `min_area` pixels
    /// count) to the people seen so far and returns the index in `comps` of
    /// the component to follow, among those `eligible` accepts, in a frame
    /// `height` pixels tall.
    pub fn choose(
        &mut self,
        comps: &[Component],
        min_area: u32,
        height: usize,
        eligible: impl Fn(&Component) -> bool,
    ) -> Option<usize> {
        let frame = self.frame;
        self.frame = self.frame.saturating_add(1);
        let mut matched_box: [Option<Box4>; SLOTS] = [None; SLOTS];
        let mut moving = [0u32; SLOTS];
        let mut area = [0u32; SLOTS];
        for c in comps.iter().filter(|c| c.area >= min_area) {
            let best = (0..SLOTS)
                .filter(|&s| self.slots[s].live)
                .map(|s| (overlap(self.slots[s].bbox, c.bbox), s))
                .filter(|&(o, _)| o > 0)
                .max();
            let s = match best {
                Some((_, s)) => s,
                None => match self.free_slot(frame) {
                    Some(s) => {
                        self.slots[s] = Slot {
                            live: true,
                            bbox: c.bbox,
                            last: frame,
                            ..Slot::default()
                        };
                        s
                    }
                    None => continue,
                },
            };
            matched_box[s] = Some(matched_box[s].map_or(c.bbox, |b| union(b, c.bbox)));
            moving[s] = moving[s].saturating_add(c.moving);
            area[s] = area[s].saturating_add(c.area);
        }
        for (s, slot) in self.slots.iter_mut().enumerate() {
            if !slot.live {
                continue;
            }
            slot.recent -= slot.recent >> self.p.recent_shift;
            if let Some(b) = matched_box[s] {
                slot.bbox = b;
                slot.last = frame;
                slot.area = area[s];
                slot.total = slot.total.saturating_add(u64::from(moving[s]));
                slot.recent = slot.recent.saturating_add(u64::from(moving[s]));
                if moving[s] >= self.p.second_min_moving {
                    slot.moving_frames = slot.moving_frames.saturating_add(1);
                }
            } else if frame.saturating_sub(slot.last) >= self.p.forget_frames {
                slot.live = false;
                if self.target == Some(s) {
                    self.target = None;
                }
            }
        }
        let choosing = frame < self.p.choose_frames;
        if choosing || self.target.is_none() {
            // Only people seen in this frame can become the target.
            let tall = self.person_height(height);
            let key = |s: usize| {
                let sl = &self.slots[s];
                let m = if choosing { sl.total } else { sl.recent };
                let h = u64::from(sl.bbox.3.saturating_sub(sl.bbox.1));
                // A person-sized slot first, then motion, then area.
                (h >= tall, if h >= tall { m } else { 0 }, sl.area)
            };
            self.target = (0..SLOTS)
                .filter(|&s| {
                    let sl = &self.slots[s];
                    sl.live && !sl.ignored && matched_box[s].is_some()
                })
                .max_by_key(|&s| key(s));
        }
        let t = self.target?;
        if !choosing && matched_box[t].is_some() {
            // Whoever is seen beside the followed person is a bystander.
            for (s, sl) in self.slots.iter_mut().enumerate() {
                sl.ignored |= s != t && matched_box[s].is_some();
            }
        }
        self.note_second(t, height);
        let tb = self.slots[t].bbox;
        let main = comps
            .iter()
            .enumerate()
            .filter(|(_, c)| c.area >= min_area && eligible(c))
            .map(|(k, c)| (overlap(tb, c.bbox), c.area, k))
            .filter(|&(o, _, _)| o > 0)
            .max()
            .map(|(_, _, k)| k);
        if let Some(k) = main {
            // The box follows the followed body (its parts joined later).
            self.slots[t].bbox = comps[k].bbox;
        }
        main
    }

    /// The least height of a person in a frame `height` pixels tall
    /// ([`FollowParams::min_height_permille`]).
    fn person_height(&self, height: usize) -> u64 {
        u64::try_from(height)
            .unwrap_or(u64::MAX)
            .saturating_mul(u64::from(self.p.min_height_permille))
            / 1000
    }

    /// A free slot, or the longest-unmatched one that is not the target.
    fn free_slot(&self, frame: u32) -> Option<usize> {
        if let Some(s) = (0..SLOTS).find(|&s| !self.slots[s].live) {
            return Some(s);
        }
        (0..SLOTS)
            .filter(|&s| Some(s) != self.target && self.slots[s].last < frame)
            .min_by_key(|&s| self.slots[s].last)
    }

    fn note_second(&mut self, t: usize, height: usize) {
        if self.second {
            return;
        }
        let tb = self.slots[t].bbox;
        let th = u32::from(tb.3.saturating_sub(tb.1));
        let tall = self.person_height(height);
        self.second = (0..SLOTS).any(|s| {
            let sl = &self.slots[s];
            let b = sl.bbox;
            let h = u32::from(b.3.saturating_sub(b.1));
            let w = u32::from(b.2.saturating_sub(b.0));
            let cols = u32::from(b.2.min(tb.2).saturating_sub(b.0.max(tb.0)));
            s != t
                && sl.live
                && 2 * h >= th
                && u64::from(h) >= tall
                && w <= h
                && 2 * cols < w
                && sl.moving_frames >= self.p.second_frames
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn comp(x0: u16, y0: u16, x1: u16, y1: u16, moving: u32) -> Component {
        Component {
            area: u32::from(x1 - x0) * u32::from(y1 - y0) / 2,
            touches_border: false,
            flagged: true,
            moving,
            bbox: (x0, y0, x1, y1),
        }
    }

    /// A big still person at the left, a smaller moving one at the right.
    fn frame(t: u16, moving_small: u32) -> [Component; 2] {
        [
            comp(10, 20, 60, 200, 1),
            comp(150 + t % 3, 40, 190 + t % 3, 190, moving_small),
        ]
    }

    #[test]
    fn the_detector_is_asked_at_the_start_and_again_when_the_follower_suspects() {
        let mut w = BesideWatch::new();
        let looks: Vec<usize> = (0..250).filter(|&t| w.due(t, 25, false)).collect();
        assert_eq!(looks, [12, 37, 62]);
        let mut w = BesideWatch::new();
        let looks: Vec<usize> = (0..250).filter(|&t| w.due(t, 25, t >= 100)).collect();
        assert_eq!(looks, [12, 37, 62, 112, 137, 162]);
        // Once seen, no more looks.
        let mut w = BesideWatch::new();
        w.answer(Some(true));
        assert!(!(0..250).any(|t| w.due(t, 25, true)));
    }

    #[test]
    fn the_detectors_word_overrides_the_motion_rule_when_it_can_tell() {
        let mut w = BesideWatch::new();
        assert!(w.second_person(true), "no answer yet: the rule decides");
        w.answer(None);
        assert!(w.second_person(true) && !w.second_person(false));
        w.answer(Some(false));
        assert!(!w.second_person(true), "the network saw nobody beside");
        w.answer(Some(true));
        assert!(w.second_person(false));
    }

    #[test]
    fn the_one_who_moves_most_is_followed_not_the_largest() {
        let mut f = Follower::new(FollowParams::default());
        // Nothing moves yet: the largest is followed.
        let c = [comp(10, 20, 60, 200, 0), comp(150, 40, 190, 190, 0)];
        assert_eq!(f.choose(&c, 10, 240, |_| true), Some(0));
        for t in 1..200 {
            let c = frame(t, 300);
            let main = f.choose(&c, 10, 240, |_| true);
            if t >= 2 {
                assert_eq!(main, Some(1), "frame {t}");
            }
        }
        assert!(f.decided());
    }

    #[test]
    fn the_still_bystander_is_not_a_second_person_but_a_moving_one_is() {
        let mut f = Follower::new(FollowParams::default());
        for t in 0..100 {
            f.choose(&frame(t, 300), 10, 240, |_| true);
        }
        // The big one moved 1 px per frame: under second_min_moving.
        assert!(!f.second_person_seen());
        let mut g = Follower::new(FollowParams::default());
        for t in 0..100 {
            let mut c = frame(t, 300);
            c[0].moving = 20;
            g.choose(&c, 10, 240, |_| true);
        }
        assert!(g.second_person_seen());
    }

    #[test]
    fn after_the_choice_the_target_is_kept_and_its_absence_gives_nothing() {
        let mut f = Follower::new(FollowParams::default());
        for t in 0..80 {
            assert!(f.choose(&frame(t, 300), 10, 240, |_| true).is_some());
        }
        // The bystander starts waving more than the patient: still the patient.
        for t in 80..120 {
            let mut c = frame(t, 50);
            c[0].moving = 5000;
            assert_eq!(f.choose(&c, 10, 240, |_| true), Some(1), "frame {t}");
        }
        // The patient leaves: nothing is followed (not the bystander).
        let only = [comp(10, 20, 60, 200, 1)];
        for t in 120..140 {
            assert_eq!(f.choose(&only, 10, 240, |_| true), None, "frame {t}");
        }
        // The patient comes back on the same spot.
        assert_eq!(f.choose(&frame(140, 300), 10, 240, |_| true), Some(1));
        // Gone for longer than forget_frames: the bystander is still not
        // taken, and the patient is found again elsewhere.
        for t in 141..260 {
            assert_eq!(f.choose(&only, 10, 240, |_| true), None, "frame {t}");
        }
        let back = [comp(10, 20, 60, 200, 1), comp(90, 40, 130, 190, 200)];
        assert_eq!(f.choose(&back, 10, 240, |_| true), Some(1));
    }

    #[test]
    fn a_short_moving_thing_is_no_person() {
        let mut f = Follower::new(FollowParams::default());
        for t in 0..100 {
            // A poster corner flickering (30 px tall) beside a still person.
            let c = [comp(100, 20, 160, 220, 0), comp(10, 50, 40, 80, 200)];
            assert_eq!(f.choose(&c, 10, 240, |_| true), Some(0), "frame {t}");
        }
    }

    #[test]
    fn a_short_thing_that_moves_beside_a_short_target_is_no_second_person() {
        let mut f = Follower::new(FollowParams::default());
        for t in 0..100 {
            // The followed body is broken to a 60 px fragment; beside it a
            // 50 px goal corner "moves" with the camera.
            let c = [
                comp(160, 110, 220, 170, 300),
                comp(70 + t % 2, 100, 130 + t % 2, 150, 40),
            ];
            f.choose(&c, 10, 240, |_| true);
        }
        assert!(!f.second_person_seen());
        // A band as tall as a person but twice as wide (a row of people the
        // camera pans over) is no second person either.
        let mut g = Follower::new(FollowParams::default());
        for t in 0..100 {
            let c = [
                comp(250, 20, 300, 220, 300),
                comp(t % 2, 60, 240 + t % 2, 180, 40),
            ];
            g.choose(&c, 10, 240, |_| true);
        }
        assert!(!g.second_person_seen());
    }

    #[test]
    fn small_and_ineligible_components_are_not_followed() {
        let mut f = Follower::new(FollowParams::default());
        let c = [comp(10, 20, 12, 22, 9)];
        assert_eq!(f.choose(&c, 10, 240, |_| true), None);
        let c = [comp(10, 20, 60, 200, 9)];
        assert_eq!(f.choose(&c, 10, 240, |_| false), None);
        assert_eq!(f.choose(&[], 10, 240, |_| true), None);
        f.reset();
        assert!(!f.second_person_seen());
    }
}
