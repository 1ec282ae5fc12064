//! The number types hhra's physics runs on.
//!
//! The model (eq. 19), its coefficients (eq. 12) and the integrators are written once,
//! generic over [`Scalar`]: `f64`, and every num-dual number with `f64` as primitive
//! (`Dual64`, `DualSVec64<N>`, `HyperDual64`, …), as num-dual recommends.

use num_dual::DualNum;

/// The number types the model and the solvers run on: `f64` and every num-dual number over
/// `f64`.
pub trait Scalar: DualNum<Primitive = f64> + Copy {}
impl<T: DualNum<Primitive = f64> + Copy> Scalar for T {}
