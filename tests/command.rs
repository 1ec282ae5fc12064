//! Commands other than the step: their responses and sensitivities against re-simulation,
//! a profile against the signal it samples, and the refusals.

use ParamId::*;
use hhra::command::{Command, Profile};
use hhra::condition::Condition;
use hhra::error::ConditionError;
use hhra::model::{Model, OrificeLaw};
use hhra::params::{ParamId, Params};
use hhra::sensitivity::finite_difference::central_difference;
use hhra::sensitivity::second_order::{SecondOrderOptions, second_order};
use hhra::sensitivity::{Sensitivities, SensitivityOptions, first_order};
use hhra::solver::{Method, SolveOptions, solve};
use std::sync::Arc;

fn options(method: Method, rtol: f64) -> SensitivityOptions {
    SensitivityOptions {
        method,
        solve: SolveOptions::with_rtol(rtol),
        ..SensitivityOptions::default()
    }
}

fn condition(command: Command) -> Condition {
    Condition::table2(9).unwrap().with_command(command).unwrap()
}

fn model(c: &Condition) -> Model {
    Model::new(&Params::paper(), c, OrificeLaw::SignedRoot).unwrap()
}

/// Each parameter's λ_1 of `s` within `tol` of its peak of `reference`'s, everywhere.
fn assert_lambda_matches(s: &Sensitivities, reference: &Sensitivities, tol: f64, what: &str) {
    for j in 0..ParamId::ALL.len() {
        let peak = reference.lambda[j]
            .iter()
            .fold(0.0_f64, |a, x| a.max(x[0].abs()));
        let dev = s.lambda[j]
            .iter()
            .zip(&reference.lambda[j])
            .fold(0.0_f64, |a, (x, r)| a.max((x[0] - r[0]).abs()));
        assert!(
            dev <= tol * peak,
            "{what}, {:?}: λ off by {:e} of its peak",
            ParamId::ALL[j],
            dev / peak
        );
    }
}

fn phi2(c: &Condition, rtol: f64) -> Vec<f64> {
    let m = model(c);
    solve(
        &m,
        &m.initial_state(),
        &c.output_times(),
        Method::Dopri5,
        &SolveOptions::with_rtol(rtol),
    )
    .unwrap()
    .component(0)
}

/// A profile that holds 0 for 50 ms and then steps to 135° gives the step response 50 ms
/// late: at no load the actuator rests at u = 0, and the model is autonomous under a held
/// command, so φ2(t) = φ2_step(t − 0.05). (A profile at the step's constant value would
/// compute the step's numbers bitwise, by construction: no test.)
#[test]
fn a_delayed_step_profile_gives_the_step_response_delayed() {
    let step = Condition::table2(3).unwrap();
    let a = step.amplitude_rad();
    let profile = Profile::parse(&format!(
        "t_s,u_rad\n0,0\n0.05,0\n0.050000001,{a:e}\n0.3,{a:e}\n"
    ))
    .unwrap();
    let delayed = step
        .clone()
        .with_command(Command::Profile(Arc::new(profile)))
        .unwrap();
    assert_eq!(delayed.amplitude_deg, step.amplitude_deg);
    let (x, y) = (phi2(&step, 1e-10), phi2(&delayed, 1e-10));
    // the output grid is 1 ms: sample k of the delayed run is sample k − 50 of the step's
    assert!(
        y[..50].iter().all(|v| v.abs() < 1e-12),
        "it moved before the step"
    );
    let worst = (50..y.len()).fold(0.0_f64, |m, k| m.max((y[k] - x[k - 50]).abs()));
    assert!(worst <= 1e-6, "delayed profile vs step: {worst:e} rad");
    assert!((y[150] - x[150]).abs() > 0.1, "the delay shows");
}

