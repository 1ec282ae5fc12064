//! The frequency section's tables, as polars DataFrames built from the library's
//! [`FrequencyReview`] (`hhra::frequency::review`).
//!
//! [`FrequencyFrames::new`] makes the long tables: the grid (gain, phase, distortion, the
//! linearized model, the first-order σ; `frequency.parquet`), the judged metrics
//! (`frequency_metrics.parquet`) and each parameter's contribution
//! (`frequency_contributions.parquet`). [`FrequencyFrames::tables`] derives the report's
//! verdict table (with each metric's leading tolerance) and the sentences the section
//! opens with: the bandwidth, where the measured response leaves the linearized one, and
//! the verdicts.

use hhra::frequency::review::FrequencyReview;
use hhra::params::ParamId;
use polars::prelude::*;

use crate::tables::{Table, f64s, i64s, opt_i64s, ordered_inner_join, strs};

type R<T> = Result<T, String>;

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// Below this gain difference (dB) at every frequency the linearization "holds".
const HOLDS_DB: f64 = 0.1;

/// |e| (polars here has no `abs` feature).
fn abs(e: Expr) -> Expr {
    when(e.clone().lt(lit(0.0)))
        .then(lit(0.0) - e.clone())
        .otherwise(e)
}

/// The frequency review's long tables.
pub struct FrequencyFrames {
    /// One row per frequency.
    pub grid: DataFrame,
    /// One row per judged metric.
    pub metrics: DataFrame,
    /// One row per (metric, toleranced parameter).
    pub contributions: DataFrame,
    /// The sine and the samples, for the sentences.
    about: String,
}

impl FrequencyFrames {
    /// The long tables of `r`.
    pub fn new(r: &FrequencyReview) -> R<Self> {
        let p = &r.response.points;
        let grid = df!(
            "freq_hz" => p.iter().map(|m| m.freq_hz).collect::<Vec<_>>(),
            "gain_db" => p.iter().map(|m| m.gain_db).collect::<Vec<_>>(),
            "phase_deg" => p.iter().map(|m| m.phase_deg).collect::<Vec<_>>(),
            "distortion_pct" => p.iter().map(|m| m.distortion_pct).collect::<Vec<_>>(),
            "linear_gain_db" => r.response.linear.iter().map(|l| l.0).collect::<Vec<_>>(),
            "linear_phase_deg" => r.response.linear.iter().map(|l| l.1).collect::<Vec<_>>(),
            "gain_sigma_db" => r.band.iter().map(|b| b.0).collect::<Vec<_>>(),
            "phase_sigma_deg" => r.band.iter().map(|b| b.1).collect::<Vec<_>>(),
        )
        .map_err(err)?;
        let m = &r.metrics;
        let limit = |v: Option<f64>| v.unwrap_or(f64::NAN);
        let metrics = df!(
            "metric" => m.iter().map(|x| x.name).collect::<Vec<_>>(),
            "nominal" => m.iter().map(|x| x.nominal).collect::<Vec<_>>(),
            "sigma_first" => m.iter().map(|x| x.sigma_first).collect::<Vec<_>>(),
            "mc_mean" => m.iter().map(|x| x.mc.mean).collect::<Vec<_>>(),
            "mc_sigma" => m.iter().map(|x| x.mc.sigma).collect::<Vec<_>>(),
            "min" => m.iter().map(|x| limit(x.limit.min)).collect::<Vec<_>>(),
            "max" => m.iter().map(|x| limit(x.limit.max)).collect::<Vec<_>>(),
            "yield" => m.iter().map(|x| x.yield_mc.map_or(f64::NAN, |y| y.0)).collect::<Vec<_>>(),
            "verdict" => m.iter().map(|x| x.verdict.name()).collect::<Vec<_>>(),
            "mc_used" => m.iter().map(|x| x.counts.used as i64).collect::<Vec<_>>(),
            "mc_failed" => m.iter().map(|x| x.counts.failed as i64).collect::<Vec<_>>(),
            "mc_no_value" => m.iter().map(|x| x.counts.no_value as i64).collect::<Vec<_>>(),
            "samples_to_decide" => m.iter().map(|x| x.samples_to_decide.map(|n| n as i64)).collect::<Vec<_>>(),
        )
        .map_err(err)?;
        let (mut metric, mut param, mut effect) = (Vec::new(), Vec::new(), Vec::new());
        for x in m {
            for (id, e) in ParamId::ALL.iter().zip(&x.effects) {
                if *e != 0.0 {
                    metric.push(x.name);
                    param.push(id.label());
                    effect.push(*e);
                }
            }
        }
        let total = (col("effect") * col("effect"))
            .sum()
            .over([col("metric")])
            .map_err(err)?;
        let contributions = df!("metric" => metric, "param" => param, "effect" => effect)
            .map_err(err)?
            .lazy()
            .with_column((col("effect") * col("effect") / total).alias("share"))
            .collect()
            .map_err(err)?;
        let s = &r.settings;
        Ok(Self {
            grid,
            metrics,
            contributions,
            about: format!(
                "a {}° sine about {}° at {} N·m, {} frequencies from {} to {} Hz, {} Monte Carlo samples",
                s.amplitude_deg,
                s.offset_deg,
                s.load_nm,
                p.len(),
                p.first().map_or(f64::NAN, |x| x.freq_hz),
                p.last().map_or(f64::NAN, |x| x.freq_hz),
                r.samples
            ),
        })
    }

