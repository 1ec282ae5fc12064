//! First-order trajectory sensitivities (section 3, eqs. 20-23) and the sensitivity index.
//!
//! For each chosen parameter α_j the sensitivity function λ_j = ∂x/∂α_j solves
//! $$\dot λ_j = \frac{∂f}{∂x} λ_j + \frac{∂f}{∂α_j},\qquad λ_j(0) = 0 \qquad\text{(eqs. 20b, 21)},$$
//! integrated together with the state. A relative perturbation δα_j = ε α_j (ε = 10% by
//! default) changes the state by δx ≈ λ_j δα_j (eq. 22), and the index
//! $$I_{E,j} = \int_0^T |λ_{1,j}(t)\\,δα_j|\\,dt \qquad\text{(eq. 23, rad·s)}$$
//! is integrated as a quadrature on the integrator's own steps, so it is a property of the
//! solution, not of the output grid.
//!
//! The Jacobians ∂f/∂x and ∂f/∂α come from dual numbers over the one right-hand side
//! ([`jacobian`]); how they enter is a choice ([`RhsEvaluation`]):
//! - with the explicit methods (DOP853 is the default), the state and the 6P sensitivities
//!   form one augmented system ([`forward::ForwardSystem`]);
//! - with [`Method::Auto`], the augmented system with DOPRI5 until its steps are bound by
//!   stability, then SDIRK4 on the state with each sensitivity stage solved exactly with
//!   its own 6×6 Newton matrix (module `auto`);
//! - with SDIRK4, the staggered direct method of CVODES: after each stage's state Newton
//!   iteration converges, the (linear) sensitivity stage equations are solved by iterating
//!   with the *same* LU factors of I − hγJ (module `staggered`);
//! - discretize-then-differentiate ([`Approach::DiscreteDual`]): the explicit integrator runs
//!   on dual numbers, its steps chosen from the real parts. For explicit Runge–Kutta methods
//!   this equals the sensitivity equations integrated with the same steps (internal
//!   differentiation), which the tests check.
//!
//! **Error control.** [`ErrorControl::Full`] (the default, as CVODES' `errconS`) lets the
//! sensitivities steer the step size, with absolute tolerance rtol·scale_i/|α_j| on λ_ij
//! (the response to a 100% change weighed like the state). [`ErrorControl::StatesOnly`]
//! takes the state's steps. Measured over the nine conditions with DOPRI5 at rtol 1e-8
//! against a rtol-1e-11 run (`cargo bench --bench sensitivity`): states-only control takes
//! 0.74× the time (43 against 58 ms) but misses the indices driven by the Δ = 0 crossings
//! by up to 54% (worst relative I_E error 5.4e-1 against 5.3e-4 with full control), so
//! full control is the default.
//!
//! **Method.** DOP853 is the default: on the paper's 0.3 s responses the steps are set by
//! accuracy (the 2.6 kHz ringing, the Δ = 0 crossings), and the eighth-order pair takes
//! 13,700 steps for the nine conditions where DOPRI5 takes 36,200. Measured with `cargo
//! bench --bench sensitivity` at rtol 1e-8: 43 ms and worst I_E error 3.6e-5, against
//! Auto's 54 ms and DOPRI5's 58 ms, both 5.3e-4. Over long horizons the settled tail is
//! stability-bound and [`Method::Auto`] is faster (2 s at condition 9: 7.1 ms against
//! 19.6 ms).

mod auto;
pub mod chain;
pub mod finite_difference;
pub mod forward;
pub mod jacobian;
pub mod second_order;
mod staggered;

use crate::error::SolveError;
use crate::model::{Model, N_STATES};
use crate::params::ParamId;
use crate::solver::{Method, Solution, SolveOptions, Stats, solve, solve_explicit};

pub use forward::{DualSystem, ForwardSystem, active_jacobian};
pub use jacobian::{ModelJacobians, Seeding};

