//! The global analysis's settings (the review file's `[global]`).
//!
//! ```toml
//! [global]                  # all optional
//! samples = 1024            # base samples N of the Saltelli design, a power of two
//! dgsm-samples = 256        # points of the derivative-based measures
//! resamples = 100           # bootstrap resamples of the intervals
//! seed = 1                  # the scramble (default: the Monte Carlo seed)
//! groups = [["K_d", "K_axv", "K_p"]]   # factors that act together (default: below)
//! ```

use crate::error::ReviewError;
use crate::params::{ParamId, closest_key};
use crate::section::{Lines, expect_integer};
use crate::tolerance::Tolerances;

/// The global sensitivity settings (the `[global]` section).
#[derive(Debug, Clone, PartialEq)]
pub struct GlobalSettings {
    /// Base samples N of the Saltelli design (a power of two, 2 to
    /// [`super::sequence::MAX_POINTS`]).
    pub samples: usize,
    /// Points of the derivative-based measures.
    pub dgsm_samples: usize,
    /// Bootstrap resamples of the intervals.
    pub resamples: usize,
    /// The scramble's seed (the Monte Carlo seed unless given).
    pub seed: u64,
    /// Groups of toleranced parameters that act together, each at least two; by default
    /// [`GlobalSettings::PHYSICAL_GROUPS`] restricted to the toleranced parameters.
    pub groups: Vec<Vec<ParamId>>,
}

impl GlobalSettings {
    /// The parameters that enter the model only together: the valve-loop gain K_d K_axv K_p
    /// (eq. 19's flow gain), and each helical pair's S_i, Ψ_i, d_i (its helix factor).
    pub const PHYSICAL_GROUPS: [&[ParamId]; 3] = [
        &[ParamId::Kd, ParamId::Kaxv, ParamId::Kp],
        &[ParamId::S1, ParamId::Psi1, ParamId::D1],
        &[ParamId::S2, ParamId::Psi2, ParamId::D2],
    ];

    /// The defaults for a review whose toleranced parameters are `toleranced`.
    pub fn defaults(toleranced: &[ParamId], seed: u64) -> Self {
        let groups = Self::PHYSICAL_GROUPS
            .iter()
            .map(|g| {
                g.iter()
                    .copied()
                    .filter(|p| toleranced.contains(p))
                    .collect::<Vec<_>>()
            })
            .filter(|g| g.len() >= 2)
            .collect();
        Self {
            samples: 1024,
            dgsm_samples: 256,
            resamples: 100,
            seed,
            groups,
        }
    }

    /// Reads `[global]` (`None`: the file has none) for a review whose tolerances are
    /// `tolerances` and whose Monte Carlo seed is `seed` (the scramble's default).
    pub(crate) fn parse(
        table: Option<&toml::Table>,
        lines: &Lines,
        tolerances: &Tolerances,
        seed: u64,
    ) -> Result<Self, ReviewError> {
        let mut g = Self::defaults(&tolerances.toleranced(), seed);
        if let Some(table) = table {
            parse_global(table, lines, tolerances, &mut g)?;
        }
        Ok(g)
    }

    /// Sets the base samples (a command line's `--samples`): a power of two from 2 to
    /// [`super::sequence::MAX_POINTS`].
    pub fn set_samples(&mut self, samples: usize) -> Result<(), ReviewError> {
        self.samples = base_samples(samples as i64, None)?;
        Ok(())
    }

    /// Sets the points of the derivative-based measures (`--dgsm-samples`): 2 to
    /// [`super::sequence::MAX_POINTS`].
    pub fn set_dgsm_samples(&mut self, samples: usize) -> Result<(), ReviewError> {
        self.dgsm_samples = dgsm_samples(samples as i64, None)?;
        Ok(())
    }
}

fn base_samples(n: i64, line: Option<usize>) -> Result<usize, ReviewError> {
    usize::try_from(n)
        .ok()
        .filter(|n| n.is_power_of_two() && (2..=super::sequence::MAX_POINTS).contains(n))
        .ok_or_else(|| ReviewError::OutOfRange {
            key: "global.samples".into(),
            value: n.to_string(),
            allowed: format!(
                "a power of two from 2 to {} (the Sobol sequence's balance needs one)",
                super::sequence::MAX_POINTS
            ),
            line,
        })
}

