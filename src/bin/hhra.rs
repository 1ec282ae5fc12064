//! The `hhra` command line. It parses arguments, calls the library once per command
//! (`simulate`, `sensitivity`, `second-order`, `figures`, `params`), writes the files with
//! [`hhra::io`]'s writers and prints; every number comes from the library.
//!
//! Output files go where `--out` says; missing parent directories are created.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};
use hhra::condition::Condition;
use hhra::error::ConditionError;
use hhra::io::{METRICS_HEADER, metrics_row, with_file, write_simulation_csv};
use hhra::metrics::StepMetrics;
use hhra::model::{Model, OrificeLaw};
use hhra::params::Params;
use hhra::solver::{Method, SolveOptions, solve};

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
    Review(ReviewArgs),
    /// Global sensitivity over the review file's tolerance box: Sobol indices (first-order
    /// and total, with groups) of φ2 at every output time and of every review metric, and
    /// DGSM with its bound: sobol_N.csv, sobol_metrics.csv, dgsm_N.csv. `--shard K/N`
    /// computes one slice into a raw file; `hhra global merge DIR...` joins them.
    Global(GlobalArgs),
    /// Frequency response of the nonlinear model under sines, with the linearized model
    /// beside: frequency.csv (gain, phase, distortion) and bandwidth.csv (bandwidth, −3 dB
    /// and −90° frequencies, peak, and their relative sensitivities to all 23 parameters).
    Frequency(FrequencyArgs),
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

