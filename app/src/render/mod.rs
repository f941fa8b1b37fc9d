//! Rendering the depiction models of [`crate::pipeline::depict`] (§2.3) for
//! every output: one layout pass, several backends.
//!
//! [`layout::layout`] turns a [`Sheet`] (a card, the overview or a status
//! screen) and a [`Profile`] (size and kind of output) into a [`Scene`]: a
//! list of drawing primitives in output pixels. The profile only changes
//! sizes and colours (thicker strokes and bigger text on e-ink, grey levels
//! instead of hues, ghosts as outlines where no bitmap can go), never what
//! is drawn where, so there is one layout for all outputs. Backends:
//!
//! - [`raster`]: anti-aliased RGBA with tiny-skia at any size (800×600 by
//!   default), text in DejaVu Sans (fontdue), PNG bytes;
//! - [`dither`]: that raster error-diffused (Floyd–Steinberg, serpentine)
//!   to 4 greys or 1 bit into any embedded-graphics `DrawTarget<Color =
//!   Gray2>` such as [`kinogram_hal::EinkFrame`], and to a 1-bit
//!   [`kinogram_hal::PrintRaster`] 384 dots wide (58 mm; 576 for 80 mm);
//! - [`vector`]: a [`kinogram_hal::VectorList`] of lines, filled triangles,
//!   circles and text in the Waveshare module's own 32/48 px fonts, 4 grey
//!   levels, for 800×600 panels that draw primitives.
//!
//! Floats are allowed here (rendering is not part of the bit-exact
//! pipeline; `report.json` carries only the integer card model).
//!
//! Measured (`taskset -c 1 cargo bench -p kinogram --bench render`, one
//! core of the shared 2-core machine, between two runs of
//! `bench/flow_vs_opencv.sh 200 3`, whose OpenCV DIS-FAST took 5.6 ms and
//! 1.9 ms on its pair, against 1.3–2.5 ms on a quiet machine): one 800×600
//! card with two thumbnail ghosts, layout + raster **21.4 ms** (median);
//! with PNG encoding 143 ms (the bench's noise-textured ghosts compress
//! poorly); the e-ink error diffusion of an 800×600 raster to 4 greys
//! **7.8 ms**.
//!

pub mod dither;
pub mod layout;
pub mod raster;
pub mod text;
pub mod vector;

use crate::pipeline::depict::{Card, Overview, StatusScreen};
use crate::pipeline::session::SessionSummary;

/// An sRGB colour with straight (not premultiplied) alpha.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgba {
    /// Red.
    pub r: u8,
    /// Green.
    pub g: u8,
    /// Blue.
    pub b: u8,
    /// Opacity, 255 opaque.
    pub a: u8,
}

impl Rgba {
    /// An opaque colour.
    pub const fn rgb(r: u8, g: u8, b: u8) -> Self {
        Self { r, g, b, a: 255 }
    }

    /// An opaque grey of 8-bit luma `v`.
    pub const fn grey(v: u8) -> Self {
        Self::rgb(v, v, v)
    }

    /// This colour with opacity `a`.
    pub const fn with_alpha(self, a: u8) -> Self {
        Self { a, ..self }
    }

    /// BT.601 luma of the colour, 0..=255.
    pub fn luma(self) -> u8 {
        crate::pipeline::image::luma_of(self.r, self.g, self.b)
    }

    /// The colour mixed toward `o` by `t` (0 = self, 1 = `o`), alpha of self.
    pub fn mix(self, o: Rgba, t: f32) -> Rgba {
        let t = t.clamp(0.0, 1.0);
        let m = |a: u8, b: u8| (f32::from(a) + (f32::from(b) - f32::from(a)) * t).round() as u8;
        Rgba {
            r: m(self.r, o.r),
            g: m(self.g, o.g),
            b: m(self.b, o.b),
            a: self.a,
        }
    }
}

/// Horizontal anchoring of a text run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    /// `x` is the left edge.
    Left,
    /// `x` is the centre.
    Center,
    /// `x` is the right edge.
    Right,
}

