//! Export of finished sessions to a USB stick: every session not yet
//! exported is copied, verified by reading it back, and only then marked
//! exported in the archive.
//!
//! # The stick
//!
//! The system mounts the stick (see `deploy/README.md`: a udev rule runs
//! `systemd-mount` at `/media/kinogram`); the firmware only looks for the
//! folder [`crate::config::ExportConfig::folder`]
//! (`/media/kinogram/kinogram-export` by default) every [`EXPORT_POLL_US`]
//! while idle. A stick without that folder is never written to, so a
//! stick that happens to be plugged in does not receive health data. Each
//! station writes into its own sub-folder (`export.station`, by default the
//! host name), so one stick carried from station to station collects them
//! all without two `session-0001` colliding.
//!
//! # Protocol, per session
//!
//! 1. Every file of the session is read from the archive and checked
//!    against the manifest's length and SHA-256 (a session damaged in the
//!    archive is skipped and named in the log, never exported as if whole).
//! 2. They are written into `.partial-session-…/` on the stick with the
//!    manifest and a `SHA256SUMS` file (`sha256sum -c SHA256SUMS` checks a
//!    copy on any PC); each file is `fsync`ed, and the folder.
//! 3. Each file is read back and its SHA-256 compared. On the board the
//!    written pages are dropped from the page cache first
//!    (`posix_fadvise(DONTNEED)` after the `fsync`), so the read comes from
//!    the stick, not from memory.
//! 4. The folder is renamed to `session-…/` and the export folder
//!    `fsync`ed; then the archive marks the session exported
//!    ([`crate::firmware::archive::Archive::mark_exported`], atomic).
//!
//! A stick pulled out (or failing) in steps 2–3 leaves at most a
//! `.partial-` folder, which claims nothing and is removed at the next
//! export; the session stays unmarked and is copied again. A power cut
//! between steps 4 and the mark leaves a complete copy and an unmarked
//! session: the next export finds the copy, verifies it and marks the
//! session without copying again. A full stick, a read-only one and a
//! removed one stop the export with an [`ExportError`] that says which
//! (display message and log line in the firmware, exit status 2 in
//! `kinogram-sim export`); sessions already exported stay marked, nothing
//! else is. On FAT file systems (most sticks) a rename is not atomic under
//! power loss in the strict sense; the checksums let the receiving side
//! tell a damaged copy.
//!
//! The firmware runs one session per pass of its loop
//! ([`ExportWatch::tick`]), so the button, the camera and the watchdog are
//! served between sessions and a press starts a recording at once (the
//! export resumes when the device is idle again).
//!
//! Numbers (`cargo test --release -p kinogram-tests --test export --
//! --nocapture hundred`): 100 sessions shaped like the board's (report,
//! numbers, three cards, a print: 203 KB each with manifest and sums,
//! 20,343,392 bytes in all) are copied, synced, read back and verified
//! into a folder on this machine's shared virtual disk in 3.5–7.9 s over
//! four runs (median of three back-to-back runs 7.5 s, 2.7 MB/s; the
//! per-file `fsync`s and the read-back from the disk dominate, and other
//! jobs share the disk). On a board the stick's own write speed (often
//! 5–20 MB/s for USB 2 sticks) bounds it in the same way.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use super::archive::{sha256_hex, Archive, ArchiveError, ExportMark, SessionDir, MANIFEST};

/// While idle, the firmware looks for the export folder this often, µs.
pub const EXPORT_POLL_US: u64 = 5_000_000;
/// While an export runs, the progress screen is refreshed at most this
/// often, µs (e-ink is slow).
pub const PROGRESS_EVERY_US: u64 = 5_000_000;
/// The checksum file in every exported session (`sha256sum -c` format).
pub const SUMS: &str = "SHA256SUMS";
const PARTIAL: &str = ".partial-";

