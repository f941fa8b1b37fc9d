//! Body-part association over time (Lu & Jiang §2.2.1, eq. (1)): turns the
//! per-frame, side-blind part candidates ([`FrameParts`]) into ten tracks
//! ([`FrameTrack`]) whose index 1/2 is consistent over the whole clip.
//!
//! # The problem
//!
//! The paper builds, for each limb pair, two trellises (one per limb) whose
//! nodes `xy` hold a limb's candidate at two instants, links `xy → yz`, puts
//! eq. (1) on the edges and forbids two limbs to take one candidate
//! (conflict sets); it solves the LP relaxation by simplex. Here the same
//! problem is solved **exactly by dynamic programming over the joint
//! assignment**: the state of frame `m` is `s_m = (a_m, b_m)`, the candidate
//! taken by limb 1 and by limb 2 (or *missing*, code 0), `a_m ≠ b_m` unless
//! both are missing (the conflict sets). Because eq. (1) is second order,
//! the DP runs over pairs of consecutive states — exactly the paper's `xy`
//! nodes, for both limbs at once — so its cost is linear in the number of
//! frames and integer only. A test checks that the paper's LP relaxation
//! (solved by `good_lp`/microlp) is integral on the paper's two-candidate
//! instances and reaches the same optimum; another compares with brute force
//! for `K > 2` candidates and missing parts.
//!
//! # The objective (pinned)
//!
//! For one part type with candidates `c_{m,i} = (p, d)` (proximal and distal
//! end, Q4 working pixels) in frame `m`, `f_m(x)` the flow of frame `m` at
//! `x` ([`ClipMotion::flow`]), and `N(v) = ⌊min(|v|, cap)² / 16⌋` the
//! truncated square of a 2-D vector in Q4 pixels (16 per px²), the cost of
//! an assignment `s_0 … s_{T−1}` is
//!
//! ```text
//! E = Σ_m Σ_limbs  U_m(limb, c)                               unary
//!   + Σ_m Σ_limbs  P_m(c_m, c_{m+1})                          first order + flow
//!   + Σ_m Σ_limbs  A_m(c_{m−1}, c_m, c_{m+1})                 second order
//!
//! U_m(l, c)   = miss + w_present · score(evid_m(l))     if c is missing
//!             = ⌊w_score · (1 − score(c))⌋ + w_attach · N(p(c) − anchor_m(l))
//!               + w_hint · [side(c) is known and ≠ named_m(l)]
//!               + w_side · min(lateral_m(l, c), cap)        (root limbs)
//! P_m(i, j)   = Σ_{e ∈ {p,d}} w_pos · N(e_i − e_j) + w_flow · N(e_i + f_m(e_i) − e_j)
//! P_m(i, ∅)   = gap if frame m + 1 has a candidate of the type, else 0
//! P_m(∅, j)   = gap if frame m has a candidate of the type, else 0
//! P_m(∅, ∅)   = 0
//! A_m(h,i,j)  = Σ_{e ∈ {p,d}} w_acc · N(e_h − 2 e_i + e_j),   0 if one is missing
//! ```
//!
//! A track that ends or starts beside a frame where the detector offered
//! a candidate pays `gap` once, and every frame a limb stays missing pays
//! `miss`. A track that ends because the next frame has no candidate of
//! the type at all (the person left, the detector found nobody) had no
//! choice and pays nothing, likewise one that starts after such a frame:
//! otherwise a detection run of one or two frames between empty frames
//! (jhmdb_catch_goalkeeping's frames 7–10) cost two `gap`s to keep and
//! was dropped, which a missing part always loses against under PCK. Without `gap` the DP would drop a limb every
//! other frame on noisy detections, because a missing frame erases two
//! first-order and three second-order terms. `w_pos · N(e_i − e_j)` is eq.
//! (1)'s first term and `w_acc · N(2 e_i − e_j − e_h)` its second; the flow
//! term is the paper's "flow continuity" made explicit (a candidate's end
//! points moved by the flow should land on the next choice), which lets
//! a limb move fast without paying the position term. The unary term is not
//! in the paper, whose detector gives exactly two unscored candidates: with
//! up to [`MAX_CANDIDATES`] scored ones, a static false positive would
//! otherwise cost nothing under eq. (1).
//!
//! The hint term is not in the paper either: a trained network (the
//! landmark detector) says which side it believes a limb is on, the
//! paper's detector and the classical one do not ([`SideHint::Unknown`]
//! costs nothing). Limb 1 is the side the network calls left
//! (`named_m(l)`; for a lower limb see Chains below). The hint is
//! soft — `w_hint` = 1600, what a score-0 candidate costs, about the
//! position term of 10 px — so a network that flips sides for a few frames
//! (a side view, a turn) is overruled by the smoothness terms, while over a
//! clip it decides the index that the symmetric objective left to chance.
//!
//! A hint is also evidence that the limb is there. `evid_m(l)` is the
//! best-scored candidate of frame `m` that the detector names for limb
//! `l`'s side (none: the term is 0) — for the head and the torso, which
//! have one limb, simply the best candidate — and leaving `l` missing
//! beside it costs `w_present · score` more. For the head and torso this
//! keeps a confident detection through a jump (davis_dance-twirl's frame
//! 57, where a score-1.00 torso moved 22 px while the dancer turned, was
//! dropped for one frame before, because a missing frame erases the jump's
//! motion terms). Without it the DP dropped a trained
//! network's fast limbs: in a jumping jack the wrist moves 15–35 px per
//! frame at 320×240 while the coarse flow sees 3–5 px of it, so the
//! position, flow and speed terms of keeping a visibility-0.98 wrist
//! summed to ≈ 36,000–60,000 per frame, above `miss`, and the lower arms
//! went missing in 51 of 159 frames of jumping_jacks_a. `w_present` =
//! `4 · N(cap)` (147,456), half the worst per-frame motion cost of a limb
//! whose two ends both jump the full cap: ordinary fast motion is kept,
//! a detection whose ends both land far off is still bridged. It was set
//! from that bound, not by a sweep; the synthetic calibration clips carry
//! no hints and are unchanged.
//!
//! The geometry gives a side too, for the limbs that hang from the
//! torso: `lateral_m(l, c)` is how far (Q4 px) the candidate's proximal
//! end (shoulder, hip) lies on the other limb's side of frame `m`'s
//! associated torso axis (limb 1 on the image right, as the network's left
//! is for a patient facing the camera). Without it a limb that stays
//! missing for many frames leaves the index of the other one free:
//! handing a leg from index 1 to index 2 costs two `gap`s, exactly what
//! bridging one bad frame costs, and on one synthetic clip the legs
//! swapped that way for a fifth of the clip. `w_side` = 12 per Q4 px
//! (192 per px: a hip 11 px on the wrong side pays about a score-0
//! candidate's cost per frame) is small beside the position terms, so it
//! only breaks such ties; in a side view the shoulders and hips sit on the
//! axis and it costs nothing.
//!
//! Which way "the image right" maps depends on where the person faces,
//! which 2-D geometry cannot tell and the network's hints can: the clip's
//! hinted upper-arm and upper-leg candidates vote with their signed
//! distance from the torso axis (a left hint on the image right agrees
//! with a person facing the camera), and the sign of the sum orients the
//! term for the whole clip (`Associator::orientation`: facing away
//! mirrors it; no hints: facing the camera, as before). It applies to
//! hinted candidates too. The network flips both sides for runs of 4–17
//! frames when the arms are overhead (synthetic arm raise, every seed),
//! and where its two shoulder detections collapse onto the axis in
//! between, handing the index over is nearly free: the DP then followed a
//! run's flipped hints (1600 a limb) and kept them until the next such
//! frame — arm raise seed 2 swapped the arms in 4.5 % of frames, seed 3 in
//! 44.9 %, bicep curl seed 4 in 20.2 %. A shoulder 15 px on the wrong side
//! now pays 2880, more than the hint. One vote per clip, not per window:
//! with a ±15-frame window a 17-frame flip run at the end of arm raise
//! seed 1 outvoted its surroundings and swapped the legs (4.2 %); a
//! patient at the station does not turn around within an exercise.
//!
//! The paper writes eq. (1) with norms; here they are **squared and
//! truncated** (the negative log-likelihood of Gaussian detector noise,
//! robust beyond `cap` = 48 px). With plain norms, noise of a few pixels
//! costs nearly as much as swapping two limbs 20 px apart (the hips), and
//! on the synthetic calibration clips the limbs swapped in 20–45 % of
//! frames; squared, a swap costs ~15× the noise.
//!
//! # Run stitching
//!
//! After a frame where both limbs of a pair are missing (the person left,
//! or both detections dropped) no term of the objective joins the
//! returning limbs to the earlier ones, and a run bounded by all-missing
//! frames can swap its two indices without changing its motion terms
//! (they are summed over both limbs). Only its unary terms change — the
//! hints, the side term, the evidence of a missing limb — and the DP's
//! run is the optimum of those, so swapping costs `du ≥ 0`. For the root
//! pairs (upper arms, upper legs) each run is swapped when the first-order
//! term across the gap, `w_pos · N(last − first)` per limb and end from
//! where each index was last seen, saves more than `du`: the objective
//! with that one term added, decided run by run in order. Without hints
//! or a torso (`du` = 0) this is the nearest rule. The lower limbs follow
//! through their anchors. (Swapping whenever it is nearer, whatever `du`,
//! handed jhmdb_catch_goalkeeping's arms over against correct hints after
//! its one-frame gap, frames 32–39.)
//!
//! # Chains (choice)
//!
//! `lower_arm_1` hangs from `upper_arm_1`. The part types are solved in the
//! order torso, head, upper arm, lower arm, upper leg, lower leg; a child
//! type's limb `l` has the *anchor* `anchor_m(l)` = the distal end of its
//! parent's limb `l` as associated in frame `m` (the torso's neck for the
//! head), and pays `w_attach · N(proximal − anchor)`; with the parent
//! missing the anchor term is 0. This is a conditional model (the child's
//! state given the parent's solution) rather than a joint one: a joint
//! trellis over upper and lower pairs would have `21² = 441` states per
//! frame and `441³` second-order transitions, which is not linear-time
//! practical, while the conditional one keeps the index of a lower limb
//! tied to the upper limb it hangs from — a swap of the lower pair alone
//! costs two attachment distances in every frame.
//!
//! A trained network names a whole side: its left knee ends the left
//! thigh and starts the left shin. So a lower limb's `named_m(l)` is the
//! side of the candidate its parent limb `l` took in frame `m` (the
//! network's left or right when the DP followed the hints, the other one
//! where it overruled them), and limb 1's own side only when that
//! candidate has no hint or the parent is missing. Naming it by the limb
//! index alone made the shin pay the hint exactly where the DP had
//! overruled the thigh's, and in a side view, where the two knees lie a
//! few pixels apart and the attachment term cannot tell them, the shins
//! then left the network's skeleton: jhmdb_catch_goalkeeping's lower legs
//! took the other side's shin in 9 of its 40 frames (6 with the rule,
//! where the ankles' own motion outweighs the hint).
//!
//! # Cost of the DP
//!
//! With `n = K + 1` limb states, a pair of limbs has `n²` joint states and
//! the second-order step `n² · n² · n²` transitions; the minimum over the
//! previous state is split as `min_{a0} (A(a0,·,·) + min_{b0} (V + A(b0,·,·)))`,
//! which makes it `2 · n⁵` min-adds per step rather than `n⁶`. Each step
//! runs on a block of `n` states per limb, `n` the largest state count of
//! its three frames, padded with impossible (INF) states, through a kernel
//! monomorphised per `n` (`step`): compile-time trip counts, lanes over
//! the next frame's limb-2 state (SSE2 vectors on x86-64), DP keys that
//! carry both argmins in their low 6 bits, and the renormalisation folded
//! into the next step's reads. The earlier kernel looped over each frame's
//! own counts; its loop and index overhead cost 2.4× the arithmetic
//! (profile below). Backpointers take `n² · n²` bytes per step (625 B at
//! `K = 4`), the only clip-long buffer. The min is taken in a fixed order
//! (ties: the smallest state), so ties resolve the same way on every
//! machine. Exactness is tested against brute force (`K` ≤ 4, missing
//! parts), the paper's LP relaxation, and a plain i64 DP on clips of up to
//! 80 frames whose candidate counts grow and shrink.
//!
//! # Numbers
//!
//! The pipeline (landmark detector, recorder flow), raw detections against
//! the association from the same run (`cargo run --release -p
//! kinogram-sim --example assoc_vs_raw -- --real`), PCK@0.2:
//!
//! | clip | raw | associated | + end-point trajectories |
//! |---|---|---|---|
//! | jumping_jacks_a | 0.995 | 0.995 | 0.995 |
//! | taiji_hybrik | 0.990 | 0.990 | 0.991 |
//! | bicep_curl | 0.981 | 0.981 | 0.983 |
//! | jhmdb_catch_goalkeeping | 0.430 | 0.468 | 0.485 |
//! | davis_dance-twirl | 0.357 | 0.354 | 0.358 |
//!
//! (before the detector's second look at a jump: jumping_jacks_a 0.996 /
//! 0.996 / 0.996, taiji 0.989 / 0.989 / 0.991, davis 0.264 / 0.256 /
//! 0.262; before its second look at a search tile: jhmdb 0.388 /
//! 0.428 / 0.447, davis 0.257 / 0.250 / 0.266; with the full network,
//! `--model full`, before the second look at a jump: jhmdb 0.492 / 0.493
//! / 0.495, davis 0.607 / 0.605 / 0.615, its legs' side swapped in 0.0 %
//! of the frames (after: report.json jhmdb 0.493, davis 0.577);
//! before the `gap`/evidence changes above: jhmdb 0.330, davis 0.248;
//! before the stitching weighed the hints, jhmdb 0.335 / 0.348; with
//! it, before the landmark detector's search tiles found the goalkeeper
//! in frames 0–6, 0.352 / 0.333 / 0.352; before lower limbs took their
//! parent's side, 0.422 / 0.440.)
//! What is left on jhmdb is the legs' side (swapped in 26.9 % of the
//! frames where they are apart, 34.6 % before the second look): in frames 15–24 the goalkeeper's hips
//! lie 4–12 px apart, the network names the image-left leg "left" in six
//! of the ten frames against its own arms, and its hints with the
//! smoothness terms outweigh the side term, which sides with the arms
//! and the truth. Twice the side weight would swap them back (0.462 /
//! 0.485), but no calibration clip has such a conflict — on the other
//! 28 clips of `assoc_vs_raw --real --synth --seeds 1,2` both weights
//! give the same figures — so choosing it would be tuning on the
//! test; it is left at the weight set on the synthetic arm raises. On
//! davis it is two-frame runs of detections 120 px
//! from their neighbours, dropped as a person leaving and returning would
//! be. On synthetic clips (seed 1, every exercise, front and side) the
//! association is at or above the raw detections on the front views and
//! up to 0.007 below on four side views, where it drops the far arm's
//! visibility-0.01 detections that jump 25–30 px a frame.
//!
//! Synthetic front views, every exercise, seeds 1–4 (`... --example
//! assoc_vs_raw -- --synth --seeds 1,2,3,4 --views front`), before / after
//! the oriented side term for hinted limbs (calibrated on seeds 1–2, one
//! choice: clip vote vs ±15-frame window; seeds 3–4 the test). Side-swap
//! rate of the association, arms / legs, %; every other clip is 0 / 0
//! before and after, with the same PCK:
//!
//! | clip | PCK assoc before → after | swaps before | swaps after |
//! |---|---|---|---|
//! | arm raise s1 | 0.975 → 0.975 | 0.0 / 0.0 | 0.0 / 0.0 |
//! | arm raise s2 | 0.968 → 0.978 | 4.5 / 0.6 | 0.6 / 0.6 |
//! | arm raise s3 | 0.773 → 0.951 (raw 0.906) | 44.9 / 6.2 | 2.1 / 0.0 |
//! | arm raise s4 | 0.929 → 0.929 | 0.3 / 0.0 | 0.3 / 0.0 |
//! | bicep curl s4 | 0.852 → 0.940 (raw 0.895) | 20.2 / 5.2 | 0.0 / 0.7 |
//!
//! Mean PCK over the 24 clips: raw 0.950, association 0.946 → 0.958,
//! trajectories 0.953 → 0.966; clips below raw 2 → 0; worst overall swap
//! rate 25.5 % → 1.03 %. The real clips above are unchanged by it.
//!
//! Generated candidates:
//!
//! Synthetic clips (`cargo test --release -p kinogram-tests --test
//! associate -- --nocapture`): candidates from the generator's truth with
//! σ = 2.5 px noise per end point, 10 % dropped, 30 % false positives per
//! type, 3 % gross errors, random side order; the flow from the truth
//! skeleton. Weights calibrated on seed 1 (`calibrate_on_seed_1`), scored
//! on seeds 2 and 3 (12 clips, every exercise):
//!
//! | | PCK@0.2 (clip mapping) | side-swap rate |
//! |---|---|---|
//! | raw best-per-frame candidates | 0.500 – 0.546 | — |
//! | association | mean 0.829 | 0 % on 9 clips, ≤ 0.93 % on 3 |
//! | + end-point trajectories (DP + refinement) | mean 0.943 | — |
//!
//! Before the torso-side term, one clip (seed 3 jumping-jack) swapped the
//! legs in 21.9 % of its frames: the right leg was missing for 18 frames,
//! and at a gross error in that run the left leg passed from index 1 to
//! index 2 for the price of two `gap`s, what bridging the bad frame costs
//! too (the DP's optimum was 18,000 below keeping the index; checked with
//! [`Associator::objective`]). With it that clip has 0 % and no other clip
//! changed (seed 1: mean PCK 0.803, worst swap 1.1 %, with and without).
//!
//! Time (`taskset -c 1 cargo bench -p kinogram --bench associate`, 10,000
//! frames, all six part types; ≈ 2.1 candidates per limb type in the
//! typical mix, 4 in the worst case). The machine is shared and loaded
//! (load 7–9), so the numbers are side by side: the bench binary of main
//! (before) and of this code (after), run alternately, `--bench typical
//! --warm-up-time 1 --measurement-time 3`, three rounds each:
//!
//! | | before | after |
//! |---|---|---|
//! | typical, criterion median | 101 / 96 / 94 ms | 75 / 93 / 72 ms |
//! | typical, CPU time of one run (median of 7) | 62 / 58 / 50 ms | 42 / 43 / 35 ms |
//! | four candidates, CPU time | 240 / 255 ms | 164 / 176 ms |
//!
//! with the yardstick `bench/flow_vs_opencv.sh 200 3` at DIS-FAST 5.75 ms
//! before and 3.77 ms after the bench (2.95 ms on a quiet machine), i.e.
//! the machine ran 1.3–2× slow: the 50 ms gate is met in CPU time (35–43
//! ms) but not shown in wall time at this load. On a quieter machine
//! (load ≈ 1), `bench/flow_vs_opencv.sh 200 3`, then `taskset -c 1 cargo
//! bench -p kinogram --bench associate`, then the yardstick again: typical
//! **43.8 ms** criterion median (41.3–46.3 ms, CPU 40.0 ms), four
//! candidates 187 ms, DIS-FAST 2.45 ms before and 1.68 ms after — the gate
//! met in wall time. Profile of the bench
//! before (`perf record` on the bench binary, `--profile-time 8 typical`):
//! the DP step 77 % (its min-adds about a third of that, the rest loop,
//! index and bounds-check overhead over per-frame trip counts and the
//! scattered stores), `prepare` 8.5 %, the pair terms 4 %, candidate
//! look-ups 3.9 %, the torso-side square roots 1.2 %, back-tracking ≈ 3 %.
//! After: the step 81 % of a smaller total, with its vector min-adds
//! (SSE2 has no packed i32 min: compare, and, andnot, or) the largest
//! part.

