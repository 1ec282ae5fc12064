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
//! Five methods:
//! - [`Method::Rk4`]: classical fourth-order Runge–Kutta with a fixed step, the paper's
//!   method (section 3.2). Each output interval is split into ⌈Δt_out/h⌉ equal steps, so
//!   outputs fall on steps and the step actually taken is at most `step`.
//! - [`Method::Dopri5`]: the Dormand–Prince 5(4) embedded pair with PI step-size
//!   control and its fourth-order dense output (Hairer, Nørsett & Wanner I, II.5-6).
//! - [`Method::Dop853`]: the Dormand–Prince 8(5,3) pair with its seventh-order dense
//!   output (ibid., II.10), its steps controlled by the fifth-order estimate alone (module
//!   `dop853` says why). Twelve stages a step, but on the HHRA it takes a third to a
//!   quarter of DOPRI5's steps; the default of the sensitivity solvers.
//! - [`Method::Sdirk4`]: the L-stable five-stage SDIRK of order 4 with an embedded
//!   order-3 solution (Hairer & Wanner II, Table IV.6.5, γ = 1/4). Each stage solves
//!   Y = s + hγ f(Y) by simplified Newton with the matrix I − hγJ, J = ∂f/∂y from the
//!   system (dual numbers for the HHRA model), assembled as a `faer` sparse matrix whose
//!   symbolic LU is computed once per solve; the numeric LU is redone when J or h
//!   changes. Outputs between steps are cubic Hermite interpolants.
//! - [`Method::Auto`]: DOPRI5 while its steps are set by accuracy, SDIRK4 where they are set
//!   by stability. DOPRI5 tests h·ρ (ρ the dominant eigenvalue from its last two stages)
//!   every fourth step and hands over once a running mean exceeds 1.2; SDIRK4 hands back
//!   when 20 of its steps in a row are shorter than DOPRI5's last, or a failed step would
//!   be, and each hand-back doubles the tests before the next switch. On the HHRA under load
//!   the switch comes 20-30 ms into the step response, after which SDIRK4 needs ~250 steps
//!   to 0.3 s where DOPRI5 needs ~1,800 (condition 9: 1,679 steps in all against 3,210); over
//!   a 2 s horizon the sensitivities take a sixth of DOPRI5's time. Where it pays least:
//!   at conditions 1 and 4 (45°, no load and 100 N·m) the sensitivities' error holds SDIRK4
//!   to 0.4-0.9 of DOPRI5's step to the end (their error estimate jumps by 10-100× from
//!   step to step at the 2.6 kHz period), so SDIRK4 hands back five times and DOPRI5 does
//!   most of the tail (measured at rtol 1e-8, with the phases printed). At tight tolerances
//!   (rtol ≤ 1e-9) SDIRK4, of order 4, is accuracy-bound too, and Auto is within 10% of
//!   DOPRI5. [`solve`] uses the system's sparse Newton matrix ([`SparseNewton`]); the
//!   sensitivity solver its own ([`crate::sensitivity`]).
//!
//! **Quadratures of |g|.** Components that integrate an absolute value (the sensitivity
//! indices; [`OdeSystem::abs_integrands`]) get their increment corrected on steps where g
//! changes sign, which no Runge–Kutta weight integrates better than O(h²) (module
//! `abs_quadrature`).
//!
//! Error control (the adaptive methods) uses the weighted RMS norm
//! $\|e\| = \sqrt{\tfrac1n\sum_i (e_i / (a_i + r\max(|y_i|, |\hat y_i|)))^2}$ with r = `rtol`
//! and a_i = `atol_i`, by default r·scale_i with the system's [`OdeSystem::scale`].
//!
//! A solve that cannot meet its tolerance returns a [`SolveError`] naming the reason and
//! the time reached; a non-finite state is an error, never an output.

pub(crate) mod abs_quadrature;
pub(crate) mod dop853;
pub(crate) mod dopri5;
mod explicit_rk;
mod model_system;
mod rk4;
pub(crate) mod sdirk4;
mod sparse_lu;
mod stage_sum;
mod step_log;

pub use model_system::check_stroke;
pub use sparse_lu::NewtonMatrix;
pub(crate) use sparse_lu::csc_pattern;
pub use step_log::StepPoints;
pub(crate) use step_log::{StepLog, recycle};

use crate::error::SolveError;
use crate::scalar::Scalar;

/// A first-order system y' = f(t, y) of fixed dimension, over numbers of type `T`
/// (`f64`, or a dual number for discretize-then-differentiate).
pub trait OdeSystem<T: Scalar = f64> {
    /// Dimension n.
    fn dim(&self) -> usize;

    /// f(t, y) into `dy` (both of length n).
    fn rhs(&self, t: f64, y: &[T], dy: &mut [T]);

    /// f(t, y) without the quadratures' rates: the last [`OdeSystem::quadratures`] entries
    /// of `dy` may be left as they were. The methods call it for the stages whose weights
    /// in the solution and the dense output are zero, where those rates would never be
    /// read (four of DOP853's twelve). Default: [`OdeSystem::rhs`].
    fn rhs_without_quadratures(&self, t: f64, y: &[T], dy: &mut [T]) {
        self.rhs(t, y, dy);
    }

    /// Typical magnitude of each component: the default absolute tolerance is
    /// `rtol · scale_i`. Default: all ones.
    fn scale(&self) -> Vec<f64> {
        vec![1.0; self.dim()]
    }

