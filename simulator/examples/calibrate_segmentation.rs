//! Calibrates the streamline segmentation (§2.1) on synthetic clips, as the
//! module doc of `pipeline::segment` describes: records every exercise
//! (default options and `--noise 4 --shake 2`) of seeds 1 and 2 once, then
//! searches, from the defaults and by coordinates, the boundary refinement
//! (energy source, radius, rest level, mid-motion rejection), the edge
//! extrapolation (window, fitted band, quiet side, largest move) and then the
//! curve (census window, onset/offset shifts, peak threshold) for the best
//! mean boundary F1 at 0.1 s, and prints each clip's boundaries against the
//! truth. `bench/segmentation.sh` measures on seed 0, which it never sees.
//! Run: `cargo run --release -p kinogram-sim --example calibrate_segmentation`;
//! `... -- diagnose SEED [dump]` prints, with the defaults, each true
//! boundary's offset to the nearest prediction, the extra predictions and
//! (with `dump`) the curve and energy per frame. `--excess-floor P` and
//! `--excess-rank P` set those streamline parameters (a new recording);
//! `... -- ablate DIR FPS [dump]` prints, on one clip folder with its truth,
//! the boundaries with each stage set back to the previous design (and with
//! `dump` the curve and energy per frame).

use kinogram::pipeline::segment::{
    extrapolate_edges, find_boundaries, person_speed, refine, segments_from_boundaries,
    CurveParams, Energy, PeakParams, SegmentParams, SpeedParams, SpeedScratch,
};
use kinogram::recorder::Recorder;
use kinogram::report::{InputInfo, MemoryJson, Report};
use kinogram::summarize::Summary;
use kinogram_hal::{FrameBuf, FrameSource};
use kinogram_sim::eval::evaluate;
use kinogram_sim::run::sim_board;
use kinogram_sim::synth::{Exercise, SynthOptions, SyntheticScene};
use kinogram_sim::truth::Truth;

/// One way of turning a recording into boundaries.
#[derive(Debug, Clone)]
struct Setting {
    curve: CurveParams,
    peaks_percent: u32,
    floor_q4: i32,
}

impl Default for Setting {
    fn default() -> Self {
        Self {
            curve: CurveParams::default(),
            peaks_percent: PeakParams::for_fps(25_000).relative_percent,
            // The tracker's energy of the defaults (see `FLOORS`).
            floor_q4: match CurveParams::default().energy {
                Energy::Mean => -1,
                Energy::Excess => -2,
            } - if CurveParams::default().smooth_energy {
                2
            } else {
                0
            },
        }
    }
}

/// A recorded clip with its truth and its person speed per noise floor.
struct Clip {
    name: String,
    rec: Recorder,
    truth: Truth,
    speeds: Vec<(i32, Vec<u32>)>,
}

/// Noise floors of the person speed to try; −1 stands for the tracker's
/// mean centre speed instead, −2 for its excess over the noise floor, −3
/// and −4 for the same low-passed.
const FLOORS: [i32; 5] = [-1, -2, -3, -4, 4];

fn record(opts: &SynthOptions, sp: &SegmentParams) -> anyhow::Result<(Recorder, Truth)> {
    let mut scene = SyntheticScene::new(opts)?;
    let truth = scene.truth().clone();
    let fmt = scene.format();
    let mut rec = Recorder::with_params(&sim_board(), fmt, sp)?;
    let mut buf = FrameBuf::new(fmt);
    while let Some(info) = scene.read_frame(&mut buf)? {
        rec.push(&buf, info)?;
    }
    Ok((rec, truth))
}

