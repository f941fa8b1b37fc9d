//! `report.json`, the file outside tools read (format fixed in DESIGN.md).
//!
//! Coordinates are pixels of the input frame, frames are 0-based. Fields whose
//! stage is not built are `None` and left out of the file. Two runs on the
//! same input differ only in `timing_ms` and `memory`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::pipeline::parts::{FrameTrack, Part, COORD_ONE};
use crate::pipeline::segment::ANGLE_ONE;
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
    /// The cards.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cards: Option<Vec<CardJson>>,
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
            cards: None,
            timing_ms: BTreeMap::new(),
            memory,
        }
    }
}

/// Working-pixel Q4 coordinate → input pixels: working pixel `i` averages
/// input pixels `k·i .. k·i + k`, whose centre is `k·i + (k − 1)/2`.
fn to_input(q4: i32, scale: usize) -> f64 {
    let k = scale.max(1) as f64;
    k * f64::from(q4) / f64::from(COORD_ONE) + (k - 1.0) / 2.0
}

/// `parts` of the report from per-frame tracks.
fn parts_json(tracks: &[FrameTrack], scale: usize) -> BTreeMap<String, Vec<Option<[f64; 4]>>> {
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
}