    /// How many leading components the step-size control looks at (default: all). The
    /// rest (e.g. quadratures) are integrated with the same steps but do not steer them.
    fn controlled_dim(&self) -> usize {
        self.dim()
    }

    /// Into how many equal, consecutive groups the controlled components fall (default
    /// one): independent systems integrated on one step sequence (several Monte Carlo
    /// samples), each of which must meet the tolerances by itself. The error norm is then
    /// the largest group's weighted RMS norm rather than the RMS over all, which would
    /// let one group's error hide among the others'. Must divide
    /// [`OdeSystem::controlled_dim`].
    fn error_groups(&self) -> usize {
        1
    }

    /// Whether the [`OdeSystem::error_groups`] are interleaved rather than consecutive
    /// (default `false`): component i of group g is then i·groups + g, as in a batch
    /// solved in lanes ([`crate::scalar::Lanes`]). Each group's sum runs over its
    /// components in the same order either way, so the norm is bitwise the consecutive
    /// layout's.
    fn interleaved_error_groups(&self) -> bool {
        false
    }

    /// Rejects a state outside the physical domain. Called after every accepted step.
    fn check_state(&self, _t: f64, _y: &[T]) -> Result<(), SolveError> {
        Ok(())
    }

    /// How many trailing components are quadratures (default none): `rhs` must not read
    /// them, and they must not be controlled. DOPRI5 then forms its intermediate stage
    /// values without them (a fifth of the stage sums of the sensitivity systems).
    fn quadratures(&self) -> usize {
        0
    }

    /// If the quadratures integrate absolute values, |g_i(y)| with g linear and homogeneous
    /// in y (the sensitivity indices): writes the signed g(y) into `g` (one entry per
    /// quadrature) and returns `true`. The explicit methods then take the increment of a
    /// step over which g_i changes sign from the cubic Hermite interpolant of g_i, exact
    /// between its roots (module `solver::abs_quadrature`). Default: `false`.
    fn abs_integrands(&self, _y: &[T], _g: &mut [f64]) -> bool {
        false
    }

    /// The single integrand g_i(y) of [`OdeSystem::abs_integrands`] (the correction reads
    /// the rates ġ_i = g_i(f) only where g_i changes sign). Must be implemented with it.
    fn abs_integrand(&self, _y: &[T], _i: usize) -> f64 {
        unreachable!("abs_integrand without abs_integrands")
    }

    /// The system's ∂f/∂y, if it supplies one: the implicit methods (SDIRK4 and Auto) need
    /// it, and [`solve`] refuses them with a typed error for a system without. A system that
    /// implements [`ImplicitSystem`] returns `Some(self)`; the explicit methods never ask.
    /// Default: `None`.
    fn implicit(&self) -> Option<&dyn ImplicitSystem> {
        None
    }

    /// Called by every method once per accepted step [t0, t1], with the states and their
    /// derivatives f at both ends (after the step's quadrature corrections), in order. For
    /// functionals a system accumulates on the steps itself instead of as quadrature
    /// components (the Hessian columns' indices). Default: nothing.
    fn step_accepted(&self, _ends: StepEnds<'_, T>) {}
}

/// Both ends of an accepted step: times, states and derivatives.
#[derive(Debug, Clone, Copy)]
pub struct StepEnds<'a, T = f64> {
    /// t_n and t_{n+1}.
    pub t: (f64, f64),
    /// y_n and y_{n+1}.
    pub y: (&'a [T], &'a [T]),
    /// f(t_n, y_n) and f(t_{n+1}, y_{n+1}).
    pub f: (&'a [T], &'a [T]),
}

/// A system the implicit methods can solve: it also supplies ∂f/∂y. Its
/// [`OdeSystem::implicit`] returns `Some(self)`, so that [`solve`] finds the Jacobian.
pub trait ImplicitSystem: OdeSystem<f64> {
    /// Structurally non-zero entries (row, col) of ∂f/∂y. Default: dense.
    fn jacobian_pattern(&self) -> Vec<(usize, usize)> {
        let n = self.dim();
        (0..n).flat_map(|r| (0..n).map(move |c| (r, c))).collect()
    }

    /// ∂f/∂y at (t, y), one value per entry of [`ImplicitSystem::jacobian_pattern`], in
    /// its order.
    fn jacobian(&self, t: f64, y: &[f64], values: &mut [f64]);
}

/// The linear algebra of an implicit method: ∂f/∂y at a point, and solves with the Newton
/// matrix I − hγ·∂f/∂y. [`SparseNewton`] does it for any [`ImplicitSystem`] with `faer`;
/// a system with more structure can do it cheaper (the sensitivity systems do, blockwise).
pub trait NewtonSolve {
    /// Evaluates J = ∂f/∂y at (t, y) and keeps it.
    fn jacobian(&mut self, t: f64, y: &[f64]);
    /// Factorizes I − hγJ with the kept J; `false` if it is singular.
    fn factorize(&mut self, h_gamma: f64) -> bool;
    /// v ← (I − hγJ)⁻¹ v with the latest factorization.
    fn solve_in_place(&mut self, v: &mut [f64]);
}

/// [`NewtonSolve`] of an [`ImplicitSystem`]: its Jacobian pattern and values as a `faer`
/// sparse [`NewtonMatrix`].
pub struct SparseNewton<'a, S: ?Sized> {
    system: &'a S,
    jacobian: Vec<f64>,
    matrix: NewtonMatrix,
}

