//! L-stable SDIRK of order 4 with an embedded order-3 solution, five stages, γ = 1/4
//! (Hairer & Wanner, Solving ODEs II, Table IV.6.5; the method of their code SDIRK4).
//!
//! Stage i solves $Y_i = s_i + hγ f(Y_i)$, $s_i = y_n + h\sum_{j<i} a_{ij} k_j$, by
//! simplified Newton with the matrix $I − hγJ$ and $J = ∂f/∂y$ at $(t_n, y_n)$. The method
//! is stiffly accurate ($y_{n+1} = Y_5$). The error estimate
//! $(I − hγJ)^{-1} h\sum (b_i − \hat b_i) k_i$ is filtered through the Newton matrix, as in
//! Hairer's codes, so stiff components do not spoil it. Outputs between steps come from
//! cubic Hermite interpolation (order 3), so the steps do not depend on the output grid.

use super::{
    Handover, NewtonSolve, OdeSystem, Output, SolveOptions, Stats, StepEnds, Tolerances,
    check_state, initial_step,
};
use crate::error::SolveError;

/// γ, the diagonal of A.
pub(crate) const GAMMA: f64 = 0.25;
/// c.
pub(crate) const C: [f64; 5] = [0.25, 0.75, 11.0 / 20.0, 0.5, 1.0];
/// Strictly lower part of A.
pub(crate) const A: [[f64; 4]; 5] = [
    [0.0, 0.0, 0.0, 0.0],
    [0.5, 0.0, 0.0, 0.0],
    [17.0 / 50.0, -1.0 / 25.0, 0.0, 0.0],
    [371.0 / 1360.0, -137.0 / 2720.0, 15.0 / 544.0, 0.0],
    [25.0 / 24.0, -49.0 / 48.0, 125.0 / 16.0, -85.0 / 12.0],
];
/// b (= last row of A, with γ): order 4.
pub(crate) const B: [f64; 5] = [25.0 / 24.0, -49.0 / 48.0, 125.0 / 16.0, -85.0 / 12.0, 0.25];
/// b̂: the embedded order-3 weights.
pub(crate) const B_HAT: [f64; 5] = [59.0 / 48.0, -17.0 / 96.0, 225.0 / 32.0, -85.0 / 12.0, 0.0];

/// Order of the propagated solution, for the initial step estimate.
pub(super) const ORDER: i32 = 4;
const MAX_NEWTON: usize = 8;
const SAFETY: f64 = 0.9;
/// Consecutive steps below `stop_below` before [`integrate_with`] hands back.
const SLOW_STEPS: usize = 20;

/// Extra equations solved stage by stage after the state's Newton iteration, with the same
/// LU factors `N` (e.g. the staggered sensitivity equations). `()` is no extension.
pub(crate) trait StageExtension<N> {
    /// Called before the stages of each step attempt, with the state y_n.
    fn begin_step(&mut self) {}
    /// Solves the extension's stage `i` at time `t_stage` given the converged state stage
    /// value `y_stage`; `false` if it failed to converge (the step is retried smaller).
    fn stage(
        &mut self,
        i: usize,
        t_stage: f64,
        h: f64,
        y_stage: &[f64],
        newton: &mut N,
        stats: &mut Stats,
    ) -> bool;
    /// The extension's error norm for the step (0 if it does not steer the step size).
    fn error(&mut self, h: f64, newton: &mut N, stats: &mut Stats) -> f64;
    /// The step was accepted (called after the outputs inside it).
    fn accept(&mut self, h: f64);
    /// The state at t_n + θh was written to the output (θ ∈ (0, 1], before
    /// [`StageExtension::accept`]): write the extension's part too.
    fn output(&mut self, theta: f64, h: f64);
}

/// s_i = y_n + h Σ_{j<i} a_ij k_j, the known part of stage i (k: the stage derivatives).
pub(crate) fn stage_base(s: &mut [f64], y: &[f64], k: &[Vec<f64>], i: usize, h: f64) {
    for (q, sq) in s.iter_mut().enumerate() {
        let mut acc = y[q];
        for (j, a) in A[i][..i].iter().enumerate() {
            acc += h * a * k[j][q];
        }
        *sq = acc;
    }
}

/// e = h Σ_i (b_i − b̂_i) k_i, the embedded error estimate before it is filtered through
/// the Newton matrix.
pub(crate) fn error_sum(e: &mut [f64], k: &[Vec<f64>], h: f64) {
    for (q, eq) in e.iter_mut().enumerate() {
        *eq = h * (0..5).map(|i| (B[i] - B_HAT[i]) * k[i][q]).sum::<f64>();
    }
}

