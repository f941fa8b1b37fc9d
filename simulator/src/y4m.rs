//! YUV4MPEG2 (Y4M) streams: [`Y4mSource`] reads them (files or stdin, as
//! `ffmpeg -f yuv4mpegpipe` writes them), [`Y4mWriter`] writes them for the
//! synthetic generator.
//!
//! # Reading
//!
//! The stream header is parsed once (`W`, `H`, `F`, `I`, `A`, `C` and `X`
//! parameters; unknown `X` parameters are skipped, `XCOLORRANGE=FULL` selects
//! full range, `LIMITED` or no colour range selects limited range, ffmpeg's
//! default). Supported colour spaces are the 8-bit ones: `C420jpeg`,
//! `C420paldv`, `C420mpeg2`, `C420` (all 4:2:0, chroma planes
//! `ceil(w/2) x ceil(h/2)`), `C422` (`ceil(w/2) x h`), `C444` and `Cmono`;
//! a header without `C` is `C420jpeg`, as the format says.
//!
//! Frames are then read one at a time into one buffer allocated at open, so
//! reading does not allocate per frame and never holds more than one frame.
//! Each frame is converted into the caller's [`FrameBuf`]:
//!
//! - luma: the Y plane, limited range expanded to `0..=255` through a table
//!   (`(Y - 16) * 255 / 219`, rounded, clamped);
//! - RGB: the integer BT.601 inverse (16-bit fixed-point coefficients), with
//!   4:2:0 / 4:2:2 chroma upsampled by the 3:1 triangle filter for
//!   centre-sited chroma (`C420jpeg`, `C420paldv`, and vertically for every
//!   4:2:0 layout) and linear interpolation for horizontally co-sited chroma
//!   (`C420mpeg2`, `C420`, `C422`). `C420paldv`'s alternating vertical siting
//!   is treated as centred, a sub-pixel difference the pipeline cannot see.
//!
//! Every malformed or truncated stream is a [`SimError`] naming the input,
//! the byte offset and what was expected, e.g.
//! `clip.y4m: byte 57: truncated frame 3: expected 115200 bytes of pixel data, got 100`.
//! Offsets count bytes from the start of the stream; for a truncated frame it
//! is the offset where that frame's pixel data starts. Frame numbers are
//! 0-based, like [`FrameInfo::index`].
//!
//! # Writing
//!
//! The writer produces full-range BT.601 YCbCr (`XCOLORRANGE=FULL`) in
//! `C444`, `C420jpeg` or `Cmono`, so that its Y plane is exactly the luma the
//! pipeline computes from RGB ([`kinogram::pipeline::image::luma_of`]).

use std::fs::File;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;

use kinogram::pipeline::image::luma_of;
use kinogram_hal::{
    ErrorKind, ErrorType, Fps, FrameBuf, FrameFormat, FrameInfo, FrameSource, PixelFormat,
};

use crate::SimError;

/// Chroma layout of a Y4M stream written by [`Y4mWriter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Chroma {
    /// Full-resolution chroma.
    C444,
    /// Chroma halved in both directions, JPEG siting.
    C420,
    /// Luma only.
    Mono,
}

impl Chroma {
    fn tag(self) -> &'static str {
        match self {
            Chroma::C444 => "C444",
            Chroma::C420 => "C420jpeg",
            Chroma::Mono => "Cmono",
        }
    }
}

/// Full-range BT.601 chroma of an RGB pixel: `(Cb, Cr)`.
pub fn chroma_of(r: u8, g: u8, b: u8) -> (u8, u8) {
    let (r, g, b) = (i32::from(r), i32::from(g), i32::from(b));
    // Weights in 1/256: Cb = -0.1687 R - 0.3313 G + 0.5 B, Cr = 0.5 R - 0.4187 G - 0.0813 B.
    let cb = 128 + ((-43 * r - 85 * g + 128 * b + 128) >> 8);
    let cr = 128 + ((128 * r - 107 * g - 21 * b + 128) >> 8);
    (clamp_u8(cb), clamp_u8(cr))
}

fn clamp_u8(v: i32) -> u8 {
    u8::try_from(v.clamp(0, 255)).unwrap_or(u8::MAX)
}

/// Writes frames to a Y4M stream.
pub struct Y4mWriter<W: Write> {
    out: W,
    width: usize,
    height: usize,
    chroma: Chroma,
    scratch: Vec<u8>,
}

impl<W: Write> Y4mWriter<W> {
    /// Writes the stream header. Any size works; `C420` chroma planes are
    /// `ceil(w/2) x ceil(h/2)`, averaging the pixels each sample covers.
    pub fn new(
        mut out: W,
        width: u32,
        height: u32,
        fps: Fps,
        chroma: Chroma,
    ) -> std::io::Result<Self> {
        writeln!(
            out,
            "YUV4MPEG2 W{width} H{height} F{}:{} Ip A1:1 {} XCOLORRANGE=FULL",
            fps.num,
            fps.den,
            chroma.tag()
        )?;
        Ok(Self {
            out,
            width: width as usize,
            height: height as usize,
            chroma,
            scratch: Vec::new(),
        })
    }