/// Which components steer the step size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ErrorControl {
    /// State and sensitivities (default).
    #[default]
    Full,
    /// The state only; sensitivities follow its steps. Those steps need not be stable for
    /// the sensitivities: with a damped, sprung load (B_l = 5 N·m·s/rad, K_l = 100 N·m/rad)
    /// at condition 9, rtol 1e-8, λ(p2, J1) reaches 1.4e9 in the last step against 1.8e4
    /// from central differences. For comparisons on identical steps, not for results.
    StatesOnly,
}

/// How the sensitivity right-hand side of the explicit methods is evaluated. (SDIRK4's
/// staggered method always uses the coloured sparse Jacobians: its iteration needs J.)
///
/// Measured with DOPRI5 over the nine conditions, rtol 1e-8, all 23 parameters (`cargo
/// bench --bench sensitivity`): directional 56 ms, coloured Jacobians 282 ms, uncoloured
/// 360 ms. Colouring pays 1.3× where matrices are needed; the explicit methods do without
/// them, and in the active coefficients, by default. (The implicit stages of
/// [`Method::Auto`] evaluate the directional right-hand side too.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RhsEvaluation {
    /// No matrices: one dual pass with x seeded by the sensitivities and the coefficients
    /// by unit directions gives every sensitivity derivative at once. The directions are
    /// the active coefficients the parameters move (12 or 13 for the paper's 23 parameters),
    /// mapped back to α by the chain rule ([`forward`]); for a few parameters that move
    /// more coefficients than they are, the parameters themselves. The default.
    #[default]
    Directional,
    /// ∂f/∂x and ∂f/∂α as `faer` sparse matrices, parameters seeded by column colouring
    /// (18 dual directions for 23 parameters), then λ̇ = (∂f/∂x)λ + ∂f/∂α.
    ColouredJacobians,
    /// The same without colouring (29 directions).
    Jacobians,
}

/// Sensitivity equations or discretize-then-differentiate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Approach {
    /// Integrate the sensitivity equations (default).
    #[default]
    SensitivityEquations,
    /// Dual numbers through an explicit integrator (RK4, DOPRI5 or DOP853; the implicit
    /// methods are refused).
    DiscreteDual,
}

/// Options of a sensitivity solve.
#[derive(Debug, Clone, PartialEq)]
pub struct SensitivityOptions {
    /// Integration method (default: [`Method::Dop853`], the fastest at every accuracy on
    /// the paper's 0.3 s responses; [`Method::Auto`] for long horizons, see the module
    /// docs).
    pub method: Method,
    /// Solver options (default: rtol 1e-8).
    pub solve: SolveOptions,
    /// Relative perturbation ε of δα_j = ε α_j (default 0.1, the paper's 10%).
    pub perturbation: f64,
    /// Error control (default: [`ErrorControl::Full`]).
    pub error_control: ErrorControl,
    /// Right-hand-side evaluation of the explicit methods (default: directional).
    pub evaluation: RhsEvaluation,
    /// Approach (default: sensitivity equations).
    pub approach: Approach,
}

impl Default for SensitivityOptions {
    fn default() -> Self {
        Self {
            method: Method::Dop853,
            solve: SolveOptions::default(),
            perturbation: 0.1,
            error_control: ErrorControl::Full,
            evaluation: RhsEvaluation::Directional,
            approach: Approach::SensitivityEquations,
        }
    }
}

/// States, sensitivity functions and indices of one condition.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensitivities {
    /// The parameters, in the order of `lambda` and `ie`.
    pub params: Vec<ParamId>,
    /// Output times (s).
    pub t: Vec<f64>,
    /// States x(t_k).
    pub x: Vec<[f64; N_STATES]>,
    /// λ_j(t_k) = ∂x/∂α_j in SI units (per radian for angles): `lambda[j][k]`.
    pub lambda: Vec<Vec<[f64; N_STATES]>>,
    /// δα_j = ε α_j (SI units).
    pub delta: Vec<f64>,
    /// I_E,j = ∫|λ_{1,j} δα_j| dt over [0, T] (rad·s), eq. (23).
    pub ie: Vec<f64>,
    /// Work done.
    pub stats: Stats,
}

