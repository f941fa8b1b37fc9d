//! Image planes at working resolution and the integer box downscale that
//! brings camera frames there (the "downscale + gray" step of the data flow).

use kinogram_hal::FrameBuf;

/// A borrowed 8-bit grey plane, row-major, `width * height` bytes.
#[derive(Debug, Clone, Copy)]
pub struct GrayView<'a> {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// The pixels.
    pub data: &'a [u8],
}

impl GrayView<'_> {
    /// The pixel at `(x, y)`; the caller keeps `x < width`, `y < height`.
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }
}

/// An owned 8-bit plane with `channels` interleaved samples per pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plane {
    width: usize,
    height: usize,
    channels: usize,
    data: Vec<u8>,
}

impl Plane {
    /// A zeroed plane.
    pub fn new(width: usize, height: usize, channels: usize) -> Self {
        Self {
            width,
            height,
            channels,
            data: vec![0; width * height * channels],
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Samples per pixel.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// The samples.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// The samples, mutable.
    pub fn data_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// This plane as a grey view; only meaningful for one channel.
    pub fn view(&self) -> GrayView<'_> {
        GrayView {
            width: self.width,
            height: self.height,
            data: &self.data,
        }
    }
}

/// One frame at working resolution: luma always, RGB when the source has it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WorkingFrame {
    /// Luma, one channel.
    pub luma: Plane,
    /// RGB, three channels; `None` for grey sources.
    pub rgb: Option<Plane>,
}

/// Reduces frames by a fixed integer factor with a box filter.
///
/// The factor is the smallest `k >= 1` with `width / k <= max_width` and
/// `height / k <= max_height`; the working size is `(width / k, height / k)`
/// and the last `width % k` columns and `height % k` rows are dropped, so
/// every working pixel averages exactly `k * k` input pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Downscaler {
    factor: usize,
    src: (usize, usize),
    dst: (usize, usize),
}

impl Downscaler {
    /// Plans the reduction of `src_width × src_height` frames to fit
    /// `max_width × max_height`. All sizes must be non-zero.
    pub fn new(src_width: usize, src_height: usize, max_width: usize, max_height: usize) -> Self {
        let k = src_width
            .div_ceil(max_width.max(1))
            .max(src_height.div_ceil(max_height.max(1)))
            .max(1);
        Self {
            factor: k,
            src: (src_width, src_height),
            dst: ((src_width / k).max(1), (src_height / k).max(1)),
        }
    }

    /// The integer reduction factor.
    pub fn factor(&self) -> usize {
        self.factor
    }

    /// Working `(width, height)`.
    pub fn working_size(&self) -> (usize, usize) {
        self.dst
    }

    /// A working frame with the right planes for `with_rgb`.
    pub fn new_frame(&self, with_rgb: bool) -> WorkingFrame {
        WorkingFrame {
            luma: Plane::new(self.dst.0, self.dst.1, 1),
            rgb: with_rgb.then(|| Plane::new(self.dst.0, self.dst.1, 3)),
        }
    }

    /// Reduces `src` into `dst`. `src` must have the size given to
    /// [`Downscaler::new`]; `dst` must come from [`Downscaler::new_frame`].
    /// RGB is filled only when both have it.
    pub fn downscale_mut(&self, src: &FrameBuf, dst: &mut WorkingFrame) {
        debug_assert_eq!(
            (src.width() as usize, src.height() as usize),
            self.src,
            "frame size differs from the planned one"
        );
        box_reduce(&src.luma, self.src.0, 1, self.factor, &mut dst.luma);
        if let Some(rgb) = dst.rgb.as_mut() {
            if src.has_rgb() {
                box_reduce(&src.rgb, self.src.0, 3, self.factor, rgb);
            }
        }
    }
}

/// Averages `k × k` blocks of `src` (row stride `src_width * ch`) into `dst`,
/// rounding to nearest.
fn box_reduce(src: &[u8], src_width: usize, ch: usize, k: usize, dst: &mut Plane) {
    let (w, h) = (dst.width, dst.height);
    let area = u32::try_from(k * k).unwrap_or(u32::MAX);
    let stride = src_width * ch;
    for y in 0..h {
        for x in 0..w {
            for c in 0..ch {
                let mut sum = 0u32;
                for dy in 0..k {
                    let row = (y * k + dy) * stride;
                    for dx in 0..k {
                        sum += u32::from(src[row + (x * k + dx) * ch + c]);
                    }
                }
                let avg = (sum + area / 2) / area;
                dst.data[(y * w + x) * ch + c] = u8::try_from(avg).unwrap_or(u8::MAX);
            }
        }
    }
}

/// BT.601 luma of an RGB pixel in integer arithmetic (weights 77/150/29 of 256,
/// rounded), as cameras and Y4M files define Y.
#[inline]
pub fn luma_of(r: u8, g: u8, b: u8) -> u8 {
    let y = (77 * u32::from(r) + 150 * u32::from(g) + 29 * u32::from(b) + 128) >> 8;
    u8::try_from(y).unwrap_or(u8::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinogram_hal::{Fps, FrameFormat, PixelFormat};

    fn frame(w: u32, h: u32, luma: &[u8]) -> FrameBuf {
        let mut f = FrameBuf::new(FrameFormat {
            width: w,
            height: h,
            pixel: PixelFormat::Gray8,
            fps: Fps::new(25, 1).unwrap(),
        });
        f.luma.copy_from_slice(luma);
        f
    }

    #[test]
    fn factor_fits_the_working_bounds() {
        assert_eq!(Downscaler::new(320, 240, 320, 320).factor(), 1);
        let d = Downscaler::new(640, 480, 320, 320);
        assert_eq!((d.factor(), d.working_size()), (2, (320, 240)));
        let d = Downscaler::new(1920, 1080, 320, 320);
        assert_eq!((d.factor(), d.working_size()), (6, (320, 180)));
    }

    #[test]
    fn box_filter_averages_blocks_and_drops_remainder() {
        #[rustfmt::skip]
        let src = [
            0, 2, 10, 10, 99,
            4, 6, 10, 11, 99,
            99, 99, 99, 99, 99,
        ];
        let d = Downscaler::new(5, 3, 3, 2);
        assert_eq!(d.working_size(), (2, 1));
        let mut out = d.new_frame(false);
        d.downscale_mut(&frame(5, 3, &src), &mut out);
        assert_eq!(out.luma.data(), &[3, 10]); // (0+2+4+6)/4, (10+10+10+11)/4 rounded
    }

    #[test]
    fn luma_weights_sum_to_one() {
        assert_eq!(luma_of(255, 255, 255), 255);
        assert_eq!(luma_of(0, 0, 0), 0);
        assert_eq!(luma_of(255, 0, 0), 77);
    }
}
