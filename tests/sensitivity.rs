//! First-order sensitivities against re-simulation, identities and the paper's numbers.

mod common;

use ParamId::*;
use hhra::condition::Condition;
use hhra::error::SolveError;
use hhra::model::{Coefficients, Model, N_ACTIVE, N_STATES, OrificeLaw};
use hhra::params::{N_PARAMS, ParamId, Params};
use hhra::sensitivity::finite_difference::central_difference;
use hhra::sensitivity::{
    Approach, ErrorControl, ForwardSystem, ModelJacobians, RhsEvaluation, Seeding, Sensitivities,
    SensitivityOptions, active_jacobian, first_order,
};
use hhra::solver::{Method, OdeSystem, SolveOptions};
use proptest::prelude::*;

fn model(n: usize) -> (Model, Vec<f64>) {
    let c = Condition::table2(n).unwrap();
    (
        Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot).unwrap(),
        c.output_times(),
    )
}

fn options(method: Method, rtol: f64) -> SensitivityOptions {
    SensitivityOptions {
        method,
        solve: SolveOptions::with_rtol(rtol),
        ..SensitivityOptions::default()
    }
}

fn all(n: usize) -> Sensitivities {
    let (m, t) = model(n);
    first_order(&m, &ParamId::ALL, &t, &options(Method::Dopri5, 1e-10)).unwrap()
}

/// Largest relative I_E deviation over the parameters whose I_E is ≥ `floor` of the top.
fn worst_index_error(s: &Sensitivities, reference: &Sensitivities, floor: f64) -> (f64, ParamId) {
    let top = reference.ie.iter().cloned().fold(0.0, f64::max);
    s.ie.iter()
        .zip(&reference.ie)
        .zip(&s.params)
        .filter(|((_, r), _)| **r >= floor * top)
        .map(|((a, r), p)| (((a - r) / r).abs(), *p))
        .fold((0.0, J1), |acc, x| if x.0 > acc.0 { x } else { acc })
}

#[test]
fn indices_match_central_difference_resimulation() {
    // Reference: central differences with relative step 1e-6 at rtol 1e-11 (the pair of
    // perturbed runs is integrated in difference coordinates, see finite_difference.rs;
    // steps 1e-6 and 1e-4 agree to 1e-6). Sensitivities: DOPRI5 at rtol 1e-10, and the
    // defaults (DOP853 at rtol 1e-8).
    for (n, options) in [1, 5, 9].into_iter().flat_map(|n| {
        [
            (n, options(Method::Dopri5, 1e-10)),
            (n, SensitivityOptions::default()),
        ]
    }) {
        let (m, t) = model(n);
        let reference = central_difference(
            &m,
            &ParamId::ALL,
            1e-6,
            &t,
            &self::options(Method::Dopri5, 1e-11),
        )
        .unwrap();
        let s = first_order(&m, &ParamId::ALL, &t, &options).unwrap();
        let (worst, p) = worst_index_error(&s, &reference, 1e-6);
        let method = options.method;
        assert!(
            worst <= 1e-4,
            "condition {n}, {method:?}: I_E of {p:?} off by {worst:e}"
        );
        // the λ trajectories too, relative to each one's largest value
        for j in 0..N_PARAMS {
            let peak = reference.lambda[j]
                .iter()
                .map(|l| l[0].abs())
                .fold(0.0, f64::max);
            let dev = s.lambda[j]
                .iter()
                .zip(&reference.lambda[j])
                .map(|(a, b)| (a[0] - b[0]).abs())
                .fold(0.0, f64::max);
            if reference.ie[j] >= 1e-6 * reference.ie.iter().cloned().fold(0.0, f64::max) {
                assert!(
                    dev <= 1e-3 * peak,
                    "condition {n} {method:?} {:?}: λ1 off by {dev:e} of {peak:e}",
                    ParamId::ALL[j]
                );
            }
        }
    }
}

