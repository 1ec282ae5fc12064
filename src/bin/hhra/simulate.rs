//! `hhra simulate`: the step response (or another input's) to CSV, with its metrics.

use std::path::{Path, PathBuf};

use crate::common::*;
use clap::Args;
use hhra::condition::Condition;
use hhra::io::{METRICS_HEADER, metrics_row, with_file, write_simulation_csv};
use hhra::metrics::StepMetrics;
use hhra::solver::{Method, SolveOptions, solve};

#[derive(Args)]
pub(crate) struct SimulateArgs {
    #[command(flatten)]
    pub(crate) common: Common,
    /// Output CSV (a directory with `--condition all`); missing directories are created.
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
}

pub(crate) fn simulate(args: &SimulateArgs) -> Result<(), String> {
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
            let (worst, at_end) = hhra::metrics::tracking_error(model, &sol);
            println!(
                "{}: max |u − φ2| = {:.4}° , u − φ2 at the horizon = {:.4}° ({} steps, {} RHS evaluations)",
                c.label(),
                worst.to_degrees(),
                at_end.to_degrees(),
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
