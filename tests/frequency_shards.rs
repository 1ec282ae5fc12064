//! The frequency review's Monte Carlo in shards: `hhra frequency --review … --shard K/N`
//! and `hhra frequency merge` give bitwise the single run, and refuse what is not one run's
//! every sample.

#[path = "common/cli.rs"]
mod cli;

use cli::{hhra, ok, scratch};

use hhra::ReviewFile;
use hhra::frequency::raw::FrequencySamples;
use hhra::frequency::review::{FrequencyPlan, review_frequency};
use hhra::model::OrificeLaw;
use hhra::params::Params;
use hhra::sampling::Shard;

/// The paper's review file with a short grid and `samples` frequency samples.
fn review_text(samples: usize, seed: Option<u64>) -> String {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/reviews/paper.toml"
    ))
    .unwrap()
    .replace("samples = 256 ", &format!("samples = {samples} "))
    .replace("freqs = \"0.5:200:40\"", "freqs = \"0.5:50:10\"");
    match seed {
        Some(seed) => text.replace(
            "[monte-carlo]\nsamples = 10000\nseed = 1\n",
            &format!("[monte-carlo]\nsamples = 10000\nseed = {seed}\n"),
        ),
        None => text,
    }
}

/// Three shards of 23 samples (whole batches of eight: the samples are solved eight at a
/// time, so a shard of part of a batch would not be the single run's), through their
/// files, merge into the single run's samples bit for bit and give its review; a missing,
/// repeated or foreign shard, and a damaged file, are refused.
#[test]
fn shards_merge_into_the_single_runs_frequency_review_bitwise() {
    let params = Params::paper();
    let review = ReviewFile::from_toml_str(&review_text(23, None), &params).unwrap();
    let f = review.frequency_or_default();
    let law = OrificeLaw::SignedRoot;
    let whole = review_frequency(&params, &review.spread, &f, law, 1e-9, &|| {}).unwrap();
    let plan = FrequencyPlan::new(&params, &review.spread, &f, law, 1e-9).unwrap();
    let dir = scratch("frequency-shards");
    let mut parts = Vec::new();
    for k in [3, 1, 2] {
        let part = plan.samples(Shard { index: k, count: 3 }, &|| {});
        let path = dir.join(FrequencySamples::file_name(k, 3));
        part.write(&path).unwrap();
        let back = FrequencySamples::read(&path).unwrap();
        assert!(back.same_bits(&part), "shard {k} changed through its file");
        parts.push(back);
    }
    assert_eq!(
        parts.iter().map(|p| p.samples.clone()).collect::<Vec<_>>(),
        [16..23, 0..8, 8..16]
    );
    let merged = FrequencySamples::merge(parts.clone()).unwrap();
    assert!(merged.same_bits(&plan.samples(Shard::WHOLE, &|| {})));
    let reviewed = plan.review(&merged).unwrap();
    // Debug forms, since NaN != NaN
    assert_eq!(format!("{reviewed:?}"), format!("{whole:?}"));
    assert!(whole.values.iter().flatten().all(|v| v.is_finite()));

    // a missing shard, a repeated one
    let e = FrequencySamples::merge(parts[..2].to_vec()).unwrap_err();
    assert!(e.to_string().contains("missing or given twice"), "{e}");
    let e = FrequencySamples::merge(vec![parts[1].clone(), parts[1].clone()]).unwrap_err();
    assert!(e.to_string().contains("missing or given twice"), "{e}");
    let e = FrequencySamples::merge(parts[1..2].to_vec())
        .map(|_| ())
        .unwrap_err();
    assert!(e.to_string().contains("of 0..23 only"), "{e}");
    // one shard is not the run, even through the plan
    let e = plan.review(&parts[1]).unwrap_err();
    assert!(e.to_string().contains("merge every shard"), "{e}");
    // a shard of a run with another seed
    let other = ReviewFile::from_toml_str(&review_text(23, Some(99)), &params).unwrap();
    let other_plan = FrequencyPlan::new(&params, &other.spread, &f, law, 1e-9).unwrap();
    let foreign = other_plan.samples(Shard { index: 1, count: 3 }, &|| {});
    assert_ne!(foreign.fingerprint, parts[1].fingerprint);
    let e = FrequencySamples::merge(vec![foreign, parts[0].clone(), parts[2].clone()]).unwrap_err();
    assert!(e.to_string().contains("different runs"), "{e}");
    let e = other_plan.review(&merged).unwrap_err();
    assert!(e.to_string().contains("drawn by another run"), "{e}");
    // a truncated file, another command's file
    let path = dir.join(FrequencySamples::file_name(1, 3));
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 8]).unwrap();
    let e = FrequencySamples::read(&path).unwrap_err();
    assert!(e.to_string().contains("truncated"), "{e}");
    std::fs::write(&path, b"hhra-review-raw 1\nend\n").unwrap();
    let e = FrequencySamples::read(&path).unwrap_err();
    assert!(
        e.to_string()
            .contains("not a raw file of `hhra frequency --shard`"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A sample whose solve fails is kept as failed through a shard's file and the merge.
#[test]
fn failed_samples_survive_the_file() {
    let part = FrequencySamples {
        fingerprint: 7,
        total: 5,
        samples: 2..5,
        values: vec![[1.0, 2.0, 3.0], [f64::NAN; 3], [4.0, f64::NAN, 6.0]],
        failed: vec![3],
    };
    let dir = scratch("frequency-failed");
    let path = dir.join(FrequencySamples::file_name(2, 2));
    part.write(&path).unwrap();
    let back = FrequencySamples::read(&path).unwrap();
    assert!(back.same_bits(&part));
    assert_eq!(
        format!("{:?}", back.solved()),
        format!(
            "{:?}",
            [Some([1.0, 2.0, 3.0]), None, Some([4.0, f64::NAN, 6.0])]
        )
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `hhra frequency --review … --shard K/N` three times and `hhra frequency merge` write
/// byte-identical tables and figures to the single run's; a merge with other arguments,
/// shards without a review, and a merge without one, are refused.
#[test]
fn the_command_line_shards_and_merges_a_frequency_review() {
    let dir = scratch("frequency-shards-cli");
    let file = dir.join("review.toml");
    std::fs::write(&file, review_text(20, None)).unwrap();
    let other = dir.join("other.toml");
    std::fs::write(&other, review_text(20, Some(5))).unwrap();
    let (whole, shards, merged) = (dir.join("whole"), dir.join("shards"), dir.join("merged"));
    let review = file.to_str().unwrap();
    let run = ["frequency", "--review", review];
    ok(&hhra(&[&run[..], &["--out"]].concat(), &[&whole]));
    for (k, part) in [("1/3", "0..8"), ("2/3", "8..16"), ("3/3", "16..20")] {
        let o = hhra(&[&run[..], &["--shard", k, "--out"]].concat(), &[&shards]);
        ok(&o);
        let said = String::from_utf8_lossy(&o.stdout);
        assert!(said.contains(&format!("samples {part} of 20")), "{said}");
    }
    assert!(
        !shards.join("frequency.csv").exists(),
        "a shard writes no review"
    );
    let o = hhra(
        &[
            "frequency",
            "merge",
            shards.to_str().unwrap(),
            "--review",
            review,
            "--out",
        ],
        &[&merged],
    );
    ok(&o);
    assert!(
        String::from_utf8_lossy(&o.stdout)
            .contains("3 shard(s) of the frequency Monte Carlo merged")
    );
    let mut files: Vec<String> = std::fs::read_dir(&whole)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    files.sort();
    assert!(
        files.iter().any(|f| f == "frequency_review.csv"),
        "{files:?}"
    );
    for f in &files {
        let (a, b) = (std::fs::read(whole.join(f)), std::fs::read(merged.join(f)));
        assert!(
            a.unwrap() == b.unwrap_or_default(),
            "{f}: the merged shards differ from the single run"
        );
    }
    // the shards merged under another review file (another seed)
    let o = hhra(
        &[
            "frequency",
            "merge",
            shards.to_str().unwrap(),
            "--review",
            other.to_str().unwrap(),
            "--out",
        ],
        &[&dir.join("refused")],
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("drawn by another run"), "{e}");
    // shards are of a review
    let o = hhra(
        &["frequency", "--shard", "1/2", "--out"],
        &[&dir.join("refused")],
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--review"), "{e}");
    let o = hhra(
        &["frequency", "merge", shards.to_str().unwrap(), "--out"],
        &[&dir.join("refused")],
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("needs the shards' --review"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
