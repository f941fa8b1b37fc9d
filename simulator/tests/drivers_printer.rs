//! The real `EscPosPrinter` over a pseudo-terminal against
//! `PrinterEmulator`: a printed raster decodes to exactly the same bits,
//! in any band size; paper out, a printer without status and a closed port
//! give the right outcome, and the next print recovers.
//!
//! Run with `--nocapture` to see the measured bytes and times.

// Test helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use kinogram_hal::linux::escpos::{EscPosPrinter, PaperStatus};
use kinogram_hal::{CardPrinter, Error, ErrorKind, PrintRaster};
use kinogram_sim::printer_emulator::PrinterEmulator;
use serialport::TTYPort;

fn folder(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("drivers_printer")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

const LONG: Duration = Duration::from_secs(10);
/// Generous: a status byte on a loaded machine may take a while, and an
/// answer ends the wait at once. The "no status" test waits it out.
const STATUS_WAIT: Duration = Duration::from_secs(2);

/// The slave side with a write timeout that a loaded machine cannot miss
/// (serialport's timeout governs writes too; its default is 100 ms).
fn port(emu_dir: &str) -> (PrinterEmulator, TTYPort) {
    let (emu, mut port) = PrinterEmulator::start(&folder(emu_dir)).unwrap();
    serialport::SerialPort::set_timeout(&mut port, LONG).unwrap();
    (emu, port)
}

fn start(name: &str) -> (PrinterEmulator, EscPosPrinter<TTYPort>) {
    let (emu, port) = port(name);
    let reader = port.try_clone_native().unwrap();
    let p = EscPosPrinter::new(port, 384).with_status(Box::new(reader), STATUS_WAIT);
    (emu, p)
}

/// A 384×600 card-like raster: a frame, diagonals and pseudo-random dots.
fn card(width: u32, height: u32) -> PrintRaster {
    let mut r = PrintRaster::new(width, height);
    let mut seed = 0x2545_F491_u32;
    for y in 0..height {
        for x in 0..width {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            let edge = x < 2 || y < 2 || x + 2 >= width || y + 2 >= height;
            let diag = (x + y) % 97 < 3 || x.abs_diff(y) < 2;
            r.set(x, y, edge || diag || seed.is_multiple_of(11));
        }
    }
    r
}

fn png_bits(path: &Path) -> PrintRaster {
    let img = image::open(path).unwrap().into_luma8();
    let mut r = PrintRaster::new(img.width(), img.height());
    for (x, y, p) in img.enumerate_pixels() {
        assert!(p.0[0] == 0 || p.0[0] == 255);
        r.set(x, y, p.0[0] == 0);
    }
    r
}

#[test]
fn printed_raster_decodes_to_the_same_bits_and_is_measured() {
    let (emu, mut p) = start("card");
    assert_eq!(p.width_dots(), 384);
    let r = card(384, 600);
    let t = Instant::now();
    p.print(&r).unwrap();
    assert!(emu.wait_prints(1, LONG));
    let took = t.elapsed();
    let got = emu.print(1).unwrap();
    assert_eq!(got, r, "exactly the same bits");
    assert_eq!(png_bits(&emu.path_of(1)), r);
    let s = emu.stats();
    assert_eq!((s.bands, s.cuts, s.feeds, s.ignored), (25, 1, 1, 0));
    assert_eq!(s.status_requests, 1);
    let bytes = p.last_bytes();
    // 5 set-up bytes, 25 bands of 8 + 24 rows × 48 bytes, feed 3, cut 4.
    assert_eq!(bytes, 5 + 25 * (8 + 24 * 48) + 3 + 4);
    println!(
        "384x600 raster: {bytes} bytes ({} raster data), {:.2} s at 115200 baud; \
         over the pty {:.0} ms to the decoded print",
        r.as_bytes().len(),
        bytes as f64 * 10.0 / 115_200.0,
        took.as_secs_f64() * 1000.0
    );
    assert!(emu.take_error().is_none());
}

#[test]
fn band_size_and_width_do_not_change_the_bits() {
    let (emu, port) = port("bands");
    let mut p = EscPosPrinter::new(port, 384)
        .with_band_rows(128)
        .with_feed(2, true);
    // 100 dots: rows padded to 13 bytes, decoded as 104 dots wide.
    let narrow = card(100, 300);
    p.print(&narrow).unwrap();
    assert!(emu.wait_prints(1, LONG));
    let got = emu.print(1).unwrap();
    assert_eq!((got.width(), got.height()), (104, 300));
    assert_eq!(got.as_bytes(), narrow.as_bytes());
    assert_eq!(emu.stats().bands, 3);
    assert_eq!(
        emu.stats().status_requests,
        0,
        "no status reader, no request"
    );
}

#[test]
fn paper_out_is_reported_and_the_next_print_recovers() {
    let (emu, mut p) = start("paper");
    emu.set_paper_out(true);
    assert_eq!(p.paper_status().unwrap(), PaperStatus::Out);
    let e = p.print(&card(384, 48)).unwrap_err();
    assert!(e.is_paper_out(), "{e}");
    assert_eq!(e.kind(), ErrorKind::Other);
    assert_eq!(e.to_string(), "printer: out of paper");
    assert!(emu.wait_quiet(Duration::from_millis(50), LONG));
    assert_eq!(emu.prints(), 0);
    assert_eq!(emu.stats().bands, 0, "nothing sent without paper");
    emu.set_paper_out(false);
    assert_eq!(p.paper_status().unwrap(), PaperStatus::Present);
    let r = card(384, 48);
    p.print(&r).unwrap();
    assert!(emu.wait_prints(1, LONG));
    assert_eq!(emu.print(1).unwrap(), r);
}

#[test]
fn a_printer_without_status_still_prints() {
    let (emu, port) = port("nostatus");
    let reader = port.try_clone_native().unwrap();
    let mut p =
        EscPosPrinter::new(port, 384).with_status(Box::new(reader), Duration::from_millis(200));
    emu.set_status(false);
    assert_eq!(p.paper_status().unwrap(), PaperStatus::Unknown);
    let r = card(384, 24);
    p.print(&r).unwrap();
    assert!(emu.wait_prints(1, LONG));
    assert_eq!(emu.print(1).unwrap(), r);
}

#[test]
fn closed_port_is_disconnected() {
    let (emu, port) = port("closed");
    let mut p = EscPosPrinter::new(port, 384);
    drop(emu);
    let e = p.print(&card(384, 24)).unwrap_err();
    println!("closed link: {e} / {:?}", e.inner());
    assert_eq!(e.kind(), ErrorKind::Disconnected, "{e}");
}

#[test]
fn a_real_card_prints_bit_for_bit() {
    use kinogram::render::{dither::print_raster, layout::layout, Profile, Sheet};
    let card = kinogram_sim::cards::sample_card(None).unwrap();
    let r = print_raster(
        &layout(Sheet::Card(&card), &Profile::print(384), None),
        None,
    )
    .unwrap();
    let (emu, mut p) = start("real-card");
    p.print(&r).unwrap();
    assert!(emu.wait_prints(1, LONG));
    assert_eq!(emu.print(1).unwrap(), r, "exactly the same bits");
    println!(
        "a real card, {}x{} dots: {} bytes to the printer",
        r.width(),
        r.height(),
        p.last_bytes()
    );
    assert!(emu.take_error().is_none());
}
