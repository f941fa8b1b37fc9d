//! Pixel-format conversion for V4L2 capture: a camera buffer in YUYV, NV12,
//! GREY or MJPEG becomes a [`FrameBuf`]'s luma plane plus, when asked, its
//! interleaved RGB plane. Pure code, built without the `v4l2` feature, so
//! it is tested on recorded and generated buffers where no camera exists.
//!
//! # Choices
//!
//! - Luma is the camera's own Y, passed through untouched: YUYV and NV12
//!   from UVC webcams are BT.601 limited range (Y 16–235), MJPEG is JFIF
//!   full range (0–255), and a Y4M clip from ffmpeg is limited range too, so
//!   a YUYV camera and the simulator see the same numbers.
//! - RGB uses the matching integer BT.601 matrix, 8 fractional bits: the
//!   limited-range one (`298·(Y−16)`, as in the V4L2 documentation's
//!   colourspace chapter) for YUYV and NV12, the JFIF full-range one for
//!   MJPEG. Chroma is shared by the 2 (YUYV) or 2×2 (NV12) pixels it covers,
//!   without interpolation. A property test holds every channel within 1 of
//!   the float formula.
//! - GREY cameras give luma only ([`PixelFormat::Gray8`]); asked for colour
//!   they still give grey, and the firmware runs the classical detector
//!   alone (DESIGN.md, "Per-frame state").
//! - Rows may be padded (`bytesperline` > the row's bytes); a buffer shorter
//!   than its layout needs is refused with [`ConvertError::Short`], never
//!   read past.
//! - MJPEG frames from UVC cameras usually omit their Huffman tables (the
//!   AVI1 convention): when a frame has no DHT segment before its first
//!   SOS, the standard tables of ITU-T T.81 Annex K.3 are inserted before
//!   decoding ([`with_default_huffman`]). Decoding is `zune-jpeg`'s; it
//!   allocates its own work buffers per frame (the only per-frame
//!   allocation of capture). Luma-only output asks the decoder for luma,
//!   which skips colour conversion.
//!
//! Numbers: `cargo bench -p kinogram-hal --bench convert -- --warm-up-time 1
//! --measurement-time 3` (criterion medians, one run, 640×480, on the shared
//! 2-core x86 build machine at load average ≈ 9, so absolute times are
//! inflated; the ratios hold): YUYV to luma 0.33 ms, YUYV to luma + RGB
//! 3.5 ms, NV12 to luma + RGB 3.6 ms, MJPEG (q85, tables stripped) to luma
//! 1.8 ms, to luma + RGB 5.8 ms. The RGB plane costs about ten times the
//! luma plane; the luma-only paths are what a grey pipeline pays.

use core::fmt;

use zune_core::bytestream::ZCursor;
use zune_core::colorspace::ColorSpace;
use zune_core::options::DecoderOptions;
use zune_jpeg::JpegDecoder;

use crate::frame::{FrameBuf, PixelFormat};

/// The capture pixel formats the driver accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Fourcc {
    /// `YUYV`: packed 4:2:2, Y0 U Y1 V.
    Yuyv,
    /// `NV12`: a Y plane, then a half-size plane of interleaved U V.
    Nv12,
    /// `GREY`: 8-bit luma.
    Grey,
    /// `MJPG` (or `JPEG`): one JPEG image per buffer.
    Mjpeg,
}

impl Fourcc {
    /// The format of a V4L2 four-character code, if it is one we read.
    pub fn from_code(code: [u8; 4]) -> Option<Fourcc> {
        match &code {
            b"YUYV" => Some(Fourcc::Yuyv),
            b"NV12" => Some(Fourcc::Nv12),
            b"GREY" => Some(Fourcc::Grey),
            b"MJPG" | b"JPEG" => Some(Fourcc::Mjpeg),
            _ => None,
        }
    }

    /// The four-character code.
    pub fn code(self) -> [u8; 4] {
        *match self {
            Fourcc::Yuyv => b"YUYV",
            Fourcc::Nv12 => b"NV12",
            Fourcc::Grey => b"GREY",
            Fourcc::Mjpeg => b"MJPG",
        }
    }

