//! The calibration file (TOML) and the measured responses it names (CSV).
//!
//! ```toml
//! fit = ["beta_e", "C_ip", "mu1"]      # keys of the parameter file to estimate
//!
//! [bounds]                            # optional; the physical ranges always hold
//! beta_e = { min = 2e8, max = 2e9 }
//!
//! [[experiment]]
//! name = "rig-2"
//! condition = 2                       # a Table 2 condition, or amplitude_deg + load_nm
//! data = "rig_2.csv"                  # relative to this file
//! sigma = { phi2_rad = 2e-4, p1_pa = 5e4, p2_pa = 5e4 }
//!
//! [[validation]]                      # optional: predicted, never fitted
//! name = "rig-5"
//! condition = 5
//! data = "rig_5.csv"
//! ```
//!
//! A data file has the header `t_s` and any of `phi2_rad`, `p1_pa`, `p2_pa`, `xv_m`: the
//! shaft angle, the chamber pressures and the spool position at the sample times (strictly
//! increasing, from 0 to the horizon). A column without a σ is weighted by its own residual
//! scale, estimated with the fit ([`super::fit()`]).

use std::path::{Path, PathBuf};

use crate::condition::Condition;
use crate::error::{CalibrationError, Error, ReviewError};
use crate::params::{ParamId, Params, closest_key};
use crate::section::{Lines, expect_integer, expect_number, line_at};

/// A measured quantity and the state of eq. (19) it observes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Observable {
    /// The shaft angle φ2 (rad), from the encoder.
    Phi2,
    /// The spool position x_v (m).
    Xv,
    /// The pressure p1 of chamber 1 (Pa).
    P1,
    /// The pressure p2 of chamber 2 (Pa).
    P2,
}

impl Observable {
    /// Every observable, in the order of the state vector.
    pub const ALL: [Observable; 4] = [
        Observable::Phi2,
        Observable::Xv,
        Observable::P1,
        Observable::P2,
    ];

    /// The column's name in a data file.
    pub fn column(self) -> &'static str {
        match self {
            Observable::Phi2 => "phi2_rad",
            Observable::Xv => "xv_m",
            Observable::P1 => "p1_pa",
            Observable::P2 => "p2_pa",
        }
    }

    /// The index of the state it observes ([`crate::model::STATE_NAMES`]).
    pub fn state(self) -> usize {
        match self {
            Observable::Phi2 => 0,
            Observable::Xv => 2,
            Observable::P1 => 4,
            Observable::P2 => 5,
        }
    }

    /// The observable of a column name.
    pub fn from_column(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|o| o.column() == name)
    }
}

/// One measured column of an experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// What it measures.
    pub observable: Observable,
    /// The values at the experiment's times.
    pub values: Vec<f64>,
    /// The noise's standard deviation, if the file gives it (else estimated by the fit).
    pub sigma: Option<f64>,
}

/// One recorded response: the condition it was taken under and its columns.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    /// Its name in the file and in every output.
    pub name: String,
    /// The operating condition (its horizon covers the last sample).
    pub condition: Condition,
    /// The data file it was read from.
    pub data: PathBuf,
    /// Sample times (s), strictly increasing.
    pub t: Vec<f64>,
    /// The measured columns.
    pub series: Vec<Series>,
}

impl Experiment {
    /// Number of measured values (times × columns).
    pub fn len(&self) -> usize {
        self.t.len() * self.series.len()
    }

    /// Whether it has no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A parsed calibration file: what to fit, within which bounds, to which data.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationFile {
    /// The parameters to estimate, in the file's order.
    pub fit: Vec<ParamId>,
    /// Their bounds (Table 1's units), each `(min, max)`: the file's, else a factor 10 on
    /// either side of the starting value, cut to the physical range.
    pub bounds: Vec<(f64, f64)>,
    /// The experiments fitted.
    pub experiments: Vec<Experiment>,
    /// The experiments predicted, never fitted.
    pub validation: Vec<Experiment>,
}

/// What reads a data file named in a calibration file: its path and its text.
pub type DataReader<'a> = dyn Fn(&str) -> Result<(PathBuf, String), CalibrationError> + 'a;

/// A data file's measured columns, in the header's order.
pub type Columns = Vec<(Observable, Vec<f64>)>;

/// The most samples one experiment may hold (10⁶: a sensitivity solve keeps 23 × 6 numbers
/// a sample).
pub const MAX_SAMPLES: usize = 1_000_000;

