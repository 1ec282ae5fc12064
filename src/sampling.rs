//! Sampling the tolerance box: the Monte Carlo settings (the review file's `[monte-carlo]`
//! and its horizon, gathered with the tolerances in [`Spread`], which the step review, the
//! global indices and the frequency review all take), the draws of the Monte Carlo (the
//! reference the Taylor bands are judged by, through [`crate::tolerance::Tolerance::offset`],
//! the map from the unit cube that the Saltelli design of `global` shares), and the
//! batched solves of many samples that those three all run.
//!
//! ```toml
//! horizon_s = 0.3           # the responses' horizon T (top level; the paper's 0.3 unless given)
//!
//! [monte-carlo]
//! samples = 10000           # per condition
//! rtol = 1e-7               # the samples' solves (default: SAMPLE_RTOL)
//! seed = 1
//! target_yield = 0.9973     # a pass needs the yield's 95% lower bound to reach it
//! ```
//!
//! Sample s draws every toleranced parameter from its distribution with uniforms that
//! depend on the seed, s and the parameter only (a counter-based generator: SplitMix64's
//! finaliser on a hash of the three), so a sample is the same whatever the number of
//! threads or the order they run in, and the samples are solved in parallel (rayon) and
//! collected in index order. A normal draw is Box–Muller on two such uniforms.
//!
//! **Several samples per step sequence.** The model has six states, so a solve of one
//! sample spends more in the method's per-step work (stage sums, error norm, dense output
//! over six components) than in the right-hand side. The samples are therefore solved
//! [`LANES`] at a time as one system of 6·[`LANES`] states on one step sequence (the
//! batch of sample s is ⌊s/LANES⌋, always filled: the samples past the last are solved
//! and dropped, so a sample's result depends on the seed and its index only). The error
//! of each sample is controlled on its own ([`crate::solver::OdeSystem::error_groups`]:
//! the step's error is the largest sample's), so each meets the tolerances as if solved
//! alone (tests/review.rs: each sample's metrics agree with its own solve to 1e-6). A
//! batch that fails (one sample reaches an end stop, say) is solved again one sample at a
//! time, so the failure is that sample's alone.
//!
//! **In lanes.** A batch is laid out in lanes ([`Batching::Lanes`]): state i of sample k
//! is component 8i + k, and eq. (19) runs once per stage on [`Lanes`]`<8>`, the same one
//! copy of the physics as for `f64` and the dual numbers, which the compiler computes as
//! vectors; the stage sums, the error norm (its groups interleaved) and the dense output
//! are loops over the batch's 48 components, vectors too. Each lane gets the operations,
//! and so the bits, of the sample-after-sample layout ([`Batching::SampleMajor`], the
//! first batched code, kept as the benchmark's baseline): tests/review.rs `batching`
//! compares them bit for bit. Each output time's states go straight into each sample's
//! own solution (`solver::solve_explicit_split`), and the batch's step points are kept
//! as one log (`solver::step_log`, a row of the 48 states and their rates a step), which
//! each sample's metrics and its φ2 on the output grid read in place
//! ([`crate::metrics::metrics_on_steps`], [`crate::metrics::phi2_on_steps`]): the samples
//! are solved from the first output time to the last with no output between, so no step
//! pays DOP853's three dense-output stages.
//!
//! **Shards.** Because a sample depends on the seed, its index and its batch only, a run
//! splits into [`Shard`]s of whole batches ([`Shard::batches`]) solved on different
//! machines, whose samples are bitwise the single run's: the global analysis's raw files
//! and the step review's ([`run_range`]) are joined into the single run's result.

use std::ops::Range;
use std::rc::Rc;

use rayon::prelude::*;

pub use crate::shard::Shard;

use crate::calibrated::{Block, Calibrated};
use crate::condition::Condition;
use crate::error::{Error, ReviewError, SolveError};
use crate::metrics::{Metric, metrics_in_place, phi2_in_place};
use crate::model::{Coefficients, JACOBIAN_PATTERN, Model, N_STATES, OrificeLaw, state_scale};
use crate::params::{N_PARAMS, ParamId, Params, closest_key};
use crate::scalar::Lanes;
use crate::section::{Lines, expect_number};
use crate::solver::{
    ImplicitSystem, Method, OdeSystem, Place, Solution, SolveOptions, StepEnds, StepLog,
    StepPoints, check_stroke, first_step, recycle, solve, solve_explicit_split,
};
use crate::tolerance::Tolerances;
use crate::verdict::YIELD_AT_RISK;

