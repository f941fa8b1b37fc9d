//! Repetition counts, per-repetition angle errors and side names through
//! the whole pipeline (landmark detector → association → physio), on
//! synthetic clips and on the shared real clips.
//!
//! ```text
//! cargo run --release -p kinogram-sim --example physio_numbers -- \
//!     [--exercises arm-raise,squat] [--reps 2,3,5,10] [--seeds 2] \
//!     [--noise 4 --shake 2] [--view front|side] [--real] [--cache DIR] \
//!     [--reps-detail] [--joints] [--model lite|full]
//! ```
//!
//! Each clip's pipeline tracks are cached under `--cache` (default
//! `target/physio-cache`), so re-scoring after a change to the counting
//! does not rerun the detector; delete the folder after a change to the
//! detector or the association.

#![allow(clippy::unwrap_used, clippy::float_arithmetic)]

use std::path::{Path, PathBuf};

use kinogram::config::{BoardConfig, LandmarkModel};
use kinogram::pipeline::parts::Pt;
use kinogram::pipeline::physio::PhysioParams;
use kinogram_sim::imagedir::ImageDirSource;
use kinogram_sim::physio_eval::{pipeline_tracks, score, ClipTracks, RepError};
use kinogram_sim::run::{sim_board, DetectorChoice};
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene, View};
use kinogram_sim::truth::Truth;

const EXERCISES: &str = "arm-raise,bicep-curl,squat,jumping-jack,knee-raise,side-bend";

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

/// `2,3,5` or `2-10`.
fn list(s: &str) -> Vec<u64> {
    s.split(',')
        .flat_map(|v| match v.split_once('-') {
            Some((a, b)) => {
                let (a, b): (u64, u64) = (a.trim().parse().unwrap(), b.trim().parse().unwrap());
                (a..=b).collect::<Vec<_>>()
            }
            None => v.trim().parse().ok().into_iter().collect(),
        })
        .collect()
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
    let mut board = sim_board();
    if let Some(m) = arg(&args, "--model") {
        board.landmark.model = LandmarkModel::parse(&m).expect("--model lite|full");
    }
    let p = PhysioParams::default();
    let front = view == View::Front;

    if args.iter().any(|a| a == "--real") {
        real(
            &cache,
            &board,
            &p,
            args.iter().any(|a| a == "--reps-detail"),
        );
        return;
    }
    println!("tracks: the pipeline's parts (associated §2.2.1, end points refined §2.2.2)");
    println!(
        "counted = the angle the movement counts on; moving = every angle whose true range in the rep is ≥ 10°;"
    );
    println!("errors: worst |pipeline − truth| over the clip's repetitions, degrees (min / max of each rep)");
    println!(
        "exercise      reps seed  pipeline            truth               sides    counted min/max  moving min/max   all  unmeasured"
    );
    let mut per_ex: Vec<Summary> = Vec::new();
    for ex in exercises.split(',') {
        let mut sum = Summary {
            name: ex.to_string(),
            ..Summary::default()
        };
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
                let ok = s.counts.len() == 1 && s.counts[0].1 == r as usize;
                let w =
                    |keep: &dyn Fn(&RepError) -> bool| (s.worst(keep, false), s.worst(keep, true));
                let counted = w(&|e: &RepError| e.counted);
                let moving = w(&|e: &RepError| e.moving);
                let all = w(&|_: &RepError| true);
                sum.add(ok, s.sides_right, counted, moving, s.unmeasured);
                println!(
                    "{ex:13} {r:4} {seed:4}  {:19} {:19} {:7} {:>16} {:>16} {:>11} {:3}{}{}",
                    fmt_counts(&s.counts),
                    fmt_counts(&s.truth_counts),
                    s.sides.kind(),
                    pair(counted),
                    pair(moving),
                    pair(all),
                    s.unmeasured,
                    if ok { "" } else { "  <- count" },
                    if s.sides_right {
                        ""
                    } else {
                        "  <- WRONG SIDES"
                    }
                );
                if args.iter().any(|a| a == "--reps-detail") {
                    print_detail(&s);
                }
                if args.iter().any(|a| a == "--joints") {
                    joint_errors(&clip, scene.truth());
                }
                if let Some(j) = arg(&args, "--trace") {
                    trace(&clip, scene.truth(), &j);
                }
            }
        }
        per_ex.push(sum);
    }
    println!();
    println!("exercise      exact  wrong-sides  counted min/max (worst)  moving min/max (worst)  unmeasured");
    for e in &per_ex {
        println!(
            "{:13} {:>2}/{:<2}  {:11}  {:>23}  {:>22}  {:10}",
            e.name,
            e.exact,
            e.clips,
            e.wrong_sides,
            pair(e.counted),
            pair(e.moving),
            e.unmeasured
        );
    }
    let exact: usize = per_ex.iter().map(|e| e.exact).sum();
    let clips: usize = per_ex.iter().map(|e| e.clips).sum();
    let wrong: usize = per_ex.iter().map(|e| e.wrong_sides).sum();
    println!("exact counts {exact}/{clips}; wrong side names {wrong}");
}

