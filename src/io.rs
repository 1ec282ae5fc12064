//! CSV output: one function per file the CLI and `cargo xtask reproduce` write, so that both
//! write the same columns from the same result types ([`write_study`] writes them all for a
//! [`Study`]). Every header here is a contract with the programs that read these files.

use std::io::Write;
use std::path::Path;

use crate::condition::Condition;
use crate::error::Error;
use crate::metrics::StepMetrics;
use crate::params::{AuxId, ParamId, Params};
use crate::sensitivity::Sensitivities;
use crate::sensitivity::second_order::{ASYMMETRY_WARNING, Check, SecondOrder, pair_index};
use crate::solver::Solution;
use crate::study::Study;

/// Header of a simulation CSV.
pub const SIMULATION_HEADER: &str = "t_s,phi2_rad,dphi2_rad_s,xv_m,dxv_m_s,p1_pa,p2_pa";

/// Writes a solution of the HHRA model: one row per output time.
pub fn write_simulation_csv(mut w: impl Write, solution: &Solution) -> std::io::Result<()> {
    writeln!(w, "{SIMULATION_HEADER}")?;
    for (k, t) in solution.t.iter().enumerate() {
        write!(w, "{t:e}")?;
        for v in solution.state(k) {
            write!(w, ",{v:e}")?;
        }
        writeln!(w)?;
    }
    Ok(())
}

/// Header of a metrics CSV.
pub const METRICS_HEADER: &str = "condition,amplitude_deg,load_nm,rise_time_s,overshoot_pct,settling_time_s,final_phi2_rad,final_error_rad,peak_p1_pa,peak_p2_pa,final_error_deg,peak_pressure_mpa,min_pressure_mpa";

/// One metrics row (without newline).
pub fn metrics_row(condition: &str, amplitude_deg: f64, load_nm: f64, m: &StepMetrics) -> String {
    format!(
        "{condition},{amplitude_deg},{load_nm},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
        m.rise_time_s,
        m.overshoot_pct,
        m.settling_time_s,
        m.final_phi2_rad,
        m.final_error_rad,
        m.peak_p1_pa,
        m.peak_p2_pa,
        m.final_error_deg,
        m.peak_pressure_mpa,
        m.min_pressure_mpa
    )
}

/// The text of the file at `path`, or an [`Error::Io`] naming it.
pub fn read_text(path: &Path) -> Result<String, Error> {
    std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Creates a file (and its parent directories) and hands a buffered writer to `f`.
pub fn with_file(
    path: &Path,
    f: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<(), Error> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(io)?;
    }
    let mut w = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    f(&mut w).and_then(|_| w.flush()).map_err(io)
}

/// Header of `indices.csv`.
pub const INDICES_HEADER: &str =
    "condition,amplitude_deg,load_nm,index,name,symbol,ie_rad_s,rank,ratio_to_top";

/// Rows of `indices.csv` for one condition: one per parameter, in Table 1's order.
pub fn indices_rows(condition: &Condition, s: &Sensitivities) -> Vec<String> {
    let ranking = s.ranking();
    s.params
        .iter()
        .map(|p| {
            let r = ranking.iter().find(|r| r.param == *p).expect("ranked");
            format!(
                "{},{},{},{},{},{},{:e},{},{:e}",
                condition.id(),
                condition.amplitude_deg,
                condition.load_nm,
                p.number(),
                p.info().key,
                p.info().symbol,
                r.ie,
                r.rank,
                r.ratio_to_top
            )
        })
        .collect()
}

/// Writes δφ2 = λ_{1,j} δα_j for every parameter: `t_s` then one column per parameter.
pub fn write_dphi2_csv(mut w: impl Write, s: &Sensitivities) -> std::io::Result<()> {
    write!(w, "t_s")?;
    for p in &s.params {
        write!(w, ",{}", p.info().key)?;
    }
    writeln!(w)?;
    let columns: Vec<Vec<f64>> = (0..s.params.len()).map(|j| s.delta_phi2(j)).collect();
    for (k, t) in s.t.iter().enumerate() {
        write!(w, "{t:e}")?;
        for c in &columns {
            write!(w, ",{:e}", c[k])?;
        }
        writeln!(w)?;
    }
    Ok(())
}

