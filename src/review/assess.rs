//! One condition's review: the metrics, their first-order bands, the Monte Carlo reference,
//! the worst cases and the verdict on each requirement.
//!
//! **Worst case.** For metric m and each direction, the vertex of the tolerance box that the
//! signs of ∂m/∂α_i choose (every toleranced parameter at the edge of its band that moves m
//! that way), re-simulated. A normal band's edge is its half-width (`sigmas` σ); a
//! calibrated block's is the point of its 3σ ellipsoid that moves m most
//! ([`crate::calibrated::Block::extreme`]).
//!
//! **Verdict** of each requirement: [`crate::verdict`]'s rule from the evidence below.
//!
//! **Which propagation to trust** is judged against the Monte Carlo: first order when its σ
//! is within 10% of Monte Carlo's (or inside Monte Carlo's 95% interval) and the nominal
//! lies within 10% of σ (or inside the 95% interval) of Monte Carlo's mean; else second
//! order when its σ is within 3% (or inside the interval) and its mean as close; otherwise
//! only Monte Carlo.

use super::Requirements;
use super::raw::RawSamples;
use super::{
    FirstOrderBands, MetricSensitivities, SecondOrderBand, first_order_bands, metric_second_order,
    metric_sensitivities, second_order_band,
};
use crate::calibrated::Block;
use crate::condition::Condition;
use crate::error::Error;
use crate::metrics::{Flag, Metric, metrics_on_steps};
use crate::model::{Model, OrificeLaw};
use crate::params::{ParamId, Params};
use crate::sampling::{self as monte_carlo, Samples, Spread, solve_sample};
use crate::sensitivity::SensitivityOptions;
use crate::sensitivity::second_order::{SecondOrderOptions, second_order};
use crate::shard::{Shard, fingerprint_of};
use crate::solver::{Method, SolveOptions};
use crate::stats::Summary;
use crate::verdict::{Judged, Limit, Local, SampleCounts, Verdict, judge, margin};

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
    /// ([`crate::stats::samples_to_decide`]; `None` otherwise, or where no feasible number
    /// would).
    pub samples_to_decide: Option<usize>,
    /// Which propagation to trust.
    pub trust: Trust,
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
    /// The calibrated block the review drew from, if any.
    pub calibration: Option<crate::calibrated::Calibrated>,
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

/// Where [`Plan::under`]'s Monte Carlo samples come from: given the nominal design, the
/// condition and the samples' solver.
type SamplesOf<'a> = dyn Fn(&Params, &Condition, (Method, &SolveOptions)) -> Samples + 'a;

/// What a step review of one design is run on (as [`crate::global::Plan`] is for the
/// global analysis).
#[derive(Debug, Clone, Copy)]
pub struct Plan<'a> {
    /// The design.
    pub params: &'a Params,
    /// Its tolerances, the Monte Carlo settings and the horizon.
    pub spread: &'a Spread,
    /// The limits the metrics are judged by.
    pub requirements: &'a Requirements,
    /// The orifice law.
    pub law: OrificeLaw,
    /// The method and tolerances of the nominal and worst-case solves (the samples' at the
    /// spread's `rtol`).
    pub options: &'a SensitivityOptions,
}

