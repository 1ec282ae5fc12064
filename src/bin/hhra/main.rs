//! The `hhra` command line. It parses arguments, calls the library once per command,
//! writes the files with the library's writers and prints; every number comes from the
//! library. One file per subcommand (`simulate`, `sensitivity` with `second-order`,
//! `figures`, `review`, `global`, `frequency`, `calibrate`), the arguments they share in `common`.
//!
//! Output files go where `--out` says; missing parent directories are created.

mod calibrate;
mod common;
mod figures;
mod frequency;
mod global;
mod review;
mod sensitivity;
mod simulate;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use hhra::params::Params;

use crate::calibrate::*;
use crate::figures::*;
use crate::frequency::*;
use crate::global::*;
use crate::review::*;
use crate::sensitivity::*;
use crate::simulate::*;

#[derive(Parser)]
#[command(
    name = "hhra",
    version,
    about = "Valve-controlled helical hydraulic rotary actuator: model and sensitivities (Zhang et al.)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Step response of one condition (or all nine of Table 2) to CSV, with its metrics.
    Simulate(SimulateArgs),
    /// First-order sensitivities of all 23 parameters (eqs. 20-23): indices.csv, dphi2_N.csv
    /// and the ranking per condition.
    Sensitivity(SensitivityArgs),
    /// Every figure of the paper (SVG and PNG) for a parameter set, over Table 2.
    Figures {
        /// Parameter file on top of the paper's set.
        #[arg(long)]
        params: Option<PathBuf>,
        /// Output directory; created (with its parents) if missing.
        #[arg(long, default_value = "report/figures")]
        out: PathBuf,
        /// Measured step response to overlay on Fig. 10b, as N=FILE.csv (`t_s,phi2_rad`);
        /// repeatable.
        #[arg(long, value_name = "N=FILE")]
        measured: Vec<String>,
        /// Skip the second-order figures (their Hessians take about 2 s per condition).
        #[arg(long)]
        first_order_only: bool,
    },
    /// Second-order sensitivities of all 276 parameter pairs: interactions_N.csv,
    /// indices2.csv, verify_N.csv (re-simulations at ±10% and ±20%) and hessian_check.csv
    /// (per condition, whether the columns' two estimates of μ agree).
    SecondOrder(SensitivityArgs),
    /// Design review: tolerances and requirements of a review file (data/reviews/paper.toml)
    /// against the step responses (or those to `--command` and `--load-profile`):
    /// metric_sensitivities.csv, tolerance.csv (bands, Monte Carlo, worst cases, verdicts,
    /// yields), band_N.csv and contributions.csv.
    Review(Box<ReviewArgs>),
    /// Global sensitivity over the review file's tolerance box: Sobol indices (first-order
    /// and total, with groups) of φ2 at every output time and of every review metric, and
    /// DGSM with its bound: sobol_N.csv, sobol_metrics.csv, dgsm_N.csv. `--shard K/N`
    /// computes one slice into a raw file; `hhra global merge DIR...` joins them.
    Global(GlobalArgs),
    /// Frequency response of the nonlinear model under sines, with the linearized model
    /// beside: frequency.csv (gain, phase, distortion) and bandwidth.csv (bandwidth, −3 dB
    /// and −90° frequencies, peak, and their relative sensitivities to all 23 parameters).
    /// With `--review`, `--shard K/N` solves one slice of its Monte Carlo into a raw file;
    /// `hhra frequency merge DIR...` joins them.
    Frequency(Box<FrequencyArgs>),
    /// Calibration to measured responses: the file's parameters fitted by weighted least
    /// squares (Levenberg–Marquardt, exact sensitivities) to its experiments, with their
    /// covariance and Wald intervals: fit.csv, correlation.csv, residuals.csv, weights.csv,
    /// fit_summary.csv, starts.csv and fitted.toml. `hhra calibrate synthesize` writes
    /// synthetic rig data with a known truth.
    Calibrate(CalibrateArgs),
    /// Prints the full parameter set (the paper's, or a file's on top of it) as TOML.
    Params {
        /// Parameter file on top of the paper's set.
        #[arg(long)]
        params: Option<PathBuf>,
        /// Print a CSV table (with the paper's values beside) instead of TOML.
        #[arg(long)]
        csv: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Simulate(args) => simulate(args),
        Command::Sensitivity(args) => sensitivity(args),
        Command::SecondOrder(args) => second_order(args),
        Command::Review(args) => review(args),
        Command::Global(args) => global(args),
        Command::Frequency(args) => frequency(args),
        Command::Calibrate(args) => calibrate(args),
        Command::Figures {
            params,
            out,
            measured,
            first_order_only,
        } => figures(params.as_deref(), out, measured, !first_order_only),
        Command::Params { params, csv } => params
            .as_ref()
            .map_or(Ok(Params::paper()), Params::load)
            .map(|p| {
                if *csv {
                    print!("{}", hhra::io::params_csv(&p))
                } else {
                    print!("{}", p.to_toml_string())
                }
            })
            .map_err(|e| e.to_string()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
