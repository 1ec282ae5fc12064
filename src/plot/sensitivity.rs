//! Figs. 7, 8 and 12-14: sensitivity functions, δφ2 for a 10% change, verification.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{FONT, GREY, LABEL, TICK, TITLE, colour};
use super::{Curve, Figure, PlotError, line_panel};
use crate::params::ParamId;
use crate::study::{ConditionRun, Study};

/// SI unit of α_i (angles in radians, as the model uses them).
fn si_unit(p: ParamId) -> &'static str {
    match p.info().unit {
        _ if p.info().degrees => "rad",
        "-" => "1",
        u => u,
    }
}

/// The key of the amplitude colours in a figure's header: a line and "u = …°" per run,
/// starting at `x0` and `spacing` apart, lines at height `y`; returns the x after the last.
fn amplitude_key<DB: DrawingBackend>(
    head: &DrawingArea<DB, Shift>,
    runs: &[&ConditionRun],
    x0: i32,
    spacing: i32,
    y: i32,
) -> Result<i32, PlotError> {
    let mut x = x0;
    for (i, r) in runs.iter().enumerate() {
        head.draw(&PathElement::new(
            vec![(x, y), (x + 30, y)],
            colour(i).stroke_width(3),
        ))?;
        head.draw(&Text::new(
            format!("u = {}°", r.condition.amplitude_deg),
            (x + 36, y - 9),
            (FONT, LABEL),
        ))?;
        x += spacing;
    }
    Ok(x)
}

/// Fig. 7: λ_{1,i}(t) = ∂φ2/∂α_i for every parameter at one load (the paper shows no
/// load), one small panel per parameter since their magnitudes differ by orders, the
/// amplitudes as colours.
pub fn sensitivity_functions<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    study: &Study,
    load_nm: f64,
) -> Result<Figure, PlotError> {
    let runs = study.at_load(load_nm);
    if runs.is_empty() {
        return Err(PlotError::Empty("no condition at this load"));
    }
    let (head, body) = area.split_vertically(44);
    head.draw(&Text::new(
        format!(
            "Sensitivity functions λ₁ = ∂φ2/∂αᵢ over t ∈ [0, 0.3] s, T_l = {load_nm} N·m (Fig. 7)"
        ),
        (12, 10),
        (FONT, TITLE),
    ))?;
    amplitude_key(&head, &runs, 980, 130, 22)?;
    let cells = body.split_evenly((6, 4));
    let mut fig = Figure::default();
    for (cell, p) in cells.iter().zip(ParamId::ALL) {
        let j = p.index();
        let curves: Vec<Curve> = runs
            .iter()
            .enumerate()
            .map(|(i, r)| Curve {
                label: format!("{}°", r.condition.amplitude_deg),
                pts: r
                    .sensitivities
                    .t
                    .iter()
                    .zip(&r.sensitivities.lambda[j])
                    .map(|(t, l)| (*t, l[0]))
                    .collect(),
                colour: colour(i),
                dashed: false,
                dotted: false,
                width: 2,
                legend: false,
            })
            .collect();
        let title = match si_unit(p) {
            "1" => format!("{}  [rad]", p.label()),
            u => format!("{}  [rad/{u}]", p.label()),
        };
        fig.panels.push(line_panel(
            cell,
            &title,
            "",
            "",
            &curves,
            None,
            (15, 13, 12),
        )?);
    }
    Ok(fig)
}

/// How each parameter is drawn in Fig. 8: the product K_d·K_axv·K_p as one curve (its
/// three δφ2 are identical), the other most sensitive ones in distinct colours and dashes,
/// the rest thin grey.
/// Parameters drawn as one curve, and their (colour index, dashed) or `None` for grey.
type CurveStyle = (Vec<ParamId>, Option<(usize, bool)>);

fn styles(study: &Study) -> Vec<CurveStyle> {
    // most sensitive parameters over all conditions, by their best rank
    let mut best: Vec<(ParamId, usize)> = ParamId::ALL.iter().map(|p| (*p, usize::MAX)).collect();
    for r in &study.runs {
        for k in r.sensitivities.ranking() {
            let e = &mut best[k.param.index()];
            e.1 = e.1.min(k.rank);
        }
    }
    let product = [ParamId::Kd, ParamId::Kaxv, ParamId::Kp];
    best.retain(|(p, _)| !product.contains(p));
    best.sort_by_key(|(p, r)| (*r, p.index()));
    let mut out = vec![(product.to_vec(), Some((0, false)))];
    for (k, (p, _)) in best.iter().enumerate() {
        let style = if k < 15 {
            Some(((k + 1) % 8, k + 1 >= 8))
        } else {
            None
        };
        out.push((vec![*p], style));
    }
    out
}

