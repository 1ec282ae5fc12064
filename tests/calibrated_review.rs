//! The review with a calibration (`[calibration] from`): the calibrated parameters at their
//! estimates, their uncertainty the joint normal of ln α with the fit's covariance, a
//! tolerance on a calibrated parameter added on top, independently.
//!
//! The references are independent of the library's whitened coordinates: the first-order σ
//! is √(gᵀΣg) with Σ = D C D + diag(σ_tol²) written out here and g from central differences
//! of re-simulated responses; the Monte Carlo draws' covariance is compared with C within
//! its sampling error; the z-Hessian with finite differences of a function written here.

use std::path::{Path, PathBuf};

use hhra::ReviewFile;
use hhra::calibrated::Calibrated;
use hhra::condition::Condition;
use hhra::model::{Model, OrificeLaw};
use hhra::params::{ParamId, Params};
use hhra::review::{METRIC_DT, Metric, metric_grid, metrics_of, monte_carlo};
use hhra::sensitivity::SensitivityOptions;
use hhra::solver::{SolveOptions, solve};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hhra-calibrated-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The block of the tests: four parameters with their estimates (the paper's values moved)
/// and a covariance of ln α with strong correlations, σ(ln α) of 2-8%.
fn block() -> (Vec<ParamId>, Vec<f64>, Vec<Vec<f64>>) {
    use ParamId::*;
    let params = vec![BetaE, Cip, Kd, Kaxv];
    let p = Params::paper();
    let estimate: Vec<f64> = params
        .iter()
        .zip([1.05, 0.7, 1.2, 0.98])
        .map(|(id, f)| f * p.get(*id))
        .collect();
    // K_d and K_axv enter mostly as their product: their correlation moves every σ
    let sd = [0.04, 0.08, 0.03, 0.02];
    let rho = [
        [1.0, -0.8, 0.3, 0.0],
        [-0.8, 1.0, -0.2, 0.1],
        [0.3, -0.2, 1.0, -0.7],
        [0.0, 0.1, -0.7, 1.0],
    ];
    let c = (0..4)
        .map(|i| (0..4).map(|j| rho[i][j] * sd[i] * sd[j]).collect())
        .collect();
    (params, estimate, c)
}

/// Writes a `hhra calibrate`-like directory: `fit.csv` and `covariance.csv`.
fn write_dir(d: &Path, params: &[ParamId], estimate: &[f64], c: &[Vec<f64>]) {
    let mut fit = String::from("param,initial,estimate,std_error\n");
    for (id, e) in params.iter().zip(estimate) {
        fit += &format!("{},{e:e},{e:e},\n", id.info().key);
    }
    std::fs::write(d.join("fit.csv"), fit).unwrap();
    let mut cov = String::from("param_i,param_j,covariance\n");
    for (i, a) in params.iter().enumerate() {
        for (j, b) in params.iter().enumerate() {
            cov += &format!("{},{},{:e}\n", a.info().key, b.info().key, c[i][j]);
        }
    }
    std::fs::write(d.join("covariance.csv"), cov).unwrap();
}

/// A review file drawing from `from`, with tolerances on S1 (uniform) and on K_axv (normal,
/// on top of its calibration).
fn review_text(from: &Path, samples: usize) -> String {
    format!(
        "[calibration]\nfrom = {:?}\n\n[tolerances]\nS1 = \"0.2%\"\nK_axv = {{ tol = \"3%\", dist = \"normal\" }}\n\n[monte-carlo]\nsamples = {samples}\n",
        from.display().to_string()
    )
}

fn review(name: &str, samples: usize) -> (ReviewFile, PathBuf) {
    let (params, estimate, c) = block();
    let d = dir(name);
    write_dir(&d, &params, &estimate, &c);
    let r = ReviewFile::from_toml_str(&review_text(&d, samples), &Params::paper()).unwrap();
    (r, d)
}

/// Σ of the varied parameters in SI units, written out: D C D on the block (the delta
/// method's covariance of α = α̂ exp(w)) plus each tolerance's σ² on the diagonal.
fn joint_covariance(r: &ReviewFile, over: &[ParamId]) -> Vec<Vec<f64>> {
    let (params, estimate, c) = block();
    let sigma = r.spread.sigma_si();
    over.iter()
        .map(|a| {
            over.iter()
                .map(|b| {
                    let mut v = if a == b {
                        sigma[a.index()].powi(2)
                    } else {
                        0.0
                    };
                    if let (Some(i), Some(j)) = (
                        params.iter().position(|p| p == a),
                        params.iter().position(|p| p == b),
                    ) {
                        // none of the block is an angle: file units are SI
                        v += estimate[i] * c[i][j] * estimate[j];
                    }
                    v
                })
                .collect()
        })
        .collect()
}

/// The metrics and φ2(50 ms) of the design `p` under condition 2, solved at rtol 1e-10.
fn outputs(p: &Params, c: &Condition) -> Vec<f64> {
    let m = Model::new(p, c, OrificeLaw::SignedRoot).unwrap();
    let mut grid = metric_grid(c, METRIC_DT);
    let k50 = grid.iter().position(|t| (t - 0.05).abs() < 1e-12).unwrap();
    grid[k50] = 0.05;
    let sol = solve(
        &m,
        &m.initial_state(),
        &grid,
        hhra::solver::Method::Dop853,
        &SolveOptions::with_rtol(1e-10),
    )
    .unwrap();
    let metrics = metrics_of(&m, c, &sol);
    vec![
        metrics[Metric::RiseTime.index()].value,
        metrics[Metric::SettlingTime.index()].value,
        sol.component(0)[k50],
    ]
}

/// ∂(outputs)/∂α for each parameter of `over` at `p`, by central differences of
/// re-simulated responses (relative step 1e-4): one row per parameter.
fn central_gradients(p: &Params, over: &[ParamId], c: &Condition) -> Vec<Vec<f64>> {
    over.iter()
        .map(|id| {
            let h = 1e-4 * p.get(*id);
            let at = |s: f64| {
                let mut q = p.clone();
                q.set(*id, p.get(*id) + s * h).unwrap();
                outputs(&q, c)
            };
            let (up, down) = (at(1.0), at(-1.0));
            up.iter()
                .zip(&down)
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect()
        })
        .collect()
}

/// First order: σ of each metric and of φ2(t) is √(gᵀΣg), g by central differences of
/// re-simulated responses (relative step 1e-4) and Σ the joint covariance written out.
#[test]
fn first_order_sigma_is_the_quadratic_form_of_the_joint_covariance() {
    let (r, d) = review("first", 100);
    let paper = Params::paper();
    let design = r.spread.nominal(&paper);
    // the estimates are the nominal values
    let (params, estimate, _) = block();
    for (id, e) in params.iter().zip(&estimate) {
        assert_eq!(design.get(*id), *e);
    }
    let options = SensitivityOptions::default();
    let c = r.spread.condition(2).unwrap();
    let cr = r
        .step_review(&paper, OrificeLaw::SignedRoot, &options)
        .under(&c, &|| {})
        .unwrap();
    let over = r.spread.varied();
    assert_eq!(over, cr.sensitivities.params);
    assert_eq!(over.len(), 5, "S1, beta_e, C_ip, K_d, K_axv: {over:?}");
    let sigma_mat = joint_covariance(&r, &over);
    let g = central_gradients(&design, &over, &c);
    let k50 = cr
        .bands
        .t
        .iter()
        .position(|t| (t - 0.05).abs() < 1e-9)
        .unwrap();
    let ours = [
        cr.metric(Metric::RiseTime).sigma_first,
        cr.metric(Metric::SettlingTime).sigma_first,
        cr.bands.phi2_sigma[k50],
    ];
    for (o, name) in ["rise time", "settling time", "φ2(50 ms)"]
        .iter()
        .enumerate()
    {
        let mut var = 0.0;
        for i in 0..over.len() {
            for j in 0..over.len() {
                var += g[i][o] * sigma_mat[i][j] * g[j][o];
            }
        }
        let want = var.sqrt();
        assert!(
            (ours[o] / want - 1.0).abs() < 1e-3,
            "{name}: σ {} against √(gᵀΣg) = {want}",
            ours[o]
        );
    }
    // the correlations matter here: the same Σ without its off-diagonal terms is off by
    // more than the bar, so the test can tell a block drawn as independent
    let without: Vec<f64> = (0..3)
        .map(|o| {
            let var: f64 = (0..over.len())
                .map(|i| g[i][o].powi(2) * sigma_mat[i][i])
                .sum();
            var.sqrt() / ours[o] - 1.0
        })
        .collect();
    assert!(
        without.iter().any(|d| d.abs() > 1e-2),
        "without the correlations σ moves by {without:?} only"
    );
    // the shares: the tolerances' and the block's add up to the whole
    let i = Metric::RiseTime.index();
    let total: f64 = cr.bands.share[i].iter().sum::<f64>() + cr.bands.calibration_share[i];
    assert!((total - 1.0).abs() < 1e-12, "{total}");
    assert!(cr.bands.calibration_share[i] > 0.0);
    let _ = std::fs::remove_dir_all(d);
}

/// Monte Carlo: over 10⁴ draws, ln α of the block has the fit's covariance (each entry
/// within 4.5 of its standard errors, √((C_ii C_jj + C_ij²)/N)) and mean ln α̂; K_axv's
/// tolerance adds its variance on top, independent of the block.
#[test]
fn the_draws_have_the_calibrated_covariance() {
    let (r, d) = review("draws", 100);
    let (params, estimate, c) = block();
    let paper = Params::paper();
    let n = 10_000;
    let draws: Vec<Params> = (0..n as u64)
        .map(|s| monte_carlo::draw(&paper, &r.spread, s))
        .collect();
    let b = params.len();
    let kaxv = params.iter().position(|p| *p == ParamId::Kaxv).unwrap();
    let ln: Vec<Vec<f64>> = draws
        .iter()
        .map(|p| params.iter().map(|id| p.get(*id).ln()).collect())
        .collect();
    let mean: Vec<f64> = (0..b)
        .map(|i| ln.iter().map(|x| x[i]).sum::<f64>() / n as f64)
        .collect();
    for i in 0..b {
        if i == kaxv {
            continue;
        }
        let se = (c[i][i] / n as f64).sqrt();
        assert!(
            (mean[i] - estimate[i].ln()).abs() < 4.5 * se,
            "{:?}: mean ln α {} against {}",
            params[i],
            mean[i],
            estimate[i].ln()
        );
        for j in 0..b {
            if j == kaxv {
                continue;
            }
            let cov = ln
                .iter()
                .map(|x| (x[i] - mean[i]) * (x[j] - mean[j]))
                .sum::<f64>()
                / (n - 1) as f64;
            let se = ((c[i][i] * c[j][j] + c[i][j].powi(2)) / n as f64).sqrt();
            assert!(
                (cov - c[i][j]).abs() < 4.5 * se,
                "({:?}, {:?}): {cov:e} against {:e} ± {se:e}",
                params[i],
                params[j],
                c[i][j]
            );
        }
    }
    // K_axv = α̂ exp(w) + x: Var = α̂² e^{C}(e^{C} − 1) + σ_tol² (w and x independent), the
    // tolerance's σ 1% of the estimate (3% at 3σ)
    let values: Vec<f64> = draws.iter().map(|p| p.get(ParamId::Kaxv)).collect();
    let m = values.iter().sum::<f64>() / n as f64;
    let var = values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    let ckk = c[kaxv][kaxv];
    let want = estimate[kaxv].powi(2) * (ckk.exp() * (ckk.exp() - 1.0) + 0.01f64.powi(2));
    let se = want * (2.0 / n as f64).sqrt();
    assert!(
        (var - want).abs() < 4.5 * se,
        "K_axv: variance {var:e} against {want:e} ± {se:e}"
    );
    // the draws are a function of the seed and the index only
    assert_eq!(monte_carlo::draw(&paper, &r.spread, 17), draws[17]);
    let _ = std::fs::remove_dir_all(d);
}

/// The z-Hessian of the block: against central differences of f(α(z)) for a function
/// written here, with its gradient and Hessian written by hand.
#[test]
fn the_whitened_hessian_carries_the_exp_maps_curvature() {
    let (params, estimate, c) = block();
    let cal = Calibrated::new("test".into(), params.clone(), estimate.clone(), c).unwrap();
    // over = [S1, the block's four]: f = a·α + ½ αᵀ Q α on the scaled α_j/α̂_j
    let over = [ParamId::S1, params[0], params[1], params[2], params[3]];
    let mut alpha = Params::paper();
    for (id, e) in params.iter().zip(&estimate) {
        alpha.set(*id, *e).unwrap();
    }
    let a_si = alpha.alpha_si();
    let scale: Vec<f64> = over.iter().map(|id| a_si[id.index()]).collect();
    let lin = [0.3, -1.2, 0.7, 2.0, -0.4];
    let quad = [
        [0.5, 0.1, 0.0, -0.2, 0.3],
        [0.1, 1.5, -0.4, 0.2, 0.0],
        [0.0, -0.4, 0.8, 0.1, 0.2],
        [-0.2, 0.2, 0.1, 2.2, -0.6],
        [0.3, 0.0, 0.2, -0.6, 0.9],
    ];
    let f = |x: &[f64]| {
        let u: Vec<f64> = (0..5).map(|i| x[i] / scale[i] - 1.0).collect();
        let mut v = 0.0;
        for i in 0..5 {
            v += lin[i] * u[i];
            for j in 0..5 {
                v += 0.5 * u[i] * quad[i][j] * u[j];
            }
        }
        v
    };
    // at the estimates u = 0: g_i = lin_i/s_i, H_ij = Q_ij/(s_i s_j)
    let g = |i: usize| lin[i] / scale[i];
    let h = |i: usize, j: usize| quad[i][j] / (scale[i] * scale[j]);
    let block = cal.block(&over, &a_si);
    let hz = block.hessian(5, g, h);
    // f in (x_S1, z): α_b = α̂_b exp((Lz)_b), S1 = its value + x
    let l = &cal.cholesky;
    let at = |x: f64, z: &[f64]| {
        let mut v = vec![scale[0] + x];
        for b in 0..4 {
            let w: f64 = (0..4).map(|k| l[b][k] * z[k]).sum();
            v.push(scale[b + 1] * w.exp());
        }
        f(&v)
    };
    // coordinates: 0..5 the listed parameters' offsets (the block's four have no tolerance
    // here, so only S1's is a coordinate of f), then z_0..z_3
    let coordinate = |i: usize, e: f64, x: &mut f64, z: &mut [f64]| {
        if i == 0 {
            *x += e * scale[0];
        } else if i >= 5 {
            z[i - 5] += e;
        }
    };
    let eps = 1e-3;
    for i in (0..9).filter(|i| *i == 0 || *i >= 5) {
        for j in (0..9).filter(|j| *j == 0 || *j >= 5) {
            let mut v = 0.0;
            for (si, sj, w) in [
                (1.0, 1.0, 1.0),
                (1.0, -1.0, -1.0),
                (-1.0, 1.0, -1.0),
                (-1.0, -1.0, 1.0),
            ] {
                let (mut x, mut z) = (0.0, vec![0.0; 4]);
                coordinate(i, si * eps, &mut x, &mut z);
                coordinate(j, sj * eps, &mut x, &mut z);
                v += w * at(x, &z);
            }
            // S1's coordinate was stepped by eps·s_0: undo that scale
            let unit = |k: usize| if k == 0 { scale[0] } else { 1.0 };
            let fd = v / (4.0 * eps * eps * unit(i) * unit(j));
            let ours = hz[i][j];
            let mag = hz[i][i].abs().sqrt() * hz[j][j].abs().sqrt();
            assert!(
                (ours - fd).abs() < 1e-5 * mag.max(1e-300) + 1e-9 * fd.abs(),
                "H[{i}][{j}]: {ours:e} against {fd:e}"
            );
        }
    }
    // and the gradient in z: ∂f/∂z_k = Σ_b α̂_b L_bk g_b
    let gz = block.gradient(g);
    for k in 0..4 {
        let mut z = vec![0.0; 4];
        z[k] = eps;
        let up = at(0.0, &z);
        z[k] = -eps;
        let fd = (up - at(0.0, &z)) / (2.0 * eps);
        assert!(
            (gz[k] - fd).abs() < 1e-6 * fd.abs().max(1e-3),
            "g_z[{k}]: {} against {fd}",
            gz[k]
        );
    }
}

/// Second order and Monte Carlo agree on a wide calibration (no tolerances): the mean and
/// σ of the rise time and of φ2(50 ms), second order against 4000 samples (their 95%
/// intervals, widened by half). The settling time is left out: it jumps where the response
/// enters its band at another swing, and no Taylor polynomial follows that (the review's
/// `trust` says so).
#[test]
fn second_order_agrees_with_the_calibrated_monte_carlo() {
    let (params, estimate, c) = block();
    // four times the block's spread: curvature shows
    let wide: Vec<Vec<f64>> = c
        .iter()
        .map(|r| r.iter().map(|v| 16.0 * v).collect())
        .collect();
    let d = dir("second");
    write_dir(&d, &params, &estimate, &wide);
    let text = format!(
        "[calibration]\nfrom = {:?}\n\n[monte-carlo]\nsamples = 4000\n",
        d.display().to_string()
    );
    let r = ReviewFile::from_toml_str(&text, &Params::paper()).unwrap();
    let options = SensitivityOptions::default();
    let cr = r
        .step_review(&Params::paper(), OrificeLaw::SignedRoot, &options)
        .condition(2, &|| {})
        .unwrap();
    assert!(cr.failed.is_empty(), "{:?}", cr.failed);
    let widen = |(lo, hi): (f64, f64)| (lo - 0.5 * (hi - lo), hi + 0.5 * (hi - lo));
    let k50 = cr
        .bands
        .t
        .iter()
        .position(|t| (t - 0.05).abs() < 1e-9)
        .unwrap();
    let second = cr.second.as_ref().unwrap();
    let m = cr.metric(Metric::RiseTime);
    let checks = [
        ("rise time", m.mean_second, m.sigma_second, &m.mc),
        (
            "φ2(50 ms)",
            second.mean[k50],
            second.sigma[k50],
            &cr.mc_phi2[k50],
        ),
    ];
    for (name, mean, sigma, mc) in checks {
        let (mlo, mhi) = widen(mc.mean_interval());
        let (slo, shi) = widen(mc.sigma_interval());
        assert!(
            (mlo..=mhi).contains(&mean),
            "{name}: second-order mean {mean} against Monte Carlo's [{mlo}, {mhi}]"
        );
        assert!(
            (slo..=shi).contains(&sigma),
            "{name}: second-order σ {sigma} against Monte Carlo's [{slo}, {shi}]"
        );
    }
    // the nominal is off Monte Carlo's mean by more than its interval: first order alone
    // would not do, so the second-order shift is tested, not only its σ
    let (mlo, mhi) = m.mc.mean_interval();
    assert!(
        !(mlo..=mhi).contains(&m.nominal),
        "rise time: the nominal {} is inside Monte Carlo's [{mlo}, {mhi}]",
        m.nominal
    );
    let _ = std::fs::remove_dir_all(d);
}

fn refusal(d: &Path) -> String {
    let text = format!("[calibration]\nfrom = {:?}\n", d.display().to_string());
    ReviewFile::from_toml_str(&text, &Params::paper())
        .unwrap_err()
        .to_string()
}

/// Each bad directory is refused by name: the directory, the file, the line, and what to do.
#[test]
fn a_bad_calibration_directory_is_refused_by_name() {
    let (params, estimate, c) = block();
    let missing = std::env::temp_dir().join("hhra-calibrated-no-such-dir");
    let e = refusal(&missing);
    assert!(
        e.contains("is not a directory") && e.contains("hhra calibrate"),
        "{e}"
    );

    let d = dir("bad");
    std::fs::write(d.join("fit.csv"), "param,estimate\nbeta_e,6.85e8\n").unwrap();
    let e = refusal(&d);
    assert!(
        e.contains("covariance.csv") && e.contains("cannot be read"),
        "{e}"
    );

    // not symmetric
    let mut asym = c.clone();
    asym[0][1] *= 1.5;
    write_dir(&d, &params, &estimate, &asym);
    let e = refusal(&d);
    assert!(
        e.contains("not symmetric") && e.contains("beta_e") && e.contains("C_ip"),
        "{e}"
    );

    // not positive definite
    let mut indef = c.clone();
    indef[0][1] = 1.5 * (c[0][0] * c[1][1]).sqrt();
    indef[1][0] = indef[0][1];
    write_dir(&d, &params, &estimate, &indef);
    assert!(
        refusal(&d).contains("not positive definite"),
        "{}",
        refusal(&d)
    );

    // a parameter of the covariance that fit.csv does not estimate
    write_dir(&d, &params, &estimate, &c);
    let cov = std::fs::read_to_string(d.join("covariance.csv")).unwrap();
    std::fs::write(
        d.join("covariance.csv"),
        cov.replacen("K_d,K_d", "mu2,K_d", 1),
    )
    .unwrap();
    let e = refusal(&d);
    assert!(
        e.contains("`mu2` is not a parameter fit.csv estimates") && e.contains("line"),
        "{e}"
    );

    // an unknown key and an estimate that is not physical
    write_dir(&d, &params, &estimate, &c);
    let fit = std::fs::read_to_string(d.join("fit.csv")).unwrap();
    std::fs::write(d.join("fit.csv"), fit.replacen("beta_e", "beta", 1)).unwrap();
    let e = refusal(&d);
    assert!(
        e.contains("`beta` is not a parameter") && e.contains("fit.csv, line 2"),
        "{e}"
    );
    let mut neg = estimate.clone();
    neg[1] = -1e-14;
    write_dir(&d, &params, &neg, &c);
    let e = refusal(&d);
    assert!(
        e.contains("not a physical design") && e.contains("C_ip"),
        "{e}"
    );

    // the section itself
    let e = ReviewFile::from_toml_str("[calibration]\nform = \"x\"\n", &Params::paper())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("unknown key `form`") && e.contains("from"),
        "{e}"
    );
    let e = ReviewFile::from_toml_str("[calibration]\nfrom = 3\n", &Params::paper())
        .unwrap_err()
        .to_string();
    assert!(e.contains("`from` must be a string"), "{e}");
    let _ = std::fs::remove_dir_all(d);
}

