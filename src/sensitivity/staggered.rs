//! Sensitivities with SDIRK4 by the staggered direct method (CVODES).
//!
//! Stage i of the state gives Y_i; the sensitivity stage equation is linear,
//! $$Λ_i = S_i + hγ\\,(J(Y_i) Λ_i + F(Y_i)),\qquad S_i = Λ_n + h\sum_{j<i} a_{ij} K_j,$$
//! with J = ∂f/∂x and F = ∂f/∂α at Y_i (one coloured dual evaluation, [`ModelJacobians`]).
//! It is solved by the iteration Λ ← Λ + M⁻¹(S_i + hγ(JΛ + F) − Λ) with the step's Newton
//! matrix M = I − hγJ(y_n) and its LU factors: no new factorization, one multi-column solve
//! per iteration; it converges fast because J(Y_i) ≈ J(y_n). Then K_i = (Λ_i − S_i)/(hγ),
//! Λ_{n+1} = Λ_5 (stiffly accurate), and the index quadratures advance with the weights b
//! on the stage values.

use super::forward::augmented_scale;
use super::jacobian::{ModelJacobians, Seeding};
use super::{ErrorControl, SensitivityOptions, Unpacked, unpack};
use crate::condition::Condition;
use crate::error::SolveError;
use crate::model::{Model, N_STATES};
use crate::params::ParamId;
use crate::solver::abs_quadrature::step_correction;
use crate::solver::sdirk4::{
    B, C, GAMMA, StageExtension, StaggeredEnds, error_sum, integrate_with, stage_base,
};
use crate::solver::{Output, SparseNewton, Stats, check_inputs};

const MAX_ITERATIONS: usize = 10;

struct Staggered {
    jac: ModelJacobians,
    /// The condition, for the command u(t) at the stages.
    condition: Condition,
    p: usize,
    delta: Vec<f64>,
    rtol: f64,
    /// atol of each λ entry (column-major 6×P).
    atol: Vec<f64>,
    kappa: f64,
    controlled: bool,
    /// Λ_n (column-major 6×P) and Λ̇_n, the index quadratures q_n and q_{n+1}, and the
    /// outputs.
    ends: StaggeredEnds,
    /// Stage derivatives K_i and stage values Λ_i.
    k: Vec<Vec<f64>>,
    stage: Vec<Vec<f64>>,
    s: Vec<f64>,
    r: Vec<f64>,
}

impl Staggered {
    fn weighted_norm(&self, e: &[f64], reference: &[f64]) -> f64 {
        let sum: f64 = e
            .iter()
            .zip(reference)
            .zip(&self.atol)
            .map(|((e, y), a)| {
                let w = a + self.rtol * y.abs();
                (e / w) * (e / w)
            })
            .sum();
        (sum / e.len().max(1) as f64).sqrt()
    }

    /// r = S + hγ(JΛ + F) − Λ for the current Jacobians.
    fn residual(&mut self, hg: f64, lambda: &[f64]) {
        self.jac.sensitivity_rhs_scaled(hg, lambda, &mut self.r);
        for (i, v) in self.r.iter_mut().enumerate() {
            *v += self.s[i] - lambda[i];
        }
    }
}

impl<'m> StageExtension<SparseNewton<'m, Model>> for Staggered {
    fn stage(
        &mut self,
        i: usize,
        t_stage: f64,
        h: f64,
        y_stage: &[f64],
        newton: &mut SparseNewton<'m, Model>,
        stats: &mut Stats,
    ) -> bool {
        let hg = h * GAMMA;
        stage_base(&mut self.s, &self.ends.start, &self.k, i, h);
        self.jac
            .evaluate(self.condition.inputs(t_stage), &y_stage[..N_STATES]);
        stats.jacobian_evals += 1;
        stats.rhs_evals += 1;
        let mut lam = std::mem::take(&mut self.stage[i]);
        let guess = if i == 0 { 4 } else { i - 1 };
        for ((l, s), k) in lam.iter_mut().zip(&self.s).zip(&self.k[guess]) {
            *l = s + hg * k;
        }
        let mut converged = false;
        let mut prev = f64::INFINITY;
        for _ in 0..MAX_ITERATIONS {
            self.residual(hg, &lam);
            newton.matrix().solve_columns_in_place(&mut self.r, self.p);
            stats.lu_solves += 1;
            for (l, r) in lam.iter_mut().zip(&self.r) {
                *l += r;
            }
            let norm = self.weighted_norm(&self.r, &lam);
            if !norm.is_finite() || norm > 0.9 * prev {
                break;
            }
            if norm <= self.kappa {
                converged = true;
                break;
            }
            prev = norm;
        }
        if converged {
            for ((k, l), s) in self.k[i].iter_mut().zip(&lam).zip(&self.s) {
                *k = (l - s) / hg;
            }
        }
        self.stage[i] = lam;
        if converged && i == 4 {
            // the step's index quadrature with the weights b on the stage values
            for j in 0..self.p {
                let quad: f64 = (0..5)
                    .map(|s| B[s] * self.stage[s][j * N_STATES].abs())
                    .sum();
                self.ends.q_next[j] = self.ends.q[j] + h * quad * self.delta[j];
            }
        }
        converged
    }

