//! Second-order sensitivities against two independent references, the documented failure
//! of naive second-order AD, and the verification of section 4.2 with both orders.

mod common;

use ParamId::*;
use hhra::condition::Condition;
use hhra::model::{Coefficients, Model, N_STATES, OrificeLaw};
use hhra::params::{N_PARAMS, ParamId, Params};
use hhra::sensitivity::second_order::{
    ASYMMETRY_WARNING, SecondOrder, SecondOrderOptions, pair_index, second_order, verify,
};
use hhra::sensitivity::{SensitivityOptions, first_order};
use hhra::solver::{Method, OdeSystem, SolveOptions, solve, solve_explicit};
use num_dual::HyperDual64;

/// The parameters of the test pairs: A_p–A_p, K_d–K_d, ω–ω, A_p–K_d, p_s–ω, and the rest of
/// the 4×4 block.
const PARAMS: [ParamId; 4] = [Ap, Kd, Ps, Omega];

fn model(n: usize) -> (Model, Vec<f64>) {
    let c = Condition::table2(n).unwrap();
    (
        Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot).unwrap(),
        c.output_times(),
    )
}

/// The references' options: DOPRI5, a different method from the default DOP853 (which
/// underflows its steps at the Δ = 0 crossings at rtol 1e-11).
fn opts(rtol: f64) -> SensitivityOptions {
    SensitivityOptions {
        method: Method::Dopri5,
        solve: SolveOptions::with_rtol(rtol),
        ..SensitivityOptions::default()
    }
}

/// Reference 1: central differences of first-order sensitivities from *separate* solves,
/// μ_{·j} ≈ (λ(α + h e_j) − λ(α − h e_j)) / 2h, h = rel·|α_j|: `mu[j][i][k]` (φ2 only).
fn fd_of_first_order(m: &Model, params: &[ParamId], t: &[f64], rel: f64) -> Vec<Vec<Vec<f64>>> {
    params
        .iter()
        .map(|pj| {
            let h = rel * m.alpha()[pj.index()].abs();
            let lam = |sign: f64| {
                let mut a = *m.alpha();
                a[pj.index()] += sign * h;
                let mm = Model::from_alpha(a, *m.aux(), m.condition(), m.law());
                first_order(&mm, params, t, &opts(1e-11)).unwrap()
            };
            let (p, q) = (lam(1.0), lam(-1.0));
            (0..params.len())
                .map(|i| {
                    p.lambda[i]
                        .iter()
                        .zip(&q.lambda[i])
                        .map(|(a, b)| (a[0] - b[0]) / (2.0 * h))
                        .collect()
                })
                .collect()
        })
        .collect()
}

/// Reference 2: second differences of direct re-simulations of the state, φ2 only.
fn second_difference(m: &Model, t: &[f64], i: ParamId, j: ParamId, rel: f64) -> Vec<f64> {
    let (hi, hj) = (
        rel * m.alpha()[i.index()].abs(),
        rel * m.alpha()[j.index()].abs(),
    );
    let run = |di: f64, dj: f64| -> Vec<f64> {
        let mut a = *m.alpha();
        a[i.index()] += di;
        a[j.index()] += dj;
        let mm = Model::from_alpha(a, *m.aux(), m.condition(), m.law());
        solve(
            &mm,
            &mm.initial_state(),
            t,
            Method::Dopri5,
            &SolveOptions::with_rtol(1e-13),
        )
        .unwrap()
        .component(0)
    };
    if i == j {
        let (p, z, q) = (run(hi, 0.0), run(0.0, 0.0), run(-hi, 0.0));
        (0..t.len())
            .map(|k| (p[k] - 2.0 * z[k] + q[k]) / (hi * hi))
            .collect()
    } else {
        let (pp, pm, mp, mm) = (run(hi, hj), run(hi, -hj), run(-hi, hj), run(-hi, -hj));
        (0..t.len())
            .map(|k| (pp[k] - pm[k] - mp[k] + mm[k]) / (4.0 * hi * hj))
            .collect()
    }
}

