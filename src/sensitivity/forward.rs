//! The forward sensitivity equations (eq. 20b) integrated with the state, as one augmented
//! [`OdeSystem`] for the explicit methods, and the discretize-then-differentiate system.
//!
//! Layout of the augmented state: `[x (6), λ_1 (6), …, λ_P (6), q_1, …, q_P]`, where λ_j
//! is ∂x/∂α_j and q_j the running sensitivity index ∫|λ_{1,j}| |δα_j| dt (eq. 23), a
//! quadrature on the integrator's own steps (it does not steer them).

use std::cell::RefCell;

use nalgebra::SVector;
use num_dual::{Derivative, DualSVec64};

use super::jacobian::{ModelJacobians, Seeding};
use super::{ErrorControl, RhsEvaluation};
use crate::model::{Coefficients, Model, N_STATES, check_stroke, state_scale};
use crate::params::{N_PARAMS, ParamId};
use crate::solver::OdeSystem;

/// Directions of the directional (Jacobian-free) evaluation: one per parameter.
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
    Coefficients::new(&alpha, model.aux(), c.u, model.condition().load_nm, c.law)
}

/// Absolute-tolerance scales of the augmented state: the states', then scale_i/|α_j| for
/// λ_ij (so that α_j λ_ij, the response to a 100% change, is weighed like x_i).
pub(crate) fn augmented_scale(model: &Model, params: &[ParamId]) -> Vec<f64> {
    let xs = state_scale(model.coefficients().p_s);
    let mut s = xs.to_vec();
    for p in params {
        let a = model.alpha()[p.index()].abs();
        s.extend(xs.iter().map(|v| if a > 0.0 { v / a } else { *v }));
    }
    s.extend(std::iter::repeat_n(1.0, params.len()));
    s
}

enum Evaluator {
    Jacobians(Box<RefCell<ModelJacobians>>),
    Directional(Box<Coefficients<Dual23>>),
}

/// The augmented system of state, sensitivities and index quadratures.
pub struct ForwardSystem<'a> {
    model: &'a Model,
    p: usize,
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
        let p = params.len();
        let jacobians = |seeding| {
            Evaluator::Jacobians(Box::new(RefCell::new(ModelJacobians::new(
                model, params, seeding,
            ))))
        };
        let evaluator = match evaluation {
            RhsEvaluation::ColouredJacobians => jacobians(Seeding::Coloured),
            RhsEvaluation::Jacobians => jacobians(Seeding::Uncoloured),
            RhsEvaluation::Directional => {
                Evaluator::Directional(Box::new(seed_alpha(model, params)))
            }
        };
        Self {
            model,
            p,
            delta,
            scale: augmented_scale(model, params),
            controlled: match error_control {
                ErrorControl::StatesOnly => N_STATES,
                ErrorControl::Full => N_STATES * (1 + p),
            },
            evaluator,
        }
    }

    /// The initial augmented state: x(0) = 0, λ(0) = 0 (eq. 21), q(0) = 0.
    pub fn initial_state(&self) -> Vec<f64> {
        let mut y = vec![0.0; self.dim()];
        y[..N_STATES].copy_from_slice(&self.model.initial_state());
        y
    }
}

impl OdeSystem for ForwardSystem<'_> {
    fn dim(&self) -> usize {
        N_STATES * (1 + self.p) + self.p
    }

    fn controlled_dim(&self) -> usize {
        self.controlled
    }

    fn scale(&self) -> Vec<f64> {
        self.scale.clone()
    }

    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        let p = self.p;
        let (x, rest) = y.split_at(N_STATES);
        let lambda = &rest[..N_STATES * p];
        let (dx, drest) = dy.split_at_mut(N_STATES);
        let (dlambda, dq) = drest.split_at_mut(N_STATES * p);
        match &self.evaluator {
            Evaluator::Jacobians(cell) => {
                let mut jac = cell.borrow_mut();
                dx.copy_from_slice(&jac.evaluate(x));
                // λ̇ = (∂f/∂x) λ + ∂f/∂α  (eq. 20b)
                jac.sensitivity_rhs(lambda, dlambda);
            }
            Evaluator::Directional(c) => {
                // f(x + Σ ε_j λ_j, α + Σ ε_j e_j): the ε_j part is (∂f/∂x) λ_j + ∂f/∂α_j.
                let xs: [Dual23; N_STATES] = std::array::from_fn(|r| {
                    let eps = SVector::<f64, N_PARAMS>::from_fn(|j, _| {
                        if j < p { lambda[j * N_STATES + r] } else { 0.0 }
                    });
                    Dual23::new(x[r], Derivative::some(eps))
                });
                let f = c.rhs(&xs);
                for r in 0..N_STATES {
                    dx[r] = f[r].re;
                    if let Derivative(Some(e)) = &f[r].eps {
                        for j in 0..p {
                            dlambda[j * N_STATES + r] = e[j];
                        }
                    } else {
                        for j in 0..p {
                            dlambda[j * N_STATES + r] = 0.0;
                        }
                    }
                }
            }
        }
        for j in 0..p {
            dq[j] = lambda[j * N_STATES].abs() * self.delta[j];
        }
    }

    fn check_state(&self, t: f64, y: &[f64]) -> Result<(), crate::error::SolveError> {
        check_stroke(self.model.coefficients(), t, y[0])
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

    fn rhs(&self, _t: f64, y: &[Dual23], dy: &mut [Dual23]) {
        let x: [Dual23; N_STATES] = std::array::from_fn(|r| y[r]);
        let f = self.seeded.rhs(&x);
        dy[..N_STATES].copy_from_slice(&f);
        let eps = match &y[0].eps {
            Derivative(Some(e)) => *e,
            Derivative(None) => SVector::zeros(),
        };
        for j in 0..self.p {
            dy[N_STATES + j] = Dual23::from_re(eps[j].abs() * self.delta[j]);
        }
    }

    fn check_state(&self, t: f64, y: &[Dual23]) -> Result<(), crate::error::SolveError> {
        check_stroke(self.model.coefficients(), t, y[0].re)
    }
}
