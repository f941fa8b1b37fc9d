//! [`PngDisplay`]: the e-ink panel as a framebuffer written to PNG files, and
//! [`draw_vector`], the rasteriser that turns a [`VectorList`] into an
//! [`EinkFrame`] with embedded-graphics (reused by every simulated panel).
//!
//! Each [`CardDisplay::show`] rasterises the screen (a raster is taken as is,
//! a vector list is drawn onto a white frame) and writes it as an 8-bit grey
//! PNG, `screen-001.png`, `screen-002.png`, ... with the four levels as
//! 0, 85, 170 and 255. The last frame stays readable through
//! [`PngDisplay::last`], so tests can look at pixels without decoding.
//!
//! Primitive semantics (panel pixels, x right, y down):
//! - `Line`: stroke `width` pixels (0 is taken as 1), centred on the line;
//! - `Rect`: filled, or a 1-pixel outline inside `origin..origin+size`;
//! - `Circle`: the embedded-graphics circle of diameter `2 * radius + 1`
//!   centred on `center`, filled or a 1-pixel outline;
//! - `Triangle`: filled;
//! - `Text`: top-left at `origin`, mono font by size class 0 `6x10`,
//!   1 `9x18`, 2 (and above) `10x20`; characters outside ASCII draw as `?`;
//! - `Clear`: fills the frame.

use std::path::{Path, PathBuf};

use embedded_graphics::mono_font::ascii::{FONT_10X20, FONT_6X10, FONT_9X18};
use embedded_graphics::mono_font::{MonoFont, MonoTextStyle};
use embedded_graphics::pixelcolor::Gray2;
use embedded_graphics::prelude::{Point, Primitive, Size as EgSize};
use embedded_graphics::primitives::{Circle, Line, PrimitiveStyle, Rectangle, Triangle};
use embedded_graphics::text::{Baseline, Text};
use embedded_graphics::Drawable;
use kinogram_hal::{
    CardDisplay, Cmd, EinkFrame, ErrorKind, ErrorType, Gray, Screen, Size, VectorList,
};

use crate::SimError;

/// The mono font of a text size class.
pub fn font_of(size: u8) -> &'static MonoFont<'static> {
    match size {
        0 => &FONT_6X10,
        1 => &FONT_9X18,
        _ => &FONT_10X20,
    }
}

fn color(g: Gray) -> Gray2 {
    Gray2::new(g.level())
}

fn point((x, y): (i32, i32)) -> Point {
    Point::new(x, y)
}

/// Paints `list` onto `target`, first command to last, over what is there.
///
/// ```
/// use kinogram_hal::{Cmd, EinkFrame, Gray, Size, VectorList};
/// use kinogram_sim::display::{draw_vector, pattern::to_pattern};
///
/// let mut frame = EinkFrame::new(Size { width: 4, height: 2 });
/// let mut list = VectorList::new();
/// list.push(Cmd::Line { from: (0, 1), to: (3, 1), width: 1, color: Gray::BLACK });
/// draw_vector(&list, &mut frame);
/// assert_eq!(to_pattern(&frame), ["    ", "####"]);
/// ```
pub fn draw_vector(list: &VectorList, target: &mut EinkFrame) {
    for cmd in &list.cmds {
        // Drawing on an EinkFrame cannot fail (its error is Infallible).
        match cmd {
            Cmd::Clear(g) => target.fill(*g),
            Cmd::Line {
                from,
                to,
                width,
                color: c,
            } => {
                let style = PrimitiveStyle::with_stroke(color(*c), (*width).max(1));
                let Ok(()) = Line::new(point(*from), point(*to))
                    .into_styled(style)
                    .draw(target);
            }
            Cmd::Rect {
                origin,
                size: (w, h),
                color: c,
                fill,
            } => {
                let style = if *fill {
                    PrimitiveStyle::with_fill(color(*c))
                } else {
                    PrimitiveStyle::with_stroke(color(*c), 1)
                };
                let Ok(()) = Rectangle::new(point(*origin), EgSize::new(*w, *h))
                    .into_styled(style)
                    .draw(target);
            }
            Cmd::Circle {
                center,
                radius,
                color: c,
                fill,
            } => {
                let style = if *fill {
                    PrimitiveStyle::with_fill(color(*c))
                } else {
                    PrimitiveStyle::with_stroke(color(*c), 1)
                };
                let diameter = radius.saturating_mul(2).saturating_add(1);
                let Ok(()) = Circle::with_center(point(*center), diameter)
                    .into_styled(style)
                    .draw(target);
            }
            Cmd::Triangle { points, color: c } => {
                let [a, b, d] = points.map(point);
                let Ok(()) = Triangle::new(a, b, d)
                    .into_styled(PrimitiveStyle::with_fill(color(*c)))
                    .draw(target);
            }
            Cmd::Text {
                origin,
                text,
                size,
                color: c,
            } => {
                let style = MonoTextStyle::new(font_of(*size), color(*c));
                let Ok(_) =
                    Text::with_baseline(text, point(*origin), style, Baseline::Top).draw(target);
            }
        }
    }
}

