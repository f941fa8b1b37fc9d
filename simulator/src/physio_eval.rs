//! Scoring the physio numbers ([`kinogram::pipeline::physio`]) through the
//! whole pipeline: a clip goes through the same [`Recorder`] and
//! [`summarize`] as `kinogram-sim run` (with the landmark detector), and its
//! repetitions and per-repetition angles are set next to the same figures
//! computed on the clip's truth joints.
//!
//! [`pipeline_tracks`] runs the clip and keeps only what the physio stage
//! reads (the associated tracks, the sub-actions and the frame rate), so
//! the slow part can be cached ([`ClipTracks::save`] / [`ClipTracks::load`])
//! while the counting is re-scored. [`score`] compares one run with its
//! truth. `cargo run --release -p kinogram-sim --example physio_numbers`
//! prints the tables of the module doc of `physio.rs`.

use std::path::Path;

use kinogram::config::BoardConfig;
use kinogram::pipeline::parts::{FrameTrack, Pt};
use kinogram::pipeline::physio::{analyse, clip_angles, Joint, Physio, PhysioParams, Sides};
use kinogram::pipeline::segment::SegmentParams;
use kinogram::recorder::Recorder;
use kinogram::summarize::{summarize, Segment};
use kinogram_hal::{FrameBuf, FrameSource};
use serde::{Deserialize, Serialize};

use crate::run::DetectorChoice;
use crate::truth::Truth;
use crate::SimError;

/// What the physio stage reads of one run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClipTracks {
    /// The pipeline's parts per frame (associated, end points refined as
    /// trajectories), Q4 working pixels `[x1, y1, x2, y2]`.
    pub tracks: Vec<[Option<[i32; 4]>; 10]>,
    /// Sub-actions `[start, end)`.
    pub segments: Vec<(usize, usize)>,
    /// Frame rate × 1000.
    pub fps_milli: u64,
    /// Input pixels per working pixel.
    pub scale: usize,
    /// The detector's raw candidates per frame and part type
    /// ([`kinogram::pipeline::parts::PartType::ALL`] order), best first,
    /// `[x1, y1, x2, y2, score]`: what the association chose from.
    #[serde(default)]
    pub raw: Vec<Vec<Vec<[i32; 5]>>>,
}

impl ClipTracks {
    /// The tracks as the pipeline's type.
    pub fn frame_tracks(&self) -> Vec<FrameTrack> {
        self.tracks
            .iter()
            .map(|f| f.map(|s| s.map(|[a, b, c, d]| (Pt::new(a, b), Pt::new(c, d)))))
            .collect()
    }

    /// The sub-actions as the pipeline's type.
    pub fn segment_list(&self) -> Vec<Segment> {
        self.segments
            .iter()
            .map(|&(start, end)| Segment { start, end })
            .collect()
    }

    /// Writes the tracks as JSON.
    pub fn save(&self, path: &Path) -> Result<(), SimError> {
        let text = serde_json::to_string(self)
            .map_err(|e| SimError::format(path.display(), e.to_string()))?;
        std::fs::write(path, text).map_err(|e| SimError::io(path.display(), &e))
    }

    /// Reads tracks written by [`Self::save`].
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read(path).map_err(|e| SimError::io(path.display(), &e))?;
        serde_json::from_slice(&text).map_err(|e| SimError::format(path.display(), e.to_string()))
    }
}

