//! Foreground: the object foreground map of Lu & Jiang and the term `g` of
//! the trajectory energy (eq. in §2.2.2: "g is the Gaussian filtered
//! distance transform of the object foreground map"), for a fixed camera at
//! a physio station.
//!
//! # What it does
//!
//! [`Foreground::step`] takes one [`WorkingFrame`] and writes a
//! [`ForegroundFrame`]: a 0 / 1 mask at working resolution, its bounding box
//! and area, and `g` (chamfer 3-4 distance to the nearest foreground pixel,
//! 0 inside, smoothed by separable `[1 4 6 4 1]/16` passes to σ ≈
//! √`blur_passes` px; computed at half resolution and bilinearly enlarged,
//! which is a quarter of the work and within a pixel of the full-resolution
//! transform — `g` is smooth by construction). It works in **one pass, causally**: every frame is segmented from the
//! model learned so far and then refines it; nothing of the clip is kept.
//!
//! # Method
//!
//! Two models, per pixel and per colour:
//!
//! 1. **Per-pixel background** (`bg`, RGB) with a *learned* flag. Learned
//!    either while the device is idle ([`Foreground::learn_idle`]: every
//!    pixel at once) or from the clip itself: a pixel becomes learned when
//!    its colour has held for `stable_frames` updates (each frame updates
//!    alternate rows, so 8 frames by default), it lies outside the
//!    foreground grown by `guard_radius`, and the colour models do not call
//!    it foreground (so the still torso is never learned as wall). A learned
//!    pixel then follows slow light changes by an approximate running median
//!    (±1 per channel per update) while it is background, and a global gain
//!    (Q8, frame over model on learned background) absorbs fast dimming. It
//!    is foreground when its L1 RGB distance to `gain · bg` exceeds
//!    `match_distance`, unless it is a *shadow*: darker by a ratio of at
//!    least `shadow_min_q8` with the same chromaticity (L1 of `c / Σc`, a
//!    chroma-normalised distance that discounts pure brightness drops).
//! 2. **Colour models**, GrabCut-style but causal: 4096-bin RGB histograms
//!    (4 bits per channel) for the background, one per horizontal band
//!    (`bands`, because a room's colours change mostly with height: wall,
//!    dado, floor), and one for the foreground. On the first frame the
//!    background bands are seeded from the side and top strips (every
//!    shared clip has the person in frame 0, so there is no idle frame to
//!    learn from); afterwards they take every pixel outside the guarded
//!    mask, and the foreground histogram takes the mask, with 4× weight on
//!    pixels with motion evidence. They decay by halving. A pixel whose
//!    background is not learned is foreground when its colour is more
//!    likely under the foreground model (mixed half and half with a uniform
//!    one, so colours new to the room count as foreground) than under its
//!    band and the two neighbouring bands, **and** no learned background
//!    within `explain_reach` pixels left or right in its row matches it
//!    (shadow allowed) — this removes contact shadows and the wall between
//!    the legs without a per-pixel model there.
//!
//! Then spatial regularisation: opening (radius `open_radius`) and closing
//! (`close_radius`) with O(1)-per-pixel running counts, 4-connected
//! components, keeping the *followed* component among those with motion
//! evidence in the last `motion_memory` frames (any component during the
//! first `boot_frames`) and the big parts of the same body above or below
//! it, and filling holes up to `max_hole_permille` of the frame inside its
//! box. Motion evidence is a learned pixel that differs, or an unlearned
//! foreground pixel whose colour just changed. The followed component is
//! chosen by [`crate::pipeline::follow::Follower`]: the person whose pixels
//! changed most (luma frame differences over `diff_luma`) in the first
//! seconds, so a therapist standing by (who barely moves) is dropped even
//! when larger; [`Foreground::second_person_seen`] tells whether one was
//! there.
//!
//! Bad input: a frame whose mean luma is at most `dark_luma` or at least
//! `bright_luma` gives an empty mask ([`FrameStatus::TooDark`] /
//! [`FrameStatus::TooBright`]) and leaves the model untouched; when more
//! than `restart_share_q8` of the learned background differs after the
//! gain (lights switched, camera bumped), the model restarts from that
//! frame ([`FrameStatus::Restarted`]). An empty scene gives an empty mask
//! once the boot phase is over (nothing moves), and at once after
//! [`Foreground::learn_idle`]. A grey source (no RGB plane) uses luma for
//! all three channels and discounts only soft shadows (≥ 75 % brightness).
//!
//! # State and bytes
//!
//! Per recorded frame (what the recorder keeps, DESIGN.md "Per-frame
//! state"): the [`BBox`] (4 × u16 = 8 B), the area (u32, 4 B) and the mask
//! at half resolution bit-packed by [`ForegroundFrame::pack_half`]
//! (`ceil(w/2) · ceil(h/2) / 8` B): **2 412 B at 320×240**, 1 812 B at
//! 320×180. `g` is recomputed from that mask when needed (chamfer + blur,
//! well under a millisecond); it is not stored.
//!
//! Model state between frames (once, not per frame; [`Foreground::model_bytes`]):
//! `bg` and the stable colour `cand` (3 B / px each), the run length, the
//! learned flag and the motion age (1 B / px each) = 9 B / px, plus the
//! histograms ((bands + 1) · 4096 · 4 B = 144 KiB for 8 bands): 819 KiB at
//! 320×240. Scratch, also allocated once in [`Foreground::new`]: about
//! 30 B / px (planes, labels, flood-fill stack and component list), 2.2 MiB
//! at 320×240; the [`ForegroundFrame`] holds 3 B / px. Nothing is allocated
//! in [`Foreground::step`] or [`Foreground::learn_idle`].
//!
//! # Measured (branch `fg`, synthetic clips from branch `synth` 283a7ff)
//!
//! `cargo test --release -p kinogram-sim --test foreground -- --nocapture`:
//! mean per-frame IoU against the exact masks **0.912** on the default
//! synthetic clip (arm-raise ×3, 320×240, 317 frames, clip-only: no idle
//! frame; worst frame 0.76, the first, before anything is learned) and
//! **0.915** with `noise: 4.0`; **0.09** on DAVIS `dance-twirl` (the camera
//! pans, so no pixel keeps its background: learned pixels keep differing,
//! the model restarts once, and the colour models alone first pick a
//! spectator, later only the dancer's dark lower body). Not gated (`--
//! --ignored`): seed 1 0.906, seed 2 0.859, two people 0.918, clutter
//! 0.881, shake 2 px 0.907, 2 s lead-in 0.791 (without `learn_idle` the
//! empty room's posters are taken for a person until the boot phase ends).
//!
//! `cargo bench -p kinogram --bench background`: 2.8 ms per 320×240 frame
//! on the shared 2-core development machine (`perf stat`: 0.94 CPUs used),
//! over the 1 ms aim: per-pixel classification 26 %, model update 25 %,
//! morphology 21 %, labelling 9 %, `g` 12 %. The way down is bit-packed
//! morphology and labelling, and the colour tests only inside the box of
//! the unlearned and differing pixels.
//!
//! Weak spots: a static object next to the person with colours found
//! nowhere else in its band (a poster behind the shoulder) stays
//! foreground until something reveals it; a body part coloured like the
//! wall beside it (skin on a beige wall, black trousers on a dark floor) is
//! lost; fast motion blur (jumping-jack arms) is missed; a panning camera
//! defeats the per-pixel model.

