//! The frequency metrics in the design review: `bandwidth_hz`, `phase_90_hz` and
//! `peak_gain_db` judged against the review file's `[frequency]` limits, with the
//! tolerances propagated by first order and by Monte Carlo.
//!
//! First order: σ_m² = Σ_j (∂m/∂α_j σ_j)², the derivatives of [`super::bandwidth`]
//! (implicit-function and envelope theorems), each parameter's share (∂m/∂α_j σ_j)²/σ_m²,
//! plus a calibrated block's ‖Lᵀ D g_B‖² ([`crate::calibrated`]; its parameters at their
//! estimates).
//! Monte Carlo: the samples of [`crate::review::monte_carlo::draw`] (the step review's
//! draws: same seed, same sample, same parameters), each measured at the nominal grid's
//! periods, [`crate::sampling::LANES`] samples a solve ([`super::remeasure_batch`]: the
//! step review's batches), and its metrics found as the nominal's
//! ([`super::bandwidth_values`]); a sample that fails to solve, or whose crossing leaves
//! the grid, counts as missing the limit, and is counted ([`SampleCounts`]). The verdict is
//! the step review's rule ([`crate::review`]'s module `assess`) without worst cases: fail
//! if the nominal misses the limit, at risk if nominal ± 3σ (first order) crosses it or the
//! yield's 95% upper bound is below the target, pass where its lower bound reaches the
//! target, undecided (with the samples that would decide it) otherwise.

use rayon::prelude::*;

use super::raw::FrequencySamples;
use super::settings::FrequencyRequirements;
use super::{
    FrequencyResponse, Plant, Settings, bandwidth_values, first_order_band, remeasure_batch,
};
use crate::error::Error;
use crate::model::OrificeLaw;
use crate::params::{N_PARAMS, ParamId, Params};
use crate::sampling::{self as monte_carlo, LANES, Shard, Spread};
use crate::stats::Summary;
use crate::verdict::{Judged, Limit, Local, SampleCounts, Verdict, judge, margin};

/// The judged metrics, in the order of [`FrequencyRequirements::limits`].
pub const JUDGED: [&str; 3] = ["bandwidth_hz", "phase_90_hz", "peak_gain_db"];

/// One judged metric's review.
#[derive(Debug, Clone, PartialEq)]
pub struct FrequencyMetricReview {
    /// The metric's name.
    pub name: &'static str,
    /// The nominal value.
    pub nominal: f64,
    /// First-order σ.
    pub sigma_first: f64,
    /// Each parameter's first-order effect ∂m/∂α_j σ_j (0 for held ones).
    pub effects: Vec<f64>,
    /// The Monte Carlo samples' summary.
    pub mc: Summary,
    /// The limit.
    pub limit: Limit,
    /// Nominal distance to the nearest limit, positive inside (NaN without one).
    pub margin: f64,
    /// Fraction of samples meeting the limit, with its 95% Wilson interval.
    pub yield_mc: Option<(f64, f64, f64)>,
    /// What the Monte Carlo statistics stand on: samples with a value, failed to solve,
    /// and solved without this metric (its crossing beyond the grid).
    pub counts: SampleCounts,
    /// The verdict.
    pub verdict: Verdict,
    /// For an undecided verdict, the samples that would decide it at the observed rate.
    pub samples_to_decide: Option<usize>,
}

/// The frequency review: the nominal study, its first-order band and the judged metrics.
#[derive(Debug, Clone)]
pub struct FrequencyReview {
    /// The settings the response was measured with.
    pub settings: Settings,
    /// The nominal study, with sensitivities.
    pub response: FrequencyResponse,
    /// σ of gain (dB) and phase (°) at each frequency, first order.
    pub band: Vec<(f64, f64)>,
    /// The judged metrics, in [`JUDGED`]'s order.
    pub metrics: Vec<FrequencyMetricReview>,
    /// Each Monte Carlo sample's judged metrics ([`JUDGED`]'s order; NaN where it failed).
    pub values: Vec<[f64; 3]>,
    /// Monte Carlo samples.
    pub samples: usize,
    /// Samples that failed to solve or left the grid (any of the three metrics without a
    /// value).
    pub failed: usize,
    /// Samples whose solve failed.
    pub solve_failed: usize,
    /// The target yield the verdicts were judged against.
    pub target_yield: f64,
}

