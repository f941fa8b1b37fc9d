//! The raw per-frame detections against the association (§2.2.1) and the
//! end-point trajectories (§2.2.2) **from the same run**: one recorder pass
//! per clip (the board's detector cadence, the same frames, the same flow),
//! then PCK@0.2 of
//!
//! - `raw`: the detector's best candidate of each part type and side (a
//!   `Left` hint is index 1, `Right` index 2, as `kinogram-sim eval` maps
//!   a clip), what the association chooses from;
//! - `assoc`: the association, what `report.json`'s `parts` holds;
//! - `traj`: the association refined by its end points' trajectories
//!   (`run --tracks`).
//!
//! ```text
//! cargo run --release -p kinogram-sim --example assoc_vs_raw -- \
//!     [--real] [--synth] [--seeds 2,3] [--views front,side] [--clip NAME] \
//!     [--joints] [--frames] [--set w_hint=3200,gap=24000] [--traj steps=3,sweeps=3] \
//!     [--cache DIR] [--model lite|full]
//! ```
//!
//! Without `--real` / `--synth` both run: every shared real clip and one
//! synthetic clip per exercise, view and seed (`kinogram-sim synth
//! --exercise X --seed S --view V`, landmark detector). `--joints` adds
//! per-joint PCK; `--frames` prints, per frame, the joints that the raw
//! detections get right and the association or trajectories get wrong (and
//! the reverse), with the limbs' picks. `--set` overrides
//! [`AssocParams`] fields, `--traj` [`TrajParams`] fields, for calibration
//! on synthetic seeds. The detector's candidates are cached under
//! `--cache` (default `target/assoc-cache`) and replayed through the
//! recorder (flow and foreground are recomputed), so reruns after a change
//! to the association take seconds; delete the folder after a change to
//! the detector.

#![allow(clippy::unwrap_used, clippy::float_arithmetic, clippy::print_stdout)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use kinogram::config::{BoardConfig, LandmarkModel};
use kinogram::pipeline::associate::{AssocParams, Association, Associator};
use kinogram::pipeline::parts::{
    Candidate, DetectorInput, FrameParts, FrameTrack, Part, PartDetector, PartType, Pt, SideHint,
};
use kinogram::pipeline::segment::SegmentParams;
use kinogram::pipeline::trajectory::{end_point_seeds, noise_levels, refine_parts, TrajParams};
use kinogram::recorder::{BoxedDetector, Recorder};
use kinogram::report::{parts_json, InputInfo, MemoryJson, Report};
use kinogram_hal::{Fps, FrameBuf, FrameSource};
use kinogram_sim::error::SimError;
use kinogram_sim::eval::{evaluate, Evaluation, Mapping};
use kinogram_sim::imagedir::ImageDirSource;
use kinogram_sim::run::{sim_board, DetectorChoice};
use kinogram_sim::synth::{parse_exercises, Exercise, SynthOptions, SyntheticScene, View};
use kinogram_sim::truth::{Truth, JOINT_NAMES};

const REAL: [(&str, &str); 5] = [
    ("jumping_jacks_a", "30"),
    ("taiji_hybrik", "23.976"),
    ("bicep_curl", "30"),
    ("jhmdb_catch_goalkeeping", "30"),
    ("davis_dance-twirl", "24"),
];
fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

/// `name=value,name=value` pairs.
fn pairs(s: &str) -> Vec<(String, i64)> {
    s.split(',')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let (k, v) = p.split_once('=').expect("name=value");
            (k.trim().to_string(), v.trim().parse().expect("integer"))
        })
        .collect()
}

fn assoc_params(set: &str) -> AssocParams {
    let mut p = AssocParams::default();
    for (k, v) in pairs(set) {
        let v = i32::try_from(v).unwrap();
        match k.as_str() {
            "w_pos" => p.w_pos = v,
            "w_acc" => p.w_acc = v,
            "w_flow" => p.w_flow = v,
            "w_score" => p.w_score = v,
            "w_attach" => p.w_attach = v,
            "miss" => p.miss = v,
            "norm_cap" => p.norm_cap = v,
            "gap" => p.gap = v,
            "w_hint" => p.w_hint = v,
            "w_side" => p.w_side = v,
            "w_present" => p.w_present = v,
            other => panic!("unknown AssocParams field {other}"),
        }
    }
    p
}

