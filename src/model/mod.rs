//! The sixth-order state model of the valve-controlled HHRA, eq. (19), as fixed by
//! MODEL.md.
//!
//! State $x = [φ_2, \dot φ_2, x_v, \dot x_v, p_1, p_2]$; inputs the command u(t) (rad; the
//! paper's step, or any [`crate::command::Command`]) and the load torque T_l (N·m; constant,
//! or a profile T_l(t), which adds −(Q1 + Q2)/A · (T_l(t) − T_l(0)) to ẋ2, D being affine
//! in T_l). The right-hand side is
//! $$\begin{aligned}
//! \dot x_1 &= x_2, \\\\
//! \dot x_2 &= (−B x_2 − C x_1 + A_p x_5 − A_p x_6 − D)/A, \\\\
//! \dot x_3 &= x_4, \\\\
//! \dot x_4 &= ω^2 K_p K_{axv}(u − x_1) − 2ζω x_4 − ω^2 x_3, \\\\
//! \dot x_5 &= \frac{β_e}{V_1}\left[q_1 − (C_{ip}+C_{ep})x_5 + C_{ip}x_6 − Γ x_2\right], \\\\
//! \dot x_6 &= \frac{β_e}{V_2}\left[−q_2 − (C_{ip}+C_{ep})x_6 + C_{ip}x_5 + Γ x_2\right],
//! \end{aligned}$$
//! with Γ, A, B, C, D of eq. (12) ([`gamma`], [`helix_factor`], [`coefficient_a`] …), the
//! chamber volumes of eqs. (15)-(16) ([`chamber_volumes`]) and the valve flows of
//! eqs. (13)-(14) ([`pressure_drops`], [`valve_flows`]).
//!
//! Where the paper's print differs, MODEL.md stands: φ2 = 2π x_a1 (S1+S2)/(S1 S2) (eq. 3
//! prints /S1), Q2 uses d2 (eq. 12 prints d1), λ_i ≡ Ψ_i, V2 uses φ2max − φ20 − x1 (eq. 19
//! prints the V1 expression twice), and √Δ is the signed root ([`orifice`]).
//!
//! The model knows nothing of the solvers: how [`Model`] is integrated (its
//! `OdeSystem`/`ImplicitSystem` implementations and the end-stop check) lives on the solver
//! side, in `solver::model_system`.
//!
//! Everything is written once, generic over [`Scalar`] (any num-dual number with `f64`
//! as primitive), so `f64`, `Dual64`, `DualSVec64<N>`, `HyperDual64` … all run the same
//! physics. Work that depends only on the parameters and the condition (Γ, Q_i, A…D,
//! ω², …) is done once in [`Coefficients::new`], not in every right-hand-side call.

pub mod orifice;

use num_dual::{Derivative, DualSVec64};

use crate::condition::Condition;
use crate::error::Error;
use crate::params::{AuxId, N_AUX, N_PARAMS, ParamId, Params};
pub use crate::scalar::{Real, Scalar};

pub use orifice::OrificeLaw;

/// Dimension of the state.
pub const N_STATES: usize = 6;

/// Names of the states, as in CSV headers.
pub const STATE_NAMES: [&str; N_STATES] = ["phi2", "dphi2", "xv", "dxv", "p1", "p2"];

/// Units of the states.
pub const STATE_UNITS: [&str; N_STATES] = ["rad", "rad/s", "m", "m/s", "Pa", "Pa"];

/// Structurally non-zero entries (row, column) of ∂f/∂x, read off eq. (19).
pub const JACOBIAN_PATTERN: [(usize, usize); 19] = [
    (0, 1),
    (1, 0),
    (1, 1),
    (1, 4),
    (1, 5),
    (2, 3),
    (3, 0),
    (3, 2),
    (3, 3),
    (4, 0),
    (4, 1),
    (4, 2),
    (4, 4),
    (4, 5),
    (5, 0),
    (5, 1),
    (5, 2),
    (5, 4),
    (5, 5),
];

/// Kinematics, eqs. (1)-(3): the shaft angle φ2 = φ1 + φ2¹ = 2π x_a1/S1 + 2π x_a1/S2
/// produced by an axial piston displacement x_a1 (m), in rad.
#[inline]
pub fn shaft_angle<D: Scalar>(x_a1: D, s1: D, s2: D) -> D {
    let phi1 = x_a1 * std::f64::consts::TAU / s1; // eq. (1)
    let phi21 = x_a1 * std::f64::consts::TAU / s2; // eq. (2)
    phi1 + phi21 // eq. (3), = 2π x_a1 (S1 + S2)/(S1 S2)
}

