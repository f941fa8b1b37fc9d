//! Draws the classical detector's candidates (or, with
//! `RC_DETECTOR=landmark|full`, the landmark network's, lite or full) over
//! the frames of a clip, as PNGs, for looking at failures frame by frame.
//!
//! ```text
//! cargo run --release -p kinogram-sim --example render_candidates -- \
//!     synth:EXERCISE:front|side:SEED | FRAMES_DIR | CLIP.y4m  OUT_DIR  [EVERY=10]
//! ```
//!
//! The foreground outline is grey; per part type the best candidate is
//! drawn bright and the others dim (head white, torso yellow, upper arms
//! red, lower arms magenta, upper legs green, lower legs cyan); truth
//! joints (from `truth.json` beside a frames folder, or the synthetic
//! truth) are blue dots.
//!
//! `RC_HINTS=1` prints per frame, for the arms and the legs, whether the
//! lower limb the network calls left ends nearer the truth's left wrist /
//! ankle (`ok`) or the right one (`x`; `.` where the two are within 8 px,
//! with their distance in brackets). `RC_RESET=1` resets the network
//! before every frame (no tracking crop: the foreground box's crop every
//! frame). `RC_REPS=N` sets a synthetic clip's repetitions (default 2).

use std::path::{Path, PathBuf};

use image::{Rgb, RgbImage};
use kinogram::config::LandmarkModel;
use kinogram::pipeline::background::{Foreground, ForegroundFrame, ForegroundParams};
use kinogram::pipeline::classical::{ClassicalDetector, ClassicalParams};
use kinogram::pipeline::image::Downscaler;
use kinogram::pipeline::parts::{DetectorInput, FrameParts, PartDetector, PartType, COORD_ONE};
use kinogram_hal::{Fps, FrameBuf, FrameSource};
use kinogram_sim::imagedir::ImageDirSource;
use kinogram_sim::run::{sim_board, DetectorChoice};
use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};
use kinogram_sim::truth::Truth;
use kinogram_sim::y4m::Y4mSource;

fn colour(t: PartType) -> [u8; 3] {
    match t {
        PartType::Head => [255, 255, 255],
        PartType::Torso => [255, 230, 0],
        PartType::UpperArm => [255, 40, 40],
        PartType::LowerArm => [255, 0, 255],
        PartType::UpperLeg => [0, 230, 0],
        PartType::LowerLeg => [0, 230, 230],
    }
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && x < i64::from(img.width()) && y < i64::from(img.height()) {
        img.put_pixel(x as u32, y as u32, Rgb(c));
    }
}

fn line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), c: [u8; 3]) {
    let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
    for i in 0..=n {
        let t = i as f64 / n as f64;
        let x = a.0 + (b.0 - a.0) * t;
        let y = a.1 + (b.1 - a.1) * t;
        put(img, x.round() as i64, y.round() as i64, c);
    }
}

fn draw(
    buf: &FrameBuf,
    fg: &ForegroundFrame,
    parts: &FrameParts,
    truth: Option<(&Truth, usize)>,
    path: &Path,
) {
    let (w, h) = (buf.width(), buf.height());
    let mut img = RgbImage::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let c = if buf.has_rgb() {
                [buf.rgb[3 * i], buf.rgb[3 * i + 1], buf.rgb[3 * i + 2]]
            } else {
                [buf.luma[i]; 3]
            };
            let mut c = c.map(|v| v / 2);
            let (xu, yu) = (x as usize, y as usize);
            if fg.mask.len() == (w * h) as usize && fg.mask[i] != 0 {
                let edge = xu == 0
                    || yu == 0
                    || xu + 1 >= w as usize
                    || yu + 1 >= h as usize
                    || fg.mask[i - 1] == 0
                    || fg.mask[i + 1] == 0
                    || fg.mask[i - w as usize] == 0
                    || fg.mask[i + w as usize] == 0;
                if edge {
                    c = [160, 160, 160];
                }
            }
            img.put_pixel(x, y, Rgb(c));
        }
    }
    let s = f64::from(COORD_ONE);
    for t in PartType::ALL.iter().rev() {
        for (k, cand) in parts.of(*t).iter().enumerate().rev() {
            let base = colour(*t);
            let c = if k < 2 { base } else { base.map(|v| v / 2) };
            let a = (
                f64::from(cand.proximal.x) / s,
                f64::from(cand.proximal.y) / s,
            );
            let b = (f64::from(cand.distal.x) / s, f64::from(cand.distal.y) / s);
            line(&mut img, a, b, c);
            put(
                &mut img,
                b.0.round() as i64,
                b.1.round() as i64,
                [255, 128, 0],
            );
        }
    }
    if let Some((t, f)) = truth {
        for track in t.joints.values() {
            if let Some(Some(p)) = track.get(f) {
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (-1, 0), (0, -1)] {
                    put(
                        &mut img,
                        p[0].round() as i64 + dx,
                        p[1].round() as i64 + dy,
                        [40, 120, 255],
                    );
                }
            }
        }
    }
    img.save(path).expect("write png");
}

