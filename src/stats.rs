//! The statistics every analysis shares: summaries of samples (moments, percentiles, the
//! χ² interval of σ), proportions (Wilson's interval, the samples that would decide a
//! yield), the normal quantile, and first-order variance propagation,
//! $$σ_m^2 = \sum_j (g_j σ_j)^2,$$
//! g_j = ∂m/∂α_j, written once for the review, the global indices and the frequency
//! response.

/// Mean, standard deviation (n − 1) and the 1st and 99th percentiles of a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// How many finite values the summary is of.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Standard deviation with Bessel's correction.
    pub sigma: f64,
    /// 1st percentile (linear between order statistics, numpy's default).
    pub p01: f64,
    /// 99th percentile.
    pub p99: f64,
}

impl Summary {
    /// The summary of the finite entries of `values` (NaN fields for fewer than two).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        let n = v.len();
        if n < 2 {
            let only = v.first().copied().unwrap_or(f64::NAN);
            return Self {
                n,
                mean: only,
                sigma: f64::NAN,
                p01: only,
                p99: only,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        v.sort_by(f64::total_cmp);
        Self {
            n,
            mean,
            sigma: var.sqrt(),
            p01: percentile(&v, 0.01),
            p99: percentile(&v, 0.99),
        }
    }

    /// The 95% interval of σ (χ² with n − 1 degrees of freedom, by the Wilson–Hilferty
    /// approximation, within 0.1% of the exact quantiles from n = 30 on); NaN for fewer
    /// than two values (every sample failed, or the metric exists in none).
    pub fn sigma_interval(&self) -> (f64, f64) {
        if self.n < 2 {
            return (f64::NAN, f64::NAN);
        }
        let k = (self.n - 1) as f64;
        let chi2 = |z: f64| k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3);
        (
            self.sigma * (k / chi2(Z95)).sqrt(),
            self.sigma * (k / chi2(-Z95)).sqrt(),
        )
    }

    /// The 95% interval of the mean (normal, σ/√n).
    pub fn mean_interval(&self) -> (f64, f64) {
        let half = Z95 * self.sigma / (self.n as f64).sqrt();
        (self.mean - half, self.mean + half)
    }
}

/// The two-sided 95% normal quantile.
pub const Z95: f64 = 1.959_963_984_540_054;

/// The p-quantile of sorted values, linear between order statistics at (n − 1) p.
fn percentile(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p;
    let (lo, w) = (h.floor() as usize, h - h.floor());
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + w * (sorted[hi] - sorted[lo])
}

/// The Wilson score interval (95%) of a proportion of `successes` in `n` trials.
pub fn wilson(successes: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    wilson_at(successes as f64 / n as f64, n as f64)
}

/// A yield: the fraction of `drawn` samples that `met` a limit, with its 95% Wilson
/// interval, as (rate, lower, upper).
pub fn yield_of(met: usize, drawn: usize) -> (f64, f64, f64) {
    let (lo, hi) = wilson(met, drawn);
    (met as f64 / drawn as f64, lo, hi)
}

/// Most samples [`samples_to_decide`] will name: beyond it a rate is taken as too close
/// to the target for sampling to settle (it names none).
pub const MAX_SAMPLES_TO_DECIDE: usize = 1_000_000_000;

/// How many samples would settle whether a yield reaches `target`, if the rate stayed at
/// the observed `rate`: the smallest n whose 95% Wilson interval at that rate lies wholly
/// above the target (lower bound ≥ target) or wholly below it (upper bound < target).
/// `None` where the rate equals the target or the n would exceed
/// [`MAX_SAMPLES_TO_DECIDE`].
///
/// Both bounds move monotonically towards the rate as n grows, so the n is found by
/// doubling and then bisection on the continuous n of [`wilson`]'s formula. For every sample
/// meeting the limit (rate 1) the lower bound is n/(n + z²), so
/// n = ⌈z² t / (1 − t)⌉: 1419 samples for t = 99.73%.
pub fn samples_to_decide(rate: f64, target: f64) -> Option<usize> {
    if !(rate.is_finite() && target > 0.0 && target < 1.0) || rate == target {
        return None;
    }
    let decided = |n: usize| {
        let (lo, hi) = wilson_at(rate, n as f64);
        if rate > target {
            lo >= target
        } else {
            hi < target
        }
    };
    let mut hi = 1usize;
    while !decided(hi) {
        if hi >= MAX_SAMPLES_TO_DECIDE {
            return None;
        }
        hi = (2 * hi).min(MAX_SAMPLES_TO_DECIDE);
    }
    let mut lo = hi / 2; // not decided (or 0)
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if decided(mid) { hi = mid } else { lo = mid }
    }
    Some(hi)
}

