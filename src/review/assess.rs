//! One condition's review: the metrics, their first-order bands, the Monte Carlo reference,
//! the worst cases and the verdict on each requirement.
//!
//! **Worst case.** For metric m and each direction, the vertex of the tolerance box that the
//! signs of ∂m/∂α_i choose (every toleranced parameter at the edge of its band that moves m
//! that way), re-simulated. A normal band's edge is its half-width (`sigmas` σ).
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
//! **Which propagation to trust** is judged against the Monte Carlo: first order when its σ
//! is within 10% of Monte Carlo's (or inside Monte Carlo's 95% interval) and the nominal
//! lies within 10% of σ (or inside the 95% interval) of Monte Carlo's mean; else second
//! order when its σ is within 3% (or inside the interval) and its mean as close; otherwise
//! only Monte Carlo.

use super::file::{Limit, Review};
use super::metric::{Flag, Metric, SAMPLE_DT, metric_grid, metrics_of};
use super::monte_carlo;
use super::statistics::{Summary, samples_to_decide, wilson};
use super::{
    FirstOrderBands, MetricSensitivities, SecondOrderBand, first_order_bands, metric_second_order,
    metric_sensitivities, second_order_band,
};
use crate::condition::Condition;
use crate::error::Error;
use crate::model::{Model, OrificeLaw};
use crate::params::{ParamId, Params};
use crate::sensitivity::SensitivityOptions;
use crate::sensitivity::second_order::{SecondOrderOptions, second_order};
use crate::solver::{SolveOptions, solve};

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

/// Which tolerance propagation agrees with the Monte Carlo reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trust {
    /// First order's mean and σ agree with Monte Carlo's.
    FirstOrder,
    /// First order's do not, second order's do.
    SecondOrder,
    /// Only Monte Carlo (first order's σ or mean is off, or the metric has no derivative).
    MonteCarloOnly,
    /// Nothing to trust: the metric is not one of the command's ([`Flag::NotApplicable`]).
    NotApplicable,
}

impl Trust {
    /// As the tables write it.
    pub fn name(self) -> &'static str {
        match self {
            Trust::FirstOrder => "first order",
            Trust::SecondOrder => "second order",
            Trust::MonteCarloOnly => "monte carlo only",
            Trust::NotApplicable => "",
        }
    }
}

/// One metric's review at one condition.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricReview {
    /// The metric.
    pub metric: Metric,
    /// Its nominal value (its unit).
    pub nominal: f64,
    /// Why it has no derivative, if so.
    pub flag: Option<Flag>,
    /// First-order σ (NaN where flagged).
    pub sigma_first: f64,
    /// Second-order mean (NaN where flagged or without toleranced parameters).
    pub mean_second: f64,
    /// Second-order σ (NaN likewise).
    pub sigma_second: f64,
    /// The Monte Carlo samples' summary.
    pub mc: Summary,
    /// The re-simulated worst cases (low, high); NaN where flagged or where the vertex
    /// could not be solved.
    pub worst: (f64, f64),
    /// Why a worst-case vertex (low, high) could not be solved (an end stop, say): such a
    /// build within tolerance counts as crossing the limit.
    pub worst_error: [Option<String>; 2],
    /// The requirement.
    pub limit: Limit,
    /// Nominal distance to the nearest limit, positive inside (NaN without a limit).
    pub margin: f64,
    /// Fraction of the samples that meet the limit and its 95% Wilson interval (`None`
    /// without a limit), of all drawn samples: one that failed to solve, or whose metric
    /// has no value, counts as missing the limit.
    pub yield_mc: Option<(f64, f64, f64)>,
    /// What the Monte Carlo statistics of this metric are made of.
    pub counts: SampleCounts,
    /// The verdict.
    pub verdict: Verdict,
    /// For an undecided verdict, how many samples would decide it at the observed rate
    /// ([`samples_to_decide`]; `None` otherwise, or where no feasible number would).
    pub samples_to_decide: Option<usize>,
    /// Which propagation to trust.
    pub trust: Trust,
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

