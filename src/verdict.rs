//! Judging a requirement from the evidence: a limit on a quantity, the nominal design's
//! value, the local picture (the first-order ±3σ band and the worst cases) and a Monte
//! Carlo yield with its interval. The step review, the frequency review and the baseline
//! comparison all judge by this one rule.
//!
//! **Verdict** of a requirement (a limit on m at this condition), from the evidence: the
//! yield Y (the fraction of the N drawn samples that meet the limit; a sample whose solve
//! failed, or whose metric has no value, counts as missing it) and its 95% Wilson interval
//! [Y_lo, Y_hi], against the target yield Y* (`[monte-carlo] target_yield`, default
//! 99.73%, the mass of ±3σ of a normal):
//! - *fail*: the nominal design misses it;
//! - *at risk*: the nominal meets it, but the first-order band nominal ± 3σ or a worst case
//!   crosses the limit (or a worst case cannot be solved), or the samples show the yield
//!   short of the target (Y_hi < Y*);
//! - *pass*: none of that, and the samples show the target reached (Y_lo ≥ Y*);
//! - *undecided*: none of that, and the interval holds the target (Y_lo < Y* ≤ Y_hi): the
//!   samples cannot tell pass from at risk. [`samples_to_decide`] says how many samples
//!   would, were the observed rate the true one (1419 for 100% against 99.73%).
//!

use crate::stats::samples_to_decide;

/// A limit on one metric: a minimum, a maximum or both.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Limit {
    /// Lowest acceptable value, in the metric's unit.
    pub min: Option<f64>,
    /// Highest acceptable value, in the metric's unit.
    pub max: Option<f64>,
}

impl Limit {
    /// Whether `value` meets the limit (NaN never does).
    pub fn accepts(&self, value: f64) -> bool {
        !value.is_nan()
            && self.min.is_none_or(|lo| value >= lo)
            && self.max.is_none_or(|hi| value <= hi)
    }

    /// Whether the limit constrains anything.
    pub fn is_set(&self) -> bool {
        self.min.is_some() || self.max.is_some()
    }
}

/// The default target yield (`[monte-carlo] target_yield`): 99.73%, the mass of ±3σ of a
/// normal. A requirement passes only where the yield's 95% lower bound reaches it.
pub const YIELD_AT_RISK: f64 = 0.9973;

/// A requirement's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Met by the nominal design and, with margin, by the built ones.
    Pass,
    /// Met by the nominal design, but not by enough of the built ones.
    AtRisk,
    /// Met by the nominal design and every local check, but the samples are too few to
    /// say whether the yield reaches the target (its interval holds it).
    Undecided,
    /// Missed by the nominal design.
    Fail,
    /// No limit on this metric: reported, not judged.
    NotJudged,
}

impl Verdict {
    /// As the `verdict` column writes it.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Pass => "pass",
            Verdict::AtRisk => "at risk",
            Verdict::Undecided => "undecided",
            Verdict::Fail => "fail",
            Verdict::NotJudged => "",
        }
    }

    /// How bad it is: fail 4, at risk 3, undecided 2, pass 1, not judged 0.
    pub fn severity(self) -> u8 {
        match self {
            Verdict::Fail => 4,
            Verdict::AtRisk => 3,
            Verdict::Undecided => 2,
            Verdict::Pass => 1,
            Verdict::NotJudged => 0,
        }
    }
}

/// How many Monte Carlo samples one metric's statistics stand on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SampleCounts {
    /// Samples with a value of the metric: those the summary is of.
    pub used: usize,
    /// Samples whose solve failed (a drawn value outside the physical range, an end stop,
    /// the integrator giving up).
    pub failed: usize,
    /// Samples solved whose metric has no value (never reaching 90%, say).
    pub no_value: usize,
}

impl SampleCounts {
    /// The counts of one metric's `values` over the solved samples, `failed` others.
    pub fn of(values: impl IntoIterator<Item = f64>, failed: usize) -> Self {
        let (mut used, mut no_value) = (0, 0);
        for v in values {
            if v.is_finite() {
                used += 1
            } else {
                no_value += 1
            }
        }
        Self {
            used,
            failed,
            no_value,
        }
    }

    /// Every drawn sample.
    pub fn drawn(&self) -> usize {
        self.used + self.failed + self.no_value
    }
}

