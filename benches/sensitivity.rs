//! All 23 sensitivity trajectories and I_E for all nine conditions at rtol 1e-8, per
//! method and right-hand-side evaluation, against brute-force central differences (47
//! state solves per condition), in one run. Run with `cargo bench --bench sensitivity`.
//!
//! Before the timings it prints, per variant, the work (steps, RHS and Jacobian
//! evaluations) and the accuracy reached: the largest relative I_E error over the
//! parameters whose I_E is at least 1e-6 of the top one, against a tight run (DOPRI5 at
//! rtol 1e-11, which agrees with central differences to 1e-5).
//!
//! `study_first_order_nine_conditions` times the library's whole first-order study
//! ([`hhra::study::Study::run`]) with its conditions in parallel against one after another.

use criterion::{Criterion, criterion_group, criterion_main};
use hhra::prelude::*;
use hhra::sensitivity::finite_difference::central_difference;
use hhra::sensitivity::{
    ErrorControl, RhsEvaluation, Sensitivities, SensitivityOptions, first_order,
};
use std::hint::black_box;

struct Case {
    name: &'static str,
    options: SensitivityOptions,
    brute_force: bool,
}

fn cases() -> Vec<Case> {
    let base = SensitivityOptions {
        method: Method::Dopri5, // rtol 1e-8, directional
        ..SensitivityOptions::default()
    };
    let at = |method, rtol: f64| SensitivityOptions {
        method,
        solve: SolveOptions::with_rtol(rtol),
        ..base.clone()
    };
    let case = |name, options| Case {
        name,
        options,
        brute_force: false,
    };
    let fd = |name, method, rtol: f64| Case {
        name,
        options: at(method, rtol),
        brute_force: true,
    };
    let with = |method, evaluation| SensitivityOptions {
        method,
        evaluation,
        ..base.clone()
    };
    vec![
        case("dop853_directional", at(Method::Dop853, 1e-8)),
        case("auto_directional", at(Method::Auto, 1e-8)),
        case("dopri5_directional", base.clone()),
        case(
            "dopri5_coloured_jacobians",
            with(Method::Dopri5, RhsEvaluation::ColouredJacobians),
        ),
        case(
            "dopri5_uncoloured_jacobians",
            with(Method::Dopri5, RhsEvaluation::Jacobians),
        ),
        case(
            "sdirk4_staggered",
            with(Method::Sdirk4, RhsEvaluation::ColouredJacobians),
        ),
        case(
            "rk4_5us_directional",
            with(Method::Rk4 { step: 5e-6 }, RhsEvaluation::Directional),
        ),
        case(
            "dopri5_directional_states_only",
            SensitivityOptions {
                error_control: ErrorControl::StatesOnly,
                ..base.clone()
            },
        ),
        // Central differences (relative step 1e-4) of re-simulations (47 solves per
        // condition) with DOPRI5 and with DOP853 at rtol 1e-8, 1e-9 and 1e-10; the
        // sensitivity solvers again at other tolerances, so that equal accuracies can be
        // compared (the printed errors).
        fd("central_differences_rtol1e-8", Method::Dopri5, 1e-8),
        fd("central_differences_rtol1e-9", Method::Dopri5, 1e-9),
        fd("central_differences_rtol1e-10", Method::Dopri5, 1e-10),
        fd("central_differences_dop853_rtol1e-8", Method::Dop853, 1e-8),
        fd("central_differences_dop853_rtol1e-9", Method::Dop853, 1e-9),
        fd(
            "central_differences_dop853_rtol1e-10",
            Method::Dop853,
            1e-10,
        ),
        case("dop853_directional_rtol1e-7", at(Method::Dop853, 1e-7)),
        case("dop853_directional_rtol3e-8", at(Method::Dop853, 3e-8)),
        case("dop853_directional_rtol5e-9", at(Method::Dop853, 5e-9)),
        case("dop853_directional_rtol1e-9", at(Method::Dop853, 1e-9)),
        case("dop853_directional_rtol1e-10", at(Method::Dop853, 1e-10)),
        // Auto at the accuracy central differences reach at rtol 1e-8 (1.6e-3).
        case("auto_directional_rtol3e-8", at(Method::Auto, 3e-8)),
        case("auto_directional_rtol1e-9", at(Method::Auto, 1e-9)),
        case("auto_directional_rtol1e-10", at(Method::Auto, 1e-10)),
        case("dopri5_directional_rtol1e-9", at(Method::Dopri5, 1e-9)),
        case("dopri5_directional_rtol1e-10", at(Method::Dopri5, 1e-10)),
    ]
}

fn run(case: &Case, problems: &[(Model, Vec<f64>)]) -> Vec<Sensitivities> {
    problems
        .iter()
        .map(|(m, t)| {
            if case.brute_force {
                central_difference(m, &ParamId::ALL, 1e-4, t, &case.options).unwrap()
            } else {
                first_order(m, &ParamId::ALL, t, &case.options).unwrap()
            }
        })
        .collect()
}