/// The review of one condition.
#[derive(Debug, Clone)]
pub struct ConditionReview {
    /// Table 2's condition number.
    pub number: usize,
    /// The condition.
    pub condition: Condition,
    /// The metrics, in [`Metric::ALL`]'s order.
    pub metrics: Vec<MetricReview>,
    /// The metric and trajectory sensitivities of the toleranced parameters.
    pub sensitivities: MetricSensitivities,
    /// First-order bands on the condition's grid.
    pub bands: FirstOrderBands,
    /// φ2's second-order band on the grid (`None` without toleranced parameters).
    pub second: Option<SecondOrderBand>,
    /// φ2 of the nominal design on the grid (rad).
    pub nominal_phi2: Vec<f64>,
    /// Monte Carlo's summary of φ2 at each grid time.
    pub mc_phi2: Vec<Summary>,
    /// The nominal design's model under the condition.
    pub model: Model,
    /// How many Monte Carlo samples were solved.
    pub samples: usize,
    /// The samples that failed: index and why.
    pub failed: Vec<(usize, String)>,
    /// Whether a chamber pressure goes below zero: the model has no cavitation, so the
    /// prediction there is not physical, whatever the requirements say.
    pub negative_pressure: bool,
    /// The target yield the verdicts were judged against.
    pub target_yield: f64,
    /// Why second order is missing, if a perturbed solve of it failed.
    pub second_error: Option<String>,
}

/// The tolerance whose tightening buys most for one metric: the toleranced parameter with
/// the largest share of the metric's first-order variance, and the first-order σ with its
/// half-width halved, σ √(1 − ¾ share).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tightening {
    /// The parameter.
    pub param: ParamId,
    /// Its share of σ² (0..1).
    pub share: f64,
    /// The metric's first-order σ as toleranced.
    pub sigma: f64,
    /// The same with this parameter's half-width halved.
    pub sigma_halved: f64,
}

impl ConditionReview {
    /// The review of `metric`.
    pub fn metric(&self, metric: Metric) -> &MetricReview {
        &self.metrics[metric.index()]
    }

    /// The tolerance to tighten for `metric` (`None` where it has no derivative or no
    /// toleranced parameter moves it).
    pub fn tightening(&self, metric: Metric) -> Option<Tightening> {
        let m = self.metric(metric);
        if m.flag.is_some() || m.sigma_first.is_nan() || m.sigma_first <= 0.0 {
            return None;
        }
        let share = &self.bands.share[metric.index()];
        let (j, &s) = share
            .iter()
            .enumerate()
            .filter(|(_, s)| s.is_finite())
            .max_by(|a, b| a.1.total_cmp(b.1))?;
        Some(Tightening {
            param: self.sensitivities.params[j],
            share: s,
            sigma: m.sigma_first,
            sigma_halved: m.sigma_first * (1.0 - 0.75 * s).max(0.0).sqrt(),
        })
    }
}

/// The position in `reviews` of the condition where `metric` comes closest to missing its
/// requirement, among those where it has a derivative: the worst verdict, then the
/// smallest margin in first-order σ, then the largest σ (for a metric without a limit).
/// `None` if it has a derivative at none.
pub fn critical_condition(reviews: &[ConditionReview], metric: Metric) -> Option<usize> {
    let key = |r: &ConditionReview| {
        let m = r.metric(metric);
        let sigmas = m.margin / m.sigma_first;
        (
            m.verdict.severity(),
            if sigmas.is_nan() {
                f64::INFINITY
            } else {
                sigmas
            },
            m.sigma_first,
        )
    };
    reviews
        .iter()
        .enumerate()
        .filter(|(_, r)| r.metric(metric).flag.is_none() && r.metric(metric).sigma_first > 0.0)
        .min_by(|(_, a), (_, b)| {
            let (ka, kb) = (key(a), key(b));
            kb.0.cmp(&ka.0)
                .then(ka.1.total_cmp(&kb.1))
                .then(kb.2.total_cmp(&ka.2))
        })
        .map(|(i, _)| i)
}

/// Reviews `params` under each of Table 2's conditions `numbers` (in that order), calling
/// `on_condition` as each starts and `on_sample` as each Monte Carlo sample finishes.
pub fn review_conditions(
    params: &Params,
    review: &Review,
    numbers: &[usize],
    law: OrificeLaw,
    options: &SensitivityOptions,
    on_condition: &dyn Fn(usize),
    on_sample: &(dyn Fn() + Sync),
) -> Result<Vec<ConditionReview>, Error> {
    numbers
        .iter()
        .map(|&n| {
            on_condition(n);
            review_condition(params, review, n, law, options, on_sample)
        })
        .collect()
}

