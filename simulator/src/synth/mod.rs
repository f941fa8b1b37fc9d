//! `synth`: synthetic exercise clips with exact ground truth.
//!
//! A [`SyntheticScene`] renders, frame by frame on demand, a clothed
//! articulated figure (8-head canon, about 76 % of the frame height) that
//! performs scripted exercises in a textured room, seen by an orthographic
//! camera from the front (the person's left appears on the image right) or
//! from the side. The joints come from a 3-D skeleton with constant bone
//! lengths (see `motion`), so the truth is analytic: it is computed at
//! construction, not measured from pixels.
//!
//! The figure wears a shirt with long sleeves, trousers and shoes, with skin
//! on the forearms, hands, neck and head; each body segment is a shaded
//! capsule with a fabric texture fixed to it (so optical flow has something
//! to follow on the body), drawn back to front by depth. The room is a
//! textured wall with tiles, posters and a clock over a plank floor; options
//! add noise, camera shake, sliding clutter and a therapist standing by.
//!
//! ```
//! use kinogram_hal::{FrameBuf, FrameSource};
//! use kinogram_sim::synth::{parse_exercises, SynthOptions, SyntheticScene};
//!
//! let opts = SynthOptions {
//!     exercises: parse_exercises("squat,arm-raise")?,
//!     reps: 1,
//!     width: 96,
//!     height: 72,
//!     ..SynthOptions::default()
//! };
//! let mut scene = SyntheticScene::new(&opts)?;
//! let mut frame = FrameBuf::new(scene.format());
//! let mut mask = vec![0u8; 96 * 72];
//! while let Some(info) = scene.read_frame(&mut frame)? {
//!     scene.render_mask(info.index as usize, &mut mask);
//! }
//! let truth = scene.truth();
//! assert_eq!(truth.frames, scene.frame_count());
//! assert_eq!(truth.boundaries.len(), 2 * 4); // out, hold, back, rest per rep
//! # Ok::<(), kinogram_sim::SimError>(())
//! ```
//!
//! # The script
//!
//! - With `lead_in > 0`: the empty room for `lead_in` s, then the person
//!   walks in from a random side to the centre (minimum-jerk, about 1 m/s at
//!   its peak, 2–4 s), then in front view turns to face the camera
//!   (0.8–1.0 s). Joints are `null` while out of the frame.
//! - A rest pause of 0.8–1.0 s.
//! - For each exercise, for each repetition: move out (rest → top), hold at
//!   the top (0.4–0.6 s; jumping-jack 0.4–0.45 s), move back, rest
//!   (0.6–1.0 s between repetitions, 1.0–1.4 s after the last one, which is
//!   also the pause between exercises and at the end of the clip). Moves
//!   take arm-raise 1.0–1.4 s, bicep-curl 0.8–1.1 s, squat 1.2–1.5 s,
//!   jumping-jack 0.6–0.75 s, knee-raise 0.8–1.1 s, side-bend 1.1–1.5 s, each
//!   drawn per phase from the seed; each repetition's amplitude varies by up
//!   to 8 %. Knee-raise and side-bend alternate sides, left first.
//! - Moves use the minimum-jerk profile, so velocity is zero at every phase
//!   start.
//!
//! # Boundaries
//!
//! `truth.boundaries` holds, for every phase start after the first phase,
//! the first frame `n` with `n / fps ≥` the phase start: the walk-in start,
//! the walk-in stop (= turn start in front view), the turn end, and every
//! move start (a reversal or the end of a pause) and pause start. Every
//! scripted phase lasts at least 0.4 s.
//!
//! # Coordinates
//!
//! Truth joints are pixels of the frame, x right, y down, pixel centres at
//! integer coordinates; a joint is `null` unless `0 ≤ x ≤ width − 1` and
//! `0 ≤ y ≤ height − 1`; coordinates are rounded to 1/1000 pixel. Camera
//! shake moves the joints with the image.

mod motion;
mod render;
mod rng;
#[cfg(test)]
mod tests;

use std::collections::BTreeMap;
use std::fmt;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::str::FromStr;