/// The file system of the export medium: the few operations an export
/// needs, so a test can pull the stick out at any byte.
pub trait Stick {
    /// Whether `path` is a folder.
    fn is_dir(&mut self, path: &Path) -> bool;
    /// Whether `path` exists.
    fn exists(&mut self, path: &Path) -> bool;
    /// The names in folder `dir`.
    fn list(&mut self, dir: &Path) -> io::Result<Vec<String>>;
    /// Creates folder `path` (its parent exists).
    fn create_dir(&mut self, path: &Path) -> io::Result<()>;
    /// Creates file `path` (it must not exist), writes `bytes`, syncs it.
    fn write_file(&mut self, path: &Path, bytes: &[u8]) -> io::Result<()>;
    /// Reads file `path` from the medium.
    fn read_file(&mut self, path: &Path) -> io::Result<Vec<u8>>;
    /// Renames `from` to `to` (same folder).
    fn rename(&mut self, from: &Path, to: &Path) -> io::Result<()>;
    /// Removes folder `path` and everything in it.
    fn remove_dir_all(&mut self, path: &Path) -> io::Result<()>;
    /// Syncs folder `path` (its entries).
    fn sync_dir(&mut self, path: &Path) -> io::Result<()>;
}

/// A mounted file system, through `std::fs`.
#[derive(Debug, Clone, Copy, Default)]
pub struct MountedStick;

impl Stick for MountedStick {
    fn is_dir(&mut self, path: &Path) -> bool {
        path.is_dir()
    }

    fn exists(&mut self, path: &Path) -> bool {
        path.exists()
    }

    fn list(&mut self, dir: &Path) -> io::Result<Vec<String>> {
        let mut out = Vec::new();
        for e in fs::read_dir(dir)? {
            out.push(e?.file_name().to_string_lossy().into_owned());
        }
        out.sort();
        Ok(out)
    }

    fn create_dir(&mut self, path: &Path) -> io::Result<()> {
        fs::create_dir(path)
    }

    fn write_file(&mut self, path: &Path, bytes: &[u8]) -> io::Result<()> {
        let mut opts = OpenOptions::new();
        opts.write(true).create_new(true);
        #[cfg(unix)]
        {
            // Health data: private where the file system keeps modes (FAT
            // takes them from its mount options).
            use std::os::unix::fs::OpenOptionsExt;
            opts.mode(0o600);
        }
        let mut f = opts.open(path)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop_cached(&f);
        Ok(())
    }

    fn read_file(&mut self, path: &Path) -> io::Result<Vec<u8>> {
        fs::read(path)
    }

    fn rename(&mut self, from: &Path, to: &Path) -> io::Result<()> {
        fs::rename(from, to)
    }

    fn remove_dir_all(&mut self, path: &Path) -> io::Result<()> {
        fs::remove_dir_all(path)
    }

    fn sync_dir(&mut self, path: &Path) -> io::Result<()> {
        File::open(path)?.sync_all()
    }
}

/// Drops a synced file's pages from the page cache, so reading it back
/// reads the medium. Best effort: a file system that ignores the advice
/// is verified from the cache.
fn drop_cached(f: &File) {
    #[cfg(feature = "board")]
    {
        let _ = rustix::fs::fadvise(f, 0, None, rustix::fs::Advice::DontNeed);
    }
    #[cfg(not(feature = "board"))]
    let _ = f;
}

/// Why an export stopped.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// No space left on the stick.
    #[error("{path}: the USB stick is full ({source})")]
    Full {
        /// What was being written.
        path: PathBuf,
        /// What the OS said.
        source: io::Error,
    },
    /// The stick is mounted read-only, or the station may not write there.
    #[error("{path}: the USB stick is read-only or not writable ({source})")]
    ReadOnly {
        /// What was being written.
        path: PathBuf,
        /// What the OS said.
        source: io::Error,
    },
    /// The stick went away (pulled out, unmounted) or fails.
    #[error("{path}: the USB stick was removed or fails ({source})")]
    Removed {
        /// What was being accessed.
        path: PathBuf,
        /// What the OS said.
        source: io::Error,
    },
    /// Any other error of the stick.
    #[error("{path}: {source}")]
    Stick {
        /// What was being accessed.
        path: PathBuf,
        /// What the OS said.
        source: io::Error,
    },
    /// A file read back from the stick differs from what was written.
    #[error("{path}: the copy read back differs from the archive (a failing stick?)")]
    Verify {
        /// The file on the stick.
        path: PathBuf,
    },
    /// The archive could not record the export.
    #[error("archive: {0}")]
    Archive(#[from] ArchiveError),
}