#[test]
fn every_method_and_approach_agrees_with_resimulation() {
    let (m, t) = model(9);
    let reference =
        central_difference(&m, &ParamId::ALL, 1e-6, &t, &options(Method::Dopri5, 1e-11)).unwrap();
    let cases = [
        ("dopri5, directional", options(Method::Dopri5, 1e-9), 1e-4),
        ("dop853, directional", options(Method::Dop853, 1e-9), 1e-4),
        (
            "dop853, coloured Jacobians",
            SensitivityOptions {
                evaluation: RhsEvaluation::ColouredJacobians,
                ..options(Method::Dop853, 1e-9)
            },
            1e-4,
        ),
        (
            "dopri5, coloured Jacobians",
            SensitivityOptions {
                evaluation: RhsEvaluation::ColouredJacobians,
                ..options(Method::Dopri5, 1e-9)
            },
            1e-4,
        ),
        (
            "dopri5, uncoloured Jacobians",
            SensitivityOptions {
                evaluation: RhsEvaluation::Jacobians,
                ..options(Method::Dopri5, 1e-9)
            },
            1e-4,
        ),
        (
            "sdirk4, staggered direct",
            options(Method::Sdirk4, 1e-9),
            1e-4,
        ),
        (
            "auto (dopri5, then sdirk4 staggered)",
            options(Method::Auto, 1e-9),
            1e-4,
        ),
        (
            "auto, coloured Jacobians",
            SensitivityOptions {
                evaluation: RhsEvaluation::ColouredJacobians,
                ..options(Method::Auto, 1e-9)
            },
            1e-4,
        ),
        // RK4's fixed step cannot shrink at the Δ = 0 crossings, where ∂f/∂x ~ 1/√|Δ|, and
        // its sensitivities converge erratically there: for the indices at least 0.1 of the
        // top one the error is ≤ 1.2e-4 at steps of 4, 2 and 1 µs, but for the small ones
        // driven by the initial transient (J1, J2, m1, φ20, β_e) it stays at 1e-3..7e-3 and
        // does not fall with the step. Use an adaptive method for those.
        ("rk4, 2 µs", options(Method::Rk4 { step: 2e-6 }, 1e-9), 3e-4),
    ];
    for (name, o, tol) in cases {
        let s = first_order(&m, &ParamId::ALL, &t, &o).unwrap();
        let floor = if name.starts_with("rk4") { 0.1 } else { 1e-6 };
        let (worst, p) = worst_index_error(&s, &reference, floor);
        assert!(worst <= tol, "{name}: I_E of {p:?} off by {worst:e}");
    }
}

#[test]
fn discretize_then_differentiate_equals_the_sensitivity_equations() {
    // For explicit Runge–Kutta methods, differentiating the discrete scheme gives the same
    // scheme applied to the sensitivity equations (internal differentiation), provided both
    // take the same steps: true here because both control the error on the state only.
    // They round differently; DOP853's weights (up to 5e2 in its dense output) make that
    // 1.3e-10 of the peak where DOPRI5 and RK4 stay below 1e-10.
    for (method, tol) in [
        (Method::Dopri5, 1e-10),
        (Method::Dop853, 1e-9),
        (Method::Rk4 { step: 1e-5 }, 1e-10),
    ] {
        let (m, t) = model(9);
        let base = SensitivityOptions {
            error_control: ErrorControl::StatesOnly,
            ..options(method, 1e-8)
        };
        let eq = first_order(&m, &ParamId::ALL, &t, &base).unwrap();
        let dtd = first_order(
            &m,
            &ParamId::ALL,
            &t,
            &SensitivityOptions {
                approach: Approach::DiscreteDual,
                ..base
            },
        )
        .unwrap();
        assert_eq!(eq.stats.steps, dtd.stats.steps);
        assert_same_sensitivities(&eq, &dtd, tol, &format!("{method:?}"));
    }
}

/// λ of `a` and `b` agree to `tol` of each function's peak at every output time and
/// state, and their indices to `tol` relative.
fn assert_same_sensitivities(a: &Sensitivities, b: &Sensitivities, tol: f64, what: &str) {
    for j in 0..a.params.len() {
        let peak = b.lambda[j]
            .iter()
            .flatten()
            .map(|v| v.abs())
            .fold(0.0, f64::max);
        for (x, y) in a.lambda[j].iter().zip(&b.lambda[j]) {
            for r in 0..N_STATES {
                assert!(
                    (x[r] - y[r]).abs() <= tol * peak,
                    "{what}: {:?} state {r}: {} vs {} (peak {peak})",
                    a.params[j],
                    x[r],
                    y[r]
                );
            }
        }
        let d = ((a.ie[j] - b.ie[j]) / b.ie[j]).abs();
        assert!(d < tol, "{what}: I_E of {:?} off by {d:e}", a.params[j]);
    }
}

