//! [`PanelEmulator`]: a simulated Waveshare 4.3" e-Paper UART module on a
//! pseudo-terminal, so the real
//! [`SerialEpaper`](kinogram_hal::linux::epaper::SerialEpaper) driver runs
//! against it.
//!
//! [`PanelEmulator::start`] opens a pty pair, keeps the master side on its
//! own thread and hands back the slave side (a real tty, `/dev/pts/N`) for
//! the driver. The thread reads the byte stream like the module: it
//! parses frames with hal's [`parse_frame`] (`A5`, big-endian length of the
//! whole frame, command, data, `CC 33 C3 3C`, XOR), answers `OK` to each
//! valid one and says nothing to a frame with a bad length, trailer or
//! checksum (it drops one byte and looks for the next `A5`). A partial
//! frame left idle for [`FRAME_IDLE`] is dropped, as the module's receiver
//! times out. See `kinogram_hal::linux::epaper` for the protocol and its
//! sources.
//!
//! Each command is drawn with embedded-graphics on an 800×600 four-grey
//! [`EinkFrame`] with the same primitives as [`draw_vector`](crate::display::draw_vector)
//! (1-px lines, rectangles from two inclusive corners, circles of diameter
//! `2r + 1`, triangles); the refresh (`0A`) copies that frame to the
//! "glass" and writes it as `panel-NNN.png` into the folder. Text stands in
//! for the module's own fonts: each ASCII character fills a cell `S/2` wide
//! and `S` high (`S` = 32, 48 or 64 px) with embedded-graphics' 10×20 glyph
//! scaled up, and the cells are recorded as [`TextBox`]es.
//!
//! Faults ([`PanelFault`]) make it behave like a dead, confused, slow or
//! noisy module: no answer, a garbage answer, a late answer, a dropped byte.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;

use crate::watch::wait_until;
use std::time::{Duration, Instant};

use embedded_graphics::mono_font::ascii::FONT_10X20;
use embedded_graphics::mono_font::MonoTextStyle;
use embedded_graphics::pixelcolor::Gray2;
use embedded_graphics::prelude::{Point, Primitive};
use embedded_graphics::primitives::{Circle, Line, PrimitiveStyle, Rectangle, Triangle};
use embedded_graphics::text::{Baseline, Text};
use embedded_graphics::Drawable;
use kinogram_hal::linux::epaper::{parse_frame, Font, PanelCmd, Parsed, ACK, HEIGHT, WIDTH};
use kinogram_hal::linux::Transport;
use kinogram_hal::{EinkFrame, ErrorKind, Gray, Size};
use serialport::TTYPort;

use crate::display::{ensure_dir, write_eink_png};
use crate::SimError;

/// A partial frame that sees no new byte for this long is dropped.
pub const FRAME_IDLE: Duration = Duration::from_millis(100);
/// What a confused module answers (neither `OK` nor a prefix of it).
pub const GARBAGE: &[u8] = b"\xFFER\x00";
/// How long the thread waits for bytes before it looks at its flags.
const POLL: Duration = Duration::from_millis(10);

/// A misbehaviour to inject.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PanelFault {
    /// The next `n` valid frames are ignored: no answer, nothing drawn.
    NoAnswer(u32),
    /// The next `n` valid frames get [`GARBAGE`] instead of `OK` and are not
    /// drawn.
    Garbage(u32),
    /// The next `frames` valid frames are drawn, but answered `OK` only
    /// after `delay` (the module is busy; nothing else is read meanwhile).
    Late {
        /// How late the answer is.
        delay: Duration,
        /// How many frames.
        frames: u32,
    },
    /// The 6th byte received from now on is lost on the line (once).
    DropByte,
}

/// Where one text command's character cells are on the panel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TextBox {
    /// Left.
    pub x: u32,
    /// Top.
    pub y: u32,
    /// Width: characters × `S/2`.
    pub width: u32,
    /// Height: `S`.
    pub height: u32,
}

/// Counters of the emulated module.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PanelStats {
    /// Bytes received.
    pub bytes: u64,
    /// Valid frames received (answered or not).
    pub frames: u64,
    /// Bytes dropped while looking for a frame (bad header, length,
    /// trailer, checksum, or an idle partial frame).
    pub rejected_bytes: u64,
    /// Frames whose command could not be decoded (answered with garbage).
    pub undecodable: u64,
    /// Refreshes done.
    pub refreshes: u64,
}

