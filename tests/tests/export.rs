//! Export to a USB stick and retention, end to end
//! (`kinogram::firmware::export`, `kinogram::firmware::retention`):
//!
//! - 100 sessions are copied and verified (prints the time and bytes:
//!   `cargo test --release -p kinogram-tests --test export -- --nocapture hundred`);
//! - a stick pulled out at every operation and inside file writes, or
//!   whose folder vanishes (unmounted), leaves nothing on it that claims to
//!   be complete, marks nothing it did not verify, and the next export
//!   completes;
//! - a read-only and a full stick are reported and mark nothing (these two
//!   need to mount a tmpfs when running as root, as on CI; elsewhere the
//!   read-only case uses folder permissions and the full case is skipped);
//! - the firmware prunes at start-up and exports when the folder appears;
//!   a press during an export starts recording at once, and the export
//!   resumes after it.

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

mod common;

use std::collections::BTreeSet;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use kinogram::firmware::archive::{sha256_hex, Archive, EXPORTED, MANIFEST};
use kinogram::firmware::export::{export_all, ExportError, MountedStick, Stick, SUMS};

/// A few KiB of bytes that do not compress, different per seed.
fn noise(seed: u32, len: usize) -> Vec<u8> {
    let mut x = seed.wrapping_mul(2_654_435_761) | 1;
    (0..len)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            (x >> 24) as u8
        })
        .collect()
}

/// A session shaped like the board's: report, numbers, three cards, a
/// print; `scale` scales the cards.
fn session_files(n: u32, scale: usize) -> Vec<(String, Vec<u8>)> {
    vec![
        ("report.json".into(), noise(n, 20_000)),
        ("numbers.csv".into(), noise(n + 1, 2_000)),
        ("card-01.png".into(), noise(n + 2, 60 * scale)),
        ("card-02.png".into(), noise(n + 3, 50 * scale)),
        ("card-03.png".into(), noise(n + 4, 40 * scale)),
        ("print-01.pbm".into(), noise(n + 5, 30 * scale)),
    ]
}

fn archive_of(root: &Path, n: u32, scale: usize) -> Archive {
    let (mut a, _) = Archive::open(root).unwrap();
    for i in 0..n {
        a.write_session_at(
            "",
            Some(1_797_000_000 + i64::from(i)),
            &session_files(i, scale),
        )
        .unwrap();
    }
    a
}

/// Checks the stick folder: every folder not named `.partial-…` is a
/// complete, verified session (its SHA256SUMS lists exactly its other
/// files, each matching, and its manifest's files are all there); every
/// session the archive marks exported has such a copy. Returns the
/// complete copies.
fn check_stick(dest: &Path, archive: &Archive) -> BTreeSet<String> {
    let mut complete = BTreeSet::new();
    if dest.is_dir() {
        for e in fs::read_dir(dest).unwrap() {
            let e = e.unwrap();
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with(".partial-") {
                continue;
            }
            let dir = e.path();
            let sums = fs::read_to_string(dir.join(SUMS))
                .unwrap_or_else(|_| panic!("{name} looks complete but has no {SUMS}"));
            let mut listed = BTreeSet::new();
            for line in sums.lines() {
                let (hash, file) = line.split_once("  ").unwrap();
                let bytes = fs::read(dir.join(file))
                    .unwrap_or_else(|_| panic!("{name}/{file} listed but missing"));
                assert_eq!(hash, sha256_hex(&bytes), "{name}/{file} differs");
                listed.insert(file.to_string());
            }
            let on_disk: BTreeSet<String> = fs::read_dir(&dir)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .filter(|f| f != SUMS)
                .collect();
            assert_eq!(listed, on_disk, "{name}");
            let m: kinogram::firmware::archive::Manifest =
                serde_json::from_slice(&fs::read(dir.join(MANIFEST)).unwrap()).unwrap();
            for (f, len) in &m.files {
                assert!(listed.contains(f), "{name}/{f}");
                assert_eq!(fs::metadata(dir.join(f)).unwrap().len(), *len);
            }
            complete.insert(name);
        }
    }
    for s in archive.sessions().unwrap() {
        if s.is_exported() {
            assert!(
                complete.contains(&s.name()),
                "{} is marked exported without a verified copy",
                s.name()
            );
        }
    }
    complete
}

fn unmark_all(archive: &Archive) {
    for s in archive.sessions().unwrap() {
        let _ = fs::remove_file(s.path.join(EXPORTED));
    }
}

