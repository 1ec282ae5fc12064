//! The frequency response: a second-order lag against its transfer function, the HHRA
//! model against its linearization, the bandwidth's sensitivities against re-simulation,
//! and the refusals.

use hhra::error::Error;
use hhra::frequency::{
    Measured, Meter, Plant, Settings, bandwidth, bandwidth_values, frequency_response,
    linear_response, measure_samples, parse_freqs, remeasure, response,
};
use hhra::model::{Model, N_STATES};
use hhra::params::{ParamId, Params};
use hhra::solver::{Method, OdeSystem, SolveOptions, solve};

/// φ̈ = ω_n²(u − φ) − 2ζω_n φ̇ under u = A sin 2πft: G(s) = ω_n²/(s² + 2ζω_n s + ω_n²).
struct Lag {
    wn: f64,
    zeta: f64,
    amplitude_deg: f64,
    freq_hz: f64,
}

impl OdeSystem for Lag {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let u = self.amplitude_deg.to_radians() * (std::f64::consts::TAU * self.freq_hz * t).sin();
        dy[0] = y[1];
        dy[1] = self.wn * self.wn * (u - y[0]) - 2.0 * self.zeta * self.wn * y[1];
    }
}

/// The lag measured through the library's projection, settling and bandwidth code.
struct LagMeter {
    wn: f64,
    zeta: f64,
}

const N: usize = 64;

impl Meter for LagMeter {
    fn measure(&self, f: f64, discard: Option<usize>, _: bool) -> Result<Measured, Error> {
        let mut periods = discard.map_or(3, |d| d + 2);
        loop {
            let lag = Lag {
                wn: self.wn,
                zeta: self.zeta,
                amplitude_deg: 2.0,
                freq_hz: f,
            };
            let t: Vec<f64> = (0..=periods * N)
                .map(|k| k as f64 / (N as f64 * f))
                .collect();
            let s = solve(
                &lag,
                &[0.0, 0.0],
                &t,
                Method::Dop853,
                &SolveOptions::with_rtol(1e-12),
            )?;
            let phi = s.component(0);
            match measure_samples(f, 2.0, &phi[..periods * N], &[], N, discard, 1e-5) {
                Some(m) => return Ok(m),
                None => periods *= 2,
            }
        }
    }
    fn alpha(&self) -> &[f64] {
        &[]
    }
}

#[test]
fn a_second_order_lag_measures_as_its_transfer_function() {
    let (fn_hz, zeta) = (10.0, 0.3);
    let meter = LagMeter {
        wn: std::f64::consts::TAU * fn_hz,
        zeta,
    };
    let freqs = parse_freqs("1:100:25").unwrap();
    let points = response(&meter, &freqs, false, &|| {}).unwrap();
    for p in &points {
        let x = p.freq_hz / fn_hz;
        let (re, im) = (1.0 - x * x, 2.0 * zeta * x);
        let gain = 1.0 / (re * re + im * im).sqrt();
        let phase = -im.atan2(re).to_degrees();
        let measured = 10f64.powf(p.gain_db / 20.0);
        assert!(
            ((measured - gain) / gain).abs() < 1e-4,
            "{} Hz: gain {measured} vs {gain}",
            p.freq_hz
        );
        assert!(
            (p.phase_deg - phase).to_radians().abs() < 1e-4,
            "{} Hz: phase {} vs {phase}",
            p.freq_hz,
            p.phase_deg
        );
        assert!(
            p.distortion_pct < 1e-2,
            "{} Hz: {}%",
            p.freq_hz,
            p.distortion_pct
        );
    }
    let metrics = bandwidth(&meter, &points).unwrap();
    let value = |name: &str| metrics.iter().find(|m| m.name == name).unwrap().value;
    // G_dB = −3 (MATLAB's `bandwidth` drop: |G|² = 10^−0.3, not 1/2) where x² = a +
    // √(a² − 1 + 10^0.3), a = 1 − 2ζ²; θ = −90° at f_n; the peak at f_n √a, of
    // 1/(2ζ√(1 − ζ²))
    let a = 1.0 - 2.0 * zeta * zeta;
    let f3 = fn_hz * (a + (a * a - 1.0 + 10f64.powf(0.3)).sqrt()).sqrt();
    let peak_f = fn_hz * a.sqrt();
    let peak_db = 20.0 * (1.0 / (2.0 * zeta * (1.0 - zeta * zeta).sqrt())).log10();
    for (name, exact) in [
        ("f_3db_hz", f3),
        ("phase_90_hz", fn_hz),
        ("bandwidth_hz", fn_hz),
        ("peak_freq_hz", peak_f),
    ] {
        let v = value(name);
        assert!(((v - exact) / exact).abs() < 1e-4, "{name}: {v} vs {exact}");
    }
    let v = value("peak_gain_db");
    assert!(
        (10f64.powf(v / 20.0) / 10f64.powf(peak_db / 20.0) - 1.0).abs() < 1e-4,
        "peak {v} dB vs {peak_db} dB"
    );
}

