//! Metadata of every parameter: Table 1 of the paper for α1..α23, MODEL.md for the rest.

use super::Rule;

/// Table 1's grouping of α (section 3.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Group {
    /// α1–α13: geometry, masses and friction of the actuator.
    Structural,
    /// α14–α19: initial angle, oil and supply.
    Operating,
    /// α20–α22: servo valve.
    Valve,
    /// α23: the P controller.
    Control,
}

impl Group {
    /// Lower-case name, as used in tables.
    pub fn name(self) -> &'static str {
        match self {
            Group::Structural => "structural",
            Group::Operating => "operating",
            Group::Valve => "valve",
            Group::Control => "control",
        }
    }
}

/// The sensitivity parameters α1..α23 in Table 1's order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ParamId {
    /// α1, moment of inertia of the piston J1.
    J1,
    /// α2, moment of inertia of the output shaft J2.
    J2,
    /// α3, lead of G1, S1.
    S1,
    /// α4, lead of G2, S2.
    S2,
    /// α5, helix angle of G1, Ψ1.
    Psi1,
    /// α6, helix angle of G2, Ψ2.
    Psi2,
    /// α7, friction coefficient of G1, μ1.
    Mu1,
    /// α8, friction coefficient of G2, μ2.
    Mu2,
    /// α9, pitch diameter of G1, d1.
    D1,
    /// α10, pitch diameter of G2, d2.
    D2,
    /// α11, mass of the piston m1.
    M1,
    /// α12, effective piston area A_p.
    Ap,
    /// α13, maximum angle of the output shaft φ2max.
    Phi2Max,
    /// α14, initial angle of the output shaft φ20.
    Phi20,
    /// α15, effective bulk modulus β_e.
    BetaE,
    /// α16, internal leakage coefficient C_ip.
    Cip,
    /// α17, converted flow coefficient K_d.
    Kd,
    /// α18, supply pressure p_s.
    Ps,
    /// α19, return pressure p_0.
    P0,
    /// α20, valve natural frequency ω.
    Omega,
    /// α21, valve damping ratio ζ.
    Zeta,
    /// α22, valve gain K_axv.
    Kaxv,
    /// α23, controller gain K_p.
    Kp,
}

impl ParamId {
    /// All 23 in Table 1's order.
    pub const ALL: [ParamId; 23] = [
        ParamId::J1,
        ParamId::J2,
        ParamId::S1,
        ParamId::S2,
        ParamId::Psi1,
        ParamId::Psi2,
        ParamId::Mu1,
        ParamId::Mu2,
        ParamId::D1,
        ParamId::D2,
        ParamId::M1,
        ParamId::Ap,
        ParamId::Phi2Max,
        ParamId::Phi20,
        ParamId::BetaE,
        ParamId::Cip,
        ParamId::Kd,
        ParamId::Ps,
        ParamId::P0,
        ParamId::Omega,
        ParamId::Zeta,
        ParamId::Kaxv,
        ParamId::Kp,
    ];

    /// Zero-based position in α (α1 is 0).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The paper's number i of α_i (1..=23).
    pub const fn number(self) -> usize {
        self as usize + 1
    }

    /// α_i from the paper's number i (1..=23).
    pub fn from_number(i: usize) -> Option<ParamId> {
        i.checked_sub(1).and_then(|k| Self::ALL.get(k).copied())
    }

    /// Finds a parameter by its file key (e.g. `"A_p"`).
    pub fn from_key(key: &str) -> Option<ParamId> {
        Self::ALL.into_iter().find(|p| p.info().key == key)
    }

    /// Table 1's metadata.
    pub fn info(self) -> &'static ParamInfo {
        &PARAMS[self.index()]
    }

    /// Label as the paper writes it in figures, e.g. `α12 A_p`.
    pub fn label(self) -> String {
        format!("α{} {}", self.number(), self.info().symbol)
    }
}

/// Metadata of one α_i.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamInfo {
    /// Key in parameter files and name in tables.
    pub key: &'static str,
    /// Symbol as the paper prints it.
    pub symbol: &'static str,
    /// Table 1's unit (the file's unit; angles in degrees).
    pub unit: &'static str,
    /// Table 1's description.
    pub description: &'static str,
    /// Table 1's nominal value, in `unit`.
    pub nominal: f64,
    /// Table 1's group.
    pub group: Group,
    /// Whether `unit` is degrees (converted to radians for the model).
    pub degrees: bool,
    /// Allowed range (cross-field rules are in [`super::Params::validate`]).
    pub rule: Rule,
}

