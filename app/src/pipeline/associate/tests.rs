//! Association: exactness against brute force and the paper's LP
//! relaxation, and the bad-input cases of the issue.

#![allow(clippy::needless_range_loop)] // index loops mirror the trellis notation

use super::*;
use crate::pipeline::parts::{SideHint, SCORE_ONE};
use crate::pipeline::rng::SplitMix64;

/// A uniform flow field over a `w × h` clip.
pub(crate) struct ConstFlow {
    pub frames: usize,
    pub f: Pt,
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
    fn is_foreground(&self, _t: usize, _x: usize, _y: usize) -> bool {
        true
    }
}

/// SplitMix64, for reproducible random instances.
pub(crate) struct Rng(SplitMix64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// Uniform in `lo..=hi`.
    pub fn range(&mut self, lo: i32, hi: i32) -> i32 {
        let span = u64::try_from(hi - lo + 1).unwrap();
        lo + i32::try_from(self.next() % span).unwrap()
    }
}

fn cand(p: Pt, d: Pt, score: u16) -> Candidate {
    Candidate {
        proximal: p,
        distal: d,
        score,
        side: SideHint::Unknown,
    }
}

/// Random candidates of type `t`: `k[m]` per frame, near two slowly moving
/// segments, with random scores.
fn random_clip(rng: &mut Rng, t: PartType, k: &[usize]) -> Vec<FrameParts> {
    let mut out = Vec::new();
    for (m, &km) in k.iter().enumerate() {
        let mut fp = FrameParts::default();
        let mi = i32::try_from(m).unwrap();
        for i in 0..km {
            let base = if i % 2 == 0 { 40 } else { 90 };
            let p = Pt::px(base + 2 * mi + rng.range(-6, 6), 50 + rng.range(-6, 6));
            let d = Pt::px(base + 2 * mi + rng.range(-6, 6), 80 + rng.range(-6, 6));
            let score = u16::try_from(rng.range(8000, i32::from(SCORE_ONE))).unwrap();
            fp.list_mut(t).insert(cand(p, d, score));
        }
        out.push(fp);
    }
    out
}

/// Every joint state sequence of type `t`, by brute force: the minimum of
/// [`Associator::objective`].
fn brute_force(
    a: &mut Associator,
    t: PartType,
    parts: &[FrameParts],
    motion: &ConstFlow,
    tracks: &[FrameTrack],
) -> i64 {
    let opts: Vec<Vec<[Option<u8>; 2]>> = parts
        .iter()
        .map(|fp| {
            let k = u8::try_from(fp.of(t).len()).unwrap();
            let mut v = Vec::new();
            let choices: Vec<Option<u8>> = std::iter::once(None).chain((0..k).map(Some)).collect();
            for &x in &choices {
                if t.is_paired() {
                    for &y in &choices {
                        if x.is_none() || x != y {
                            v.push([x, y]);
                        }
                    }
                } else {
                    v.push([x, None]);
                }
            }
            v
        })
        .collect();
    let mut idx = vec![0usize; parts.len()];
    let mut best = i64::MAX;
    loop {
        let picks: Vec<[Option<u8>; 2]> = idx.iter().zip(&opts).map(|(&i, o)| o[i]).collect();
        let e = a.objective(t, parts, motion, tracks, &picks).unwrap();
        best = best.min(e);
        let mut m = 0;
        loop {
            if m == idx.len() {
                return best;
            }
            idx[m] += 1;
            if idx[m] < opts[m].len() {
                break;
            }
            idx[m] = 0;
            m += 1;
        }
    }
}

fn picks_of(a: &Association, t: PartType) -> Vec<[Option<u8>; 2]> {
    a.picks.iter().map(|p| p[t.index()]).collect()
}

