//! Button gestures: short, long and double presses from debounced edges.
//!
//! The button driver reports debounced edges with their times
//! ([`kinogram_hal::ButtonEvent`]); this turns them into what the user meant.
//! A pure state machine: time comes in with every call, nothing reads a
//! clock (smoltcp style), so tests script it exactly.
//!
//! - **Long**: the button has been held for `long_ms`. Reported as soon as
//!   the threshold passes (from [`GestureDecoder::poll`]), not at release,
//!   so the device reacts while the finger is still down; the release that
//!   follows is swallowed.
//! - **Short**: pressed and released before `long_ms`. When double presses
//!   are enabled it is held back for `double_ms` after the release, and a
//!   second press inside that window makes a **Double** instead (reported
//!   at the second release). With double presses disabled a short press is
//!   reported at its release, with no delay.
//! - A release without a press, or a press while already down (a lost
//!   edge), is tolerated: the decoder resynchronises on the next edge.

use kinogram_hal::{ButtonEvent, ButtonEventKind};

/// What the user did with the button.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gesture {
    /// A short press.
    Short,
    /// A press held for the long-press time.
    Long,
    /// Two short presses in quick succession.
    Double,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Up,
    /// Down since `t`.
    Down {
        t: u64,
        second: bool,
    },
    /// A long press was reported; waiting for the release.
    LongHeld,
    /// A short press was released at `t`; a second may follow.
    Pending {
        t: u64,
    },
}

/// Edges in, gestures out; see the module doc.
#[derive(Debug, Clone)]
pub struct GestureDecoder {
    long_us: u64,
    double_us: u64,
    doubles: bool,
    phase: Phase,
}

impl GestureDecoder {
    /// A decoder with the board's thresholds in milliseconds.
    pub fn new(long_ms: u32, double_ms: u32) -> Self {
        Self {
            long_us: u64::from(long_ms) * 1000,
            double_us: u64::from(double_ms) * 1000,
            doubles: false,
            phase: Phase::Up,
        }
    }

    /// Enables or disables double presses (only some screens use them, and
    /// elsewhere a short press should not wait).
    pub fn set_doubles(&mut self, on: bool) {
        self.doubles = on;
        if !on {
            if let Phase::Pending { .. } = self.phase {
                self.phase = Phase::Up;
            }
        }
    }

    /// Feeds one edge; returns a gesture it completes.
    pub fn edge(&mut self, e: ButtonEvent) -> Option<Gesture> {
        let t = e.timestamp_us;
        // A gesture that timed out before this edge comes first.
        let due = self.poll(t);
        let now = match (self.phase, e.kind) {
            (Phase::Up, ButtonEventKind::Pressed) => {
                self.phase = Phase::Down { t, second: false };
                None
            }
            (Phase::Pending { .. }, ButtonEventKind::Pressed) => {
                self.phase = Phase::Down { t, second: true };
                None
            }
            (Phase::Down { t: t0, second }, ButtonEventKind::Released) => {
                if t.saturating_sub(t0) >= self.long_us {
                    self.phase = Phase::Up;
                    Some(Gesture::Long)
                } else if second {
                    self.phase = Phase::Up;
                    Some(Gesture::Double)
                } else if self.doubles {
                    self.phase = Phase::Pending { t };
                    None
                } else {
                    self.phase = Phase::Up;
                    Some(Gesture::Short)
                }
            }
            (Phase::LongHeld, ButtonEventKind::Released) => {
                self.phase = Phase::Up;
                None
            }
            // Lost edges: a second press while down restarts the press; a
            // release while up is dropped.
            (Phase::Down { .. } | Phase::LongHeld, ButtonEventKind::Pressed) => {
                self.phase = Phase::Down { t, second: false };
                None
            }
            (Phase::Up | Phase::Pending { .. }, ButtonEventKind::Released) => None,
        };
        due.or(now)
    }

    /// Reports a gesture that completes by time passing: a long press
    /// reaching its threshold, or a short press whose double window closed.
    pub fn poll(&mut self, now_us: u64) -> Option<Gesture> {
        match self.phase {
            Phase::Down { t, .. } if now_us.saturating_sub(t) >= self.long_us => {
                self.phase = Phase::LongHeld;
                Some(Gesture::Long)
            }
            Phase::Pending { t } if now_us.saturating_sub(t) >= self.double_us => {
                self.phase = Phase::Up;
                Some(Gesture::Short)
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(kind: ButtonEventKind, ms: u64) -> ButtonEvent {
        ButtonEvent {
            kind,
            timestamp_us: ms * 1000,
        }
    }

    fn run(d: &mut GestureDecoder, script: &[(char, u64)], until_ms: u64) -> Vec<(Gesture, u64)> {
        let mut out = Vec::new();
        let mut next = script.iter().peekable();
        for ms in 0..=until_ms {
            while let Some(&&(k, at)) = next.peek() {
                if at != ms {
                    break;
                }
                let kind = if k == 'd' {
                    ButtonEventKind::Pressed
                } else {
                    ButtonEventKind::Released
                };
                if let Some(g) = d.edge(ev(kind, at)) {
                    out.push((g, ms));
                }
                next.next();
            }
            if let Some(g) = d.poll(ms * 1000) {
                out.push((g, ms));
            }
        }
        out
    }

    #[test]
    fn short_press_without_doubles_is_immediate() {
        let mut d = GestureDecoder::new(800, 400);
        let g = run(&mut d, &[('d', 10), ('u', 100)], 2000);
        assert_eq!(g, [(Gesture::Short, 100)]);
    }

    #[test]
    fn long_press_fires_while_held_and_swallows_the_release() {
        let mut d = GestureDecoder::new(800, 400);
        let g = run(&mut d, &[('d', 10), ('u', 2000)], 3000);
        assert_eq!(g, [(Gesture::Long, 810)]);
    }

    #[test]
    fn doubles_wait_for_the_window() {
        let mut d = GestureDecoder::new(800, 400);
        d.set_doubles(true);
        let g = run(
            &mut d,
            &[
                ('d', 10),
                ('u', 100),
                ('d', 300),
                ('u', 380),
                ('d', 1000),
                ('u', 1100),
            ],
            3000,
        );
        assert_eq!(g, [(Gesture::Double, 380), (Gesture::Short, 1500)]);
    }

    #[test]
    fn lost_edges_resynchronise() {
        let mut d = GestureDecoder::new(800, 400);
        let g = run(&mut d, &[('u', 5), ('d', 10), ('d', 50), ('u', 100)], 1000);
        assert_eq!(g, [(Gesture::Short, 100)]);
    }
}
