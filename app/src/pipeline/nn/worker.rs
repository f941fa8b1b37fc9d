//! The part detector on a second core (issue 9: "the landmark network …
//! on a second core where the board has one").
//!
//! [`DetectorStage`] owns the recorder's [`PartDetector`] and runs it
//! either inline or on one persistent worker thread, in two halves:
//! [`DetectorStage::begin`] hands the worker this frame (working frame and
//! foreground, copied into buffers the stage allocated at construction)
//! and returns at once, so the recorder's other per-frame stages (optical
//! flow, streamlines) run meanwhile; [`DetectorStage::finish`] waits for
//! the parts. Inline, `begin` runs the detector and `finish` copies its
//! answer. The detector does the same work on the same inputs either way,
//! so the parts are bit-identical threaded or not (tested below).
//!
//! Choices. A persistent thread rather than `std::thread::scope` per
//! frame: spawning allocates (the thread's handle and stack), and the
//! per-frame loop must not. The hand-off is one `Mutex` + `Condvar` (futex
//! based, no allocation); the worker's inputs and the detector travel in a
//! `Box` that is moved, never reallocated. Copying the inputs (working
//! luma + RGB and the foreground: about 0.5 MB at 320×240) costs a small
//! fraction of one inference and keeps the recorder's own frames free for
//! the flow. A panic inside the detector on the worker is caught there and
//! raised again by `finish` on the recorder's thread, where the firmware's
//! per-frame guard already handles panics, so a crash is no different from
//! the inline case.
//!
//! Not yet measured as a benchmark: what the overlap saves per frame is
//! at most the flow's and the streamlines' time (the inference itself is
//! in the module doc of [`super`]); the recorder still waits for the parts
//! of the frame before storing it, so frames are not pipelined.

use std::any::Any;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;

use crate::pipeline::background::{BBox, ForegroundFrame};
use crate::pipeline::image::WorkingFrame;
use crate::pipeline::parts::{DetectorInput, FrameParts, PartDetector};

/// A detector the stage can move to its worker thread.
pub type SendDetector = Box<dyn PartDetector + Send>;

/// What the worker thread works on: moved between the threads in one box.
struct Io {
    detector: SendDetector,
    frame: WorkingFrame,
    fg: ForegroundFrame,
    index: usize,
    parts: FrameParts,
    /// A panic of the detector, to be raised again by `finish`.
    panic: Option<Box<dyn Any + Send>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// No frame handed over (or its parts already taken).
    Idle,
    /// A frame waits for or is in the worker.
    Job,
    /// The worker's parts are in `Io::parts`.
    Done,
    /// The stage is dropped: the worker returns.
    Quit,
}

struct Slot {
    /// `None` exactly while the worker runs the detector.
    io: Option<Box<Io>>,
    state: State,
}

struct Shared {
    slot: Mutex<Slot>,
    cv: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Slot> {
        self.slot.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Waits until the worker is not running a job.
    fn wait_free(&self) -> MutexGuard<'_, Slot> {
        let mut g = self.lock();
        while g.state == State::Job || g.io.is_none() {
            g = self.cv.wait(g).unwrap_or_else(PoisonError::into_inner);
        }
        g
    }
}

enum Mode {
    Inline {
        detector: SendDetector,
        parts: Box<FrameParts>,
    },
    Worker {
        shared: Arc<Shared>,
        handle: Option<JoinHandle<()>>,
    },
}

/// The recorder's part detector, inline or on a second thread (see the
/// module doc).
pub struct DetectorStage {
    mode: Mode,
    name: &'static str,
    /// Heap bytes of the detector and the worker's copies (sized once).
    heap: usize,
}

impl std::fmt::Debug for DetectorStage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DetectorStage")
            .field("name", &self.name)
            .field("threaded", &self.is_threaded())
            .finish_non_exhaustive()
    }
}

/// Whether this machine has a core to spare for the detector.
pub fn second_core_available() -> bool {
    std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2)
}

fn copy_frame(dst: &mut WorkingFrame, src: &WorkingFrame) {
    dst.luma.data_mut().copy_from_slice(src.luma.data());
    if let (Some(d), Some(s)) = (dst.rgb.as_mut(), src.rgb.as_ref()) {
        d.data_mut().copy_from_slice(s.data());
    }
}

