//! `kinogram-sim run`: feeds a clip through the same [`Recorder`] and
//! [`summarize`] code as the firmware and writes `report.json`.
//!
//! This is the reference path that tests and outside tools score. It fills
//! `input`, `timing_ms` and `memory` always, and every other field only once
//! its stage exists.

use std::path::Path;
use std::time::Instant;

use kinogram::config::BoardConfig;
use kinogram::pipeline::classical::{ClassicalDetector, ClassicalParams};
use kinogram::pipeline::combined::CombinedDetector;
use kinogram::pipeline::image::Downscaler;
use kinogram::pipeline::landmark::{LandmarkDetector, LandmarkParams};
use kinogram::pipeline::nn::LoadError;
use kinogram::pipeline::segment::SegmentParams;
use kinogram::recorder::{BoxedDetector, Recorder};
use kinogram::report::{InputInfo, MemoryJson, Report};
use kinogram::summarize::summarize;
use kinogram_hal::{Fps, FrameBuf, FrameFormat, FrameSource};

use crate::error::SimError;
use crate::heap;

/// The simulator board, built into the binary so `run` works from any folder.
pub const SIM_BOARD: &str = include_str!("../../board-configs/sim.toml");

/// Frames between two progress lines on stderr.
const PROGRESS_EVERY: u64 = 250;

/// The simulator board configuration.
pub fn sim_board() -> BoardConfig {
    BoardConfig::parse(SIM_BOARD, "board-configs/sim.toml")
        .expect("the built-in sim board config is validated by a unit test")
}

/// Parses a frame rate: `25`, `29.97`, `23.976`, `23.976024` (up to six
/// decimals, as `truth.json` writes them) or `24000/1001`. A decimal that
/// is an NTSC rate `k · 1000/1001` rounded to its own number of digits is
/// taken as that ratio.
pub fn parse_fps(text: &str) -> Result<Fps, SimError> {
    let bad = || SimError::format("--fps", format!("'{text}' is not a frame rate"));
    let fps = if let Some((n, d)) = text.split_once('/') {
        let n: u32 = n.trim().parse().map_err(|_| bad())?;
        let d: u32 = d.trim().parse().map_err(|_| bad())?;
        Fps::new(n, d)
    } else {
        let (int, frac) = text.split_once('.').unwrap_or((text, ""));
        if frac.len() > 6 || !frac.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad());
        }
        let int: u32 = int.parse().map_err(|_| bad())?;
        let scale = 10u32.pow(u32::try_from(frac.len()).map_err(|_| bad())?);
        let frac: u32 = if frac.is_empty() {
            0
        } else {
            frac.parse().map_err(|_| bad())?
        };
        let num = int.checked_mul(scale).and_then(|v| v.checked_add(frac));
        num.and_then(|n| {
            // 23.976, 29.97, 59.94…: k · 1000 / 1001 rounded to `scale`.
            let ntsc = (24..=240u64)
                .step_by(6)
                .find(|&k| frac != 0 && (k * 1000 * u64::from(scale) + 500) / 1001 == u64::from(n));
            match ntsc {
                Some(k) => Fps::new(u32::try_from(k * 1000).ok()?, 1001),
                None => Fps::new(n, scale),
            }
        })
    };
    fps.filter(|f| f.num / f.den <= 240).ok_or_else(bad)
}

/// Which body-part detector `run` fits to the recorder.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum DetectorChoice {
    /// None: segmentation and cards without parts (the library default, so
    /// tests of the other stages stay fast).
    #[default]
    None,
    /// The integer BlazePose landmark network (the CLI default); the
    /// classical detector takes over when the model cannot be loaded.
    Landmark,
    /// The classical, model-free detector.
    Classical,
    /// The landmark network with the classical candidates where it is
    /// unsure ([`CombinedDetector`]).
    Both,
}

impl DetectorChoice {
    /// Parses `landmark`, `classical`, `both` or `none`.
    pub fn parse(s: &str) -> Result<Self, SimError> {
        match s {
            "landmark" => Ok(Self::Landmark),
            "classical" => Ok(Self::Classical),
            "both" => Ok(Self::Both),
            "none" => Ok(Self::None),
            _ => Err(SimError::format(
                "--detector",
                format!("'{s}': expected landmark, classical, both or none"),
            )),
        }
    }

    /// The detector for frames of `fmt` on `board`, if any.
    pub fn build(self, board: &BoardConfig, fmt: FrameFormat) -> Option<BoxedDetector> {
        let net = board.landmark.model.net();
        self.build_with(board, fmt, || {
            LandmarkDetector::new(LandmarkParams {
                net,
                ..LandmarkParams::default()
            })
        })
    }

