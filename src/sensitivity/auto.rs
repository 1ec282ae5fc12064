//! [`Method::Auto`] for the sensitivity system: DOPRI5 on the augmented system of
//! [`ForwardSystem`] while its steps are set by accuracy, SDIRK4 from where they are set
//! by stability to the end.
//!
//! After the transient the HHRA's steps are bound by the barely damped 2–5 kHz hydraulic
//! mode (MODEL.md, "Numerics worth knowing"): its amplitude is below the tolerance, yet
//! DOPRI5 must keep h·ω ≲ 2 for it, some 1,700 steps from 30 ms to 300 ms. DOPRI5's
//! stiffness test (Hairer & Wanner II, IV.2) sees this, and the rest is integrated by the
//! L-stable SDIRK4, which steps over the mode (a few hundred steps).
//!
//! In the SDIRK4 part the state's stages are solved by simplified Newton with the step's
//! matrix I − hγJ(y_n) (a dense 6×6 inverse, [`StateNewton`]). The sensitivity stage
//! equations are linear,
//! $$Σ_i = s_i + hγ\\,\bigl(J(Y_i)\\,Σ_i + F(Y_i)\bigr),\qquad
//! s_i = S_n + h\sum_{j<i} a_{ij} K_j,$$
//! with F the ∂f/∂c of the integrated directions, and each is solved exactly with the
//! stage's own matrix: Σ_i = (I − hγJ(Y_i))⁻¹(s_i + hγF(Y_i)). That is one dual
//! evaluation (F is the directional derivative at σ = 0), one 6×6 inverse and one 6×6 by
//! 6×K product per stage, with no iteration. Then K_i = (Σ_i − s_i)/(hγ),
//! S_{n+1} = Σ_5 (stiffly accurate), the error estimate is
//! (I − hγJ(y_n))⁻¹ h Σ_i (b_i − b̂_i) K_i, and the index quadratures advance with the
//! weights b on the stage values. Outputs between steps are cubic Hermite (state and
//! sensitivities) and linear (the monotone quadratures).

use nalgebra::{Const, Dyn, MatrixViewMut, SMatrix, U1};

use super::forward::ForwardSystem;
use crate::error::SolveError;
use crate::model::{Model, N_STATES};
use crate::solver::abs_quadrature::step_correction;
use crate::solver::sdirk4::{
    B, C, GAMMA, StageExtension, StaggeredEnds, error_sum, integrate_with, stage_base,
};
use crate::solver::{
    Handover, ImplicitPhase, Method, NewtonSolve, OdeSystem, Output, Solution, SolveOptions, Stats,
    Tolerances, check_inputs, integrate_auto,
};

/// A 6×6 matrix by rows.
type Matrix6 = [[f64; N_STATES]; N_STATES];

/// I − hγJ.
fn newton_matrix(jacobian: &Matrix6, h_gamma: f64) -> Matrix6 {
    std::array::from_fn(|r| {
        std::array::from_fn(|c| f64::from(u8::from(r == c)) - h_gamma * jacobian[r][c])
    })
}

/// Solves M X = B in place for B state-major 6×K (row r of B, the K directions of x_r,
/// contiguous) with nalgebra's LU with partial pivoting, B seen as a 6×K view of row
/// stride K. `false` if M is singular or X is not finite.
fn solve_rows(m: Matrix6, b: &mut [f64], k: usize) -> bool {
    let lu = SMatrix::<f64, N_STATES, N_STATES>::from_fn(|r, c| m[r][c]).lu();
    let solved = {
        let (rows, cols) = (Const::<N_STATES>, Dyn(k));
        let mut x = MatrixViewMut::from_slice_with_strides_generic(b, rows, cols, Dyn(k), U1);
        lu.solve_mut(&mut x)
    };
    solved && b.iter().all(|v| v.is_finite())
}

