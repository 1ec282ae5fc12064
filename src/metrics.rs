//! Step-response metrics: one definition for every command, table and figure.
//!
//! Section 4.1 of the paper: "the rise time was regarded as the evaluation index ... the
//! time when the initial value reaches 90% of the steady-state value". The metrics are
//! defined and read once, in the review's module `metric` ([`crate::review::read_metrics`]:
//! the state solved at [`METRIC_DT`], crossings and extrema refined on the quintic Hermite
//! interpolant, the steady-state value φ2(T)). [`StepMetrics`] is the same reading in the
//! units of `metrics.csv`, with each chamber's peak beside; `hhra simulate`, the study and
//! the report read it, the review and the global indices read the readings themselves.
//!
//! [`rise_time`] reads the same definition off a sampled response that has no model
//! behind it (a measured one), linearly between the samples.

use crate::condition::Condition;
use crate::error::SolveError;
use crate::model::Model;
use crate::review::{METRIC_DT, Metric, MetricReading, metric_grid, metrics_of};
use crate::solver::{Method, Solution, SolveOptions, solve};

/// Metrics of one step response, as the review reads them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMetrics {
    /// Time from 0 to 90% of the final value (s); NaN if never reached.
    pub rise_time_s: f64,
    /// (max φ2 − φ2(T)) / |φ2(T)|, in percent (0 for a monotone response).
    pub overshoot_pct: f64,
    /// Last time φ2 is outside ±2% of φ2(T) (s).
    pub settling_time_s: f64,
    /// φ2(T) (rad).
    pub final_phi2_rad: f64,
    /// u(T) − φ2(T) (rad): signed, its magnitude the review's final error.
    pub final_error_rad: f64,
    /// |u(T) − φ2(T)| (°): the review's `final_error_deg`.
    pub final_error_deg: f64,
    /// Largest p1 over [0, T] (Pa).
    pub peak_p1_pa: f64,
    /// Largest p2 over [0, T] (Pa).
    pub peak_p2_pa: f64,
    /// The larger of the two (MPa): the review's `peak_pressure_mpa`.
    pub peak_pressure_mpa: f64,
    /// The smallest chamber pressure over [0, T] (MPa): the review's `min_pressure_mpa`.
    pub min_pressure_mpa: f64,
}

/// Time at which a sampled φ2 first reaches 90% of its last value, interpolated linearly
/// between samples (s); NaN if it never does: the rise time's definition read off a
/// response without a model behind it, e.g. a measured one (a model's is
/// [`StepMetrics::rise_time_s`]).
pub fn rise_time(t: &[f64], phi: &[f64]) -> f64 {
    let Some(&last) = phi.last() else {
        return f64::NAN;
    };
    let target = 0.9 * last;
    phi.windows(2)
        .zip(t.windows(2))
        .find(|(p, _)| {
            (p[0] - target) * last.signum() < 0.0 && (p[1] - target) * last.signum() >= 0.0
        })
        .map(|(p, tt)| tt[0] + (target - p[0]) / (p[1] - p[0]) * (tt[1] - tt[0]))
        .unwrap_or(f64::NAN)
}

impl StepMetrics {
    /// The metrics of `model` under `condition`, solved with `method` and `options` on
    /// [`metric_grid`] at [`METRIC_DT`] and read as the review reads them.
    pub fn of(
        model: &Model,
        condition: &Condition,
        method: Method,
        options: &SolveOptions,
    ) -> Result<Self, SolveError> {
        let grid = metric_grid(condition, METRIC_DT);
        let solution = solve(model, &model.initial_state(), &grid, method, options)?;
        Ok(Self::from_solution(model, condition, &solution))
    }

    /// The metrics of a solution of `model` on a fine grid ([`metric_grid`]).
    pub fn from_solution(model: &Model, condition: &Condition, solution: &Solution) -> Self {
        let readings = metrics_of(model, condition, solution);
        let value = |m: Metric| readings[m.index()].value;
        let final_phi2_rad = solution.y[(solution.t.len() - 1) * solution.dim];
        let [peak_p1_pa, peak_p2_pa] = crate::review::chamber_peaks(model, solution);
        Self {
            rise_time_s: value(Metric::RiseTime) / 1e3,
            overshoot_pct: value(Metric::Overshoot),
            settling_time_s: value(Metric::SettlingTime) / 1e3,
            final_phi2_rad,
            final_error_rad: condition.command_rad(condition.horizon_s) - final_phi2_rad,
            final_error_deg: value(Metric::FinalError),
            peak_p1_pa,
            peak_p2_pa,
            peak_pressure_mpa: value(Metric::PeakPressure),
            min_pressure_mpa: value(Metric::MinPressure),
        }
    }

    /// The readings behind these metrics (for their flags), from the same solve.
    pub fn readings(
        model: &Model,
        condition: &Condition,
        method: Method,
        options: &SolveOptions,
    ) -> Result<Vec<MetricReading>, SolveError> {
        crate::review::read_metrics(model, condition, method, options)
    }
}

/// The first-order change of the rise time (s) when each parameter is raised by δα_j:
/// δα_j ∂t_r/∂α_j, `gradient` being the review's ∂t_r/∂α in ms per SI unit
/// ([`crate::review::MetricSensitivities::gradient`], which holds the implicit-function
/// derivative with the moving target 0.9 φ2(T) in it) and `delta` the δα_j. NaN where the
/// rise time has no derivative.
pub fn rise_time_changes(gradient_ms: &[f64], delta: &[f64]) -> Vec<f64> {
    gradient_ms
        .iter()
        .zip(delta)
        .map(|(g, d)| g * d / 1e3)
        .collect()
}

/// [`rise_time_changes`] of `params` for `model` under `condition`: one metric-sensitivity
/// solve ([`crate::review::metric_sensitivities`]), δα_j = `perturbation`·α_j.
pub fn rise_time_changes_of(
    model: &Model,
    condition: &Condition,
    params: &[crate::params::ParamId],
    options: &crate::sensitivity::SensitivityOptions,
) -> Result<Vec<f64>, SolveError> {
    let ms = crate::review::metric_sensitivities(model, condition, params, &[0.0], options)?;
    Ok(rise_time_changes(
        &ms.gradient[Metric::RiseTime.index()],
        &ms.sensitivities.delta,
    ))
}