    /// [`Self::build`] with the landmark detector from `landmark`, called
    /// only for a choice that needs it: a model that does not load is
    /// reported on stderr and the classical detector takes over.
    pub fn build_with(
        self,
        board: &BoardConfig,
        fmt: FrameFormat,
        landmark: impl FnOnce() -> Result<LandmarkDetector, LoadError>,
    ) -> Option<BoxedDetector> {
        let (w, h) = Downscaler::new(
            fmt.width as usize,
            fmt.height as usize,
            board.working.max_width as usize,
            board.working.max_height as usize,
        )
        .working_size();
        let classical = || ClassicalDetector::new(w, h, ClassicalParams::default());
        if self == Self::None {
            return None;
        }
        if self == Self::Classical {
            return Some(Box::new(classical()));
        }
        match landmark() {
            Err(e) => {
                eprintln!("landmark model: {e}; the classical detector takes over");
                Some(Box::new(classical()))
            }
            Ok(d) if self == Self::Both => Some(Box::new(CombinedDetector::new(d, classical()))),
            Ok(d) => Some(Box::new(d)),
        }
    }
}

/// What `run` writes besides `report.json` and the colour cards.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RunOptions {
    /// The body-part detector.
    pub detector: DetectorChoice,
    /// Also write the e-ink renderings of every card as PNG.
    pub eink: bool,
    /// Also write the 58 mm print of every card as PNG.
    pub print: bool,
    /// The recording's date and time for the card headers (`--time`).
    pub time: Option<String>,
    /// Also write the point trajectories of every sub-action under
    /// `tracks` (`--tracks`, §2.2.2).
    pub tracks: bool,
}

/// [`run_source_with`] with the default [`RunOptions`].
pub fn run_source<S: FrameSource<Error = SimError> + ?Sized>(
    src: &mut S,
    input: &str,
    board: &BoardConfig,
    out_dir: &Path,
    progress: bool,
) -> Result<Report, SimError> {
    run_source_with(src, input, board, out_dir, progress, &RunOptions::default())
}

/// Feeds every frame of `src` (named `input` in messages) through the
/// recorder, summarises, writes the cards and `out_dir/report.json`. With
/// `progress`, prints a line to stderr every few hundred frames. A clip
/// longer than the board allows is cut cleanly at the limit, with a message.
pub fn run_source_with<S: FrameSource<Error = SimError> + ?Sized>(
    src: &mut S,
    input: &str,
    board: &BoardConfig,
    out_dir: &Path,
    progress: bool,
    opts: &RunOptions,
) -> Result<Report, SimError> {
    let t0 = Instant::now();
    let fmt = src.format();
    let detector = opts.detector.build(board, fmt);
    let mut rec = Recorder::with_stages(board, fmt, &SegmentParams::default(), detector)
        .map_err(|e| SimError::format(input, e.to_string()))?;
    let mut frame = FrameBuf::new(fmt);
    while let Some(info) = src.read_frame(&mut frame)? {
        if let Err(full) = rec.push(&frame, info) {
            eprintln!("{input}: {full}; the rest of the clip is ignored");
            break;
        }
        if progress && (info.index + 1) % PROGRESS_EVERY == 0 {
            eprintln!("{input}: {} frames", info.index + 1);
        }
    }
    if rec.frames() == 0 {
        return Err(SimError::format(input, "the clip has no frames"));
    }
    let t_record = t0.elapsed();
    let summary = summarize(&rec);
    let t_total = t0.elapsed();
    let mut report = Report::new(
        InputInfo {
            width: fmt.width,
            height: fmt.height,
            fps: f64::from(fmt.fps.num) / f64::from(fmt.fps.den),
            frames: rec.frames(),
        },
        &summary,
        MemoryJson {
            peak_heap_bytes: heap::peak_bytes(),
            budget_bytes: board.memory_budget_bytes,
        },
    );
    if opts.tracks {
        if let Some(points) = summary.points.as_ref() {
            report.tracks = Some(kinogram::report::TrackBlockJson::all(points, summary.scale));
        }
    }
    if let Some(segments) = summary.segments.as_ref() {
        let input = kinogram::pipeline::depict::DepictInput {
            frames: rec.frames(),
            working: rec.working_size(),
            fps_milli: fmt.fps.millis(),
            segments,
            tracks: summary.parts.as_deref().unwrap_or(&[]),
            points: summary
                .points
                .as_ref()
                .map(|p| p as &dyn kinogram::pipeline::depict::PartPoints),
            motion: Some(rec.store()),
            thumbs: Some(rec.thumbs()),
            time: opts.time.as_deref(),
            curve: summary.segmentation_curve.as_deref(),
        };
        let (cards, _) = crate::cards::write_cards_with(
            out_dir,
            &input,
            &kinogram::pipeline::depict::DepictParams {
                second_person: rec.second_person_seen(),
                ..Default::default()
            },
            crate::cards::CardOptions {
                eink: opts.eink,
                print: opts.print,
            },
            summary.physio.as_ref(),
        )?;
        let factor = summary.scale.max(1);
        report.cards = Some(
            cards
                .iter()
                .enumerate()
                .map(|(i, c)| crate::cards::card_json(c, i, factor))
                .collect(),
        );
    }
    let t_cards = t0.elapsed();
    let ms = |d: std::time::Duration| d.as_secs_f64() * 1000.0;
    report.timing_ms.insert("record".into(), ms(t_record));
    report
        .timing_ms
        .insert("summarize".into(), ms(t_total - t_record));
    report
        .timing_ms
        .insert("cards".into(), ms(t_cards - t_total));
    report.timing_ms.insert("total".into(), ms(t_cards));
    write_report(&report, out_dir)?;
    Ok(report)
}

