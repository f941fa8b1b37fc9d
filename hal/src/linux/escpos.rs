//! [`EscPosPrinter`]: an ESC/POS thermal printer (58 mm, 384 dots at
//! 203 dpi, or wider) on a serial port or a USB printer device file
//! (`/dev/usb/lp0`), printing a [`PrintRaster`] as raster bit images.
//!
//! # Byte stream of one print
//!
//! ```text
//! 1B 40                       ESC @      initialise
//! 1B 61 01                    ESC a 1    centre
//! 1D 76 30 00 xL xH yL yH d…  GS v 0     raster band, normal density (m = 0)
//! …                                      one per band of `band_rows` rows
//! 1B 64 n                     ESC d n    feed n lines (past the tear bar)
//! 1D 56 42 00                 GS V 66 0  feed to the cutter and cut
//! ```
//!
//! `xL + 256·xH` is the number of bytes per row (the raster's stride), `yL
//! + 256·yH` the rows in the band; the data are the rows, most significant
//! bit leftmost, 1 = black, exactly [`PrintRaster`]'s layout. The image is
//! sent in bands of [`DEFAULT_BAND_ROWS`] (24) rows because cheap printers
//! have small receive buffers and some cap one `GS v 0` image's height
//! (the HPRT TP80K manual allows at most 2303 rows); 24 rows of a 384-dot
//! raster are 1,152 data bytes plus 8 header bytes. Printers without a
//! cutter ignore `GS V`.
//!
//! Paper status (optional): `10 04 04` (DLE EOT 4, real-time "roll paper
//! sensor status") asks for one byte: bits 1 and 4 are fixed on, bits 0
//! and 7 off; bits 2–3 set mean "near end", bits 5–6 set mean "paper
//! out". Without a status reader, or when the printer does not answer in
//! time, the status is [`PaperStatus::Unknown`] and the print goes ahead.
//!
//! On the board: [`EscPosPrinter::open_lp`] for a USB printer's device
//! file (`/dev/usb/lp0`, the kernel's usblp driver; no status: its read
//! side is not used), or [`EscPosPrinter::open_serial`] for a serial one,
//! with [`Flow::None`], [`Flow::Hardware`] (RTS/CTS) or [`Flow::XonXoff`]
//! (the kernel's IXON: an XOFF from the printer stops our output until
//! XON; raster bytes equal to XON/XOFF are sent unchanged, since IXON acts
//! on received bytes only, and no paper-status answer is ever 0x11 or
//! 0x13). A serial port gets a write timeout of [`SERIAL_WRITE_TIMEOUT`],
//! long enough for flow control to hold the data while the head prints; a
//! printer that stays stalled past it fails the print with
//! `ErrorKind::Timeout`. The status reader is a clone of the same port.
//!
//! Sources checked: the `GS v 0` layout (`1D 76 30 m xL xH yL yH d1…dk`,
//! `k = (xL + xH·256)·(yL + yH·256)`, MSB = leftmost dot, 1 prints) in the
//! HPRT TP80K and Daisy 1200 programmer's manuals and the Seiko DPU-S445
//! specification; `GS V m n` with `m = 66` ("feed to cutting position +
//! n, then cut") in the Citizen CBM1000 / iDP3240, Microcom 814M and NCR
//! 7168 references; DLE EOT 4's bit table in Epson's ESC/POS reference
//! (TM-T88III, "Paper roll Status commands DLE EOT").

use core::fmt;
use std::io::{self, Write};
use std::time::Duration;

use crate::error::{Error, ErrorKind, ErrorType};
use crate::linux::{io_kind, Transport};
use crate::printer::{CardPrinter, PrintRaster};