/// Monte Carlo settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonteCarlo {
    /// Samples per condition.
    pub samples: usize,
    /// Seed: a sample's draw depends on it and the sample's index only.
    pub seed: u64,
    /// Relative tolerance of the samples' solves ([`SAMPLE_RTOL`] unless given).
    pub rtol: f64,
    /// The yield a requirement must be shown to reach to pass (its 95% Wilson lower
    /// bound), in (0, 1); [`YIELD_AT_RISK`] (99.73%) unless given.
    pub target_yield: f64,
    /// How the batches of samples are solved ([`Batching::Lanes`]; not a key of the
    /// file: both ways give the same bits, and the other is the benchmarks' baseline).
    pub batching: Batching,
}

impl MonteCarlo {
    /// The samples' solves: `base` at the samples' own tolerance ([`SAMPLE_RTOL`] unless
    /// the file gives one), suited to the statistics.
    pub fn sample_solve(&self, base: &crate::solver::SolveOptions) -> crate::solver::SolveOptions {
        crate::solver::SolveOptions {
            rtol: self.rtol,
            ..base.clone()
        }
    }
}

/// The samples' relative tolerance: a decade looser than the nominal solve's 1e-8, which
/// takes a sixth off a sample. With the example file at condition 9 (3000 samples,
/// against the same samples at 1e-8) the means, σ and percentiles of every metric and of
/// φ2(t) move by at most 2e-5 of their σ (tests/review.rs; measured 1.1e-5, in φ2's
/// percentiles of the first milliseconds), three orders below the Monte Carlo's own
/// standard error (σ/√N = 0.01 σ at 10⁴ samples).
pub const SAMPLE_RTOL: f64 = 1e-7;

/// The loosest `rtol` a review file may give its samples.
pub const MAX_SAMPLE_RTOL: f64 = 1e-4;

impl Default for MonteCarlo {
    fn default() -> Self {
        Self {
            samples: 10_000,
            seed: 1,
            rtol: SAMPLE_RTOL,
            target_yield: YIELD_AT_RISK,
            batching: Batching::default(),
        }
    }
}

/// Most Monte Carlo samples a review may ask for per condition.
pub const MAX_SAMPLES: usize = 10_000_000;

/// What a sampled analysis of a design draws from and solves over: the tolerance box, the
/// Monte Carlo settings and the horizon T of the responses. The step review, the global
/// indices and the frequency review each take one, with their own settings beside it.
#[derive(Debug, Clone, PartialEq)]
pub struct Spread {
    /// The tolerance of each parameter.
    pub tolerances: Tolerances,
    /// The Monte Carlo settings.
    pub monte_carlo: MonteCarlo,
    /// The horizon T of the responses (s): the paper's 0.3 unless given.
    pub horizon_s: f64,
    /// The calibrated block (`[calibration] from`): its estimates are the nominal values
    /// of its parameters and its covariance their joint uncertainty ([`crate::calibrated`]).
    pub calibration: Option<Calibrated>,
}

impl Default for Spread {
    fn default() -> Self {
        Self {
            tolerances: Tolerances::default(),
            monte_carlo: MonteCarlo::default(),
            horizon_s: Condition::HORIZON,
            calibration: None,
        }
    }
}

impl Spread {
    /// What a sample's draw depends on, as text for a fingerprint of a sampled run
    /// ([`crate::shard`]): the tolerances, the Monte Carlo settings, the horizon and the
    /// calibration's estimates and covariance (not the directory it was read from).
    pub(crate) fn sample_key(&self) -> String {
        let calibration = self
            .calibration
            .as_ref()
            .map(|c| format!("{:?}|{:?}|{:?}", c.params, c.estimate, c.covariance));
        format!(
            "{:?}|{:?}|{:?}|{:?}",
            self.tolerances, self.monte_carlo, self.horizon_s, calibration
        )
    }

    /// The σ of every parameter in SI units (radians for angles), 0 where held.
    pub fn sigma_si(&self) -> [f64; N_PARAMS] {
        self.tolerances.sigma_si()
    }

    /// The parameters with a tolerance, in Table 1's order.
    pub fn toleranced(&self) -> Vec<ParamId> {
        self.tolerances.toleranced()
    }

    /// The parameters that vary: those with a tolerance and the calibrated ones, in Table
    /// 1's order (the toleranced ones alone without a calibration).
    pub fn varied(&self) -> Vec<ParamId> {
        let calibrated = |p: &ParamId| {
            self.calibration
                .as_ref()
                .is_some_and(|c| c.params.contains(p))
        };
        ParamId::ALL
            .into_iter()
            .filter(|p| self.tolerances.get(*p).is_some() || calibrated(p))
            .collect()
    }

