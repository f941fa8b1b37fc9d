//! [`LibcameraSource`]: capture through libcamera (cargo feature
//! `libcamera`, off by default), for CSI cameras such as the Raspberry Pi
//! Camera Module 3 on a Pi 5, whose frames come out of the ISP rather than
//! a plain V4L2 node.
//!
//! # Build requirements
//!
//! The `libcamera` crate 0.7 links libcamera ≥ 0.4 (Raspberry Pi OS
//! bookworm ships Raspberry Pi's 0.4/0.5 builds; Debian 12's own package is
//! 0.0.3, too old), and its `libcamera-sys` runs bindgen, so the board also
//! needs `libclang-dev` and `libcamera-dev`. Neither is installable at the
//! right version on the Debian 12 machines that build this workspace, so
//! this file is written against the crate's 0.7.0 source and not compiled
//! in CI; building it on a Pi 5 is on the board checklist
//! (`deploy/README.md`).
//!
//! # Shape
//!
//! libcamera's camera borrows its manager, and completed requests arrive on
//! libcamera's own thread, so one capture thread owns manager, camera,
//! buffers and requests. It copies each completed frame into one of a few
//! recycled byte buffers and sends it over a bounded channel; when the
//! reader is behind, the frame is dropped there (capture never backs up
//! into libcamera). [`FrameSource::read_frame`] takes the next frame with a
//! deadline and converts it with the same [`Converter`] as V4L2 (NV12,
//! asked for first, or YUYV).
//!
//! Errors: the camera's `disconnected` signal, a failed start, or the
//! thread ending make the source lost (`ErrorKind::Disconnected`, at once
//! on every later read); no frame within the deadline is
//! `ErrorKind::Timeout`; a frame whose metadata status is not success is
//! dropped. Timestamps are libcamera's `FrameMetadata::timestamp` (the
//! kernel's buffer time, nanoseconds of `CLOCK_MONOTONIC` on the Pi's
//! V4L2-backed pipelines), in microseconds.

use core::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use libcamera::camera::CameraConfigurationStatus;
use libcamera::camera_manager::CameraManager;
use libcamera::control::ControlList;
use libcamera::controls::FrameDurationLimits;
use libcamera::framebuffer::AsFrameBuffer;
use libcamera::framebuffer::FrameMetadataStatus;
use libcamera::framebuffer_allocator::{FrameBuffer, FrameBufferAllocator};
use libcamera::framebuffer_map::MemoryMappedFrameBuffer;
use libcamera::geometry::Size as LcSize;
use libcamera::pixel_format::PixelFormat as LcPixelFormat;
use libcamera::request::ReuseFlag;
use libcamera::stream::StreamRole;

use crate::error::{Error, ErrorKind, ErrorType};
use crate::frame::{Fps, FrameBuf, FrameFormat, FrameInfo, FrameSource};
use crate::linux::v4l2_convert::{Converter, Fourcc, Layout};
use crate::linux::v4l2_stream::StreamRequest;

/// Frames in flight between the capture thread and the reader.
const QUEUE: usize = 2;

fn lc_format(f: Fourcc) -> LcPixelFormat {
    LcPixelFormat::new(u32::from_le_bytes(f.code()), 0)
}

struct Frame {
    data: Vec<u8>,
    timestamp_us: u64,
}

enum Msg {
    Ready(Layout, Fps),
    Frame(Frame),
    Failed(String),
}

/// A libcamera camera as a [`FrameSource`].
pub struct LibcameraSource {
    rx: Receiver<Msg>,
    recycle: SyncSender<Vec<u8>>,
    format: FrameFormat,
    converter: Converter,
    timeout: Duration,
    next_index: u64,
    lost: bool,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl fmt::Debug for LibcameraSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LibcameraSource")
            .field("format", &self.format)
            .field("lost", &self.lost)
            .finish_non_exhaustive()
    }
}

