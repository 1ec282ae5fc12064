//! Every figure helper renders, for all nine conditions, into an in-memory backend without
//! NaN and with the series it should have; what a figure shows is checked against numbers
//! found another way: Fig. 10a's rise-time markers against a crossing search written here,
//! Fig. 18's cell labels (in the SVG) against `indices.csv` as the library writes it.
//! (Pixels are not compared; look at the PNGs.)

#![cfg(feature = "plot")]

use std::sync::OnceLock;

use hhra::params::Params;
use hhra::plot::*;
use hhra::study::Study;

fn study() -> &'static Study {
    static S: OnceLock<Study> = OnceLock::new();
    S.get_or_init(|| Study::paper(&Params::paper()).unwrap())
}

/// Panel and series counts, and every series has finite points.
fn check(fig: &Figure, panels: usize, series_per_panel: &[usize]) {
    assert_eq!(fig.panels.len(), panels);
    for (p, want) in fig.panels.iter().zip(series_per_panel.iter().cycle()) {
        assert_eq!(p.series.len(), *want, "panel `{}`", p.title);
        for s in &p.series {
            assert!(s.points > 0, "{}: empty series {}", p.title, s.label);
            for v in [s.x.0, s.x.1, s.y.0, s.y.1] {
                assert!(v.is_finite(), "{}: {}", p.title, s.label);
            }
        }
    }
}

/// The rise time of the paper's model under `c`, found apart from `hhra::metrics`: solved
/// at rtol 1e-11 on a 1 µs grid, then bisection on the linear interpolant of the samples
/// (its error O(h²φ̈) is below 1e-10 s).
fn fine_rise_time(c: &hhra::condition::Condition) -> f64 {
    use hhra::model::{Model, OrificeLaw};
    use hhra::solver::{Method, SolveOptions, solve};
    let m = Model::new(&Params::paper(), c, OrificeLaw::SignedRoot).unwrap();
    let t: Vec<f64> = (0..=300_000)
        .map(|k| c.horizon_s * k as f64 / 3e5)
        .collect();
    let sol = solve(
        &m,
        &m.initial_state(),
        &t,
        Method::Dop853,
        &SolveOptions::with_rtol(1e-11),
    )
    .unwrap();
    rise_time_by_bisection(&sol.t, &sol.component(0))
}