impl ExportError {
    /// Classifies an I/O error of the stick at `path`.
    pub fn of_stick(path: &Path, source: io::Error) -> Self {
        let path = path.to_path_buf();
        match (source.kind(), source.raw_os_error()) {
            // ENOSPC, EDQUOT
            (io::ErrorKind::StorageFull | io::ErrorKind::QuotaExceeded, _)
            | (_, Some(28 | 122)) => Self::Full { path, source },
            // EROFS, EACCES, EPERM
            (io::ErrorKind::ReadOnlyFilesystem | io::ErrorKind::PermissionDenied, _)
            | (_, Some(30 | 13 | 1)) => Self::ReadOnly { path, source },
            // ENOENT (the folder vanished with the mount), EIO, ENXIO, ENODEV
            (io::ErrorKind::NotFound, _) | (_, Some(2 | 5 | 6 | 19)) => {
                Self::Removed { path, source }
            }
            _ => Self::Stick { path, source },
        }
    }

    /// A title and a detail line for the display.
    pub fn message(&self, done: usize, total: usize) -> (String, String) {
        let rest = format!("{done} of {total} sessions copied; the rest stay on the station");
        match self {
            Self::Full { .. } => ("USB stick full".into(), rest),
            Self::ReadOnly { .. } => ("USB stick is read-only".into(), rest),
            Self::Removed { .. } => (
                "USB stick removed".into(),
                format!("export incomplete: {done} of {total} copied; plug it in again to go on"),
            ),
            Self::Verify { .. } => ("USB stick failing".into(), rest),
            Self::Stick { .. } | Self::Archive(_) => ("Export failed".into(), self.to_string()),
        }
    }
}

/// What an export did.
#[derive(Debug, Default)]
pub struct ExportSummary {
    /// The folder the sessions went to.
    pub to: PathBuf,
    /// Sessions not yet exported when it started.
    pub pending: usize,
    /// Sessions copied and verified now (folder names).
    pub exported: Vec<String>,
    /// Sessions whose complete copy was already on the stick (an export
    /// cut before the mark), verified and marked now.
    pub already: Vec<String>,
    /// Sessions left out, with why (damaged in the archive, another copy
    /// of that name on the stick); they stay unmarked.
    pub skipped: Vec<(String, String)>,
    /// Bytes written to the stick.
    pub bytes: u64,
    /// Why the export stopped early, if it did.
    pub stopped: Option<ExportError>,
}

impl ExportSummary {
    /// Sessions marked exported by this export.
    pub fn done(&self) -> usize {
        self.exported.len() + self.already.len()
    }
}

/// An export under way: one session per [`ExportJob::step`].
#[derive(Debug)]
pub struct ExportJob {
    pending: Vec<SessionDir>,
    next: usize,
    summary: ExportSummary,
}

impl ExportJob {
    /// Prepares an export of every session of `archive` not yet exported
    /// into folder `dest` (created if missing; its parent must exist),
    /// removing `.partial-` leftovers there.
    pub fn start(
        archive: &Archive,
        dest: &Path,
        stick: &mut dyn Stick,
    ) -> Result<Self, ExportError> {
        if !stick.is_dir(dest) {
            stick
                .create_dir(dest)
                .map_err(|e| ExportError::of_stick(dest, e))?;
            if let Some(parent) = dest.parent() {
                stick
                    .sync_dir(parent)
                    .map_err(|e| ExportError::of_stick(parent, e))?;
            }
        }
        for name in stick
            .list(dest)
            .map_err(|e| ExportError::of_stick(dest, e))?
        {
            if name.starts_with(PARTIAL) {
                let p = dest.join(&name);
                stick
                    .remove_dir_all(&p)
                    .map_err(|e| ExportError::of_stick(&p, e))?;
            }
        }
        let pending: Vec<SessionDir> = archive
            .sessions()?
            .into_iter()
            .filter(|s| !s.is_exported())
            .collect();
        Ok(Self {
            summary: ExportSummary {
                to: dest.to_path_buf(),
                pending: pending.len(),
                ..ExportSummary::default()
            },
            pending,
            next: 0,
        })
    }

