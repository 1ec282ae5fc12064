//! The files of `hhra calibrate` (contracts: other programs read them; columns may be
//! added, never renamed): the fit's (`fit.csv`, `correlation.csv`, `covariance.csv`,
//! `null_directions.csv`,
//! `residuals.csv`,
//! `weights.csv`, `fit_summary.csv`, `fitted.toml`) and the identifiability analysis's
//! (`identifiability.csv`, `collinearity.csv`, `importance.csv`), the profiles'
//! (`profile_<param>.csv`, `profiles.csv`), the validation's (`validation.csv`,
//! `validation_summary.csv`) and the residual diagnostics' (`autocorrelation.csv`,
//! `whiteness.csv`).

use std::io::Write;
use std::path::Path;

use crate::calibration::diagnostics::Whiteness;
use crate::calibration::fit::Fit;
use crate::calibration::identifiability::{Identifiability, NULL_THRESHOLD, describe_null};
use crate::calibration::profile::Profile;
use crate::calibration::validation::Validation;
use crate::error::Error;
use crate::io::with_file;
use crate::params::ParamId;

/// Header of `fit.csv`. `profile_lo`/`profile_hi` are empty until profiles are computed;
/// an interval that cannot be claimed (no covariance) is empty, never a number.
pub const FIT_HEADER: &str = "param,initial,estimate,std_error,rel_std_error,ci95_lo,ci95_hi,profile_lo,profile_hi,unit,min,max,at_bound";

/// Header of `correlation.csv`.
pub const CORRELATION_HEADER: &str = "param_i,param_j,correlation";

/// Header of `covariance.csv`: the covariance of the estimates' logarithms, ln α (s²C where
/// some σ was estimated: the one the intervals use); no rows where none is claimed.
pub const COVARIANCE_HEADER: &str = "param_i,param_j,covariance";

/// Header of `null_directions.csv`: each direction of the fitted set (in ln α) the data do
/// not change, one row per parameter, with the words of what is determined instead; no
/// rows where the fitted set is identifiable. A review refuses a calibration with rows.
pub const NULL_DIRECTIONS_HEADER: &str = "direction,param,component,determined";

/// Header of `residuals.csv`.
pub const RESIDUALS_HEADER: &str = "experiment,column,t_s,measured,fitted,residual,normalized";

/// Header of `fit_summary.csv`: one row, the fit as a whole.
pub const SUMMARY_HEADER: &str = "chi2,n_data,dof,reduced_chi2,iterations,gradient_start,gradient_end,sigma_estimated,covariance";

/// Header of `weights.csv`: the σ of each column of each experiment.
pub const WEIGHTS_HEADER: &str = "experiment,column,sigma,estimated,rms";

/// Header of `identifiability.csv`: one row per direction (rank 1 = largest singular
/// value) and parameter; `std_error` = 1/s_r is the standard error of the combination
/// Σ component·ln α, `identifiable` whether s_r/s_1 ≥ the null threshold.
pub const IDENTIFIABILITY_HEADER: &str =
    "rank,singular_value,relative,param,component,std_error,identifiable,threshold";

/// Header of `collinearity.csv`: Brun et al.'s γ of the fitted set (`set` = fitted) and of
/// every subset of 2 to 6 of the 10 most sensitive parameters (`set` = top10); `inf` where
/// the subset holds an exact null direction.
pub const COLLINEARITY_HEADER: &str = "params,gamma,size,set";

/// Header of `importance.csv`: Brun et al.'s δ^msqr = ‖S_i‖/√N of each parameter.
pub const IMPORTANCE_HEADER: &str = "param,importance,rank";

/// Header of `validation.csv`: each validation experiment's measured and predicted values,
/// the first-order ±2σ prediction band (empty without a covariance), the residual and the
/// normalised residual r/√(σ² + σ_pred²) (empty without a σ).
pub const VALIDATION_HEADER: &str =
    "experiment,column,t_s,measured,predicted,band_lo,band_hi,residual,normalized,sigma_pred";

/// Header of `validation_summary.csv`: per validation experiment and column.
pub const VALIDATION_SUMMARY_HEADER: &str =
    "experiment,column,n,sigma,sigma_source,rms,normalized_rms,within_2sigma";

