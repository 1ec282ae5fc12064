//! The paper's whole study for one parameter set: the step responses of every condition,
//! their metrics, the first-order sensitivities of all 23 parameters, and the verification
//! re-simulations of section 4.2. Figures, notebooks and the report all start here.

use rayon::prelude::*;

use crate::condition::Condition;
use crate::error::Error;
use crate::metrics::StepMetrics;
use crate::model::{Model, OrificeLaw};
use crate::params::{ParamId, Params};
pub use crate::sensitivity::resimulate_delta_phi2;
use crate::sensitivity::second_order::{
    Check, SecondOrder, SecondOrderOptions, second_order, verify,
};
use crate::sensitivity::{Sensitivities, SensitivityOptions, first_order};
use crate::solver::{Solution, solve};

/// The parameters the paper verifies by re-simulation (section 4.2: α18, α20, α21, α23).
pub const VERIFIED: [ParamId; 4] = [ParamId::Ps, ParamId::Omega, ParamId::Zeta, ParamId::Kp];

/// The parameters verified with both orders: the paper's four and the top two (α12, α17).
pub const VERIFIED_SECOND_ORDER: [ParamId; 6] = [
    ParamId::Ap,
    ParamId::Kd,
    ParamId::Ps,
    ParamId::Omega,
    ParamId::Zeta,
    ParamId::Kp,
];

/// The relative changes of the second-order verification.
pub const FRACTIONS: [f64; 4] = [0.1, -0.1, 0.2, -0.2];

/// Second-order results of one condition.
#[derive(Debug, Clone)]
pub struct SecondOrderRun {
    /// The Hessian of all 276 pairs, with the interaction and second-order indices.
    pub hessian: SecondOrder,
    /// Re-simulations of [`VERIFIED_SECOND_ORDER`] at [`FRACTIONS`] against both orders.
    pub checks: Vec<Check>,
}

/// One re-simulation with a parameter changed by `fraction` of its value.
#[derive(Debug, Clone, PartialEq)]
pub struct Verification {
    /// The parameter.
    pub param: ParamId,
    /// The relative change (0.1 for +10%).
    pub fraction: f64,
    /// δφ2 = φ2(α + δα) − φ2(α) from the re-simulation (rad), on the output grid.
    pub direct: Vec<f64>,
    /// The first-order prediction λ_1 δα (eq. 22).
    pub first_order: Vec<f64>,
}

/// Everything computed for one condition.
#[derive(Debug, Clone)]
pub struct ConditionRun {
    /// The condition.
    pub condition: Condition,
    /// The nominal step response.
    pub solution: Solution,
    /// Its metrics.
    pub metrics: StepMetrics,
    /// The first-order change of the rise time (s) for +δα of each parameter, in the
    /// order of `sensitivities.params` ([`crate::metrics::rise_time_changes`]).
    pub rise_time_changes: Vec<f64>,
    /// First-order sensitivities of all 23 parameters.
    pub sensitivities: Sensitivities,
    /// Re-simulations of [`VERIFIED`] at +10%.
    pub verification: Vec<Verification>,
    /// Second-order results, if they were asked for.
    pub second: Option<SecondOrderRun>,
}

impl ConditionRun {
    /// Everything of one condition: the response, its metrics, the first-order
    /// sensitivities and their verification, and second order when `second` is given.
    fn new(
        params: &Params,
        c: &Condition,
        options: &SensitivityOptions,
        second: Option<&SecondOrderOptions>,
    ) -> Result<Self, Error> {
        let model = Model::new(params, c, OrificeLaw::SignedRoot)?;
        let t = c.output_times();
        let solution = solve(
            &model,
            &model.initial_state(),
            &t,
            options.method,
            &options.solve,
        )?;
        let metrics = StepMetrics::of(&model, c, options.method, &options.solve)?;
        let sensitivities = first_order(&model, &ParamId::ALL, &t, options)?;
        let rise_time_changes =
            crate::metrics::rise_time_changes_of(&model, c, &ParamId::ALL, options)?;
        let verification = VERIFIED
            .iter()
            .map(|&p| {
                let j = sensitivities.position(p).expect("all 23 are computed");
                Ok(Verification {
                    param: p,
                    fraction: options.perturbation,
                    direct: resimulate_delta_phi2(
                        &model,
                        &solution,
                        p,
                        options.perturbation,
                        options,
                    )?,
                    first_order: sensitivities.delta_phi2(j),
                })
            })
            .collect::<Result<_, Error>>()?;
        let second = match second {
            Some(o) => {
                let hessian = second_order(&model, &ParamId::ALL, &t, o)?;
                let checks = verify(
                    &model,
                    &hessian,
                    &VERIFIED_SECOND_ORDER,
                    &FRACTIONS,
                    &o.first,
                )?;
                Some(SecondOrderRun { hessian, checks })
            }
            None => None,
        };
        Ok(Self {
            condition: c.clone(),
            solution,
            metrics,
            rise_time_changes,
            sensitivities,
            verification,
            second,
        })
    }
}

/// The study of a parameter set over a list of conditions.
#[derive(Debug, Clone)]
pub struct Study {
    /// The parameters.
    pub params: Params,
    /// One run per condition, in order.
    pub runs: Vec<ConditionRun>,
}

impl Study {
    /// Runs the study; `progress` is told each condition as it starts.
    pub fn run(
        params: &Params,
        conditions: &[Condition],
        options: &SensitivityOptions,
        progress: impl Fn(usize, &Condition) + Sync,
    ) -> Result<Self, Error> {
        Self::run_with(params, conditions, options, None, progress)
    }

    /// [`Study::run`], with second-order sensitivities and their verification when
    /// `second` is given. The conditions are independent and run in parallel on rayon's
    /// threads (each one's solves on one thread, so the results are the same to the bit
    /// whatever the number of threads); `progress` is told each as it starts, in the order
    /// they start; the runs are in the order of `conditions`, and an error is the first
    /// condition's in that order.
    pub fn run_with(
        params: &Params,
        conditions: &[Condition],
        options: &SensitivityOptions,
        second: Option<&SecondOrderOptions>,
        progress: impl Fn(usize, &Condition) + Sync,
    ) -> Result<Self, Error> {
        let runs: Vec<Result<ConditionRun, Error>> = conditions
            .par_iter()
            .enumerate()
            .map(|(i, c)| {
                progress(i, c);
                ConditionRun::new(params, c, options, second)
            })
            .collect();
        Ok(Self {
            params: params.clone(),
            runs: runs.into_iter().collect::<Result<_, _>>()?,
        })
    }

    /// The paper's study: Table 2's nine conditions, default options.
    pub fn paper(params: &Params) -> Result<Self, Error> {
        Self::run(
            params,
            &Condition::all(),
            &SensitivityOptions::default(),
            |_, _| {},
        )
    }

    /// The runs at one load torque (N·m), by increasing amplitude.
    pub fn at_load(&self, load_nm: f64) -> Vec<&ConditionRun> {
        crate::condition::by_load(&self.runs, |r| &r.condition)
            .into_iter()
            .find(|(l, _)| *l == load_nm)
            .map_or_else(Vec::new, |(_, runs)| runs)
    }

    /// The distinct load torques, ascending.
    pub fn loads(&self) -> Vec<f64> {
        crate::condition::by_load(&self.runs, |r| &r.condition)
            .into_iter()
            .map(|(l, _)| l)
            .collect()
    }
}
