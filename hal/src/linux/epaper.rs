//! [`SerialEpaper`]: the Waveshare 4.3" e-Paper UART module (800×600, four
//! greys, 115200 8N1 by default), driven through its drawing commands.
//!
//! # Protocol
//!
//! Every command is one frame:
//!
//! ```text
//! A5 | len u16 BE | cmd | data ... | CC 33 C3 3C | xor
//! ```
//!
//! `len` counts the whole frame, header to checksum, so an empty command is
//! 9 bytes; `xor` is the XOR of every byte before it. The module answers a
//! frame it took with the two ASCII bytes `OK`; a frame with a bad length,
//! trailer or checksum gets no answer (our reading, see below). Data fields
//! (all big-endian):
//!
//! | cmd  | meaning                    | data                                  |
//! |------|----------------------------|---------------------------------------|
//! | `00` | handshake                  | —                                     |
//! | `01` | set baud rate              | baud u32                              |
//! | `08` | sleep (WAKE_UP rising edge wakes it) | —                           |
//! | `0A` | refresh: show what was drawn | —                                   |
//! | `0D` | rotation                   | u8: 0 normal, 1 (or 2) 180°            |
//! | `10` | colours                    | fg u8, bg u8 (`00` black … `03` white) |
//! | `1E` / `1F` | English / Chinese font size | u8: 1 = 32 px, 2 = 48, 3 = 64 |
//! | `20` | point                      | x, y u16                              |
//! | `22` | line                       | x0, y0, x1, y1 u16                    |
//! | `24` / `25` | filled / outline rectangle | two opposite corners, u16 ×4   |
//! | `26` / `27` | outline / filled circle | x, y, r u16                      |
//! | `28` / `29` | outline / filled triangle | x0, y0, x1, y1, x2, y2 u16     |
//! | `2E` | clear with the background colour | —                               |
//! | `30` | text                       | x, y u16, GBK/ASCII bytes, `00`       |
//!
//! Sources checked (public code written against the module, which quotes
//! the Waveshare wiki page "4.3inch e-Paper UART Module"):
//! - `jarret/raspi-uart-waveshare`, `waveshare/epaper.py`: frame header
//!   `A5`, footer `CC 33 C3 3C`, the length as `struct.pack('>H', ...)` over
//!   header + length + command + data + footer + check, the checksum as the
//!   XOR of the packet, every argument packed `>H` (coordinates, radius),
//!   `SetBaudrate` as `>L`, colours `00`–`03`, font sizes `01`–`03` for
//!   32/48/64 px, text NUL-terminated, and the wiki's worked example
//!   `A5 00 16 70 00 00 00 00 50 49 43 37 2E 42 4D 50 00 CC 33 C3 3C DF`
//!   (which the unit tests reproduce byte for byte);
//! - `iohe/epd-waveshare-uart`, `src/epd4in3/command.rs` (a Rust driver): the
//!   same command codes (`24` filled, `25` outline rectangle; `26` outline,
//!   `27` filled circle; `28`/`29` triangles; `1E`/`1F` fonts), a 1033-byte
//!   frame limit (1024 data bytes) and its test vectors, e.g. the handshake
//!   `A5 00 09 00 CC 33 C3 3C AC`, which the unit tests also reproduce.
//!
//! Neither says what the module answers to a bad frame; we take "nothing"
//! (then time out and resend), and treat any other answer as garbage.
//!
//! # Drawing a [`Screen`]
//!
//! The module cannot take a bitmap, so [`CardDisplay::show`] draws a
//! `Screen::Vector` as commands, then refreshes (`0A`):
//! - the screen starts with colours (black on white) and a clear, as the
//!   simulator's `PngDisplay` draws on white; colour and font commands are
//!   sent only when they change;
//! - a 1-px `Line` is one `22`, clipped to the panel (the module takes
//!   unsigned coordinates); a wider line is its outline as two filled
//!   triangles (`29`), butt-ended and centred like embedded-graphics' thick
//!   lines (corners rounded to pixels, negative corners clamped to 0);
//! - a filled `Rect` is one clipped `24`; an outlined one is a `25`, or four
//!   clipped lines when it crosses the panel edge;
//! - a `Circle` is `26`/`27`; a circle whose centre lies off the panel's
//!   positive quadrant cannot be encoded and is skipped (counted in
//!   [`ShowStats::skipped`]);
//! - `Text` uses the module's own fonts, whose smallest is 32 px: size
//!   classes 0 and 1 use 32 px, class 2 and above 48 px (see [`font_for`]).
//!   Only ASCII is sent; other characters become `?`, as in the simulator.
//!   Text longer than one frame allows is cut; a negative origin is
//!   clamped to 0.
//! - `Screen::Raster` is refused with a `Format` error: run-length encoding
//!   a dithered 800×600 raster into lines would take minutes at 115200 baud.
//!
//! # Waiting, retries, dead panels
//!
//! Each frame waits for `OK` ([`EpaperConfig::ack_timeout`]; the refresh
//! gets [`EpaperConfig::refresh_timeout`]). Silence or garbage makes the
//! driver drop any pending input and resend the frame, up to
//! [`EpaperConfig::attempts`] times; then `show` fails with
//! `ErrorKind::Timeout` (silence) or `ErrorKind::Format` (garbage). A closed
//! or vanished link fails at once with `ErrorKind::Disconnected`. Every
//! screen starts with a handshake and resends colours and fonts, so the
//! next screen recovers from a failed one. The protocol has no sequence
//! numbers: an `OK` that arrives after its deadline is taken as the answer
//! to the next frame, which is harmless because drawing a primitive twice
//! gives the same pixels.
//!
//! # WAKE_UP and RESET
//!
//! The module's WAKE_UP line (a rising edge wakes it from `08` sleep) and
//! RESET line are GPIOs that the board wires; this driver only calls them
//! through the optional [`PanelPins`] it is given. With pins, `show` wakes
//! a panel put to sleep by [`SerialEpaper::sleep`], and a handshake that
//! fails is tried once more after a wake pulse.

use core::fmt;
use std::io;
use std::time::{Duration, Instant};

use crate::display::{CardDisplay, Cmd, Gray, Screen, Size, VectorList};
use crate::error::{Error, ErrorKind, ErrorType};
use crate::linux::{io_kind, Transport};

/// Panel width in pixels.
pub const WIDTH: u32 = 800;
/// Panel height in pixels.
pub const HEIGHT: u32 = 600;
/// The module's baud rate after power-up.
pub const DEFAULT_BAUD: u32 = 115_200;
/// First byte of every frame.
pub const FRAME_HEADER: u8 = 0xA5;
/// The four bytes before the checksum.
pub const FRAME_END: [u8; 4] = [0xCC, 0x33, 0xC3, 0x3C];
/// Bytes of a frame besides its data: header, length, command, end, check.
pub const FRAME_OVERHEAD: usize = 9;
/// The longest frame the module takes.
pub const MAX_FRAME_LEN: usize = 1033;
/// The most data bytes in one frame.
pub const MAX_DATA_LEN: usize = MAX_FRAME_LEN - FRAME_OVERHEAD;
/// The module's answer to a frame it took.
pub const ACK: &[u8; 2] = b"OK";