#[derive(Args)]
struct ReviewArgs {
    /// Parameter file (TOML, Table 1's units) on top of the paper's set.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Review file: tolerances, requirements, Monte Carlo settings.
    #[arg(long)]
    review: PathBuf,
    /// Parameter file of a baseline design to compare with: reviewed with the same review
    /// file into DIR/baseline/, and DIR/comparison.csv beside.
    #[arg(long)]
    baseline: Option<PathBuf>,
    /// Table 2 condition 1..9, or `all`.
    #[arg(long)]
    condition: String,
    /// Reviewed under this command or load profile instead of the step (the metrics a
    /// command has not are flagged `not_applicable`; a sine's review is `hhra frequency
    /// --review`'s).
    #[command(flatten)]
    inputs: InputArgs,
    /// Monte Carlo samples per condition [default: the review file's].
    #[arg(long)]
    samples: Option<usize>,
    /// Horizon T of the responses in s [default: the review file's `horizon_s`, else 0.3].
    #[arg(long)]
    horizon: Option<f64>,
    /// Relative tolerance of the solves [default: 1e-8].
    #[arg(long)]
    rtol: Option<f64>,
    /// Output directory; created (with its parents) if missing.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
struct GlobalArgs {
    #[command(subcommand)]
    merge: Option<GlobalCommand>,
    /// Parameter file (TOML, Table 1's units) on top of the paper's set.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Review file: the tolerances (the inputs) and the `[global]` settings.
    #[arg(long, required = true)]
    review: Option<PathBuf>,
    /// Table 2 condition 1..9, or `all`.
    #[arg(long, required = true)]
    condition: Option<String>,
    /// Base samples N of the Saltelli design, a power of two [default: the review file's].
    #[arg(long)]
    samples: Option<usize>,
    /// DGSM points [default: the review file's].
    #[arg(long)]
    dgsm_samples: Option<usize>,
    /// Seed of the scramble and the bootstrap [default: the review file's].
    #[arg(long)]
    seed: Option<u64>,
    /// Horizon T of the responses in s [default: the review file's `horizon_s`, else 0.3].
    #[arg(long)]
    horizon: Option<f64>,
    /// Compute slice K of N of each condition's run into DIR/global_raw_C_KofN.bin, for
    /// `hhra global merge`.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Output directory; created (with its parents) if missing.
    #[arg(long, required = true)]
    out: Option<PathBuf>,
}

#[derive(Args)]
struct FrequencyArgs {
    /// Parameter file (TOML, Table 1's units) on top of the paper's set.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Review file: its tolerances and `[frequency]` section (the sine, the grid, the
    /// limits on bandwidth_hz, phase_90_hz and peak_gain_db, the Monte Carlo samples)
    /// judge the design: frequency_review.csv, frequency_contributions.csv,
    /// frequency_band.csv, and the band in the Bode plot.
    #[arg(long, conflicts_with_all = ["amplitude_deg", "offset_deg", "load_nm", "freqs"])]
    review: Option<PathBuf>,
    /// Sine amplitude in degrees [default: 2].
    #[arg(long, allow_negative_numbers = true)]
    amplitude_deg: Option<f64>,
    /// Offset the sine swings about, in degrees [default: 45].
    #[arg(long, allow_negative_numbers = true)]
    offset_deg: Option<f64>,
    /// Load torque in N·m [default: 0].
    #[arg(long, allow_negative_numbers = true)]
    load_nm: Option<f64>,
    /// Frequencies: `LO:HI:N` (N log-spaced from LO to HI Hz) or a list `F1,F2,…`
    /// [default: 0.5:200:40].
    #[arg(long)]
    freqs: Option<String>,
    /// The transient in s simulated before a frequency's first measured period (the first
    /// horizon is this plus three periods, doubled until the response settles) [default:
    /// 0.3, the step response's horizon].
    #[arg(long)]
    horizon: Option<f64>,
    /// Relative tolerance of the solves.
    #[arg(long, default_value_t = 1e-9)]
    rtol: f64,
    /// Orifice law of the valve.
    #[arg(long, value_enum, default_value = "signed-root")]
    law: LawArg,
    /// Output directory; created (with its parents) if missing.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Subcommand)]
enum GlobalCommand {
    /// Joins the raw files of `hhra global --shard` (every shard of each condition) into
    /// the single run's result, bitwise, and writes its CSV files and figures.
    Merge {
        /// Directories holding the shards' global_raw_*.bin files.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory; created (with its parents) if missing.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum MethodArg {
    Rk4,
    Dopri5,
    Dop853,
    Sdirk4,
    Auto,
}

#[derive(Clone, Copy, ValueEnum)]
enum LawArg {
    SignedRoot,
    Regularized,
}

/// The inputs instead of Table 2's step at a constant load.
#[derive(Args)]
struct InputArgs {
    /// Command u(t) instead of the step: `ramp:rate_deg_s=R` (to the step's amplitude),
    /// `sine:amp_deg=A,freq_hz=F,offset_deg=O`,
    /// `chirp:amp_deg=A,f0_hz=F0,f1_hz=F1,offset_deg=O[,duration_s=D]` or a `t_s,u_rad`
    /// CSV file (interpolated linearly) [default: step].
    #[arg(long, value_name = "SPEC|FILE")]
    command: Option<String>,
    /// Load torque T_l(t) from a `t_s,t_l_nm` CSV file (interpolated linearly, held
    /// outside its rows) instead of the condition's constant load.
    #[arg(long, value_name = "FILE")]
    load_profile: Option<PathBuf>,
}

/// A parsed [`InputArgs`].
struct Inputs {
    command: Option<hhra::command::Command>,
    load: Option<std::sync::Arc<hhra::command::Profile>>,
}

impl InputArgs {
    /// The command (a chirp's duration defaulting to `horizon`) and the load profile.
    fn parse(&self, horizon: f64) -> Result<Inputs, String> {
        let command = self
            .command
            .as_deref()
            .map(|spec| hhra::command::Command::parse(spec, horizon))
            .transpose()
            .map_err(|e| format!("--command: {e}"))?;
        let load = self
            .load_profile
            .as_deref()
            .map(|p| {
                hhra::command::Profile::load_with(p, hhra::command::Profile::LOAD_HEADER)
                    .map(std::sync::Arc::new)
            })
            .transpose()
            .map_err(|e| format!("--load-profile: {e}"))?;
        Ok(Inputs { command, load })
    }
}

impl Inputs {
    /// `c` under these inputs.
    fn apply(&self, c: Condition) -> Result<Condition, String> {
        let c = match &self.command {
            Some(command) => c
                .with_command(command.clone())
                .map_err(|e| format!("--command: {e}"))?,
            None => c,
        };
        match &self.load {
            Some(p) => c
                .with_load_profile(p.clone())
                .map_err(|e| format!("--load-profile: {e}")),
            None => Ok(c),
        }
    }
}

/// What every analysis command shares: parameters, conditions, method, grid.
#[derive(Args)]
struct Common {
    /// Parameter file (TOML, Table 1's units) on top of the paper's set.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Table 2 condition 1..9, or `all`.
    #[arg(long, conflicts_with_all = ["amplitude_deg", "load_nm"])]
    condition: Option<String>,
    /// Step amplitude in degrees (a user condition).
    #[arg(long, requires = "load_nm", allow_negative_numbers = true)]
    amplitude_deg: Option<f64>,
    /// Load torque in N·m (a user condition).
    #[arg(long, requires = "amplitude_deg", allow_negative_numbers = true)]
    load_nm: Option<f64>,
    #[command(flatten)]
    inputs: InputArgs,
    /// Integration method [default: dop853 for sensitivity and second-order, dopri5 otherwise].
    #[arg(long, value_enum)]
    method: Option<MethodArg>,
    /// Relative tolerance of the adaptive methods [default: 1e-8; 3e-9 for second-order].
    #[arg(long)]
    rtol: Option<f64>,
    /// Fixed step of RK4 in s.
    #[arg(long, default_value_t = Method::RK4_DEFAULT_STEP)]
    rk4_step: f64,
    /// Output interval in s (default 1 ms, the paper's 1 kHz encoder rate).
    #[arg(long, default_value_t = Condition::OUTPUT_DT)]
    dt: f64,
    /// Horizon in s.
    #[arg(long, default_value_t = Condition::HORIZON)]
    horizon: f64,
    /// Orifice law of the valve.
    #[arg(long, value_enum, default_value = "signed-root")]
    law: LawArg,
}

#[derive(Args)]
struct SimulateArgs {
    #[command(flatten)]
    common: Common,
    /// Output CSV (a directory with `--condition all`); missing directories are created.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args)]
struct SensitivityArgs {
    #[command(flatten)]
    common: Common,
    /// Relative perturbation δα/α for δx and I_E (eq. 22).
    #[arg(long, default_value_t = 0.1)]
    perturbation: f64,
    /// Let only the state steer the step size (default: state and sensitivities). Faster,
    /// but those steps need not be stable for the sensitivities: for comparisons only.
    #[arg(long)]
    states_only_error_control: bool,
    /// Output directory; created (with its parents) if missing.
    #[arg(long)]
    out: PathBuf,
}

impl SensitivityArgs {
    /// The sensitivity options asked for, with `rtol` and `method` unless --rtol and
    /// --method were given.
    fn options(&self, rtol: f64, method: Method) -> hhra::sensitivity::SensitivityOptions {
        use hhra::sensitivity::{ErrorControl, SensitivityOptions};
        SensitivityOptions {
            method: self.common.method(method),
            solve: SolveOptions::with_rtol(self.common.rtol.unwrap_or(rtol)),
            perturbation: self.perturbation,
            error_control: if self.states_only_error_control {
                ErrorControl::StatesOnly
            } else {
                ErrorControl::Full
            },
            ..SensitivityOptions::default()
        }
    }
}

impl Common {
    fn params(&self) -> Result<Params, hhra::Error> {
        match &self.params {
            Some(path) => Params::load(path),
            None => Ok(Params::paper()),
        }
    }

