//! The fundamental of a sampled periodic response, and when a response has settled.
//!
//! A period sampled at N equally spaced points t_k = t_0 + k T/N (k = 0..N−1) is projected
//! on the fundamental by the discrete Fourier sums
//! $$b_1 = \tfrac{2}{N}\sum_k y_k \sin\tfrac{2πk}{N}, \qquad
//!   a_1 = \tfrac{2}{N}\sum_k y_k \cos\tfrac{2πk}{N},$$
//! with t_0 a whole number of periods after t = 0 (so that ωt_k ≡ 2πk/N). For a signal
//! whose harmonics lie below N/2 these are the exact Fourier coefficients (the trapezoidal
//! rule is exact for trigonometric polynomials of degree < N). Writing the fundamental as
//! R sin(ωt + θ) = b_1 sin ωt + a_1 cos ωt, the phasor c = b_1 + i a_1 = R e^{iθ} gives the
//! amplitude R = |c| and the phase θ = arg c, positive when the response leads sin ωt.
//!
//! Distortion is the share of everything but the mean and the fundamental, from Parseval's
//! identity over the period: with P = (1/N) Σ (y_k − ȳ)², the other content has power
//! P − R²/2 and the distortion is √(2P − R²)/R (the total harmonic distortion when the
//! response is periodic; a transient left in the window counts too).
//!
//! A response has *settled* at period p when what is left of the transient changes the
//! phasor by less than `tolerance` of its magnitude. With d_p = |c_{p+1} − c_p| and a
//! transient decaying geometrically, d_{p+1} = ρ d_p, the rest of the change from period p
//! on is d_p/(1 − ρ); ρ is estimated as d_p/d_{p−1}, and p is settled when ρ < 1 and
//! d_p/(1 − ρ) < tol |c_p| (or d_p < 10⁻³ tol |c_p|, the solver's noise). This implies
//! that the next period changes the answer by less than tol, and is stricter where the
//! period is short beside the transient's decay (there 1/(1 − ρ) ≫ 1: at 100 Hz on a lag
//! of 53 ms, a next-period test alone would leave 5× tol of transient).

use nalgebra::Complex;

/// The phasor and distortion of one period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fundamental {
    /// c = b_1 + i a_1 (module docs), in the signal's unit.
    pub phasor: Complex<f64>,
    /// √(2P − R²)/R, as a fraction (not percent).
    pub distortion: f64,
}

/// The basis e_k = sin(2πk/N) + i cos(2πk/N) of a period of `n` samples.
pub fn basis(n: usize) -> Vec<Complex<f64>> {
    (0..n)
        .map(|k| {
            let (s, c) = (std::f64::consts::TAU * k as f64 / n as f64).sin_cos();
            Complex::new(s, c)
        })
        .collect()
}

/// The phasor (2/N) Σ y_k e_k of one period `y` (N = `basis.len()` samples): a linear
/// functional, so applied to λ_j it gives ∂c/∂α_j.
pub fn phasor(y: &[f64], basis: &[Complex<f64>]) -> Complex<f64> {
    let scale = 2.0 / basis.len() as f64;
    y.iter()
        .zip(basis)
        .fold(Complex::new(0.0, 0.0), |acc, (v, e)| acc + e * *v)
        * scale
}

/// The fundamental of one period `y` of N = `basis.len()` samples.
pub fn fundamental(y: &[f64], basis: &[Complex<f64>]) -> Fundamental {
    let c = phasor(y, basis);
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let power = y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    let r2 = c.norm_sqr();
    Fundamental {
        phasor: c,
        distortion: (2.0 * power - r2).max(0.0).sqrt() / r2.sqrt(),
    }
}

/// The first settled period p ≥ 1 (module docs; 0-based, counted from the start of `y`),
/// for `y` sampled at N = `basis.len()` points a period; `None` if none of the whole
/// periods in `y` is.
pub fn settled_period(y: &[f64], basis: &[Complex<f64>], tolerance: f64) -> Option<usize> {
    let n = basis.len();
    let periods = y.len() / n;
    let c: Vec<Complex<f64>> = (0..periods)
        .map(|p| phasor(&y[p * n..(p + 1) * n], basis))
        .collect();
    let d: Vec<f64> = c.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
    (1..d.len()).find(|&p| {
        let bound = tolerance * c[p].norm();
        let rho = d[p] / d[p - 1];
        d[p] < 1e-3 * bound || (rho < 1.0 && d[p] / (1.0 - rho) < bound)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sampled_sinusoid_with_harmonics_projects_exactly() {
        let n = 64;
        let e = basis(n);
        let y: Vec<f64> = (0..n)
            .map(|k| {
                let w = std::f64::consts::TAU * k as f64 / n as f64;
                0.3 + 2.0 * (w + 0.4).sin() + 0.1 * (3.0 * w).cos()
            })
            .collect();
        let f = fundamental(&y, &e);
        assert!((f.phasor.norm() - 2.0).abs() < 1e-14);
        assert!((f.phasor.arg() - 0.4).abs() < 1e-14);
        assert!((f.distortion - 0.05).abs() < 1e-14, "{}", f.distortion);
    }

    #[test]
    fn settling_finds_the_first_agreeing_period() {
        // a decaying transient e^{-t/τ} under a unit sine, 16 samples a period
        let n = 16;
        let y: Vec<f64> = (0..20 * n)
            .map(|k| {
                let t = k as f64 / n as f64;
                (std::f64::consts::TAU * t).sin() + (-t / 0.5).exp()
            })
            .collect();
        let p = settled_period(&y, &basis(n), 1e-4).unwrap();
        // the transient's share of the phasor falls by e^{-2} a period: below 1e-4 after
        // about five periods
        assert!((3..=6).contains(&p), "{p}");
        assert_eq!(settled_period(&y[..3 * n], &basis(n), 1e-4), None);
    }
}
