//! Sampling the tolerance box: the draws of the Monte Carlo (the reference the Taylor
//! bands are judged by), the map from a point of the unit cube to the parameters
//! ([`crate::review::Tolerance::offset`], shared with the Saltelli design of `global`), and
//! the batched solves of many samples that the review, the global indices and the
//! frequency review all run.
//!
//! Sample s draws every toleranced parameter from its distribution with uniforms that
//! depend on the seed, s and the parameter only (a counter-based generator: SplitMix64's
//! finaliser on a hash of the three), so a sample is the same whatever the number of
//! threads or the order they run in, and the samples are solved in parallel (rayon) and
//! collected in index order. A normal draw is Box–Muller on two such uniforms.
//!
//! **Several samples per step sequence.** The model has six states, so a solve of one
//! sample spends more in the method's per-step work (stage sums, error norm, dense output
//! over six components) than in the right-hand side. The samples are therefore solved
//! [`LANES`] at a time as one system of 6·[`LANES`] states on one step sequence (the
//! batch of sample s is ⌊s/LANES⌋, always filled: the samples past the last are solved
//! and dropped, so a sample's result depends on the seed and its index only). The error
//! of each sample is controlled on its own ([`crate::solver::OdeSystem::error_groups`]:
//! the step's error is the largest sample's), so each meets the tolerances as if solved
//! alone (tests/review.rs: each sample's metrics agree with its own solve to 1e-6). A batch that fails (one sample reaches an end stop, say) is solved again one
//! sample at a time, so the failure is that sample's alone.

use rayon::prelude::*;

use crate::condition::Condition;
use crate::error::SolveError;
use crate::metrics::{Metric, SAMPLE_DT, metric_grid, metrics_of_lane};
use crate::model::{Model, N_STATES, OrificeLaw};
use crate::params::{ParamId, Params};
use crate::review::Review;
use crate::solver::{Method, OdeSystem, Solution, SolveOptions, solve};

/// Samples solved together on one step sequence.
pub const LANES: usize = 8;

/// Several samples' models as one system: sample k's state is components 6k..6k+6.
struct Batch<'a> {
    models: Vec<&'a Model>,
}

impl OdeSystem for Batch<'_> {
    fn dim(&self) -> usize {
        N_STATES * self.models.len()
    }

    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        for ((m, y), dy) in self
            .models
            .iter()
            .zip(y.chunks_exact(N_STATES))
            .zip(dy.chunks_exact_mut(N_STATES))
        {
            OdeSystem::rhs(*m, t, y, dy);
        }
    }

    fn scale(&self) -> Vec<f64> {
        self.models
            .iter()
            .flat_map(|m| OdeSystem::scale(*m))
            .collect()
    }

    fn error_groups(&self) -> usize {
        self.models.len()
    }

    fn check_state(&self, t: f64, y: &[f64]) -> Result<(), SolveError> {
        for (m, y) in self.models.iter().zip(y.chunks_exact(N_STATES)) {
            OdeSystem::check_state(*m, t, y)?;
        }
        Ok(())
    }
}

/// The solutions of `models` on `grid`: one solve on one step sequence (sample k is lane
/// k), or each sample's own (lane 0) where that fails.
fn solve_batch(
    models: &[&Model],
    grid: &[f64],
    (method, options): (Method, &SolveOptions),
) -> Vec<Result<(std::sync::Arc<Solution>, usize), SolveError>> {
    let y0: Vec<f64> = models.iter().flat_map(|m| m.initial_state()).collect();
    let batch = Batch {
        models: models.to_vec(),
    };
    match solve(&batch, &y0, grid, method, options) {
        Ok(sol) => {
            let sol = std::sync::Arc::new(sol);
            (0..models.len()).map(|k| Ok((sol.clone(), k))).collect()
        }
        Err(_) => models
            .iter()
            .map(|m| {
                solve(*m, &m.initial_state(), grid, method, options)
                    .map(|s| (std::sync::Arc::new(s), 0))
            })
            .collect(),
    }
}

/// SplitMix64's output function (Steele, Lea & Flood 2014).
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A uniform in (0, 1) for (seed, sample, stream), 53 random bits.
pub fn uniform(seed: u64, sample: u64, stream: u64) -> f64 {
    let golden = 0x9e37_79b9_7f4a_7c15_u64;
    let h = mix(mix(mix(seed.wrapping_add(golden)) ^ sample.wrapping_mul(golden)) ^ stream);
    ((h >> 11) as f64 + 0.5) / (1u64 << 53) as f64
}

/// The parameters of sample `index`: each toleranced parameter drawn from its band.
pub fn draw(params: &Params, review: &Review, index: u64) -> Params {
    let seed = review.monte_carlo.seed;
    let mut p = params.clone();
    for id in ParamId::ALL {
        let Some(tol) = &review.tolerances[id.index()] else {
            continue;
        };
        let stream = 2 * id.index() as u64;
        let u = uniform(seed, index, stream);
        // a normal deviate by Box–Muller on u and a second uniform
        let offset = tol.offset(u, |u| {
            let v = uniform(seed, index, stream + 1);
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        });
        p.set_unchecked(id, params.get(id) + offset);
    }
    p
}