/// Command codes.
pub mod code {
    /// Handshake.
    pub const HANDSHAKE: u8 = 0x00;
    /// Set the baud rate.
    pub const SET_BAUD: u8 = 0x01;
    /// Enter sleep.
    pub const SLEEP: u8 = 0x08;
    /// Refresh the panel.
    pub const REFRESH: u8 = 0x0A;
    /// Set the rotation.
    pub const ROTATION: u8 = 0x0D;
    /// Set foreground and background colours.
    pub const COLOR: u8 = 0x10;
    /// Set the English font size.
    pub const FONT_EN: u8 = 0x1E;
    /// Set the Chinese font size.
    pub const FONT_ZH: u8 = 0x1F;
    /// Draw a point.
    pub const POINT: u8 = 0x20;
    /// Draw a line.
    pub const LINE: u8 = 0x22;
    /// Fill a rectangle.
    pub const FILL_RECT: u8 = 0x24;
    /// Outline a rectangle.
    pub const RECT: u8 = 0x25;
    /// Outline a circle.
    pub const CIRCLE: u8 = 0x26;
    /// Fill a circle.
    pub const FILL_CIRCLE: u8 = 0x27;
    /// Outline a triangle.
    pub const TRIANGLE: u8 = 0x28;
    /// Fill a triangle.
    pub const FILL_TRIANGLE: u8 = 0x29;
    /// Clear with the background colour.
    pub const CLEAR: u8 = 0x2E;
    /// Draw text.
    pub const TEXT: u8 = 0x30;
}

/// One of the module's font sizes (the byte is the wire value).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Font {
    /// 32 px high; ASCII cells are 16 px wide.
    Px32 = 1,
    /// 48 px high.
    Px48 = 2,
    /// 64 px high.
    Px64 = 3,
}

impl Font {
    /// The font of a wire value.
    pub fn from_byte(b: u8) -> Option<Font> {
        match b {
            1 => Some(Font::Px32),
            2 => Some(Font::Px48),
            3 => Some(Font::Px64),
            _ => None,
        }
    }

    /// Glyph height in pixels; ASCII glyphs are half as wide.
    pub fn px(self) -> u32 {
        match self {
            Font::Px32 => 32,
            Font::Px48 => 48,
            Font::Px64 => 64,
        }
    }
}

/// The module font used for a `Cmd::Text` size class: the module's smallest
/// font (32 px) for classes 0 and 1, 48 px for 2 and above.
pub fn font_for(size_class: u8) -> Font {
    match size_class {
        0 | 1 => Font::Px32,
        _ => Font::Px48,
    }
}

/// One module command, typed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PanelCmd<'a> {
    /// `00`.
    Handshake,
    /// `01` with the new baud rate.
    SetBaud(u32),
    /// `08`.
    Sleep,
    /// `0A`.
    Refresh,
    /// `0D` with the rotation byte.
    Rotation(u8),
    /// `10`: foreground and background.
    Color {
        /// Drawing colour.
        fg: Gray,
        /// Clearing colour.
        bg: Gray,
    },
    /// `1E`.
    FontEn(Font),
    /// `1F`.
    FontZh(Font),
    /// `20`.
    Point(u16, u16),
    /// `22`: x0, y0, x1, y1.
    Line([u16; 4]),
    /// `24` (filled) or `25`: two opposite corners, both inclusive.
    Rect {
        /// x0, y0, x1, y1.
        corners: [u16; 4],
        /// Filled.
        fill: bool,
    },
    /// `26` or `27` (filled).
    Circle {
        /// Centre x.
        x: u16,
        /// Centre y.
        y: u16,
        /// Radius.
        r: u16,
        /// Filled.
        fill: bool,
    },
    /// `28` or `29` (filled).
    Triangle {
        /// x0, y0, x1, y1, x2, y2.
        points: [u16; 6],
        /// Filled.
        fill: bool,
    },
    /// `2E`.
    Clear,
    /// `30`: top-left corner and the encoded text without its NUL.
    Text {
        /// Left.
        x: u16,
        /// Top.
        y: u16,
        /// GBK/ASCII bytes, no NUL.
        bytes: &'a [u8],
    },
}

impl PanelCmd<'_> {
    /// The command byte.
    pub fn code(&self) -> u8 {
        match self {
            PanelCmd::Handshake => code::HANDSHAKE,
            PanelCmd::SetBaud(_) => code::SET_BAUD,
            PanelCmd::Sleep => code::SLEEP,
            PanelCmd::Refresh => code::REFRESH,
            PanelCmd::Rotation(_) => code::ROTATION,
            PanelCmd::Color { .. } => code::COLOR,
            PanelCmd::FontEn(_) => code::FONT_EN,
            PanelCmd::FontZh(_) => code::FONT_ZH,
            PanelCmd::Point(..) => code::POINT,
            PanelCmd::Line(_) => code::LINE,
            PanelCmd::Rect { fill: true, .. } => code::FILL_RECT,
            PanelCmd::Rect { fill: false, .. } => code::RECT,
            PanelCmd::Circle { fill: false, .. } => code::CIRCLE,
            PanelCmd::Circle { fill: true, .. } => code::FILL_CIRCLE,
            PanelCmd::Triangle { fill: false, .. } => code::TRIANGLE,
            PanelCmd::Triangle { fill: true, .. } => code::FILL_TRIANGLE,
            PanelCmd::Clear => code::CLEAR,
            PanelCmd::Text { .. } => code::TEXT,
        }
    }

    /// A short name for messages.
    pub fn name(&self) -> &'static str {
        command_name(self.code())
    }

    /// Appends this command's whole frame to `out`. Fails only for text too
    /// long for one frame.
    pub fn encode(&self, out: &mut Vec<u8>) -> Result<(), EpaperError> {
        let start = out.len();
        out.extend_from_slice(&[FRAME_HEADER, 0, 0, self.code()]);
        let u16s = |out: &mut Vec<u8>, vals: &[u16]| {
            for v in vals {
                out.extend_from_slice(&v.to_be_bytes());
            }
        };
        match self {
            PanelCmd::Handshake | PanelCmd::Sleep | PanelCmd::Refresh | PanelCmd::Clear => {}
            PanelCmd::SetBaud(b) => out.extend_from_slice(&b.to_be_bytes()),
            PanelCmd::Rotation(r) => out.push(*r),
            PanelCmd::Color { fg, bg } => out.extend_from_slice(&[fg.level(), bg.level()]),
            PanelCmd::FontEn(f) | PanelCmd::FontZh(f) => out.push(*f as u8),
            PanelCmd::Point(x, y) => u16s(out, &[*x, *y]),
            PanelCmd::Line(c) | PanelCmd::Rect { corners: c, .. } => u16s(out, c),
            PanelCmd::Circle { x, y, r, .. } => u16s(out, &[*x, *y, *r]),
            PanelCmd::Triangle { points, .. } => u16s(out, points),
            PanelCmd::Text { x, y, bytes } => {
                if bytes.len() + 5 > MAX_DATA_LEN || bytes.contains(&0) {
                    out.truncate(start);
                    return Err(EpaperError::new(
                        ErrorKind::Format,
                        Some(code::TEXT),
                        Cause::TextTooLong,
                    ));
                }
                u16s(out, &[*x, *y]);
                out.extend_from_slice(bytes);
                out.push(0);
            }
        }
        out.extend_from_slice(&FRAME_END);
        let len = out.len() - start + 1;
        // At most 9 + 1019 + 5 bytes: the text check above bounds the only
        // variable-length command.
        let len16 = u16::try_from(len).unwrap_or(u16::MAX);
        out[start + 1..start + 3].copy_from_slice(&len16.to_be_bytes());
        let x = checksum(&out[start..]);
        out.push(x);
        Ok(())
    }

    /// The command in a whole, valid frame (see [`parse_frame`]).
    pub fn decode(frame: &[u8]) -> Result<PanelCmd<'_>, DecodeError> {
        if frame.len() < FRAME_OVERHEAD {
            return Err(DecodeError::Length);
        }
        let code = frame[3];
        let data = &frame[4..frame.len() - 5];
        let be = |i: usize| u16::from_be_bytes([data[2 * i], data[2 * i + 1]]);
        let need = |n: usize| {
            if data.len() == n {
                Ok(())
            } else {
                Err(DecodeError::Arguments(code))
            }
        };
        let gray = |b: u8| {
            if b <= 3 {
                Ok(Gray::new(b))
            } else {
                Err(DecodeError::Arguments(code))
            }
        };
        Ok(match code {
            code::HANDSHAKE => need(0).map(|()| PanelCmd::Handshake)?,
            code::SLEEP => need(0).map(|()| PanelCmd::Sleep)?,
            code::REFRESH => need(0).map(|()| PanelCmd::Refresh)?,
            code::CLEAR => need(0).map(|()| PanelCmd::Clear)?,
            code::SET_BAUD => {
                need(4)?;
                PanelCmd::SetBaud(u32::from_be_bytes([data[0], data[1], data[2], data[3]]))
            }
            code::ROTATION => {
                need(1)?;
                PanelCmd::Rotation(data[0])
            }
            code::COLOR => {
                need(2)?;
                PanelCmd::Color {
                    fg: gray(data[0])?,
                    bg: gray(data[1])?,
                }
            }
            code::FONT_EN | code::FONT_ZH => {
                need(1)?;
                let f = Font::from_byte(data[0]).ok_or(DecodeError::Arguments(code))?;
                if code == code::FONT_EN {
                    PanelCmd::FontEn(f)
                } else {
                    PanelCmd::FontZh(f)
                }
            }
            code::POINT => {
                need(4)?;
                PanelCmd::Point(be(0), be(1))
            }
            code::LINE => {
                need(8)?;
                PanelCmd::Line([be(0), be(1), be(2), be(3)])
            }
            code::FILL_RECT | code::RECT => {
                need(8)?;
                PanelCmd::Rect {
                    corners: [be(0), be(1), be(2), be(3)],
                    fill: code == code::FILL_RECT,
                }
            }
            code::CIRCLE | code::FILL_CIRCLE => {
                need(6)?;
                PanelCmd::Circle {
                    x: be(0),
                    y: be(1),
                    r: be(2),
                    fill: code == code::FILL_CIRCLE,
                }
            }
            code::TRIANGLE | code::FILL_TRIANGLE => {
                need(12)?;
                PanelCmd::Triangle {
                    points: [be(0), be(1), be(2), be(3), be(4), be(5)],
                    fill: code == code::FILL_TRIANGLE,
                }
            }
            code::TEXT => {
                if data.len() < 5 || data[data.len() - 1] != 0 {
                    return Err(DecodeError::Arguments(code));
                }
                let bytes = &data[4..data.len() - 1];
                if bytes.contains(&0) {
                    return Err(DecodeError::Arguments(code));
                }
                PanelCmd::Text {
                    x: be(0),
                    y: be(1),
                    bytes,
                }
            }
            other => return Err(DecodeError::Unknown(other)),
        })
    }
}

