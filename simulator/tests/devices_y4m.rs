//! `Y4mSource`: round trips with `Y4mWriter`, ffmpeg-style limited-range
//! streams, and every malformed-stream error.

// Test helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::io::Cursor;
use std::path::Path;

use kinogram::pipeline::image::luma_of;
use kinogram_hal::{ErrorKind, Fps, FrameBuf, FrameFormat, FrameSource, PixelFormat};
use kinogram_sim::y4m::{Chroma, ColorRange, ColorSpace, Y4mSource, Y4mWriter};
use kinogram_sim::SimError;

fn source(bytes: Vec<u8>) -> Result<Y4mSource, SimError> {
    Y4mSource::from_reader(Box::new(Cursor::new(bytes)), "clip.y4m")
}

fn open_err(bytes: &[u8]) -> String {
    source(bytes.to_vec()).unwrap_err().to_string()
}

/// Reads frames until the stream ends or fails; returns the error text.
fn read_err(bytes: Vec<u8>) -> (usize, SimError) {
    let mut src = source(bytes).unwrap();
    let mut buf = FrameBuf::new(src.format());
    let mut n = 0;
    loop {
        match src.read_frame(&mut buf) {
            Ok(Some(_)) => n += 1,
            Ok(None) => panic!("stream ended cleanly after {n} frames"),
            Err(e) => return (n, e),
        }
    }
}

/// A smooth, colourful test picture that changes with `t`.
fn picture(w: u32, h: u32, t: u32) -> FrameBuf {
    let mut f = FrameBuf::new(FrameFormat {
        width: w,
        height: h,
        pixel: PixelFormat::LumaRgb8,
        fps: Fps::new(25, 1).unwrap(),
    });
    for y in 0..h {
        for x in 0..w {
            let i = 3 * (y * w + x) as usize;
            // Slopes of a few levels per pixel, like real footage.
            f.rgb[i] = (30 + x * 8 + t * 7).min(255) as u8;
            f.rgb[i + 1] = (40 + y * 6 + x).min(255) as u8;
            f.rgb[i + 2] = (200u32.saturating_sub(x * 3 + y * 5 + t)) as u8;
        }
    }
    for (l, p) in f.luma.iter_mut().zip(f.rgb.chunks_exact(3)) {
        *l = luma_of(p[0], p[1], p[2]);
    }
    f
}

/// Writes three frames with `chroma`, reads them back: luma must be exact,
/// RGB within `inner` inside the frame and `border` on its outermost pixels
/// (where 4:2:0 chroma can only be extrapolated).
fn round_trip(chroma: Chroma, w: u32, h: u32, inner: u8, border: u8) {
    let fps = Fps::new(30000, 1001).unwrap();
    let frames: Vec<FrameBuf> = (0..3).map(|t| picture(w, h, t)).collect();
    let mut wr = Y4mWriter::new(Vec::new(), w, h, fps, chroma).unwrap();
    for f in &frames {
        wr.write_frame(f).unwrap();
    }
    let bytes = wr.finish().unwrap();
    let mut src = source(bytes).unwrap();
    let fmt = src.format();
    assert_eq!((fmt.width, fmt.height, fmt.fps), (w, h, fps));
    let mono = chroma == Chroma::Mono;
    assert_eq!(
        fmt.pixel,
        if mono {
            PixelFormat::Gray8
        } else {
            PixelFormat::LumaRgb8
        }
    );
    let mut buf = FrameBuf::new(fmt);
    for (k, f) in frames.iter().enumerate() {
        let info = src.read_frame(&mut buf).unwrap().unwrap();
        assert_eq!(info.index, k as u64);
        assert_eq!(info.timestamp_us, fps.frame_time_us(k as u64));
        assert_eq!(buf.luma, f.luma, "{chroma:?} frame {k}: luma is exact");
        if mono {
            continue;
        }
        for y in 0..h {
            for x in 0..w {
                let edge = x == 0 || y == 0 || x == w - 1 || y == h - 1;
                let limit = if edge { border } else { inner };
                let i = 3 * (y * w + x) as usize;
                for c in i..i + 3 {
                    let d = buf.rgb[c].abs_diff(f.rgb[c]);
                    assert!(
                        d <= limit,
                        "{chroma:?} {w}x{h} frame {k} ({x}, {y}): RGB off by {d}"
                    );
                }
            }
        }
    }
    assert!(src.read_frame(&mut buf).unwrap().is_none());
}