fn dgsm_samples(n: i64, line: Option<usize>) -> Result<usize, ReviewError> {
    usize::try_from(n)
        .ok()
        .filter(|n| (2..=super::sequence::MAX_POINTS).contains(n))
        .ok_or_else(|| ReviewError::OutOfRange {
            key: "global.dgsm-samples".into(),
            value: n.to_string(),
            allowed: format!("2 to {}", super::sequence::MAX_POINTS),
            line,
        })
}

const GLOBAL_KEYS: [&str; 5] = ["samples", "dgsm-samples", "resamples", "seed", "groups"];

fn parse_global(
    table: &toml::Table,
    lines: &Lines,
    tolerances: &Tolerances,
    g: &mut GlobalSettings,
) -> Result<(), ReviewError> {
    for (key, value) in table {
        let line = lines.key(Some("global"), key);
        let whole = |value: &toml::Value| expect_integer(format!("global.{key}"), value, line);
        match key.as_str() {
            "samples" => g.samples = base_samples(whole(value)?, line)?,
            "dgsm-samples" => g.dgsm_samples = dgsm_samples(whole(value)?, line)?,
            "resamples" => {
                let n = whole(value)?;
                g.resamples = usize::try_from(n)
                    .ok()
                    .filter(|n| (10..=10_000).contains(n))
                    .ok_or_else(|| ReviewError::OutOfRange {
                        key: "global.resamples".into(),
                        value: n.to_string(),
                        allowed: "10 to 10000".into(),
                        line,
                    })?;
            }
            "seed" => {
                let n = whole(value)?;
                g.seed = u64::try_from(n).map_err(|_| ReviewError::OutOfRange {
                    key: "global.seed".into(),
                    value: n.to_string(),
                    allowed: "[0, 2^63)".into(),
                    line,
                })?;
            }
            "groups" => {
                let wrong = |found: &'static str| ReviewError::WrongType {
                    key: "global.groups".into(),
                    expected: "a list of lists of parameter keys, e.g. [[\"K_d\", \"K_p\"]]",
                    found,
                    line,
                };
                let list = value.as_array().ok_or_else(|| wrong(value.type_str()))?;
                let mut groups: Vec<Vec<ParamId>> = Vec::new();
                for group in list {
                    let members = group.as_array().ok_or_else(|| wrong(group.type_str()))?;
                    let mut ids = Vec::new();
                    for m in members {
                        let k = m.as_str().ok_or_else(|| wrong(m.type_str()))?;
                        let id = ParamId::from_key(k).ok_or_else(|| ReviewError::UnknownKey {
                            key: k.to_string(),
                            section: "[global] groups".into(),
                            line,
                            suggestion: closest_key(k, ParamId::ALL.iter().map(|p| p.info().key)),
                        })?;
                        let refuse = |allowed: &str| ReviewError::OutOfRange {
                            key: "global.groups".into(),
                            value: format!("\"{k}\""),
                            allowed: allowed.to_string(),
                            line,
                        };
                        if tolerances.get(id).is_none() {
                            return Err(refuse(
                                "parameters with a tolerance in [tolerances] only (this one is held at its nominal value)",
                            ));
                        }
                        if ids.contains(&id) || groups.iter().any(|g| g.contains(&id)) {
                            return Err(refuse("each parameter in one group at most, once"));
                        }
                        ids.push(id);
                    }
                    if ids.len() < 2 {
                        return Err(ReviewError::OutOfRange {
                            key: "global.groups".into(),
                            value: group.to_string(),
                            allowed: "groups of two parameters or more".into(),
                            line,
                        });
                    }
                    groups.push(ids);
                }
                g.groups = groups;
            }
            other => {
                return Err(ReviewError::UnknownKey {
                    key: other.to_string(),
                    section: "[global]".into(),
                    line,
                    suggestion: closest_key(other, GLOBAL_KEYS.into_iter()),
                });
            }
        }
    }
    Ok(())
}