/// The name of a command byte, for messages.
pub fn command_name(code: u8) -> &'static str {
    match code {
        code::HANDSHAKE => "handshake",
        code::SET_BAUD => "set baud",
        code::SLEEP => "sleep",
        code::REFRESH => "refresh",
        code::ROTATION => "rotation",
        code::COLOR => "colours",
        code::FONT_EN => "English font",
        code::FONT_ZH => "Chinese font",
        code::POINT => "point",
        code::LINE => "line",
        code::FILL_RECT => "filled rectangle",
        code::RECT => "rectangle",
        code::CIRCLE => "circle",
        code::FILL_CIRCLE => "filled circle",
        code::TRIANGLE => "triangle",
        code::FILL_TRIANGLE => "filled triangle",
        code::CLEAR => "clear",
        code::TEXT => "text",
        _ => "unknown",
    }
}

/// Why a valid frame's command could not be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecodeError {
    /// Shorter than an empty frame.
    Length,
    /// A command byte the module does not know.
    Unknown(u8),
    /// The data does not fit the command.
    Arguments(u8),
}

/// The XOR of `bytes`: a frame's last byte is the XOR of all before it.
pub fn checksum(bytes: &[u8]) -> u8 {
    bytes.iter().fold(0, |x, b| x ^ b)
}

/// What the start of a receive buffer holds, as the module sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parsed {
    /// Not enough bytes yet to tell.
    Incomplete,
    /// Not a frame start, or a frame with a bad length, trailer or
    /// checksum: drop one byte and look again.
    Bad(BadFrame),
    /// A whole valid frame of this many bytes.
    Frame(usize),
}

/// What is wrong with a rejected frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BadFrame {
    /// The first byte is not `A5`.
    Header,
    /// The length is below 9 or above 1033.
    Length,
    /// The four bytes before the checksum are not `CC 33 C3 3C`.
    Trailer,
    /// The checksum does not match.
    Checksum,
}

/// Looks at the start of `buf` for a frame (the module's receive side, used
/// by the simulator's panel emulator and by tests).
pub fn parse_frame(buf: &[u8]) -> Parsed {
    match buf.first() {
        None => return Parsed::Incomplete,
        Some(&FRAME_HEADER) => {}
        Some(_) => return Parsed::Bad(BadFrame::Header),
    }
    if buf.len() < 3 {
        return Parsed::Incomplete;
    }
    let len = usize::from(u16::from_be_bytes([buf[1], buf[2]]));
    if !(FRAME_OVERHEAD..=MAX_FRAME_LEN).contains(&len) {
        return Parsed::Bad(BadFrame::Length);
    }
    if buf.len() < len {
        return Parsed::Incomplete;
    }
    if buf[len - 5..len - 1] != FRAME_END {
        return Parsed::Bad(BadFrame::Trailer);
    }
    if checksum(&buf[..len - 1]) != buf[len - 1] {
        return Parsed::Bad(BadFrame::Checksum);
    }
    Parsed::Frame(len)
}

/// Timeouts and retries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpaperConfig {
    /// How long to wait for `OK` after a drawing or set-up frame.
    pub ack_timeout: Duration,
    /// How long to wait for `OK` after the refresh, which takes seconds.
    pub refresh_timeout: Duration,
    /// How often a frame is sent before the driver gives up (at least 1).
    pub attempts: u32,
    /// After a garbage answer, how long the line must stay quiet before the
    /// frame is resent.
    pub quiet: Duration,
}

impl Default for EpaperConfig {
    fn default() -> Self {
        Self {
            ack_timeout: Duration::from_millis(1000),
            refresh_timeout: Duration::from_secs(6),
            attempts: 3,
            quiet: Duration::from_millis(20),
        }
    }
}

/// The module's WAKE_UP and RESET lines, wired by the board (GPIO). Each
/// call drives one pulse and returns when it is done.
pub trait PanelPins: Send {
    /// A rising edge on WAKE_UP (wakes the module from sleep).
    fn wake(&mut self) -> io::Result<()>;
    /// A pulse on RESET.
    fn reset(&mut self) -> io::Result<()>;
}