use super::clip::ClipMotion;
use super::parts::{
    Candidate, FrameParts, FrameTrack, Part, PartType, Pt, SideHint, MAX_CANDIDATES,
};

/// Limb states: missing (0) and one per candidate.
const NS: usize = MAX_CANDIDATES + 1;
/// Cost of an impossible state (a conflict), and the clamp of every DP
/// value. With the [`AssocParams::sanitised`] bounds (one `N` ≤ 2^16,
/// weights ≤ 4, constants ≤ 2^18) a limb's unary, pair and speed terms
/// are each below 2^20, so one frame adds less than 2^22 to a joint
/// state; on an optimal path a prefix's cost exceeds the best prefix of
/// its frame by at most its link to the next two frames (< 2^22), so
/// clamping at INF = 2^24 never touches it, and `(INF + 2^20) << 6`
/// (a DP key) fits `i32`.
const INF: i32 = 1 << 24;
/// Largest joint state count of one frame.
const SMAX: usize = NS * NS;

/// Weights of the association objective (see the module doc). Norms are in
/// Q4 working pixels, so a weight of 1 costs 16 per pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AssocParams {
    /// First-order (position) weight, eq. (1)'s first term.
    pub w_pos: i32,
    /// Second-order (speed) weight, eq. (1)'s second term.
    pub w_acc: i32,
    /// Flow-continuity weight.
    pub w_flow: i32,
    /// Cost of a score-0 candidate relative to a score-1 one (cost units).
    pub w_score: i32,
    /// Weight of the distance of a child's proximal end to its anchor.
    pub w_attach: i32,
    /// Cost of one limb missing in one frame (cost units).
    pub miss: i32,
    /// Cap of every norm, Q4 pixels: one wild jump costs at most this.
    pub norm_cap: i32,
    /// Cost of a track ending or starting (a limb going from a candidate
    /// to missing or back), cost units.
    pub gap: i32,
    /// Cost of giving a candidate that the detector calls the person's
    /// right to limb 1, or its left to limb 2 (cost units; 0 for
    /// candidates without a side hint).
    pub w_hint: i32,
    /// Cost per pixel (Q4 px: 16 per px) that a root limb's proximal end
    /// lies on the other limb's side of the torso axis, for candidates
    /// without a side hint, up to [`AssocParams::norm_cap`].
    pub w_side: i32,
    /// Extra cost of leaving a limb missing while the detector names a
    /// candidate for its side (a hint), or of leaving the head or torso
    /// missing beside any candidate, times that candidate's score (cost
    /// units at score 1; 0 for unhinted limbs).
    pub w_present: i32,
}

