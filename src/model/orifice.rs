//! The orifice law √Δ of the valve flows, eqs. (13)-(14).
//!
//! The paper writes q = K_d x_v √Δ. MODEL.md fixes the root as the *signed* root
//! √Δ := sign(Δ)·√|Δ|, so that flow reverses when a chamber pressure passes the port
//! pressure (the paper's zero initial pressures start below p_0). Its derivative
//! 1/(2√|Δ|) is unbounded at Δ = 0, which the nominal trajectories cross; first-order
//! sensitivities survive that (the singularity is integrable), second-order ones do not.
//!
//! [`OrificeLaw::Regularized`] replaces the root below a transition pressure drop Δ_tr by
//! the odd quintic
//! $$g(Δ) = \sqrt{Δ_{tr}}\\,\left(\tfrac{45}{32}s − \tfrac{9}{16}s^3 + \tfrac{5}{32}s^5\right),\quad s = Δ/Δ_{tr},$$
//! which is laminar (linear, slope 45/(32√Δ_tr)) to leading order at Δ = 0, monotone, and
//! matches the root's value, first and second derivative at |Δ| = Δ_tr: the law is C²
//! everywhere and *equal* to the signed root for |Δ| ≥ Δ_tr.
//!
//! Neither law produces NaN for any dual type at Δ = 0: there the signed root returns an
//! exact zero with zero derivatives (the derivative does not exist; zero is the symmetric
//! choice, and the set of such points has measure zero along a trajectory).

use super::{Real, Scalar};

/// Which flow law the valve uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OrificeLaw {
    /// The paper's signed square root (default).
    #[default]
    SignedRoot,
    /// C² laminar–turbulent blend below Δ_tr (the auxiliary parameter `delta_tr`).
    Regularized,
}

impl OrificeLaw {
    /// g(Δ) for this law; `delta_tr` is only read by [`OrificeLaw::Regularized`].
    #[inline]
    pub fn apply<D: Real>(self, delta: D, delta_tr: f64) -> D {
        match self {
            OrificeLaw::SignedRoot => delta.signed_root(),
            OrificeLaw::Regularized => delta.regularized_root(delta_tr),
        }
    }

    /// Name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            OrificeLaw::SignedRoot => "signed-root",
            OrificeLaw::Regularized => "regularized",
        }
    }
}

/// sign(Δ)·√|Δ| (MODEL.md, eqs. 13-14); exactly zero, with zero derivatives, at Δ = 0.
#[inline]
pub fn signed_root<D: Scalar>(delta: D) -> D {
    let r = delta.re();
    if r > 0.0 {
        delta.sqrt()
    } else if r < 0.0 {
        -(-delta).sqrt()
    } else {
        D::zero()
    }
}

/// The C² regularized root: the odd quintic of the module docs for |Δ| < Δ_tr, the signed
/// root above.
#[inline]
pub fn regularized_root<D: Scalar>(delta: D, delta_tr: f64) -> D {
    if delta.re().abs() >= delta_tr {
        return signed_root(delta);
    }
    let s = delta / delta_tr;
    let s2 = s * s;
    s * (s2 * (s2 * (5.0 / 32.0) - 9.0 / 16.0) + 45.0 / 32.0) * delta_tr.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::{Dual2_64, Dual64, HyperDual64};

    #[test]
    fn no_nan_at_zero_for_any_dual() {
        for law in [OrificeLaw::SignedRoot, OrificeLaw::Regularized] {
            let d = law.apply(Dual64::from_re(0.0).derivative(), 1e4);
            assert!(d.re.is_finite() && d.eps.is_finite());
            let d2 = law.apply(Dual2_64::from_re(0.0).derivative(), 1e4);
            assert!(d2.re.is_finite() && d2.v1.is_finite() && d2.v2.is_finite());
            let h = law.apply(HyperDual64::from_re(0.0).derivative1().derivative2(), 1e4);
            assert!(h.re.is_finite() && h.eps1.is_finite() && h.eps1eps2.is_finite());
            assert_eq!(law.apply(0.0, 1e4), 0.0);
        }
    }

    #[test]
    fn regularized_is_c2_and_equal_above_transition() {
        let dtr = 2.5e4;
        // value, first and second derivative continuous at ±Δ_tr
        for sign in [1.0, -1.0] {
            let at = |x: f64| {
                let d = regularized_root(Dual2_64::from_re(x).derivative(), dtr);
                (d.re, d.v1, d.v2)
            };
            let lo = at(sign * dtr * (1.0 - 1e-12));
            let hi = at(sign * dtr);
            assert!((lo.0 - hi.0).abs() < 1e-9 * hi.0.abs());
            assert!((lo.1 - hi.1).abs() < 1e-9 * hi.1.abs());
            assert!((lo.2 - hi.2).abs() < 1e-8 * hi.2.abs());
        }
        assert_eq!(regularized_root(4e6, dtr), 2e3);
        assert_eq!(regularized_root(-4e6, dtr), -2e3);
        // monotone: positive slope everywhere
        for k in -100..=100 {
            let x = k as f64 / 100.0 * 1.5 * dtr;
            let d = regularized_root(Dual64::from_re(x).derivative(), dtr);
            assert!(d.eps > 0.0, "slope at {x}");
        }
    }
}
