//! [`V4l2Source`]: V4L2 capture as a [`FrameSource`] — mode choice,
//! streaming state machine, error handling — over the [`CaptureIo`] trait,
//! the ioctl layer. The real layer is [`crate::linux::v4l2::V4l2Device`]
//! (feature `v4l2`, `linuxvideo`); the tests here run the same state
//! machine against a scripted fake, because no video device exists on the
//! machines that build this (no `/dev/video*`, no loopback module).
//!
//! # Negotiation
//!
//! [`choose_mode`] picks one of the modes the device lists
//! (`VIDIOC_ENUM_FMT` × `ENUM_FRAMESIZES` × `ENUM_FRAMEINTERVALS`): first
//! the requested size exactly, else the smallest size covering it, else the
//! largest; at that size, a mode whose fastest rate reaches the requested rate (a
//! UVC webcam on USB 2 gives 720p YUYV at 10 fps but 720p MJPEG at 30);
//! then the format, in the order YUYV, NV12, MJPEG, GREY when colour is
//! wanted (uncompressed first: no decode cost) and GREY, YUYV, NV12, MJPEG
//! when it is not. The driver may still adjust what it is given; the
//! [`Negotiated`] answer is what [`FrameSource::format`] reports.
//!
//! # Streaming
//!
//! `Configured → Streaming → Lost`. The first [`FrameSource::read_frame`]
//! starts the stream (REQBUFS, mmap, QBUF, STREAMON). Each read waits for a
//! filled buffer with a deadline ([`StreamConfig::frame_timeout`], or
//! [`StreamConfig::start_timeout`] until the first frame; poll(2) in the
//! real layer), so a read never blocks for ever:
//! - a hang-up, `ENODEV`, `EIO` or `ENXIO` (what the kernel gives once a
//!   UVC camera is unplugged), or a deadline passed while the device node
//!   has gone, is `ErrorKind::Disconnected`; the source is then `Lost` and
//!   every later read fails the same way at once;
//! - a deadline passed with the node still there is `ErrorKind::Timeout`
//!   (the camera stalls); the stream stays up and the next read waits again;
//! - a buffer flagged `V4L2_BUF_FLAG_ERROR`, or one that does not convert
//!   (short, corrupt JPEG), is dropped and the next one read; more than
//!   [`StreamConfig::max_bad_frames`] in a row is `ErrorKind::Format`.
//!
//! Frame indices count delivered frames from 0. Timestamps are the ioctl
//! layer's, in microseconds of `CLOCK_MONOTONIC` — the clock of the GPIO
//! button's kernel edge timestamps, so frames and presses compare directly.

use core::fmt;
use std::io;
use std::time::Duration;

use crate::error::{Error, ErrorKind, ErrorType};
use crate::frame::{Fps, FrameBuf, FrameFormat, FrameInfo, FrameSource, PixelFormat};
use crate::linux::v4l2_convert::{ConvertError, Converter, Fourcc, Layout};

/// One capture mode a device offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mode {
    /// Pixel format.
    pub fourcc: Fourcc,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The fastest rate offered at this size.
    pub max_fps: Fps,
}

/// What the board asks the camera for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StreamRequest {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Frame rate.
    pub fps: Fps,
    /// Whether frames should carry RGB.
    pub rgb: bool,
}

/// What the driver agreed to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Negotiated {
    /// Buffer layout.
    pub layout: Layout,
    /// Frame rate.
    pub fps: Fps,
}

/// What waiting for a buffer gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Readiness {
    /// A filled buffer can be dequeued.
    Ready,
    /// The deadline passed.
    TimedOut,
    /// The device hung up (poll reported `POLLERR` or `POLLHUP`).
    HungUp,
}

/// A dequeued buffer's metadata.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dequeued {
    /// The driver flagged the buffer as corrupt.
    pub error: bool,
    /// Capture time, microseconds of `CLOCK_MONOTONIC`.
    pub timestamp_us: u64,
}

/// The ioctl layer under [`V4l2Source`].
pub trait CaptureIo {
    /// Every mode the device offers for capture, for a request of
    /// `width`×`height` (devices with stepwise sizes list that size).
    fn modes(&mut self, width: u32, height: u32) -> io::Result<Vec<Mode>>;

