//! Fig. 10: the step responses of the nine conditions and their rise times.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{FONT, LABEL, TICK, TITLE, colour};
use super::{Figure, Panel, PlotError, category_labels, draw_legend, padded, record};
use crate::error::Error;
use crate::metrics::rise_time;
use crate::study::Study;

/// A measured step response (e.g. from a test rig) to overlay on Fig. 10b.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredResponse {
    /// Table 2's condition it belongs to.
    pub condition: usize,
    /// Sample times (s).
    pub t: Vec<f64>,
    /// Shaft angle φ2 (rad).
    pub phi2: Vec<f64>,
}

impl MeasuredResponse {
    /// Parses a CSV with the header `t_s,phi2_rad`.
    pub fn from_csv(condition: usize, text: &str) -> Result<Self, String> {
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        match lines.next().map(str::trim) {
            Some("t_s,phi2_rad") => {}
            other => {
                return Err(format!(
                    "expected the header `t_s,phi2_rad`, found {other:?}"
                ));
            }
        }
        let (mut t, mut phi2) = (Vec::new(), Vec::new());
        for (i, line) in lines.enumerate() {
            let mut it = line.split(',').map(|v| v.trim().parse::<f64>());
            match (it.next(), it.next(), it.next()) {
                (Some(Ok(a)), Some(Ok(b)), None) if a.is_finite() && b.is_finite() => {
                    t.push(a);
                    phi2.push(b);
                }
                _ => {
                    return Err(format!(
                        "line {}: expected two finite numbers, found `{line}`",
                        i + 2
                    ));
                }
            }
        }
        if t.len() < 2 || t.windows(2).any(|w| w[1] <= w[0]) {
            return Err("need at least two samples with increasing t_s".into());
        }
        Ok(Self { condition, t, phi2 })
    }

    /// The command lines' `N=FILE.csv` (`--measured 5=rig.csv`): Table 2's condition N and
    /// the file [`MeasuredResponse::load`] reads.
    pub fn from_spec(spec: &str) -> Result<Self, String> {
        let (n, file) = spec
            .split_once('=')
            .ok_or_else(|| format!("--measured takes N=FILE, not `{spec}`"))?;
        let n: usize = n
            .parse()
            .map_err(|_| format!("--measured: `{n}` is not a condition number"))?;
        Self::load(n, std::path::Path::new(file)).map_err(|e| e.to_string())
    }

    /// Reads [`MeasuredResponse::from_csv`] from a file.
    pub fn load(condition: usize, path: &std::path::Path) -> Result<Self, Error> {
        let text = crate::io::read_text(path)?;
        Self::from_csv(condition, &text).map_err(|message| Error::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidData, message),
        })
    }
}

/// Fig. 10a: φ2(t) of every condition, one panel per load, the 90% rise time marked.
pub fn step_responses<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    study: &Study,
) -> Result<Figure, PlotError> {
    let loads = study.loads();
    if loads.is_empty() {
        return Err(PlotError::Empty("no conditions in the study"));
    }
    let areas = area.split_evenly((1, loads.len()));
    let mut fig = Figure::default();
    let y_max = study
        .runs
        .iter()
        .flat_map(|r| r.solution.component(0))
        .fold(0.0_f64, |m, v| m.max(v.to_degrees()));
    for (a, load) in areas.iter().zip(&loads) {
        let runs = study.at_load(*load);
        let horizon = runs
            .iter()
            .map(|r| r.condition.horizon_s)
            .fold(0.0, f64::max);
        let y_range = padded(0.0, y_max);
        let title = format!("T_l = {load} N·m");
        let mut chart = ChartBuilder::on(a)
            .caption(&title, (FONT, TITLE))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..horizon, y_range.0..y_range.1)?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc("φ2 [deg]")
            .axis_desc_style((FONT, LABEL))
            .label_style((FONT, TICK))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let mut panel = Panel {
            title,
            x_range: (0.0, horizon),
            y_range,
            series: Vec::new(),
        };
        for (i, r) in runs.iter().enumerate() {
            let pts: Vec<(f64, f64)> = r
                .solution
                .t
                .iter()
                .zip(r.solution.component(0))
                .map(|(t, p)| (*t, p.to_degrees()))
                .collect();
            let tr = r.metrics.rise_time_s;
            let label = format!("{}°: t_r = {:.1} ms", r.condition.amplitude_deg, tr * 1e3);
            panel.series.push(record(&label, &pts)?);
            let c = colour(i);
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], c.stroke_width(2))
                });
            // the 90% rise time: a marker on the curve and a drop line to the time axis
            let y90 = 0.9 * r.metrics.final_phi2_rad.to_degrees();
            if tr.is_finite() {
                chart.draw_series(DashedLineSeries::new(
                    vec![(tr, y_range.0), (tr, y90)],
                    5,
                    4,
                    c.stroke_width(1),
                ))?;
                chart.draw_series(std::iter::once(Circle::new((tr, y90), 5, c.filled())))?;
                panel.series.push(record(
                    &format!("{}°: 90% rise time marker", r.condition.amplitude_deg),
                    &[(tr, y90)],
                )?);
            }
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight, TICK)?;
        fig.panels.push(panel);
    }
    Ok(fig)
}

