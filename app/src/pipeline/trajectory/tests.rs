//! Initial trajectories: local frames, the Fig. 4 DP against brute force,
//! gross errors bypassed, gaps bridged or restarted.

use super::*;

/// A uniform flow field.
struct ConstFlow {
    frames: usize,
    f: Pt,
}

impl ClipMotion for ConstFlow {
    fn frames(&self) -> usize {
        self.frames
    }
    fn size(&self) -> (usize, usize) {
        (160, 120)
    }
    fn flow(&self, t: usize, _p: Pt) -> Pt {
        if t + 1 < self.frames {
            self.f
        } else {
            Pt::default()
        }
    }
    fn g_plane(&self, _t: usize, out: &mut [u16]) {
        out.fill(0);
    }
    fn is_foreground(&self, _t: usize, x: usize, y: usize) -> bool {
        (70..90).contains(&x) && (20..100).contains(&y)
    }
}

/// A torso moving right by 1 px per frame.
fn moving_torso(n: usize) -> Vec<FrameTrack> {
    (0..n)
        .map(|m| {
            let x = 80 + i32::try_from(m).unwrap();
            let mut t: FrameTrack = [None; 10];
            t[Part::Torso.index()] = Some((Pt::px(x, 30), Pt::px(x, 90)));
            t
        })
        .collect()
}

#[test]
fn local_and_place_round_trip() {
    let (a, b) = (Pt::px(10, 10), Pt::px(40, 50));
    for p in [Pt::px(20, 30), Pt::px(5, 60), Pt::new(333, 401)] {
        let (u, w) = local(p, a, b);
        let q = place(
            &PointSeed {
                part: Part::Head,
                u,
                w,
            },
            a,
            b,
        );
        assert!(
            (q.x - p.x).abs() <= 2 && (q.y - p.y).abs() <= 2,
            "{p:?} → {q:?}"
        );
    }
    let end = PointSeed {
        part: Part::Head,
        u: U_ONE,
        w: 0,
    };
    assert_eq!(place(&end, a, b), b);
}

#[test]
fn gross_detection_errors_are_bypassed() {
    let n = 20;
    let mut tracks = moving_torso(n);
    // Two wrong jumps in a row (frames 7 and 8), as in Fig. 4.
    for m in [7, 8] {
        let (a, b) = tracks[m][Part::Torso.index()].unwrap();
        tracks[m][Part::Torso.index()] = Some((Pt::new(a.x + 400, a.y), b));
    }
    let motion = ConstFlow {
        frames: n,
        f: Pt::px(1, 0),
    };
    let seed = PointSeed {
        part: Part::Torso,
        u: 0,
        w: 0,
    };
    let tr = TrajectoryDp::new(TrajParams::default(), n).run(&seed, &tracks, &motion);
    for (m, p) in tr.points.iter().enumerate() {
        let x = 80 + i32::try_from(m).unwrap();
        assert_eq!(*p, Some(Pt::px(x, 30)), "frame {m}");
    }
}

#[test]
fn short_gaps_are_bridged_long_ones_restart() {
    let n = 30;
    let mut tracks = moving_torso(n);
    for m in (5..7).chain(12..20) {
        tracks[m][Part::Torso.index()] = None;
    }
    let motion = ConstFlow {
        frames: n,
        f: Pt::px(1, 0),
    };
    let seed = PointSeed {
        part: Part::Torso,
        u: U_ONE,
        w: 0,
    };
    let tr = TrajectoryDp::new(
        TrajParams {
            steps: 3,
            ..TrajParams::default()
        },
        n,
    )
    .run(&seed, &tracks, &motion);
    for (m, p) in tr.points.iter().enumerate() {
        let x = 80 + i32::try_from(m).unwrap();
        if (15..20).contains(&m) {
            assert_eq!(*p, None, "frame {m}: past S frames the path ends");
        } else {
            assert_eq!(*p, Some(Pt::px(x, 90)), "frame {m}");
        }
    }
}

