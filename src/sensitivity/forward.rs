//! The forward sensitivity equations (eq. 20b) integrated with the state, as one augmented
//! [`OdeSystem`] for the explicit methods, and the discretize-then-differentiate system.
//!
//! **Directions.** f reads α only through the active coefficients c of [`Coefficients`]
//! (fifteen under a constant load, sixteen under a load profile:
//! [`Model::active_coordinates`]) and x(0) = 0 does not depend on α, so
//! $$\frac{∂x}{∂α_j} = \sum_d \frac{∂x}{∂c_d}\frac{∂c_d}{∂α_j},\qquad
//! \dot σ_d = \frac{∂f}{∂x}σ_d + \frac{∂f}{∂c_d},\quad σ_d(0) = 0,$$
//! with the constant ∂c/∂α taken once per solve from a dual evaluation of
//! [`Coefficients::new`]. With [`RhsEvaluation::Directional`] the system integrates the
//! σ_d of the active coefficients that the chosen parameters move (at most 16; for the
//! paper's parameters 13 under load, 12 without, since B_l = K_l = 0 make B/A and C/A
//! vanish and D/A vanishes with T_l, and 14 under a load profile, the load's slope added),
//! if that is fewer than the parameters, and maps them to λ_j = Σ_d σ_d ∂c_d/∂α_j
//! wherever λ is read: at the stages for the index quadratures, on the output
//! grid for the results. This is eq. (20b) in coordinates where f is cheapest to
//! differentiate; the Jacobian evaluations integrate the λ_j themselves.
//!
//! Layout of the augmented state: `[x (6), S (6 × K, state-major: row r holds the K
//! directions' ∂x_r), q_1, …, q_P]`, where q_j is the running sensitivity index
//! ∫|λ_{1,j}| |δα_j| dt (eq. 23), a quadrature on the integrator's own steps (it does not
//! steer them). State-major rows are the dual parts of the six dual states, so packing and
//! unpacking them are contiguous copies.

use std::cell::RefCell;

use nalgebra::SVector;
use num_dual::{Derivative, DualSVec64};

use super::jacobian::{ModelJacobians, Seeding};
use super::{ErrorControl, RhsEvaluation};
use crate::model::{Coefficients, Inputs, Model, N_ACTIVE, N_STATES, state_scale};
use crate::params::{N_PARAMS, ParamId};
use crate::solver::OdeSystem;
use crate::solver::check_stroke;

/// Directions of the directional evaluation in α: one per parameter.
pub(crate) type Dual23 = DualSVec64<N_PARAMS>;

/// Coefficients with α_j seeded in direction j for the chosen parameters.
pub(crate) fn seed_alpha(model: &Model, params: &[ParamId]) -> Coefficients<Dual23> {
    let alpha: [Dual23; N_PARAMS] = std::array::from_fn(|i| {
        let v = Dual23::from_re(model.alpha()[i]);
        match params.iter().position(|p| p.index() == i) {
            Some(j) => v.derivative(j),
            None => v,
        }
    });
    let c = model.coefficients();
    Coefficients::new(&alpha, model.aux(), model.condition().load_nm, c.law)
}

/// ∂c/∂α for the chosen parameters: `dc[d][j]` = ∂c_d/∂α_j (one dual evaluation).
pub fn active_jacobian(model: &Model, params: &[ParamId]) -> [[f64; N_PARAMS]; N_ACTIVE] {
    seed_alpha(model, params).active().map(|c| match c.eps {
        Derivative(Some(e)) => std::array::from_fn(|j| e[j]),
        Derivative(None) => [0.0; N_PARAMS],
    })
}

/// Absolute-tolerance scales of the augmented state in the layout of the staggered solver
/// (`[x, λ_1, …, λ_P, q]`): the states', then scale_i/|α_j| for λ_ij (so that α_j λ_ij, the
/// response to a 100% change, is weighed like x_i).
pub(crate) fn augmented_scale(model: &Model, params: &[ParamId]) -> Vec<f64> {
    let xs = state_scale(model.coefficients().p_s);
    let mut s = xs.to_vec();
    for p in params {
        let a = model.alpha()[p.index()];
        s.extend(xs.iter().map(|v| sensitivity_scale(*v, a)));
    }
    s.extend(std::iter::repeat_n(1.0, params.len()));
    s
}