impl<'a, S: ImplicitSystem + ?Sized> SparseNewton<'a, S> {
    /// The Newton matrix on the system's pattern (symbolic LU computed here, once); a
    /// pattern with an entry outside the system's dimension is refused.
    pub fn new(system: &'a S) -> Result<Self, SolveError> {
        let pattern = system.jacobian_pattern();
        Ok(Self {
            system,
            jacobian: vec![0.0; pattern.len()],
            matrix: NewtonMatrix::new(system.dim(), &pattern)?,
        })
    }

    /// The factorized matrix, for multi-column solves.
    pub(crate) fn matrix(&mut self) -> &mut NewtonMatrix {
        &mut self.matrix
    }
}

impl<S: ImplicitSystem + ?Sized> NewtonSolve for SparseNewton<'_, S> {
    fn jacobian(&mut self, t: f64, y: &[f64]) {
        self.system.jacobian(t, y, &mut self.jacobian);
    }
    fn factorize(&mut self, h_gamma: f64) -> bool {
        self.matrix.factorize(&self.jacobian, h_gamma)
    }
    fn solve_in_place(&mut self, v: &mut [f64]) {
        self.matrix.solve_in_place(v);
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
    /// Dormand–Prince 8(5,3), adaptive, dense output: fewer steps at tight tolerances.
    Dop853,
    /// L-stable SDIRK 4(3), adaptive, sparse Newton.
    Sdirk4,
    /// DOPRI5 while its steps are set by accuracy, SDIRK4 from where they are set by
    /// stability (stiffness detected) to the end.
    Auto,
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
            Method::Dop853 => "dop853",
            Method::Sdirk4 => "sdirk4",
            Method::Auto => "auto",
        }
    }

    /// Parses a command-line name; RK4 gets `rk4_step`.
    pub fn from_name(name: &str, rk4_step: f64) -> Option<Method> {
        match name {
            "rk4" => Some(Method::Rk4 { step: rk4_step }),
            "dopri5" => Some(Method::Dopri5),
            "dop853" => Some(Method::Dop853),
            "sdirk4" => Some(Method::Sdirk4),
            "auto" => Some(Method::Auto),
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
    /// Accepted steps of the implicit method (all of them for SDIRK4, those after the
    /// switch for [`Method::Auto`]).
    pub implicit_steps: usize,
}

impl std::ops::AddAssign for Stats {
    fn add_assign(&mut self, s: Stats) {
        self.steps += s.steps;
        self.rejected_steps += s.rejected_steps;
        self.rhs_evals += s.rhs_evals;
        self.jacobian_evals += s.jacobian_evals;
        self.lu_factorizations += s.lu_factorizations;
        self.lu_solves += s.lu_solves;
        self.newton_iterations += s.newton_iterations;
        self.implicit_steps += s.implicit_steps;
    }
}

/// States on the output grid, and the work it took.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution<T = f64> {
    /// Output times.
    pub t: Vec<f64>,
    /// States, row-major: `y[k * dim .. (k + 1) * dim]` is the state at `t[k]`.
    pub y: Vec<T>,
    /// Dimension of the state.
    pub dim: usize,
    /// Work done.
    pub stats: Stats,
}

impl<T: Copy> Solution<T> {
    /// State at output index k.
    pub fn state(&self, k: usize) -> &[T] {
        &self.y[k * self.dim..(k + 1) * self.dim]
    }

    /// Component j at every output time.
    pub fn component(&self, j: usize) -> Vec<T> {
        self.y.iter().skip(j).step_by(self.dim).copied().collect()
    }

    /// The last state.
    pub fn final_state(&self) -> &[T] {
        self.state(self.t.len() - 1)
    }
}

/// Integrates `system` from `y0` at `t_out[0]` and returns the states at every `t_out`.
///
/// `t_out` must be finite and strictly increasing with at least one entry. The explicit
/// methods need only the right-hand side; SDIRK4 and Auto also need ∂f/∂y, from the
/// system's [`OdeSystem::implicit`] (a system without one gets
/// [`SolveError::InvalidOption`] for them).
pub fn solve(
    system: &impl OdeSystem,
    y0: &[f64],
    t_out: &[f64],
    method: Method,
    options: &SolveOptions,
) -> Result<Solution, SolveError> {
    match method {
        Method::Sdirk4 | Method::Auto => {
            let implicit = system.implicit().ok_or(SolveError::InvalidOption {
                field: "method",
                value: f64::NAN,
                allowed: "rk4, dopri5 or dop853: this system supplies no Jacobian \
                          (implement ImplicitSystem and OdeSystem::implicit for sdirk4 and auto)",
            })?;
            solve_implicit(
                system,
                &mut SparseNewton::new(implicit)?,
                y0,
                t_out,
                method,
                options,
            )
        }
        _ => solve_explicit(system, y0, t_out, method, options),
    }
}

/// [`solve`] with SDIRK4 or [`Method::Auto`] and the Newton matrices of `newton`.
pub fn solve_implicit<N: NewtonSolve>(
    system: &impl OdeSystem,
    newton: &mut N,
    y0: &[f64],
    t_out: &[f64],
    method: Method,
    options: &SolveOptions,
) -> Result<Solution, SolveError> {
    check_inputs(system, y0, t_out, method, options)?;
    let mut out = Output::new(system.dim(), t_out.len());
    out.push(y0);
    let stats = match method {
        Method::Sdirk4 => {
            sdirk4::integrate_with(system, newton, y0, t_out, options, &mut out, &mut (), None)?.0
        }
        Method::Auto => {
            let mut phase = SdirkPhase { system, newton };
            integrate_auto(system, &mut phase, y0, t_out, options, &mut out)?
        }
        _ => {
            return Err(SolveError::InvalidOption {
                field: "method",
                value: f64::NAN,
                allowed: "sdirk4 or auto (rk4, dopri5 and dop853 are explicit)",
            });
        }
    };
    Ok(Solution {
        t: t_out.to_vec(),
        y: out.y,
        dim: system.dim(),
        stats,
    })
}

