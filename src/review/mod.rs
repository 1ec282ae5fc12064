//! Design review: does an actuator meet its requirements once every part is built within
//! its tolerances?
//!
//! A review file ([`Review`], module `file`) gives each parameter's tolerance band and
//! distribution, the limits on the step metrics ([`Metric`]) and the Monte Carlo settings.
//! This module reads the metrics off the response and differentiates them with respect
//! to the parameters (module `metric`: the implicit-function derivative at crossings, the
//! envelope theorem at extrema), the first step of propagating the tolerances: to first
//! order a metric m has variance
//! $$σ_m^2 = \sum_i \Bigl(\frac{\partial m}{\partial α_i}\Bigr)^2 σ_i^2,$$
//! σ_i = w_i/√3 for a uniform band of half-width w_i, w_i/k for a normal one whose
//! half-width is k σ.

mod assess;
pub mod csv;
mod file;
mod metric;
pub mod monte_carlo;
mod statistics;

pub use assess::{
    ConditionReview, MetricReview, Trust, Verdict, YIELD_AT_RISK, param_keys, review_condition,
};
pub use file::{Distribution, Limit, MAX_SAMPLES, MonteCarlo, Review, Tolerance};
pub use metric::{
    Flag, METRIC_DT, Metric, MetricReading, Reading, SAMPLE_DT, metric_grid, metrics_of,
    read_metrics,
};
pub use statistics::{Summary, Z95, wilson};

use crate::condition::Condition;
use crate::error::SolveError;
use crate::model::Model;
use crate::params::ParamId;
use crate::sensitivity::{Sensitivities, SensitivityOptions, first_order};

/// The metrics of one condition and their derivatives.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricSensitivities {
    /// The metrics as read off the nominal response, in [`Metric::ALL`]'s order.
    pub readings: Vec<MetricReading>,
    /// The parameters, in the order of the gradients.
    pub params: Vec<ParamId>,
    /// ∂m/∂α_j in the metric's unit per SI unit of α_j (per radian for angles):
    /// `gradient[metric][j]`; NaN where the metric is flagged.
    pub gradient: Vec<Vec<f64>>,
    /// The trajectory sensitivities on `grid` ∪ the metrics' times.
    pub sensitivities: Sensitivities,
}

impl MetricSensitivities {
    /// α_j ∂m/∂α_j (the metric's unit), α in SI units.
    pub fn relative(&self, metric: Metric, j: usize, model: &Model) -> f64 {
        self.gradient[metric.index()][j] * model.alpha()[self.params[j].index()]
    }
}

/// Reads the metrics of `model` under `condition` and differentiates them with respect to
/// `params`: the state on [`metric_grid`] at [`METRIC_DT`] locates each metric's time, and one sensitivity
/// solve on `grid` with those times added gives λ there (`grid` is what the caller wants
/// the trajectory sensitivities on, e.g. the condition's output times).
pub fn metric_sensitivities(
    model: &Model,
    condition: &Condition,
    params: &[ParamId],
    grid: &[f64],
    options: &SensitivityOptions,
) -> Result<MetricSensitivities, SolveError> {
    let readings = read_metrics(model, condition, options.method, &options.solve)?;
    let mut times = grid.to_vec();
    times.extend(readings.iter().map(|r| r.t));
    times.sort_by(f64::total_cmp);
    times.dedup();
    let sensitivities = first_order(model, params, &times, options)?;
    let end = times.len() - 1;
    let at = |t: f64| times.partition_point(|&s| s < t).min(end);
    let amplitude = condition.amplitude_rad();
    let gradient = readings
        .iter()
        .map(|r| {
            let k = at(r.t);
            let x = (&sensitivities.x[k], &sensitivities.x[end]);
            (0..params.len())
                .map(|j| {
                    let l = &sensitivities.lambda[j];
                    r.gradient(amplitude, x, (&l[k], &l[end]))
                })
                .collect()
        })
        .collect();
    Ok(MetricSensitivities {
        readings,
        params: params.to_vec(),
        gradient,
        sensitivities,
    })
}

/// First-order tolerance bands of one condition (eq. above): σ of φ2 on the grid, σ of each
/// metric, and each parameter's share of each metric's variance.
#[derive(Debug, Clone, PartialEq)]
pub struct FirstOrderBands {
    /// The grid φ2's σ is on.
    pub t: Vec<f64>,
    /// σ of φ2(t) (rad).
    pub phi2_sigma: Vec<f64>,
    /// σ of each metric ([`Metric::ALL`]'s order, its unit); NaN where it is flagged.
    pub metric_sigma: [f64; Metric::COUNT],
    /// (∂m/∂α_j σ_j)² / σ_m², `share[metric][j]` over [`MetricSensitivities::params`].
    pub share: Vec<Vec<f64>>,
}

