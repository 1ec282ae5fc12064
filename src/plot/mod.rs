//! Figures of the paper, drawn with `plotters` from the library's own results.
//!
//! One function per figure kind; each takes a drawing area and the result types, draws,
//! and returns a [`Figure`]: the data behind the plot (panels, series, point counts, axis
//! ranges), so that tests can check what was drawn without comparing pixels.
//!
//! | figure | helper |
//! | --- | --- |
//! | Fig. 10a, step responses with the 90% rise time | [`step_responses`] |
//! | Fig. 10b, rise times per condition, measured overlay | [`rise_times`] |
//! | Fig. 7, sensitivity functions λ (small multiples) | [`sensitivity_functions`] |
//! | Fig. 8, δφ2 for a 10% change, a panel per condition | [`delta_phi2`] |
//! | Figs. 12-14, re-simulated δφ2 vs first order | [`verification`] |
//! | Figs. 15-17, I_E per load on a log axis | [`index_bars`] |
//! | Fig. 18, the nine-condition summary | [`index_summary`] |
//! | second order: 23×23 interaction heat map | [`interaction_map`] |
//! | second order: re-simulation vs first and second order at ±20% | [`order_comparison`] |
//! | second order: integrated errors of both orders, every check | [`order_errors`] |
//! | review: φ2's tolerance bands per load (first, second order, Monte Carlo) | [`tolerance_bands`] |
//! | review: tornado chart of every metric | [`tornado`] |
//! | global: S1 stacked, S_T and S_T − S1 of φ2 over time per load | [`sobol_over_time`] |
//! | global: S1, S_T and the first-order share of every metric | [`sobol_metrics`] |
//! | calibration: measured against fitted and predicted, with the band | [`calibration_fit`] |
//! | calibration: residuals and their autocorrelation | [`calibration_residuals`] |
//! | calibration: singular values and the weakest directions | [`calibration_identifiability`] |
//! | calibration: profile likelihoods against the Wald parabola | [`calibration_profiles`] |
//!
//! [`save_svg`] and [`save_png`] write a figure to a file; every text uses the font
//! shipped in `assets/fonts/` ([`style::FONT`]).

mod calibration;
mod frequency;
mod global;
mod index;
mod response;
mod review;
mod second;
mod sensitivity;
pub mod style;

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use thiserror::Error;

pub use calibration::{
    DIRECTIONS_SHOWN, calibration_fit, calibration_identifiability, calibration_profiles,
    calibration_residuals,
};
pub use frequency::{BANDWIDTH_BARS, bandwidth_tornado, bode};
pub use global::{LEADING, METRIC_BARS, leading_inputs, sobol_metrics, sobol_over_time};
pub use index::{index_bars, index_summary};
pub use response::{MeasuredResponse, rise_times, step_responses};
pub use review::{TORNADO_BARS, tolerance_bands, tornado};
pub use second::{interaction_map, order_comparison, order_errors};
pub use sensitivity::{delta_phi2, sensitivity_functions, verification};

/// Why a figure could not be drawn.
#[derive(Debug, Error)]
pub enum PlotError {
    /// The drawing backend failed (e.g. the file could not be written).
    #[error("drawing backend failed: {0}")]
    Backend(String),
    /// The figure had nothing to draw.
    #[error("nothing to draw: {0}")]
    Empty(&'static str),
    /// A value to plot is NaN or infinite.
    #[error("non-finite value in series `{series}` at point {index}")]
    NonFinite {
        /// The series.
        series: String,
        /// The point.
        index: usize,
    },
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for PlotError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        PlotError::Backend(e.to_string())
    }
}

/// One series as drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Number of points (bars count as points).
    pub points: usize,
    /// Smallest and largest x.
    pub x: (f64, f64),
    /// Smallest and largest y.
    pub y: (f64, f64),
}

/// One panel as drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Title.
    pub title: String,
    /// Axis ranges (x, y).
    pub x_range: (f64, f64),
    /// y range.
    pub y_range: (f64, f64),
    /// The series.
    pub series: Vec<Series>,
}

