//! Movement depiction (§2.3): one [`Card`] per sub-action, an [`Overview`]
//! of the whole clip and the [`StatusScreen`]s, as output-independent
//! models that `crate::render` lays out for every display.
//!
//! # What a card holds (§2.3)
//!
//! - **Arrows** for the torso, the four half arms and the four half legs,
//!   and the head when it moves. The centre line is the mean of the part's
//!   point trajectories ([`PartPoints`]) per frame, fitted over the
//!   sub-action by a second-order polynomial in time per coordinate (least
//!   squares, "to further remove the gross motion errors"), sampled at
//!   [`ARROW_VERTICES`] vertices. Each vertex carries the speed of the
//!   fitted curve there (the derivative of the polynomial), which the
//!   renderers turn into brightness ("the brightness at each point on the
//!   arrow is proportional to the speed"). An arrow whose fitted length is
//!   below [`DepictParams::min_arrow_permille`] of the torso length (a
//!   fifth by default; the head's threshold is 1.5 times that, so it shows
//!   only "when it moves") is dropped, "to reduce clutter".
//! - **Colours**: one per part ([`PartStyle`]): each limb has its own hue
//!   family (arm 1 reds, arm 2 blues, leg 1 greens, leg 2 purples), the
//!   upper half darker than the lower, the torso amber and the head teal,
//!   so paired limbs and coordinated parts read apart; and a grey level
//!   for 4-grey panels (index 1 light, index 2 dark, torso and head
//!   black). The legend lists the parts that have an arrow.
//! - **Particles** on the trajectories of the limbs ("to depict the
//!   detailed movements"): the part's points at a few evenly spaced frames
//!   of the sub-action, with their age, for every limb whose mean path is
//!   longer than [`DepictParams::particle_min_permille`] of the torso
//!   (also limbs whose arrow was dropped: that is the subtle motion).
//! - **Ghosts**: the sub-action's ending frame and its middle frame, as a
//!   thumbnail reference ([`super::thumbs::ThumbRing`]) for raster outputs
//!   and as outlines for panels that draw only primitives: the contour of
//!   the largest foreground blob ([`ClipMotion::is_foreground`], traced on
//!   a grid of [`DepictParams::contour_step`] pixels and simplified) and
//!   the stick figure of the frame's tracked parts.
//! - **Header**: the recording's date and time when the input carries one
//!   (or `--time`), "time unknown" otherwise (never the clock of the
//!   machine that renders), the clip length, "card i of n" and the
//!   sub-action's time range.
//! - **Notes** in plain words: no tracked parts, a clip of one frame, a
//!   part that left the picture or was not seen for part of the movement.
//!
//! Where the paper is vague: the trajectories are averaged per frame over
//! the points present; the polynomial is fitted to the mean trajectory
//! reduced to at most [`FIT_BINS`] bin means (an integer least-squares fit
//! that cannot overflow i128); a part seen in fewer than half of the
//! sub-action's frames gets no arrow. The points are §2.2.2's trajectories
//! when the caller has them ([`crate::pipeline::trajectory::ClipPoints`],
//! what `summarize` hands over); without them [`SegmentSamples`] stands in:
//! points sampled evenly along each part's tracked segment.
//!
//! An arrow must also be confirmed by the image motion when the clip's
//! motion is at hand ([`DepictInput::motion`] with
//! [`ClipMotion::has_flow`]): the part's points at the
//! sub-action's start, carried by the optical flow alone, must get
//! [`DepictParams::flow_confirm_permille`] of the torso (half the arrow
//! threshold) from where they started. A detector that drifts or jitters
//! on a still limb (the thighs under a side bend, the hips a network
//! places with the trunk) moves the tracks but not the pixels.
//!
//! Through the whole pipeline (landmark detector, 24 synthetic clips,
//! seeds 2–3, both views; `cargo test --release -p kinogram-tests --test
//! depict_pipeline -- --ignored --nocapture`), with a part counted as still
//! when neither of its end joints moved 5 % of the torso: 340 of 372
//! arrows (91.4 %) within 30° of their distal joint's true displacement,
//! and 14 arrows on still parts — 13 of them on the legs of side views,
//! where the two legs overlap in the image and the flow of the raised leg
//! carries the standing leg's points. Without the flow check: 384 of 420
//! (91.4 %) and 31 on still parts.
//!
//! Everything is integer: coordinates are Q4 working pixels
//! ([`super::parts::COORD_ONE`]), speeds Q4 working pixels per second, so
//! the cards (and the arrows in `report.json`) are bit-identical on every
//! machine.
//!
//! The stand-in samples the distal half of each part (from 500 ‰ of the
//! way to the distal end), so an arrow shows where the part's end goes (the
//! hand, the knee, the hips for the trunk): sampling the whole segment put
//! the thigh's arrow of a side-view squat along the hip's drop, 79° off the
//! knee's path (seed 2).
//!
//! Measured (`cargo test --release -p kinogram-tests --test depict -- --nocapture`,
//! truth tracks of the six synthetic exercises, front and side view,
//! `DepictParams::default()` chosen on seed 1): seed 1, 200 of 208 arrows
//! (96.2 %) within 30° of their distal joint's true displacement; seeds
//! 2–4, 600 of 624 (96.2 %), 72 arrows whose distal joint ends where it
//! started (angle undefined, not counted), and no arrow for a part whose
//! distal joint moved less than 5 % of the torso. The misses are the
//! thighs of the side-view squat (39°: the arrow follows the thigh's distal
//! half, which drops with the hips while the knee goes forward).

use super::clip::ClipMotion;
use super::fx::div_round_i64;
use super::parts::{FrameTrack, Part, PartType, Pt, COORD_ONE};
use super::physio::Sides;
use super::segment::isqrt_u64;
use super::thumbs::ThumbRing;
use crate::summarize::Segment;

/// Vertices of an arrow's centre line.
pub const ARROW_VERTICES: usize = 16;
/// At most this many bins of the mean trajectory enter the fit.
pub const FIT_BINS: usize = 64;
/// Brightness of the fastest vertex on a card.
pub const BRIGHT_MAX: u8 = 255;

/// Tunable thresholds of the depiction, with their units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DepictParams {
    /// Arrows shorter than this, in ‰ of the torso length, are dropped.
    pub min_arrow_permille: u32,
    /// Limbs whose mean path is shorter than this (‰ of the torso) get no
    /// particles.
    pub particle_min_permille: u32,
    /// Frames per sub-action at which particles are placed.
    pub particle_steps: usize,
    /// An arrow needs the image motion to confirm it: the part's points at
    /// the sub-action's start, carried by the optical flow alone, must get
    /// at least this far (‰ of the torso) from where they started, when
    /// the clip's motion is known ([`DepictInput::motion`]).
    pub flow_confirm_permille: u32,
    /// Points sampled along a segment by [`SegmentSamples`].
    pub samples_per_part: usize,
    /// Where [`SegmentSamples`]' span starts along the segment, ‰ from the
    /// proximal end.
    pub samples_from_permille: u32,
    /// Grid step of the ghost contour, in working pixels.
    pub contour_step: usize,
    /// Vertices kept at most on one ghost contour.
    pub contour_max_points: usize,
    /// A second person was seen and ignored ([`super::follow`]): every
    /// card says so ([`SECOND_PERSON_NOTE`]).
    pub second_person: bool,
}

/// The note of a card when a second person was seen.
pub const SECOND_PERSON_NOTE: &str =
    "A second person was seen and ignored: the cards follow the one who moved most.";

impl Default for DepictParams {
    fn default() -> Self {
        Self {
            min_arrow_permille: 200,
            particle_min_permille: 50,
            particle_steps: 8,
            // Half the arrow threshold: the coarse flow under-reports a thin
            // limb's motion, so it only has to show that the part moved.
            flow_confirm_permille: 100,
            samples_per_part: 5,
            samples_from_permille: 500,
            contour_step: 2,
            contour_max_points: 160,
            second_person: false,
        }
    }
}

