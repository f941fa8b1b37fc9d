//! The record button, the status LED and the e-paper module's WAKE_UP and
//! RESET lines on the Linux GPIO character device (uAPI v2, `gpiocdev`;
//! cargo feature `gpio`), and the logic above the button's edge events,
//! which needs no device and is always built.
//!
//! # From edges to presses
//!
//! 1. [`EdgeSource`] gives raw edges with kernel timestamps, already in
//!    logical terms (`active` = pressed: an active-low button is requested
//!    active-low, so the kernel inverts it).
//! 2. [`Debouncer`]: the kernel debounces when the request carries a
//!    debounce period (gpiolib-cdev does it in software for chips that
//!    cannot, since Linux 5.10). Where the request with a period is
//!    refused, [`CdevEdges::open`] requests the line without one and
//!    [`Button`] debounces in user space instead: a new level counts once it
//!    has held for the period, stamped with the edge that began it; bounces
//!    shorter than the period vanish. With a zero period edges pass through.
//! 3. [`PressDetector`]: a press held at least the long-press time is
//!    reported as [`PressKind::Long`] as soon as that time has passed (from
//!    [`Button::poll_press`]'s clock reading, so the user gets feedback while
//!    still holding), else a [`PressKind::Short`] on release.
//! 4. [`RecordSwitch`]: a short press starts or stops recording, a long
//!    press while recording cancels it; the status LED is on exactly while
//!    recording.
//!
//! Clocks: edge timestamps are `CLOCK_MONOTONIC` nanoseconds (the uAPI v2
//! default), reported in microseconds; [`EdgeSource::now_us`] reads the
//! same clock, which is also the V4L2 buffer clock, so presses and frames
//! compare directly.

use crate::button::{ButtonEvent, ButtonEventKind, RecordButton};
use crate::error::{Error, ErrorType};

/// A raw, logical edge of the button line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Edge {
    /// The line became active (pressed) rather than inactive.
    pub active: bool,
    /// Kernel timestamp, microseconds of `CLOCK_MONOTONIC`.
    pub timestamp_us: u64,
}

/// Where edges come from: a GPIO line request, or a script in tests.
pub trait EdgeSource {
    /// The source's error.
    type Error: Error;

    /// The next edge that has already happened, without waiting.
    fn next_edge(&mut self) -> Result<Option<Edge>, Self::Error>;

    /// The current time on the edges' clock, in microseconds.
    fn now_us(&mut self) -> u64;
}

/// User-space debouncing for lines whose request has no kernel debounce.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Debouncer {
    period_us: u64,
    stable: bool,
    /// A level different from `stable`, and since when it has held.
    pending: Option<Edge>,
}

impl Debouncer {
    /// A debouncer with `period_us`, starting released.
    pub fn new(period_us: u64) -> Self {
        Self {
            period_us,
            stable: false,
            pending: None,
        }
    }

    /// The debounced level.
    pub fn level(&self) -> bool {
        self.stable
    }

    /// Feeds a raw edge; returns a debounced edge that this edge proves
    /// (the previous level held for the period).
    pub fn feed(&mut self, edge: Edge) -> Option<Edge> {
        if self.period_us == 0 {
            if edge.active == self.stable {
                return None;
            }
            self.stable = edge.active;
            return Some(edge);
        }
        let done = self.tick(edge.timestamp_us);
        if edge.active == self.stable {
            self.pending = None;
        } else if self.pending.is_none() {
            self.pending = Some(edge);
        }
        done
    }

    /// Commits a pending level that has held for the period by `now_us`.
    pub fn tick(&mut self, now_us: u64) -> Option<Edge> {
        match self.pending {
            Some(p) if now_us.saturating_sub(p.timestamp_us) >= self.period_us => {
                self.pending = None;
                self.stable = p.active;
                Some(p)
            }
            _ => None,
        }
    }
}

/// Short or long.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PressKind {
    /// Released before the long-press time.
    Short,
    /// Held at least the long-press time.
    Long,
}

/// One press of the button.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Press {
    /// Short or long.
    pub kind: PressKind,
    /// When the button went down, microseconds.
    pub pressed_at_us: u64,
}

/// Tells short presses from long ones (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PressDetector {
    long_us: u64,
    down_at: Option<u64>,
    reported: bool,
}

