//! `kinogram-sim flow A.png B.png --out F.flo [--bench N]`: runs the
//! pipeline's optical flow ([`kinogram::pipeline::flow`]) on two image files,
//! writes the dense per-pixel field as a Middlebury `.flo` file and, on
//! request, times the estimator (file I/O excluded) so that it can be compared
//! with other implementations (`bench/flow_vs_opencv.sh`).

use std::fs;
use std::path::Path;
use std::time::Instant;

use kinogram::pipeline::flow::{FlowEstimator, FlowField, FlowParams};
use kinogram::pipeline::fx::Flow;
use kinogram::pipeline::image::GrayView;

use crate::SimError;

/// The magic number at the start of a Middlebury `.flo` file (202021.25).
pub const FLO_MAGIC: f32 = 202_021.25;

/// An 8-bit grey image: `(width, height, pixels)`.
pub type Luma = (usize, usize, Vec<u8>);

/// Loads an image file and converts it to 8-bit luma.
pub fn load_luma(path: &Path) -> Result<Luma, SimError> {
    let name = path.display();
    let bytes = fs::read(path).map_err(|e| SimError::io(&name, &e))?;
    let img = image::load_from_memory(&bytes)
        .map_err(|e| SimError::format(&name, format!("not a decodable image ({e})")))?;
    let g = img.into_luma8();
    let (w, h) = (g.width() as usize, g.height() as usize);
    Ok((w, h, g.into_raw()))
}

/// A read `.flo` file: `(width, height, [(u, v)] row-major)`.
pub type FloFile = (usize, usize, Vec<(f32, f32)>);

/// Reads a Middlebury `.flo` file.
pub fn read_flo(path: &Path) -> Result<FloFile, SimError> {
    let name = path.display();
    let b = fs::read(path).map_err(|e| SimError::io(&name, &e))?;
    let word = |i: usize| -> Option<[u8; 4]> { b.get(4 * i..4 * i + 4)?.try_into().ok() };
    let bad = || SimError::format(&name, "not a Middlebury .flo file");
    let magic = f32::from_le_bytes(word(0).ok_or_else(bad)?);
    if magic != FLO_MAGIC {
        return Err(bad());
    }
    let w = usize::try_from(i32::from_le_bytes(word(1).ok_or_else(bad)?)).map_err(|_| bad())?;
    let h = usize::try_from(i32::from_le_bytes(word(2).ok_or_else(bad)?)).map_err(|_| bad())?;
    if b.len() != 12 + 8 * w * h {
        return Err(SimError::format(
            &name,
            format!("{w}x{h} .flo file has {} bytes", b.len()),
        ));
    }
    let f = |i: usize| f32::from_le_bytes(word(i).unwrap_or([0; 4]));
    Ok((
        w,
        h,
        (0..w * h).map(|k| (f(3 + 2 * k), f(4 + 2 * k))).collect(),
    ))
}

/// Writes `vectors` (row-major, `width * height`) as a Middlebury `.flo` file.
pub fn write_flo(
    path: &Path,
    width: usize,
    height: usize,
    vectors: &[Flow],
) -> Result<(), SimError> {
    let name = path.display();
    let dim = |d: usize| {
        i32::try_from(d).map_err(|_| SimError::format(&name, "image too large for .flo"))
    };
    let mut b = Vec::with_capacity(12 + 8 * vectors.len());
    b.extend_from_slice(&FLO_MAGIC.to_le_bytes());
    b.extend_from_slice(&dim(width)?.to_le_bytes());
    b.extend_from_slice(&dim(height)?.to_le_bytes());
    for v in vectors {
        let (u, v) = v.to_f32();
        b.extend_from_slice(&u.to_le_bytes());
        b.extend_from_slice(&v.to_le_bytes());
    }
    fs::write(path, b).map_err(|e| SimError::io(&name, &e))
}

/// Loads the pair `a`, `b` and checks that they have the same size.
pub fn load_pair(a: &Path, b: &Path) -> Result<(Luma, Luma), SimError> {
    let la = load_luma(a)?;
    let lb = load_luma(b)?;
    if (la.0, la.1) != (lb.0, lb.1) {
        return Err(SimError::format(
            b.display(),
            format!(
                "is {}x{}, but {} is {}x{}",
                lb.0,
                lb.1,
                a.display(),
                la.0,
                la.1
            ),
        ));
    }
    Ok((la, lb))
}

/// Estimates the per-pixel flow from `a` to `b` with the default parameters.
pub fn dense_flow(a: &Luma, b: &Luma, params: FlowParams) -> Vec<Flow> {
    let (w, h) = (a.0, a.1);
    let mut est = FlowEstimator::new(w, h, params);
    let mut field = est.new_field();
    let mut dense = vec![Flow::ZERO; w * h];
    run_once(&mut est, a, b, &mut field, &mut dense);
    dense
}

