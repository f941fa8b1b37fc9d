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
//! The decode runs on the camera frame at the camera's resolution (the
//! firmware's idle loop hands [`CardWatch`] the full camera frame), never on
//! the working resolution, which halves the module or worse. Version 1 is
//! the largest module a ten-character code can have (the level does not
//! change the module count; H is the most robust level that holds ten
//! alphanumeric characters). A Micro QR M3 (15 × 15) would give 40 %
//! larger modules, but no kept pure-Rust crate reads Micro QR. At 2 m a
//! module is 0.74 px on a 320×240 camera (below one pixel: the symbol is
//! not resolved, nothing can read it), 1.48 px at 640×480 and 2.96 px at
//! 1280×720.
//!
//! # One attempt
//!
//! [`QrReader::read`] is meant to be called a few times a second while the
//! station is idle. It first runs a cheap pre-check that needs no
//! allocation: every row ([`SCAN_STEP`]) is binarised against its local
//! mean (a box of ±`width/16` pixels, from a prefix sum in a buffer sized
//! once) and scanned for the finder pattern's 1 : 1 : 3 : 1 : 1 dark/light
//! runs; each horizontal hit is confirmed by the same ratio down its
//! column. The hits are grouped into finder candidates (hits within a
//! quarter pattern across and half a pattern down of a group's first). With
//! fewer than [`MIN_HITS`] hits, or without two candidates of like size
//! 7–40 modules apart, the attempt ends there (`Seen::None`), which is the
//! common case when no card is shown.
//!
//! **The grid fit** (for our version-1 cards, down to ~1.5 px a module):
//! candidate triples shaped like a version-1 symbol's three finders (a
//! right-angled corner, legs of 14 modules for the candidates' size, not
//! mirrored) give an affine start; the fit then moves the symbol's four
//! corners (a full perspective map) and the whole grid by halving steps
//! while a score improves: the known cells (finders, separators, timing
//! patterns, the dark module and the quiet zone's first ring) on the right
//! side of the mid level, and every data module far from it (a module
//! sampled at its centre is the most contrasted). The modules are then
//! sampled bilinearly at their centres (five points ±0.2 module from 3 px
//! a module) and cut at the fitted mid level, or at a local 5 × 5-module
//! mean pulled halfway to it, or by decision feedback against the blur
//! (a lone dark module among light ones samples much lighter than one
//! among dark ones at 1–1.5 px a module: a linear model of a module's luma
//! from its own and its neighbours' darkness is fitted on the 203 known
//! modules, and each data module takes the nearer prediction, see
//! `equalised`); the fitted grid and four shifts of a fifth of a module
//! are tried, and the grid goes to `rqrr`'s decoder (`rqrr::Grid` over a
//! `SimpleGrid`, Reed–Solomon and format checks). Only a version-1 result
//! counts. Up to [`MAX_TRIPLES`] triples are tried, at most [`FIT_PASSES`]
//! passes each. When no triple reads, a pair of finders places the
//! missing third (a far card's smallest finder is the one the scan loses
//! first): up to [`MAX_GUESSES`] guesses, which the fit corrects.
//!
//! **A wrong code is all but impossible** even with ten tries a triple: a
//! version-1-H block has 17 parity bytes and corrects at most 8, so a
//! misread grid is accepted only if it lies within 8 bytes of another
//! codeword (≈ 3 · 10⁻¹⁵ for a random grid), then the format's BCH code,
//! the `KG-` prefix and the check symbol (1 in 32) must also hold.
//!
//! **The region decoder** (fallback: foreign codes of other versions, and a
//! card the fit missed): the hits give a region of interest (their bounding
//! box plus [`ROI_MARGIN_MODULES`] modules of the median hit's size) and a
//! decimation factor (box-averaged so a module stays ≥ 3 pixels, or
//! upsampled twice under [`DECIMATED_MODULE_PX`]: `rqrr` is sensitive to
//! the sub-pixel phase of small modules), and only that region goes to the
//! `rqrr` detector (Quirc's algorithm). It is skipped when the median hit
//! is under [`REGION_MIN_MODULE_PX`] pixels a module. Grid fit and region
//! allocate what `rqrr` needs (the grid's bitmap, a copy of the region and
//! its flood-fill bookkeeping); nothing else allocates per attempt.
//!
//! A decoded symbol whose text is not a patient code is [`Seen::Foreign`]
//! at once. A symbol the region decoder finds but fails to decode (error
//! correction exhausted) is usually our own card, too far or moving: it
//! counts as `Foreign` only after [`UNREADABLE_ATTEMPTS`] such attempts in
//! a row, so the note "card not recognised" does not flash while a card is
//! being brought closer. Both decoders run under `catch_unwind`: a panic in
//! one on some frame is an unreadable attempt, never a crash.
//!
//! # Measured
//!
//! Decode rate, one attempt per frame, random hand-held poses (anywhere in
//! the frame, roll ±15°, yaw ±20°, pitch ±15°) over rooms of
//! `synth --noise 4` with σ = 4 on the card and the camera's point spread
//! (σ = 0.5 px, see `simulator/src/qrscene.rs`), 1000 poses a cell from
//! seed 1 (seed 0 was used to find the failures and set the parameters):
//! `QR_TRIALS=1000 cargo test --release -p kinogram-sim --test qr_rate --
//! --ignored --nocapture`
//!
//! | camera | 0.5 m | 0.75 m | 1 m | 1.25 m | 1.5 m | 2 m |
//! |---|---|---|---|---|---|---|
//! | px a module at 320 / 640 / 1280 | 2.96 / 5.9 / 11.8 | 1.97 / 3.9 / 7.9 | 1.48 / 2.96 / 5.9 | 1.18 / 2.37 / 4.7 | 0.99 / 1.97 / 3.9 | 0.74 / 1.48 / 2.96 |
//! | 320×240 | 100 % | 100 % | 99.6 % | 80.5 % | 0.8 % | 0 |
//! | 640×480 | 100 % | 100 % | 100 % | 100 % | 100 % | 99.6 % |
//! | 1280×720 | 100 % | 100 % | 100 % | 100 % | 100 % | 100 % |
//!
//! (200 poses from seed 1 without the decision feedback and the guessed
//! finder: 320×240 98.5 % at 1 m and 5.5 % at 1.25 m, 640×480 96.5 % at
//! 2 m, the rest the same. Before the grid fit, with `rqrr` alone on a
//! sharper scene without the point spread: 320×240 69 / 34 / 8.5 / 0 / 0 /
//! 0 %, 640×480 99 / 91 / 69.5 / 50.5 / 33.5 / 4 %, 1280×720 99.5 / 100 /
//! 99.5 / 97.5 / 88 / 68.5 %.) No wrong code was ever read, and no QR was
//! reported on the 12 rooms without a card. **The gate (≥ 99 % a
//! frame over 0.5–2 m) is met at 1280×720 (Pi 5 + Camera Module 3) and at
//! 640×480 (Pi 4 + UVC) at every distance, and at 320×240 (Zero 2 W, sim)
//! up to 1 m; beyond that a 320×240 camera does not resolve the card's
//! modules (≤ 1.2 px: at 1.5 m a module is one pixel, at 2 m three
//! quarters of one) and no decoder can read it: that board needs the card
//! nearer than 1 m (or a camera of 640 px or more).** Held for a second
//! (the idle loop's four attempts, the card swaying ±2 px and ±1°, fresh
//! noise), the card is read within the second in 100 % of the 640×480 /
//! 2 m cases and of the 320×240 / 1 m ones, 97 % at 320×240 / 1.25 m.
//!
//! Time per attempt on one core, criterion medians, `taskset -c 1 cargo
//! bench -p kinogram-sim --bench qr_decode`, between two runs of
//! `bench/flow_vs_opencv.sh 200 3` (OpenCV DIS-FAST on the shared flow pair:
//! 1.21 ms before, 1.22 ms after):
//!
//! | camera | no card | card at 0.5 m | card far |
//! |---|---|---|---|
//! | 320×240 | 0.25 ms | 2.2 ms | 2.4 ms (1 m) |
//! | 640×480 | 1.0 ms | 3.2 ms | 3.2 ms (1 m) |
//! | 1280×720 | 2.9 ms | 5.3 ms | 4.8 ms (2 m) |
//!
//! So an idle 1280×720 station spends about 1 % of a core on the card at
//! [`ATTEMPT_INTERVAL_US`]. A far card whose first triple does not read
//! costs more (the guessed triples and the shifted grids: 9.6 ms a
//! 320×240 attempt at 1.25 m in the rate test's timing).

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
    /// Finder triples shaped like a version-1 symbol.
    pub triples: usize,
    /// Triples whose grid was fitted and tried.
    pub fits: usize,
    /// Whether the grid fit (not the `rqrr` region) read the symbol.
    pub by_grid: bool,
    /// The last fitted grid: the pixels of the symbol's corners (modules
    /// (0, 0), (21, 0), (21, 21), (0, 21)), in 1/16 pixel.
    pub grid: Option<[[i32; 2]; 4]>,
}