/// Γ = A_p S1 S2 / (2π (S1+S2)), the swept volume per radian of shaft rotation
/// (eq. 19's Γ, with eq. 3 as corrected in MODEL.md), m³/rad.
#[inline]
pub fn gamma<D: Scalar>(a_p: D, s1: D, s2: D) -> D {
    a_p * s1 * s2 / ((s1 + s2) * std::f64::consts::TAU)
}

/// Q_i = 2(cos Ψ_i + μ_i sin Ψ_i) / (d_i (sin Ψ_i − μ_i cos Ψ_i)) of eq. (12), 1/m, with
/// the helix angle Ψ_i in radians and the pitch diameter d_i of *this* pair (MODEL.md).
#[inline]
pub fn helix_factor<D: Scalar>(psi: D, mu: D, d: D) -> D {
    let (s, c) = psi.sin_cos();
    (c + mu * s) * 2.0 / (d * (s - mu * c))
}

/// A of eq. (12): Q1 (J1 S2/(S1+S2) + J2) + Q2 J2 + m1 S1 S2 / (2π (S1+S2)), kg·m (the
/// effective inertia, referred to the piston force).
#[inline]
pub fn coefficient_a<D: Scalar>(q1: D, q2: D, j1: D, j2: D, m1: D, s1: D, s2: D) -> D {
    let sum = s1 + s2;
    q1 * (j1 * s2 / sum + j2) + q2 * j2 + m1 * s1 * s2 / (sum * std::f64::consts::TAU)
}

/// B = (Q1 + Q2) B_l of eq. (12).
#[inline]
pub fn coefficient_b<D: Scalar>(q1: D, q2: D, b_l: f64) -> D {
    (q1 + q2) * b_l
}

/// C = (Q1 + Q2) K_l of eq. (12).
#[inline]
pub fn coefficient_c<D: Scalar>(q1: D, q2: D, k_l: f64) -> D {
    (q1 + q2) * k_l
}

/// D = Q1 (T_f13 + T_b1 + T_b2 + T_l) + Q2 (T_b1 + T_b2 + T_l) + f_13 of eq. (12), N.
#[inline]
pub fn coefficient_d<D: Scalar>(
    q1: D,
    q2: D,
    t_f13: f64,
    t_b1: f64,
    t_b2: f64,
    t_l: f64,
    f_13: f64,
) -> D {
    q1 * (t_f13 + t_b1 + t_b2 + t_l) + q2 * (t_b1 + t_b2 + t_l) + f_13
}

/// Chamber volumes (V1, V2) of eqs. (15)-(16) in terms of the shaft angle (MODEL.md):
/// V1 = V_g1 + Γ(φ20 + x1), V2 = V_g2 + Γ(φ2max − φ20 − x1), m³.
#[inline]
pub fn chamber_volumes<D: Real>(
    v_g1: f64,
    v_g2: f64,
    gamma: D,
    phi20: D,
    phi2max: D,
    x1: D,
) -> (D, D) {
    let v1 = gamma * (phi20 + x1) + v_g1;
    let v2 = gamma * (phi2max - phi20 - x1) + v_g2;
    (v1, v2)
}

/// Port pressure drops (Δ1, Δ2) of eqs. (13)-(14) and (19): for x_v ≥ 0,
/// Δ1 = p_s − p1 and Δ2 = p2 − p0; for x_v < 0, Δ1 = p1 − p0 and Δ2 = p_s − p2.
#[inline]
pub fn pressure_drops<D: Real>(xv: D, p1: D, p2: D, p_s: D, p_0: D) -> (D, D) {
    xv.where_nonnegative(|| (p_s - p1, p2 - p_0), || (p1 - p_0, p_s - p2))
}

/// Valve flows (q1, q2) = (K_d x_v √Δ1, K_d x_v √Δ2) of eqs. (13)-(14), m³/s, with √ the
/// chosen [`OrificeLaw`].
#[inline]
pub fn valve_flows<D: Real>(
    law: OrificeLaw,
    delta_tr: f64,
    k_d: D,
    xv: D,
    delta1: D,
    delta2: D,
) -> (D, D) {
    let kx = k_d * xv;
    (
        kx * law.apply(delta1, delta_tr),
        kx * law.apply(delta2, delta_tr),
    )
}

pub use crate::command::Inputs;

/// Number of [`Coefficients`] through which α enters f: the coordinates of the
/// parameter space as the right-hand side sees it (see [`Coefficients::active`]).
pub const N_ACTIVE: usize = 16;