    /// The design `params` as this spread reviews it: the calibrated parameters at their
    /// estimates (checked physical when the review file was read), the others as given.
    pub fn nominal(&self, params: &Params) -> Params {
        let mut p = params.clone();
        if let Some(c) = &self.calibration {
            for (id, v) in c.params.iter().zip(&c.estimate) {
                p.set_unchecked(*id, *v);
            }
        }
        p
    }

    /// The calibrated block read against derivatives over `over` (every varied parameter)
    /// at the design `params`, `None` without a calibration.
    pub fn block(&self, over: &[ParamId], params: &Params) -> Option<Block> {
        self.calibration
            .as_ref()
            .map(|c| c.block(over, &self.nominal(params).alpha_si()))
    }

    /// Table 2's condition `number` with this horizon.
    pub fn condition(&self, number: usize) -> Result<Condition, Error> {
        Ok(Condition::table2(number)?.with_grid(self.horizon_s, Condition::OUTPUT_DT)?)
    }

    /// Sets the horizon (a command line's `--horizon`), refused outside 0.01 s to
    /// [`MAX_HORIZON_S`] as in the file, and where the samples would no longer fit in
    /// [`KEPT_BYTES`].
    pub fn set_horizon(&mut self, horizon_s: f64) -> Result<(), ReviewError> {
        let h = horizon(horizon_s, None)?;
        check_kept(self.monte_carlo.samples, h, None)?;
        self.horizon_s = h;
        Ok(())
    }

    /// Sets the Monte Carlo samples per condition (a command line's `--samples`), refused
    /// outside 2 to [`MAX_SAMPLES`] as in the file, and beyond what [`KEPT_BYTES`] holds at
    /// this horizon.
    pub fn set_samples(&mut self, samples: usize) -> Result<(), ReviewError> {
        if !(2..=MAX_SAMPLES).contains(&samples) {
            return Err(samples_out_of_range(samples.to_string(), None));
        }
        check_kept(samples, self.horizon_s, None)?;
        self.monte_carlo.samples = samples;
        Ok(())
    }

    /// The most Monte Carlo samples a condition may have at horizon `horizon_s`: [`run`]
    /// keeps every sample's φ2 on the 1 ms output grid (and its metrics), at most
    /// [`KEPT_BYTES`] of them.
    pub fn max_samples(horizon_s: f64) -> usize {
        (KEPT_BYTES / kept_bytes_per_sample(horizon_s)).min(MAX_SAMPLES)
    }

    /// How many conditions' Monte Carlo runs fit side by side in [`KEPT_BYTES`] (at least
    /// one): the step review runs that many conditions at a time
    /// ([`crate::review::Plan::under_each`]), so that a review of many conditions keeps no
    /// more than a single condition may.
    pub fn conditions_at_once(&self) -> usize {
        let per_condition = kept_bytes_per_sample(self.horizon_s) * self.monte_carlo.samples;
        (KEPT_BYTES / per_condition).max(1)
    }

    /// Reads the top-level `horizon_s` of a file.
    pub(crate) fn parse_horizon(
        value: &toml::Value,
        line: Option<usize>,
    ) -> Result<f64, ReviewError> {
        horizon(expect_number("horizon_s".into(), value, line)?, line)
    }

    /// Checks the samples against the memory bound at the horizon (the file's
    /// `[monte-carlo] samples` on `line`).
    pub(crate) fn check_kept(&self, line: Option<usize>) -> Result<(), ReviewError> {
        check_kept(self.monte_carlo.samples, self.horizon_s, line)
    }
}

/// The keys of `[monte-carlo]`.
const MC_KEYS: [&str; 4] = ["samples", "seed", "rtol", "target_yield"];