/// Where one method stopped and the next takes over ([`Method::Auto`]).
pub(crate) struct Handover<T> {
    pub(crate) t: f64,
    pub(crate) y: Vec<T>,
    /// The next step to try.
    pub(crate) h: f64,
    /// Index (into the phase's output times) of the first output not yet written.
    pub(crate) next_out: usize,
}

/// An implicit phase of [`Method::Auto`]: integrates from `y` at `t_out[0]`, writing the
/// outputs, until the end or, once its steps stay below `stop_below`, a handover back.
pub(crate) trait ImplicitPhase {
    fn run(
        &mut self,
        y: &[f64],
        t_out: &[f64],
        options: &SolveOptions,
        out: &mut Output<f64>,
        stop_below: f64,
    ) -> Result<(Stats, Option<Handover<f64>>), SolveError>;
}

/// SDIRK4 on the system itself.
struct SdirkPhase<'a, S, N> {
    system: &'a S,
    newton: &'a mut N,
}

impl<S: OdeSystem, N: NewtonSolve> ImplicitPhase for SdirkPhase<'_, S, N> {
    fn run(
        &mut self,
        y: &[f64],
        t_out: &[f64],
        options: &SolveOptions,
        out: &mut Output<f64>,
        stop_below: f64,
    ) -> Result<(Stats, Option<Handover<f64>>), SolveError> {
        let (system, newton) = (self.system, &mut *self.newton);
        sdirk4::integrate_with(
            system,
            newton,
            y,
            t_out,
            options,
            out,
            &mut (),
            Some(stop_below),
        )
    }
}

/// SDIRK4 hands back once its steps stay below this multiple of DOPRI5's last step before
/// the switch. An SDIRK4 step costs several DOPRI5 steps, but right after a switch its
/// steps are still growing: with 2× or 4× it handed back before they had grown, and the
/// nine conditions at rtol 1e-8 took 82-95 ms against 77 ms with 1×.
const SWITCH_BACK: f64 = 1.0;

/// [`Method::Auto`]: DOPRI5 until its stiffness test holds, then `implicit` from there
/// (with DOPRI5's next step as its first) until the end or until its steps shrink below
/// [`SWITCH_BACK`] of DOPRI5's, then DOPRI5 again, and so on. Each hand-back doubles the
/// stiffness tests DOPRI5 needs before it switches again: where the implicit method is
/// accuracy-bound too (tight tolerances: SDIRK4 is of order 4), the switching dies out.
pub(crate) fn integrate_auto(
    system: &impl OdeSystem,
    implicit: &mut impl ImplicitPhase,
    y0: &[f64],
    t_out: &[f64],
    options: &SolveOptions,
    out: &mut Output<f64>,
) -> Result<Stats, SolveError> {
    let rest = |times: &[f64], t: f64, next_out: usize| {
        let mut r = Vec::with_capacity(times.len() - next_out + 1);
        r.push(t);
        r.extend_from_slice(&times[next_out..]);
        r
    };
    let mut stats = Stats::default();
    let (mut times, mut y) = (t_out.to_vec(), y0.to_vec());
    let mut h = options.initial_step;
    let mut min_tests = dopri5::STIFF_TESTS;
    loop {
        let phase_options = |h: Option<f64>, stats: &Stats| SolveOptions {
            initial_step: h,
            max_steps: options.max_steps.saturating_sub(stats.steps),
            ..options.clone()
        };
        let explicit = phase_options(h, &stats);
        let stop = Some(min_tests);
        let (s, stiff) = dopri5::integrate_until_stiff(system, &y, &times, &explicit, out, stop)?;
        stats += s;
        let Some(stiff) = stiff else { break };
        times = rest(&times, stiff.t, stiff.next_out);
        let implicit_options = phase_options(Some(stiff.h), &stats);
        let stop_below = SWITCH_BACK * stiff.h;
        let (s, back) = implicit.run(&stiff.y, &times, &implicit_options, out, stop_below)?;
        stats += s;
        let Some(back) = back else { break };
        times = rest(&times, back.t, back.next_out);
        (y, h) = (back.y, Some(back.h));
        min_tests = min_tests.saturating_mul(2);
    }
    Ok(stats)
}

/// [`solve`] with an explicit method, over any number type: with dual numbers this is
/// discretize-then-differentiate (the step-size control looks at real parts only).
/// [`Method::Sdirk4`] and [`Method::Auto`] are refused here: they need Newton matrices
/// ([`solve_implicit`]).
pub fn solve_explicit<T: Scalar>(
    system: &impl OdeSystem<T>,
    y0: &[T],
    t_out: &[f64],
    method: Method,
    options: &SolveOptions,
) -> Result<Solution<T>, SolveError> {
    check_inputs(system, y0, t_out, method, options)?;
    let mut out = Output::new(system.dim(), t_out.len());
    let stats = integrate_explicit(system, y0, t_out, method, options, &mut out)?;
    Ok(Solution {
        t: t_out.to_vec(),
        y: out.y,
        dim: system.dim(),
        stats,
    })
}