/// Point trajectories per part (§2.2.2's trajectory clusters): `count`
/// points per part, each a position per frame or `None` where lost.
pub trait PartPoints {
    /// Points tracked on `part`.
    fn count(&self, part: Part) -> usize;
    /// Point `k` of `part` in frame `t`.
    fn point(&self, part: Part, k: usize, t: usize) -> Option<Pt>;
}

/// Stand-in trajectories: `n` points evenly spaced along the distal part of
/// each part's tracked segment, from `from_permille` of the way (0 the
/// proximal end) to the distal end.
#[derive(Debug, Clone, Copy)]
pub struct SegmentSamples<'a> {
    /// One track per frame.
    pub tracks: &'a [FrameTrack],
    /// Points per part (at least 1; 1 is the middle of the span).
    pub n: usize,
    /// Where the sampled span starts, ‰ of the way from proximal to distal.
    pub from_permille: u32,
}

impl PartPoints for SegmentSamples<'_> {
    fn count(&self, _part: Part) -> usize {
        self.n.max(1)
    }

    fn point(&self, part: Part, k: usize, t: usize) -> Option<Pt> {
        let (a, b) = self.tracks.get(t)?[part.index()]?;
        let n = i64::try_from(self.n.max(1)).unwrap_or(1);
        let k = i64::try_from(k).unwrap_or(0);
        let f0 = i64::from(self.from_permille.min(1000));
        // Fraction along the segment in ‰: f0 + (1000 - f0)·k/(n-1).
        let (num, den) = if n == 1 {
            (f0 * 2 + (1000 - f0), 2000)
        } else {
            (f0 * (n - 1) + (1000 - f0) * k, 1000 * (n - 1))
        };
        let lerp = |p: i32, q: i32| {
            let v = i64::from(p) + div_round_i64((i64::from(q) - i64::from(p)) * num, den);
            i32::try_from(v).unwrap_or(p)
        };
        Some(Pt::new(lerp(a.x, b.x), lerp(a.y, b.y)))
    }
}

/// Owned point trajectories: per part, a list of trajectories, each one
/// position per frame (`None` where lost). What §2.2.2 hands over.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Trajectories {
    /// Indexed by [`Part::index`].
    pub parts: [Vec<Vec<Option<Pt>>>; 10],
}

impl PartPoints for Trajectories {
    fn count(&self, part: Part) -> usize {
        self.parts[part.index()].len()
    }

    fn point(&self, part: Part, k: usize, t: usize) -> Option<Pt> {
        *self.parts[part.index()].get(k)?.get(t)?
    }
}

/// How a part is drawn: its colour, its grey level on 4-grey panels, its
/// name in the legend.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PartStyle {
    /// sRGB colour at full brightness.
    pub rgb: [u8; 3],
    /// Fill level on a 4-grey panel (0 black … 3 white).
    pub grey: u8,
    /// The part's name without its side ("forearm"); [`part_label`] adds
    /// the side.
    pub label: &'static str,
}

/// The style of `part`.
pub const fn part_style(part: Part) -> PartStyle {
    let (rgb, grey, label) = match part {
        Part::Head => ([0x00, 0x96, 0x88], 0, "head"),
        Part::Torso => ([0xE6, 0x9F, 0x00], 0, "trunk"),
        Part::UpperArm1 => ([0xC6, 0x28, 0x28], 2, "upper arm"),
        Part::LowerArm1 => ([0xFF, 0x70, 0x43], 2, "forearm"),
        Part::UpperArm2 => ([0x15, 0x65, 0xC0], 1, "upper arm"),
        Part::LowerArm2 => ([0x29, 0xB6, 0xF6], 1, "forearm"),
        Part::UpperLeg1 => ([0x2E, 0x7D, 0x32], 2, "thigh"),
        Part::LowerLeg1 => ([0x8B, 0xC3, 0x4A], 2, "lower leg"),
        Part::UpperLeg2 => ([0x6A, 0x1B, 0x9A], 1, "thigh"),
        Part::LowerLeg2 => ([0xBA, 0x68, 0xC8], 1, "lower leg"),
    };
    PartStyle { rgb, grey, label }
}

/// The name of `part` as the viewer reads it: "left forearm" when the
/// sides are the patient's, "forearm A" when they are not known (index 1
/// is A, as in the physio numbers), "trunk" for an unpaired part.
pub fn part_label(part: Part, sides: Sides) -> String {
    let base = part_style(part).label;
    let paired = !matches!(part.part_type(), PartType::Head | PartType::Torso);
    match sides {
        _ if !paired => base.to_string(),
        Sides::Unknown => format!("{base} {}", sides.name(part.slot())),
        _ => format!("{} {base}", sides.name(part.slot())),
    }
}

/// One arrow of a card.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Arrow {
    /// The part it shows.
    pub part: Part,
    /// Centre line, tail to head, Q4 working pixels.
    pub points: Vec<Pt>,
    /// Speed of the fitted curve at each vertex, Q4 working pixels per second.
    pub speed: Vec<u32>,
    /// Brightness per vertex, proportional to the speed, the fastest vertex
    /// of the card at [`BRIGHT_MAX`].
    pub brightness: Vec<u8>,
    /// Length along the centre line, Q4 pixels.
    pub length: u32,
}

/// One motion particle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Particle {
    /// The limb it lies on.
    pub part: Part,
    /// Position, Q4 working pixels.
    pub at: Pt,
    /// 0 at the sub-action's start … 255 at its end.
    pub age: u8,
}

/// Which pose a ghost shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GhostRole {
    /// A frame in the middle of the sub-action.
    Middle,
    /// The sub-action's last frame.
    End,
}

/// A ghost pose.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ghost {
    /// Middle or end.
    pub role: GhostRole,
    /// The frame it stands for.
    pub frame: usize,
    /// The nearest kept thumbnail: its slot and its frame.
    pub thumb: Option<(usize, usize)>,
    /// The person's outline, a closed polyline in Q4 working pixels (empty
    /// without a foreground).
    pub outline: Vec<Pt>,
    /// The stick figure: the tracked parts of the frame.
    pub stick: FrameTrack,
}

/// The header lines.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Header {
    /// "Card 2 of 5", "Overview", ...
    pub title: String,
    /// Date and time of the recording, or "time unknown".
    pub time: String,
    /// "clip 12.4 s".
    pub clip: String,
    /// The sub-action's time range, "2.4 s – 4.8 s".
    pub range: String,
}

/// One movement card.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Card {
    /// The sub-actions (indices into the segments) it stands for.
    pub segments: Vec<usize>,
    /// Frames `[start, end)` it covers.
    pub frames: (usize, usize),
    /// Header text.
    pub header: Header,
    /// Working frame `(width, height)`.
    pub working: (usize, usize),
    /// The region worth showing, Q4 working pixels: `(x0, y0, x1, y1)`.
    pub view: (i32, i32, i32, i32),
    /// Torso length used for the thresholds, Q4 pixels (0 when unknown).
    pub torso_len: u32,
    /// Arrows, largest first.
    pub arrows: Vec<Arrow>,
    /// Particles.
    pub particles: Vec<Particle>,
    /// Ghosts, middle first.
    pub ghosts: Vec<Ghost>,
    /// The parts in the legend (those with an arrow), in part order.
    pub legend: Vec<Part>,
    /// How the paired parts' index 1/2 map to the patient's sides, for
    /// their names ([`part_label`]).
    pub sides: Sides,
    /// Plain-language notes for the viewer.
    pub notes: Vec<String>,
}

