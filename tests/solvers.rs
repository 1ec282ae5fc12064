//! The three integrators on the HHRA model: convergence order, tolerance, agreement,
//! pinned work, and typed failures.

use hhra::condition::Condition;
use hhra::error::SolveError;
use hhra::model::{Model, OrificeLaw};
use hhra::params::Params;
use hhra::solver::{ImplicitSystem, Method, OdeSystem, SolveOptions, Stats, solve};

fn model(n: usize) -> (Model, Vec<f64>) {
    let c = Condition::table2(n).unwrap();
    let m = Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot).unwrap();
    (m, c.output_times())
}

fn phi2(m: &Model, t: &[f64], method: Method, rtol: f64) -> Vec<f64> {
    solve(
        m,
        &m.initial_state(),
        t,
        method,
        &SolveOptions::with_rtol(rtol),
    )
    .unwrap()
    .component(0)
}

/// Reference: DOPRI5 at rtol 1e-13 (its own error is below 1e-11 rad, see below).
fn reference(m: &Model, t: &[f64]) -> Vec<f64> {
    phi2(m, t, Method::Dopri5, 1e-13)
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn model_with(n: usize, law: OrificeLaw) -> (Model, Vec<f64>) {
    let c = Condition::table2(n).unwrap();
    (
        Model::new(&Params::paper(), &c, law).unwrap(),
        c.output_times(),
    )
}

/// Measured orders log2(e(h)/e(h/2)) of RK4's max φ2 error for the given steps.
fn rk4_orders(m: &Model, t: &[f64], steps: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let r = phi2(m, t, Method::Dopri5, 1e-13);
    let errs: Vec<f64> = steps
        .iter()
        .map(|&h| max_diff(&phi2(m, t, Method::Rk4 { step: h }, 1e-8), &r))
        .collect();
    let orders = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    (errs, orders)
}

#[test]
fn rk4_converges_with_order_four() {
    // With the C² regularized orifice law the model is smooth and RK4 shows its order
    // cleanly, at no load and under load, down to steps of 2.5 µs.
    for n in [1, 9] {
        let (m, t) = model_with(n, OrificeLaw::Regularized);
        let (errs, orders) = rk4_orders(&m, &t, &[2e-5, 1e-5, 5e-6, 2.5e-6]);
        for p in &orders {
            assert!(
                (p - 4.0).abs() <= 0.3,
                "condition {n}: errors {errs:?}, orders {orders:?}"
            );
        }
    }
    // With the paper's signed root under load, the steps where the 2.6 kHz transient
    // dominates the error show order 4 as well.
    let (m, t) = model(9);
    let (errs, orders) = rk4_orders(&m, &t, &[2e-5, 1e-5]);
    assert!(
        (orders[0] - 4.0).abs() <= 0.3,
        "errors {errs:?}, orders {orders:?}"
    );
}

#[test]
fn signed_root_crossings_cap_rk4_order_at_no_load() {
    // Documented failure mode (MODEL.md, "Numerics worth knowing"): at no load p2 crosses
    // p0 with the valve open (t ≈ 1.98 ms), where √Δ has an unbounded derivative. Below
    // ~1e-5 s that one crossing sets RK4's error, and the measured order collapses to ~1.2
    // (the errors are already below 3e-10 rad, so accuracy is not at stake).
    let (m, t) = model(1);
    let (errs, orders) = rk4_orders(&m, &t, &[1e-5, 5e-6, 2.5e-6]);
    assert!(errs[0] < 1e-9, "{errs:?}");
    for p in &orders {
        assert!(
            *p < 2.0,
            "order {p} ({errs:?}): the crossing no longer limits RK4?"
        );
    }
}

#[test]
fn reference_is_converged() {
    let (m, t) = model(9);
    let d = max_diff(&reference(&m, &t), &phi2(&m, &t, Method::Dopri5, 1e-12));
    assert!(d < 1e-10, "rtol 1e-13 vs 1e-12: {d:e}");
}

#[test]
fn adaptive_methods_meet_their_tolerance() {
    for n in [1, 9] {
        let (m, t) = model(n);
        let r = reference(&m, &t);
        for method in [Method::Dopri5, Method::Sdirk4, Method::Auto] {
            let mut last = f64::INFINITY;
            for rtol in [1e-6, 1e-8, 1e-10] {
                let e = max_diff(&phi2(&m, &t, method, rtol), &r);
                // global error within 10× the local tolerance (φ2 is O(1) rad)
                assert!(
                    e <= 10.0 * rtol * 2.4,
                    "condition {n} {method:?} rtol {rtol:e}: error {e:e}"
                );
                assert!(e < last, "error must fall with the tolerance");
                last = e;
            }
        }
    }
}

#[test]
fn all_methods_agree_on_all_nine_conditions() {
    for n in 1..=9 {
        let (m, t) = model(n);
        let rk4 = phi2(
            &m,
            &t,
            Method::Rk4 {
                step: Method::RK4_DEFAULT_STEP,
            },
            1e-8,
        );
        let dp = phi2(&m, &t, Method::Dopri5, 1e-8);
        let sd = phi2(&m, &t, Method::Sdirk4, 1e-8);
        let auto = phi2(&m, &t, Method::Auto, 1e-8);
        for (name, a, b) in [
            ("rk4–dopri5", &rk4, &dp),
            ("rk4–sdirk4", &rk4, &sd),
            ("dopri5–sdirk4", &dp, &sd),
            ("dopri5–auto", &dp, &auto),
        ] {
            let d = max_diff(a, b);
            assert!(d < 1e-6, "condition {n}: {name} differ by {d:e} rad");
        }
    }
}

#[test]
fn work_is_pinned() {
    // Snapshot of the work done at condition 9, rtol 1e-8 (diffsol-style): a change here
    // is a change in the solvers or the model and must be explained in review. (Dividing
    // eq. 19 through by A once per solve instead of per call moved DOPRI5 from 3208 to
    // 3210 steps and SDIRK4 from 3907 to 3905, and fusing DOPRI5's stage sums moved its
    // rejections from 450 to 459: round-off only.)
    let (m, t) = model(9);
    let stats = |method| {
        solve(
            &m,
            &m.initial_state(),
            &t,
            method,
            &SolveOptions::with_rtol(1e-8),
        )
        .unwrap()
        .stats
    };
    let dp = stats(Method::Dopri5);
    assert_eq!(
        (dp.steps, dp.rejected_steps, dp.rhs_evals),
        (3210, 459, 22016),
        "{dp:?}"
    );
    let sd = stats(Method::Sdirk4);
    assert_eq!(sd.jacobian_evals, sd.steps, "one Jacobian per step: {sd:?}");
    assert_eq!(sd.lu_factorizations, sd.steps + sd.rejected_steps, "{sd:?}");
    assert_eq!((sd.steps, sd.rejected_steps), (3905, 97), "{sd:?}");
    let auto = stats(Method::Auto);
    assert_eq!((auto.steps, auto.implicit_steps), (1679, 177), "{auto:?}");
    let rk = stats(Method::Rk4 {
        step: Method::RK4_DEFAULT_STEP,
    });
    assert_eq!(
        rk,
        Stats {
            steps: 60_000,
            rhs_evals: 240_001,
            ..Stats::default()
        }
    );
}

#[test]
fn auto_hands_the_stability_bound_tail_to_sdirk4() {
    // Under load DOPRI5's steps are bound by the barely damped hydraulic mode from about
    // 20 ms on; Auto's SDIRK4 steps over it. Over a 2 s horizon that is most of the work.
    let c = Condition::table2(9).unwrap().with_grid(2.0, 1e-3).unwrap();
    let m = Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot).unwrap();
    let t = c.output_times();
    let run = |method| solve(&m, &m.initial_state(), &t, method, &SolveOptions::default());
    let (dp, auto) = (run(Method::Dopri5).unwrap(), run(Method::Auto).unwrap());
    assert!(auto.stats.implicit_steps > 0, "{:?}", auto.stats);
    assert!(
        4 * auto.stats.steps < dp.stats.steps,
        "auto {:?} vs dopri5 {:?}",
        auto.stats,
        dp.stats
    );
    let d = max_diff(&auto.component(0), &dp.component(0));
    assert!(d < 1e-6, "auto and dopri5 differ by {d:e} rad");
}