fn plant(amplitude_deg: f64, load_nm: f64) -> Plant {
    Plant::new(
        &Params::paper(),
        Settings {
            amplitude_deg,
            load_nm,
            ..Settings::default()
        },
    )
    .unwrap()
}

/// Sign changes of x_v over the measured period of `m` (the valve reversing).
fn valve_reversals(plant: &Plant, m: &Measured) -> usize {
    let s = plant.settings();
    let c = hhra::condition::Condition::new(s.offset_deg, s.load_nm)
        .unwrap()
        .with_grid(
            (m.discarded + 1) as f64 / m.freq_hz,
            1.0 / (64.0 * m.freq_hz),
        )
        .unwrap()
        .with_command(hhra::command::Command::sine(
            s.amplitude_deg,
            m.freq_hz,
            s.offset_deg,
        ))
        .unwrap();
    let model = Model::new(&Params::paper(), &c, s.law).unwrap();
    let sol = solve(
        &model,
        &[0.0; N_STATES],
        &c.output_times(),
        Method::Dop853,
        &SolveOptions::with_rtol(1e-9),
    )
    .unwrap();
    let xv = sol.component(2);
    let last = &xv[m.discarded * 64..];
    last.windows(2)
        .filter(|w| w[0].signum() != w[1].signum())
        .count()
}

#[test]
fn at_small_amplitudes_the_response_tends_to_the_linearization() {
    let freqs = parse_freqs("1,4.4,20").unwrap();
    // no load: p1 ≈ p2 ≈ (p_s + p0)/2, both branches of the valve have the same flow gain,
    // and even a 10° sine reversing the valve twice a period matches the linearization
    let p = plant(10.0, 0.0);
    let r = frequency_response(&p, &freqs, &|| {}).unwrap();
    for (m, (lg, lp)) in r.points.iter().zip(&r.linear) {
        assert!(
            (m.gain_db - lg).abs() < 1e-2,
            "{} Hz: {} vs {lg} dB",
            m.freq_hz,
            m.gain_db
        );
        assert!(
            (m.phase_deg - lp).abs() < 0.1,
            "{} Hz: {} vs {lp}°",
            m.freq_hz,
            m.phase_deg
        );
    }
    // under 200 N·m the operating point has x_v > 0 and p1 − p2 carrying the load: a 0.2°
    // sine reverses the valve, whose flow gain K_d√Δ differs between the branches, and the
    // response is more than 1 dB off the linearization; at 0.01° the valve never reverses
    // and the two agree to 1e-3 dB
    let linear = plant(0.2, 200.0).linearization().unwrap();
    let lin = linear_response(&linear, &freqs);
    for (amplitude, agrees) in [(0.2, false), (0.01, true)] {
        let p = plant(amplitude, 200.0);
        let points = response(&p, &freqs, false, &|| {}).unwrap();
        let worst = points
            .iter()
            .zip(&lin)
            .fold(0.0_f64, |w, (m, (lg, _))| w.max((m.gain_db - lg).abs()));
        let reversals = valve_reversals(&p, &points[1]);
        if agrees {
            assert!(worst < 1e-3, "{amplitude}°: {worst} dB off");
            assert_eq!(reversals, 0, "{amplitude}°");
        } else {
            assert!(worst > 1.0, "{amplitude}°: only {worst} dB off");
            assert!(reversals >= 2, "{amplitude}°: {reversals} reversals");
        }
    }
}

