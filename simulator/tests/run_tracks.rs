//! `kinogram-sim run --tracks` (§2.2.2 in report.json): the point
//! trajectories of every sub-action under `tracks`; without the flag none.
//! `parts` are refined by their end points' trajectories either way.

#![allow(clippy::unwrap_used, clippy::float_arithmetic)]

use kinogram::report::Report;
use kinogram_sim::run::{run_source_with, sim_board, DetectorChoice, RunOptions};
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};

fn run(tracks: bool, dir: &std::path::Path) -> Report {
    let opts = SynthOptions {
        exercises: parse_exercises("arm-raise").unwrap(),
        reps: 1,
        seed: 5,
        ..SynthOptions::default()
    };
    let mut sc = SyntheticScene::new(&opts).unwrap();
    let run = RunOptions {
        detector: DetectorChoice::Classical,
        tracks,
        ..RunOptions::default()
    };
    run_source_with(&mut sc, "synthetic", &sim_board(), dir, false, &run).unwrap()
}

/// Distance from `p` to the segment `[a, b]` (`[x1, y1, x2, y2]`).
fn seg_dist(p: [f64; 2], s: [f64; 4]) -> f64 {
    let (dx, dy) = (s[2] - s[0], s[3] - s[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 == 0.0 {
        0.0
    } else {
        (((p[0] - s[0]) * dx + (p[1] - s[1]) * dy) / l2).clamp(0.0, 1.0)
    };
    (p[0] - s[0] - t * dx).hypot(p[1] - s[1] - t * dy)
}

#[test]
fn tracks_flag_writes_point_tracks_on_the_refined_parts() {
    let tmp = tempfile::tempdir().unwrap();
    let plain = run(false, &tmp.path().join("plain"));
    assert!(plain.tracks.is_none());
    let r = run(true, &tmp.path().join("tracks"));
    let frames = r.input.frames;
    let blocks = r.tracks.as_ref().expect("tracks written");
    let segments = r.segments.as_ref().unwrap();
    assert!(!blocks.is_empty());
    for rep in [&plain, &r] {
        let source = rep.parts_source.as_deref().unwrap();
        assert!(source.contains("refined as trajectories"), "{source}");
    }
    assert_eq!(plain.parts, r.parts);
    let assoc = plain.parts.as_ref().unwrap();
    let (mut near, mut all) = (0usize, 0usize);
    for b in blocks {
        // Each block is one sub-action.
        assert!(
            segments
                .iter()
                .any(|s| s.start == b.start && s.end == b.start + b.frames),
            "block {}+{} is not a segment",
            b.start,
            b.frames
        );
        assert!(b.points.len() <= 60);
        for p in &b.points {
            assert_eq!(p.xy.len(), b.frames);
            let track = &assoc[&p.part];
            for (k, xy) in p.xy.iter().enumerate() {
                if let (Some(xy), Some(seg)) = (xy, track[b.start + k]) {
                    all += 1;
                    if seg_dist(*xy, seg) <= 12.0 {
                        near += 1;
                    }
                }
            }
        }
    }
    assert!(all > 0);
    // The points ride on their part: flow and refinement may pull them
    // off a noisy detection by a few pixels, not away from it.
    assert!(
        near * 10 >= all * 9,
        "{near} of {all} point positions within 12 px of their part"
    );
    let parts = r.parts.as_ref().unwrap();
    assert_eq!(parts.len(), 10);
    assert!(parts.values().all(|v| v.len() == frames));
}
