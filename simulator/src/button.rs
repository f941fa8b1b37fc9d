//! [`ScriptedButton`]: the record button as a timeline of presses, replayed
//! against a [`SimClock`] that the simulation advances (usually to each
//! frame's timestamp).
//!
//! A script lists presses as `time[:hold]` in seconds, separated by commas:
//! `"1.0,4.5:1.2"` presses at 1.0 s for the default 0.1 s and at 4.5 s for
//! 1.2 s. An entry may name its gesture: `press@T` is a short press
//! (`press@T:HOLD` with a hold), `long@T` a press held [`LONG_HOLD_US`]
//! (longer than any board's long-press time), `double@T` two short presses
//! [`DOUBLE_GAP_US`] apart; so `"press@1.0,press@6.5,long@12"` records from
//! 1 s to 6.5 s and prints with a long press at 12 s. Times are decimal with at most six fractional digits and convert
//! to microseconds exactly (no floats). Presses must be in time order and each
//! must start after the previous one is released, as a debounced button
//! reports them.
//!
//! [`RecordButton::poll_event`] returns each `Pressed` / `Released` edge
//! whose time is at or before the clock, in order, exactly once; the event
//! carries its scripted time, not the clock's.

use std::convert::Infallible;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use kinogram_hal::{ButtonEvent, ButtonEventKind, ErrorType, RecordButton};

use crate::SimError;

/// Hold time of a press whose script entry gives none: 0.1 s.
pub const DEFAULT_HOLD_US: u64 = 100_000;

/// Hold of a `long@T` entry: 2.5 s.
pub const LONG_HOLD_US: u64 = 2_500_000;
/// Release-to-press gap of a `double@T` entry: 0.15 s.
pub const DOUBLE_GAP_US: u64 = 150_000;

/// Name of the input in script errors.
const SCRIPT: &str = "button script";

/// A shared simulated clock in microseconds. Clones share one time, so the
/// loop that reads frames can advance the clock a button polls.
#[derive(Debug, Clone, Default)]
pub struct SimClock(Arc<AtomicU64>);

impl SimClock {
    /// A clock at 0 µs.
    pub fn new() -> Self {
        Self::default()
    }

    /// The current time in microseconds.
    pub fn now_us(&self) -> u64 {
        self.0.load(Ordering::Acquire)
    }

    /// Sets the time (it may go backwards; the button only compares).
    pub fn set_us(&self, us: u64) {
        self.0.store(us, Ordering::Release);
    }

    /// Moves the time forward by `us`, saturating.
    pub fn advance_us(&self, us: u64) {
        // fetch_update never fails with a closure that always returns Some.
        let _ = self
            .0
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |t| {
                Some(t.saturating_add(us))
            });
    }
}

/// One scripted press, in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Press {
    /// When the button goes down.
    pub at_us: u64,
    /// How long it stays down, above 0.
    pub hold_us: u64,
}

/// A button that replays a scripted timeline of presses.
///
/// ```
/// use kinogram_hal::{ButtonEventKind, RecordButton};
/// use kinogram_sim::button::{ScriptedButton, SimClock};
///
/// let clock = SimClock::new();
/// let mut button = ScriptedButton::parse("1.0,4.5:1.2", clock.clone())?;
/// assert_eq!(button.poll_event(), Ok(None));
/// clock.set_us(1_050_000); // the frame loop moves the clock
/// let down = button.poll_event().ok().flatten().expect("pressed at 1.0 s");
/// assert_eq!((down.kind, down.timestamp_us), (ButtonEventKind::Pressed, 1_000_000));
/// assert_eq!(button.poll_event(), Ok(None)); // released only at 1.1 s
/// # Ok::<(), kinogram_sim::SimError>(())
/// ```
#[derive(Debug, Clone)]
pub struct ScriptedButton {
    presses: Vec<Press>,
    clock: SimClock,
    /// Index of the next edge: press `next / 2`, down if even, up if odd.
    next: usize,
}

impl ScriptedButton {
    /// A button replaying `presses`, which must be in order and must not
    /// overlap (each starts after the previous release), with holds above 0.
    pub fn new(presses: Vec<Press>, clock: SimClock) -> Result<Self, SimError> {
        let mut released: Option<u64> = None;
        for (i, p) in presses.iter().enumerate() {
            let n = i + 1;
            if p.hold_us == 0 {
                return Err(SimError::format(
                    SCRIPT,
                    format!("press {n} at {}: hold time must be above 0", secs(p.at_us)),
                ));
            }
            if let Some(r) = released {
                if p.at_us <= r {
                    return Err(SimError::format(
                        SCRIPT,
                        format!(
                            "press {n} at {} starts before the previous press is released \
                             (at {}); presses must be in time order",
                            secs(p.at_us),
                            secs(r)
                        ),
                    ));
                }
            }
            released = Some(p.at_us.checked_add(p.hold_us).ok_or_else(|| {
                SimError::format(SCRIPT, format!("press {n}: release time overflows"))
            })?);
        }
        Ok(Self {
            presses,
            clock,
            next: 0,
        })
    }