#[test]
fn round_trip_c444_is_near_exact() {
    round_trip(Chroma::C444, 16, 12, 3, 3);
}

#[test]
fn round_trip_c420_within_tolerance() {
    round_trip(Chroma::C420, 16, 12, 3, 10);
}

#[test]
fn round_trip_c420_odd_size() {
    round_trip(Chroma::C420, 7, 5, 3, 10);
}

#[test]
fn round_trip_mono_luma_exact() {
    round_trip(Chroma::Mono, 9, 4, 0, 0);
}

#[test]
fn uniform_colour_survives_420_exactly_enough() {
    let fps = Fps::new(25, 1).unwrap();
    let mut f = picture(8, 8, 0);
    for p in f.rgb.chunks_exact_mut(3) {
        p.copy_from_slice(&[200, 30, 90]);
    }
    for l in f.luma.iter_mut() {
        *l = luma_of(200, 30, 90);
    }
    let mut wr = Y4mWriter::new(Vec::new(), 8, 8, fps, Chroma::C420).unwrap();
    wr.write_frame(&f).unwrap();
    let mut src = source(wr.finish().unwrap()).unwrap();
    let mut buf = FrameBuf::new(src.format());
    src.read_frame(&mut buf).unwrap().unwrap();
    for p in buf.rgb.chunks_exact(3) {
        for (a, b) in p.iter().zip([200u8, 30, 90]) {
            assert!(a.abs_diff(b) <= 3, "{p:?}");
        }
    }
}

/// The header ffmpeg writes for the shared clips.
const FFMPEG_HEADER: &[u8] =
    b"YUV4MPEG2 W180 H320 F30:1 Ip A1:1 C420mpeg2 XYSCSS=420MPEG2 XCOLORRANGE=LIMITED\n";

#[test]
fn ffmpeg_limited_range_stream() {
    let (w, h) = (180usize, 320usize);
    let mut bytes = FFMPEG_HEADER.to_vec();
    // Frame 0: black (Y 16) with neutral chroma; frame 1: white (Y 235);
    // frame 2: limited-range pure red (Y 81, Cb 90, Cr 240), with a
    // parameterised FRAME header.
    for (tag, y, cb, cr) in [
        (&b"FRAME\n"[..], 16u8, 128u8, 128u8),
        (b"FRAME\n", 235, 128, 128),
        (b"FRAME Ixyz\n", 81, 90, 240),
    ] {
        bytes.extend_from_slice(tag);
        bytes.extend(std::iter::repeat_n(y, w * h));
        bytes.extend(std::iter::repeat_n(cb, w.div_ceil(2) * h.div_ceil(2)));
        bytes.extend(std::iter::repeat_n(cr, w.div_ceil(2) * h.div_ceil(2)));
    }
    let mut src = source(bytes).unwrap();
    let header = *src.header();
    assert_eq!(header.color_space, ColorSpace::C420Mpeg2);
    assert_eq!(header.range, ColorRange::Limited);
    assert_eq!(src.position(), FFMPEG_HEADER.len() as u64);
    let fmt = src.format();
    assert_eq!(
        fmt,
        FrameFormat {
            width: 180,
            height: 320,
            pixel: PixelFormat::LumaRgb8,
            fps: Fps::new(30, 1).unwrap(),
        }
    );
    let mut buf = FrameBuf::new(fmt);
    let a = src.read_frame(&mut buf).unwrap().unwrap();
    assert_eq!((a.index, a.timestamp_us), (0, 0));
    assert!(buf.luma.iter().all(|&v| v == 0));
    assert!(buf.rgb.iter().all(|&v| v == 0));
    let b = src.read_frame(&mut buf).unwrap().unwrap();
    assert_eq!((b.index, b.timestamp_us), (1, 33_333));
    assert!(buf.luma.iter().all(|&v| v == 255));
    assert!(buf.rgb.iter().all(|&v| v == 255));
    let c = src.read_frame(&mut buf).unwrap().unwrap();
    assert_eq!(c.index, 2);
    // (81 - 16) * 255 / 219 = 75.7 -> 76 (luma_of(255, 0, 0) is 77).
    assert!(buf.luma.iter().all(|&v| v == 76));
    for p in buf.rgb.chunks_exact(3) {
        assert!(p[0] >= 252 && p[1] <= 3 && p[2] <= 3, "{p:?}");
    }
    assert!(src.read_frame(&mut buf).unwrap().is_none());
    let frame = w * h * 3 / 2;
    assert_eq!(
        src.position(),
        (FFMPEG_HEADER.len() + 6 + frame + 6 + frame + 11 + frame) as u64
    );
}