/// `ESC @`: initialise.
pub const INIT: [u8; 2] = [0x1B, 0x40];
/// `ESC a 1`: centre.
pub const CENTER: [u8; 3] = [0x1B, 0x61, 0x01];
/// `GS v 0`, before the mode byte.
pub const RASTER: [u8; 3] = [0x1D, 0x76, 0x30];
/// `ESC d`, before the line count.
pub const FEED: [u8; 2] = [0x1B, 0x64];
/// `GS V 66 0`: feed to the cutter and cut.
pub const CUT: [u8; 4] = [0x1D, 0x56, 0x42, 0x00];
/// `DLE EOT 4`: real-time roll paper sensor status.
pub const STATUS_PAPER: [u8; 3] = [0x10, 0x04, 0x04];
/// Rows per `GS v 0` band unless told otherwise.
pub const DEFAULT_BAND_ROWS: u16 = 24;
/// Lines fed after the image unless told otherwise.
pub const DEFAULT_FEED_LINES: u8 = 4;
/// How long to wait for a status byte unless told otherwise.
pub const DEFAULT_STATUS_TIMEOUT: Duration = Duration::from_millis(300);

/// How long a write to a serial printer may stall under flow control.
pub const SERIAL_WRITE_TIMEOUT: Duration = Duration::from_secs(10);

/// Serial flow control.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// None.
    None,
    /// RTS/CTS.
    Hardware,
    /// XON/XOFF.
    XonXoff,
}

/// What the roll paper sensor says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PaperStatus {
    /// Paper present.
    Present,
    /// Paper present but running out.
    NearEnd,
    /// No paper.
    Out,
    /// No status (no reader, no answer in time, or an answer that is not a
    /// status byte).
    Unknown,
}

impl PaperStatus {
    /// Reads a DLE EOT 4 answer byte.
    pub fn from_byte(b: u8) -> PaperStatus {
        // Bits 1 and 4 fixed on, 0 and 7 fixed off.
        if b & 0x93 != 0x12 {
            PaperStatus::Unknown
        } else if b & 0x60 != 0 {
            PaperStatus::Out
        } else if b & 0x0C != 0 {
            PaperStatus::NearEnd
        } else {
            PaperStatus::Present
        }
    }
}

/// Appends the whole byte stream for printing `raster` to `out`.
pub fn encode_print(
    raster: &PrintRaster,
    band_rows: u16,
    feed_lines: u8,
    cut: bool,
    out: &mut Vec<u8>,
) {
    out.extend_from_slice(&INIT);
    out.extend_from_slice(&CENTER);
    let stride = raster.stride();
    let band = usize::from(band_rows.max(1));
    let bytes = raster.as_bytes();
    // PrintRaster widths fit u32, so the stride fits 16 bits only for
    // rasters up to 524,280 dots; `print` refuses wider ones first.
    let [xl, xh] = u16::try_from(stride).unwrap_or(u16::MAX).to_le_bytes();
    for rows in bytes.chunks(stride.max(1) * band) {
        let n = rows.len() / stride.max(1);
        let [yl, yh] = u16::try_from(n).unwrap_or(u16::MAX).to_le_bytes();
        out.extend_from_slice(&RASTER);
        out.extend_from_slice(&[0, xl, xh, yl, yh]);
        out.extend_from_slice(rows);
    }
    out.extend_from_slice(&FEED);
    out.push(feed_lines);
    if cut {
        out.extend_from_slice(&CUT);
    }
}

/// Reads status answers: the read half of a port (`Transport` gives it).
pub trait StatusReader: Send {
    /// Drops bytes not read yet.
    fn discard(&mut self) -> io::Result<()>;
    /// Reads at most `buf.len()` bytes, waiting at most `timeout`; `Ok(0)`
    /// is a timeout.
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;
}

impl<T: Transport + Send> StatusReader for T {
    fn discard(&mut self) -> io::Result<()> {
        self.discard_input()
    }

    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        self.read_timeout(buf, timeout)
    }
}

/// An ESC/POS printer on any byte writer.
pub struct EscPosPrinter<W> {
    port: W,
    width_dots: u32,
    band_rows: u16,
    feed_lines: u8,
    cut: bool,
    status: Option<Box<dyn StatusReader>>,
    status_timeout: Duration,
    buf: Vec<u8>,
    last_bytes: usize,
}

impl<W> fmt::Debug for EscPosPrinter<W> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("EscPosPrinter")
            .field("width_dots", &self.width_dots)
            .field("band_rows", &self.band_rows)
            .field("feed_lines", &self.feed_lines)
            .field("cut", &self.cut)
            .field("status", &self.status.is_some())
            .finish_non_exhaustive()
    }
}

