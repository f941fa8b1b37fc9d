//! `Y4mSource` does not allocate per frame: a counting global allocator
//! watches the heap while frames stream through one reused buffer.
//!
//! This file holds a single test, so no other test allocates meanwhile.

// Test helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Cursor;
use std::sync::atomic::{AtomicUsize, Ordering};

use kinogram_hal::{Fps, FrameBuf, FrameFormat, FrameSource, PixelFormat};
use kinogram_sim::y4m::{Chroma, Y4mSource, Y4mWriter};

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call to `System` unchanged; it only counts.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
        let before = ALLOCS.load(Ordering::Relaxed);
        let mut n = 1;
        while src.read_frame(&mut buf).unwrap().is_some() {
            n += 1;
        }
        let after = ALLOCS.load(Ordering::Relaxed);
        assert_eq!(n, 20);
        assert_eq!(after - before, 0, "{chroma:?}: allocations while streaming");
    }
}