#[test]
fn c422_and_cmono_into_colour_buffer() {
    let mut bytes = b"YUV4MPEG2 W3 H2 F1:1 C422 XCOLORRANGE=FULL\nFRAME\n".to_vec();
    bytes.extend_from_slice(&[100; 6]);
    bytes.extend_from_slice(&[128; 4]);
    bytes.extend_from_slice(&[128; 4]);
    let mut src = source(bytes).unwrap();
    let mut buf = FrameBuf::new(src.format());
    src.read_frame(&mut buf).unwrap().unwrap();
    assert_eq!(buf.rgb, vec![100; 18]);

    // A grey stream read into a colour buffer gives grey RGB.
    let mut bytes = b"YUV4MPEG2 W2 H1 F1:1 Cmono\nFRAME\n".to_vec();
    bytes.extend_from_slice(&[16, 235]);
    let mut src = source(bytes).unwrap();
    let mut buf = FrameBuf::new(FrameFormat {
        pixel: PixelFormat::LumaRgb8,
        ..src.format()
    });
    src.read_frame(&mut buf).unwrap().unwrap();
    assert_eq!(buf.luma, [0, 255]);
    assert_eq!(buf.rgb, [0, 0, 0, 255, 255, 255]);
}

#[test]
fn colour_stream_into_grey_buffer_fills_luma_only() {
    let mut bytes = b"YUV4MPEG2 W2 H2 F1:1 C444 XCOLORRANGE=FULL\nFRAME\n".to_vec();
    bytes.extend_from_slice(&[1, 2, 3, 4]);
    bytes.extend_from_slice(&[128; 8]);
    let mut src = source(bytes).unwrap();
    let mut buf = FrameBuf::new(FrameFormat {
        pixel: PixelFormat::Gray8,
        ..src.format()
    });
    src.read_frame(&mut buf).unwrap().unwrap();
    assert_eq!(buf.luma, [1, 2, 3, 4]);
}

#[test]
fn wrong_buffer_size_is_an_error() {
    let mut bytes = b"YUV4MPEG2 W2 H2 F1:1 Cmono\nFRAME\n".to_vec();
    bytes.extend_from_slice(&[0; 4]);
    let mut src = source(bytes).unwrap();
    let mut buf = FrameBuf::new(FrameFormat {
        width: 3,
        ..src.format()
    });
    let e = src.read_frame(&mut buf).unwrap_err();
    assert_eq!(
        e.to_string(),
        "clip.y4m: frame buffer is 3x2, the stream's frames are 2x2"
    );
}

#[test]
fn zero_frames_first_read_is_none() {
    let mut src = source(b"YUV4MPEG2 W4 H4 F25:1\n".to_vec()).unwrap();
    let mut buf = FrameBuf::new(src.format());
    assert_eq!(src.read_frame(&mut buf).unwrap(), None);
    assert_eq!(src.read_frame(&mut buf).unwrap(), None);
}

