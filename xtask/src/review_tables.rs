//! The design review's tables, as polars DataFrames built from the library's
//! [`ConditionReview`]s (`hhra::review`).
//!
//! [`ReviewFrames::new`] makes the long table (one row per condition and metric: the
//! nominal value, the three propagations, the worst cases, the limits, margin, yield,
//! verdict and which propagation holds), written as Parquet (`review.parquet`, and
//! `review_baseline.parquet` with `--baseline`). [`ReviewFrames::tables`] derives the
//! report's review pages from it with polars: the verdicts pivoted metric × condition,
//! the details of each requirement, the validity pivot, the tolerance to tighten per
//! metric, the comparison with a baseline, and the verdict page's sentences.

use hhra::ReviewFile;
use hhra::review::{ConditionReview, Metric, Verdict, critical_condition};
use polars::prelude::*;

use crate::tables::{
    Table, condition_headers, f64s, i64s, opt_i64s, ordered_inner_join, pivot_by_condition, strs,
};

type R<T> = Result<T, String>;

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// The review's long tables.
pub struct ReviewFrames {
    /// One row per (condition, metric) of the reviewed design.
    pub review: DataFrame,
    /// The same for the baseline design (`--baseline`).
    pub baseline: Option<DataFrame>,
    /// The verdict page's sentences and the tolerance to tighten, computed from the
    /// reviews (they need the library's result types, not just the long table).
    tighten: DataFrame,
    /// Conditions whose chamber pressure goes below zero.
    negative: Vec<i64>,
    /// Monte Carlo samples per condition.
    samples: usize,
    /// The target yield the verdicts were judged against.
    target_yield: f64,
}

/// The long table of one design's reviews against the requirements of `review`.
fn long(reviews: &[ConditionReview], review: &ReviewFile) -> R<DataFrame> {
    let rows: Vec<(&ConditionReview, Metric)> = reviews
        .iter()
        .flat_map(|r| Metric::ALL.into_iter().map(move |m| (r, m)))
        .collect();
    let f = |g: &dyn Fn(&ConditionReview, &hhra::review::MetricReview) -> f64| -> Vec<f64> {
        rows.iter().map(|(r, m)| g(r, r.metric(*m))).collect()
    };
    let opt = |v: Option<f64>| v.unwrap_or(f64::NAN);
    df!(
        "condition" => rows.iter().map(|(r, _)| r.number as i64).collect::<Vec<_>>(),
        "amplitude_deg" => rows.iter().map(|(r, _)| r.condition.amplitude_deg).collect::<Vec<_>>(),
        "load_nm" => rows.iter().map(|(r, _)| r.condition.load_nm).collect::<Vec<_>>(),
        "metric" => rows.iter().map(|(_, m)| m.key()).collect::<Vec<_>>(),
        "metric_index" => rows.iter().map(|(_, m)| m.index() as i64).collect::<Vec<_>>(),
        "metric_name" => rows.iter().map(|(_, m)| format!("{} [{}]", m.name(), m.unit())).collect::<Vec<_>>(),
        // the file's requirement for every condition (overrides show in each row's limits)
        "requirement" => rows.iter().map(|(_, m)| {
            let l = review.requirements.limits[m.index()];
            format!("{} [{}] {}", m.name(), m.unit(), limit(opt(l.min), opt(l.max)))
        }).collect::<Vec<_>>(),
        "nominal" => f(&|_, m| m.nominal),
        "sigma_first" => f(&|_, m| m.sigma_first),
        "mean_second" => f(&|_, m| m.mean_second),
        "sigma_second" => f(&|_, m| m.sigma_second),
        "mc_mean" => f(&|_, m| m.mc.mean),
        "mc_sigma" => f(&|_, m| m.mc.sigma),
        "mc_sigma_lo" => f(&|_, m| m.mc.sigma_interval().0),
        "mc_sigma_hi" => f(&|_, m| m.mc.sigma_interval().1),
        "mc_p01" => f(&|_, m| m.mc.p01),
        "mc_p99" => f(&|_, m| m.mc.p99),
        "worst_low" => f(&|_, m| m.worst.0),
        "worst_high" => f(&|_, m| m.worst.1),
        "limit_min" => f(&|_, m| opt(m.limit.min)),
        "limit_max" => f(&|_, m| opt(m.limit.max)),
        "margin" => f(&|_, m| m.margin),
        "yield_mc" => f(&|_, m| opt(m.yield_mc.map(|y| y.0))),
        "yield_mc_lo" => f(&|_, m| opt(m.yield_mc.map(|y| y.1))),
        "yield_mc_hi" => f(&|_, m| opt(m.yield_mc.map(|y| y.2))),
        "mc_used" => rows.iter().map(|(r, m)| r.metric(*m).counts.used as i64).collect::<Vec<_>>(),
        "mc_failed" => rows.iter().map(|(r, m)| r.metric(*m).counts.failed as i64).collect::<Vec<_>>(),
        "mc_no_value" => rows.iter().map(|(r, m)| r.metric(*m).counts.no_value as i64).collect::<Vec<_>>(),
        "samples_to_decide" => rows.iter().map(|(r, m)| r.metric(*m).samples_to_decide.map(|n| n as i64)).collect::<Vec<_>>(),
        "worst_error" => rows.iter().map(|(r, m)| r.metric(*m).worst_error.iter().flatten().next().cloned().unwrap_or_default()).collect::<Vec<_>>(),
        "verdict" => rows.iter().map(|(r, m)| r.metric(*m).verdict.name()).collect::<Vec<_>>(),
        "severity" => rows.iter().map(|(r, m)| r.metric(*m).verdict.severity() as i64).collect::<Vec<_>>(),
        "trust" => rows.iter().map(|(r, m)| r.metric(*m).trust.name()).collect::<Vec<_>>(),
        "flag" => rows.iter().map(|(r, m)| r.metric(*m).flag.map_or("", |f| f.code())).collect::<Vec<_>>(),
        "negative_pressure" => rows.iter().map(|(r, _)| r.negative_pressure).collect::<Vec<_>>(),
    )
    .map_err(err)
}

