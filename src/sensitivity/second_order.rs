//! Second-order trajectory sensitivities μ_ij = ∂²x/∂α_i∂α_j, correct across the Δ = 0
//! crossings of the flow law.
//!
//! **Why not the second-order sensitivity equations.** μ̇_ij = f_x μ_ij + f_xx[λ_i, λ_j] +
//! f_xα_j λ_i + f_xα_i λ_j + f_α_iα_j needs ∂²q/∂Δ² ~ |Δ|^{-3/2}, which is not integrable
//! where the nominal trajectories cross Δ = 0 (p2 passes p0 with the valve open in the first
//! 4 ms of every condition; MODEL.md). Taken pointwise, that forcing only cancels in the
//! principal-value sense, and second-order duals pushed through an integrator sample it at
//! whatever step points land near a crossing: the result is finite, symmetric and wrong
//! (the test `naive_second_order_duals_are_wrong` keeps the failure mode documented).
//!
//! **What hhra does.** The Hessian of the *trajectory* is well defined; only the pointwise
//! equations are ill-posed. So the Hessian is assembled from central differences of
//! first-order sensitivities (computed by dual numbers, which are fine: the first-order
//! singularity 1/√|Δ| is integrable), taken in the active coefficients c of
//! [`super::chain`]: with σ = ∂x/∂c, J = ∂c/∂α and H = ∂²c/∂α²,
//! $$μ_{ij} = \sum_d J_{di}\,(D_{J_{·j}}σ_d) + \sum_d σ_d H_{d,ij},\qquad
//! D_vσ ≈ \frac{σ(c + hv) − σ(c − hv)}{2h},\quad h = η|α_r|,$$
//! the directional derivative along v = J_{·r} of one column per group of parameters whose
//! J_{·j} = κ_j v are parallel (16 groups of the 23 parameters under load, 14 without: the
//! other parameters enter through the same intermediate quantity as a group's first).
//! Each column integrates the two perturbed first-order systems in the moved coefficients
//! as one system `[Y⁺, Y⁻]` with shared steps, so that μ_ij of all i is known at the same
//! instants for the indices. (Difference coordinates, which hold
//! Y⁺ − Y⁻ itself to the tolerance, work for the state but not here: λ has a √-type kink at
//! each Δ = 0 crossing, the two copies cross at times a distance O(h) apart, and the step
//! control then chases the kinks down to step-size underflow.) The truncation error is
//! O(η²) and the tolerance error about rtol/η relative to |λ/α|. The defaults are DOP853 at
//! rtol 3e-9 and η = 7e-4.
//!
//! **Accuracy**, against central differences of separately solved first-order
//! sensitivities (DOPRI5 at rtol 1e-11, η 1e-3 and 1e-4, which agree to a median 3e-5),
//! over the pairs whose max|μ_1 α_i α_j| is at least 1e-3 of the largest (83 / 212 / 217
//! pairs at conditions 1 / 5 / 9): median 9e-6 / 2.3e-4 / 1.1e-4, max 3.6e-3 / 3.4e-3 /
//! 3.0e-3. η trades the truncation error against the tolerance error: η = 1.5e-3 gives
//! max 5.4e-3 / 2.0e-3 / 2.9e-3 here, but on random actuators within ±30% of the paper's,
//! whose Hessians are rougher, its truncation error reaches median 1.4e-3 where η = 7e-4
//! gives 3e-4; η = 5e-4 reaches max 7e-3 at condition 9 (tolerance error). DOP853 at rtol
//! 3e-10 and η = 1e-3 gives median 9e-6 / 1.4e-4 / 1e-4, max 1.5e-3 / 2.0e-3 / 1.1e-3 in
//! 301 ms. Looser settings fail the bar of max 1e-2: DOP853 at rtol 1e-9
//! with η = 1e-3 reaches 3.2e-2 at condition 5, η = 1e-2 reaches 4e-2. Central differences
//! of 46 separately solved first-order systems at rtol 3e-9 and η = 1.5e-3 are about as
//! accurate as the columns with the same settings (median 1.7e-4, max 2.2e-3 at condition
//! 9) and 1.3× slower, and they cannot integrate the indices on steps.
//!
//! Where the response is not twice differentiable on the scale of η (a pressure drop that
//! grazes zero, so that a change of α adds or removes a pair of crossings), no difference
//! formula converges; the two estimates of μ_ij that columns of different groups give
//! then disagree, and [`SecondOrder::asymmetry`] above [`ASYMMETRY_WARNING`] says so.
//!
//! **Cost.** One column costs 2.2× a first-order solve: the copies cross Δ = 0 at slightly
//! different times and the steps must resolve both. All 276 pairs of condition 9 take 16
//! column solves, 224 ms (`cargo bench --bench second_order`). The crossings dominate: at
//! condition 9, p2 rings through p0 eleven times between 1.5 and 3.3 ms, the step control
//! chases each √-kink of λ down to steps of ~1e-10 s, and the window 1-5 ms takes 54% of
//! the attempted steps (a third of them rejected), where steps of the size just before
//! and after (about 1.1e-5 s) would need a quarter as many.
//!
//! **Indices**, on the columns' accepted steps by the cubic Hermite rule, exact for |H|
//! between its roots (module `solver::abs_quadrature`), on the integrands g and their
//! rates ġ = g(f) at both ends of each step (g is linear in the copies' sensitivities):
//! - the interaction index I_ij = ∫|μ_{1,ij} δα_i δα_j| dt;
//! - the second-order index I_E2,j = ∫|λ_{1,j} δα_j + ½ μ_{1,jj} δα_j²| dt, the I_E of
//!   the second-order prediction of a change δα_j.
//!
//! The rule is of fourth order where the first-order I_E uses the method's own weights:
//! with DOP853's steps (ω h ≈ 0.2 on the 2.6 kHz ringing) its error, (ωh)⁴/720 relative,
//! is far below that of μ, and it needs the integrands once per accepted step instead of
//! at every stage. The indices agree with trapezoid quadratures of the reference Hessian
//! on a 2 µs grid to 2.3e-4, the error of μ itself (the test
//! `indices_match_quadratures_of_the_reference_hessian`; 8e-5 with η = 1.5e-3).
//!
//! Columns i and j of different groups give two estimates of μ_ij = μ_ji; their relative
//! difference is reported as [`SecondOrder::asymmetry`] and the Hessian stored is their
//! mean (μ_ij of two members of one group comes from one column, symmetric to round-off).

