//! The record button, the status LED and the e-paper module's WAKE_UP and
//! RESET lines on the Linux GPIO character device (uAPI v2, `gpiocdev`;
//! cargo feature `gpio`), and the logic above the button's edge events,
//! which needs no device and is always built.
//!
//! # From edges to debounced edges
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
//! 3. [`Button`] hands the debounced edges out as a [`RecordButton`]; short,
//!    long and double presses are the firmware's `GestureDecoder`'s job
//!    (`app/src/firmware/gesture.rs`), and the firmware drives the status
//!    [`Led`] (on while recording).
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

/// The button: debounced edges ([`RecordButton`]) over an [`EdgeSource`].
#[derive(Debug)]
pub struct Button<E> {
    edges: E,
    debounce: Debouncer,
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
    /// debounces.
    pub fn new(edges: E, soft_debounce_us: u64) -> Self {
        Self {
            edges,
            debounce: Debouncer::new(soft_debounce_us),
            queued: [None; 2],
        }
    }

    /// The edge source.
    pub fn edges_mut(&mut self) -> &mut E {
        &mut self.edges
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

    fn pressed(ms: u64) -> ButtonEvent {
        ButtonEvent {
            kind: ButtonEventKind::Pressed,
            timestamp_us: ms * MS,
        }
    }

    fn released(ms: u64) -> ButtonEvent {
        ButtonEvent {
            kind: ButtonEventKind::Released,
            timestamp_us: ms * MS,
        }
    }

    /// Runs a button over its script, polling after every step as the
    /// firmware's loop does.
    fn edges(script: &[(u64, Option<bool>)], debounce_ms: u64) -> Vec<ButtonEvent> {
        let mut b = Button::new(Script::new(script), debounce_ms * MS);
        let mut out = Vec::new();
        loop {
            while let Some(e) = b.poll_event().unwrap() {
                out.push(e);
            }
            if !b.edges.advance() {
                break;
            }
        }
        out
    }

    #[test]
    fn kernel_debounced_edges_pass_through() {
        let s = [
            (100 * MS, Some(true)),
            (300 * MS, Some(false)),
            (1000 * MS, Some(true)),
            (2600 * MS, Some(false)),
        ];
        assert_eq!(
            edges(&s, 0),
            [pressed(100), released(300), pressed(1000), released(2600)]
        );
        // A repeated level (a lost edge) is not reported twice.
        let s = [
            (MS, Some(true)),
            (2 * MS, Some(true)),
            (3 * MS, Some(false)),
        ];
        assert_eq!(edges(&s, 0), [pressed(1), released(3)]);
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
        assert_eq!(edges(&s, 20), [pressed(106), released(405)]);
        // Without debouncing every bounce is an edge.
        assert_eq!(edges(&s, 0).len(), 8);
    }

    #[test]
    fn glitch_shorter_than_the_period_is_ignored() {
        let s = [
            (100 * MS, Some(true)),
            (105 * MS, Some(false)),
            (500 * MS, None),
        ];
        assert_eq!(edges(&s, 20), []);
    }

    #[test]
    fn a_held_level_commits_when_the_period_passes() {
        // No edge after the press: the clock alone commits it.
        let mut b = Button::new(
            Script::new(&[(10 * MS, Some(true)), (29 * MS, None), (30 * MS, None)]),
            20 * MS,
        );
        assert_eq!(b.poll_event().unwrap(), None);
        b.edges.advance();
        assert_eq!(b.poll_event().unwrap(), None);
        b.edges.advance();
        assert_eq!(b.poll_event().unwrap(), None, "29 ms: not yet");
        b.edges.advance();
        assert_eq!(
            b.poll_event().unwrap(),
            Some(pressed(10)),
            "30 ms: held 20 ms"
        );
        assert!(b.debounce.level());
    }
}
