//! Global sensitivity over time: variance-based (Sobol) indices and derivative-based
//! measures (DGSM) of φ2 at every output time and of every review metric, over the review
//! file's tolerance box.
//!
//! The local picture of the paper and of [`crate::review`] is a derivative at the nominal
//! design: to first order a parameter's share of the variance of an output y is
//! (∂y/∂α_i σ_i)² / Σ_j (∂y/∂α_j σ_j)². Over a wide box that need not hold. The Sobol
//! indices (module [`sobol`]: S_i the share of V\[y\] that α_i explains alone, S_T,i the
//! share it takes part in, interactions included) say whether it does: where the response
//! is linear in the parameters S_i = S_T,i = share_i and Σ S_i = 1; S_T,i − S_i is the
//! part of α_i's effect that depends on the others. A group of parameters that enter the
//! model only together (K_d K_axv K_p; a helical pair's S_i, Ψ_i, d_i) has its own closed
//! index. The DGSM (module [`dgsm`]) ν_i(t) = E[(∂φ2/∂α_i)²] comes from the exact
//! first-order sensitivities at quasi-random points, and bounds S_T,i.
//!
//! **A calibrated block** (a review with `[calibration]`, [`crate::calibrated`]): its
//! parameters are correlated, α_b = α̂_b exp((L z)_b) with C = L Lᵀ the fit's covariance
//! of ln α, so they cannot be inputs drawn independently. Their whitened coordinates z
//! (B of them, standard normal, z = Φ⁻¹(u)) are: the design takes them as B more
//! inputs that enter only as one group ([`Design::individual`] counts the toleranced
//! inputs before them), so the Saltelli matrices A_B^i exist for each toleranced input and
//! one for the block. A tolerance on a calibrated parameter stays an individual input, its
//! unit-to-unit offset x_b added on top and independent of z. Because z is independent
//! of the toleranced inputs, the block's closed index S_cal = V\[E\[y | z\]\] / V\[y\] and
//! its total index are well defined (Jacques, Lavergne & Devictor 2006, "Sensitivity
//! analysis in presence of model uncertainty and correlated inputs", RESS 91: indices of
//! groups of correlated inputs independent of one another; the estimators of [`sobol`]
//! unchanged with the block as one factor), and {toleranced inputs, block} is a partition of the inputs: Σ S1 ≤ 1 ≤
//! Σ S_T over it ([`GlobalResult::partition`]). Its local counterpart is the block's
//! first-order share gᵀ D C D g / gᵀ Σ g (D = diag α̂), |∂y/∂z|² in the whitened
//! coordinates. The DGSM stays over the toleranced inputs (at points that draw the block
//! too): the Poincaré bound of S_T,i holds for an input independent of the rest, and the
//! block has no bound of its own.
//!
//! **One run, several machines.** Every row of the Saltelli design and every DGSM point
//! is defined by (seed, index) alone ([`sequence`]), and the rows are solved
//! [`LANES`](crate::sampling::LANES) at a time from fixed boundaries, so a run can be
//! split into shards ([`Shard`], module [`crate::shard`]): each
//! computes a slice of the rows into a [`Raw`] file, and [`Raw::merge`] joins them into
//! exactly (bitwise) the single run's raw outputs, from which [`analyse`] computes the
//! indices.

pub mod csv;
pub mod dgsm;
mod raw;
pub mod sequence;
pub mod settings;
pub mod sobol;

use std::ops::Range;

use rayon::prelude::*;

pub use raw::Raw;
pub use settings::GlobalSettings;

use crate::condition::Condition;
use crate::error::{Error, ReviewError};
use crate::metrics::{Metric, metric_sensitivities};
use crate::model::{Model, OrificeLaw};
use crate::params::{ParamId, Params};
use crate::sampling::{Spread, solve_samples};
use crate::sensitivity::{SensitivityOptions, first_order};
pub use crate::shard::Shard;
use crate::shard::fingerprint_of;
use crate::stats::{normal_quantile, variance_parts};
use sequence::ScrambledSobol;
use sobol::{Design, Estimates, Index};