#[test]
fn dp_equals_brute_force_with_missing_and_k_above_two() {
    let mut rng = Rng(SplitMix64::new(7));
    let motion = ConstFlow {
        frames: 5,
        f: Pt::px(2, 0),
    };
    for trial in 0..40 {
        let t_len = 2 + trial % 4;
        let k: Vec<usize> = (0..t_len)
            .map(|_| usize::try_from(rng.range(0, 3)).unwrap())
            .collect();
        let ty = if trial % 5 == 4 {
            PartType::Torso
        } else {
            PartType::UpperArm
        };
        let parts = random_clip(&mut rng, ty, &k);
        // Small miss penalty, so that missing states are optimal sometimes.
        let params = AssocParams {
            miss: if trial % 2 == 0 { 16 * 4 } else { 16 * 60 },
            ..AssocParams::default()
        };
        let mut a = Associator::new(params, t_len);
        let got = a.run(&parts, &motion);
        let empty = vec![[None; 10]; t_len];
        let bf = brute_force(&mut a, ty, &parts, &motion, &empty);
        assert_eq!(got.cost[ty.index()], bf, "trial {trial} k {k:?}");
        let again = a
            .objective(ty, &parts, &motion, &empty, &picks_of(&got, ty))
            .unwrap();
        assert_eq!(again, bf, "the DP's picks cost its optimum (trial {trial})");
    }
}

#[test]
fn lower_limbs_follow_their_upper_limb_exactly() {
    // Lower arms conditioned on the associated upper arms: brute force with
    // the same anchors agrees with the DP.
    let mut rng = Rng(SplitMix64::new(11));
    let motion = ConstFlow {
        frames: 4,
        f: Pt::default(),
    };
    for trial in 0..20 {
        let t_len = 2 + trial % 3;
        let k: Vec<usize> = (0..t_len)
            .map(|_| usize::try_from(rng.range(1, 3)).unwrap())
            .collect();
        let mut parts = random_clip(&mut rng, PartType::UpperArm, &[2; 4][..t_len]);
        let lower = random_clip(&mut rng, PartType::LowerArm, &k);
        for (p, l) in parts.iter_mut().zip(&lower) {
            for c in l.of(PartType::LowerArm) {
                p.list_mut(PartType::LowerArm).insert(*c);
            }
        }
        let mut a = Associator::new(AssocParams::default(), t_len);
        let got = a.run(&parts, &motion);
        let bf = brute_force(&mut a, PartType::LowerArm, &parts, &motion, &got.tracks);
        assert_eq!(got.cost[PartType::LowerArm.index()], bf, "trial {trial}");
    }
}

#[test]
fn lower_arm_index_follows_the_upper_arm() {
    // Two arms hanging at x = 40 and x = 100; the lower arms come in random
    // order and with the worse score on the right one half the time.
    let mut rng = Rng(SplitMix64::new(3));
    let t_len = 30;
    let mut parts = Vec::new();
    for _ in 0..t_len {
        let mut fp = FrameParts::default();
        let sc = |r: &mut Rng| u16::try_from(r.range(20000, 32000)).unwrap();
        for x in [40, 100] {
            fp.list_mut(PartType::UpperArm).insert(cand(
                Pt::px(x, 30),
                Pt::px(x, 60),
                sc(&mut rng),
            ));
            fp.list_mut(PartType::LowerArm).insert(cand(
                Pt::px(x, 60),
                Pt::px(x, 90),
                sc(&mut rng),
            ));
        }
        parts.push(fp);
    }
    let motion = ConstFlow {
        frames: t_len,
        f: Pt::default(),
    };
    let got = Associator::new(AssocParams::default(), t_len).run(&parts, &motion);
    let x_of = |tr: &FrameTrack, p: Part| tr[p.index()].unwrap().0.x;
    let up1 = x_of(&got.tracks[0], Part::UpperArm1);
    for tr in &got.tracks {
        assert_eq!(x_of(tr, Part::UpperArm1), up1);
        assert_eq!(x_of(tr, Part::LowerArm1), up1);
        assert_ne!(x_of(tr, Part::LowerArm2), up1);
    }
}