/// `dst = m · src` for state-major 6×K blocks.
fn apply_rows(m: &Matrix6, src: &[f64], dst: &mut [f64], k: usize) {
    for (row, m_row) in dst.chunks_exact_mut(k).zip(m) {
        row.fill(0.0);
        for (from, a) in src.chunks_exact(k).zip(m_row) {
            if *a != 0.0 {
                for (o, s) in row.iter_mut().zip(from) {
                    *o += a * s;
                }
            }
        }
    }
}

/// The HHRA state's Newton matrix I − hγJ, kept as its inverse (J by dual numbers): the
/// state's Newton iterations then cost a 6×6 product each.
pub(crate) struct StateNewton<'a> {
    model: &'a Model,
    jacobian: Matrix6,
    inverse: Matrix6,
}

impl<'a> StateNewton<'a> {
    pub(crate) fn new(model: &'a Model) -> Self {
        Self {
            model,
            jacobian: [[0.0; N_STATES]; N_STATES],
            inverse: [[0.0; N_STATES]; N_STATES],
        }
    }
}

impl NewtonSolve for StateNewton<'_> {
    fn jacobian(&mut self, _t: f64, y: &[f64]) {
        self.jacobian = self.model.jacobian_x(&std::array::from_fn(|r| y[r]));
    }

    fn factorize(&mut self, h_gamma: f64) -> bool {
        let mut inverse = [0.0; N_STATES * N_STATES];
        for r in 0..N_STATES {
            inverse[r * N_STATES + r] = 1.0;
        }
        let ok = solve_rows(
            newton_matrix(&self.jacobian, h_gamma),
            &mut inverse,
            N_STATES,
        );
        if ok {
            for (row, src) in self.inverse.iter_mut().zip(inverse.chunks_exact(N_STATES)) {
                row.copy_from_slice(src);
            }
        }
        ok
    }

    fn solve_in_place(&mut self, v: &mut [f64]) {
        let x: [f64; N_STATES] = std::array::from_fn(|r| v[r]);
        for (o, row) in v.iter_mut().zip(&self.inverse) {
            *o = row.iter().zip(&x).map(|(a, b)| a * b).sum();
        }
    }
}

/// The sensitivities and index quadratures of a [`ForwardSystem`], staggered after each
/// SDIRK4 state stage.
struct Tail<'s, 'a> {
    system: &'s ForwardSystem<'a>,
    k: usize,
    /// The sensitivities' tolerances (state-major 6×K), if they steer the step size.
    tol: Option<Tolerances>,
    /// S_n and Ṡ_n (state-major 6×K), q_n and q_{n+1} of the step being tried, and
    /// [S, q] at every output time, in order.
    ends: StaggeredEnds,
    /// Stage derivatives K_i, and the last stage value Σ_5 = S_{n+1}.
    stage_k: [Vec<f64>; 5],
    last: Vec<f64>,
    s: Vec<f64>,
    scratch: Vec<f64>,
    /// An augmented state [x, σ, q] and its derivative, for the system's evaluations.
    aug: Vec<f64>,
    daug: Vec<f64>,
    rates: Vec<f64>,
    /// Signed index integrands at the step's ends and their rates.
    integrands: [Vec<f64>; 4],
}

impl<'s, 'a> Tail<'s, 'a> {
    /// The tail from the augmented state `y` at time `t`.
    fn new(system: &'s ForwardSystem<'a>, t: f64, y: &[f64], tol: Option<Tolerances>) -> Self {
        let (k, m) = (system.directions(), system.sensitivity_len() - N_STATES);
        let n = system.dim();
        let mut daug = vec![0.0; n];
        system.rhs(t, y, &mut daug);
        Self {
            system,
            k,
            tol,
            ends: StaggeredEnds::new(
                y[N_STATES..N_STATES + m].to_vec(),
                daug[N_STATES..N_STATES + m].to_vec(),
                y[N_STATES + m..].to_vec(),
            ),
            stage_k: std::array::from_fn(|_| vec![0.0; m]),
            last: vec![0.0; m],
            s: vec![0.0; m],
            scratch: vec![0.0; m],
            aug: y.to_vec(),
            daug,
            rates: vec![0.0; n - N_STATES - m],
            integrands: std::array::from_fn(|_| vec![0.0; n - N_STATES - m]),
        }
    }