/// What the last screen cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ShowStats {
    /// Frames taken by the module (each answered `OK`).
    pub frames: u32,
    /// Bytes written, resends included.
    pub bytes: usize,
    /// Frames sent again after silence or garbage.
    pub retries: u32,
    /// Primitives that could not be encoded (circles centred off the
    /// positive quadrant).
    pub skipped: u32,
}

/// The e-paper module on a byte transport.
pub struct SerialEpaper<T> {
    port: T,
    config: EpaperConfig,
    pins: Option<Box<dyn PanelPins>>,
    asleep: bool,
    tx: Vec<u8>,
    /// Scratch for one text command's bytes.
    text: Vec<u8>,
    stats: ShowStats,
}

impl<T> fmt::Debug for SerialEpaper<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SerialEpaper")
            .field("config", &self.config)
            .field("pins", &self.pins.is_some())
            .field("asleep", &self.asleep)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// The answer to one frame.
enum Answer {
    Ok,
    Silent,
    Garbage,
}

impl SerialEpaper<serialport::TTYPort> {
    /// Opens the serial device at `path` (e.g. `/dev/serial0`) at `baud`,
    /// 8N1 without flow control, as the module expects ([`DEFAULT_BAUD`]
    /// after power-up), with `config`.
    pub fn open(path: &str, baud: u32, config: EpaperConfig) -> Result<Self, EpaperError> {
        let port = serialport::new(path, baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(config.ack_timeout)
            .open_native()
            .map_err(|e| EpaperError::io(None, io::Error::from(e)))?;
        Ok(Self::with_config(port, config))
    }
}

impl<T: Transport> SerialEpaper<T> {
    /// The module on `port` (already opened at the module's baud rate) with
    /// the default timeouts.
    pub fn new(port: T) -> Self {
        Self::with_config(port, EpaperConfig::default())
    }

    /// The module on `port` with `config`.
    pub fn with_config(port: T, config: EpaperConfig) -> Self {
        Self {
            port,
            config,
            pins: None,
            asleep: false,
            tx: Vec::with_capacity(MAX_FRAME_LEN),
            text: Vec::with_capacity(MAX_DATA_LEN),
            stats: ShowStats::default(),
        }
    }

    /// Gives the driver the board's WAKE_UP and RESET lines.
    pub fn set_pins(&mut self, pins: Box<dyn PanelPins>) {
        self.pins = Some(pins);
    }

    /// The timeouts in use.
    pub fn config(&self) -> EpaperConfig {
        self.config
    }

    /// What the last [`CardDisplay::show`] cost.
    pub fn last_stats(&self) -> ShowStats {
        self.stats
    }

    /// The transport back.
    pub fn into_inner(self) -> T {
        self.port
    }

    /// Checks that the module answers.
    pub fn handshake(&mut self) -> Result<(), EpaperError> {
        match self.send(&PanelCmd::Handshake) {
            Err(e) if e.kind() != ErrorKind::Disconnected && self.pins.is_some() => {
                self.pulse_wake()?;
                self.send(&PanelCmd::Handshake)
            }
            r => r,
        }
    }

    /// Puts the module to sleep; only a WAKE_UP edge wakes it.
    pub fn sleep(&mut self) -> Result<(), EpaperError> {
        self.send(&PanelCmd::Sleep)?;
        self.asleep = true;
        Ok(())
    }

    /// Wakes the module through its WAKE_UP line and checks it answers.
    /// Without pins this is only a handshake.
    pub fn wake(&mut self) -> Result<(), EpaperError> {
        if self.pins.is_some() {
            self.pulse_wake()?;
        }
        self.send(&PanelCmd::Handshake)?;
        self.asleep = false;
        Ok(())
    }

    /// Pulses the RESET line (if the board gave one) and checks the module
    /// answers.
    pub fn reset(&mut self) -> Result<(), EpaperError> {
        if let Some(p) = self.pins.as_mut() {
            p.reset()
                .map_err(|e| EpaperError::io(None, e).with_cause(Cause::Pin))?;
        }
        self.send(&PanelCmd::Handshake)?;
        self.asleep = false;
        Ok(())
    }

    fn pulse_wake(&mut self) -> Result<(), EpaperError> {
        if let Some(p) = self.pins.as_mut() {
            p.wake()
                .map_err(|e| EpaperError::io(None, e).with_cause(Cause::Pin))?;
        }
        Ok(())
    }

    /// Sends one command and waits for its `OK`, resending after silence or
    /// garbage up to [`EpaperConfig::attempts`] times.
    pub fn send(&mut self, cmd: &PanelCmd<'_>) -> Result<(), EpaperError> {
        self.tx.clear();
        cmd.encode(&mut self.tx)?;
        let timeout = if matches!(cmd, PanelCmd::Refresh) {
            self.config.refresh_timeout
        } else {
            self.config.ack_timeout
        };
        let code = cmd.code();
        let attempts = self.config.attempts.max(1);
        let mut garbage = false;
        for attempt in 0..attempts {
            if attempt > 0 {
                self.stats.retries += 1;
            }
            self.port
                .discard_input()
                .map_err(|e| EpaperError::io(Some(code), e))?;
            self.port
                .write_all(&self.tx)
                .map_err(|e| EpaperError::io(Some(code), e))?;
            self.stats.bytes += self.tx.len();
            match self
                .await_ok(timeout)
                .map_err(|e| EpaperError::io(Some(code), e))?
            {
                Answer::Ok => {
                    self.stats.frames += 1;
                    return Ok(());
                }
                Answer::Silent => garbage = false,
                Answer::Garbage => garbage = true,
            }
        }
        Err(if garbage {
            EpaperError::new(ErrorKind::Format, Some(code), Cause::BadAnswer { attempts })
        } else {
            EpaperError::new(ErrorKind::Timeout, Some(code), Cause::NoAnswer { attempts })
        })
    }

    /// Reads until `OK`, garbage followed by a quiet line, or the deadline.
    fn await_ok(&mut self, timeout: Duration) -> io::Result<Answer> {
        let deadline = Instant::now() + timeout;
        let mut rx = [0u8; 16];
        let mut n = 0;
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Ok(if n == 0 {
                    Answer::Silent
                } else {
                    Answer::Garbage
                });
            }
            let got = self.port.read_timeout(&mut rx[n..], deadline - now)?;
            n += got;
            if rx[..n].windows(2).any(|w| w == ACK) {
                return Ok(Answer::Ok);
            }
            // Anything but a pending 'O' cannot become an OK any more.
            if n > 0 && rx[n - 1] != ACK[0] {
                let quiet = self.config.quiet;
                let mut sink = [0u8; 64];
                while Instant::now() < deadline && self.port.read_timeout(&mut sink, quiet)? > 0 {}
                return Ok(Answer::Garbage);
            }
            if n == rx.len() {
                rx[0] = rx[n - 1];
                n = 1;
            }
        }
    }

    /// Draws `list` as module commands and refreshes.
    fn draw(&mut self, list: &VectorList) -> Result<(), EpaperError> {
        self.stats = ShowStats::default();
        if self.asleep && self.pins.is_some() {
            self.pulse_wake()?;
        }
        self.handshake()?;
        self.asleep = false;
        self.send(&PanelCmd::Color {
            fg: Gray::BLACK,
            bg: Gray::WHITE,
        })?;
        self.send(&PanelCmd::Clear)?;
        let mut text = std::mem::take(&mut self.text);
        let planned = plan_list(list, &mut text, &mut |c| self.send(&c));
        self.text = text;
        let skipped = planned?;
        self.send(&PanelCmd::Refresh)?;
        self.stats.skipped = skipped;
        Ok(())
    }
}