/// The paper's LP relaxation (§2.2.1) of one limb pair with exactly two
/// candidates per frame and both limbs present: edge variables of the two
/// trellises, flow conservation, conflict sets. Returns the optimum and
/// the largest distance of a variable from {0, 1}.
#[allow(clippy::float_arithmetic)]
fn paper_lp(a: &Associator, t_len: usize) -> (f64, f64) {
    use good_lp::{microlp, variable, Expression, ProblemVariables, Solution, SolverModel};
    let mut vars = ProblemVariables::new();
    let mut obj = Expression::from(0.0);
    // src[n][x][y], e[n][m][x][y][z] with x, y, z in {1, 2}.
    let mut src = vec![[[None; 3]; 3]; 2];
    let mut e = vec![vec![[[[None; 3]; 3]; 3]; t_len.saturating_sub(2)]; 2];
    for n in 0..2 {
        for x in 1..3 {
            for y in 1..3 {
                let v = vars.add(variable().min(0.0).max(1.0));
                let c = a.data[0].u[n][x] + a.data[1].u[n][y] + a.pair(0, x, y);
                obj += f64::from(c) * v;
                src[n][x][y] = Some(v);
            }
        }
        for (m, layer) in e[n].iter_mut().enumerate() {
            for x in 1..3 {
                for y in 1..3 {
                    for z in 1..3 {
                        let v = vars.add(variable().min(0.0).max(1.0));
                        let c = a.data[m + 2].u[n][z] + a.pair(m + 1, y, z) + a.acc(m + 1, x, y, z);
                        obj += f64::from(c) * v;
                        layer[x][y][z] = Some(v);
                    }
                }
            }
        }
    }
    let all: Vec<good_lp::Variable> = src
        .iter()
        .flat_map(|s| s.iter().flatten().flatten().copied())
        .chain(e.iter().flat_map(|l| {
            l.iter()
                .flat_map(|q| q.iter().flatten().flatten().flatten().copied())
        }))
        .collect();
    let mut model = vars.minimise(obj.clone()).using(microlp);
    // Inflow of node (m, x, y) of limb n.
    let inflow = |n: usize, m: usize, x: usize, y: usize| -> Expression {
        if m == 0 {
            Expression::from(src[n][x][y].unwrap())
        } else {
            (1..3).map(|w| e[n][m - 1][w][x][y].unwrap()).sum()
        }
    };
    for n in 0..2 {
        let s: Expression = (1..3)
            .flat_map(|x| (1..3).map(move |y| (x, y)))
            .map(|(x, y)| src[n][x][y].unwrap())
            .sum();
        model.add_constraint(s.eq(1.0));
        for m in 0..t_len.saturating_sub(2) {
            for x in 1..3 {
                for y in 1..3 {
                    let out: Expression = (1..3).map(|z| e[n][m][x][y][z].unwrap()).sum();
                    model.add_constraint(inflow(n, m, x, y).eq(out));
                }
            }
        }
    }
    for m in 0..t_len - 1 {
        for c in 1..3 {
            let first: Expression = (0..2)
                .flat_map(|n| (1..3).map(move |y| (n, y)))
                .map(|(n, y)| inflow(n, m, c, y))
                .sum();
            model.add_constraint(first.leq(1.0));
            if m == t_len - 2 {
                let second: Expression = (0..2)
                    .flat_map(|n| (1..3).map(move |x| (n, x)))
                    .map(|(n, x)| inflow(n, m, x, c))
                    .sum();
                model.add_constraint(second.leq(1.0));
            }
        }
    }
    let sol = model.solve().expect("the LP is feasible");
    let frac = all
        .iter()
        .map(|&v| {
            let x = sol.value(v);
            x.min(1.0 - x).abs()
        })
        .fold(0.0, f64::max);
    (sol.eval(&obj), frac)
}