#[test]
fn products_have_equal_relative_sensitivities() {
    // φ2 depends on K_d, K_axv and K_p only through their product (x_v K_d obeys the valve
    // equation with gain K_d K_axv K_p), so α_i λ_{1,i} is the same function for all three.
    for n in [1, 9] {
        let (m, t) = model(n);
        let s = first_order(&m, &[Kd, Kaxv, Kp], &t, &options(Method::Dopri5, 1e-12)).unwrap();
        let rel = |j: usize| -> Vec<f64> {
            let a = m.alpha()[s.params[j].index()];
            s.lambda[j].iter().map(|l| a * l[0]).collect()
        };
        let (kd, kaxv, kp) = (rel(0), rel(1), rel(2));
        let peak = kd.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for k in 0..t.len() {
            for other in [&kaxv, &kp] {
                assert!(
                    (kd[k] - other[k]).abs() <= 1e-10 * peak,
                    "condition {n} t = {}: {} vs {}",
                    t[k],
                    kd[k],
                    other[k]
                );
            }
        }
        assert!(((s.ie[0] - s.ie[2]) / s.ie[0]).abs() < 1e-10);
    }
}

#[test]
fn auto_agrees_with_dopri5_at_a_fraction_of_the_steps_over_a_long_horizon() {
    // Over 2 s under load DOPRI5 spends ~90% of its steps on the stability-bound tail
    // (the 2.6 kHz mode, amplitude below the tolerance); Auto hands it to SDIRK4 with the
    // sensitivities staggered. Both against a tight DOPRI5 run.
    let c = Condition::table2(9).unwrap().with_grid(2.0, 1e-3).unwrap();
    let m = Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot).unwrap();
    let t = c.output_times();
    let tight = first_order(&m, &ParamId::ALL, &t, &options(Method::Dopri5, 1e-11)).unwrap();
    let dp = first_order(&m, &ParamId::ALL, &t, &options(Method::Dopri5, 1e-8)).unwrap();
    let auto = first_order(&m, &ParamId::ALL, &t, &options(Method::Auto, 1e-8)).unwrap();
    assert!(auto.stats.implicit_steps > 0, "{:?}", auto.stats);
    assert!(
        4 * auto.stats.steps < dp.stats.steps,
        "auto {:?} vs dopri5 {:?}",
        auto.stats,
        dp.stats
    );
    let (e_dp, _) = worst_index_error(&dp, &tight, 1e-6);
    let (e_auto, p) = worst_index_error(&auto, &tight, 1e-6);
    assert!(
        e_auto <= 1e-3 && e_auto <= 2.0 * e_dp,
        "auto: I_E of {p:?} off by {e_auto:e} (dopri5: {e_dp:e})"
    );
}

#[test]
fn indices_do_not_depend_on_the_output_grid() {
    // The indices are quadratures on the integrators' own steps, and no method's steps
    // depend on the output grid (DOPRI5 and SDIRK4 interpolate between steps; RK4 splits
    // 1 ms and 0.1 ms alike into 5 µs steps), so the grid changes them only by rounding.
    for (method, tol) in [
        (Method::Dopri5, 1e-12),
        (Method::Sdirk4, 1e-12),
        (Method::Auto, 1e-12),
        (Method::Rk4 { step: 5e-6 }, 1e-12),
    ] {
        let c = Condition::table2(9).unwrap();
        let m = Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot).unwrap();
        let o = options(method, 1e-8);
        let coarse = first_order(&m, &ParamId::ALL, &c.output_times(), &o).unwrap();
        let fine_grid = c.with_grid(0.3, 1e-4).unwrap().output_times();
        let fine = first_order(&m, &ParamId::ALL, &fine_grid, &o).unwrap();
        for j in 0..N_PARAMS {
            let d = ((coarse.ie[j] - fine.ie[j]) / coarse.ie[j]).abs();
            assert!(
                d <= tol,
                "{method:?} {:?}: 1 ms vs 0.1 ms grids differ by {d:e}",
                ParamId::ALL[j]
            );
        }
    }
}