/// The overview card: the segmentation curve with its boundaries and one
/// thumbnail per sub-action.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Overview {
    /// Header text (`range` is the whole clip).
    pub header: Header,
    /// Frames in the clip.
    pub frames: usize,
    /// One value per frame (Q12 radians), may be empty.
    pub curve: Vec<u32>,
    /// First frame of each sub-action after the first.
    pub boundaries: Vec<usize>,
    /// Per sub-action: its frames, its label ("1 · 0.0–2.4 s"), and the
    /// nearest thumbnail to its middle (slot, frame).
    pub strip: Vec<StripItem>,
    /// Notes.
    pub notes: Vec<String>,
}

/// One sub-action in the overview's strip.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StripItem {
    /// `[start, end)`.
    pub frames: (usize, usize),
    /// "2: 2.4–4.8 s".
    pub label: String,
    /// Nearest thumbnail to the middle frame: slot and frame.
    pub thumb: Option<(usize, usize)>,
}

/// What a status screen says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StatusKind {
    /// Waiting for the record button.
    Ready,
    /// Recording; tenths of a second so far and the limit in seconds.
    Recording {
        /// Elapsed tenths of a second.
        elapsed_ds: u32,
        /// Longest recording, seconds.
        limit_s: u32,
    },
    /// Making the cards; which step and how far, in percent.
    Processing {
        /// The step in words.
        step: String,
        /// 0..=100.
        percent: u8,
    },
    /// Something went wrong; the message for the staff.
    Error(String),
}

/// A status screen: a big title and a few lines.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StatusScreen {
    /// What it is.
    pub kind: StatusKind,
    /// The big word.
    pub title: String,
    /// Lines under it.
    pub lines: Vec<String>,
    /// Progress bar 0..=100, when there is one.
    pub progress: Option<u8>,
}

impl StatusScreen {
    /// The screen for `kind`.
    pub fn new(kind: StatusKind) -> Self {
        let (title, lines, progress) = match &kind {
            StatusKind::Ready => (
                "Ready".to_string(),
                vec![
                    "Show your card, or press to record without one.".to_string(),
                    "Press again to stop.".to_string(),
                ],
                None,
            ),
            StatusKind::Recording {
                elapsed_ds,
                limit_s,
            } => (
                "Recording".to_string(),
                vec![
                    format!("{} s", seconds_text(u64::from(*elapsed_ds))),
                    format!("Press the button to stop (at most {limit_s} s)."),
                ],
                Some(
                    u8::try_from(u64::from(*elapsed_ds) * 10 / u64::from((*limit_s).max(1)))
                        .unwrap_or(100)
                        .min(100),
                ),
            ),
            StatusKind::Processing { step, percent } => (
                "Making the cards".to_string(),
                vec![step.clone(), format!("{}%", (*percent).min(100))],
                Some((*percent).min(100)),
            ),
            StatusKind::Error(msg) => (
                "Something went wrong".to_string(),
                vec![msg.clone(), "Press the button to try again.".to_string()],
                None,
            ),
        };
        Self {
            kind,
            title,
            lines,
            progress,
        }
    }
}

/// What the depiction reads of a recorded clip.
#[derive(Clone, Copy)]
pub struct DepictInput<'a> {
    /// Frames in the clip.
    pub frames: usize,
    /// Working `(width, height)`.
    pub working: (usize, usize),
    /// Frames per 1000 s.
    pub fps_milli: u64,
    /// Sub-actions covering the clip (§2.1).
    pub segments: &'a [Segment],
    /// Associated parts, one track per frame (§2.2.1); shorter than
    /// `frames` means the rest is unknown.
    pub tracks: &'a [FrameTrack],
    /// Point trajectories (§2.2.2); `None` samples the segments.
    pub points: Option<&'a dyn PartPoints>,
    /// Foreground, for the ghost outlines.
    pub motion: Option<&'a dyn ClipMotion>,
    /// Kept thumbnails, for the raster ghosts and the overview strip.
    pub thumbs: Option<&'a ThumbRing>,
    /// Date and time of the recording as text, when known.
    pub time: Option<&'a str>,
    /// The segmentation curve, one value per frame (Q12 radians).
    pub curve: Option<&'a [u32]>,
}

/// `t` tenths of a second as `"12.3"`.
fn seconds_text(ds: u64) -> String {
    format!("{}.{}", ds / 10, ds % 10)
}

impl DepictInput<'_> {
    /// Tenths of a second at frame `f`, rounded.
    fn ds(&self, f: usize) -> u64 {
        let f = u64::try_from(f).unwrap_or(u64::MAX / 10_000);
        (f.saturating_mul(10_000) + self.fps_milli / 2) / self.fps_milli.max(1)
    }

    fn header(&self, title: String, range: (usize, usize)) -> Header {
        let time = match self.time {
            Some(t) if !t.trim().is_empty() => t.trim().to_string(),
            _ => "time unknown".to_string(),
        };
        Header {
            title,
            time,
            clip: format!("clip {} s", seconds_text(self.ds(self.frames))),
            range: format!(
                "{} s \u{2013} {} s",
                seconds_text(self.ds(range.0)),
                seconds_text(self.ds(range.1))
            ),
        }
    }

    fn track(&self, t: usize, part: Part) -> Option<(Pt, Pt)> {
        self.tracks.get(t).and_then(|f| f[part.index()])
    }
}

/// One card per sub-action of `input`.
pub fn depict(input: &DepictInput<'_>, params: &DepictParams) -> Vec<Card> {
    let n = input.segments.len();
    input
        .segments
        .iter()
        .enumerate()
        .map(|(i, seg)| card(input, params, i, n, *seg, Sides::Unknown))
        .collect()
}

/// One card per movement of `physio` (a movement stands for all its
/// sub-actions, listed in [`Card::segments`]; the title says what moved and
/// "× N" repetitions). The arrows show one sub-action: the one under the
/// first quarter of the first repetition (its outward half), or the
/// longest member without repetitions; when that one has no arrow (nothing
/// tracked moved in it), the longest member that has one. Without movements (nothing tracked
/// moved), one card per sub-action as [`depict`].
pub fn depict_movements(
    input: &DepictInput<'_>,
    params: &DepictParams,
    physio: &super::physio::Physio,
) -> Vec<Card> {
    if physio.movements.is_empty() {
        return depict(input, params);
    }
    let n = physio.movements.len();
    physio
        .movements
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let seg_of = |k: usize| input.segments.get(k).copied();
            let shown = m
                .repetitions
                .first()
                .and_then(|r| {
                    let at = r.start + (r.end - r.start) / 4;
                    m.segments
                        .iter()
                        .copied()
                        .find(|&k| seg_of(k).is_some_and(|s| s.start <= at && at < s.end))
                })
                .or_else(|| {
                    m.segments
                        .iter()
                        .copied()
                        .max_by_key(|&k| seg_of(k).map_or(0, |s| s.end - s.start))
                })
                .unwrap_or(0);
            let seg = seg_of(shown).unwrap_or(Segment {
                start: m.frames.start,
                end: m.frames.end,
            });
            let (seg, mut c) = {
                let first = card(input, params, shown, n, seg, physio.sides);
                if first.arrows.is_empty() {
                    // Nothing tracked moved there: the longest member that
                    // has arrows shows the movement instead.
                    let mut others: Vec<usize> =
                        m.segments.iter().copied().filter(|&k| k != shown).collect();
                    others.sort_by_key(|&k| {
                        core::cmp::Reverse(seg_of(k).map_or(0, |s| s.end - s.start))
                    });
                    others
                        .into_iter()
                        .filter_map(|k| seg_of(k).map(|s| (s, card(input, params, k, n, s, physio.sides))))
                        .find(|(_, c)| !c.arrows.is_empty())
                        .unwrap_or((seg, first))
                } else {
                    (seg, first)
                }
            };
            c.segments = m.segments.clone();
            let mut name = m.joint.movement().to_string();
            if let Some(first) = name.get_mut(0..1) {
                first.make_ascii_uppercase();
            }
            // One repetition is a full cycle; a movement seen only going
            // out (or back) has none, and "× 0" would read as nothing seen.
            let title = match m.repetitions.len() {
                0 => format!("{name} (no full repetition)"),
                r => format!("{name} \u{d7} {r}"),
            };
            c.header = input.header(
                title,
                (m.frames.start, m.frames.end),
            );
            c.notes.insert(
                0,
                format!(
                    "Movement {} of {n}. The arrows show {}\u{2013}{} s, one of its {} sub-actions.",
                    i + 1,
                    seconds_text(input.ds(seg.start)),
                    seconds_text(input.ds(seg.end)),
                    m.segments.len()
                ),
            );
            c
        })
        .collect()
}

