//! The appliance: press to record, cards after stop, a session archive that
//! survives power cuts. One loop, [`Firmware::run`], shared by the board
//! binary and the simulator's `device` command.
//!
//! # States
//!
//! | state | screen | short press | long press | double press |
//! |---|---|---|---|---|
//! | Idle | "Ready — show your card, or press to record without one", the longest recording the budget allows, the patient code read | start recording | reprint the last session's cards | — |
//! | Recording | elapsed time and "press to stop", refreshed every [`RECORDING_REFRESH_S`] s | stop → Processing | cancel (nothing archived) | — |
//! | Processing | "Processing" | — | — | — |
//! | Showing | card *i* of *n* | next card; after the last, Ready | print this card | print every card |
//!
//! The recording also stops at the budget's limit ([`crate::recorder::Full`])
//! and when the camera is lost; what was recorded is summarised either way.
//!
//! # Streaming and memory
//!
//! Every per-frame stage runs inside [`Recorder::push`] while recording; the
//! recorder, its store and every scratch buffer are allocated once, in
//! [`Firmware::new`], and reused by every session ([`Recorder::reset`]), so
//! the per-frame loop does not allocate and back-to-back sessions do not
//! grow the heap. While idle, every [`IDLE_STRIDE`]-th frame refines the
//! background model (the room), so the first frames of a recording are
//! already separated from the wall.
//!
//! # Patient cards
//!
//! While idle, the camera frame (at the camera's resolution) is searched
//! for a patient card a few times a second ([`crate::patient::CardWatch`]):
//! a valid code becomes the current patient, shown on the Ready screen
//! and carried by the next session (its folder name and `report.json`'s
//! `patient`) until that session is archived or the card has not been seen
//! for [`crate::patient::PATIENT_TIMEOUT_US`]; a foreign or unreadable QR
//! code sets the note "card not recognised" once. A session recorded
//! without a card has no code.
//!
//! # Framing help
//!
//! While idle, once every [`FRAMING_PERIOD_US`] the loop runs the
//! foreground and the landmark network on the current frame
//! ([`Recorder::idle_framing`], [`crate::pipeline::framing`]) and the Ready
//! screen says "step back", "move left", "move right" or "all in view";
//! the screen is posted again only when the advice changes (e-ink is
//! slow). While recording, the person out of view for
//! [`OUT_OF_VIEW_FRAMES`] frames in a row gives one "Out of view" message
//! and a log line; the recording goes on.
//!
//! # Time
//!
//! Nothing here reads a clock: time comes from the [`Platform`] (the board's
//! monotonic clock, or the simulator's scripted clock), so a simulated
//! session is reproducible to the microsecond. The wall time, when the
//! platform trusts it ([`clock`]), names the session, heads its cards and
//! goes into its manifest.
//!
//! # Housekeeping
//!
//! While idle, the loop looks for a USB stick's export folder every
//! [`export::EXPORT_POLL_US`] and exports one session per pass when it is
//! there ([`export`]), showing progress and the result; a press meanwhile
//! starts recording at once and the export resumes when the device is idle
//! again. Except while recording or exporting, it prunes sessions older
//! than `storage.retention_days` at start-up and then once a day
//! ([`retention`]).
//!
//! # Faults
//!
//! A camera error while idle is shown ("camera not connected") and retried
//! every [`CAMERA_RETRY_US`]; while recording it ends the recording, which is
//! kept. A panic inside the pipeline on one frame is caught, logged and the
//! frame skipped. A display that stops answering is logged (the mailbox
//! keeps retrying with the next screen); capture never waits for it. A
//! printer fault and a full disk are said on the display. Every event also
//! goes to the log ([`Outcome::log`] and standard error, which systemd
//! keeps).

pub mod archive;
pub mod clock;
pub mod compare;
pub mod export;
pub mod gesture;
pub mod present;
pub mod retention;

use std::panic::{catch_unwind, AssertUnwindSafe};

use kinogram_hal::display::{CardDisplay, Screen, Size};
use kinogram_hal::error::{Error as _, ErrorKind};
use kinogram_hal::mailbox::DisplayMailbox;
use kinogram_hal::printer::{CardPrinter, PrintRaster};
use kinogram_hal::{FrameBuf, FrameInfo, FrameSource, RecordButton};

