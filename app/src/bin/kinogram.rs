//! The board binary: `kinogram --board board-configs/X.toml [--check-devices]`.
//!
//! It validates the board configuration, opens the real devices
//! (`kinogram::devices`) and runs the appliance (`kinogram::firmware`) on
//! them until it is stopped; it tells systemd when it is ready and pings
//! the watchdog from the loop, so a hung process is restarted. A device
//! that cannot be opened at start is an error (exit status 1; systemd
//! tries again). With `--check-devices` it opens every
//! device the board file names — camera (and reads one frame), button,
//! LED (one blink), e-paper panel (handshake), printer — prints one line
//! per device, and exits 0 when all of them work, 1 otherwise: the first
//! thing to run on a new board (see `deploy/README.md`).

use std::path::PathBuf;
use std::process::ExitCode;

use kinogram::config::BoardConfig;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (board, check) = match args.as_slice() {
        [flag, path] if flag == "--board" => (PathBuf::from(path), false),
        [flag, path, c] | [c, flag, path] if flag == "--board" && c == "--check-devices" => {
            (PathBuf::from(path), true)
        }
        _ => {
            eprintln!("usage: kinogram --board board-configs/BOARD.toml [--check-devices]");
            return ExitCode::from(2);
        }
    };
    let cfg = match BoardConfig::load(&board) {
        Ok(cfg) => cfg,
        Err(e) => {
            eprintln!("kinogram: {e}");
            return ExitCode::from(2);
        }
    };
    if check {
        return check_devices(&cfg);
    }
    run_board(&cfg)
}

#[global_allocator]
static ALLOC: cap::Cap<std::alloc::System> = cap::Cap::new(std::alloc::System, usize::MAX);

/// The board's clock, LED and watchdog.
#[cfg(feature = "board")]
struct BoardPlatform {
    led: Option<kinogram_hal::linux::gpio::CdevLed>,
    watchdog: Option<kinogram::devices::Watchdog>,
    last_ping_us: u64,
    /// The RTC the board file trusts (`[clock] rtc`), by sysfs name.
    rtc: Option<String>,
}

#[cfg(feature = "board")]
impl BoardPlatform {
    /// The system clock, when the kernel says NTP synchronised it or it
    /// agrees with the trusted RTC (`kinogram::firmware::clock`).
    fn trusted_unix_s(&self) -> Option<i64> {
        use kinogram::firmware::clock::{read_rtc, trusted_time, ClockReading};
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .ok()?;
        let system_unix_s = i64::try_from(now.as_secs()).ok()?;
        let kernel_synchronised = kinogram::devices::kernel_clock_synchronised().unwrap_or(false);
        // The RTC is read only when the kernel does not vouch already.
        let rtc_unix_s = match (&self.rtc, kernel_synchronised) {
            (Some(name), false) => read_rtc(std::path::Path::new("/sys/class/rtc"), name).ok(),
            _ => None,
        };
        trusted_time(&ClockReading {
            system_unix_s,
            kernel_synchronised,
            rtc_unix_s,
        })
        .map(|(t, _)| t)
    }
}

#[cfg(feature = "board")]
impl kinogram::firmware::Platform for BoardPlatform {
    fn now_us(&self) -> u64 {
        // CLOCK_MONOTONIC: the clock of the V4L2 frames and the GPIO edges.
        let t = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
        u64::try_from(t.tv_sec).unwrap_or(0) * 1_000_000
            + u64::try_from(t.tv_nsec).unwrap_or(0) / 1000
    }

    fn sleep_us(&mut self, us: u64) {
        std::thread::sleep(std::time::Duration::from_micros(us));
    }

    fn peak_heap_bytes(&self) -> u64 {
        ALLOC.max_allocated() as u64
    }

    fn wall_time(&self) -> Option<String> {
        // A board without a synchronised clock or a trusted RTC says "time
        // unknown".
        self.trusted_unix_s()
            .and_then(kinogram::firmware::clock::format_utc)
    }

    fn unix_time_s(&self) -> Option<i64> {
        self.trusted_unix_s()
    }

    fn set_recording(&mut self, on: bool) {
        if let Some(led) = self.led.as_mut() {
            if let Err(e) = led.set(on) {
                eprintln!("kinogram: led: {e}");
            }
        }
    }

    fn alive(&mut self) {
        let Some(w) = self.watchdog.as_ref() else {
            return;
        };
        let now = self.now_us();
        let every = w.interval().map_or(u64::MAX, |d| d.as_micros() as u64 / 2);
        if now.saturating_sub(self.last_ping_us) >= every {
            self.last_ping_us = now;
            let _ = w.ping();
        }
    }
}