/// Header of `autocorrelation.csv`: the fit's normalised residuals' autocorrelation per
/// experiment, column and lag, with the 95% band of white noise.
pub const AUTOCORRELATION_HEADER: &str = "experiment,column,lag,acf,band";

/// Header of `whiteness.csv`: per experiment and column, the lags outside the band and the
/// Ljung–Box test.
pub const WHITENESS_HEADER: &str =
    "experiment,column,n,lags,outside,expected_outside,ljung_box,critical_95,white";

fn opt(v: Option<f64>) -> String {
    v.map(|v| format!("{v:e}")).unwrap_or_default()
}

/// Header of `profile_<param>.csv`: one row per grid point; a point whose re-optimisation
/// failed has empty χ² and its error.
pub const PROFILE_HEADER: &str = "value,chi2,delta_chi2,converged,error";

/// Header of `profiles.csv`: each profile's interval (an end is empty where the profile does
/// not close on that side) and its points.
pub const PROFILES_HEADER: &str = "param,estimate,profile_lo,profile_hi,closes_lo,closes_hi,threshold,points,failed,lower_minimum";

/// Writes `fit.csv` (with the profile intervals of `profiles`, where computed),
/// `correlation.csv`, `covariance.csv`, `null_directions.csv`, `residuals.csv`, `weights.csv`, `fit_summary.csv` and `fitted.toml`
/// (the parameter file with the estimates) into `dir`.
pub fn write_fit(dir: &Path, fit: &Fit, profiles: &[Profile]) -> Result<(), Error> {
    let se = fit.std_error();
    let rse = fit.rel_std_error();
    let ci = fit.wald_interval(0.95);
    with_file(&dir.join("fit.csv"), |w| {
        writeln!(w, "{FIT_HEADER}")?;
        for (j, id) in fit.params.iter().enumerate() {
            let info = id.info();
            let (lo, hi) = ci[j].map_or((None, None), |(a, b)| (Some(a), Some(b)));
            let (plo, phi) = profiles
                .iter()
                .find(|p| p.param == *id)
                .map_or((None, None), |p| p.interval);
            writeln!(
                w,
                "{},{:e},{:e},{},{},{},{},{},{},{},{:e},{:e},{}",
                info.key,
                fit.initial[j],
                fit.estimate[j],
                opt(se[j]),
                opt(rse[j]),
                opt(lo),
                opt(hi),
                opt(plo),
                opt(phi),
                info.unit,
                fit.bounds[j].0,
                fit.bounds[j].1,
                fit.at_bound[j]
            )?;
        }
        Ok(())
    })?;
    with_file(&dir.join("correlation.csv"), |w| {
        writeln!(w, "{CORRELATION_HEADER}")?;
        if let Some(c) = fit.correlation() {
            for (i, a) in fit.params.iter().enumerate() {
                for (j, b) in fit.params.iter().enumerate() {
                    writeln!(w, "{},{},{:.6}", a.info().key, b.info().key, c[i][j])?;
                }
            }
        }
        Ok(())
    })?;
    with_file(&dir.join("covariance.csv"), |w| {
        writeln!(w, "{COVARIANCE_HEADER}")?;
        if let Some(c) = fit.interval_covariance() {
            for (i, a) in fit.params.iter().enumerate() {
                for (j, b) in fit.params.iter().enumerate() {
                    writeln!(w, "{},{},{:e}", a.info().key, b.info().key, c[i][j])?;
                }
            }
        }
        Ok(())
    })?;
    with_file(&dir.join("null_directions.csv"), |w| {
        writeln!(w, "{NULL_DIRECTIONS_HEADER}")?;
        for (d, v) in fit.null_directions.iter().enumerate() {
            let words = describe_null(v, &fit.params).replace('"', "'");
            for (id, c) in fit.params.iter().zip(v) {
                writeln!(w, "{},{},{c:e},\"{words}\"", d + 1, id.info().key)?;
            }
        }
        Ok(())
    })?;
    with_file(&dir.join("residuals.csv"), |w| {
        writeln!(w, "{RESIDUALS_HEADER}")?;
        for (e, p) in fit.predictions.iter().enumerate() {
            for (observable, measured, model) in &p.columns {
                let sigma = fit.sigma_of(e, *observable).expect("a fitted column");
                for ((t, m), y) in p.t.iter().zip(measured).zip(model) {
                    let r = m - y;
                    writeln!(
                        w,
                        "{},{},{t:?},{m:e},{y:e},{r:e},{:e}",
                        p.name,
                        observable.column(),
                        r / sigma
                    )?;
                }
            }
        }
        Ok(())
    })?;
    with_file(&dir.join("weights.csv"), |w| {
        writeln!(w, "{WEIGHTS_HEADER}")?;
        for c in &fit.weights {
            writeln!(
                w,
                "{},{},{:e},{},{:e}",
                fit.predictions[c.experiment].name,
                c.observable.column(),
                c.sigma,
                c.estimated,
                c.rms
            )?;
        }
        Ok(())
    })?;
    with_file(&dir.join("fit_summary.csv"), |w| {
        writeln!(w, "{SUMMARY_HEADER}")?;
        writeln!(
            w,
            "{:e},{},{},{:.6},{},{:e},{:e},{},{}",
            fit.chi2,
            fit.n_data,
            fit.dof,
            fit.reduced_chi2(),
            fit.iterations,
            fit.gradient.0,
            fit.gradient.1,
            fit.sigma_estimated,
            if fit.covariance.is_some() {
                "positive-definite"
            } else {
                "singular"
            }
        )
    })?;
    fit.fitted.save(dir.join("fitted.toml"))
}