/// [`solve_explicit`] of a system that holds several systems of `dim` states, one at each
/// of `places`: each one's own solution, written as the outputs are (without the whole
/// system's), in the order of `places`.
pub(crate) fn solve_explicit_split<T: Scalar>(
    system: &impl OdeSystem<T>,
    y0: &[T],
    t_out: &[f64],
    (method, options): (Method, &SolveOptions),
    (places, dim): (&[Place], usize),
) -> Result<Vec<Solution<T>>, SolveError> {
    check_inputs(system, y0, t_out, method, options)?;
    let mut out = Output::split(places, dim, t_out.len());
    let stats = integrate_explicit(system, y0, t_out, method, options, &mut out)?;
    Ok(out
        .parts
        .into_iter()
        .map(|(_, y)| Solution {
            t: t_out.to_vec(),
            y,
            dim,
            stats,
        })
        .collect())
}

/// y0 and every later output of an explicit method into `out`.
fn integrate_explicit<T: Scalar>(
    system: &impl OdeSystem<T>,
    y0: &[T],
    t_out: &[f64],
    method: Method,
    options: &SolveOptions,
    out: &mut Output<T>,
) -> Result<Stats, SolveError> {
    out.push(y0);
    match method {
        Method::Rk4 { step } => rk4::integrate(system, y0, t_out, step, options, out),
        Method::Dopri5 => dopri5::integrate(system, y0, t_out, options, out),
        Method::Dop853 => dop853::integrate(system, y0, t_out, options, out),
        Method::Sdirk4 | Method::Auto => Err(SolveError::InvalidOption {
            field: "method",
            value: f64::NAN,
            allowed: "rk4, dopri5 or dop853 (sdirk4 and auto need Newton matrices)",
        }),
    }
}

