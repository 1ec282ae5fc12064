//! The design review's costs at condition 9 against the first-order solve measured in the
//! same run: the metric sensitivities with the first-order bands (a 10 µs state solve to
//! locate the metrics, and one sensitivity solve with their times among the outputs), the
//! second-order band of φ2 (the Hessian of the toleranced parameters), and Monte Carlo
//! samples (reported per sample), and those samples on one thread in lanes against sample
//! after sample (the first batched code); and the metric sensitivities and bands of all nine
//! conditions against their first-order solves. Run with `cargo bench --bench review`.

use criterion::{Criterion, criterion_group, criterion_main};
use hhra::ReviewFile;
use hhra::prelude::*;
use hhra::review::{
    first_order_bands, metric_sensitivities, monte_carlo, read_metrics, second_order_band,
};
use hhra::sensitivity::second_order::{SecondOrderOptions, second_order};
use hhra::sensitivity::{SensitivityOptions, first_order};
use std::hint::black_box;

fn review(c: &mut Criterion) {
    let cond = Condition::table2(9).unwrap();
    let params = Params::paper();
    let model = Model::new(&params, &cond, OrificeLaw::SignedRoot).unwrap();
    let t = cond.output_times();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/reviews/paper.toml"
    ))
    .unwrap();
    let mut file = ReviewFile::from_toml_str(&text, &params).unwrap();
    file.spread.monte_carlo.samples = 256;
    let toleranced = file.spread.toleranced();
    let sigma = file.spread.sigma_si();
    let options = SensitivityOptions::default();

    let mut group = c.benchmark_group("review_condition9");
    group.sample_size(10);
    group.bench_function("baseline_first_order_toleranced_dop853", |b| {
        b.iter(|| first_order(black_box(&model), &toleranced, &t, &options).unwrap())
    });
    group.bench_function("read_metrics_10us", |b| {
        b.iter(|| read_metrics(black_box(&model), &cond, options.method, &options.solve).unwrap())
    });
    group.bench_function("metric_sensitivities_and_first_order_bands", |b| {
        b.iter(|| {
            let ms =
                metric_sensitivities(black_box(&model), &cond, &toleranced, &t, &options).unwrap();
            first_order_bands(&ms, &sigma, None, &t)
        })
    });
    group.bench_function("second_order_band_phi2", |b| {
        b.iter(|| {
            let so = second_order(
                black_box(&model),
                &toleranced,
                &t,
                &SecondOrderOptions::default(),
            )
            .unwrap();
            second_order_band(&so, &file.spread.tolerances, None)
        })
    });
    // as review_condition solves the samples: at the review file's sample tolerance
    let sample_solve = hhra::solver::SolveOptions {
        rtol: file.spread.monte_carlo.rtol,
        ..options.solve.clone()
    };
    group.bench_function("monte_carlo_256_samples_all_threads", |b| {
        b.iter(|| {
            monte_carlo::run(
                black_box(&params),
                &file.spread,
                &cond,
                OrificeLaw::SignedRoot,
                (options.method, &sample_solve),
                &|| {},
            )
        })
    });
    group.finish();

    // one thread: a sample's CPU time, in lanes against sample after sample (the first
    // batched code, the baseline: the same bits, tests/review.rs `batching`)
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut group = c.benchmark_group("monte_carlo_256_samples_one_thread");
    group.sample_size(10);
    for batching in [
        monte_carlo::Batching::SampleMajor,
        monte_carlo::Batching::Lanes,
    ] {
        let mut spread = file.spread.clone();
        spread.monte_carlo.batching = batching;
        let name = match batching {
            monte_carlo::Batching::SampleMajor => "baseline_sample_after_sample",
            monte_carlo::Batching::Lanes => "in_lanes",
        };
        group.bench_function(name, |b| {
            b.iter(|| {
                one_thread.install(|| {
                    monte_carlo::run(
                        black_box(&params),
                        &spread,
                        &cond,
                        OrificeLaw::SignedRoot,
                        (options.method, &sample_solve),
                        &|| {},
                    )
                })
            })
        });
    }
    group.finish();

    // the budget is for all nine conditions: their first-order solves, and the
    // same with the metric sensitivities and first-order bands
    let nine: Vec<(Condition, Model, Vec<f64>)> = Condition::all()
        .into_iter()
        .map(|c| {
            let m = Model::new(&params, &c, OrificeLaw::SignedRoot).unwrap();
            let t = c.output_times();
            (c, m, t)
        })
        .collect();
    let mut group = c.benchmark_group("review_nine_conditions");
    group.sample_size(10);
    group.bench_function("baseline_first_order_toleranced_dop853", |b| {
        b.iter(|| {
            for (_, m, t) in &nine {
                black_box(first_order(m, &toleranced, t, &options).unwrap());
            }
        })
    });
    group.bench_function("metric_sensitivities_and_first_order_bands", |b| {
        b.iter(|| {
            for (c, m, t) in &nine {
                let ms = metric_sensitivities(m, c, &toleranced, t, &options).unwrap();
                black_box(first_order_bands(&ms, &sigma, None, t));
            }
        })
    });
    group.finish();
}

criterion_group!(benches, review);
criterion_main!(benches);
