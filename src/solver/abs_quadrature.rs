//! Quadratures of absolute values across sign changes.
//!
//! The sensitivity index I_E = ∫|λ_{1,j}| |δα_j| dt (eq. 23) and the second-order indices
//! integrate |g(t)| for a smooth g, here a linear function of the state. A Runge–Kutta
//! quadrature of |g| is of the method's order only on steps where g keeps its sign: a zero
//! inside a step is a kink, and the step's quadrature error is O(h²·|ġ|) whatever the
//! order. The λ of the 2.6 kHz ringing under load change sign every 0.19 ms, and with
//! DOP853's steps (about 3e-5 s there) that error held I_E to 3e-4 relative at rtol 1e-10
//! while λ itself was within 3e-8 of the reference (condition 6, J1).
//!
//! So on an accepted step of length h over which g changes sign, the method's increment
//! h Σ b_i |g(Y_i)| is corrected by the kink error its weights make on the cubic Hermite
//! interpolant H of g through g_n, g_{n+1} and their derivatives ġ = g(f) (g is linear and
//! homogeneous, so its rate is g applied to f):
//! $$\int_{t_n}^{t_{n+1}} |g|\,dt ≈ h\sum_i b_i|g(Y_i)| + h\Big(\int_0^1 |H(θ)|\,dθ −
//! \sum_i b_i |H(c_i)|\Big),$$
//! with ∫|H| exact between the roots of H. The interpolation error is O(h⁴), the corrected
//! increment's O(h⁵): on such steps this replaces an O(h²) error, and every other step keeps
//! the method's own quadrature. The weights of every method here integrate cubics exactly,
//! so the correction vanishes as the root moves to an end of the step: the increments stay
//! continuous in the data (the same steps give the same indices to round-off whichever way
//! the sensitivities are evaluated).

use super::OdeSystem;
use crate::scalar::Scalar;

/// [`abs_cubic_integral`] with a fast path: where l0 and l1 share a sign and
/// min(|l0|, |l1|) > 4/27 (|m0| + |m1|), a bound on the derivative terms of the Hermite
/// basis, H has no root in [0, 1] and ∫|H| = |(l0 + l1)/2 + (m0 − m1)/12|.
pub(crate) fn hermite_abs_integral(l0: f64, m0: f64, l1: f64, m1: f64) -> f64 {
    let bound = (4.0 / 27.0) * (m0.abs() + m1.abs());
    if l0 * l1 > 0.0 && l0.abs().min(l1.abs()) > bound {
        (0.5 * (l0 + l1) + (m0 - m1) / 12.0).abs()
    } else {
        abs_cubic_integral(l0, m0, l1, m1)
    }
}

/// ∫₀¹ |H(θ)| dθ for the cubic Hermite interpolant with H(0) = l0, H(1) = l1, H'(0) = m0,
/// H'(1) = m1 (m = h·ġ in the step's variable θ).
pub(crate) fn abs_cubic_integral(l0: f64, m0: f64, l1: f64, m1: f64) -> f64 {
    // H(θ) = a + bθ + cθ² + dθ³
    let (a, b) = (l0, m0);
    let c = 3.0 * (l1 - l0) - 2.0 * m0 - m1;
    let d = 2.0 * (l0 - l1) + m0 + m1;
    let h = |x: f64| a + x * (b + x * (c + x * d));
    let dh = |x: f64| b + x * (2.0 * c + x * 3.0 * d);
    let antiderivative = |x: f64| x * (a + x * (b / 2.0 + x * (c / 3.0 + x * d / 4.0)));
    // H is monotone between its critical points, the roots of b + 2cθ + 3dθ² in (0, 1)
    let mut cuts = [0.0, 1.0, 1.0, 1.0];
    let mut n_cuts = 1;
    let (qa, qb, qc) = (3.0 * d, 2.0 * c, b);
    let disc = qb * qb - 4.0 * qa * qc;
    if qa != 0.0 && disc > 0.0 {
        // the numerically stable pair of roots
        let q = -0.5 * (qb + qb.signum() * disc.sqrt());
        let (r1, r2) = (q / qa, if q != 0.0 { qc / q } else { f64::NAN });
        for r in [r1.min(r2), r1.max(r2)] {
            if r > 0.0 && r < 1.0 {
                cuts[n_cuts] = r;
                n_cuts += 1;
            }
        }
    } else if qa == 0.0 && qb != 0.0 {
        let r = -qc / qb;
        if r > 0.0 && r < 1.0 {
            cuts[n_cuts] = r;
            n_cuts += 1;
        }
    }
    let cuts = &cuts[..=n_cuts];
    // one root of H in each monotone piece whose ends differ in sign: Newton's method,
    // kept inside the bracket by bisection
    let (mut total, mut from) = (0.0, 0.0);
    for w in cuts.windows(2) {
        let (mut lo, mut hi) = (w[0], w[1]);
        let (flo, fhi) = (h(lo), h(hi));
        let bracketed = flo * fhi < 0.0;
        if !bracketed {
            continue;
        }
        let rising = fhi > flo;
        let mut x = lo + (hi - lo) * flo / (flo - fhi);
        for _ in 0..60 {
            let fx = h(x);
            if fx == 0.0 {
                break;
            }
            if (fx > 0.0) == rising {
                hi = x;
            } else {
                lo = x;
            }
            let step = fx / dh(x);
            let newton = x - step;
            // |H| vanishes at the root: an error δ in it moves the integral by O(H'·δ²)
            if step.abs() < 1e-9 {
                // converged: a last step that may land on the bracket's end just set
                x = newton.clamp(lo, hi);
                break;
            }
            x = if newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if hi - lo < 1e-9 {
                break;
            }
        }
        total += (antiderivative(x) - antiderivative(from)).abs();
        from = x;
    }
    total + (antiderivative(1.0) - antiderivative(from)).abs()
}