impl LibcameraSource {
    /// Opens camera `index` (0 is the first libcamera lists), negotiates
    /// `req` and starts streaming; `timeout` bounds each read.
    pub fn open(
        index: usize,
        req: StreamRequest,
        timeout: Duration,
    ) -> Result<Self, LibcameraError> {
        let (tx, rx) = mpsc::sync_channel(QUEUE + 1);
        let (recycle, pool) = mpsc::sync_channel(QUEUE + 2);
        let stop = Arc::new(AtomicBool::new(false));
        let stop2 = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("libcamera".into())
            .spawn(move || {
                if let Err(m) = capture(index, req, &tx, &pool, &stop2) {
                    let _ = tx.send(Msg::Failed(m));
                }
            })
            .map_err(|e| LibcameraError::new(ErrorKind::Other, e.to_string()))?;
        let (layout, fps) = match rx.recv_timeout(Duration::from_secs(10)) {
            Ok(Msg::Ready(l, f)) => (l, f),
            Ok(Msg::Failed(m)) => return Err(LibcameraError::new(ErrorKind::Other, m)),
            Ok(Msg::Frame(_)) | Err(_) => {
                return Err(LibcameraError::new(
                    ErrorKind::Timeout,
                    "camera did not start".into(),
                ))
            }
        };
        let converter = Converter::new(layout, req.rgb)
            .map_err(|e| LibcameraError::new(ErrorKind::Format, e.to_string()))?;
        for _ in 0..QUEUE + 1 {
            let _ = recycle.try_send(Vec::new());
        }
        Ok(Self {
            rx,
            recycle,
            format: FrameFormat {
                width: layout.width,
                height: layout.height,
                pixel: converter.pixel_format(),
                fps,
            },
            converter,
            timeout,
            next_index: 0,
            lost: false,
            stop,
            thread: Some(thread),
        })
    }
}

impl Drop for LibcameraSource {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The capture thread: everything libcamera lives here.
fn capture(
    index: usize,
    req: StreamRequest,
    tx: &SyncSender<Msg>,
    pool: &Receiver<Vec<u8>>,
    stop: &AtomicBool,
) -> Result<(), String> {
    let mgr = CameraManager::new().map_err(|e| format!("camera manager: {e}"))?;
    let cameras = mgr.cameras();
    let cam = cameras
        .get(index)
        .ok_or_else(|| format!("no camera {index} (libcamera lists {})", cameras.len()))?;
    let mut cam = cam.acquire().map_err(|e| format!("acquire: {e}"))?;
    let mut cfgs = cam
        .generate_configuration(&[StreamRole::VideoRecording])
        .ok_or("no configuration for video recording")?;
    let mut chosen = None;
    for f in [Fourcc::Nv12, Fourcc::Yuyv] {
        if let Some(mut s) = cfgs.get_mut(0) {
            s.set_pixel_format(lc_format(f));
            s.set_size(LcSize {
                width: req.width,
                height: req.height,
            });
            s.set_buffer_count(4);
        }
        if cfgs.validate() == CameraConfigurationStatus::Invalid {
            continue;
        }
        let s = cfgs.get(0).ok_or("no stream")?;
        if s.get_pixel_format() == lc_format(f) {
            let size = s.get_size();
            chosen = Some(Layout {
                fourcc: f,
                width: size.width,
                height: size.height,
                stride: s.get_stride(),
            });
            break;
        }
    }
    let layout = chosen.ok_or("the camera gives neither NV12 nor YUYV")?;
    cam.configure(&mut cfgs)
        .map_err(|e| format!("configure: {e}"))?;
    let stream = cfgs
        .get(0)
        .and_then(|s| s.stream())
        .ok_or("no stream after configure")?;
    let mut alloc = FrameBufferAllocator::new(&cam);
    let buffers = alloc.alloc(&stream).map_err(|e| format!("buffers: {e}"))?;
    let mut requests = Vec::new();
    for (i, b) in buffers.into_iter().enumerate() {
        let b = MemoryMappedFrameBuffer::new(b).map_err(|e| format!("mmap: {e:?}"))?;
        let mut r = cam
            .create_request(Some(i as u64))
            .ok_or("cannot create a request")?;
        r.add_buffer(&stream, b)
            .map_err(|e| format!("add buffer: {e}"))?;
        requests.push(r);
    }
    let gone = Arc::new(AtomicBool::new(false));
    let gone2 = Arc::clone(&gone);
    cam.on_disconnected(move || gone2.store(true, Ordering::Relaxed));
    let done = cam.subscribe_request_completed();
    let frame_us = i64::from(req.fps.den) * 1_000_000 / i64::from(req.fps.num.max(1));
    let mut controls = ControlList::new();
    controls
        .set(FrameDurationLimits([frame_us, frame_us]))
        .map_err(|e| format!("frame rate: {e:?}"))?;
    cam.start(Some(&*controls))
        .map_err(|e| format!("start: {e}"))?;
    for r in requests {
        cam.queue_request(r)
            .map_err(|(_, e)| format!("queue: {e}"))?;
    }
    let fps = Fps::new(req.fps.num, req.fps.den).ok_or("bad rate")?;
    tx.send(Msg::Ready(layout, fps))
        .map_err(|_| "reader gone")?;
    while !stop.load(Ordering::Relaxed) {
        if gone.load(Ordering::Relaxed) {
            return Err("camera disconnected".into());
        }
        let mut r = match done.recv_timeout(Duration::from_millis(100)) {
            Ok(r) => r,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => return Err("camera disconnected".into()),
        };
        if let Some(fb) = r.buffer::<MemoryMappedFrameBuffer<FrameBuffer>>(&stream) {
            if let Some(meta) = fb.metadata() {
                if meta.status() == FrameMetadataStatus::Success {
                    if let Ok(mut data) = pool.try_recv() {
                        data.clear();
                        let used = meta.planes();
                        for (i, plane) in fb.data().iter().enumerate() {
                            let n = used.get(i).map_or(plane.len(), |p| p.bytes_used as usize);
                            data.extend_from_slice(&plane[..n.min(plane.len())]);
                        }
                        let frame = Frame {
                            data,
                            timestamp_us: meta.timestamp() / 1000,
                        };
                        match tx.try_send(Msg::Frame(frame)) {
                            Ok(()) | Err(TrySendError::Full(_)) => {}
                            Err(TrySendError::Disconnected(_)) => return Ok(()),
                        }
                    }
                }
            }
        }
        r.reuse(ReuseFlag::REUSE_BUFFERS);
        cam.queue_request(r)
            .map_err(|(_, e)| format!("requeue: {e}"))?;
    }
    cam.stop().map_err(|e| format!("stop: {e}"))?;
    Ok(())
}

impl ErrorType for LibcameraSource {
    type Error = LibcameraError;
}

impl FrameSource for LibcameraSource {
    fn format(&self) -> FrameFormat {
        self.format
    }

