//! Monte Carlo over the tolerance bands: the reference the Taylor bands are judged by.
//!
//! Sample s draws every toleranced parameter from its distribution with uniforms that
//! depend on the seed, s and the parameter only (a counter-based generator: SplitMix64's
//! finaliser on a hash of the three), so a sample is the same whatever the number of
//! threads or the order they run in, and the samples are solved in parallel (rayon) and
//! collected in index order. A normal draw is Box–Muller on two such uniforms.

use rayon::prelude::*;

use super::file::{Distribution, Review};
use super::metric::{Metric, SAMPLE_DT, metric_grid, metrics_of};
use crate::condition::Condition;
use crate::model::{Model, OrificeLaw};
use crate::params::{ParamId, Params};
use crate::solver::{Method, SolveOptions, solve};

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
        let offset = match tol.dist {
            Distribution::Uniform => tol.half_width * (2.0 * u - 1.0),
            Distribution::Normal { .. } => {
                let v = uniform(seed, index, stream + 1);
                let z = (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos();
                tol.sigma() * z
            }
        };
        p.set_unchecked(id, params.get(id) + offset);
    }
    p
}

/// φ2 on the condition's grid and the metrics of one solved sample, or why it failed.
type SampleResult = Result<(Vec<f64>, [f64; Metric::COUNT]), String>;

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
    (method, options): (Method, &SolveOptions),
    on_sample: &(dyn Fn() + Sync),
) -> Samples {
    let grid = metric_grid(condition, SAMPLE_DT);
    let t = condition.output_times();
    let results: Vec<SampleResult> = (0..review.monte_carlo.samples)
        .into_par_iter()
        .map(|s| {
            let p = draw(params, review, s as u64);
            let result = Model::new(&p, condition, law)
                .map_err(|e| e.to_string())
                .and_then(|model| {
                    let sol = solve(&model, &model.initial_state(), &grid, method, options)
                        .map_err(|e| e.to_string())?;
                    let readings = metrics_of(&model, condition, &sol);
                    let phi = sol.component(0);
                    Ok((
                        resample(&grid, &phi, &t),
                        std::array::from_fn(|i| readings[i].value),
                    ))
                });
            on_sample();
            result
        })
        .collect();
    let mut samples = Samples {
        t,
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
