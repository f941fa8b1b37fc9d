//! Movement cards as files: `card-NN.png` per sub-action (per movement
//! when the physio numbers are given), `summary.png` (the session summary)
//! and `overview.png` in colour (800×600), and on request the e-ink renderings
//! (`card-NN-eink.png`, 4 greys dithered, 800×600; `card-NN-eink-vector.png`,
//! the primitives the UART panel would receive, drawn by the simulator's
//! panel rasteriser) and the 58 mm print (`card-NN-print.png`, 384 dots).
//!
//! [`write_cards`] is what `kinogram-sim run` calls after `summarize`; the
//! cards' arrows go into `report.json` through [`card_json`]. The truth
//! helpers ([`tracks_from_truth`], [`truth_segments`], [`MaskMotion`],
//! [`write_truth_cards`]) make cards from a synthetic clip's exact joints
//! and mask, for tests and for looking at the depiction before association
//! and trajectories run on real input.

use std::path::Path;

use kinogram::pipeline::clip::ClipMotion;
use kinogram::pipeline::depict::{
    depict, depict_movements, overview, Card, DepictInput, DepictParams,
};
use kinogram::pipeline::image::Downscaler;
use kinogram::pipeline::parts::{FrameTrack, Part, Pt, COORD_ONE};
use kinogram::pipeline::physio::Physio;
use kinogram::pipeline::session::summarize_session;
use kinogram::pipeline::thumbs::{ThumbParams, ThumbRing};
use kinogram::render::dither::{eink_frame, print_raster};
use kinogram::render::layout::layout;
use kinogram::render::raster::to_png;
use kinogram::render::vector::to_vector;
use kinogram::render::{Profile, Sheet};
use kinogram::report::{ArrowJson, CardJson};
use kinogram::summarize::Segment;
use kinogram_hal::{EinkFrame, FrameBuf, FrameSource, PrintRaster, Size};

use crate::display::{draw_vector, write_eink_png, write_grey_png};
use crate::synth::SyntheticScene;
use crate::truth::Truth;
use crate::SimError;

/// Which renderings to write besides the colour PNGs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CardOptions {
    /// E-ink renderings (dithered raster and vector list) as PNG.
    pub eink: bool,
    /// Thermal-print rendering as PNG.
    pub print: bool,
}

/// Print width in dots of a 58 mm printer.
pub const PRINT_DOTS_58MM: u32 = 384;

fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    std::fs::write(path, bytes).map_err(|e| SimError::io(path.display(), &e))
}

fn raster_err(path: &Path, e: impl std::fmt::Display) -> SimError {
    SimError::format(path.display(), e.to_string())
}

/// Writes every card of `input` (and the overview) into `dir`; returns the
/// cards, in order, and the number of files written.
pub fn write_cards(
    dir: &Path,
    input: &DepictInput<'_>,
    params: &DepictParams,
    opts: CardOptions,
) -> Result<(Vec<Card>, usize), SimError> {
    write_cards_with(dir, input, params, opts, None)
}