fn traj_params(set: &str) -> TrajParams {
    let mut p = TrajParams::default();
    for (k, v) in pairs(set) {
        match k.as_str() {
            "steps" => p.steps = usize::try_from(v).unwrap(),
            "sweeps" => p.sweeps = usize::try_from(v).unwrap(),
            "lambda1" => p.energy.lambda1 = v,
            "lambda2" => p.energy.lambda2 = v,
            "lambda3" => p.energy.lambda3 = v,
            "lambda4" => p.energy.lambda4 = v,
            "adaptive" => p.adaptive = v != 0,
            other => panic!("unknown TrajParams field {other}"),
        }
    }
    p
}

// ------------------------------------------------------------ candidate cache

fn side_code(s: SideHint) -> i32 {
    match s {
        SideHint::Unknown => 0,
        SideHint::Left => 1,
        SideHint::Right => 2,
    }
}

fn save_parts(path: &Path, parts: &[FrameParts]) {
    let mut text = String::new();
    for fp in parts {
        let mut line = Vec::new();
        for t in PartType::ALL {
            let c: Vec<String> = fp
                .of(t)
                .iter()
                .map(|c| {
                    format!(
                        "{} {} {} {} {} {}",
                        c.proximal.x,
                        c.proximal.y,
                        c.distal.x,
                        c.distal.y,
                        c.score,
                        side_code(c.side)
                    )
                })
                .collect();
            line.push(c.join(" "));
        }
        text.push_str(&line.join("|"));
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

fn load_parts(path: &Path) -> Option<Vec<FrameParts>> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut out = Vec::new();
    for line in text.lines() {
        let mut fp = FrameParts::default();
        for (t, field) in PartType::ALL.iter().zip(line.split('|')) {
            let v: Vec<i32> = field
                .split_whitespace()
                .map(|x| x.parse().unwrap())
                .collect();
            for c in v.chunks_exact(6) {
                fp.list_mut(*t).insert(Candidate {
                    proximal: Pt::new(c[0], c[1]),
                    distal: Pt::new(c[2], c[3]),
                    score: u16::try_from(c[4]).unwrap(),
                    side: match c[5] {
                        1 => SideHint::Left,
                        2 => SideHint::Right,
                        _ => SideHint::Unknown,
                    },
                });
            }
        }
        out.push(fp);
    }
    Some(out)
}

/// Gives back a recorded detector's answers, frame by frame.
struct Replay(Vec<FrameParts>);

impl PartDetector for Replay {
    fn detect(&mut self, input: &DetectorInput<'_>, out: &mut FrameParts) {
        *out = self.0.get(input.index).copied().unwrap_or_default();
    }
    fn heap_bytes(&self) -> usize {
        0
    }
    fn name(&self) -> &'static str {
        "landmark"
    }
}

/// One recorder pass over `src`: the landmark detector, or its cached
/// answers.
fn record<S: FrameSource<Error = SimError> + ?Sized>(
    src: &mut S,
    board: &BoardConfig,
    cache: &Path,
) -> Recorder {
    let fmt = src.format();
    let cached = load_parts(cache);
    let det: BoxedDetector = match &cached {
        Some(p) => Box::new(Replay(p.clone())),
        None => DetectorChoice::Landmark.build(board, fmt).unwrap(),
    };
    let mut rec = Recorder::with_stages(board, fmt, &SegmentParams::default(), Some(det)).unwrap();
    let mut frame = FrameBuf::new(fmt);
    while let Some(info) = src.read_frame(&mut frame).unwrap() {
        if rec.push(&frame, info).is_err() {
            break;
        }
    }
    if cached.is_none() {
        save_parts(cache, rec.store().parts());
    }
    rec
}

// ---------------------------------------------------------------- scoring

/// The best candidate of each type and side: `Left` (and `Unknown`) to
/// index 1, `Right` to index 2, first come first served.
fn raw_tracks(parts: &[FrameParts]) -> Vec<FrameTrack> {
    parts
        .iter()
        .map(|fp| {
            let mut tr: FrameTrack = [None; 10];
            for t in PartType::ALL {
                for c in fp.of(t) {
                    let slot = usize::from(t.is_paired() && c.side == SideHint::Right);
                    let k = Part::of(t, slot).index();
                    if tr[k].is_none() {
                        tr[k] = Some((c.proximal, c.distal));
                    }
                }
            }
            tr
        })
        .collect()
}

fn report_of(tracks: &[FrameTrack], scale: usize, truth: &Truth) -> Report {
    let mut r = Report::new(
        InputInfo {
            width: truth.width,
            height: truth.height,
            fps: truth.fps,
            frames: tracks.len(),
        },
        &kinogram::summarize::Summary::default(),
        MemoryJson {
            peak_heap_bytes: 0,
            budget_bytes: 0,
        },
    );
    r.parts = Some(parts_json(tracks, scale));
    r
}