#[test]
fn dp_is_the_shortest_path() {
    // Noisy detections, flow off by a little: compare with every slot path.
    let n = 6;
    let s = 2;
    let mut rng = 17u64;
    let mut rnd = |k: i32| {
        rng = rng
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        i32::try_from((rng >> 33) % u64::try_from(2 * k + 1).unwrap()).unwrap() - k
    };
    for _ in 0..20 {
        let mut tracks = moving_torso(n);
        for t in &mut tracks {
            if rnd(4) == 0 {
                t[Part::Torso.index()] = None;
            } else if let Some((a, b)) = t[Part::Torso.index()] {
                t[Part::Torso.index()] = Some((Pt::new(a.x + rnd(80), a.y + rnd(80)), b));
            }
        }
        let motion = ConstFlow {
            frames: n,
            f: Pt::new(16 + rnd(8), rnd(8)),
        };
        let seed = PointSeed {
            part: Part::Torso,
            u: 0,
            w: 0,
        };
        let mut dp = TrajectoryDp::new(
            TrajParams {
                steps: s,
                ..TrajParams::default()
            },
            n,
        );
        let tr = dp.run(&seed, &tracks, &motion);
        let cands = dp.cands.clone();
        if cands.iter().any(|c| c.iter().all(Option::is_none)) {
            continue;
        }
        let path_cost =
            |pts: &[Pt]| -> i64 { pts.windows(2).map(|w| isqrt(w[0].dist2(w[1]))).sum() };
        let mut best = i64::MAX;
        for code in 0..(s + 1).pow(u32::try_from(n).unwrap()) {
            let mut c = code;
            let mut pts = Vec::new();
            for cm in &cands {
                match cm[c % (s + 1)] {
                    Some(p) => pts.push(p),
                    None => break,
                }
                c /= s + 1;
            }
            if pts.len() == n {
                best = best.min(path_cost(&pts));
            }
        }
        let got: Vec<Pt> = tr.points.iter().map(|p| p.unwrap()).collect();
        assert_eq!(path_cost(&got), best);
    }
}

#[test]
fn seeds_lie_on_the_person_and_refined_parts_cover_the_clip() {
    let n = 12;
    let tracks = moving_torso(n);
    let motion = ConstFlow {
        frames: n,
        f: Pt::px(1, 0),
    };
    let seeds = seed_points(&tracks, &motion, 50, 1);
    assert_eq!(seeds.len(), 50);
    assert!(seeds.iter().all(|s| s.part == Part::Torso));
    assert_eq!(seeds, seed_points(&tracks, &motion, 50, 1));
    let dp_only = TrajParams {
        sweeps: 0,
        ..TrajParams::default()
    };
    let refined = refine_parts(&tracks, &motion, dp_only);
    assert_eq!(refined.len(), n);
    for (r, t) in refined.iter().zip(&tracks) {
        assert_eq!(r[Part::Torso.index()], t[Part::Torso.index()]);
        assert!(r[Part::Head.index()].is_none());
    }
    assert!(refine_parts(&[], &motion, TrajParams::default()).is_empty());
    assert!(seed_points(&[], &motion, 5, 1).is_empty());
    let one = refine_parts(&tracks[..1], &motion, dp_only);
    assert_eq!(one[0][Part::Torso.index()], tracks[0][Part::Torso.index()]);
    // With the energy refinement, exact detections and flow stay put
    // within a pixel (g is 0 on the person, the prior pulls to them).
    let e = refine_parts(&tracks, &motion, TrajParams::default());
    for (r, t) in e.iter().zip(&tracks) {
        let ((a, b), (c, d)) = (
            r[Part::Torso.index()].unwrap(),
            t[Part::Torso.index()].unwrap(),
        );
        for (p, q) in [(a, c), (b, d)] {
            assert!(
                (p.x - q.x).abs() <= 16 && (p.y - q.y).abs() <= 16,
                "{p:?} vs {q:?}"
            );
        }
    }
}

