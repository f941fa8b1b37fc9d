//! Association (§2.2.1) and trajectories (§2.2.2) end to end on synthetic
//! clips: candidates made from the generator's truth joints with noise,
//! dropped detections, false positives and random side order; the motion
//! (flow, foreground, `g`) made from the truth skeleton. Scored by the same
//! `eval` as `kinogram-sim eval`.
//!
//! `cargo test --release -p kinogram-tests --test associate -- --nocapture`
//! prints every clip's PCK and side-swap rate. Weights were calibrated on
//! seed 1; the gates run on seeds 2 and 3.

#![allow(clippy::unwrap_used, clippy::float_arithmetic)]

use kinogram::pipeline::associate::{AssocParams, Associator};
use kinogram::pipeline::clip::ClipMotion;
use kinogram::pipeline::parts::{Candidate, FrameParts, FrameTrack, Part, PartType, Pt, SideHint};
use kinogram::pipeline::rng::SplitMix64;
use kinogram::pipeline::trajectory::{refine_parts, TrajParams};
use kinogram::report::{InputInfo, MemoryJson, Report};
use kinogram_sim::eval::{evaluate, Evaluation};
use kinogram_sim::synth::{Exercise, SynthOptions, SyntheticScene};
use kinogram_sim::truth::Truth;

/// Joint names (proximal, distal) of each part, in [`Part::ALL`] order,
/// with `{}` standing for the side.
const PART_JOINTS: [(&str, &str); 10] = [
    ("neck", "head_top"),
    ("neck", "pelvis"),
    ("shoulder_l", "elbow_l"),
    ("shoulder_r", "elbow_r"),
    ("elbow_l", "wrist_l"),
    ("elbow_r", "wrist_r"),
    ("hip_l", "knee_l"),
    ("hip_r", "knee_r"),
    ("knee_l", "ankle_l"),
    ("knee_r", "ankle_r"),
];

/// Per frame, the ten true segments in pixels (`None` where a joint is
/// outside the frame), in [`Part::ALL`] order (`_1` = left).
fn true_segments(truth: &Truth) -> Vec<[Option<[f64; 4]>; 10]> {
    (0..truth.frames)
        .map(|m| {
            PART_JOINTS.map(|(a, b)| {
                let pa = truth.joint(a)?[m]?;
                let pb = truth.joint(b)?[m]?;
                Some([pa[0], pa[1], pb[0], pb[1]])
            })
        })
        .collect()
}

struct Rng(SplitMix64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0.next_u64()
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.unit().max(1e-12), self.unit());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

fn q4(x: f64) -> i32 {
    (x * 16.0).round() as i32
}

/// Detector noise model.
#[derive(Debug, Clone, Copy)]
struct Noise {
    /// Per-coordinate σ of an end point, pixels.
    sigma: f64,
    /// Probability that a part is not detected.
    drop: f64,
    /// Probability of a false positive per part type and frame.
    false_pos: f64,
    /// Probability that a detected end point is a gross error (±25 px).
    gross: f64,
}

const NOISE: Noise = Noise {
    sigma: 2.5,
    drop: 0.1,
    false_pos: 0.3,
    gross: 0.03,
};

/// Candidates from the truth with `noise`, scored so that the true ones
/// mostly score higher; sides in random order.
fn candidates(segs: &[[Option<[f64; 4]>; 10]], noise: Noise, seed: u64) -> Vec<FrameParts> {
    let mut rng = Rng(SplitMix64::new(seed));
    segs.iter()
        .map(|frame| {
            let mut fp = FrameParts::default();
            for p in Part::ALL {
                let Some(s) = frame[p.index()] else { continue };
                if rng.unit() < noise.drop {
                    continue;
                }
                let mut e = s.map(|v| v + noise.sigma * rng.gauss());
                for k in 0..2 {
                    if rng.unit() < noise.gross {
                        e[2 * k] += 50.0 * (rng.unit() - 0.5);
                        e[2 * k + 1] += 50.0 * (rng.unit() - 0.5);
                    }
                }
                let c = Candidate {
                    proximal: Pt::new(q4(e[0]), q4(e[1])),
                    distal: Pt::new(q4(e[2]), q4(e[3])),
                    score: (12000.0 + 20000.0 * rng.unit()) as u16,
                    side: SideHint::Unknown,
                };
                fp.list_mut(p.part_type()).insert(c);
            }
            // A false positive: a segment of the part's length somewhere
            // near the body (a limb of the wrong type, clutter).
            if let Some(torso) = frame[Part::Torso.index()] {
                for t in PartType::ALL {
                    if rng.unit() >= noise.false_pos {
                        continue;
                    }
                    let (cx, cy) = (
                        torso[0] + 120.0 * (rng.unit() - 0.5),
                        torso[1] + 160.0 * (rng.unit() - 0.3),
                    );
                    let ang = rng.unit() * std::f64::consts::TAU;
                    let c = Candidate {
                        proximal: Pt::new(q4(cx), q4(cy)),
                        distal: Pt::new(q4(cx + 25.0 * ang.cos()), q4(cy + 25.0 * ang.sin())),
                        score: (14000.0 * rng.unit()) as u16,
                        side: SideHint::Unknown,
                    };
                    fp.list_mut(t).insert(c);
                }
            }
            fp
        })
        .collect()
}

