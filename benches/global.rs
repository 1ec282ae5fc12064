//! The global analysis's costs at condition 9 for the example review (20 toleranced
//! parameters, 3 groups: 25 design rows per base sample), against one Monte Carlo
//! sample's batched solve measured in the same run (the 256-sample Monte Carlo of
//! `benches/review.rs`): a 1/50 shard at N = 4096 (2048 design rows, ~10 DGSM points and
//! the nominal shares), the indices and bootstrap of a complete N = 4096 run (computed
//! once in the setup, about 30 s), and one DGSM point's sensitivity solve. A whole run is
//! about 50 × the shard plus the analysis. Run with `cargo bench --bench global`.

use criterion::{Criterion, criterion_group, criterion_main};
use hhra::ReviewFile;
use hhra::global::{Shard, analyse};
use hhra::prelude::*;
use hhra::review::monte_carlo;
use hhra::sensitivity::SensitivityOptions;
use std::hint::black_box;

fn global(c: &mut Criterion) {
    let params = Params::paper();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/reviews/paper.toml");
    let mut review = ReviewFile::load(path, &params).unwrap();
    review.global.set_samples(4096).unwrap();
    review.global.set_dgsm_samples(512).unwrap();
    review.spread.monte_carlo.samples = 256;
    let options = SensitivityOptions::default();
    let plan = review.global_plan(&params, 9, OrificeLaw::SignedRoot, &options);
    let cond = Condition::table2(9).unwrap();
    let solve = SolveOptions {
        rtol: review.spread.monte_carlo.rtol,
        ..options.solve.clone()
    };
    let mut group = c.benchmark_group("global_condition9");
    group.sample_size(10);
    group.bench_function("baseline_monte_carlo_256_samples_all_threads", |b| {
        b.iter(|| {
            monte_carlo::run(
                black_box(&params),
                &review.spread,
                &cond,
                OrificeLaw::SignedRoot,
                (options.method, &solve),
                &|| {},
            )
        })
    });
    group.bench_function("shard_1_of_50_n4096_all_threads", |b| {
        b.iter(|| {
            plan.compute(
                black_box(Shard {
                    index: 1,
                    count: 50,
                }),
                &|| {},
            )
            .unwrap()
        })
    });
    let raw = plan.compute(Shard::WHOLE, &|| {}).unwrap();
    group.bench_function("analyse_n4096_301_times_6_metrics_100_resamples", |b| {
        b.iter(|| analyse(black_box(&raw)).unwrap())
    });
    let model = Model::new(&plan.dgsm_params(0), &cond, OrificeLaw::SignedRoot).unwrap();
    let inputs = plan.inputs();
    let t = cond.output_times();
    group.bench_function("dgsm_point_first_order_20_params", |b| {
        b.iter(|| hhra::sensitivity::first_order(black_box(&model), &inputs, &t, &options).unwrap())
    });
    group.finish();
}

/// The calibrated review (`data/reviews/calibrated.toml`: the fit's five parameters as one
/// grouped factor beside the tolerances) against the paper's review, the same 1/20 shard at
/// N = 1024 of condition 2: what the block costs a design row. A whole run is about 20 ×
/// the shard plus the analysis (`hhra global --review data/reviews/calibrated.toml
/// --condition 2 --base-samples 1024 --dgsm-samples 128`).
fn calibrated(c: &mut Criterion) {
    let params = Params::paper();
    let options = SensitivityOptions::default();
    let mut group = c.benchmark_group("global_condition2_n1024");
    group.sample_size(10);
    for name in ["paper", "calibrated"] {
        let path = format!("{}/data/reviews/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let mut review = ReviewFile::load(&path, &params).unwrap();
        review.global.set_samples(1024).unwrap();
        review.global.set_dgsm_samples(128).unwrap();
        let plan = review.global_plan(&params, 2, OrificeLaw::SignedRoot, &options);
        let rows = plan.design().rows();
        group.bench_function(
            format!("shard_1_of_20_{name}_{rows}_rows_all_threads"),
            |b| {
                b.iter(|| {
                    plan.compute(
                        black_box(Shard {
                            index: 1,
                            count: 20,
                        }),
                        &|| {},
                    )
                    .unwrap()
                })
            },
        );
    }
    group.finish();
}

criterion_group!(benches, global, calibrated);
criterion_main!(benches);
