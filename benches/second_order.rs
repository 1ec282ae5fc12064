//! All 276 second-order pairs of condition 9 (the Hessian columns of the 23 parameters):
//! the default (DOP853 at rtol 3e-10), DOPRI5 at the same accuracy (rtol 1e-10, the
//! default before DOP853), and both at rtol 1e-8; beside the first-order solve they build
//! on. Run with `cargo bench --bench second_order`.

use criterion::{Criterion, criterion_group, criterion_main};
use hhra::prelude::*;
use hhra::sensitivity::second_order::{SecondOrderOptions, second_order};
use hhra::sensitivity::{SensitivityOptions, first_order};
use std::hint::black_box;

fn hessian(c: &mut Criterion) {
    let cond = Condition::table2(9).unwrap();
    let model = Model::new(&Params::paper(), &cond, OrificeLaw::SignedRoot).unwrap();
    let t = cond.output_times();
    let at = |method, rtol: f64| SecondOrderOptions {
        first: SensitivityOptions {
            method,
            solve: SolveOptions::with_rtol(rtol),
            ..SensitivityOptions::default()
        },
        ..SecondOrderOptions::default()
    };
    let cases = [
        (Method::Dop853, 3e-10),
        (Method::Dopri5, 1e-10),
        (Method::Dop853, 1e-8),
        (Method::Dopri5, 1e-8),
    ];
    for (method, rtol) in cases {
        let so = second_order(&model, &ParamId::ALL, &t, &at(method, rtol)).unwrap();
        eprintln!(
            "{} rtol {rtol:e}: {} steps, {} RHS over 23 columns; columns agree to {:.1e}; {} floats stored",
            method.name(),
            so.stats.steps,
            so.stats.rhs_evals,
            so.asymmetry,
            so.mu.len() * t.len() * 6
        );
    }
    let mut group = c.benchmark_group("second_order_condition9");
    group.sample_size(10);
    let first = at(Method::Dop853, 3e-10).first;
    group.bench_function("first_order_23_dop853_rtol3e-10", |b| {
        b.iter(|| first_order(black_box(&model), &ParamId::ALL, &t, &first).unwrap())
    });
    for (method, rtol) in cases {
        let o = at(method, rtol);
        let name = format!("all_276_pairs_{}_rtol{rtol:e}", method.name());
        group.bench_function(name, |b| {
            b.iter(|| second_order(black_box(&model), &ParamId::ALL, &t, &o).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, hessian);
criterion_main!(benches);
