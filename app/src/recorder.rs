//! The per-frame step that runs while recording.
//!
//! [`Recorder::push`] takes one camera frame, reduces it to working
//! resolution, separates the person from the background
//! ([`crate::pipeline::background`]), estimates the optical flow from the
//! previous working frame ([`crate::pipeline::flow`]), advances the
//! streamlines of §2.1 ([`crate::pipeline::segment`]), runs the body-part
//! detector when one is fitted ([`crate::pipeline::parts`]) and appends the
//! frame's record to the [`FrameStore`]. Every buffer was planned from the
//! memory budget in [`Recorder::with_stages`], and `push` does not allocate.
//! The raw clip is not kept: the whole-clip stages ([`crate::summarize`])
//! read only the per-frame state.
//!
//! # Per-frame state
//!
//! The store's record ([`crate::pipeline::store`] lists its fields: capture
//! time, the flow on an 8-px grid, the foreground box and packed
//! half-resolution mask, the part candidates) plus the streamline
//! bookkeeping (shape distance, moving fraction, mean speed: `[u32; 3]`,
//! 12 B). At 320×240 that is 7 736 B per frame
//! ([`Recorder::capacity`]`.per_frame_bytes` is the exact figure). Fixed
//! part: two working frames (luma + RGB), the flow estimator's pyramids and
//! scratch, one flow field, the streamline tracker's `L` seed sets, the
//! foreground model and its scratch, the detector's buffers and the store's
//! scratch; [`Recorder::fixed_bytes`] sums them.

use kinogram_hal::{FrameBuf, FrameFormat, FrameInfo, PixelFormat};

use crate::config::{BoardConfig, Orientation};
use crate::pipeline::background::{Foreground, ForegroundFrame, ForegroundParams};
use crate::pipeline::budget::{self, BudgetError, Capacity};
use crate::pipeline::flow::{FlowEstimator, FlowField, FlowParams};
use crate::pipeline::follow::BesideWatch;
use crate::pipeline::framing::{
    advise, combine, extent_of_box, extent_of_parts, Advice, FramingParams,
};
use crate::pipeline::fx::Px;
use crate::pipeline::image::{Downscaler, WorkingFrame};
use crate::pipeline::nn::worker::{second_core_available, DetectorStage};
use crate::pipeline::parts::{DetectorInput, FrameParts, PartDetector, Pt};
use crate::pipeline::segment::{SegmentParams, StreamlineTracker};
use crate::pipeline::store::{FrameInput, FrameStore, StoreLayout};
use crate::pipeline::thumbs::{ThumbParams, ThumbRing};

/// The store is full: the recording must stop here.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the recording reached its limit of {max_frames} frames")]
pub struct Full {
    /// The limit that was reached.
    pub max_frames: usize,
}

/// A body-part detector the recorder can own.
pub type BoxedDetector = Box<dyn PartDetector + Send>;

/// Streams frames into per-frame records.
pub struct Recorder {
    input: FrameFormat,
    down: Downscaler,
    current: WorkingFrame,
    previous: WorkingFrame,
    flow: FlowEstimator,
    field: FlowField,
    streamlines: StreamlineTracker,
    foreground: Foreground,
    fg_frame: ForegroundFrame,
    detector: Option<DetectorStage>,
    parts: FrameParts,
    store: FrameStore,
    thumbs: ThumbRing,
    detect_stride: usize,
    front: bool,
    capacity: Capacity,
    /// Whether the detector found a person beside the followed one.
    beside: BesideWatch,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("input", &self.input)
            .field("frames", &self.store.len())
            .field("detector", &self.detector.as_ref().map(|d| d.name()))
            .field("capacity", &self.capacity)
            .finish_non_exhaustive()
    }
}

impl Recorder {
    /// Plans every buffer for frames of `input` on `board`, with default
    /// parameters and no part detector.
    pub fn new(board: &BoardConfig, input: FrameFormat) -> Result<Self, BudgetError> {
        Self::with_stages(board, input, &SegmentParams::default(), None)
    }