pub(crate) fn check_inputs<T: Scalar>(
    system: &impl OdeSystem<T>,
    y0: &[T],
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
    if let Some(k) = y0.iter().position(|v| !v.re().is_finite()) {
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

/// Output buffer shared by the methods: the states one after another, or, for a system
/// that holds several ([`solve_explicit_split`]), each one's states in its own buffer.
pub(crate) struct Output<T> {
    pub(crate) y: Vec<T>,
    /// Each part's place in the whole state and its outputs (none: the whole state is kept).
    parts: Vec<(Place, Vec<T>)>,
    /// States of a part.
    part_dim: usize,
}

/// Where a part of a system's state is: its component i at `first + i·stride`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Place {
    pub(crate) first: usize,
    pub(crate) stride: usize,
}

impl Place {
    /// A system's whole state, in order.
    pub(crate) const WHOLE: Place = Place {
        first: 0,
        stride: 1,
    };
}

impl<T: Copy> Output<T> {
    pub(crate) fn new(dim: usize, n: usize) -> Self {
        Self {
            y: Vec::with_capacity(dim * n),
            parts: Vec::new(),
            part_dim: 0,
        }
    }

    /// An output of `n` times that keeps the parts at `places`, `dim` states each.
    fn split(places: &[Place], dim: usize, n: usize) -> Self {
        Self {
            y: Vec::new(),
            parts: places
                .iter()
                .map(|p| (*p, Vec::with_capacity(dim * n)))
                .collect(),
            part_dim: dim,
        }
    }

    pub(crate) fn push(&mut self, y: &[T]) {
        if self.parts.is_empty() {
            self.y.extend_from_slice(y);
            return;
        }
        let dim = self.part_dim;
        for (p, own) in &mut self.parts {
            own.extend((0..dim).map(|i| y[p.first + i * p.stride]));
        }
    }
}

/// Relative and absolute tolerances of one solve.
pub(crate) struct Tolerances {
    pub(crate) rtol: f64,
    pub(crate) atol: Vec<f64>,
    /// [`OdeSystem::error_groups`].
    groups: usize,
    /// [`OdeSystem::interleaved_error_groups`].
    interleaved: bool,
}

impl Tolerances {
    /// The user's absolute tolerances, or rtol·scale, of the controlled components (a
    /// user's atol covers all n; the rest, quadratures, do not steer the steps either way).
    pub(crate) fn new<T: Scalar>(system: &impl OdeSystem<T>, options: &SolveOptions) -> Self {
        let m = system.controlled_dim();
        let atol = match &options.atol {
            Some(atol) => atol[..m].to_vec(),
            None => system.scale()[..m]
                .iter()
                .map(|s| s * options.rtol)
                .collect(),
        };
        let groups = system.error_groups();
        Self {
            rtol: options.rtol,
            groups: if groups > 1 && m % groups == 0 {
                groups
            } else {
                1
            },
            interleaved: system.interleaved_error_groups(),
            atol,
        }
    }

    /// Tolerances `rtol` and `atol` over one group of components.
    pub(crate) fn with_atol(rtol: f64, atol: Vec<f64>) -> Self {
        Self {
            rtol,
            atol,
            groups: 1,
            interleaved: false,
        }
    }

    /// Weighted RMS norm of the real parts of `e` against the tolerances at states `y0`,
    /// `y1`, over the first `atol.len()` components (the controlled ones).
    pub(crate) fn norm<T: Scalar>(&self, e: &[T], y0: &[T], y1: &[T]) -> f64 {
        if self.groups > 1 {
            return if self.interleaved {
                self.largest_interleaved_group_norm(e, y0, y1)
            } else {
                self.largest_group_norm(e, y0, y1)
            };
        }
        let sum: f64 = e
            .iter()
            .zip(y0.iter().zip(y1))
            .zip(&self.atol)
            .map(|((e, (a, b)), at)| {
                let r = e.re() / self.weight(*at, a, b);
                r * r
            })
            .sum();
        (sum / self.atol.len() as f64).sqrt()
    }

    /// The largest of the groups' weighted RMS norms ([`OdeSystem::error_groups`]).
    fn largest_group_norm<T: Scalar>(&self, e: &[T], y0: &[T], y1: &[T]) -> f64 {
        let len = self.atol.len() / self.groups;
        let largest_sum = (0..self.groups)
            .map(|g| {
                let r = g * len..(g + 1) * len;
                r.map(|i| self.weighted_square(&e[i], self.atol[i], &y0[i], &y1[i]))
                    .sum::<f64>()
            })
            .fold(0.0, largest);
        (largest_sum / len as f64).sqrt()
    }

    /// [`Tolerances::largest_group_norm`] of interleaved groups: the groups' sums side by
    /// side (vectors, for a batch in lanes), each over its components in the consecutive
    /// layout's order.
    fn largest_interleaved_group_norm<T: Scalar>(&self, e: &[T], y0: &[T], y1: &[T]) -> f64 {
        if self.groups == 8 {
            // the Monte Carlo's batches (crate::sampling::LANES): inlined with a width known
            // at compile time, the sums run as vectors
            let mut sums = [0.0; 8];
            self.add_interleaved_sums(e, y0, y1, &mut sums);
            return self.largest_of_sums(&sums);
        }
        let mut sums = vec![0.0; self.groups];
        self.add_interleaved_sums(e, y0, y1, &mut sums);
        self.largest_of_sums(&sums)
    }

    /// Adds each interleaved group's Σ (e_i/w_i)² to its entry of `sums` (one per group),
    /// row by row of the groups' components.
    #[inline(always)]
    fn add_interleaved_sums<T: Scalar>(&self, e: &[T], y0: &[T], y1: &[T], sums: &mut [f64]) {
        let (m, g) = (self.atol.len(), sums.len());
        let rows = e[..m]
            .chunks_exact(g)
            .zip(y0[..m].chunks_exact(g))
            .zip(y1[..m].chunks_exact(g))
            .zip(self.atol.chunks_exact(g));
        for (((e, y0), y1), atol) in rows {
            for (k, sum) in sums.iter_mut().enumerate() {
                *sum += self.weighted_square(&e[k], atol[k], &y0[k], &y1[k]);
            }
        }
    }

    /// (e_i/w_i)², a component's term of a group's sum.
    #[inline]
    fn weighted_square<T: Scalar>(&self, e: &T, atol: f64, y0: &T, y1: &T) -> f64 {
        (e.re() / self.weight(atol, y0, y1)).powi(2)
    }

    /// The largest of the groups' RMS norms √(sum/len): the root of the largest sum, since
    /// a correctly rounded division by len > 0 and square root never reverse an order (one
    /// root and one division where each group took its own, the same bits).
    fn largest_of_sums(&self, sums: &[f64]) -> f64 {
        let len = (self.atol.len() / sums.len()) as f64;
        (sums.iter().copied().fold(0.0, largest) / len).sqrt()
    }

    /// ‖a − b‖/‖c − d‖ in the tolerance-weighted norm at the states `y0`, `c` (real parts of
    /// the controlled components; 0 where ‖c − d‖ vanishes).
    pub(crate) fn ratio<T: Scalar>(&self, a: &[T], b: &[T], c: &[T], d: &[T], y0: &[T]) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..self.atol.len() {
            let w = self.weight(self.atol[i], &y0[i], &c[i]);
            num += ((a[i].re() - b[i].re()) / w).powi(2);
            den += ((c[i].re() - d[i].re()) / w).powi(2);
        }
        if den > 0.0 { (num / den).sqrt() } else { 0.0 }
    }

    /// The weight a_i + r·max(|y0_i|, |y1_i|) of one component.
    #[inline]
    fn weight<T: Scalar>(&self, atol: f64, y0: &T, y1: &T) -> f64 {
        atol + self.rtol * y0.re().abs().max(y1.re().abs())
    }
}

/// The first step `method` takes on `system` from `y0` at `t0` when
/// [`SolveOptions::initial_step`] does not give one (its estimate from the tolerances and
/// two right-hand sides), or `None` for RK4, whose steps are fixed. A batch laid out
/// otherwise than another (in lanes) starts with the other's step to take its steps.
pub(crate) fn first_step<T: Scalar>(
    system: &impl OdeSystem<T>,
    method: Method,
    options: &SolveOptions,
    t0: f64,
    y0: &[T],
) -> Option<f64> {
    use explicit_rk::EmbeddedPair;
    let order = match method {
        Method::Rk4 { .. } => return None,
        Method::Dopri5 | Method::Auto => <dopri5::Dopri5<T> as EmbeddedPair<T>>::ORDER,
        Method::Dop853 => <dop853::Dop853<T> as EmbeddedPair<T>>::ORDER,
        Method::Sdirk4 => sdirk4::ORDER,
    };
    let tol = Tolerances::new(system, options);
    let mut f0 = vec![T::zero(); system.dim()];
    system.rhs(t0, y0, &mut f0);
    let mut stats = Stats::default();
    Some(initial_step(system, t0, y0, &f0, order, &tol, &mut stats))
}

