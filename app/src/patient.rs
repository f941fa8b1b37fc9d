//! Patient codes: the pseudonymous code a session carries, and the camera's
//! reader of the QR card that shows it (issue 11, item 1). The paper (Lu &
//! Jiang) has nothing on this; it is station practice. The code goes into
//! the session folder's name and `report.json` (`patient`), and the
//! comparison with earlier sessions (issue 10, item 5) matches on it.
//!
//! # The code format
//!
//! `KG-` followed by six payload symbols and one check symbol, ten
//! characters in all, for example `KG-4F7Q2MV`:
//!
//! - the fixed prefix [`PREFIX`] tells our cards from any other QR code a
//!   patient may hold up (a ticket, a phone app);
//! - the symbols come from [`ALPHABET`], Crockford's base 32: the digits and
//!   the capitals without `I`, `L`, `O` and `U`, so nothing reads as
//!   another symbol and nothing spells a word. Six symbols give 2³⁰ codes;
//!   the clinic hands them out from its own list, which stays off the
//!   device: **a code is never a name** and the format has no room for one;
//! - the check symbol makes the whole code a word of a linear code over
//!   GF(32) (polynomial x⁵ + x² + 1, weight `x^k` on the symbol `k` places
//!   before the check): folding every symbol with `acc ← x·acc + s` ends at
//!   0. A single wrong symbol changes the fold by `x^k·e ≠ 0`; swapping two
//!   symbols `d` places apart changes it by `x^k·(x^d + 1)·e`, which is not
//!   0 because `x` has order 31 > 7. So every single-symbol error and every
//!   transposition (adjacent or not) is caught (proptests below);
//! - all ten characters are in the QR alphanumeric set, so a code fits a
//!   version-1 QR symbol (21 × 21 modules) at error-correction level H
//!   (30 % of the symbol may be lost), whose capacity is exactly ten
//!   alphanumeric characters. The biggest modules for a given card size.
//!
//! [`PatientCode::parse`] accepts lower case too (a code typed by hand);
//! [`fmt::Display`] prints the canonical upper-case form, which `parse`
//! reads back.
//!
//! # The card and the camera
//!
//! Assumed geometry, "card at 0.5–2 m": the card is A5 (148 × 210 mm), held
//! up in portrait, with the QR symbol [`CARD_QR_MM`] = 126 mm wide (6 mm
//! modules) and a white margin of 11 mm (1.8 modules) around it; the code is
//! printed in text below it. The camera has a horizontal field of view of
//! [`CAMERA_HFOV_DEG`] = 66° (Camera Module 3; the UVC webcams of the other
//! boards are 60–70°), so a frame `W` pixels wide sees `2·d·tan 33° =
//! 1.30·d` metres at distance `d`, and one module covers
//! `6 mm · W / (1299 mm · d/m)` pixels ([`module_px`]):
//!
//! | camera | 0.5 m | 1 m | 1.5 m | 2 m |
//! |---|---|---|---|---|
//! | 320×240 (Zero 2 W, sim) | 2.96 | 1.48 | 0.99 | 0.74 |
//! | 640×480 (Pi 4 + UVC) | 5.9 | 2.96 | 1.97 | 1.48 |
//! | 1280×720 (Pi 5 + CM3) | 11.8 | 5.9 | 3.9 | 2.96 |
//!
//! A QR reader needs about 2 pixels a module, so the decode runs on the
//! camera frame at the camera's resolution, never on the working
//! resolution (which halves it or worse), and even so a 320×240 camera
//! reads the card only near 0.5 m: see the measured rates below.
//!
//! # One attempt
//!
//! [`QrReader::read`] is meant to be called a few times a second while the
//! station is idle. It first runs a cheap pre-check that needs no
//! allocation: every [`SCAN_STEP`]-th row is binarised against its local
//! mean (a box of ±`width/16` pixels, from a prefix sum in a buffer sized
//! once) and scanned for the finder pattern's 1 : 1 : 3 : 1 : 1 dark/light
//! runs; each horizontal hit is confirmed by the same ratio down its
//! column. With fewer than [`MIN_HITS`] confirmed hits, or without two
//! clusters of hits of like size 7–40 modules apart (two finders), the
//! attempt ends there (`Seen::None`), which is the common case when no
//! card is shown.
//! Otherwise the hits give a region of interest (their bounding box plus
//! [`ROI_MARGIN_MODULES`] modules of the median hit's size on every side,
//! enough for the whole symbol when only one finder was hit) and a
//! decimation factor (box-averaged so a module stays ≥ 3 pixels), and only
//! that region goes to the decoder, the pure-Rust `rqrr` crate (Quirc's
//! algorithm). That step allocates what `rqrr` needs: a copy of the region,
//! its flood-fill bookkeeping and one clone of the region per finder
//! triple it tests; nothing else allocates per attempt.
//!
//! A decoded symbol whose text is not a patient code is [`Seen::Foreign`]
//! at once. A symbol that is found but fails to decode (error correction
//! exhausted) is usually our own card, too far or moving: it counts as
//! `Foreign` only after [`UNREADABLE_ATTEMPTS`] such attempts in a row,
//! so the note "card not recognised" does not flash while a card is being
//! brought closer. The decoder runs under `catch_unwind`: a panic in it on
//! some frame is an unreadable attempt, never a crash.
//!
//! # Measured
//!
//! Decode rate, one attempt per frame, 200 random hand-held poses a cell
//! (anywhere in the frame, roll ±15°, yaw ±20°, pitch ±15°) over rooms of
//! `synth --noise 4` with σ = 4 on the card, seeds ≥ 1 (seed 0 was used
//! to find the sub-pixel failure below):
//! `cargo test --release -p kinogram-sim --test qr_rate -- --ignored --nocapture`
//!
//! | camera | 0.5 m | 0.75 m | 1 m | 1.25 m | 1.5 m | 2 m |
//! |---|---|---|---|---|---|---|
//! | 320×240 | 69 % | 34 % | 8.5 % | 0 | 0 | 0 |
//! | 640×480 | 99.0 % | 91 % | 69.5 % | 50.5 % | 33.5 % | 4 % |
//! | 1280×720 | 99.5 % | 100 % | 99.5 % | 97.5 % | 88 % | 68.5 % |
//!
//! No wrong code was ever read (the check symbol and the QR's own error
//! correction), and no QR was reported on the 12 rooms without a card.
//! **The gate (≥ 99 % over 0.5–2 m) is met only at 1280×720 up to
//! 1 m and at 640×480 at 0.5 m.** Beyond that the module is under ~4
//! pixels and `rqrr`'s grid fit and sampling lose it, worst under
//! perspective; at 320×240 the card must be held nearer than 0.5 m (or be
//! larger). Retrying on the next attempts (4 a second) makes a card held
//! for a second at 640×480 / 0.75 m all but certain to be read, if the
//! failures of successive frames are independent, which for a still
//! card they are not fully.
//!
//! `rqrr` is sensitive to the sub-pixel phase of small modules: on one
//! axis-aligned card at 3.94 pixels a module, 40 of 40 codes failed at one
//! position and none half a pixel away (`drawn_axis_aligned` in that
//! test). Upsampling the region twice before decoding removed that
//! failure and raised the 640×480 / 0.75 m rate from 65 % to 92 % on seed
//! 0, so modules under [`DECIMATED_MODULE_PX`] are upsampled.
//!
//! Time per attempt on one core of this (shared, noisy) machine, criterion
//! medians, `taskset -c 1 cargo bench -p kinogram-sim --bench qr_decode`:
//!
//! | camera | no card | card at 0.5 m | card at the far limit |
//! |---|---|---|---|
//! | 320×240 | 0.75 ms | 22.7 ms | — |
//! | 640×480 | 2.9 ms | 39.9 ms | 23.4 ms (1 m) |
//! | 1280×720 | 6.8 ms | 59.7 ms | 106.8 ms (2 m) |
//!
//! (The rate test's 12 rooms without a card: 0.15 / 1.3 / 3.6 ms on
//! average, after the two-finder check; before it some rooms sent a large
//! region to the decoder, up to 45 ms at 1280×720. The bench's no-card
//! numbers above were measured before that check.)
//! With no card in view an idle station spends < 3 % of a core at
//! [`ATTEMPT_INTERVAL_US`] here; with a card in view an attempt costs tens
//! of ms (the upsampled region), which the idle loop can afford but a
//! Zero 2 W's Cortex-A53 will stretch several times.

