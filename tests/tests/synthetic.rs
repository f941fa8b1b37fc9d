//! End to end on synthetic clips: synth → run → eval through the same code as
//! `kinogram-sim`, scored against the generator's exact truth.

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use kinogram::report::Report;
use kinogram_hal::FrameSource;
use kinogram_sim::eval::evaluate;
use kinogram_sim::run::{run_source, sim_board};
use kinogram_sim::synth::{parse_exercises, Exercise, SynthOptions, SyntheticScene};
use kinogram_sim::truth::Truth;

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
    let (mut sum_f1, mut sum_chance) = (0.0, 0.0);
    for ex in Exercise::ALL.map(Exercise::name) {
        let (report, truth) = run(&options(ex));
        assert_eq!(report.input.frames, truth.frames, "{ex}");
        let e = evaluate(&report, &truth).unwrap();
        let json = serde_json::to_value(&e).unwrap();
        assert!(
            json["pose"]["n_joints_counted"].as_u64().unwrap() > 0,
            "{ex}"
        );
        let b = &e.boundaries.at_0_1s;
        let f1 = b.f1.unwrap();
        eprintln!("{ex}: F1@0.1s {f1:.3}, chance {:.3}", b.chance_f1);
        sum_f1 += f1;
        sum_chance += b.chance_f1;
    }
    // Segmentation (§2.1) must beat evenly spaced boundaries clearly on
    // average; the gate (F1 ≥ 0.9 on each) is measured by
    // bench/segmentation.sh and not met yet (front-view curls are weak).
    let n = Exercise::ALL.len() as f64;
    let (f1, chance) = (sum_f1 / n, sum_chance / n);
    assert!(f1 >= chance + 0.25, "mean F1 {f1:.3} vs chance {chance:.3}");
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
