//! Dormand–Prince 5(4) with PI step control and fourth-order dense output
//! (Hairer, Nørsett & Wanner, Solving ODEs I, II.5 and II.6; the coefficients are those of
//! their code DOPRI5).

use super::abs_quadrature::AbsQuadratures;
use super::stage_sum::combine;
use super::{
    Handover, OdeSystem, Output, SolveOptions, Stats, StepEnds, StiffnessWatch, Tolerances,
    check_state, check_step, initial_step,
};
use crate::error::SolveError;
use crate::scalar::Scalar;

const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// The weights b of the solution (the last row of A; stage 7 has none).
const B: [f64; 6] = A[6];
/// b − b̂: the error estimate's weights.
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];
/// Dense-output weights of DOPRI5.
const D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

const SAFETY: f64 = 0.9;
const BETA: f64 = 0.04;

/// Stiffness test, after Hairer & Wanner II, IV.2 (their DOPRI5): h·ρ with
/// ρ = ‖f(y_{n+1}) − f(Y_6)‖/‖y_{n+1} − Y_6‖, the dominant eigenvalue as the last two
/// stages (both at t_n + h) see it, tested every [`STIFF_EVERY`] accepted steps. Hairer
/// switches when h·ρ > 3.25 (the real-axis stability limit) holds 15 times; the HHRA's
/// stiff mode is a barely damped oscillation near the imaginary axis, where DOPRI5's steps
/// stall at h·ρ ≈ 1.5-2 and single estimates scatter widely (a tenth of them are below 0.4
/// in the stability-bound tail, a fifth above 1.5 in the no-load transient). So the test is
/// on a running mean: h·ρ (capped at 4) averaged with weight 1/8 over the tests, and the
/// steps are called stability-bound once that mean exceeds [`STIFF_H_RHO`] after at least
/// [`STIFF_TESTS`] tests.
const STIFF_H_RHO: f64 = 1.2;
const STIFF_EVERY: usize = 4;
pub(crate) const STIFF_TESTS: usize = 16;

pub(super) fn integrate<T: Scalar>(
    system: &impl OdeSystem<T>,
    y0: &[T],
    t_out: &[f64],
    options: &SolveOptions,
    out: &mut Output<T>,
) -> Result<Stats, SolveError> {
    integrate_until_stiff(system, y0, t_out, options, out, None).map(|(stats, _)| stats)
}

