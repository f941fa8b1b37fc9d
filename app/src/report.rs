//! `report.json`, the file outside tools read (format fixed in DESIGN.md).
//!
//! Coordinates are pixels of the input frame, frames are 0-based. Fields whose
//! stage is not built are `None` and left out of the file. Two runs on the
//! same input differ only in `timing_ms` and `memory`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::pipeline::parts::{FrameTrack, Part, COORD_ONE};
use crate::pipeline::physio::{Joint, Physio, Range, Sides};
use crate::pipeline::segment::ANGLE_ONE;
use crate::pipeline::trajectory::ClipPoints;
use crate::summarize::Summary;

/// Version written in `kinogram_report`.
pub const REPORT_VERSION: u32 = 1;

/// The input clip.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputInfo {
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// Frames per second.
    pub fps: f64,
    /// Frames recorded.
    pub frames: usize,
}

/// A sub-action, `[start, end)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SegmentJson {
    /// First frame.
    pub start: usize,
    /// One past the last frame.
    pub end: usize,
}

/// One card file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CardJson {
    /// Indices into `segments` that the card stands for.
    pub segments: Vec<usize>,
    /// File name of the PNG, relative to the report.
    pub file: String,
    /// The card's arrows (§2.3), largest first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub arrows: Vec<ArrowJson>,
    /// What the card says in words (no parts tracked, a part left the
    /// picture, ...).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

/// One arrow of a card: the fitted centre line of a part's mean trajectory
/// over the sub-action, in input pixels, and the speed at each vertex.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArrowJson {
    /// Part name (`lower_arm_1`, ...).
    pub part: String,
    /// Vertices `[x, y]`, tail to head.
    pub points: Vec<[f64; 2]>,
    /// Speed at each vertex, input pixels per second.
    pub speed: Vec<f64>,
}

/// Min, max and range of one angle, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RomJson {
    /// Smallest angle.
    pub min: f64,
    /// Largest angle.
    pub max: f64,
    /// `max − min`.
    pub range: f64,
}

/// One movement of the session (issue "physio numbers"; names fixed for
/// outside tools).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MovementJson {
    /// What moves, e.g. `"elbow flexion"`.
    pub name: String,
    /// Indices into `segments` it covers.
    pub segments: Vec<usize>,
    /// Full cycles counted.
    pub repetitions: usize,
    /// Per joint (`shoulder`, `elbow`, `hip`, `knee`, `trunk`), per side
    /// (`left`/`right`, or `A`/`B`; `trunk` has `both`), over the movement.
    pub rom: BTreeMap<String, BTreeMap<String, RomJson>>,
    /// Mean seconds per repetition; `null` without repetitions.
    pub tempo_s: Option<f64>,
    /// Fastest change of the counted angle, degrees per second.
    pub peak_speed_deg_s: f64,
    /// The movement's feature vector: per joint (`shoulder`, `elbow`,
    /// `hip`, `knee`, `trunk`, `pelvis_height`, then the four tilts), the
    /// largest change in tenths of a degree; matches it with a later
    /// session's.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub features: Vec<i32>,
}

/// The physio numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhysioJson {
    /// Movements in time order.
    pub movements: Vec<MovementJson>,
    /// `"patient"` when sides are the patient's left and right, `"A/B"`
    /// when they could not be told.
    pub sides: String,
}

impl PhysioJson {
    /// The report form of `p`.
    pub fn new(p: &Physio) -> Self {
        let movements = p
            .movements
            .iter()
            .map(|m| MovementJson {
                name: m.joint.movement().to_string(),
                segments: m.segments.clone(),
                repetitions: m.repetitions.len(),
                rom: rom_json(&m.rom, p.sides),
                tempo_s: (m.tempo_ms > 0).then(|| f64::from(m.tempo_ms) / 1000.0),
                peak_speed_deg_s: f64::from(m.peak_speed) / 10.0,
                features: m.features.to_vec(),
            })
            .collect();
        Self {
            movements,
            sides: p.sides.kind().to_string(),
        }
    }
}

/// The side name of slot `k` of `joint`: the patient's or A/B, `both` for
/// the trunk.
fn side_label(joint: Joint, sides: Sides, k: usize) -> &'static str {
    if joint.is_paired() {
        sides.name(k)
    } else {
        "both"
    }
}