    fn read_frame(&mut self, buf: &mut FrameBuf) -> Result<Option<FrameInfo>, LibcameraError> {
        if self.lost {
            return Err(LibcameraError::new(
                ErrorKind::Disconnected,
                "camera lost".into(),
            ));
        }
        loop {
            match self.rx.recv_timeout(self.timeout) {
                Ok(Msg::Frame(f)) => {
                    let converted = self.converter.convert(&f.data, buf);
                    let ts = f.timestamp_us;
                    let _ = self.recycle.try_send(f.data);
                    if converted.is_err() {
                        continue;
                    }
                    let index = self.next_index;
                    self.next_index += 1;
                    return Ok(Some(FrameInfo {
                        index,
                        timestamp_us: ts,
                    }));
                }
                Ok(Msg::Ready(..)) => continue,
                Ok(Msg::Failed(m)) => {
                    self.lost = true;
                    return Err(LibcameraError::new(ErrorKind::Disconnected, m));
                }
                Err(RecvTimeoutError::Timeout) => {
                    return Err(LibcameraError::new(
                        ErrorKind::Timeout,
                        format!("no frame for {} ms", self.timeout.as_millis()),
                    ))
                }
                Err(RecvTimeoutError::Disconnected) => {
                    self.lost = true;
                    return Err(LibcameraError::new(
                        ErrorKind::Disconnected,
                        "capture thread ended".into(),
                    ));
                }
            }
        }
    }
}

/// The libcamera driver's error.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LibcameraError {
    kind: ErrorKind,
    message: String,
}

impl LibcameraError {
    fn new(kind: ErrorKind, message: String) -> Self {
        Self { kind, message }
    }
}

impl fmt::Display for LibcameraError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "camera (libcamera): {}", self.message)
    }
}

impl std::error::Error for LibcameraError {}

impl Error for LibcameraError {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}