fn clips(seeds: &[u64], sp: &SegmentParams) -> anyhow::Result<Vec<Clip>> {
    let mut out = Vec::new();
    for &seed in seeds {
        for (noise, shake) in [(0.0, 0.0), (4.0, 2.0)] {
            for ex in Exercise::ALL {
                let opts = SynthOptions {
                    exercises: vec![ex],
                    noise,
                    shake,
                    seed,
                    ..SynthOptions::default()
                };
                let (rec, truth) = record(&opts, sp)?;
                let speeds = FLOORS
                    .iter()
                    .map(|&f| {
                        let mut v = Vec::new();
                        if f < 0 {
                            let energy = if f % 2 != 0 {
                                Energy::Mean
                            } else {
                                Energy::Excess
                            };
                            rec.streamlines().centre_energy(
                                rec.frames(),
                                &CurveParams {
                                    energy,
                                    smooth_energy: f < -2,
                                    ..CurveParams::default()
                                },
                                &mut v,
                            );
                            return (f, v);
                        }
                        person_speed(
                            rec.store(),
                            &SpeedParams {
                                floor_q4: f,
                                ..SpeedParams::default()
                            },
                            &mut SpeedScratch::default(),
                            &mut v,
                        );
                        (f, v)
                    })
                    .collect();
                out.push(Clip {
                    name: format!("{ex} n{noise} s{shake} seed {seed}"),
                    rec,
                    truth,
                    speeds,
                });
            }
        }
    }
    Ok(out)
}

/// Boundaries a setting finds in a recording.
fn boundaries(c: &Clip, s: &Setting) -> Vec<usize> {
    let rec = &c.rec;
    let frames = rec.frames();
    let (mut curve, mut scratch, mut b) = (Vec::new(), Vec::new(), Vec::new());
    rec.streamlines()
        .curve(frames, &s.curve, &mut curve, &mut scratch);
    let peaks = PeakParams {
        relative_percent: s.peaks_percent,
        ..PeakParams::for_fps(rec.input().fps.millis())
    };
    find_boundaries(&curve, &peaks, &mut scratch, &mut b);
    let speed = c
        .speeds
        .iter()
        .find(|v| v.0 == s.floor_q4)
        .map(|v| v.1.as_slice())
        .unwrap_or(&[]);
    refine(speed, &s.curve, peaks.min_gap, &mut b);
    extrapolate_edges(speed, &s.curve, &mut b);
    b
}

fn f1(c: &Clip, s: &Setting) -> anyhow::Result<f64> {
    let frames = c.rec.frames();
    let b = boundaries(c, s);
    let summary = Summary {
        frames,
        segments: Some(segments_from_boundaries(&b, frames)),
        scale: c.rec.scale(),
        ..Summary::default()
    };
    let input = InputInfo {
        width: 0,
        height: 0,
        fps: c.truth.fps,
        frames,
    };
    let memory = MemoryJson {
        peak_heap_bytes: 0,
        budget_bytes: 0,
    };
    let e =
        evaluate(&Report::new(input, &summary, memory), &c.truth).map_err(anyhow::Error::msg)?;
    Ok(e.boundaries.at_0_1s.f1.unwrap_or(0.0))
}

fn mean_f1(clips: &[Clip], s: &Setting) -> anyhow::Result<f64> {
    let mut sum = 0.0;
    for c in clips {
        sum += f1(c, s)?;
    }
    Ok(sum / clips.len().max(1) as f64)
}

/// Per clip: each true boundary with its nearest prediction's offset, and
/// the predictions nothing true is near (extras).
fn diagnose(clips: &[Clip], s: &Setting, dump: bool) -> anyhow::Result<()> {
    for c in clips {
        let b = boundaries(c, s);
        let truth = &c.truth.boundaries;
        let offs: Vec<String> = truth
            .iter()
            .map(|&t| {
                b.iter()
                    .map(|&p| i64::try_from(p).unwrap_or(0) - i64::try_from(t).unwrap_or(0))
                    .min_by_key(|d| d.abs())
                    .map_or("miss".into(), |d| format!("{d:+}"))
            })
            .collect();
        let extras: Vec<usize> = b
            .iter()
            .copied()
            .filter(|&p| truth.iter().all(|&t| p.abs_diff(t) > 2))
            .collect();
        println!(
            "{} F1 {:.3}\n  truth {truth:?}\n  pred  {b:?}\n  off   {}\n  extra {extras:?}",
            c.name,
            f1(c, s)?,
            offs.join(" "),
        );
        if dump {
            let frames = c.rec.frames();
            let (mut curve, mut scratch) = (Vec::new(), Vec::new());
            c.rec
                .streamlines()
                .curve(frames, &s.curve, &mut curve, &mut scratch);
            let speed = &c.speeds.iter().find(|v| v.0 == s.floor_q4).map(|v| &v.1);
            for (t, v) in curve.iter().enumerate() {
                let mark = if truth.contains(&t) { "T" } else { " " };
                let pm = if b.contains(&t) { "P" } else { " " };
                let sp = speed.and_then(|v| v.get(t)).copied().unwrap_or(0);
                let centre = c.rec.streamlines().params().length / 2;
                let raw = t
                    .checked_sub(centre)
                    .and_then(|s| c.rec.streamlines().raw().get(s))
                    .copied()
                    .unwrap_or([0; 4]);
                println!(
                    "    {t:4} {mark}{pm} curve {v:6} speed {sp:6} d {:5} moving {:5} mean {:4} excess {:4}",
                    raw[0],
                    (raw[1] * 1000) >> 16,
                    raw[2],
                    raw[3]
                );
            }
        }
    }
    Ok(())
}