#[test]
fn a_profile_interpolates_the_signal_it_samples() {
    // a ramp at 900°/s to 135°: corners at 0 and 0.15 s, so three rows sample it exactly;
    // and a sine sampled every 0.1 ms, whose interpolation error (A ω² h²/8 = 1.7e-5 rad
    // at 20 Hz, 2°) bounds the response's difference
    let ramp = condition(Command::Ramp { rate_deg_s: 900.0 });
    let a = ramp.amplitude_rad();
    let rows = Profile::parse(&format!("t_s,u_rad\n0,0\n0.15,{a:e}\n0.3,{a:e}\n")).unwrap();
    let sampled = condition(Command::Profile(Arc::new(rows)));
    let (x, y) = (phi2(&ramp, 1e-9), phi2(&sampled, 1e-9));
    let worst = x
        .iter()
        .zip(&y)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(worst <= 1e-8, "ramp vs its profile: {worst:e} rad");
    // the response does follow the ramp: it is not the step's
    let step = phi2(&Condition::table2(9).unwrap(), 1e-9);
    assert!((x[50] - step[50]).abs() > 0.1, "{} vs {}", x[50], step[50]);

    let sine = Command::sine(2.0, 20.0, 45.0);
    let (t, u): (Vec<f64>, Vec<f64>) = (0..=3000)
        .map(|k| {
            let t = k as f64 * 1e-4;
            (t, sine.at(t, 0.0))
        })
        .unzip();
    let sampled = condition(Command::Profile(Arc::new(Profile::new(t, u).unwrap())));
    let (x, y) = (phi2(&condition(sine), 1e-9), phi2(&sampled, 1e-9));
    let worst = x
        .iter()
        .zip(&y)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(worst <= 1.7e-5, "sine vs its samples: {worst:e} rad");
}

#[test]
fn sensitivities_under_a_sine_and_a_ramp_match_resimulation() {
    for command in [
        Command::sine(2.0, 10.0, 45.0),
        Command::Ramp { rate_deg_s: 900.0 },
        Command::Chirp {
            amplitude_deg: 3.0,
            f0_hz: 2.0,
            f1_hz: 40.0,
            offset_deg: 60.0,
            duration_s: 0.3,
        },
    ] {
        let c = condition(command);
        let m = model(&c);
        let t = c.output_times();
        let reference =
            central_difference(&m, &ParamId::ALL, 1e-6, &t, &options(Method::Dopri5, 1e-11))
                .unwrap();
        for method in [Method::Dop853, Method::Sdirk4, Method::Auto] {
            let s = first_order(&m, &ParamId::ALL, &t, &options(method, 1e-9)).unwrap();
            assert_lambda_matches(&s, &reference, 1e-4, &format!("{}, {method:?}", c.label()));
        }
    }
}

#[test]
fn second_order_under_a_sine_matches_differences_of_the_first() {
    let c = condition(Command::sine(2.0, 10.0, 45.0));
    let m = model(&c);
    let params = [Kd, Ap, BetaE];
    // the valve reverses 6 times: at each reversal ∂f/∂x jumps, and a difference of λ
    // across it is first-order accurate in its step. At the default step (7e-4, chosen on
    // steps, where x_v changes sign at most once) μ(K_d, K_d) is 1.0e-2 of its peak off
    // after the reversals begin, which fails the bar below; at 1e-4 it is 4.5e-5, and the
    // worst pair, K_d–β_e, 7.3e-3 (measured; the reference's own step 1e-5 instead of 1e-4
    // moves that by 1e-3). Under a sine the second order is a percent-level estimate.
    let o = SecondOrderOptions::for_condition(&c);
    assert_eq!(o.step, SecondOrderOptions::REVERSING_STEP);
    assert_mu_matches(&m, &params, &o, 8e-3);
}

/// μ_ij of [`second_order`] within `tol` of its peak of central differences ∂λ_i/∂α_j of
/// the first-order solver (DOPRI5 at rtol 1e-11, relative step 1e-4), for every pair.
fn assert_mu_matches(m: &Model, params: &[ParamId], o: &SecondOrderOptions, tol: f64) {
    for ((pi, pj), error) in mu_errors(m, params, o) {
        assert!(
            error <= tol,
            "μ({pi:?}, {pj:?}) off by {error:e} of its peak"
        );
    }
}