    /// As [`Recorder::new`], with streamline parameters other than the
    /// defaults (for calibration).
    pub fn with_params(
        board: &BoardConfig,
        input: FrameFormat,
        segment: &SegmentParams,
    ) -> Result<Self, BudgetError> {
        Self::with_stages(board, input, segment, None)
    }

    /// Plans every buffer for frames of `input` on `board`, running
    /// `detector` on every frame when given. The detector's buffers count
    /// against the budget.
    pub fn with_stages(
        board: &BoardConfig,
        input: FrameFormat,
        segment: &SegmentParams,
        detector: Option<BoxedDetector>,
    ) -> Result<Self, BudgetError> {
        let down = Downscaler::new(
            input.width as usize,
            input.height as usize,
            board.working.max_width as usize,
            board.working.max_height as usize,
        );
        let with_rgb = input.pixel == PixelFormat::LumaRgb8;
        let (w, h) = down.working_size();
        let by_time = u64::from(board.max_recording_s) * input.fps.millis() / 1000;
        let max_frames = usize::try_from(by_time).unwrap_or(usize::MAX);
        let flow = FlowEstimator::new(w, h, FlowParams::default());
        let field = flow.new_field();
        let streamlines = StreamlineTracker::new(w, h, segment, max_frames);
        let current = down.new_frame(with_rgb);
        let fg_params = ForegroundParams::default();
        let layout = StoreLayout::new(
            w,
            h,
            field.cols(),
            field.rows(),
            field.spacing(),
            fg_params.blur_passes.div_ceil(4),
        );
        let foreground = Foreground::new(w, h, fg_params);
        let fg_frame = ForegroundFrame::new(w, h);
        let thumbs = ThumbRing::new(
            (w, h),
            &ThumbParams {
                budget_bytes: THUMB_BUDGET_BYTES,
                max_frames,
                fps_milli: input.fps.millis(),
                ..ThumbParams::default()
            },
        );
        let threaded = board.landmark.second_core && second_core_available();
        let detector = detector.map(|d| DetectorStage::new(d, threaded, &current, &fg_frame));
        let fixed = 2 * frame_bytes(&current)
            + flow.heap_bytes()
            + field.heap_bytes()
            + streamlines.fixed_bytes()
            + foreground.heap_bytes()
            + fg_frame.mask.len()
            + 2 * fg_frame.g.len()
            + layout.scratch_bytes()
            + thumbs.heap_bytes()
            + detector.as_ref().map_or(0, |d| d.heap_bytes());
        let per_frame = (layout.frame_bytes() + std::mem::size_of::<[u32; 3]>()) as u64;
        let capacity = budget::plan(board.memory_budget_bytes, fixed as u64, per_frame, by_time)?;
        Ok(Self {
            input,
            down,
            previous: current.clone(),
            current,
            flow,
            field,
            streamlines,
            foreground,
            fg_frame,
            detector,
            parts: FrameParts::default(),
            store: FrameStore::new(layout, capacity.max_frames),
            thumbs,
            detect_stride: usize::try_from(board.landmark.stride.max(1)).unwrap_or(1),
            front: board.orientation == Orientation::Front,
            capacity,
            beside: BesideWatch::new(),
        })
    }

    /// The format this recorder was planned for.
    pub fn input(&self) -> FrameFormat {
        self.input
    }

    /// Working `(width, height)`.
    pub fn working_size(&self) -> (usize, usize) {
        self.down.working_size()
    }

    /// Input pixels per working pixel (the downscaler's integer factor).
    pub fn scale(&self) -> usize {
        self.down.factor()
    }

    /// What the budget allows.
    pub fn capacity(&self) -> Capacity {
        self.capacity
    }

    /// Frames recorded so far.
    pub fn frames(&self) -> usize {
        self.store.len()
    }

    /// The per-frame records so far.
    pub fn store(&self) -> &FrameStore {
        &self.store
    }

    /// The colour thumbnails kept on a schedule (ghost poses, §2.3).
    pub fn thumbs(&self) -> &ThumbRing {
        &self.thumbs
    }