    /// Appends one frame. Colour frames are converted from their RGB plane;
    /// grey frames (or `Mono` streams) use the luma plane and neutral chroma.
    pub fn write_frame(&mut self, frame: &FrameBuf) -> std::io::Result<()> {
        let (w, h) = (self.width, self.height);
        self.out.write_all(b"FRAME\n")?;
        let rgb = frame.has_rgb().then_some(&frame.rgb);
        self.scratch.clear();
        match rgb {
            Some(rgb) => self
                .scratch
                .extend(rgb.chunks_exact(3).map(|p| luma_of(p[0], p[1], p[2]))),
            None => self.scratch.extend_from_slice(&frame.luma),
        }
        self.out.write_all(&self.scratch)?;
        let step = match self.chroma {
            Chroma::Mono => return Ok(()),
            Chroma::C444 => 1,
            Chroma::C420 => 2,
        };
        let (cw, ch) = (w.div_ceil(step), h.div_ceil(step));
        for plane in 0..2 {
            self.scratch.clear();
            for cy in 0..ch {
                for cx in 0..cw {
                    let v = match rgb {
                        None => 128,
                        Some(rgb) => {
                            let (mut sum, mut n) = (0u32, 0u32);
                            for y in cy * step..((cy + 1) * step).min(h) {
                                for x in cx * step..((cx + 1) * step).min(w) {
                                    let i = 3 * (y * w + x);
                                    let (cb, cr) = chroma_of(rgb[i], rgb[i + 1], rgb[i + 2]);
                                    sum += u32::from(if plane == 0 { cb } else { cr });
                                    n += 1;
                                }
                            }
                            u8::try_from((sum + n / 2) / n.max(1)).unwrap_or(u8::MAX)
                        }
                    };
                    self.scratch.push(v);
                }
            }
            self.out.write_all(&self.scratch)?;
        }
        Ok(())
    }

    /// Flushes and returns the inner writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

// ---------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------

/// The stream magic, including the space that ends it.
const MAGIC: &[u8] = b"YUV4MPEG2 ";
/// Longest stream header accepted (ffmpeg's are under 100 bytes).
const MAX_HEADER_BYTES: usize = 4096;
/// Longest parameter list accepted after a `FRAME` tag.
const MAX_FRAME_HEADER_BYTES: usize = 1024;
/// Largest width or height accepted, so a corrupt header cannot ask for
/// gigabytes of frame buffer.
pub const MAX_DIMENSION: u32 = 16384;

/// The colour space (`C` parameter) of a Y4M stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColorSpace {
    /// `C420jpeg`: 4:2:0, chroma centred between luma samples (the default).
    C420Jpeg,
    /// `C420paldv`: 4:2:0, PAL DV siting.
    C420Paldv,
    /// `C420mpeg2`: 4:2:0, chroma co-sited with even luma columns.
    C420Mpeg2,
    /// `C420`: 4:2:0 as the format spec defines it (MPEG-2 siting).
    C420,
    /// `C422`: chroma halved horizontally.
    C422,
    /// `C444`: full-resolution chroma.
    C444,
    /// `Cmono`: luma only.
    Mono,
}

impl ColorSpace {
    /// The header tag, e.g. `C420mpeg2`.
    pub fn tag(self) -> &'static str {
        match self {
            ColorSpace::C420Jpeg => "C420jpeg",
            ColorSpace::C420Paldv => "C420paldv",
            ColorSpace::C420Mpeg2 => "C420mpeg2",
            ColorSpace::C420 => "C420",
            ColorSpace::C422 => "C422",
            ColorSpace::C444 => "C444",
            ColorSpace::Mono => "Cmono",
        }
    }

    fn from_tag(tag: &[u8]) -> Option<Self> {
        Some(match tag {
            b"C420jpeg" => ColorSpace::C420Jpeg,
            b"C420paldv" => ColorSpace::C420Paldv,
            b"C420mpeg2" => ColorSpace::C420Mpeg2,
            b"C420" => ColorSpace::C420,
            b"C422" => ColorSpace::C422,
            b"C444" => ColorSpace::C444,
            b"Cmono" => ColorSpace::Mono,
            _ => return None,
        })
    }

    /// Size of each chroma plane for a `width x height` frame; `(0, 0)` for
    /// `Cmono`.
    pub fn chroma_size(self, width: u32, height: u32) -> (u32, u32) {
        match self {
            ColorSpace::Mono => (0, 0),
            ColorSpace::C444 => (width, height),
            ColorSpace::C422 => (width.div_ceil(2), height),
            _ => (width.div_ceil(2), height.div_ceil(2)),
        }
    }

    /// Whether chroma is halved horizontally / vertically.
    fn subsampling(self) -> (bool, bool) {
        match self {
            ColorSpace::Mono | ColorSpace::C444 => (false, false),
            ColorSpace::C422 => (true, false),
            _ => (true, true),
        }
    }

    /// Whether horizontally halved chroma sits on the even luma columns
    /// (rather than between two columns).
    fn cosited(self) -> bool {
        matches!(
            self,
            ColorSpace::C420Mpeg2 | ColorSpace::C420 | ColorSpace::C422
        )
    }
}