/// Joint positions per frame from `tracks` (input pixels), index 1/2 mapped
/// to left/right by `maps` (arms, legs), in [`JOINT_NAMES`] order.
fn joints(tr: &FrameTrack, scale: usize, maps: [Mapping; 2]) -> [Option<[f64; 2]>; 15] {
    let s = scale as f64 / 16.0;
    let p = |q: Pt| [f64::from(q.x) * s, f64::from(q.y) * s];
    let seg = |part: Part| tr[part.index()].map(|(a, b)| (p(a), p(b)));
    let mut out = [None; 15];
    out[0] = seg(Part::Head).map(|s| s.1);
    out[1] = seg(Part::Torso).map(|s| s.0);
    out[2] = seg(Part::Torso).map(|s| s.1);
    let chains = [
        (PartType::UpperArm, PartType::LowerArm),
        (PartType::UpperLeg, PartType::LowerLeg),
    ];
    for (c, (up, lo)) in chains.into_iter().enumerate() {
        for side in 0..2 {
            let slot = match maps[c] {
                Mapping::OneLeft => side,
                Mapping::OneRight => 1 - side,
            };
            let u = seg(Part::of(up, slot));
            let l = seg(Part::of(lo, slot));
            let mid = match (u, l) {
                (Some(u), Some(l)) => Some([(u.1[0] + l.0[0]) / 2.0, (u.1[1] + l.0[1]) / 2.0]),
                (u, l) => u.map(|u| u.1).or(l.map(|l| l.0)),
            };
            let base = 3 + 6 * c + 3 * side;
            out[base] = u.map(|u| u.0);
            out[base + 1] = mid;
            out[base + 2] = l.map(|l| l.1);
        }
    }
    out
}

/// Per frame and joint: `Some(error / PCK radius)` where the truth counts,
/// `Some(inf)` for a missing prediction.
fn frame_errors(
    tracks: &[FrameTrack],
    scale: usize,
    truth: &Truth,
    e: &Evaluation,
) -> Vec<[Option<f64>; 15]> {
    let maps = [e.pose.mapping.arms, e.pose.mapping.legs];
    let tj: Vec<_> = JOINT_NAMES.iter().map(|j| truth.joint(j)).collect();
    let at = |j: usize, f: usize| tj[j].and_then(|t| t.get(f).copied().flatten());
    tracks
        .iter()
        .enumerate()
        .map(|(f, tr)| {
            let mut out = [None; 15];
            let (Some(n), Some(pv)) = (at(1, f), at(2, f)) else {
                return out;
            };
            let radius = 0.2 * (n[0] - pv[0]).hypot(n[1] - pv[1]);
            let pred = joints(tr, scale, maps);
            for j in 0..15 {
                if let Some(t) = at(j, f) {
                    out[j] = Some(
                        pred[j]
                            .map_or(f64::INFINITY, |p| (p[0] - t[0]).hypot(p[1] - t[1]) / radius),
                    );
                }
            }
            out
        })
        .collect()
}

/// What each limb took in frame `m`: `L`/`R` the hinted candidate, `?`
/// an unhinted one, `-` missing.
fn picks_text(a: &Association, parts: &[FrameParts], m: usize) -> String {
    let mut s = String::new();
    for t in [
        PartType::UpperArm,
        PartType::LowerArm,
        PartType::UpperLeg,
        PartType::LowerLeg,
    ] {
        for slot in 0..2 {
            let c = a.picks[m][t.index()][slot].map(|i| parts[m].of(t)[usize::from(i)]);
            s.push(match c.map(|c| c.side) {
                None => '-',
                Some(SideHint::Left) => 'L',
                Some(SideHint::Right) => 'R',
                Some(SideHint::Unknown) => '?',
            });
        }
        s.push(' ');
    }
    s
}

/// The flow of frame `m` at each candidate's ends, px.
fn store_flow<M: kinogram::pipeline::clip::ClipMotion + ?Sized>(
    motion: &M,
    m: usize,
    cands: &[Candidate],
) -> String {
    cands
        .iter()
        .map(|c| {
            let f = [c.proximal, c.distal].map(|p| motion.flow(m, p));
            format!(
                "({:.1},{:.1})/({:.1},{:.1})",
                f64::from(f[0].x) / 16.0,
                f64::from(f[0].y) / 16.0,
                f64::from(f[1].x) / 16.0,
                f64::from(f[1].y) / 16.0
            )
        })
        .collect::<Vec<_>>()
        .join(" ")
}

struct Row {
    name: String,
    raw: Evaluation,
    assoc: Evaluation,
    traj: Evaluation,
}

fn pck(e: &Evaluation) -> f64 {
    e.pose.pck.unwrap_or(0.0)
}