fn copy_fg(dst: &mut ForegroundFrame, src: &ForegroundFrame) {
    dst.width = src.width;
    dst.height = src.height;
    dst.mask.copy_from_slice(&src.mask);
    dst.g.copy_from_slice(&src.g);
    dst.bbox = src.bbox;
    dst.area = src.area;
    dst.status = src.status;
}

fn work(shared: &Shared) {
    let mut g = shared.lock();
    loop {
        while g.state != State::Job && g.state != State::Quit {
            g = shared.cv.wait(g).unwrap_or_else(PoisonError::into_inner);
        }
        if g.state == State::Quit {
            return;
        }
        let Some(mut io) = g.io.take() else {
            // Cannot happen (a job always comes with its box); wait again.
            g.state = State::Idle;
            continue;
        };
        drop(g);
        let Io {
            detector,
            frame,
            fg,
            index,
            parts,
            panic,
        } = &mut *io;
        let input = DetectorInput {
            frame,
            foreground: fg,
            index: *index,
        };
        if let Err(p) = catch_unwind(AssertUnwindSafe(|| detector.detect(&input, parts))) {
            parts.clear();
            *panic = Some(p);
        }
        g = shared.lock();
        g.io = Some(io);
        g.state = State::Done;
        shared.cv.notify_all();
    }
}

impl DetectorStage {
    /// Runs `detector` on frames of `frame`'s and `fg`'s sizes (templates:
    /// only their shapes are used); on a worker thread when `threaded` and
    /// the thread starts, else inline. Allocates the worker's input copies
    /// and starts its thread; call at start-up.
    pub fn new(
        detector: SendDetector,
        threaded: bool,
        frame: &WorkingFrame,
        fg: &ForegroundFrame,
    ) -> Self {
        let name = detector.name();
        let heap = detector.heap_bytes();
        if !threaded {
            return Self::inline(detector, name, heap);
        }
        let copy_bytes = frame.luma.data().len()
            + frame.rgb.as_ref().map_or(0, |p| p.data().len())
            + fg.mask.len()
            + 2 * fg.g.len();
        let io = Box::new(Io {
            detector,
            frame: frame.clone(),
            fg: fg.clone(),
            index: 0,
            parts: FrameParts::default(),
            panic: None,
        });
        let shared = Arc::new(Shared {
            slot: Mutex::new(Slot {
                io: Some(io),
                state: State::Idle,
            }),
            cv: Condvar::new(),
        });
        let theirs = Arc::clone(&shared);
        match std::thread::Builder::new()
            .name("kinogram-detector".into())
            .spawn(move || work(&theirs))
        {
            Ok(handle) => Self {
                mode: Mode::Worker {
                    shared,
                    handle: Some(handle),
                },
                name,
                heap: heap + copy_bytes,
            },
            Err(_) => {
                // No thread: the detector comes back and runs inline.
                let io = shared.lock().io.take();
                match io {
                    Some(io) => Self::inline(io.detector, name, heap),
                    None => unreachable_detector(name),
                }
            }
        }
    }

    fn inline(detector: SendDetector, name: &'static str, heap: usize) -> Self {
        Self {
            mode: Mode::Inline {
                detector,
                parts: Box::default(),
            },
            name,
            heap,
        }
    }

    /// Whether the detector runs on its own thread.
    pub fn is_threaded(&self) -> bool {
        matches!(self.mode, Mode::Worker { .. })
    }

    /// Starts the detector on `input` (inline: runs it). Every `begin` is
    /// followed by one [`Self::finish`] before the next `begin`; the
    /// input's sizes are those given to [`Self::new`].
    pub fn begin(&mut self, input: &DetectorInput<'_>) {
        match &mut self.mode {
            Mode::Inline { detector, parts } => detector.detect(input, parts),
            Mode::Worker { shared, .. } => {
                let mut g = shared.wait_free();
                if let Some(io) = g.io.as_mut() {
                    copy_frame(&mut io.frame, input.frame);
                    copy_fg(&mut io.fg, input.foreground);
                    io.index = input.index;
                }
                g.state = State::Job;
                shared.cv.notify_all();
            }
        }
    }