/// Whether sample values span `16..=235` (limited, "TV") or `0..=255` (full).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColorRange {
    /// Y in `16..=235`, Cb/Cr in `16..=240` (ffmpeg's default).
    Limited,
    /// Every component in `0..=255` (JPEG).
    Full,
}

/// A parsed Y4M stream header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Y4mHeader {
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// Frame rate (`F`).
    pub fps: Fps,
    /// Colour space (`C`).
    pub color_space: ColorSpace,
    /// Sample range (`XCOLORRANGE`).
    pub range: ColorRange,
}

impl Y4mHeader {
    /// Parses a header line: the bytes from the magic up to, not including,
    /// the terminating `'\n'`. Errors are `(byte offset in the line, message)`.
    pub fn parse(line: &[u8]) -> Result<Self, (usize, String)> {
        let Some(params) = line.strip_prefix(MAGIC) else {
            return Err((0, not_y4m()));
        };
        let (mut width, mut height, mut fps) = (None, None, None);
        let mut color_space = ColorSpace::C420Jpeg;
        let mut range = ColorRange::Limited;
        let mut at = MAGIC.len();
        for token in params.split(|&b| b == b' ') {
            let offset = at;
            at += token.len() + 1;
            let Some((&tag, value)) = token.split_first() else {
                continue; // doubled space
            };
            let bad = |what: &str, expected: &str| {
                Err((
                    offset,
                    format!("bad {what} '{}' (expected {expected})", show(token)),
                ))
            };
            match tag {
                b'W' => match parse_dimension(value) {
                    Some(v) => width = Some(v),
                    None => return bad("width", &format!("W1 to W{MAX_DIMENSION}")),
                },
                b'H' => match parse_dimension(value) {
                    Some(v) => height = Some(v),
                    None => return bad("height", &format!("H1 to H{MAX_DIMENSION}")),
                },
                b'F' => match parse_ratio(value).and_then(|(n, d)| Fps::new(n, d)) {
                    Some(v) => fps = Some(v),
                    None => return bad("frame rate", "F<num>:<den>, both above 0"),
                },
                b'A' if parse_ratio(value).is_none() => {
                    return bad("pixel aspect", "A<num>:<den>");
                }
                b'I' if !matches!(value, b"p" | b"t" | b"b" | b"m" | b"?") => {
                    return bad("interlacing", "Ip, It, Ib, Im or I?");
                }
                b'C' => match ColorSpace::from_tag(token) {
                    Some(c) => color_space = c,
                    None => {
                        return Err((
                            offset,
                            format!(
                                "unsupported colour space '{}' (expected C420jpeg, C420paldv, \
                                 C420mpeg2, C420, C422, C444 or Cmono; 8-bit only)",
                                show(token)
                            ),
                        ))
                    }
                },
                b'X' => {
                    if let Some(v) = value.strip_prefix(b"COLORRANGE=") {
                        range = match v {
                            b"FULL" => ColorRange::Full,
                            b"LIMITED" => ColorRange::Limited,
                            _ => return bad("colour range", "XCOLORRANGE=FULL or LIMITED"),
                        };
                    }
                }
                // Valid `A` and `I` carry nothing we use; other letters are
                // skipped as ffmpeg skips them.
                _ => {}
            }
        }
        let end = line.len();
        let missing = |what: &str, tag: char| {
            (
                end,
                format!("missing {what} (expected a '{tag}' parameter in the header)"),
            )
        };
        Ok(Self {
            width: width.ok_or_else(|| missing("width", 'W'))?,
            height: height.ok_or_else(|| missing("height", 'H'))?,
            fps: fps.ok_or_else(|| missing("frame rate", 'F'))?,
            color_space,
            range,
        })
    }

    /// Bytes of pixel data per frame (Y plane plus both chroma planes).
    pub fn frame_bytes(&self) -> usize {
        let (cw, ch) = self.color_space.chroma_size(self.width, self.height);
        self.width as usize * self.height as usize + 2 * cw as usize * ch as usize
    }

    /// The [`FrameFormat`] a source of this stream delivers.
    pub fn format(&self) -> FrameFormat {
        FrameFormat {
            width: self.width,
            height: self.height,
            pixel: match self.color_space {
                ColorSpace::Mono => PixelFormat::Gray8,
                _ => PixelFormat::LumaRgb8,
            },
            fps: self.fps,
        }
    }
}

fn not_y4m() -> String {
    "not a Y4M stream (expected 'YUV4MPEG2 ')".to_string()
}

/// At most 40 characters of `bytes`, for error messages.
fn show(bytes: &[u8]) -> String {
    let s = String::from_utf8_lossy(bytes);
    if s.chars().count() > 40 {
        format!("{}...", s.chars().take(40).collect::<String>())
    } else {
        s.into_owned()
    }
}

fn parse_u32(digits: &[u8]) -> Option<u32> {
    if digits.is_empty() || !digits.iter().all(u8::is_ascii_digit) {
        return None;
    }
    std::str::from_utf8(digits).ok()?.parse().ok()
}

fn parse_dimension(digits: &[u8]) -> Option<u32> {
    parse_u32(digits).filter(|v| (1..=MAX_DIMENSION).contains(v))
}

