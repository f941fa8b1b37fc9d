//! Rasterisation: the textured room, the moving clutter, and the clothed
//! figures drawn as shaded capsules back to front.
//!
//! Pixel centres sit at integer coordinates: pixel `(i, j)` is the point
//! `x = i, y = j` of the truth's coordinate system. Each body segment is a
//! tapered capsule whose surface normal is that of the swept sphere, lit by
//! one light from the upper left front, with one pixel of anti-aliasing at
//! the silhouette. The mask uses the same capsules, filled where the
//! coverage is at least one half.

use super::motion::{add, joint, scale, sub, Skeleton, V3};
use super::rng::{hash01, value_noise, SplitMix64};

/// RGB colour with channels in `0..=255`.
pub(crate) type Rgb = [f32; 3];

/// Light direction in image space (x right, y down, z towards the viewer).
const LIGHT: [f32; 3] = [-0.36, -0.52, 0.775];
/// Ambient share of the shading.
const AMBIENT: f32 = 0.42;
/// Diffuse share of the shading.
const DIFFUSE: f32 = 0.72;

/// Orthographic camera: head heights to pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Camera {
    /// Pixels per head height.
    pub(crate) s: f64,
    /// Image x of world x = 0.
    pub(crate) cx: f64,
    /// Image y of the floor line the feet stand on.
    pub(crate) gy: f64,
}

impl Camera {
    /// Image position of world point `p`, moved by the camera shake.
    pub(crate) fn project(&self, p: V3, shake: [f64; 2]) -> [f64; 2] {
        [
            self.cx + self.s * p[0] + shake[0],
            self.gy - self.s * p[1] + shake[1],
        ]
    }
}

/// Clothing and skin colours of one figure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Outfit {
    pub(crate) shirt: Rgb,
    pub(crate) sleeve: Rgb,
    pub(crate) trousers: Rgb,
    pub(crate) skin: Rgb,
    pub(crate) hair: Rgb,
    pub(crate) shoes: Rgb,
    /// Horizontal stripes on the shirt.
    pub(crate) striped: bool,
}

const SHIRTS: [Rgb; 6] = [
    [196.0, 52.0, 46.0],
    [48.0, 92.0, 178.0],
    [58.0, 146.0, 84.0],
    [226.0, 124.0, 38.0],
    [126.0, 62.0, 156.0],
    [222.0, 188.0, 58.0],
];
const TROUSERS: [Rgb; 5] = [
    [38.0, 44.0, 82.0],
    [34.0, 34.0, 40.0],
    [96.0, 98.0, 110.0],
    [150.0, 128.0, 88.0],
    [44.0, 76.0, 60.0],
];
const SKINS: [Rgb; 4] = [
    [234.0, 192.0, 160.0],
    [204.0, 152.0, 114.0],
    [156.0, 106.0, 74.0],
    [108.0, 72.0, 50.0],
];
const HAIRS: [Rgb; 4] = [
    [42.0, 30.0, 24.0],
    [96.0, 62.0, 30.0],
    [168.0, 134.0, 82.0],
    [24.0, 24.0, 26.0],
];
const SHOES: [Rgb; 3] = [
    [232.0, 232.0, 228.0],
    [30.0, 30.0, 32.0],
    [120.0, 40.0, 40.0],
];

fn pick<const N: usize>(rng: &mut SplitMix64, list: &[Rgb; N]) -> Rgb {
    list[rng.below(N)]
}

fn tint(c: Rgb, k: f32) -> Rgb {
    c.map(|v| (v * k).min(255.0))
}

impl Outfit {
    /// A random patient outfit (shirt and trousers never the same colour).
    pub(crate) fn patient(rng: &mut SplitMix64) -> Self {
        let shirt = pick(rng, &SHIRTS);
        Self {
            shirt,
            sleeve: tint(shirt, 0.9),
            trousers: pick(rng, &TROUSERS),
            skin: pick(rng, &SKINS),
            hair: pick(rng, &HAIRS),
            shoes: pick(rng, &SHOES),
            striped: rng.coin(),
        }
    }

