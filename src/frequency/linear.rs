//! The model linearized at its operating point, for comparison with the measured response.
//!
//! At the state x* the step to the sine's offset settles to (the state after
//! [`SETTLE_S`] of the step; it is the point about which the sine then swings), eq. (19)
//! is linearized as ẋ = J δx + b δu with J = ∂f/∂x (one dual pass,
//! [`Model::jacobian_x`]) and b = ∂f/∂u = [0, 0, 0, ω²K_pK_axv, 0, 0]. The transfer function
//! from u to φ2 is G(jω) = e_1ᵀ (jωI − J)⁻¹ b, solved as a complex 6×6 system by LU.
//!
//! Where it does not hold: at the settled state x_v ≈ 0, so the valve's flow–pressure
//! coefficient ∂q/∂Δ = K_d x_v/(2√Δ) vanishes and the hydraulic mode is damped by leakage
//! alone, while a sine of any finite amplitude opens the valve both ways, whose flow gains
//! K_d√Δ differ between the branches x_v ≷ 0 unless p1 = p2 = (p_s + p0)/2 (MODEL.md's
//! switched orifice); J takes the branch of sign(x_v*) only.

use nalgebra::{Complex, SMatrix, SVector};

use crate::condition::Condition;
use crate::error::Error;
use crate::model::{Model, N_STATES};
use crate::solver::{Method, SolveOptions, solve};

/// How long the step to the offset runs before the state is taken as settled (s).
pub const SETTLE_S: f64 = 1.0;

/// The operating point x* and the linearization (J, b) about it.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearization {
    /// x* (the state after [`SETTLE_S`] of the step to the offset).
    pub state: [f64; N_STATES],
    /// ∂f/∂x at x*, row-major.
    pub jacobian: [[f64; N_STATES]; N_STATES],
    /// ∂f/∂u.
    pub input: [f64; N_STATES],
}

impl Linearization {
    /// The linearization of `model` (whose condition's amplitude is the offset; its
    /// command is replaced by the step) about its settled state.
    pub fn new(model: &Model, rtol: f64) -> Result<Self, Error> {
        let condition = Condition {
            command: crate::command::Command::Step,
            ..model.condition().clone()
        }
        .with_grid(SETTLE_S, SETTLE_S)?;
        let step = Model::from_alpha(*model.alpha(), *model.aux(), &condition, model.law());
        let s = solve(
            &step,
            &step.initial_state(),
            &condition.output_times(),
            Method::Dopri5,
            &SolveOptions::with_rtol(rtol),
        )?;
        let state: [f64; N_STATES] = std::array::from_fn(|r| s.final_state()[r]);
        let mut input = [0.0; N_STATES];
        input[3] = step.coefficients().loop_gain;
        Ok(Self {
            state,
            jacobian: step.jacobian_x(&state),
            input,
        })
    }

    /// G(j 2πf) from u to φ2.
    pub fn transfer(&self, freq_hz: f64) -> Complex<f64> {
        let w = std::f64::consts::TAU * freq_hz;
        let m = SMatrix::<Complex<f64>, N_STATES, N_STATES>::from_fn(|r, c| {
            let diag = if r == c {
                Complex::new(0.0, w)
            } else {
                Complex::new(0.0, 0.0)
            };
            diag - Complex::new(self.jacobian[r][c], 0.0)
        });
        let b = SVector::<Complex<f64>, N_STATES>::from_fn(|r, _| Complex::new(self.input[r], 0.0));
        match m.lu().solve(&b) {
            Some(x) => x[0],
            None => Complex::new(f64::NAN, f64::NAN),
        }
    }
}