fn parse_ratio(value: &[u8]) -> Option<(u32, u32)> {
    let colon = value.iter().position(|&b| b == b':')?;
    Some((parse_u32(&value[..colon])?, parse_u32(&value[colon + 1..])?))
}

/// Integer BT.601 YCbCr -> RGB conversion for one colour range.
///
/// `R = (ys * (Y - y0) + crr * (Cr - 128)) >> 16` and so on, coefficients in
/// 1/65536; the luma plane goes through a 256-entry table.
#[derive(Debug, Clone)]
struct Converter {
    luma: [u8; 256],
    y0: i32,
    ys: i32,
    crr: i32,
    cbg: i32,
    crg: i32,
    cbb: i32,
}

impl Converter {
    fn new(range: ColorRange) -> Self {
        let mut luma = [0u8; 256];
        for (v, out) in (0i32..).zip(luma.iter_mut()) {
            *out = match range {
                ColorRange::Full => clamp_u8(v),
                // (Y - 16) * 255 / 219, rounded.
                ColorRange::Limited => clamp_u8(((v.clamp(16, 235) - 16) * 255 + 109) / 219),
            };
        }
        match range {
            // 1.402, 0.344136, 0.714136, 1.772 (JPEG / JFIF).
            ColorRange::Full => Self {
                luma,
                y0: 0,
                ys: 65536,
                crr: 91881,
                cbg: 22554,
                crg: 46802,
                cbb: 116130,
            },
            // 255/219 = 1.164383; 1.596027, 0.391762, 0.812968, 2.017232.
            ColorRange::Limited => Self {
                luma,
                y0: 16,
                ys: 76309,
                crr: 104597,
                cbg: 25675,
                crg: 53279,
                cbb: 132201,
            },
        }
    }

    fn rgb(&self, y: u8, cb: i32, cr: i32) -> [u8; 3] {
        const HALF: i32 = 1 << 15;
        let yv = self.ys * (i32::from(y) - self.y0) + HALF;
        let (cb, cr) = (cb - 128, cr - 128);
        [
            clamp_u8((yv + self.crr * cr) >> 16),
            clamp_u8((yv - self.cbg * cb - self.crg * cr) >> 16),
            clamp_u8((yv + self.cbb * cb) >> 16),
        ]
    }
}

/// A [`FrameSource`] over a Y4M stream: a file, stdin, or any reader.
///
/// ```
/// use std::io::Cursor;
/// use kinogram_hal::{FrameBuf, FrameSource, PixelFormat};
/// use kinogram_sim::y4m::Y4mSource;
///
/// let clip = b"YUV4MPEG2 W2 H1 F25:1 Cmono XCOLORRANGE=FULL\nFRAME\n\x10\x20".to_vec();
/// let mut src = Y4mSource::from_reader(Box::new(Cursor::new(clip)), "clip.y4m")?;
/// assert_eq!(src.format().pixel, PixelFormat::Gray8);
/// let mut buf = FrameBuf::new(src.format());
/// let info = src.read_frame(&mut buf)?.expect("one frame");
/// assert_eq!((info.index, info.timestamp_us, &buf.luma[..]), (0, 0, &[0x10, 0x20][..]));
/// assert!(src.read_frame(&mut buf)?.is_none());
/// # Ok::<(), kinogram_sim::SimError>(())
/// ```
pub struct Y4mSource {
    name: String,
    input: BufReader<Box<dyn Read + Send>>,
    /// Bytes consumed from the stream so far.
    pos: u64,
    header: Y4mHeader,
    conv: Converter,
    /// Index of the next frame to read.
    next: u64,
    /// The stream ended cleanly; later reads return `Ok(None)`.
    ended: bool,
    /// The stream broke; later reads return this error again rather than
    /// parsing from the middle of a frame.
    failed: Option<SimError>,
    /// One frame's planes, Y then Cb then Cr.
    raw: Vec<u8>,
    /// One row of vertically filtered Cb and Cr, in quarter units.
    row_cb: Vec<u16>,
    row_cr: Vec<u16>,
}

impl std::fmt::Debug for Y4mSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Y4mSource")
            .field("name", &self.name)
            .field("header", &self.header)
            .field("pos", &self.pos)
            .field("next", &self.next)
            .finish_non_exhaustive()
    }
}

impl Y4mSource {
    /// Opens a Y4M file; a path of `-` reads standard input (named `stdin`
    /// in errors). Reads and checks the stream header.
    pub fn open(path: &Path) -> Result<Self, SimError> {
        if path.as_os_str() == "-" {
            return Self::from_reader(Box::new(std::io::stdin()), "stdin");
        }
        let name = path.display().to_string();
        let file = File::open(path).map_err(|e| SimError::io(&name, &e))?;
        if file.metadata().is_ok_and(|m| m.is_dir()) {
            return Err(SimError::format(&name, "is a folder, not a Y4M file"));
        }
        Self::from_reader(Box::new(file), &name)
    }

