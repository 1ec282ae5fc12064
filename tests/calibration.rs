//! Calibration against synthetic rig data with a known truth: the fit recovers it within
//! its intervals, stops at a minimum, agrees with a fit by central differences, and refuses
//! bad input by name.

use std::path::PathBuf;

use hhra::calibration::{
    CalibrationFile, FitOptions, JacobianSource, Observable, fit, synthetic::synthesize,
};
use hhra::condition::Condition;
use hhra::error::CalibrationError;
use hhra::params::{ParamId, Params};

/// The actuator on the rig: the paper's with the parameters no drawing gives changed.
fn truth() -> Params {
    let mut p = Params::paper();
    for (id, f) in [
        (ParamId::BetaE, 1.01),
        (ParamId::Cip, 0.6),
        (ParamId::Kd, 1.05),
        (ParamId::Mu1, 1.2),
        (ParamId::Zeta, 0.9),
    ] {
        p.set(id, p.get(id) * f).unwrap();
    }
    p
}

const SIGMA: [(Observable, f64); 3] = [
    (Observable::Phi2, 2e-4),
    (Observable::P1, 5e4),
    (Observable::P2, 5e4),
];

/// 300 samples at 1 kHz after the step.
fn times() -> Vec<f64> {
    (1..=300).map(|k| k as f64 * 1e-3).collect()
}

/// A calibration file over the given experiments' data (synthesised with `seed`).
fn file_for(fit_keys: &[&str], conditions: &[usize], seed: u64) -> CalibrationFile {
    file_of(&truth(), fit_keys, conditions, seed, "")
}

/// [`file_for`] with another truth, and `extra` (e.g. `[bounds]`) after `fit`.
fn file_of(
    truth: &Params,
    fit_keys: &[&str],
    conditions: &[usize],
    seed: u64,
    extra: &str,
) -> CalibrationFile {
    let experiments: Vec<_> = conditions
        .iter()
        .map(|&n| {
            let e = synthesize(
                &format!("rig-{n}"),
                truth,
                &Condition::table2(n).unwrap(),
                &times(),
                &SIGMA,
                seed.wrapping_mul(31).wrapping_add(n as u64),
            )
            .unwrap();
            (n, e.to_csv())
        })
        .collect();
    let mut toml = format!(
        "fit = [{}]\n",
        fit_keys
            .iter()
            .map(|k| format!("\"{k}\""))
            .collect::<Vec<_>>()
            .join(", ")
    );
    toml.push_str(extra);
    for (n, _) in &experiments {
        toml.push_str(&format!(
            "\n[[experiment]]\nname = \"rig-{n}\"\ncondition = {n}\ndata = \"rig_{n}.csv\"\n\
             sigma = {{ phi2_rad = 2e-4, p1_pa = 5e4, p2_pa = 5e4 }}\n"
        ));
    }
    CalibrationFile::from_toml_str(&toml, &Params::paper(), &|data| {
        let n: usize = data
            .trim_start_matches("rig_")
            .trim_end_matches(".csv")
            .parse()
            .unwrap();
        let csv = experiments.iter().find(|(m, _)| *m == n).unwrap().1.clone();
        Ok((PathBuf::from(data), csv))
    })
    .unwrap()
}

const FIVE: [&str; 5] = ["beta_e", "C_ip", "K_d", "mu1", "zeta"];