struct Model {
    fg: Gray,
    bg: Gray,
    font: Font,
    asleep: bool,
    working: EinkFrame,
    glass: EinkFrame,
    boxes: Vec<TextBox>,
    glass_boxes: Vec<TextBox>,
    /// Every valid frame's command byte, in order (for tests).
    log: Vec<u8>,
}

struct State {
    model: Model,
    stats: PanelStats,
    fault: Option<PanelFault>,
    drop_in: Option<u32>,
    stop: bool,
    /// Time of the last byte received (or of the start).
    last_rx: Instant,
    /// Bytes buffered but not yet a whole frame.
    buffered: usize,
    /// A frame is being handled (or its late answer waited for).
    answering: bool,
    /// The last PNG that could not be written.
    error: Option<SimError>,
}

struct Shared {
    state: Mutex<State>,
    changed: Condvar,
    dir: PathBuf,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// The simulated e-paper module. Dropping it stops the thread and closes
/// the pty master, so the driver then sees a dead link.
pub struct PanelEmulator {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    port_name: Option<String>,
}

impl std::fmt::Debug for PanelEmulator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PanelEmulator")
            .field("port_name", &self.port_name)
            .field("stats", &self.stats())
            .finish_non_exhaustive()
    }
}

impl PanelEmulator {
    /// Opens a pty pair and starts the module on the master side; returns it
    /// with the slave side for the driver. PNGs go to `dir` (created now).
    pub fn start(dir: &Path) -> Result<(PanelEmulator, TTYPort), SimError> {
        ensure_dir(dir)?;
        let (master, slave) = TTYPort::pair().map_err(|e| {
            SimError::new(
                "pseudo-terminal",
                ErrorKind::Other,
                format!("cannot open: {e}"),
            )
        })?;
        let size = Size {
            width: WIDTH,
            height: HEIGHT,
        };
        let shared = Arc::new(Shared {
            state: Mutex::new(State {
                model: Model {
                    fg: Gray::BLACK,
                    bg: Gray::WHITE,
                    font: Font::Px32,
                    asleep: false,
                    working: EinkFrame::new(size),
                    glass: EinkFrame::new(size),
                    boxes: Vec::new(),
                    glass_boxes: Vec::new(),
                    log: Vec::new(),
                },
                stats: PanelStats::default(),
                fault: None,
                drop_in: None,
                stop: false,
                last_rx: Instant::now(),
                buffered: 0,
                answering: false,
                error: None,
            }),
            changed: Condvar::new(),
            dir: dir.to_path_buf(),
        });
        let port_name = serialport::SerialPort::name(&slave);
        let worker = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("panel-emulator".into())
            .spawn(move || run(master, &worker))
            .map_err(|e| SimError::io("panel emulator thread", &e))?;
        Ok((
            PanelEmulator {
                shared,
                thread: Some(thread),
                port_name,
            },
            slave,
        ))
    }

    /// The slave side's device path (`/dev/pts/N`).
    pub fn port_name(&self) -> Option<&str> {
        self.port_name.as_deref()
    }

    /// Injects `fault` (replacing one still pending).
    pub fn inject(&self, fault: PanelFault) {
        let mut st = self.shared.lock();
        if fault == PanelFault::DropByte {
            st.drop_in = Some(5);
        } else {
            st.fault = Some(fault);
        }
    }

    /// Removes pending faults.
    pub fn clear_faults(&self) {
        let mut st = self.shared.lock();
        st.fault = None;
        st.drop_in = None;
    }

    /// A rising edge on WAKE_UP: a sleeping module answers again.
    pub fn wake(&self) {
        self.shared.lock().model.asleep = false;
    }

    /// The counters.
    pub fn stats(&self) -> PanelStats {
        self.shared.lock().stats
    }

    /// What the glass shows (after the last refresh).
    pub fn glass(&self) -> EinkFrame {
        self.shared.lock().model.glass.clone()
    }

    /// The text cells shown on the glass.
    pub fn glass_text(&self) -> Vec<TextBox> {
        self.shared.lock().model.glass_boxes.clone()
    }

    /// Command bytes of all valid frames so far, in order.
    pub fn command_log(&self) -> Vec<u8> {
        self.shared.lock().model.log.clone()
    }

