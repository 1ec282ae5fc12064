//! The chain rule from the active coefficients c of [`Coefficients`] to the parameters α,
//! to second order, and the parameter groups that share a Hessian column.
//!
//! f reads α only through c (eq. 19 written in the coefficients Q_i, A, B, C, D of eq. 12,
//! see [`Coefficients`]), and x(0)
//! does not depend on α, so with σ_d = ∂x/∂c_d and M_de = ∂²x/∂c_d∂c_e,
//! $$λ_i = \sum_d σ_d J_{di},\qquad
//! μ_{ij} = \sum_{d,e} J_{di} M_{de} J_{ej} + \sum_d σ_d H_{d,ij},\qquad
//! J_{di} = \frac{∂c_d}{∂α_i},\quad H_{d,ij} = \frac{∂^2 c_d}{∂α_i∂α_j}.$$
//! J and H are constants of a solve, taken from hyper-dual evaluations of
//! [`Coefficients::new`] (smooth algebra: products, quotients, the helix factors Q_i of
//! eq. 12), one per pair.
//!
//! **Groups.** The second sum over e only needs the directional derivative of σ along the
//! column J_{·j}: Σ_e M_de J_ej = D_{J_{·j}} σ_d. Parameters whose columns J_{·j} are
//! parallel share it up to the factor κ_j of J_{·j} = κ_j v: J_1, J_2 and m_1 enter only
//! through A (eq. 12), ψ_1, μ_1 and D_1 only through the helix factor of the first screw
//! pair, ψ_2, μ_2 and D_2 through the second's, K_p and K_axv only through their product.
//! The paper's 23 parameters fall into 16 groups under load (14 without, where A is the
//! only coefficient the nine screw and inertia parameters move), and one Hessian column
//! per group is enough: 16 solves instead of 23.

use num_dual::HyperDual64;

use crate::model::{Coefficients, Model, N_ACTIVE};
use crate::params::{N_PARAMS, ParamId};

/// Two columns J_{·i}, J_{·j} count as parallel when every 2×2 minor vanishes to this
/// relative tolerance (they are parallel exactly where the parameters enter through one
/// intermediate quantity; round-off in the hyper-dual evaluation is ~1e-16).
const PARALLEL_TOLERANCE: f64 = 1e-10;

/// J and H of the moved coefficients for a set of parameters, sparse.
#[derive(Debug, Clone)]
pub struct Chain {
    /// The active coefficients that the parameters move (indices into
    /// [`Coefficients::active`]); the directions σ_k of the Hessian columns.
    pub moved: Vec<usize>,
    /// For each parameter position i, the non-zero (k, J_{d,i}) with d = `moved[k]`.
    pub jac: Vec<Vec<(usize, f64)>>,
    /// The non-zero (k, H_{d,ij}) with d = `moved[k]` of all pairs (i, j), row-major in (i, j) and
    /// both orders, flat; pair (i, j) owns `hess[hess_start[i·p + j]..hess_start[i·p + j + 1]]`.
    hess: Vec<(usize, f64)>,
    hess_start: Vec<usize>,
    p: usize,
}

impl Chain {
    /// J and H of `model`'s coefficients with respect to `params` (one hyper-dual
    /// evaluation of the coefficients per pair i ≤ j).
    pub fn new(model: &Model, params: &[ParamId]) -> Self {
        let p = params.len();
        let mut dense_jac = vec![[0.0; N_ACTIVE]; p];
        let mut dense_hess = vec![[0.0; N_ACTIVE]; p * p];
        let c = model.coefficients();
        for i in 0..p {
            for j in i..p {
                let alpha: [HyperDual64; N_PARAMS] = std::array::from_fn(|k| {
                    let mut v = HyperDual64::from_re(model.alpha()[k]);
                    if k == params[i].index() {
                        v = v.derivative1();
                    }
                    if k == params[j].index() {
                        v = v.derivative2();
                    }
                    v
                });
                let active =
                    Coefficients::new(&alpha, model.aux(), model.condition().load_nm, c.law)
                        .active();
                for d in 0..N_ACTIVE {
                    dense_hess[i * p + j][d] = active[d].eps1eps2;
                    dense_hess[j * p + i][d] = active[d].eps1eps2;
                    if i == j {
                        dense_jac[i][d] = active[d].eps1;
                    }
                }
            }
        }
        let moved: Vec<usize> = model
            .active_coordinates()
            .filter(|&d| {
                dense_jac.iter().any(|col| col[d] != 0.0)
                    || dense_hess.iter().any(|col| col[d] != 0.0)
            })
            .collect();
        let sparse = |col: &[f64; N_ACTIVE]| -> Vec<(usize, f64)> {
            moved
                .iter()
                .enumerate()
                .filter(|(_, d)| col[**d] != 0.0)
                .map(|(k, d)| (k, col[*d]))
                .collect()
        };
        let mut hess_start = vec![0];
        let mut hess = Vec::new();
        for col in &dense_hess {
            hess.extend(sparse(col));
            hess_start.push(hess.len());
        }
        Self {
            jac: dense_jac.iter().map(sparse).collect(),
            hess,
            hess_start,
            moved,
            p,
        }
    }