#[test]
fn the_fit_recovers_the_truth_within_its_intervals_and_stops_at_a_minimum() {
    let file = file_for(&FIVE, &[2, 8], 1);
    let f = fit(&Params::paper(), &file, &FitOptions::default()).unwrap();
    let truth = truth();
    let se = f.rel_std_error();
    for (j, id) in f.params.iter().enumerate() {
        let t = truth.get(*id);
        let s = se[j].expect("an identifiable set has a covariance");
        // the estimate's error in θ = ln α against its standard error: |z| < 4 fails
        // with probability 6e-5 for a correct fit (and the start is 5-25% off)
        let z = (f.estimate[j] / t).ln() / s;
        assert!(
            z.abs() < 4.0,
            "{}: estimate {} truth {t} z = {z}",
            id.info().key,
            f.estimate[j]
        );
        assert!(s < 0.1, "{}: relative standard error {s}", id.info().key);
        let start_off = (f.initial[j] / t).ln().abs() / s;
        assert!(
            start_off > 5.0,
            "{}: the start is already at the truth",
            id.info().key
        );
    }
    // the optimum is a minimum: the gradient fell six orders below its start
    assert!(
        f.gradient.1 <= 1e-6 * f.gradient.0,
        "gradient {:e} from {:e}",
        f.gradient.1,
        f.gradient.0
    );
    // with the noise's σ, χ²/dof is near 1 (N = 1800: its sd is √(2/1795) = 0.033)
    assert!(
        (f.reduced_chi2() - 1.0).abs() < 0.15,
        "χ²/dof = {}",
        f.reduced_chi2()
    );
    assert_eq!(f.n_data, 2 * 300 * 3);
    assert_eq!(f.dof, 1800 - 5);
}

#[test]
fn the_sensitivity_fit_agrees_with_a_central_difference_fit() {
    let file = file_for(&FIVE, &[2, 8], 2);
    let exact = fit(&Params::paper(), &file, &FitOptions::default()).unwrap();
    // the differences' solves at 1e-12 (a central difference over h = 1e-5 amplifies the
    // solver's error 10⁵ times; the sensitivity solves underflow their step at a Δ = 0
    // crossing there, and keep the default 1e-10)
    let fd = fit(
        &Params::paper(),
        &file,
        &FitOptions {
            jacobian: JacobianSource::CentralDifference,
            rtol: 1e-12,
            ..FitOptions::default()
        },
    )
    .unwrap();
    let se = exact.rel_std_error();
    for (j, id) in exact.params.iter().enumerate() {
        let d = (exact.estimate[j] / fd.estimate[j]).ln() / se[j].unwrap();
        assert!(
            d.abs() < 1e-3,
            "{}: {} against {} ({d} standard errors)",
            id.info().key,
            exact.estimate[j],
            fd.estimate[j]
        );
    }
    // the covariances agree too (J differs by the difference's truncation only)
    let (a, b) = (exact.covariance.unwrap(), fd.covariance.unwrap());
    for (j, (ra, rb)) in a.iter().zip(&b).enumerate() {
        assert!(
            (ra[j] / rb[j] - 1.0).abs() < 1e-3,
            "{j}: {} {}",
            ra[j],
            rb[j]
        );
    }
}

#[test]
fn a_column_without_sigma_is_weighted_by_its_residual_scale() {
    let mut file = file_for(&FIVE, &[8], 3);
    for s in &mut file.experiments[0].series {
        s.sigma = None;
    }
    let f = fit(&Params::paper(), &file, &FitOptions::default()).unwrap();
    assert!(f.sigma_estimated);
    for w in &f.weights {
        let noise = SIGMA.iter().find(|(o, _)| *o == w.observable).unwrap().1;
        // 300 residuals: the σ estimate's sd is 1/√600 = 4%
        assert!(
            (w.sigma / noise - 1.0).abs() < 0.2,
            "{}: σ {} against the noise's {noise}",
            w.observable.column(),
            w.sigma
        );
    }
}

fn refusal(toml: &str, csv: &str) -> String {
    let csv = csv.to_string();
    CalibrationFile::from_toml_str(toml, &Params::paper(), &|d| {
        Ok((PathBuf::from(d), csv.clone()))
    })
    .unwrap_err()
    .to_string()
}

const ONE: &str =
    "fit = [\"beta_e\"]\n[[experiment]]\nname = \"a\"\ncondition = 2\ndata = \"a.csv\"\n";

