//! Design review: does an actuator meet its requirements once every part is built within
//! its tolerances?
//!
//! A review file ([`crate::ReviewFile`]) gives each parameter's tolerance band and
//! distribution ([`crate::tolerance`]), the Monte Carlo settings ([`crate::sampling`]) and
//! the limits on the step metrics ([`Requirements`], read here from `[requirements]`).
//! This module reads the metrics off the response and differentiates them with respect
//! to the parameters (module `metric`: the implicit-function derivative at crossings, the
//! envelope theorem at extrema), the first step of propagating the tolerances: to first
//! order a metric m has variance
//! $$σ_m^2 = \sum_i \Bigl(\frac{\partial m}{\partial α_i}\Bigr)^2 σ_i^2,$$
//! σ_i = w_i/√3 for a uniform band of half-width w_i, w_i/k for a normal one whose
//! half-width is k σ. A review that draws from a calibration (`[calibration] from`) adds
//! the calibrated block's ‖Lᵀ D g_B‖² (its whitened coordinates, [`crate::calibrated`]),
//! and the second-order formulas below run in the tolerances' and the block's coordinates
//! together.

pub(crate) mod assess;
pub mod csv;
pub mod raw;
mod requirements;
/// The Monte Carlo draws and batched sample solves (module [`crate::sampling`]).
pub use crate::sampling as monte_carlo;

pub use crate::metrics::{
    Flag, METRIC_DT, Metric, MetricReading, MetricSensitivities, Reading, metric_grid,
    metric_sensitivities, metrics_of, metrics_on_steps, read_metrics,
};
pub use crate::stats::{MAX_SAMPLES_TO_DECIDE, Summary, Z95, samples_to_decide, wilson};
pub use crate::verdict::{Limit, SampleCounts, Verdict, YIELD_AT_RISK};
pub use assess::{ConditionReview, MetricReview, Plan, Tightening, Trust, critical_condition};
pub use raw::RawSamples;
pub use requirements::Requirements;

use crate::calibrated::Block;
use crate::condition::Condition;
use crate::error::SolveError;
use crate::model::Model;
use crate::params::ParamId;
use crate::sensitivity::SensitivityOptions;
use crate::stats::{shares_of, sigma_of, variance_parts};
use crate::tolerance::{Distribution, Tolerances};

/// First-order tolerance bands of one condition (eq. above, with a calibrated block's
/// whitened coordinates beside the tolerances: [`crate::calibrated`]): σ of φ2 on the grid,
/// σ of each metric, and each parameter's share of each metric's variance.
#[derive(Debug, Clone, PartialEq)]
pub struct FirstOrderBands {
    /// The grid φ2's σ is on.
    pub t: Vec<f64>,
    /// σ of φ2(t) (rad).
    pub phi2_sigma: Vec<f64>,
    /// σ of each metric ([`Metric::ALL`]'s order, its unit); NaN where it is flagged.
    pub metric_sigma: [f64; Metric::COUNT],
    /// (∂m/∂α_j σ_j)² / σ_m², `share[metric][j]` over [`MetricSensitivities::params`]: the
    /// tolerances' shares (0 for a parameter that is calibrated only).
    pub share: Vec<Vec<f64>>,
    /// The calibrated block's share of each metric's variance, ‖Lᵀ D g_B‖²/σ_m² (0
    /// without a calibration): the rest of 1 − Σ_j share.
    pub calibration_share: Vec<f64>,
}

