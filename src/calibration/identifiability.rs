//! What the data can tell apart: the singular values and directions of the scaled
//! sensitivity matrix over all 23 parameters, and Brun et al.'s collinearity index.
//!
//! **The scaled sensitivity matrix.** Row k of column c of an experiment, parameter i:
//! $$S_{k,i} = \frac{α_i}{σ_c}\frac{∂y_c(t_k)}{∂α_i} = \frac{1}{σ_c}\frac{∂y_c(t_k)}{∂\ln α_i},$$
//! the exact trajectory sensitivities of eq. (20b) at the sample times, stacked over the
//! experiments and their columns (the fit's J in all 23 log-parameters, its sign aside).
//! Near the optimum χ²(θ + δ) − χ²(θ) ≈ δᵀSᵀSδ, so a right singular vector v_r with
//! singular value s_r is a combination Σ v_ri ln α_i the data pin to a standard error
//! 1/s_r, and a direction with s_r = 0 changes no measured value at all.
//!
//! **Exact null directions.** A parameter change that leaves every combination the
//! right-hand side reads unchanged is a null direction of S whatever the data. Dividing the
//! pressure equations of eq. (19) through by Γ,
//! $$\dot p_1 = \frac{β_e}{φ_{20} + V_{g1}/Γ + x_1}\left[\frac{K_d}{Γ} x_v \sqrt{Δ_1}
//! − \frac{C_{ip}}{Γ}(p_1 − p_2) − \dot x_1\right]$$
//! (and p2 alike with φ2max − φ20 + V_g2/Γ − x1), shows that under the paper's
//! auxiliaries (B_l = K_l = C_ep = 0, no friction torques) α enters through twelve
//! combinations only: A_p/A and D/A = T_l (Q1 + Q2)/A (the mechanics), β_e, K_d/Γ, C_ip/Γ,
//! the chamber volumes in units of Γ, p_s, p_0 (the hydraulics) and ω², 2ζω, ω²K_pK_axv
//! (the valve). So 23 − 12 = 11 directions are null whatever is measured: J1, J2 and m1
//! trade through A, each screw pair's helix angle, friction coefficient and diameter
//! through its Q_i, K_p with K_axv through ω²K_pK_axv, and Γ (the leads, the area) with
//! K_d, C_ip and the angles, which scale the flows and the volumes together. Where no spool
//! position is measured, only K_d·K_p·K_axv enters φ2, p1 and p2 (x_v is linear in
//! K_pK_axv, the flows in K_d x_v): a twelfth. With no load in any experiment D/A = 0,
//! one more. The sensitivities along these directions satisfy a homogeneous linear
//! equation from zero, so they vanish in the integrator's arithmetic too: their singular
//! values are at round-off (measured s_r/s_1 ≤ 3·10⁻¹⁶ on the example data, where the
//! weakest direction the data determine has 1.3·10⁻⁴). A direction with s_r/s_1 below
//! [`NULL_THRESHOLD`] is counted as not identifiable at all.
//!
//! **The collinearity index** (Brun, Reichert & Künsch 2001, *Water Resour. Res.* 37(4),
//! eq. 8): with the columns of S normalised to unit length, S̃_j = S_j/‖S_j‖, a parameter
//! subset K has
//! $$γ_K = \frac{1}{\sqrt{λ_{min}(\tilde S_K^T \tilde S_K)}} = \frac{1}{σ_{min}(\tilde S_K)},$$
//! the factor by which a change of one parameter of K can be compensated, to 1/γ_K of its
//! effect, by the others. γ = 1 for orthogonal effects; Brun et al. take 10-15 as the limit
//! of a practically identifiable subset. γ is computed from the R of one QR factorisation,
//! S = QR (S̃_K = Q R_K D_K⁻¹, so σ(S̃_K) = σ(R_K D_K⁻¹)), not from the Gram matrix, whose
//! round-off would hide any σ_min below 10⁻⁸; a σ_min below [`NULL_THRESHOLD`] (an exact
//! null direction, round-off) is reported as γ = ∞. The importance of a parameter is Brun's δ^msqr_j = ‖S_j‖/√N.

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::calibration::file::Experiment;
use crate::calibration::fit::{Fit, FitOptions, response};
use crate::error::Error;
use crate::params::{ParamId, Params};