/// A value with as many decimals as its σ needs (two significant digits of σ).
fn with_sigma(v: f64, sigma: f64) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    let d = if sigma.is_finite() && sigma > 0.0 {
        (1.0 - sigma.log10().floor()).clamp(0.0, 6.0) as usize
    } else {
        4
    };
    format!("{v:.d$}")
}

/// "≤ 125" / "≥ 0" / "0 … 2" / "—".
fn limit(lo: f64, hi: f64) -> String {
    match (lo.is_finite(), hi.is_finite()) {
        (true, true) => format!("{lo} … {hi}"),
        (true, false) => format!("≥ {lo}"),
        (false, true) => format!("≤ {hi}"),
        (false, false) => "—".into(),
    }
}

/// A verdict table's cell: the verdict, then (after " | ", a line break in the report)
/// the Monte Carlo yield, and for an undecided one the samples that would decide it.
pub fn verdict_cell(verdict: &str, yield_mc: f64, samples_to_decide: Option<i64>) -> String {
    match (verdict, yield_mc.is_finite(), samples_to_decide) {
        ("", _, _) => "reported".into(),
        ("undecided", true, Some(n)) => format!("undecided | {} | {n} to decide", pct(yield_mc)),
        (v, true, _) => format!("{v} | {}", pct(yield_mc)),
        (v, false, _) => v.to_string(),
    }
}

/// The samples a yield stands on: "10000", or "10000 | 12 failed, 3 without a value" (a
/// line break in the report) where some have no value.
pub fn samples_cell(used: i64, failed: i64, no_value: i64) -> String {
    let drawn = used + failed + no_value;
    match (failed, no_value) {
        (0, 0) => drawn.to_string(),
        (f, 0) => format!("{drawn} | {f} failed"),
        (0, v) => format!("{drawn} | {v} without a value"),
        (f, v) => format!("{drawn} | {f} failed, {v} without a value"),
    }
}

