//! A patient card held up to the camera: a [`FrameSource`] wrapper that
//! composites a white card with a QR symbol into the frames of another
//! source for a few seconds (`kinogram-sim device --qr CODE@TIME`), and the
//! card renderer the decode-rate test and the benchmark use (issue 11,
//! items 1 and 7).
//!
//! # The card
//!
//! The geometry of [`kinogram::patient`]'s module doc: an A5 card (148 ×
//! 210 mm) held in portrait, the QR symbol 126 mm wide with an 11 mm white
//! margin, and the code printed below it (drawn as glyph-like blocks).
//! Symbols are made by the `qrcode` crate: a patient code as version 1 at
//! level H (ten alphanumeric characters); any other text (a foreign QR) in
//! the smallest version that holds it, scaled to the same 126 mm.
//!
//! # Rendering
//!
//! A [`CardPose`] places the card: its centre in pixels, its scale (from a
//! distance, the camera's 66° field of view and the frame's width), a roll
//! in the image plane and a yaw/pitch out of it. The card is a plane seen
//! by a pinhole camera: a card point `u` (mm from the card's centre) lands
//! at `c + A·u / (1 + p·u)` with `A` = scale · rotation(roll) ·
//! diag(cos yaw, cos pitch) and `p` = (sin yaw, sin pitch) / distance. Each
//! pixel averages 4 × 4 samples mapped back through the inverse, so edges
//! are anti-aliased as a sensor integrates them; the paper is lit
//! unevenly (a 10 % gradient across the card). A sensor's pixel area is not
//! a camera's whole blur: lens, cross-talk and demosaicing spread a point
//! further, so the composite is blurred by a Gaussian of
//! [`LENS_PSF_SIGMA_PX`] = 0.5 px before the noise (contrast left at the
//! Nyquist frequency ≈ 0.19, webcam-class; without it the scene was
//! sharper than any camera and 1.5 px modules read too easily). Motion
//! blur is left out: a card held still sways a few cm/s, a fifth of a
//! pixel in a 20 ms exposure at 2 m. [`PatientCard::draw`] then
//! adds Gaussian noise of the given σ to every RGB channel of the pixels the
//! card covers — the noise model of `kinogram-sim synth --noise`, so a card
//! over a synthetic clip made with the same σ is as noisy as the room
//! around it — and recomputes luma from RGB as the pipeline does. A grey
//! frame gets luma only.
//!
//! # `--qr CODE@TIME`
//!
//! From `TIME` seconds, for [`SHOW_S`] seconds, the card is held at
//! [`HELD_DISTANCE_M`] in front of the camera, a little off centre, rolled
//! a few degrees and swaying slowly (as a hand holds it).

use kinogram::patient::{module_px, CAMERA_HFOV_DEG, CARD_QR_MM};
use kinogram::pipeline::image::luma_of;
use kinogram::pipeline::rng::{SplitMix64, GOLDEN};
use kinogram_hal::error::ErrorType;
use kinogram_hal::{FrameBuf, FrameFormat, FrameInfo, FrameSource};
use qrcode::{EcLevel, QrCode, Version};

use crate::error::SimError;

/// Card width, mm (A5).
pub const CARD_W_MM: f64 = 148.0;
/// Card height, mm (A5).
pub const CARD_H_MM: f64 = 210.0;
/// White margin around the QR symbol, mm.
pub const CARD_MARGIN_MM: f64 = (CARD_W_MM - CARD_QR_MM) / 2.0;
/// How long `--qr` shows the card, seconds.
pub const SHOW_S: f64 = 3.0;
/// How far from the camera `--qr` holds the card, m.
pub const HELD_DISTANCE_M: f64 = 0.45;

/// Noise on the card of `device --qr`, grey levels (`--noise 4`).
pub const DEVICE_CARD_SIGMA: f64 = 4.0;

const PAPER: [f64; 3] = [236.0, 236.0, 230.0];
const INK: [f64; 3] = [28.0, 28.0, 34.0];
const SUB: usize = 4;