    /// Waits for the parts of the last [`Self::begin`] and writes them into
    /// `out`. Raises again a panic of the detector. Without a `begin`
    /// since the last `finish`, `out` is left as it was.
    pub fn finish(&mut self, out: &mut FrameParts) {
        match &mut self.mode {
            Mode::Inline { parts, .. } => *out = **parts,
            Mode::Worker { shared, .. } => {
                let mut g = shared.wait_free();
                if g.state != State::Done {
                    return;
                }
                g.state = State::Idle;
                let panic = g.io.as_mut().and_then(|io| {
                    *out = io.parts;
                    io.panic.take()
                });
                drop(g);
                if let Some(p) = panic {
                    resume_unwind(p);
                }
            }
        }
    }

    /// Runs `f` on the detector (waiting for a running frame first).
    fn with<R>(&mut self, f: impl FnOnce(&mut SendDetector) -> R) -> Option<R> {
        match &mut self.mode {
            Mode::Inline { detector, .. } => Some(f(detector)),
            Mode::Worker { shared, .. } => {
                let mut g = shared.wait_free();
                g.io.as_mut().map(|io| f(&mut io.detector))
            }
        }
    }

    /// The detector's name.
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// Heap bytes: the detector's and the worker's input copies.
    pub fn heap_bytes(&self) -> usize {
        self.heap
    }

    /// Runs the detector on `input` now, on the calling thread (after a
    /// running frame): for calls outside the per-frame hand-off, such as
    /// the idle framing check.
    pub fn detect_now(&mut self, input: &DetectorInput<'_>, out: &mut FrameParts) {
        self.with(|d| d.detect(input, out));
    }

    /// [`PartDetector::person_beside`] of the detector, on the calling
    /// thread (after a running frame).
    pub fn person_beside(&mut self, input: &DetectorInput<'_>, followed: BBox) -> Option<bool> {
        self.with(|d| d.person_beside(input, followed)).flatten()
    }

    /// [`PartDetector::reset`] of the detector.
    pub fn reset(&mut self) {
        self.with(|d| d.reset());
    }
}

/// The worker's box went missing before its thread started: cannot happen
/// (the box is only taken by the thread); keeps the stage usable with a
/// detector that finds nothing.
fn unreachable_detector(name: &'static str) -> DetectorStage {
    struct Nothing(&'static str);
    impl PartDetector for Nothing {
        fn detect(&mut self, _: &DetectorInput<'_>, out: &mut FrameParts) {
            out.clear();
        }
        fn heap_bytes(&self) -> usize {
            0
        }
        fn name(&self) -> &'static str {
            self.0
        }
    }
    DetectorStage::inline(Box::new(Nothing(name)), name, 0)
}