mod distance;
mod regularise;

pub use distance::{
    binomial_blur, chamfer34, g_from_half, g_from_half_within, g_half, Roi, G_EMPTY,
};
pub use regularise::{fill_holes, keep_components, morph, Component, Labeller};

use super::follow::{FollowParams, Follower};
use super::image::WorkingFrame;

/// Bits per channel of the colour histograms (4 → 16 levels, 4096 bins).
const QBITS: u32 = 4;
/// Bins of one colour histogram (also the classical detector's part
/// colours, [`super::classical::colour`]).
pub(crate) const BINS: usize = 1 << (3 * QBITS);

/// Tuning of [`Foreground`]. Distances are L1 over R, G, B in grey levels;
/// ratios are Q8 (256 = 1.0) unless named otherwise.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ForegroundParams {
    /// A learned background pixel matches when the L1 RGB distance is at
    /// most this (default 40).
    pub match_distance: u16,
    /// Darker than the background by a brightness ratio of at least this
    /// (Q8, default 160 ≈ 0.63) with the same chromaticity counts as shadow.
    pub shadow_min_q8: u16,
    /// Chromaticity tolerance of a shadow (Q8 of the L1 chromaticity
    /// distance, default 16 ≈ 0.06).
    pub shadow_chroma_q8: u16,
    /// L1 distance under which a pixel "keeps its colour" (default 30).
    pub stable_distance: u16,
    /// Updates (every second frame: each frame learns on alternate rows) a
    /// colour must hold outside the foreground before it becomes the
    /// learned background of that pixel (default 4, i.e. 8 frames).
    pub stable_frames: u8,
    /// Horizontal bands of the background colour model (default 8; ≥ 1).
    pub bands: usize,
    /// Width of the side strips seeding the background colours on the first
    /// frame, in 1/256 of the width (default 26 ≈ 10 %); the top strip is
    /// half as tall, in the same unit of the height.
    pub seed_strip_q8: u16,
    /// A pixel of unknown background is foreground when its colour is more
    /// likely under the foreground model than this ratio (Q4, 16 = 1.0)
    /// times the background model of its band (default 16).
    pub colour_ratio_q4: u32,
    /// A pixel of unknown background whose colour matches (shadow allowed)
    /// the learned background at most this many pixels to its left or right
    /// is background (default 8).
    pub explain_reach: usize,
    /// Opening radius in pixels (removes speckles; default 1).
    pub open_radius: usize,
    /// Closing radius in pixels (bridges gaps; default 1).
    pub close_radius: usize,
    /// Components smaller than this share of the frame are dropped (per
    /// mille, default 3).
    pub min_area_permille: u32,
    /// Other components are kept as parts of the body when at least this
    /// share of the largest (Q8, default 32 = 1/8), at least half inside its
    /// columns, and within [`Self::part_gap_q8`] above or below it.
    pub part_share_q8: u32,
    /// Vertical gap allowed between a part and the largest component, in
    /// 1/256 of the height (default 16 ≈ 6 %).
    pub part_gap_q8: u16,
    /// Holes up to this share of the frame are filled (per mille, default 20).
    pub max_hole_permille: u32,
    /// Frames after a (re)start during which components without motion are
    /// kept (default 75, 3 s at 25 fps); later, a component must have moved
    /// within [`Self::motion_memory`] frames.
    pub boot_frames: u32,
    /// Frames a pixel's motion evidence stays valid (default 250, ≤ 255).
    pub motion_memory: u8,
    /// Margin around the foreground where nothing is learned (default 2 px).
    pub guard_radius: usize,
    /// Mean luma at or below this: "too dark", empty mask (default 12).
    pub dark_luma: u8,
    /// Mean luma at or above this: "washed out", empty mask (default 243).
    pub bright_luma: u8,
    /// When more than this share (Q8) of the learned background differs
    /// after gain compensation, the scene changed and the model restarts
    /// (default 140 ≈ 55 %).
    pub restart_share_q8: u32,
    /// Smoothing of the distance transform as full-resolution passes of the
    /// `[1 4 6 4 1]/16` blur (σ = √passes px; default 4). It runs at half
    /// resolution, as `ceil(passes / 4)` passes there.
    pub blur_passes: u32,
    /// A pixel whose working luma changed by more than this since the
    /// previous frame is *moving*: the motion that chooses the person to
    /// follow ([`crate::pipeline::follow`]; default 20).
    pub diff_luma: u8,
    /// How the person to follow is chosen.
    pub follow: FollowParams,
}