/// A direction with s_r/s_1 below this is not identifiable at all: nine orders above the
/// exact null directions (round-off, ≤ 3·10⁻¹⁶ measured), three below the weakest
/// direction the example data determine (1.3·10⁻⁴).
pub const NULL_THRESHOLD: f64 = 1e-7;

/// Brun et al.'s practical limit of the collinearity index: a subset with γ above it is
/// poorly identifiable (a change of one parameter is compensated by the others to 1/γ).
pub const COLLINEARITY_LIMIT: f64 = 15.0;

/// The identifiability analysis at one parameter set.
#[derive(Debug, Clone, PartialEq)]
pub struct Identifiability {
    /// The parameters, Table 1's order (the columns of S).
    pub params: Vec<ParamId>,
    /// Rows of S (measured values).
    pub n_rows: usize,
    /// δ^msqr_i = ‖S_i‖/√N of each parameter.
    pub importance: Vec<f64>,
    /// Singular values of S, descending.
    pub singular_values: Vec<f64>,
    /// `directions[r][i]`: component i (in ln α_i) of the right singular vector of
    /// singular value r, its largest component positive.
    pub directions: Vec<Vec<f64>>,
    /// R D⁻¹ of S = QR with D the column norms (zero columns left zero).
    r_normalized: DMatrix<f64>,
}

impl Identifiability {
    /// The analysis of `params` against `experiments`, column c of experiment e weighted
    /// by `sigma[e][c]`.
    pub fn at(
        params: &Params,
        experiments: &[Experiment],
        sigma: &[Vec<f64>],
        options: &FitOptions,
    ) -> Result<Self, Error> {
        let ids = ParamId::ALL.to_vec();
        let alpha = params.alpha_si();
        let responses = experiments
            .par_iter()
            .map(|e| response(params, e, &ids, true, options))
            .collect::<Result<Vec<_>, Error>>()?;
        let n_rows: usize = experiments.iter().map(Experiment::len).sum();
        let p = ids.len();
        let mut s = DMatrix::<f64>::zeros(n_rows, p);
        let mut row = 0;
        for ((e, sig), resp) in experiments.iter().zip(sigma).zip(&responses) {
            let lambda = resp
                .lambda
                .as_ref()
                .expect("the sensitivities were asked for");
            for (series, &sc) in e.series.iter().zip(sig) {
                let state = series.observable.state();
                for k in 0..e.t.len() {
                    for (i, (id, l)) in ids.iter().zip(lambda).enumerate() {
                        s[(row, i)] = alpha[id.index()] * l[k][state] / sc;
                    }
                    row += 1;
                }
            }
        }
        Ok(Self::of_matrix(ids, s))
    }

    /// The analysis at a fit's optimum, with its weights, over the experiments it fitted.
    pub fn of_fit(
        fit: &Fit,
        experiments: &[Experiment],
        options: &FitOptions,
    ) -> Result<Self, Error> {
        Self::at(
            &fit.fitted,
            experiments,
            &fit.sigma_by_experiment(),
            options,
        )
    }

    /// The analysis of a scaled sensitivity matrix S (rows: measured values; columns:
    /// `params`).
    pub fn of_matrix(params: Vec<ParamId>, s: DMatrix<f64>) -> Self {
        let n_rows = s.nrows();
        let p = s.ncols();
        let norms: Vec<f64> = (0..p).map(|i| s.column(i).norm()).collect();
        let importance = norms
            .iter()
            .map(|v| v / (n_rows.max(1) as f64).sqrt())
            .collect();
        // S = QR; the singular values and right vectors of S are R's
        let r = if n_rows >= p {
            s.qr().r()
        } else {
            // fewer rows than parameters: R of the padded matrix
            let mut padded = DMatrix::zeros(p, p);
            padded.view_mut((0, 0), (n_rows, p)).copy_from(&s);
            padded.qr().r()
        };
        let (singular_values, directions) = right_singular(&r);
        let mut r_normalized = r;
        for (i, &n) in norms.iter().enumerate() {
            let scale = if n > 0.0 { 1.0 / n } else { 0.0 };
            r_normalized.column_mut(i).scale_mut(scale);
        }
        Self {
            params,
            n_rows,
            importance,
            singular_values,
            directions,
            r_normalized,
        }
    }

