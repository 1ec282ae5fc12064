//! Review files: the tolerances of a design's parameters, the requirements on its step
//! metrics and the Monte Carlo settings, in TOML (`data/reviews/paper.toml` is the example).
//!
//! ```toml
//! horizon_s = 0.3         # the responses' horizon T (default 0.3, the paper's)
//!
//! [tolerances]            # half-width of each parameter's band; keys of data/params/paper.toml
//! S1 = "0.2%"             # relative to the nominal value; uniform by default
//! d1 = 0.0003             # absolute, in the parameter file's unit
//! beta_e = { tol = "20%", dist = "normal" }   # normal: the half-width is `sigmas` σ (default 3)
//!
//! [requirements]          # limits on the step metrics, for every condition
//! rise_time_ms = { max = 125 }
//!
//! [requirements.condition-9]            # per-condition overrides
//! rise_time_ms = { max = 130 }
//!
//! [monte-carlo]
//! samples = 10000           # per condition
//! rtol = 1e-7               # the samples' solves (default: SAMPLE_RTOL)
//! seed = 1
//! target_yield = 0.9973     # a pass needs the yield's 95% lower bound to reach it
//!
//! [global]                  # global sensitivity (module `global`); all optional
//! samples = 1024            # base samples N of the Saltelli design, a power of two
//! dgsm-samples = 256        # points of the derivative-based measures
//! resamples = 100           # bootstrap resamples of the intervals
//! seed = 1                  # the scramble (default: the Monte Carlo seed)
//! groups = [["K_d", "K_axv", "K_p"]]   # factors that act together (default: below)
//! ```
//!
//! Every refusal is a [`ReviewError`] naming the key, the value and the line.

use std::path::Path;

use crate::condition::Condition;
use crate::error::{Error, ReviewError};
use crate::metrics::Metric;
use crate::params::{N_PARAMS, ParamId, Params, closest_key};
use crate::verdict::{Limit, YIELD_AT_RISK};

/// How a parameter is distributed within its band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    /// Uniform on [α − w, α + w]: σ = w/√3.
    Uniform,
    /// Normal with the half-width w at `sigmas` standard deviations: σ = w/sigmas.
    Normal {
        /// How many σ the half-width is (3 by default).
        sigmas: f64,
    },
}

/// One parameter's tolerance: a band of half-width `half_width` about the nominal value.
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerance {
    /// Half-width of the band, in the parameter file's unit (degrees for angles).
    pub half_width: f64,
    /// The half-width as the file wrote it (`"0.2%"`, `0.0003`).
    pub written: String,
    /// The distribution.
    pub dist: Distribution,
}

impl Tolerance {
    /// The offset from the nominal value (the parameter file's unit) at the point `u` of
    /// (0, 1): w(2u − 1) for a uniform band, σ·z(u) for a normal one, `z` giving the
    /// standard normal deviate of `u` (Box–Muller for the Monte Carlo, the quantile for
    /// the Sobol design). The one map from the unit cube to the tolerance box.
    pub fn offset(&self, u: f64, z: impl FnOnce(f64) -> f64) -> f64 {
        match self.dist {
            Distribution::Uniform => self.half_width * (2.0 * u - 1.0),
            Distribution::Normal { .. } => self.sigma() * z(u),
        }
    }

    /// The standard deviation, in the parameter file's unit.
    pub fn sigma(&self) -> f64 {
        match self.dist {
            Distribution::Uniform => self.half_width / 3f64.sqrt(),
            Distribution::Normal { sigmas } => self.half_width / sigmas,
        }
    }
}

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
        }
    }
}

/// Most Monte Carlo samples a review may ask for per condition.
pub const MAX_SAMPLES: usize = 10_000_000;

/// The global sensitivity settings (the `[global]` section).
#[derive(Debug, Clone, PartialEq)]
pub struct GlobalSettings {
    /// Base samples N of the Saltelli design (a power of two, 2 to
    /// [`crate::global::sequence::MAX_POINTS`]).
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

    /// Sets the base samples (a command line's `--samples`): a power of two from 2 to
    /// [`crate::global::sequence::MAX_POINTS`].
    pub fn set_samples(&mut self, samples: usize) -> Result<(), ReviewError> {
        self.samples = base_samples(samples as i64, None)?;
        Ok(())
    }

