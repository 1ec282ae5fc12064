//! The design review's figures: the tolerance bands of φ2 per load and the tornado chart of
//! each metric, drawn from [`ConditionReview`]s (module `review`).

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::style::{FONT, GREY, LABEL, TICK, TITLE, colour};
use super::{Curve, Figure, Panel, PlotError, category_labels, line_panel, padded, record};
use crate::review::{ConditionReview, Metric, critical_condition};

/// Parameters shown in a tornado panel: the largest shares.
pub const TORNADO_BARS: usize = 8;

fn curve(
    label: &str,
    pts: Vec<(f64, f64)>,
    c: RGBColor,
    style: (bool, bool),
    legend: bool,
) -> Curve {
    Curve {
        label: label.to_string(),
        pts,
        colour: c,
        dashed: style.0,
        dotted: style.1,
        width: 2,
        legend,
    }
}

/// The tolerance bands of φ2 at the conditions `reviews` (one load, a column each): the
/// nominal response, first order's nominal ± 3σ, second order's mean ± 3σ and Monte
/// Carlo's 1-99% envelope; the top row in degrees, the bottom row the same relative to the
/// nominal response, where the propagations' differences are visible.
pub fn tolerance_bands<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    reviews: &[&ConditionReview],
) -> Result<Figure, PlotError> {
    let Some(first) = reviews.first() else {
        return Err(PlotError::Empty("no condition to draw bands for"));
    };
    let (title_area, body) = area.split_vertically(40);
    let load = if first.condition.load_profile.is_some() {
        format!("T_l from {} N·m along a profile", first.condition.load_nm)
    } else {
        format!("T_l = {} N·m", first.condition.load_nm)
    };
    title_area.titled(
        &format!(
            "Tolerance bands of φ2 at {load} ({} Monte Carlo samples a condition)",
            first.samples
        ),
        (FONT, TITLE),
    )?;
    let cells = body.split_evenly((2, reviews.len()));
    let mut fig = Figure::default();
    for (c, r) in reviews.iter().enumerate() {
        let t_ms: Vec<f64> = r.bands.t.iter().map(|t| 1e3 * t).collect();
        let nominal: Vec<f64> = r.nominal_phi2.iter().map(|v| v.to_degrees()).collect();
        let of = |f: &dyn Fn(usize) -> f64, shift: bool| -> Vec<(f64, f64)> {
            (0..t_ms.len())
                .map(|k| {
                    let v = f(k).to_degrees();
                    (t_ms[k], if shift { v - nominal[k] } else { v })
                })
                .collect()
        };
        let s1 = &r.bands.phi2_sigma;
        let nom = &r.nominal_phi2;
        for (row, shift) in [(0, false), (1, true)] {
            let mut curves = vec![
                curve(
                    "first order ±3σ",
                    of(&|k| nom[k] + 3.0 * s1[k], shift),
                    colour(0),
                    (false, false),
                    true,
                ),
                curve(
                    "",
                    of(&|k| nom[k] - 3.0 * s1[k], shift),
                    colour(0),
                    (false, false),
                    false,
                ),
            ];
            if let Some(so) = &r.second {
                curves.push(curve(
                    "second order mean ±3σ",
                    of(&|k| so.mean[k] + 3.0 * so.sigma[k], shift),
                    colour(1),
                    (true, false),
                    true,
                ));
                curves.push(curve(
                    "",
                    of(&|k| so.mean[k] - 3.0 * so.sigma[k], shift),
                    colour(1),
                    (true, false),
                    false,
                ));
            }
            curves.push(curve(
                "Monte Carlo 1-99%",
                of(&|k| r.mc_phi2[k].p99, shift),
                colour(2),
                (false, true),
                true,
            ));
            curves.push(curve(
                "",
                of(&|k| r.mc_phi2[k].p01, shift),
                colour(2),
                (false, true),
                false,
            ));
            curves.push(curve(
                "nominal",
                of(&|k| nom[k], shift),
                RGBColor(0, 0, 0),
                (false, false),
                true,
            ));
            let title = if shift {
                format!("condition {}: relative to the nominal", r.number)
            } else {
                format!(
                    "condition {}: {}",
                    r.number,
                    r.condition.command.describe(r.condition.amplitude_deg)
                )
            };
            let y = if c == 0 {
                if shift {
                    "φ2 − nominal [°]"
                } else {
                    "φ2 [°]"
                }
            } else {
                ""
            };
            let legend = (c == 0 && !shift).then_some(SeriesLabelPosition::LowerRight);
            fig.panels.push(line_panel(
                &cells[row * reviews.len() + c],
                &title,
                if row == 1 { "t [ms]" } else { "" },
                y,
                &curves,
                legend,
                (TITLE - 2, LABEL + 1, TICK + 1),
            )?);
        }
    }
    Ok(fig)
}

