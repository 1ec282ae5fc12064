//! The step review's Monte Carlo in shards: shards solved apart and merged give bitwise
//! the single run's review, through the library and through `hhra review --shard` and
//! `hhra review merge`; shards that do not make one run are refused.

#[path = "common/cli.rs"]
mod cli;

use cli::{hhra, ok, scratch};

use hhra::ReviewFile;
use hhra::model::OrificeLaw;
use hhra::params::Params;
use hhra::review::RawSamples;
use hhra::sampling::Shard;
use hhra::sensitivity::SensitivityOptions;

fn paper_review(samples: usize) -> ReviewFile {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/reviews/paper.toml");
    let mut r = ReviewFile::load(path, &Params::paper()).unwrap();
    r.spread.set_samples(samples).unwrap();
    r
}

/// 44 samples (five full batches and a partial one) in three shards through their files,
/// merged in another order: the samples and the whole review are the single run's, bit
/// for bit; a missing, repeated or foreign shard, and samples merged into another plan,
/// are refused by name.
#[test]
fn shards_merge_into_the_single_runs_review_bitwise() {
    let review = paper_review(44);
    let params = Params::paper();
    let options = SensitivityOptions::default();
    let plan = review.step_review(&params, OrificeLaw::SignedRoot, &options);
    let c = review.spread.condition(9).unwrap();
    let whole = plan.samples(&c, Shard::WHOLE, &|| {}).unwrap();
    let dir = scratch("review-shards");
    let read: Vec<RawSamples> = (1..=3)
        .map(|k| {
            let s = plan
                .samples(&c, Shard { index: k, count: 3 }, &|| {})
                .unwrap();
            assert_eq!(s.samples.start % hhra::sampling::LANES, 0, "whole batches");
            let path = dir.join(RawSamples::file_name(&c.id(), k, 3));
            s.write(&path).unwrap();
            let back = RawSamples::read(&path).unwrap();
            assert!(back.same_bits(&s), "a raw file reads back bitwise");
            back
        })
        .collect();
    std::fs::remove_dir_all(&dir).ok();
    let mut shuffled = read.clone();
    shuffled.rotate_left(1);
    let merged = RawSamples::merge(shuffled).unwrap();
    assert!(merged.same_bits(&whole), "the samples are the single run's");
    let single = plan.under(&c, &|| {}).unwrap();
    let from_shards = plan.under_samples(&c, &merged).unwrap();
    assert_eq!(
        format!("{single:?}"),
        format!("{from_shards:?}"),
        "the review of the merged shards is the single run's"
    );
    // refusals
    let err = |parts: Vec<RawSamples>| RawSamples::merge(parts).unwrap_err().to_string();
    let e = err(vec![read[0].clone(), read[2].clone()]);
    assert!(e.contains("missing or given twice"), "{e}");
    let e = err(vec![read[0].clone(), read[1].clone()]);
    assert!(e.contains("merge every shard"), "{e}");
    let e = plan.under_samples(&c, &read[0]).unwrap_err().to_string();
    assert!(e.contains("merge every shard"), "{e}");
    let mut reseeded = paper_review(44);
    reseeded.spread.monte_carlo.seed += 1;
    let other = reseeded.step_review(&params, OrificeLaw::SignedRoot, &options);
    let foreign = other
        .samples(&c, Shard { index: 2, count: 3 }, &|| {})
        .unwrap();
    let e = err(vec![read[0].clone(), foreign, read[2].clone()]);
    assert!(e.contains("different runs"), "{e}");
    // the merged samples into a plan they were not drawn by, or another condition
    let e = other.under_samples(&c, &merged).unwrap_err().to_string();
    assert!(e.contains("drawn by another run"), "{e}");
    let c8 = review.spread.condition(8).unwrap();
    let e = plan.under_samples(&c8, &merged).unwrap_err().to_string();
    assert!(e.contains("drawn by another run"), "{e}");
}