/// The module's colour and font, as the driver last set them.
#[derive(Debug, Clone, Copy)]
struct DrawState {
    fg: Gray,
    bg: Gray,
    font: Option<Font>,
}

const MAX_X: i64 = WIDTH as i64 - 1;
const MAX_Y: i64 = HEIGHT as i64 - 1;

fn u16c(v: i64) -> u16 {
    // Clamped first, so the cast is exact.
    v.clamp(0, i64::from(u16::MAX)) as u16
}

/// Clips the segment to the panel (Cohen–Sutherland).
fn clip_line(mut a: (i64, i64), mut b: (i64, i64)) -> Option<[u16; 4]> {
    let code = |(x, y): (i64, i64)| {
        (u8::from(x < 0))
            | (u8::from(x > MAX_X) << 1)
            | (u8::from(y < 0) << 2)
            | (u8::from(y > MAX_Y) << 3)
    };
    let (mut ca, mut cb) = (code(a), code(b));
    loop {
        if ca | cb == 0 {
            return Some([u16c(a.0), u16c(a.1), u16c(b.0), u16c(b.1)]);
        }
        if ca & cb != 0 {
            return None;
        }
        let out = if ca != 0 { ca } else { cb };
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        // Rounded division keeps the clipped end on the ideal line.
        let div =
            |n: i64, d: i64| (2 * n + d.signum() * d.abs()).div_euclid(2 * d.abs()) * d.signum();
        let p = if out & 8 != 0 {
            (a.0 + div(dx * (MAX_Y - a.1), dy), MAX_Y)
        } else if out & 4 != 0 {
            (a.0 + div(dx * -a.1, dy), 0)
        } else if out & 2 != 0 {
            (MAX_X, a.1 + div(dy * (MAX_X - a.0), dx))
        } else {
            (0, a.1 + div(dy * -a.0, dx))
        };
        if out == ca {
            a = p;
            ca = code(a);
        } else {
            b = p;
            cb = code(b);
        }
    }
}

type Sink<'s> = dyn FnMut(PanelCmd<'_>) -> Result<(), EpaperError> + 's;

/// Sends a colour command if `fg`/`bg` differ from what the module has.
fn color(
    state: &mut DrawState,
    fg: Gray,
    bg: Gray,
    send: &mut Sink<'_>,
) -> Result<(), EpaperError> {
    if state.fg != fg || state.bg != bg {
        state.fg = fg;
        state.bg = bg;
        send(PanelCmd::Color { fg, bg })
    } else {
        Ok(())
    }
}

/// Turns one primitive into module commands (through `send`), updating the
/// colour and font state; returns how many primitives were skipped.
fn plan(
    cmd: &Cmd,
    state: &mut DrawState,
    text: &mut Vec<u8>,
    send: &mut Sink<'_>,
) -> Result<u32, EpaperError> {
    match cmd {
        Cmd::Clear(g) => {
            color(state, state.fg, *g, send)?;
            send(PanelCmd::Clear)?;
        }
        Cmd::Line {
            from,
            to,
            width,
            color: c,
        } => {
            let a = (i64::from(from.0), i64::from(from.1));
            let b = (i64::from(to.0), i64::from(to.1));
            if *width <= 1 {
                if let Some(seg) = clip_line(a, b) {
                    color(state, *c, state.bg, send)?;
                    if a == b {
                        send(PanelCmd::Point(seg[0], seg[1]))?;
                    } else {
                        send(PanelCmd::Line(seg))?;
                    }
                }
            } else if a != b {
                let (dx, dy) = ((b.0 - a.0) as f64, (b.1 - a.1) as f64);
                let len = dx.hypot(dy);
                // Offsets of the two long edges from the centre line, so the
                // stroke covers `width` pixel rows across (as embedded-graphics
                // centres it: the extra row of an even width on one side).
                let w = f64::from(*width);
                let (lo, hi) = (-((w - 1.0) / 2.0).floor(), (w / 2.0).floor());
                let (nx, ny) = (-dy / len, dx / len);
                let corner = |p: (i64, i64), off: f64| {
                    let x = (p.0 as f64 + nx * off).round() as i64;
                    let y = (p.1 as f64 + ny * off).round() as i64;
                    (u16c(x), u16c(y))
                };
                let (p1, p2) = (corner(a, lo), corner(b, lo));
                let (p3, p4) = (corner(b, hi), corner(a, hi));
                let inside = |x: i64, y: i64| {
                    (-(w as i64)..=MAX_X + w as i64).contains(&x)
                        && (-(w as i64)..=MAX_Y + w as i64).contains(&y)
                };
                if inside(a.0, a.1) || inside(b.0, b.1) || clip_line(a, b).is_some() {
                    color(state, *c, state.bg, send)?;
                    send(PanelCmd::Triangle {
                        points: [p1.0, p1.1, p2.0, p2.1, p3.0, p3.1],
                        fill: true,
                    })?;
                    send(PanelCmd::Triangle {
                        points: [p1.0, p1.1, p3.0, p3.1, p4.0, p4.1],
                        fill: true,
                    })?;
                }
            }
        }
        Cmd::Rect {
            origin,
            size: (w, h),
            color: c,
            fill,
        } => {
            if *w == 0 || *h == 0 {
                return Ok(0);
            }
            let x0 = i64::from(origin.0);
            let y0 = i64::from(origin.1);
            let x1 = x0 + i64::from(*w) - 1;
            let y1 = y0 + i64::from(*h) - 1;
            if x1 < 0 || y1 < 0 || x0 > MAX_X || y0 > MAX_Y {
                return Ok(0);
            }
            color(state, *c, state.bg, send)?;
            let inside = x0 >= 0 && y0 >= 0 && x1 <= MAX_X && y1 <= MAX_Y;
            if *fill || inside {
                let corners = [
                    u16c(x0.max(0)),
                    u16c(y0.max(0)),
                    u16c(x1.min(MAX_X)),
                    u16c(y1.min(MAX_Y)),
                ];
                send(PanelCmd::Rect {
                    corners,
                    fill: *fill,
                })?;
            } else {
                for (a, b) in [
                    ((x0, y0), (x1, y0)),
                    ((x1, y0), (x1, y1)),
                    ((x1, y1), (x0, y1)),
                    ((x0, y1), (x0, y0)),
                ] {
                    if let Some(seg) = clip_line(a, b) {
                        send(PanelCmd::Line(seg))?;
                    }
                }
            }
        }
        Cmd::Circle {
            center,
            radius,
            color: c,
            fill,
        } => {
            let (Ok(x), Ok(y)) = (u16::try_from(center.0), u16::try_from(center.1)) else {
                return Ok(1);
            };
            color(state, *c, state.bg, send)?;
            send(PanelCmd::Circle {
                x,
                y,
                r: u16c(i64::from(*radius)),
                fill: *fill,
            })?;
        }
        Cmd::Triangle { points, color: c } => {
            let off = |&(x, y): &(i32, i32)| {
                x < 0 || y < 0 || i64::from(x) > MAX_X || i64::from(y) > MAX_Y
            };
            if points.iter().all(off) {
                return Ok(0);
            }
            color(state, *c, state.bg, send)?;
            let [(x0, y0), (x1, y1), (x2, y2)] =
                points.map(|(x, y)| (u16c(i64::from(x)), u16c(i64::from(y))));
            send(PanelCmd::Triangle {
                points: [x0, y0, x1, y1, x2, y2],
                fill: true,
            })?;
        }
        Cmd::Text {
            origin,
            text: s,
            size,
            color: c,
        } => {
            text.clear();
            for ch in s.chars() {
                if text.len() + 5 >= MAX_DATA_LEN {
                    break;
                }
                text.push(if ch.is_ascii() && ch != '\0' {
                    ch as u8
                } else {
                    b'?'
                });
            }
            if text.is_empty() {
                return Ok(0);
            }
            color(state, *c, state.bg, send)?;
            let font = font_for(*size);
            if state.font != Some(font) {
                state.font = Some(font);
                send(PanelCmd::FontEn(font))?;
            }
            send(PanelCmd::Text {
                x: u16c(i64::from(origin.0)),
                y: u16c(i64::from(origin.1)),
                bytes: text,
            })?;
        }
    }
    Ok(0)
}

