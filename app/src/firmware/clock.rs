//! When the board may believe its wall clock, and the wall time as text
//! (card headers, session names) and as Unix seconds (the archive's
//! manifest, retention).
//!
//! A board without a network or a battery-backed clock boots with a wrong
//! time (1970, or the last shutdown's time restored by `fake-hwclock`), so
//! the firmware never takes the system clock on trust. It is trusted when
//!
//! 1. the kernel says it is synchronised: `adjtimex(2)` returns a state
//!    other than `TIME_ERROR` and the status lacks `STA_UNSYNC` — what
//!    `timedatectl`'s "System clock synchronized" reports; the NTP client
//!    (systemd-timesyncd, chrony) clears `STA_UNSYNC` once it has disciplined
//!    the clock, and the kernel sets it again when the estimated error grows
//!    past 16 s without updates; or
//! 2. the board file names an RTC (`[clock] rtc = "rtc0"`) and the system
//!    clock agrees with it within [`RTC_AGREEMENT_S`]. Naming an RTC means:
//!    *we trust its battery-backed time*, which the kernel (or `hwclock -s`)
//!    copies into the system clock at boot, and which an NTP-synchronised
//!    kernel writes back every 11 minutes. An RTC that reads before
//!    [`MIN_PLAUSIBLE_UNIX_S`] has lost its battery and is not trusted; one
//!    the system clock disagrees with means someone set one of the two by
//!    hand, and neither is trusted. The RTC is read through sysfs
//!    (`/sys/class/rtc/NAME/since_epoch`), which needs no ioctl.
//!
//! Otherwise there is no wall time: sessions are only numbered, cards say
//! "time unknown", and retention waits (see [`super::retention`]).
//!
//! Times are UTC ("2026-12-13 07:05 UTC"): the board knows no time zone,
//! and a local time taken from the C library is not safe to ask for once
//! the display thread runs.

use std::io;
use std::path::Path;

/// The earliest time a trusted clock can show: 2025-01-01 00:00 UTC. An
/// RTC or a file time before it comes from a clock that was never set.
pub const MIN_PLAUSIBLE_UNIX_S: i64 = 1_735_689_600;

/// How far the system clock may be from a named RTC and still be trusted,
/// seconds (the RTC has whole seconds and drifts a few seconds a day).
pub const RTC_AGREEMENT_S: i64 = 120;

/// What the board read of its clocks at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockReading {
    /// The system clock, Unix seconds.
    pub system_unix_s: i64,
    /// The kernel's verdict (`adjtimex`): synchronised by NTP. `false`
    /// when the call failed.
    pub kernel_synchronised: bool,
    /// The named RTC, Unix seconds; `None` when none is named or it could
    /// not be read.
    pub rtc_unix_s: Option<i64>,
}

/// Why a clock reading was trusted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeSource {
    /// The kernel says NTP has synchronised the clock.
    Synchronised,
    /// The system clock agrees with the RTC named in the board file.
    Rtc,
}

/// The trusted wall time in Unix seconds, or `None` when nothing vouches
/// for the system clock (see the module doc).
pub fn trusted_time(r: &ClockReading) -> Option<(i64, TimeSource)> {
    if r.kernel_synchronised && r.system_unix_s >= MIN_PLAUSIBLE_UNIX_S {
        return Some((r.system_unix_s, TimeSource::Synchronised));
    }
    let rtc = r.rtc_unix_s?;
    (rtc >= MIN_PLAUSIBLE_UNIX_S && r.system_unix_s.abs_diff(rtc) <= RTC_AGREEMENT_S.unsigned_abs())
        .then_some((r.system_unix_s, TimeSource::Rtc))
}

/// Reads RTC `name` (`rtc0`) under the sysfs class folder `class`
/// (`/sys/class/rtc`): its `since_epoch` file, Unix seconds.
pub fn read_rtc(class: &Path, name: &str) -> io::Result<i64> {
    let path = class.join(name).join("since_epoch");
    let text = std::fs::read_to_string(&path)?;
    text.trim().parse().map_err(|_| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}: not a number: {:?}", path.display(), text.trim()),
        )
    })
}

/// `unix_s` as `YYYY-MM-DD HH:MM UTC` (a card header, and through its
/// digits a session folder's name); `None` outside the calendar's range.
pub fn format_utc(unix_s: i64) -> Option<String> {
    let t = time::OffsetDateTime::from_unix_timestamp(unix_s).ok()?;
    Some(format!(
        "{:04}-{:02}-{:02} {:02}:{:02} UTC",
        t.year(),
        u8::from(t.month()),
        t.day(),
        t.hour(),
        t.minute()
    ))
}

