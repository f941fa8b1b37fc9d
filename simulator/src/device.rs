//! `kinogram-sim device`: the whole appliance ([`kinogram::firmware`]) on
//! simulated devices — a clip as the camera, a scripted button, a PNG panel
//! (every screen it shows lands in `OUT/display/`), a PNG printer
//! (`OUT/prints/`) and the session archive in `OUT/archive/`. With
//! `--qr CODE@TIME` the camera is wrapped in a
//! [`crate::qrscene::QrScene`], which holds a patient card up to it.
//!
//! Time is simulated: the [`SimClock`] follows the frames' timestamps and
//! the button script reads it, so the clip plays in accelerated time and a
//! run is reproducible to the microsecond.

use std::path::{Path, PathBuf};

use kinogram::config::BoardConfig;
use kinogram::firmware::{Devices, Firmware, Outcome, Platform, Presenter};
use kinogram::recorder::BoxedDetector;
use kinogram_hal::display::Size;
use kinogram_hal::FrameSource;

use crate::button::{ScriptedButton, SimClock};
use crate::display::PngDisplay;
use crate::error::SimError;
use crate::heap;
use crate::printer::PngPrinter;

/// Time and memory of the simulator.
#[derive(Debug, Clone)]
pub struct SimPlatform {
    clock: SimClock,
    time: Option<String>,
    unix_at_zero: Option<i64>,
}

impl SimPlatform {
    /// A platform on `clock`; `time` is the wall time cards show (`None`:
    /// a board without a synchronised clock). When `time` is a date
    /// (`2026-12-13 09:30`, see [`kinogram::firmware::clock::parse_utc`])
    /// it is also the trusted Unix time at the clock's zero, which then runs
    /// on with the simulated clock.
    pub fn new(clock: SimClock, time: Option<String>) -> Self {
        let unix_at_zero = time
            .as_deref()
            .and_then(kinogram::firmware::clock::parse_utc);
        Self {
            clock,
            time,
            unix_at_zero,
        }
    }
}

impl Platform for SimPlatform {
    fn now_us(&self) -> u64 {
        self.clock.now_us()
    }

    fn sleep_us(&mut self, us: u64) {
        self.clock.advance_us(us);
    }

    fn peak_heap_bytes(&self) -> u64 {
        heap::peak_bytes()
    }

    fn wall_time(&self) -> Option<String> {
        self.time.clone()
    }

    fn unix_time_s(&self) -> Option<i64> {
        let secs = i64::try_from(self.clock.now_us() / 1_000_000).ok()?;
        Some(self.unix_at_zero? + secs)
    }
}

/// Where a simulated device run leaves its outputs.
#[derive(Debug, Clone)]
pub struct DeviceDirs {
    /// Every screen the panel showed, `screen-NNN.png`.
    pub display: PathBuf,
    /// Every print, as PNG.
    pub prints: PathBuf,
    /// The session archive.
    pub archive: PathBuf,
}

impl DeviceDirs {
    /// The standard layout under `out`.
    pub fn under(out: &Path) -> Self {
        Self {
            display: out.join("display"),
            prints: out.join("prints"),
            archive: out.join("archive"),
        }
    }
}

/// Runs the appliance over `camera` with the button `script` until the clip
/// has ended and the device is idle again.
pub fn run_device<S, Q>(
    board: &BoardConfig,
    camera: S,
    script: &str,
    out: &Path,
    detector: Option<BoxedDetector>,
    time: Option<String>,
    presenter: Q,
) -> Result<Outcome, SimError>
where
    S: FrameSource,
    Q: Presenter,
{
    let clock = SimClock::new();
    let button = ScriptedButton::parse(script, clock.clone())?;
    let dirs = DeviceDirs::under(out);
    let size = Size {
        width: board.display.width,
        height: board.display.height,
    };
    let devices = Devices {
        camera,
        button,
        display: PngDisplay::new(size, &dirs.display),
        printer: board
            .printer
            .as_ref()
            .map(|p| PngPrinter::new(p.width_dots, &dirs.prints)),
    };
    let fw = Firmware::new(
        board,
        devices,
        &dirs.archive,
        detector,
        SimPlatform::new(clock, time),
        presenter,
    )
    .map_err(|e| SimError::format(dirs.archive.display(), e.to_string()))?;
    Ok(fw.run())
}