#[test]
fn bad_input_is_refused_by_name() {
    let good = "t_s,phi2_rad\n0.001,0.1\n0.002,0.2\n";
    assert!(
        CalibrationFile::from_toml_str(ONE, &Params::paper(), &|d| Ok((
            PathBuf::from(d),
            good.into()
        )))
        .is_ok()
    );
    let cases: [(&str, &str, &str); 10] = [
        (
            ONE,
            "t_s,phi2_deg\n0.001,0.1\n",
            "unknown column `phi2_deg`",
        ),
        (
            ONE,
            "t_s,phi2_rad\n0.002,0.1\n0.001,0.2\n",
            "line 3: t_s = 0.001 comes before",
        ),
        (
            ONE,
            "t_s,phi2_rad\n0.001,0.1\n0.001,0.2\n",
            "line 3: t_s = 0.001 repeats",
        ),
        (
            ONE,
            "t_s,phi2_rad\n0.001,NaN\n",
            "line 2: `phi2_rad` = NaN is not finite",
        ),
        (
            ONE,
            "t_s,phi2_rad\n0.001\n",
            "line 2: has 1 fields, the header 2",
        ),
        (ONE, "t_s,phi2_rad\n", "has a header but no rows"),
        (ONE, "t_s\n0.001\n", "has no measured column"),
        (ONE, "t_s,phi2_rad\n-0.001,0.1\n", "before the step"),
        (
            &ONE.replace("beta_e", "beta"),
            good,
            "unknown key `beta` in `fit`",
        ),
        (
            &format!("{ONE}sigma = {{ phi2_rad = 0 }}\n"),
            good,
            "`experiment[1].sigma.phi2_rad` = 0 is out of range",
        ),
    ];
    for (toml, csv, expected) in cases {
        let e = refusal(toml, csv);
        assert!(e.contains(expected), "expected `{expected}` in: {e}");
    }
    // no experiment
    let e = refusal("fit = [\"beta_e\"]\n", good);
    assert!(e.contains("`experiment` is missing"), "{e}");
    // a σ for a column the data lack
    let e = refusal(&format!("{ONE}sigma = {{ p1_pa = 5e4 }}\n"), good);
    assert!(e.contains("a σ for a column the data file has"), "{e}");
    // times beyond what the model can be solved to
    let e = refusal(ONE, "t_s,phi2_rad\n1e9,0.1\n");
    assert!(e.contains("beyond the horizon"), "{e}");
}

#[test]
fn a_fit_that_cannot_converge_says_so() {
    let file = file_for(&FIVE, &[8], 4);
    let r = fit(
        &Params::paper(),
        &file,
        &FitOptions {
            max_iterations: 1,
            ..FitOptions::default()
        },
    );
    match r {
        Err(hhra::Error::Calibration(CalibrationError::NotConverged { iterations, .. })) => {
            assert_eq!(iterations, 1)
        }
        other => panic!("expected NotConverged, got {other:?}"),
    }
}

#[test]
fn the_ringing_makes_local_minima_and_the_multistart_finds_the_truth() {
    // β_e 15% above the paper's: the 2.6 kHz ringing sampled at 1 kHz aliases, and the fit
    // from the paper's value stops in a minimum that is not the truth's
    let mut truth = Params::paper();
    truth
        .set(ParamId::BetaE, truth.get(ParamId::BetaE) * 1.15)
        .unwrap();
    truth
        .set(ParamId::Kd, truth.get(ParamId::Kd) * 1.05)
        .unwrap();
    let file = file_of(
        &truth,
        &["beta_e", "K_d"],
        &[8],
        5,
        "[bounds]\nbeta_e = { min = 6e8, max = 9e8 }\n",
    );
    let options = FitOptions::default();
    let local = fit(&Params::paper(), &file, &options).unwrap();
    assert!(
        local.reduced_chi2() > 10.0,
        "χ²/dof = {}",
        local.reduced_chi2()
    );
    let w = local.warnings();
    assert!(
        w.iter()
            .any(|w| w.contains("local minimum") && w.contains("does not fit")),
        "{w:?}"
    );
    let m = hhra::calibration::fit_multistart(&Params::paper(), &file, &options, 8, 1).unwrap();
    assert_eq!(m.starts, 8);
    assert_eq!(m.outcomes.len(), 8);
    // the file's start is among those that missed it
    assert!(
        m.outcomes[0]
            .as_ref()
            .is_ok_and(|c| c - m.best.chi2 > 100.0)
    );
    assert!(
        m.reached_best >= 1 && m.reached_best < 8,
        "{}",
        m.reached_best
    );
    let best = &m.best;
    assert!(
        (best.reduced_chi2() - 1.0).abs() < 0.2,
        "χ²/dof = {}",
        best.reduced_chi2()
    );
    assert!(best.warnings().is_empty(), "{:?}", best.warnings());
    for (j, id) in best.params.iter().enumerate() {
        let z = (best.estimate[j] / truth.get(*id)).ln() / best.rel_std_error()[j].unwrap();
        assert!(z.abs() < 4.0, "{}: z = {z}", id.info().key);
    }
}

