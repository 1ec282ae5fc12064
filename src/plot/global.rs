//! The global analysis's figures: the Sobol indices of φ2 over time per load, and the
//! indices of every metric beside their first-order shares, drawn from [`GlobalResult`]s
//! (module `global`).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{FONT, GREY, LABEL, TICK, TITLE, colour};
use super::{Curve, Figure, Panel, PlotError, category_labels, line_panel, record};
use crate::condition::Condition;
use crate::global::{Factor, GlobalResult};
use crate::review::Metric;

/// Parameters drawn over time: the largest by time-averaged S_T.
pub const LEADING: usize = 6;
/// Factors in a metric's bar panel.
pub const METRIC_BARS: usize = 8;

/// How a figure names factor `name`: the calibrated block (whose name lists every fitted
/// key) as "calibrated block", any other by its keys.
pub fn factor_label(name: &str) -> &str {
    if name.starts_with(Factor::CALIBRATED) {
        "calibrated block"
    } else {
        name
    }
}

/// The `LEADING` factors of the partition of `r` (the individual inputs and the calibrated
/// block, where there is one) by S_T averaged over the output times where it exists.
pub fn leading_inputs(r: &GlobalResult) -> Vec<usize> {
    let mean = |i: usize| {
        let v: Vec<f64> = r
            .phi2
            .iter()
            .map(|row| row[i].st)
            .filter(|s| s.is_finite())
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    let mut order = r.partition();
    order.sort_by(|&a, &b| mean(b).total_cmp(&mean(a)).then(a.cmp(&b)));
    order.truncate(LEADING);
    order
}

/// The conditions drawn over time: per load, the one with the largest step.
fn per_load(results: &[GlobalResult]) -> Vec<(&GlobalResult, Condition)> {
    let with: Vec<(&GlobalResult, Condition)> = results
        .iter()
        .filter_map(|r| Condition::table2(r.condition).ok().map(|c| (r, c)))
        .collect();
    crate::condition::by_load(&with, |(_, c)| c)
        .into_iter()
        .filter_map(|(_, at)| {
            at.into_iter()
                .max_by(|a, b| a.1.amplitude_deg.total_cmp(&b.1.amplitude_deg))
                .cloned()
        })
        .collect()
}

/// S1 and S_T of φ2 over time, a column per load (its largest step): the first-order
/// indices of the leading parameters stacked (what each explains alone; the white above
/// the stack is what only interactions explain), their total indices, and S_T − S1.
pub fn sobol_over_time<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    results: &[GlobalResult],
) -> Result<Figure, PlotError> {
    let cols = per_load(results);
    let Some((first, _)) = cols.first() else {
        return Err(PlotError::Empty("no global result to draw"));
    };
    let (head, body) = area.split_vertically(68);
    let (title_area, legend_area) = head.split_vertically(40);
    title_area.titled(
        &format!(
            "Sobol indices of φ2 over the tolerance box (N = {} base samples, {} factors)",
            first.base,
            first.factors.len()
        ),
        (FONT, TITLE),
    )?;
    let cells = body.split_evenly((3, cols.len()));
    let mut fig = Figure::default();
    // one colour per parameter across the columns: the leaders in order of first appearance
    let mut named: Vec<String> = Vec::new();
    for (r, _) in &cols {
        for i in leading_inputs(r) {
            if !named.contains(&r.factors[i]) {
                named.push(r.factors[i].clone());
            }
        }
    }
    let colour_of = |name: &str| colour(named.iter().position(|n| n == name).unwrap_or(0));
    // one legend for the figure, above the panels, where it covers no data
    let mut x = 80;
    for (name, col) in named
        .iter()
        .map(|n| (n.as_str(), colour_of(n)))
        .chain(std::iter::once(("others", GREY)))
    {
        legend_area.draw(&Rectangle::new([(x, 6), (x + 16, 20)], col.filled()))?;
        let name = factor_label(name);
        legend_area.draw(&Text::new(
            name.to_string(),
            (x + 22, 5),
            (FONT, TICK + 1).into_font(),
        ))?;
        x += 40 + 9 * name.chars().count() as i32;
    }
    for (c, (r, cond)) in cols.iter().enumerate() {
        let lead = leading_inputs(r);
        let ks: Vec<usize> = (0..r.t.len())
            .filter(|&k| {
                r.phi2[k]
                    .iter()
                    .all(|i| i.s1.is_finite() && i.st.is_finite())
            })
            .collect();
        let t_ms: Vec<f64> = ks.iter().map(|&k| 1e3 * r.t[k]).collect();
        // stacked S1: the leading inputs, then the others together
        let mut lower = vec![0.0; ks.len()];
        let mut bands = Vec::new();
        let others: Vec<usize> = r
            .partition()
            .into_iter()
            .filter(|i| !lead.contains(i))
            .collect();
        let parts: Vec<(String, Vec<usize>)> = lead
            .iter()
            .map(|&i| (r.factors[i].clone(), vec![i]))
            .chain(std::iter::once(("others".to_string(), others)))
            .collect();
        for (name, members) in &parts {
            let upper: Vec<f64> = ks
                .iter()
                .enumerate()
                .map(|(n, &k)| {
                    lower[n]
                        + members
                            .iter()
                            .map(|&i| r.phi2[k][i].s1.max(0.0))
                            .sum::<f64>()
                })
                .collect();
            bands.push((name.clone(), lower.clone(), upper.clone()));
            lower = upper;
        }
        let x_range = (t_ms[0].min(0.0), *t_ms.last().unwrap_or(&1.0));
        let top = lower.iter().fold(1.0_f64, |a, &v| a.max(v)) * 1.05;
        let title = format!(
            "condition {}: {}°, {} N·m; S1 stacked",
            r.condition, cond.amplitude_deg, cond.load_nm
        );
        let mut chart = ChartBuilder::on(&cells[c])
            .caption(&title, (FONT, TITLE - 4))
            .margin(8)
            .margin_right(20)
            .x_label_area_size(22)
            .y_label_area_size(if c == 0 { 72 } else { 58 })
            .build_cartesian_2d(x_range.0..x_range.1, 0.0..top)?;
        chart
            .configure_mesh()
            .y_desc(if c == 0 { "S1 (stacked)" } else { "" })
            .x_labels(5)
            .y_labels(6)
            .axis_desc_style((FONT, LABEL))
            .label_style((FONT, TICK))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let mut series = Vec::new();
        for (n, (name, lo, hi)) in bands.iter().enumerate() {
            let col = if n < lead.len() {
                colour_of(name)
            } else {
                GREY
            };
            let poly: Vec<(f64, f64)> = t_ms
                .iter()
                .zip(hi)
                .map(|(&t, &v)| (t, v))
                .chain(t_ms.iter().zip(lo).rev().map(|(&t, &v)| (t, v)))
                .collect();
            chart.draw_series(std::iter::once(Polygon::new(poly, col.mix(0.75).filled())))?;
            let pts: Vec<(f64, f64)> = t_ms.iter().zip(hi).map(|(&t, &v)| (t, v)).collect();
            series.push(record(name, &pts)?);
        }
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(x_range.0, 1.0), (x_range.1, 1.0)],
            BLACK.stroke_width(1),
        )))?;
        fig.panels.push(Panel {
            title,
            x_range,
            y_range: (0.0, top),
            series,
        });
        // S_T and S_T − S1 of the leading inputs
        for (row, interaction) in [(1, false), (2, true)] {
            let curves: Vec<Curve> = lead
                .iter()
                .map(|&i| Curve {
                    label: factor_label(&r.factors[i]).to_string(),
                    pts: ks
                        .iter()
                        .map(|&k| {
                            let x = r.phi2[k][i];
                            (1e3 * r.t[k], if interaction { x.st - x.s1 } else { x.st })
                        })
                        .collect(),
                    colour: colour_of(&r.factors[i]),
                    dashed: false,
                    dotted: false,
                    width: 2,
                    legend: true,
                })
                .collect();
            let (title, y) = if interaction {
                ("S_T − S1: the part through interactions", "S_T − S1")
            } else {
                ("S_T: total indices", "S_T")
            };
            fig.panels.push(line_panel(
                &cells[row * cols.len() + c],
                title,
                if row == 2 { "t [ms]" } else { "" },
                if c == 0 { y } else { "" },
                &curves,
                None,
                (TITLE - 4, LABEL, TICK),
            )?);
        }
    }
    Ok(fig)
}