/// First-order bands from the metric and trajectory sensitivities, for the σ of each
/// parameter's tolerance in SI units (`sigma_si`, indexed by [`ParamId::index`]; 0 for
/// held ones) and the calibrated block (read against `ms.params`), on `grid` (times of
/// `ms.sensitivities`).
pub fn first_order_bands(
    ms: &MetricSensitivities,
    sigma_si: &[f64; crate::params::N_PARAMS],
    block: Option<&Block>,
    grid: &[f64],
) -> FirstOrderBands {
    let s = &ms.sensitivities;
    let p = ms.params.len();
    let sigma: Vec<f64> = ms.params.iter().map(|q| sigma_si[q.index()]).collect();
    // the tolerances' parts, then the whitened coordinates' (σ = 1)
    let parts_of = |g: &dyn Fn(usize) -> f64| {
        let mut parts = variance_parts((0..p).map(g), sigma.iter().copied());
        if let Some(b) = block {
            parts.extend(b.gradient(g).iter().map(|v| v * v));
        }
        parts
    };
    let phi2_sigma = grid
        .iter()
        .map(|&t| {
            let k = ms.index_of(t);
            sigma_of(&parts_of(&|j| s.lambda[j][k][0]))
        })
        .collect();
    let parts: Vec<Vec<f64>> = ms.gradient.iter().map(|g| parts_of(&|j| g[j])).collect();
    let metric_sigma = std::array::from_fn(|i| sigma_of(&parts[i]));
    let shares: Vec<Vec<f64>> = parts.iter().map(|p| shares_of(p)).collect();
    let calibration_share = shares
        .iter()
        .map(|sh| {
            if block.is_some() {
                sh[p..].iter().sum()
            } else {
                0.0
            }
        })
        .collect();
    let share = shares.into_iter().map(|mut sh| {
        sh.truncate(p);
        sh
    });
    FirstOrderBands {
        t: grid.to_vec(),
        phi2_sigma,
        metric_sigma,
        share: share.collect(),
        calibration_share,
    }
}

/// The second-order band of φ2: mean and σ of its second-order Taylor polynomial in the
/// parameters under their distributions, on the Hessian's grid.
///
/// For independent, symmetric deviations x_i with variance σ_i² and fourth moment m4_i
/// (3σ⁴ normal, 9σ⁴/5 uniform), Q = Σ λ_i x_i + ½ Σ_ij μ_ij x_i x_j has
/// $$E\[Q\] = \tfrac12 \sum_i μ_{ii} σ_i^2,\qquad
/// \operatorname{Var} Q = \sum_i λ_i^2 σ_i^2 + \tfrac14 \sum_i μ_{ii}^2 (m_{4,i} − σ_i^4) +
///   \sum_{i<j} μ_{ij}^2 σ_i^2 σ_j^2$$
/// (the odd moments vanish, so first and second order do not correlate).
#[derive(Debug, Clone, PartialEq)]
pub struct SecondOrderBand {
    /// E\[φ2\] to second order (rad).
    pub mean: Vec<f64>,
    /// σ of φ2 to second order (rad).
    pub sigma: Vec<f64>,
}

/// [`SecondOrderBand`] of φ2 from the Hessian `so` of the varied parameters, under
/// `tolerances` and the calibrated block (read against `so`'s parameter order).
pub fn second_order_band(
    so: &crate::sensitivity::second_order::SecondOrder,
    tolerances: &Tolerances,
    block: Option<&Block>,
) -> SecondOrderBand {
    let moments = Moments::new(&so.first.params, tolerances, block);
    let (mut mean, mut sigma) = (Vec::new(), Vec::new());
    for k in 0..so.first.t.len() {
        let (shift, var) = moments.of_in(
            block,
            |i| so.first.lambda[i][k][0],
            |i, j| so.mu(i, j)[k][0],
        );
        mean.push(so.first.x[k][0] + shift);
        sigma.push(var.sqrt());
    }
    SecondOrderBand { mean, sigma }
}

/// The moments of the independent inputs that the second-order formulas (above) need:
/// σ_i² and Var(x_i²) = m4_i − σ_i⁴ (2σ⁴ normal, 4σ⁴/5 uniform), the tolerances' in a
/// parameter order, then the calibrated block's whitened coordinates (1 and 2).
struct Moments {
    s2: Vec<f64>,
    var_sq: Vec<f64>,
}

impl Moments {
    fn new(params: &[ParamId], tolerances: &Tolerances, block: Option<&Block>) -> Self {
        let mut m = Self::of_tolerances(params, tolerances);
        let n = block.map_or(0, Block::dim);
        m.s2.extend(std::iter::repeat_n(1.0, n));
        m.var_sq.extend(std::iter::repeat_n(2.0, n));
        m
    }

    /// (E[Q] − Q(0), Var Q) in the tolerances' and the block's coordinates, from the
    /// gradient and Hessian over the parameters ([`Block::hessian`]); [`Moments::of`]
    /// itself without a block.
    fn of_in(
        &self,
        block: Option<&Block>,
        g: impl Fn(usize) -> f64,
        h: impl Fn(usize, usize) -> f64,
    ) -> (f64, f64) {
        let Some(b) = block else {
            return self.of(g, h);
        };
        let p = self.s2.len() - b.dim();
        let gz = b.gradient(&g);
        let hess = b.hessian(p, &g, &h);
        self.of(|i| if i < p { g(i) } else { gz[i - p] }, |i, j| hess[i][j])
    }