/// First-order bands from the metric and trajectory sensitivities, for the σ of each
/// parameter in SI units (`sigma_si`, indexed by [`ParamId::index`]; 0 for held ones), on
/// `grid` (times of `ms.sensitivities`).
pub fn first_order_bands(
    ms: &MetricSensitivities,
    sigma_si: &[f64; crate::params::N_PARAMS],
    grid: &[f64],
) -> FirstOrderBands {
    let s = &ms.sensitivities;
    let sigma: Vec<f64> = ms.params.iter().map(|p| sigma_si[p.index()]).collect();
    let phi2_sigma = grid
        .iter()
        .map(|&t| {
            let k = s.t.partition_point(|&u| u < t).min(s.t.len() - 1);
            let var: f64 = (0..ms.params.len())
                .map(|j| (s.lambda[j][k][0] * sigma[j]).powi(2))
                .sum();
            var.sqrt()
        })
        .collect();
    let parts: Vec<Vec<f64>> = ms
        .gradient
        .iter()
        .map(|g| g.iter().zip(&sigma).map(|(g, s)| (g * s).powi(2)).collect())
        .collect();
    let metric_sigma = std::array::from_fn(|i| parts[i].iter().sum::<f64>().sqrt());
    let share = parts
        .iter()
        .map(|p| {
            let total: f64 = p.iter().sum();
            p.iter().map(|v| v / total).collect()
        })
        .collect();
    FirstOrderBands {
        t: grid.to_vec(),
        phi2_sigma,
        metric_sigma,
        share,
    }
}

/// The second-order band of φ2: mean and σ of its second-order Taylor polynomial in the
/// parameters under their distributions, on the Hessian's grid.
///
/// For independent, symmetric deviations x_i with variance σ_i² and fourth moment m4_i
/// (3σ⁴ normal, 9σ⁴/5 uniform), Q = Σ λ_i x_i + ½ Σ_ij μ_ij x_i x_j has
/// $$E[Q] = \tfrac12 \sum_i μ_{ii} σ_i^2,\qquad
/// \operatorname{Var} Q = \sum_i λ_i^2 σ_i^2 + \tfrac14 \sum_i μ_{ii}^2 (m_{4,i} − σ_i^4) +
///   \sum_{i<j} μ_{ij}^2 σ_i^2 σ_j^2$$
/// (the odd moments vanish, so first and second order do not correlate).
#[derive(Debug, Clone, PartialEq)]
pub struct SecondOrderBand {
    /// E[φ2] to second order (rad).
    pub mean: Vec<f64>,
    /// σ of φ2 to second order (rad).
    pub sigma: Vec<f64>,
}

/// [`SecondOrderBand`] of φ2 from the Hessian `so` of the toleranced parameters of
/// `review` (in `so`'s parameter order).
pub fn second_order_band(
    so: &crate::sensitivity::second_order::SecondOrder,
    review: &Review,
) -> SecondOrderBand {
    let p = so.p();
    let sigma_si = review.sigma_si();
    let params = &so.first.params;
    let s2: Vec<f64> = params.iter().map(|q| sigma_si[q.index()].powi(2)).collect();
    // Var(x²) = m4 − σ⁴
    let var_sq: Vec<f64> = params
        .iter()
        .zip(&s2)
        .map(
            |(q, s2)| match review.tolerances[q.index()].as_ref().map(|t| t.dist) {
                Some(Distribution::Normal { .. }) => 2.0 * s2 * s2,
                Some(Distribution::Uniform) => 0.8 * s2 * s2,
                None => 0.0,
            },
        )
        .collect();
    let n = so.first.t.len();
    let mut mean = Vec::with_capacity(n);
    let mut sigma = Vec::with_capacity(n);
    for k in 0..n {
        let (mut shift, mut var) = (0.0, 0.0);
        for i in 0..p {
            let l = so.first.lambda[i][k][0];
            let mii = so.mu(i, i)[k][0];
            shift += 0.5 * mii * s2[i];
            var += l * l * s2[i] + 0.25 * mii * mii * var_sq[i];
            for j in i + 1..p {
                let mij = so.mu(i, j)[k][0];
                var += mij * mij * s2[i] * s2[j];
            }
        }
        mean.push(so.first.x[k][0] + shift);
        sigma.push(var.sqrt());
    }
    SecondOrderBand { mean, sigma }
}
