//! Power-safety of the session archive: a child process writes sessions
//! in a loop and is killed (SIGKILL) at a random moment, 200 times; after
//! each kill the archive is reopened as the device does at start-up, and
//! every session in it must be complete (every file of its manifest, at
//! its length, with the content the writer gave it), none that had been
//! reported written may be missing, and the leftovers must be settled.
//!
//! The test binary re-runs itself as the child (`KINOGRAM_CRASH_CHILD`
//! names the storage folder); it has no libtest harness so that it owns
//! `main`.

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use kinogram::firmware::archive::{Archive, Manifest};

const TRIALS: u32 = 200;

/// The files of session `n`: sizes and bytes follow from `n`, so a reader
/// can check the content as well as the length.
fn files_of(n: u32) -> Vec<(String, Vec<u8>)> {
    let byte = u8::try_from(n % 251).unwrap();
    vec![
        (
            "report.json".into(),
            format!("{{\"session\": {n}}}").into_bytes(),
        ),
        (
            "card-01.png".into(),
            vec![byte; 20_000 + (n as usize % 7) * 3000],
        ),
        ("card-02.png".into(), vec![byte.wrapping_add(1); 50_000]),
        ("print-01.pbm".into(), vec![byte.wrapping_add(2); 29_000]),
    ]
}

fn child(root: &Path) {
    let (mut archive, _) = Archive::open(root).unwrap();
    loop {
        let n = archive.next_number();
        let dir = archive.write_session("", &files_of(n)).unwrap();
        // The parent counts only sessions reported here as written.
        println!("{} {}", dir.number, dir.path.display());
    }
}

fn check(root: &Path, reported: &[u32]) -> usize {
    let (archive, _) = Archive::open(root).unwrap();
    let sessions = archive.sessions().unwrap();
    for s in &sessions {
        let text = std::fs::read(s.path.join("session.json")).unwrap();
        let m: Manifest = serde_json::from_slice(&text).unwrap();
        assert_eq!(m.session, s.number);
        let want = files_of(s.number);
        assert_eq!(m.files.len(), want.len(), "{}", s.path.display());
        for (name, bytes) in &want {
            let got = std::fs::read(s.path.join(name)).unwrap();
            assert_eq!(&got, bytes, "{} / {name}", s.path.display());
        }
    }
    let numbers: Vec<u32> = sessions.iter().map(|s| s.number).collect();
    for r in reported {
        assert!(
            numbers.contains(r),
            "session {r} was reported written and is gone"
        );
    }
    let leftovers = std::fs::read_dir(root)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with('.')
        })
        .count();
    assert_eq!(leftovers, 0, "partial folders left after start-up");
    sessions.len()
}

fn main() {
    if let Some(root) = std::env::var_os("KINOGRAM_CRASH_CHILD") {
        child(Path::new(&root));
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("archive");
    let exe = std::env::current_exe().unwrap();
    let mut reported: Vec<u32> = Vec::new();
    // A fixed LCG: the kill moments differ from trial to trial but not
    // from run to run.
    let mut seed: u64 = 0x2545_F491_4F6C_DD1D;
    let (mut recovered_runs, mut total) = (0, 0);
    for trial in 0..TRIALS {
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
        let delay_us = 2_000 + (seed >> 33) % 40_000;
        let mut c = Command::new(&exe)
            .env("KINOGRAM_CRASH_CHILD", &root)
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let stdout = c.stdout.take().unwrap();
        std::thread::sleep(Duration::from_micros(delay_us));
        c.kill().unwrap();
        c.wait().unwrap();
        for line in BufReader::new(stdout).lines() {
            let line = line.unwrap();
            if let Some((n, _)) = line.split_once(' ') {
                reported.push(n.parse().unwrap());
            }
        }
        let partial_before = std::fs::read_dir(&root)
            .map(|d| {
                d.filter(|e| {
                    e.as_ref()
                        .unwrap()
                        .file_name()
                        .to_string_lossy()
                        .starts_with('.')
                })
                .count()
            })
            .unwrap_or(0);
        if partial_before > 0 {
            recovered_runs += 1;
        }
        total = check(&root, &reported);
        if trial % 50 == 49 {
            eprintln!(
                "trial {}: {total} sessions intact, {recovered_runs} kills left a partial folder",
                trial + 1
            );
        }
    }
    assert!(total > 0, "the child never finished a session");
    assert!(
        recovered_runs > 0,
        "no kill landed inside a write: the test proves nothing"
    );
    eprintln!("test archive_survives_200_kills ... ok ({total} sessions, {recovered_runs} kills mid-write)");
}