use std::fmt;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::str::FromStr;

/// Every patient code starts with this.
pub const PREFIX: &str = "KG-";
/// The symbols of a code, in the order of their values 0..32 (Crockford's
/// base 32: no `I`, `L`, `O`, `U`).
pub const ALPHABET: &[u8; 32] = b"0123456789ABCDEFGHJKMNPQRSTVWXYZ";
/// Payload symbols of a code.
pub const PAYLOAD_LEN: usize = 6;
/// Characters of a code: the prefix, the payload and the check symbol.
pub const CODE_LEN: usize = PREFIX.len() + PAYLOAD_LEN + 1;
/// Distinct codes: 32⁶ = 2³⁰.
pub const CODE_COUNT: u32 = 1 << (5 * PAYLOAD_LEN);

/// Assumed camera horizontal field of view, degrees (see the module doc).
pub const CAMERA_HFOV_DEG: f64 = 66.0;
/// Assumed width of the QR symbol on the card, mm (21 modules of 6 mm).
pub const CARD_QR_MM: f64 = 126.0;
/// Modules across a version-1 symbol.
pub const QR_MODULES: u32 = 21;

/// The size of one QR module in pixels, for a camera `width_px` wide and the
/// card at `distance_m` (the geometry of the module doc).
pub fn module_px(width_px: u32, distance_m: f64) -> f64 {
    let field_mm = 2.0 * distance_m * 1000.0 * (CAMERA_HFOV_DEG.to_radians() / 2.0).tan();
    CARD_QR_MM / f64::from(QR_MODULES) * f64::from(width_px) / field_mm
}

