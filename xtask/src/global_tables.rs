//! The global analysis's tables, as polars DataFrames built from the library's
//! [`GlobalResult`]s (`hhra::global`).
//!
//! [`GlobalFrames::new`] makes the long table (one row per condition, output and factor:
//! S1, S_T, their intervals, the nominal first-order share and the output's variance; the
//! outputs are φ2 at each output time and the review's metrics), written as Parquet
//! (`global.parquet`). [`GlobalFrames::tables`] derives the report's pages from it: per
//! metric the factor with the largest S_T and whether the local picture holds there, φ2
//! at a few times (Σ S1, the leading factor, the strongest interaction), and the sentences
//! the section opens with.

use hhra::global::GlobalResult;
use hhra::review::Metric;
use polars::prelude::*;

use crate::tables::{Table, f64s, i64s, ordered_inner_join, strs};

type R<T> = Result<T, String>;

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// The times (ms) the φ2 table shows.
const TIMES_MS: [i64; 5] = [10, 50, 100, 200, 300];

/// Whether the first-order share lies in S1's interval and S_T − S1 is below this: the
/// local picture holds for that factor.
const INTERACTION: f64 = 0.05;

/// The row with the largest `by` of each (condition, time).
fn largest(rows: LazyFrame, by: &str) -> LazyFrame {
    rows.sort_by_exprs(
        [col("condition"), col("t_ms"), col(by)],
        SortMultipleOptions::default()
            .with_order_descending_multi([false, false, true])
            .with_maintain_order(true),
    )
    .group_by_stable([col("condition"), col("t_ms")])
    .head(Some(1))
}

/// The global analysis's long table.
pub struct GlobalFrames {
    /// One row per (condition, output, factor).
    pub global: DataFrame,
    /// Base samples N.
    base: usize,
}

fn interval(lo: f64, hi: f64) -> String {
    format!("[{lo:.3}, {hi:.3}]")
}

impl GlobalFrames {
    /// The long table of `results`.
    pub fn new(results: &[GlobalResult]) -> R<Self> {
        let (mut condition, mut output_col, mut times, mut param, mut is_group) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut nums: [Vec<f64>; 8] = Default::default();
        for r in results {
            let outputs =
                r.t.iter()
                    .enumerate()
                    .map(|(k, &t)| {
                        (
                            "phi2".to_string(),
                            t,
                            &r.phi2[k],
                            &r.phi2_share[k],
                            r.phi2_variance[k],
                        )
                    })
                    .chain(Metric::ALL.iter().map(|m| {
                        let i = m.index();
                        (
                            m.key().to_string(),
                            f64::NAN,
                            &r.metrics[i],
                            &r.metric_share[i],
                            r.metric_variance[i],
                        )
                    }));
            for (output, t, idx, share, var) in outputs {
                for (f, name) in r.factors.iter().enumerate() {
                    condition.push(r.condition as i64);
                    output_col.push(output.clone());
                    times.push(t);
                    param.push(name.clone());
                    is_group.push(f >= r.inputs);
                    let x = idx[f];
                    for (v, n) in [
                        x.s1, x.s1_lo, x.s1_hi, x.st, x.st_lo, x.st_hi, share[f], var,
                    ]
                    .into_iter()
                    .zip(nums.iter_mut())
                    {
                        n.push(v);
                    }
                }
            }
        }
        let [s1, s1_lo, s1_hi, st, st_lo, st_hi, share, variance] = nums;
        let global = df!(
            "condition" => condition,
            "output" => output_col,
            "t_ms" => times.iter().map(|t| if t.is_finite() { (1e3 * t).round() as i64 } else { -1 }).collect::<Vec<_>>(),
            "t_s" => times,
            "param" => param,
            "is_group" => is_group,
            "s1" => s1,
            "s1_lo" => s1_lo,
            "s1_hi" => s1_hi,
            "st" => st,
            "st_lo" => st_lo,
            "st_hi" => st_hi,
            "share" => share,
            "variance" => variance,
        )
        .map_err(err)?
        .lazy()
        .with_column(
            (col("share")
                .gt_eq(col("s1_lo"))
                .and(col("share").lt_eq(col("s1_hi")))
                .and((col("st") - col("s1")).lt(lit(INTERACTION))))
            .alias("local_holds"),
        )
        .collect()
        .map_err(err)?;
        Ok(Self {
            global,
            base: results.first().map_or(0, |r| r.base),
        })
    }

