//! Depiction (§2.3) through the whole pipeline: synthetic clips recorded
//! with the landmark detector, summarised (segmentation, association,
//! point trajectories), and the arrows of the resulting cards scored
//! against the generator's truth as in `depict.rs` — once drawn from the
//! point trajectories of §2.2.2 (what the appliance does) and once from
//! the stand-in samples along the associated segments, side by side.
//!
//! The pipeline's index 1/2 need not be the patient's left/right; each
//! chain (arms, legs) is matched to the truth's sides once per clip (the
//! cheaper of the two labellings over the whole clip) before scoring.
//!
//! `cargo test --release -p kinogram-tests --test depict_pipeline --
//! --ignored --nocapture` scores every exercise, both views, seeds 2–3
//! (24 clips; about 4 minutes on an idle core; `DP_CLIPS=knee-raise/side`
//! keeps the clips whose `exercise/view` starts with one of its
//! comma-separated prefixes). A part is still when
//! neither of its end joints moved 5 % of the torso. Measured:
//!
//! | arrows from | arrows | within 30° | on still parts | moving parts without |
//! |---|---|---|---|---|
//! | point trajectories (§2.2.2) | 380 | 350 (92.1 %) | 12 | 203 |
//! | stand-in samples on the segments | 394 | 366 (92.9 %) | 14 | 180 |
//!
//! Both with the flow check of `depict.rs` (an arrow the image motion does
//! not confirm is dropped; without it, before the last segmentation
//! change: 420 arrows, 91.4 %, 31 on still parts). Before the landmark
//! detector's second look at a jump: 384 arrows, 351 within 30° (91.4 %),
//! 14 on still parts. `LM_MODEL=full` runs the full network instead: 396
//! arrows, 370 within 30° (93.4 %), 8 on still parts, all on knee-raise
//! side views (before the second look 392, 91.3 %, 8). All 12 of lite's
//! arrows on still parts are on the legs of knee-raise side views (before
//! the second look, 2 more were on the thighs of a side bend seen from
//! the side). They come from the detections' leg names, not the
//! depiction: each of the 12 is a part whose truth did not move at all in
//! its sub-action (`DP_CLIPS=knee-raise/side`: "moved 0.0 px"), mostly in
//! pairs (thigh and shin) over both halves of a repetition — the raised leg's
//! arrows under the other leg's index, because the clip's one labelling of
//! the legs fits some repetitions and not the others: seen from the side
//! the network names the raised leg the near one (`landmark.rs`, "Which
//! leg is near"), and the association can only follow its names across
//! the rests where the legs coincide. (The side bend's two, before the
//! second look, followed a 3-frame, 30 px jump of the detected knees that
//! the trajectories kept.) Neither the flow direction, nor the points' distance
//! to the foreground, nor merging coinciding paired arrows tells these
//! from true arrows (each, measured on these 24 clips, drops more true
//! arrows than false ones). Many short true motions get no arrow: the
//! clutter threshold is a fifth of the torso, and the coarse flow
//! under-reports a thin limb's motion. The quick test runs three clips.

#![allow(clippy::unwrap_used, clippy::float_arithmetic)]

mod arrows;

use arrows::{score_cards, Tally};
use kinogram::config::LandmarkModel;
use kinogram::pipeline::depict::{depict, DepictInput, DepictParams, PartPoints};
use kinogram::pipeline::parts::{FrameTrack, Part, COORD_ONE};
use kinogram::recorder::Recorder;
use kinogram::summarize::summarize;
use kinogram_hal::{FrameBuf, FrameSource};
use kinogram_sim::run::{sim_board, DetectorChoice};
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene, View};
use kinogram_sim::truth::Truth;

/// Mean distance (px) of the pipeline's distal ends of `parts` to the
/// truth joints `joints`, over the frames where both exist.
fn chain_cost(tracks: &[FrameTrack], truth: &Truth, parts: [Part; 2], joints: [&str; 2]) -> f64 {
    let c = f64::from(COORD_ONE);
    let mut sum = 0.0;
    for (part, joint) in parts.into_iter().zip(joints) {
        let track = truth.joint(joint).unwrap();
        for (t, tr) in tracks.iter().enumerate() {
            if let (Some((_, d)), Some(Some(q))) = (tr[part.index()], track.get(t)) {
                sum += (f64::from(d.x) / c - q[0]).hypot(f64::from(d.y) / c - q[1]);
            }
        }
    }
    sum
}

/// The truth with left and right exchanged on the chains where the
/// pipeline's index 1 follows the patient's right.
fn matched_truth(tracks: &[FrameTrack], truth: &Truth) -> Truth {
    let mut out = truth.clone();
    let chains = [
        (
            Part::LowerArm1,
            Part::LowerArm2,
            "wrist",
            ["shoulder", "elbow", "wrist"],
        ),
        (
            Part::LowerLeg1,
            Part::LowerLeg2,
            "ankle",
            ["hip", "knee", "ankle"],
        ),
    ];
    for (p1, p2, end, joints) in chains {
        let (l, r) = (format!("{end}_l"), format!("{end}_r"));
        let keep = chain_cost(tracks, truth, [p1, p2], [&l, &r]);
        let swap = chain_cost(tracks, truth, [p1, p2], [&r, &l]);
        if swap < keep {
            for j in joints {
                let (a, b) = (format!("{j}_l"), format!("{j}_r"));
                let ja = out.joints.remove(&a);
                let jb = out.joints.remove(&b);
                if let Some(v) = jb {
                    out.joints.insert(a, v);
                }
                if let Some(v) = ja {
                    out.joints.insert(b, v);
                }
            }
        }
    }
    out
}