    /// Whether the board's camera faces the patient (left/right naming).
    pub fn faces_patient(&self) -> bool {
        self.front
    }

    /// The streamline bookkeeping of §2.1.
    pub fn streamlines(&self) -> &StreamlineTracker {
        &self.streamlines
    }

    /// The fitted detector's name, if any.
    pub fn detector_name(&self) -> Option<&'static str> {
        self.detector.as_ref().map(|d| d.name())
    }

    /// Bytes of the buffers that do not grow with the clip.
    pub fn fixed_bytes(&self) -> u64 {
        self.capacity.fixed_bytes
    }

    /// The foreground of the last pushed frame.
    pub fn last_foreground(&self) -> &ForegroundFrame {
        &self.fg_frame
    }

    /// Forgets the recording so far, ready for the next one; every buffer
    /// is kept (nothing is allocated). The background model is kept too:
    /// it describes the room, not the clip.
    pub fn reset(&mut self) {
        self.store.clear();
        self.thumbs.clear();
        self.streamlines.reset();
        self.foreground.reset_follow();
        self.beside = BesideWatch::new();
        if let Some(d) = self.detector.as_mut() {
            d.reset();
        }
    }

    /// Refines the background model from a frame seen while idle (not
    /// recorded): the causal foreground step, whose result is dropped.
    pub fn observe_idle(&mut self, frame: &FrameBuf) {
        self.down.downscale_mut(frame, &mut self.current);
        self.foreground.step(&self.current, &mut self.fg_frame);
    }

    /// Learns the empty room from `frame` while the device is idle (before
    /// a recording starts). `frame` must have the size of [`Self::input`].
    pub fn learn_idle(&mut self, frame: &FrameBuf) {
        self.down.downscale_mut(frame, &mut self.current);
        self.foreground.learn_idle(&self.current);
    }

    /// Runs the per-frame stages on `frame`. `frame` must have the size of
    /// [`Self::input`]. Returns [`Full`] once the planned capacity is used
    /// up; the frame is then not recorded.
    pub fn push(&mut self, frame: &FrameBuf, info: FrameInfo) -> Result<(), Full> {
        if self.store.is_full() {
            return Err(Full {
                max_frames: self.capacity.max_frames,
            });
        }
        let index = self.store.len();
        std::mem::swap(&mut self.current, &mut self.previous);
        self.down.downscale_mut(frame, &mut self.current);
        self.foreground.step(&self.current, &mut self.fg_frame);
        let flowed = index > 0;
        // The detector starts before the flow: on a second core the two
        // overlap (nn::worker).
        let detect = index.is_multiple_of(self.detect_stride) || !flowed;
        if let (Some(d), true) = (self.detector.as_mut(), detect) {
            d.begin(&DetectorInput {
                frame: &self.current,
                foreground: &self.fg_frame,
                index,
            });
        }
        if flowed {
            self.flow
                .estimate_mut(
                    self.previous.luma.view(),
                    self.current.luma.view(),
                    &mut self.field,
                )
                .expect("both working frames come from the same downscaler");
            self.streamlines.push_field(&self.field);
        }
        if let Some(d) = self.detector.as_mut() {
            if detect {
                d.finish(&mut self.parts);
            } else {
                carry_by_flow(&mut self.parts, &self.field);
            }
            // Anyone beside the patient ([`BesideWatch`])?
            let fps_milli = usize::try_from(self.input.fps.millis()).unwrap_or(25_000);
            let suspected = self.foreground.second_person_seen();
            if self.beside.due(index, fps_milli / 1000, suspected) {
                if let Some(b) = self.fg_frame.bbox {
                    let input = DetectorInput {
                        frame: &self.current,
                        foreground: &self.fg_frame,
                        index,
                    };
                    self.beside.answer(d.person_beside(&input, b));
                }
            }
        }
        self.thumbs.push(index, &self.current);
        self.store.push(&FrameInput {
            timestamp_us: info.timestamp_us,
            flow_from_previous: flowed.then_some(&self.field),
            foreground: &self.fg_frame,
            parts: &self.parts,
        });
        Ok(())
    }
}