/// The global analysis with a calibration: the block is one factor, drawn through its
/// whitened coordinates (never its parameters as if independent).
///
/// - The design's points: over the A rows, ln α of the block's parameters has the mean
///   ln α̂ and the covariance C (each entry within 4.5 of its standard errors); the block's
///   matrix A_B takes the block's parameters from B and the tolerances from A.
/// - The block's closed index S of rise time and of φ2(50 ms) against the first-order
///   share g_bᵀ Σ_b g_b / gᵀ Σ g from central differences and Σ written out (the response
///   is near linear over σ of 2-8%), within its bootstrap interval widened by 0.02; the
///   same share with the block's correlations dropped is outside that, so the test tells
///   a block drawn as independent apart. Over the partition (S1, K_axv, the block)
///   Σ S1 ≤ 1 ≤ Σ S_T within 0.02, and Σ S1 = 1 within 0.02 through the rise (to 120 ms).
/// - Two shards merged through their files are bitwise the single run.
#[test]
fn the_global_analysis_takes_the_calibrated_block_as_one_factor() {
    use hhra::global::{Raw, Shard, analyse};
    let (mut r, d) = review("global", 100);
    r.global.set_samples(1024).unwrap();
    r.global.set_dgsm_samples(8).unwrap();
    let paper = Params::paper();
    let options = SensitivityOptions::default();
    let plan = r.global_plan(&paper, 2, OrificeLaw::SignedRoot, &options);
    let design = plan.design();
    let factors: Vec<String> = plan.factors().iter().map(|f| f.name()).collect();
    assert_eq!(
        factors,
        ["S1", "K_axv", "calibrated:beta_e+C_ip+K_d+K_axv"],
        "{factors:?}"
    );
    // S1, K_axv alone, the block's four coordinates as one group: N (2 + 1 + 2) rows
    assert_eq!((design.inputs, design.individual), (6, 2));
    assert_eq!(design.rows(), 1024 * 5);
    let (params, estimate, c) = block();
    let slots = design.slots();
    let ln_block = |p: &Params| -> Vec<f64> { params.iter().map(|id| p.get(*id).ln()).collect() };
    // β_e, C_ip, K_d carry no tolerance: their ln α is the block's alone
    let rows: Vec<Vec<f64>> = (0..design.base)
        .map(|j| ln_block(&plan.row_params(&design, j * slots)))
        .collect();
    let n = rows.len() as f64;
    for i in 0..3 {
        let mean = rows.iter().map(|w| w[i]).sum::<f64>() / n;
        assert!(
            (mean - estimate[i].ln()).abs() < 4.5 * (c[i][i] / n).sqrt(),
            "{:?}: mean ln α {mean} against ln α̂ {}",
            params[i],
            estimate[i].ln()
        );
    }
    for i in 0..3 {
        for j in 0..3 {
            let (mi, mj) = (estimate[i].ln(), estimate[j].ln());
            let cov = rows.iter().map(|w| (w[i] - mi) * (w[j] - mj)).sum::<f64>() / n;
            let se = ((c[i][i] * c[j][j] + c[i][j].powi(2)) / n).sqrt();
            assert!(
                (cov - c[i][j]).abs() < 4.5 * se,
                "({:?}, {:?}): covariance {cov:e} against {:e} (se {se:e})",
                params[i],
                params[j],
                c[i][j]
            );
        }
    }
    // the block's matrix: S1 and K_axv's offset from A, the block from B
    let j = 7;
    let (a, ab, b) = (
        plan.row_params(&design, j * slots),
        plan.row_params(&design, j * slots + 3),
        plan.row_params(&design, j * slots + slots - 1),
    );
    assert_eq!(ab.get(ParamId::S1), a.get(ParamId::S1));
    for id in [ParamId::BetaE, ParamId::Cip, ParamId::Kd] {
        assert_eq!(ab.get(id), b.get(id), "{id:?}");
        assert_ne!(ab.get(id), a.get(id), "{id:?}");
    }

    // the indices against the first-order shares of the joint covariance
    let result = analyse(&plan.compute(Shard::WHOLE, &|| {}).unwrap()).unwrap();
    assert_eq!(result.failed, (0, 0));
    let at = result.calibrated().expect("the block is a factor");
    assert_eq!(at, 2);
    let nominal = r.spread.nominal(&paper);
    let cond = r.spread.condition(2).unwrap();
    let over = r.spread.varied();
    let g = central_gradients(&nominal, &over, &cond);
    let sigma = r.spread.sigma_si();
    // the block's part of gᵀΣg, with its correlations or without them
    let block_part = |o: usize, correlated: bool| -> f64 {
        let mut v = 0.0;
        for (i, a) in params.iter().enumerate() {
            for (j, b) in params.iter().enumerate() {
                if i != j && !correlated {
                    continue;
                }
                let (ga, gb) = (
                    g[over.iter().position(|p| p == a).unwrap()][o],
                    g[over.iter().position(|p| p == b).unwrap()][o],
                );
                v += ga * estimate[i] * c[i][j] * estimate[j] * gb;
            }
        }
        v
    };
    let tolerance_part = |o: usize| -> f64 {
        over.iter()
            .enumerate()
            .map(|(i, id)| (g[i][o] * sigma[id.index()]).powi(2))
            .sum()
    };
    let k50 = result
        .t
        .iter()
        .position(|t| (t - 0.05).abs() < 1e-9)
        .expect("φ2 at 50 ms");
    let rise = Metric::RiseTime.index();
    for (o, name, index) in [
        (0, "rise time", result.metrics[rise][at]),
        (2, "φ2(50 ms)", result.phi2[k50][at]),
    ] {
        let share = |correlated: bool| {
            let b = block_part(o, correlated);
            b / (b + tolerance_part(o))
        };
        let (with, without) = (share(true), share(false));
        eprintln!(
            "{name}: block S1 {:.4} [{:.4}, {:.4}], S_T {:.4}; first-order share {with:.4}, \
             without the correlations {without:.4}",
            index.s1, index.s1_lo, index.s1_hi, index.st
        );
        let near = |v: f64| (index.s1_lo - 0.02..=index.s1_hi + 0.02).contains(&v);
        assert!(near(with), "{name}: S1 {index:?} against the share {with}");
        assert!(
            !near(without),
            "{name}: the share without correlations {without} is as near as {with}"
        );
    }
    // over a partition of independent factors Σ S1 ≤ 1 ≤ Σ S_T, with equality where the
    // response is additive: up to 120 ms it is (the rise); later it is not everywhere
    // (near 175 and 300 ms Σ S1 falls to 0.7-0.85 and Σ S_T rises to 1.2-1.3)
    for (k, t) in result.t.iter().enumerate().filter(|(_, t)| **t >= 0.02) {
        let sum = result.phi2_s1_sum(k);
        let st: f64 = result
            .partition()
            .iter()
            .map(|&f| result.phi2[k][f].st)
            .sum();
        assert!(sum < 1.02 && st > 0.98, "ΣS1 {sum}, ΣS_T {st} at {t} s");
        if *t <= 0.12 {
            assert!((sum - 1.0).abs() < 0.02, "ΣS1 at {t} s: {sum}");
        }
    }

    // shards through their files, merged
    let small = {
        let mut small = r.clone();
        small.global.set_samples(16).unwrap();
        small
    };
    let plan = small.global_plan(&paper, 2, OrificeLaw::SignedRoot, &options);
    let whole = plan.compute(Shard::WHOLE, &|| {}).unwrap();
    let parts: Vec<Raw> = (1..=2)
        .map(|k| {
            let path = d.join(Raw::file_name(2, k, 2));
            plan.compute(Shard { index: k, count: 2 }, &|| {})
                .unwrap()
                .write(&path)
                .unwrap();
            Raw::read(&path).unwrap()
        })
        .collect();
    let merged = Raw::merge(parts).unwrap();
    assert!(
        merged.same_bits(&whole),
        "the merge is bitwise the single run"
    );
    let _ = std::fs::remove_dir_all(d);
}

