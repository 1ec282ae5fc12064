//! Global sensitivity: the Saltelli estimators on functions with known indices, the
//! distributions of the design's points, DGSM's bound, shards merged bitwise, refusals.

use hhra::ReviewFile;
use hhra::global::sequence::ScrambledSobol;
use hhra::global::sobol::{Design, Index, estimate, resamples};
use hhra::global::{Plan, Raw, Shard, analyse, global_condition};
use hhra::model::OrificeLaw;
use hhra::params::{ParamId, Params};
use hhra::sensitivity::SensitivityOptions;
use hhra::tolerance::Distribution;

fn example_review() -> ReviewFile {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/reviews/paper.toml");
    ReviewFile::load(path, &Params::paper()).unwrap()
}

fn within(i: &Index, s1: f64, st: f64) -> bool {
    (i.s1_lo..=i.s1_hi).contains(&s1) && (i.st_lo..=i.st_hi).contains(&st)
}

/// Ishigami's function y = sin x1 + a sin² x2 + b x3⁴ sin x1 (a = 7, b = 0.1) on
/// x ~ U(-π, π)³, and its variance parts, known in closed form.
struct Ishigami {
    v1: f64,
    v2: f64,
    v13: f64,
    v: f64,
}

impl Ishigami {
    const A: f64 = 7.0;
    const B: f64 = 0.1;
    const PI4: f64 =
        std::f64::consts::PI * std::f64::consts::PI * std::f64::consts::PI * std::f64::consts::PI;
    const PARTS: Ishigami = {
        let (a, b, pi4) = (Self::A, Self::B, Self::PI4);
        let v1 = 0.5 * (1.0 + b * pi4 / 5.0) * (1.0 + b * pi4 / 5.0);
        let v2 = a * a / 8.0;
        let v13 = b * b * pi4 * pi4 * (1.0 / 18.0 - 1.0 / 50.0);
        Ishigami {
            v1,
            v2,
            v13,
            v: v1 + v2 + v13,
        }
    };

    /// The function at every row of `design` (unit-cube points mapped onto (-π, π)).
    fn values(design: &Design, seq: &ScrambledSobol) -> Vec<f64> {
        (0..design.rows())
            .map(|r| {
                let x: Vec<f64> = design
                    .point(seq, r)
                    .iter()
                    .map(|u| std::f64::consts::PI * (2.0 * u - 1.0))
                    .collect();
                x[0].sin() + Self::A * x[1].sin().powi(2) + Self::B * x[2].powi(4) * x[0].sin()
            })
            .collect()
    }
}

/// The Ishigami function (a = 7, b = 0.1 on [−π, π]³): the analytic S1 and ST (Ishigami &
/// Homma 1990; Saltelli et al. 2010, §4) lie in the estimator's 95% intervals at N = 4096,
/// and the closed index of the group {x1, x3} is (V1 + V13)/V.
#[test]
fn ishigami_indices_are_within_their_intervals() {
    let Ishigami { v1, v2, v13, v } = Ishigami::PARTS;
    let design = Design::new(3, vec![vec![0, 2]], 4096);
    let seq = ScrambledSobol::new(3);
    let values = Ishigami::values(&design, &seq);
    let boot = resamples(3, design.base, 100);
    let est = estimate(&design, &values, 1, &design.input_slots(), &boot);
    let exact = [(v1 / v, (v1 + v13) / v), (v2 / v, v2 / v), (0.0, v13 / v)];
    for (i, &(s1, st)) in exact.iter().enumerate() {
        let got = est.indices[0][i];
        eprintln!(
            "x{}: S1 {:.4} (exact {s1:.4}), ST {:.4} (exact {st:.4})",
            i + 1,
            got.s1,
            got.st
        );
        assert!(
            within(&got, s1, st),
            "x{}: {got:?} against ({s1}, {st})",
            i + 1
        );
        // and the intervals are informative: narrower than 0.1
        assert!(got.s1_hi - got.s1_lo < 0.1 && got.st_hi - got.st_lo < 0.1);
    }
    // the partition {x1, x3}, {x2}: x2's slot first? no: parts in the order of their first input
    let slots = design.partition_slots();
    assert_eq!(slots, vec![4, 2]);
    let grouped = estimate(&design, &values, 1, &slots, &boot);
    let g = grouped.indices[0][0];
    assert!(
        within(&g, (v1 + v13) / v, (v1 + v13) / v),
        "group {{x1, x3}}: {g:?}"
    );
    assert!(within(&grouped.indices[0][1], v2 / v, v2 / v));
}