    /// Teal scrubs for the therapist standing by.
    pub(crate) fn scrubs(rng: &mut SplitMix64) -> Self {
        let top = [64.0, 156.0, 158.0];
        Self {
            shirt: top,
            sleeve: top,
            trousers: [50.0, 122.0, 128.0],
            skin: pick(rng, &SKINS),
            hair: pick(rng, &HAIRS),
            shoes: [236.0, 236.0, 236.0],
            striped: false,
        }
    }
}

/// One tapered capsule in image space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Prim {
    pub(crate) a: [f32; 2],
    pub(crate) b: [f32; 2],
    pub(crate) ra: f32,
    pub(crate) rb: f32,
    pub(crate) color: Rgb,
    /// Painter's order key: larger is nearer the camera.
    pub(crate) depth: f64,
    /// How the surface looks.
    pub(crate) look: Look,
    /// Where in the fabric tile this capsule's texture starts.
    pub(crate) tex_off: [f32; 2],
}

/// Surface finish of a capsule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Look {
    /// Lit as a round surface (else flat colour).
    pub(crate) shade: bool,
    /// Relative amplitude of the fabric texture, attached to the capsule so
    /// that it moves with the limb (something for optical flow to follow).
    pub(crate) tex: f32,
    /// Period in pixels of stripes across the capsule axis, 0 for none.
    pub(crate) stripe: f32,
}

/// Skin: lit, faint texture.
pub(crate) const SKIN: Look = Look {
    shade: true,
    tex: 0.04,
    stripe: 0.0,
};
/// Cloth: lit, visible weave and folds.
pub(crate) const CLOTH: Look = Look {
    shade: true,
    tex: 0.13,
    stripe: 0.0,
};
/// Hair: lit, strong texture.
const HAIR: Look = Look {
    shade: true,
    tex: 0.25,
    stripe: 0.0,
};
/// Flat colour (eyes).
const FLAT: Look = Look {
    shade: false,
    tex: 0.0,
    stripe: 0.0,
};

/// Side of the square fabric texture tile, pixels (a power of two).
const TILE: usize = 64;

/// A tileable smooth-noise texture in `[-1, 1]`, sampled in capsule
/// coordinates (along the axis, across it).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Fabric(Vec<f32>);

impl Fabric {
    /// Two octaves of value noise, wrapped to the tile.
    pub(crate) fn new(seed: u64) -> Self {
        let t = TILE as f64;
        let mut v = Vec::with_capacity(TILE * TILE);
        for j in 0..TILE {
            for i in 0..TILE {
                // Sum four shifted copies with blend weights so the tile wraps.
                let (x, y) = (i as f64, j as f64);
                let (wx, wy) = (x / t, y / t);
                let f = |x: f64, y: f64| {
                    0.7 * value_noise(seed, x, y, 4.0) + 0.3 * value_noise(seed ^ 1, x, y, 1.7)
                };
                let n = (1.0 - wx) * (1.0 - wy) * f(x, y)
                    + wx * (1.0 - wy) * f(x - t, y)
                    + (1.0 - wx) * wy * f(x, y - t)
                    + wx * wy * f(x - t, y - t);
                v.push((1.6 * n).clamp(-1.0, 1.0) as f32);
            }
        }
        Self(v)
    }

    fn at(&self, u: f32, v: f32) -> f32 {
        let (i, j) = (
            u.floor() as i32 as usize & (TILE - 1),
            v.floor() as i32 as usize & (TILE - 1),
        );
        self.0[j * TILE + i]
    }
}

/// Effective half width of an elliptic cross-section `(wide, deep)` seen at `yaw`.
fn section(wide: f64, deep: f64, yaw: f64) -> f64 {
    ((wide * yaw.cos()).powi(2) + (deep * yaw.sin()).powi(2)).sqrt()
}