impl Default for AssocParams {
    /// Calibrated on synthetic seed 1 (`calibrate_on_seed_1` in
    /// `tests/tests/associate.rs`; end points with σ = 2.5 px noise, 10 %
    /// dropped, 30 % false positives, 3 % gross errors).
    fn default() -> Self {
        Self {
            w_pos: 1,
            w_acc: 1,
            w_flow: 2,
            w_score: 1600,
            w_attach: 1,
            miss: 16000,
            norm_cap: 16 * 48,
            gap: 24000,
            w_hint: 1600,
            w_side: 12,
            w_present: 4 * 16 * 48 * 48,
        }
    }
}

impl AssocParams {
    /// The weights clamped so that no sum of one frame's terms can overflow
    /// (weights ≤ 4, `miss`, `gap` and `w_score` ≤ 2^18, `norm_cap` ≤
    /// 2^10 = 64 px so that one `N` ≤ 2^16; all ≥ 0).
    pub fn sanitised(self) -> Self {
        let w = |x: i32| x.clamp(0, 4);
        Self {
            w_pos: w(self.w_pos),
            w_acc: w(self.w_acc),
            w_flow: w(self.w_flow),
            w_attach: w(self.w_attach),
            w_score: self.w_score.clamp(0, 1 << 18),
            miss: self.miss.clamp(0, 1 << 18),
            norm_cap: self.norm_cap.clamp(0, 1 << 10),
            gap: self.gap.clamp(0, 1 << 18),
            w_hint: self.w_hint.clamp(0, 1 << 18),
            w_side: self.w_side.clamp(0, 1 << 7),
            w_present: self.w_present.clamp(0, 1 << 18),
        }
    }
}