/// Reviews `params` under Table 2's condition `number` (at the review's horizon) against
/// `review`, calling
/// `on_sample` as each Monte Carlo sample finishes.
pub fn review_condition(
    params: &Params,
    review: &Review,
    number: usize,
    law: OrificeLaw,
    options: &SensitivityOptions,
    on_sample: &(dyn Fn() + Sync),
) -> Result<ConditionReview, Error> {
    let condition = review.condition(number)?;
    review_under(params, review, &condition, law, options, on_sample)
}

/// Reviews `params` under any condition against `review`: a Table 2 condition with another
/// command or a load profile, say. Its number picks the review file's per-condition limits
/// (a condition without one is judged by the general requirements). The bands of φ2
/// (first order, second order at [`SecondOrderOptions::step_for`] the condition, Monte
/// Carlo) hold for any command; the metrics that do not apply to the command
/// ([`Metric::applies_to`]) are flagged and not judged.
pub fn review_under(
    params: &Params,
    review: &Review,
    condition: &Condition,
    law: OrificeLaw,
    options: &SensitivityOptions,
    on_sample: &(dyn Fn() + Sync),
) -> Result<ConditionReview, Error> {
    let number = condition.number.unwrap_or(0);
    let condition = condition.clone();
    let model = Model::new(params, &condition, law)?;
    let grid = condition.output_times();
    let toleranced = review.toleranced();
    let ms = metric_sensitivities(&model, &condition, &toleranced, &grid, options)?;
    let bands = first_order_bands(&ms, &review.sigma_si(), &grid);
    // second order is an estimate beside Monte Carlo: where its perturbed solves fail (a
    // band's edge that reaches an end stop, say) it is left out and said so, not fatal
    let none = || ([f64::NAN; Metric::COUNT], [f64::NAN; Metric::COUNT]);
    let mut second_error = None;
    let (second, (mean_second, sigma_second)) = if toleranced.is_empty() {
        (None, none())
    } else {
        let so = second_order(
            &model,
            &toleranced,
            &grid,
            &SecondOrderOptions::for_condition(&condition),
        )
        .map_err(|e| second_error = Some(format!("φ2's second-order band: {e}")))
        .ok();
        let metrics =
            metric_second_order(&model, &condition, &ms, review, options).unwrap_or_else(|e| {
                second_error.get_or_insert(format!("the metrics' second order: {e}"));
                none()
            });
        (so.map(|so| second_order_band(&so, review)), metrics)
    };
    // the samples at their own tolerance (file::SAMPLE_RTOL), suited to the statistics
    let sample_solve = SolveOptions {
        rtol: review.monte_carlo.rtol,
        ..options.solve.clone()
    };
    let mc = monte_carlo::run(
        params,
        review,
        &condition,
        law,
        (options.method, &sample_solve),
        on_sample,
    );
    let nominal_phi2: Vec<f64> = grid
        .iter()
        .map(|&t| ms.sensitivities.x[ms.index_of(t)][0])
        .collect();
    let mc_phi2 = (0..grid.len())
        .map(|k| Summary::of(mc.phi2.iter().map(|phi| phi[k])))
        .collect();
    let total = review.monte_carlo.samples;
    let mut metrics = Vec::with_capacity(Metric::COUNT);
    for metric in Metric::ALL {
        let i = metric.index();
        let reading = &ms.readings[i];
        let summary = Summary::of(mc.metrics.iter().map(|m| m[i]));
        let limit = review.limit(number, metric);
        // a vertex that cannot be solved is a result (a build within tolerance that hits an
        // end stop), not a reason to abandon the review
        let (worst, worst_error) = if reading.flag.is_some() {
            ((f64::NAN, f64::NAN), [None, None])
        } else {
            let vertex =
                |s: f64| match worst_case(params, review, &ms, metric, s, &condition, law, options)
                {
                    Ok(v) => (v, None),
                    Err(e) => (f64::NAN, Some(e.to_string())),
                };
            let ((low, e_low), (high, e_high)) = (vertex(-1.0), vertex(1.0));
            ((low, high), [e_low, e_high])
        };
        let sigma_first = bands.metric_sigma[i];
        // a limit on a metric the command does not have is shown, not judged
        let judged = if reading.flag.is_some_and(Flag::is_not_applicable) {
            Limit::default()
        } else {
            limit
        };
        let counts = SampleCounts::of(mc.metrics.iter().map(|m| m[i]), mc.failed.len());
        debug_assert_eq!(counts.drawn(), total);
        let yield_mc = judged.is_set().then(|| {
            let met = mc.metrics.iter().filter(|m| judged.accepts(m[i])).count();
            let (lo, hi) = wilson(met, total);
            (met as f64 / total as f64, lo, hi)
        });
        let margin = margin(&judged, reading.value);
        let target = review.monte_carlo.target_yield;
        let local = Local {
            sigma: sigma_first,
            worst,
            worst_failed: worst_error.iter().any(Option::is_some),
        };
        let verdict = verdict(&judged, reading.value, &local, yield_mc, target);
        let samples_to_decide = decide_at(verdict, yield_mc, target);
        let second = (mean_second[i], sigma_second[i]);
        let trust = trust(reading.flag, (reading.value, sigma_first), second, &summary);
        metrics.push(MetricReview {
            metric,
            nominal: reading.value,
            flag: reading.flag,
            sigma_first,
            mean_second: mean_second[i],
            sigma_second: sigma_second[i],
            mc: summary,
            worst,
            worst_error,
            limit,
            margin,
            yield_mc,
            counts,
            verdict,
            samples_to_decide,
            trust,
        });
    }
    let negative_pressure = ms.readings[Metric::MinPressure.index()].value < 0.0;
    Ok(ConditionReview {
        number,
        condition,
        metrics,
        sensitivities: ms,
        bands,
        second,
        nominal_phi2,
        mc_phi2,
        model,
        samples: mc.phi2.len(),
        failed: mc.failed,
        negative_pressure,
        target_yield: review.monte_carlo.target_yield,
        second_error,
    })
}