fn pct(v: f64) -> String {
    if v.is_finite() {
        format!("{:.2}%", 100.0 * v)
    } else {
        "—".into()
    }
}

impl ReviewFrames {
    /// The long tables of `reviews` (and of the `baseline`'s, in the same conditions).
    pub fn new(
        reviews: &[ConditionReview],
        baseline: Option<&[ConditionReview]>,
        review: &ReviewFile,
    ) -> R<Self> {
        let (mut metric, mut cond, mut param, mut tol) = (vec![], vec![], vec![], vec![]);
        let (mut share, mut sigma, mut halved) = (vec![], vec![], vec![]);
        for m in Metric::ALL {
            let Some(i) = critical_condition(reviews, m) else {
                continue;
            };
            let Some(t) = reviews[i].tightening(m) else {
                continue;
            };
            metric.push(format!("{} [{}]", m.name(), m.unit()));
            cond.push(reviews[i].number as i64);
            param.push(t.param.label());
            tol.push(
                review.spread.tolerances[t.param.index()]
                    .as_ref()
                    .map_or(String::new(), |t| t.written.clone()),
            );
            share.push(t.share);
            sigma.push(t.sigma);
            halved.push(t.sigma_halved);
        }
        let tighten = df!(
            "metric" => metric, "condition" => cond, "param" => param, "tolerance" => tol,
            "share" => share, "sigma_first" => sigma, "sigma_halved" => halved,
        )
        .map_err(err)?;
        Ok(Self {
            review: long(reviews, review)?,
            baseline: baseline.map(|b| long(b, review)).transpose()?,
            tighten,
            negative: reviews
                .iter()
                .filter(|r| r.negative_pressure)
                .map(|r| r.number as i64)
                .collect(),
            samples: review.spread.monte_carlo.samples,
            target_yield: review.spread.monte_carlo.target_yield,
        })
    }

    /// Every table of the review pages.
    pub fn tables(&self) -> R<Vec<Table>> {
        let mut out = vec![
            self.verdicts()?,
            self.details()?,
            self.validity()?,
            self.tighten_table()?,
            self.findings()?,
        ];
        if self.baseline.is_some() {
            out.push(self.comparison()?);
        }
        Ok(out)
    }

    /// The long tables as Parquet (`review`, `review_baseline`).
    pub fn long_tables(&self) -> Vec<(&'static str, DataFrame)> {
        let mut v = vec![("review", self.review.clone())];
        if let Some(b) = &self.baseline {
            v.push(("review_baseline", b.clone()));
        }
        v
    }

    /// Requirements (rows) × conditions (columns): the verdict and the Monte Carlo yield.
    fn verdicts(&self) -> R<Table> {
        let mut long = self.review.clone();
        let (verdict, y) = (strs(&long, "verdict")?, f64s(&long, "yield_mc")?);
        let flag = strs(&long, "flag")?;
        let decide = opt_i64s(&long, "samples_to_decide")?;
        let cells: Vec<String> = (0..long.height())
            .map(|k| {
                let cell = verdict_cell(&verdict[k], y[k], decide[k]);
                let unmarked = verdict[k].is_empty() || y[k].is_finite() || flag[k].is_empty();
                if unmarked { cell } else { format!("{cell} *") }
            })
            .collect();
        long.with_column(Column::new("cell".into(), cells))
            .map_err(err)?;
        let data = pivot_by_condition(&long, "requirement", "verdict")?;
        let mut display = pivot_by_condition(&long, "requirement", "cell")?;
        condition_headers(&mut display)?;
        Ok(Table {
            stem: "review_verdicts",
            data,
            display,
        })
    }