/// The candidate index (into [`FrameParts::of`]) each limb took in one
/// frame, per [`PartType`]: `[limb 1, limb 2]` (limb 2 is always `None` for
/// the head and the torso).
pub type FramePicks = [[Option<u8>; 2]; 6];

/// What [`Associator::run`] returns.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Association {
    /// One entry per frame: the ten associated segments.
    pub tracks: Vec<FrameTrack>,
    /// One entry per frame: which candidate each limb took.
    pub picks: Vec<FramePicks>,
    /// The minimised objective of each part type (index [`PartType::index`]).
    pub cost: [i64; 6],
}

/// The truncated square `N` of the module doc: `min(|v|, cap)² / 16`
/// for `v` and `cap` in Q4 pixels (so in 1/16 px², 16 per px²).
#[inline]
fn norm(dx: i32, dy: i32, cap: i32) -> i32 {
    // Clamping each component to the cap first is exact (a component
    // beyond it makes the square reach the cap anyway) and keeps the
    // squares in i32 for `cap ≤ 2^14`.
    let c = cap.clamp(0, 1 << 14);
    let (x, y) = (dx.clamp(-c, c), dy.clamp(-c, c));
    (x * x + y * y).min(c * c) >> 4
}

/// A candidate's two ends and their flow-moved positions.
#[derive(Debug, Clone, Copy, Default)]
struct Ends {
    e: [Pt; 2],
    moved: [Pt; 2],
}

/// Per-frame data of the part type being solved.
#[derive(Debug, Clone, Copy, Default)]
struct FrameData {
    /// Limb-1 states (`K + 1`).
    na: u8,
    /// Limb-2 states (`K + 1`, or 1 for an unpaired type).
    nb: u8,
    ends: [Ends; MAX_CANDIDATES],
    /// Unary costs per limb and state (state 0 = missing).
    u: [[i32; NS]; 2],
}

/// Exact association by dynamic programming. Buffers grow to the longest
/// clip seen and are reused.
#[derive(Debug, Clone)]
pub struct Associator {
    params: AssocParams,
    data: Vec<FrameData>,
    /// Backpointers, one block per layer `m ≥ 1`.
    bp: Vec<u8>,
    bp_off: Vec<usize>,
    /// `[n, width]` of each step's block (`width` = 1 for unpaired types).
    bp_dims: Vec<[u8; 2]>,
    /// Whether the type being solved has two limbs.
    paired: bool,
    /// The clip's facing (see `Associator::orientation`): 1 towards the
    /// camera, −1 away, 0 unknown.
    orient: i8,
    v_old: Vec<i32>,
    v_new: Vec<i32>,
    states: Vec<u8>,
}

impl Associator {
    /// An associator with room for `frames` frames (it grows if needed).
    pub fn new(params: AssocParams, frames: usize) -> Self {
        Self {
            params: params.sanitised(),
            data: Vec::with_capacity(frames),
            bp: Vec::with_capacity(frames.saturating_mul(SMAX * 4)),
            bp_off: Vec::with_capacity(frames),
            bp_dims: Vec::with_capacity(frames),
            paired: false,
            orient: 0,
            v_old: vec![0; SMAX * SMAX],
            v_new: vec![0; SMAX * SMAX],
            states: Vec::with_capacity(frames),
        }
    }

    /// The weights.
    pub fn params(&self) -> &AssocParams {
        &self.params
    }

    /// Associates every part type over the clip `parts` (one entry per
    /// frame) with the motion `motion`. No detection at all gives tracks of
    /// `None`; an empty clip gives empty vectors.
    pub fn run<M: ClipMotion + ?Sized>(&mut self, parts: &[FrameParts], motion: &M) -> Association {
        let t_len = parts.len();
        let mut out = Association {
            tracks: vec![[None; 10]; t_len],
            picks: vec![[[None; 2]; 6]; t_len],
            cost: [0; 6],
        };
        const ORDER: [PartType; 6] = [
            PartType::Torso,
            PartType::Head,
            PartType::UpperArm,
            PartType::LowerArm,
            PartType::UpperLeg,
            PartType::LowerLeg,
        ];
        for t in ORDER {
            out.cost[t.index()] = self.solve_type(t, parts, motion, &mut out);
            if t == PartType::Torso {
                self.orientation(parts, &out.tracks);
            }
        }
        out
    }

