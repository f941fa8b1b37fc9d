//! The raster backend: a [`Scene`] painted anti-aliased into a tiny-skia
//! RGBA pixmap, and PNG bytes of it.
//!
//! Strokes have round caps and joins; text is DejaVu Sans rasterised by
//! fontdue ([`super::text`]) and blended as coverage; thumbnails are drawn
//! with bilinear filtering at the scene's opacity, clipped to their
//! rectangle.

use tiny_skia::{
    FillRule, FilterQuality, LineCap, LineJoin, Mask, Paint, PathBuilder, Pixmap, PixmapPaint,
    Rect, Stroke, Transform,
};

use crate::pipeline::thumbs::ThumbRing;

use super::text::{em_of, face};
use super::{Align, Prim, Rgba, Scene};

/// Why a scene could not be rasterised or encoded.
#[derive(Debug, thiserror::Error)]
pub enum RasterError {
    /// The size is zero or too large for tiny-skia.
    #[error("cannot make a {0}x{1} raster")]
    Size(u32, u32),
    /// PNG encoding failed.
    #[error("PNG encoding failed: {0}")]
    Png(String),
}

fn paint(c: Rgba) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(c.r, c.g, c.b, c.a);
    p.anti_alias = true;
    p
}

/// Paints `scene` into a new pixmap; `thumbs` resolves image slots (images
/// without a ring are skipped).
pub fn rasterize(scene: &Scene, thumbs: Option<&ThumbRing>) -> Result<Pixmap, RasterError> {
    let mut pm = Pixmap::new(scene.width, scene.height)
        .ok_or(RasterError::Size(scene.width, scene.height))?;
    let bg = scene.background;
    pm.fill(tiny_skia::Color::from_rgba8(bg.r, bg.g, bg.b, bg.a));
    for prim in &scene.prims {
        draw(&mut pm, prim, thumbs);
    }
    Ok(pm)
}

/// Paints `scene` and encodes it as PNG.
pub fn to_png(scene: &Scene, thumbs: Option<&ThumbRing>) -> Result<Vec<u8>, RasterError> {
    rasterize(scene, thumbs)?
        .encode_png()
        .map_err(|e| RasterError::Png(e.to_string()))
}

fn draw(pm: &mut Pixmap, prim: &Prim, thumbs: Option<&ThumbRing>) {
    let id = Transform::identity();
    match prim {
        Prim::Rect { rect, color } => {
            if let Some(r) = Rect::from_xywh(rect[0], rect[1], rect[2], rect[3]) {
                pm.fill_rect(r, &paint(*color), id, None);
            }
        }
        Prim::Polyline {
            pts,
            width,
            color,
            closed,
        } => {
            let mut pb = PathBuilder::new();
            let Some(first) = pts.first() else { return };
            pb.move_to(first.0, first.1);
            if pts.len() == 1 {
                pb.line_to(first.0 + 0.01, first.1);
            }
            for q in &pts[1..] {
                pb.line_to(q.0, q.1);
            }
            if *closed {
                pb.close();
            }
            if let Some(path) = pb.finish() {
                let stroke = Stroke {
                    width: *width,
                    line_cap: LineCap::Round,
                    line_join: LineJoin::Round,
                    ..Stroke::default()
                };
                pm.stroke_path(&path, &paint(*color), &stroke, id, None);
            }
        }
        Prim::Triangle { pts, color } => {
            let mut pb = PathBuilder::new();
            pb.move_to(pts[0].0, pts[0].1);
            pb.line_to(pts[1].0, pts[1].1);
            pb.line_to(pts[2].0, pts[2].1);
            pb.close();
            if let Some(path) = pb.finish() {
                pm.fill_path(&path, &paint(*color), FillRule::Winding, id, None);
            }
        }
        Prim::Circle { c, r, color, fill } => {
            if let Some(path) = PathBuilder::from_circle(c.0, c.1, r.max(0.5)) {
                if *fill {
                    pm.fill_path(&path, &paint(*color), FillRule::Winding, id, None);
                } else {
                    let stroke = Stroke {
                        width: 1.5,
                        ..Stroke::default()
                    };
                    pm.stroke_path(&path, &paint(*color), &stroke, id, None);
                }
            }
        }
        Prim::Text {
            x,
            y,
            text,
            px,
            bold,
            color,
            align,
        } => draw_text(pm, *x, *y, text, *px, *bold, *color, *align),
        Prim::Image {
            slot,
            place,
            clip,
            alpha,
        } => {
            let Some(t) = thumbs.and_then(|r| r.get(*slot)) else {
                return;
            };
            let Some(mut img) = Pixmap::new(t.width as u32, t.height as u32) else {
                return;
            };
            for (dst, src) in img
                .data_mut()
                .chunks_exact_mut(4)
                .zip(t.rgb.chunks_exact(3))
            {
                dst.copy_from_slice(&[src[0], src[1], src[2], 255]);
            }
            let mut mask = Mask::new(pm.width(), pm.height());
            if let (Some(m), Some(r)) = (
                mask.as_mut(),
                Rect::from_xywh(clip[0], clip[1], clip[2], clip[3]),
            ) {
                let path = PathBuilder::from_rect(r);
                m.fill_path(&path, FillRule::Winding, true, id);
            }
            let pp = PixmapPaint {
                opacity: f32::from(*alpha) / 255.0,
                quality: FilterQuality::Bilinear,
                ..PixmapPaint::default()
            };
            let tr = Transform::from_row(place.2, 0.0, 0.0, place.2, place.0, place.1);
            pm.draw_pixmap(0, 0, img.as_ref(), &pp, tr, mask.as_ref());
        }
    }
}