    /// The last PNG write error, if any (the module still answered).
    pub fn take_error(&self) -> Option<SimError> {
        self.shared.lock().error.take()
    }

    /// The PNG refresh `n` (1-based) is written to.
    pub fn path_of(&self, n: u64) -> PathBuf {
        self.shared.dir.join(format!("panel-{n:03}.png"))
    }

    /// Waits until no byte has arrived for `quiet` and nothing is buffered
    /// (late answers included), at most `timeout`; returns whether it did.
    pub fn wait_quiet(&self, quiet: Duration, timeout: Duration) -> bool {
        let sh = &self.shared;
        wait_until(&sh.state, &sh.changed, timeout, |st, now| {
            st.buffered == 0 && !st.answering && now.duration_since(st.last_rx) >= quiet
        })
    }
}

impl Drop for PanelEmulator {
    fn drop(&mut self) {
        self.shared.lock().stop = true;
        if let Some(t) = self.thread.take() {
            // A panicked emulator thread has nothing more to say.
            let _ = t.join();
        }
    }
}

fn run(mut master: TTYPort, shared: &Shared) {
    let mut buf: Vec<u8> = Vec::with_capacity(8192);
    let mut rx = [0u8; 4096];
    let mut scratch = Vec::new();
    loop {
        if shared.lock().stop {
            return;
        }
        let n = match master.read_timeout(&mut rx, POLL) {
            Ok(n) => n,
            // The driver closed its side; it may open it again.
            Err(_) => {
                std::thread::sleep(POLL);
                0
            }
        };
        {
            let mut st = shared.lock();
            let now = Instant::now();
            if n > 0 {
                st.last_rx = now;
                st.stats.bytes += n as u64;
                for &b in &rx[..n] {
                    match st.drop_in {
                        Some(0) => st.drop_in = None,
                        Some(k) => {
                            st.drop_in = Some(k - 1);
                            buf.push(b);
                        }
                        None => buf.push(b),
                    }
                }
            } else if !buf.is_empty() && now.duration_since(st.last_rx) >= FRAME_IDLE {
                st.stats.rejected_bytes += buf.len() as u64;
                buf.clear();
            }
            st.buffered = buf.len();
        }
        loop {
            match parse_frame(&buf) {
                Parsed::Incomplete => break,
                Parsed::Bad(_) => {
                    buf.remove(0);
                    shared.lock().stats.rejected_bytes += 1;
                }
                Parsed::Frame(len) => {
                    shared.lock().answering = true;
                    let answer = handle(&buf[..len], shared, &mut scratch);
                    buf.drain(..len);
                    if let Some((delay, bytes)) = answer {
                        if !delay.is_zero() {
                            std::thread::sleep(delay);
                        }
                        // A write error means the driver is gone; the next
                        // read notices.
                        let _ = master.write_all(bytes);
                    }
                    shared.lock().answering = false;
                }
            }
        }
        shared.lock().buffered = buf.len();
        shared.changed.notify_all();
    }
}

/// Takes one valid frame; returns what to answer and after how long.
fn handle(
    frame: &[u8],
    shared: &Shared,
    scratch: &mut Vec<u8>,
) -> Option<(Duration, &'static [u8])> {
    let mut st = shared.lock();
    st.stats.frames += 1;
    let mut delay = Duration::ZERO;
    match st.fault {
        Some(PanelFault::NoAnswer(n)) if n > 0 => {
            st.fault = (n > 1).then_some(PanelFault::NoAnswer(n - 1));
            return None;
        }
        Some(PanelFault::Garbage(n)) if n > 0 => {
            st.fault = (n > 1).then_some(PanelFault::Garbage(n - 1));
            return Some((Duration::ZERO, GARBAGE));
        }
        Some(PanelFault::Late { delay: d, frames }) if frames > 0 => {
            st.fault = (frames > 1).then_some(PanelFault::Late {
                delay: d,
                frames: frames - 1,
            });
            delay = d;
        }
        _ => {}
    }
    if st.model.asleep {
        return None;
    }
    let Ok(cmd) = PanelCmd::decode(frame) else {
        st.stats.undecodable += 1;
        return Some((delay, GARBAGE));
    };
    let model = &mut st.model;
    model.log.push(cmd.code());
    apply(model, &cmd);
    if matches!(cmd, PanelCmd::Refresh) {
        st.stats.refreshes += 1;
        let n = st.stats.refreshes;
        let path = shared.dir.join(format!("panel-{n:03}.png"));
        if let Err(e) = write_eink_png(&st.model.glass, &path, scratch) {
            st.error = Some(e);
        }
    }
    Some((delay, ACK))
}

