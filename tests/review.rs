//! The design review: metric derivatives against re-simulation, review files refused rule
//! by rule.

use hhra::condition::Condition;
use hhra::model::{Model, OrificeLaw};
use hhra::params::{ParamId, Params};
use hhra::review::{Metric, metric_sensitivities, read_metrics};
use hhra::sensitivity::SensitivityOptions;
use hhra::solver::SolveOptions;

fn model(n: usize) -> (Model, Condition) {
    let c = Condition::table2(n).unwrap();
    (
        Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot).unwrap(),
        c,
    )
}

/// The example review file with `samples` Monte Carlo samples per condition.
fn example_review(samples: usize) -> hhra::ReviewFile {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/reviews/paper.toml");
    let mut r = hhra::ReviewFile::load(path, &Params::paper()).unwrap();
    r.spread.monte_carlo.samples = samples;
    r
}

/// ∂m/∂α from the trajectory sensitivities against central differences of re-simulated
/// metrics (rtol 1e-10, α(1 ± 1e-3) and α(1 ± 5e-4), Richardson-extrapolated), within
/// 1e-3 relative for every (metric, parameter) whose α ∂m/∂α is at least 1e-3 of the
/// metric's largest, at conditions 1, 5 and 9.
#[test]
fn metric_derivatives_match_central_differences_of_resimulations() {
    let mut checked = 0;
    for n in [1, 5, 9] {
        let (m, c) = model(n);
        checked += assert_metric_derivatives(&m, &c, 1e-3, &format!("condition {n}"));
    }
    // flags are for the genuinely non-differentiable: no overshoot under load (5, 9), the
    // p1 = p2 tie of the peak pressure without load (1)
    assert!(
        checked >= 15,
        "only {checked} of 18 metrics have a derivative"
    );
}

/// The bar of [`metric_derivatives_match_central_differences_of_resimulations`] for `m`
/// under `c`, the differences at relative steps `eps` and `eps`/2; returns how many
/// metrics had a derivative to check.
fn assert_metric_derivatives(m: &Model, c: &Condition, eps: f64, what: &str) -> usize {
    let options = SensitivityOptions {
        solve: SolveOptions::with_rtol(1e-10),
        ..Default::default()
    };
    let mut checked = 0;
    let ms = metric_sensitivities(m, c, &ParamId::ALL, &c.output_times(), &options).unwrap();
    let fd: Vec<Vec<f64>> = ParamId::ALL
        .iter()
        .map(|p| {
            let read = |f: f64| {
                let mut alpha = *m.alpha();
                alpha[p.index()] *= 1.0 + f;
                let pm = Model::from_alpha(alpha, *m.aux(), m.condition(), m.law());
                read_metrics(&pm, c, options.method, &options.solve).unwrap()
            };
            // Richardson on central differences at ε and ε/2: the O(ε²) of a crossing on
            // a slow approach (the rise under a changing load) cancels
            let central = |e: f64| -> Vec<f64> {
                let (up, down) = (read(e), read(-e));
                let h = 2.0 * e * m.alpha()[p.index()];
                (0..Metric::COUNT)
                    .map(|i| (up[i].value - down[i].value) / h)
                    .collect()
            };
            let (wide, narrow) = (central(eps), central(eps / 2.0));
            wide.iter()
                .zip(&narrow)
                .map(|(w, n)| (4.0 * n - w) / 3.0)
                .collect()
        })
        .collect();
    for metric in Metric::ALL {
        let i = metric.index();
        let r = &ms.readings[i];
        if let Some(flag) = r.flag {
            eprintln!("{what} {}: flagged ({flag})", metric.key());
            continue;
        }
        let rel: Vec<f64> = (0..23).map(|j| ms.relative(metric, j, m)).collect();
        let largest = rel.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        if largest == 0.0 {
            // a metric no parameter moves (the minimum pressure p(0) = 0 without load)
            for (j, p) in ParamId::ALL.iter().enumerate() {
                let moved = fd[j][i] * m.alpha()[p.index()];
                assert!(moved.abs() < 1e-9, "{what} {}: {moved}", metric.key());
            }
            checked += 1;
            continue;
        }
        let mut worst = (0.0_f64, 0usize);
        for j in 0..23 {
            if rel[j].abs() < 1e-3 * largest {
                continue;
            }
            let (a, f) = (ms.gradient[i][j], fd[j][i]);
            let err = (a - f).abs() / f.abs();
            if err > worst.0 {
                worst = (err, j);
            }
        }
        eprintln!(
            "{what} {} = {:.6}: worst {:.2e} at {}",
            metric.key(),
            r.value,
            worst.0,
            ParamId::ALL[worst.1].info().key
        );
        assert!(worst.0 < 1e-3, "{what} {}: {worst:?}", metric.key());
        checked += 1;
    }
    checked
}

mod review_file {
    use hhra::ReviewFile;
    use hhra::error::ReviewError;
    use hhra::params::{ParamId, Params};
    use hhra::review::Metric;
    use hhra::tolerance::Distribution;

    fn parse(text: &str) -> Result<ReviewFile, ReviewError> {
        ReviewFile::from_toml_str(text, &Params::paper())
    }

    /// The refusal's message, which must name `key` and stand at `line`.
    fn refused(text: &str, key: &str, line: usize) -> String {
        let e = parse(text).expect_err("must be refused");
        let msg = e.to_string();
        assert!(msg.contains(key), "`{msg}` does not name `{key}`");
        assert_eq!(e.line(), Some(line), "`{msg}`");
        msg
    }

