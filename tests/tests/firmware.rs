//! The appliance end to end on simulated devices (`kinogram::firmware`
//! through `kinogram_sim::device`): a synthetic clip as the camera, a
//! scripted button, PNG panel and printer, a real archive in a temporary
//! folder. The presenter here is a small test double that names what it
//! was asked to show, so the tests can follow the state machine; the real
//! depiction is tested on its own.

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

mod common;

use common::Names;
use kinogram::firmware::Outcome;
use kinogram::report::Report;
use kinogram_hal::error::{ErrorKind, ErrorType};
use kinogram_hal::{FrameBuf, FrameFormat, FrameInfo, FrameSource};
use kinogram_sim::device::run_device;
use kinogram_sim::run::sim_board;
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};
use kinogram_sim::SimError;

fn scene(reps: u32) -> SyntheticScene {
    SyntheticScene::new(&SynthOptions {
        exercises: parse_exercises("arm-raise").unwrap(),
        reps,
        width: 160,
        height: 120,
        ..SynthOptions::default()
    })
    .unwrap()
}

fn device<S: FrameSource>(camera: S, script: &str) -> (Outcome, Vec<String>, tempfile::TempDir) {
    let out = tempfile::tempdir().unwrap();
    let names = Names::recording();
    let outcome = run_device(
        &sim_board(),
        camera,
        script,
        out.path(),
        None,
        None,
        names.clone(),
    )
    .unwrap();
    (outcome, names.all(), out)
}