impl MonteCarlo {
    /// Reads `[monte-carlo]`.
    pub(crate) fn parse(table: &toml::Table, lines: &Lines) -> Result<MonteCarlo, ReviewError> {
        let mut mc = MonteCarlo::default();
        for (key, value) in table {
            let line = lines.key(Some("monte-carlo"), key);
            if key == "rtol" {
                let r = expect_number(key.clone(), value, line)?;
                if !(1e-13..=MAX_SAMPLE_RTOL).contains(&r) {
                    return Err(ReviewError::OutOfRange {
                        key: "rtol".into(),
                        value: r.to_string(),
                        allowed: format!("1e-13 to {MAX_SAMPLE_RTOL:e}"),
                        line,
                    });
                }
                mc.rtol = r;
                continue;
            }
            if key == "target_yield" {
                let y = expect_number(key.clone(), value, line)?;
                // below 50% a "pass" would claim little; at 1 no finite sample shows it
                if !(0.5..1.0).contains(&y) {
                    return Err(ReviewError::OutOfRange {
                        key: "target_yield".into(),
                        value: y.to_string(),
                        allowed: "0.5 to 1, 1 excluded (a fraction: 0.9973 for 99.73%)".into(),
                        line,
                    });
                }
                mc.target_yield = y;
                continue;
            }
            let toml::Value::Integer(i) = value else {
                if !MC_KEYS.contains(&key.as_str()) {
                    return Err(unknown_mc_key(key, line));
                }
                return Err(ReviewError::WrongType {
                    key: key.clone(),
                    expected: "a whole number",
                    found: value.type_str(),
                    line,
                });
            };
            match key.as_str() {
                "samples" => {
                    mc.samples = usize::try_from(*i)
                        .ok()
                        .filter(|n| (2..=MAX_SAMPLES).contains(n))
                        .ok_or_else(|| samples_out_of_range(i.to_string(), line))?;
                }
                "seed" => {
                    mc.seed = u64::try_from(*i).map_err(|_| ReviewError::OutOfRange {
                        key: "seed".into(),
                        value: i.to_string(),
                        allowed: "[0, 2^63)".into(),
                        line,
                    })?;
                }
                _ => return Err(unknown_mc_key(key, line)),
            }
        }
        Ok(mc)
    }
}

/// The bytes the Monte Carlo of one condition may keep (4 GiB): φ2 of every sample on
/// the output grid, for its per-time statistics, and its metrics ([`run`]).
pub const KEPT_BYTES: usize = 4 << 30;

/// Output times of a response over `horizon_s` at 1 ms.
fn kept_points(horizon_s: f64) -> usize {
    (horizon_s / Condition::OUTPUT_DT).ceil() as usize + 1
}

/// The bytes [`run`] keeps of one sample at horizon `horizon_s`: its φ2 on the output
/// grid and its metrics.
fn kept_bytes_per_sample(horizon_s: f64) -> usize {
    8 * (kept_points(horizon_s) + Metric::COUNT)
}

fn check_kept(samples: usize, horizon_s: f64, line: Option<usize>) -> Result<(), ReviewError> {
    let most = Spread::max_samples(horizon_s);
    if samples > most {
        return Err(ReviewError::OutOfRange {
            key: "samples".into(),
            value: samples.to_string(),
            allowed: format!(
                "2 to {most} at a horizon of {horizon_s} s: every sample's φ2 is kept at {} \
                 output times, {} GiB at most",
                kept_points(horizon_s),
                KEPT_BYTES >> 30
            ),
            line,
        });
    }
    Ok(())
}

fn samples_out_of_range(value: String, line: Option<usize>) -> ReviewError {
    ReviewError::OutOfRange {
        key: "samples".into(),
        value,
        allowed: format!("2 to {MAX_SAMPLES}"),
        line,
    }
}

fn unknown_mc_key(key: &str, line: Option<usize>) -> ReviewError {
    ReviewError::UnknownKey {
        key: key.to_string(),
        section: "[monte-carlo]".into(),
        line,
        suggestion: closest_key(key, MC_KEYS.into_iter()),
    }
}

/// The longest horizon a review may ask for (s): its grid, bands and every sample's φ2 are
/// kept at 1 ms.
pub const MAX_HORIZON_S: f64 = 10.0;

fn horizon(h: f64, line: Option<usize>) -> Result<f64, ReviewError> {
    if (0.01..=MAX_HORIZON_S).contains(&h) {
        Ok(h)
    } else {
        Err(ReviewError::OutOfRange {
            key: "horizon_s".into(),
            value: h.to_string(),
            allowed: format!("0.01 to {MAX_HORIZON_S} s"),
            line,
        })
    }
}

/// Samples solved together on one step sequence.
pub const LANES: usize = 8;

/// Room for a sample's step points before they grow: a sample of the example review takes
/// about 1,200 DOP853 steps over 0.3 s at rtol 1e-7.
const STEPS_EXPECTED: usize = 2048;

/// How a batch of samples is laid out and its right-hand side computed. Both give every
/// sample bitwise the same result: the same step sequence, and in each sample the same
/// operations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Batching {
    /// In lanes: state i of sample k is component i·[`LANES`] + k, and eq. (19) runs on
    /// [`Lanes`], each operation over the batch as vectors.
    #[default]
    Lanes,
    /// Sample after sample: sample k's state is components 6k..6k+6, and each sample's
    /// right-hand side runs in turn (the first batched code: the benchmarks' baseline,
    /// and what a batch falls back to where its samples differ in a constant the lanes
    /// share).
    SampleMajor,
}