    /// Sets the format and frame rate (`VIDIOC_S_FMT`, `VIDIOC_S_PARM`).
    fn configure(&mut self, mode: Mode, fps: Fps) -> io::Result<Negotiated>;

    /// Allocates and queues the buffers and starts streaming.
    fn start(&mut self) -> io::Result<()>;

    /// Waits at most `timeout` for a filled buffer.
    fn wait(&mut self, timeout: Duration) -> io::Result<Readiness>;

    /// Dequeues one buffer, hands its used bytes to `sink`, and queues it
    /// again.
    fn dequeue(&mut self, sink: &mut dyn FnMut(&[u8])) -> io::Result<Dequeued>;

    /// Whether the device node still exists.
    fn present(&self) -> bool;
}

/// The order formats are tried in.
fn format_rank(f: Fourcc, rgb: bool) -> u8 {
    match (rgb, f) {
        (true, Fourcc::Yuyv) | (false, Fourcc::Grey) => 0,
        (true, Fourcc::Nv12) | (false, Fourcc::Yuyv) => 1,
        (true, Fourcc::Mjpeg) | (false, Fourcc::Nv12) => 2,
        (true, Fourcc::Grey) | (false, Fourcc::Mjpeg) => 3,
    }
}

/// The mode to ask for (see the module doc), or `None` if `modes` is empty.
pub fn choose_mode(modes: &[Mode], req: &StreamRequest) -> Option<Mode> {
    let area = |m: &Mode| u64::from(m.width) * u64::from(m.height);
    let want = u64::from(req.width) * u64::from(req.height);
    modes.iter().copied().min_by_key(|m| {
        let (size_class, size_key) = if (m.width, m.height) == (req.width, req.height) {
            (0, 0)
        } else if m.width >= req.width && m.height >= req.height {
            (1, area(m) - want)
        } else {
            (2, u64::MAX - area(m))
        };
        let slow = u64::from(m.max_fps.num) * u64::from(req.fps.den)
            < u64::from(req.fps.num) * u64::from(m.max_fps.den);
        (size_class, size_key, slow, format_rank(m.fourcc, req.rgb))
    })
}

/// Timeouts and tolerances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StreamConfig {
    /// How long one read waits for a frame.
    pub frame_timeout: Duration,
    /// How long the first read after starting the stream waits (cameras
    /// settle exposure before their first frame).
    pub start_timeout: Duration,
    /// How many bad buffers in a row are dropped before a read fails.
    pub max_bad_frames: u32,
}

impl Default for StreamConfig {
    fn default() -> Self {
        Self {
            frame_timeout: Duration::from_secs(2),
            start_timeout: Duration::from_secs(5),
            max_bad_frames: 8,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Configured,
    Streaming,
    Lost,
}

/// A V4L2 camera as a [`FrameSource`].
pub struct V4l2Source<D> {
    io: D,
    state: State,
    format: FrameFormat,
    converter: Converter,
    config: StreamConfig,
    next_index: u64,
    dropped: u64,
}

impl<D> fmt::Debug for V4l2Source<D> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("V4l2Source")
            .field("state", &self.state)
            .field("format", &self.format)
            .field("layout", &self.converter.layout())
            .field("next_index", &self.next_index)
            .field("dropped", &self.dropped)
            .finish_non_exhaustive()
    }
}

impl<D: CaptureIo> V4l2Source<D> {
    /// Negotiates `req` with the device behind `io`.
    pub fn new(mut io: D, req: StreamRequest, config: StreamConfig) -> Result<Self, V4l2Error> {
        let modes = io
            .modes(req.width, req.height)
            .map_err(|e| V4l2Error::io(Stage::Negotiate, e))?;
        let mode = choose_mode(&modes, &req).ok_or(V4l2Error {
            kind: ErrorKind::Format,
            stage: Stage::Negotiate,
            cause: Cause::NoMode,
            source: None,
        })?;
        let got = io
            .configure(mode, req.fps)
            .map_err(|e| V4l2Error::io(Stage::Negotiate, e))?;
        let converter = Converter::new(got.layout, req.rgb).map_err(|e| V4l2Error {
            kind: ErrorKind::Format,
            stage: Stage::Negotiate,
            cause: Cause::Convert(e),
            source: None,
        })?;
        let format = FrameFormat {
            width: got.layout.width,
            height: got.layout.height,
            pixel: converter.pixel_format(),
            fps: got.fps,
        };
        Ok(Self {
            io,
            state: State::Configured,
            format,
            converter,
            config,
            next_index: 0,
            dropped: 0,
        })
    }