/// From a real fit: a fitted set the data cannot tell apart (K_d with K_axv, from φ2 and
/// the pressures) is refused with the product it does determine; an identifiable one
/// (β_e and C_ip) is reviewed at its estimates.
#[test]
fn a_calibration_is_carried_from_the_fit_or_refused_with_its_combination() {
    use hhra::calibration::synthetic::synthesize;
    use hhra::calibration::{CalibrationFile, FitOptions, Observable, fit};
    let truth = {
        let mut p = Params::paper();
        p.set(ParamId::BetaE, 1.1 * p.get(ParamId::BetaE)).unwrap();
        p.set(ParamId::Cip, 0.8 * p.get(ParamId::Cip)).unwrap();
        p
    };
    let times: Vec<f64> = (1..=300).map(|k| k as f64 * 1e-3).collect();
    let columns = [
        (Observable::Phi2, 2e-4),
        (Observable::P1, 5e4),
        (Observable::P2, 5e4),
    ];
    let experiments: Vec<_> = [2, 8]
        .iter()
        .map(|&n| {
            let c = Condition::table2(n).unwrap();
            synthesize(&format!("rig-{n}"), &truth, &c, &times, &columns, n as u64).unwrap()
        })
        .collect();
    let paper = Params::paper();
    let file = |ids: &[ParamId]| CalibrationFile {
        fit: ids.to_vec(),
        bounds: ids
            .iter()
            .map(|id| (paper.get(*id) / 10.0, paper.get(*id) * 10.0))
            .collect(),
        experiments: experiments.clone(),
        validation: Vec::new(),
    };
    let write = |ids: &[ParamId], name: &str| {
        let f = fit(&paper, &file(ids), &FitOptions::default()).unwrap();
        let d = dir(name);
        hhra::calibration::csv::write_fit(&d, &f, &[]).unwrap();
        (f, d)
    };
    let (_, bad) = write(&[ParamId::Kd, ParamId::Kaxv], "pair");
    let e = refusal(&bad);
    assert!(
        e.contains("claims no covariance") && e.contains("only K_d·K_axv is determined"),
        "{e}"
    );
    let (f, good) = write(&[ParamId::BetaE, ParamId::Cip], "good");
    let r = ReviewFile::from_toml_str(
        &format!("[calibration]\nfrom = {:?}\n", good.display().to_string()),
        &paper,
    )
    .unwrap();
    let cal = r.spread.calibration.as_ref().unwrap();
    assert_eq!(cal.params, f.params);
    assert_eq!(cal.estimate, f.estimate);
    let cov = f.interval_covariance().unwrap();
    for (ours, theirs) in cal.covariance.iter().flatten().zip(cov.iter().flatten()) {
        assert!(
            (ours / theirs - 1.0).abs() < 1e-12,
            "{ours:e} against {theirs:e}"
        );
    }
    let _ = std::fs::remove_dir_all(bad);
    let _ = std::fs::remove_dir_all(good);
}

