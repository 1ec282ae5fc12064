//! CSV output of simulations.

use std::io::Write;
use std::path::Path;

use crate::condition::Condition;
use crate::error::Error;
use crate::metrics::StepMetrics;
use crate::sensitivity::Sensitivities;
use crate::solver::Solution;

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
pub const METRICS_HEADER: &str = "condition,amplitude_deg,load_nm,rise_time_s,overshoot_pct,settling_time_s,final_phi2_rad,final_error_rad,peak_p1_pa,peak_p2_pa";

/// One metrics row (without newline).
pub fn metrics_row(condition: &str, amplitude_deg: f64, load_nm: f64, m: &StepMetrics) -> String {
    format!(
        "{condition},{amplitude_deg},{load_nm},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
        m.rise_time_s,
        m.overshoot_pct,
        m.settling_time_s,
        m.final_phi2_rad,
        m.final_error_rad,
        m.peak_p1_pa,
        m.peak_p2_pa
    )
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
                condition
                    .number
                    .map_or("user".to_string(), |n| n.to_string()),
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
