//! Initial point trajectories (§2.2.2, Fig. 4) of 200 points over 450
//! frames: a torso and two swinging arms, detections with ±3 px noise and
//! a gross error in 5 % of frames, a smooth position-dependent flow; the DP
//! with `S = 3` prediction steps for every point, and `refine_parts` (the
//! 20 end points).
//!
//! `cargo bench -p kinogram --bench trajectory`

use criterion::{criterion_group, criterion_main, Criterion};
use kinogram::pipeline::clip::ClipMotion;
use kinogram::pipeline::parts::{FrameTrack, Part, Pt};
use kinogram::pipeline::trajectory::refine::{RefineParams, Refinement};
use kinogram::pipeline::trajectory::{refine_parts, seed_points, TrajParams, TrajectoryDp};

const FRAMES: usize = 450;
const POINTS: usize = 200;

struct Field(usize);

impl ClipMotion for Field {
    fn frames(&self) -> usize {
        self.0
    }
    fn size(&self) -> (usize, usize) {
        (160, 120)
    }
    fn flow(&self, _t: usize, p: Pt) -> Pt {
        Pt::new(((p.y >> 4) % 7) - 3, ((p.x >> 4) % 5) - 2)
    }
    fn g_plane(&self, _t: usize, out: &mut [u16]) {
        out.fill(0);
    }
    fn is_foreground(&self, _t: usize, x: usize, y: usize) -> bool {
        (50..110).contains(&x) && (20..110).contains(&y)
    }
}

fn tracks() -> Vec<FrameTrack> {
    let mut state = 5u64;
    let mut rnd = move |k: i32| {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        let r = i32::try_from((state >> 33) % 1000).unwrap_or(0);
        (r % (2 * k + 1)) - k
    };
    (0..FRAMES)
        .map(|m| {
            let a = (m as f64 / 25.0).sin();
            let mut t: FrameTrack = [None; 10];
            let mut put =
                |p: Part, x0: f64, y0: f64, x1: f64, y1: f64, rnd: &mut dyn FnMut(i32) -> i32| {
                    let gross = if rnd(10) == 0 { 400 } else { 0 };
                    let q = |v: f64| (v * 16.0) as i32;
                    t[p.index()] = Some((
                        Pt::new(q(x0) + rnd(48) + gross, q(y0) + rnd(48)),
                        Pt::new(q(x1) + rnd(48), q(y1) + rnd(48)),
                    ));
                };
            put(Part::Torso, 80.0, 35.0, 80.0, 75.0, &mut rnd);
            put(Part::Head, 80.0, 35.0, 80.0, 20.0, &mut rnd);
            put(Part::UpperArm1, 70.0, 38.0, 62.0 - 8.0 * a, 55.0, &mut rnd);
            put(Part::UpperArm2, 90.0, 38.0, 98.0 + 8.0 * a, 55.0, &mut rnd);
            put(Part::UpperLeg1, 75.0, 75.0, 73.0, 95.0, &mut rnd);
            put(Part::UpperLeg2, 85.0, 75.0, 87.0, 95.0, &mut rnd);
            t
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let tracks = tracks();
    let motion = Field(FRAMES);
    let seeds = seed_points(&tracks, &motion, POINTS, 1);
    assert_eq!(seeds.len(), POINTS);
    let mut dp = TrajectoryDp::new(TrajParams::default(), FRAMES);
    let mut g = c.benchmark_group("trajectory_450_frames");
    g.sample_size(20);
    g.bench_function("initial_dp_200_points", |b| {
        b.iter(|| {
            seeds
                .iter()
                .map(|s| dp.run(s, &tracks, &motion).points.len())
                .sum::<usize>()
        })
    });
    g.bench_function("refine_parts", |b| {
        b.iter(|| refine_parts(&tracks, &motion, TrajParams::default()).len())
    });
    g.finish();

    // Refinement of the 200 DP trajectories: gradient descent with the best
    // fixed step (of those tried) for 1000 iterations, and as many block
    // Gauss–Seidel sweeps as it takes to reach at most that energy.
    let trajs: Vec<_> = seeds.iter().map(|s| dp.run(s, &tracks, &motion)).collect();
    let r = Refinement::new(&trajs, &motion, 0, RefineParams::default());
    let e0 = r.energy(&r.initial());
    let mut best = (i128::MAX, 0);
    for step in [1000, 2000, 3000, 3500, 4000, 4400] {
        let mut x = r.initial();
        r.gradient_descent(&mut x, 1000, step);
        let e = r.energy(&x);
        eprintln!("gradient descent, step {step}/2^24: energy {e}");
        if e < best.0 {
            best = (e, step);
        }
    }
    let mut sweeps = 0;
    let mut e_gs = e0;
    while e_gs > best.0 && sweeps < 100 {
        sweeps += 1;
        let mut x = r.initial();
        r.gauss_seidel(&mut x, sweeps);
        e_gs = r.energy(&x);
    }
    eprintln!(
        "energy: initial {e0}, GD 1000 × step {} → {}, GS {sweeps} sweeps → {e_gs} ({} edges)",
        best.1,
        best.0,
        r.edges().len()
    );
    let mut g = c.benchmark_group("refine_200_points_450_frames");
    g.sample_size(10);
    g.bench_function(format!("gauss_seidel_{sweeps}_sweeps"), |b| {
        b.iter(|| {
            let mut x = r.initial();
            r.gauss_seidel(&mut x, sweeps);
            x.len()
        })
    });
    g.bench_function("gradient_descent_1000", |b| {
        b.iter(|| {
            let mut x = r.initial();
            r.gradient_descent(&mut x, 1000, best.1);
            x.len()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
