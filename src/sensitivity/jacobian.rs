//! ∂f/∂x (6×6) and ∂f/∂α (6×P) of eq. (19) by forward-mode dual numbers, as `faer`
//! sparse matrices.
//!
//! Both patterns are structural (read off eq. 19) and fixed per solve. One dual evaluation
//! gives both matrices: six directions seed the state, and the parameters are seeded by
//! *column colouring*: parameters whose columns of ∂f/∂α touch disjoint rows share one
//! direction, since their contributions cannot mix. Row 2 (the mechanics, ẋ2) depends on
//! twelve parameters, so twelve colours are the least possible; the greedy colouring in
//! Table 1's order reaches it, and all 23 parameters cost 6 + 12 = 18 directions instead
//! of 6 + 23 = 29.

use faer::sparse::SparseColMat;
use num_dual::{Derivative, DualSVec64};

use crate::model::{Coefficients, Inputs, JACOBIAN_PATTERN, Model, N_STATES};
use crate::params::{N_PARAMS, ParamId};
use crate::solver::csc_pattern;

use ParamId::*;

/// Rows of f (0-based: ẋ1 is row 0) that each α_i enters, read off eq. (19) and (12).
pub fn alpha_rows(id: ParamId) -> &'static [usize] {
    match id {
        J1 | J2 | Psi1 | Psi2 | Mu1 | Mu2 | D1 | D2 | M1 => &[1],
        S1 | S2 | Ap => &[1, 4, 5],
        Phi2Max => &[5],
        Phi20 | BetaE | Cip | Kd | Ps | P0 => &[4, 5],
        Omega | Zeta | Kaxv | Kp => &[3],
    }
}

/// Greedy column colouring of ∂f/∂α for the chosen parameters (in their order): returns
/// each parameter's colour and the number of colours.
pub fn colour_columns(params: &[ParamId]) -> (Vec<usize>, usize) {
    let mut colours: Vec<usize> = Vec::with_capacity(params.len());
    let mut used_rows: Vec<[bool; N_STATES]> = Vec::new();
    for &p in params {
        let rows = alpha_rows(p);
        let c = used_rows
            .iter()
            .position(|used| rows.iter().all(|&r| !used[r]))
            .unwrap_or_else(|| {
                used_rows.push([false; N_STATES]);
                used_rows.len() - 1
            });
        for &r in rows {
            used_rows[c][r] = true;
        }
        colours.push(c);
    }
    (colours, used_rows.len())
}

/// How the parameter directions are seeded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Seeding {
    /// Column colouring (default): 6 + 12 directions for all 23 parameters.
    #[default]
    Coloured,
    /// One direction per parameter: 6 + P directions.
    Uncoloured,
}

/// Directions of the wide dual type: every parameter seeded on its own.
const WIDE: usize = N_STATES + N_PARAMS;
/// Directions of the narrow dual type: enough for the coloured 23 (6 + 12).
const NARROW: usize = N_STATES + 12;

/// Coefficients with the parameter directions seeded, in the smallest dual type that
/// holds them.
#[derive(Debug, Clone)]
enum Seeded {
    Narrow(Box<Coefficients<DualSVec64<NARROW>>>),
    Wide(Box<Coefficients<DualSVec64<WIDE>>>),
}

fn seed<const N: usize>(
    model: &Model,
    params: &[ParamId],
    direction: &[usize],
) -> Coefficients<DualSVec64<N>> {
    let alpha: [DualSVec64<N>; N_PARAMS] = std::array::from_fn(|i| {
        let v = DualSVec64::from_re(model.alpha()[i]);
        match params.iter().position(|p| p.index() == i) {
            Some(j) => v.derivative(N_STATES + direction[j]),
            None => v,
        }
    });
    let c = model.coefficients();
    Coefficients::new(&alpha, model.aux(), model.condition().load_nm, c.law)
}

/// One dual pass: f and its derivatives in the first `N` directions, as `eps(row, dir)`.
fn eval<const N: usize>(
    seeded: &Coefficients<DualSVec64<N>>,
    u: Inputs,
    x: &[f64],
    mut sink: impl FnMut(&dyn Fn(usize, usize) -> f64),
) -> [f64; N_STATES] {
    let xs: [DualSVec64<N>; N_STATES] =
        std::array::from_fn(|j| DualSVec64::from_re(x[j]).derivative(j));
    let f = seeded.rhs(u, &xs);
    sink(&|r: usize, d: usize| match &f[r].eps {
        Derivative(Some(v)) => v[d],
        Derivative(None) => 0.0,
    });
    std::array::from_fn(|r| f[r].re)
}

/// The two Jacobians of one model for a chosen set of parameters, with their fixed
/// sparsity patterns and the seeded coefficients, all built once per solve.
#[derive(Debug, Clone)]
pub struct ModelJacobians {
    params: Vec<ParamId>,
    /// Direction of each parameter's column (after the six state directions).
    direction: Vec<usize>,
    directions: usize,
    seeded: Seeded,
    /// ∂f/∂x on [`JACOBIAN_PATTERN`], CSC.
    pub fx: SparseColMat<usize, f64>,
    /// ∂f/∂α for the chosen parameters (column j is `params[j]`), CSC.
    pub fa: SparseColMat<usize, f64>,
    /// For each stored entry of `fx`: (row, column).
    fx_entries: Vec<(usize, usize)>,
    /// For each stored entry of `fa`: (row, direction).
    fa_entries: Vec<(usize, usize)>,
}