use kinogram::pipeline::image::luma_of;
use kinogram_hal::{ErrorType, Fps, FrameBuf, FrameFormat, FrameInfo, FrameSource, PixelFormat};

use crate::error::SimError;
use crate::truth::{Truth, JOINT_NAMES};
use crate::y4m::{Chroma, Y4mWriter};

use motion::{Pose, Script, Skeleton};
use render::{Background, Camera, Clutter, Fabric, Outfit, Prim};
use rng::SplitMix64;

/// Share of the frame height the standing person fills (crown to soles).
const FILL: f64 = 0.76;
/// Image y of the floor line under the feet, as a share of the height.
const GROUND: f64 = 0.95;
/// Smallest frame side we render.
const MIN_SIDE: u32 = 32;
/// Longest accepted lead-in, seconds.
const MAX_LEAD_IN: f64 = 600.0;

/// A scripted exercise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Exercise {
    /// Both arms raised sideways (shoulder abduction) to about 160°.
    ArmRaise,
    /// Both elbows flexed to about 145°, upper arms at the sides.
    BicepCurl,
    /// Deep squat with the arms reaching forward, feet planted.
    Squat,
    /// Arms to about 150° overhead and legs apart with a small hop.
    JumpingJack,
    /// One knee raised to hip height (about 90° hip flexion), alternating
    /// legs from rep to rep, left first.
    KneeRaise,
    /// Trunk bent sideways by about 30°, alternating sides, left first.
    SideBend,
}

impl Exercise {
    /// Every exercise, in the order of their names in [`Exercise::name`].
    pub const ALL: [Exercise; 6] = [
        Exercise::ArmRaise,
        Exercise::BicepCurl,
        Exercise::Squat,
        Exercise::JumpingJack,
        Exercise::KneeRaise,
        Exercise::SideBend,
    ];

    /// The option name: `arm-raise`, `bicep-curl`, `squat`, `jumping-jack`,
    /// `knee-raise` or `side-bend`.
    pub fn name(self) -> &'static str {
        match self {
            Exercise::ArmRaise => "arm-raise",
            Exercise::BicepCurl => "bicep-curl",
            Exercise::Squat => "squat",
            Exercise::JumpingJack => "jumping-jack",
            Exercise::KneeRaise => "knee-raise",
            Exercise::SideBend => "side-bend",
        }
    }
}

impl fmt::Display for Exercise {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Exercise {
    type Err = SimError;

    fn from_str(s: &str) -> Result<Self, SimError> {
        let s = s.trim();
        Exercise::ALL
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| {
                let valid: Vec<&str> = Exercise::ALL.iter().map(|e| e.name()).collect();
                SimError::format(
                    "exercise",
                    format!("unknown exercise {s:?}; valid: {}", valid.join(", ")),
                )
            })
    }
}

/// Parses a comma-separated list of exercise names, e.g. `squat,arm-raise`.
pub fn parse_exercises(list: &str) -> Result<Vec<Exercise>, SimError> {
    if list.trim().is_empty() {
        return Err(SimError::format("exercise", "the exercise list is empty"));
    }
    list.split(',').map(str::parse).collect()
}

/// Where the camera looks from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum View {
    /// The camera faces the patient; the patient's left is the image right.
    #[default]
    Front,
    /// Sagittal view: the patient faces image left or right.
    Side,
}

impl FromStr for View {
    type Err = SimError;

    fn from_str(s: &str) -> Result<Self, SimError> {
        match s.trim() {
            "front" => Ok(View::Front),
            "side" => Ok(View::Side),
            other => Err(SimError::format(
                "view",
                format!("unknown view {other:?}; valid: front, side"),
            )),
        }
    }
}

impl fmt::Display for View {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            View::Front => "front",
            View::Side => "side",
        })
    }
}

