//! Refinement: the energy never rises, block Gauss–Seidel beats gradient
//! descent, and the fixed-point optimum matches a float reference.
#![allow(clippy::float_arithmetic, clippy::cast_precision_loss)]

use super::*;
use crate::pipeline::parts::Part;
use crate::pipeline::trajectory::PointSeed;

/// Uniform flow, foreground = a box (g grows outside it).
struct Box2 {
    frames: usize,
}

impl ClipMotion for Box2 {
    fn frames(&self) -> usize {
        self.frames
    }
    fn size(&self) -> (usize, usize) {
        (64, 48)
    }
    fn flow(&self, t: usize, _p: Pt) -> Pt {
        if t + 1 < self.frames {
            Pt::new(8, -4)
        } else {
            Pt::default()
        }
    }
    fn g_plane(&self, _t: usize, out: &mut [u16]) {
        for y in 0..48 {
            for x in 0..64usize {
                let d = x.saturating_sub(40) + 10usize.saturating_sub(x);
                out[y * 64 + x] = u16::try_from(3 * d).unwrap();
            }
        }
    }
    fn is_foreground(&self, _t: usize, x: usize, _y: usize) -> bool {
        (10..40).contains(&x)
    }
}

/// `k` noisy trajectories on two parts over `n` frames, with a gap.
fn problem(k: usize, n: usize) -> (Vec<Trajectory>, Box2) {
    let mut s = 9u64;
    let mut rnd = |a: i32| {
        s = s
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        i32::try_from((s >> 33) % u64::try_from(2 * a + 1).unwrap()).unwrap() - a
    };
    let trajs = (0..k)
        .map(|i| {
            let (x0, y0) = (
                160 + 40 * i32::try_from(i % 4).unwrap(),
                160 + 48 * i32::try_from(i / 4).unwrap(),
            );
            let points = (0..n)
                .map(|m| {
                    if i == 1 && (10..13).contains(&m) {
                        return None;
                    }
                    let mi = i32::try_from(m).unwrap();
                    Some(Pt::new(x0 + 8 * mi + rnd(24), y0 - 4 * mi + rnd(24)))
                })
                .collect();
            Trajectory {
                seed: PointSeed {
                    part: if i % 2 == 0 { Part::Torso } else { Part::Head },
                    u: 0,
                    w: 0,
                },
                points,
            }
        })
        .collect();
    (trajs, Box2 { frames: n })
}

#[test]
fn energy_never_rises_and_gs_beats_gradient_descent() {
    let (trajs, motion) = problem(12, 40);
    let r = Refinement::new(&trajs, &motion, 0, RefineParams::default());
    assert!(!r.edges().is_empty());
    let mut x = r.initial();
    let mut e = r.energy(&x);
    for _ in 0..10 {
        r.gauss_seidel(&mut x, 1);
        let e2 = r.energy(&x);
        assert!(e2 <= e, "energy rose: {e} → {e2}");
        e = e2;
    }
    let mut best_gd = i128::MAX;
    for step in [500, 1000, 1500, 2000, 2500] {
        let mut y = r.initial();
        r.gradient_descent(&mut y, 1000, step);
        best_gd = best_gd.min(r.energy(&y));
    }
    assert!(e <= best_gd, "GS {e} vs GD {best_gd}");
}

