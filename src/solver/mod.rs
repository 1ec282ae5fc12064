//! Initial-value solvers: one [`solve`] call, the method passed as a value.
//!
//! ```
//! use hhra::prelude::*;
//! let model = Model::new(&Params::paper(), &Condition::table2(9)?, OrificeLaw::SignedRoot)?;
//! let t = Condition::table2(9)?.output_times();
//! let sol = solve(&model, &model.initial_state(), &t, Method::Dopri5, &SolveOptions::default())?;
//! assert_eq!(sol.t.len(), 301);
//! println!("{} steps, {} RHS evaluations", sol.stats.steps, sol.stats.rhs_evals);
//! # Ok::<(), hhra::Error>(())
//! ```
//!
//! Three methods:
//! - [`Method::Rk4`]: classical fourth-order Runge–Kutta with a fixed step, the paper's
//!   method (section 3.2). Each output interval is split into ⌈Δt_out/h⌉ equal steps, so
//!   outputs fall on steps and the step actually taken is at most `step`.
//! - [`Method::Dopri5`]: the Dormand–Prince 5(4) embedded pair with PI step-size
//!   control and its fourth-order dense output (Hairer, Nørsett & Wanner I, II.5-6).
//! - [`Method::Sdirk4`]: the L-stable five-stage SDIRK of order 4 with an embedded
//!   order-3 solution (Hairer & Wanner II, Table IV.6.5, γ = 1/4). Each stage solves
//!   Y = s + hγ f(Y) by simplified Newton with the matrix I − hγJ, J = ∂f/∂y from the
//!   system (dual numbers for the HHRA model), assembled as a `faer` sparse matrix whose
//!   symbolic LU is computed once per solve; the numeric LU is redone when J or h
//!   changes. Steps end on output times, so no interpolation error is added.
//!
//! Error control (both adaptive methods) uses the weighted RMS norm
//! $\|e\| = \sqrt{\tfrac1n\sum_i (e_i / (a_i + r\max(|y_i|, |\hat y_i|)))^2}$ with r = `rtol`
//! and a_i = `atol_i`, by default r·scale_i with the system's [`OdeSystem::scale`].
//!
//! A solve that cannot meet its tolerance returns a [`SolveError`] naming the reason and
//! the time reached; a non-finite state is an error, never an output.

mod dopri5;
mod rk4;
mod sdirk4;
mod sparse_lu;

pub use sparse_lu::NewtonMatrix;

use crate::error::SolveError;

/// A first-order system y' = f(t, y) of fixed dimension.
pub trait OdeSystem {
    /// Dimension n.
    fn dim(&self) -> usize;

    /// f(t, y) into `dy` (both of length n).
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]);

    /// Typical magnitude of each component: the default absolute tolerance is
    /// `rtol · scale_i`. Default: all ones.
    fn scale(&self) -> Vec<f64> {
        vec![1.0; self.dim()]
    }

    /// Structurally non-zero entries (row, col) of ∂f/∂y. Default: dense.
    fn jacobian_pattern(&self) -> Vec<(usize, usize)> {
        let n = self.dim();
        (0..n).flat_map(|r| (0..n).map(move |c| (r, c))).collect()
    }

    /// ∂f/∂y at (t, y), one value per entry of [`OdeSystem::jacobian_pattern`], in its
    /// order. Only the implicit method calls it.
    fn jacobian(&self, t: f64, y: &[f64], values: &mut [f64]);

    /// Rejects a state outside the physical domain. Called after every accepted step.
    fn check_state(&self, _t: f64, _y: &[f64]) -> Result<(), SolveError> {
        Ok(())
    }
}

/// The integration method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Classical RK4 with a fixed step of at most `step` seconds.
    Rk4 {
        /// Largest step (s).
        step: f64,
    },
    /// Dormand–Prince 5(4), adaptive, dense output.
    Dopri5,
    /// L-stable SDIRK 4(3), adaptive, sparse Newton.
    Sdirk4,
}

impl Method {
    /// RK4's default step, 5e-6 s (60,000 steps over 0.3 s): φ2 within about 6e-8 rad of
    /// a rtol-1e-13 reference at all nine conditions, the accuracy of the adaptive methods
    /// at rtol 1e-8. (1e-5 s is already stable but only reaches 9e-7 rad under load.)
    pub const RK4_DEFAULT_STEP: f64 = 5e-6;

    /// Name on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Rk4 { .. } => "rk4",
            Method::Dopri5 => "dopri5",
            Method::Sdirk4 => "sdirk4",
        }
    }

    /// Parses a command-line name; RK4 gets `rk4_step`.
    pub fn from_name(name: &str, rk4_step: f64) -> Option<Method> {
        match name {
            "rk4" => Some(Method::Rk4 { step: rk4_step }),
            "dopri5" => Some(Method::Dopri5),
            "sdirk4" => Some(Method::Sdirk4),
            _ => None,
        }
    }
}

