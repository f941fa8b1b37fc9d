//! What the landmark-network examples share (`nn_int_error`,
//! `nn_sensitivity`, `quantise_landmark`): the shared real clips, their
//! frames as full-size working frames, the whole-frame letterbox crop the
//! network sees, and the per-output-channel weight rounding of the
//! quantiser, done in float.

// Each example compiles this module on its own and uses part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use kinogram::pipeline::image::{Downscaler, WorkingFrame};
use kinogram::pipeline::nn::crop::Crop;
use kinogram_hal::{Fps, FrameBuf, FrameSource};
use kinogram_sim::imagedir::ImageDirSource;

/// The frames folder of each shared real clip that exists; a missing one
/// is named on stderr and left out.
pub fn clip_dirs() -> Vec<(&'static str, PathBuf)> {
    let real = kinogram_sim::shared_dir().join("data/real");
    kinogram_sim::REAL_CLIPS
        .iter()
        .filter_map(|&clip| {
            let dir = real.join(clip).join("frames");
            if dir.is_dir() {
                Some((clip, dir))
            } else {
                eprintln!("{clip}: no frames, skipped");
                None
            }
        })
        .collect()
}

/// Calls `f(i, frame)` for the frames `i < end` of the folder `dir` with
/// `i % every == offset` (0-based), each as a working frame of the
/// frame's own size with its RGB plane.
pub fn each_frame(
    dir: &Path,
    every: usize,
    offset: usize,
    end: usize,
    mut f: impl FnMut(usize, &WorkingFrame) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let mut src = ImageDirSource::open(dir, Fps::new(30, 1).expect("fps"))?;
    let fmt = src.format();
    let (w, h) = (fmt.width as usize, fmt.height as usize);
    let down = Downscaler::new(w, h, w, h);
    let mut fb = FrameBuf::new(fmt);
    let mut work = down.new_frame(true);
    let mut i = 0;
    while i < end && src.read_frame(&mut fb)?.is_some() {
        if i % every.max(1) == offset {
            down.downscale_mut(&fb, &mut work);
            f(i, &work)?;
        }
        i += 1;
    }
    Ok(())
}

/// Samples the whole of `frame`, letterboxed, into the network's input
/// `buf` (`CROP × CROP × 3`) and returns the crop.
pub fn letterboxed(frame: &WorkingFrame, buf: &mut [u8]) -> Crop {
    let rgb = frame.rgb.as_ref().expect("working frames carry RGB");
    let crop = Crop::letterbox(rgb.width(), rgb.height());
    crop.sample_mut(rgb, buf);
    crop
}

/// Rounds the weights `w` of a conv with `oc` output channels (laid out
/// as the model stores them: output channel outermost, or innermost for a
/// depthwise conv) to `qmax` steps of each output channel's largest
/// magnitude, in place: the quantiser's rounding, kept in float.
pub fn round_per_channel(w: &mut [f32], oc: usize, depthwise: bool, qmax: f32) {
    let per = w.len() / oc.max(1);
    for o in 0..oc {
        let idx: Vec<usize> = if depthwise {
            (0..per).map(|t| t * oc + o).collect()
        } else {
            (o * per..(o + 1) * per).collect()
        };
        let m = idx.iter().fold(0.0f32, |a, &j| a.max(w[j].abs()));
        if m > 0.0 {
            let s = m / qmax;
            for j in idx {
                w[j] = (w[j] / s).round() * s;
            }
        }
    }
}
