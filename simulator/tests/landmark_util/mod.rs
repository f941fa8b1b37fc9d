//! Helpers shared by the landmark tests: the shared real clips, their frames
//! at working resolution, and PCK of a per-frame parts track through
//! `kinogram_sim::eval`.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::PathBuf;

use kinogram::pipeline::image::{Downscaler, WorkingFrame};
use kinogram::pipeline::parts::{FrameParts, PartType, SideHint, COORD_ONE};
use kinogram::report::{InputInfo, MemoryJson, Report};
use kinogram_hal::{Fps, FrameBuf, FrameSource};
use kinogram_sim::eval::{evaluate, Evaluation};
use kinogram_sim::imagedir::ImageDirSource;
use kinogram_sim::truth::Truth;

/// The shared real clips with frames and truth, in a fixed order.
pub use kinogram_sim::REAL_CLIPS as CLIPS;

/// Folder of clip `name`, `None` (test skips) when the shared data is absent.
pub fn clip_dir(name: &str) -> Option<PathBuf> {
    let d = kinogram_sim::shared_dir().join("data/real").join(name);
    d.join("frames").is_dir().then_some(d)
}

/// Every frame of a clip at its own size (working resolution = frame size).
pub fn frames(dir: &std::path::Path) -> (usize, usize, Vec<WorkingFrame>) {
    let mut src =
        ImageDirSource::open(&dir.join("frames"), Fps::new(30, 1).expect("fps")).expect("frames");
    let fmt = src.format();
    let (w, h) = (fmt.width as usize, fmt.height as usize);
    let down = Downscaler::new(w, h, w, h);
    let mut buf = FrameBuf::new(fmt);
    let mut out = Vec::new();
    while src.read_frame(&mut buf).expect("frame").is_some() {
        let mut work = down.new_frame(true);
        down.downscale_mut(&buf, &mut work);
        out.push(work);
    }
    (w, h, out)
}

/// The best candidate of each part type as report parts: a `Left` hint goes
/// to index 1, `Right` to index 2 (the evaluation picks the mapping).
pub fn to_report(w: usize, h: usize, fps: f64, track: &[FrameParts]) -> Report {
    let mut parts: BTreeMap<String, Vec<Option<[f64; 4]>>> = BTreeMap::new();
    let names = |t: PartType, side: SideHint| -> &'static str {
        match (t, side) {
            (PartType::Head, _) => "head",
            (PartType::Torso, _) => "torso",
            (PartType::UpperArm, SideHint::Right) => "upper_arm_2",
            (PartType::UpperArm, _) => "upper_arm_1",
            (PartType::LowerArm, SideHint::Right) => "lower_arm_2",
            (PartType::LowerArm, _) => "lower_arm_1",
            (PartType::UpperLeg, SideHint::Right) => "upper_leg_2",
            (PartType::UpperLeg, _) => "upper_leg_1",
            (PartType::LowerLeg, SideHint::Right) => "lower_leg_2",
            (PartType::LowerLeg, _) => "lower_leg_1",
        }
    };
    for n in [
        "head",
        "torso",
        "upper_arm_1",
        "upper_arm_2",
        "lower_arm_1",
        "lower_arm_2",
        "upper_leg_1",
        "upper_leg_2",
        "lower_leg_1",
        "lower_leg_2",
    ] {
        parts.insert(n.to_string(), vec![None; track.len()]);
    }
    let q = f64::from(COORD_ONE);
    for (i, fp) in track.iter().enumerate() {
        for t in PartType::ALL {
            for c in fp.of(t) {
                let slot = &mut parts.get_mut(names(t, c.side)).expect("name")[i];
                if slot.is_none() {
                    *slot = Some([
                        f64::from(c.proximal.x) / q,
                        f64::from(c.proximal.y) / q,
                        f64::from(c.distal.x) / q,
                        f64::from(c.distal.y) / q,
                    ]);
                }
            }
        }
    }
    {
        let mut r = Report::new(
            InputInfo {
                width: u32::try_from(w).expect("w"),
                height: u32::try_from(h).expect("h"),
                fps,
                frames: track.len(),
            },
            &kinogram::summarize::Summary::default(),
            MemoryJson {
                peak_heap_bytes: 0,
                budget_bytes: 0,
            },
        );
        r.parts = Some(parts);
        r.parts_source = Some("landmark".into());
        r.timing_ms = BTreeMap::from([("total".to_string(), 0.0)]);
        r
    }
}

/// PCK evaluation of `track` against the clip's `truth.json`.
pub fn score(dir: &std::path::Path, w: usize, h: usize, track: &[FrameParts]) -> Evaluation {
    let truth = Truth::load(&dir.join("truth.json")).expect("truth");
    let report = to_report(w, h, truth.fps, track);
    evaluate(&report, &truth).expect("evaluate")
}