    /// The conditions asked for, and whether they are "all".
    fn conditions(&self) -> Result<(Vec<Condition>, bool), String> {
        let inputs = self.inputs.parse(self.horizon)?;
        let grid = |c: Condition| {
            let c = c.with_grid(self.horizon, self.dt).map_err(|e| {
                let flag = match &e {
                    ConditionError::OutOfRange {
                        field: "horizon_s", ..
                    } => "--horizon",
                    _ => "--dt",
                };
                format!("{flag}: {e}")
            })?;
            inputs.apply(c)
        };
        match (&self.condition, self.amplitude_deg, self.load_nm) {
            (Some(s), _, _) if s == "all" => Ok((
                Condition::all()
                    .into_iter()
                    .map(grid)
                    .collect::<Result<_, _>>()?,
                true,
            )),
            (Some(s), _, _) => {
                let n: usize = s
                    .parse()
                    .map_err(|_| format!("--condition takes 1..9 or `all`, not `{s}`"))?;
                Ok((
                    vec![grid(Condition::table2(n).map_err(|e| e.to_string())?)?],
                    false,
                ))
            }
            (None, Some(a), Some(l)) => Ok((
                vec![grid(Condition::new(a, l).map_err(|e| e.to_string())?)?],
                false,
            )),
            _ => Err("give --condition N|all, or --amplitude-deg and --load-nm".into()),
        }
    }

    /// The method asked for, or the command's `default`.
    fn method(&self, default: Method) -> Method {
        match self.method {
            None => default,
            Some(MethodArg::Rk4) => Method::Rk4 {
                step: self.rk4_step,
            },
            Some(MethodArg::Dopri5) => Method::Dopri5,
            Some(MethodArg::Dop853) => Method::Dop853,
            Some(MethodArg::Sdirk4) => Method::Sdirk4,
            Some(MethodArg::Auto) => Method::Auto,
        }
    }

    /// The model of `params` under each condition (validating both).
    fn models(&self, params: &Params, conditions: &[Condition]) -> Result<Vec<Model>, String> {
        conditions
            .iter()
            .map(|c| Model::new(params, c, self.law()))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| e.to_string())
    }

