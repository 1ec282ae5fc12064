//! The report's tables, as polars DataFrames built from the library's result types.
//!
//! Two layers:
//! 1. [`Frames::new`] turns a [`Study`] into long, numeric DataFrames, one row per result
//!    (parameter × condition, pair × condition, check …). These are the report's data
//!    product, written as Parquet with SI-like column names (`ie_rad_s`, …).
//! 2. [`Frames::report_tables`] derives every table the report shows with polars: the wide
//!    pivot of I_E by condition, the top-k per load, the joins with the paper's values, the
//!    group maxima of the verification errors. Each is a numeric table (Parquet) and a
//!    display table with formatted cells and human headers (CSV, for typst).

use std::fs::File;
use std::path::Path;

use hhra::params::{AuxId, ParamId};
use hhra::study::Study;
use polars::prelude::*;

type R<T> = Result<T, String>;

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// The long tables of one study.
pub struct Frames {
    /// α1..α23 and the auxiliary values: kind, index, name, symbol, description, unit,
    /// group, value, paper_value.
    pub params: DataFrame,
    /// One row per condition: Table 2 and the step metrics.
    pub metrics: DataFrame,
    /// One row per (condition, parameter): I_E, rank, ratio to the top, first-order Δt_r.
    pub indices: DataFrame,
    /// One row per (condition, pair i ≤ j): I_ij (empty without second order).
    pub interactions: DataFrame,
    /// One row per (condition, check): the re-simulation errors of both orders.
    pub verification: DataFrame,
    /// One row per condition: whether the Hessian columns agree.
    pub hessian_check: DataFrame,
    /// The paper's printed ratios (eqs. 25, 27, 29): condition, equation, name, paper_ratio.
    pub paper_ratios: DataFrame,
}

/// A table of the report: numbers for Parquet, formatted strings for typst.
pub struct Table {
    /// File stem.
    pub stem: &'static str,
    /// The numeric table (Parquet).
    pub data: DataFrame,
    /// The displayed table (CSV for typst).
    pub display: DataFrame,
}