/// Cubic Hermite weights for (y_n, h f_n, y_{n+1}, h f_{n+1}) at θ. Since w0 + w2 = 1,
/// callers evaluate y_n + w2 (y_{n+1} − y_n) + h (w1 f_n + w3 f_{n+1}), exact for constants.
pub(crate) fn hermite(th: f64) -> [f64; 4] {
    let (t2, t3) = (th * th, th * th * th);
    [
        2.0 * t3 - 3.0 * t2 + 1.0,
        t3 - 2.0 * t2 + th,
        -2.0 * t3 + 3.0 * t2,
        t3 - t2,
    ]
}

/// u(θ) = y_n + w₂ (y_{n+1} − y_n) + h (w₁ f_n + w₃ f_{n+1}) into `dst`: the cubic
/// Hermite interpolant between the step's ends ([`hermite`]'s weights at θ).
pub(crate) fn hermite_into(
    dst: &mut [f64],
    th: f64,
    h: f64,
    (y0, f0): (&[f64], &[f64]),
    (y1, f1): (&[f64], &[f64]),
) {
    let w = hermite(th);
    for q in 0..dst.len() {
        dst[q] = y0[q] + w[2] * (y1[q] - y0[q]) + h * (w[1] * f0[q] + w[3] * f1[q]);
    }
}

/// The staggered unknowns of a [`StageExtension`] at the start of the step being tried
/// (S_n, Ṡ_n and the index quadratures q_n), the quadratures q_{n+1} it accumulates, and
/// the outputs [S, q] written so far. The extension keeps S_{n+1} and Ṡ_{n+1} (its last
/// stage value and derivative, SDIRK4 being stiffly accurate) and hands them in.
pub(crate) struct StaggeredEnds {
    pub(crate) start: Vec<f64>,
    pub(crate) rate: Vec<f64>,
    pub(crate) q: Vec<f64>,
    pub(crate) q_next: Vec<f64>,
    pub(crate) out: Vec<f64>,
}

impl StaggeredEnds {
    /// Starts at S_n = `start` with rate Ṡ_n = `rate` and quadratures q_n = `q`, no outputs
    /// written yet.
    pub(crate) fn new(start: Vec<f64>, rate: Vec<f64>, q: Vec<f64>) -> Self {
        Self {
            start,
            rate,
            q_next: q.clone(),
            q,
            out: Vec::new(),
        }
    }

    /// Writes [S, q] at t_n + θh (θ ∈ (0, 1]), with `end` = (S_{n+1}, Ṡ_{n+1}): S cubic
    /// Hermite, the monotone quadratures linear.
    pub(crate) fn output(&mut self, theta: f64, h: f64, end: (&[f64], &[f64])) {
        if theta == 1.0 {
            self.out.extend_from_slice(end.0);
            self.out.extend_from_slice(&self.q_next);
            return;
        }
        let at = self.out.len();
        self.out.resize(at + self.start.len(), 0.0);
        let start = (&self.start[..], &self.rate[..]);
        hermite_into(&mut self.out[at..], theta, h, start, end);
        for (q, qn) in self.q.iter().zip(&self.q_next) {
            self.out.push(q + theta * (qn - q));
        }
    }

    /// The step was accepted: its end, `end` = (S_{n+1}, Ṡ_{n+1}) and q_{n+1}, is the next
    /// one's start.
    pub(crate) fn accept(&mut self, (s, rate): (&[f64], &[f64])) {
        self.start.copy_from_slice(s);
        self.rate.copy_from_slice(rate);
        self.q.copy_from_slice(&self.q_next);
    }
}

impl<N> StageExtension<N> for () {
    fn stage(&mut self, _: usize, _: f64, _: f64, _: &[f64], _: &mut N, _: &mut Stats) -> bool {
        true
    }
    fn error(&mut self, _: f64, _: &mut N, _: &mut Stats) -> f64 {
        0.0
    }
    fn accept(&mut self, _: f64) {}
    fn output(&mut self, _: f64, _: f64) {}
}