    /// The long tables to write as Parquet.
    pub fn long_tables(&self) -> Vec<(&'static str, DataFrame)> {
        vec![("global", self.global.clone())]
    }

    /// Per condition and metric, the factor with the largest S_T.
    fn metric_leaders(&self) -> R<DataFrame> {
        self.global
            .clone()
            .lazy()
            .filter(col("output").neq(lit("phi2")).and(col("st").is_not_nan()))
            .sort_by_exprs(
                [col("condition"), col("output"), col("st")],
                SortMultipleOptions::default()
                    .with_order_descending_multi([false, false, true])
                    .with_maintain_order(true),
            )
            .group_by_stable([col("condition"), col("output")])
            .head(Some(1))
            .collect()
            .map_err(err)
    }

    /// The report's global tables and sentences.
    pub fn tables(&self) -> R<Vec<Table>> {
        Ok(vec![
            self.metrics_table()?,
            self.phi2_table()?,
            self.findings()?,
        ])
    }

    fn metrics_table(&self) -> R<Table> {
        let data = self.metric_leaders()?;
        // Σ S1 over the single parameters of each (condition, metric)
        let sums = self
            .global
            .clone()
            .lazy()
            .filter(col("output").neq(lit("phi2")).and(col("is_group").not()))
            .group_by_stable([col("condition"), col("output")])
            .agg([col("s1").sum().alias("s1_sum")])
            .collect()
            .map_err(err)?;
        let (cs, os, ss) = (
            i64s(&sums, "condition")?,
            strs(&sums, "output")?,
            f64s(&sums, "s1_sum")?,
        );
        let sum_of = |c: i64, o: &str| {
            (0..cs.len())
                .find(|&k| cs[k] == c && os[k] == o)
                .map_or(f64::NAN, |k| ss[k])
        };
        let (cond, output, param) = (
            i64s(&data, "condition")?,
            strs(&data, "output")?,
            strs(&data, "param")?,
        );
        let (s1, s1_lo, s1_hi) = (
            f64s(&data, "s1")?,
            f64s(&data, "s1_lo")?,
            f64s(&data, "s1_hi")?,
        );
        let (st, st_lo, st_hi) = (
            f64s(&data, "st")?,
            f64s(&data, "st_lo")?,
            f64s(&data, "st_hi")?,
        );
        let share = f64s(&data, "share")?;
        let holds = data
            .column("local_holds")
            .map_err(err)?
            .bool()
            .map_err(err)?
            .clone();
        let name =
            |key: &str| Metric::from_key(key).map_or(key.to_string(), |m| m.name().to_string());
        let mut sum_col = Vec::new();
        for k in 0..data.height() {
            sum_col.push(format!("{:.3}", sum_of(cond[k], &output[k])));
        }
        let display = df!(
            "condition" => cond.iter().map(i64::to_string).collect::<Vec<_>>(),
            "metric" => output.iter().map(|o| name(o)).collect::<Vec<_>>(),
            "Σ S1" => sum_col,
            "largest S_T" => param.clone(),
            "S1" => (0..data.height()).map(|k| format!("{:.3} {}", s1[k], interval(s1_lo[k], s1_hi[k]))).collect::<Vec<_>>(),
            "S_T" => (0..data.height()).map(|k| format!("{:.3} {}", st[k], interval(st_lo[k], st_hi[k]))).collect::<Vec<_>>(),
            "first-order share" => share.iter().map(|s| if s.is_finite() { format!("{s:.3}") } else { "—".into() }).collect::<Vec<_>>(),
            "local picture" => holds.iter().map(|h| if h == Some(true) { "holds" } else { "does not hold" }).collect::<Vec<_>>(),
        )
        .map_err(err)?;
        Ok(Table {
            stem: "global_metrics",
            data,
            display,
        })
    }