fn example(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("data/calibration")
        .join(file)
}

#[test]
fn the_example_data_are_the_truths_noisy_response() {
    // data/calibration/rig_N.csv as `hhra calibrate synthesize --params truth.toml
    // --condition N --seed N --sigma phi2_rad=2e-4,p1_pa=5e4,p2_pa=5e4` writes it
    let truth = Params::load(example("truth.toml")).unwrap();
    for n in [2, 5, 8] {
        let e = synthesize(
            "synthetic",
            &truth,
            &Condition::table2(n).unwrap(),
            &times(),
            &SIGMA,
            n as u64,
        )
        .unwrap();
        let committed = std::fs::read_to_string(example(&format!("rig_{n}.csv"))).unwrap();
        assert!(
            e.to_csv() == committed,
            "rig_{n}.csv is not the truth's response"
        );
    }
}

#[test]
fn the_example_calibrates_to_its_truth_through_the_cli() {
    let out = std::env::temp_dir().join(format!("hhra-calibrate-{}", std::process::id()));
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_hhra"))
        .args(["calibrate", "--profiles", "--calibration"])
        .arg(example("example.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let fit = std::fs::read_to_string(out.join("fit.csv")).unwrap();
    let mut lines = fit.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with(
        "param,initial,estimate,std_error,rel_std_error,ci95_lo,ci95_hi,profile_lo,profile_hi"
    ));
    let truth = Params::load(example("truth.toml")).unwrap();
    let mut rows = 0;
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let id = ParamId::from_key(f[0]).unwrap();
        let (lo, hi): (f64, f64) = (f[5].parse().unwrap(), f[6].parse().unwrap());
        let t = truth.get(id);
        assert!(lo < t && t < hi, "{}: truth {t} outside [{lo}, {hi}]", f[0]);
        let (plo, phi): (f64, f64) = (f[7].parse().unwrap(), f[8].parse().unwrap());
        assert!(
            plo < t && t < phi,
            "{}: truth {t} outside the profile's [{plo}, {phi}]",
            f[0]
        );
        let profile = std::fs::read_to_string(out.join(format!("profile_{}.csv", f[0]))).unwrap();
        assert!(profile.starts_with("value,chi2,delta_chi2"));
        assert!(
            profile.lines().count() > 21,
            "{} points",
            profile.lines().count() - 1
        );
        rows += 1;
    }
    assert_eq!(rows, 5);
    for (name, header) in [
        (
            "identifiability.csv",
            "rank,singular_value,relative,param,component",
        ),
        ("collinearity.csv", "params,gamma"),
        ("importance.csv", "param,importance"),
        ("covariance.csv", "param_i,param_j,covariance"),
        ("profiles.csv", "param,estimate,profile_lo,profile_hi"),
        (
            "validation.csv",
            "experiment,column,t_s,measured,predicted,band_lo,band_hi",
        ),
        ("validation_summary.csv", "experiment,column,n,sigma"),
        ("autocorrelation.csv", "experiment,column,lag,acf,band"),
        ("whiteness.csv", "experiment,column,n,lags,outside"),
    ] {
        let text = std::fs::read_to_string(out.join(name)).unwrap();
        assert!(text.starts_with(header), "{name}");
    }
    for figure in [
        "calibration_fit",
        "calibration_residuals",
        "calibration_identifiability",
        "calibration_profiles",
    ] {
        for ext in ["png", "svg"] {
            let path = out.join(format!("{figure}.{ext}"));
            assert!(
                std::fs::metadata(&path).unwrap().len() > 10_000,
                "{}",
                path.display()
            );
        }
    }
    // covariance.csv's diagonal is the square of fit.csv's relative standard error
    let cov = std::fs::read_to_string(out.join("covariance.csv")).unwrap();
    for line in fit.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let rse: f64 = f[4].parse().unwrap();
        let diag: f64 = cov
            .lines()
            .find(|l| l.starts_with(&format!("{0},{0},", f[0])))
            .unwrap()
            .rsplit(',')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!((diag.sqrt() / rse - 1.0).abs() < 1e-12, "{}", f[0]);
    }
    // the validation experiment rig-5 is predicted, every column
    let summary = std::fs::read_to_string(out.join("validation_summary.csv")).unwrap();
    assert_eq!(
        summary.lines().filter(|l| l.starts_with("rig-5,")).count(),
        3
    );
    let fitted = Params::load(out.join("fitted.toml")).unwrap();
    let est: f64 = fit
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .nth(2)
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(fitted.get(ParamId::BetaE), est);
    let _ = std::fs::remove_dir_all(&out);
}

