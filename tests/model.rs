//! The model against identities and against finite differences.

use hhra::condition::Condition;
use hhra::model::{
    Coefficients, JACOBIAN_PATTERN, Model, N_STATES, OrificeLaw, gamma, helix_factor, shaft_angle,
};
use hhra::params::{N_PARAMS, ParamId, Params};
use hhra::solver::{Method, SolveOptions, solve};
use num_dual::Dual64;
use proptest::prelude::*;

const ALL_METHODS: [Method; 3] = [
    Method::Rk4 {
        step: Method::RK4_DEFAULT_STEP,
    },
    Method::Dopri5,
    Method::Sdirk4,
];

#[test]
fn gamma_is_area_times_piston_travel_per_shaft_radian() {
    // Γ = A_p · dx_a1/dφ2, with dφ2/dx_a1 from the kinematics of eqs. (1)-(3) by AD.
    let p = Params::paper().alpha_si();
    let (s1, s2, a_p) = (
        p[ParamId::S1.index()],
        p[ParamId::S2.index()],
        p[ParamId::Ap.index()],
    );
    let dphi_dx = shaft_angle(Dual64::from_re(0.01).derivative(), s1.into(), s2.into()).eps;
    let g = gamma(a_p, s1, s2);
    assert!(
        (g - a_p / dphi_dx).abs() < 1e-15 * g,
        "{g} vs {}",
        a_p / dphi_dx
    );
    // the paper's nominal numbers: Γ ≈ 3.234e-5 m³/rad
    assert!((g - 3.2338e-5).abs() < 1e-8);
}

#[test]
fn q_sum_of_frictionless_matched_helices() {
    // With μ = 0 and tan Ψ_i = S_i/(π d_i) (the lead of a helix of diameter d_i),
    // Q_i = 2/(d_i tan Ψ_i) = 2π/S_i, so Q1 + Q2 = 2π (S1+S2)/(S1 S2).
    for (s1, s2, d1, d2) in [(0.12, 0.09, 0.068, 0.033), (0.2, 0.05, 0.1, 0.02)] {
        let q1 = helix_factor((s1 / (std::f64::consts::PI * d1)).atan(), 0.0, d1);
        let q2 = helix_factor((s2 / (std::f64::consts::PI * d2)).atan(), 0.0, d2);
        let want = std::f64::consts::TAU * (s1 + s2) / (s1 * s2);
        assert!(((q1 + q2) - want).abs() < 1e-12 * want);
    }
}

#[test]
fn nothing_moves_at_equilibrium() {
    // u = 0, T_l = 0, x_v = 0 and p1 = p2: every derivative vanishes, and stays so.
    let c = Condition::new(0.0, 0.0).unwrap();
    let m = Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot).unwrap();
    let p_eq = 0.5 * (18e6 + 0.1e6);
    let x0 = [0.0, 0.0, 0.0, 0.0, p_eq, p_eq];
    assert_eq!(m.rhs(0.0, &x0), [0.0; N_STATES]);
    for method in ALL_METHODS {
        let s = solve(&m, &x0, &c.output_times(), method, &SolveOptions::default()).unwrap();
        assert!(
            s.y.iter().zip(x0.iter().cycle()).all(|(a, b)| a == b),
            "{method:?}"
        );
    }
}

#[test]
fn no_load_responses_reach_the_command() {
    for n in 1..=3 {
        let c = Condition::table2(n).unwrap();
        let m = Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot).unwrap();
        for method in ALL_METHODS {
            let s = solve(
                &m,
                &m.initial_state(),
                &c.output_times(),
                method,
                &SolveOptions::default(),
            )
            .unwrap();
            let err = s.final_state()[0] - c.amplitude_rad();
            assert!(
                err.abs() < 1e-3,
                "condition {n}, {method:?}: φ2(0.3) − u = {err:e}"
            );
        }
    }
}

#[test]
fn f64_and_dual_evaluations_agree() {
    let c = Condition::table2(9).unwrap();
    let m = Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot).unwrap();
    let x = [0.3, 5.0, 1e-4, 1e-3, 8e6, 2e6];
    let alpha: [Dual64; N_PARAMS] = m.alpha().map(Dual64::from_re);
    let coeffs = Coefficients::new(&alpha, m.aux(), c.load_nm, OrificeLaw::SignedRoot);
    let fd = coeffs.rhs(
        hhra::model::Inputs::command(c.amplitude_rad()),
        &x.map(Dual64::from_re),
    );
    let f = m.rhs(0.1, &x);
    for i in 0..N_STATES {
        assert_eq!(fd[i].re, f[i]);
    }
}