/// Appends the capsules of a clothed figure to `out`.
pub(crate) fn figure_prims(
    sk: &Skeleton,
    outfit: &Outfit,
    cam: &Camera,
    shake: [f64; 2],
    out: &mut Vec<Prim>,
) {
    let s = cam.s;
    let mut cap = |a: V3, b: V3, ra: f64, rb: f64, color: Rgb, bias: f64, look: Look| {
        let (pa, pb) = (cam.project(a, shake), cam.project(b, shake));
        let k = out.len() as f32;
        out.push(Prim {
            a: [pa[0] as f32, pa[1] as f32],
            b: [pb[0] as f32, pb[1] as f32],
            ra: (ra * s) as f32,
            rb: (rb * s) as f32,
            color,
            depth: 0.5 * (a[2] + b[2]) + bias,
            look,
            tex_off: [(k * 17.0) % 64.0, (k * 29.0) % 64.0],
        });
    };
    let j = &sk.joints;
    let (up, fwd, yaw) = (sk.up, sk.fwd, sk.yaw);
    let down = [0.0, -1.0, 0.0];
    // Head: hair cap behind, face in front, eyes when they face the camera.
    let hair_c = add(add(sk.head, scale(fwd, -0.1)), scale(up, 0.06));
    cap(
        hair_c,
        add(hair_c, scale(up, 0.14)),
        0.42,
        0.42,
        outfit.hair,
        0.03,
        HAIR,
    );
    cap(
        add(sk.head, scale(up, -0.12)),
        add(sk.head, scale(up, 0.12)),
        0.38,
        0.38,
        outfit.skin,
        0.06,
        SKIN,
    );
    for side in [1.0, -1.0] {
        let eye = add(
            add(sk.head, scale(up, 0.02)),
            add(scale(fwd, 0.35), scale(sk.left, 0.15 * side)),
        );
        if eye[2] - sk.head[2] > 0.1 {
            cap(eye, eye, 0.05, 0.05, [40.0, 30.0, 30.0], 0.5, FLAT);
        }
    }
    let neck = j[joint::NECK];
    cap(
        neck,
        add(neck, scale(up, 0.5)),
        0.19,
        0.19,
        tint(outfit.skin, 0.92),
        0.02,
        SKIN,
    );
    // Trunk: chest to waist, shoulder yoke, trousers across the hips.
    let pelvis = j[joint::PELVIS];
    cap(
        add(neck, scale(up, -0.5)),
        add(pelvis, scale(up, 0.45)),
        section(0.82, 0.52, yaw),
        section(0.64, 0.46, yaw),
        outfit.shirt,
        0.0,
        Look {
            stripe: if outfit.striped {
                (0.33 * s) as f32
            } else {
                0.0
            },
            ..CLOTH
        },
    );
    cap(
        j[joint::arm(0)[0]],
        j[joint::arm(1)[0]],
        0.34,
        0.34,
        outfit.shirt,
        0.01,
        CLOTH,
    );
    cap(
        j[joint::leg(0)[0]],
        j[joint::leg(1)[0]],
        0.42,
        0.42,
        outfit.trousers,
        -0.05,
        CLOTH,
    );
    for s in 0..2 {
        let [sh, el, wr] = joint::arm(s);
        let [hp, kn, an] = joint::leg(s);
        cap(j[hp], j[kn], 0.45, 0.33, outfit.trousers, -0.1, CLOTH);
        cap(j[kn], j[an], 0.32, 0.22, outfit.trousers, -0.1, CLOTH);
        let heel = add(
            j[an],
            add(scale(down, 0.12), scale(sub(sk.toes[s], j[an]), -0.12)),
        );
        let toe = add(sk.toes[s], scale(down, 0.14));
        cap(heel, toe, 0.22, 0.19, outfit.shoes, -0.09, CLOTH);
        cap(j[sh], j[el], 0.28, 0.22, outfit.sleeve, 0.1, CLOTH);
        cap(j[el], j[wr], 0.21, 0.15, outfit.skin, 0.1, SKIN);
        let tip = add(j[wr], scale(sub(sk.hands[s], j[wr]), 0.75));
        cap(j[wr], tip, 0.16, 0.14, tint(outfit.skin, 0.96), 0.11, SKIN);
    }
}