/// Per exercise: exact counts, wrong side names, worst errors.
#[derive(Default)]
struct Summary {
    name: String,
    clips: usize,
    exact: usize,
    wrong_sides: usize,
    counted: (Option<f64>, Option<f64>),
    moving: (Option<f64>, Option<f64>),
    unmeasured: usize,
}

impl Summary {
    fn add(
        &mut self,
        ok: bool,
        sides_right: bool,
        counted: (Option<f64>, Option<f64>),
        moving: (Option<f64>, Option<f64>),
        unmeasured: usize,
    ) {
        let m = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        };
        self.clips += 1;
        self.exact += usize::from(ok);
        self.wrong_sides += usize::from(!sides_right);
        self.counted = (m(self.counted.0, counted.0), m(self.counted.1, counted.1));
        self.moving = (m(self.moving.0, moving.0), m(self.moving.1, moving.1));
        self.unmeasured += unmeasured;
    }
}

/// Every moving angle and the counted one of every repetition.
fn print_detail(s: &kinogram_sim::physio_eval::Score) {
    for e in s.reps.iter().filter(|e| e.moving || e.counted) {
        println!(
            "      {:9} slot {} true {:6.1}..{:6.1}  err min {:+6.1} max {:+6.1}{}{}",
            e.joint.name(),
            e.slot,
            e.truth.0,
            e.truth.1,
            e.min_err,
            e.max_err,
            if e.counted { "  (counted)" } else { "" },
            if e.moving { "" } else { "  (not moving)" }
        );
    }
}

fn pair(v: (Option<f64>, Option<f64>)) -> String {
    let f = |x: Option<f64>| x.map_or("-".into(), |v| format!("{v:.1}"));
    format!("{} / {}", f(v.0), f(v.1))
}