/// Options of the adaptive methods (RK4 ignores all but `max_steps`).
#[derive(Debug, Clone, PartialEq)]
pub struct SolveOptions {
    /// Relative tolerance (default: 1e-8).
    pub rtol: f64,
    /// Absolute tolerance per component (default: `rtol · scale`).
    pub atol: Option<Vec<f64>>,
    /// First step (default: Hairer's estimate from f at t0).
    pub initial_step: Option<f64>,
    /// Largest step (default: the whole interval).
    pub max_step: Option<f64>,
    /// Most steps before giving up (default: 10,000,000).
    pub max_steps: usize,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            rtol: 1e-8,
            atol: None,
            initial_step: None,
            max_step: None,
            max_steps: 10_000_000,
        }
    }
}

impl SolveOptions {
    /// Default options with relative tolerance `rtol`.
    pub fn with_rtol(rtol: f64) -> Self {
        Self {
            rtol,
            ..Self::default()
        }
    }
}

/// Work done by a solve.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps (error test or Newton failure).
    pub rejected_steps: usize,
    /// Right-hand-side evaluations.
    pub rhs_evals: usize,
    /// Jacobian evaluations.
    pub jacobian_evals: usize,
    /// Numeric LU factorizations.
    pub lu_factorizations: usize,
    /// Linear solves with the LU factors.
    pub lu_solves: usize,
    /// Newton iterations.
    pub newton_iterations: usize,
}

/// States on the output grid, and the work it took.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Output times.
    pub t: Vec<f64>,
    /// States, row-major: `y[k * dim .. (k + 1) * dim]` is the state at `t[k]`.
    pub y: Vec<f64>,
    /// Dimension of the state.
    pub dim: usize,
    /// Work done.
    pub stats: Stats,
}

impl Solution {
    /// State at output index k.
    pub fn state(&self, k: usize) -> &[f64] {
        &self.y[k * self.dim..(k + 1) * self.dim]
    }

    /// Component j at every output time.
    pub fn component(&self, j: usize) -> Vec<f64> {
        self.y.iter().skip(j).step_by(self.dim).copied().collect()
    }

    /// The last state.
    pub fn final_state(&self) -> &[f64] {
        self.state(self.t.len() - 1)
    }
}

/// Integrates `system` from `y0` at `t_out[0]` and returns the states at every `t_out`.
///
/// `t_out` must be finite and strictly increasing with at least one entry.
pub fn solve(
    system: &impl OdeSystem,
    y0: &[f64],
    t_out: &[f64],
    method: Method,
    options: &SolveOptions,
) -> Result<Solution, SolveError> {
    check_inputs(system, y0, t_out, method, options)?;
    let mut out = Output::new(system.dim(), t_out.len());
    out.push(t_out[0], y0);
    let stats = match method {
        Method::Rk4 { step } => rk4::integrate(system, y0, t_out, step, options, &mut out)?,
        Method::Dopri5 => dopri5::integrate(system, y0, t_out, options, &mut out)?,
        Method::Sdirk4 => sdirk4::integrate(system, y0, t_out, options, &mut out)?,
    };
    Ok(Solution {
        t: t_out.to_vec(),
        y: out.y,
        dim: system.dim(),
        stats,
    })
}

fn check_inputs(
    system: &impl OdeSystem,
    y0: &[f64],
    t_out: &[f64],
    method: Method,
    options: &SolveOptions,
) -> Result<(), SolveError> {
    let bad = |field, value, allowed| {
        Err(SolveError::InvalidOption {
            field,
            value,
            allowed,
        })
    };
    if y0.len() != system.dim() {
        return bad("y0.len", y0.len() as f64, "the system's dimension");
    }
    if let Some(k) = y0.iter().position(|v| !v.is_finite()) {
        return Err(SolveError::NonFinite {
            t: t_out.first().copied().unwrap_or(0.0),
            component: k,
        });
    }
    if t_out.is_empty() {
        return bad("t_out.len", 0.0, "at least one output time");
    }
    if let Some(&t) = t_out.iter().find(|t| !t.is_finite()) {
        return bad("t_out", t, "finite and strictly increasing");
    }
    if let Some(w) = t_out.windows(2).find(|w| w[1] <= w[0]) {
        return bad("t_out", w[1], "finite and strictly increasing");
    }
    if !(options.rtol > 0.0 && options.rtol < 1.0) {
        return bad("rtol", options.rtol, "(0, 1)");
    }
    if let Some(atol) = &options.atol {
        if atol.len() != system.dim() {
            return bad("atol.len", atol.len() as f64, "the system's dimension");
        }
        if let Some(&a) = atol.iter().find(|a| !(**a > 0.0 && a.is_finite())) {
            return bad("atol", a, "(0, ∞) for every component");
        }
    }
    for (field, v) in [
        ("initial_step", options.initial_step),
        ("max_step", options.max_step),
    ] {
        if let Some(v) = v
            && !(v > 0.0 && v.is_finite())
        {
            return bad(field, v, "(0, ∞) s");
        }
    }
    if let Method::Rk4 { step } = method
        && !(step > 0.0 && step.is_finite())
    {
        return bad("step", step, "(0, ∞) s");
    }
    Ok(())
}

/// Output buffer shared by the methods.
struct Output {
    y: Vec<f64>,
}