/// A block of inputs with no matrix of its own (a calibrated block's whitened
/// coordinates): Ishigami with x1 alone and {x2, x3} only as a group costs N (1 + 1 + 2)
/// runs, and the group's indices are the analytic ones, S = V2/V and S_T = (V2 + V13)/V,
/// x1's unchanged: (V1/V, (V1 + V13)/V).
#[test]
fn a_block_without_individual_matrices_has_ishigamis_grouped_indices() {
    let Ishigami { v1, v2, v13, v } = Ishigami::PARTS;
    let design = Design {
        inputs: 3,
        individual: 1,
        groups: vec![vec![1, 2]],
        base: 4096,
    };
    assert_eq!(design.slots(), 4);
    let seq = ScrambledSobol::new(5);
    // the group's matrix takes x2 and x3 from B and x1 from A
    let (a_row, ab_row, b_row) = (
        design.point(&seq, 0),
        design.point(&seq, 2),
        design.point(&seq, 3),
    );
    assert_eq!(ab_row, vec![a_row[0], b_row[1], b_row[2]]);
    assert_ne!(a_row[1], b_row[1]);
    let values = Ishigami::values(&design, &seq);
    let boot = resamples(5, design.base, 100);
    let slots = design.partition_slots();
    assert_eq!(slots, vec![1, 2]);
    let est = estimate(&design, &values, 1, &slots, &boot);
    let (x1, group) = (est.indices[0][0], est.indices[0][1]);
    eprintln!("x1 {x1:?}\n{{x2, x3}} {group:?}");
    assert!(within(&x1, v1 / v, (v1 + v13) / v), "x1: {x1:?}");
    assert!(
        within(&group, v2 / v, (v2 + v13) / v),
        "{{x2, x3}}: {group:?}"
    );
    assert!(group.st_hi - group.st_lo < 0.1);
}

/// A response linear in the parameters, with the example review's uniform and normal
/// bands mapped by `Plan::params_at`: S1_i = ST_i = share_i exactly, so the estimates
/// must contain the shares; this checks the design's distributions (a wrong σ of the
/// normal map or a wrong uniform half-width moves the shares).
#[test]
fn a_linear_response_has_its_shares_as_indices() {
    let review = example_review();
    let params = Params::paper();
    let options = SensitivityOptions::default();
    let plan = plan_of(&params, &review, 9, &options);
    let inputs = plan.inputs();
    let sigma = review.spread.sigma_si();
    // y = Σ c_i (α_i − α_i0) / σ_i with c_i = 1..k: share_i = c_i² / Σ c²
    let design = Design {
        base: 2048,
        ..plan.design()
    };
    let c: Vec<f64> = (1..=inputs.len()).map(|i| i as f64).collect();
    let total: f64 = c.iter().map(|c| c * c).sum();
    let seq = ScrambledSobol::new(review.global.seed);
    let values: Vec<f64> = (0..design.rows())
        .map(|r| {
            let p = plan.params_at(&design.point(&seq, r));
            inputs
                .iter()
                .zip(&c)
                .map(|(id, c)| {
                    let d = p.get(*id) - params.get(*id);
                    let d = if id.info().degrees { d.to_radians() } else { d };
                    c * d / sigma[id.index()]
                })
                .sum()
        })
        .collect();
    let est = estimate(
        &design,
        &values,
        1,
        &design.input_slots(),
        &resamples(1, design.base, 100),
    );
    let mut s1_sum = 0.0;
    for (i, id) in inputs.iter().enumerate() {
        let share = c[i] * c[i] / total;
        let got = est.indices[0][i];
        s1_sum += got.s1;
        assert!(
            within(&got, share, share),
            "{}: {got:?} against {share}",
            id.info().key
        );
    }
    assert!((s1_sum - 1.0).abs() < 0.02, "Σ S1 = {s1_sum}");
    // the normal inputs really are normal: their mapped values have σ within 3% of the file's
    for id in inputs {
        let tol = review.spread.tolerances[id.index()].as_ref().unwrap();
        if let Distribution::Normal { .. } = tol.dist {
            let x: Vec<f64> = (0..design.base)
                .map(|j| {
                    plan.params_at(&design.point(&seq, j * design.slots()))
                        .get(id)
                })
                .collect();
            let m = x.iter().sum::<f64>() / x.len() as f64;
            let s = (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt();
            assert!(
                (s / tol.sigma() - 1.0).abs() < 0.03,
                "{}: σ {s} against {}",
                id.info().key,
                tol.sigma()
            );
        }
    }
}

/// The plan of condition `n` for the paper's parameters under `review`.
fn plan_of<'a>(
    params: &'a Params,
    review: &'a ReviewFile,
    n: usize,
    options: &'a SensitivityOptions,
) -> Plan<'a> {
    review.global_plan(params, n, OrificeLaw::SignedRoot, options)
}