    /// Each requirement at each condition: nominal, limit, margin, ±3σ band, worst cases,
    /// Monte Carlo's 1-99% and yield, verdict.
    fn details(&self) -> R<Table> {
        let data = self
            .review
            .clone()
            .lazy()
            .filter(
                col("limit_min")
                    .is_not_nan()
                    .or(col("limit_max").is_not_nan()),
            )
            .sort_by_exprs(
                [col("metric_index"), col("condition")],
                SortMultipleOptions::default().with_maintain_order(true),
            )
            .collect()
            .map_err(err)?;
        let g = |n: &str| f64s(&data, n);
        let (nominal, sigma, margin) = (g("nominal")?, g("sigma_first")?, g("margin")?);
        let (wl, wh, p01, p99) = (
            g("worst_low")?,
            g("worst_high")?,
            g("mc_p01")?,
            g("mc_p99")?,
        );
        let (y, ylo, yhi) = (g("yield_mc")?, g("yield_mc_lo")?, g("yield_mc_hi")?);
        let (lo, hi) = (g("limit_min")?, g("limit_max")?);
        let mcs = g("mc_sigma")?;
        let (used, failed, no_value) = (
            i64s(&data, "mc_used")?,
            i64s(&data, "mc_failed")?,
            i64s(&data, "mc_no_value")?,
        );
        let n = data.height();
        let s = |k: usize| {
            if sigma[k].is_finite() {
                sigma[k]
            } else {
                mcs[k]
            }
        };
        let range = |a: f64, b: f64, k: usize| {
            if a.is_finite() && b.is_finite() {
                format!(
                    "{} … {}",
                    with_sigma(a.min(b), s(k)),
                    with_sigma(a.max(b), s(k))
                )
            } else {
                "—".into()
            }
        };
        let (key, unit): (Vec<&str>, Vec<&str>) = strs(&data, "metric")?
            .iter()
            .map(|k| Metric::from_key(k).map_or(("?", ""), |m| (m.name(), m.unit())))
            .unzip();
        let display = df!(
            "metric" => key,
            "cond." => strs(&data, "condition")?,
            "limit" => (0..n).map(|k| format!("{} {}", limit(lo[k], hi[k]), unit[k])).collect::<Vec<_>>(),
            "nominal" => (0..n).map(|k| with_sigma(nominal[k], s(k))).collect::<Vec<_>>(),
            "margin" => (0..n).map(|k| with_sigma(margin[k], s(k))).collect::<Vec<_>>(),
            "first order ±3σ" => (0..n).map(|k| range(nominal[k] - 3.0 * sigma[k], nominal[k] + 3.0 * sigma[k], k)).collect::<Vec<_>>(),
            "worst case" => (0..n).map(|k| range(wl[k], wh[k], k)).collect::<Vec<_>>(),
            "Monte Carlo 1-99%" => (0..n).map(|k| range(p01[k], p99[k], k)).collect::<Vec<_>>(),
            "yield [95% interval]" => (0..n).map(|k| format!("{} [{:.2}, {:.2}]", pct(y[k]), 100.0 * ylo[k], 100.0 * yhi[k])).collect::<Vec<_>>(),
            "samples" => (0..n).map(|k| samples_cell(used[k], failed[k], no_value[k])).collect::<Vec<_>>(),
            "verdict" => strs(&data, "verdict")?,
        )
        .map_err(err)?;
        Ok(Table {
            stem: "review_details",
            data,
            display,
        })
    }

    /// Metrics (rows) × conditions (columns): which propagation agrees with Monte Carlo,
    /// and first order's σ against Monte Carlo's.
    fn validity(&self) -> R<Table> {
        let mut long = self.review.clone();
        let trust = strs(&long, "trust")?;
        let (s1, mc) = (f64s(&long, "sigma_first")?, f64s(&long, "mc_sigma")?);
        let flag = strs(&long, "flag")?;
        let cells: Vec<String> = (0..long.height())
            .map(|k| {
                let word = match trust[k].as_str() {
                    "first order" => "first",
                    "second order" => "second",
                    _ => "MC only",
                };
                if !flag[k].is_empty() {
                    format!("{word} (no derivative)")
                } else if s1[k].is_finite() && mc[k] > 0.0 {
                    format!("{word} ({:+.1}%)", 100.0 * (s1[k] / mc[k] - 1.0))
                } else {
                    word.to_string()
                }
            })
            .collect();
        long.with_column(Column::new("cell".into(), cells))
            .map_err(err)?;
        let data = pivot_by_condition(&long, "metric_name", "trust")?;
        let mut display = pivot_by_condition(&long, "metric_name", "cell")?;
        condition_headers(&mut display)?;
        display
            .rename("metric_name", "metric".into())
            .map_err(err)?;
        Ok(Table {
            stem: "review_validity",
            data,
            display,
        })
    }

