//! Weighted least squares in log-parameters by Levenberg–Marquardt, with the Jacobian from
//! the exact trajectory sensitivities.
//!
//! The fitted parameters are θ_j = ln α_j, kept inside the log-bounds. The residual of
//! sample k of column c of an experiment is r = (y_meas − y_c(t_k; α)) / σ_c, and
//! $$χ^2(θ) = \sum r^2, \qquad J = \frac{∂r}{∂θ_j} = -\frac{α_j}{σ_c} λ_{c,j}(t_k),$$
//! with λ_j = ∂x/∂α_j the sensitivity of eq. (20b) solved at the sample times (the
//! integrator's dense output, not the 1 ms grid).
//!
//! **The step** (Madsen, Nielsen & Tingleff 2004, *Methods for non-linear least squares
//! problems*, Algorithm 3.16, with Marquardt's scaling D = diag(JᵀJ) as MINPACK's `lmder`,
//! Moré 1978): h solves (JᵀJ + μD) h = −Jᵀr, cut to the bounds (projected, Kanzow,
//! Yamashita & Fukushima 2004), from μ = τ = 10⁻³ (relative to D, so not Madsen et al.'s
//! τ·max diag, which is the start for D = I). It is taken when the gain ratio
//! ρ = (χ²(θ) − χ²(θ+h)) /
//! (χ²(θ) − ‖r + Jh‖²) is positive, and μ shrinks by max(1/3, 1 − (2ρ − 1)³); otherwise μ
//! grows by ν, ν doubling. The fit has converged when ‖Jᵀr‖∞ falls below
//! [`FitOptions::gtol`] times its start, or the step below [`FitOptions::xtol`] in θ; after
//! [`FitOptions::max_iterations`] it has not, and [`fit`] says so rather than return it.
//!
//! **Weights.** A column with σ in the file is weighted by it. A column without one is
//! weighted by its own residual scale: σ_c² = SS_c / n_c · N / (N − p), re-estimated after
//! each fit until it changes by less than 10⁻³ (the fit restarting where it stopped).
//!
//! **At the optimum.** The covariance of θ is C = (JᵀJ)⁻¹ (JᵀWJ with W = diag(1/σ²),
//! Bates & Watts 1988, §2.3), and s²C with s² = χ²/(N − p) where some σ was estimated. The
//! Wald 95% interval is taken in θ, α·exp(±1.96 √C_jj) (positive, as α), the standard
//! error in α by the delta method, α √C_jj. Where the weighted J has a direction with a
//! relative singular value below the identifiability module's null threshold (the data do
//! not change along it: K_d with K_axv without spool data, say), or JᵀJ is not positive
//! definite, there is no covariance and no interval is claimed; the warning names the
//! combination the data do determine.

use rayon::prelude::*;

use crate::calibration::file::{CalibrationFile, Experiment, Observable};
use crate::calibration::identifiability::{COLLINEARITY_LIMIT, NULL_THRESHOLD, describe_null};
use crate::error::{CalibrationError, Error};
use crate::model::{Model, OrificeLaw};
use crate::params::{ParamId, Params};
use crate::sensitivity::{SensitivityOptions, first_order};
use crate::solver::{Method, SolveOptions, solve};
use crate::stats::normal_quantile;

/// Options of [`fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// Relative tolerance of the solves (default 1e-10: the fit's gradient must fall six
    /// orders below its start, which a noisier solve would not let it).
    pub rtol: f64,
    /// Most iterations of one fit (default 300: in a large-residual local minimum the
    /// steps shrink linearly; 200 measured for the ringing's).
    pub max_iterations: usize,
    /// Converged when ‖Jᵀr‖∞ ≤ gtol · its start (default 1e-9).
    pub gtol: f64,
    /// Converged when a step lowers χ² by less than ftol relative, both actually and as
    /// predicted (MINPACK's `ftol`; default 1e-10: at χ² ≈ N = 10³-10⁴, a Δχ² of
    /// 10⁻⁷-10⁻⁶, 10⁻³ of a standard error from the minimum).
    pub ftol: f64,
    /// Converged when the step ‖h‖∞ ≤ xtol · (‖θ‖∞ + xtol) (default 1e-12).
    pub xtol: f64,
    /// Most re-estimations of the σ of columns without one (default 20).
    pub max_sigma_rounds: usize,
    /// The orifice law of the model (default signed root).
    pub law: OrificeLaw,
    /// Where J comes from (default: the sensitivities).
    pub jacobian: JacobianSource,
}