/// Turns `list` into the module commands [`CardDisplay::show`] sends after
/// the opening handshake, colours and clear (and before the refresh).
/// Returns how many primitives could not be encoded.
pub fn plan_screen(
    list: &VectorList,
    send: &mut dyn FnMut(PanelCmd<'_>) -> Result<(), EpaperError>,
) -> Result<u32, EpaperError> {
    plan_list(list, &mut Vec::new(), send)
}

fn plan_list(
    list: &VectorList,
    text: &mut Vec<u8>,
    send: &mut Sink<'_>,
) -> Result<u32, EpaperError> {
    let mut state = DrawState {
        fg: Gray::BLACK,
        bg: Gray::WHITE,
        font: None,
    };
    let mut skipped = 0;
    for cmd in &list.cmds {
        skipped += plan(cmd, &mut state, text, send)?;
    }
    Ok(skipped)
}

impl<T> ErrorType for SerialEpaper<T> {
    type Error = EpaperError;
}

impl<T: Transport> CardDisplay for SerialEpaper<T> {
    fn size(&self) -> Size {
        Size {
            width: WIDTH,
            height: HEIGHT,
        }
    }

    /// Draws a vector screen and refreshes; returns once the module has
    /// answered the refresh. Rasters are refused (`ErrorKind::Format`).
    fn show(&mut self, screen: &Screen) -> Result<(), EpaperError> {
        match screen {
            Screen::Vector(list) => self.draw(list),
            Screen::Raster(_) => Err(EpaperError::new(ErrorKind::Format, None, Cause::Raster)),
        }
    }
}

/// What went wrong, besides the kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cause {
    Io,
    Pin,
    NoAnswer { attempts: u32 },
    BadAnswer { attempts: u32 },
    Raster,
    TextTooLong,
}

/// The e-paper driver's error.
#[derive(Debug)]
pub struct EpaperError {
    kind: ErrorKind,
    command: Option<u8>,
    cause: Cause,
    source: Option<io::Error>,
}

impl EpaperError {
    fn new(kind: ErrorKind, command: Option<u8>, cause: Cause) -> Self {
        Self {
            kind,
            command,
            cause,
            source: None,
        }
    }

    fn io(command: Option<u8>, err: io::Error) -> Self {
        Self {
            kind: io_kind(&err),
            command,
            cause: Cause::Io,
            source: Some(err),
        }
    }

    fn with_cause(mut self, cause: Cause) -> Self {
        self.cause = cause;
        self
    }

    /// The OS error underneath, if any.
    pub fn inner(&self) -> Option<&io::Error> {
        self.source.as_ref()
    }

    /// The command byte that failed, if a command failed.
    pub fn command(&self) -> Option<u8> {
        self.command
    }
}

impl fmt::Display for EpaperError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("e-paper")?;
        if let Some(c) = self.command {
            write!(f, " command {c:#04x} ({})", command_name(c))?;
        }
        match (&self.cause, &self.source) {
            (Cause::Io, Some(e)) => write!(f, ": {e}"),
            (Cause::Pin, Some(e)) => write!(f, ": WAKE_UP/RESET pin: {e}"),
            (Cause::Io | Cause::Pin, None) => write!(f, ": {}", self.kind),
            (Cause::NoAnswer { attempts }, _) => {
                write!(
                    f,
                    ": no answer after {attempts} tries (panel dead or asleep?)"
                )
            }
            (Cause::BadAnswer { attempts }, _) => {
                write!(f, ": answered something other than OK, {attempts} tries")
            }
            (Cause::Raster, _) => f.write_str(
                ": the UART module draws primitives only; send a vector screen, not a raster",
            ),
            (Cause::TextTooLong, _) => f.write_str(": text does not fit one frame"),
        }
    }
}

impl std::error::Error for EpaperError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source
            .as_ref()
            .map(|e| e as &(dyn std::error::Error + 'static))
    }
}

impl Error for EpaperError {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linux::mock::{MockPort, Reply};

    fn frame(cmd: &PanelCmd<'_>) -> Vec<u8> {
        let mut v = Vec::new();
        cmd.encode(&mut v).unwrap();
        v
    }

    fn ok() -> Reply {
        Reply::Bytes(b"OK".to_vec())
    }

    fn fast() -> EpaperConfig {
        EpaperConfig {
            ack_timeout: Duration::from_millis(5),
            refresh_timeout: Duration::from_millis(5),
            attempts: 3,
            quiet: Duration::from_millis(1),
        }
    }

    #[test]
    fn empty_frames_match_published_vectors() {
        // Handshake as in iohe/epd-waveshare-uart's tests.
        assert_eq!(
            frame(&PanelCmd::Handshake),
            [0xA5, 0x00, 0x09, 0x00, 0xCC, 0x33, 0xC3, 0x3C, 0xAC]
        );
        assert_eq!(
            frame(&PanelCmd::Refresh),
            [0xA5, 0x00, 0x09, 0x0A, 0xCC, 0x33, 0xC3, 0x3C, 0xA6]
        );
        assert_eq!(
            frame(&PanelCmd::Clear),
            [0xA5, 0x00, 0x09, 0x2E, 0xCC, 0x33, 0xC3, 0x3C, 0x82]
        );
        assert_eq!(
            frame(&PanelCmd::Sleep),
            [0xA5, 0x00, 0x09, 0x08, 0xCC, 0x33, 0xC3, 0x3C, 0xA4]
        );
    }

    /// The wiki's worked example (bitmap `70`, quoted in
    /// jarret/raspi-uart-waveshare) checks length and checksum of a frame
    /// with a NUL-terminated string; we build it by hand from the rules.
    #[test]
    fn wiki_example_frame_rules() {
        let mut v = vec![0xA5, 0, 0, 0x70, 0, 0, 0, 0];
        v.extend_from_slice(b"PIC7.BMP\0");
        v.extend_from_slice(&FRAME_END);
        let len = v.len() + 1;
        v[1..3].copy_from_slice(&(len as u16).to_be_bytes());
        v.push(checksum(&v));
        assert_eq!(
            v,
            [
                0xA5, 0x00, 0x16, 0x70, 0x00, 0x00, 0x00, 0x00, 0x50, 0x49, 0x43, 0x37, 0x2E, 0x42,
                0x4D, 0x50, 0x00, 0xCC, 0x33, 0xC3, 0x3C, 0xDF
            ]
        );
        assert_eq!(parse_frame(&v), Parsed::Frame(22));
    }