#[test]
fn an_end_stop_is_a_typed_error() {
    // 170° from φ20 = 14° exceeds φ2max = 178.5°: the piston runs into the end stop.
    let c = Condition::new(170.0, 0.0).unwrap();
    let p = Params::paper();
    assert!(c.validate_for(&p).is_err());
    let m = Model::from_alpha(p.alpha_si(), p.aux_si(), &c, OrificeLaw::SignedRoot);
    for method in [
        Method::Rk4 { step: 1e-5 },
        Method::Dopri5,
        Method::Sdirk4,
        Method::Auto,
    ] {
        match solve(
            &m,
            &m.initial_state(),
            &c.output_times(),
            method,
            &SolveOptions::default(),
        ) {
            Err(SolveError::NonPhysical { t, what }) => {
                assert!(t > 0.05 && t < 0.3, "{method:?}: t = {t}");
                assert!(what.contains("end stop"), "{what}");
            }
            other => panic!("{method:?}: expected an end-stop error, got {other:?}"),
        }
    }
}

/// y' = 1 for t < 0.5, NaN after: no method may return a NaN.
struct GoesNan;
impl OdeSystem for GoesNan {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, t: f64, _y: &[f64], dy: &mut [f64]) {
        dy[0] = if t < 0.5 { 1.0 } else { f64::NAN };
    }
    fn implicit(&self) -> Option<&dyn ImplicitSystem> {
        Some(self)
    }
}
impl ImplicitSystem for GoesNan {
    fn jacobian(&self, _t: f64, _y: &[f64], v: &mut [f64]) {
        v[0] = 0.0;
    }
}

