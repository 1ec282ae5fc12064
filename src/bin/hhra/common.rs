//! Arguments every subcommand shares: the parameter file, the conditions and their inputs (command, load profile, horizon, grid), the method, and the progress bar.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use hhra::condition::Condition;
use hhra::error::ConditionError;
use hhra::model::{Model, OrificeLaw};
use hhra::params::Params;
use hhra::solver::Method;

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum MethodArg {
    Rk4,
    Dopri5,
    Dop853,
    Sdirk4,
    Auto,
}

#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum LawArg {
    SignedRoot,
    Regularized,
}

/// The inputs instead of Table 2's step at a constant load.
#[derive(Args)]
pub(crate) struct InputArgs {
    /// Command u(t) instead of the step: `ramp:rate_deg_s=R` (to the step's amplitude),
    /// `sine:amp_deg=A,freq_hz=F,offset_deg=O`,
    /// `chirp:amp_deg=A,f0_hz=F0,f1_hz=F1,offset_deg=O[,duration_s=D]` or a `t_s,u_rad`
    /// CSV file (interpolated linearly) [default: step].
    #[arg(long, value_name = "SPEC|FILE")]
    pub(crate) command: Option<String>,
    /// Load torque T_l(t) from a `t_s,t_l_nm` CSV file (interpolated linearly, held
    /// outside its rows) instead of the condition's constant load.
    #[arg(long, value_name = "FILE")]
    pub(crate) load_profile: Option<PathBuf>,
}

/// A parsed [`InputArgs`].
pub(crate) struct Inputs {
    pub(crate) command: Option<hhra::command::Command>,
    pub(crate) load: Option<std::sync::Arc<hhra::command::Profile>>,
}

impl InputArgs {
    /// The command (a chirp's duration defaulting to `horizon`) and the load profile.
    pub(crate) fn parse(&self, horizon: f64) -> Result<Inputs, String> {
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
    pub(crate) fn apply(&self, c: Condition) -> Result<Condition, String> {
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
pub(crate) struct Common {
    /// Parameter file (TOML, Table 1's units) on top of the paper's set.
    #[arg(long)]
    pub(crate) params: Option<PathBuf>,
    /// Table 2 condition 1..9, or `all`.
    #[arg(long, conflicts_with_all = ["amplitude_deg", "load_nm"])]
    pub(crate) condition: Option<String>,
    /// Step amplitude in degrees (a user condition).
    #[arg(long, requires = "load_nm", allow_negative_numbers = true)]
    pub(crate) amplitude_deg: Option<f64>,
    /// Load torque in N·m (a user condition).
    #[arg(long, requires = "amplitude_deg", allow_negative_numbers = true)]
    pub(crate) load_nm: Option<f64>,
    #[command(flatten)]
    pub(crate) inputs: InputArgs,
    /// Integration method [default: dop853 for sensitivity and second-order, dopri5 otherwise].
    #[arg(long, value_enum)]
    pub(crate) method: Option<MethodArg>,
    /// Relative tolerance of the adaptive methods [default: 1e-8; 3e-9 for second-order].
    #[arg(long)]
    pub(crate) rtol: Option<f64>,
    /// Fixed step of RK4 in s.
    #[arg(long, default_value_t = Method::RK4_DEFAULT_STEP)]
    pub(crate) rk4_step: f64,
    /// Output interval in s (default 1 ms, the paper's 1 kHz encoder rate).
    #[arg(long, default_value_t = Condition::OUTPUT_DT)]
    pub(crate) dt: f64,
    /// Horizon in s.
    #[arg(long, default_value_t = Condition::HORIZON)]
    pub(crate) horizon: f64,
    /// Orifice law of the valve.
    #[arg(long, value_enum, default_value = "signed-root")]
    pub(crate) law: LawArg,
}

impl Common {
    pub(crate) fn params(&self) -> Result<Params, hhra::Error> {
        match &self.params {
            Some(path) => Params::load(path),
            None => Ok(Params::paper()),
        }
    }

    /// The conditions asked for, and whether they are "all".
    pub(crate) fn conditions(&self) -> Result<(Vec<Condition>, bool), String> {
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
    pub(crate) fn method(&self, default: Method) -> Method {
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
    pub(crate) fn models(
        &self,
        params: &Params,
        conditions: &[Condition],
    ) -> Result<Vec<Model>, String> {
        conditions
            .iter()
            .map(|c| Model::new(params, c, self.law()))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| e.to_string())
    }

    pub(crate) fn law(&self) -> OrificeLaw {
        match self.law {
            LawArg::SignedRoot => OrificeLaw::SignedRoot,
            LawArg::Regularized => OrificeLaw::Regularized,
        }
    }
}

/// `N` or `all` as Table 2's condition numbers.
pub(crate) fn condition_numbers(spec: &str) -> Result<Vec<usize>, String> {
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
pub(crate) fn progress_bar(total: u64, unit: &str) -> indicatif::ProgressBar {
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

/// A yield's 95% interval as the tables print it, "99.62-100.00%" (empty without a limit).
pub(crate) fn yield_interval(yield_mc: Option<(f64, f64, f64)>) -> String {
    yield_mc.map_or(String::new(), |(_, lo, hi)| {
        format!("{:.2}-{:.2}%", 100.0 * lo, 100.0 * hi)
    })
}

/// The line that says a review's parameters are at a calibration's estimates: each fitted
/// parameter, its estimate and its σ of ln α.
pub(crate) fn calibration_line(c: &hhra::calibrated::Calibrated) -> String {
    let block: Vec<String> = c
        .params
        .iter()
        .enumerate()
        .map(|(b, id)| {
            format!(
                "{} = {:.5e} (σ of ln α {:.2e})",
                id.info().key,
                c.estimate[b],
                c.covariance[b][b].sqrt()
            )
        })
        .collect();
    format!(
        "calibrated from {}: {}, at their estimates with the fit's covariance of ln α \
         (tolerances on them added on top)",
        c.from.display(),
        block.join(", ")
    )
}

/// Where a sampled run's Monte Carlo samples come from (`hhra review`, `hhra frequency
/// --review`).
pub(crate) enum Samples<'a> {
    /// Solved here, all of them.
    Solve,
    /// One shard solved here and written, no review.
    Shard(hhra::sampling::Shard),
    /// Every shard's, read from these directories.
    Merge(&'a [PathBuf]),
}

/// The files `<prefix>*.bin` in each of `dirs` (each directory's sorted by name); an error
/// when there are none.
pub(crate) fn raw_files(dirs: &[PathBuf], prefix: &str) -> Result<Vec<PathBuf>, String> {
    let mut all = Vec::new();
    for dir in dirs {
        let entries = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let mut paths: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with(prefix) && n.ends_with(".bin"))
            })
            .collect();
        paths.sort();
        all.extend(paths);
    }
    if all.is_empty() {
        return Err(format!(
            "no {prefix}*.bin files in {}",
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    Ok(all)
}