/// One row of a ranking (eqs. 24-29).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranked {
    /// The parameter.
    pub param: ParamId,
    /// Its index I_E (rad·s).
    pub ie: f64,
    /// 1 for the most sensitive.
    pub rank: usize,
    /// I_E of the top parameter divided by this one's, as in eq. (25).
    pub ratio_to_top: f64,
}

impl Sensitivities {
    /// δx_j(t_k) = λ_j δα_j (eq. 22) for parameter position `j`.
    pub fn delta_x(&self, j: usize) -> Vec<[f64; N_STATES]> {
        self.lambda[j]
            .iter()
            .map(|l| l.map(|v| v * self.delta[j]))
            .collect()
    }

    /// δφ2(t_k) = λ_{1,j} δα_j for parameter position `j` (rad).
    pub fn delta_phi2(&self, j: usize) -> Vec<f64> {
        self.lambda[j]
            .iter()
            .map(|l| l[0] * self.delta[j])
            .collect()
    }

    /// Position of a parameter in `params`.
    pub fn position(&self, id: ParamId) -> Option<usize> {
        self.params.iter().position(|p| *p == id)
    }

    /// I_E of one parameter.
    pub fn index_of(&self, id: ParamId) -> Option<f64> {
        self.position(id).map(|j| self.ie[j])
    }

    /// The parameters from most to least sensitive, with the ratios of eq. (25).
    pub fn ranking(&self) -> Vec<Ranked> {
        let mut order: Vec<usize> = (0..self.params.len()).collect();
        order.sort_by(|&a, &b| self.ie[b].total_cmp(&self.ie[a]));
        let top = order.first().map_or(0.0, |&j| self.ie[j]);
        order
            .iter()
            .enumerate()
            .map(|(r, &j)| Ranked {
                param: self.params[j],
                ie: self.ie[j],
                rank: r + 1,
                ratio_to_top: top / self.ie[j],
            })
            .collect()
    }
}

/// Re-simulates with α_param scaled by (1 + fraction) and returns δφ2 = φ2(α + δα) − φ2(α)
/// on the grid of `nominal` (the verification of section 4.2).
pub fn resimulate_delta_phi2(
    model: &Model,
    nominal: &Solution,
    param: ParamId,
    fraction: f64,
    options: &SensitivityOptions,
) -> Result<Vec<f64>, SolveError> {
    let mut alpha = *model.alpha();
    alpha[param.index()] *= 1.0 + fraction;
    let perturbed = Model::from_alpha(alpha, *model.aux(), model.condition(), model.law());
    let s = solve(
        &perturbed,
        &perturbed.initial_state(),
        &nominal.t,
        options.method,
        &options.solve,
    )?;
    Ok(s.component(0)
        .iter()
        .zip(nominal.component(0))
        .map(|(a, b)| a - b)
        .collect())
}

