//! The per-frame step that runs while recording.
//!
//! [`Recorder::push`] takes one camera frame, reduces it to working
//! resolution, estimates the optical flow from the previous working frame
//! ([`crate::pipeline::flow`]), advances the streamlines of §2.1
//! ([`crate::pipeline::segment`]) and appends a fixed-size [`FrameRecord`];
//! every buffer was planned from the memory budget in [`Recorder::new`], and
//! `push` does not allocate. The raw clip is not kept: the whole-clip stages
//! ([`crate::summarize`]) read only the per-frame state.
//!
//! # Per-frame state
//!
//! | what | type | bytes |
//! |---|---|---|
//! | `FrameRecord::timestamp_us` | `u64` | 8 |
//! | streamlines: shape distance, moving fraction, mean speed | `[u32; 3]` | 12 |
//!
//! Total: 20 bytes per frame. Fixed part: two working frames (luma + RGB),
//! the flow estimator's pyramids and scratch, one flow field, and the
//! streamline tracker's `L` seed sets; [`Recorder::fixed_bytes`] sums them.

use kinogram_hal::{FrameBuf, FrameFormat, FrameInfo, PixelFormat};

use crate::config::BoardConfig;
use crate::pipeline::budget::{self, BudgetError, Capacity};
use crate::pipeline::flow::{FlowEstimator, FlowField, FlowParams};
use crate::pipeline::image::{Downscaler, WorkingFrame};
use crate::pipeline::segment::{SegmentParams, StreamlineTracker};

/// What one frame leaves behind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameRecord {
    /// Capture time from the source, in microseconds.
    pub timestamp_us: u64,
}

/// The store is full: the recording must stop here.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the recording reached its limit of {max_frames} frames")]
pub struct Full {
    /// The limit that was reached.
    pub max_frames: usize,
}

/// Streams frames into per-frame records.
#[derive(Debug)]
pub struct Recorder {
    input: FrameFormat,
    down: Downscaler,
    current: WorkingFrame,
    previous: WorkingFrame,
    records: Vec<FrameRecord>,
    flow: FlowEstimator,
    field: FlowField,
    streamlines: StreamlineTracker,
    capacity: Capacity,
}

impl Recorder {
    /// Plans every buffer for frames of `input` on `board`.
    pub fn new(board: &BoardConfig, input: FrameFormat) -> Result<Self, BudgetError> {
        Self::with_params(board, input, &SegmentParams::default())
    }

    /// As [`Recorder::new`], with streamline parameters other than the
    /// defaults (for calibration).
    pub fn with_params(
        board: &BoardConfig,
        input: FrameFormat,
        segment: &SegmentParams,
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
        let fixed = 2 * frame_bytes(&current)
            + flow.heap_bytes()
            + field.heap_bytes()
            + streamlines.fixed_bytes();
        let per_frame =
            (std::mem::size_of::<FrameRecord>() + std::mem::size_of::<[u32; 3]>()) as u64;
        let capacity = budget::plan(board.memory_budget_bytes, fixed as u64, per_frame, by_time)?;
        Ok(Self {
            input,
            down,
            previous: current.clone(),
            current,
            records: Vec::with_capacity(capacity.max_frames),
            flow,
            field,
            streamlines,
            capacity,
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

    /// What the budget allows.
    pub fn capacity(&self) -> Capacity {
        self.capacity
    }

    /// The records so far, one per pushed frame.
    pub fn records(&self) -> &[FrameRecord] {
        &self.records
    }

    /// The streamline bookkeeping of §2.1.
    pub fn streamlines(&self) -> &StreamlineTracker {
        &self.streamlines
    }

    /// Bytes of the buffers that do not grow with the clip.
    pub fn fixed_bytes(&self) -> u64 {
        self.capacity.fixed_bytes
    }

    /// Runs the per-frame stages on `frame`. `frame` must have the size of
    /// [`Self::input`]. Returns [`Full`] once the planned capacity is used
    /// up; the frame is then not recorded.
    pub fn push(&mut self, frame: &FrameBuf, info: FrameInfo) -> Result<(), Full> {
        if self.records.len() >= self.capacity.max_frames {
            return Err(Full {
                max_frames: self.capacity.max_frames,
            });
        }
        std::mem::swap(&mut self.current, &mut self.previous);
        self.down.downscale_mut(frame, &mut self.current);
        if !self.records.is_empty() {
            self.flow
                .estimate_mut(
                    self.previous.luma.view(),
                    self.current.luma.view(),
                    &mut self.field,
                )
                .expect("both working frames come from the same downscaler");
            self.streamlines.push_field(&self.field);
        }
        self.records.push(FrameRecord {
            timestamp_us: info.timestamp_us,
        });
        Ok(())
    }
}

/// Heap bytes of a working frame's planes.
fn frame_bytes(f: &WorkingFrame) -> usize {
    f.luma.data().len() + f.rgb.as_ref().map_or(0, |p| p.data().len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinogram_hal::Fps;

    fn board(budget: u64, seconds: u32) -> BoardConfig {
        let mut b =
            BoardConfig::parse(include_str!("../../board-configs/sim.toml"), "sim.toml").unwrap();
        b.memory_budget_bytes = budget;
        b.max_recording_s = seconds;
        b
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
        assert_eq!(rec.records().len(), 10);
    }
}