fn small_review(samples: usize, dgsm: usize) -> ReviewFile {
    let mut review = example_review();
    review.global.set_samples(samples).unwrap();
    review.global.set_dgsm_samples(dgsm).unwrap();
    review
}

/// Three shards, merged in any order, are bitwise the single run's raw outputs and
/// indices; a missing or repeated shard, or one of another run, is refused.
#[test]
fn shards_merge_into_the_single_run_bitwise() {
    let review = small_review(16, 12);
    let params = Params::paper();
    let options = SensitivityOptions::default();
    let plan = plan_of(&params, &review, 4, &options);
    let whole = plan.compute(Shard::WHOLE, &|| {}).unwrap();
    let shards: Vec<Raw> = (1..=3)
        .map(|k| plan.compute(Shard { index: k, count: 3 }, &|| {}).unwrap())
        .collect();
    // through the files, as `hhra global merge` reads them
    let dir = std::env::temp_dir().join(format!("hhra-global-shards-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let read: Vec<Raw> = shards
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let path = dir.join(Raw::file_name(4, k + 1, 3));
            s.write(&path).unwrap();
            Raw::read(&path).unwrap()
        })
        .collect();
    std::fs::remove_dir_all(&dir).ok();
    for (r, s) in read.iter().zip(&shards) {
        assert!(r.same_bits(s), "a raw file reads back bitwise");
    }
    let mut shuffled = read.clone();
    shuffled.rotate_left(2);
    let merged = Raw::merge(shuffled).unwrap();
    assert!(
        merged.same_bits(&whole),
        "the merge is bitwise the single run"
    );
    let (a, b) = (analyse(&merged).unwrap(), analyse(&whole).unwrap());
    assert_eq!(
        format!("{a:?}"),
        format!("{b:?}"),
        "the indices of the merge are the single run's"
    );
    // refusals
    let err = Raw::merge(vec![read[0].clone(), read[2].clone()])
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing or given twice"), "{err}");
    let err = Raw::merge(vec![read[0].clone(), read[1].clone()])
        .unwrap_err()
        .to_string();
    assert!(err.contains("merge every shard"), "{err}");
    let err = analyse(&read[1]).unwrap_err().to_string();
    assert!(err.contains("merge every shard"), "{err}");
    let other_review = small_review(16, 12);
    let mut other = other_review.clone();
    other.global.seed += 1;
    let other_plan = Plan {
        settings: &other.global,
        ..plan
    };
    let foreign = other_plan
        .compute(Shard { index: 2, count: 3 }, &|| {})
        .unwrap();
    let err = Raw::merge(vec![read[0].clone(), foreign, read[2].clone()])
        .unwrap_err()
        .to_string();
    assert!(err.contains("different runs"), "{err}");
}