#[test]
#[allow(clippy::float_arithmetic)]
fn paper_lp_relaxation_is_integral_and_equals_the_dp() {
    let mut rng = Rng(SplitMix64::new(5));
    for trial in 0..30 {
        let t_len = 2 + trial % 6;
        let parts = random_clip(&mut rng, PartType::UpperArm, &vec![2; t_len]);
        let motion = ConstFlow {
            frames: t_len,
            f: Pt::new(rng.range(-40, 40), rng.range(-40, 40)),
        };
        // Missing never pays: the paper's instance has both limbs present.
        let params = AssocParams {
            miss: 1 << 18,
            gap: 1 << 18,
            ..AssocParams::default()
        };
        let mut a = Associator::new(params, t_len);
        let got = a.run(&parts, &motion);
        a.prepare(PartType::UpperArm, &parts, &motion, &got.tracks);
        let (lp, frac) = paper_lp(&a, t_len);
        let dp = got.cost[PartType::UpperArm.index()] as f64;
        assert!(frac < 1e-6, "trial {trial}: fractional LP optimum ({frac})");
        assert!(
            (lp - dp).abs() <= 1e-6 * dp.max(1.0),
            "trial {trial}: LP {lp} vs DP {dp}"
        );
    }
}

#[test]
fn no_detections_single_frame_and_empty_clip() {
    let motion = ConstFlow {
        frames: 10,
        f: Pt::default(),
    };
    let mut a = Associator::new(AssocParams::default(), 10);
    let none = a.run(&[FrameParts::default(); 10], &motion);
    assert_eq!(none.tracks.len(), 10);
    assert!(none.tracks.iter().all(|t| t.iter().all(Option::is_none)));
    assert!(a.run(&[], &motion).tracks.is_empty());
    let mut one = FrameParts::default();
    one.list_mut(PartType::Torso)
        .insert(cand(Pt::px(80, 30), Pt::px(80, 80), SCORE_ONE));
    for x in [60, 100] {
        one.list_mut(PartType::UpperLeg)
            .insert(cand(Pt::px(x, 80), Pt::px(x, 100), SCORE_ONE / 2));
    }
    let r = a.run(&[one], &motion);
    assert_eq!(r.tracks.len(), 1);
    assert!(r.tracks[0][Part::Torso.index()].is_some());
    assert!(r.tracks[0][Part::UpperLeg1.index()].is_some());
    assert!(r.tracks[0][Part::UpperLeg2.index()].is_some());
    assert!(r.tracks[0][Part::Head.index()].is_none());
}

#[test]
fn tracks_end_and_restart_when_the_person_leaves() {
    let t_len = 40;
    let present = |m: usize| !(15..25).contains(&m);
    let mut parts = Vec::new();
    for m in 0..t_len {
        let mut fp = FrameParts::default();
        if present(m) {
            let dx = i32::try_from(m / 4).unwrap();
            for (t, xs, y0, y1) in [
                (PartType::Torso, &[80][..], 30, 70),
                (PartType::Head, &[80][..], 30, 12),
                (PartType::UpperArm, &[60, 100][..], 30, 50),
                (PartType::LowerArm, &[60, 100][..], 50, 70),
                (PartType::UpperLeg, &[70, 90][..], 70, 90),
                (PartType::LowerLeg, &[70, 90][..], 90, 110),
            ] {
                for &x in xs {
                    fp.list_mut(t).insert(cand(
                        Pt::px(x + dx, y0),
                        Pt::px(x + dx, y1),
                        SCORE_ONE - 100,
                    ));
                }
            }
        }
        parts.push(fp);
    }
    let motion = ConstFlow {
        frames: t_len,
        f: Pt::default(),
    };
    let r = Associator::new(AssocParams::default(), t_len).run(&parts, &motion);
    for (m, tr) in r.tracks.iter().enumerate() {
        for p in Part::ALL {
            assert_eq!(
                tr[p.index()].is_some(),
                present(m),
                "{} frame {m}",
                p.name()
            );
        }
    }
    // After the return, each index sits on one side for good.
    let side = |tr: &FrameTrack, p: Part| {
        tr[p.index()].unwrap().0.x < tr[Part::Torso.index()].unwrap().0.x
    };
    for p in [
        Part::UpperArm1,
        Part::LowerArm1,
        Part::UpperLeg1,
        Part::LowerLeg1,
    ] {
        let s0 = side(&r.tracks[25], p);
        assert!(
            r.tracks[25..].iter().all(|tr| side(tr, p) == s0),
            "{}",
            p.name()
        );
        let s1 = side(&r.tracks[0], p);
        assert!(
            r.tracks[..15].iter().all(|tr| side(tr, p) == s1),
            "{}",
            p.name()
        );
    }
}

