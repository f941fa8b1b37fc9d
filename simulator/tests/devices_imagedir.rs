//! `ImageDirSource`: natural order, colour and grey folders, every error, and
//! the real JPEG frames of the shared data when they are present.

// Test helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use image::{GrayImage, RgbImage};
use kinogram::pipeline::image::luma_of;
use kinogram_hal::{ErrorKind, Fps, FrameBuf, FrameSource, PixelFormat};
use kinogram_sim::imagedir::ImageDirSource;

/// A fresh, empty folder for one test.
fn folder(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("devices_imagedir")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn fps30() -> Fps {
    Fps::new(30, 1).unwrap()
}

/// A 4x3 RGB image whose red channel is `k` everywhere.
fn rgb(k: u8) -> RgbImage {
    RgbImage::from_fn(4, 3, |x, y| image::Rgb([k, (x * 40) as u8, (y * 70) as u8]))
}

#[test]
fn colour_pngs_in_natural_order() {
    let dir = folder("colour");
    // Written out of order, with mixed-case extensions and a stray file.
    for k in [10u8, 9, 2, 1, 100] {
        rgb(k).save(dir.join(format!("f{k}.png"))).unwrap();
    }
    std::fs::rename(dir.join("f2.png"), dir.join("f2.PNG")).unwrap();
    std::fs::write(dir.join("notes.txt"), "not a frame").unwrap();
    std::fs::create_dir(dir.join("sub.png")).unwrap();

    let mut src = ImageDirSource::open(&dir, fps30()).unwrap();
    let names: Vec<String> = src
        .files()
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["f1.png", "f2.PNG", "f9.png", "f10.png", "f100.png"]);
    assert_eq!(src.len(), 5);
    let fmt = src.format();
    assert_eq!(
        (fmt.width, fmt.height, fmt.pixel),
        (4, 3, PixelFormat::LumaRgb8)
    );
    let mut buf = FrameBuf::new(fmt);
    for (i, k) in [1u8, 2, 9, 10, 100].into_iter().enumerate() {
        let info = src.read_frame(&mut buf).unwrap().unwrap();
        assert_eq!(info.index, i as u64);
        assert_eq!(info.timestamp_us, fps30().frame_time_us(i as u64));
        assert_eq!(buf.rgb, rgb(k).into_raw());
        let luma: Vec<u8> = buf
            .rgb
            .chunks_exact(3)
            .map(|p| luma_of(p[0], p[1], p[2]))
            .collect();
        assert_eq!(buf.luma, luma);
    }
    assert!(src.read_frame(&mut buf).unwrap().is_none());
    assert!(src.read_frame(&mut buf).unwrap().is_none());
}

#[test]
fn grey_first_image_gives_gray8() {
    let dir = folder("grey");
    GrayImage::from_fn(3, 2, |x, y| image::Luma([(x + 3 * y) as u8 * 10]))
        .save(dir.join("000001.png"))
        .unwrap();
    // A later colour frame is reduced to luma.
    rgb(50)
        .sub_image_copy(3, 2)
        .save(dir.join("000002.png"))
        .unwrap();
    let mut src = ImageDirSource::open(&dir, fps30()).unwrap();
    assert_eq!(src.format().pixel, PixelFormat::Gray8);
    let mut buf = FrameBuf::new(src.format());
    src.read_frame(&mut buf).unwrap().unwrap();
    assert_eq!(buf.luma, [0, 10, 20, 30, 40, 50]);
    src.read_frame(&mut buf).unwrap().unwrap();
    assert_eq!(buf.luma[0], luma_of(50, 0, 0));
}

trait SubImageCopy {
    fn sub_image_copy(&self, w: u32, h: u32) -> RgbImage;
}

impl SubImageCopy for RgbImage {
    fn sub_image_copy(&self, w: u32, h: u32) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| *self.get_pixel(x, y))
    }
}

#[test]
fn jpegs_decode_with_lowercase_and_uppercase_extensions() {
    let dir = folder("jpeg");
    let img = RgbImage::from_pixel(16, 8, image::Rgb([200, 100, 50]));
    img.save(dir.join("a1.jpg")).unwrap();
    img.save_with_format(dir.join("a2.JPEG"), image::ImageFormat::Jpeg)
        .unwrap();
    let mut src = ImageDirSource::open(&dir, fps30()).unwrap();
    assert_eq!(src.len(), 2);
    let mut buf = FrameBuf::new(src.format());
    for _ in 0..2 {
        src.read_frame(&mut buf).unwrap().unwrap();
        for p in buf.rgb.chunks_exact(3) {
            assert!(p[0].abs_diff(200) <= 4 && p[1].abs_diff(100) <= 4 && p[2].abs_diff(50) <= 4);
        }
    }
}

