//! Back-to-back sessions do not grow the heap: 200 sessions in one run of
//! the appliance on a looping synthetic clip. A test binary of its own
//! without the libtest harness: the heap counters are process-wide, and
//! the harness's capture of standard error (where the firmware logs) would
//! itself grow the heap.

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

mod common;

use common::Names;
use kinogram::report::Report;
use kinogram_hal::error::ErrorType;
use kinogram_hal::{FrameBuf, FrameFormat, FrameInfo, FrameSource};
use kinogram_sim::device::run_device;
use kinogram_sim::run::sim_board;
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};
use kinogram_sim::SimError;

/// A camera that plays a pre-rendered clip over and over, with the time
/// running on, for `total` frames.
struct Looping {
    frames: Vec<FrameBuf>,
    format: FrameFormat,
    next: u64,
    total: u64,
}

impl ErrorType for Looping {
    type Error = SimError;
}

impl FrameSource for Looping {
    fn format(&self) -> FrameFormat {
        self.format
    }

    fn read_frame(&mut self, buf: &mut FrameBuf) -> Result<Option<FrameInfo>, SimError> {
        if self.next >= self.total {
            return Ok(None);
        }
        let i = usize::try_from(self.next).unwrap() % self.frames.len();
        buf.luma.copy_from_slice(&self.frames[i].luma);
        buf.rgb.copy_from_slice(&self.frames[i].rgb);
        let info = FrameInfo {
            index: self.next,
            timestamp_us: self.next * 40_000,
        };
        self.next += 1;
        Ok(Some(info))
    }
}

fn main() {
    two_hundred_sessions_keep_the_heap_peak();
    eprintln!("test two_hundred_sessions_keep_the_heap_peak ... ok");
}

fn two_hundred_sessions_keep_the_heap_peak() {
    let mut scene = SyntheticScene::new(&SynthOptions {
        exercises: parse_exercises("arm-raise").unwrap(),
        reps: 1,
        width: 160,
        height: 120,
        ..SynthOptions::default()
    })
    .unwrap();
    let format = scene.format();
    let mut frames = Vec::new();
    let mut buf = FrameBuf::new(format);
    while scene.read_frame(&mut buf).unwrap().is_some() {
        frames.push(buf.clone());
    }
    // Each session: start at t, stop at t + 1.2 s, leave the card at
    // t + 2 s; the next starts 3 s after the last.
    let sessions = 200u64;
    let script: Vec<String> = (0..sessions)
        .flat_map(|i| {
            let t = 1.0 + 3.0 * i as f64;
            [t, t + 1.2, t + 2.0].map(|x| format!("press@{x:.1}"))
        })
        .collect();
    let total = (3 * sessions + 2) * 25;
    let camera = Looping {
        frames,
        format,
        next: 0,
        total,
    };
    let out = tempfile::tempdir().unwrap();
    let outcome = run_device(
        &sim_board(),
        camera,
        &script.join(","),
        out.path(),
        None,
        None,
        Names::fixed_cards(1),
    )
    .unwrap();
    assert_eq!(outcome.archived, 200, "{:?}", outcome.log);
    let peak = |n: usize| -> u64 {
        let dir = out
            .path()
            .join(format!("archive/session-{n:04}/report.json"));
        let r: Report = serde_json::from_slice(&std::fs::read(dir).unwrap()).unwrap();
        r.memory.peak_heap_bytes
    };
    // The in-memory log and the list of recent sessions are bounded
    // (firmware::LOG_LINES, RECENT_SESSIONS) and full after about 90
    // sessions; from then on nothing may grow but the log lines themselves,
    // whose time stamps gain a digit now and then (measured: 32 to 386 B
    // from session 100 to 200), and the moment the display thread drops a
    // replaced screen, which depends on thread timing (measured: the peak
    // at session 200 was 0 or 1,380 B above session 100's, flat at every
    // tenth session in between). A leak of 41 B a session exceeds the
    // 4 KiB allowed.
    for n in [1, 20, 100, 150, 200] {
        eprintln!("heap peak after session {n}: {} B", peak(n));
    }
    let (early, late) = (peak(100), peak(200));
    assert!(
        late <= early + 4096,
        "the heap peak grew from {early} to {late} bytes"
    );
    assert!(late <= sim_board().memory_budget_bytes);
}