/// Where a card is in the frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CardPose {
    /// The card's centre, pixels.
    pub center: [f64; 2],
    /// Pixels per millimetre at the card's centre.
    pub scale: f64,
    /// Rotation in the image plane, radians (clockwise on screen).
    pub roll: f64,
    /// Rotation about the card's vertical axis, radians.
    pub yaw: f64,
    /// Rotation about the card's horizontal axis, radians.
    pub pitch: f64,
    /// Distance from the camera, mm (sets the perspective).
    pub distance_mm: f64,
}

impl CardPose {
    /// A card at `distance_m` before a camera `frame_width` pixels wide
    /// (66° field of view), centred at `center`, not rotated.
    pub fn at_distance(frame_width: u32, distance_m: f64, center: [f64; 2]) -> Self {
        // module_px is the size of a 126/21 mm module.
        let scale = module_px(frame_width, distance_m) * 21.0 / CARD_QR_MM;
        Self {
            center,
            scale,
            roll: 0.0,
            yaw: 0.0,
            pitch: 0.0,
            distance_mm: distance_m * 1000.0,
        }
    }

    /// The focal length in pixels of a camera `frame_width` wide.
    pub fn focal_px(frame_width: u32) -> f64 {
        f64::from(frame_width) / (2.0 * (CAMERA_HFOV_DEG.to_radians() / 2.0).tan())
    }

    fn matrix(&self) -> ([[f64; 2]; 2], [f64; 2]) {
        let (s, c) = self.roll.sin_cos();
        let (cy, cp) = (self.yaw.cos(), self.pitch.cos());
        let a = [
            [self.scale * c * cy, -self.scale * s * cp],
            [self.scale * s * cy, self.scale * c * cp],
        ];
        let d = self.distance_mm.max(1.0);
        (a, [self.yaw.sin() / d, self.pitch.sin() / d])
    }

    /// Card point `u` (mm from its centre) to pixels.
    pub fn forward(&self, u: [f64; 2]) -> [f64; 2] {
        let (a, p) = self.matrix();
        let w = 1.0 + p[0] * u[0] + p[1] * u[1];
        [
            self.center[0] + (a[0][0] * u[0] + a[0][1] * u[1]) / w,
            self.center[1] + (a[1][0] * u[0] + a[1][1] * u[1]) / w,
        ]
    }

    /// Pixel `q` back to the card point it shows.
    fn inverse(a: &[[f64; 2]; 2], p: &[f64; 2], center: [f64; 2], q: [f64; 2]) -> [f64; 2] {
        let d = [q[0] - center[0], q[1] - center[1]];
        // (A − d pᵀ) u = d
        let m = [
            [a[0][0] - d[0] * p[0], a[0][1] - d[0] * p[1]],
            [a[1][0] - d[1] * p[0], a[1][1] - d[1] * p[1]],
        ];
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        if det.abs() < 1e-12 {
            return [f64::INFINITY; 2];
        }
        [
            (m[1][1] * d[0] - m[0][1] * d[1]) / det,
            (-m[1][0] * d[0] + m[0][0] * d[1]) / det,
        ]
    }
}

/// A patient card (or a card with any other QR text), ready to draw.
#[derive(Debug, Clone)]
pub struct PatientCard {
    text: String,
    modules: Vec<bool>,
    n: usize,
}

impl PatientCard {
    /// Encodes `text`: version 1 at level H when it fits (every patient
    /// code does), otherwise the smallest symbol at level M.
    pub fn new(text: &str) -> Result<Self, SimError> {
        let code = QrCode::with_version(text, Version::Normal(1), EcLevel::H)
            .or_else(|_| QrCode::with_error_correction_level(text, EcLevel::M))
            .map_err(|e| SimError::format("--qr", format!("cannot encode '{text}': {e}")))?;
        let n = code.width();
        let modules = code
            .to_colors()
            .into_iter()
            .map(|c| c == qrcode::Color::Dark)
            .collect();
        Ok(Self {
            text: text.to_string(),
            modules,
            n,
        })
    }

    /// Modules across the symbol.
    pub fn modules(&self) -> usize {
        self.n
    }