#[test]
fn missing_folder() {
    let e = ImageDirSource::open(Path::new("/nonexistent/frames"), fps30()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "/nonexistent/frames: no such file or directory"
    );
}

#[test]
fn not_a_folder() {
    let dir = folder("file");
    let file = dir.join("clip.png");
    rgb(1).save(&file).unwrap();
    let e = ImageDirSource::open(&file, fps30()).unwrap_err();
    assert_eq!(e.to_string(), format!("{}: not a folder", file.display()));
}

#[test]
fn no_images() {
    let dir = folder("empty");
    std::fs::write(dir.join("readme.txt"), "x").unwrap();
    let e = ImageDirSource::open(&dir, fps30()).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}: no images in the folder (expected *.png, *.jpg or *.jpeg files)",
            dir.display()
        )
    );
    assert_eq!(e.kind, ErrorKind::Format);
}

#[test]
fn size_mismatch_names_the_file() {
    let dir = folder("sizes");
    RgbImage::new(320, 240)
        .save(dir.join("000011.png"))
        .unwrap();
    RgbImage::new(320, 200)
        .save(dir.join("000012.jpg"))
        .unwrap();
    let mut src = ImageDirSource::open(&dir, fps30()).unwrap();
    let mut buf = FrameBuf::new(src.format());
    src.read_frame(&mut buf).unwrap().unwrap();
    let e = src.read_frame(&mut buf).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}: size 320x200 differs from the first frame's 320x240",
            dir.join("000012.jpg").display()
        )
    );
}

#[test]
fn undecodable_file() {
    let dir = folder("broken");
    rgb(1).save(dir.join("1.png")).unwrap();
    std::fs::write(dir.join("2.png"), b"\x89PNG\r\n\x1a\nnot really").unwrap();
    let mut src = ImageDirSource::open(&dir, fps30()).unwrap();
    let mut buf = FrameBuf::new(src.format());
    src.read_frame(&mut buf).unwrap().unwrap();
    let e = src.read_frame(&mut buf).unwrap_err();
    let text = e.to_string();
    assert!(
        text.starts_with(&format!(
            "{}: cannot decode image: ",
            dir.join("2.png").display()
        )),
        "{text}"
    );
    assert!(!text.contains('\n'));

    // A broken first image fails at open.
    let dir = folder("broken_first");
    std::fs::write(dir.join("1.jpg"), b"garbage").unwrap();
    let e = ImageDirSource::open(&dir, fps30()).unwrap_err();
    assert!(e.to_string().contains("1.jpg: cannot decode image"), "{e}");
}

/// The shared real clip (read-only; skipped where the data is absent).
#[test]
fn real_bicep_curl_frames() {
    let dir = kinogram_sim::shared_dir().join("data/real/bicep_curl/frames");
    if !dir.is_dir() {
        eprintln!("skipped: {} is not present", dir.display());
        return;
    }
    let mut src = ImageDirSource::open(&dir, fps30()).unwrap();
    let fmt = src.format();
    assert_eq!(
        (fmt.width, fmt.height, fmt.pixel),
        (320, 180, PixelFormat::LumaRgb8)
    );
    let mut buf = FrameBuf::new(fmt);
    let mut n = 0u64;
    let mut last_ts = 0;
    while let Some(info) = src.read_frame(&mut buf).unwrap() {
        assert_eq!(info.index, n);
        assert!(n == 0 || info.timestamp_us > last_ts);
        last_ts = info.timestamp_us;
        n += 1;
        // Real footage: neither blank nor saturated.
        let mean = buf.luma.iter().map(|&v| u64::from(v)).sum::<u64>() / buf.luma.len() as u64;
        assert!((20..235).contains(&mean), "frame {n}: mean luma {mean}");
    }
    assert_eq!(n, src.len() as u64);
    assert_eq!(n, 67);
    assert_eq!(last_ts, fps30().frame_time_us(66));
}