/// Several samples' models as one system, sample after sample: sample k's state is
/// components 6k..6k+6.
struct SampleMajor<'a> {
    models: Vec<&'a Model>,
    /// Where each sample's accepted steps are kept, if they are.
    steps: Option<StepLog>,
}

impl<'a> SampleMajor<'a> {
    fn new(models: &[&'a Model], keep_steps: bool) -> Self {
        let steps = keep_steps.then(|| StepLog::new(N_STATES * models.len(), STEPS_EXPECTED));
        Self {
            models: models.to_vec(),
            steps,
        }
    }
}

impl OdeSystem for SampleMajor<'_> {
    fn dim(&self) -> usize {
        N_STATES * self.models.len()
    }

    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        for ((m, y), dy) in self
            .models
            .iter()
            .zip(y.chunks_exact(N_STATES))
            .zip(dy.chunks_exact_mut(N_STATES))
        {
            OdeSystem::rhs(*m, t, y, dy);
        }
    }

    fn scale(&self) -> Vec<f64> {
        self.models
            .iter()
            .flat_map(|m| OdeSystem::scale(*m))
            .collect()
    }

    fn error_groups(&self) -> usize {
        self.models.len()
    }

    fn check_state(&self, t: f64, y: &[f64]) -> Result<(), SolveError> {
        for (m, y) in self.models.iter().zip(y.chunks_exact(N_STATES)) {
            OdeSystem::check_state(*m, t, y)?;
        }
        Ok(())
    }

    fn step_accepted(&self, ends: StepEnds<'_>) {
        if let Some(log) = &self.steps {
            log.record(ends);
        }
    }

    fn implicit(&self) -> Option<&dyn ImplicitSystem> {
        Some(self)
    }
}

/// Block diagonal: each sample's own ∂f/∂y (so one sample alone is solved as its model is).
impl ImplicitSystem for SampleMajor<'_> {
    fn jacobian_pattern(&self) -> Vec<(usize, usize)> {
        (0..self.models.len())
            .flat_map(|k| {
                let at = k * N_STATES;
                JACOBIAN_PATTERN.iter().map(move |&(r, c)| (at + r, at + c))
            })
            .collect()
    }

    fn jacobian(&self, t: f64, y: &[f64], values: &mut [f64]) {
        let per = JACOBIAN_PATTERN.len();
        for ((m, y), v) in self
            .models
            .iter()
            .zip(y.chunks_exact(N_STATES))
            .zip(values.chunks_exact_mut(per))
        {
            ImplicitSystem::jacobian(*m, t, y, v);
        }
    }
}

/// [`LANES`] samples' models as one system in lanes: state i of sample k is component
/// i·LANES + k, and the right-hand side is eq. (19) on [`Lanes`]. A batch of fewer
/// samples repeats its first in the lanes left over: a copy's errors equal its original's,
/// so the largest (the step's) is the same and the others' results are unchanged.
struct InLanes<'a> {
    models: [&'a Model; LANES],
    coefficients: Coefficients<Lanes<LANES>>,
    /// The inputs, where they are constant ([`Condition::constant_inputs`]).
    inputs: Option<crate::command::Inputs>,
    /// Where each sample's accepted steps are kept, if they are.
    steps: Option<StepLog>,
}

