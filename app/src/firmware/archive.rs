//! The session archive: one folder per recording under the board's storage
//! path, written so that a power cut leaves either the whole session or
//! none of it.
//!
//! # Protocol
//!
//! A session `N` is written into `.partial-session-NNNN/`: every file is
//! created with mode 0600 (the archive holds health data), written and
//! `fsync`ed; the manifest `session.json` (each file's name and length) is
//! written last; the folder is `fsync`ed, renamed to `session-NNNN[-label]/`
//! and the storage folder is `fsync`ed. A rename within one file system is
//! atomic, so a reader sees only complete sessions.
//!
//! On start-up ([`Archive::open`]) leftovers are settled and reported in
//! [`Recovery`]: a partial folder whose manifest is present and whose files
//! all have their listed lengths was complete except for the rename, and is
//! renamed (recovered); any other partial folder is removed. Finished
//! sessions are never touched.
//!
//! A write that fails (disk full, I/O error) removes the partial folder and
//! returns an [`ArchiveError`] whose [`ArchiveError::is_disk_full`] lets
//! the firmware say so on the display; older sessions are untouched.
//!
//! # Manifest
//!
//! `session.json` holds the session number, each file's name and length,
//! the recording's time in Unix seconds when the clock was trusted
//! (`recorded_unix_s`, see [`super::clock`]) and each file's SHA-256
//! (`sha256`, lower-case hex). The last two are optional: manifests
//! written before them still load (they read as "time unknown" and "no
//! checksum", and an export computes the checksum then), and older
//! firmware reading a new manifest ignores them. SHA-256 (the `sha2`
//! crate, RustCrypto), not CRC-32: a clinic can check a copy with
//! `sha256sum -c` on any PC, it also catches deliberate edits, and at a few
//! hundred KiB per session its cost is milliseconds.
//!
//! # Exported and deleted sessions
//!
//! [`Archive::mark_exported`] writes an `exported` marker into a session
//! (written to a temporary name, synced, renamed: it is there whole or not
//! at all). [`Archive::delete_session`] (retention) first records the
//! highest session number ever used in `.last-number`, so numbers are never
//! reused even when every session is deleted (an export folder may still
//! hold the old ones), then renames the session to `.deleting-NAME` and
//! removes it; a power cut in between leaves a `.deleting-` folder that
//! [`Archive::open`] finishes removing.

use std::collections::BTreeMap;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

const PARTIAL: &str = ".partial-";
const DELETING: &str = ".deleting-";
const PREFIX: &str = "session-";
/// The manifest's file name in every session folder.
pub const MANIFEST: &str = "session.json";
/// The marker a finished export leaves in a session folder.
pub const EXPORTED: &str = "exported";
/// The marker of when retention first saw an undated session under a
/// trusted clock (see [`super::retention`]).
pub const FIRST_SEEN: &str = "first-seen";
/// The file in the storage folder holding the highest number ever used.
const LAST_NUMBER: &str = ".last-number";

/// Why the archive could not do what was asked.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {source}")]
pub struct ArchiveError {
    /// The file or folder concerned.
    pub path: PathBuf,
    /// What the OS said.
    pub source: io::Error,
}

impl ArchiveError {
    fn at(path: &Path) -> impl FnOnce(io::Error) -> Self + '_ {
        move |source| Self {
            path: path.to_path_buf(),
            source,
        }
    }

    /// The storage is full.
    pub fn is_disk_full(&self) -> bool {
        self.source.kind() == io::ErrorKind::StorageFull || self.source.raw_os_error() == Some(28)
        // ENOSPC
    }
}

/// What [`Archive::open`] found and settled.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Recovery {
    /// Partial sessions that were complete but for the rename, now renamed.
    pub recovered: Vec<String>,
    /// Partial sessions that were incomplete, now removed.
    pub removed: Vec<String>,
}

/// The manifest written last into every session.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manifest {
    /// Session number.
    pub session: u32,
    /// Every other file of the session with its length in bytes.
    pub files: Vec<(String, u64)>,
    /// When the recording ended, Unix seconds, if the clock was trusted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recorded_unix_s: Option<i64>,
    /// SHA-256 of each file of `files`, lower-case hex, by name; empty in
    /// manifests written before checksums were kept.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub sha256: BTreeMap<String, String>,
}