    /// Whether frames of this format carry colour.
    pub fn has_colour(self) -> bool {
        self != Fourcc::Grey
    }

    /// The smallest `bytesperline` for a row `width` pixels wide (0 for
    /// MJPEG, which has no rows).
    pub fn min_stride(self, width: u32) -> u32 {
        match self {
            Fourcc::Yuyv => width.saturating_mul(2),
            Fourcc::Nv12 | Fourcc::Grey => width,
            Fourcc::Mjpeg => 0,
        }
    }
}

impl fmt::Display for Fourcc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = self.code();
        write!(f, "{}", String::from_utf8_lossy(&c))
    }
}

/// How a camera buffer is laid out, as the driver negotiated it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Pixel format.
    pub fourcc: Fourcc,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Bytes from one row to the next (`bytesperline`); ignored for MJPEG.
    pub stride: u32,
}

impl Layout {
    /// A layout with the tightest stride for `fourcc`.
    pub fn packed(fourcc: Fourcc, width: u32, height: u32) -> Layout {
        Layout {
            fourcc,
            width,
            height,
            stride: fourcc.min_stride(width),
        }
    }

    /// The fewest bytes a buffer of this layout may hold (0 for MJPEG).
    pub fn min_bytes(&self) -> usize {
        let (w, h, s) = (
            self.width as usize,
            self.height as usize,
            self.stride as usize,
        );
        if h == 0 {
            return 0;
        }
        match self.fourcc {
            // The last row needs no padding after it.
            Fourcc::Yuyv => s * (h - 1) + 2 * w,
            Fourcc::Grey => s * (h - 1) + w,
            Fourcc::Nv12 => s * h + s * (h / 2 - 1) + w,
            Fourcc::Mjpeg => 0,
        }
    }

    fn check(&self) -> Result<(), ConvertError> {
        if self.width == 0 || self.height == 0 {
            return Err(ConvertError::Layout("zero width or height"));
        }
        if matches!(self.fourcc, Fourcc::Yuyv | Fourcc::Nv12) && !self.width.is_multiple_of(2) {
            return Err(ConvertError::Layout("YUYV and NV12 need an even width"));
        }
        if self.fourcc == Fourcc::Nv12 && !self.height.is_multiple_of(2) {
            return Err(ConvertError::Layout("NV12 needs an even height"));
        }
        if self.stride < self.fourcc.min_stride(self.width) {
            return Err(ConvertError::Layout("bytesperline shorter than a row"));
        }
        Ok(())
    }
}

/// Why a buffer could not be converted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConvertError {
    /// The negotiated layout cannot be read.
    Layout(&'static str),
    /// The buffer holds fewer bytes than its layout needs.
    Short {
        /// Bytes the layout needs.
        need: usize,
        /// Bytes the buffer has.
        got: usize,
    },
    /// The destination buffer was made for another size.
    Destination,
    /// The JPEG decoder refused the frame.
    Jpeg(String),
    /// The JPEG frame has another size than negotiated.
    JpegSize {
        /// Width in the frame.
        width: usize,
        /// Height in the frame.
        height: usize,
    },
}

impl fmt::Display for ConvertError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConvertError::Layout(m) => write!(f, "unusable capture layout: {m}"),
            ConvertError::Short { need, got } => {
                write!(f, "short buffer: {got} bytes, the layout needs {need}")
            }
            ConvertError::Destination => f.write_str("frame buffer of another size"),
            ConvertError::Jpeg(m) => write!(f, "MJPEG frame: {m}"),
            ConvertError::JpegSize { width, height } => {
                write!(
                    f,
                    "MJPEG frame is {width}x{height}, not the negotiated size"
                )
            }
        }
    }
}

impl std::error::Error for ConvertError {}