/// The tolerance scale of ∂x_r/∂v for a coordinate of nominal value v: scale_r/|v|, so that
/// the response to a 100% change is weighed like x_r (scale_r itself where v = 0).
fn sensitivity_scale(state_scale: f64, nominal: f64) -> f64 {
    let a = nominal.abs();
    if a > 0.0 {
        state_scale / a
    } else {
        state_scale
    }
}

enum Evaluator {
    Jacobians(Box<RefCell<ModelJacobians>>),
    Alpha(Box<Coefficients<Dual23>>),
    /// Duals exactly as wide as the moved coefficients (12 or 13 for the paper's set):
    /// the dual arithmetic costs per lane, so two idle lanes of 15 cost 9% of a solve.
    Active(Box<dyn DirectionalRhs>),
}

/// The directional evaluation of eq. (20b) for coefficients seeded in K directions.
trait DirectionalRhs {
    fn eval(&self, u: Inputs, x: &[f64], sens: &[f64], dx: &mut [f64], dsens: &mut [f64]);
}

impl<const N: usize> DirectionalRhs for Coefficients<DualSVec64<N>> {
    fn eval(&self, u: Inputs, x: &[f64], sens: &[f64], dx: &mut [f64], dsens: &mut [f64]) {
        directional(self, u, x, sens, N, dx, dsens)
    }
}

/// `c` with the coefficients `moved` (1 to 16 of them) seeded in directions 0, 1, …, as
/// duals of exactly `moved.len()` directions.
fn seed_active(c: &Coefficients<f64>, moved: &[usize]) -> Box<dyn DirectionalRhs> {
    fn seeded<const N: usize>(c: &Coefficients<f64>, moved: &[usize]) -> Box<dyn DirectionalRhs> {
        let nominal = c.active();
        let s: [DualSVec64<N>; N_ACTIVE] = std::array::from_fn(|d| {
            let v = DualSVec64::<N>::from_re(nominal[d]);
            match moved.iter().position(|&m| m == d) {
                Some(k) => v.derivative(k),
                None => v,
            }
        });
        Box::new(c.with_active(&s))
    }
    macro_rules! by_width {
        ($($n:literal)*) => {
            match moved.len() {
                $($n => seeded::<$n>(c, moved),)*
                k => unreachable!("{k} moved coefficients of {N_ACTIVE}"),
            }
        };
    }
    by_width!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16)
}

/// The integrated sensitivity directions, how λ is read from them, and each direction's
/// nominal coordinate (for its tolerance scale).
struct Directions {
    evaluator: Evaluator,
    /// λ_j = Σ (d, w) in `map[j]` of w·S[·, d].
    map: Vec<Vec<(usize, f64)>>,
    nominal: Vec<f64>,
}

impl Directions {
    /// One direction per parameter.
    fn alpha(model: &Model, params: &[ParamId], evaluator: Evaluator) -> Self {
        Self {
            evaluator,
            map: (0..params.len()).map(|j| vec![(j, 1.0)]).collect(),
            nominal: params.iter().map(|q| model.alpha()[q.index()]).collect(),
        }
    }

    /// One direction per active coefficient that the parameters move, if that is fewer
    /// directions than parameters.
    fn active(model: &Model, params: &[ParamId]) -> Option<Self> {
        let p = params.len();
        let dc = active_jacobian(model, params);
        let moved: Vec<usize> = model
            .active_coordinates()
            .filter(|&d| dc[d][..p].iter().any(|v| *v != 0.0))
            .collect();
        if moved.is_empty() || moved.len() >= p {
            return None;
        }
        let c = model.coefficients();
        let nominal = c.active();
        let map = (0..p)
            .map(|j| {
                moved
                    .iter()
                    .enumerate()
                    .filter(|(_, d)| dc[**d][j] != 0.0)
                    .map(|(k, d)| (k, dc[*d][j]))
                    .collect()
            })
            .collect();
        Some(Self {
            evaluator: Evaluator::Active(seed_active(c, &moved)),
            map,
            nominal: moved.iter().map(|&d| nominal[d]).collect(),
        })
    }
}

/// The augmented system of state, sensitivities and index quadratures.
pub struct ForwardSystem<'a> {
    model: &'a Model,
    p: usize,
    /// Number K of integrated sensitivity directions.
    k: usize,
    /// λ_j = Σ (d, w) in `map[j]` of w·S[·, d].
    map: Vec<Vec<(usize, f64)>>,
    /// `map` padded with (0, 0.0) to the longest sum's number of terms, flat: the index
    /// quadratures' sums then all have the same length (no mispredicted loop exits; the
    /// padding adds ±0 and leaves each sum as it is).
    padded: Vec<(usize, f64)>,
    width: usize,
    delta: Vec<f64>,
    scale: Vec<f64>,
    controlled: usize,
    evaluator: Evaluator,
}

