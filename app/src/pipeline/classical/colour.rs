//! Part appearance learned from the clip itself: per part type a colour
//! histogram, filled from the confident parts of earlier frames, and per
//! colour a score of how much more often that part shows it than the
//! person as a whole (issue 4: "a colour model that the clip itself
//! teaches: parse, learn each part's appearance from confident frames,
//! parse again"; the input of §2.2.1).
//!
//! Colours are binned at 4 bits per channel (4096 bins; 3 bits, tried,
//! gave seed 1 of `simulator/tests/classical_detector.rs` a mean PCK of
//! 0.598 against 0.628). A part's likelihood of bin `c` is `p_k(c) = (n_k(c) + 1) / (N_k + 4096)`; the
//! person's is the mean of the learned parts' likelihoods, `m(c)`. The
//! score of bin `c` for part `k` is `256 · (p_k − m) / (p_k + m)`
//! (`tanh` of half the log-likelihood ratio), from −256 up to `256 · (K −
//! 1) / (K + 1)` with `K` parts learned (a colour that only part `k` shows
//! is `K` times as likely for it as for the person): positive where the
//! part's colour is (skin for a forearm against a shirt, trousers for a
//! thigh), negative where another part's is, 0 before the part has
//! [`ColourModel::MIN_SAMPLES`] samples or while fewer than two parts
//! have. Two parts of one colour (a shirt's sleeve and its torso) score
//! alike: colour cannot tell them apart, only the silhouette can. Counts
//! are halved when a part's total passes [`ColourModel::CAP`], so the
//! model follows slow changes of light. Integer only; every buffer is allocated in
//! [`ColourModel::new`].

use crate::pipeline::background::quant;
use crate::pipeline::image::Plane;
use crate::pipeline::parts::{Pt, COORD_ONE};

/// Part types modelled ([`crate::pipeline::parts::PartType::ALL`] order).
pub const CLASSES: usize = 6;
/// Colour bins (4 bits per channel), binned as the foreground's colour
/// histograms are.
pub const BINS: usize = crate::pipeline::background::BINS;

/// Colour histograms per part type; see the module doc.
#[derive(Debug, Clone)]
pub struct ColourModel {
    counts: Vec<u32>,
    totals: [u32; CLASSES],
}

impl Default for ColourModel {
    fn default() -> Self {
        Self::new()
    }
}

impl ColourModel {
    /// Samples a part needs before it is scored.
    pub const MIN_SAMPLES: u32 = 64;
    /// A part's counts are halved when its total passes this.
    pub const CAP: u32 = 4096;

    /// An empty model.
    pub fn new() -> Self {
        Self {
            counts: vec![0; CLASSES * BINS],
            totals: [0; CLASSES],
        }
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        self.counts.capacity() * 4
    }

    /// Forgets everything (a new clip).
    pub fn clear(&mut self) {
        self.counts.fill(0);
        self.totals = [0; CLASSES];
    }

    /// Samples seen of part `class` (after halving).
    pub fn samples(&self, class: usize) -> u32 {
        self.totals.get(class).copied().unwrap_or(0)
    }

    /// Adds the colours of `n` points evenly spread over the middle 80 %
    /// of the segment `a → b` (Q4) of `rgb` to part `class`.
    pub fn learn(&mut self, class: usize, rgb: &Plane, a: Pt, b: Pt, n: usize) {
        if class >= CLASSES || rgb.channels() != 3 || n == 0 {
            return;
        }
        let (w, h) = (rgb.width(), rgb.height());
        let data = rgb.data();
        let n64 = i64::try_from(n).unwrap_or(1);
        for i in 0..n64 {
            // t = 0.1 + 0.8 (i + ½) / n, in 1/(20 n).
            let num = 2 * n64 + 16 * i + 8;
            let den = 20 * n64;
            let x = i64::from(a.x) + (i64::from(b.x) - i64::from(a.x)) * num / den;
            let y = i64::from(a.y) + (i64::from(b.y) - i64::from(a.y)) * num / den;
            let one = i64::from(COORD_ONE);
            let (Ok(px), Ok(py)) = (
                usize::try_from((x + one / 2).div_euclid(one)),
                usize::try_from((y + one / 2).div_euclid(one)),
            ) else {
                continue;
            };
            if px >= w || py >= h {
                continue;
            }
            let o = 3 * (py * w + px);
            let c = quant(data[o], data[o + 1], data[o + 2]);
            self.counts[class * BINS + c] += 1;
            self.totals[class] += 1;
        }
        if self.totals[class] > Self::CAP {
            let row = &mut self.counts[class * BINS..(class + 1) * BINS];
            let mut t = 0;
            for v in row {
                *v /= 2;
                t += *v;
            }
            self.totals[class] = t;
        }
    }