    fn m(&self) -> usize {
        self.ends.start.len()
    }
}

impl<'m> StageExtension<StateNewton<'m>> for Tail<'_, '_> {
    fn begin_step(&mut self) {
        self.ends.q_next.copy_from_slice(&self.ends.q);
    }

    fn stage(
        &mut self,
        i: usize,
        t_stage: f64,
        h: f64,
        y_stage: &[f64],
        _newton: &mut StateNewton<'m>,
        stats: &mut Stats,
    ) -> bool {
        let (hg, m, k) = (h * GAMMA, self.m(), self.k);
        stage_base(&mut self.s, &self.ends.start, &self.stage_k, i, h);
        // F(Y_i): the directional derivative at σ = 0
        self.aug[..N_STATES].copy_from_slice(y_stage);
        self.aug[N_STATES..N_STATES + m].fill(0.0);
        self.system
            .state_and_sensitivity_rhs(t_stage, &self.aug, &mut self.daug);
        stats.rhs_evals += 1;
        let j = self
            .system
            .model()
            .jacobian_x(&std::array::from_fn(|r| y_stage[r]));
        stats.jacobian_evals += 1;
        let sigma = &mut self.aug[N_STATES..N_STATES + m];
        for ((v, s), f) in sigma.iter_mut().zip(&self.s).zip(&self.daug[N_STATES..]) {
            *v = s + hg * f;
        }
        stats.lu_factorizations += 1;
        stats.lu_solves += 1;
        if !solve_rows(newton_matrix(&j, hg), sigma, k) {
            return false;
        }
        for ((kq, v), s) in self.stage_k[i].iter_mut().zip(&*sigma).zip(&self.s) {
            *kq = (v - s) / hg;
        }
        if i == 4 {
            self.last.copy_from_slice(sigma);
        }
        self.system.index_rates(&self.aug, &mut self.rates);
        for (qn, r) in self.ends.q_next.iter_mut().zip(&self.rates) {
            *qn += h * B[i] * r;
        }
        true
    }

    fn error(&mut self, h: f64, newton: &mut StateNewton<'m>, stats: &mut Stats) -> f64 {
        let Some(tol) = &self.tol else {
            return 0.0;
        };
        error_sum(&mut self.scratch, &self.stage_k, h);
        apply_rows(&newton.inverse, &self.scratch, &mut self.s, self.k);
        stats.lu_solves += 1;
        tol.norm(&self.s, &self.ends.start, &self.last)
    }

    fn accept(&mut self, h: f64) {
        // the increments of the quadratures whose λ_{1,j} changes sign over the step
        let [g0, g1, d0, d1] = &mut self.integrands;
        let system = self.system;
        system.signed_index_rates(&self.ends.start, g0);
        system.signed_index_rates(&self.last, g1);
        // the rates, all at once on the first sign change (the padded sums are cheaper
        // than one plain sum per entry)
        let mut have_rates = false;
        for j in 0..g0.len() {
            let rates = || {
                if !have_rates {
                    system.signed_index_rates(&self.ends.rate, d0);
                    system.signed_index_rates(&self.stage_k[4], d1);
                    have_rates = true;
                }
                (d0[j], d1[j])
            };
            if let Some(c) = step_correction(h, (g0[j], g1[j]), rates, (&C, &B)) {
                self.ends.q_next[j] += c;
            }
        }
        self.ends.accept((&self.last, &self.stage_k[4]));
    }

    fn output(&mut self, theta: f64, h: f64) {
        self.ends.output(theta, h, (&self.last, &self.stage_k[4]));
    }
}