#[test]
fn norm_is_a_truncated_square() {
    assert_eq!(norm(0, 0, 100), 0);
    assert_eq!(norm(-16, 0, 100), 16);
    assert_eq!(norm(12, 16, 100), 25);
    assert_eq!(norm(1000, 1000, 100), 625);
    assert_eq!(norm(i32::MIN, i32::MIN, 1 << 10), 1 << 16);
}

#[test]
fn side_hints_decide_the_index() {
    // Two static arms, mirror images: the objective is symmetric in the
    // index, so only the hints can tell which is limb 1.
    let t_len = 6;
    let motion = ConstFlow {
        frames: t_len,
        f: Pt::default(),
    };
    for flip in [false, true] {
        let parts: Vec<FrameParts> = (0..t_len)
            .map(|_| {
                let mut fp = FrameParts::default();
                for (x, side) in [(40, SideHint::Right), (90, SideHint::Left)] {
                    let mut c = cand(Pt::px(x, 50), Pt::px(x, 80), SCORE_ONE);
                    c.side = if flip {
                        if side == SideHint::Left {
                            SideHint::Right
                        } else {
                            SideHint::Left
                        }
                    } else {
                        side
                    };
                    fp.list_mut(PartType::UpperArm).insert(c);
                }
                fp
            })
            .collect();
        let got = Associator::new(AssocParams::default(), t_len).run(&parts, &motion);
        let want_x = if flip { 40 } else { 90 };
        for tr in &got.tracks {
            let (p, _) = tr[Part::UpperArm1.index()].unwrap();
            assert_eq!(p.x, Pt::px(want_x, 0).x, "limb 1 is the hinted left");
        }
    }
}

#[test]
fn a_lower_limb_takes_the_side_its_upper_limb_was_given() {
    // A side view: two thighs from hips 50 px apart meet at one knee, and
    // the two shins below it coincide. The network flips both sides in
    // frames 6–7; the thighs keep their index by geometry, so limb 1's
    // thigh is then the one hinted right, and its shin must be the one
    // hinted right too (the network's own knee joins them), not the one
    // hinted left.
    let t_len = 8;
    let motion = ConstFlow {
        frames: t_len,
        f: Pt::default(),
    };
    let other = |s: SideHint| match s {
        SideHint::Left => SideHint::Right,
        _ => SideHint::Left,
    };
    let parts: Vec<FrameParts> = (0..t_len)
        .map(|m| {
            let mut fp = FrameParts::default();
            for (x, side) in [(90, SideHint::Left), (40, SideHint::Right)] {
                let side = if m >= 6 { other(side) } else { side };
                let mut up = cand(Pt::px(x, 50), Pt::px(65, 80), SCORE_ONE);
                up.side = side;
                fp.list_mut(PartType::UpperLeg).insert(up);
                let mut low = cand(Pt::px(65, 80), Pt::px(65, 110), SCORE_ONE);
                low.side = side;
                fp.list_mut(PartType::LowerLeg).insert(low);
            }
            fp
        })
        .collect();
    let got = Associator::new(AssocParams::default(), t_len).run(&parts, &motion);
    for (m, fp) in parts.iter().enumerate() {
        let side_of = |t: PartType| {
            let pick = got.picks[m][t.index()][0].expect("limb 1 present");
            fp.of(t)[usize::from(pick)].side
        };
        let thigh = fp.of(PartType::UpperLeg)
            [usize::from(got.picks[m][PartType::UpperLeg.index()][0].unwrap())];
        assert_eq!(
            thigh.proximal.x,
            Pt::px(90, 0).x,
            "frame {m}: the thigh keeps its index"
        );
        assert_eq!(
            side_of(PartType::LowerLeg),
            side_of(PartType::UpperLeg),
            "frame {m}"
        );
    }
}