impl PressDetector {
    /// Presses held at least `long_us` are long.
    pub fn new(long_us: u64) -> Self {
        Self {
            long_us,
            down_at: None,
            reported: false,
        }
    }

    /// Feeds a debounced edge.
    pub fn feed(&mut self, ev: ButtonEvent) -> Option<Press> {
        match ev.kind {
            ButtonEventKind::Pressed => {
                self.down_at = Some(ev.timestamp_us);
                self.reported = false;
                None
            }
            ButtonEventKind::Released => {
                let down = self.down_at.take()?;
                if self.reported {
                    return None;
                }
                let kind = if ev.timestamp_us.saturating_sub(down) >= self.long_us {
                    PressKind::Long
                } else {
                    PressKind::Short
                };
                Some(Press {
                    kind,
                    pressed_at_us: down,
                })
            }
        }
    }

    /// Reports a press still held at `now_us` once it has become long.
    pub fn tick(&mut self, now_us: u64) -> Option<Press> {
        let down = self.down_at?;
        if !self.reported && now_us.saturating_sub(down) >= self.long_us {
            self.reported = true;
            return Some(Press {
                kind: PressKind::Long,
                pressed_at_us: down,
            });
        }
        None
    }
}

/// The button: debounced edges ([`RecordButton`]) and presses
/// ([`Button::poll_press`]) over an [`EdgeSource`].
#[derive(Debug)]
pub struct Button<E> {
    edges: E,
    debounce: Debouncer,
    presses: PressDetector,
    /// Debounced edges not yet handed out by `poll_event` (at most two per
    /// raw edge: the committed one and, with a zero period, none).
    queued: [Option<ButtonEvent>; 2],
}

fn event(e: Edge) -> ButtonEvent {
    ButtonEvent {
        kind: if e.active {
            ButtonEventKind::Pressed
        } else {
            ButtonEventKind::Released
        },
        timestamp_us: e.timestamp_us,
    }
}

impl<E: EdgeSource> Button<E> {
    /// A button on `edges`; `soft_debounce_us` is 0 when the kernel
    /// debounces, and `long_press_us` the long-press time.
    pub fn new(edges: E, soft_debounce_us: u64, long_press_us: u64) -> Self {
        Self {
            edges,
            debounce: Debouncer::new(soft_debounce_us),
            presses: PressDetector::new(long_press_us),
            queued: [None; 2],
        }
    }

    /// The edge source back.
    pub fn into_inner(self) -> E {
        self.edges
    }

    fn push(&mut self, e: Edge) {
        let ev = event(e);
        if let Some(slot) = self.queued.iter_mut().find(|s| s.is_none()) {
            *slot = Some(ev);
        }
    }

    fn pop(&mut self) -> Option<ButtonEvent> {
        let first = self.queued[0].take();
        self.queued[0] = self.queued[1].take();
        first
    }

    /// Reads edges until one debounced edge is ready, or none is waiting.
    fn next_debounced(&mut self) -> Result<Option<ButtonEvent>, E::Error> {
        loop {
            if let Some(ev) = self.pop() {
                return Ok(Some(ev));
            }
            match self.edges.next_edge()? {
                Some(raw) => {
                    if let Some(e) = self.debounce.feed(raw) {
                        self.push(e);
                    }
                }
                None => {
                    let now = self.edges.now_us();
                    return Ok(self.debounce.tick(now).map(event));
                }
            }
        }
    }

    /// The next press, short (on release) or long (once held long enough).
    /// Call it at least every few tens of milliseconds.
    pub fn poll_press(&mut self) -> Result<Option<Press>, E::Error> {
        while let Some(ev) = self.next_debounced()? {
            if let Some(p) = self.presses.feed(ev) {
                return Ok(Some(p));
            }
        }
        let now = self.edges.now_us();
        Ok(self.presses.tick(now))
    }
}

impl<E: EdgeSource> ErrorType for Button<E> {
    type Error = E::Error;
}

impl<E: EdgeSource> RecordButton for Button<E> {
    fn poll_event(&mut self) -> Result<Option<ButtonEvent>, E::Error> {
        self.next_debounced()
    }
}