    /// What the card's symbol says.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Paper (1.0) or ink (0.0) at card point `u`, mm from the top-left.
    fn reflectance(&self, ux: f64, uy: f64) -> f64 {
        let qm = CARD_QR_MM / self.n as f64;
        let (qx, qy) = ((ux - CARD_MARGIN_MM) / qm, (uy - CARD_MARGIN_MM) / qm);
        if qx >= 0.0 && qy >= 0.0 && qx < self.n as f64 && qy < self.n as f64 {
            let (i, j) = (qx as usize, qy as usize);
            return if self.modules[j * self.n + i] {
                0.0
            } else {
                1.0
            };
        }
        // The code in print under the symbol: 7 × 10 mm cells of 5 × 7
        // blocks, each glyph's blocks from its character.
        let top = CARD_MARGIN_MM + CARD_QR_MM + 12.0;
        let left = CARD_MARGIN_MM;
        if uy >= top && uy < top + 10.0 && ux >= left {
            let k = ((ux - left) / 7.0) as usize;
            if let Some(ch) = self.text.as_bytes().get(k) {
                let gx = (((ux - left) - 7.0 * k as f64) / 7.0 * 6.0) as u32;
                let gy = ((uy - top) / 10.0 * 8.0) as u32;
                if gx < 5 && gy < 7 {
                    let bits = u64::from(*ch).wrapping_mul(GOLDEN) >> 29;
                    return if (bits >> (gy * 5 + gx)) & 1 == 1 {
                        0.15
                    } else {
                        1.0
                    };
                }
            }
        }
        1.0
    }

    /// Draws the card at `pose` into `buf` (RGB and luma, or luma alone for
    /// a grey frame): composites it, blurs the card's region with the
    /// camera's [`LENS_PSF_SIGMA_PX`] point spread, then adds noise of
    /// `sigma` grey levels to the pixels the card covers, from `seed`.
    pub fn draw(&self, pose: &CardPose, buf: &mut FrameBuf, sigma: f64, seed: u64) {
        let (w, h) = (buf.width() as usize, buf.height() as usize);
        let (hw, hh) = (CARD_W_MM / 2.0, CARD_H_MM / 2.0);
        let corners = [[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]].map(|u| pose.forward(u));
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for c in corners {
            x0 = x0.min(c[0]);
            y0 = y0.min(c[1]);
            x1 = x1.max(c[0]);
            y1 = y1.max(c[1]);
        }
        // The card's bounding box, grown by the blur kernel's reach.
        let r = PSF_RADIUS as f64;
        let clamp = |v: f64, hi: usize| (v.max(0.0) as usize).min(hi);
        let (x0, y0) = (clamp(x0.floor() - r, w), clamp(y0.floor() - r, h));
        let (x1, y1) = (clamp(x1.ceil() + 1.0 + r, w), clamp(y1.ceil() + 1.0 + r, h));
        if x0 >= x1 || y0 >= y1 {
            return;
        }
        let (bw, bh) = (x1 - x0, y1 - y0);
        let (a, p) = pose.matrix();
        let rgb = buf.has_rgb();
        let channels = if rgb { 3 } else { 1 };
        // The sharp composite (card over the frame), then the blurred one.
        let mut sharp = vec![0f64; bw * bh * channels];
        let mut covered = vec![false; bw * bh];
        for y in y0..y1 {
            for x in x0..x1 {
                let mut cover = 0usize;
                let mut refl = 0.0;
                for sy in 0..SUB {
                    for sx in 0..SUB {
                        let q = [
                            x as f64 + (sx as f64 + 0.5) / SUB as f64,
                            y as f64 + (sy as f64 + 0.5) / SUB as f64,
                        ];
                        let u = CardPose::inverse(&a, &p, pose.center, q);
                        if u[0].abs() <= hw && u[1].abs() <= hh {
                            cover += 1;
                            let (ux, uy) = (u[0] + hw, u[1] + hh);
                            // Uneven light: 10 % darker at the card's right.
                            let light = 1.0 - 0.1 * ux / CARD_W_MM;
                            refl += light * self.reflectance(ux, uy);
                        }
                    }
                }
                let i = y * w + x;
                let j = (y - y0) * bw + (x - x0);
                covered[j] = cover > 0;
                let k = cover as f64 / (SUB * SUB) as f64;
                let r = if cover > 0 { refl / cover as f64 } else { 0.0 };
                for c in 0..channels {
                    let (ink, paper, old) = if rgb {
                        (INK[c], PAPER[c], f64::from(buf.rgb[3 * i + c]))
                    } else {
                        (INK[1], PAPER[1], f64::from(buf.luma[i]))
                    };
                    let card = ink + r * (paper - ink);
                    sharp[j * channels + c] = k * card + (1.0 - k) * old;
                }
            }
        }
        let blurred = blur(&sharp, bw, bh, channels);
        let mut rng = Rng(SplitMix64::new(seed ^ 0x5152_4341_5244));
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y * w + x;
                let j = (y - y0) * bw + (x - x0);
                // Noise where the card is; the frame's own pixels keep theirs.
                let noise = if covered[j] { sigma } else { 0.0 };
                if rgb {
                    let mut px = [0u8; 3];
                    for (c, v) in px.iter_mut().enumerate() {
                        let value = blurred[j * 3 + c] + noise * rng.normal();
                        *v = (value + 0.5).clamp(0.0, 255.0) as u8;
                    }
                    buf.rgb[3 * i..3 * i + 3].copy_from_slice(&px);
                    buf.luma[i] = luma_of(px[0], px[1], px[2]);
                } else {
                    let value = blurred[j] + noise * rng.normal();
                    buf.luma[i] = (value + 0.5).clamp(0.0, 255.0) as u8;
                }
            }
        }
    }
}