/// A DHT segment with the four standard tables of ITU-T T.81 K.3 (luma and
/// chroma DC, luma and chroma AC), as MJPEG decoders assume.
pub const DEFAULT_DHT: [u8; 420] = [
    0xFF, 0xC4, 0x01, 0xA2, 0x00, 0x00, 0x01, 0x05, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08, 0x09, 0x0A,
    0x0B, 0x01, 0x00, 0x03, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08, 0x09, 0x0A, 0x0B, 0x10, 0x00,
    0x02, 0x01, 0x03, 0x03, 0x02, 0x04, 0x03, 0x05, 0x05, 0x04, 0x04, 0x00, 0x00, 0x01, 0x7D, 0x01,
    0x02, 0x03, 0x00, 0x04, 0x11, 0x05, 0x12, 0x21, 0x31, 0x41, 0x06, 0x13, 0x51, 0x61, 0x07, 0x22,
    0x71, 0x14, 0x32, 0x81, 0x91, 0xA1, 0x08, 0x23, 0x42, 0xB1, 0xC1, 0x15, 0x52, 0xD1, 0xF0, 0x24,
    0x33, 0x62, 0x72, 0x82, 0x09, 0x0A, 0x16, 0x17, 0x18, 0x19, 0x1A, 0x25, 0x26, 0x27, 0x28, 0x29,
    0x2A, 0x34, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3A, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48, 0x49, 0x4A,
    0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5A, 0x63, 0x64, 0x65, 0x66, 0x67, 0x68, 0x69, 0x6A,
    0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7A, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x89, 0x8A,
    0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9A, 0xA2, 0xA3, 0xA4, 0xA5, 0xA6, 0xA7, 0xA8,
    0xA9, 0xAA, 0xB2, 0xB3, 0xB4, 0xB5, 0xB6, 0xB7, 0xB8, 0xB9, 0xBA, 0xC2, 0xC3, 0xC4, 0xC5, 0xC6,
    0xC7, 0xC8, 0xC9, 0xCA, 0xD2, 0xD3, 0xD4, 0xD5, 0xD6, 0xD7, 0xD8, 0xD9, 0xDA, 0xE1, 0xE2, 0xE3,
    0xE4, 0xE5, 0xE6, 0xE7, 0xE8, 0xE9, 0xEA, 0xF1, 0xF2, 0xF3, 0xF4, 0xF5, 0xF6, 0xF7, 0xF8, 0xF9,
    0xFA, 0x11, 0x00, 0x02, 0x01, 0x02, 0x04, 0x04, 0x03, 0x04, 0x07, 0x05, 0x04, 0x04, 0x00, 0x01,
    0x02, 0x77, 0x00, 0x01, 0x02, 0x03, 0x11, 0x04, 0x05, 0x21, 0x31, 0x06, 0x12, 0x41, 0x51, 0x07,
    0x61, 0x71, 0x13, 0x22, 0x32, 0x81, 0x08, 0x14, 0x42, 0x91, 0xA1, 0xB1, 0xC1, 0x09, 0x23, 0x33,
    0x52, 0xF0, 0x15, 0x62, 0x72, 0xD1, 0x0A, 0x16, 0x24, 0x34, 0xE1, 0x25, 0xF1, 0x17, 0x18, 0x19,
    0x1A, 0x26, 0x27, 0x28, 0x29, 0x2A, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3A, 0x43, 0x44, 0x45, 0x46,
    0x47, 0x48, 0x49, 0x4A, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5A, 0x63, 0x64, 0x65, 0x66,
    0x67, 0x68, 0x69, 0x6A, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7A, 0x82, 0x83, 0x84, 0x85,
    0x86, 0x87, 0x88, 0x89, 0x8A, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9A, 0xA2, 0xA3,
    0xA4, 0xA5, 0xA6, 0xA7, 0xA8, 0xA9, 0xAA, 0xB2, 0xB3, 0xB4, 0xB5, 0xB6, 0xB7, 0xB8, 0xB9, 0xBA,
    0xC2, 0xC3, 0xC4, 0xC5, 0xC6, 0xC7, 0xC8, 0xC9, 0xCA, 0xD2, 0xD3, 0xD4, 0xD5, 0xD6, 0xD7, 0xD8,
    0xD9, 0xDA, 0xE2, 0xE3, 0xE4, 0xE5, 0xE6, 0xE7, 0xE8, 0xE9, 0xEA, 0xF2, 0xF3, 0xF4, 0xF5, 0xF6,
    0xF7, 0xF8, 0xF9, 0xFA,
];