/// Where the fit's Jacobian comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum JacobianSource {
    /// The trajectory sensitivities, exact to the solver's tolerance.
    #[default]
    Sensitivities,
    /// Central differences of re-simulations in θ = ln α with step `h` = 10⁻⁵ (the
    /// independent check of the sensitivities' fit: 2p extra solves an evaluation).
    CentralDifference,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            rtol: 1e-10,
            max_iterations: 300,
            gtol: 1e-9,
            ftol: 1e-10,
            xtol: 1e-12,
            max_sigma_rounds: 20,
            law: OrificeLaw::SignedRoot,
            jacobian: JacobianSource::Sensitivities,
        }
    }
}

/// The weight of one column of one experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnWeight {
    /// The experiment's position in the file.
    pub experiment: usize,
    /// The column.
    pub observable: Observable,
    /// σ used at the optimum.
    pub sigma: f64,
    /// Whether σ was estimated from the residuals (the file gave none).
    pub estimated: bool,
    /// Root mean square of the residual (the column's unit).
    pub rms: f64,
}

/// The model against one experiment's data.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// The experiment's name.
    pub name: String,
    /// Its sample times (s).
    pub t: Vec<f64>,
    /// Per column: the observable, the measured and the model's values.
    pub columns: Vec<(Observable, Vec<f64>, Vec<f64>)>,
}

/// A converged fit.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// The fitted parameters, in the calibration file's order.
    pub params: Vec<ParamId>,
    /// Their starting values (Table 1's units).
    pub initial: Vec<f64>,
    /// Their estimates (Table 1's units).
    pub estimate: Vec<f64>,
    /// Their bounds (Table 1's units).
    pub bounds: Vec<(f64, f64)>,
    /// Whether an estimate sits on its bound (its interval is then not a Wald interval).
    pub at_bound: Vec<bool>,
    /// The whole parameter set with the estimates (loadable as a parameter file).
    pub fitted: Params,
    /// χ² at the optimum.
    pub chi2: f64,
    /// Measured values N.
    pub n_data: usize,
    /// Degrees of freedom N − p.
    pub dof: usize,
    /// Covariance of θ = ln α, as (JᵀWJ)⁻¹ (`None` where JᵀWJ is singular).
    pub covariance: Option<Vec<Vec<f64>>>,
    /// Whether some σ was estimated (the intervals then use s² C).
    pub sigma_estimated: bool,
    /// The weights used.
    pub weights: Vec<ColumnWeight>,
    /// ‖Jᵀr‖∞ at the start and at the optimum.
    pub gradient: (f64, f64),
    /// Singular values of the weighted J (in ln α) at the optimum, descending.
    pub singular_values: Vec<f64>,
    /// The directions of the fitted set (in ln α, the fit's order) the data do not change
    /// (relative singular value below [`NULL_THRESHOLD`]); where there are any, no
    /// covariance is claimed.
    pub null_directions: Vec<Vec<f64>>,
    /// Brun et al.'s collinearity index γ of the fitted set, 1/σ_min of the weighted J
    /// with unit columns (`None` for one parameter; see [`crate::calibration::identifiability`]).
    pub collinearity: Option<f64>,
    /// Iterations of the last fit (and, summed, all σ rounds).
    pub iterations: usize,
    /// The model with the estimates against each experiment.
    pub predictions: Vec<Prediction>,
}