/// Writes `frame` as an 8-bit grey PNG (levels 0, 85, 170, 255) to `path`,
/// using `scratch` for the pixels.
pub fn write_eink_png(
    frame: &EinkFrame,
    path: &Path,
    scratch: &mut Vec<u8>,
) -> Result<(), SimError> {
    let Size { width, height } = frame.dims();
    scratch.clear();
    for y in 0..height {
        for x in 0..width {
            scratch.push(frame.get(x, y).unwrap_or(Gray::WHITE).to_luma8());
        }
    }
    write_grey_png(path, scratch, width, height)
}

/// Writes 8-bit grey pixels as a PNG, errors naming `path`.
pub(crate) fn write_grey_png(
    path: &Path,
    pixels: &[u8],
    width: u32,
    height: u32,
) -> Result<(), SimError> {
    image::save_buffer_with_format(
        path,
        pixels,
        width,
        height,
        image::ExtendedColorType::L8,
        image::ImageFormat::Png,
    )
    .map_err(|e| match e {
        image::ImageError::IoError(e) => {
            let mut err = SimError::io(path.display(), &e);
            err.message = format!("cannot write: {}", err.message);
            err
        }
        e => SimError::new(
            path.display(),
            ErrorKind::Other,
            format!("cannot write PNG: {e}"),
        ),
    })
}

/// Creates `dir` (and parents) if needed, errors naming it.
pub(crate) fn ensure_dir(dir: &Path) -> Result<(), SimError> {
    std::fs::create_dir_all(dir).map_err(|e| {
        let mut err = SimError::io(dir.display(), &e);
        err.message = format!("cannot create folder: {}", err.message);
        err
    })
}

/// A simulated e-ink panel that writes every screen it shows as a PNG.
#[derive(Debug)]
pub struct PngDisplay {
    size: Size,
    dir: PathBuf,
    /// The last screen shown.
    frame: EinkFrame,
    /// Where the next screen is rasterised; swapped with `frame` once its
    /// PNG is written, so a failed show leaves `last()` as it was.
    next: EinkFrame,
    shown: usize,
    scratch: Vec<u8>,
}

impl PngDisplay {
    /// A panel of `size` writing into `dir` (created on the first show).
    pub fn new(size: Size, dir: &Path) -> Self {
        Self {
            size,
            dir: dir.to_path_buf(),
            frame: EinkFrame::new(size),
            next: EinkFrame::new(size),
            shown: 0,
            scratch: Vec::with_capacity(size.width as usize * size.height as usize),
        }
    }

    /// The frame last shown, or `None` before the first show.
    pub fn last(&self) -> Option<&EinkFrame> {
        (self.shown > 0).then_some(&self.frame)
    }