    #[test]
    fn drawing_frames_are_byte_exact() {
        assert_eq!(
            frame(&PanelCmd::Point(10, 10)),
            [0xA5, 0x00, 0x0D, 0x20, 0x00, 0x0A, 0x00, 0x0A, 0xCC, 0x33, 0xC3, 0x3C, 0x88]
        );
        assert_eq!(
            frame(&PanelCmd::Line([10, 10, 255, 255])),
            [
                0xA5, 0x00, 0x11, 0x22, 0x00, 0x0A, 0x00, 0x0A, 0x00, 0xFF, 0x00, 0xFF, 0xCC, 0x33,
                0xC3, 0x3C, 0x96
            ]
        );
        assert_eq!(
            frame(&PanelCmd::Rect {
                corners: [10, 10, 255, 255],
                fill: false
            }),
            [
                0xA5, 0x00, 0x11, 0x25, 0x00, 0x0A, 0x00, 0x0A, 0x00, 0xFF, 0x00, 0xFF, 0xCC, 0x33,
                0xC3, 0x3C, 0x91
            ]
        );
        assert_eq!(
            frame(&PanelCmd::Rect {
                corners: [10, 10, 255, 255],
                fill: true
            })[3..],
            [0x24, 0x00, 0x0A, 0x00, 0x0A, 0x00, 0xFF, 0x00, 0xFF, 0xCC, 0x33, 0xC3, 0x3C, 0x90]
        );
        assert_eq!(
            frame(&PanelCmd::Circle {
                x: 255,
                y: 255,
                r: 128,
                fill: false
            }),
            [
                0xA5, 0x00, 0x0F, 0x26, 0x00, 0xFF, 0x00, 0xFF, 0x00, 0x80, 0xCC, 0x33, 0xC3, 0x3C,
                0x0C
            ]
        );
        assert_eq!(
            *frame(&PanelCmd::Circle {
                x: 255,
                y: 255,
                r: 128,
                fill: true
            })
            .last()
            .unwrap(),
            0x0D
        );
        assert_eq!(
            frame(&PanelCmd::Triangle {
                points: [10, 10, 32, 128, 128, 255],
                fill: false
            }),
            [
                0xA5, 0x00, 0x15, 0x28, 0x00, 0x0A, 0x00, 0x0A, 0x00, 0x20, 0x00, 0x80, 0x00, 0x80,
                0x00, 0xFF, 0xCC, 0x33, 0xC3, 0x3C, 0x47
            ]
        );
        assert_eq!(
            *frame(&PanelCmd::Triangle {
                points: [10, 10, 32, 128, 128, 255],
                fill: true
            })
            .last()
            .unwrap(),
            0x46
        );
        // Big-endian u16 above 255.
        assert_eq!(
            frame(&PanelCmd::Line([799, 599, 256, 1]))[4..12],
            [0x03, 0x1F, 0x02, 0x57, 0x01, 0x00, 0x00, 0x01]
        );
    }

    #[test]
    fn setup_frames_are_byte_exact() {
        assert_eq!(
            frame(&PanelCmd::Color {
                fg: Gray::BLACK,
                bg: Gray::WHITE
            }),
            [0xA5, 0x00, 0x0B, 0x10, 0x00, 0x03, 0xCC, 0x33, 0xC3, 0x3C, 0xBD]
        );
        assert_eq!(
            frame(&PanelCmd::FontEn(Font::Px64)),
            [0xA5, 0x00, 0x0A, 0x1E, 0x03, 0xCC, 0x33, 0xC3, 0x3C, 0xB2]
        );
        assert_eq!(
            frame(&PanelCmd::FontZh(Font::Px32)),
            [0xA5, 0x00, 0x0A, 0x1F, 0x01, 0xCC, 0x33, 0xC3, 0x3C, 0xB1]
        );
        assert_eq!(
            frame(&PanelCmd::Rotation(1)),
            [0xA5, 0x00, 0x0A, 0x0D, 0x01, 0xCC, 0x33, 0xC3, 0x3C, 0xA3]
        );
        let baud = frame(&PanelCmd::SetBaud(115_200));
        assert_eq!(baud[..8], [0xA5, 0x00, 0x0D, 0x01, 0x00, 0x01, 0xC2, 0x00]);
        assert_eq!(*baud.last().unwrap(), checksum(&baud[..baud.len() - 1]));
    }

    #[test]
    fn text_frame_is_nul_terminated() {
        let f = frame(&PanelCmd::Text {
            x: 10,
            y: 10,
            bytes: b"World",
        });
        // iohe/epd-waveshare-uart's vector for "你好World" ends in 9E; without
        // the four GBK bytes and with the length 0x17 -> 0x13 the XOR is:
        assert_eq!(
            f,
            [
                0xA5,
                0x00,
                0x13,
                0x30,
                0x00,
                0x0A,
                0x00,
                0x0A,
                b'W',
                b'o',
                b'r',
                b'l',
                b'd',
                0x00,
                0xCC,
                0x33,
                0xC3,
                0x3C,
                0x9E ^ 0xC4 ^ 0xE3 ^ 0xBA ^ 0xC3 ^ 0x17 ^ 0x13
            ]
        );
        assert_eq!(parse_frame(&f), Parsed::Frame(f.len()));
        let long = vec![b'a'; MAX_DATA_LEN];
        let mut out = vec![1, 2];
        let err = PanelCmd::Text {
            x: 0,
            y: 0,
            bytes: &long,
        }
        .encode(&mut out)
        .unwrap_err();
        assert_eq!(err.kind(), ErrorKind::Format);
        assert_eq!(out, [1, 2], "a failed encode leaves the buffer as it was");
    }

    #[test]
    fn decode_round_trips() {
        let cmds = [
            PanelCmd::Handshake,
            PanelCmd::SetBaud(9600),
            PanelCmd::Refresh,
            PanelCmd::Rotation(2),
            PanelCmd::Color {
                fg: Gray::DARK,
                bg: Gray::LIGHT,
            },
            PanelCmd::FontEn(Font::Px48),
            PanelCmd::Point(1, 2),
            PanelCmd::Line([1, 2, 3, 4]),
            PanelCmd::Rect {
                corners: [5, 6, 7, 8],
                fill: true,
            },
            PanelCmd::Circle {
                x: 9,
                y: 10,
                r: 11,
                fill: false,
            },
            PanelCmd::Triangle {
                points: [1, 2, 3, 4, 5, 6],
                fill: true,
            },
            PanelCmd::Clear,
            PanelCmd::Text {
                x: 3,
                y: 4,
                bytes: b"hi",
            },
        ];
        for c in &cmds {
            let f = frame(c);
            assert_eq!(parse_frame(&f), Parsed::Frame(f.len()), "{c:?}");
            assert_eq!(&PanelCmd::decode(&f).unwrap(), c);
        }
    }