/// What to generate. [`SynthOptions::default`] is one arm-raise exercise of
/// 3 reps at 320×240, 25 fps, seed 0, no noise, no shake, front view.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthOptions {
    /// Exercises, played one after another with a pause between (default
    /// `[ArmRaise]`; must not be empty).
    pub exercises: Vec<Exercise>,
    /// Repetitions of each exercise (default 3; at least 1).
    pub reps: u32,
    /// Frame width in pixels (default 320; even, at least 32).
    pub width: u32,
    /// Frame height in pixels (default 240; even, at least 32).
    pub height: u32,
    /// Frame rate (default 25 fps).
    pub fps: Fps,
    /// Seed of every random choice: durations, amplitudes, colours, room.
    pub seed: u64,
    /// Standard deviation of Gaussian noise added to each RGB channel, in
    /// grey levels (default 0).
    pub noise: f64,
    /// Hand-held camera: the whole image (and the truth) moves smoothly by
    /// up to this many pixels in x and in y (default 0).
    pub shake: f64,
    /// Three balls and boxes slide across the wall behind the person
    /// (default off).
    pub clutter: bool,
    /// Front or side view (default front).
    pub view: View,
    /// Seconds of empty room before the person walks in; 0 (the default)
    /// starts with the person standing at the centre.
    pub lead_in: f64,
    /// People in the scene: 1, or 2 with a therapist standing at the side
    /// who moves only a little (not in the truth, not in the mask).
    pub people: u32,
}

impl Default for SynthOptions {
    fn default() -> Self {
        Self {
            exercises: vec![Exercise::ArmRaise],
            reps: 3,
            width: 320,
            height: 240,
            fps: Fps { num: 25, den: 1 },
            seed: 0,
            noise: 0.0,
            shake: 0.0,
            clutter: false,
            view: View::Front,
            lead_in: 0.0,
            people: 1,
        }
    }
}

impl SynthOptions {
    /// Checks every option; the error names the offending one.
    pub fn validate(&self) -> Result<(), SimError> {
        let (w, h) = (self.width, self.height);
        if w % 2 != 0 || h % 2 != 0 || w < MIN_SIDE || h < MIN_SIDE {
            return Err(SimError::format(
                "size",
                format!("{w}x{h}: width and height must be even and at least {MIN_SIDE}"),
            ));
        }
        if self.exercises.is_empty() {
            return Err(SimError::format("exercise", "the exercise list is empty"));
        }
        if self.reps == 0 {
            return Err(SimError::format("reps", "must be at least 1"));
        }
        if self.fps.num == 0 || self.fps.den == 0 {
            return Err(SimError::format("fps", "must be positive"));
        }
        if !(self.noise.is_finite() && self.noise >= 0.0) {
            return Err(SimError::format("noise", "must be a number ≥ 0"));
        }
        let max_shake = f64::from(w.min(h)) / 8.0;
        if !(self.shake.is_finite() && (0.0..=max_shake).contains(&self.shake)) {
            return Err(SimError::format(
                "shake",
                format!("must be between 0 and {max_shake} pixels"),
            ));
        }
        if !(self.lead_in.is_finite() && (0.0..=MAX_LEAD_IN).contains(&self.lead_in)) {
            return Err(SimError::format(
                "lead-in",
                format!("must be between 0 and {MAX_LEAD_IN} seconds"),
            ));
        }
        if !(1..=2).contains(&self.people) {
            return Err(SimError::format("people", "must be 1 or 2"));
        }
        Ok(())
    }
}

/// Smooth hand-held camera motion: a sum of three slow sinusoids per axis,
/// normalised so that each axis stays within `amp` pixels.
#[derive(Debug, Clone, PartialEq)]
struct Shake {
    amp: f64,
    /// Per axis: (frequency Hz, phase, weight).
    waves: [[(f64, f64, f64); 3]; 2],
}

impl Shake {
    fn new(amp: f64, seed: u64) -> Self {
        let mut rng = SplitMix64::stream(seed, 31);
        let mut wave = || {
            (
                rng.range(0.15, 1.2),
                rng.range(0.0, std::f64::consts::TAU),
                rng.range(0.3, 1.0),
            )
        };
        let waves = [[wave(), wave(), wave()], [wave(), wave(), wave()]];
        Self { amp, waves }
    }

