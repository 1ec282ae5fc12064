//! All 276 second-order pairs of condition 9 (the Hessian columns of the 23 parameters),
//! at the tolerance of the accuracy tests (rtol 1e-10) and at rtol 1e-8, beside the
//! first-order solve they build on. Run with `cargo bench --bench second_order`.

use criterion::{Criterion, criterion_group, criterion_main};
use hhra::prelude::*;
use hhra::sensitivity::second_order::{SecondOrderOptions, second_order};
use hhra::sensitivity::{SensitivityOptions, first_order};
use std::hint::black_box;

fn hessian(c: &mut Criterion) {
    let cond = Condition::table2(9).unwrap();
    let model = Model::new(&Params::paper(), &cond, OrificeLaw::SignedRoot).unwrap();
    let t = cond.output_times();
    let at = |rtol: f64| SecondOrderOptions {
        first: SensitivityOptions {
            method: Method::Dopri5,
            solve: SolveOptions::with_rtol(rtol),
            ..SensitivityOptions::default()
        },
        ..SecondOrderOptions::default()
    };
    for rtol in [1e-10, 1e-8] {
        let so = second_order(&model, &ParamId::ALL, &t, &at(rtol)).unwrap();
        eprintln!(
            "rtol {rtol:e}: {} steps, {} RHS over 23 columns; columns agree to {:.1e}; {} floats stored",
            so.stats.steps,
            so.stats.rhs_evals,
            so.asymmetry,
            so.mu.len() * t.len() * 6
        );
    }
    let mut group = c.benchmark_group("second_order_condition9");
    group.sample_size(10);
    group.bench_function("first_order_23_rtol1e-10", |b| {
        b.iter(|| first_order(black_box(&model), &ParamId::ALL, &t, &at(1e-10).first).unwrap())
    });
    for rtol in [1e-10, 1e-8] {
        let o = at(rtol);
        group.bench_function(format!("all_276_pairs_rtol{rtol:e}"), |b| {
            b.iter(|| second_order(black_box(&model), &ParamId::ALL, &t, &o).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, hessian);
criterion_main!(benches);