impl Default for ForegroundParams {
    fn default() -> Self {
        Self {
            match_distance: 40,
            shadow_min_q8: 160,
            shadow_chroma_q8: 16,
            stable_distance: 30,
            stable_frames: 4,
            bands: 8,
            seed_strip_q8: 26,
            colour_ratio_q4: 16,
            explain_reach: 8,
            open_radius: 1,
            close_radius: 1,
            min_area_permille: 3,
            part_share_q8: 32,
            part_gap_q8: 16,
            max_hole_permille: 20,
            boot_frames: 75,
            motion_memory: 250,
            guard_radius: 2,
            dark_luma: 12,
            bright_luma: 243,
            restart_share_q8: 140,
            blur_passes: 4,
            diff_luma: 20,
            follow: FollowParams::default(),
        }
    }
}

/// How a frame was handled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrameStatus {
    /// Segmented normally.
    #[default]
    Ok,
    /// Mean luma at or below [`ForegroundParams::dark_luma`]: empty mask,
    /// model untouched.
    TooDark,
    /// Mean luma at or above [`ForegroundParams::bright_luma`]: empty mask,
    /// model untouched.
    TooBright,
    /// Most of the learned background changed at once (camera moved, lights
    /// switched): the model restarted from this frame.
    Restarted,
}

/// Axis-aligned box, `x0..x1 × y0..y1` (end exclusive), working pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BBox {
    /// First column.
    pub x0: u16,
    /// First row.
    pub y0: u16,
    /// One past the last column.
    pub x1: u16,
    /// One past the last row.
    pub y1: u16,
}

/// The foreground of one frame, at working resolution.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ForegroundFrame {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// 1 on the person, 0 elsewhere, row-major.
    pub mask: Vec<u8>,
    /// §2.2.2's `g`: the chamfer 3-4 distance to the nearest foreground pixel
    /// (3 per pixel step, 0 inside), blurred (see [`g_half`]); [`G_EMPTY`]
    /// everywhere when the mask is empty.
    pub g: Vec<u16>,
    /// Bounding box of the mask, `None` when empty.
    pub bbox: Option<BBox>,
    /// Pixels in the mask.
    pub area: u32,
    /// How the frame was handled.
    pub status: FrameStatus,
}

impl ForegroundFrame {
    /// An empty result for `width × height` frames.
    pub fn new(width: usize, height: usize) -> Self {
        let n = width * height;
        Self {
            width,
            height,
            mask: vec![0; n],
            g: vec![G_EMPTY; n],
            bbox: None,
            area: 0,
            status: FrameStatus::Ok,
        }
    }

    /// Bytes of [`Self::pack_half`] for `width × height` frames: one bit per
    /// 2×2 block, rows of `ceil(width/2)` bits packed back to back.
    pub fn packed_len(width: usize, height: usize) -> usize {
        (width.div_ceil(2) * height.div_ceil(2)).div_ceil(8)
    }