/// DGSM's bound S_T,i ≤ C_i ν_i / V (Lamboni et al. 2013) at every output time for every
/// uniform input, where ST's interval lies wholly above the bound's upper end it fails;
/// and the exact-derivative ν agrees with (∂φ2/∂α)² of the nominal in the first ms, where
/// the box is too small for φ2's derivative to change.
#[test]
fn dgsm_bounds_the_total_index_at_every_time() {
    let review = small_review(256, 64);
    let params = Params::paper();
    let options = SensitivityOptions::default();
    let plan = plan_of(&params, &review, 9, &options);
    let r = global_condition(&plan, &|| {}).unwrap();
    assert_eq!(r.failed, (0, 0));
    let inputs = plan.inputs();
    let mut checked = 0;
    let mut tightest = f64::INFINITY;
    for (k, t) in r.t.iter().enumerate().skip(1) {
        for (i, id) in inputs.iter().enumerate() {
            let tol = review.spread.tolerances[id.index()].as_ref().unwrap();
            if tol.dist != Distribution::Uniform || r.phi2[k][i].st < 0.01 {
                continue;
            }
            let st = r.phi2[k][i];
            assert!(
                st.st_lo <= r.bound_hi[k][i],
                "t = {t}: {} ST in [{}, {}] above the bound {} (upper {})",
                id.info().key,
                st.st_lo,
                st.st_hi,
                r.bound[k][i],
                r.bound_hi[k][i]
            );
            tightest = tightest.min(r.bound[k][i] / st.st);
            checked += 1;
        }
    }
    eprintln!(
        "{checked} (time, uniform input) pairs with ST >= 0.01; tightest bound/ST = {tightest:.3}"
    );
    assert!(checked > 300, "the check reached {checked} pairs only");
    // and the bound is tight somewhere: bound/ST ≥ 1 by the theorem, 12/π² = 1.216 for a
    // response linear in the input; a bound with a wrong constant (π for π², a missing
    // (b − a)²) lands far from both
    assert!(
        (1.0..1.25).contains(&tightest),
        "tightest bound/ST = {tightest}"
    );
}

/// Review files and command-line values the global analysis refuses.
#[test]
fn bad_global_settings_are_refused() {
    let params = Params::paper();
    let base = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/reviews/paper.toml"
    ))
    .unwrap();
    let refuse = |extra: &str| {
        ReviewFile::from_toml_str(&format!("{base}\n{extra}"), &params)
            .unwrap_err()
            .to_string()
    };
    let e = refuse("[global]\nsamples = 1000");
    assert!(
        e.contains("`global.samples` = 1000 is out of range") && e.contains("power of two"),
        "{e}"
    );
    let e = refuse("[global]\nsamples = 0");
    assert!(e.contains("`global.samples` = 0"), "{e}");
    let e = refuse("[global]\ndgsm-samples = 0");
    assert!(e.contains("`global.dgsm-samples` = 0"), "{e}");
    let e = refuse("[global]\ngroups = [[\"K_d\", \"phi20\"]]");
    assert!(
        e.contains("\"phi20\"") && e.contains("held at its nominal value"),
        "{e}"
    );
    let e = refuse("[global]\ngroups = [[\"K_d\", \"K_dd\"]]");
    assert!(
        e.contains("unknown key `K_dd`") && e.contains("did you mean `K_d`"),
        "{e}"
    );
    let e = refuse("[global]\ngroups = [[\"K_d\"]]");
    assert!(e.contains("two parameters or more"), "{e}");
    let e = refuse("[global]\ngroups = [[\"K_d\", \"K_p\"], [\"K_p\", \"omega\"]]");
    assert!(e.contains("one group at most"), "{e}");
    let e = refuse("[global]\nsample = 1024");
    assert!(e.contains("did you mean `samples`"), "{e}");
    let mut review = example_review();
    let e = review.global.set_samples(3000).unwrap_err().to_string();
    assert!(e.contains("power of two"), "{e}");
    assert!(review.global.set_samples(1 << 17).is_err());
    assert!(review.global.set_dgsm_samples(0).is_err());
    for bad in ["0/3", "4/3", "2", "a/b", "1/0"] {
        let e = Shard::parse(bad).unwrap_err().to_string();
        assert!(e.contains("`--shard`") && e.contains("K/N"), "{bad}: {e}");
    }
    assert_eq!(Shard::parse("2/8").unwrap(), Shard { index: 2, count: 8 });
    // the physical groups are the defaults, restricted to toleranced parameters
    let names: Vec<Vec<&str>> = review
        .global
        .groups
        .iter()
        .map(|g| g.iter().map(|p| p.info().key).collect())
        .collect();
    assert_eq!(
        names,
        [
            vec!["K_d", "K_axv", "K_p"],
            vec!["S1", "psi1", "d1"],
            vec!["S2", "psi2", "d2"]
        ]
    );
    // a review without tolerances has nothing to analyse
    let empty =
        ReviewFile::from_toml_str("[requirements]\nrise_time_ms = { max = 125 }\n", &params)
            .unwrap();
    let options = SensitivityOptions::default();
    let plan = plan_of(&params, &empty, 9, &options);
    let e = plan.compute(Shard::WHOLE, &|| {}).unwrap_err().to_string();
    assert!(e.contains("at least one toleranced parameter"), "{e}");
    // a group set in code with a parameter the review holds nominal is refused, not a panic
    let mut odd = example_review();
    odd.global.groups = vec![vec![ParamId::Kd, ParamId::Phi20]];
    let e = plan_of(&params, &odd, 9, &options)
        .compute(Shard::WHOLE, &|| {})
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("global.groups") && e.contains("\"phi20\""),
        "{e}"
    );
}