fn report_of(outcome: &Outcome, i: usize) -> Report {
    let path = outcome.sessions[i].path.join("report.json");
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn press_records_and_press_stops_then_cards_then_ready() {
    // Short presses count at their release (0.1 s after the press).
    let (outcome, mut screens, out) = device(
        scene(3),
        "press@0.5,press@4.5,press@6,press@7,press@8,press@9,press@10",
    );
    // The Ready screen is posted again when its framing advice changes
    // (the person comes into view); this test follows the states only.
    screens.dedup_by(|a, b| a == "ready" && b == "ready");
    assert!(!outcome.sessions.is_empty(), "{:?}", outcome.log);
    let report = report_of(&outcome, 0);
    // 0.6 s to 4.6 s at 25 fps: 100 frames.
    assert_eq!(report.input.frames, 100);
    let n = report.cards.as_ref().unwrap().len();
    assert_eq!(n, report.segments.as_ref().unwrap().len());
    let dir = &outcome.sessions[0].path;
    assert!(dir.join("card-01.png").is_file());
    assert!(dir.join("print-01.pbm").is_file());
    assert_eq!(dir.file_name().unwrap(), "session-0001");
    let mut expected = vec![
        "ready".to_string(),
        "recording 0".into(),
        "processing".into(),
    ];
    expected.extend((1..=n).map(|i| format!("card {i}")));
    expected.push("ready".into());
    assert_eq!(screens[..expected.len()], expected[..], "{screens:?}");
    // Every screen reached the panel, or a newer one took its place.
    let shown = std::fs::read_dir(out.path().join("display"))
        .unwrap()
        .count();
    assert_eq!(
        shown as u64 + outcome.screens_replaced,
        outcome.screens as u64
    );
    assert_eq!(outcome.screens_failed, 0);
}

#[test]
fn long_press_while_recording_cancels() {
    let (outcome, screens, out) = device(scene(2), "press@0.5,long@2.0");
    assert!(outcome.sessions.is_empty());
    assert_eq!(outcome.cancelled, 1);
    assert!(
        screens.contains(&"message Cancelled".to_string()),
        "{screens:?}"
    );
    let archived = std::fs::read_dir(out.path().join("archive"))
        .unwrap()
        .count();
    assert_eq!(archived, 0);
}

#[test]
fn long_press_prints_the_card_and_double_prints_all() {
    let (outcome, _screens, out) = device(scene(3), "press@0.3,press@6.0,long@7.0,double@10.5");
    assert_eq!(outcome.sessions.len(), 1, "{:?}", outcome.log);
    let n = report_of(&outcome, 0).cards.unwrap().len();
    assert!(n >= 2, "{n} cards");
    assert_eq!(outcome.printed, 1 + n);
    let prints = std::fs::read_dir(out.path().join("prints"))
        .unwrap()
        .count();
    assert_eq!(prints, 1 + n);
}

/// A camera that is unplugged after `frames` frames; after `errors` more
/// reads the simulation ends (the stream reports its end).
struct Unplugged {
    inner: SyntheticScene,
    frames: u64,
    errors: u32,
}

impl ErrorType for Unplugged {
    type Error = SimError;
}

impl FrameSource for Unplugged {
    fn format(&self) -> FrameFormat {
        self.inner.format()
    }

    fn read_frame(&mut self, buf: &mut FrameBuf) -> Result<Option<FrameInfo>, SimError> {
        if self.frames == 0 {
            if self.errors == 0 {
                return Ok(None);
            }
            self.errors -= 1;
            return Err(SimError {
                input: "camera".into(),
                message: "device disconnected".into(),
                kind: ErrorKind::Disconnected,
            });
        }
        self.frames -= 1;
        self.inner.read_frame(buf)
    }
}

#[test]
fn unplugged_camera_keeps_the_recording_and_says_so() {
    let cam = Unplugged {
        inner: scene(3),
        frames: 75,
        errors: 5,
    };
    let (outcome, screens, _out) =
        device(cam, "press@1.0,press@8,press@9,press@10,press@11,press@12");
    assert_eq!(outcome.sessions.len(), 1, "{:?}", outcome.log);
    let report = report_of(&outcome, 0);
    // The press is released at 1.1 s and seen after the frame at 1.12 s
    // (frame 28): frames 29..75 are kept.
    assert_eq!(report.input.frames, 75 - 29);
    assert!(
        outcome.log.iter().any(|l| l.contains("disconnected")),
        "{:?}",
        outcome.log
    );
    assert!(
        screens.iter().any(|s| s == "message Camera not connected"),
        "{screens:?}"
    );
}

#[test]
fn archive_survives_a_restart_and_numbers_continue() {
    let out = tempfile::tempdir().unwrap();
    for _ in 0..2 {
        run_device(
            &sim_board(),
            scene(1),
            "press@0.5,press@2.0",
            out.path(),
            None,
            None,
            Names::default(),
        )
        .unwrap();
    }
    let mut names: Vec<String> = std::fs::read_dir(out.path().join("archive"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["session-0001", "session-0002"]);
}

/// A panel that never answers.
struct DeadPanel;

impl ErrorType for DeadPanel {
    type Error = SimError;
}

impl kinogram_hal::display::CardDisplay for DeadPanel {
    fn size(&self) -> kinogram_hal::display::Size {
        kinogram_hal::display::Size {
            width: 400,
            height: 300,
        }
    }

    fn show(&mut self, _screen: &kinogram_hal::display::Screen) -> Result<(), SimError> {
        Err(SimError {
            input: "panel".into(),
            message: "no answer within 2 s".into(),
            kind: ErrorKind::Timeout,
        })
    }
}

#[test]
fn a_dead_display_is_logged_and_recording_goes_on() {
    use kinogram::firmware::{Devices, Firmware};
    use kinogram_sim::button::{ScriptedButton, SimClock};
    use kinogram_sim::device::SimPlatform;
    use kinogram_sim::printer::PngPrinter;
    let out = tempfile::tempdir().unwrap();
    let clock = SimClock::new();
    let devices = Devices {
        camera: scene(2),
        button: ScriptedButton::parse("press@0.5,press@3.0", clock.clone()).unwrap(),
        display: DeadPanel,
        printer: None::<PngPrinter>,
    };
    let fw = Firmware::new(
        &sim_board(),
        devices,
        &out.path().join("archive"),
        None,
        SimPlatform::new(clock, None),
        Names::recording(),
    )
    .unwrap();
    let outcome = fw.run();
    assert_eq!(outcome.archived, 1, "{:?}", outcome.log);
    assert!(outcome.screens_failed > 0);
    assert!(
        outcome
            .log
            .iter()
            .any(|l| l.contains("display: not answering")),
        "{:?}",
        outcome.log
    );
}

#[test]
fn the_real_presenter_archives_cards_prints_and_numbers() {
    use kinogram::firmware::present::CardPresenter;
    use kinogram_sim::run::DetectorChoice;
    let board = sim_board();
    let cam = scene(2);
    let detector = DetectorChoice::Classical.build(&board, cam.format());
    let out = tempfile::tempdir().unwrap();
    let outcome = run_device(
        &board,
        cam,
        "press@0.3,press@5.0,long@6.0",
        out.path(),
        detector,
        Some("2026-12-13 09:30".into()),
        CardPresenter::new(false),
    )
    .unwrap();
    assert_eq!(outcome.archived, 1, "{:?}", outcome.log);
    assert_eq!(outcome.printed, 1);
    let dir = &outcome.sessions[0].path;
    assert!(
        dir.ends_with("session-0001-2026-12-13-09-30"),
        "{}",
        dir.display()
    );
    let png = std::fs::read(dir.join("card-01.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let pbm = std::fs::read(dir.join("print-01.pbm")).unwrap();
    assert!(pbm.starts_with(b"P4\n384 "));
    let csv = std::fs::read_to_string(dir.join("numbers.csv")).unwrap();
    assert!(csv.starts_with("movement,repetition,side,joint"));
    let report = report_of(&outcome, 0);
    assert!(report
        .parts_source
        .unwrap()
        .starts_with("classical: associated"));
    assert!(report.physio.is_some());
}