#[test]
fn clip_points_follow_each_sub_action() {
    let n = 30;
    let tracks = moving_torso(n);
    let motion = ConstFlow {
        frames: n,
        f: Pt::px(1, 0),
    };
    let ranges = [0..10, 10..30];
    let cp = ClipPoints::track(&tracks, &motion, &ranges, 4, TrajParams::default());
    assert_eq!(cp.blocks().len(), 2);
    assert_eq!((cp.blocks()[1].start, cp.blocks()[1].len), (10, 20));
    assert_eq!(cp.count(Part::Torso), 4);
    assert_eq!(cp.count(Part::Head), 0);
    for b in cp.blocks() {
        for t in &b.trajectories {
            // Distal half of the torso: u ≥ ½.
            assert!(t.seed.u >= U_ONE / 2, "{:?}", t.seed);
            assert_eq!(t.points.len(), b.len);
        }
    }
    // Every point is seen in every frame and moves with the torso, 1 px
    // a frame, within a pixel.
    for t in 0..n {
        for k in 0..4 {
            let p = cp.point(Part::Torso, k, t).unwrap();
            let q = cp.point(Part::Torso, k, if t == 0 { 0 } else { t - 1 });
            if t > 0 && t != 10 {
                let dx = p.x - q.unwrap().x;
                assert!((dx - 16).abs() <= 16, "frame {t} point {k}: dx {dx}");
            }
        }
        assert!(cp.point(Part::Torso, 4, t).is_none());
        assert!(cp.point(Part::Head, 0, t).is_none());
    }
    assert!(cp.point(Part::Torso, 0, n).is_none());
    // Empty and out-of-range sub-actions give no block.
    let none = ClipPoints::track(&tracks, &motion, &[40..50, 5..5], 4, TrajParams::default());
    assert!(none.blocks().is_empty());
    // A window sees its own frames only.
    let w = ClipWindow::new(&motion, 25, 10);
    assert_eq!(w.frames(), 5);
    assert_eq!(w.flow(3, Pt::px(0, 0)), Pt::px(1, 0));
    assert_eq!(w.flow(4, Pt::px(0, 0)), Pt::default());
}

/// The mask of [`ConstFlow`] from frame `from` on, on the left of the
/// frame (x < 40) before it: a panning camera's mask on the background.
struct LateMask {
    from: usize,
}

impl ClipMotion for LateMask {
    fn frames(&self) -> usize {
        10
    }
    fn size(&self) -> (usize, usize) {
        (160, 120)
    }
    fn flow(&self, _t: usize, _p: Pt) -> Pt {
        Pt::default()
    }
    fn g_plane(&self, _t: usize, out: &mut [u16]) {
        out.fill(0);
    }
    fn is_foreground(&self, t: usize, x: usize, y: usize) -> bool {
        if t < self.from {
            x < 40
        } else {
            (70..100).contains(&x) && (20..100).contains(&y)
        }
    }
}

#[test]
fn points_are_seeded_where_the_mask_agrees_with_the_torso() {
    let mut tracks = moving_torso(10);
    tracks[0][Part::Torso.index()] = None;
    // The torso from frame 1, the mask on it from frame 4.
    let late = LateMask { from: 4 };
    assert_eq!(seed_frame(&tracks, &late), Some(4));
    let seeds = seed_points(&tracks, &late, 20, 7);
    assert_eq!(seeds.len(), 20);
    // Never agreeing: the first frame with a torso, where no foreground
    // pixel is near a part and no point is hung.
    let never = LateMask { from: 10 };
    assert_eq!(seed_frame(&tracks, &never), Some(1));
    assert!(seed_points(&tracks, &never, 20, 7).is_empty());
    assert_eq!(seed_frame(&vec![[None; 10]; 3], &never), None);
}
