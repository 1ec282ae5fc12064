//! The calibrated model against responses it was not fitted to: each `[[validation]]`
//! experiment predicted with the estimates, with a first-order prediction band.
//!
//! With θ = ln α of the fitted parameters, C their covariance (s²C where some σ was
//! estimated, [`Fit::interval_covariance`]) and g_k = ∂y(t_k)/∂θ = α ∂y/∂α from the exact
//! sensitivities at the validation's sample times, the prediction's standard deviation is
//! $$σ_{pred}(t_k) = \sqrt{g_k^T C g_k}$$
//! (the delta method), and the band is y(t_k; θ̂) ± 2σ_pred. A measured value also carries
//! the noise σ_y, so the residual r_k = y_meas − y(t_k; θ̂) of a model that is right has
//! variance σ_y² + σ_pred²; the **normalised residual** is r_k/√(σ_y² + σ_pred²), and its
//! RMS is about 1 (±√(1/(2n))) when the calibrated model and the stated noise describe the
//! validation data. σ_y is the validation column's own, else the σ the fit used for that
//! column (the mean of its experiments'), said so; a column with neither has no normalised
//! residual.

use rayon::prelude::*;

use crate::calibration::file::{Experiment, Observable};
use crate::calibration::fit::{Fit, FitOptions, response};
use crate::error::Error;

/// Where a validation column's noise σ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SigmaSource {
    /// The validation experiment's `sigma`.
    File,
    /// The σ the fit used for the same column (no σ in the validation experiment).
    Fit,
    /// Neither: no normalised residual.
    None,
}

impl SigmaSource {
    /// The word in `validation_summary.csv`.
    pub fn name(self) -> &'static str {
        match self {
            Self::File => "file",
            Self::Fit => "fit",
            Self::None => "none",
        }
    }
}

/// One column of a validation experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidationColumn {
    /// The observable.
    pub observable: Observable,
    /// Measured values.
    pub measured: Vec<f64>,
    /// The calibrated model's values.
    pub predicted: Vec<f64>,
    /// σ_pred(t_k), first order (`None` without a covariance).
    pub sigma_pred: Option<Vec<f64>>,
    /// The noise σ used, and where it comes from.
    pub sigma: Option<f64>,
    /// Where σ comes from.
    pub sigma_source: SigmaSource,
}

impl ValidationColumn {
    /// Residuals y_meas − y_pred.
    pub fn residuals(&self) -> Vec<f64> {
        self.measured
            .iter()
            .zip(&self.predicted)
            .map(|(m, p)| m - p)
            .collect()
    }

    /// Root mean square of the residual (the column's unit).
    pub fn rms(&self) -> f64 {
        let r = self.residuals();
        (r.iter().map(|v| v * v).sum::<f64>() / r.len().max(1) as f64).sqrt()
    }

    /// r_k/√(σ_y² + σ_pred,k²) (σ_pred = 0 without a covariance), `None` without σ_y.
    pub fn normalized(&self) -> Option<Vec<f64>> {
        let s = self.sigma?;
        Some(
            self.residuals()
                .iter()
                .enumerate()
                .map(|(k, r)| {
                    let sp = self.sigma_pred.as_ref().map_or(0.0, |v| v[k]);
                    r / (s * s + sp * sp).sqrt()
                })
                .collect(),
        )
    }

    /// RMS of the normalised residual: about 1 where model and noise describe the data.
    pub fn normalized_rms(&self) -> Option<f64> {
        let z = self.normalized()?;
        Some((z.iter().map(|v| v * v).sum::<f64>() / z.len().max(1) as f64).sqrt())
    }

    /// Fraction of measured values within ±2√(σ_y² + σ_pred²) of the prediction.
    pub fn within_two_sigma(&self) -> Option<f64> {
        let z = self.normalized()?;
        Some(z.iter().filter(|v| v.abs() <= 2.0).count() as f64 / z.len().max(1) as f64)
    }
}

/// One validation experiment predicted.
#[derive(Debug, Clone, PartialEq)]
pub struct Validation {
    /// The experiment's name.
    pub name: String,
    /// Its sample times (s).
    pub t: Vec<f64>,
    /// Its columns.
    pub columns: Vec<ValidationColumn>,
}

/// Predicts `experiments` (a file's `[[validation]]`) with the fit's estimates and bands.
pub fn validate(
    fit: &Fit,
    experiments: &[Experiment],
    options: &FitOptions,
) -> Result<Vec<Validation>, Error> {
    let covariance = fit.interval_covariance();
    let alpha = fit.fitted.alpha_si();
    // the σ the fit used for each observable: the mean over its experiments
    let fit_sigma = |o: Observable| {
        let s: Vec<f64> = fit
            .weights
            .iter()
            .filter(|w| w.observable == o)
            .map(|w| w.sigma)
            .collect();
        (!s.is_empty()).then(|| s.iter().sum::<f64>() / s.len() as f64)
    };
    experiments
        .par_iter()
        .map(|e| {
            let resp = response(&fit.fitted, e, &fit.params, covariance.is_some(), options)?;
            let columns = e
                .series
                .iter()
                .map(|series| {
                    let state = series.observable.state();
                    let predicted: Vec<f64> = resp.x.iter().map(|x| x[state]).collect();
                    let sigma_pred = covariance.as_ref().map(|c| {
                        let lambda = resp.lambda.as_ref().expect("asked for");
                        (0..e.t.len())
                            .map(|k| {
                                let g: Vec<f64> = fit
                                    .params
                                    .iter()
                                    .zip(lambda)
                                    .map(|(id, l)| alpha[id.index()] * l[k][state])
                                    .collect();
                                let mut v = 0.0;
                                for (i, gi) in g.iter().enumerate() {
                                    for (j, gj) in g.iter().enumerate() {
                                        v += gi * c[i][j] * gj;
                                    }
                                }
                                v.max(0.0).sqrt()
                            })
                            .collect()
                    });
                    let (sigma, sigma_source) = match series.sigma {
                        Some(s) => (Some(s), SigmaSource::File),
                        None => match fit_sigma(series.observable) {
                            Some(s) => (Some(s), SigmaSource::Fit),
                            None => (None, SigmaSource::None),
                        },
                    };
                    ValidationColumn {
                        observable: series.observable,
                        measured: series.values.clone(),
                        predicted,
                        sigma_pred,
                        sigma,
                        sigma_source,
                    }
                })
                .collect();
            Ok(Validation {
                name: e.name.clone(),
                t: e.t.clone(),
                columns,
            })
        })
        .collect()
}
