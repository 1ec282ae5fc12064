//! Plain-text tables for terminals and notebooks: Table 1, Table 2, step metrics, rankings
//! and the paper's ratios side by side.

use std::fmt::Write as _;

use crate::condition::Condition;
use crate::params::{AuxId, ParamId, Params};
use crate::sensitivity::Sensitivities;
use crate::study::Study;

/// Table 1 (and the auxiliary values) of a parameter set, with the paper's value beside.
pub fn parameters(p: &Params) -> String {
    let paper = Params::paper();
    let mut s = format!(
        "{:<5} {:<7} {:<42} {:>12} {:>12}  {}\n",
        "α", "symbol", "description", "value", "paper", "unit"
    );
    for id in ParamId::ALL {
        let i = id.info();
        let _ = writeln!(
            s,
            "{:<5} {:<7} {:<42} {:>12} {:>12}  {}",
            format!("α{}", id.number()),
            i.symbol,
            i.description,
            format!("{:.6}", p.get(id))
                .trim_end_matches('0')
                .trim_end_matches('.'),
            if p.get(id) == paper.get(id) {
                "=".to_string()
            } else {
                format!("{}", paper.get(id))
            },
            i.unit
        );
    }
    for id in AuxId::ALL {
        let i = id.info();
        let _ = writeln!(
            s,
            "{:<5} {:<7} {:<42} {:>12e} {:>12}  {}",
            "",
            i.symbol,
            i.description,
            p.aux(id),
            if p.aux(id) == paper.aux(id) {
                "=".to_string()
            } else {
                format!("{:e}", paper.aux(id))
            },
            i.unit
        );
    }
    s
}

/// Table 2.
pub fn conditions() -> String {
    let mut s = String::from("condition  amplitude [°]  load torque [N·m]\n");
    for c in Condition::all() {
        let _ = writeln!(
            s,
            "{:>9}  {:>13}  {:>17}",
            c.number.unwrap_or(0),
            c.amplitude_deg,
            c.load_nm
        );
    }
    s
}

/// Step metrics of every condition of a study.
pub fn step_metrics(study: &Study) -> String {
    let mut s = String::from(
        "condition  rise [ms]  overshoot [%]  settling [ms]  final error [mrad]  peak p1 [MPa]  peak p2 [MPa]\n",
    );
    for r in &study.runs {
        let m = &r.metrics;
        let _ = writeln!(
            s,
            "{:>9}  {:>9.2}  {:>13.3}  {:>13.1}  {:>18.3}  {:>13.3}  {:>13.3}",
            r.condition.label(),
            m.rise_time_s * 1e3,
            m.overshoot_pct,
            m.settling_time_s * 1e3,
            m.final_error_rad * 1e3,
            m.peak_p1_pa * 1e-6,
            m.peak_p2_pa * 1e-6
        );
    }
    s
}

/// The ranking of one condition (eqs. 24-29): I_E and the ratio of the top one to each.
pub fn ranking(study: &Study, condition: usize) -> String {
    let Some(r) = study
        .runs
        .iter()
        .find(|r| r.condition.number == Some(condition))
    else {
        return format!("condition {condition} is not in the study\n");
    };
    format!(
        "{}\n{}",
        r.condition.label(),
        ranking_table(&r.sensitivities)
    )
}

/// The ranking table of one sensitivity result: rank, α number, name, I_E, top / this.
pub fn ranking_table(sensitivities: &Sensitivities) -> String {
    let mut s = String::from("rank  α     name        I_E [rad·s]   top / this\n");
    for k in sensitivities.ranking() {
        let _ = writeln!(
            s,
            "{:>4}  α{:<3} {:<10} {:>12.4e}  {:>11.3}",
            k.rank,
            k.param.number(),
            k.param.info().key,
            k.ie,
            k.ratio_to_top
        );
    }
    s
}

/// The paper's ratios I_E(K_d)/I_E(α_i) of eqs. (25), (27), (29) beside hhra's, at the 90°
/// conditions.
pub fn paper_ratios(study: &Study) -> String {
    use ParamId::*;
    let mut s = String::from("eq.   cond  parameter  paper    hhra    deviation\n");
    for crate::paper::Ratios {
        condition: c,
        equation: eq,
        ratios: list,
    } in crate::paper::RATIOS
    {
        let Some(r) = study.runs.iter().find(|r| r.condition.number == Some(c)) else {
            continue;
        };
        let top = r.sensitivities.index_of(Kd).unwrap_or(f64::NAN);
        for (p, paper) in list {
            let ours = top / r.sensitivities.index_of(*p).unwrap_or(f64::NAN);
            let _ = writeln!(
                s,
                "{eq:<5} {c:>4}  {:<9} {paper:>6.2}  {ours:>7.3}  {:>+8.2}%",
                p.info().key,
                100.0 * (ours - paper) / paper
            );
        }
    }
    s
}
