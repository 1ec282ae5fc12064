//! All 23 sensitivity trajectories and I_E for all nine conditions at rtol 1e-8, per
//! method and right-hand-side evaluation, against brute-force central differences (47
//! state solves per condition), in one run. Run with `cargo bench --bench sensitivity`.
//!
//! Before the timings it prints, per variant, the work (steps, RHS and Jacobian
//! evaluations) and the accuracy reached: the largest relative I_E error over the
//! parameters whose I_E is at least 1e-6 of the top one, against a tight run (DOPRI5 at
//! rtol 1e-11, which agrees with central differences to 1e-5).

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
    let base = SensitivityOptions::default(); // DOPRI5, rtol 1e-8, directional
    let at = |rtol: f64| SensitivityOptions {
        solve: SolveOptions::with_rtol(rtol),
        ..base.clone()
    };
    let fd = |rtol: f64| Case {
        name: match rtol {
            1e-8 => "central_differences_rtol1e-8",
            1e-9 => "central_differences_rtol1e-9",
            _ => "central_differences_rtol1e-10",
        },
        options: at(rtol),
        brute_force: true,
    };
    let with = |method, evaluation| SensitivityOptions {
        method,
        evaluation,
        ..base.clone()
    };
    vec![
        Case {
            name: "dopri5_directional",
            options: base.clone(),
            brute_force: false,
        },
        Case {
            name: "dopri5_coloured_jacobians",
            options: with(Method::Dopri5, RhsEvaluation::ColouredJacobians),
            brute_force: false,
        },
        Case {
            name: "dopri5_uncoloured_jacobians",
            options: with(Method::Dopri5, RhsEvaluation::Jacobians),
            brute_force: false,
        },
        Case {
            name: "sdirk4_staggered",
            options: with(Method::Sdirk4, RhsEvaluation::ColouredJacobians),
            brute_force: false,
        },
        Case {
            name: "rk4_5us_directional",
            options: with(Method::Rk4 { step: 5e-6 }, RhsEvaluation::Directional),
            brute_force: false,
        },
        Case {
            name: "dopri5_directional_states_only",
            options: SensitivityOptions {
                error_control: ErrorControl::StatesOnly,
                ..base.clone()
            },
            brute_force: false,
        },
        // Central differences (relative step 1e-4) of DOPRI5 re-simulations (47 solves
        // per condition) at rtol 1e-8, 1e-9 and 1e-10; the sensitivity solver again at
        // 1e-9 and 1e-10, so that equal accuracies can be compared (the printed errors).
        fd(1e-8),
        fd(1e-9),
        fd(1e-10),
        Case {
            name: "dopri5_directional_rtol1e-9",
            options: at(1e-9),
            brute_force: false,
        },
        Case {
            name: "dopri5_directional_rtol1e-10",
            options: at(1e-10),
            brute_force: false,
        },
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

fn sensitivity(c: &mut Criterion) {
    let problems: Vec<(Model, Vec<f64>)> = Condition::all()
        .iter()
        .map(|cond| {
            let m = Model::new(&Params::paper(), cond, OrificeLaw::SignedRoot).unwrap();
            (m, cond.output_times())
        })
        .collect();
    let tight = SensitivityOptions {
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
            "{:>28}: {:>7} steps, {:>8} RHS, {:>7} Jacobians, {:>6} LU over 9 conditions; worst I_E error {:.1e}",
            case.name,
            sum(|s| s.stats.steps),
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

criterion_group!(benches, sensitivity);
criterion_main!(benches);