/// One drawing primitive, in output pixels (x right, y down).
#[derive(Debug, Clone, PartialEq)]
pub enum Prim {
    /// A filled axis-aligned rectangle.
    Rect {
        /// Left, top, width, height.
        rect: [f32; 4],
        /// Fill.
        color: Rgba,
    },
    /// A stroked polyline (round joins and caps).
    Polyline {
        /// Vertices.
        pts: Vec<(f32, f32)>,
        /// Stroke width.
        width: f32,
        /// Colour.
        color: Rgba,
        /// Joins the last vertex to the first.
        closed: bool,
    },
    /// A filled triangle.
    Triangle {
        /// Corners.
        pts: [(f32, f32); 3],
        /// Fill.
        color: Rgba,
    },
    /// A circle, filled or stroked 1.5 px wide.
    Circle {
        /// Centre.
        c: (f32, f32),
        /// Radius.
        r: f32,
        /// Colour.
        color: Rgba,
        /// Filled or outlined.
        fill: bool,
    },
    /// One line of text; `y` is its top, `px` its font size.
    Text {
        /// Anchor x (see `align`).
        x: f32,
        /// Top of the line box.
        y: f32,
        /// The text.
        text: String,
        /// Font size in pixels (the line box height).
        px: f32,
        /// Bold face.
        bold: bool,
        /// Colour.
        color: Rgba,
        /// Anchoring.
        align: Align,
    },
    /// A kept thumbnail, semi-transparent, clipped to `clip`.
    Image {
        /// Slot in the [`crate::pipeline::thumbs::ThumbRing`].
        slot: usize,
        /// Where thumbnail pixel `(0, 0)`'s corner lands and the scale:
        /// `(x, y, pixels per thumbnail pixel)`.
        place: (f32, f32, f32),
        /// Left, top, width, height of the visible part.
        clip: [f32; 4],
        /// Opacity.
        alpha: u8,
    },
}

/// What a backend draws: a size, a background and primitives in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Background colour.
    pub background: Rgba,
    /// Primitives, painted first to last.
    pub prims: Vec<Prim>,
}

/// What to lay out.
#[derive(Debug, Clone, Copy)]
pub enum Sheet<'a> {
    /// A movement card.
    Card(&'a Card),
    /// The overview.
    Overview(&'a Overview),
    /// A status screen.
    Status(&'a StatusScreen),
    /// The session's summary card (after the movement cards).
    Summary(&'a SessionSummary),
}

/// The kind of output a scene is laid out for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// Full colour (PNG).
    Colour,
    /// A 4-grey or 1-bit raster panel (dithered).
    Grey,
    /// A 1-bit thermal print (dithered).
    Print,
    /// Primitives for a panel that draws them (4 greys, module fonts,
    /// no bitmaps).
    Vector,
}

/// Size and kind of one output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Profile {
    /// Output width in pixels.
    pub width: u32,
    /// Output height in pixels.
    pub height: u32,
    /// The kind of output.
    pub target: Target,
}

impl Profile {
    /// Colour PNG of `width × height`.
    pub const fn colour(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            target: Target::Colour,
        }
    }

    /// The default colour card, 800×600.
    pub const fn png() -> Self {
        Self::colour(800, 600)
    }

    /// A raster e-ink panel.
    pub const fn eink(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            target: Target::Grey,
        }
    }

    /// A thermal print `dots` wide (384 for 58 mm, 576 for 80 mm), in
    /// portrait at 4:3.
    pub const fn print(dots: u32) -> Self {
        Self {
            width: dots,
            height: dots * 4 / 3,
            target: Target::Print,
        }
    }

    /// The Waveshare 4.3" UART panel: 800×600 primitives.
    pub const fn vector() -> Self {
        Self {
            width: 800,
            height: 600,
            target: Target::Vector,
        }
    }

    /// Whether colours are reduced to greys.
    pub fn is_grey(&self) -> bool {
        self.target != Target::Colour
    }
}
