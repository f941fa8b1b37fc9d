//! `kinogram-sim export` and `kinogram-sim prune` through the binary: the
//! same code as the board, and bad values with exit status 2 and one line
//! naming the option.

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::Command;

use kinogram::firmware::archive::Archive;
use kinogram::firmware::clock::parse_utc;

fn sim(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_kinogram-sim"))
        .args(args)
        .output()
        .expect("the binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn assert_bad(args: &[&str], needles: &[&str]) {
    let (code, _, err) = sim(args);
    assert_eq!(code, 2, "{args:?}: exit {code}, stderr {err:?}");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err:?}");
    assert!(!err.contains("panicked"), "{args:?}: {err:?}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: {err:?} lacks {n:?}");
    }
}

fn files(n: u8) -> Vec<(String, Vec<u8>)> {
    vec![
        ("report.json".into(), vec![b'{', n, b'}']),
        ("card-01.png".into(), vec![n; 5000]),
    ]
}

/// An archive with sessions recorded `ages` days before 2026-12-13 09:30.
fn archive(dir: &Path, ages: &[i64]) {
    let now = parse_utc("2026-12-13 09:30").unwrap();
    let (mut a, _) = Archive::open(dir).unwrap();
    for (i, age) in ages.iter().enumerate() {
        a.write_session_at("", Some(now - age * 86_400), &files(i as u8))
            .unwrap();
    }
}

#[test]
fn export_copies_verifies_and_marks() {
    let tmp = tempfile::tempdir().unwrap();
    let arch = tmp.path().join("archive");
    archive(&arch, &[1, 2, 3]);
    let to = tmp.path().join("stick/kinogram-export");
    let (a, t) = (arch.to_str().unwrap(), to.to_str().unwrap());
    let (code, out, err) = sim(&["export", "--archive", a, "--to", t]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("3 session(s) copied and verified"), "{out}");
    assert!(to.join("session-0002/SHA256SUMS").is_file());
    let (code, out, _) = sim(&["export", "--archive", a, "--to", t]);
    assert_eq!(code, 0);
    assert!(out.contains(": 0 session(s) copied"), "{out}");
    assert_bad(
        &["export", "--archive", "/nonexistent/archive", "--to", t],
        &["/nonexistent/archive", "no such archive folder"],
    );
}

#[test]
fn prune_deletes_old_sessions_at_the_given_time() {
    let tmp = tempfile::tempdir().unwrap();
    let arch = tmp.path().join("archive");
    archive(&arch, &[40, 10, 31]);
    let a = arch.to_str().unwrap();
    let (code, out, err) = sim(&[
        "prune",
        "--archive",
        a,
        "--older-than",
        "30",
        "--now",
        "2026-12-13 09:30",
    ]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 3, "{out}");
    assert!(
        lines[0].starts_with("retention: deleted session-0001 (recorded 2026-11-03"),
        "{out}"
    );
    assert!(
        lines[1].starts_with("retention: deleted session-0003"),
        "{out}"
    );
    assert!(
        lines[2].ends_with("2 session(s) deleted, 1 kept (older than 30 days)"),
        "{out}"
    );
    let (left, _) = Archive::open(&arch).unwrap();
    let names: Vec<u32> = left.sessions().unwrap().iter().map(|s| s.number).collect();
    assert_eq!(names, [2]);
}

#[test]
fn prune_rejects_bad_periods_with_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let arch = tmp.path().join("archive");
    archive(&arch, &[400]);
    let a = arch.to_str().unwrap();
    assert_bad(
        &["prune", "--archive", a, "--older-than", "-1"],
        &["--older-than", "at least 1 day, not -1"],
    );
    assert_bad(
        &["prune", "--archive", a, "--older-than", "0"],
        &["--older-than", "at least 1 day, not 0"],
    );
    assert_bad(
        &["prune", "--archive", a, "--older-than", "a week"],
        &["--older-than", "not a whole number of days"],
    );
    assert_bad(
        &[
            "prune",
            "--archive",
            a,
            "--older-than",
            "3",
            "--now",
            "soon",
        ],
        &["--now", "not YYYY-MM-DD"],
    );
    assert_bad(
        &["prune", "--archive", "/nonexistent/a", "--older-than", "3"],
        &["/nonexistent/a", "no such archive folder"],
    );
    // Nothing was deleted by any of them.
    let (left, _) = Archive::open(&arch).unwrap();
    assert_eq!(left.sessions().unwrap().len(), 1);
}