/// The camera's point spread on top of the pixel's own area, pixels (σ of
/// a Gaussian): lens, sensor cross-talk and demosaicing. With the pixel box
/// the contrast left at the Nyquist frequency is 0.64 · e^(−2π²σ²/4) ≈ 0.19,
/// about what a webcam-class camera keeps (see the module doc).
pub const LENS_PSF_SIGMA_PX: f64 = 0.5;
/// Reach of the blur kernel, pixels (4σ).
const PSF_RADIUS: usize = 2;

/// `img` (`w × h`, `channels` interleaved) blurred by a separable Gaussian
/// of σ = [`LENS_PSF_SIGMA_PX`], edges clamped.
fn blur(img: &[f64], w: usize, h: usize, channels: usize) -> Vec<f64> {
    let mut k = [0f64; 2 * PSF_RADIUS + 1];
    for (i, v) in k.iter_mut().enumerate() {
        let d = i as f64 - PSF_RADIUS as f64;
        *v = (-d * d / (2.0 * LENS_PSF_SIGMA_PX * LENS_PSF_SIGMA_PX)).exp();
    }
    let sum: f64 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= sum);
    let pass = |src: &[f64], horizontal: bool| -> Vec<f64> {
        let mut out = vec![0f64; src.len()];
        for y in 0..h {
            for x in 0..w {
                for c in 0..channels {
                    let mut acc = 0.0;
                    for (t, kv) in k.iter().enumerate() {
                        let off = t as isize - PSF_RADIUS as isize;
                        let (sx, sy) = if horizontal {
                            ((x as isize + off).clamp(0, w as isize - 1) as usize, y)
                        } else {
                            (x, (y as isize + off).clamp(0, h as isize - 1) as usize)
                        };
                        acc += kv * src[(sy * w + sx) * channels + c];
                    }
                    out[(y * w + x) * channels + c] = acc;
                }
            }
        }
        out
    };
    pass(&pass(img, true), false)
}

/// SplitMix64 with the synthesiser's approximate normal (Irwin–Hall of
/// four 16-bit uniforms).
struct Rng(SplitMix64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0.next_u64()
    }

    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        let v = self.next();
        let s = (v & 0xFFFF) + ((v >> 16) & 0xFFFF) + ((v >> 32) & 0xFFFF) + (v >> 48);
        (s as f64 - 131_070.0) * (1.732_050_8 / 65_536.0)
    }
}