impl<W: Write> EscPosPrinter<W> {
    /// A printer `width_dots` wide on `port`, without status: bands of
    /// [`DEFAULT_BAND_ROWS`], [`DEFAULT_FEED_LINES`] lines of feed, and a cut.
    pub fn new(port: W, width_dots: u32) -> Self {
        Self {
            port,
            width_dots,
            band_rows: DEFAULT_BAND_ROWS,
            feed_lines: DEFAULT_FEED_LINES,
            cut: true,
            status: None,
            status_timeout: DEFAULT_STATUS_TIMEOUT,
            buf: Vec::new(),
            last_bytes: 0,
        }
    }

    /// Rows per `GS v 0` command (at least 1).
    pub fn with_band_rows(mut self, rows: u16) -> Self {
        self.band_rows = rows.max(1);
        self
    }

    /// Lines fed after the image, and whether to cut.
    pub fn with_feed(mut self, lines: u8, cut: bool) -> Self {
        self.feed_lines = lines;
        self.cut = cut;
        self
    }

    /// Reads paper status through `reader` (for a serial port, a clone of
    /// it: `TTYPort::try_clone_native`), waiting at most `timeout`.
    pub fn with_status(mut self, reader: Box<dyn StatusReader>, timeout: Duration) -> Self {
        self.status = Some(reader);
        self.status_timeout = timeout;
        self
    }

    /// Bytes written by the last print.
    pub fn last_bytes(&self) -> usize {
        self.last_bytes
    }

    /// The port back.
    pub fn into_inner(self) -> W {
        self.port
    }

    /// Asks for the roll paper sensor status (`DLE EOT 4`).
    pub fn paper_status(&mut self) -> Result<PaperStatus, EscPosError> {
        let Some(reader) = self.status.as_mut() else {
            return Ok(PaperStatus::Unknown);
        };
        reader.discard().map_err(EscPosError::io)?;
        self.port
            .write_all(&STATUS_PAPER)
            .map_err(EscPosError::io)?;
        self.port.flush().map_err(EscPosError::io)?;
        let mut b = [0u8; 1];
        let n = reader
            .read(&mut b, self.status_timeout)
            .map_err(EscPosError::io)?;
        Ok(if n == 1 {
            PaperStatus::from_byte(b[0])
        } else {
            PaperStatus::Unknown
        })
    }
}

impl EscPosPrinter<std::fs::File> {
    /// A USB printer's device file (`/dev/usb/lp0`), `width_dots` wide.
    pub fn open_lp(path: &str, width_dots: u32) -> Result<Self, EscPosError> {
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(EscPosError::io)?;
        Ok(Self::new(f, width_dots))
    }
}

impl EscPosPrinter<serialport::TTYPort> {
    /// A serial printer at `path`, 8N1 at `baud` with `flow`, `width_dots`
    /// wide; with `status`, paper status is asked before each print through
    /// a clone of the port.
    pub fn open_serial(
        path: &str,
        baud: u32,
        flow: Flow,
        width_dots: u32,
        status: bool,
    ) -> Result<Self, EscPosError> {
        let port = serialport::new(path, baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(match flow {
                Flow::None => serialport::FlowControl::None,
                Flow::Hardware => serialport::FlowControl::Hardware,
                Flow::XonXoff => serialport::FlowControl::Software,
            })
            .timeout(SERIAL_WRITE_TIMEOUT)
            .open_native()
            .map_err(|e| EscPosError::io(io::Error::from(e)))?;
        let reader = if status {
            Some(
                port.try_clone_native()
                    .map_err(|e| EscPosError::io(io::Error::from(e)))?,
            )
        } else {
            None
        };
        let p = Self::new(port, width_dots);
        Ok(match reader {
            Some(r) => p.with_status(Box::new(r), DEFAULT_STATUS_TIMEOUT),
            None => p,
        })
    }
}

impl<W> ErrorType for EscPosPrinter<W> {
    type Error = EscPosError;
}

impl<W: Write> CardPrinter for EscPosPrinter<W> {
    fn width_dots(&self) -> u32 {
        self.width_dots
    }

