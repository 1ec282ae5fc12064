//! Figs. 15-18: the sensitivity index I_E (eq. 23) per load and over all conditions.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{FONT, LABEL, TICK, TITLE, colour};
use super::{Figure, Panel, PlotError, category_labels, colour_bar, draw_legend, record};
use crate::params::ParamId;
use crate::study::Study;

/// Figs. 15-17: I_E of the parameters at one load on a log axis, the amplitudes as
/// grouped bars; parameters below 1e-3 of the top one are left out, as in the paper.
pub fn index_bars<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    study: &Study,
    load_nm: f64,
) -> Result<Figure, PlotError> {
    let runs = study.at_load(load_nm);
    let Some(last) = runs.last() else {
        return Err(PlotError::Empty("no condition at this load"));
    };
    let top = runs
        .iter()
        .flat_map(|r| r.sensitivities.ie.iter())
        .cloned()
        .fold(0.0, f64::max);
    let mut shown: Vec<ParamId> = ParamId::ALL
        .into_iter()
        .filter(|p| {
            runs.iter()
                .any(|r| r.sensitivities.index_of(*p).unwrap_or(0.0) >= 1e-3 * top)
        })
        .collect();
    let ie_last = |p: &ParamId| last.sensitivities.index_of(*p).unwrap_or(0.0);
    shown.sort_by(|a, b| ie_last(b).total_cmp(&ie_last(a)).then(a.cmp(b)));
    let lo = runs
        .iter()
        .flat_map(|r| {
            shown
                .iter()
                .map(|p| r.sensitivities.index_of(*p).unwrap_or(top))
        })
        .fold(f64::INFINITY, f64::min);
    let y_range = (lo / 3.0, top * 3.0);
    let n = shown.len();
    let title = format!("Sensitivity index I_E for a 10% change, T_l = {load_nm} N·m");
    let mut chart = ChartBuilder::on(area)
        .caption(&title, (FONT, TITLE))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), (y_range.0..y_range.1).log_scale())?;
    let labels: Vec<String> = shown.iter().map(|p| p.label()).collect();
    let fmt = category_labels(&labels);
    chart
        .configure_mesh()
        .x_labels(n)
        .x_label_formatter(&fmt)
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .y_desc("I_E [rad·s]")
        .axis_desc_style((FONT, LABEL))
        .label_style((FONT, TICK - 1))
        .disable_x_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let k = runs.len() as f64;
    let w = 0.8 / k;
    let mut panel = Panel {
        title: title.clone(),
        x_range: (-0.5, n as f64 - 0.5),
        y_range,
        series: Vec::new(),
    };
    for (a, r) in runs.iter().enumerate() {
        let c = colour(a);
        let mut pts = Vec::new();
        for (i, p) in shown.iter().enumerate() {
            let v = r.sensitivities.index_of(*p).unwrap_or(0.0);
            let x0 = i as f64 - 0.4 + a as f64 * w;
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x0, y_range.0), (x0 + w * 0.92, v)],
                c.filled(),
            )))?;
            pts.push((i as f64, v));
        }
        let label = format!("{}°", r.condition.amplitude_deg);
        panel.series.push(record(&label, &pts)?);
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), u32>>())?
            .label(label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], c.filled()));
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight, TICK)?;
    Ok(Figure {
        panels: vec![panel],
    })
}

/// Viridis, sampled at nine points and interpolated linearly (perceptually uniform and
/// colour-blind safe).
pub(crate) fn viridis(s: f64) -> RGBColor {
    const V: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let x = s.clamp(0.0, 1.0) * 8.0;
    let i = (x.floor() as usize).min(7);
    let f = x - i as f64;
    let lerp = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    RGBColor(
        lerp(V[i].0, V[i + 1].0),
        lerp(V[i].1, V[i + 1].1),
        lerp(V[i].2, V[i + 1].2),
    )
}

/// Fig. 18: I_E of every parameter under every condition as a heat map of log10 I_E,
/// the value written in each cell.
pub fn index_summary<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    study: &Study,
) -> Result<Figure, PlotError> {
    let nc = study.runs.len();
    if nc == 0 {
        return Err(PlotError::Empty("no conditions in the study"));
    }
    let np = ParamId::ALL.len();
    let values: Vec<Vec<f64>> = study
        .runs
        .iter()
        .map(|r| r.sensitivities.ie.clone())
        .collect();
    let logs: Vec<f64> = values
        .iter()
        .flatten()
        .filter(|v| **v > 0.0)
        .map(|v| v.log10())
        .collect();
    let (lmin, lmax) = logs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    let (w, _) = area.dim_in_pixel();
    let (main, bar) = area.split_horizontally(w.saturating_sub(150));
    let title = "Sensitivity index I_E [rad·s] under the nine conditions (Fig. 18)";
    let mut chart = ChartBuilder::on(&main)
        .caption(title, (FONT, TITLE))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(110)
        .build_cartesian_2d((0..nc - 1).into_segmented(), (0..np - 1).into_segmented())?;
    let cond_labels: Vec<String> = study
        .runs
        .iter()
        .map(|r| {
            format!(
                "{}°, {} N·m",
                r.condition.amplitude_deg, r.condition.load_nm
            )
        })
        .collect();
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(nc)
        .y_labels(np)
        .x_label_formatter(&|v| match v {
            SegmentValue::CenterOf(i) if *i < nc => cond_labels[*i].clone(),
            _ => String::new(),
        })
        .y_label_formatter(&|v| match v {
            // α1 at the top
            SegmentValue::CenterOf(j) if *j < np => ParamId::ALL[np - 1 - *j].label(),
            _ => String::new(),
        })
        .label_style((FONT, TICK - 1))
        .draw()?;
    let mut pts = Vec::new();
    for (i, col) in values.iter().enumerate() {
        for (k, v) in col.iter().enumerate() {
            let j = np - 1 - k;
            let s = if *v > 0.0 {
                (v.log10() - lmin) / (lmax - lmin).max(1e-12)
            } else {
                0.0
            };
            let c = viridis(s);
            chart.draw_series(std::iter::once(Rectangle::new(
                [
                    (SegmentValue::Exact(i), SegmentValue::Exact(j)),
                    (SegmentValue::Exact(i + 1), SegmentValue::Exact(j + 1)),
                ],
                c.filled(),
            )))?;
            let text_colour = if s > 0.6 { BLACK } else { WHITE };
            chart.draw_series(std::iter::once(Text::new(
                format!("{v:.1e}"),
                (SegmentValue::CenterOf(i), SegmentValue::CenterOf(j)),
                (FONT, TICK - 2).into_font().color(&text_colour).pos(
                    plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Center,
                        plotters::style::text_anchor::VPos::Center,
                    ),
                ),
            )))?;
            pts.push((i as f64, *v));
        }
    }
    colour_bar(&bar, lmin, lmax, 57)?;
    Ok(Figure {
        panels: vec![Panel {
            title: title.to_string(),
            x_range: (0.0, nc as f64),
            y_range: (0.0, np as f64),
            series: vec![record("I_E", &pts)?],
        }],
    })
}