/// The implicit phases of [`Method::Auto`] for a [`ForwardSystem`]: SDIRK4 on the state,
/// the sensitivities and quadratures staggered ([`Tail`]), written back in the augmented
/// layout.
struct StaggeredPhase<'s, 'a> {
    system: &'s ForwardSystem<'a>,
}

impl ImplicitPhase for StaggeredPhase<'_, '_> {
    fn run(
        &mut self,
        y: &[f64],
        t_out: &[f64],
        options: &SolveOptions,
        out: &mut Output<f64>,
        stop_below: f64,
    ) -> Result<(Stats, Option<Handover<f64>>), SolveError> {
        let system = self.system;
        let m = system.sensitivity_len() - N_STATES;
        // the controlled components: the state, then (with full error control) the
        // sensitivities
        let atol = Tolerances::new(system, options).atol;
        let state_options = SolveOptions {
            atol: Some(atol[..N_STATES].to_vec()),
            ..options.clone()
        };
        let sensitivity_tol = (atol.len() > N_STATES)
            .then(|| Tolerances::with_atol(options.rtol, atol[N_STATES..N_STATES + m].to_vec()));
        let mut tail = Tail::new(system, t_out[0], y, sensitivity_tol);
        let model = system.model();
        let mut states = Output::new(N_STATES, t_out.len());
        let (stats, back) = integrate_with(
            model,
            &mut StateNewton::new(model),
            &y[..N_STATES],
            t_out,
            &state_options,
            &mut states,
            &mut tail,
            Some(stop_below),
        )?;
        let rest = system.dim() - N_STATES;
        for (x, r) in states.y.chunks(N_STATES).zip(tail.ends.out.chunks(rest)) {
            out.push(x);
            out.push(r);
        }
        let back = back.map(|b| {
            let mut y = b.y;
            y.extend_from_slice(&tail.ends.start);
            y.extend_from_slice(&tail.ends.q);
            Handover { y, ..b }
        });
        Ok((stats, back))
    }
}

/// Solves `system` on `t_out` with [`Method::Auto`]: the augmented states at every output
/// time, as the explicit methods return them.
pub(super) fn solve(
    system: &ForwardSystem,
    t_out: &[f64],
    options: &SolveOptions,
) -> Result<Solution, SolveError> {
    let y0 = system.initial_state();
    check_inputs(system, &y0, t_out, Method::Auto, options)?;
    let mut out = Output::new(system.dim(), t_out.len());
    out.push(&y0);
    let mut phase = StaggeredPhase { system };
    let stats = integrate_auto(system, &mut phase, &y0, t_out, options, &mut out)?;
    Ok(Solution {
        t: t_out.to_vec(),
        y: out.y,
        dim: system.dim(),
        stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 6×6 matrix with a zero leading entry (so the elimination must pivot).
    fn matrix() -> Matrix6 {
        std::array::from_fn(|r| {
            std::array::from_fn(|c| {
                if r == 0 && c == 0 {
                    0.0
                } else {
                    ((r * 7 + c * 3) % 11) as f64 - 4.0 + if r == c { 9.0 } else { 0.0 }
                }
            })
        })
    }

    #[test]
    fn solve_rows_solves_with_pivoting() {
        let (m, k) = (matrix(), 3);
        let x: Vec<f64> = (0..N_STATES * k).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut b = vec![0.0; x.len()];
        apply_rows(&m, &x, &mut b, k);
        assert!(solve_rows(m, &mut b, k));
        for (got, want) in b.iter().zip(&x) {
            assert!((got - want).abs() < 1e-13, "{got} vs {want}");
        }
    }

    #[test]
    fn solve_rows_refuses_a_singular_matrix() {
        let mut m = matrix();
        m[3] = m[1];
        assert!(!solve_rows(m, &mut [1.0; N_STATES], 1));
    }
}