/// The active coordinates f reads under a constant load: all but the last, the load's
/// slope (Q1 + Q2)/A, which multiplies T_l(t) − T_l(0) = 0 ([`Model::active_coordinates`]).
pub const N_ACTIVE_CONSTANT_LOAD: usize = 15;

/// Everything in eq. (19) that depends only on α, the auxiliary parameters and the
/// condition, computed once per solve.
///
/// The right-hand side reads α only through the sixteen *active* coordinates below, the
/// mechanics of eq. (19) divided through by A:
/// $$c = \left[Γ, \tfrac{A_p}{A}, \tfrac{B}{A}, \tfrac{C}{A}, \tfrac{D}{A}, β_e, C_{ip}, K_d,
/// p_s, p_0, ω^2, 2ζω, ω^2K_pK_{axv}, φ_{20}, φ_{2max}, \tfrac{Q_1 + Q_2}{A}\right];$$
/// the last, the slope of D/A in T_l (D of eq. 12 is affine in T_l), is read only under a
/// load profile, where φ̈2 gains −(Q1 + Q2)/A·(T_l(t) − T_l(0)). Under a constant load f
/// reads the first fifteen ([`Model::active_coordinates`]).
/// Since x(0) = 0 does not depend on α, the chain rule gives ∂x/∂α = (∂x/∂c)(∂c/∂α) with
/// ∂c/∂α (16×23, constant along a trajectory) from one dual evaluation of
/// [`Coefficients::new`]; the sensitivity solvers use this to integrate at most 15 (16)
/// sensitivity functions instead of 23 ([`crate::sensitivity`]).
#[derive(Debug, Clone, Copy)]
pub struct Coefficients<D> {
    /// Γ (m³/rad), eq. (19).
    pub gamma: D,
    /// A_p/A (m/kg), from eq. (12).
    pub ap_over_a: D,
    /// B/A (1/s).
    pub b_over_a: D,
    /// C/A (1/s²).
    pub c_over_a: D,
    /// D/A (rad/s²).
    pub d_over_a: D,
    /// β_e (Pa).
    pub beta_e: D,
    /// C_ip (m³/(s·Pa)).
    pub c_ip: D,
    /// K_d.
    pub k_d: D,
    /// p_s (Pa).
    pub p_s: D,
    /// p_0 (Pa).
    pub p_0: D,
    /// ω² (1/s²).
    pub omega2: D,
    /// 2ζω (1/s).
    pub two_zeta_omega: D,
    /// ω² K_p K_axv (m/(rad·s²)).
    pub loop_gain: D,
    /// φ20 (rad).
    pub phi20: D,
    /// φ2max (rad).
    pub phi2max: D,
    /// (Q1 + Q2)/A (1/(kg·m)): how a change of the load torque moves φ̈2, D/A's slope in
    /// T_l; read only under a load profile.
    pub load_over_a: D,
    /// C_ep (m³/(s·Pa)), an auxiliary constant.
    pub c_ep: f64,
    /// V_g1 (m³).
    pub v_g1: f64,
    /// V_g2 (m³).
    pub v_g2: f64,
    /// Δ_tr (Pa), used by the regularized law.
    pub delta_tr: f64,
    /// The orifice law.
    pub law: OrificeLaw,
}

impl<D: Scalar> Coefficients<D> {
    /// Coefficients from α (SI units, any number type), the auxiliary values and the load
    /// torque T_l (N·m). The command u(t) is not among them: it is an argument of
    /// [`Coefficients::rhs`].
    #[allow(non_snake_case)]
    pub fn new(alpha: &[D; N_PARAMS], aux: &[f64; N_AUX], t_l: f64, law: OrificeLaw) -> Self {
        let p = |id: ParamId| alpha[id.index()];
        let x = |id: AuxId| aux[id as usize];
        let (s1, s2, a_p) = (p(ParamId::S1), p(ParamId::S2), p(ParamId::Ap));
        let q1 = helix_factor(p(ParamId::Psi1), p(ParamId::Mu1), p(ParamId::D1));
        let q2 = helix_factor(p(ParamId::Psi2), p(ParamId::Mu2), p(ParamId::D2));
        let A = coefficient_a(
            q1,
            q2,
            p(ParamId::J1),
            p(ParamId::J2),
            p(ParamId::M1),
            s1,
            s2,
        );
        let B = coefficient_b(q1, q2, x(AuxId::Bl));
        let C = coefficient_c(q1, q2, x(AuxId::Kl));
        let D = coefficient_d(
            q1,
            q2,
            x(AuxId::Tf13),
            x(AuxId::Tb1),
            x(AuxId::Tb2),
            t_l,
            x(AuxId::F13),
        );
        let omega = p(ParamId::Omega);
        let omega2 = omega * omega;
        Self {
            gamma: gamma(a_p, s1, s2),
            ap_over_a: a_p / A,
            b_over_a: B / A,
            c_over_a: C / A,
            d_over_a: D / A,
            load_over_a: (q1 + q2) / A,
            beta_e: p(ParamId::BetaE),
            c_ip: p(ParamId::Cip),
            k_d: p(ParamId::Kd),
            p_s: p(ParamId::Ps),
            p_0: p(ParamId::P0),
            omega2,
            two_zeta_omega: p(ParamId::Zeta) * omega * 2.0,
            loop_gain: omega2 * p(ParamId::Kp) * p(ParamId::Kaxv),
            phi20: p(ParamId::Phi20),
            phi2max: p(ParamId::Phi2Max),
            c_ep: x(AuxId::Cep),
            v_g1: x(AuxId::Vg1),
            v_g2: x(AuxId::Vg2),
            delta_tr: x(AuxId::DeltaTr),
            law,
        }
    }