/// Clamps to a byte.
#[inline]
fn clamp8(v: i32) -> u8 {
    v.clamp(0, 255) as u8
}

/// BT.601 limited range (Y 16–235, Cb/Cr 16–240) to RGB, 8 fractional bits.
#[inline]
pub fn yuv_limited_to_rgb(y: u8, u: u8, v: u8) -> [u8; 3] {
    let c = 298 * (i32::from(y) - 16) + 128;
    let d = i32::from(u) - 128;
    let e = i32::from(v) - 128;
    [
        clamp8((c + 409 * e) >> 8),
        clamp8((c - 100 * d - 208 * e) >> 8),
        clamp8((c + 516 * d) >> 8),
    ]
}

/// JFIF full-range YCbCr to RGB, 8 fractional bits.
#[inline]
pub fn ycbcr_full_to_rgb(y: u8, cb: u8, cr: u8) -> [u8; 3] {
    let c = (i32::from(y) << 8) + 128;
    let d = i32::from(cb) - 128;
    let e = i32::from(cr) - 128;
    [
        clamp8((c + 359 * e) >> 8),
        clamp8((c - 88 * d - 183 * e) >> 8),
        clamp8((c + 454 * d) >> 8),
    ]
}

/// Whether a JPEG stream has a DHT segment before its first SOS. `None`
/// when the marker structure cannot be followed (the decoder then reports
/// the damage).
fn dht_before_sos(jpeg: &[u8]) -> Option<(bool, usize)> {
    if jpeg.len() < 4 || jpeg[0] != 0xFF || jpeg[1] != 0xD8 {
        return None;
    }
    let mut i = 2;
    while i + 4 <= jpeg.len() {
        if jpeg[i] != 0xFF {
            return None;
        }
        let m = jpeg[i + 1];
        match m {
            // Fill bytes before a marker.
            0xFF => i += 1,
            0xC4 => return Some((true, i)),
            0xDA => return Some((false, i)),
            // Markers without a length.
            0x01 | 0xD0..=0xD7 => i += 2,
            _ => {
                let len = usize::from(u16::from_be_bytes([jpeg[i + 2], jpeg[i + 3]]));
                if len < 2 {
                    return None;
                }
                i += 2 + len;
            }
        }
    }
    None
}

/// The frame to decode: `jpeg` itself when it carries Huffman tables (or is
/// too damaged to tell), else a copy in `scratch` with [`DEFAULT_DHT`]
/// inserted before the first SOS.
pub fn with_default_huffman<'a>(jpeg: &'a [u8], scratch: &'a mut Vec<u8>) -> &'a [u8] {
    match dht_before_sos(jpeg) {
        Some((false, sos)) => {
            scratch.clear();
            scratch.extend_from_slice(&jpeg[..sos]);
            scratch.extend_from_slice(&DEFAULT_DHT);
            scratch.extend_from_slice(&jpeg[sos..]);
            scratch
        }
        _ => jpeg,
    }
}

/// The largest JPEG side the decoder accepts; larger is refused before
/// decoding, a different size within it after the header.
const MAX_JPEG_SIDE: usize = 8192;

/// Turns camera buffers of one [`Layout`] into [`FrameBuf`]s.
#[derive(Debug)]
pub struct Converter {
    layout: Layout,
    rgb: bool,
    /// Decoded MJPEG pixels (YCbCr or luma).
    decoded: Vec<u8>,
    /// An MJPEG frame with the default Huffman tables inserted.
    patched: Vec<u8>,
}

impl Converter {
    /// A converter for `layout`; `want_rgb` asks for the RGB plane, which a
    /// GREY camera cannot give (see [`Converter::pixel_format`]).
    pub fn new(layout: Layout, want_rgb: bool) -> Result<Self, ConvertError> {
        layout.check()?;
        let rgb = want_rgb && layout.fourcc.has_colour();
        let n = layout.width as usize * layout.height as usize;
        let (decoded, patched) = if layout.fourcc == Fourcc::Mjpeg {
            (vec![0; if rgb { 3 * n } else { n }], Vec::with_capacity(n))
        } else {
            (Vec::new(), Vec::new())
        };
        Ok(Self {
            layout,
            rgb,
            decoded,
            patched,
        })
    }