/// A random hand-held pose: a card at `distance_m` before a camera
/// `width × height`, anywhere its whole symbol stays in the frame (when the
/// frame is big enough), rolled up to ±15°, turned up to ±20° and tilted
/// up to ±15° out of the image plane.
pub fn random_pose(width: u32, height: u32, distance_m: f64, seed: u64) -> CardPose {
    let mut rng = Rng(SplitMix64::new(
        seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0x706F_7365,
    ));
    let mut pose = CardPose::at_distance(width, distance_m, [0.0, 0.0]);
    // Keep the symbol (the card's upper 148 mm) inside the frame.
    let half = 0.5 * CARD_W_MM * pose.scale * 1.2;
    let span = |len: u32| {
        let len = f64::from(len);
        if 2.0 * half < len {
            (half, len - half)
        } else {
            (len / 2.0, len / 2.0)
        }
    };
    let (xs, ys) = (span(width), span(height));
    let card_up = (CARD_H_MM / 2.0 - CARD_W_MM / 2.0) * pose.scale;
    pose.center = [
        xs.0 + rng.unit() * (xs.1 - xs.0),
        ys.0 + rng.unit() * (ys.1 - ys.0) + card_up,
    ];
    pose.roll = (rng.unit() * 2.0 - 1.0) * 15f64.to_radians();
    pose.yaw = (rng.unit() * 2.0 - 1.0) * 20f64.to_radians();
    pose.pitch = (rng.unit() * 2.0 - 1.0) * 15f64.to_radians();
    pose
}

/// One card shown by [`QrScene`].
#[derive(Debug, Clone)]
pub struct QrShow {
    /// The card.
    pub card: PatientCard,
    /// From this time on, µs (on the frames' clock).
    pub from_us: u64,
    /// For this long, µs.
    pub for_us: u64,
}

impl QrShow {
    /// Parses `CODE@TIME` (seconds): the card shows `CODE` from `TIME` for
    /// [`SHOW_S`] seconds. `CODE` is any text (a foreign QR too).
    pub fn parse(spec: &str) -> Result<Self, SimError> {
        let (code, time) = spec
            .rsplit_once('@')
            .ok_or_else(|| SimError::format("--qr", format!("'{spec}' is not CODE@TIME")))?;
        let t: f64 = time
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite() && *t >= 0.0)
            .ok_or_else(|| {
                SimError::format("--qr", format!("'{time}' is not a time in seconds"))
            })?;
        if code.is_empty() {
            return Err(SimError::format("--qr", "the code is empty"));
        }
        Ok(Self {
            card: PatientCard::new(code)?,
            from_us: (t * 1e6) as u64,
            for_us: (SHOW_S * 1e6) as u64,
        })
    }
}

/// A frame source with patient cards held up in front of it; see the module
/// doc.
#[derive(Debug)]
pub struct QrScene<S> {
    inner: S,
    shows: Vec<QrShow>,
    sigma: f64,
}

impl<S: FrameSource> QrScene<S> {
    /// Shows `shows` over `inner`'s frames, with card noise `sigma` (that of
    /// the clip, for a synthetic one).
    pub fn new(inner: S, shows: Vec<QrShow>, sigma: f64) -> Self {
        Self {
            inner,
            shows,
            sigma,
        }
    }

    /// `inner` with the cards of `--qr` specs (`CODE@TIME`, see
    /// [`QrShow::parse`]), with [`DEVICE_CARD_SIGMA`] noise on the card.
    pub fn from_specs(inner: S, specs: &[String]) -> Result<Self, SimError> {
        let shows = specs
            .iter()
            .map(|s| QrShow::parse(s))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self::new(inner, shows, DEVICE_CARD_SIGMA))
    }

    /// The pose of a card shown since `t_s` seconds, in a frame of `fmt`.
    fn held_pose(fmt: FrameFormat, t_s: f64, seed: u64) -> CardPose {
        let (w, h) = (f64::from(fmt.width), f64::from(fmt.height));
        let mut pose = CardPose::at_distance(fmt.width, HELD_DISTANCE_M, [0.0, 0.0]);
        let phase = (seed % 628) as f64 / 100.0;
        let card_up = (CARD_H_MM / 2.0 - CARD_W_MM / 2.0) * pose.scale;
        pose.center = [
            w * 0.45 + 3.0 * (1.3 * t_s + phase).sin(),
            h * 0.5 + card_up + 2.0 * (0.9 * t_s + phase).cos(),
        ];
        pose.roll = (4.0 + 2.0 * (0.7 * t_s + phase).sin()).to_radians();
        pose.yaw = 10f64.to_radians();
        pose.pitch = (-8f64).to_radians();
        pose
    }
}