/// The metric at the vertex of the tolerance box that moves it in direction `s` (±1).
#[allow(clippy::too_many_arguments)]
fn worst_case(
    params: &Params,
    review: &Review,
    ms: &MetricSensitivities,
    metric: Metric,
    s: f64,
    condition: &Condition,
    law: OrificeLaw,
    options: &SensitivityOptions,
) -> Result<f64, Error> {
    let mut vertex = params.clone();
    for (j, id) in ms.params.iter().enumerate() {
        let g = ms.gradient[metric.index()][j];
        if let Some(t) = &review.tolerances[id.index()]
            && g != 0.0
        {
            vertex.set_unchecked(*id, params.get(*id) + s * g.signum() * t.half_width);
        }
    }
    // the edges were checked physical when the review was read
    let model = Model::new(&vertex, condition, law)?;
    let grid = metric_grid(condition, SAMPLE_DT);
    let sol = solve(
        &model,
        &model.initial_state(),
        &grid,
        options.method,
        &options.solve,
    )?;
    Ok(metrics_of(&model, condition, &sol)[metric.index()].value)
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

/// The verdict of the module's rule from the nominal value, the local evidence and the
/// yield (rate, 95% lower and upper bound) against the target yield.
pub(crate) fn verdict(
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
pub(crate) fn decide_at(
    verdict: Verdict,
    yield_mc: Option<(f64, f64, f64)>,
    target: f64,
) -> Option<usize> {
    match (verdict, yield_mc) {
        (Verdict::Undecided, Some((rate, _, _))) => samples_to_decide(rate, target),
        _ => None,
    }
}

fn trust(
    flag: Option<Flag>,
    (nominal, sigma): (f64, f64),
    (mean2, sigma2): (f64, f64),
    mc: &Summary,
) -> Trust {
    if flag.is_some_and(Flag::is_not_applicable) {
        return Trust::NotApplicable;
    }
    if flag.is_some() || mc.n < 30 {
        return Trust::MonteCarloOnly;
    }
    let (slo, shi) = mc.sigma_interval();
    let (mlo, mhi) = mc.mean_interval();
    let agrees = |mean: f64, s: f64, within: f64| {
        let sigma_ok = (s - mc.sigma).abs() <= within * mc.sigma || (slo..=shi).contains(&s);
        let mean_ok = (mean - mc.mean).abs() <= 0.1 * mc.sigma || (mlo..=mhi).contains(&mean);
        s.is_finite() && sigma_ok && mean_ok
    };
    if agrees(nominal, sigma, 0.1) {
        Trust::FirstOrder
    } else if agrees(mean2, sigma2, 0.03) {
        Trust::SecondOrder
    } else {
        Trust::MonteCarloOnly
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let (lo, hi) = wilson(met, n);
        Some((met as f64 / n as f64, lo, hi))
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
