//! The one layout pass: a [`Sheet`] and a [`Profile`] in, a [`Scene`] out.
//!
//! A card is a header (title and time range in large type; the recording's
//! time and the clip length below), a figure panel showing the card's view
//! of the working frame (ghost poses, particles, arrows), a legend (one
//! swatch per part with an arrow and a line on what brightness, dots and
//! faded figures mean) to the right on landscape outputs and below on
//! portrait ones, and the card's notes at the bottom. The overview is the
//! segmentation curve with its boundaries above a strip of one thumbnail per
//! sub-action. A status screen is a big centred title, a few lines and an
//! optional progress bar.
//!
//! Sizes scale with the output's short side (`u` = short side / 600); grey
//! outputs use bigger text and thicker arrows so a 4.3" panel reads from a
//! metre away, and colours become the parts' grey levels with black
//! outlines (brightness-for-speed is a colour-only cue: four greys cannot
//! carry it next to the part's own level). The vector profile sets text in
//! the module's 32/48 px fonts and draws ghosts as outlines and stick
//! figures, since the module takes no bitmap.

use crate::pipeline::depict::{
    part_label, part_style, Arrow, Card, Ghost, GhostRole, Overview, StatusKind, StatusScreen,
    BRIGHT_MAX,
};
use crate::pipeline::parts::{Part, Pt, COORD_ONE};
use crate::pipeline::session::{tenths, SessionSummary};
use crate::pipeline::thumbs::ThumbRing;

use super::text::{width, wrap};
use super::{Align, Prim, Profile, Rgba, Scene, Sheet, Target};

/// Ink: text, outlines.
const INK: Rgba = Rgba::rgb(0x1E, 0x22, 0x28);
/// Secondary text.
const MUTED: Rgba = Rgba::rgb(0x5F, 0x66, 0x70);
/// The figure panel's background on colour outputs.
const PANEL: Rgba = Rgba::rgb(0xF4, 0xF1, 0xEA);
/// Paper.
const PAPER: Rgba = Rgba::rgb(0xFF, 0xFF, 0xFF);
/// Warm accent for notes.
const NOTE: Rgba = Rgba::rgb(0xB0, 0x3A, 0x2E);

/// Sizes derived from a profile.
#[derive(Debug, Clone, Copy)]
struct Style {
    target: Target,
    w: f32,
    h: f32,
    margin: f32,
    small: f32,
    normal: f32,
    large: f32,
    arrow_w: f32,
    outline: f32,
    dot: f32,
    thin: f32,
}

impl Style {
    fn of(p: &Profile) -> Self {
        let (w, h) = (p.width.max(1) as f32, p.height.max(1) as f32);
        let u = w.min(h) / 600.0;
        let (small, normal, large, arrow_w) = match p.target {
            Target::Colour => (15.0 * u, 19.0 * u, 28.0 * u, 9.0 * u),
            Target::Grey => (24.0 * u, 30.0 * u, 42.0 * u, 15.0 * u),
            Target::Print => (30.0 * u, 36.0 * u, 46.0 * u, 16.0 * u),
            Target::Vector => (32.0, 32.0, 48.0, 14.0 * u),
        };
        Self {
            target: p.target,
            w,
            h,
            margin: 16.0 * u,
            small,
            normal,
            large,
            arrow_w: arrow_w.max(3.0),
            outline: (if p.target == Target::Colour { 1.6 } else { 2.5 } * u).max(1.0),
            dot: (if p.target == Target::Colour { 2.4 } else { 3.2 } * u).max(1.0),
            thin: (1.2 * u).max(1.0),
        }
    }

    fn grey(&self) -> bool {
        self.target != Target::Colour
    }

    /// Secondary text: grey, or black where one bit would dither it.
    fn muted(&self) -> Rgba {
        match self.target {
            Target::Colour => MUTED,
            Target::Print => INK,
            _ => Rgba::grey(85),
        }
    }

    fn text_w(&self, text: &str, px: f32, bold: bool) -> f32 {
        width(self.target, text, px, bold)
    }

    /// The fill of `part` at `brightness` (0..=255).
    fn part_fill(&self, part: Part, brightness: u8) -> Rgba {
        let st = part_style(part);
        if self.target == Target::Print {
            // One bit: light parts white, dark parts black (both outlined).
            return Rgba::grey(if st.grey >= 2 { 255 } else { 0 });
        }
        if self.grey() {
            return Rgba::grey(st.grey * 85);
        }
        let base = Rgba::rgb(st.rgb[0], st.rgb[1], st.rgb[2]);
        let b = f32::from(brightness) / f32::from(BRIGHT_MAX);
        // Slow: a dark shade of the hue; fast: the hue lifted toward white.
        let dark = base.mix(Rgba::rgb(0, 0, 0), 0.45);
        let bright = base.mix(PAPER, 0.3);
        if b < 0.6 {
            dark.mix(base, b / 0.6)
        } else {
            base.mix(bright, (b - 0.6) / 0.4)
        }
    }

