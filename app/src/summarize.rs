//! The whole-clip stages that run after stop, over the recorder's per-frame
//! records only: segmentation (§2.1), association (§2.2.1), trajectories
//! (§2.2.2) and depiction (§2.3). Each field of [`Summary`] is `None` until
//! its stage exists, so `report.json` leaves it out rather than faking it.

use crate::pipeline::associate::{AssocParams, Associator};
use crate::pipeline::parts::FrameTrack;
use crate::pipeline::physio::{analyse, PhysioParams};
use crate::pipeline::segment::{
    extrapolate_edges, find_boundaries, refine, segments_from_boundaries, CurveParams, PeakParams,
};
use crate::pipeline::trajectory::{refine_parts, ClipPoints, TrajParams};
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
    /// Input pixels per working pixel.
    pub scale: usize,
    /// Sub-actions covering every frame in order (§2.1).
    pub segments: Option<Vec<Segment>>,
    /// One value per frame: the low-passed streamline distance, Q12 radians.
    pub segmentation_curve: Option<Vec<u32>>,
    /// The ten parts per frame, in working pixels (Q4); `None` without a
    /// part detector.
    pub parts: Option<Vec<FrameTrack>>,
    /// Which stage produced [`Self::parts`], e.g. `"classical: best
    /// candidates"`.
    pub parts_source: Option<String>,
    /// Point trajectories on the parts, one block per sub-action (§2.2.2),
    /// which the cards' arrows and particles are drawn from.
    pub points: Option<ClipPoints>,
    /// The physio numbers, from the parts of [`Self::parts`] (associated,
    /// so sides do not swap from frame to frame as best candidates do).
    pub physio: Option<crate::pipeline::physio::Physio>,
}

/// Points tracked per part and sub-action for the cards (§2.2.2's
/// clusters): enough for a stable mean, few enough that a 60 s clip keeps
/// 1.3 MB of them (12 B per point and frame).
pub const POINTS_PER_PART: usize = 6;

/// Runs every whole-clip stage that is built over `rec`'s per-frame state.
pub fn summarize(rec: &Recorder) -> Summary {
    let frames = rec.frames();
    let mut raw = Vec::with_capacity(frames);
    let mut curve = Vec::with_capacity(frames);
    let params = CurveParams::default();
    rec.streamlines()
        .curve(frames, &params, &mut curve, &mut raw);
    let mut boundaries = Vec::new();
    let peaks = PeakParams::for_fps(rec.input().fps.millis());
    find_boundaries(&curve, &peaks, &mut raw, &mut boundaries);
    let mut speed = Vec::with_capacity(frames);
    rec.streamlines().centre_energy(frames, &params, &mut speed);
    refine(&speed, &params, peaks.min_gap, &mut boundaries);
    extrapolate_edges(&speed, &params, &mut boundaries);
    let mut summary = Summary {
        frames,
        scale: rec.scale(),
        segments: Some(segments_from_boundaries(&boundaries, frames)),
        segmentation_curve: Some(curve),
        parts: None,
        parts_source: None,
        points: None,
        physio: None,
    };
    if let Some(d) = rec.detector_name() {
        // §2.2.1: consistent index 1/2 over the clip, from the candidates
        // and the stored motion.
        let store = rec.store();
        let assoc = Associator::new(AssocParams::default(), frames).run(store.parts(), store);
        // §2.2.2: the parts' end points corrected as trajectories (DP over
        // detections and flow predictions, then the energy refinement).
        let refined = refine_parts(&assoc.tracks, store, TrajParams::default());
        let segments = summary.segments.as_deref().unwrap_or(&[]);
        summary.physio = Some(analyse(
            &refined,
            segments,
            rec.input().fps.millis(),
            rec.faces_patient(),
            &PhysioParams::default(),
        ));
        // §2.2.2: point trajectories per sub-action for the arrows.
        let ranges: Vec<_> = segments.iter().map(|g| g.start..g.end).collect();
        summary.points = Some(ClipPoints::track(
            &assoc.tracks,
            store,
            &ranges,
            POINTS_PER_PART,
            TrajParams::default(),
        ));
        summary.parts = Some(refined);
        summary.parts_source = Some(format!(
            "{d}: associated over time (§2.2.1), end points refined as trajectories (§2.2.2)"
        ));
    }
    summary
}