    /// Reads a Y4M stream from `reader`; `name` is used in errors. Reads and
    /// checks the stream header.
    pub fn from_reader(reader: Box<dyn Read + Send>, name: &str) -> Result<Self, SimError> {
        let mut input = BufReader::with_capacity(1 << 16, reader);
        let mut pos = 0u64;
        let mut line = Vec::with_capacity(128);
        // The magic first, so a binary file is "not a Y4M stream" rather
        // than "header too long".
        let got = read_upto(&mut input, &mut line, MAGIC.len(), None)
            .map_err(|e| io_error(name, pos, &e))?;
        if line != MAGIC {
            let detail = if got == 0 {
                " (the input is empty)"
            } else {
                ""
            };
            return Err(SimError::format(
                name,
                format!("byte 0: {}{detail}", not_y4m()),
            ));
        }
        pos += got as u64;
        let got = read_upto(&mut input, &mut line, MAX_HEADER_BYTES, Some(b'\n'))
            .map_err(|e| io_error(name, pos, &e))?;
        pos += got as u64;
        match line.last() {
            Some(b'\n') => {
                line.pop();
            }
            _ if line.len() >= MAX_HEADER_BYTES + MAGIC.len() => {
                return Err(SimError::format(
                    name,
                    format!(
                        "byte {pos}: stream header too long (expected '\\n' within \
                         {MAX_HEADER_BYTES} bytes)"
                    ),
                ))
            }
            _ => {
                return Err(SimError::format(
                    name,
                    format!("byte {pos}: truncated stream header (expected '\\n' ending it)"),
                ))
            }
        }
        let header = Y4mHeader::parse(&line)
            .map_err(|(at, msg)| SimError::format(name, format!("byte {at}: {msg}")))?;
        let (cw, _) = header.color_space.chroma_size(header.width, header.height);
        Ok(Self {
            name: name.to_string(),
            input,
            pos,
            conv: Converter::new(header.range),
            header,
            next: 0,
            ended: false,
            failed: None,
            raw: vec![0; header.frame_bytes()],
            row_cb: vec![0; cw as usize],
            row_cr: vec![0; cw as usize],
        })
    }

    /// The parsed stream header.
    pub fn header(&self) -> &Y4mHeader {
        &self.header
    }

    /// The name used in errors (the path, or `stdin`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Bytes consumed from the stream so far.
    pub fn position(&self) -> u64 {
        self.pos
    }

    fn err(&self, at: u64, message: impl std::fmt::Display) -> SimError {
        SimError::format(&self.name, format!("byte {at}: {message}"))
    }

    /// Reads one `FRAME` header; `false` on a clean end of stream.
    fn read_frame_header(&mut self) -> Result<bool, SimError> {
        const TAG: &[u8] = b"FRAME";
        let start = self.pos;
        let index = self.next;
        // A small stack buffer: no allocation per frame.
        let mut tag = [0u8; 5];
        let mut got = 0;
        while got < TAG.len() {
            match next_byte(&mut self.input) {
                Ok(Some(b)) => {
                    tag[got] = b;
                    got += 1;
                }
                Ok(None) => break,
                Err(e) => return Err(io_error(&self.name, start + got as u64, &e)),
            }
        }
        self.pos += got as u64;
        if got == 0 {
            return Ok(false);
        }
        if tag[..got] != TAG[..got] {
            return Err(self.err(
                start,
                format!(
                    "frame {index}: expected 'FRAME', found '{}'",
                    show(&tag[..got]).escape_debug()
                ),
            ));
        }
        if got < TAG.len() {
            return Err(self.err(
                self.pos,
                format!("truncated frame header of frame {index} (expected 'FRAME')"),
            ));
        }
        // Either '\n' at once, or ' ' and parameters (ignored) up to '\n'.
        let mut params = 0usize;
        loop {
            let at = self.pos;
            let b = next_byte(&mut self.input).map_err(|e| io_error(&self.name, at, &e))?;
            let Some(b) = b else {
                return Err(self.err(
                    at,
                    format!("truncated frame header of frame {index} (expected '\\n' ending it)"),
                ));
            };
            self.pos += 1;
            match (params, b) {
                (_, b'\n') => return Ok(true),
                (0, b' ') => params = 1,
                (0, _) => {
                    return Err(self.err(
                        at,
                        format!(
                            "frame {index}: expected '\\n' or ' ' after 'FRAME', found '{}'",
                            char::from(b).escape_debug()
                        ),
                    ))
                }
                _ if params > MAX_FRAME_HEADER_BYTES => {
                    return Err(self.err(
                        at,
                        format!(
                            "frame {index}: frame header too long (expected '\\n' within \
                             {MAX_FRAME_HEADER_BYTES} bytes)"
                        ),
                    ))
                }
                _ => params += 1,
            }
        }
    }

    /// Reads one frame's planes into `self.raw`.
    fn read_planes(&mut self) -> Result<(), SimError> {
        let start = self.pos;
        let mut got = 0;
        while got < self.raw.len() {
            match self.input.read(&mut self.raw[got..]) {
                Ok(0) => break,
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(io_error(&self.name, start + got as u64, &e)),
            }
        }
        self.pos += got as u64;
        if got < self.raw.len() {
            return Err(self.err(
                start,
                format!(
                    "truncated frame {}: expected {} bytes of pixel data, got {got}",
                    self.next,
                    self.raw.len()
                ),
            ));
        }
        Ok(())
    }