    /// The non-zero (k, H_{d,ij}) with d = `moved[k]`.
    #[inline]
    pub fn hess(&self, i: usize, j: usize) -> &[(usize, f64)] {
        let q = i * self.p + j;
        &self.hess[self.hess_start[q]..self.hess_start[q + 1]]
    }

    /// λ_i = Σ_k J_ki σ_k from the directions' values `sigma`.
    #[inline]
    pub fn first(&self, sigma: &[f64], i: usize) -> f64 {
        self.jac[i].iter().map(|&(k, w)| w * sigma[k]).sum()
    }

    /// The parameters grouped by parallel columns of J: each group is a list of
    /// (position j, κ_j) with J_{·j} = κ_j J_{·r}, r the group's first member (κ_r = 1).
    /// A parameter that moves no coefficient joins the first group with κ = 0.
    pub fn groups(&self) -> Vec<Vec<(usize, f64)>> {
        let mut groups: Vec<Vec<(usize, f64)>> = Vec::new();
        let mut idle = Vec::new();
        for j in 0..self.p {
            if self.jac[j].is_empty() {
                idle.push((j, 0.0));
                continue;
            }
            match groups
                .iter_mut()
                .find_map(|g| self.factor(g[0].0, j).map(|kappa| (g, kappa)))
            {
                Some((g, kappa)) => g.push((j, kappa)),
                None => groups.push(vec![(j, 1.0)]),
            }
        }
        match groups.first_mut() {
            Some(g) => g.extend(idle),
            None if !idle.is_empty() => groups.push(idle),
            None => {}
        }
        groups
    }

    /// κ with J_{·j} = κ J_{·r}, if the columns are parallel.
    fn factor(&self, r: usize, j: usize) -> Option<f64> {
        let (a, b) = (&self.jac[r], &self.jac[j]);
        if a.len() != b.len() || a.iter().zip(b).any(|(x, y)| x.0 != y.0) {
            return None;
        }
        let (k, _) = a
            .iter()
            .enumerate()
            .max_by(|x, y| x.1.1.abs().total_cmp(&y.1.1.abs()))?;
        let kappa = b[k].1 / a[k].1;
        a.iter()
            .zip(b)
            .all(|(x, y)| (y.1 - kappa * x.1).abs() <= PARALLEL_TOLERANCE * y.1.abs())
            .then_some(kappa)
    }