    /// The layout this converter reads.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// What the converted frames carry.
    pub fn pixel_format(&self) -> PixelFormat {
        if self.rgb {
            PixelFormat::LumaRgb8
        } else {
            PixelFormat::Gray8
        }
    }

    /// Converts one camera buffer (its used bytes) into `dst`, which must be
    /// made for this layout's size and [`Converter::pixel_format`]. On
    /// error `dst` may hold part of the frame.
    pub fn convert(&mut self, src: &[u8], dst: &mut FrameBuf) -> Result<(), ConvertError> {
        let l = self.layout;
        if dst.width() != l.width || dst.height() != l.height || dst.has_rgb() != self.rgb {
            return Err(ConvertError::Destination);
        }
        let need = l.min_bytes();
        if src.len() < need {
            return Err(ConvertError::Short {
                need,
                got: src.len(),
            });
        }
        let (w, h, s) = (l.width as usize, l.height as usize, l.stride as usize);
        match l.fourcc {
            Fourcc::Grey => {
                for (y, row) in dst.luma.chunks_exact_mut(w).enumerate() {
                    row.copy_from_slice(&src[y * s..y * s + w]);
                }
            }
            Fourcc::Yuyv => {
                for y in 0..h {
                    let line = &src[y * s..y * s + 2 * w];
                    let luma = &mut dst.luma[y * w..(y + 1) * w];
                    for (pair, q) in luma.chunks_exact_mut(2).zip(line.chunks_exact(4)) {
                        pair[0] = q[0];
                        pair[1] = q[2];
                    }
                    if self.rgb {
                        let rgb = &mut dst.rgb[3 * y * w..3 * (y + 1) * w];
                        for (px, q) in rgb.chunks_exact_mut(6).zip(line.chunks_exact(4)) {
                            px[..3].copy_from_slice(&yuv_limited_to_rgb(q[0], q[1], q[3]));
                            px[3..].copy_from_slice(&yuv_limited_to_rgb(q[2], q[1], q[3]));
                        }
                    }
                }
            }
            Fourcc::Nv12 => {
                let uv_plane = &src[s * h..];
                for y in 0..h {
                    let yrow = &src[y * s..y * s + w];
                    dst.luma[y * w..(y + 1) * w].copy_from_slice(yrow);
                    if self.rgb {
                        let uv = &uv_plane[(y / 2) * s..(y / 2) * s + w];
                        let rgb = &mut dst.rgb[3 * y * w..3 * (y + 1) * w];
                        for ((px, ys), c) in rgb
                            .chunks_exact_mut(6)
                            .zip(yrow.chunks_exact(2))
                            .zip(uv.chunks_exact(2))
                        {
                            px[..3].copy_from_slice(&yuv_limited_to_rgb(ys[0], c[0], c[1]));
                            px[3..].copy_from_slice(&yuv_limited_to_rgb(ys[1], c[0], c[1]));
                        }
                    }
                }
            }
            Fourcc::Mjpeg => self.decode_jpeg(src, dst)?,
        }
        Ok(())
    }

