//! Profile likelihoods: χ² of the best fit with one parameter held at each value of a grid,
//! the others re-optimised (Venzon & Moolgavkar 1988; Raue et al. 2009, *Bioinformatics*
//! 25(15), eq. 5).
//!
//! For the fitted parameter j the profile is
//! $$χ^2_{PL}(θ_j) = \min_{θ_{k≠j}} χ^2(θ),$$
//! computed on a grid in θ_j = ln α_j outward from the estimate, each point starting from its
//! neighbour's optimum, with the weights of the fit's optimum held fixed (so a σ estimated
//! from the residuals is not re-estimated along the profile, and Δχ² is measured in the
//! units of s²C). The 95% profile interval is where Δχ² = χ²_PL − χ²_min stays below
//! χ²₁(0.95) = 3.84, its ends found by linear interpolation of the signed root
//! ±√Δχ² between grid points (exact for a quadratic profile). The grid steps by
//! [`ProfileOptions::span`]/[`ProfileOptions::points_per_side`] Wald standard errors and goes
//! on, by the same step, up to [`ProfileOptions::max_points_per_side`] until Δχ² passes the
//! threshold; a side that reaches its bound or its last point below it **does not close**:
//! no end is claimed there (the parameter is not identifiable on that side). Without a Wald
//! standard error (a null direction) the grid covers the log-bounds, and a flat profile
//! shows it.
//!
//! A profile point that finds χ² below the fit's minimum by more than
//! [`crate::calibration::fit::SAME_MINIMUM`] means the fit stopped short of the minimum: the
//! profile says so rather than report a negative Δχ².

use rayon::prelude::*;

use crate::calibration::file::{CalibrationFile, Series};
use crate::calibration::fit::{
    Fit, FitOptions, SAME_MINIMUM, chi2, evaluate, levenberg_marquardt, with_theta,
};
use crate::error::{CalibrationError, Error};
use crate::params::ParamId;
use crate::stats::normal_quantile;

/// Options of [`profile`].
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileOptions {
    /// Grid points on each side of the estimate within [`Self::span`] (default 10: 21 with
    /// the estimate).
    pub points_per_side: usize,
    /// Wald standard errors the first `points_per_side` points span (default 3: Δχ² ≈ 9
    /// there for a quadratic profile, past the 3.84 of the interval).
    pub span: f64,
    /// Most points on a side before it is declared open (default 30).
    pub max_points_per_side: usize,
    /// The confidence level of the interval (default 0.95: Δχ² = 3.84).
    pub level: f64,
    /// The re-optimisations' options (default: the fit's with rtol 10⁻⁸ and ftol 10⁻⁷: at
    /// χ² ≈ 2·10³ a Δχ² resolved to about 10⁻³, against the interval's 3.84).
    pub fit: FitOptions,
}

impl Default for ProfileOptions {
    fn default() -> Self {
        Self {
            points_per_side: 10,
            span: 3.0,
            max_points_per_side: 30,
            level: 0.95,
            fit: FitOptions {
                rtol: 1e-8,
                ftol: 1e-7,
                ..FitOptions::default()
            },
        }
    }
}

/// One point of a profile.
#[derive(Debug, Clone, PartialEq)]
pub struct ProfilePoint {
    /// The profiled parameter's value (Table 1's units).
    pub value: f64,
    /// χ² with the others re-optimised, or why the re-optimisation failed (counted, never
    /// dropped).
    pub chi2: Result<f64, String>,
}

/// The profile of one fitted parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// The parameter.
    pub param: ParamId,
    /// χ² of the fit's optimum, solved with the profile's options: the reference of Δχ².
    pub chi2_min: f64,
    /// The Δχ² threshold of the interval (3.84 at 95%).
    pub threshold: f64,
    /// The points, by increasing value (the estimate among them).
    pub points: Vec<ProfilePoint>,
    /// The interval's lower and upper end where the profile closes on that side.
    pub interval: (Option<f64>, Option<f64>),
    /// The least χ² the profile found, where it is below the fit's by more than
    /// [`SAME_MINIMUM`] (the fit stopped short of the minimum).
    pub lower_minimum: Option<(f64, f64)>,
}

impl Profile {
    /// Whether the profile closes on both sides (the parameter is identifiable).
    pub fn closes(&self) -> bool {
        self.interval.0.is_some() && self.interval.1.is_some()
    }

    /// Points whose re-optimisation failed.
    pub fn failed(&self) -> usize {
        self.points.iter().filter(|p| p.chi2.is_err()).count()
    }
}