    fn at(&self, t: f64) -> [f64; 2] {
        if self.amp == 0.0 {
            return [0.0, 0.0];
        }
        self.waves.map(|axis| {
            let total: f64 = axis.iter().map(|w| w.2).sum();
            let v: f64 = axis
                .iter()
                .map(|&(f, ph, wt)| wt * (std::f64::consts::TAU * f * t + ph).sin())
                .sum();
            self.amp * v / total
        })
    }
}

/// The therapist standing by: where, and how they sway.
#[derive(Debug, Clone, PartialEq)]
struct Bystander {
    x: f64,
    yaw: f64,
    outfit: Outfit,
    /// Phases of the slow sway and gesture waves.
    phases: [f64; 4],
}

impl Bystander {
    fn pose_at(&self, t: f64) -> Pose {
        let tau = std::f64::consts::TAU;
        let [a, b, c, d] = self.phases;
        let mut p = Pose::rest();
        p.x = self.x;
        p.z = -3.0;
        p.yaw = self.yaw + 0.05 * (tau * t / 6.3 + a).sin();
        p.lean = 0.03 * (tau * t / 5.3 + b).sin();
        p.tilt = 0.025 * (tau * t / 7.1 + c).sin();
        for (s, arm) in p.arms.iter_mut().enumerate() {
            let k = if s == 0 { 1.0 } else { 0.7 };
            arm.flex = 0.25 + 0.12 * k * (tau * t / 4.3 + d).sin();
            arm.bend = 0.9 + 0.2 * k * (tau * t / 3.7 + a + d).sin();
        }
        p
    }
}

/// What the patient does during one scripted sub-action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SubActionKind {
    /// Nobody in the room (the lead-in).
    Absent,
    /// Walking in from the side to the centre.
    WalkIn,
    /// Turning on the spot to face the camera.
    Turn,
    /// Holding still, at rest or at the top of a movement.
    Pause,
    /// Moving from rest to the top of the exercise.
    MoveOut,
    /// Moving from the top back to rest.
    MoveBack,
}

/// One scripted sub-action as a half-open frame range `[start, end)`.
/// The starts after the first are exactly `truth.boundaries`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SubAction {
    /// First frame.
    pub start: usize,
    /// One past the last frame.
    pub end: usize,
    /// What happens.
    pub kind: SubActionKind,
    /// The exercise of pauses and moves (`None` for the walk-in).
    pub exercise: Option<Exercise>,
    /// 0-based repetition within the exercise (0 outside exercises).
    pub rep: u32,
}

/// A synthetic exercise clip: a [`FrameSource`] of [`PixelFormat::LumaRgb8`]
/// frames rendered on demand, with its [`Truth`] and a patient mask.
#[derive(Debug, Clone)]
pub struct SyntheticScene {
    opts: SynthOptions,
    format: FrameFormat,
    script: Script,
    camera: Camera,
    background: Background,
    fabric: Fabric,
    clutter: Vec<Clutter>,
    patient: Outfit,
    bystander: Option<Bystander>,
    shake: Shake,
    truth: Truth,
    next: usize,
}

