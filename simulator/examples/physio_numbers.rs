//! Repetition counts, per-repetition angle errors and side names through
//! the whole pipeline (landmark detector → association → physio), on
//! synthetic clips and on the shared real clips.
//!
//! ```text
//! cargo run --release -p kinogram-sim --example physio_numbers -- \
//!     [--exercises arm-raise,squat] [--reps 2,3,5,10] [--seeds 2] \
//!     [--noise 4 --shake 2] [--view front|side] [--real] [--cache DIR]
//! ```
//!
//! Each clip's pipeline tracks are cached under `--cache` (default
//! `target/physio-cache`), so re-scoring after a change to the counting
//! does not rerun the detector; delete the folder after a change to the
//! detector or the association.

#![allow(clippy::unwrap_used, clippy::float_arithmetic)]

use std::path::{Path, PathBuf};

use kinogram::pipeline::physio::PhysioParams;
use kinogram_sim::imagedir::ImageDirSource;
use kinogram_sim::physio_eval::{pipeline_tracks, score, ClipTracks};
use kinogram_sim::run::{sim_board, DetectorChoice};
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene, View};
use kinogram_sim::truth::Truth;

const EXERCISES: &str = "arm-raise,bicep-curl,squat,jumping-jack,knee-raise,side-bend";
const REAL: [&str; 5] = [
    "bicep_curl",
    "jumping_jacks_a",
    "taiji_hybrik",
    "davis_dance-twirl",
    "jhmdb_catch_goalkeeping",
];

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn list(s: &str) -> Vec<u64> {
    s.split(',').filter_map(|v| v.trim().parse().ok()).collect()
}

fn cached(path: &Path, make: impl FnOnce() -> ClipTracks) -> ClipTracks {
    if let Ok(c) = ClipTracks::load(path) {
        return c;
    }
    let c = make();
    c.save(path).unwrap();
    c
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let exercises = arg(&args, "--exercises").unwrap_or_else(|| EXERCISES.to_string());
    let reps = list(&arg(&args, "--reps").unwrap_or_else(|| "2,3,5,10".into()));
    let seeds = list(&arg(&args, "--seeds").unwrap_or_else(|| "2".into()));
    let noise: f64 = arg(&args, "--noise").map_or(0.0, |v| v.parse().unwrap());
    let shake: f64 = arg(&args, "--shake").map_or(0.0, |v| v.parse().unwrap());
    let view: View = arg(&args, "--view").map_or(View::Front, |v| v.parse().unwrap());
    let cache =
        PathBuf::from(arg(&args, "--cache").unwrap_or_else(|| "target/physio-cache".into()));
    std::fs::create_dir_all(&cache).unwrap();
    let board = sim_board();
    let p = PhysioParams::default();
    let front = view == View::Front;

    if args.iter().any(|a| a == "--real") {
        real(&cache, &p);
        return;
    }
    println!(
        "exercise      reps seed  pipeline            truth               sides   err°  err° all"
    );
    let (mut exact, mut total, mut worst, mut worst_all, mut wrong_sides) =
        (0, 0, 0.0f64, 0.0f64, 0);
    for ex in exercises.split(',') {
        for &r in &reps {
            for &seed in &seeds {
                let opts = SynthOptions {
                    exercises: parse_exercises(ex).unwrap(),
                    reps: u32::try_from(r).unwrap(),
                    seed,
                    noise,
                    shake,
                    view,
                    ..SynthOptions::default()
                };
                let key = format!("{ex}-{r}-s{seed}-n{noise}-k{shake}-{view:?}.json");
                let clip = cached(&cache.join(key), || {
                    let mut scene = SyntheticScene::new(&opts).unwrap();
                    pipeline_tracks(&mut scene, &board, DetectorChoice::Landmark).unwrap()
                });
                let scene = SyntheticScene::new(&opts).unwrap();
                let s = score(&clip, scene.truth(), front, &p);
                total += 1;
                let ok = s.counts.len() == 1 && s.counts[0].1 == r as usize;
                exact += usize::from(ok);
                wrong_sides += usize::from(!s.sides_right);
                worst = worst.max(s.max_err_deg.unwrap_or(0.0));
                worst_all = worst_all.max(s.max_err_all_deg.unwrap_or(0.0));
                println!(
                    "{ex:13} {r:4} {seed:4}  {:19} {:19} {:7} {:5} {:5}{}{}",
                    fmt_counts(&s.counts),
                    fmt_counts(&s.truth_counts),
                    s.sides.kind(),
                    s.max_err_deg.map_or("-".into(), |v| format!("{v:.1}")),
                    s.max_err_all_deg.map_or("-".into(), |v| format!("{v:.1}")),
                    if ok { "" } else { "  <- count" },
                    if s.sides_right {
                        ""
                    } else {
                        "  <- WRONG SIDES"
                    }
                );
            }
        }
    }
    println!(
        "exact counts {exact}/{total}; max error {worst:.1}° (counted joint), {worst_all:.1}° (every angle); wrong side names {wrong_sides}"
    );
}

fn fmt_counts(c: &[(&str, usize)]) -> String {
    let v: Vec<String> = c.iter().map(|(n, k)| format!("{}×{k}", short(n))).collect();
    v.join(" ")
}

fn short(n: &str) -> &str {
    match n {
        "upper_arm_tilt" => "uat",
        "lower_arm_tilt" => "lat",
        "upper_leg_tilt" => "ult",
        "lower_leg_tilt" => "llt",
        "pelvis_height" => "ht",
        other => other,
    }
}

fn real(cache: &Path, p: &PhysioParams) {
    let data = kinogram_sim::shared_dir().join("data/real");
    let board = sim_board();
    println!("clip                     pipeline            truth               sides  err° all");
    for name in REAL {
        let dir = data.join(name);
        let Ok(truth) = Truth::load(&dir.join("truth.json")) else {
            println!("{name}: no truth.json");
            continue;
        };
        let fps = kinogram_sim::run::parse_fps(&format!("{}", truth.fps)).unwrap_or_else(|_| {
            kinogram_sim::run::parse_fps(&format!("{:.3}", truth.fps)).unwrap()
        });
        let clip = cached(&cache.join(format!("real-{name}.json")), || {
            let mut src = ImageDirSource::open(&dir.join("frames"), fps).unwrap();
            pipeline_tracks(&mut src, &board, DetectorChoice::Landmark).unwrap()
        });
        let s = score(&clip, &truth, true, p);
        println!(
            "{name:24} {:19} {:19} {:6} {}",
            fmt_counts(&s.counts),
            fmt_counts(&s.truth_counts),
            s.sides.kind(),
            s.max_err_all_deg.map_or("-".into(), |v| format!("{v:.1}")),
        );
    }
}