/// Per joint, the median distance (working px) of the raw detection (the
/// candidate of the part's type nearest the truth, sides ignored) and of
/// the associated track from the truth joint, in frames where the true
/// upper arm is down (shoulder angle < 45°), level (45–135°) or overhead
/// (≥ 135°); then the median error of the shoulder and elbow angles there.
fn joint_errors(clip: &ClipTracks, truth: &Truth) {
    use kinogram::pipeline::parts::{Part, PartType};
    use kinogram::pipeline::physio::joint_angles;
    let truth_tracks = kinogram_sim::cards::tracks_from_truth(truth, clip.scale);
    let tracks = clip.frame_tracks();
    // [source][joint][bin] distances; [source][angle][bin] errors.
    let mut dist = vec![vec![vec![Vec::new(); 3]; 6]; 2];
    let mut aerr = vec![vec![vec![Vec::new(); 3]; 2]; 2];
    let px = |a: Pt, b: Pt| (a.dist2(b) as f64).sqrt() / 16.0;
    let names = ["shoulder", "elbow", "wrist", "hip", "knee", "ankle"];
    let limbs = [
        (Part::UpperArm1, Part::LowerArm1, 0usize),
        (Part::UpperArm2, Part::LowerArm2, 1),
    ];
    for (f, t) in truth_tracks.iter().enumerate() {
        let ta = joint_angles(t);
        for &(ua, la, k) in &limbs {
            let Some(sh) = ta[0][k] else { continue };
            let bin = if sh < 450 {
                0
            } else if sh < 1350 {
                1
            } else {
                2
            };
            let raw_near = |ty: PartType, want: (Pt, Pt)| -> Option<(Pt, Pt)> {
                clip.raw
                    .get(f)?
                    .get(ty.index())?
                    .iter()
                    .map(|c| (Pt::new(c[0], c[1]), Pt::new(c[2], c[3])))
                    .min_by_key(|&(a, b)| a.dist2(want.0) + b.dist2(want.1))
            };
            let legs = if k == 0 {
                (Part::UpperLeg1, Part::LowerLeg1)
            } else {
                (Part::UpperLeg2, Part::LowerLeg2)
            };
            let assoc_side = |part: Part| -> Option<(Pt, Pt)> {
                // The associated index nearer the truth side.
                let other = Part::ALL[part.index() ^ 1];
                let cands = [tracks.get(f)?[part.index()], tracks.get(f)?[other.index()]];
                let want = t[part.index()]?;
                cands
                    .iter()
                    .flatten()
                    .copied()
                    .min_by_key(|&(a, b)| a.dist2(want.0) + b.dist2(want.1))
            };
            for src in 0..2usize {
                let get = |part: Part| {
                    if src == 0 {
                        raw_near(part.part_type(), t[part.index()]?)
                    } else {
                        assoc_side(part)
                    }
                };
                let joints = [
                    (ua, false, 0usize),
                    (ua, true, 1),
                    (la, true, 2),
                    (legs.0, false, 3),
                    (legs.0, true, 4),
                    (legs.1, true, 5),
                ];
                for (part, distal, ji) in joints {
                    if let (Some(s), Some(want)) = (get(part), t[part.index()]) {
                        let (a, b) = if distal { (s.1, want.1) } else { (s.0, want.0) };
                        dist[src][ji][bin].push(px(a, b));
                    }
                }
                let mut f2: kinogram::pipeline::parts::FrameTrack = [None; 10];
                f2[Part::Torso.index()] = tracks.get(f).and_then(|x| x[Part::Torso.index()]);
                f2[ua.index()] = get(ua);
                f2[la.index()] = get(la);
                let pa = joint_angles(&f2);
                let slot = usize::from(ua == Part::UpperArm2);
                for (ai, j) in [(0usize, 0usize), (1, 1)] {
                    if let (Some(a), Some(b)) = (pa[j][slot], ta[j][k]) {
                        aerr[src][ai][bin].push(f64::from(a - b) / 10.0);
                    }
                }
            }
        }
    }
    let med = |v: &Vec<f64>| {
        if v.is_empty() {
            return "    -".to_string();
        }
        let mut v = v.clone();
        v.sort_by(f64::total_cmp);
        format!("{:5.1}", v[v.len() / 2])
    };
    println!(
        "      joint error, median px (raw detection | associated), arm down / level / overhead:"
    );
    for (ji, n) in names.iter().enumerate() {
        println!(
            "        {n:9} {} {} {} | {} {} {}",
            med(&dist[0][ji][0]),
            med(&dist[0][ji][1]),
            med(&dist[0][ji][2]),
            med(&dist[1][ji][0]),
            med(&dist[1][ji][1]),
            med(&dist[1][ji][2])
        );
    }
    for (ai, n) in ["shoulder°", "elbow°"].iter().enumerate() {
        println!(
            "        {n:9} {} {} {} | {} {} {}   (signed angle error, median)",
            med(&aerr[0][ai][0]),
            med(&aerr[0][ai][1]),
            med(&aerr[0][ai][2]),
            med(&aerr[1][ai][0]),
            med(&aerr[1][ai][1]),
            med(&aerr[1][ai][2])
        );
    }
    let n: Vec<usize> = (0..3).map(|b| dist[1][0][b].len()).collect();
    println!("        (limb-frames per bin: {n:?})");
}