/// What [`Archive::mark_exported`] writes into a session.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ExportMark {
    /// The folder it was copied to.
    pub to: String,
    /// When, Unix seconds, if the clock was trusted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unix_s: Option<i64>,
}

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use std::fmt::Write as _;
    let digest = Sha256::digest(bytes);
    let mut out = String::with_capacity(64);
    for b in digest {
        let _ = write!(out, "{b:02x}");
    }
    out
}

/// A finished session on disk.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionDir {
    /// Its number.
    pub number: u32,
    /// Its folder.
    pub path: PathBuf,
}

impl SessionDir {
    /// The folder's name, `session-NNNN[-label]`.
    pub fn name(&self) -> String {
        self.path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    }

    /// Reads its manifest.
    pub fn manifest(&self) -> Result<Manifest, ArchiveError> {
        let path = self.path.join(MANIFEST);
        let text = fs::read(&path).map_err(ArchiveError::at(&path))?;
        serde_json::from_slice(&text).map_err(|e| ArchiveError {
            path,
            source: io::Error::new(io::ErrorKind::InvalidData, e),
        })
    }

    /// Whether an export has copied and verified it.
    pub fn is_exported(&self) -> bool {
        self.path.join(EXPORTED).is_file()
    }
}

/// The archive under one storage folder.
#[derive(Debug)]
pub struct Archive {
    root: PathBuf,
    next: u32,
}

impl Archive {
    /// Opens (creating) the storage folder `root` and settles leftovers of
    /// an interrupted write.
    pub fn open(root: &Path) -> Result<(Self, Recovery), ArchiveError> {
        fs::create_dir_all(root).map_err(ArchiveError::at(root))?;
        let mut rec = Recovery::default();
        let mut max = 0u32;
        for entry in fs::read_dir(root).map_err(ArchiveError::at(root))? {
            let entry = entry.map_err(ArchiveError::at(root))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if let Some(n) = session_number(&name) {
                max = max.max(n);
            }
            if name.starts_with(DELETING) {
                let path = entry.path();
                fs::remove_dir_all(&path).map_err(ArchiveError::at(&path))?;
                rec.removed.push(name);
                continue;
            }
            let Some(rest) = name.strip_prefix(PARTIAL) else {
                continue;
            };
            let path = entry.path();
            if is_complete(&path) {
                let dest = root.join(rest);
                if dest.exists() {
                    fs::remove_dir_all(&path).map_err(ArchiveError::at(&path))?;
                    rec.removed.push(name);
                } else {
                    fs::rename(&path, &dest).map_err(ArchiveError::at(&path))?;
                    rec.recovered.push(rest.to_string());
                }
            } else {
                fs::remove_dir_all(&path).map_err(ArchiveError::at(&path))?;
                rec.removed.push(name);
            }
        }
        if let Some(last) = fs::read_to_string(root.join(LAST_NUMBER))
            .ok()
            .and_then(|t| t.trim().parse::<u32>().ok())
        {
            max = max.max(last);
        }
        sync_dir(root)?;
        rec.recovered.sort();
        rec.removed.sort();
        Ok((
            Self {
                root: root.to_path_buf(),
                next: max + 1,
            },
            rec,
        ))
    }

    /// The storage folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The number the next session will get.
    pub fn next_number(&self) -> u32 {
        self.next
    }

    /// Writes a session from `files` (name, bytes) atomically; `label` is
    /// appended to the folder name (a time stamp or patient code; only
    /// `[A-Za-z0-9_-]` are kept). Returns the finished folder.
    pub fn write_session(
        &mut self,
        label: &str,
        files: &[(String, Vec<u8>)],
    ) -> Result<SessionDir, ArchiveError> {
        self.write_session_at(label, None, files)
    }

