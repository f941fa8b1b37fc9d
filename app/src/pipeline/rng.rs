//! SplitMix64 (Steele, Lea & Flood 2014), the project's one deterministic
//! generator: the streamline seeds of §2.1, the trajectory seed points of
//! §2.2.2, and the simulator's scenes and random test instances. One `u64`
//! of state, integer only, so a seed gives the same numbers on every
//! machine.

/// The SplitMix64 increment (the golden ratio in 64-bit fixed point).
pub const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// The SplitMix64 output function: a strong 64-bit mixer (also a hash).
pub const fn mix(x: u64) -> u64 {
    let mut z = x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The generator.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator started at `seed`.
    pub const fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GOLDEN);
        mix(self.0)
    }

    /// Uniform in `0..n` (`0` for `n = 0`), from the high 32 bits by
    /// multiply-shift.
    pub fn below(&mut self, n: u32) -> u32 {
        let r = (self.next_u64() >> 32) * u64::from(n);
        u32::try_from(r >> 32).unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_stream_of_seed_zero() {
        // The first outputs of SplitMix64 from state 0, as published with
        // the algorithm (and in Vigna's reference C code).
        let mut g = SplitMix64::new(0);
        assert_eq!(g.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(g.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(g.next_u64(), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn below_stays_in_range() {
        let mut g = SplitMix64::new(9);
        assert_eq!(g.below(0), 0);
        let mut seen = [false; 7];
        for _ in 0..1000 {
            let v = g.below(7);
            assert!(v < 7);
            seen[usize::try_from(v).unwrap_or(0)] = true;
        }
        assert!(seen.iter().all(|&s| s));
    }
}