/// The larger of two group norms; a NaN group makes the norm NaN, as the RMS over all
/// would (f64::max drops it).
fn largest(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// Errors on a non-finite component, then asks the system about its domain.
fn check_state<T: Scalar>(system: &impl OdeSystem<T>, t: f64, y: &[T]) -> Result<(), SolveError> {
    if let Some(component) = y.iter().position(|v| !v.re().is_finite()) {
        return Err(SolveError::NonFinite { t, component });
    }
    system.check_state(t, y)
}

/// Before an adaptive step of `h` from `t`: too many steps already, or a step too small to
/// advance t, are errors.
fn check_step(stats: &Stats, options: &SolveOptions, t: f64, h: f64) -> Result<(), SolveError> {
    if stats.steps >= options.max_steps {
        return Err(SolveError::TooManySteps {
            t,
            max_steps: options.max_steps,
        });
    }
    if h < 16.0 * f64::EPSILON * t.abs().max(1e-300) {
        return Err(SolveError::StepSizeUnderflow { t, h });
    }
    Ok(())
}

/// Stops an explicit solve early when it cannot finish within `max_steps`: every
/// [`StiffnessWatch::WINDOW`] accepted steps it projects the steps still needed from the
/// mean step of that window, and a projection beyond twice `max_steps` is
/// [`SolveError::TooStiff`]. Where an explicit method's steps are held at its stability
/// limit by a fast mode (β_e = 1e20 puts the hydraulic mode at 6e9 rad/s), this answers
/// in a millisecond instead of grinding through 10⁷ steps. A window takes the mean over a
/// thousand steps, so the brief step collapses at the flow law's Δ = 0 crossings (a few
/// dozen steps each) do not trigger it.
pub(crate) struct StiffnessWatch {
    t_mark: f64,
    steps_mark: usize,
}

impl StiffnessWatch {
    /// Accepted steps per projection.
    pub(crate) const WINDOW: usize = 1000;

    pub(crate) fn new(t0: f64) -> Self {
        Self {
            t_mark: t0,
            steps_mark: 0,
        }
    }

    /// Checks the projection once per window of accepted steps.
    pub(crate) fn check(
        &mut self,
        stats: &Stats,
        options: &SolveOptions,
        t: f64,
        t_end: f64,
    ) -> Result<(), SolveError> {
        let done = stats.steps.saturating_sub(self.steps_mark);
        if done < Self::WINDOW {
            return Ok(());
        }
        let mean_step = (t - self.t_mark) / done as f64;
        let projected = stats.steps as f64 + (t_end - t) / mean_step;
        (self.t_mark, self.steps_mark) = (t, stats.steps);
        // NaN (no progress at all in the window) counts as out of reach too
        if projected.is_nan() || projected > 2.0 * options.max_steps as f64 {
            return Err(SolveError::TooStiff {
                t,
                mean_step,
                projected,
                max_steps: options.max_steps,
            });
        }
        Ok(())
    }
}

/// Hairer's initial step estimate (Solving ODEs I, II.4) for a method of order `order`,
/// from the real parts of the controlled components.
#[allow(clippy::too_many_arguments)]
fn initial_step<T: Scalar>(
    system: &impl OdeSystem<T>,
    t0: f64,
    y0: &[T],
    f0: &[T],
    order: i32,
    tol: &Tolerances,
    stats: &mut Stats,
) -> f64 {
    let n = tol.atol.len();
    let w: Vec<f64> = (0..n)
        .map(|i| tol.atol[i] + tol.rtol * y0[i].re().abs())
        .collect();
    let rms =
        |v: &[f64]| (v.iter().zip(&w).map(|(v, w)| (v / w).powi(2)).sum::<f64>() / n as f64).sqrt();
    let re = |v: &[T]| v[..n].iter().map(|x| x.re()).collect::<Vec<f64>>();
    let (d0, d1) = (rms(&re(y0)), rms(&re(f0)));
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    let y1: Vec<T> = y0.iter().zip(f0).map(|(y, f)| *y + *f * h0).collect();
    let mut f1 = vec![T::zero(); y0.len()];
    system.rhs(t0 + h0, &y1, &mut f1);
    stats.rhs_evals += 1;
    let df: Vec<f64> = (0..n).map(|i| (f1[i].re() - f0[i].re()) / h0).collect();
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
        fn implicit(&self) -> Option<&dyn ImplicitSystem> {
            Some(self)
        }
    }
    impl ImplicitSystem for Decay {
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

    /// Two decays side by side, their errors controlled per group.
    struct TwoDecays(usize);
    impl OdeSystem for TwoDecays {
        fn dim(&self) -> usize {
            4
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            for i in 0..4 {
                dy[i] = -y[i];
            }
        }
        fn error_groups(&self) -> usize {
            self.0
        }
    }

    /// `groups` systems of `len` components, laid out consecutively or interleaved.
    struct Groups {
        groups: usize,
        len: usize,
        interleaved: bool,
    }
    impl OdeSystem for Groups {
        fn dim(&self) -> usize {
            self.groups * self.len
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy.copy_from_slice(y);
        }
        fn error_groups(&self) -> usize {
            self.groups
        }
        fn interleaved_error_groups(&self) -> bool {
            self.interleaved
        }
    }

    /// The norm of interleaved groups is bitwise that of the same groups laid out one after
    /// another, for the batches' eight groups (the vector path) and others, and a NaN in
    /// any group makes it NaN.
    #[test]
    fn interleaved_groups_have_the_consecutive_norm() {
        let options = SolveOptions::with_rtol(1e-7);
        for (groups, len) in [(8, 6), (3, 5), (20, 2)] {
            let n = groups * len;
            let value = |i: usize, salt: f64| {
                ((i as f64 + 1.0) * salt).sin() * 10f64.powi(i as i32 % 7 - 3)
            };
            let (e, y0, y1): (Vec<f64>, Vec<f64>, Vec<f64>) = (
                (0..n).map(|i| 1e-7 * value(i, 0.7)).collect(),
                (0..n).map(|i| value(i, 1.3)).collect(),
                (0..n).map(|i| value(i, 2.1)).collect(),
            );
            // component c of group g: g·len + c one after another, c·groups + g interleaved
            let interleave = |v: &[f64]| -> Vec<f64> {
                (0..n).map(|k| v[(k % groups) * len + k / groups]).collect()
            };
            let system = |interleaved| Groups {
                groups,
                len,
                interleaved,
            };
            let consecutive = Tolerances::new(&system(false), &options).norm(&e, &y0, &y1);
            let tol = Tolerances::new(&system(true), &options);
            let interleaved = tol.norm(&interleave(&e), &interleave(&y0), &interleave(&y1));
            assert_eq!(
                interleaved.to_bits(),
                consecutive.to_bits(),
                "{groups} groups"
            );
            assert!(consecutive > 0.0);
            let mut nan = interleave(&e);
            nan[n - 1] = f64::NAN;
            assert!(tol.norm(&nan, &interleave(&y0), &interleave(&y1)).is_nan());
        }
    }

    /// With error groups the norm is the largest group's RMS, not the RMS over all
    /// (which hides one group's error among the others'), and NaN stays NaN.
    #[test]
    fn grouped_error_norm_is_the_largest_groups() {
        let options = SolveOptions::with_rtol(1e-6);
        let y = [1.0; 4];
        let e = [2e-6, 2e-6, 0.0, 0.0];
        let weight = 1e-6 + 1e-6 * 1.0;
        let whole = Tolerances::new(&TwoDecays(1), &options).norm(&e, &y, &y);
        let grouped = Tolerances::new(&TwoDecays(2), &options).norm(&e, &y, &y);
        assert!((whole - (2.0f64).sqrt() / 2.0 * 2e-6 / weight).abs() < 1e-12);
        assert!((grouped - 2e-6 / weight).abs() < 1e-12, "{grouped}");
        let nan = [0.0, 0.0, f64::NAN, 0.0];
        assert!(
            Tolerances::new(&TwoDecays(2), &options)
                .norm(&nan, &y, &y)
                .is_nan()
        );
        let nan_first = [f64::NAN, 0.0, 0.0, 0.0];
        assert!(
            Tolerances::new(&TwoDecays(2), &options)
                .norm(&nan_first, &y, &y)
                .is_nan()
        );
        // groups that do not divide the controlled components fall back to one
        let three = Tolerances::new(&TwoDecays(3), &options).norm(&e, &y, &y);
        assert_eq!(three, whole);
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

    /// (t0, t1, y0, y1, f0, f1) of one step.
    type Ends = (f64, f64, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

    /// A damped oscillator that records the ends of every accepted step.
    struct Recorder {
        steps: std::cell::RefCell<Vec<Ends>>,
    }
    impl OdeSystem for Recorder {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[1];
            dy[1] = -y[0] - 0.1 * y[1];
        }
        fn step_accepted(&self, e: StepEnds<'_>) {
            let v = |x: &[f64]| x.to_vec();
            let s = (e.t.0, e.t.1, v(e.y.0), v(e.y.1), v(e.f.0), v(e.f.1));
            self.steps.borrow_mut().push(s);
        }
        fn implicit(&self) -> Option<&dyn ImplicitSystem> {
            Some(self)
        }
    }
    impl ImplicitSystem for Recorder {
        fn jacobian(&self, _t: f64, _y: &[f64], v: &mut [f64]) {
            v.copy_from_slice(&[0.0, 1.0, -1.0, -0.1]);
        }
    }

    #[test]
    fn every_method_reports_each_accepted_step_once_with_both_ends() {
        let t = [0.0, 0.7, 3.0];
        let methods = [
            Method::Rk4 { step: 1e-2 },
            Method::Dopri5,
            Method::Dop853,
            Method::Sdirk4,
            Method::Auto,
        ];
        for m in methods {
            let sys = Recorder {
                steps: Default::default(),
            };
            let s = solve(&sys, &[1.0, 0.0], &t, m, &SolveOptions::with_rtol(1e-8)).unwrap();
            let steps = sys.steps.borrow();
            assert_eq!(steps.len(), s.stats.steps, "{m:?}");
            assert_eq!((steps[0].0, steps[0].2.as_slice()), (0.0, &[1.0, 0.0][..]));
            let last = steps.last().unwrap();
            assert_eq!(last.1, 3.0, "{m:?}");
            assert_eq!(last.3, s.state(2), "{m:?}");
            for (k, (t0, t1, y0, y1, f0, f1)) in steps.iter().enumerate() {
                assert!(t1 > t0, "{m:?} step {k}");
                let mut f = [0.0; 2];
                for (t, y, fy) in [(t0, y0, f0), (t1, y1, f1)] {
                    sys.rhs(*t, y, &mut f);
                    assert!(
                        (f[0] - fy[0]).abs() + (f[1] - fy[1]).abs() < 1e-12,
                        "{m:?} step {k}: f at {t} is {fy:?}, not {f:?}"
                    );
                }
                if k > 0 {
                    assert_eq!((steps[k - 1].1, &steps[k - 1].3), (*t0, y0), "{m:?}");
                }
            }
        }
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
