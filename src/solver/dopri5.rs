//! Dormand–Prince 5(4) with PI step control and fourth-order dense output
//! (Hairer, Nørsett & Wanner, Solving ODEs I, II.5 and II.6; the coefficients are those of
//! their code DOPRI5). The step loop is [`explicit_rk`]'s.

use super::explicit_rk::{self, EmbeddedPair};
use super::stage_sum::combine;
use super::{Handover, OdeSystem, Output, SolveOptions, Stats, Tolerances};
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
    let controlled = Tolerances::new(system, options).atol.len();
    let mut pair = Dopri5 {
        tmp: vec![T::zero(); n],
        err: vec![T::zero(); n],
        zeros: vec![T::zero(); n],
        unread: n - system.quadratures(),
        fac_old: 1e-4,
        stiffness: stop_when_stiff.map(|min_tests| StiffnessTest {
            min_tests,
            y_stage6: vec![T::zero(); controlled],
            h_rho_mean: 0.0,
            tests: 0,
            stiff: false,
        }),
    };
    explicit_rk::integrate(system, &mut pair, y0, t_out, options, out)
}

/// DOPRI5's scratch and the state of its step-size and stiffness control.
pub(super) struct Dopri5<T> {
    tmp: Vec<T>,
    err: Vec<T>,
    zeros: Vec<T>,
    /// The components before the quadratures (the intermediate stages need only these).
    unread: usize,
    /// The previous accepted step's error, for the PI controller.
    fac_old: f64,
    stiffness: Option<StiffnessTest<T>>,
}

/// The running stiffness test (see [`STIFF_H_RHO`]).
struct StiffnessTest<T> {
    min_tests: usize,
    /// Y_6, which the test compares with y_{n+1}; the controlled components only.
    y_stage6: Vec<T>,
    h_rho_mean: f64,
    tests: usize,
    stiff: bool,
}

/// The PI controller's error exponent, 1/5 − 3β/4 (Hairer's DOPRI5).
const EXPONENT: f64 = 0.2 - BETA * 0.75;

impl<T: Scalar> EmbeddedPair<T> for Dopri5<T> {
    const STAGES: usize = 7;
    const FSAL: usize = 6;
    const ORDER: i32 = 5;
    const NODES: &'static [f64] = &C;
    const WEIGHTS: &'static [f64] = &B;

    // inlined into the step loop (unlike DOP853's): kept apart, the six-state step
    // response ran 3.9% slower than before the shared driver (cargo bench --bench solve)
    fn attempt(
        &mut self,
        system: &impl OdeSystem<T>,
        t: f64,
        h: f64,
        tol: &Tolerances,
        (y, y1): (&[T], &mut [T]),
        k: &mut [Vec<T>],
        stats: &mut Stats,
    ) -> f64 {
        let m = tol.atol.len();
        for s in 1..7 {
            let (done, rest) = k.split_at_mut(s);
            // the quadratures of the intermediate stages are never read
            let len = if s == 6 { y.len() } else { self.unread };
            combine(&mut self.tmp[..len], y, done, &A[s][..s], h);
            if s == 6 {
                y1.copy_from_slice(&self.tmp);
            } else if s == 5
                && let Some(test) = &mut self.stiffness
            {
                test.y_stage6.copy_from_slice(&self.tmp[..m]);
            }
            if s < 6 && B[s] == 0.0 {
                // stage 2: no weight in y_{n+1} or the dense output
                system.rhs_without_quadratures(t + C[s] * h, &self.tmp, &mut rest[0]);
            } else {
                system.rhs(t + C[s] * h, &self.tmp, &mut rest[0]);
            }
        }
        stats.rhs_evals += 6;
        combine(&mut self.err[..m], &self.zeros[..m], k, &E, h);
        tol.norm(&self.err[..m], y, y1)
    }

    fn rejected(&self, h: f64, err: f64) -> f64 {
        let fac11 = err.max(1e-300).powf(EXPONENT);
        h / (fac11 / SAFETY).min(5.0)
    }

    fn accepted(&mut self, h: f64, err: f64) -> f64 {
        let fac11 = err.max(1e-300).powf(EXPONENT);
        let fac = (fac11 / self.fac_old.powf(BETA) / SAFETY).clamp(0.2, 10.0);
        self.fac_old = err.max(1e-4);
        h / fac
    }

    fn hands_over_when_stiff(&self) -> bool {
        self.stiffness.is_some()
    }

    fn stiff(
        &mut self,
        steps: usize,
        h: f64,
        tol: &Tolerances,
        (y, y1): (&[T], &[T]),
        k: &[Vec<T>],
    ) -> bool {
        let Some(test) = &mut self.stiffness else {
            return false;
        };
        if steps.is_multiple_of(STIFF_EVERY) {
            let h_rho = h * tol.ratio(&k[6], &k[5], y1, &test.y_stage6, y);
            test.h_rho_mean += (h_rho.min(4.0) - test.h_rho_mean) / 8.0;
            test.tests += 1;
            test.stiff =
                test.tests >= test.min_tests.max(STIFF_TESTS) && test.h_rho_mean > STIFF_H_RHO;
        }
        test.stiff
    }

    fn dense_tails(&self, _th: f64, h: f64, k: &[Vec<T>], tails: &mut [T]) {
        for (i, tail) in tails.iter_mut().enumerate() {
            *tail = (1..7).fold(k[0][i] * (h * D[0]), |acc, s| acc + k[s][i] * (h * D[s]));
        }
    }
}