    /// The active coordinates c, in the order of the type's docs.
    pub fn active(&self) -> [D; N_ACTIVE] {
        [
            self.gamma,
            self.ap_over_a,
            self.b_over_a,
            self.c_over_a,
            self.d_over_a,
            self.beta_e,
            self.c_ip,
            self.k_d,
            self.p_s,
            self.p_0,
            self.omega2,
            self.two_zeta_omega,
            self.loop_gain,
            self.phi20,
            self.phi2max,
            self.load_over_a,
        ]
    }

    /// The same constants with other active coordinates, of any number type ([`Real`]
    /// ones included).
    pub fn with_active<S: Copy>(&self, c: &[S; N_ACTIVE]) -> Coefficients<S> {
        Coefficients {
            gamma: c[0],
            ap_over_a: c[1],
            b_over_a: c[2],
            c_over_a: c[3],
            d_over_a: c[4],
            beta_e: c[5],
            c_ip: c[6],
            k_d: c[7],
            p_s: c[8],
            p_0: c[9],
            omega2: c[10],
            two_zeta_omega: c[11],
            loop_gain: c[12],
            phi20: c[13],
            phi2max: c[14],
            load_over_a: c[15],
            c_ep: self.c_ep,
            v_g1: self.v_g1,
            v_g2: self.v_g2,
            delta_tr: self.delta_tr,
            law: self.law,
        }
    }
}

impl<D: Real> Coefficients<D> {
    /// The right-hand side f(x) of eq. (19) under the inputs (the command u, the load's
    /// change). Coefficients and state share the number type; [`Coefficients::lift`] turns
    /// `f64` coefficients into constants of a dual type.
    #[inline]
    pub fn rhs(&self, inputs: Inputs, x: &[D; N_STATES]) -> [D; N_STATES] {
        let [x1, x2, x3, x4, x5, x6] = *x;
        let u = inputs.u;
        // (A_p(x5 − x6) − B x2 − C x1 − D)/A
        let mut dx2 =
            self.ap_over_a * (x5 - x6) - self.b_over_a * x2 - self.c_over_a * x1 - self.d_over_a;
        if inputs.load_change != 0.0 {
            // D/A at T_l(t): D is affine in T_l with slope Q1 + Q2
            dx2 -= self.load_over_a * inputs.load_change;
        }
        let dx4 = self.loop_gain * (-x1 + u) - self.two_zeta_omega * x4 - self.omega2 * x3;
        let (d1, d2) = pressure_drops(x3, x5, x6, self.p_s, self.p_0);
        let (q1, q2) = valve_flows(self.law, self.delta_tr, self.k_d, x3, d1, d2);
        let (v1, v2) = chamber_volumes(
            self.v_g1,
            self.v_g2,
            self.gamma,
            self.phi20,
            self.phi2max,
            x1,
        );
        let gx2 = self.gamma * x2;
        // internal leakage C_ip(p2 − p1), external C_ep p_i
        let leak = self.c_ip * (x6 - x5);
        let dx5 = self.beta_e / v1 * (q1 + leak - x5 * self.c_ep - gx2);
        let dx6 = self.beta_e / v2 * (-q2 - leak - x6 * self.c_ep + gx2);
        [x2, dx2, x4, dx4, dx5, dx6]
    }
}

impl Coefficients<f64> {
    /// The same coefficients as constants of another number type.
    pub fn lift<S: Scalar>(&self) -> Coefficients<S> {
        self.with_active(&self.active().map(S::from))
    }
}

