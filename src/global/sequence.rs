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

/// The standard normal quantile Φ⁻¹(p) for p in (0, 1): Acklam's rational approximation
/// (relative error 1.2e-9) and one Halley step on Φ(x) = ½ erfc(−x/√2), which brings it
/// to the double's precision.
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const LOW: f64 = 0.024_25;
    if !(p > 0.0 && p < 1.0) {
        return if p == 0.0 {
            f64::NEG_INFINITY
        } else if p == 1.0 {
            f64::INFINITY
        } else {
            f64::NAN
        };
    }
    let tail = |q: f64| {
        let q = (-2.0 * q.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    let x = if p < LOW {
        tail(p)
    } else if p <= 1.0 - LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -tail(1.0 - p)
    };
    let e = 0.5 * libm::erfc(-x / std::f64::consts::SQRT_2) - p;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (0.5 * x * x).exp();
    x - u / (1.0 + 0.5 * x * u)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_inverts_the_normal_cdf() {
        // Φ⁻¹(0.975) and Φ⁻¹(Φ(1)), Φ(−3) from tables (Abramowitz & Stegun 26.2)
        assert!((normal_quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-14);
        assert!((normal_quantile(0.841_344_746_068_542_9) - 1.0).abs() < 1e-14);
        assert!((normal_quantile(1.349_898_031_630_094_6e-3) + 3.0).abs() < 1e-13);
        for k in 1..1000 {
            let p = k as f64 / 1000.0;
            let x = normal_quantile(p);
            let back = 0.5 * libm::erfc(-x / std::f64::consts::SQRT_2);
            assert!((back - p).abs() < 2e-16 * p.max(1e-3) * 10.0, "p = {p}");
            assert!(
                (normal_quantile(1.0 - p) + x).abs() < 1e-14,
                "symmetry at p = {p}"
            );
        }
        assert!(normal_quantile(2.0).is_nan());
    }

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
