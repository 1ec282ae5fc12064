//! Second-order trajectory sensitivities μ_ij = ∂²x/∂α_i∂α_j, correct across the Δ = 0
//! crossings of the flow law.
//!
//! **Why not the second-order sensitivity equations.** μ̇_ij = f_x μ_ij + f_xx[λ_i, λ_j] +
//! f_xα_j λ_i + f_xα_i λ_j + f_α_iα_j needs ∂²q/∂Δ² ~ |Δ|^{-3/2}, which is not integrable
//! where the nominal trajectories cross Δ = 0 (p2 passes p0 with the valve open in the first
//! 4 ms of every condition; MODEL.md). Taken pointwise, that forcing only cancels in the
//! principal-value sense, and second-order duals pushed through an integrator sample it at
//! whatever step points land near a crossing: the result is finite, symmetric and wrong
//! (the test `naive_second_order_duals_are_wrong` keeps the failure mode documented).
//!
//! **What hhra does.** The Hessian of the *trajectory* is smooth; only the pointwise
//! equations are ill-posed. So column j of the Hessian is the central difference of
//! first-order sensitivities (computed by dual numbers, which are fine: the first-order
//! singularity 1/√|Δ| is integrable),
//! $$μ_{·j} ≈ \frac{Λ(α + h_j e_j) − Λ(α − h_j e_j)}{2h_j},\qquad h_j = η|α_j|,$$
//! with the two perturbed first-order systems integrated as one system `[Y⁺, Y⁻]`: they
//! share every step, so their integration errors are correlated and largely cancel in the
//! difference. (Difference coordinates, which hold Y⁺ − Y⁻ itself to the tolerance, work
//! for the state but not here: λ has a √-type kink at each Δ = 0 crossing, the two copies
//! cross at times a distance O(h) apart, and the step control then chases the kinks down
//! to step-size underflow.) The truncation error is O(η²) and the tolerance error about
//! rtol/η relative to |λ/α|; the defaults are DOP853 at rtol 3e-10 and η = 1e-3. Measured
//! over all 276 pairs against central differences of separately solved first-order
//! sensitivities (DOPRI5 at rtol 1e-11, η 1e-3 and 1e-4, which agree to a median 3e-5),
//! over the pairs whose max|μ_1 α_i α_j| is at least 1e-3 of the largest: median 8e-6 /
//! 1.2e-4 / 7e-5 and max 1.5e-3 / 2.4e-3 / 1.1e-3 at conditions 1 / 5 / 9 (DOPRI5 at rtol
//! 1e-10, the default before: median 2e-5 / 1.1e-4 / 1e-4, max 3.5e-3 / 4.3e-3 / 5.2e-3).
//! DOP853 at rtol 1e-9 is 15% faster but reaches max 3.2e-2 at condition 5. With DOPRI5,
//! η = 1e-4 reaches max 1.8e-2 / 2.8e-2 / 1.7e-2: for the small pairs the tolerance error
//! dominates. Each column costs one
//! solve of the doubled first-order system (in the active coefficients, see
//! [`super::forward`]); all 276 pairs of 23 parameters cost 23 such solves. The indices are
//! quadratures on the integrator's steps:
//! - the interaction index I_ij = ∫|μ_{1,ij} δα_i δα_j| dt;
//! - the second-order index I_E2,j = ∫|λ_{1,j} δα_j + ½ μ_{1,jj} δα_j²| dt, the I_E of
//!   the second-order prediction of a change δα_j.
//!
//! Columns i and j give two estimates of μ_ij = μ_ji; their relative difference is
//! reported as [`SecondOrder::asymmetry`] and the Hessian stored is their mean.

use super::forward::ForwardSystem;
use super::{RhsEvaluation, Sensitivities, SensitivityOptions, first_order, resimulate_delta_phi2};
use crate::error::SolveError;
use crate::model::{Model, N_STATES, check_stroke};
use crate::params::{N_PARAMS, ParamId};
use crate::solver::{Method, OdeSystem, Stats, solve_explicit};

