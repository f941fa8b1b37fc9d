//! Tree-model inference over the silhouette: the torso (with the head) is
//! the root, found by exhaustive search over neck position, direction and
//! length on a coarse grid, refined on a finer one; each limb is a
//! two-segment chain hanging from an anchor offset sideways from the neck
//! (arms) or the pelvis (legs), found by exhaustive search over anchor
//! offset, both directions and both lengths, pruned to the best upper
//! segments. Several chains per limb pair are kept by non-maximum
//! suppression on the elbow / knee and wrist / ankle positions.

use crate::pipeline::parts::Pt;

use super::evidence::{Evidence, SampleSpec};
use super::geometry::{advance, dir_gap, dist_q4, sideways, turn, DIRS};

/// How one segment type is scored.
#[derive(Debug, Clone, Copy)]
pub struct SegSpec {
    /// Full (unforeshortened) length, per mille of the stature.
    pub len_pm: i32,
    /// Samples; its `cap` is the part's half-width in per mille of the
    /// stature, turned into chamfer units per frame.
    pub sample: SampleSpec,
    /// Length choices, per mille of the full length, and the Q8 penalty of
    /// each (foreshortening prior).
    pub scales: [(i32, i32); 3],
    /// Beyond the distal end by this (per mille of the stature) the mask
    /// should end: a Q8 bonus of [`Self::end_bonus`] when it does. 0: no
    /// end test.
    pub end_pm: i32,
    /// Bonus of the end test, Q8.
    pub end_bonus: i32,
    /// Beside the segment's middle by this (per mille of the stature, each
    /// way) the mask should be absent: a Q8 bonus of [`Self::side_bonus`]
    /// per side where it is (a head is narrower than the shoulders). 0: no
    /// side test.
    pub side_pm: i32,
    /// Bonus of each side test, Q8.
    pub side_bonus: i32,
}

/// A scored segment state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SegState {
    /// Proximal end, Q4.
    pub a: Pt,
    /// Distal end, Q4.
    pub b: Pt,
    /// Direction index.
    pub k: usize,
    /// Q8 score (mean sample score minus penalties plus bonus).
    pub score: i32,
}

/// A scored two-segment chain (upper, lower).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Chain {
    /// Upper segment.
    pub upper: SegState,
    /// Lower segment.
    pub lower: SegState,
    /// Sum of the two scores, Q8.
    pub score: i32,
}

/// Scores a segment of `spec` from `a` in direction `k` with scale index
/// `si`, for stature `stature` (Q4).
pub fn score_seg(
    ev: &Evidence,
    spec: &SegSpec,
    a: Pt,
    k: usize,
    si: usize,
    stature: i32,
) -> SegState {
    let (scale, pen) = spec.scales[si];
    let len = stature * spec.len_pm / 1000 * scale / 1000;
    let n = i32::try_from(spec.sample.n.max(1)).unwrap_or(1);
    let cap = 3 * stature * i32::from(spec.sample.cap) / (16 * 1000);
    let sample = SampleSpec {
        cap: u16::try_from(cap.clamp(1, 4000)).unwrap_or(1),
        ..spec.sample
    };
    let mean = ev.segment(a, k, len, &sample) / n;
    let b = advance(a, k, len);
    let mut score = mean - pen;
    if spec.end_pm > 0 {
        let beyond = advance(b, k, stature * spec.end_pm / 1000);
        if ev.inside(b) && !ev.inside(beyond) {
            score += spec.end_bonus;
        }
    }
    if spec.side_pm > 0 {
        let mid = advance(a, k, len / 2);
        let off = stature * spec.side_pm / 1000;
        for o in [off, -off] {
            if !ev.inside(super::geometry::sideways(mid, k, o)) {
                score += spec.side_bonus;
            }
        }
    }
    SegState { a, b, k, score }
}

/// Keeps `items` (length ≤ `cap`) sorted by descending score; inserts `s`
/// when it beats the worst or there is room.
fn keep_top<T: Copy>(items: &mut [T], len: &mut usize, s: T, score: impl Fn(&T) -> i32) {
    let cap = items.len();
    let n = *len;
    let v = score(&s);
    let pos = items[..n].iter().position(|o| score(o) < v).unwrap_or(n);
    if pos >= cap {
        return;
    }
    let last = n.min(cap - 1);
    items.copy_within(pos..last, pos + 1);
    items[pos] = s;
    if n < cap {
        *len += 1;
    }
}

/// Search ranges of a chain.
#[derive(Debug, Clone, Copy)]
pub struct ChainSpec {
    /// Upper segment.
    pub upper: SegSpec,
    /// Lower segment.
    pub lower: SegSpec,
    /// Anchor offsets sideways from the root point, per mille of the
    /// stature.
    pub offsets: [i32; 7],
    /// Anchor shift along the torso axis, per mille of the stature.
    pub along_pm: i32,
    /// Upper directions allowed: at most this many steps from the torso's
    /// direction (16 = any).
    pub upper_spread: usize,
    /// Lower directions allowed: at most this many steps from the upper
    /// segment's (16 = any).
    pub bend_spread: usize,
}