    /// The buffer layout in use.
    pub fn layout(&self) -> Layout {
        self.converter.layout()
    }

    /// Buffers dropped so far (flagged by the driver or unreadable).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Whether the camera has been lost (every read now fails).
    pub fn is_lost(&self) -> bool {
        self.state == State::Lost
    }

    /// The ioctl layer back.
    pub fn into_inner(self) -> D {
        self.io
    }

    fn lost(&mut self, stage: Stage, source: Option<io::Error>) -> V4l2Error {
        self.state = State::Lost;
        V4l2Error {
            kind: ErrorKind::Disconnected,
            stage,
            cause: Cause::Gone,
            source,
        }
    }

    fn fail(&mut self, stage: Stage, e: io::Error) -> V4l2Error {
        if is_gone(&e) {
            self.lost(stage, Some(e))
        } else {
            V4l2Error::io(stage, e)
        }
    }
}

/// Whether an OS error means the device went away.
fn is_gone(e: &io::Error) -> bool {
    const ENXIO: i32 = 6;
    const EIO: i32 = 5;
    const ENODEV: i32 = 19;
    matches!(e.raw_os_error(), Some(EIO | ENXIO | ENODEV))
        || matches!(
            e.kind(),
            io::ErrorKind::NotFound | io::ErrorKind::BrokenPipe | io::ErrorKind::UnexpectedEof
        )
}

impl<D> ErrorType for V4l2Source<D> {
    type Error = V4l2Error;
}

impl<D: CaptureIo> FrameSource for V4l2Source<D> {
    fn format(&self) -> FrameFormat {
        self.format
    }

    fn read_frame(&mut self, buf: &mut FrameBuf) -> Result<Option<FrameInfo>, V4l2Error> {
        match self.state {
            State::Lost => return Err(self.lost(Stage::Read, None)),
            State::Configured => {
                self.io.start().map_err(|e| self.fail(Stage::Start, e))?;
                self.state = State::Streaming;
            }
            State::Streaming => {}
        }
        if buf.width() != self.format.width
            || buf.height() != self.format.height
            || buf.has_rgb() != (self.format.pixel == PixelFormat::LumaRgb8)
        {
            return Err(V4l2Error {
                kind: ErrorKind::Format,
                stage: Stage::Read,
                cause: Cause::Convert(ConvertError::Destination),
                source: None,
            });
        }
        let mut bad = 0u32;
        let timeout = if self.next_index == 0 {
            self.config.start_timeout.max(self.config.frame_timeout)
        } else {
            self.config.frame_timeout
        };
        loop {
            match self.io.wait(timeout) {
                Ok(Readiness::Ready) => {}
                Ok(Readiness::TimedOut) => {
                    if !self.io.present() {
                        return Err(self.lost(Stage::Read, None));
                    }
                    return Err(V4l2Error {
                        kind: ErrorKind::Timeout,
                        stage: Stage::Read,
                        cause: Cause::NoFrame(timeout),
                        source: None,
                    });
                }
                Ok(Readiness::HungUp) => return Err(self.lost(Stage::Read, None)),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(self.fail(Stage::Read, e)),
            }
            // `None` until the ioctl layer hands over the buffer's bytes.
            let mut converted = None;
            let conv = &mut self.converter;
            let got = self
                .io
                .dequeue(&mut |bytes| converted = Some(conv.convert(bytes, buf)));
            let meta = match got {
                Ok(m) => m,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(self.fail(Stage::Read, e)),
            };
            let failure = match (meta.error, converted) {
                (false, Some(Ok(()))) => None,
                (false, Some(Err(e))) => Some(Cause::Convert(e)),
                (true, _) | (false, None) => Some(Cause::Flagged),
            };
            match failure {
                None => {
                    let index = self.next_index;
                    self.next_index += 1;
                    return Ok(Some(FrameInfo {
                        index,
                        timestamp_us: meta.timestamp_us,
                    }));
                }
                Some(cause) => {
                    self.dropped += 1;
                    bad += 1;
                    if bad > self.config.max_bad_frames {
                        return Err(V4l2Error {
                            kind: ErrorKind::Format,
                            stage: Stage::Read,
                            cause,
                            source: None,
                        });
                    }
                }
            }
        }
    }
}

