//! A full disk: on a small tmpfs, sessions are written until the storage
//! runs out. The failing write must report a full disk, leave no partial
//! folder, and every earlier session must stay complete; once space is
//! freed, writing works again. Needs permission to mount a tmpfs (root, as
//! on the CI machine); elsewhere it is skipped with a message.

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use kinogram::firmware::archive::Archive;

/// A mounted tmpfs, unmounted on drop (before its parent folder goes).
struct Tmpfs {
    point: PathBuf,
    _parent: tempfile::TempDir,
}

impl Tmpfs {
    fn mount(kib: u32) -> Option<Self> {
        let dir = tempfile::tempdir().unwrap();
        let point = dir.path().join("small");
        std::fs::create_dir(&point).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={kib}k"), "tmpfs"])
            .arg(&point)
            .status()
            .is_ok_and(|s| s.success());
        ok.then_some(Self {
            point,
            _parent: dir,
        })
    }

    fn path(&self) -> &Path {
        &self.point
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.point).status();
    }
}

fn files(kib: usize) -> Vec<(String, Vec<u8>)> {
    vec![
        ("report.json".into(), b"{}".to_vec()),
        ("card-01.png".into(), vec![1; kib * 1024]),
    ]
}

#[test]
fn a_full_disk_is_reported_and_older_sessions_survive() {
    let Some(fs) = Tmpfs::mount(256) else {
        eprintln!("skipped: cannot mount a tmpfs here (needs root)");
        return;
    };
    let (mut archive, _) = Archive::open(fs.path()).unwrap();
    let mut written = Vec::new();
    let err = loop {
        match archive.write_session("", &files(40)) {
            Ok(s) => written.push(s),
            Err(e) => break e,
        }
        assert!(written.len() < 20, "the disk never filled");
    };
    assert!(err.is_disk_full(), "{err}");
    assert!(written.len() >= 3, "{} sessions fitted", written.len());
    let (archive, recovery) = Archive::open(fs.path()).unwrap();
    assert!(
        recovery.removed.is_empty() && recovery.recovered.is_empty(),
        "{recovery:?}"
    );
    for s in &written {
        assert_eq!(
            std::fs::read(s.path.join("card-01.png")).unwrap(),
            vec![1; 40 * 1024]
        );
    }
    assert_eq!(archive.sessions().unwrap().len(), written.len());
    // Free space, and the next session fits again.
    std::fs::remove_dir_all(&written[0].path).unwrap();
    let (mut archive, _) = Archive::open(fs.path()).unwrap();
    archive.write_session("", &files(40)).unwrap();
}
