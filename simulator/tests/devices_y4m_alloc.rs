//! `Y4mSource` does not allocate per frame: the simulator's counting
//! global allocator (`kinogram_sim::heap`) watches the heap while frames stream through one reused buffer.
//!
//! This file holds a single test, so no other test allocates meanwhile.

// Test helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::io::Cursor;

use kinogram_hal::{Fps, FrameBuf, FrameFormat, FrameSource, PixelFormat};
use kinogram_sim::heap::total_allocated_bytes;
use kinogram_sim::y4m::{Chroma, Y4mSource, Y4mWriter};

#[test]
fn streaming_frames_does_not_allocate() {
    let fps = Fps::new(30, 1).unwrap();
    for chroma in [Chroma::C420, Chroma::C444, Chroma::Mono] {
        let fmt = FrameFormat {
            width: 33,
            height: 17,
            pixel: PixelFormat::LumaRgb8,
            fps,
        };
        let mut f = FrameBuf::new(fmt);
        let mut wr = Y4mWriter::new(Vec::new(), 33, 17, fps, chroma).unwrap();
        for k in 0..20u8 {
            f.rgb.fill(k * 9);
            wr.write_frame(&f).unwrap();
        }
        let bytes = wr.finish().unwrap();
        let mut src = Y4mSource::from_reader(Box::new(Cursor::new(bytes)), "clip.y4m").unwrap();
        let mut buf = FrameBuf::new(fmt);
        src.read_frame(&mut buf).unwrap().unwrap();
        let before = total_allocated_bytes();
        let mut n = 1;
        while src.read_frame(&mut buf).unwrap().is_some() {
            n += 1;
        }
        let after = total_allocated_bytes();
        assert_eq!(n, 20);
        assert_eq!(after - before, 0, "{chroma:?}: allocations while streaming");
    }
}
