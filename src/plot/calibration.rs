//! The calibration's figures (module [`crate::calibration`]): measured against fitted and
//! predicted responses, the residuals with their autocorrelation, the singular-value
//! spectrum with the directions the data determine worst, and the profiles.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{FONT, GREY, LABEL, TICK, TITLE, colour};
use super::{Curve, Figure, PlotError, category_labels, line_panel, record};
use crate::calibration::Observable;
use crate::calibration::diagnostics::Whiteness;
use crate::calibration::fit::Fit;
use crate::calibration::identifiability::{Identifiability, NULL_THRESHOLD};
use crate::calibration::profile::Profile;
use crate::calibration::validation::Validation;

const FONTS: (u32, u32, u32) = (16, 14, 12);

/// An observable in the unit the figures show it in: degrees, MPa, mm.
fn shown(o: Observable) -> (f64, &'static str) {
    match o {
        Observable::Phi2 => (180.0 / std::f64::consts::PI, "φ2 [°]"),
        Observable::P1 => (1e-6, "p1 [MPa]"),
        Observable::P2 => (1e-6, "p2 [MPa]"),
        Observable::Xv => (1e3, "x_v [mm]"),
    }
}

fn line(label: &str, pts: Vec<(f64, f64)>, c: RGBColor, dashed: bool, width: u32) -> Curve {
    Curve {
        label: label.to_string(),
        pts,
        colour: c,
        dashed,
        dotted: false,
        width,
        legend: !label.is_empty(),
    }
}

fn dotted(label: &str, pts: Vec<(f64, f64)>, c: RGBColor) -> Curve {
    Curve {
        dotted: true,
        ..line(label, pts, c, false, 2)
    }
}

/// Measured against the model: a row per fitted experiment (the fit) and per validation
/// experiment (the prediction with its ±2σ band), a column per measured quantity.
pub fn calibration_fit<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fit: &Fit,
    validations: &[Validation],
) -> Result<Figure, PlotError> {
    let (title_area, body) = area.split_vertically(40);
    title_area.titled(
        &format!(
            "Measured and calibrated responses: χ²/dof = {:.3} over {} values",
            fit.reduced_chi2(),
            fit.n_data
        ),
        (FONT, TITLE),
    )?;
    let cols = fit
        .predictions
        .iter()
        .map(|p| p.columns.len())
        .chain(validations.iter().map(|v| v.columns.len()))
        .max()
        .unwrap_or(1);
    let rows = fit.predictions.len() + validations.len();
    let cells = body.split_evenly((rows.max(1), cols));
    let mut fig = Figure::default();
    for (r, p) in fit.predictions.iter().enumerate() {
        for (c, (o, measured, model)) in p.columns.iter().enumerate() {
            let (scale, unit) = shown(*o);
            let t: Vec<f64> = p.t.iter().map(|t| 1e3 * t).collect();
            let pts = |v: &[f64]| t.iter().zip(v).map(|(t, v)| (*t, v * scale)).collect();
            let curves = [
                line("measured", pts(measured), GREY, false, 1),
                line("fitted", pts(model), colour(0), false, 2),
            ];
            fig.panels.push(line_panel(
                &cells[r * cols + c],
                &format!("{} (fitted)", p.name),
                if r + 1 == rows { "t [ms]" } else { "" },
                unit,
                &curves,
                (r == 0 && c == 0).then_some(SeriesLabelPosition::LowerRight),
                FONTS,
            )?);
        }
    }
    for (i, v) in validations.iter().enumerate() {
        let r = fit.predictions.len() + i;
        for (c, col) in v.columns.iter().enumerate() {
            let (scale, unit) = shown(col.observable);
            let t: Vec<f64> = v.t.iter().map(|t| 1e3 * t).collect();
            let pts = |f: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> {
                (0..t.len()).map(|k| (t[k], f(k) * scale)).collect()
            };
            let mut curves = vec![
                line("measured", pts(&|k| col.measured[k]), GREY, false, 1),
                line("predicted", pts(&|k| col.predicted[k]), colour(1), false, 2),
            ];
            if let Some(sp) = &col.sigma_pred {
                curves.push(line(
                    "±2σ prediction",
                    pts(&|k| col.predicted[k] + 2.0 * sp[k]),
                    colour(1),
                    true,
                    1,
                ));
                curves.push(line(
                    "",
                    pts(&|k| col.predicted[k] - 2.0 * sp[k]),
                    colour(1),
                    true,
                    1,
                ));
            }
            let title = match col.normalized_rms() {
                Some(z) => format!("{} (validation): normalised RMS {z:.2}", v.name),
                None => format!("{} (validation)", v.name),
            };
            fig.panels.push(line_panel(
                &cells[r * cols + c],
                &title,
                if r + 1 == rows { "t [ms]" } else { "" },
                unit,
                &curves,
                (c == 0).then_some(SeriesLabelPosition::LowerRight),
                FONTS,
            )?);
        }
    }
    Ok(fig)
}