/// Coordinate search from the defaults: the refinement first, then the
/// curve and the peaks, each stage keeping the best mean F1.
fn calibrate(clips: &[Clip]) -> anyhow::Result<Setting> {
    let mut best = Setting::default();
    let mut best_f1 = mean_f1(clips, &best)?;
    println!("defaults: mean F1 {best_f1:.3}");
    for _round in 0..2 {
        let base = best.clone();
        for floor_q4 in FLOORS {
            for refine_percent in [0, 3, 5, 10, 20] {
                for refine_radius in [4, 6, 8] {
                    // Not below 60: the generator holds still at every
                    // reversal, real motion turns without a hold (its
                    // reversals keep a third or more of the speed), so a low
                    // threshold would fit the generator, not the motion.
                    for reject_percent in [60, 70, 80, 100] {
                        for refine_base_percent in [0, 25, 50] {
                            let s = Setting {
                                floor_q4,
                                curve: CurveParams {
                                    refine_percent,
                                    refine_radius,
                                    reject_percent,
                                    refine_base_percent,
                                    ..base.curve.clone()
                                },
                                ..base.clone()
                            };
                            let m = mean_f1(clips, &s)?;
                            if m > best_f1 {
                                (best, best_f1) = (s, m);
                            }
                        }
                    }
                }
            }
        }
        println!("refinement: {best:?} mean F1 {best_f1:.3}");
        let base = best.clone();
        for edge_radius in [0, 8, 10, 12] {
            for edge_low_percent in [10, 20, 30] {
                for edge_high_percent in [50, 60, 70] {
                    for edge_quiet_percent in [30, 50] {
                        for edge_max_shift in [4, 6] {
                            let s = Setting {
                                curve: CurveParams {
                                    edge_radius,
                                    edge_low_percent,
                                    edge_high_percent,
                                    edge_quiet_percent,
                                    edge_max_shift,
                                    ..base.curve.clone()
                                },
                                ..base.clone()
                            };
                            let m = mean_f1(clips, &s)?;
                            if m > best_f1 {
                                (best, best_f1) = (s, m);
                            }
                        }
                    }
                }
            }
        }
        println!("edges: {best:?} mean F1 {best_f1:.3}");
        let base = best.clone();
        for peaks_percent in [40, 50, 60, 70] {
            for census_window in [2, 3, 4] {
                for onset_shift in -4..=0 {
                    for offset_shift in 0..=4 {
                        let s = Setting {
                            curve: CurveParams {
                                census_window,
                                onset_shift,
                                offset_shift,
                                ..base.curve.clone()
                            },
                            peaks_percent,
                            ..base.clone()
                        };
                        let m = mean_f1(clips, &s)?;
                        if m > best_f1 {
                            (best, best_f1) = (s, m);
                        }
                    }
                }
            }
        }
        println!("curve: {best:?} mean F1 {best_f1:.3}");
    }
    Ok(best)
}

