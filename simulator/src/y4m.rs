//! YUV4MPEG2 (Y4M) files: the writer used by the synthetic generator.
//!
//! The writer produces full-range BT.601 YCbCr (`XCOLORRANGE=FULL`) in
//! `C444`, `C420jpeg` or `Cmono`, so that its Y plane is exactly the luma the
//! pipeline computes from RGB ([`kinogram::pipeline::image::luma_of`]).

use std::io::Write;

use kinogram::pipeline::image::luma_of;
use kinogram_hal::{Fps, FrameBuf};

/// Chroma layout of a Y4M stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Chroma {
    /// Full-resolution chroma.
    C444,
    /// Chroma halved in both directions, JPEG siting.
    C420,
    /// Luma only.
    Mono,
}

impl Chroma {
    fn tag(self) -> &'static str {
        match self {
            Chroma::C444 => "C444",
            Chroma::C420 => "C420jpeg",
            Chroma::Mono => "Cmono",
        }
    }
}

/// Full-range BT.601 chroma of an RGB pixel: `(Cb, Cr)`.
pub fn chroma_of(r: u8, g: u8, b: u8) -> (u8, u8) {
    let (r, g, b) = (i32::from(r), i32::from(g), i32::from(b));
    // Weights in 1/256: Cb = -0.1687 R - 0.3313 G + 0.5 B, Cr = 0.5 R - 0.4187 G - 0.0813 B.
    let cb = 128 + ((-43 * r - 85 * g + 128 * b + 128) >> 8);
    let cr = 128 + ((128 * r - 107 * g - 21 * b + 128) >> 8);
    (clamp_u8(cb), clamp_u8(cr))
}

fn clamp_u8(v: i32) -> u8 {
    u8::try_from(v.clamp(0, 255)).unwrap_or(u8::MAX)
}

/// Writes frames to a Y4M stream.
pub struct Y4mWriter<W: Write> {
    out: W,
    width: usize,
    height: usize,
    chroma: Chroma,
    scratch: Vec<u8>,
}

impl<W: Write> Y4mWriter<W> {
    /// Writes the stream header. `width` and `height` must be even for `C420`.
    pub fn new(
        mut out: W,
        width: u32,
        height: u32,
        fps: Fps,
        chroma: Chroma,
    ) -> std::io::Result<Self> {
        writeln!(
            out,
            "YUV4MPEG2 W{width} H{height} F{}:{} Ip A1:1 {} XCOLORRANGE=FULL",
            fps.num,
            fps.den,
            chroma.tag()
        )?;
        Ok(Self {
            out,
            width: width as usize,
            height: height as usize,
            chroma,
            scratch: Vec::new(),
        })
    }

    /// Appends one frame. Colour frames are converted from their RGB plane;
    /// grey frames (or `Mono` streams) use the luma plane and neutral chroma.
    pub fn write_frame(&mut self, frame: &FrameBuf) -> std::io::Result<()> {
        let (w, h) = (self.width, self.height);
        self.out.write_all(b"FRAME\n")?;
        let rgb = frame.has_rgb().then_some(&frame.rgb);
        self.scratch.clear();
        match rgb {
            Some(rgb) => self
                .scratch
                .extend(rgb.chunks_exact(3).map(|p| luma_of(p[0], p[1], p[2]))),
            None => self.scratch.extend_from_slice(&frame.luma),
        }
        self.out.write_all(&self.scratch)?;
        let (cw, ch, step) = match self.chroma {
            Chroma::Mono => return Ok(()),
            Chroma::C444 => (w, h, 1),
            Chroma::C420 => (w / 2, h / 2, 2),
        };
        for plane in 0..2 {
            self.scratch.clear();
            for cy in 0..ch {
                for cx in 0..cw {
                    let v = match rgb {
                        None => 128,
                        Some(rgb) => {
                            let mut sum = 0u32;
                            for dy in 0..step {
                                for dx in 0..step {
                                    let i = 3 * ((cy * step + dy) * w + cx * step + dx);
                                    let (cb, cr) = chroma_of(rgb[i], rgb[i + 1], rgb[i + 2]);
                                    sum += u32::from(if plane == 0 { cb } else { cr });
                                }
                            }
                            let n = (step * step) as u32;
                            u8::try_from((sum + n / 2) / n).unwrap_or(u8::MAX)
                        }
                    };
                    self.scratch.push(v);
                }
            }
            self.out.write_all(&self.scratch)?;
        }
        Ok(())
    }

    /// Flushes and returns the inner writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinogram_hal::{FrameFormat, PixelFormat};

    #[test]
    fn writes_header_and_420_planes() {
        let fmt = FrameFormat {
            width: 2,
            height: 2,
            pixel: PixelFormat::LumaRgb8,
            fps: Fps::new(25, 1).unwrap(),
        };
        let mut f = FrameBuf::new(fmt);
        f.rgb.copy_from_slice(&[255; 12]);
        let mut w = Y4mWriter::new(Vec::new(), 2, 2, fmt.fps, Chroma::C420).unwrap();
        w.write_frame(&f).unwrap();
        let bytes = w.finish().unwrap();
        let header = b"YUV4MPEG2 W2 H2 F25:1 Ip A1:1 C420jpeg XCOLORRANGE=FULL\nFRAME\n";
        assert_eq!(&bytes[..header.len()], header);
        assert_eq!(&bytes[header.len()..], &[255, 255, 255, 255, 128, 128]);
    }

    #[test]
    fn grey_has_neutral_chroma() {
        assert_eq!(chroma_of(0, 0, 0), (128, 128));
        assert_eq!(chroma_of(200, 200, 200), (128, 128));
    }
}