    fn error(&mut self, h: f64, newton: &mut SparseNewton<'m, Model>, stats: &mut Stats) -> f64 {
        if !self.controlled {
            return 0.0;
        }
        error_sum(&mut self.r, &self.k, h);
        newton.matrix().solve_columns_in_place(&mut self.r, self.p);
        stats.lu_solves += 1;
        self.weighted_norm(&self.r, &self.stage[4])
    }

    fn accept(&mut self, h: f64) {
        // the increments of the quadratures whose λ_{1,j} changes sign over the step
        for j in 0..self.p {
            let r = j * N_STATES;
            let ends = (self.ends.start[r], self.stage[4][r]);
            let rates = || (self.ends.rate[r], self.k[4][r]);
            if let Some(c) = step_correction(h, ends, rates, (&C, &B)) {
                self.ends.q_next[j] += c * self.delta[j];
            }
        }
        self.ends.accept((&self.stage[4], &self.k[4]));
    }

    fn output(&mut self, theta: f64, h: f64) {
        self.ends.output(theta, h, (&self.stage[4], &self.k[4]));
    }
}

/// State and sensitivities of `params` with SDIRK4 and the staggered direct method.
pub(super) fn solve(
    model: &Model,
    params: &[ParamId],
    delta: &[f64],
    t_out: &[f64],
    options: &SensitivityOptions,
) -> Result<Unpacked, SolveError> {
    let p = params.len();
    let m = N_STATES * p;
    check_inputs(
        model,
        &model.initial_state(),
        t_out,
        options.method,
        &options.solve,
    )?;
    let rtol = options.solve.rtol;
    let scale = augmented_scale(model, params);
    // t = 0: λ = 0, q = 0, and λ̇(0) = ∂f/∂α at x(0) for the first interpolant
    let mut jac = ModelJacobians::new(model, params, Seeding::Coloured);
    jac.evaluate(model.inputs(t_out[0]), &model.initial_state());
    let mut rate = vec![0.0; m];
    jac.sensitivity_rhs(&vec![0.0; m], &mut rate);
    let mut ext = Staggered {
        jac,
        condition: model.condition().clone(),
        p,
        delta: delta.to_vec(),
        rtol,
        atol: scale[N_STATES..N_STATES + m]
            .iter()
            .map(|s| s * rtol)
            .collect(),
        kappa: (10.0 * f64::EPSILON / rtol).max(0.03_f64.min(rtol.sqrt())),
        controlled: options.error_control == ErrorControl::Full,
        ends: StaggeredEnds::new(vec![0.0; m], rate, vec![0.0; p]),
        k: vec![vec![0.0; m]; 5],
        stage: vec![vec![0.0; m]; 5],
        s: vec![0.0; m],
        r: vec![0.0; m],
    };
    ext.ends.out.reserve((m + p) * t_out.len());
    ext.ends.out.extend(std::iter::repeat_n(0.0, m + p));
    let mut out = Output::new(N_STATES, t_out.len());
    out.push(&model.initial_state());
    let stats = integrate_with(
        model,
        &mut SparseNewton::new(model)?,
        &model.initial_state(),
        t_out,
        &options.solve,
        &mut out,
        &mut ext,
        None,
    )?
    .0;
    // interleave into the augmented layout [x, λ, q] per output time
    let n = N_STATES + m + p;
    let mut y = Vec::with_capacity(n * t_out.len());
    for k in 0..t_out.len() {
        y.extend_from_slice(&out.y[k * N_STATES..(k + 1) * N_STATES]);
        y.extend_from_slice(&ext.ends.out[k * (m + p)..(k + 1) * (m + p)]);
    }
    Ok(unpack(&y, n, p, t_out.len(), stats))
}