    /// Which way the person faces over the clip, from the detector's side
    /// hints against the associated torso (see the module doc): every
    /// hinted upper-arm and upper-leg candidate votes with its signed
    /// distance from its frame's torso axis (capped), positive where the
    /// hint agrees with a person facing the camera (a left hint on the
    /// image right). `orient` is the sign of the sum: 1 facing the camera,
    /// −1 facing away, 0 no evidence (no hints, no torso).
    fn orientation(&mut self, parts: &[FrameParts], tracks: &[FrameTrack]) {
        let cap = i64::from(self.params.norm_cap);
        let mut votes = 0i64;
        for (fp, tr) in parts.iter().zip(tracks) {
            let Some((neck, pelvis)) = tr[Part::Torso.index()] else {
                continue;
            };
            let axis = Axis::of(neck, pelvis);
            for t in [PartType::UpperArm, PartType::UpperLeg] {
                for c in fp.of(t) {
                    let right = -lateral_q4(&axis, c.proximal).clamp(-cap, cap);
                    votes += match c.side {
                        SideHint::Left => right,
                        SideHint::Right => -right,
                        SideHint::Unknown => 0,
                    };
                }
            }
        }
        self.orient = i8::try_from(votes.signum()).unwrap_or(0);
    }

    /// The anchors of type `t`'s limbs in frame `m`: the parent's
    /// associated distal end (the torso's neck for the head).
    fn anchors(t: PartType, m: usize, tracks: &[FrameTrack]) -> [Option<Pt>; 2] {
        let tr = &tracks[m];
        match (t, t.parent()) {
            (PartType::Head, _) => [tr[Part::Torso.index()].map(|s| s.0), None],
            (PartType::LowerArm | PartType::LowerLeg, Some(parent)) => {
                [0, 1].map(|slot| tr[Part::of(parent, slot).index()].map(|s| s.1))
            }
            _ => [None, None],
        }
    }

    /// The side each limb of type `t` is named for in frame `m` (see the
    /// module doc's chains): limb 1 the network's left, limb 2 its right —
    /// except that a lower limb takes the side of the candidate its parent
    /// limb was associated with, when that candidate has one.
    fn named_sides(
        t: PartType,
        m: usize,
        parts: &[FrameParts],
        tracks: &[FrameTrack],
    ) -> [SideHint; 2] {
        let mut named = [SideHint::Left, SideHint::Right];
        if let (PartType::LowerArm | PartType::LowerLeg, Some(parent)) = (t, t.parent()) {
            for (slot, side) in named.iter_mut().enumerate() {
                let Some(seg) = tracks[m][Part::of(parent, slot).index()] else {
                    continue;
                };
                let taken = parts[m]
                    .of(parent)
                    .iter()
                    .find(|c| (c.proximal, c.distal) == seg);
                if let Some(c) = taken.filter(|c| c.side != SideHint::Unknown) {
                    *side = c.side;
                }
            }
        }
        named
    }

    /// Fills `self.data` for type `t`.
    fn prepare<M: ClipMotion + ?Sized>(
        &mut self,
        t: PartType,
        parts: &[FrameParts],
        motion: &M,
        tracks: &[FrameTrack],
    ) {
        let p = self.params;
        self.paired = t.is_paired();
        self.data.clear();
        for (m, fp) in parts.iter().enumerate() {
            let cands = fp.of(t);
            let k = cands.len().min(MAX_CANDIDATES);
            let mut d = FrameData {
                na: u8::try_from(k + 1).unwrap_or(1),
                nb: if t.is_paired() {
                    u8::try_from(k + 1).unwrap_or(1)
                } else {
                    1
                },
                ..FrameData::default()
            };
            let anchors = Self::anchors(t, m, tracks);
            let named = Self::named_sides(t, m, parts, tracks);
            let axis = if t.is_paired() && t.parent() == Some(PartType::Torso) {
                tracks[m][Part::Torso.index()].map(|(neck, pelvis)| Axis::of(neck, pelvis))
            } else {
                None
            };
            d.u[0][0] = p.miss;
            d.u[1][0] = if t.is_paired() { p.miss } else { 0 };
            if !t.is_paired() {
                // The head's or torso's best candidate is the evidence.
                let s = cands.first().map_or(0, |c| c.score);
                let extra = (i64::from(p.w_present) * i64::from(s)) >> 15;
                let extra = i32::try_from(extra).unwrap_or(INF);
                d.u[0][0] = p.miss.saturating_add(extra).min(INF);
            } else {
                for (limb, side) in named.into_iter().enumerate() {
                    let named = cands.iter().take(k).filter(|c| c.side == side);
                    let s = named.map(|c| c.score).max().unwrap_or(0);
                    let extra = (i64::from(p.w_present) * i64::from(s)) >> 15;
                    let extra = i32::try_from(extra).unwrap_or(INF);
                    d.u[limb][0] = p.miss.saturating_add(extra).min(INF);
                }
            }
            for (i, c) in cands.iter().take(k).enumerate() {
                d.ends[i] = ends_of(c, m, motion);
                let miss_score = i64::from(super::parts::SCORE_ONE.saturating_sub(c.score));
                let su = (i64::from(p.w_score) * miss_score) >> 15;
                let su = i32::try_from(su).unwrap_or(INF);
                for (limb, anchor) in anchors.iter().enumerate() {
                    let att = anchor.map_or(0, |a| {
                        p.w_attach.saturating_mul(norm(
                            c.proximal.x - a.x,
                            c.proximal.y - a.y,
                            p.norm_cap,
                        ))
                    });
                    let wrong_side =
                        t.is_paired() && c.side != SideHint::Unknown && c.side != named[limb];
                    let hint = if wrong_side { p.w_hint } else { 0 };
                    // Facing away (orient −1) mirrors the sides; hinted
                    // candidates pay only where the hints' own majority
                    // says which way the person faces.
                    let orient = self.orient;
                    let side = match axis {
                        Some(axis) if c.side == SideHint::Unknown || orient != 0 => {
                            let l = if orient < 0 { 1 - limb } else { limb };
                            p.w_side
                                .saturating_mul(wrong_side_q4(&axis, c.proximal, l, p.norm_cap))
                        }
                        _ => 0,
                    };
                    let hint = hint.saturating_add(side);
                    d.u[limb][i + 1] = su.saturating_add(att).saturating_add(hint).min(INF);
                }
            }
            self.data.push(d);
        }
    }

    /// `P_m(i, j)` of the module doc (see [`pair_cost`]).
    #[inline]
    fn pair(&self, m: usize, i: usize, j: usize) -> i32 {
        pair_cost(&self.params, &self.data[m], &self.data[m + 1], i, j)
    }

    /// `A_m(h, i, j)` over frames `m − 1, m, m + 1` (see [`acc_cost`]).
    #[inline]
    fn acc(&self, m: usize, h: usize, i: usize, j: usize) -> i32 {
        let d = [&self.data[m - 1], &self.data[m], &self.data[m + 1]];
        acc_cost(&self.params, d, h, i, j)
    }

    /// Unary cost of joint state `(a, b)` in frame `m` (INF for a conflict).
    #[inline]
    fn unary(&self, m: usize, a: usize, b: usize) -> i32 {
        unary_of(&self.data[m], a, b)
    }

