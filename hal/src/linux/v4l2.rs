//! [`V4l2Device`]: the ioctl layer of V4L2 capture (cargo feature `v4l2`),
//! on the pure-Rust `linuxvideo` crate (0.3.5; the `v4l` crate runs bindgen
//! and needs libclang). Everything above the ioctls — mode choice,
//! streaming state machine, error kinds, pixel conversion — is in
//! [`crate::linux::v4l2_stream`] and [`crate::linux::v4l2_convert`], tested
//! without a device. This file is exercised only on a board (see the board
//! checklist in `deploy/README.md`).
//!
//! What each [`CaptureIo`] call does here:
//! - `modes`: `VIDIOC_ENUM_FMT`, then `ENUM_FRAMESIZES` per format (a
//!   stepwise or continuous range contributes the requested size, clamped
//!   and snapped to the step) and `ENUM_FRAMEINTERVALS` per size (the
//!   shortest interval gives the mode's fastest rate);
//! - `configure`: `VIDIOC_S_FMT` and `VIDIOC_S_PARM`; the driver's answer
//!   (size, `bytesperline`, interval) is what is used. `linuxvideo` moves
//!   the device into capture mode by value, so a second `configure` reopens
//!   the node;
//! - `start`: `VIDIOC_REQBUFS` (2 mmap buffers, `linuxvideo`'s default),
//!   `QUERYBUF` + mmap, `QBUF`, `STREAMON`;
//! - `wait`: poll(2) on the device with the deadline (`POLLERR`/`POLLHUP`
//!   is a hang-up: the kernel reports that for an unplugged UVC camera);
//! - `dequeue`: `VIDIOC_DQBUF`, the used bytes to the sink, `QBUF`.
//!
//! Timestamps: `linuxvideo` 0.3.5 does not expose `v4l2_buffer.timestamp`
//! (nor `sequence`), and this crate allows no `unsafe` outside an ioctl
//! layer we would have to write and could not test here. So a frame's
//! time is `CLOCK_MONOTONIC` read right after `DQBUF` returns — the clock
//! the driver stamps with (`V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC`) and the
//! GPIO edges use — late by the transfer and wake-up latency, a near
//! constant for one camera. Dropped frames show as gaps in time, not in
//! indices. Exposing the driver's timestamp needs a `linuxvideo` release
//! that reports it.

use std::io;
use std::path::{Path, PathBuf};
use std::time::Duration;

use linuxvideo::format::{FrameIntervals, FrameSizes, PixFormat, PixelFormat};
use linuxvideo::stream::ReadStream;
use linuxvideo::{BufType, CapabilityFlags, Device, Fract, VideoCaptureDevice};
use rustix::event::{poll, PollFd, PollFlags, Timespec};

use crate::frame::Fps;
use crate::linux::v4l2_convert::{Fourcc, Layout};
use crate::linux::v4l2_stream::{
    CaptureIo, Dequeued, Mode, Negotiated, Readiness, Stage, StreamConfig, StreamRequest,
    V4l2Error, V4l2Source,
};

enum DevState {
    Open(Device),
    Configured(VideoCaptureDevice),
    Streaming(ReadStream),
    /// Between states, or after a failed transition.
    Empty,
}

/// A V4L2 capture device node (`/dev/videoN`).
pub struct V4l2Device {
    path: PathBuf,
    state: DevState,
}

impl core::fmt::Debug for V4l2Device {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let state = match self.state {
            DevState::Open(_) => "open",
            DevState::Configured(_) => "configured",
            DevState::Streaming(_) => "streaming",
            DevState::Empty => "closed",
        };
        f.debug_struct("V4l2Device")
            .field("path", &self.path)
            .field("state", &state)
            .finish()
    }
}

fn invalid(msg: &str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, msg.to_string())
}

/// `CLOCK_MONOTONIC` in microseconds.
fn monotonic_us() -> u64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
    let s = u64::try_from(t.tv_sec).unwrap_or(0);
    let ns = u64::try_from(t.tv_nsec).unwrap_or(0);
    s * 1_000_000 + ns / 1000
}

/// The rate of a frame interval (`1 / interval`), if it is non-zero.
fn fps_of(interval: Fract) -> Option<Fps> {
    Fps::new(interval.denominator(), interval.numerator())
}

/// `want` clamped into `[min, max]` and snapped down to `min + k·step`.
fn snap(want: u32, min: u32, max: u32, step: u32) -> u32 {
    let v = want.clamp(min, max.max(min));
    let step = step.max(1);
    min + (v - min) / step * step
}

impl V4l2Device {
    /// Opens `path` and checks it can capture video by streaming.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, V4l2Error> {
        let path = path.as_ref().to_path_buf();
        let dev = Device::open(&path).map_err(|e| V4l2Error::io(Stage::Open, e))?;
        let caps = dev
            .capabilities()
            .map_err(|e| V4l2Error::io(Stage::Open, e))?
            .device_capabilities();
        if !caps.contains(CapabilityFlags::VIDEO_CAPTURE | CapabilityFlags::STREAMING) {
            return Err(V4l2Error::io(
                Stage::Open,
                invalid("not a single-planar streaming capture device"),
            ));
        }
        Ok(Self {
            path,
            state: DevState::Open(dev),
        })
    }

    /// The device node.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn device(&mut self) -> io::Result<&Device> {
        if !matches!(self.state, DevState::Open(_)) {
            // Drop the stream (STREAMOFF, munmap) before reopening.
            self.state = DevState::Empty;
            self.state = DevState::Open(Device::open(&self.path)?);
        }
        match &self.state {
            DevState::Open(d) => Ok(d),
            _ => Err(invalid("device not open")),
        }
    }
}