fn color(g: Gray) -> Gray2 {
    Gray2::new(g.level())
}

fn pt(x: u16, y: u16) -> Point {
    Point::new(i32::from(x), i32::from(y))
}

/// Draws one command on the working frame (or changes the module state).
fn apply(m: &mut Model, cmd: &PanelCmd<'_>) {
    let stroke = PrimitiveStyle::with_stroke(color(m.fg), 1);
    let fill = PrimitiveStyle::with_fill(color(m.fg));
    let target = &mut m.working;
    // Drawing on an EinkFrame cannot fail (its error is Infallible).
    match *cmd {
        PanelCmd::Handshake
        | PanelCmd::SetBaud(_)
        | PanelCmd::Rotation(_)
        | PanelCmd::FontZh(_) => {}
        PanelCmd::Sleep => m.asleep = true,
        PanelCmd::Refresh => {
            m.glass.clone_from(&m.working);
            m.glass_boxes.clone_from(&m.boxes);
        }
        PanelCmd::Color { fg, bg } => {
            m.fg = fg;
            m.bg = bg;
        }
        PanelCmd::FontEn(f) => m.font = f,
        PanelCmd::Clear => {
            target.fill(m.bg);
            m.boxes.clear();
        }
        PanelCmd::Point(x, y) => target.set(u32::from(x), u32::from(y), m.fg),
        PanelCmd::Line([x0, y0, x1, y1]) => {
            let Ok(()) = Line::new(pt(x0, y0), pt(x1, y1))
                .into_styled(stroke)
                .draw(target);
        }
        PanelCmd::Rect {
            corners: [x0, y0, x1, y1],
            fill: f,
        } => {
            let r = Rectangle::with_corners(pt(x0, y0), pt(x1, y1));
            let Ok(()) = r.into_styled(if f { fill } else { stroke }).draw(target);
        }
        PanelCmd::Circle { x, y, r, fill: f } => {
            let d = u32::from(r) * 2 + 1;
            let Ok(()) = Circle::with_center(pt(x, y), d)
                .into_styled(if f { fill } else { stroke })
                .draw(target);
        }
        PanelCmd::Triangle { points: p, fill: f } => {
            let t = Triangle::new(pt(p[0], p[1]), pt(p[2], p[3]), pt(p[4], p[5]));
            let Ok(()) = t.into_styled(if f { fill } else { stroke }).draw(target);
        }
        PanelCmd::Text { x, y, bytes } => {
            let h = m.font.px();
            let w = h / 2;
            let (x, y) = (u32::from(x), u32::from(y));
            for (i, &b) in (0u32..).zip(bytes) {
                draw_glyph(target, b, x + i * w, y, w, h, m.fg);
            }
            m.boxes.push(TextBox {
                x,
                y,
                width: w * u32::try_from(bytes.len()).unwrap_or(u32::MAX / w.max(1)),
                height: h,
            });
        }
    }
}

/// Draws byte `b` (ASCII; others as `?`) into the `w`×`h` cell at `(x, y)`,
/// scaling embedded-graphics' 10×20 glyph by nearest neighbour.
fn draw_glyph(target: &mut EinkFrame, b: u8, x: u32, y: u32, w: u32, h: u32, g: Gray) {
    const GW: u32 = 10;
    const GH: u32 = 20;
    let mut glyph = EinkFrame::new(Size {
        width: GW,
        height: GH,
    });
    let mut s = [0u8; 4];
    let c = if b.is_ascii_graphic() || b == b' ' {
        char::from(b)
    } else {
        '?'
    };
    let style = MonoTextStyle::new(&FONT_10X20, Gray2::new(0));
    let Ok(_) = Text::with_baseline(c.encode_utf8(&mut s), Point::zero(), style, Baseline::Top)
        .draw(&mut glyph);
    for v in 0..h {
        for u in 0..w {
            if glyph.get(u * GW / w, v * GH / h) == Some(Gray::BLACK) {
                target.set(x + u, y + v, g);
            }
        }
    }
}