/// Fig. 8: δφ2 = λ_{1,i} δα_i for a 10% change of each parameter (eq. 22), one panel per
/// condition, with a shared legend.
pub fn delta_phi2<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    study: &Study,
) -> Result<Figure, PlotError> {
    if study.runs.is_empty() {
        return Err(PlotError::Empty("no conditions in the study"));
    }
    let styles = styles(study);
    let (w, _) = area.dim_in_pixel();
    let (grid, legend_area) = area.split_horizontally(w.saturating_sub(250));
    let rows = study.runs.len().div_ceil(3);
    let cells = grid.split_evenly((rows, 3));
    let mut fig = Figure::default();
    for (cell, r) in cells.iter().zip(&study.runs) {
        let s = &r.sensitivities;
        let mut curves = Vec::new();
        // grey ones first, so the coloured ones are drawn on top
        for (params, style) in styles.iter().rev() {
            let j = s.position(params[0]).expect("all 23");
            let pts: Vec<(f64, f64)> =
                s.t.iter()
                    .zip(s.delta_phi2(j))
                    .map(|(t, d)| (*t, d))
                    .collect();
            let label = params
                .iter()
                .map(|p| p.label())
                .collect::<Vec<_>>()
                .join(" = ");
            curves.push(match style {
                Some((c, dashed)) => Curve {
                    label,
                    pts,
                    colour: colour(*c),
                    dashed: *dashed,
                    dotted: false,
                    width: 2,
                    legend: false,
                },
                None => Curve {
                    label,
                    pts,
                    colour: GREY,
                    dashed: false,
                    dotted: false,
                    width: 1,
                    legend: false,
                },
            });
        }
        let title = r.condition.label();
        fig.panels.push(line_panel(
            cell,
            &title,
            "t [s]",
            "δφ2 [rad]",
            &curves,
            None,
            (16, 14, 12),
        )?);
    }
    // shared legend
    legend_area.draw(&Text::new("10% change of", (10, 30), (FONT, LABEL)))?;
    let mut y = 60;
    for (params, style) in &styles {
        let Some((c, dashed)) = style else { continue };
        let col = colour(*c);
        if *dashed {
            for k in 0..3 {
                let x0 = 10 + 12 * k;
                legend_area.draw(&PathElement::new(
                    vec![(x0, y), (x0 + 7, y)],
                    col.stroke_width(3),
                ))?;
            }
        } else {
            legend_area.draw(&PathElement::new(
                vec![(10, y), (42, y)],
                col.stroke_width(3),
            ))?;
        }
        let text = if params.len() > 1 {
            "α17, α22, α23 (K_d K_axv K_p)".to_string()
        } else {
            params[0].label()
        };
        legend_area.draw(&Text::new(text, (50, y - 8), (FONT, TICK)))?;
        y += 26;
    }
    legend_area.draw(&PathElement::new(
        vec![(10, y), (42, y)],
        GREY.stroke_width(1),
    ))?;
    legend_area.draw(&Text::new("all others", (50, y - 8), (FONT, TICK)))?;
    Ok(fig)
}

/// Figs. 12-14: δφ2 from re-simulation with the parameter changed by +10% (solid)
/// against the first-order prediction λ_1 δα (dashed), for the parameters the paper
/// verifies, at one load.
pub fn verification<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    study: &Study,
    load_nm: f64,
) -> Result<Figure, PlotError> {
    let runs = study.at_load(load_nm);
    let Some(first) = runs.first() else {
        return Err(PlotError::Empty("no condition at this load"));
    };
    let params: Vec<ParamId> = first.verification.iter().map(|v| v.param).collect();
    let (head, body) = area.split_vertically(40);
    // shared legend: colours are amplitudes, solid is re-simulated, dashed first order
    let x = amplitude_key(&head, &runs, 20, 140, 20)?;
    head.draw(&PathElement::new(
        vec![(x + 20, 20), (x + 50, 20)],
        BLACK.stroke_width(2),
    ))?;
    head.draw(&Text::new(
        "re-simulated with +10%",
        (x + 56, 11),
        (FONT, LABEL),
    ))?;
    for k in 0..3 {
        let x0 = x + 290 + 11 * k;
        head.draw(&PathElement::new(
            vec![(x0, 20), (x0 + 6, 20)],
            BLACK.stroke_width(2),
        ))?;
    }
    head.draw(&Text::new(
        "first order λ₁δα (eq. 22)",
        (x + 330, 11),
        (FONT, LABEL),
    ))?;
    let cells = body.split_evenly((params.len().div_ceil(2), 2));
    let mut fig = Figure::default();
    for (cell, p) in cells.iter().zip(&params) {
        let mut curves = Vec::new();
        for (i, r) in runs.iter().enumerate() {
            let v = r
                .verification
                .iter()
                .find(|v| v.param == *p)
                .expect("same parameters");
            let t = &r.sensitivities.t;
            let a = r.condition.amplitude_deg;
            curves.push(Curve {
                label: format!("{a}°, re-simulated"),
                pts: t.iter().zip(&v.direct).map(|(t, d)| (*t, *d)).collect(),
                colour: colour(i),
                dashed: false,
                dotted: false,
                width: 2,
                legend: false,
            });
            curves.push(Curve {
                label: format!("{a}°, first order"),
                pts: t
                    .iter()
                    .zip(&v.first_order)
                    .map(|(t, d)| (*t, *d))
                    .collect(),
                colour: colour(i),
                dashed: true,
                dotted: false,
                width: 2,
                legend: false,
            });
        }
        let title = format!(
            "{} +{:.0}%, T_l = {load_nm} N·m",
            p.label(),
            100.0 * first.verification[0].fraction
        );
        fig.panels.push(line_panel(
            cell,
            &title,
            "t [s]",
            "δφ2 [rad]",
            &curves,
            None,
            (TITLE - 4, LABEL, TICK),
        )?);
    }
    Ok(fig)
}