use std::cell::RefCell;

use super::chain::Chain;
use super::forward::ForwardSystem;
use super::{Sensitivities, SensitivityOptions, first_order, resimulate_delta_phi2};
use crate::condition::Condition;
use crate::error::SolveError;
use crate::model::{Model, N_ACTIVE, N_STATES};
use crate::params::{N_PARAMS, ParamId};
use crate::solver::abs_quadrature::hermite_abs_integral;
use crate::solver::check_stroke;
use crate::solver::{Method, OdeSystem, Stats, StepEnds, solve_explicit};

/// Options of a second-order solve.
#[derive(Debug, Clone, PartialEq)]
pub struct SecondOrderOptions {
    /// The first-order options (method, tolerance, error control, perturbation for the
    /// indices; default DOP853 at rtol 3e-9). The Hessian columns are integrated with an
    /// explicit method: RK4, DOPRI5 or DOP853 (what [`Method::Auto`] chooses for them: its
    /// implicit stages are written for one first-order system, not for the columns' pairs
    /// of copies). SDIRK4 is refused. The columns always evaluate eq. (20b) directionally in
    /// the moved coefficients; `evaluation` applies to the first-order solve only.
    pub first: SensitivityOptions,
    /// Relative difference step η of the Hessian columns (default 7e-4; for other inputs
    /// than a step at a constant load, [`SecondOrderOptions::step_for`]).
    pub step: f64,
}

impl SecondOrderOptions {
    /// The step for responses in which x_v changes sign repeatedly (a sine, a chirp): at
    /// each reversal ∂f/∂x jumps and a difference of λ across it is first-order accurate in
    /// the step. Under a 2°, 10 Hz sine the default 7e-4 leaves μ(K_d, K_d) 1% off after
    /// the reversals begin; 1e-4 leaves 4.5e-5, but K_d–β_e still 7.3e-3 of its peak
    /// (`tests/command.rs`): under a sine μ is a percent-level estimate.
    pub const REVERSING_STEP: f64 = 1e-4;