    /// Solves one part type and writes its picks and tracks; returns the
    /// optimum.
    #[allow(clippy::needless_range_loop)] // indices are trellis states
    fn solve_type<M: ClipMotion + ?Sized>(
        &mut self,
        t: PartType,
        parts: &[FrameParts],
        motion: &M,
        out: &mut Association,
    ) -> i64 {
        let t_len = parts.len();
        if t_len == 0 {
            return 0;
        }
        self.prepare(t, parts, motion, &out.tracks);
        self.states.clear();
        self.states.resize(t_len, 0);
        let total = if t_len == 1 {
            self.solve_single()
        } else {
            self.solve_chain()
        };
        if t.is_paired() && t.parent() == Some(PartType::Torso) {
            self.stitch();
        }
        for m in 0..t_len {
            let s = usize::from(self.states[m]);
            let (a, b) = (s / NS, s % NS);
            let cands = parts[m].of(t);
            for (slot, c) in [a, b].into_iter().enumerate() {
                if c == 0 || (slot == 1 && !t.is_paired()) {
                    continue;
                }
                out.picks[m][t.index()][slot] = u8::try_from(c - 1).ok();
                let cand = &cands[c - 1];
                out.tracks[m][Part::of(t, slot).index()] = Some((cand.proximal, cand.distal));
            }
        }
        total
    }

    /// Run stitching (see the module doc): after a frame where both limbs
    /// are missing, each run of the DP's solution up to the next such
    /// frame keeps its indices or swaps them, whichever costs less under
    /// the objective plus one first-order term across the gap,
    /// `w_pos · N(last − first)` per limb and end: swapping a run changes
    /// only its unary terms (`du`, ≥ 0 because the DP's run is optimal),
    /// and the gap term is what the DP could not see. Runs are decided in
    /// order, each against the positions the indices were last seen at.
    fn stitch(&mut self) {
        let cap = self.params.norm_cap;
        let w_pos = i64::from(self.params.w_pos);
        let mut last: [Option<Ends>; 2] = [None; 2];
        let t_len = self.states.len();
        let ab = |s: u8| (usize::from(s) / NS, usize::from(s) % NS);
        let dist = |x: &Option<Ends>, y: &Option<Ends>| -> i64 {
            match (x, y) {
                (Some(x), Some(y)) => (0..2)
                    .map(|e| i64::from(norm(x.e[e].x - y.e[e].x, x.e[e].y - y.e[e].y, cap)))
                    .sum(),
                _ => 0,
            }
        };
        let mut m = 0;
        while m < t_len {
            // State 0 is both limbs missing.
            if self.states[m] == 0 {
                m += 1;
                continue;
            }
            let start = m;
            while m < t_len && self.states[m] != 0 {
                m += 1;
            }
            let du: i64 = (start..m)
                .map(|k| {
                    let (a, b) = ab(self.states[k]);
                    i64::from(self.unary(k, b, a)) - i64::from(self.unary(k, a, b))
                })
                .sum();
            let (a, b) = ab(self.states[start]);
            let d = &self.data[start];
            let cur = [a, b].map(|c| (c > 0).then(|| d.ends[c - 1]));
            let keep = w_pos * (dist(&last[0], &cur[0]) + dist(&last[1], &cur[1]));
            let swap = w_pos * (dist(&last[0], &cur[1]) + dist(&last[1], &cur[0])) + du;
            let flip = swap < keep;
            for k in start..m {
                let (mut a, mut b) = ab(self.states[k]);
                if flip {
                    std::mem::swap(&mut a, &mut b);
                    self.states[k] = state_u8(js(a, b));
                }
                for (l, c) in [a, b].into_iter().enumerate() {
                    if c > 0 {
                        last[l] = Some(self.data[k].ends[c - 1]);
                    }
                }
            }
        }
    }

    /// One frame: the best unary state.
    fn solve_single(&mut self) -> i64 {
        let d = self.data[0];
        let (na, nb) = (usize::from(d.na), usize::from(d.nb));
        let mut best = (i32::MAX, 0usize);
        for a in 0..na {
            for b in 0..nb {
                let c = self.unary(0, a, b);
                if c < best.0 {
                    best = (c, js(a, b));
                }
            }
        }
        self.states[0] = state_u8(best.1);
        i64::from(best.0)
    }

    /// Two or more frames: the second-order DP over pairs of joint states.
    ///
    /// `V[s0 · SMAX + s1]` is the best cost of frames `0..=m` ending in
    /// joint states `(s0, s1)` at frames `(m − 1, m)`, `s = a · NS + b`.
    /// Each step runs on a block of `n` limb states per limb, `n` the
    /// largest state count of its three frames, so the kernel's loops
    /// have compile-time trip counts (see `step`); states beyond a
    /// frame's own count are impossible (INF). Values are kept relative
    /// to a running offset: each step subtracts the previous step's
    /// minimum as it reads, and returns its own.
    #[allow(clippy::needless_range_loop)] // indices are trellis states
    fn solve_chain(&mut self) -> i64 {
        let t_len = self.data.len();
        let paired = self.paired;
        let width = |n: usize| if paired { n } else { 1 };
        // Layer 0: frames (0, 1), a block of `n` states.
        let (d0, d1) = (&self.data[0], &self.data[1]);
        let mut blk = usize::from(d0.na.max(d1.na));
        let mut lo = i32::MAX;
        for a0 in 0..blk {
            for b0 in 0..width(blk) {
                for a1 in 0..blk {
                    for b1 in 0..width(blk) {
                        let ok = a0 < usize::from(d0.na)
                            && b0 < usize::from(d0.nb)
                            && a1 < usize::from(d1.na)
                            && b1 < usize::from(d1.nb);
                        let v = if ok {
                            (unary_of(d0, a0, b0)
                                + unary_of(d1, a1, b1)
                                + pair_cost(&self.params, d0, d1, a0, a1)
                                + pair_cost(&self.params, d0, d1, b0, b1))
                            .min(INF)
                        } else {
                            INF
                        };
                        lo = lo.min(v);
                        self.v_old[js(a0, b0) * SMAX + js(a1, b1)] = v;
                    }
                }
            }
        }
        // Backpointer blocks, one per step m in 1..T-1, sized up front.
        self.bp_off.clear();
        self.bp_dims.clear();
        let mut size = 0usize;
        for m in 1..t_len - 1 {
            let n = usize::from(
                self.data[m - 1]
                    .na
                    .max(self.data[m].na)
                    .max(self.data[m + 1].na),
            );
            let s = n * width(n);
            self.bp_off.push(size);
            self.bp_dims.push([state_u8(n), state_u8(width(n))]);
            size += s * s;
        }
        self.bp.clear();
        self.bp.resize(size, 0);
        let mut offset: i64 = 0;
        for m in 1..t_len - 1 {
            let [n, w] = self.bp_dims[m - 1].map(usize::from);
            if n > blk {
                widen(&mut self.v_old, blk, n, paired);
            }
            blk = n;
            let frames = [&self.data[m - 1], &self.data[m], &self.data[m + 1]];
            let bp = &mut self.bp[self.bp_off[m - 1]..];
            let (p, vo, vn) = (&self.params, &self.v_old[..], &mut self.v_new[..]);
            let new_lo = match (n, w) {
                (1, _) => step::<1, 1, 1>(p, frames, lo, vo, vn, bp),
                (2, 1) => step::<2, 1, 1>(p, frames, lo, vo, vn, bp),
                (3, 1) => step::<3, 1, 1>(p, frames, lo, vo, vn, bp),
                (4, 1) => step::<4, 1, 1>(p, frames, lo, vo, vn, bp),
                (5, 1) => step::<5, 1, 1>(p, frames, lo, vo, vn, bp),
                (2, _) => step::<2, 2, 4>(p, frames, lo, vo, vn, bp),
                (3, _) => step::<3, 3, 4>(p, frames, lo, vo, vn, bp),
                (4, _) => step::<4, 4, 4>(p, frames, lo, vo, vn, bp),
                _ => step::<NS, NS, 8>(p, frames, lo, vo, vn, bp),
            };
            offset += i64::from(lo);
            lo = new_lo;
            std::mem::swap(&mut self.v_old, &mut self.v_new);
        }
        // The last layer covers frames (T-2, T-1): V[s_{T-2}][s_{T-1}].
        let mut best = (i32::MAX, 0usize, 0usize);
        for a1 in 0..blk {
            for b1 in 0..width(blk) {
                for a2 in 0..blk {
                    for b2 in 0..width(blk) {
                        let (s1, s2) = (js(a1, b1), js(a2, b2));
                        let v = self.v_old[s1 * SMAX + s2];
                        if v < best.0 {
                            best = (v, s1, s2);
                        }
                    }
                }
            }
        }
        let (mut s1, mut s2) = (best.1, best.2);
        self.states[t_len - 1] = state_u8(s2);
        self.states[t_len - 2] = state_u8(s1);
        for m in (1..t_len - 1).rev() {
            let [n, w] = self.bp_dims[m - 1].map(usize::from);
            let c = |s: usize| (s / NS) * w + s % NS;
            let key = usize::from(self.bp[self.bp_off[m - 1] + c(s1) * (n * w) + c(s2)]);
            let s0 = js(key >> 3, key & 7);
            self.states[m - 1] = state_u8(s0);
            s2 = s1;
            s1 = s0;
        }
        offset + i64::from(best.0)
    }

