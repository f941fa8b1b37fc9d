//! `PngPrinter`: one black-and-white PNG per print, counted; too-wide
//! rasters and write failures are errors naming the file.

// Test helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use kinogram_hal::{CardPrinter, PrintRaster};
use kinogram_sim::printer::PngPrinter;

fn folder(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("devices_printer")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn prints_are_written_and_counted() {
    let dir = folder("prints");
    let mut p = PngPrinter::new(16, &dir);
    assert_eq!(p.width_dots(), 16);
    let mut r = PrintRaster::new(10, 3);
    r.set(0, 0, true);
    r.set(9, 1, true);
    r.set(4, 2, true);
    p.print(&r).unwrap();
    p.print(&PrintRaster::new(16, 1)).unwrap();
    assert_eq!(p.prints(), 2);
    assert_eq!(p.last(), Some(&PrintRaster::new(16, 1)));
    let img = image::open(dir.join("print-001.png")).unwrap();
    assert_eq!(img.color(), image::ColorType::L8);
    let g = img.into_luma8();
    assert_eq!((g.width(), g.height()), (10, 3));
    for y in 0..3 {
        for x in 0..10 {
            let want = if r.get(x, y) { 0 } else { 255 };
            assert_eq!(g.get_pixel(x, y).0[0], want, "({x}, {y})");
        }
    }
    assert!(dir.join("print-002.png").is_file());
}

#[test]
fn too_wide_raster_is_refused() {
    let dir = folder("wide");
    let mut p = PngPrinter::new(384, &dir);
    let e = p.print(&PrintRaster::new(385, 2)).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}: raster is 385 dots wide, the printer prints 384",
            dir.join("print-001.png").display()
        )
    );
    assert_eq!(p.prints(), 0);
}

#[test]
fn write_failure_names_the_file() {
    let dir = folder("blocked");
    std::fs::create_dir_all(dir.join("print-001.png")).unwrap();
    let mut p = PngPrinter::new(8, &dir);
    let e = p.print(&PrintRaster::new(8, 8)).unwrap_err();
    assert!(
        e.to_string().starts_with(&format!(
            "{}: cannot write",
            dir.join("print-001.png").display()
        )),
        "{e}"
    );
    assert_eq!(p.prints(), 0);
    assert!(p.last().is_none());
}