/// Each pair's max|μ_ij − ∂λ_i/∂α_j| over time, relative to the differences' peak (the
/// reference of [`assert_mu_matches`]).
fn mu_errors(
    m: &Model,
    params: &[ParamId],
    o: &SecondOrderOptions,
) -> Vec<((ParamId, ParamId), f64)> {
    let t = m.condition().output_times();
    let h2 = second_order(m, params, &t, o).unwrap();
    let mut errors = Vec::new();
    for (j, pj) in params.iter().enumerate() {
        let h = 1e-4 * m.alpha()[pj.index()];
        let at = |sign: f64| {
            let mut a = *m.alpha();
            a[pj.index()] += sign * h;
            let mm = Model::from_alpha(a, *m.aux(), m.condition(), m.law());
            first_order(&mm, params, &t, &options(Method::Dopri5, 1e-11)).unwrap()
        };
        let (plus, minus) = (at(1.0), at(-1.0));
        for (i, pi) in params.iter().enumerate() {
            let fd: Vec<f64> = (0..t.len())
                .map(|k| (plus.lambda[i][k][0] - minus.lambda[i][k][0]) / (2.0 * h))
                .collect();
            let peak = fd.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            let dev = h2
                .mu(i, j)
                .iter()
                .zip(&fd)
                .fold(0.0_f64, |a, (x, r)| a.max((x[0] - r).abs()));
            eprintln!("μ({pi:?}, {pj:?}): {:.2e} of its peak", dev / peak);
            errors.push(((*pi, *pj), dev / peak));
        }
    }
    errors
}