use crate::config::BoardConfig;
use crate::patient::{CardEvent, CardWatch, LumaPlane};
use crate::pipeline::framing::{Advice, LeaveWatch};
use crate::recorder::{BoxedDetector, Recorder};
use crate::report::{InputInfo, MemoryJson, Report};
use crate::summarize::{summarize, Summary};
use archive::{Archive, ArchiveError};
use gesture::{Gesture, GestureDecoder};

/// Seconds between refreshes of the recording screen (e-ink is slow).
pub const RECORDING_REFRESH_S: u64 = 10;
/// While idle, one frame in this many refines the background model.
pub const IDLE_STRIDE: u64 = 5;
/// Pause between attempts to read a camera that failed, µs.
pub const CAMERA_RETRY_US: u64 = 1_000_000;
/// After the frame source ends (a simulated clip), the loop stops once the
/// button has been quiet this long (and no recording is under way), µs.
pub const QUIET_EXIT_US: u64 = 3_000_000;
/// Step of the platform clock while nothing else paces the loop, µs.
const POLL_US: u64 = 20_000;
/// While idle, the framing advice (landmark network on one frame) is
/// refreshed this often, µs; the Ready screen changes only when the advice
/// does.
pub const FRAMING_PERIOD_US: u64 = 1_000_000;
/// While recording, the person out of view this many frames in a row gives
/// one warning (half a second at 25 fps).
pub const OUT_OF_VIEW_FRAMES: u32 = 12;

/// Time and memory, from the board or the simulator.
pub trait Platform {
    /// Monotonic time in µs, on the same clock as the frames and the button.
    fn now_us(&self) -> u64;
    /// Lets `us` pass (sleeps on a board, advances the clock in a simulation).
    fn sleep_us(&mut self, us: u64);
    /// The highest heap use so far, measured by a counting allocator.
    fn peak_heap_bytes(&self) -> u64;
    /// The wall-clock time for a card header and a session name, only when
    /// the clock is known to be right (synchronised, or an RTC); `None`
    /// makes cards say "time unknown".
    fn wall_time(&self) -> Option<String>;
    /// The same trusted wall time as Unix seconds (UTC), for the manifest
    /// and retention; `None` under the same conditions as
    /// [`Platform::wall_time`]. Platforms that know no such time need not
    /// override it.
    fn unix_time_s(&self) -> Option<i64> {
        None
    }
    /// Turns the recording indicator (the board's LED) on or off. Boards
    /// without one need not override it.
    fn set_recording(&mut self, _on: bool) {}
    /// Called on every pass of the loop: the board pings its watchdog here
    /// (at the rate it needs), so a hung loop is restarted. The simulator
    /// needs not override it.
    fn alive(&mut self) {}
}

/// A status screen's content.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Status {
    /// Waiting for a press.
    Ready {
        /// The longest recording the memory budget allows, seconds.
        max_recording_s: u64,
        /// The patient code read from the card shown, if any.
        patient: Option<String>,
        /// Framing advice ("step back", "all in view"), when a person is
        /// in view.
        framing: Option<String>,
        /// A one-line note (a card that was not recognised).
        note: Option<String>,
    },
    /// Recording.
    Recording {
        /// Seconds since the press.
        elapsed_s: u64,
        /// The limit, seconds.
        max_s: u64,
    },
    /// Summarising a recording of this many frames.
    Processing {
        /// Frames recorded.
        frames: usize,
    },
    /// Something the user must know.
    Message {
        /// One line, large.
        title: String,
        /// Details, smaller.
        detail: String,
    },
}

/// One card, rendered for every output.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CardOutput {
    /// File name in the archive, e.g. `card-01.png`.
    pub file: String,
    /// What the panel shows.
    pub screen: Screen,
    /// The PNG for the archive.
    pub png: Vec<u8>,
    /// The printer rendering, when the board has a printer.
    pub print: Option<PrintRaster>,
    /// The sub-actions the card stands for (`None`: the card's own index;
    /// empty for the session summary).
    pub segments: Option<Vec<usize>>,
}