    /// Per metric, at its critical condition: the tolerance with the largest share of the
    /// first-order variance, and what halving it does to σ.
    fn tighten_table(&self) -> R<Table> {
        let data = self.tighten.clone();
        let (share, s, h) = (
            f64s(&data, "share")?,
            f64s(&data, "sigma_first")?,
            f64s(&data, "sigma_halved")?,
        );
        let n = data.height();
        let display = df!(
            "metric" => strs(&data, "metric")?,
            "critical cond." => strs(&data, "condition")?,
            "tighten" => strs(&data, "param")?,
            "tolerance" => strs(&data, "tolerance")?,
            "share of σ²" => share.iter().map(|v| format!("{:.1}%", 100.0 * v)).collect::<Vec<_>>(),
            "σ (first order)" => (0..n).map(|k| with_sigma(s[k], s[k])).collect::<Vec<_>>(),
            "σ with it halved" => (0..n).map(|k| with_sigma(h[k], s[k])).collect::<Vec<_>>(),
        )
        .map_err(err)?;
        Ok(Table {
            stem: "review_tighten",
            data,
            display,
        })
    }

    /// The verdict page's sentences, computed from the long table.
    fn findings(&self) -> R<Table> {
        let verdict = strs(&self.review, "verdict")?;
        let count = |v: Verdict| verdict.iter().filter(|x| *x == v.name()).count();
        let (fail, risk, undecided, pass) = (
            count(Verdict::Fail),
            count(Verdict::AtRisk),
            count(Verdict::Undecided),
            count(Verdict::Pass),
        );
        let target = self.target_yield;
        let mut s = vec![if undecided == 0 {
            format!(
                "Of {} requirements (metric × condition), {fail} fail, {risk} are at risk and \
                 {pass} pass, judged on {} Monte Carlo samples per condition.",
                fail + risk + pass,
                self.samples
            )
        } else {
            format!(
                "Of {} requirements (metric × condition), {fail} fail, {risk} are at risk, \
                 {pass} pass and {undecided} are undecided, judged on {} Monte Carlo samples \
                 per condition.",
                fail + risk + undecided + pass,
                self.samples
            )
        }];
        s.push(format!(
            "A requirement passes only where the yield's 95% lower bound reaches {:.2}%; \
             a sample that failed to solve, or without a value of the metric, counts as \
             missing the limit.",
            100.0 * target
        ));
        if undecided > 0 {
            let most = opt_i64s(&self.review, "samples_to_decide")?
                .into_iter()
                .flatten()
                .max();
            s.push(match most {
                Some(n) => format!(
                    "Undecided: the samples cannot tell whether the yield reaches the target; \
                     at the observed rates {n} samples per condition would decide them all."
                ),
                None => "Undecided: the samples cannot tell whether the yield reaches the \
                         target, and at one observed rate no feasible number would."
                    .to_string(),
            });
        }
        let (used, failed) = (
            i64s(&self.review, "mc_used")?,
            i64s(&self.review, "mc_failed")?,
        );
        let lost = failed.iter().copied().max().unwrap_or(0);
        if lost > 0 {
            s.push(format!(
                "Up to {lost} samples per condition failed to solve (each counted as missing \
                 every limit); the fewest with a value of a metric: {}.",
                used.iter().copied().min().unwrap_or(0)
            ));
        }
        let worst = self
            .review
            .clone()
            .lazy()
            .filter(col("severity").gt_eq(lit(Verdict::AtRisk.severity() as i64)))
            .group_by_stable([col("metric_name")])
            .agg([
                col("condition").count().alias("n"),
                col("yield_mc").min().alias("worst_yield"),
            ])
            .collect()
            .map_err(err)?;
        let (names, n, wy) = (
            strs(&worst, "metric_name")?,
            i64s(&worst, "n")?,
            f64s(&worst, "worst_yield")?,
        );
        for k in 0..worst.height() {
            s.push(format!(
                "{}: at risk or failing at {} of the conditions, lowest yield {}.",
                names[k],
                n[k],
                pct(wy[k])
            ));
        }
        if !self.negative.is_empty() {
            let list: Vec<String> = self.negative.iter().map(|c| c.to_string()).collect();
            s.push(format!(
                "A chamber pressure goes below zero at condition(s) {}: the model has no \
                 cavitation, so its prediction there is not physical, whatever the \
                 requirements say.",
                list.join(", ")
            ));
        }
        let (tm, tp, tsh) = (
            strs(&self.tighten, "metric")?,
            strs(&self.tighten, "param")?,
            f64s(&self.tighten, "share")?,
        );
        for k in 0..self.tighten.height() {
            if tsh[k] >= 0.5 {
                s.push(format!(
                    "{} is dominated by {} ({:.0}% of its variance): tighten that tolerance first.",
                    tm[k],
                    tp[k],
                    100.0 * tsh[k]
                ));
            }
        }
        let data = df!("finding" => s).map_err(err)?;
        Ok(Table {
            stem: "review_findings",
            display: data.clone(),
            data,
        })
    }

