//! Association (§2.2.1) of 10,000 frames of noisy, side-blind candidates:
//! a stick figure swinging its arms and legs, every part detected with
//! probability 0.9 (end points ±3 px), a false positive per limb type with
//! probability 0.3, candidates in score order (so sides come in random
//! order). `typical` is that mix (≈ 2.1 candidates per limb type);
//! `four_candidates` fills every limb type with 4 (the worst case).
//!
//! `cargo bench -p kinogram --bench associate`

use criterion::{criterion_group, criterion_main, Criterion};
use kinogram::pipeline::associate::{AssocParams, Associator};
use kinogram::pipeline::clip::ClipMotion;
use kinogram::pipeline::parts::{Candidate, FrameParts, PartType, Pt, SideHint};
use kinogram::pipeline::rng::SplitMix64;

const FRAMES: usize = 10_000;

struct Still(usize);

impl ClipMotion for Still {
    fn frames(&self) -> usize {
        self.0
    }
    fn size(&self) -> (usize, usize) {
        (160, 120)
    }
    fn flow(&self, _t: usize, p: Pt) -> Pt {
        // A gentle, position-dependent field so the lookup is not constant.
        Pt::new((p.y >> 6) & 3, (p.x >> 6) & 3)
    }
    fn g_plane(&self, _t: usize, out: &mut [u16]) {
        out.fill(0);
    }
    fn is_foreground(&self, _t: usize, _x: usize, _y: usize) -> bool {
        true
    }
}

struct Rng(SplitMix64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0.next_u64()
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn jitter(&mut self, px: f64) -> f64 {
        (self.unit() * 2.0 - 1.0) * px
    }
}

fn q4(x: f64) -> i32 {
    (x * 16.0).round() as i32
}

/// The stick figure of frame `m`: per part type, one or two segments.
fn figure(m: usize) -> Vec<(PartType, [f64; 4])> {
    let t = m as f64 / 25.0;
    let (neck, pelvis) = ([80.0, 35.0], [80.0, 70.0]);
    let mut out = vec![
        (PartType::Torso, [neck[0], neck[1], pelvis[0], pelvis[1]]),
        (PartType::Head, [neck[0], neck[1], neck[0], neck[1] - 15.0]),
    ];
    for side in [-1.0, 1.0] {
        let a = 0.3 + 1.2 * (0.5 + 0.5 * (t * 1.3 + side).sin());
        let sh = [80.0 + side * 10.0, 38.0];
        let el = [sh[0] + side * 18.0 * a.sin(), sh[1] + 18.0 * a.cos()];
        let wr = [
            el[0] + side * 16.0 * (a * 1.4).sin(),
            el[1] + 16.0 * (a * 1.4).cos(),
        ];
        out.push((PartType::UpperArm, [sh[0], sh[1], el[0], el[1]]));
        out.push((PartType::LowerArm, [el[0], el[1], wr[0], wr[1]]));
        let k = 0.2 * (t * 0.9 + side).sin();
        let hip = [80.0 + side * 6.0, 70.0];
        let kn = [hip[0] + 20.0 * k, hip[1] + 20.0];
        let an = [kn[0], kn[1] + 20.0];
        out.push((PartType::UpperLeg, [hip[0], hip[1], kn[0], kn[1]]));
        out.push((PartType::LowerLeg, [kn[0], kn[1], an[0], an[1]]));
    }
    out
}

fn clip(four: bool) -> Vec<FrameParts> {
    let mut rng = Rng(SplitMix64::new(1));
    (0..FRAMES)
        .map(|m| {
            let mut fp = FrameParts::default();
            for (ty, s) in figure(m) {
                if rng.unit() < 0.9 || four {
                    let c = Candidate {
                        proximal: Pt::new(q4(s[0] + rng.jitter(3.0)), q4(s[1] + rng.jitter(3.0))),
                        distal: Pt::new(q4(s[2] + rng.jitter(3.0)), q4(s[3] + rng.jitter(3.0))),
                        score: (16000.0 + rng.unit() * 16000.0) as u16,
                        side: SideHint::Unknown,
                    };
                    fp.list_mut(ty).insert(c);
                }
            }
            for ty in PartType::ALL.into_iter().filter(|t| t.is_paired()) {
                let extra = if four {
                    2
                } else {
                    usize::from(rng.unit() < 0.3)
                };
                for _ in 0..extra {
                    let (x, y) = (20.0 + rng.unit() * 120.0, 20.0 + rng.unit() * 80.0);
                    fp.list_mut(ty).insert(Candidate {
                        proximal: Pt::new(q4(x), q4(y)),
                        distal: Pt::new(q4(x + 10.0), q4(y + 12.0)),
                        score: (rng.unit() * 16000.0) as u16,
                        side: SideHint::Unknown,
                    });
                }
            }
            fp
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let motion = Still(FRAMES);
    let mut g = c.benchmark_group("associate_10000_frames");
    g.sample_size(20);
    for (name, four) in [("typical", false), ("four_candidates", true)] {
        let parts = clip(four);
        let mut a = Associator::new(AssocParams::default(), FRAMES);
        g.bench_function(name, |b| b.iter(|| a.run(&parts, &motion).cost));
        // CPU time of single runs on this thread, which a busy machine
        // inflates less than wall-clock time.
        let mut cpu: Vec<u64> = (0..7)
            .filter_map(|_| {
                let t0 = thread_cpu_ns()?;
                std::hint::black_box(a.run(&parts, &motion).cost);
                Some(thread_cpu_ns()? - t0)
            })
            .collect();
        cpu.sort_unstable();
        if let Some(m) = cpu.get(cpu.len() / 2) {
            eprintln!(
                "associate_10000_frames/{name}: CPU time median {:.1} ms over {} runs",
                *m as f64 / 1e6,
                cpu.len()
            );
        }
    }
    g.finish();
}

/// Nanoseconds this thread has run on a CPU (`/proc/thread-self/schedstat`).
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

criterion_group!(benches, bench);
criterion_main!(benches);
