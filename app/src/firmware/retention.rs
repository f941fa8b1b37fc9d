//! Retention: sessions older than the board's `storage.retention_days` are
//! deleted, exported or not, each with a log line. The firmware prunes at
//! start-up and then once a day ([`Retention::tick`]);
//! `kinogram-sim prune --older-than DAYS` runs the same [`prune`] by hand.
//!
//! # Age
//!
//! Nothing is pruned while the clock is not trusted ([`super::clock`]): a
//! board that boots in 1970 would otherwise keep everything, and one whose
//! clock jumped ahead would delete everything. Until the clock is trusted
//! the firmware retries every [`PRUNE_RETRY_US`] (NTP usually synchronises
//! a few minutes after boot).
//!
//! A session's age is judged, in this order, by
//!
//! 1. the time of the recording in its manifest (`recorded_unix_s`), written
//!    when the clock was trusted at the time ([`AgeBasis::Recorded`]);
//! 2. for a session recorded while the clock was not trusted, its
//!    manifest's modification time, if that time is plausible — not before
//!    [`super::clock::MIN_PLAUSIBLE_UNIX_S`] and not in the future
//!    ([`AgeBasis::FileTime`]). An untrusted clock is usually behind (1970,
//!    or `fake-hwclock`'s last shutdown time), so such a session may look
//!    older than it is, by as long as the board was off before it, and go
//!    that much early; a board that records without NTP should have an RTC
//!    (`[clock] rtc`) or be exported often;
//! 3. otherwise (a file time from a clock that was never set) by when
//!    retention first saw the session under a trusted clock: a
//!    `first-seen` marker written into it then ([`AgeBasis::FirstSeen`]),
//!    so such a session is kept at least the full period, never deleted at
//!    once.
//!
//! A session is deleted when its age exceeds the period (strictly).
//! Deletion is power-safe ([`super::archive::Archive::delete_session`]).

use std::path::Path;

use super::archive::{Archive, ArchiveError, SessionDir, FIRST_SEEN, MANIFEST};
use super::clock::{format_utc, MIN_PLAUSIBLE_UNIX_S};

/// Seconds in a day.
pub const DAY_S: i64 = 86_400;
/// After a prune, the next one comes this much later, µs (a day).
pub const PRUNE_EVERY_US: u64 = 86_400_000_000;
/// While the clock is not trusted, the firmware tries again this often, µs.
pub const PRUNE_RETRY_US: u64 = 600_000_000;

/// What a session's age was judged by (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgeBasis {
    /// The recording's time in the manifest.
    Recorded,
    /// The manifest's modification time.
    FileTime,
    /// When retention first saw it under a trusted clock.
    FirstSeen,
}

impl AgeBasis {
    fn as_str(self) -> &'static str {
        match self {
            AgeBasis::Recorded => "recorded",
            AgeBasis::FileTime => "file time",
            AgeBasis::FirstSeen => "first seen",
        }
    }
}

/// One deleted session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Deleted {
    /// Its folder name.
    pub name: String,
    /// The time its age was judged from, Unix seconds.
    pub since_unix_s: i64,
    /// Its age, whole days.
    pub age_days: i64,
    /// What the time was taken from.
    pub basis: AgeBasis,
    /// Whether it had been exported.
    pub exported: bool,
}

impl Deleted {
    /// The log line.
    pub fn log_line(&self, days: u32) -> String {
        let since = format_utc(self.since_unix_s).unwrap_or_else(|| self.since_unix_s.to_string());
        format!(
            "retention: deleted {} ({} {since}, {} days old, more than {days}); {}",
            self.name,
            self.basis.as_str(),
            self.age_days,
            if self.exported {
                "it had been exported"
            } else {
                "it had NOT been exported"
            }
        )
    }
}

/// What [`prune`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PruneReport {
    /// Sessions deleted, oldest first.
    pub deleted: Vec<Deleted>,
    /// Sessions kept.
    pub kept: usize,
    /// Sessions that could not be judged or deleted, with why (log lines).
    pub problems: Vec<String>,
}

impl PruneReport {
    /// Every log line: one per deleted session, one per problem.
    pub fn log_lines(&self, days: u32) -> Vec<String> {
        let mut out: Vec<String> = self.deleted.iter().map(|d| d.log_line(days)).collect();
        out.extend(self.problems.iter().map(|p| format!("retention: {p}")));
        out
    }
}

