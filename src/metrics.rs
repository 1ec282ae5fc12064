//! Step-response metrics on the output grid (section 4.1: "the rise time was regarded as
//! the evaluation index ... the time when the initial value reaches 90% of the
//! steady-state value").
//!
//! The steady-state value is φ2 at the horizon. Crossing times are interpolated linearly
//! between output points, so on the paper's 1 ms grid they resolve well below 1 ms.

use crate::condition::Condition;
use crate::sensitivity::Sensitivities;
use crate::solver::Solution;

/// Metrics of one step response.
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
    /// u − φ2(T) (rad).
    pub final_error_rad: f64,
    /// Largest p1 on the grid (Pa).
    pub peak_p1_pa: f64,
    /// Largest p2 on the grid (Pa).
    pub peak_p2_pa: f64,
}

/// Time at which φ2 first reaches 90% of its final value, interpolated linearly between
/// samples (s); NaN if it never does. Works on any sampled response, e.g. a measured one.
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
    /// Metrics of a solution of the HHRA model under `condition`.
    pub fn new(solution: &Solution, condition: &Condition) -> Self {
        let t = &solution.t;
        let phi = solution.component(0);
        let last = phi.last().copied().unwrap_or(f64::NAN);
        let rise_time_s = rise_time(t, &phi);
        let peak = phi
            .iter()
            .fold(f64::NEG_INFINITY, |m, &v| m.max(v * last.signum()));
        let overshoot_pct = ((peak - last.abs()) / last.abs() * 100.0).max(0.0);
        let band = 0.02 * last.abs();
        let settling_time_s = phi
            .iter()
            .zip(t)
            .rev()
            .find(|(p, _)| (**p - last).abs() > band)
            .map(|(_, &tt)| tt)
            .unwrap_or(0.0);
        let max = |j: usize| {
            solution
                .component(j)
                .into_iter()
                .fold(f64::NEG_INFINITY, f64::max)
        };
        Self {
            rise_time_s,
            overshoot_pct,
            settling_time_s,
            final_phi2_rad: last,
            final_error_rad: condition.amplitude_rad() - last,
            peak_p1_pa: max(4),
            peak_p2_pa: max(5),
        }
    }
}

/// The first-order change of the 90% rise time (s) when each parameter of `s` is raised by
/// its perturbation δα_j (10% by default), in the order of `s.params`.
///
/// The rise time t_r solves φ2(t_r) = 0.9 φ2(T), so by the implicit-function theorem a
/// change δφ2 moves it by −δφ2(t_r)/φ̇2(t_r) (the change of the target 0.9 δφ2(T) is left
/// out, as the paper's rise time is read against the nominal final value). δφ2 = λ_1 δα
/// (eq. 22) and φ̇2 are interpolated linearly at t_r between the output points, like
/// [`rise_time`]. NaN if the response never reaches 90%.
pub fn rise_time_sensitivity(s: &Sensitivities) -> Vec<f64> {
    let phi: Vec<f64> = s.x.iter().map(|x| x[0]).collect();
    let tr = rise_time(&s.t, &phi);
    if !tr.is_finite() || s.t.len() < 2 {
        return vec![f64::NAN; s.params.len()];
    }
    let k = s.t.partition_point(|t| *t < tr).clamp(1, s.t.len() - 1);
    let w = (tr - s.t[k - 1]) / (s.t[k] - s.t[k - 1]);
    let lerp = |a: f64, b: f64| a + w * (b - a);
    let rate = lerp(s.x[k - 1][1], s.x[k][1]);
    (0..s.params.len())
        .map(|j| {
            let dphi = lerp(s.lambda[j][k - 1][0], s.lambda[j][k][0]) * s.delta[j];
            -dphi / rate
        })
        .collect()
}