/// A factor of the analysis: one toleranced parameter, a group, or the calibrated block.
#[derive(Debug, Clone, PartialEq)]
pub struct Factor {
    /// The parameters, one for a single factor.
    pub members: Vec<ParamId>,
    /// Whether this is the calibrated block: its members' joint uncertainty from the fit
    /// (drawn through its whitened coordinates), not their tolerances.
    pub calibrated: bool,
}

impl Factor {
    /// The prefix of the calibrated block's name.
    pub const CALIBRATED: &'static str = "calibrated:";

    /// The parameter's key, or the members' keys joined by `+`; the calibrated block's
    /// after `calibrated:` (`calibrated:beta_e+C_ip`).
    pub fn name(&self) -> String {
        let keys = self
            .members
            .iter()
            .map(|p| p.info().key)
            .collect::<Vec<_>>()
            .join("+");
        if self.calibrated {
            format!("{}{keys}", Self::CALIBRATED)
        } else {
            keys
        }
    }
}

/// What a global analysis of one condition is run on.
#[derive(Debug, Clone, Copy)]
pub struct Plan<'a> {
    /// The design.
    pub params: &'a Params,
    /// Its tolerances, the Monte Carlo settings (the rows' rtol) and the horizon.
    pub spread: &'a Spread,
    /// The `[global]` settings.
    pub settings: &'a GlobalSettings,
    /// Table 2's condition, 1-9.
    pub condition: usize,
    /// The orifice law.
    pub law: OrificeLaw,
    /// The method and tolerances of the DGSM's sensitivity solves and of the nominal
    /// shares; the Sobol rows are solved at the review's sample rtol.
    pub options: &'a SensitivityOptions,
}

/// The DGSM points are a second sequence, independent of the Saltelli design's.
const DGSM_SEED: u64 = 0xd65d_0001;

