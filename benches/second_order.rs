//! All 276 second-order pairs of condition 9: the default (16 Hessian columns, DOP853 at
//! rtol 3e-9, η = 7e-4), the same at the tighter rtol 3e-10 and η = 1e-3 (the settings
//! before the columns were grouped), DOPRI5, and two baselines measured in the same run:
//! the first-order solve the Hessian builds on, and the brute-force Hessian of central
//! differences of 46 separately solved first-order systems (23 parameters × 2, the same
//! method and tolerance). Run with `cargo bench --bench second_order`.

use criterion::{Criterion, criterion_group, criterion_main};
use hhra::prelude::*;
use hhra::sensitivity::second_order::{SecondOrderOptions, second_order};
use hhra::sensitivity::{Sensitivities, SensitivityOptions, first_order};
use std::hint::black_box;

/// Central differences of separately solved first-order sensitivities, every column.
fn separate_differences(
    model: &Model,
    t: &[f64],
    options: &SecondOrderOptions,
) -> Vec<(Sensitivities, Sensitivities)> {
    ParamId::ALL
        .iter()
        .map(|p| {
            let h = options.step * model.alpha()[p.index()].abs();
            let solve = |sign: f64| {
                let mut a = *model.alpha();
                a[p.index()] += sign * h;
                let m = Model::from_alpha(a, *model.aux(), model.condition(), model.law());
                first_order(&m, &ParamId::ALL, t, &options.first).unwrap()
            };
            (solve(1.0), solve(-1.0))
        })
        .collect()
}

fn hessian(c: &mut Criterion) {
    let cond = Condition::table2(9).unwrap();
    let model = Model::new(&Params::paper(), &cond, OrificeLaw::SignedRoot).unwrap();
    let t = cond.output_times();
    let at = |method, rtol: f64, step: f64| SecondOrderOptions {
        first: SensitivityOptions {
            method,
            solve: SolveOptions::with_rtol(rtol),
            ..SensitivityOptions::default()
        },
        step,
    };
    let default = SecondOrderOptions::default();
    let cases = [
        ("default_dop853_rtol3e-9_eta7e-4", default.clone()),
        ("dop853_rtol3e-10_eta1e-3", at(Method::Dop853, 3e-10, 1e-3)),
        ("dopri5_rtol1e-9_eta7e-4", at(Method::Dopri5, 1e-9, 7e-4)),
    ];
    for (name, o) in &cases {
        let so = second_order(&model, &ParamId::ALL, &t, o).unwrap();
        eprintln!(
            "{name}: {} columns, {} steps, {} RHS; columns agree to {:.1e}; {} floats stored",
            so.columns,
            so.stats.steps,
            so.stats.rhs_evals,
            so.asymmetry,
            so.mu.len() * t.len() * 6
        );
    }
    let mut group = c.benchmark_group("second_order_condition9");
    group.sample_size(10);
    group.bench_function("baseline_first_order_23_dop853_rtol3e-9", |b| {
        b.iter(|| first_order(black_box(&model), &ParamId::ALL, &t, &default.first).unwrap())
    });
    group.bench_function("baseline_separate_differences_46_solves_rtol3e-9", |b| {
        b.iter(|| separate_differences(black_box(&model), &t, &default))
    });
    for (name, o) in &cases {
        group.bench_function(format!("all_276_pairs_{name}"), |b| {
            b.iter(|| second_order(black_box(&model), &ParamId::ALL, &t, o).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, hessian);
criterion_main!(benches);