/// Pixel bounds `(x0, y0, x1, y1)` (inclusive) of a capsule, clipped.
fn bounds(p: &Prim, w: usize, h: usize) -> Option<(usize, usize, usize, usize)> {
    let r = p.ra.max(p.rb) + 1.0;
    let x0 = (p.a[0].min(p.b[0]) - r).floor().max(0.0);
    let y0 = (p.a[1].min(p.b[1]) - r).floor().max(0.0);
    let x1 = (p.a[0].max(p.b[0]) + r).ceil().min(w as f32 - 1.0);
    let y1 = (p.a[1].max(p.b[1]) + r).ceil().min(h as f32 - 1.0);
    (x0 <= x1 && y0 <= y1).then_some((x0 as usize, y0 as usize, x1 as usize, y1 as usize))
}

/// Calls `f(index, coverage, offset / radius, [along, across])` for every
/// pixel the capsule touches; the offset is from the nearest axis point to
/// the pixel, `along` and `across` are pixels in the capsule's own frame.
fn raster(p: &Prim, w: usize, h: usize, mut f: impl FnMut(usize, f32, [f32; 2], [f32; 2])) {
    let Some((x0, y0, x1, y1)) = bounds(p, w, h) else {
        return;
    };
    let ab = [p.b[0] - p.a[0], p.b[1] - p.a[1]];
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let inv = if len2 > 1e-9 { 1.0 / len2 } else { 0.0 };
    let len = len2.sqrt();
    let axis = if len > 1e-6 {
        [ab[0] / len, ab[1] / len]
    } else {
        [1.0, 0.0]
    };
    for y in y0..=y1 {
        let py = y as f32;
        for x in x0..=x1 {
            let px = x as f32;
            let ap = [px - p.a[0], py - p.a[1]];
            let t = ((ap[0] * ab[0] + ap[1] * ab[1]) * inv).clamp(0.0, 1.0);
            let d = [ap[0] - t * ab[0], ap[1] - t * ab[1]];
            let dist = (d[0] * d[0] + d[1] * d[1]).sqrt();
            let r = p.ra + (p.rb - p.ra) * t;
            let cov = (r - dist + 0.5).clamp(0.0, 1.0);
            if cov > 0.0 {
                let k = 1.0 / r.max(0.5);
                let along = ap[0] * axis[0] + ap[1] * axis[1];
                let across = axis[0] * ap[1] - axis[1] * ap[0];
                f(y * w + x, cov, [d[0] * k, d[1] * k], [along, across]);
            }
        }
    }
}

/// Draws a capsule into an interleaved RGB image.
pub(crate) fn draw_rgb(rgb: &mut [u8], w: usize, h: usize, p: &Prim, fabric: &Fabric) {
    let look = p.look;
    raster(p, w, h, |i, cov, n, uv| {
        let mut k = if look.shade {
            let (nx, ny) = (n[0].clamp(-1.0, 1.0), n[1].clamp(-1.0, 1.0));
            let nz = (1.0 - nx * nx - ny * ny).max(0.0).sqrt();
            let diff = (nx * LIGHT[0] + ny * LIGHT[1] + nz * LIGHT[2]).max(0.0);
            AMBIENT + DIFFUSE * diff
        } else {
            1.0
        };
        if look.tex > 0.0 {
            k *= 1.0 + look.tex * fabric.at(uv[0] + p.tex_off[0], uv[1] + p.tex_off[1]);
        }
        if look.stripe > 0.0 {
            let phase = uv[0] * (std::f32::consts::TAU / look.stripe);
            k *= 0.9 + 0.1 * phase.sin().clamp(-0.6, 0.6) / 0.6;
        }
        let px = &mut rgb[3 * i..3 * i + 3];
        for (c, base) in px.iter_mut().zip(p.color) {
            let v = (base * k).min(255.0);
            *c = (f32::from(*c) + (v - f32::from(*c)) * cov + 0.5) as u8;
        }
    });
}

/// Marks a capsule in a mask (255 where coverage ≥ ½).
pub(crate) fn draw_mask(mask: &mut [u8], w: usize, h: usize, p: &Prim) {
    raster(p, w, h, |i, cov, _, _| {
        if cov >= 0.5 {
            mask[i] = 255;
        }
    });
}