/// The committed `data/calibration/fitted/` is the example's fit: the estimates and the
/// covariance a fresh fit of `data/calibration/example.toml` gives (to 1e-9; regenerate
/// with the command in `data/reviews/calibrated.toml`), and `data/reviews/calibrated.toml`
/// reviews the design at them.
#[test]
fn the_committed_calibration_is_the_examples_fit() {
    use hhra::calibration::{CalibrationFile, FitOptions, fit};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let paper = Params::paper();
    let file = CalibrationFile::load(root.join("data/calibration/example.toml"), &paper).unwrap();
    let f = fit(&paper, &file, &FitOptions::default()).unwrap();
    let r = ReviewFile::load(root.join("data/reviews/calibrated.toml"), &paper).unwrap();
    let c = r.spread.calibration.as_ref().unwrap();
    assert_eq!(c.params, f.params);
    let close = |a: f64, b: f64| (a / b - 1.0).abs() < 1e-9;
    for (a, b) in c.estimate.iter().zip(&f.estimate) {
        assert!(
            close(*a, *b),
            "committed {a:e}, fresh {b:e}: regenerate the fit"
        );
    }
    let cov = f.interval_covariance().unwrap();
    for (a, b) in c.covariance.iter().flatten().zip(cov.iter().flatten()) {
        assert!(
            close(*a, *b),
            "committed {a:e}, fresh {b:e}: regenerate the fit"
        );
    }
    let design = r.spread.nominal(&paper);
    for (id, e) in c.params.iter().zip(&c.estimate) {
        assert_eq!(design.get(*id), *e);
    }
    // the unit-to-unit tolerances on calibrated parameters are relative to the estimates
    let kd = r.spread.tolerances.get(ParamId::Kd).unwrap();
    assert!(close(kd.half_width, 0.05 * c.estimate[2]));
}