impl<'a> InLanes<'a> {
    /// The batch of `models`, or `None` if there are none or more than [`LANES`], or they
    /// differ in what the lanes share: the condition (the inputs), the orifice law and the
    /// constants outside the active coordinates.
    fn new(models: &[&'a Model], keep_steps: bool) -> Option<Self> {
        let first = *models.first()?;
        let c = first.coefficients();
        let shared = |m: &&Model| {
            let d = m.coefficients();
            m.condition() == first.condition()
                && (d.law, d.c_ep, d.v_g1, d.v_g2, d.delta_tr)
                    == (c.law, c.c_ep, c.v_g1, c.v_g2, c.delta_tr)
        };
        if models.len() > LANES || !models.iter().all(shared) {
            return None;
        }
        let models: [&Model; LANES] = std::array::from_fn(|k| *models.get(k).unwrap_or(&first));
        let active = models.map(|m| m.coefficients().active());
        let lanes = std::array::from_fn(|j| Lanes(std::array::from_fn(|k| active[k][j])));
        Some(Self {
            models,
            coefficients: c.with_active(&lanes),
            inputs: first.condition().constant_inputs(),
            steps: keep_steps.then(|| StepLog::new(N_STATES * LANES, STEPS_EXPECTED)),
        })
    }

    /// The inputs at t where they change (a moving command or load), out of line: with the
    /// call inlined, the right-hand side stored its six lanes to the stack at every
    /// evaluation, also where the inputs are constant.
    #[cold]
    #[inline(never)]
    fn inputs_at(&self, t: f64) -> crate::command::Inputs {
        self.models[0].inputs(t)
    }
}

impl OdeSystem for InLanes<'_> {
    fn dim(&self) -> usize {
        N_STATES * LANES
    }

    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        // the state and its rate as arrays of the batch's size: the lanes are read and
        // written in place, with no bounds to check and no copy through the stack
        let (Some((y, _)), Some((dy, _))) = (
            y.split_first_chunk::<{ N_STATES * LANES }>(),
            dy.split_first_chunk_mut::<{ N_STATES * LANES }>(),
        ) else {
            dy.fill(f64::NAN);
            return;
        };
        let x: [Lanes<LANES>; N_STATES] =
            std::array::from_fn(|i| Lanes(std::array::from_fn(|k| y[i * LANES + k])));
        let inputs = match self.inputs {
            Some(inputs) => inputs,
            None => self.inputs_at(t),
        };
        let f = self.coefficients.rhs(inputs, &x);
        for (i, f) in f.iter().enumerate() {
            dy[i * LANES..(i + 1) * LANES].copy_from_slice(&f.0);
        }
    }

    fn scale(&self) -> Vec<f64> {
        let scales = self.models.map(|m| state_scale(m.coefficients().p_s));
        (0..N_STATES)
            .flat_map(|i| scales.iter().map(move |s| s[i]))
            .collect()
    }

    fn error_groups(&self) -> usize {
        LANES
    }

    fn interleaved_error_groups(&self) -> bool {
        true
    }

    fn check_state(&self, t: f64, y: &[f64]) -> Result<(), SolveError> {
        for (m, phi2) in self.models.iter().zip(y) {
            check_stroke(m.coefficients(), t, *phi2)?;
        }
        Ok(())
    }

    fn step_accepted(&self, ends: StepEnds<'_>) {
        if let Some(log) = &self.steps {
            log.record(ends);
        }
    }
}

/// Where each of `n` samples' six states are in a batch's: sample k's component i at
/// `k·apart + i·stride`.
fn places(n: usize, (apart, stride): (usize, usize)) -> Vec<Place> {
    (0..n)
        .map(|k| Place {
            first: k * apart,
            stride,
        })
        .collect()
}

/// One sample's solve: its states at the output times and, if they were kept, its batch's
/// step points (module `solver::step_log`) and its place in them.
#[derive(Debug, Clone)]
pub(crate) struct Solved {
    pub(crate) outputs: Solution,
    pub(crate) steps: Option<(Rc<StepPoints>, Place)>,
}

/// Each of `models`' own solution on `grid` (and the step points if `keep_steps`): out of
/// one solve on one step sequence, laid out as `batching` says, or solved alone where that
/// fails. The first step is the one the samples get sample after sample (the estimate's
/// RMS runs over all components, so its bits depend on their order), so both layouts take
/// the same steps.
pub(crate) fn solve_batch(
    models: &[&Model],
    grid: &[f64],
    (method, options): (Method, &SolveOptions),
    batching: Batching,
    keep_steps: bool,
) -> Vec<Result<Solved, SolveError>> {
    let sample_major = SampleMajor::new(models, keep_steps);
    let y0: Vec<f64> = models.iter().flat_map(|m| m.initial_state()).collect();
    let in_lanes = match batching {
        Batching::Lanes => InLanes::new(models, keep_steps),
        Batching::SampleMajor => None,
    };
    let solved = match &in_lanes {
        Some(batch) => {
            let x0 = batch.models.map(|m| m.initial_state());
            let in_lanes: Vec<f64> = (0..N_STATES)
                .flat_map(|i| x0.iter().map(move |x| x[i]))
                .collect();
            let first_step = options
                .initial_step
                .or_else(|| first_step(&sample_major, method, options, grid[0], &y0));
            let options = SolveOptions {
                initial_step: first_step,
                ..options.clone()
            };
            // sample k's state i at i·LANES + k
            let places = places(models.len(), (1, LANES));
            let parts = (&places[..], N_STATES);
            solve_explicit_split(batch, &in_lanes, grid, (method, &options), parts)
                .map(|own| with_steps(own, batch.steps.as_ref(), &places))
        }
        // sample k's state i at 6k + i
        None => {
            let places = places(models.len(), (N_STATES, 1));
            let parts = (&places[..], N_STATES);
            solve_explicit_split(&sample_major, &y0, grid, (method, options), parts)
                .map(|own| with_steps(own, sample_major.steps.as_ref(), &places))
        }
    };
    match solved {
        Ok(own) => own.into_iter().map(Ok).collect(),
        Err(_) => models
            .iter()
            .map(|m| solve_alone(m, grid, (method, options), keep_steps))
            .collect(),
    }
}