#[test]
fn torso_side_keeps_a_lone_leg_on_its_index() {
    // One leg only, on the image right of the torso, with a gross error in
    // the middle: the lone leg stays limb 1 (the image-right side) in
    // every frame it is taken.
    let t_len = 12;
    let motion = ConstFlow {
        frames: t_len,
        f: Pt::default(),
    };
    let parts: Vec<FrameParts> = (0..t_len)
        .map(|m| {
            let mut fp = FrameParts::default();
            fp.list_mut(PartType::Torso)
                .insert(cand(Pt::px(80, 30), Pt::px(80, 70), SCORE_ONE));
            let x = if m == 6 { 110 } else { 90 };
            fp.list_mut(PartType::UpperLeg)
                .insert(cand(Pt::px(x, 70), Pt::px(x, 100), SCORE_ONE));
            fp
        })
        .collect();
    let got = Associator::new(AssocParams::default(), t_len).run(&parts, &motion);
    for (m, tr) in got.tracks.iter().enumerate() {
        assert!(tr[Part::UpperLeg2.index()].is_none(), "frame {m}: {tr:?}");
    }
    assert_eq!(
        wrong_side_q4(
            &Axis::of(Pt::px(80, 30), Pt::px(80, 70)),
            Pt::px(90, 70),
            1,
            16 * 48
        ),
        16 * 10
    );
    assert_eq!(
        wrong_side_q4(
            &Axis::of(Pt::px(80, 30), Pt::px(80, 70)),
            Pt::px(90, 70),
            0,
            16 * 48
        ),
        0
    );
    assert_eq!(
        wrong_side_q4(
            &Axis::of(Pt::px(80, 30), Pt::px(80, 30)),
            Pt::px(90, 70),
            1,
            16 * 48
        ),
        0
    );
}

/// A plain second-order DP over the joint states of every frame (no
/// blocks, no packed keys, i64 costs): the reference for long clips that
/// brute force cannot reach.
fn reference_dp(a: &mut Associator, t: PartType, parts: &[FrameParts], motion: &ConstFlow) -> i64 {
    let empty = vec![[None; 10]; parts.len()];
    a.prepare(t, parts, motion, &empty);
    let t_len = parts.len();
    let states: Vec<Vec<(usize, usize)>> = a
        .data
        .iter()
        .map(|d| {
            let mut v = Vec::new();
            for x in 0..usize::from(d.na) {
                for y in 0..usize::from(d.nb) {
                    if x == 0 || x != y {
                        v.push((x, y));
                    }
                }
            }
            v
        })
        .collect();
    let u = |a: &Associator, m: usize, s: (usize, usize)| i64::from(a.unary(m, s.0, s.1));
    if t_len == 1 {
        return states[0].iter().map(|&s| u(a, 0, s)).min().unwrap();
    }
    // v[i][j]: best cost of frames 0..=m ending in (states[m-1][i], states[m][j]).
    let mut v: Vec<Vec<i64>> = states[0]
        .iter()
        .map(|&s0| {
            states[1]
                .iter()
                .map(|&s1| {
                    u(a, 0, s0)
                        + u(a, 1, s1)
                        + i64::from(a.pair(0, s0.0, s1.0))
                        + i64::from(a.pair(0, s0.1, s1.1))
                })
                .collect()
        })
        .collect();
    for m in 1..t_len - 1 {
        let mut nv = vec![vec![i64::MAX; states[m + 1].len()]; states[m].len()];
        for (j, &s1) in states[m].iter().enumerate() {
            for (k, &s2) in states[m + 1].iter().enumerate() {
                let link = u(a, m + 1, s2)
                    + i64::from(a.pair(m, s1.0, s2.0))
                    + i64::from(a.pair(m, s1.1, s2.1));
                for (i, &s0) in states[m - 1].iter().enumerate() {
                    let c = v[i][j]
                        + link
                        + i64::from(a.acc(m, s0.0, s1.0, s2.0))
                        + i64::from(a.acc(m, s0.1, s1.1, s2.1));
                    nv[j][k] = nv[j][k].min(c);
                }
            }
        }
        v = nv;
    }
    v.into_iter().flatten().min().unwrap()
}