impl Plan<'_> {
    /// The toleranced parameters (the individual inputs, those of the DGSM), in Table 1's
    /// order.
    pub fn inputs(&self) -> Vec<ParamId> {
        self.spread.toleranced()
    }

    /// The calibrated block's whitened coordinates, 0 without a calibration.
    fn block_dim(&self) -> usize {
        self.spread.calibration.as_ref().map_or(0, |c| c.dim())
    }

    /// The Saltelli design: the toleranced inputs each a factor, the user's groups, and
    /// the calibrated block's B whitened coordinates (inputs after the toleranced ones) as
    /// one more group (module docs).
    pub fn design(&self) -> Design {
        let inputs = self.inputs();
        let k = inputs.len();
        let b = self.block_dim();
        let mut groups: Vec<Vec<usize>> = self
            .settings
            .groups
            .iter()
            .map(|g| {
                g.iter()
                    .map(|p| {
                        inputs
                            .iter()
                            .position(|q| q == p)
                            .expect("a toleranced member")
                    })
                    .collect()
            })
            .collect();
        if b > 0 {
            groups.push((k..k + b).collect());
        }
        Design {
            inputs: k + b,
            individual: k,
            groups,
            base: self.settings.samples,
        }
    }

    /// The factors: the inputs, then the groups, then the calibrated block.
    pub fn factors(&self) -> Vec<Factor> {
        let factor = |members: Vec<ParamId>| Factor {
            members,
            calibrated: false,
        };
        self.inputs()
            .into_iter()
            .map(|p| factor(vec![p]))
            .chain(self.settings.groups.iter().cloned().map(factor))
            .chain(self.spread.calibration.iter().map(|c| Factor {
                members: c.params.clone(),
                calibrated: true,
            }))
            .collect()
    }

    /// The parameters at unit-cube point `u` (the toleranced inputs' coordinates, then
    /// the block's): the block at α̂ exp(L z) with z = Φ⁻¹(u) (as [`crate::sampling::draw`]
    /// sets it), then each tolerance's offset on top, uniform bands mapped linearly and
    /// normal ones through Φ⁻¹.
    pub fn params_at(&self, u: &[f64]) -> Params {
        let mut p = self.spread.nominal(self.params);
        let inputs = self.inputs();
        if let Some(c) = &self.spread.calibration {
            let z: Vec<f64> = u[inputs.len()..]
                .iter()
                .map(|&u| normal_quantile(u))
                .collect();
            c.set_at(&mut p, &z);
        }
        for (id, &u) in inputs.iter().zip(u) {
            let tol = self.spread.tolerances[id.index()]
                .as_ref()
                .expect("an input has a tolerance");
            let offset = tol.offset(u, normal_quantile);
            p.set_unchecked(*id, p.get(*id) + offset);
        }
        p
    }

    /// The parameters of design row `row` (rows past the last repeat the last: they only
    /// fill the last batch).
    pub fn row_params(&self, design: &Design, row: usize) -> Params {
        let seq = ScrambledSobol::new(self.settings.seed);
        self.params_at(&design.point(&seq, row.min(design.rows() - 1)))
    }

    /// The parameters of DGSM point `d`.
    pub fn dgsm_params(&self, d: usize) -> Params {
        let seq = ScrambledSobol::new(self.settings.seed ^ DGSM_SEED);
        let u: Vec<f64> = (0..self.inputs().len() + self.block_dim())
            .map(|i| seq.coordinate(d, i))
            .collect();
        self.params_at(&u)
    }

    /// A fingerprint of everything the raw outputs depend on, so that shards of different
    /// runs are never merged.
    pub fn fingerprint(&self) -> u64 {
        let mut text = format!(
            "{}|{:?}|{:?}|{:?}|{}|{:?}|{:?}|{:?}|{:?}|{}",
            crate::VERSION,
            self.params,
            self.spread.tolerances,
            self.settings,
            self.spread.monte_carlo.rtol,
            self.condition,
            self.law,
            self.options.method,
            self.options.solve,
            self.spread.horizon_s,
        );
        // (a run without a calibration keeps the fingerprint it always had)
        if let Some(c) = &self.spread.calibration {
            text += &format!("|{:?}|{:?}|{:?}", c.params, c.estimate, c.covariance);
        }
        fingerprint_of(&text)
    }

    /// Computes shard `shard` of this plan's raw outputs: its slice of the Saltelli rows
    /// (φ2 on the output times and the metrics of each), its slice of the DGSM points
    /// (∂φ2/∂α_i at the output times), and the nominal first-order shares. `on_solve` is
    /// called as each row or point finishes.
    pub fn compute(&self, shard: Shard, on_solve: &(dyn Fn() + Sync)) -> Result<Raw, Error> {
        let condition = self.spread.condition(self.condition)?;
        let inputs = self.inputs();
        if inputs.is_empty() {
            return Err(Error::ReviewFile {
                path: "the review".into(),
                source: ReviewError::Missing {
                    key: "[tolerances]".into(),
                    what: "at least one toleranced parameter for a global analysis",
                    line: None,
                },
            });
        }
        if let Some(p) = self
            .settings
            .groups
            .iter()
            .flatten()
            .find(|p| !inputs.contains(p))
        {
            return Err(Error::ReviewFile {
                path: "the review".into(),
                source: ReviewError::OutOfRange {
                    key: "global.groups".into(),
                    value: format!("\"{}\"", p.info().key),
                    allowed: "parameters with a tolerance in [tolerances] only".into(),
                    line: None,
                },
            });
        }
        let design = self.design();
        let t = condition.output_times();
        let columns = t.len() + Metric::COUNT;
        // the rows in batches of LANES from 0: a shard is a run of whole batches
        let batches = self.rows_part(&design, shard);
        let draw = |r: usize| self.row_params(&design, r);
        let solve = self.spread.monte_carlo.sample_solve(&self.options.solve);
        let results = solve_samples(
            batches.clone(),
            &draw,
            &condition,
            self.law,
            (self.options.method, &solve),
            self.spread.monte_carlo.batching,
            on_solve,
        );
        let mut values = Vec::with_capacity(batches.len() * columns);
        let mut failed = 0;
        for r in results {
            match r {
                Ok((phi, m)) => {
                    values.extend(phi);
                    values.extend(m);
                }
                Err(_) => {
                    failed += 1;
                    values.extend(std::iter::repeat_n(f64::NAN, columns));
                }
            }
        }
        let dgsm = shard.part(self.settings.dgsm_samples);
        let gradients: Vec<Vec<f64>> = dgsm
            .clone()
            .into_par_iter()
            .map(|d| {
                let g = self.dgsm_gradient(d, &condition, &inputs, &t);
                on_solve();
                g
            })
            .collect();
        let dgsm_failed = gradients.iter().filter(|g| g[0].is_nan()).count();
        let (phi2_share, metric_share) = self.nominal_shares(&condition, &t)?;
        Ok(Raw {
            condition: self.condition,
            fingerprint: self.fingerprint(),
            t,
            design,
            factors: self.factors().iter().map(Factor::name).collect(),
            rows: batches,
            values,
            failed,
            dgsm_points: self.settings.dgsm_samples,
            dgsm_rows: dgsm,
            gradients: gradients.concat(),
            dgsm_failed,
            resamples: self.settings.resamples,
            seed: self.settings.seed,
            poincare: self.poincare(),
            phi2_share,
            metric_share,
        })
    }

    /// The rows of shard `shard`: whole batches of [`LANES`](crate::sampling::LANES).
    fn rows_part(&self, design: &Design, shard: Shard) -> Range<usize> {
        shard.batches(design.rows())
    }

    /// ∂φ2/∂α_i (SI units) at the output times for DGSM point `d`, `[time × input]`; NaN
    /// where the point cannot be solved.
    fn dgsm_gradient(
        &self,
        d: usize,
        condition: &Condition,
        inputs: &[ParamId],
        t: &[f64],
    ) -> Vec<f64> {
        let solved = Model::new(&self.dgsm_params(d), condition, self.law)
            .and_then(|m| first_order(&m, inputs, t, self.options).map_err(Error::from));
        match solved {
            Ok(s) => (0..t.len())
                .flat_map(|k| s.lambda.iter().map(move |l| l[k][0]))
                .collect(),
            Err(_) => vec![f64::NAN; t.len() * inputs.len()],
        }
    }

    /// The Poincaré constant of each input (SI units squared).
    fn poincare(&self) -> Vec<f64> {
        let sigma = self.spread.sigma_si();
        self.inputs()
            .iter()
            .map(|p| {
                let tol = self.spread.tolerances[p.index()]
                    .as_ref()
                    .expect("toleranced");
                dgsm::poincare_constant(tol, sigma[p.index()])
            })
            .collect()
    }

    /// The first-order shares at the nominal design (module docs), of φ2 at each output
    /// time and of each metric, per factor (a group's is its members' sum; the calibrated
    /// block's is |∂y/∂z|², gᵀ Σ_cal g in the whitened coordinates).
    fn nominal_shares(&self, condition: &Condition, t: &[f64]) -> Result<Shares, Error> {
        let design = self.spread.nominal(self.params);
        let model = Model::new(&design, condition, self.law)?;
        let inputs = self.inputs();
        // derivatives over the toleranced and the calibrated parameters
        let over = self.spread.varied();
        let ms = metric_sensitivities(&model, condition, &over, t, self.options)?;
        let block = self.spread.block(&over, self.params);
        let sigma = self.spread.sigma_si();
        let factors = self.factors();
        let at = |p: &ParamId| over.iter().position(|q| q == p).expect("varied");
        let shares = |grad: &dyn Fn(usize) -> f64| {
            let parts = variance_parts(
                inputs.iter().map(|p| grad(at(p))),
                inputs.iter().map(|p| sigma[p.index()]),
            );
            let calibrated: f64 = block
                .as_ref()
                .map_or(0.0, |b| b.gradient(grad).iter().map(|g| g * g).sum());
            let total: f64 = parts.iter().sum::<f64>() + calibrated;
            factors
                .iter()
                .map(|f| {
                    if f.calibrated {
                        return calibrated / total;
                    }
                    f.members
                        .iter()
                        .map(|m| parts[inputs.iter().position(|q| q == m).expect("input")])
                        .sum::<f64>()
                        / total
                })
                .collect::<Vec<f64>>()
        };
        let phi2 = t
            .iter()
            .map(|&tk| {
                let k = ms.index_of(tk);
                shares(&|j| ms.sensitivities.lambda[j][k][0])
            })
            .collect();
        let metrics = Metric::ALL
            .iter()
            .map(|m| shares(&|j| ms.gradient[m.index()][j]))
            .collect();
        Ok((phi2, metrics))
    }
}