    /// The objective of the module doc for the given per-frame candidate
    /// choice of type `t` (`picks[m] = [limb 1, limb 2]`, candidate indices),
    /// with the anchors taken from `tracks`; a direct sum, independent of
    /// the DP, for tests and diagnostics. `None` when a pick is out of range.
    pub fn objective<M: ClipMotion + ?Sized>(
        &mut self,
        t: PartType,
        parts: &[FrameParts],
        motion: &M,
        tracks: &[FrameTrack],
        picks: &[[Option<u8>; 2]],
    ) -> Option<i64> {
        if picks.len() != parts.len() {
            return None;
        }
        self.orientation(parts, tracks);
        self.prepare(t, parts, motion, tracks);
        let mut st = Vec::with_capacity(picks.len());
        for (m, p) in picks.iter().enumerate() {
            let k = parts[m].of(t).len();
            let code = |c: Option<u8>| {
                c.map_or(Some(0), |c| {
                    (usize::from(c) < k).then_some(usize::from(c) + 1)
                })
            };
            let a = code(p[0])?;
            let b = if t.is_paired() { code(p[1])? } else { 0 };
            st.push([a, b]);
        }
        let mut e = 0i64;
        for m in 0..st.len() {
            e += i64::from(self.unary(m, st[m][0], st[m][1]));
            for l in 0..2 {
                if m + 1 < st.len() {
                    e += i64::from(self.pair(m, st[m][l], st[m + 1][l]));
                }
                if m >= 1 && m + 1 < st.len() {
                    e += i64::from(self.acc(m, st[m - 1][l], st[m][l], st[m + 1][l]));
                }
            }
        }
        Some(e)
    }
}

/// A torso axis `neck → pelvis`: its direction and length (Q4 px).
#[derive(Debug, Clone, Copy)]
struct Axis {
    neck: Pt,
    ax: i64,
    ay: i64,
    len: i64,
}

impl Axis {
    /// The axis of a torso segment `(neck, pelvis)`.
    fn of(neck: Pt, pelvis: Pt) -> Self {
        let (ax, ay) = (i64::from(pelvis.x - neck.x), i64::from(pelvis.y - neck.y));
        let len = i64::try_from(u64::try_from(ax * ax + ay * ay).unwrap_or(0).isqrt()).unwrap_or(0);
        Self { neck, ax, ay, len }
    }
}

/// How far (Q4 px, at most `cap`) `q` lies on the wrong side of the torso
/// axis `neck → pelvis` for `limb`: limb 1 (0) belongs on the image right
/// of the axis seen from the front (the patient's left when facing the
/// camera, where a network's left hint puts it), limb 2 on the left; 0 on
/// the right side or for a degenerate axis.
fn wrong_side_q4(axis: &Axis, q: Pt, limb: usize, cap: i32) -> i32 {
    let lateral = lateral_q4(axis, q);
    let wrong = if limb == 0 { lateral } else { -lateral };
    i32::try_from(wrong.clamp(0, i64::from(cap))).unwrap_or(0)
}

/// Signed distance (Q4 px) of `q` from the torso axis, positive on the
/// image left of the downward axis `neck → pelvis`; 0 for a degenerate axis.
fn lateral_q4(axis: &Axis, q: Pt) -> i64 {
    let Axis { neck, ax, ay, len } = *axis;
    if len == 0 {
        return 0;
    }
    let (qx, qy) = (
        i64::from(q.x) - i64::from(neck.x),
        i64::from(q.y) - i64::from(neck.y),
    );
    // cross < 0: q on the image right of a downward axis.
    (ax * qy - ay * qx) / len
}

/// The ends of `c` and where the flow of frame `m` moves them.
fn ends_of<M: ClipMotion + ?Sized>(c: &Candidate, m: usize, motion: &M) -> Ends {
    let e = [c.proximal, c.distal];
    let moved = e.map(|p| {
        let f = motion.flow(m, p);
        Pt::new(p.x.saturating_add(f.x), p.y.saturating_add(f.y))
    });
    Ends { e, moved }
}

/// Joint state of limb states `a` (limb 1) and `b` (limb 2).
#[inline]
fn js(a: usize, b: usize) -> usize {
    a * NS + b
}

/// Unary cost of joint state `(a, b)` of one frame (INF for a conflict).
#[inline]
fn unary_of(d: &FrameData, a: usize, b: usize) -> i32 {
    if a != 0 && a == b {
        return INF;
    }
    d.u[0][a] + d.u[1][b]
}

/// `P(i, j)` of the module doc between frames `d0` (state `i`) and `d1`
/// (state `j`): 0 when both are missing, `gap` when one is (a track ends
/// or starts) beside a frame that has candidates of the type.
#[inline]
fn pair_cost(p: &AssocParams, d0: &FrameData, d1: &FrameData, i: usize, j: usize) -> i32 {
    if i == 0 || j == 0 {
        // A track that ends (j = 0) beside a frame with candidates of
        // the type chose to end; one that ends because the next frame has
        // none had no choice, and pays nothing (likewise for a start).
        let other = if j == 0 { d1 } else { d0 };
        return if i == j || other.na <= 1 { 0 } else { p.gap };
    }
    let (a, b) = (&d0.ends[i - 1], &d1.ends[j - 1]);
    let mut c = 0i32;
    for e in 0..2 {
        let pos = norm(a.e[e].x - b.e[e].x, a.e[e].y - b.e[e].y, p.norm_cap);
        let fl = norm(a.moved[e].x - b.e[e].x, a.moved[e].y - b.e[e].y, p.norm_cap);
        c += p.w_pos * pos + p.w_flow * fl;
    }
    c
}

