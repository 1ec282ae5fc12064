//! The step loop shared by the explicit embedded Runge–Kutta pairs, DOPRI5 and DOP853
//! (Hairer, Nørsett & Wanner, Solving ODEs I, II.4-II.6 and II.10).
//!
//! One step from (t_n, y_n) with h: the pair computes its stages k_1..k_s and
//! $y_{n+1} = y_n + h\sum_i b_i k_i$ and returns its error norm err (the weighted RMS norm of
//! [`Tolerances`]). A non-finite err (an overflowing stage) retries with h/10; err > 1
//! retries with the pair's smaller step; otherwise the step is accepted: the state's
//! domain is checked, the |g| quadratures are corrected ([`AbsQuadratures`]), the system
//! is told ([`OdeSystem::step_accepted`]), every output time in (t_n, t_{n+1}] is written,
//! and $k_1 ← f(t_{n+1}, y_{n+1})$ (FSAL: the last stage of a step is the first of the
//! next). The next step is the pair's proposal, at most `max_step`, and no larger than h
//! right after a rejection (Hairer's rule, which stops a step from oscillating about the
//! acceptable size).
//!
//! **Dense output.** Both pairs' continuous extensions have Hairer's form
//! $$u(θ) = y_n + θ\bigl(r_2 + (1−θ)\bigl(r_3 + θ\,(r_4 + (1−θ)\,r_5(θ))\bigr)\bigr),$$
//! $r_2 = y_{n+1} − y_n$, $r_3 = h f_n − r_2$, $r_4 = r_2 − h f_{n+1} − r_3$ (a cubic Hermite
//! interpolant so far), with the pair's own higher part $r_5(θ)$: a constant for DOPRI5
//! (order 4), a cubic in θ for DOP853 (order 7, from three more stages).

use super::abs_quadrature::AbsQuadratures;
use super::{
    Handover, OdeSystem, Output, SolveOptions, Stats, StepEnds, StiffnessWatch, Tolerances,
    check_state, check_step, initial_step,
};
use crate::error::SolveError;
use crate::scalar::Scalar;

/// An explicit embedded pair: its stages, error estimate, step-size rule and the higher
/// part of its dense output. The scratch it needs it owns.
pub(super) trait EmbeddedPair<T: Scalar> {
    /// Stage slots (the step's stages, f(t_{n+1}, y_{n+1}) and any dense-output stages).
    const STAGES: usize;
    /// The slot of f(t_{n+1}, y_{n+1}), the next step's first stage.
    const FSAL: usize;
    /// Order of the propagated solution, for the initial step estimate.
    const ORDER: i32;
    /// Nodes c and weights b of the solution, for the |g| quadrature corrections.
    const NODES: &'static [f64];
    const WEIGHTS: &'static [f64];

    /// The stages after k\[0\] = f(t, y_n), y_{n+1} written into `ends` = (y_n, y_{n+1}),
    /// and the error norm (non-finite if a stage overflowed). Counts its evaluations.
    #[allow(clippy::too_many_arguments)]
    fn attempt(
        &mut self,
        system: &impl OdeSystem<T>,
        t: f64,
        h: f64,
        tol: &Tolerances,
        ends: (&[T], &mut [T]),
        k: &mut [Vec<T>],
        stats: &mut Stats,
    ) -> f64;

    /// The step to retry with after a rejection with error `err` > 1.
    fn rejected(&self, h: f64, err: f64) -> f64;

    /// The step proposed after an accepted one with error `err` ≤ 1.
    fn accepted(&mut self, h: f64, err: f64) -> f64;

    /// After acceptance, k\[FSAL\] = f(t_{n+1}, y_{n+1}) if the stages did not compute it.
    fn complete(
        &mut self,
        _system: &impl OdeSystem<T>,
        _t_new: f64,
        _y1: &[T],
        _k: &mut [Vec<T>],
        _stats: &mut Stats,
    ) {
    }

    /// Whether this pair hands the integration over once its steps are stability-bound
    /// ([`EmbeddedPair::stiff`]); such a run skips the [`StiffnessWatch`].
    fn hands_over_when_stiff(&self) -> bool {
        false
    }

    /// After acceptance (before the step is counted in `steps`): whether the steps are now
    /// stability-bound and the integration should hand over.
    fn stiff(
        &mut self,
        _steps: usize,
        _h: f64,
        _tol: &Tolerances,
        _ends: (&[T], &[T]),
        _k: &[Vec<T>],
    ) -> bool {
        false
    }

    /// Before the outputs inside an accepted step: whatever the dense output needs beyond
    /// the step's stages.
    fn prepare_dense(
        &mut self,
        _system: &impl OdeSystem<T>,
        _t: f64,
        _h: f64,
        _y: &[T],
        _k: &mut [Vec<T>],
        _stats: &mut Stats,
    ) {
    }