/// Nominal first-order shares: of φ2, `[time][factor]`, and of the metrics,
/// `[metric][factor]`.
type Shares = (Vec<Vec<f64>>, Vec<Vec<f64>>);

/// The global sensitivity of one condition.
#[derive(Debug, Clone, PartialEq)]
pub struct GlobalResult {
    /// Table 2's condition.
    pub condition: usize,
    /// Output times of φ2 (s).
    pub t: Vec<f64>,
    /// The factors' names: the inputs' keys, then the groups' (joined by `+`).
    pub factors: Vec<String>,
    /// How many of the factors are inputs (the rest are groups).
    pub inputs: usize,
    /// Base samples N.
    pub base: usize,
    /// Indices of φ2, `phi2[time][factor]`.
    pub phi2: Vec<Vec<Index>>,
    /// V[φ2(t)] (rad²).
    pub phi2_variance: Vec<f64>,
    /// Indices of each metric, `metrics[metric][factor]` in [`Metric::ALL`]'s order.
    pub metrics: Vec<Vec<Index>>,
    /// V of each metric (its unit squared).
    pub metric_variance: Vec<f64>,
    /// Base samples that entered each metric's estimates.
    pub metric_used: Vec<usize>,
    /// The nominal first-order shares of φ2, `phi2_share[time][factor]`.
    pub phi2_share: Vec<Vec<f64>>,
    /// The nominal first-order shares of the metrics, `[metric][factor]`.
    pub metric_share: Vec<Vec<f64>>,
    /// DGSM points.
    pub dgsm_points: usize,
    /// ν_i(t) with intervals, `[time][input]` ((rad per SI unit)²).
    pub dgsm: dgsm::Measures,
    /// The bound C_i ν_i / V on S_T,i, `[time][input]`, and at ν's interval ends.
    pub bound: Vec<Vec<f64>>,
    /// The bound at ν's upper interval end.
    pub bound_hi: Vec<Vec<f64>>,
    /// Rows of the Saltelli design that failed (left out as NaN), and DGSM points.
    pub failed: (usize, usize),
}