    /// The long tables, for Parquet.
    pub fn long_tables(&self) -> Vec<(&'static str, DataFrame)> {
        vec![
            ("frequency", self.grid.clone()),
            ("frequency_metrics", self.metrics.clone()),
            ("frequency_contributions", self.contributions.clone()),
        ]
    }

    /// Each metric's largest contribution.
    fn leaders(&self) -> R<DataFrame> {
        self.contributions
            .clone()
            .lazy()
            .sort_by_exprs(
                [col("share")],
                SortMultipleOptions::default()
                    .with_order_descending(true)
                    .with_maintain_order(true),
            )
            .group_by_stable([col("metric")])
            .head(Some(1))
            .collect()
            .map_err(err)
    }

    /// The report's tables: the verdicts and the sentences.
    pub fn tables(&self) -> R<Vec<Table>> {
        Ok(vec![self.verdicts()?, self.findings()?])
    }

    fn verdicts(&self) -> R<Table> {
        let data = self
            .metrics
            .clone()
            .lazy()
            .join(
                self.leaders()?.lazy(),
                [col("metric")],
                [col("metric")],
                ordered_inner_join(),
            )
            .collect()
            .map_err(err)?;
        let n = |name: &str| f64s(&data, name);
        let (nominal, s1, smc, lo, hi, y, share) = (
            n("nominal")?,
            n("sigma_first")?,
            n("mc_sigma")?,
            n("min")?,
            n("max")?,
            n("yield")?,
            n("share")?,
        );
        let (metric, verdict, param) = (
            strs(&data, "metric")?,
            strs(&data, "verdict")?,
            strs(&data, "param")?,
        );
        let decide = opt_i64s(&data, "samples_to_decide")?;
        let (used, failed, no_value) = (
            i64s(&data, "mc_used")?,
            i64s(&data, "mc_failed")?,
            i64s(&data, "mc_no_value")?,
        );
        let requirement: Vec<String> = (0..data.height())
            .map(|k| match (lo[k].is_finite(), hi[k].is_finite()) {
                (true, true) => format!("{} to {}", lo[k], hi[k]),
                (true, false) => format!("≥ {}", lo[k]),
                (false, true) => format!("≤ {}", hi[k]),
                (false, false) => "none".into(),
            })
            .collect();
        let f4 = |v: &[f64]| v.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>();
        let display = df!(
            "metric" => metric,
            "nominal" => f4(&nominal),
            "σ first order" => f4(&s1),
            "σ Monte Carlo" => f4(&smc),
            "requirement" => requirement,
            "yield" => y.iter().map(|v| if v.is_finite() { format!("{:.1}%", 100.0 * v) } else { String::new() }).collect::<Vec<_>>(),
            "samples" => (0..data.height()).map(|k| crate::review_tables::samples_cell(used[k], failed[k], no_value[k])).collect::<Vec<_>>(),
            "verdict" => (0..data.height()).map(|k| match decide[k] {
                Some(n) if verdict[k] == "undecided" => format!("undecided ({n} to decide)"),
                _ => verdict[k].clone(),
            }).collect::<Vec<_>>(),
            "leading tolerance" => (0..data.height()).map(|k| format!("{} ({:.0}% of σ²)", param[k], 100.0 * share[k])).collect::<Vec<_>>(),
        )
        .map_err(err)?;
        Ok(Table {
            stem: "frequency_verdicts",
            data,
            display,
        })
    }