/// The frequency review with a calibration: the first-order σ of each judged metric and
/// the Bode band are √(gᵀΣg) with Σ written out (g the review's own derivatives, checked
/// against re-simulation in tests/frequency.rs), at the estimates.
#[test]
fn the_frequency_review_carries_the_calibrated_covariance() {
    use hhra::frequency::review::review_frequency;
    let (params, estimate, c) = block();
    let d = dir("frequency");
    write_dir(&d, &params, &estimate, &c);
    let text = format!(
        "{}\n[frequency]\nfreqs = \"0.5:50:12\"\nsamples = 4\n",
        review_text(&d, 100)
    );
    let r = ReviewFile::from_toml_str(&text, &Params::paper()).unwrap();
    let f = review_frequency(
        &Params::paper(),
        &r.spread,
        &r.frequency_or_default(),
        OrificeLaw::SignedRoot,
        1e-9,
        &|| {},
    )
    .unwrap();
    let all: Vec<ParamId> = ParamId::ALL.to_vec();
    let sigma_mat = joint_covariance(&r, &all);
    let alpha = r.spread.nominal(&Params::paper()).alpha_si();
    let quadratic = |g: &dyn Fn(usize) -> f64| {
        let v: f64 = sigma_mat
            .iter()
            .enumerate()
            .map(|(i, row)| {
                row.iter()
                    .enumerate()
                    .map(|(j, s)| g(i) * s * g(j))
                    .sum::<f64>()
            })
            .sum();
        v.sqrt()
    };
    for m in &f.metrics {
        let metric = f
            .response
            .metrics
            .iter()
            .find(|x| x.name == m.name)
            .unwrap();
        if !m.sigma_first.is_finite() {
            continue;
        }
        let want = quadratic(&|j| metric.relative[j] / alpha[j]);
        assert!(
            (m.sigma_first / want - 1.0).abs() < 1e-9,
            "{}: σ {} against √(gᵀΣg) = {want}",
            m.name,
            m.sigma_first
        );
    }
    for (p, (gain, phase)) in f.response.points.iter().zip(&f.band) {
        let want = (
            quadratic(&|j| p.d_gain_db[j]),
            quadratic(&|j| p.d_phase_deg[j]),
        );
        assert!(
            (gain / want.0 - 1.0).abs() < 1e-9,
            "gain σ {gain} against {}",
            want.0
        );
        assert!(
            (phase / want.1 - 1.0).abs() < 1e-9,
            "phase σ {phase} against {}",
            want.1
        );
    }
    let _ = std::fs::remove_dir_all(d);
}