    /// [`Archive::write_session`] for a recording made at `recorded_unix_s`
    /// (a trusted time, or `None`), which goes into the manifest.
    pub fn write_session_at(
        &mut self,
        label: &str,
        recorded_unix_s: Option<i64>,
        files: &[(String, Vec<u8>)],
    ) -> Result<SessionDir, ArchiveError> {
        let number = self.next;
        self.next += 1;
        let label: String = label
            .chars()
            .filter(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == '_')
            .collect();
        let name = if label.is_empty() {
            format!("{PREFIX}{number:04}")
        } else {
            format!("{PREFIX}{number:04}-{label}")
        };
        let partial = self.root.join(format!("{PARTIAL}{name}"));
        let result = write_all(&partial, number, recorded_unix_s, files);
        if let Err(e) = result {
            let _ = fs::remove_dir_all(&partial);
            return Err(e);
        }
        let dest = self.root.join(&name);
        fs::rename(&partial, &dest).map_err(ArchiveError::at(&partial))?;
        sync_dir(&self.root)?;
        Ok(SessionDir { number, path: dest })
    }

    /// Finished sessions, oldest first.
    pub fn sessions(&self) -> Result<Vec<SessionDir>, ArchiveError> {
        let mut out = Vec::new();
        for entry in fs::read_dir(&self.root).map_err(ArchiveError::at(&self.root))? {
            let entry = entry.map_err(ArchiveError::at(&self.root))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with(PARTIAL) {
                continue;
            }
            if let Some(number) = session_number(&name) {
                out.push(SessionDir {
                    number,
                    path: entry.path(),
                });
            }
        }
        out.sort_by_key(|s| s.number);
        Ok(out)
    }

    /// Marks `session` as exported to `mark.to`, atomically.
    pub fn mark_exported(
        &self,
        session: &SessionDir,
        mark: &ExportMark,
    ) -> Result<(), ArchiveError> {
        let text = serde_json::to_vec_pretty(mark).map_err(|e| ArchiveError {
            path: session.path.join(EXPORTED),
            source: io::Error::other(e),
        })?;
        replace_file(&session.path, EXPORTED, &text)
    }

    /// Writes `name` into `session` atomically (a small marker file).
    pub fn write_marker(
        &self,
        session: &SessionDir,
        name: &str,
        bytes: &[u8],
    ) -> Result<(), ArchiveError> {
        replace_file(&session.path, name, bytes)
    }

    /// Deletes a finished session (see the module doc); its number is not
    /// reused.
    pub fn delete_session(&mut self, session: &SessionDir) -> Result<(), ArchiveError> {
        let last = self.next.saturating_sub(1).max(session.number);
        replace_file(&self.root, LAST_NUMBER, format!("{last}\n").as_bytes())?;
        let doomed = self.root.join(format!("{DELETING}{}", session.name()));
        fs::rename(&session.path, &doomed).map_err(ArchiveError::at(&session.path))?;
        sync_dir(&self.root)?;
        fs::remove_dir_all(&doomed).map_err(ArchiveError::at(&doomed))?;
        sync_dir(&self.root)
    }
}

/// Writes `dir/name` through a temporary file: synced, renamed, the folder
/// synced; a reader sees the old file or the new one, never a part.
fn replace_file(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), ArchiveError> {
    let tmp = dir.join(format!(".{name}.tmp"));
    let _ = fs::remove_file(&tmp);
    write_file(&tmp, bytes)?;
    let dest = dir.join(name);
    fs::rename(&tmp, &dest).map_err(ArchiveError::at(&tmp))?;
    sync_dir(dir)
}

/// The number in `session-NNNN[-label]` or `.partial-session-NNNN[-label]`.
fn session_number(name: &str) -> Option<u32> {
    let rest = name.strip_prefix(PARTIAL).unwrap_or(name);
    let rest = rest.strip_prefix(PREFIX)?;
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    digits.parse().ok()
}

/// Whether a partial folder holds a manifest whose files all have their
/// listed lengths (and checksums, where the manifest has them).
fn is_complete(dir: &Path) -> bool {
    let Ok(text) = fs::read(dir.join(MANIFEST)) else {
        return false;
    };
    let Ok(m) = serde_json::from_slice::<Manifest>(&text) else {
        return false;
    };
    m.files.iter().all(|(name, len)| {
        !name.contains('/')
            && fs::metadata(dir.join(name)).is_ok_and(|md| md.len() == *len)
            && m.sha256
                .get(name)
                .is_none_or(|want| fs::read(dir.join(name)).is_ok_and(|b| sha256_hex(&b) == *want))
    })
}