/// Wilson's 95% interval at proportion `p` of `n` trials (n real, > 0).
fn wilson_at(p: f64, n: f64) -> (f64, f64) {
    let z2 = Z95 * Z95;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / (1.0 + z2 / n);
    ((centre - half).max(0.0), (centre + half).min(1.0))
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

/// The parts (g_j σ_j)² of a first-order variance σ² = Σ_j (g_j σ_j)², in order.
pub fn variance_parts(
    gradient: impl IntoIterator<Item = f64>,
    sigma: impl IntoIterator<Item = f64>,
) -> Vec<f64> {
    gradient
        .into_iter()
        .zip(sigma)
        .map(|(g, s)| (g * s).powi(2))
        .collect()
}

/// σ = √(Σ parts) of [`variance_parts`].
pub fn sigma_of(parts: &[f64]) -> f64 {
    parts.iter().sum::<f64>().sqrt()
}

/// Each part's share of their sum.
pub fn shares_of(parts: &[f64]) -> Vec<f64> {
    let total: f64 = parts.iter().sum();
    parts.iter().map(|v| v / total).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// numpy.percentile([1..=10], [1, 99]) = 1.09, 9.91; numpy.std(ddof=1) of 1..=10 is
    /// 3.0276503540974917.
    #[test]
    fn summary_matches_numpy() {
        let s = Summary::of((1..=10).map(f64::from));
        assert_eq!(s.n, 10);
        assert!((s.mean - 5.5).abs() < 1e-15);
        assert!((s.sigma - 3.027_650_354_097_491_7).abs() < 1e-14);
        assert!((s.p01 - 1.09).abs() < 1e-12 && (s.p99 - 9.91).abs() < 1e-12);
    }

    /// Wilson's interval for 81 of 263 (Newcombe 1998, Table I, example: 0.2553-0.3662)
    /// and at the edges.
    #[test]
    fn wilson_interval_matches_newcombe() {
        let (lo, hi) = wilson(81, 263);
        assert!(
            (lo - 0.2553).abs() < 5e-5 && (hi - 0.3662).abs() < 5e-5,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson(10, 10);
        assert!(
            (hi - 1.0).abs() < 1e-15 && (lo - 0.7225).abs() < 5e-5,
            "{lo} {hi}"
        );
    }

    /// Every sample meeting the limit: the lower bound n/(n + z²) reaches 99.73% at
    /// n = z²·0.9973/0.0027 = 1418.9, so 1419 samples; 256 of 256 is not enough (98.52%).
    /// Below the target, 9960 of 10⁴ is decided already (upper bound 99.71%), 99.6% from a
    /// few hundred not yet.
    #[test]
    fn samples_to_decide_at_the_observed_rate() {
        let t = 0.9973;
        assert_eq!(samples_to_decide(1.0, t), Some(1419));
        assert!(wilson(1418, 1418).0 < t && wilson(1419, 1419).0 >= t);
        // n of n: the lower bound n/(n + z²), 98.52% at 256
        let lo = wilson(256, 256).0;
        assert!((lo - 256.0 / (256.0 + Z95 * Z95)).abs() < 1e-12 && (lo - 0.9852).abs() < 5e-5);
        let n = samples_to_decide(0.996, t).unwrap();
        assert!(n <= 10_000, "{n}");
        assert!(wilson_at(0.996, n as f64).1 < t && wilson_at(0.996, (n - 1) as f64).1 >= t);
        // closer to the target takes more: 99.9% against 99.73%
        let m = samples_to_decide(0.999, t).unwrap();
        assert!(m > 1419 && wilson_at(0.999, m as f64).0 >= t, "{m}");
        assert!(wilson_at(0.999, (m - 1) as f64).0 < t);
        assert_eq!(samples_to_decide(t, t), None);
        assert_eq!(samples_to_decide(t + 1e-12, t), None);
        assert_eq!(samples_to_decide(f64::NAN, t), None);
    }

    /// scipy.stats.chi2.ppf([0.025, 0.975], 99) = 73.361, 128.422: σ's interval for
    /// n = 100 is σ·(0.8780, 1.1617).
    #[test]
    fn sigma_interval_matches_chi_square_quantiles() {
        let s = Summary {
            n: 100,
            mean: 0.0,
            sigma: 1.0,
            p01: 0.0,
            p99: 0.0,
        };
        let (lo, hi) = s.sigma_interval();
        assert!((lo - (99.0f64 / 128.422).sqrt()).abs() < 1e-3, "{lo}");
        assert!((hi - (99.0f64 / 73.361).sqrt()).abs() < 1e-3, "{hi}");
    }

    /// A summary of no or one value (every sample failed, a metric that exists in none)
    /// has no σ interval: NaN, not a panic on n − 1.
    #[test]
    fn degenerate_summaries_have_no_sigma_interval() {
        for values in [vec![], vec![1.0], vec![f64::NAN, 2.0]] {
            let s = Summary::of(values);
            let (lo, hi) = s.sigma_interval();
            assert!(lo.is_nan() && hi.is_nan(), "n = {}", s.n);
        }
    }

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
}