/// Writes `report` to `out_dir/report.json`, creating the folder.
pub fn write_report(report: &Report, out_dir: &Path) -> Result<(), SimError> {
    std::fs::create_dir_all(out_dir).map_err(|e| SimError::io(out_dir.display(), &e))?;
    let path = out_dir.join("report.json");
    let text = serde_json::to_string_pretty(report)
        .map_err(|e| SimError::format(path.display(), e.to_string()))?;
    std::fs::write(&path, text + "\n").map_err(|e| SimError::io(path.display(), &e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinogram::pipeline::nn::{checked_engine, Net};

    #[test]
    fn fps_forms() {
        assert_eq!(parse_fps("25").unwrap(), Fps::new(25, 1).unwrap());
        assert_eq!(parse_fps("29.97").unwrap(), Fps::new(30000, 1001).unwrap());
        assert_eq!(parse_fps("23.976").unwrap(), Fps::new(24000, 1001).unwrap());
        assert_eq!(parse_fps("12.5").unwrap(), Fps::new(125, 10).unwrap());
        assert_eq!(
            parse_fps("23.976024").unwrap(),
            Fps::new(24000, 1001).unwrap()
        );
        assert_eq!(parse_fps("59.94").unwrap(), Fps::new(60000, 1001).unwrap());
        assert_eq!(parse_fps("23.98").unwrap(), Fps::new(24000, 1001).unwrap());
        assert_eq!(parse_fps("24.0").unwrap(), Fps::new(240, 10).unwrap());
        assert_eq!(parse_fps("24.5").unwrap(), Fps::new(245, 10).unwrap());
        assert_eq!(
            parse_fps("24000/1001").unwrap(),
            Fps::new(24000, 1001).unwrap()
        );
        for bad in ["", "0", "x", "1/0", "-3", "2.5.1", "1000", "25.1234567"] {
            let e = parse_fps(bad).unwrap_err();
            assert!(e.to_string().starts_with("--fps: "), "{e}");
        }
    }

    #[test]
    fn a_model_that_does_not_load_hands_over_to_the_classical_detector() {
        let board = sim_board();
        let fmt = FrameFormat {
            width: 64,
            height: 48,
            pixel: kinogram_hal::PixelFormat::LumaRgb8,
            fps: Fps::new(25, 1).unwrap(),
        };
        let cut = || {
            let (len, sha) = (Net::Lite.kgq_len(), Net::Lite.kgq_sha256());
            checked_engine("cut.kgq", &Net::Lite.kgq().1[..100], len, sha)
                .map(|e| LandmarkDetector::with_engine(e, LandmarkParams::default()))
        };
        for choice in [DetectorChoice::Landmark, DetectorChoice::Both] {
            let d = choice.build_with(&board, fmt, cut).expect("a detector");
            assert_eq!(d.name(), "classical", "{choice:?}");
        }
        let d = DetectorChoice::Both.build(&board, fmt).expect("a detector");
        assert_eq!(d.name(), "both");
        assert!(DetectorChoice::None.build(&board, fmt).is_none());
    }

    #[test]
    fn sim_board_is_valid() {
        assert_eq!(sim_board().name, "sim");
    }
}