fn write_all(
    dir: &Path,
    number: u32,
    recorded_unix_s: Option<i64>,
    files: &[(String, Vec<u8>)],
) -> Result<(), ArchiveError> {
    if let Some((name, _)) = files.iter().find(|(n, _)| {
        n.is_empty()
            || n.contains('/')
            || n.starts_with('.')
            || [MANIFEST, EXPORTED, FIRST_SEEN].contains(&n.as_str())
    }) {
        return Err(ArchiveError {
            path: dir.join(name),
            source: io::Error::new(io::ErrorKind::InvalidInput, "reserved or invalid file name"),
        });
    }
    if dir.exists() {
        fs::remove_dir_all(dir).map_err(ArchiveError::at(dir))?;
    }
    fs::create_dir(dir).map_err(ArchiveError::at(dir))?;
    for (name, bytes) in files {
        write_file(&dir.join(name), bytes)?;
    }
    let manifest = Manifest {
        session: number,
        files: files
            .iter()
            .map(|(n, b)| (n.clone(), b.len() as u64))
            .collect(),
        recorded_unix_s,
        sha256: files
            .iter()
            .map(|(n, b)| (n.clone(), sha256_hex(b)))
            .collect(),
    };
    let text = serde_json::to_vec_pretty(&manifest).map_err(|e| ArchiveError {
        path: dir.join(MANIFEST),
        source: io::Error::other(e),
    })?;
    write_file(&dir.join(MANIFEST), &text)?;
    sync_dir(dir)
}

/// Creates `path` with mode 0600, writes `bytes` and syncs it.
fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ArchiveError> {
    let mut opts = OpenOptions::new();
    opts.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        opts.mode(0o600);
    }
    let mut f = opts.open(path).map_err(ArchiveError::at(path))?;
    f.write_all(bytes).map_err(ArchiveError::at(path))?;
    f.sync_all().map_err(ArchiveError::at(path))
}