/// Rows skipped between scanned rows of the pre-check. A finder's 3-module
/// core is ≥ 6 pixels tall at the 2 pixels a module a read needs, so it is
/// crossed at least 3 times.
pub const SCAN_STEP: usize = 1;
/// Confirmed pre-check hits below which no decode is tried.
pub const MIN_HITS: usize = 3;
/// Hits kept per attempt (more are ignored; the region is already large).
pub const MAX_HITS: usize = 1024;
/// Modules added around the hits' bounding box: from one finder's centre
/// the far corner of the symbol is 17.5 modules away, plus the quiet zone
/// and some rotation.
pub const ROI_MARGIN_MODULES: usize = 22;
/// Decimation keeps at least this many pixels a module; smaller modules
/// are upsampled twice instead (see the module doc).
pub const DECIMATED_MODULE_PX: usize = 6;
/// Modules of fewer pixels (median pre-check hit) are left to the grid fit
/// alone (see [`QrReader::read`]).
pub const REGION_MIN_MODULE_PX: usize = 2;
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
    finders: [Finder; MAX_FINDERS],
    cells: Vec<Cell>,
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
            finders: [Finder::default(); MAX_FINDERS],
            cells: v1_cells(),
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
        let n = self.finders();
        if self.hits.len() < MIN_HITS || !two_finders(&self.finders[..n]) {
            self.unreadable_run = 0;
            return Seen::None;
        }
        let mut triples = [[0usize; 3]; MAX_TRIPLES];
        let nt = finder_triples(&self.finders[..n], &mut triples);
        self.last.triples = nt;

        for t in &triples[..nt] {
            let abc = t.map(|i| self.finders[i]);
            self.last.fits += 1;
            let mut fitted = [[0f32; 2]; 4];
            let got = catch_unwind(AssertUnwindSafe(|| {
                read_grid(plane, &self.cells, abc, &mut fitted)
            }));
            self.last.grid = Some(fitted.map(|q| q.map(|v| (v * 16.0) as i32)));
            if let Ok(Some(seen)) = got {
                self.unreadable_run = 0;
                self.last.by_grid = true;
                return seen;
            }
        }
        // A finder the scan missed (a pair but no triple, or only wrong
        // triples): the two finders seen place the third, up to a choice of
        // corner and side; the fit corrects the guess.
        let mut guesses = [[Finder::default(); 3]; MAX_GUESSES];
        let ng = guessed_triples(&self.finders[..n], plane, &mut guesses);
        for abc in &guesses[..ng] {
            self.last.fits += 1;
            let mut fitted = [[0f32; 2]; 4];
            let got = catch_unwind(AssertUnwindSafe(|| {
                read_grid(plane, &self.cells, *abc, &mut fitted)
            }));
            if let Ok(Some(seen)) = got {
                self.last.grid = Some(fitted.map(|q| q.map(|v| (v * 16.0) as i32)));
                self.unreadable_run = 0;
                self.last.by_grid = true;
                return seen;
            }
        }
        // The region decoder is for symbols that are not version 1 (foreign
        // codes) and for version-1 symbols the fit missed; it needs about 2
        // pixels a module even upsampled: smaller candidates (a far card,
        // stray patterns in the room) end here.
        self.hits.sort_unstable_by_key(|h| h.total);
        if self.hits[self.hits.len() / 2].total < 7 * REGION_MIN_MODULE_PX {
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
            // `is_dark(row[x], mean)` without the division: v < 7/8 · sum / n.
            let dark = |x: usize| {
                let lo = x.saturating_sub(r);
                let hi = (x + r + 1).min(w);
                let n = u32::try_from(hi - lo).unwrap_or(u32::MAX);
                u32::from(row[x]) * 8 * n < (prefix[hi] - prefix[lo]) * 7
            };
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

    /// Groups the hits into finder-pattern candidates (hits within a quarter
    /// of a pattern across and half a pattern down of a group's first hit,
    /// of like size), keeps the groups of two or more hits in `self.finders` and
    /// returns how many. A group's centre is the mean of its hits.
    fn finders(&mut self) -> usize {
        // (x, y, total) of each group's first hit, hits, sums of x, y, total.
        let mut groups = [(0usize, 0usize, 0usize, 0usize, 0usize, 0usize, 0usize); MAX_FINDERS];
        let mut n = 0;
        for h in &self.hits {
            // A finder's hits cross its 3-module core: within 3/7 of the
            // pattern's width of the first, down and across.
            let found = groups[..n].iter_mut().find(|c| {
                c.0.abs_diff(h.x) * 4 <= c.2
                    && c.1.abs_diff(h.y) * 2 <= c.2
                    && similar(c.2, h.total)
            });
            match found {
                Some(c) => {
                    c.3 += 1;
                    c.4 += h.x;
                    c.5 += h.y;
                    c.6 += h.total;
                }
                None if n < MAX_FINDERS => {
                    groups[n] = (h.x, h.y, h.total, 1, h.x, h.y, h.total);
                    n += 1;
                }
                None => {}
            }
        }
        let mut k = 0;
        for g in groups[..n].iter().filter(|g| g.3 >= 2) {
            let count = g.3 as f32;
            // Pixel `i` covers [i, i + 1): its centre is i + 0.5.
            self.finders[k] = Finder {
                x: g.4 as f32 / count + 0.5,
                y: g.5 as f32 / count + 0.5,
                size: g.6 as f32 / count,
            };
            k += 1;
        }
        k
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

/// Finder-pattern candidates kept per attempt.
pub const MAX_FINDERS: usize = 48;
/// Finder triples fitted per attempt (best-shaped first).
pub const MAX_TRIPLES: usize = 4;

/// A finder-pattern candidate: its centre, pixels (pixel `i` covers
/// `[i, i + 1)`), and its width (7 modules), pixels.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Finder {
    x: f32,
    y: f32,
    size: f32,
}

/// Whether the candidates show at least two finder patterns of sizes within
/// a factor of two, 7 to 40 modules apart. Stray 1:1:3:1:1 crossings in a
/// room rarely repeat in two such places; a card's three finders always do.
fn two_finders(f: &[Finder]) -> bool {
    f.iter().enumerate().any(|(i, a)| {
        f[i + 1..].iter().any(|b| {
            let d2 = (a.x - b.x).powi(2) + (a.y - b.y).powi(2);
            let m = a.size.max(b.size);
            // 7 modules = one pattern width `m`; 40 modules = 40/7 m.
            a.size <= 2.0 * b.size
                && b.size <= 2.0 * a.size
                && d2 >= m * m
                && 49.0 * d2 <= 1600.0 * m * m
        })
    })
}

/// The z of `(b − a) × (c − a)`: positive when `a → b → c` turns clockwise
/// on screen (y down).
fn turn(a: &Finder, b: &Finder, c: &Finder) -> f32 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

/// The triples of candidates shaped like a version-1 symbol's finders: a
/// corner `A` and two neighbours `B` (along the symbol's rows) and `C`
/// (down its columns), 14 modules from `A` each, about square (perspective
/// and pixel noise allowed), ordered so that `A → B → C` turns clockwise on
/// screen (the symbol is not mirrored). Best-shaped first; returns how many.
fn finder_triples(f: &[Finder], out: &mut [[usize; 3]; MAX_TRIPLES]) -> usize {
    let mut best = [(f32::MAX, [0usize; 3]); MAX_TRIPLES];
    let d = |a: &Finder, b: &Finder| ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt();
    for i in 0..f.len() {
        for j in i + 1..f.len() {
            for k in j + 1..f.len() {
                let (dij, dik, djk) = (d(&f[i], &f[j]), d(&f[i], &f[k]), d(&f[j], &f[k]));
                // The corner is opposite the longest side.
                let (a, mut b, mut c, hyp) = if djk >= dij && djk >= dik {
                    (i, j, k, djk)
                } else if dik >= dij {
                    (j, i, k, dik)
                } else {
                    (k, i, j, dij)
                };
                let (ab, ac) = (d(&f[a], &f[b]), d(&f[a], &f[c]));
                let sizes = [f[i].size, f[j].size, f[k].size];
                let (lo, hi) = sizes
                    .iter()
                    .fold((f32::MAX, 0f32), |(lo, hi), &s| (lo.min(s), hi.max(s)));
                let module = sizes.iter().sum::<f32>() / 21.0;
                let legs = (ab + ac) / 28.0;
                let square = (hyp * hyp - ab * ab - ac * ac).abs() / (ab * ab + ac * ac);
                if hi > 2.0 * lo
                    || ab.max(ac) > 1.6 * ab.min(ac)
                    || square > 0.45
                    || legs > 1.7 * module
                    || legs * 1.7 < module
                {
                    continue;
                }
                if turn(&f[a], &f[b], &f[c]) < 0.0 {
                    std::mem::swap(&mut b, &mut c);
                }
                let cost = square + (ab / ac).ln().abs() + (legs / module).ln().abs();
                if let Some(slot) = best.iter().position(|x| cost < x.0) {
                    best[slot..].rotate_right(1);
                    best[slot] = (cost, [a, b, c]);
                }
            }
        }
    }
    let mut n = 0;
    for (cost, t) in best {
        if cost < f32::MAX {
            out[n] = t;
            n += 1;
        }
    }
    n
}

/// Triples guessed from two finders, fitted per attempt at most.
pub const MAX_GUESSES: usize = 6;

/// Triples with one finder guessed, for a symbol of which the scan found
/// two finders: a pair of like size about 14 modules apart is a corner and
/// its neighbour (four guesses: which is the corner, and on which side the
/// third lies), one about 14·√2 apart the two neighbours (two guesses: on
/// which side the corner lies). Each guess is ordered as
/// [`finder_triples`] orders its triples; a guessed centre off the plane is
/// skipped. The pairs nearest their ideal spacing go first; returns how
/// many.
fn guessed_triples(f: &[Finder], p: &LumaPlane<'_>, out: &mut [[Finder; 3]; MAX_GUESSES]) -> usize {
    // (how far from the ideal spacing, the pair, diagonal?)
    let mut pairs = [(f32::MAX, 0usize, 0usize, false); MAX_GUESSES];
    for i in 0..f.len() {
        for j in i + 1..f.len() {
            let (a, b) = (&f[i], &f[j]);
            if a.size > 2.0 * b.size || b.size > 2.0 * a.size {
                continue;
            }
            let module = (a.size + b.size) / 14.0;
            let dist = ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt();
            for (diagonal, ideal) in [(false, 14.0f32), (true, 14.0 * std::f32::consts::SQRT_2)] {
                let off = (dist / (ideal * module)).ln().abs();
                if off > 0.3 {
                    continue;
                }
                if let Some(slot) = pairs.iter().position(|x| off < x.0) {
                    pairs[slot..].rotate_right(1);
                    pairs[slot] = (off, i, j, diagonal);
                }
            }
        }
    }
    let on_plane =
        |q: &Finder| q.x >= 0.0 && q.y >= 0.0 && q.x < p.width as f32 && q.y < p.height as f32;
    let ordered = |a: Finder, b: Finder, c: Finder| {
        if turn(&a, &b, &c) < 0.0 {
            [a, c, b]
        } else {
            [a, b, c]
        }
    };
    let mut n = 0;
    for &(off, i, j, diagonal) in &pairs {
        if off == f32::MAX {
            break;
        }
        let size = 0.5 * (f[i].size + f[j].size);
        let at = |x: f32, y: f32| Finder { x, y, size };
        let mut push = |t: [Finder; 3]| {
            if n < MAX_GUESSES && t.iter().all(on_plane) {
                out[n] = t;
                n += 1;
            }
        };
        if diagonal {
            let (mx, my) = (0.5 * (f[i].x + f[j].x), 0.5 * (f[i].y + f[j].y));
            let (hx, hy) = (0.5 * (f[j].x - f[i].x), 0.5 * (f[j].y - f[i].y));
            for s in [1.0f32, -1.0] {
                push(ordered(at(mx - s * hy, my + s * hx), f[i], f[j]));
            }
        } else {
            for (a, b) in [(f[i], f[j]), (f[j], f[i])] {
                let (vx, vy) = (b.x - a.x, b.y - a.y);
                for s in [1.0f32, -1.0] {
                    push(ordered(a, b, at(a.x - s * vy, a.y + s * vx)));
                }
            }
        }
    }
    n
}

/// Passes of the grid fit's corner search at most (each tries 20 moves).
pub const FIT_PASSES: usize = 16;

/// What a module of a version-1 symbol is known to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Known {
    Dark,
    Light,
    /// Data, error correction or format information.
    Unknown,
}

