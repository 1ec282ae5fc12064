//! The calibration section's tables, as polars DataFrames built from the library's
//! [`Calibration`] (`hhra::calibration::run`).
//!
//! [`CalibrationFrames::new`] makes the long tables: the estimates with their intervals
//! (`calibration_estimates.parquet`), the validation columns
//! (`calibration_validation.parquet`) and the residuals' whiteness
//! (`calibration_whiteness.parquet`). [`CalibrationFrames::tables`] derives the report's
//! tables from them and the sentences the section opens with: the fit's χ², what the data
//! determine, the validation, the residuals, the fit's own warnings.

use hhra::calibration::Calibration;
use hhra::calibration::identifiability::{COLLINEARITY_LIMIT, NULL_THRESHOLD, describe_null};
use polars::prelude::*;

use crate::tables::{Table, f64s, strs};

type R<T> = Result<T, String>;

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// The calibration's long tables.
pub struct CalibrationFrames {
    /// One row per fitted parameter.
    pub estimates: DataFrame,
    /// One row per validation experiment and column.
    pub validation: DataFrame,
    /// One row per fitted experiment and column.
    pub whiteness: DataFrame,
    /// The sentences (computed from the calibration, in the library's words).
    findings: Vec<String>,
    /// Whether the profiles were computed.
    profiles: bool,
}

