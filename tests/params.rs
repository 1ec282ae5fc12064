//! Parameter files: round trips and every rejection, each naming its field and line.

use hhra::error::ParamError;
use hhra::params::{AuxId, ParamId, Params};
use proptest::prelude::*;

fn reject(text: &str) -> ParamError {
    match Params::from_toml_str(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e,
    }
}

/// The error names `key` (in its field and in its message) and `line`.
fn assert_names(e: &ParamError, key: &str, line: Option<usize>) {
    let msg = e.to_string();
    assert_eq!(e.key(), Some(key), "{msg}");
    assert!(
        msg.contains(&format!("`{key}`")),
        "message does not name `{key}`: {msg}"
    );
    assert_eq!(e.line(), line, "{msg}");
    if let Some(l) = line {
        assert!(msg.starts_with(&format!("line {l}: ")), "{msg}");
    }
}

fn out_of_range(text: &str, key: &str, line: usize, allowed_contains: &str) {
    let e = reject(text);
    assert_names(&e, key, Some(line));
    match &e {
        ParamError::OutOfRange { allowed, .. } => assert!(
            allowed.contains(allowed_contains),
            "allowed range `{allowed}` lacks `{allowed_contains}`"
        ),
        other => panic!("expected OutOfRange, got {other:?}"),
    }
}

#[test]
fn the_shipped_paper_file_is_the_paper_set() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/params/paper.toml");
    assert_eq!(Params::load(path).unwrap(), Params::paper());
    let text = std::fs::read_to_string(path).unwrap();
    assert_eq!(
        text,
        Params::paper().to_toml_string(),
        "data/params/paper.toml is stale: run `cargo run --release -- params > data/params/paper.toml`"
    );
}

#[test]
fn table1_nominal_values() {
    // Table 1 of the paper, in its units.
    let p = Params::paper();
    let table1 = [
        8.368e-4, 1.057e-4, 0.12, 0.09, 29.324, 40.962, 0.005, 0.005, 0.068, 0.033, 0.969,
        3.951e-3, 178.5, 14.0, 6.85e8, 3e-14, 4.95e-4, 18e6, 0.1e6, 134.0, 1.1, 0.433, 0.001,
    ];
    for (id, v) in ParamId::ALL.into_iter().zip(table1) {
        assert_eq!(p.get(id), v, "{id:?}");
    }
    // MODEL.md's auxiliary defaults
    assert_eq!(p.aux(AuxId::Vg1), 1e-6);
    assert_eq!(p.aux(AuxId::Vg2), 1e-6);
    for a in [
        AuxId::Cep,
        AuxId::Bl,
        AuxId::Kl,
        AuxId::Tf13,
        AuxId::Tb1,
        AuxId::Tb2,
        AuxId::F13,
    ] {
        assert_eq!(p.aux(a), 0.0);
    }
    // degrees are converted once, for the model
    let si = p.alpha_si();
    assert_eq!(si[ParamId::Phi2Max.index()], 178.5_f64.to_radians());
    assert_eq!(si[ParamId::S1.index()], 0.12);
}

#[test]
fn a_partial_file_overlays_the_paper() {
    let p = Params::from_toml_str("# my actuator\nS1 = 0.125\nd1 = 0.07\n").unwrap();
    assert_eq!(p.get(ParamId::S1), 0.125);
    assert_eq!(p.get(ParamId::D1), 0.07);
    assert_eq!(p.get(ParamId::S2), 0.09);
    // integers are numbers too
    assert_eq!(
        Params::from_toml_str("phi20 = 20")
            .unwrap()
            .get(ParamId::Phi20),
        20.0
    );
    let shipped = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/params/example-actuator.toml"
    );
    assert_eq!(Params::load(shipped).unwrap(), p);
}

proptest! {
    #[test]
    fn save_and_load_round_trip_exactly(scale in proptest::collection::vec(0.7f64..1.3, 23)) {
        let mut p = Params::paper();
        for (id, s) in ParamId::ALL.into_iter().zip(&scale) {
            // φ20 stays below φ2max and μ below tan Ψ for these factors
            p.set(id, p.get(id) * s).unwrap();
        }
        p.set_aux(AuxId::Bl, 0.1 * scale[0]).unwrap();
        let text = p.to_toml_string();
        prop_assert_eq!(Params::from_toml_str(&text).unwrap(), p);
    }
}