    /// How many screens have been shown (and written).
    pub fn shown(&self) -> usize {
        self.shown
    }

    /// The file screen `n` (1-based) is written to.
    pub fn path_of(&self, n: usize) -> PathBuf {
        self.dir.join(format!("screen-{n:03}.png"))
    }
}

impl ErrorType for PngDisplay {
    type Error = SimError;
}

impl CardDisplay for PngDisplay {
    fn size(&self) -> Size {
        self.size
    }

    /// Rasterises `screen` and writes the next `screen-NNN.png`. A raster of
    /// another size than the panel is refused, as a real panel would.
    fn show(&mut self, screen: &Screen) -> Result<(), SimError> {
        let path = self.path_of(self.shown + 1);
        match screen {
            Screen::Raster(r) => {
                if r.dims() != self.size {
                    return Err(SimError::format(
                        path.display(),
                        format!(
                            "raster is {}x{}, the panel is {}x{}",
                            r.dims().width,
                            r.dims().height,
                            self.size.width,
                            self.size.height
                        ),
                    ));
                }
                self.next.clone_from(r);
            }
            Screen::Vector(list) => {
                self.next.fill(Gray::WHITE);
                draw_vector(list, &mut self.next);
            }
        }
        ensure_dir(&self.dir)?;
        write_eink_png(&self.next, &path, &mut self.scratch)?;
        std::mem::swap(&mut self.frame, &mut self.next);
        self.shown += 1;
        Ok(())
    }
}

/// Test helpers: ASCII pictures of frames.
pub mod pattern {
    use kinogram_hal::{EinkFrame, Gray, Size};

    /// The character of each level: `#` black, `+` dark, `.` light, space white.
    pub const LEVEL_CHARS: [char; 4] = ['#', '+', '.', ' '];

    /// The frame as one line per row, levels as [`LEVEL_CHARS`].
    pub fn to_pattern(frame: &EinkFrame) -> Vec<String> {
        let Size { width, height } = frame.dims();
        (0..height)
            .map(|y| {
                (0..width)
                    .map(|x| {
                        LEVEL_CHARS[usize::from(frame.get(x, y).unwrap_or(Gray::WHITE).level())]
                    })
                    .collect()
            })
            .collect()
    }

    /// A frame from rows of [`LEVEL_CHARS`]; rows must have equal length.
    /// Unknown characters panic, so a typo in a test fails loudly.
    pub fn from_pattern(rows: &[&str]) -> EinkFrame {
        let width = rows.first().map_or(0, |r| r.chars().count());
        let mut f = EinkFrame::new(Size {
            width: u32::try_from(width).unwrap_or(u32::MAX),
            height: u32::try_from(rows.len()).unwrap_or(u32::MAX),
        });
        for (y, row) in (0u32..).zip(rows) {
            assert_eq!(row.chars().count(), width, "row {y} has another length");
            for (x, c) in (0u32..).zip(row.chars()) {
                let level = LEVEL_CHARS
                    .iter()
                    .position(|&l| l == c)
                    .unwrap_or_else(|| panic!("unknown pattern character {c:?}"));
                f.set(x, y, Gray::new(u8::try_from(level).unwrap_or(3)));
            }
        }
        f
    }
}

#[cfg(test)]
mod tests {
    use super::pattern::{from_pattern, to_pattern};
    use super::*;

    fn render(w: u32, h: u32, cmds: Vec<Cmd>) -> Vec<String> {
        let mut f = EinkFrame::new(Size {
            width: w,
            height: h,
        });
        draw_vector(&VectorList { cmds }, &mut f);
        to_pattern(&f)
    }

    #[test]
    fn horizontal_and_diagonal_lines() {
        let rows = render(
            6,
            4,
            vec![
                Cmd::Line {
                    from: (0, 0),
                    to: (5, 0),
                    width: 1,
                    color: Gray::BLACK,
                },
                Cmd::Line {
                    from: (0, 1),
                    to: (2, 3),
                    width: 1,
                    color: Gray::DARK,
                },
            ],
        );
        assert_eq!(rows, ["######", "+     ", " +    ", "  +   "]);
    }