    #[test]
    fn the_example_file_parses_with_its_meaning() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/data/reviews/paper.toml"
        ))
        .unwrap();
        let r = parse(&text).unwrap();
        let p = Params::paper();
        let s1 = r.spread.tolerances[ParamId::S1.index()].as_ref().unwrap();
        assert!((s1.half_width - 0.002 * p.get(ParamId::S1)).abs() < 1e-15);
        assert!((s1.sigma() - s1.half_width / 3f64.sqrt()).abs() < 1e-18);
        let beta = r.spread.tolerances[ParamId::BetaE.index()]
            .as_ref()
            .unwrap();
        assert_eq!(beta.dist, Distribution::Normal { sigmas: 3.0 });
        assert!((beta.sigma() - 0.2 * p.get(ParamId::BetaE) / 3.0).abs() < 1e-3);
        // ψ1 ± 0.05° absolute, σ in radians
        let sigma = r.spread.sigma_si()[ParamId::Psi1.index()];
        assert!((sigma - 0.05f64.to_radians() / 3f64.sqrt()).abs() < 1e-15);
        assert!(r.spread.tolerances[ParamId::Phi20.index()].is_none());
        assert_eq!(r.requirements.limit(1, Metric::RiseTime).max, Some(125.0));
        assert_eq!(r.requirements.limit(9, Metric::RiseTime).max, Some(130.0));
        assert_eq!(r.requirements.limit(9, Metric::MinPressure).min, Some(0.0));
        assert_eq!(
            (r.spread.monte_carlo.samples, r.spread.monte_carlo.seed),
            (10_000, 1)
        );
    }

    #[test]
    fn refuses_invalid_toml() {
        refused("[tolerances]\nS1 = \n", "invalid TOML", 2);
    }

    #[test]
    fn refuses_an_unknown_section() {
        let msg = refused("[tolerance]\nS1 = \"1%\"\n", "tolerance", 1);
        assert!(msg.contains("did you mean `tolerances`"), "{msg}");
    }

    #[test]
    fn refuses_an_unknown_parameter() {
        let msg = refused("[tolerances]\nS1 = \"1%\"\nAp = \"1%\"\n", "Ap", 3);
        assert!(msg.contains("did you mean `A_p`"), "{msg}");
    }

    #[test]
    fn refuses_a_malformed_percentage() {
        refused("[tolerances]\nS1 = \"two%\"\n", "S1", 2);
        refused("[tolerances]\nS1 = \"120%\"\n", "S1", 2);
    }

    #[test]
    fn refuses_a_negative_or_non_finite_half_width() {
        refused("[tolerances]\nd1 = -0.001\n", "d1", 2);
        refused("[tolerances]\nd1 = nan\n", "d1", 2);
    }

    #[test]
    fn refuses_a_half_width_of_the_wrong_type() {
        refused("[tolerances]\nd1 = true\n", "d1", 2);
    }

    #[test]
    fn refuses_an_unknown_distribution_and_bad_sigmas() {
        refused(
            "[tolerances]\nbeta_e = { tol = \"20%\", dist = \"gauss\" }\n",
            "beta_e.dist",
            2,
        );
        refused(
            "[tolerances]\nbeta_e = { tol = \"20%\", dist = \"normal\", sigmas = 0 }\n",
            "beta_e.sigmas",
            2,
        );
        refused(
            "[tolerances]\nbeta_e = { tol = \"20%\", sigmas = 2 }\n",
            "beta_e.sigmas",
            2,
        );
    }

    #[test]
    fn refuses_a_table_without_tol_or_with_unknown_keys() {
        refused("[tolerances]\nmu1 = { dist = \"uniform\" }\n", "mu1.tol", 2);
        refused(
            "[tolerances]\nmu1 = { tol = \"5%\", width = 2 }\n",
            "mu1.width",
            2,
        );
    }

    #[test]
    fn refuses_a_band_that_leaves_the_physical_range() {
        // d1 ± 0.07 m reaches a negative diameter
        let msg = refused("[tolerances]\nd1 = 0.07\n", "d1", 2);
        assert!(msg.contains("not physical"), "{msg}");
        // μ1 up to 0.58 is beyond tan Ψ1 = 0.562 (self-locking)
        refused("\n[tolerances]\nmu1 = 0.575\n", "mu1", 3);
    }

    #[test]
    fn refuses_a_corner_of_two_bands_that_breaks_a_shared_rule() {
        // p_0 up to 1.99e5 Pa alone and p_s down to 1.5e5 Pa alone are physical; together
        // the supply is below the return pressure
        let p = Params::paper();
        let (p0, ps) = (p.get(ParamId::P0), p.get(ParamId::Ps));
        let (w0, ws) = (0.99e5, ps - 1.5e5);
        assert!(p0 + w0 < ps && p0 < ps - ws && p0 + w0 > ps - ws);
        let text = format!("[tolerances]\np_0 = {w0}\np_s = {ws}\n");
        let msg = refused(&text, "p_0 and p_s", 2);
        assert!(msg.contains("p_s = 150000"), "{msg}");
    }

    #[test]
    fn refuses_an_unknown_metric() {
        let msg = refused("[requirements]\nrise_time = { max = 1 }\n", "rise_time", 2);
        assert!(msg.contains("did you mean `rise_time_ms`"), "{msg}");
    }

    #[test]
    fn refuses_a_malformed_limit() {
        refused("[requirements]\nrise_time_ms = 125\n", "rise_time_ms", 2);
        refused(
            "[requirements]\nrise_time_ms = { most = 125 }\n",
            "rise_time_ms.most",
            2,
        );
        refused(
            "[requirements]\nrise_time_ms = { max = \"125\" }\n",
            "rise_time_ms.max",
            2,
        );
        refused(
            "[requirements]\nrise_time_ms = { max = inf }\n",
            "rise_time_ms.max",
            2,
        );
    }

    #[test]
    fn refuses_a_minimum_above_the_maximum() {
        refused(
            "[requirements]\novershoot_pct = { min = 3, max = 2 }\n",
            "overshoot_pct",
            2,
        );
    }

    #[test]
    fn refuses_an_override_for_a_condition_table_2_lacks() {
        refused(
            "[requirements.condition-10]\nrise_time_ms = { max = 1 }\n",
            "condition-10",
            1,
        );
    }

    #[test]
    fn refuses_bad_monte_carlo_settings() {
        refused("[monte-carlo]\nsamples = 1\n", "samples", 2);
        refused("[monte-carlo]\nsamples = 2.5\n", "samples", 2);
        refused("[monte-carlo]\nseed = -1\n", "seed", 2);
        refused("[monte-carlo]\nsample = 10\n", "sample", 2);
        refused("[monte-carlo]\nseed = 1\nrtol = 0.01\n", "rtol", 3);
        refused("[monte-carlo]\nrtol = 0\n", "rtol", 2);
        refused("[monte-carlo]\nrtol = \"1e-7\"\n", "rtol", 2);
        refused("[monte-carlo]\ntarget_yield = 1.0\n", "target_yield", 2);
        refused("[monte-carlo]\ntarget_yield = 99.73\n", "target_yield", 2);
        refused("[monte-carlo]\ntarget_yield = 0.3\n", "target_yield", 2);
        refused("[monte-carlo]\ntarget_yield = nan\n", "target_yield", 2);
        assert_eq!(
            parse("[monte-carlo]\ntarget_yield = 0.999\n")
                .unwrap()
                .spread
                .monte_carlo
                .target_yield,
            0.999
        );
        assert_eq!(parse("").unwrap().spread.monte_carlo.target_yield, 0.9973);
        // every sample's φ2 is kept: at most 4 GiB of them, 1.75 million samples at the
        // paper's 301 output times, 53 thousand over 10 s
        assert_eq!(
            hhra::sampling::Spread::max_samples(0.3),
            (4usize << 30) / (8 * (301 + 6))
        );
        let e = refused("[monte-carlo]\nsamples = 2000000\n", "samples", 2);
        assert!(e.contains("GiB"), "{e}");
        refused(
            "horizon_s = 10\n[monte-carlo]\nsamples = 60000\n",
            "samples",
            3,
        );
        let mut r = parse("horizon_s = 10\n").unwrap();
        assert!(r.spread.set_samples(60_000).is_err() && r.spread.set_samples(50_000).is_ok());
        assert!(r.spread.set_horizon(0.3).is_ok());
        let mut r = parse("[monte-carlo]\nsamples = 60000\n").unwrap();
        assert!(
            r.spread.set_horizon(10.0).is_err(),
            "60000 samples over 10 s exceed 4 GiB"
        );
        refused("horizon_s = 0\n", "horizon_s", 1);
        refused("horizon_s = 11\n", "horizon_s", 1);
        // a command line's --samples, by the file's rule
        let mut r = parse("").unwrap();
        let e = r
            .spread
            .set_samples(1)
            .expect_err("one sample must be refused");
        assert!(e.to_string().contains("samples"), "{e}");
        assert_eq!(r.spread.monte_carlo.samples, 10_000);
        r.spread.set_samples(2).unwrap();
        assert_eq!(r.spread.monte_carlo.samples, 2);
    }

    #[test]
    fn refuses_a_section_that_is_not_a_table() {
        refused("tolerances = 3\n", "tolerances", 1);
    }
}

mod propagation {
    use super::model;
    use hhra::ReviewFile;
    use hhra::condition::Condition;
    use hhra::model::{Model, OrificeLaw};
    use hhra::params::{ParamId, Params};
    use hhra::review::{
        Metric, Summary, first_order_bands, metric_second_order, metric_sensitivities, monte_carlo,
        second_order_band,
    };
    use hhra::sensitivity::SensitivityOptions;
    use hhra::sensitivity::second_order::{SecondOrderOptions, second_order};

    /// Every parameter with a uniform ±`tol` band, `samples` samples.
    pub(super) fn review(tol: &str, samples: usize, seed: u64) -> ReviewFile {
        let mut text = String::from("[tolerances]\n");
        for p in ParamId::ALL {
            // the initial angle and the stroke are of the test rig, not of the actuator
            if !matches!(p, ParamId::Phi20 | ParamId::Phi2Max) {
                text.push_str(&format!("{} = \"{tol}\"\n", p.info().key));
            }
        }
        text.push_str(&format!(
            "[monte-carlo]\nsamples = {samples}\nseed = {seed}\n"
        ));
        ReviewFile::from_toml_str(&text, &Params::paper()).unwrap()
    }

    /// With every tolerance at 0.1% the response is linear over the band: first order's σ
    /// of φ2(t) and of every differentiable metric lies in the 95% interval of a
    /// 10⁴-sample Monte Carlo's σ (a wrong σ_i, √3 or λ fails it), at condition 9.
    #[test]
    fn first_order_sigma_agrees_with_monte_carlo_for_small_tolerances() {
        let (_, c) = model(9);
        assert_sigmas_within_monte_carlo(&c, "condition 9");
    }

