//! Depiction (§2.3) against the synthetic generator's exact truth: the
//! arrows of cards made from truth part tracks (the input association and
//! trajectories will hand over) point the way the parts truly moved, and
//! parts that truly stayed still get none.
//!
//! Gates (issue 7), over every exercise, both views, seeds 2–4 (seed 1 was
//! used to choose [`DepictParams::default`]):
//! - for ≥ 90 % of arrows, the angle between the arrow's chord and the true
//!   displacement of its part's distal joint over the sub-action is ≤ 30°;
//! - no arrow for a part whose distal joint truly moved (farthest from its
//!   start position during the sub-action) less than 5 % of the torso.
//!
//! `cargo test --release -p kinogram-tests --test depict -- --nocapture`
//! prints the counts (`KINOGRAM_DEPICT_SEEDS=1` scores other seeds):
//! 600 of 624 arrows (96.2 %) within 30°, 72 undefined, 0 still parts with
//! an arrow, on seeds 2–4. Set `KINOGRAM_CARDS_OUT=DIR` to keep the cards of one
//! clip per exercise as PNG for looking at.

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

mod arrows;

use arrows::{score_cards, Tally};
use kinogram::pipeline::depict::{depict, DepictInput, DepictParams};
use kinogram::pipeline::parts::FrameTrack;
use kinogram::summarize::Segment;
use kinogram_sim::cards::{tracks_from_truth, truth_segments, MaskMotion};
use kinogram_sim::synth::{parse_exercises, Exercise, SynthOptions, SyntheticScene, View};
use kinogram_sim::truth::Truth;

fn scene(ex: &str, seed: u64, view: View) -> SyntheticScene {
    let opts = SynthOptions {
        exercises: parse_exercises(ex).unwrap(),
        reps: 2,
        seed,
        view,
        ..SynthOptions::default()
    };
    SyntheticScene::new(&opts).unwrap()
}

#[allow(clippy::float_arithmetic)]
fn score(truth: &Truth, tracks: &[FrameTrack], segs: &[Segment], label: &str, tally: &mut Tally) {
    let input = DepictInput {
        frames: truth.frames,
        working: (truth.width as usize, truth.height as usize),
        fps_milli: (truth.fps * 1000.0).round() as u64,
        segments: segs,
        tracks,
        points: None,
        motion: None,
        thumbs: None,
        time: None,
        curve: None,
    };
    let cards = depict(&input, &DepictParams::default());
    score_cards(truth, &cards, segs, label, tally);
}

fn run_seeds(seeds: &[u64]) -> Tally {
    if let Some(s) = std::env::var_os("KINOGRAM_DEPICT_SEEDS") {
        let seeds: Vec<u64> = s
            .to_string_lossy()
            .split(',')
            .filter_map(|v| v.trim().parse().ok())
            .collect();
        return run_seeds_inner(&seeds);
    }
    run_seeds_inner(seeds)
}

fn run_seeds_inner(seeds: &[u64]) -> Tally {
    let mut tally = Tally::default();
    for ex in Exercise::ALL.map(Exercise::name) {
        for view in [View::Front, View::Side] {
            for &seed in seeds {
                let sc = scene(ex, seed, view);
                let truth = sc.truth().clone();
                let tracks = tracks_from_truth(&truth, 1);
                let segs = truth_segments(&truth);
                score(
                    &truth,
                    &tracks,
                    &segs,
                    &format!("{ex}/{view}/{seed}"),
                    &mut tally,
                );
            }
        }
    }
    tally
}

#[test]
#[allow(clippy::float_arithmetic)]
fn arrows_follow_the_true_motion() {
    let t = run_seeds(&[2, 3, 4]);
    for w in &t.worst {
        eprintln!("  {w}");
    }
    let frac = t.within_30 as f64 / t.arrows.max(1) as f64;
    eprintln!(
        "arrows {}, within 30°: {} ({:.1} %), angle undefined: {}, still parts with an arrow: {}, moving parts without: {}",
        t.arrows,
        t.within_30,
        100.0 * frac,
        t.undefined,
        t.still_with_arrow,
        t.moved_without_arrow
    );
    assert!(t.arrows > 50, "{t:?}");
    assert!(frac >= 0.9, "{:.3} of arrows within 30°", frac);
    assert_eq!(t.still_with_arrow, 0, "{:?}", t.worst);
}

#[test]
fn cards_of_synthetic_clips_render_everywhere() {
    let keep = std::env::var_os("KINOGRAM_CARDS_OUT").map(std::path::PathBuf::from);
    let tmp = tempfile::tempdir().unwrap();
    for ex in Exercise::ALL.map(Exercise::name) {
        let sc = scene(ex, 2, View::Front);
        let dir = keep
            .as_ref()
            .map_or_else(|| tmp.path().join(ex), |k| k.join(ex));
        let motion = MaskMotion::from_scene(&sc);
        let written = kinogram_sim::cards::write_truth_cards(&sc, &motion, &dir).unwrap();
        assert!(written >= 3, "{ex}: {written}");
        assert!(dir.join("card-01.png").is_file());
        assert!(dir.join("overview.png").is_file());
    }
}