/// The first time φ2 reaches 90% of its last value, by bisection on the linear interpolant
/// of the samples (written here, apart from `hhra::metrics`).
fn rise_time_by_bisection(t: &[f64], phi: &[f64]) -> f64 {
    let target = 0.9 * phi[phi.len() - 1];
    let k = (1..phi.len())
        .find(|&k| phi[k] >= target)
        .expect("the response reaches 90%");
    let (mut lo, mut hi) = (t[k - 1], t[k]);
    let at = |x: f64| phi[k - 1] + (phi[k] - phi[k - 1]) * (x - t[k - 1]) / (t[k] - t[k - 1]);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if at(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

fn draw(
    f: impl FnOnce(
        &plotters::drawing::DrawingArea<
            plotters::backend::BitMapBackend<'_>,
            plotters::coord::Shift,
        >,
    ) -> Result<Figure, PlotError>,
) -> Figure {
    render_rgb((1200, 900), f).unwrap().1
}

#[test]
fn step_responses_and_rise_times() {
    let s = study();
    let fig = draw(|a| step_responses(a, s));
    check(&fig, 3, &[6]); // three responses and their three rise-time markers
    for (p, load) in fig.panels.iter().zip([0.0, 100.0, 200.0]) {
        assert!(p.title.contains(&format!("{load}")));
        let runs = s.at_load(load);
        for (k, u) in [45.0, 90.0, 135.0].into_iter().enumerate() {
            // every response ends near its command (degrees on the axis)
            let series = &p.series[2 * k];
            assert!(
                series.y.1 > 0.98 * u && series.y.1 < 1.01 * u,
                "{}: {:?}",
                series.label,
                series.y
            );
            assert_eq!(series.points, 301);
            // the marker sits at the 90% crossing of the response, found independently
            let marker = &p.series[2 * k + 1];
            let run = runs[k];
            let phi = run.solution.component(0);
            let tr = fine_rise_time(&run.condition);
            assert!(marker.label.contains("rise time"), "{}", marker.label);
            assert!(
                (marker.x.0 - tr).abs() < 1e-8,
                "{}: {} vs {tr}",
                marker.label,
                marker.x.0
            );
            let y90 = 0.9 * phi[phi.len() - 1].to_degrees();
            assert!((marker.y.0 - y90).abs() < 1e-9, "{}", marker.label);
        }
    }
    let fig = draw(|a| rise_times(a, s, &[]));
    check(&fig, 1, &[1]);
    assert_eq!(fig.panels[0].series[0].points, 9);
    let model_max = fig.panels[0].series[0].y.1;
    assert!(
        (model_max
            - s.runs
                .iter()
                .map(|r| r.metrics.rise_time_s * 1e3)
                .fold(0.0, f64::max))
        .abs()
            < 1e-9
    );
}

#[test]
fn rise_times_overlay_a_measured_response() {
    let s = study();
    let run = &s.runs[4];
    let csv: String = std::iter::once("t_s,phi2_rad".to_string())
        .chain(
            run.solution
                .t
                .iter()
                .zip(run.solution.component(0))
                .map(|(t, p)| format!("{},{}", t * 1.1, p)),
        )
        .collect::<Vec<_>>()
        .join("\n");
    let m = MeasuredResponse::from_csv(5, &csv).unwrap();
    let fig = draw(|a| rise_times(a, s, &[m]));
    check(&fig, 1, &[2]);
    let measured = &fig.panels[0].series[1];
    assert_eq!(measured.points, 1);
    assert!((measured.y.0 - 1.1 * run.metrics.rise_time_s * 1e3).abs() < 0.2);
    assert!(MeasuredResponse::from_csv(5, "t,phi\n0,0\n1,1").is_err());
    assert!(MeasuredResponse::from_csv(5, "t_s,phi2_rad\n0,0\n1,nan").is_err());
}

#[test]
fn sensitivity_functions_at_every_load() {
    for load in [0.0, 100.0, 200.0] {
        let fig = draw(|a| sensitivity_functions(a, study(), load));
        check(&fig, 23, &[3]);
    }
}

#[test]
fn delta_phi2_of_all_nine_conditions() {
    let fig = draw(|a| delta_phi2(a, study()));
    check(&fig, 9, &[23 - 2]); // K_d, K_axv, K_p drawn as one curve
    // the product group's curve is the library's δφ2 of K_d, and it has the largest peak
    let s = &study().runs[8].sensitivities;
    let j = s.position(hhra::params::ParamId::Kd).unwrap();
    let peak = s.delta_phi2(j).iter().cloned().fold(0.0, f64::max);
    let drawn = fig.panels[8]
        .series
        .iter()
        .find(|c| c.label.contains("K_d"))
        .unwrap();
    assert_eq!(drawn.y.1, peak);
    assert!(fig.panels[8].series.iter().all(|c| c.y.1 <= peak));
}

#[test]
fn verification_at_every_load() {
    for load in [0.0, 100.0, 200.0] {
        let fig = draw(|a| verification(a, study(), load));
        check(&fig, 4, &[6]);
    }
}

#[test]
fn index_bars_and_summary() {
    for load in [0.0, 100.0, 200.0] {
        let fig = draw(|a| index_bars(a, study(), load));
        check(&fig, 1, &[3]);
    }
    let fig = draw(|a| index_summary(a, study()));
    check(&fig, 1, &[1]);
    assert_eq!(fig.panels[0].series[0].points, 9 * 23);
}

#[test]
fn fig18_cells_show_the_indices_of_indices_csv() {
    // the labels written in Fig. 18's cells (its SVG) are indices.csv's I_E, all 207
    let dir = std::env::temp_dir().join(format!("hhra-fig18-{}", std::process::id()));
    hhra::io::write_study(study(), &dir).unwrap();
    let csv = std::fs::read_to_string(dir.join("indices.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "ie_rad_s").unwrap();
    let mut want: Vec<String> = csv
        .lines()
        .skip(1)
        .map(|l| {
            let v: f64 = l.split(',').nth(col).unwrap().parse().unwrap();
            format!("{v:.1e}")
        })
        .collect();
    render_all(study(), &dir, &[]).unwrap();
    let svg = std::fs::read_to_string(dir.join("fig18_index_summary.svg")).unwrap();
    let mut shown: Vec<String> = svg
        .split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = t[t.find('>')? + 1..t.find("</text>")?].trim();
            let ok = body.contains('e') && body.parse::<f64>().is_ok();
            ok.then(|| body.to_string())
        })
        .collect();
    // the colour bar's tick labels are numbers too: take the cells only, one per index
    assert!(shown.len() >= want.len(), "{} labels", shown.len());
    want.sort();
    shown.sort();
    let mut rest = shown.clone();
    for w in &want {
        let k = rest
            .iter()
            .position(|s| s == w)
            .unwrap_or_else(|| panic!("Fig. 18 shows no cell {w}"));
        rest.remove(k);
    }
    assert!(
        rest.len() < 20,
        "Fig. 18 shows {} numbers beyond the indices: {rest:?}",
        rest.len()
    );
}

#[test]
fn files_are_written() {
    let dir = std::env::temp_dir().join(format!("hhra-figures-{}", std::process::id()));
    let stems = render_all(study(), &dir, &[]).unwrap();
    assert_eq!(stems.len(), 11);
    for s in &stems {
        for ext in ["svg", "png"] {
            let len = std::fs::metadata(dir.join(format!("{s}.{ext}")))
                .unwrap()
                .len();
            assert!(len > 1000, "{s}.{ext} is {len} bytes");
        }
    }
    let svg = std::fs::read_to_string(dir.join("fig10a_step_responses.svg")).unwrap();
    assert!(
        svg.contains("DejaVu Sans"),
        "text must use the shipped font"
    );
}

fn second_order_study() -> &'static Study {
    static S: OnceLock<Study> = OnceLock::new();
    S.get_or_init(|| {
        Study::run_with(
            &Params::paper(),
            &hhra::condition::Condition::all(),
            &hhra::sensitivity::SensitivityOptions::default(),
            Some(&hhra::sensitivity::second_order::SecondOrderOptions::default()),
            |_, _| {},
        )
        .unwrap()
    })
}

#[test]
fn second_order_figures() {
    let s = second_order_study();
    for run in &s.runs {
        let fig = draw(|a| interaction_map(a, run));
        check(&fig, 1, &[1]);
        assert_eq!(fig.panels[0].series[0].points, 23 * 23);
        let so = &run.second.as_ref().unwrap().hessian;
        let strongest = so.interaction.iter().cloned().fold(0.0, f64::max);
        assert_eq!(fig.panels[0].series[0].y.1, strongest);
        let fig = draw(|a| order_comparison(a, run));
        check(&fig, 6, &[6]); // ±20%: re-simulated, first and second order each
    }
    let fig = draw(|a| order_errors(a, s));
    check(&fig, 1, &[6]);
    // 9 conditions × 4 fractions per parameter
    assert!(fig.panels[0].series.iter().all(|p| p.points == 36));
    // without second-order results the helpers refuse, they do not draw garbage
    let first_only = &study().runs[0];
    assert!(matches!(
        render_rgb((400, 300), |a| interaction_map(a, first_only)),
        Err(PlotError::Empty(_))
    ));
}

/// The global analysis of the example review at condition `n` with 16 base samples and 4
/// DGSM points.
fn small_global_run(n: usize) -> hhra::global::GlobalResult {
    let params = hhra::params::Params::paper();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/reviews/paper.toml");
    let mut review = hhra::ReviewFile::load(path, &params).unwrap();
    review.global.set_samples(16).unwrap();
    review.global.set_dgsm_samples(4).unwrap();
    let options = hhra::sensitivity::SensitivityOptions::default();
    let plan = review.global_plan(&params, n, hhra::model::OrificeLaw::SignedRoot, &options);
    hhra::global::global_condition(&plan, &|| {}).unwrap()
}

/// The global figures draw what the result holds: each column's stack reaches Σ max(S1, 0)
/// over every input (the leading ones and the others), and each metric panel's longest
/// outline is that metric's largest S_T.
#[test]
fn global_figures_draw_the_indices() {
    use hhra::review::Metric;
    let results: Vec<_> = [3, 9].into_iter().map(small_global_run).collect();
    let (_, fig) =
        hhra::plot::render_svg((1200, 1000), |a| hhra::plot::sobol_over_time(a, &results)).unwrap();
    // columns: condition 3 (0 N·m) then 9 (200 N·m); row 0 panels are the stacks
    let stacks: Vec<_> = fig
        .panels
        .iter()
        .filter(|p| p.title.contains("S1 stacked"))
        .collect();
    assert_eq!(stacks.len(), 2);
    for (panel, r) in stacks.iter().zip(&results) {
        let top = panel.series.last().unwrap();
        let expect = r
            .phi2
            .iter()
            .filter(|row| row.iter().all(|i| i.s1.is_finite() && i.st.is_finite()))
            .map(|row| row[..r.inputs].iter().map(|i| i.s1.max(0.0)).sum::<f64>())
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            (top.y.1 - expect).abs() < 1e-12,
            "{}: stack {} against {expect}",
            panel.title,
            top.y.1
        );
        assert_eq!(top.label, "others");
    }
    let r = &results[1];
    let (_, fig) =
        hhra::plot::render_svg((1500, 1300), |a| hhra::plot::sobol_metrics(a, r)).unwrap();
    // a panel per metric, and one with bars wherever the metric has an index
    assert_eq!(fig.panels.len(), Metric::COUNT);
    let mut drawn = 0;
    for (m, panel) in Metric::ALL.iter().zip(&fig.panels) {
        let largest = r.metrics[m.index()]
            .iter()
            .map(|i| i.st)
            .filter(|s| s.is_finite())
            .fold(f64::NEG_INFINITY, f64::max);
        if largest.is_finite() {
            let s = panel
                .series
                .first()
                .expect("a metric with indices has bars");
            assert_eq!(s.x.1, largest, "{}", panel.title);
            drawn += 1;
        }
    }
    assert!(drawn >= 4, "only {drawn} metric panels have bars");
}