/// SDIRK4 with the Newton matrices of `newton` and an extension solved after each state
/// stage. Integrates from `t_out[0]`; the caller has written the output there. With
/// `stop_below`, stops (and says where) once [`SLOW_STEPS`] accepted steps in a row were
/// shorter than it, or a failed step would be: [`Method::Auto`](super::Method::Auto) then
/// goes back to DOPRI5.
#[allow(clippy::too_many_arguments)]
pub(crate) fn integrate_with<N: NewtonSolve>(
    system: &impl OdeSystem,
    newton: &mut N,
    y0: &[f64],
    t_out: &[f64],
    options: &SolveOptions,
    out: &mut Output<f64>,
    ext: &mut impl StageExtension<N>,
    stop_below: Option<f64>,
) -> Result<(Stats, Option<Handover<f64>>), SolveError> {
    let n = system.dim();
    let tol = Tolerances::new(system, options);
    let rtol = tol.rtol;
    let kappa = (10.0 * f64::EPSILON / rtol).max(0.03_f64.min(rtol.sqrt()));
    let mut stats = Stats::default();

    let t_end = *t_out.last().expect("checked non-empty");
    let mut t = t_out[0];
    let mut y = y0.to_vec();
    let mut f0 = vec![0.0; n];
    system.rhs(t, &y, &mut f0);
    stats.rhs_evals += 1;
    let h_max = options.max_step.unwrap_or(t_end - t);
    let mut h_proposed = options
        .initial_step
        .unwrap_or_else(|| initial_step(system, t, &y, &f0, ORDER, &tol, &mut stats))
        .min(h_max);

    let mut k: Vec<Vec<f64>> = vec![vec![0.0; n]; 5];
    let (mut s, mut yi, mut fy, mut delta, mut err) = (
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
    );
    let mut jac_current = false;
    let mut factored_h = f64::NAN;
    let mut next_out = 1;
    let mut eta_old = 1.0_f64;
    let mut slow = 0usize;

    while next_out < t_out.len() {
        super::check_step(&stats, options, t, h_proposed)?;
        let (h, last) = if t + h_proposed >= t_end - 1e-12 * t_end.abs() {
            (t_end - t, true)
        } else {
            (h_proposed, false)
        };
        if !jac_current {
            newton.jacobian(t, &y);
            stats.jacobian_evals += 1;
            jac_current = true;
            factored_h = f64::NAN;
        }
        let hg = h * GAMMA;
        if factored_h != h {
            stats.lu_factorizations += 1;
            if !newton.factorize(hg) {
                if h < 1e-3 * h_proposed.max(f64::MIN_POSITIVE) {
                    return Err(SolveError::SingularMatrix { t });
                }
                h_proposed = 0.5 * h;
                stats.rejected_steps += 1;
                if let Some(back) = give_up(stop_below, h_proposed, t, &y, next_out, t_out) {
                    return Ok((stats, Some(back)));
                }
                continue;
            }
            factored_h = h;
        }

        // stages
        let mut newton_ok = true;
        ext.begin_step();
        for i in 0..5 {
            stage_base(&mut s, &y, &k, i, h);
            let guess = if i == 0 { &f0 } else { &k[i - 1] };
            for ((v, b), g) in yi.iter_mut().zip(&s).zip(guess) {
                *v = b + hg * g;
            }
            let mut prev_norm = f64::INFINITY;
            let mut converged = false;
            for it in 0..MAX_NEWTON {
                system.rhs(t + C[i] * h, &yi, &mut fy);
                stats.rhs_evals += 1;
                stats.newton_iterations += 1;
                for q in 0..n {
                    delta[q] = s[q] + hg * fy[q] - yi[q];
                }
                newton.solve_in_place(&mut delta);
                stats.lu_solves += 1;
                for q in 0..n {
                    yi[q] += delta[q];
                }
                let norm = tol.norm(&delta, &y, &yi);
                if !norm.is_finite() {
                    break;
                }
                let eta = if it == 0 {
                    eta_old
                } else {
                    let theta = norm / prev_norm;
                    if theta >= 0.99 {
                        break;
                    }
                    theta / (1.0 - theta)
                };
                if eta * norm <= kappa || norm <= f64::EPSILON {
                    eta_old = eta.max(f64::EPSILON).powf(0.8);
                    converged = true;
                    break;
                }
                if it > 0 {
                    eta_old = eta;
                }
                prev_norm = norm;
            }
            if !converged {
                newton_ok = false;
                break;
            }
            for q in 0..n {
                k[i][q] = (yi[q] - s[q]) / hg;
            }
            if !ext.stage(i, t + C[i] * h, h, &yi, newton, &mut stats) {
                newton_ok = false;
                break;
            }
        }
        if !newton_ok {
            stats.rejected_steps += 1;
            eta_old = 1.0;
            h_proposed = 0.25 * h;
            if let Some(back) = give_up(stop_below, h_proposed, t, &y, next_out, t_out) {
                return Ok((stats, Some(back)));
            }
            if h_proposed < 16.0 * f64::EPSILON * t.abs().max(1e-300) {
                return Err(SolveError::NewtonFailure { t, h });
            }
            continue;
        }

        error_sum(&mut err, &k, h);
        newton.solve_in_place(&mut err);
        stats.lu_solves += 1;
        let e = tol
            .norm(&err, &y, &yi)
            .max(ext.error(h, newton, &mut stats));
        let fac = if e.is_finite() {
            (SAFETY * e.max(1e-10).powf(-0.25)).clamp(0.2, 5.0)
        } else {
            0.2
        };
        if e <= 1.0 {
            let t_new = if last { t_end } else { t + h };
            check_state(system, t_new, &yi)?;
            system.step_accepted(StepEnds {
                t: (t, t_new),
                y: (&y, &yi),
                f: (&f0, &k[4]),
            });
            // dense output: cubic Hermite on (y_n, f_n, y_{n+1}, f_{n+1}), order 3
            while next_out < t_out.len() && t_out[next_out] <= t_new {
                let to = t_out[next_out];
                if to == t_new {
                    out.push(&yi);
                    ext.output(1.0, h);
                } else {
                    let th = (to - t) / h;
                    hermite_into(&mut delta, th, h, (&y, &f0), (&yi, &k[4]));
                    out.push(&delta);
                    ext.output(th, h);
                }
                next_out += 1;
            }
            t = t_new;
            y.copy_from_slice(&yi);
            f0.copy_from_slice(&k[4]);
            jac_current = false;
            stats.steps += 1;
            stats.implicit_steps += 1;
            ext.accept(h);
            h_proposed = (h * fac).min(h_max);
            if let Some(h_slow) = stop_below {
                slow = if h < h_slow { slow + 1 } else { 0 };
                if slow >= SLOW_STEPS && next_out < t_out.len() {
                    let (y, h) = (y.clone(), h_proposed);
                    return Ok((stats, Some(Handover { t, y, h, next_out })));
                }
            }
        } else {
            stats.rejected_steps += 1;
            h_proposed = h * fac.min(1.0);
        }
    }
    Ok((stats, None))
}