/// Median torso length (Q4) over frames `[s, e)`, else over the clip, else 0.
fn torso_length(input: &DepictInput<'_>, s: usize, e: usize) -> u32 {
    let collect = |s: usize, e: usize| -> Vec<u32> {
        let mut v: Vec<u32> = (s..e)
            .filter_map(|t| input.track(t, Part::Torso))
            .map(|(a, b)| {
                u32::try_from(isqrt_u64(u64::try_from(a.dist2(b)).unwrap_or(0))).unwrap_or(0)
            })
            .collect();
        v.sort_unstable();
        v
    };
    let mut v = collect(s, e);
    if v.is_empty() {
        v = collect(0, input.frames);
    }
    v.get(v.len() / 2).copied().unwrap_or(0)
}

/// The mean of `part`'s points in frame `t`.
fn mean_point(points: &dyn PartPoints, part: Part, t: usize) -> Option<Pt> {
    let (mut sx, mut sy, mut c) = (0i64, 0i64, 0i64);
    for k in 0..points.count(part) {
        if let Some(p) = points.point(part, k, t) {
            sx += i64::from(p.x);
            sy += i64::from(p.y);
            c += 1;
        }
    }
    (c > 0).then(|| {
        Pt::new(
            i32::try_from(div_round_i64(sx, c)).unwrap_or(0),
            i32::try_from(div_round_i64(sy, c)).unwrap_or(0),
        )
    })
}

fn dist(a: Pt, b: Pt) -> u32 {
    u32::try_from(isqrt_u64(u64::try_from(a.dist2(b)).unwrap_or(u64::MAX))).unwrap_or(u32::MAX)
}

/// A quadratic `x(s) = (c0 + c1 s + c2 s²) / det` per coordinate, `s` in bins.
#[derive(Debug, Clone, Copy)]
struct Quad {
    c: [[i128; 3]; 2],
    det: i128,
}

impl Quad {
    /// Least-squares fit of `(s, x, y)` samples, of order `min(2, n - 1)`.
    fn fit(samples: &[(i64, Pt)]) -> Option<Quad> {
        let n = samples.len();
        if n == 0 {
            return None;
        }
        let order = (n - 1).min(2);
        let mut sp = [0i128; 5];
        let mut r = [[0i128; 3]; 2];
        for &(s, p) in samples {
            let s = i128::from(s);
            let mut pw = 1i128;
            for (k, slot) in sp.iter_mut().enumerate() {
                *slot += pw;
                if k < 3 {
                    r[0][k] += pw * i128::from(p.x);
                    r[1][k] += pw * i128::from(p.y);
                }
                pw *= s;
            }
        }
        let m = order + 1;
        let mat = |i: usize, j: usize| sp[i + j];
        // Cramer's rule on the m×m normal equations.
        let det_of = |col: Option<(usize, &[i128; 3])>| -> i128 {
            let at = |i: usize, j: usize| match col {
                Some((c, rhs)) if c == j => rhs[i],
                _ => mat(i, j),
            };
            match m {
                1 => at(0, 0),
                2 => at(0, 0) * at(1, 1) - at(0, 1) * at(1, 0),
                _ => {
                    at(0, 0) * (at(1, 1) * at(2, 2) - at(1, 2) * at(2, 1))
                        - at(0, 1) * (at(1, 0) * at(2, 2) - at(1, 2) * at(2, 0))
                        + at(0, 2) * (at(1, 0) * at(2, 1) - at(1, 1) * at(2, 0))
                }
            }
        };
        let det = det_of(None);
        if det == 0 {
            return None;
        }
        let mut c = [[0i128; 3]; 2];
        for (axis, rhs) in r.iter().enumerate() {
            for (j, cj) in c[axis].iter_mut().enumerate().take(m) {
                *cj = det_of(Some((j, rhs)));
            }
        }
        let (c, det) = if det < 0 {
            (c.map(|a| a.map(|v| -v)), -det)
        } else {
            (c, det)
        };
        Some(Quad { c, det })
    }

    /// The point at `s = num / den` bins.
    fn at(&self, num: i128, den: i128) -> Pt {
        let v = |c: &[i128; 3]| {
            let top = c[0] * den * den + c[1] * num * den + c[2] * num * num;
            let bot = self.det * den * den;
            i32::try_from(div_round_i128(top, bot)).unwrap_or(0)
        };
        Pt::new(v(&self.c[0]), v(&self.c[1]))
    }

    /// The derivative at `s = num / den`, in Q4 per bin, times `scale_num /
    /// scale_den` (to convert bins into seconds).
    fn speed(&self, num: i128, den: i128, scale_num: i128, scale_den: i128) -> u32 {
        let d = |c: &[i128; 3]| {
            let top = (c[1] * den + 2 * c[2] * num) * scale_num;
            let bot = self.det * den * scale_den;
            i64::try_from(div_round_i128(top, bot)).unwrap_or(0)
        };
        let (dx, dy) = (d(&self.c[0]), d(&self.c[1]));
        let m2 = dx.saturating_mul(dx).saturating_add(dy.saturating_mul(dy));
        u32::try_from(isqrt_u64(u64::try_from(m2).unwrap_or(0))).unwrap_or(u32::MAX)
    }
}

fn div_round_i128(num: i128, den: i128) -> i128 {
    if den == 0 {
        return 0;
    }
    let (num, den) = if den < 0 { (-num, -den) } else { (num, den) };
    if num >= 0 {
        (num + den / 2) / den
    } else {
        -((-num + den / 2) / den)
    }
}

/// The mean trajectory of `part` over `[s, e)` reduced to bin means:
/// `(bin index, mean)` for every bin with a frame, plus the bins' count.
fn binned_mean(
    points: &dyn PartPoints,
    part: Part,
    s: usize,
    e: usize,
    seen: &mut usize,
) -> (Vec<(i64, Pt)>, usize) {
    let n = e - s;
    let bins = n.clamp(1, FIT_BINS);
    let mut out = Vec::with_capacity(bins);
    for b in 0..bins {
        let (f0, f1) = (s + b * n / bins, s + (b + 1) * n / bins);
        let (mut sx, mut sy, mut c) = (0i64, 0i64, 0i64);
        for t in f0..f1 {
            if let Some(p) = mean_point(points, part, t) {
                sx += i64::from(p.x);
                sy += i64::from(p.y);
                c += 1;
            }
        }
        *seen += usize::try_from(c).unwrap_or(0);
        if c > 0 {
            let p = Pt::new(
                i32::try_from(div_round_i64(sx, c)).unwrap_or(0),
                i32::try_from(div_round_i64(sy, c)).unwrap_or(0),
            );
            out.push((i64::try_from(b).unwrap_or(0), p));
        }
    }
    (out, bins)
}

/// Whether `p` lies within `margin` (Q4) of the working frame's border.
fn near_border(p: Pt, working: (usize, usize), margin: i32) -> bool {
    let w = i32::try_from(working.0).unwrap_or(i32::MAX / COORD_ONE) * COORD_ONE;
    let h = i32::try_from(working.1).unwrap_or(i32::MAX / COORD_ONE) * COORD_ONE;
    p.x < margin || p.y < margin || p.x > w - margin || p.y > h - margin
}