impl<'a> ForwardSystem<'a> {
    /// The system for `params` with perturbations `delta` (|δα_j|).
    pub fn new(
        model: &'a Model,
        params: &[ParamId],
        delta: Vec<f64>,
        error_control: ErrorControl,
        evaluation: RhsEvaluation,
    ) -> Self {
        let jacobians = |seeding| {
            let j = ModelJacobians::new(model, params, seeding);
            Directions::alpha(
                model,
                params,
                Evaluator::Jacobians(Box::new(RefCell::new(j))),
            )
        };
        let directions = match evaluation {
            RhsEvaluation::ColouredJacobians => jacobians(Seeding::Coloured),
            RhsEvaluation::Jacobians => jacobians(Seeding::Uncoloured),
            RhsEvaluation::Directional => Directions::active(model, params).unwrap_or_else(|| {
                let seeded = Evaluator::Alpha(Box::new(seed_alpha(model, params)));
                Directions::alpha(model, params, seeded)
            }),
        };
        Self::from_directions(model, directions, delta, error_control)
    }

    /// The system whose directions are the active coefficients `directions` (indices into
    /// [`Coefficients::active`]) of `coefficients`, one "parameter" per direction (λ_j is
    /// ∂x/∂c_{directions[j]}), without index quadratures' weights.
    pub(crate) fn in_coefficients(
        model: &'a Model,
        coefficients: &Coefficients<f64>,
        directions: &[usize],
        error_control: ErrorControl,
    ) -> Self {
        let nominal = coefficients.active();
        let d = Directions {
            evaluator: Evaluator::Active(seed_active(coefficients, directions)),
            map: (0..directions.len()).map(|j| vec![(j, 1.0)]).collect(),
            nominal: directions.iter().map(|&d| nominal[d]).collect(),
        };
        Self::from_directions(model, d, vec![0.0; directions.len()], error_control)
    }

    fn from_directions(
        model: &'a Model,
        directions: Directions,
        delta: Vec<f64>,
        error_control: ErrorControl,
    ) -> Self {
        let p = directions.map.len();
        let k = directions.nominal.len();
        let xs = state_scale(model.coefficients().p_s);
        let mut scale = xs.to_vec();
        for s in xs {
            scale.extend(directions.nominal.iter().map(|v| sensitivity_scale(s, *v)));
        }
        scale.extend(std::iter::repeat_n(1.0, p));
        let width = directions.map.iter().map(Vec::len).max().unwrap_or(0);
        let padded = directions
            .map
            .iter()
            .flat_map(|m| {
                let pad = std::iter::repeat_n((0, 0.0), width - m.len());
                m.iter().copied().chain(pad)
            })
            .collect();
        Self {
            model,
            p,
            k,
            map: directions.map,
            padded,
            width,
            delta,
            scale,
            controlled: match error_control {
                ErrorControl::StatesOnly => N_STATES,
                ErrorControl::Full => N_STATES * (1 + k),
            },
            evaluator: directions.evaluator,
        }
    }

    /// The initial augmented state: x(0) = 0, λ(0) = 0 (eq. 21), q(0) = 0.
    pub fn initial_state(&self) -> Vec<f64> {
        let mut y = vec![0.0; self.dim()];
        y[..N_STATES].copy_from_slice(&self.model.initial_state());
        y
    }

    /// Number of integrated sensitivity directions (16 or fewer in the active
    /// coefficients, else one per parameter).
    pub fn directions(&self) -> usize {
        self.k
    }

    /// Length of the state and sensitivity part, 6(1 + K), before the quadratures.
    pub fn sensitivity_len(&self) -> usize {
        N_STATES * (1 + self.k)
    }

