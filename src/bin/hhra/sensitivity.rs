//! `hhra sensitivity` and `hhra second-order`: first- and second-order sensitivities of all 23 parameters to CSV.

use std::path::PathBuf;

use crate::common::*;
use clap::Args;
use hhra::io::with_file;
use hhra::solver::{Method, SolveOptions};

#[derive(Args)]
pub(crate) struct SensitivityArgs {
    #[command(flatten)]
    pub(crate) common: Common,
    /// Relative perturbation δα/α for δx and I_E (eq. 22).
    #[arg(long, default_value_t = 0.1)]
    pub(crate) perturbation: f64,
    /// Let only the state steer the step size (default: state and sensitivities). Faster,
    /// but those steps need not be stable for the sensitivities: for comparisons only.
    #[arg(long)]
    pub(crate) states_only_error_control: bool,
    /// Output directory; created (with its parents) if missing.
    #[arg(long)]
    pub(crate) out: PathBuf,
}

impl SensitivityArgs {
    /// The sensitivity options asked for, with `rtol` and `method` unless --rtol and
    /// --method were given.
    pub(crate) fn options(
        &self,
        rtol: f64,
        method: Method,
    ) -> hhra::sensitivity::SensitivityOptions {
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

pub(crate) fn sensitivity(args: &SensitivityArgs) -> Result<(), String> {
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

pub(crate) fn second_order(args: &SensitivityArgs) -> Result<(), String> {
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
