//! Bad input through the `kinogram-sim` binary: each case is a one-line error
//! naming the input and the problem, exit status 2, and no panic.

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::Command;

fn sim(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_kinogram-sim"))
        .args(args)
        .output()
        .expect("the binary runs");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    (out.status.code().unwrap_or(-1), stderr)
}

/// Asserts exit 2 with a single stderr line that contains every `needle`.
fn assert_bad(args: &[&str], needles: &[&str]) {
    let (code, err) = sim(args);
    assert_eq!(code, 2, "{args:?}: exit {code}, stderr {err:?}");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err:?}");
    assert!(!err.contains("panicked"), "{args:?}: {err:?}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: {err:?} lacks {n:?}");
    }
}

fn write_png(path: &Path, w: u32, h: u32) {
    image::GrayImage::from_pixel(w, h, image::Luma([90]))
        .save(path)
        .unwrap();
}

#[test]
fn missing_input_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    assert_bad(
        &[
            "run",
            "/nonexistent/clip.y4m",
            "--out",
            out.to_str().unwrap(),
        ],
        &["/nonexistent/clip.y4m", "no such file"],
    );
}

#[test]
fn folder_without_images() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("notes.txt"), "x").unwrap();
    let out = dir.path().join("out");
    let d = dir.path().to_str().unwrap();
    assert_bad(
        &["run", d, "--out", out.to_str().unwrap()],
        &[d, "no images"],
    );
}

#[test]
fn images_of_different_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    write_png(&frames.join("000000.png"), 32, 24);
    write_png(&frames.join("000001.png"), 32, 20);
    let out = dir.path().join("out");
    assert_bad(
        &[
            "run",
            frames.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &["000001.png", "32x20"],
    );
}

#[test]
fn y4m_with_bad_header() {
    let dir = tempfile::tempdir().unwrap();
    let clip = dir.path().join("bad.y4m");
    std::fs::write(&clip, b"YUV4MPEG2 Wx H4 F25:1\nFRAME\n").unwrap();
    let out = dir.path().join("out");
    assert_bad(
        &[
            "run",
            clip.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &["bad.y4m", "byte"],
    );
}

#[test]
fn y4m_with_zero_frames() {
    let dir = tempfile::tempdir().unwrap();
    let clip = dir.path().join("empty.y4m");
    std::fs::write(&clip, b"YUV4MPEG2 W4 H4 F25:1 Cmono\n").unwrap();
    let out = dir.path().join("out");
    assert_bad(
        &[
            "run",
            clip.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &["empty.y4m", "no frames"],
    );
}

#[test]
fn y4m_with_truncated_last_frame() {
    let dir = tempfile::tempdir().unwrap();
    let clip = dir.path().join("cut.y4m");
    let mut bytes = b"YUV4MPEG2 W4 H4 F25:1 Cmono\n".to_vec();
    bytes.extend_from_slice(b"FRAME\n");
    bytes.extend_from_slice(&[7; 16]);
    bytes.extend_from_slice(b"FRAME\n");
    bytes.extend_from_slice(&[7; 5]);
    std::fs::write(&clip, bytes).unwrap();
    let out = dir.path().join("out");
    assert_bad(
        &[
            "run",
            clip.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &["cut.y4m", "byte", "truncated"],
    );
}

#[test]
fn unknown_exercise_and_odd_size() {
    let dir = tempfile::tempdir().unwrap();
    let clip = dir.path().join("c.y4m");
    let truth = dir.path().join("t.json");
    let (c, t) = (clip.to_str().unwrap(), truth.to_str().unwrap());
    assert_bad(
        &["synth", "--exercise", "moonwalk", "--out", c, "--truth", t],
        &["moonwalk"],
    );
    assert_bad(
        &["synth", "--size", "321x240", "--out", c, "--truth", t],
        &["321x240", "even"],
    );
}

#[test]
fn eval_with_missing_report() {
    assert_bad(
        &[
            "eval",
            "/nonexistent/report.json",
            "/nonexistent/truth.json",
        ],
        &["/nonexistent/report.json"],
    );
}

#[test]
fn unknown_model_and_detector() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    assert_bad(
        &["run", "clip.y4m", "--out", out, "--model", "heavy"],
        &["--model", "heavy", "lite or full"],
    );
    assert_bad(
        &["run", "clip.y4m", "--out", out, "--detector", "psychic"],
        &["--detector", "psychic", "both"],
    );
}
