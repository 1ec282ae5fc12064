//! `hhra review`: the design review of a review file, its tables and figures.

use std::path::PathBuf;

use crate::common::*;
use clap::{Args, Subcommand};
use hhra::model::OrificeLaw;
use hhra::params::Params;
use hhra::solver::SolveOptions;

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub(crate) struct ReviewArgs {
    #[command(subcommand)]
    pub(crate) merge: Option<ReviewCommand>,
    #[command(flatten)]
    pub(crate) run: ReviewRun,
    /// Solve slice K of N of each condition's Monte Carlo samples into
    /// DIR/review_raw_C_KofN.bin, for `hhra review merge` (run with the same arguments).
    #[arg(long, value_name = "K/N")]
    pub(crate) shard: Option<String>,
}

#[derive(Subcommand)]
pub(crate) enum ReviewCommand {
    /// Joins the raw files of `hhra review --shard` (every shard of each condition) into
    /// the single run's review, bitwise, and writes its tables and figures: give it the
    /// arguments the shards were run with.
    Merge {
        /// Directories holding the shards' review_raw_*.bin files.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        #[command(flatten)]
        run: ReviewRun,
    },
}

/// What a review is run on: the design, the review file, the conditions and the settings.
#[derive(Args)]
pub(crate) struct ReviewRun {
    /// Parameter file (TOML, Table 1's units) on top of the paper's set.
    #[arg(long)]
    pub(crate) params: Option<PathBuf>,
    /// Review file: tolerances, requirements, Monte Carlo settings.
    #[arg(long, required = true)]
    pub(crate) review: Option<PathBuf>,
    /// Parameter file of a baseline design to compare with: reviewed with the same review
    /// file into DIR/baseline/, and DIR/comparison.csv beside.
    #[arg(long)]
    pub(crate) baseline: Option<PathBuf>,
    /// Table 2 condition 1..9, or `all`.
    #[arg(long, required = true)]
    pub(crate) condition: Option<String>,
    /// Reviewed under this command or load profile instead of the step (the metrics a
    /// command has not are flagged `not_applicable`; a sine's review is `hhra frequency
    /// --review`'s).
    #[command(flatten)]
    pub(crate) inputs: InputArgs,
    /// Monte Carlo samples per condition [default: the review file's].
    #[arg(long)]
    pub(crate) samples: Option<usize>,
    /// Horizon T of the responses in s [default: the review file's `horizon_s`, else 0.3].
    #[arg(long)]
    pub(crate) horizon: Option<f64>,
    /// Relative tolerance of the solves [default: 1e-8].
    #[arg(long)]
    pub(crate) rtol: Option<f64>,
    /// Output directory; created (with its parents) if missing.
    #[arg(long, required = true)]
    pub(crate) out: Option<PathBuf>,
}

pub(crate) fn review(args: &ReviewArgs) -> Result<(), String> {
    match (&args.merge, &args.shard) {
        (Some(ReviewCommand::Merge { dirs, run }), _) => review_run(run, Samples::Merge(dirs)),
        (None, Some(s)) => {
            let shard = hhra::sampling::Shard::parse(s).map_err(|e| e.to_string())?;
            review_run(&args.run, Samples::Shard(shard))
        }
        (None, None) => review_run(&args.run, Samples::Solve),
    }
}

