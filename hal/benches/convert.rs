//! Camera buffer conversion at 640×480: YUYV to luma + RGB and to luma,
//! NV12 to luma + RGB, and an MJPEG frame (quality 85, from the `image` encoder, its
//! Huffman tables stripped as UVC cameras send it) to luma + RGB and to
//! luma only.

#![allow(clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion};
use kinogram_hal::linux::v4l2_convert::{Converter, Fourcc, Layout};
use kinogram_hal::{Fps, FrameBuf, FrameFormat, PixelFormat};

const W: u32 = 640;
const H: u32 = 480;

fn buf(pixel: PixelFormat) -> FrameBuf {
    FrameBuf::new(FrameFormat {
        width: W,
        height: H,
        pixel,
        fps: Fps { num: 30, den: 1 },
    })
}

fn pattern(n: usize) -> Vec<u8> {
    (0..n).map(|i| (i * 7 + i / 640) as u8).collect()
}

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

fn bench(c: &mut Criterion) {
    let (w, h) = (W as usize, H as usize);
    let mut g = c.benchmark_group("convert_640x480");
    let yuyv = pattern(2 * w * h);
    let mut conv = Converter::new(Layout::packed(Fourcc::Yuyv, W, H), true).unwrap();
    let mut dst = buf(PixelFormat::LumaRgb8);
    g.bench_function("yuyv_rgb", |b| {
        b.iter(|| conv.convert(&yuyv, &mut dst).unwrap())
    });
    let mut conv = Converter::new(Layout::packed(Fourcc::Yuyv, W, H), false).unwrap();
    let mut grey = buf(PixelFormat::Gray8);
    g.bench_function("yuyv_luma", |b| {
        b.iter(|| conv.convert(&yuyv, &mut grey).unwrap())
    });
    let nv12 = pattern(w * h * 3 / 2);
    let mut conv = Converter::new(Layout::packed(Fourcc::Nv12, W, H), true).unwrap();
    g.bench_function("nv12_rgb", |b| {
        b.iter(|| conv.convert(&nv12, &mut dst).unwrap())
    });
    let img = image::RgbImage::from_fn(W, H, |x, y| {
        image::Rgb([(x / 3) as u8, (y / 2) as u8, ((x + y) / 5) as u8])
    });
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 85)
        .encode_image(&img)
        .unwrap();
    let mjpg = strip_dht(&jpeg);
    let mut conv = Converter::new(Layout::packed(Fourcc::Mjpeg, W, H), true).unwrap();
    g.bench_function("mjpeg_rgb", |b| {
        b.iter(|| conv.convert(&mjpg, &mut dst).unwrap())
    });
    let mut conv = Converter::new(Layout::packed(Fourcc::Mjpeg, W, H), false).unwrap();
    g.bench_function("mjpeg_luma", |b| {
        b.iter(|| conv.convert(&mjpg, &mut grey).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