impl GlobalResult {
    /// The position of the calibrated block among the factors, if the run had one (the
    /// last factor, named `calibrated:…`).
    pub fn calibrated(&self) -> Option<usize> {
        self.factors
            .iter()
            .position(|f| f.starts_with(Factor::CALIBRATED))
    }

    /// The factors that partition the inputs: the individual ones, then the calibrated
    /// block where there is one (the user's groups overlap them).
    pub fn partition(&self) -> Vec<usize> {
        (0..self.inputs).chain(self.calibrated()).collect()
    }

    /// Σ S1 of φ2 over the individual inputs and the calibrated block (a partition of the
    /// inputs) at output time `k`: 1 where the response is additive, below it by the
    /// interactions' share.
    pub fn phi2_s1_sum(&self, k: usize) -> f64 {
        self.partition().iter().map(|&f| self.phi2[k][f].s1).sum()
    }
}

/// The positions of the `n` factors of `indices` with the largest S_T, largest first
/// (ties in their order).
pub fn leading(indices: &[sobol::Index], n: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..indices.len()).collect();
    order.sort_by(|&a, &b| indices[b].st.total_cmp(&indices[a].st));
    order.truncate(n);
    order
}

/// The indices of a complete [`Raw`] (a whole run, or merged shards).
pub fn analyse(raw: &Raw) -> Result<GlobalResult, Error> {
    raw.check_complete()?;
    let design = &raw.design;
    let nt = raw.t.len();
    let columns = nt + Metric::COUNT;
    let boot = sobol::resamples(raw.seed, design.base, raw.resamples);
    let individual = sobol::estimate(design, &raw.values, columns, &design.input_slots(), &boot);
    let partition_slots = design.partition_slots();
    let grouped = (!design.groups.is_empty())
        .then(|| sobol::estimate(design, &raw.values, columns, &partition_slots, &boot));
    // per column: the inputs' indices, then each group's from the partition problem
    let factor_indices = |c: usize| -> Vec<Index> {
        let mut v = individual.indices[c].clone();
        if let Some(g) = &grouped {
            for gi in 0..design.groups.len() {
                let slot = design.group_slot(gi);
                let pos = partition_slots
                    .iter()
                    .position(|&s| s == slot)
                    .expect("group slot");
                v.push(g.indices[c][pos]);
            }
        }
        v
    };
    let Estimates { variance, used, .. } = &individual;
    let phi2: Vec<Vec<Index>> = (0..nt).map(factor_indices).collect();
    let metrics = (nt..columns).map(factor_indices).collect();
    // DGSM over the points that solved, of the individual inputs
    let k = design.individual;
    let gradients: Vec<Vec<Vec<f64>>> = raw
        .gradients
        .chunks_exact(nt * k)
        .filter(|g| g.iter().all(|v| v.is_finite()))
        .map(|g| g.chunks_exact(k).map(<[f64]>::to_vec).collect())
        .collect();
    let measures = dgsm::measures(&gradients);
    let bound_of = |nu: &Vec<Vec<f64>>| -> Vec<Vec<f64>> {
        (0..nt)
            .map(|c| {
                (0..k)
                    .map(|i| raw.poincare[i] * nu[c][i] / variance[c])
                    .collect()
            })
            .collect()
    };
    Ok(GlobalResult {
        condition: raw.condition,
        t: raw.t.clone(),
        factors: raw.factors.clone(),
        inputs: k,
        base: design.base,
        phi2,
        phi2_variance: variance[..nt].to_vec(),
        metrics,
        metric_variance: variance[nt..].to_vec(),
        metric_used: used[nt..].to_vec(),
        phi2_share: raw.phi2_share.clone(),
        metric_share: raw.metric_share.clone(),
        dgsm_points: gradients.len(),
        bound: bound_of(&measures.nu),
        bound_hi: bound_of(&measures.nu_hi),
        dgsm: measures,
        failed: (raw.failed, raw.dgsm_failed),
    })
}

/// The whole run of `plan` ([`Plan::compute`] of one shard, then [`analyse`]).
pub fn global_condition(plan: &Plan, on_solve: &(dyn Fn() + Sync)) -> Result<GlobalResult, Error> {
    analyse(&plan.compute(Shard::WHOLE, on_solve)?)
}

/// The solves of one condition's run: the design's rows and the DGSM points (the
/// calibrated block, where there is one, is one factor more).
pub fn solves(spread: &Spread, settings: &GlobalSettings) -> usize {
    let k = spread.toleranced().len();
    let block = usize::from(spread.calibration.is_some());
    settings.samples * (k + settings.groups.len() + block + 2) + settings.dgsm_samples
}