    fn decode_jpeg(&mut self, src: &[u8], dst: &mut FrameBuf) -> Result<(), ConvertError> {
        let (w, h) = (self.layout.width as usize, self.layout.height as usize);
        let out = if self.rgb {
            ColorSpace::YCbCr
        } else {
            ColorSpace::Luma
        };
        let options = DecoderOptions::new_fast()
            .jpeg_set_out_colorspace(out)
            .set_max_width(MAX_JPEG_SIDE)
            .set_max_height(MAX_JPEG_SIDE);
        let jpeg = with_default_huffman(src, &mut self.patched);
        let mut dec = JpegDecoder::new_with_options(ZCursor::new(jpeg), options);
        dec.decode_headers()
            .map_err(|e| ConvertError::Jpeg(e.to_string()))?;
        let (fw, fh) = dec
            .dimensions()
            .ok_or_else(|| ConvertError::Jpeg("no frame header".into()))?;
        if (fw, fh) != (w, h) {
            return Err(ConvertError::JpegSize {
                width: fw,
                height: fh,
            });
        }
        if dec.output_colorspace() != Some(out) {
            return Err(ConvertError::Jpeg("unsupported JPEG colour space".into()));
        }
        dec.decode_into(&mut self.decoded)
            .map_err(|e| ConvertError::Jpeg(e.to_string()))?;
        if self.rgb {
            for ((l, px), ycc) in dst
                .luma
                .iter_mut()
                .zip(dst.rgb.chunks_exact_mut(3))
                .zip(self.decoded.chunks_exact(3))
            {
                *l = ycc[0];
                px.copy_from_slice(&ycbcr_full_to_rgb(ycc[0], ycc[1], ycc[2]));
            }
        } else {
            dst.luma.copy_from_slice(&self.decoded[..w * h]);
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::float_arithmetic)]
mod tests {
    use super::*;
    use crate::frame::{Fps, FrameFormat};
    use proptest::prelude::*;

    fn buf(w: u32, h: u32, pixel: PixelFormat) -> FrameBuf {
        FrameBuf::new(FrameFormat {
            width: w,
            height: h,
            pixel,
            fps: Fps::new(30, 1).unwrap(),
        })
    }

    fn round(v: f64) -> i32 {
        v.round().clamp(0.0, 255.0) as i32
    }

    fn limited_ref(y: u8, u: u8, v: u8) -> [i32; 3] {
        let c = (f64::from(y) - 16.0) * 255.0 / 219.0;
        let d = (f64::from(u) - 128.0) * 255.0 / 224.0;
        let e = (f64::from(v) - 128.0) * 255.0 / 224.0;
        [
            round(c + 1.402 * e),
            round(c - 0.344_136 * d - 0.714_136 * e),
            round(c + 1.772 * d),
        ]
    }

    fn full_ref(y: u8, cb: u8, cr: u8) -> [i32; 3] {
        let c = f64::from(y);
        let d = f64::from(cb) - 128.0;
        let e = f64::from(cr) - 128.0;
        [
            round(c + 1.402 * e),
            round(c - 0.344_136 * d - 0.714_136 * e),
            round(c + 1.772 * d),
        ]
    }

    proptest! {
        #[test]
        fn limited_range_matrix_within_one(y: u8, u: u8, v: u8) {
            let got = yuv_limited_to_rgb(y, u, v);
            let want = limited_ref(y, u, v);
            for c in 0..3 {
                prop_assert!((i32::from(got[c]) - want[c]).abs() <= 1, "{got:?} {want:?}");
            }
        }

        #[test]
        fn full_range_matrix_within_one(y: u8, cb: u8, cr: u8) {
            let got = ycbcr_full_to_rgb(y, cb, cr);
            let want = full_ref(y, cb, cr);
            for c in 0..3 {
                prop_assert!((i32::from(got[c]) - want[c]).abs() <= 1, "{got:?} {want:?}");
            }
        }
    }

    #[test]
    fn matrix_end_points() {
        assert_eq!(yuv_limited_to_rgb(16, 128, 128), [0, 0, 0]);
        assert_eq!(yuv_limited_to_rgb(235, 128, 128), [255, 255, 255]);
        assert_eq!(ycbcr_full_to_rgb(0, 128, 128), [0, 0, 0]);
        assert_eq!(ycbcr_full_to_rgb(255, 128, 128), [255, 255, 255]);
        // Pure red in BT.601 limited range: Y 81, Cb 90, Cr 240.
        assert_eq!(yuv_limited_to_rgb(81, 90, 240), [255, 0, 0]);
    }