/// A module (or a quiet-zone cell just outside the symbol) at column `x`,
/// row `y`.
#[derive(Debug, Clone, Copy)]
struct Cell {
    x: i8,
    y: i8,
    known: Known,
}

/// Modules across a version-1 symbol, as an index.
const N: usize = 21;

/// The cells the grid fit scores: every module of a version-1 symbol
/// (finders, separators, timing patterns and the dark module known, the
/// rest unknown) and the quiet zone's first ring, light.
fn v1_cells() -> Vec<Cell> {
    let n = N as i8;
    let mut cells = Vec::with_capacity((N + 2) * (N + 2));
    for y in -1..=n {
        for x in -1..=n {
            let known = if x < 0 || y < 0 || x >= n || y >= n {
                Known::Light
            } else {
                v1_module(x, y)
            };
            cells.push(Cell { x, y, known });
        }
    }
    cells
}

/// The function pattern at module `(x, y)` of a version-1 symbol.
fn v1_module(x: i8, y: i8) -> Known {
    let finder = |fx: i8, fy: i8| -> Option<Known> {
        let (dx, dy) = (x - fx, y - fy);
        if (-1..=7).contains(&dx) && (-1..=7).contains(&dy) {
            if dx < 0 || dy < 0 || dx > 6 || dy > 6 {
                return Some(Known::Light);
            }
            let ring = dx.min(dy).min(6 - dx).min(6 - dy);
            return Some(if ring == 1 { Known::Light } else { Known::Dark });
        }
        None
    };
    if let Some(k) = finder(0, 0).or(finder(14, 0)).or(finder(0, 14)) {
        return k;
    }
    if y == 6 && (8..=12).contains(&x) || x == 6 && (8..=12).contains(&y) {
        return if (x + y) % 2 == 0 {
            Known::Dark
        } else {
            Known::Light
        };
    }
    if (x, y) == (8, 13) {
        return Known::Dark;
    }
    Known::Unknown
}

