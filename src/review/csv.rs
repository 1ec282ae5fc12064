//! The review's CSV files (`hhra review --out DIR`): one writer per file, the headers are
//! contracts with the programs that read them. Numbers are written in full precision
//! (`{:e}`), a quantity not computed is an empty field.

use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

use super::assess::ConditionReview;
use crate::error::Error;
use crate::format::{evidence_fields, num, opt, text};
use crate::io::with_file;
use crate::metrics::Metric;

/// Header of `metric_sensitivities.csv`.
pub const METRIC_SENSITIVITIES_HEADER: &str =
    "condition,metric,param,nominal,d_metric_d_alpha,relative,flag";
/// Header of `tolerance.csv`.
pub const TOLERANCE_HEADER: &str = "condition,metric,nominal,sigma_first,mean_second,sigma_second,mc_mean,mc_sigma,mc_p01,mc_p99,worst_low,worst_high,limit_min,limit_max,verdict,yield_mc,yield_mc_lo,yield_mc_hi,margin,trust,flag,mc_used,mc_failed,mc_no_value,samples_to_decide,target_yield,worst_low_error,worst_high_error,flag_reason";
/// Header of `band_<N>.csv`.
pub const BAND_HEADER: &str = "t_s,nominal_rad,sigma_first_rad,mean_second_rad,sigma_second_rad,mc_mean_rad,mc_sigma_rad,mc_p01_rad,mc_p99_rad";
/// Header of `comparison.csv` (`--baseline`).
pub const COMPARISON_HEADER: &str = "condition,metric,nominal,baseline_nominal,delta_nominal,sigma_first,baseline_sigma_first,mc_sigma,baseline_mc_sigma,yield_mc,baseline_yield_mc,delta_yield_mc,verdict,baseline_verdict";
/// Header of `calibration.csv` (a review with `[calibration]` only): the calibrated
/// block's share of each differentiable metric's first-order variance, in percent, the
/// rest of `contributions.csv`'s.
pub const CALIBRATION_SHARE_HEADER: &str = "condition,metric,calibration_share_pct";
/// Header of `calibrated.csv` (a review with `[calibration]` only): the block's
/// parameters, their estimates (the nominal values reviewed) and the σ of ln α.
pub const CALIBRATED_HEADER: &str = "param,estimate,sigma_ln,unit,from";
/// Header of `contributions.csv`.
pub const CONTRIBUTIONS_HEADER: &str = "condition,metric,param,share_pct";

/// Rows of `metric_sensitivities.csv` for one condition: ∂m/∂α per unit of the parameter
/// file (per degree for angles) and α ∂m/∂α in the metric's unit.
pub fn metric_sensitivity_rows(r: &ConditionReview) -> Vec<String> {
    let ms = &r.sensitivities;
    let mut rows = Vec::new();
    for (i, reading) in ms.readings.iter().enumerate() {
        for (j, p) in ms.params.iter().enumerate() {
            let g = ms.gradient[i][j];
            let per_file_unit = if p.info().degrees { g.to_radians() } else { g };
            rows.push(format!(
                "{},{},{},{},{},{},{}",
                r.number,
                reading.metric.key(),
                p.info().key,
                num(reading.value),
                num(per_file_unit),
                num(ms.relative(reading.metric, j, &r.model)),
                reading.flag.map_or("", |f| f.code())
            ));
        }
    }
    rows
}

/// Rows of `tolerance.csv` for one condition (empty fields where a quantity does not exist,
/// e.g. the σ of a flagged metric).
pub fn tolerance_rows(r: &ConditionReview) -> Vec<String> {
    r.metrics
        .iter()
        .map(|m| {
            let (y, lo, hi) = m.yield_mc.map_or((None, None, None), |(y, lo, hi)| {
                (Some(y), Some(lo), Some(hi))
            });
            let mut row = format!("{},{}", r.number, m.metric.key());
            for v in [m.nominal, m.sigma_first, m.mean_second, m.sigma_second] {
                let _ = write!(row, ",{}", num(v));
            }
            for v in [
                m.mc.mean, m.mc.sigma, m.mc.p01, m.mc.p99, m.worst.0, m.worst.1,
            ] {
                let _ = write!(row, ",{}", num(v));
            }
            let _ = write!(
                row,
                ",{},{},{},{},{},{},{},{},{}",
                opt(m.limit.min),
                opt(m.limit.max),
                m.verdict.name(),
                opt(y),
                opt(lo),
                opt(hi),
                num(m.margin),
                m.trust.name(),
                m.flag.map_or("", |f| f.code())
            );
            let _ = write!(
                row,
                ",{},{},{},{}",
                evidence_fields(&m.counts, m.samples_to_decide, r.target_yield),
                text(m.worst_error[0].as_deref().unwrap_or("")),
                text(m.worst_error[1].as_deref().unwrap_or("")),
                text(&m.flag.map_or(String::new(), |f| f.to_string()))
            );
            row
        })
        .collect()
}