/// Records `ex` with the landmark detector and scores both kinds of arrow.
fn run_clip(ex: &str, seed: u64, view: View, traj: &mut Tally, stand_in: &mut Tally) {
    let opts = SynthOptions {
        exercises: parse_exercises(ex).unwrap(),
        reps: 2,
        seed,
        view,
        ..SynthOptions::default()
    };
    let mut sc = SyntheticScene::new(&opts).unwrap();
    let truth = sc.truth().clone();
    let mut board = sim_board();
    // LM_MODEL=full measures the full network instead of the board's.
    if std::env::var("LM_MODEL").as_deref() == Ok("full") {
        board.landmark.model = LandmarkModel::Full;
    }
    let fmt = sc.format();
    let det = DetectorChoice::Landmark.build(&board, fmt);
    assert!(det.is_some(), "the landmark model loads");
    let mut rec = Recorder::with_stages(&board, fmt, &Default::default(), det).unwrap();
    let mut frame = FrameBuf::new(fmt);
    while let Some(info) = sc.read_frame(&mut frame).unwrap() {
        rec.push(&frame, info).unwrap();
    }
    let summary = summarize(&rec);
    let segs = summary.segments.clone().unwrap();
    let tracks = summary.parts.clone().unwrap();
    let truth = matched_truth(&tracks, &truth);
    let label = format!("{ex}/{view}/{seed}");
    for (points, tally) in [
        (
            summary.points.as_ref().map(|p| p as &dyn PartPoints),
            &mut *traj,
        ),
        (None, &mut *stand_in),
    ] {
        let input = DepictInput {
            frames: rec.frames(),
            working: rec.working_size(),
            fps_milli: fmt.fps.millis(),
            segments: &segs,
            tracks: &tracks,
            points,
            motion: Some(rec.store()),
            thumbs: None,
            time: None,
            curve: None,
        };
        let cards = depict(&input, &DepictParams::default());
        score_cards(&truth, &cards, &segs, &label, tally);
    }
}

fn report(name: &str, t: &Tally) -> f64 {
    let frac = t.within_30 as f64 / t.arrows.max(1) as f64;
    eprintln!(
        "{name}: arrows {}, within 30°: {} ({:.1} %), undefined {}, still parts with an arrow {}, moving parts without {}",
        t.arrows,
        t.within_30,
        100.0 * frac,
        t.undefined,
        t.still_with_arrow,
        t.moved_without_arrow
    );
    frac
}

fn run_set(clips: &[(&str, u64, View)]) -> (Tally, Tally) {
    let (mut traj, mut stand_in) = (Tally::default(), Tally::default());
    for &(ex, seed, view) in clips {
        run_clip(ex, seed, view, &mut traj, &mut stand_in);
    }
    for w in &traj.worst {
        eprintln!("  trajectories: {w}");
    }
    report("point trajectories", &traj);
    report("stand-in samples", &stand_in);
    (traj, stand_in)
}

#[test]
fn pipeline_arrows_follow_the_true_motion() {
    let (traj, stand_in) = run_set(&[
        ("arm-raise", 2, View::Front),
        ("squat", 3, View::Side),
        ("jumping-jack", 3, View::Front),
    ]);
    assert!(traj.arrows >= 6, "{traj:?}");
    // A floor against regressions, below the 90 % (met on the 24
    // clips of the ignored test; 84.1 % on these three).
    let frac = traj.within_30 as f64 / traj.arrows as f64;
    assert!(frac >= 0.8, "{frac:.3} of arrows within 30°: {traj:?}");
    assert!(
        traj.still_with_arrow <= stand_in.still_with_arrow,
        "trajectories draw more arrows on still parts than the stand-in: {traj:?}"
    );
}

#[test]
#[ignore = "about 2 minutes: every exercise, both views, seeds 2-3"]
fn pipeline_arrows_every_exercise() {
    let mut clips = Vec::new();
    for ex in [
        "arm-raise",
        "bicep-curl",
        "squat",
        "jumping-jack",
        "knee-raise",
        "side-bend",
    ] {
        for view in [View::Front, View::Side] {
            for seed in [2, 3] {
                clips.push((ex, seed, view));
            }
        }
    }
    // DP_CLIPS=knee-raise/side,squat keeps the clips whose
    // "exercise/view" starts with one of the comma-separated prefixes.
    if let Ok(keep) = std::env::var("DP_CLIPS") {
        clips.retain(|(ex, _, view)| {
            let name = format!("{ex}/{view}");
            keep.split(',').any(|k| name.starts_with(k))
        });
    }
    let (traj, stand_in) = run_set(&clips);
    let frac = traj.within_30 as f64 / traj.arrows.max(1) as f64;
    assert!(frac >= 0.8, "{frac:.3} of arrows within 30°");
    assert!(
        traj.still_with_arrow < stand_in.still_with_arrow,
        "trajectories draw more arrows on still parts than the stand-in"
    );
}