/// The data behind a figure.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Figure {
    /// Panels in drawing order.
    pub panels: Vec<Panel>,
}

impl Figure {
    /// Every series of every panel.
    pub fn series(&self) -> impl Iterator<Item = &Series> {
        self.panels.iter().flat_map(|p| p.series.iter())
    }
}

/// The legend box of every figure: translucent white, grey border, labels at `font_px`.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    font_px: u32,
) -> Result<(), PlotError> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font((style::FONT, font_px))
        .background_style(WHITE.mix(0.9))
        .border_style(style::GREY)
        .draw()?;
    Ok(())
}

/// Builds a [`Series`] record from points, rejecting NaN and ∞.
pub(crate) fn record(label: &str, pts: &[(f64, f64)]) -> Result<Series, PlotError> {
    if let Some(i) = pts
        .iter()
        .position(|(x, y)| !x.is_finite() || !y.is_finite())
    {
        return Err(PlotError::NonFinite {
            series: label.to_string(),
            index: i,
        });
    }
    let fold = |f: fn(&(f64, f64)) -> f64| {
        pts.iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            })
    };
    Ok(Series {
        label: label.to_string(),
        points: pts.len(),
        x: fold(|p| p.0),
        y: fold(|p| p.1),
    })
}

/// Tick labels for categories drawn at x = 0, 1, …: the label at integer positions, nothing
/// elsewhere.
pub(crate) fn category_labels(labels: &[String]) -> impl Fn(&f64) -> String + '_ {
    move |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
            labels[i as usize].clone()
        } else {
            String::new()
        }
    }
}

/// A vertical viridis colour bar for log10 values in [lmin, lmax], labelled by decades.
pub(crate) fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lmin: f64,
    lmax: f64,
    margin_bottom: u32,
) -> Result<(), PlotError> {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let mut cb = ChartBuilder::on(area)
        .margin_top(50)
        .margin_bottom(margin_bottom)
        .margin_right(70)
        .y_label_area_size(10)
        .build_cartesian_2d(0.0..1.0, lmin..lmax)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .disable_y_axis()
        .draw()?;
    let steps = 100;
    for s in 0..steps {
        let a = lmin + (lmax - lmin) * s as f64 / steps as f64;
        let b = lmin + (lmax - lmin) * (s + 1) as f64 / steps as f64;
        cb.draw_series(std::iter::once(Rectangle::new(
            [(0.0, a), (1.0, b)],
            index::viridis(s as f64 / steps as f64).filled(),
        )))?;
    }
    let mut e = lmin.ceil() as i32;
    while e as f64 <= lmax {
        cb.draw_series(std::iter::once(Text::new(
            format!("  1e{e}"),
            (1.0, e as f64),
            (style::FONT, style::TICK)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Center)),
        )))?;
        e += 1;
    }
    Ok(())
}

/// A y range that contains `lo..hi` with a margin (and is not empty).
pub(crate) fn padded(lo: f64, hi: f64) -> (f64, f64) {
    let span = (hi - lo)
        .abs()
        .max(1e-300)
        .max(1e-9 * hi.abs().max(lo.abs()));
    (lo - 0.06 * span, hi + 0.06 * span)
}

/// Renders a figure to an SVG file of `size` pixels.
pub fn save_svg<F>(path: &Path, size: (u32, u32), draw: F) -> Result<Figure, PlotError>
where
    F: FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<Figure, PlotError>,
{
    style::register_fonts();
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    let fig = draw(&root)?;
    root.present()?;
    Ok(fig)
}

/// Renders a figure to a PNG file of `size` pixels.
pub fn save_png<F>(path: &Path, size: (u32, u32), draw: F) -> Result<Figure, PlotError>
where
    F: FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<Figure, PlotError>,
{
    style::register_fonts();
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    let fig = draw(&root)?;
    root.present()?;
    Ok(fig)
}

/// Renders a figure into an in-memory RGB buffer (for tests and notebooks).
pub fn render_rgb<F>(size: (u32, u32), draw: F) -> Result<(Vec<u8>, Figure), PlotError>
where
    F: FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<Figure, PlotError>,
{
    style::register_fonts();
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    let fig = {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE)?;
        let fig = draw(&root)?;
        root.present()?;
        fig
    };
    Ok((buf, fig))
}