/// Experiments of conditions 2 and 8 of `truth` with the given columns, fitting `fit` from
/// the paper's values within ×/÷ 10.
fn file_with_columns(
    truth: &Params,
    fit: &[ParamId],
    columns: &[(Observable, f64)],
    seed: u64,
) -> CalibrationFile {
    let experiments = [2, 8]
        .iter()
        .map(|&n| {
            synthesize(
                &format!("rig-{n}"),
                truth,
                &Condition::table2(n).unwrap(),
                &times(),
                columns,
                seed + n as u64,
            )
            .unwrap()
        })
        .collect();
    let paper = Params::paper();
    CalibrationFile {
        fit: fit.to_vec(),
        bounds: fit
            .iter()
            .map(|id| (paper.get(*id) / 10.0, paper.get(*id) * 10.0))
            .collect(),
        experiments,
        validation: Vec::new(),
    }
}

/// K_d with K_axv from φ2 and the pressures: only their product enters, so the fit claims
/// no interval and names the product; with the spool position measured they separate.
#[test]
fn a_non_identifiable_pair_claims_no_interval_and_names_the_product() {
    let pair = [ParamId::Kd, ParamId::Kaxv];
    let mut truth = Params::paper();
    truth
        .set(ParamId::Kd, 1.05 * truth.get(ParamId::Kd))
        .unwrap();
    truth
        .set(ParamId::Kaxv, 0.95 * truth.get(ParamId::Kaxv))
        .unwrap();
    let file = file_with_columns(&truth, &pair, &SIGMA, 3);
    let f = fit(&Params::paper(), &file, &FitOptions::default()).unwrap();
    assert_eq!(f.null_directions.len(), 1);
    assert!(f.covariance.is_none());
    assert!(f.wald_interval(0.95).iter().all(Option::is_none));
    assert_eq!(f.collinearity, Some(f64::INFINITY));
    let warnings = f.warnings().join("\n");
    assert!(
        warnings.contains("only K_d·K_axv is determined, not K_d and K_axv apart"),
        "{warnings}"
    );
    // the product is what the data pin down: the truth's, to the noise
    let product = f.estimate[0] * f.estimate[1];
    let want = truth.get(ParamId::Kd) * truth.get(ParamId::Kaxv);
    assert!(
        (product / want - 1.0).abs() < 1e-3,
        "{product} against {want}"
    );
    let dir = tempfile_dir("non-identifiable");
    hhra::calibration::csv::write_fit(&dir, &f, &[]).unwrap();
    let csv = std::fs::read_to_string(dir.join("fit.csv")).unwrap();
    for line in csv.lines().skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        // std_error, rel_std_error, ci95_lo, ci95_hi: empty, never a number
        assert!(cells[3..7].iter().all(|c| c.is_empty()), "{line}");
    }

    let mut columns = SIGMA.to_vec();
    columns.push((Observable::Xv, 1e-6));
    let file = file_with_columns(&truth, &pair, &columns, 3);
    let f = fit(&Params::paper(), &file, &FitOptions::default()).unwrap();
    assert!(f.null_directions.is_empty());
    let gamma = f.collinearity.unwrap();
    assert!(gamma.is_finite() && gamma < 100.0, "γ = {gamma}");
    for ((id, est), se) in pair.iter().zip(&f.estimate).zip(f.std_error()) {
        let t = truth.get(*id);
        assert!(
            (est - t).abs() < 4.0 * se.unwrap(),
            "{id:?}: {est} against {t}"
        );
    }
}