#[test]
fn bad_magic() {
    assert_eq!(
        open_err(b"RIFF\x00\x00\x00\x00WAVEfmt "),
        "clip.y4m: byte 0: not a Y4M stream (expected 'YUV4MPEG2 ')"
    );
    assert_eq!(
        open_err(b""),
        "clip.y4m: byte 0: not a Y4M stream (expected 'YUV4MPEG2 ') (the input is empty)"
    );
    assert_eq!(
        open_err(b"YUV4MPEG2"),
        "clip.y4m: byte 0: not a Y4M stream (expected 'YUV4MPEG2 ')"
    );
    let e = source(b"YUV4MPEG W4\n".to_vec()).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Format);
}

#[test]
fn header_errors_name_the_byte() {
    assert_eq!(
        open_err(b"YUV4MPEG2 Wx H2 F25:1\n"),
        "clip.y4m: byte 10: bad width 'Wx' (expected W1 to W16384)"
    );
    assert_eq!(
        open_err(b"YUV4MPEG2 W0 H2 F25:1\n"),
        "clip.y4m: byte 10: bad width 'W0' (expected W1 to W16384)"
    );
    assert_eq!(
        open_err(b"YUV4MPEG2 H2 F25:1\n"),
        "clip.y4m: byte 18: missing width (expected a 'W' parameter in the header)"
    );
    assert_eq!(
        open_err(b"YUV4MPEG2 W2 F25:1\n"),
        "clip.y4m: byte 18: missing height (expected a 'H' parameter in the header)"
    );
    assert_eq!(
        open_err(b"YUV4MPEG2 W2 H2 F25\n"),
        "clip.y4m: byte 16: bad frame rate 'F25' (expected F<num>:<den>, both above 0)"
    );
    assert_eq!(
        open_err(b"YUV4MPEG2 W2 H2 F0:1\n"),
        "clip.y4m: byte 16: bad frame rate 'F0:1' (expected F<num>:<den>, both above 0)"
    );
    assert_eq!(
        open_err(b"YUV4MPEG2 W2 H2 F25:1 C420p10 XCOLORRANGE=FULL\n"),
        "clip.y4m: byte 22: unsupported colour space 'C420p10' (expected C420jpeg, \
         C420paldv, C420mpeg2, C420, C422, C444 or Cmono; 8-bit only)"
    );
    assert_eq!(
        open_err(b"YUV4MPEG2 W2 H2 F25:1"),
        "clip.y4m: byte 21: truncated stream header (expected '\\n' ending it)"
    );
    let mut long = b"YUV4MPEG2 W2 H2 F25:1 X".to_vec();
    long.extend(std::iter::repeat_n(b'a', 5000));
    assert_eq!(
        open_err(&long),
        "clip.y4m: byte 4106: stream header too long (expected '\\n' within 4096 bytes)"
    );
}

/// A 4x2 C444 stream (24 bytes of pixels per frame) with `frames` frames.
fn c444(frames: usize) -> Vec<u8> {
    let mut bytes = b"YUV4MPEG2 W4 H2 F25:1 C444\n".to_vec(); // 27 bytes
    for k in 0..frames {
        bytes.extend_from_slice(b"FRAME\n");
        bytes.extend(std::iter::repeat_n(k as u8, 24));
    }
    bytes
}

#[test]
fn truncated_last_frame_names_offset_and_counts() {
    let mut bytes = c444(3);
    bytes.truncate(bytes.len() - 14);
    let (n, e) = read_err(bytes);
    assert_eq!(n, 2);
    // Frame 2's pixels start at 27 + 2 * 30 + 6 = 93.
    assert_eq!(
        e.to_string(),
        "clip.y4m: byte 93: truncated frame 2: expected 24 bytes of pixel data, got 10"
    );
    assert_eq!(e.kind, ErrorKind::Format);
}

#[test]
fn errors_are_sticky() {
    let mut bytes = c444(2);
    bytes.truncate(bytes.len() - 1);
    let mut src = source(bytes).unwrap();
    let mut buf = FrameBuf::new(src.format());
    src.read_frame(&mut buf).unwrap().unwrap();
    let first = src.read_frame(&mut buf).unwrap_err();
    assert_eq!(src.read_frame(&mut buf).unwrap_err(), first);
}

