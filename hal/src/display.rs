//! The card display: an e-ink panel that shows a [`Screen`].
//!
//! A screen is either a [`VectorList`] — drawing primitives, for panels that
//! draw them themselves (the Waveshare UART module) and for status screens —
//! or an [`EinkFrame`], a packed 2-bit raster for raster panels. `EinkFrame`
//! implements embedded-graphics' `DrawTarget`, so anything embedded-graphics
//! can draw lands on it directly.

use core::convert::Infallible;

use embedded_graphics_core::pixelcolor::{Gray2, GrayColor};
use embedded_graphics_core::prelude::{Dimensions, DrawTarget, OriginDimensions, Pixel};

use crate::error::ErrorType;

/// Panel size in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Size {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

/// One of the four grey levels of an e-ink panel: 0 black … 3 white.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Gray(u8);

impl Gray {
    /// Black.
    pub const BLACK: Gray = Gray(0);
    /// Dark grey.
    pub const DARK: Gray = Gray(1);
    /// Light grey.
    pub const LIGHT: Gray = Gray(2);
    /// White.
    pub const WHITE: Gray = Gray(3);

    /// The level `v & 3`.
    pub const fn new(v: u8) -> Self {
        Gray(v & 3)
    }

    /// The level, 0..=3.
    pub const fn level(self) -> u8 {
        self.0
    }

    /// The level as 8-bit luma (0, 85, 170, 255).
    pub const fn to_luma8(self) -> u8 {
        self.0 * 85
    }
}

/// One drawing primitive, in panel pixels (x right, y down).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Cmd {
    /// Fill the whole panel.
    Clear(Gray),
    /// A straight line `width` pixels wide.
    Line {
        /// Start point.
        from: (i32, i32),
        /// End point.
        to: (i32, i32),
        /// Stroke width in pixels, at least 1.
        width: u32,
        /// Stroke colour.
        color: Gray,
    },
    /// An axis-aligned rectangle; `fill` fills it, else it is outlined.
    Rect {
        /// Top-left corner.
        origin: (i32, i32),
        /// Width and height.
        size: (u32, u32),
        /// Colour.
        color: Gray,
        /// Filled or outlined.
        fill: bool,
    },
    /// A circle around `center`; `fill` fills it, else it is outlined.
    Circle {
        /// Centre.
        center: (i32, i32),
        /// Radius in pixels.
        radius: u32,
        /// Colour.
        color: Gray,
        /// Filled or outlined.
        fill: bool,
    },
    /// A filled triangle (arrowheads; the module's `29` command).
    Triangle {
        /// The three corners.
        points: [(i32, i32); 3],
        /// Fill colour.
        color: Gray,
    },
    /// A line of text whose top-left corner is at `origin`.
    Text {
        /// Top-left corner.
        origin: (i32, i32),
        /// The text (ASCII is always drawable; other characters may not be).
        text: String,
        /// Glyph height class: 0 small, 1 normal, 2 large.
        size: u8,
        /// Colour.
        color: Gray,
    },
}

/// Drawing primitives in painting order.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct VectorList {
    /// The primitives, painted first to last.
    pub cmds: Vec<Cmd>,
}

impl VectorList {
    /// An empty list.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends a primitive.
    pub fn push(&mut self, cmd: Cmd) -> &mut Self {
        self.cmds.push(cmd);
        self
    }
}

/// A packed 2-bit-per-pixel raster, 4 pixels per byte, most significant pair
/// first, rows padded to whole bytes. Level 0 is black, 3 white.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EinkFrame {
    width: u32,
    height: u32,
    stride: usize,
    data: Vec<u8>,
}

impl EinkFrame {
    /// A white frame of `size`.
    pub fn new(size: Size) -> Self {
        let stride = (size.width as usize).div_ceil(4);
        Self {
            width: size.width,
            height: size.height,
            stride,
            data: vec![0xFF; stride * size.height as usize],
        }
    }

    /// Frame size.
    pub fn dims(&self) -> Size {
        Size {
            width: self.width,
            height: self.height,
        }
    }