/// The profile likelihood re-optimises the others, so its interval follows χ² itself, not
/// its curvature at the optimum: on the five-parameter fit, whose model is nearly linear in
/// ln α over the intervals, each end lies within 15% of the Wald half-width of the Wald end
/// (C_ip's, the widest, 10% measured); a profile that did not re-optimise would be narrower
/// by 30% (measured when the re-optimisation stopped early).
#[test]
fn the_profiles_close_near_the_wald_intervals_and_pass_through_the_optimum() {
    use hhra::calibration::profile::{ProfileOptions, profiles};
    let file = file_for(&FIVE, &[2, 8], 1);
    let f = fit(&Params::paper(), &file, &FitOptions::default()).unwrap();
    let ps = profiles(&file, &f, &ProfileOptions::default()).unwrap();
    let wald = f.wald_interval(0.95);
    for (j, p) in ps.iter().enumerate() {
        let key = p.param.info().key;
        assert!(p.closes(), "{key}");
        assert_eq!(p.failed(), 0, "{key}");
        assert!(p.lower_minimum.is_none(), "{key}");
        assert!(p.points.len() >= 21, "{key}: {} points", p.points.len());
        let (wlo, whi) = wald[j].unwrap();
        let (plo, phi) = (p.interval.0.unwrap(), p.interval.1.unwrap());
        let half = (whi / wlo).ln() / 2.0;
        for (w, q) in [(wlo, plo), (whi, phi)] {
            let off = (q / w).ln().abs() / half;
            assert!(
                off < 0.15,
                "{key}: profile end {q:e} against Wald's {w:e} ({off:.3})"
            );
        }
        // the profile's least Δχ² is at the estimate
        let min = p
            .points
            .iter()
            .filter_map(|q| q.chi2.as_ref().ok())
            .fold(f64::INFINITY, |m, c| m.min(*c));
        assert!(min > p.chi2_min - 1e-3, "{key}: {min} below {}", p.chi2_min);
    }
}

/// K_d with K_axv from φ2 and the pressures: the profile of K_d is flat (K_axv makes up
/// for it) and closes on neither side.
#[test]
fn the_profile_of_a_non_identifiable_parameter_is_flat_and_does_not_close() {
    use hhra::calibration::profile::{ProfileOptions, profile};
    let pair = [ParamId::Kd, ParamId::Kaxv];
    let mut truth = Params::paper();
    truth
        .set(ParamId::Kd, 1.05 * truth.get(ParamId::Kd))
        .unwrap();
    let mut file = file_with_columns(&truth, &pair, &SIGMA, 3);
    // room for K_axv to make up for K_d anywhere in K_d's bounds
    let k = Params::paper().get(ParamId::Kaxv);
    file.bounds[1] = (k / 100.0, k * 100.0);
    let f = fit(&Params::paper(), &file, &FitOptions::default()).unwrap();
    let p = profile(&file, &f, 0, &ProfileOptions::default()).unwrap();
    assert_eq!(p.interval, (None, None));
    assert!(!p.closes());
    // from one bound of K_d to the other
    let (lo, hi) = f.bounds[0];
    assert!((p.points[0].value / lo - 1.0).abs() < 1e-9);
    assert!((p.points.last().unwrap().value / hi - 1.0).abs() < 1e-9);
    for q in &p.points {
        let d = q.chi2.as_ref().unwrap() - p.chi2_min;
        assert!(d.abs() < 1e-2, "Δχ² = {d} at K_d = {}", q.value);
    }
}