/// Darkens a soft ellipse on the floor (a contact shadow).
pub(crate) fn shadow(rgb: &mut [u8], w: usize, h: usize, c: [f64; 2], rx: f64, ry: f64) {
    let x0 = (c[0] - rx).floor().max(0.0) as usize;
    let x1 = ((c[0] + rx).ceil().max(0.0) as usize).min(w.saturating_sub(1));
    let y0 = (c[1] - ry).floor().max(0.0) as usize;
    let y1 = ((c[1] + ry).ceil().max(0.0) as usize).min(h.saturating_sub(1));
    if c[0] + rx < 0.0 || c[1] + ry < 0.0 {
        return;
    }
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (dx, dy) = ((x as f64 - c[0]) / rx, (y as f64 - c[1]) / ry);
            let d2 = dx * dx + dy * dy;
            if d2 < 1.0 {
                let k = (1.0 - 0.35 * (1.0 - d2) * (1.0 - d2)) as f32;
                let i = 3 * (y * w + x);
                for v in &mut rgb[i..i + 3] {
                    *v = (f32::from(*v) * k) as u8;
                }
            }
        }
    }
}

/// The static room, rendered once with a margin for camera shake.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Background {
    margin: usize,
    bw: usize,
    bh: usize,
    rgb: Vec<u8>,
}

const POSTER_COLORS: [Rgb; 7] = [
    [200.0, 62.0, 52.0],
    [240.0, 182.0, 52.0],
    [62.0, 120.0, 192.0],
    [72.0, 160.0, 92.0],
    [240.0, 240.0, 234.0],
    [40.0, 42.0, 52.0],
    [230.0, 122.0, 160.0],
];
const WALLS: [Rgb; 4] = [
    [224.0, 214.0, 194.0],
    [198.0, 210.0, 222.0],
    [206.0, 218.0, 198.0],
    [214.0, 210.0, 206.0],
];

/// Where the wall meets the floor, image y.
pub(crate) fn seam_y(cam: &Camera) -> f64 {
    cam.gy - 1.3 * cam.s
}

fn put(buf: &mut [u8], i: usize, c: Rgb) {
    for (d, v) in buf[3 * i..3 * i + 3].iter_mut().zip(c) {
        *d = v.clamp(0.0, 255.0) as u8;
    }
}

impl Background {
    /// Wall with noise texture, a tiled dado, skirting, posters and a clock;
    /// a plank floor in rough perspective.
    pub(crate) fn new(w: usize, h: usize, margin: usize, cam: &Camera, seed: u64) -> Self {
        let mut rng = SplitMix64::stream(seed, 11);
        let (bw, bh) = (w + 2 * margin, h + 2 * margin);
        let m = margin as f64;
        let s = cam.s;
        let seam = seam_y(cam);
        let skirt = seam - 0.22 * s;
        let dado = seam - 2.0 * s;
        let wall = WALLS[rng.below(WALLS.len())];
        let tile_base: Rgb = [202.0, 214.0, 224.0];
        let wood: Rgb = [168.0, 118.0, 74.0];
        let tile = (0.8 * s).max(4.0);
        let nseed = rng.next_u64();
        let mut rgb = vec![0u8; 3 * bw * bh];
        for by in 0..bh {
            let y = by as f64 - m;
            for bx in 0..bw {
                let x = bx as f64 - m;
                let c: Rgb = if y >= seam {
                    let v = ((y - seam) / (h as f64 - seam).max(1.0)).max(0.0);
                    let rowf = 7.0 * v.sqrt() + 0.3;
                    let row = rowf.floor();
                    let xs = (x - cam.cx) / (0.45 + v);
                    let len = 3.2 * s;
                    let off = hash01(nseed, row as i64, 7) * len;
                    let pf = (xs + off) / len;
                    let plank = pf.floor();
                    let tone = 0.82 + 0.3 * hash01(nseed, row as i64, plank as i64);
                    let grain = 10.0 * value_noise(nseed ^ 5, xs, y * 3.0, 9.0)
                        + 5.0 * value_noise(nseed ^ 6, xs, y, 2.5);
                    let prev_v = ((y - 1.0 - seam) / (h as f64 - seam).max(1.0)).max(0.0);
                    let prev_row = (7.0 * prev_v.sqrt() + 0.3).floor();
                    let prev_pf = ((x - 1.0 - cam.cx) / (0.45 + v) + off) / len;
                    let joint = prev_row != row || prev_pf.floor() != plank;
                    let k = if joint { 0.6 } else { tone as f32 };
                    wood.map(|c| c * k + grain as f32)
                } else if y >= skirt {
                    let k = if y - skirt < 1.0 { 0.8 } else { 1.0 };
                    [236.0 * k, 234.0 * k, 226.0 * k]
                } else if y >= dado {
                    let (tx, ty) = (x / tile, (y - dado) / tile);
                    let grout = (tx - tx.floor()) * tile < 1.0 || (ty - ty.floor()) * tile < 1.0;
                    if grout {
                        [170.0, 172.0, 168.0]
                    } else {
                        let k = 0.92 + 0.12 * hash01(nseed, tx.floor() as i64, ty.floor() as i64);
                        let n = 3.0 * value_noise(nseed ^ 9, x, y, 3.0);
                        tile_base.map(|c| c * k as f32 + n as f32)
                    }
                } else {
                    let n = 9.0 * value_noise(nseed ^ 1, x, y, 7.0)
                        + 5.0 * value_noise(nseed ^ 2, x, y, 2.5);
                    wall.map(|c| c + n as f32)
                };
                put(&mut rgb, by * bw + bx, c);
            }
        }
        let mut bg = Self {
            margin,
            bw,
            bh,
            rgb,
        };
        bg.decorate(w, h, dado, s, &mut rng);
        bg
    }

