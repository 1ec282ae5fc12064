//! Brute-force reference: central differences of re-simulations,
//! λ_j ≈ (x(α + h_j e_j) − x(α − h_j e_j)) / (2 h_j) with h_j = step·|α_j|.
//!
//! The two perturbed copies are integrated as *one* system in difference coordinates:
//! the state is `[x⁺, d, q]` with x⁻ = x⁺ − d, ḋ = f⁺(x⁺) − f⁻(x⁺ − d), so that the step
//! control holds the *difference* d to the relative tolerance. (Integrating x⁺ and x⁻
//! separately leaves an error of rtol·|x| in d, which divided by 2h swamps the small
//! sensitivities: with rtol 1e-11 and h = 1e-6 that is 10% of I_E for J2 at no load.)
//! The index I_E,j is a quadrature of |d_1|/(2h) |δα_j| on the same steps (corrected where
//! d_1 changes sign, as the sensitivity solvers' indices are). Per parameter
//! that is the work of two state solves: all 23 cost 46 of them, plus the nominal one.

use super::{Sensitivities, SensitivityOptions};
use crate::error::SolveError;
use crate::model::{Model, N_STATES, state_scale};
use crate::params::ParamId;
use crate::solver::check_stroke;
use crate::solver::{ImplicitSystem, OdeSystem, solve, solve_explicit};

/// The pair (α + h e_j, α − h e_j) in difference coordinates, and the index quadrature.
struct Pair {
    plus: Model,
    minus: Model,
    inv_2h: f64,
    delta: f64,
    /// 2h/|α|: the scale of d relative to that of x.
    rel: f64,
}

impl OdeSystem for Pair {
    fn dim(&self) -> usize {
        2 * N_STATES + 1
    }
    fn controlled_dim(&self) -> usize {
        2 * N_STATES
    }
    fn scale(&self) -> Vec<f64> {
        let s = state_scale(self.plus.coefficients().p_s);
        let d: Vec<f64> = s.iter().map(|v| v * self.rel).collect();
        [&s[..], &d[..], &[1.0]].concat()
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let xp: [f64; N_STATES] = std::array::from_fn(|i| y[i]);
        let xm: [f64; N_STATES] = std::array::from_fn(|i| y[i] - y[N_STATES + i]);
        let (fp, fm) = (self.plus.rhs(t, &xp), self.minus.rhs(t, &xm));
        dy[..N_STATES].copy_from_slice(&fp);
        for i in 0..N_STATES {
            dy[N_STATES + i] = fp[i] - fm[i];
        }
        dy[2 * N_STATES] = self.abs_integrand(y, 0).abs();
    }
    fn quadratures(&self) -> usize {
        1
    }
    fn abs_integrands(&self, y: &[f64], g: &mut [f64]) -> bool {
        g[0] = self.abs_integrand(y, 0);
        true
    }
    /// λ_{1,j} δα_j = d_1/(2h) δα_j, signed.
    fn abs_integrand(&self, y: &[f64], _i: usize) -> f64 {
        y[N_STATES] * self.inv_2h * self.delta
    }
    fn check_state(&self, t: f64, y: &[f64]) -> Result<(), SolveError> {
        check_stroke(self.plus.coefficients(), t, y[0])?;
        check_stroke(self.minus.coefficients(), t, y[0] - y[N_STATES])
    }
    fn implicit(&self) -> Option<&dyn ImplicitSystem> {
        Some(self)
    }
}

impl ImplicitSystem for Pair {
    fn jacobian_pattern(&self) -> Vec<(usize, usize)> {
        let pat = &crate::model::JACOBIAN_PATTERN;
        let mut p: Vec<(usize, usize)> = pat.to_vec();
        p.extend(pat.iter().map(|&(r, c)| (r + N_STATES, c)));
        p.extend(pat.iter().map(|&(r, c)| (r + N_STATES, c + N_STATES)));
        p.push((2 * N_STATES, N_STATES));
        p
    }
    fn jacobian(&self, _t: f64, y: &[f64], values: &mut [f64]) {
        let xp: [f64; N_STATES] = std::array::from_fn(|i| y[i]);
        let xm: [f64; N_STATES] = std::array::from_fn(|i| y[i] - y[N_STATES + i]);
        let (jp, jm) = (self.plus.jacobian_x(&xp), self.minus.jacobian_x(&xm));
        let n = crate::model::JACOBIAN_PATTERN.len();
        for (k, &(r, c)) in crate::model::JACOBIAN_PATTERN.iter().enumerate() {
            values[k] = jp[r][c];
            values[n + k] = jp[r][c] - jm[r][c];
            values[2 * n + k] = jm[r][c];
        }
        values[3 * n] = y[N_STATES].signum() * self.inv_2h * self.delta;
    }
}

/// Central-difference sensitivities of `params` with relative step `step`, with the
/// method and tolerances of `options` (its perturbation sets δα for I_E).
pub fn central_difference(
    model: &Model,
    params: &[ParamId],
    step: f64,
    t_out: &[f64],
    options: &SensitivityOptions,
) -> Result<Sensitivities, SolveError> {
    let solve_any = |sys: &dyn Fn() -> Pair| -> Result<crate::solver::Solution, SolveError> {
        let pair = sys();
        let mut y0 = vec![0.0; pair.dim()];
        y0[..N_STATES].copy_from_slice(&pair.plus.initial_state());
        for i in 0..N_STATES {
            y0[N_STATES + i] = pair.plus.initial_state()[i] - pair.minus.initial_state()[i];
        }
        match options.method {
            crate::solver::Method::Sdirk4 => {
                solve(&pair, &y0, t_out, options.method, &options.solve)
            }
            m => solve_explicit(&pair, &y0, t_out, m, &options.solve),
        }
    };
    let nominal = solve(
        model,
        &model.initial_state(),
        t_out,
        options.method,
        &options.solve,
    )?;
    let mut stats = nominal.stats;
    let mut lambda = Vec::with_capacity(params.len());
    let mut ie = Vec::with_capacity(params.len());
    let mut delta = Vec::with_capacity(params.len());
    for p in params {
        let a = model.alpha()[p.index()];
        let h = step * a.abs().max(f64::MIN_POSITIVE);
        let make = || {
            let (mut ap, mut am) = (*model.alpha(), *model.alpha());
            ap[p.index()] += h;
            am[p.index()] -= h;
            Pair {
                plus: Model::from_alpha(ap, *model.aux(), model.condition(), model.law()),
                minus: Model::from_alpha(am, *model.aux(), model.condition(), model.law()),
                inv_2h: 0.5 / h,
                delta: (options.perturbation * a).abs(),
                rel: 2.0 * step,
            }
        };
        let sol = solve_any(&make)?;
        stats += sol.stats;
        let n = sol.dim;
        lambda.push(
            (0..t_out.len())
                .map(|k| std::array::from_fn(|r| sol.y[k * n + N_STATES + r] * 0.5 / h))
                .collect(),
        );
        ie.push(sol.final_state()[2 * N_STATES]);
        delta.push(options.perturbation * a);
    }
    Ok(Sensitivities {
        params: params.to_vec(),
        t: t_out.to_vec(),
        x: (0..t_out.len())
            .map(|k| std::array::from_fn(|r| nominal.state(k)[r]))
            .collect(),
        lambda,
        delta,
        ie,
        stats,
    })
}