/// A plane projective map from module coordinates (`0..21` across the
/// symbol) to pixels, from the pixels of the symbol's corners: module
/// points (0, 0), (21, 0), (21, 21) and (0, 21).
#[derive(Debug, Clone, Copy)]
struct Homography([f32; 8]);

impl Homography {
    /// Heckbert's square-to-quad map, scaled to the 21-module square; `None`
    /// for a degenerate quad.
    fn from_corners(c: &[[f32; 2]; 4]) -> Option<Self> {
        let [p0, p1, p2, p3] = *c;
        let (dx1, dx2, dx3) = (p1[0] - p2[0], p3[0] - p2[0], p0[0] - p1[0] + p2[0] - p3[0]);
        let (dy1, dy2, dy3) = (p1[1] - p2[1], p3[1] - p2[1], p0[1] - p1[1] + p2[1] - p3[1]);
        let den = dx1 * dy2 - dx2 * dy1;
        if den.abs() < 1e-6 {
            return None;
        }
        let g = (dx3 * dy2 - dx2 * dy3) / den;
        let h = (dx1 * dy3 - dx3 * dy1) / den;
        let s = 1.0 / N as f32;
        Some(Self([
            (p1[0] - p0[0] + g * p1[0]) * s,
            (p3[0] - p0[0] + h * p3[0]) * s,
            p0[0],
            (p1[1] - p0[1] + g * p1[1]) * s,
            (p3[1] - p0[1] + h * p3[1]) * s,
            p0[1],
            g * s,
            h * s,
        ]))
    }