/// The truth skeleton as a [`ClipMotion`]: a point moves with the nearest
/// true segment (its position along the segment and its offset across it
/// kept); the person is a capsule of radius `RADIUS` around each segment.
struct SkeletonMotion {
    segs: Vec<[Option<[f64; 4]>; 10]>,
    size: (usize, usize),
}

const RADIUS: f64 = 6.0;

impl SkeletonMotion {
    /// Nearest segment of frame `t` to `(x, y)`: index, distance, and
    /// (along, across) coordinates.
    fn nearest(&self, t: usize, x: f64, y: f64) -> Option<(usize, f64, f64, f64)> {
        let mut best: Option<(usize, f64, f64, f64)> = None;
        for (i, s) in self.segs.get(t)?.iter().enumerate() {
            let Some(s) = s else { continue };
            let (dx, dy) = (s[2] - s[0], s[3] - s[1]);
            let len2 = (dx * dx + dy * dy).max(1e-9);
            let u = (((x - s[0]) * dx + (y - s[1]) * dy) / len2).clamp(0.0, 1.0);
            let (px, py) = (s[0] + u * dx, s[1] + u * dy);
            let d = (x - px).hypot(y - py);
            let across = ((x - s[0]) * -dy + (y - s[1]) * dx) / len2.sqrt();
            if best.is_none_or(|b| d < b.1) {
                best = Some((i, d, u, across));
            }
        }
        best
    }
}

impl ClipMotion for SkeletonMotion {
    fn frames(&self) -> usize {
        self.segs.len()
    }
    fn size(&self) -> (usize, usize) {
        self.size
    }
    fn flow(&self, t: usize, p: Pt) -> Pt {
        let (x, y) = (f64::from(p.x) / 16.0, f64::from(p.y) / 16.0);
        let Some((i, _, u, across)) = self.nearest(t, x, y) else {
            return Pt::default();
        };
        let Some(Some(s)) = self.segs.get(t + 1).map(|f| f[i]) else {
            return Pt::default();
        };
        let (dx, dy) = (s[2] - s[0], s[3] - s[1]);
        let len = dx.hypot(dy).max(1e-9);
        let nx = s[0] + u * dx - across * dy / len;
        let ny = s[1] + u * dy + across * dx / len;
        Pt::new(q4(nx - x), q4(ny - y))
    }
    fn g_plane(&self, t: usize, out: &mut [u16]) {
        // Sampled at the centre of 4 × 4 blocks (g is smooth; this keeps
        // the tests fast).
        let (w, h) = self.size;
        for by in (0..h).step_by(4) {
            for bx in (0..w).step_by(4) {
                let d = self
                    .nearest(t, bx as f64 + 1.5, by as f64 + 1.5)
                    .map_or(f64::from(u16::MAX), |n| 3.0 * (n.1 - RADIUS).max(0.0));
                let v = d.min(f64::from(u16::MAX)) as u16;
                for yy in by..(by + 4).min(h) {
                    for xx in bx..(bx + 4).min(w) {
                        out[yy * w + xx] = v;
                    }
                }
            }
        }
    }
    fn is_foreground(&self, t: usize, x: usize, y: usize) -> bool {
        self.nearest(t, x as f64, y as f64)
            .is_some_and(|n| n.1 <= RADIUS)
    }
}