impl Drop for DetectorStage {
    fn drop(&mut self) {
        if let Mode::Worker { shared, handle, .. } = &mut self.mode {
            {
                let mut g = shared.wait_free();
                g.state = State::Quit;
                shared.cv.notify_all();
            }
            if let Some(h) = handle.take() {
                let _ = h.join();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::background::BBox;
    use crate::pipeline::image::Plane;
    use crate::pipeline::landmark::{LandmarkDetector, LandmarkParams};
    use crate::pipeline::parts::{Candidate, PartType, Pt, SideHint};

    const W: usize = 96;
    const H: usize = 72;

    /// Frame `i`: a bright figure moving over a texture, and its box.
    fn frame(i: usize) -> (WorkingFrame, ForegroundFrame) {
        let mut luma = Plane::new(W, H, 1);
        let mut rgb = Plane::new(W, H, 3);
        let mut fg = ForegroundFrame::new(W, H);
        for y in 0..H {
            for x in 0..W {
                let on = (10..60).contains(&y) && (20 + i..40 + i).contains(&x);
                let v = if on {
                    200 + (y % 7) * 5
                } else {
                    40 + (x * 7 + y * 13 + i) % 50
                };
                let v = u8::try_from(v).unwrap_or(0);
                luma.data_mut()[y * W + x] = v;
                rgb.data_mut()[3 * (y * W + x)..3 * (y * W + x) + 3].copy_from_slice(&[
                    v,
                    v / 2,
                    255 - v,
                ]);
                fg.mask[y * W + x] = u8::from(on);
            }
        }
        let u = |v: usize| u16::try_from(v).unwrap_or(0);
        fg.bbox = Some(BBox {
            x0: u(20 + i),
            y0: 10,
            x1: u(40 + i),
            y1: 60,
        });
        fg.area = 50 * 20;
        (
            WorkingFrame {
                luma,
                rgb: Some(rgb),
            },
            fg,
        )
    }

    /// A stateful detector whose answer depends on every input byte.
    #[derive(Default)]
    struct Hash {
        state: u64,
        panic_at: Option<usize>,
    }

    impl PartDetector for Hash {
        fn detect(&mut self, input: &DetectorInput<'_>, out: &mut FrameParts) {
            assert_ne!(Some(input.index), self.panic_at, "planned panic");
            out.clear();
            let f = input.frame;
            let bytes = f
                .luma
                .data()
                .iter()
                .chain(f.rgb.as_ref().map_or(&[][..], |p| p.data()));
            let fg = input.foreground;
            for &b in bytes.chain(&fg.mask) {
                self.state = (self.state ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
            }
            for &g in &fg.g {
                self.state = (self.state ^ u64::from(g)).wrapping_mul(0x0100_0000_01b3);
            }
            let b = fg.bbox.map_or(0, |b| i32::from(b.x0));
            let s = self.state.to_le_bytes();
            let p = Pt::new(
                i32::from(s[0]) + b,
                i32::from(s[1]) + i32::try_from(input.index).unwrap_or(0),
            );
            out.list_mut(PartType::Head).insert(Candidate {
                proximal: p,
                distal: p,
                score: u16::from(s[2]),
                side: SideHint::Unknown,
            });
        }

        fn heap_bytes(&self) -> usize {
            0
        }

        fn name(&self) -> &'static str {
            "hash"
        }
    }

    fn run(stage: &mut DetectorStage, frames: usize) -> Vec<FrameParts> {
        (0..frames)
            .map(|i| {
                let (f, fg) = frame(i);
                stage.begin(&DetectorInput {
                    frame: &f,
                    foreground: &fg,
                    index: i,
                });
                let mut out = FrameParts::default();
                stage.finish(&mut out);
                out
            })
            .collect()
    }

    #[test]
    fn threaded_and_inline_give_the_same_parts() {
        let (f, fg) = frame(0);
        let mut inline = DetectorStage::new(Box::new(Hash::default()), false, &f, &fg);
        let mut threaded = DetectorStage::new(Box::new(Hash::default()), true, &f, &fg);
        assert!(!inline.is_threaded() && threaded.is_threaded());
        let a = run(&mut inline, 12);
        assert_eq!(a, run(&mut threaded, 12));
        assert!(
            a.windows(2).all(|w| w[0] != w[1]),
            "answers depend on the frame"
        );
        threaded.reset();
        assert_eq!(threaded.name(), "hash");
    }

    #[test]
    fn the_landmark_network_gives_the_same_parts_on_a_second_core() {
        // Presence threshold 0: every frame's landmarks become parts, so
        // the comparison covers the network's whole output and tracking.
        let params = LandmarkParams {
            min_presence: 0,
            ..LandmarkParams::default()
        };
        let (f, fg) = frame(0);
        let det = || Box::new(LandmarkDetector::new(params).expect("model"));
        let mut inline = DetectorStage::new(det(), false, &f, &fg);
        let mut threaded = DetectorStage::new(det(), true, &f, &fg);
        assert_eq!(
            inline.heap_bytes() + fg.mask.len() + 2 * fg.g.len() + W * H * 4,
            threaded.heap_bytes()
        );
        let a = run(&mut inline, 3);
        assert!(a.iter().all(|p| !p.of(PartType::Torso).is_empty()));
        assert_eq!(a, run(&mut threaded, 3));
    }

    #[test]
    fn a_panic_on_the_worker_reaches_the_caller_and_the_stage_goes_on() {
        let (f, fg) = frame(0);
        let det = Hash {
            panic_at: Some(2),
            ..Hash::default()
        };
        let mut stage = DetectorStage::new(Box::new(det), true, &f, &fg);
        let r = catch_unwind(AssertUnwindSafe(|| run(&mut stage, 4)));
        assert!(r.is_err());
        // Frames after the panic are answered again.
        let (f3, fg3) = frame(3);
        stage.begin(&DetectorInput {
            frame: &f3,
            foreground: &fg3,
            index: 3,
        });
        let mut out = FrameParts::default();
        stage.finish(&mut out);
        assert_eq!(out.of(PartType::Head).len(), 1);
    }
}