    /// Module point `(u, v)` to pixels.
    fn map(&self, u: f32, v: f32) -> [f32; 2] {
        let [a, b, c, d, e, f, g, h] = self.0;
        let w = g * u + h * v + 1.0;
        [(a * u + b * v + c) / w, (d * u + e * v + f) / w]
    }
}

/// Bilinear luma at pixel point `q` (pixel `i` covers `[i, i + 1)`), clamped
/// to the plane.
fn bilinear(p: &LumaPlane<'_>, q: [f32; 2]) -> f32 {
    let fx = (q[0] - 0.5).clamp(0.0, (p.width - 1) as f32);
    let fy = (q[1] - 0.5).clamp(0.0, (p.height - 1) as f32);
    let (x0, y0) = (fx as usize, fy as usize);
    let (x1, y1) = ((x0 + 1).min(p.width - 1), (y0 + 1).min(p.height - 1));
    let (ax, ay) = (fx - x0 as f32, fy - y0 as f32);
    let top = f32::from(p.at(x0, y0)) * (1.0 - ax) + f32::from(p.at(x1, y0)) * ax;
    let bottom = f32::from(p.at(x0, y1)) * (1.0 - ax) + f32::from(p.at(x1, y1)) * ax;
    top * (1.0 - ay) + bottom * ay
}

/// The luma of cell `(x, y)` under `h`: its centre, or for modules of 3
/// pixels or more the mean of five points ±0.2 module around it.
fn cell_luma(p: &LumaPlane<'_>, h: &Homography, x: i8, y: i8, wide: bool) -> f32 {
    point_luma(p, h, f32::from(x) + 0.5, f32::from(y) + 0.5, wide)
}

/// The luma at module point `(u, v)` under `h`, as [`cell_luma`].
fn point_luma(p: &LumaPlane<'_>, h: &Homography, u: f32, v: f32, wide: bool) -> f32 {
    let c = bilinear(p, h.map(u, v));
    if !wide {
        return c;
    }
    let mut s = c;
    for (du, dv) in [(-0.2, -0.2), (0.2, -0.2), (-0.2, 0.2), (0.2, 0.2)] {
        s += bilinear(p, h.map(u + du, v + dv));
    }
    s / 5.0
}

/// How well `h` lays the version-1 grid on the plane: known cells on the
/// right side of `mid`, unknown ones far from it (modules sampled at their
/// centres are the most contrasted).
fn grid_score(p: &LumaPlane<'_>, cells: &[Cell], h: &Homography, mid: f32, wide: bool) -> f32 {
    cells
        .iter()
        .map(|c| {
            let v = cell_luma(p, h, c.x, c.y, wide) - mid;
            match c.known {
                Known::Dark => -v,
                Known::Light => v,
                Known::Unknown => v.abs(),
            }
        })
        .sum()
}

/// The mean luma of the known dark and the known light cells under `h`.
fn dark_light(p: &LumaPlane<'_>, cells: &[Cell], h: &Homography, wide: bool) -> (f32, f32) {
    let (mut d, mut nd, mut l, mut nl) = (0f32, 0f32, 0f32, 0f32);
    for c in cells {
        match c.known {
            Known::Dark => {
                d += cell_luma(p, h, c.x, c.y, wide);
                nd += 1.0;
            }
            Known::Light => {
                l += cell_luma(p, h, c.x, c.y, wide);
                nl += 1.0;
            }
            Known::Unknown => {}
        }
    }
    (d / nd.max(1.0), l / nl.max(1.0))
}