    /// The step under a load profile (and a command that does not reverse the valve). A
    /// load that falls from 200 to 50 N·m along a linear ramp at condition 9 leaves λ
    /// rougher in α than a step does: at the default 7e-4 the truncation error (O(η²),
    /// growing after the load's change) reaches 3.4e-2 of its peak for K_d–β_e; at 3e-4
    /// the worst of 49 pairs is 6.4e-3; at 1e-4 the tolerance error takes over (1.5e-2,
    /// K_d–J_1) (`tests/command.rs`).
    pub const LOAD_PROFILE_STEP: f64 = 3e-4;

    /// The difference step for the inputs of `condition`: [`Self::REVERSING_STEP`] under a
    /// command that may reverse the valve, [`Self::LOAD_PROFILE_STEP`] under a load
    /// profile, the default 7e-4 for a step or a ramp at a constant load.
    pub fn step_for(condition: &Condition) -> f64 {
        if condition.command.may_reverse() {
            Self::REVERSING_STEP
        } else if condition.load_profile.is_some() {
            Self::LOAD_PROFILE_STEP
        } else {
            Self::default().step
        }
    }

    /// The default options with the difference step for `condition` ([`Self::step_for`]).
    pub fn for_condition(condition: &Condition) -> Self {
        Self {
            step: Self::step_for(condition),
            ..Self::default()
        }
    }
}

impl Default for SecondOrderOptions {
    fn default() -> Self {
        Self {
            first: SensitivityOptions {
                method: Method::Dop853,
                solve: crate::solver::SolveOptions::with_rtol(3e-9),
                ..SensitivityOptions::default()
            },
            step: 7e-4,
        }
    }
}

/// The [`SecondOrder::asymmetry`] above which the response is probably not twice
/// differentiable on the scale of the difference step (the CLI warns); a heuristic, as
/// measured at the defaults: at most 5e-7 on the paper's actuator and 1e-4 on random
/// actuators within ±30% of it where differences of first-order sensitivities with steps
/// 1e-3 and 1e-4 agree; 8e-4 and 5e-3 on two where they disagree by 7% and 58% (a
/// pressure drop grazing zero, so that a change of α adds or removes a pair of Δ = 0
/// crossings and the Hessian of the trajectory hardly exists).
pub const ASYMMETRY_WARNING: f64 = 3e-4;

/// Index of the pair (i, j), i ≤ j, in row-major upper-triangular order.
pub fn pair_index(i: usize, j: usize, p: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    i * p - i * (i + 1) / 2 + j
}

/// First- and second-order sensitivities of one condition.
#[derive(Debug, Clone, PartialEq)]
pub struct SecondOrder {
    /// The first-order results (λ, δα, I_E) of the same parameters.
    pub first: Sensitivities,
    /// μ_ij(t_k) for i ≤ j: `mu[pair_index(i, j, P)][k]`.
    pub mu: Vec<Vec<[f64; N_STATES]>>,
    /// I_ij = ∫|μ_{1,ij} δα_i δα_j| dt for i ≤ j, same indexing (rad·s).
    pub interaction: Vec<f64>,
    /// I_E2,j = ∫|λ_{1,j} δα_j + ½ μ_{1,jj} δα_j²| dt (rad·s).
    pub ie2: Vec<f64>,
    /// max over pairs and times of |μ_ij − μ_ji| / max|μ_ij| before symmetrization: the
    /// two estimates of columns of different groups. Above [`ASYMMETRY_WARNING`] the
    /// Hessian is not to be trusted.
    pub asymmetry: f64,
    /// Number of Hessian columns solved (one per group of parameters with parallel
    /// ∂c/∂α, see [`super::chain`]).
    pub columns: usize,
    /// Work of the Hessian solves (the first-order solve's is in `first.stats`).
    pub stats: Stats,
    /// Nominal α of the parameters (SI units).
    pub alpha: Vec<f64>,
}

impl SecondOrder {
    /// Number of parameters.
    pub fn p(&self) -> usize {
        self.first.params.len()
    }

    /// μ_ij(t_k) for parameter positions i, j (any order).
    pub fn mu(&self, i: usize, j: usize) -> &[[f64; N_STATES]] {
        &self.mu[pair_index(i, j, self.p())]
    }