/// Blends one line of text, top at `y`, anchored by `align` at `x`.
#[allow(clippy::too_many_arguments)]
fn draw_text(
    pm: &mut Pixmap,
    x: f32,
    y: f32,
    text: &str,
    px: f32,
    bold: bool,
    color: Rgba,
    align: Align,
) {
    let font = face(bold);
    let em = em_of(px);
    let w = super::text::raster_width(text, px, bold);
    let mut pen = match align {
        Align::Left => x,
        Align::Center => x - w / 2.0,
        Align::Right => x - w,
    };
    let ascent = font
        .horizontal_line_metrics(em)
        .map_or(em * 0.8, |m| m.ascent);
    // Centre the em's ascent-descent box in the line box.
    let baseline = y + (px - em) / 2.0 + ascent;
    let (pw, ph) = (pm.width() as i32, pm.height() as i32);
    let data = pm.data_mut();
    let mut prev: Option<char> = None;
    for ch in text.chars() {
        if let Some(p) = prev {
            pen += font.horizontal_kern(p, ch, em).unwrap_or(0.0);
        }
        let (m, cov) = font.rasterize(ch, em);
        let gx = (pen + m.xmin as f32).round() as i32;
        let gy = (baseline - m.height as f32 - m.ymin as f32).round() as i32;
        for row in 0..m.height {
            let yy = gy + row as i32;
            if yy < 0 || yy >= ph {
                continue;
            }
            for col in 0..m.width {
                let xx = gx + col as i32;
                if xx < 0 || xx >= pw {
                    continue;
                }
                let a = u32::from(cov[row * m.width + col]) * u32::from(color.a) / 255;
                if a == 0 {
                    continue;
                }
                let i = (yy as usize * pw as usize + xx as usize) * 4;
                // Premultiplied source-over.
                let src = [color.r, color.g, color.b];
                for c in 0..3 {
                    let s = u32::from(src[c]) * a / 255;
                    let d = u32::from(data[i + c]);
                    data[i + c] = (s + d * (255 - a) / 255).min(255) as u8;
                }
                let d = u32::from(data[i + 3]);
                data[i + 3] = (a + d * (255 - a) / 255).min(255) as u8;
            }
        }
        pen += m.advance_width;
        prev = Some(ch);
    }
}

/// The 8-bit luma of every pixel of `pm` composited over white, row-major.
pub fn luma_over_white(pm: &Pixmap) -> Vec<u8> {
    pm.data()
        .chunks_exact(4)
        .map(|p| {
            // Premultiplied: over white adds (255 - a).
            let inv = 255 - u32::from(p[3]);
            let r = (u32::from(p[0]) + inv).min(255) as u8;
            let g = (u32::from(p[1]) + inv).min(255) as u8;
            let b = (u32::from(p[2]) + inv).min(255) as u8;
            crate::pipeline::image::luma_of(r, g, b)
        })
        .collect()
}