pub(crate) fn margin(limit: &Limit, value: f64) -> f64 {
    let above = limit.min.map(|lo| value - lo);
    let below = limit.max.map(|hi| hi - value);
    match (above, below) {
        (Some(a), Some(b)) => a.min(b),
        (Some(m), None) | (None, Some(m)) => m,
        (None, None) => f64::NAN,
    }
}

/// The local evidence about a requirement: the first-order σ and the worst cases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Local {
    /// First-order σ (NaN where there is none).
    pub sigma: f64,
    /// The worst cases (low, high), NaN where there are none.
    pub worst: (f64, f64),
    /// Whether a worst-case vertex could not be solved.
    pub worst_failed: bool,
}

impl Local {
    /// No worst cases (the frequency review's), only a first-order σ.
    pub fn first_order(sigma: f64) -> Self {
        Self {
            sigma,
            worst: (f64::NAN, f64::NAN),
            worst_failed: false,
        }
    }
}

/// A requirement judged by [`judge`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Judged {
    /// The yield and its 95% Wilson interval (`None` without a limit).
    pub yield_mc: Option<(f64, f64, f64)>,
    /// The verdict.
    pub verdict: Verdict,
    /// For an undecided verdict, the samples that would decide it at the observed rate.
    pub samples_to_decide: Option<usize>,
}

/// Judges `limit` on a quantity whose nominal value is `nominal`: the yield is the fraction
/// of the `drawn` samples whose `values` meet the limit (a sample missing from `values`, or
/// NaN there, misses it), then the module's rule against `target`.
pub(crate) fn judge(
    limit: &Limit,
    nominal: f64,
    local: &Local,
    values: impl IntoIterator<Item = f64>,
    drawn: usize,
    target: f64,
) -> Judged {
    let yield_mc = limit.is_set().then(|| {
        let met = values.into_iter().filter(|v| limit.accepts(*v)).count();
        crate::stats::yield_of(met, drawn)
    });
    let verdict = verdict(limit, nominal, local, yield_mc, target);
    Judged {
        yield_mc,
        verdict,
        samples_to_decide: decide_at(verdict, yield_mc, target),
    }
}

/// The verdict of the module's rule from the nominal value, the local evidence and the
/// yield (rate, 95% lower and upper bound) against the target yield.
fn verdict(
    limit: &Limit,
    nominal: f64,
    local: &Local,
    yield_mc: Option<(f64, f64, f64)>,
    target: f64,
) -> Verdict {
    if !limit.is_set() {
        return Verdict::NotJudged;
    }
    if !limit.accepts(nominal) {
        return Verdict::Fail;
    }
    let sigma = local.sigma;
    let band_crosses = sigma.is_finite()
        && !(limit.accepts(nominal - 3.0 * sigma) && limit.accepts(nominal + 3.0 * sigma));
    let (low, high) = local.worst;
    let worst_crosses = local.worst_failed
        || [low, high]
            .iter()
            .any(|v| v.is_finite() && !limit.accepts(*v));
    match yield_mc {
        _ if band_crosses || worst_crosses => Verdict::AtRisk,
        Some((_, _, hi)) if hi < target => Verdict::AtRisk,
        Some((_, lo, _)) if lo >= target => Verdict::Pass,
        _ => Verdict::Undecided,
    }
}