fn run<S: FrameSource>(mut src: S, truth: Option<&Truth>, out: &Path, every: usize)
where
    S::Error: std::fmt::Debug,
{
    let fmt = src.format();
    let (w, h) = (fmt.width as usize, fmt.height as usize);
    let down = Downscaler::new(w, h, 320, 320);
    assert_eq!(down.factor(), 1, "drawn at the frame size");
    let mut buf = FrameBuf::new(fmt);
    let mut work = down.new_frame(buf.has_rgb());
    let mut fg = Foreground::new(w, h, ForegroundParams::default());
    let mut ff = ForegroundFrame::new(w, h);
    let mut classical = ClassicalDetector::new(w, h, ClassicalParams::default());
    // RC_DETECTOR=landmark|full draws the landmark network's candidates
    // (lite or full) instead of the classical detector's.
    let mut network = match std::env::var("RC_DETECTOR").as_deref() {
        Ok(m @ ("landmark" | "full")) => {
            let mut board = sim_board();
            if m == "full" {
                board.landmark.model = LandmarkModel::Full;
            }
            Some(
                DetectorChoice::Landmark
                    .build(&board, fmt)
                    .expect("detector"),
            )
        }
        _ => None,
    };
    let mut parts = FrameParts::default();
    while let Some(info) = src.read_frame(&mut buf).expect("frame") {
        let index = info.index as usize;
        down.downscale_mut(&buf, &mut work);
        fg.step(&work, &mut ff);
        let input = DetectorInput {
            frame: &work,
            foreground: &ff,
            index,
        };
        match network.as_mut() {
            Some(det) => {
                if std::env::var_os("RC_RESET").is_some() {
                    det.reset();
                }
                det.detect(&input, &mut parts)
            }
            None => classical.detect(&input, &mut parts),
        }
        if network.is_none()
            && std::env::var_os("RC_DEBUG").is_some()
            && index.is_multiple_of(every.max(1))
        {
            debug(&classical, truth.map(|t| (t, index)));
        }
        if std::env::var_os("RC_SCORES").is_some() && index.is_multiple_of(every.max(1)) {
            for t in PartType::ALL {
                for c in parts.of(t) {
                    let (p, d) = (c.proximal, c.distal);
                    eprintln!(
                        "{index} {t:?} ({}, {}) -> ({}, {}) score {} side {:?}",
                        p.x / COORD_ONE,
                        p.y / COORD_ONE,
                        d.x / COORD_ONE,
                        d.y / COORD_ONE,
                        c.score,
                        c.side
                    );
                }
            }
        }
        if std::env::var_os("RC_HINTS").is_some() {
            if let Some(t) = truth {
                hints(&parts, t, index);
            }
        }
        if index.is_multiple_of(every.max(1)) {
            let path = out.join(format!("{index:05}.png"));
            draw(&buf, &ff, &parts, truth.map(|t| (t, index)), &path);
        }
    }
}

