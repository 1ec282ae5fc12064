//! The frequency study's figures: the Bode plot of the nonlinear model beside its
//! linearization (with the first-order tolerance band when tolerances are given), and the
//! tornado of the bandwidth, drawn from a [`FrequencyResponse`] (module `frequency`).

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::style::{FONT, GREY, LABEL, TICK, TITLE, colour};
use super::{Figure, Panel, PlotError, category_labels, padded, record};
use crate::frequency::FrequencyResponse;
use crate::params::ParamId;

/// Bars in the bandwidth's tornado.
pub const BANDWIDTH_BARS: usize = 10;

/// Gain and phase over log f: the nonlinear response (dots and line), the linearized model
/// (dashed), nominal ± 3σ of first order where `band` (σ of gain and phase per point,
/// [`crate::frequency::first_order_band`]) is given, and the −3 dB, −90° and bandwidth
/// frequencies marked.
pub fn bode<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    r: &FrequencyResponse,
    title: &str,
    band: Option<&[(f64, f64)]>,
) -> Result<Figure, PlotError> {
    if r.points.len() < 2 {
        return Err(PlotError::Empty("a Bode plot needs two frequencies"));
    }
    let (title_area, body) = area.split_vertically(40);
    title_area.titled(title, (FONT, TITLE))?;
    let rows = body.split_evenly((2, 1));
    let f: Vec<f64> = r.points.iter().map(|p| p.freq_hz).collect();
    let (f0, f1) = (f[0], f[f.len() - 1]);
    let metric = |name: &str| {
        r.metrics
            .iter()
            .find(|m| m.name == name)
            .map_or(f64::NAN, |m| m.value)
    };
    let mut fig = Figure::default();
    // row 0: gain (dB), crossing −3; row 1: phase (°), crossing −90
    let rows_spec: [(&str, f64, &str); 2] =
        [("gain [dB]", -3.0, "f₋₃dB"), ("phase [°]", -90.0, "f₋₉₀°")];
    for (which, (row, (label, level, mark))) in rows.iter().zip(rows_spec).enumerate() {
        let pick = |pair: &(f64, f64)| if which == 0 { pair.0 } else { pair.1 };
        let read = |p: &crate::frequency::Measured| {
            if which == 0 { p.gain_db } else { p.phase_deg }
        };
        let (linear, sigma) = (pick, pick);
        let nl: Vec<(f64, f64)> = r.points.iter().map(|p| (p.freq_hz, read(p))).collect();
        let lin: Vec<(f64, f64)> = f
            .iter()
            .zip(&r.linear)
            .map(|(&x, l)| (x, linear(l)))
            .collect();
        let edge = |sign: f64| -> Vec<(f64, f64)> {
            band.map_or(Vec::new(), |b| {
                nl.iter()
                    .zip(b)
                    .map(|(&(x, y), s)| (x, y + sign * 3.0 * sigma(s)))
                    .collect()
            })
        };
        let (lo, hi) = (edge(-1.0), edge(1.0));
        let ys = nl
            .iter()
            .chain(&lin)
            .chain(&lo)
            .chain(&hi)
            .map(|p| p.1)
            .filter(|v| v.is_finite());
        let (y0, y1) = ys.fold((level, level), |(a, b), v| (a.min(v), b.max(v)));
        let (y0, y1) = padded(y0, y1);
        let mut chart = ChartBuilder::on(row)
            .margin(10)
            .margin_right(24)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d((f0..f1).log_scale(), y0..y1)?;
        chart
            .configure_mesh()
            .x_desc("frequency [Hz]")
            .y_desc(label)
            .axis_desc_style((FONT, LABEL))
            .label_style((FONT, TICK))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        if band.is_some() {
            let area_pts: Vec<(f64, f64)> = lo.iter().chain(hi.iter().rev()).copied().collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    area_pts,
                    colour(0).mix(0.18).filled(),
                )))?
                .label("nominal ± 3σ (first order)")
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 18, y + 5)], colour(0).mix(0.18).filled())
                });
        }
        chart
            .draw_series(LineSeries::new(nl.clone(), colour(0).stroke_width(2)))?
            .label("nonlinear model, measured")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour(0).stroke_width(2))
            });
        chart.draw_series(nl.iter().map(|&p| Circle::new(p, 3, colour(0).filled())))?;
        // dashed on top: where the two agree the nonlinear line shows between the dashes
        chart
            .draw_series(DashedLineSeries::new(
                lin.clone(),
                7,
                5,
                colour(1).stroke_width(2),
            ))?
            .label("linearized at the operating point")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour(1).stroke_width(2))
            });
        // the level the crossing is read at, and the crossing
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(f0, level), (f1, level)],
            GREY.stroke_width(1),
        )))?;
        let fc = metric(if level == -3.0 {
            "f_3db_hz"
        } else {
            "phase_90_hz"
        });
        if fc.is_finite() {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(fc, y0), (fc, y1)],
                BLACK.stroke_width(1),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                format!(" {mark} = {fc:.3} Hz"),
                (fc, y1 - 0.06 * (y1 - y0)),
                (FONT, TICK + 1).into_font(),
            )))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(GREY)
            .label_font((FONT, TICK + 1))
            .draw()?;
        let mut series = vec![record("nonlinear", &nl)?, record("linearized", &lin)?];
        if band.is_some() {
            series.push(record("−3σ", &lo)?);
            series.push(record("+3σ", &hi)?);
        }
        fig.panels.push(Panel {
            title: label.to_string(),
            x_range: (f0, f1),
            y_range: (y0, y1),
            series,
        });
    }
    Ok(fig)
}

