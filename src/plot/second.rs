//! Second-order figures: the 23×23 interaction map, re-simulation against both orders,
//! and the integrated errors of both orders.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::index::viridis;
use super::style::{FONT, GREY, LABEL, TICK, TITLE, colour};
use super::{Curve, Figure, Panel, PlotError, colour_bar, draw_legend, line_panel, record};
use crate::params::ParamId;
use crate::sensitivity::second_order::pair_index;
use crate::study::{ConditionRun, Study};

/// The 23×23 map of the interaction index I_ij = ∫|μ_{1,ij} δα_i δα_j| dt (log colour
/// scale; the diagonal is the pure second-order term of each parameter).
pub fn interaction_map<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    run: &ConditionRun,
) -> Result<Figure, PlotError> {
    let so = &run
        .second
        .as_ref()
        .ok_or(PlotError::Empty("no second-order results"))?
        .hessian;
    let p = so.p();
    let value = |i: usize, j: usize| so.interaction[pair_index(i, j, p)];
    let all: Vec<f64> = (0..p)
        .flat_map(|i| (0..p).map(move |j| (i, j)))
        .map(|(i, j)| value(i, j))
        .collect();
    let lmax = all.iter().cloned().fold(0.0, f64::max).log10();
    // five decades below the strongest is the floor of the colour scale
    let lmin = lmax - 5.0;
    let (w, _) = area.dim_in_pixel();
    let (main, bar) = area.split_horizontally(w.saturating_sub(130));
    let title = format!("Interaction index I_ij [rad·s], {}", run.condition.label());
    let mut chart = ChartBuilder::on(&main)
        .caption(&title, (FONT, TITLE))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(95)
        .build_cartesian_2d((0..p - 1).into_segmented(), (0..p - 1).into_segmented())?;
    // columns carry the short α number (the full labels would overlap), rows the symbol
    let label = |v: &SegmentValue<usize>, flip: bool| match v {
        SegmentValue::CenterOf(i) if *i < p => {
            if flip {
                ParamId::ALL[p - 1 - *i].label()
            } else {
                format!("α{}", ParamId::ALL[*i].number())
            }
        }
        _ => String::new(),
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(p)
        .y_labels(p)
        .x_label_formatter(&|v| label(v, false))
        .y_label_formatter(&|v| label(v, true))
        .label_style((FONT, TICK - 2))
        .draw()?;
    let mut pts = Vec::new();
    for i in 0..p {
        for j in 0..p {
            let v = value(i, j);
            let s = if v > 0.0 {
                ((v.log10() - lmin) / (lmax - lmin)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let row = p - 1 - j;
            chart.draw_series(std::iter::once(Rectangle::new(
                [
                    (SegmentValue::Exact(i), SegmentValue::Exact(row)),
                    (SegmentValue::Exact(i + 1), SegmentValue::Exact(row + 1)),
                ],
                viridis(s).filled(),
            )))?;
            pts.push((i as f64, v));
        }
    }
    colour_bar(&bar, lmin, lmax, 52)?;
    Ok(Figure {
        panels: vec![Panel {
            title,
            x_range: (0.0, p as f64),
            y_range: (0.0, p as f64),
            series: vec![record("I_ij", &pts)?],
        }],
    })
}

/// δφ2 from re-simulation (solid) against the first-order (dashed) and second-order
/// (dotted) predictions at ±20%, one panel per verified parameter.
pub fn order_comparison<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    run: &ConditionRun,
) -> Result<Figure, PlotError> {
    let second = run
        .second
        .as_ref()
        .ok_or(PlotError::Empty("no second-order results"))?;
    let mut params: Vec<ParamId> = second.checks.iter().map(|c| c.param).collect();
    params.dedup();
    let (head, body) = area.split_vertically(56);
    head.draw(&Text::new(
        format!(
            "Re-simulation vs first- and second-order prediction, {}",
            run.condition.label()
        ),
        (12, 8),
        (FONT, TITLE - 2),
    ))?;
    let mut x = 12;
    for (k, f) in [0.2, -0.2].iter().enumerate() {
        head.draw(&PathElement::new(
            vec![(x, 44), (x + 28, 44)],
            colour(k).stroke_width(3),
        ))?;
        head.draw(&Text::new(
            format!("{:+.0}%", 100.0 * f),
            (x + 34, 36),
            (FONT, LABEL),
        ))?;
        x += 110;
    }
    for (k, name) in ["re-simulated", "first order", "second order"]
        .iter()
        .enumerate()
    {
        let segs: &[(i32, i32)] = match k {
            0 => &[(0, 28)],
            1 => &[(0, 7), (11, 18), (22, 28)],
            _ => &[(0, 2), (6, 8), (12, 14), (18, 20), (24, 26)],
        };
        for (a, b) in segs {
            head.draw(&PathElement::new(
                vec![(x + a, 44), (x + b, 44)],
                BLACK.stroke_width(2),
            ))?;
        }
        head.draw(&Text::new(*name, (x + 34, 36), (FONT, LABEL)))?;
        x += 170;
    }
    let cells = body.split_evenly((params.len().div_ceil(2), 2));
    let t = &second.hessian.first.t;
    let mut fig = Figure::default();
    for (cell, p) in cells.iter().zip(&params) {
        let mut curves = Vec::new();
        for (k, f) in [0.2, -0.2].iter().enumerate() {
            let Some(c) = second
                .checks
                .iter()
                .find(|c| c.param == *p && c.fraction == *f)
            else {
                continue;
            };
            let series = |v: &[f64]| t.iter().zip(v).map(|(t, v)| (*t, *v)).collect::<Vec<_>>();
            let base = Curve {
                label: String::new(),
                pts: Vec::new(),
                colour: colour(k),
                dashed: false,
                dotted: false,
                width: 2,
                legend: false,
            };
            curves.push(Curve {
                label: format!("{f:+} re-simulated"),
                pts: series(&c.direct),
                ..base.clone()
            });
            curves.push(Curve {
                label: format!("{f:+} first order"),
                pts: series(&c.first_order),
                dashed: true,
                ..base.clone()
            });
            curves.push(Curve {
                label: format!("{f:+} second order"),
                pts: series(&c.second_order),
                dotted: true,
                width: 3,
                ..base
            });
        }
        fig.panels.push(line_panel(
            cell,
            &p.label(),
            "t [s]",
            "δφ2 [rad]",
            &curves,
            None,
            (TITLE - 4, LABEL, TICK),
        )?);
    }
    Ok(fig)
}

/// Integrated error ∫|re-simulated − predicted| dt of the second-order prediction against
/// the first-order one, for every check of every condition (log–log): points below the
/// diagonal are where second order helps.
pub fn order_errors<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    study: &Study,
) -> Result<Figure, PlotError> {
    let checks: Vec<_> = study
        .runs
        .iter()
        .filter_map(|r| r.second.as_ref())
        .flat_map(|s| s.checks.iter())
        .collect();
    if checks.is_empty() {
        return Err(PlotError::Empty("no second-order results"));
    }
    let all: Vec<f64> = checks
        .iter()
        .flat_map(|c| [c.integrated_error_first, c.integrated_error_second])
        .collect();
    let lo = all.iter().cloned().fold(f64::INFINITY, f64::min) / 2.0;
    let hi = all.iter().cloned().fold(0.0, f64::max) * 2.0;
    let title = "Integrated error of the predictions, every condition and check";
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, TITLE))
        .margin(14)
        .x_label_area_size(55)
        .y_label_area_size(85)
        .build_cartesian_2d((lo..hi).log_scale(), (lo..hi).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("first order: ∫|δφ2 − λ₁δα| dt [rad·s]")
        .y_desc("second order [rad·s]")
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .axis_desc_style((FONT, LABEL))
        .label_style((FONT, TICK))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    chart
        .draw_series(LineSeries::new(
            vec![(lo, lo), (hi, hi)],
            GREY.stroke_width(2),
        ))?
        .label("equal error")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], GREY.stroke_width(2)));
    chart
        .draw_series(DashedLineSeries::new(
            vec![(lo, lo / 3.0), (hi, hi / 3.0)],
            6,
            4,
            GREY.stroke_width(2),
        ))?
        .label("3× smaller")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 8, y)], GREY.stroke_width(2)));
    let mut params: Vec<ParamId> = checks.iter().map(|c| c.param).collect();
    params.sort();
    params.dedup();
    let mut panel = Panel {
        title: title.to_string(),
        x_range: (lo, hi),
        y_range: (lo, hi),
        series: Vec::new(),
    };
    for (k, p) in params.iter().enumerate() {
        let pts: Vec<(f64, f64)> = checks
            .iter()
            .filter(|c| c.param == *p)
            .map(|c| (c.integrated_error_first, c.integrated_error_second))
            .collect();
        let col = colour(k);
        panel.series.push(record(&p.label(), &pts)?);
        // later parameters get smaller dots, drawn on top, so that coinciding ones (K_d and
        // K_p have identical δφ2) both stay visible
        let r = 9u32.saturating_sub(k as u32).max(3);
        chart
            .draw_series(pts.iter().map(|&pt| Circle::new(pt, r, col.filled())))?
            .label(p.label())
            .legend(move |(x, y)| Circle::new((x + 8, y), r.min(6), col.filled()));
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, TICK)?;
    Ok(Figure {
        panels: vec![panel],
    })
}
