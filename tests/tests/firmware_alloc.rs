//! The firmware's per-frame loop does not allocate while recording: the
//! whole loop (button, display mailbox, camera, every per-frame stage with
//! the landmark network on its own thread), not only the recorder. A
//! camera double reads the process's allocation counter at every frame it
//! hands out, into a buffer reserved up front, so the difference between
//! two reads is what one pass of the loop allocated. (A test binary of its
//! own, so no other test allocates meanwhile.)

#![allow(clippy::unwrap_used)]

mod common;

use std::sync::{Arc, Mutex};

use common::Names;
use kinogram_hal::error::ErrorType;
use kinogram_hal::{FrameBuf, FrameFormat, FrameInfo, FrameSource};
use kinogram_sim::device::run_device;
use kinogram_sim::heap::total_allocated_bytes;
use kinogram_sim::run::{sim_board, DetectorChoice};
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};
use kinogram_sim::SimError;

/// Pre-rendered frames; logs `(frame index, bytes allocated so far)` at
/// every read.
struct CountingCamera {
    fmt: FrameFormat,
    frames: Vec<(FrameBuf, FrameInfo)>,
    next: usize,
    log: Arc<Mutex<Vec<(usize, u64)>>>,
}

impl ErrorType for CountingCamera {
    type Error = SimError;
}

impl FrameSource for CountingCamera {
    fn format(&self) -> FrameFormat {
        self.fmt
    }

    fn read_frame(&mut self, buf: &mut FrameBuf) -> Result<Option<FrameInfo>, SimError> {
        let Some((f, info)) = self.frames.get(self.next) else {
            return Ok(None);
        };
        buf.luma.copy_from_slice(&f.luma);
        buf.rgb.copy_from_slice(&f.rgb);
        let at = total_allocated_bytes();
        // Capacity reserved up front: this push does not allocate.
        self.log.lock().unwrap().push((self.next, at));
        self.next += 1;
        Ok(Some(*info))
    }
}

#[test]
fn recording_loop_allocates_nothing_per_frame() {
    let mut scene = SyntheticScene::new(&SynthOptions {
        exercises: parse_exercises("arm-raise").unwrap(),
        reps: 2,
        ..SynthOptions::default()
    })
    .unwrap();
    let fmt = scene.format();
    let mut frames = Vec::new();
    let mut buf = FrameBuf::new(fmt);
    while let Some(info) = scene.read_frame(&mut buf).unwrap() {
        frames.push((buf.clone(), info));
    }
    let n = frames.len();
    assert!(n > 150, "{n} frames");
    let log = Arc::new(Mutex::new(Vec::with_capacity(n + 1)));
    let camera = CountingCamera {
        fmt,
        frames,
        next: 0,
        log: Arc::clone(&log),
    };
    let board = sim_board();
    let detector = DetectorChoice::Landmark.build(&board, fmt);
    let out = tempfile::tempdir().unwrap();
    // Recording from 1.0 s to 5.0 s (frames 25..125 at 25 fps); no
    // Recording-screen refresh falls inside (every 10 s).
    let outcome = run_device(
        &board,
        camera,
        "press@0.9,press@4.9",
        out.path(),
        detector,
        None,
        Names::recording(),
    )
    .unwrap();
    assert_eq!(outcome.archived, 1, "{:?}", outcome.log);
    let log = log.lock().unwrap();
    // Skip the first frames of the recording (the first push sets the
    // background and the tracking crop up); then every pass of the loop
    // between two frames must allocate nothing.
    let mut checked = 0;
    for w in log.windows(2) {
        let ((i, a), (_, b)) = (w[0], w[1]);
        if (30..120).contains(&i) {
            checked += 1;
            assert_eq!(b - a, 0, "frame {i}: {} bytes allocated", b - a);
        }
    }
    assert_eq!(checked, 90);
}