    /// The test above under `c`: with every tolerance at 0.1%, first and second order's σ
    /// of every differentiable metric inside the 95% interval of a 10⁴-sample Monte
    /// Carlo's σ, and those of φ2(t) (second order at [`SecondOrderOptions::for_condition`])
    /// outside it at no more than 60 of the 2 × 300 (order, time) pairs: correlated 95%
    /// intervals, so a handful may miss by chance, while a wrong factor misses all.
    pub(super) fn assert_sigmas_within_monte_carlo(c: &Condition, what: &str) {
        let m = Model::new(&Params::paper(), c, OrificeLaw::SignedRoot).unwrap();
        let r = review("0.1%", 10_000, 7);
        let options = SensitivityOptions::default();
        let grid = c.output_times();
        let ms = metric_sensitivities(&m, c, &ParamId::ALL, &grid, &options).unwrap();
        let bands = first_order_bands(&ms, &r.spread.sigma_si(), None, &grid);
        let mc = monte_carlo::run(
            &Params::paper(),
            &r.spread,
            c,
            m.law(),
            (options.method, &options.solve),
            &|| {},
        );
        assert!(mc.failed.is_empty(), "{what}: {:?}", mc.failed.first());
        let (_, sigma2) =
            metric_second_order(&m, c, &ms, &r.spread.tolerances, None, &options).unwrap();
        for metric in Metric::ALL {
            let i = metric.index();
            if ms.readings[i].flag.is_some() {
                continue;
            }
            let s = Summary::of(mc.metrics.iter().map(|v| v[i]));
            let (lo, hi) = s.sigma_interval();
            let (first, second) = (bands.metric_sigma[i], sigma2[i]);
            eprintln!(
                "{what} {}: first {first:.4e}, second {second:.4e}, MC {:.4e} [{lo:.4e}, {hi:.4e}]",
                metric.key(),
                s.sigma
            );
            for (order, sigma) in [("first", first), ("second", second)] {
                assert!(
                    lo <= sigma && sigma <= hi,
                    "{what} {}: {order} order {sigma}, MC [{lo}, {hi}]",
                    metric.key()
                );
            }
        }
        let so = second_order(
            &m,
            &ParamId::ALL,
            &grid,
            &SecondOrderOptions::for_condition(c),
        )
        .unwrap();
        let band2 = second_order_band(&so, &r.spread.tolerances, None);
        let mut outside = 0;
        for (k, &t) in grid.iter().enumerate().skip(1) {
            let s = Summary::of(mc.phi2.iter().map(|phi| phi[k]));
            let (lo, hi) = s.sigma_interval();
            for (order, sigma) in [("first", bands.phi2_sigma[k]), ("second", band2.sigma[k])] {
                if !(lo <= sigma && sigma <= hi) {
                    outside += 1;
                    eprintln!("{what}, t = {t}: {order} {sigma:.4e}, MC [{lo:.4e}, {hi:.4e}]");
                }
            }
        }
        eprintln!("{what}: {outside} of 600 outside Monte Carlo's interval");
        assert!(
            outside <= 60,
            "{what}: {outside} of 600 outside Monte Carlo's interval"
        );
    }