/// Per frame, joint `name`'s signal (both slots, pipeline's then the
/// truth's, the truth side mapped to the pipeline's index), with each
/// frame's distal part length in working px: where a pipeline angle
/// departs from the truth's, and whether the part was seen end-on.
fn trace(clip: &ClipTracks, truth: &Truth, name: &str) {
    use kinogram::pipeline::parts::Part;
    use kinogram::pipeline::physio::{clip_angles, orient_pairs, Joint};
    let Some(j) = Joint::ALL
        .iter()
        .position(|x| x.name() == name || short(x.name()) == name)
    else {
        println!("      no joint {name}");
        return;
    };
    let tracks = orient_pairs(&clip.frame_tracks());
    let truth_tracks = kinogram_sim::cards::tracks_from_truth(truth, clip.scale);
    let (pa, ta) = (clip_angles(&tracks), clip_angles(&truth_tracks));
    let limb = match j {
        0 | 6 => [Part::UpperArm1, Part::UpperArm2],
        1 | 7 => [Part::LowerArm1, Part::LowerArm2],
        2 | 8 => [Part::UpperLeg1, Part::UpperLeg2],
        _ => [Part::LowerLeg1, Part::LowerLeg2],
    };
    let len = |f: &kinogram::pipeline::parts::FrameTrack, k: usize| {
        f[limb[k].index()].map_or(-1.0, |(a, b)| (a.dist2(b) as f64).sqrt() / 16.0)
    };
    let v = |x: Option<i32>| {
        x.map_or("     -".to_string(), |v| {
            format!("{:6.1}", f64::from(v) / 10.0)
        })
    };
    let starts: Vec<usize> = clip.segments.iter().map(|s| s.0).collect();
    println!("      frame  pipe1  len  pipe2  len | true1  len  true2  len");
    for (t, (p, q)) in pa.iter().zip(&ta).enumerate() {
        let (f, g) = (&tracks[t], &truth_tracks[t]);
        println!(
            "      {t:4}{} {} {:4.1} {} {:4.1} | {} {:4.1} {} {:4.1}",
            if starts.contains(&t) { "|" } else { " " },
            v(p[j][0]),
            len(f, 0),
            v(p[j][1]),
            len(f, 1),
            v(q[j][0]),
            len(g, 0),
            v(q[j][1]),
            len(g, 1)
        );
    }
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

fn real(cache: &Path, board: &BoardConfig, p: &PhysioParams, detail: bool) {
    let data = kinogram_sim::shared_dir().join("data/real");
    println!(
        "clip                     pipeline            truth               sides  all min/max err°"
    );
    for name in kinogram_sim::REAL_CLIPS {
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
            pipeline_tracks(&mut src, board, DetectorChoice::Landmark).unwrap()
        });
        let s = score(&clip, &truth, true, p);
        let w = |keep: &dyn Fn(&RepError) -> bool| (s.worst(keep, false), s.worst(keep, true));
        println!(
            "{name:24} {:19} {:19} {:7} {:>16} {:>16} {:>11}",
            fmt_counts(&s.counts),
            fmt_counts(&s.truth_counts),
            s.sides.kind(),
            pair(w(&|e: &RepError| e.counted)),
            pair(w(&|e: &RepError| e.moving)),
            pair(w(&|_: &RepError| true)),
        );
        if detail {
            print_detail(&s);
        }
    }
}