    #[test]
    fn thick_line_is_centred() {
        let rows = render(
            5,
            5,
            vec![Cmd::Line {
                from: (0, 2),
                to: (4, 2),
                width: 3,
                color: Gray::BLACK,
            }],
        );
        assert_eq!(rows, ["     ", "#####", "#####", "#####", "     "]);
    }

    #[test]
    fn rects_filled_and_outlined() {
        let rows = render(
            6,
            5,
            vec![
                Cmd::Rect {
                    origin: (0, 0),
                    size: (4, 4),
                    color: Gray::BLACK,
                    fill: false,
                },
                Cmd::Rect {
                    origin: (1, 1),
                    size: (2, 2),
                    color: Gray::LIGHT,
                    fill: true,
                },
                Cmd::Rect {
                    origin: (4, 3),
                    size: (5, 5),
                    color: Gray::DARK,
                    fill: true,
                },
            ],
        );
        assert_eq!(rows, ["####  ", "#..#  ", "#..#  ", "####++", "    ++"]);
    }

    #[test]
    fn circles_filled_and_outlined() {
        let rows = render(
            7,
            7,
            vec![
                Cmd::Circle {
                    center: (3, 3),
                    radius: 3,
                    color: Gray::BLACK,
                    fill: false,
                },
                Cmd::Circle {
                    center: (3, 3),
                    radius: 1,
                    color: Gray::DARK,
                    fill: true,
                },
            ],
        );
        // The outline is symmetric and the disc sits in the middle.
        assert_eq!(rows[3].chars().next(), Some('#'));
        assert_eq!(rows[3].chars().nth(6), Some('#'));
        assert_eq!(&rows[3][2..5], "+++");
        assert_eq!(rows[0].chars().nth(3), Some('#'));
        assert_eq!(rows[6].chars().nth(3), Some('#'));
        assert_eq!(rows[0].chars().next(), Some(' '));
        for r in &rows {
            let rev: String = r.chars().rev().collect();
            assert_eq!(&rev, r, "circle is mirror-symmetric");
        }
    }

    #[test]
    fn clear_then_text_in_three_sizes() {
        for (size, (w, h)) in [(0u8, (6, 10)), (1, (9, 18)), (2, (10, 20))] {
            let mut f = EinkFrame::new(Size {
                width: 24,
                height: 24,
            });
            let list = VectorList {
                cmds: vec![
                    Cmd::Clear(Gray::LIGHT),
                    Cmd::Text {
                        origin: (1, 1),
                        text: "H".into(),
                        size,
                        color: Gray::BLACK,
                    },
                ],
            };
            draw_vector(&list, &mut f);
            let mut ink = (u32::MAX, u32::MAX, 0, 0);
            for y in 0..24 {
                for x in 0..24 {
                    match f.get(x, y) {
                        Some(Gray::BLACK) => {
                            ink = (ink.0.min(x), ink.1.min(y), ink.2.max(x), ink.3.max(y));
                        }
                        Some(g) => assert_eq!(g, Gray::LIGHT),
                        None => unreachable!(),
                    }
                }
            }
            // The glyph lies inside its cell at (1, 1).
            assert!(ink.0 >= 1 && ink.1 >= 1, "size {size}: {ink:?}");
            assert!(ink.2 < 1 + w && ink.3 < 1 + h, "size {size}: {ink:?}");
            assert!(ink.2 > ink.0 && ink.3 > ink.1, "size {size}: {ink:?}");
        }
    }

    #[test]
    fn pattern_round_trips() {
        let rows = ["# +.", " .+#"];
        assert_eq!(to_pattern(&from_pattern(&rows)), rows);
    }
}