/// The calibrated model predicts a response it was not fitted to (condition 5) within the
/// noise: each column's normalised residual RMS is 1 within 5 of its standard deviations
/// √(1/2n); and the first-order band σ_pred = √(gᵀCg) is the spread of re-simulations with
/// the parameters drawn from N(θ̂, C) (400 draws: the spread's sampling error is 3.5%).
#[test]
fn the_validation_is_predicted_within_the_noise_and_its_band_is_the_parameters_spread() {
    use hhra::calibration::validation::validate;
    use hhra::model::{Model, OrificeLaw};
    use hhra::solver::{Method, SolveOptions, solve};
    let file = file_for(&FIVE, &[2, 8], 1);
    let f = fit(&Params::paper(), &file, &FitOptions::default()).unwrap();
    let condition = Condition::table2(5).unwrap();
    let held_out = synthesize("rig-5", &truth(), &condition, &times(), &SIGMA, 5).unwrap();
    let v = validate(&f, std::slice::from_ref(&held_out), &FitOptions::default()).unwrap();
    let n = times().len() as f64;
    for c in &v[0].columns {
        let z = c.normalized_rms().unwrap();
        assert!(
            (z - 1.0).abs() < 5.0 * (0.5 / n).sqrt(),
            "{:?}: {z}",
            c.observable
        );
    }
    // the spread of re-simulations over the covariance
    let cov = f.interval_covariance().unwrap();
    let p = f.params.len();
    let l = nalgebra::DMatrix::from_fn(p, p, |i, j| cov[i][j])
        .cholesky()
        .unwrap()
        .l();
    let mut t = vec![0.0];
    t.extend(times());
    let draws = 400;
    let runs: Vec<Vec<f64>> = (0..draws)
        .map(|d| {
            let z = nalgebra::DVector::from_fn(p, |i, _| {
                hhra::stats::normal_quantile(hhra::sampling::uniform(11, d, i as u64))
            });
            let step = &l * z;
            let mut q = f.fitted.clone();
            for (j, id) in f.params.iter().enumerate() {
                q.set(*id, f.estimate[j] * step[j].exp()).unwrap();
            }
            let m = Model::new(&q, &condition, OrificeLaw::SignedRoot).unwrap();
            solve(
                &m,
                &m.initial_state(),
                &t,
                Method::Dop853,
                &SolveOptions::with_rtol(1e-10),
            )
            .unwrap()
            .y
        })
        .collect();
    for c in &v[0].columns {
        let sp = c.sigma_pred.as_ref().unwrap();
        let state = c.observable.state();
        let mut ratios = Vec::new();
        for k in (0..sp.len()).step_by(10) {
            let values: Vec<f64> = runs.iter().map(|y| y[(k + 1) * 6 + state]).collect();
            let mean = values.iter().sum::<f64>() / draws as f64;
            let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (draws - 1) as f64)
                .sqrt();
            if sp[k] > 0.0 {
                ratios.push(sd / sp[k]);
            }
        }
        ratios.sort_by(f64::total_cmp);
        let median = ratios[ratios.len() / 2];
        eprintln!(
            "{:?}: median {median}, range {} … {}",
            c.observable,
            ratios[0],
            ratios[ratios.len() - 1]
        );
        assert!(
            (median - 1.0).abs() < 0.1,
            "{:?}: median ratio {median}",
            c.observable
        );
    }
}