impl Frames {
    /// The long tables of `study` (the second-order ones are empty if it has none).
    pub fn new(study: &Study) -> R<Self> {
        let paper = hhra::params::Params::paper();
        let p = &study.params;
        let (mut kind, mut index, mut name, mut symbol, mut descr, mut unit, mut group) =
            (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
        let (mut value, mut paper_value) = (vec![], vec![]);
        for id in ParamId::ALL {
            let i = id.info();
            kind.push("alpha");
            index.push(Some(id.number() as i64));
            name.push(i.key);
            symbol.push(i.symbol);
            descr.push(i.description);
            unit.push(i.unit);
            group.push(i.group.name());
            value.push(p.get(id));
            paper_value.push(paper.get(id));
        }
        for id in AuxId::ALL {
            let i = id.info();
            kind.push("aux");
            index.push(None);
            name.push(i.key);
            symbol.push(i.symbol);
            descr.push(i.description);
            unit.push(i.unit);
            group.push("auxiliary");
            value.push(p.aux(id));
            paper_value.push(paper.aux(id));
        }
        let params = df!(
            "kind" => kind, "index" => index, "name" => name, "symbol" => symbol,
            "description" => descr, "unit" => unit, "group" => group,
            "value" => value, "paper_value" => paper_value,
        )
        .map_err(err)?;

        let runs = &study.runs;
        let cond = |r: &hhra::study::ConditionRun| r.condition.number.map_or(0, |n| n as i64);
        let metrics = df!(
            "condition" => runs.iter().map(cond).collect::<Vec<_>>(),
            "amplitude_deg" => runs.iter().map(|r| r.condition.amplitude_deg).collect::<Vec<_>>(),
            "load_nm" => runs.iter().map(|r| r.condition.load_nm).collect::<Vec<_>>(),
            "rise_time_ms" => runs.iter().map(|r| r.metrics.rise_time_s * 1e3).collect::<Vec<_>>(),
            "overshoot_pct" => runs.iter().map(|r| r.metrics.overshoot_pct).collect::<Vec<_>>(),
            "settling_time_ms" => runs.iter().map(|r| r.metrics.settling_time_s * 1e3).collect::<Vec<_>>(),
            "final_error_mrad" => runs.iter().map(|r| r.metrics.final_error_rad * 1e3).collect::<Vec<_>>(),
            "peak_p1_mpa" => runs.iter().map(|r| r.metrics.peak_p1_pa * 1e-6).collect::<Vec<_>>(),
            "peak_p2_mpa" => runs.iter().map(|r| r.metrics.peak_p2_pa * 1e-6).collect::<Vec<_>>(),
        )
        .map_err(err)?;

        let (mut c, mut amp, mut load, mut idx, mut nm, mut sym) =
            (vec![], vec![], vec![], vec![], vec![], vec![]);
        let (mut ie, mut rank, mut ratio, mut rise) = (vec![], vec![], vec![], vec![]);
        for r in runs {
            let s = &r.sensitivities;
            let ranking = s.ranking();
            let dtr = &r.rise_time_changes;
            for (j, id) in s.params.iter().enumerate() {
                let k = ranking
                    .iter()
                    .find(|k| k.param == *id)
                    .ok_or("a parameter missing from its ranking")?;
                c.push(cond(r));
                amp.push(r.condition.amplitude_deg);
                load.push(r.condition.load_nm);
                idx.push(id.number() as i64);
                nm.push(id.info().key);
                sym.push(id.info().symbol);
                ie.push(k.ie);
                rank.push(k.rank as i64);
                ratio.push(k.ratio_to_top);
                rise.push(dtr[j] * 1e3);
            }
        }
        let indices = df!(
            "condition" => c, "amplitude_deg" => amp, "load_nm" => load, "index" => idx,
            "name" => nm, "symbol" => sym, "ie_rad_s" => ie, "rank" => rank,
            "ratio_to_top" => ratio, "delta_rise_time_ms" => rise,
        )
        .map_err(err)?;

        let (mut c, mut ni, mut nj, mut ie2) = (vec![], vec![], vec![], vec![]);
        let (mut vc, mut vp, mut vf) = (vec![], vec![], vec![]);
        let (mut mx1, mut mx2, mut e1, mut e2, mut mag) = (vec![], vec![], vec![], vec![], vec![]);
        let (mut hc, mut hcols, mut hsteps, mut hasym, mut htrust) =
            (vec![], vec![], vec![], vec![], vec![]);
        for r in runs {
            let Some(second) = &r.second else { continue };
            let so = &second.hessian;
            let params = &so.first.params;
            for i in 0..so.p() {
                for j in i..so.p() {
                    c.push(cond(r));
                    ni.push(params[i].info().key);
                    nj.push(params[j].info().key);
                    ie2.push(
                        so.interaction[hhra::sensitivity::second_order::pair_index(i, j, so.p())],
                    );
                }
            }
            for ch in &second.checks {
                vc.push(cond(r));
                vp.push(ch.param.info().key);
                vf.push(ch.fraction);
                mx1.push(ch.max_error_first);
                mx2.push(ch.max_error_second);
                e1.push(ch.integrated_error_first);
                e2.push(ch.integrated_error_second);
                mag.push(ch.integrated_abs_direct);
            }
            hc.push(cond(r));
            hcols.push(so.columns as i64);
            hsteps.push(so.stats.steps as i64);
            hasym.push(so.asymmetry);
            htrust.push(so.asymmetry <= hhra::sensitivity::second_order::ASYMMETRY_WARNING);
        }
        let interactions = df!(
            "condition" => c, "name_i" => ni, "name_j" => nj, "ie2_rad_s" => ie2,
        )
        .map_err(err)?;
        let verification = df!(
            "condition" => vc, "param" => vp, "fraction" => vf,
            "max_error_first_rad" => mx1, "max_error_second_rad" => mx2,
            "int_error_first_rad_s" => e1, "int_error_second_rad_s" => e2,
            "int_abs_direct_rad_s" => mag,
        )
        .map_err(err)?;
        let hessian_check = df!(
            "condition" => hc, "columns" => hcols, "steps" => hsteps,
            "asymmetry" => hasym, "trusted" => htrust,
        )
        .map_err(err)?;

        let (mut pc, mut peq, mut pn, mut pv) = (vec![], vec![], vec![], vec![]);
        for r in hhra::paper::RATIOS {
            for (id, v) in r.ratios {
                pc.push(r.condition as i64);
                peq.push(r.equation);
                pn.push(id.info().key);
                pv.push(*v);
            }
        }
        let paper_ratios = df!(
            "condition" => pc, "equation" => peq, "name" => pn, "paper_ratio" => pv,
        )
        .map_err(err)?;
        Ok(Self {
            params,
            metrics,
            indices,
            interactions,
            verification,
            hessian_check,
            paper_ratios,
        })
    }

    /// Whether the study's parameters are the paper's (every value equal).
    pub fn is_paper(&self) -> R<bool> {
        let v = f64s(&self.params, "value")?;
        let p = f64s(&self.params, "paper_value")?;
        Ok(v == p)
    }

    /// Every table of the report.
    pub fn report_tables(&self) -> R<Vec<Table>> {
        let is_paper = self.is_paper()?;
        let mut out = vec![
            self.parameters()?,
            self.auxiliary()?,
            self.conditions()?,
            self.step_metrics()?,
            self.indices_wide()?,
            self.ratios(is_paper)?,
            self.summary_sensitive()?,
        ];
        if self.interactions.height() > 0 {
            out.push(self.top_interactions()?);
            out.push(self.hessian_table()?);
            out.push(self.verification_table()?);
            out.push(self.first_order_limits()?);
        }
        out.push(self.findings()?);
        Ok(out)
    }

    fn parameters(&self) -> R<Table> {
        let data = self
            .params
            .clone()
            .lazy()
            .filter(col("kind").eq(lit("alpha")))
            .with_column(
                ((col("value") - col("paper_value")) / col("paper_value") * lit(100.0))
                    .alias("deviation_pct"),
            )
            .collect()
            .map_err(err)?;
        let value = f64s(&data, "value")?;
        let paper = f64s(&data, "paper_value")?;
        let deviation: Vec<String> = value
            .iter()
            .zip(&paper)
            .map(|(v, p)| {
                if v == p {
                    "—".to_string()
                } else if *p != 0.0 {
                    format!("{:+.2}%", 100.0 * (v - p) / p)
                } else {
                    "changed".to_string()
                }
            })
            .collect();
        let display = df!(
            "α" => i64s(&data, "index")?.iter().map(|i| format!("α{i}")).collect::<Vec<_>>(),
            "symbol" => strs(&data, "symbol")?,
            "description" => strs(&data, "description")?,
            "unit" => strs(&data, "unit")?,
            "group" => strs(&data, "group")?,
            "value" => value.iter().map(|v| number(*v)).collect::<Vec<_>>(),
            "paper" => paper.iter().map(|v| number(*v)).collect::<Vec<_>>(),
            "deviation" => deviation,
        )
        .map_err(err)?;
        Ok(Table {
            stem: "parameters",
            data,
            display,
        })
    }

    fn auxiliary(&self) -> R<Table> {
        let data = self
            .params
            .clone()
            .lazy()
            .filter(col("kind").eq(lit("aux")))
            .select([
                col("name"),
                col("symbol"),
                col("description"),
                col("unit"),
                col("value"),
                col("paper_value"),
            ])
            .collect()
            .map_err(err)?;
        let display = df!(
            "symbol" => strs(&data, "symbol")?,
            "description" => strs(&data, "description")?,
            "unit" => strs(&data, "unit")?,
            "value" => f64s(&data, "value")?.into_iter().map(number).collect::<Vec<_>>(),
            "paper (MODEL.md)" => f64s(&data, "paper_value")?.into_iter().map(number).collect::<Vec<_>>(),
        )
        .map_err(err)?;
        Ok(Table {
            stem: "auxiliary",
            data,
            display,
        })
    }

    fn conditions(&self) -> R<Table> {
        let data = self
            .metrics
            .select(["condition", "amplitude_deg", "load_nm"])
            .map_err(err)?;
        let display = df!(
            "condition" => strs(&data, "condition")?,
            "amplitude [°]" => f64s(&data, "amplitude_deg")?.into_iter().map(|v| format!("{v}")).collect::<Vec<_>>(),
            "load torque [N·m]" => f64s(&data, "load_nm")?.into_iter().map(|v| format!("{v}")).collect::<Vec<_>>(),
        )
        .map_err(err)?;
        Ok(Table {
            stem: "conditions",
            data,
            display,
        })
    }

    fn step_metrics(&self) -> R<Table> {
        let data = self.metrics.clone();
        let f3 = |c: &str| fixed(&data, c, 3, 1.0);
        let display = df!(
            "condition" => strs(&data, "condition")?,
            "rise time [ms]" => f3("rise_time_ms")?,
            "overshoot [%]" => f3("overshoot_pct")?,
            "settling 2% [ms]" => f3("settling_time_ms")?,
            "final error [mrad]" => f3("final_error_mrad")?,
            "peak p1 [MPa]" => f3("peak_p1_mpa")?,
            "peak p2 [MPa]" => f3("peak_p2_mpa")?,
        )
        .map_err(err)?;
        Ok(Table {
            stem: "step_metrics",
            data,
            display,
        })
    }

    /// I_E of every parameter (rows) under every condition (columns): a polars pivot of
    /// the long table, numbers for Parquet, "I_E (rank)" cells for the report.
    fn indices_wide(&self) -> R<Table> {
        // the row label "α12 A_p" and the displayed cell "1.234e-3 (5)", per long row
        let (index, symbol) = (
            i64s(&self.indices, "index")?,
            strs(&self.indices, "symbol")?,
        );
        let (ie, rank) = (
            f64s(&self.indices, "ie_rad_s")?,
            i64s(&self.indices, "rank")?,
        );
        let mut long = self.indices.clone();
        long.with_column(Column::new(
            "parameter".into(),
            index
                .iter()
                .zip(&symbol)
                .map(|(i, s)| format!("α{i} {s}"))
                .collect::<Vec<_>>(),
        ))
        .map_err(err)?;
        long.with_column(Column::new(
            "cell".into(),
            ie.iter()
                .zip(&rank)
                .map(|(v, r)| format!("{} ({r})", sci(*v)))
                .collect::<Vec<_>>(),
        ))
        .map_err(err)?;
        let pivot = |values: &str| pivot_by_condition(&long, "parameter", values);
        let data = pivot("ie_rad_s")?;
        let mut display = pivot("cell")?;
        condition_headers(&mut display)?;
        Ok(Table {
            stem: "indices_wide",
            data,
            display,
        })
    }

    /// I_E(K_d)/I_E(α) at the conditions the paper prints, joined with its printed values.
    fn ratios(&self, is_paper: bool) -> R<Table> {
        let top = self
            .indices
            .clone()
            .lazy()
            .filter(col("name").eq(lit(ParamId::Kd.info().key)))
            .select([col("condition"), col("ie_rad_s").alias("ie_top")]);
        let data = self
            .paper_ratios
            .clone()
            .lazy()
            .join(
                self.indices.clone().lazy(),
                [col("condition"), col("name")],
                [col("condition"), col("name")],
                ordered_inner_join(),
            )
            .join(
                top,
                [col("condition")],
                [col("condition")],
                ordered_inner_join(),
            )
            .with_column((col("ie_top") / col("ie_rad_s")).alias("ratio"))
            .with_column(
                ((col("ratio") - col("paper_ratio")) / col("paper_ratio")).alias("deviation"),
            )
            .select([
                col("condition"),
                col("equation"),
                col("name"),
                col("paper_ratio"),
                col("ratio"),
                col("deviation"),
            ])
            .collect()
            .map_err(err)?;
        let (paper, ours, dev) = (
            f64s(&data, "paper_ratio")?,
            f64s(&data, "ratio")?,
            f64s(&data, "deviation")?,
        );
        let display = df!(
            "condition" => strs(&data, "condition")?,
            "eq." => strs(&data, "equation")?,
            "parameter" => strs(&data, "name")?,
            "paper" => paper.iter().map(|p| if is_paper { format!("{p}") } else { "(other parameters)".into() }).collect::<Vec<_>>(),
            "hhra" => ours.iter().map(|v| format!("{v:.3}")).collect::<Vec<_>>(),
            "deviation" => dev.iter().map(|d| if is_paper { format!("{:+.2}%", 100.0 * d) } else { "—".into() }).collect::<Vec<_>>(),
        )
        .map_err(err)?;
        Ok(Table {
            stem: "ratios",
            data,
            display,
        })
    }

    /// The indices of the 90° steps, load by load, each load's from the largest I_E down
    /// (ties in their order): what the summary's table and its sentences rank.
    fn ninety_by_load(&self) -> LazyFrame {
        self.indices
            .clone()
            .lazy()
            .filter(col("amplitude_deg").eq(lit(90.0)))
            .sort_by_exprs(
                [col("load_nm"), col("ie_rad_s")],
                SortMultipleOptions::default()
                    .with_order_descending_multi([false, true])
                    .with_maintain_order(true),
            )
    }

    /// The most sensitive parameters of each load at 90° (top 6 per load, by I_E), with
    /// the first-order change of the rise time.
    fn summary_sensitive(&self) -> R<Table> {
        let data = self
            .ninety_by_load()
            .group_by_stable([col("load_nm")])
            .head(Some(6))
            .collect()
            .map_err(err)?;
        let display = df!(
            "load" => f64s(&data, "load_nm")?.iter().map(|l| format!("{l} N·m")).collect::<Vec<_>>(),
            "rank" => strs(&data, "rank")?,
            "parameter" => label(&data)?,
            "I_E [rad·s]" => f64s(&data, "ie_rad_s")?.into_iter().map(sci).collect::<Vec<_>>(),
            "Δt_r for +10% [ms]" => f64s(&data, "delta_rise_time_ms")?.iter().map(|d| if d.is_finite() { format!("{d:+.2}") } else { "—".into() }).collect::<Vec<_>>(),
        )
        .map_err(err)?;
        Ok(Table {
            stem: "summary_sensitive",
            data,
            display,
        })
    }

    /// The eight strongest interactions at each 90° condition.
    fn top_interactions(&self) -> R<Table> {
        let ninety = self
            .metrics
            .clone()
            .lazy()
            .filter(col("amplitude_deg").eq(lit(90.0)))
            .select([col("condition")]);
        let data = self
            .interactions
            .clone()
            .lazy()
            .join(
                ninety,
                [col("condition")],
                [col("condition")],
                ordered_inner_join(),
            )
            .sort_by_exprs(
                [col("condition"), col("ie2_rad_s")],
                SortMultipleOptions::default()
                    .with_order_descending_multi([false, true])
                    .with_maintain_order(true),
            )
            .group_by_stable([col("condition")])
            .head(Some(8))
            .collect()
            .map_err(err)?;
        let (a, b) = (strs(&data, "name_i")?, strs(&data, "name_j")?);
        let display = df!(
            "condition" => strs(&data, "condition")?,
            "pair" => a.iter().zip(&b).map(|(a, b)| format!("{a} × {b}")).collect::<Vec<_>>(),
            "I_ij [rad·s]" => f64s(&data, "ie2_rad_s")?.into_iter().map(sci).collect::<Vec<_>>(),
        )
        .map_err(err)?;
        Ok(Table {
            stem: "interactions",
            data,
            display,
        })
    }

    fn hessian_table(&self) -> R<Table> {
        let data = self.hessian_check.clone();
        let trusted = data.column("trusted").map_err(err)?.bool().map_err(err)?;
        let status: Vec<&str> = trusted
            .iter()
            .map(|t| {
                if t == Some(true) {
                    "agree"
                } else {
                    "disagree: not twice differentiable here, treat with care"
                }
            })
            .collect();
        let display = df!(
            "condition" => strs(&data, "condition")?,
            "columns" => strs(&data, "columns")?,
            "steps" => strs(&data, "steps")?,
            "estimates of μ agree to" => f64s(&data, "asymmetry")?.into_iter().map(sci).collect::<Vec<_>>(),
            "status" => status,
        )
        .map_err(err)?;
        Ok(Table {
            stem: "hessian_check",
            data,
            display,
        })
    }

    fn verification_with_shares(&self) -> LazyFrame {
        self.verification.clone().lazy().with_columns([
            (col("int_error_first_rad_s") / col("int_abs_direct_rad_s") * lit(100.0))
                .alias("int_error_first_pct"),
            (col("int_error_second_rad_s") / col("int_abs_direct_rad_s") * lit(100.0))
                .alias("int_error_second_pct"),
            when(col("fraction").lt(lit(0.0)))
                .then(-col("fraction"))
                .otherwise(col("fraction"))
                .alias("size"),
        ])
    }

    fn verification_table(&self) -> R<Table> {
        let data = self.verification_with_shares().collect().map_err(err)?;
        let mrad = |c: &str| fixed(&data, c, 3, 1e3);
        let pct = |c: &str| fixed(&data, c, 1, 1.0);
        let display = df!(
            "condition" => strs(&data, "condition")?,
            "parameter" => strs(&data, "param")?,
            "change" => f64s(&data, "fraction")?.iter().map(|f| format!("{:+.0}%", 100.0 * f)).collect::<Vec<_>>(),
            "max err 1st [mrad]" => mrad("max_error_first_rad")?,
            "max err 2nd [mrad]" => mrad("max_error_second_rad")?,
            "∫err 1st [% of ∫|δφ2|]" => pct("int_error_first_pct")?,
            "∫err 2nd [% of ∫|δφ2|]" => pct("int_error_second_pct")?,
        )
        .map_err(err)?;
        Ok(Table {
            stem: "verification",
            data,
            display,
        })
    }

    /// The worst integrated error of each order over conditions and signs, per parameter
    /// and size of change: group maxima.
    fn first_order_limits(&self) -> R<Table> {
        let worst = |what: &str, size: f64| {
            col(what)
                .filter(
                    col("size")
                        .gt(lit(size - 1e-9))
                        .and(col("size").lt(lit(size + 1e-9))),
                )
                .max()
                .alias(format!("{what}_{:.0}", 100.0 * size))
        };
        let data = self
            .verification_with_shares()
            .group_by_stable([col("param")])
            .agg([
                worst("int_error_first_pct", 0.1),
                worst("int_error_second_pct", 0.1),
                worst("int_error_first_pct", 0.2),
                worst("int_error_second_pct", 0.2),
            ])
            .collect()
            .map_err(err)?;
        let pct = |c: &str| fixed(&data, c, 1, 1.0);
        let display = df!(
            "parameter" => strs(&data, "param")?,
            "±10%: 1st order [%]" => pct("int_error_first_pct_10")?,
            "±10%: 2nd order [%]" => pct("int_error_second_pct_10")?,
            "±20%: 1st order [%]" => pct("int_error_first_pct_20")?,
            "±20%: 2nd order [%]" => pct("int_error_second_pct_20")?,
        )
        .map_err(err)?;
        Ok(Table {
            stem: "summary_first_order_limits",
            data,
            display,
        })
    }

    /// The summary's sentences, computed from the results (nothing in the template states
    /// a conclusion of its own): per load at 90°, the leading parameters (ties within
    /// 0.1% are named together), and where the helical pairs' Ψ_i, d_i rank.
    fn findings(&self) -> R<Table> {
        let ninety = self.ninety_by_load().collect().map_err(err)?;
        let (load, ie, name) = (
            f64s(&ninety, "load_nm")?,
            f64s(&ninety, "ie_rad_s")?,
            label(&ninety)?,
        );
        let key = strs(&ninety, "name")?;
        let rank = i64s(&ninety, "rank")?;
        let mut loads = load.clone();
        loads.dedup();
        let helix = ["psi1", "psi2", "d1", "d2"];
        let mut sentences = Vec::new();
        for l in loads {
            let rows: Vec<usize> = (0..load.len()).filter(|&k| load[k] == l).collect();
            let Some(&first) = rows.first() else { continue };
            let tied: Vec<&str> = rows
                .iter()
                .filter(|&&k| (ie[first] - ie[k]).abs() <= 1e-3 * ie[first])
                .map(|&k| name[k].as_str())
                .collect();
            let next: Vec<&str> = rows
                .iter()
                .skip(tied.len())
                .take(2)
                .map(|&k| name[k].as_str())
                .collect();
            let best_helix = rows
                .iter()
                .filter(|&&k| helix.contains(&key[k].as_str()))
                .map(|&k| rank[k])
                .min()
                .unwrap_or(0);
            sentences.push(format!(
                "At {l} N·m (90° step) the largest influence on the response is {} (I_E = {}{}), then {}; the best-ranked of the helical pairs' Ψ_i and d_i is rank {best_helix} of {}.",
                tied.join(" = "),
                sci(ie[first]),
                if tied.len() > 1 {
                    ", tied"
                } else {
                    ""
                },
                next.join(", "),
                rows.len()
            ));
        }
        let data = df!("finding" => sentences).map_err(err)?;
        Ok(Table {
            stem: "findings",
            display: data.clone(),
            data,
        })
    }
}

/// An inner join that keeps the left table's row order (the paper's order of its ratio
/// lists, Table 1's order of ties).
pub fn ordered_inner_join() -> JoinArgs {
    let mut args = JoinArgs::new(JoinType::Inner);
    args.maintain_order = MaintainOrderJoin::Left;
    args
}

/// Writes every long table as Parquet into `dir`: the report's data product.
pub fn write_frames(frames: &Frames, dir: &Path) -> R<()> {
    for (stem, df) in [
        ("params", &frames.params),
        ("metrics", &frames.metrics),
        ("indices", &frames.indices),
        ("interactions", &frames.interactions),
        ("verification", &frames.verification),
        ("hessian_check", &frames.hessian_check),
    ] {
        parquet(&dir.join(format!("{stem}.parquet")), &mut df.clone())?;
    }
    Ok(())
}

/// Writes a report table: its display form as CSV (for typst), its numbers as Parquet.
pub fn write_table(dir: &Path, table: &mut Table) -> R<()> {
    let csv = dir.join(format!("{}.csv", table.stem));
    let mut f = File::create(&csv).map_err(|e| format!("{}: {e}", csv.display()))?;
    CsvWriter::new(&mut f)
        .include_header(true)
        .finish(&mut table.display)
        .map_err(err)?;
    parquet(
        &dir.join(format!("{}.parquet", table.stem)),
        &mut table.data,
    )
}

pub fn parquet(path: &Path, df: &mut DataFrame) -> R<()> {
    let f = File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    ParquetWriter::new(f).finish(df).map_err(err)?;
    Ok(())
}

/// The long table `long` pivoted wide: a row per value of `index` (in order of first
/// appearance), a column per condition (named by its number), cells from `values`.
pub fn pivot_by_condition(long: &DataFrame, index: &str, values: &str) -> R<DataFrame> {
    let conditions = long
        .column("condition")
        .map_err(err)?
        .unique_stable()
        .map_err(err)?;
    let on_columns = Arc::new(DataFrame::new_infer_height(vec![conditions]).map_err(err)?);
    long.clone()
        .lazy()
        .pivot(
            cols(["condition"]),
            on_columns,
            cols([index]),
            cols([values]),
            element().first(),
            true,
            "_".into(),
            polars::frame::PivotColumnNaming::Auto,
        )
        .collect()
        .map_err(err)
}

/// Renames the condition columns of a pivot (all but the first) from "N" to "cond. N".
pub fn condition_headers(display: &mut DataFrame) -> R<()> {
    let names: Vec<String> = display
        .get_column_names()
        .iter()
        .skip(1)
        .map(|s| s.to_string())
        .collect();
    for n in names {
        display
            .rename(&n, format!("cond. {n}").into())
            .map_err(err)?;
    }
    Ok(())
}

pub fn f64s(df: &DataFrame, name: &str) -> R<Vec<f64>> {
    let c = df
        .column(name)
        .map_err(err)?
        .cast(&DataType::Float64)
        .map_err(err)?;
    Ok(c.f64()
        .map_err(err)?
        .iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect())
}

pub fn i64s(df: &DataFrame, name: &str) -> R<Vec<i64>> {
    let c = df
        .column(name)
        .map_err(err)?
        .cast(&DataType::Int64)
        .map_err(err)?;
    Ok(c.i64()
        .map_err(err)?
        .iter()
        .map(|v| v.unwrap_or(0))
        .collect())
}

/// An integer column with its nulls kept.
pub fn opt_i64s(df: &DataFrame, name: &str) -> R<Vec<Option<i64>>> {
    let c = df
        .column(name)
        .map_err(err)?
        .cast(&DataType::Int64)
        .map_err(err)?;
    Ok(c.i64().map_err(err)?.iter().collect())
}

pub fn strs(df: &DataFrame, name: &str) -> R<Vec<String>> {
    let c = df
        .column(name)
        .map_err(err)?
        .cast(&DataType::String)
        .map_err(err)?;
    Ok(c.str()
        .map_err(err)?
        .iter()
        .map(|v| v.unwrap_or("").to_string())
        .collect())
}

/// A float column times `scale`, with `decimals` decimals.
fn fixed(df: &DataFrame, name: &str, decimals: usize, scale: f64) -> R<Vec<String>> {
    Ok(f64s(df, name)?
        .into_iter()
        .map(|v| format!("{:.*}", decimals, v * scale))
        .collect())
}

/// "α12 A_p" labels of an indices table.
fn label(df: &DataFrame) -> R<Vec<String>> {
    Ok(i64s(df, "index")?
        .iter()
        .zip(strs(df, "symbol")?)
        .map(|(i, s)| format!("α{i} {s}"))
        .collect())
}

/// Three significant digits in scientific notation, as the report prints I_E.
pub fn sci(v: f64) -> String {
    format!("{v:.3e}")
}

/// A parameter value as Table 1 prints it.
fn number(v: f64) -> String {
    if v != 0.0 && !(1e-3..1e5).contains(&v.abs()) {
        format!("{v:.4e}")
    } else {
        format!("{v}")
    }
}