/// Scratch of one chain search, sized once.
#[derive(Debug, Clone)]
pub struct ChainScratch {
    uppers: Vec<SegState>,
    chains: Vec<Chain>,
}

impl ChainScratch {
    /// Room for `keep` upper states and chains.
    pub fn new(keep: usize) -> Self {
        Self {
            uppers: vec![SegState::default(); keep.max(1)],
            chains: vec![Chain::default(); keep.max(1)],
        }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        self.uppers.capacity() * std::mem::size_of::<SegState>()
            + self.chains.capacity() * std::mem::size_of::<Chain>()
    }
}

/// Finds up to `out.len()` distinct chains hanging from `root` (Q4) on a
/// torso of direction `torso_k`; returns how many were written, best
/// first. Two chains are distinct when their middle and end joints differ
/// by at least `nms` (Q4) in sum.
#[allow(clippy::too_many_arguments)]
pub fn search_chain(
    ev: &Evidence,
    spec: &ChainSpec,
    root: Pt,
    torso_k: usize,
    stature: i32,
    nms: i32,
    scratch: &mut ChainScratch,
    out: &mut [Chain],
) -> usize {
    let mut nu = 0;
    let base = advance(root, torso_k, stature * spec.along_pm / 1000);
    for &off in &spec.offsets {
        let a = sideways(base, torso_k, stature * off / 1000);
        for k in 0..DIRS {
            if dir_gap(k, torso_k) > spec.upper_spread {
                continue;
            }
            for si in 0..spec.upper.scales.len() {
                let s = score_seg(ev, &spec.upper, a, k, si, stature);
                keep_top(&mut scratch.uppers, &mut nu, s, |s| s.score);
            }
        }
    }
    let mut nc = 0;
    for ui in 0..nu {
        let u = scratch.uppers[ui];
        let mut best = SegState {
            score: i32::MIN,
            ..SegState::default()
        };
        for k in 0..DIRS {
            if dir_gap(k, u.k) > spec.bend_spread {
                continue;
            }
            for si in 0..spec.lower.scales.len() {
                let s = score_seg(ev, &spec.lower, u.b, k, si, stature);
                if s.score > best.score {
                    best = s;
                }
            }
        }
        let c = Chain {
            upper: u,
            lower: best,
            score: u.score + best.score,
        };
        keep_top(&mut scratch.chains, &mut nc, c, |c| c.score);
    }
    // First a second limb well apart from the first (twice the
    // suppression distance) when one scores within `DISTINCT_MARGIN` of
    // the best; then the rest by the plain suppression distance.
    let mut n = 0;
    for pass in 0..2 {
        let radius = if pass == 0 { 2 * nms } else { nms };
        for ci in 0..nc {
            if n >= out.len() || (pass == 0 && n >= 2) {
                break;
            }
            let c = scratch.chains[ci];
            if pass == 0 && n > 0 && c.score < out[0].score - DISTINCT_MARGIN {
                break;
            }
            let close = out[..n].iter().any(|o| {
                *o == c || dist_q4(o.upper.b, c.upper.b) + dist_q4(o.lower.b, c.lower.b) < radius
            });
            if !close {
                out[n] = c;
                n += 1;
            }
        }
    }
    n
}

/// A well separated second limb is preferred when it scores at most this
/// (Q8) below the best chain.
const DISTINCT_MARGIN: i32 = 48;

/// The torso and head model.
#[derive(Debug, Clone, Copy)]
pub struct RootSpec {
    /// Torso (neck → pelvis).
    pub torso: SegSpec,
    /// Head (neck → head top).
    pub head: SegSpec,
    /// Torso directions: at most this many steps from straight down.
    pub torso_spread: usize,
    /// Head directions: at most this many steps from straight up the torso.
    pub head_spread: usize,
    /// Coarse grid step, per mille of the stature.
    pub step_pm: i32,
    /// Neck rows searched: the top this share (per mille) of the box.
    pub neck_rows_pm: i32,
}

/// A torso with its best head.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Root {
    /// Neck → pelvis.
    pub torso: SegState,
    /// Neck → head top.
    pub head: SegState,
    /// Torso plus head, Q8.
    pub score: i32,
}

/// Best torso at `a` over the torso scales for direction `k`.
fn best_torso(ev: &Evidence, spec: &RootSpec, a: Pt, k: usize, stature: i32) -> SegState {
    let mut best = score_seg(ev, &spec.torso, a, k, 0, stature);
    for si in 1..spec.torso.scales.len() {
        let s = score_seg(ev, &spec.torso, a, k, si, stature);
        if s.score > best.score {
            best = s;
        }
    }
    best
}