/// Fits the version-1 grid to the finder triple `a`, `b`, `c` (see
/// [`finder_triples`]) and decodes it: `None` when it does not decode as a
/// version-1 symbol, else a patient code or `Foreign` (another text).
///
/// The fit starts from the affine map that puts the finders' centres at
/// modules (3.5, 3.5), (17.5, 3.5) and (3.5, 17.5), then moves the four
/// corners of the symbol (and the whole grid) by halving steps from half a
/// module while [`grid_score`] improves: a full perspective map, pulled
/// into place by the finders, separators, timing patterns, the quiet zone
/// and the contrast of the data modules. Each module's luma is then cut at
/// a threshold; several thresholds and grid shifts of a fifth of a module
/// are tried until one decodes (the QR's error correction and the code's
/// check symbol make a wrong read all but impossible, see the module doc).
fn read_grid(
    p: &LumaPlane<'_>,
    cells: &[Cell],
    [a, b, c]: [Finder; 3],
    fitted: &mut [[f32; 2]; 4],
) -> Option<Seen> {
    let aff = |u: f32, v: f32| -> [f32; 2] {
        let (s, t) = ((u - 3.5) / 14.0, (v - 3.5) / 14.0);
        [
            a.x + s * (b.x - a.x) + t * (c.x - a.x),
            a.y + s * (b.y - a.y) + t * (c.y - a.y),
        ]
    };
    let n = N as f32;
    let mut corners = [aff(0.0, 0.0), aff(n, 0.0), aff(n, n), aff(0.0, n)];
    let module = (a.size + b.size + c.size) / 21.0;
    let wide = module >= 3.0;
    let h0 = Homography::from_corners(&corners)?;
    let (dark, light) = dark_light(p, cells, &h0, wide);
    if light - dark < 16.0 {
        return None;
    }
    let mut mid = 0.5 * (dark + light);
    let score = |corners: &[[f32; 2]; 4], mid: f32| -> f32 {
        Homography::from_corners(corners).map_or(f32::MIN, |h| grid_score(p, cells, &h, mid, false))
    };
    // A coarse search over shifts of the whole grid, then corner moves.
    let mut best = score(&corners, mid);
    let start = corners;
    for dy in -2..=2i8 {
        for dx in -2..=2i8 {
            let (sx, sy) = (f32::from(dx) * 0.25 * module, f32::from(dy) * 0.25 * module);
            let moved = start.map(|q| [q[0] + sx, q[1] + sy]);
            let s = score(&moved, mid);
            if s > best {
                best = s;
                corners = moved;
            }
        }
    }
    let mut step = 0.5 * module;
    let mut passes = 0;
    while step >= 0.04 * module && passes < FIT_PASSES {
        passes += 1;
        let mut improved = false;
        // Ten moves: each corner's x and y, and the whole grid's.
        for k in 0..10 {
            for sign in [-1.0f32, 1.0] {
                let mut moved = corners;
                if k < 8 {
                    moved[k / 2][k % 2] += sign * step;
                } else {
                    for q in &mut moved {
                        q[k % 2] += sign * step;
                    }
                }
                let s = score(&moved, mid);
                if s > best {
                    best = s;
                    corners = moved;
                    improved = true;
                }
            }
        }
        if !improved {
            step *= 0.5;
        }
    }
    *fitted = corners;
    let h = Homography::from_corners(&corners)?;
    let (dark, light) = dark_light(p, cells, &h, wide);
    mid = 0.5 * (dark + light);
    // Tries: the fitted grid, then shifted by a fifth of a module.
    let shifts = [(0.0, 0.0), (0.2, 0.0), (-0.2, 0.0), (0.0, 0.2), (0.0, -0.2)];
    let mut luma = [0f32; N * N];
    for (su, sv) in shifts {
        for y in 0..N {
            for x in 0..N {
                let (u, v) = (x as f32 + 0.5 + su, y as f32 + 0.5 + sv);
                luma[y * N + x] = point_luma(p, &h, u, v, wide);
            }
        }
        // Thresholds: the fitted mid level; the local mean of 5 × 5 modules
        // pulled halfway to it (uneven light, blur of lone modules); and the
        // blur model fitted on the known modules (see [`equalised`]).
        let mut bits = [false; N * N];
        for cut in [Cut::Mid, Cut::Local, Cut::Equalised] {
            match cut {
                Cut::Mid | Cut::Local => {
                    for (i, b) in bits.iter_mut().enumerate() {
                        let t = if cut == Cut::Local {
                            0.5 * (mid + local_mean(&luma, i % N, i / N))
                        } else {
                            mid
                        };
                        *b = luma[i] < t;
                    }
                }
                // Starts from the local cut's bits, still in `bits`.
                Cut::Equalised => equalised(&luma, &mut bits),
            }
            let grid = rqrr::SimpleGrid::from_func(N, |x, y| bits[y * N + x]);
            if let Ok((meta, text)) = rqrr::Grid::new(grid).decode() {
                if meta.version.0 != 1 {
                    continue;
                }
                return Some(match PatientCode::parse(&text) {
                    Ok(code) => Seen::Code(code),
                    Err(_) => Seen::Foreign,
                });
            }
        }
    }
    None
}

/// How [`read_grid`] cuts the sampled modules into dark and light.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cut {
    Mid,
    Local,
    Equalised,
}

/// The mean luma of the 5 × 5 modules around module `(x, y)` (fewer at the
/// symbol's edge).
fn local_mean(luma: &[f32; N * N], x: usize, y: usize) -> f32 {
    let (x0, x1) = (x.saturating_sub(2), (x + 3).min(N));
    let (y0, y1) = (y.saturating_sub(2), (y + 3).min(N));
    let mut s = 0.0;
    for yy in y0..y1 {
        for xx in x0..x1 {
            s += luma[yy * N + xx];
        }
    }
    s / ((x1 - x0) * (y1 - y0)) as f32
}

/// Dark neighbours of module `i` under `bits`: (edge-sharing, corner-sharing).
/// Outside the symbol is the light quiet zone.
fn dark_neighbours(bits: &[bool; N * N], i: usize) -> (f32, f32) {
    let (x, y) = ((i % N) as isize, (i / N) as isize);
    let at = |dx: isize, dy: isize| -> f32 {
        let (xx, yy) = (x + dx, y + dy);
        let inside = (0..N as isize).contains(&xx) && (0..N as isize).contains(&yy);
        if inside && bits[yy as usize * N + xx as usize] {
            1.0
        } else {
            0.0
        }
    };
    (
        at(1, 0) + at(-1, 0) + at(0, 1) + at(0, -1),
        at(1, 1) + at(-1, 1) + at(1, -1) + at(-1, -1),
    )
}

