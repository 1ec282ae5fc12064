//! # hhra: the valve-controlled helical hydraulic rotary actuator
//!
//! A workbench for the model and the parameter sensitivities of Zhang et al., *Modeling and
//! Parameter Sensitivity Analysis of Valve-Controlled Helical Hydraulic Rotary Actuator
//! System*. Where the paper's print is ambiguous, the study's MODEL.md stands (see
//! [`model`]).
//!
//! ## A step response in five lines
//!
//! ```
//! use hhra::prelude::*;
//! use hhra::metrics::StepMetrics;
//!
//! let condition = Condition::table2(9)?; // Table 2: 135° step against 200 N·m
//! let model = Model::new(&Params::paper(), &condition, OrificeLaw::SignedRoot)?;
//! let sol = solve(&model, &model.initial_state(), &condition.output_times(),
//!                 Method::Dopri5, &SolveOptions::with_rtol(1e-8))?;
//! assert_eq!(sol.t.len(), 301); // the paper's 1 kHz grid over 0.3 s
//! // the metrics as the review reads them (one definition, refined between the points)
//! let m = StepMetrics::of(&model, &condition, Method::Dopri5, &SolveOptions::with_rtol(1e-8))?;
//! assert!((m.rise_time_s - 0.1188).abs() < 1e-3);
//! # Ok::<(), hhra::Error>(())
//! ```
//!
//! ## Your own actuator
//!
//! A parameter file (TOML, Table 1's units, degrees for angles) gives only what differs
//! from the paper; every value is checked and a refusal names the key, the value, the
//! allowed range and the line:
//!
//! ```
//! use hhra::params::{Params, ParamId};
//! let p = Params::from_toml_str("S1 = 0.125\nd1 = 0.070\n")?;
//! assert_eq!(p.get(ParamId::S1), 0.125);
//! let err = Params::from_toml_str("S1 = 0.125\nd1 = -0.07\n").unwrap_err();
//! assert_eq!(err.to_string(), "line 2: `d1` = -0.07 is out of range: allowed (0, ∞) m");
//! # Ok::<(), hhra::error::ParamError>(())
//! ```
//!
//! ## The pieces
//! The library computes every result; the `hhra` CLI and `cargo xtask` only present them.
//! - [`params`]: α1..α23 of Table 1 and the auxiliary values, files, validation.
//! - [`condition`]: Table 2's nine conditions and users' own.
//! - [`command`]: the command u(t) of a condition (the paper's step, ramps, sines, chirps,
//!   sampled profiles) and the inputs it gives eq. (19).
//! - [`scalar`]: the number types everything runs on (`f64` and num-dual numbers).
//! - [`model`]: eq. (19), written once, generic over num-dual numbers; the orifice laws.
//!   It knows nothing of the solvers.
//! - [`solver`]: RK4 (fixed step), DOPRI5 and DOP853 (adaptive, dense output), SDIRK4
//!   (L-stable, sparse Newton with `faer`) and Auto (DOPRI5, then SDIRK4 where stiff), behind
//!   one [`solver::solve`]; the model as an ODE system.
//! - [`sensitivity`]: first-order trajectory sensitivities and the index I_E (eqs. 20-23),
//!   by several methods, and the second order (the Hessian of the trajectory).
//! - [`study`]: the paper's whole study for one parameter set, computed once for the
//!   figures, the tables, the notebooks and the report.
//! - [`metrics`]: rise time, overshoot, settling, final error, peak pressures, and the rise
//!   time's first-order sensitivity.
//! - [`stats`]: the statistics every analysis shares (summaries, percentiles, Wilson's
//!   interval, first-order variance propagation).
//! - [`verdict`]: the one rule that judges a requirement from its evidence.
//! - [`tolerance`]: the tolerance box (each parameter's band and distribution, `[tolerances]`).
//! - [`sampling`]: the Monte Carlo settings (`[monte-carlo]`), the draws, the batched sample
//!   solves; [`sampling::Spread`] is what every sampled analysis takes.
//! - [`shard`]: the slices a sampled run splits into and their raw files, which merge into
//!   bitwise the single run.
//! - [`review`]: the step review against `[requirements]`: bands, worst cases, verdicts.
//! - [`global`]: Sobol indices and DGSM of φ2 over time and of the review's metrics,
//!   over the tolerance box (`[global]`); shardable.
//! - [`frequency`]: sine responses, bandwidth and peak, and their review (`[frequency]`).
//! - [`calibration`]: the parameters no drawing gives, fitted to recorded responses
//!   (Levenberg–Marquardt on the exact sensitivities), with their covariance and intervals.
//! - [`calibrated`]: a review's calibrated block (`[calibration] from`): the estimates and
//!   their covariance, carried into every propagation.
//! - [`review_file`]: the review file, which composes the sections above; review, global
//!   and frequency never import one another.
//! - [`paper`]: the paper's printed numbers that hhra is checked against.
//! - [`plot`] (feature `plot`): every figure of the paper.
//! - [`tables`]: plain-text tables for terminals and notebooks.
//! - [`io`]: one CSV writer per file the CLI and the xtask write;
//!   [`format`](mod@format): how they write numbers and text.
//! - [`error`]: the typed errors, each naming the field, the value and what was allowed.
pub mod calibrated;
pub mod calibration;
pub mod command;
pub mod condition;
pub mod error;
pub mod format;
pub mod frequency;
pub mod global;
pub mod io;
pub mod metrics;
pub mod model;
pub mod paper;
pub mod params;
#[cfg(feature = "plot")]
pub mod plot;
pub mod review;
pub mod review_file;
pub mod sampling;
pub mod scalar;
mod section;
pub mod sensitivity;
pub mod shard;
pub mod solver;
pub mod stats;
pub mod study;
pub mod tables;
pub mod tolerance;
pub mod verdict;

pub use error::Error;
pub use review_file::ReviewFile;

/// hhra's version.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The names most programs need.
pub mod prelude {
    pub use crate::condition::Condition;
    pub use crate::error::Error;
    pub use crate::model::{Model, OrificeLaw};
    pub use crate::params::{ParamId, Params};
    pub use crate::solver::{Method, Solution, SolveOptions, solve};
}