/// With `stop_below`, a failed Newton iteration or factorization that leaves the next step
/// below it hands back at once (from the last accepted state, DOPRI5 to try `stop_below`)
/// instead of shrinking the step further.
fn give_up(
    stop_below: Option<f64>,
    h_next: f64,
    t: f64,
    y: &[f64],
    next_out: usize,
    t_out: &[f64],
) -> Option<Handover<f64>> {
    let h = stop_below.filter(|h| h_next < *h && next_out < t_out.len())?;
    Some(Handover {
        t,
        y: y.to_vec(),
        h,
        next_out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The order conditions up to order 4 for b, and up to order 3 for b̂.
    #[test]
    fn tableau_order_conditions() {
        let a = |i: usize, j: usize| -> f64 {
            if j < i {
                A[i][j]
            } else if i == j {
                GAMMA
            } else {
                0.0
            }
        };
        for (i, c) in C.iter().enumerate() {
            let row: f64 = (0..5).map(|j| a(i, j)).sum();
            assert!((row - c).abs() < 1e-14, "row sum {i}");
        }
        let ac: Vec<f64> = (0..5)
            .map(|i| (0..5).map(|j| a(i, j) * C[j]).sum())
            .collect();
        let aac: Vec<f64> = (0..5)
            .map(|i| (0..5).map(|j| a(i, j) * ac[j]).sum())
            .collect();
        let ac2: Vec<f64> = (0..5)
            .map(|i| (0..5).map(|j| a(i, j) * C[j] * C[j]).sum())
            .collect();
        let check = |b: &[f64; 5], order: usize| {
            let dot = |v: &dyn Fn(usize) -> f64| (0..5).map(|i| b[i] * v(i)).sum::<f64>();
            let mut conds = vec![(dot(&|_| 1.0), 1.0)];
            if order >= 2 {
                conds.push((dot(&|i| C[i]), 0.5));
            }
            if order >= 3 {
                conds.push((dot(&|i| C[i] * C[i]), 1.0 / 3.0));
                conds.push((dot(&|i| ac[i]), 1.0 / 6.0));
            }
            if order >= 4 {
                conds.push((dot(&|i| C[i].powi(3)), 0.25));
                conds.push((dot(&|i| C[i] * ac[i]), 1.0 / 8.0));
                conds.push((dot(&|i| ac2[i]), 1.0 / 12.0));
                conds.push((dot(&|i| aac[i]), 1.0 / 24.0));
            }
            for (k, (got, want)) in conds.into_iter().enumerate() {
                assert!(
                    (got - want).abs() < 1e-13,
                    "order {order} condition {k}: {got} vs {want}"
                );
            }
        };
        check(&B, 4);
        check(&B_HAT, 3);
        // stiffly accurate: b is the last row of A
        for j in 0..4 {
            assert_eq!(B[j], A[4][j]);
        }
    }
}