impl SyntheticScene {
    /// Validates `opts`, lays out the script, renders the room and computes
    /// the truth.
    pub fn new(opts: &SynthOptions) -> Result<Self, SimError> {
        opts.validate()?;
        let (w, h) = (opts.width as usize, opts.height as usize);
        let s = FILL * h as f64 / motion::STANDING_HEIGHT;
        let camera = Camera {
            s,
            cx: 0.5 * (w as f64 - 1.0),
            gy: GROUND * h as f64,
        };
        let mut rng = SplitMix64::stream(opts.seed, 1);
        let script = Script::new(
            &opts.exercises,
            opts.reps,
            opts.view,
            opts.lead_in,
            0.5 * w as f64 / s,
            &mut rng,
        );
        let patient = Outfit::patient(&mut rng);
        let bystander = (opts.people == 2).then(|| {
            let side = if rng.coin() { 1.0 } else { -1.0 };
            Bystander {
                x: side * 0.41 * w as f64 / s,
                yaw: -side * 0.45,
                outfit: Outfit::scrubs(&mut rng),
                phases: [0; 4].map(|_| rng.range(0.0, std::f64::consts::TAU)),
            }
        });
        let margin = opts.shake.ceil() as usize + 2;
        let background = Background::new(w, h, margin, &camera, opts.seed);
        let clutter = if opts.clutter {
            Clutter::scatter(w, &camera, opts.seed)
        } else {
            Vec::new()
        };
        let format = FrameFormat {
            width: opts.width,
            height: opts.height,
            pixel: PixelFormat::LumaRgb8,
            fps: opts.fps,
        };
        let mut scene = Self {
            opts: opts.clone(),
            format,
            script,
            camera,
            background,
            fabric: Fabric::new(opts.seed ^ 0xFAB),
            clutter,
            patient,
            bystander,
            shake: Shake::new(opts.shake, opts.seed),
            truth: Truth {
                kinogram_truth: 1,
                width: opts.width,
                height: opts.height,
                fps: f64::from(opts.fps.num) / f64::from(opts.fps.den),
                frames: 0,
                boundaries: Vec::new(),
                joints: BTreeMap::new(),
            },
            next: 0,
        };
        scene.truth = scene.compute_truth();
        Ok(scene)
    }

    /// Number of frames in the clip.
    pub fn frame_count(&self) -> usize {
        self.truth.frames
    }

    /// The ground truth: boundaries and all 15 joints per frame.
    pub fn truth(&self) -> &Truth {
        &self.truth
    }

    /// The scripted sub-actions, covering every frame in order; use them
    /// to score segmentation by kind, exercise and repetition.
    pub fn sub_actions(&self) -> Vec<SubAction> {
        let frames = self.frame_count();
        let mut out: Vec<SubAction> = Vec::new();
        for ph in &self.script.phases {
            let start = if out.is_empty() {
                0
            } else {
                self.frame_at_or_after(ph.start)
            };
            let (kind, exercise, rep) = match ph.act {
                motion::Act::Absent => (SubActionKind::Absent, None, 0),
                motion::Act::Walk { .. } => (SubActionKind::WalkIn, None, 0),
                motion::Act::Turn { .. } => (SubActionKind::Turn, None, 0),
                motion::Act::Hold { ex, rep, .. } => (SubActionKind::Pause, Some(ex), rep),
                motion::Act::Move { ex, rep, out, .. } => {
                    let kind = if out {
                        SubActionKind::MoveOut
                    } else {
                        SubActionKind::MoveBack
                    };
                    (kind, Some(ex), rep)
                }
            };
            if start >= frames || out.last().is_some_and(|l| l.start >= start) {
                continue;
            }
            if let Some(last) = out.last_mut() {
                last.end = start;
            }
            out.push(SubAction {
                start,
                end: frames,
                kind,
                exercise,
                rep,
            });
        }
        out
    }

    /// The options the scene was made with.
    pub fn options(&self) -> &SynthOptions {
        &self.opts
    }

    /// Time of frame `index` in seconds.
    fn time(&self, index: usize) -> f64 {
        index as f64 * f64::from(self.opts.fps.den) / f64::from(self.opts.fps.num)
    }

    /// First frame whose time is at or after `t` seconds.
    fn frame_at_or_after(&self, t: f64) -> usize {
        let f = t * f64::from(self.opts.fps.num) / f64::from(self.opts.fps.den);
        (f - 1e-9).ceil().max(0.0) as usize
    }

    fn patient_at(&self, t: f64) -> Option<Skeleton> {
        self.script.pose_at(t).map(|p| Skeleton::new(&p))
    }