/// Writes lines to a file.
pub fn write_lines(path: &Path, lines: &[String]) -> Result<(), Error> {
    with_file(path, |w| {
        for line in lines {
            writeln!(w, "{line}")?;
        }
        Ok(())
    })
}

/// Header of `rise_time_sensitivity.csv`.
pub const RISE_TIME_HEADER: &str = "condition,index,name,delta_rise_time_ms";

/// Rows of `rise_time_sensitivity.csv` for one condition: the first-order change of the
/// 90% rise time for +δα of each of `params` ([`crate::metrics::rise_time_changes`], in s).
pub fn rise_time_rows(condition: &Condition, params: &[ParamId], changes: &[f64]) -> Vec<String> {
    params
        .iter()
        .zip(changes.iter().copied())
        .map(|(p, d)| {
            format!(
                "{},{},{},{:e}",
                condition.id(),
                p.number(),
                p.info().key,
                d * 1e3
            )
        })
        .collect()
}

/// Header of `interactions_<N>.csv`.
pub const INTERACTIONS_HEADER: &str = "i,j,name_i,name_j,ie2_rad_s";

/// Rows of `interactions_<N>.csv`: I_ij of every pair i ≤ j.
pub fn interaction_rows(so: &SecondOrder) -> Vec<String> {
    let (p, params) = (so.p(), &so.first.params);
    (0..p)
        .flat_map(|i| (i..p).map(move |j| (i, j)))
        .map(|(i, j)| {
            format!(
                "{},{},{},{},{:e}",
                params[i].number(),
                params[j].number(),
                params[i].info().key,
                params[j].info().key,
                so.interaction[pair_index(i, j, p)]
            )
        })
        .collect()
}

/// Header of `verify_<N>.csv`.
pub const VERIFY_HEADER: &str = "param,fraction,t_s,direct_rad,first_order_rad,second_order_rad";

/// Rows of `verify_<N>.csv`: every re-simulation check on the output grid `t`.
pub fn verify_rows(t: &[f64], checks: &[Check]) -> Vec<String> {
    checks
        .iter()
        .flat_map(|ch| {
            t.iter().enumerate().map(move |(k, t)| {
                format!(
                    "{},{},{t:e},{:e},{:e},{:e}",
                    ch.param.info().key,
                    ch.fraction,
                    ch.direct[k],
                    ch.first_order[k],
                    ch.second_order[k]
                )
            })
        })
        .collect()
}

/// Header of `verify_summary.csv`.
pub const VERIFY_SUMMARY_HEADER: &str = "condition,param,fraction,max_error_first_rad,max_error_second_rad,int_error_first_rad_s,int_error_second_rad_s,int_abs_direct_rad_s";

/// Rows of `verify_summary.csv` for one condition.
pub fn verify_summary_rows(condition: &Condition, checks: &[Check]) -> Vec<String> {
    checks
        .iter()
        .map(|ch| {
            format!(
                "{},{},{},{:e},{:e},{:e},{:e},{:e}",
                condition.id(),
                ch.param.info().key,
                ch.fraction,
                ch.max_error_first,
                ch.max_error_second,
                ch.integrated_error_first,
                ch.integrated_error_second,
                ch.integrated_abs_direct
            )
        })
        .collect()
}

/// Header of `hessian_check.csv`.
pub const HESSIAN_CHECK_HEADER: &str = "condition,columns,steps,asymmetry,trusted";

/// The row of `hessian_check.csv` for one condition: whether the Hessian columns' two
/// estimates of μ agree within [`ASYMMETRY_WARNING`].
pub fn hessian_check_row(condition: &Condition, so: &SecondOrder) -> String {
    format!(
        "{},{},{},{:e},{}",
        condition.id(),
        so.columns,
        so.stats.steps,
        so.asymmetry,
        so.asymmetry <= ASYMMETRY_WARNING
    )
}

/// Table 1 and the auxiliary parameters of `p` with the paper's values beside, as the CSV
/// of `hhra params --csv` (`kind,index,name,symbol,unit,group,value,paper_value,description`).
pub fn params_csv(p: &Params) -> String {
    let paper = Params::paper();
    let mut s = String::from("kind,index,name,symbol,unit,group,value,paper_value,description\n");
    for id in ParamId::ALL {
        let i = id.info();
        s += &format!(
            "alpha,{},{},{},{},{},{:e},{:e},\"{}\"\n",
            id.number(),
            i.key,
            i.symbol,
            i.unit,
            i.group.name(),
            p.get(id),
            paper.get(id),
            i.description
        );
    }
    for id in AuxId::ALL {
        let i = id.info();
        s += &format!(
            "aux,,{},{},{},auxiliary,{:e},{:e},\"{}\"\n",
            i.key,
            i.symbol,
            i.unit,
            p.aux(id),
            paper.aux(id),
            i.description
        );
    }
    s
}