    /// The second-order Taylor prediction of δx for a joint change `delta` (SI units, one
    /// entry per parameter): Σ λ_i δα_i + ½ Σ_ij μ_ij δα_i δα_j, on the grid.
    pub fn predict(&self, delta: &[f64]) -> Vec<[f64; N_STATES]> {
        let p = self.p();
        (0..self.first.t.len())
            .map(|k| {
                std::array::from_fn(|r| {
                    let mut v = 0.0;
                    for i in 0..p {
                        v += self.first.lambda[i][k][r] * delta[i];
                        for j in 0..p {
                            v += 0.5 * self.mu(i, j)[k][r] * delta[i] * delta[j];
                        }
                    }
                    v
                })
            })
            .collect()
    }

    /// First- and second-order predictions of δφ2 for a change of parameter position `j`
    /// by `fraction` of its value: (λ_1 δα, λ_1 δα + ½ μ_1jj δα²).
    pub fn predict_single(&self, j: usize, fraction: f64) -> (Vec<f64>, Vec<f64>) {
        let d = fraction * self.alpha[j];
        let first: Vec<f64> = self.first.lambda[j].iter().map(|l| l[0] * d).collect();
        let second = first
            .iter()
            .zip(self.mu(j, j))
            .map(|(f, m)| f + 0.5 * m[0] * d * d)
            .collect();
        (first, second)
    }

    /// Interactions ranked from the strongest: ((i, j) positions, I_ij).
    pub fn ranked_interactions(&self) -> Vec<((usize, usize), f64)> {
        let p = self.p();
        let mut v: Vec<((usize, usize), f64)> = (0..p)
            .flat_map(|i| (i..p).map(move |j| (i, j)))
            .map(|(i, j)| ((i, j), self.interaction[pair_index(i, j, p)]))
            .collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        v
    }
}

/// One Hessian column: two first-order systems in the moved coefficients, at c ± h v for
/// the direction v = J_{·r} of a group of parameters, integrated together (shared steps,
/// each copy under error control), with the second-order quadratures of the group's
/// members.
struct HessianColumn<'a> {
    plus: ForwardSystem<'a>,
    minus: ForwardSystem<'a>,
    model: &'a Model,
    chain: &'a Chain,
    /// The group: (position j, κ_j) with J_{·j} = κ_j v.
    members: &'a [(usize, f64)],
    /// For each member j, the non-zero H_{k,ij} of all i as (i, k, H), in the order of
    /// [`Chain::hess`] for each i.
    curvature: Vec<Vec<(usize, usize, f64)>>,
    /// Length of a copy's state and sensitivities, 6(1 + K).
    c: usize,
    p: usize,
    inv_2h: f64,
    /// |δα_i| for the interaction indices.
    delta: Vec<f64>,
    /// Signed δα_j for the second-order indices.
    signed_delta: Vec<f64>,
    scale: Vec<f64>,
    /// The indices' integrals on the accepted steps.
    steps: RefCell<StepIntegrals>,
}

/// The running integrals of a column's indices, in the layout of
/// [`HessianColumn::integrands`], and the integrands g and rates ġ at both ends of the
/// current step (the last step's end is the next one's start).
struct StepIntegrals {
    totals: Vec<f64>,
    /// The time of `start` (NaN before the first step).
    t: f64,
    start: (Vec<f64>, Vec<f64>),
    end: (Vec<f64>, Vec<f64>),
}

impl StepIntegrals {
    fn new(n: usize) -> Self {
        Self {
            totals: vec![0.0; n],
            t: f64::NAN,
            start: (vec![0.0; n], vec![0.0; n]),
            end: (vec![0.0; n], vec![0.0; n]),
        }
    }
}

/// The difference and the mean of the two copies' rows of one state: D_v σ and σ.
struct Rows {
    derivative: [f64; N_ACTIVE],
    mean: [f64; N_ACTIVE],
}

