//! [`ImageDirSource`]: a folder of still images played as a clip.
//!
//! The `*.png`, `*.jpg` and `*.jpeg` files of one folder (extension case
//! ignored, sub-folders and other files skipped) are the frames, in natural
//! order of their names: runs of digits compare as numbers, so `frame10.png`
//! follows `frame9.png` and `000010.jpg` follows `000009.jpg`. One image is
//! decoded per [`FrameSource::read_frame`] with the `image` crate (the format
//! is guessed from the content, so a mislabelled file still decodes); the
//! folder is never loaded whole.
//!
//! The first image fixes the format: colour → [`PixelFormat::LumaRgb8`]
//! (luma by [`luma_of`], as every other source), greyscale →
//! [`PixelFormat::Gray8`]. Every later image must have the same size. The
//! frame rate is the caller's; timestamps are [`Fps::frame_time_us`].

use std::cmp::Ordering;
use std::path::{Path, PathBuf};

use image::{DynamicImage, ImageReader};
use kinogram::pipeline::image::luma_of;
use kinogram_hal::{
    ErrorKind, ErrorType, Fps, FrameBuf, FrameFormat, FrameInfo, FrameSource, PixelFormat,
};

use crate::SimError;

/// Extensions (lower case) of the files that are frames.
const EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];

/// A [`FrameSource`] over a folder of PNG / JPEG images.
///
/// ```no_run
/// use kinogram_hal::{Fps, FrameBuf, FrameSource};
/// use kinogram_sim::imagedir::ImageDirSource;
///
/// let fps = Fps::new(30, 1).expect("non-zero");
/// let mut src = ImageDirSource::open(std::path::Path::new("clip/frames"), fps)?;
/// let mut buf = FrameBuf::new(src.format());
/// while let Some(info) = src.read_frame(&mut buf)? {
///     println!("frame {} at {} us", info.index, info.timestamp_us);
/// }
/// # Ok::<(), kinogram_sim::SimError>(())
/// ```
#[derive(Debug)]
pub struct ImageDirSource {
    files: Vec<PathBuf>,
    format: FrameFormat,
    next: usize,
}

impl ImageDirSource {
    /// Lists the images of `dir` and decodes the first to learn the format.
    pub fn open(dir: &Path, fps: Fps) -> Result<Self, SimError> {
        let name = dir.display();
        let meta = std::fs::metadata(dir).map_err(|e| SimError::io(&name, &e))?;
        if !meta.is_dir() {
            return Err(SimError::format(&name, "not a folder"));
        }
        let entries = std::fs::read_dir(dir).map_err(|e| SimError::io(&name, &e))?;
        let mut files = Vec::new();
        for entry in entries {
            let entry = entry.map_err(|e| SimError::io(&name, &e))?;
            let path = entry.path();
            let is_image = path
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()));
            // Follows symlinks, so a linked frame counts like a copied one.
            if is_image && path.is_file() {
                files.push(path);
            }
        }
        files.sort_by(|a, b| natural_cmp(&file_name(a), &file_name(b)));
        let Some(first) = files.first() else {
            return Err(SimError::format(
                &name,
                "no images in the folder (expected *.png, *.jpg or *.jpeg files)",
            ));
        };
        let img = decode(first)?;
        let pixel = if img.color().has_color() {
            PixelFormat::LumaRgb8
        } else {
            PixelFormat::Gray8
        };
        let format = FrameFormat {
            width: img.width(),
            height: img.height(),
            pixel,
            fps,
        };
        Ok(Self {
            files,
            format,
            next: 0,
        })
    }

    /// The frame files, in playing order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// Number of frames in the folder.
    pub fn len(&self) -> usize {
        self.files.len()
    }

    /// Whether the folder has no frames (never true for an opened source).
    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }
}

impl ErrorType for ImageDirSource {
    type Error = SimError;
}

impl FrameSource for ImageDirSource {
    fn format(&self) -> FrameFormat {
        self.format
    }