/// Fig. 10b: the 90% rise time of each condition, with measured responses (if any) beside.
pub fn rise_times<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    study: &Study,
    measured: &[MeasuredResponse],
) -> Result<Figure, PlotError> {
    let n = study.runs.len();
    if n == 0 {
        return Err(PlotError::Empty("no conditions in the study"));
    }
    let model: Vec<f64> = study
        .runs
        .iter()
        .map(|r| r.metrics.rise_time_s * 1e3)
        .collect();
    let meas: Vec<Option<f64>> = study
        .runs
        .iter()
        .map(|r| {
            measured
                .iter()
                .find(|m| Some(m.condition) == r.condition.number)
                .map(|m| rise_time(&m.t, &m.phi2) * 1e3)
        })
        .collect();
    let top = model
        .iter()
        .chain(meas.iter().flatten())
        .cloned()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let y_range = (0.0, top * 1.15);
    let labels: Vec<String> = study
        .runs
        .iter()
        .map(|r| {
            format!(
                "{} ({}°, {})",
                r.condition.number.map_or("user".into(), |k| k.to_string()),
                r.condition.amplitude_deg,
                r.condition.load_nm
            )
        })
        .collect();
    let title = if measured.is_empty() {
        "90% rise time per condition (model)".to_string()
    } else {
        "90% rise time per condition: model and measured".to_string()
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&title, (FONT, TITLE))
        .margin(12)
        .x_label_area_size(55)
        .y_label_area_size(65)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), y_range.0..y_range.1)?;
    let fmt = category_labels(&labels);
    chart
        .configure_mesh()
        .x_labels(n)
        .x_label_formatter(&fmt)
        .x_desc("condition (amplitude, load torque [N·m])")
        .y_desc("t_r [ms]")
        .axis_desc_style((FONT, LABEL))
        .label_style((FONT, TICK))
        .disable_x_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let w = if measured.is_empty() { 0.35 } else { 0.2 };
    let load_index = |l: f64| study.loads().iter().position(|v| *v == l).unwrap_or(0);
    let mut pts = Vec::new();
    for (i, (r, v)) in study.runs.iter().zip(&model).enumerate() {
        let c = colour(load_index(r.condition.load_nm));
        let x = i as f64 - if measured.is_empty() { 0.0 } else { w };
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x - w, 0.0), (x + w, *v)],
            c.filled(),
        )))?;
        chart.draw_series(std::iter::once(Text::new(
            format!("{v:.1}"),
            (x - w, *v + 0.02 * top),
            (FONT, TICK - 2),
        )))?;
        pts.push((i as f64, *v));
    }
    let mut panel = Panel {
        title,
        x_range: (-0.5, n as f64 - 0.5),
        y_range,
        series: vec![record("model", &pts)?],
    };
    let mpts: Vec<(f64, f64)> = meas
        .iter()
        .enumerate()
        .filter_map(|(i, v)| v.map(|v| (i as f64, v)))
        .collect();
    if !mpts.is_empty() {
        for &(i, v) in &mpts {
            let x = i + w;
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x - w, 0.0), (x + w, v)],
                BLACK.mix(0.35).filled(),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                format!("{v:.1}"),
                (x - w, v + 0.02 * top),
                (FONT, TICK - 2),
            )))?;
        }
        panel.series.push(record("measured", &mpts)?);
    }
    // legend: one swatch per load, and the measured one
    for (k, load) in study.loads().iter().enumerate() {
        let c = colour(k);
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), u32>>())?
            .label(format!("model, T_l = {load} N·m"))
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], c.filled()));
    }
    if !mpts.is_empty() {
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), u32>>())?
            .label("measured")
            .legend(|(x, y)| {
                Rectangle::new([(x, y - 6), (x + 14, y + 6)], BLACK.mix(0.35).filled())
            });
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, TICK)?;
    Ok(Figure {
        panels: vec![panel],
    })
}