/// Central-difference ∂f/∂x, column j, relative step `rel`, with a bound on its round-off
/// error per row.
fn fd_column(
    m: &Model,
    x: &[f64; N_STATES],
    j: usize,
    rel: f64,
) -> ([f64; N_STATES], [f64; N_STATES]) {
    let h = rel * x[j].abs().max(1e-3 * [1.0, 10.0, 1e-4, 1e-2, 1e7, 1e7][j]);
    let (mut xp, mut xm) = (*x, *x);
    xp[j] += h;
    xm[j] -= h;
    let (fp, fm) = (m.rhs(0.0, &xp), m.rhs(0.0, &xm));
    (
        std::array::from_fn(|i| (fp[i] - fm[i]) / (2.0 * h)),
        std::array::from_fn(|i| 64.0 * f64::EPSILON * (fp[i].abs() + fm[i].abs()) / (2.0 * h)),
    )
}

fn random_model(scale: &[f64], law: OrificeLaw, condition: usize) -> Model {
    let mut p = Params::paper();
    for (id, s) in ParamId::ALL.into_iter().zip(scale) {
        p.set(id, p.get(id) * s).unwrap();
    }
    // the Jacobian is evaluated at random states, so the stroke need not fit the step
    Model::from_alpha(
        p.alpha_si(),
        p.aux_si(),
        &Condition::table2(condition).unwrap(),
        law,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(5000))]
    /// ∂f/∂x from dual numbers equals central differences, over random parameter sets
    /// within ±30% of nominal and random states (away from the valve's x_v = 0 switch and
    /// the root's Δ = 0 kink, where f is not differentiable).
    #[test]
    fn jacobian_x_matches_central_differences(
        scale in proptest::collection::vec(0.7f64..1.3, 23),
        condition in 1usize..=9,
        regularized in any::<bool>(),
        stroke in 0.05f64..0.95, x2 in -30.0f64..30.0,
        xv in prop_oneof![-5e-4f64..-1e-6, 1e-6f64..5e-4], dxv in -0.05f64..0.05,
        p1 in -1e6f64..1.7e7, p2 in -1e6f64..1.7e7,
    ) {
        let law = if regularized { OrificeLaw::Regularized } else { OrificeLaw::SignedRoot };
        let m = random_model(&scale, law, condition);
        // φ2 inside the stroke, where both chambers have volume
        let (phi20, max) = (m.alpha()[ParamId::Phi20.index()], m.alpha()[ParamId::Phi2Max.index()]);
        let x1 = -phi20 + stroke * max;
        let x = [x1, x2, xv, dxv, p1, p2];
        let ps = m.alpha()[ParamId::Ps.index()];
        let p0 = m.alpha()[ParamId::P0.index()];
        // stay 0.1 MPa away from the kinks of √Δ
        let (d1, d2) = if xv >= 0.0 { (ps - p1, p2 - p0) } else { (p1 - p0, ps - p2) };
        prop_assume!(d1.abs() > 1e5 && d2.abs() > 1e5);
        let j = m.jacobian_x(&x);
        // two steps: 1e-6 (no truncation, round-off where terms cancel) and 1e-4 (no
        // round-off, O(h²) truncation near the root's kink); a correct entry matches one
        for col in 0..N_STATES {
            let (fine, fine_ro) = fd_column(&m, &x, col, 1e-6);
            let (coarse, coarse_ro) = fd_column(&m, &x, col, 1e-4);
            for (row, j_row) in j.iter().enumerate() {
                let ad = j_row[col];
                let ok = |v: f64, ro: f64| (ad - v).abs() <= 1e-5 * ad.abs() + ro;
                prop_assert!(ok(fine[row], fine_ro[row]) || ok(coarse[row], coarse_ro[row]),
                    "∂f{row}/∂x{col}: AD {} vs FD {} (h 1e-6) and {} (h 1e-4)", ad, fine[row], coarse[row]);
            }
        }
    }
}

#[test]
fn jacobian_pattern_covers_every_non_zero() {
    let m = Model::new(
        &Params::paper(),
        &Condition::table2(9).unwrap(),
        OrificeLaw::SignedRoot,
    )
    .unwrap();
    for x in [
        [0.3, 5.0, 1e-4, 1e-3, 8e6, 2e6],
        [1.0, -2.0, -3e-5, 1e-2, 1e5, 1.5e7],
    ] {
        let j = m.jacobian_x(&x);
        for (r, row) in j.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                if *v != 0.0 {
                    assert!(
                        JACOBIAN_PATTERN.contains(&(r, c)),
                        "∂f{r}/∂x{c} = {v} outside the pattern"
                    );
                }
            }
        }
    }
}

#[test]
fn jacobian_at_a_zero_pressure_drop_is_finite() {
    // p2 = p0 with the valve open: Δ2 = 0 exactly, where √Δ has no derivative.
    let m = Model::new(
        &Params::paper(),
        &Condition::table2(1).unwrap(),
        OrificeLaw::SignedRoot,
    )
    .unwrap();
    let j = m.jacobian_x(&[0.01, 1.0, 1e-5, 0.0, 5e6, 0.1e6]);
    assert!(j.iter().flatten().all(|v| v.is_finite()));
}