    /// Sessions handled so far, and in all.
    pub fn progress(&self) -> (usize, usize) {
        (self.next, self.pending.len())
    }

    /// Whether every session has been handled or the export stopped.
    pub fn is_finished(&self) -> bool {
        self.next >= self.pending.len() || self.summary.stopped.is_some()
    }

    /// Exports the next session; `now_unix_s` (a trusted time) goes into
    /// the mark.
    pub fn step(&mut self, archive: &Archive, stick: &mut dyn Stick, now_unix_s: Option<i64>) {
        if self.is_finished() {
            return;
        }
        let s = &self.pending[self.next];
        self.next += 1;
        let name = s.name();
        match export_one(archive, s, &self.summary.to, stick, now_unix_s) {
            Ok(One::Copied(bytes)) => {
                self.summary.bytes += bytes;
                self.summary.exported.push(name);
            }
            Ok(One::Already) => self.summary.already.push(name),
            Ok(One::Skipped(why)) => self.summary.skipped.push((name, why)),
            Err(e) => self.summary.stopped = Some(e),
        }
    }

    /// What was done.
    pub fn finish(self) -> ExportSummary {
        self.summary
    }
}

/// Exports every session not yet exported from `archive` into `dest`;
/// `progress(done, total)` is called after each session.
pub fn export_all(
    archive: &Archive,
    dest: &Path,
    stick: &mut dyn Stick,
    now_unix_s: Option<i64>,
    mut progress: impl FnMut(usize, usize),
) -> ExportSummary {
    let mut job = match ExportJob::start(archive, dest, stick) {
        Ok(j) => j,
        Err(e) => {
            return ExportSummary {
                to: dest.to_path_buf(),
                stopped: Some(e),
                ..ExportSummary::default()
            }
        }
    };
    while !job.is_finished() {
        job.step(archive, stick, now_unix_s);
        let (done, total) = job.progress();
        progress(done, total);
    }
    job.finish()
}

enum One {
    Copied(u64),
    Already,
    Skipped(String),
}

/// The files an exported session holds: its own, the manifest, SUMS.
fn exported_files(s: &SessionDir) -> Result<Vec<(String, Vec<u8>)>, String> {
    let m = s
        .manifest()
        .map_err(|e| format!("manifest unreadable: {e}"))?;
    let mut files = Vec::with_capacity(m.files.len() + 2);
    for (name, len) in &m.files {
        if name.contains('/') || name.starts_with('.') || name == SUMS {
            return Err(format!("the manifest names an unsafe file {name:?}"));
        }
        let bytes = fs::read(s.path.join(name)).map_err(|e| format!("{name}: {e}"))?;
        if bytes.len() as u64 != *len {
            return Err(format!("{name}: damaged in the archive (length)"));
        }
        if m.sha256.get(name).is_some_and(|h| *h != sha256_hex(&bytes)) {
            return Err(format!("{name}: damaged in the archive (checksum)"));
        }
        files.push((name.clone(), bytes));
    }
    let manifest = fs::read(s.path.join(MANIFEST)).map_err(|e| format!("{MANIFEST}: {e}"))?;
    files.push((MANIFEST.to_string(), manifest));
    let mut sums = String::new();
    for (name, bytes) in &files {
        sums.push_str(&format!("{}  {name}\n", sha256_hex(bytes)));
    }
    files.push((SUMS.to_string(), sums.into_bytes()));
    Ok(files)
}

/// Reads every file of `files` back from `dir` and compares checksums.
fn verify(
    dir: &Path,
    files: &[(String, Vec<u8>)],
    stick: &mut dyn Stick,
) -> Result<(), ExportError> {
    for (name, bytes) in files {
        let p = dir.join(name);
        let back = stick
            .read_file(&p)
            .map_err(|e| ExportError::of_stick(&p, e))?;
        if sha256_hex(&back) != sha256_hex(bytes) {
            return Err(ExportError::Verify { path: p });
        }
    }
    Ok(())
}