/// A status LED.
pub trait Led {
    /// The LED's error.
    type Error: Error;
    /// Turns it on or off.
    fn set(&mut self, on: bool) -> Result<(), Self::Error>;
}

/// What a press asks of the firmware.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Start recording (short press while idle).
    Start,
    /// Stop recording and make cards (short press while recording).
    Stop,
    /// Drop the recording (long press while recording).
    Cancel,
    /// A long press while idle (the firmware decides: reprint, status).
    LongIdle,
}

/// Start/stop on short presses, cancel on a long one, the LED on while
/// recording.
#[derive(Debug)]
pub struct RecordSwitch<L> {
    led: Option<L>,
    recording: bool,
}

impl<L: Led> RecordSwitch<L> {
    /// Idle, with the LED (if any) off.
    pub fn new(mut led: Option<L>) -> Result<Self, L::Error> {
        if let Some(l) = led.as_mut() {
            l.set(false)?;
        }
        Ok(Self {
            led,
            recording: false,
        })
    }

    /// Whether recording.
    pub fn recording(&self) -> bool {
        self.recording
    }

    /// Sets the state from outside (the firmware stops a recording that
    /// filled its budget).
    pub fn set_recording(&mut self, on: bool) -> Result<(), L::Error> {
        self.recording = on;
        match self.led.as_mut() {
            Some(l) => l.set(on),
            None => Ok(()),
        }
    }

    /// Applies a press.
    pub fn press(&mut self, p: Press) -> Result<Action, L::Error> {
        let action = match (p.kind, self.recording) {
            (PressKind::Short, false) => Action::Start,
            (PressKind::Short, true) => Action::Stop,
            (PressKind::Long, true) => Action::Cancel,
            (PressKind::Long, false) => Action::LongIdle,
        };
        match action {
            Action::Start => self.set_recording(true)?,
            Action::Stop | Action::Cancel => self.set_recording(false)?,
            Action::LongIdle => {}
        }
        Ok(action)
    }
}

#[cfg(feature = "gpio")]
pub use cdev::*;

#[cfg(feature = "gpio")]
mod cdev {
    use core::fmt;
    use std::path::PathBuf;
    use std::time::Duration;

    use gpiocdev::line::{Bias as LineBias, EdgeDetection, EdgeKind, Value};
    use gpiocdev::Request;

    use super::{Edge, EdgeSource, Led};
    use crate::error::{Error, ErrorKind};

    /// Which line: a chip and an offset, or a line name (as the device
    /// tree names it, e.g. `GPIO17` on a Raspberry Pi).
    #[derive(Debug, Clone, PartialEq, Eq)]
    pub enum LineId {
        /// `chip` is a path (`/dev/gpiochip0`) or a name (`gpiochip0`).
        Offset {
            /// The chip.
            chip: String,
            /// The line's offset on it.
            offset: u32,
        },
        /// A line name, searched on every chip.
        Name(String),
    }