/// How many samples would decide an undecided verdict at the observed yield.
fn decide_at(verdict: Verdict, yield_mc: Option<(f64, f64, f64)>, target: f64) -> Option<usize> {
    match (verdict, yield_mc) {
        (Verdict::Undecided, Some((rate, _, _))) => samples_to_decide(rate, target),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::yield_of;

    fn limit(min: Option<f64>, max: Option<f64>) -> Limit {
        Limit { min, max }
    }

    fn local(sigma: f64, worst: (f64, f64)) -> Local {
        Local {
            sigma,
            worst,
            worst_failed: false,
        }
    }

    /// The yield of `met` of `n` samples with its Wilson interval.
    fn of(met: usize, n: usize) -> Option<(f64, f64, f64)> {
        Some(yield_of(met, n))
    }

    /// A limit just above and just below the nominal value: pass with margin, at risk when
    /// the band crosses, fail when the nominal misses.
    #[test]
    fn verdict_and_margin_of_limits_about_the_nominal() {
        let t = YIELD_AT_RISK;
        let l = limit(None, Some(100.0));
        let y = of(10_000, 10_000);
        let clear = local(1.0, (88.0, 92.0));
        assert_eq!(verdict(&l, 90.0, &clear, y, t), Verdict::Pass);
        assert_eq!(margin(&l, 90.0), 10.0);
        // 3σ crosses
        assert_eq!(
            verdict(&l, 99.0, &local(1.0, (98.5, 99.5)), y, t),
            Verdict::AtRisk
        );
        // worst case crosses
        assert_eq!(
            verdict(&l, 99.0, &local(0.1, (98.0, 100.5)), y, t),
            Verdict::AtRisk
        );
        // a worst case that could not be solved
        let unsolved = Local {
            worst_failed: true,
            ..local(0.1, (98.0, f64::NAN))
        };
        assert_eq!(verdict(&l, 90.0, &unsolved, y, t), Verdict::AtRisk);
        // yield shown too low
        assert_eq!(
            verdict(&l, 90.0, &clear, of(9900, 10_000), t),
            Verdict::AtRisk
        );
        // the nominal misses
        assert_eq!(
            verdict(&l, 100.5, &local(0.1, (100.4, 100.6)), y, t),
            Verdict::Fail
        );
        assert!(margin(&l, 100.5) < 0.0);
        // a minimum
        let l = limit(Some(0.0), None);
        assert_eq!(
            verdict(&l, -1.0, &local(0.1, (-1.1, -0.9)), y, t),
            Verdict::Fail
        );
        assert_eq!(margin(&l, 2.0), 2.0);
        assert_eq!(
            verdict(&limit(None, None), 1.0, &local(0.1, (0.9, 1.1)), None, t),
            Verdict::NotJudged
        );
    }

    /// Each boundary of the yield rule: every sample inside the limit passes from 1419
    /// samples on (the Wilson lower bound n/(n + z²) reaches 99.73% there) and is undecided
    /// below, naming 1419; a yield whose upper bound falls below the target is at risk, one
    /// whose interval holds it undecided; a stricter target moves the boundary.
    #[test]
    fn verdict_at_each_yield_boundary() {
        let t = YIELD_AT_RISK;
        let l = limit(None, Some(100.0));
        let clear = local(1.0, (88.0, 92.0));
        let judge = |y, t| verdict(&l, 90.0, &clear, y, t);
        assert_eq!(judge(of(1419, 1419), t), Verdict::Pass);
        assert_eq!(judge(of(1418, 1418), t), Verdict::Undecided);
        assert_eq!(judge(of(256, 256), t), Verdict::Undecided);
        assert_eq!(judge(of(64, 64), t), Verdict::Undecided);
        assert_eq!(decide_at(Verdict::Undecided, of(64, 64), t), Some(1419));
        assert_eq!(decide_at(Verdict::Pass, of(1419, 1419), t), None);
        // below the target: 99.6% is shown short by 10⁴ samples, not by 10³
        assert_eq!(judge(of(9960, 10_000), t), Verdict::AtRisk);
        assert_eq!(judge(of(996, 1000), t), Verdict::Undecided);
        let n = decide_at(Verdict::Undecided, of(996, 1000), t).unwrap();
        assert!((1000..=10_000).contains(&n), "{n}");
        assert_eq!(judge(of(0, 64), t), Verdict::AtRisk);
        // the upper bound exactly at the boundary: hi < target is at risk, hi ≥ undecided
        let just = |hi: f64| Some((0.99, 0.98, hi));
        assert_eq!(judge(just(t - 1e-12), t), Verdict::AtRisk);
        assert_eq!(judge(just(t), t), Verdict::Undecided);
        let lo_at = |lo: f64| Some((0.999, lo, 1.0));
        assert_eq!(judge(lo_at(t), t), Verdict::Pass);
        assert_eq!(judge(lo_at(t - 1e-12), t), Verdict::Undecided);
        // a target of 99% passes 10⁴ of 10⁴ and 9950 of 10⁴, 99.73% the first only
        assert_eq!(judge(of(9950, 10_000), 0.99), Verdict::Pass);
        assert_eq!(judge(of(9950, 10_000), t), Verdict::AtRisk);
    }
}
