//! [`PngPrinter`]: a thermal printer that writes each print as a PNG.
//!
//! Each [`CardPrinter::print`] writes the 1-bit raster as an 8-bit grey PNG
//! (black dots 0, paper 255), `print-001.png`, `print-002.png`, ... and
//! counts the prints. A raster wider than the print head is refused, as the
//! real ESC/POS driver refuses it; narrower ones print left-aligned as they
//! are.

use std::path::{Path, PathBuf};

use kinogram_hal::{CardPrinter, ErrorType, PrintRaster};

use crate::display::{ensure_dir, write_grey_png};
use crate::SimError;

/// A simulated printer writing PNG files.
///
/// ```no_run
/// use kinogram_hal::{CardPrinter, PrintRaster};
/// use kinogram_sim::printer::PngPrinter;
///
/// let mut printer = PngPrinter::new(384, std::path::Path::new("out"));
/// printer.print(&PrintRaster::new(384, 100))?; // writes out/print-001.png
/// assert_eq!(printer.prints(), 1);
/// # Ok::<(), kinogram_sim::SimError>(())
/// ```
#[derive(Debug)]
pub struct PngPrinter {
    width_dots: u32,
    dir: PathBuf,
    prints: usize,
    last: Option<PrintRaster>,
    scratch: Vec<u8>,
}

impl PngPrinter {
    /// A printer `width_dots` wide writing into `dir` (created on the first
    /// print).
    pub fn new(width_dots: u32, dir: &Path) -> Self {
        Self {
            width_dots,
            dir: dir.to_path_buf(),
            prints: 0,
            last: None,
            scratch: Vec::new(),
        }
    }

    /// How many prints were written.
    pub fn prints(&self) -> usize {
        self.prints
    }

    /// The raster printed last.
    pub fn last(&self) -> Option<&PrintRaster> {
        self.last.as_ref()
    }

    /// The file print `n` (1-based) is written to.
    pub fn path_of(&self, n: usize) -> PathBuf {
        self.dir.join(format!("print-{n:03}.png"))
    }
}

impl ErrorType for PngPrinter {
    type Error = SimError;
}

impl CardPrinter for PngPrinter {
    fn width_dots(&self) -> u32 {
        self.width_dots
    }

    fn print(&mut self, raster: &PrintRaster) -> Result<(), SimError> {
        let path = self.path_of(self.prints + 1);
        if raster.width() > self.width_dots {
            return Err(SimError::format(
                path.display(),
                format!(
                    "raster is {} dots wide, the printer prints {}",
                    raster.width(),
                    self.width_dots
                ),
            ));
        }
        self.scratch.clear();
        for y in 0..raster.height() {
            for x in 0..raster.width() {
                self.scratch.push(if raster.get(x, y) { 0 } else { 255 });
            }
        }
        ensure_dir(&self.dir)?;
        write_grey_png(&path, &self.scratch, raster.width(), raster.height())?;
        match &mut self.last {
            Some(l) => l.clone_from(raster),
            None => self.last = Some(raster.clone()),
        }
        self.prints += 1;
        Ok(())
    }
}
