//! Step-response metrics: one definition for every command, table and figure.
//!
//! Section 4.1 of the paper: "the rise time was regarded as the evaluation index ... the
//! time when the initial value reaches 90% of the steady-state value". The metrics are
//! defined and read once, here ([`read_metrics`], module `reading`: the state solved at
//! [`METRIC_DT`], crossings and extrema refined on the quintic Hermite interpolant, the
//! steady-state value φ2(T); the Monte Carlo samples' at their solves' own steps,
//! [`metrics_on_steps`]), and differentiated here ([`metric_sensitivities`]).
//! [`StepMetrics`] is the same reading in the units of `metrics.csv`, with each chamber's
//! peak beside; `hhra simulate`, the study and the report read it, the review, the global
//! indices and the frequency review read the readings themselves.
//!
//! [`rise_time`] reads the same definition off a sampled response that has no model
//! behind it (a measured one), linearly between the samples.

use crate::condition::Condition;
use crate::error::SolveError;
use crate::model::Model;
mod reading;

pub use reading::{
    Flag, METRIC_DT, Metric, MetricReading, Reading, metric_grid, metrics_of, metrics_on_steps,
    phi2_on_steps, read_metrics,
};
pub(crate) use reading::{chamber_peaks, metrics_in_place, phi2_in_place};

use crate::params::ParamId;
use crate::sensitivity::{Sensitivities, SensitivityOptions, first_order};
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
        let [peak_p1_pa, peak_p2_pa] = chamber_peaks(model, solution);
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
}

/// The first-order change of the rise time (s) when each parameter is raised by δα_j:
/// δα_j ∂t_r/∂α_j, `gradient` being the review's ∂t_r/∂α in ms per SI unit
/// ([`MetricSensitivities::gradient`], which holds the implicit-function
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
/// solve ([`metric_sensitivities`]), δα_j = `perturbation`·α_j.
pub fn rise_time_changes_of(
    model: &Model,
    condition: &Condition,
    params: &[ParamId],
    options: &SensitivityOptions,
) -> Result<Vec<f64>, SolveError> {
    let ms = metric_sensitivities(model, condition, params, &[0.0], options)?;
    Ok(rise_time_changes(
        &ms.gradient[Metric::RiseTime.index()],
        &ms.sensitivities.delta,
    ))
}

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

    /// The position of output time `t` (one of the grid's or the metrics' times) among the
    /// solved ones.
    pub fn index_of(&self, t: f64) -> usize {
        time_index(&self.sensitivities.t, t)
    }
}

/// The position of `t` in the increasing `times` (the last one for t beyond them).
fn time_index(times: &[f64], t: f64) -> usize {
    times.partition_point(|&s| s < t).min(times.len() - 1)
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
    let command_at_end = condition.command_rad(times[end]);
    let gradient = readings
        .iter()
        .map(|r| {
            let k = time_index(&times, r.t);
            let x = (&sensitivities.x[k], &sensitivities.x[end]);
            (0..params.len())
                .map(|j| {
                    let l = &sensitivities.lambda[j];
                    r.gradient(command_at_end, x, (&l[k], &l[end]))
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

/// The tracking error of a solution of `model` under any command: the largest |u(t) − φ2(t)|
/// over its output times and u(T) − φ2(T) at the last (rad).
pub fn tracking_error(model: &Model, solution: &Solution) -> (f64, f64) {
    let error: Vec<f64> = solution
        .t
        .iter()
        .zip(solution.component(0))
        .map(|(&t, phi)| model.input(t) - phi)
        .collect();
    let worst = error.iter().fold(0.0_f64, |m, e| m.max(e.abs()));
    (worst, error.last().copied().unwrap_or(f64::NAN))
}