/// Per chain, whether the distal end of the candidate hinted left sits
/// nearer the truth's left end joint (`ok`) or the right one (`x`); `.`
/// where the truth's two are within 8 px or nothing is hinted left.
fn hints(parts: &FrameParts, t: &Truth, f: usize) {
    let s = f64::from(COORD_ONE);
    let at = |n: &str| t.joint(n).and_then(|v| v.get(f).copied().flatten());
    let mut line = format!("{f}");
    for (ty, l, r) in [
        (PartType::LowerArm, "wrist_l", "wrist_r"),
        (PartType::LowerLeg, "ankle_l", "ankle_r"),
    ] {
        let (Some(tl), Some(tr)) = (at(l), at(r)) else {
            line.push_str(" ?");
            continue;
        };
        let d = |p: [f64; 2], q: kinogram::pipeline::parts::Pt| {
            (p[0] - f64::from(q.x) / s).hypot(p[1] - f64::from(q.y) / s)
        };
        let apart = (tl[0] - tr[0]).hypot(tl[1] - tr[1]);
        let mut mark = String::from(".");
        for c in parts.of(ty) {
            if c.side == kinogram::pipeline::parts::SideHint::Left && apart > 8.0 {
                let ok = d(tl, c.distal) < d(tr, c.distal);
                mark = if ok { "ok".into() } else { "x".into() };
            }
        }
        line.push_str(&format!(" {mark}({apart:.0})"));
    }
    eprintln!("{line}");
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        eprintln!(
            "usage: render_candidates synth:EXERCISE:VIEW:SEED|FRAMES_DIR|CLIP.y4m OUT_DIR [EVERY]"
        );
        std::process::exit(2);
    }
    let out = PathBuf::from(&args[1]);
    std::fs::create_dir_all(&out).expect("out dir");
    let every = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    if let Some(spec) = args[0].strip_prefix("synth:") {
        let f: Vec<&str> = spec.split(':').collect();
        let opts = SynthOptions {
            exercises: parse_exercises(f.first().copied().unwrap_or("arm-raise"))
                .expect("exercise"),
            view: f.get(1).copied().unwrap_or("front").parse().expect("view"),
            seed: f.get(2).and_then(|s| s.parse().ok()).unwrap_or(1),
            reps: std::env::var("RC_REPS")
                .ok()
                .and_then(|s| s.parse().ok())
                .unwrap_or(2),
            ..SynthOptions::default()
        };
        let scene = SyntheticScene::new(&opts).expect("scene");
        let truth = scene.truth().clone();
        run(scene, Some(&truth), &out, every);
    } else if args[0].ends_with(".y4m") {
        // A recorded clip, with the `truth.json` beside it if there is one.
        let path = PathBuf::from(&args[0]);
        let truth = path
            .parent()
            .and_then(|d| Truth::load(&d.join("truth.json")).ok());
        let src = Y4mSource::open(&path).expect("clip");
        run(src, truth.as_ref(), &out, every);
    } else {
        let dir = PathBuf::from(&args[0]);
        let frames = if dir.join("frames").is_dir() {
            dir.join("frames")
        } else {
            dir.clone()
        };
        let truth = Truth::load(&dir.join("truth.json")).ok();
        let fps = truth.as_ref().map_or(25.0, |t| t.fps);
        let fps = Fps {
            num: (fps * 1000.0).round() as u32,
            den: 1000,
        };
        let src = ImageDirSource::open(&frames, fps).expect("frames");
        run(src, truth.as_ref(), &out, every);
    }
}

fn debug(det: &ClassicalDetector, truth: Option<(&Truth, usize)>) {
    use kinogram::pipeline::classical::score_seg;
    use kinogram::pipeline::parts::Pt;
    let lp = det.last_parse();
    let st = lp.stature;
    let p = det.params();
    for r in &lp.roots[..lp.n_roots] {
        eprintln!(
            "root score {} torso {:?}->{:?} k{} s{} head k{} s{}",
            r.score,
            (r.torso.a.x / 16, r.torso.a.y / 16),
            (r.torso.b.x / 16, r.torso.b.y / 16),
            r.torso.k,
            r.torso.score,
            r.head.k,
            r.head.score
        );
    }
    let Some((t, f)) = truth else { return };
    let tj = |n: &str| {
        t.joint(n)
            .and_then(|tr| tr[f])
            .map(|p| (p[0].round() as i32, p[1].round() as i32))
    };
    for (name, chains, n) in [("arm", &lp.arms, lp.n_arms), ("leg", &lp.legs, lp.n_legs)] {
        for c in &chains[..n] {
            eprintln!(
                "{name} {} : {:?} -> {:?} -> {:?} (u{} l{})",
                c.score,
                (c.upper.a.x / 16, c.upper.a.y / 16),
                (c.upper.b.x / 16, c.upper.b.y / 16),
                (c.lower.b.x / 16, c.lower.b.y / 16),
                c.upper.score,
                c.lower.score
            );
        }
    }
    eprintln!(
        "truth arms {:?} {:?} {:?} | {:?} {:?} {:?}",
        tj("shoulder_l"),
        tj("elbow_l"),
        tj("wrist_l"),
        tj("shoulder_r"),
        tj("elbow_r"),
        tj("wrist_r")
    );
    eprintln!(
        "truth legs {:?} {:?} {:?} | {:?} {:?} {:?}",
        tj("hip_l"),
        tj("knee_l"),
        tj("ankle_l"),
        tj("hip_r"),
        tj("knee_r"),
        tj("ankle_r")
    );
    let j = |n: &str| {
        t.joint(n)
            .and_then(|tr| tr[f])
            .map(|p| Pt::new((p[0] * 16.0) as i32, (p[1] * 16.0) as i32))
    };
    if let (Some(n), Some(_pl)) = (j("neck"), j("pelvis")) {
        let ts = score_seg(det.evidence(), &p.root.torso, n, 0, 0, st);
        let hs = score_seg(det.evidence(), &p.root.head, n, 16, 0, st);
        eprintln!(
            "truth neck {:?}: torso {} head {} (stature {})",
            (n.x / 16, n.y / 16),
            ts.score,
            hs.score,
            st / 16
        );
    }
}