/// Where in the capture's life an error happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Opening the device.
    Open,
    /// Choosing and setting the format.
    Negotiate,
    /// Starting the stream.
    Start,
    /// Reading a frame.
    Read,
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum Cause {
    Io,
    NoMode,
    Gone,
    NoFrame(Duration),
    Flagged,
    Convert(ConvertError),
}

/// The V4L2 driver's error.
#[derive(Debug)]
pub struct V4l2Error {
    kind: ErrorKind,
    stage: Stage,
    cause: Cause,
    source: Option<io::Error>,
}

impl V4l2Error {
    /// An OS error at `stage` (the kind follows the error number).
    pub fn io(stage: Stage, err: io::Error) -> Self {
        let kind = if is_gone(&err) {
            ErrorKind::Disconnected
        } else if err.kind() == io::ErrorKind::TimedOut {
            ErrorKind::Timeout
        } else if err.raw_os_error() == Some(16) {
            // EBUSY: another process streams from the camera.
            ErrorKind::Busy
        } else {
            ErrorKind::Other
        };
        Self {
            kind,
            stage,
            cause: Cause::Io,
            source: Some(err),
        }
    }

    /// The OS error underneath, if any.
    pub fn inner(&self) -> Option<&io::Error> {
        self.source.as_ref()
    }

    /// Where it happened.
    pub fn stage(&self) -> Stage {
        self.stage
    }
}