/// A valid patient code; see the module doc for the format.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PatientCode {
    /// The canonical text, ASCII upper case.
    text: [u8; CODE_LEN],
}

/// Why a text is not a patient code.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodeError {
    /// Not ten characters.
    #[error("a patient code has {CODE_LEN} characters, this one {0}")]
    Length(usize),
    /// Does not start with [`PREFIX`].
    #[error("a patient code starts with {PREFIX}")]
    Prefix,
    /// A payload or check character outside [`ALPHABET`].
    #[error("character {position} ('{found}') is not a code symbol")]
    Symbol {
        /// 0-based position in the text.
        position: usize,
        /// What was there.
        found: char,
    },
    /// The check symbol does not match: a symbol is wrong or two are
    /// swapped.
    #[error("the check symbol does not match (a character is wrong or two are swapped)")]
    Check,
}

/// `x · v` in GF(32) with the polynomial x⁵ + x² + 1.
fn times_x(v: u8) -> u8 {
    let v = v << 1;
    if v & 0x20 != 0 {
        v ^ 0x25
    } else {
        v
    }
}

/// The check symbol of a payload (values 0..32).
fn check_of(payload: &[u8]) -> u8 {
    times_x(payload.iter().fold(0, |acc, &s| times_x(acc) ^ s))
}

/// The value of a symbol character, either case.
fn symbol_value(c: char) -> Option<u8> {
    let c = u8::try_from(c.to_ascii_uppercase()).ok()?;
    ALPHABET
        .iter()
        .position(|&a| a == c)
        .and_then(|p| u8::try_from(p).ok())
}

impl PatientCode {
    /// Reads a code, upper or lower case; see the module doc.
    pub fn parse(s: &str) -> Result<Self, CodeError> {
        let n = s.chars().count();
        if n != CODE_LEN {
            return Err(CodeError::Length(n));
        }
        let mut values = [0u8; PAYLOAD_LEN + 1];
        for (i, c) in s.chars().enumerate() {
            if let Some(p) = PREFIX.as_bytes().get(i) {
                if c.to_ascii_uppercase() != char::from(*p) {
                    return Err(CodeError::Prefix);
                }
                continue;
            }
            values[i - PREFIX.len()] = symbol_value(c).ok_or(CodeError::Symbol {
                position: i,
                found: c,
            })?;
        }
        if check_of(&values[..PAYLOAD_LEN]) != values[PAYLOAD_LEN] {
            return Err(CodeError::Check);
        }
        Ok(Self::from_values(&values))
    }

    /// The code numbered `n` (< [`CODE_COUNT`]): its payload is `n` in base
    /// 32, most significant symbol first. How a clinic may issue codes.
    pub fn from_number(n: u32) -> Option<Self> {
        if n >= CODE_COUNT {
            return None;
        }
        let mut values = [0u8; PAYLOAD_LEN + 1];
        for (k, v) in values[..PAYLOAD_LEN].iter_mut().rev().enumerate() {
            *v = u8::try_from((n >> (5 * k)) & 31).expect("five bits");
        }
        values[PAYLOAD_LEN] = check_of(&values[..PAYLOAD_LEN]);
        Some(Self::from_values(&values))
    }

    /// The number of this code (the inverse of [`Self::from_number`]).
    pub fn number(&self) -> u32 {
        self.text[PREFIX.len()..PREFIX.len() + PAYLOAD_LEN]
            .iter()
            .fold(0, |acc, &c| {
                (acc << 5) | u32::from(symbol_value(char::from(c)).expect("valid by construction"))
            })
    }

    fn from_values(values: &[u8; PAYLOAD_LEN + 1]) -> Self {
        let mut text = [0u8; CODE_LEN];
        text[..PREFIX.len()].copy_from_slice(PREFIX.as_bytes());
        for (t, &v) in text[PREFIX.len()..].iter_mut().zip(values) {
            *t = ALPHABET[usize::from(v)];
        }
        Self { text }
    }

    /// The canonical text.
    pub fn as_str(&self) -> &str {
        std::str::from_utf8(&self.text).expect("ASCII by construction")
    }
}

impl fmt::Display for PatientCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl fmt::Debug for PatientCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "PatientCode({})", self.as_str())
    }
}

impl FromStr for PatientCode {
    type Err = CodeError;

    fn from_str(s: &str) -> Result<Self, CodeError> {
        Self::parse(s)
    }
}

/// A borrowed 8-bit luma plane: row `y` starts at `bytes[y * stride]`.
#[derive(Debug, Clone, Copy)]
pub struct LumaPlane<'a> {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Bytes from one row to the next (≥ `width`).
    pub stride: usize,
    /// The pixels.
    pub bytes: &'a [u8],
}

impl LumaPlane<'_> {
    /// Whether the fields describe a plane inside `bytes`.
    fn is_valid(&self) -> bool {
        self.width >= 8
            && self.height >= 8
            && self.stride >= self.width
            && self
                .stride
                .checked_mul(self.height - 1)
                .and_then(|n| n.checked_add(self.width))
                .is_some_and(|n| n <= self.bytes.len())
    }

    fn at(&self, x: usize, y: usize) -> u8 {
        self.bytes[y * self.stride + x]
    }
}

