//! Frame capture: a source fills a caller-owned [`FrameBuf`] and says when the
//! frame was taken.

use crate::error::ErrorType;

/// What a source delivers per pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelFormat {
    /// 8-bit luma only (a grey camera, a `Cmono` Y4M).
    Gray8,
    /// 8-bit luma plus 8-bit RGB.
    LumaRgb8,
}

/// A frame rate as a ratio `num / den` frames per second.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fps {
    /// Numerator.
    pub num: u32,
    /// Denominator, never zero.
    pub den: u32,
}

impl Fps {
    /// `num / den` fps; `None` when either is zero.
    pub fn new(num: u32, den: u32) -> Option<Self> {
        (num > 0 && den > 0).then_some(Self { num, den })
    }

    /// Microseconds from the start to frame `index` (rounded down).
    pub fn frame_time_us(self, index: u64) -> u64 {
        let us = u128::from(index) * 1_000_000 * u128::from(self.den) / u128::from(self.num);
        u64::try_from(us).unwrap_or(u64::MAX)
    }

    /// Frames per second in milli-fps (25 fps = 25_000), rounded to nearest.
    pub fn millis(self) -> u64 {
        (u64::from(self.num) * 1000 + u64::from(self.den) / 2) / u64::from(self.den)
    }
}

/// Size, pixel format and rate of a source's frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameFormat {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// What each pixel carries.
    pub pixel: PixelFormat,
    /// Nominal frame rate.
    pub fps: Fps,
}

/// Metadata of one captured frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameInfo {
    /// 0-based index of the frame in the stream.
    pub index: u64,
    /// Capture time in microseconds, from the device's own clock.
    pub timestamp_us: u64,
}

/// A caller-owned frame buffer, sized once for a [`FrameFormat`].
///
/// `luma` holds `width * height` bytes, row-major. `rgb` holds
/// `3 * width * height` bytes (R, G, B per pixel) and is meaningful only when
/// the buffer was made for [`PixelFormat::LumaRgb8`]; otherwise it is empty.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameBuf {
    width: u32,
    height: u32,
    /// Luma plane.
    pub luma: Vec<u8>,
    /// Interleaved RGB plane, or empty for grey sources.
    pub rgb: Vec<u8>,
}

impl FrameBuf {
    /// A zeroed buffer for frames of `format`.
    pub fn new(format: FrameFormat) -> Self {
        let n = format.width as usize * format.height as usize;
        let rgb = match format.pixel {
            PixelFormat::Gray8 => Vec::new(),
            PixelFormat::LumaRgb8 => vec![0; 3 * n],
        };
        Self {
            width: format.width,
            height: format.height,
            luma: vec![0; n],
            rgb,
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Whether the RGB plane is present.
    pub fn has_rgb(&self) -> bool {
        !self.rgb.is_empty()
    }
}

/// A camera, a file or a synthetic scene.
pub trait FrameSource: ErrorType {
    /// Size, pixel format and rate of the frames this source delivers.
    fn format(&self) -> FrameFormat;

    /// Fills `buf` (made with [`FrameBuf::new`] for [`Self::format`]) with the
    /// next frame. `Ok(None)` means the stream ended cleanly.
    fn read_frame(&mut self, buf: &mut FrameBuf) -> Result<Option<FrameInfo>, Self::Error>;
}

impl<T: FrameSource + ?Sized> FrameSource for &mut T {
    fn format(&self) -> FrameFormat {
        T::format(self)
    }

    fn read_frame(&mut self, buf: &mut FrameBuf) -> Result<Option<FrameInfo>, Self::Error> {
        T::read_frame(self, buf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_times_follow_rational_rate() {
        let ntsc = Fps::new(30000, 1001).unwrap();
        assert_eq!(ntsc.frame_time_us(0), 0);
        assert_eq!(ntsc.frame_time_us(30), 1_001_000);
        assert_eq!(ntsc.millis(), 29_970);
        assert!(Fps::new(0, 1).is_none());
        assert!(Fps::new(25, 0).is_none());
    }

    #[test]
    fn buffer_sizes_match_format() {
        let fps = Fps::new(25, 1).unwrap();
        let grey = FrameBuf::new(FrameFormat {
            width: 4,
            height: 2,
            pixel: PixelFormat::Gray8,
            fps,
        });
        assert_eq!((grey.luma.len(), grey.rgb.len()), (8, 0));
        let colour = FrameBuf::new(FrameFormat {
            width: 4,
            height: 2,
            pixel: PixelFormat::LumaRgb8,
            fps,
        });
        assert_eq!((colour.luma.len(), colour.rgb.len()), (8, 24));
        assert!(colour.has_rgb() && !grey.has_rgb());
    }
}
