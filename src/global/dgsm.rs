//! Derivative-based global sensitivity measures (DGSM) and their bound on the total Sobol
//! index.
//!
//! For an input x_i the measure is ν_i = E[(∂f/∂x_i)²] over the inputs' distribution
//! (Sobol & Kucherenko 2009, *Math. Comput. Simul.* 79, 3009–3017, eq. 2), estimated by the
//! mean over N_d quasi-random points; hhra takes ∂f/∂x_i from the exact first-order
//! trajectory sensitivities, not finite differences. With the Poincaré constant C_i of the
//! input's distribution the total index is bounded (Lamboni et al. 2013, *Math. Comput.
//! Simul.* 87, 45–54, Theorem 1):
//! $$S_{T,i} \le \frac{C_i\, ν_i}{V},\qquad C_i = \frac{(b_i − a_i)^2}{π^2}
//! \text{ uniform on } [a_i, b_i],\qquad C_i = σ_i^2 \text{ normal}.$$
//! The uniform bound is 12/π² ≈ 1.22 times S_T,i for an output linear in x_i; the normal
//! one is attained (ratio 1), so only estimation noise separates the two there.
//!
//! The interval of ν_i is the normal one of a mean, ν ± z s/√N_d.

use crate::stats::Z95;
use crate::tolerance::{Distribution, Tolerance};

/// ν of every input at every output column, with 95% intervals.
#[derive(Debug, Clone, PartialEq)]
pub struct Measures {
    /// `nu[column][input]` (the output's unit per the input's, squared).
    pub nu: Vec<Vec<f64>>,
    /// Lower end of ν's interval.
    pub nu_lo: Vec<Vec<f64>>,
    /// Upper end of ν's interval.
    pub nu_hi: Vec<Vec<f64>>,
}

/// The measures from `gradients[sample][column][input]` (∂f/∂x_i at each point).
pub fn measures(gradients: &[Vec<Vec<f64>>]) -> Measures {
    let n = gradients.len() as f64;
    let (columns, inputs) = gradients
        .first()
        .map_or((0, 0), |g| (g.len(), g.first().map_or(0, Vec::len)));
    let mut nu = vec![vec![0.0; inputs]; columns];
    let mut sq = vec![vec![0.0; inputs]; columns];
    for g in gradients {
        for c in 0..columns {
            for i in 0..inputs {
                let d2 = g[c][i] * g[c][i];
                nu[c][i] += d2;
                sq[c][i] += d2 * d2;
            }
        }
    }
    let mut nu_lo = nu.clone();
    let mut nu_hi = nu.clone();
    for c in 0..columns {
        for i in 0..inputs {
            let mean = nu[c][i] / n;
            let var = ((sq[c][i] / n - mean * mean) * n / (n - 1.0)).max(0.0);
            let h = Z95 * (var / n).sqrt();
            nu[c][i] = mean;
            nu_lo[c][i] = mean - h;
            nu_hi[c][i] = mean + h;
        }
    }
    Measures { nu, nu_lo, nu_hi }
}

/// The Poincaré constant of a tolerance's distribution, in the squared unit of `sigma_si`
/// (the tolerance's σ in SI units): (b − a)²/π² = 12 σ²/π² for a uniform band, σ² for a
/// normal one.
pub fn poincare_constant(tol: &Tolerance, sigma_si: f64) -> f64 {
    match tol.dist {
        Distribution::Uniform => 12.0 * sigma_si * sigma_si / (std::f64::consts::PI).powi(2),
        Distribution::Normal { .. } => sigma_si * sigma_si,
    }
}