    #[test]
    fn parser_rejects_like_the_module() {
        let good = frame(&PanelCmd::Line([1, 2, 3, 4]));
        assert_eq!(parse_frame(&good[..10]), Parsed::Incomplete);
        let mut bad = good.clone();
        *bad.last_mut().unwrap() ^= 1;
        assert_eq!(parse_frame(&bad), Parsed::Bad(BadFrame::Checksum));
        let mut bad = good.clone();
        bad[13] = 0;
        assert_eq!(parse_frame(&bad), Parsed::Bad(BadFrame::Trailer));
        let mut bad = good.clone();
        bad[2] = 5;
        assert_eq!(parse_frame(&bad), Parsed::Bad(BadFrame::Length));
        assert_eq!(parse_frame(&good[1..]), Parsed::Bad(BadFrame::Header));
    }

    #[test]
    fn show_sends_handshake_setup_primitives_refresh() {
        let mut d = SerialEpaper::with_config(MockPort::answering(ok()), fast());
        let mut list = VectorList::new();
        list.push(Cmd::Line {
            from: (10, 10),
            to: (255, 255),
            width: 1,
            color: Gray::BLACK,
        })
        .push(Cmd::Rect {
            origin: (10, 10),
            size: (246, 246),
            color: Gray::DARK,
            fill: true,
        })
        .push(Cmd::Text {
            origin: (10, 10),
            text: "Wé".into(),
            size: 1,
            color: Gray::DARK,
        });
        d.show(&Screen::Vector(list)).unwrap();
        let mut want = Vec::new();
        for c in [
            PanelCmd::Handshake,
            PanelCmd::Color {
                fg: Gray::BLACK,
                bg: Gray::WHITE,
            },
            PanelCmd::Clear,
            PanelCmd::Line([10, 10, 255, 255]),
            PanelCmd::Color {
                fg: Gray::DARK,
                bg: Gray::WHITE,
            },
            PanelCmd::Rect {
                corners: [10, 10, 255, 255],
                fill: true,
            },
            PanelCmd::FontEn(Font::Px32),
            PanelCmd::Text {
                x: 10,
                y: 10,
                bytes: b"W?",
            },
            PanelCmd::Refresh,
        ] {
            c.encode(&mut want).unwrap();
        }
        let stats = d.last_stats();
        let port = d.into_inner();
        assert_eq!(port.written, want);
        assert_eq!(stats.frames, 9);
        assert_eq!(stats.bytes, want.len());
        assert_eq!(stats.retries, 0);
    }

    #[test]
    fn thick_line_is_two_filled_triangles() {
        let mut sent = Vec::new();
        let mut list = VectorList::new();
        list.push(Cmd::Line {
            from: (10, 20),
            to: (30, 20),
            width: 3,
            color: Gray::BLACK,
        });
        plan_screen(&list, &mut |c| {
            sent.push(format!("{c:?}"));
            Ok(())
        })
        .unwrap();
        assert_eq!(
            sent,
            [
                "Triangle { points: [10, 19, 30, 19, 30, 21], fill: true }",
                "Triangle { points: [10, 19, 30, 21, 10, 21], fill: true }"
            ]
        );
    }

    #[test]
    fn lines_and_rects_are_clipped() {
        let mut sent = Vec::new();
        let mut list = VectorList::new();
        list.push(Cmd::Line {
            from: (-100, 300),
            to: (900, 300),
            width: 1,
            color: Gray::BLACK,
        })
        .push(Cmd::Line {
            from: (-10, -10),
            to: (-1, -5),
            width: 1,
            color: Gray::BLACK,
        })
        .push(Cmd::Rect {
            origin: (790, -5),
            size: (20, 10),
            color: Gray::BLACK,
            fill: true,
        })
        .push(Cmd::Circle {
            center: (-3, 4),
            radius: 5,
            color: Gray::BLACK,
            fill: true,
        });
        let skipped = plan_screen(&list, &mut |c| {
            sent.push(format!("{c:?}"));
            Ok(())
        })
        .unwrap();
        assert_eq!(skipped, 1);
        assert_eq!(
            sent,
            [
                "Line([0, 300, 799, 300])",
                "Rect { corners: [790, 0, 799, 4], fill: true }"
            ]
        );
    }

    #[test]
    fn raster_is_refused() {
        let mut d = SerialEpaper::with_config(MockPort::answering(ok()), fast());
        let r = crate::EinkFrame::new(d.size());
        let e = d.show(&Screen::Raster(r)).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Format);
        assert!(e.to_string().contains("primitives only"), "{e}");
        assert!(d.into_inner().written.is_empty());
    }

    #[test]
    fn silence_times_out_after_bounded_retries() {
        let mut d = SerialEpaper::with_config(MockPort::answering(Reply::Silent), fast());
        let e = d.show(&Screen::Vector(VectorList::new())).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Timeout);
        assert_eq!(e.command(), Some(code::HANDSHAKE));
        assert!(e.to_string().contains("no answer after 3 tries"), "{e}");
        let port = d.into_inner();
        assert_eq!(port.writes, 3);
        assert_eq!(port.written, frame(&PanelCmd::Handshake).repeat(3));
    }

    #[test]
    fn garbage_is_a_format_error_and_a_retry_recovers() {
        let mut d =
            SerialEpaper::with_config(MockPort::answering(Reply::Bytes(b"xy".to_vec())), fast());
        let e = d.handshake().unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Format);
        let mut port = d.into_inner();
        port.default = ok();
        port.script.push_back(Reply::Bytes(b"Error".to_vec()));
        let mut d = SerialEpaper::with_config(port, fast());
        d.show(&Screen::Vector(VectorList::new())).unwrap();
        assert_eq!(d.last_stats().retries, 1);
        assert_eq!(d.last_stats().frames, 4);
    }

    #[test]
    fn closed_link_is_disconnected() {
        let mut d = SerialEpaper::with_config(MockPort::answering(Reply::Closed), fast());
        let e = d.show(&Screen::Vector(VectorList::new())).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Disconnected);
        assert!(e.inner().is_some());
    }

    #[derive(Clone, Default)]
    struct Pins(std::sync::Arc<std::sync::Mutex<Vec<&'static str>>>);

    impl PanelPins for Pins {
        fn wake(&mut self) -> io::Result<()> {
            self.0.lock().unwrap().push("wake");
            Ok(())
        }
        fn reset(&mut self) -> io::Result<()> {
            self.0.lock().unwrap().push("reset");
            Ok(())
        }
    }

    #[test]
    fn pins_wake_a_sleeping_panel() {
        let pins = Pins::default();
        let mut d = SerialEpaper::with_config(MockPort::answering(ok()), fast());
        d.set_pins(Box::new(pins.clone()));
        d.sleep().unwrap();
        d.show(&Screen::Vector(VectorList::new())).unwrap();
        assert_eq!(*pins.0.lock().unwrap(), ["wake"]);
        d.reset().unwrap();
        assert_eq!(*pins.0.lock().unwrap(), ["wake", "reset"]);
        // A silent handshake is tried again after a wake pulse.
        let mut port = d.into_inner();
        port.script
            .extend([Reply::Silent, Reply::Silent, Reply::Silent]);
        let mut d = SerialEpaper::with_config(port, fast());
        d.set_pins(Box::new(pins.clone()));
        d.handshake().unwrap();
        assert_eq!(*pins.0.lock().unwrap(), ["wake", "reset", "wake"]);
    }

    #[test]
    fn font_classes() {
        assert_eq!(font_for(0), Font::Px32);
        assert_eq!(font_for(1), Font::Px32);
        assert_eq!(font_for(2), Font::Px48);
        assert_eq!(font_for(9).px(), 48);
    }
}