    /// f and eq. (20b) without the index quadratures at time t: the first 6(1 + K)
    /// derivatives, from the first 6(1 + K) components of `y`.
    pub fn state_and_sensitivity_rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let k = self.k;
        let u = self.model.inputs(t);
        let (x, rest) = y.split_at(N_STATES);
        let sens = &rest[..N_STATES * k];
        let (dx, dsens) = dy[..N_STATES * (1 + k)].split_at_mut(N_STATES);
        match &self.evaluator {
            Evaluator::Jacobians(cell) => {
                let mut jac = cell.borrow_mut();
                dx.copy_from_slice(&jac.evaluate(u, x));
                // λ̇ = (∂f/∂x) λ + ∂f/∂α  (eq. 20b)
                jac.sensitivity_rhs_state_major(sens, dsens);
            }
            Evaluator::Alpha(c) => directional(c, u, x, sens, k, dx, dsens),
            Evaluator::Active(c) => c.eval(u, x, sens, dx, dsens),
        }
    }

    /// The model.
    pub fn model(&self) -> &'a Model {
        self.model
    }

    /// The integrands |λ_{1,j}| |δα_j| of the index quadratures at an augmented state `y`.
    pub fn index_rates(&self, y: &[f64], dq: &mut [f64]) {
        self.signed_index_rates(&y[N_STATES..], dq);
        for q in dq.iter_mut().take(self.p) {
            *q = q.abs();
        }
    }

    /// The signed integrands λ_{1,j} |δα_j| of the index quadratures from the φ2 row of
    /// the directions (`y[6..6 + K]` of an augmented state, or of its derivative).
    pub(crate) fn signed_index_rates(&self, phi2_row: &[f64], g: &mut [f64]) {
        self.phi2_lambdas_of_row(phi2_row, g);
        for (q, d) in g.iter_mut().zip(&self.delta) {
            *q *= d;
        }
    }

    /// One of [`Self::signed_index_rates`]: λ_{1,j} |δα_j| from the φ2 row, as a plain
    /// sum over the terms of λ_j (the same value, up to the sign of a zero).
    pub(crate) fn signed_index_rate(&self, phi2_row: &[f64], j: usize) -> f64 {
        self.map[j]
            .iter()
            .map(|&(d, w)| w * phi2_row[d])
            .sum::<f64>()
            * self.delta[j]
    }

    /// λ_{1,j} = ∂φ2/∂α_j for all P parameters into `out`: [`Self::lambda`] for r = 0, the
    /// same sums, each padded to the same number of terms (what the quadratures read at
    /// every stage).
    #[inline]
    pub fn phi2_lambdas(&self, y: &[f64], out: &mut [f64]) {
        self.phi2_lambdas_of_row(&y[N_STATES..], out);
    }

    /// [`Self::phi2_lambdas`] from the φ2 row of the directions (its first K entries).
    #[inline]
    fn phi2_lambdas_of_row(&self, row: &[f64], out: &mut [f64]) {
        let row = &row[..self.k];
        let out = &mut out[..self.p];
        match self.width {
            1 => lambdas_of_width::<1>(row, &self.padded, out),
            2 => lambdas_of_width::<2>(row, &self.padded, out),
            3 => lambdas_of_width::<3>(row, &self.padded, out),
            4 => lambdas_of_width::<4>(row, &self.padded, out),
            _ => {
                for (j, o) in out.iter_mut().enumerate() {
                    *o = self.map[j].iter().map(|&(d, w)| w * row[d]).sum();
                }
            }
        }
    }

    /// λ_{r,j} = ∂x_r/∂α_j from an augmented state `y`.
    #[inline]
    pub fn lambda(&self, y: &[f64], r: usize, j: usize) -> f64 {
        let o = N_STATES + r * self.k;
        self.map[j].iter().map(|&(d, w)| w * y[o + d]).sum()
    }
}

impl OdeSystem for ForwardSystem<'_> {
    fn dim(&self) -> usize {
        N_STATES * (1 + self.k) + self.p
    }

    fn controlled_dim(&self) -> usize {
        self.controlled
    }

    fn scale(&self) -> Vec<f64> {
        self.scale.clone()
    }

    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let (ds, dq) = dy.split_at_mut(self.sensitivity_len());
        self.state_and_sensitivity_rhs(t, y, ds);
        self.index_rates(y, dq);
    }

    fn quadratures(&self) -> usize {
        self.p
    }

    fn rhs_without_quadratures(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.state_and_sensitivity_rhs(t, y, dy);
    }

    fn abs_integrands(&self, y: &[f64], g: &mut [f64]) -> bool {
        self.signed_index_rates(&y[N_STATES..], g);
        true
    }

    fn abs_integrand(&self, y: &[f64], j: usize) -> f64 {
        self.signed_index_rate(&y[N_STATES..], j)
    }

    fn check_state(&self, t: f64, y: &[f64]) -> Result<(), crate::error::SolveError> {
        check_stroke(self.model.coefficients(), t, y[0])
    }
}

