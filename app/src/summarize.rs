//! The whole-clip stages that run after stop, over the recorder's per-frame
//! records only: segmentation (§2.1), association (§2.2.1), trajectories
//! (§2.2.2) and depiction (§2.3). Each field of [`Summary`] is `None` until
//! its stage exists, so `report.json` leaves it out rather than faking it.

use crate::pipeline::segment::{
    find_boundaries, segments_from_boundaries, CurveParams, PeakParams,
};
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
    /// One value per frame: the low-passed streamline distance, Q12 radians.
    pub segmentation_curve: Option<Vec<u32>>,
}

/// Runs every whole-clip stage that is built over `rec`'s per-frame state.
pub fn summarize(rec: &Recorder) -> Summary {
    let frames = rec.records().len();
    let mut raw = Vec::with_capacity(frames);
    let mut curve = Vec::with_capacity(frames);
    let params = CurveParams::default();
    rec.streamlines()
        .curve(frames, &params, &mut curve, &mut raw);
    let mut boundaries = Vec::new();
    let peaks = PeakParams::for_fps(rec.input().fps.millis());
    find_boundaries(&curve, &peaks, &mut raw, &mut boundaries);
    rec.streamlines().refine(frames, &params, &mut boundaries);
    Summary {
        frames,
        segments: Some(segments_from_boundaries(&boundaries, frames)),
        segmentation_curve: Some(curve),
    }
}