#[test]
fn hundred_sessions_are_copied_and_verified() {
    let tmp = tempfile::tempdir().unwrap();
    let archive = archive_of(&tmp.path().join("archive"), 100, 1000);
    let dest = tmp.path().join("stick/kinogram-export/station-a");
    fs::create_dir_all(dest.parent().unwrap()).unwrap();
    let start = Instant::now();
    let mut calls = 0;
    let s = export_all(&archive, &dest, &mut MountedStick, None, |_, _| calls += 1);
    let elapsed = start.elapsed();
    assert!(s.stopped.is_none(), "{:?}", s.stopped);
    assert_eq!((s.pending, s.exported.len(), calls), (100, 100, 100));
    assert!(s.skipped.is_empty() && s.already.is_empty());
    eprintln!(
        "hundred: 100 sessions, {} bytes copied and verified in {:.0} ms ({:.1} MB/s)",
        s.bytes,
        elapsed.as_secs_f64() * 1000.0,
        s.bytes as f64 / elapsed.as_secs_f64() / 1e6
    );
    let complete = check_stick(&dest, &archive);
    assert_eq!(complete.len(), 100);
    assert!(archive.sessions().unwrap().iter().all(|s| s.is_exported()));
    // `sha256sum -c` agrees, where it is installed.
    let one = dest.join(archive.sessions().unwrap()[42].name());
    if let Ok(out) = Command::new("sha256sum")
        .args(["-c", "--quiet", SUMS])
        .current_dir(&one)
        .output()
    {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stdout)
        );
    }
    let again = export_all(&archive, &dest, &mut MountedStick, None, |_, _| {});
    assert_eq!((again.pending, again.bytes), (0, 0));
}

/// A stick that is pulled out after `ops` operations, or inside the write
/// that would pass `bytes`: that write leaves a prefix of its file, and
/// every operation after fails with ENODEV.
struct PulledStick {
    ops: u64,
    bytes: u64,
    used_ops: u64,
    pulled: bool,
}

impl PulledStick {
    fn after(ops: u64, bytes: u64) -> Self {
        Self {
            ops,
            bytes,
            used_ops: 0,
            pulled: false,
        }
    }

    fn op(&mut self) -> io::Result<()> {
        if !self.pulled && self.used_ops >= self.ops {
            self.pulled = true;
        }
        if self.pulled {
            return Err(io::Error::from_raw_os_error(19));
        }
        self.used_ops += 1;
        Ok(())
    }
}

impl Stick for PulledStick {
    fn is_dir(&mut self, path: &Path) -> bool {
        self.op().is_ok() && path.is_dir()
    }
    fn exists(&mut self, path: &Path) -> bool {
        self.op().is_ok() && path.exists()
    }
    fn list(&mut self, dir: &Path) -> io::Result<Vec<String>> {
        self.op()?;
        MountedStick.list(dir)
    }
    fn create_dir(&mut self, path: &Path) -> io::Result<()> {
        self.op()?;
        MountedStick.create_dir(path)
    }
    fn write_file(&mut self, path: &Path, bytes: &[u8]) -> io::Result<()> {
        self.op()?;
        let len = bytes.len() as u64;
        if len > self.bytes {
            let mut f = fs::File::create_new(path)?;
            f.write_all(&bytes[..self.bytes as usize])?;
            self.pulled = true;
            return Err(io::Error::from_raw_os_error(19));
        }
        self.bytes -= len;
        MountedStick.write_file(path, bytes)
    }
    fn read_file(&mut self, path: &Path) -> io::Result<Vec<u8>> {
        self.op()?;
        MountedStick.read_file(path)
    }
    fn rename(&mut self, from: &Path, to: &Path) -> io::Result<()> {
        self.op()?;
        MountedStick.rename(from, to)
    }
    fn remove_dir_all(&mut self, path: &Path) -> io::Result<()> {
        self.op()?;
        MountedStick.remove_dir_all(path)
    }
    fn sync_dir(&mut self, path: &Path) -> io::Result<()> {
        self.op()?;
        MountedStick.sync_dir(path)
    }
}