/// The indices of every metric at condition `r`: for the [`METRIC_BARS`] factors with the
/// largest S_T (groups included), S1 (filled) and S_T (outline) with their 95% intervals,
/// and the nominal first-order share (black diamond): where bar and diamond agree, the
/// local picture holds.
pub fn sobol_metrics<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    r: &GlobalResult,
) -> Result<Figure, PlotError> {
    let (title_area, body) = area.split_vertically(40);
    title_area.titled(
        &format!(
            "Sobol indices of the metrics at condition {}: S1 (filled), S_T (outline), 95% intervals, first-order share (◆)",
            r.condition
        ),
        (FONT, TITLE - 2),
    )?;
    let cells = body.split_evenly((3, 2));
    let mut fig = Figure::default();
    for (metric, cell) in Metric::ALL.into_iter().zip(cells.iter()) {
        let idx = &r.metrics[metric.index()];
        let share = &r.metric_share[metric.index()];
        let mut order: Vec<usize> = (0..idx.len()).filter(|&f| idx[f].st.is_finite()).collect();
        order.sort_by(|&a, &b| idx[b].st.total_cmp(&idx[a].st).then(a.cmp(&b)));
        order.truncate(METRIC_BARS);
        // the calibrated block is drawn wherever it ranks: a small index is the finding
        if let Some(c) = r.calibrated().filter(|&c| idx[c].st.is_finite())
            && !order.contains(&c)
        {
            order.pop();
            order.push(c);
        }
        order.reverse();
        let title = format!(
            "{} (σ {:.3} {})",
            metric.name(),
            r.metric_variance[metric.index()].sqrt(),
            metric.unit()
        );
        if order.is_empty() {
            cell.titled(
                &format!("{}: no variance", metric.name()),
                (FONT, TITLE - 4),
            )?;
            fig.panels.push(Panel {
                title,
                x_range: (0.0, 0.0),
                y_range: (0.0, 0.0),
                series: Vec::new(),
            });
            continue;
        }
        let n = order.len();
        // an estimate whose interval is NaN stands in for it: the axis holds it too
        let alone = |x: f64, a: f64, b: f64| {
            if a.is_finite() && b.is_finite() {
                f64::NAN
            } else {
                x
            }
        };
        let hi = order
            .iter()
            .flat_map(|&f| {
                let i = idx[f];
                [
                    i.st_hi.max(i.s1_hi).max(share[f].min(2.0)),
                    alone(i.s1, i.s1_lo, i.s1_hi),
                    alone(i.st, i.st_lo, i.st_hi),
                ]
            })
            .filter(|v| v.is_finite())
            .fold(1.0_f64, f64::max)
            * 1.05;
        let lo = order
            .iter()
            .flat_map(|&f| {
                let i = idx[f];
                [
                    i.s1_lo.min(0.0),
                    alone(i.s1, i.s1_lo, i.s1_hi),
                    alone(i.st, i.st_lo, i.st_hi),
                ]
            })
            .filter(|v| v.is_finite())
            .fold(0.0_f64, f64::min);
        let mut chart = ChartBuilder::on(cell)
            .caption(&title, (FONT, TITLE - 5))
            .margin(8)
            .margin_right(16)
            .x_label_area_size(30)
            .y_label_area_size(150)
            .build_cartesian_2d(lo..hi, -0.5..(n as f64 - 0.5))?;
        let labels: Vec<String> = order
            .iter()
            .map(|&f| factor_label(&r.factors[f]).to_string())
            .collect();
        let fmt = category_labels(&labels);
        chart
            .configure_mesh()
            .y_labels(n)
            .y_label_formatter(&fmt)
            .x_labels(6)
            .label_style((FONT, TICK))
            .disable_y_mesh()
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (k, &f) in order.iter().enumerate() {
            let y = k as f64;
            let x = idx[f];
            let col = colour(if Some(f) == r.calibrated() {
                2
            } else if r.factors[f].contains('+') {
                3
            } else {
                0
            });
            chart.draw_series([
                Rectangle::new([(0.0, y - 0.36), (x.st, y + 0.36)], col.stroke_width(2)),
                Rectangle::new(
                    [(0.0, y - 0.2), (x.s1.max(0.0), y + 0.2)],
                    col.mix(0.8).filled(),
                ),
            ])?;
            for (a, b, dy) in [(x.s1_lo, x.s1_hi, 0.0), (x.st_lo, x.st_hi, 0.3)] {
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(a, y + dy), (b, y + dy)],
                    BLACK.stroke_width(1),
                )))?;
            }
            if share[f].is_finite() {
                chart.draw_series(std::iter::once(Polygon::new(
                    vec![
                        (share[f], y - 0.22),
                        (share[f] + 0.012 * (hi - lo), y),
                        (share[f], y + 0.22),
                        (share[f] - 0.012 * (hi - lo), y),
                    ],
                    BLACK.filled(),
                )))?;
            }
        }
        let pts: Vec<(f64, f64)> = order
            .iter()
            .enumerate()
            .map(|(k, &f)| (idx[f].st, k as f64))
            .collect();
        fig.panels.push(Panel {
            title,
            x_range: (lo, hi),
            y_range: (-0.5, n as f64 - 0.5),
            series: vec![record("S_T", &pts)?],
        });
    }
    Ok(fig)
}