/// The same energy in f64, minimised by conjugate gradients.
fn float_optimum(r: &Refinement) -> Vec<[f64; 2]> {
    let n = r.x0.len();
    let grad = |x: &[[f64; 2]], out: &mut [[f64; 2]]| {
        let p = &r.params;
        let (l1, l2, l3, l4) = (
            p.lambda1 as f64,
            p.lambda2 as f64,
            p.lambda3 as f64,
            p.lambda4 as f64,
        );
        let wf = W_FLOW as f64;
        out.iter_mut().for_each(|o| *o = [0.0; 2]);
        for k in 0..r.points {
            for m in 0..r.frames {
                if !r.present(k, m) {
                    continue;
                }
                let i = k * r.frames + m;
                let x0 = r.x0[i].unwrap();
                for a in 0..2 {
                    out[i][a] += l3 * (x[i][a] - x0[a] as f64) + l4 * 128.0 * r.grad_g[i][a] as f64;
                    if r.present(k, m + 1) {
                        let v = wf * (x[i + 1][a] - x[i][a] - r.flow[i][a] as f64);
                        out[i + 1][a] += v;
                        out[i][a] -= v;
                    }
                    if m >= 1 && r.present(k, m - 1) && r.present(k, m + 1) {
                        let v = l1 * (x[i - 1][a] - 2.0 * x[i][a] + x[i + 1][a]);
                        out[i - 1][a] += v;
                        out[i][a] -= 2.0 * v;
                        out[i + 1][a] += v;
                    }
                }
            }
        }
        for &(k, m) in &r.edges {
            let (bk, bm) = (k * r.frames, m * r.frames);
            for t in 0..r.frames - 1 {
                if !(r.present(k, t)
                    && r.present(k, t + 1)
                    && r.present(m, t)
                    && r.present(m, t + 1))
                {
                    continue;
                }
                for a in 0..2 {
                    let v = l2
                        * ((x[bk + t + 1][a] - x[bk + t][a]) - (x[bm + t + 1][a] - x[bm + t][a]));
                    out[bk + t + 1][a] += v;
                    out[bk + t][a] -= v;
                    out[bm + t + 1][a] -= v;
                    out[bm + t][a] += v;
                }
            }
        }
        for (i, o) in out.iter_mut().enumerate() {
            if r.x0[i].is_none() {
                *o = [0.0; 2];
            }
        }
    };
    // Conjugate gradients on H x = b, with H x − b = grad(x).
    let mut x: Vec<[f64; 2]> = r
        .initial()
        .iter()
        .map(|v| [v[0] as f64, v[1] as f64])
        .collect();
    let mut g = vec![[0.0; 2]; n];
    grad(&x, &mut g);
    let mut d: Vec<[f64; 2]> = g.iter().map(|v| [-v[0], -v[1]]).collect();
    let zero = vec![[0.0; 2]; n];
    let mut hd = vec![[0.0; 2]; n];
    let mut g0 = vec![[0.0; 2]; n];
    grad(&zero, &mut g0);
    let dot = |a: &[[f64; 2]], b: &[[f64; 2]]| {
        a.iter()
            .zip(b)
            .map(|(p, q)| p[0] * q[0] + p[1] * q[1])
            .sum::<f64>()
    };
    for _ in 0..4000 {
        let gg = dot(&g, &g);
        if gg < 1e-18 {
            break;
        }
        grad(&d, &mut hd);
        for (h, z) in hd.iter_mut().zip(&g0) {
            h[0] -= z[0];
            h[1] -= z[1];
        }
        let alpha = gg / dot(&d, &hd);
        for i in 0..n {
            for a in 0..2 {
                x[i][a] += alpha * d[i][a];
                g[i][a] += alpha * hd[i][a];
            }
        }
        let beta = dot(&g, &g) / gg;
        for i in 0..n {
            for a in 0..2 {
                d[i][a] = -g[i][a] + beta * d[i][a];
            }
        }
    }
    x
}

#[test]
fn gauss_seidel_matches_the_float_optimum() {
    let (trajs, motion) = problem(8, 30);
    let r = Refinement::new(&trajs, &motion, 0, RefineParams::default());
    let mut x = r.initial();
    r.gauss_seidel(&mut x, 200);
    let f = float_optimum(&r);
    let mut worst = 0.0f64;
    for (i, (a, b)) in x.iter().zip(&f).enumerate() {
        if r.x0[i].is_none() {
            continue;
        }
        for c in 0..2 {
            worst = worst.max((a[c] as f64 - b[c]).abs());
        }
    }
    // Q8 px: within 1/16 px of the float optimum.
    assert!(worst <= 16.0, "worst difference {worst} (1/256 px)");
}