/// The normalised residuals over time (with ±2) and their autocorrelation (with the 95%
/// band of white noise): two rows per experiment, a column per measured quantity.
pub fn calibration_residuals<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fit: &Fit,
    whiteness: &[Whiteness],
) -> Result<Figure, PlotError> {
    let (title_area, body) = area.split_vertically(40);
    title_area.titled(
        "Residuals (measured − fitted)/σ and their autocorrelation",
        (FONT, TITLE),
    )?;
    let cols = fit
        .predictions
        .iter()
        .map(|p| p.columns.len())
        .max()
        .unwrap_or(1);
    let rows = 2 * fit.predictions.len();
    let cells = body.split_evenly((rows.max(1), cols));
    let mut fig = Figure::default();
    let sigma = fit.sigma_by_experiment();
    for (e, p) in fit.predictions.iter().enumerate() {
        for (c, (o, measured, model)) in p.columns.iter().enumerate() {
            let t: Vec<f64> = p.t.iter().map(|t| 1e3 * t).collect();
            let z: Vec<(f64, f64)> = t
                .iter()
                .zip(measured.iter().zip(model))
                .map(|(t, (m, y))| (*t, (m - y) / sigma[e][c]))
                .collect();
            let (t0, t1) = (t[0], t[t.len() - 1]);
            let curves = [
                line("", z, GREY, false, 1),
                dotted("±2", vec![(t0, 2.0), (t1, 2.0)], colour(1)),
                dotted("", vec![(t0, -2.0), (t1, -2.0)], colour(1)),
            ];
            fig.panels.push(line_panel(
                &cells[2 * e * cols + c],
                &format!("{} {}", p.name, shown(*o).1),
                "t [ms]",
                if c == 0 { "residual / σ" } else { "" },
                &curves,
                None,
                FONTS,
            )?);
            let Some(w) = whiteness
                .iter()
                .find(|w| w.experiment == p.name && w.observable == *o)
            else {
                continue;
            };
            let lags = w.acf.len() as f64;
            let curves = [
                line(
                    "",
                    w.acf
                        .iter()
                        .enumerate()
                        .map(|(k, r)| ((k + 1) as f64, *r))
                        .collect(),
                    colour(0),
                    false,
                    2,
                ),
                dotted("95% band", vec![(1.0, w.band), (lags, w.band)], colour(1)),
                dotted("", vec![(1.0, -w.band), (lags, -w.band)], colour(1)),
            ];
            fig.panels.push(line_panel(
                &cells[(2 * e + 1) * cols + c],
                &format!(
                    "autocorrelation: Ljung–Box {:.0} ({} {:.0})",
                    w.ljung_box,
                    if w.white() { "≤" } else { ">" },
                    w.critical
                ),
                "lag",
                if c == 0 { "ρ" } else { "" },
                &curves,
                (e == 0 && c == 0).then_some(SeriesLabelPosition::UpperRight),
                FONTS,
            )?);
        }
    }
    Ok(fig)
}

/// Directions drawn beside the spectrum: the weakest the data still determine.
pub const DIRECTIONS_SHOWN: usize = 3;

