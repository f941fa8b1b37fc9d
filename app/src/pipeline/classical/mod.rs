//! The classical, model-free body-part detector: ten parts per frame from
//! the foreground silhouette and the part colours the clip teaches, with no
//! trained model (issue 4; the
//! input of §2.2.1, standing in for the paper's trained detector, reference \[8\]).
//!
//! # What it does
//!
//! [`ClassicalDetector`] implements [`PartDetector`]: for each frame it
//! reads the [`ForegroundFrame`] (mask and box) and the frame's colours,
//! and returns, per
//! [`PartType`], up to [`MAX_CANDIDATES`] scored segments (proximal,
//! distal) in Q4 working pixels, never labelled left or right
//! ([`SideHint::Unknown`]). Limb pairs get several candidates: two when
//! both limbs are visible, more alternatives where the evidence allows.
//!
//! # Method (the paper is silent here: its reference \[8\] is a trained detector)
//!
//! A tree model (pictorial-structures style) over two kinds of evidence:
//! the **inside depth** of the silhouette ([`Evidence`]: chamfer 3-4
//! distance to the nearest background pixel, computed in the box only). A
//! segment of half-width `r` is scored by sampling its axis: a sample
//! scores `min(depth, r) / r`, `−1` off the mask, and for limbs and the
//! head the score tapers from `2.5 r` to a quarter at `5 r` deep, so a thin
//! part is not placed deep inside the torso; the second kind, the part's
//! **colour** (see Appearance below), adds to each sample on the mask. Two
//! shape tests add bonuses:
//! the mask should end a hand / foot / skull length beyond a wrist, ankle
//! or head top, and should be absent beside the middle of the head (±9 %
//! of the stature: a head is narrower than the shoulders) and of each arm
//! segment (±4.5 %, an arm held away from the body). Lengths and
//! half-widths are fixed shares of the **stature** (the standing box
//! height: the first box not touching the top or bottom edge, then
//! following boxes within ±10 % by 1/16 per frame, so raised arms and
//! squats do not change it), calibrated on the 8-head canon of the
//! synthetic figure (seed 0 truth: head 0.176, torso 0.314, upper / lower
//! arm 0.188 / 0.156, upper / lower leg 0.244 / 0.232 of the box height).
//! A temporal prior (causal: the previous frame only) charges necks up to
//! 32/256 for lying a tenth of the stature or more from the last neck.
//!
//! Inference ([`search`]) is exhaustive over small discrete state spaces,
//! root first (32 directions, 11.25° apart; three lengths per segment for
//! foreshortening, with a prior penalty):
//!
//! 1. **Root** = torso + head: neck on a grid of 3 % of the stature over
//!    the top 60 % of the box, torso directions within ±67° of vertical,
//!    each grid point scored with its best head; the 8 best are refined on
//!    a grid of a third of the step (±3 steps, ±1 direction, all lengths).
//! 2. **Chains** hang from the best root: arms from 7 anchors sideways of
//!    the neck (±15 % of the stature), legs from 7 anchors sideways of the
//!    pelvis (±10 %); the 48 best upper segments each get their best lower
//!    segment (with a bonus when the mask ends a hand / foot length beyond
//!    the wrist / ankle); chains whose elbow + wrist (knee + ankle) differ
//!    by less than 12 % of the stature are merged (non-maximum
//!    suppression; the second is first sought twice as far from the best,
//!    among chains within 48/256 of its score, so the other limb of the
//!    pair is preferred to a variant of the first) and the best 4 are the
//!    candidates. Upper candidate `i`
//!    and lower candidate `i` come from the same chain.
//!
//! **Appearance** ([`colour`]): the clip teaches each part type its
//! colours. After a frame is parsed, the best torso and head and the two
//! best chains of each limb pair that score at least
//! [`ClassicalParams::learn_min_q15`] add the colours along their axes to
//! their part's histogram; from the next frame on, every sample on the mask
//! adds [`ClassicalParams::colour_weight`]/256 of its colour's score for the
//! part sampled (positive for the part's own colour, negative for another
//! part's). A forearm's skin in front of a shirt, or trousers against the
//! shirt at the belt, now show where the silhouette alone showed nothing.
//! The issue asks to "parse, learn, parse again"; the detector runs frame by
//! frame as the clip is recorded, so it parses each frame once with what the
//! earlier frames taught (the first frames of a clip are parsed on the
//! silhouette alone). Grey frames and frames of another size are parsed on
//! the silhouette alone. [`PartDetector::reset`] forgets the clip: the
//! stature, the last neck and the colours.
//!
//! Choices and limits: this is a max-sum search over a tree with the
//! children's state spaces tied to their parent's joint (no springs), so no
//! generalised distance transform is needed; there is no edge model. Colour
//! cannot tell a sleeve from the shirt it belongs to, so an upper arm in
//! front of the body is still a guess, and a wrong parse that scores high
//! teaches wrong colours (in side views the arms in front of the torso get
//! worse, see the numbers). The foreground keeps only the larger moving
//! body, so a second person is never parsed; the search stays inside the
//! foreground's box.
//!
//! Bad input: no box, a box shorter than `min_height`, a foreground of
//! another size, or a torso scoring under `min_score` give no candidates;
//! candidates under `min_score` are dropped, so a person partly out of
//! frame gives fewer. Scores are Q15 shares of a perfect segment / chain.
//!
//! # Bytes
//!
//! [`ClassicalDetector::heap_bytes`]: the depth map and the colour bin map
//! (2 B / px each), the colour model (4 B per part and bin) and its score
//! table (2 B per part and bin), and the chain scratch, **459 904 B at
//! 320×240**; nothing is allocated in `detect`
//! (`simulator/tests/classical_detector.rs`, `detect_does_not_allocate`).
//!
//! # Measured
//!
//! `cargo test --release -p kinogram-sim --test classical_detector --
//! --nocapture` (calibrated on seed 1 — `KINOGRAM_PARTS_SEED=1` gives mean
//! 0.63, worst 0.34; the silhouette alone 0.54, 0.36 — and scored on seed
//! 2, the default; 2 reps). The colour weight was chosen on seed 1 from 0,
//! 32, 48, 64, 80 and 128 (mean 0.54, 0.61, 0.63, 0.62, 0.60, 0.56); the
//! colour on the torso and head matters most (without it 0.55).
//!
//! - Synthetic seed 2, PCK@0.2 with the per-frame best side mapping, front
//!   / side, with colour (silhouette alone): arm-raise 0.69 / 0.39 (0.66 /
//!   0.46), bicep-curl 0.83 / 0.49 (0.66 / 0.60), squat 0.66 / 0.56 (0.60 /
//!   0.57), jumping-jack 0.71 / 0.31 (0.67 / 0.43), knee-raise 0.69 / 0.51
//!   (0.73 / 0.18), side-bend 0.72 / 0.46 (0.55 / 0.54); mean 0.59 (0.55),
//!   worst 0.31 (0.18) — **far short of the 0.9 gate**. Front views gain
//!   most (the forearms' skin against the shirt); side views lose on the
//!   arms, which hang in front of the torso in the shirt's colour, where a
//!   wrongly placed arm that scored well taught the arm the torso's colour.
//!   Before the colour model, frame by frame (`render_candidates`): neck
//!   and pelvis mostly right; the second arm and leg of the front view
//!   weak (one side at 0.2–0.4 where the other is at 0.8–0.9: the other
//!   limb scores too far below variants of the first to be kept as the
//!   second candidate; keeping the best chains of each side of the torso
//!   axis apart, tried, moved the mean by 0.005); a thigh laid along the
//!   belt; wrists and side-view head tops wrong; in the worst clips a
//!   poster of the synthetic room merged into the foreground behind the
//!   chest (a foreground weakness its module doc names), which widens the
//!   silhouette and pulls the torso, head and arms (in the jumping-jack
//!   side view the poster is the shirt's green, so the part colours cannot
//!   set it apart either). Two people
//!   (arm-raise front): 0.68 (0.64) — the foreground keeps the moving
//!   person and the detector searches its box only.
//! - Real clips, one side mapping per clip, with colour (silhouette alone):
//!   bicep_curl 0.30 (0.12), jumping_jacks_a 0.09 (0.06), taiji_hybrik 0.22
//!   (0.18), davis_dance-twirl 0.03 (0.02), jhmdb_catch_goalkeeping 0.06
//!   (0.06) — **far short of the 0.45 gate**. Frame by frame the foreground
//!   fails first: on jumping_jacks_a the mask holds the red leggings and
//!   part of the top but loses the skin against the beige wall, so the legs
//!   are parsed as a torso; on bicep_curl the mask is a patch of wall and
//!   shadow behind the man, not the man (whose legs are also out of frame);
//!   a parse of the mask cannot recover from either, with or without
//!   colour.
//!
//! Time (`taskset -c 1 cargo bench -p kinogram --bench detector`, then
//! `bench/flow_vs_opencv.sh 100 3`, twice): the detector alone 2.36 / 2.62
//! ms per 320×240 frame, without the colour model
//! (`detector_silhouette_only_320x240`) 2.07 / 2.61 ms, foreground +
//! detector 6.38 ms in the second run, against OpenCV DIS-FAST's 1.60 /
//! 2.33 ms on the flow pair: the colour model costs 0–14 %, and the
//! foreground and detector together take 2.7× DIS-FAST, **over the 3 ms
//! aim**. Measured before the
//! colour model, on a heavily loaded machine:
//! `taskset -c 1 cargo bench -p kinogram --bench detector --bench
//! background` on the shared 2-core machine under heavy load (loadavg 14),
//! in one run: foreground alone 7.0 ms, detector alone **7.6 ms**,
//! foreground + detector 19.5 ms per 320×240 frame. The foreground's own
//! doc measures it at 2.8 ms on a quieter machine, so the detector costs
//! about as much as the foreground (ratio 1.08 here): about 3 ms, and
//! foreground + detector about 6 ms — **twice the 3 ms aim**. OpenCV
//! DIS-FAST, the yardstick, measured 1.71 ms on the flow pair minutes
//! earlier (`bench/flow_vs_opencv.sh 100 3`, Kinogram flow 1.57 ms). The
//! time goes to the sample lookups of the exhaustive search (about 140 000
//! per frame: the root grid and its refinement about half, the two chain
//! searches the rest); the ways down are a root search seeded by the
//! previous frame's root on a small window, and lower segments searched
//! only near the best of a coarse direction pass (tried: it cost 0.03 of
//! PCK on seed 1, so it is not in).