    /// The sentences: the bandwidth, the linearization against the measurement (computed
    /// here with polars from the grid), the verdicts.
    fn findings(&self) -> R<Table> {
        let diff = self
            .grid
            .clone()
            .lazy()
            .with_columns([
                abs(col("gain_db") - col("linear_gain_db")).alias("gain_diff_db"),
                abs(col("phase_deg") - col("linear_phase_deg")).alias("phase_diff_deg"),
            ])
            .sort_by_exprs(
                [col("gain_diff_db")],
                SortMultipleOptions::default()
                    .with_order_descending(true)
                    .with_maintain_order(true),
            )
            .collect()
            .map_err(err)?;
        let (f, dg, dp) = (
            f64s(&diff, "freq_hz")?,
            f64s(&diff, "gain_diff_db")?,
            f64s(&diff, "phase_diff_deg")?,
        );
        let worst_phase = dp.iter().copied().fold(0.0, f64::max);
        let distortion = f64s(&self.grid, "distortion_pct")?
            .into_iter()
            .fold(0.0, f64::max);
        let m = &self.metrics;
        let (names, nominal, verdict) =
            (strs(m, "metric")?, f64s(m, "nominal")?, strs(m, "verdict")?);
        let decide = opt_i64s(m, "samples_to_decide")?;
        let value = |name: &str| {
            names
                .iter()
                .position(|n| n == name)
                .map_or(f64::NAN, |k| nominal[k])
        };
        let mut s = vec![format!(
            "Measured on the nonlinear model with {}; the first-order band is ± 3σ of the review's tolerances.",
            self.about
        )];
        let bw = value("bandwidth_hz");
        s.push(if bw.is_finite() {
            format!(
                "The bandwidth is {bw:.3} Hz: the −90° frequency is {:.3} Hz, the peak gain {:.3} dB.",
                value("phase_90_hz"),
                value("peak_gain_db")
            )
        } else {
            "The bandwidth lies beyond the grid.".to_string()
        });
        s.push(if dg[0] < HOLDS_DB {
            format!(
                "The linearization at the operating point holds: the measured gain is within {:.4} dB of it at every frequency (largest at {:.2} Hz) and the phase within {worst_phase:.3}°; the largest distortion is {distortion:.3}%.",
                dg[0], f[0]
            )
        } else {
            format!(
                "The linearization at the operating point does not hold: the measured gain departs from it by up to {:.3} dB (at {:.2} Hz), the phase by up to {worst_phase:.2}°, with up to {distortion:.2}% distortion. At null spool the linearization takes one branch of the valve's switched orifice and a vanishing flow–pressure coefficient; the sine reverses the valve, whose branches' flow gains differ where p1 ≠ p2.",
                dg[0], f[0]
            )
        });
        for (k, name) in names.iter().enumerate() {
            match decide[k] {
                Some(n) if verdict[k] == "undecided" => s.push(format!(
                    "{name}: undecided: the samples cannot tell whether the yield reaches the target; {n} would decide it at the observed rate."
                )),
                _ if !verdict[k].is_empty() => s.push(format!("{name}: {}.", verdict[k])),
                _ => {}
            }
        }
        let display = df!("finding" => s).map_err(err)?;
        Ok(Table {
            stem: "frequency_findings",
            data: display.clone(),
            display,
        })
    }
}