/// The singular-value spectrum of the scaled sensitivities (log10 s_r/s_1 with the null
/// threshold) and the components of the [`DIRECTIONS_SHOWN`] weakest identifiable
/// directions over the 23 parameters.
pub fn calibration_identifiability<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    analysis: &Identifiability,
) -> Result<Figure, PlotError> {
    let (title_area, body) = area.split_vertically(40);
    let n = analysis.n_identifiable();
    title_area.titled(
        &format!(
            "What the data determine: {n} of {} directions above s_r/s_1 = {NULL_THRESHOLD:.0e}",
            analysis.params.len()
        ),
        (FONT, TITLE),
    )?;
    let (left, right) = body.split_horizontally((body.dim_in_pixel().0 as f64 * 0.3) as u32);
    let mut fig = Figure::default();
    // round-off nulls (even exact zeros) drawn at the floor
    let floor = -18.0;
    let spectrum: Vec<(f64, f64)> = (0..analysis.singular_values.len())
        .map(|r| ((r + 1) as f64, analysis.relative(r).log10().max(floor)))
        .collect();
    let last = spectrum.len() as f64;
    let curves = [
        line("s_r / s_1", spectrum.clone(), colour(0), false, 2),
        dotted(
            "null threshold",
            vec![
                (1.0, NULL_THRESHOLD.log10()),
                (last, NULL_THRESHOLD.log10()),
            ],
            colour(1),
        ),
    ];
    let mut panel = line_panel(
        &left,
        "singular values (round-off at the floor)",
        "rank r",
        "log10 s_r / s_1",
        &curves,
        Some(SeriesLabelPosition::UpperRight),
        FONTS,
    )?;
    panel.series.push(record("points", &spectrum)?);
    fig.panels.push(panel);
    // the weakest identifiable directions' components, grouped bars over the parameters
    let shown: Vec<usize> = (n.saturating_sub(DIRECTIONS_SHOWN)..n).collect();
    let labels: Vec<String> = analysis
        .params
        .iter()
        .map(|id| id.info().key.to_string())
        .collect();
    let p = labels.len();
    let mut chart = ChartBuilder::on(&right)
        .caption(
            "the weakest directions the data determine (components in ln α)",
            (FONT, FONTS.0),
        )
        .margin(8)
        .margin_right(20)
        .x_label_area_size(70)
        .y_label_area_size(50)
        .build_cartesian_2d(-0.5..(p as f64 - 0.5), -1.0..1.0)?;
    chart
        .configure_mesh()
        .x_labels(p)
        .x_label_formatter(&category_labels(&labels))
        .x_label_style((FONT, TICK - 3))
        .y_desc("component")
        .axis_desc_style((FONT, LABEL))
        .label_style((FONT, TICK))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let width = 0.8 / shown.len().max(1) as f64;
    for (s, &r) in shown.iter().enumerate() {
        let c = colour(s);
        let v = &analysis.directions[r];
        let bars: Vec<(f64, f64)> = v
            .iter()
            .enumerate()
            .map(|(i, x)| (i as f64 - 0.4 + width * (s as f64 + 0.5), *x))
            .collect();
        chart
            .draw_series(bars.iter().map(|(x, y)| {
                Rectangle::new([(x - width / 2.0, 0.0), (x + width / 2.0, *y)], c.filled())
            }))?
            .label(format!(
                "direction {}: s = {:.2e}, std. error {:.3}",
                r + 1,
                analysis.singular_values[r],
                analysis.direction_std_error(r)
            ))
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], c.filled()));
        let mut panel_series = record(&format!("direction {}", r + 1), &bars)?;
        panel_series.points = bars.len();
        fig.panels.push(super::Panel {
            title: format!("direction {}", r + 1),
            x_range: (-0.5, p as f64 - 0.5),
            y_range: (-1.0, 1.0),
            series: vec![panel_series],
        });
    }
    super::draw_legend(&mut chart, SeriesLabelPosition::LowerRight, TICK)?;
    Ok(fig)
}