    /// Posters and a wall clock on the upper wall, not overlapping.
    fn decorate(&mut self, w: usize, h: usize, dado: f64, s: f64, rng: &mut SplitMix64) {
        let (wf, hf) = (w as f64, h as f64);
        let mut placed: Vec<[f64; 4]> = Vec::new();
        let top = 0.05 * hf;
        for n in 0..4 {
            let (pw, ph) = if n == 3 {
                let d = 1.3 * s;
                (d, d)
            } else {
                let pw = rng.range(1.6, 2.6) * s;
                (pw, pw * rng.range(1.2, 1.45))
            };
            let ph = ph.min(dado - top - 0.04 * hf);
            if ph < 8.0 {
                continue;
            }
            for _ in 0..24 {
                let x0 = rng.range(0.03 * wf, (0.97 * wf - pw).max(0.03 * wf + 1.0));
                let y0 = rng.range(top, (dado - ph - 0.04 * hf).max(top + 1.0));
                let r = [x0 - 4.0, y0 - 4.0, x0 + pw + 4.0, y0 + ph + 4.0];
                if placed
                    .iter()
                    .all(|q| r[2] < q[0] || q[2] < r[0] || r[3] < q[1] || q[3] < r[1])
                {
                    placed.push(r);
                    if n == 3 {
                        self.clock(x0 + 0.5 * pw, y0 + 0.5 * ph, 0.5 * pw, rng);
                    } else {
                        self.poster([x0, y0, pw, ph], rng);
                    }
                    break;
                }
            }
        }
    }

    fn set(&mut self, x: f64, y: f64, c: Rgb) {
        let (bx, by) = (x + self.margin as f64, y + self.margin as f64);
        if bx >= 0.0 && by >= 0.0 && (bx as usize) < self.bw && (by as usize) < self.bh {
            let i = by as usize * self.bw + bx as usize;
            put(&mut self.rgb, i, c);
        }
    }

