//! Comparison with the patient's earlier session, through the firmware on
//! simulated devices (`kinogram::firmware::compare`): sessions recorded one
//! after another into one archive, each with a patient code or none; the
//! presenter is told of the newest earlier session of the same code with a
//! matching movement, and of nothing across codes or without a code.
//!
//! `cargo test --release -p kinogram-tests --test compare`

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::sync::{Arc, Mutex};

use kinogram::firmware::compare::earlier_view;
use kinogram::firmware::{CardOutput, Devices, Firmware, Presenter, SessionView, Status};
use kinogram::pipeline::session::summarize_session;
use kinogram_hal::display::{Screen, Size, VectorList};
use kinogram_hal::FrameSource;
use kinogram_sim::button::{ScriptedButton, SimClock};
use kinogram_sim::device::SimPlatform;
use kinogram_sim::display::PngDisplay;
use kinogram_sim::printer::PngPrinter;
use kinogram_sim::run::{sim_board, DetectorChoice};
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};

/// What the presenter saw of one session: the earlier session's number
/// and the summary card's changes per movement.
type Seen = Arc<Mutex<Vec<(Option<u32>, Vec<Option<String>>)>>>;

#[derive(Clone, Default)]
struct Watch(Seen);

impl Presenter for Watch {
    fn status(&mut self, _status: &Status, _size: Size) -> Screen {
        Screen::Vector(VectorList::new())
    }

    fn cards(&mut self, v: &SessionView<'_>) -> Vec<CardOutput> {
        let changes = v.summary.physio.as_ref().map_or_else(Vec::new, |p| {
            let e = v.earlier.map(|e| earlier_view(p, e));
            summarize_session(p, 0, 25_000, None, None, e.as_ref())
                .movements
                .into_iter()
                .map(|m| m.change)
                .collect()
        });
        self.0
            .lock()
            .unwrap()
            .push((v.earlier.map(|e| e.number), changes));
        vec![CardOutput {
            file: "card-01.png".into(),
            screen: Screen::Vector(VectorList::new()),
            png: b"card".to_vec(),
            print: None,
            segments: None,
        }]
    }
}

/// Records one session of a two-repetition arm raise under `patient`.
fn session(root: &Path, patient: Option<&str>, watch: &Watch) {
    let cam = SyntheticScene::new(&SynthOptions {
        exercises: parse_exercises("arm-raise").unwrap(),
        reps: 2,
        width: 160,
        height: 120,
        ..SynthOptions::default()
    })
    .unwrap();
    let board = sim_board();
    let detector = DetectorChoice::Landmark.build(&board, cam.format());
    let clock = SimClock::new();
    let devices = Devices {
        camera: cam,
        button: ScriptedButton::parse("press@0.2,press@8.5", clock.clone()).unwrap(),
        display: PngDisplay::new(
            Size {
                width: 400,
                height: 300,
            },
            &root.join("display"),
        ),
        printer: None::<PngPrinter>,
    };
    let mut fw = Firmware::new(
        &board,
        devices,
        &root.join("archive"),
        detector,
        SimPlatform::new(clock, None),
        watch.clone(),
    )
    .unwrap();
    fw.set_patient(patient.map(String::from));
    let outcome = fw.run();
    assert_eq!(outcome.archived, 1, "{:?}", outcome.log);
}

#[test]
fn same_code_compares_other_codes_and_no_code_do_not() {
    let tmp = tempfile::tempdir().unwrap();
    let watch = Watch::default();
    session(tmp.path(), Some("P-0042"), &watch); // 1
    session(tmp.path(), Some("P-0042"), &watch); // 2: compared with 1
    session(tmp.path(), Some("P-0077"), &watch); // 3: another patient
    session(tmp.path(), None, &watch); // 4: no code
    session(tmp.path(), Some("P-0042"), &watch); // 5: the newest of P-0042 is 2
    let seen = watch.0.lock().unwrap().clone();
    let earlier: Vec<Option<u32>> = seen.iter().map(|s| s.0).collect();
    assert_eq!(earlier, [None, Some(1), None, None, Some(2)], "{seen:?}");
    // The same clip twice: every movement matched, no change in count.
    assert!(!seen[1].1.is_empty(), "{seen:?}");
    assert!(
        seen[1].1.iter().all(|c| c.as_deref() == Some("+0 reps")),
        "{seen:?}"
    );
    assert!(seen[3].1.iter().all(Option::is_none), "{seen:?}");
    // The archived report carries the code and the feature vectors.
    let (archive, _) =
        kinogram::firmware::archive::Archive::open(&tmp.path().join("archive")).unwrap();
    let sessions = archive.sessions().unwrap();
    let r: kinogram::report::Report =
        serde_json::from_slice(&std::fs::read(sessions[0].path.join("report.json")).unwrap())
            .unwrap();
    assert_eq!(r.patient.as_deref(), Some("P-0042"));
    assert!(r
        .physio
        .unwrap()
        .movements
        .iter()
        .all(|m| m.features.len() == 10));
}