    /// Checks the paper (if a status reader was given), then sends the whole
    /// print. Fails with `ErrorKind::Format` for a raster wider than the
    /// head, `ErrorKind::Other` ([`EscPosError::is_paper_out`]) without
    /// paper, `ErrorKind::Disconnected` when the port has gone.
    fn print(&mut self, raster: &PrintRaster) -> Result<(), EscPosError> {
        self.last_bytes = 0;
        if raster.width() > self.width_dots {
            return Err(EscPosError::new(
                ErrorKind::Format,
                Cause::TooWide {
                    raster: raster.width(),
                    head: self.width_dots,
                },
            ));
        }
        if self.paper_status()? == PaperStatus::Out {
            return Err(EscPosError::new(ErrorKind::Other, Cause::PaperOut));
        }
        self.buf.clear();
        encode_print(
            raster,
            self.band_rows,
            self.feed_lines,
            self.cut,
            &mut self.buf,
        );
        self.port.write_all(&self.buf).map_err(EscPosError::io)?;
        self.port.flush().map_err(EscPosError::io)?;
        self.last_bytes = self.buf.len();
        Ok(())
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cause {
    Io,
    TooWide { raster: u32, head: u32 },
    PaperOut,
}

/// The ESC/POS driver's error.
#[derive(Debug)]
pub struct EscPosError {
    kind: ErrorKind,
    cause: Cause,
    source: Option<io::Error>,
}

impl EscPosError {
    fn new(kind: ErrorKind, cause: Cause) -> Self {
        Self {
            kind,
            cause,
            source: None,
        }
    }

    fn io(err: io::Error) -> Self {
        Self {
            kind: io_kind(&err),
            cause: Cause::Io,
            source: Some(err),
        }
    }

    /// The OS error underneath, if any.
    pub fn inner(&self) -> Option<&io::Error> {
        self.source.as_ref()
    }

    /// Whether the printer reported that it has no paper.
    pub fn is_paper_out(&self) -> bool {
        self.cause == Cause::PaperOut
    }
}

impl fmt::Display for EscPosError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.cause, &self.source) {
            (Cause::Io, Some(e)) => write!(f, "printer: {e}"),
            (Cause::Io, None) => write!(f, "printer: {}", self.kind),
            (Cause::TooWide { raster, head }, _) => write!(
                f,
                "printer: raster is {raster} dots wide, the head prints {head}"
            ),
            (Cause::PaperOut, _) => f.write_str("printer: out of paper"),
        }
    }
}

impl std::error::Error for EscPosError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source
            .as_ref()
            .map(|e| e as &(dyn std::error::Error + 'static))
    }
}

impl Error for EscPosError {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linux::mock::{MockPort, Reply};

    fn raster() -> PrintRaster {
        // 10 dots wide (2 bytes per row), 3 rows.
        let mut r = PrintRaster::new(10, 3);
        r.set(0, 0, true);
        r.set(9, 1, true);
        r.set(4, 2, true);
        r
    }

    #[test]
    fn print_stream_is_byte_exact() {
        let mut p = EscPosPrinter::new(Vec::new(), 384).with_band_rows(2);
        p.print(&raster()).unwrap();
        assert_eq!(p.last_bytes(), 34);
        assert_eq!(
            p.into_inner(),
            [
                0x1B, 0x40, // ESC @
                0x1B, 0x61, 0x01, // ESC a 1
                0x1D, 0x76, 0x30, 0x00, 0x02, 0x00, 0x02, 0x00, // GS v 0, 2 bytes x 2 rows
                0x80, 0x00, 0x00, 0x40, //
                0x1D, 0x76, 0x30, 0x00, 0x02, 0x00, 0x01, 0x00, // last band, 1 row
                0x08, 0x00, //
                0x1B, 0x64, 0x04, // ESC d 4
                0x1D, 0x56, 0x42, 0x00, // GS V 66 0
            ]
        );
    }