impl Fit {
    /// What the fit cannot vouch for, in words: a χ²/dof far from 1 where σ was given
    /// (more than 5 standard deviations of χ²/dof, √(2/dof)), an estimate on its bound, a
    /// singular JᵀWJ.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        let sd = (2.0 / self.dof.max(1) as f64).sqrt();
        if !self.sigma_estimated && (self.reduced_chi2() - 1.0).abs() > 5.0 * sd {
            w.push(format!(
                "χ²/dof = {:.3} with the noise's σ given (1 ± {:.3} expected): either a local \
                 minimum (more starts: --starts N) or a model that does not fit the data \
                 (another parameter to fit, or σ misstated)",
                self.reduced_chi2(),
                sd
            ));
        }
        for (j, id) in self.params.iter().enumerate() {
            if self.at_bound[j] {
                w.push(format!(
                    "{} = {} is on its bound: its interval is not a Wald interval; widen [bounds]",
                    id.info().key,
                    self.estimate[j]
                ));
            }
        }
        for v in &self.null_directions {
            w.push(format!(
                "the data cannot tell the fitted parameters apart: {}; no interval is \
                 claimed. Fit the combination (fix all but one of them), or add data that \
                 separates them",
                describe_null(v, &self.params)
            ));
        }
        if self.covariance.is_none() && self.null_directions.is_empty() {
            w.push(
                "JᵀWJ is not positive definite: the data cannot tell the fitted parameters \
                 apart, and no interval is claimed"
                    .into(),
            );
        }
        if let Some(g) = self.collinearity.filter(|g| *g > COLLINEARITY_LIMIT) {
            w.push(format!(
                "the fitted set's collinearity index is {g:.3} (above {COLLINEARITY_LIMIT}, \
                 Brun et al.'s limit): the estimates trade against one another, see the \
                 correlations"
            ));
        }
        w
    }

    /// The σ the fit weighted column `observable` of experiment `experiment` with.
    pub fn sigma_of(&self, experiment: usize, observable: Observable) -> Option<f64> {
        self.weights
            .iter()
            .find(|w| w.experiment == experiment && w.observable == observable)
            .map(|w| w.sigma)
    }

    /// The σ of each column of each experiment, in the file's order.
    pub fn sigma_by_experiment(&self) -> Vec<Vec<f64>> {
        let mut out = vec![Vec::new(); self.predictions.len()];
        for w in &self.weights {
            out[w.experiment].push(w.sigma);
        }
        out
    }

    /// χ² / (N − p).
    pub fn reduced_chi2(&self) -> f64 {
        self.chi2 / self.dof.max(1) as f64
    }

    /// The covariance of θ the intervals use: s² C where some σ was estimated, else C.
    pub fn interval_covariance(&self) -> Option<Vec<Vec<f64>>> {
        let s2 = if self.sigma_estimated {
            self.reduced_chi2()
        } else {
            1.0
        };
        self.covariance.as_ref().map(|c| {
            c.iter()
                .map(|row| row.iter().map(|v| v * s2).collect())
                .collect()
        })
    }

    /// Relative standard error √C_jj of each estimate (`None` without a covariance).
    pub fn rel_std_error(&self) -> Vec<Option<f64>> {
        let c = self.interval_covariance();
        (0..self.params.len())
            .map(|j| c.as_ref().map(|c| c[j][j].max(0.0).sqrt()))
            .collect()
    }

    /// Standard error of each estimate in Table 1's units, α √C_jj.
    pub fn std_error(&self) -> Vec<Option<f64>> {
        self.rel_std_error()
            .iter()
            .zip(&self.estimate)
            .map(|(s, a)| s.map(|s| s * a.abs()))
            .collect()
    }

    /// Wald interval at `level` (e.g. 0.95) of each estimate, α·exp(±z √C_jj).
    pub fn wald_interval(&self, level: f64) -> Vec<Option<(f64, f64)>> {
        let z = normal_quantile(0.5 + level / 2.0);
        self.rel_std_error()
            .iter()
            .zip(&self.estimate)
            .map(|(s, a)| s.map(|s| (a * (-z * s).exp(), a * (z * s).exp())))
            .collect()
    }

    /// Correlation matrix of the estimates (`None` without a covariance).
    pub fn correlation(&self) -> Option<Vec<Vec<f64>>> {
        let c = self.covariance.as_ref()?;
        let p = c.len();
        Some(
            (0..p)
                .map(|i| {
                    (0..p)
                        .map(|j| c[i][j] / (c[i][i] * c[j][j]).sqrt())
                        .collect()
                })
                .collect(),
        )
    }
}

/// Residuals and (with `jacobian`) J of every experiment at `params`, the weights applied.
pub(crate) struct Evaluation {
    /// Weighted residuals (measured − model)/σ, experiment by experiment, column by column.
    pub r: Vec<f64>,
    /// Row-major N × p.
    pub j: Vec<f64>,
    /// Model values per experiment and column.
    pub model: Vec<Vec<Vec<f64>>>,
}