/// The profiles: Δχ² against the value (relative to the estimate, %), with the Wald
/// parabola of the same standard error and the 95% threshold; a panel per parameter.
pub fn calibration_profiles<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fit: &Fit,
    profiles: &[Profile],
) -> Result<Figure, PlotError> {
    let (title_area, body) = area.split_vertically(40);
    title_area.titled(
        "Profile likelihoods: Δχ² with the other parameters re-optimised",
        (FONT, TITLE),
    )?;
    let cols = profiles.len().clamp(1, 3);
    let rows = profiles.len().div_ceil(cols).max(1);
    let cells = body.split_evenly((rows, cols));
    let mut fig = Figure::default();
    let rse = fit.rel_std_error();
    for (i, p) in profiles.iter().enumerate() {
        let j = fit
            .params
            .iter()
            .position(|id| *id == p.param)
            .ok_or(PlotError::Empty("a profile of a parameter not fitted"))?;
        let est = fit.estimate[j];
        let pct = |v: f64| 100.0 * (v / est - 1.0);
        let pts: Vec<(f64, f64)> = p
            .points
            .iter()
            .filter_map(|q| q.chi2.as_ref().ok().map(|c| (pct(q.value), c - p.chi2_min)))
            .collect();
        let (x0, x1) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (x, _)| {
                (a.min(*x), b.max(*x))
            });
        let mut curves = vec![line("profile", pts.clone(), colour(0), false, 2)];
        if let Some(se) = rse[j] {
            let wald: Vec<(f64, f64)> = p
                .points
                .iter()
                .map(|q| (pct(q.value), ((q.value / est).ln() / se).powi(2)))
                .filter(|(_, d)| *d <= 1.5 * pts.iter().map(|q| q.1).fold(0.0, f64::max))
                .collect();
            if wald.len() > 1 {
                curves.push(line("Wald", wald, colour(1), true, 2));
            }
        }
        curves.push(dotted(
            "Δχ² = 3.84",
            vec![(x0, p.threshold), (x1, p.threshold)],
            GREY,
        ));
        let key = p.param.info().key;
        let title = match p.interval {
            (Some(_), Some(_)) => key.to_string(),
            _ => format!("{key}: does not close"),
        };
        fig.panels.push(line_panel(
            &cells[i],
            &title,
            &format!("{key} − estimate [%]"),
            if i % cols == 0 { "Δχ²" } else { "" },
            &curves,
            (i == 0).then_some(SeriesLabelPosition::UpperRight),
            FONTS,
        )?);
    }
    Ok(fig)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::synthetic::synthesize;
    use crate::calibration::{CalibrationFile, FitOptions, fit::fit};
    use crate::condition::Condition;
    use crate::params::{ParamId, Params};

    /// What the fit figure draws: a row per experiment and per validation, a column per
    /// measured quantity, the measured and the model's curves with their values in the
    /// figure's units.
    #[test]
    fn the_fit_figure_draws_every_experiment_and_column() {
        let t: Vec<f64> = (1..=100).map(|k| k as f64 * 1e-3).collect();
        let columns = [(Observable::Phi2, 2e-4), (Observable::P1, 5e4)];
        let e = |n| {
            synthesize(
                "rig",
                &Params::paper(),
                &Condition::table2(n).unwrap(),
                &t,
                &columns,
                n as u64,
            )
            .unwrap()
        };
        let file = CalibrationFile {
            fit: vec![ParamId::BetaE],
            bounds: vec![(2e8, 2e9)],
            experiments: vec![e(2)],
            validation: vec![e(5)],
        };
        let f = fit(&Params::paper(), &file, &FitOptions::default()).unwrap();
        let v =
            crate::calibration::validation::validate(&f, &file.validation, &FitOptions::default())
                .unwrap();
        let (_, fig) = crate::plot::render_rgb((900, 700), |a| calibration_fit(a, &f, &v)).unwrap();
        assert_eq!(fig.panels.len(), 4);
        // φ2 in degrees: the 90° step's last values
        let phi2 = &fig.panels[0].series[0];
        assert!(phi2.y.1 > 30.0 && phi2.y.1 < 95.0, "{:?}", phi2.y);
        // p1 in MPa
        assert!(fig.panels[1].series[1].y.1 < 20.0);
        // the validation panels carry the band
        assert_eq!(fig.panels[2].series.len(), 4);
    }
}