#[test]
fn a_non_finite_right_hand_side_is_a_typed_error() {
    let t = [0.0, 0.25, 1.0];
    let o = SolveOptions::default();
    assert!(matches!(
        solve(&GoesNan, &[0.0], &t, Method::Rk4 { step: 0.01 }, &o),
        Err(SolveError::NonFinite { component: 0, .. })
    ));
    assert!(matches!(
        solve(&GoesNan, &[0.0], &t, Method::Dopri5, &o),
        Err(SolveError::StepSizeUnderflow { t, .. }) if (0.49..0.51).contains(&t)
    ));
    assert!(matches!(
        solve(&GoesNan, &[0.0], &t, Method::Sdirk4, &o),
        Err(SolveError::NewtonFailure { t, .. }) if (0.49..0.51).contains(&t)
    ));
}

#[test]
fn dense_output_matches_stepping_to_each_output() {
    // DOPRI5 interpolates between steps; on a 0.1 ms grid it must agree with the 1 ms
    // grid at shared times to the tolerance.
    let c = Condition::table2(5).unwrap();
    let m = Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot).unwrap();
    let coarse = phi2(&m, &c.output_times(), Method::Dopri5, 1e-10);
    let fine_c = c.with_grid(0.3, 1e-4).unwrap();
    let fine = phi2(&m, &fine_c.output_times(), Method::Dopri5, 1e-10);
    let shared: Vec<f64> = fine.iter().step_by(10).copied().collect();
    assert_eq!(shared.len(), coarse.len());
    assert!(max_diff(&shared, &coarse) < 1e-8);
}

/// y' = −y with no Jacobian: what a user writes to use the explicit methods.
struct RhsOnly;
impl OdeSystem for RhsOnly {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        dy[0] = -y[0];
    }
}

#[test]
fn explicit_methods_need_no_jacobian_and_implicit_ones_say_so() {
    let t = [0.0, 0.5, 1.0];
    let o = SolveOptions::with_rtol(1e-10);
    for m in [Method::Rk4 { step: 1e-3 }, Method::Dopri5, Method::Dop853] {
        let s = solve(&RhsOnly, &[1.0], &t, m, &o).unwrap();
        assert!((s.final_state()[0] - (-1.0f64).exp()).abs() < 1e-9, "{m:?}");
    }
    for m in [Method::Sdirk4, Method::Auto] {
        match solve(&RhsOnly, &[1.0], &t, m, &o) {
            Err(SolveError::InvalidOption {
                field: "method",
                allowed,
                ..
            }) => assert!(allowed.contains("ImplicitSystem"), "{allowed}"),
            other => panic!("{m:?}: expected a refusal, got {other:?}"),
        }
    }
}

#[test]
fn a_too_stiff_explicit_solve_stops_early_and_suggests_auto() {
    // β_e = 1e20 (refused in a parameter file, built here unvalidated) puts the hydraulic
    // mode at ~6e9 rad/s: the explicit methods must stop within their first window of
    // steps with TooStiff, not grind through max_steps; Auto steps over it.
    let c = Condition::table2(9).unwrap();
    let p = Params::paper();
    let mut alpha = p.alpha_si();
    alpha[hhra::params::ParamId::BetaE.index()] = 1e20;
    let m = Model::from_alpha(alpha, p.aux_si(), &c, OrificeLaw::SignedRoot);
    let o = SolveOptions::default();
    for method in [Method::Dopri5, Method::Dop853] {
        match solve(&m, &m.initial_state(), &c.output_times(), method, &o) {
            Err(e @ SolveError::TooStiff { .. }) => {
                let SolveError::TooStiff { t, projected, .. } = &e else {
                    unreachable!()
                };
                assert!(*t < 1e-3 && *projected > 2e7, "{method:?}: {e}");
                assert!(e.to_string().contains("--method auto"), "{e}");
            }
            other => panic!("{method:?}: expected TooStiff, got {other:?}"),
        }
    }
    // the nominal actuator, whose Δ = 0 crossings collapse the step briefly, is not stiff
    // by this test at any of the nine conditions
    for n in 1..=9 {
        let c = Condition::table2(n).unwrap();
        let m = Model::new(&p, &c, OrificeLaw::SignedRoot).unwrap();
        let o = SolveOptions::with_rtol(1e-11);
        for method in [Method::Dopri5, Method::Dop853] {
            let r = solve(&m, &m.initial_state(), &c.output_times(), method, &o);
            assert!(
                !matches!(r, Err(SolveError::TooStiff { .. })),
                "condition {n}, {method:?}: {r:?}"
            );
        }
    }
}