#[test]
fn a_stick_pulled_out_anywhere_leaves_no_complete_looking_half_session() {
    // On a tmpfs where one can be mounted: the sweep syncs thousands of
    // files, which a disk makes slow and which prove nothing more here.
    let mounted = Tmpfs::mount("size=16m");
    let tmp = tempfile::tempdir_in(
        mounted
            .as_ref()
            .map_or(std::env::temp_dir(), |m| m.point.clone()),
    )
    .unwrap();
    let archive = archive_of(&tmp.path().join("archive"), 4, 20);
    // A clean run, counted.
    let mut counter = PulledStick::after(u64::MAX, u64::MAX);
    let clean_dest = tmp.path().join("clean");
    fs::create_dir(&clean_dest).unwrap();
    let s = export_all(&archive, &clean_dest, &mut counter, None, |_, _| {});
    assert!(s.stopped.is_none());
    let (total_ops, total_bytes) = (counter.used_ops, s.bytes);
    let mut cuts: Vec<(u64, u64)> = (0..total_ops).map(|k| (k, u64::MAX)).collect();
    cuts.extend((0..24).map(|i| (u64::MAX, total_bytes * i / 24 + 1)));
    let mut stopped_removed = 0;
    for (i, &(ops, bytes)) in cuts.iter().enumerate() {
        unmark_all(&archive);
        let dest = tmp.path().join(format!("stick-{i}"));
        fs::create_dir(&dest).unwrap();
        let s = export_all(
            &archive,
            &dest,
            &mut PulledStick::after(ops, bytes),
            None,
            |_, _| {},
        );
        let Some(e) = &s.stopped else {
            panic!("cut {ops} ops / {bytes} bytes: the export did not notice");
        };
        assert!(
            matches!(e, ExportError::Removed { .. }),
            "cut {ops}/{bytes}: {e}"
        );
        assert_eq!(e.message(0, 1).0, "USB stick removed");
        stopped_removed += 1;
        let complete = check_stick(&dest, &archive);
        let marked = archive
            .sessions()
            .unwrap()
            .iter()
            .filter(|s| s.is_exported())
            .count();
        assert_eq!(marked, s.done(), "cut {ops}/{bytes}");
        // At most the session being renamed at the cut is complete but unmarked.
        assert!(complete.len() <= marked + 1, "cut {ops}/{bytes}");
        // Plugged in again: the export finishes and cleans up.
        let s = export_all(&archive, &dest, &mut MountedStick, None, |_, _| {});
        assert!(s.stopped.is_none(), "cut {ops}/{bytes}: {:?}", s.stopped);
        assert_eq!(check_stick(&dest, &archive).len(), 4, "cut {ops}/{bytes}");
        let leftovers = fs::read_dir(&dest)
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .starts_with('.')
            })
            .count();
        assert_eq!(leftovers, 0, "cut {ops}/{bytes}");
        assert!(archive.sessions().unwrap().iter().all(|s| s.is_exported()));
        fs::remove_dir_all(&dest).unwrap();
    }
    eprintln!("pulled: {stopped_removed} cuts over {total_ops} operations and {total_bytes} bytes");
}

/// A stick whose mount goes away after `files` files: the export folder
/// vanishes (it is moved aside, as the device keeps what was written).
struct UnmountedStick {
    files: usize,
    folder: PathBuf,
    aside: PathBuf,
}

impl Stick for UnmountedStick {
    fn is_dir(&mut self, path: &Path) -> bool {
        path.is_dir()
    }
    fn exists(&mut self, path: &Path) -> bool {
        path.exists()
    }
    fn list(&mut self, dir: &Path) -> io::Result<Vec<String>> {
        MountedStick.list(dir)
    }
    fn create_dir(&mut self, path: &Path) -> io::Result<()> {
        MountedStick.create_dir(path)
    }
    fn write_file(&mut self, path: &Path, bytes: &[u8]) -> io::Result<()> {
        if self.files == 0 && self.folder.exists() {
            fs::rename(&self.folder, &self.aside).unwrap();
        }
        self.files = self.files.saturating_sub(1);
        MountedStick.write_file(path, bytes)
    }
    fn read_file(&mut self, path: &Path) -> io::Result<Vec<u8>> {
        MountedStick.read_file(path)
    }
    fn rename(&mut self, from: &Path, to: &Path) -> io::Result<()> {
        MountedStick.rename(from, to)
    }
    fn remove_dir_all(&mut self, path: &Path) -> io::Result<()> {
        MountedStick.remove_dir_all(path)
    }
    fn sync_dir(&mut self, path: &Path) -> io::Result<()> {
        MountedStick.sync_dir(path)
    }
}

#[test]
fn a_vanishing_export_folder_stops_the_export_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    let archive = archive_of(&tmp.path().join("archive"), 3, 20);
    for files in [0, 3, 8, 13] {
        unmark_all(&archive);
        let folder = tmp.path().join("kinogram-export");
        let aside = tmp.path().join("aside");
        fs::create_dir(&folder).unwrap();
        let mut stick = UnmountedStick {
            files,
            folder: folder.clone(),
            aside: aside.clone(),
        };
        let dest = folder.join("station-a");
        let s = export_all(&archive, &dest, &mut stick, None, |_, _| {});
        let e = s.stopped.as_ref().expect("the export noticed");
        assert!(matches!(e, ExportError::Removed { .. }), "{files}: {e}");
        // What the stick kept claims nothing it does not hold.
        let kept = check_stick(&aside.join("station-a"), &archive);
        assert!(kept.len() <= s.done(), "{files}: {kept:?}");
        // Marks only for what was verified before the folder went.
        assert_eq!(s.done(), files / 8, "{files}");
        fs::remove_dir_all(&aside).unwrap();
        let _ = fs::remove_dir_all(&folder);
    }
}

