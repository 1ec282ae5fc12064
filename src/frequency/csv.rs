//! The frequency study's CSV files: `frequency.csv` (one row per frequency) and
//! `bandwidth.csv` (each metric's value, then its relative sensitivity to every parameter).

use std::io::Write;

use super::FrequencyResponse;
use crate::params::ParamId;
use crate::review::csv::num;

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