/// What one attempt saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Seen {
    /// No QR symbol in view.
    None,
    /// A patient card.
    Code(PatientCode),
    /// A QR symbol that is not a patient code (or, after
    /// [`UNREADABLE_ATTEMPTS`] attempts in a row, one that cannot be read).
    Foreign,
}

/// Diagnostics of the last attempt (for benchmarks and tests).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Attempt {
    /// Confirmed finder-pattern hits of the pre-check.
    pub finder_hits: usize,
    /// The region handed to the decoder, `[x0, y0, x1, y1)`, if any.
    pub roi: Option<[usize; 4]>,
    /// Its decimation factor (0: upsampled twice).
    pub decimation: usize,
    /// QR symbols the decoder located in the region.
    pub grids: usize,
    /// Located symbols that failed to decode.
    pub failed: usize,
}

/// Rows skipped between scanned rows of the pre-check. A finder's 3-module
/// core is ≥ 6 pixels tall at the 2 pixels a module a read needs, so it is
/// crossed at least 3 times.
pub const SCAN_STEP: usize = 2;
/// Confirmed pre-check hits below which no decode is tried.
pub const MIN_HITS: usize = 3;
/// Hits kept per attempt (more are ignored; the region is already large).
pub const MAX_HITS: usize = 256;
/// Modules added around the hits' bounding box: from one finder's centre
/// the far corner of the symbol is 17.5 modules away, plus the quiet zone
/// and some rotation.
pub const ROI_MARGIN_MODULES: usize = 22;
/// Decimation keeps at least this many pixels a module; smaller modules
/// are upsampled twice instead (see the module doc).
pub const DECIMATED_MODULE_PX: usize = 6;
/// Largest decimation factor.
pub const MAX_DECIMATION: usize = 4;
/// Attempts in a row that find a symbol they cannot decode before it is
/// reported as [`Seen::Foreign`].
pub const UNREADABLE_ATTEMPTS: u32 = 3;

#[derive(Debug, Clone, Copy)]
struct Hit {
    x: usize,
    y: usize,
    /// The horizontal pattern's width: 7 modules.
    total: usize,
}

/// Reads patient cards from camera frames; see the module doc.
#[derive(Debug)]
pub struct QrReader {
    prefix: Vec<u32>,
    hits: Vec<Hit>,
    unreadable_run: u32,
    last: Attempt,
}

impl QrReader {
    /// A reader for frames up to `width` pixels wide (wider frames grow the
    /// row buffer once).
    pub fn new(width: usize) -> Self {
        Self {
            prefix: vec![0; width + 1],
            hits: Vec::with_capacity(MAX_HITS),
            unreadable_run: 0,
            last: Attempt::default(),
        }
    }

    /// Diagnostics of the last [`Self::read`].
    pub fn last_attempt(&self) -> Attempt {
        self.last
    }

    /// One attempt on `plane`. An invalid plane (too small, or `bytes` too
    /// short for its size) is `Seen::None`.
    pub fn read(&mut self, plane: &LumaPlane<'_>) -> Seen {
        self.last = Attempt::default();
        if !plane.is_valid() {
            return Seen::None;
        }
        if self.prefix.len() < plane.width + 1 {
            self.prefix.resize(plane.width + 1, 0);
        }
        self.scan(plane);
        self.last.finder_hits = self.hits.len();
        if self.hits.len() < MIN_HITS || !self.two_finders() {
            self.unreadable_run = 0;
            return Seen::None;
        }
        let (roi, f) = self.region(plane);
        self.last.roi = Some(roi);
        self.last.decimation = f;
        let decoded = catch_unwind(AssertUnwindSafe(|| decode_region(plane, roi, f)));
        let (seen, grids, failed) = decoded.unwrap_or((Seen::None, 1, 1));
        self.last.grids = grids;
        self.last.failed = failed;
        match seen {
            Seen::None if failed > 0 => {
                self.unreadable_run += 1;
                if self.unreadable_run >= UNREADABLE_ATTEMPTS {
                    self.unreadable_run = 0;
                    Seen::Foreign
                } else {
                    Seen::None
                }
            }
            s => {
                self.unreadable_run = 0;
                s
            }
        }
    }

    /// One attempt on the whole plane without the pre-check, region or
    /// decimation: the decoder alone, the baseline of the benchmark.
    pub fn read_whole(&mut self, plane: &LumaPlane<'_>) -> Seen {
        self.last = Attempt::default();
        if !plane.is_valid() {
            return Seen::None;
        }
        let roi = [0, 0, plane.width, plane.height];
        let decoded = catch_unwind(AssertUnwindSafe(|| decode_region(plane, roi, 1)));
        let (seen, grids, failed) = decoded.unwrap_or((Seen::None, 1, 1));
        self.last = Attempt {
            roi: Some(roi),
            decimation: 1,
            grids,
            failed,
            ..Attempt::default()
        };
        seen
    }