    /// Decodes the next image into `buf`. A buffer of either pixel format of
    /// the right size is accepted (a grey buffer gets only luma).
    fn read_frame(&mut self, buf: &mut FrameBuf) -> Result<Option<FrameInfo>, SimError> {
        let Some(path) = self.files.get(self.next) else {
            return Ok(None);
        };
        let (w, h) = (self.format.width, self.format.height);
        let n = w as usize * h as usize;
        if buf.width() != w
            || buf.height() != h
            || buf.luma.len() != n
            || !(buf.rgb.is_empty() || buf.rgb.len() == 3 * n)
        {
            return Err(SimError::new(
                path.display(),
                ErrorKind::Other,
                format!(
                    "frame buffer is {}x{}, the images are {w}x{h}",
                    buf.width(),
                    buf.height()
                ),
            ));
        }
        let img = decode(path)?;
        if (img.width(), img.height()) != (w, h) {
            return Err(SimError::format(
                path.display(),
                format!(
                    "size {}x{} differs from the first frame's {w}x{h}",
                    img.width(),
                    img.height()
                ),
            ));
        }
        match img {
            DynamicImage::ImageLuma8(grey) => {
                buf.luma.copy_from_slice(grey.as_raw());
                for (px, &l) in buf.rgb.chunks_exact_mut(3).zip(grey.as_raw()) {
                    px.fill(l);
                }
            }
            DynamicImage::ImageRgb8(rgb) => fill_from_rgb(buf, rgb.as_raw()),
            other => fill_from_rgb(buf, other.to_rgb8().as_raw()),
        }
        let index = self.next as u64;
        self.next += 1;
        Ok(Some(FrameInfo {
            index,
            timestamp_us: self.format.fps.frame_time_us(index),
        }))
    }
}

fn fill_from_rgb(buf: &mut FrameBuf, rgb: &[u8]) {
    for (l, p) in buf.luma.iter_mut().zip(rgb.chunks_exact(3)) {
        *l = luma_of(p[0], p[1], p[2]);
    }
    if buf.has_rgb() {
        buf.rgb.copy_from_slice(rgb);
    }
}

fn decode(path: &Path) -> Result<DynamicImage, SimError> {
    let name = path.display();
    let reader = ImageReader::open(path)
        .map_err(|e| SimError::io(&name, &e))?
        .with_guessed_format()
        .map_err(|e| SimError::io(&name, &e))?;
    reader.decode().map_err(|e| match e {
        image::ImageError::IoError(e) => SimError::io(&name, &e),
        e => SimError::format(&name, format!("cannot decode image: {e}")),
    })
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn strip_zeros(d: &[u8]) -> &[u8] {
    let z = d.iter().take_while(|&&c| c == b'0').count();
    &d[z..]
}

/// Natural order: digit runs compare by value, everything else byte-wise;
/// names equal that way (`9` and `09`) fall back to plain byte order.
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (ab, bb) = (a.as_bytes(), b.as_bytes());
    let (mut i, mut j) = (0, 0);
    while i < ab.len() && j < bb.len() {
        if ab[i].is_ascii_digit() && bb[j].is_ascii_digit() {
            let (si, sj) = (i, j);
            while i < ab.len() && ab[i].is_ascii_digit() {
                i += 1;
            }
            while j < bb.len() && bb[j].is_ascii_digit() {
                j += 1;
            }
            let (da, db) = (&ab[si..i], &bb[sj..j]);
            // Compare values without parsing, so any length works.
            let (va, vb) = (strip_zeros(da), strip_zeros(db));
            let ord = va.len().cmp(&vb.len()).then_with(|| va.cmp(vb));
            if ord != Ordering::Equal {
                return ord;
            }
        } else {
            if ab[i] != bb[j] {
                return ab[i].cmp(&bb[j]);
            }
            i += 1;
            j += 1;
        }
    }
    (ab.len() - i).cmp(&(bb.len() - j)).then_with(|| ab.cmp(bb))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order_compares_digit_runs_as_numbers() {
        let mut names = vec![
            "000010.jpg",
            "000009.jpg",
            "frame10.png",
            "frame9.png",
            "frame09.png",
            "a.png",
            "frame100.png",
            "frame9b.png",
        ];
        names.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            names,
            [
                "000009.jpg",
                "000010.jpg",
                "a.png",
                "frame09.png",
                "frame9.png",
                "frame9b.png",
                "frame10.png",
                "frame100.png",
            ]
        );
        assert_eq!(
            natural_cmp("x99999999999999999999999", "x100000000000000000000000"),
            Ordering::Less
        );
    }
}