impl ModelJacobians {
    /// Patterns, colouring and seeded coefficients for `params` of `model`.
    pub fn new(model: &Model, params: &[ParamId], seeding: Seeding) -> Self {
        let (direction, directions) = match seeding {
            Seeding::Coloured => colour_columns(params),
            Seeding::Uncoloured => ((0..params.len()).collect(), params.len()),
        };
        let seeded = if N_STATES + directions <= NARROW {
            Seeded::Narrow(Box::new(seed(model, params, &direction)))
        } else {
            Seeded::Wide(Box::new(seed(model, params, &direction)))
        };
        let (fx_sym, fx_entries) = csc_pattern(N_STATES, N_STATES, &JACOBIAN_PATTERN);
        let fa_list: Vec<(usize, usize)> = params
            .iter()
            .enumerate()
            .flat_map(|(j, p)| alpha_rows(*p).iter().map(move |&r| (r, j)))
            .collect();
        let (fa_sym, fa_by_col) = csc_pattern(N_STATES, params.len(), &fa_list);
        let fa_entries = fa_by_col
            .iter()
            .map(|&(r, j)| (r, N_STATES + direction[j]))
            .collect();
        let fx_n = fx_entries.len();
        let fa_n = fa_by_col.len();
        Self {
            params: params.to_vec(),
            direction,
            directions: N_STATES + directions,
            seeded,
            fx: SparseColMat::new(fx_sym, vec![0.0; fx_n]),
            fa: SparseColMat::new(fa_sym, vec![0.0; fa_n]),
            fx_entries,
            fa_entries,
        }
    }

    /// Dual directions one evaluation uses (6 + colours, or 6 + P).
    pub fn directions(&self) -> usize {
        self.directions
    }

    /// The parameters, in column order.
    pub fn params(&self) -> &[ParamId] {
        &self.params
    }

    /// Each parameter's seeding direction among the parameter directions.
    pub fn colours(&self) -> &[usize] {
        &self.direction
    }

    /// out = a·(∂f/∂x)Λ + a·∂f/∂α for Λ (6×P, column-major) with the last evaluated
    /// Jacobians: the right-hand side of eq. (20b) for a = 1.
    pub fn sensitivity_rhs_scaled(&self, a: f64, lambda: &[f64], out: &mut [f64]) {
        self.product(a, lambda, out, |r, j| j * N_STATES + r);
    }

    /// (∂f/∂x)Λ + ∂f/∂α for Λ stored state-major (row r holds ∂x_r/∂α_j for all j), the
    /// layout of [`super::ForwardSystem`].
    pub fn sensitivity_rhs_state_major(&self, lambda: &[f64], out: &mut [f64]) {
        let p = self.params.len();
        self.product(1.0, lambda, out, |r, j| r * p + j);
    }

    /// The product of eq. (20b) over the CSC arrays directly (`faer`'s general
    /// sparse×dense kernel costs 3× more at 6×6), `at(r, j)` locating Λ_rj.
    #[inline]
    fn product(&self, a: f64, lambda: &[f64], out: &mut [f64], at: impl Fn(usize, usize) -> usize) {
        let p = self.params.len();
        let fx = self.fx.as_ref();
        let (col_ptr, rows, vals) = (fx.col_ptr(), fx.row_idx(), fx.val());
        let fa = self.fa.as_ref();
        let (fa_ptr, fa_rows, fa_vals) = (fa.col_ptr(), fa.row_idx(), fa.val());
        for j in 0..p {
            for r in 0..N_STATES {
                out[at(r, j)] = 0.0;
            }
            for c in 0..N_STATES {
                let lc = a * lambda[at(c, j)];
                for k in col_ptr[c]..col_ptr[c + 1] {
                    out[at(rows[k], j)] += vals[k] * lc;
                }
            }
            for k in fa_ptr[j]..fa_ptr[j + 1] {
                out[at(fa_rows[k], j)] += a * fa_vals[k];
            }
        }
    }

    /// (∂f/∂x)Λ + ∂f/∂α, eq. (20b).
    pub fn sensitivity_rhs(&self, lambda: &[f64], out: &mut [f64]) {
        self.sensitivity_rhs_scaled(1.0, lambda, out);
    }

    /// Evaluates f, ∂f/∂x and ∂f/∂α at `x` under the inputs `u` in one dual pass;
    /// returns f.
    pub fn evaluate(&mut self, u: Inputs, x: &[f64]) -> [f64; N_STATES] {
        let (fx, fa) = (&mut self.fx, &mut self.fa);
        let (fx_entries, fa_entries) = (&self.fx_entries, &self.fa_entries);
        let sink = |eps: &dyn Fn(usize, usize) -> f64| {
            for (v, &(r, c)) in fx.val_mut().iter_mut().zip(fx_entries) {
                *v = eps(r, c);
            }
            for (v, &(r, d)) in fa.val_mut().iter_mut().zip(fa_entries) {
                *v = eps(r, d);
            }
        };
        match &self.seeded {
            Seeded::Narrow(c) => eval(c, u, x, sink),
            Seeded::Wide(c) => eval(c, u, x, sink),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_23_need_12_colours() {
        let (colours, n) = colour_columns(&ParamId::ALL);
        assert_eq!(n, 12);
        // a colour's parameters touch disjoint rows
        for c in 0..n {
            let mut seen = [false; N_STATES];
            for (p, _) in ParamId::ALL.iter().zip(&colours).filter(|(_, k)| **k == c) {
                for &r in alpha_rows(*p) {
                    assert!(!seen[r], "colour {c} row {r}");
                    seen[r] = true;
                }
            }
        }
    }
}