    /// Pull resistor.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum Bias {
        /// Pull up (a button to ground, active-low).
        PullUp,
        /// Pull down.
        PullDown,
        /// No pull.
        Disabled,
        /// Leave as configured by firmware.
        AsIs,
    }

    /// How to request a line.
    #[derive(Debug, Clone, PartialEq, Eq)]
    pub struct LineSpec {
        /// The line.
        pub id: LineId,
        /// Active when low.
        pub active_low: bool,
        /// Pull resistor (inputs).
        pub bias: Bias,
    }

    const CONSUMER: &str = "kinogram";

    fn chip_path(chip: &str) -> PathBuf {
        if chip.starts_with('/') {
            PathBuf::from(chip)
        } else {
            PathBuf::from("/dev").join(chip)
        }
    }

    /// Resolves a line to its chip path and offset.
    pub fn resolve(id: &LineId) -> Result<(PathBuf, u32), CdevError> {
        match id {
            LineId::Offset { chip, offset } => Ok((chip_path(chip), *offset)),
            LineId::Name(name) => gpiocdev::find_named_line(name)
                .map(|f| (f.chip, f.info.offset))
                .ok_or_else(|| CdevError::not_found(name)),
        }
    }

    fn builder(spec: &LineSpec) -> Result<(gpiocdev::request::Builder, u32), CdevError> {
        let (chip, offset) = resolve(&spec.id)?;
        let mut b = Request::builder();
        b.on_chip(chip).with_consumer(CONSUMER).with_line(offset);
        if spec.active_low {
            b.as_active_low();
        }
        Ok((b, offset))
    }

    /// The button line as an [`EdgeSource`].
    pub struct CdevEdges {
        req: Request,
    }

    impl fmt::Debug for CdevEdges {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.debug_struct("CdevEdges")
                .field("chip", &self.req.chip_path())
                .finish_non_exhaustive()
        }
    }

    impl CdevEdges {
        /// Requests `spec` as an input with both edges and the kernel
        /// debounce `debounce`. Returns the source and the debounce period
        /// left to user space: zero when the kernel took it, `debounce`
        /// when the kernel refused a request with a period.
        pub fn open(spec: &LineSpec, debounce: Duration) -> Result<(Self, Duration), CdevError> {
            let (mut b, _) = builder(spec)?;
            b.as_input().with_edge_detection(EdgeDetection::BothEdges);
            b.with_bias(match spec.bias {
                Bias::PullUp => Some(LineBias::PullUp),
                Bias::PullDown => Some(LineBias::PullDown),
                Bias::Disabled => Some(LineBias::Disabled),
                Bias::AsIs => None,
            });
            if !debounce.is_zero() {
                let mut with = b.clone();
                with.with_debounce_period(debounce);
                if let Ok(req) = with.request() {
                    return Ok((Self { req }, Duration::ZERO));
                }
            }
            let req = b.request().map_err(CdevError::from)?;
            Ok((Self { req }, debounce))
        }
    }

    /// `CLOCK_MONOTONIC` in microseconds.
    fn monotonic_us() -> u64 {
        let t = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
        let s = u64::try_from(t.tv_sec).unwrap_or(0);
        let ns = u64::try_from(t.tv_nsec).unwrap_or(0);
        s * 1_000_000 + ns / 1000
    }

    impl EdgeSource for CdevEdges {
        type Error = CdevError;

        fn next_edge(&mut self) -> Result<Option<Edge>, CdevError> {
            if !self.req.has_edge_event().map_err(CdevError::from)? {
                return Ok(None);
            }
            let ev = self.req.read_edge_event().map_err(CdevError::from)?;
            Ok(Some(Edge {
                active: ev.kind == EdgeKind::Rising,
                timestamp_us: ev.timestamp_ns / 1000,
            }))
        }

        fn now_us(&mut self) -> u64 {
            monotonic_us()
        }
    }

    /// An output line: the status LED, or one of the panel's pins.
    pub struct CdevOutput {
        req: Request,
        offset: u32,
    }

    impl fmt::Debug for CdevOutput {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.debug_struct("CdevOutput")
                .field("chip", &self.req.chip_path())
                .field("offset", &self.offset)
                .finish()
        }
    }

    impl CdevOutput {
        /// Requests `spec` as an output, inactive.
        pub fn open(spec: &LineSpec) -> Result<Self, CdevError> {
            let (mut b, offset) = builder(spec)?;
            b.as_output(Value::Inactive);
            let req = b.request().map_err(CdevError::from)?;
            Ok(Self { req, offset })
        }

        /// Drives the line active or inactive.
        pub fn set(&mut self, active: bool) -> Result<(), CdevError> {
            let v = if active {
                Value::Active
            } else {
                Value::Inactive
            };
            self.req.set_value(self.offset, v).map_err(CdevError::from)
        }

        /// An active pulse of `width`, then inactive.
        pub fn pulse(&mut self, width: Duration) -> Result<(), CdevError> {
            self.set(true)?;
            std::thread::sleep(width);
            self.set(false)
        }
    }

    /// The status LED.
    pub type CdevLed = CdevOutput;

    impl Led for CdevOutput {
        type Error = CdevError;
        fn set(&mut self, on: bool) -> Result<(), CdevError> {
            CdevOutput::set(self, on)
        }
    }

    /// The e-paper module's WAKE_UP and RESET lines (either optional).
    #[derive(Debug)]
    pub struct CdevPanelPins {
        /// WAKE_UP (active-high: the module wakes on its rising edge).
        pub wake: Option<CdevOutput>,
        /// RESET (request it active-low when the module resets on low).
        pub reset: Option<CdevOutput>,
        /// Pulse width.
        pub pulse: Duration,
    }

    /// Wake pulse width: the module's documentation asks for a rising
    /// edge; 10 ms is well above any GPIO latency.
    pub const PANEL_PULSE: Duration = Duration::from_millis(10);

    #[cfg(feature = "serial")]
    impl crate::linux::epaper::PanelPins for CdevPanelPins {
        fn wake(&mut self) -> std::io::Result<()> {
            match self.wake.as_mut() {
                Some(p) => p.pulse(self.pulse).map_err(std::io::Error::other),
                None => Ok(()),
            }
        }

        fn reset(&mut self) -> std::io::Result<()> {
            match self.reset.as_mut() {
                Some(p) => {
                    p.pulse(self.pulse).map_err(std::io::Error::other)?;
                    // The module boots before it answers.
                    std::thread::sleep(Duration::from_millis(500));
                    Ok(())
                }
                None => Ok(()),
            }
        }
    }

    /// A GPIO error, wrapping `gpiocdev`'s.
    #[derive(Debug)]
    pub struct CdevError {
        kind: ErrorKind,
        message: String,
        source: Option<gpiocdev::Error>,
    }

    impl CdevError {
        fn not_found(name: &str) -> Self {
            Self {
                kind: ErrorKind::Other,
                message: format!("no GPIO line named {name:?}"),
                source: None,
            }
        }

        /// `gpiocdev`'s error, if any.
        pub fn inner(&self) -> Option<&gpiocdev::Error> {
            self.source.as_ref()
        }
    }

    impl From<gpiocdev::Error> for CdevError {
        fn from(e: gpiocdev::Error) -> Self {
            let message = e.to_string();
            let kind = if message.contains("No such device") || message.contains("ENODEV") {
                ErrorKind::Disconnected
            } else if message.contains("busy") {
                ErrorKind::Busy
            } else {
                ErrorKind::Other
            };
            Self {
                kind,
                message,
                source: Some(e),
            }
        }
    }

    impl fmt::Display for CdevError {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "GPIO: {}", self.message)
        }
    }

    impl std::error::Error for CdevError {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            self.source
                .as_ref()
                .map(|e| e as &(dyn std::error::Error + 'static))
        }
    }

    impl Error for CdevError {
        fn kind(&self) -> ErrorKind {
            self.kind
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::convert::Infallible;
    use std::collections::VecDeque;

    /// A scripted edge source with a virtual clock: each step either
    /// delivers an edge (and moves the clock to it) or only moves the clock.
    struct Script {
        steps: VecDeque<(u64, Option<bool>)>,
        now: u64,
    }

    impl Script {
        fn new(steps: &[(u64, Option<bool>)]) -> Self {
            Self {
                steps: steps.iter().copied().collect(),
                now: 0,
            }
        }
    }

    impl EdgeSource for Script {
        type Error = Infallible;
        fn next_edge(&mut self) -> Result<Option<Edge>, Infallible> {
            // Only edges up to "now" have happened; advance one step per
            // call to stand for the time between polls.
            match self.steps.front().copied() {
                Some((t, Some(active))) if t <= self.now => {
                    self.steps.pop_front();
                    Ok(Some(Edge {
                        active,
                        timestamp_us: t,
                    }))
                }
                _ => Ok(None),
            }
        }
        fn now_us(&mut self) -> u64 {
            self.now
        }
    }

    impl Script {
        /// Moves the clock to the next step's time, dropping clock-only steps.
        fn advance(&mut self) -> bool {
            match self.steps.front().copied() {
                Some((t, edge)) => {
                    self.now = self.now.max(t);
                    if edge.is_none() {
                        self.steps.pop_front();
                    }
                    true
                }
                None => false,
            }
        }
    }

    const MS: u64 = 1000;

    /// Runs `button` over its script, polling presses after every step.
    fn presses(script: &[(u64, Option<bool>)], debounce_ms: u64, long_ms: u64) -> Vec<Press> {
        let mut b = Button::new(Script::new(script), debounce_ms * MS, long_ms * MS);
        let mut out = Vec::new();
        loop {
            while let Some(p) = b.poll_press().unwrap() {
                out.push(p);
            }
            if !b.edges.advance() {
                break;
            }
        }
        out
    }

    fn short(at_ms: u64) -> Press {
        Press {
            kind: PressKind::Short,
            pressed_at_us: at_ms * MS,
        }
    }

    fn long(at_ms: u64) -> Press {
        Press {
            kind: PressKind::Long,
            pressed_at_us: at_ms * MS,
        }
    }

    #[test]
    fn clean_edges_short_and_long() {
        // Kernel-debounced edges (no user-space period).
        let s = [
            (100 * MS, Some(true)),
            (300 * MS, Some(false)),
            (1000 * MS, Some(true)),
            (2600 * MS, Some(false)),
        ];
        assert_eq!(presses(&s, 0, 1500), [short(100), long(1000)]);
    }

    #[test]
    fn long_press_is_reported_while_held() {
        let mut b = Button::new(
            Script::new(&[(0, Some(true)), (1499 * MS, None), (1500 * MS, None)]),
            0,
            1500 * MS,
        );
        assert_eq!(b.poll_press().unwrap(), None);
        b.edges.advance();
        assert_eq!(b.poll_press().unwrap(), None, "not yet at 1.499 s");
        b.edges.advance();
        assert_eq!(
            b.poll_press().unwrap(),
            Some(long(0)),
            "at 1.5 s, still held"
        );
        // The release after it reports nothing more.
        b.edges.steps.push_back((3000 * MS, Some(false)));
        b.edges.advance();
        assert_eq!(b.poll_press().unwrap(), None);
    }

    #[test]
    fn bounces_vanish_with_the_fallback_debouncer() {
        // Contact bounce on press and release, every bounce under 20 ms.
        let s = [
            (100 * MS, Some(true)),
            (101 * MS, Some(false)),
            (103 * MS, Some(true)),
            (104 * MS, Some(false)),
            (106 * MS, Some(true)),
            (400 * MS, Some(false)),
            (402 * MS, Some(true)),
            (405 * MS, Some(false)),
            (600 * MS, None),
        ];
        assert_eq!(presses(&s, 20, 1500), [short(106)]);
        // Without debouncing the bounces are presses.
        assert_eq!(presses(&s, 0, 1500).len(), 4);
    }

    #[test]
    fn glitch_shorter_than_the_period_is_ignored() {
        let s = [
            (100 * MS, Some(true)),
            (105 * MS, Some(false)),
            (500 * MS, None),
        ];
        assert_eq!(presses(&s, 20, 1500), []);
    }

    #[test]
    fn debounced_edges_through_record_button() {
        let mut b = Button::new(
            Script::new(&[
                (10 * MS, Some(true)),
                (12 * MS, Some(false)),
                (13 * MS, Some(true)),
                (50 * MS, None),
            ]),
            20 * MS,
            1500 * MS,
        );
        let mut got = Vec::new();
        loop {
            while let Some(e) = b.poll_event().unwrap() {
                got.push(e);
            }
            if !b.edges.advance() {
                break;
            }
        }
        assert_eq!(
            got,
            [ButtonEvent {
                kind: ButtonEventKind::Pressed,
                timestamp_us: 13 * MS
            }]
        );
    }

    #[derive(Default)]
    struct FakeLed(Vec<bool>);

    impl Led for &mut FakeLed {
        type Error = Infallible;
        fn set(&mut self, on: bool) -> Result<(), Infallible> {
            self.0.push(on);
            Ok(())
        }
    }

    #[test]
    fn led_is_on_while_recording() {
        let mut led = FakeLed::default();
        let mut sw = RecordSwitch::new(Some(&mut led)).unwrap();
        assert_eq!(sw.press(short(0)).unwrap(), Action::Start);
        assert!(sw.recording());
        assert_eq!(sw.press(short(1)).unwrap(), Action::Stop);
        assert_eq!(sw.press(long(2)).unwrap(), Action::LongIdle);
        assert_eq!(sw.press(short(3)).unwrap(), Action::Start);
        assert_eq!(sw.press(long(4)).unwrap(), Action::Cancel);
        assert!(!sw.recording());
        assert_eq!(led.0, [false, true, false, true, false]);
        let mut none: RecordSwitch<&mut FakeLed> = RecordSwitch::new(None).unwrap();
        assert_eq!(none.press(short(0)).unwrap(), Action::Start);
    }
}