impl HessianColumn<'_> {
    /// D_v σ_{r,·} and σ_{r,·} of state r from the augmented state `y` of both copies.
    #[inline]
    fn rows(&self, y: &[f64], r: usize) -> Rows {
        let k = self.chain.moved.len();
        let o = N_STATES + r * k;
        let (plus, minus) = (&y[o..o + k], &y[self.c + o..self.c + o + k]);
        let mut rows = Rows {
            derivative: [0.0; N_ACTIVE],
            mean: [0.0; N_ACTIVE],
        };
        for d in 0..k {
            rows.derivative[d] = (plus[d] - minus[d]) * self.inv_2h;
            rows.mean[d] = 0.5 * (plus[d] + minus[d]);
        }
        rows
    }

    /// Σ_k J_ki D_v σ_k for every parameter i, shared by the members.
    #[inline]
    fn directional(&self, rows: &Rows) -> [f64; N_PARAMS] {
        let mut t = [0.0; N_PARAMS];
        for (i, t) in t[..self.p].iter_mut().enumerate() {
            *t = self.chain.first(&rows.derivative, i);
        }
        t
    }

    /// μ_ij of member m = (j, κ_j) for every i into `out` (module docs, [`Chain`]): κ_j
    /// times Σ_k J_ki D_v σ_k, plus Σ_k H_{k,ij} σ_k.
    #[inline]
    fn member_mu(&self, rows: &Rows, directional: &[f64; N_PARAMS], m: usize, out: &mut [f64]) {
        let kappa = self.members[m].1;
        for (o, t) in out.iter_mut().zip(directional) {
            *o = kappa * t;
        }
        for &(i, k, w) in &self.curvature[m] {
            out[i] += w * rows.mean[k];
        }
    }

    /// λ_{1,j} δα_j + ½ μ_{1,jj} δα_j², the integrand of I_E2,j.
    #[inline]
    fn second_order_integrand(&self, rows: &Rows, j: usize, mu_jj: f64) -> f64 {
        let d = self.signed_delta[j];
        self.chain.first(&rows.mean, j) * d + 0.5 * mu_jj * d * d
    }

    /// The signed integrands of the indices at `y` (or their rates at y = f: they are
    /// linear and homogeneous in the copies' sensitivities): μ_{1,ij} δα_i δα_j for each
    /// member j (p each), then λ_{1,j} δα_j + ½ μ_{1,jj} δα_j² for each member.
    fn integrands(&self, y: &[f64], g: &mut [f64]) {
        let (p, n) = (self.p, self.members.len());
        let rows = self.rows(y, 0);
        let directional = self.directional(&rows);
        let (pairs, second) = g.split_at_mut(n * p);
        for (m, &(j, _)) in self.members.iter().enumerate() {
            let out = &mut pairs[m * p..(m + 1) * p];
            self.member_mu(&rows, &directional, m, out);
            second[m] = self.second_order_integrand(&rows, j, out[j]);
            for (o, d) in out.iter_mut().zip(&self.delta) {
                *o *= d * self.delta[j];
            }
        }
    }
}

impl OdeSystem for HessianColumn<'_> {
    fn dim(&self) -> usize {
        2 * self.c
    }

    fn scale(&self) -> Vec<f64> {
        self.scale.clone()
    }

    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let c = self.c;
        self.plus
            .state_and_sensitivity_rhs(t, &y[..c], &mut dy[..c]);
        self.minus
            .state_and_sensitivity_rhs(t, &y[c..2 * c], &mut dy[c..2 * c]);
    }

    /// The indices' integrals over an accepted step, by the cubic Hermite rule on the
    /// integrands and their rates at both ends (exact for |H| between its roots).
    fn step_accepted(&self, ends: StepEnds<'_>) {
        let (t0, t1) = ends.t;
        let h = t1 - t0;
        let mut s = self.steps.borrow_mut();
        let s = &mut *s;
        if s.t != t0 {
            self.integrands(ends.y.0, &mut s.start.0);
            self.integrands(ends.f.0, &mut s.start.1);
        }
        self.integrands(ends.y.1, &mut s.end.0);
        self.integrands(ends.f.1, &mut s.end.1);
        let ((g0, r0), (g1, r1)) = (&s.start, &s.end);
        for (q, total) in s.totals.iter_mut().enumerate() {
            *total += h * hermite_abs_integral(g0[q], h * r0[q], g1[q], h * r1[q]);
        }
        std::mem::swap(&mut s.start, &mut s.end);
        s.t = t1;
    }

    fn check_state(&self, t: f64, y: &[f64]) -> Result<(), SolveError> {
        check_stroke(self.model.coefficients(), t, y[0])
    }
}

