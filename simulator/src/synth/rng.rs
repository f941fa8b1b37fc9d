//! A tiny deterministic PRNG (SplitMix64) and hash-based value noise.
//!
//! Everything random in a synthetic clip comes from here, seeded from
//! `SynthOptions::seed`, so the same options give the same bytes on every run
//! and machine (no clock, no thread randomness, no hash-map iteration).

/// SplitMix64 (Steele, Lea & Flood 2014): one `u64` of state, full period.
#[derive(Debug, Clone)]
pub(crate) struct SplitMix64(u64);

pub(crate) use kinogram::pipeline::rng::{mix, GOLDEN};

impl SplitMix64 {
    /// A generator started at `seed`.
    pub(crate) fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// A generator for stream `stream` of `seed` (independent sub-streams).
    pub(crate) fn stream(seed: u64, stream: u64) -> Self {
        let mut g = Self::new(seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03));
        g.next_u64();
        g
    }

    /// The next 64 random bits.
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GOLDEN);
        mix(self.0)
    }

    /// Uniform in `[0, 1)`.
    pub(crate) fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[lo, hi)`.
    pub(crate) fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform integer in `0..n` (`n > 0`).
    pub(crate) fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }

    /// A fair coin.
    pub(crate) fn coin(&mut self) -> bool {
        self.next_u64() >> 63 == 1
    }

    /// Approximately standard normal: the Irwin–Hall sum of four 16-bit
    /// uniforms, centred and scaled to unit variance (tails end at ±3.46).
    pub(crate) fn normal_fast(&mut self) -> f32 {
        let v = self.next_u64();
        let s = (v & 0xFFFF) + ((v >> 16) & 0xFFFF) + ((v >> 32) & 0xFFFF) + (v >> 48);
        // Mean 2 * 65535, variance 4 * 65536^2 / 12.
        (s as f32 - 131_070.0) * (1.732_050_8 / 65_536.0)
    }
}

/// A hash of a lattice point, uniform in `[0, 1)`.
pub(crate) fn hash01(seed: u64, x: i64, y: i64) -> f64 {
    let h = mix(seed ^ mix((x as u64).wrapping_mul(GOLDEN) ^ (y as u64).wrapping_add(0x5851_F42D)));
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Smooth value noise in `[-1, 1]` with lattice spacing `cell` (pixels).
pub(crate) fn value_noise(seed: u64, x: f64, y: f64, cell: f64) -> f64 {
    let (u, v) = (x / cell, y / cell);
    let (iu, iv) = (u.floor(), v.floor());
    let (fu, fv) = (u - iu, v - iv);
    let (su, sv) = (fu * fu * (3.0 - 2.0 * fu), fv * fv * (3.0 - 2.0 * fv));
    let (i, j) = (iu as i64, iv as i64);
    let a = hash01(seed, i, j);
    let b = hash01(seed, i + 1, j);
    let c = hash01(seed, i, j + 1);
    let d = hash01(seed, i + 1, j + 1);
    let top = a + (b - a) * su;
    let bottom = c + (d - c) * su;
    2.0 * (top + (bottom - top) * sv) - 1.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_is_reproducible_and_spread() {
        let mut a = SplitMix64::new(7);
        let mut b = SplitMix64::new(7);
        let xs: Vec<u64> = (0..8).map(|_| a.next_u64()).collect();
        let ys: Vec<u64> = (0..8).map(|_| b.next_u64()).collect();
        assert_eq!(xs, ys);
        let mut g = SplitMix64::new(1);
        let n = 20_000;
        let (mut sum, mut sq) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let v = f64::from(g.normal_fast());
            sum += v;
            sq += v * v;
        }
        let mean = sum / f64::from(n);
        let var = sq / f64::from(n) - mean * mean;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }

    #[test]
    fn value_noise_is_bounded() {
        for i in 0..500 {
            let v = value_noise(3, f64::from(i) * 0.37, f64::from(i) * 1.3, 5.0);
            assert!((-1.0..=1.0).contains(&v));
        }
    }
}