const fn p(
    key: &'static str,
    symbol: &'static str,
    unit: &'static str,
    description: &'static str,
    nominal: f64,
    group: Group,
    rule: Rule,
) -> ParamInfo {
    let degrees = matches!(unit.as_bytes(), b"deg");
    ParamInfo {
        key,
        symbol,
        unit,
        description,
        nominal,
        group,
        degrees,
        rule,
    }
}

use Group::*;
use Rule::*;

/// Table 1, in order. Nominal values are the paper's (Table 1).
pub const PARAMS: [ParamInfo; 23] = [
    p(
        "J1",
        "J1",
        "kg·m²",
        "Moment of inertia of the piston",
        8.368e-4,
        Structural,
        Positive,
    ),
    p(
        "J2",
        "J2",
        "kg·m²",
        "Moment of inertia of the output shaft",
        1.057e-4,
        Structural,
        Positive,
    ),
    p("S1", "S1", "m", "Lead of G1", 0.12, Structural, Positive),
    p("S2", "S2", "m", "Lead of G2", 0.09, Structural, Positive),
    p(
        "psi1",
        "Ψ1",
        "deg",
        "Helix angle of G1",
        29.324,
        Structural,
        Open(0.0, 90.0),
    ),
    p(
        "psi2",
        "Ψ2",
        "deg",
        "Helix angle of G2",
        40.962,
        Structural,
        Open(0.0, 90.0),
    ),
    p(
        "mu1",
        "μ1",
        "-",
        "Dynamic friction coefficient of G1",
        0.005,
        Structural,
        NonNegative,
    ),
    p(
        "mu2",
        "μ2",
        "-",
        "Dynamic friction coefficient of G2",
        0.005,
        Structural,
        NonNegative,
    ),
    p(
        "d1",
        "d1",
        "m",
        "Pitch diameter of G1",
        0.068,
        Structural,
        Positive,
    ),
    p(
        "d2",
        "d2",
        "m",
        "Pitch diameter of G2",
        0.033,
        Structural,
        Positive,
    ),
    p(
        "m1",
        "m1",
        "kg",
        "Mass of piston",
        0.969,
        Structural,
        Positive,
    ),
    p(
        "A_p",
        "A_p",
        "m²",
        "Effective action area of piston",
        3.951e-3,
        Structural,
        Positive,
    ),
    p(
        "phi2_max",
        "φ2max",
        "deg",
        "Maximum angle of output shaft",
        178.5,
        Structural,
        Positive,
    ),
    p(
        "phi20",
        "φ20",
        "deg",
        "Initial angle of output shaft",
        14.0,
        Operating,
        NonNegative,
    ),
    p(
        "beta_e",
        "β_e",
        "Pa",
        "Effective bulk modulus of system",
        6.85e8,
        Operating,
        // at most 1e10 Pa: no hydraulic fluid comes near (mineral oils 1.4-2 GPa, water
        // 2.2 GPa; entrained air only lowers it), and each tenfold stiffens the hydraulic
        // mode √10-fold for the explicit solvers
        PositiveAtMost(1e10),
    ),
    p(
        "C_ip",
        "C_ip",
        "m³/(s·Pa)",
        "Internal leakage coefficient of actuator",
        3e-14,
        Operating,
        NonNegative,
    ),
    p(
        "K_d",
        "K_d",
        "m²/(s·√Pa)",
        "Converted flow coefficient",
        4.95e-4,
        Operating,
        Positive,
    ),
    p(
        "p_s",
        "p_s",
        "Pa",
        "Supply pressure",
        18e6,
        Operating,
        Positive,
    ),
    p(
        "p_0",
        "p_0",
        "Pa",
        "Return oil pressure",
        0.1e6,
        Operating,
        NonNegative,
    ),
    p(
        "omega",
        "ω",
        "rad/s",
        "Natural frequency of valve",
        134.0,
        Valve,
        Positive,
    ),
    p(
        "zeta",
        "ζ",
        "-",
        "Damping ratio of valve",
        1.1,
        Valve,
        Positive,
    ),
    p(
        "K_axv",
        "K_axv",
        "m/A",
        "Gain of valve",
        0.433,
        Valve,
        Positive,
    ),
    p(
        "K_p",
        "K_p",
        "A/rad",
        "Gain of P controller",
        0.001,
        Control,
        Positive,
    ),
];