    /// Converts `self.raw` into `buf`.
    fn convert(&mut self, buf: &mut FrameBuf) {
        let (w, h) = (self.header.width as usize, self.header.height as usize);
        let (y_plane, chroma) = self.raw.split_at(w * h);
        for (out, &y) in buf.luma.iter_mut().zip(y_plane) {
            *out = self.conv.luma[usize::from(y)];
        }
        if !buf.has_rgb() {
            return;
        }
        if self.header.color_space == ColorSpace::Mono {
            for (px, &l) in buf.rgb.chunks_exact_mut(3).zip(&buf.luma) {
                px.fill(l);
            }
            return;
        }
        let (cw, ch) = self.header.color_space.chroma_size(w as u32, h as u32);
        let (cw, ch) = (cw as usize, ch as usize);
        let (cb_plane, cr_plane) = chroma.split_at(cw * ch);
        let (half_x, half_y) = self.header.color_space.subsampling();
        let cosited = self.header.color_space.cosited();
        for y in 0..h {
            // Vertical stage, in quarter units: the 3:1 filter for centred
            // 4:2:0 chroma, 4 * c otherwise.
            if half_y {
                let j = y / 2;
                let k = if y % 2 == 0 {
                    j.saturating_sub(1)
                } else {
                    (j + 1).min(ch - 1)
                };
                for (plane, row) in [(cb_plane, &mut self.row_cb), (cr_plane, &mut self.row_cr)] {
                    let (near, far) = (&plane[j * cw..][..cw], &plane[k * cw..][..cw]);
                    for ((o, &a), &b) in row.iter_mut().zip(near).zip(far) {
                        *o = 3 * u16::from(a) + u16::from(b);
                    }
                }
            } else {
                for (plane, row) in [(cb_plane, &mut self.row_cb), (cr_plane, &mut self.row_cr)] {
                    for (o, &a) in row.iter_mut().zip(&plane[y * cw..][..cw]) {
                        *o = 4 * u16::from(a);
                    }
                }
            }
            let luma_row = &y_plane[y * w..][..w];
            let rgb_row = &mut buf.rgb[3 * y * w..][..3 * w];
            for (x, (px, &yv)) in rgb_row.chunks_exact_mut(3).zip(luma_row).enumerate() {
                // Horizontal stage, to sixteenths.
                let sixteenths = |row: &[u16]| -> i32 {
                    let s = if !half_x {
                        4 * row[x]
                    } else {
                        let i = x / 2;
                        let next = (i + 1).min(cw - 1);
                        match (cosited, x % 2 == 0) {
                            (true, true) => 4 * row[i],
                            (true, false) => 2 * (row[i] + row[next]),
                            (false, true) => 3 * row[i] + row[i.saturating_sub(1)],
                            (false, false) => 3 * row[i] + row[next],
                        }
                    };
                    (i32::from(s) + 8) >> 4
                };
                let (cb, cr) = (sixteenths(&self.row_cb), sixteenths(&self.row_cr));
                px.copy_from_slice(&self.conv.rgb(yv, cb, cr));
            }
        }
    }
}

impl ErrorType for Y4mSource {
    type Error = SimError;
}

impl FrameSource for Y4mSource {
    fn format(&self) -> FrameFormat {
        self.header.format()
    }

    /// Reads the next frame. A buffer made for either pixel format of the
    /// stream's size is accepted (a grey buffer gets only luma, a colour
    /// buffer on a `Cmono` stream gets grey RGB).
    fn read_frame(&mut self, buf: &mut FrameBuf) -> Result<Option<FrameInfo>, SimError> {
        let (w, h) = (self.header.width, self.header.height);
        let n = w as usize * h as usize;
        if buf.width() != w
            || buf.height() != h
            || buf.luma.len() != n
            || !(buf.rgb.is_empty() || buf.rgb.len() == 3 * n)
        {
            return Err(SimError::new(
                &self.name,
                ErrorKind::Other,
                format!(
                    "frame buffer is {}x{}, the stream's frames are {w}x{h}",
                    buf.width(),
                    buf.height()
                ),
            ));
        }
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        if self.ended {
            return Ok(None);
        }
        match self.read_frame_header().and_then(|more| {
            if more {
                self.read_planes()?;
            }
            Ok(more)
        }) {
            Ok(true) => {}
            Ok(false) => {
                self.ended = true;
                return Ok(None);
            }
            Err(e) => {
                self.failed = Some(e.clone());
                return Err(e);
            }
        }
        self.convert(buf);
        let index = self.next;
        self.next += 1;
        Ok(Some(FrameInfo {
            index,
            timestamp_us: self.header.fps.frame_time_us(index),
        }))
    }
}

fn io_error(name: &str, at: u64, err: &std::io::Error) -> SimError {
    let mut e = SimError::io(name, err);
    e.message = format!("byte {at}: {}", e.message);
    e
}