    /// Bytes per row.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The packed bytes, `stride() * height` of them.
    pub fn as_bytes(&self) -> &[u8] {
        &self.data
    }

    /// The level at `(x, y)`, or `None` outside the frame.
    pub fn get(&self, x: u32, y: u32) -> Option<Gray> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = y as usize * self.stride + x as usize / 4;
        let shift = 6 - 2 * (x % 4);
        Some(Gray::new(self.data[i] >> shift))
    }

    /// Sets `(x, y)` to `g`; points outside the frame are ignored.
    pub fn set(&mut self, x: u32, y: u32, g: Gray) {
        if x >= self.width || y >= self.height {
            return;
        }
        let i = y as usize * self.stride + x as usize / 4;
        let shift = 6 - 2 * (x % 4);
        self.data[i] = (self.data[i] & !(3 << shift)) | (g.level() << shift);
    }

    /// Fills the frame with `g`.
    pub fn fill(&mut self, g: Gray) {
        let v = g.level();
        self.data.fill(v << 6 | v << 4 | v << 2 | v);
    }
}

impl OriginDimensions for EinkFrame {
    fn size(&self) -> embedded_graphics_core::geometry::Size {
        embedded_graphics_core::geometry::Size::new(self.width, self.height)
    }
}

impl DrawTarget for EinkFrame {
    type Color = Gray2;
    type Error = Infallible;

    fn draw_iter<I>(&mut self, pixels: I) -> Result<(), Self::Error>
    where
        I: IntoIterator<Item = Pixel<Self::Color>>,
    {
        let bounds = self.bounding_box();
        for Pixel(p, c) in pixels {
            if bounds.contains(p) {
                // `contains` guarantees 0 <= p < size, so the casts are exact.
                self.set(p.x as u32, p.y as u32, Gray::new(c.luma()));
            }
        }
        Ok(())
    }
}

/// What a display is asked to show.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Screen {
    /// Primitives, drawn by the panel (or rasterised by its driver).
    Vector(VectorList),
    /// A finished raster.
    Raster(EinkFrame),
}

/// An e-ink display.
pub trait CardDisplay: ErrorType {
    /// Panel size in pixels.
    fn size(&self) -> Size;

    /// Shows `screen`; returns when the panel has taken it.
    fn show(&mut self, screen: &Screen) -> Result<(), Self::Error>;
}

impl<T: CardDisplay + ?Sized> CardDisplay for &mut T {
    fn size(&self) -> Size {
        T::size(self)
    }

    fn show(&mut self, screen: &Screen) -> Result<(), Self::Error> {
        T::show(self, screen)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packs_four_pixels_per_byte_msb_first() {
        let mut f = EinkFrame::new(Size {
            width: 5,
            height: 2,
        });
        assert_eq!(f.stride(), 2);
        assert_eq!(f.as_bytes(), &[0xFF; 4]);
        f.set(0, 0, Gray::BLACK);
        f.set(3, 0, Gray::DARK);
        f.set(4, 1, Gray::LIGHT);
        f.set(9, 9, Gray::BLACK); // outside: ignored
        assert_eq!(f.as_bytes(), &[0b0011_1101, 0xFF, 0xFF, 0b1011_1111]);
        assert_eq!(f.get(3, 0), Some(Gray::DARK));
        assert_eq!(f.get(5, 0), None);
    }

    #[test]
    fn draw_target_clips() {
        let mut f = EinkFrame::new(Size {
            width: 2,
            height: 2,
        });
        let px = [
            Pixel(
                embedded_graphics_core::geometry::Point::new(1, 1),
                Gray2::BLACK,
            ),
            Pixel(
                embedded_graphics_core::geometry::Point::new(-1, 0),
                Gray2::BLACK,
            ),
            Pixel(
                embedded_graphics_core::geometry::Point::new(2, 0),
                Gray2::BLACK,
            ),
        ];
        f.draw_iter(px).unwrap();
        assert_eq!(f.get(1, 1), Some(Gray::BLACK));
        assert_eq!(f.get(0, 0), Some(Gray::WHITE));
    }
}
