//! The design review's costs at condition 9 against the first-order solve measured in the
//! same run: the metric sensitivities with the first-order bands (a 10 µs state solve to
//! locate the metrics, and one sensitivity solve with their times among the outputs), the
//! second-order band of φ2 (the Hessian of the toleranced parameters), and Monte Carlo
//! samples (reported per sample). Run with `cargo bench --bench review`.

use criterion::{Criterion, criterion_group, criterion_main};
use hhra::prelude::*;
use hhra::review::{
    Review, first_order_bands, metric_sensitivities, monte_carlo, second_order_band,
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
    let mut file = Review::from_toml_str(&text, &params).unwrap();
    file.monte_carlo.samples = 64;
    let toleranced = file.toleranced();
    let sigma = file.sigma_si();
    let options = SensitivityOptions::default();

    let mut group = c.benchmark_group("review_condition9");
    group.sample_size(10);
    group.bench_function("baseline_first_order_toleranced_dop853", |b| {
        b.iter(|| first_order(black_box(&model), &toleranced, &t, &options).unwrap())
    });
    group.bench_function("metric_sensitivities_and_first_order_bands", |b| {
        b.iter(|| {
            let ms =
                metric_sensitivities(black_box(&model), &cond, &toleranced, &t, &options).unwrap();
            first_order_bands(&ms, &sigma, &t)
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
            second_order_band(&so, &file)
        })
    });
    group.bench_function("monte_carlo_64_samples_all_threads", |b| {
        b.iter(|| {
            monte_carlo::run(
                black_box(&params),
                &file,
                &cond,
                OrificeLaw::SignedRoot,
                (options.method, &options.solve),
                &|| {},
            )
        })
    });
    group.finish();
}

criterion_group!(benches, review);
criterion_main!(benches);
