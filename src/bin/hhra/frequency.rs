//! `hhra frequency`: the frequency response, its bandwidth and its review.

use std::path::PathBuf;

use crate::common::*;
use crate::review::decide_note;
use clap::{Args, Subcommand};
use hhra::condition::Condition;
use hhra::io::with_file;
use hhra::model::OrificeLaw;
use hhra::params::Params;
use hhra::solver::SolveOptions;

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub(crate) struct FrequencyArgs {
    #[command(subcommand)]
    pub(crate) merge: Option<FrequencyCommand>,
    #[command(flatten)]
    pub(crate) run: FrequencyRun,
    /// With --review: solve slice K of N of the review's Monte Carlo samples into
    /// DIR/frequency_raw_KofN.bin, for `hhra frequency merge` (run with the same
    /// arguments).
    #[arg(long, value_name = "K/N", requires = "review")]
    pub(crate) shard: Option<String>,
}

#[derive(Subcommand)]
pub(crate) enum FrequencyCommand {
    /// Joins the raw files of `hhra frequency --review … --shard` into the single run's
    /// review, bitwise, and writes its tables and figures: give it the arguments the shards
    /// were run with.
    Merge {
        /// Directories holding the shards' frequency_raw_*.bin files.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        #[command(flatten)]
        run: FrequencyRun,
    },
}

/// What a frequency response is run on: the design, the sine and grid (or a review file's),
/// the solves.
#[derive(Args)]
pub(crate) struct FrequencyRun {
    /// Parameter file (TOML, Table 1's units) on top of the paper's set.
    #[arg(long)]
    pub(crate) params: Option<PathBuf>,
    /// Review file: its tolerances and `[frequency]` section (the sine, the grid, the
    /// limits on bandwidth_hz, phase_90_hz and peak_gain_db, the Monte Carlo samples)
    /// judge the design: frequency_review.csv, frequency_contributions.csv,
    /// frequency_band.csv, and the band in the Bode plot.
    #[arg(long, conflicts_with_all = ["sine_amplitude_deg", "offset_deg", "load_nm", "freqs"])]
    pub(crate) review: Option<PathBuf>,
    /// Sine amplitude in degrees, > 0 [default: 2] (named apart from the step amplitude
    /// `--amplitude-deg` of simulate and sensitivity).
    #[arg(long, allow_negative_numbers = true)]
    pub(crate) sine_amplitude_deg: Option<f64>,
    /// Offset the sine swings about, in degrees [default: 45].
    #[arg(long, allow_negative_numbers = true)]
    pub(crate) offset_deg: Option<f64>,
    /// Load torque in N·m [default: 0].
    #[arg(long, allow_negative_numbers = true)]
    pub(crate) load_nm: Option<f64>,
    /// Frequencies: `LO:HI:N` (N log-spaced from LO to HI Hz) or a list `F1,F2,…`
    /// [default: 0.5:200:40].
    #[arg(long)]
    pub(crate) freqs: Option<String>,
    /// The transient in s simulated before a frequency's first measured period (the first
    /// horizon is this plus three periods, doubled until the response settles) [default:
    /// 0.3, the step response's horizon].
    #[arg(long)]
    pub(crate) horizon: Option<f64>,
    /// Relative tolerance of the solves.
    #[arg(long, default_value_t = 1e-9)]
    pub(crate) rtol: f64,
    /// Orifice law of the valve.
    #[arg(long, value_enum, default_value = "signed-root")]
    pub(crate) law: LawArg,
    /// Output directory; created (with its parents) if missing.
    #[arg(long, required = true)]
    pub(crate) out: Option<PathBuf>,
}

pub(crate) fn frequency(args: &FrequencyArgs) -> Result<(), String> {
    match (&args.merge, &args.shard) {
        (Some(FrequencyCommand::Merge { dirs, run }), _) => {
            if run.review.is_none() {
                return Err("frequency merge needs the shards' --review and arguments".into());
            }
            frequency_run(run, Samples::Merge(dirs))
        }
        (None, Some(s)) => {
            let shard = hhra::sampling::Shard::parse(s).map_err(|e| e.to_string())?;
            frequency_run(&args.run, Samples::Shard(shard))
        }
        (None, None) => frequency_run(&args.run, Samples::Solve),
    }
}