/// DOPRI5 to the end, or with `stop_when_stiff = Some(n)` until the stiffness test holds
/// after at least n (≥ [`STIFF_TESTS`]) tests.
pub(crate) fn integrate_until_stiff<T: Scalar>(
    system: &impl OdeSystem<T>,
    y0: &[T],
    t_out: &[f64],
    options: &SolveOptions,
    out: &mut Output<T>,
    stop_when_stiff: Option<usize>,
) -> Result<(Stats, Option<Handover<T>>), SolveError> {
    let n = system.dim();
    let tol = Tolerances::new(system, options);
    let mut stats = Stats::default();
    let t_end = *t_out.last().expect("checked non-empty");
    let mut t = t_out[0];
    let mut y = y0.to_vec();
    let mut k: Vec<Vec<T>> = vec![vec![T::zero(); n]; 7];
    system.rhs(t, &y, &mut k[0]);
    stats.rhs_evals += 1;
    let h_max = options.max_step.unwrap_or(t_end - t);
    let mut h = options
        .initial_step
        .unwrap_or_else(|| initial_step(system, t, &y, &k[0], 5, &tol, &mut stats))
        .min(h_max);
    let (mut y1, mut tmp, mut err) = (vec![T::zero(); n], vec![T::zero(); n], vec![T::zero(); n]);
    let zeros = vec![T::zero(); n];
    let unread = n - system.quadratures();
    let mut abs_quadratures = AbsQuadratures::new(system, &y, (&C, &B));
    // Y_6 for the stiffness test, which reads the controlled components only
    let mut y_stage6 = if stop_when_stiff.is_some() {
        vec![T::zero(); tol.atol.len()]
    } else {
        Vec::new()
    };
    let (mut h_rho_mean, mut tests) = (0.0_f64, 0usize);
    let mut stiff = false;
    let mut fac_old = 1e-4_f64;
    let mut next_out = 1;
    let mut last_rejected = false;

    let mut watch = StiffnessWatch::new(t);
    while next_out < t_out.len() {
        check_step(&stats, options, t, h)?;
        // Auto's DOPRI5 phase hands a stiff stretch over to SDIRK4 instead
        if stop_when_stiff.is_none() {
            watch.check(&stats, options, t, t_end)?;
        }
        let last = t + h >= t_end;
        if last {
            h = t_end - t;
        }
        for s in 1..7 {
            let (done, rest) = k.split_at_mut(s);
            // the quadratures of the intermediate stages are never read
            let len = if s == 6 { n } else { unread };
            combine(&mut tmp[..len], &y, done, &A[s][..s], h);
            if s == 6 {
                y1.copy_from_slice(&tmp);
            } else if s == 5 && stop_when_stiff.is_some() {
                y_stage6.copy_from_slice(&tmp[..tol.atol.len()]);
            }
            if s < 6 && B[s] == 0.0 {
                // stage 2: no weight in y_{n+1} or the dense output
                system.rhs_without_quadratures(t + C[s] * h, &tmp, &mut rest[0]);
            } else {
                system.rhs(t + C[s] * h, &tmp, &mut rest[0]);
            }
        }
        stats.rhs_evals += 6;
        let m = tol.atol.len();
        combine(&mut err[..m], &zeros[..m], &k, &E, h);
        let e = tol.norm(&err[..m], &y, &y1);
        if !e.is_finite() {
            stats.rejected_steps += 1;
            h *= 0.1;
            last_rejected = true;
            continue;
        }
        let expo = 0.2 - BETA * 0.75;
        let fac11 = e.max(1e-300).powf(expo);
        if e <= 1.0 {
            let fac = (fac11 / fac_old.powf(BETA) / SAFETY).clamp(0.2, 10.0);
            fac_old = e.max(1e-4);
            let t_new = if last { t_end } else { t + h };
            check_state(system, t_new, &y1)?;
            if let Some(abs) = &mut abs_quadratures {
                abs.refine(system, h, &k[0], (&mut y1, &k[6]));
            }
            system.step_accepted(StepEnds {
                t: (t, t_new),
                y: (&y, &y1),
                f: (&k[0], &k[6]),
            });
            if let Some(min_tests) = stop_when_stiff
                && stats.steps % STIFF_EVERY == 0
            {
                let h_rho = h * tol.ratio(&k[6], &k[5], &y1, &y_stage6, &y);
                h_rho_mean += (h_rho.min(4.0) - h_rho_mean) / 8.0;
                tests += 1;
                stiff = tests >= min_tests.max(STIFF_TESTS) && h_rho_mean > STIFF_H_RHO;
            }
            // dense output for every output time in (t, t_new]
            while next_out < t_out.len() && t_out[next_out] <= t_new {
                let to = t_out[next_out];
                if to == t_new {
                    out.push(&y1);
                } else {
                    let th = (to - t) / h;
                    let th1 = 1.0 - th;
                    for i in 0..n {
                        let r2 = y1[i] - y[i];
                        let r3 = k[0][i] * h - r2;
                        let r4 = r2 - k[6][i] * h - r3;
                        let r5 =
                            (1..7).fold(k[0][i] * (h * D[0]), |acc, s| acc + k[s][i] * (h * D[s]));
                        tmp[i] = y[i] + (r2 + (r3 + (r4 + r5 * th1) * th) * th1) * th;
                    }
                    out.push(&tmp);
                }
                next_out += 1;
            }
            y.copy_from_slice(&y1);
            k.swap(0, 6); // FSAL
            t = t_new;
            stats.steps += 1;
            let mut h_new = (h / fac).min(h_max);
            if last_rejected {
                h_new = h_new.min(h);
            }
            last_rejected = false;
            h = h_new;
            if stiff && next_out < t_out.len() {
                let handover = Handover { t, y, h, next_out };
                return Ok((stats, Some(handover)));
            }
        } else {
            stats.rejected_steps += 1;
            h /= (fac11 / SAFETY).min(5.0);
            last_rejected = true;
        }
    }
    Ok((stats, None))
}