/// `ablate DIR FPS`: records the image folder `DIR/frames` (with its
/// `DIR/truth.json`) and prints the boundaries and F1 of the defaults and
/// of the defaults with one stage at a time set back to the previous
/// design. A test-clip diagnosis: nothing is chosen by it.
fn ablate(args: &[String], sp: &SegmentParams) -> anyhow::Result<()> {
    let dir = std::path::PathBuf::from(args.first().map_or(".", String::as_str));
    let fps = kinogram_sim::run::parse_fps(args.get(1).map_or("25", String::as_str))?;
    let mut src = kinogram_sim::imagedir::ImageDirSource::open(&dir.join("frames"), fps)?;
    let truth = Truth::load(&dir.join("truth.json"))?;
    let fmt = src.format();
    let mut rec = Recorder::with_params(&sim_board(), fmt, sp)?;
    let mut buf = FrameBuf::new(fmt);
    while let Some(info) = src.read_frame(&mut buf)? {
        rec.push(&buf, info)?;
    }
    let mut clip = Clip {
        name: dir.display().to_string(),
        rec,
        truth,
        speeds: Vec::new(),
    };
    for f in [-1, -2] {
        let mut v = Vec::new();
        let energy = if f == -1 {
            Energy::Mean
        } else {
            Energy::Excess
        };
        clip.rec.streamlines().centre_energy(
            clip.rec.frames(),
            &CurveParams {
                energy,
                ..CurveParams::default()
            },
            &mut v,
        );
        clip.speeds.push((f, v));
    }
    let d = Setting::default();
    let variants: Vec<(&str, Setting)> = vec![
        ("defaults", d.clone()),
        (
            "mean energy",
            Setting {
                floor_q4: -1,
                ..d.clone()
            },
        ),
        (
            "no edges",
            Setting {
                curve: CurveParams {
                    edge_radius: 0,
                    ..d.curve.clone()
                },
                ..d.clone()
            },
        ),
        (
            "refine 10",
            Setting {
                curve: CurveParams {
                    refine_percent: 10,
                    ..d.curve.clone()
                },
                ..d.clone()
            },
        ),
        (
            "census 3 -2 +3",
            Setting {
                curve: CurveParams {
                    census_window: 3,
                    onset_shift: -2,
                    offset_shift: 3,
                    ..d.curve.clone()
                },
                ..d.clone()
            },
        ),
        (
            "peaks 60",
            Setting {
                peaks_percent: 60,
                ..d.clone()
            },
        ),
    ];
    println!("truth {:?}", clip.truth.boundaries);
    for (name, s) in &variants {
        println!(
            "{name:16} F1 {:.3} {:?}",
            f1(&clip, s)?,
            boundaries(&clip, s)
        );
    }
    if args.get(2).map(String::as_str) == Some("dump") {
        diagnose(std::slice::from_ref(&clip), &d, true)?;
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    // `diagnose SEED [dump]`: per-boundary offsets with the defaults;
    // otherwise calibrate on seeds 1 and 2 (`bench/segmentation.sh`
    // measures on seed 0, which the calibration never sees).
    // `--excess-floor P`, `--excess-rank P` override the streamline
    // parameters of those names (they need a new recording, so the search
    // below does not cover them).
    let mut args: Vec<String> = std::env::args().collect();
    let mut sp = SegmentParams::default();
    for (flag, field) in [
        ("--excess-floor", &mut sp.excess_floor_percent),
        ("--excess-rank", &mut sp.excess_floor_rank_percent),
    ] {
        if let Some(i) = args.iter().position(|a| a == flag) {
            let v = args.get(i + 1).and_then(|v| v.parse().ok());
            *field = v.ok_or_else(|| anyhow::anyhow!("{flag} needs a percentage"))?;
            args.drain(i..=i + 1);
        }
    }
    if args.get(1).map(String::as_str) == Some("ablate") {
        return ablate(&args[2..], &sp);
    }
    if args.get(1).map(String::as_str) == Some("diagnose") {
        let seed = args.get(2).and_then(|v| v.parse().ok()).unwrap_or(1);
        let clips = clips(&[seed], &sp)?;
        return diagnose(
            &clips,
            &Setting::default(),
            args.get(3).map(String::as_str) == Some("dump"),
        );
    }
    let clips = clips(&[1, 2], &sp)?;
    let best = calibrate(&clips)?;
    diagnose(&clips, &best, false)?;
    println!("best: {best:?} mean F1 {:.3}", mean_f1(&clips, &best)?);
    Ok(())
}