/// Renders a figure to an SVG string (for notebooks: evcxr displays SVG inline).
pub fn render_svg<F>(size: (u32, u32), draw: F) -> Result<(String, Figure), PlotError>
where
    F: FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<Figure, PlotError>,
{
    style::register_fonts();
    let mut s = String::new();
    let fig = {
        let root = SVGBackend::with_string(&mut s, size).into_drawing_area();
        root.fill(&WHITE)?;
        let fig = draw(&root)?;
        root.present()?;
        fig
    };
    Ok((s, fig))
}

/// A curve to draw in a line panel.
#[derive(Debug, Clone)]
pub(crate) struct Curve {
    pub label: String,
    pub pts: Vec<(f64, f64)>,
    pub colour: RGBColor,
    pub dashed: bool,
    /// Short dashes (dots); overrides `dashed`.
    pub dotted: bool,
    pub width: u32,
    /// Whether the curve gets a legend entry.
    pub legend: bool,
}

/// Scientific tick labels for small magnitudes, plain ones otherwise; values within
/// `1e-9·span` of zero (round-off in the tick positions) print as 0.
pub(crate) fn tick_in(span: f64) -> impl Fn(&f64) -> String {
    move |v: &f64| {
        if v.abs() <= 1e-9 * span {
            "0".into()
        } else {
            tick(v)
        }
    }
}

/// Scientific tick labels for small magnitudes, plain ones otherwise.
pub(crate) fn tick(v: &f64) -> String {
    let a = v.abs();
    if *v == 0.0 {
        "0".into()
    } else if !(1e-2..1e4).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// Draws one line panel with axis descriptions and an optional legend.
pub(crate) fn line_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    curves: &[Curve],
    legend: Option<SeriesLabelPosition>,
    font: (u32, u32, u32),
) -> Result<Panel, PlotError> {
    let mut series = Vec::with_capacity(curves.len());
    for c in curves {
        series.push(record(&c.label, &c.pts)?);
    }
    if series.is_empty() {
        return Err(PlotError::Empty("a panel without curves"));
    }
    let x = series
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| {
            (a.min(s.x.0), b.max(s.x.1))
        });
    let y = series
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| {
            (a.min(s.y.0), b.max(s.y.1))
        });
    let y_range = padded(y.0, y.1);
    let x_range = if x.1 > x.0 { x } else { padded(x.0, x.1) };
    let (title_px, label_px, tick_px) = font;
    let y_tick = tick_in(y_range.1 - y_range.0);
    let x_tick = tick_in(x_range.1 - x_range.0);
    let mut chart = ChartBuilder::on(area)
        .caption(title, (style::FONT, title_px))
        .margin(8)
        .margin_right(20)
        .x_label_area_size(if x_desc.is_empty() { 22 } else { 40 })
        .y_label_area_size(if y_desc.is_empty() { 58 } else { 72 })
        .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(5)
        .y_labels(5)
        .y_label_formatter(&y_tick)
        .x_label_formatter(&x_tick)
        .axis_desc_style((style::FONT, label_px))
        .label_style((style::FONT, tick_px))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for c in curves {
        let st = c.colour.stroke_width(c.width);
        let col = c.colour;
        let w = c.width;
        if c.dotted {
            let s = chart.draw_series(DashedLineSeries::new(c.pts.clone(), 2, 3, st))?;
            if c.legend {
                s.label(&c.label).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 3, y)], col.stroke_width(w))
                });
            }
        } else if c.dashed {
            let s = chart.draw_series(DashedLineSeries::new(c.pts.clone(), 6, 4, st))?;
            if c.legend {
                s.label(&c.label).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 8, y)], col.stroke_width(w))
                });
            }
        } else {
            let s = chart.draw_series(LineSeries::new(c.pts.clone(), st))?;
            if c.legend {
                s.label(&c.label).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], col.stroke_width(w))
                });
            }
        }
    }
    if let Some(pos) = legend {
        draw_legend(&mut chart, pos, tick_px)?;
    }
    Ok(Panel {
        title: title.to_string(),
        x_range,
        y_range,
        series,
    })
}