    /// The higher part r_5(θ) of the dense output (module docs), of every component into
    /// `tails`.
    fn dense_tails(&self, th: f64, h: f64, k: &[Vec<T>], tails: &mut [T]);
}

/// Integrates from `t_out[0]` (its output already written) with `pair`, writing every later
/// output; returns where it stopped if the pair handed over before the end.
pub(super) fn integrate<T: Scalar, P: EmbeddedPair<T>>(
    system: &impl OdeSystem<T>,
    pair: &mut P,
    y0: &[T],
    t_out: &[f64],
    options: &SolveOptions,
    out: &mut Output<T>,
) -> Result<(Stats, Option<Handover<T>>), SolveError> {
    let n = system.dim();
    let tol = Tolerances::new(system, options);
    let mut stats = Stats::default();
    let t_end = *t_out.last().expect("checked non-empty");
    let mut t = t_out[0];
    let mut y = y0.to_vec();
    let mut k: Vec<Vec<T>> = vec![vec![T::zero(); n]; P::STAGES];
    system.rhs(t, &y, &mut k[0]);
    stats.rhs_evals += 1;
    let h_max = options.max_step.unwrap_or(t_end - t);
    let mut h = options
        .initial_step
        .unwrap_or_else(|| initial_step(system, t, &y, &k[0], P::ORDER, &tol, &mut stats))
        .min(h_max);
    let (mut y1, mut dense, mut tails) =
        (vec![T::zero(); n], vec![T::zero(); n], vec![T::zero(); n]);
    // Hairer's dense-output coefficients r2, r3, r4 of the current step
    let (mut r2, mut r3, mut r4) = (vec![T::zero(); n], vec![T::zero(); n], vec![T::zero(); n]);
    let mut abs_quadratures = AbsQuadratures::new(system, &y, (P::NODES, P::WEIGHTS));
    let mut watch = (!pair.hands_over_when_stiff()).then(|| StiffnessWatch::new(t));
    let mut next_out = 1;
    let mut last_rejected = false;

    while next_out < t_out.len() {
        check_step(&stats, options, t, h)?;
        if let Some(watch) = &mut watch {
            watch.check(&stats, options, t, t_end)?;
        }
        let last = t + h >= t_end;
        if last {
            h = t_end - t;
        }
        let err = pair.attempt(system, t, h, &tol, (&y, &mut y1), &mut k, &mut stats);
        if !err.is_finite() {
            stats.rejected_steps += 1;
            h *= 0.1;
            last_rejected = true;
            continue;
        }
        if err > 1.0 {
            stats.rejected_steps += 1;
            h = pair.rejected(h, err);
            last_rejected = true;
            continue;
        }
        let h_proposed = pair.accepted(h, err);
        let t_new = if last { t_end } else { t + h };
        check_state(system, t_new, &y1)?;
        pair.complete(system, t_new, &y1, &mut k, &mut stats);
        if let Some(abs) = &mut abs_quadratures {
            abs.refine(system, h, &k[0], (&mut y1, &k[P::FSAL]));
        }
        system.step_accepted(StepEnds {
            t: (t, t_new),
            y: (&y, &y1),
            f: (&k[0], &k[P::FSAL]),
        });
        let stiff = pair.stiff(stats.steps, h, &tol, (&y, &y1), &k);
        if next_out < t_out.len() && t_out[next_out] < t_new {
            pair.prepare_dense(system, t, h, &y, &mut k, &mut stats);
            // the step's lower coefficients, once for all its output times
            for i in 0..n {
                r2[i] = y1[i] - y[i];
                r3[i] = k[0][i] * h - r2[i];
                r4[i] = r2[i] - k[P::FSAL][i] * h - r3[i];
            }
        }
        while next_out < t_out.len() && t_out[next_out] <= t_new {
            let to = t_out[next_out];
            if to == t_new {
                out.push(&y1);
            } else {
                let th = (to - t) / h;
                let th1 = 1.0 - th;
                pair.dense_tails(th, h, &k, &mut tails);
                let terms = y.iter().zip(&r2).zip(&r3).zip(&r4).zip(&tails);
                for (u, ((((y, r2), r3), r4), r5)) in dense.iter_mut().zip(terms) {
                    *u = *y + (*r2 + (*r3 + (*r4 + *r5 * th1) * th) * th1) * th;
                }
                out.push(&dense);
            }
            next_out += 1;
        }
        y.copy_from_slice(&y1);
        k.swap(0, P::FSAL);
        t = t_new;
        stats.steps += 1;
        let mut h_new = h_proposed.min(h_max);
        if last_rejected {
            h_new = h_new.min(h);
        }
        last_rejected = false;
        h = h_new;
        if stiff && next_out < t_out.len() {
            return Ok((stats, Some(Handover { t, y, h, next_out })));
        }
    }
    Ok((stats, None))
}
