//! The stage sums of the explicit Runge–Kutta methods, out = y + h Σ_j w_j k_j, in one pass
//! over the components.

use crate::scalar::Scalar;

/// Most terms a sum may have (DOP853's dense output has 12 per coefficient row).
const MAX_TERMS: usize = 12;

/// out = y + h Σ_j w_j k_j over the stages with non-zero weight, `out.len()` leading
/// components (`k` and `w` have one entry per stage; at most 12 weights are non-zero).
#[inline]
pub(super) fn combine<T: Scalar>(out: &mut [T], y: &[T], k: &[Vec<T>], w: &[f64], h: f64) {
    let m = out.len();
    let mut terms: [(&[T], f64); MAX_TERMS] = [(&[], 0.0); MAX_TERMS];
    let mut n = 0;
    for (kj, wj) in k.iter().zip(w) {
        if *wj != 0.0 {
            terms[n] = (&kj[..m], h * wj);
            n += 1;
        }
    }
    let y = &y[..m];
    match n {
        0 => out.copy_from_slice(y),
        1 => sum_pass::<T, 1>(out, y, &terms),
        2 => sum_pass::<T, 2>(out, y, &terms),
        3 => sum_pass::<T, 3>(out, y, &terms),
        4 => sum_pass::<T, 4>(out, y, &terms),
        5 => sum_pass::<T, 5>(out, y, &terms),
        6 => sum_pass::<T, 6>(out, y, &terms),
        7 => sum_pass::<T, 7>(out, y, &terms),
        8 => sum_pass::<T, 8>(out, y, &terms),
        9 => sum_pass::<T, 9>(out, y, &terms),
        10 => sum_pass::<T, 10>(out, y, &terms),
        11 => sum_pass::<T, 11>(out, y, &terms),
        _ => sum_pass::<T, MAX_TERMS>(out, y, &terms),
    }
}

/// out = y + the first `N` weighted terms, added in pairs, `(y + (a·w_a + b·w_b)) + …`, in
/// one pass over the components: one load and store of each, where a pass per pair of
/// terms reloads and stores `out` again (DOPRI5's stages have up to six terms; measured
/// with `cargo bench --bench sensitivity`, 6% of a solve). Unused trailing terms of the
/// array carry weight 0 and empty slices; `N` never reaches them.
#[inline]
fn sum_pass<T: Scalar, const N: usize>(out: &mut [T], y: &[T], terms: &[(&[T], f64); MAX_TERMS]) {
    let m = out.len();
    let ks: [&[T]; N] = std::array::from_fn(|j| &terms[j].0[..m]);
    let ws: [f64; N] = std::array::from_fn(|j| terms[j].1);
    for i in 0..m {
        let mut acc = y[i];
        let mut j = 0;
        while j + 1 < N {
            acc += ks[j][i] * ws[j] + ks[j + 1][i] * ws[j + 1];
            j += 2;
        }
        if j < N {
            acc += ks[j][i] * ws[j];
        }
        out[i] = acc;
    }
}