/// Deletes every session of `archive` older than `days` at the trusted
/// time `now_unix_s` (see the module doc for how age is judged).
pub fn prune(
    archive: &mut Archive,
    days: u32,
    now_unix_s: i64,
) -> Result<PruneReport, ArchiveError> {
    let limit_s = i64::from(days) * DAY_S;
    let mut report = PruneReport::default();
    for s in archive.sessions()? {
        let (since, basis) = match age_basis(archive, &s, now_unix_s) {
            Ok(b) => b,
            Err(e) => {
                report
                    .problems
                    .push(format!("{}: kept, its age is unknown: {e}", s.name()));
                report.kept += 1;
                continue;
            }
        };
        let age_s = now_unix_s - since;
        if age_s <= limit_s {
            report.kept += 1;
            continue;
        }
        let exported = s.is_exported();
        match archive.delete_session(&s) {
            Ok(()) => report.deleted.push(Deleted {
                name: s.name(),
                since_unix_s: since,
                age_days: age_s / DAY_S,
                basis,
                exported,
            }),
            Err(e) => {
                report
                    .problems
                    .push(format!("{}: could not be deleted: {e}", s.name()));
                report.kept += 1;
            }
        }
    }
    Ok(report)
}

fn age_basis(
    archive: &Archive,
    s: &SessionDir,
    now_unix_s: i64,
) -> Result<(i64, AgeBasis), ArchiveError> {
    if let Some(t) = s.manifest().ok().and_then(|m| m.recorded_unix_s) {
        return Ok((t, AgeBasis::Recorded));
    }
    let plausible = MIN_PLAUSIBLE_UNIX_S..=now_unix_s + DAY_S;
    if let Some(t) = modified_unix_s(&s.path.join(MANIFEST)).filter(|t| plausible.contains(t)) {
        return Ok((t, AgeBasis::FileTime));
    }
    let marker = s.path.join(FIRST_SEEN);
    if let Some(t) = std::fs::read_to_string(&marker)
        .ok()
        .and_then(|t| t.trim().parse::<i64>().ok())
    {
        return Ok((t, AgeBasis::FirstSeen));
    }
    archive.write_marker(s, FIRST_SEEN, format!("{now_unix_s}\n").as_bytes())?;
    Ok((now_unix_s, AgeBasis::FirstSeen))
}

fn modified_unix_s(path: &Path) -> Option<i64> {
    let t = std::fs::metadata(path).ok()?.modified().ok()?;
    match t.duration_since(std::time::UNIX_EPOCH) {
        Ok(d) => i64::try_from(d.as_secs()).ok(),
        Err(e) => i64::try_from(e.duration().as_secs()).ok().map(|s| -s),
    }
}

/// The firmware's schedule: prune when due, once the clock is trusted.
#[derive(Debug, Clone)]
pub struct Retention {
    days: u32,
    next_us: u64,
    said_waiting: bool,
}

impl Retention {
    /// A schedule for a period of `days` whose first prune is due at once.
    pub fn new(days: u32) -> Self {
        Self {
            days,
            next_us: 0,
            said_waiting: false,
        }
    }

    /// The period, days.
    pub fn days(&self) -> u32 {
        self.days
    }

    /// Whether a prune (or a retry) is due at `now_us`.
    pub fn due(&self, now_us: u64) -> bool {
        now_us >= self.next_us
    }