/// The angles of a ROM table, by joint name and side name.
fn rom_json(
    rom: &[[Option<Range>; 2]; 10],
    sides: Sides,
) -> BTreeMap<String, BTreeMap<String, RomJson>> {
    let deg = |v: i32| f64::from(v) / 10.0;
    let mut out = BTreeMap::new();
    for (j, joint) in Joint::ALL.iter().enumerate() {
        if !joint.is_angle() {
            continue;
        }
        let mut per_side = BTreeMap::new();
        for (k, r) in rom[j].iter().enumerate() {
            if let Some(r) = r {
                let side = side_label(*joint, sides, k);
                per_side.insert(
                    side.to_string(),
                    RomJson {
                        min: deg(r.min),
                        max: deg(r.max),
                        range: deg(r.span()),
                    },
                );
            }
        }
        if !per_side.is_empty() {
            out.insert(joint.name().to_string(), per_side);
        }
    }
    out
}

/// `numbers.csv` of the archive: one row per repetition, joint and side —
/// `movement,repetition,side,joint,min_deg,max_deg,range_deg,duration_s`.
pub fn numbers_csv(p: &Physio, fps_milli: u64) -> String {
    let mut out =
        String::from("movement,repetition,side,joint,min_deg,max_deg,range_deg,duration_s\n");
    for m in &p.movements {
        for (i, rep) in m.repetitions.iter().enumerate() {
            let secs = (rep.end - rep.start) as f64 * 1000.0 / fps_milli.max(1) as f64;
            for (j, joint) in Joint::ALL.iter().enumerate() {
                if !joint.is_angle() {
                    continue;
                }
                for (k, r) in rep.rom[j].iter().enumerate() {
                    let Some(r) = r else { continue };
                    let side = side_label(*joint, p.sides, k);
                    out.push_str(&format!(
                        "{},{},{},{},{:.1},{:.1},{:.1},{:.2}\n",
                        m.joint.movement(),
                        i + 1,
                        side,
                        joint.name(),
                        f64::from(r.min) / 10.0,
                        f64::from(r.max) / 10.0,
                        f64::from(r.span()) / 10.0,
                        secs
                    ));
                }
            }
        }
    }
    out
}

/// Measured memory use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct MemoryJson {
    /// Highest heap use seen during the run, in bytes.
    pub peak_heap_bytes: u64,
    /// The board's budget, in bytes.
    pub budget_bytes: u64,
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Always [`REPORT_VERSION`].
    pub kinogram_report: u32,
    /// The input.
    pub input: InputInfo,
    /// The session's pseudonymous patient code (from the QR card shown at
    /// the start), never a name; absent when none was shown.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub patient: Option<String>,
    /// Sub-actions covering every frame in order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segments: Option<Vec<SegmentJson>>,
    /// One value per frame: the low-passed streamline distance, in radians.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segmentation_curve: Option<Vec<f64>>,
    /// Per part name, one `[x1, y1, x2, y2]` (proximal, distal) or `null` per frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parts: Option<BTreeMap<String, Vec<Option<[f64; 4]>>>>,
    /// Which stage produced `parts` (detector and whether associated).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parts_source: Option<String>,
    /// Point trajectories (§2.2.2), written with `kinogram-sim run
    /// --tracks`: one block per sub-action.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracks: Option<Vec<TrackBlockJson>>,
    /// The cards.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cards: Option<Vec<CardJson>>,
    /// What a physiotherapist reads off the session.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physio: Option<PhysioJson>,
    /// Wall time per stage, in milliseconds; `total` always present.
    pub timing_ms: BTreeMap<String, f64>,
    /// Memory.
    pub memory: MemoryJson,
}

impl Report {
    /// The report for `summary` of a clip of `input`.
    pub fn new(input: InputInfo, summary: &Summary, memory: MemoryJson) -> Self {
        Self {
            kinogram_report: REPORT_VERSION,
            input,
            patient: None,
            segments: summary.segments.as_ref().map(|s| {
                s.iter()
                    .map(|g| SegmentJson {
                        start: g.start,
                        end: g.end,
                    })
                    .collect()
            }),
            segmentation_curve: summary.segmentation_curve.as_ref().map(|c| {
                c.iter()
                    .map(|&v| f64::from(v) / f64::from(ANGLE_ONE))
                    .collect()
            }),
            parts: summary.parts.as_ref().map(|p| parts_json(p, summary.scale)),
            parts_source: summary.parts_source.clone(),
            tracks: None,
            cards: None,
            physio: summary.physio.as_ref().map(PhysioJson::new),
            timing_ms: BTreeMap::new(),
            memory,
        }
    }
}

/// The point trajectories of one sub-action.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackBlockJson {
    /// First frame of the sub-action.
    pub start: usize,
    /// Frames in it.
    pub frames: usize,
    /// Its points.
    pub points: Vec<PointTrackJson>,
}

