//! The vector backend: a [`Scene`] as a [`VectorList`] for panels that draw
//! primitives themselves (the Waveshare 4.3" UART module: lines, filled
//! triangles, circles, rectangles, text in its own 32/48 px fonts, 4 greys).
//!
//! - colours become the nearest of the 4 grey levels by luma, after
//!   compositing their alpha over white (the layout already uses the exact
//!   levels for this profile);
//! - a wide polyline is one wide `Line` per segment plus a filled `Circle`
//!   at each inner vertex, so bends have round joins as in the raster;
//! - text goes out with its size class (1 → 32 px, 2 → 48 px) and its
//!   left edge computed from the module's fixed glyph width; non-ASCII is
//!   replaced by the layout (the module would draw `?`);
//! - images are never laid out for this profile and are skipped.

use kinogram_hal::{Cmd, Gray, VectorList};

use super::text::{module_px, module_width};
use super::{Align, Prim, Rgba, Scene};

/// The grey level of `c` over white.
pub fn grey_of(c: Rgba) -> Gray {
    let a = u32::from(c.a);
    let l = (u32::from(c.luma()) * a + 255 * (255 - a)) / 255;
    Gray::new(((l + 42) / 85).min(3) as u8)
}

fn ip(p: (f32, f32)) -> (i32, i32) {
    (p.0.round() as i32, p.1.round() as i32)
}

/// The scene as panel primitives.
pub fn to_vector(scene: &Scene) -> VectorList {
    let mut v = VectorList::new();
    v.push(Cmd::Clear(grey_of(scene.background)));
    for prim in &scene.prims {
        match prim {
            Prim::Rect { rect, color } => {
                let (x, y) = ip((rect[0], rect[1]));
                let (x1, y1) = ip((rect[0] + rect[2], rect[1] + rect[3]));
                if x1 > x && y1 > y {
                    v.push(Cmd::Rect {
                        origin: (x, y),
                        size: ((x1 - x) as u32, (y1 - y) as u32),
                        color: grey_of(*color),
                        fill: true,
                    });
                }
            }
            Prim::Polyline {
                pts,
                width,
                color,
                closed,
            } => {
                let g = grey_of(*color);
                let w = width.round().max(1.0) as u32;
                let mut segs: Vec<((i32, i32), (i32, i32))> =
                    pts.windows(2).map(|s| (ip(s[0]), ip(s[1]))).collect();
                if *closed && pts.len() > 2 {
                    segs.push((ip(pts[pts.len() - 1]), ip(pts[0])));
                }
                for &(a, b) in &segs {
                    if a != b {
                        v.push(Cmd::Line {
                            from: a,
                            to: b,
                            width: w,
                            color: g,
                        });
                    }
                }
                if w > 2 {
                    let r = w / 2;
                    for p in pts {
                        v.push(Cmd::Circle {
                            center: ip(*p),
                            radius: r,
                            color: g,
                            fill: true,
                        });
                    }
                }
            }
            Prim::Triangle { pts, color } => {
                v.push(Cmd::Triangle {
                    points: pts.map(ip),
                    color: grey_of(*color),
                });
            }
            Prim::Circle { c, r, color, fill } => {
                v.push(Cmd::Circle {
                    center: ip(*c),
                    radius: r.round().max(1.0) as u32,
                    color: grey_of(*color),
                    fill: *fill,
                });
            }
            Prim::Text {
                x,
                y,
                text,
                px,
                color,
                align,
                ..
            } => {
                let w = module_width(text, *px);
                let left = match align {
                    Align::Left => *x,
                    Align::Center => x - w / 2.0,
                    Align::Right => x - w,
                };
                let fpx = module_px(*px);
                let top = y + (px - fpx) / 2.0;
                v.push(Cmd::Text {
                    origin: ip((left, top)),
                    text: text.clone(),
                    size: if fpx > 40.0 { 2 } else { 1 },
                    color: grey_of(*color),
                });
            }
            Prim::Image { .. } => {}
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greys_composite_over_white() {
        assert_eq!(grey_of(Rgba::grey(0)), Gray::BLACK);
        assert_eq!(grey_of(Rgba::grey(90)), Gray::DARK);
        assert_eq!(grey_of(Rgba::grey(0).with_alpha(0)), Gray::WHITE);
        assert_eq!(grey_of(Rgba::grey(0).with_alpha(100)), Gray::LIGHT);
    }

    #[test]
    fn wide_polylines_get_round_joins_and_text_its_class() {
        let scene = Scene {
            width: 100,
            height: 100,
            background: Rgba::grey(255),
            prims: vec![
                Prim::Polyline {
                    pts: vec![(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)],
                    width: 6.0,
                    color: Rgba::grey(0),
                    closed: false,
                },
                Prim::Text {
                    x: 50.0,
                    y: 0.0,
                    text: "ab".into(),
                    px: 48.0,
                    bold: true,
                    color: Rgba::grey(0),
                    align: Align::Center,
                },
            ],
        };
        let v = to_vector(&scene);
        let lines = v
            .cmds
            .iter()
            .filter(|c| matches!(c, Cmd::Line { width: 6, .. }))
            .count();
        let dots = v
            .cmds
            .iter()
            .filter(|c| matches!(c, Cmd::Circle { radius: 3, .. }))
            .count();
        assert_eq!((lines, dots), (2, 3));
        assert!(v.cmds.contains(&Cmd::Text {
            origin: (26, 0),
            text: "ab".into(),
            size: 2,
            color: Gray::BLACK
        }));
    }
}