    /// At monotonic time `now_us` with the trusted wall time `now_unix_s`:
    /// prunes if due; returns the log lines.
    pub fn tick(
        &mut self,
        now_us: u64,
        now_unix_s: Option<i64>,
        archive: &mut Archive,
    ) -> Vec<String> {
        if now_us < self.next_us {
            return Vec::new();
        }
        let Some(now) = now_unix_s else {
            self.next_us = now_us + PRUNE_RETRY_US;
            if self.said_waiting {
                return Vec::new();
            }
            self.said_waiting = true;
            return vec![format!(
                "retention: the clock is not trusted; nothing is deleted until it is \
                 (period {} days)",
                self.days
            )];
        };
        self.said_waiting = false;
        self.next_us = now_us + PRUNE_EVERY_US;
        match prune(archive, self.days, now) {
            Ok(r) => r.log_lines(self.days),
            Err(e) => vec![format!("retention: {e}")],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    const NOW: i64 = 1_797_147_900; // 2026-12-13 07:45 UTC

    fn files() -> Vec<(String, Vec<u8>)> {
        vec![("report.json".into(), b"{}".to_vec())]
    }

    fn set_mtime(s: &SessionDir, unix_s: i64) {
        let f = fs::File::options()
            .write(true)
            .open(s.path.join(MANIFEST))
            .unwrap();
        let t = if unix_s >= 0 {
            std::time::UNIX_EPOCH + std::time::Duration::from_secs(unix_s as u64)
        } else {
            std::time::UNIX_EPOCH
        };
        f.set_modified(t).unwrap();
    }

    #[test]
    fn prunes_by_recorded_time_then_file_time_then_first_seen() {
        let tmp = tempfile::tempdir().unwrap();
        let (mut a, _) = Archive::open(tmp.path()).unwrap();
        let old = a
            .write_session_at("", Some(NOW - 40 * DAY_S), &files())
            .unwrap();
        let young = a
            .write_session_at("", Some(NOW - 10 * DAY_S), &files())
            .unwrap();
        let undated_old = a.write_session("", &files()).unwrap();
        set_mtime(&undated_old, NOW - 31 * DAY_S);
        let undated_1970 = a.write_session("", &files()).unwrap();
        set_mtime(&undated_1970, 1000);
        let exactly = a
            .write_session_at("", Some(NOW - 30 * DAY_S), &files())
            .unwrap();
        a.mark_exported(
            &old,
            &crate::firmware::archive::ExportMark {
                to: "x".into(),
                unix_s: None,
            },
        )
        .unwrap();
        let r = prune(&mut a, 30, NOW).unwrap();
        let names: Vec<_> = r.deleted.iter().map(|d| d.name.as_str()).collect();
        assert_eq!(names, ["session-0001", "session-0003"], "{r:?}");
        assert_eq!(r.deleted[0].basis, AgeBasis::Recorded);
        assert!(r.deleted[0].exported);
        assert_eq!(r.deleted[1].basis, AgeBasis::FileTime);
        assert!(!r.deleted[1].exported);
        assert_eq!(r.kept, 3);
        let lines = r.log_lines(30);
        assert!(lines[0].contains("40 days old, more than 30"), "{lines:?}");
        assert!(lines[1].contains("NOT been exported"), "{lines:?}");
        assert!(young.path.is_dir() && exactly.path.is_dir());
        // The 1970 session got a first-seen mark now, and goes 30 days on.
        assert_eq!(
            fs::read_to_string(undated_1970.path.join(FIRST_SEEN)).unwrap(),
            format!("{NOW}\n")
        );
        let r = prune(&mut a, 30, NOW + 30 * DAY_S).unwrap();
        assert!(
            r.deleted.iter().all(|d| d.name != undated_1970.name()),
            "{r:?}"
        );
        let r = prune(&mut a, 30, NOW + 30 * DAY_S + 1).unwrap();
        let d = r
            .deleted
            .iter()
            .find(|d| d.name == undated_1970.name())
            .unwrap();
        assert_eq!(d.basis, AgeBasis::FirstSeen);
        // Numbers are not reused after pruning.
        let (mut a, _) = Archive::open(tmp.path()).unwrap();
        assert_eq!(a.write_session("", &files()).unwrap().number, 6);
    }

    #[test]
    fn the_schedule_waits_for_a_trusted_clock_then_runs_daily() {
        let tmp = tempfile::tempdir().unwrap();
        let (mut a, _) = Archive::open(tmp.path()).unwrap();
        a.write_session_at("", Some(NOW - 5 * DAY_S), &files())
            .unwrap();
        let mut r = Retention::new(3);
        let l = r.tick(0, None, &mut a);
        assert!(l[0].contains("not trusted"), "{l:?}");
        assert!(r.tick(PRUNE_RETRY_US, None, &mut a).is_empty(), "said once");
        assert_eq!(a.sessions().unwrap().len(), 1);
        let l = r.tick(2 * PRUNE_RETRY_US, Some(NOW), &mut a);
        assert_eq!(l.len(), 1, "{l:?}");
        assert!(a.sessions().unwrap().is_empty());
        a.write_session_at("", Some(NOW - 5 * DAY_S), &files())
            .unwrap();
        assert!(
            r.tick(3 * PRUNE_RETRY_US, Some(NOW), &mut a).is_empty(),
            "not due"
        );
        assert_eq!(a.sessions().unwrap().len(), 1);
        let l = r.tick(2 * PRUNE_RETRY_US + PRUNE_EVERY_US, Some(NOW), &mut a);
        assert_eq!(l.len(), 1, "{l:?}");
    }
}