    #[test]
    fn yuyv_with_padded_rows() {
        // 4x2, stride 10 (2 padding bytes per row).
        let l = Layout {
            fourcc: Fourcc::Yuyv,
            width: 4,
            height: 2,
            stride: 10,
        };
        #[rustfmt::skip]
        let src = [
            16, 128, 235, 128,   81, 90, 145, 54,   0xEE, 0xEE,
            50, 128, 60, 128,    70, 128, 80, 128,
        ];
        let mut c = Converter::new(l, true).unwrap();
        assert_eq!(c.pixel_format(), PixelFormat::LumaRgb8);
        let mut f = buf(4, 2, PixelFormat::LumaRgb8);
        c.convert(&src, &mut f).unwrap();
        assert_eq!(f.luma, [16, 235, 81, 145, 50, 60, 70, 80]);
        assert_eq!(f.rgb[..6], [0, 0, 0, 255, 255, 255]);
        assert_eq!(f.rgb[6..9], yuv_limited_to_rgb(81, 90, 54));
        assert_eq!(f.rgb[9..12], yuv_limited_to_rgb(145, 90, 54));
        assert_eq!(f.rgb[12..15], yuv_limited_to_rgb(50, 128, 128));
        // One byte short of the last row.
        let e = c.convert(&src[..src.len() - 1], &mut f).unwrap_err();
        assert_eq!(e, ConvertError::Short { need: 18, got: 17 });
    }

    #[test]
    fn nv12_shares_chroma_over_two_by_two() {
        let l = Layout::packed(Fourcc::Nv12, 4, 2);
        #[rustfmt::skip]
        let src = [
            10, 20, 30, 40,
            50, 60, 70, 80,
            90, 240, 128, 128, // U V for the left 2x2, U V for the right 2x2
        ];
        let mut c = Converter::new(l, true).unwrap();
        let mut f = buf(4, 2, PixelFormat::LumaRgb8);
        c.convert(&src, &mut f).unwrap();
        assert_eq!(f.luma, [10, 20, 30, 40, 50, 60, 70, 80]);
        for (i, (y, u, v)) in [
            (10, 90, 240),
            (20, 90, 240),
            (30, 128, 128),
            (40, 128, 128),
            (50, 90, 240),
            (60, 90, 240),
            (70, 128, 128),
            (80, 128, 128),
        ]
        .into_iter()
        .enumerate()
        {
            assert_eq!(f.rgb[3 * i..3 * i + 3], yuv_limited_to_rgb(y, u, v), "{i}");
        }
        // Luma only: the chroma plane is still required by the layout.
        let mut c = Converter::new(l, false).unwrap();
        let mut g = buf(4, 2, PixelFormat::Gray8);
        c.convert(&src, &mut g).unwrap();
        assert_eq!(g.luma, f.luma);
        assert!(matches!(
            c.convert(&src[..8], &mut g),
            Err(ConvertError::Short { .. })
        ));
    }

    #[test]
    fn grey_is_luma_only_even_when_colour_is_asked() {
        let l = Layout {
            fourcc: Fourcc::Grey,
            width: 3,
            height: 2,
            stride: 4,
        };
        let mut c = Converter::new(l, true).unwrap();
        assert_eq!(c.pixel_format(), PixelFormat::Gray8);
        let mut f = buf(3, 2, PixelFormat::Gray8);
        c.convert(&[1, 2, 3, 0, 4, 5, 6], &mut f).unwrap();
        assert_eq!(f.luma, [1, 2, 3, 4, 5, 6]);
        let mut wrong = buf(3, 2, PixelFormat::LumaRgb8);
        assert_eq!(
            c.convert(&[0; 8], &mut wrong),
            Err(ConvertError::Destination)
        );
    }

    #[test]
    fn bad_layouts_are_refused() {
        assert!(Converter::new(Layout::packed(Fourcc::Yuyv, 3, 2), true).is_err());
        assert!(Converter::new(Layout::packed(Fourcc::Nv12, 4, 3), true).is_err());
        assert!(Converter::new(Layout::packed(Fourcc::Grey, 0, 3), true).is_err());
        let mut l = Layout::packed(Fourcc::Yuyv, 4, 2);
        l.stride = 7;
        assert!(Converter::new(l, true).is_err());
        assert_eq!(Fourcc::from_code(*b"JPEG"), Some(Fourcc::Mjpeg));
        assert_eq!(Fourcc::from_code(*b"RGB3"), None);
        assert_eq!(Fourcc::Nv12.to_string(), "NV12");
    }

