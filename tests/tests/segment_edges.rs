//! Segmentation on clips that give it nothing to find: no motion at all, and
//! a clip shorter than the streamline length. Each is one segment covering
//! the clip, with no error.

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use kinogram::report::SegmentJson;
use kinogram_hal::{ErrorType, Fps, FrameBuf, FrameFormat, FrameInfo, FrameSource, PixelFormat};
use kinogram_sim::run::{run_source, sim_board};
use kinogram_sim::SimError;

/// The same textured frame `n` times.
struct Still {
    n: u64,
    next: u64,
    fmt: FrameFormat,
}

impl ErrorType for Still {
    type Error = SimError;
}

impl FrameSource for Still {
    fn format(&self) -> FrameFormat {
        self.fmt
    }

    fn read_frame(&mut self, buf: &mut FrameBuf) -> Result<Option<FrameInfo>, SimError> {
        if self.next == self.n {
            return Ok(None);
        }
        for (i, v) in buf.luma.iter_mut().enumerate() {
            *v = ((i * 7919) % 251) as u8;
        }
        let index = self.next;
        self.next += 1;
        Ok(Some(FrameInfo {
            index,
            timestamp_us: self.fmt.fps.frame_time_us(index),
        }))
    }
}

fn segments_of(frames: u64) -> Vec<SegmentJson> {
    let fmt = FrameFormat {
        width: 160,
        height: 120,
        pixel: PixelFormat::Gray8,
        fps: Fps::new(25, 1).unwrap(),
    };
    let mut src = Still {
        n: frames,
        next: 0,
        fmt,
    };
    let dir = tempfile::tempdir().unwrap();
    let report = run_source(&mut src, "still", &sim_board(), dir.path(), false).unwrap();
    report.segments.unwrap()
}

#[test]
fn no_motion_is_one_segment() {
    let s = segments_of(100);
    assert_eq!(s, [SegmentJson { start: 0, end: 100 }]);
}

#[test]
fn clip_shorter_than_a_streamline_is_one_segment() {
    for n in [1, 2, 10] {
        let s = segments_of(n);
        assert_eq!(
            s,
            [SegmentJson {
                start: 0,
                end: n as usize
            }],
            "{n} frames"
        );
    }
}