impl<S: FrameSource> ErrorType for QrScene<S> {
    type Error = S::Error;
}

impl<S: FrameSource> FrameSource for QrScene<S> {
    fn format(&self) -> FrameFormat {
        self.inner.format()
    }

    fn read_frame(&mut self, buf: &mut FrameBuf) -> Result<Option<FrameInfo>, S::Error> {
        let info = self.inner.read_frame(buf)?;
        if let Some(info) = info {
            let fmt = self.inner.format();
            for (k, s) in self.shows.iter().enumerate() {
                let t = info.timestamp_us;
                if t >= s.from_us && t < s.from_us.saturating_add(s.for_us) {
                    let since = (t - s.from_us) as f64 / 1e6;
                    let pose = Self::held_pose(fmt, since, k as u64 * 97 + 13);
                    s.card
                        .draw(&pose, buf, self.sigma, info.index ^ (k as u64) << 32);
                }
            }
        }
        Ok(info)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinogram::patient::{LumaPlane, PatientCode, QrReader, Seen};
    use kinogram_hal::{Fps, PixelFormat};

    fn blank(w: u32, h: u32) -> FrameBuf {
        let mut b = FrameBuf::new(FrameFormat {
            width: w,
            height: h,
            pixel: PixelFormat::LumaRgb8,
            fps: Fps::new(25, 1).unwrap(),
        });
        b.rgb.fill(120);
        b.luma.fill(120);
        b
    }

    fn plane(b: &FrameBuf) -> LumaPlane<'_> {
        LumaPlane {
            width: b.width() as usize,
            height: b.height() as usize,
            stride: b.width() as usize,
            bytes: &b.luma,
        }
    }

    fn read(buf: &FrameBuf) -> Seen {
        let mut r = QrReader::new(buf.width() as usize);
        r.read(&LumaPlane {
            width: buf.width() as usize,
            height: buf.height() as usize,
            stride: buf.width() as usize,
            bytes: &buf.luma,
        })
    }

    #[test]
    fn pose_inverse_undoes_forward() {
        let mut pose = CardPose::at_distance(640, 0.8, [300.0, 200.0]);
        pose.roll = 0.2;
        pose.yaw = 0.3;
        pose.pitch = -0.2;
        let (a, p) = pose.matrix();
        for u in [[0.0, 0.0], [50.0, -70.0], [-74.0, 105.0]] {
            let q = pose.forward(u);
            let back = CardPose::inverse(&a, &p, pose.center, q);
            assert!((back[0] - u[0]).abs() < 1e-6 && (back[1] - u[1]).abs() < 1e-6);
        }
    }

    #[test]
    fn a_drawn_card_reads_back() {
        let code = PatientCode::from_number(123_456).unwrap();
        let card = PatientCard::new(code.as_str()).unwrap();
        assert_eq!(card.modules(), 21);
        let mut buf = blank(640, 480);
        let mut pose = CardPose::at_distance(640, 0.6, [320.0, 260.0]);
        pose.roll = 0.1;
        pose.yaw = 0.2;
        card.draw(&pose, &mut buf, 4.0, 1);
        assert_eq!(read(&buf), Seen::Code(code));
    }

    #[test]
    fn small_modules_read_by_the_grid_fit() {
        // 1280 × 720 at 2 m and 640 × 480 at 1.5 m: 2.96 and 1.97 px a
        // module, turned and tilted, σ = 4.
        for (w, h, d, n) in [(1280u32, 720u32, 2.0, 4242u32), (640, 480, 1.5, 99)] {
            let code = PatientCode::from_number(n).unwrap();
            let card = PatientCard::new(code.as_str()).unwrap();
            let mut buf = blank(w, h);
            let mut pose = CardPose::at_distance(w, d, [w as f64 * 0.4, h as f64 * 0.55]);
            pose.roll = 0.15;
            pose.yaw = -0.25;
            pose.pitch = 0.15;
            card.draw(&pose, &mut buf, 4.0, 7);
            let mut r = QrReader::new(w as usize);
            assert_eq!(r.read(&plane(&buf)), Seen::Code(code), "{w}x{h} {d} m");
            assert!(r.last_attempt().by_grid);
        }
    }