/// The parts' solutions, each with the step points `log` kept (if it did) and its place.
fn with_steps(outputs: Vec<Solution>, log: Option<&StepLog>, places: &[Place]) -> Vec<Solved> {
    let points = log.map(|log| Rc::new(log.take()));
    outputs
        .into_iter()
        .zip(places)
        .map(|(outputs, &place)| Solved {
            outputs,
            steps: points.clone().map(|p| (p, place)),
        })
        .collect()
}

/// One model solved alone: as a Monte Carlo sample ([`solve_sample`]) if `keep_steps`,
/// else as itself.
fn solve_alone(
    model: &Model,
    grid: &[f64],
    (method, options): (Method, &SolveOptions),
    keep_steps: bool,
) -> Result<Solved, SolveError> {
    if !keep_steps {
        let outputs = solve(model, &model.initial_state(), grid, method, options)?;
        return Ok(Solved {
            outputs,
            steps: None,
        });
    }
    let (outputs, points) = solve_sample(model, grid, method, options)?;
    let steps = Some((Rc::new(points), Place::WHOLE));
    Ok(Solved { outputs, steps })
}

/// `model` solved alone as a Monte Carlo sample is, a batch of one (any method: the batch
/// supplies its Jacobian): its states at `t_out` and at its accepted steps, which its
/// metrics are read from ([`crate::metrics::metrics_on_steps`]).
pub fn solve_sample(
    model: &Model,
    t_out: &[f64],
    method: Method,
    options: &SolveOptions,
) -> Result<(Solution, StepPoints), SolveError> {
    let system = SampleMajor::new(&[model], true);
    let outputs = solve(&system, &model.initial_state(), t_out, method, options)?;
    let steps = system.steps.as_ref().map(StepLog::take).unwrap_or_default();
    Ok((outputs, steps))
}

/// SplitMix64's output function (Steele, Lea & Flood 2014).
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A uniform in (0, 1) for (seed, sample, stream), 53 random bits.
pub fn uniform(seed: u64, sample: u64, stream: u64) -> f64 {
    let golden = 0x9e37_79b9_7f4a_7c15_u64;
    let h = mix(mix(mix(seed.wrapping_add(golden)) ^ sample.wrapping_mul(golden)) ^ stream);
    ((h >> 11) as f64 + 0.5) / (1u64 << 53) as f64
}