/// The profile of `fit.params[j]`: `file` is the calibration file the fit was made from.
pub fn profile(
    file: &CalibrationFile,
    fit: &Fit,
    j: usize,
    options: &ProfileOptions,
) -> Result<Profile, Error> {
    let fit_options = &options.fit;
    let p = fit.params.len();
    let id = fit.params[j];
    let threshold = normal_quantile(0.5 + options.level / 2.0).powi(2);
    let theta_hat: Vec<f64> = fit.estimate.iter().map(|v| v.ln()).collect();
    let (lo, hi) = (fit.bounds[j].0.ln(), fit.bounds[j].1.ln());
    // the others, with the optimum's weights fixed
    let others: Vec<usize> = (0..p).filter(|&k| k != j).collect();
    let sigma = fit.sigma_by_experiment();
    let mut reduced = file.clone();
    reduced.fit = others.iter().map(|&k| fit.params[k]).collect();
    reduced.bounds = others.iter().map(|&k| fit.bounds[k]).collect();
    for (e, s) in reduced.experiments.iter_mut().zip(&sigma) {
        for (series, &sig) in e.series.iter_mut().zip(s) {
            *series = Series {
                sigma: Some(sig),
                ..series.clone()
            };
        }
    }
    let step = match fit.rel_std_error()[j] {
        Some(se) if se > 0.0 && se.is_finite() => {
            options.span * se / options.points_per_side.max(1) as f64
        }
        // no standard error: the grid covers the log-bounds
        _ => (hi - lo) / (2 * options.points_per_side.max(1)) as f64,
    };
    // the χ² of θ_j = t with the others re-optimised from `start`
    let point = |t: f64, start: &[f64]| -> Result<(f64, Vec<f64>), Error> {
        let mut base =
            with_theta(&fit.fitted, &[id], &[t]).ok_or(CalibrationError::NotConverged {
                iterations: 0,
                reason: format!("{} = {} is not a valid value", id.info().key, t.exp()),
            })?;
        if reduced.fit.is_empty() {
            let e = evaluate(&base, &[], &reduced.experiments, &sigma, false, fit_options)?;
            return Ok((chi2(&e.r), Vec::new()));
        }
        // the starting values of the others
        base = with_theta(&base, &reduced.fit, start).expect("a previous optimum");
        let (theta, e, _) = levenberg_marquardt(
            &base,
            &reduced,
            &sigma,
            start.to_vec(),
            fit_options,
            &mut None,
        )?;
        Ok((chi2(&e.r), theta))
    };
    // the reference: χ² at the optimum, solved as the profile's points are
    let chi2_min = chi2(
        &evaluate(
            &fit.fitted,
            &[],
            &reduced.experiments,
            &sigma,
            false,
            fit_options,
        )?
        .r,
    );
    let start: Vec<f64> = others.iter().map(|&k| theta_hat[k]).collect();
    let sides = [-1.0, 1.0]
        .par_iter()
        .map(|&sign| {
            let mut out = Vec::new();
            let mut from = start.clone();
            let mut k = 1;
            let mut closed = false;
            while k <= options.max_points_per_side && !(closed && k > options.points_per_side) {
                let t = (theta_hat[j] + sign * step * k as f64).clamp(lo, hi);
                let value = t.exp();
                match point(t, &from) {
                    Ok((c, theta)) => {
                        closed |= c - chi2_min > threshold;
                        out.push(ProfilePoint { value, chi2: Ok(c) });
                        from = theta;
                    }
                    Err(e) => out.push(ProfilePoint {
                        value,
                        chi2: Err(e.to_string()),
                    }),
                }
                if t == lo || t == hi {
                    break;
                }
                k += 1;
            }
            out
        })
        .collect::<Vec<_>>();
    let mut points: Vec<ProfilePoint> = sides[0].iter().rev().cloned().collect();
    points.push(ProfilePoint {
        value: fit.estimate[j],
        chi2: Ok(chi2_min),
    });
    points.extend(sides[1].iter().cloned());
    let end = |side: &[ProfilePoint]| -> Option<f64> {
        // walk outward from the estimate to the first crossing of the threshold
        let mut prev = (fit.estimate[j].ln(), 0.0_f64);
        for pt in side {
            let Ok(c) = pt.chi2 else { continue };
            let d = (c - chi2_min).max(0.0);
            if d > threshold {
                let (r0, r1) = (prev.1.sqrt(), d.sqrt());
                let (t0, t1) = (prev.0, pt.value.ln());
                let t = t0 + (threshold.sqrt() - r0) / (r1 - r0) * (t1 - t0);
                return Some(t.exp());
            }
            prev = (pt.value.ln(), d);
        }
        None
    };
    let best = points
        .iter()
        .filter_map(|p| p.chi2.as_ref().ok().map(|c| (p.value, *c)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .filter(|(_, c)| chi2_min - c > SAME_MINIMUM);
    Ok(Profile {
        param: id,
        chi2_min,
        threshold,
        interval: (end(&sides[0]), end(&sides[1])),
        points,
        lower_minimum: best,
    })
}

/// The profiles of every fitted parameter, in parallel.
pub fn profiles(
    file: &CalibrationFile,
    fit: &Fit,
    options: &ProfileOptions,
) -> Result<Vec<Profile>, Error> {
    (0..fit.params.len())
        .into_par_iter()
        .map(|j| profile(file, fit, j, options))
        .collect()
}
