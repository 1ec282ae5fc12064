//! The number types hhra's physics runs on.
//!
//! The model (eq. 19), its coefficients (eq. 12) and the integrators are written once,
//! generic over [`Scalar`]: `f64`, and every num-dual number with `f64` as primitive
//! (`Dual64`, `DualSVec64<N>`, `HyperDual64`, …), as num-dual recommends.
//!
//! The right-hand side of eq. (19) asks less of its numbers than the coefficients do (no
//! trigonometry, no derivatives of its own): the four operations, the signed root of the
//! flow law and a choice by sign. That is [`Real`], which every [`Scalar`] is, and so is
//! [`Lanes`]: several samples' values of one quantity side by side, on which each
//! operation acts lane by lane. The Monte Carlo solves its batches of samples on `Lanes`
//! ([`crate::sampling`]), so the compiler computes them as vectors (AVX2: four lanes an
//! instruction) with the same one copy of the physics, and each lane gets exactly the
//! operations, and so the bits, that the sample alone in `f64` would.

use std::ops::{Add, Div, Mul, Neg, Sub, SubAssign};

use num_dual::DualNum;

use crate::model::orifice::{regularized_root, signed_root};

/// The number types the model and the solvers run on: `f64` and every num-dual number over
/// `f64`.
pub trait Scalar: DualNum<Primitive = f64> + Copy {}
impl<T: DualNum<Primitive = f64> + Copy> Scalar for T {}

/// The arithmetic of eq. (19)'s right-hand side ([`crate::model::Coefficients::rhs`]):
/// every [`Scalar`], and [`Lanes`].
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + SubAssign
{
    /// The flow law's signed root sign(x)·√|x| ([`signed_root`]).
    fn signed_root(self) -> Self;

    /// The regularized law's root ([`regularized_root`]).
    fn regularized_root(self, delta_tr: f64) -> Self;

    /// `a()` where `self` (its real part) is ≥ 0, `b()` elsewhere (NaN included): a pair
    /// of values, of which a single number computes only the one it takes (a dual
    /// number's are wide), and lanes both, to choose lane by lane.
    fn where_nonnegative(
        self,
        a: impl FnOnce() -> (Self, Self),
        b: impl FnOnce() -> (Self, Self),
    ) -> (Self, Self);
}

impl<D: Scalar> Real for D {
    #[inline]
    fn signed_root(self) -> Self {
        signed_root(self)
    }

    #[inline]
    fn regularized_root(self, delta_tr: f64) -> Self {
        regularized_root(self, delta_tr)
    }

    #[inline]
    fn where_nonnegative(
        self,
        a: impl FnOnce() -> (Self, Self),
        b: impl FnOnce() -> (Self, Self),
    ) -> (Self, Self) {
        if self.re() >= 0.0 { a() } else { b() }
    }
}

/// `L` values of one quantity, one per sample of a batch; every operation acts lane by
/// lane, as `f64` would on each (the same IEEE operations in the same order: a lane's
/// results are bitwise those of its sample alone).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lanes<const L: usize>(pub [f64; L]);

impl<const L: usize> Lanes<L> {
    /// Every lane `v`.
    #[inline]
    pub fn splat(v: f64) -> Self {
        Self([v; L])
    }

    /// `f` of each lane.
    #[inline]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut out = self.0;
        for v in &mut out {
            *v = f(*v);
        }
        Self(out)
    }

    /// `f` of each pair of lanes.
    #[inline]
    fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut out = self.0;
        for (v, w) in out.iter_mut().zip(other.0) {
            *v = f(*v, w);
        }
        Self(out)
    }
}

macro_rules! lane_ops {
    ($($op:ident $method:ident $sym:tt),*) => {$(
        impl<const L: usize> $op for Lanes<L> {
            type Output = Self;
            #[inline]
            fn $method(self, other: Self) -> Self {
                self.zip(other, |a, b| a $sym b)
            }
        }
        impl<const L: usize> $op<f64> for Lanes<L> {
            type Output = Self;
            #[inline]
            fn $method(self, other: f64) -> Self {
                self.map(|a| a $sym other)
            }
        }
    )*};
}
lane_ops!(Add add +, Sub sub -, Mul mul *, Div div /);