/// Runs `src` through the recorder and the whole-clip stages with
/// `detector` and keeps what the physio stage reads.
pub fn pipeline_tracks<S: FrameSource<Error = SimError> + ?Sized>(
    src: &mut S,
    board: &BoardConfig,
    detector: DetectorChoice,
) -> Result<ClipTracks, SimError> {
    let fmt = src.format();
    let det = detector.build(board, fmt);
    let mut rec = Recorder::with_stages(board, fmt, &SegmentParams::default(), det)
        .map_err(|e| SimError::format("recorder", e.to_string()))?;
    let mut frame = FrameBuf::new(fmt);
    while let Some(info) = src.read_frame(&mut frame)? {
        if rec.push(&frame, info).is_err() {
            break;
        }
    }
    let s = summarize(&rec);
    let parts = s.parts.unwrap_or_default();
    let as_json = |t: &[FrameTrack]| -> Vec<[Option<[i32; 4]>; 10]> {
        t.iter()
            .map(|f| f.map(|p| p.map(|(a, b)| [a.x, a.y, b.x, b.y])))
            .collect()
    };
    let raw = rec
        .store()
        .parts()
        .iter()
        .map(|f| {
            kinogram::pipeline::parts::PartType::ALL
                .iter()
                .map(|&t| {
                    f.of(t)
                        .iter()
                        .map(|c| {
                            [
                                c.proximal.x,
                                c.proximal.y,
                                c.distal.x,
                                c.distal.y,
                                i32::from(c.score),
                            ]
                        })
                        .collect()
                })
                .collect()
        })
        .collect();
    Ok(ClipTracks {
        tracks: as_json(&parts),
        raw,
        segments: s
            .segments
            .unwrap_or_default()
            .iter()
            .map(|g| (g.start, g.end))
            .collect(),
        fps_milli: fmt.fps.millis(),
        scale: s.scale,
    })
}

/// The error of one repetition's min and max of one angle against the
/// truth joints over the same frames.
#[derive(Debug, Clone, PartialEq)]
pub struct RepError {
    /// The angle ([`Joint::is_angle`]).
    pub joint: Joint,
    /// The pipeline's slot (0 = index 1).
    pub slot: usize,
    /// Whether it is the angle the movement counts on.
    pub counted: bool,
    /// Whether the angle moves in the repetition (its true range is at
    /// least [`kinogram::pipeline::session::ROM_MIN_RANGE`]: a row of the
    /// card's ROM table).
    pub moving: bool,
    /// Pipeline min − true min, degrees.
    pub min_err: f64,
    /// Pipeline max − true max, degrees.
    pub max_err: f64,
    /// True min and max, degrees.
    pub truth: (f64, f64),
}

