//! Review files: one TOML file for a design's review (`data/reviews/paper.toml` is the
//! example), each of its sections read by the module it configures:
//!
//! | section | read by | into |
//! |---|---|---|
//! | `[calibration]` | [`crate::calibrated`] | [`Spread::calibration`] (read first: its estimates are the nominal values) |
//! | `horizon_s` (top level) | [`crate::sampling`] | [`Spread::horizon_s`] (default 0.3 s, the paper's) |
//! | `[tolerances]` | [`crate::tolerance`] | [`Spread::tolerances`] |
//! | `[monte-carlo]` | [`crate::sampling`] | [`Spread::monte_carlo`] |
//! | `[requirements]` | [`crate::review`] | [`ReviewFile::requirements`] |
//! | `[global]` | [`crate::global`] | [`ReviewFile::global`] |
//! | `[frequency]` | [`crate::frequency`] | [`ReviewFile::frequency`] |
//!
//! ```toml
//! horizon_s = 0.3           # the responses' horizon T
//!
//! [tolerances]
//! S1 = "0.2%"
//! beta_e = { tol = "20%", dist = "normal" }
//!
//! [requirements]
//! rise_time_ms = { max = 125 }
//!
//! [monte-carlo]
//! samples = 10000           # per condition
//! rtol = 1e-7               # the samples' solves (default: SAMPLE_RTOL)
//! seed = 1
//! target_yield = 0.9973     # a pass needs the yield's 95% lower bound to reach it
//!
//! [global]
//! samples = 1024
//!
//! [frequency]
//! samples = 256
//! ```
//!
//! This module only composes them: the step review ([`crate::review`]), the global
//! analysis ([`crate::global`]) and the frequency review ([`crate::frequency`]) each take
//! the [`Spread`] and their own section, and none of the three imports another. Every
//! refusal is a [`ReviewError`] naming the key, the value and the line.

use std::path::Path;

use crate::error::{Error, ReviewError};
use crate::frequency::settings::FrequencyRequirements;
use crate::global::settings::GlobalSettings;
use crate::model::OrificeLaw;
use crate::params::{Params, closest_key};
use crate::review::Requirements;
use crate::sampling::{MonteCarlo, Spread};
use crate::section::{Lines, line_at};
use crate::sensitivity::SensitivityOptions;
use crate::tolerance::Tolerances;

/// A parsed review file.
#[derive(Debug, Clone, PartialEq)]
pub struct ReviewFile {
    /// The tolerances, the Monte Carlo settings and the horizon, which every analysis
    /// samples.
    pub spread: Spread,
    /// The limits on the step metrics (`[requirements]`).
    pub requirements: Requirements,
    /// The global analysis's settings (`[global]`).
    pub global: GlobalSettings,
    /// The frequency response's settings and requirements (`[frequency]`), if any.
    pub frequency: Option<FrequencyRequirements>,
}

const SECTIONS: [&str; 7] = [
    "calibration",
    "tolerances",
    "requirements",
    "monte-carlo",
    "global",
    "frequency",
    "horizon_s",
];

impl ReviewFile {
    /// Reads a review file for the design `params`.
    pub fn load(path: impl AsRef<Path>, params: &Params) -> Result<Self, Error> {
        let path = path.as_ref();
        let text = crate::io::read_text(path)?;
        let base = path.parent().unwrap_or(Path::new(""));
        Self::parse(&text, params, base).map_err(|source| Error::ReviewFile {
            path: path.to_path_buf(),
            source,
        })
    }

    /// The review file at `path` read again for another design `params` (a baseline: its
    /// relative tolerances are of that design's values), with this review's Monte Carlo
    /// settings and horizon, so that both designs are judged on the same samples.
    pub fn load_for(&self, path: impl AsRef<Path>, params: &Params) -> Result<Self, Error> {
        let mut other = Self::load(path, params)?;
        other.spread.monte_carlo = self.spread.monte_carlo;
        other.spread.horizon_s = self.spread.horizon_s;
        Ok(other)
    }

    /// Parses a review file's text for the design `params` (relative tolerances are of its
    /// values; every band's edges are checked against the physical ranges), a
    /// `[calibration] from` directory relative to the working directory.
    pub fn from_toml_str(text: &str, params: &Params) -> Result<Self, ReviewError> {
        Self::parse(text, params, Path::new(""))
    }