    /// The mask at half resolution (a block is set when any of its pixels
    /// is), bit-packed LSB first into `out` (at least [`Self::packed_len`]
    /// bytes): the per-frame record's low-resolution mask.
    pub fn pack_half(&self, out: &mut [u8]) {
        let (w, h) = (self.width, self.height);
        let (hw, hh) = (w.div_ceil(2), h.div_ceil(2));
        out[..Self::packed_len(w, h)].fill(0);
        for by in 0..hh {
            for bx in 0..hw {
                let mut set = false;
                for y in 2 * by..(2 * by + 2).min(h) {
                    for x in 2 * bx..(2 * bx + 2).min(w) {
                        set |= self.mask[y * w + x] != 0;
                    }
                }
                if set {
                    let bit = by * hw + bx;
                    out[bit / 8] |= 1 << (bit % 8);
                }
            }
        }
    }

    fn clear(&mut self, status: FrameStatus) {
        self.mask.fill(0);
        self.g.fill(G_EMPTY);
        self.bbox = None;
        self.area = 0;
        self.status = status;
    }
}

/// The background / foreground model of a fixed camera; see the module doc.
#[derive(Debug, Clone)]
pub struct Foreground {
    p: ForegroundParams,
    w: usize,
    h: usize,
    /// Learned background colour, RGB per pixel.
    bg: Vec<u8>,
    /// Current stable colour, RGB per pixel.
    cand: Vec<u8>,
    /// Frames `cand` has held (saturating).
    run: Vec<u8>,
    /// 1 where `bg` is learned.
    known: Vec<u8>,
    /// Frames since the pixel last showed motion evidence (saturating).
    motion_age: Vec<u8>,
    /// Background colour histograms, one per band.
    hist_bg: Vec<u32>,
    band_total: Vec<u64>,
    /// Foreground colour histogram.
    hist_fg: Vec<u32>,
    fg_total: u64,
    /// Scratch planes.
    rgb: Vec<u8>,
    raw: Vec<u8>,
    /// 1 where the colour models alone say foreground.
    colour_fg: Vec<u8>,
    evidence: Vec<u8>,
    recent: Vec<u8>,
    guard: Vec<u8>,
    tmp: Vec<u8>,
    cols: Vec<u16>,
    zeros: Vec<u8>,
    dist_tmp: Vec<u16>,
    /// Half-resolution mask for `g`.
    hmask: Vec<u8>,
    hdist: Vec<u16>,
    /// Column of the nearest learned pixel to the right, per pixel.
    right_known: Vec<u16>,
    lab: Labeller,
    /// The previous frame's working luma (frame differences).
    prev_luma: Vec<u8>,
    prev_valid: bool,
    follower: Follower,
    /// Frames since the model (re)started.
    frames: u32,
    started: bool,
    idle_learned: bool,
    /// The current frame came without colour.
    grey: bool,
}

/// The histogram bin of an RGB colour, `0..BINS`.
#[inline]
pub(crate) fn quant(r: u8, g: u8, b: u8) -> usize {
    let s = 8 - QBITS;
    (usize::from(r >> s) << (2 * QBITS)) | (usize::from(g >> s) << QBITS) | usize::from(b >> s)
}

#[inline]
fn l1(a: &[u8], b: &[u8]) -> u32 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| u32::from(x.abs_diff(y)))
        .sum()
}

/// One approximate-median step of `m` toward `v`.
#[inline]
fn step_toward(m: &mut u8, v: u8) {
    // Branch-free: +1 when below, −1 when above; never overflows.
    *m = (*m + u8::from(v > *m)) - u8::from(v < *m);
}

impl Foreground {
    /// A model for `width × height` working frames; every buffer is
    /// allocated here, none in [`Self::step`] or [`Self::learn_idle`].
    pub fn new(width: usize, height: usize, params: ForegroundParams) -> Self {
        let n = width * height;
        let bands = params.bands.max(1);
        Self {
            p: ForegroundParams { bands, ..params },
            w: width,
            h: height,
            bg: vec![0; 3 * n],
            cand: vec![0; 3 * n],
            run: vec![0; n],
            known: vec![0; n],
            motion_age: vec![u8::MAX; n],
            hist_bg: vec![0; bands * BINS],
            band_total: vec![0; bands],
            hist_fg: vec![0; BINS],
            fg_total: 0,
            rgb: vec![0; 3 * n],
            raw: vec![0; n],
            colour_fg: vec![0; n],
            evidence: vec![0; n],
            recent: vec![0; n],
            guard: vec![0; n],
            tmp: vec![0; n],
            cols: vec![0; width],
            zeros: vec![0; n],
            dist_tmp: vec![0; width.div_ceil(2) * height.div_ceil(2)],
            hmask: vec![0; width.div_ceil(2) * height.div_ceil(2)],
            hdist: vec![0; width.div_ceil(2) * height.div_ceil(2)],
            right_known: vec![u16::MAX; n],
            lab: Labeller::new(width, height),
            prev_luma: vec![0; n],
            prev_valid: false,
            follower: Follower::new(params.follow),
            frames: 0,
            started: false,
            idle_learned: false,
            grey: false,
        }
    }