    /// Sets the points of the derivative-based measures (`--dgsm-samples`): 2 to
    /// [`crate::global::sequence::MAX_POINTS`].
    pub fn set_dgsm_samples(&mut self, samples: usize) -> Result<(), ReviewError> {
        self.dgsm_samples = dgsm_samples(samples as i64, None)?;
        Ok(())
    }
}

fn base_samples(n: i64, line: Option<usize>) -> Result<usize, ReviewError> {
    usize::try_from(n)
        .ok()
        .filter(|n| n.is_power_of_two() && (2..=crate::global::sequence::MAX_POINTS).contains(n))
        .ok_or_else(|| ReviewError::OutOfRange {
            key: "global.samples".into(),
            value: n.to_string(),
            allowed: format!(
                "a power of two from 2 to {} (the Sobol sequence's balance needs one)",
                crate::global::sequence::MAX_POINTS
            ),
            line,
        })
}

fn dgsm_samples(n: i64, line: Option<usize>) -> Result<usize, ReviewError> {
    usize::try_from(n)
        .ok()
        .filter(|n| (2..=crate::global::sequence::MAX_POINTS).contains(n))
        .ok_or_else(|| ReviewError::OutOfRange {
            key: "global.dgsm-samples".into(),
            value: n.to_string(),
            allowed: format!("2 to {}", crate::global::sequence::MAX_POINTS),
            line,
        })
}

/// A parsed review file.
#[derive(Debug, Clone, PartialEq)]
pub struct Review {
    /// The tolerance of each parameter (by [`ParamId::index`]); `None` holds it nominal.
    pub tolerances: [Option<Tolerance>; N_PARAMS],
    /// Limits for every condition, by [`Metric::index`].
    pub requirements: [Limit; Metric::COUNT],
    /// Per-condition overrides (condition number 1-9, metric, limit), in file order.
    pub overrides: Vec<(usize, Metric, Limit)>,
    /// Monte Carlo settings.
    pub monte_carlo: MonteCarlo,
    /// Global sensitivity settings.
    pub global: GlobalSettings,
    /// The frequency response's settings and requirements (`[frequency]`), if any.
    pub frequency: Option<FrequencyRequirements>,
    /// The horizon T of the reviewed responses (s): `horizon_s`, the paper's 0.3 unless
    /// given.
    pub horizon_s: f64,
}

/// The `[frequency]` section: the sine the response is measured with, the grid, the
/// Monte Carlo samples and the limits on the frequency metrics
/// ([`crate::frequency::review::JUDGED`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FrequencyRequirements {
    /// Sine amplitude (°), default 2.
    pub amplitude_deg: f64,
    /// Offset (°), default 45.
    pub offset_deg: f64,
    /// Load torque (N·m), default 0.
    pub load_nm: f64,
    /// The frequencies (Hz), default `0.5:200:40`.
    pub freqs: Vec<f64>,
    /// Monte Carlo samples, default 256.
    pub samples: usize,
    /// Limits on `bandwidth_hz`, `phase_90_hz`, `peak_gain_db`, in that order.
    pub limits: [Limit; 3],
}

impl Default for FrequencyRequirements {
    fn default() -> Self {
        Self {
            amplitude_deg: 2.0,
            offset_deg: 45.0,
            load_nm: 0.0,
            freqs: crate::frequency::parse_freqs("0.5:200:40").unwrap_or_default(),
            samples: 256,
            limits: [Limit::default(); 3],
        }
    }
}

const FREQUENCY_KEYS: [&str; 8] = [
    "amplitude_deg",
    "offset_deg",
    "load_nm",
    "freqs",
    "samples",
    "bandwidth_hz",
    "phase_90_hz",
    "peak_gain_db",
];

