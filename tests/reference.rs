//! hhra against an independent program: `tests/reference/make_reference.py` (scipy's DOP853
//! on a right-hand side written from MODEL.md, complex-step sensitivities; its header says
//! how it was run). Its output, `tests/reference/ie.csv` and `phi2.csv`, is committed.

use hhra::condition::Condition;
use hhra::model::{Model, OrificeLaw};
use hhra::params::{ParamId, Params};
use hhra::sensitivity::{SensitivityOptions, first_order};
use hhra::solver::{Method, SolveOptions, solve};

/// Rows of a committed reference CSV, without its header.
fn rows(name: &str) -> Vec<Vec<String>> {
    let path = format!("{}/tests/reference/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

/// The reference I_E (tight, loose) of every parameter at condition `n`, in Table 1's order.
fn reference_ie(n: usize) -> Vec<(ParamId, f64, f64)> {
    let all = rows("ie.csv");
    ParamId::ALL
        .iter()
        .map(|p| {
            let r = all
                .iter()
                .find(|r| r[0] == n.to_string() && r[1] == p.info().key)
                .unwrap_or_else(|| panic!("no reference I_E for {p:?} at condition {n}"));
            (*p, r[2].parse().unwrap(), r[3].parse().unwrap())
        })
        .collect()
}

/// Over the parameters whose reference I_E is at least 1e-3 of the top: the largest
/// relative difference of `ours` from the reference beyond the reference's own uncertainty
/// (its tight run against its 10× looser one), and the parameter where it is.
fn worst(reference: &[(ParamId, f64, f64)], ours: impl Fn(ParamId) -> f64) -> (f64, ParamId) {
    let top = reference.iter().map(|r| r.1).fold(0.0, f64::max);
    reference
        .iter()
        .filter(|r| r.1 >= 1e-3 * top)
        .map(|&(p, tight, loose)| {
            let uncertainty = ((tight - loose) / tight).abs();
            (
                (((ours(p) - tight) / tight).abs() - uncertainty).max(0.0),
                p,
            )
        })
        .fold((0.0, ParamId::J1), |m, v| if v.0 > m.0 { v } else { m })
}

/// The reference's own convergence: its tight run against its 10× looser one, worst over
/// the same parameters.
fn own_convergence(reference: &[(ParamId, f64, f64)]) -> (f64, ParamId) {
    let top = reference.iter().map(|r| r.1).fold(0.0, f64::max);
    reference
        .iter()
        .filter(|r| r.1 >= 1e-3 * top)
        .map(|&(p, tight, loose)| (((tight - loose) / tight).abs(), p))
        .fold((0.0, ParamId::J1), |m, v| if v.0 > m.0 { v } else { m })
}

/// The bar for the default first-order solve (DOP853, rtol 1e-8) against the independent
/// reference, beyond the reference's own uncertainty, over the indices ≥ 1e-3 of the top;
/// the README quotes it.
const DEFAULT_IE_TOLERANCE: f64 = 5e-5;

/// The bar for hhra at rtol 1e-10 (DOP853), the reference's own tolerance.
const TIGHT_IE_TOLERANCE: f64 = 1e-5;

#[test]
fn sensitivity_indices_match_the_independent_reference() {
    let mut table = String::from(
        "cond | default vs ref (worst, param) | rtol 1e-10 vs ref | ref tight vs loose\n",
    );
    let (mut worst_default, mut worst_tight): (f64, f64) = (0.0, 0.0);
    for n in 1..=9 {
        let reference = reference_ie(n);
        let c = Condition::table2(n).unwrap();
        let m = Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot).unwrap();
        let t = c.output_times();
        let default = first_order(&m, &ParamId::ALL, &t, &SensitivityOptions::default()).unwrap();
        let tight_options = SensitivityOptions {
            method: Method::Dop853,
            solve: SolveOptions::with_rtol(1e-10),
            ..SensitivityOptions::default()
        };
        let tight = first_order(&m, &ParamId::ALL, &t, &tight_options).unwrap();
        let (d, dp) = worst(&reference, |p| default.index_of(p).unwrap());
        let (e, ep) = worst(&reference, |p| tight.index_of(p).unwrap());
        let (own, op) = own_convergence(&reference);
        table += &format!(
            "{n:>4} | {d:>10.2e} {:<8} | {e:>10.2e} {:<8} | {own:>10.2e} {:<8}\n",
            dp.info().key,
            ep.info().key,
            op.info().key
        );
        worst_default = worst_default.max(d);
        worst_tight = worst_tight.max(e);
    }
    println!("{table}");
    assert!(worst_default <= DEFAULT_IE_TOLERANCE, "{table}");
    assert!(worst_tight <= TIGHT_IE_TOLERANCE, "{table}");
}

#[test]
fn step_responses_match_the_independent_reference() {
    // φ2 at seven times per condition; the reference's tight and loose runs agree to the
    // printed `ref` column
    let mut table = String::from("cond   t [s]   |hhra - ref| [rad]  |ref tight - loose|\n");
    let mut worst: f64 = 0.0;
    for r in rows("phi2.csv") {
        let (n, t): (usize, f64) = (r[0].parse().unwrap(), r[1].parse().unwrap());
        let (tight, loose): (f64, f64) = (r[2].parse().unwrap(), r[3].parse().unwrap());
        let c = Condition::table2(n).unwrap();
        let m = Model::new(&Params::paper(), &c, OrificeLaw::SignedRoot).unwrap();
        let s = solve(
            &m,
            &m.initial_state(),
            &[0.0, t],
            Method::Dop853,
            &SolveOptions::with_rtol(1e-10),
        )
        .unwrap();
        let d = (s.final_state()[0] - tight).abs();
        table += &format!(
            "{n:>4} {t:>7} {d:>18.2e} {:>20.2e}\n",
            (tight - loose).abs()
        );
        worst = worst.max(d);
        assert!((tight - loose).abs() <= 1e-8, "{table}");
    }
    println!("{table}");
    assert!(worst <= 1e-8, "{table}");
}