/// `A(h, i, j)` over three consecutive frames (0 when one is missing).
#[inline]
fn acc_cost(p: &AssocParams, d: [&FrameData; 3], h: usize, i: usize, j: usize) -> i32 {
    if h == 0 || i == 0 || j == 0 {
        return 0;
    }
    let (a, b, c) = (&d[0].ends[h - 1], &d[1].ends[i - 1], &d[2].ends[j - 1]);
    let mut s = 0i32;
    for e in 0..2 {
        let dx = a.e[e].x - 2 * b.e[e].x + c.e[e].x;
        let dy = a.e[e].y - 2 * b.e[e].y + c.e[e].y;
        s += p.w_acc * norm(dx, dy, p.norm_cap);
    }
    s
}

/// Sets to INF the entries of the `to`-state block of `v` that lie outside
/// its `from`-state block (states a narrower step did not write).
fn widen(v: &mut [i32], from: usize, to: usize, paired: bool) {
    let w = |n: usize| if paired { n } else { 1 };
    for a0 in 0..to {
        for b0 in 0..w(to) {
            for a1 in 0..to {
                for b1 in 0..w(to) {
                    if a0 >= from || b0 >= w(from) || a1 >= from || b1 >= w(from) {
                        v[js(a0, b0) * SMAX + js(a1, b1)] = INF;
                    }
                }
            }
        }
    }
}

/// Width of the cost tables of one step (≥ every lane count and `NS`).
const LANES: usize = 8;

/// Low bits of a DP key: the argmin `a0 << 3 | b0` under the cost.
const KEY_BITS: u32 = 6;
/// Mask of [`KEY_BITS`].
const KEY_MASK: i32 = (1 << KEY_BITS) - 1;

/// One second-order DP step over frames `m − 1, m, m + 1` (`d`), on a
/// block of `NA` limb-1 and `NB` limb-2 states (`NB` = 1 for an unpaired
/// type), `L ≥ NB` lanes. Reads `V[s0][s1] − lo` from `v_old`, writes
/// `V'[s1][s2]` to `v_new` and the argmin `(a0, b0)` of every `(s1, s2)`
/// to `bp` (compact `NA·NB × NA·NB` block); returns the minimum written.
///
/// For each `s1 = (a1, b1)`, two min-plus products over rows of `L` lanes
/// (lanes run over `b2`, so they compile to vector min/add):
/// `W[a0][b2] = min_b0 V[(a0, b0)][s1] + A(b0, b1, b2)` and
/// `R[a2][b2] = min_a0 W[a0][b2] + A(a0, a1, a2)`. Keys pack a cost and
/// its argmin, `cost << 6 | a0 << 3 | b0`, so a plain lane-wise min finds
/// both (ties: the smallest `a0`, then the smallest `b0`).
#[allow(clippy::needless_range_loop)] // indices are trellis states
#[inline]
fn step<const NA: usize, const NB: usize, const L: usize>(
    p: &AssocParams,
    d: [&FrameData; 3],
    lo: i32,
    v_old: &[i32],
    v_new: &mut [i32],
    bp: &mut [u8],
) -> i32 {
    let [(na0, _), (na1, nb1), (na2, nb2)] =
        d.map(|f| (usize::from(f.na).min(NA), usize::from(f.nb).min(NB)));
    // pc[i][j] = P(i, j) between frames m and m + 1.
    let mut pc = [[0i32; LANES]; NS];
    for i in 0..na1 {
        for j in 0..na2 {
            pc[i][j] = pair_cost(p, d[1], d[2], i, j);
        }
    }
    // tc[h][i][j] = A(h, i, j) << KEY_BITS, j in lanes.
    let mut tc = [[[0i32; LANES]; NS]; NS];
    for h in 0..na0 {
        for i in 0..na1 {
            for j in 0..na2 {
                tc[h][i][j] = acc_cost(p, d, h, i, j) << KEY_BITS;
            }
        }
    }
    // u2[a2][b2]: unary of frame m + 1, INF beyond its states.
    let mut u2 = [[INF; LANES]; NS];
    for a2 in 0..na2 {
        for b2 in 0..nb2 {
            u2[a2][b2] = unary_of(d[2], a2, b2);
        }
    }
    let sw = NA * NB;
    let mut lo_v = [INF; L];
    for a1 in 0..NA {
        for b1 in 0..NB {
            let s1 = js(a1, b1);
            let out = &mut v_new[s1 * SMAX..s1 * SMAX + SMAX];
            if a1 >= na1 || b1 >= nb1 || (a1 == b1 && a1 != 0) {
                for a2 in 0..NA {
                    out[js(a2, 0)..js(a2, NB)].fill(INF);
                }
                continue;
            }
            let mut w = [[0i32; L]; NA];
            for a0 in 0..NA {
                let mut wr = [i32::MAX; L];
                for b0 in 0..NB {
                    let v = v_old[js(a0, b0) * SMAX + s1] - lo;
                    let v = (v << KEY_BITS) | i32::try_from(b0).unwrap_or(0);
                    let t = &tc[b0][b1];
                    for l in 0..L {
                        wr[l] = wr[l].min(v + t[l]);
                    }
                }
                w[a0] = wr;
            }
            let bpr = &mut bp[(a1 * NB + b1) * sw..(a1 * NB + b1 + 1) * sw];
            for a2 in 0..NA {
                let mut r = [i32::MAX; L];
                for a0 in 0..NA {
                    let t = tc[a0][a1][a2] | i32::try_from(a0 << 3).unwrap_or(0);
                    let wr = &w[a0];
                    for l in 0..L {
                        r[l] = r[l].min(wr[l] + t);
                    }
                }
                let (ua, pa, pb) = (&u2[a2], pc[a1][a2], &pc[b1]);
                let mut o = [0i32; L];
                let mut k = [0u8; L];
                for l in 0..L {
                    o[l] = ((r[l] >> KEY_BITS) + ua[l] + pa + pb[l]).min(INF);
                    k[l] = u8::try_from(r[l] & KEY_MASK).unwrap_or(0);
                }
                // Lanes beyond NB hold INF (u2), so the lane-wise
                // minimum over all L is the block's.
                for l in 0..L {
                    lo_v[l] = lo_v[l].min(o[l]);
                }
                out[js(a2, 0)..js(a2, NB)].copy_from_slice(&o[..NB]);
                bpr[a2 * NB..(a2 + 1) * NB].copy_from_slice(&k[..NB]);
            }
        }
    }
    lo_v.into_iter().min().unwrap_or(INF)
}

/// A joint state index (`< 25`) as a byte.
#[inline]
fn state_u8(s: usize) -> u8 {
    u8::try_from(s).unwrap_or(0)
}

#[cfg(test)]
mod tests;