/// The model's states (and, with `jacobian`, their sensitivities λ_j = ∂x/∂α_j to `ids`)
/// at an experiment's sample times.
pub(crate) struct Response {
    /// x(t_k) at the experiment's times.
    pub x: Vec<[f64; 6]>,
    /// `lambda[j][k]` = ∂x/∂α_j at t_k (SI units), with `jacobian`.
    pub lambda: Option<Vec<Vec<[f64; 6]>>>,
}

/// The response of `params` under experiment `e`'s condition at its sample times: the
/// integration starts at t = 0, the step, and is read from the solver's dense output.
pub(crate) fn response(
    params: &Params,
    e: &Experiment,
    ids: &[ParamId],
    jacobian: bool,
    options: &FitOptions,
) -> Result<Response, Error> {
    let model = Model::new(params, &e.condition, options.law)?;
    let skip = usize::from(e.t[0] > 0.0);
    let mut t = Vec::with_capacity(e.t.len() + skip);
    if skip == 1 {
        t.push(0.0);
    }
    t.extend_from_slice(&e.t);
    let states = || -> Result<Vec<[f64; 6]>, Error> {
        let sol = solve(
            &model,
            &model.initial_state(),
            &t,
            Method::Dop853,
            &SolveOptions::with_rtol(options.rtol),
        )?;
        Ok((skip..t.len())
            .map(|k| std::array::from_fn(|r| sol.y[k * sol.dim + r]))
            .collect())
    };
    if !jacobian {
        return Ok(Response {
            x: states()?,
            lambda: None,
        });
    }
    // all 23, then the columns asked for: the full set runs in the model's active
    // coordinates, 2.8× faster a solve than a subset seeded in α (measured at condition 8,
    // rtol 1e-10: 10 against 29 ms on the same 3300 steps; the example's fit 0.53 s
    // before, 0.165 s with it, `cargo bench --bench calibration`)
    let sensitivities = |rtol: f64| {
        first_order(
            &model,
            &ParamId::ALL,
            &t,
            &SensitivityOptions {
                solve: SolveOptions::with_rtol(rtol),
                ..SensitivityOptions::default()
            },
        )
    };
    let lambda = |s: crate::sensitivity::Sensitivities| {
        Some(
            ids.iter()
                .map(|id| s.lambda[id.index()][skip..].to_vec())
                .collect(),
        )
    };
    match sensitivities(options.rtol) {
        Ok(s) => Ok(Response {
            x: s.x[skip..].to_vec(),
            lambda: lambda(s),
        }),
        // where a chamber's pressure drop passes through Δ = 0 the signed root's derivative
        // is infinite, and the sensitivities' error control can drive the step below the
        // resolution of t (seen at rtol 1e-10 on a few parameter sets of a profile): the
        // states are then solved alone at the rtol asked, the sensitivities at 100× it
        Err(crate::error::SolveError::StepSizeUnderflow { .. }) => Ok(Response {
            x: states()?,
            lambda: lambda(sensitivities(options.rtol * 100.0)?),
        }),
        Err(e) => Err(e.into()),
    }
}

pub(crate) fn evaluate(
    params: &Params,
    fit: &[ParamId],
    experiments: &[Experiment],
    sigma: &[Vec<f64>],
    jacobian: bool,
    options: &FitOptions,
) -> Result<Evaluation, Error> {
    if jacobian && options.jacobian == JacobianSource::CentralDifference {
        return evaluate_central_difference(params, fit, experiments, sigma, options);
    }
    let alpha = params.alpha_si();
    let p = fit.len();
    let parts = experiments
        .par_iter()
        .map(|e| response(params, e, fit, jacobian, options))
        .collect::<Result<Vec<_>, Error>>()?;
    let mut out = Evaluation {
        r: Vec::new(),
        j: Vec::new(),
        model: Vec::new(),
    };
    for ((e, s), response) in experiments.iter().zip(sigma).zip(parts) {
        let mut columns = Vec::new();
        for (series, &sig) in e.series.iter().zip(s) {
            let state = series.observable.state();
            let y: Vec<f64> = response.x.iter().map(|x| x[state]).collect();
            for (k, (&meas, &model)) in series.values.iter().zip(&y).enumerate() {
                out.r.push((meas - model) / sig);
                if let Some(lambda) = &response.lambda {
                    for (jj, id) in fit.iter().enumerate() {
                        out.j.push(-alpha[id.index()] * lambda[jj][k][state] / sig);
                    }
                }
            }
            columns.push(y);
        }
        out.model.push(columns);
    }
    debug_assert!(!jacobian || out.j.len() == out.r.len() * p);
    Ok(out)
}