/// Each λ_{1,j} as a sum of exactly `W` terms of `padded` over the φ2 row of the
/// directions, added in the order of [`ForwardSystem::lambda`].
#[inline]
fn lambdas_of_width<const W: usize>(row: &[f64], padded: &[(usize, f64)], out: &mut [f64]) {
    for (o, terms) in out.iter_mut().zip(padded.chunks_exact(W)) {
        let terms: &[(usize, f64); W] = terms.try_into().expect("chunks of W");
        let mut l = -0.0;
        for &(i, w) in terms {
            l += w * row[i];
        }
        *o = l;
    }
}

/// f(x + Σ_d ε_d s_d) with the coefficients seeded in the directions d: the ε_d part is
/// (∂f/∂x) s_d + ∂f/∂c_d, eq. (20b) in direction d. `sens` and `dsens` are state-major
/// 6×K (row r holds the K directions of x_r).
#[inline]
fn directional<const N: usize>(
    c: &Coefficients<DualSVec64<N>>,
    u: Inputs,
    x: &[f64],
    sens: &[f64],
    k: usize,
    dx: &mut [f64],
    dsens: &mut [f64],
) {
    let xs: [DualSVec64<N>; N_STATES] = std::array::from_fn(|r| {
        let mut eps = SVector::<f64, N>::zeros();
        eps.as_mut_slice()[..k].copy_from_slice(&sens[r * k..(r + 1) * k]);
        DualSVec64::new(x[r], Derivative::some(eps))
    });
    let f = c.rhs(u, &xs);
    for r in 0..N_STATES {
        dx[r] = f[r].re;
        let out = &mut dsens[r * k..(r + 1) * k];
        match &f[r].eps {
            Derivative(Some(e)) => out.copy_from_slice(&e.as_slice()[..k]),
            Derivative(None) => out.fill(0.0),
        }
    }
}

/// Discretize-then-differentiate: the model's state carried as dual numbers (direction j
/// is α_j) through an explicit integrator, whose step control sees only real parts. The
/// last P components are the index quadratures (real parts only).
pub struct DualSystem<'a> {
    model: &'a Model,
    p: usize,
    delta: Vec<f64>,
    seeded: Coefficients<Dual23>,
}

impl<'a> DualSystem<'a> {
    /// The system for `params` with perturbations `delta`.
    pub fn new(model: &'a Model, params: &[ParamId], delta: Vec<f64>) -> Self {
        Self {
            model,
            p: params.len(),
            delta,
            seeded: seed_alpha(model, params),
        }
    }

    /// x(0) = 0 with zero derivatives, q(0) = 0.
    pub fn initial_state(&self) -> Vec<Dual23> {
        vec![Dual23::from_re(0.0); N_STATES + self.p]
    }
}

impl OdeSystem<Dual23> for DualSystem<'_> {
    fn dim(&self) -> usize {
        N_STATES + self.p
    }

    fn controlled_dim(&self) -> usize {
        N_STATES
    }

    fn scale(&self) -> Vec<f64> {
        let mut s = state_scale(self.model.coefficients().p_s).to_vec();
        s.extend(std::iter::repeat_n(1.0, self.p));
        s
    }

    fn rhs(&self, t: f64, y: &[Dual23], dy: &mut [Dual23]) {
        let x: [Dual23; N_STATES] = std::array::from_fn(|r| y[r]);
        let f = self.seeded.rhs(self.model.inputs(t), &x);
        dy[..N_STATES].copy_from_slice(&f);
        let eps = match &y[0].eps {
            Derivative(Some(e)) => *e,
            Derivative(None) => SVector::zeros(),
        };
        for j in 0..self.p {
            dy[N_STATES + j] = Dual23::from_re(eps[j].abs() * self.delta[j]);
        }
    }

    fn quadratures(&self) -> usize {
        self.p
    }

    fn abs_integrands(&self, y: &[Dual23], g: &mut [f64]) -> bool {
        for (j, g) in g.iter_mut().enumerate().take(self.p) {
            *g = self.abs_integrand(y, j);
        }
        true
    }

    fn abs_integrand(&self, y: &[Dual23], j: usize) -> f64 {
        match &y[0].eps {
            Derivative(Some(e)) => e[j] * self.delta[j],
            Derivative(None) => 0.0,
        }
    }

    fn check_state(&self, t: f64, y: &[Dual23]) -> Result<(), crate::error::SolveError> {
        check_stroke(self.model.coefficients(), t, y[0].re)
    }
}