#[test]
fn bandwidth_sensitivities_match_resimulation() {
    // central differences of re-simulations (relative step 3e-3), each perturbed plant
    // measured at the nominal grid's periods (the windows the sensitivities are of)
    let p = plant(2.0, 0.0);
    let freqs = parse_freqs("0.5:200:16").unwrap();
    let points = response(&p, &freqs, true, &|| {}).unwrap();
    let metrics = bandwidth(&p, &points).unwrap();
    let h = 3e-3;
    let values = |sign: f64, j: usize| {
        let mut a = *p.alpha();
        a[j] *= 1.0 + sign * h;
        let q = p.with_alpha(a);
        let again = remeasure(&q, &points).unwrap();
        bandwidth_values(&q, &again).unwrap()
    };
    let mut reference = vec![vec![0.0; ParamId::ALL.len()]; metrics.len()];
    for j in 0..ParamId::ALL.len() {
        let (plus, minus) = (values(1.0, j), values(-1.0, j));
        for (k, r) in reference.iter_mut().enumerate() {
            r[j] = (plus[k].value - minus[k].value) / (2.0 * h);
        }
    }
    let mut worst = (0.0, "", ParamId::J1);
    for (k, m) in metrics.iter().enumerate() {
        if m.name == "peak_freq_hz" {
            // on the grid's edge (no resonance below 200 Hz): no derivative
            assert!(m.relative.iter().all(|v| v.is_nan()), "{}", m.value);
            continue;
        }
        let top = reference[k].iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        for (j, id) in ParamId::ALL.iter().enumerate() {
            let r = reference[k][j];
            if r.abs() < 1e-3 * top {
                continue;
            }
            let rel = ((m.relative[j] - r) / r).abs();
            if rel > worst.0 {
                worst = (rel, m.name, *id);
            }
            assert!(
                rel < 1e-3,
                "{} ({}) to {id:?}: {} vs re-simulation {r} ({rel:e})",
                m.name,
                m.value,
                m.relative[j]
            );
        }
    }
    eprintln!("worst relative deviation from re-simulation: {worst:?}");
}