pub mod colour;
mod evidence;
mod geometry;
pub mod search;

pub use evidence::{Evidence, SampleSpec};
pub use geometry::{advance, dist_q4, sideways, turn, DIRS, DIR_Q12};
pub use search::{Chain, ChainSpec, Root, RootSpec, SegSpec, SegState};

pub use search::{score_seg, search_chain, search_heads, search_root, ChainScratch};

use self::colour::ColourModel;
use super::background::ForegroundFrame;
use super::image::Plane;
use super::parts::{
    Candidate, CandidateList, DetectorInput, FrameParts, PartDetector, PartType, Pt, SideHint,
    COORD_ONE, MAX_CANDIDATES, SCORE_ONE,
};

/// Tuning of [`ClassicalDetector`]. Lengths are per mille of the stature
/// (the standing person's box height); scores are Q8 per sample.
#[derive(Debug, Clone)]
pub struct ClassicalParams {
    /// Torso and head model.
    pub root: RootSpec,
    /// Arm chains (shoulder → elbow → wrist).
    pub arms: ChainSpec,
    /// Leg chains (hip → knee → ankle).
    pub legs: ChainSpec,
    /// Upper segments kept per chain search before the lower ones are
    /// searched (default 48).
    pub keep_uppers: usize,
    /// Chains closer than this (sum of the middle and end joint distances,
    /// per mille of the stature) are one (default 120).
    pub chain_nms_pm: i32,
    /// A candidate is reported only when its Q8 score is at least this
    /// (default 64: a quarter of a fully inside segment).
    pub min_score: i32,
    /// Boxes shorter than this (pixels) hold no person (default 24).
    pub min_height: u16,
    /// The stature follows box heights within this share (per mille) of
    /// it, by 1/16 per frame (default 100).
    pub stature_follow_pm: i32,
    /// Temporal prior: a neck a tenth of the stature or more from the
    /// previous frame's pays this Q8 penalty, nearer ones proportionally
    /// less (default 32; 0 = off).
    pub prior_pen: i32,
    /// Q8 weight of the learned colour score ([`colour`]) per sample; 0
    /// parses the silhouette alone (default 48: a sample of the part's own
    /// colour gains up to about a fifth of a fully inside sample).
    pub colour_weight: i32,
    /// Parts whose Q15 score is at least this teach the colour model
    /// (default 24576: three quarters of a perfect part).
    pub learn_min_q15: u16,
}

