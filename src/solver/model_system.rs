//! The HHRA [`Model`] as a system the solvers integrate: its [`OdeSystem`] and
//! [`ImplicitSystem`] implementations (eq. 19 and its dual-number Jacobian) and the
//! end-stop check that every solve of the model applies.

use crate::error::SolveError;
use crate::model::{Coefficients, JACOBIAN_PATTERN, Model, N_STATES, state_scale};
use crate::solver::{ImplicitSystem, OdeSystem};

impl OdeSystem for Model {
    fn dim(&self) -> usize {
        N_STATES
    }

    /// f(y); a `y` or `dy` not of length 6 (which [`crate::solver::solve`] refuses before
    /// it calls this) gets NaN in `dy`, which every solver rejects as a non-finite state.
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        if let (Ok(x), Ok(out)) = (
            <&[f64; N_STATES]>::try_from(y),
            <&mut [f64; N_STATES]>::try_from(&mut *dy),
        ) {
            *out = Model::rhs(self, t, x);
            return;
        }
        dy.fill(f64::NAN);
    }

    fn scale(&self) -> Vec<f64> {
        state_scale(self.coefficients().p_s).to_vec()
    }

    /// The piston's stroke ends where a chamber is empty: φ20 + φ2 must stay in [0, φ2max]
    /// (V1 and V2 then keep at least their channel volumes V_g1, V_g2).
    fn check_state(&self, t: f64, y: &[f64]) -> Result<(), SolveError> {
        check_stroke(self.coefficients(), t, y[0])
    }

    fn implicit(&self) -> Option<&dyn ImplicitSystem> {
        Some(self)
    }
}

impl ImplicitSystem for Model {
    fn jacobian_pattern(&self) -> Vec<(usize, usize)> {
        JACOBIAN_PATTERN.to_vec()
    }

    fn jacobian(&self, _t: f64, y: &[f64], values: &mut [f64]) {
        let Some(x) = y.first_chunk::<N_STATES>().filter(|_| y.len() == N_STATES) else {
            values.fill(f64::NAN);
            return;
        };
        let j = self.jacobian_x(x);
        for (v, &(r, c)) in values.iter_mut().zip(JACOBIAN_PATTERN.iter()) {
            *v = j[r][c];
        }
    }
}

/// The end-stop check of [`Model`] (and of the sensitivity systems built on it):
/// φ20 + φ2 ∈ [0, φ2max].
pub fn check_stroke(c: &Coefficients<f64>, t: f64, phi2: f64) -> Result<(), SolveError> {
    let angle = c.phi20 + phi2;
    if !(0.0..=c.phi2max).contains(&angle) {
        return Err(SolveError::NonPhysical {
            t,
            what: format!(
                "the piston reached an end stop: φ20 + φ2 = {:.2}° is outside [0, φ2max = {:.2}°]",
                angle.to_degrees(),
                c.phi2max.to_degrees()
            ),
        });
    }
    Ok(())
}
