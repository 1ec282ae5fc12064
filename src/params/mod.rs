//! The parameters of the valve-controlled HHRA: the 23 of Table 1 (α1..α23) and the
//! auxiliary quantities the paper leaves unstated (MODEL.md, "Parameters").
//!
//! Values are stored in Table 1's units, exactly as a parameter file writes them
//! (degrees for Ψ1, Ψ2, φ2max and φ20), so that saving and loading round-trips bit for
//! bit. The model never sees degrees: [`Params::alpha_si`] is the one place where angles
//! become radians, and every solver works on that SI vector α.
//!
//! ```
//! use hhra::params::{Params, ParamId};
//! let mut p = Params::paper();
//! p.set(ParamId::S1, 0.125).unwrap();
//! assert!(p.set(ParamId::D1, -0.01).is_err()); // a negative pitch diameter is rejected
//! let alpha = p.alpha_si();
//! assert!((alpha[ParamId::Psi1.index()] - 29.324_f64.to_radians()).abs() < 1e-15);
//! ```

mod file;
pub(crate) use file::closest_key;
mod table;

pub use table::{AUX, AuxId, AuxInfo, Group, PARAMS, ParamId, ParamInfo};

use crate::error::ParamError;

/// Number of sensitivity parameters α (Table 1).
pub const N_PARAMS: usize = 23;
/// Number of auxiliary parameters (MODEL.md).
pub const N_AUX: usize = AUX.len();

/// A full, validated parameter set: α1..α23 in Table 1's units plus the auxiliary values.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    alpha: [f64; N_PARAMS],
    aux: [f64; N_AUX],
}

impl Default for Params {
    fn default() -> Self {
        Self::paper()
    }
}

impl Params {
    /// The paper's nominal set (Table 1) with MODEL.md's auxiliary defaults.
    pub fn paper() -> Self {
        Self {
            alpha: std::array::from_fn(|i| PARAMS[i].nominal),
            aux: std::array::from_fn(|i| AUX[i].default),
        }
    }

    /// Value of α_i in Table 1's units (degrees for angles).
    pub fn get(&self, id: ParamId) -> f64 {
        self.alpha[id.index()]
    }

    /// Value of an auxiliary parameter (SI units).
    pub fn aux(&self, id: AuxId) -> f64 {
        self.aux[id as usize]
    }

    /// Sets α_i (Table 1's units) and re-validates the whole set; on error nothing changes.
    pub fn set(&mut self, id: ParamId, value: f64) -> Result<(), ParamError> {
        let mut next = self.clone();
        next.alpha[id.index()] = value;
        next.validate()?;
        *self = next;
        Ok(())
    }

    /// Sets a parameter without validation (crate-internal: band edges and samples are
    /// validated by their callers).
    pub(crate) fn set_unchecked(&mut self, id: ParamId, value: f64) {
        self.alpha[id.index()] = value;
    }

    /// Sets an auxiliary parameter and re-validates; on error nothing changes.
    pub fn set_aux(&mut self, id: AuxId, value: f64) -> Result<(), ParamError> {
        let mut next = self.clone();
        next.aux[id as usize] = value;
        next.validate()?;
        *self = next;
        Ok(())
    }

    /// The parameter vector α in SI units (angles in radians), as the model uses it.
    pub fn alpha_si(&self) -> [f64; N_PARAMS] {
        std::array::from_fn(|i| {
            let v = self.alpha[i];
            if PARAMS[i].degrees { v.to_radians() } else { v }
        })
    }

    /// The auxiliary values in SI units, indexed by [`AuxId`].
    pub fn aux_si(&self) -> [f64; N_AUX] {
        self.aux
    }

    /// Checks every value: finite, inside its physical range, and the cross-field rules
    /// (μ_i < tan Ψ_i so that Q_i > 0, φ20 ∈ [0, φ2max), p_s > p_0).
    pub fn validate(&self) -> Result<(), ParamError> {
        self.validate_with(&|_| None)
    }

