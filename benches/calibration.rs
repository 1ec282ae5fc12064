//! The calibration's costs on the example (`data/calibration/example.toml`: five
//! parameters, two experiments of 300 samples × 3 columns), each against its unit measured
//! in the same run: one first-order solve of the two experiments in all 23 parameters at
//! the fit's rtol (what an iteration of the fit solves, and what the identifiability
//! analysis starts from), and the same in the five fitted parameters only (seeded in α,
//! slower: why the fit solves all 23). Measured on the two-core machine: the 23-parameter
//! solves 14.5 ms, the five-parameter ones 43 ms, the fit 165 ms (the bar 0.3 s),
//! the identifiability analysis 11.7 ms with its own solves, the five profiles 1.55 s
//! (the bar 10 s). Run with `cargo bench --bench calibration`.

use criterion::{Criterion, criterion_group, criterion_main};
use hhra::calibration::profile::{ProfileOptions, profiles};
use hhra::calibration::{CalibrationFile, FitOptions, Identifiability, fit};
use hhra::prelude::*;
use hhra::sensitivity::{SensitivityOptions, first_order};
use std::hint::black_box;

fn calibration(c: &mut Criterion) {
    let params = Params::paper();
    let file = CalibrationFile::load(
        concat!(env!("CARGO_MANIFEST_DIR"), "/data/calibration/example.toml"),
        &params,
    )
    .unwrap();
    let options = FitOptions::default();
    let sensitivity = SensitivityOptions {
        solve: SolveOptions::with_rtol(options.rtol),
        ..SensitivityOptions::default()
    };
    let solves = |ids: &[ParamId]| {
        for e in &file.experiments {
            let model = Model::new(&params, &e.condition, OrificeLaw::SignedRoot).unwrap();
            let mut t = vec![0.0];
            t.extend_from_slice(&e.t);
            black_box(first_order(&model, ids, &t, &sensitivity).unwrap());
        }
    };
    let f = fit(&params, &file, &options).unwrap();

    let mut group = c.benchmark_group("calibration_example");
    group.sample_size(10);
    group.bench_function("baseline_first_order_fitted_two_experiments", |b| {
        b.iter(|| solves(&file.fit))
    });
    group.bench_function("fit_five_parameters", |b| {
        b.iter(|| fit(black_box(&params), &file, &options).unwrap())
    });
    group.bench_function("baseline_first_order_all_23_two_experiments", |b| {
        b.iter(|| solves(&ParamId::ALL))
    });
    group.bench_function("identifiability_all_23", |b| {
        b.iter(|| Identifiability::of_fit(black_box(&f), &file.experiments, &options).unwrap())
    });
    group.bench_function("profiles_five_parameters", |b| {
        b.iter(|| profiles(&file, black_box(&f), &ProfileOptions::default()).unwrap())
    });
    group.finish();
}

criterion_group!(benches, calibration);
criterion_main!(benches);
