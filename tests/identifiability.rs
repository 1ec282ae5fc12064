//! What the data can tell apart: the null directions of the scaled sensitivity matrix,
//! derived here by hand from eq. (19) and counted against the combinations the model reads,
//! and Brun et al.'s collinearity index of the pairs the issue names.

use std::f64::consts::TAU;

use hhra::calibration::identifiability::NULL_THRESHOLD;
use hhra::calibration::synthetic::synthesize;
use hhra::calibration::{Experiment, FitOptions, Identifiability, Observable};
use hhra::condition::Condition;
use hhra::params::{AuxId, ParamId, Params};

fn times() -> Vec<f64> {
    (1..=300).map(|k| k as f64 * 1e-3).collect()
}

/// The example's design: conditions 2 (no load) and 8 (200 N·m), 300 samples at 1 kHz,
/// with the given columns and their σ.
fn experiments(conditions: &[usize], columns: &[(Observable, f64)]) -> Vec<Experiment> {
    conditions
        .iter()
        .map(|&n| {
            synthesize(
                &format!("rig-{n}"),
                &Params::paper(),
                &Condition::table2(n).unwrap(),
                &times(),
                columns,
                n as u64,
            )
            .unwrap()
        })
        .collect()
}

const PHI2: (Observable, f64) = (Observable::Phi2, 2e-4);
const P1: (Observable, f64) = (Observable::P1, 5e4);
const P2: (Observable, f64) = (Observable::P2, 5e4);
const XV: (Observable, f64) = (Observable::Xv, 1e-6);

fn analysis(conditions: &[usize], columns: &[(Observable, f64)]) -> Identifiability {
    let e = experiments(conditions, columns);
    let sigma: Vec<Vec<f64>> = e
        .iter()
        .map(|e| e.series.iter().map(|s| s.sigma.unwrap()).collect())
        .collect();
    Identifiability::at(&Params::paper(), &e, &sigma, &FitOptions::default()).unwrap()
}

/// A direction in ln α with the given components, unit length.
fn direction(components: &[(ParamId, f64)]) -> Vec<f64> {
    let mut v = [0.0; 23];
    for (id, c) in components {
        v[id.index()] += c;
    }
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.iter().map(|x| x / n).collect()
}

/// The null directions of eq. (19) under the paper's auxiliaries, derived by hand (module
/// docs of `calibration::identifiability`), each with its name. Independent of the
/// library: Q_i, A and Γ are written out here.
fn hand_null_directions(with_spool: bool) -> Vec<(&'static str, Vec<f64>)> {
    use ParamId::*;
    let p = Params::paper();
    let a = p.alpha_si();
    let x = p.aux_si();
    let v = |id: ParamId| a[id.index()];
    // Q = 2(cos Ψ + μ sin Ψ)/(d (sin Ψ − μ cos Ψ)); ∂ln Q/∂ln μ and ∂ln Q/∂ln Ψ (∂ln Q/∂ln d = −1)
    let dlnq = |psi: f64, mu: f64| {
        let (s, c) = psi.sin_cos();
        let g_mu = mu * (s / (c + mu * s) + c / (s - mu * c));
        let g_psi = psi * ((-s + mu * c) / (c + mu * s) - (c + mu * s) / (s - mu * c));
        (g_mu, g_psi)
    };
    let q = |psi: f64, mu: f64, d: f64| {
        2.0 * (psi.cos() + mu * psi.sin()) / (d * (psi.sin() - mu * psi.cos()))
    };
    let (q1, q2) = (q(v(Psi1), v(Mu1), v(D1)), q(v(Psi2), v(Mu2), v(D2)));
    let (s1, s2) = (v(S1), v(S2));
    // the three terms of A, each ∝ one of J1, J2, m1
    let a1 = q1 * v(J1) * s2 / (s1 + s2);
    let a2 = (q1 + q2) * v(J2);
    let a3 = v(M1) * s1 * s2 / (TAU * (s1 + s2));
    let gamma = v(Ap) * s1 * s2 / (TAU * (s1 + s2));
    let (vg1, vg2) = (x[AuxId::Vg1 as usize], x[AuxId::Vg2 as usize]);
    let (m1, p1) = dlnq(v(Psi1), v(Mu1));
    let (m2, p2) = dlnq(v(Psi2), v(Mu2));
    let mut out = vec![
        ("K_p·K_axv", direction(&[(Kp, 1.0), (Kaxv, -1.0)])),
        ("A: J1 against J2", direction(&[(J1, a2), (J2, -a1)])),
        ("A: J1 against m1", direction(&[(J1, a3), (M1, -a1)])),
        ("Q1: mu1 against d1", direction(&[(Mu1, 1.0), (D1, m1)])),
        ("Q1: psi1 against d1", direction(&[(Psi1, 1.0), (D1, p1)])),
        ("Q2: mu2 against d2", direction(&[(Mu2, 1.0), (D2, m2)])),
        ("Q2: psi2 against d2", direction(&[(Psi2, 1.0), (D2, p2)])),
        // Γ × s (both leads), m1 / s keeps A, K_d and C_ip × s keep K_d/Γ and C_ip/Γ, the
        // angles move so that the volumes scale with Γ
        (
            "Γ with K_d, C_ip and the volumes",
            direction(&[
                (S1, 1.0),
                (S2, 1.0),
                (M1, -1.0),
                (Kd, 1.0),
                (Cip, 1.0),
                (Phi20, vg1 / (gamma * v(Phi20))),
                (Phi2Max, (vg1 + vg2) / (gamma * v(Phi2Max))),
            ]),
        ),
    ];
    if !with_spool {
        out.push(("K_d·K_axv", direction(&[(Kd, 1.0), (Kaxv, -1.0)])));
    }
    out
}