/// ∫₀¹ |H| − Σ_i w_i |H(c_i)|: the error of the quadrature (c, w) on |H| for the cubic
/// Hermite interpolant H of [`abs_cubic_integral`] with ends (l0, m0, l1, m1).
pub(crate) fn abs_cubic_correction(
    (l0, m0, l1, m1): (f64, f64, f64, f64),
    nodes: &[f64],
    weights: &[f64],
) -> f64 {
    let c = 3.0 * (l1 - l0) - 2.0 * m0 - m1;
    let d = 2.0 * (l0 - l1) + m0 + m1;
    let quadrature: f64 = nodes
        .iter()
        .zip(weights)
        .map(|(x, w)| w * (l0 + x * (m0 + x * (c + x * d))).abs())
        .sum();
    abs_cubic_integral(l0, m0, l1, m1) - quadrature
}

/// The correction of one |g| quadrature's increment over a step of length h from g0 to g1:
/// `None` where g keeps its sign, else h·(∫|H| − Σ w|H(c)|) for the cubic Hermite H with
/// the rates `rates() = (ġ0, ġ1)` at the ends (read only on a sign change) and the
/// method's quadrature `(c, w)`.
pub(crate) fn step_correction(
    h: f64,
    (g0, g1): (f64, f64),
    rates: impl FnOnce() -> (f64, f64),
    (nodes, weights): (&[f64], &[f64]),
) -> Option<f64> {
    let changes_sign = g0 * g1 < 0.0;
    if !changes_sign {
        return None;
    }
    let (d0, d1) = rates();
    Some(h * abs_cubic_correction((g0, h * d0, g1, h * d1), nodes, weights))
}

/// The sign-change correction of a system's |g| quadratures
/// ([`OdeSystem::abs_integrands`]) for the explicit methods: g at the start of a step is
/// kept from the end of the previous one.
pub(crate) struct AbsQuadratures {
    /// The method's quadrature: the nodes c_i and weights b_i of its solution.
    nodes: &'static [f64],
    weights: &'static [f64],
    first: usize,
    g0: Vec<f64>,
    g1: Vec<f64>,
}

impl AbsQuadratures {
    /// `None` if the system has no such quadratures.
    pub(crate) fn new<T: Scalar>(
        system: &impl OdeSystem<T>,
        y0: &[T],
        (nodes, weights): (&'static [f64], &'static [f64]),
    ) -> Option<Self> {
        let q = system.quadratures();
        let mut g0 = vec![0.0; q];
        if q == 0 || !system.abs_integrands(y0, &mut g0) {
            return None;
        }
        Some(Self {
            nodes,
            weights,
            first: system.dim() - q,
            g0,
            g1: vec![0.0; q],
        })
    }

