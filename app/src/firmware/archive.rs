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

use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

const PARTIAL: &str = ".partial-";
const PREFIX: &str = "session-";
const MANIFEST: &str = "session.json";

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
}

/// A finished session on disk.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionDir {
    /// Its number.
    pub number: u32,
    /// Its folder.
    pub path: PathBuf,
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
        let result = write_all(&partial, number, files);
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
}

/// The number in `session-NNNN[-label]` or `.partial-session-NNNN[-label]`.
fn session_number(name: &str) -> Option<u32> {
    let rest = name.strip_prefix(PARTIAL).unwrap_or(name);
    let rest = rest.strip_prefix(PREFIX)?;
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    digits.parse().ok()
}

/// Whether a partial folder holds a manifest whose files all have their
/// listed lengths.
fn is_complete(dir: &Path) -> bool {
    let Ok(text) = fs::read(dir.join(MANIFEST)) else {
        return false;
    };
    let Ok(m) = serde_json::from_slice::<Manifest>(&text) else {
        return false;
    };
    m.files.iter().all(|(name, len)| {
        !name.contains('/') && fs::metadata(dir.join(name)).is_ok_and(|md| md.len() == *len)
    })
}

fn write_all(dir: &Path, number: u32, files: &[(String, Vec<u8>)]) -> Result<(), ArchiveError> {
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
        write_all(&done, 2, &files()).unwrap();
        // A file cut short: removed.
        let cut = tmp.path().join(".partial-session-0003");
        write_all(&cut, 3, &files()).unwrap();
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
}
