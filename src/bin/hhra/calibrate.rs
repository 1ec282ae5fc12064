//! `hhra calibrate`: the fit of a calibration file's parameters to its experiments, and
//! `hhra calibrate synthesize`: rig data from a known parameter set, for trying it out.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use hhra::calibration::identifiability::{COLLINEARITY_LIMIT, NULL_THRESHOLD, carriers};
use hhra::calibration::{
    Calibration, CalibrationFile, Fit, Identifiability, Observable, RunOptions,
    profile::ProfileOptions, synthetic::synthesize,
};
use hhra::condition::Condition;
use hhra::params::Params;

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub(crate) struct CalibrateArgs {
    #[command(subcommand)]
    pub(crate) command: Option<CalibrateCommand>,
    /// Parameter file the fit starts from (TOML, Table 1's units) on top of the paper's
    /// set.
    #[arg(long)]
    pub(crate) params: Option<PathBuf>,
    /// Calibration file: the parameters to fit, their bounds, the experiments.
    #[arg(long, required = true)]
    pub(crate) calibration: Option<PathBuf>,
    /// Starts: the file's start, then N − 1 of a Latin hypercube in the log-bounds, fitted
    /// in parallel; the least χ² is kept and the starts that reached it are counted.
    #[arg(long, default_value_t = 1)]
    pub(crate) starts: usize,
    /// Seed of the starts' hypercube.
    #[arg(long, default_value_t = 1)]
    pub(crate) seed: u64,
    /// Also the profile likelihood of each fitted parameter (the others re-optimised on a
    /// grid) with its 95% interval at Δχ² = 3.84, or the side where it does not close.
    #[arg(long)]
    pub(crate) profiles: bool,
    /// Output directory; created (with its parents) if missing.
    #[arg(long, required = true)]
    pub(crate) out: Option<PathBuf>,
}

#[derive(Subcommand)]
pub(crate) enum CalibrateCommand {
    /// Writes a data file (t_s and the chosen columns) of a parameter set's response with
    /// Gaussian noise, a function of the seed only: synthetic rig data with a known truth.
    Synthesize {
        /// The truth: a parameter file on top of the paper's set.
        #[arg(long)]
        params: Option<PathBuf>,
        /// Table 2 condition 1..9.
        #[arg(long)]
        condition: usize,
        /// Columns and their noise σ, e.g. `phi2_rad=2e-4,p1_pa=5e4,p2_pa=5e4`.
        #[arg(long)]
        sigma: String,
        /// Samples at 1 kHz after the step (the encoder's rate).
        #[arg(long, default_value_t = 300)]
        samples: usize,
        /// Seed of the noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The data file to write.
        #[arg(long)]
        out: PathBuf,
    },
}

fn load_params(path: Option<&PathBuf>) -> Result<Params, String> {
    path.map_or(Ok(Params::paper()), Params::load)
        .map_err(|e| e.to_string())
}