#[test]
fn dp_equals_brute_force_with_four_candidates() {
    let mut rng = Rng(SplitMix64::new(11));
    let motion = ConstFlow {
        frames: 4,
        f: Pt::px(1, 1),
    };
    for trial in 0..12 {
        let t_len = 2 + trial % 3;
        // At least one frame with four candidates (the widest block).
        let k: Vec<usize> = (0..t_len)
            .map(|m| {
                if m == trial % t_len {
                    4
                } else {
                    usize::try_from(rng.range(0, 4)).unwrap()
                }
            })
            .collect();
        let ty = if trial % 4 == 3 {
            PartType::Head
        } else {
            PartType::LowerLeg
        };
        let parts = random_clip(&mut rng, ty, &k);
        let params = AssocParams {
            miss: 16 * (4 + 30 * i32::try_from(trial % 2).unwrap()),
            ..AssocParams::default()
        };
        let mut a = Associator::new(params, t_len);
        let got = a.run(&parts, &motion);
        let empty = vec![[None; 10]; t_len];
        let bf = brute_force(&mut a, ty, &parts, &motion, &empty);
        assert_eq!(got.cost[ty.index()], bf, "trial {trial} k {k:?}");
    }
}

#[test]
fn dp_equals_a_plain_dp_on_long_clips_with_varying_candidate_counts() {
    let mut rng = Rng(SplitMix64::new(23));
    let motion = ConstFlow {
        frames: 80,
        f: Pt::px(2, -1),
    };
    for trial in 0..16 {
        let t_len = 20 + 4 * trial;
        // Runs of wide and narrow frames, so blocks grow and shrink.
        let k: Vec<usize> = (0..t_len)
            .map(|m| {
                let hi = [0, 1, 2, 3, 4][(m / 3 + trial) % 5];
                usize::try_from(rng.range(0, hi)).unwrap()
            })
            .collect();
        let ty = [PartType::UpperArm, PartType::Torso, PartType::LowerArm][trial % 3];
        let parts = random_clip(&mut rng, ty, &k);
        let params = AssocParams {
            miss: 16 * (4 + 40 * i32::try_from(trial % 2).unwrap()),
            ..AssocParams::default()
        };
        let mut a = Associator::new(params, t_len);
        let got = a.run(&parts, &motion);
        let want = reference_dp(&mut a, ty, &parts, &motion);
        assert_eq!(got.cost[ty.index()], want, "trial {trial} k {k:?}");
        let empty = vec![[None; 10]; t_len];
        let again = a
            .objective(ty, &parts, &motion, &empty, &picks_of(&got, ty))
            .unwrap();
        assert_eq!(
            again, want,
            "the DP's picks cost its optimum (trial {trial})"
        );
    }
}