/// [`write_cards`] with the physio numbers: one card per movement
/// ([`depict_movements`]) and the session's summary card, `summary.png`.
pub fn write_cards_with(
    dir: &Path,
    input: &DepictInput<'_>,
    params: &DepictParams,
    opts: CardOptions,
    physio: Option<&Physio>,
) -> Result<(Vec<Card>, usize), SimError> {
    std::fs::create_dir_all(dir).map_err(|e| SimError::io(dir.display(), &e))?;
    let cards = match physio {
        Some(p) => depict_movements(input, params, p),
        None => depict(input, params),
    };
    let summary =
        physio.map(|p| summarize_session(p, input.frames, input.fps_milli, input.time, None, None));
    let ov = overview(input);
    let thumbs = input.thumbs;
    let mut files = 0;
    let mut scratch = Vec::new();
    let mut sheets: Vec<(String, Sheet<'_>)> = cards
        .iter()
        .enumerate()
        .map(|(i, c)| (format!("card-{:02}", i + 1), Sheet::Card(c)))
        .collect();
    sheets.push(("overview".to_string(), Sheet::Overview(&ov)));
    if let Some(s) = &summary {
        sheets.push(("summary".to_string(), Sheet::Summary(s)));
    }
    for (name, sheet) in sheets {
        let path = dir.join(format!("{name}.png"));
        let png = to_png(&layout(sheet, &Profile::png(), thumbs), thumbs)
            .map_err(|e| raster_err(&path, e))?;
        write_bytes(&path, &png)?;
        files += 1;
        if opts.eink {
            let path = dir.join(format!("{name}-eink.png"));
            let f = eink_frame(
                &layout(sheet, &Profile::eink(800, 600), thumbs),
                thumbs,
                false,
            )
            .map_err(|e| raster_err(&path, e))?;
            write_eink_png(&f, &path, &mut scratch)?;
            let path = dir.join(format!("{name}-eink-vector.png"));
            let list = to_vector(&layout(sheet, &Profile::vector(), None));
            let mut f = EinkFrame::new(Size {
                width: 800,
                height: 600,
            });
            draw_vector(&list, &mut f);
            write_eink_png(&f, &path, &mut scratch)?;
            files += 2;
        }
        if opts.print {
            let path = dir.join(format!("{name}-print.png"));
            let r = print_raster(
                &layout(sheet, &Profile::print(PRINT_DOTS_58MM), thumbs),
                thumbs,
            )
            .map_err(|e| raster_err(&path, e))?;
            write_print_png(&r, &path)?;
            files += 1;
        }
    }
    Ok((cards, files))
}

fn write_print_png(r: &PrintRaster, path: &Path) -> Result<(), SimError> {
    let mut px = Vec::with_capacity(r.width() as usize * r.height() as usize);
    for y in 0..r.height() {
        for x in 0..r.width() {
            px.push(if r.get(x, y) { 0 } else { 255 });
        }
    }
    write_grey_png(path, &px, r.width(), r.height())
}

/// A card's entry in `report.json`: its sub-action, file and arrows in
/// input pixels (`factor` = input pixels per working pixel) with the speed
/// along them in input pixels per second.
pub fn card_json(card: &Card, index: usize, factor: usize) -> CardJson {
    let k = factor.max(1) as f64 / f64::from(COORD_ONE);
    CardJson {
        segments: card.segments.clone(),
        file: format!("card-{:02}.png", index + 1),
        arrows: card
            .arrows
            .iter()
            .map(|a| ArrowJson {
                part: a.part.name().to_string(),
                points: a
                    .points
                    .iter()
                    .map(|p| [f64::from(p.x) * k, f64::from(p.y) * k])
                    .collect(),
                speed: a.speed.iter().map(|&v| f64::from(v) * k).collect(),
            })
            .collect(),
        notes: card.notes.clone(),
    }
}

/// The (proximal, distal) joint names of `part`; index 1 is the person's
/// left, 2 the right.
pub fn part_joints(part: Part) -> (&'static str, &'static str) {
    match part {
        Part::Head => ("neck", "head_top"),
        Part::Torso => ("neck", "pelvis"),
        Part::UpperArm1 => ("shoulder_l", "elbow_l"),
        Part::UpperArm2 => ("shoulder_r", "elbow_r"),
        Part::LowerArm1 => ("elbow_l", "wrist_l"),
        Part::LowerArm2 => ("elbow_r", "wrist_r"),
        Part::UpperLeg1 => ("hip_l", "knee_l"),
        Part::UpperLeg2 => ("hip_r", "knee_r"),
        Part::LowerLeg1 => ("knee_l", "ankle_l"),
        Part::LowerLeg2 => ("knee_r", "ankle_r"),
    }
}

/// The distal joint of `part`.
pub fn distal_joint(part: Part) -> &'static str {
    part_joints(part).1
}

/// Part tracks from truth joints (input pixels → Q4 working pixels at
/// `factor` input pixels per working pixel); a part is `None` where either
/// joint is.
pub fn tracks_from_truth(truth: &Truth, factor: usize) -> Vec<FrameTrack> {
    let q = f64::from(COORD_ONE) / factor.max(1) as f64;
    let at = |name: &str, t: usize| -> Option<Pt> {
        let p = (*truth.joint(name)?.get(t)?)?;
        Some(Pt::new(
            (p[0] * q).round() as i32,
            (p[1] * q).round() as i32,
        ))
    };
    (0..truth.frames)
        .map(|t| {
            let mut f: FrameTrack = [None; 10];
            for part in Part::ALL {
                let (a, b) = part_joints(part);
                f[part.index()] = at(a, t).zip(at(b, t));
            }
            f
        })
        .collect()
}

/// The truth's sub-actions as half-open segments.
pub fn truth_segments(truth: &Truth) -> Vec<Segment> {
    kinogram::pipeline::segment::segments_from_boundaries(&truth.boundaries, truth.frames)
}

/// A [`ClipMotion`] over per-frame person masks (bit-packed), with no flow:
/// the ghost outlines of cards made from truth.
#[derive(Debug, Clone)]
pub struct MaskMotion {
    width: usize,
    height: usize,
    bits: Vec<Vec<u64>>,
}

impl MaskMotion {
    /// Masks of `masks` (`width × height` bytes each, non-zero = person).
    pub fn new(width: usize, height: usize, masks: &[Vec<u8>]) -> Self {
        let bits = masks
            .iter()
            .map(|m| {
                let mut b = vec![0u64; (width * height).div_ceil(64)];
                for (i, &v) in m.iter().enumerate().take(width * height) {
                    if v != 0 {
                        b[i / 64] |= 1 << (i % 64);
                    }
                }
                b
            })
            .collect();
        Self {
            width,
            height,
            bits,
        }
    }