    /// A sample's draw depends on the seed and its index only: 1 and 2 threads, and two
    /// runs, give the same bits; another seed does not.
    #[test]
    fn monte_carlo_is_reproducible_whatever_the_threads() {
        let (m, c) = model(5);
        let r = review("5%", 64, 3);
        let options = SensitivityOptions::default();
        let run = |threads: usize, r: &ReviewFile| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    monte_carlo::run(
                        &Params::paper(),
                        &r.spread,
                        &c,
                        m.law(),
                        (options.method, &options.solve),
                        &|| {},
                    )
                })
        };
        let one = run(1, &r);
        assert_eq!(one.phi2.len(), 64);
        assert_eq!(one, run(2, &r));
        assert_eq!(one, run(2, &r));
        let other = review("5%", 64, 4);
        assert_ne!(one.metrics, run(2, &other).metrics);
    }

    /// Samples solved [`monte_carlo::LANES`] at a time on one step sequence: each sample's
    /// metrics and φ2 agree with its own solve (the drawn parameters, alone) to the solver's
    /// accuracy, so no sample reads another's lane; and a sample's result depends on its
    /// index only, not on how many samples the run has (the last batch is filled).
    #[test]
    fn batched_samples_match_their_own_solves_and_depend_on_their_index_only() {
        use hhra::review::metrics_on_steps;
        use hhra::solver::SolveOptions;
        let (m, c) = model(9);
        let r = review("5%", 13, 7);
        let options = SensitivityOptions::default();
        let solve_options = SolveOptions::with_rtol(r.spread.monte_carlo.rtol);
        let run = |r: &ReviewFile| {
            monte_carlo::run(
                &Params::paper(),
                &r.spread,
                &c,
                m.law(),
                (options.method, &solve_options),
                &|| {},
            )
        };
        let thirteen = run(&r);
        assert_eq!(thirteen.metrics.len(), 13);
        let mut five = r.clone();
        five.spread.monte_carlo.samples = 5;
        let five = run(&five);
        assert_eq!(five.metrics[..], thirteen.metrics[..5]);
        assert_eq!(five.phi2[..], thirteen.phi2[..5]);
        for s in [0, 6, 12] {
            let p = monte_carlo::draw(&Params::paper(), &r.spread, s as u64);
            let alone = hhra::model::Model::new(&p, &c, m.law()).unwrap();
            let t = c.output_times();
            let (_, steps) =
                monte_carlo::solve_sample(&alone, &t, options.method, &solve_options).unwrap();
            let own = metrics_on_steps(&alone, &c, &steps);
            for metric in Metric::ALL {
                let (a, b) = (
                    own[metric.index()].value,
                    thirteen.metrics[s][metric.index()],
                );
                // the metrics' own scale: 1e-6 of the value, or of 1 MPa / 1 ms / 1% / 1°
                assert!(
                    (a - b).abs() <= 1e-6 * a.abs().max(1.0),
                    "sample {s}, {}: alone {a}, batched {b}",
                    metric.key()
                );
            }
        }
    }

    /// The Monte Carlo samples of `r` at condition 9, solved by DOP853 at `rtol`.
    fn samples_at9(r: &ReviewFile, rtol: f64) -> monte_carlo::Samples {
        let (m, c) = model(9);
        let options = hhra::solver::SolveOptions::with_rtol(rtol);
        let method = hhra::solver::Method::Dop853;
        monte_carlo::run(
            &Params::paper(),
            &r.spread,
            &c,
            m.law(),
            (method, &options),
            &|| {},
        )
    }

    /// The summary of each metric over `samples`, in [`Metric::ALL`]'s order.
    fn metric_summaries(samples: &[[f64; Metric::COUNT]]) -> impl Iterator<Item = Summary> + '_ {
        (0..Metric::COUNT).map(|i| Summary::of(samples.iter().map(|m| m[i])))
    }

    /// The largest move of `a`'s mean, σ, 1st and 99th percentile from `b`'s, in `b`'s σ
    /// (none where `b` does not vary).
    fn shift(a: &Summary, b: &Summary) -> f64 {
        if b.sigma <= 0.0 || b.sigma.is_nan() {
            return 0.0;
        }
        [
            (a.mean, b.mean),
            (a.sigma, b.sigma),
            (a.p01, b.p01),
            (a.p99, b.p99),
        ]
        .iter()
        .map(|(x, y)| (x - y).abs() / b.sigma)
        .fold(0.0, f64::max)
    }

    /// The samples' default tolerance (`SAMPLE_RTOL`, 1e-7) against 1e-8 on the same 3000
    /// samples of the example file at condition 9: every Monte Carlo mean, σ and
    /// percentile, of the metrics and of φ2(t), moves by at most 5e-5 of its σ (measured
    /// 2.4e-5, the minimum pressure's 99th percentile; φ2's at most 1.1e-5, in the first
    /// milliseconds, where its σ is smallest), over two orders below the Monte Carlo's own
    /// standard error (0.01 σ at 10⁴ samples).
    #[test]
    fn sample_tolerance_is_suited_to_the_statistics() {
        use hhra::sampling::SAMPLE_RTOL;
        let r = super::example_review(3000);
        let (loose, tight) = (samples_at9(&r, SAMPLE_RTOL), samples_at9(&r, 1e-8));
        let mut worst = 0.0_f64;
        for (a, b) in metric_summaries(&loose.metrics).zip(metric_summaries(&tight.metrics)) {
            worst = worst.max(shift(&a, &b));
        }
        for k in 0..tight.t.len() {
            worst = worst.max(shift(
                &Summary::of(loose.phi2.iter().map(|p| p[k])),
                &Summary::of(tight.phi2.iter().map(|p| p[k])),
            ));
        }
        eprintln!("rtol {SAMPLE_RTOL:e} against 1e-8: worst {worst:.2e} of sigma");
        assert!(worst <= 5e-5, "{worst:e}");
    }

    /// The samples' metrics, read at their solves' own steps with every turn between two
    /// steps found by its rates, against an independent reading of the same 300 samples of
    /// the example file at condition 9: each solved alone at rtol 1e-10 on a 10 µs grid and
    /// read at its points and about the largest (`read_metrics`, as the nominal is). Every
    /// mean, σ and percentile agrees to 1e-4 of its σ (measured: at most 3e-5, the
    /// minimum pressure). A fixed grid at the samples' tolerance does not: at 50 µs (the
    /// samples' reading before) the minimum pressure's mean is off by more than 0.1 σ
    /// (measured 0.6 σ, its 99th percentile 1.8 σ): the troughs of the 2.6 kHz ringing
    /// fall between the points, and a point of another trough lies lower.
    #[test]
    fn sample_metrics_agree_with_a_fine_independent_reading() {
        use hhra::review::{metric_grid, metrics_of, read_metrics};
        use hhra::sampling::SAMPLE_RTOL;
        use hhra::solver::{Method, SolveOptions, solve};
        let (m, c) = model(9);
        let r = super::example_review(300);
        let options = SolveOptions::with_rtol(SAMPLE_RTOL);
        let run = samples_at9(&r, SAMPLE_RTOL);
        assert!(run.failed.is_empty(), "{:?}", run.failed);
        let alone = |s: usize| {
            let p = monte_carlo::draw(&Params::paper(), &r.spread, s as u64);
            Model::new(&p, &c, m.law()).unwrap()
        };
        let fine_options = SolveOptions::with_rtol(1e-10);
        let fine: Vec<[f64; Metric::COUNT]> = (0..300)
            .map(|s| {
                let v = read_metrics(&alone(s), &c, Method::Dop853, &fine_options).unwrap();
                std::array::from_fn(|i| v[i].value)
            })
            .collect();
        let mut worst = 0.0_f64;
        for (a, b) in metric_summaries(&run.metrics).zip(metric_summaries(&fine)) {
            worst = worst.max(shift(&a, &b));
        }
        eprintln!("samples against the fine reading: worst {worst:.2e} of sigma");
        assert!(worst <= 1e-4, "{worst:e}");

        // the same samples on a 50 µs grid, read at its points and about the largest
        let grid = metric_grid(&c, 5e-5);
        let min_pressure = Metric::MinPressure.index();
        let coarse = Summary::of((0..300).map(|s| {
            let model = alone(s);
            let sol = solve(
                &model,
                &model.initial_state(),
                &grid,
                Method::Dop853,
                &options,
            );
            metrics_of(&model, &c, &sol.unwrap())[min_pressure].value
        }));
        let truth = Summary::of(fine.iter().map(|v| v[min_pressure]));
        let off = (coarse.mean - truth.mean).abs() / truth.sigma;
        eprintln!("minimum pressure on a 50 us grid: mean off by {off:.3} sigma");
        assert!(off > 0.1, "{off}");
    }

    /// The samples' φ2 on the output grid, read off their step points on the quintic
    /// Hermite interpolant (values, rates and ẋ2 at each point: `phi2_on_steps`), against
    /// the same 100 samples of the example file solved alone at rtol 1e-11 on that grid
    /// (DOP853's dense output), at conditions 1, 5 and 9: every mean, σ and percentile at
    /// every output time agrees to 2e-5 of its σ (measured 1.2e-5, condition 1), and no
    /// sample's φ2 is further from the fine one, in σ of its time, than the solver's own
    /// dense output at the samples' tolerance, the reading it replaced (measured at most
    /// 5.3e-5 against 4.3e-4, condition 1). An interpolant of lower order fails the first:
    /// the cubic on values and rates alone puts the statistics 3.0e-4 σ off at condition 1.
    #[test]
    fn sample_phi2_agrees_with_a_fine_independent_solve() {
        use hhra::sampling::SAMPLE_RTOL;
        use hhra::solver::{Method, SolveOptions, solve};
        let r = super::example_review(100);
        let (options, fine_options) = (
            SolveOptions::with_rtol(SAMPLE_RTOL),
            SolveOptions::with_rtol(1e-11),
        );
        for n in [1, 5, 9] {
            let c = Condition::table2(n).unwrap();
            let law = OrificeLaw::SignedRoot;
            let solver = (Method::Dop853, &options);
            let run = monte_carlo::run(&Params::paper(), &r.spread, &c, law, solver, &|| {});
            assert!(run.failed.is_empty(), "{:?}", run.failed);
            let t = c.output_times();
            let phi2 = |s: usize, options: &SolveOptions| {
                let p = monte_carlo::draw(&Params::paper(), &r.spread, s as u64);
                let alone = Model::new(&p, &c, law).unwrap();
                let sol = solve(&alone, &alone.initial_state(), &t, Method::Dop853, options);
                sol.unwrap().component(0)
            };
            let fine: Vec<Vec<f64>> = (0..100).map(|s| phi2(s, &fine_options)).collect();
            let dense: Vec<Vec<f64>> = (0..100).map(|s| phi2(s, &options)).collect();
            let (mut worst_stat, mut worst_read, mut worst_dense) = (0.0_f64, 0.0_f64, 0.0_f64);
            for k in 1..t.len() {
                let truth = Summary::of(fine.iter().map(|p| p[k]));
                let read = Summary::of(run.phi2.iter().map(|p| p[k]));
                worst_stat = worst_stat.max(shift(&read, &truth));
                for s in 0..100 {
                    let off = |p: &[f64]| (p[k] - fine[s][k]).abs() / truth.sigma;
                    worst_read = worst_read.max(off(&run.phi2[s]));
                    worst_dense = worst_dense.max(off(&dense[s]));
                }
            }
            eprintln!(
                "condition {n}: statistics {worst_stat:.2e} of sigma; a sample at most \
                 {worst_read:.2e} (read off the steps), {worst_dense:.2e} (dense output)"
            );
            assert!(worst_stat <= 2e-5, "condition {n}: {worst_stat:e}");
            assert!(
                worst_read <= worst_dense,
                "condition {n}: {worst_read:e} > {worst_dense:e}"
            );
        }
    }

    /// Once the response has settled, the samples' steps are set by the hydraulic mode's
    /// stability, not by the tolerance (README, the throughput section): the first eight
    /// samples of the example file at condition 9, each solved alone on the samples' grid
    /// from 20 ms on (from its state there), take within 5% as many DOP853 attempts at
    /// rtol 1e-5 as at 1e-7 (measured 5,535 against 5,685, 2.6% fewer), where up to 20 ms,
    /// set by accuracy, they take at least a third fewer (measured 1,712 against 3,572).
    /// So no looser tolerance pays where most of a sample's steps are.
    #[test]
    fn settled_steps_are_set_by_stability_not_the_tolerance() {
        use hhra::solver::{Method, SolveOptions, solve};
        let (m, c) = model(9);
        let r = super::example_review(8);
        let grid = c.output_times();
        let split = grid.iter().position(|&t| t >= 0.02).unwrap();
        let attempts = |rtol: f64| {
            let options = SolveOptions::with_rtol(rtol);
            let (mut early, mut late) = (0, 0);
            for s in 0..8 {
                let p = monte_carlo::draw(&Params::paper(), &r.spread, s);
                let alone = Model::new(&p, &c, m.law()).unwrap();
                let first = solve(
                    &alone,
                    &alone.initial_state(),
                    &grid[..=split],
                    Method::Dop853,
                    &options,
                )
                .unwrap();
                let at: [f64; 6] = std::array::from_fn(|i| first.y[split * first.dim + i]);
                let rest = solve(&alone, &at, &grid[split..], Method::Dop853, &options).unwrap();
                early += first.stats.steps + first.stats.rejected_steps;
                late += rest.stats.steps + rest.stats.rejected_steps;
            }
            (early as f64, late as f64)
        };
        let ((early7, late7), (early5, late5)) = (attempts(1e-7), attempts(1e-5));
        eprintln!("attempts to 20 ms {early7} -> {early5}, from 20 ms {late7} -> {late5}");
        assert!((late5 - late7).abs() <= 0.05 * late7, "{late7} -> {late5}");
        assert!(early5 <= (1.0 - 1.0 / 3.0) * early7, "{early7} -> {early5}");
    }

    /// A requirement set far above, just above and below the nominal rise time: pass with
    /// a full yield, at risk with a yield near Φ(0.5) = 69%, fail with a yield near 0; the
    /// files carry the contract's columns.
    #[test]
    fn verdicts_and_yields_of_limits_about_the_nominal() {
        use hhra::review::{Verdict, csv};
        let base = "[tolerances]\nbeta_e = \"10%\"\nK_axv = \"5%\"\nK_p = \"2%\"\n\
                    [monte-carlo]\nsamples = 400\nseed = 11\n";
        let p = Params::paper();
        let options = SensitivityOptions::default();
        let law = hhra::model::OrificeLaw::SignedRoot;
        let r0 = ReviewFile::from_toml_str(base, &p).unwrap();
        let first = r0
            .step_review(&p, law, &options)
            .condition(5, &|| {})
            .unwrap();
        let rise = &first.metrics[Metric::RiseTime.index()];
        let (nominal, sigma) = (rise.nominal, rise.sigma_first);
        assert!(sigma > 0.0 && rise.verdict == Verdict::NotJudged);
        let judged = |max: f64| {
            let text = format!("{base}[requirements]\nrise_time_ms = {{ max = {max} }}\n");
            let r = ReviewFile::from_toml_str(&text, &p).unwrap();
            r.step_review(&p, law, &options)
                .condition(5, &|| {})
                .unwrap()
        };
        let far = judged(nominal + 10.0 * sigma);
        let m = &far.metrics[Metric::RiseTime.index()];
        // 400 of 400 inside show a yield of at least 99.05%, short of the 99.73% a pass
        // claims: undecided, with the 1419 samples that would decide it
        assert_eq!(
            (m.verdict, m.yield_mc.unwrap().0, m.samples_to_decide),
            (Verdict::Undecided, 1.0, Some(1419))
        );
        assert_eq!(
            (m.counts.used, m.counts.failed, m.counts.no_value),
            (400, 0, 0)
        );
        assert!((m.margin - 10.0 * sigma).abs() < 1e-9 * nominal);
        // against a target of 99% the same samples pass
        let text = format!(
            "{}target_yield = 0.99\n[requirements]\nrise_time_ms = {{ max = {} }}\n",
            base,
            nominal + 10.0 * sigma
        );
        let r = ReviewFile::from_toml_str(&text, &p).unwrap();
        let lenient = r
            .step_review(&p, law, &options)
            .condition(5, &|| {})
            .unwrap();
        let m = &lenient.metrics[Metric::RiseTime.index()];
        assert_eq!((m.verdict, m.samples_to_decide), (Verdict::Pass, None));
        let near = judged(nominal + 0.5 * sigma);
        let m = &near.metrics[Metric::RiseTime.index()];
        let (y, lo, hi) = m.yield_mc.unwrap();
        assert_eq!(m.verdict, Verdict::AtRisk);
        assert!(
            lo < 0.69 && 0.69 < hi + 0.05 && (0.55..0.8).contains(&y),
            "{y} [{lo}, {hi}]"
        );
        let below = judged(nominal - 0.01);
        let m = &below.metrics[Metric::RiseTime.index()];
        assert_eq!(m.verdict, Verdict::Fail);
        assert!(m.yield_mc.unwrap().0 < 0.55);

        let dir = std::env::temp_dir().join(format!("hhra-review-{}", std::process::id()));
        csv::write_review(&dir, &[near]).unwrap();
        let head = |f: &str| {
            let text = std::fs::read_to_string(dir.join(f)).unwrap();
            text.lines().next().unwrap().to_string()
        };
        assert!(
            head("metric_sensitivities.csv")
                .starts_with("condition,metric,param,nominal,d_metric_d_alpha,relative,flag")
        );
        assert!(
            head("tolerance.csv")
                .contains(",flag,mc_used,mc_failed,mc_no_value,samples_to_decide,target_yield,")
        );
        assert!(head("tolerance.csv").starts_with("condition,metric,nominal,sigma_first,mean_second,sigma_second,mc_mean,mc_sigma,mc_p01,mc_p99,worst_low,worst_high,limit_min,limit_max,verdict,yield_mc,yield_mc_lo,yield_mc_hi"));
        assert!(head("band_5.csv").starts_with("t_s,nominal_rad,sigma_first_rad,mean_second_rad,sigma_second_rad,mc_mean_rad,mc_sigma_rad,mc_p01_rad,mc_p99_rad"));
        assert_eq!(
            head("contributions.csv"),
            "condition,metric,param,share_pct"
        );
        let tolerance = std::fs::read_to_string(dir.join("tolerance.csv")).unwrap();
        assert!(
            tolerance
                .lines()
                .any(|l| l.starts_with("5,rise_time_ms,") && l.contains(",at risk,"))
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Samples whose solve fails are counted, not dropped: with the stroke's end stop
    /// φ2max toleranced ±0.6° about 149.5° at condition 3 (φ20 + 135° = 149°), a sample
    /// drawn below 149° is refused (the command leaves its stroke) and one just above it
    /// overshoots into the stop. Each counts as missing every limit, so the yield of a
    /// limit nothing else misses is the solved fraction, shown short of the target: at
    /// risk, however far the nominal is from the limit.
    #[test]
    fn failed_samples_are_counted_against_the_yield() {
        use hhra::review::Verdict;
        let mut p = Params::paper();
        p.set(ParamId::Phi2Max, 149.5).unwrap();
        let text = "[tolerances]\nphi2_max = 0.6\nK_axv = \"5%\"\n\
                    [requirements]\nrise_time_ms = { max = 1000 }\n\
                    [monte-carlo]\nsamples = 200\nseed = 3\n";
        let review = ReviewFile::from_toml_str(text, &p).unwrap();
        let options = SensitivityOptions::default();
        let law = hhra::model::OrificeLaw::SignedRoot;
        let r = review
            .step_review(&p, law, &options)
            .condition(3, &|| {})
            .unwrap();
        let m = r.metric(Metric::RiseTime);
        let failed = r.failed.len();
        // a uniform band: P(φ2max < 149°) = 1/12, and some more overshoot into the stop
        assert!((10..80).contains(&failed), "{failed} of 200 failed");
        assert_eq!(m.counts.failed, failed);
        assert_eq!(m.counts.used + m.counts.no_value + m.counts.failed, 200);
        assert_eq!(r.samples + failed, 200);
        let (y, _, hi) = m.yield_mc.unwrap();
        assert_eq!(y, m.counts.used as f64 / 200.0);
        assert!(hi < review.spread.monte_carlo.target_yield);
        assert!(m.margin > 800.0);
        assert_eq!(m.verdict, Verdict::AtRisk);
    }

    /// With the example review file (β_e ±20%, μ and C_ip ±50%, valve data ±10%), where
    /// first order's mean or σ of φ2(t) is outside Monte Carlo's 95% interval, second
    /// order's is closer to Monte Carlo's (condition 9, 4000 samples), from 10 ms on. In
    /// the first 9 ms (the valve opening, p2 ringing through p0: the flow law's Δ = 0
    /// crossings, where the response is not twice differentiable over these bands) it is
    /// not, measured: that stretch is Monte Carlo's alone. For the metrics, second order is
    /// at least as close (within 0.1%): closer for the rise time's mean and the final
    /// error's mean and σ; level for the minimum pressure, whose Hessian is negligible and
    /// whose σ both miss by 30% (its minimum jumps between ringing troughs across the
    /// bands), which the review marks `monte carlo only`.
    #[test]
    fn second_order_band_improves_on_first_where_first_is_off() {
        let p = Params::paper();
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/data/reviews/paper.toml"
        ))
        .unwrap();
        let mut r = ReviewFile::from_toml_str(&text, &p).unwrap();
        r.spread.monte_carlo.samples = 4000;
        let law = hhra::model::OrificeLaw::SignedRoot;
        let c = r
            .step_review(&p, law, &SensitivityOptions::default())
            .condition(9, &|| {})
            .unwrap();
        let second = c.second.as_ref().unwrap();
        let (mut off, mut worse) = (0, Vec::new());
        for k in 1..c.bands.t.len() {
            let mc = &c.mc_phi2[k];
            let (mlo, mhi) = mc.mean_interval();
            let (slo, shi) = mc.sigma_interval();
            let first_mean = c.nominal_phi2[k];
            if !(mlo..=mhi).contains(&first_mean) {
                off += 1;
                if (second.mean[k] - mc.mean).abs() >= (first_mean - mc.mean).abs() {
                    worse.push((k, "mean"));
                }
            }
            let first_sigma = c.bands.phi2_sigma[k];
            if !(slo..=shi).contains(&first_sigma) {
                off += 1;
                if (second.sigma[k] - mc.sigma).abs() >= (first_sigma - mc.sigma).abs() {
                    worse.push((k, "sigma"));
                }
            }
        }
        eprintln!(
            "{off} (time, moment) where first order is off; second order not closer at {worse:?}"
        );
        let mut metrics_worse = Vec::new();
        for m in &c.metrics {
            let (mlo, mhi) = m.mc.mean_interval();
            let (slo, shi) = m.mc.sigma_interval();
            eprintln!(
                "{}: nominal {:.5} mean2 {:.5} MC {:.5} [{mlo:.5}, {mhi:.5}]; sigma1 {:.4e} sigma2 {:.4e} MC {:.4e} [{slo:.4e}, {shi:.4e}] -> {}",
                m.metric.key(),
                m.nominal,
                m.mean_second,
                m.mc.mean,
                m.sigma_first,
                m.sigma_second,
                m.mc.sigma,
                m.trust.name()
            );
            if m.flag.is_some() {
                continue;
            }
            if !(mlo..=mhi).contains(&m.nominal)
                && (m.mean_second - m.mc.mean).abs() > (1.0 + 1e-3) * (m.nominal - m.mc.mean).abs()
            {
                metrics_worse.push((m.metric.key(), "mean"));
            }
            if !(slo..=shi).contains(&m.sigma_first)
                && (m.sigma_second - m.mc.sigma).abs()
                    > (1.0 + 1e-3) * (m.sigma_first - m.mc.sigma).abs()
            {
                metrics_worse.push((m.metric.key(), "sigma"));
            }
        }
        assert!(
            off > 100,
            "the example's tolerances must be wide enough for first order to miss"
        );
        let late: Vec<_> = worse
            .iter()
            .filter(|(k, _)| c.bands.t[*k] >= 0.01)
            .collect();
        assert!(late.is_empty(), "{late:?}");
        assert!(metrics_worse.is_empty(), "{metrics_worse:?}");
    }
}