#[test]
fn the_hand_derived_null_directions_change_no_measured_value() {
    for (with_spool, columns) in [(false, vec![PHI2, P1, P2]), (true, vec![PHI2, P1, P2, XV])] {
        let id = analysis(&[2, 8], &columns);
        let top = id.singular_values[0];
        for (name, v) in hand_null_directions(with_spool) {
            let effect = id.effect(&v) / top;
            assert!(
                effect < 1e-12,
                "{name} (spool measured: {with_spool}): ‖Sv‖/s_1 = {effect:e}"
            );
        }
        // a direction the data see: the bulk modulus alone
        let beta = direction(&[(ParamId::BetaE, 1.0)]);
        assert!(id.effect(&beta) / top > 1e-4);
    }
    // measured spool position separates K_d from K_axv
    let id = analysis(&[2, 8], &[PHI2, P1, P2, XV]);
    let kd = direction(&[(ParamId::Kd, 1.0), (ParamId::Kaxv, -1.0)]);
    assert!(id.effect(&kd) / id.singular_values[0] > 1e-3);
}

/// 23 parameters against the combinations eq. (19) reads under the paper's auxiliaries
/// (module docs): A_p/A, D/A, β_e, K_d/Γ, C_ip/Γ, two volumes in units of Γ, p_s, p_0, ω²,
/// 2ζω, ω²K_pK_axv: 12, so 11 null directions; K_d·K_axv one more without the spool.
#[test]
fn the_identifiable_directions_are_the_combinations_the_model_reads() {
    let cases = [
        (vec![PHI2, P1, P2], 23 - 12),
        (vec![PHI2, P1, P2, XV], 23 - 11),
    ];
    for (columns, expected) in cases {
        let id = analysis(&[2, 8], &columns);
        assert_eq!(id.n_identifiable(), expected, "{columns:?}");
        // the null directions are at round-off, far below the threshold; the weakest
        // identifiable one far above it
        let weakest = id.relative(expected - 1);
        let first_null = id.relative(expected);
        assert!(weakest > 1e3 * NULL_THRESHOLD, "weakest {weakest:e}");
        assert!(first_null < 1e-6 * NULL_THRESHOLD, "null {first_null:e}");
        // the singular vectors are orthonormal
        for r in 0..23 {
            for q in 0..23 {
                let dot: f64 = id.directions[r]
                    .iter()
                    .zip(&id.directions[q])
                    .map(|(a, b)| a * b)
                    .sum();
                let want = if r == q { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-10);
            }
        }
    }
}

#[test]
fn only_the_product_of_flow_coefficient_and_valve_gain_is_seen_without_the_spool() {
    use ParamId::*;
    let without = analysis(&[2, 8], &[PHI2, P1, P2]);
    let with = analysis(&[2, 8], &[PHI2, P1, P2, XV]);
    assert!(without.collinearity(&[Kd, Kaxv]) >= 1e6);
    let g = with.collinearity(&[Kd, Kaxv]);
    assert!(g.is_finite() && g < 100.0, "γ(K_d, K_axv) with x_v: {g}");
}

/// The friction coefficients: from φ2 alone γ(μ1, μ2) ≈ 27 (poorly identifiable, above
/// Brun's 15), with the chamber pressures ≈ 3.3.
#[test]
fn the_pressures_separate_the_two_friction_coefficients() {
    use ParamId::*;
    let phi2 = analysis(&[2, 8], &[PHI2]).collinearity(&[Mu1, Mu2]);
    let all = analysis(&[2, 8], &[PHI2, P1, P2]).collinearity(&[Mu1, Mu2]);
    assert!(phi2 > 15.0 && phi2 < 60.0, "φ2 alone: {phi2}");
    assert!(all < 5.0, "with the pressures: {all}");
}

#[test]
fn collinearity_never_falls_when_a_parameter_joins_the_subset() {
    let id = analysis(&[2, 8], &[PHI2, P1, P2]);
    let subsets = id.collinearity_subsets(10, 6);
    // C(10, 2) + … + C(10, 6)
    assert_eq!(subsets.len(), 45 + 120 + 210 + 252 + 210);
    let find = |k: &[ParamId]| {
        subsets
            .iter()
            .find(|(s, _)| s.as_slice() == k)
            .map(|(_, g)| *g)
            .unwrap()
    };
    for (k, g) in &subsets {
        assert!(*g >= 1.0 - 1e-12);
        if k.len() > 2 {
            for drop in 0..k.len() {
                let mut smaller = k.clone();
                smaller.remove(drop);
                assert!(find(&smaller) <= g * (1.0 + 1e-9), "{k:?}");
            }
        }
    }
}