fn export_one(
    archive: &Archive,
    s: &SessionDir,
    dest: &Path,
    stick: &mut dyn Stick,
    now_unix_s: Option<i64>,
) -> Result<One, ExportError> {
    let files = match exported_files(s) {
        Ok(f) => f,
        Err(why) => return Ok(One::Skipped(why)),
    };
    let name = s.name();
    let done = dest.join(&name);
    let mark = ExportMark {
        to: done.display().to_string(),
        unix_s: now_unix_s,
    };
    if stick.exists(&done) {
        return match verify(&done, &files, stick) {
            Ok(()) => {
                archive.mark_exported(s, &mark)?;
                Ok(One::Already)
            }
            // A file of that copy is missing or differs: not ours to touch.
            Err(ExportError::Verify { .. }) | Err(ExportError::Removed { .. })
                if stick.is_dir(dest) =>
            {
                Ok(One::Skipped(format!(
                    "a different copy is on the stick at {}",
                    done.display()
                )))
            }
            Err(e) => Err(e),
        };
    }
    let partial = dest.join(format!("{PARTIAL}{name}"));
    let copied = copy_verified(&partial, &files, dest, stick);
    if let Err(e) = copied {
        // Best effort: a pulled stick cannot be cleaned now; the next
        // export removes the leftover.
        let _ = stick.remove_dir_all(&partial);
        return Err(e);
    }
    stick
        .rename(&partial, &done)
        .map_err(|e| ExportError::of_stick(&partial, e))?;
    stick
        .sync_dir(dest)
        .map_err(|e| ExportError::of_stick(dest, e))?;
    archive.mark_exported(s, &mark)?;
    Ok(One::Copied(files.iter().map(|(_, b)| b.len() as u64).sum()))
}

fn copy_verified(
    partial: &Path,
    files: &[(String, Vec<u8>)],
    dest: &Path,
    stick: &mut dyn Stick,
) -> Result<(), ExportError> {
    if stick.exists(partial) {
        stick
            .remove_dir_all(partial)
            .map_err(|e| ExportError::of_stick(partial, e))?;
    }
    stick
        .create_dir(partial)
        .map_err(|e| ExportError::of_stick(partial, e))?;
    for (name, bytes) in files {
        let p = partial.join(name);
        stick
            .write_file(&p, bytes)
            .map_err(|e| ExportError::of_stick(&p, e))?;
    }
    stick
        .sync_dir(partial)
        .map_err(|e| ExportError::of_stick(partial, e))?;
    stick
        .sync_dir(dest)
        .map_err(|e| ExportError::of_stick(dest, e))?;
    verify(partial, files, stick)
}

/// This station's sub-folder name: `export.station`, else the host name,
/// else the board's name (each reduced to `[A-Za-z0-9_-]`).
pub fn station_name(board: &crate::config::BoardConfig) -> String {
    let plain = |s: &str| -> String {
        s.trim()
            .chars()
            .filter(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == '_')
            .take(64)
            .collect()
    };
    if let Some(s) = &board.export.station {
        return plain(s);
    }
    let host = fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| plain(&h))
        .unwrap_or_default();
    if host.is_empty() {
        plain(&board.name)
    } else {
        host
    }
}

/// What [`ExportWatch::tick`] has to tell.
#[derive(Debug)]
pub enum WatchEvent {
    /// A stick with the export folder is in, and an export began.
    Started {
        /// Sessions to export.
        sessions: usize,
        /// Where to.
        to: PathBuf,
    },
    /// Sessions handled so far, of all.
    Progress {
        /// Handled.
        done: usize,
        /// In all.
        total: usize,
    },
    /// The export ended (see [`ExportSummary::stopped`]).
    Finished(ExportSummary),
}

/// The firmware's side of exporting: looks for the stick every
/// [`EXPORT_POLL_US`] and runs an [`ExportJob`] one session per tick. After
/// an export that stopped on an error it waits until the stick has gone
/// before it tries again, so a full stick left in is reported once.
#[derive(Debug)]
pub struct ExportWatch {
    folder: PathBuf,
    dest: PathBuf,
    next_poll_us: u64,
    next_progress_us: u64,
    blocked: bool,
    job: Option<ExportJob>,
}

