//! End to end on synthetic clips: synth → run → eval through the same code as
//! `kinogram-sim`, scored against the generator's exact truth.

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use kinogram::report::Report;
use kinogram_hal::FrameSource;
use kinogram_sim::eval::evaluate;
use kinogram_sim::run::{run_source, sim_board};
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};
use kinogram_sim::truth::Truth;

const EXERCISES: [&str; 6] = [
    "arm-raise",
    "bicep-curl",
    "squat",
    "jumping-jack",
    "knee-raise",
    "side-bend",
];

fn run(opts: &SynthOptions) -> (Report, Truth) {
    let mut scene = SyntheticScene::new(opts).unwrap();
    let truth = scene.truth().clone();
    let dir = tempfile::tempdir().unwrap();
    let report = run_source(&mut scene, "synthetic", &sim_board(), dir.path(), false).unwrap();
    assert!(dir.path().join("report.json").is_file());
    assert_eq!(scene.format().width, report.input.width);
    (report, truth)
}

fn options(exercise: &str) -> SynthOptions {
    SynthOptions {
        exercises: parse_exercises(exercise).unwrap(),
        reps: 2,
        ..SynthOptions::default()
    }
}

#[test]
fn every_exercise_runs_and_scores() {
    for ex in EXERCISES {
        let (report, truth) = run(&options(ex));
        assert_eq!(report.input.frames, truth.frames, "{ex}");
        let e = evaluate(&report, &truth).unwrap();
        let json = serde_json::to_value(&e).unwrap();
        assert!(
            json["pose"]["n_joints_counted"].as_u64().unwrap() > 0,
            "{ex}"
        );
    }
}

#[test]
fn same_input_same_report() {
    let opts = options("squat");
    let (mut a, _) = run(&opts);
    let (mut b, _) = run(&opts);
    for r in [&mut a, &mut b] {
        r.timing_ms.clear();
        r.memory.peak_heap_bytes = 0;
    }
    assert_eq!(a, b);
}