#[test]
fn commands_the_grid_or_the_stroke_cannot_hold_are_refused() {
    // 600 Hz on the 1 ms grid: below two samples a period
    let e = Condition::table2(1)
        .unwrap()
        .with_command(Command::sine(1.0, 600.0, 45.0))
        .unwrap_err();
    assert!(
        matches!(
            e,
            ConditionError::OutOfRange {
                field: "output_dt_s",
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("cannot resolve"), "{e}");
    // a sine about 160° swinging 10° leaves the 164.5° of stroke above φ20
    let c = Condition::table2(1)
        .unwrap()
        .with_command(Command::sine(10.0, 5.0, 160.0))
        .unwrap();
    let e = Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot).unwrap_err();
    assert!(e.to_string().contains("`command` = 170"), "{e}");
    assert!(e.to_string().contains("stroke"), "{e}");
    // a chirp whose end frequency the grid cannot hold
    let e = Condition::table2(1)
        .unwrap()
        .with_command(
            Command::parse("chirp:amp_deg=1,f0_hz=1,f1_hz=900,offset_deg=45", 0.3).unwrap(),
        )
        .unwrap_err();
    assert!(e.to_string().contains("900 Hz"), "{e}");
}

/// 135° against a load that falls from 200 to 50 N·m over 50 ms from t = 0.1 s.
fn falling_load() -> Condition {
    Condition::table2(9)
        .unwrap()
        .with_load_profile(load_profile(
            "t_s,t_l_nm\n0,200\n0.1,200\n0.15,50\n0.3,50\n",
        ))
        .unwrap()
}

fn load_profile(text: &str) -> Arc<Profile> {
    Arc::new(Profile::parse_with(text, Profile::LOAD_HEADER).unwrap())
}

/// A load that drops from 200 to 100 N·m at t0 = 0.12 s gives, after t0, the response of
/// the model at a constant 100 N·m continued from the state the 200 N·m response reached at
/// t0: D of eq. (12) is affine in T_l, so the profile's term −(Q1 + Q2)/A (T_l(t) − T_l(0))
/// on top of T_l(0) is the constant-load model at T_l(t). (A profile at the condition's
/// constant load skips the term, the same bits by construction: no test.)
#[test]
fn a_load_step_continues_as_the_constant_load_model() {
    let heavy = Condition::table2(9).unwrap();
    let profiled = heavy
        .clone()
        .with_load_profile(load_profile(
            "t_s,t_l_nm\n0,200\n0.12,200\n0.120000001,100\n0.3,100\n",
        ))
        .unwrap();
    let opts = SolveOptions::with_rtol(1e-10);
    let run = |c: &Condition, y0: &[f64], t: &[f64]| {
        let m = model(c);
        solve(&m, y0, t, Method::Dop853, &opts).unwrap()
    };
    let before: Vec<f64> = (0..=120).map(|k| k as f64 * 1e-3).collect();
    let after: Vec<f64> = (120..=300).map(|k| k as f64 * 1e-3).collect();
    let first = run(&heavy, &model(&heavy).initial_state(), &before);
    let at_t0 = first.state(first.t.len() - 1).to_vec();
    let light = Condition::new(heavy.amplitude_deg, 100.0).unwrap();
    let continued = run(&light, &at_t0, &after);
    let whole = run(
        &profiled,
        &model(&profiled).initial_state(),
        &profiled.output_times(),
    );
    let phi = whole.component(0);
    let worst = (0..after.len()).fold(0.0_f64, |m, k| {
        m.max((phi[120 + k] - continued.component(0)[k]).abs())
    });
    assert!(
        worst <= 1e-6,
        "load step vs the 100 N·m model: {worst:e} rad"
    );
    // and the drop shows: the 200 N·m response ends elsewhere
    let heavy_end = *run(
        &heavy,
        &model(&heavy).initial_state(),
        &heavy.output_times(),
    )
    .component(0)
    .last()
    .unwrap();
    assert!(
        (phi[300] - heavy_end).abs() > 1e-4,
        "{} vs {heavy_end}",
        phi[300]
    );
}

#[test]
fn sensitivities_under_a_load_profile_match_resimulation() {
    let c = falling_load();
    let m = model(&c);
    let t = c.output_times();
    // the load does move the response
    let constant = phi2(&Condition::table2(9).unwrap(), 1e-9);
    let moved = phi2(&c, 1e-9);
    assert!(
        (constant[300] - moved[300]).abs() > 1e-3,
        "{} vs {}",
        constant[300],
        moved[300]
    );
    let reference =
        central_difference(&m, &ParamId::ALL, 1e-6, &t, &options(Method::Dopri5, 1e-11)).unwrap();
    for (method, evaluation) in [
        (
            Method::Dop853,
            hhra::sensitivity::RhsEvaluation::Directional,
        ),
        (
            Method::Dop853,
            hhra::sensitivity::RhsEvaluation::ColouredJacobians,
        ),
        (
            Method::Sdirk4,
            hhra::sensitivity::RhsEvaluation::Directional,
        ),
        (Method::Auto, hhra::sensitivity::RhsEvaluation::Directional),
    ] {
        let o = SensitivityOptions {
            evaluation,
            ..options(method, 1e-9)
        };
        let s = first_order(&m, &ParamId::ALL, &t, &o).unwrap();
        assert_lambda_matches(&s, &reference, 1e-4, &format!("{method:?} {evaluation:?}"));
    }
    // a profile with the command's header is not a load profile
    let e = Profile::parse_with("t_s,u_rad\n0,0\n1,1\n", Profile::LOAD_HEADER).unwrap_err();
    assert!(e.to_string().contains("t_s,t_l_nm"), "{e}");
}

/// Under a load profile the Hessian columns move the load's slope (Q1 + Q2)/A as a
/// sixteenth coordinate: ψ1, μ2 (through Q1, Q2) and J1, S1 (through A) reach the load's
/// change through it, A_p, K_d and β_e not at all. At the profile's step (3e-4) the worst
/// pair is 6.4e-3 of its peak (K_d–β_e); the default 7e-4 leaves 3.4e-2 there, above the
/// bar.
#[test]
fn second_order_under_a_load_profile_matches_differences_of_the_first() {
    let c = falling_load();
    let m = model(&c);
    assert_eq!(m.active_coordinates().len(), hhra::model::N_ACTIVE);
    let o = SecondOrderOptions::for_condition(&c);
    assert_eq!(o.step, SecondOrderOptions::LOAD_PROFILE_STEP);
    assert_mu_matches(&m, &[Psi1, J1, Kd, S1, BetaE, Ap, Mu2], &o, 1e-2);
    // why the profile has a step of its own: the default misses the bar
    let default = mu_errors(&m, &[Kd, BetaE], &SecondOrderOptions::default());
    let worst = default.iter().fold(0.0_f64, |a, (_, e)| a.max(*e));
    assert!(worst > 1e-2, "the default step's worst is {worst:e}");
}
