//! `cargo xtask salib-check`: hhra's Sobol indices against SALib's on the same numbers, and
//! against an independent scramble.
//!
//! 1. The library computes the global analysis of condition 9 for the example review at
//!    N = 1024 (hhra::global). This task writes the design's parameter values, the model
//!    outputs (φ2 at every output time and the metrics) and hhra's S1 and ST, and
//!    `xtask/salib_check.py` runs SALib's `sobol.analyze` (pinned, in `.venv-notebooks/`)
//!    on each output column: for the individual parameters and for the grouped problem
//!    (the groups and every other parameter alone). It fails unless every S1 and ST
//!    agrees to 1e-10 (the same estimator on the same numbers), and checks the design's
//!    structure (A_B^(i) is A with column i of B).
//! 2. A second run with an independent scramble (another seed): its S1 and ST must fall in
//!    the first run's 95% bootstrap intervals for at least 90% of the (parameter, time)
//!    pairs with ST ≥ 0.01.

use std::io::Write;
use std::path::Path;
use std::process::Command;

use hhra::ReviewFile;
use hhra::global::{GlobalResult, Plan, Raw, Shard, analyse};
use hhra::model::OrificeLaw;
use hhra::params::Params;
use hhra::sensitivity::SensitivityOptions;

use crate::{project_root, python_env, run};

/// SALib's version the check is pinned to, and the numerical packages under it (what it
/// installs; matplotlib and multiprocess, SALib's other requirements, follow from these).
pub const SALIB: [&str; 4] = [
    "SALib==1.6.0",
    "numpy==2.4.6",
    "scipy==1.17.1",
    "pandas==3.1.2",
];
const CONDITION: usize = 9;
const BASE: usize = 1024;
/// Agreement with SALib (absolute, on indices of order 1).
const AGREEMENT: f64 = 1e-10;
/// The share of (parameter, time) pairs an independent scramble must land in.
const COVERAGE: f64 = 0.9;

fn write_f64(path: &Path, values: impl IntoIterator<Item = f64>) -> Result<(), String> {
    let file = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    for v in values {
        w.write_all(&v.to_le_bytes())
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    w.flush().map_err(|e| format!("{}: {e}", path.display()))
}

fn run_global(plan: &Plan) -> Result<(Raw, GlobalResult), String> {
    let raw = plan
        .compute(Shard::WHOLE, &|| {})
        .map_err(|e| e.to_string())?;
    let result = analyse(&raw).map_err(|e| e.to_string())?;
    Ok((raw, result))
}

pub fn check() -> Result<(), String> {
    let root = project_root();
    let params = Params::paper();
    let mut review = ReviewFile::load(root.join("data/reviews/paper.toml"), &params)
        .map_err(|e| e.to_string())?;
    review.global.set_samples(BASE).map_err(|e| e.to_string())?;
    let options = SensitivityOptions::default();
    let plan = review.global_plan(&params, CONDITION, OrificeLaw::SignedRoot, &options);
    let started = std::time::Instant::now();
    let (raw, first) = run_global(&plan)?;
    eprintln!(
        "salib-check: condition {CONDITION}, N = {BASE}, {} rows in {:.1} s",
        raw.design.rows(),
        started.elapsed().as_secs_f64()
    );
    let dir = crate::target_dir().join("salib-check");
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    // the design's parameter values (file units), the outputs, hhra's indices
    let inputs = review.spread.toleranced();
    let design = &raw.design;
    write_f64(
        &dir.join("x.bin"),
        (0..design.rows()).flat_map(|r| {
            let p = plan.row_params(design, r);
            inputs.iter().map(move |id| p.get(*id)).collect::<Vec<_>>()
        }),
    )?;
    write_f64(&dir.join("y.bin"), raw.values.iter().copied())?;
    let columns = raw.columns();
    let factors = first.factors.len();
    let all = |pick: fn(&hhra::global::sobol::Index) -> f64| {
        first
            .phi2
            .iter()
            .chain(&first.metrics)
            .flat_map(move |row| row.iter().map(pick))
            .collect::<Vec<f64>>()
    };
    write_f64(&dir.join("hhra_s1.bin"), all(|i| i.s1))?;
    write_f64(&dir.join("hhra_st.bin"), all(|i| i.st))?;
    let names: Vec<String> = inputs
        .iter()
        .map(|p| format!("\"{}\"", p.info().key))
        .collect();
    let groups: Vec<String> = review
        .global
        .groups
        .iter()
        .map(|g| {
            let keys: Vec<String> = g.iter().map(|p| format!("\"{}\"", p.info().key)).collect();
            format!("[{}]", keys.join(", "))
        })
        .collect();
    let meta = format!(
        "{{\"base\": {BASE}, \"columns\": {columns}, \"factors\": {factors}, \"names\": [{}], \"groups\": [{}], \"slots\": {}, \"agreement\": {AGREEMENT:e}}}\n",
        names.join(", "),
        groups.join(", "),
        design.slots()
    );
    std::fs::write(dir.join("meta.json"), meta).map_err(|e| e.to_string())?;
    let python = python_env("SALib", &SALIB)?;
    let mut c = Command::new(python);
    c.arg(root.join("xtask/salib_check.py")).arg(&dir);
    run("SALib sobol.analyze on hhra's outputs", c)?;

    // an independent scramble against the first run's intervals
    let mut other = review.clone();
    other.global.seed = review.global.seed.wrapping_add(1_000_003);
    let (_, second) = run_global(&Plan {
        settings: &other.global,
        ..plan
    })?;
    let (mut pairs, mut s1_in, mut st_in, mut both_in) = (0usize, 0usize, 0usize, 0usize);
    let mut ratios = Vec::new();
    for (k, row) in first.phi2.iter().enumerate() {
        for (f, a) in row.iter().enumerate().take(first.inputs) {
            if a.st.is_nan() || a.st < 0.01 {
                continue;
            }
            let b = second.phi2[k][f];
            let s1 = (a.s1_lo..=a.s1_hi).contains(&b.s1);
            let st = (a.st_lo..=a.st_hi).contains(&b.st);
            pairs += 1;
            s1_in += usize::from(s1);
            st_in += usize::from(st);
            both_in += usize::from(s1 && st);
            ratios.push((b.st - a.st).abs() / (a.st_hi - a.st));
        }
    }
    let share = |n: usize| n as f64 / pairs as f64;
    ratios.sort_by(f64::total_cmp);
    let median = ratios.get(ratios.len() / 2).copied().unwrap_or(0.0);
    eprintln!(
        "salib-check: the second scramble's |ΔST| is {median:.3} of the first's 95% half-width at the median, {:.3} at most",
        ratios.last().copied().unwrap_or(0.0)
    );
    // the same numbers twice would pass the coverage by construction
    if median.is_nan() || median <= 0.0 {
        return Err(
            "the second scramble gives the first run's indices: it is not independent".into(),
        );
    }
    eprintln!(
        "salib-check: an independent scramble, {pairs} (parameter, time) pairs with ST >= 0.01: S1 within the first run's 95% interval for {:.1}%, ST for {:.1}%, both for {:.1}% (bar {:.0}%)",
        100.0 * share(s1_in),
        100.0 * share(st_in),
        100.0 * share(both_in),
        100.0 * COVERAGE
    );
    if pairs < 100 || share(both_in) < COVERAGE {
        return Err(format!(
            "an independent scramble lands within the intervals for {:.1}% of {pairs} pairs only",
            100.0 * share(both_in)
        ));
    }
    eprintln!("salib-check: passed");
    Ok(())
}