/// Decision feedback against the camera's blur, for modules of about 1.5
/// pixels: a lone dark module among light ones is sampled much lighter
/// than a dark module among dark ones, and a fixed cut misreads it.
///
/// Models a module's sampled luma as `α + β·dark + γ·(dark edge
/// neighbours) + δ·(dark corner neighbours)`, fits the four weights by
/// least squares on the known modules (finders, separators, timing, the
/// dark module: 203 of the 441, their neighbours taken from `bits`), then
/// re-decides each unknown module as the nearer of its two predictions
/// given its neighbours' current bits, three rounds. `bits` holds the
/// starting decision and receives the result; unchanged when the fit is
/// degenerate or finds no contrast.
fn equalised(luma: &[f32; N * N], bits: &mut [bool; N * N]) {
    let known = |i: usize| v1_module((i % N) as i8, (i / N) as i8);
    for (i, b) in bits.iter_mut().enumerate() {
        match known(i) {
            Known::Dark => *b = true,
            Known::Light => *b = false,
            Known::Unknown => {}
        }
    }
    for _round in 0..3 {
        // Normal equations of the 4-weight fit over the known modules.
        let mut ata = [[0f64; 4]; 4];
        let mut atb = [0f64; 4];
        for i in (0..N * N).filter(|&i| known(i) != Known::Unknown) {
            let (e, c) = dark_neighbours(bits, i);
            let row = [
                1.0,
                f64::from(u8::from(bits[i])),
                f64::from(e),
                f64::from(c),
            ];
            for r in 0..4 {
                for k in 0..4 {
                    ata[r][k] += row[r] * row[k];
                }
                atb[r] += row[r] * f64::from(luma[i]);
            }
        }
        let Some([alpha, beta, gamma, delta]) = solve4(ata, atb) else {
            return;
        };
        if beta > -8.0 {
            return;
        }
        let mut next = *bits;
        for i in (0..N * N).filter(|&i| known(i) == Known::Unknown) {
            let (e, c) = dark_neighbours(bits, i);
            let light = alpha + gamma * f64::from(e) + delta * f64::from(c);
            next[i] = f64::from(luma[i]) < light + 0.5 * beta;
        }
        if next == *bits {
            return;
        }
        *bits = next;
    }
}