    /// A 64x48 colour test card as a baseline JPEG, from the `image` crate's
    /// encoder (which writes the Annex K tables).
    fn test_jpeg() -> (Vec<u8>, image::RgbImage) {
        let img = image::RgbImage::from_fn(64, 48, |x, y| {
            image::Rgb([
                (x * 4) as u8,
                (y * 5) as u8,
                if (x / 8 + y / 8) % 2 == 0 { 200 } else { 30 },
            ])
        });
        let mut out = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90)
            .encode_image(&img)
            .unwrap();
        (out, img)
    }

    /// The same stream without its DHT segments, as UVC cameras send it.
    fn strip_dht(jpeg: &[u8]) -> Vec<u8> {
        let mut out = jpeg[..2].to_vec();
        let mut i = 2;
        loop {
            let m = jpeg[i + 1];
            if m == 0xDA {
                out.extend_from_slice(&jpeg[i..]);
                return out;
            }
            let len = usize::from(u16::from_be_bytes([jpeg[i + 2], jpeg[i + 3]]));
            if m != 0xC4 {
                out.extend_from_slice(&jpeg[i..i + 2 + len]);
            }
            i += 2 + len;
        }
    }

    #[test]
    fn mjpeg_decodes_with_and_without_huffman_tables() {
        let (jpeg, img) = test_jpeg();
        let bare = strip_dht(&jpeg);
        assert!(bare.len() < jpeg.len());
        assert_eq!(dht_before_sos(&bare).map(|t| t.0), Some(false));
        let l = Layout::packed(Fourcc::Mjpeg, 64, 48);
        let mut c = Converter::new(l, true).unwrap();
        let mut a = buf(64, 48, PixelFormat::LumaRgb8);
        let mut b = buf(64, 48, PixelFormat::LumaRgb8);
        c.convert(&jpeg, &mut a).unwrap();
        c.convert(&bare, &mut b).unwrap();
        assert_eq!(a, b, "default tables are the encoder's tables");
        // Close to the source picture (JPEG at quality 90, 4:2:0 chroma).
        let err: u64 = a
            .rgb
            .iter()
            .zip(img.as_raw())
            .map(|(p, q)| u64::from(p.abs_diff(*q)))
            .sum();
        let mean = err as f64 / a.rgb.len() as f64;
        assert!(mean < 6.0, "mean abs error {mean}");
        // Luma-only decoding gives the same luma.
        let mut g = Converter::new(l, false).unwrap();
        let mut y = buf(64, 48, PixelFormat::Gray8);
        g.convert(&bare, &mut y).unwrap();
        let d = y
            .luma
            .iter()
            .zip(&a.luma)
            .map(|(p, q)| p.abs_diff(*q))
            .max()
            .unwrap();
        assert!(d <= 1, "luma differs by {d}");
    }

    #[test]
    fn mjpeg_faults_are_errors() {
        let (jpeg, _) = test_jpeg();
        let mut c = Converter::new(Layout::packed(Fourcc::Mjpeg, 32, 48), true).unwrap();
        let mut f = buf(32, 48, PixelFormat::LumaRgb8);
        assert_eq!(
            c.convert(&jpeg, &mut f),
            Err(ConvertError::JpegSize {
                width: 64,
                height: 48
            })
        );
        assert!(matches!(
            c.convert(b"not a jpeg", &mut f),
            Err(ConvertError::Jpeg(_))
        ));
        assert!(matches!(c.convert(&[], &mut f), Err(ConvertError::Jpeg(_))));
        let mut c = Converter::new(Layout::packed(Fourcc::Mjpeg, 64, 48), true).unwrap();
        let mut f = buf(64, 48, PixelFormat::LumaRgb8);
        // Cut in the middle of the scan: an error or a partial picture, never a panic.
        let _ = c.convert(&jpeg[..jpeg.len() / 2], &mut f);
    }
}
