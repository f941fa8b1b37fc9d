//! Calibrates the streamline segmentation (§2.1) on synthetic clips, as the
//! module doc of `pipeline::segment` describes: records every exercise once
//! per stillness floor (default options and `--noise 4 --shake 2`), then
//! scores each census window, onset/offset shift and peak threshold by the
//! mean boundary F1 at 0.1 s. It calibrates on clips of seed 1, so that
//! `bench/segmentation.sh` (seed 0) measures on clips it has not seen.
//! Run: `cargo run --release -p kinogram-sim --example calibrate_segmentation`.

use kinogram::pipeline::segment::{
    find_boundaries, segments_from_boundaries, CurveParams, PeakParams, SegmentParams,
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
}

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

fn f1(rec: &Recorder, truth: &Truth, s: &Setting) -> anyhow::Result<f64> {
    let frames = rec.frames();
    let (mut curve, mut scratch, mut b) = (Vec::new(), Vec::new(), Vec::new());
    rec.streamlines()
        .curve(frames, &s.curve, &mut curve, &mut scratch);
    let peaks = PeakParams {
        relative_percent: s.peaks_percent,
        ..PeakParams::for_fps(rec.input().fps.millis())
    };
    find_boundaries(&curve, &peaks, &mut scratch, &mut b);
    rec.streamlines().refine(frames, &s.curve, &mut b);
    let summary = Summary {
        frames,
        segments: Some(segments_from_boundaries(&b, frames)),
        scale: rec.scale(),
        ..Summary::default()
    };
    let input = InputInfo {
        width: 0,
        height: 0,
        fps: truth.fps,
        frames,
    };
    let memory = MemoryJson {
        peak_heap_bytes: 0,
        budget_bytes: 0,
    };
    let e = evaluate(&Report::new(input, &summary, memory), truth).map_err(anyhow::Error::msg)?;
    Ok(e.boundaries.at_0_1s.f1.unwrap_or(0.0))
}

fn main() -> anyhow::Result<()> {
    let mut overall: Option<(f64, i32, Setting)> = None;
    for still in [77] {
        let sp = SegmentParams {
            still_speed_q8: still,
            ..SegmentParams::default()
        };
        let mut clips = Vec::new();
        for (noise, shake) in [(0.0, 0.0), (4.0, 2.0)] {
            for ex in Exercise::ALL {
                let opts = SynthOptions {
                    exercises: vec![ex],
                    noise,
                    shake,
                    // Calibrated on seed 1; `bench/segmentation.sh` measures on seed 0.
                    seed: 1,
                    ..SynthOptions::default()
                };
                clips.push((format!("{ex} n{noise} s{shake}"), record(&opts, &sp)?));
            }
        }
        let mut best: Option<(f64, Setting)> = None;
        for (peaks_percent, refine, radius) in [50, 60, 70].into_iter().flat_map(|p| {
            [0, 10, 20]
                .into_iter()
                .flat_map(move |r| [4, 6, 8].map(move |d| (p, r, d)))
        }) {
            for census_window in [2, 3, 4] {
                for onset_shift in -4..=0 {
                    for offset_shift in 0..=4 {
                        let s = Setting {
                            curve: CurveParams {
                                census_window,
                                onset_shift,
                                offset_shift,
                                refine_percent: refine,
                                refine_radius: radius,
                                ..CurveParams::default()
                            },
                            peaks_percent,
                        };
                        let mut sum = 0.0;
                        for (_, (rec, truth)) in &clips {
                            sum += f1(rec, truth, &s)?;
                        }
                        let mean = sum / clips.len() as f64;
                        if best.as_ref().is_none_or(|b| mean > b.0) {
                            best = Some((mean, s));
                        }
                    }
                }
            }
        }
        let (mean, s) = best.expect("the grid is not empty");
        println!("still_speed_q8 {still}: {s:?} mean F1 {mean:.3}");
        for (name, (rec, truth)) in &clips {
            println!("  {name:28} F1 {:.3}", f1(rec, truth, &s)?);
        }
        if overall.as_ref().is_none_or(|o| mean > o.0) {
            overall = Some((mean, still, s));
        }
    }
    if let Some((mean, still, s)) = overall {
        println!("best: still_speed_q8 {still} {s:?} mean F1 {mean:.3}");
    }
    Ok(())
}