impl Output {
    fn new(dim: usize, n: usize) -> Self {
        Self {
            y: Vec::with_capacity(dim * n),
        }
    }

    fn push(&mut self, _t: f64, y: &[f64]) {
        self.y.extend_from_slice(y);
    }
}

/// Relative and absolute tolerances of one solve.
struct Tolerances {
    rtol: f64,
    atol: Vec<f64>,
}

impl Tolerances {
    /// The user's absolute tolerances, or rtol·scale.
    fn new(system: &impl OdeSystem, options: &SolveOptions) -> Self {
        let atol = options
            .atol
            .clone()
            .unwrap_or_else(|| system.scale().iter().map(|s| s * options.rtol).collect());
        Self {
            rtol: options.rtol,
            atol,
        }
    }

    /// Weighted RMS norm of `e` against the tolerances at states `y0`, `y1`.
    fn norm(&self, e: &[f64], y0: &[f64], y1: &[f64]) -> f64 {
        let sum: f64 = e
            .iter()
            .zip(y0.iter().zip(y1))
            .zip(&self.atol)
            .map(|((e, (a, b)), at)| {
                let w = at + self.rtol * a.abs().max(b.abs());
                (e / w) * (e / w)
            })
            .sum();
        (sum / e.len() as f64).sqrt()
    }
}

/// Errors on a non-finite component, then asks the system about its domain.
fn check_state(system: &impl OdeSystem, t: f64, y: &[f64]) -> Result<(), SolveError> {
    if let Some(component) = y.iter().position(|v| !v.is_finite()) {
        return Err(SolveError::NonFinite { t, component });
    }
    system.check_state(t, y)
}

/// Hairer's initial step estimate (Solving ODEs I, II.4) for a method of order `order`.
fn initial_step(
    system: &impl OdeSystem,
    t0: f64,
    y0: &[f64],
    f0: &[f64],
    order: i32,
    tol: &Tolerances,
    stats: &mut Stats,
) -> f64 {
    let n = y0.len();
    let w: Vec<f64> = (0..n)
        .map(|i| tol.atol[i] + tol.rtol * y0[i].abs())
        .collect();
    let rms =
        |v: &[f64]| (v.iter().zip(&w).map(|(v, w)| (v / w).powi(2)).sum::<f64>() / n as f64).sqrt();
    let (d0, d1) = (rms(y0), rms(f0));
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    let y1: Vec<f64> = (0..n).map(|i| y0[i] + h0 * f0[i]).collect();
    let mut f1 = vec![0.0; n];
    system.rhs(t0 + h0, &y1, &mut f1);
    stats.rhs_evals += 1;
    let df: Vec<f64> = (0..n).map(|i| (f1[i] - f0[i]) / h0).collect();
    let d2 = rms(&df);
    let h1 = if d1.max(d2) <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).powf(1.0 / (order as f64 + 1.0))
    };
    (100.0 * h0).min(h1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y' = λ y, y(0) = 1 with a complex-free λ < 0.
    struct Decay(f64);
    impl OdeSystem for Decay {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = self.0 * y[0];
        }
        fn jacobian(&self, _t: f64, _y: &[f64], v: &mut [f64]) {
            v[0] = self.0;
        }
    }

    #[test]
    fn every_method_solves_decay() {
        let t: Vec<f64> = (0..=10).map(|k| k as f64 * 0.1).collect();
        for m in [Method::Rk4 { step: 1e-3 }, Method::Dopri5, Method::Sdirk4] {
            let s = solve(&Decay(-2.0), &[1.0], &t, m, &SolveOptions::with_rtol(1e-10)).unwrap();
            for (k, &tk) in t.iter().enumerate() {
                assert!((s.y[k] - (-2.0 * tk).exp()).abs() < 1e-9, "{m:?} at {tk}");
            }
        }
    }

    #[test]
    fn bad_options_are_errors() {
        let t = [0.0, 1.0];
        let o = SolveOptions::with_rtol(-1.0);
        assert!(matches!(
            solve(&Decay(-1.0), &[1.0], &t, Method::Dopri5, &o),
            Err(SolveError::InvalidOption { field: "rtol", .. })
        ));
        assert!(matches!(
            solve(
                &Decay(-1.0),
                &[1.0],
                &[1.0, 0.5],
                Method::Dopri5,
                &SolveOptions::default()
            ),
            Err(SolveError::InvalidOption { field: "t_out", .. })
        ));
        assert!(matches!(
            solve(
                &Decay(-1.0),
                &[f64::NAN],
                &t,
                Method::Sdirk4,
                &SolveOptions::default()
            ),
            Err(SolveError::NonFinite { .. })
        ));
    }

    #[test]
    fn too_many_steps_is_an_error() {
        let o = SolveOptions {
            max_steps: 5,
            ..SolveOptions::default()
        };
        for m in [Method::Rk4 { step: 1e-3 }, Method::Dopri5, Method::Sdirk4] {
            let r = solve(&Decay(-1.0), &[1.0], &[0.0, 10.0], m, &o);
            assert!(
                matches!(r, Err(SolveError::TooManySteps { .. })),
                "{m:?}: {r:?}"
            );
        }
    }
}
