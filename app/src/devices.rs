//! Opening a board's real devices from its [`BoardConfig`]: the camera
//! (V4L2, or libcamera with the `libcamera` feature), the record button
//! and status LED (GPIO), the UART e-paper panel with its WAKE_UP and RESET
//! lines, and the ESC/POS printer (serial or USB lp). Built with the
//! `board` feature (on by default); the firmware loop drives what these
//! return through the hal traits.

use std::time::Duration;

use kinogram_hal::linux::epaper::{EpaperConfig, SerialEpaper};
use kinogram_hal::linux::escpos::{EscPosError, EscPosPrinter, Flow};
use kinogram_hal::linux::gpio::{
    Bias as HalBias, Button, CdevEdges, CdevError, CdevLed, CdevOutput, CdevPanelPins, LineId,
    LineSpec, PANEL_PULSE,
};
#[cfg(feature = "libcamera")]
use kinogram_hal::linux::libcamera::{LibcameraError, LibcameraSource};
use kinogram_hal::linux::v4l2::{open_source, V4l2Device};
use kinogram_hal::linux::v4l2_stream::{StreamConfig, StreamRequest, V4l2Error, V4l2Source};
use kinogram_hal::{
    CardPrinter, Error, ErrorKind, ErrorType, Fps, FrameBuf, FrameFormat, FrameInfo, FrameSource,
    PrintRaster,
};

use crate::config::{Bias, BoardConfig, CameraBackend, FlowControl, GpioLine};

/// What a camera asks for on `board` (colour always: the landmark network
/// and colour models need it; a GREY camera still gives grey).
pub fn stream_request(board: &BoardConfig) -> Option<StreamRequest> {
    Some(StreamRequest {
        width: board.camera.width,
        height: board.camera.height,
        fps: Fps::new(board.camera.fps, 1)?,
        rgb: true,
    })
}

/// The board's camera, whichever backend it uses.
#[derive(Debug)]
pub enum Camera {
    /// A V4L2 node.
    V4l2(V4l2Source<V4l2Device>),
    /// A libcamera camera.
    #[cfg(feature = "libcamera")]
    Libcamera(LibcameraSource),
}