fn spec(cap_pm: u16, out: i32, n: usize, taper: bool, part: PartType) -> SampleSpec {
    SampleSpec {
        cap: cap_pm,
        out,
        n,
        taper,
        class: u8::try_from(part.index()).unwrap_or(u8::MAX),
    }
}

impl Default for ClassicalParams {
    fn default() -> Self {
        let limb_scales = [(1000, 0), (620, 24), (280, 56)];
        Self {
            root: RootSpec {
                torso: SegSpec {
                    len_pm: 314,
                    sample: spec(85, 256, 8, false, PartType::Torso),
                    scales: [(1000, 0), (850, 16), (700, 40)],
                    end_pm: 0,
                    end_bonus: 0,
                    side_pm: 0,
                    side_bonus: 0,
                },
                head: SegSpec {
                    len_pm: 176,
                    sample: spec(30, 256, 6, true, PartType::Head),
                    scales: [(1000, 0), (800, 24), (600, 64)],
                    end_pm: 30,
                    end_bonus: 48,
                    side_pm: 90,
                    side_bonus: 32,
                },
                torso_spread: 6,
                head_spread: 4,
                step_pm: 30,
                neck_rows_pm: 600,
            },
            arms: ChainSpec {
                upper: SegSpec {
                    len_pm: 188,
                    sample: spec(20, 256, 6, true, PartType::UpperArm),
                    scales: limb_scales,
                    end_pm: 0,
                    end_bonus: 0,
                    side_pm: 45,
                    side_bonus: 16,
                },
                lower: SegSpec {
                    len_pm: 156,
                    sample: spec(15, 256, 6, true, PartType::LowerArm),
                    scales: limb_scales,
                    end_pm: 80,
                    end_bonus: 48,
                    side_pm: 40,
                    side_bonus: 16,
                },
                offsets: [-150, -100, -50, 0, 50, 100, 150],
                along_pm: 0,
                upper_spread: 16,
                bend_spread: 13,
            },
            legs: ChainSpec {
                upper: SegSpec {
                    len_pm: 244,
                    sample: spec(30, 256, 7, true, PartType::UpperLeg),
                    scales: limb_scales,
                    end_pm: 0,
                    end_bonus: 0,
                    side_pm: 0,
                    side_bonus: 0,
                },
                lower: SegSpec {
                    len_pm: 232,
                    sample: spec(22, 256, 7, true, PartType::LowerLeg),
                    scales: limb_scales,
                    end_pm: 60,
                    end_bonus: 48,
                    side_pm: 0,
                    side_bonus: 0,
                },
                offsets: [-100, -67, -33, 0, 33, 67, 100],
                along_pm: 0,
                upper_spread: 11,
                bend_spread: 12,
            },
            keep_uppers: 48,
            chain_nms_pm: 120,
            min_score: 64,
            min_height: 24,
            stature_follow_pm: 100,
            prior_pen: 32,
            colour_weight: 48,
            learn_min_q15: 24576,
        }
    }
}