/// max_t |a − b| / max_t |b|.
fn rel_error(a: &[f64], b: &[f64]) -> f64 {
    let peak = b.iter().map(|v| v.abs()).fold(0.0, f64::max);
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / peak
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The pairs (i, j), i ≤ j, that the criterion counts: max_t |μ_ij α_i α_j| of the
/// reference `mu[j][i]` at least 1e-3 of the largest.
fn significant_pairs(m: &Model, params: &[ParamId], mu: &[Vec<Vec<f64>>]) -> Vec<(usize, usize)> {
    let n = params.len();
    let scaled = |i: usize, j: usize| {
        let a = m.alpha()[params[i].index()] * m.alpha()[params[j].index()];
        mu[j][i].iter().map(|v| (v * a).abs()).fold(0.0, f64::max)
    };
    let pairs: Vec<(usize, usize)> = (0..n).flat_map(|i| (i..n).map(move |j| (i, j))).collect();
    let largest = pairs.iter().map(|&(i, j)| scaled(i, j)).fold(0.0, f64::max);
    pairs
        .into_iter()
        .filter(|&(i, j)| scaled(i, j) >= 1e-3 * largest)
        .collect()
}

fn hessian(n: usize) -> (Model, Vec<f64>, SecondOrder) {
    let (m, t) = model(n);
    let so = second_order(&m, &PARAMS, &t, &SecondOrderOptions::default()).unwrap();
    (m, t, so)
}

fn phi2(v: &[[f64; N_STATES]]) -> Vec<f64> {
    v.iter().map(|x| x[0]).collect()
}

#[test]
fn hessian_matches_central_differences_of_first_order_sensitivities() {
    // All 276 pairs at condition 9, the criterion over every pair whose
    // max|μ α_i α_j| is at least 1e-3 of the largest (217 pairs here).
    let (m, t) = model(9);
    let all = ParamId::ALL;
    let so = second_order(&m, &all, &t, &SecondOrderOptions::default()).unwrap();
    let r3 = fd_of_first_order(&m, &all, &t, 1e-3);
    let r4 = fd_of_first_order(&m, &all, &t, 1e-4);
    let (mut refs_agree, mut errs) = (Vec::new(), Vec::new());
    let mut table = String::from("pair          | rel. err vs FD(1e-4) | FD(1e-3) vs FD(1e-4)\n");
    for (i, j) in significant_pairs(&m, &all, &r4) {
        let agree = rel_error(&r3[j][i], &r4[j][i]);
        let e = rel_error(&phi2(so.mu(i, j)), &r4[j][i]);
        table += &format!(
            "{:>5}–{:<7} | {e:>20.2e} | {agree:>20.2e}\n",
            all[i].info().key,
            all[j].info().key
        );
        refs_agree.push(agree);
        errs.push(e);
    }
    let worst = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
    table += &format!(
        "{} pairs: hhra vs FD(1e-4) median {:.2e}, max {:.2e}; FD(1e-3) vs FD(1e-4) median {:.2e}, max {:.2e}\n",
        errs.len(),
        median(errs.clone()),
        worst(&errs),
        median(refs_agree.clone()),
        worst(&refs_agree)
    );
    println!("{table}");
    // the two references agree with each other first
    assert!(
        median(refs_agree.clone()) <= 1e-3
            && refs_agree.iter().cloned().fold(0.0, f64::max) <= 1e-2,
        "{table}"
    );
    // the README's figures for condition 9 (measured: median 1.08e-4, max 2.95e-3); the
    // issue's criterion, median 1e-3 and max 1e-2, is ten and three times looser
    assert!(median(errs.clone()) <= 1.1e-4, "{table}");
    assert!(
        errs.iter().cloned().fold(0.0, f64::max) <= 3.0e-3,
        "{table}"
    );
}

#[test]
fn hessian_matches_second_differences_of_resimulations() {
    let (m, t, so) = hessian(9);
    let pos = |p: ParamId| PARAMS.iter().position(|q| *q == p).unwrap();
    let mut table = String::from("pair        | rel. err\n");
    let mut errs = Vec::new();
    for (a, b) in [
        (Ap, Ap),
        (Kd, Kd),
        (Omega, Omega),
        (Ap, Kd),
        (Ps, Omega),
        (Ps, Ps),
        (Kd, Ps),
    ] {
        let reference = second_difference(&m, &t, a, b, 1e-3);
        let e = rel_error(&phi2(so.mu(pos(a), pos(b))), &reference);
        table += &format!("{:>5}–{:<5} | {e:.2e}\n", a.info().key, b.info().key);
        errs.push(e);
    }
    println!("{table}");
    // the README's figures (measured: median 5.5e-6, max 2.38e-4, A_p–A_p)
    assert!(median(errs.clone()) <= 6e-6, "{table}");
    assert!(
        errs.iter().cloned().fold(0.0, f64::max) <= 2.4e-4,
        "{table}"
    );
}

#[test]
fn hessian_columns_agree_before_symmetrization() {
    // μ_ij of parameters in different groups comes from the column of j's group and from
    // that of i's, two independent difference estimates; over all 276 pairs they agree to
    // 2.7e-7 (condition 1) and 3.6e-8 (condition 9) of max|μ| at the defaults (`cargo run
    // --release -- second-order` prints it), far below the columns' accuracy. (The stored
    // Hessian is their mean and `mu(i, j)` orders the pair, so a check of mu(i, j) ==
    // mu(j, i) would compare a slice with itself: the asymmetry bound is the test.)
    for n in [1, 9] {
        let (m, t) = model(n);
        let so = second_order(&m, &ParamId::ALL, &t, &SecondOrderOptions::default()).unwrap();
        println!("condition {n}: columns agree to {:.1e}", so.asymmetry);
        assert!(
            so.asymmetry <= 2e-6,
            "condition {n}: asymmetry {:e}",
            so.asymmetry
        );
    }
}

/// The naive approach: second-order duals (α_i in ε1, α_j in ε2) through DOPRI5 on the
/// signed root, steps chosen on the real parts.
struct Naive {
    coeffs: Coefficients<HyperDual64>,
    u: f64,
}

impl OdeSystem<HyperDual64> for Naive {
    fn dim(&self) -> usize {
        N_STATES
    }
    fn scale(&self) -> Vec<f64> {
        hhra::model::state_scale(18e6).to_vec()
    }
    fn rhs(&self, _t: f64, y: &[HyperDual64], dy: &mut [HyperDual64]) {
        let x: [HyperDual64; N_STATES] = std::array::from_fn(|r| y[r]);
        dy.copy_from_slice(&self.coeffs.rhs(hhra::model::Inputs::command(self.u), &x));
    }
}

fn naive(m: &Model, t: &[f64], i: ParamId, j: ParamId, rtol: f64) -> Vec<f64> {
    let alpha: [HyperDual64; N_PARAMS] = std::array::from_fn(|k| {
        let mut v = HyperDual64::from_re(m.alpha()[k]);
        if k == i.index() {
            v = v.derivative1();
        }
        if k == j.index() {
            v = v.derivative2();
        }
        v
    });
    let c = m.coefficients();
    let sys = Naive {
        coeffs: Coefficients::new(&alpha, m.aux(), m.condition().load_nm, c.law),
        u: m.condition().amplitude_rad(),
    };
    let y0 = vec![HyperDual64::from_re(0.0); N_STATES];
    let s = solve_explicit(&sys, &y0, t, Method::Dopri5, &SolveOptions::with_rtol(rtol)).unwrap();
    s.component(0).iter().map(|v| v.eps1eps2).collect()
}

#[test]
fn naive_second_order_duals_are_wrong() {
    // Documented failure mode (MODEL.md): the pointwise second-order equations have a
    // forcing ~|Δ|^(-3/2) at the Δ = 0 crossings, and hyper-dual numbers pushed through the
    // integrator sample it wherever the steps land. The result is finite and wrong.
    let (m, t, so) = hessian(9);
    let pos = |p: ParamId| PARAMS.iter().position(|q| *q == p).unwrap();
    let mut errs = Vec::new();
    let mut table = String::from("pair        | naive rel. err | hhra rel. err\n");
    for (a, b) in [
        (Ap, Ap),
        (Kd, Kd),
        (Omega, Omega),
        (Ap, Kd),
        (Ps, Omega),
        (Ps, Ps),
    ] {
        let reference = second_difference(&m, &t, a, b, 1e-3);
        let nv = naive(&m, &t, a, b, 1e-8);
        assert!(nv.iter().all(|v| v.is_finite()));
        let e = rel_error(&nv, &reference);
        let ours = rel_error(&phi2(so.mu(pos(a), pos(b))), &reference);
        table += &format!(
            "{:>5}–{:<5} | {e:>14.2e} | {ours:>12.2e}\n",
            a.info().key,
            b.info().key
        );
        errs.push(e);
    }
    println!("{table}");
    assert!(
        median(errs) > 0.1,
        "the naive Hessian is no longer wrong?\n{table}"
    );
}

#[test]
fn second_order_beats_first_order_at_twenty_percent() {
    // Section 4.2 with both orders, condition 9, ±20%: the second-order prediction's
    // integrated error is at least 3× smaller than the first-order one.
    let (m, t) = model(9);
    let params = [Ap, Kd, Ps, Omega, Zeta, Kp];
    let so = second_order(&m, &params, &t, &SecondOrderOptions::default()).unwrap();
    let checks = verify(
        &m,
        &so,
        &[Kd, Ps, Omega, Zeta, Kp],
        &[0.2, -0.2],
        &opts(1e-10),
    )
    .unwrap();
    let mut table = String::from("param  frac  | ∫err 1st  | ∫err 2nd  | ratio\n");
    for c in &checks {
        let ratio = c.integrated_error_first / c.integrated_error_second;
        table += &format!(
            "{:<6} {:+.1} | {:.3e} | {:.3e} | {ratio:.1}\n",
            c.param.info().key,
            c.fraction,
            c.integrated_error_first,
            c.integrated_error_second
        );
    }
    println!("{table}");
    for c in &checks {
        assert!(
            c.integrated_error_second * 3.0 <= c.integrated_error_first,
            "{:?} {:+}: second order does not help enough\n{table}",
            c.param,
            c.fraction
        );
    }
}

/// ∫|v| dt by the trapezoid rule on a uniform grid of spacing `dt`.
fn trapezoid_abs(v: impl Iterator<Item = f64>, dt: f64) -> f64 {
    let v: Vec<f64> = v.map(f64::abs).collect();
    dt * (v.iter().sum::<f64>() - 0.5 * (v[0] + v[v.len() - 1]))
}

#[test]
fn indices_match_quadratures_of_the_reference_hessian() {
    // I_ij = ∫|μ_1,ij δα_i δα_j| dt and I_E2,j = ∫|λ_1,j δα_j + ½ μ_1,jj δα_j²| dt, from the
    // reference of the first test (central differences of separately solved first-order
    // sensitivities) on a 2 µs grid by the trapezoid rule: its error is about
    // (ω·2 µs)²/12 ≈ 1e-4 relative on the 2.6 kHz ringing (measured: at most 2.3e-4, for
    // A_p–A_p, whose μ is that far off; the others within 2.2e-5).
    let (m, _, so) = hessian(9);
    let dt = 2e-6;
    let fine: Vec<f64> = (0..=150_000).map(|k| k as f64 * dt).collect();
    let reference = fd_of_first_order(&m, &PARAMS, &fine, 1e-4);
    let lambda = first_order(&m, &PARAMS, &fine, &opts(1e-11)).unwrap();
    let d = &so.first.delta;
    let n = PARAMS.len();
    let mut table = String::from("index        | hhra       | reference  | rel. err\n");
    let mut worst: f64 = 0.0;
    let mut row = |name: String, ours: f64, theirs: f64| {
        let e = (ours - theirs).abs() / theirs;
        table += &format!("{name:<12} | {ours:.4e} | {theirs:.4e} | {e:.1e}\n");
        worst = worst.max(e);
    };
    for i in 0..n {
        for j in i..n {
            let theirs = trapezoid_abs(reference[j][i].iter().map(|v| v * d[i] * d[j]), dt);
            let ours = so.interaction[pair_index(i, j, n)];
            row(
                format!("I {}–{}", PARAMS[i].info().key, PARAMS[j].info().key),
                ours,
                theirs,
            );
        }
        let second = lambda.lambda[i]
            .iter()
            .zip(&reference[i][i])
            .map(|(l, mu)| l[0] * d[i] + 0.5 * mu * d[i] * d[i]);
        row(
            format!("I_E2 {}", PARAMS[i].info().key),
            so.ie2[i],
            trapezoid_abs(second, dt),
        );
    }
    println!("{table}");
    // the README's figure (measured: 2.3e-4, I of A_p–A_p, the error of μ(A_p, A_p) itself)
    assert!(worst <= 2.5e-4, "{table}");
}

#[test]
fn parameters_that_enter_as_a_product_have_equal_relative_second_order_sensitivities() {
    // K_p and K_axv enter f only through ω² K_p K_axv, so for every parameter X
    // K_p μ(K_p, X) = K_axv μ(K_axv, X) and K_p² μ(K_p, K_p) = K_axv² μ(K_axv, K_axv), and the
    // interaction indices of a 10% change agree: I(K_p, X) = I(K_axv, X). The two share a
    // Hessian column, so this holds to round-off if the column's factors κ and the
    // curvature terms of the chain rule are right. Condition 4 (45°, 100 N·m), which no
    // other second-order test uses.
    let (m, t) = model(4);
    let all = ParamId::ALL;
    let so = second_order(&m, &all, &t, &SecondOrderOptions::default()).unwrap();
    let pos = |p: ParamId| all.iter().position(|q| *q == p).unwrap();
    let (p, a) = (pos(Kp), pos(Kaxv));
    let (kp, ka) = (m.alpha()[Kp.index()], m.alpha()[Kaxv.index()]);
    let scaled = |i: usize, j: usize, w: f64| -> Vec<f64> {
        so.mu(i, j).iter().map(|v| v[0] * w).collect::<Vec<_>>()
    };
    let mut worst: f64 = 0.0;
    for x in 0..all.len() {
        if x == p || x == a {
            continue;
        }
        worst = worst.max(rel_error(&scaled(p, x, kp), &scaled(a, x, ka)));
        let (ip, ia) = (
            so.interaction[pair_index(p, x, all.len())],
            so.interaction[pair_index(a, x, all.len())],
        );
        assert!(
            (ip - ia).abs() <= 1e-9 * ip,
            "I({:?}): {ip:e} vs {ia:e}",
            all[x]
        );
    }
    worst = worst.max(rel_error(&scaled(p, p, kp * kp), &scaled(a, a, ka * ka)));
    println!("K_p vs K_axv: relative second-order sensitivities agree to {worst:.1e}");
    assert!(worst <= 1e-9, "{worst:e}");
    // the mixed pair carries the curvature of the product: with g = ω² K_p K_axv,
    // K_p K_axv μ(K_p, K_axv) = g² ∂²x/∂g² + g ∂x/∂g = K_p² μ(K_p, K_p) + K_p λ(K_p), where
    // λ comes from the separate first-order solve (measured: 9e-7 of the peak, the mean of
    // the two copies being O(η²) off the nominal σ)
    let mixed = scaled(p, a, kp * ka);
    let predicted: Vec<f64> = scaled(p, p, kp * kp)
        .iter()
        .zip(&so.first.lambda[p])
        .map(|(d, l)| d + kp * l[0])
        .collect();
    let e = rel_error(&mixed, &predicted);
    println!("K_p K_axv μ(K_p, K_axv) against K_p² μ(K_p, K_p) + K_p λ(K_p): {e:.1e}");
    assert!(e <= 2e-5, "{e:e}");
}

proptest::proptest! {
    // A fixed seed: the grouping of parallel columns of ∂c/∂α is structural, so it must
    // hold on any actuator; these are a few within ±30% of the paper's, each checked
    // against the reference of the first test on seven parameters in four groups (three
    // without load).
    #![proptest_config(proptest::test_runner::Config {
        cases: 4,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20261214),
        ..proptest::test_runner::Config::default()
    })]
    #[test]
    fn grouped_columns_match_the_reference_on_random_actuators(
        scale in proptest::collection::vec(0.7f64..1.3, 23),
        condition in 1usize..=9,
    ) {
        let c = Condition::table2(condition).unwrap();
        let m = Model::new(&common::scaled_paper(&scale), &c, OrificeLaw::SignedRoot);
        proptest::prop_assume!(m.is_ok());
        let (m, t) = (m.unwrap(), c.output_times());
        let params = [J1, J2, Psi1, D1, Kp, Kaxv, Ap];
        let so = second_order(&m, &params, &t, &SecondOrderOptions::default());
        proptest::prop_assume!(so.is_ok()); // a piston at its end stop
        let so = so.unwrap();
        // without load A is the only coefficient J1, J2, ψ1 and d1 move: one group
        proptest::prop_assert_eq!(so.columns, if c.load_nm == 0.0 { 3 } else { 4 });
        let reference = fd_of_first_order(&m, &params, &t, 1e-4);
        let coarse = fd_of_first_order(&m, &params, &t, 1e-3);
        let (mut errs, mut agree) = (Vec::new(), Vec::new());
        for (i, j) in significant_pairs(&m, &params, &reference) {
            errs.push(rel_error(&phi2(so.mu(i, j)), &reference[j][i]));
            agree.push(rel_error(&coarse[j][i], &reference[j][i]));
        }
        let worst = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
        println!(
            "condition {condition}: {} pairs, median {:.1e}, max {:.1e}; references agree to \
             median {:.1e}, max {:.1e}; columns to {:.1e}",
            errs.len(),
            median(errs.clone()),
            worst(&errs),
            median(agree.clone()),
            worst(&agree),
            so.asymmetry
        );
        // Where the two references disagree, the response is not twice differentiable on
        // the scale of the steps (a pressure drop grazing zero: a change of α adds or
        // removes a pair of crossings); the columns' two estimates then disagree too.
        proptest::prop_assume!(median(agree.clone()) <= 1e-3 && worst(&agree) <= 1e-2);
        proptest::prop_assert!(median(errs.clone()) <= 1e-3 && worst(&errs) <= 1e-2);
        proptest::prop_assert!(so.asymmetry < ASYMMETRY_WARNING, "a false warning");
    }
}