    /// s_r / s_1.
    pub fn relative(&self, r: usize) -> f64 {
        let top = self.singular_values.first().copied().unwrap_or(0.0);
        if top > 0.0 {
            self.singular_values[r] / top
        } else {
            0.0
        }
    }

    /// Directions the data determine at all: s_r/s_1 ≥ [`NULL_THRESHOLD`].
    pub fn n_identifiable(&self) -> usize {
        (0..self.singular_values.len())
            .filter(|&r| self.relative(r) >= NULL_THRESHOLD)
            .count()
    }

    /// ‖S v‖ for a direction v in ln α (Table 1's order): how much a unit step along v
    /// changes the weighted data, from the singular values and directions.
    pub fn effect(&self, v: &[f64]) -> f64 {
        self.singular_values
            .iter()
            .zip(&self.directions)
            .map(|(s, d)| (s * d.iter().zip(v).map(|(a, b)| a * b).sum::<f64>()).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    /// The standard error 1/s_r of the combination Σ v_ri ln α_i (∞ for s_r = 0).
    pub fn direction_std_error(&self, r: usize) -> f64 {
        1.0 / self.singular_values[r]
    }

    /// Brun's collinearity index γ_K of a subset of the parameters (∞ where one of them has
    /// no effect on the data, or the subset is degenerate).
    pub fn collinearity(&self, subset: &[ParamId]) -> f64 {
        let cols: Vec<usize> = subset
            .iter()
            .map(|id| {
                self.params
                    .iter()
                    .position(|p| p == id)
                    .expect("a parameter of the analysis")
            })
            .collect();
        if cols.iter().any(|&c| self.importance[c] == 0.0) {
            return f64::INFINITY;
        }
        let m = self.r_normalized.select_columns(&cols);
        let (s, _) = right_singular(&m);
        gamma_of(s.last().copied().unwrap_or(0.0))
    }

    /// The `n` parameters of largest importance δ^msqr, most important first.
    pub fn most_sensitive(&self, n: usize) -> Vec<ParamId> {
        let mut order: Vec<usize> = (0..self.params.len()).collect();
        order.sort_by(|&a, &b| self.importance[b].total_cmp(&self.importance[a]));
        order.iter().take(n).map(|&i| self.params[i]).collect()
    }

    /// γ of every subset of 2 to `max_size` of the `top` most sensitive parameters, by size,
    /// then by the subsets' order of importance.
    pub fn collinearity_subsets(&self, top: usize, max_size: usize) -> Vec<(Vec<ParamId>, f64)> {
        let base = self.most_sensitive(top);
        let mut subsets = Vec::new();
        for size in 2..=max_size.min(base.len()) {
            let mut pick: Vec<usize> = (0..size).collect();
            loop {
                subsets.push(pick.iter().map(|&i| base[i]).collect::<Vec<_>>());
                // next combination in lexicographic order
                let Some(i) = (0..size).rev().find(|&i| pick[i] < base.len() - size + i) else {
                    break;
                };
                pick[i] += 1;
                for j in i + 1..size {
                    pick[j] = pick[j - 1] + 1;
                }
            }
        }
        subsets
            .into_par_iter()
            .map(|k| {
                let g = self.collinearity(&k);
                (k, g)
            })
            .collect()
    }
}

/// γ = 1/σ_min of unit columns; ∞ where σ_min is below [`NULL_THRESHOLD`] (an exact null
/// direction, whose σ_min is round-off and whose 1/σ_min would be noise).
pub(crate) fn gamma_of(sigma_min: f64) -> f64 {
    if sigma_min >= NULL_THRESHOLD {
        1.0 / sigma_min
    } else {
        f64::INFINITY
    }
}

/// Singular values (descending) and right singular vectors (as rows, each with its largest
/// component positive) of a matrix with at least as many rows as columns, or padded.
pub(crate) fn right_singular(m: &DMatrix<f64>) -> (Vec<f64>, Vec<Vec<f64>>) {
    let p = m.ncols();
    if p == 0 {
        return (Vec::new(), Vec::new());
    }
    let padded;
    let m = if m.nrows() < p {
        padded = {
            let mut z = DMatrix::zeros(p, p);
            z.view_mut((0, 0), (m.nrows(), p)).copy_from(m);
            z
        };
        &padded
    } else {
        m
    };
    let svd = m.clone().svd(false, true);
    let v_t = svd.v_t.expect("asked for");
    let mut order: Vec<usize> = (0..p).collect();
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let values = order.iter().map(|&r| svd.singular_values[r]).collect();
    let directions = order
        .iter()
        .map(|&r| {
            let mut v: Vec<f64> = v_t.row(r).iter().copied().collect();
            let lead = v
                .iter()
                .fold(0.0_f64, |m, x| if x.abs() > m.abs() { *x } else { m });
            if lead < 0.0 {
                v.iter_mut().for_each(|x| *x = -*x);
            }
            v
        })
        .collect();
    (values, directions)
}

/// The parameters of a direction that carry it (|v_i| ≥ 0.05 of its largest component,
/// largest first), with their components.
pub fn carriers(direction: &[f64], params: &[ParamId]) -> Vec<(ParamId, f64)> {
    let top = direction.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let mut c: Vec<(ParamId, f64)> = direction
        .iter()
        .zip(params)
        .filter(|(v, _)| v.abs() >= 0.05 * top && top > 0.0)
        .map(|(v, id)| (*id, *v))
        .collect();
    c.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
    c
}

/// In words, what a null direction leaves undetermined: for two parameters the
/// combination the data do determine (`K_d·K_axv`, or `K_d/K_axv`, with powers where the
/// components differ); for more, the parameters that trade along it.
pub fn describe_null(direction: &[f64], params: &[ParamId]) -> String {
    let mut c = carriers(direction, params);
    if c.len() == 2 {
        // in the order of the parameter list, so that the words do not depend on round-off
        c.sort_by_key(|(id, _)| params.iter().position(|p| p == id));
    }
    match c.as_slice() {
        [(a, va), (b, vb)] => {
            // moving along (va, vb) leaves vb ln a − va ln b fixed: a^pa · b^pb
            let m = va.abs().max(vb.abs());
            let (mut pa, mut pb) = (vb / m, -va / m);
            if pa < 0.0 {
                (pa, pb) = (-pa, -pb);
            }
            let power = |key: &str, p: f64| {
                if (p.abs() - 1.0).abs() < 0.02 {
                    key.to_string()
                } else {
                    format!("{key}^{:.2}", p.abs())
                }
            };
            let op = if pb > 0.0 { "·" } else { "/" };
            format!(
                "only {}{op}{} is determined, not {} and {} apart",
                power(a.info().key, pa),
                power(b.info().key, pb),
                a.info().key,
                b.info().key
            )
        }
        [(a, _)] => format!("{} has no effect on the data", a.info().key),
        many => format!(
            "{} trade against one another along ({})",
            many.iter()
                .map(|(id, _)| id.info().key)
                .collect::<Vec<_>>()
                .join(", "),
            many.iter()
                .map(|(id, v)| format!("{v:+.2} ln {}", id.info().key))
                .collect::<Vec<_>>()
                .join(" ")
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_null_pair_is_named_by_the_combination_it_leaves_fixed() {
        let ids = [ParamId::Kd, ParamId::Kaxv];
        let s = std::f64::consts::FRAC_1_SQRT_2;
        // K_d up, K_axv down: the product stays
        assert!(describe_null(&[s, -s], &ids).starts_with("only K_d·K_axv is determined"));
        // both up: the ratio stays
        assert!(describe_null(&[s, s], &ids).starts_with("only K_d/K_axv is determined"));
        // ln K_d + 2 t, ln K_axv − t: K_d · K_axv² stays, written K_d^0.50·K_axv
        assert!(describe_null(&[2.0, -1.0], &ids).starts_with("only K_d^0.50·K_axv is"));
        assert_eq!(
            describe_null(&[0.0, 1.0], &ids),
            "K_axv has no effect on the data"
        );
    }
}