fn report(truth: &Truth, tracks: &[FrameTrack]) -> Report {
    let summary = kinogram::summarize::Summary {
        frames: truth.frames,
        scale: 1,
        parts: Some(tracks.to_vec()),
        ..Default::default()
    };
    Report::new(
        InputInfo {
            width: truth.width,
            height: truth.height,
            fps: truth.fps,
            frames: truth.frames,
        },
        &summary,
        MemoryJson {
            peak_heap_bytes: 0,
            budget_bytes: 0,
        },
    )
}

/// The raw detections: per type the best one or two candidates, by score.
fn raw_tracks(parts: &[FrameParts]) -> Vec<FrameTrack> {
    parts
        .iter()
        .map(|fp| {
            let mut tr: FrameTrack = [None; 10];
            for t in PartType::ALL {
                let slots = if t.is_paired() { 2 } else { 1 };
                for (slot, c) in fp.of(t).iter().take(slots).enumerate() {
                    tr[Part::of(t, slot).index()] = Some((c.proximal, c.distal));
                }
            }
            tr
        })
        .collect()
}

struct Clip {
    truth: Truth,
    segs: Vec<[Option<[f64; 4]>; 10]>,
    parts: Vec<FrameParts>,
}

fn clip(ex: Exercise, seed: u64) -> Clip {
    let opts = SynthOptions {
        exercises: vec![ex],
        reps: 2,
        seed,
        ..SynthOptions::default()
    };
    let truth = SyntheticScene::new(&opts).unwrap().truth().clone();
    let segs = true_segments(&truth);
    let noise = std::env::var("KINOGRAM_NOISE").map_or(NOISE, |v| {
        let w: Vec<f64> = v.split_whitespace().map(|x| x.parse().unwrap()).collect();
        Noise {
            sigma: w[0],
            drop: w[1],
            false_pos: w[2],
            gross: w[3],
        }
    });
    let parts = candidates(&segs, noise, seed * 7919 + ex as u64);
    Clip { truth, segs, parts }
}

fn score(c: &Clip, tracks: &[FrameTrack]) -> Evaluation {
    evaluate(&report(&c.truth, tracks), &c.truth).unwrap()
}

fn motion(c: &Clip) -> SkeletonMotion {
    SkeletonMotion {
        segs: c.segs.clone(),
        size: (c.truth.width as usize, c.truth.height as usize),
    }
}

#[test]
fn association_beats_raw_detections_and_keeps_sides() {
    let mut swaps = Vec::new();
    for seed in [2, 3] {
        for ex in Exercise::ALL {
            let c = clip(ex, seed);
            let m = motion(&c);
            let assoc = Associator::new(AssocParams::default(), c.parts.len()).run(&c.parts, &m);
            let raw = score(&c, &raw_tracks(&c.parts));
            let got = score(&c, &assoc.tracks);
            let (pr, pa) = (raw.pose.pck.unwrap(), got.pose.pck.unwrap());
            let swap = got.pose.side_swap_rate.overall.rate.unwrap();
            eprintln!(
                "seed {seed} {:12} raw PCK {pr:.3} (per-frame mapping {:.3}), associated {pa:.3} (per-frame {:.3}), side swaps {:.2} %",
                ex.name(),
                raw.pose.pck_per_frame_mapping.unwrap(),
                got.pose.pck_per_frame_mapping.unwrap(),
                100.0 * swap
            );
            assert!(pa >= pr, "{} seed {seed}: {pa} < raw {pr}", ex.name());
            swaps.push(swap);
        }
    }
    swaps.sort_by(f64::total_cmp);
    eprintln!("side-swap rates: {swaps:?}");
    // The gate: ≤ 2 % on every clip.
    assert!(
        swaps.iter().all(|&s| s <= 0.02),
        "side-swap rates {swaps:?}"
    );
}