    /// The pre-check: fills `self.hits`.
    fn scan(&mut self, p: &LumaPlane<'_>) {
        self.hits.clear();
        let w = p.width;
        let r = (w / 16).max(8);
        for y in (0..p.height).step_by(SCAN_STEP) {
            let row = &p.bytes[y * p.stride..y * p.stride + w];
            let prefix = &mut self.prefix[..=w];
            prefix[0] = 0;
            for x in 0..w {
                prefix[x + 1] = prefix[x] + u32::from(row[x]);
            }
            let prefix = &self.prefix[..=w];
            let mean_at = |x: usize| -> u32 {
                let lo = x.saturating_sub(r);
                let hi = (x + r + 1).min(w);
                let n = u32::try_from(hi - lo).unwrap_or(u32::MAX);
                (prefix[hi] - prefix[lo]) / n.max(1)
            };
            let dark = |x: usize| is_dark(row[x], mean_at(x));
            let mut runs = [0usize; 5];
            let mut n_runs = 0usize;
            let mut cur = dark(0);
            let mut run = 1usize;
            for x in 1..=w {
                let d = if x < w { dark(x) } else { !cur };
                if d == cur {
                    run += 1;
                    continue;
                }
                runs.rotate_left(1);
                runs[4] = run;
                n_runs += 1;
                if cur && n_runs >= 5 && ratio_ok(&runs) {
                    let total: usize = runs.iter().sum();
                    let cx = x - total + runs[0] + runs[1] + runs[2] / 2;
                    if self.hits.len() < MAX_HITS && vertical_ok(p, cx, y, mean_at(cx), total) {
                        self.hits.push(Hit { x: cx, y, total });
                    }
                }
                cur = d;
                run = 1;
            }
        }
    }

    /// Whether the hits show at least two finder patterns: clusters of two
    /// or more hits each (hits within half a pattern across and one pattern
    /// down of the cluster's first), of sizes within a factor of two, 7 to
    /// 40 modules apart. Stray 1:1:3:1:1 crossings in a room rarely repeat
    /// in two such places; a card's three finders always do.
    fn two_finders(&self) -> bool {
        const MAX_CLUSTERS: usize = 16;
        // (x, y, total, hits) of each cluster's first hit.
        let mut clusters = [(0usize, 0usize, 0usize, 0u32); MAX_CLUSTERS];
        let mut n = 0;
        for h in &self.hits {
            let found = clusters[..n].iter_mut().find(|c| {
                c.0.abs_diff(h.x) * 2 <= c.2 && c.1.abs_diff(h.y) <= c.2 && similar(c.2, h.total)
            });
            match found {
                Some(c) => c.3 += 1,
                None if n < MAX_CLUSTERS => {
                    clusters[n] = (h.x, h.y, h.total, 1);
                    n += 1;
                }
                None => {}
            }
        }
        let real = &clusters[..n];
        real.iter().enumerate().any(|(i, a)| {
            real[i + 1..].iter().any(|b| {
                let d2 = a.0.abs_diff(b.0).pow(2) + a.1.abs_diff(b.1).pow(2);
                let m = a.2.max(b.2);
                // 7 modules = one pattern width `m`; 40 modules = 40/7 m.
                a.3 >= 2 && b.3 >= 2 && similar(a.2, b.2) && d2 >= m * m && 49 * d2 <= 1600 * m * m
            })
        })
    }

    /// The decoder's region and decimation factor from the hits.
    fn region(&mut self, p: &LumaPlane<'_>) -> ([usize; 4], usize) {
        self.hits.sort_unstable_by_key(|h| h.total);
        let total = self.hits[self.hits.len() / 2].total;
        let margin = ROI_MARGIN_MODULES * total / 7 + 2;
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for h in &self.hits {
            x0 = x0.min(h.x);
            y0 = y0.min(h.y);
            x1 = x1.max(h.x);
            y1 = y1.max(h.y);
        }
        let roi = [
            x0.saturating_sub(margin),
            y0.saturating_sub(margin),
            (x1 + margin + 1).min(p.width),
            (y1 + margin + 1).min(p.height),
        ];
        let f = if total < 7 * DECIMATED_MODULE_PX {
            0
        } else {
            (total / (7 * DECIMATED_MODULE_PX)).clamp(1, MAX_DECIMATION)
        };
        (roi, f)
    }
}

/// Whether two pattern widths are within a factor of two.
fn similar(a: usize, b: usize) -> bool {
    a <= 2 * b && b <= 2 * a
}

/// Dark against the local mean: below 7/8 of it.
fn is_dark(v: u8, mean: u32) -> bool {
    u32::from(v) * 8 < mean * 7
}

/// Whether five runs (dark, light, dark, light, dark) are 1 : 1 : 3 : 1 : 1
/// within half a module each (a pixel more for blur), with modules of at
/// least one pixel.
fn ratio_ok(runs: &[usize; 5]) -> bool {
    const K: [usize; 5] = [1, 1, 3, 1, 1];
    let total: usize = runs.iter().sum();
    if total < 7 {
        return false;
    }
    runs.iter()
        .zip(K)
        .all(|(&r, k)| (7 * r).abs_diff(k * total) <= k * total / 2 + 7)
}