impl Plan<'_> {
    /// Reviews the design under each of Table 2's conditions `numbers` ([`Plan::under_each`]),
    /// calling `on_condition` with a condition's number as it starts.
    pub fn conditions(
        &self,
        numbers: &[usize],
        on_condition: &(dyn Fn(usize) + Sync),
        on_sample: &(dyn Fn() + Sync),
    ) -> Result<Vec<ConditionReview>, Error> {
        let conditions = numbers
            .iter()
            .map(|&n| self.spread.condition(n))
            .collect::<Result<Vec<_>, _>>()?;
        self.under_each(&conditions, &|i| on_condition(numbers[i]), on_sample)
            .into_iter()
            .collect()
    }

    /// Reviews the design under each of `conditions`, several side by side on rayon's
    /// threads, so that one condition's solves outside the Monte Carlo (the nominal, the
    /// sensitivities, the second order and the worst cases, one thread each) overlap
    /// another's samples: as many at a time as their samples fit in
    /// [`crate::sampling::KEPT_BYTES`] together ([`Spread::conditions_at_once`]; all nine
    /// at 10⁴ samples, one at a time near the largest runs). Each review, or error, is the
    /// condition's alone, to the bit, in the order of `conditions`. `on_condition` is told
    /// a condition's index in `conditions` as it starts, `on_sample` each Monte Carlo
    /// sample as it finishes.
    pub fn under_each(
        &self,
        conditions: &[Condition],
        on_condition: &(dyn Fn(usize) + Sync),
        on_sample: &(dyn Fn() + Sync),
    ) -> Vec<Result<ConditionReview, Error>> {
        use rayon::prelude::*;
        let at_once = self.spread.conditions_at_once();
        conditions
            .chunks(at_once)
            .enumerate()
            .flat_map(|(k, group)| {
                group
                    .par_iter()
                    .enumerate()
                    .map(|(i, c)| {
                        on_condition(k * at_once + i);
                        self.under(c, on_sample)
                    })
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    /// Reviews the design under Table 2's condition `number` (at the spread's horizon),
    /// calling `on_sample` as each Monte Carlo sample finishes.
    pub fn condition(
        &self,
        number: usize,
        on_sample: &(dyn Fn() + Sync),
    ) -> Result<ConditionReview, Error> {
        self.under(&self.spread.condition(number)?, on_sample)
    }

    /// Reviews the design under any condition: a Table 2 condition with another command or
    /// a load profile, say. Its number picks the per-condition limits (a condition without
    /// one is judged by the general requirements). The bands of φ2 (first order, second
    /// order at [`SecondOrderOptions::step_for`] the condition, Monte Carlo) hold for any
    /// command; the metrics that do not apply to the command ([`Metric::applies_to`]) are
    /// flagged and not judged.
    pub fn under(
        &self,
        condition: &Condition,
        on_sample: &(dyn Fn() + Sync),
    ) -> Result<ConditionReview, Error> {
        self.review(condition, &|params, condition, solver| {
            monte_carlo::run(params, self.spread, condition, self.law, solver, on_sample)
        })
    }

    /// A fingerprint of everything the Monte Carlo samples of `condition` depend on (the
    /// design, the spread without the calibration's directory name, the condition, the law,
    /// the solver and hhra's version), so that shards of different runs are never merged.
    pub fn fingerprint(&self, condition: &Condition) -> u64 {
        fingerprint_of(&format!(
            "{}|{:?}|{}|{:?}|{:?}|{:?}",
            crate::VERSION,
            self.params,
            self.spread.sample_key(),
            condition,
            self.law,
            self.options,
        ))
    }

    /// The Monte Carlo samples of `shard` of the run under `condition` (whole batches,
    /// [`Shard::batches`]), for [`Plan::under_samples`] once every shard is merged
    /// ([`RawSamples::merge`]).
    pub fn samples(
        &self,
        condition: &Condition,
        shard: Shard,
        on_sample: &(dyn Fn() + Sync),
    ) -> Result<RawSamples, Error> {
        let design = self.spread.nominal(self.params);
        // the nominal design must be one the model takes, as in the single run
        Model::new(&design, condition, self.law)?;
        let total = self.spread.monte_carlo.samples;
        let range = shard.batches(total);
        let solve = self.spread.monte_carlo.sample_solve(&self.options.solve);
        let samples = monte_carlo::run_range(
            &design,
            self.spread,
            condition,
            self.law,
            (self.options.method, &solve),
            range.clone(),
            on_sample,
        );
        Ok(RawSamples::of(
            condition.id(),
            self.fingerprint(condition),
            total,
            range,
            &samples,
        ))
    }

    /// [`Plan::under`] with the Monte Carlo samples already solved: every shard's, merged.
    /// The result is bitwise the single run's; samples drawn by another plan or condition
    /// (their fingerprint), or not all of them, are refused.
    pub fn under_samples(
        &self,
        condition: &Condition,
        raw: &RawSamples,
    ) -> Result<ConditionReview, Error> {
        let total = self.spread.monte_carlo.samples;
        if raw.fingerprint != self.fingerprint(condition) || raw.condition != condition.id() {
            return Err(Error::Merge(format!(
                "condition {}: the samples were drawn by another run than this review's \
                 (parameters, review file, settings, condition or hhra version differ; merge \
                 with the arguments the shards were run with)",
                condition.id()
            )));
        }
        if raw.samples != (0..total) || raw.total != total {
            return Err(Error::Merge(format!(
                "condition {}: samples {:?} of 0..{total} only; merge every shard",
                condition.id(),
                raw.samples
            )));
        }
        self.review(condition, &|_, _, _| raw.to_samples())
    }

    /// The review under `condition` with the Monte Carlo samples from `mc` (given the
    /// nominal design, the condition and the samples' solver).
    fn review(&self, condition: &Condition, mc: &SamplesOf) -> Result<ConditionReview, Error> {
        let Plan {
            params,
            spread,
            requirements,
            law,
            options,
        } = *self;
        let number = condition.number.unwrap_or(0);
        let condition = condition.clone();
        // a calibrated parameter is reviewed at its estimate
        let design = spread.nominal(params);
        let params = &design;
        let model = Model::new(params, &condition, law)?;
        let grid = condition.output_times();
        let varied = spread.varied();
        let block = spread.block(&varied, params);
        let ms = metric_sensitivities(&model, &condition, &varied, &grid, options)?;
        let bands = first_order_bands(&ms, &spread.sigma_si(), block.as_ref(), &grid);
        // second order is an estimate beside Monte Carlo: where its perturbed solves fail (a
        // band's edge that reaches an end stop, say) it is left out and said so, not fatal
        let none = || ([f64::NAN; Metric::COUNT], [f64::NAN; Metric::COUNT]);
        let mut second_error = None;
        let (second, (mean_second, sigma_second)) = if varied.is_empty() {
            (None, none())
        } else {
            let so = second_order(
                &model,
                &varied,
                &grid,
                &SecondOrderOptions::for_condition(&condition),
            )
            .map_err(|e| second_error = Some(format!("φ2's second-order band: {e}")))
            .ok();
            let metrics = metric_second_order(
                &model,
                &condition,
                &ms,
                &spread.tolerances,
                block.as_ref(),
                options,
            )
            .unwrap_or_else(|e| {
                second_error.get_or_insert(format!("the metrics' second order: {e}"));
                none()
            });
            (
                so.map(|so| second_order_band(&so, &spread.tolerances, block.as_ref())),
                metrics,
            )
        };
        let sample_solve = spread.monte_carlo.sample_solve(&options.solve);
        let mc = mc(params, &condition, (options.method, &sample_solve));
        let nominal_phi2: Vec<f64> = grid
            .iter()
            .map(|&t| ms.sensitivities.x[ms.index_of(t)][0])
            .collect();
        let mc_phi2 = (0..grid.len())
            .map(|k| Summary::of(mc.phi2.iter().map(|phi| phi[k])))
            .collect();
        let total = spread.monte_carlo.samples;
        let mut metrics = Vec::with_capacity(Metric::COUNT);
        for metric in Metric::ALL {
            let i = metric.index();
            let reading = &ms.readings[i];
            let summary = Summary::of(mc.metrics.iter().map(|m| m[i]));
            let limit = requirements.limit(number, metric);
            // a vertex that cannot be solved is a result (a build within tolerance that hits an
            // end stop), not a reason to abandon the review
            let (worst, worst_error) = if reading.flag.is_some() {
                ((f64::NAN, f64::NAN), [None, None])
            } else {
                let vertex = |s: f64| match worst_case(
                    params,
                    spread,
                    block.as_ref(),
                    &ms,
                    metric,
                    s,
                    &condition,
                    law,
                    options,
                ) {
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
            let margin = margin(&judged, reading.value);
            let local = Local {
                sigma: sigma_first,
                worst,
                worst_failed: worst_error.iter().any(Option::is_some),
            };
            let Judged {
                yield_mc,
                verdict,
                samples_to_decide,
            } = judge(
                &judged,
                reading.value,
                &local,
                mc.metrics.iter().map(|m| m[i]),
                total,
                spread.monte_carlo.target_yield,
            );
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
            target_yield: spread.monte_carlo.target_yield,
            second_error,
            calibration: spread.calibration.clone(),
        })
    }
}

/// The metric at the vertex of the tolerance box that moves it in direction `s` (±1), with
/// the calibrated block at the point of its 3σ ellipsoid that moves it most that way
/// ([`Block::extreme`]).
#[allow(clippy::too_many_arguments)]
fn worst_case(
    params: &Params,
    spread: &Spread,
    block: Option<&Block>,
    ms: &MetricSensitivities,
    metric: Metric,
    s: f64,
    condition: &Condition,
    law: OrificeLaw,
    options: &SensitivityOptions,
) -> Result<f64, Error> {
    let mut vertex = params.clone();
    let gradient = &ms.gradient[metric.index()];
    if let (Some(c), Some(b)) = (&spread.calibration, block) {
        c.set_at(&mut vertex, &b.extreme(|j| gradient[j], s));
    }
    for (j, id) in ms.params.iter().enumerate() {
        let g = gradient[j];
        if let Some(t) = spread.tolerances.get(*id)
            && g != 0.0
        {
            vertex.set_unchecked(*id, vertex.get(*id) + s * g.signum() * t.half_width);
        }
    }
    // the edges were checked physical when the review was read
    let model = Model::new(&vertex, condition, law)?;
    // read as the samples are: at the solve's own steps
    let ends = [0.0, condition.horizon_s];
    let (_, steps) = solve_sample(&model, &ends, options.method, &options.solve)?;
    Ok(metrics_on_steps(&model, condition, &steps)[metric.index()].value)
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