    /// Candidate against baseline: nominal, σ, yield and verdict of each requirement.
    fn comparison(&self) -> R<Table> {
        let Some(base) = &self.baseline else {
            return Err("no baseline to compare with".into());
        };
        let keep = [
            "condition",
            "metric",
            "metric_name",
            "nominal",
            "sigma_first",
            "mc_sigma",
            "yield_mc",
            "verdict",
        ];
        let pick = |df: &DataFrame| df.select(keep).map_err(err);
        let data = pick(&self.review)?
            .lazy()
            .join(
                pick(base)?.lazy(),
                [col("condition"), col("metric")],
                [col("condition"), col("metric")],
                ordered_inner_join().with_suffix(Some("_baseline".into())),
            )
            .with_columns([
                (col("nominal") - col("nominal_baseline")).alias("delta_nominal"),
                (col("yield_mc") - col("yield_mc_baseline")).alias("delta_yield_mc"),
            ])
            .collect()
            .map_err(err)?;
        let g = |n: &str| f64s(&data, n);
        let (a, b, d) = (g("nominal")?, g("nominal_baseline")?, g("delta_nominal")?);
        let (sa, sb) = (g("sigma_first")?, g("sigma_first_baseline")?);
        let (ya, yb) = (g("yield_mc")?, g("yield_mc_baseline")?);
        let (va, vb) = (strs(&data, "verdict")?, strs(&data, "verdict_baseline")?);
        let n = data.height();
        let s = |k: usize| {
            if sa[k].is_finite() {
                sa[k]
            } else {
                1e-3 * a[k].abs()
            }
        };
        let display = df!(
            "metric" => strs(&data, "metric_name")?,
            "cond." => strs(&data, "condition")?,
            "nominal" => (0..n).map(|k| with_sigma(a[k], s(k))).collect::<Vec<_>>(),
            "baseline" => (0..n).map(|k| with_sigma(b[k], s(k))).collect::<Vec<_>>(),
            "Δ" => (0..n).map(|k| with_sigma(d[k], s(k))).collect::<Vec<_>>(),
            "σ" => (0..n).map(|k| with_sigma(sa[k], s(k))).collect::<Vec<_>>(),
            "σ baseline" => (0..n).map(|k| with_sigma(sb[k], s(k))).collect::<Vec<_>>(),
            "yield" => ya.iter().map(|v| pct(*v)).collect::<Vec<_>>(),
            "yield baseline" => yb.iter().map(|v| pct(*v)).collect::<Vec<_>>(),
            "verdict (baseline → design)" => (0..n).map(|k| format!("{} → {}", vb[k], va[k])).collect::<Vec<_>>(),
        )
        .map_err(err)?;
        Ok(Table {
            stem: "review_comparison",
            data,
            display,
        })
    }
}