    /// Writes the score of every bin for every part into `table`
    /// (`CLASSES × BINS`, part-major), Q8 in `(−256, 256)`; 0 for parts not
    /// yet learned, and for every part while fewer than two are.
    pub fn scores(&self, table: &mut [i16]) {
        table.fill(0);
        let mut ready = [0usize; CLASSES];
        let mut nr = 0;
        for k in 0..CLASSES {
            if self.totals[k] >= Self::MIN_SAMPLES {
                ready[nr] = k;
                nr += 1;
            }
        }
        let ready = &ready[..nr];
        if nr < 2 || table.len() < CLASSES * BINS {
            return;
        }
        let nr = nr as u64;
        for c in 0..BINS {
            // Likelihoods in Q24.
            let p = |k: usize| {
                ((u64::from(self.counts[k * BINS + c]) + 1) << 24)
                    / (u64::from(self.totals[k]) + BINS as u64)
            };
            let m = ready.iter().map(|&k| p(k)).sum::<u64>() / nr;
            for &k in ready {
                let pk = p(k);
                let s = (i64::try_from(pk).unwrap_or(i64::MAX) - i64::try_from(m).unwrap_or(0))
                    * 256
                    / i64::try_from(pk + m).unwrap_or(i64::MAX).max(1);
                table[k * BINS + c] = i16::try_from(s.clamp(-255, 255)).unwrap_or(0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 20×10 image: left half red, right half skin.
    fn two_colours() -> Plane {
        let mut p = Plane::new(20, 10, 3);
        let d = p.data_mut();
        for y in 0..10 {
            for x in 0..20 {
                let c = if x < 10 {
                    [200, 30, 30]
                } else {
                    [220, 170, 140]
                };
                d[3 * (y * 20 + x)..3 * (y * 20 + x) + 3].copy_from_slice(&c);
            }
        }
        p
    }

    #[test]
    fn a_part_scores_its_own_colour_up_and_the_others_down() {
        let img = two_colours();
        let mut m = ColourModel::new();
        let mut table = vec![0i16; CLASSES * BINS];
        // Torso (1) learned on the red half, lower arm (3) on the skin half.
        for _ in 0..10 {
            m.learn(1, &img, Pt::px(2, 2), Pt::px(2, 8), 8);
            m.learn(3, &img, Pt::px(15, 2), Pt::px(15, 8), 8);
        }
        m.scores(&mut table);
        let red = quant(200, 30, 30);
        let skin = quant(220, 170, 140);
        // Two parts learned: a colour only one shows is twice as likely for
        // it as for the person, (2 − 1) / (2 + 1) = a third of 256.
        assert!(
            (80..=86).contains(&table[BINS + red]),
            "{}",
            table[BINS + red]
        );
        assert!(table[3 * BINS + red] < -200);
        assert!((80..=86).contains(&table[3 * BINS + skin]));
        assert!(table[BINS + skin] < -200);
        // Unlearned parts score nothing.
        assert_eq!(table[red], 0);
        assert_eq!(table[5 * BINS + skin], 0);
        // An unseen colour is no part's.
        let blue = quant(0, 0, 255);
        assert_eq!(table[BINS + blue], 0);
    }

    #[test]
    fn one_learned_part_scores_nothing_and_counts_stay_capped() {
        let img = two_colours();
        let mut m = ColourModel::new();
        let mut table = vec![7i16; CLASSES * BINS];
        for _ in 0..1000 {
            m.learn(1, &img, Pt::px(2, 2), Pt::px(2, 8), 8);
        }
        assert!(m.samples(1) <= ColourModel::CAP);
        assert!(m.samples(1) >= ColourModel::CAP / 2);
        m.scores(&mut table);
        assert!(table.iter().all(|&v| v == 0));
        // Points off the image are skipped, not clamped.
        m.learn(2, &img, Pt::px(-30, -30), Pt::px(-20, -20), 8);
        assert_eq!(m.samples(2), 0);
    }
}