#[test]
fn bad_frequency_requests_are_refused() {
    let e = |s: &str| parse_freqs(s).unwrap_err().to_string();
    assert!(e("5,2").contains("must increase"));
    assert!(e("0:10:5").contains("`freqs` = 0"));
    assert!(e("1:10:1").contains("2..=1000"));
    assert!(e("1,NaN").contains("`freqs` = NaN"));
    assert!(e("1,x").contains("`x` is not a number"));
    // beyond what a measurement's bounded horizon reaches
    assert!(
        e("0.01:10:5").contains("`freqs` = 0.01"),
        "{}",
        e("0.01:10:5")
    );
    assert!(e("1,5000").contains("`freqs` = 5000"));
    assert!(e("1,inf").contains("`freqs` = inf"));
    // a first horizon past 30 s (a 40 s transient at 1 Hz: 43 periods) is refused before
    // it is solved; the search's doublings stop at 30 s too
    let slow = Plant::new(
        &Params::paper(),
        Settings {
            transient_s: 40.0,
            ..Settings::default()
        },
    )
    .unwrap();
    let err = slow.measure(1.0, None, false).unwrap_err().to_string();
    assert!(err.contains("`freq_hz`") && err.contains("30 s"), "{err}");
    // a sine of no or negative amplitude, refused before anything is solved
    for amplitude_deg in [0.0, -2.0, f64::NAN] {
        let err = Plant::new(
            &Params::paper(),
            Settings {
                amplitude_deg,
                ..Settings::default()
            },
        )
        .unwrap_err();
        assert!(err.to_string().contains("`amplitude_deg`"), "{err}");
    }
    // a sine beyond the stroke
    let err = Plant::new(
        &Params::paper(),
        Settings {
            amplitude_deg: 30.0,
            offset_deg: 150.0,
            ..Settings::default()
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("`command` = 180"), "{err}");
    let err = Plant::new(
        &Params::paper(),
        Settings {
            samples_per_period: 4,
            ..Settings::default()
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("samples_per_period"), "{err}");
}

#[test]
fn the_frequency_review_matches_an_independent_monte_carlo() {
    use hhra::ReviewFile;
    use hhra::frequency::review::{JUDGED, review_frequency, settings_of};
    use hhra::model::OrificeLaw;
    use hhra::review::{Verdict, monte_carlo};
    let params = Params::paper();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/reviews/paper.toml"
    ))
    .unwrap()
    .replace("samples = 256 ", "samples = 64 ")
    .replace("freqs = \"0.5:200:40\"", "freqs = \"0.5:50:12\"");
    let review = ReviewFile::from_toml_str(&text, &params).unwrap();
    let f = review.frequency.clone().unwrap();
    assert_eq!(f.samples, 64);
    let r = review_frequency(
        &params,
        &review.spread,
        &review.frequency_or_default(),
        OrificeLaw::SignedRoot,
        1e-9,
        &|| {},
    )
    .unwrap();
    assert_eq!(r.values.len(), 64);
    // the review measures each sample at the nominal's windows; measured from scratch here,
    // each with its own settling (in parallel), every sample agrees to the settling
    // tolerance
    use rayon::prelude::*;
    let own: Vec<[f64; 3]> = (0..64u64)
        .into_par_iter()
        .map(|s| {
            let drawn = monte_carlo::draw(&params, &review.spread, s);
            let plant = Plant::new(&drawn, settings_of(&f, OrificeLaw::SignedRoot)).unwrap();
            let points = response(&plant, &f.freqs, false, &|| {}).unwrap();
            let m = bandwidth_values(&plant, &points).unwrap();
            JUDGED.map(|name| m.iter().find(|x| x.name == name).unwrap().value)
        })
        .collect();
    for (s, own) in own.iter().enumerate() {
        for (k, name) in JUDGED.iter().enumerate() {
            let review_value = r.values[s][k];
            let scale = if *name == "peak_gain_db" { 1.0 } else { own[k] };
            assert!(
                ((review_value - own[k]) / scale).abs() < 2e-4,
                "sample {s}, {name}: {review_value} vs {}",
                own[k]
            );
        }
    }
    // the yields against the independently measured samples (none of which lies within
    // the 2e-4 above of a limit, so both count the same), and first order's σ inside the
    // 95% interval of the Monte Carlo's (χ², 63 degrees of freedom: ±17%)
    for (k, m) in r.metrics.iter().enumerate() {
        assert_eq!(m.name, JUDGED[k]);
        let (lo, hi) = m.mc.sigma_interval();
        eprintln!(
            "{}: σ first order {} against Monte Carlo {} [{lo}, {hi}]",
            m.name, m.sigma_first, m.mc.sigma
        );
        assert!(
            (lo..=hi).contains(&m.sigma_first),
            "{}: σ {} outside Monte Carlo's [{lo}, {hi}]",
            m.name,
            m.sigma_first
        );
        let near = |v: f64, edge: Option<f64>| {
            edge.is_some_and(|e| (v - e).abs() <= 2e-4 * e.abs().max(1.0))
        };
        assert!(
            own.iter()
                .all(|v| !near(v[k], m.limit.min) && !near(v[k], m.limit.max))
        );
        let met = own.iter().filter(|v| m.limit.accepts(v[k])).count();
        assert_eq!(m.yield_mc.unwrap().0, met as f64 / 64.0, "{}", m.name);
    }
    // 4 Hz against a nominal 4.54 ± 0.40 Hz: a fail of −3σ is likely, so at risk
    assert_eq!(r.metrics[0].verdict, Verdict::AtRisk);
    // every one of 64 samples inside the peak's limit shows a yield of at least 94.3%
    // (Wilson, 95%), not the 99.73% a pass claims: undecided, 1419 samples to decide
    let peak = &r.metrics[2];
    assert_eq!(peak.yield_mc.unwrap().0, 1.0);
    assert!((peak.yield_mc.unwrap().1 - 0.9434).abs() < 5e-4);
    assert_eq!(peak.verdict, Verdict::Undecided);
    assert_eq!(peak.samples_to_decide, Some(1419));
    assert_eq!(
        (peak.counts.used, peak.counts.failed, peak.counts.no_value),
        (64, 0, 0)
    );
}

#[test]
fn bad_frequency_sections_are_refused_by_key() {
    use hhra::ReviewFile;
    let params = Params::paper();
    let e = |section: &str| {
        ReviewFile::from_toml_str(&format!("[frequency]\n{section}\n"), &params)
            .unwrap_err()
            .to_string()
    };
    assert!(e("bandwidth = { min = 4 }").contains("did you mean `frequency.bandwidth_hz`"));
    assert!(e("freqs = \"5,2\"").contains("must increase"));
    assert!(e("freqs = 5").contains("a string such as"));
    assert!(e("samples = 1").contains("2 to 100000"));
    assert!(e("bandwidth_hz = { min = 5, max = 4 }").contains("at most"));
    assert!(e("offset_deg = nan").contains("finite"));
    assert!(e("amplitude_deg = 0").contains("frequency.amplitude_deg"));
    assert!(e("amplitude_deg = -2").contains("(0, ∞)°"));
    assert!(e("freqs = \"0.5:5000:10\"").contains("1000 Hz"));
}