/// Roots kept by the torso search.
const ROOTS: usize = 4;
/// Coarse torso states refined.
const COARSE: usize = 8;

/// The classical detector; see the module doc.
#[derive(Debug, Clone)]
pub struct ClassicalDetector {
    p: ClassicalParams,
    w: usize,
    h: usize,
    ev: Evidence,
    scratch: ChainScratch,
    coarse: Vec<SegState>,
    /// Stature (standing box height) in Q4; 0 until the first person.
    stature: i32,
    /// The previous frame's neck, when a person was parsed.
    prev_neck: Option<Pt>,
    /// Last frame's best chains and roots, for inspection.
    last: LastParse,
    /// Part colours learned from this clip's confident parts.
    colour: ColourModel,
}

/// What the detector found in the last frame, best first (for tests and
/// drawing).
#[derive(Debug, Clone, Copy, Default)]
pub struct LastParse {
    /// Roots (torso + head).
    pub roots: [Root; ROOTS],
    /// Valid roots.
    pub n_roots: usize,
    /// Arm chains.
    pub arms: [Chain; MAX_CANDIDATES],
    /// Valid arm chains.
    pub n_arms: usize,
    /// Leg chains.
    pub legs: [Chain; MAX_CANDIDATES],
    /// Valid leg chains.
    pub n_legs: usize,
    /// Stature used, Q4.
    pub stature: i32,
}