    /// The direction v = J_{·r} of a group with first member `r`, in all N_ACTIVE
    /// coefficients (zero where not moved).
    pub fn direction(&self, r: usize) -> [f64; N_ACTIVE] {
        let mut v = [0.0; N_ACTIVE];
        for &(k, w) in &self.jac[r] {
            v[self.moved[k]] = w;
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::condition::Condition;
    use crate::model::OrificeLaw;
    use crate::params::Params;
    use crate::sensitivity::forward::active_jacobian;

    fn model(n: usize) -> Model {
        Model::new(
            &Params::paper(),
            &Condition::table2(n).unwrap(),
            OrificeLaw::SignedRoot,
        )
        .unwrap()
    }

    /// J against the dual evaluation, in the coordinates f reads: the fifteen under a
    /// constant load (the load's slope, which the helix and inertia parameters move, is
    /// left out), all sixteen under a load profile.
    #[test]
    fn jacobian_matches_the_first_order_dual_evaluation() {
        let profile = crate::command::Profile::parse_with(
            "t_s,t_l_nm\n0,200\n0.3,50\n",
            crate::command::Profile::LOAD_HEADER,
        )
        .unwrap();
        let profiled = Model::new(
            &Params::paper(),
            &Condition::table2(9)
                .unwrap()
                .with_load_profile(std::sync::Arc::new(profile))
                .unwrap(),
            OrificeLaw::SignedRoot,
        )
        .unwrap();
        for (m, slope_moved) in [(model(9), false), (profiled, true)] {
            let chain = Chain::new(&m, &ParamId::ALL);
            assert_eq!(chain.moved.contains(&(N_ACTIVE - 1)), slope_moved);
            let dc = active_jacobian(&m, &ParamId::ALL);
            for (i, col) in chain.jac.iter().enumerate() {
                for &(k, w) in col {
                    let v = dc[chain.moved[k]][i];
                    assert!(
                        (w - v).abs() <= 1e-14 * v.abs(),
                        "J[{k}][{i}]: {w:e} vs {v:e}"
                    );
                }
                let nonzero = m.active_coordinates().filter(|&d| dc[d][i] != 0.0).count();
                assert_eq!(nonzero, col.len());
            }
        }
    }

    #[test]
    fn hessian_of_the_coefficients_matches_central_differences_of_the_jacobian() {
        let m = model(9);
        let all = ParamId::ALL;
        let chain = Chain::new(&m, &all);
        for (j, pj) in all.iter().enumerate() {
            let h = 1e-5 * m.alpha()[pj.index()].abs();
            let at = |s: f64| {
                let mut a = *m.alpha();
                a[pj.index()] += s * h;
                active_jacobian(
                    &Model::from_alpha(a, *m.aux(), m.condition(), m.law()),
                    &all,
                )
            };
            let (plus, minus) = (at(1.0), at(-1.0));
            for i in 0..all.len() {
                for (k, &d) in chain.moved.iter().enumerate() {
                    let fd = (plus[d][i] - minus[d][i]) / (2.0 * h);
                    let ad = chain
                        .hess(i, j)
                        .iter()
                        .find(|x| x.0 == k)
                        .map_or(0.0, |x| x.1);
                    let scale = ad.abs().max(fd.abs()).max(1e-300);
                    assert!(
                        (ad - fd).abs() <= 1e-6 * scale || (ad - fd).abs() < 1e-12 * h,
                        "H[{d}][{i},{j}]: dual {ad:e}, differences {fd:e}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_parameter_that_moves_no_coefficient_joins_the_first_group_with_no_weight() {
        let chain = Chain {
            moved: vec![0, 3],
            jac: vec![
                vec![(0, 2.0)],
                vec![],
                vec![(0, -1.0)],
                vec![(0, 1.0), (1, 1.0)],
            ],
            hess: Vec::new(),
            hess_start: vec![0; 17],
            p: 4,
        };
        assert_eq!(
            chain.groups(),
            vec![vec![(0, 1.0), (2, -0.5), (1, 0.0)], vec![(3, 1.0)]]
        );
    }

    #[test]
    fn the_papers_parameters_fall_into_sixteen_groups_under_load_and_fourteen_without() {
        use ParamId::*;
        let names = |n: usize| -> Vec<Vec<ParamId>> {
            Chain::new(&model(n), &ParamId::ALL)
                .groups()
                .iter()
                .map(|g| g.iter().map(|(j, _)| ParamId::ALL[*j]).collect())
                .collect()
        };
        let loaded = names(9);
        assert_eq!(loaded.len(), 16, "{loaded:?}");
        for set in [vec![J1, J2, M1], vec![Psi1, Mu1, D1], vec![Kaxv, Kp]] {
            assert!(
                loaded.iter().any(|g| set.iter().all(|p| g.contains(p))),
                "{set:?} in {loaded:?}"
            );
        }
        let unloaded = names(1);
        assert_eq!(unloaded.len(), 14, "{unloaded:?}");
        // κ reproduces each member's column
        let m = model(9);
        let chain = Chain::new(&m, &ParamId::ALL);
        for g in chain.groups() {
            let v = chain.direction(g[0].0);
            for (j, kappa) in g {
                for &(k, w) in &chain.jac[j] {
                    let d = chain.moved[k];
                    assert!((w - kappa * v[d]).abs() <= 1e-12 * w.abs());
                }
            }
        }
    }
}