fn review_run(args: &ReviewRun, source: Samples) -> Result<(), String> {
    use hhra::ReviewFile;
    use hhra::sensitivity::SensitivityOptions;
    let (Some(review_path), Some(condition), Some(out)) =
        (&args.review, &args.condition, &args.out)
    else {
        return Err("review needs --review, --condition and --out".into());
    };
    let params = args
        .params
        .as_ref()
        .map_or(Ok(Params::paper()), Params::load)
        .map_err(|e| e.to_string())?;
    let mut file = ReviewFile::load(review_path, &params).map_err(|e| e.to_string())?;
    if let Some(n) = args.samples {
        file.spread
            .set_samples(n)
            .map_err(|e| format!("--samples: {e}"))?;
    }
    if let Some(h) = args.horizon {
        file.spread
            .set_horizon(h)
            .map_err(|e| format!("--horizon: {e}"))?;
    }
    let inputs = args.inputs.parse(file.spread.horizon_s)?;
    let conditions = condition_numbers(condition)?
        .into_iter()
        .map(|n| inputs.apply(file.spread.condition(n).map_err(|e| e.to_string())?))
        .collect::<Result<Vec<_>, _>>()?;
    let mut options = SensitivityOptions::default();
    if let Some(rtol) = args.rtol {
        options.solve = SolveOptions::with_rtol(rtol);
    }
    let baseline = match &args.baseline {
        Some(path) => {
            let p = Params::load(path).map_err(|e| e.to_string())?;
            let r = file.load_for(review_path, &p).map_err(|e| e.to_string())?;
            Some((p, r))
        }
        None => None,
    };
    if baseline.is_some() && !matches!(source, Samples::Solve) {
        return Err(
            "--baseline with shards: review the baseline as a run of its own \
                    (`--params` its file), sharded and merged the same way"
                .into(),
        );
    }
    let merged = match source {
        Samples::Shard(shard) => {
            return write_shard(&file, &params, &conditions, shard, &options, out);
        }
        Samples::Merge(dirs) => Some(read_shards(dirs, &conditions)?),
        Samples::Solve => None,
    };
    let designs = 1 + usize::from(baseline.is_some());
    let total = (designs * conditions.len() * file.spread.monte_carlo.samples) as u64;
    let bar = progress_bar(total, "samples");
    let run = |params: &Params, review: &ReviewFile, prefix: &str| {
        let on_sample = || bar.inc(1);
        let plan = review.step_review(params, OrificeLaw::SignedRoot, &options);
        let label =
            |c: &hhra::condition::Condition, e: hhra::Error| format!("{prefix}{}: {e}", c.label());
        let Some(raw) = &merged else {
            let on_condition = |i: usize| {
                bar.set_message(format!("{prefix}condition {}", conditions[i].id()));
            };
            return plan
                .under_each(&conditions, &on_condition, &on_sample)
                .into_iter()
                .zip(&conditions)
                .map(|(r, c)| r.map_err(|e| label(c, e)))
                .collect::<Result<Vec<_>, _>>();
        };
        conditions
            .iter()
            .map(|c| {
                bar.set_message(format!("{prefix}condition {}", c.id()));
                let samples = raw
                    .get(&c.id())
                    .ok_or_else(|| format!("{}: no shard holds its samples", c.label()))?;
                plan.under_samples(c, samples).map_err(|e| label(c, e))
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
    hhra::review::csv::write_review(out, &reviews).map_err(|e| e.to_string())?;
    let figures = hhra::plot::render_review(&reviews, out).map_err(|e| e.to_string())?;
    if let Some(base) = &base_reviews {
        hhra::review::csv::write_review(&out.join("baseline"), base).map_err(|e| e.to_string())?;
        hhra::review::csv::write_comparison(&out.join("comparison.csv"), &reviews, base)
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
                yield_interval(m.yield_mc),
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
                file.spread.monte_carlo.samples,
                r.failed[0].0,
                r.failed[0].1
            );
        }
    }
    if let Some(c) = &file.spread.calibration {
        println!("\n{}", calibration_line(c));
        for r in &reviews {
            let shares: Vec<String> = r
                .metrics
                .iter()
                .filter(|m| m.flag.is_none() && m.sigma_first > 0.0)
                .map(|m| {
                    format!(
                        "{} {:.1}%",
                        m.metric.key(),
                        100.0 * r.bands.calibration_share[m.metric.index()]
                    )
                })
                .collect();
            println!(
                "     condition {}: the calibration's share of the first-order variance: {}",
                r.number,
                shares.join(", ")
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
        100.0 * file.spread.monte_carlo.target_yield
    );
    println!(
        "\n{} condition(s), {} Monte Carlo samples each, in {elapsed:.1} s ({:.2} ms a sample \
         including the nominal, worst-case and second-order solves, on {} threads)",
        conditions.len(),
        file.spread.monte_carlo.samples,
        1e3 * elapsed / (conditions.len() * file.spread.monte_carlo.samples) as f64,
        rayon::current_num_threads()
    );
    let also = if base_reviews.is_some() {
        " (the baseline's in baseline/, and comparison.csv)"
    } else {
        ""
    };
    println!(
        "\nwrote metric_sensitivities.csv, tolerance.csv, contributions.csv, band_N.csv{} and \
         the figures {}{also} to {}",
        if file.spread.calibration.is_some() {
            ", calibration.csv, calibrated.csv"
        } else {
            ""
        },
        figures.join(", "),
        out.display()
    );
    Ok(())
}

/// What an undecided verdict needs: " (about N samples would decide it)".
pub(crate) fn decide_note(samples: Option<usize>, verdict: hhra::review::Verdict) -> String {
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

/// Solves `shard` of each condition's Monte Carlo samples and writes them to
/// `out/review_raw_C_KofN.bin`.
fn write_shard(
    file: &hhra::ReviewFile,
    params: &Params,
    conditions: &[hhra::condition::Condition],
    shard: hhra::sampling::Shard,
    options: &hhra::sensitivity::SensitivityOptions,
    out: &std::path::Path,
) -> Result<(), String> {
    use hhra::review::RawSamples;
    let plan = file.step_review(params, OrificeLaw::SignedRoot, options);
    let samples = file.spread.monte_carlo.samples;
    let part = shard.batches(samples);
    let bar = progress_bar((conditions.len() * part.len()) as u64, "samples");
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let started = std::time::Instant::now();
    for c in conditions {
        bar.set_message(format!("condition {}", c.id()));
        let raw = plan
            .samples(c, shard, &|| bar.inc(1))
            .map_err(|e| format!("{}: {e}", c.label()))?;
        let path = out.join(RawSamples::file_name(&c.id(), shard.index, shard.count));
        raw.write(&path).map_err(|e| e.to_string())?;
        // (a hidden bar's println prints nothing: the line is a result, not progress)
        bar.suspend(|| {
            println!(
                "condition {}: samples {}..{} of {samples} ({} failed) written to {}",
                c.id(),
                part.start,
                part.end,
                raw.failed.len(),
                path.display()
            )
        });
    }
    bar.finish_and_clear();
    println!(
        "shard {}/{}: {} samples of {} condition(s) in {:.2} s; join the shards with \
         `hhra review merge DIR... --out DIR` and the same arguments",
        shard.index,
        shard.count,
        part.len(),
        conditions.len(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The review_raw_*.bin files in `dirs` of the `conditions` asked for, merged per
/// condition id. The shards of other conditions are not read: a line names them.
fn read_shards(
    dirs: &[PathBuf],
    conditions: &[hhra::condition::Condition],
) -> Result<std::collections::BTreeMap<String, hhra::review::RawSamples>, String> {
    use hhra::review::RawSamples;
    let asked: std::collections::BTreeSet<String> = conditions.iter().map(|c| c.id()).collect();
    let mut by_condition: std::collections::BTreeMap<String, Vec<RawSamples>> = Default::default();
    let mut other = std::collections::BTreeSet::new();
    for path in raw_files(dirs, "review_raw_")? {
        let id = RawSamples::condition_of(&path)
            .ok_or_else(|| format!("{}: not a name hhra review --shard writes", path.display()))?;
        if !asked.contains(&id) {
            other.insert(id);
            continue;
        }
        let raw = RawSamples::read(&path).map_err(|e| e.to_string())?;
        if raw.condition != id {
            return Err(format!(
                "{}: holds condition {}'s samples, not {id}'s (a renamed file?)",
                path.display(),
                raw.condition
            ));
        }
        by_condition.entry(id).or_default().push(raw);
    }
    if !other.is_empty() {
        println!(
            "not merged: the shards of condition(s) {} (not in --condition)",
            other.into_iter().collect::<Vec<_>>().join(", ")
        );
    }
    by_condition
        .into_iter()
        .map(|(c, parts)| {
            let count = parts.len();
            let all = RawSamples::merge(parts).map_err(|e| e.to_string())?;
            println!("condition {c}: {count} shard(s) merged");
            Ok((c, all))
        })
        .collect()
}