impl<const L: usize> Neg for Lanes<L> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

impl<const L: usize> SubAssign for Lanes<L> {
    #[inline]
    fn sub_assign(&mut self, other: Self) {
        *self = *self - other;
    }
}

impl<const L: usize> Real for Lanes<L> {
    /// √|x| and the choice by sign in every lane, as selects so the lanes run as vectors:
    /// √|x| − 0 is √x where x > 0, 0 − √|x| is −√(−x) where x < 0, bit for bit, and 0 and
    /// NaN give 0 − 0 = +0 as [`signed_root`] does.
    #[inline]
    fn signed_root(self) -> Self {
        let mut out = self.0;
        for v in &mut out {
            let x = *v;
            let r = x.abs().sqrt();
            let positive = if x > 0.0 { r } else { 0.0 };
            let negative = if x < 0.0 { r } else { 0.0 };
            *v = positive - negative;
        }
        Self(out)
    }

    #[inline]
    fn regularized_root(self, delta_tr: f64) -> Self {
        let root = self.signed_root();
        let blend = self.map(|x| regularized_root(x, delta_tr));
        let mut out = blend.0;
        for ((v, x), r) in out.iter_mut().zip(self.0).zip(root.0) {
            if x.abs() >= delta_tr {
                *v = r;
            }
        }
        Self(out)
    }

    #[inline]
    fn where_nonnegative(
        self,
        a: impl FnOnce() -> (Self, Self),
        b: impl FnOnce() -> (Self, Self),
    ) -> (Self, Self) {
        let ((a0, a1), (b0, b1)) = (a(), b());
        let choose = |a: Self, b: Self| {
            let mut out = b.0;
            for ((v, c), a) in out.iter_mut().zip(self.0).zip(a.0) {
                if c >= 0.0 {
                    *v = a;
                }
            }
            Self(out)
        };
        (choose(a0, b0), choose(a1, b1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each lane of every operation is bitwise the `f64` operation, at the signed root's
    /// cases (positive, negative, ±0, NaN) and the regularized law's two sides.
    #[test]
    fn lanes_are_bitwise_their_f64() {
        let xs = [2.5e6, -3.1e5, 0.0, -0.0, f64::NAN, 1.0e3, -2.0e4, 7.7e7];
        let ys = [1.5, -2.0, 3.0e-9, 4.0, -0.0, 1e300, 2.0, -5.0];
        let (x, y) = (Lanes(xs), Lanes(ys));
        let same = |lanes: Lanes<8>, f: &dyn Fn(f64, f64) -> f64| {
            for l in 0..8 {
                let want = f(xs[l], ys[l]);
                assert!(
                    lanes.0[l].to_bits() == want.to_bits()
                        || (want.is_nan() && lanes.0[l].is_nan()),
                    "lane {l}: {} against {want}",
                    lanes.0[l]
                );
            }
        };
        same(x + y, &|a, b| a + b);
        same(x - y, &|a, b| a - b);
        same(x * y, &|a, b| a * b);
        same(x / y, &|a, b| a / b);
        same(-x, &|a, _| -a);
        same(x * 0.3, &|a, _| a * 0.3);
        same(x / 7.0, &|a, _| a / 7.0);
        same(x + 1.0, &|a, _| a + 1.0);
        same(x - 1.0, &|a, _| a - 1.0);
        same(Real::signed_root(x), &|a, _| signed_root(a));
        same(Real::regularized_root(x, 2.5e4), &|a, _| {
            regularized_root(a, 2.5e4)
        });
        let (chosen, other) = x.where_nonnegative(|| (x, y), || (y, x));
        same(chosen, &|a, b| a.where_nonnegative(|| (a, b), || (b, a)).0);
        same(other, &|a, b| a.where_nonnegative(|| (a, b), || (b, a)).1);
        let mut z = x;
        z -= y;
        same(z, &|a, b| a - b);
    }
}