/// A factor on either side of the start that bounds a fitted parameter the file gives no
/// bounds for.
pub const DEFAULT_BOUND_FACTOR: f64 = 10.0;

impl CalibrationFile {
    /// Reads a calibration file and the data files it names (relative to it), with the
    /// fitted parameters starting from `params`.
    pub fn load(path: impl AsRef<Path>, params: &Params) -> Result<Self, Error> {
        let path = path.as_ref();
        let text = crate::io::read_text(path)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::from_toml_str(&text, params, &|data: &str| {
            let file = dir.join(data);
            let csv = std::fs::read_to_string(&file).map_err(|e| CalibrationError::Data {
                data: file.clone(),
                line: None,
                reason: format!("cannot be read ({e}); `data` is relative to the calibration file"),
            })?;
            Ok((file, csv))
        })
        .map_err(|source| Error::CalibrationFile {
            path: path.to_path_buf(),
            source: Box::new(source),
        })
    }

    /// Parses a calibration file's text; `read(data)` returns a data file's path and text.
    pub fn from_toml_str(
        text: &str,
        params: &Params,
        read: &DataReader<'_>,
    ) -> Result<Self, CalibrationError> {
        let lines = Lines(text);
        let table: toml::Table = toml::from_str(text).map_err(|e| ReviewError::Syntax {
            message: e.message().trim().to_string(),
            line: e.span().map(|s| line_at(text, s.start)),
        })?;
        for key in table.keys() {
            if !["fit", "bounds", "experiment", "validation"].contains(&key.as_str()) {
                return Err(ReviewError::UnknownKey {
                    key: key.clone(),
                    section: "the top level".into(),
                    line: lines.top_level(key).or_else(|| lines.key(None, key)),
                    suggestion: closest_key(
                        key,
                        ["fit", "bounds", "experiment", "validation"].into_iter(),
                    ),
                }
                .into());
            }
        }
        let fit = parse_fit(&table, &lines)?;
        let bounds = parse_bounds(&table, &lines, &fit, params)?;
        let experiments = parse_experiments(&table, "experiment", &lines, read)?;
        if experiments.is_empty() {
            return Err(ReviewError::Missing {
                key: "experiment".into(),
                what: "at least one [[experiment]] with a condition and a data file",
                line: None,
            }
            .into());
        }
        let validation = parse_experiments(&table, "validation", &lines, read)?;
        Ok(Self {
            fit,
            bounds,
            experiments,
            validation,
        })
    }
}

fn parse_fit(table: &toml::Table, lines: &Lines) -> Result<Vec<ParamId>, CalibrationError> {
    let line = lines.top_level("fit");
    let list = table
        .get("fit")
        .ok_or(ReviewError::Missing {
            key: "fit".into(),
            what: "the list of parameter keys to estimate, e.g. fit = [\"beta_e\", \"C_ip\"]",
            line: None,
        })?
        .as_array()
        .ok_or_else(|| ReviewError::WrongType {
            key: "fit".into(),
            expected: "a list of parameter keys",
            found: table["fit"].type_str(),
            line,
        })?;
    let mut fit = Vec::new();
    for v in list {
        let key = v.as_str().ok_or_else(|| ReviewError::WrongType {
            key: "fit".into(),
            expected: "a list of parameter keys (strings)",
            found: v.type_str(),
            line,
        })?;
        let id = ParamId::from_key(key).ok_or_else(|| ReviewError::UnknownKey {
            key: key.to_string(),
            section: "`fit` (the keys are those of data/params/paper.toml)".into(),
            line,
            suggestion: closest_key(key, ParamId::ALL.iter().map(|p| p.info().key)),
        })?;
        if fit.contains(&id) {
            return Err(ReviewError::OutOfRange {
                key: "fit".into(),
                value: key.to_string(),
                allowed: "each parameter once".into(),
                line,
            }
            .into());
        }
        fit.push(id);
    }
    if fit.is_empty() {
        return Err(ReviewError::OutOfRange {
            key: "fit".into(),
            value: "[]".into(),
            allowed: "at least one parameter key".into(),
            line,
        }
        .into());
    }
    Ok(fit)
}