    /// [`Params::validate`], with the file line of each key where known.
    pub(crate) fn validate_with(
        &self,
        line_of: &dyn Fn(&str) -> Option<usize>,
    ) -> Result<(), ParamError> {
        for (info, &v) in PARAMS.iter().zip(&self.alpha) {
            info.rule.check(info.key, v, info.unit, line_of(info.key))?;
        }
        for (info, &v) in AUX.iter().zip(&self.aux) {
            info.rule.check(info.key, v, info.unit, line_of(info.key))?;
        }
        // Q_i = 2(cos Ψ + μ sin Ψ) / (d (sin Ψ − μ cos Ψ)) is positive only for μ < tan Ψ
        // (eq. 12): beyond that the helical pair is self-locking.
        for (mu, psi) in [(ParamId::Mu1, ParamId::Psi1), (ParamId::Mu2, ParamId::Psi2)] {
            let tan = self.get(psi).to_radians().tan();
            let m = self.get(mu);
            if m >= tan {
                return Err(ParamError::OutOfRange {
                    key: mu.info().key.into(),
                    value: m,
                    allowed: format!(
                        "[0, tan {} = {tan:.6}) so that Q{} > 0 (eq. 12)",
                        psi.info().key,
                        if mu == ParamId::Mu1 { 1 } else { 2 }
                    ),
                    line: line_of(mu.info().key).or(line_of(psi.info().key)),
                });
            }
        }
        let (phi20, max) = (self.get(ParamId::Phi20), self.get(ParamId::Phi2Max));
        if phi20 >= max {
            return Err(ParamError::OutOfRange {
                key: "phi20".into(),
                value: phi20,
                allowed: format!("[0, phi2_max = {max}) deg"),
                line: line_of("phi20").or(line_of("phi2_max")),
            });
        }
        let (ps, p0) = (self.get(ParamId::Ps), self.get(ParamId::P0));
        if ps <= p0 {
            return Err(ParamError::OutOfRange {
                key: "p_s".into(),
                value: ps,
                allowed: format!("(p_0 = {p0}, ∞) Pa"),
                line: line_of("p_s").or(line_of("p_0")),
            });
        }
        Ok(())
    }

    /// Builds a set from raw values without validation (crate-internal: perturbed copies).
    pub(crate) fn from_raw(alpha: [f64; N_PARAMS], aux: [f64; N_AUX]) -> Self {
        Self { alpha, aux }
    }
}

/// The range rule of one field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule {
    /// `(0, ∞)`.
    Positive,
    /// `[0, ∞)`.
    NonNegative,
    /// `(lo, hi)`, both open.
    Open(f64, f64),
    /// `(0, hi]`: positive, with a physical upper bound.
    PositiveAtMost(f64),
}

impl Rule {
    fn contains(self, v: f64) -> bool {
        match self {
            Rule::Positive => v > 0.0,
            Rule::NonNegative => v >= 0.0,
            Rule::Open(lo, hi) => v > lo && v < hi,
            Rule::PositiveAtMost(hi) => v > 0.0 && v <= hi,
        }
    }

    /// The allowed range as text, e.g. `(0, ∞) m`.
    pub fn describe(self, unit: &str) -> String {
        let r = match self {
            Rule::Positive => "(0, ∞)".to_string(),
            Rule::NonNegative => "[0, ∞)".to_string(),
            Rule::Open(lo, hi) => format!("({lo}, {hi})"),
            Rule::PositiveAtMost(hi) => format!("(0, {hi:e}]"),
        };
        if unit == "-" {
            r
        } else {
            format!("{r} {unit}")
        }
    }

    fn check(self, key: &str, v: f64, unit: &str, line: Option<usize>) -> Result<(), ParamError> {
        if !v.is_finite() {
            return Err(ParamError::NotFinite {
                key: key.into(),
                value: v,
                line,
            });
        }
        if !self.contains(v) {
            return Err(ParamError::OutOfRange {
                key: key.into(),
                value: v,
                allowed: self.describe(unit),
                line,
            });
        }
        Ok(())
    }
}