/// φ2 on the condition's grid and the metrics of one solved sample, or why it failed.
pub(crate) type SampleResult = Result<(Vec<f64>, [f64; Metric::COUNT]), String>;

/// The responses of the Monte Carlo samples of one condition.
#[derive(Debug, Clone, PartialEq)]
pub struct Samples {
    /// The output times φ2 is kept at (the condition's grid).
    pub t: Vec<f64>,
    /// φ2 of each solved sample on `t` (rad), in sample order.
    pub phi2: Vec<Vec<f64>>,
    /// The metrics of each solved sample, in [`Metric::ALL`]'s order (NaN where a metric
    /// does not exist, e.g. never reaching 90%).
    pub metrics: Vec<[f64; Metric::COUNT]>,
    /// Samples that could not be solved: index and why (a drawn value outside the
    /// physical range, a failed integration).
    pub failed: Vec<(usize, String)>,
}

/// Draws and solves `review.monte_carlo.samples` samples of `params` under `condition`
/// on all of rayon's threads, calling `on_sample` as each finishes (for a progress bar).
pub fn run(
    params: &Params,
    review: &Review,
    condition: &Condition,
    law: OrificeLaw,
    solver: (Method, &SolveOptions),
    on_sample: &(dyn Fn() + Sync),
) -> Samples {
    let n = review.monte_carlo.samples;
    let draw_sample = |s: usize| draw(params, review, s as u64);
    let results = solve_samples(0..n, &draw_sample, condition, law, solver, on_sample);
    let mut samples = Samples {
        t: condition.output_times(),
        phi2: Vec::with_capacity(results.len()),
        metrics: Vec::with_capacity(results.len()),
        failed: Vec::new(),
    };
    for (s, r) in results.into_iter().enumerate() {
        match r {
            Ok((phi, m)) => {
                samples.phi2.push(phi);
                samples.metrics.push(m);
            }
            Err(e) => samples.failed.push((s, e)),
        }
    }
    samples
}

/// Solves the parameter sets `draw(s)` for s in `samples` under `condition` on all of
/// rayon's threads, [`LANES`] at a time from `samples.start` (the last batch filled with
/// `draw(s)` for s past the end, solved and dropped), and returns φ2 on the condition's
/// output times and the metrics of each, in order. A sample's result depends on its batch,
/// so the same batches give bitwise the same results: slices of a run that start at
/// multiples of [`LANES`] reproduce it.
pub(crate) fn solve_samples(
    samples: std::ops::Range<usize>,
    draw: &(dyn Fn(usize) -> Params + Sync),
    condition: &Condition,
    law: OrificeLaw,
    (method, options): (Method, &SolveOptions),
    on_sample: &(dyn Fn() + Sync),
) -> Vec<SampleResult> {
    let grid = metric_grid(condition, SAMPLE_DT);
    let t = condition.output_times();
    let (start, n) = (samples.start, samples.len());
    (0..n.div_ceil(LANES))
        .into_par_iter()
        .flat_map_iter(|b| {
            let first = start + b * LANES;
            let models: Vec<Result<Model, String>> = (first..first + LANES)
                .map(|s| Model::new(&draw(s), condition, law).map_err(|e| e.to_string()))
                .collect();
            let valid: Vec<&Model> = models.iter().filter_map(|m| m.as_ref().ok()).collect();
            let mut solved = solve_batch(&valid, &grid, (method, options)).into_iter();
            let results: Vec<SampleResult> = models
                .iter()
                .map(|m| {
                    let model = m.as_ref().map_err(Clone::clone)?;
                    let (sol, lane) = solved
                        .next()
                        .ok_or("a sample without a solve")?
                        .map_err(|e| e.to_string())?;
                    let readings = metrics_of_lane(model, condition, &sol, lane);
                    let phi = sol.component(N_STATES * lane);
                    Ok((
                        resample(&grid, &phi, &t),
                        std::array::from_fn(|i| readings[i].value),
                    ))
                })
                .collect();
            // the batch's samples past the last are dropped
            let keep = n.saturating_sub(b * LANES).min(LANES);
            for _ in 0..keep {
                on_sample();
            }
            results.into_iter().take(keep)
        })
        .collect()
}

/// `values` on `grid` at the times `at` (all inside it), linearly between points (exact
/// where they coincide).
fn resample(grid: &[f64], values: &[f64], at: &[f64]) -> Vec<f64> {
    at.iter()
        .map(|&t| {
            let k = grid.partition_point(|&g| g < t).clamp(1, grid.len() - 1);
            let w = (t - grid[k - 1]) / (grid[k] - grid[k - 1]);
            values[k - 1] + w * (values[k] - values[k - 1])
        })
        .collect()
}