    /// After an accepted step to `y1` of length h (f0, f1 the derivatives at its ends):
    /// corrects in `y1` the increments of the quadratures whose integrand changes sign.
    pub(crate) fn refine<T: Scalar>(
        &mut self,
        system: &impl OdeSystem<T>,
        h: f64,
        f0: &[T],
        (y1, f1): (&mut [T], &[T]),
    ) {
        system.abs_integrands(y1, &mut self.g1);
        for i in 0..self.g0.len() {
            let rates = || (system.abs_integrand(f0, i), system.abs_integrand(f1, i));
            let quadrature = (self.nodes, self.weights);
            if let Some(c) = step_correction(h, (self.g0[i], self.g1[i]), rates, quadrature) {
                y1[self.first + i] += T::from(c);
            }
        }
        std::mem::swap(&mut self.g0, &mut self.g1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫₀¹ |H| by the midpoint rule on 200,000 cells.
    fn brute(l0: f64, m0: f64, l1: f64, m1: f64) -> f64 {
        let c = 3.0 * (l1 - l0) - 2.0 * m0 - m1;
        let d = 2.0 * (l0 - l1) + m0 + m1;
        let n = 200_000;
        (0..n)
            .map(|k| {
                let x = (k as f64 + 0.5) / n as f64;
                (l0 + x * (m0 + x * (c + x * d))).abs()
            })
            .sum::<f64>()
            / n as f64
    }

    const CUBICS: [(f64, f64, f64, f64); 5] = [
        (1.0, 0.5, 2.0, -1.0),     // no sign change
        (1.0, -3.0, -0.5, 2.0),    // one root
        (-2.0, 9.0, 1.0, 8.0),     // one root, a critical point inside
        (1.0, -12.0, -1.0, -12.0), // three roots
        (0.0, 1.0, 0.0, 1.0),      // roots at both ends and one inside
    ];

    /// Newton's last step once converged must not be taken for a bracket violation (it
    /// once sent the root to the bracket's midpoint: 1% off on this cubic from a solve).
    #[test]
    fn a_converged_root_stays_where_it_converged() {
        let ends = (
            -7.652545500938183e-9,
            -1.4236578463312907e-7,
            1.559803926165671e-8,
            1.8064679791935672e-7,
        );
        let exact = abs_cubic_integral(ends.0, ends.1, ends.2, ends.3);
        let numeric = brute(ends.0, ends.1, ends.2, ends.3);
        assert!(
            (exact - numeric).abs() < 1e-9 * numeric,
            "{exact} vs {numeric}"
        );
    }

    #[test]
    fn integrates_the_absolute_value_of_a_cubic_between_its_roots() {
        // a line through 0.3: (0.3² + 0.7²)/2
        assert!((abs_cubic_integral(-0.3, 1.0, 0.7, 1.0) - 0.29).abs() < 1e-15);
        for (l0, m0, l1, m1) in CUBICS {
            let (exact, numeric) = (abs_cubic_integral(l0, m0, l1, m1), brute(l0, m0, l1, m1));
            assert!(
                (exact - numeric).abs() < 1e-9 * numeric.max(1e-3),
                "{l0} {m0} {l1} {m1}: {exact} vs {numeric}"
            );
        }
    }

    /// The fast path agrees with the general integral wherever it is taken, and near its
    /// bound (a cubic of one sign that nearly touches zero).
    #[test]
    fn the_fast_path_of_the_hermite_integral_is_the_same_integral() {
        let mut taken = 0;
        for k in 0..4000 {
            let x = |s: u32| ((k as f64 * 0.618_034 * (s as f64 + 1.0)).fract() - 0.5) * 4.0;
            let (l0, m0, l1, m1) = (x(0), x(1), x(2), x(3));
            let (fast, exact) = (
                hermite_abs_integral(l0, m0, l1, m1),
                abs_cubic_integral(l0, m0, l1, m1),
            );
            assert!((fast - exact).abs() <= 1e-14 * exact.max(1.0), "{k}");
            taken += usize::from(
                l0 * l1 > 0.0 && l0.abs().min(l1.abs()) > 4.0 / 27.0 * (m0.abs() + m1.abs()),
            );
        }
        assert!(taken > 400, "{taken}");
        // at the bound: H(θ) = 4/27 − θ(1 − θ)² touches zero at θ = 1/3
        let l = 4.0 / 27.0;
        let touching = hermite_abs_integral(l, -1.0, l, 0.0);
        assert!((touching - brute(l, -1.0, l, 0.0)).abs() < 1e-9);
    }

    /// Simpson's rule (RK4's weights) is exact on a cubic without a sign change, so the
    /// correction vanishes there, and it is what Simpson misses on |H| otherwise.
    #[test]
    fn the_correction_is_the_quadrature_error_on_the_interpolant() {
        let (nodes, weights) = ([0.0, 0.5, 1.0], [1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0]);
        for (l0, m0, l1, m1) in CUBICS {
            let c = abs_cubic_correction((l0, m0, l1, m1), &nodes, &weights);
            let cc = 3.0 * (l1 - l0) - 2.0 * m0 - m1;
            let d = 2.0 * (l0 - l1) + m0 + m1;
            let simpson: f64 = nodes
                .iter()
                .zip(&weights)
                .map(|(x, w)| w * (l0 + x * (m0 + x * (cc + x * d))).abs())
                .sum();
            assert!((c - (brute(l0, m0, l1, m1) - simpson)).abs() < 1e-9, "{c}");
        }
        assert!(abs_cubic_correction(CUBICS[0], &nodes, &weights).abs() < 1e-15);
    }
}