    /// [`ReviewFile::from_toml_str`] with `[calibration] from` relative to `base`.
    pub fn parse(text: &str, params: &Params, base: &Path) -> Result<Self, ReviewError> {
        let root: toml::Table = toml::from_str(text).map_err(|e| ReviewError::Syntax {
            message: e.message().trim().to_string(),
            line: e.span().map(|s| line_at(text, s.start)),
        })?;
        let lines = Lines(text);
        let mut spread = Spread::default();
        // read first: its estimates are the nominal values the tolerances are relative to
        if let Some(value) = root.get("calibration") {
            spread.calibration = Some(parse_calibration(value, base, &lines)?);
        }
        if let Some(c) = &spread.calibration {
            c.apply(params).map_err(|e| ReviewError::Calibration {
                dir: c.from.clone(),
                file: Some("fit.csv"),
                file_line: None,
                reason: format!("its estimates are not a physical design here: {e}"),
                line: lines.key(Some("calibration"), "from"),
            })?;
        }
        let design = spread.nominal(params);
        let params = &design;
        let mut requirements = Requirements::default();
        let mut frequency = None;
        let mut global = None;
        for (section, value) in &root {
            if section == "horizon_s" {
                spread.horizon_s = Spread::parse_horizon(value, lines.top_level(section))?;
                continue;
            }
            let table = value.as_table().ok_or_else(|| ReviewError::WrongType {
                key: section.clone(),
                expected: "a table, e.g. [tolerances]",
                found: value.type_str(),
                line: lines.key(None, section),
            })?;
            match section.as_str() {
                "calibration" => {}
                "tolerances" => spread.tolerances = Tolerances::parse(table, params, &lines)?,
                "requirements" => requirements = Requirements::parse(table, &lines)?,
                "monte-carlo" => spread.monte_carlo = MonteCarlo::parse(table, &lines)?,
                // read once the tolerances are known: its groups are of toleranced parameters
                "global" => global = Some(table),
                "frequency" => frequency = Some(FrequencyRequirements::parse(table, &lines)?),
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
        spread.tolerances.check_edges(params, &lines)?;
        spread.check_kept(lines.key(Some("monte-carlo"), "samples"))?;
        let global =
            GlobalSettings::parse(global, &lines, &spread.tolerances, spread.monte_carlo.seed)?;
        Ok(Self {
            spread,
            requirements,
            global,
            frequency,
        })
    }
}

impl ReviewFile {
    /// The step review of the design `params` against this file.
    pub fn step_review<'a>(
        &'a self,
        params: &'a Params,
        law: OrificeLaw,
        options: &'a SensitivityOptions,
    ) -> crate::review::Plan<'a> {
        crate::review::Plan {
            params,
            spread: &self.spread,
            requirements: &self.requirements,
            law,
            options,
        }
    }

    /// The global analysis of the design `params` over this file's tolerance box at Table
    /// 2's condition `condition`.
    pub fn global_plan<'a>(
        &'a self,
        params: &'a Params,
        condition: usize,
        law: OrificeLaw,
        options: &'a SensitivityOptions,
    ) -> crate::global::Plan<'a> {
        crate::global::Plan {
            params,
            spread: &self.spread,
            settings: &self.global,
            condition,
            law,
            options,
        }
    }

    /// The `[frequency]` section, or its defaults where the file has none.
    pub fn frequency_or_default(&self) -> FrequencyRequirements {
        self.frequency.clone().unwrap_or_default()
    }
}

/// Reads `[calibration]`: `from = "DIR"`, a `hhra calibrate` output directory.
fn parse_calibration(
    value: &toml::Value,
    base: &Path,
    lines: &Lines,
) -> Result<crate::calibrated::Calibrated, ReviewError> {
    let table = value.as_table().ok_or_else(|| ReviewError::WrongType {
        key: "calibration".into(),
        expected: "a table: [calibration] with from = \"DIR\"",
        found: value.type_str(),
        line: lines.key(None, "calibration"),
    })?;
    if let Some(key) = table.keys().find(|k| k.as_str() != "from") {
        return Err(ReviewError::UnknownKey {
            key: key.clone(),
            section: "[calibration]".into(),
            line: lines.key(Some("calibration"), key),
            suggestion: closest_key(key, ["from"].into_iter()),
        });
    }
    let line = lines.key(Some("calibration"), "from");
    let from = table.get("from").ok_or(ReviewError::Missing {
        key: "from".into(),
        what: "the --out directory of a `hhra calibrate` run",
        line: lines.key(None, "calibration"),
    })?;
    let dir = from.as_str().ok_or_else(|| ReviewError::WrongType {
        key: "from".into(),
        expected: "a string: the --out directory of a `hhra calibrate` run",
        found: from.type_str(),
        line,
    })?;
    let dir = base.join(dir);
    crate::calibrated::Calibrated::load(&dir).map_err(|r| ReviewError::Calibration {
        dir: dir.clone(),
        file: r.file,
        file_line: r.line,
        reason: r.reason,
        line,
    })
}