    fn of_tolerances(params: &[ParamId], tolerances: &Tolerances) -> Self {
        let sigma_si = tolerances.sigma_si();
        let s2: Vec<f64> = params.iter().map(|q| sigma_si[q.index()].powi(2)).collect();
        let var_sq = params
            .iter()
            .zip(&s2)
            .map(|(q, s2)| match tolerances.get(*q).map(|t| t.dist) {
                Some(Distribution::Normal { .. }) => 2.0 * s2 * s2,
                Some(Distribution::Uniform) => 0.8 * s2 * s2,
                None => 0.0,
            })
            .collect();
        Self { s2, var_sq }
    }

    /// (E[Q] − Q(0), Var Q) of Q = Σ g_i x_i + ½ Σ_ij H_ij x_i x_j.
    fn of(&self, g: impl Fn(usize) -> f64, h: impl Fn(usize, usize) -> f64) -> (f64, f64) {
        let (s2, p) = (&self.s2, self.s2.len());
        let (mut shift, mut var) = (0.0, 0.0);
        for i in 0..p {
            let (l, hii) = (g(i), h(i, i));
            shift += 0.5 * hii * s2[i];
            var += l * l * s2[i] + 0.25 * hii * hii * self.var_sq[i];
            for j in i + 1..p {
                let hij = h(i, j);
                var += hij * hij * s2[i] * s2[j];
            }
        }
        (shift, var)
    }
}

/// Relative step of the central differences of the metric gradients that give the metrics'
/// Hessian ([`metric_second_order`]).
pub const METRIC_HESSIAN_STEP: f64 = 1e-3;

/// Second-order mean and σ of each metric ([`Metric::ALL`]'s order; NaN where the metric or
/// a perturbed one is flagged), by the formulas above with the metrics' Hessian from
/// central differences of their gradients,
/// $$\frac{\partial^2 m}{\partial α_i \partial α_j} ≈
///   \frac{g_i(α + h_j e_j) − g_i(α − h_j e_j)}{2 h_j},\qquad h_j = η|α_j|,$$
/// η = [`METRIC_HESSIAN_STEP`], symmetrised: 2P metric-sensitivity solves for P toleranced
/// parameters.
pub fn metric_second_order(
    model: &Model,
    condition: &Condition,
    ms: &MetricSensitivities,
    tolerances: &Tolerances,
    block: Option<&Block>,
    options: &SensitivityOptions,
) -> Result<([f64; Metric::COUNT], [f64; Metric::COUNT]), SolveError> {
    let p = ms.params.len();
    let mut columns = Vec::with_capacity(p);
    for id in &ms.params {
        let h = METRIC_HESSIAN_STEP * model.alpha()[id.index()].abs();
        let at = |s: f64| {
            let mut alpha = *model.alpha();
            alpha[id.index()] += s * h;
            let m = Model::from_alpha(alpha, *model.aux(), model.condition(), model.law());
            metric_sensitivities(&m, condition, &ms.params, &[0.0], options)
        };
        let (up, down) = (at(1.0)?, at(-1.0)?);
        let flagged: Vec<bool> = (0..Metric::COUNT)
            .map(|m| up.readings[m].flag.is_some() || down.readings[m].flag.is_some())
            .collect();
        let column: Vec<Vec<f64>> = (0..Metric::COUNT)
            .map(|m| {
                (0..p)
                    .map(|i| (up.gradient[m][i] - down.gradient[m][i]) / (2.0 * h))
                    .collect()
            })
            .collect();
        columns.push((column, flagged));
    }
    let moments = Moments::new(&ms.params, tolerances, block);
    let mut mean = [f64::NAN; Metric::COUNT];
    let mut sigma = [f64::NAN; Metric::COUNT];
    for m in 0..Metric::COUNT {
        if ms.readings[m].flag.is_some() || columns.iter().any(|(_, f)| f[m]) {
            continue;
        }
        let hess = |i: usize, j: usize| 0.5 * (columns[j].0[m][i] + columns[i].0[m][j]);
        let (shift, var) = moments.of_in(block, |i| ms.gradient[m][i], hess);
        mean[m] = ms.readings[m].value + shift;
        sigma[m] = var.sqrt();
    }
    Ok((mean, sigma))
}