    /// The patient masks of every frame of `scene`.
    pub fn from_scene(scene: &SyntheticScene) -> Self {
        let t = scene.truth();
        let (w, h) = (t.width as usize, t.height as usize);
        let mut buf = vec![0u8; w * h];
        let masks: Vec<Vec<u8>> = (0..scene.frame_count())
            .map(|i| {
                scene.render_mask(i, &mut buf);
                buf.clone()
            })
            .collect();
        Self::new(w, h, &masks)
    }
}

impl ClipMotion for MaskMotion {
    fn frames(&self) -> usize {
        self.bits.len()
    }

    fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn flow(&self, _t: usize, _p: Pt) -> Pt {
        Pt::default()
    }

    fn has_flow(&self) -> bool {
        false
    }

    fn g_plane(&self, t: usize, out: &mut [u16]) {
        // Only what the depiction needs is modelled: 0 on the person,
        // the largest value elsewhere.
        for (i, o) in out.iter_mut().enumerate() {
            let on = self
                .bits
                .get(t)
                .is_some_and(|b| b.get(i / 64).is_some_and(|w| w >> (i % 64) & 1 == 1));
            *o = if on { 0 } else { u16::MAX };
        }
    }

    fn is_foreground(&self, t: usize, x: usize, y: usize) -> bool {
        if x >= self.width || y >= self.height {
            return false;
        }
        let i = y * self.width + x;
        self.bits
            .get(t)
            .is_some_and(|b| b[i / 64] >> (i % 64) & 1 == 1)
    }
}

/// Cards of a synthetic clip from its truth: exact part tracks, the
/// patient mask for the ghost outlines, thumbnails of the rendered frames;
/// writes every rendering into `dir` and returns the number of files.
pub fn write_truth_cards(
    scene: &SyntheticScene,
    motion: &MaskMotion,
    dir: &Path,
) -> Result<usize, SimError> {
    let mut src = scene.clone();
    write_cards_from_truth(&mut src, scene.truth(), Some(motion), dir, "synthetic clip")
}

/// Cards of any clip with a `truth.json` (its joints as the part tracks,
/// its boundaries as the sub-actions), thumbnails from the clip's frames,
/// ghost outlines from `motion` when given; every rendering into `dir`.
/// Returns the number of files written.
pub fn write_cards_from_truth<S: FrameSource<Error = SimError> + ?Sized>(
    src: &mut S,
    truth: &Truth,
    motion: Option<&dyn ClipMotion>,
    dir: &Path,
    time: &str,
) -> Result<usize, SimError> {
    let fmt = src.format();
    let (w, h) = (fmt.width as usize, fmt.height as usize);
    let down = Downscaler::new(w, h, w, h);
    let mut ring = ThumbRing::new(
        down.working_size(),
        &ThumbParams {
            max_frames: truth.frames,
            fps_milli: fmt.fps.millis(),
            ..ThumbParams::default()
        },
    );
    let mut buf = FrameBuf::new(fmt);
    let mut work = down.new_frame(true);
    let mut i = 0;
    while let Some(_info) = src.read_frame(&mut buf)? {
        down.downscale_mut(&buf, &mut work);
        ring.push(i, &work);
        i += 1;
    }
    let frames = truth.frames.min(i.max(1));
    let tracks = tracks_from_truth(truth, down.factor());
    let segs = kinogram::pipeline::segment::segments_from_boundaries(&truth.boundaries, frames);
    let input = DepictInput {
        frames,
        working: down.working_size(),
        fps_milli: fmt.fps.millis(),
        segments: &segs,
        tracks: &tracks,
        points: None,
        motion,
        thumbs: Some(&ring),
        time: Some(time),
        curve: None,
    };
    let (_, files) = write_cards(
        dir,
        &input,
        &DepictParams::default(),
        CardOptions {
            eink: true,
            print: true,
        },
    )?;
    Ok(files)
}

/// A real movement card for tests of the outputs (panel, printer): the
/// depiction of the default synthetic clip (arm raises, one repetition) from
/// its true tracks, the sub-action with the most arrows.
pub fn sample_card(time: Option<&str>) -> Result<Card, SimError> {
    let scene = SyntheticScene::new(&crate::synth::SynthOptions {
        reps: 1,
        ..crate::synth::SynthOptions::default()
    })?;
    let truth = scene.truth();
    let tracks = tracks_from_truth(truth, 1);
    let segments = truth_segments(truth);
    let input = DepictInput {
        frames: truth.frames,
        working: (truth.width as usize, truth.height as usize),
        fps_milli: scene.format().fps.millis(),
        segments: &segments,
        tracks: &tracks,
        points: None,
        motion: None,
        thumbs: None,
        time,
        curve: None,
    };
    depict(&input, &DepictParams::default())
        .into_iter()
        .max_by_key(|c| c.arrows.len())
        .ok_or_else(|| SimError::format("synthetic clip", "no card"))
}