/// The vertical cross-check through `(x, y)` (inside a horizontal hit of
/// width `total`), against the row's threshold `mean`.
fn vertical_ok(p: &LumaPlane<'_>, x: usize, y: usize, mean: u32, total: usize) -> bool {
    let limit = 2 * total;
    let dark = |yy: usize| is_dark(p.at(x, yy), mean);
    if !dark(y) {
        return false;
    }
    // Runs upwards: core (including y), light, dark; then downwards.
    let mut up = [0usize; 3];
    let mut yy = y;
    for (i, want_dark) in [true, false, true].into_iter().enumerate() {
        while up[i] <= limit && dark(yy) == want_dark {
            up[i] += 1;
            if yy == 0 {
                break;
            }
            yy -= 1;
        }
        if up[i] == 0 || up[i] > limit {
            return false;
        }
    }
    let mut down = [0usize; 3];
    let mut yy = y + 1;
    for (i, want_dark) in [true, false, true].into_iter().enumerate() {
        while down[i] <= limit && yy < p.height && dark(yy) == want_dark {
            down[i] += 1;
            yy += 1;
        }
        if (i > 0 && down[i] == 0) || down[i] > limit {
            return false;
        }
    }
    let runs = [up[2], up[1], up[0] + down[0], down[1], down[2]];
    let vtotal: usize = runs.iter().sum();
    ratio_ok(&runs) && vtotal * 2 >= total && vtotal <= 2 * total
}

/// Runs `rqrr` on `roi` decimated by `f`: what it saw, symbols located and
/// symbols that failed to decode.
///
/// `f` = 0 upsamples the region twice (linear interpolation at the
/// half-pixel points), which gives the decoder's binarisation sub-pixel
/// edges where modules are small.
fn decode_region(p: &LumaPlane<'_>, roi: [usize; 4], f: usize) -> (Seen, usize, usize) {
    let [x0, y0, x1, y1] = roi;
    let (w, h) = match ((x1 - x0).checked_div(f), (y1 - y0).checked_div(f)) {
        (Some(w), Some(h)) => (w, h),
        _ => (2 * (x1 - x0) - 1, 2 * (y1 - y0) - 1),
    };
    if w < 21 || h < 21 {
        return (Seen::None, 0, 0);
    }
    let mut img = if f == 0 {
        rqrr::PreparedImage::prepare_from_greyscale(w, h, |x, y| {
            let (sx, sy) = (x0 + x / 2, y0 + y / 2);
            let (ex, ey) = (x % 2, y % 2);
            let sum = u32::from(p.at(sx, sy))
                + u32::from(p.at(sx + ex, sy))
                + u32::from(p.at(sx, sy + ey))
                + u32::from(p.at(sx + ex, sy + ey));
            u8::try_from((sum + 2) / 4).unwrap_or(u8::MAX)
        })
    } else {
        let area = u32::try_from(f * f).unwrap_or(1);
        rqrr::PreparedImage::prepare_from_greyscale(w, h, |x, y| {
            let (sx, sy) = (x0 + x * f, y0 + y * f);
            let mut sum = 0u32;
            for dy in 0..f {
                for dx in 0..f {
                    sum += u32::from(p.at(sx + dx, sy + dy));
                }
            }
            u8::try_from(sum / area).unwrap_or(u8::MAX)
        })
    };
    let grids = img.detect_grids();
    let mut seen = Seen::None;
    let mut failed = 0;
    for g in &grids {
        match g.decode() {
            Ok((_, text)) => match PatientCode::parse(&text) {
                Ok(code) => return (Seen::Code(code), grids.len(), failed),
                Err(_) => seen = Seen::Foreign,
            },
            Err(_) => failed += 1,
        }
    }
    (seen, grids.len(), failed)
}

/// Pause between two attempts while idle, µs (4 a second: a card held up
/// is read within half a second, and an idle station spends well under
/// 1 % of a core on it; see the measured time per attempt).
pub const ATTEMPT_INTERVAL_US: u64 = 250_000;
/// A code read while idle is forgotten when no recording starts within
/// this long of the card last being seen, µs (the patient walked away).
pub const PATIENT_TIMEOUT_US: u64 = 120_000_000;
/// The Ready screen's note after a QR code that is not a patient card.
pub const NOTE_NOT_RECOGNISED: &str = "card not recognised";

/// What changed on the Ready screen after [`CardWatch::idle_frame`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CardEvent {
    /// A new patient code was read: it is now the current patient.
    Read(PatientCode),
    /// A QR code that is not a patient card: the note is now set.
    NotRecognised,
    /// The current patient was not seen for [`PATIENT_TIMEOUT_US`] and is
    /// forgotten.
    Expired(PatientCode),
}