    /// Working `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.w, self.h)
    }

    /// Bytes of model state kept between frames (not per recorded frame).
    pub fn model_bytes(&self) -> usize {
        let n = self.w * self.h;
        // bg + cand (3 each), run, known, motion_age; histograms of u32.
        9 * n + 4 * (self.hist_bg.len() + self.hist_fg.len()) + 8 * self.band_total.len()
    }

    /// Heap bytes of every buffer: model state plus scratch.
    pub fn heap_bytes(&self) -> usize {
        let b = |v: &Vec<u8>| v.capacity();
        let w = |v: &Vec<u16>| 2 * v.capacity();
        b(&self.bg)
            + b(&self.cand)
            + b(&self.run)
            + b(&self.known)
            + b(&self.motion_age)
            + 4 * (self.hist_bg.capacity() + self.hist_fg.capacity())
            + 8 * self.band_total.capacity()
            + b(&self.rgb)
            + b(&self.raw)
            + b(&self.colour_fg)
            + b(&self.evidence)
            + b(&self.recent)
            + b(&self.guard)
            + b(&self.tmp)
            + w(&self.cols)
            + b(&self.zeros)
            + w(&self.dist_tmp)
            + b(&self.hmask)
            + w(&self.hdist)
            + w(&self.right_known)
            + self.lab.heap_bytes()
            + b(&self.prev_luma)
    }

    /// Starts a new choice of the person to follow (a new recording).
    pub fn reset_follow(&mut self) {
        self.follower.reset();
    }

    /// Whether a second person was seen beside the followed one since the
    /// last [`Self::reset_follow`].
    pub fn second_person_seen(&self) -> bool {
        self.follower.second_person_seen()
    }

    /// The follower's state (for inspection and tests).
    pub fn follower(&self) -> &Follower {
        &self.follower
    }

    /// Whether the background at pixel `(x, y)` has been learned.
    pub fn is_known(&self, x: usize, y: usize) -> bool {
        self.known[y * self.w + x] != 0
    }

    fn band_of(&self, y: usize) -> usize {
        y * self.p.bands / self.h.max(1)
    }

    /// Copies the frame's colour (or its luma as grey) into `self.rgb` and
    /// returns its mean luma.
    fn load(&mut self, frame: &WorkingFrame) -> u32 {
        let n = self.w * self.h;
        let luma = &frame.luma.data()[..n];
        self.grey = frame.rgb.is_none();
        match frame.rgb.as_ref() {
            Some(rgb) => self.rgb.copy_from_slice(&rgb.data()[..3 * n]),
            None => {
                for (px, &y) in self.rgb.chunks_exact_mut(3).zip(luma) {
                    px.fill(y);
                }
            }
        }
        let sum: u64 = luma.iter().map(|&v| u64::from(v)).sum();
        u32::try_from(sum / u64::try_from(n.max(1)).unwrap_or(1)).unwrap_or(u32::MAX)
    }

    fn add_bg_sample(&mut self, y: usize, q: usize, weight: u32) {
        let b = self.band_of(y);
        self.hist_bg[b * BINS + q] += weight;
        self.band_total[b] += u64::from(weight);
    }

    /// Halves histograms that hold more than a few frames' worth of samples,
    /// so the colour models follow slow changes.
    fn decay(&mut self) {
        let n = u64::try_from(self.w * self.h).unwrap_or(u64::MAX);
        let band_cap = 16 * n / u64::try_from(self.p.bands).unwrap_or(1) + 1024;
        for b in 0..self.p.bands {
            if self.band_total[b] > band_cap {
                let mut t = 0u64;
                for v in &mut self.hist_bg[b * BINS..(b + 1) * BINS] {
                    *v >>= 1;
                    t += u64::from(*v);
                }
                self.band_total[b] = t;
            }
        }
        if self.fg_total > 16 * n + 1024 {
            let mut t = 0u64;
            for v in &mut self.hist_fg {
                *v >>= 1;
                t += u64::from(*v);
            }
            self.fg_total = t;
        }
    }

    /// (Re)starts the clip-only model on the current frame: nothing learned,
    /// background colours seeded from the side and top strips.
    fn restart(&mut self) {
        let (w, h) = (self.w, self.h);
        self.bg.copy_from_slice(&self.rgb);
        self.cand.copy_from_slice(&self.rgb);
        self.run.fill(0);
        self.known.fill(0);
        self.motion_age.fill(u8::MAX);
        self.hist_bg.fill(0);
        self.band_total.fill(0);
        self.hist_fg.fill(0);
        self.fg_total = 0;
        self.frames = 0;
        self.started = true;
        self.idle_learned = false;
        let sx = (w * usize::from(self.p.seed_strip_q8) / 256).max(1);
        let sy = (h * usize::from(self.p.seed_strip_q8) / 512).max(1);
        for y in 0..h {
            for x in 0..w {
                if x < sx || x + sx >= w || y < sy {
                    let i = 3 * (y * w + x);
                    let q = quant(self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]);
                    self.add_bg_sample(y, q, 4);
                }
            }
        }
    }

    /// Learns from a frame known to show no person (the device is idle):
    /// every pixel's background moves toward it, and the colour models take
    /// it as background. Frames that are too dark or washed out are ignored.
    pub fn learn_idle(&mut self, frame: &WorkingFrame) {
        let mean = self.load(frame);
        if mean <= u32::from(self.p.dark_luma) || mean >= u32::from(self.p.bright_luma) {
            return;
        }
        if !self.idle_learned {
            self.restart();
            self.idle_learned = true;
        }
        let w = self.w;
        for i in 0..w * self.h {
            let px = 3 * i;
            if self.known[i] == 0 {
                self.bg[px..px + 3].copy_from_slice(&self.rgb[px..px + 3]);
                self.known[i] = 1;
            } else {
                for c in 0..3 {
                    step_toward(&mut self.bg[px + c], self.rgb[px + c]);
                }
            }
            self.cand[px..px + 3].copy_from_slice(&self.rgb[px..px + 3]);
            self.run[i] = self.p.stable_frames;
            let q = quant(self.rgb[px], self.rgb[px + 1], self.rgb[px + 2]);
            self.add_bg_sample(i / w, q, 1);
        }
        self.decay();
    }

    /// Whether colour `i` differs from background `b` (already scaled by the
    /// global gain) by more than noise and a soft shadow explain.
    #[inline]
    fn differs(&self, i: [u32; 3], b: [u32; 3]) -> bool {
        let d: u32 = i.iter().zip(&b).map(|(&x, &y)| x.abs_diff(y)).sum();
        if d <= u32::from(self.p.match_distance) {
            return false;
        }
        let si = u64::from(i[0] + i[1] + i[2]);
        let sb = u64::from(b[0] + b[1] + b[2]);
        // Without colour a darker object looks like a shadow: only soft
        // shadows (≥ 75 % of the brightness) are discounted.
        let floor = if self.grey {
            self.p.shadow_min_q8.max(192)
        } else {
            self.p.shadow_min_q8
        };
        if si < sb && si * 256 >= u64::from(floor) * sb {
            // Chromaticity distance Σ|I_c/sI − B_c/sB|, times sI·sB.
            let lhs: u64 = i
                .iter()
                .zip(&b)
                .map(|(&x, &y)| (u64::from(x) * sb).abs_diff(u64::from(y) * si))
                .sum();
            let slack = u64::from(self.p.match_distance) / 3 * sb;
            let rhs = ((u64::from(self.p.shadow_chroma_q8) * si * sb) >> 8) + slack;
            if lhs <= rhs {
                return false;
            }
        }
        true
    }

    /// The learned background of pixel `i` times the gain (Q8).
    #[inline]
    fn scaled_bg(&self, i: usize, gain_q8: u32) -> [u32; 3] {
        let px = 3 * i;
        [0, 1, 2].map(|k| (u32::from(self.bg[px + k]) * gain_q8) >> 8)
    }

    /// Per-pixel evidence into `raw` / `evidence`; returns `(known, known
    /// and differing)` counts.
    fn classify(&mut self, gain_q8: u32) -> (u32, u32) {
        let (w, h) = (self.w, self.h);
        let ff = self.fg_total;
        let af = ff / u64::try_from(BINS).unwrap_or(1) + 1;
        let df = ff + af * u64::try_from(BINS).unwrap_or(1);
        let ratio = u64::from(self.p.colour_ratio_q4);
        let stable = u32::from(self.p.stable_distance);
        let reach = self.p.explain_reach;
        let (mut known, mut differ) = (0u32, 0u32);
        for y in 0..h {
            // The band and its neighbours form the background model here.
            let band = self.band_of(y);
            let (b0, b1) = (band.saturating_sub(1), (band + 1).min(self.p.bands - 1));
            let db =
                self.band_total[b0..=b1].iter().sum::<u64>() + u64::try_from(BINS).unwrap_or(1);
            let row = y * w;
            let mut next = u16::MAX;
            for x in (0..w).rev() {
                self.right_known[row + x] = next;
                if self.known[row + x] != 0 {
                    next = u16::try_from(x).unwrap_or(u16::MAX);
                }
            }
            let mut left: Option<usize> = None;
            for x in 0..w {
                let i = row + x;
                let px = 3 * i;
                let c = [self.rgb[px], self.rgb[px + 1], self.rgb[px + 2]];
                let iv = c.map(u32::from);
                let moved = l1(&c, &self.cand[px..px + 3]) > stable;
                let q = quant(c[0], c[1], c[2]);
                let colour_fg = |hist_fg: &[u32], hist_bg: &[u32]| {
                    let hb: u64 = (b0..=b1).map(|b| u64::from(hist_bg[b * BINS + q])).sum();
                    (u64::from(hist_fg[q]) + af) * db * 16 > ratio * (hb + 1) * df
                };
                let fg = if self.known[i] != 0 {
                    known += 1;
                    left = Some(i);
                    let f = self.differs(iv, self.scaled_bg(i, gain_q8));
                    differ += u32::from(f);
                    self.evidence[i] = u8::from(f);
                    // Only a differing learned pixel may need the colour
                    // verdict (to relearn a lasting change).
                    self.colour_fg[i] = u8::from(f && colour_fg(&self.hist_fg, &self.hist_bg));
                    f
                } else {
                    let colour_fg = colour_fg(&self.hist_fg, &self.hist_bg);
                    self.colour_fg[i] = u8::from(colour_fg);
                    // A colour that the learned background beside it (same
                    // row, either side) explains is background too.
                    let right = usize::from(self.right_known[i]);
                    let explained = left.is_some_and(|j| {
                        i - j <= reach && !self.differs(iv, self.scaled_bg(j, gain_q8))
                    }) || (right != usize::from(u16::MAX)
                        && right - x <= reach
                        && !self.differs(iv, self.scaled_bg(row + right, gain_q8)));
                    let f = colour_fg && !explained;
                    self.evidence[i] = u8::from(f && moved && self.frames > 0);
                    f
                };
                self.raw[i] = u8::from(fg);
            }
        }
        (known, differ)
    }

    /// Segments one working frame into `out` (made with
    /// [`ForegroundFrame::new`] for this size) and refines the model from
    /// it. Allocation-free.
    pub fn step(&mut self, frame: &WorkingFrame, out: &mut ForegroundFrame) {
        let (w, h) = (self.w, self.h);
        let n = w * h;
        let mean = self.load(frame);
        if mean <= u32::from(self.p.dark_luma) {
            out.clear(FrameStatus::TooDark);
            return;
        }
        if mean >= u32::from(self.p.bright_luma) {
            out.clear(FrameStatus::TooBright);
            return;
        }
        let mut status = FrameStatus::Ok;
        if !self.started {
            self.restart();
        }
        let gain_q8 = self.gain_q8(&out.mask);
        let (known, differ) = self.classify(gain_q8);
        if known > u32::try_from(n / 8).unwrap_or(u32::MAX)
            && u64::from(differ) * 256 > u64::from(self.p.restart_share_q8) * u64::from(known)
        {
            self.restart();
            status = FrameStatus::Restarted;
            self.classify(256);
        }
        // Motion memory (bit 0) and this frame's luma difference (bit 1).
        let mem = self.p.motion_memory;
        let diff = if self.prev_valid {
            self.p.diff_luma
        } else {
            u8::MAX
        };
        let luma = &frame.luma.data()[..n];
        let planes = self.motion_age.iter_mut().zip(&self.evidence);
        let pixels = luma.iter().zip(&self.prev_luma);
        for (((a, &ev), (&y, &py)), r) in planes.zip(pixels).zip(self.recent.iter_mut()) {
            *a = if ev != 0 { 0 } else { a.saturating_add(1) };
            let moved = y.abs_diff(py) > diff;
            *r = u8::from(*a < mem) | (u8::from(moved) << 1);
        }
        self.prev_luma.copy_from_slice(luma);
        self.prev_valid = true;
        self.regularise(&mut out.mask);
        self.learn(&out.mask);
        self.frames = self.frames.saturating_add(1);
        self.finish(out, status);
    }

    /// Global brightness gain (Q8) of the frame against the learned
    /// background, over learned pixels outside the previous mask.
    fn gain_q8(&self, prev_mask: &[u8]) -> u32 {
        let (mut si, mut sb, mut cnt) = (0u64, 0u64, 0usize);
        let pixels = self.rgb.chunks_exact(3).zip(self.bg.chunks_exact(3));
        for ((k, m), (c, b)) in self.known.iter().zip(prev_mask).zip(pixels) {
            if *k != 0 && *m == 0 {
                si += c.iter().map(|&v| u64::from(v)).sum::<u64>();
                sb += b.iter().map(|&v| u64::from(v)).sum::<u64>();
                cnt += 1;
            }
        }
        if cnt < self.w * self.h / 8 || sb == 0 {
            return 256;
        }
        u32::try_from((si * 256 / sb).clamp(64, 1024)).unwrap_or(256)
    }

    /// Morphology, component selection and hole filling of `raw` into
    /// `mask`.
    fn regularise(&mut self, mask: &mut [u8]) {
        let (w, h) = (self.w, self.h);
        let n = w * h;
        let nn = u32::try_from(n).unwrap_or(u32::MAX);
        mask.copy_from_slice(&self.raw);
        // Opening then closing, E(o)·D(o)·D(c)·E(c), with the two dilations
        // merged into one of radius o + c (square windows add exactly).
        let (o, c) = (self.p.open_radius, self.p.close_radius);
        let (tmp, cols) = (&mut self.tmp, &mut self.cols);
        morph(mask, tmp, cols, w, h, o, false);
        morph(mask, tmp, cols, w, h, o + c, true);
        morph(mask, tmp, cols, w, h, c, false);
        self.lab.label(mask, 1, &self.recent);
        let boot = !self.idle_learned && self.frames < self.p.boot_frames;
        let eligible = |c: &Component| c.flagged || boot;
        let min_area = (nn / 1000 * self.p.min_area_permille).max(1);
        let Some(main) = self
            .follower
            .choose(&self.lab.comps, min_area, h, eligible)
            .map(|k| self.lab.comps[k])
        else {
            mask.fill(0);
            return;
        };
        let part_area = main.area * self.p.part_share_q8 / 256;
        let gap = u16::try_from(h * usize::from(self.p.part_gap_q8) / 256).unwrap_or(u16::MAX);
        let (mx0, my0, mx1, my1) = main.bbox;
        // The largest component, and big parts of the same body above or
        // below it (a torso cut from the legs by a belt of wall-like colour).
        let keep = |c: &Component| {
            if *c == main {
                return c.area >= min_area;
            }
            let (x0, y0, x1, y1) = c.bbox;
            let overlap = x1.min(mx1).saturating_sub(x0.max(mx0));
            let near = y0 <= my1.saturating_add(gap) && my0 <= y1.saturating_add(gap);
            eligible(c) && c.area >= min_area.max(part_area) && 2 * overlap >= x1 - x0 && near
        };
        keep_components(mask, &self.lab, keep);
        let max_hole = nn / 1000 * self.p.max_hole_permille;
        let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
        for y in 0..h {
            let row = &mask[y * w..(y + 1) * w];
            if let Some(first) = row.iter().position(|&m| m != 0) {
                let last = row.iter().rposition(|&m| m != 0).unwrap_or(first);
                x0 = x0.min(first);
                x1 = x1.max(last + 1);
                y0 = y0.min(y);
                y1 = y + 1;
            }
        }
        fill_holes(mask, &mut self.lab, &self.zeros, max_hole, (x0, y0, x1, y1));
    }

    /// Refines the per-pixel background and the colour models from the
    /// segmented frame.
    fn learn(&mut self, mask: &[u8]) {
        let (w, h) = (self.w, self.h);
        self.guard.copy_from_slice(mask);
        morph(
            &mut self.guard,
            &mut self.tmp,
            &mut self.cols,
            w,
            h,
            self.p.guard_radius,
            true,
        );
        let stable = u32::from(self.p.stable_distance);
        let parity = usize::from(self.frames & 1 == 1);
        for y in 0..h {
            // Half the rows per frame, alternating: the model changes slowly
            // anyway, and this halves the cost of learning.
            if (y + parity) & 1 == 1 {
                continue;
            }
            let band = self.band_of(y) * BINS;
            let mut band_added = 0u64;
            for x in 0..w {
                let i = y * w + x;
                let px = 3 * i;
                let c = [self.rgb[px], self.rgb[px + 1], self.rgb[px + 2]];
                if l1(&c, &self.cand[px..px + 3]) > stable {
                    self.cand[px..px + 3].copy_from_slice(&c);
                    self.run[i] = 0;
                } else {
                    self.run[i] = self.run[i].saturating_add(1);
                }
                let q = quant(c[0], c[1], c[2]);
                if self.guard[i] == 0 {
                    let settled = self.run[i] >= self.p.stable_frames;
                    if self.known[i] != 0 && self.raw[i] == 0 {
                        for (m, &v) in self.bg[px..px + 3].iter_mut().zip(&c) {
                            step_toward(m, v);
                        }
                    } else if settled && self.colour_fg[i] == 0 {
                        // Newly revealed, or a lasting change of a learned
                        // pixel outside the person: take the stable colour.
                        let (bg, cand) = (&mut self.bg[px..px + 3], &self.cand[px..px + 3]);
                        bg.copy_from_slice(cand);
                        self.known[i] = 1;
                    }
                    // Every other pixel (alternating per frame) is sample
                    // enough for the colour model.
                    self.hist_bg[band + q] += 1;
                    band_added += 1;
                } else if mask[i] != 0 {
                    let wgt = 1 + 3 * u32::from(self.evidence[i]);
                    self.hist_fg[q] += wgt;
                    self.fg_total += u64::from(wgt);
                }
            }
            self.band_total[band / BINS] += band_added;
        }
        self.decay();
    }

    /// Area, box, distance transform and blur of the final mask.
    fn finish(&mut self, out: &mut ForegroundFrame, status: FrameStatus) {
        let (w, h) = (self.w, self.h);
        let (mut x0, mut y0, mut x1, mut y1, mut area) = (w, h, 0, 0, 0u32);
        for y in 0..h {
            for x in 0..w {
                if out.mask[y * w + x] != 0 {
                    area += 1;
                    x0 = x0.min(x);
                    y0 = y0.min(y);
                    x1 = x1.max(x + 1);
                    y1 = y1.max(y + 1);
                }
            }
        }
        out.area = area;
        out.status = status;
        out.bbox = (area > 0).then(|| BBox {
            x0: u16::try_from(x0).unwrap_or(u16::MAX),
            y0: u16::try_from(y0).unwrap_or(u16::MAX),
            x1: u16::try_from(x1).unwrap_or(u16::MAX),
            y1: u16::try_from(y1).unwrap_or(u16::MAX),
        });
        if area == 0 {
            out.g.fill(G_EMPTY);
            return;
        }
        // σ² of the full-resolution blur is `blur_passes` px²; one pass at
        // half resolution is 4 px².
        let half_passes = self.p.blur_passes.div_ceil(4);
        g_half(
            &out.mask,
            w,
            h,
            half_passes,
            &mut self.hmask,
            &mut self.hdist,
            &mut self.dist_tmp,
            &mut out.g,
        );
    }
}

#[cfg(test)]
mod tests;