fn parse_bounds(
    table: &toml::Table,
    lines: &Lines,
    fit: &[ParamId],
    params: &Params,
) -> Result<Vec<(f64, f64)>, CalibrationError> {
    let given = match table.get("bounds") {
        None => toml::Table::new(),
        Some(v) => v
            .as_table()
            .cloned()
            .ok_or_else(|| ReviewError::WrongType {
                key: "bounds".into(),
                expected: "a table [bounds]",
                found: v.type_str(),
                line: lines.key(None, "bounds"),
            })?,
    };
    for (key, _) in &given {
        let line = lines.key(Some("bounds"), key);
        match ParamId::from_key(key) {
            Some(id) if fit.contains(&id) => {}
            Some(_) => {
                return Err(ReviewError::OutOfRange {
                    key: format!("bounds.{key}"),
                    value: key.clone(),
                    allowed: "bounds on fitted parameters only (add it to `fit`)".into(),
                    line,
                }
                .into());
            }
            None => {
                return Err(ReviewError::UnknownKey {
                    key: key.clone(),
                    section: "[bounds]".into(),
                    line,
                    suggestion: closest_key(key, fit.iter().map(|p| p.info().key)),
                }
                .into());
            }
        }
    }
    fit.iter()
        .map(|&id| {
            let key = id.info().key;
            let start = params.get(id);
            let line = lines.key(Some("bounds"), key);
            let (mut lo, mut hi) = (start / DEFAULT_BOUND_FACTOR, start * DEFAULT_BOUND_FACTOR);
            if let Some(v) = given.get(key) {
                let t = v.as_table().ok_or_else(|| ReviewError::WrongType {
                    key: format!("bounds.{key}"),
                    expected: "a table such as { min = 2e8, max = 2e9 }",
                    found: v.type_str(),
                    line,
                })?;
                for (k, x) in t {
                    let x = expect_number(format!("bounds.{key}.{k}"), x, line)?;
                    match k.as_str() {
                        "min" => lo = x,
                        "max" => hi = x,
                        _ => {
                            return Err(ReviewError::UnknownKey {
                                key: format!("bounds.{key}.{k}"),
                                section: "[bounds]".into(),
                                line,
                                suggestion: closest_key(k, ["min", "max"].into_iter())
                                    .map(|s| format!("bounds.{key}.{s}")),
                            }
                            .into());
                        }
                    }
                }
            }
            if start.is_nan() || start <= 0.0 {
                return Err(ReviewError::OutOfRange {
                    key: key.to_string(),
                    value: start.to_string(),
                    allowed: "a positive starting value: the fit works in log-parameters".into(),
                    line: lines.top_level("fit"),
                }
                .into());
            }
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= start && start <= hi) {
                return Err(ReviewError::OutOfRange {
                    key: format!("bounds.{key}"),
                    value: format!("[{lo}, {hi}]"),
                    allowed: format!("0 < min ≤ the starting value {start} ≤ max, both finite"),
                    line,
                }
                .into());
            }
            // the physical range cuts the box (where a rule's edge is open, the box stays
            // inside it; a bound of the file outside it is refused by `Params::set`)
            for edge in [lo, hi] {
                let mut p = params.clone();
                p.set(id, edge).map_err(|e| ReviewError::OutOfRange {
                    key: format!("bounds.{key}"),
                    value: edge.to_string(),
                    allowed: format!("inside the physical range ({e})"),
                    line,
                })?;
            }
            Ok((lo, hi))
        })
        .collect()
}