/// Options of a second-order solve.
#[derive(Debug, Clone, PartialEq)]
pub struct SecondOrderOptions {
    /// The first-order options (method, tolerance, perturbation for the indices; default
    /// DOP853 at rtol 3e-10). The Hessian columns are integrated with an explicit method:
    /// RK4, DOPRI5 (what [`Method::Auto`] chooses for them: its implicit stages are written
    /// for one first-order system, not for the columns' pairs of copies) or DOP853.
    /// SDIRK4 is refused.
    pub first: SensitivityOptions,
    /// Relative difference step η of the Hessian columns (default 1e-3).
    pub step: f64,
}

impl Default for SecondOrderOptions {
    fn default() -> Self {
        Self {
            first: SensitivityOptions {
                method: Method::Dop853,
                solve: crate::solver::SolveOptions::with_rtol(3e-10),
                ..SensitivityOptions::default()
            },
            step: 1e-3,
        }
    }
}

/// Index of the pair (i, j), i ≤ j, in row-major upper-triangular order.
pub fn pair_index(i: usize, j: usize, p: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    i * p - i * (i + 1) / 2 + j
}

/// First- and second-order sensitivities of one condition.
#[derive(Debug, Clone, PartialEq)]
pub struct SecondOrder {
    /// The first-order results (λ, δα, I_E) of the same parameters.
    pub first: Sensitivities,
    /// μ_ij(t_k) for i ≤ j: `mu[pair_index(i, j, P)][k]`.
    pub mu: Vec<Vec<[f64; N_STATES]>>,
    /// I_ij = ∫|μ_{1,ij} δα_i δα_j| dt for i ≤ j, same indexing (rad·s).
    pub interaction: Vec<f64>,
    /// I_E2,j = ∫|λ_{1,j} δα_j + ½ μ_{1,jj} δα_j²| dt (rad·s).
    pub ie2: Vec<f64>,
    /// max over pairs and times of |μ_ij − μ_ji| / max|μ_ij| before symmetrization.
    pub asymmetry: f64,
    /// Work of the Hessian solves (the first-order solve's is in `first.stats`).
    pub stats: Stats,
    /// Nominal α of the parameters (SI units).
    pub alpha: Vec<f64>,
}

impl SecondOrder {
    /// Number of parameters.
    pub fn p(&self) -> usize {
        self.first.params.len()
    }

    /// μ_ij(t_k) for parameter positions i, j (any order).
    pub fn mu(&self, i: usize, j: usize) -> &[[f64; N_STATES]] {
        &self.mu[pair_index(i, j, self.p())]
    }

    /// The second-order Taylor prediction of δx for a joint change `delta` (SI units, one
    /// entry per parameter): Σ λ_i δα_i + ½ Σ_ij μ_ij δα_i δα_j, on the grid.
    pub fn predict(&self, delta: &[f64]) -> Vec<[f64; N_STATES]> {
        let p = self.p();
        (0..self.first.t.len())
            .map(|k| {
                std::array::from_fn(|r| {
                    let mut v = 0.0;
                    for i in 0..p {
                        v += self.first.lambda[i][k][r] * delta[i];
                        for j in 0..p {
                            v += 0.5 * self.mu(i, j)[k][r] * delta[i] * delta[j];
                        }
                    }
                    v
                })
            })
            .collect()
    }

    /// First- and second-order predictions of δφ2 for a change of parameter position `j`
    /// by `fraction` of its value: (λ_1 δα, λ_1 δα + ½ μ_1jj δα²).
    pub fn predict_single(&self, j: usize, fraction: f64) -> (Vec<f64>, Vec<f64>) {
        let d = fraction * self.alpha[j];
        let first: Vec<f64> = self.first.lambda[j].iter().map(|l| l[0] * d).collect();
        let second = first
            .iter()
            .zip(self.mu(j, j))
            .map(|(f, m)| f + 0.5 * m[0] * d * d)
            .collect();
        (first, second)
    }