/// A failed sample keeps its place and its reason through the file, and a damaged file is
/// refused with its path.
#[test]
fn a_raw_file_keeps_failed_samples_and_refuses_damage() {
    let review = paper_review(16);
    let params = Params::paper();
    let options = SensitivityOptions::default();
    let plan = review.step_review(&params, OrificeLaw::SignedRoot, &options);
    let c = review.spread.condition(2).unwrap();
    let mut samples = hhra::sampling::run(
        &params,
        &review.spread,
        &c,
        OrificeLaw::SignedRoot,
        (
            options.method,
            &review.spread.monte_carlo.sample_solve(&options.solve),
        ),
        &|| {},
    );
    // sample 5 failed, for the file's sake
    samples.phi2.remove(5);
    samples.metrics.remove(5);
    samples.failed.push((5, "an end stop\nat t = 0.1 s".into()));
    let raw = RawSamples::of(c.id(), plan.fingerprint(&c), 16, 0..16, &samples);
    assert!(
        raw.values[5 * raw.columns()].is_nan(),
        "a failed row is NaN"
    );
    let dir = scratch("review-raw");
    let path = dir.join("review_raw_2_1of1.bin");
    raw.write(&path).unwrap();
    let back = RawSamples::read(&path).unwrap();
    assert!(back.same_bits(&raw));
    assert_eq!(
        format!("{:?}", back.to_samples()),
        format!("{samples:?}"),
        "the samples as the run gave them"
    );
    let bytes = std::fs::read(&path).unwrap();
    let damaged = |b: &[u8]| {
        let p = dir.join("damaged.bin");
        std::fs::write(&p, b).unwrap();
        RawSamples::read(&p).unwrap_err().to_string()
    };
    let e = damaged(&bytes[..bytes.len() - 8]);
    assert!(e.contains("damaged.bin") && e.contains("truncated"), "{e}");
    let e = damaged(b"hhra-global-raw 1\nend\n");
    assert!(e.contains("not a raw file of `hhra review --shard`"), "{e}");
    // the header announces two failed samples where one `fail` line follows
    let mut miscounted = bytes.clone();
    let at = bytes
        .windows(10)
        .position(|w| w == b"failed = 1")
        .expect("the header counts the failed sample");
    miscounted[at + 9] = b'2';
    let e = damaged(&miscounted);
    assert!(e.contains("`fail` lines"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `hhra review --shard K/N` three times and `hhra review merge` write byte-identical
/// tables and figures to the single run's; a merge with other arguments, and a baseline
/// with shards, are refused.
#[test]
fn the_command_line_shards_and_merges_a_review() {
    let review = concat!(env!("CARGO_MANIFEST_DIR"), "/data/reviews/paper.toml");
    let dir = scratch("review-shards-cli");
    let (whole, shards, merged) = (dir.join("whole"), dir.join("shards"), dir.join("merged"));
    let base = ["--review", review, "--condition", "all", "--samples", "24"];
    let run = [&["review"][..], &base].concat();
    ok(&hhra(&[&run[..], &["--out"]].concat(), &[&whole]));
    for (k, part) in [("1/3", "0..8"), ("2/3", "8..16"), ("3/3", "16..24")] {
        let o = hhra(&[&run[..], &["--shard", k, "--out"]].concat(), &[&shards]);
        ok(&o);
        // each shard says what it solved, on a terminal or not
        let said = String::from_utf8_lossy(&o.stdout);
        assert!(
            said.contains(&format!("condition 9: samples {part} of 24")),
            "{said}"
        );
    }
    assert!(shards.join("review_raw_9_3of3.bin").exists());
    assert!(
        !shards.join("tolerance.csv").exists(),
        "a shard writes no review"
    );
    let merge = [&["review", "merge"][..], &base].concat();
    ok(&hhra(
        &[&merge[..], &["--out"]].concat(),
        &[&merged, &shards],
    ));
    let mut files: Vec<String> = std::fs::read_dir(&whole)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    files.sort();
    assert!(files.iter().any(|f| f == "tolerance.csv"), "{files:?}");
    for f in &files {
        let (a, b) = (std::fs::read(whole.join(f)), std::fs::read(merged.join(f)));
        assert!(
            a.unwrap() == b.unwrap_or_default(),
            "{f}: the merged shards differ from the single run"
        );
    }
    // a merge of one condition reads only its shards and names the others it left
    let one = [
        &["review", "merge"][..],
        &base[..3],
        &["9"],
        &base[4..],
        &["--out"],
    ]
    .concat();
    let o = hhra(&one, &[&dir.join("nine"), &shards]);
    ok(&o);
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("condition 9: 3 shard(s) merged"), "{said}");
    assert!(!said.contains("condition 1: 3 shard(s)"), "{said}");
    assert!(
        said.contains(
            "not merged: the shards of condition(s) 1, 2, 3, 4, 5, 6, 7, 8 (not in --condition)"
        ),
        "{said}"
    );
    // the shards with other arguments than the merge's
    let other = [&["review", "merge"][..], &base[..5], &["48", "--out"]].concat();
    let o = hhra(&other, &[&dir.join("refused"), &shards]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("drawn by another run"), "{e}");
    let paper = concat!(env!("CARGO_MANIFEST_DIR"), "/data/params/paper.toml");
    let o = hhra(
        &[&run[..], &["--baseline", paper, "--shard", "1/2", "--out"]].concat(),
        &[&dir.join("refused")],
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--baseline with shards"), "{e}");
    let o = hhra(&[&merge[..], &["--out"]].concat(), &[&merged, &whole]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("no review_raw_*.bin files"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
