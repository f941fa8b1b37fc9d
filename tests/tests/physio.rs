//! The physio numbers (`kinogram::pipeline::physio`) on the synthetic
//! generator's exact joints: repetition counts for every exercise at 2 to
//! 10 repetitions, and left/right named from the image in front views.
//! This checks the counting, naming and range-of-motion logic on perfect
//! tracks; the numbers through the whole pipeline are measured on the
//! pipeline's own tracks (`cargo run --release -p kinogram-sim --example
//! physio_numbers`).

// Helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use kinogram::pipeline::parts::{FrameTrack, Part, Pt};
use kinogram::pipeline::physio::{analyse, clip_angles, Joint, PhysioParams, Sides};
use kinogram::summarize::Segment;
use kinogram_sim::synth::{parse_exercises, Exercise, SynthOptions, SyntheticScene, View};
use kinogram_sim::truth::Truth;

/// Truth joints as associated tracks, index 1 = the patient's left.
pub fn tracks_of(t: &Truth) -> Vec<FrameTrack> {
    let at = |name: &str, f: usize| -> Option<Pt> {
        let [x, y] = t.joint(name)?.get(f).copied().flatten()?;
        #[allow(clippy::cast_possible_truncation)]
        Some(Pt::new(
            (x * 16.0).round() as i32,
            (y * 16.0).round() as i32,
        ))
    };
    (0..t.frames)
        .map(|f| {
            let seg = |a: &str, b: &str| Some((at(a, f)?, at(b, f)?));
            let mut tr: FrameTrack = [None; 10];
            tr[Part::Head.index()] = seg("neck", "head_top");
            tr[Part::Torso.index()] = seg("neck", "pelvis");
            for (side, s) in [("l", 0), ("r", 1)] {
                let j = |n: &str| format!("{n}_{side}");
                let p = |a: Part, b: Part| if s == 0 { a } else { b };
                tr[p(Part::UpperArm1, Part::UpperArm2).index()] = seg(&j("shoulder"), &j("elbow"));
                tr[p(Part::LowerArm1, Part::LowerArm2).index()] = seg(&j("elbow"), &j("wrist"));
                tr[p(Part::UpperLeg1, Part::UpperLeg2).index()] = seg(&j("hip"), &j("knee"));
                tr[p(Part::LowerLeg1, Part::LowerLeg2).index()] = seg(&j("knee"), &j("ankle"));
            }
            tr
        })
        .collect()
}

fn segments_of(t: &Truth) -> Vec<Segment> {
    let mut starts = vec![0];
    starts.extend(&t.boundaries);
    starts
        .iter()
        .enumerate()
        .map(|(i, &s)| Segment {
            start: s,
            end: starts.get(i + 1).copied().unwrap_or(t.frames),
        })
        .collect()
}

#[test]
fn repetitions_are_counted_exactly_on_true_joints() {
    let p = PhysioParams::default();
    for ex in Exercise::ALL.map(Exercise::name) {
        for reps in [2, 3, 5, 10] {
            for view in [View::Front, View::Side] {
                let scene = SyntheticScene::new(&SynthOptions {
                    exercises: parse_exercises(ex).unwrap(),
                    reps,
                    view,
                    ..SynthOptions::default()
                })
                .unwrap();
                let t = scene.truth();
                let phys = analyse(
                    &tracks_of(t),
                    &segments_of(t),
                    25_000,
                    view == View::Front,
                    &p,
                );
                let counts: Vec<usize> =
                    phys.movements.iter().map(|m| m.repetitions.len()).collect();
                if view == View::Front {
                    assert_eq!(counts, [reps as usize], "{ex} ×{reps} {view:?}: {phys:?}");
                    assert_eq!(phys.sides, Sides::OneIsLeft, "{ex} front");
                } else {
                    // Side views: a side bend moves toward the camera and is
                    // not counted reliably; reported, not gated.
                    if counts != [reps as usize] {
                        eprintln!("{ex} ×{reps} side view: counted {counts:?}");
                    }
                    assert_eq!(phys.sides, Sides::Unknown, "{ex} side");
                }
            }
        }
    }
}

#[test]
fn two_exercises_are_two_movements() {
    let scene = SyntheticScene::new(&SynthOptions {
        exercises: parse_exercises("arm-raise,squat").unwrap(),
        reps: 3,
        ..SynthOptions::default()
    })
    .unwrap();
    let t = scene.truth();
    let phys = analyse(
        &tracks_of(t),
        &segments_of(t),
        25_000,
        true,
        &PhysioParams::default(),
    );
    let found: Vec<(&str, usize)> = phys
        .movements
        .iter()
        .map(|m| (m.joint.name(), m.repetitions.len()))
        .collect();
    // A front-view squat changes no image-plane angle: the thighs tilt
    // toward the camera and the pelvis drops, and that is what counts it
    // (the joint is chosen on changes scaled by each signal's noise; the
    // pelvis height and the thigh tilt both see the squat).
    assert_eq!(found.len(), 2, "{phys:?}");
    assert_eq!(found[0], ("shoulder", 3), "{phys:?}");
    assert!(
        ["pelvis_height", "upper_leg_tilt"].contains(&found[1].0) && found[1].1 == 3,
        "{phys:?}"
    );
}

/// On true joints the stage itself adds no range-of-motion error: each
/// repetition's min and max of every image-plane angle is within 1° of the
/// unfiltered true angles over the same frames (the median filter only
/// removes one-frame spikes), and a repetition is a whole cycle: the
/// counted angle's min is the rest angle, within 2° of the lowest value of
/// the whole movement.
#[test]
fn repetition_extremes_are_the_true_angles_on_true_joints() {
    let p = PhysioParams::default();
    for ex in Exercise::ALL.map(Exercise::name) {
        for reps in [3, 7] {
            let scene = SyntheticScene::new(&SynthOptions {
                exercises: parse_exercises(ex).unwrap(),
                reps,
                seed: 1,
                ..SynthOptions::default()
            })
            .unwrap();
            let t = scene.truth();
            let tracks = tracks_of(t);
            let angles = clip_angles(&tracks);
            let phys = analyse(&tracks, &segments_of(t), 25_000, true, &p);
            for m in &phys.movements {
                let mj = Joint::ALL.iter().position(|&j| j == m.joint).unwrap();
                for (i, rep) in m.repetitions.iter().enumerate() {
                    for (j, joint) in Joint::ALL.iter().enumerate() {
                        if !joint.is_angle() {
                            continue;
                        }
                        for k in 0..2 {
                            let Some(r) = rep.rom[j][k] else { continue };
                            let v: Vec<i32> = angles[rep.start..rep.end]
                                .iter()
                                .filter_map(|a| a[j][k])
                                .collect();
                            let (lo, hi) = (*v.iter().min().unwrap(), *v.iter().max().unwrap());
                            assert!(
                                (r.min - lo).abs() <= 10 && (r.max - hi).abs() <= 10,
                                "{ex} ×{reps} rep {i} {joint:?} slot {k}: {r:?} vs {lo}..{hi}"
                            );
                        }
                    }
                    if m.joint.is_angle() {
                        let k = (0..2)
                            .max_by_key(|&k| m.rom[mj][k].map_or(-1, |r| r.span()))
                            .unwrap();
                        let (Some(r), Some(all)) = (rep.rom[mj][k], m.rom[mj][k]) else {
                            continue;
                        };
                        assert!(
                            r.min - all.min <= 20,
                            "{ex} ×{reps} rep {i}: min {} is not the rest ({})",
                            r.min,
                            all.min
                        );
                    }
                }
            }
        }
    }
}