fn parse_experiments(
    table: &toml::Table,
    section: &str,
    lines: &Lines,
    read: &DataReader<'_>,
) -> Result<Vec<Experiment>, CalibrationError> {
    let Some(v) = table.get(section) else {
        return Ok(Vec::new());
    };
    let header = nth_header(lines.0, section, 0);
    let list = v.as_array().ok_or_else(|| ReviewError::WrongType {
        key: section.into(),
        expected: "an array of tables [[…]]",
        found: v.type_str(),
        line: header,
    })?;
    let mut names: Vec<String> = Vec::new();
    let mut out = Vec::new();
    for (i, e) in list.iter().enumerate() {
        let at = format!("{section}[{}]", i + 1);
        let line = nth_header(lines.0, section, i);
        let t = e.as_table().ok_or_else(|| ReviewError::WrongType {
            key: at.clone(),
            expected: "a table",
            found: e.type_str(),
            line,
        })?;
        const KEYS: [&str; 6] = [
            "name",
            "condition",
            "amplitude_deg",
            "load_nm",
            "data",
            "sigma",
        ];
        for k in t.keys() {
            if !KEYS.contains(&k.as_str()) {
                return Err(ReviewError::UnknownKey {
                    key: format!("{at}.{k}"),
                    section: format!("[[{section}]]"),
                    line,
                    suggestion: closest_key(k, KEYS.into_iter()),
                }
                .into());
            }
        }
        let string = |k: &str, what: &'static str| -> Result<String, CalibrationError> {
            let v = t.get(k).ok_or(ReviewError::Missing {
                key: format!("{at}.{k}"),
                what,
                line,
            })?;
            Ok(v.as_str()
                .ok_or_else(|| ReviewError::WrongType {
                    key: format!("{at}.{k}"),
                    expected: "a string",
                    found: v.type_str(),
                    line,
                })?
                .to_string())
        };
        let name = string("name", "the experiment's name, used in every output")?;
        if names.contains(&name) {
            return Err(ReviewError::OutOfRange {
                key: format!("{at}.name"),
                value: name,
                allowed: "a name no other experiment has".into(),
                line,
            }
            .into());
        }
        names.push(name.clone());
        let condition = match (t.get("condition"), t.get("amplitude_deg"), t.get("load_nm")) {
            (Some(c), None, None) => {
                let n = expect_integer(format!("{at}.condition"), c, line)?;
                Condition::table2(usize::try_from(n).unwrap_or(0)).map_err(|_| {
                    ReviewError::OutOfRange {
                        key: format!("{at}.condition"),
                        value: n.to_string(),
                        allowed: "a Table 2 condition, 1 to 9".into(),
                        line,
                    }
                })?
            }
            (None, Some(a), Some(l)) => {
                let a = expect_number(format!("{at}.amplitude_deg"), a, line)?;
                let l = expect_number(format!("{at}.load_nm"), l, line)?;
                Condition::new(a, l).map_err(|e| ReviewError::OutOfRange {
                    key: format!("{at}.amplitude_deg"),
                    value: format!("{a} (load_nm = {l})"),
                    allowed: e.to_string(),
                    line,
                })?
            }
            _ => {
                return Err(ReviewError::Missing {
                    key: format!("{at}.condition"),
                    what: "either `condition` (Table 2) or both `amplitude_deg` and `load_nm`",
                    line,
                }
                .into());
            }
        };
        let mut sigma: Vec<(Observable, f64)> = Vec::new();
        if let Some(s) = t.get("sigma") {
            let s = s.as_table().ok_or_else(|| ReviewError::WrongType {
                key: format!("{at}.sigma"),
                expected: "a table such as { phi2_rad = 2e-4 }",
                found: s.type_str(),
                line,
            })?;
            for (k, v) in s {
                let o = Observable::from_column(k).ok_or_else(|| ReviewError::UnknownKey {
                    key: format!("{at}.sigma.{k}"),
                    section: format!("[[{section}]]"),
                    line,
                    suggestion: closest_key(k, Observable::ALL.iter().map(|o| o.column())),
                })?;
                let x = expect_number(format!("{at}.sigma.{k}"), v, line)?;
                if !(x.is_finite() && x > 0.0) {
                    return Err(ReviewError::OutOfRange {
                        key: format!("{at}.sigma.{k}"),
                        value: x.to_string(),
                        allowed:
                            "a finite σ > 0 (leave the column out of `sigma` to have it estimated)"
                                .into(),
                        line,
                    }
                    .into());
                }
                sigma.push((o, x));
            }
        }
        let data = string(
            "data",
            "the data file (CSV: t_s and any of phi2_rad, p1_pa, p2_pa, xv_m)",
        )?;
        let (file, csv) = read(&data)?;
        let (times, columns) = parse_data(&file, &csv)?;
        if let Some(&(o, _)) = sigma
            .iter()
            .find(|(o, _)| !columns.iter().any(|(c, _)| c == o))
        {
            return Err(ReviewError::OutOfRange {
                key: format!("{at}.sigma.{}", o.column()),
                value: data.clone(),
                allowed: format!(
                    "a σ for a column the data file has (it has {})",
                    column_list(&columns)
                ),
                line,
            }
            .into());
        }
        let last = *times.last().expect("parse_data refuses empty data");
        let condition = if last > condition.horizon_s {
            condition
                .with_grid(last, Condition::OUTPUT_DT)
                .map_err(|e| CalibrationError::Data {
                    data: file.clone(),
                    line: Some(times.len() + 1),
                    reason: format!(
                        "t_s = {last} is beyond the horizon the model can be solved to: {e}"
                    ),
                })?
        } else {
            condition
        };
        let series = columns
            .into_iter()
            .map(|(observable, values)| Series {
                observable,
                sigma: sigma.iter().find(|(o, _)| *o == observable).map(|s| s.1),
                values,
            })
            .collect();
        out.push(Experiment {
            name,
            condition,
            data: file,
            t: times,
            series,
        });
    }
    Ok(out)
}