    #[test]
    fn the_lens_blurs_an_edge_over_two_pixels() {
        // A card edge on a dark frame: the pixel just outside the card is
        // lifted by the point spread, the one two pixels further is not.
        let card = PatientCard::new("KG-0000012").unwrap();
        let mut buf = blank(200, 200);
        buf.luma.fill(0);
        buf.rgb.fill(0);
        let mut pose = CardPose::at_distance(200, 1.0, [100.0, 100.0]);
        pose.scale = 0.5;
        card.draw(&pose, &mut buf, 0.0, 1);
        // The card spans x = 100 ± 37: its left edge at 63.
        let row = 100 * 200;
        assert!(buf.luma[row + 62] > 10, "{}", buf.luma[row + 62]);
        assert!(buf.luma[row + 62] < buf.luma[row + 64]);
        assert_eq!(buf.luma[row + 59], 0);
    }

    #[test]
    fn a_foreign_card_is_foreign() {
        let card = PatientCard::new("https://example.org/ticket/42").unwrap();
        let mut buf = blank(640, 480);
        let pose = CardPose::at_distance(640, 0.5, [320.0, 280.0]);
        card.draw(&pose, &mut buf, 0.0, 1);
        assert_eq!(read(&buf), Seen::Foreign);
    }

    #[test]
    fn card_watch_reads_keeps_and_forgets() {
        use kinogram::patient::{CardEvent, CardWatch, ATTEMPT_INTERVAL_US, PATIENT_TIMEOUT_US};
        let code = PatientCode::from_number(77).unwrap();
        let card = PatientCard::new(code.as_str()).unwrap();
        let empty = blank(640, 480);
        let mut shown = empty.clone();
        card.draw(
            &CardPose::at_distance(640, 0.6, [300.0, 260.0]),
            &mut shown,
            2.0,
            3,
        );
        let mut w = CardWatch::new(640);
        assert_eq!(w.idle_frame(0, &plane(&shown)), Some(CardEvent::Read(code)));
        // The same card again: nothing new; an attempt not yet due: nothing.
        let t = ATTEMPT_INTERVAL_US;
        assert_eq!(w.idle_frame(t, &plane(&shown)), None);
        assert_eq!(w.idle_frame(t + 1, &plane(&empty)), None);
        assert_eq!((w.patient(), w.note()), (Some(code), None));
        // A cancelled recording keeps it with a fresh timeout.
        w.cancel_session(t + PATIENT_TIMEOUT_US / 2);
        assert_eq!(w.idle_frame(t + PATIENT_TIMEOUT_US, &plane(&empty)), None);
        let late = t + PATIENT_TIMEOUT_US / 2 + PATIENT_TIMEOUT_US;
        assert_eq!(
            w.idle_frame(late, &plane(&empty)),
            Some(CardEvent::Expired(code))
        );
        assert_eq!(w.patient(), None);
        // A foreign card: the note, once.
        let foreign = PatientCard::new("WIFI:S:clinic;T:WPA;P:secret;;").unwrap();
        let mut f = empty.clone();
        foreign.draw(
            &CardPose::at_distance(640, 0.5, [320.0, 280.0]),
            &mut f,
            0.0,
            1,
        );
        let t = late + ATTEMPT_INTERVAL_US;
        assert_eq!(w.idle_frame(t, &plane(&f)), Some(CardEvent::NotRecognised));
        assert_eq!(w.idle_frame(t + ATTEMPT_INTERVAL_US, &plane(&f)), None);
        assert_eq!(w.note(), Some(kinogram::patient::NOTE_NOT_RECOGNISED));
        w.end_session();
        assert_eq!((w.patient(), w.note()), (None, None));
    }

    #[test]
    fn qr_spec_parses() {
        let s = QrShow::parse("KG-0000012@2.5").unwrap();
        assert_eq!((s.from_us, s.card.text()), (2_500_000, "KG-0000012"));
        assert!(QrShow::parse("KG-0000012").is_err());
        assert!(QrShow::parse("@3").is_err());
        assert!(QrShow::parse("X@-1").is_err());
    }
}
