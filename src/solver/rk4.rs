//! Classical fourth-order Runge–Kutta with a fixed step (the paper's method, section 3.2).

use super::abs_quadrature::AbsQuadratures;
use super::{OdeSystem, Output, SolveOptions, Stats, StepEnds, check_state};
use crate::error::SolveError;
use crate::scalar::Scalar;

/// RK4's quadrature: Simpson's rule, the midpoint taken twice.
const NODES: [f64; 4] = [0.0, 0.5, 0.5, 1.0];
const WEIGHTS: [f64; 4] = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0];

/// Integrates with at most `step` per step; each output interval is split evenly.
pub(super) fn integrate<T: Scalar>(
    system: &impl OdeSystem<T>,
    y0: &[T],
    t_out: &[f64],
    step: f64,
    options: &SolveOptions,
    out: &mut Output<T>,
) -> Result<Stats, SolveError> {
    let n = system.dim();
    let mut stats = Stats::default();
    let mut y = y0.to_vec();
    let z = vec![T::zero(); n];
    let (mut k1, mut k2, mut k3, mut k4, mut tmp) =
        (z.clone(), z.clone(), z.clone(), z.clone(), z.clone());
    let mut previous = z;
    let mut abs_quadratures = AbsQuadratures::new(system, &y, (&NODES, &WEIGHTS));
    // k1 = f(y_n), from the previous step's end (FSAL-like reuse, the same values)
    system.rhs(t_out[0], &y, &mut k1);
    stats.rhs_evals += 1;
    for w in t_out.windows(2) {
        let (ta, tb) = (w[0], w[1]);
        let m = ((tb - ta) / step * (1.0 - 1e-12)).ceil().max(1.0) as usize;
        let h = (tb - ta) / m as f64;
        for s in 0..m {
            if stats.steps >= options.max_steps {
                return Err(SolveError::TooManySteps {
                    t: ta + s as f64 * h,
                    max_steps: options.max_steps,
                });
            }
            let t = ta + s as f64 * h;
            axpy(&mut tmp, &y, 0.5 * h, &k1);
            system.rhs(t + 0.5 * h, &tmp, &mut k2);
            axpy(&mut tmp, &y, 0.5 * h, &k2);
            system.rhs(t + 0.5 * h, &tmp, &mut k3);
            axpy(&mut tmp, &y, h, &k3);
            system.rhs(t + h, &tmp, &mut k4);
            previous.copy_from_slice(&y);
            for i in 0..n {
                y[i] += (k1[i] + (k2[i] + k3[i]) * 2.0 + k4[i]) * (h / 6.0);
            }
            stats.steps += 1;
            let t_new = if s + 1 == m {
                tb
            } else {
                ta + (s + 1) as f64 * h
            };
            check_state(system, t_new, &y)?;
            // f(y_{n+1}) into k2 first: the refinement needs f at both ends
            system.rhs(t_new, &y, &mut k2);
            stats.rhs_evals += 4;
            if let Some(abs) = &mut abs_quadratures {
                abs.refine(system, h, &k1, (&mut y, &k2));
            }
            system.step_accepted(StepEnds {
                t: (t, t_new),
                y: (&previous, &y),
                f: (&k1, &k2),
            });
            std::mem::swap(&mut k1, &mut k2);
        }
        out.push(&y);
    }
    Ok(stats)
}

/// out = y + a·x.
fn axpy<T: Scalar>(out: &mut [T], y: &[T], a: f64, x: &[T]) {
    for ((o, y), x) in out.iter_mut().zip(y).zip(x) {
        *o = *y + *x * a;
    }
}