/// A camera error of either backend.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// From V4L2.
    #[error(transparent)]
    V4l2(#[from] V4l2Error),
    /// From libcamera.
    #[cfg(feature = "libcamera")]
    #[error(transparent)]
    Libcamera(#[from] LibcameraError),
    /// The board file asks for a backend this build lacks.
    #[error("camera backend {0:?} is not built in (cargo feature)")]
    Unavailable(CameraBackend),
}

impl Error for CameraError {
    fn kind(&self) -> ErrorKind {
        match self {
            CameraError::V4l2(e) => e.kind(),
            #[cfg(feature = "libcamera")]
            CameraError::Libcamera(e) => e.kind(),
            CameraError::Unavailable(_) => ErrorKind::Other,
        }
    }
}

impl ErrorType for Camera {
    type Error = CameraError;
}

impl FrameSource for Camera {
    fn format(&self) -> FrameFormat {
        match self {
            Camera::V4l2(s) => s.format(),
            #[cfg(feature = "libcamera")]
            Camera::Libcamera(s) => s.format(),
        }
    }

    fn read_frame(&mut self, buf: &mut FrameBuf) -> Result<Option<FrameInfo>, CameraError> {
        match self {
            Camera::V4l2(s) => Ok(s.read_frame(buf)?),
            #[cfg(feature = "libcamera")]
            Camera::Libcamera(s) => Ok(s.read_frame(buf)?),
        }
    }
}

/// How long one frame read may wait: two seconds, or ten frame times for
/// very slow rates.
fn frame_timeout(board: &BoardConfig) -> Duration {
    Duration::from_millis((10_000 / u64::from(board.camera.fps.max(1))).max(2000))
}

/// Opens and negotiates the board's camera.
pub fn open_camera(board: &BoardConfig) -> Result<Camera, CameraError> {
    let Some(req) = stream_request(board) else {
        return Err(CameraError::Unavailable(board.camera.backend));
    };
    match board.camera.backend {
        CameraBackend::V4l2 => {
            let config = StreamConfig {
                frame_timeout: frame_timeout(board),
                ..StreamConfig::default()
            };
            Ok(Camera::V4l2(open_source(
                board.camera.v4l2_device(),
                req,
                config,
            )?))
        }
        #[cfg(feature = "libcamera")]
        CameraBackend::Libcamera => Ok(Camera::Libcamera(LibcameraSource::open(
            board.camera.libcamera_index(),
            req,
            frame_timeout(board),
        )?)),
        other => Err(CameraError::Unavailable(other)),
    }
}

/// The hal's line spec for a board line.
pub fn line_spec(line: &GpioLine, bias: Bias) -> LineSpec {
    let id = match (&line.line_name, &line.chip, line.line) {
        (Some(name), _, _) => LineId::Name(name.clone()),
        (None, Some(chip), Some(offset)) => LineId::Offset {
            chip: chip.clone(),
            offset,
        },
        // The config's validation refuses lines with neither.
        _ => LineId::Name(String::new()),
    };
    LineSpec {
        id,
        active_low: line.active_low,
        bias: match bias {
            Bias::PullUp => HalBias::PullUp,
            Bias::PullDown => HalBias::PullDown,
            Bias::Disabled => HalBias::Disabled,
            Bias::AsIs => HalBias::AsIs,
        },
    }
}

/// The record button, if the board wires one: kernel debounce where the
/// kernel takes it, else user-space debounce over the same period.
pub fn open_button(board: &BoardConfig) -> Result<Option<Button<CdevEdges>>, CdevError> {
    let b = &board.button;
    let Some(line) = b.gpio() else {
        return Ok(None);
    };
    let debounce = Duration::from_millis(u64::from(b.debounce_ms));
    let (edges, soft) = CdevEdges::open(&line_spec(&line, b.bias), debounce)?;
    Ok(Some(Button::new(
        edges,
        u64::try_from(soft.as_micros()).unwrap_or(u64::MAX),
    )))
}

/// The status LED, if fitted.
pub fn open_led(board: &BoardConfig) -> Result<Option<CdevLed>, CdevError> {
    board
        .led
        .as_ref()
        .map(|l| CdevOutput::open(&line_spec(l, Bias::AsIs)))
        .transpose()
}

/// A device the board file names that failed to open.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The e-paper panel.
    #[error("{0}")]
    Panel(#[from] kinogram_hal::linux::epaper::EpaperError),
    /// A GPIO line.
    #[error("{0}")]
    Gpio(#[from] CdevError),
    /// The printer.
    #[error("{0}")]
    Printer(#[from] EscPosError),
}

/// The UART e-paper panel with its WAKE_UP and RESET lines, if the board
/// has a panel port.
pub fn open_panel(
    board: &BoardConfig,
) -> Result<Option<SerialEpaper<serialport::TTYPort>>, OpenError> {
    let d = &board.display;
    let Some(port) = d.port.as_deref() else {
        return Ok(None);
    };
    let mut panel = SerialEpaper::open(port, d.baud, EpaperConfig::default())?;
    let wake = d
        .wake
        .as_ref()
        .map(|l| CdevOutput::open(&line_spec(l, Bias::AsIs)))
        .transpose()?;
    let reset = d
        .reset
        .as_ref()
        .map(|l| CdevOutput::open(&line_spec(l, Bias::AsIs)))
        .transpose()?;
    if wake.is_some() || reset.is_some() {
        panel.set_pins(Box::new(CdevPanelPins {
            wake,
            reset,
            pulse: PANEL_PULSE,
        }));
    }
    Ok(Some(panel))
}

/// The board's printer, on a serial port or a USB lp device file.
#[derive(Debug)]
pub enum Printer {
    /// A serial printer.
    Serial(EscPosPrinter<serialport::TTYPort>),
    /// A USB printer's device file.
    Lp(EscPosPrinter<std::fs::File>),
}

impl ErrorType for Printer {
    type Error = EscPosError;
}

impl CardPrinter for Printer {
    fn width_dots(&self) -> u32 {
        match self {
            Printer::Serial(p) => p.width_dots(),
            Printer::Lp(p) => p.width_dots(),
        }
    }

    fn print(&mut self, raster: &PrintRaster) -> Result<(), EscPosError> {
        match self {
            Printer::Serial(p) => p.print(raster),
            Printer::Lp(p) => p.print(raster),
        }
    }
}

/// The printer, if the board has one with a port or device file.
pub fn open_printer(board: &BoardConfig) -> Result<Option<Printer>, EscPosError> {
    let Some(p) = &board.printer else {
        return Ok(None);
    };
    if let Some(lp) = p.lp_device.as_deref() {
        return Ok(Some(Printer::Lp(EscPosPrinter::open_lp(lp, p.width_dots)?)));
    }
    let Some(port) = p.port.as_deref() else {
        return Ok(None);
    };
    let flow = match p.flow_control {
        FlowControl::None => Flow::None,
        FlowControl::Hardware => Flow::Hardware,
        FlowControl::Xonxoff => Flow::XonXoff,
    };
    Ok(Some(Printer::Serial(EscPosPrinter::open_serial(
        port,
        p.baud,
        flow,
        p.width_dots,
        p.paper_status,
    )?)))
}

/// The systemd service manager's notification socket (`sd_notify`), for
/// `Type=notify` and `WatchdogSec=` in `deploy/kinogram.service`: the
/// firmware calls [`Watchdog::ready`] once started and [`Watchdog::ping`]
/// at least every [`Watchdog::interval`]; a loop that hangs stops pinging
/// and systemd restarts the service.
#[derive(Debug)]
pub struct Watchdog {
    socket: std::os::unix::net::UnixDatagram,
    addr: std::os::unix::net::SocketAddr,
    interval: Option<Duration>,
}

impl Watchdog {
    /// From `NOTIFY_SOCKET` and `WATCHDOG_USEC`; `None` outside systemd.
    pub fn from_env() -> Option<Self> {
        let path = std::env::var_os("NOTIFY_SOCKET")?;
        let usec = std::env::var("WATCHDOG_USEC")
            .ok()
            .and_then(|v| v.parse::<u64>().ok());
        Self::new(&path, usec).ok()
    }

    /// Notifications to the socket at `path` (a leading `@` is Linux's
    /// abstract namespace); pings due every half of `watchdog_usec`.
    pub fn new(path: &std::ffi::OsStr, watchdog_usec: Option<u64>) -> std::io::Result<Self> {
        use std::os::linux::net::SocketAddrExt;
        use std::os::unix::ffi::OsStrExt;
        use std::os::unix::net::{SocketAddr, UnixDatagram};
        let bytes = path.as_bytes();
        let addr = match bytes.strip_prefix(b"@") {
            Some(name) => SocketAddr::from_abstract_name(name)?,
            None => SocketAddr::from_pathname(std::path::Path::new(path))?,
        };
        Ok(Self {
            socket: UnixDatagram::unbound()?,
            addr,
            interval: watchdog_usec
                .filter(|&u| u > 0)
                .map(|u| Duration::from_micros(u / 2)),
        })
    }

    fn send(&self, msg: &str) -> std::io::Result<()> {
        self.socket
            .send_to_addr(msg.as_bytes(), &self.addr)
            .map(|_| ())
    }

    /// Tells systemd the service is up (`READY=1`).
    pub fn ready(&self) -> std::io::Result<()> {
        self.send("READY=1")
    }

    /// Keeps the watchdog from firing (`WATCHDOG=1`).
    pub fn ping(&self) -> std::io::Result<()> {
        self.send("WATCHDOG=1")
    }

    /// A one-line status for `systemctl status` (`STATUS=...`).
    pub fn status(&self, text: &str) -> std::io::Result<()> {
        self.send(&format!("STATUS={text}"))
    }

    /// How often to ping: half the unit's `WatchdogSec`, or `None` when
    /// the unit has no watchdog.
    pub fn interval(&self) -> Option<Duration> {
        self.interval
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bouncy button, debounced in user space, read by the firmware's
    /// gesture decoder: one short press, then a 1.6 s hold.
    #[test]
    fn bouncy_edges_become_gestures() {
        use crate::firmware::gesture::{Gesture, GestureDecoder};
        use kinogram_hal::linux::gpio::{Edge, EdgeSource};
        use kinogram_hal::RecordButton;

        struct Script(std::collections::VecDeque<(u64, bool)>, u64);
        impl EdgeSource for Script {
            type Error = std::convert::Infallible;
            fn next_edge(&mut self) -> Result<Option<Edge>, Self::Error> {
                Ok(match self.0.front() {
                    Some(&(t, active)) if t <= self.1 => {
                        self.0.pop_front();
                        Some(Edge {
                            active,
                            timestamp_us: t,
                        })
                    }
                    _ => None,
                })
            }
            fn now_us(&mut self) -> u64 {
                self.1
            }
        }
        let ms = 1000;
        let bouncy = |t: u64, active: bool| [(t, active), (t + ms, !active), (t + 3 * ms, active)];
        let mut script = Vec::new();
        script.extend(bouncy(100 * ms, true));
        script.extend(bouncy(300 * ms, false));
        script.extend(bouncy(1000 * ms, true));
        script.extend(bouncy(2600 * ms, false));
        let mut button = Button::new(Script(script.into_iter().collect(), 0), 20 * ms);
        let mut gestures = GestureDecoder::new(1500, 400);
        gestures.set_doubles(false);
        let mut got = Vec::new();
        // The firmware's loop: poll every 10 ms.
        for step in 0..300u64 {
            let now = step * 10 * ms;
            button.edges_mut().1 = now;
            while let Some(e) = button.poll_event().unwrap() {
                got.extend(gestures.edge(e));
            }
            got.extend(gestures.poll(now));
        }
        assert_eq!(got, [Gesture::Short, Gesture::Long]);
    }

    #[test]
    fn watchdog_speaks_sd_notify() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("notify");
        let server = std::os::unix::net::UnixDatagram::bind(&path).unwrap();
        let w = Watchdog::new(path.as_os_str(), Some(30_000_000)).unwrap();
        assert_eq!(w.interval(), Some(Duration::from_secs(15)));
        w.ready().unwrap();
        w.ping().unwrap();
        w.status("recording").unwrap();
        let mut buf = [0u8; 64];
        let mut got = Vec::new();
        for _ in 0..3 {
            let n = server.recv(&mut buf).unwrap();
            got.push(String::from_utf8_lossy(&buf[..n]).into_owned());
        }
        assert_eq!(got, ["READY=1", "WATCHDOG=1", "STATUS=recording"]);
        let abstract_name = std::ffi::OsStr::new("@kinogram-test-notify");
        assert_eq!(Watchdog::new(abstract_name, None).unwrap().interval(), None);
    }

    fn board(name: &str) -> BoardConfig {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../board-configs")
            .join(name);
        BoardConfig::load(&path).unwrap()
    }

    #[test]
    fn line_specs_from_board_files() {
        let pi4 = board("rpi4-uvc.toml");
        let s = line_spec(&pi4.button.gpio().unwrap(), pi4.button.bias);
        assert_eq!(
            s.id,
            LineId::Offset {
                chip: "gpiochip0".into(),
                offset: 17
            }
        );
        assert!(s.active_low);
        assert_eq!(s.bias, HalBias::PullUp);
        let pi5 = board("rpi5-cm3.toml");
        let r = line_spec(pi5.display.reset.as_ref().unwrap(), Bias::AsIs);
        assert_eq!(r.id, LineId::Name("GPIO24".into()));
        assert!(r.active_low);
    }

    #[test]
    fn missing_devices_fail_with_their_kind() {
        let mut b = board("rpi4-uvc.toml");
        b.camera.device = Some("/dev/kinogram-no-video".into());
        let e = open_camera(&b).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Disconnected);
        b.printer.as_mut().unwrap().port = Some("/dev/kinogram-no-tty".into());
        assert!(open_printer(&b).is_err());
        let sim = board("sim.toml");
        assert!(matches!(
            open_camera(&sim),
            Err(CameraError::Unavailable(CameraBackend::Sim))
        ));
        assert!(open_panel(&sim).unwrap().is_none());
        assert!(open_button(&sim).unwrap().is_none());
        assert!(open_led(&sim).unwrap().is_none());
        assert!(open_printer(&sim).unwrap().is_none());
        assert_eq!(frame_timeout(&sim), Duration::from_secs(2));
    }
}

/// Whether the kernel says the system clock is synchronised (NTP):
/// `adjtimex(2)` in read-only mode returns a state other than `TIME_ERROR`
/// and the status lacks `STA_UNSYNC` (`kinogram::firmware::clock`).
///
/// This is the crate's only `unsafe`: neither `rustix` nor `nix` wraps
/// `adjtimex`, so it is called through `libc`.
#[allow(unsafe_code)]
pub fn kernel_clock_synchronised() -> std::io::Result<bool> {
    // SAFETY: `libc::timex` is a plain C struct of integers and a
    // `timeval`, for which all-zero bytes are a valid value; `modes == 0`
    // makes the call read-only, and the kernel writes only into `tx`, which
    // lives until the call returns.
    let mut tx: libc::timex = unsafe { std::mem::zeroed() };
    // SAFETY: as above; `&mut tx` is a valid, exclusive pointer.
    let state = unsafe { libc::adjtimex(&mut tx) };
    if state == -1 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(state != libc::TIME_ERROR && tx.status & libc::STA_UNSYNC == 0)
}

#[cfg(test)]
mod clock_tests {
    #[test]
    fn adjtimex_answers() {
        // The answer depends on the machine; the call itself must work.
        let synced = super::kernel_clock_synchronised().unwrap();
        eprintln!("kernel clock synchronised: {synced}");
    }
}