/// A mounted tmpfs, unmounted on drop (before its parent folder goes).
struct Tmpfs {
    point: PathBuf,
    _parent: tempfile::TempDir,
}

impl Tmpfs {
    fn mount(options: &str) -> Option<Self> {
        let dir = tempfile::tempdir().unwrap();
        let point = dir.path().join("stick");
        fs::create_dir(&point).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", options, "tmpfs"])
            .arg(&point)
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        ok.then_some(Self {
            point,
            _parent: dir,
        })
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.point).status();
    }
}

/// Whether this process can create files in a folder without write
/// permission (root can).
fn ignores_permissions(dir: &Path) -> bool {
    let probe = dir.join("probe");
    let ok = fs::write(&probe, b"x").is_ok();
    let _ = fs::remove_file(&probe);
    ok
}

#[test]
fn a_read_only_stick_is_reported_and_nothing_is_marked() {
    use std::os::unix::fs::PermissionsExt;
    let tmp = tempfile::tempdir().unwrap();
    let archive = archive_of(&tmp.path().join("archive"), 3, 5);
    let by_mode = tmp.path().join("ro");
    fs::create_dir(&by_mode).unwrap();
    fs::set_permissions(&by_mode, fs::Permissions::from_mode(0o555)).unwrap();
    let mount;
    let dest = if ignores_permissions(&by_mode) {
        mount = Tmpfs::mount("ro,size=64k");
        let Some(m) = &mount else {
            eprintln!("skipped: running as root and cannot mount a read-only tmpfs");
            return;
        };
        m.point.clone()
    } else {
        by_mode.clone()
    };
    let s = export_all(&archive, &dest, &mut MountedStick, None, |_, _| {});
    let e = s.stopped.as_ref().expect("reported");
    assert!(matches!(e, ExportError::ReadOnly { .. }), "{e}");
    assert_eq!(e.message(0, 3).0, "USB stick is read-only");
    assert_eq!(s.done(), 0);
    assert!(archive.sessions().unwrap().iter().all(|s| !s.is_exported()));
    fs::set_permissions(&by_mode, fs::Permissions::from_mode(0o755)).unwrap();
}

#[test]
fn a_full_stick_is_reported_and_only_verified_sessions_are_marked() {
    let Some(fs_) = Tmpfs::mount("size=512k") else {
        eprintln!("skipped: cannot mount a tmpfs here (needs root)");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    // About 200 KB a session: two fit, the third does not.
    let archive = archive_of(&tmp.path().join("archive"), 6, 1000);
    let dest = fs_.point.join("kinogram-export");
    fs::create_dir(&dest).unwrap();
    let s = export_all(&archive, &dest, &mut MountedStick, None, |_, _| {});
    let e = s.stopped.as_ref().expect("reported");
    assert!(matches!(e, ExportError::Full { .. }), "{e}");
    assert_eq!(e.message(s.done(), 6).0, "USB stick full");
    assert!((1..6).contains(&s.done()), "{} exported", s.done());
    let complete = check_stick(&dest, &archive);
    assert_eq!(complete.len(), s.done());
    let marked = archive
        .sessions()
        .unwrap()
        .iter()
        .filter(|s| s.is_exported())
        .count();
    assert_eq!(marked, s.done());
    // The half copy was removed; after emptying the stick the rest go.
    assert!(fs::read_dir(&dest).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .starts_with('.')));
    for name in &complete {
        fs::remove_dir_all(dest.join(name)).unwrap();
    }
    let s2 = export_all(&archive, &dest, &mut MountedStick, None, |_, _| {});
    assert!(s2.done() >= 1, "{:?}", s2.stopped);
    assert_eq!(s2.exported[0], archive.sessions().unwrap()[s.done()].name());
}

