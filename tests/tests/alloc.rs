//! The per-frame loop does not allocate, with either detector or none:
//! every buffer is sized in `Recorder::with_stages`. (A test binary of its
//! own, so no other test allocates while the counter is read.)

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use kinogram::pipeline::segment::SegmentParams;
use kinogram::recorder::Recorder;
use kinogram_hal::{FrameBuf, FrameInfo, FrameSource};
use kinogram_sim::heap::total_allocated_bytes;
use kinogram_sim::run::{sim_board, DetectorChoice};
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};

#[test]
fn recording_allocates_nothing_per_frame() {
    let opts = SynthOptions {
        exercises: parse_exercises("jumping-jack").unwrap(),
        reps: 1,
        ..SynthOptions::default()
    };
    let mut scene = SyntheticScene::new(&opts).unwrap();
    let fmt = scene.format();
    // Render first: the generator may allocate, the recorder may not.
    let mut frames: Vec<(FrameBuf, FrameInfo)> = Vec::new();
    let mut buf = FrameBuf::new(fmt);
    while let Some(info) = scene.read_frame(&mut buf).unwrap() {
        frames.push((buf.clone(), info));
    }
    assert!(frames.len() > 40);
    // Without a detector, with the classical one, and with the landmark
    // network (the board's default), every third frame carried by the flow
    // as the board's inference stride does.
    for choice in [
        DetectorChoice::None,
        DetectorChoice::Classical,
        DetectorChoice::Landmark,
    ] {
        let mut board = sim_board();
        board.landmark.stride = 3;
        let detector = choice.build(&board, fmt);
        let mut rec =
            Recorder::with_stages(&board, fmt, &SegmentParams::default(), detector).unwrap();
        let (warm, rest) = frames.split_at(2);
        for (f, info) in warm {
            rec.push(f, *info).unwrap();
        }
        let before = total_allocated_bytes();
        for (f, info) in rest {
            rec.push(f, *info).unwrap();
        }
        let after = total_allocated_bytes();
        assert_eq!(
            after - before,
            0,
            "{choice:?}: {} bytes allocated in {} frames",
            after - before,
            rest.len()
        );
    }
}