    fn compute_truth(&self) -> Truth {
        let frames = self.frame_at_or_after(self.script.end);
        let mut boundaries: Vec<usize> = Vec::new();
        for ph in self.script.phases.iter().skip(1) {
            let b = self.frame_at_or_after(ph.start);
            if b > 0 && b < frames && boundaries.last().is_none_or(|&l| l < b) {
                boundaries.push(b);
            }
        }
        let (w, h) = (f64::from(self.opts.width), f64::from(self.opts.height));
        let mut tracks: Vec<Vec<Option<[f64; 2]>>> =
            (0..15).map(|_| Vec::with_capacity(frames)).collect();
        for n in 0..frames {
            let t = self.time(n);
            let shake = self.shake.at(t);
            let sk = self.patient_at(t);
            for (k, track) in tracks.iter_mut().enumerate() {
                let p = sk.map(|sk| self.camera.project(sk.joints[k], shake).map(round_milli));
                track.push(p.filter(|p| {
                    (0.0..=w - 1.0).contains(&p[0]) && (0.0..=h - 1.0).contains(&p[1])
                }));
            }
        }
        Truth {
            kinogram_truth: 1,
            width: self.opts.width,
            height: self.opts.height,
            fps: f64::from(self.opts.fps.num) / f64::from(self.opts.fps.den),
            frames,
            boundaries,
            joints: JOINT_NAMES
                .iter()
                .zip(tracks)
                .map(|(name, track)| (name.to_string(), track))
                .collect(),
        }
    }

    /// The patient's capsules at time `t` (empty while absent).
    fn patient_prims(&self, t: f64, shake: [f64; 2], out: &mut Vec<Prim>) {
        if let Some(sk) = self.patient_at(t) {
            render::figure_prims(&sk, &self.patient, &self.camera, shake, out);
        }
    }

    /// Renders frame `index` (any order) into `buf`, which must have been
    /// made for [`FrameSource::format`].
    pub fn render_frame(&self, index: usize, buf: &mut FrameBuf) -> Result<(), SimError> {
        let (w, h) = (self.opts.width as usize, self.opts.height as usize);
        if buf.width() != self.opts.width || buf.height() != self.opts.height || !buf.has_rgb() {
            return Err(SimError::format(
                "synth",
                format!(
                    "frame buffer is {}x{}{}, the scene renders {w}x{h} RGB",
                    buf.width(),
                    buf.height(),
                    if buf.has_rgb() { "" } else { " grey" }
                ),
            ));
        }
        let t = self.time(index);
        let shake = self.shake.at(t);
        let rgb = &mut buf.rgb;
        self.background.blit(rgb, w, h, shake);
        for c in &self.clutter {
            c.draw(rgb, [w, h], t, shake, &self.fabric);
        }
        let mut prims = Vec::with_capacity(64);
        let cam = &self.camera;
        if let Some(by) = &self.bystander {
            let sk = Skeleton::new(&by.pose_at(t));
            self.shadow(rgb, &sk, shake);
            render::figure_prims(&sk, &by.outfit, cam, shake, &mut prims);
        }
        if let Some(sk) = self.patient_at(t) {
            self.shadow(rgb, &sk, shake);
        }
        self.patient_prims(t, shake, &mut prims);
        prims.sort_by(|a, b| a.depth.total_cmp(&b.depth));
        for p in &prims {
            render::draw_rgb(rgb, w, h, p, &self.fabric);
        }
        if self.opts.noise > 0.0 {
            let sigma = self.opts.noise as f32;
            let mut g = SplitMix64::stream(self.opts.seed ^ 0x006E_6F69_7365, index as u64);
            for v in rgb.iter_mut() {
                let n = f32::from(*v) + sigma * g.normal_fast();
                *v = (n + 0.5).clamp(0.0, 255.0) as u8;
            }
        }
        for (l, p) in buf.luma.iter_mut().zip(buf.rgb.chunks_exact(3)) {
            *l = luma_of(p[0], p[1], p[2]);
        }
        Ok(())
    }

