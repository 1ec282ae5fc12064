//! The global analysis's CSV files (`hhra global --out DIR`): one writer per file, the
//! headers are contracts. Numbers in full precision (`{:e}`), an empty field for a
//! quantity that does not exist (an index at t = 0, where φ2 has no variance).

use std::io::Write;
use std::path::Path;

use super::GlobalResult;
use super::sobol::Index;
use crate::error::Error;
use crate::format::num;
use crate::io::with_file;
use crate::metrics::Metric;

/// Header of `sobol_<N>.csv`: `share` is the nominal first-order variance share.
pub const SOBOL_HEADER: &str = "t_s,param,s1,s1_lo,s1_hi,st,st_lo,st_hi,share,variance";
/// Header of `sobol_metrics.csv`.
pub const SOBOL_METRICS_HEADER: &str =
    "condition,metric,param,s1,s1_lo,s1_hi,st,st_lo,st_hi,share,variance";
/// Header of `dgsm_<N>.csv`: ν in (rad per SI unit of the parameter)², radians for
/// angles; `bound` is C ν / V, the bound on `st`.
pub const DGSM_HEADER: &str = "t_s,param,nu,bound,nu_lo,nu_hi,bound_hi,st";

fn index_fields(i: &Index) -> String {
    [i.s1, i.s1_lo, i.s1_hi, i.st, i.st_lo, i.st_hi]
        .map(num)
        .join(",")
}

/// Writes `sobol_<N>.csv` of one condition.
pub fn write_sobol(w: &mut dyn Write, r: &GlobalResult) -> std::io::Result<()> {
    writeln!(w, "{SOBOL_HEADER}")?;
    for (k, t) in r.t.iter().enumerate() {
        for (f, name) in r.factors.iter().enumerate() {
            writeln!(
                w,
                "{t:e},{name},{},{},{}",
                index_fields(&r.phi2[k][f]),
                num(r.phi2_share[k][f]),
                num(r.phi2_variance[k])
            )?;
        }
    }
    Ok(())
}

/// The rows of `sobol_metrics.csv` for one condition.
pub fn sobol_metric_rows(r: &GlobalResult, variance: &[f64]) -> Vec<String> {
    let mut rows = Vec::new();
    for m in Metric::ALL {
        for (f, name) in r.factors.iter().enumerate() {
            rows.push(format!(
                "{},{},{name},{},{},{}",
                r.condition,
                m.key(),
                index_fields(&r.metrics[m.index()][f]),
                num(r.metric_share[m.index()][f]),
                num(variance[m.index()])
            ));
        }
    }
    rows
}

/// Writes `dgsm_<N>.csv` of one condition.
pub fn write_dgsm(w: &mut dyn Write, r: &GlobalResult) -> std::io::Result<()> {
    writeln!(w, "{DGSM_HEADER}")?;
    for (k, t) in r.t.iter().enumerate() {
        for i in 0..r.inputs {
            writeln!(
                w,
                "{t:e},{},{},{},{},{},{},{}",
                r.factors[i],
                num(r.dgsm.nu[k][i]),
                num(r.bound[k][i]),
                num(r.dgsm.nu_lo[k][i]),
                num(r.dgsm.nu_hi[k][i]),
                num(r.bound_hi[k][i]),
                num(r.phi2[k][i].st)
            )?;
        }
    }
    Ok(())
}

/// Writes every file of the global analysis of `results` (one per condition) into `dir`.
pub fn write_global(dir: &Path, results: &[GlobalResult]) -> Result<(), Error> {
    for r in results {
        with_file(&dir.join(format!("sobol_{}.csv", r.condition)), |w| {
            write_sobol(w, r)
        })?;
        with_file(&dir.join(format!("dgsm_{}.csv", r.condition)), |w| {
            write_dgsm(w, r)
        })?;
    }
    with_file(&dir.join("sobol_metrics.csv"), |w| {
        writeln!(w, "{SOBOL_METRICS_HEADER}")?;
        for r in results {
            for row in sobol_metric_rows(r, &r.metric_variance) {
                writeln!(w, "{row}")?;
            }
        }
        Ok(())
    })
}