impl ExportWatch {
    /// Watches `folder` (the `kinogram-export` folder on the stick) and
    /// exports into its sub-folder `station`.
    pub fn new(folder: &Path, station: &str) -> Self {
        Self {
            folder: folder.to_path_buf(),
            dest: folder.join(station),
            next_poll_us: 0,
            next_progress_us: 0,
            blocked: false,
            job: None,
        }
    }

    /// The folder sessions are exported into.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Whether an export is under way.
    pub fn busy(&self) -> bool {
        self.job.is_some()
    }

    /// Whether [`ExportWatch::tick`] has work at `now_us` (a poll is due or
    /// an export is under way).
    pub fn due(&self, now_us: u64) -> bool {
        self.job.is_some() || now_us >= self.next_poll_us
    }

    /// One step at monotonic time `now_us`: looks for the stick when due,
    /// or exports one session.
    pub fn tick(
        &mut self,
        now_us: u64,
        archive: &Archive,
        stick: &mut dyn Stick,
        now_unix_s: Option<i64>,
    ) -> Option<WatchEvent> {
        if let Some(job) = self.job.as_mut() {
            job.step(archive, stick, now_unix_s);
            if job.is_finished() {
                let summary = self.job.take()?.finish();
                self.blocked = summary.stopped.is_some();
                self.next_poll_us = now_us + EXPORT_POLL_US;
                return Some(WatchEvent::Finished(summary));
            }
            if now_us >= self.next_progress_us {
                self.next_progress_us = now_us + PROGRESS_EVERY_US;
                let (done, total) = job.progress();
                return Some(WatchEvent::Progress { done, total });
            }
            return None;
        }
        if now_us < self.next_poll_us {
            return None;
        }
        self.next_poll_us = now_us + EXPORT_POLL_US;
        if !stick.is_dir(&self.folder) {
            self.blocked = false;
            return None;
        }
        if self.blocked {
            return None;
        }
        let pending = archive
            .sessions()
            .map(|all| all.iter().filter(|s| !s.is_exported()).count())
            .unwrap_or(0);
        if pending == 0 {
            return None;
        }
        match ExportJob::start(archive, &self.dest, stick) {
            Ok(job) => {
                let sessions = job.progress().1;
                self.job = Some(job);
                self.next_progress_us = now_us + PROGRESS_EVERY_US;
                Some(WatchEvent::Started {
                    sessions,
                    to: self.dest.clone(),
                })
            }
            Err(e) => {
                self.blocked = true;
                Some(WatchEvent::Finished(ExportSummary {
                    to: self.dest.clone(),
                    pending,
                    stopped: Some(e),
                    ..ExportSummary::default()
                }))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn archive_with(n: u32) -> (tempfile::TempDir, Archive) {
        let tmp = tempfile::tempdir().unwrap();
        let (mut a, _) = Archive::open(&tmp.path().join("archive")).unwrap();
        for i in 0..n {
            let files = vec![
                (
                    "report.json".to_string(),
                    format!("{{\"n\":{i}}}").into_bytes(),
                ),
                ("card-01.png".to_string(), vec![i as u8; 3000]),
            ];
            a.write_session("", &files).unwrap();
        }
        (tmp, a)
    }

    #[test]
    fn exports_verifies_and_marks_then_has_nothing_to_do() {
        let (tmp, a) = archive_with(3);
        let dest = tmp.path().join("stick");
        let mut seen = Vec::new();
        let s = export_all(&a, &dest, &mut MountedStick, Some(42), |d, t| {
            seen.push((d, t))
        });
        assert!(s.stopped.is_none(), "{:?}", s.stopped);
        assert_eq!(s.exported.len(), 3);
        assert_eq!(seen, [(1, 3), (2, 3), (3, 3)]);
        for session in a.sessions().unwrap() {
            assert!(session.is_exported());
            let copy = dest.join(session.name());
            let sums = fs::read_to_string(copy.join(SUMS)).unwrap();
            assert_eq!(sums.lines().count(), 3, "{sums}");
            for line in sums.lines() {
                let (hash, name) = line.split_once("  ").unwrap();
                assert_eq!(hash, sha256_hex(&fs::read(copy.join(name)).unwrap()));
            }
        }
        let again = export_all(&a, &dest, &mut MountedStick, None, |_, _| {});
        assert_eq!((again.pending, again.done()), (0, 0));
    }

    #[test]
    fn a_copy_done_but_not_marked_is_verified_and_marked() {
        let (tmp, a) = archive_with(2);
        let dest = tmp.path().join("stick");
        export_all(&a, &dest, &mut MountedStick, None, |_, _| {});
        let s0 = &a.sessions().unwrap()[0];
        fs::remove_file(s0.path.join(crate::firmware::archive::EXPORTED)).unwrap();
        let s = export_all(&a, &dest, &mut MountedStick, None, |_, _| {});
        assert_eq!(s.already, [s0.name()]);
        assert!(s0.is_exported());
        // A copy that differs is left alone and the session stays unmarked.
        fs::remove_file(s0.path.join(crate::firmware::archive::EXPORTED)).unwrap();
        let card = dest.join(s0.name()).join("card-01.png");
        fs::remove_file(&card).unwrap();
        fs::write(&card, b"other").unwrap();
        let s = export_all(&a, &dest, &mut MountedStick, None, |_, _| {});
        assert_eq!(s.skipped.len(), 1, "{:?}", s.skipped);
        assert!(!s0.is_exported());
    }

    #[test]
    fn a_session_damaged_in_the_archive_is_skipped() {
        let (tmp, a) = archive_with(2);
        let s0 = &a.sessions().unwrap()[0];
        fs::write(s0.path.join("card-01.png"), vec![9u8; 3000]).unwrap();
        let dest = tmp.path().join("stick");
        let s = export_all(&a, &dest, &mut MountedStick, None, |_, _| {});
        assert_eq!(s.exported.len(), 1);
        assert!(s.skipped[0].1.contains("checksum"), "{:?}", s.skipped);
        assert!(!dest.join(s0.name()).exists());
        assert!(!s0.is_exported());
    }

    #[test]
    fn errors_are_classified() {
        let p = Path::new("/x");
        let e = |n| ExportError::of_stick(p, io::Error::from_raw_os_error(n));
        assert!(matches!(e(28), ExportError::Full { .. }));
        assert!(matches!(e(30), ExportError::ReadOnly { .. }));
        assert!(matches!(e(19), ExportError::Removed { .. }));
        assert!(matches!(e(5), ExportError::Removed { .. }));
        assert!(matches!(e(22), ExportError::Stick { .. }));
        assert_eq!(e(28).message(3, 10).0, "USB stick full");
    }

    #[test]
    fn the_watch_polls_exports_one_per_tick_and_waits_after_a_failure() {
        let (tmp, a) = archive_with(2);
        let folder = tmp.path().join("media/kinogram-export");
        let mut w = ExportWatch::new(&folder, "station-a");
        let mut stick = MountedStick;
        assert!(w.tick(0, &a, &mut stick, None).is_none(), "no stick yet");
        fs::create_dir_all(&folder).unwrap();
        assert!(w.tick(1_000_000, &a, &mut stick, None).is_none(), "not due");
        let ev = w.tick(EXPORT_POLL_US, &a, &mut stick, None);
        assert!(
            matches!(ev, Some(WatchEvent::Started { sessions: 2, .. })),
            "{ev:?}"
        );
        assert!(w.busy());
        let _ = w.tick(EXPORT_POLL_US + 1, &a, &mut stick, None);
        let ev = w.tick(EXPORT_POLL_US + 2, &a, &mut stick, None);
        let Some(WatchEvent::Finished(s)) = ev else {
            panic!("{ev:?}")
        };
        assert_eq!(s.exported.len(), 2);
        assert!(folder
            .join("station-a")
            .join(s.exported[0].as_str())
            .is_dir());
        // Nothing left: later polls say nothing.
        assert!(w.tick(3 * EXPORT_POLL_US, &a, &mut stick, None).is_none());
    }
}