    /// Interactions ranked from the strongest: ((i, j) positions, I_ij).
    pub fn ranked_interactions(&self) -> Vec<((usize, usize), f64)> {
        let p = self.p();
        let mut v: Vec<((usize, usize), f64)> = (0..p)
            .flat_map(|i| (i..p).map(move |j| (i, j)))
            .map(|(i, j)| ((i, j), self.interaction[pair_index(i, j, p)]))
            .collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        v
    }
}

/// Two first-order systems (α ± h e_j) integrated together (shared steps, each copy under
/// error control), with the second-order quadratures.
struct HessianColumn<'a> {
    plus: ForwardSystem<'a>,
    minus: ForwardSystem<'a>,
    model: &'a Model,
    /// Length of a copy's state and sensitivities without its quadratures, 6(1 + K).
    c: usize,
    p: usize,
    j: usize,
    inv_2h: f64,
    /// |δα_i| for the indices.
    delta: Vec<f64>,
    /// Signed δα_j for the second-order index of parameter j.
    delta_j: f64,
    scale: Vec<f64>,
}

impl HessianColumn<'_> {
    /// μ_{1,ij} δα_i δα_j from the two copies' λ_{1,i}.
    fn interaction_integrand(&self, i: usize, lp: f64, lm: f64) -> f64 {
        let mu = (lp - lm) * self.inv_2h;
        mu * self.delta[i] * self.delta[self.j]
    }

    /// λ_{1,j} δα_j + ½ μ_{1,jj} δα_j² from the two copies' λ_{1,j}; λ_1j at the nominal
    /// α is their mean (to O(h²)).
    fn second_order_integrand(&self, lp: f64, lm: f64) -> f64 {
        let (lj, mujj) = (0.5 * (lp + lm), (lp - lm) * self.inv_2h);
        lj * self.delta_j + 0.5 * mujj * self.delta_j * self.delta_j
    }
}

impl OdeSystem for HessianColumn<'_> {
    fn dim(&self) -> usize {
        2 * self.c + self.p + self.p + 1
    }

    fn controlled_dim(&self) -> usize {
        2 * self.c
    }

    fn quadratures(&self) -> usize {
        2 * self.p + 1
    }

    fn scale(&self) -> Vec<f64> {
        self.scale.clone()
    }

    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let c = self.c;
        self.rhs_without_quadratures(t, y, dy);
        let rates = &mut dy[2 * c..];
        self.abs_integrands(y, rates);
        for r in rates {
            *r = r.abs();
        }
    }

    fn rhs_without_quadratures(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        let c = self.c;
        // the copies' own index quadratures are not needed
        self.plus.state_and_sensitivity_rhs(&y[..c], &mut dy[..c]);
        self.minus
            .state_and_sensitivity_rhs(&y[c..2 * c], &mut dy[c..2 * c]);
    }

    /// The quadratures' integrands, signed: p zeros, μ_{1,ij} δα_i δα_j, and
    /// λ_{1,j} δα_j + ½ μ_{1,jj} δα_j².
    fn abs_integrands(&self, y: &[f64], g: &mut [f64]) -> bool {
        let (c, p) = (self.c, self.p);
        // p ≤ 23: `first_order` has refused repeated parameters
        let (mut lp, mut lm) = ([0.0; N_PARAMS], [0.0; N_PARAMS]);
        self.plus.phi2_lambdas(&y[..c], &mut lp);
        self.minus.phi2_lambdas(&y[c..2 * c], &mut lm);
        g[..p].fill(0.0);
        for i in 0..p {
            g[p + i] = self.interaction_integrand(i, lp[i], lm[i]);
        }
        g[2 * p] = self.second_order_integrand(lp[self.j], lm[self.j]);
        true
    }

    fn abs_integrand(&self, y: &[f64], i: usize) -> f64 {
        let (c, p) = (self.c, self.p);
        let pair = |i| {
            let lp = self.plus.lambda(&y[..c], 0, i);
            (lp, self.minus.lambda(&y[c..2 * c], 0, i))
        };
        if i < p {
            0.0
        } else if i < 2 * p {
            let (lp, lm) = pair(i - p);
            self.interaction_integrand(i - p, lp, lm)
        } else {
            let (lp, lm) = pair(self.j);
            self.second_order_integrand(lp, lm)
        }
    }

    fn check_state(&self, t: f64, y: &[f64]) -> Result<(), SolveError> {
        check_stroke(self.model.coefficients(), t, y[0])
    }
}