fn parse_frequency(
    table: &toml::Table,
    lines: &Lines,
) -> Result<FrequencyRequirements, ReviewError> {
    let mut f = FrequencyRequirements::default();
    for (key, value) in table {
        let line = lines.key(Some("frequency"), key);
        let name = format!("frequency.{key}");
        let finite = |value: &toml::Value| -> Result<f64, ReviewError> {
            let x = expect_number(name.clone(), value, line)?;
            if x.is_finite() {
                Ok(x)
            } else {
                Err(ReviewError::OutOfRange {
                    key: name.clone(),
                    value: x.to_string(),
                    allowed: "a finite number".into(),
                    line,
                })
            }
        };
        match key.as_str() {
            "amplitude_deg" => {
                f.amplitude_deg = finite(value)?;
                if f.amplitude_deg <= 0.0 {
                    return Err(ReviewError::OutOfRange {
                        key: name.clone(),
                        value: f.amplitude_deg.to_string(),
                        allowed: "(0, ∞)°: the sine's amplitude".into(),
                        line,
                    });
                }
            }
            "offset_deg" => f.offset_deg = finite(value)?,
            "load_nm" => f.load_nm = finite(value)?,
            "freqs" => {
                let spec = value.as_str().ok_or_else(|| ReviewError::WrongType {
                    key: name.clone(),
                    expected: "a string such as \"0.5:200:40\" or \"2,5,10\"",
                    found: value.type_str(),
                    line,
                })?;
                f.freqs =
                    crate::frequency::parse_freqs(spec).map_err(|e| ReviewError::OutOfRange {
                        key: name.clone(),
                        value: format!("\"{spec}\""),
                        allowed: e.to_string(),
                        line,
                    })?;
            }
            "samples" => {
                let toml::Value::Integer(i) = value else {
                    return Err(ReviewError::WrongType {
                        key: name,
                        expected: "a whole number",
                        found: value.type_str(),
                        line,
                    });
                };
                f.samples = usize::try_from(*i)
                    .ok()
                    .filter(|n| (2..=100_000).contains(n))
                    .ok_or_else(|| ReviewError::OutOfRange {
                        key: name.clone(),
                        value: i.to_string(),
                        allowed: "2 to 100000".into(),
                        line,
                    })?;
            }
            "bandwidth_hz" => f.limits[0] = parse_limit(&name, "[frequency]", value, line)?,
            "phase_90_hz" => f.limits[1] = parse_limit(&name, "[frequency]", value, line)?,
            "peak_gain_db" => f.limits[2] = parse_limit(&name, "[frequency]", value, line)?,
            other => {
                return Err(ReviewError::UnknownKey {
                    key: name.clone(),
                    section: "[frequency]".into(),
                    line,
                    suggestion: closest_key(other, FREQUENCY_KEYS.into_iter())
                        .map(|s| format!("frequency.{s}")),
                });
            }
        }
    }
    Ok(f)
}

impl Review {
    /// The limit on `metric` at Table 2's condition `condition` (an override if any).
    pub fn limit(&self, condition: usize, metric: Metric) -> Limit {
        self.overrides
            .iter()
            .rev()
            .find(|(c, m, _)| *c == condition && *m == metric)
            .map_or(self.requirements[metric.index()], |(_, _, l)| *l)
    }

    /// The σ of every parameter in SI units (radians for angles), 0 where held.
    pub fn sigma_si(&self) -> [f64; N_PARAMS] {
        std::array::from_fn(|i| {
            self.tolerances[i].as_ref().map_or(0.0, |t| {
                let s = t.sigma();
                if ParamId::ALL[i].info().degrees {
                    s.to_radians()
                } else {
                    s
                }
            })
        })
    }

    /// The parameters with a tolerance, in Table 1's order.
    pub fn toleranced(&self) -> Vec<ParamId> {
        ParamId::ALL
            .into_iter()
            .filter(|p| self.tolerances[p.index()].is_some())
            .collect()
    }

    /// Table 2's condition `number` with this review's horizon.
    pub fn condition(&self, number: usize) -> Result<Condition, Error> {
        Ok(Condition::table2(number)?.with_grid(self.horizon_s, Condition::OUTPUT_DT)?)
    }

    /// Sets the horizon (a command line's `--horizon`), refused outside 0.01 s to
    /// [`MAX_HORIZON_S`] as in the file.
    pub fn set_horizon(&mut self, horizon_s: f64) -> Result<(), ReviewError> {
        let h = horizon(horizon_s, None)?;
        check_kept(self.monte_carlo.samples, h, None)?;
        self.horizon_s = h;
        Ok(())
    }