pub(crate) fn calibrate(args: &CalibrateArgs) -> Result<(), String> {
    if let Some(CalibrateCommand::Synthesize {
        params,
        condition,
        sigma,
        samples,
        seed,
        out,
    }) = &args.command
    {
        return synthesize_file(params.as_ref(), *condition, sigma, *samples, *seed, out);
    }
    let (Some(calibration), Some(out)) = (&args.calibration, &args.out) else {
        return Err("calibrate needs --calibration FILE and --out DIR".into());
    };
    if args.starts == 0 {
        return Err("--starts = 0: allowed at least 1 (the file's start)".into());
    }
    let params = load_params(args.params.as_ref())?;
    let file = CalibrationFile::load(calibration, &params).map_err(|e| e.to_string())?;
    let n: usize = file.experiments.iter().map(|e| e.len()).sum();
    eprintln!(
        "calibrate: {} parameters to {} experiments ({n} values), {} start{}",
        file.fit.len(),
        file.experiments.len(),
        args.starts,
        if args.starts == 1 { "" } else { "s" }
    );
    if args.profiles {
        eprintln!(
            "calibrate: with the profiles of {} parameters",
            file.fit.len()
        );
    }
    let options = RunOptions {
        starts: args.starts,
        seed: args.seed,
        profiles: args.profiles.then(ProfileOptions::default),
        ..RunOptions::default()
    };
    let run = Calibration::run(&params, &file, &options).map_err(|e| e.to_string())?;
    run.write(out).map_err(|e| e.to_string())?;
    let (m, f, profiles) = (&run.multistart, run.fit(), &run.profiles);
    let ci = f.wald_interval(0.95);
    let rse = f.rel_std_error();
    let width = if profiles.is_empty() { 0 } else { 27 };
    let header = format!(
        "{:<8} {:>12} {:>12} {:>9} {:>25} {:>width$}",
        "param",
        "initial",
        "estimate",
        "rel s.e.",
        "95% interval (Wald)",
        if profiles.is_empty() {
            ""
        } else {
            "95% interval (profile)"
        }
    );
    println!("{}", header.trim_end());
    for (j, id) in f.params.iter().enumerate() {
        let profile = profiles.iter().find(|p| p.param == *id).map(|p| {
            let end = |e: Option<f64>| e.map_or("open".to_string(), |v| format!("{v:.4e}"));
            format!("[{}, {}]", end(p.interval.0), end(p.interval.1))
        });
        let row = format!(
            "{:<8} {:>12.5e} {:>12.5e} {:>9} {:>25} {:>width$}",
            id.info().key,
            f.initial[j],
            f.estimate[j],
            rse[j].map_or("—".into(), |s| format!("{:.2}%", 100.0 * s)),
            ci[j].map_or("not claimed".into(), |(a, b)| format!("[{a:.4e}, {b:.4e}]")),
            profile.unwrap_or_default()
        );
        println!("{}", row.trim_end());
    }
    for p in profiles {
        if !p.closes() {
            println!(
                "warning: the profile of {} does not close on the {} side: {} is not \
                 identifiable there, and no end is claimed",
                p.param.info().key,
                match p.interval {
                    (None, None) => "either",
                    (None, _) => "lower",
                    _ => "upper",
                },
                p.param.info().key
            );
        }
        if p.failed() > 0 {
            println!(
                "warning: {} of {} points of the profile of {} did not converge \
                 (profile_{}.csv says why)",
                p.failed(),
                p.points.len(),
                p.param.info().key,
                p.param.info().key
            );
        }
        if let Some((v, c)) = p.lower_minimum {
            println!(
                "warning: the profile of {} found χ² = {c:.3} at {v:.5e}, below the fit's \
                 {:.3}: the fit stopped short of the minimum (more starts: --starts N)",
                p.param.info().key,
                f.chi2
            );
        }
    }
    println!(
        "χ² = {:.1}, dof = {}, χ²/dof = {:.3}{}; {} of {} starts reached it ({} converged)",
        f.chi2,
        f.dof,
        f.reduced_chi2(),
        if f.sigma_estimated {
            " (some σ estimated from the residuals: the intervals use s²C)"
        } else {
            ""
        },
        m.reached_best,
        m.starts,
        m.outcomes.iter().filter(|o| o.is_ok()).count()
    );
    for w in f.warnings() {
        println!("warning: {w}");
    }
    let (analysis, whiteness, validations) =
        (&run.identifiability, &run.whiteness, &run.validations);
    print_identifiability(analysis, f);
    for c in whiteness.iter().filter(|c| !c.white()) {
        println!(
            "warning: the residuals of {} {} are not white (Ljung–Box Q = {:.1} above the 95% \
             {:.1}; {} of {} lags outside the band): a structure the model misses, or noise \
             that is not independent; the standard errors are then too small",
            c.experiment,
            c.observable.column(),
            c.ljung_box,
            c.critical,
            c.outside(),
            c.acf.len()
        );
    }
    if !validations.is_empty() {
        for e in validations {
            for c in &e.columns {
                println!(
                    "validation {} {}: residual RMS {:.4e}{}",
                    e.name,
                    c.observable.column(),
                    c.rms(),
                    match (c.normalized_rms(), c.within_two_sigma()) {
                        (Some(z), Some(w)) => format!(
                            ", normalised {z:.3} (1 expected), {:.1}% within ±2σ (σ from the {})",
                            100.0 * w,
                            c.sigma_source.name()
                        ),
                        _ => " (no σ: not normalised)".into(),
                    }
                );
            }
        }
    }
    let figures =
        hhra::plot::render_calibration(f, validations, whiteness, analysis, profiles, out)
            .map_err(|e| e.to_string())?;
    println!("figures: {}", figures.join(", "));
    println!("wrote {}", out.display());
    Ok(())
}