impl CaptureIo for V4l2Device {
    fn modes(&mut self, width: u32, height: u32) -> io::Result<Vec<Mode>> {
        let dev = self.device()?;
        let mut out = Vec::new();
        for desc in dev.formats(BufType::VIDEO_CAPTURE) {
            let pf = desc?.pixel_format();
            let Some(fourcc) = Fourcc::from_code(pf.as_fourcc()) else {
                continue;
            };
            let sizes: Vec<(u32, u32)> = match dev.frame_sizes(pf) {
                Ok(FrameSizes::Discrete(list)) => {
                    list.iter().map(|s| (s.width(), s.height())).collect()
                }
                Ok(FrameSizes::Stepwise(s) | FrameSizes::Continuous(s)) => vec![(
                    snap(width, s.min_width(), s.max_width(), s.step_width()),
                    snap(height, s.min_height(), s.max_height(), s.step_height()),
                )],
                // Drivers without size enumeration: offer the request and
                // let S_FMT say what it gives.
                Err(_) => vec![(width, height)],
            };
            for (w, h) in sizes {
                let max_fps = match dev.frame_intervals(pf, w, h) {
                    Ok(iv) => fps_of(match iv {
                        FrameIntervals::Discrete(_) => iv.min(),
                        FrameIntervals::Stepwise(ref s) | FrameIntervals::Continuous(ref s) => {
                            *s.min()
                        }
                    }),
                    // Drivers without interval enumeration: assume 30 fps
                    // and let S_PARM say what it gives.
                    Err(_) => None,
                }
                .or(Fps::new(30, 1));
                if let Some(max_fps) = max_fps {
                    out.push(Mode {
                        fourcc,
                        width: w,
                        height: h,
                        max_fps,
                    });
                }
            }
        }
        Ok(out)
    }

    fn configure(&mut self, mode: Mode, fps: Fps) -> io::Result<Negotiated> {
        self.device()?;
        let DevState::Open(dev) = std::mem::replace(&mut self.state, DevState::Empty) else {
            return Err(invalid("device not open"));
        };
        let want = PixFormat::new(
            mode.width,
            mode.height,
            PixelFormat::from_fourcc(mode.fourcc.code()),
        );
        let cap = dev.video_capture(want)?;
        let got = cap.format();
        let fourcc = Fourcc::from_code(got.pixel_format().as_fourcc())
            .ok_or_else(|| invalid("the driver substituted a pixel format we cannot read"))?;
        let layout = Layout {
            fourcc,
            width: got.width(),
            height: got.height(),
            stride: got.bytes_per_line(),
        };
        let interval = cap.set_frame_interval(Fract::new(fps.den, fps.num))?;
        self.state = DevState::Configured(cap);
        Ok(Negotiated {
            layout,
            fps: fps_of(interval).unwrap_or(fps),
        })
    }

    fn start(&mut self) -> io::Result<()> {
        match std::mem::replace(&mut self.state, DevState::Empty) {
            DevState::Configured(cap) => {
                self.state = DevState::Streaming(cap.into_stream()?);
                Ok(())
            }
            other => {
                self.state = other;
                Err(invalid("start before configure"))
            }
        }
    }

    fn wait(&mut self, timeout: Duration) -> io::Result<Readiness> {
        let DevState::Streaming(stream) = &self.state else {
            return Err(invalid("not streaming"));
        };
        let mut fds = [PollFd::new(stream, PollFlags::IN)];
        let ts = Timespec {
            tv_sec: i64::try_from(timeout.as_secs()).unwrap_or(i64::MAX),
            tv_nsec: i64::from(timeout.subsec_nanos()),
        };
        let n = poll(&mut fds, Some(&ts))?;
        let rev = fds[0].revents();
        Ok(
            if rev.intersects(PollFlags::ERR | PollFlags::HUP | PollFlags::NVAL) {
                Readiness::HungUp
            } else if n == 0 || !rev.contains(PollFlags::IN) {
                Readiness::TimedOut
            } else {
                Readiness::Ready
            },
        )
    }

    fn dequeue(&mut self, sink: &mut dyn FnMut(&[u8])) -> io::Result<Dequeued> {
        let DevState::Streaming(stream) = &mut self.state else {
            return Err(invalid("not streaming"));
        };
        let error = stream.dequeue(|view| {
            sink(&view);
            Ok(view.is_error())
        })?;
        Ok(Dequeued {
            error,
            timestamp_us: monotonic_us(),
        })
    }

    fn present(&self) -> bool {
        self.path.exists()
    }
}

/// Opens `path` and negotiates `req`: the board's camera as a
/// [`crate::FrameSource`].
pub fn open_source(
    path: impl AsRef<Path>,
    req: StreamRequest,
    config: StreamConfig,
) -> Result<V4l2Source<V4l2Device>, V4l2Error> {
    V4l2Source::new(V4l2Device::open(path)?, req, config)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::{Error, ErrorKind};

    #[test]
    fn stepwise_sizes_snap_into_range() {
        assert_eq!(snap(640, 16, 1920, 16), 640);
        assert_eq!(snap(641, 16, 1920, 16), 640);
        assert_eq!(snap(4000, 16, 1920, 8), 1920);
        assert_eq!(snap(2, 16, 1920, 8), 16);
        assert_eq!(snap(100, 10, 5, 0), 10);
    }

    #[test]
    fn missing_device_is_disconnected() {
        let e = V4l2Device::open("/dev/kinogram-no-such-video").unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Disconnected);
        assert_eq!(e.stage(), Stage::Open);
        assert_eq!(fps_of(Fract::new(1001, 30000)), Fps::new(30000, 1001));
        assert_eq!(fps_of(Fract::new(0, 30)), None);
    }
}