fn keys(ids: &[ParamId]) -> String {
    ids.iter()
        .map(|id| id.info().key)
        .collect::<Vec<_>>()
        .join("+")
}

/// Writes `identifiability.csv`, `collinearity.csv` (the fitted set first) and
/// `importance.csv` into `dir`.
pub fn write_identifiability(
    dir: &Path,
    analysis: &Identifiability,
    fitted: &[ParamId],
) -> Result<(), Error> {
    with_file(&dir.join("identifiability.csv"), |w| {
        writeln!(w, "{IDENTIFIABILITY_HEADER}")?;
        for (r, (s, v)) in analysis
            .singular_values
            .iter()
            .zip(&analysis.directions)
            .enumerate()
        {
            let rel = analysis.relative(r);
            for (id, c) in analysis.params.iter().zip(v) {
                writeln!(
                    w,
                    "{},{s:e},{rel:e},{},{c:.9},{:e},{},{NULL_THRESHOLD:e}",
                    r + 1,
                    id.info().key,
                    1.0 / s,
                    rel >= NULL_THRESHOLD
                )?;
            }
        }
        Ok(())
    })?;
    with_file(&dir.join("collinearity.csv"), |w| {
        writeln!(w, "{COLLINEARITY_HEADER}")?;
        if fitted.len() > 1 {
            writeln!(
                w,
                "{},{:e},{},fitted",
                keys(fitted),
                analysis.collinearity(fitted),
                fitted.len()
            )?;
        }
        for (k, g) in analysis.collinearity_subsets(10, 6) {
            writeln!(w, "{},{g:e},{},top10", keys(&k), k.len())?;
        }
        Ok(())
    })?;
    with_file(&dir.join("importance.csv"), |w| {
        writeln!(w, "{IMPORTANCE_HEADER}")?;
        for (rank, id) in analysis
            .most_sensitive(analysis.params.len())
            .iter()
            .enumerate()
        {
            let i = analysis
                .params
                .iter()
                .position(|p| p == id)
                .expect("listed");
            writeln!(
                w,
                "{},{:e},{}",
                id.info().key,
                analysis.importance[i],
                rank + 1
            )?;
        }
        Ok(())
    })
}