/// The settings of a review's `[frequency]` section (its defaults without one).
pub fn settings_of(f: &FrequencyRequirements, law: OrificeLaw) -> Settings {
    Settings {
        amplitude_deg: f.amplitude_deg,
        offset_deg: f.offset_deg,
        load_nm: f.load_nm,
        law,
        ..Settings::default()
    }
}

/// Reviews the frequency metrics of `params` built within `spread` against `f` (a review
/// file's `[frequency]`, or the defaults), the solves at `rtol`; `progress` is called once
/// per Monte Carlo sample.
pub fn review_frequency(
    params: &Params,
    spread: &Spread,
    f: &FrequencyRequirements,
    law: OrificeLaw,
    rtol: f64,
    progress: &(dyn Fn() + Sync),
) -> Result<FrequencyReview, Error> {
    let plan = FrequencyPlan::new(params, spread, f, law, rtol)?;
    let samples = plan.samples(Shard::WHOLE, progress);
    plan.review(&samples)
}

/// The nominal part of a frequency review (the response with its sensitivities, the
/// first-order band), which every Monte Carlo sample is measured against: a run is
/// [`FrequencyPlan::samples`] of one or more shards, then [`FrequencyPlan::review`] of them.
#[derive(Debug, Clone)]
pub struct FrequencyPlan<'a> {
    spread: &'a Spread,
    f: &'a FrequencyRequirements,
    /// The design, a calibrated parameter at its estimate.
    design: Params,
    settings: Settings,
    plant: Plant,
    response: FrequencyResponse,
    sigma: [f64; crate::params::N_PARAMS],
    block: Option<crate::calibrated::Block>,
    band: Vec<(f64, f64)>,
    law: OrificeLaw,
    rtol: f64,
}

impl<'a> FrequencyPlan<'a> {
    /// The nominal response of `params` under `f`'s sine and grid, its sensitivities and
    /// first-order band.
    pub fn new(
        params: &Params,
        spread: &'a Spread,
        f: &'a FrequencyRequirements,
        law: OrificeLaw,
        rtol: f64,
    ) -> Result<Self, Error> {
        let mut settings = settings_of(f, law);
        settings.solve.solve = crate::solver::SolveOptions::with_rtol(rtol);
        // the review's horizon is how long the actuator is given to settle from rest: here,
        // the transient before the first measured period
        settings.transient_s = spread.horizon_s;
        // a calibrated parameter is reviewed at its estimate
        let design = spread.nominal(params);
        let plant = Plant::new(&design, settings.clone())?;
        let response = super::frequency_response(&plant, &f.freqs, &|| {})?;
        let sigma = spread.sigma_si();
        let block = spread.block(&ParamId::ALL, &design);
        let band = first_order_band(&response.points, &sigma, block.as_ref());
        Ok(Self {
            spread,
            f,
            design,
            settings,
            plant,
            response,
            sigma,
            block,
            band,
            law,
            rtol,
        })
    }

    /// A fingerprint of everything the Monte Carlo samples depend on (the design, the
    /// spread without the calibration's directory name, the `[frequency]` section, the law,
    /// the tolerance of the solves and hhra's version), so that shards of different runs
    /// are never merged.
    pub fn fingerprint(&self) -> u64 {
        crate::shard::fingerprint_of(&format!(
            "{}|{:?}|{}|{:?}|{:?}|{:?}",
            crate::VERSION,
            self.design,
            self.spread.sample_key(),
            self.f,
            self.law,
            self.rtol.to_bits(),
        ))
    }