#[test]
fn truncated_frame_header() {
    let mut bytes = c444(1);
    bytes.extend_from_slice(b"FRA");
    let (n, e) = read_err(bytes);
    assert_eq!(n, 1);
    assert_eq!(
        e.to_string(),
        "clip.y4m: byte 60: truncated frame header of frame 1 (expected 'FRAME')"
    );

    let mut bytes = c444(1);
    bytes.extend_from_slice(b"FRAME Ip");
    let (_, e) = read_err(bytes);
    assert_eq!(
        e.to_string(),
        "clip.y4m: byte 65: truncated frame header of frame 1 (expected '\\n' ending it)"
    );

    let mut bytes = c444(1);
    bytes.extend_from_slice(b"FRAME");
    let (_, e) = read_err(bytes);
    assert_eq!(
        e.to_string(),
        "clip.y4m: byte 62: truncated frame header of frame 1 (expected '\\n' ending it)"
    );
}

#[test]
fn garbage_instead_of_frame_header() {
    let mut bytes = c444(1);
    bytes.extend_from_slice(b"JUNK!\n");
    let (n, e) = read_err(bytes);
    assert_eq!(n, 1);
    assert_eq!(
        e.to_string(),
        "clip.y4m: byte 57: frame 1: expected 'FRAME', found 'JUNK!'"
    );

    let mut bytes = c444(1);
    bytes.extend_from_slice(b"FRAMEX\n");
    let (_, e) = read_err(bytes);
    assert_eq!(
        e.to_string(),
        "clip.y4m: byte 62: frame 1: expected '\\n' or ' ' after 'FRAME', found 'X'"
    );

    // A frame too long: its extra bytes are read as the next frame header.
    let mut bytes = c444(1);
    bytes.insert(40, 0);
    let (_, e) = read_err(bytes);
    assert!(
        e.to_string()
            .starts_with("clip.y4m: byte 57: frame 1: expected 'FRAME', found '"),
        "{e}"
    );
}

#[test]
fn open_missing_file_names_it() {
    let e = Y4mSource::open(Path::new("/nonexistent/clip.y4m")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "/nonexistent/clip.y4m: no such file or directory"
    );
    assert_eq!(e.kind, ErrorKind::Disconnected);
}

#[test]
fn open_reads_a_file() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("devices_y4m");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("three.y4m");
    let fps = Fps::new(25, 1).unwrap();
    let fmt = FrameFormat {
        width: 4,
        height: 2,
        pixel: PixelFormat::Gray8,
        fps,
    };
    let mut wr = Y4mWriter::new(Vec::new(), 4, 2, fps, Chroma::Mono).unwrap();
    let mut f = FrameBuf::new(fmt);
    for k in 0..3 {
        f.luma.fill(k);
        wr.write_frame(&f).unwrap();
    }
    std::fs::write(&path, wr.finish().unwrap()).unwrap();
    let mut src = Y4mSource::open(&path).unwrap();
    assert_eq!(src.name(), path.display().to_string());
    let mut buf = FrameBuf::new(src.format());
    let mut n = 0;
    while let Some(info) = src.read_frame(&mut buf).unwrap() {
        assert_eq!(buf.luma, [info.index as u8; 8]);
        n += 1;
    }
    assert_eq!(n, 3);
    let e = Y4mSource::open(&dir).unwrap_err();
    assert!(
        e.to_string().ends_with("is a folder, not a Y4M file"),
        "{e}"
    );
}

/// Set in the child process of `dash_reads_standard_input`.
const STDIN_CHILD: &str = "KINOGRAM_TEST_Y4M_STDIN_CHILD";

/// `open("-")` reads stdin: the test re-runs itself as a child process with
/// a Y4M stream piped into its standard input.
#[test]
fn dash_reads_standard_input() {
    if std::env::var_os(STDIN_CHILD).is_some() {
        let mut src = Y4mSource::open(Path::new("-")).unwrap();
        assert_eq!(src.name(), "stdin");
        let mut buf = FrameBuf::new(src.format());
        let mut n = 0;
        while src.read_frame(&mut buf).unwrap().is_some() {
            n += 1;
        }
        println!("child read {n} frames");
        return;
    }
    use std::io::Write;
    use std::process::{Command, Stdio};
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "dash_reads_standard_input", "--nocapture"])
        .env(STDIN_CHILD, "1")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(&c444(4)).unwrap();
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "child failed: {stdout}");
    assert!(stdout.contains("child read 4 frames"), "{stdout}");
}

