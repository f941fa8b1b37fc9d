//! The whole-clip stages that run after stop, over the recorder's per-frame
//! records only: segmentation (§2.1), association (§2.2.1), trajectories
//! (§2.2.2) and depiction (§2.3). Each field of [`Summary`] is `None` until
//! its stage exists, so `report.json` leaves it out rather than faking it.

use crate::recorder::Recorder;

/// A half-open range of frames `[start, end)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    /// First frame.
    pub start: usize,
    /// One past the last frame.
    pub end: usize,
}

/// What the whole-clip stages found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Summary {
    /// Number of frames summarised.
    pub frames: usize,
    /// Sub-actions covering every frame in order (§2.1).
    pub segments: Option<Vec<Segment>>,
}

/// Runs every whole-clip stage that is built over `rec`'s records.
pub fn summarize(rec: &Recorder) -> Summary {
    Summary {
        frames: rec.records().len(),
        segments: None,
    }
}
