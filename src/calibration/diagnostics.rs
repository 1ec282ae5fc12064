//! Residual diagnostics: is what the fit leaves over noise? Per experiment and column, the
//! sample autocorrelation of the normalised residuals,
//! $$ρ_k = \frac{\sum_{i=1}^{n-k} (r_i − \bar r)(r_{i+k} − \bar r)}{\sum_{i=1}^{n} (r_i − \bar r)^2},$$
//! against the 95% band ±1.96/√n of white noise (Box, Jenkins & Reinsel, *Time Series
//! Analysis*, §2.1.6), and the Ljung–Box statistic
//! $$Q = n(n+2)\sum_{k=1}^{h} \frac{ρ_k^2}{n−k}$$
//! (Ljung & Box 1978, *Biometrika* 65(2)), χ²_h for white residuals; its 95% critical value
//! by Wilson & Hilferty's approximation χ²_{h,0.95} ≈ h(1 − 2/(9h) + z_{0.95}√(2/(9h)))³,
//! within 0.1% for h ≥ 10. Residuals that are not white (a structure the model misses,
//! or noise that is not independent) make the fit's standard errors too small.

use crate::calibration::file::Observable;
use crate::calibration::fit::Fit;
use crate::stats::normal_quantile;

/// The sample autocorrelation ρ_1 … ρ_max_lag of `r` (lags past n − 1 are left out).
pub fn autocorrelation(r: &[f64], max_lag: usize) -> Vec<f64> {
    let n = r.len();
    if n < 2 {
        return Vec::new();
    }
    let mean = r.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = r.iter().map(|v| v - mean).collect();
    let c0: f64 = d.iter().map(|v| v * v).sum();
    (1..=max_lag.min(n - 1))
        .map(|k| {
            if c0 == 0.0 {
                0.0
            } else {
                d[..n - k]
                    .iter()
                    .zip(&d[k..])
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
                    / c0
            }
        })
        .collect()
}

/// The whiteness of one column's residuals.
#[derive(Debug, Clone, PartialEq)]
pub struct Whiteness {
    /// The experiment's name.
    pub experiment: String,
    /// The column.
    pub observable: Observable,
    /// Residuals n.
    pub n: usize,
    /// ρ_1 … ρ_h.
    pub acf: Vec<f64>,
    /// The 95% band of white noise, 1.96/√n.
    pub band: f64,
    /// The Ljung–Box Q over the h lags.
    pub ljung_box: f64,
    /// Its 95% critical value, χ²_{h,0.95}.
    pub critical: f64,
}

impl Whiteness {
    /// Lags outside the band.
    pub fn outside(&self) -> usize {
        self.acf.iter().filter(|r| r.abs() > self.band).count()
    }

    /// Whether the residuals pass the Ljung–Box test at 95%.
    pub fn white(&self) -> bool {
        self.ljung_box <= self.critical
    }
}

/// The 95% critical value of χ²_h (Wilson–Hilferty).
pub fn chi2_critical_95(h: usize) -> f64 {
    let h = h.max(1) as f64;
    let a = 2.0 / (9.0 * h);
    h * (1.0 - a + normal_quantile(0.95) * a.sqrt()).powi(3)
}

/// The whiteness of `r` over `max_lag` lags.
pub fn whiteness(experiment: &str, observable: Observable, r: &[f64], max_lag: usize) -> Whiteness {
    let n = r.len();
    let acf = autocorrelation(r, max_lag);
    let nf = n as f64;
    let ljung_box = nf
        * (nf + 2.0)
        * acf
            .iter()
            .enumerate()
            .map(|(k, rho)| rho * rho / (nf - (k + 1) as f64))
            .sum::<f64>();
    Whiteness {
        experiment: experiment.to_string(),
        observable,
        n,
        band: normal_quantile(0.975) / nf.sqrt(),
        critical: chi2_critical_95(acf.len()),
        acf,
        ljung_box,
    }
}

/// Lags of the diagnostics: min(50, n/4) (Box–Jenkins's n/4 rule, capped).
pub fn default_lags(n: usize) -> usize {
    (n / 4).clamp(1, 50)
}

/// The whiteness of every fitted column's normalised residuals.
pub fn fit_whiteness(fit: &Fit) -> Vec<Whiteness> {
    let mut out = Vec::new();
    for (e, p) in fit.predictions.iter().enumerate() {
        for (observable, measured, model) in &p.columns {
            let sigma = fit.sigma_of(e, *observable).expect("a fitted column");
            let r: Vec<f64> = measured
                .iter()
                .zip(model)
                .map(|(m, y)| (m - y) / sigma)
                .collect();
            out.push(whiteness(&p.name, *observable, &r, default_lags(r.len())));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sinusoid_correlates_as_its_cosine_and_white_noise_does_not() {
        // ρ_k of sin(ωi) over many periods → cos(ωk) (n − k)/n
        let n = 20_000;
        let w = 0.3;
        let r: Vec<f64> = (0..n).map(|i| (w * i as f64).sin()).collect();
        for (k, rho) in autocorrelation(&r, 10).iter().enumerate() {
            let lag = (k + 1) as f64;
            let want = (w * lag).cos() * (n as f64 - lag) / n as f64;
            assert!((rho - want).abs() < 1e-3, "lag {lag}: {rho} against {want}");
        }
        let noise: Vec<f64> = (0..2000)
            .map(|i| normal_quantile(crate::sampling::uniform(7, i, 0)))
            .collect();
        let w = whiteness("x", Observable::Phi2, &noise, 50);
        assert!(w.white(), "Q = {} against {}", w.ljung_box, w.critical);
        assert!(w.outside() <= 8, "{} of 50 lags outside", w.outside());
        let s = whiteness("x", Observable::Phi2, &r[..2000], 50);
        assert!(!s.white() && s.outside() > 40);
    }

    #[test]
    fn the_critical_value_is_the_chi2_quantile() {
        // χ²_{h,0.95} from tables: h = 10: 18.307, 20: 31.410, 50: 67.505
        for (h, want) in [(10, 18.307), (20, 31.410), (50, 67.505)] {
            let c = chi2_critical_95(h);
            assert!((c / want - 1.0).abs() < 1e-3, "h = {h}: {c} against {want}");
        }
    }
}