/// `hhra review --baseline`: the candidate's and the baseline's files, and a comparison whose
/// differences are those of the two tolerance tables; a bad review file fails with its name.
#[test]
fn the_review_command_writes_both_designs_and_their_comparison() {
    let exe = env!("CARGO_BIN_EXE_hhra");
    let root = env!("CARGO_MANIFEST_DIR");
    let dir = std::env::temp_dir().join(format!("hhra-review-cli-{}", std::process::id()));
    let out = std::process::Command::new(exe)
        .args(["review", "--params"])
        .arg(format!("{root}/data/params/example-actuator.toml"))
        .arg("--review")
        .arg(format!("{root}/data/reviews/paper.toml"))
        .arg("--baseline")
        .arg(format!("{root}/data/params/paper.toml"))
        .args(["--condition", "5", "--samples", "40", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    let nominal = |table: &str, metric: &str| -> f64 {
        let line = table
            .lines()
            .find(|l| l.starts_with(&format!("5,{metric},")))
            .unwrap();
        line.split(',').nth(2).unwrap().parse().unwrap()
    };
    let (candidate, baseline) = (read("tolerance.csv"), read("baseline/tolerance.csv"));
    let comparison = read("comparison.csv");
    assert_eq!(comparison.lines().count(), 1 + 6);
    let row: Vec<&str> = comparison
        .lines()
        .find(|l| l.starts_with("5,rise_time_ms,"))
        .unwrap()
        .split(',')
        .collect();
    let delta: f64 = row[4].parse().unwrap();
    let expected = nominal(&candidate, "rise_time_ms") - nominal(&baseline, "rise_time_ms");
    assert!(expected != 0.0 && (delta - expected).abs() <= 1e-12 * expected.abs());
    for f in [
        "metric_sensitivities.csv",
        "contributions.csv",
        "band_5.csv",
    ] {
        assert!(
            dir.join(f).exists() && dir.join("baseline").join(f).exists(),
            "{f}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();

    let bad = std::process::Command::new(exe)
        .args([
            "review",
            "--review",
            "no-such-review.toml",
            "--condition",
            "1",
            "--out",
        ])
        .arg(std::env::temp_dir())
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("no-such-review.toml"));
}

/// Conditions reviewed side by side ([`hhra::review::Plan::conditions`], in parallel) are
/// each the condition reviewed alone, to the bit, in the order asked, and the starts are
/// told once each by number; one at a time where their samples would not fit together.
#[test]
fn conditions_side_by_side_are_each_reviewed_alone() {
    use std::sync::Mutex;
    let p = Params::paper();
    let mut r = example_review(24);
    assert!(r.spread.conditions_at_once() >= 3);
    let options = SensitivityOptions::default();
    let plan = r.step_review(&p, OrificeLaw::SignedRoot, &options);
    let numbers = [7, 1, 9];
    let started = Mutex::new(Vec::new());
    let together = plan
        .conditions(&numbers, &|n| started.lock().unwrap().push(n), &|| {})
        .unwrap();
    let mut started = started.into_inner().unwrap();
    started.sort();
    assert_eq!(started, [1, 7, 9]);
    for (review, n) in together.iter().zip(numbers) {
        let alone = plan.condition(n, &|| {}).unwrap();
        assert_eq!(review.number, n);
        assert_eq!(format!("{review:?}"), format!("{alone:?}"), "condition {n}");
    }
    // the largest run a condition may have fits one condition at a time
    r.spread.monte_carlo.samples = hhra::sampling::Spread::max_samples(r.spread.horizon_s);
    assert_eq!(r.spread.conditions_at_once(), 1);
}

/// The review's presentation helpers on the example file at conditions 1 and 7: the
/// critical condition of each metric (worst verdict first; a metric flagged at one
/// condition is judged at the other), the tolerance to tighten (σ with it halved against
/// first-order bands recomputed with that half-width halved), and the figures' data (the
/// tornado's longest bar is σ √share of the largest share; the bands' top panel reaches
/// nominal + 3σ).
#[test]
fn critical_condition_tightening_and_review_figures() {
    use hhra::review::{critical_condition, first_order_bands};
    let p = Params::paper();
    let r = example_review(40);
    let law = OrificeLaw::SignedRoot;
    let options = SensitivityOptions::default();
    let reviews = r
        .step_review(&p, law, &options)
        .conditions(&[1, 7], &|_| {}, &|| {})
        .unwrap();
    // rise time: pass at 1, at risk at 7 (the nominal 118 ms against 125)
    assert_eq!(critical_condition(&reviews, Metric::RiseTime), Some(1));
    // overshoot: none at 7 (flagged), so condition 1
    assert!(reviews[1].metric(Metric::Overshoot).flag.is_some());
    assert_eq!(critical_condition(&reviews, Metric::Overshoot), Some(0));
    let c = &reviews[1];
    let t = c.tightening(Metric::RiseTime).unwrap();
    assert_eq!(t.param, ParamId::Kaxv);
    let mut halved = r.clone();
    halved.spread.tolerances[t.param.index()]
        .as_mut()
        .unwrap()
        .half_width *= 0.5;
    let bands = first_order_bands(
        &c.sensitivities,
        &halved.spread.sigma_si(),
        None,
        &c.bands.t,
    );
    let again = bands.metric_sigma[Metric::RiseTime.index()];
    assert!(
        (t.sigma_halved - again).abs() <= 1e-12 * again,
        "{} vs {again}",
        t.sigma_halved
    );
    assert!(t.sigma_halved < 0.7 * t.sigma);

    #[cfg(feature = "plot")]
    drawn_as_computed(&reviews);
}

/// The review figures of conditions 1 and 7 draw what their numbers say: the tornado's
/// longest bar at condition 7 is σ √share of the largest share, the bands' top panel
/// reaches nominal + 3σ.
#[cfg(feature = "plot")]
fn drawn_as_computed(reviews: &[hhra::review::ConditionReview]) {
    let c = &reviews[1];
    let t = c.tightening(Metric::RiseTime).unwrap();
    let (_, fig) =
        hhra::plot::render_rgb((1500, 1400), |a| hhra::plot::tornado(a, reviews)).unwrap();
    assert_eq!(fig.panels.len(), Metric::COUNT);
    let rise = &fig.panels[Metric::RiseTime.index()];
    assert!(rise.title.contains("condition 7"), "{}", rise.title);
    let bars = &rise.series[0];
    assert_eq!(bars.points, hhra::plot::TORNADO_BARS);
    let m = c.metric(Metric::RiseTime);
    let longest = m.sigma_first * t.share.sqrt();
    let drawn = bars.x.0.abs().max(bars.x.1.abs());
    assert!(
        (drawn - longest).abs() <= 1e-9 * longest,
        "{drawn} vs {longest}"
    );
    // the largest share is drawn on top (the highest y)
    assert_eq!(bars.y.1, (hhra::plot::TORNADO_BARS - 1) as f64);

    let at: Vec<_> = reviews.iter().collect();
    let (_, fig) =
        hhra::plot::render_rgb((940, 760), |a| hhra::plot::tolerance_bands(a, &at)).unwrap();
    assert_eq!(fig.panels.len(), 4);
    let upper = (0..c.bands.t.len())
        .map(|k| (c.nominal_phi2[k] + 3.0 * c.bands.phi2_sigma[k]).to_degrees())
        .fold(f64::NEG_INFINITY, f64::max);
    // the second column's top panel is condition 7's response
    let first_order = &fig.panels[2].series[0];
    assert_eq!(first_order.label, "first order ±3σ");
    assert!((first_order.y.1 - upper).abs() <= 1e-9 * upper);
}

/// The review under other inputs than Table 2's step: ramps, a profile, a sine, a load
/// profile. The φ2 bands hold for any u(t); the metrics hold where the command has them.
mod under_commands {
    use super::assert_metric_derivatives;
    use super::propagation::assert_sigmas_within_monte_carlo;
    use hhra::ReviewFile;
    use hhra::command::{Command, Profile};
    use hhra::condition::Condition;
    use hhra::model::{Model, OrificeLaw};
    use hhra::params::Params;
    use hhra::review::{Flag, Metric, Trust, Verdict};
    use hhra::sensitivity::SensitivityOptions;
    use hhra::solver::{Method, SolveOptions, solve};
    use std::sync::Arc;

    /// Condition 9 (135°, 200 N·m) under `command`.
    pub(super) fn at9(command: Command) -> Condition {
        Condition::table2(9).unwrap().with_command(command).unwrap()
    }

    /// A load that falls from 200 to 50 N·m over 50 ms from t = 0.1 s, as φ2 nears 90% of
    /// its final value.
    pub(super) fn falling_load(c: Condition) -> Condition {
        let p = Profile::parse_with(
            "t_s,t_l_nm\n0,200\n0.1,200\n0.15,50\n0.3,50\n",
            Profile::LOAD_HEADER,
        )
        .unwrap();
        c.with_load_profile(Arc::new(p)).unwrap()
    }

    /// A smoothstep from 0 to 90° over 0.1 s, sampled at 41 rows, held after.
    fn smoothstep() -> Command {
        let t: Vec<f64> = (0..=40).map(|k| 0.1 * k as f64 / 40.0).collect();
        let u = t
            .iter()
            .map(|&t| {
                let s = t / 0.1;
                90f64.to_radians() * s * s * (3.0 - 2.0 * s)
            })
            .collect();
        Command::Profile(Arc::new(Profile::new(t, u).unwrap()))
    }

    fn model(c: &Condition) -> Model {
        Model::new(&Params::paper(), c, OrificeLaw::SignedRoot).unwrap()
    }

    fn flagged_not_applicable(m: &Model, c: &Condition) -> Vec<Metric> {
        let r = hhra::review::read_metrics(m, c, Method::Dop853, &SolveOptions::with_rtol(1e-9))
            .unwrap();
        r.iter()
            .filter(|r| r.flag.is_some_and(Flag::is_not_applicable))
            .map(|r| {
                assert!(r.value.is_nan(), "{}: {}", r.metric.key(), r.value);
                r.metric
            })
            .collect()
    }

    /// Each input's metrics: the ones it has against re-simulation (the bar of the step's
    /// test), the others flagged. A ramp at 300°/s reaches its 135° only at 0.45 s: over
    /// the paper's 0.3 s nothing has settled, so the metrics read against the end are
    /// flagged (`Flag::Unfinished`), the pressures not; over 0.6 s it has settled, and its
    /// final error is |u(T) − φ2(T)| against an independent solve.
    #[test]
    fn metric_derivatives_under_other_inputs_match_resimulation() {
        use Metric::*;
        let approach = vec![];
        let oscillating = vec![RiseTime, Overshoot, SettlingTime, FinalError];
        let holding = vec![RiseTime, Overshoot, SettlingTime];
        let unfinished = at9(Command::Ramp { rate_deg_s: 300.0 });
        let r = hhra::review::read_metrics(
            &model(&unfinished),
            &unfinished,
            Method::Dop853,
            &SolveOptions::with_rtol(1e-9),
        )
        .unwrap();
        for m in &r {
            let expected = m.metric.needs_settled_end().then_some(Flag::Unfinished);
            assert_eq!(m.flag, expected, "{:?} at T = 0.3 s", m.metric);
            assert_eq!(m.value.is_nan(), expected.is_some(), "{:?}", m.metric);
        }
        // under the falling load the rise's crossing (118 ms, as the load begins to fall)
        // is far from linear in α: central differences of φ2max at 1e-3, 1e-4 and 1e-5
        // are 14%, 3.4e-3 and 3e-5 off the derivative (below 1e-4 the solves' tolerance
        // shows in the pressures): Richardson at 1e-4 and 5e-5
        let cases = [
            (
                "fast ramp",
                at9(Command::Ramp { rate_deg_s: 1000.0 }),
                &approach,
                1e-3,
            ),
            (
                "slow ramp",
                at9(Command::Ramp { rate_deg_s: 300.0 })
                    .with_grid(0.6, 1e-3)
                    .unwrap(),
                &approach,
                1e-3,
            ),
            (
                "falling load",
                falling_load(Condition::table2(9).unwrap()),
                &approach,
                1e-4,
            ),
            ("smoothstep profile", at9(smoothstep()), &holding, 1e-3),
            (
                "sine",
                at9(Command::sine(2.0, 5.0, 45.0)),
                &oscillating,
                1e-3,
            ),
        ];
        for (what, c, lacking, eps) in &cases {
            let m = model(c);
            assert_eq!(&flagged_not_applicable(&m, c), *lacking, "{what}");
            let checked = assert_metric_derivatives(&m, c, *eps, what);
            // the overshoot may be flagged (none under load); the others have derivatives
            assert!(
                checked + lacking.len() + 1 >= Metric::COUNT,
                "{what}: only {checked} checked"
            );
        }
        // the slow ramp's final error against an independent solve
        let c = &cases[1].1;
        let m = model(c);
        let t = c.horizon_s;
        let sol = solve(
            &m,
            &m.initial_state(),
            &[0.0, t],
            Method::Dop853,
            &SolveOptions::with_rtol(1e-11),
        )
        .unwrap();
        let expected = (135f64.to_radians() - sol.y[6]).abs().to_degrees();
        let r = hhra::review::read_metrics(&m, c, Method::Dop853, &SolveOptions::with_rtol(1e-10))
            .unwrap();
        let read = r[FinalError.index()].value;
        eprintln!("slow ramp: final error {read:.6}° (independent {expected:.6}°)");
        assert!(
            read < 1.0 && (read - expected).abs() < 1e-5,
            "{read} vs {expected}"
        );
    }

    /// With every tolerance at 0.1% the response is linear over the band: under a ramp
    /// against a falling load and under a sine the bands agree with Monte Carlo as under
    /// the step (`propagation::assert_sigmas_within_monte_carlo`: a wrong λ under the
    /// inputs, or a missing load term, fails it).
    #[test]
    fn bands_agree_with_monte_carlo_under_a_ramp_with_a_falling_load_and_a_sine() {
        let ramp = falling_load(at9(Command::Ramp { rate_deg_s: 1000.0 }));
        assert_sigmas_within_monte_carlo(&ramp, "ramp, falling load");
        assert_sigmas_within_monte_carlo(&at9(Command::sine(2.0, 5.0, 45.0)), "sine");
    }

    /// Under a sine the example review's limits on the rise, overshoot, settling and final
    /// error stand in the tables but are not judged: no value, no yield, no trust. The
    /// pressures are judged as under the step.
    #[test]
    fn metrics_a_command_lacks_are_shown_not_judged() {
        let root = env!("CARGO_MANIFEST_DIR");
        let p = Params::paper();
        let mut r = ReviewFile::load(
            std::path::Path::new(&format!("{root}/data/reviews/paper.toml")),
            &p,
        )
        .unwrap();
        r.spread.set_samples(32).unwrap();
        let c = at9(Command::sine(2.0, 5.0, 45.0));
        let review = r
            .step_review(&p, OrificeLaw::SignedRoot, &SensitivityOptions::default())
            .under(&c, &|| {})
            .unwrap();
        assert_eq!(review.number, 9);
        for m in &review.metrics {
            let lacking = !m.metric.applies_to(&c.command);
            assert_eq!(
                lacking,
                m.flag == Some(Flag::NotApplicable),
                "{:?}",
                m.metric
            );
            if lacking {
                assert!(
                    m.limit.is_set(),
                    "{:?}: the file's limit is shown",
                    m.metric
                );
                assert_eq!(m.verdict, Verdict::NotJudged, "{:?}", m.metric);
                assert_eq!(m.trust, Trust::NotApplicable, "{:?}", m.metric);
                assert!(m.yield_mc.is_none() && m.nominal.is_nan() && m.margin.is_nan());
            } else {
                assert!(m.nominal.is_finite() && m.verdict != Verdict::NotJudged);
            }
        }
        let csv = {
            let dir = std::env::temp_dir().join(format!("hhra-review-sine-{}", std::process::id()));
            hhra::review::csv::write_review(&dir, std::slice::from_ref(&review)).unwrap();
            let text = std::fs::read_to_string(dir.join("tolerance.csv")).unwrap();
            std::fs::remove_dir_all(&dir).ok();
            text
        };
        let rise = csv
            .lines()
            .find(|l| l.starts_with("9,rise_time_ms,"))
            .unwrap();
        assert!(
            rise.contains(",not_applicable,") && rise.ends_with(",not a metric of this command"),
            "{rise}"
        );
    }
}

/// `hhra review --command` and `--load-profile`: the review under a ramp against a falling
/// load writes the tables with every metric; a sine's lacks are flagged; bad inputs are
/// refused by flag.
#[test]
fn the_review_command_takes_a_command_and_a_load_profile() {
    let exe = env!("CARGO_BIN_EXE_hhra");
    let root = env!("CARGO_MANIFEST_DIR");
    let dir = std::env::temp_dir().join(format!("hhra-review-inputs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let load = dir.join("load.csv");
    std::fs::write(&load, "t_s,t_l_nm\n0,200\n0.1,200\n0.15,50\n0.3,50\n").unwrap();
    let review = |extra: &[&str], out: &str| {
        std::process::Command::new(exe)
            .arg("review")
            .arg("--review")
            .arg(format!("{root}/data/reviews/paper.toml"))
            .args(["--condition", "9", "--samples", "16"])
            .args(extra)
            .arg("--out")
            .arg(dir.join(out))
            .output()
            .unwrap()
    };
    let load_arg = load.to_str().unwrap();
    let ramp = review(
        &[
            "--command",
            "ramp:rate_deg_s=1000",
            "--load-profile",
            load_arg,
        ],
        "ramp",
    );
    assert!(
        ramp.status.success(),
        "{}",
        String::from_utf8_lossy(&ramp.stderr)
    );
    let table = std::fs::read_to_string(dir.join("ramp/tolerance.csv")).unwrap();
    assert_eq!(table.lines().count(), 1 + Metric::COUNT);
    assert!(!table.contains("not_applicable"), "{table}");
    let stdout = String::from_utf8_lossy(&ramp.stdout);
    assert!(stdout.contains("ramp to 135° at 1000°/s"), "{stdout}");
    let sine = review(
        &["--command", "sine:amp_deg=2,freq_hz=5,offset_deg=45"],
        "sine",
    );
    assert!(sine.status.success());
    let table = std::fs::read_to_string(dir.join("sine/tolerance.csv")).unwrap();
    assert_eq!(table.matches("not_applicable").count(), 4, "{table}");
    for (extra, flag) in [
        (vec!["--command", "sine:amp_deg=2,freq_hz=5"], "--command"),
        (
            vec!["--load-profile", "/nonexistent/load.csv"],
            "--load-profile",
        ),
    ] {
        let bad = review(&extra, "bad");
        let err = String::from_utf8_lossy(&bad.stderr);
        assert!(!bad.status.success() && err.contains(flag), "{err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// One definition of each step metric: `hhra simulate`'s metrics.csv and `hhra review`'s
/// tolerance.csv give the same rise and settling time, final error and pressures for the
/// same run (condition 1, DOP853 at rtol 1e-8, the review's nominal solve). Before they
/// were read apart (1 ms linear interpolation against refined crossings) they differed by
/// 4.2e-3 ms in the rise time and 0.43 ms in the settling time.
#[test]
fn simulate_and_review_read_the_same_metrics() {
    let exe = env!("CARGO_BIN_EXE_hhra");
    let root = env!("CARGO_MANIFEST_DIR");
    let dir = std::env::temp_dir().join(format!("hhra-one-metric-{}", std::process::id()));
    let run = |args: &[&str]| {
        let out = std::process::Command::new(exe).args(args).output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let sim = dir.join("sim");
    let rev = dir.join("rev");
    run(&[
        "simulate",
        "--condition",
        "all",
        "--method",
        "dop853",
        "--out",
        sim.to_str().unwrap(),
    ]);
    let review = format!("{root}/data/reviews/paper.toml");
    run(&[
        "review",
        "--review",
        &review,
        "--condition",
        "1",
        "--samples",
        "2",
        "--out",
        rev.to_str().unwrap(),
    ]);
    let table = |path: std::path::PathBuf| {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text
            .lines()
            .map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>());
        let header = lines.next().unwrap();
        (header, lines.collect::<Vec<_>>())
    };
    let (mh, mrows) = table(sim.join("metrics.csv"));
    let m1 = mrows.iter().find(|r| r[0] == "1").unwrap();
    let sim_value = |name: &str| -> f64 {
        m1[mh.iter().position(|h| h == name).unwrap()]
            .parse()
            .unwrap()
    };
    let (th, trows) = table(rev.join("tolerance.csv"));
    let nominal = th.iter().position(|h| h == "nominal").unwrap();
    let review_value = |metric: &str| -> f64 {
        trows
            .iter()
            .find(|r| r[0] == "1" && r[1] == metric)
            .unwrap()[nominal]
            .parse()
            .unwrap()
    };
    let pairs = [
        ("rise_time_ms", 1e3 * sim_value("rise_time_s")),
        ("settling_time_ms", 1e3 * sim_value("settling_time_s")),
        ("overshoot_pct", sim_value("overshoot_pct")),
        ("final_error_deg", sim_value("final_error_deg")),
        (
            "final_error_deg",
            sim_value("final_error_rad").abs().to_degrees(),
        ),
        ("peak_pressure_mpa", sim_value("peak_pressure_mpa")),
        (
            "peak_pressure_mpa",
            1e-6 * sim_value("peak_p1_pa").max(sim_value("peak_p2_pa")),
        ),
        ("min_pressure_mpa", sim_value("min_pressure_mpa")),
    ];
    for (metric, from_simulate) in pairs {
        let from_review = review_value(metric);
        assert!(
            (from_simulate - from_review).abs() <= 1e-12 * from_review.abs().max(1e-9),
            "{metric}: simulate {from_simulate}, review {from_review}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// rise_time_sensitivity.csv is the derivative's first-order change δα ∂t_r/∂α (the moving
/// target 0.9 φ2(T) in it), against central differences of the re-simulated rise time at
/// condition 9 (steps ±1e-4 α; the bar 1e-3 of the largest change).
#[test]
fn rise_time_changes_match_central_differences_of_the_rise_time() {
    use hhra::metrics::{StepMetrics, rise_time_changes_of};
    use hhra::solver::Method;
    let c = Condition::table2(9).unwrap();
    let p = Params::paper();
    let law = OrificeLaw::SignedRoot;
    let options = SensitivityOptions::default();
    let params = [
        ParamId::Kd,
        ParamId::BetaE,
        ParamId::J1,
        ParamId::Mu2,
        ParamId::Ps,
    ];
    let model = Model::new(&p, &c, law).unwrap();
    let changes = rise_time_changes_of(&model, &c, &params, &options).unwrap();
    let solve = SolveOptions::with_rtol(1e-11);
    let rise = |id: ParamId, s: f64| {
        let mut alpha = *model.alpha();
        alpha[id.index()] *= 1.0 + s;
        let m = Model::from_alpha(alpha, *model.aux(), &c, law);
        StepMetrics::of(&m, &c, Method::Dop853, &solve)
            .unwrap()
            .rise_time_s
    };
    let largest = changes.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    for (id, change) in params.iter().zip(&changes) {
        let h = 1e-4;
        // (t(α(1+h)) − t(α(1−h)))/(2h) is α ∂t/∂α; δα = 0.1 α
        let fd = options.perturbation * (rise(*id, h) - rise(*id, -h)) / (2.0 * h);
        assert!(
            (change - fd).abs() < 1e-3 * largest,
            "{id:?}: {change:e} s against {fd:e} s"
        );
    }
}

/// The two ways of solving a batch of samples ([`Batching`]) give every sample the same
/// bits: its φ2 on the grid, its metrics, and which samples fail and why. A lane read
/// from another sample's state, a state scale or end-stop check from the wrong lane, an
/// error norm grouped across lanes, a first step or a padding lane that moved the steps
/// would each change bits.
mod batching {
    use super::under_commands::{at9, falling_load};
    use hhra::ReviewFile;
    use hhra::command::Command;
    use hhra::condition::Condition;
    use hhra::model::OrificeLaw;
    use hhra::params::{ParamId, Params};
    use hhra::review::monte_carlo::{self, Batching, Samples};
    use hhra::sensitivity::SensitivityOptions;

    fn both(p: &Params, review: &ReviewFile, c: &Condition, law: OrificeLaw) -> [Samples; 2] {
        let options = SensitivityOptions::default();
        let solve = review.spread.monte_carlo.sample_solve(&options.solve);
        [Batching::Lanes, Batching::SampleMajor].map(|batching| {
            let mut spread = review.spread.clone();
            spread.monte_carlo.batching = batching;
            monte_carlo::run(p, &spread, c, law, (options.method, &solve), &|| {})
        })
    }

    /// Debug prints every f64 so that it reads back to the same bits (NaN as NaN).
    fn assert_same_bits([lanes, sample_major]: &[Samples; 2], what: &str) {
        assert_eq!(
            format!("{lanes:?}"),
            format!("{sample_major:?}"),
            "{what}: the batchings differ"
        );
    }

    #[test]
    fn lanes_give_the_bits_of_sample_after_sample() {
        let p = Params::paper();
        let review = super::example_review(100);
        for n in [1, 5, 9] {
            let c = Condition::table2(n).unwrap();
            let runs = both(&p, &review, &c, OrificeLaw::SignedRoot);
            assert_eq!(
                runs[0].phi2.len(),
                100,
                "condition {n}: {:?}",
                runs[0].failed
            );
            assert_same_bits(&runs, &format!("condition {n}"));
        }
        let c = Condition::table2(9).unwrap();
        let runs = both(&p, &review, &c, OrificeLaw::Regularized);
        assert_same_bits(&runs, "condition 9, regularized law");
        // a load that falls from 200 to 50 N·m, under a ramp: the inputs' load change
        let c = falling_load(at9(Command::Ramp { rate_deg_s: 1000.0 }));
        let runs = both(&p, &review, &c, OrificeLaw::SignedRoot);
        assert_same_bits(&runs, "condition 9, ramp and falling load");
    }

    /// With φ2max toleranced about the stroke's end (as in
    /// `failed_samples_are_counted_against_the_yield`), some draws are refused (their
    /// batch has fewer samples: lanes repeat its first) and some reach the end stop (their
    /// batch fails and its samples are solved alone): the same samples fail, for the same
    /// reasons, and the rest keep their bits.
    #[test]
    fn lanes_fail_the_samples_sample_after_sample_fails() {
        let mut p = Params::paper();
        p.set(ParamId::Phi2Max, 149.5).unwrap();
        let text = "[tolerances]\nphi2_max = 0.6\nK_axv = \"5%\"\n\
                    [monte-carlo]\nsamples = 200\nseed = 3\n";
        let review = ReviewFile::from_toml_str(text, &p).unwrap();
        let c = Condition::table2(3).unwrap();
        let runs = both(&p, &review, &c, OrificeLaw::SignedRoot);
        let refused = runs[0]
            .failed
            .iter()
            .filter(|(_, why)| !why.contains("end stop"))
            .count();
        let stopped = runs[0].failed.len() - refused;
        assert!(refused >= 5 && stopped >= 1, "{:?}", runs[0].failed);
        assert_same_bits(&runs, "condition 3, φ2max at the stroke's end");
    }
}