fn column_list(columns: &Columns) -> String {
    columns
        .iter()
        .map(|(o, _)| o.column())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The line of the `i`-th `[[section]]` header.
fn nth_header(text: &str, section: &str, i: usize) -> Option<usize> {
    let header = format!("[[{section}]]");
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.trim() == header)
        .nth(i)
        .map(|(k, _)| k + 1)
}

/// Reads a data file: the times and each measured column, every refusal with its line.
pub fn parse_data(file: &Path, text: &str) -> Result<(Vec<f64>, Columns), CalibrationError> {
    let bad = |line: Option<usize>, reason: String| CalibrationError::Data {
        data: file.to_path_buf(),
        line,
        reason,
    };
    let mut rows = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (header_line, header) = rows.next().ok_or_else(|| {
        bad(
            None,
            "is empty: it needs the header t_s and at least one column".into(),
        )
    })?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    if names.first() != Some(&"t_s") {
        return Err(bad(
            Some(header_line + 1),
            format!(
                "the first column must be t_s (found `{}`)",
                names.first().copied().unwrap_or("")
            ),
        ));
    }
    let mut observables = Vec::new();
    for n in &names[1..] {
        let o = Observable::from_column(n).ok_or_else(|| {
            bad(
                Some(header_line + 1),
                format!(
                    "unknown column `{n}`: the columns are t_s and any of phi2_rad, p1_pa, p2_pa, xv_m{}",
                    closest_key(n, Observable::ALL.iter().map(|o| o.column()))
                        .map(|k| format!(" (did you mean `{k}`?)"))
                        .unwrap_or_default()
                ),
            )
        })?;
        if observables.contains(&o) {
            return Err(bad(
                Some(header_line + 1),
                format!("column `{n}` is given twice"),
            ));
        }
        observables.push(o);
    }
    if observables.is_empty() {
        return Err(bad(
            Some(header_line + 1),
            "has no measured column: add any of phi2_rad, p1_pa, p2_pa, xv_m".into(),
        ));
    }
    let mut t: Vec<f64> = Vec::new();
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); observables.len()];
    for (k, row) in rows {
        let line = Some(k + 1);
        let cells: Vec<&str> = row.split(',').map(str::trim).collect();
        if cells.len() != names.len() {
            return Err(bad(
                line,
                format!("has {} fields, the header {}", cells.len(), names.len()),
            ));
        }
        let mut numbers = Vec::with_capacity(cells.len());
        for (cell, name) in cells.iter().zip(&names) {
            let x: f64 = cell
                .parse()
                .map_err(|_| bad(line, format!("`{name}` = `{cell}` is not a number")))?;
            if !x.is_finite() {
                return Err(bad(
                    line,
                    format!("`{name}` = {cell} is not finite: drop the row, or the sample"),
                ));
            }
            numbers.push(x);
        }
        let time = numbers[0];
        if time < 0.0 {
            return Err(bad(
                line,
                format!("t_s = {time} is before the step (t = 0)"),
            ));
        }
        if let Some(&prev) = t.last()
            && time <= prev
        {
            let what = if time == prev {
                "repeats"
            } else {
                "comes before"
            };
            return Err(bad(
                line,
                format!(
                    "t_s = {time} {what} the previous row's {prev}: times must be strictly increasing"
                ),
            ));
        }
        if t.len() == MAX_SAMPLES {
            return Err(bad(line, format!("has more than {MAX_SAMPLES} rows")));
        }
        t.push(time);
        for (v, x) in values.iter_mut().zip(&numbers[1..]) {
            v.push(*x);
        }
    }
    if t.is_empty() {
        return Err(bad(None, "has a header but no rows".into()));
    }
    Ok((t, observables.into_iter().zip(values).collect()))
}