/// What the presenter is given to make the cards of one recording.
#[derive(Debug, Clone, Copy)]
pub struct SessionView<'a> {
    /// The recording.
    pub recorder: &'a Recorder,
    /// What the whole-clip stages found.
    pub summary: &'a Summary,
    /// The report as written to the archive.
    pub report: &'a Report,
    /// The recording's wall time, when known.
    pub time: Option<&'a str>,
    /// The session's patient code, when one was shown.
    pub patient: Option<&'a str>,
    /// The panel's size.
    pub display: Size,
    /// The printer's width in dots, if there is a printer.
    pub printer_width: Option<u32>,
    /// The patient's newest earlier session with a matching movement
    /// ([`compare::find_earlier`]), for the summary card's changes.
    pub earlier: Option<&'a compare::EarlierSession>,
}

/// Turns states and recordings into screens: the depiction (§2.3) seen
/// from the firmware.
pub trait Presenter {
    /// A status screen for a panel of `size`.
    fn status(&mut self, status: &Status, size: Size) -> Screen;
    /// The cards of a finished recording (at least one: a recording with
    /// nothing to show gets a card that says so).
    fn cards(&mut self, session: &SessionView<'_>) -> Vec<CardOutput>;
}

/// Why the firmware could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The memory budget cannot hold the recorder.
    #[error("memory budget: {0}")]
    Budget(#[from] crate::pipeline::budget::BudgetError),
    /// The storage folder is unusable.
    #[error("storage: {0}")]
    Storage(#[from] ArchiveError),
    /// The display thread could not start.
    #[error("display thread: {0}")]
    Display(std::io::Error),
}

/// Lines of [`Outcome::log`] kept (the oldest go first), so a device that
/// runs for months keeps a bounded log in memory; every line also went to
/// standard error.
pub const LOG_LINES: usize = 256;
/// Entries of [`Outcome::sessions`] kept.
pub const RECENT_SESSIONS: usize = 32;

/// What a run did, for logs and tests.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Outcome {
    /// Sessions archived in all.
    pub archived: usize,
    /// The last [`RECENT_SESSIONS`] sessions archived, oldest first.
    pub sessions: Vec<archive::SessionDir>,
    /// Recordings cancelled.
    pub cancelled: usize,
    /// Cards printed.
    pub printed: usize,
    /// Screens posted to the display.
    pub screens: usize,
    /// Posted screens that a newer one replaced before the panel took them.
    pub screens_replaced: u64,
    /// Screens the panel failed to show.
    pub screens_failed: u64,
    /// The last [`LOG_LINES`] logged events, in order.
    pub log: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Idle,
    Recording { start_us: u64, shown_s: u64 },
    Showing { card: usize },
}

/// The devices of one board.
pub struct Devices<S, B, D, P> {
    /// The camera.
    pub camera: S,
    /// The record button.
    pub button: B,
    /// The e-ink panel (moved onto its own thread behind a mailbox).
    pub display: D,
    /// The thermal printer, if fitted.
    pub printer: Option<P>,
}

/// The appliance; see the module doc.
pub struct Firmware<S, B, P, X, Q>
where
    S: FrameSource,
    B: RecordButton,
    P: CardPrinter,
    X: Platform,
    Q: Presenter,
{
    board: BoardConfig,
    camera: S,
    button: B,
    display: DisplayMailbox,
    display_size: Size,
    printer: Option<P>,
    platform: X,
    presenter: Q,
    recorder: Recorder,
    archive: Archive,
    gestures: GestureDecoder,
    frame: FrameBuf,
    state: State,
    cards: Vec<CardOutput>,
    last_prints: Vec<PrintRaster>,
    camera_down: bool,
    source_ended: bool,
    idle_frames: u64,
    last_activity_us: u64,
    display_failures: u64,
    outcome: Outcome,
    export: export::ExportWatch,
    retention: Option<retention::Retention>,
    card_watch: CardWatch,
    /// The framing advice last shown on the Ready screen.
    framing: Option<Advice>,
    next_framing_us: u64,
    leave: LeaveWatch,
    patient: Option<String>,
}

impl<S, B, P, X, Q> Firmware<S, B, P, X, Q>
where
    S: FrameSource,
    B: RecordButton,
    P: CardPrinter,
    X: Platform,
    Q: Presenter,
{
    /// Sets the board up: plans every buffer from the budget, opens the
    /// archive under `storage` (settling leftovers of a power cut) and
    /// starts the display thread.
    pub fn new<D>(
        board: &BoardConfig,
        devices: Devices<S, B, D, P>,
        storage: &std::path::Path,
        detector: Option<BoxedDetector>,
        platform: X,
        presenter: Q,
    ) -> Result<Self, StartError>
    where
        D: CardDisplay + Send + 'static,
    {
        let format = devices.camera.format();
        let recorder = Recorder::with_stages(
            board,
            format,
            &crate::pipeline::segment::SegmentParams::default(),
            detector,
        )?;
        let (archive, recovery) = Archive::open(storage)?;
        let display_size = devices.display.size();
        let display = DisplayMailbox::spawn(devices.display).map_err(StartError::Display)?;
        let mut fw = Self {
            board: board.clone(),
            camera: devices.camera,
            button: devices.button,
            display,
            display_size,
            printer: devices.printer,
            platform,
            presenter,
            recorder,
            archive,
            gestures: GestureDecoder::new(board.button.long_press_ms, board.button.double_press_ms),
            frame: FrameBuf::new(format),
            state: State::Idle,
            cards: Vec::new(),
            last_prints: Vec::new(),
            camera_down: false,
            source_ended: false,
            idle_frames: 0,
            last_activity_us: 0,
            display_failures: 0,
            outcome: Outcome::default(),
            export: export::ExportWatch::new(&board.export.folder, &export::station_name(board)),
            retention: board
                .storage
                .retention_days
                .and_then(|d| crate::config::check_retention_days(d).ok())
                .map(retention::Retention::new),
            card_watch: CardWatch::new(format.width as usize),
            framing: None,
            next_framing_us: 0,
            leave: LeaveWatch::new(OUT_OF_VIEW_FRAMES),
            patient: None,
        };
        for name in &recovery.recovered {
            fw.log(format!(
                "archive: recovered {name}, complete but not renamed at a power cut"
            ));
        }
        for name in &recovery.removed {
            fw.log(format!(
                "archive: removed {name}, incomplete at a power cut"
            ));
        }
        Ok(fw)
    }

    /// The longest recording the budget allows, seconds.
    pub fn max_recording_s(&self) -> u64 {
        let fps = self.recorder.input().fps.millis().max(1);
        self.recorder.capacity().max_frames as u64 * 1000 / fps
    }

    /// The Ready screen's content now.
    fn ready_status(&self) -> Status {
        Status::Ready {
            max_recording_s: self.max_recording_s(),
            patient: self.card_watch.patient().map(|c| c.to_string()),
            framing: self.framing.map(|a| a.text().to_string()),
            note: self.card_watch.note().map(String::from),
        }
    }

    /// Runs until the frame source ends (a simulated clip) and the button
    /// has been quiet for [`QUIET_EXIT_US`]; on a board the camera never
    /// ends, so this never returns.
    pub fn run(mut self) -> Outcome {
        self.show_status(&self.ready_status());
        loop {
            self.platform.alive();
            self.poll_button();
            self.watch_display();
            match self.state {
                State::Recording { .. } => self.record_one(),
                State::Idle | State::Showing { .. } => self.idle_one(),
            }
            if !matches!(self.state, State::Recording { .. }) {
                self.housekeeping();
            }
            let now = self.platform.now_us();
            let recording = matches!(self.state, State::Recording { .. });
            if self.source_ended
                && !recording
                && now.saturating_sub(self.last_activity_us) >= QUIET_EXIT_US
            {
                break;
            }
        }
        self.display.wait_idle(std::time::Duration::from_secs(30));
        let st = self.display.status();
        self.outcome.screens_replaced = st.replaced;
        self.outcome.screens_failed = st.failed;
        self.outcome
    }

    fn log(&mut self, line: String) {
        eprintln!("kinogram: {line}");
        if self.outcome.log.len() >= LOG_LINES {
            self.outcome.log.remove(0);
        }
        self.outcome.log.push(line);
    }

    fn show(&mut self, screen: Screen) {
        self.outcome.screens += 1;
        self.display.post(screen);
    }

    fn show_status(&mut self, s: &Status) {
        let screen = self.presenter.status(s, self.display_size);
        self.show(screen);
    }

    fn message(&mut self, title: &str, detail: &str) {
        self.log(format!("{title}: {detail}"));
        self.show_status(&Status::Message {
            title: title.to_string(),
            detail: detail.to_string(),
        });
    }

    fn watch_display(&mut self) {
        let failed = self.display.failures();
        if failed > self.display_failures {
            self.display_failures = failed;
            let what = self
                .display
                .status()
                .last_error
                .map_or_else(|| "unknown error".to_string(), |e| e.message);
            self.log(format!(
                "display: not answering ({what}); retrying with the next screen"
            ));
        }
    }

    fn poll_button(&mut self) {
        let now = self.platform.now_us();
        loop {
            match self.button.poll_event() {
                Ok(Some(e)) => {
                    self.last_activity_us = e.timestamp_us;
                    if let Some(g) = self.gestures.edge(e) {
                        self.on_gesture(g);
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    self.log(format!("button: {e}"));
                    break;
                }
            }
        }
        if let Some(g) = self.gestures.poll(now) {
            self.last_activity_us = now;
            self.on_gesture(g);
        }
    }

    fn on_gesture(&mut self, g: Gesture) {
        match (self.state, g) {
            (State::Idle, Gesture::Short) => self.start_recording(),
            (State::Idle, Gesture::Long) => self.reprint(),
            (State::Recording { .. }, Gesture::Short) => self.finish_recording(None),
            (State::Recording { .. }, Gesture::Long) => self.cancel_recording(),
            (State::Showing { card }, Gesture::Short) => {
                if card + 1 < self.cards.len() {
                    self.state = State::Showing { card: card + 1 };
                    let screen = self.cards[card + 1].screen.clone();
                    self.show(screen);
                } else {
                    self.go_idle();
                }
            }
            (State::Showing { card }, Gesture::Long) => self.print_cards(card..card + 1),
            (State::Showing { .. }, Gesture::Double) => self.print_cards(0..self.cards.len()),
            _ => {}
        }
    }

    fn go_idle(&mut self) {
        self.state = State::Idle;
        self.gestures.set_doubles(false);
        if self.camera_down {
            self.message(
                "Camera not connected",
                "check the cable; the device retries on its own",
            );
        } else {
            self.show_status(&self.ready_status());
        }
    }

    fn start_recording(&mut self) {
        if self.source_ended || self.camera_down {
            self.message(
                "Camera not connected",
                "check the cable; recording is not possible",
            );
            return;
        }
        self.recorder.reset();
        self.card_watch.start_session();
        self.leave.reset();
        self.platform.set_recording(true);
        let now = self.platform.now_us();
        self.state = State::Recording {
            start_us: now,
            shown_s: 0,
        };
        self.log(format!("recording: started at {now} us"));
        let max_s = self.max_recording_s();
        self.show_status(&Status::Recording {
            elapsed_s: 0,
            max_s,
        });
    }

    fn cancel_recording(&mut self) {
        self.platform.set_recording(false);
        let frames = self.recorder.frames();
        self.recorder.reset();
        self.card_watch.cancel_session(self.platform.now_us());
        self.outcome.cancelled += 1;
        self.log(format!(
            "recording: cancelled after {frames} frames; nothing archived"
        ));
        self.state = State::Idle;
        self.show_status(&Status::Message {
            title: "Cancelled".into(),
            detail: "nothing was kept — press to record".into(),
        });
    }

    /// Reads one frame while recording and pushes it.
    fn record_one(&mut self) {
        let State::Recording { start_us, shown_s } = self.state else {
            return;
        };
        match self.camera.read_frame(&mut self.frame) {
            Ok(Some(info)) => {
                self.platform_catch_up(info);
                let frame = &self.frame;
                let rec = &mut self.recorder;
                match catch_unwind(AssertUnwindSafe(|| rec.push(frame, info))) {
                    Ok(Ok(())) => self.watch_framing(),
                    Ok(Err(full)) => {
                        self.finish_recording(Some(format!("{full}")));
                        return;
                    }
                    Err(_) => self.log(format!(
                        "pipeline: a stage failed on frame {}; the frame was skipped",
                        info.index
                    )),
                }
            }
            Ok(None) => {
                self.source_ended = true;
                self.finish_recording(Some("the camera stream ended".into()));
                return;
            }
            Err(e) => {
                let what = format!("camera: {e} ({})", e.kind());
                self.camera_down = e.kind() == ErrorKind::Disconnected;
                self.finish_recording(Some(what));
                return;
            }
        }
        let elapsed_s = self.platform.now_us().saturating_sub(start_us) / 1_000_000;
        if elapsed_s >= shown_s + RECORDING_REFRESH_S {
            self.state = State::Recording {
                start_us,
                shown_s: elapsed_s,
            };
            let max_s = self.max_recording_s();
            self.show_status(&Status::Recording { elapsed_s, max_s });
        }
    }

    /// Keeps the platform clock at least at the frame's time (the camera
    /// paces the loop).
    fn platform_catch_up(&mut self, info: FrameInfo) {
        let now = self.platform.now_us();
        if info.timestamp_us > now {
            self.platform.sleep_us(info.timestamp_us - now);
        }
    }

    /// Reads one frame while idle or showing; refines the background.
    fn idle_one(&mut self) {
        if self.source_ended {
            self.platform.sleep_us(POLL_US);
            return;
        }
        match self.camera.read_frame(&mut self.frame) {
            Ok(Some(info)) => {
                self.platform_catch_up(info);
                if self.camera_down {
                    self.camera_down = false;
                    self.log("camera: back".into());
                    if self.state == State::Idle {
                        self.go_idle();
                    }
                }
                self.idle_frames += 1;
                if self.state == State::Idle && self.platform.now_us() >= self.next_framing_us {
                    self.idle_framing();
                } else if self.state == State::Idle && self.idle_frames.is_multiple_of(IDLE_STRIDE)
                {
                    let frame = &self.frame;
                    let rec = &mut self.recorder;
                    if catch_unwind(AssertUnwindSafe(|| rec.observe_idle(frame))).is_err() {
                        self.log("pipeline: background update failed on an idle frame".into());
                    }
                }
                if self.state == State::Idle {
                    self.watch_cards();
                }
            }
            Ok(None) => {
                self.source_ended = true;
                self.last_activity_us = self.platform.now_us();
            }
            Err(e) => {
                if !self.camera_down {
                    self.camera_down = true;
                    // Cards on screen stay; Ready says it when they end.
                    if self.state == State::Idle {
                        let detail = format!("{e}; retrying");
                        self.message("Camera not connected", &detail);
                    } else {
                        self.log(format!("camera: {e}"));
                    }
                }
                self.platform.sleep_us(CAMERA_RETRY_US);
            }
        }
    }

    /// Summarises what was recorded, archives it and shows the first card.
    fn finish_recording(&mut self, why: Option<String>) {
        self.platform.set_recording(false);
        let frames = self.recorder.frames();
        if let Some(why) = &why {
            self.log(format!("recording: stopped after {frames} frames: {why}"));
        } else {
            self.log(format!("recording: stopped after {frames} frames"));
        }
        if frames == 0 {
            self.state = State::Idle;
            self.message(
                "Nothing recorded",
                why.as_deref().unwrap_or("no frames arrived"),
            );
            return;
        }
        self.show_status(&Status::Processing { frames });
        let summary = summarize(&self.recorder);
        let fmt = self.recorder.input();
        let report = Report::new(
            InputInfo {
                width: fmt.width,
                height: fmt.height,
                fps: f64::from(fmt.fps.num) / f64::from(fmt.fps.den),
                frames,
            },
            &summary,
            MemoryJson {
                peak_heap_bytes: self.platform.peak_heap_bytes(),
                budget_bytes: self.board.memory_budget_bytes,
            },
        );
        // The card shown before this session, else the code set by hand.
        let patient = self
            .card_watch
            .patient()
            .map(|c| c.to_string())
            .or_else(|| self.patient.clone());
        let mut report = Report { patient, ..report };
        let time = self.platform.wall_time();
        let earlier = summary
            .physio
            .as_ref()
            .and_then(|p| compare::find_earlier(&self.archive, report.patient.as_deref(), p));
        if let Some(e) = &earlier {
            self.log(format!("compare: with session {}", e.number));
        }
        let view = SessionView {
            recorder: &self.recorder,
            summary: &summary,
            report: &report,
            time: time.as_deref(),
            patient: report.patient.as_deref(),
            display: self.display_size,
            printer_width: self.printer.as_ref().map(|p| p.width_dots()),
            earlier: earlier.as_ref(),
        };
        let cards = self.presenter.cards(&view);
        report.cards = Some(
            cards
                .iter()
                .enumerate()
                .map(|(i, c)| crate::report::CardJson {
                    segments: c.segments.clone().unwrap_or_else(|| vec![i]),
                    file: c.file.clone(),
                    arrows: Vec::new(),
                    notes: Vec::new(),
                })
                .collect(),
        );
        let mut files = Vec::with_capacity(2 * cards.len() + 1);
        match serde_json::to_vec_pretty(&report) {
            Ok(b) => files.push(("report.json".to_string(), b)),
            Err(e) => self.log(format!("report: {e}")),
        }
        if let Some(p) = &summary.physio {
            let csv = crate::report::numbers_csv(p, fmt.fps.millis());
            files.push(("numbers.csv".to_string(), csv.into_bytes()));
        }
        for (i, c) in cards.iter().enumerate() {
            files.push((c.file.clone(), c.png.clone()));
            if let Some(p) = &c.print {
                files.push((format!("print-{:02}.pbm", i + 1), pbm(p)));
            }
        }
        let label = time.as_deref().map(label_of).unwrap_or_default();
        let recorded = self.platform.unix_time_s();
        let label = session_label(label, report.patient.as_deref());
        match self.archive.write_session_at(&label, recorded, &files) {
            Ok(dir) => {
                self.log(format!("archive: wrote {}", dir.path.display()));
                self.outcome.archived += 1;
                if self.outcome.sessions.len() >= RECENT_SESSIONS {
                    self.outcome.sessions.remove(0);
                }
                self.outcome.sessions.push(dir);
            }
            Err(e) if e.is_disk_full() => self.message(
                "Storage full",
                "this session was not saved; older sessions are safe",
            ),
            Err(e) => self.message("Could not save the session", &e.to_string()),
        }
        self.last_prints = cards.iter().filter_map(|c| c.print.clone()).collect();
        self.cards = cards;
        self.recorder.reset();
        self.card_watch.end_session();
        if self.cards.is_empty() {
            self.go_idle();
            return;
        }
        self.state = State::Showing { card: 0 };
        self.gestures.set_doubles(true);
        let screen = self.cards[0].screen.clone();
        self.show(screen);
    }

    /// Refreshes the framing advice from the current idle frame (one
    /// landmark inference) and re-shows the Ready screen when it changed.
    fn idle_framing(&mut self) {
        self.next_framing_us = self.platform.now_us() + FRAMING_PERIOD_US;
        let frame = &self.frame;
        let rec = &mut self.recorder;
        let Ok(advice) = catch_unwind(AssertUnwindSafe(|| rec.idle_framing(frame))) else {
            self.log("pipeline: framing failed on an idle frame".into());
            return;
        };
        if advice != self.framing {
            self.framing = advice;
            let text = advice.map_or("nobody in view", Advice::text);
            self.log(format!("framing: {text}"));
            if !self.camera_down {
                self.show_status(&self.ready_status());
            }
        }
    }

    /// While recording: warns once when the person has left the picture
    /// (the recording goes on).
    fn watch_framing(&mut self) {
        let advice = self.recorder.framing();
        if self.leave.update(advice) {
            let what = advice.map_or("nobody in view", Advice::text);
            self.message(
                "Out of view",
                &format!("{what} — still recording, press to stop"),
            );
        }
    }

    fn print_cards(&mut self, range: std::ops::Range<usize>) {
        let rasters: Vec<PrintRaster> = self.cards[range]
            .iter()
            .filter_map(|c| c.print.clone())
            .collect();
        self.print(&rasters);
    }

    fn reprint(&mut self) {
        if self.last_prints.is_empty() {
            self.message("Nothing to reprint", "no session since the device started");
            return;
        }
        let rasters = self.last_prints.clone();
        self.print(&rasters);
    }

    fn print(&mut self, rasters: &[PrintRaster]) {
        let Some(printer) = self.printer.as_mut() else {
            self.message("No printer", "this station has no printer fitted");
            return;
        };
        for r in rasters {
            if let Err(e) = printer.print(r) {
                let detail = format!("{e}");
                let title = match e.kind() {
                    ErrorKind::Disconnected => "Printer not connected",
                    ErrorKind::Busy => "Printer busy",
                    _ => "Printer: out of paper or fault",
                };
                self.message(title, &detail);
                return;
            }
            self.outcome.printed += 1;
        }
        self.log(format!("printer: printed {} card(s)", rasters.len()));
    }

    /// Work between recordings: retention (also while cards are shown),
    /// then the USB stick export (only while idle, so it never covers a
    /// card); retention first, so a session due for deletion is not
    /// exported.
    fn housekeeping(&mut self) {
        let now = self.platform.now_us();
        if !self.export.busy() {
            if let Some(r) = self.retention.as_mut().filter(|r| r.due(now)) {
                let wall = self.platform.unix_time_s();
                let lines = r.tick(now, wall, &mut self.archive);
                for line in lines {
                    self.log(line);
                }
            }
        }
        if self.state == State::Idle && self.export.due(now) {
            let wall = self.platform.unix_time_s();
            let ev = self
                .export
                .tick(now, &self.archive, &mut export::MountedStick, wall);
            if let Some(ev) = ev {
                self.on_export(ev);
            }
        }
    }

    fn on_export(&mut self, ev: export::WatchEvent) {
        let exporting = |detail: String| Status::Message {
            title: "Exporting".into(),
            detail,
        };
        match ev {
            export::WatchEvent::Started { sessions, to } => {
                self.log(format!("export: {sessions} session(s) to {}", to.display()));
                self.show_status(&exporting(format!(
                    "{sessions} sessions to the USB stick; do not remove it"
                )));
            }
            export::WatchEvent::Progress { done, total } => {
                self.show_status(&exporting(format!("{done} of {total} sessions done")));
            }
            export::WatchEvent::Finished(s) => {
                for (name, why) in &s.skipped {
                    self.log(format!("export: skipped {name}: {why}"));
                }
                match &s.stopped {
                    None => {
                        self.log(format!(
                            "export: {} session(s) copied and verified ({} bytes), {} already there, to {}",
                            s.exported.len(),
                            s.bytes,
                            s.already.len(),
                            s.to.display()
                        ));
                        let detail = format!(
                            "{} sessions copied and verified; the stick may be removed",
                            s.done()
                        );
                        self.message("Export done", &detail);
                    }
                    Some(e) => {
                        self.log(format!("export: stopped: {e}"));
                        let (title, detail) = e.message(s.done(), s.pending);
                        self.message(&title, &detail);
                    }
                }
            }
        }
    }

    /// One idle frame for the patient-card reader; the Ready screen is
    /// redrawn when what it shows changed.
    fn watch_cards(&mut self) {
        let now = self.platform.now_us();
        let plane = LumaPlane {
            width: self.frame.width() as usize,
            height: self.frame.height() as usize,
            stride: self.frame.width() as usize,
            bytes: &self.frame.luma,
        };
        let line = match self.card_watch.idle_frame(now, &plane) {
            None => return,
            Some(CardEvent::Read(c)) => format!("patient: card {c} read"),
            Some(CardEvent::NotRecognised) => {
                "patient: a QR code that is not a patient card; ignored".to_string()
            }
            Some(CardEvent::Expired(c)) => {
                format!("patient: {c} forgotten, no recording since the card was shown")
            }
        };
        self.log(line);
        if !self.camera_down {
            self.show_status(&self.ready_status());
        }
    }

    /// Sets the patient code of the next sessions when no card is shown
    /// (a card read by the camera comes first): for the simulator and
    /// tests.
    pub fn set_patient(&mut self, code: Option<String>) {
        self.patient = code;
    }
}

/// The session folder's label: the time label and the patient code, each
/// when known.
fn session_label(time: String, patient: Option<&str>) -> String {
    match (time.is_empty(), patient) {
        (_, None) => time,
        (true, Some(p)) => p.to_string(),
        (false, Some(p)) => format!("{time}-{p}"),
    }
}

/// A folder-name label from a wall time: its digits and dashes.
fn label_of(time: &str) -> String {
    time.chars()
        .map(|c| if c.is_ascii_digit() { c } else { '-' })
        .collect::<String>()
        .trim_matches('-')
        .to_string()
}

/// A print raster as binary PBM (P4): 1 = black, rows MSB first.
fn pbm(r: &PrintRaster) -> Vec<u8> {
    let mut out = format!("P4\n{} {}\n", r.width(), r.height()).into_bytes();
    out.extend_from_slice(r.as_bytes());
    out
}