#[test]
fn paper_ratios_at_the_90_degree_conditions() {
    // Eqs. (25), (27), (29) give I_E(K_d)/I_E(α_i) (K_d = K_axv = K_p is the top group; at
    // no load A_p ties with it, ratio 1). Tolerance: hhra::paper::RATIO_TOLERANCE (0.5%),
    // the README's claim.
    let mut table = String::from("cond  param     paper    hhra   deviation\n");
    let mut worst: f64 = 0.0;
    for eq in hhra::paper::RATIOS {
        let n = eq.condition;
        let s = all(n);
        let top = s.index_of(Kd).unwrap();
        // K_axv and K_p tie with K_d everywhere (eqs. 24, 26, 28), A_p too at no load
        let mut rows: Vec<(ParamId, f64)> = eq.ratios.to_vec();
        rows.extend([(Kaxv, 1.0), (Kp, 1.0)]);
        if n == 2 {
            rows.push((Ap, 1.0));
        }
        for (p, paper) in rows {
            let hhra = top / s.index_of(p).unwrap();
            let dev = (hhra - paper) / paper;
            worst = worst.max(dev.abs());
            table += &format!(
                "{n:>4}  {:<8} {paper:>6.3}  {hhra:>6.3}  {:>+7.2}%\n",
                p.info().key,
                100.0 * dev
            );
        }
    }
    println!("{table}");
    assert!(
        worst <= hhra::paper::RATIO_TOLERANCE,
        "a ratio deviates by {:.2}% from the paper:\n{table}",
        100.0 * worst
    );
}

/// Orders of eqs. (24), (26), (28): groups from most to least sensitive ("=" inside a
/// group, ">" between groups), then every other parameter below the last group.
fn check_order(n: usize, groups: &[&[ParamId]]) {
    let s = all(n);
    let ie = |p: ParamId| s.index_of(p).unwrap();
    for g in groups {
        let (lo, hi) = g
            .iter()
            .map(|p| ie(*p))
            .fold((f64::INFINITY, 0.0_f64), |(l, h), v| (l.min(v), h.max(v)));
        assert!(
            hi / lo <= 1.02,
            "condition {n}: {g:?} should tie, spread {}",
            hi / lo
        );
    }
    for w in groups.windows(2) {
        let lower_of_upper = w[0].iter().map(|p| ie(*p)).fold(f64::INFINITY, f64::min);
        let upper_of_lower = w[1].iter().map(|p| ie(*p)).fold(0.0, f64::max);
        assert!(
            lower_of_upper > upper_of_lower,
            "condition {n}: {:?} should exceed {:?}",
            w[0],
            w[1]
        );
    }
    let listed: Vec<ParamId> = groups.iter().flat_map(|g| g.iter().copied()).collect();
    let last = groups
        .last()
        .unwrap()
        .iter()
        .map(|p| ie(*p))
        .fold(f64::INFINITY, f64::min);
    for p in ParamId::ALL.into_iter().filter(|p| !listed.contains(p)) {
        assert!(
            ie(p) < last,
            "condition {n}: {p:?} should be below the listed ones"
        );
    }
}

#[test]
fn paper_orders_hold_at_all_nine_conditions() {
    // eqs. (24), (26), (28), as kept in hhra::paper::ORDERS
    for order in hhra::paper::ORDERS {
        for n in order.conditions {
            check_order(n, order.groups);
        }
    }
}