/// Encodes RGB as ffmpeg does for the shared clips: limited-range BT.601,
/// `C420mpeg2` (chroma co-sited with even columns, centred vertically).
fn encode_limited_420mpeg2(w: usize, h: usize, rgb: &[u8], out: &mut Vec<u8>) {
    let px = |x: usize, y: usize| {
        let i = 3 * (y.min(h - 1) * w + x.min(w - 1));
        (
            f64::from(rgb[i]),
            f64::from(rgb[i + 1]),
            f64::from(rgb[i + 2]),
        )
    };
    out.extend_from_slice(b"FRAME\n");
    for y in 0..h {
        for x in 0..w {
            let (r, g, b) = px(x, y);
            out.push((16.0 + (65.481 * r + 128.553 * g + 24.966 * b) / 255.0).round() as u8);
        }
    }
    for plane in 0..2 {
        for cy in 0..h.div_ceil(2) {
            for cx in 0..w.div_ceil(2) {
                let mut acc = 0.0;
                for (dx, wx) in [(-1i64, 0.25), (0, 0.5), (1, 0.25)] {
                    for dy in 0..2 {
                        let x = (2 * cx as i64 + dx).max(0) as usize;
                        let (r, g, b) = px(x, 2 * cy + dy);
                        let c = if plane == 0 {
                            (-37.797 * r - 74.203 * g + 112.0 * b) / 255.0
                        } else {
                            (112.0 * r - 93.786 * g - 18.214 * b) / 255.0
                        };
                        acc += wx * 0.5 * c;
                    }
                }
                out.push((128.0 + acc).round().clamp(0.0, 255.0) as u8);
            }
        }
    }
}

/// Real footage through the ffmpeg-style limited-range path: the shared
/// bicep-curl JPEGs, encoded as `kinogram-sim run -` would receive them from
/// `ffmpeg -f yuv4mpegpipe`, read back close to the originals.
#[test]
fn real_frames_through_limited_range_420mpeg2() {
    let dir = kinogram_sim::shared_dir().join("data/real/bicep_curl/frames");
    if !dir.is_dir() {
        eprintln!("skipped: {} is not present", dir.display());
        return;
    }
    let mut bytes =
        b"YUV4MPEG2 W320 H180 F30:1 Ip A1:1 C420mpeg2 XYSCSS=420MPEG2 XCOLORRANGE=LIMITED\n"
            .to_vec();
    let mut originals = Vec::new();
    for k in [0, 20, 40] {
        let img = image::open(dir.join(format!("{k:06}.jpg")))
            .unwrap()
            .into_rgb8();
        encode_limited_420mpeg2(320, 180, img.as_raw(), &mut bytes);
        originals.push(img.into_raw());
    }
    let mut src = source(bytes).unwrap();
    let mut buf = FrameBuf::new(src.format());
    for orig in &originals {
        src.read_frame(&mut buf).unwrap().unwrap();
        let diffs: Vec<u32> = buf
            .rgb
            .iter()
            .zip(orig)
            .map(|(a, b)| u32::from(a.abs_diff(*b)))
            .collect();
        let mean = f64::from(diffs.iter().sum::<u32>()) / diffs.len() as f64;
        assert!(mean < 1.0, "mean RGB error {mean}");
        let luma_err = buf
            .luma
            .iter()
            .zip(orig.chunks_exact(3))
            .map(|(&l, p)| l.abs_diff(luma_of(p[0], p[1], p[2])))
            .max()
            .unwrap();
        assert!(luma_err <= 2, "luma off by {luma_err}");
    }
    assert!(src.read_frame(&mut buf).unwrap().is_none());
}
