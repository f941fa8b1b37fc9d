//! End to end on the shared real clips: `kinogram-sim run` on each clip's
//! frames at its truth frame rate, then `kinogram_sim::eval` of the written
//! report.json against its truth.json, PCK@0.2 of `parts` (what the cards,
//! the physio numbers and outside tools read) held to issue 5's gates.
//!
//! jumping_jacks_a, taiji_hybrik and bicep_curl are scored against
//! MediaPipe heavy's output (agreement, gate 0.9); jhmdb_catch_goalkeeping
//! against human labels (accuracy, gate 0.45; MediaPipe's own runtime with
//! the same lite model gets 0.497 there). davis_dance-twirl has no gate and
//! is printed only. A clip whose shared data is absent is skipped.

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::process::Command;

use kinogram_sim::eval::eval_files;
use kinogram_sim::truth::Truth;

/// Issue 5's PCK@0.2 gates on report.json.
const GATES: [(&str, f64); 4] = [
    ("jumping_jacks_a", 0.9),
    ("taiji_hybrik", 0.9),
    ("bicep_curl", 0.9),
    ("jhmdb_catch_goalkeeping", 0.45),
];

#[test]
fn report_parts_meet_the_landmark_gates_on_the_real_clips() {
    let tmp = tempfile::tempdir().unwrap();
    let mut misses = Vec::new();
    for name in kinogram_sim::REAL_CLIPS {
        let dir = kinogram_sim::shared_dir().join("data/real").join(name);
        if !dir.join("frames").is_dir() {
            eprintln!("skipping {name}: no shared data");
            continue;
        }
        let truth = Truth::load(&dir.join("truth.json")).unwrap();
        let out = tmp.path().join(name);
        let fps = format!("{:.6}", truth.fps);
        let run = Command::new(env!("CARGO_BIN_EXE_kinogram-sim"))
            .arg("run")
            .arg(dir.join("frames"))
            .args(["--fps", &fps, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{name}: run failed: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        let e = eval_files(&out.join("report.json"), &dir.join("truth.json")).unwrap();
        let pck = e.pose.pck.unwrap_or(0.0);
        println!("{name}: report PCK@0.2 {pck:.3}");
        println!("  per joint: {}", e.pose.per_joint_text());
        if let Some(&(_, gate)) = GATES.iter().find(|(n, _)| *n == name) {
            if pck < gate {
                misses.push(format!("{name}: {pck:.3} < {gate}"));
            }
        }
    }
    assert!(misses.is_empty(), "below the gate: {misses:?}");
}