/// The tornado of the bandwidth: each parameter's first-order effect on it, the
/// [`BANDWIDTH_BARS`] largest. With `sigma_si` (a review's σ, SI units) the bars are the
/// change for +σ (vermillion) and −σ (blue) and the labels each one's share of σ²;
/// without, the change for +1% and −1% of each parameter.
pub fn bandwidth_tornado<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    r: &FrequencyResponse,
    alpha: &[f64],
    sigma_si: Option<&[f64]>,
) -> Result<Figure, PlotError> {
    let Some(m) = r.metrics.iter().find(|m| m.name == "bandwidth_hz") else {
        return Err(PlotError::Empty("no bandwidth metric"));
    };
    if !m.value.is_finite() {
        return Err(PlotError::Empty("the bandwidth lies beyond the grid"));
    }
    let (effects, what): (Vec<f64>, String) = match sigma_si {
        Some(s) => {
            let (sigma, e) = m.first_order(alpha, s);
            (
                e,
                format!("±σ of each tolerance (σ {sigma:.3} Hz); labels: share of σ²"),
            )
        }
        None => (
            m.relative.iter().map(|v| v / 100.0).collect(),
            "±1% of each parameter; labels: α ∂f/∂α [Hz]".to_string(),
        ),
    };
    let total: f64 = effects.iter().map(|e| e * e).sum();
    let mut order: Vec<usize> = (0..effects.len())
        .filter(|&j| effects[j].is_finite() && effects[j] != 0.0)
        .collect();
    order.sort_by(|&a, &b| {
        effects[b]
            .abs()
            .total_cmp(&effects[a].abs())
            .then(a.cmp(&b))
    });
    order.truncate(BANDWIDTH_BARS);
    order.reverse();
    let (title_area, body) = area.split_vertically(40);
    title_area.titled(
        &format!(
            "What moves the bandwidth ({:.3} Hz): change for {what}",
            m.value
        ),
        (FONT, TITLE - 3),
    )?;
    let reach = order.iter().map(|&j| effects[j].abs()).fold(0.0, f64::max);
    let (x0, x1) = padded(-reach * 1.4, reach * 1.4);
    let n = order.len();
    let labels: Vec<String> = order.iter().map(|&j| ParamId::ALL[j].label()).collect();
    let fmt = category_labels(&labels);
    let x_fmt = super::tick_in(x1 - x0);
    let mut chart = ChartBuilder::on(&body)
        .margin(10)
        .margin_right(24)
        .x_label_area_size(40)
        .y_label_area_size(110)
        .build_cartesian_2d(x0..x1, -0.5..(n as f64 - 0.5))?;
    chart
        .configure_mesh()
        .y_labels(n.max(1))
        .y_label_formatter(&fmt)
        .x_label_formatter(&x_fmt)
        .x_labels(7)
        .x_desc("Δ bandwidth [Hz]")
        .axis_desc_style((FONT, LABEL))
        .label_style((FONT, TICK))
        .disable_y_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let mut pts = Vec::new();
    for (k, &j) in order.iter().enumerate() {
        let (y, e) = (k as f64, effects[j]);
        chart.draw_series([
            Rectangle::new([(0.0, y - 0.34), (e, y + 0.34)], colour(1).filled()),
            Rectangle::new([(0.0, y - 0.34), (-e, y + 0.34)], colour(0).filled()),
        ])?;
        let text = match sigma_si {
            Some(_) => format!("{:.1}%", 100.0 * e * e / total),
            None => format!("{:+.3}", m.relative[j]),
        };
        chart.draw_series(std::iter::once(Text::new(
            text,
            (e.abs() + 0.03 * (x1 - x0), y),
            (FONT, TICK)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Center)),
        )))?;
        pts.push((e, y));
    }
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(0.0, -0.5), (0.0, n as f64 - 0.5)],
        GREY.stroke_width(1),
    )))?;
    Ok(Figure {
        panels: vec![Panel {
            title: "bandwidth".into(),
            x_range: (x0, x1),
            y_range: (-0.5, n as f64 - 0.5),
            series: vec![record("+ effect", &pts)?],
        }],
    })
}