/// The firmware's view of the card reader: who the next session belongs
/// to. Fed the camera's frames while the station is idle; attempts are
/// time-based ([`ATTEMPT_INTERVAL_US`]), so the rate does not follow the
/// camera's frame rate.
///
/// - A valid code becomes the current patient (a different one replaces
///   it; the same one seen again keeps it alive) and clears the note.
/// - A foreign or unreadable code sets the note once; it stays until a code
///   is read or a session ends. A symbol that cannot be read while a
///   patient is current is taken for that patient's card and ignored.
/// - The current patient belongs to the next recording and is cleared when
///   that session has been archived ([`Self::end_session`]), or after
///   [`PATIENT_TIMEOUT_US`] without a recording. A cancelled recording
///   keeps it (the patient usually records again at once).
#[derive(Debug)]
pub struct CardWatch {
    reader: QrReader,
    next_attempt_us: u64,
    patient: Option<PatientCode>,
    seen_us: u64,
    note: bool,
}

impl CardWatch {
    /// A watch for camera frames up to `width` pixels wide.
    pub fn new(width: usize) -> Self {
        Self {
            reader: QrReader::new(width),
            next_attempt_us: 0,
            patient: None,
            seen_us: 0,
            note: false,
        }
    }

    /// The current patient.
    pub fn patient(&self) -> Option<PatientCode> {
        self.patient
    }