/// Parses `YYYY-MM-DD`, `YYYY-MM-DD HH:MM` or `YYYY-MM-DD HH:MM:SS` (a `T`
/// may stand for the space; a trailing ` UTC` or `Z` is allowed) as UTC, or
/// plain Unix seconds; `None` when it is neither or not a real date.
pub fn parse_utc(text: &str) -> Option<i64> {
    let s = text.trim();
    if let Ok(n) = s.parse::<i64>() {
        return Some(n);
    }
    let s = s
        .strip_suffix("UTC")
        .or_else(|| s.strip_suffix('Z'))
        .unwrap_or(s)
        .trim_end();
    let (date, clock) = match s.split_once([' ', 'T']) {
        Some((d, c)) => (d, Some(c.trim())),
        None => (s, None),
    };
    let mut d = date.split('-');
    let year: i32 = d.next()?.parse().ok()?;
    let month: u8 = d.next()?.parse().ok()?;
    let day: u8 = d.next()?.parse().ok()?;
    if d.next().is_some() {
        return None;
    }
    let (h, m, sec) = match clock {
        None => (0, 0, 0),
        Some(c) => {
            let mut p = c.split(':');
            let h: u8 = p.next()?.parse().ok()?;
            let m: u8 = p.next()?.parse().ok()?;
            let sec: u8 = p.next().map_or(Some(0), |x| x.parse().ok())?;
            if p.next().is_some() {
                return None;
            }
            (h, m, sec)
        }
    };
    let date =
        time::Date::from_calendar_date(year, time::Month::try_from(month).ok()?, day).ok()?;
    Some(date.with_hms(h, m, sec).ok()?.assume_utc().unix_timestamp())
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: i64 = 1_797_147_900; // 2026-12-13 07:45 UTC (`date -u -d @1797147900`)

    fn reading(sync: bool, rtc: Option<i64>) -> ClockReading {
        ClockReading {
            system_unix_s: T,
            kernel_synchronised: sync,
            rtc_unix_s: rtc,
        }
    }

    #[test]
    fn only_a_synchronised_kernel_or_an_agreeing_rtc_is_trusted() {
        assert_eq!(
            trusted_time(&reading(true, None)),
            Some((T, TimeSource::Synchronised))
        );
        assert_eq!(trusted_time(&reading(false, None)), None);
        assert_eq!(
            trusted_time(&reading(false, Some(T - 30))),
            Some((T, TimeSource::Rtc))
        );
        // Disagreeing, or an RTC that lost its battery.
        assert_eq!(trusted_time(&reading(false, Some(T - 3600))), None);
        assert_eq!(trusted_time(&reading(false, Some(86_400))), None);
        // A kernel that claims sync for a 1970 clock is not believed.
        let mut r = reading(true, None);
        r.system_unix_s = 1000;
        assert_eq!(trusted_time(&r), None);
    }

    #[test]
    fn formats_and_parses_utc() {
        assert_eq!(format_utc(T).unwrap(), "2026-12-13 07:45 UTC");
        assert_eq!(format_utc(0).unwrap(), "1970-01-01 00:00 UTC");
        assert_eq!(parse_utc("2026-12-13 07:45"), Some(T));
        assert_eq!(parse_utc("2026-12-13T07:45:00Z"), Some(T));
        assert_eq!(parse_utc("2026-12-13 07:45 UTC"), Some(T));
        assert_eq!(parse_utc(&T.to_string()), Some(T));
        assert_eq!(parse_utc("2026-12-13"), Some(T - 7 * 3600 - 45 * 60));
        assert_eq!(parse_utc("2026-02-30"), None);
        assert_eq!(parse_utc("2026-12-13 25:00"), None);
        assert_eq!(parse_utc("yesterday"), None);
        for t in [0, MIN_PLAUSIBLE_UNIX_S, T, T + 59] {
            let s = format_utc(t).unwrap();
            assert_eq!(parse_utc(&s), Some(t - t.rem_euclid(60)), "{s}");
        }
    }

    #[test]
    fn reads_an_rtc_from_sysfs() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("rtc0")).unwrap();
        std::fs::write(dir.path().join("rtc0/since_epoch"), format!("{T}\n")).unwrap();
        assert_eq!(read_rtc(dir.path(), "rtc0").unwrap(), T);
        assert!(read_rtc(dir.path(), "rtc1").is_err());
        std::fs::write(dir.path().join("rtc0/since_epoch"), "x").unwrap();
        assert!(read_rtc(dir.path(), "rtc0").is_err());
    }
}