#[test]
fn save_and_load_files() {
    let dir = std::env::temp_dir().join(format!("hhra-params-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("p.toml");
    let mut p = Params::paper();
    p.set(ParamId::Psi1, 1.0 / 3.0 * 90.0).unwrap();
    p.save(&path).unwrap();
    assert_eq!(Params::load(&path).unwrap(), p);
    let missing = Params::load(dir.join("missing.toml")).unwrap_err();
    assert!(missing.to_string().contains("missing.toml"));
}

#[test]
fn rejects_unknown_keys() {
    let e = reject("S1 = 0.1\nAp = 3e-3\n");
    assert_names(&e, "Ap", Some(2));
    assert!(e.to_string().contains("did you mean `A_p`"), "{e}");
}

#[test]
fn rejects_wrong_types() {
    assert_names(&reject("S1 = \"0.12\""), "S1", Some(1));
    assert_names(&reject("\nd2 = [0.03]"), "d2", Some(2));
    assert_names(&reject("[omega]\nvalue = 1"), "omega", Some(1));
    assert!(matches!(
        reject("K_p = true"),
        ParamError::WrongType {
            found: "boolean",
            ..
        }
    ));
}

#[test]
fn rejects_nan_and_infinity() {
    assert!(matches!(
        reject("beta_e = nan"),
        ParamError::NotFinite { .. }
    ));
    assert_names(&reject("beta_e = nan"), "beta_e", Some(1));
    assert_names(&reject("\n\np_s = inf"), "p_s", Some(3));
    assert_names(&reject("C_ip = -inf"), "C_ip", Some(1));
}

#[test]
fn rejects_malformed_toml_with_its_line() {
    let e = reject("S1 = 0.12\nS2 = = 0.09\n");
    assert!(
        matches!(e, ParamError::Syntax { line: Some(2), .. }),
        "{e:?}"
    );
    let e = reject("S1 = 0.1\nS1 = 0.2\n");
    assert!(
        matches!(e, ParamError::Syntax { line: Some(2), .. }),
        "{e:?}"
    );
}

#[test]
fn rejects_zero_or_negative_leads() {
    out_of_range("S1 = 0", "S1", 1, "(0, ∞) m");
    out_of_range("\nS2 = -0.09", "S2", 2, "(0, ∞) m");
}

#[test]
fn rejects_zero_or_negative_diameters() {
    out_of_range("d1 = 0.0", "d1", 1, "(0, ∞) m");
    out_of_range("d2 = -1e-3", "d2", 1, "(0, ∞) m");
}

#[test]
fn rejects_non_positive_areas() {
    out_of_range("A_p = 0", "A_p", 1, "(0, ∞) m²");
}

#[test]
fn rejects_non_positive_or_unphysically_stiff_bulk_modulus() {
    out_of_range("beta_e = -6.85e8", "beta_e", 1, "(0, 1e10] Pa");
    // beta_e = 1e20 was accepted, and `hhra sensitivity` ground 30 s before giving up
    out_of_range("beta_e = 1e20", "beta_e", 1, "(0, 1e10] Pa");
    // and the refused value is shown as 1e20, not as 21 digits
    assert_eq!(
        reject("beta_e = 1e20").to_string(),
        "line 1: `beta_e` = 1e20 is out of range: allowed (0, 1e10] Pa"
    );
    assert!(Params::from_toml_str("beta_e = 1e10").is_ok());
}

#[test]
fn rejects_non_positive_natural_frequency() {
    out_of_range("omega = 0", "omega", 1, "(0, ∞) rad/s");
}

#[test]
fn rejects_non_positive_inertias_masses_and_gains() {
    out_of_range("J1 = 0", "J1", 1, "(0, ∞)");
    out_of_range("J2 = -1e-4", "J2", 1, "(0, ∞)");
    out_of_range("m1 = 0", "m1", 1, "(0, ∞) kg");
    out_of_range("K_d = 0", "K_d", 1, "(0, ∞)");
    out_of_range("K_axv = -0.4", "K_axv", 1, "(0, ∞)");
    out_of_range("K_p = 0", "K_p", 1, "(0, ∞)");
    out_of_range("zeta = 0", "zeta", 1, "(0, ∞)");
}

#[test]
fn rejects_helix_angles_outside_0_90() {
    out_of_range("psi1 = 0", "psi1", 1, "(0, 90) deg");
    out_of_range("psi2 = 90", "psi2", 1, "(0, 90) deg");
}

#[test]
fn rejects_friction_that_makes_q_non_positive() {
    // Q1 > 0 needs μ1 < tan Ψ1 = tan 29.324° = 0.5617
    out_of_range("mu1 = 0.6", "mu1", 1, "tan psi1 = 0.5617");
    out_of_range("\nmu2 = 0.9", "mu2", 2, "tan psi2 = 0.868");
    // a smaller helix angle makes the nominal μ self-locking too: blamed on μ, line of Ψ
    let e = reject("psi1 = 0.2");
    assert_names(&e, "mu1", Some(1));
    out_of_range("mu1 = -0.1", "mu1", 1, "[0, ∞)");
}

#[test]
fn rejects_initial_angle_outside_the_stroke() {
    out_of_range("phi20 = 178.5", "phi20", 1, "[0, phi2_max = 178.5) deg");
    out_of_range("phi20 = -1", "phi20", 1, "[0, ∞) deg");
    // a shorter stroke that excludes the nominal φ20 = 14°
    let e = reject("\nphi2_max = 10");
    assert_names(&e, "phi20", Some(2));
}

#[test]
fn rejects_supply_below_return_pressure() {
    out_of_range("p_s = 1e5", "p_s", 1, "(p_0 = 100000, ∞) Pa");
    out_of_range("p_0 = -1", "p_0", 1, "[0, ∞) Pa");
}

#[test]
fn rejects_non_physical_auxiliary_values() {
    out_of_range("V_g1 = 0", "V_g1", 1, "(0, ∞) m³");
    out_of_range("B_l = -1", "B_l", 1, "[0, ∞)");
    out_of_range("delta_tr = 0", "delta_tr", 1, "(0, ∞) Pa");
}

#[test]
fn setters_validate_and_leave_the_set_unchanged_on_error() {
    let mut p = Params::paper();
    let e = p.set(ParamId::Ap, f64::NAN).unwrap_err();
    assert_names(&e, "A_p", None);
    assert_eq!(p, Params::paper());
    assert!(p.set_aux(AuxId::Vg2, -1.0).is_err());
    assert_eq!(p, Params::paper());
}