/// Rows of `comparison.csv`: the candidate design's metrics, bands and yields beside the
/// baseline's at the same condition, and the differences (candidate − baseline).
pub fn comparison_rows(candidate: &ConditionReview, baseline: &ConditionReview) -> Vec<String> {
    candidate
        .metrics
        .iter()
        .zip(&baseline.metrics)
        .map(|(c, b)| {
            let y = |m: &super::assess::MetricReview| m.yield_mc.map_or(f64::NAN, |y| y.0);
            format!(
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                candidate.number,
                c.metric.key(),
                num(c.nominal),
                num(b.nominal),
                num(c.nominal - b.nominal),
                num(c.sigma_first),
                num(b.sigma_first),
                num(c.mc.sigma),
                num(b.mc.sigma),
                num(y(c)),
                num(y(b)),
                num(y(c) - y(b)),
                c.verdict.name(),
                b.verdict.name()
            )
        })
        .collect()
}

/// Writes `comparison.csv` for the candidate's and the baseline's reviews of the same
/// conditions.
pub fn write_comparison(
    path: &Path,
    candidate: &[ConditionReview],
    baseline: &[ConditionReview],
) -> Result<(), Error> {
    with_file(path, |w| {
        writeln!(w, "{COMPARISON_HEADER}")?;
        for (c, b) in candidate.iter().zip(baseline) {
            for row in comparison_rows(c, b) {
                writeln!(w, "{row}")?;
            }
        }
        Ok(())
    })
}

/// Writes `band_<N>.csv`: φ2's nominal, first-order σ, second-order mean and σ, and Monte
/// Carlo summary per time.
pub fn write_band(mut w: impl Write, r: &ConditionReview) -> std::io::Result<()> {
    writeln!(w, "{BAND_HEADER}")?;
    for (k, t) in r.bands.t.iter().enumerate() {
        let mc = &r.mc_phi2[k];
        let (mean2, sigma2) = r
            .second
            .as_ref()
            .map_or((f64::NAN, f64::NAN), |s| (s.mean[k], s.sigma[k]));
        writeln!(
            w,
            "{t:e},{},{},{},{},{},{},{},{}",
            num(r.nominal_phi2[k]),
            num(r.bands.phi2_sigma[k]),
            num(mean2),
            num(sigma2),
            num(mc.mean),
            num(mc.sigma),
            num(mc.p01),
            num(mc.p99)
        )?;
    }
    Ok(())
}

/// Rows of `contributions.csv` for one condition: each toleranced parameter's share of
/// each differentiable metric's first-order variance, in percent.
pub fn contribution_rows(r: &ConditionReview) -> Vec<String> {
    let ms = &r.sensitivities;
    let mut rows = Vec::new();
    for metric in Metric::ALL {
        let share = &r.bands.share[metric.index()];
        if ms.readings[metric.index()].flag.is_some() {
            continue;
        }
        for (j, p) in ms.params.iter().enumerate() {
            rows.push(format!(
                "{},{},{},{}",
                r.number,
                metric.key(),
                p.info().key,
                num(100.0 * share[j])
            ));
        }
    }
    rows
}

/// Rows of `calibration.csv` for one condition.
pub fn calibration_share_rows(r: &ConditionReview) -> Vec<String> {
    Metric::ALL
        .into_iter()
        .filter(|m| r.sensitivities.readings[m.index()].flag.is_none())
        .map(|m| {
            format!(
                "{},{},{}",
                r.number,
                m.key(),
                num(100.0 * r.bands.calibration_share[m.index()])
            )
        })
        .collect()
}

/// Writes every file of a review into `dir`: the tables of all conditions' `reviews` and
/// a band file per condition.
pub fn write_review(dir: &Path, reviews: &[ConditionReview]) -> Result<(), Error> {
    let table = |name: &str, header: &str, rows: fn(&ConditionReview) -> Vec<String>| {
        with_file(&dir.join(name), |w| {
            writeln!(w, "{header}")?;
            for r in reviews {
                for row in rows(r) {
                    writeln!(w, "{row}")?;
                }
            }
            Ok(())
        })
    };
    table(
        "metric_sensitivities.csv",
        METRIC_SENSITIVITIES_HEADER,
        metric_sensitivity_rows,
    )?;
    table("tolerance.csv", TOLERANCE_HEADER, tolerance_rows)?;
    table("contributions.csv", CONTRIBUTIONS_HEADER, contribution_rows)?;
    if let Some(c) = reviews.first().and_then(|r| r.calibration.as_ref()) {
        table(
            "calibration.csv",
            CALIBRATION_SHARE_HEADER,
            calibration_share_rows,
        )?;
        with_file(&dir.join("calibrated.csv"), |w| {
            writeln!(w, "{CALIBRATED_HEADER}")?;
            for (b, id) in c.params.iter().enumerate() {
                writeln!(
                    w,
                    "{},{},{},{},{}",
                    id.info().key,
                    num(c.estimate[b]),
                    num(c.covariance[b][b].sqrt()),
                    id.info().unit,
                    text(&c.from.display().to_string())
                )?;
            }
            Ok(())
        })?;
    }
    for r in reviews {
        with_file(&dir.join(format!("band_{}.csv", r.number)), |w| {
            write_band(w, r)
        })?;
    }
    Ok(())
}