#[test]
fn geometry_outweighs_a_run_of_flipped_hints() {
    // A torso at x = 65 and two static upper arms at x = 50 and 80; the
    // hints flip for frames 10..=16. The clip's hints agree with the
    // geometry (a person facing the camera), so in the run taking the
    // image-right arm as limb 1 against its hint costs less than
    // following the hint onto the wrong side; with every hint mirrored (a
    // person facing away) the sides mirror too. (Where a run is bounded by
    // frames in which the two candidates coincide, handing the index over
    // is nearly free and this difference decides it.)
    let t_len = 30;
    let motion = ConstFlow {
        frames: t_len,
        f: Pt::default(),
    };
    for away in [false, true] {
        let parts: Vec<FrameParts> = (0..t_len)
            .map(|m| {
                let mut fp = FrameParts::default();
                fp.list_mut(PartType::Torso).insert(cand(
                    Pt::px(65, 30),
                    Pt::px(65, 70),
                    SCORE_ONE,
                ));
                let run = (10..=16).contains(&m);
                for (x, left) in [(50, false), (80, true)] {
                    let mut c = cand(
                        Pt::px(x, 32),
                        Pt::px(x, 55),
                        if left { SCORE_ONE - 100 } else { SCORE_ONE },
                    );
                    c.side = if left ^ run ^ away {
                        SideHint::Left
                    } else {
                        SideHint::Right
                    };
                    fp.list_mut(PartType::UpperArm).insert(c);
                }
                fp
            })
            .collect();
        let mut a = Associator::new(AssocParams::default(), t_len);
        let got = a.run(&parts, &motion);
        assert_eq!(a.orient, if away { -1 } else { 1 });
        a.prepare(PartType::UpperArm, &parts, &motion, &got.tracks);
        // Candidate 0 is the arm at x = 50 (the higher score), 1 at x = 80.
        let (own, other) = if away { (1, 2) } else { (2, 1) };
        for m in 10..=16 {
            let u = a.data[m].u;
            // Limb 1 on its geometric side, limb 2 on the other.
            let geometric = u[0][own] + u[1][other];
            let hinted = u[0][other] + u[1][own];
            assert!(geometric < hinted, "frame {m} (away {away}): {u:?}");
        }
        let want_x = if away { 50 } else { 80 };
        for tr in &got.tracks {
            let (p, _) = tr[Part::UpperArm1.index()].unwrap();
            assert_eq!(p.x, Pt::px(want_x, 0).x, "away {away}");
        }
    }
}

#[test]
fn stitching_across_a_gap_weighs_the_hints() {
    // Upper arms at x 90 (limb 1, hinted left) and 40 before an empty gap;
    // after it, the left-hinted arm at 62 and the right-hinted one at 68.
    // Across the gap, swapping is 19,200 nearer; keeping the hints saves
    // 2 × 1600 a frame over 8 frames. Without hints, nearer wins.
    let t_len = 14;
    let motion = ConstFlow {
        frames: t_len,
        f: Pt::default(),
    };
    for hinted in [true, false] {
        let side = |s: SideHint| if hinted { s } else { SideHint::Unknown };
        let parts: Vec<FrameParts> = (0..t_len)
            .map(|m| {
                let mut fp = FrameParts::default();
                let arms = match m {
                    0..=3 => [(90, SideHint::Left), (40, SideHint::Right)],
                    4..=5 => return fp,
                    _ => [(62, SideHint::Left), (68, SideHint::Right)],
                };
                for (x, s) in arms {
                    let mut c = cand(Pt::px(x, 50), Pt::px(x, 80), SCORE_ONE);
                    c.side = side(s);
                    fp.list_mut(PartType::UpperArm).insert(c);
                }
                fp
            })
            .collect();
        let got = Associator::new(AssocParams::default(), t_len).run(&parts, &motion);
        let x1 = |m: usize| got.tracks[m][Part::UpperArm1.index()].unwrap().0.x;
        assert_eq!(x1(0), Pt::px(90, 0).x);
        let want = if hinted { 62 } else { 68 };
        for m in 6..t_len {
            assert_eq!(x1(m), Pt::px(want, 0).x, "hinted {hinted}, frame {m}");
        }
    }
}