fn swap(e: &Evaluation) -> String {
    let r = &e.pose.side_swap_rate;
    let f = |s: &kinogram_sim::eval::SwapRate| {
        s.rate.map_or("-".into(), |v| format!("{:.1}", 100.0 * v))
    };
    format!("{}/{}", f(&r.arms), f(&r.legs))
}

struct Opts {
    joints: bool,
    frames: bool,
    dump: Option<(usize, usize)>,
    assoc: AssocParams,
    traj: TrajParams,
}

fn score_clip(name: &str, rec: &Recorder, truth: &Truth, o: &Opts) -> Row {
    let store = rec.store();
    let parts = store.parts();
    let scale = rec.scale();
    let raw = raw_tracks(parts);
    let a = Associator::new(o.assoc, parts.len()).run(parts, store);
    let refined = refine_parts(&a.tracks, store, o.traj);
    let noise = noise_levels(&end_point_seeds(), &a.tracks, store);
    println!(
        "    noise: detection σ_d {:.2} px, flow σ_f {:.2} px (rms of both axes); prediction cost {:.1} px, λ3 {:.2}",
        (noise.detection as f64).sqrt() / 16.0,
        (noise.flow as f64).sqrt() / 16.0,
        noise.prediction_cost() as f64 / 16.0,
        noise.prior_weight(o.traj.energy.lambda3) as f64 / 256.0
    );
    let ev = |t: &[FrameTrack]| evaluate(&report_of(t, scale, truth), truth).unwrap();
    let row = Row {
        name: name.to_string(),
        raw: ev(&raw),
        assoc: ev(&a.tracks),
        traj: ev(&refined),
    };
    if o.joints {
        for (label, e) in [
            ("raw", &row.raw),
            ("assoc", &row.assoc),
            ("traj", &row.traj),
        ] {
            println!("    {label:5} {}", e.pose.per_joint_text());
        }
    }
    if let Some((from, to)) = o.dump {
        #[allow(clippy::needless_range_loop)] // m indexes parts, picks and the flow
        for m in from..=to.min(parts.len().saturating_sub(1)) {
            for t in PartType::ALL {
                let c: Vec<String> = parts[m]
                    .of(t)
                    .iter()
                    .enumerate()
                    .map(|(i, c)| {
                        let slot = a.picks[m][t.index()]
                            .iter()
                            .position(|&p| p == u8::try_from(i).ok());
                        format!(
                            "{:?}{} s{:.2} ({:.1},{:.1})-({:.1},{:.1})",
                            c.side,
                            slot.map_or("->-".into(), |s| format!("->{}", s + 1)),
                            f64::from(c.score) / 32768.0,
                            f64::from(c.proximal.x) / 16.0,
                            f64::from(c.proximal.y) / 16.0,
                            f64::from(c.distal.x) / 16.0,
                            f64::from(c.distal.y) / 16.0
                        )
                    })
                    .collect();
                let f = store_flow(store, m, parts[m].of(t));
                println!("    {m:4} {t:?}: {}  flow {f}", c.join("  "));
            }
        }
    }
    if o.frames {
        let er = frame_errors(&raw, scale, truth, &row.raw);
        let ea = frame_errors(&a.tracks, scale, truth, &row.assoc);
        let et = frame_errors(&refined, scale, truth, &row.traj);
        println!("    frame  picks(ua la ul ll: slot1 slot2)  joints: name raw/assoc/traj (error / PCK radius)");
        for m in 0..parts.len() {
            let mut diffs = Vec::new();
            for j in 0..15 {
                let (Some(r), Some(x), Some(t)) = (er[m][j], ea[m][j], et[m][j]) else {
                    continue;
                };
                let ok = |v: f64| v <= 1.0;
                if ok(r) != ok(x) || ok(r) != ok(t) {
                    let f = |v: f64| {
                        if v.is_finite() {
                            format!("{v:.1}")
                        } else {
                            "miss".into()
                        }
                    };
                    diffs.push(format!("{} {}/{}/{}", JOINT_NAMES[j], f(r), f(x), f(t)));
                }
            }
            if !diffs.is_empty() {
                println!(
                    "    {m:5}  {}  {}",
                    picks_text(&a, parts, m),
                    diffs.join(", ")
                );
            }
        }
    }
    row
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let has = |f: &str| args.iter().any(|a| a == f);
    let (mut real, mut synth) = (has("--real"), has("--synth"));
    if !real && !synth {
        (real, synth) = (true, true);
    }
    let only = arg(&args, "--clip");
    let seeds: Vec<u64> = arg(&args, "--seeds")
        .unwrap_or_else(|| "2".into())
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    let views: Vec<View> = arg(&args, "--views")
        .unwrap_or_else(|| "front,side".into())
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    let mut board = sim_board();
    if let Some(m) = arg(&args, "--model") {
        board.landmark.model = LandmarkModel::parse(&m).expect("--model lite|full");
    }
    let cache = PathBuf::from(arg(&args, "--cache").unwrap_or_else(|| "target/assoc-cache".into()));
    std::fs::create_dir_all(&cache).unwrap();
    let o = Opts {
        joints: has("--joints"),
        frames: has("--frames"),
        dump: arg(&args, "--dump").map(|d| {
            let (a, b) = d.split_once('-').expect("FROM-TO");
            (a.parse().unwrap(), b.parse().unwrap())
        }),
        assoc: assoc_params(&arg(&args, "--set").unwrap_or_default()),
        traj: traj_params(&arg(&args, "--traj").unwrap_or_default()),
    };
    let mut rows = Vec::new();
    let keep = |n: &str| only.as_deref().is_none_or(|o| n.contains(o));
    if real {
        for (name, fps) in REAL {
            let dir = kinogram_sim::shared_dir().join("data/real").join(name);
            if !keep(name) || !dir.join("frames").is_dir() {
                continue;
            }
            let fps = kinogram_sim::run::parse_fps(fps).unwrap();
            let mut src = ImageDirSource::open(&dir.join("frames"), fps).unwrap();
            let rec = record(&mut src, &board, &cache.join(format!("{name}.txt")));
            let truth = Truth::load(&dir.join("truth.json")).unwrap();
            println!("{name}");
            rows.push(score_clip(name, &rec, &truth, &o));
        }
    }
    if synth {
        for ex in Exercise::ALL.map(Exercise::name) {
            for &view in &views {
                for &seed in &seeds {
                    let name = format!("{ex}-{view:?}-s{seed}").to_lowercase();
                    if !keep(&name) {
                        continue;
                    }
                    let opts = SynthOptions {
                        exercises: parse_exercises(ex).unwrap(),
                        seed,
                        view,
                        fps: Fps::new(25, 1).unwrap(),
                        ..SynthOptions::default()
                    };
                    let mut scene = SyntheticScene::new(&opts).unwrap();
                    let truth = scene.truth().clone();
                    let rec = record(&mut scene, &board, &cache.join(format!("{name}.txt")));
                    println!("{name}");
                    rows.push(score_clip(&name, &rec, &truth, &o));
                }
            }
        }
    }
    println!();
    println!(
        "{:28} {:>6} {:>6} {:>6}   swap% arms/legs: {:>11} {:>11} {:>11}",
        "clip", "raw", "assoc", "traj", "raw", "assoc", "traj"
    );
    let mut worse: BTreeMap<&str, usize> = BTreeMap::new();
    for r in &rows {
        let flag = |x: f64| if x + 1e-9 < pck(&r.raw) { "<" } else { " " };
        if pck(&r.assoc) + 1e-9 < pck(&r.raw) {
            *worse.entry("assoc").or_default() += 1;
        }
        if pck(&r.traj) + 1e-9 < pck(&r.raw) {
            *worse.entry("traj").or_default() += 1;
        }
        println!(
            "{:28} {:6.3} {:6.3}{} {:6.3}{}                   {:>11} {:>11} {:>11}",
            r.name,
            pck(&r.raw),
            pck(&r.assoc),
            flag(pck(&r.assoc)),
            pck(&r.traj),
            flag(pck(&r.traj)),
            swap(&r.raw),
            swap(&r.assoc),
            swap(&r.traj)
        );
    }
    let n = rows.len().max(1) as f64;
    let mean = |f: &dyn Fn(&Row) -> f64| rows.iter().map(f).sum::<f64>() / n;
    println!(
        "{:28} {:6.3} {:6.3}  {:6.3}",
        "mean",
        mean(&|r| pck(&r.raw)),
        mean(&|r| pck(&r.assoc)),
        mean(&|r| pck(&r.traj))
    );
    let worst_swap = rows
        .iter()
        .filter(|r| !REAL.iter().any(|(n, _)| *n == r.name))
        .filter_map(|r| r.assoc.pose.side_swap_rate.overall.rate)
        .fold(0.0f64, f64::max);
    println!(
        "clips below raw: assoc {}, traj {} (of {}); worst synthetic side-swap rate (assoc, overall) {:.2} %",
        worse.get("assoc").unwrap_or(&0),
        worse.get("traj").unwrap_or(&0),
        rows.len(),
        100.0 * worst_swap
    );
}
