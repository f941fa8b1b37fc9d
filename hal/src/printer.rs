//! The card printer: a thermal printer that prints a 1-bit raster.

use crate::error::ErrorType;

/// A 1-bit raster, 8 pixels per byte, most significant bit first, rows padded
/// to whole bytes; a set bit is a black dot (as ESC/POS `GS v 0` expects).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PrintRaster {
    width: u32,
    height: u32,
    data: Vec<u8>,
}

impl PrintRaster {
    /// A blank (white) raster.
    pub fn new(width: u32, height: u32) -> Self {
        let stride = (width as usize).div_ceil(8);
        Self {
            width,
            height,
            data: vec![0; stride * height as usize],
        }
    }

    /// Width in dots.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in dots.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Bytes per row.
    pub fn stride(&self) -> usize {
        (self.width as usize).div_ceil(8)
    }

    /// The packed rows.
    pub fn as_bytes(&self) -> &[u8] {
        &self.data
    }

    /// Whether the dot at `(x, y)` is black; `false` outside.
    pub fn get(&self, x: u32, y: u32) -> bool {
        if x >= self.width || y >= self.height {
            return false;
        }
        self.data[y as usize * self.stride() + x as usize / 8] & (0x80 >> (x % 8)) != 0
    }

    /// Sets the dot at `(x, y)`; points outside are ignored.
    pub fn set(&mut self, x: u32, y: u32, black: bool) {
        if x >= self.width || y >= self.height {
            return;
        }
        let i = y as usize * self.stride() + x as usize / 8;
        let m = 0x80 >> (x % 8);
        if black {
            self.data[i] |= m;
        } else {
            self.data[i] &= !m;
        }
    }
}

/// A printer.
pub trait CardPrinter: ErrorType {
    /// Printable width in dots (384 on a 58 mm printer at 203 dpi).
    fn width_dots(&self) -> u32;

    /// Prints `raster` and feeds the paper past the tear bar.
    fn print(&mut self, raster: &PrintRaster) -> Result<(), Self::Error>;
}

impl<T: CardPrinter + ?Sized> CardPrinter for &mut T {
    fn width_dots(&self) -> u32 {
        T::width_dots(self)
    }

    fn print(&mut self, raster: &PrintRaster) -> Result<(), Self::Error> {
        T::print(self, raster)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bits_are_msb_first() {
        let mut r = PrintRaster::new(10, 1);
        r.set(0, 0, true);
        r.set(9, 0, true);
        assert_eq!(r.as_bytes(), &[0x80, 0x40]);
        assert!(r.get(9, 0) && !r.get(8, 0) && !r.get(10, 0));
        r.set(0, 0, false);
        assert_eq!(r.as_bytes(), &[0x00, 0x40]);
    }
}