#[test]
fn person_leaving_and_returning_restarts_tracks() {
    let c = clip(Exercise::Squat, 4);
    let n = c.parts.len();
    let gap = n / 3..n / 2;
    let mut parts = c.parts.clone();
    for fp in &mut parts[gap.clone()] {
        fp.clear();
    }
    let m = motion(&c);
    let a = Associator::new(AssocParams::default(), n).run(&parts, &m);
    for (i, tr) in a.tracks.iter().enumerate() {
        if gap.contains(&i) {
            assert!(tr.iter().all(Option::is_none), "frame {i}");
        }
    }
    // After the return every part is tracked again in at least half the
    // frames (detections are dropped in 10 %; the torso is the weakest, at
    // about 60 %, because the skeleton flow at the neck follows the arms).
    let back = &a.tracks[n / 2..];
    for p in Part::ALL {
        let found = back.iter().filter(|tr| tr[p.index()].is_some()).count();
        eprintln!(
            "{}: {found} of {} frames after the return",
            p.name(),
            back.len()
        );
        assert!(
            2 * found >= back.len(),
            "{}: {found} of {}",
            p.name(),
            back.len()
        );
    }
}

/// Calibration on seed 1 only: `KINOGRAM_ASSOC="w_pos w_acc w_flow w_score
/// w_attach miss norm_cap gap"` overrides the weights; prints mean PCK and the
/// worst side-swap rate. Run with `--ignored`.
#[test]
#[ignore]
fn calibrate_on_seed_1() {
    let mut p = AssocParams::default();
    if let Ok(v) = std::env::var("KINOGRAM_ASSOC") {
        let w: Vec<i32> = v.split_whitespace().map(|x| x.parse().unwrap()).collect();
        p = AssocParams {
            w_pos: w[0],
            w_acc: w[1],
            w_flow: w[2],
            w_score: w[3],
            w_attach: w[4],
            miss: w[5],
            norm_cap: w[6],
            gap: w[7],
            ..AssocParams::default()
        };
    }
    let (mut sum, mut raw_sum, mut worst) = (0.0, 0.0, 0.0f64);
    for ex in Exercise::ALL {
        let c = clip(ex, 1);
        let m = motion(&c);
        let a = Associator::new(p, c.parts.len()).run(&c.parts, &m);
        let e = score(&c, &a.tracks);
        sum += e.pose.pck.unwrap();
        raw_sum += score(&c, &raw_tracks(&c.parts)).pose.pck.unwrap();
        worst = worst.max(e.pose.side_swap_rate.overall.rate.unwrap());
        eprintln!(
            "  {:12} PCK {:.3} swaps arms {:.3} legs {:.3}",
            ex.name(),
            e.pose.pck.unwrap(),
            e.pose.side_swap_rate.arms.rate.unwrap(),
            e.pose.side_swap_rate.legs.rate.unwrap()
        );
    }
    eprintln!(
        "{p:?}: mean PCK {:.4} (raw {:.4}), worst swap {:.4}",
        sum / 6.0,
        raw_sum / 6.0,
        worst
    );
}

#[test]
fn end_point_trajectories_do_not_lose_pck() {
    let (mut sum_a, mut sum_d, mut sum_r) = (0.0, 0.0, 0.0);
    let dp_only = TrajParams {
        sweeps: 0,
        ..TrajParams::default()
    };
    for seed in [2, 3] {
        for ex in Exercise::ALL {
            let c = clip(ex, seed);
            let m = motion(&c);
            let assoc = Associator::new(AssocParams::default(), c.parts.len()).run(&c.parts, &m);
            let by_dp = refine_parts(&assoc.tracks, &m, dp_only);
            let refined = refine_parts(&assoc.tracks, &m, TrajParams::default());
            let (ea, ed, er) = (
                score(&c, &assoc.tracks),
                score(&c, &by_dp),
                score(&c, &refined),
            );
            let (pa, pd, pr) = (
                ea.pose.pck.unwrap(),
                ed.pose.pck.unwrap(),
                er.pose.pck.unwrap(),
            );
            eprintln!(
                "seed {seed} {:12} PCK associated {pa:.3}, DP trajectories {pd:.3}, refined {pr:.3}; side swaps {:.2} %",
                ex.name(),
                100.0 * er.pose.side_swap_rate.overall.rate.unwrap()
            );
            assert!(
                pr >= pa,
                "{} seed {seed}: refined {pr} < associated {pa}",
                ex.name()
            );
            sum_a += pa;
            sum_d += pd;
            sum_r += pr;
        }
    }
    eprintln!(
        "mean PCK associated {:.3}, DP trajectories {:.3}, refined {:.3}",
        sum_a / 12.0,
        sum_d / 12.0,
        sum_r / 12.0
    );
}