    fn law(&self) -> OrificeLaw {
        match self.law {
            LawArg::SignedRoot => OrificeLaw::SignedRoot,
            LawArg::Regularized => OrificeLaw::Regularized,
        }
    }
}

fn simulate(args: &SimulateArgs) -> Result<(), String> {
    let common = &args.common;
    let params = common.params().map_err(|e| e.to_string())?;
    let (conditions, all) = common.conditions()?;
    let options = SolveOptions::with_rtol(common.rtol.unwrap_or(1e-8));
    let models = common.models(&params, &conditions)?;
    let steps = conditions.iter().all(Condition::is_step_at_constant_load);
    if steps {
        println!(
            "{:>9} {:>9} {:>9} {:>11} {:>10} {:>11} {:>12} {:>8} {:>9}",
            "condition",
            "u [deg]",
            "T_l [N·m]",
            "rise [ms]",
            "overshoot",
            "settle [ms]",
            "final err",
            "steps",
            "RHS evals"
        );
    }
    let mut metrics_csv = vec![METRICS_HEADER.to_string()];
    for (c, model) in conditions.iter().zip(&models) {
        let sol = solve(
            model,
            &model.initial_state(),
            &c.output_times(),
            common.method(Method::Dopri5),
            &options,
        )
        .map_err(|e| format!("{}: {e}", c.label()))?;
        if let Some(out) = &args.out {
            let path = if all {
                out.join(format!("sim_{}.csv", c.id()))
            } else {
                out.clone()
            };
            with_file(&path, |w| write_simulation_csv(w, &sol)).map_err(|e| e.to_string())?;
        }
        if !c.is_step_at_constant_load() {
            // step metrics would be read against a step (and a load) that is not there:
            // the tracking error instead
            let error: Vec<f64> = sol
                .t
                .iter()
                .zip(sol.component(0))
                .map(|(&t, phi)| model.input(t) - phi)
                .collect();
            let worst = error.iter().fold(0.0_f64, |m, e| m.max(e.abs()));
            println!(
                "{}: max |u − φ2| = {:.4}° , u − φ2 at the horizon = {:.4}° ({} steps, {} RHS evaluations)",
                c.label(),
                worst.to_degrees(),
                error.last().copied().unwrap_or(f64::NAN).to_degrees(),
                sol.stats.steps,
                sol.stats.rhs_evals
            );
            continue;
        }
        let m = StepMetrics::of(model, c, common.method(Method::Dopri5), &options)
            .map_err(|e| format!("{}: {e}", c.label()))?;
        println!(
            "{:>9} {:>9} {:>9} {:>11.4} {:>9.3}% {:>11.2} {:>9.2e}° {:>8} {:>9}",
            c.id(),
            c.amplitude_deg,
            c.load_nm,
            m.rise_time_s * 1e3,
            m.overshoot_pct,
            m.settling_time_s * 1e3,
            m.final_error_deg,
            sol.stats.steps,
            sol.stats.rhs_evals
        );
        metrics_csv.push(metrics_row(&c.id(), c.amplitude_deg, c.load_nm, &m));
    }
    if let (Some(out), true, true) = (&args.out, all, steps) {
        let path: &Path = out;
        with_file(&path.join("metrics.csv"), |w| {
            use std::io::Write;
            for line in &metrics_csv {
                writeln!(w, "{line}")?;
            }
            Ok(())
        })
        .map_err(|e| e.to_string())?;
        println!(
            "wrote {} (sim_1.csv … sim_9.csv, metrics.csv)",
            out.display()
        );
    } else if let Some(out) = &args.out {
        println!("wrote {}", out.display());
    }
    Ok(())
}

fn sensitivity(args: &SensitivityArgs) -> Result<(), String> {
    use hhra::io::{
        INDICES_HEADER, RISE_TIME_HEADER, indices_rows, rise_time_rows, write_dphi2_csv,
        write_lines,
    };
    use hhra::params::ParamId;
    use hhra::sensitivity::first_order;
    let common = &args.common;
    let params = common.params().map_err(|e| e.to_string())?;
    let (conditions, _) = common.conditions()?;
    let options = args.options(1e-8, Method::Dop853);
    let models = common.models(&params, &conditions)?;
    let mut rows = vec![INDICES_HEADER.to_string()];
    let mut rise = vec![RISE_TIME_HEADER.to_string()];
    for (i, (c, model)) in conditions.iter().zip(&models).enumerate() {
        eprintln!("[{}/{}] {} …", i + 1, conditions.len(), c.label());
        let s = first_order(model, &ParamId::ALL, &c.output_times(), &options)
            .map_err(|e| format!("{}: {e}", c.label()))?;
        println!(
            "\n{} — I_E for a {}% change ({} steps, {} RHS evaluations)",
            c.label(),
            100.0 * args.perturbation,
            s.stats.steps,
            s.stats.rhs_evals
        );
        print!("{}", hhra::tables::ranking_table(&s));
        rows.extend(indices_rows(c, &s));
        let changes = hhra::metrics::rise_time_changes_of(model, c, &ParamId::ALL, &options)
            .map_err(|e| format!("{}: {e}", c.label()))?;
        rise.extend(rise_time_rows(c, &s.params, &changes));
        let path = args.out.join(format!("dphi2_{}.csv", c.id()));
        with_file(&path, |w| write_dphi2_csv(w, &s)).map_err(|e| e.to_string())?;
    }
    let path = args.out.join("indices.csv");
    write_lines(&path, &rows).map_err(|e| e.to_string())?;
    write_lines(&args.out.join("rise_time_sensitivity.csv"), &rise).map_err(|e| e.to_string())?;
    println!("\nwrote {} and dphi2_*.csv", path.display());
    Ok(())
}

fn figures(
    params: Option<&Path>,
    out: &Path,
    measured: &[String],
    with_second_order: bool,
) -> Result<(), String> {
    use hhra::plot::{MeasuredResponse, render_all};
    use hhra::sensitivity::SensitivityOptions;
    use hhra::sensitivity::second_order::SecondOrderOptions;
    use hhra::study::Study;
    let params = params
        .map_or(Ok(Params::paper()), Params::load)
        .map_err(|e| e.to_string())?;
    let measured = measured
        .iter()
        .map(|m| MeasuredResponse::from_spec(m))
        .collect::<Result<Vec<_>, _>>()?;
    let start = std::time::Instant::now();
    let second = SecondOrderOptions::default();
    let study = Study::run_with(
        &params,
        &Condition::all(),
        &SensitivityOptions::default(),
        with_second_order.then_some(&second),
        |i, c| eprintln!("[{}/9] {} …", i + 1, c.label()),
    )
    .map_err(|e| e.to_string())?;
    eprintln!(
        "study done in {:.2} s; drawing …",
        start.elapsed().as_secs_f64()
    );
    let stems = render_all(&study, out, &measured).map_err(|e| e.to_string())?;
    println!(
        "wrote {} figures (SVG and PNG) to {} in {:.2} s",
        stems.len(),
        out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

fn second_order(args: &SensitivityArgs) -> Result<(), String> {
    use hhra::io::{
        HESSIAN_CHECK_HEADER, VERIFY_SUMMARY_HEADER, hessian_check_row, indices2_header,
        indices2_rows, verify_summary_rows, write_lines, write_second_order_files,
    };
    use hhra::params::ParamId;
    use hhra::sensitivity::second_order::{
        ASYMMETRY_WARNING, SecondOrderOptions, second_order, verify,
    };
    let common = &args.common;
    let params = common.params().map_err(|e| e.to_string())?;
    let (conditions, _) = common.conditions()?;
    let first = args.options(3e-9, Method::Dop853);
    let models = common.models(&params, &conditions)?;
    let verified = hhra::study::VERIFIED_SECOND_ORDER;
    let mut indices = vec![indices2_header()];
    let mut summary = vec![VERIFY_SUMMARY_HEADER.to_string()];
    let mut hessian_check = vec![HESSIAN_CHECK_HEADER.to_string()];
    for (n, (c, model)) in conditions.iter().zip(&models).enumerate() {
        eprintln!(
            "[{}/{}] {}: Hessian columns …",
            n + 1,
            conditions.len(),
            c.label()
        );
        let options = SecondOrderOptions {
            first: first.clone(),
            step: SecondOrderOptions::step_for(c),
        };
        let so = second_order(model, &ParamId::ALL, &c.output_times(), &options)
            .map_err(|e| format!("{}: {e}", c.label()))?;
        hessian_check.push(hessian_check_row(c, &so));
        if so.asymmetry > ASYMMETRY_WARNING {
            eprintln!(
                "warning: {}: the Hessian columns' two estimates of μ disagree by {:.1e} of \
                 max|μ|; the response is not twice differentiable on the scale of the \
                 difference step here (see `SecondOrder::asymmetry`): treat μ and the \
                 second-order indices of this condition with care",
                c.label(),
                so.asymmetry
            );
        }
        indices.extend(indices2_rows(c, &so));
        let checks = verify(model, &so, &verified, &hhra::study::FRACTIONS, &first)
            .map_err(|e| format!("{}: {e}", c.label()))?;
        write_second_order_files(&args.out, c, &so, &checks).map_err(|e| e.to_string())?;
        summary.extend(verify_summary_rows(c, &checks));
        println!(
            "\n{} — strongest interactions I_ij = ∫|μ₁ δα_i δα_j| dt ({} Hessian steps in {} columns; columns agree to {:.1e})",
            c.label(),
            so.stats.steps,
            so.columns,
            so.asymmetry
        );
        for ((i, j), v) in so.ranked_interactions().into_iter().take(8) {
            println!(
                "  {:<9} × {:<9} {v:.3e} rad·s",
                ParamId::ALL[i].info().key,
                ParamId::ALL[j].info().key
            );
        }
        println!("  re-simulation vs prediction, ∫|error| dt [rad·s] (first → second order):");
        for ch in &checks {
            println!(
                "  {:<6} {:+4.0}%  {:.3e} → {:.3e}  (×{:.1})",
                ch.param.info().key,
                100.0 * ch.fraction,
                ch.integrated_error_first,
                ch.integrated_error_second,
                ch.integrated_error_first / ch.integrated_error_second
            );
        }
    }
    write_lines(&args.out.join("indices2.csv"), &indices).map_err(|e| e.to_string())?;
    write_lines(&args.out.join("verify_summary.csv"), &summary).map_err(|e| e.to_string())?;
    write_lines(&args.out.join("hessian_check.csv"), &hessian_check).map_err(|e| e.to_string())?;
    println!(
        "\nwrote interactions_*.csv, indices2.csv, verify_*.csv and hessian_check.csv to {}",
        args.out.display()
    );
    Ok(())
}

fn review(args: &ReviewArgs) -> Result<(), String> {
    use hhra::review::{Review, review_under};
    use hhra::sensitivity::SensitivityOptions;
    let params = args
        .params
        .as_ref()
        .map_or(Ok(Params::paper()), Params::load)
        .map_err(|e| e.to_string())?;
    let mut file = Review::load(&args.review, &params).map_err(|e| e.to_string())?;
    if let Some(n) = args.samples {
        file.set_samples(n).map_err(|e| format!("--samples: {e}"))?;
    }
    if let Some(h) = args.horizon {
        file.set_horizon(h).map_err(|e| format!("--horizon: {e}"))?;
    }
    let inputs = args.inputs.parse(file.horizon_s)?;
    let conditions = condition_numbers(&args.condition)?
        .into_iter()
        .map(|n| inputs.apply(file.condition(n).map_err(|e| e.to_string())?))
        .collect::<Result<Vec<_>, _>>()?;
    let mut options = SensitivityOptions::default();
    if let Some(rtol) = args.rtol {
        options.solve = SolveOptions::with_rtol(rtol);
    }
    let baseline = match &args.baseline {
        Some(path) => {
            let p = Params::load(path).map_err(|e| e.to_string())?;
            let r = file.load_for(&args.review, &p).map_err(|e| e.to_string())?;
            Some((p, r))
        }
        None => None,
    };
    let designs = 1 + usize::from(baseline.is_some());
    let total = (designs * conditions.len() * file.monte_carlo.samples) as u64;
    let bar = progress_bar(total, "samples");
    let run = |params: &Params, review: &Review, prefix: &str| {
        let on_sample = || bar.inc(1);
        conditions
            .iter()
            .map(|c| {
                bar.set_message(format!("{prefix}condition {}", c.id()));
                review_under(
                    params,
                    review,
                    c,
                    OrificeLaw::SignedRoot,
                    &options,
                    &on_sample,
                )
                .map_err(|e| format!("{prefix}{}: {e}", c.label()))
            })
            .collect::<Result<Vec<_>, _>>()
    };
    let started = std::time::Instant::now();
    let reviews = run(&params, &file, "")?;
    let elapsed = started.elapsed().as_secs_f64();
    let base_reviews = match &baseline {
        Some((p, r)) => Some(run(p, r, "baseline ")?),
        None => None,
    };
    bar.finish_and_clear();
    hhra::review::csv::write_review(&args.out, &reviews).map_err(|e| e.to_string())?;
    let figures = hhra::plot::render_review(&reviews, &args.out).map_err(|e| e.to_string())?;
    if let Some(base) = &base_reviews {
        hhra::review::csv::write_review(&args.out.join("baseline"), base)
            .map_err(|e| e.to_string())?;
        hhra::review::csv::write_comparison(&args.out.join("comparison.csv"), &reviews, base)
            .map_err(|e| e.to_string())?;
    }
    println!(
        "{:<4} {:<18} {:>10} {:>10} {:>10} {:>8} {:>17}  verdict",
        "cond", "metric", "nominal", "σ (1st)", "margin", "yield", "95% interval"
    );
    for r in &reviews {
        if !r.condition.is_step_at_constant_load() {
            println!("     under {}", r.condition.label());
        }
        for m in &r.metrics {
            if let Some(flag) = m.flag.filter(|f| f.is_not_applicable()) {
                println!(
                    "{:<4} {:<18} {:>10}  ({flag})",
                    r.number,
                    m.metric.key(),
                    "—",
                );
                continue;
            }
            println!(
                "{:<4} {:<18} {:>10.4} {:>10.3e} {:>10.4} {:>8} {:>17}  {}{}{}",
                r.number,
                m.metric.key(),
                m.nominal,
                m.sigma_first,
                m.margin,
                m.yield_mc
                    .map_or(String::new(), |(y, _, _)| format!("{:.2}%", 100.0 * y)),
                m.yield_mc.map_or(String::new(), |(_, lo, hi)| format!(
                    "{:.2}-{:.2}%",
                    100.0 * lo,
                    100.0 * hi
                )),
                m.verdict.name(),
                decide_note(m.samples_to_decide, m.verdict),
                m.flag.map_or(String::new(), |f| format!(" ({f})"))
            );
            for (side, e) in ["low", "high"].iter().zip(&m.worst_error) {
                if let Some(e) = e {
                    println!("     the {side} worst case could not be solved: {e}");
                }
            }
            if m.counts.no_value > 0 {
                println!(
                    "     {} of the solved samples have no {} (counted as missing the limit)",
                    m.counts.no_value,
                    m.metric.key()
                );
            }
        }
        if r.negative_pressure {
            println!(
                "     condition {}: a chamber pressure goes below zero; the model has no \
                 cavitation, so the prediction there is not physical",
                r.number
            );
        }
        if let Some(e) = &r.second_error {
            println!(
                "     condition {}: no second order ({e}); first order and Monte Carlo stand",
                r.number
            );
        }
        if !r.failed.is_empty() {
            println!(
                "     condition {}: {} of {} samples failed (each counted as missing every \
                 limit), e.g. sample {}: {}",
                r.number,
                r.failed.len(),
                file.monte_carlo.samples,
                r.failed[0].0,
                r.failed[0].1
            );
        }
    }
    if let Some(base) = &base_reviews {
        println!("\nagainst the baseline (candidate − baseline):");
        for (c, b) in reviews.iter().zip(base) {
            for (m, mb) in c.metrics.iter().zip(&b.metrics) {
                println!(
                    "{:<4} {:<18} {:>+10.4}  {} → {}",
                    c.number,
                    m.metric.key(),
                    m.nominal - mb.nominal,
                    mb.verdict.name(),
                    m.verdict.name()
                );
            }
        }
    }
    println!(
        "\na pass needs the yield's 95% lower bound to reach {:.2}% (target_yield)",
        100.0 * file.monte_carlo.target_yield
    );
    println!(
        "\n{} condition(s), {} Monte Carlo samples each, in {elapsed:.1} s ({:.2} ms a sample \
         including the nominal, worst-case and second-order solves, on {} threads)",
        conditions.len(),
        file.monte_carlo.samples,
        1e3 * elapsed / (conditions.len() * file.monte_carlo.samples) as f64,
        rayon::current_num_threads()
    );
    let also = if base_reviews.is_some() {
        " (the baseline's in baseline/, and comparison.csv)"
    } else {
        ""
    };
    println!(
        "\nwrote metric_sensitivities.csv, tolerance.csv, contributions.csv, band_N.csv and \
         the figures {}{also} to {}",
        figures.join(", "),
        args.out.display()
    );
    Ok(())
}

fn global(args: &GlobalArgs) -> Result<(), String> {
    use hhra::global::{Plan, Raw, Shard, analyse, solves};
    use hhra::review::Review;
    use hhra::sensitivity::SensitivityOptions;
    if let Some(GlobalCommand::Merge { dirs, out }) = &args.merge {
        return global_merge(dirs, out);
    }
    let (Some(review_path), Some(condition), Some(out)) =
        (&args.review, &args.condition, &args.out)
    else {
        return Err("global needs --review, --condition and --out (or `global merge`)".into());
    };
    let params = args
        .params
        .as_ref()
        .map_or(Ok(Params::paper()), Params::load)
        .map_err(|e| e.to_string())?;
    let mut review = Review::load(review_path, &params).map_err(|e| e.to_string())?;
    if let Some(h) = args.horizon {
        review
            .set_horizon(h)
            .map_err(|e| format!("--horizon: {e}"))?;
    }
    if let Some(n) = args.samples {
        review
            .global
            .set_samples(n)
            .map_err(|e| format!("--samples: {e}"))?;
    }
    if let Some(n) = args.dgsm_samples {
        review
            .global
            .set_dgsm_samples(n)
            .map_err(|e| format!("--dgsm-samples: {e}"))?;
    }
    if let Some(seed) = args.seed {
        review.global.seed = seed;
    }
    let shard = match &args.shard {
        Some(s) => Shard::parse(s).map_err(|e| e.to_string())?,
        None => Shard::WHOLE,
    };
    let numbers = condition_numbers(condition)?;
    let options = SensitivityOptions::default();
    let per_condition = solves(&review) as u64;
    let total = per_condition * numbers.len() as u64 / shard.count as u64;
    let bar = progress_bar(total, "solves");
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let started = std::time::Instant::now();
    let mut results = Vec::new();
    let mut analysing = 0.0;
    for &n in &numbers {
        bar.set_message(format!("condition {n}"));
        let plan = Plan {
            params: &params,
            review: &review,
            condition: n,
            law: OrificeLaw::SignedRoot,
            options: &options,
        };
        let raw = plan
            .compute(shard, &|| bar.inc(1))
            .map_err(|e| format!("condition {n}: {e}"))?;
        if args.shard.is_some() {
            let path = out.join(Raw::file_name(n, shard.index, shard.count));
            raw.write(&path).map_err(|e| e.to_string())?;
        } else {
            let at = std::time::Instant::now();
            results.push(analyse(&raw).map_err(|e| e.to_string())?);
            analysing += at.elapsed().as_secs_f64();
        }
    }
    bar.finish_and_clear();
    let elapsed = started.elapsed().as_secs_f64();
    if args.shard.is_some() {
        println!(
            "shard {}/{}: {} condition(s) in {elapsed:.1} s; wrote global_raw_C_{}of{}.bin to {}\n\
             when every shard is done: hhra global merge DIR... --out RESULTS",
            shard.index,
            shard.count,
            numbers.len(),
            shard.index,
            shard.count,
            out.display()
        );
        return Ok(());
    }
    println!(
        "{} condition(s), N = {} base samples ({} solves each with DGSM) in {elapsed:.1} s on {} threads ({analysing:.1} s of it the indices and their bootstrap)",
        numbers.len(),
        review.global.samples,
        per_condition,
        rayon::current_num_threads()
    );
    global_outputs(&results, out)
}

/// `hhra global merge DIR... --out DIR`.
fn global_merge(dirs: &[PathBuf], out: &Path) -> Result<(), String> {
    use hhra::global::{Raw, analyse};
    let mut by_condition: std::collections::BTreeMap<usize, Vec<Raw>> = Default::default();
    for dir in dirs {
        let entries = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let mut paths: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("global_raw_") && n.ends_with(".bin"))
            })
            .collect();
        paths.sort();
        for path in paths {
            let raw = Raw::read(&path).map_err(|e| e.to_string())?;
            by_condition.entry(raw.condition).or_default().push(raw);
        }
    }
    if by_condition.is_empty() {
        return Err(format!(
            "no global_raw_*.bin files in {}",
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let mut results = Vec::new();
    for (n, parts) in by_condition {
        let count = parts.len();
        let raw = Raw::merge(parts).map_err(|e| e.to_string())?;
        println!("condition {n}: {count} shard(s) merged");
        results.push(analyse(&raw).map_err(|e| e.to_string())?);
    }
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    global_outputs(&results, out)
}

/// Writes and summarises the global results of each condition.
fn global_outputs(results: &[hhra::global::GlobalResult], out: &Path) -> Result<(), String> {
    use hhra::review::Metric;
    hhra::global::csv::write_global(out, results).map_err(|e| e.to_string())?;
    let figures = hhra::plot::render_global(results, out).map_err(|e| e.to_string())?;
    for r in results {
        let last = r.t.len() - 1;
        let s1_sum: f64 = r.phi2[last][..r.inputs].iter().map(|i| i.s1).sum();
        println!(
            "\ncondition {}: φ2 at {:.0} ms, Σ S1 = {s1_sum:.3} (1 where the response is additive); failed: {} rows, {} DGSM points",
            r.condition,
            1e3 * r.t[last],
            r.failed.0,
            r.failed.1
        );
        println!(
            "  {:<18} {:<16} {:>7} {:>7} {:>7}",
            "output", "factor", "S1", "ST", "share"
        );
        let show = |name: &str, idx: &[hhra::global::sobol::Index], share: &[f64]| {
            let mut order: Vec<usize> = (0..idx.len()).collect();
            order.sort_by(|&a, &b| idx[b].st.total_cmp(&idx[a].st));
            for &f in order.iter().take(3) {
                println!(
                    "  {:<18} {:<16} {:>7.3} {:>7.3} {:>7.3}",
                    name, r.factors[f], idx[f].s1, idx[f].st, share[f]
                );
            }
        };
        show("phi2(T)", &r.phi2[last], &r.phi2_share[last]);
        for m in Metric::ALL {
            show(m.key(), &r.metrics[m.index()], &r.metric_share[m.index()]);
        }
    }
    println!(
        "\nwrote sobol_N.csv, sobol_metrics.csv, dgsm_N.csv and the figures {} to {}",
        figures.join(", "),
        out.display()
    );
    Ok(())
}

/// `N` or `all` as Table 2's condition numbers.
fn condition_numbers(spec: &str) -> Result<Vec<usize>, String> {
    Ok(match spec {
        "all" => (1..=9).collect(),
        n => vec![
            n.parse::<usize>()
                .ok()
                .filter(|n| (1..=9).contains(n))
                .ok_or_else(|| format!("--condition `{n}`: allowed 1 to 9 or `all`"))?,
        ],
    })
}

/// A progress bar on a terminal; hidden when stderr is not one, or under CI.
fn frequency(args: &FrequencyArgs) -> Result<(), String> {
    use hhra::frequency::csv::{write_bandwidth, write_frequency, write_frequency_review};
    use hhra::frequency::review::review_frequency;
    use hhra::frequency::{FrequencyResponse, Plant, Settings, frequency_response, parse_freqs};
    let params = match &args.params {
        Some(path) => Params::load(path),
        None => Ok(Params::paper()),
    }
    .map_err(|e| e.to_string())?;
    let law = match args.law {
        LawArg::SignedRoot => OrificeLaw::SignedRoot,
        LawArg::Regularized => OrificeLaw::Regularized,
    };
    let start = std::time::Instant::now();
    let (r, settings, alpha, sigma, reviewed): (FrequencyResponse, Settings, _, _, _) =
        match &args.review {
            Some(path) => {
                let mut review =
                    hhra::review::Review::load(path, &params).map_err(|e| e.to_string())?;
                if let Some(h) = args.horizon {
                    review
                        .set_horizon(h)
                        .map_err(|e| format!("--horizon: {e}"))?;
                }
                let samples = review.frequency.as_ref().map_or(256, |f| f.samples);
                let bar = progress_bar(samples as u64, "samples");
                bar.set_message("Monte Carlo");
                let rv = review_frequency(&params, &review, law, args.rtol, &|| bar.inc(1))
                    .map_err(|e| e.to_string())?;
                bar.finish_and_clear();
                let alpha = params.alpha_si();
                (
                    rv.response.clone(),
                    rv.settings.clone(),
                    alpha,
                    Some(review.sigma_si()),
                    Some(rv),
                )
            }
            None => {
                let freqs = parse_freqs(args.freqs.as_deref().unwrap_or("0.5:200:40"))
                    .map_err(|e| format!("--freqs: {e}"))?;
                let mut settings = Settings {
                    amplitude_deg: args.amplitude_deg.unwrap_or(2.0),
                    offset_deg: args.offset_deg.unwrap_or(45.0),
                    load_nm: args.load_nm.unwrap_or(0.0),
                    law,
                    transient_s: args.horizon.unwrap_or(Condition::HORIZON),
                    ..Settings::default()
                };
                settings.solve.solve = SolveOptions::with_rtol(args.rtol);
                let plant = Plant::new(&params, settings.clone()).map_err(|e| e.to_string())?;
                let bar = progress_bar(freqs.len() as u64, "frequencies");
                bar.set_message("sines");
                let r = frequency_response(&plant, &freqs, &|| bar.inc(1))
                    .map_err(|e| e.to_string())?;
                bar.finish_and_clear();
                (r, settings, *plant.alpha(), None, None)
            }
        };
    let freqs: Vec<f64> = r.points.iter().map(|p| p.freq_hz).collect();
    println!(
        "{} frequencies from {} to {} Hz, a {}° sine about {}° at {} N·m, with the sensitivities of all 23 parameters{}: {:.2} s",
        freqs.len(),
        freqs[0],
        freqs[freqs.len() - 1],
        settings.amplitude_deg,
        settings.offset_deg,
        settings.load_nm,
        if reviewed.is_some() {
            " and the Monte Carlo"
        } else {
            ""
        },
        start.elapsed().as_secs_f64()
    );
    println!(
        "{:>10} {:>9} {:>10} {:>12} {:>13} {:>14}",
        "f [Hz]", "gain [dB]", "phase [°]", "distortion", "linear [dB]", "linear [°]"
    );
    for (p, (lg, lp)) in r.points.iter().zip(&r.linear) {
        println!(
            "{:>10.3} {:>9.3} {:>10.2} {:>11.3}% {:>13.3} {:>14.2}",
            p.freq_hz, p.gain_db, p.phase_deg, p.distortion_pct, lg, lp
        );
    }
    for m in &r.metrics {
        let top = m
            .relative
            .iter()
            .zip(hhra::params::ParamId::ALL)
            .filter(|(v, _)| v.is_finite())
            .max_by(|a, b| a.0.abs().total_cmp(&b.0.abs()));
        match top {
            Some((v, id)) if m.value.is_finite() => println!(
                "{:<13} {:>10.4}   largest α∂m/∂α: {} {:+.4}",
                m.name,
                m.value,
                id.label(),
                v
            ),
            _ if m.value.is_finite() => println!("{:<13} {:>10.4}", m.name, m.value),
            _ => println!("{:<13} beyond the grid", m.name),
        }
    }
    with_file(&args.out.join("frequency.csv"), |w| write_frequency(w, &r))
        .map_err(|e| e.to_string())?;
    with_file(&args.out.join("bandwidth.csv"), |w| write_bandwidth(w, &r))
        .map_err(|e| e.to_string())?;
    let mut files = vec!["frequency.csv".to_string(), "bandwidth.csv".to_string()];
    if let Some(rv) = &reviewed {
        println!(
            "\n{:<13} {:>10} {:>10} {:>10} {:>10} {:>9} {:>17}  verdict",
            "metric", "nominal", "σ (1st)", "MC mean", "MC σ", "yield", "95% interval"
        );
        for m in &rv.metrics {
            println!(
                "{:<13} {:>10.4} {:>10.4} {:>10.4} {:>10.4} {:>9} {:>17}  {}{}",
                m.name,
                m.nominal,
                m.sigma_first,
                m.mc.mean,
                m.mc.sigma,
                m.yield_mc
                    .map_or("no limit".to_string(), |(y, _, _)| format!(
                        "{:.2}%",
                        100.0 * y
                    )),
                m.yield_mc.map_or(String::new(), |(_, lo, hi)| format!(
                    "{:.2}-{:.2}%",
                    100.0 * lo,
                    100.0 * hi
                )),
                m.verdict.name(),
                decide_note(m.samples_to_decide, m.verdict)
            );
        }
        println!(
            "{} Monte Carlo samples, {} failed to solve, {} without every metric (crossing \
             beyond the grid); each counts as missing the limits it has no value for. A pass \
             needs the yield's 95% lower bound to reach {:.2}%",
            rv.samples,
            rv.solve_failed,
            rv.failed - rv.solve_failed,
            100.0 * rv.target_yield
        );
        write_frequency_review(&args.out, rv).map_err(|e| e.to_string())?;
        files.extend(
            [
                "frequency_review.csv",
                "frequency_contributions.csv",
                "frequency_band.csv",
            ]
            .map(String::from),
        );
    }
    let figures = hhra::plot::render_frequency(&r, &settings, &alpha, sigma.as_ref(), &args.out)
        .map_err(|e| e.to_string())?;
    files.extend(figures.iter().map(|s| format!("{s}.svg/.png")));
    println!("wrote {} ({})", args.out.display(), files.join(", "));
    Ok(())
}

fn progress_bar(total: u64, unit: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() || std::env::var_os("CI").is_some() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total);
    if let Ok(style) = indicatif::ProgressStyle::with_template(&format!(
        "{{msg:>12}} [{{bar:40}}] {{pos}}/{{len}} {unit}, {{elapsed}} (eta {{eta}})"
    )) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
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

/// What an undecided verdict needs: " (about N samples would decide it)".
fn decide_note(samples: Option<usize>, verdict: hhra::review::Verdict) -> String {
    match (verdict, samples) {
        (hhra::review::Verdict::Undecided, Some(n)) => {
            format!(" ({n} samples would decide it at this rate)")
        }
        (hhra::review::Verdict::Undecided, None) => {
            " (the rate is too close to the target for sampling to decide)".into()
        }
        _ => String::new(),
    }
}
