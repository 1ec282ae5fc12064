//! The quasi-random points of the Saltelli design: an Owen-scrambled Sobol sequence
//! (Burley 2020, *Practical Hash-based Owen Scrambling*, JCGT 9(4), with the Joe–Kuo
//! direction numbers of the `sobol_burley` crate), and the normal quantile that maps its
//! coordinates onto normal tolerances.
//!
//! A point is defined by (seed, index, dimension) alone, so any slice of a design can be
//! computed anywhere. Power-of-two prefixes of the shuffled sequence keep the Sobol
//! stratification (Burley, §4), which is why the base sample count is a power of two.

use sobol_burley::parts::{hash, owen_scramble_rev, sobol_rev};

/// Most base samples: the direction numbers have 16 bits.
pub const MAX_POINTS: usize = 1 << 16;

/// Most dimensions of a point.
pub const MAX_DIMENSIONS: usize = sobol_burley::NUM_DIMENSIONS as usize;

/// An Owen-scrambled, shuffled Sobol sequence; two seeds give statistically independent
/// sequences.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScrambledSobol {
    seed: u32,
}

impl ScrambledSobol {
    /// The sequence of `seed` (all 64 bits count).
    pub fn new(seed: u64) -> Self {
        Self {
            seed: (seed as u32) ^ hash((seed >> 32) as u32),
        }
    }

    /// Coordinate `dimension` of point `index` (index < [`MAX_POINTS`], dimension <
    /// [`MAX_DIMENSIONS`]), in (0, 1): the 32-bit scrambled value and half of its last
    /// bit, so that neither 0 nor 1 occurs (the normal quantile is finite everywhere).
    pub fn coordinate(&self, index: usize, dimension: usize) -> f64 {
        debug_assert!(index < MAX_POINTS && dimension < MAX_DIMENSIONS);
        let (index, dimension) = (index as u32, dimension as u32);
        // the index shuffled by the seed, then the dimension's own Owen scramble
        // (sobol_burley::sample, kept in 32 bits instead of rounded to f32)
        let shuffled = owen_scramble_rev(index.reverse_bits(), hash(self.seed ^ 0x79c6_8e4a));
        let sobol = sobol_rev(shuffled, dimension);
        let scramble = {
            let seed = self.seed.wrapping_mul(0x9c8f_2d3b);
            let set = dimension >> 2;
            let lane = [0x912f_69ba, 0x174f_18ab, 0x691e_72ca, 0xb40c_c1b8];
            set ^ seed ^ lane[dimension as usize & 0b11]
        };
        let bits = owen_scramble_rev(sobol, hash(scramble)).reverse_bits();
        (f64::from(bits) + 0.5) / 4_294_967_296.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_power_of_two_prefix_is_stratified() {
        // a (0, m, s)-net in base 2: every dimension of the first 2^m points has exactly one
        // point in each interval [i/2^m, (i+1)/2^m)
        let seq = ScrambledSobol::new(7);
        for m in [4, 8, 10] {
            let n = 1usize << m;
            for d in [0, 1, 17, 45] {
                let mut hit = vec![false; n];
                for i in 0..n {
                    let u = seq.coordinate(i, d);
                    assert!(u > 0.0 && u < 1.0);
                    let cell = (u * n as f64) as usize;
                    assert!(!hit[cell], "two points in one cell: m = {m}, d = {d}");
                    hit[cell] = true;
                }
            }
        }
        assert_ne!(
            seq.coordinate(3, 2),
            ScrambledSobol::new(8).coordinate(3, 2)
        );
    }
}