fn sync_dir(dir: &Path) -> Result<(), ArchiveError> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(ArchiveError::at(dir))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn files() -> Vec<(String, Vec<u8>)> {
        vec![
            ("report.json".into(), b"{}".to_vec()),
            ("card-01.png".into(), vec![7; 100]),
        ]
    }

    #[test]
    fn sessions_are_numbered_and_private() {
        let tmp = tempfile::tempdir().unwrap();
        let (mut a, rec) = Archive::open(tmp.path()).unwrap();
        assert_eq!(rec, Recovery::default());
        let s1 = a.write_session("", &files()).unwrap();
        let s2 = a.write_session("2026-12-13 07:00", &files()).unwrap();
        assert_eq!(s1.path.file_name().unwrap(), "session-0001");
        assert_eq!(s2.path.file_name().unwrap(), "session-0002-2026-12-130700");
        assert_eq!(fs::read(s1.path.join("card-01.png")).unwrap(), vec![7; 100]);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = fs::metadata(s1.path.join("report.json"))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o777, 0o600);
        }
        let (a2, _) = Archive::open(tmp.path()).unwrap();
        assert_eq!(a2.next_number(), 3);
        assert_eq!(a2.sessions().unwrap().len(), 2);
    }

    #[test]
    fn leftovers_are_recovered_or_removed() {
        let tmp = tempfile::tempdir().unwrap();
        let (mut a, _) = Archive::open(tmp.path()).unwrap();
        a.write_session("", &files()).unwrap();
        // Complete but not renamed: recovered.
        let done = tmp.path().join(".partial-session-0002");
        write_all(&done, 2, None, &files()).unwrap();
        // A file cut short: removed.
        let cut = tmp.path().join(".partial-session-0003");
        write_all(&cut, 3, None, &files()).unwrap();
        fs::write(cut.join("card-01.png"), [7; 10]).unwrap();
        // No manifest yet: removed.
        let early = tmp.path().join(".partial-session-0004");
        fs::create_dir(&early).unwrap();
        fs::write(early.join("report.json"), b"{").unwrap();
        let (a, rec) = Archive::open(tmp.path()).unwrap();
        assert_eq!(rec.recovered, ["session-0002"]);
        assert_eq!(
            rec.removed,
            [".partial-session-0003", ".partial-session-0004"]
        );
        let numbers: Vec<u32> = a.sessions().unwrap().iter().map(|s| s.number).collect();
        assert_eq!(numbers, [1, 2]);
        assert_eq!(
            a.next_number(),
            5,
            "numbers of removed sessions are not reused"
        );
    }

    #[test]
    fn the_manifest_has_time_and_checksums_and_old_ones_load() {
        let tmp = tempfile::tempdir().unwrap();
        let (mut a, _) = Archive::open(tmp.path()).unwrap();
        let s = a
            .write_session_at("", Some(1_797_147_900), &files())
            .unwrap();
        let m = s.manifest().unwrap();
        assert_eq!(m.recorded_unix_s, Some(1_797_147_900));
        // `printf '{}' | sha256sum`
        assert_eq!(
            m.sha256["report.json"],
            "44136fa355b3678a1146ad16f7e8649e94fb4fc21fe77e8310c060f61caaff8a"
        );
        assert_eq!(m.sha256["card-01.png"], sha256_hex(&[7; 100]));
        let old = r#"{"session": 4, "files": [["report.json", 2]]}"#;
        let m: Manifest = serde_json::from_str(old).unwrap();
        assert_eq!((m.recorded_unix_s, m.sha256.len()), (None, 0));
        let s = a.write_session("", &files()).unwrap();
        let text = fs::read_to_string(s.path.join(MANIFEST)).unwrap();
        assert!(!text.contains("recorded_unix_s"), "{text}");
        let bad = vec![("exported".to_string(), vec![1])];
        assert!(a.write_session("", &bad).is_err());
        let bad = vec![("../x".to_string(), vec![1])];
        assert!(a.write_session("", &bad).is_err());
    }

    #[test]
    fn a_partial_with_a_wrong_checksum_is_removed() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join(".partial-session-0001");
        write_all(&p, 1, None, &files()).unwrap();
        // Same length, other bytes.
        fs::remove_file(p.join("card-01.png")).unwrap();
        fs::write(p.join("card-01.png"), [8; 100]).unwrap();
        let (_, rec) = Archive::open(tmp.path()).unwrap();
        assert_eq!(rec.removed, [".partial-session-0001"]);
    }

    #[test]
    fn marked_and_deleted_sessions() {
        let tmp = tempfile::tempdir().unwrap();
        let (mut a, _) = Archive::open(tmp.path()).unwrap();
        let s1 = a.write_session("", &files()).unwrap();
        let s2 = a.write_session("", &files()).unwrap();
        assert!(!s1.is_exported());
        let mark = ExportMark {
            to: "/media/x".into(),
            unix_s: Some(5),
        };
        a.mark_exported(&s1, &mark).unwrap();
        assert!(s1.is_exported());
        let back: ExportMark =
            serde_json::from_slice(&fs::read(s1.path.join(EXPORTED)).unwrap()).unwrap();
        assert_eq!(back, mark);
        a.delete_session(&s2).unwrap();
        a.delete_session(&s1).unwrap();
        assert!(a.sessions().unwrap().is_empty());
        // Every session is gone; the numbers still go on.
        let (mut a, _) = Archive::open(tmp.path()).unwrap();
        assert_eq!(a.next_number(), 3);
        assert_eq!(a.write_session("", &files()).unwrap().number, 3);
        // A deletion cut by a power cut is finished at start-up.
        fs::create_dir(tmp.path().join(".deleting-session-0003")).unwrap();
        fs::write(tmp.path().join(".deleting-session-0003/x"), b"1").unwrap();
        let (a, rec) = Archive::open(tmp.path()).unwrap();
        assert_eq!(rec.removed, [".deleting-session-0003"]);
        assert_eq!(a.next_number(), 4);
    }
}