#[cfg(feature = "board")]
fn run_board(cfg: &BoardConfig) -> ExitCode {
    use kinogram::devices;
    use kinogram::firmware::present::CardPresenter;
    use kinogram::firmware::{Devices, Firmware};

    let fail = |what: &str, e: &dyn std::fmt::Display| {
        eprintln!("kinogram: {what}: {e}");
        ExitCode::from(1)
    };
    let camera = match devices::open_camera(cfg) {
        Ok(c) => c,
        Err(e) => return fail("camera", &e),
    };
    let button = match devices::open_button(cfg) {
        Ok(Some(b)) => b,
        Ok(None) => return fail("button", &"the board file names no button line"),
        Err(e) => return fail("button", &e),
    };
    let led = match devices::open_led(cfg) {
        Ok(l) => l,
        Err(e) => return fail("led", &e),
    };
    let display = match devices::open_panel(cfg) {
        Ok(Some(d)) => d,
        Ok(None) => return fail("display", &"the board file names no panel port"),
        Err(e) => return fail("display", &e),
    };
    let printer = match devices::open_printer(cfg) {
        Ok(p) => p,
        Err(e) => return fail("printer", &e),
    };
    let detector: Option<kinogram::recorder::BoxedDetector> =
        match kinogram::pipeline::landmark::LandmarkDetector::new(
            kinogram::pipeline::landmark::LandmarkParams {
                net: cfg.landmark.model.net(),
                ..Default::default()
            },
        ) {
            Ok(d) => Some(Box::new(d)),
            Err(e) => {
                eprintln!("kinogram: landmark model: {e}; the classical detector takes over");
                None
            }
        };
    let watchdog = devices::Watchdog::from_env();
    let platform = BoardPlatform {
        led,
        watchdog,
        last_ping_us: 0,
        rtc: cfg.clock.rtc_name().map(str::to_string),
    };
    let fw = match Firmware::new(
        cfg,
        Devices {
            camera,
            button,
            display,
            printer,
        },
        &cfg.storage.folder,
        detector,
        platform,
        CardPresenter::new(true),
    ) {
        Ok(fw) => fw,
        Err(e) => return fail("start", &e),
    };
    if let Some(w) = devices::Watchdog::from_env() {
        let _ = w.ready();
    }
    let outcome = fw.run();
    eprintln!(
        "kinogram: the camera stream ended after {} session(s)",
        outcome.archived
    );
    ExitCode::from(1)
}

#[cfg(not(feature = "board"))]
fn run_board(_cfg: &BoardConfig) -> ExitCode {
    eprintln!("kinogram: built without the `board` feature: no device drivers");
    ExitCode::from(2)
}

#[cfg(feature = "board")]
fn check_devices(cfg: &BoardConfig) -> ExitCode {
    use kinogram::devices;
    use kinogram_hal::{CardPrinter, FrameBuf, FrameSource};

    let mut ok = true;
    let mut report = |name: &str, r: Result<String, String>| match r {
        Ok(m) => println!("ok      {name}: {m}"),
        Err(m) => {
            ok = false;
            println!("FAILED  {name}: {m}");
        }
    };
    let line = |l: Option<kinogram::config::GpioLine>| {
        l.map(|l| match (l.line_name, l.chip, l.line) {
            (Some(n), _, _) => n,
            (None, Some(c), Some(o)) => format!("{c} line {o}"),
            _ => "?".into(),
        })
        .unwrap_or_else(|| "-".into())
    };
    let camera = match cfg.camera.backend {
        kinogram::config::CameraBackend::Libcamera => {
            format!("libcamera #{}", cfg.camera.libcamera_index())
        }
        _ => cfg.camera.v4l2_device().to_string(),
    };
    let printer = cfg
        .printer
        .as_ref()
        .and_then(|p| p.lp_device.clone().or(p.port.clone()))
        .unwrap_or_else(|| "-".into());
    report(
        &format!("camera ({camera})"),
        devices::open_camera(cfg)
            .map_err(|e| e.to_string())
            .and_then(|mut cam| {
                let f = cam.format();
                let mut buf = FrameBuf::new(f);
                match cam.read_frame(&mut buf) {
                    Ok(Some(i)) => Ok(format!(
                        "{}x{} {:?} at {}/{} fps, first frame at {} us",
                        f.width, f.height, f.pixel, f.fps.num, f.fps.den, i.timestamp_us
                    )),
                    Ok(None) => Err("stream ended".into()),
                    Err(e) => Err(e.to_string()),
                }
            }),
    );
    report(
        &format!("button ({})", line(cfg.button.gpio())),
        match devices::open_button(cfg) {
            Ok(Some(_)) => Ok("line requested".into()),
            Ok(None) => Ok("none configured".into()),
            Err(e) => Err(e.to_string()),
        },
    );
    report(
        &format!("led ({})", line(cfg.led.clone())),
        match devices::open_led(cfg) {
            Ok(Some(mut led)) => led
                .set(true)
                .and_then(|()| {
                    std::thread::sleep(std::time::Duration::from_millis(300));
                    led.set(false)
                })
                .map(|()| "blinked".into())
                .map_err(|e| e.to_string()),
            Ok(None) => Ok("none configured".into()),
            Err(e) => Err(e.to_string()),
        },
    );
    report(
        &format!("display ({})", cfg.display.port.as_deref().unwrap_or("-")),
        match devices::open_panel(cfg) {
            Ok(Some(mut p)) => p
                .handshake()
                .map(|()| "panel answered OK".into())
                .map_err(|e| e.to_string()),
            Ok(None) => Ok("no panel port configured".into()),
            Err(e) => Err(e.to_string()),
        },
    );
    report(
        &format!("printer ({printer})"),
        match devices::open_printer(cfg) {
            Ok(Some(p)) => Ok(format!("opened, {} dots wide", p.width_dots())),
            Ok(None) => Ok("none configured".into()),
            Err(e) => Err(e.to_string()),
        },
    );
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

#[cfg(not(feature = "board"))]
fn check_devices(_cfg: &BoardConfig) -> ExitCode {
    eprintln!("kinogram: built without the `board` feature: no device drivers");
    ExitCode::from(2)
}