/// The command line end to end: a run's CSV files and their headers, the same run in two
/// shards merged by `hhra global merge` into byte-identical files, and refusals before
/// anything is computed.
#[test]
fn the_command_line_runs_shards_and_merges() {
    let exe = env!("CARGO_BIN_EXE_hhra");
    let review = concat!(env!("CARGO_MANIFEST_DIR"), "/data/reviews/paper.toml");
    let dir = std::env::temp_dir().join(format!("hhra-global-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run = |extra: &[&str], out: &std::path::Path| {
        std::process::Command::new(exe)
            .args(["global", "--review", review, "--condition", "9"])
            .args(["--base-samples", "8", "--dgsm-samples", "4", "--out"])
            .arg(out)
            .args(extra)
            .output()
            .unwrap()
    };
    let whole = run(&[], &dir.join("whole"));
    assert!(
        whole.status.success(),
        "{}",
        String::from_utf8_lossy(&whole.stderr)
    );
    for k in ["1/2", "2/2"] {
        let o = run(&["--shard", k], &dir.join("shards"));
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let merged = std::process::Command::new(exe)
        .args(["global", "merge"])
        .arg(dir.join("shards"))
        .arg("--out")
        .arg(dir.join("merged"))
        .output()
        .unwrap();
    assert!(
        merged.status.success(),
        "{}",
        String::from_utf8_lossy(&merged.stderr)
    );
    for (file, header) in [
        ("sobol_9.csv", "t_s,param,s1,s1_lo,s1_hi,st,st_lo,st_hi"),
        (
            "sobol_metrics.csv",
            "condition,metric,param,s1,s1_lo,s1_hi,st,st_lo,st_hi",
        ),
        ("dgsm_9.csv", "t_s,param,nu,bound"),
    ] {
        let a = std::fs::read(dir.join("whole").join(file)).unwrap();
        let b = std::fs::read(dir.join("merged").join(file)).unwrap();
        assert!(
            a == b,
            "{file}: the merged shards differ from the single run"
        );
        assert!(
            String::from_utf8_lossy(&a).starts_with(header),
            "{file}'s header"
        );
    }
    let text = std::fs::read_to_string(dir.join("whole/sobol_9.csv")).unwrap();
    assert!(text.contains(",K_d+K_axv+K_p,"), "a group's row");
    let refused = |extra: &[&str]| {
        let o = run(extra, &dir.join("refused"));
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let e = refused(&["--shard", "3/2"]);
    assert!(e.contains("`--shard` = 3/2"), "{e}");
    let e = std::process::Command::new(exe)
        .args([
            "global",
            "--review",
            review,
            "--condition",
            "9",
            "--base-samples",
            "1000",
            "--out",
        ])
        .arg(dir.join("refused"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&e.stderr).to_string();
    assert!(
        e.contains("--base-samples") && e.contains("power of two"),
        "{e}"
    );
    assert!(
        !dir.join("refused").exists(),
        "nothing is written for a refused run"
    );
    let e = std::process::Command::new(exe)
        .args(["global", "merge"])
        .arg(dir.join("whole"))
        .args(["--out", "x"])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&e.stderr).to_string();
    assert!(e.contains("no global_raw_*.bin files"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
