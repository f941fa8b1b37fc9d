//! `kinogram-sim export --archive DIR --to DIR` and `kinogram-sim prune
//! --archive DIR --older-than DAYS`: the board's export and retention
//! ([`kinogram::firmware::export`], [`kinogram::firmware::retention`]) run
//! by hand on an archive folder, with the same code. This machine's clock
//! is taken as trusted (or `--now`). Every failure is a [`SimError`], which
//! the binary prints as one line with exit status 2; so is an export that
//! stopped (full, read-only or removed target).

use std::path::Path;
use std::time::Instant;

use kinogram::config::check_retention_days;
use kinogram::firmware::archive::Archive;
use kinogram::firmware::clock::parse_utc;
use kinogram::firmware::export::{export_all, MountedStick};
use kinogram::firmware::retention::prune;

use crate::SimError;

/// This machine's clock, Unix seconds.
fn system_now() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_secs()).unwrap_or(i64::MAX))
}

/// Opens an existing archive folder (settling leftovers of a power cut).
fn open_archive(dir: &Path) -> Result<Archive, SimError> {
    if !dir.is_dir() {
        return Err(SimError::format(
            dir.display(),
            "no such archive folder (--archive)",
        ));
    }
    Archive::open(dir)
        .map(|(a, _)| a)
        .map_err(|e| SimError::format(dir.display(), e.to_string()))
}

/// Exports every session of `archive` not yet exported into `to` (created
/// if missing); returns the summary line.
pub fn export_command(archive: &Path, to: &Path) -> Result<String, SimError> {
    let a = open_archive(archive)?;
    if let Some(parent) = to.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| SimError::io(parent.display(), &e))?;
    }
    let start = Instant::now();
    let s = export_all(&a, to, &mut MountedStick, Some(system_now()), |_, _| {});
    let ms = start.elapsed().as_secs_f64() * 1000.0;
    let mut lines: Vec<String> = s
        .skipped
        .iter()
        .map(|(name, why)| format!("skipped {name}: {why}"))
        .collect();
    if let Some(e) = &s.stopped {
        let (title, detail) = e.message(s.done(), s.pending);
        lines.push(format!("{title}: {detail}"));
        lines.push(e.to_string());
        return Err(SimError::new(
            to.display(),
            kinogram_hal::ErrorKind::Other,
            lines.join("; "),
        ));
    }
    lines.push(format!(
        "{}: {} session(s) copied and verified ({} bytes, {ms:.0} ms), {} already there, {} skipped -> {}",
        archive.display(),
        s.exported.len(),
        s.bytes,
        s.already.len(),
        s.skipped.len(),
        to.display()
    ));
    Ok(lines.join("\n"))
}

/// Deletes the sessions of `archive` older than `older_than` days at `now`
/// (`YYYY-MM-DD[ HH:MM]` UTC or Unix seconds; default this machine's
/// clock); returns the log lines.
pub fn prune_command(
    archive: &Path,
    older_than: &str,
    now: Option<&str>,
) -> Result<String, SimError> {
    let days: i64 = older_than.trim().parse().map_err(|_| {
        SimError::format(
            "--older-than",
            format!("{older_than:?} is not a whole number of days"),
        )
    })?;
    let days = check_retention_days(days).map_err(|m| SimError::format("--older-than", m))?;
    let now = match now {
        None => system_now(),
        Some(t) => parse_utc(t).ok_or_else(|| {
            SimError::format(
                "--now",
                format!("{t:?} is not YYYY-MM-DD[ HH:MM] or Unix seconds"),
            )
        })?,
    };
    let mut a = open_archive(archive)?;
    let r =
        prune(&mut a, days, now).map_err(|e| SimError::format(archive.display(), e.to_string()))?;
    let mut lines = r.log_lines(days);
    lines.push(format!(
        "{}: {} session(s) deleted, {} kept (older than {days} days)",
        archive.display(),
        r.deleted.len(),
        r.kept
    ));
    Ok(lines.join("\n"))
}