#[test]
fn the_firmware_prunes_at_start_up_and_exports_when_the_folder_appears() {
    use kinogram_sim::device::run_device;
    use kinogram_sim::run::sim_board;
    use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};
    let out = tempfile::tempdir().unwrap();
    let now = kinogram::firmware::clock::parse_utc("2026-12-13 09:30").unwrap();
    // One session recorded 40 days ago, one an hour ago.
    let (mut a, _) = Archive::open(&out.path().join("archive")).unwrap();
    a.write_session_at("", Some(now - 40 * 86_400), &session_files(1, 1))
        .unwrap();
    a.write_session_at("", Some(now - 3600), &session_files(2, 1))
        .unwrap();
    let folder = out.path().join("media/kinogram-export");
    fs::create_dir_all(&folder).unwrap();
    let mut board = sim_board();
    board.storage.retention_days = Some(30);
    board.export.folder = folder.clone();
    board.export.station = Some("station-a".into());
    let scene = SyntheticScene::new(&SynthOptions {
        exercises: parse_exercises("arm-raise").unwrap(),
        reps: 2,
        width: 160,
        height: 120,
        ..SynthOptions::default()
    })
    .unwrap();
    let names = common::Names::fixed_cards(1);
    let outcome = run_device(
        &board,
        scene,
        "press@0.5,press@3.0,press@4.0",
        out.path(),
        None,
        Some("2026-12-13 09:30".into()),
        names,
    )
    .unwrap();
    let log = &outcome.log;
    // Retention runs first among the archive's events (the framing advice
    // of the Ready screen may be logged before it).
    let first = log
        .iter()
        .find(|l| l.starts_with("retention:") || l.starts_with("export:"))
        .unwrap();
    assert!(
        first.starts_with(
            "retention: deleted session-0001 (recorded 2026-11-03 09:30 UTC, 40 days old"
        ),
        "{log:?}"
    );
    assert_eq!(outcome.archived, 1, "{log:?}");
    assert_eq!(outcome.sessions[0].number, 3);
    let (a, _) = Archive::open(&out.path().join("archive")).unwrap();
    let sessions = a.sessions().unwrap();
    assert_eq!(sessions.len(), 2);
    assert_eq!(
        sessions[1]
            .manifest()
            .unwrap()
            .recorded_unix_s
            .map(|t| t - now),
        Some(3),
        "recorded at the stop, 3 s into the run"
    );
    assert!(sessions.iter().all(|s| s.is_exported()), "{log:?}");
    assert_eq!(check_stick(&folder.join("station-a"), &a).len(), 2);
    // The pruned session was never exported: retention runs first.
    assert!(!folder.join("station-a/session-0001").exists());
    let copied = log
        .iter()
        .filter(|l| l.starts_with("export: 1 session(s) copied and verified"))
        .count();
    assert_eq!(
        copied, 2,
        "the old session at start-up, the new one later: {log:?}"
    );
    assert!(log.iter().any(|l| l.starts_with("Export done")), "{log:?}");
}

#[test]
fn a_press_during_an_export_records_at_once_and_the_export_resumes() {
    use kinogram_sim::device::run_device;
    use kinogram_sim::run::sim_board;
    use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};
    let out = tempfile::tempdir().unwrap();
    let (mut a, _) = Archive::open(&out.path().join("archive")).unwrap();
    for i in 0..30 {
        a.write_session("", &session_files(i, 1)).unwrap();
    }
    let folder = out.path().join("kinogram-export");
    fs::create_dir(&folder).unwrap();
    let mut board = sim_board();
    board.export.folder = folder.clone();
    board.export.station = Some("s".into());
    let scene = SyntheticScene::new(&SynthOptions {
        exercises: parse_exercises("arm-raise").unwrap(),
        reps: 2,
        width: 160,
        height: 120,
        ..SynthOptions::default()
    })
    .unwrap();
    let outcome = run_device(
        &board,
        scene,
        "press@0.3,press@2.0,press@3.0",
        out.path(),
        None,
        None,
        common::Names::fixed_cards(1),
    )
    .unwrap();
    let log = &outcome.log;
    let at = |prefix: &str| log.iter().position(|l| l.starts_with(prefix));
    let started = at("export: 30 session(s) to").expect("export started");
    let recording = at("recording: started at 400000 us").expect("pressed at 0.3 s");
    assert!(started < recording, "{log:?}");
    let done = log
        .iter()
        .position(|l| l.contains("copied and verified"))
        .unwrap();
    assert!(
        recording < done,
        "the export waited for the recording: {log:?}"
    );
    let (a, _) = Archive::open(&out.path().join("archive")).unwrap();
    assert_eq!(a.sessions().unwrap().len(), 31);
    assert!(
        a.sessions().unwrap().iter().all(|s| s.is_exported()),
        "{log:?}"
    );
    assert_eq!(check_stick(&folder.join("s"), &a).len(), 31);
}