    #[test]
    fn wide_raster_headers_are_little_endian() {
        let r = PrintRaster::new(384, 600);
        let mut out = Vec::new();
        encode_print(&r, 24, 0, false, &mut out);
        assert_eq!(out[5..13], [0x1D, 0x76, 0x30, 0x00, 48, 0, 24, 0]);
        // 25 bands of 8 + 48 * 24 bytes, 5 bytes before, 3 after.
        assert_eq!(out.len(), 5 + 25 * (8 + 48 * 24) + 3);
        let r = PrintRaster::new(8, 300);
        out.clear();
        encode_print(&r, 300, 1, true, &mut out);
        assert_eq!(out[5..13], [0x1D, 0x76, 0x30, 0x00, 1, 0, 0x2C, 0x01]);
    }

    #[test]
    fn too_wide_is_refused_before_any_byte() {
        let mut p = EscPosPrinter::new(Vec::new(), 8);
        let e = p.print(&raster()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Format);
        assert!(e.to_string().contains("10 dots wide"), "{e}");
        assert!(p.into_inner().is_empty());
    }

    #[test]
    fn status_bytes() {
        assert_eq!(PaperStatus::from_byte(0x12), PaperStatus::Present);
        assert_eq!(PaperStatus::from_byte(0x1E), PaperStatus::NearEnd);
        assert_eq!(PaperStatus::from_byte(0x72), PaperStatus::Out);
        assert_eq!(PaperStatus::from_byte(0x7E), PaperStatus::Out);
        assert_eq!(PaperStatus::from_byte(0x00), PaperStatus::Unknown);
        assert_eq!(PaperStatus::from_byte(0x92), PaperStatus::Unknown);
    }

    /// A writer that forwards to a shared MockPort, so the status reader can
    /// see the answers the mock queues.
    #[derive(Clone)]
    struct Shared(std::sync::Arc<std::sync::Mutex<MockPort>>);