/// [`evaluate`] with J by central differences in θ.
fn evaluate_central_difference(
    params: &Params,
    fit: &[ParamId],
    experiments: &[Experiment],
    sigma: &[Vec<f64>],
    options: &FitOptions,
) -> Result<Evaluation, Error> {
    const H: f64 = 1e-5;
    let mut e = evaluate(params, fit, experiments, sigma, false, options)?;
    let theta: Vec<f64> = fit.iter().map(|id| params.get(*id).ln()).collect();
    let p = fit.len();
    let n = e.r.len();
    e.j = vec![0.0; n * p];
    for j in 0..p {
        let side = |sign: f64| -> Result<Vec<f64>, Error> {
            let mut t = theta.clone();
            t[j] += sign * H;
            let q = with_theta(params, fit, &t).ok_or(CalibrationError::NotConverged {
                iterations: 0,
                reason: format!(
                    "a central difference of {} leaves the physical range",
                    fit[j].info().key
                ),
            })?;
            Ok(evaluate(&q, fit, experiments, sigma, false, options)?.r)
        };
        let (plus, minus) = (side(1.0)?, side(-1.0)?);
        for i in 0..n {
            e.j[i * p + j] = (plus[i] - minus[i]) / (2.0 * H);
        }
    }
    Ok(e)
}

/// The parameter set with θ's values, if it is a valid one.
pub(crate) fn with_theta(base: &Params, fit: &[ParamId], theta: &[f64]) -> Option<Params> {
    let mut p = base.clone();
    for (id, t) in fit.iter().zip(theta) {
        let value = t.exp();
        // the exponent of a logarithm need not land on the bound it came from
        p.set(*id, value).ok()?;
    }
    Some(p)
}

/// JᵀJ and Jᵀr of an evaluation.
fn normal_equations(e: &Evaluation, p: usize) -> (nalgebra::DMatrix<f64>, nalgebra::DVector<f64>) {
    let n = e.r.len();
    let j = nalgebra::DMatrix::from_row_slice(n, p, &e.j);
    let r = nalgebra::DVector::from_column_slice(&e.r);
    (j.transpose() * &j, j.transpose() * r)
}