/// Every figure of the paper for a study, as SVG and PNG files in `dir`; returns the
/// file stems written. Fig. 7 uses no load (as the paper), Figs. 12-17 one file per load;
/// when the study has second-order results, the interaction map and the ±20% comparison
/// of each condition and the error plot are added.
pub fn render_all(
    study: &crate::study::Study,
    dir: &Path,
    measured: &[MeasuredResponse],
) -> Result<Vec<String>, PlotError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| PlotError::Backend(format!("{}: {e}", dir.display())))?;
    type Draw<'a> =
        Box<dyn Fn(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<Figure, PlotError> + 'a>;
    type DrawPng<'a> =
        Box<dyn Fn(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<Figure, PlotError> + 'a>;
    let mut jobs: Vec<(String, (u32, u32), Draw, DrawPng)> = vec![
        (
            "fig10a_step_responses".into(),
            (1500, 520),
            Box::new(|a| step_responses(a, study)),
            Box::new(|a| step_responses(a, study)),
        ),
        (
            "fig10b_rise_times".into(),
            (1200, 560),
            Box::new(|a| rise_times(a, study, measured)),
            Box::new(|a| rise_times(a, study, measured)),
        ),
        (
            "fig08_delta_phi2".into(),
            (1800, 1250),
            Box::new(|a| delta_phi2(a, study)),
            Box::new(|a| delta_phi2(a, study)),
        ),
        (
            "fig18_index_summary".into(),
            (1400, 1000),
            Box::new(|a| index_summary(a, study)),
            Box::new(|a| index_summary(a, study)),
        ),
    ];
    let loads = study.loads();
    if let Some(&l0) = loads.first() {
        jobs.push((
            format!("fig07_sensitivity_functions_{l0}Nm"),
            (1600, 1750),
            Box::new(move |a| sensitivity_functions(a, study, l0)),
            Box::new(move |a| sensitivity_functions(a, study, l0)),
        ));
    }
    for (k, &l) in loads.iter().enumerate() {
        jobs.push((
            format!("fig{}_verification_{l}Nm", 12 + k),
            (1400, 900),
            Box::new(move |a| verification(a, study, l)),
            Box::new(move |a| verification(a, study, l)),
        ));
        jobs.push((
            format!("fig{}_index_{l}Nm", 15 + k),
            (1300, 600),
            Box::new(move |a| index_bars(a, study, l)),
            Box::new(move |a| index_bars(a, study, l)),
        ));
    }
    if study.runs.iter().all(|r| r.second.is_some()) {
        jobs.push((
            "so_errors".into(),
            (1100, 850),
            Box::new(|a| order_errors(a, study)),
            Box::new(|a| order_errors(a, study)),
        ));
        for (i, r) in study.runs.iter().enumerate() {
            let name = r
                .condition
                .number
                .map_or(format!("user{i}"), |n| n.to_string());
            jobs.push((
                format!("so_interactions_{name}"),
                (1250, 1100),
                Box::new(move |a| interaction_map(a, &study.runs[i])),
                Box::new(move |a| interaction_map(a, &study.runs[i])),
            ));
            jobs.push((
                format!("so_verification_{name}"),
                (1400, 1150),
                Box::new(move |a| order_comparison(a, &study.runs[i])),
                Box::new(move |a| order_comparison(a, &study.runs[i])),
            ));
        }
    }
    let mut written = Vec::new();
    for (stem, size, svg, png) in jobs {
        save_svg(&dir.join(format!("{stem}.svg")), size, |a| svg(a))?;
        save_png(&dir.join(format!("{stem}.png")), size, |a| png(a))?;
        written.push(stem);
    }
    Ok(written)
}

/// The design review's figures as SVG and PNG files in `dir`: `review_bands_<L>Nm` for
/// each load of `reviews` (its conditions in order of amplitude) and `review_tornado`;
/// returns the file stems written.
pub fn render_review(
    reviews: &[crate::review::ConditionReview],
    dir: &Path,
) -> Result<Vec<String>, PlotError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| PlotError::Backend(format!("{}: {e}", dir.display())))?;
    let mut written = Vec::new();
    for (load, at) in crate::condition::by_load(reviews, |r| &r.condition) {
        let stem = format!("review_bands_{load}Nm");
        // wide enough for the title over a single condition
        let size = ((430 * at.len() as u32 + 80).max(940), 760);
        save_svg(&dir.join(format!("{stem}.svg")), size, |a| {
            tolerance_bands(a, &at)
        })?;
        save_png(&dir.join(format!("{stem}.png")), size, |a| {
            tolerance_bands(a, &at)
        })?;
        written.push(stem);
    }
    let size = (1500, 1400);
    save_svg(&dir.join("review_tornado.svg"), size, |a| {
        tornado(a, reviews)
    })?;
    save_png(&dir.join("review_tornado.png"), size, |a| {
        tornado(a, reviews)
    })?;
    written.push("review_tornado".into());
    Ok(written)
}