/// A small deterministic hash for particle jitter.
fn hash(a: usize, b: usize, c: usize) -> u32 {
    let mut h = (a as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (b as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (c as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    // splitmix64 finaliser; wrapping is the point of a hash.
    h ^= h >> 30;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 27;
    u32::try_from(h >> 32).unwrap_or(0)
}

/// Whether `p` (Q4) lies inside a `working` frame.
fn inside(p: Pt, working: (usize, usize)) -> bool {
    clamp_to(p, working) == p
}

/// `p` (Q4) moved to the nearest point of a `working` frame.
fn clamp_to(p: Pt, working: (usize, usize)) -> Pt {
    let w = i32::try_from(working.0).unwrap_or(i32::MAX / COORD_ONE) * COORD_ONE;
    let h = i32::try_from(working.1).unwrap_or(i32::MAX / COORD_ONE) * COORD_ONE;
    Pt::new(p.x.clamp(0, w.max(1) - 1), p.y.clamp(0, h.max(1) - 1))
}

/// How far (Q4 px) the mean of `part`'s points at frame `s` gets from
/// where it started when each point is carried by the clip's optical flow
/// alone through frames `s..e`; `None` without points at `s`.
fn flow_excursion(
    motion: &dyn ClipMotion,
    points: &dyn PartPoints,
    part: Part,
    s: usize,
    e: usize,
) -> Option<u32> {
    let mut pts: Vec<Pt> = (0..points.count(part))
        .filter_map(|k| points.point(part, k, s))
        .collect();
    let n = i64::try_from(pts.len()).ok().filter(|&n| n > 0)?;
    let mut far = 0u32;
    // Sum of the displacements from the start, Q4.
    let (mut dx, mut dy) = (0i64, 0i64);
    for t in s..e.saturating_sub(1) {
        for p in &mut pts {
            let d = motion.flow(t, *p);
            *p = Pt::new(p.x.saturating_add(d.x), p.y.saturating_add(d.y));
            dx += i64::from(d.x);
            dy += i64::from(d.y);
        }
        let (mx, my) = (dx / n, dy / n);
        let r = isqrt_u64(u64::try_from(mx * mx + my * my).unwrap_or(u64::MAX));
        far = far.max(u32::try_from(r).unwrap_or(u32::MAX));
    }
    Some(far)
}

fn names(parts: &[Part], sides: Sides) -> String {
    let v: Vec<String> = parts.iter().map(|p| part_label(*p, sides)).collect();
    v.join(", ")
}

fn card(
    input: &DepictInput<'_>,
    params: &DepictParams,
    index: usize,
    count: usize,
    seg: Segment,
    sides: Sides,
) -> Card {
    let (s, e) = (seg.start.min(input.frames), seg.end.min(input.frames));
    let e = e.max(s);
    let header = input.header(format!("Card {} of {}", index + 1, count), (s, e));
    let samples = SegmentSamples {
        tracks: input.tracks,
        n: params.samples_per_part,
        from_permille: params.samples_from_permille,
    };
    let points: &dyn PartPoints = match input.points {
        Some(p) => p,
        None => &samples,
    };
    let torso = torso_length(input, s, e);
    let n = e - s;
    let mut notes = Vec::new();
    let mut arrows = Vec::new();
    let mut particles = Vec::new();
    let mut left = Vec::new();
    let mut unseen = Vec::new();
    let mut any_tracked = false;
    let border = i32::try_from(input.working.0.min(input.working.1) / 25)
        .unwrap_or(0)
        .max(1)
        * COORD_ONE;

    if input.frames <= 1 {
        notes.push("The clip is a single frame: there is no movement to show.".to_string());
    } else if n <= 1 {
        notes.push("This part of the clip is too short to show a movement.".to_string());
    }
    for part in Part::ALL {
        let mut seen = 0;
        let (bins, nbins) = if n >= 1 {
            binned_mean(points, part, s, e, &mut seen)
        } else {
            (Vec::new(), 1)
        };
        if seen > 0 {
            any_tracked = true;
        }
        // Missing frames: did the part leave the picture (last seen near
        // the border) or was it just not found?
        if n > 1 && seen < n && seen * 10 < n * 9 {
            let mut went_out = false;
            let mut prev: Option<(Pt, Pt)> = None;
            for t in s..e {
                let cur = input.track(t, part);
                if let (None, Some((a, b))) = (cur, prev) {
                    went_out |= near_border(a, input.working, border)
                        || near_border(b, input.working, border);
                }
                if let (Some((a, b)), None) = (cur, prev) {
                    if t > s {
                        went_out |= near_border(a, input.working, border)
                            || near_border(b, input.working, border);
                    }
                }
                prev = cur;
            }
            if seen > 0 || went_out {
                if went_out {
                    left.push(part);
                } else {
                    unseen.push(part);
                }
            }
        }
        if n <= 1 || seen * 2 < n || bins.is_empty() || torso == 0 {
            continue;
        }
        let Some(q) = Quad::fit(&bins) else { continue };
        let (b0, b1) = (i128::from(bins[0].0), i128::from(bins[bins.len() - 1].0));
        let den = i128::try_from(ARROW_VERTICES - 1).unwrap_or(1);
        // Seconds per bin: (n / nbins) frames per bin at fps_milli / 1000.
        let scale_num = i128::try_from(nbins).unwrap_or(1) * i128::from(input.fps_milli);
        let scale_den = i128::try_from(n).unwrap_or(1) * 1000;
        let mut pts = Vec::with_capacity(ARROW_VERTICES);
        let mut speed = Vec::with_capacity(ARROW_VERTICES);
        for k in 0..ARROW_VERTICES {
            let num = b0 * den + (b1 - b0) * i128::try_from(k).unwrap_or(0);
            // The fitted curve may overshoot the picture where the part
            // left it; the arrow stops at the border.
            pts.push(clamp_to(q.at(num, den), input.working));
            speed.push(q.speed(num, den, scale_num, scale_den));
        }
        let length: u32 = pts.windows(2).map(|w| dist(w[0], w[1])).sum();
        let mut path = 0u32;
        let mut last: Option<Pt> = None;
        for &(_, p) in &bins {
            if let Some(l) = last {
                path = path.saturating_add(dist(l, p));
            }
            last = Some(p);
        }
        let thr = |permille: u32| u64::from(torso) * u64::from(permille) / 1000;
        let arrow_thr = if part == Part::Head {
            thr(params.min_arrow_permille) * 3 / 2
        } else {
            thr(params.min_arrow_permille)
        };
        let confirmed = || match input.motion {
            Some(m) if m.has_flow() => flow_excursion(m, points, part, s, e)
                .is_none_or(|x| u64::from(x) >= thr(params.flow_confirm_permille)),
            _ => true,
        };
        if u64::from(length) >= arrow_thr && confirmed() {
            arrows.push(Arrow {
                part,
                points: pts,
                brightness: vec![0; speed.len()],
                speed,
                length,
            });
        }
        let limb = !matches!(part.part_type(), PartType::Head | PartType::Torso);
        if limb && u64::from(path) >= thr(params.particle_min_permille) {
            let steps = params.particle_steps.max(1).min(n);
            for st in 0..steps {
                let t = s + st * (n - 1) / steps.max(2).saturating_sub(1).max(1);
                let t = t.min(e - 1);
                let age = u8::try_from((t - s) * 255 / (n - 1).max(1)).unwrap_or(255);
                for k in 0..points.count(part) {
                    if let Some(p) = points.point(part, k, t) {
                        let h = hash(part.index(), k, t);
                        let jx = i32::try_from(h % 33).unwrap_or(16) - 16;
                        let jy = i32::try_from((h >> 8) % 33).unwrap_or(16) - 16;
                        let at = Pt::new(p.x + jx, p.y + jy);
                        if inside(at, input.working) {
                            particles.push(Particle { part, at, age });
                        }
                    }
                }
            }
        }
    }
    // Brightness proportional to speed, the card's fastest vertex brightest.
    let vmax = arrows
        .iter()
        .flat_map(|a| a.speed.iter().copied())
        .max()
        .unwrap_or(0)
        .max(1);
    for a in &mut arrows {
        for (b, &v) in a.brightness.iter_mut().zip(&a.speed) {
            *b = u8::try_from(u64::from(v) * u64::from(BRIGHT_MAX) / u64::from(vmax))
                .unwrap_or(BRIGHT_MAX);
        }
    }
    arrows.sort_by(|a, b| b.length.cmp(&a.length).then(a.part.cmp(&b.part)));
    let mut legend: Vec<Part> = arrows.iter().map(|a| a.part).collect();
    legend.sort();

    if !any_tracked && n >= 1 {
        notes.push("No body parts were tracked in this part of the clip.".to_string());
    } else if any_tracked && arrows.is_empty() && n > 1 {
        notes.push("Hardly any movement here: no part moved far enough for an arrow.".to_string());
    }
    if !left.is_empty() {
        notes.push(format!(
            "Left the picture for a while: {}.",
            names(&left, sides)
        ));
    }
    if !unseen.is_empty() {
        notes.push(format!(
            "Not seen for part of the time: {}.",
            names(&unseen, sides)
        ));
    }
    if params.second_person {
        notes.push(SECOND_PERSON_NOTE.to_string());
    }

    let mut ghosts = Vec::new();
    if n >= 1 {
        let mid = s + n / 2;
        let end = e - 1;
        if mid != end {
            ghosts.push(ghost(input, params, GhostRole::Middle, mid));
        }
        ghosts.push(ghost(input, params, GhostRole::End, end));
    }
    let view = view_rect(input, s, e, &arrows, &ghosts);
    Card {
        segments: vec![index],
        frames: (s, e),
        header,
        working: input.working,
        view,
        torso_len: torso,
        arrows,
        particles,
        ghosts,
        legend,
        sides,
        notes,
    }
}

/// The bounding box of everything worth showing, with a margin, clipped to
/// the frame; the whole frame when there is nothing.
fn view_rect(
    input: &DepictInput<'_>,
    s: usize,
    e: usize,
    arrows: &[Arrow],
    ghosts: &[Ghost],
) -> (i32, i32, i32, i32) {
    let w = i32::try_from(input.working.0).unwrap_or(1) * COORD_ONE;
    let h = i32::try_from(input.working.1).unwrap_or(1) * COORD_ONE;
    let (mut x0, mut y0, mut x1, mut y1) = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
    let mut add = |p: Pt| {
        x0 = x0.min(p.x);
        y0 = y0.min(p.y);
        x1 = x1.max(p.x);
        y1 = y1.max(p.y);
    };
    for t in s..e {
        if let Some(f) = input.tracks.get(t) {
            for (a, b) in f.iter().flatten() {
                add(*a);
                add(*b);
            }
        }
    }
    for a in arrows {
        a.points.iter().for_each(|p| add(*p));
    }
    for g in ghosts {
        g.outline.iter().for_each(|p| add(*p));
    }
    if x0 > x1 {
        return (0, 0, w, h);
    }
    let m = ((x1 - x0).max(y1 - y0) / 8).max(8 * COORD_ONE);
    (
        (x0 - m).max(0),
        (y0 - m).max(0),
        (x1 + m).min(w),
        (y1 + m).min(h),
    )
}

fn ghost(input: &DepictInput<'_>, params: &DepictParams, role: GhostRole, frame: usize) -> Ghost {
    let thumb = input
        .thumbs
        .and_then(|r| r.nearest(frame))
        .map(|t| (t.slot, t.frame));
    let outline = input
        .motion
        .map(|m| {
            contour(
                m,
                frame,
                params.contour_step.max(1),
                params.contour_max_points,
            )
        })
        .unwrap_or_default();
    Ghost {
        role,
        frame,
        thumb,
        outline,
        stick: input.tracks.get(frame).copied().unwrap_or([None; 10]),
    }
}

/// 8-neighbour offsets, clockwise in image coordinates (y down) from east.
const DIRS: [(i32, i32); 8] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
];

/// The outer contour of the largest 8-connected foreground blob of frame
/// `t`, on a grid of `step` pixels, simplified to at most `max_points`
/// vertices (Q4 working pixels, closed: the last vertex joins the first).
pub fn contour(motion: &dyn ClipMotion, t: usize, step: usize, max_points: usize) -> Vec<Pt> {
    let (w, h) = motion.size();
    let (gw, gh) = (w / step, h / step);
    if gw == 0 || gh == 0 || t >= motion.frames() {
        return Vec::new();
    }
    let mut grid = vec![0u32; gw * gh];
    for gy in 0..gh {
        for gx in 0..gw {
            if motion.is_foreground(t, gx * step + step / 2, gy * step + step / 2) {
                grid[gy * gw + gx] = u32::MAX;
            }
        }
    }
    // Label 8-connected components; keep the largest.
    let mut queue = Vec::new();
    let (mut best_label, mut best_size, mut best_start) = (0u32, 0usize, 0usize);
    let mut label = 0u32;
    for i in 0..grid.len() {
        if grid[i] != u32::MAX {
            continue;
        }
        label += 1;
        grid[i] = label;
        queue.clear();
        queue.push(i);
        let mut head = 0;
        while head < queue.len() {
            let j = queue[head];
            head += 1;
            let (x, y) = (j % gw, j / gw);
            for (dx, dy) in DIRS {
                let (nx, ny) = (x as i64 + i64::from(dx), y as i64 + i64::from(dy));
                if nx < 0 || ny < 0 || nx >= gw as i64 || ny >= gh as i64 {
                    continue;
                }
                let k = usize::try_from(ny).unwrap_or(0) * gw + usize::try_from(nx).unwrap_or(0);
                if grid[k] == u32::MAX {
                    grid[k] = label;
                    queue.push(k);
                }
            }
        }
        if queue.len() > best_size {
            (best_label, best_size, best_start) = (label, queue.len(), i);
        }
    }
    if best_size < 4 {
        return Vec::new();
    }
    let inside = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && x < gw as i64
            && y < gh as i64
            && grid[usize::try_from(y).unwrap_or(0) * gw + usize::try_from(x).unwrap_or(0)]
                == best_label
    };
    // Moore-neighbour tracing from the first pixel in raster order, whose
    // west neighbour is outside.
    let start = ((best_start % gw) as i64, (best_start / gw) as i64);
    let mut cur = start;
    let mut back = 4usize; // direction from cur to its backtrack pixel (west)
    let mut path: Vec<(i64, i64)> = vec![start];
    let mut first_move: Option<usize> = None;
    for _ in 0..(4 * gw * gh + 8) {
        let mut moved = None;
        for k in 1..=8 {
            let d = (back + k) % 8;
            let (dx, dy) = DIRS[d];
            let q = (cur.0 + i64::from(dx), cur.1 + i64::from(dy));
            if inside(q.0, q.1) {
                moved = Some((d, q, (back + k - 1) % 8));
                break;
            }
        }
        let Some((d, q, prev_d)) = moved else { break };
        if cur == start {
            match first_move {
                None => first_move = Some(d),
                Some(f) if f == d => break,
                _ => {}
            }
        }
        // The backtrack of q is the last background pixel examined, the
        // neighbour of cur in direction prev_d; express it from q.
        let (px, py) = (
            cur.0 + i64::from(DIRS[prev_d].0) - q.0,
            cur.1 + i64::from(DIRS[prev_d].1) - q.1,
        );
        back = DIRS
            .iter()
            .position(|&(x, y)| i64::from(x) == px && i64::from(y) == py)
            .unwrap_or((d + 4) % 8);
        cur = q;
        path.push(cur);
    }
    if path.len() > 1 && path.last() == path.first() {
        path.pop();
    }
    let step_q4 = i64::try_from(step).unwrap_or(1) * i64::from(COORD_ONE);
    let half = step_q4 / 2;
    let pts: Vec<Pt> = path
        .iter()
        .map(|&(x, y)| {
            Pt::new(
                i32::try_from(x * step_q4 + half).unwrap_or(0),
                i32::try_from(y * step_q4 + half).unwrap_or(0),
            )
        })
        .collect();
    let mut tol = i64::from(COORD_ONE) * i64::try_from(step).unwrap_or(1);
    let mut out = simplify_closed(&pts, tol);
    while out.len() > max_points.max(3) {
        tol *= 2;
        out = simplify_closed(&pts, tol);
    }
    out
}

/// Douglas–Peucker on a closed polyline, split at its first vertex and the
/// vertex farthest from it.
fn simplify_closed(pts: &[Pt], tol: i64) -> Vec<Pt> {
    if pts.len() < 4 {
        return pts.to_vec();
    }
    let far = (1..pts.len())
        .max_by_key(|&i| pts[0].dist2(pts[i]))
        .unwrap_or(pts.len() / 2);
    let mut keep = vec![false; pts.len()];
    keep[0] = true;
    keep[far] = true;
    let mut stack = vec![(0usize, far), (far, pts.len())];
    while let Some((a, b)) = stack.pop() {
        let pa = pts[a];
        let pb = pts[b % pts.len()];
        let (dx, dy) = (i64::from(pb.x - pa.x), i64::from(pb.y - pa.y));
        let len2 = dx * dx + dy * dy;
        let mut best = (0i64, 0usize);
        for (i, p) in pts.iter().enumerate().take(b).skip(a + 1) {
            let (px, py) = (i64::from(p.x - pa.x), i64::from(p.y - pa.y));
            // Squared distance to the chord, scaled by len2.
            let d = if len2 == 0 {
                (px * px + py * py).saturating_mul(1)
            } else {
                let cross = dx * py - dy * px;
                cross.saturating_mul(cross) / len2
            };
            if d > best.0 {
                best = (d, i);
            }
        }
        if best.1 != 0 && best.0 > tol * tol {
            keep[best.1] = true;
            stack.push((a, best.1));
            stack.push((best.1, b));
        }
    }
    pts.iter()
        .zip(&keep)
        .filter_map(|(p, &k)| k.then_some(*p))
        .collect()
}

/// The overview card of `input`.
pub fn overview(input: &DepictInput<'_>) -> Overview {
    let header = input.header("Overview".to_string(), (0, input.frames));
    let strip = input
        .segments
        .iter()
        .enumerate()
        .map(|(i, seg)| {
            let mid = seg.start + (seg.end.saturating_sub(seg.start)) / 2;
            StripItem {
                frames: (seg.start, seg.end),
                label: format!(
                    "{}: {}\u{2013}{} s",
                    i + 1,
                    seconds_text(input.ds(seg.start)),
                    seconds_text(input.ds(seg.end))
                ),
                thumb: input
                    .thumbs
                    .and_then(|r| r.nearest(mid))
                    .map(|t| (t.slot, t.frame)),
            }
        })
        .collect();
    let mut notes = Vec::new();
    if input.frames <= 1 {
        notes.push("The clip is a single frame: there is no movement to show.".to_string());
    }
    let curve = input.curve.map(<[u32]>::to_vec).unwrap_or_default();
    if curve.is_empty() && input.frames > 1 {
        notes.push("No segmentation curve for this clip.".to_string());
    }
    Overview {
        header,
        frames: input.frames,
        curve,
        boundaries: input.segments.iter().skip(1).map(|s| s.start).collect(),
        strip,
        notes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input<'a>(segments: &'a [Segment], tracks: &'a [FrameTrack]) -> DepictInput<'a> {
        DepictInput {
            frames: tracks.len(),
            working: (320, 240),
            fps_milli: 25_000,
            segments,
            tracks,
            points: None,
            motion: None,
            thumbs: None,
            time: None,
            curve: None,
        }
    }

    /// A figure whose arm 1 swings its forearm from pointing down to
    /// pointing sideways over `n` frames; everything else is still.
    fn swing(n: usize) -> Vec<FrameTrack> {
        (0..n)
            .map(|t| {
                let mut f: FrameTrack = [None; 10];
                f[Part::Torso.index()] = Some((Pt::px(160, 80), Pt::px(160, 160)));
                f[Part::Head.index()] = Some((Pt::px(160, 80), Pt::px(160, 50)));
                f[Part::UpperArm1.index()] = Some((Pt::px(140, 85), Pt::px(130, 120)));
                let k = i32::try_from(t).unwrap() * 40 / i32::try_from(n - 1).unwrap();
                f[Part::LowerArm1.index()] = Some((Pt::px(130, 120), Pt::px(130 - k, 160 - k)));
                f
            })
            .collect()
    }

    #[test]
    fn a_movement_without_a_full_cycle_says_so_instead_of_times_zero() {
        use crate::pipeline::physio::{Joint, Movement, Physio, Sides};
        let tracks = swing(50);
        let segs = [Segment { start: 0, end: 50 }];
        let movement = |reps| Movement {
            joint: Joint::Elbow,
            segments: vec![0],
            frames: segs[0],
            repetitions: reps,
            rom: [[None; 2]; 10],
            tempo_ms: 0,
            peak_speed: 0,
            features: [0; 10],
        };
        let physio = Physio {
            movements: vec![movement(Vec::new())],
            sides: Sides::Unknown,
        };
        let cards = depict_movements(&input(&segs, &tracks), &DepictParams::default(), &physio);
        assert_eq!(cards.len(), 1);
        let title = &cards[0].header.title;
        assert!(title.ends_with("(no full repetition)"), "{title}");
        assert!(!title.contains('\u{d7}'), "{title}");
    }

    #[test]
    fn a_movement_shows_a_sub_action_with_arrows_when_its_first_has_none() {
        use crate::pipeline::physio::{Joint, Movement, Physio, Repetition, Sides};
        // Frames 0..20 untracked, then the swing over 20..70.
        let mut tracks: Vec<FrameTrack> = vec![[None; 10]; 20];
        tracks.extend(swing(50));
        let segs = [
            Segment { start: 0, end: 20 },
            Segment { start: 20, end: 70 },
        ];
        let physio = Physio {
            movements: vec![Movement {
                joint: Joint::Elbow,
                segments: vec![0, 1],
                frames: Segment { start: 0, end: 70 },
                repetitions: vec![Repetition {
                    start: 0,
                    end: 70,
                    rom: [[None; 2]; 10],
                }],
                rom: [[None; 2]; 10],
                tempo_ms: 0,
                peak_speed: 0,
                features: [0; 10],
            }],
            sides: Sides::Unknown,
        };
        let cards = depict_movements(&input(&segs, &tracks), &DepictParams::default(), &physio);
        assert_eq!(cards.len(), 1);
        assert_eq!(cards[0].legend, vec![Part::LowerArm1]);
        assert!(
            cards[0].notes[0].contains("0.8\u{2013}2.8 s"),
            "{:?}",
            cards[0].notes
        );
    }

    #[test]
    fn paired_parts_are_named_by_the_patient_side_or_a_and_b() {
        assert_eq!(
            part_label(Part::LowerArm1, Sides::OneIsLeft),
            "left forearm"
        );
        assert_eq!(
            part_label(Part::LowerArm1, Sides::OneIsRight),
            "right forearm"
        );
        assert_eq!(part_label(Part::UpperLeg2, Sides::OneIsLeft), "right thigh");
        assert_eq!(part_label(Part::LowerLeg2, Sides::Unknown), "lower leg B");
        assert_eq!(part_label(Part::UpperArm1, Sides::Unknown), "upper arm A");
        assert_eq!(part_label(Part::Torso, Sides::OneIsLeft), "trunk");
        assert_eq!(part_label(Part::Head, Sides::Unknown), "head");
    }

    /// A clip whose image does not move: the flow is zero everywhere.
    struct Frozen(usize);

    impl ClipMotion for Frozen {
        fn frames(&self) -> usize {
            self.0
        }
        fn size(&self) -> (usize, usize) {
            (320, 240)
        }
        fn flow(&self, _: usize, _: Pt) -> Pt {
            Pt::new(0, 0)
        }
        fn g_plane(&self, _: usize, out: &mut [u16]) {
            out.fill(0);
        }
        fn is_foreground(&self, _: usize, _: usize, _: usize) -> bool {
            false
        }
    }

    #[test]
    fn an_arrow_the_flow_does_not_confirm_is_dropped() {
        let tracks = swing(50);
        let segs = [Segment { start: 0, end: 50 }];
        let frozen = Frozen(50);
        let mut inp = input(&segs, &tracks);
        inp.motion = Some(&frozen);
        let cards = depict(&inp, &DepictParams::default());
        assert!(cards[0].arrows.is_empty(), "{:?}", cards[0].legend);
        // The gate off: the tracked swing has its arrow again.
        let off = DepictParams {
            flow_confirm_permille: 0,
            ..DepictParams::default()
        };
        assert_eq!(depict(&inp, &off)[0].legend, vec![Part::LowerArm1]);
    }

    #[test]
    fn arrows_and_particles_stay_inside_the_picture() {
        // The forearm's end sweeps down past the bottom edge (y 240).
        let tracks: Vec<FrameTrack> = (0..50)
            .map(|t| {
                let mut f: FrameTrack = [None; 10];
                f[Part::Torso.index()] = Some((Pt::px(160, 80), Pt::px(160, 160)));
                let k = t * 3;
                f[Part::LowerArm1.index()] = Some((Pt::px(130, 150 + k), Pt::px(130, 190 + k)));
                f
            })
            .collect();
        let segs = [Segment { start: 0, end: 50 }];
        let c = &depict(&input(&segs, &tracks), &DepictParams::default())[0];
        assert_eq!(c.legend, vec![Part::LowerArm1]);
        let (w, h) = (320 * COORD_ONE, 240 * COORD_ONE);
        let ok = |p: &Pt| (0..w).contains(&p.x) && (0..h).contains(&p.y);
        assert!(
            c.arrows[0].points.iter().all(ok),
            "{:?}",
            c.arrows[0].points
        );
        assert!(c.particles.iter().all(|q| ok(&q.at)));
        assert!(!c.particles.is_empty());
    }

    #[test]
    fn only_the_moving_part_gets_an_arrow_pointing_its_way() {
        let tracks = swing(50);
        let segs = [Segment { start: 0, end: 50 }];
        let cards = depict(&input(&segs, &tracks), &DepictParams::default());
        assert_eq!(cards.len(), 1);
        let c = &cards[0];
        assert_eq!(c.legend, vec![Part::LowerArm1]);
        let a = &c.arrows[0];
        let (p, q) = (a.points[0], a.points[ARROW_VERTICES - 1]);
        // Mean of the forearm's distal half moves by 3/4 of the wrist's
        // (-40, -40) px.
        assert!(
            (q.x - p.x + 30 * COORD_ONE).abs() <= COORD_ONE,
            "{p:?} {q:?}"
        );
        assert!(
            (q.y - p.y + 30 * COORD_ONE).abs() <= COORD_ONE,
            "{p:?} {q:?}"
        );
        // Uniform motion: constant speed, 30·√2 px over 49 frames at 25 fps
        // = 21.6 px/s = 346 in Q4.
        for &v in &a.speed {
            assert!((i64::from(v) - 346).abs() <= 9, "{v}");
        }
        assert!(a.brightness.iter().all(|&b| b >= 230), "{:?}", a.brightness);
        assert_eq!(c.header.time, "time unknown");
        assert_eq!(c.header.clip, "clip 2.0 s");
        assert_eq!(c.header.title, "Card 1 of 1");
        assert!(c.notes.is_empty(), "{:?}", c.notes);
        assert!(!c.particles.is_empty());
        assert!(c.particles.iter().all(|p| p.part == Part::LowerArm1));
    }

    #[test]
    fn quadratic_fit_is_exact_on_a_parabola() {
        let samples: Vec<(i64, Pt)> = (0..20)
            .map(|s| {
                (
                    s,
                    Pt::new(i32::try_from(3 * s * s - 5 * s + 7).unwrap(), 11),
                )
            })
            .collect();
        let q = Quad::fit(&samples).unwrap();
        assert_eq!(q.at(10, 1), Pt::new(257, 11));
        // x(10.5) = 285.25.
        assert_eq!(q.at(21, 2), Pt::new(285, 11));
    }

    #[test]
    fn bad_input_gives_cards_that_say_so() {
        let empty: Vec<FrameTrack> = vec![[None; 10]; 30];
        let segs = [Segment { start: 0, end: 30 }];
        let c = &depict(&input(&segs, &empty), &DepictParams::default())[0];
        assert!(c.arrows.is_empty());
        assert!(c.notes[0].contains("No body parts"), "{:?}", c.notes);
        assert_eq!(c.view, (0, 0, 320 * 16, 240 * 16));

        let one = swing(2)[..1].to_vec();
        let segs = [Segment { start: 0, end: 1 }];
        let c = &depict(&input(&segs, &one), &DepictParams::default())[0];
        assert!(c.notes[0].contains("single frame"), "{:?}", c.notes);
        assert_eq!(c.ghosts.len(), 1);

        // The forearm leaves at the left border half-way.
        let mut out = swing(40);
        for (t, f) in out.iter_mut().enumerate() {
            let k = i32::try_from(t).unwrap() * 8;
            f[Part::LowerArm1.index()] =
                (t < 20).then(|| (Pt::px(130 - k, 120), Pt::px(5 + 120 - k, 120)));
        }
        out[19][Part::LowerArm1.index()] = Some((Pt::px(4, 120), Pt::px(2, 120)));
        let segs = [Segment { start: 0, end: 40 }];
        let c = &depict(&input(&segs, &out), &DepictParams::default())[0];
        assert!(
            c.notes
                .iter()
                .any(|n| n.contains("Left the picture") && n.contains("forearm")),
            "{:?}",
            c.notes
        );
    }

    struct Disc;
    impl ClipMotion for Disc {
        fn frames(&self) -> usize {
            1
        }
        fn size(&self) -> (usize, usize) {
            (40, 30)
        }
        fn flow(&self, _t: usize, _p: Pt) -> Pt {
            Pt::default()
        }
        fn g_plane(&self, _t: usize, _out: &mut [u16]) {}
        fn is_foreground(&self, _t: usize, x: usize, y: usize) -> bool {
            let (dx, dy) = (x as i64 - 20, y as i64 - 15);
            dx * dx + dy * dy <= 100 || (x < 3 && y < 3)
        }
    }

    #[test]
    #[allow(clippy::float_arithmetic)]
    fn contour_traces_the_largest_blob() {
        let c = contour(&Disc, 0, 1, 200);
        assert!(c.len() >= 8, "{}", c.len());
        for p in &c {
            let (dx, dy) = (f64::from(p.x) / 16.0 - 20.5, f64::from(p.y) / 16.0 - 15.5);
            let r = (dx * dx + dy * dy).sqrt();
            assert!((8.5..=11.5).contains(&r), "{p:?} r={r}");
        }
        let few = contour(&Disc, 0, 1, 6);
        assert!(few.len() <= 6 && few.len() >= 3);
        assert!(contour(&Disc, 5, 1, 10).is_empty());
    }

    #[test]
    fn status_screens_have_words() {
        let s = StatusScreen::new(StatusKind::Recording {
            elapsed_ds: 123,
            limit_s: 60,
        });
        assert_eq!(s.title, "Recording");
        assert_eq!(s.lines[0], "12.3 s");
        assert_eq!(s.progress, Some(20));
        let e = StatusScreen::new(StatusKind::Error("camera lost".into()));
        assert!(e.lines[0].contains("camera lost"));
    }
}