impl Recorder {
    /// Whether a second person was seen beside the followed one in this
    /// recording ([`crate::pipeline::follow`]); the cards say so.
    pub fn second_person_seen(&self) -> bool {
        self.beside
            .second_person(self.foreground.second_person_seen())
    }

    /// The framing rule's settings for this board.
    fn framing_params(&self) -> FramingParams {
        FramingParams {
            faces_patient: self.front,
            ..FramingParams::default()
        }
    }

    /// The framing advice for the last pushed frame, from its part
    /// candidates, else its foreground box ([`crate::pipeline::framing`]);
    /// no extra inference, no allocation.
    pub fn framing(&self) -> Option<Advice> {
        let extent = combine(
            extent_of_parts(&self.parts),
            self.fg_frame.bbox.map(extent_of_box),
        );
        advise(extent, self.working_size(), &self.framing_params())
    }

    /// Framing advice for a frame seen while idle: the foreground step of
    /// [`Self::observe_idle`] and the part detector (the landmark network:
    /// about one inference) on it. `frame` must have the size of
    /// [`Self::input`]. Run it at a modest rate; it does not allocate.
    pub fn idle_framing(&mut self, frame: &FrameBuf) -> Option<Advice> {
        self.observe_idle(frame);
        self.parts.clear();
        if let Some(d) = self.detector.as_mut() {
            let input = DetectorInput {
                frame: &self.current,
                foreground: &self.fg_frame,
                index: 0,
            };
            d.detect_now(&input, &mut self.parts);
        }
        self.framing()
    }
}

/// Heap bytes of the thumbnail ring (ghost poses): about 65 thumbnails
/// of 80×60 RGB.
pub const THUMB_BUDGET_BYTES: usize = 1 << 20;

/// Moves every candidate's end points by the flow: the detector's answer
/// carried to the next frame on the frames the board's inference stride
/// skips.
fn carry_by_flow(parts: &mut FrameParts, field: &FlowField) {
    let q4_to_px = |v: i32| Px::from_bits(v.saturating_mul(1 << 12));
    let moved = |p: Pt| {
        let (u, v) = field.sample(q4_to_px(p.x), q4_to_px(p.y)).to_bits();
        // Flow is Q6; Q4 is two bits fewer, rounded.
        Pt::new(
            p.x + ((i32::from(u) + 2) >> 2),
            p.y + ((i32::from(v) + 2) >> 2),
        )
    };
    for t in crate::pipeline::parts::PartType::ALL {
        parts.list_mut(t).map_in_place(|c| {
            c.proximal = moved(c.proximal);
            c.distal = moved(c.distal);
        });
    }
}