/// Writes `profile_<param>.csv` for each profile and `profiles.csv`.
pub fn write_profiles(dir: &Path, fit: &Fit, profiles: &[Profile]) -> Result<(), Error> {
    for p in profiles {
        with_file(
            &dir.join(format!("profile_{}.csv", p.param.info().key)),
            |w| {
                writeln!(w, "{PROFILE_HEADER}")?;
                for pt in &p.points {
                    match &pt.chi2 {
                        Ok(c) => writeln!(w, "{:e},{c:e},{:e},true,", pt.value, c - p.chi2_min)?,
                        Err(e) => {
                            writeln!(w, "{:e},,,false,\"{}\"", pt.value, e.replace('"', "'"))?
                        }
                    }
                }
                Ok(())
            },
        )?;
    }
    with_file(&dir.join("profiles.csv"), |w| {
        writeln!(w, "{PROFILES_HEADER}")?;
        for p in profiles {
            let j = fit
                .params
                .iter()
                .position(|id| *id == p.param)
                .expect("fitted");
            writeln!(
                w,
                "{},{:e},{},{},{},{},{:.6},{},{},{}",
                p.param.info().key,
                fit.estimate[j],
                opt(p.interval.0),
                opt(p.interval.1),
                p.interval.0.is_some(),
                p.interval.1.is_some(),
                p.threshold,
                p.points.len(),
                p.failed(),
                p.lower_minimum
                    .map(|(_, c)| format!("{c:e}"))
                    .unwrap_or_default()
            )?;
        }
        Ok(())
    })
}

/// Writes `validation.csv` and `validation_summary.csv`.
pub fn write_validation(dir: &Path, validations: &[Validation]) -> Result<(), Error> {
    with_file(&dir.join("validation.csv"), |w| {
        writeln!(w, "{VALIDATION_HEADER}")?;
        for v in validations {
            for c in &v.columns {
                let z = c.normalized();
                for (k, t) in v.t.iter().enumerate() {
                    let (m, p) = (c.measured[k], c.predicted[k]);
                    let sp = c.sigma_pred.as_ref().map(|s| s[k]);
                    writeln!(
                        w,
                        "{},{},{t:?},{m:e},{p:e},{},{},{:e},{},{}",
                        v.name,
                        c.observable.column(),
                        opt(sp.map(|s| p - 2.0 * s)),
                        opt(sp.map(|s| p + 2.0 * s)),
                        m - p,
                        opt(z.as_ref().map(|z| z[k])),
                        opt(sp)
                    )?;
                }
            }
        }
        Ok(())
    })?;
    with_file(&dir.join("validation_summary.csv"), |w| {
        writeln!(w, "{VALIDATION_SUMMARY_HEADER}")?;
        for v in validations {
            for c in &v.columns {
                writeln!(
                    w,
                    "{},{},{},{},{},{:e},{},{}",
                    v.name,
                    c.observable.column(),
                    c.measured.len(),
                    opt(c.sigma),
                    c.sigma_source.name(),
                    c.rms(),
                    c.normalized_rms()
                        .map(|v| format!("{v:.6}"))
                        .unwrap_or_default(),
                    c.within_two_sigma()
                        .map(|v| format!("{v:.6}"))
                        .unwrap_or_default()
                )?;
            }
        }
        Ok(())
    })
}

/// Writes `autocorrelation.csv` and `whiteness.csv`.
pub fn write_whiteness(dir: &Path, whiteness: &[Whiteness]) -> Result<(), Error> {
    with_file(&dir.join("autocorrelation.csv"), |w| {
        writeln!(w, "{AUTOCORRELATION_HEADER}")?;
        for c in whiteness {
            for (k, rho) in c.acf.iter().enumerate() {
                writeln!(
                    w,
                    "{},{},{},{rho:.6},{:.6}",
                    c.experiment,
                    c.observable.column(),
                    k + 1,
                    c.band
                )?;
            }
        }
        Ok(())
    })?;
    with_file(&dir.join("whiteness.csv"), |w| {
        writeln!(w, "{WHITENESS_HEADER}")?;
        for c in whiteness {
            writeln!(
                w,
                "{},{},{},{},{},{:.2},{:.3},{:.3},{}",
                c.experiment,
                c.observable.column(),
                c.n,
                c.acf.len(),
                c.outside(),
                0.05 * c.acf.len() as f64,
                c.ljung_box,
                c.critical,
                c.white()
            )?;
        }
        Ok(())
    })
}