    fn poster(&mut self, r: [f64; 4], rng: &mut SplitMix64) {
        let [x0, y0, pw, ph] = r;
        let kind = rng.below(4);
        let cols: Vec<Rgb> = (0..6)
            .map(|_| POSTER_COLORS[rng.below(POSTER_COLORS.len())])
            .collect();
        let frame: Rgb = [250.0, 250.0, 246.0];
        let cells = 3 + rng.below(3);
        let lines: Vec<f64> = (0..12).map(|_| rng.range(0.3, 0.9)).collect();
        let (iw, ih) = (pw.ceil() as usize, ph.ceil() as usize);
        for j in 0..ih {
            for i in 0..iw {
                let (u, v) = (i as f64 / pw, j as f64 / ph);
                let border = i < 2 || j < 2 || i + 2 >= iw || j + 2 >= ih;
                let c = if border {
                    frame
                } else {
                    match kind {
                        0 => cols[(v * cells as f64) as usize % cols.len()],
                        1 => {
                            let (dx, dy) = ((u - 0.5) * pw, (v - 0.38) * ph);
                            if v > 0.7 {
                                cols[2]
                            } else if (dx * dx + dy * dy).sqrt() < 0.25 * pw {
                                cols[1]
                            } else {
                                cols[0]
                            }
                        }
                        2 => {
                            let (cu, cv) = (u * 3.0, v * cells as f64);
                            let gap = (cu - cu.floor()) < 0.08 || (cv - cv.floor()) < 0.08;
                            if gap {
                                frame
                            } else {
                                cols[(cu as usize + 2 * cv as usize) % cols.len()]
                            }
                        }
                        _ => {
                            let bar = (v * 12.0) as usize;
                            if v < 0.2 {
                                cols[0]
                            } else if (v * 12.0).fract() < 0.45 && u > 0.1 && u < lines[bar.min(11)]
                            {
                                [60.0, 60.0, 66.0]
                            } else {
                                [236.0, 232.0, 222.0]
                            }
                        }
                    }
                };
                self.set(x0 + i as f64, y0 + j as f64, c);
            }
        }
    }

    fn clock(&mut self, cx: f64, cy: f64, r: f64, rng: &mut SplitMix64) {
        let (hour, minute) = (rng.range(0.0, 12.0), rng.range(0.0, 60.0));
        let hands = [
            (hour / 12.0 * std::f64::consts::TAU, 0.5 * r),
            (minute / 60.0 * std::f64::consts::TAU, 0.8 * r),
        ];
        let n = (2.0 * r).ceil() as i64 + 1;
        for j in -n..=n {
            for i in -n..=n {
                let (dx, dy) = (i as f64, j as f64);
                let d = (dx * dx + dy * dy).sqrt();
                if d > r {
                    continue;
                }
                let mut c: Rgb = if d > r - 2.0 {
                    [50.0, 50.0, 56.0]
                } else {
                    [246.0, 246.0, 240.0]
                };
                let ang = dx.atan2(-dy).rem_euclid(std::f64::consts::TAU);
                let tick = (ang / (std::f64::consts::TAU / 12.0)).fract();
                if d > 0.78 * r && d < r - 2.0 && !(0.06..=0.94).contains(&tick) {
                    c = [60.0, 60.0, 60.0];
                }
                for &(a, len) in &hands {
                    let (ux, uy) = (a.sin(), -a.cos());
                    let along = dx * ux + dy * uy;
                    let across = (dx * uy - dy * ux).abs();
                    if along > -1.0 && along < len && across < 1.0 {
                        c = [30.0, 30.0, 34.0];
                    }
                }
                self.set(cx + dx, cy + dy, c);
            }
        }
    }

    /// Copies the room into `rgb` (`w × h`), moved by `shake` pixels with
    /// bilinear sampling.
    pub(crate) fn blit(&self, rgb: &mut [u8], w: usize, h: usize, shake: [f64; 2]) {
        let m = self.margin as f64;
        let (ox, oy) = (m - shake[0], m - shake[1]);
        let (ix, iy) = (ox.floor(), oy.floor());
        let (fx, fy) = ((ox - ix) as f32, (oy - iy) as f32);
        let max_x = self.bw.saturating_sub(2) as f64;
        let max_y = self.bh.saturating_sub(2) as f64;
        let (ix, iy) = (ix.clamp(0.0, max_x) as usize, iy.clamp(0.0, max_y) as usize);
        if fx == 0.0 && fy == 0.0 {
            for y in 0..h {
                let src = 3 * ((y + iy) * self.bw + ix);
                rgb[3 * y * w..3 * (y + 1) * w].copy_from_slice(&self.rgb[src..src + 3 * w]);
            }
            return;
        }
        let (w00, w10) = ((1.0 - fx) * (1.0 - fy), fx * (1.0 - fy));
        let (w01, w11) = ((1.0 - fx) * fy, fx * fy);
        for y in 0..h {
            let r0 = 3 * ((y + iy) * self.bw + ix);
            let r1 = r0 + 3 * self.bw;
            let dst = &mut rgb[3 * y * w..3 * (y + 1) * w];
            for (k, d) in dst.iter_mut().enumerate() {
                let v = w00 * f32::from(self.rgb[r0 + k])
                    + w10 * f32::from(self.rgb[r0 + k + 3])
                    + w01 * f32::from(self.rgb[r1 + k])
                    + w11 * f32::from(self.rgb[r1 + k + 3]);
                *d = (v + 0.5) as u8;
            }
        }
    }
}

