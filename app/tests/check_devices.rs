//! The board binary's `--check-devices`: one line per device, status 1 when
//! any configured device fails (no device exists here), 2 for usage errors
//! and bad board files.

#![allow(clippy::unwrap_used)]

use std::process::Command;

fn kinogram(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_kinogram"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .unwrap();
    (
        out.status.code().unwrap(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn missing_devices_are_each_reported() {
    let (code, out, _) = kinogram(&["--board", "board-configs/rpi4-uvc.toml", "--check-devices"]);
    assert_eq!(code, 1, "{out}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 5, "{out}");
    assert!(
        lines[0].starts_with("FAILED  camera (/dev/video0): "),
        "{out}"
    );
    assert!(
        lines[1].starts_with("FAILED  button (gpiochip0 line 17): "),
        "{out}"
    );
    assert!(
        lines[3].starts_with("FAILED  display (/dev/serial0): "),
        "{out}"
    );
    assert!(
        lines[4].starts_with("FAILED  printer (/dev/ttyUSB0): "),
        "{out}"
    );
}

#[test]
fn sim_board_has_no_real_devices() {
    let (code, out, _) = kinogram(&["--check-devices", "--board", "board-configs/sim.toml"]);
    assert_eq!(code, 1, "{out}");
    assert!(out.contains("FAILED  camera"), "{out}");
    assert!(out.contains("ok      button (-): none configured"), "{out}");
    assert!(
        out.contains("ok      display (-): no panel port configured"),
        "{out}"
    );
}

#[test]
fn a_run_without_devices_fails_and_bad_input_exits_2() {
    // The sim board names no real camera: the firmware cannot start (exit
    // 1, so systemd would try again) and says which device failed.
    let (code, _, err) = kinogram(&["--board", "board-configs/sim.toml"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("kinogram: camera"), "{err}");
    let (code, _, err) = kinogram(&["--board"]);
    assert_eq!(code, 2);
    assert!(err.starts_with("usage:"), "{err}");
    let (code, _, err) = kinogram(&["--board", "board-configs/none.toml"]);
    assert_eq!(code, 2);
    assert!(err.contains("board-configs/none.toml"), "{err}");
}
