//! The frequency study's cost against the paper's step with all 23 sensitivities
//! (condition 9, DOP853 at rtol 1e-8) measured in the same run: the whole 40-frequency
//! study of `hhra frequency` (0.5 to 200 Hz, 2° about 45°, no load: the grid with the
//! sensitivities of all 23 parameters, the linearization and the bandwidth metrics), and
//! its parts — the grid with and without sensitivities and the metrics alone; and the
//! frequency review's Monte Carlo on one thread, eight samples measured on the grid one at
//! a time (the baseline, the code before the batches) against one batch in lanes. Run with
//! `cargo bench --bench frequency`.

use criterion::{Criterion, criterion_group, criterion_main};
use hhra::frequency::{
    Plant, Settings, bandwidth, frequency_response, parse_freqs, remeasure, remeasure_batch,
    response,
};
use hhra::prelude::*;
use hhra::sensitivity::{SensitivityOptions, first_order};
use std::hint::black_box;

fn frequency(c: &mut Criterion) {
    let params = Params::paper();
    let plant = Plant::new(&params, Settings::default()).unwrap();
    let freqs = parse_freqs("0.5:200:40").unwrap();
    let step = Condition::table2(9).unwrap();
    let model = Model::new(&params, &step, OrificeLaw::SignedRoot).unwrap();
    let t = step.output_times();
    let points = response(&plant, &freqs, true, &|| {}).unwrap();
    let mut group = c.benchmark_group("frequency");
    group.sample_size(10);
    group.bench_function("baseline_step_condition9_23_sensitivities", |b| {
        b.iter(|| {
            first_order(
                black_box(&model),
                &ParamId::ALL,
                &t,
                &SensitivityOptions::default(),
            )
        })
    });
    group.bench_function("study_40_frequencies_23_sensitivities_all_threads", |b| {
        b.iter(|| frequency_response(black_box(&plant), &freqs, &|| {}).unwrap())
    });
    group.bench_function("grid_40_frequencies_23_sensitivities_all_threads", |b| {
        b.iter(|| response(black_box(&plant), &freqs, true, &|| {}).unwrap())
    });
    group.bench_function("grid_40_frequencies_states_only_all_threads", |b| {
        b.iter(|| response(black_box(&plant), &freqs, false, &|| {}).unwrap())
    });
    group.bench_function("metrics_from_the_grid", |b| {
        b.iter(|| bandwidth(black_box(&plant), &points).unwrap())
    });
    group.finish();

    // the frequency review's samples: the paper review file's draws on the grid's periods
    let review = hhra::ReviewFile::load(
        concat!(env!("CARGO_MANIFEST_DIR"), "/data/reviews/paper.toml"),
        &params,
    )
    .unwrap();
    let alphas: Vec<[f64; hhra::params::N_PARAMS]> = (0..hhra::sampling::LANES as u64)
        .map(|s| hhra::sampling::draw(&params, &review.spread, s).alpha_si())
        .collect();
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut group = c.benchmark_group("frequency_monte_carlo_8_samples_one_thread");
    group.sample_size(10);
    group.bench_function("baseline_sample_after_sample", |b| {
        b.iter(|| {
            one_thread.install(|| {
                for alpha in &alphas {
                    black_box(remeasure(&plant.with_alpha(*alpha), &points).unwrap());
                }
            })
        })
    });
    group.bench_function("in_lanes", |b| {
        b.iter(|| one_thread.install(|| remeasure_batch(black_box(&plant), &alphas, &points)))
    });
    group.finish();
}

criterion_group!(benches, frequency);
criterion_main!(benches);