/// μ_ij for all pairs of `params` of `model` on `t_out`, with the first-order results.
pub fn second_order(
    model: &Model,
    params: &[ParamId],
    t_out: &[f64],
    options: &SecondOrderOptions,
) -> Result<SecondOrder, SolveError> {
    if !(options.step > 0.0 && options.step < 0.1) {
        return Err(SolveError::InvalidOption {
            field: "step",
            value: options.step,
            allowed: "(0, 0.1), relative",
        });
    }
    if matches!(options.first.method, Method::Sdirk4) {
        return Err(SolveError::InvalidOption {
            field: "method",
            value: f64::NAN,
            allowed: "rk4, dopri5 or dop853 for the Hessian columns",
        });
    }
    let first = first_order(model, params, t_out, &options.first)?;
    let p = params.len();
    let nt = t_out.len();
    let alpha: Vec<f64> = params.iter().map(|q| model.alpha()[q.index()]).collect();
    let abs_delta: Vec<f64> = first.delta.iter().map(|d| d.abs()).collect();
    // columns[j][i][k]: the estimate of μ_ij from column j
    let mut columns: Vec<Vec<Vec<[f64; N_STATES]>>> = Vec::with_capacity(p);
    let mut interaction_col = vec![vec![0.0; p]; p];
    let mut ie2 = vec![0.0; p];
    let mut stats = Stats::default();
    for (j, pj) in params.iter().enumerate() {
        let h = options.step * alpha[j].abs().max(f64::MIN_POSITIVE);
        let shifted = |sign: f64| {
            let mut a = *model.alpha();
            a[pj.index()] += sign * h;
            Model::from_alpha(a, *model.aux(), model.condition(), model.law())
        };
        let (mp, mm) = (shifted(1.0), shifted(-1.0));
        let mk = |m, evaluation| {
            ForwardSystem::new(
                m,
                params,
                abs_delta.clone(),
                options.first.error_control,
                evaluation,
            )
        };
        let (mut plus, mut minus) = (
            mk(&mp, options.first.evaluation),
            mk(&mm, options.first.evaluation),
        );
        if plus.sensitivity_len() != minus.sensitivity_len() {
            // the two copies move different sets of active coefficients (a derivative
            // ∂c/∂α that vanishes at one of them only): integrate both in α instead
            plus = mk(&mp, RhsEvaluation::ColouredJacobians);
            minus = mk(&mm, RhsEvaluation::ColouredJacobians);
        }
        let c = plus.sensitivity_len();
        let first_scale = plus.scale();
        let mut scale: Vec<f64> = first_scale[..c].to_vec();
        scale.extend_from_slice(&first_scale[..c]);
        scale.extend(std::iter::repeat_n(1.0, 2 * p + 1));
        let sys = HessianColumn {
            plus,
            minus,
            model,
            c,
            p,
            j,
            inv_2h: 0.5 / h,
            delta: abs_delta.clone(),
            delta_j: first.delta[j],
            scale,
        };
        let y0 = vec![0.0; sys.dim()];
        let method = match options.first.method {
            Method::Auto => Method::Dopri5,
            m => m,
        };
        let sol = solve_explicit(&sys, &y0, t_out, method, &options.first.solve)?;
        stats += sol.stats;
        let n = sol.dim;
        columns.push(
            (0..p)
                .map(|i| {
                    (0..nt)
                        .map(|k| {
                            let y = &sol.y[k * n..(k + 1) * n];
                            let (yp, ym) = (&y[..c], &y[c..2 * c]);
                            std::array::from_fn(|r| {
                                (sys.plus.lambda(yp, r, i) - sys.minus.lambda(ym, r, i)) * 0.5 / h
                            })
                        })
                        .collect()
                })
                .collect(),
        );
        let last = sol.final_state();
        for i in 0..p {
            interaction_col[j][i] = last[2 * c + p + i];
        }
        ie2[j] = last[2 * c + 2 * p];
    }
    // symmetrize, measuring the disagreement of the two estimates first
    let peak = columns
        .iter()
        .flatten()
        .flatten()
        .map(|m| m[0].abs())
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let mut asymmetry: f64 = 0.0;
    let mut mu = Vec::with_capacity(p * (p + 1) / 2);
    let mut interaction = Vec::with_capacity(p * (p + 1) / 2);
    for i in 0..p {
        for j in i..p {
            let (a, b) = (&columns[j][i], &columns[i][j]);
            for k in 0..nt {
                asymmetry = asymmetry.max((a[k][0] - b[k][0]).abs() / peak);
            }
            mu.push(
                a.iter()
                    .zip(b)
                    .map(|(x, y)| std::array::from_fn(|r| 0.5 * (x[r] + y[r])))
                    .collect(),
            );
            interaction.push(0.5 * (interaction_col[j][i] + interaction_col[i][j]));
        }
    }
    Ok(SecondOrder {
        first,
        mu,
        interaction,
        ie2,
        asymmetry,
        stats,
        alpha,
    })
}