fn frequency_run(args: &FrequencyRun, source: Samples) -> Result<(), String> {
    use hhra::frequency::csv::{write_bandwidth, write_frequency, write_frequency_review};
    use hhra::frequency::raw::FrequencySamples;
    use hhra::frequency::review::FrequencyPlan;
    use hhra::frequency::{FrequencyResponse, Plant, Settings, frequency_response, parse_freqs};
    let Some(out) = &args.out else {
        return Err("frequency needs --out".into());
    };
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
    let (r, settings, alpha, sigma, reviewed): (FrequencyResponse, Settings, _, _, _) = match &args
        .review
    {
        Some(path) => {
            let mut review = hhra::ReviewFile::load(path, &params).map_err(|e| e.to_string())?;
            if let Some(h) = args.horizon {
                review
                    .spread
                    .set_horizon(h)
                    .map_err(|e| format!("--horizon: {e}"))?;
            }
            if let Some(c) = &review.spread.calibration {
                println!("{}", calibration_line(c));
            }
            let requirements = review.frequency_or_default();
            let plan = FrequencyPlan::new(&params, &review.spread, &requirements, law, args.rtol)
                .map_err(|e| e.to_string())?;
            let samples = requirements.samples;
            let bar = progress_bar(samples as u64, "samples");
            bar.set_message("Monte Carlo");
            let all = match source {
                Samples::Shard(shard) => {
                    let part = plan.samples(shard, &|| bar.inc(1));
                    bar.finish_and_clear();
                    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
                    let path = out.join(FrequencySamples::file_name(shard.index, shard.count));
                    part.write(&path).map_err(|e| e.to_string())?;
                    println!(
                        "shard {}/{}: samples {}..{} of {samples} ({} failed to solve) in {:.2} s, \
                         written to {}; join the shards with `hhra frequency merge DIR... \
                         --out DIR` and the same arguments",
                        shard.index,
                        shard.count,
                        part.samples.start,
                        part.samples.end,
                        part.failed.len(),
                        start.elapsed().as_secs_f64(),
                        path.display()
                    );
                    return Ok(());
                }
                Samples::Merge(dirs) => {
                    let parts = raw_files(dirs, "frequency_raw_")?
                        .iter()
                        .map(|p| FrequencySamples::read(p).map_err(|e| e.to_string()))
                        .collect::<Result<Vec<_>, _>>()?;
                    let count = parts.len();
                    let all = FrequencySamples::merge(parts).map_err(|e| e.to_string())?;
                    println!("{count} shard(s) of the frequency Monte Carlo merged");
                    all
                }
                Samples::Solve => plan.samples(hhra::sampling::Shard::WHOLE, &|| bar.inc(1)),
            };
            let rv = plan.review(&all).map_err(|e| e.to_string())?;
            bar.finish_and_clear();
            let alpha = review.spread.nominal(&params).alpha_si();
            (
                rv.response.clone(),
                rv.settings.clone(),
                alpha,
                Some((review.spread.sigma_si(), rv.band.clone())),
                Some(rv),
            )
        }
        None => {
            if !matches!(source, Samples::Solve) {
                return Err("shards are of a review's Monte Carlo: give --review".into());
            }
            let freqs = parse_freqs(args.freqs.as_deref().unwrap_or("0.5:200:40"))
                .map_err(|e| format!("--freqs: {e}"))?;
            let mut settings = Settings {
                amplitude_deg: args.sine_amplitude_deg.unwrap_or(2.0),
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
            let r =
                frequency_response(&plant, &freqs, &|| bar.inc(1)).map_err(|e| e.to_string())?;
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
    with_file(&out.join("frequency.csv"), |w| write_frequency(w, &r)).map_err(|e| e.to_string())?;
    with_file(&out.join("bandwidth.csv"), |w| write_bandwidth(w, &r)).map_err(|e| e.to_string())?;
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
                yield_interval(m.yield_mc),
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
        write_frequency_review(out, rv).map_err(|e| e.to_string())?;
        files.extend(
            [
                "frequency_review.csv",
                "frequency_contributions.csv",
                "frequency_band.csv",
            ]
            .map(String::from),
        );
    }
    let review = sigma
        .as_ref()
        .map(|(s, band)| hhra::plot::FrequencyUncertainty {
            sigma_si: s,
            band: band.as_slice(),
        });
    let figures = hhra::plot::render_frequency(&r, &settings, &alpha, review, out)
        .map_err(|e| e.to_string())?;
    files.extend(figures.iter().map(|s| format!("{s}.svg/.png")));
    println!("wrote {} ({})", out.display(), files.join(", "));
    Ok(())
}