/// The HHRA closed loop for one parameter set and one condition. The solvers see it as an
/// [`crate::solver::OdeSystem`] (module `solver::model_system`); the model itself knows
/// nothing of them.
#[derive(Debug, Clone)]
pub struct Model {
    alpha: [f64; N_PARAMS],
    aux: [f64; N_AUX],
    condition: Condition,
    coefficients: Coefficients<f64>,
    jacobian_coefficients: Coefficients<DualSVec64<N_STATES>>,
}

impl Model {
    /// The model of a validated parameter set under a condition.
    pub fn new(params: &Params, condition: &Condition, law: OrificeLaw) -> Result<Self, Error> {
        params.validate()?;
        condition.validate_for(params)?;
        Ok(Self::from_alpha(
            params.alpha_si(),
            params.aux_si(),
            condition,
            law,
        ))
    }

    /// The model of a raw SI parameter vector α (no validation: for perturbed copies).
    pub fn from_alpha(
        alpha: [f64; N_PARAMS],
        aux: [f64; N_AUX],
        condition: &Condition,
        law: OrificeLaw,
    ) -> Self {
        let coefficients = Coefficients::new(&alpha, &aux, condition.load_nm, law);
        Self {
            alpha,
            aux,
            condition: condition.clone(),
            jacobian_coefficients: coefficients.lift(),
            coefficients,
        }
    }

    /// α in SI units.
    pub fn alpha(&self) -> &[f64; N_PARAMS] {
        &self.alpha
    }

    /// The auxiliary values.
    pub fn aux(&self) -> &[f64; N_AUX] {
        &self.aux
    }

    /// The condition.
    pub fn condition(&self) -> &Condition {
        &self.condition
    }

    /// The orifice law.
    pub fn law(&self) -> OrificeLaw {
        self.coefficients.law
    }

    /// The precomputed coefficients.
    pub fn coefficients(&self) -> &Coefficients<f64> {
        &self.coefficients
    }

    /// The paper's initial state, eq. (21): x(0) = 0, pressures included.
    pub fn initial_state(&self) -> [f64; N_STATES] {
        [0.0; N_STATES]
    }

    /// The command u(t) (rad) of the condition.
    #[inline]
    pub fn input(&self, t: f64) -> f64 {
        self.condition.command_rad(t)
    }

    /// The inputs at t: the command and the load's change.
    #[inline]
    pub fn inputs(&self, t: f64) -> Inputs {
        self.condition.inputs(t)
    }

    /// Whether the load follows a profile.
    pub fn has_load_profile(&self) -> bool {
        self.condition.load_profile.is_some()
    }

    /// The active coordinates ([`Coefficients::active`]) f reads under this condition: all
    /// [`N_ACTIVE`] under a load profile, the first [`N_ACTIVE_CONSTANT_LOAD`] otherwise
    /// (the load's slope multiplies a change that is 0). The sensitivity solvers integrate
    /// directions in these only, so a constant load's solves are those of fifteen
    /// coordinates whatever the load's slope.
    pub fn active_coordinates(&self) -> std::ops::Range<usize> {
        if self.has_load_profile() {
            0..N_ACTIVE
        } else {
            0..N_ACTIVE_CONSTANT_LOAD
        }
    }

    /// f(t, x), eq. (19), under the inputs at t.
    pub fn rhs(&self, t: f64, x: &[f64; N_STATES]) -> [f64; N_STATES] {
        self.coefficients.rhs(self.inputs(t), x)
    }

    /// ∂f/∂x by forward-mode dual numbers (one pass with six directions), row-major. It
    /// does not depend on u (which enters f additively).
    pub fn jacobian_x(&self, x: &[f64; N_STATES]) -> [[f64; N_STATES]; N_STATES] {
        let seeded: [DualSVec64<N_STATES>; N_STATES] =
            std::array::from_fn(|j| DualSVec64::from_re(x[j]).derivative(j));
        let f = self.jacobian_coefficients.rhs(Inputs::default(), &seeded);
        std::array::from_fn(|i| match &f[i].eps {
            Derivative(Some(v)) => std::array::from_fn(|j| v[j]),
            Derivative(None) => [0.0; N_STATES],
        })
    }
}

/// Characteristic magnitudes of the states, for absolute tolerances (atol = rtol·scale):
/// 1 rad, 10 rad/s, 1e-4 m (the valve opening of a 45° step is 3.4e-4 m), 1e-2 m/s,
/// and p_s for the pressures.
pub fn state_scale(p_s: f64) -> [f64; N_STATES] {
    [1.0, 10.0, 1e-4, 1e-2, p_s, p_s]
}