/// The auxiliary parameters (not in α). Defaults are MODEL.md's, except `delta_tr`,
/// which only the regularized orifice law uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AuxId {
    /// Volume of the valve-to-chamber-1 channel V_g1.
    Vg1,
    /// Volume of the valve-to-chamber-2 channel V_g2.
    Vg2,
    /// External leakage coefficient C_ep.
    Cep,
    /// Load damping B_l.
    Bl,
    /// Load stiffness K_l.
    Kl,
    /// Seal-friction torque T_f13.
    Tf13,
    /// Bearing friction torque T_b1.
    Tb1,
    /// Bearing friction torque T_b2.
    Tb2,
    /// Seal-friction force f_13.
    F13,
    /// Transition pressure drop Δ_tr of the regularized orifice law.
    DeltaTr,
}

impl AuxId {
    /// All auxiliary parameters, in file order.
    pub const ALL: [AuxId; 10] = [
        AuxId::Vg1,
        AuxId::Vg2,
        AuxId::Cep,
        AuxId::Bl,
        AuxId::Kl,
        AuxId::Tf13,
        AuxId::Tb1,
        AuxId::Tb2,
        AuxId::F13,
        AuxId::DeltaTr,
    ];

    /// Metadata.
    pub fn info(self) -> &'static AuxInfo {
        &AUX[self as usize]
    }

    /// Finds an auxiliary parameter by its file key.
    pub fn from_key(key: &str) -> Option<AuxId> {
        Self::ALL.into_iter().find(|a| a.info().key == key)
    }
}

/// Metadata of one auxiliary parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuxInfo {
    /// Key in parameter files.
    pub key: &'static str,
    /// Symbol.
    pub symbol: &'static str,
    /// SI unit.
    pub unit: &'static str,
    /// What it is.
    pub description: &'static str,
    /// Default (MODEL.md).
    pub default: f64,
    /// Allowed range.
    pub rule: Rule,
}

const fn a(
    key: &'static str,
    symbol: &'static str,
    unit: &'static str,
    description: &'static str,
    default: f64,
    rule: Rule,
) -> AuxInfo {
    AuxInfo {
        key,
        symbol,
        unit,
        description,
        default,
        rule,
    }
}

/// MODEL.md's auxiliary table, in [`AuxId`] order.
pub const AUX: [AuxInfo; 10] = [
    a(
        "V_g1",
        "V_g1",
        "m³",
        "Volume of the valve-to-chamber-1 channel",
        1e-6,
        Positive,
    ),
    a(
        "V_g2",
        "V_g2",
        "m³",
        "Volume of the valve-to-chamber-2 channel",
        1e-6,
        Positive,
    ),
    a(
        "C_ep",
        "C_ep",
        "m³/(s·Pa)",
        "External leakage coefficient",
        0.0,
        NonNegative,
    ),
    a(
        "B_l",
        "B_l",
        "N·m·s/rad",
        "Load damping coefficient",
        0.0,
        NonNegative,
    ),
    a(
        "K_l",
        "K_l",
        "N·m/rad",
        "Load stiffness coefficient",
        0.0,
        NonNegative,
    ),
    a(
        "T_f13",
        "T_f13",
        "N·m",
        "Seal-friction torque of the piston",
        0.0,
        NonNegative,
    ),
    a(
        "T_b1",
        "T_b1",
        "N·m",
        "Friction torque of bearing b1",
        0.0,
        NonNegative,
    ),
    a(
        "T_b2",
        "T_b2",
        "N·m",
        "Friction torque of bearing b2",
        0.0,
        NonNegative,
    ),
    a(
        "f_13",
        "f_13",
        "N",
        "Seal-friction force of the piston",
        0.0,
        NonNegative,
    ),
    a(
        "delta_tr",
        "Δ_tr",
        "Pa",
        "Transition pressure drop of the regularized orifice law",
        1e4,
        Positive,
    ),
];