impl fmt::Display for V4l2Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let stage = match self.stage {
            Stage::Open => "opening",
            Stage::Negotiate => "setting the format",
            Stage::Start => "starting the stream",
            Stage::Read => "reading a frame",
        };
        write!(f, "camera, {stage}: ")?;
        match (&self.cause, &self.source) {
            (Cause::Io, Some(e)) => write!(f, "{e}"),
            (Cause::Io, None) => write!(f, "{}", self.kind),
            (Cause::NoMode, _) => f.write_str("the device offers none of YUYV, NV12, GREY, MJPEG"),
            (Cause::Gone, Some(e)) => write!(f, "camera disconnected ({e})"),
            (Cause::Gone, None) => f.write_str("camera disconnected"),
            (Cause::NoFrame(t), _) => write!(f, "no frame for {} ms", t.as_millis()),
            (Cause::Flagged, _) => f.write_str("the driver flagged every recent buffer as corrupt"),
            (Cause::Convert(e), _) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for V4l2Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source
            .as_ref()
            .map(|e| e as &(dyn std::error::Error + 'static))
    }
}

impl Error for V4l2Error {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::VecDeque;

    /// What the fake camera does on the next wait.
    #[derive(Debug, Clone)]
    enum Ev {
        /// A buffer with these bytes and this timestamp.
        Frame(Vec<u8>, u64),
        /// A buffer the driver flags as corrupt.
        Flagged,
        /// Nothing within the deadline.
        Stall,
        /// The camera is unplugged: poll hangs up, the node disappears.
        Unplug,
        /// DQBUF fails with this errno.
        DqErr(i32),
    }

    #[derive(Debug)]
    struct Fake {
        modes: Vec<Mode>,
        /// The driver rounds the stride up to this multiple.
        stride_align: u32,
        script: VecDeque<Ev>,
        pending: Option<Ev>,
        present: bool,
        started: u32,
        configured: Option<(Mode, Fps)>,
        waits: u32,
    }

    fn fps(n: u32) -> Fps {
        Fps::new(n, 1).unwrap()
    }

    impl Fake {
        fn new(modes: Vec<Mode>, script: Vec<Ev>) -> Self {
            Self {
                modes,
                stride_align: 1,
                script: script.into(),
                pending: None,
                present: true,
                started: 0,
                configured: None,
                waits: 0,
            }
        }
    }

    impl CaptureIo for Fake {
        fn modes(&mut self, _w: u32, _h: u32) -> io::Result<Vec<Mode>> {
            Ok(self.modes.clone())
        }

        fn configure(&mut self, mode: Mode, want: Fps) -> io::Result<Negotiated> {
            self.configured = Some((mode, want));
            let mut layout = Layout::packed(mode.fourcc, mode.width, mode.height);
            layout.stride = layout.stride.div_ceil(self.stride_align) * self.stride_align;
            // The driver gives the requested rate if it can, else its fastest.
            let fps = if u64::from(want.num) * u64::from(mode.max_fps.den)
                <= u64::from(mode.max_fps.num) * u64::from(want.den)
            {
                want
            } else {
                mode.max_fps
            };
            Ok(Negotiated { layout, fps })
        }

        fn start(&mut self) -> io::Result<()> {
            if !self.present {
                return Err(io::Error::from_raw_os_error(19));
            }
            self.started += 1;
            Ok(())
        }

        fn wait(&mut self, _t: Duration) -> io::Result<Readiness> {
            self.waits += 1;
            match self.script.pop_front() {
                None | Some(Ev::Stall) => Ok(Readiness::TimedOut),
                Some(Ev::Unplug) => {
                    self.present = false;
                    Ok(Readiness::HungUp)
                }
                Some(ev) => {
                    self.pending = Some(ev);
                    Ok(Readiness::Ready)
                }
            }
        }

        fn dequeue(&mut self, sink: &mut dyn FnMut(&[u8])) -> io::Result<Dequeued> {
            match self.pending.take() {
                Some(Ev::Frame(bytes, ts)) => {
                    sink(&bytes);
                    Ok(Dequeued {
                        error: false,
                        timestamp_us: ts,
                    })
                }
                Some(Ev::Flagged) => {
                    sink(&[]);
                    Ok(Dequeued {
                        error: true,
                        timestamp_us: 0,
                    })
                }
                Some(Ev::DqErr(errno)) => {
                    if errno == 19 {
                        self.present = false;
                    }
                    Err(io::Error::from_raw_os_error(errno))
                }
                _ => Err(io::Error::from_raw_os_error(22)),
            }
        }

        fn present(&self) -> bool {
            self.present
        }
    }

    fn mode(fourcc: Fourcc, w: u32, h: u32, max: u32) -> Mode {
        Mode {
            fourcc,
            width: w,
            height: h,
            max_fps: fps(max),
        }
    }

    fn req(w: u32, h: u32, f: u32, rgb: bool) -> StreamRequest {
        StreamRequest {
            width: w,
            height: h,
            fps: fps(f),
            rgb,
        }
    }

    /// A webcam's typical list: YUYV is slow at 720p, MJPEG is not.
    fn webcam() -> Vec<Mode> {
        vec![
            mode(Fourcc::Mjpeg, 1280, 720, 30),
            mode(Fourcc::Mjpeg, 640, 480, 30),
            mode(Fourcc::Yuyv, 1280, 720, 10),
            mode(Fourcc::Yuyv, 640, 480, 30),
            mode(Fourcc::Yuyv, 320, 240, 30),
        ]
    }

    #[test]
    fn mode_choice() {
        let m = webcam();
        let pick = |r| choose_mode(&m, &r).unwrap();
        assert_eq!(
            pick(req(640, 480, 30, true)),
            m[3],
            "YUYV when it is fast enough"
        );
        assert_eq!(
            pick(req(1280, 720, 30, true)),
            m[0],
            "MJPEG when YUYV is too slow"
        );
        assert_eq!(pick(req(1280, 720, 10, true)), m[2]);
        assert_eq!(
            pick(req(800, 600, 25, true)),
            m[0],
            "smallest covering size"
        );
        assert_eq!(pick(req(1920, 1080, 25, true)), m[0], "else the largest");
        let grey = [
            mode(Fourcc::Grey, 640, 480, 60),
            mode(Fourcc::Yuyv, 640, 480, 60),
        ];
        assert_eq!(
            choose_mode(&grey, &req(640, 480, 30, false)).unwrap(),
            grey[0]
        );
        assert_eq!(
            choose_mode(&grey, &req(640, 480, 30, true)).unwrap(),
            grey[1]
        );
        assert_eq!(choose_mode(&[], &req(640, 480, 30, true)), None);
    }

    fn yuyv_frame(w: usize, h: usize, stride: usize, y: u8) -> Vec<u8> {
        let mut v = vec![0u8; stride * h];
        for r in 0..h {
            for x in 0..w {
                v[r * stride + 2 * x] = y;
                v[r * stride + 2 * x + 1] = 128;
            }
        }
        v
    }

    #[test]
    fn streams_frames_with_driver_timestamps() {
        let mut fake = Fake::new(
            webcam(),
            vec![
                Ev::Frame(yuyv_frame(320, 240, 656, 100), 5_000_000),
                Ev::Frame(yuyv_frame(320, 240, 656, 120), 5_033_367),
            ],
        );
        // The driver pads each 640-byte row to 656 bytes.
        fake.stride_align = 656;
        let mut src =
            V4l2Source::new(fake, req(320, 240, 30, true), StreamConfig::default()).unwrap();
        assert_eq!(src.layout().stride, 656);
        let f = src.format();
        assert_eq!(
            (f.width, f.height, f.pixel),
            (320, 240, PixelFormat::LumaRgb8)
        );
        assert_eq!(f.fps, fps(30));
        let mut buf = FrameBuf::new(f);
        let a = src.read_frame(&mut buf).unwrap().unwrap();
        assert_eq!((a.index, a.timestamp_us), (0, 5_000_000));
        assert!(buf.luma.iter().all(|&y| y == 100));
        let b = src.read_frame(&mut buf).unwrap().unwrap();
        assert_eq!((b.index, b.timestamp_us), (1, 5_033_367));
        assert!(buf.luma.iter().all(|&y| y == 120));
        let fake = src.into_inner();
        assert_eq!(fake.started, 1, "the stream starts once");
        assert_eq!(fake.configured.unwrap().0.fourcc, Fourcc::Yuyv);
    }

    #[test]
    fn unplug_mid_recording_is_disconnected_then_stays_so() {
        let fake = Fake::new(
            webcam(),
            vec![Ev::Frame(yuyv_frame(640, 480, 1280, 7), 1), Ev::Unplug],
        );
        let mut src =
            V4l2Source::new(fake, req(640, 480, 30, false), StreamConfig::default()).unwrap();
        assert_eq!(src.format().pixel, PixelFormat::Gray8);
        let mut buf = FrameBuf::new(src.format());
        assert!(src.read_frame(&mut buf).unwrap().is_some());
        let e = src.read_frame(&mut buf).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Disconnected);
        assert!(e.to_string().contains("disconnected"), "{e}");
        assert!(src.is_lost());
        let waits = src.io.waits;
        let e = src.read_frame(&mut buf).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Disconnected);
        assert_eq!(src.io.waits, waits, "a lost camera is not waited for again");
    }

    #[test]
    fn dqbuf_enodev_and_vanished_node_are_disconnected() {
        let fake = Fake::new(webcam(), vec![Ev::DqErr(19)]);
        let mut src =
            V4l2Source::new(fake, req(640, 480, 30, false), StreamConfig::default()).unwrap();
        let mut buf = FrameBuf::new(src.format());
        let e = src.read_frame(&mut buf).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Disconnected);
        assert_eq!(e.inner().and_then(io::Error::raw_os_error), Some(19));

        // A silent camera whose node has gone.
        let mut fake = Fake::new(webcam(), vec![Ev::Stall]);
        fake.present = true;
        let mut src =
            V4l2Source::new(fake, req(640, 480, 30, false), StreamConfig::default()).unwrap();
        src.read_frame(&mut buf).unwrap_err();
        src.io.present = false;
        let e = src.read_frame(&mut buf).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Disconnected);
    }

    #[test]
    fn stall_is_a_timeout_and_the_stream_recovers() {
        let fake = Fake::new(
            webcam(),
            vec![Ev::Stall, Ev::Frame(yuyv_frame(640, 480, 1280, 9), 42)],
        );
        let mut src =
            V4l2Source::new(fake, req(640, 480, 30, false), StreamConfig::default()).unwrap();
        let mut buf = FrameBuf::new(src.format());
        let e = src.read_frame(&mut buf).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Timeout);
        assert!(e.to_string().contains("no frame for 5000 ms"), "{e}");
        let f = src.read_frame(&mut buf).unwrap().unwrap();
        assert_eq!((f.index, f.timestamp_us), (0, 42));
        assert_eq!(src.io.started, 1);
    }

    #[test]
    fn bad_buffers_are_dropped_then_bounded() {
        let good = yuyv_frame(640, 480, 1280, 3);
        let fake = Fake::new(
            webcam(),
            vec![
                Ev::Flagged,
                Ev::Frame(good[..100].to_vec(), 1),
                Ev::Frame(good.clone(), 2),
                Ev::Flagged,
                Ev::Flagged,
                Ev::Flagged,
                Ev::Frame(good.clone(), 3),
            ],
        );
        let config = StreamConfig {
            max_bad_frames: 2,
            ..StreamConfig::default()
        };
        let mut src = V4l2Source::new(fake, req(640, 480, 30, false), config).unwrap();
        let mut buf = FrameBuf::new(src.format());
        let f = src.read_frame(&mut buf).unwrap().unwrap();
        assert_eq!((f.index, f.timestamp_us), (0, 2));
        assert_eq!(src.dropped(), 2);
        let e = src.read_frame(&mut buf).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Format);
        let f = src.read_frame(&mut buf).unwrap().unwrap();
        assert_eq!((f.index, f.timestamp_us), (1, 3));
    }

    #[test]
    fn mjpeg_stream_and_wrong_buffer() {
        let img =
            image::RgbImage::from_fn(64, 48, |x, y| image::Rgb([x as u8 * 3, y as u8 * 4, 90]));
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 85)
            .encode_image(&img)
            .unwrap();
        let fake = Fake::new(
            vec![mode(Fourcc::Mjpeg, 64, 48, 30)],
            vec![Ev::Frame(jpeg, 10), Ev::Frame(b"garbage".to_vec(), 11)],
        );
        let mut src =
            V4l2Source::new(fake, req(64, 48, 30, true), StreamConfig::default()).unwrap();
        let mut wrong = FrameBuf::new(FrameFormat {
            pixel: PixelFormat::Gray8,
            ..src.format()
        });
        assert_eq!(
            src.read_frame(&mut wrong).unwrap_err().kind(),
            ErrorKind::Format
        );
        let mut buf = FrameBuf::new(src.format());
        let f = src.read_frame(&mut buf).unwrap().unwrap();
        assert_eq!(f.timestamp_us, 10);
        assert!(buf.rgb.iter().any(|&v| v > 100));
        // The garbage frame is dropped; then nothing more comes.
        assert_eq!(
            src.read_frame(&mut buf).unwrap_err().kind(),
            ErrorKind::Timeout
        );
        assert_eq!(src.dropped(), 1);
    }

    #[test]
    fn start_on_a_missing_device_and_no_mode() {
        let mut fake = Fake::new(webcam(), vec![]);
        fake.present = false;
        let mut src =
            V4l2Source::new(fake, req(640, 480, 30, false), StreamConfig::default()).unwrap();
        let mut buf = FrameBuf::new(src.format());
        let e = src.read_frame(&mut buf).unwrap_err();
        assert_eq!(
            (e.kind(), e.stage()),
            (ErrorKind::Disconnected, Stage::Start)
        );
        let e = V4l2Source::new(
            Fake::new(vec![], vec![]),
            req(1, 1, 1, true),
            StreamConfig::default(),
        )
        .unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Format);
        assert!(e.to_string().contains("offers none"), "{e}");
    }
}
