//! The stage sums of the explicit Runge–Kutta methods, out = y + h Σ_j w_j k_j, in one pass
//! over the components.

use crate::scalar::Scalar;

/// Most terms a sum may have (DOP853's dense output has 12 per coefficient row).
const MAX_TERMS: usize = 12;

/// The stages whose weight in `w` is non-zero, in order (at most 12 are in every tableau
/// here; more would be a mistyped tableau, which no solve could then integrate).
pub(super) fn nonzero(w: &[f64]) -> Vec<usize> {
    let at: Vec<usize> = (0..w.len()).filter(|&j| w[j] != 0.0).collect();
    assert!(at.len() <= MAX_TERMS, "a stage sum of {} terms", at.len());
    at
}

/// out = y + h Σ_j w_j k_j over the stages with non-zero weight, `out.len()` leading
/// components (`k` and `w` have one entry per stage; at most 12 weights are non-zero).
#[inline]
pub(super) fn combine<T: Scalar>(out: &mut [T], y: &[T], k: &[Vec<T>], w: &[f64], h: f64) {
    let mut at = [0; MAX_TERMS];
    let mut n = 0;
    for (j, wj) in w.iter().enumerate() {
        if *wj != 0.0 {
            at[n] = j;
            n += 1;
        }
    }
    combine_at(out, y, k, w, &at[..n], h);
}

/// [`combine`] over the stages `at` (those of non-zero weight, in order, from
/// [`nonzero`] once per solve): the same sum, without finding them again each step.
#[inline]
pub(super) fn combine_at<T: Scalar>(
    out: &mut [T],
    y: &[T],
    k: &[Vec<T>],
    w: &[f64],
    at: &[usize],
    h: f64,
) {
    match at.len() {
        0 => out.copy_from_slice(&y[..out.len()]),
        1 => sum_pass::<T, 1>(out, y, k, w, at, h),
        2 => sum_pass::<T, 2>(out, y, k, w, at, h),
        3 => sum_pass::<T, 3>(out, y, k, w, at, h),
        4 => sum_pass::<T, 4>(out, y, k, w, at, h),
        5 => sum_pass::<T, 5>(out, y, k, w, at, h),
        6 => sum_pass::<T, 6>(out, y, k, w, at, h),
        7 => sum_pass::<T, 7>(out, y, k, w, at, h),
        8 => sum_pass::<T, 8>(out, y, k, w, at, h),
        9 => sum_pass::<T, 9>(out, y, k, w, at, h),
        10 => sum_pass::<T, 10>(out, y, k, w, at, h),
        11 => sum_pass::<T, 11>(out, y, k, w, at, h),
        _ => sum_pass::<T, MAX_TERMS>(out, y, k, w, at, h),
    }
}

/// out = y + the `N` weighted terms of the stages `at`, added in pairs,
/// `(y + (a·w_a + b·w_b)) + …`, in one pass over the components: one load and store of
/// each, where a pass per pair of terms reloads and stores `out` again (DOPRI5's stages
/// have up to six terms; measured with `cargo bench --bench sensitivity`, 6% of a solve).
#[inline]
fn sum_pass<T: Scalar, const N: usize>(
    out: &mut [T],
    y: &[T],
    k: &[Vec<T>],
    w: &[f64],
    at: &[usize],
    h: f64,
) {
    let m = out.len();
    let ks: [&[T]; N] = std::array::from_fn(|j| &k[at[j]][..m]);
    let ws: [f64; N] = std::array::from_fn(|j| h * w[at[j]]);
    let y = &y[..m];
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