/// The calibration's figures as SVG and PNG files in `dir` (the profiles where computed);
/// returns the file stems written.
pub fn render_calibration(
    fit: &crate::calibration::Fit,
    validations: &[crate::calibration::validation::Validation],
    whiteness: &[crate::calibration::diagnostics::Whiteness],
    analysis: &crate::calibration::Identifiability,
    profiles: &[crate::calibration::profile::Profile],
    dir: &Path,
) -> Result<Vec<String>, PlotError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| PlotError::Backend(format!("{}: {e}", dir.display())))?;
    let mut written = Vec::new();
    let rows = (fit.predictions.len() + validations.len()) as u32;
    let size = (1400, 60 + 300 * rows.max(1));
    save_svg(&dir.join("calibration_fit.svg"), size, |a| {
        calibration_fit(a, fit, validations)
    })?;
    save_png(&dir.join("calibration_fit.png"), size, |a| {
        calibration_fit(a, fit, validations)
    })?;
    written.push("calibration_fit".to_string());
    let size = (1400, 60 + 520 * (fit.predictions.len() as u32).max(1));
    save_svg(&dir.join("calibration_residuals.svg"), size, |a| {
        calibration_residuals(a, fit, whiteness)
    })?;
    save_png(&dir.join("calibration_residuals.png"), size, |a| {
        calibration_residuals(a, fit, whiteness)
    })?;
    written.push("calibration_residuals".to_string());
    let size = (1800, 620);
    save_svg(&dir.join("calibration_identifiability.svg"), size, |a| {
        calibration_identifiability(a, analysis)
    })?;
    save_png(&dir.join("calibration_identifiability.png"), size, |a| {
        calibration_identifiability(a, analysis)
    })?;
    written.push("calibration_identifiability".to_string());
    if !profiles.is_empty() {
        let rows = profiles.len().div_ceil(3) as u32;
        let size = (1400, 60 + 380 * rows);
        save_svg(&dir.join("calibration_profiles.svg"), size, |a| {
            calibration_profiles(a, fit, profiles)
        })?;
        save_png(&dir.join("calibration_profiles.png"), size, |a| {
            calibration_profiles(a, fit, profiles)
        })?;
        written.push("calibration_profiles".to_string());
    }
    Ok(written)
}

/// What a review puts on the frequency figures: each tolerance's σ (the tornado's bars)
/// and the first-order σ of gain and phase at each frequency (the Bode band, with a
/// calibrated block's part).
#[derive(Debug, Clone, Copy)]
pub struct FrequencyUncertainty<'a> {
    /// σ of each parameter's tolerance in SI units.
    pub sigma_si: &'a [f64; crate::params::N_PARAMS],
    /// σ of G_dB and θ (°) at each measured frequency.
    pub band: &'a [(f64, f64)],
}