    /// Parses a script like `"1.0,4.5:1.2"` (see the module doc). An empty
    /// or blank script is a button that is never pressed.
    pub fn parse(script: &str, clock: SimClock) -> Result<Self, SimError> {
        let mut presses = Vec::new();
        if !script.trim().is_empty() {
            for (i, entry) in script.split(',').enumerate() {
                let n = i + 1;
                let entry = entry.trim();
                let (kind, timing) = match entry.split_once('@') {
                    Some((k, rest)) => (k.trim(), rest.trim()),
                    None => ("press", entry),
                };
                let (at, hold) = match timing.split_once(':') {
                    Some((a, h)) => (a.trim(), Some(h.trim())),
                    None => (timing, None),
                };
                let bad = |what: &str| {
                    SimError::format(
                        SCRIPT,
                        format!(
                            "entry {n} '{entry}': bad {what} (expected seconds like 1.5, \
                             at most 6 decimals; entries are time[:hold], comma-separated)"
                        ),
                    )
                };
                let at_us = parse_seconds(at).ok_or_else(|| bad("press time"))?;
                let hold_us = match hold {
                    Some(h) => parse_seconds(h).ok_or_else(|| bad("hold time"))?,
                    None => DEFAULT_HOLD_US,
                };
                match (kind, hold) {
                    ("press", _) => presses.push(Press { at_us, hold_us }),
                    ("long", None) => presses.push(Press {
                        at_us,
                        hold_us: LONG_HOLD_US,
                    }),
                    ("double", None) => {
                        presses.push(Press {
                            at_us,
                            hold_us: DEFAULT_HOLD_US,
                        });
                        presses.push(Press {
                            at_us: at_us + DEFAULT_HOLD_US + DOUBLE_GAP_US,
                            hold_us: DEFAULT_HOLD_US,
                        });
                    }
                    ("long" | "double", Some(_)) => {
                        return Err(bad("entry (no hold time for long@ or double@)"))
                    }
                    _ => return Err(bad("gesture (expected press@, long@ or double@)")),
                }
            }
        }
        Self::new(presses, clock)
    }

    /// The scripted presses.
    pub fn presses(&self) -> &[Press] {
        &self.presses
    }

    /// The clock this button polls against.
    pub fn clock(&self) -> &SimClock {
        &self.clock
    }

    /// Whether every edge has been reported.
    pub fn is_finished(&self) -> bool {
        self.next >= 2 * self.presses.len()
    }

    fn edge(&self, k: usize) -> Option<ButtonEvent> {
        let p = self.presses.get(k / 2)?;
        Some(if k.is_multiple_of(2) {
            ButtonEvent {
                kind: ButtonEventKind::Pressed,
                timestamp_us: p.at_us,
            }
        } else {
            ButtonEvent {
                kind: ButtonEventKind::Released,
                timestamp_us: p.at_us + p.hold_us,
            }
        })
    }
}

impl ErrorType for ScriptedButton {
    type Error = Infallible;
}

impl RecordButton for ScriptedButton {
    fn poll_event(&mut self) -> Result<Option<ButtonEvent>, Infallible> {
        let now = self.clock.now_us();
        match self.edge(self.next) {
            Some(e) if e.timestamp_us <= now => {
                self.next += 1;
                Ok(Some(e))
            }
            _ => Ok(None),
        }
    }
}

/// `"4.5"` → 4_500_000. Non-negative decimals with at most 6 fractional
/// digits; `None` for anything else.
pub fn parse_seconds(s: &str) -> Option<u64> {
    let (int, frac) = s.split_once('.').unwrap_or((s, ""));
    if (int.is_empty() && frac.is_empty())
        || frac.len() > 6
        || !int.bytes().chain(frac.bytes()).all(|b| b.is_ascii_digit())
    {
        return None;
    }
    let whole: u64 = if int.is_empty() { 0 } else { int.parse().ok()? };
    let mut micros: u64 = if frac.is_empty() {
        0
    } else {
        frac.parse().ok()?
    };
    for _ in frac.len()..6 {
        micros *= 10;
    }
    whole.checked_mul(1_000_000)?.checked_add(micros)
}

/// Microseconds as seconds for messages: `4_500_000` → `4.5 s`.
fn secs(us: u64) -> String {
    let frac = format!("{:06}", us % 1_000_000);
    let frac = frac.trim_end_matches('0');
    if frac.is_empty() {
        format!("{} s", us / 1_000_000)
    } else {
        format!("{}.{frac} s", us / 1_000_000)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_parse_exactly() {
        assert_eq!(parse_seconds("1.0"), Some(1_000_000));
        assert_eq!(parse_seconds("4.5"), Some(4_500_000));
        assert_eq!(parse_seconds("0.000001"), Some(1));
        assert_eq!(parse_seconds(".25"), Some(250_000));
        assert_eq!(parse_seconds("3"), Some(3_000_000));
        assert_eq!(parse_seconds("2."), Some(2_000_000));
        for bad in ["", ".", "-1", "1e3", "0.0000001", "1.2.3", " 1", "x"] {
            assert_eq!(parse_seconds(bad), None, "{bad:?}");
        }
        assert_eq!(secs(4_500_000), "4.5 s");
        assert_eq!(secs(2_000_000), "2 s");
    }

    #[test]
    fn named_gestures_expand_to_presses() {
        let b = ScriptedButton::parse("press@1.0,long@2,double@6,press@9:0.3", SimClock::new())
            .unwrap();
        let p: Vec<(u64, u64)> = b.presses().iter().map(|p| (p.at_us, p.hold_us)).collect();
        assert_eq!(
            p,
            [
                (1_000_000, DEFAULT_HOLD_US),
                (2_000_000, LONG_HOLD_US),
                (6_000_000, DEFAULT_HOLD_US),
                (6_250_000, DEFAULT_HOLD_US),
                (9_000_000, 300_000)
            ]
        );
        for bad in ["tap@1", "long@1:2", "press@", "@1"] {
            assert!(
                ScriptedButton::parse(bad, SimClock::new()).is_err(),
                "{bad}"
            );
        }
    }

    #[test]
    fn clock_clones_share_time() {
        let a = SimClock::new();
        let b = a.clone();
        a.set_us(10);
        b.advance_us(5);
        assert_eq!(a.now_us(), 15);
        a.advance_us(u64::MAX);
        assert_eq!(b.now_us(), u64::MAX);
    }
}
