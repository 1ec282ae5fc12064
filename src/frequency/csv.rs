//! The frequency study's CSV files: `frequency.csv` (one row per frequency) and
//! `bandwidth.csv` (each metric's value, then its relative sensitivity to every parameter).

use std::io::Write;

use super::FrequencyResponse;
use crate::format::num;
use crate::params::{N_PARAMS, ParamId};

/// Header of `frequency.csv`: gain relative to the commanded amplitude, phase of φ2
/// relative to u (negative: behind), the distortion, the linearized model beside, and the
/// periods discarded before the measured one.
pub const FREQUENCY_HEADER: &str =
    "freq_hz,gain_db,phase_deg,distortion_pct,linear_gain_db,linear_phase_deg,periods_discarded";

/// Header of `bandwidth.csv`: a row per metric with `param` empty, then one per parameter
/// (the keys of data/params/paper.toml) with `relative` = α ∂m/∂α.
pub const BANDWIDTH_HEADER: &str = "metric,value,param,relative";

/// Writes `frequency.csv`.
pub fn write_frequency(mut w: impl Write, r: &FrequencyResponse) -> std::io::Result<()> {
    writeln!(w, "{FREQUENCY_HEADER}")?;
    for (p, (lg, lp)) in r.points.iter().zip(&r.linear) {
        writeln!(
            w,
            "{},{},{},{},{},{},{}",
            num(p.freq_hz),
            num(p.gain_db),
            num(p.phase_deg),
            num(p.distortion_pct),
            num(*lg),
            num(*lp),
            p.discarded
        )?;
    }
    Ok(())
}

/// Writes `bandwidth.csv`; a metric the grid holds no crossing for has an empty value.
pub fn write_bandwidth(mut w: impl Write, r: &FrequencyResponse) -> std::io::Result<()> {
    writeln!(w, "{BANDWIDTH_HEADER}")?;
    for m in &r.metrics {
        writeln!(w, "{},{},,", m.name, num(m.value))?;
        for (id, rel) in ParamId::ALL.iter().zip(&m.relative) {
            writeln!(
                w,
                "{},{},{},{}",
                m.name,
                num(m.value),
                id.info().key,
                num(*rel)
            )?;
        }
    }
    Ok(())
}

/// Header of `frequency_review.csv`: each judged metric's nominal value, first-order σ,
/// the Monte Carlo summary, the limit, margin, yield (with its 95% Wilson interval) and
/// verdict.
pub const FREQUENCY_REVIEW_HEADER: &str = "metric,nominal,sigma_first,mc_mean,mc_sigma,mc_p01,mc_p99,min,max,margin,yield,yield_lo,yield_hi,verdict,mc_used,mc_failed,mc_no_value,samples_to_decide,target_yield";

/// Header of `frequency_contributions.csv`: each parameter's first-order effect
/// ∂m/∂α σ on each judged metric and its share of σ².
pub const FREQUENCY_CONTRIBUTIONS_HEADER: &str = "metric,param,effect,share";

/// Header of `frequency_band.csv`: the measured gain and phase with their first-order σ.
pub const FREQUENCY_BAND_HEADER: &str = "freq_hz,gain_db,gain_sigma_db,phase_deg,phase_sigma_deg";

/// Writes the review's three files into `dir`.
pub fn write_frequency_review(
    dir: &std::path::Path,
    r: &super::review::FrequencyReview,
) -> Result<(), crate::error::Error> {
    use crate::io::with_file;
    with_file(&dir.join("frequency_review.csv"), |w| {
        writeln!(w, "{FREQUENCY_REVIEW_HEADER}")?;
        for m in &r.metrics {
            let opt = |v: Option<f64>| v.map_or(String::new(), num);
            let (y, lo, hi) = m
                .yield_mc
                .map_or((None, None, None), |(a, b, c)| (Some(a), Some(b), Some(c)));
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                m.name,
                num(m.nominal),
                num(m.sigma_first),
                num(m.mc.mean),
                num(m.mc.sigma),
                num(m.mc.p01),
                num(m.mc.p99),
                opt(m.limit.min),
                opt(m.limit.max),
                num(m.margin),
                opt(y),
                opt(lo),
                opt(hi),
                m.verdict.name(),
                crate::format::evidence_fields(&m.counts, m.samples_to_decide, r.target_yield)
            )?;
        }
        Ok(())
    })?;
    with_file(&dir.join("frequency_contributions.csv"), |w| {
        writeln!(w, "{FREQUENCY_CONTRIBUTIONS_HEADER}")?;
        for m in &r.metrics {
            let shares = crate::stats::shares_of(&crate::stats::variance_parts(
                m.effects.iter().copied(),
                [1.0; N_PARAMS],
            ));
            for ((id, e), share) in ParamId::ALL.iter().zip(&m.effects).zip(shares) {
                if *e != 0.0 {
                    writeln!(w, "{},{},{},{}", m.name, id.info().key, num(*e), num(share))?;
                }
            }
        }
        Ok(())
    })?;
    with_file(&dir.join("frequency_band.csv"), |w| {
        writeln!(w, "{FREQUENCY_BAND_HEADER}")?;
        for (p, (sg, sp)) in r.response.points.iter().zip(&r.band) {
            writeln!(
                w,
                "{},{},{},{},{}",
                num(p.freq_hz),
                num(p.gain_db),
                num(*sg),
                num(p.phase_deg),
                num(*sp)
            )?;
        }
        Ok(())
    })?;
    Ok(())
}