/// Q8 chain or segment score → Q15 candidate score, with `full` the Q8
/// score of a perfect one.
fn to_q15(score: i32, full: i32) -> u16 {
    let s = i64::from(score.max(0)) * i64::from(SCORE_ONE) / i64::from(full.max(1));
    u16::try_from(s.min(i64::from(SCORE_ONE))).unwrap_or(SCORE_ONE)
}

fn cand(a: Pt, b: Pt, score: u16) -> Candidate {
    Candidate {
        proximal: a,
        distal: b,
        score,
        side: SideHint::Unknown,
    }
}

impl ClassicalDetector {
    /// A detector for `width × height` working frames; every buffer is
    /// allocated here.
    pub fn new(width: usize, height: usize, params: ClassicalParams) -> Self {
        let keep = params.keep_uppers.max(MAX_CANDIDATES);
        Self {
            p: params,
            w: width,
            h: height,
            ev: Evidence::new(width, height),
            scratch: ChainScratch::new(keep),
            coarse: vec![SegState::default(); COARSE],
            stature: 0,
            prev_neck: None,
            last: LastParse::default(),
            colour: ColourModel::new(),
        }
    }

    /// The inside-depth evidence of the last frame.
    pub fn evidence(&self) -> &Evidence {
        &self.ev
    }

    /// The parameters.
    pub fn params(&self) -> &ClassicalParams {
        &self.p
    }

    /// The last frame's parse.
    pub fn last_parse(&self) -> &LastParse {
        &self.last
    }

    /// The stature estimate in Q4 pixels (0: no person seen yet).
    pub fn stature(&self) -> i32 {
        self.stature
    }

    /// Updates the stature from this frame's box; returns the one to use.
    fn update_stature(&mut self, fg: &ForegroundFrame) -> i32 {
        let Some(b) = fg.bbox else { return 0 };
        let bh = i32::from(b.y1.saturating_sub(b.y0)) * COORD_ONE;
        let h = i32::try_from(self.h).unwrap_or(i32::MAX);
        let touches = b.y0 == 0 || i32::from(b.y1) >= h;
        if self.stature == 0 {
            if touches {
                return bh;
            }
            self.stature = bh;
        } else if !touches {
            let d = bh - self.stature;
            if d.abs() * 1000 <= self.stature * self.p.stature_follow_pm {
                self.stature += d / 16;
            }
        }
        self.stature
    }

    /// Teaches the colour model the parts of this frame's parse that score
    /// at least [`ClassicalParams::learn_min_q15`], and, when it learned
    /// any, writes the scores the next frame is parsed with.
    fn learn(&mut self, rgb: Option<&Plane>, out: &FrameParts) {
        let Some(rgb) = rgb else { return };
        let mut learned = false;
        for t in PartType::ALL {
            let n = if t.is_paired() { 2 } else { 1 };
            for c in out.of(t).iter().take(n) {
                if c.score >= self.p.learn_min_q15 {
                    self.colour.learn(t.index(), rgb, c.proximal, c.distal, 8);
                    learned = true;
                }
            }
        }
        if learned {
            self.colour.scores(self.ev.table_mut());
        }
    }

