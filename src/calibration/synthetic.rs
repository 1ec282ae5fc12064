//! Synthetic rig data: a known parameter set's response at chosen sample times with
//! Gaussian noise of given σ, a function of the seed, the column and the sample index only
//! ([`crate::sampling::uniform`] through the normal quantile). The tests fit it to recover
//! the known truth; `hhra calibrate --synthesize` writes the example's data with it.

use std::fmt::Write as _;
use std::path::PathBuf;

use crate::calibration::file::{Experiment, Observable, Series};
use crate::condition::Condition;
use crate::error::Error;
use crate::model::{Model, OrificeLaw};
use crate::params::Params;
use crate::sampling::uniform;
use crate::solver::{Method, SolveOptions, solve};
use crate::stats::normal_quantile;

/// The response of `truth` under `condition` at `t` (strictly increasing, from 0), each
/// observable with noise N(0, σ²) drawn from `seed` (σ = 0: exact), as an experiment named
/// `name` whose file σ is `sigma` where `state_sigma` says so.
pub fn synthesize(
    name: &str,
    truth: &Params,
    condition: &Condition,
    t: &[f64],
    columns: &[(Observable, f64)],
    seed: u64,
) -> Result<Experiment, Error> {
    let model = Model::new(truth, condition, OrificeLaw::SignedRoot)?;
    let skip = usize::from(t.first().is_some_and(|&t0| t0 > 0.0));
    let mut times = Vec::with_capacity(t.len() + skip);
    if skip == 1 {
        times.push(0.0);
    }
    times.extend_from_slice(t);
    let sol = solve(
        &model,
        &model.initial_state(),
        &times,
        Method::Dop853,
        &SolveOptions::with_rtol(1e-12),
    )?;
    let series = columns
        .iter()
        .enumerate()
        .map(|(c, &(observable, sigma))| Series {
            observable,
            sigma: Some(sigma),
            values: (0..t.len())
                .map(|k| {
                    let exact = sol.y[(k + skip) * sol.dim + observable.state()];
                    let u = uniform(seed, k as u64, c as u64);
                    exact + sigma * normal_quantile(u)
                })
                .collect(),
        })
        .collect();
    Ok(Experiment {
        name: name.to_string(),
        condition: condition.clone(),
        data: PathBuf::from(format!("{name}.csv")),
        t: t.to_vec(),
        series,
    })
}

impl Experiment {
    /// The data file of the experiment (`t_s` and its columns, shortest round-trip
    /// decimals).
    pub fn to_csv(&self) -> String {
        let mut s = String::from("t_s");
        for c in &self.series {
            s.push(',');
            s.push_str(c.observable.column());
        }
        s.push('\n');
        for (k, t) in self.t.iter().enumerate() {
            let _ = write!(s, "{t:?}");
            for c in &self.series {
                let _ = write!(s, ",{:?}", c.values[k]);
            }
            s.push('\n');
        }
        s
    }
}