/// A ball or box sliding across the wall behind the people.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Clutter {
    ball: bool,
    size: f64,
    y: f64,
    x0: f64,
    vx: f64,
    color: Rgb,
}

impl Clutter {
    /// Three objects at random heights on the wall, random speeds.
    pub(crate) fn scatter(w: usize, cam: &Camera, seed: u64) -> Vec<Self> {
        let mut rng = SplitMix64::stream(seed, 23);
        let seam = seam_y(cam);
        (0..3)
            .map(|k| {
                let size = rng.range(0.45, 0.8) * cam.s;
                let speed = rng.range(14.0, 32.0) * cam.s / 22.0;
                Self {
                    ball: k % 2 == 0,
                    size,
                    y: rng.range(0.15 * seam + size, seam - 1.5 * size),
                    x0: rng.range(0.0, w as f64),
                    vx: if rng.coin() { speed } else { -speed },
                    color: POSTER_COLORS[rng.below(POSTER_COLORS.len())],
                }
            })
            .collect()
    }

    /// Draws the object at time `t`.
    pub(crate) fn draw(
        &self,
        rgb: &mut [u8],
        size: [usize; 2],
        t: f64,
        shake: [f64; 2],
        fabric: &Fabric,
    ) {
        let [w, h] = size;
        let span = w as f64 + 4.0 * self.size;
        let x = (self.x0 + self.vx * t).rem_euclid(span) - 2.0 * self.size + shake[0];
        let y = self.y + shake[1];
        if self.ball {
            let p = Prim {
                a: [x as f32, y as f32],
                b: [x as f32, y as f32],
                ra: self.size as f32,
                rb: self.size as f32,
                color: self.color,
                depth: 0.0,
                look: SKIN,
                tex_off: [0.0, 0.0],
            };
            draw_rgb(rgb, w, h, &p, fabric);
            // A band that rolls with the ball, so its surface has texture.
            let ang = (self.x0 + self.vx * t) / self.size;
            let c = [
                (x + 0.55 * self.size * ang.cos()),
                (y + 0.55 * self.size * ang.sin()),
            ];
            let band = Prim {
                a: [c[0] as f32, c[1] as f32],
                b: [c[0] as f32, c[1] as f32],
                ra: (0.25 * self.size) as f32,
                rb: (0.25 * self.size) as f32,
                color: [245.0, 245.0, 240.0],
                depth: 0.0,
                look: SKIN,
                tex_off: [0.0, 0.0],
            };
            draw_rgb(rgb, w, h, &band, fabric);
        } else {
            let half = self.size;
            let x0 = (x - half).floor().max(0.0) as usize;
            let x1 = ((x + half).ceil().max(0.0) as usize).min(w.saturating_sub(1));
            let y0 = (y - half).floor().max(0.0) as usize;
            let y1 = ((y + half).ceil().max(0.0) as usize).min(h.saturating_sub(1));
            if x + half < 0.0 || y + half < 0.0 {
                return;
            }
            for py in y0..=y1 {
                for px in x0..=x1 {
                    let (u, v) = ((px as f64 - x) / half, (py as f64 - y) / half);
                    if u.abs() > 1.0 || v.abs() > 1.0 {
                        continue;
                    }
                    let edge = u.abs() > 0.86 || v.abs() > 0.86;
                    let tape = u.abs() < 0.12;
                    let k = if edge {
                        0.62
                    } else if tape {
                        1.15
                    } else {
                        (0.95 - 0.15 * v) as f32
                    };
                    let base: Rgb = [176.0, 134.0, 88.0];
                    put(rgb, py * w + px, base.map(|c| c * k));
                }
            }
        }
    }
}
