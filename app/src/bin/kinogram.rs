//! The board binary: `kinogram --board board-configs/X.toml [--check-devices]`.
//!
//! It validates the board configuration. Running `kinogram::firmware` on
//! the real devices (`kinogram::devices`) is not wired yet: without
//! `--check-devices` the binary says so and exits with status 2 rather than
//! pretending to run. With `--check-devices` it opens every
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
    eprintln!(
        "kinogram: board {:?} configured ({} MiB budget); this binary does not run the firmware on real devices yet \
         (`--check-devices` tests the hardware)",
        cfg.name,
        cfg.memory_budget_bytes >> 20
    );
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