pub(crate) fn chi2(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// One Levenberg–Marquardt run from `theta` with fixed weights; returns the optimum's θ,
/// its evaluation and the iterations, or why it did not converge.
pub(crate) fn levenberg_marquardt(
    base: &Params,
    file: &CalibrationFile,
    sigma: &[Vec<f64>],
    mut theta: Vec<f64>,
    options: &FitOptions,
    gradient_start: &mut Option<f64>,
) -> Result<(Vec<f64>, Evaluation, usize), Error> {
    let fit = &file.fit;
    let p = fit.len();
    let log_bounds: Vec<(f64, f64)> = file
        .bounds
        .iter()
        .map(|&(lo, hi)| (lo.ln(), hi.ln()))
        .collect();
    let params = with_theta(base, fit, &theta).ok_or(CalibrationError::NotConverged {
        iterations: 0,
        reason: "the starting values are not a valid parameter set".into(),
    })?;
    let mut e = evaluate(&params, fit, &file.experiments, sigma, true, options)?;
    let (mut a, mut g) = normal_equations(&e, p);
    let g0 = *gradient_start.get_or_insert(g.amax());
    let mut f = chi2(&e.r);
    // μ is relative to Marquardt's D = diag(JᵀJ), so its start is τ itself (Madsen et al.'s
    // τ·max diag is the start for D = I, and with D = diag(JᵀJ) damped the first steps by
    // the ratio of the largest to the smallest curvature)
    let mut mu = 1e-3;
    let mut nu = 2.0;
    for iteration in 1..=options.max_iterations {
        if g.amax() <= options.gtol * g0 || g.amax() == 0.0 {
            return Ok((theta, e, iteration - 1));
        }
        let d = a.diagonal().map(|v| v.max(1e-300));
        let mut m = a.clone();
        for i in 0..p {
            m[(i, i)] += mu * d[i];
        }
        let Some(chol) = m.cholesky() else {
            mu *= nu;
            nu *= 2.0;
            continue;
        };
        let step = chol.solve(&(-&g));
        let trial: Vec<f64> = (0..p)
            .map(|i| (theta[i] + step[i]).clamp(log_bounds[i].0, log_bounds[i].1))
            .collect();
        let h = nalgebra::DVector::from_iterator(p, (0..p).map(|i| trial[i] - theta[i]));
        let theta_norm = theta.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        if h.amax() <= options.xtol * (theta_norm + options.xtol) {
            return Ok((theta, e, iteration - 1));
        }
        // predicted reduction of χ²: ‖r‖² − ‖r + Jh‖² = −2hᵀg − hᵀAh
        let predicted = -2.0 * h.dot(&g) - h.dot(&(&a * &h));
        let accepted = match with_theta(base, fit, &trial) {
            Some(tp) => match evaluate(&tp, fit, &file.experiments, sigma, true, options) {
                Ok(et) => {
                    let ft = chi2(&et.r);
                    let rho = (f - ft) / predicted;
                    // MINPACK's ftol test, on taken and refused steps alike: neither the
                    // actual nor the predicted reduction is more than ftol of χ²
                    if (f - ft).abs() <= options.ftol * f
                        && predicted <= options.ftol * f
                        && rho <= 2.0
                    {
                        return Ok(if ft < f {
                            (trial, et, iteration)
                        } else {
                            (theta, e, iteration)
                        });
                    }
                    (predicted > 0.0 && rho > 0.0).then_some((et, ft, rho))
                }
                // a trial the model cannot solve is a step too far
                Err(Error::Solve(_)) => None,
                Err(other) => return Err(other),
            },
            None => None,
        };
        match accepted {
            Some((et, ft, rho)) => {
                theta = trial;
                e = et;
                f = ft;
                (a, g) = normal_equations(&e, p);
                mu *= (1.0 / 3.0_f64).max(1.0 - (2.0 * rho - 1.0).powi(3));
                nu = 2.0;
            }
            None => {
                mu *= nu;
                nu *= 2.0;
                if !mu.is_finite() {
                    return Err(CalibrationError::NotConverged {
                        iterations: iteration,
                        reason: "no step lowers χ² (the damping overflowed)".into(),
                    }
                    .into());
                }
            }
        }
    }
    Err(CalibrationError::NotConverged {
        iterations: options.max_iterations,
        reason: format!(
            "‖Jᵀr‖∞ is {:.3e} of its start, above the {:.0e} asked",
            g.amax() / g0,
            options.gtol
        ),
    }
    .into())
}

/// Fits `file.fit` to `file.experiments`, starting from `params`.
pub fn fit(params: &Params, file: &CalibrationFile, options: &FitOptions) -> Result<Fit, Error> {
    let theta: Vec<f64> = file.fit.iter().map(|id| params.get(*id).ln()).collect();
    fit_from(params, file, options, theta)
}

/// A multistart fit: every start's outcome and the best.
#[derive(Debug, Clone, PartialEq)]
pub struct Multistart {
    /// The fit of least χ².
    pub best: Fit,
    /// Starts run (the file's start first).
    pub starts: usize,
    /// Each start's χ² where it converged, else why not (counted, never dropped).
    pub outcomes: Vec<Result<f64, String>>,
    /// Starts whose χ² is within [`SAME_MINIMUM`] of the best.
    pub reached_best: usize,
}

/// Two fits reached the same minimum when their χ² differ by less than this (small
/// against the 3.84 of a 95% profile interval).
pub const SAME_MINIMUM: f64 = 0.1;

/// The starts of a multistart in θ = ln α: the file's starting values, then `n − 1` points
/// of a Latin hypercube in the log-bounds (each coordinate's strata permuted by `seed`).
pub fn starts(params: &Params, file: &CalibrationFile, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let p = file.fit.len();
    let mut out = vec![
        file.fit
            .iter()
            .map(|id| params.get(*id).ln())
            .collect::<Vec<_>>(),
    ];
    let m = n.saturating_sub(1);
    let strata: Vec<Vec<usize>> = (0..p)
        .map(|j| {
            let mut order: Vec<usize> = (0..m).collect();
            order.sort_by(|&a, &b| {
                let key = |i: usize| crate::sampling::uniform(seed, i as u64, 2 * j as u64);
                key(a).total_cmp(&key(b))
            });
            order
        })
        .collect();
    out.extend((0..m).map(|i| {
        strata
            .iter()
            .zip(&file.bounds)
            .enumerate()
            .map(|(j, (stratum, &(lo, hi)))| {
                let u = crate::sampling::uniform(seed, i as u64, 2 * j as u64 + 1);
                lo.ln() + (stratum[i] as f64 + u) / m as f64 * (hi.ln() - lo.ln())
            })
            .collect::<Vec<f64>>()
    }));
    out
}

/// Fits from [`starts`] (`n` of them, in parallel) and keeps the least χ².
pub fn fit_multistart(
    params: &Params,
    file: &CalibrationFile,
    options: &FitOptions,
    n: usize,
    seed: u64,
) -> Result<Multistart, Error> {
    let fits: Vec<Result<Fit, Error>> = starts(params, file, n.max(1), seed)
        .into_par_iter()
        .map(|theta| fit_from(params, file, options, theta))
        .collect();
    let outcomes: Vec<Result<f64, String>> = fits
        .iter()
        .map(|f| f.as_ref().map(|f| f.chi2).map_err(|e| e.to_string()))
        .collect();
    let best = fits
        .into_iter()
        .filter_map(Result::ok)
        .min_by(|a, b| a.chi2.total_cmp(&b.chi2))
        .ok_or_else(|| CalibrationError::NotConverged {
            iterations: 0,
            reason: format!(
                "none of the {} starts converged (the first: {})",
                outcomes.len(),
                outcomes[0].as_ref().err().map_or("", String::as_str)
            ),
        })?;
    let reached_best = outcomes
        .iter()
        .filter(|o| o.as_ref().is_ok_and(|c| c - best.chi2 < SAME_MINIMUM))
        .count();
    Ok(Multistart {
        best,
        starts: outcomes.len(),
        outcomes,
        reached_best,
    })
}

/// [`fit`] from `theta` (in the log-bounds); `initial` reports `params`' values.
fn fit_from(
    params: &Params,
    file: &CalibrationFile,
    options: &FitOptions,
    mut theta: Vec<f64>,
) -> Result<Fit, Error> {
    let p = file.fit.len();
    let n_data: usize = file.experiments.iter().map(Experiment::len).sum();
    if n_data <= p {
        return Err(CalibrationError::NotConverged {
            iterations: 0,
            reason: format!("{n_data} measured values cannot determine {p} parameters"),
        }
        .into());
    }
    // start from a column's own scale where no σ is given: 1% of its range
    let mut sigma: Vec<Vec<f64>> = file
        .experiments
        .iter()
        .map(|e| {
            e.series
                .iter()
                .map(|s| {
                    s.sigma.unwrap_or_else(|| {
                        let (lo, hi) = s
                            .values
                            .iter()
                            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                                (l.min(*v), h.max(*v))
                            });
                        ((hi - lo) * 1e-2).max(f64::MIN_POSITIVE)
                    })
                })
                .collect()
        })
        .collect();
    let estimated = file
        .experiments
        .iter()
        .any(|e| e.series.iter().any(|s| s.sigma.is_none()));
    let mut gradient_start = None;
    let mut first_start = None;
    let mut total_iterations = 0;
    let mut rounds = 0;
    let (theta_opt, e) = loop {
        let (t, e, it) =
            levenberg_marquardt(params, file, &sigma, theta, options, &mut gradient_start)?;
        total_iterations += it;
        first_start = first_start.or(gradient_start);
        theta = t;
        if !estimated {
            break (theta, e);
        }
        // re-estimate σ of the columns without one from their residuals
        let mut change: f64 = 0.0;
        let mut at = 0;
        for (ex, sig) in file.experiments.iter().zip(sigma.iter_mut()) {
            for (series, s) in ex.series.iter().zip(sig.iter_mut()) {
                let n = series.values.len();
                if series.sigma.is_none() {
                    let ss: f64 = e.r[at..at + n].iter().map(|r| (r * *s).powi(2)).sum();
                    let next = (ss / n as f64 * n_data as f64 / (n_data - p) as f64)
                        .sqrt()
                        .max(f64::MIN_POSITIVE);
                    change = change.max((next / *s - 1.0).abs());
                    *s = next;
                }
                at += n;
            }
        }
        rounds += 1;
        if change < 1e-3 {
            // one more fit at the final weights, so that the optimum is theirs
            gradient_start = None;
            let (t, e, it) =
                levenberg_marquardt(params, file, &sigma, theta, options, &mut gradient_start)?;
            total_iterations += it;
            break (t, e);
        }
        if rounds >= options.max_sigma_rounds {
            return Err(CalibrationError::NotConverged {
                iterations: total_iterations,
                reason: format!(
                    "the σ of the columns without one still changed by {:.1e} after {rounds} rounds",
                    change
                ),
            }
            .into());
        }
        gradient_start = None;
    };
    let (a, g) = normal_equations(&e, p);
    // a direction of the fitted set the data do not change has no interval, however the
    // round-off of JᵀJ lets its Cholesky factor pass
    let jm = nalgebra::DMatrix::from_row_slice(e.r.len(), p, &e.j);
    let (singular, directions) = crate::calibration::identifiability::right_singular(&jm);
    let collinearity = (p > 1).then(|| {
        let mut unit = jm.clone();
        for mut c in unit.column_iter_mut() {
            let n = c.norm();
            if n > 0.0 {
                c /= n;
            }
        }
        let (s, _) = crate::calibration::identifiability::right_singular(&unit);
        crate::calibration::identifiability::gamma_of(s.last().copied().unwrap_or(0.0))
    });
    let top = singular.first().copied().unwrap_or(0.0);
    let null_directions: Vec<Vec<f64>> = singular
        .iter()
        .zip(directions)
        .filter(|(s, _)| {
            s.partial_cmp(&&(NULL_THRESHOLD * top)) != Some(std::cmp::Ordering::Greater)
        })
        .map(|(_, v)| v)
        .collect();
    let covariance = a
        .clone()
        .cholesky()
        .filter(|_| null_directions.is_empty())
        .map(|c| {
            let inv = c.inverse();
            (0..p)
                .map(|i| (0..p).map(|j| inv[(i, j)]).collect())
                .collect()
        });
    let fitted = with_theta(params, &file.fit, &theta_opt).expect("the optimum was evaluated");
    let estimate: Vec<f64> = file.fit.iter().map(|id| fitted.get(*id)).collect();
    let at_bound = estimate
        .iter()
        .zip(&file.bounds)
        .map(|(v, (lo, hi))| (v / lo - 1.0).abs() < 1e-9 || (v / hi - 1.0).abs() < 1e-9)
        .collect();
    let mut weights = Vec::new();
    let mut predictions = Vec::new();
    let mut at = 0;
    for (i, ((ex, sig), model)) in file
        .experiments
        .iter()
        .zip(&sigma)
        .zip(&e.model)
        .enumerate()
    {
        let mut columns = Vec::new();
        for ((series, s), y) in ex.series.iter().zip(sig).zip(model) {
            let n = series.values.len();
            let rms =
                (e.r[at..at + n].iter().map(|r| (r * s).powi(2)).sum::<f64>() / n as f64).sqrt();
            weights.push(ColumnWeight {
                experiment: i,
                observable: series.observable,
                sigma: *s,
                estimated: series.sigma.is_none(),
                rms,
            });
            columns.push((series.observable, series.values.clone(), y.clone()));
            at += n;
        }
        predictions.push(Prediction {
            name: ex.name.clone(),
            t: ex.t.clone(),
            columns,
        });
    }
    Ok(Fit {
        params: file.fit.clone(),
        initial: file.fit.iter().map(|id| params.get(*id)).collect(),
        estimate,
        bounds: file.bounds.clone(),
        at_bound,
        fitted,
        chi2: chi2(&e.r),
        n_data,
        dof: n_data - p,
        covariance,
        sigma_estimated: estimated,
        weights,
        gradient: (first_start.unwrap_or(f64::NAN), g.amax()),
        singular_values: singular,
        null_directions,
        collinearity,
        iterations: total_iterations,
        predictions,
    })
}