    /// Separators and dashes the module fonts cannot draw.
    fn s(&self, text: &str) -> String {
        if self.target == Target::Vector {
            text.replace('\u{2013}', "-")
                .replace('\u{b7}', "|")
                .replace('\u{d7}', "x")
                .replace('\u{b0}', "")
        } else {
            text.to_string()
        }
    }
}

/// Lays out `sheet` for `profile`. `thumbs` gives the ghost and strip
/// bitmaps (ignored by the vector profile).
pub fn layout(sheet: Sheet<'_>, profile: &Profile, thumbs: Option<&ThumbRing>) -> Scene {
    let st = Style::of(profile);
    let thumbs = if st.target == Target::Vector {
        None
    } else {
        thumbs
    };
    let mut out = Scene {
        width: profile.width,
        height: profile.height,
        background: PAPER,
        prims: Vec::new(),
    };
    match sheet {
        Sheet::Card(c) => card(&st, c, thumbs, &mut out.prims),
        Sheet::Overview(o) => overview(&st, o, thumbs, &mut out.prims),
        Sheet::Status(s) => status(&st, s, &mut out.prims),
        Sheet::Summary(s) => summary(&st, s, &mut out.prims),
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn text(p: &mut Vec<Prim>, x: f32, y: f32, t: String, px: f32, bold: bool, c: Rgba, a: Align) {
    p.push(Prim::Text {
        x,
        y,
        text: t,
        px,
        bold,
        color: c,
        align: a,
    });
}

/// Header: title left, range right (large), time and clip below. Returns
/// the y below it.
fn header(st: &Style, title: &str, range: &str, sub: &str, p: &mut Vec<Prim>) -> f32 {
    let m = st.margin;
    let mut y = m * 0.8;
    let range = st.s(range);
    let rw = st.text_w(&range, st.large, true);
    let tw = st.text_w(title, st.large, true);
    text(p, m, y, title.to_string(), st.large, true, INK, Align::Left);
    if tw + rw + 2.0 * m < st.w - m {
        text(p, st.w - m, y, range, st.large, false, INK, Align::Right);
        y += st.large * 1.1;
    } else {
        y += st.large * 1.1;
        text(p, m, y, range, st.normal, false, INK, Align::Left);
        y += st.normal * 1.1;
    }
    let sub = st.s(sub);
    for line in wrap(st.target, &sub, st.small, false, st.w - 2.0 * m) {
        text(p, m, y, line, st.small, false, st.muted(), Align::Left);
        y += st.small * 1.15;
    }
    y += m * 0.4;
    p.push(Prim::Rect {
        rect: [m, y, st.w - 2.0 * m, st.thin.max(2.0)],
        color: if st.grey() {
            INK
        } else {
            MUTED.with_alpha(120)
        },
    });
    y + st.thin.max(2.0) + m * 0.6
}

/// Maps Q4 working coordinates into a figure rectangle.
#[derive(Debug, Clone, Copy)]
struct Map {
    ox: f32,
    oy: f32,
    s: f32,
}

impl Map {
    /// Fits the view `(x0, y0, x1, y1)` (Q4) into `rect`, growing the view
    /// to the rectangle's aspect within the `working` frame where possible.
    fn fit(view: (i32, i32, i32, i32), working: (usize, usize), rect: [f32; 4]) -> Map {
        let q = COORD_ONE as f32;
        let (mut x0, mut y0) = (view.0 as f32 / q, view.1 as f32 / q);
        let (mut x1, mut y1) = (view.2 as f32 / q, view.3 as f32 / q);
        let (fw, fh) = (working.0.max(1) as f32, working.1.max(1) as f32);
        let (vw, vh) = ((x1 - x0).max(1.0), (y1 - y0).max(1.0));
        let aspect = rect[2] / rect[3].max(1.0);
        if vw / vh < aspect {
            let nw = vh * aspect;
            let cx = (x0 + x1) / 2.0;
            x0 = cx - nw / 2.0;
            x1 = cx + nw / 2.0;
            if x0 < 0.0 && x1 - x0 <= fw {
                x1 -= x0;
                x0 = 0.0;
            } else if x1 > fw && x1 - x0 <= fw {
                x0 -= x1 - fw;
                x1 = fw;
            }
        } else {
            let nh = vw / aspect;
            let cy = (y0 + y1) / 2.0;
            y0 = cy - nh / 2.0;
            y1 = cy + nh / 2.0;
            if y0 < 0.0 && y1 - y0 <= fh {
                y1 -= y0;
                y0 = 0.0;
            } else if y1 > fh && y1 - y0 <= fh {
                y0 -= y1 - fh;
                y1 = fh;
            }
        }
        let s = (rect[2] / (x1 - x0).max(1.0)).min(rect[3] / (y1 - y0).max(1.0));
        let ox = rect[0] + (rect[2] - (x1 - x0) * s) / 2.0 - x0 * s;
        let oy = rect[1] + (rect[3] - (y1 - y0) * s) / 2.0 - y0 * s;
        Map { ox, oy, s }
    }

    fn pt(&self, p: Pt) -> (f32, f32) {
        let q = COORD_ONE as f32;
        (
            self.ox + p.x as f32 / q * self.s,
            self.oy + p.y as f32 / q * self.s,
        )
    }
}

/// A card.
fn card(st: &Style, c: &Card, thumbs: Option<&ThumbRing>, p: &mut Vec<Prim>) {
    let m = st.margin;
    let sub = format!("{}  \u{b7}  {}", c.header.time, c.header.clip);
    let top = header(st, &c.header.title, &c.header.range, &sub, p);
    let portrait = st.h > st.w * 1.05;

    // Notes at the bottom.
    let mut note_lines = Vec::new();
    for n in &c.notes {
        note_lines.extend(wrap(st.target, &st.s(n), st.normal, false, st.w - 2.0 * m));
    }
    let notes_h = if note_lines.is_empty() {
        0.0
    } else {
        note_lines.len() as f32 * st.normal * 1.15 + m * 0.5
    };
    let bottom = st.h - m - notes_h;

    // Legend entries.
    let swatch = st.arrow_w * 3.2;
    let gap = m * 0.6;
    let row = st.normal * 1.35;
    let labels: Vec<String> = c.legend.iter().map(|p| part_label(*p, c.sides)).collect();
    let mut hints: Vec<String> = Vec::new();
    if !c.arrows.is_empty() && st.target == Target::Colour {
        hints.push("brighter = faster".to_string());
    }
    if !c.particles.is_empty() {
        hints.push("dots: finer motion".to_string());
    }
    if !c.ghosts.is_empty() {
        hints.push("faded: middle and end pose".to_string());
    }
    let label_w = labels
        .iter()
        .map(|l| st.text_w(l, st.normal, false))
        .fold(0.0, f32::max);
    let hint_w = hints
        .iter()
        .map(|h| st.text_w(h, st.small, false))
        .fold(0.0, f32::max);

    let (fig, legend_origin, legend_cols) = if portrait {
        let cols = if labels.len() > 3 { 2 } else { 1 };
        let rows = labels.len().div_ceil(cols);
        let legend_h = rows as f32 * row + hints.len() as f32 * st.small * 1.2 + m * 0.5;
        let fig_h = (bottom - top - legend_h - m * 0.5).max(st.h * 0.3);
        (
            [m, top, st.w - 2.0 * m, fig_h],
            (m, top + fig_h + m * 0.6),
            cols,
        )
    } else {
        let lw = (swatch + gap + label_w)
            .max(hint_w)
            .clamp(st.w * 0.16, st.w * 0.34);
        (
            [m, top, st.w - 3.0 * m - lw, bottom - top],
            (st.w - m - lw, top + m * 0.2),
            1,
        )
    };

    // Figure panel.
    p.push(Prim::Rect {
        rect: fig,
        color: if st.grey() { PAPER } else { PANEL },
    });
    let map = Map::fit(c.view, c.working, fig);
    for g in &c.ghosts {
        ghost(st, g, &map, fig, thumbs, p);
    }
    // Particles: older ones fainter.
    for pa in &c.particles {
        let col = if st.grey() {
            INK
        } else {
            let a = 70 + u32::from(pa.age) * 170 / 255;
            st.part_fill(pa.part, 200)
                .with_alpha(u8::try_from(a).unwrap_or(255))
        };
        p.push(Prim::Circle {
            c: map.pt(pa.at),
            r: st.dot,
            color: col,
            fill: true,
        });
    }
    for a in &c.arrows {
        arrow(st, a, &map, p);
    }
    // Panel frame.
    frame_rect(st, fig, p);

    // Legend.
    let (lx, mut ly) = legend_origin;
    let col_w = if legend_cols > 1 {
        (st.w - 2.0 * m) / legend_cols as f32
    } else {
        st.w
    };
    if c.legend.is_empty() {
        text(
            p,
            lx,
            ly,
            "no arrows".to_string(),
            st.normal,
            false,
            MUTED,
            Align::Left,
        );
        ly += row;
    }
    for (i, part) in c.legend.iter().enumerate() {
        let (cx, cy) = (
            lx + (i % legend_cols) as f32 * col_w,
            ly + (i / legend_cols) as f32 * row,
        );
        let mid = cy + st.normal * 0.55;
        swatch_arrow(st, *part, (cx, mid), swatch, p);
        text(
            p,
            cx + swatch + gap,
            cy,
            part_label(*part, c.sides),
            st.normal,
            false,
            INK,
            Align::Left,
        );
    }
    ly += c.legend.len().div_ceil(legend_cols) as f32 * row + m * 0.3;
    for h in hints {
        text(
            p,
            lx,
            ly,
            st.s(&h),
            st.small,
            false,
            st.muted(),
            Align::Left,
        );
        ly += st.small * 1.2;
    }

    // Notes.
    let mut ny = bottom + m * 0.5;
    for line in note_lines {
        text(
            p,
            m,
            ny,
            line,
            st.normal,
            true,
            if st.grey() { INK } else { NOTE },
            Align::Left,
        );
        ny += st.normal * 1.15;
    }
}

fn frame_rect(st: &Style, r: [f32; 4], p: &mut Vec<Prim>) {
    p.push(Prim::Polyline {
        pts: vec![
            (r[0], r[1]),
            (r[0] + r[2], r[1]),
            (r[0] + r[2], r[1] + r[3]),
            (r[0], r[1] + r[3]),
        ],
        width: st.thin,
        color: if st.grey() {
            INK
        } else {
            MUTED.with_alpha(140)
        },
        closed: true,
    });
}

/// A ghost: the thumbnail where there is one (raster outputs), else the
/// outline and the stick figure.
fn ghost(
    st: &Style,
    g: &Ghost,
    map: &Map,
    fig: [f32; 4],
    thumbs: Option<&ThumbRing>,
    p: &mut Vec<Prim>,
) {
    let end = g.role == GhostRole::End;
    if let (Some((slot, _)), Some(ring)) = (g.thumb, thumbs) {
        if ring.get(slot).is_some() {
            let k = ring.factor() as f32;
            let alpha = match (end, st.target) {
                (true, Target::Colour) => 150,
                (false, Target::Colour) => 80,
                (true, Target::Print) => 70,
                (false, Target::Print) => 35,
                (true, _) => 110,
                (false, _) => 60,
            };
            p.push(Prim::Image {
                slot,
                place: (map.ox, map.oy, map.s * k),
                clip: fig,
                alpha,
            });
            return;
        }
    }
    // One bit cannot fade: the print draws both poses in black, the
    // middle one thinner.
    let col = match (end, st.target) {
        (true, Target::Colour) => MUTED.with_alpha(150),
        (false, Target::Colour) => MUTED.with_alpha(90),
        (_, Target::Print) => Rgba::grey(0),
        (true, _) => Rgba::grey(85),
        (false, _) => Rgba::grey(170),
    };
    if g.outline.len() >= 3 {
        p.push(Prim::Polyline {
            pts: g.outline.iter().map(|q| map.pt(*q)).collect(),
            width: st.thin * 1.5,
            color: col,
            closed: true,
        });
    }
    let w = if st.target == Target::Print && !end {
        st.thin
    } else {
        (st.arrow_w * 0.45).max(2.0)
    };
    for (i, seg) in g.stick.iter().enumerate() {
        let Some((a, b)) = seg else { continue };
        if i == Part::Head.index() {
            let (pa, pb) = (map.pt(*a), map.pt(*b));
            let c = ((pa.0 + pb.0) / 2.0, (pa.1 + pb.1) / 2.0);
            let r = ((pa.0 - pb.0).hypot(pa.1 - pb.1) / 2.0).max(2.0);
            p.push(Prim::Circle {
                c,
                r,
                color: col,
                fill: false,
            });
        } else {
            p.push(Prim::Polyline {
                pts: vec![map.pt(*a), map.pt(*b)],
                width: w,
                color: col,
                closed: false,
            });
        }
    }
}

/// The arrowhead triangle at `tip` pointing along `dir` (unit).
fn head(tip: (f32, f32), dir: (f32, f32), len: f32, half: f32) -> [(f32, f32); 3] {
    let base = (tip.0 - dir.0 * len, tip.1 - dir.1 * len);
    let n = (-dir.1, dir.0);
    [
        tip,
        (base.0 + n.0 * half, base.1 + n.1 * half),
        (base.0 - n.0 * half, base.1 - n.1 * half),
    ]
}

/// Grows a triangle by `d` around its centroid (for its outline).
fn grow(t: [(f32, f32); 3], d: f32) -> [(f32, f32); 3] {
    let c = (
        (t[0].0 + t[1].0 + t[2].0) / 3.0,
        (t[0].1 + t[1].1 + t[2].1) / 3.0,
    );
    t.map(|q| {
        let (dx, dy) = (q.0 - c.0, q.1 - c.1);
        let l = dx.hypot(dy).max(1e-3);
        (q.0 + dx / l * d * 1.8, q.1 + dy / l * d * 1.8)
    })
}

fn arrow(st: &Style, a: &Arrow, map: &Map, p: &mut Vec<Prim>) {
    let pts: Vec<(f32, f32)> = a.points.iter().map(|q| map.pt(*q)).collect();
    if pts.len() < 2 {
        return;
    }
    let total: f32 = pts
        .windows(2)
        .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
        .sum();
    if total < 1.0 {
        return;
    }
    // Short arrows get thinner, so the head does not swallow them.
    let w = st.arrow_w.min((total / 4.0).max(st.arrow_w * 0.4));
    let head_len = (w * 2.6).min(total * 0.6);
    let half = w * 1.5;
    // Cut the body where the head starts; the head points along the chord of
    // its last `head_len`.
    let cut = total - head_len * 0.7;
    let mut body = vec![pts[0]];
    let mut bright = vec![a.brightness[0]];
    let mut run = 0.0;
    let tip = pts[pts.len() - 1];
    let mut back = pts[0];
    for (i, wn) in pts.windows(2).enumerate() {
        let l = (wn[1].0 - wn[0].0).hypot(wn[1].1 - wn[0].1);
        if run + l >= cut {
            let t = ((cut - run) / l.max(1e-3)).clamp(0.0, 1.0);
            body.push((
                wn[0].0 + (wn[1].0 - wn[0].0) * t,
                wn[0].1 + (wn[1].1 - wn[0].1) * t,
            ));
            bright.push(a.brightness[i + 1]);
            break;
        }
        run += l;
        body.push(wn[1]);
        bright.push(a.brightness[i + 1]);
    }
    let mut acc = 0.0;
    for wn in pts.windows(2).rev() {
        acc += (wn[1].0 - wn[0].0).hypot(wn[1].1 - wn[0].1);
        back = wn[0];
        if acc >= head_len {
            break;
        }
    }
    let (dx, dy) = (tip.0 - back.0, tip.1 - back.1);
    let dl = dx.hypot(dy).max(1e-3);
    let tri = head(tip, (dx / dl, dy / dl), head_len, half);
    let ink = if st.grey() { Rgba::grey(0) } else { INK };
    // Outline first, then the fill by brightness.
    p.push(Prim::Polyline {
        pts: body.clone(),
        width: w + 2.0 * st.outline,
        color: ink,
        closed: false,
    });
    p.push(Prim::Triangle {
        pts: grow(tri, st.outline),
        color: ink,
    });
    if st.grey() {
        p.push(Prim::Polyline {
            pts: body,
            width: w,
            color: st.part_fill(a.part, BRIGHT_MAX),
            closed: false,
        });
    } else {
        for (i, seg) in body.windows(2).enumerate() {
            let b = ((u16::from(bright[i]) + u16::from(bright[i + 1])) / 2) as u8;
            p.push(Prim::Polyline {
                pts: seg.to_vec(),
                width: w,
                color: st.part_fill(a.part, b),
                closed: false,
            });
        }
    }
    let last_b = *a.brightness.last().unwrap_or(&BRIGHT_MAX);
    p.push(Prim::Triangle {
        pts: tri,
        color: st.part_fill(a.part, last_b),
    });
}

/// A short horizontal arrow for the legend, centred vertically on `at.1`.
fn swatch_arrow(st: &Style, part: Part, at: (f32, f32), len: f32, p: &mut Vec<Prim>) {
    let w = st.arrow_w * 0.8;
    let hl = (w * 2.2).min(len * 0.5);
    let y = at.1;
    let body_end = at.0 + len - hl * 0.7;
    let tri = head((at.0 + len, y), (1.0, 0.0), hl, w * 1.4);
    let ink = if st.grey() { Rgba::grey(0) } else { INK };
    p.push(Prim::Polyline {
        pts: vec![(at.0 + w / 2.0, y), (body_end, y)],
        width: w + 2.0 * st.outline,
        color: ink,
        closed: false,
    });
    p.push(Prim::Triangle {
        pts: grow(tri, st.outline),
        color: ink,
    });
    let fill = st.part_fill(part, 180);
    p.push(Prim::Polyline {
        pts: vec![(at.0 + w / 2.0, y), (body_end, y)],
        width: w,
        color: fill,
        closed: false,
    });
    p.push(Prim::Triangle {
        pts: tri,
        color: fill,
    });
}

/// The overview: curve with boundaries, then the thumbnail strip.
fn overview(st: &Style, o: &Overview, thumbs: Option<&ThumbRing>, p: &mut Vec<Prim>) {
    let m = st.margin;
    let sub = format!(
        "{}  \u{b7}  {}  \u{b7}  {} sub-actions",
        o.header.time,
        o.header.clip,
        o.strip.len()
    );
    let top = header(st, &o.header.title, &o.header.range, &sub, p);
    let mut note_y = st.h - m;
    for n in o.notes.iter().rev() {
        note_y -= st.normal * 1.2;
        text(
            p,
            m,
            note_y,
            st.s(n),
            st.normal,
            true,
            if st.grey() { INK } else { NOTE },
            Align::Left,
        );
    }
    let avail = note_y - top - m * 0.5;
    let plot = [m, top, st.w - 2.0 * m, avail * 0.42];
    p.push(Prim::Rect {
        rect: plot,
        color: if st.grey() { PAPER } else { PANEL },
    });
    let frames = o.frames.max(1) as f32;
    let x_of = |f: f32| plot[0] + f / frames * plot[2];
    let label_h = st.small * 1.2;
    let inner_top = plot[1] + label_h + m * 0.3;
    let inner_h = plot[3] - label_h - m * 0.6 - st.small * 1.2;
    let inner_bottom = inner_top + inner_h;
    // Sub-action numbers centred in their spans, boundaries as lines.
    for (i, s) in o.strip.iter().enumerate() {
        let cx = x_of((s.frames.0 + s.frames.1) as f32 / 2.0);
        text(
            p,
            cx,
            plot[1] + m * 0.2,
            format!("{}", i + 1),
            st.small,
            true,
            INK,
            Align::Center,
        );
    }
    for &b in &o.boundaries {
        let x = x_of(b as f32);
        p.push(Prim::Polyline {
            pts: vec![(x, inner_top - m * 0.2), (x, inner_bottom)],
            width: st.thin * 1.5,
            color: if st.grey() { INK } else { NOTE.with_alpha(200) },
            closed: false,
        });
    }
    if !o.curve.is_empty() {
        let max = o.curve.iter().copied().max().unwrap_or(1).max(1) as f32;
        let n = o.curve.len();
        let stride = (n as f32 / plot[2].max(1.0)).ceil().max(1.0) as usize;
        let pts: Vec<(f32, f32)> = (0..n)
            .step_by(stride)
            .map(|i| {
                (
                    x_of(i as f32 + 0.5),
                    inner_bottom - o.curve[i] as f32 / max * inner_h,
                )
            })
            .collect();
        p.push(Prim::Polyline {
            pts,
            width: (st.arrow_w * 0.3).max(2.0),
            color: if st.grey() {
                INK
            } else {
                Rgba::rgb(0x15, 0x65, 0xC0)
            },
            closed: false,
        });
    }
    // Time ticks.
    text(
        p,
        plot[0] + m * 0.3,
        inner_bottom + m * 0.15,
        "0 s".to_string(),
        st.small,
        false,
        MUTED,
        Align::Left,
    );
    text(
        p,
        plot[0] + plot[2] - m * 0.3,
        inner_bottom + m * 0.15,
        st.s(o.header.clip.trim_start_matches("clip ")),
        st.small,
        false,
        MUTED,
        Align::Right,
    );
    frame_rect(st, plot, p);
    text(
        p,
        plot[0] + plot[2] / 2.0,
        inner_bottom + m * 0.15,
        "change of movement over time".to_string(),
        st.small,
        false,
        MUTED,
        Align::Center,
    );

    // Strip.
    let n = o.strip.len().max(1);
    let strip_top = plot[1] + plot[3] + m;
    let strip_h = note_y - strip_top - m * 0.3;
    let cols = n.min(if st.w > st.h { 6 } else { 3 });
    let rows = n.div_ceil(cols).min(3);
    let cell_w = (st.w - 2.0 * m) / cols as f32;
    let cell_h = strip_h / rows as f32;
    let lab = st.small * 1.25;
    for (i, s) in o.strip.iter().enumerate().take(cols * rows) {
        let (cx, cy) = (
            m + (i % cols) as f32 * cell_w,
            strip_top + (i / cols) as f32 * cell_h,
        );
        let bw = cell_w - m * 0.5;
        let bh = cell_h - lab - m * 0.4;
        let mut drew = false;
        if let (Some((slot, _)), Some(ring)) = (s.thumb, thumbs) {
            if ring.get(slot).is_some() {
                let (tw, th) = ring.thumb_size();
                let sc = (bw / tw as f32).min(bh / th as f32);
                let (iw, ih) = (tw as f32 * sc, th as f32 * sc);
                let (ix, iy) = (cx + (bw - iw) / 2.0, cy + (bh - ih) / 2.0);
                p.push(Prim::Image {
                    slot,
                    place: (ix, iy, sc),
                    clip: [ix, iy, iw, ih],
                    alpha: 255,
                });
                frame_rect(st, [ix, iy, iw, ih], p);
                drew = true;
            }
        }
        if !drew {
            frame_rect(st, [cx, cy, bw, bh], p);
            text(
                p,
                cx + bw / 2.0,
                cy + bh / 2.0 - st.large / 2.0,
                format!("{}", i + 1),
                st.large,
                true,
                MUTED,
                Align::Center,
            );
        }
        text(
            p,
            cx + bw / 2.0,
            cy + bh + m * 0.15,
            st.s(&s.label),
            st.small,
            false,
            INK,
            Align::Center,
        );
    }
}

/// A status screen.
fn status(st: &Style, s: &StatusScreen, p: &mut Vec<Prim>) {
    let m = st.margin;
    let big = if st.target == Target::Vector {
        48.0
    } else {
        st.large * 1.7
    };
    let mut lines = Vec::new();
    for l in &s.lines {
        lines.extend(wrap(st.target, &st.s(l), st.normal, false, st.w - 4.0 * m));
    }
    let total = big * 1.3
        + lines.len() as f32 * st.normal * 1.3
        + if s.progress.is_some() {
            st.normal * 2.0
        } else {
            0.0
        };
    let mut y = (st.h - total) / 2.0;
    let error = matches!(s.kind, StatusKind::Error(_));
    if error {
        p.push(Prim::Rect {
            rect: [0.0, 0.0, st.w, m * 0.8],
            color: if st.grey() { INK } else { NOTE },
        });
    }
    if matches!(s.kind, StatusKind::Recording { .. }) {
        let r = big * 0.3;
        let tw = st.text_w(&s.title, big, true);
        p.push(Prim::Circle {
            c: ((st.w - tw) / 2.0 - r * 2.0, y + big * 0.5),
            r,
            color: if st.grey() { INK } else { NOTE },
            fill: true,
        });
    }
    text(
        p,
        st.w / 2.0,
        y,
        st.s(&s.title),
        big,
        true,
        INK,
        Align::Center,
    );
    y += big * 1.3;
    for l in lines {
        text(p, st.w / 2.0, y, l, st.normal, false, INK, Align::Center);
        y += st.normal * 1.3;
    }
    if let Some(pc) = s.progress {
        let bw = st.w * 0.6;
        let bx = (st.w - bw) / 2.0;
        let by = y + st.normal * 0.5;
        let bh = st.normal * 0.8;
        p.push(Prim::Rect {
            rect: [bx, by, bw * f32::from(pc.min(100)) / 100.0, bh],
            color: if st.grey() {
                Rgba::grey(85)
            } else {
                Rgba::rgb(0x15, 0x65, 0xC0)
            },
        });
        frame_rect(st, [bx, by, bw, bh], p);
    }
}

/// The session summary: header (title, exercise time; time, patient and
/// comparison below), the movements table, the ROM table, and at the
/// bottom how the sides are named, the angle convention and the notes.
/// Rows that do not fit above the footer are left out with a "+N more".
fn summary(st: &Style, s: &SessionSummary, p: &mut Vec<Prim>) {
    let m = st.margin;
    let mut sub = s.time.clone();
    if let Some(pt) = &s.patient {
        sub.push_str("  \u{b7}  ");
        sub.push_str(pt);
    }
    if let Some(c) = &s.compared {
        sub.push_str("  \u{b7}  ");
        sub.push_str(c);
    }
    let mut y = header(st, &s.title, &s.exercise, &sub, p);
    // Table text: the small size where the output is narrow.
    let px = if st.w < 500.0 { st.small } else { st.normal };
    let row = px * 1.35;
    // Footer, laid out from the bottom.
    let mut foot: Vec<(String, Rgba)> = Vec::new();
    for n in &s.notes {
        for l in wrap(st.target, &st.s(n), st.small, false, st.w - 2.0 * m) {
            foot.push((l, if st.grey() { INK } else { NOTE }));
        }
    }
    for t in [&s.sides, &s.convention] {
        for l in wrap(st.target, &st.s(t), st.small, false, st.w - 2.0 * m) {
            foot.push((l, st.muted()));
        }
    }
    let foot_top = st.h - m - foot.len() as f32 * st.small * 1.15;
    let mut fy = foot_top;
    for (l, c) in foot {
        text(p, m, fy, l, st.small, false, c, Align::Left);
        fy += st.small * 1.15;
    }
    let limit = foot_top - m * 0.5;
    let cols = |xs: &[f32]| -> Vec<f32> { xs.iter().map(|f| m + f * (st.w - 2.0 * m)).collect() };
    let table = |y: &mut f32,
                 heads: &[&str],
                 xs: &[f32],
                 rows: Vec<Vec<String>>,
                 more: usize,
                 p: &mut Vec<Prim>| {
        if *y + row * 2.0 > limit {
            return;
        }
        let x = cols(xs);
        for (h, &hx) in heads.iter().zip(&x) {
            text(p, hx, *y, st.s(h), st.small, true, st.muted(), Align::Left);
        }
        *y += st.small * 1.3;
        p.push(Prim::Rect {
            rect: [m, *y - st.small * 0.15, st.w - 2.0 * m, st.thin],
            color: st.muted(),
        });
        let total = rows.len() + more;
        for (i, r) in rows.into_iter().enumerate() {
            if *y + row > limit || (*y + row * 2.0 > limit && i + 1 < total) {
                let left = total - i;
                text(
                    p,
                    m,
                    *y,
                    format!("+{left} more"),
                    st.small,
                    false,
                    st.muted(),
                    Align::Left,
                );
                *y += row;
                return;
            }
            for (cell, &cx) in r.iter().zip(&x) {
                text(p, cx, *y, st.s(cell), px, false, INK, Align::Left);
            }
            *y += row;
        }
        if more > 0 {
            text(
                p,
                m,
                *y,
                format!("+{more} more"),
                st.small,
                false,
                st.muted(),
                Align::Left,
            );
            *y += row;
        }
        *y += row * 0.4;
    };
    let compare = s.compared.is_some();
    let mut heads = vec!["#", "Movement", "Reps", "s / rep"];
    if compare {
        heads.push("Change");
    }
    let rows: Vec<Vec<String>> = s
        .movements
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let mut v = vec![
                format!("{}", i + 1),
                r.name.clone(),
                match r.repetitions {
                    0 => "no full rep".to_string(),
                    n => format!("\u{d7} {n}"),
                },
                r.tempo.clone(),
            ];
            if compare {
                v.push(r.change.clone().unwrap_or_else(|| "new".to_string()));
            }
            v
        })
        .collect();
    table(&mut y, &heads, &[0.0, 0.06, 0.58, 0.72, 0.86], rows, 0, p);
    let mut heads = vec!["#", "Joint (ROM)", "Side", "Min", "Max", "Range"];
    if compare {
        heads.push("Change");
    }
    let deg = |v: i32| format!("{}\u{b0}", tenths(i64::from(v)));
    let rows: Vec<Vec<String>> = s
        .rom
        .iter()
        .map(|r| {
            let mut v = vec![
                format!("{}", r.movement),
                r.joint.clone(),
                r.side.clone(),
                deg(r.min),
                deg(r.max),
                deg(r.max - r.min),
            ];
            if compare {
                v.push(r.change.map_or_else(
                    || "\u{2013}".to_string(),
                    |c| format!("{}{}", if c > 0 { "+" } else { "" }, deg(c)),
                ));
            }
            v
        })
        .collect();
    table(
        &mut y,
        &heads,
        &[0.0, 0.06, 0.28, 0.44, 0.58, 0.72, 0.86],
        rows,
        s.rom_more,
        p,
    );
}