    fn run(&mut self, fg: &ForegroundFrame, rgb: Option<&Plane>, out: &mut FrameParts) {
        self.last = LastParse::default();
        // Set again below when this frame holds a person.
        let prior = self.prev_neck.take();
        let Some(b) = fg.bbox else { return };
        if fg.width != self.w || fg.height != self.h || fg.mask.len() < self.w * self.h {
            return;
        }
        if b.y1.saturating_sub(b.y0) < self.p.min_height || b.x1 <= b.x0 {
            return;
        }
        let stature = self.update_stature(fg);
        if stature < i32::from(self.p.min_height) * COORD_ONE {
            return;
        }
        self.last.stature = stature;
        self.ev.build(&fg.mask, b);
        self.ev.build_colour(rgb, self.p.colour_weight);
        let bx = (
            i32::from(b.x0),
            i32::from(b.y0),
            i32::from(b.x1),
            i32::from(b.y1),
        );
        let mut roots = [Root::default(); ROOTS];
        let nr = search_root(
            &self.ev,
            &self.p.root,
            bx,
            stature,
            stature * 60 / 1000,
            (prior, self.p.prior_pen),
            &mut self.coarse,
            &mut roots,
        );
        if nr == 0 || roots[0].torso.score < self.p.min_score {
            return;
        }
        self.prev_neck = Some(roots[0].torso.a);
        self.last.roots = roots;
        self.last.n_roots = nr;
        let root = roots[0];
        let min = self.p.min_score;

        let tl = out.list_mut(PartType::Torso);
        for r in &roots[..nr] {
            if r.torso.score >= min {
                tl.insert(cand(r.torso.a, r.torso.b, to_q15(r.score, 512 + 48 + 64)));
            }
        }
        let mut heads = [SegState::default(); MAX_CANDIDATES];
        let nh = search_heads(&self.ev, &self.p.root, &root.torso, stature, &mut heads);
        let hl = out.list_mut(PartType::Head);
        let mut kept: [Pt; MAX_CANDIDATES] = [Pt::default(); MAX_CANDIDATES];
        let mut nk = 0;
        for h in &heads[..nh] {
            // Distinct head tops only.
            if h.score >= min && kept[..nk].iter().all(|&k| dist_q4(k, h.b) > stature / 40) {
                hl.insert(cand(h.a, h.b, to_q15(h.score, 256 + 48 + 64)));
                kept[nk] = h.b;
                nk += 1;
            }
        }

        let nms = stature * self.p.chain_nms_pm / 1000;
        let mut arms = [Chain::default(); MAX_CANDIDATES];
        let na = search_chain(
            &self.ev,
            &self.p.arms,
            root.torso.a,
            root.torso.k,
            stature,
            nms,
            &mut self.scratch,
            &mut arms,
        );
        let mut legs = [Chain::default(); MAX_CANDIDATES];
        let nl = search_chain(
            &self.ev,
            &self.p.legs,
            root.torso.b,
            root.torso.k,
            stature,
            nms,
            &mut self.scratch,
            &mut legs,
        );
        self.last.arms = arms;
        self.last.n_arms = na;
        self.last.legs = legs;
        self.last.n_legs = nl;
        let fill = |chains: &[Chain], up: &mut CandidateList, full: i32| {
            for c in chains {
                if c.upper.score >= min {
                    up.insert(cand(c.upper.a, c.upper.b, to_q15(c.score, full)));
                }
            }
        };
        fill(&arms[..na], out.list_mut(PartType::UpperArm), 512 + 48 + 64);
        fill(&legs[..nl], out.list_mut(PartType::UpperLeg), 512 + 48);
        let fill_low = |chains: &[Chain], low: &mut CandidateList, full: i32| {
            for c in chains {
                if c.upper.score >= min && c.lower.score >= min {
                    low.insert(cand(c.lower.a, c.lower.b, to_q15(c.score, full)));
                }
            }
        };
        fill_low(&arms[..na], out.list_mut(PartType::LowerArm), 512 + 48 + 64);
        fill_low(&legs[..nl], out.list_mut(PartType::LowerLeg), 512 + 48);
        if self.p.colour_weight != 0 {
            self.learn(rgb, out);
        }
    }
}

impl PartDetector for ClassicalDetector {
    fn detect(&mut self, input: &DetectorInput<'_>, out: &mut FrameParts) {
        out.clear();
        self.run(input.foreground, input.frame.rgb.as_ref(), out);
    }