/// Header of `indices2.csv`: `indices.csv`'s and the second-order index.
pub fn indices2_header() -> String {
    format!("{INDICES_HEADER},ie_second_order_rad_s")
}

/// Rows of `indices2.csv` for one condition: `indices.csv`'s row of each parameter and its
/// I_E2.
pub fn indices2_rows(condition: &Condition, so: &SecondOrder) -> Vec<String> {
    indices_rows(condition, &so.first)
        .into_iter()
        .zip(&so.ie2)
        .map(|(row, ie2)| format!("{row},{ie2:e}"))
        .collect()
}

/// Writes the per-condition second-order files into `dir`: `interactions_<N>.csv` and
/// `verify_<N>.csv`.
pub fn write_second_order_files(
    dir: &Path,
    condition: &Condition,
    so: &SecondOrder,
    checks: &[Check],
) -> Result<(), Error> {
    let id = condition.id();
    let mut rows = vec![INTERACTIONS_HEADER.to_string()];
    rows.extend(interaction_rows(so));
    write_lines(&dir.join(format!("interactions_{id}.csv")), &rows)?;
    let mut rows = vec![VERIFY_HEADER.to_string()];
    rows.extend(verify_rows(&so.first.t, checks));
    write_lines(&dir.join(format!("verify_{id}.csv")), &rows)
}

/// Writes every file of a study into `dir` (created if missing): `params.csv`,
/// `metrics.csv`, `sim_<N>.csv`, `indices.csv`, `dphi2_<N>.csv`,
/// `rise_time_sensitivity.csv`, and with second order `interactions_<N>.csv`,
/// `indices2.csv`, `verify_<N>.csv`, `verify_summary.csv` and `hessian_check.csv`: the
/// same files, with the same columns, as `hhra simulate`, `sensitivity` and `second-order`
/// write.
pub fn write_study(study: &Study, dir: &Path) -> Result<(), Error> {
    let file = |name: &str| dir.join(name);
    with_file(&file("params.csv"), |w| {
        w.write_all(params_csv(&study.params).as_bytes())
    })?;
    let mut metrics = vec![METRICS_HEADER.to_string()];
    let mut indices = vec![INDICES_HEADER.to_string()];
    let mut rise = vec![RISE_TIME_HEADER.to_string()];
    let mut indices2 = vec![indices2_header()];
    let mut summary = vec![VERIFY_SUMMARY_HEADER.to_string()];
    let mut hessian = vec![HESSIAN_CHECK_HEADER.to_string()];
    for r in &study.runs {
        let (c, id) = (&r.condition, r.condition.id());
        metrics.push(metrics_row(&id, c.amplitude_deg, c.load_nm, &r.metrics));
        with_file(&file(&format!("sim_{id}.csv")), |w| {
            write_simulation_csv(w, &r.solution)
        })?;
        indices.extend(indices_rows(c, &r.sensitivities));
        rise.extend(rise_time_rows(
            c,
            &r.sensitivities.params,
            &r.rise_time_changes,
        ));
        with_file(&file(&format!("dphi2_{id}.csv")), |w| {
            write_dphi2_csv(w, &r.sensitivities)
        })?;
        if let Some(second) = &r.second {
            let so = &second.hessian;
            write_second_order_files(dir, c, so, &second.checks)?;
            indices2.extend(indices2_rows(c, so));
            summary.extend(verify_summary_rows(c, &second.checks));
            hessian.push(hessian_check_row(c, so));
        }
    }
    write_lines(&file("metrics.csv"), &metrics)?;
    write_lines(&file("indices.csv"), &indices)?;
    write_lines(&file("rise_time_sensitivity.csv"), &rise)?;
    if study.runs.iter().any(|r| r.second.is_some()) {
        write_lines(&file("indices2.csv"), &indices2)?;
        write_lines(&file("verify_summary.csv"), &summary)?;
        write_lines(&file("hessian_check.csv"), &hessian)?;
    }
    Ok(())
}
