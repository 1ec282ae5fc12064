//! One nominal step response of condition 9 per method, at rtol 1e-8; RK4 with the fixed
//! step that reaches the same accuracy (5e-6 s: 6e-8 rad against a rtol-1e-13 reference,
//! where DOPRI5 at rtol 1e-8 reaches 4e-8 rad). Run with `cargo bench --bench solve`.
//! The work (steps, RHS evaluations) and the accuracy are printed before the timings.

use criterion::{Criterion, criterion_group, criterion_main};
use hhra::prelude::*;
use std::hint::black_box;

fn step_response(c: &mut Criterion) {
    let cond = Condition::table2(9).unwrap();
    let model = Model::new(&Params::paper(), &cond, OrificeLaw::SignedRoot).unwrap();
    let t = cond.output_times();
    let x0 = model.initial_state();
    let options = SolveOptions::with_rtol(1e-8);
    let reference = solve(
        &model,
        &x0,
        &t,
        Method::Dopri5,
        &SolveOptions::with_rtol(1e-13),
    )
    .unwrap()
    .component(0);
    let methods = [
        Method::Rk4 {
            step: Method::RK4_DEFAULT_STEP,
        },
        Method::Dopri5,
        Method::Dop853,
        Method::Sdirk4,
        Method::Auto,
    ];
    for m in methods {
        let s = solve(&model, &x0, &t, m, &options).unwrap();
        let err = s
            .component(0)
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{:>7}: {:>6} steps, {:>4} rejected, {:>7} RHS, {:>5} Jacobians, {:>5} LU; max |φ2 error| {err:.1e} rad",
            m.name(),
            s.stats.steps,
            s.stats.rejected_steps,
            s.stats.rhs_evals,
            s.stats.jacobian_evals,
            s.stats.lu_factorizations
        );
    }
    let mut group = c.benchmark_group("step_response_condition9");
    for m in methods {
        group.bench_function(m.name(), |b| {
            b.iter(|| solve(black_box(&model), &x0, &t, m, &options).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, step_response);
criterion_main!(benches);