    /// A new clip: its patient's stature, neck and colours are learned
    /// afresh.
    fn reset(&mut self) {
        self.colour.clear();
        self.ev.table_mut().fill(0);
        self.stature = 0;
        self.prev_neck = None;
        self.last = LastParse::default();
    }

    fn heap_bytes(&self) -> usize {
        self.ev.heap_bytes()
            + self.colour.heap_bytes()
            + self.scratch.heap_bytes()
            + self.coarse.capacity() * std::mem::size_of::<SegState>()
    }

    fn name(&self) -> &'static str {
        "classical"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::background::BBox;
    use crate::pipeline::image::{Plane, WorkingFrame};

    const W: usize = 160;
    const H: usize = 120;

    fn frame() -> WorkingFrame {
        WorkingFrame {
            luma: Plane::new(W, H, 1),
            rgb: None,
        }
    }

    /// Distance² from `(x, y)` to segment `a → b` (pixels).
    fn d2(x: i32, y: i32, a: (i32, i32), b: (i32, i32)) -> i32 {
        let (vx, vy) = (b.0 - a.0, b.1 - a.1);
        let l2 = (vx * vx + vy * vy).max(1);
        let t = ((x - a.0) * vx + (y - a.1) * vy).clamp(0, l2);
        let px = a.0 + vx * t / l2 - x;
        let py = a.1 + vy * t / l2 - y;
        px * px + py * py
    }

    /// A stick figure 100 px tall (head top y = 10, soles y = 110) with the
    /// arms held out sideways, shifted by `dx`.
    fn figure(dx: i32) -> ForegroundFrame {
        let mut f = ForegroundFrame::new(W, H);
        let c = 80 + dx;
        let segs = [
            ((c, 18), (c, 26), 49),          // head
            ((c, 30), (c, 58), 100),         // torso
            ((c - 12, 30), (c - 30, 30), 9), // arms
            ((c - 30, 30), (c - 45, 30), 6),
            ((c + 12, 30), (c + 30, 30), 9),
            ((c + 30, 30), (c + 45, 30), 6),
            ((c - 6, 62), (c - 7, 85), 20), // legs
            ((c - 7, 85), (c - 7, 108), 12),
            ((c + 6, 62), (c + 7, 85), 20),
            ((c + 7, 85), (c + 7, 108), 12),
        ];
        let (mut x0, mut y0, mut x1, mut y1) = (W, H, 0, 0);
        for y in 0..H {
            for x in 0..W {
                let (xi, yi) = (i32::try_from(x).unwrap(), i32::try_from(y).unwrap());
                let torso_box = (c - 11..=c + 11).contains(&xi) && (28..=62).contains(&yi);
                if torso_box || segs.iter().any(|&(a, b, r)| d2(xi, yi, a, b) <= r) {
                    f.mask[y * W + x] = 1;
                    f.area += 1;
                    x0 = x0.min(x);
                    y0 = y0.min(y);
                    x1 = x1.max(x + 1);
                    y1 = y1.max(y + 1);
                }
            }
        }
        if f.area > 0 {
            f.bbox = Some(BBox {
                x0: u16::try_from(x0).unwrap(),
                y0: u16::try_from(y0).unwrap(),
                x1: u16::try_from(x1).unwrap(),
                y1: u16::try_from(y1).unwrap(),
            });
        }
        f
    }

    fn detect(det: &mut ClassicalDetector, fg: &ForegroundFrame) -> FrameParts {
        let wf = frame();
        let mut out = FrameParts::default();
        det.detect(
            &DetectorInput {
                frame: &wf,
                foreground: fg,
                index: 0,
            },
            &mut out,
        );
        out
    }

    fn near(p: Pt, x: i32, y: i32, tol: i32) -> bool {
        dist_q4(p, Pt::px(x, y)) <= tol * COORD_ONE
    }