    /// The Monte Carlo samples of `shard` (its part of `[frequency] samples`, whole
    /// batches), each drawn by [`crate::sampling::draw`] and measured at the nominal grid's
    /// periods, [`LANES`] at a time ([`remeasure_batch`]: sample s in batch ⌊s/LANES⌋, the
    /// last filled with draws past the end, solved and dropped, so a shard's samples are
    /// bitwise the single run's); `progress` is called once per sample.
    pub fn samples(&self, shard: Shard, progress: &(dyn Fn() + Sync)) -> FrequencySamples {
        let total = self.f.samples;
        let range = shard.batches(total);
        let judged = |q: &Plant, points: Vec<super::Measured>| {
            bandwidth_values(q, &points).ok().map(|m| {
                JUDGED.map(|name| {
                    m.iter()
                        .find(|x| x.name == name)
                        .map_or(f64::NAN, |x| x.value)
                })
            })
        };
        let first = range.start;
        let solved: Vec<Option<[f64; 3]>> = (0..range.len().div_ceil(LANES))
            .into_par_iter()
            .flat_map_iter(|b| {
                let start = first + b * LANES;
                let alphas: Vec<[f64; N_PARAMS]> = (start..start + LANES)
                    .map(|s| monte_carlo::draw(&self.design, self.spread, s as u64).alpha_si())
                    .collect();
                // a grid refused as a whole (the nominal was measured on it) fails them all
                let mut grids = remeasure_batch(&self.plant, &alphas, &self.response.points)
                    .unwrap_or_default()
                    .into_iter();
                let keep = range.end.saturating_sub(start).min(LANES);
                alphas.into_iter().take(keep).map(move |alpha| {
                    let grid = grids.next().and_then(Result::ok);
                    let v = grid.and_then(|g| judged(&self.plant.with_alpha(alpha), g));
                    progress();
                    v
                })
            })
            .collect();
        FrequencySamples {
            fingerprint: self.fingerprint(),
            total,
            failed: range
                .clone()
                .zip(&solved)
                .filter_map(|(s, v)| v.is_none().then_some(s))
                .collect(),
            values: solved.iter().map(|v| v.unwrap_or([f64::NAN; 3])).collect(),
            samples: range,
        }
    }

    /// The review from every sample of the run (one whole run's, or the shards'
    /// [`FrequencySamples::merge`]d): refused for samples of another run or only some.
    pub fn review(&self, samples: &FrequencySamples) -> Result<FrequencyReview, Error> {
        if samples.fingerprint != self.fingerprint() {
            return Err(Error::Merge(
                "the frequency samples were drawn by another run (parameters, review file, \
                 settings or hhra version differ)"
                    .into(),
            ));
        }
        if samples.samples != (0..self.f.samples) || samples.values.len() != self.f.samples {
            return Err(Error::Merge(format!(
                "frequency samples {:?} of 0..{} only; merge every shard",
                samples.samples, self.f.samples
            )));
        }
        let (f, spread, plant, response, sigma, block) = (
            self.f,
            self.spread,
            &self.plant,
            &self.response,
            &self.sigma,
            &self.block,
        );
        let solved = samples.solved();
        let solve_failed = solved.iter().filter(|v| v.is_none()).count();
        let values: Vec<[f64; 3]> = solved.iter().map(|v| v.unwrap_or([f64::NAN; 3])).collect();
        let failed = values
            .iter()
            .filter(|v| v.iter().any(|x| x.is_nan()))
            .count();
        let target = spread.monte_carlo.target_yield;
        let metrics = JUDGED
            .iter()
            .enumerate()
            .map(|(k, &name)| {
                let m = response
                    .metrics
                    .iter()
                    .find(|m| m.name == name)
                    .expect("bandwidth computes every judged metric");
                let (sigma_tol, effects) = m.first_order(plant.alpha(), sigma);
                // the calibrated block's part, from ∂m/∂α_j = relative_j / α_j
                let sigma_first = block.as_ref().map_or(sigma_tol, |b| {
                    let alpha = plant.alpha();
                    let gz = b.gradient(|j| m.relative[j] / alpha[j]);
                    (sigma_tol.powi(2) + gz.iter().map(|v| v * v).sum::<f64>()).sqrt()
                });
                let limit = f.limits[k];
                let column: Vec<f64> = values.iter().map(|v| v[k]).collect();
                let mc = Summary::of(column.iter().copied());
                let counts = SampleCounts::of(solved.iter().flatten().map(|v| v[k]), solve_failed);
                let Judged {
                    yield_mc,
                    verdict,
                    samples_to_decide,
                } = judge(
                    &limit,
                    m.value,
                    &Local::first_order(sigma_first),
                    column.iter().copied(),
                    column.len(),
                    target,
                );
                FrequencyMetricReview {
                    name,
                    nominal: m.value,
                    sigma_first,
                    effects,
                    verdict,
                    samples_to_decide,
                    mc,
                    margin: margin(&limit, m.value),
                    limit,
                    yield_mc,
                    counts,
                }
            })
            .collect();
        Ok(FrequencyReview {
            settings: self.settings.clone(),
            response: response.clone(),
            band: self.band.clone(),
            metrics,
            values,
            samples: f.samples,
            failed,
            solve_failed,
            target_yield: target,
        })
    }
}