fn next_byte(input: &mut impl BufRead) -> std::io::Result<Option<u8>> {
    loop {
        match input.fill_buf() {
            Ok([]) => return Ok(None),
            Ok(buf) => {
                let b = buf[0];
                input.consume(1);
                return Ok(Some(b));
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
}

/// Appends up to `limit` bytes to `out`, stopping after `stop` if given.
/// Returns how many bytes were read.
fn read_upto(
    input: &mut impl BufRead,
    out: &mut Vec<u8>,
    limit: usize,
    stop: Option<u8>,
) -> std::io::Result<usize> {
    let mut n = 0;
    while n < limit {
        let Some(b) = next_byte(input)? else { break };
        out.push(b);
        n += 1;
        if Some(b) == stop {
            break;
        }
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    #[test]
    fn writes_header_and_420_planes() {
        let fmt = FrameFormat {
            width: 2,
            height: 2,
            pixel: PixelFormat::LumaRgb8,
            fps: Fps::new(25, 1).unwrap(),
        };
        let mut f = FrameBuf::new(fmt);
        f.rgb.copy_from_slice(&[255; 12]);
        let mut w = Y4mWriter::new(Vec::new(), 2, 2, fmt.fps, Chroma::C420).unwrap();
        w.write_frame(&f).unwrap();
        let bytes = w.finish().unwrap();
        let header = b"YUV4MPEG2 W2 H2 F25:1 Ip A1:1 C420jpeg XCOLORRANGE=FULL\nFRAME\n";
        assert_eq!(&bytes[..header.len()], header);
        assert_eq!(&bytes[header.len()..], &[255, 255, 255, 255, 128, 128]);
    }

    #[test]
    fn writer_420_odd_size_has_ceil_chroma() {
        let fmt = FrameFormat {
            width: 3,
            height: 1,
            pixel: PixelFormat::Gray8,
            fps: Fps::new(25, 1).unwrap(),
        };
        let f = FrameBuf::new(fmt);
        let mut w = Y4mWriter::new(Vec::new(), 3, 1, fmt.fps, Chroma::C420).unwrap();
        w.write_frame(&f).unwrap();
        let bytes = w.finish().unwrap();
        let frame = &bytes[bytes.iter().position(|&b| b == b'\n').unwrap() + 1..];
        // FRAME\n, 3 luma, 2 + 2 chroma.
        assert_eq!(frame, b"FRAME\n\0\0\0\x80\x80\x80\x80");
    }

    #[test]
    fn grey_has_neutral_chroma() {
        assert_eq!(chroma_of(0, 0, 0), (128, 128));
        assert_eq!(chroma_of(200, 200, 200), (128, 128));
    }

    #[test]
    fn parses_ffmpeg_limited_header() {
        let h = Y4mHeader::parse(
            b"YUV4MPEG2 W180 H320 F30:1 Ip A1:1 C420mpeg2 XYSCSS=420MPEG2 XCOLORRANGE=LIMITED",
        )
        .unwrap();
        assert_eq!(
            h,
            Y4mHeader {
                width: 180,
                height: 320,
                fps: Fps::new(30, 1).unwrap(),
                color_space: ColorSpace::C420Mpeg2,
                range: ColorRange::Limited,
            }
        );
        assert_eq!(h.frame_bytes(), 180 * 320 * 3 / 2);
    }

    #[test]
    fn header_defaults_and_odd_chroma() {
        let h = Y4mHeader::parse(b"YUV4MPEG2 W5 H3 F30000:1001").unwrap();
        assert_eq!(h.color_space, ColorSpace::C420Jpeg);
        assert_eq!(h.range, ColorRange::Limited);
        assert_eq!(h.color_space.chroma_size(5, 3), (3, 2));
        assert_eq!(h.frame_bytes(), 15 + 2 * 6);
        assert_eq!(ColorSpace::C422.chroma_size(5, 3), (3, 3));
        let full =
            Y4mHeader::parse(b"YUV4MPEG2 W5 H3 F25:1 XFOO=1 Cmono XCOLORRANGE=FULL Zz").unwrap();
        assert_eq!(full.color_space, ColorSpace::Mono);
        assert_eq!(full.range, ColorRange::Full);
        assert_eq!(full.format().pixel, PixelFormat::Gray8);
        assert_eq!(full.frame_bytes(), 15);
    }

    #[test]
    fn header_errors_point_at_the_token() {
        let err = |line: &[u8]| Y4mHeader::parse(line).unwrap_err();
        assert_eq!(
            err(b"YUV4MPEG2 Wx H2 F1:1"),
            (10, "bad width 'Wx' (expected W1 to W16384)".into())
        );
        assert_eq!(err(b"YUV4MPEG2 W0 H2 F1:1").0, 10);
        assert_eq!(err(b"YUV4MPEG2 W2 H-1 F1:1").0, 13);
        assert_eq!(
            err(b"YUV4MPEG2 W2 H2 F30:0"),
            (
                16,
                "bad frame rate 'F30:0' (expected F<num>:<den>, both above 0)".into()
            )
        );
        assert_eq!(err(b"YUV4MPEG2 W2 H2 F30").0, 16);
        assert_eq!(err(b"YUV4MPEG2 W2 H2 F1:1 C420p10").0, 21);
        assert!(err(b"YUV4MPEG2 W2 H2 F1:1 C420p10")
            .1
            .starts_with("unsupported colour space 'C420p10'"));
        assert_eq!(err(b"YUV4MPEG2 W2 H2 F1:1 Ix").0, 21);
        assert_eq!(err(b"YUV4MPEG2 W2 H2 F1:1 XCOLORRANGE=TV").0, 21);
        assert_eq!(
            err(b"YUV4MPEG2 H2 F1:1"),
            (
                17,
                "missing width (expected a 'W' parameter in the header)".into()
            )
        );
        assert_eq!(
            err(b"YUV4MPEG2 W2 F1:1").1,
            "missing height (expected a 'H' parameter in the header)"
        );
        assert_eq!(
            err(b"YUV4MPEG2 W2 H2").1,
            "missing frame rate (expected a 'F' parameter in the header)"
        );
        assert_eq!(err(b"YUV4MPEG W2 H2").0, 0);
    }

    #[test]
    fn limited_luma_table_spans_full_range() {
        let c = Converter::new(ColorRange::Limited);
        assert_eq!(
            (c.luma[0], c.luma[16], c.luma[126], c.luma[235], c.luma[255]),
            (0, 0, 128, 255, 255)
        );
        assert_eq!(c.rgb(235, 128, 128), [255, 255, 255]);
        assert_eq!(c.rgb(16, 128, 128), [0, 0, 0]);
        let f = Converter::new(ColorRange::Full);
        assert!(f.luma.iter().enumerate().all(|(i, &v)| usize::from(v) == i));
        // Cr of pure red is 255.5, clamped to 255, so G and B come back as 1.
        assert_eq!(f.rgb(77, 85, 255), [255, 1, 1]);
        assert_eq!(f.rgb(128, 128, 128), [128, 128, 128]);
    }

    #[test]
    fn reads_frames_and_ends_cleanly() {
        let mut data = b"YUV4MPEG2 W2 H1 F2:1 Cmono XCOLORRANGE=FULL\n".to_vec();
        data.extend_from_slice(b"FRAME\n\x01\x02FRAME Ixyz\n\x03\x04");
        let mut src = Y4mSource::from_reader(Box::new(Cursor::new(data)), "t.y4m").unwrap();
        let mut buf = FrameBuf::new(src.format());
        let a = src.read_frame(&mut buf).unwrap().unwrap();
        assert_eq!(
            (a.index, a.timestamp_us, buf.luma.as_slice()),
            (0, 0, &[1u8, 2][..])
        );
        let b = src.read_frame(&mut buf).unwrap().unwrap();
        assert_eq!(
            (b.index, b.timestamp_us, buf.luma.as_slice()),
            (1, 500_000, &[3u8, 4][..])
        );
        assert_eq!(src.read_frame(&mut buf).unwrap(), None);
        assert_eq!(src.read_frame(&mut buf).unwrap(), None);
    }

    #[test]
    fn cosited_upsampling_interpolates_odd_columns() {
        for cs in ["C420mpeg2", "C422"] {
            let rows = if cs == "C422" { 2 } else { 1 };
            let mut data =
                format!("YUV4MPEG2 W4 H2 F1:1 {cs} XCOLORRANGE=FULL\nFRAME\n").into_bytes();
            data.extend_from_slice(&[128; 8]);
            for _ in 0..rows {
                data.extend_from_slice(&[0, 255]);
            }
            data.extend(std::iter::repeat_n(128, 2 * rows));
            let mut src = Y4mSource::from_reader(Box::new(Cursor::new(data)), "t").unwrap();
            let mut buf = FrameBuf::new(src.format());
            src.read_frame(&mut buf).unwrap().unwrap();
            let blue: Vec<u8> = buf.rgb.chunks(3).map(|p| p[2]).collect();
            let conv = Converter::new(ColorRange::Full);
            // Cb per column: 0, (0 + 255) / 2 -> 128, 255, 255 (edge held).
            let row: Vec<u8> = [0, 128, 255, 255]
                .iter()
                .map(|&cb| conv.rgb(128, cb, 128)[2])
                .collect();
            assert_eq!(blue, [row.clone(), row].concat(), "{cs}");
        }
    }

    #[test]
    fn source_can_move_to_another_thread() {
        fn is_send<T: Send>() {}
        is_send::<Y4mSource>();
    }

    #[test]
    fn centred_upsampling_blends_neighbours() {
        // 4x2 C420jpeg, full range: Y = 128, Cb = [0, 255] -> centred filter
        // gives 3/4 + 1/4 mixes at the inner columns.
        let mut data = b"YUV4MPEG2 W4 H2 F1:1 C420jpeg XCOLORRANGE=FULL\nFRAME\n".to_vec();
        data.extend_from_slice(&[128; 8]);
        data.extend_from_slice(&[0, 255, 128, 128]);
        let mut src = Y4mSource::from_reader(Box::new(Cursor::new(data)), "t").unwrap();
        let mut buf = FrameBuf::new(src.format());
        src.read_frame(&mut buf).unwrap().unwrap();
        let blue: Vec<u8> = buf.rgb.chunks(3).take(4).map(|p| p[2]).collect();
        // Cb per column: 0, 64 (0*3+255 = 255/4 -> 63.75), 191, 255.
        let expect: Vec<u8> = [0, 64, 191, 255]
            .iter()
            .map(|&cb| Converter::new(ColorRange::Full).rgb(128, cb, 128)[2])
            .collect();
        assert_eq!(blue, expect);
    }
}