/// An index whose interval could not be estimated (NaN) is still drawn inside its panel's
/// axis: the axis spans the estimates as well as the intervals. Without that, an estimate
/// far outside the intervals' range overflowed plotters' coordinates (a panic where
/// overflow is checked, a wrapped drawing where not).
#[test]
fn an_index_without_an_interval_is_drawn_inside_its_axis() {
    use hhra::review::Metric;
    let mut r = small_global_run(9);
    let m = Metric::RiseTime.index();
    for (f, index) in r.metrics[m].iter_mut().enumerate() {
        if f == 0 {
            // the largest S_T: drawn first
            (index.s1, index.st) = (3e12, 4e12);
        }
        (index.s1_lo, index.s1_hi, index.st_lo, index.st_hi) =
            (f64::NAN, f64::NAN, f64::NAN, f64::NAN);
    }
    let (_, fig) =
        hhra::plot::render_svg((1500, 1300), |a| hhra::plot::sobol_metrics(a, &r)).unwrap();
    let (lo, hi) = fig.panels[m].x_range;
    assert!(
        lo <= 0.0 && hi >= 4e12,
        "{}: x from {lo} to {hi}",
        fig.panels[m].title
    );
}

#[test]
fn frequency_figures_draw_the_response_and_its_band() {
    use hhra::ReviewFile;
    use hhra::frequency::{Plant, Settings, first_order_band, frequency_response, parse_freqs};
    let params = hhra::params::Params::paper();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/reviews/paper.toml");
    let review = ReviewFile::load(path, &params).unwrap();
    let plant = Plant::new(&params, Settings::default()).unwrap();
    let r = frequency_response(&plant, &parse_freqs("1:50:6").unwrap(), &|| {}).unwrap();
    let sigma = review.spread.sigma_si();
    let band = first_order_band(&r.points, &sigma, None);
    let (_, fig) = hhra::plot::render_svg((1000, 800), |a| {
        hhra::plot::bode(a, &r, "test", Some(&band))
    })
    .unwrap();
    assert_eq!(fig.panels.len(), 2);
    // the gain panel: the measured points, the linearization, and the band's edges at ±3σ
    let gain = &fig.panels[0];
    let series = |name: &str| gain.series.iter().find(|s| s.label == name).unwrap();
    assert_eq!(series("nonlinear").points, 6);
    let top = r
        .points
        .iter()
        .zip(&band)
        .map(|(p, s)| p.gain_db + 3.0 * s.0)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        (series("+3σ").y.1 - top).abs() < 1e-12,
        "{:?}",
        series("+3σ").y
    );
    assert!(band.iter().all(|s| s.0 > 0.0 && s.1 > 0.0));
    // the tornado's bars are the first-order effects ∂f/∂α σ; the largest is the widest
    let (_, fig) = hhra::plot::render_svg((1000, 600), |a| {
        hhra::plot::bandwidth_tornado(a, &r, plant.alpha(), Some(&sigma))
    })
    .unwrap();
    let m = r.metrics.iter().find(|m| m.name == "bandwidth_hz").unwrap();
    let (_, effects) = m.first_order(plant.alpha(), &sigma);
    let widest = effects.iter().fold(0.0_f64, |a, e| a.max(e.abs()));
    let bars = &fig.panels[0].series[0];
    assert_eq!(bars.points, hhra::plot::BANDWIDTH_BARS);
    assert!((bars.x.0.abs().max(bars.x.1.abs()) - widest).abs() < 1e-12);
}
