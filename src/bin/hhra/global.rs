//! `hhra global` and `hhra global merge`: Sobol indices over the tolerance box.

use std::path::{Path, PathBuf};

use crate::common::*;
use clap::{Args, Subcommand};
use hhra::model::OrificeLaw;
use hhra::params::Params;

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub(crate) struct GlobalArgs {
    #[command(subcommand)]
    pub(crate) merge: Option<GlobalCommand>,
    /// Parameter file (TOML, Table 1's units) on top of the paper's set.
    #[arg(long)]
    pub(crate) params: Option<PathBuf>,
    /// Review file: the tolerances (the inputs) and the `[global]` settings.
    #[arg(long, required = true)]
    pub(crate) review: Option<PathBuf>,
    /// Table 2 condition 1..9, or `all`.
    #[arg(long, required = true)]
    pub(crate) condition: Option<String>,
    /// Base samples N of the Saltelli design, a power of two [default: the review file's]
    /// (`--samples` is the review's Monte Carlo samples; this one is named apart).
    #[arg(long)]
    pub(crate) base_samples: Option<usize>,
    /// DGSM points [default: the review file's].
    #[arg(long)]
    pub(crate) dgsm_samples: Option<usize>,
    /// Seed of the scramble and the bootstrap [default: the review file's].
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    /// Horizon T of the responses in s [default: the review file's `horizon_s`, else 0.3].
    #[arg(long)]
    pub(crate) horizon: Option<f64>,
    /// Compute slice K of N of each condition's run into DIR/global_raw_C_KofN.bin, for
    /// `hhra global merge`.
    #[arg(long, value_name = "K/N")]
    pub(crate) shard: Option<String>,
    /// Output directory; created (with its parents) if missing.
    #[arg(long, required = true)]
    pub(crate) out: Option<PathBuf>,
}

#[derive(Subcommand)]
pub(crate) enum GlobalCommand {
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

pub(crate) fn global(args: &GlobalArgs) -> Result<(), String> {
    use hhra::ReviewFile;
    use hhra::global::{Raw, Shard, analyse, solves};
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
    let mut review = ReviewFile::load(review_path, &params).map_err(|e| e.to_string())?;
    if let Some(h) = args.horizon {
        review
            .spread
            .set_horizon(h)
            .map_err(|e| format!("--horizon: {e}"))?;
    }
    if let Some(n) = args.base_samples {
        review
            .global
            .set_samples(n)
            .map_err(|e| format!("--base-samples: {e}"))?;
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
    if let Some(c) = &review.spread.calibration {
        println!(
            "{} (one factor: the block's whitened coordinates)",
            calibration_line(c)
        );
    }
    let options = SensitivityOptions::default();
    let per_condition = solves(&review.spread, &review.global) as u64;
    let total = per_condition * numbers.len() as u64 / shard.count as u64;
    let bar = progress_bar(total, "solves");
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let started = std::time::Instant::now();
    let mut results = Vec::new();
    let mut analysing = 0.0;
    for &n in &numbers {
        bar.set_message(format!("condition {n}"));
        let plan = review.global_plan(&params, n, OrificeLaw::SignedRoot, &options);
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
pub(crate) fn global_merge(dirs: &[PathBuf], out: &Path) -> Result<(), String> {
    use hhra::global::{Raw, analyse};
    let mut by_condition: std::collections::BTreeMap<usize, Vec<Raw>> = Default::default();
    for path in raw_files(dirs, "global_raw_")? {
        let raw = Raw::read(&path).map_err(|e| e.to_string())?;
        by_condition.entry(raw.condition).or_default().push(raw);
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
pub(crate) fn global_outputs(
    results: &[hhra::global::GlobalResult],
    out: &Path,
) -> Result<(), String> {
    use hhra::review::Metric;
    hhra::global::csv::write_global(out, results).map_err(|e| e.to_string())?;
    let figures = hhra::plot::render_global(results, out).map_err(|e| e.to_string())?;
    for r in results {
        let last = r.t.len() - 1;
        let s1_sum = r.phi2_s1_sum(last);
        println!(
            "\ncondition {}: φ2 at {:.0} ms, Σ S1 = {s1_sum:.3} (1 where the response is additive); failed: {} rows, {} DGSM points",
            r.condition,
            1e3 * r.t[last],
            r.failed.0,
            r.failed.1
        );
        let w = r
            .factors
            .iter()
            .map(|f| f.chars().count())
            .fold(16, usize::max);
        println!(
            "  {:<18} {:<w$} {:>7} {:>7} {:>7}",
            "output", "factor", "S1", "ST", "share"
        );
        // the three leading factors, and the calibrated block wherever it ranks
        let show = |name: &str, idx: &[hhra::global::sobol::Index], share: &[f64]| {
            let mut rows = hhra::global::leading(idx, 3);
            rows.extend(r.calibrated().filter(|c| !rows.contains(c)));
            for f in rows {
                println!(
                    "  {:<18} {:<w$} {:>7.3} {:>7.3} {:>7.3}",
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