/// μ_ij for all pairs of `params` of `model` on `t_out`, with the first-order results.
pub fn second_order(
    model: &Model,
    params: &[ParamId],
    t_out: &[f64],
    options: &SecondOrderOptions,
) -> Result<SecondOrder, SolveError> {
    if !(options.step > 0.0 && options.step < 0.1) {
        return Err(SolveError::InvalidOption {
            field: "step",
            value: options.step,
            allowed: "(0, 0.1), relative",
        });
    }
    if matches!(options.first.method, Method::Sdirk4) {
        return Err(SolveError::InvalidOption {
            field: "method",
            value: f64::NAN,
            allowed: "rk4, dopri5 or dop853 for the Hessian columns",
        });
    }
    let first = first_order(model, params, t_out, &options.first)?;
    let p = params.len();
    let nt = t_out.len();
    let alpha: Vec<f64> = params.iter().map(|q| model.alpha()[q.index()]).collect();
    let abs_delta: Vec<f64> = first.delta.iter().map(|d| d.abs()).collect();
    let chain = Chain::new(model, params);
    let nominal = model.coefficients().active();
    // columns[j][i][k]: the estimate of μ_ij from the column of j's group
    let mut columns: Vec<Vec<Vec<[f64; N_STATES]>>> = vec![Vec::new(); p];
    let mut interaction_col = vec![vec![0.0; p]; p];
    let mut ie2 = vec![0.0; p];
    let mut stats = Stats::default();
    let groups = chain.groups();
    for members in &groups {
        let r = members[0].0;
        let h = options.step * alpha[r].abs().max(f64::MIN_POSITIVE);
        let v = chain.direction(r);
        let copy = |sign: f64| {
            let shifted: [f64; N_ACTIVE] = std::array::from_fn(|d| nominal[d] + sign * h * v[d]);
            let coefficients = model.coefficients().with_active(&shifted);
            ForwardSystem::in_coefficients(
                model,
                &coefficients,
                &chain.moved,
                options.first.error_control,
            )
        };
        let (plus, minus) = (copy(1.0), copy(-1.0));
        let c = plus.sensitivity_len();
        let first_scale = plus.scale();
        let mut scale: Vec<f64> = first_scale[..c].to_vec();
        scale.extend_from_slice(&first_scale[..c]);
        // p interaction indices and one I_E2 per member
        let n_integrals = members.len() * (p + 1);
        let curvature = members
            .iter()
            .map(|&(j, _)| {
                (0..p)
                    .flat_map(|i| chain.hess(i, j).iter().map(move |&(k, w)| (i, k, w)))
                    .collect()
            })
            .collect();
        let sys = HessianColumn {
            plus,
            minus,
            model,
            chain: &chain,
            members,
            curvature,
            c,
            p,
            inv_2h: 0.5 / h,
            delta: abs_delta.clone(),
            signed_delta: first.delta.clone(),
            scale,
            steps: RefCell::new(StepIntegrals::new(n_integrals)),
        };
        let y0 = vec![0.0; sys.dim()];
        let method = match options.first.method {
            Method::Auto => Method::Dop853,
            m => m,
        };
        let sol = solve_explicit(&sys, &y0, t_out, method, &options.first.solve)?;
        stats += sol.stats;
        let n = sol.dim;
        for &(j, _) in members {
            columns[j] = vec![vec![[0.0; N_STATES]; nt]; p];
        }
        let mut mu = vec![0.0; p];
        for t in 0..nt {
            for r in 0..N_STATES {
                let rows = sys.rows(&sol.y[t * n..(t + 1) * n], r);
                let directional = sys.directional(&rows);
                for (m, &(j, _)) in members.iter().enumerate() {
                    sys.member_mu(&rows, &directional, m, &mut mu);
                    for (column, v) in columns[j].iter_mut().zip(&mu) {
                        column[t][r] = *v;
                    }
                }
            }
        }
        let totals = &sys.steps.borrow().totals;
        for (m, &(j, _)) in members.iter().enumerate() {
            interaction_col[j].copy_from_slice(&totals[m * p..(m + 1) * p]);
            ie2[j] = totals[members.len() * p + m];
        }
    }
    // symmetrize, measuring the disagreement of the two estimates first
    let peak = columns
        .iter()
        .flatten()
        .flatten()
        .map(|m| m[0].abs())
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let mut asymmetry: f64 = 0.0;
    let mut mu = Vec::with_capacity(p * (p + 1) / 2);
    let mut interaction = Vec::with_capacity(p * (p + 1) / 2);
    for i in 0..p {
        for j in i..p {
            let (a, b) = (&columns[j][i], &columns[i][j]);
            for k in 0..nt {
                asymmetry = asymmetry.max((a[k][0] - b[k][0]).abs() / peak);
            }
            mu.push(
                a.iter()
                    .zip(b)
                    .map(|(x, y)| std::array::from_fn(|r| 0.5 * (x[r] + y[r])))
                    .collect(),
            );
            interaction.push(0.5 * (interaction_col[j][i] + interaction_col[i][j]));
        }
    }
    Ok(SecondOrder {
        first,
        mu,
        interaction,
        ie2,
        asymmetry,
        columns: groups.len(),
        stats,
        alpha,
    })
}