/// A model that does not fit: ζ, μ1 and C_ip held at the paper's values where the rig's
/// differ (0.9×, 1.2×, 0.6×), β_e and K_d fitted. The validation's normalised residual RMS
/// of φ2 is far above 1 (54 measured), and the fit's φ2 residuals fail the Ljung–Box test.
#[test]
fn a_wrong_model_fails_its_validation() {
    use hhra::calibration::validation::validate;
    let file = file_for(&["beta_e", "K_d"], &[2, 8], 1);
    let f = fit(&Params::paper(), &file, &FitOptions::default()).unwrap();
    let condition = Condition::table2(5).unwrap();
    let held_out = synthesize("rig-5", &truth(), &condition, &times(), &SIGMA, 5).unwrap();
    let v = validate(&f, std::slice::from_ref(&held_out), &FitOptions::default()).unwrap();
    let z = v[0].columns[0].normalized_rms().unwrap();
    assert!(z > 3.0, "normalised RMS of φ2: {z}");
    // and what the fit leaves over is not noise
    let w = hhra::calibration::diagnostics::fit_whiteness(&f);
    let phi2 = w.iter().filter(|c| c.observable == Observable::Phi2);
    assert!(phi2.clone().count() == 2 && phi2.clone().all(|c| !c.white()));
}

/// The binomial (n, p) quantile: the least k with P(X ≤ k) ≥ q, summed from the pmf.
fn binomial_quantile(n: u64, p: f64, q: f64) -> u64 {
    let mut cdf = 0.0;
    let mut ln_choose = 0.0_f64; // ln C(n, k)
    for k in 0..=n {
        if k > 0 {
            ln_choose += ((n - k + 1) as f64).ln() - (k as f64).ln();
        }
        cdf += (ln_choose + k as f64 * p.ln() + (n - k) as f64 * (1.0 - p).ln()).exp();
        if cdf >= q {
            return k;
        }
    }
    n
}

/// Over 400 noise seeds (the data of conditions 2 and 8 re-drawn, the fit started at the
/// truth): each parameter's Wald 95% interval holds the truth a number of times inside the
/// binomial 99% range of 95% of 400 (368 to 390), and the spread of the estimates (the
/// standard deviation of ln α̂ over the seeds) is the mean standard error √C_jj within 10%
/// (the spread's own sampling error is 3.5%). Measured: 381-389 covered, spread/se
/// 0.92-1.01 (seeds 1000-1399); 377-388 and 0.94-1.02 with seeds 7000-7399.
#[test]
fn the_wald_intervals_cover_the_truth_and_the_covariance_is_the_spread_over_seeds() {
    use rayon::prelude::*;
    let seeds = 400_u64;
    let fits: Vec<_> = (0..seeds)
        .into_par_iter()
        .map(|seed| {
            let file = file_for(&FIVE, &[2, 8], 1000 + seed);
            fit(&truth(), &file, &FitOptions::default()).unwrap()
        })
        .collect();
    let (lo, hi) = (
        binomial_quantile(seeds, 0.95, 0.005),
        binomial_quantile(seeds, 0.95, 0.995),
    );
    let t = truth();
    // the noise is what σ says: χ²/dof averages 1 within 5 of its standard errors
    let dof = fits[0].dof as f64;
    let mean_chi2 = fits.iter().map(|f| f.reduced_chi2()).sum::<f64>() / seeds as f64;
    assert!((mean_chi2 - 1.0).abs() < 5.0 * (2.0 / dof).sqrt() / (seeds as f64).sqrt());
    for (j, id) in fits[0].params.iter().enumerate() {
        let covered = fits
            .iter()
            .filter(|f| {
                let (a, b) = f.wald_interval(0.95)[j].unwrap();
                a < t.get(*id) && t.get(*id) < b
            })
            .count() as u64;
        let ln: Vec<f64> = fits.iter().map(|f| f.estimate[j].ln()).collect();
        let mean = ln.iter().sum::<f64>() / seeds as f64;
        let spread =
            (ln.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (seeds - 1) as f64).sqrt();
        let se = fits
            .iter()
            .map(|f| f.rel_std_error()[j].unwrap())
            .sum::<f64>()
            / seeds as f64;
        eprintln!(
            "{}: covered {covered} of {seeds} (99% range {lo}..={hi}); spread {spread:.4e}, \
             standard error {se:.4e}, ratio {:.3}",
            id.info().key,
            spread / se
        );
        assert!((lo..=hi).contains(&covered), "{id:?}: {covered}");
        assert!((spread / se - 1.0).abs() < 0.1, "{id:?}: {}", spread / se);
    }
}

fn tempfile_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hhra-calibration-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}