    fn phi2_table(&self) -> R<Table> {
        let at_times = self
            .global
            .clone()
            .lazy()
            .filter(col("output").eq(lit("phi2")).and(col("is_group").not()))
            .filter(
                TIMES_MS
                    .iter()
                    .map(|&t| col("t_ms").eq(lit(t)))
                    .reduce(|a, b| a.or(b))
                    .expect("times to show"),
            )
            .with_column((col("st") - col("s1")).alias("interaction"));
        let by = [col("condition"), col("t_ms")];
        let sum = at_times
            .clone()
            .group_by_stable(by.clone())
            .agg([col("s1").sum().alias("s1_sum")]);
        let lead = largest(at_times.clone(), "st").select([
            col("condition"),
            col("t_ms"),
            col("param"),
            col("s1"),
            col("st"),
            col("share"),
        ]);
        let inter = largest(at_times, "interaction").select([
            col("condition"),
            col("t_ms"),
            col("param").alias("interacting"),
            col("interaction"),
        ]);
        let data = sum
            .join(lead, by.clone(), by.clone(), ordered_inner_join())
            .join(inter, by.clone(), by, ordered_inner_join())
            .collect()
            .map_err(err)?;
        let f3 = |name: &str| -> R<Vec<String>> {
            Ok(f64s(&data, name)?
                .into_iter()
                .map(|v| format!("{v:.3}"))
                .collect())
        };
        let display = df!(
            "condition" => strs(&data, "condition")?,
            "t [ms]" => strs(&data, "t_ms")?,
            "Σ S1" => f3("s1_sum")?,
            "largest S_T" => strs(&data, "param")?,
            "its S1" => f3("s1")?,
            "its S_T" => f3("st")?,
            "its share" => f3("share")?,
            "largest S_T − S1" => strs(&data, "interacting")?
                .into_iter()
                .zip(f3("interaction")?)
                .map(|(p, v)| format!("{p} {v}"))
                .collect::<Vec<_>>(),
        )
        .map_err(err)?;
        Ok(Table {
            stem: "global_phi2",
            data,
            display,
        })
    }

    /// The section's sentences, from the tables: where the local picture fails.
    fn findings(&self) -> R<Table> {
        let leaders = self.metric_leaders()?;
        let (cond, output, param) = (
            i64s(&leaders, "condition")?,
            strs(&leaders, "output")?,
            strs(&leaders, "param")?,
        );
        let (s1, st, share) = (
            f64s(&leaders, "s1")?,
            f64s(&leaders, "st")?,
            f64s(&leaders, "share")?,
        );
        let holds = leaders
            .column("local_holds")
            .map_err(err)?
            .bool()
            .map_err(err)?
            .clone();
        let mut s = vec![format!(
            "Sobol indices from a Saltelli design of N = {} base samples per condition over the review file's tolerance box; intervals are 95% bootstrap intervals (conservative for scrambled Sobol points).",
            self.base
        )];
        let mut ok = Vec::new();
        for k in 0..leaders.height() {
            let name =
                Metric::from_key(&output[k]).map_or(output[k].clone(), |m| m.name().to_string());
            if holds.get(k) == Some(true) {
                ok.push(format!("{name} ({})", cond[k]));
            } else {
                let local = if share[k].is_finite() {
                    format!("first order gives it a share of {:.3}", share[k])
                } else {
                    "first order has no derivative there".to_string()
                };
                s.push(format!(
                    "Condition {}, {name}: {} explains {:.3} alone and {:.3} with its interactions, where {local}; the local picture does not hold.",
                    cond[k], param[k], s1[k], st[k]
                ));
            }
        }
        if !ok.is_empty() {
            s.insert(
                1,
                format!(
                    "The local picture holds (the leading factor's first-order share inside its S1 interval, S_T − S1 below {INTERACTION}) for: {}.",
                    ok.join(", ")
                ),
            );
        }
        let display = df!("finding" => s.clone()).map_err(err)?;
        Ok(Table {
            stem: "global_findings",
            data: display.clone(),
            display,
        })
    }
}