    /// A soft contact shadow under the figure's feet.
    fn shadow(&self, rgb: &mut [u8], sk: &Skeleton, shake: [f64; 2]) {
        let (w, h) = (self.opts.width as usize, self.opts.height as usize);
        let al = motion::joint::leg(0)[2];
        let ar = motion::joint::leg(1)[2];
        let mid = motion::scale(motion::add(sk.joints[al], sk.joints[ar]), 0.5);
        let spread = (sk.joints[al][0] - sk.joints[ar][0]).abs();
        let c = self.camera.project([mid[0], 0.0, 0.0], shake);
        let s = self.camera.s;
        render::shadow(rgb, w, h, c, (1.3 + 0.5 * spread) * s, 0.28 * s);
    }

    /// Fills `out` (`width × height` bytes, row-major) with the patient's
    /// silhouette at frame `index`: 255 on the patient, 0 elsewhere (also on
    /// the therapist and the clutter). A shorter `out` is only cleared.
    pub fn render_mask(&self, index: usize, out: &mut [u8]) {
        out.fill(0);
        let (w, h) = (self.opts.width as usize, self.opts.height as usize);
        if out.len() < w * h {
            return;
        }
        let t = self.time(index);
        let mut prims = Vec::with_capacity(32);
        self.patient_prims(t, self.shake.at(t), &mut prims);
        for p in &prims {
            render::draw_mask(out, w, h, p);
        }
    }
}

impl ErrorType for SyntheticScene {
    type Error = SimError;
}

impl FrameSource for SyntheticScene {
    fn format(&self) -> FrameFormat {
        self.format
    }

    fn read_frame(&mut self, buf: &mut FrameBuf) -> Result<Option<FrameInfo>, SimError> {
        let n = self.next;
        if n >= self.frame_count() {
            return Ok(None);
        }
        self.render_frame(n, buf)?;
        self.next += 1;
        Ok(Some(FrameInfo {
            index: n as u64,
            timestamp_us: self.opts.fps.frame_time_us(n as u64),
        }))
    }
}

/// Rounds a truth coordinate to 1/1000 pixel, which keeps `truth.json`
/// short without losing anything a test could measure.
fn round_milli(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// Maps an I/O error on `p` to a [`SimError`].
fn io(p: &Path) -> impl Fn(std::io::Error) -> SimError + '_ {
    move |e| SimError::io(p.display(), &e)
}

/// Writes the clip of `opts` as a C444 Y4M to `clip`, its truth JSON to
/// `truth`, and optionally the patient mask as a `Cmono` Y4M to `mask`.
pub fn write_clip(
    opts: &SynthOptions,
    clip: &Path,
    truth: &Path,
    mask: Option<&Path>,
) -> Result<(), SimError> {
    let mut scene = SyntheticScene::new(opts)?;
    let fmt = scene.format();
    let create = |p: &Path| {
        File::create(p)
            .map(BufWriter::new)
            .map_err(|e| SimError::io(p.display(), &e))
    };
    let mut video = Y4mWriter::new(create(clip)?, fmt.width, fmt.height, fmt.fps, Chroma::C444)
        .map_err(io(clip))?;
    let mut mask_out = match mask {
        Some(p) => Some((
            Y4mWriter::new(create(p)?, fmt.width, fmt.height, fmt.fps, Chroma::Mono)
                .map_err(io(p))?,
            p,
        )),
        None => None,
    };
    let mut frame = FrameBuf::new(fmt);
    let mut mask_buf = FrameBuf::new(FrameFormat {
        pixel: PixelFormat::Gray8,
        ..fmt
    });
    while let Some(info) = scene.read_frame(&mut frame)? {
        video.write_frame(&frame).map_err(io(clip))?;
        if let Some((writer, p)) = &mut mask_out {
            scene.render_mask(info.index as usize, &mut mask_buf.luma);
            writer.write_frame(&mask_buf).map_err(io(p))?;
        }
    }
    video.finish().map_err(io(clip))?;
    if let Some((writer, p)) = mask_out {
        writer.finish().map_err(io(p))?;
    }
    let json = serde_json::to_string_pretty(scene.truth())
        .map_err(|e| SimError::format(truth.display(), format!("cannot encode truth: {e}")))?;
    std::fs::write(truth, json + "\n").map_err(|e| SimError::io(truth.display(), &e))?;
    Ok(())
}