    impl Write for Shared {
        fn write(&mut self, b: &[u8]) -> io::Result<usize> {
            Transport::write_all(&mut *self.0.lock().unwrap(), b)?;
            Ok(b.len())
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    impl StatusReader for Shared {
        fn discard(&mut self) -> io::Result<()> {
            self.0.lock().unwrap().discard_input()
        }
        fn read(&mut self, buf: &mut [u8], t: Duration) -> io::Result<usize> {
            self.0.lock().unwrap().read_timeout(buf, t)
        }
    }

    fn with_status(reply: Reply) -> (EscPosPrinter<Shared>, Shared) {
        let port = Shared(std::sync::Arc::new(std::sync::Mutex::new(
            MockPort::answering(Reply::Silent),
        )));
        port.0.lock().unwrap().script.push_back(reply);
        let p = EscPosPrinter::new(port.clone(), 384)
            .with_status(Box::new(port.clone()), Duration::from_millis(5));
        (p, port)
    }

    #[test]
    fn paper_out_stops_the_print() {
        let (mut p, port) = with_status(Reply::Bytes(vec![0x72]));
        let e = p.print(&raster()).unwrap_err();
        assert!(e.is_paper_out());
        assert_eq!(e.kind(), ErrorKind::Other);
        assert_eq!(port.0.lock().unwrap().written, STATUS_PAPER);
    }

    #[test]
    fn no_status_answer_prints_anyway() {
        let (mut p, port) = with_status(Reply::Silent);
        assert_eq!(p.paper_status().unwrap(), PaperStatus::Unknown);
        p.print(&raster()).unwrap();
        let written = port.0.lock().unwrap().written.clone();
        assert_eq!(written[..6], [0x10, 0x04, 0x04, 0x10, 0x04, 0x04]);
        assert_eq!(written[6..8], INIT);
    }

    #[test]
    fn paper_present_prints() {
        let (mut p, port) = with_status(Reply::Bytes(vec![0x12]));
        p.print(&raster()).unwrap();
        assert_eq!(port.0.lock().unwrap().written.len(), 3 + p.last_bytes());
    }

    /// A pty pair: the master stands for the printer, the slave's path is
    /// what the driver opens.
    fn pty() -> (serialport::TTYPort, String) {
        let (master, slave) = serialport::TTYPort::pair().unwrap();
        let name = serialport::SerialPort::name(&slave).unwrap();
        // Keep the slave open so the pty stays up while the driver reopens it.
        std::mem::forget(slave);
        (master, name)
    }

    fn read_for(port: &mut serialport::TTYPort, want: usize, t: Duration) -> Vec<u8> {
        let deadline = std::time::Instant::now() + t;
        let mut got = Vec::new();
        let mut buf = [0u8; 4096];
        while got.len() < want && std::time::Instant::now() < deadline {
            match port.read_timeout(&mut buf, Duration::from_millis(20)) {
                Ok(n) => got.extend_from_slice(&buf[..n]),
                Err(_) => break,
            }
        }
        got
    }

    #[test]
    fn serial_printer_over_a_pty_with_xon_xoff() {
        let (mut master, path) = pty();
        let mut p = EscPosPrinter::open_serial(&path, 9600, Flow::XonXoff, 384, false).unwrap();
        let mut r = PrintRaster::new(384, 48);
        for x in 0..384 {
            // Rows full of 0x11 / 0x13 bytes: XON/XOFF only act on input.
            r.set(x, 0, x % 8 == 3 || x % 8 == 7);
            r.set(x, 1, x % 8 == 3 || x % 8 == 6 || x % 8 == 7);
        }
        let mut want = Vec::new();
        encode_print(&r, DEFAULT_BAND_ROWS, DEFAULT_FEED_LINES, true, &mut want);
        assert!(want.contains(&0x11) && want.contains(&0x13));
        // The printer says XOFF before the print: nothing may arrive.
        Transport::write_all(&mut master, &[0x13]).unwrap();
        std::thread::sleep(Duration::from_millis(50));
        let t = std::thread::spawn(move || {
            p.print(&r).unwrap();
            p.last_bytes()
        });
        let early = read_for(&mut master, 1, Duration::from_millis(300));
        assert!(early.is_empty(), "{} bytes passed an XOFF", early.len());
        Transport::write_all(&mut master, &[0x11]).unwrap();
        let got = read_for(&mut master, want.len(), Duration::from_secs(5));
        assert_eq!(t.join().unwrap(), want.len());
        assert_eq!(got, want);
    }

    #[test]
    fn serial_printer_reads_paper_status_from_its_port() {
        let (mut master, path) = pty();
        let mut p = EscPosPrinter::open_serial(&path, 9600, Flow::None, 384, true).unwrap();
        let printer = std::thread::spawn(move || {
            // Answer the status request with "paper out".
            let q = read_for(&mut master, 3, Duration::from_secs(5));
            assert_eq!(q, STATUS_PAPER);
            Transport::write_all(&mut master, &[0x72]).unwrap();
            master
        });
        let e = p.print(&raster()).unwrap_err();
        assert!(e.is_paper_out(), "{e}");
        drop(printer.join().unwrap());
    }

    #[test]
    fn lp_device_file_gets_the_same_stream() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("lp0");
        std::fs::write(&path, b"").unwrap();
        let mut p = EscPosPrinter::open_lp(path.to_str().unwrap(), 384).unwrap();
        p.print(&raster()).unwrap();
        let mut want = Vec::new();
        encode_print(
            &raster(),
            DEFAULT_BAND_ROWS,
            DEFAULT_FEED_LINES,
            true,
            &mut want,
        );
        assert_eq!(std::fs::read(&path).unwrap(), want);
        let e = EscPosPrinter::open_lp("/dev/usb/kinogram-no-lp", 384).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Disconnected);
    }

    #[test]
    fn closed_port_is_disconnected() {
        let port = MockPort::answering(Reply::Closed);
        struct W(MockPort);
        impl Write for W {
            fn write(&mut self, b: &[u8]) -> io::Result<usize> {
                Transport::write_all(&mut self.0, b).map(|()| b.len())
            }
            fn flush(&mut self) -> io::Result<()> {
                Ok(())
            }
        }
        let mut p = EscPosPrinter::new(W(port), 384);
        let e = p.print(&raster()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Disconnected);
        assert!(e.inner().is_some());
    }
}