/// The identifiability analysis in a few lines: how many directions the data determine, the
/// weakest of them, the fitted set's collinearity.
fn print_identifiability(analysis: &Identifiability, fit: &Fit) {
    let n = analysis.n_identifiable();
    println!(
        "identifiability over all {} parameters: the data determine {n} directions \
         (s_r/s_1 ≥ {NULL_THRESHOLD:.0e}); {} are exact null directions (products and \
         shared coefficients: identifiability.csv)",
        analysis.params.len(),
        analysis.params.len() - n
    );
    for r in n.saturating_sub(3)..n {
        let c = carriers(&analysis.directions[r], &analysis.params);
        println!(
            "  direction {:>2}: s = {:.3e}, std. error {:.3} in ln α, along {}",
            r + 1,
            analysis.singular_values[r],
            analysis.direction_std_error(r),
            c.iter()
                .take(4)
                .map(|(id, v)| format!("{v:+.2} ln {}", id.info().key))
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    if fit.params.len() > 1 {
        let g = analysis.collinearity(&fit.params);
        println!(
            "collinearity index of the fitted set: γ = {g:.3} ({})",
            if g <= COLLINEARITY_LIMIT {
                format!("identifiable: at most Brun et al.'s {COLLINEARITY_LIMIT}")
            } else {
                format!("above Brun et al.'s {COLLINEARITY_LIMIT}: poorly identifiable")
            }
        );
    }
}

fn synthesize_file(
    params: Option<&PathBuf>,
    condition: usize,
    sigma: &str,
    samples: usize,
    seed: u64,
    out: &PathBuf,
) -> Result<(), String> {
    let truth = load_params(params)?;
    let mut columns = Vec::new();
    for part in sigma.split(',').filter(|s| !s.trim().is_empty()) {
        let (name, value) = part
            .split_once('=')
            .ok_or_else(|| format!("--sigma `{part}`: write column=σ, e.g. phi2_rad=2e-4"))?;
        let o = Observable::from_column(name.trim()).ok_or_else(|| {
            format!(
                "--sigma: unknown column `{name}`: the columns are phi2_rad, p1_pa, p2_pa, xv_m"
            )
        })?;
        let s: f64 = value
            .trim()
            .parse()
            .map_err(|_| format!("--sigma {name} = `{value}` is not a number"))?;
        if !(s.is_finite() && s >= 0.0) {
            return Err(format!("--sigma {name} = {s}: allowed a finite σ ≥ 0"));
        }
        columns.push((o, s));
    }
    if columns.is_empty() {
        return Err("--sigma names no column".into());
    }
    if samples == 0 || samples > 300_000 {
        return Err(format!(
            "--samples = {samples}: allowed 1 to 300000 (300 s at 1 kHz)"
        ));
    }
    let c = Condition::table2(condition).map_err(|e| format!("--condition: {e}"))?;
    let horizon = samples as f64 * 1e-3;
    let c = if horizon > c.horizon_s {
        c.with_grid(horizon, Condition::OUTPUT_DT)
            .map_err(|e| format!("--samples: {e}"))?
    } else {
        c
    };
    let t: Vec<f64> = (1..=samples).map(|k| k as f64 * 1e-3).collect();
    let e = synthesize("synthetic", &truth, &c, &t, &columns, seed).map_err(|e| e.to_string())?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    std::fs::write(out, e.to_csv()).map_err(|e| format!("{}: {e}", out.display()))?;
    eprintln!("wrote {} ({samples} samples)", out.display());
    Ok(())
}