/// A re-simulation with one parameter changed, against the first- and second-order
/// predictions (section 4.2 done with both orders).
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// The parameter.
    pub param: ParamId,
    /// The relative change (e.g. -0.2 for −20%).
    pub fraction: f64,
    /// δφ2 from the re-simulation (rad).
    pub direct: Vec<f64>,
    /// λ_1 δα (rad).
    pub first_order: Vec<f64>,
    /// λ_1 δα + ½ μ_1jj δα² (rad).
    pub second_order: Vec<f64>,
    /// max_t |direct − first order| (rad).
    pub max_error_first: f64,
    /// max_t |direct − second order| (rad).
    pub max_error_second: f64,
    /// ∫|direct − first order| dt (rad·s, trapezoid on the output grid).
    pub integrated_error_first: f64,
    /// ∫|direct − second order| dt (rad·s, trapezoid on the output grid).
    pub integrated_error_second: f64,
    /// ∫|direct| dt (rad·s, trapezoid on the output grid): the scale of the two errors.
    pub integrated_abs_direct: f64,
}

/// ∫|v| dt by the trapezoid rule on `t`.
fn integrated_abs(t: &[f64], v: impl Iterator<Item = f64>) -> f64 {
    let d: Vec<f64> = v.map(f64::abs).collect();
    t.windows(2)
        .zip(d.windows(2))
        .map(|(t, d)| 0.5 * (t[1] - t[0]) * (d[0] + d[1]))
        .sum()
}

/// ∫|a − b| dt by the trapezoid rule on `t`.
fn integrated_abs_difference(t: &[f64], a: &[f64], b: &[f64]) -> f64 {
    integrated_abs(t, a.iter().zip(b).map(|(x, y)| x - y))
}

/// Re-simulates `model` with each of `params` changed by each of `fractions` and compares
/// δφ2 with the first- and second-order predictions of `so` (computed for `model`).
pub fn verify(
    model: &Model,
    so: &SecondOrder,
    params: &[ParamId],
    fractions: &[f64],
    options: &SensitivityOptions,
) -> Result<Vec<Check>, SolveError> {
    let t = &so.first.t;
    let nominal = crate::solver::solve(
        model,
        &model.initial_state(),
        t,
        options.method,
        &options.solve,
    )?;
    let mut out = Vec::new();
    for &p in params {
        let j = so.first.position(p).ok_or(SolveError::InvalidOption {
            field: "params",
            value: p.number() as f64,
            allowed: "parameters of the second-order solve",
        })?;
        for &fraction in fractions {
            let direct = resimulate_delta_phi2(model, &nominal, p, fraction, options)?;
            let (first_order, second_order) = so.predict_single(j, fraction);
            let max = |pred: &[f64]| {
                direct
                    .iter()
                    .zip(pred)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
            };
            out.push(Check {
                param: p,
                fraction,
                max_error_first: max(&first_order),
                max_error_second: max(&second_order),
                integrated_error_first: integrated_abs_difference(t, &direct, &first_order),
                integrated_error_second: integrated_abs_difference(t, &direct, &second_order),
                integrated_abs_direct: integrated_abs(t, direct.iter().copied()),
                direct,
                first_order,
                second_order,
            });
        }
    }
    Ok(out)
}
