//! Text for the raster backend: DejaVu Sans (regular and bold, from the
//! `dejavu` crate) rasterised by fontdue, and the measurements the layout
//! uses. The vector backend's panel has its own fonts, whose ASCII glyphs
//! are half as wide as they are high ([`module_width`]); the layout measures
//! with the backend it lays out for.

use std::sync::OnceLock;

use fontdue::{Font, FontSettings};

use super::Target;

/// The two faces, parsed once per process.
fn fonts() -> &'static (Font, Font) {
    static FONTS: OnceLock<(Font, Font)> = OnceLock::new();
    FONTS.get_or_init(|| {
        let load = |bytes: &'static [u8]| {
            Font::from_bytes(bytes, FontSettings::default())
                .expect("the bundled DejaVu fonts parse")
        };
        (load(dejavu::sans::regular()), load(dejavu::sans::bold()))
    })
}

/// The face for `bold`.
pub fn face(bold: bool) -> &'static Font {
    let f = fonts();
    if bold {
        &f.1
    } else {
        &f.0
    }
}

/// The glyph size for a line box `px` high: the em is 0.8 of the box, so
/// ascenders and descenders fit.
pub fn em_of(px: f32) -> f32 {
    px * 0.8
}

/// Width of `text` set in DejaVu Sans for a line box `px` high.
pub fn raster_width(text: &str, px: f32, bold: bool) -> f32 {
    let f = face(bold);
    let em = em_of(px);
    let mut w = 0.0;
    let mut prev: Option<char> = None;
    for ch in text.chars() {
        if let Some(p) = prev {
            w += f.horizontal_kern(p, ch, em).unwrap_or(0.0);
        }
        w += f.metrics(ch, em).advance_width;
        prev = Some(ch);
    }
    w
}

/// The module font size (32 or 48 px) the vector backend uses for a line
/// box `px` high.
pub fn module_px(px: f32) -> f32 {
    if px < 40.0 {
        32.0
    } else {
        48.0
    }
}

/// Width of `text` in the Waveshare module's font for `px`: every ASCII
/// character is half the font size wide (others are sent as `?`).
pub fn module_width(text: &str, px: f32) -> f32 {
    text.chars().count() as f32 * module_px(px) / 2.0
}

/// Width of `text` as `target` will draw it.
pub fn width(target: Target, text: &str, px: f32, bold: bool) -> f32 {
    match target {
        Target::Vector => module_width(text, px),
        _ => raster_width(text, px, bold),
    }
}

/// Splits `text` into lines no wider than `max` (at word boundaries; a word
/// wider than `max` stands alone).
pub fn wrap(target: Target, text: &str, px: f32, bold: bool, max: f32) -> Vec<String> {
    let mut lines = Vec::new();
    let mut cur = String::new();
    for word in text.split_whitespace() {
        let trial = if cur.is_empty() {
            word.to_string()
        } else {
            format!("{cur} {word}")
        };
        if !cur.is_empty() && width(target, &trial, px, bold) > max {
            lines.push(std::mem::take(&mut cur));
            cur = word.to_string();
        } else {
            cur = trial;
        }
    }
    if !cur.is_empty() {
        lines.push(cur);
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measures_and_wraps() {
        let a = raster_width("Card 1 of 3", 20.0, false);
        assert!(a > 60.0 && a < 140.0, "{a}");
        assert!(raster_width("Card", 20.0, true) > raster_width("Card", 20.0, false));
        assert_eq!(module_width("abcd", 32.0), 64.0);
        assert_eq!(module_width("ab", 64.0), 48.0);
        let lines = wrap(
            Target::Vector,
            "one two three four",
            32.0,
            false,
            16.0 * 9.0,
        );
        assert_eq!(lines, ["one two", "three", "four"]);
    }
}