/// The parameters of sample `index`: the calibrated block at α̂ exp(L z) (z from the
/// streams past the tolerances', [`crate::calibrated`]), then each toleranced parameter
/// offset within its band.
pub fn draw(params: &Params, spread: &Spread, index: u64) -> Params {
    let seed = spread.monte_carlo.seed;
    let mut p = spread.nominal(params);
    if let Some(c) = &spread.calibration {
        let z: Vec<f64> = (0..c.dim())
            .map(|k| {
                let stream = (2 * (N_PARAMS + k)) as u64;
                let (u, v) = (
                    uniform(seed, index, stream),
                    uniform(seed, index, stream + 1),
                );
                (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
            })
            .collect();
        c.set_at(&mut p, &z);
    }
    for id in ParamId::ALL {
        let Some(tol) = spread.tolerances.get(id) else {
            continue;
        };
        let stream = 2 * id.index() as u64;
        let u = uniform(seed, index, stream);
        // a normal deviate by Box–Muller on u and a second uniform
        let offset = tol.offset(u, |u| {
            let v = uniform(seed, index, stream + 1);
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        });
        p.set_unchecked(id, p.get(id) + offset);
    }
    p
}

/// φ2 on the condition's grid and the metrics of one solved sample, or why it failed.
pub(crate) type SampleResult = Result<(Vec<f64>, [f64; Metric::COUNT]), String>;

/// The responses of the Monte Carlo samples of one condition.
#[derive(Debug, Clone, PartialEq)]
pub struct Samples {
    /// The output times φ2 is kept at (the condition's grid).
    pub t: Vec<f64>,
    /// φ2 of each solved sample on `t` (rad), in sample order.
    pub phi2: Vec<Vec<f64>>,
    /// The metrics of each solved sample, in [`Metric::ALL`]'s order (NaN where a metric
    /// does not exist, e.g. never reaching 90%).
    pub metrics: Vec<[f64; Metric::COUNT]>,
    /// Samples that could not be solved: index and why (a drawn value outside the
    /// physical range, a failed integration).
    pub failed: Vec<(usize, String)>,
}

/// Draws and solves `spread.monte_carlo.samples` samples of `params` under `condition`
/// on all of rayon's threads, calling `on_sample` as each finishes (for a progress bar).
pub fn run(
    params: &Params,
    spread: &Spread,
    condition: &Condition,
    law: OrificeLaw,
    solver: (Method, &SolveOptions),
    on_sample: &(dyn Fn() + Sync),
) -> Samples {
    let all = 0..spread.monte_carlo.samples;
    run_range(params, spread, condition, law, solver, all, on_sample)
}

/// [`run`] of the samples `range` only (a shard's, [`Shard::batches`]): `failed` holds
/// their indices in the whole run.
pub fn run_range(
    params: &Params,
    spread: &Spread,
    condition: &Condition,
    law: OrificeLaw,
    solver: (Method, &SolveOptions),
    range: Range<usize>,
    on_sample: &(dyn Fn() + Sync),
) -> Samples {
    let draw_sample = |s: usize| draw(params, spread, s as u64);
    let first = range.start;
    let batching = spread.monte_carlo.batching;
    let results = solve_samples(
        range,
        &draw_sample,
        condition,
        law,
        solver,
        batching,
        on_sample,
    );
    let mut samples = Samples {
        t: condition.output_times(),
        phi2: Vec::with_capacity(results.len()),
        metrics: Vec::with_capacity(results.len()),
        failed: Vec::new(),
    };
    for (s, r) in results.into_iter().enumerate() {
        match r {
            Ok((phi, m)) => {
                samples.phi2.push(phi);
                samples.metrics.push(m);
            }
            Err(e) => samples.failed.push((first + s, e)),
        }
    }
    samples
}

/// Solves the parameter sets `draw(s)` for s in `samples` under `condition` on all of
/// rayon's threads, [`LANES`] at a time from `samples.start` (the last batch filled with
/// `draw(s)` for s past the end, solved and dropped), and returns φ2 on the condition's
/// output times and the metrics of each, in order. A sample's result depends on its batch,
/// so the same batches give bitwise the same results: slices of a run that start at
/// multiples of [`LANES`] reproduce it, and so does either [`Batching`].
pub(crate) fn solve_samples(
    samples: std::ops::Range<usize>,
    draw: &(dyn Fn(usize) -> Params + Sync),
    condition: &Condition,
    law: OrificeLaw,
    (method, options): (Method, &SolveOptions),
    batching: Batching,
    on_sample: &(dyn Fn() + Sync),
) -> Vec<SampleResult> {
    let t = condition.output_times();
    // solved from the first output time to the last only: φ2 between them is read off the
    // step points, so no step pays DOP853's three dense-output stages
    let span = [t[0], t[t.len() - 1]];
    let (start, n) = (samples.start, samples.len());
    (0..n.div_ceil(LANES))
        .into_par_iter()
        .flat_map_iter(|b| {
            let first = start + b * LANES;
            let models: Vec<Result<Model, String>> = (first..first + LANES)
                .map(|s| Model::new(&draw(s), condition, law).map_err(|e| e.to_string()))
                .collect();
            let valid: Vec<&Model> = models.iter().filter_map(|m| m.as_ref().ok()).collect();
            let solved = solve_batch(&valid, &span, (method, options), batching, true);
            // the batch's log, to hand its buffers on once every sample is read
            let log = solved
                .iter()
                .find_map(|s| Some(Rc::clone(&s.as_ref().ok()?.steps.as_ref()?.0)));
            let mut solved = solved.into_iter();
            let results: Vec<SampleResult> = models
                .iter()
                .map(|m| {
                    let model = m.as_ref().map_err(Clone::clone)?;
                    let sol = solved
                        .next()
                        .ok_or("a sample without a solve")?
                        .map_err(|e| e.to_string())?;
                    let (points, place) = sol.steps.ok_or("a sample without its steps")?;
                    let readings = metrics_in_place(model, condition, &points, place);
                    Ok((
                        phi2_in_place(model, &points, place, &t),
                        std::array::from_fn(|i| readings[i].value),
                    ))
                })
                .collect();
            if let Some(points) = log.and_then(Rc::into_inner) {
                recycle(points);
            }
            // the batch's samples past the last are dropped
            let keep = n.saturating_sub(b * LANES).min(LANES);
            for _ in 0..keep {
                on_sample();
            }
            results.into_iter().take(keep)
        })
        .collect()
}