    /// The Ready screen's note, if any.
    pub fn note(&self) -> Option<&'static str> {
        self.note.then_some(NOTE_NOT_RECOGNISED)
    }

    /// One idle camera frame at time `now_us`: expires an old patient, and
    /// tries a decode when one is due.
    pub fn idle_frame(&mut self, now_us: u64, plane: &LumaPlane<'_>) -> Option<CardEvent> {
        if let Some(p) = self.patient {
            if now_us.saturating_sub(self.seen_us) >= PATIENT_TIMEOUT_US {
                self.patient = None;
                return Some(CardEvent::Expired(p));
            }
        }
        if now_us < self.next_attempt_us {
            return None;
        }
        self.next_attempt_us = now_us.saturating_add(ATTEMPT_INTERVAL_US);
        match self.reader.read(plane) {
            Seen::None => None,
            Seen::Code(c) => {
                self.seen_us = now_us;
                let new = self.patient != Some(c);
                self.patient = Some(c);
                self.note = false;
                new.then_some(CardEvent::Read(c))
            }
            Seen::Foreign => {
                // A symbol that only failed to decode while a patient's
                // card was just read is that card, moving or tilted.
                let a = self.reader.last_attempt();
                let unreadable = a.grids > 0 && a.grids == a.failed;
                if self.note || (unreadable && self.patient.is_some()) {
                    return None;
                }
                self.note = true;
                Some(CardEvent::NotRecognised)
            }
        }
    }

    /// A recording began: the note is done with; the patient stays for the
    /// session.
    pub fn start_session(&mut self) {
        self.note = false;
    }

    /// The session was archived: its patient is done with.
    pub fn end_session(&mut self) {
        self.patient = None;
        self.note = false;
    }

    /// A recording was cancelled: the patient stays, with a fresh timeout.
    pub fn cancel_session(&mut self, now_us: u64) {
        self.seen_us = now_us;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn code_text() -> impl Strategy<Value = String> {
        (0..CODE_COUNT).prop_map(|n| PatientCode::from_number(n).unwrap().to_string())
    }

    #[test]
    fn format_examples() {
        let c = PatientCode::from_number(0).unwrap();
        assert_eq!(c.as_str(), "KG-0000000");
        let c = PatientCode::from_number(1).unwrap();
        // Payload ...01, check x·1 = 2.
        assert_eq!(c.as_str(), "KG-0000012");
        assert_eq!(PatientCode::parse("kg-0000012"), Ok(c));
        assert_eq!(PatientCode::from_number(CODE_COUNT), None);
        assert_eq!(PatientCode::parse("KG-000001"), Err(CodeError::Length(9)));
        assert_eq!(PatientCode::parse("XX-0000012"), Err(CodeError::Prefix));
        assert_eq!(
            PatientCode::parse("KG-00000I2"),
            Err(CodeError::Symbol {
                position: 8,
                found: 'I'
            })
        );
        assert_eq!(PatientCode::parse("KG-0000013"), Err(CodeError::Check));
        assert_eq!(
            PatientCode::parse("KG-00000ü2"),
            Err(CodeError::Symbol {
                position: 8,
                found: 'ü'
            })
        );
        assert!(PatientCode::parse("https://example.org/").is_err());
        assert!(PatientCode::parse("").is_err());
    }

    #[test]
    fn times_x_has_order_31() {
        let mut v = 1u8;
        for k in 1..=31 {
            v = times_x(v);
            assert_eq!(v == 1, k == 31, "x^{k}");
        }
    }

    proptest! {
        #[test]
        fn print_parse_round_trip(n in 0..CODE_COUNT) {
            let c = PatientCode::from_number(n).unwrap();
            let text = c.to_string();
            prop_assert_eq!(text.len(), CODE_LEN);
            prop_assert!(text.starts_with(PREFIX));
            prop_assert_eq!(PatientCode::parse(&text), Ok(c));
            prop_assert_eq!(PatientCode::parse(&text.to_lowercase()), Ok(c));
            prop_assert_eq!(c.number(), n);
        }

        #[test]
        fn every_single_symbol_error_is_caught(text in code_text(), pos in 3..CODE_LEN, sym in 0..32usize) {
            let mut b = text.into_bytes();
            prop_assume!(b[pos] != ALPHABET[sym]);
            b[pos] = ALPHABET[sym];
            let s = String::from_utf8(b).unwrap();
            prop_assert_eq!(PatientCode::parse(&s), Err(CodeError::Check));
        }

        #[test]
        fn every_transposition_is_caught(text in code_text(), i in 3..CODE_LEN, j in 3..CODE_LEN) {
            let mut b = text.into_bytes();
            prop_assume!(b[i] != b[j]);
            b.swap(i, j);
            let s = String::from_utf8(b).unwrap();
            prop_assert_eq!(PatientCode::parse(&s), Err(CodeError::Check));
        }

        #[test]
        fn parse_never_panics(s in "\\PC{0,14}") {
            let _ = PatientCode::parse(&s);
        }
    }

    #[test]
    fn exhaustive_adjacent_transpositions_on_a_sample() {
        for n in (0..CODE_COUNT).step_by(9_973_457) {
            let text = PatientCode::from_number(n).unwrap().to_string();
            for i in 3..CODE_LEN - 1 {
                let mut b = text.clone().into_bytes();
                if b[i] == b[i + 1] {
                    continue;
                }
                b.swap(i, i + 1);
                let s = String::from_utf8(b).unwrap();
                assert_eq!(PatientCode::parse(&s), Err(CodeError::Check), "{s}");
            }
        }
    }

    #[test]
    fn module_sizes_match_the_table() {
        assert!((module_px(320, 0.5) - 2.96).abs() < 0.01);
        assert!((module_px(1280, 2.0) - 2.96).abs() < 0.01);
        assert!((module_px(640, 1.0) - 2.96).abs() < 0.01);
    }

    #[test]
    fn blank_and_invalid_planes_see_nothing() {
        let mut r = QrReader::new(64);
        let px = vec![128u8; 64 * 48];
        let plane = LumaPlane {
            width: 64,
            height: 48,
            stride: 64,
            bytes: &px,
        };
        assert_eq!(r.read(&plane), Seen::None);
        assert_eq!(r.last_attempt().finder_hits, 0);
        let short = LumaPlane {
            bytes: &px[..100],
            ..plane
        };
        assert_eq!(r.read(&short), Seen::None);
        let bad_stride = LumaPlane {
            stride: 10,
            ..plane
        };
        assert_eq!(r.read(&bad_stride), Seen::None);
        // Wider than the reader was made for: grows, still reads.
        let wide = vec![200u8; 200 * 20];
        let plane = LumaPlane {
            width: 200,
            height: 20,
            stride: 200,
            bytes: &wide,
        };
        assert_eq!(r.read(&plane), Seen::None);
    }

    /// A version-1 symbol drawn by hand would be long; the decoder tests
    /// with real symbols live in the simulator (which has an encoder):
    /// `simulator/src/qrscene.rs` and `simulator/tests/qr_rate.rs`. Here the
    /// pre-check alone: a synthetic finder pattern is hit, a striped shirt
    /// (horizontal 1:1:3:1:1 only) is not confirmed.
    #[test]
    fn precheck_finds_a_finder_and_rejects_stripes() {
        let (w, h) = (120usize, 90usize);
        let m = 3usize;
        let mut px = vec![220u8; w * h];
        // A finder at (30, 30): rings of 7, 5, 3 modules.
        for y in 0..7 * m {
            for x in 0..7 * m {
                let (mx, my) = (x / m, y / m);
                let ring = mx.min(my).min(6 - mx).min(6 - my);
                let dark = ring != 1;
                px[(30 + y) * w + 30 + x] = if dark { 20 } else { 220 };
            }
        }
        let mut r = QrReader::new(w);
        let plane = LumaPlane {
            width: w,
            height: h,
            stride: w,
            bytes: &px,
        };
        let _ = r.read(&plane);
        assert!(
            r.last_attempt().finder_hits >= MIN_HITS,
            "{:?}",
            r.last_attempt()
        );
        // Vertical stripes 1:1:3:1:1 over the full height: every row matches
        // horizontally, no column does.
        let mut px = vec![220u8; w * h];
        for y in 0..h {
            for (i, k) in [(0usize, 1usize), (2, 3), (6, 1)] {
                for x in (40 + i * m)..(40 + (i + k) * m) {
                    px[y * w + x] = 20;
                }
            }
        }
        let plane = LumaPlane {
            width: w,
            height: h,
            stride: w,
            bytes: &px,
        };
        assert_eq!(r.read(&plane), Seen::None);
        assert_eq!(r.last_attempt().finder_hits, 0);
    }
}