/// The best heads on a torso, into `heads` (best first); returns the count.
pub fn search_heads(
    ev: &Evidence,
    spec: &RootSpec,
    torso: &SegState,
    stature: i32,
    heads: &mut [SegState],
) -> usize {
    let mut n = 0;
    let up = turn(torso.k, 16);
    for k in 0..DIRS {
        if dir_gap(k, up) > spec.head_spread {
            continue;
        }
        for si in 0..spec.head.scales.len() {
            let s = score_seg(ev, &spec.head, torso.a, k, si, stature);
            keep_top(heads, &mut n, s, |s| s.score);
        }
    }
    n
}

/// Q8 penalty of a neck at `a` given the previous frame's neck `prior`:
/// `max_pen` at a tenth of the stature away and beyond, linear below.
fn prior_pen(a: Pt, prior: Option<Pt>, stature: i32, max_pen: i32) -> i32 {
    prior.map_or(0, |p| {
        let d = dist_q4(a, p);
        (d * max_pen / (stature / 10).max(1)).min(max_pen)
    })
}

/// Finds the best roots (torso + head) in the box `x0..x1 × y0..y1`
/// (pixels); returns how many were written to `out`, best first, distinct
/// by at least `nms` (Q4) between necks. With `prior` (the previous
/// frame's neck), necks away from it pay up to `prior_max` (Q8).
#[allow(clippy::too_many_arguments)]
pub fn search_root(
    ev: &Evidence,
    spec: &RootSpec,
    (x0, y0, x1, y1): (i32, i32, i32, i32),
    stature: i32,
    nms: i32,
    (prior, prior_max): (Option<Pt>, i32),
    coarse: &mut [SegState],
    out: &mut [Root],
) -> usize {
    let step = (stature * spec.step_pm / 1000).max(16);
    let rows = ((y1 - y0) * 16 * spec.neck_rows_pm / 1000).max(16);
    let mut nc = 0;
    let mut y = y0 * 16;
    while y <= y0 * 16 + rows {
        let mut x = x0 * 16;
        while x < x1 * 16 {
            // The best direction here, scored with its best head.
            let mut best = SegState {
                score: i32::MIN,
                ..SegState::default()
            };
            // Every second direction, full length only, on the coarse grid.
            for k in (0..DIRS).step_by(2) {
                if dir_gap(k, 0) > spec.torso_spread {
                    continue;
                }
                let s = score_seg(ev, &spec.torso, Pt::new(x, y), k, 0, stature);
                if s.score > best.score {
                    best = s;
                }
            }
            if best.score > i32::MIN {
                let mut head = [SegState::default(); 1];
                let nh = search_heads(ev, spec, &best, stature, &mut head);
                if nh > 0 {
                    best.score += head[0].score;
                }
                best.score -= prior_pen(best.a, prior, stature, prior_max);
                keep_top(coarse, &mut nc, best, |s| s.score);
            }
            x += step;
        }
        y += step;
    }
    // Refine each coarse state on a grid of a third of the step (±3), ±2
    // direction, and add its head.
    let fine = (step / 3).max(4);
    let mut heads = [SegState::default(); 1];
    let mut n = 0;
    for cs in &coarse[..nc] {
        // The coarse score includes the head; refine on the torso alone.
        let c = best_torso(ev, spec, cs.a, cs.k, stature);
        let mut best = c;
        for dy in -3..=3 {
            for dx in -3..=3 {
                for dk in -2..=2 {
                    let k = turn(c.k, dk);
                    if dir_gap(k, 0) > spec.torso_spread {
                        continue;
                    }
                    let a = Pt::new(c.a.x + dx * fine, c.a.y + dy * fine);
                    let s = best_torso(ev, spec, a, k, stature);
                    if s.score > best.score {
                        best = s;
                    }
                }
            }
        }
        let nh = search_heads(ev, spec, &best, stature, &mut heads);
        let head = if nh > 0 {
            heads[0]
        } else {
            SegState::default()
        };
        let r = Root {
            torso: best,
            head,
            score: best.score + head.score - prior_pen(best.a, prior, stature, prior_max),
        };
        let dup = out[..n].iter().any(|o| dist_q4(o.torso.a, r.torso.a) < nms);
        if dup {
            // Keep the better of the two.
            if let Some(o) = out[..n]
                .iter_mut()
                .find(|o| dist_q4(o.torso.a, r.torso.a) < nms)
            {
                if r.score > o.score {
                    *o = r;
                }
            }
            continue;
        }
        keep_top(out, &mut n, r, |r| r.score);
    }
    out[..n].sort_unstable_by_key(|r| std::cmp::Reverse(r.score));
    n
}