    /// Sets the Monte Carlo samples per condition (a command line's `--samples`), refused
    /// outside 2 to [`MAX_SAMPLES`] as in the file, and beyond what [`KEPT_BYTES`] holds at
    /// the review's horizon.
    pub fn set_samples(&mut self, samples: usize) -> Result<(), ReviewError> {
        if !(2..=MAX_SAMPLES).contains(&samples) {
            return Err(samples_out_of_range(samples.to_string(), None));
        }
        check_kept(samples, self.horizon_s, None)?;
        self.monte_carlo.samples = samples;
        Ok(())
    }

    /// The most Monte Carlo samples a condition may have at horizon `horizon_s`: every
    /// sample's φ2 is kept on the 1 ms output grid (and its metrics), at most
    /// [`KEPT_BYTES`] of them.
    pub fn max_samples(horizon_s: f64) -> usize {
        let per_sample = 8 * (kept_points(horizon_s) + Metric::COUNT);
        (KEPT_BYTES / per_sample).min(MAX_SAMPLES)
    }

    /// The review file at `path` read again for another design `params` (a baseline: its
    /// relative tolerances are of that design's values), with this review's Monte Carlo
    /// settings, so that both designs are judged on the same samples.
    pub fn load_for(&self, path: impl AsRef<Path>, params: &Params) -> Result<Self, Error> {
        let mut other = Self::load(path, params)?;
        other.monte_carlo = self.monte_carlo;
        other.horizon_s = self.horizon_s;
        Ok(other)
    }

