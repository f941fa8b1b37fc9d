//! Patient cards end to end: the firmware on simulated devices
//! (`kinogram_sim::device`) with a synthetic clip as the camera and a
//! patient card held up to it by `kinogram_sim::qrscene::QrScene` (what
//! `kinogram-sim device --qr CODE@TIME` does). The card is shown at the sim
//! board's 320×240 at [`kinogram_sim::qrscene::HELD_DISTANCE_M`].

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

mod common;

use std::sync::{Arc, Mutex};

use common::Names;
use kinogram::firmware::{CardOutput, Outcome, Presenter, SessionView, Status};
use kinogram::patient::{PatientCode, NOTE_NOT_RECOGNISED};
use kinogram::report::Report;
use kinogram_hal::display::{Screen, Size};
use kinogram_sim::device::run_device;
use kinogram_sim::qrscene::QrScene;
use kinogram_sim::run::sim_board;
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};

/// The patient and note of every Ready screen, in order.
type Ready = Vec<(Option<String>, Option<String>)>;

/// Every Ready screen's patient and note, in order; one card per session.
#[derive(Clone)]
struct ReadyLog {
    names: Names,
    ready: Arc<Mutex<Ready>>,
}

impl Presenter for ReadyLog {
    fn status(&mut self, status: &Status, size: Size) -> Screen {
        if let Status::Ready { patient, note, .. } = status {
            self.ready
                .lock()
                .unwrap()
                .push((patient.clone(), note.clone()));
        }
        self.names.status(status, size)
    }

    fn cards(&mut self, s: &SessionView<'_>) -> Vec<CardOutput> {
        self.names.cards(s)
    }
}

/// Runs the device over a 320×240 arm-raise clip with the cards of `qr`
/// (`CODE@TIME`) and the button `script`.
fn device(qr: &[&str], script: &str) -> (Outcome, Ready, tempfile::TempDir) {
    let scene = SyntheticScene::new(&SynthOptions {
        exercises: parse_exercises("arm-raise").unwrap(),
        reps: 5,
        width: 320,
        height: 240,
        noise: 4.0,
        seed: 3,
        ..SynthOptions::default()
    })
    .unwrap();
    assert!(scene.frame_count() >= 25 * 12, "{}", scene.frame_count());
    let specs: Vec<String> = qr.iter().map(|s| s.to_string()).collect();
    let camera = QrScene::from_specs(scene, &specs).unwrap();
    let out = tempfile::tempdir().unwrap();
    let presenter = ReadyLog {
        names: Names::fixed_cards(1),
        ready: Arc::default(),
    };
    let outcome = run_device(
        &sim_board(),
        camera,
        script,
        out.path(),
        None,
        None,
        presenter.clone(),
    )
    .unwrap();
    let ready = presenter.ready.lock().unwrap().clone();
    (outcome, ready, out)
}

fn report_of(outcome: &Outcome, i: usize) -> Report {
    let path = outcome.sessions[i].path.join("report.json");
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn folder(outcome: &Outcome, i: usize) -> String {
    outcome.sessions[i]
        .path
        .file_name()
        .unwrap()
        .to_string_lossy()
        .into_owned()
}

fn code(n: u32) -> String {
    PatientCode::from_number(n).unwrap().to_string()
}

#[test]
fn a_card_shown_before_recording_names_the_session() {
    let c = code(421_337);
    // Recording 4.1–7.1 s; the press at 8 leaves the session's card.
    let (outcome, ready, _out) = device(&[&format!("{c}@0.4")], "press@4.0,press@7.0,press@8.0");
    assert_eq!(outcome.sessions.len(), 1, "{:?}", outcome.log);
    assert_eq!(report_of(&outcome, 0).patient.as_deref(), Some(c.as_str()));
    assert_eq!(folder(&outcome, 0), format!("session-0001-{c}"));
    assert!(
        ready.contains(&(Some(c.clone()), None)),
        "the Ready screen shows the patient: {ready:?}"
    );
    let read = format!("patient: card {c} read");
    assert!(outcome.log.contains(&read), "{:?}", outcome.log);
    assert!(
        !outcome.log.iter().any(|l| l.contains("not a patient card")),
        "the patient's own card is never 'not recognised': {:?}",
        outcome.log
    );
    // After the session, Ready shows no patient.
    assert_eq!(ready.last(), Some(&(None, None)), "{ready:?}");
}

#[test]
fn no_card_no_code() {
    let (outcome, ready, _out) = device(&[], "press@4.0,press@7.0");
    assert_eq!(outcome.sessions.len(), 1, "{:?}", outcome.log);
    assert_eq!(report_of(&outcome, 0).patient, None);
    assert_eq!(folder(&outcome, 0), "session-0001");
    assert!(ready.iter().all(|r| *r == (None, None)), "{ready:?}");
    assert!(
        !outcome.log.iter().any(|l| l.starts_with("patient:")),
        "{:?}",
        outcome.log
    );
}

#[test]
fn a_foreign_qr_is_ignored_with_a_note() {
    let (outcome, ready, _out) = device(
        &["https://example.org/ticket/42@0.4"],
        "press@4.0,press@7.0",
    );
    assert_eq!(outcome.sessions.len(), 1, "{:?}", outcome.log);
    assert_eq!(report_of(&outcome, 0).patient, None);
    assert_eq!(folder(&outcome, 0), "session-0001");
    // Ready is posted again when the framing advice changes; the note stays
    // (a note set, cleared and set again would still count twice).
    let mut shown = ready.clone();
    shown.dedup();
    let noted: Vec<_> = shown.iter().filter(|r| r.1.is_some()).collect();
    assert_eq!(
        noted,
        [&(None, Some(NOTE_NOT_RECOGNISED.to_string()))],
        "the note is set once: {ready:?}"
    );
    let ignored = outcome
        .log
        .iter()
        .filter(|l| l.contains("not a patient card"))
        .count();
    assert_eq!(ignored, 1, "{:?}", outcome.log);
}

#[test]
fn the_code_belongs_to_the_next_session_only() {
    let c = code(7);
    // Session 1: 4.1–7.1 s; press at 8 leaves its one card for Ready;
    // session 2: 9.1–11.6 s, no card shown since the first.
    let (outcome, _ready, _out) = device(
        &[&format!("{c}@0.4")],
        "press@4.0,press@7.0,press@8.0,press@9.0,press@11.5",
    );
    assert_eq!(outcome.sessions.len(), 2, "{:?}", outcome.log);
    assert_eq!(report_of(&outcome, 0).patient.as_deref(), Some(c.as_str()));
    assert_eq!(report_of(&outcome, 1).patient, None);
    assert_eq!(folder(&outcome, 0), format!("session-0001-{c}"));
    assert_eq!(folder(&outcome, 1), "session-0002");
}