/// Solves the state and the sensitivities of `params` for `model` on `t_out`.
pub fn first_order(
    model: &Model,
    params: &[ParamId],
    t_out: &[f64],
    options: &SensitivityOptions,
) -> Result<Sensitivities, SolveError> {
    if !(options.perturbation.is_finite() && options.perturbation != 0.0) {
        return Err(SolveError::InvalidOption {
            field: "perturbation",
            value: options.perturbation,
            allowed: "a finite non-zero fraction, e.g. 0.1 for 10%",
        });
    }
    // a repeated parameter would get no dual direction of its own (a zero λ) or, past 23
    // entries, none at all
    let repeated = (1..params.len()).find(|&k| params[..k].contains(&params[k]));
    if let Some(k) = repeated {
        return Err(SolveError::InvalidOption {
            field: "params",
            value: (params[k].index() + 1) as f64,
            allowed: "each parameter at most once (the value is the repeated one's Table 1 index)",
        });
    }
    let delta: Vec<f64> = params
        .iter()
        .map(|p| options.perturbation * model.alpha()[p.index()])
        .collect();
    let abs_delta: Vec<f64> = delta.iter().map(|d| d.abs()).collect();
    let p = params.len();
    let (x, lambda, ie, stats) = match (options.approach, options.method) {
        (Approach::DiscreteDual, Method::Sdirk4 | Method::Auto) => {
            return Err(SolveError::InvalidOption {
                field: "method",
                value: f64::NAN,
                allowed: "rk4, dopri5 or dop853 for discretize-then-differentiate",
            });
        }
        (Approach::DiscreteDual, method) => {
            let sys = DualSystem::new(model, params, abs_delta);
            let sol = solve_explicit(&sys, &sys.initial_state(), t_out, method, &options.solve)?;
            let n = sol.dim;
            let x = (0..t_out.len())
                .map(|k| std::array::from_fn(|r| sol.y[k * n + r].re))
                .collect();
            let lambda = (0..p)
                .map(|j| {
                    (0..t_out.len())
                        .map(|k| {
                            std::array::from_fn(|r| match &sol.y[k * n + r].eps {
                                num_dual::Derivative(Some(e)) => e[j],
                                num_dual::Derivative(None) => 0.0,
                            })
                        })
                        .collect()
                })
                .collect();
            let last = sol.final_state();
            let ie = (0..p).map(|j| last[N_STATES + j].re).collect();
            (x, lambda, ie, sol.stats)
        }
        (Approach::SensitivityEquations, Method::Sdirk4) => {
            staggered::solve(model, params, &abs_delta, t_out, options)?
        }
        (Approach::SensitivityEquations, method) => {
            let sys = ForwardSystem::new(
                model,
                params,
                abs_delta,
                options.error_control,
                options.evaluation,
            );
            let sol = match method {
                Method::Auto => auto::solve(&sys, t_out, &options.solve)?,
                _ => solve_explicit(&sys, &sys.initial_state(), t_out, method, &options.solve)?,
            };
            let n = sol.dim;
            let at = |k: usize| &sol.y[k * n..(k + 1) * n];
            let x = (0..t_out.len())
                .map(|k| std::array::from_fn(|r| at(k)[r]))
                .collect();
            let lambda = (0..p)
                .map(|j| {
                    (0..t_out.len())
                        .map(|k| std::array::from_fn(|r| sys.lambda(at(k), r, j)))
                        .collect()
                })
                .collect();
            let q = &sol.final_state()[sys.sensitivity_len()..];
            (x, lambda, q.to_vec(), sol.stats)
        }
    };
    let result = Sensitivities {
        params: params.to_vec(),
        t: t_out.to_vec(),
        x,
        lambda,
        delta,
        ie,
        stats,
    };
    if let Some(j) = result.ie.iter().position(|v| !v.is_finite()) {
        return Err(SolveError::NonFinite {
            t: *t_out.last().unwrap_or(&0.0),
            component: N_STATES * (1 + p) + j,
        });
    }
    Ok(result)
}

type Unpacked = (
    Vec<[f64; N_STATES]>,
    Vec<Vec<[f64; N_STATES]>>,
    Vec<f64>,
    Stats,
);

/// Splits augmented states `[x, λ_1..λ_P, q_1..q_P]` on the grid.
fn unpack(y: &[f64], n: usize, p: usize, nt: usize, stats: Stats) -> Unpacked {
    let x = (0..nt)
        .map(|k| std::array::from_fn(|r| y[k * n + r]))
        .collect();
    let lambda = (0..p)
        .map(|j| {
            (0..nt)
                .map(|k| std::array::from_fn(|r| y[k * n + N_STATES * (1 + j) + r]))
                .collect()
        })
        .collect();
    let last = &y[(nt - 1) * n..];
    let ie = (0..p).map(|j| last[N_STATES * (1 + p) + j]).collect();
    (x, lambda, ie, stats)
}