fn nan(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

impl CalibrationFrames {
    /// The long tables of `c`, calibrated from `file` (its name, for the sentences).
    pub fn new(c: &Calibration, file: &str) -> R<Self> {
        let f = c.fit();
        let (se, rse, ci) = (f.std_error(), f.rel_std_error(), f.wald_interval(0.95));
        let profile = |id: hhra::params::ParamId| {
            c.profiles
                .iter()
                .find(|p| p.param == id)
                .map_or((None, None), |p| p.interval)
        };
        let estimates = df!(
            "param" => f.params.iter().map(|p| p.info().key).collect::<Vec<_>>(),
            "unit" => f.params.iter().map(|p| p.info().unit).collect::<Vec<_>>(),
            "initial" => f.initial.clone(),
            "estimate" => f.estimate.clone(),
            "std_error" => se.iter().map(|v| nan(*v)).collect::<Vec<_>>(),
            "rel_std_error" => rse.iter().map(|v| nan(*v)).collect::<Vec<_>>(),
            "ci95_lo" => ci.iter().map(|v| nan(v.map(|x| x.0))).collect::<Vec<_>>(),
            "ci95_hi" => ci.iter().map(|v| nan(v.map(|x| x.1))).collect::<Vec<_>>(),
            "profile_lo" => f.params.iter().map(|p| nan(profile(*p).0)).collect::<Vec<_>>(),
            "profile_hi" => f.params.iter().map(|p| nan(profile(*p).1)).collect::<Vec<_>>(),
            "at_bound" => f.at_bound.clone(),
        )
        .map_err(err)?;
        let columns: Vec<_> = c
            .validations
            .iter()
            .flat_map(|v| v.columns.iter().map(move |col| (v.name.as_str(), col)))
            .collect();
        let validation = df!(
            "experiment" => columns.iter().map(|(n, _)| *n).collect::<Vec<_>>(),
            "column" => columns.iter().map(|(_, c)| c.observable.column()).collect::<Vec<_>>(),
            "rms" => columns.iter().map(|(_, c)| c.rms()).collect::<Vec<_>>(),
            "normalized_rms" => columns.iter().map(|(_, c)| nan(c.normalized_rms())).collect::<Vec<_>>(),
            "within_two_sigma" => columns.iter().map(|(_, c)| nan(c.within_two_sigma())).collect::<Vec<_>>(),
            "sigma_from" => columns.iter().map(|(_, c)| c.sigma_source.name()).collect::<Vec<_>>(),
        )
        .map_err(err)?;
        let w = &c.whiteness;
        let whiteness = df!(
            "experiment" => w.iter().map(|x| x.experiment.as_str()).collect::<Vec<_>>(),
            "column" => w.iter().map(|x| x.observable.column()).collect::<Vec<_>>(),
            "ljung_box" => w.iter().map(|x| x.ljung_box).collect::<Vec<_>>(),
            "critical" => w.iter().map(|x| x.critical).collect::<Vec<_>>(),
            "lags" => w.iter().map(|x| x.acf.len() as i64).collect::<Vec<_>>(),
            "outside" => w.iter().map(|x| x.outside() as i64).collect::<Vec<_>>(),
            "white" => w.iter().map(|x| x.white()).collect::<Vec<_>>(),
        )
        .map_err(err)?;
        Ok(Self {
            findings: findings(c, file),
            profiles: !c.profiles.is_empty(),
            estimates,
            validation,
            whiteness,
        })
    }

    /// The long tables, for Parquet.
    pub fn long_tables(&self) -> Vec<(&'static str, DataFrame)> {
        vec![
            ("calibration_estimates", self.estimates.clone()),
            ("calibration_validation", self.validation.clone()),
            ("calibration_whiteness", self.whiteness.clone()),
        ]
    }

    /// The report's tables: the estimates, the validation (where there is one) and the
    /// sentences.
    pub fn tables(&self) -> R<Vec<Table>> {
        let mut t = vec![self.estimates_table()?, self.findings_table()?];
        t.push(self.validation_table()?);
        Ok(t)
    }

    fn estimates_table(&self) -> R<Table> {
        let e = &self.estimates;
        let (param, unit) = (strs(e, "param")?, strs(e, "unit")?);
        let n = |name: &str| f64s(e, name);
        let (initial, estimate, rse) = (n("initial")?, n("estimate")?, n("rel_std_error")?);
        let (lo, hi, plo, phi) = (
            n("ci95_lo")?,
            n("ci95_hi")?,
            n("profile_lo")?,
            n("profile_hi")?,
        );
        let interval = |a: f64, b: f64| {
            if a.is_finite() && b.is_finite() {
                format!("{a:.4e} to {b:.4e}")
            } else {
                "not claimed".into()
            }
        };
        let end = |v: f64| {
            if v.is_finite() {
                format!("{v:.4e}")
            } else {
                "open".into()
            }
        };
        let k = 0..e.height();
        let display = df!(
            "parameter" => param,
            "unit" => unit,
            "start" => initial.iter().map(|v| format!("{v:.4e}")).collect::<Vec<_>>(),
            "estimate" => estimate.iter().map(|v| format!("{v:.5e}")).collect::<Vec<_>>(),
            "rel. s.e." => rse.iter().map(|v| if v.is_finite() { format!("{:.3}%", 100.0 * v) } else { "—".into() }).collect::<Vec<_>>(),
            "95% (Wald)" => k.clone().map(|i| interval(lo[i], hi[i])).collect::<Vec<_>>(),
            "95% (profile)" => k.map(|i| if !self.profiles { "—".into() } else { format!("{} to {}", end(plo[i]), end(phi[i])) }).collect::<Vec<_>>(),
        )
        .map_err(err)?;
        Ok(Table {
            stem: "calibration_estimates",
            data: self.estimates.clone(),
            display,
        })
    }

    fn validation_table(&self) -> R<Table> {
        let v = &self.validation;
        let n = |name: &str| f64s(v, name);
        let (rms, z, within) = (n("rms")?, n("normalized_rms")?, n("within_two_sigma")?);
        let display = df!(
            "experiment" => strs(v, "experiment")?,
            "column" => strs(v, "column")?,
            "residual RMS" => rms.iter().map(|x| format!("{x:.4e}")).collect::<Vec<_>>(),
            "normalised RMS (1 expected)" => z.iter().map(|x| if x.is_finite() { format!("{x:.3}") } else { "—".into() }).collect::<Vec<_>>(),
            "within ±2σ (95% expected)" => within.iter().map(|x| if x.is_finite() { format!("{:.1}%", 100.0 * x) } else { "—".into() }).collect::<Vec<_>>(),
            "σ from" => strs(v, "sigma_from")?,
        )
        .map_err(err)?;
        Ok(Table {
            stem: "calibration_validation",
            data: self.validation.clone(),
            display,
        })
    }

    fn findings_table(&self) -> R<Table> {
        let display = df!("finding" => self.findings.clone()).map_err(err)?;
        Ok(Table {
            stem: "calibration_findings",
            data: display.clone(),
            display,
        })
    }
}

/// The section's sentences.
fn findings(c: &Calibration, file: &str) -> Vec<String> {
    let f = c.fit();
    let m = &c.multistart;
    let keys: Vec<&str> = f.params.iter().map(|p| p.info().key).collect();
    let sd = (2.0 / f.dof.max(1) as f64).sqrt();
    let mut s = vec![format!(
        "{file}: {} parameters ({}) fitted to {} experiments, {} values; χ² = {:.1} on {} degrees of freedom, χ²/dof = {:.3} (1 ± {:.3} expected where σ is the noise's){}; {} of {} starts reached the least χ².",
        keys.len(),
        keys.join(", "),
        f.predictions.len(),
        f.n_data,
        f.chi2,
        f.dof,
        f.reduced_chi2(),
        sd,
        if f.sigma_estimated {
            " (some σ estimated from the residuals: the intervals use s²C)"
        } else {
            ""
        },
        m.reached_best,
        m.starts
    )];
    let a = &c.identifiability;
    let n = a.n_identifiable();
    s.push(format!(
        "What the data determine, over all {} parameters at the optimum: {n} directions (relative singular value at least {NULL_THRESHOLD:.0e}); {} are exact null directions (parameters that enter only through products and shared coefficients).",
        a.params.len(),
        a.params.len() - n
    ));
    if f.params.len() > 1 {
        let g = a.collinearity(&f.params);
        s.push(format!(
            "The fitted set's collinearity index γ is {g:.3}: {}.",
            if g <= COLLINEARITY_LIMIT {
                format!("identifiable (at most Brun et al.'s {COLLINEARITY_LIMIT})")
            } else {
                format!("above Brun et al.'s {COLLINEARITY_LIMIT}, the estimates trade against one another")
            }
        ));
    }
    for v in &f.null_directions {
        s.push(format!(
            "The data cannot tell the fitted parameters apart: {}; no interval is claimed.",
            describe_null(v, &f.params)
        ));
    }
    if !c.profiles.is_empty() {
        let open: Vec<&str> = c
            .profiles
            .iter()
            .filter(|p| !p.closes())
            .map(|p| p.param.info().key)
            .collect();
        s.push(if open.is_empty() {
            format!(
                "Profiles: every fitted parameter's profile likelihood closes at Δχ² = 3.84 on both sides ({} points each at most).",
                c.profiles.iter().map(|p| p.points.len()).max().unwrap_or(0)
            )
        } else {
            format!(
                "Profiles: the profile of {} does not close: not identifiable there, and no end is claimed.",
                open.join(", ")
            )
        });
    }
    let not_white: Vec<String> = c
        .whiteness
        .iter()
        .filter(|w| !w.white())
        .map(|w| format!("{} {}", w.experiment, w.observable.column()))
        .collect();
    s.push(if not_white.is_empty() {
        format!(
            "The residuals are white: each of the {} fitted columns passes Ljung–Box at 95%.",
            c.whiteness.len()
        )
    } else {
        format!(
            "The residuals of {} are not white (Ljung–Box at 95%): a structure the model misses, or noise that is not independent; the standard errors are then too small.",
            not_white.join(", ")
        )
    });
    if c.validations.is_empty() {
        s.push("The file has no validation experiment: the calibrated model is not checked on a response it was not fitted to.".into());
    }
    for w in f.warnings() {
        s.push(format!("Warning: {w}."));
    }
    s
}