/// One point's trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointTrackJson {
    /// The part it lies on.
    pub part: String,
    /// `[x, y]` in input pixels per frame from the block's start, `null`
    /// where the point is not tracked.
    pub xy: Vec<Option<[f64; 2]>>,
}

impl TrackBlockJson {
    /// The report's `tracks` from the summary's point trajectories.
    pub fn all(points: &ClipPoints, scale: usize) -> Vec<Self> {
        points
            .blocks()
            .iter()
            .map(|b| Self {
                start: b.start,
                frames: b.len,
                points: b
                    .trajectories
                    .iter()
                    .map(|t| PointTrackJson {
                        part: t.seed.part.name().to_string(),
                        xy: t
                            .points
                            .iter()
                            .map(|p| p.map(|p| [to_input(p.x, scale), to_input(p.y, scale)]))
                            .collect(),
                    })
                    .collect(),
            })
            .collect()
    }
}

/// Working-pixel Q4 coordinate → input pixels: working pixel `i` averages
/// input pixels `k·i .. k·i + k`, whose centre is `k·i + (k − 1)/2`.
fn to_input(q4: i32, scale: usize) -> f64 {
    let k = scale.max(1) as f64;
    k * f64::from(q4) / f64::from(COORD_ONE) + (k - 1.0) / 2.0
}

/// `parts` of the report from per-frame tracks (working pixels, Q4) at
/// `scale` input pixels per working pixel.
pub fn parts_json(tracks: &[FrameTrack], scale: usize) -> BTreeMap<String, Vec<Option<[f64; 4]>>> {
    Part::ALL
        .iter()
        .map(|p| {
            let per_frame = tracks
                .iter()
                .map(|f| {
                    f[p.index()].map(|(a, b)| {
                        [
                            to_input(a.x, scale),
                            to_input(a.y, scale),
                            to_input(b.x, scale),
                            to_input(b.y, scale),
                        ]
                    })
                })
                .collect();
            (p.name().to_string(), per_frame)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unbuilt_stages_are_left_out() {
        let r = Report::new(
            InputInfo {
                width: 320,
                height: 240,
                fps: 25.0,
                frames: 3,
            },
            &Summary {
                frames: 3,
                scale: 1,
                ..Summary::default()
            },
            MemoryJson {
                peak_heap_bytes: 1,
                budget_bytes: 2,
            },
        );
        let v: serde_json::Value = serde_json::to_value(&r).unwrap();
        let keys: Vec<_> = v.as_object().unwrap().keys().cloned().collect();
        assert_eq!(
            keys,
            ["input", "kinogram_report", "memory", "timing_ms"].map(String::from)
        );
    }

    #[test]
    fn physio_numbers_use_the_outside_names() {
        use crate::pipeline::physio::{Movement, Repetition};
        let mut rom = [[None; 2]; 10];
        rom[1] = [
            Some(Range {
                min: 100,
                max: 1350,
            }),
            None,
        ];
        rom[4][0] = Some(Range { min: 0, max: 20 });
        let m = Movement {
            joint: Joint::Elbow,
            segments: vec![0, 1],
            frames: crate::summarize::Segment { start: 0, end: 50 },
            repetitions: vec![Repetition {
                start: 5,
                end: 30,
                rom,
            }],
            rom,
            tempo_ms: 1000,
            peak_speed: 1800,
            features: [0, 1250, 0, 0, 20, 0, 0, 0, 0, 0],
        };
        let p = Physio {
            movements: vec![m],
            sides: Sides::OneIsRight,
        };
        let v = serde_json::to_value(PhysioJson::new(&p)).unwrap();
        assert_eq!(v["sides"], "patient");
        let m = &v["movements"][0];
        assert_eq!(m["name"], "elbow flexion");
        assert_eq!(m["repetitions"], 1);
        assert_eq!(m["rom"]["elbow"]["right"]["range"], 125.0);
        assert_eq!(m["rom"]["trunk"]["both"]["max"], 2.0);
        assert_eq!(m["tempo_s"], 1.0);
        let csv = numbers_csv(&p, 25_000);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines[0],
            "movement,repetition,side,joint,min_deg,max_deg,range_deg,duration_s"
        );
        assert_eq!(
            lines[1],
            "elbow flexion,1,right,elbow,10.0,135.0,125.0,1.00"
        );
        assert_eq!(lines[2], "elbow flexion,1,both,trunk,0.0,2.0,2.0,1.00");
        assert_eq!(lines.len(), 3);
    }
}