fn worst_error(runs: &[Sensitivities], reference: &[Sensitivities]) -> f64 {
    runs.iter()
        .zip(reference)
        .flat_map(|(s, r)| {
            let top = r.ie.iter().cloned().fold(0.0, f64::max);
            s.ie.iter()
                .zip(&r.ie)
                .filter(move |(_, b)| **b >= 1e-6 * top)
                .map(|(a, b)| ((a - b) / b).abs())
                .collect::<Vec<_>>()
        })
        .fold(0.0, f64::max)
}

/// The paper's model in each of Table 2's nine conditions, with its output times.
fn nine_conditions() -> Vec<(Model, Vec<f64>)> {
    Condition::all()
        .iter()
        .map(|cond| {
            let m = Model::new(&Params::paper(), cond, OrificeLaw::SignedRoot).unwrap();
            (m, cond.output_times())
        })
        .collect()
}

fn sensitivity(c: &mut Criterion) {
    let problems = nine_conditions();
    let tight = SensitivityOptions {
        method: Method::Dopri5,
        solve: SolveOptions::with_rtol(1e-11),
        ..SensitivityOptions::default()
    };
    let reference = run(
        &Case {
            name: "reference",
            options: tight,
            brute_force: false,
        },
        &problems,
    );
    let cases = cases();
    for case in &cases {
        let runs = run(case, &problems);
        let sum = |f: fn(&Sensitivities) -> usize| runs.iter().map(f).sum::<usize>();
        eprintln!(
            "{:>30}: {:>7} steps ({:>5} implicit), {:>8} RHS, {:>7} Jacobians, {:>6} LU over 9 conditions; worst I_E error {:.1e}",
            case.name,
            sum(|s| s.stats.steps),
            sum(|s| s.stats.implicit_steps),
            sum(|s| s.stats.rhs_evals),
            sum(|s| s.stats.jacobian_evals),
            sum(|s| s.stats.lu_factorizations),
            worst_error(&runs, &reference)
        );
    }
    let mut group = c.benchmark_group("sensitivity_all_nine_conditions");
    group.sample_size(10);
    for case in &cases {
        group.bench_function(case.name, |b| b.iter(|| run(black_box(case), &problems)));
    }
    group.finish();
}

/// Condition 9 over a 2 s horizon, where the stability-bound tail is most of DOPRI5's work.
fn long_horizon(c: &mut Criterion) {
    let cond = Condition::table2(9).unwrap().with_grid(2.0, 1e-3).unwrap();
    let model = Model::new(&Params::paper(), &cond, OrificeLaw::SignedRoot).unwrap();
    let t = cond.output_times();
    let mut group = c.benchmark_group("sensitivity_condition9_2s");
    group.sample_size(10);
    for method in [Method::Dop853, Method::Auto, Method::Dopri5] {
        let o = SensitivityOptions {
            method,
            ..SensitivityOptions::default()
        };
        let s = first_order(&model, &ParamId::ALL, &t, &o).unwrap();
        eprintln!(
            "2 s, {}: {} steps ({} implicit)",
            method.name(),
            s.stats.steps,
            s.stats.implicit_steps
        );
        group.bench_function(method.name(), |b| {
            b.iter(|| first_order(black_box(&model), &ParamId::ALL, &t, &o).unwrap())
        });
    }
    group.finish();
}

/// The library's first-order study of the nine conditions (responses, metrics, all 23
/// sensitivities, rise-time changes and the verification re-simulations, default options),
/// its conditions in parallel on rayon's threads against the same conditions one after
/// another (each studied alone), in one run.
fn study(c: &mut Criterion) {
    use hhra::study::Study;
    let params = Params::paper();
    let conditions = Condition::all();
    let options = SensitivityOptions::default();
    let mut group = c.benchmark_group("study_first_order_nine_conditions");
    group.sample_size(20);
    group.bench_function("one_after_another", |b| {
        b.iter(|| {
            conditions
                .iter()
                .map(|c| Study::run(&params, std::slice::from_ref(c), &options, |_, _| {}).unwrap())
                .collect::<Vec<_>>()
        })
    });
    group.bench_function("in_parallel", |b| {
        b.iter(|| Study::run(black_box(&params), &conditions, &options, |_, _| {}).unwrap())
    });
    group.finish();
}

/// The first-order sensitivities of all 23 parameters in the nine conditions (default
/// options, DOP853), one condition after another on one thread against the nine in
/// parallel on rayon's threads, as [`hhra::study::Study::run`] runs its conditions (each
/// condition's solve on one thread: the same bits either way).
fn first_order_nine(c: &mut Criterion) {
    use rayon::prelude::*;
    let problems = nine_conditions();
    let options = SensitivityOptions::default();
    let solve = |(m, t): &(Model, Vec<f64>)| first_order(m, &ParamId::ALL, t, &options).unwrap();
    let mut group = c.benchmark_group("first_order_nine_conditions");
    group.sample_size(20);
    group.bench_function("one_after_another", |b| {
        b.iter(|| black_box(&problems).iter().map(solve).collect::<Vec<_>>())
    });
    group.bench_function("in_parallel", |b| {
        b.iter(|| {
            black_box(&problems)
                .par_iter()
                .map(solve)
                .collect::<Vec<_>>()
        })
    });
    group.finish();
}

criterion_group!(benches, sensitivity, long_horizon, study, first_order_nine);
criterion_main!(benches);