#[test]
fn section_4_3_claims() {
    let runs: Vec<Sensitivities> = (1..=9).map(all).collect();
    // Ψ1, Ψ2, d1, d2: below 1e-6 rad·s at no load, ≥ 1000× larger at 200 N·m
    for p in [Psi1, Psi2, D1, D2] {
        for a in 0..3 {
            let free = runs[a].index_of(p).unwrap();
            let loaded = runs[a + 6].index_of(p).unwrap();
            assert!(free < 1e-6, "{p:?} at condition {}: {free:e}", a + 1);
            assert!(loaded >= 1000.0 * free, "{p:?}: {loaded:e} vs {free:e}");
        }
    }
    // I_E grows with the step amplitude for the parameters of eqs. (24)-(28)
    let listed = [
        Ap, Kd, Kaxv, Kp, S2, Ps, S1, Omega, Zeta, Psi2, D2, Psi1, D1,
    ];
    for load in 0..3 {
        for p in listed {
            let v: Vec<f64> = (0..3)
                .map(|a| runs[3 * load + a].index_of(p).unwrap())
                .collect();
            assert!(v[0] < v[1] && v[1] < v[2], "{p:?} at load {load}: {v:?}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(5000))]
    /// ∂f/∂α from duals (coloured and uncoloured) equals central differences in α, over
    /// random parameter sets within ±30% of nominal and random states.
    #[test]
    fn jacobian_alpha_matches_central_differences(
        scale in proptest::collection::vec(0.7f64..1.3, 23),
        condition in 1usize..=9,
        coloured in any::<bool>(),
        stroke in 0.05f64..0.95, x2 in -30.0f64..30.0,
        xv in prop_oneof![-5e-4f64..-1e-6, 1e-6f64..5e-4], dxv in -0.05f64..0.05,
        p1 in -1e6f64..1.7e7, p2 in -1e6f64..1.7e7,
    ) {
        let mut p = Params::paper();
        for (id, s) in ParamId::ALL.into_iter().zip(&scale) {
            p.set(id, p.get(id) * s).unwrap();
        }
        let c = Condition::table2(condition).unwrap();
        let m = Model::from_alpha(p.alpha_si(), p.aux_si(), &c, OrificeLaw::SignedRoot);
        // φ2 inside the stroke, where both chambers have volume
        let (phi20, max) = (m.alpha()[Phi20.index()], m.alpha()[Phi2Max.index()]);
        let x1 = -phi20 + stroke * max;
        let x = [x1, x2, xv, dxv, p1, p2];
        let alpha = *m.alpha();
        let (ps, p0) = (alpha[Ps.index()], alpha[P0.index()]);
        let (d1, d2) = if xv >= 0.0 { (ps - p1, p2 - p0) } else { (p1 - p0, ps - p2) };
        prop_assume!(d1.abs() > 1e5 && d2.abs() > 1e5);
        let seeding = if coloured { Seeding::Coloured } else { Seeding::Uncoloured };
        let mut jac = ModelJacobians::new(&m, &ParamId::ALL, seeding);
        jac.evaluate(hhra::model::Inputs::command(c.amplitude_rad()), &x);
        let fa = jac.fa.to_dense();
        // Central differences at two relative steps: 1e-6 (truncation-free, but round-off
        // where terms of eq. 19 cancel) and 1e-4 (round-off-free, but O(h²) truncation near
        // the root's kink). A correct derivative matches at least one of them to 1e-5.
        let fd = |j: usize, rel: f64| {
            let h = rel * alpha[j].abs();
            let f = |sign: f64| {
                let mut a = alpha;
                a[j] += sign * h;
                let co = Coefficients::new(&a, m.aux(), c.load_nm, OrificeLaw::SignedRoot);
                co.rhs(hhra::model::Inputs::command(c.amplitude_rad()), &x)
            };
            let (fp, fm) = (f(1.0), f(-1.0));
            let d: [f64; N_STATES] = std::array::from_fn(|r| (fp[r] - fm[r]) / (2.0 * h));
            let roundoff: [f64; N_STATES] =
                std::array::from_fn(|r| 64.0 * f64::EPSILON * (fp[r].abs() + fm[r].abs()) / (2.0 * h));
            (d, roundoff)
        };
        for (j, id) in ParamId::ALL.into_iter().enumerate() {
            let (fine, fine_roundoff) = fd(j, 1e-6);
            let (coarse, coarse_roundoff) = fd(j, 1e-4);
            for r in 0..N_STATES {
                let ad = fa[(r, j)];
                let ok = |v: f64, ro: f64| (ad - v).abs() <= 1e-5 * ad.abs() + ro;
                prop_assert!(ok(fine[r], fine_roundoff[r]) || ok(coarse[r], coarse_roundoff[r]),
                    "∂f{r}/∂{id:?}: AD {ad} vs FD {} (h 1e-6) and {} (h 1e-4)", fine[r], coarse[r]);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]
    /// ∂c/∂α, the map from the 15 active coefficients back to α that the directional
    /// solver uses (λ = (∂x/∂c)(∂c/∂α)), equals central differences of
    /// `Coefficients::new` over random parameter sets within ±30% of nominal.
    #[test]
    fn active_coefficient_jacobian_matches_central_differences(
        scale in proptest::collection::vec(0.7f64..1.3, 23),
        condition in 1usize..=9,
    ) {
        let mut p = Params::paper();
        for (id, s) in ParamId::ALL.into_iter().zip(&scale) {
            p.set(id, p.get(id) * s).unwrap();
        }
        let c = Condition::table2(condition).unwrap();
        let m = Model::from_alpha(p.alpha_si(), p.aux_si(), &c, OrificeLaw::SignedRoot);
        let dc = active_jacobian(&m, &ParamId::ALL);
        let alpha = *m.alpha();
        for j in 0..N_PARAMS {
            let h = 1e-6 * alpha[j].abs();
            let at = |sign: f64| {
                let mut a = alpha;
                a[j] += sign * h;
                Coefficients::new(&a, m.aux(), c.load_nm, OrificeLaw::SignedRoot).active()
            };
            let (cp, cm) = (at(1.0), at(-1.0));
            for d in 0..N_ACTIVE {
                let fd = (cp[d] - cm[d]) / (2.0 * h);
                let roundoff = 16.0 * f64::EPSILON * (cp[d].abs() + cm[d].abs()) / (2.0 * h);
                prop_assert!((dc[d][j] - fd).abs() <= 1e-6 * fd.abs().max(dc[d][j].abs()) + roundoff,
                    "∂c{d}/∂{:?}: AD {} vs FD {fd}", ParamId::ALL[j], dc[d][j]);
            }
        }
    }
}

#[test]
fn active_coefficients_and_alpha_directions_agree() {
    // The directional solver integrates ∂x/∂c in the active coefficients and maps back;
    // the coloured-Jacobian solver integrates ∂x/∂α directly. The paper's set moves 13
    // coefficients (B_l = K_l = 0 make B/A and C/A vanish): with the steps of the state
    // (StatesOnly) both discretize the same sensitivity equations and agree to round-off
    // (measured 1e-10 here, 6e-9 for the loaded set below).
    // A damped, sprung load moves B/A and C/A too: 14 directions at condition 1, where D/A
    // vanishes without load torque (at condition 9 this load makes the states-only steps
    // unstable for the sensitivities, see `ErrorControl::StatesOnly`).
    let loaded = Params::from_toml_str("B_l = 5.0\nK_l = 10.0\n").unwrap();
    for (params, condition, directions, tol) in
        [(Params::paper(), 9, 13, 1e-9), (loaded, 1, 14, 1e-8)]
    {
        let c = Condition::table2(condition).unwrap();
        let m = Model::new(&params, &c, OrificeLaw::SignedRoot).unwrap();
        let t = c.output_times();
        let sys = ForwardSystem::new(
            &m,
            &ParamId::ALL,
            vec![1.0; N_PARAMS],
            ErrorControl::Full,
            RhsEvaluation::Directional,
        );
        assert_eq!(sys.directions(), directions);
        let run = |evaluation| {
            let o = SensitivityOptions {
                error_control: ErrorControl::StatesOnly,
                evaluation,
                ..options(Method::Dopri5, 1e-8)
            };
            first_order(&m, &ParamId::ALL, &t, &o).unwrap()
        };
        let active = run(RhsEvaluation::Directional);
        let alpha = run(RhsEvaluation::ColouredJacobians);
        assert_eq!(active.stats.steps, alpha.stats.steps);
        let what = format!("{directions} active directions, same steps");
        assert_same_sensitivities(&active, &alpha, tol, &what);
    }
}

proptest! {
    // A fixed seed: the accuracy bound below is measured, not derived, and a random search
    // in CI could land on a rarer actuator than the ones it was measured on. Cases that
    // failed once stay in sensitivity.proptest-regressions and are replayed first.
    #![proptest_config(ProptestConfig {
        cases: 12,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20261213),
        ..ProptestConfig::default()
    })]
    /// Auto's switching is tuned on the paper's actuator; on random actuators within ±30%
    /// of it, it must fail exactly where DOPRI5 fails at the same tolerance (a piston
    /// reaching its end stop), and where both run, its indices must be about as accurate as
    /// DOPRI5's (against DOPRI5 at rtol 1e-11, where that reference runs). Measured on 137
    /// random actuators: Auto's worst I_E error over max(DOPRI5's, 1e-4) has median 0.85,
    /// 90th percentile 1.01 and maximum 1.57; a random search found one at 2.13 (condition
    /// 6, J2: 2.1e-4 against 6.9e-5), kept in the regressions file. Hence the bound 3.
    /// DOP853, the default, is held to the same: on 64 random actuators (seed 20261214)
    /// its ratio had median 0.02 and maximum 1.29 (condition 8, φ20: 2.2e-4 against
    /// 1.7e-4), and it failed nowhere.
    #[test]
    fn auto_and_dop853_are_as_accurate_as_dopri5_on_random_actuators(
        scale in proptest::collection::vec(0.7f64..1.3, 23),
        condition in 1usize..=9,
    ) {
        let c = Condition::table2(condition).unwrap();
        let m = Model::new(&common::scaled_paper(&scale), &c, OrificeLaw::SignedRoot);
        prop_assume!(m.is_ok());
        let m = m.unwrap();
        let t = c.output_times();
        let run = |method, rtol| first_order(&m, &ParamId::ALL, &t, &options(method, rtol));
        let dop853 = run(Method::Dop853, 1e-8);
        match (run(Method::Dopri5, 1e-8), run(Method::Auto, 1e-8)) {
            (Ok(dopri5), Ok(auto)) => {
                // The reference itself can fail: at rtol 1e-11 the sensitivities' steps at
                // a Δ = 0 crossing may underflow (seen at condition 7 with most parameters
                // at 0.7×). Such a set says nothing about Auto's accuracy.
                let reference = run(Method::Dopri5, 1e-11);
                prop_assume!(reference.is_ok());
                let reference = reference.unwrap();
                let (e_dp, _) = worst_index_error(&dopri5, &reference, 1e-6);
                let (e_auto, q) = worst_index_error(&auto, &reference, 1e-6);
                let dop853 = dop853.map_err(|e| TestCaseError::fail(format!("dop853: {e}")))?;
                let (e_853, q_853) = worst_index_error(&dop853, &reference, 1e-6);
                prop_assert!(
                    e_853 <= 3.0 * e_dp.max(1e-4),
                    "I_E of {q_853:?}: dop853 off by {e_853:e}, dopri5 by {e_dp:e}"
                );
                prop_assert!(
                    e_auto <= 3.0 * e_dp.max(1e-4),
                    "I_E of {q:?}: auto off by {e_auto:e}, dopri5 by {e_dp:e}"
                );
            }
            (Err(_), Err(_)) => prop_assert!(dop853.is_err(), "dop853 ran where dopri5 failed"),
            (d, a) => prop_assert!(false, "only one failed: {:?} / {:?}", d.err(), a.err()),
        }
    }
}

#[test]
fn a_repeated_parameter_is_a_typed_error() {
    let (m, t) = model(9);
    for params in [vec![Ap, Kd, Ap], [ParamId::ALL, ParamId::ALL].concat()] {
        for method in [Method::Auto, Method::Dopri5, Method::Dop853, Method::Sdirk4] {
            match first_order(&m, &params, &t, &options(method, 1e-6)) {
                Err(SolveError::InvalidOption { field, value, .. }) => {
                    assert_eq!(field, "params");
                    assert_eq!(value, (params[0].index() + 1) as f64);
                }
                other => panic!("{method:?}: expected a typed error, got {other:?}"),
            }
        }
    }
}

#[test]
fn an_explicit_atol_equal_to_the_default_changes_nothing() {
    // A user's atol covers every component, the index quadratures included; they must not
    // steer the steps with it any more than without it.
    let (m, t) = model(9);
    let system = ForwardSystem::new(
        &m,
        &ParamId::ALL,
        vec![1.0; N_PARAMS],
        ErrorControl::Full,
        RhsEvaluation::Directional,
    );
    for method in [Method::Dopri5, Method::Dop853, Method::Auto] {
        let default = options(method, 1e-8);
        let mut explicit = default.clone();
        explicit.solve.atol = Some(system.scale().iter().map(|s| s * 1e-8).collect());
        let a = first_order(&m, &ParamId::ALL, &t, &default).unwrap();
        let b = first_order(&m, &ParamId::ALL, &t, &explicit).unwrap();
        assert_eq!(a.stats.steps, b.stats.steps, "{method:?}");
        assert_eq!(a.ie, b.ie, "{method:?}");
    }
}

#[test]
fn readme_ratio_table_is_the_papers_and_hhras() {
    // The README's table of eqs. (25), (27), (29): its "paper" column must be
    // hhra::paper::RATIOS to the digit, its parameters their symbols in that order, and its
    // "hhra" column the ratios computed here, to the digits it prints.
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .expect("README.md");
    let mut checked = 0;
    for eq in hhra::paper::RATIOS {
        let row = readme
            .lines()
            .find(|l| l.starts_with(&format!("| {} |", eq.equation)))
            .unwrap_or_else(|| panic!("README has no row for eq. {}", eq.equation));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let (names, paper, ours) = (cells[3], cells[4], cells[5]);
        let list = |s: &str| s.split(", ").map(str::to_string).collect::<Vec<_>>();
        let symbols: Vec<String> = eq
            .ratios
            .iter()
            .map(|(p, _)| p.info().symbol.to_string())
            .collect();
        assert_eq!(list(names), symbols, "eq. {}: parameters", eq.equation);
        let printed: Vec<f64> = list(paper).iter().map(|v| v.parse().unwrap()).collect();
        let want: Vec<f64> = eq.ratios.iter().map(|(_, v)| *v).collect();
        assert_eq!(printed, want, "eq. {}: the paper's values", eq.equation);
        let s = all(eq.condition);
        let top = s.index_of(Kd).unwrap();
        for ((p, _), shown) in eq.ratios.iter().zip(list(ours)) {
            let decimals = shown.split('.').nth(1).map_or(0, str::len) as i32;
            let v: f64 = shown.parse().unwrap();
            let computed = top / s.index_of(*p).unwrap();
            assert!(
                (v - computed).abs() <= 0.5 * 10f64.powi(-decimals) + 1e-12,
                "eq. {}: README says {shown} for {p:?}, hhra computes {computed:.5}",
                eq.equation
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 25);
}

/// The study runs its conditions in parallel: each condition's run is the same to the bit
/// as that condition studied alone on one thread, and the runs keep the conditions' order.
#[test]
fn the_study_in_parallel_is_each_condition_alone() {
    use hhra::study::Study;
    let options = SensitivityOptions::default();
    let conditions = Condition::all();
    let pool = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    };
    let started = std::sync::Mutex::new(Vec::new());
    let all = pool(3)
        .install(|| {
            Study::run(&Params::paper(), &conditions, &options, |i, _| {
                started.lock().unwrap().push(i)
            })
        })
        .unwrap();
    let mut started = started.into_inner().unwrap();
    started.sort();
    assert_eq!(started, (0..conditions.len()).collect::<Vec<_>>());
    assert_eq!(all.runs.len(), conditions.len());
    for (c, run) in conditions.iter().zip(&all.runs) {
        let alone = pool(1)
            .install(|| {
                Study::run(
                    &Params::paper(),
                    std::slice::from_ref(c),
                    &options,
                    |_, _| {},
                )
            })
            .unwrap();
        assert_eq!(run.condition, *c);
        assert_eq!(
            format!("{:?}", alone.runs[0]),
            format!("{run:?}"),
            "condition {}",
            c.label()
        );
    }
}