/// The frequency study's figures as SVG and PNG files in `dir`: `bode` (with the
/// first-order ± 3σ band of a review, [`crate::frequency::review::FrequencyReview::band`], when
/// given) and `bandwidth_tornado` (±σ of each tolerance `sigma_si` with the review, ±1%
/// without; left out when the bandwidth lies beyond the grid); returns the file stems
/// written.
pub fn render_frequency(
    r: &crate::frequency::FrequencyResponse,
    settings: &crate::frequency::Settings,
    alpha: &[f64],
    review: Option<FrequencyUncertainty<'_>>,
    dir: &Path,
) -> Result<Vec<String>, PlotError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| PlotError::Backend(format!("{}: {e}", dir.display())))?;
    let (sigma_si, band) = (review.map(|r| r.sigma_si), review.map(|r| r.band.to_vec()));
    let title = format!(
        "Frequency response: a {}° sine about {}° at {} N·m{}",
        settings.amplitude_deg,
        settings.offset_deg,
        settings.load_nm,
        if band.is_some() {
            ", with the review's tolerances"
        } else {
            ""
        }
    );
    let size = (1100, 900);
    save_svg(&dir.join("bode.svg"), size, |a| {
        bode(a, r, &title, band.as_deref())
    })?;
    save_png(&dir.join("bode.png"), size, |a| {
        bode(a, r, &title, band.as_deref())
    })?;
    let mut written = vec!["bode".to_string()];
    let finite = r
        .metrics
        .iter()
        .any(|m| m.name == "bandwidth_hz" && m.value.is_finite());
    if finite {
        let size = (1100, 600);
        let sigma = sigma_si.map(|s| &s[..]);
        save_svg(&dir.join("bandwidth_tornado.svg"), size, |a| {
            bandwidth_tornado(a, r, alpha, sigma)
        })?;
        save_png(&dir.join("bandwidth_tornado.png"), size, |a| {
            bandwidth_tornado(a, r, alpha, sigma)
        })?;
        written.push("bandwidth_tornado".into());
    }
    Ok(written)
}

/// The global analysis's figures as SVG and PNG files in `dir`: `global_sobol` (φ2 over
/// time, a column per load) and `global_metrics_<N>` for each condition; returns the
/// file stems written.
pub fn render_global(
    results: &[crate::global::GlobalResult],
    dir: &Path,
) -> Result<Vec<String>, PlotError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| PlotError::Backend(format!("{}: {e}", dir.display())))?;
    let loads = crate::condition::by_load(
        &results
            .iter()
            .filter_map(|r| crate::condition::Condition::table2(r.condition).ok())
            .collect::<Vec<_>>(),
        |c| c,
    )
    .len() as u32;
    // (one column is drawn wider, so that the title fits)
    let size = ((520 * loads).max(900) + 80, 1050);
    save_svg(&dir.join("global_sobol.svg"), size, |a| {
        sobol_over_time(a, results)
    })?;
    save_png(&dir.join("global_sobol.png"), size, |a| {
        sobol_over_time(a, results)
    })?;
    let mut written = vec!["global_sobol".to_string()];
    for r in results {
        let stem = format!("global_metrics_{}", r.condition);
        let size = (1500, 1300);
        save_svg(&dir.join(format!("{stem}.svg")), size, |a| {
            sobol_metrics(a, r)
        })?;
        save_png(&dir.join(format!("{stem}.png")), size, |a| {
            sobol_metrics(a, r)
        })?;
        written.push(stem);
    }
    Ok(written)
}

/// An SVG figure that evcxr (the Rust Jupyter kernel) displays inline: evaluate it as the
/// last expression of a cell.
#[derive(Debug, Clone, PartialEq)]
pub struct Svg(pub String);

impl Svg {
    /// Draws a figure of `size` pixels into an SVG string.
    pub fn draw<F>(size: (u32, u32), draw: F) -> Result<Svg, PlotError>
    where
        F: FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<Figure, PlotError>,
    {
        render_svg(size, draw).map(|(s, _)| Svg(s))
    }

    /// evcxr's display hook.
    pub fn evcxr_display(&self) {
        println!(
            "EVCXR_BEGIN_CONTENT image/svg+xml\n{}\nEVCXR_END_CONTENT",
            self.0
        );
    }
}