/// Heap bytes of a working frame's planes.
fn frame_bytes(f: &WorkingFrame) -> usize {
    f.luma.data().len() + f.rgb.as_ref().map_or(0, |p| p.data().len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::parts::{Candidate, PartType, Pt, SideHint};
    use kinogram_hal::Fps;

    fn board(budget: u64, seconds: u32) -> BoardConfig {
        let mut b =
            BoardConfig::parse(include_str!("../../board-configs/sim.toml"), "sim.toml").unwrap();
        b.memory_budget_bytes = budget;
        b.max_recording_s = seconds;
        b
    }

    /// Puts one head candidate at the foreground box's top centre.
    struct BoxTop;

    impl PartDetector for BoxTop {
        fn detect(&mut self, input: &DetectorInput<'_>, out: &mut FrameParts) {
            out.clear();
            if let Some(b) = input.foreground.bbox {
                let x = (i32::from(b.x0) + i32::from(b.x1)) / 2;
                let top = Pt::px(x, i32::from(b.y0));
                out.list_mut(PartType::Head).insert(Candidate {
                    proximal: top,
                    distal: top,
                    score: 1,
                    side: SideHint::Unknown,
                });
            }
        }

        fn heap_bytes(&self) -> usize {
            0
        }

        fn name(&self) -> &'static str {
            "box-top"
        }
    }

    #[test]
    fn a_detector_sees_the_foreground_and_its_parts_are_stored() {
        let fmt = FrameFormat {
            width: 64,
            height: 48,
            pixel: PixelFormat::LumaRgb8,
            fps: Fps::new(10, 1).unwrap(),
        };
        let mut rec = Recorder::with_stages(
            &board(32 << 20, 2),
            fmt,
            &SegmentParams::default(),
            Some(Box::new(BoxTop)),
        )
        .unwrap();
        let mut f = FrameBuf::new(fmt);
        for i in 0..12u64 {
            // A bright square moving right over a textured wall.
            let (luma, rgb) = (&mut f.luma, &mut f.rgb);
            for y in 0..48 {
                for x in 0..64 {
                    let wall = u8::try_from(60 + (x * 7 + y * 13) % 40).unwrap();
                    let on =
                        (20..36).contains(&y) && (10 + 2 * i..26 + 2 * i).contains(&(x as u64));
                    let v = if on { 230 } else { wall };
                    luma[y * 64 + x] = v;
                    rgb[3 * (y * 64 + x)..3 * (y * 64 + x) + 3].copy_from_slice(&[v, v / 2, 40]);
                }
            }
            rec.push(
                &f,
                FrameInfo {
                    index: i,
                    timestamp_us: i * 100_000,
                },
            )
            .unwrap();
        }
        let store = rec.store();
        assert_eq!(store.len(), 12);
        let found = store
            .parts()
            .iter()
            .filter(|p| !p.of(PartType::Head).is_empty())
            .count();
        assert!(found >= 8, "head found in {found} of 12 frames");
        let s = crate::summarize::summarize(&rec);
        let parts = s.parts.unwrap();
        assert_eq!(parts.len(), 12);
        assert!(s.parts_source.unwrap().starts_with("box-top"));
        let last = parts[11][0].unwrap();
        // The end-point refinement (§2.2.2) may move it by a fraction of a
        // pixel, not off the square's top.
        assert!(
            (last.0.y - 20 * 16).abs() <= 16,
            "top of the square: {}",
            last.0.y
        );
    }

    #[test]
    fn the_detector_on_a_second_core_changes_nothing() {
        let fmt = FrameFormat {
            width: 64,
            height: 48,
            pixel: PixelFormat::LumaRgb8,
            fps: Fps::new(10, 1).unwrap(),
        };
        let mut parts = Vec::new();
        for second_core in [false, true] {
            let mut b = board(32 << 20, 2);
            b.landmark.second_core = second_core;
            let det: BoxedDetector = Box::new(BoxTop);
            let mut rec =
                Recorder::with_stages(&b, fmt, &SegmentParams::default(), Some(det)).unwrap();
            let mut f = FrameBuf::new(fmt);
            for i in 0..8u64 {
                for (k, v) in f.luma.iter_mut().enumerate() {
                    let on = (10 + 2 * i..26 + 2 * i).contains(&(k as u64 % 64));
                    *v = if on { 230 } else { 60 + (k % 37) as u8 };
                }
                let info = FrameInfo {
                    index: i,
                    timestamp_us: i * 100_000,
                };
                rec.push(&f, info).unwrap();
            }
            parts.push(rec.store().parts().to_vec());
        }
        assert_eq!(parts[0], parts[1]);
    }

    #[test]
    fn stops_cleanly_at_the_time_limit() {
        let fmt = FrameFormat {
            width: 64,
            height: 48,
            pixel: PixelFormat::LumaRgb8,
            fps: Fps::new(10, 1).unwrap(),
        };
        let mut rec = Recorder::new(&board(32 << 20, 1), fmt).unwrap();
        let f = FrameBuf::new(fmt);
        for i in 0..10 {
            let info = FrameInfo {
                index: i,
                timestamp_us: i * 100_000,
            };
            rec.push(&f, info).unwrap();
        }
        let info = FrameInfo {
            index: 10,
            timestamp_us: 1_000_000,
        };
        assert_eq!(rec.push(&f, info), Err(Full { max_frames: 10 }));
        assert_eq!(rec.frames(), 10);
    }
}