/// The tornado chart of every metric: at the metric's critical condition
/// ([`critical_condition`]), the first-order change of the metric for one σ of each
/// toleranced parameter either way (σ_m √share, signed by ∂m/∂α), the
/// [`TORNADO_BARS`] largest, with each one's share of the variance. A metric without a
/// derivative at any condition gets a panel that says so.
pub fn tornado<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    reviews: &[ConditionReview],
) -> Result<Figure, PlotError> {
    if reviews.is_empty() {
        return Err(PlotError::Empty("no condition for a tornado chart"));
    }
    let (title_area, body) = area.split_vertically(40);
    title_area.titled(
        "What moves each metric: first-order change for +σ (vermillion) and −σ (blue) of each tolerance, at its critical condition; labels: share of σ²",
        (FONT, TITLE - 2),
    )?;
    let cells = body.split_evenly((3, 2));
    let mut fig = Figure::default();
    for (metric, cell) in Metric::ALL.into_iter().zip(cells.iter()) {
        let Some(i) = critical_condition(reviews, metric) else {
            let title = format!("{}: no derivative at any condition", metric.name());
            cell.titled(&title, (FONT, TITLE - 4))?;
            fig.panels.push(Panel {
                title,
                x_range: (0.0, 0.0),
                y_range: (0.0, 0.0),
                series: Vec::new(),
            });
            continue;
        };
        let r = &reviews[i];
        let m = r.metric(metric);
        let share = &r.bands.share[metric.index()];
        let gradient = &r.sensitivities.gradient[metric.index()];
        let mut order: Vec<usize> = (0..share.len()).filter(|&j| share[j] > 0.0).collect();
        order.sort_by(|&a, &b| share[b].total_cmp(&share[a]).then(a.cmp(&b)));
        order.truncate(TORNADO_BARS);
        // largest on top: the y axis counts upwards
        order.reverse();
        let bars: Vec<(String, f64, f64)> = order
            .iter()
            .map(|&j| {
                let p = r.sensitivities.params[j];
                let effect = gradient[j].signum() * m.sigma_first * share[j].sqrt();
                (p.label(), effect, share[j])
            })
            .collect();
        let reach = bars.iter().map(|b| b.1.abs()).fold(0.0, f64::max);
        let (x0, x1) = padded(-reach * 1.35, reach * 1.35);
        let title = format!(
            "{} [{}], condition {}: nominal {:.4}, σ {:.3}",
            metric.name(),
            metric.unit(),
            r.number,
            m.nominal,
            m.sigma_first
        );
        let n = bars.len();
        let mut chart = ChartBuilder::on(cell)
            .caption(&title, (FONT, TITLE - 5))
            .margin(8)
            .margin_right(16)
            .x_label_area_size(36)
            .y_label_area_size(110)
            .build_cartesian_2d(x0..x1, -0.5..(n as f64 - 0.5))?;
        let labels: Vec<String> = bars.iter().map(|b| b.0.clone()).collect();
        let fmt = category_labels(&labels);
        let x_fmt = super::tick_in(x1 - x0);
        chart
            .configure_mesh()
            .y_labels(n.max(1))
            .y_label_formatter(&fmt)
            .x_label_formatter(&x_fmt)
            .x_labels(5)
            .x_desc(format!("Δ {} [{}]", metric.name(), metric.unit()))
            .axis_desc_style((FONT, LABEL - 2))
            .label_style((FONT, TICK))
            .disable_y_mesh()
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (k, (_, effect, s)) in bars.iter().enumerate() {
            let y = k as f64;
            // +σ of the parameter moves the metric by `effect`, −σ by −effect
            chart.draw_series([
                Rectangle::new([(0.0, y - 0.34), (*effect, y + 0.34)], colour(1).filled()),
                Rectangle::new([(0.0, y - 0.34), (-*effect, y + 0.34)], colour(0).filled()),
            ])?;
            chart.draw_series(std::iter::once(Text::new(
                format!("{:.1}%", 100.0 * s),
                (effect.abs() + 0.04 * (x1 - x0), y),
                (FONT, TICK)
                    .into_font()
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Left, VPos::Center)),
            )))?;
        }
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(0.0, -0.5), (0.0, n as f64 - 0.5)],
            GREY.stroke_width(1),
        )))?;
        let pts: Vec<(f64, f64)> = bars
            .iter()
            .enumerate()
            .map(|(k, b)| (b.1, k as f64))
            .collect();
        fig.panels.push(Panel {
            title,
            x_range: (x0, x1),
            y_range: (-0.5, n as f64 - 0.5),
            series: vec![record("+σ effect", &pts)?],
        });
    }
    Ok(fig)
}