    #[test]
    fn finds_a_stick_figure() {
        let mut det = ClassicalDetector::new(W, H, ClassicalParams::default());
        let out = detect(&mut det, &figure(0));
        let torso = out.of(PartType::Torso)[0];
        assert!(near(torso.proximal, 80, 30, 5), "{torso:?}");
        let head = out.of(PartType::Head)[0];
        assert!(near(head.distal, 80, 12, 6), "{head:?}");
        for t in PartType::ALL {
            if t.is_paired() {
                assert!(out.of(t).len() >= 2, "{t:?}");
                assert!(out.of(t).iter().all(|c| c.side == SideHint::Unknown));
            }
        }
        // Both wrists among the best two lower arms, on both sides.
        let wr: Vec<i32> = out.of(PartType::LowerArm)[..2]
            .iter()
            .map(|c| c.distal.x / COORD_ONE)
            .collect();
        assert!(
            wr.iter().any(|&x| x < 45) && wr.iter().any(|&x| x > 115),
            "{wr:?}"
        );
    }

    #[test]
    fn empty_and_bad_masks_give_nothing() {
        let mut det = ClassicalDetector::new(W, H, ClassicalParams::default());
        assert!(detect(&mut det, &ForegroundFrame::new(W, H)).is_empty());
        // A box without mask pixels (inconsistent input).
        let mut f = ForegroundFrame::new(W, H);
        f.bbox = Some(BBox {
            x0: 10,
            y0: 10,
            x1: 100,
            y1: 100,
        });
        assert!(detect(&mut det, &f).is_empty());
        // Wrong size.
        let small = ForegroundFrame::new(8, 8);
        assert!(detect(&mut det, &small).is_empty());
        // A tiny blob is no person.
        let mut t = ForegroundFrame::new(W, H);
        t.mask[50 * W + 50] = 1;
        t.area = 1;
        t.bbox = Some(BBox {
            x0: 50,
            y0: 50,
            x1: 51,
            y1: 51,
        });
        assert!(detect(&mut det, &t).is_empty());
    }

    #[test]
    fn partly_out_of_frame_does_not_panic() {
        let mut det = ClassicalDetector::new(W, H, ClassicalParams::default());
        detect(&mut det, &figure(0));
        for dx in [-75, -60, 60, 75] {
            let out = detect(&mut det, &figure(dx));
            for t in PartType::ALL {
                for c in out.of(t) {
                    assert!(c.score <= SCORE_ONE);
                }
            }
        }
        // A mask filling the frame: a box touching every edge.
        let mut full = ForegroundFrame::new(W, H);
        full.mask.fill(1);
        full.area = u32::try_from(W * H).unwrap();
        full.bbox = Some(BBox {
            x0: 0,
            y0: 0,
            x1: u16::try_from(W).unwrap(),
            y1: u16::try_from(H).unwrap(),
        });
        let _ = detect(&mut det, &full);
    }

    #[test]
    fn colours_are_learned_from_the_clip_and_reset_forgets_them() {
        let fg = figure(0);
        // The person red, the wall grey.
        let mut wf = frame();
        let mut rgb = Plane::new(W, H, 3);
        for (i, &m) in fg.mask.iter().enumerate() {
            let c = if m != 0 {
                [200, 40, 40]
            } else {
                [120, 120, 120]
            };
            rgb.data_mut()[3 * i..3 * i + 3].copy_from_slice(&c);
        }
        wf.rgb = Some(rgb);
        let mut det = ClassicalDetector::new(W, H, ClassicalParams::default());
        let mut out = FrameParts::default();
        for index in 0..3 {
            let input = DetectorInput {
                frame: &wf,
                foreground: &fg,
                index,
            };
            det.detect(&input, &mut out);
        }
        assert!(det.colour.samples(PartType::Torso.index()) > 0);
        assert!(det.stature() > 0);
        det.reset();
        assert_eq!(det.colour.samples(PartType::Torso.index()), 0);
        assert_eq!(det.stature(), 0);
        // A grey clip (no colour plane) teaches nothing.
        detect(&mut det, &fg);
        assert_eq!(det.colour.samples(PartType::Torso.index()), 0);
    }

    #[test]
    fn candidate_lists_are_bounded() {
        let det = ClassicalDetector::new(W, H, ClassicalParams::default());
        assert!(det.heap_bytes() >= W * H * 2);
        assert_eq!(det.name(), "classical");
    }
}