fn run_once(
    est: &mut FlowEstimator,
    a: &Luma,
    b: &Luma,
    field: &mut FlowField,
    dense: &mut [Flow],
) {
    let va = GrayView {
        width: a.0,
        height: a.1,
        data: &a.2,
    };
    let vb = GrayView {
        width: b.0,
        height: b.1,
        data: &b.2,
    };
    // Sizes were checked by `load_pair`, and the field and buffer come from
    // this estimator, so neither call can refuse.
    let ok = est.estimate_mut(va, vb, field).is_ok() && field.write_dense(a.0, a.1, dense).is_ok();
    debug_assert!(ok, "flow buffers were planned for this pair");
}

/// The `flow` command: estimates the flow from `a` to `b`, writes the dense
/// field to `out` (Middlebury `.flo`) if given and, with `bench = Some(n)`,
/// times `n` estimations (grid plus dense field, I/O excluded, after three
/// warm-up runs). Returns a report whose last line, when benchmarking, is
/// `median_ms: X`.
pub fn flow_command(
    a: &Path,
    b: &Path,
    out: Option<&Path>,
    bench: Option<usize>,
) -> Result<String, SimError> {
    let (la, lb) = load_pair(a, b)?;
    let (w, h) = (la.0, la.1);
    let mut est = FlowEstimator::new(w, h, FlowParams::default());
    let mut field = est.new_field();
    let mut dense = vec![Flow::ZERO; w * h];
    run_once(&mut est, &la, &lb, &mut field, &mut dense);
    let mut report = format!(
        "flow {} -> {}: {w}x{h}, grid {}x{} every {} px, {} pyramid levels\n",
        a.display(),
        b.display(),
        field.cols(),
        field.rows(),
        field.spacing(),
        est.level_count()
    );
    if let Some(path) = out {
        write_flo(path, w, h, &dense)?;
        report += &format!("wrote {}\n", path.display());
    }
    if let Some(n) = bench {
        let n = n.max(1);
        for _ in 0..3 {
            run_once(&mut est, &la, &lb, &mut field, &mut dense);
        }
        let va = GrayView {
            width: w,
            height: h,
            data: &la.2,
        };
        let vb = GrayView {
            width: w,
            height: h,
            data: &lb.2,
        };
        let mut grid = Vec::with_capacity(n);
        let mut times = Vec::with_capacity(n);
        for _ in 0..n {
            let t0 = Instant::now();
            let ok = est.estimate_mut(va, vb, &mut field).is_ok();
            let t1 = Instant::now();
            let ok = ok && field.write_dense(w, h, &mut dense).is_ok();
            let t2 = Instant::now();
            debug_assert!(ok, "flow buffers were planned for this pair");
            grid.push((t1 - t0).as_secs_f64() * 1e3);
            times.push((t2 - t0).as_secs_f64() * 1e3);
        }
        grid.sort_by(f64::total_cmp);
        times.sort_by(f64::total_cmp);
        let pick = |v: &[f64], q: usize| v[(v.len() - 1) * q / 100];
        report += &format!(
            "runs: {n} (grid + dense field; the grid alone: median {:.3} ms)\n\
             p10_ms: {:.3}\np90_ms: {:.3}\nmin_ms: {:.3}\nmedian_ms: {:.3}\n",
            pick(&grid, 50),
            pick(&times, 10),
            pick(&times, 90),
            times[0],
            pick(&times, 50)
        );
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_file_is_named() {
        let e = flow_command(
            Path::new("/nonexistent/a.png"),
            Path::new("b.png"),
            None,
            None,
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "/nonexistent/a.png: no such file or directory"
        );
    }

    #[test]
    fn flo_round_trips_and_sizes_are_checked() {
        let dir = std::env::temp_dir().join(format!("kinogram-flowcmd-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let (a, b, c) = (dir.join("a.png"), dir.join("b.png"), dir.join("c.png"));
        let img = |w: u32, h: u32, s: u32| {
            image::GrayImage::from_fn(w, h, |x, y| {
                image::Luma([((x * 7 + y * 13 + s) % 251) as u8])
            })
        };
        img(40, 30, 0).save(&a).unwrap();
        img(40, 30, 7).save(&b).unwrap();
        img(20, 30, 0).save(&c).unwrap();
        let bad = dir.join("bad.png");
        fs::write(&bad, b"not a png").unwrap();
        let e = flow_command(&a, &bad, None, None).unwrap_err();
        assert!(e
            .to_string()
            .starts_with(&format!("{}: not a decodable image", bad.display())));
        let e = flow_command(&a, &c, None, None).unwrap_err();
        assert!(e.to_string().contains("is 20x30"), "{e}");
        let flo = dir.join("f.flo");
        let r = flow_command(&a, &b, Some(&flo), Some(3)).unwrap();
        assert!(r.lines().last().unwrap().starts_with("median_ms: "), "{r}");
        let (w, h, v) = read_flo(&flo).unwrap();
        assert_eq!((w, h, v.len()), (40, 30, 1200));
        fs::remove_dir_all(&dir).unwrap();
    }
}