#[test]
fn an_actuator_without_a_twice_differentiable_response_is_flagged() {
    // Found by the random search above (condition 6, most parameters at 0.7×): the
    // references with steps 1e-3 and 1e-4 disagree by up to 7%, a pressure drop grazing
    // zero. The columns' two estimates then disagree above the warning threshold (8e-4).
    let mut scale = [0.7; 23];
    scale[12] = 1.1419579171037768;
    scale[15..].copy_from_slice(&[
        0.9231695780886549,
        1.2014716865226234,
        1.1693086201432275,
        0.8812419991575047,
        0.7557888353515021,
        0.9079280149335965,
        0.9053749265426001,
        1.2096900814586147,
    ]);
    let c = Condition::table2(6).unwrap();
    let m = Model::new(&common::scaled_paper(&scale), &c, OrificeLaw::SignedRoot).unwrap();
    let t = c.output_times();
    let params = [J1, J2, Psi1, D1, Kp, Kaxv, Ap];
    let (fine, coarse) = (
        fd_of_first_order(&m, &params, &t, 1e-4),
        fd_of_first_order(&m, &params, &t, 1e-3),
    );
    let disagreement = (0..params.len())
        .flat_map(|j| (0..params.len()).map(move |i| (i, j)))
        .map(|(i, j)| rel_error(&coarse[j][i], &fine[j][i]))
        .fold(0.0, f64::max);
    let so = second_order(&m, &params, &t, &SecondOrderOptions::default()).unwrap();
    println!(
        "references disagree by {disagreement:.1e}, columns by {:.1e}",
        so.asymmetry
    );
    assert!(disagreement > 0.05, "{disagreement:e}");
    assert!(so.asymmetry > ASYMMETRY_WARNING, "{:e}", so.asymmetry);
}