/// A re-simulation with one parameter changed, against the first- and second-order
/// predictions (section 4.2 done with both orders).
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// The parameter.
    pub param: ParamId,
    /// The relative change (e.g. -0.2 for −20%).
    pub fraction: f64,
    /// δφ2 from the re-simulation (rad).
    pub direct: Vec<f64>,
    /// λ_1 δα (rad).
    pub first_order: Vec<f64>,
    /// λ_1 δα + ½ μ_1jj δα² (rad).
    pub second_order: Vec<f64>,
    /// max_t |direct − first order| (rad).
    pub max_error_first: f64,
    /// max_t |direct − second order| (rad).
    pub max_error_second: f64,
    /// ∫|direct − first order| dt (rad·s, trapezoid on the output grid).
    pub integrated_error_first: f64,
    /// ∫|direct − second order| dt (rad·s, trapezoid on the output grid).
    pub integrated_error_second: f64,
}

/// ∫|a − b| dt by the trapezoid rule on `t`.
fn integrated_abs_difference(t: &[f64], a: &[f64], b: &[f64]) -> f64 {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| (x - y).abs()).collect();
    t.windows(2)
        .zip(d.windows(2))
        .map(|(t, d)| 0.5 * (t[1] - t[0]) * (d[0] + d[1]))
        .sum()
}

/// Re-simulates `model` with each of `params` changed by each of `fractions` and compares
/// δφ2 with the first- and second-order predictions of `so` (computed for `model`).
pub fn verify(
    model: &Model,
    so: &SecondOrder,
    params: &[ParamId],
    fractions: &[f64],
    options: &SensitivityOptions,
) -> Result<Vec<Check>, SolveError> {
    let t = &so.first.t;
    let nominal = crate::solver::solve(
        model,
        &model.initial_state(),
        t,
        options.method,
        &options.solve,
    )?;
    let mut out = Vec::new();
    for &p in params {
        let j = so.first.position(p).ok_or(SolveError::InvalidOption {
            field: "params",
            value: p.number() as f64,
            allowed: "parameters of the second-order solve",
        })?;
        for &fraction in fractions {
            let direct = resimulate_delta_phi2(model, &nominal, p, fraction, options)?;
            let (first_order, second_order) = so.predict_single(j, fraction);
            let max = |pred: &[f64]| {
                direct
                    .iter()
                    .zip(pred)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
            };
            out.push(Check {
                param: p,
                fraction,
                max_error_first: max(&first_order),
                max_error_second: max(&second_order),
                integrated_error_first: integrated_abs_difference(t, &direct, &first_order),
                integrated_error_second: integrated_abs_difference(t, &direct, &second_order),
                direct,
                first_order,
                second_order,
            });
        }
    }
    Ok(out)
}