/// Solves the 4 × 4 system `a·w = b` by Gaussian elimination with partial
/// pivoting; `None` when it is singular.
fn solve4(mut a: [[f64; 4]; 4], mut b: [f64; 4]) -> Option<[f64; 4]> {
    for col in 0..4 {
        let piv = (col..4).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-9 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        let (pivot, pb) = (a[col], b[col]);
        for r in col + 1..4 {
            let f = a[r][col] / pivot[col];
            for (x, p) in a[r].iter_mut().zip(pivot).skip(col) {
                *x -= f * p;
            }
            b[r] -= f * pb;
        }
    }
    let mut w = [0f64; 4];
    for r in (0..4).rev() {
        let s: f64 = (r + 1..4).map(|k| a[r][k] * w[k]).sum();
        w[r] = (b[r] - s) / a[r][r];
    }
    Some(w)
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
/// is read within half a second, and an idle station spends 0.6–7 % of a
/// core on it, 320×240 to 1280×720; see the measured time per attempt).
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
    fn homography_maps_the_corners() {
        let quad = [[10.0, 12.0], [80.0, 20.0], [75.0, 95.0], [5.0, 70.0]];
        let h = Homography::from_corners(&quad).unwrap();
        let n = N as f32;
        for (q, (u, v)) in quad.iter().zip([(0.0, 0.0), (n, 0.0), (n, n), (0.0, n)]) {
            let m = h.map(u, v);
            assert!(
                (m[0] - q[0]).abs() < 1e-3 && (m[1] - q[1]).abs() < 1e-3,
                "{m:?} {q:?}"
            );
        }
        // A square's map is the affine scale; a degenerate quad has none.
        let sq = Homography::from_corners(&[[0.0, 0.0], [42.0, 0.0], [42.0, 42.0], [0.0, 42.0]]);
        let m = sq.unwrap().map(10.5, 3.0);
        assert!((m[0] - 21.0).abs() < 1e-4 && (m[1] - 6.0).abs() < 1e-4);
        assert!(Homography::from_corners(&[[1.0, 1.0]; 4]).is_none());
    }

    #[test]
    fn version_1_function_patterns() {
        let cells = v1_cells();
        assert_eq!(cells.len(), 23 * 23);
        let count = |k: Known| cells.iter().filter(|c| c.known == k).count();
        // Finders: 3 × 33 dark; timing 2 × 3 dark and the dark module.
        assert_eq!(count(Known::Dark), 3 * 33 + 6 + 1);
        // Finder light rings 3 × 16, separators 3 × 15, timing 2 × 2, and
        // the quiet zone's ring of 88.
        assert_eq!(count(Known::Light), 3 * 16 + 3 * 15 + 4 + 88);
        assert_eq!(v1_module(3, 3), Known::Dark);
        assert_eq!(v1_module(1, 3), Known::Light);
        assert_eq!(v1_module(7, 3), Known::Light);
        assert_eq!(v1_module(10, 6), Known::Dark);
        assert_eq!(v1_module(6, 9), Known::Light);
        assert_eq!(v1_module(10, 10), Known::Unknown);
    }

    #[test]
    fn finder_triples_are_ordered_and_shaped() {
        let f = |x: f32, y: f32| Finder { x, y, size: 21.0 };
        // A symbol of 3 px modules rolled 90°: its corner finder at the
        // top right, B below it, C to its left.
        let found = [
            f(200.0, 50.0),
            f(158.0, 50.0),
            f(200.0, 92.0),
            f(20.0, 200.0),
        ];
        let mut out = [[0usize; 3]; MAX_TRIPLES];
        let n = finder_triples(&found, &mut out);
        assert!(n >= 1);
        assert_eq!(out[0], [0, 2, 1]);
        // The far stray candidate makes no symbol with them.
        assert!(out[..n].iter().all(|t| !t.contains(&3)));
        // Too far apart for their size (a bigger version): none.
        let big = [f(0.0, 0.0), f(120.0, 0.0), f(0.0, 120.0)];
        assert_eq!(finder_triples(&big, &mut out), 0);
        assert!(two_finders(&found[..2]));
        assert!(!two_finders(&[f(0.0, 0.0), f(5.0, 0.0)]));
    }

    #[test]
    fn two_finders_guess_the_third() {
        let f = |x: f32, y: f32| Finder { x, y, size: 21.0 };
        let plane_px = vec![0u8; 300 * 300];
        let plane = LumaPlane {
            width: 300,
            height: 300,
            stride: 300,
            bytes: &plane_px,
        };
        // A symbol of 3 px modules rolled 90° (as above): corner A at the
        // top right, B below it, C to its left, 14 modules = 42 px apart.
        let (a, b, c) = (f(200.0, 50.0), f(200.0, 92.0), f(158.0, 50.0));
        let near = |g: &[Finder; 3], t: [Finder; 3]| {
            g.iter()
                .zip(t)
                .all(|(p, q)| (p.x - q.x).abs() < 1e-3 && (p.y - q.y).abs() < 1e-3)
        };
        let mut out = [[Finder::default(); 3]; MAX_GUESSES];
        for (seen, kind) in [
            ([a, b], "A and B"),
            ([a, c], "A and C"),
            ([b, c], "B and C"),
        ] {
            let n = guessed_triples(&seen, &plane, &mut out);
            assert!(
                out[..n].iter().any(|g| near(g, [a, b, c])),
                "{kind}: {:?}",
                &out[..n]
            );
            // Every guess is ordered as `finder_triples` orders a triple.
            for g in &out[..n] {
                assert!(turn(&g[0], &g[1], &g[2]) >= 0.0, "{g:?}");
            }
        }
        // A guess off the plane is not made: the corner at the plane's edge.
        let n = guessed_triples(&[f(5.0, 5.0), f(47.0, 5.0)], &plane, &mut out);
        assert!(out[..n]
            .iter()
            .all(|g| g.iter().all(|q| q.x >= 0.0 && q.y >= 0.0)));
        // Like size, but not 14 or 14·√2 modules apart: no guess.
        assert_eq!(guessed_triples(&[a, f(100.0, 50.0)], &plane, &mut out), 0);
    }

    #[test]
    fn solve4_solves_and_refuses_singular_systems() {
        let a = [
            [4.0, 1.0, 0.0, 2.0],
            [1.0, 3.0, 1.0, 0.0],
            [0.0, 1.0, 5.0, 1.0],
            [2.0, 0.0, 1.0, 6.0],
        ];
        let w = [1.0, -2.0, 0.5, 3.0];
        let b: [f64; 4] = std::array::from_fn(|r| (0..4).map(|k| a[r][k] * w[k]).sum());
        let got = solve4(a, b).expect("regular");
        assert!(
            got.iter().zip(w).all(|(g, t)| (g - t).abs() < 1e-9),
            "{got:?}"
        );
        let mut singular = a;
        singular[3] = singular[0];
        assert_eq!(solve4(singular, b), None);
    }

    /// The version-1 modules: function patterns, and data from `seed`.
    fn v1_bits(seed: u64) -> [bool; N * N] {
        let mut rng = crate::pipeline::rng::SplitMix64::new(seed);
        std::array::from_fn(|i| match v1_module((i % N) as i8, (i / N) as i8) {
            Known::Dark => true,
            Known::Light => false,
            Known::Unknown => rng.next_u64() & 1 == 1,
        })
    }

    #[test]
    fn equalising_reads_lone_modules_a_fixed_cut_misses() {
        // Strong blur: each dark neighbour darkens a module's centre by 22
        // (edge) or 8 (corner) levels, a module's own darkness by 90.
        let truth = v1_bits(7);
        let luma: [f32; N * N] = std::array::from_fn(|i| {
            let (e, c) = dark_neighbours(&truth, i);
            200.0 - 90.0 * f32::from(u8::from(truth[i])) - 22.0 * e - 8.0 * c
        });
        // The fixed cut halfway between the finders' dark and light levels.
        let known = |i: usize| v1_module((i % N) as i8, (i / N) as i8);
        let mean = |k: Known| {
            let v: Vec<f32> = (0..N * N)
                .filter(|&i| known(i) == k)
                .map(|i| luma[i])
                .collect();
            v.iter().sum::<f32>() / v.len() as f32
        };
        let mid = 0.5 * (mean(Known::Dark) + mean(Known::Light));
        let mut bits: [bool; N * N] = std::array::from_fn(|i| luma[i] < mid);
        let wrong = |b: &[bool; N * N]| (0..N * N).filter(|&i| b[i] != truth[i]).count();
        assert!(
            wrong(&bits) > 5,
            "the fixed cut should fail here: {}",
            wrong(&bits)
        );
        equalised(&luma, &mut bits);
        assert_eq!(wrong(&bits), 0);
        // No contrast: the bits are left as they came.
        let flat = [128.0f32; N * N];
        let mut same = truth;
        equalised(&flat, &mut same);
        assert_eq!(same, truth);
    }

    proptest! {
        #[test]
        fn bilinear_stays_in_range_and_never_panics(
            px in proptest::collection::vec(any::<u8>(), 64),
            x in -20.0f32..40.0,
            y in -20.0f32..40.0,
        ) {
            let plane = LumaPlane { width: 8, height: 8, stride: 8, bytes: &px };
            let v = bilinear(&plane, [x, y]);
            let (lo, hi) = px.iter().fold((255u8, 0u8), |(l, h), &p| (l.min(p), h.max(p)));
            prop_assert!(v >= f32::from(lo) - 1e-3 && v <= f32::from(hi) + 1e-3);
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