/// One clip's score.
#[derive(Debug, Clone, PartialEq)]
pub struct Score {
    /// Repetitions counted per movement through the pipeline, with the
    /// movement's joint name.
    pub counts: Vec<(&'static str, usize)>,
    /// The same on the truth joints (with the pipeline's sub-actions).
    pub truth_counts: Vec<(&'static str, usize)>,
    /// How the pipeline named the sides.
    pub sides: Sides,
    /// Whether the named sides are the patient's (always true for A/B).
    pub sides_right: bool,
    /// Every image-plane angle of every repetition found.
    pub reps: Vec<RepError>,
    /// Angles of a repetition that move in the truth (by at least
    /// [`kinogram::pipeline::session::ROM_MIN_RANGE`]) but that the
    /// pipeline does not report (its part seen end-on at the top).
    pub unmeasured: usize,
}

impl Score {
    /// Largest |error| of a repetition's min (`max == false`) or max over
    /// the repetitions' angles that `keep` selects; `None` without any.
    pub fn worst(&self, keep: impl Fn(&RepError) -> bool, max: bool) -> Option<f64> {
        self.reps
            .iter()
            .filter(|r| keep(r))
            .map(|r| if max { r.max_err } else { r.min_err }.abs())
            .reduce(f64::max)
    }
}

/// Min and max of angle `j`, slot `k`, over frames `[a, b)` of `tracks`
/// (unfiltered, tenths of a degree).
fn truth_range(
    angles: &[kinogram::pipeline::physio::FrameAngles],
    j: usize,
    k: usize,
    a: usize,
    b: usize,
) -> Option<(i32, i32)> {
    let v: Vec<i32> = angles
        .get(a..b.min(angles.len()))?
        .iter()
        .filter_map(|f| f[j][k])
        .collect();
    Some((*v.iter().min()?, *v.iter().max()?))
}

/// Scores the physio numbers of `clip` (its tracks) against
/// `truth` (index 1 of the truth tracks is the patient's left); `front` is
/// the camera orientation.
pub fn score(clip: &ClipTracks, truth: &Truth, front: bool, p: &PhysioParams) -> Score {
    let tracks = clip.frame_tracks();
    let segments = clip.segment_list();
    let phys = analyse(&tracks, &segments, clip.fps_milli, front, p);
    if std::env::var_os("PHYSIO_DEBUG").is_some() {
        for m in &phys.movements {
            eprintln!(
                "{:?} {:?} {:?} reps {:?} features {:?}",
                m.joint,
                m.frames,
                m.segments,
                m.repetitions
                    .iter()
                    .map(|r| (r.start, r.end))
                    .collect::<Vec<_>>(),
                m.features
            );
        }
    }
    let truth_tracks = crate::cards::tracks_from_truth(truth, clip.scale);
    let truth_phys = analyse(&truth_tracks, &segments, clip.fps_milli, front, p);
    // The same convention as the pipeline's: no image-plane angle of a
    // part seen end-on.
    let angles = clip_angles(&truth_tracks);
    // Which truth side the pipeline's index 1 is: the nearer one in most
    // frames, over the upper arms' and upper legs' proximal ends.
    let oriented = kinogram::pipeline::physio::orient_pairs(&tracks);
    let one_is_left = index_one_is_left(&oriented, &truth_tracks);
    let sides_right = match phys.sides {
        Sides::Unknown => true,
        s => (s == Sides::OneIsLeft) == one_is_left,
    };
    let map = if one_is_left { [0, 1] } else { [1, 0] };
    let mut reps = Vec::new();
    let mut unmeasured = 0;
    for m in &phys.movements {
        for rep in &m.repetitions {
            for (j, &joint) in Joint::ALL.iter().enumerate() {
                if !joint.is_angle() {
                    continue;
                }
                for (k, cell) in rep.rom[j].iter().enumerate() {
                    if (j == 4 || j == 5) && k == 1 {
                        continue;
                    }
                    let tk = if joint.is_paired() { map[k] } else { k };
                    let Some((lo, hi)) = truth_range(&angles, j, tk, rep.start, rep.end) else {
                        continue;
                    };
                    let Some(r) = cell else {
                        if hi - lo >= kinogram::pipeline::session::ROM_MIN_RANGE {
                            unmeasured += 1;
                        }
                        continue;
                    };
                    reps.push(RepError {
                        joint,
                        slot: k,
                        counted: joint == m.joint,
                        moving: hi - lo >= kinogram::pipeline::session::ROM_MIN_RANGE,
                        min_err: f64::from(r.min - lo) / 10.0,
                        max_err: f64::from(r.max - hi) / 10.0,
                        truth: (f64::from(lo) / 10.0, f64::from(hi) / 10.0),
                    });
                }
            }
        }
    }
    Score {
        counts: counts_of(&phys),
        truth_counts: counts_of(&truth_phys),
        sides: phys.sides,
        sides_right,
        reps,
        unmeasured,
    }
}

/// Whether the pipeline's index 1 is the truth's left (index 1) in most
/// frames.
fn index_one_is_left(tracks: &[FrameTrack], truth: &[FrameTrack]) -> bool {
    use kinogram::pipeline::parts::Part;
    let (mut same, mut swapped) = (0u32, 0u32);
    for (f, t) in tracks.iter().zip(truth) {
        for (a, b) in [
            (Part::UpperArm1, Part::UpperArm2),
            (Part::UpperLeg1, Part::UpperLeg2),
        ] {
            let (Some((p1, _)), Some((p2, _))) = (f[a.index()], f[b.index()]) else {
                continue;
            };
            let (Some((l, _)), Some((r, _))) = (t[a.index()], t[b.index()]) else {
                continue;
            };
            if p1.dist2(l) + p2.dist2(r) <= p1.dist2(r) + p2.dist2(l) {
                same += 1;
            } else {
                swapped += 1;
            }
        }
    }
    same >= swapped
}

fn counts_of(p: &Physio) -> Vec<(&'static str, usize)> {
    p.movements
        .iter()
        .map(|m| (m.joint.name(), m.repetitions.len()))
        .collect()
}