    /// Reads a review file for the design `params`.
    pub fn load(path: impl AsRef<Path>, params: &Params) -> Result<Self, Error> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, params).map_err(|source| Error::ReviewFile {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Parses a review file's text for the design `params` (relative tolerances are of its
    /// values; every band's edges are checked against the physical ranges).
    pub fn from_toml_str(text: &str, params: &Params) -> Result<Self, ReviewError> {
        let root: toml::Table = toml::from_str(text).map_err(|e| ReviewError::Syntax {
            message: e.message().trim().to_string(),
            line: e.span().map(|s| line_at(text, s.start)),
        })?;
        let lines = Lines(text);
        let mut review = Review {
            tolerances: std::array::from_fn(|_| None),
            requirements: [Limit::default(); Metric::COUNT],
            overrides: Vec::new(),
            monte_carlo: MonteCarlo::default(),
            global: GlobalSettings::defaults(&[], 1),
            frequency: None,
            horizon_s: Condition::HORIZON,
        };
        let mut global = None;
        for (section, value) in &root {
            if section == "horizon_s" {
                let line = lines.top_level(section);
                review.horizon_s = horizon(expect_number(section.clone(), value, line)?, line)?;
                continue;
            }
            let table = value.as_table().ok_or_else(|| ReviewError::WrongType {
                key: section.clone(),
                expected: "a table, e.g. [tolerances]",
                found: value.type_str(),
                line: lines.key(None, section),
            })?;
            match section.as_str() {
                "tolerances" => parse_tolerances(table, params, &lines, &mut review)?,
                "requirements" => parse_requirements(table, &lines, &mut review)?,
                "monte-carlo" => review.monte_carlo = parse_monte_carlo(table, &lines)?,
                "global" => global = Some(table),
                "frequency" => review.frequency = Some(parse_frequency(table, &lines)?),
                other => {
                    return Err(ReviewError::UnknownKey {
                        key: other.to_string(),
                        section: "the top level".into(),
                        line: lines.key(None, other),
                        suggestion: closest_key(other, SECTIONS.into_iter()),
                    });
                }
            }
        }
        check_edges(&review, params, &lines)?;
        check_kept(
            review.monte_carlo.samples,
            review.horizon_s,
            lines.key(Some("monte-carlo"), "samples"),
        )?;
        review.global = GlobalSettings::defaults(&review.toleranced(), review.monte_carlo.seed);
        if let Some(table) = global {
            parse_global(table, &lines, &mut review)?;
        }
        Ok(review)
    }
}

const SECTIONS: [&str; 6] = [
    "tolerances",
    "requirements",
    "monte-carlo",
    "global",
    "frequency",
    "horizon_s",
];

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

const GLOBAL_KEYS: [&str; 5] = ["samples", "dgsm-samples", "resamples", "seed", "groups"];

fn parse_global(
    table: &toml::Table,
    lines: &Lines,
    review: &mut Review,
) -> Result<(), ReviewError> {
    let g = &mut review.global;
    for (key, value) in table {
        let line = lines.key(Some("global"), key);
        let whole = |value: &toml::Value| match value {
            toml::Value::Integer(i) => Ok(*i),
            other => Err(ReviewError::WrongType {
                key: format!("global.{key}"),
                expected: "a whole number",
                found: other.type_str(),
                line,
            }),
        };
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
                        if review.tolerances[id.index()].is_none() {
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

fn line_at(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// Finds the line of a key in its section by reading the text (the TOML parser keeps no
/// spans below the top level): the first `key =` line after the section's header.
struct Lines<'a>(&'a str);

impl Lines<'_> {
    /// The line of a top-level key (before the first section).
    fn top_level(&self, key: &str) -> Option<usize> {
        self.0
            .lines()
            .take_while(|l| !l.trim_start().starts_with('['))
            .position(|l| {
                l.trim_start()
                    .strip_prefix(key)
                    .is_some_and(|rest| rest.trim_start().starts_with('='))
            })
            .map(|i| i + 1)
    }

    fn key(&self, section: Option<&str>, key: &str) -> Option<usize> {
        let mut current: Option<String> = None;
        for (i, raw) in self.0.lines().enumerate() {
            let line = raw.trim();
            if let Some(header) = line.strip_prefix('[') {
                let name = header.split(']').next().unwrap_or("").trim();
                if section.is_none() && name == key {
                    return Some(i + 1);
                }
                current = Some(name.to_string());
                continue;
            }
            let here = current.as_deref() == section;
            let named = line
                .strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='));
            if here && named {
                return Some(i + 1);
            }
        }
        section.and_then(|s| self.key(None, s))
    }
}

fn number(value: &toml::Value) -> Option<f64> {
    match value {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// `value` as a number, or the refusal naming `key`.
fn expect_number(
    key: String,
    value: &toml::Value,
    line: Option<usize>,
) -> Result<f64, ReviewError> {
    number(value).ok_or_else(|| ReviewError::WrongType {
        key,
        expected: "a number",
        found: value.type_str(),
        line,
    })
}

fn parse_tolerances(
    table: &toml::Table,
    params: &Params,
    lines: &Lines,
    review: &mut Review,
) -> Result<(), ReviewError> {
    let section = Some("tolerances");
    for (key, value) in table {
        let line = lines.key(section, key);
        let id = ParamId::from_key(key).ok_or_else(|| ReviewError::UnknownKey {
            key: key.clone(),
            section: "[tolerances]".into(),
            line,
            suggestion: closest_key(key, ParamId::ALL.iter().map(|p| p.info().key)),
        })?;
        let (tol, dist) = match value {
            toml::Value::Table(t) => {
                for k in t.keys() {
                    if !["tol", "dist", "sigmas"].contains(&k.as_str()) {
                        return Err(ReviewError::UnknownKey {
                            key: format!("{key}.{k}"),
                            section: "[tolerances]".into(),
                            line,
                            suggestion: closest_key(k, ["tol", "dist", "sigmas"].into_iter())
                                .map(|s| format!("{key}.{s}")),
                        });
                    }
                }
                let tol = t.get("tol").ok_or_else(|| ReviewError::Missing {
                    key: format!("{key}.tol"),
                    what: "the half-width, e.g. { tol = \"20%\", dist = \"normal\" }",
                    line,
                })?;
                let dist = parse_distribution(key, t, line)?;
                (tol, dist)
            }
            other => (other, Distribution::Uniform),
        };
        let nominal = params.get(id);
        let (half_width, written) = parse_half_width(key, tol, nominal, line)?;
        review.tolerances[id.index()] = Some(Tolerance {
            half_width,
            written,
            dist,
        });
    }
    Ok(())
}

fn parse_distribution(
    key: &str,
    t: &toml::Table,
    line: Option<usize>,
) -> Result<Distribution, ReviewError> {
    let normal = match t.get("dist") {
        None => false,
        Some(toml::Value::String(d)) if d == "uniform" => false,
        Some(toml::Value::String(d)) if d == "normal" => true,
        Some(other) => {
            return Err(ReviewError::OutOfRange {
                key: format!("{key}.dist"),
                value: other.to_string(),
                allowed: "\"uniform\" or \"normal\"".into(),
                line,
            });
        }
    };
    let sigmas = match t.get("sigmas") {
        None => 3.0,
        Some(v) => {
            let s = expect_number(format!("{key}.sigmas"), v, line)?;
            if !(s.is_finite() && s > 0.0 && s <= 10.0) {
                return Err(ReviewError::OutOfRange {
                    key: format!("{key}.sigmas"),
                    value: s.to_string(),
                    allowed: "(0, 10] standard deviations".into(),
                    line,
                });
            }
            if !normal {
                return Err(ReviewError::OutOfRange {
                    key: format!("{key}.sigmas"),
                    value: s.to_string(),
                    allowed: "only with dist = \"normal\" (the default is uniform)".into(),
                    line,
                });
            }
            s
        }
    };
    Ok(if normal {
        Distribution::Normal { sigmas }
    } else {
        Distribution::Uniform
    })
}

/// A half-width: `"x%"` of the nominal value, or a number in the file's unit.
fn parse_half_width(
    key: &str,
    value: &toml::Value,
    nominal: f64,
    line: Option<usize>,
) -> Result<(f64, String), ReviewError> {
    let refuse = |written: String, allowed: &str| ReviewError::OutOfRange {
        key: key.to_string(),
        value: written,
        allowed: allowed.to_string(),
        line,
    };
    match value {
        toml::Value::String(s) => {
            let pct = s
                .trim()
                .strip_suffix('%')
                .and_then(|p| p.trim().parse::<f64>().ok())
                .ok_or_else(|| refuse(format!("\"{s}\""), "a percentage such as \"0.2%\""))?;
            if !(pct.is_finite() && (0.0..100.0).contains(&pct)) {
                return Err(refuse(
                    format!("\"{s}\""),
                    "[0%, 100%) of the nominal value",
                ));
            }
            Ok((pct / 100.0 * nominal.abs(), s.trim().to_string()))
        }
        other => {
            let w = number(other).ok_or_else(|| ReviewError::WrongType {
                key: key.to_string(),
                expected: "a number (absolute) or a string such as \"0.2%\"",
                found: other.type_str(),
                line,
            })?;
            if !(w.is_finite() && w >= 0.0) {
                return Err(refuse(w.to_string(), "[0, ∞) in the parameter file's unit"));
            }
            Ok((w, w.to_string()))
        }
    }
}

fn parse_limit(
    key: &str,
    section: &str,
    value: &toml::Value,
    line: Option<usize>,
) -> Result<Limit, ReviewError> {
    let t = value.as_table().ok_or_else(|| ReviewError::WrongType {
        key: key.to_string(),
        expected: "a table such as { max = 125 }",
        found: value.type_str(),
        line,
    })?;
    let mut limit = Limit::default();
    for (k, v) in t {
        let x = expect_number(format!("{key}.{k}"), v, line)?;
        if !x.is_finite() {
            return Err(ReviewError::OutOfRange {
                key: format!("{key}.{k}"),
                value: x.to_string(),
                allowed: "a finite number".into(),
                line,
            });
        }
        match k.as_str() {
            "min" => limit.min = Some(x),
            "max" => limit.max = Some(x),
            _ => {
                return Err(ReviewError::UnknownKey {
                    key: format!("{key}.{k}"),
                    section: section.to_string(),
                    line,
                    suggestion: closest_key(k, ["min", "max"].into_iter())
                        .map(|s| format!("{key}.{s}")),
                });
            }
        }
    }
    if let (Some(lo), Some(hi)) = (limit.min, limit.max)
        && lo > hi
    {
        return Err(ReviewError::OutOfRange {
            key: format!("{key}.min"),
            value: lo.to_string(),
            allowed: format!("at most {key}.max = {hi}"),
            line,
        });
    }
    Ok(limit)
}

fn parse_requirements(
    table: &toml::Table,
    lines: &Lines,
    review: &mut Review,
) -> Result<(), ReviewError> {
    for (key, value) in table {
        if let Some(n) = key.strip_prefix("condition-") {
            let header = format!("requirements.{key}");
            let line = lines.key(None, &header);
            let condition = n
                .parse::<usize>()
                .ok()
                .filter(|c| (1..=9).contains(c))
                .ok_or_else(|| ReviewError::OutOfRange {
                    key: format!("[{header}]"),
                    value: n.to_string(),
                    allowed: "conditions 1 to 9 of Table 2".into(),
                    line,
                })?;
            let inner = value.as_table().ok_or_else(|| ReviewError::WrongType {
                key: header.clone(),
                expected: "a table of limits",
                found: value.type_str(),
                line,
            })?;
            for (k, v) in inner {
                let line = lines.key(Some(&header), k);
                let metric = metric_key(k, &format!("[{header}]"), line)?;
                let limit = parse_limit(k, &format!("[{header}]"), v, line)?;
                review.overrides.push((condition, metric, limit));
            }
            continue;
        }
        let line = lines.key(Some("requirements"), key);
        let metric = metric_key(key, "[requirements]", line)?;
        review.requirements[metric.index()] = parse_limit(key, "[requirements]", value, line)?;
    }
    Ok(())
}

fn metric_key(key: &str, section: &str, line: Option<usize>) -> Result<Metric, ReviewError> {
    Metric::from_key(key).ok_or_else(|| ReviewError::UnknownKey {
        key: key.to_string(),
        section: section.to_string(),
        line,
        suggestion: closest_key(key, Metric::ALL.iter().map(|m| m.key())),
    })
}

/// The keys of `[monte-carlo]`.
const MC_KEYS: [&str; 4] = ["samples", "seed", "rtol", "target_yield"];

fn parse_monte_carlo(table: &toml::Table, lines: &Lines) -> Result<MonteCarlo, ReviewError> {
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

/// The bytes the Monte Carlo of one condition may keep (4 GiB): φ2 of every sample on
/// the output grid, for its per-time statistics, and its metrics.
pub const KEPT_BYTES: usize = 4 << 30;

/// Output times of a response over `horizon_s` at 1 ms.
fn kept_points(horizon_s: f64) -> usize {
    (horizon_s / Condition::OUTPUT_DT).ceil() as usize + 1
}

fn check_kept(samples: usize, horizon_s: f64, line: Option<usize>) -> Result<(), ReviewError> {
    let most = Review::max_samples(horizon_s);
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

/// Every band's edges must be physical: each parameter alone at either edge, and the pairs
/// that share a rule (μ_i < tan Ψ_i, φ20 < φ2max, p_s > p_0) at their worst corner.
fn check_edges(review: &Review, params: &Params, lines: &Lines) -> Result<(), ReviewError> {
    let half = |id: ParamId| review.tolerances[id.index()].as_ref().map(|t| t.half_width);
    let line = |id: ParamId| lines.key(Some("tolerances"), id.info().key);
    let with = |moves: &[(ParamId, f64)]| {
        let mut p = params.clone();
        for &(id, v) in moves {
            // the rule check below reports an out-of-range value
            p.set_unchecked(id, v);
        }
        p.validate()
    };
    for id in ParamId::ALL {
        let Some(w) = half(id) else { continue };
        for edge in [params.get(id) - w, params.get(id) + w] {
            if let Err(e) = with(&[(id, edge)]) {
                return Err(ReviewError::NonPhysicalEdge {
                    key: id.info().key.to_string(),
                    edge,
                    reason: e.to_string(),
                    line: line(id),
                });
            }
        }
    }
    // (raised, lowered): the rule fails first with the first raised and the second lowered
    let pairs = [
        (ParamId::Mu1, ParamId::Psi1),
        (ParamId::Mu2, ParamId::Psi2),
        (ParamId::Phi20, ParamId::Phi2Max),
        (ParamId::P0, ParamId::Ps),
    ];
    for (up, down) in pairs {
        let (Some(wu), Some(wd)) = (half(up), half(down)) else {
            continue;
        };
        let corner = [(up, params.get(up) + wu), (down, params.get(down) - wd)];
        if let Err(e) = with(&corner) {
            return Err(ReviewError::NonPhysicalEdge {
                key: format!("{} and {}", up.info().key, down.info().key),
                edge: corner[0].1,
                reason: format!(
                    "at {} = {} with {} = {}: {e}",
                    up.info().key,
                    corner[0].1,
                    down.info().key,
                    corner[1].1
                ),
                line: line(up).or(line(down)),
            });
        }
    }
    Ok(())
}
