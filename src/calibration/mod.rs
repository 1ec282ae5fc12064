//! Calibration: the parameters no drawing gives (valve gain, bulk modulus, friction,
//! leakage), estimated from responses recorded on the rig.
//!
//! - [`file`](mod@file): the calibration file (TOML: what to fit, the bounds, the
//!   experiments and the validation experiments) and its data files (CSV: `t_s` and any of
//!   `phi2_rad`, `p1_pa`, `p2_pa`, `xv_m`), every refusal with its file, line and what to do.
//! - [`fit`](mod@fit): weighted least squares in log-parameters by Levenberg–Marquardt with
//!   the Jacobian from the exact trajectory sensitivities (eq. 20b) at the sample times; at
//!   the optimum χ², its degrees of freedom, the covariance (JᵀWJ)⁻¹, the correlations and
//!   the Wald intervals.
//! - [`identifiability`]: what the data can tell apart, over all 23 parameters: the
//!   singular values and directions of the scaled sensitivity matrix, the exact null
//!   directions, Brun et al.'s collinearity index of parameter subsets.
//! - [`profile`]: profile likelihoods, each fitted parameter held on a grid with the
//!   others re-optimised, and the interval where Δχ² < 3.84, or the side where it does
//!   not close.
//! - [`validation`]: the `[[validation]]` experiments predicted with the estimates and a
//!   first-order ±2σ band from their covariance; the normalised residual RMS.
//! - [`diagnostics`]: whether the residuals are noise: their autocorrelation against the
//!   95% band of white noise, and the Ljung–Box test.
//! - [`run`]: the whole calibration as `hhra calibrate` and the report run it (fit,
//!   profiles, identifiability, whiteness, validation) and every file it writes.
//! - [`synthetic`]: rig data synthesised from a known parameter set with noise, for the
//!   tests and the example.
//! - [`csv`]: the files of `hhra calibrate` (`fit.csv`, `correlation.csv`,
//!   `residuals.csv`).

pub mod csv;
pub mod diagnostics;
pub mod file;
pub mod fit;
pub mod identifiability;
pub mod profile;
pub mod run;
pub mod synthetic;
pub mod validation;

pub use file::{CalibrationFile, Experiment, Observable, Series};
pub use fit::{Fit, FitOptions, JacobianSource, Multistart, fit, fit_multistart};
pub use identifiability::Identifiability;
pub use run::{Calibration, RunOptions};
