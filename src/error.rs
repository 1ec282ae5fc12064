//! Typed errors. Every message names the field, the value and what was allowed.

use std::fmt;
use std::path::PathBuf;

use thiserror::Error;

/// Where in a parameter file: ` (line N)` or nothing.
struct At(Option<usize>);

impl fmt::Display for At {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(line) => write!(f, "line {line}: "),
            None => Ok(()),
        }
    }
}

/// A number as a refusal shows it: as written for ordinary magnitudes (`-0.07`, `6.85e8`
/// stays `685000000`), in scientific notation below 1e-4 or from 1e12 on, so that
/// `1e-300` is not printed as 300 digits.
struct Num(f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.abs();
        if a != 0.0 && a.is_finite() && !(1e-4..1e12).contains(&a) {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}

fn did_you_mean(s: &Option<String>) -> String {
    s.as_ref()
        .map(|k| format!(" (did you mean `{k}`?)"))
        .unwrap_or_default()
}

/// A parameter value or file that hhra refuses.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamError {
    /// The file is not valid TOML.
    #[error("{}invalid TOML: {message}", At(*line))]
    Syntax {
        /// The parser's message.
        message: String,
        /// Line of the error.
        line: Option<usize>,
    },
    /// A key that names no parameter.
    #[error("{}unknown key `{key}`{}; keys are those of data/params/paper.toml", At(*line), did_you_mean(suggestion))]
    UnknownKey {
        /// The key as written.
        key: String,
        /// Line of the key.
        line: Option<usize>,
        /// The closest known key.
        suggestion: Option<String>,
    },
    /// A value that is not a number.
    #[error("{}`{key}` must be a number, found a {found}", At(*line))]
    WrongType {
        /// The key.
        key: String,
        /// TOML type found.
        found: &'static str,
        /// Line of the key.
        line: Option<usize>,
    },
    /// NaN or ±∞.
    #[error("{}`{key}` = {} is not a finite number", At(*line), Num(*value))]
    NotFinite {
        /// The key.
        key: String,
        /// The value.
        value: f64,
        /// Line of the key.
        line: Option<usize>,
    },
    /// A finite value outside the physical range.
    #[error("{}`{key}` = {} is out of range: allowed {allowed}", At(*line), Num(*value))]
    OutOfRange {
        /// The key.
        key: String,
        /// The value.
        value: f64,
        /// The allowed range with its unit.
        allowed: String,
        /// Line of the key.
        line: Option<usize>,
    },
}

impl ParamError {
    /// The key the error is about, if any.
    pub fn key(&self) -> Option<&str> {
        match self {
            ParamError::Syntax { .. } => None,
            ParamError::UnknownKey { key, .. }
            | ParamError::WrongType { key, .. }
            | ParamError::NotFinite { key, .. }
            | ParamError::OutOfRange { key, .. } => Some(key),
        }
    }

    /// The file line the error is about, if known.
    pub fn line(&self) -> Option<usize> {
        match self {
            ParamError::Syntax { line, .. }
            | ParamError::UnknownKey { line, .. }
            | ParamError::WrongType { line, .. }
            | ParamError::NotFinite { line, .. }
            | ParamError::OutOfRange { line, .. } => *line,
        }
    }
}

/// A review file (tolerances, requirements, Monte Carlo settings) that hhra refuses.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ReviewError {
    /// The file is not valid TOML.
    #[error("{}invalid TOML: {message}", At(*line))]
    Syntax {
        /// The parser's message.
        message: String,
        /// Line of the error.
        line: Option<usize>,
    },
    /// A key or section hhra does not know.
    #[error("{}unknown key `{key}` in {section}{}", At(*line), did_you_mean(suggestion))]
    UnknownKey {
        /// The key as written.
        key: String,
        /// Where it stands (`[tolerances]`, the top level, …).
        section: String,
        /// Line of the key.
        line: Option<usize>,
        /// The closest known key.
        suggestion: Option<String>,
    },
    /// A value of the wrong TOML type.
    #[error("{}`{key}` must be {expected}, found a {found}", At(*line))]
    WrongType {
        /// The key.
        key: String,
        /// What is allowed.
        expected: &'static str,
        /// TOML type found.
        found: &'static str,
        /// Line of the key.
        line: Option<usize>,
    },
    /// A required key is missing.
    #[error("{}`{key}` is missing: {what}", At(*line))]
    Missing {
        /// The key.
        key: String,
        /// What it should hold.
        what: &'static str,
        /// Line of the table that lacks it.
        line: Option<usize>,
    },
    /// A value outside its allowed range.
    #[error("{}`{key}` = {value} is out of range: allowed {allowed}", At(*line))]
    OutOfRange {
        /// The key.
        key: String,
        /// The value as written.
        value: String,
        /// The allowed range.
        allowed: String,
        /// Line of the key.
        line: Option<usize>,
    },
    /// A tolerance whose band reaches a non-physical value.
    #[error("{}the tolerance of `{key}` reaches {} at its band's edge, which is not physical: {reason}", At(*line), Num(*edge))]
    NonPhysicalEdge {
        /// The parameter (or the pair of parameters) the band is of.
        key: String,
        /// The value at the edge, in the parameter file's unit.
        edge: f64,
        /// The rule it breaks.
        reason: String,
        /// Line of the tolerance.
        line: Option<usize>,
    },
    /// A `[calibration] from` directory that cannot be carried into the review.
    #[error("{}the calibration `{}`{}{}: {reason}", At(*line), dir.display(), file.map(|f| format!("/{f}")).unwrap_or_default(), AtLine(*file_line))]
    Calibration {
        /// The directory, as resolved.
        dir: PathBuf,
        /// Its file at fault, if one is.
        file: Option<&'static str>,
        /// That file's line (the header is line 1).
        file_line: Option<usize>,
        /// What is wrong and what to do.
        reason: String,
        /// Line of `from` in the review file.
        line: Option<usize>,
    },
}

impl ReviewError {
    /// The file line the error is about, if known.
    pub fn line(&self) -> Option<usize> {
        match self {
            ReviewError::Syntax { line, .. }
            | ReviewError::UnknownKey { line, .. }
            | ReviewError::WrongType { line, .. }
            | ReviewError::Missing { line, .. }
            | ReviewError::OutOfRange { line, .. }
            | ReviewError::NonPhysicalEdge { line, .. }
            | ReviewError::Calibration { line, .. } => *line,
        }
    }
}

/// A calibration file, its data or its fit that hhra refuses.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CalibrationError {
    /// The calibration file (TOML) itself: syntax, keys, types, ranges.
    #[error(transparent)]
    File(#[from] ReviewError),
    /// A data file of an experiment.
    #[error("{}{}: {reason}", data.display(), AtLine(*line))]
    Data {
        /// The data file.
        data: PathBuf,
        /// Its line (1-based, the header is line 1), where one is at fault.
        line: Option<usize>,
        /// What is wrong and what to do.
        reason: String,
    },
    /// The fit did not converge: nothing it wrote may look converged.
    #[error("the fit did not converge after {iterations} iterations: {reason}")]
    NotConverged {
        /// Iterations taken.
        iterations: usize,
        /// Why it stopped.
        reason: String,
    },
}

/// ` (line N)` or nothing, after a file name.
struct AtLine(Option<usize>);

impl fmt::Display for AtLine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(line) => write!(f, ", line {line}"),
            None => Ok(()),
        }
    }
}

/// An operating condition that cannot be simulated.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConditionError {
    /// Table 2 has conditions 1..=9 only.
    #[error("condition {0} does not exist: Table 2 has conditions 1 to 9")]
    UnknownCondition(usize),
    /// A field outside its allowed range.
    #[error("condition field `{field}` = {} is out of range: allowed {allowed}", Num(*value))]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// The value.
        value: f64,
        /// The allowed range with its unit.
        allowed: String,
    },
    /// The condition's command was refused.
    #[error(transparent)]
    Command(#[from] CommandError),
}

/// A command signal or profile that hhra refuses.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CommandError {
    /// A spec that cannot be read.
    #[error("command `{spec}`: {reason}")]
    Spec {
        /// The spec as given.
        spec: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A number outside its allowed range.
    #[error("command field `{field}` = {} is out of range: allowed {allowed}", Num(*value))]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// The value.
        value: f64,
        /// The allowed range with its unit.
        allowed: String,
    },
    /// A `t_s,u_rad` profile that cannot be used.
    #[error("command profile: {}{reason}", At(*line))]
    Profile {
        /// Line of the file (the header is line 1).
        line: Option<usize>,
        /// What is wrong.
        reason: String,
    },
}

/// Why an integration stopped.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SolveError {
    /// The step size fell below the resolution of t.
    #[error("step size underflow at t = {t:e} s (h = {h:e} s): the tolerance cannot be met")]
    StepSizeUnderflow {
        /// Time reached.
        t: f64,
        /// Last attempted step.
        h: f64,
    },
    /// More steps than allowed.
    #[error("more than {max_steps} steps needed; stopped at t = {t:e} s")]
    TooManySteps {
        /// Time reached.
        t: f64,
        /// The limit.
        max_steps: usize,
    },
    /// An explicit method's steps are held so small (by a fast, stiff mode) that the horizon
    /// is out of reach within `max_steps`.
    #[error(
        "the explicit method's steps average {mean_step:e} s near t = {t:e} s: reaching the horizon needs about {projected:.1e} steps, more than max_steps = {max_steps} allows. The system is stiff there (a very large β_e, ω or K_d puts a fast mode into it): an implicit method steps over it, use `--method auto` (or `sdirk4`)"
    )]
    TooStiff {
        /// Time reached.
        t: f64,
        /// Mean step of the last window of accepted steps (s).
        mean_step: f64,
        /// Projected number of accepted steps to the horizon.
        projected: f64,
        /// The limit.
        max_steps: usize,
    },
    /// The implicit method's Newton iteration failed repeatedly.
    #[error("Newton iteration failed at t = {t:e} s even with h = {h:e} s")]
    NewtonFailure {
        /// Time reached.
        t: f64,
        /// Last attempted step.
        h: f64,
    },
    /// The Newton matrix could not be factorized.
    #[error("singular Newton matrix I − hγJ at t = {t:e} s")]
    SingularMatrix {
        /// Time reached.
        t: f64,
    },
    /// NaN or ±∞ in the state.
    #[error("state component {component} became non-finite at t = {t:e} s")]
    NonFinite {
        /// Time reached.
        t: f64,
        /// Index of the component.
        component: usize,
    },
    /// The state left the physical domain (e.g. the piston reached an end stop).
    #[error("non-physical state at t = {t:e} s: {what}")]
    NonPhysical {
        /// Time reached.
        t: f64,
        /// What went wrong.
        what: String,
    },
    /// A Jacobian pattern entry outside the system's dimension.
    #[error(
        "Jacobian pattern entry ({row}, {col}) is outside the {dim} × {dim} matrix: allowed rows and columns 0..{dim}"
    )]
    JacobianPattern {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
        /// The system's dimension.
        dim: usize,
    },
    /// faer's symbolic LU of the Newton matrix's pattern failed.
    #[error("symbolic LU of the {dim} × {dim} Newton matrix failed: {reason}")]
    SymbolicLu {
        /// The system's dimension.
        dim: usize,
        /// faer's reason.
        reason: String,
    },
    /// The options cannot be used.
    #[error("invalid solver option `{field}` = {}: allowed {allowed}", Num(*value))]
    InvalidOption {
        /// The option.
        field: &'static str,
        /// The value.
        value: f64,
        /// The allowed range.
        allowed: &'static str,
    },
}

/// Any error of hhra.
#[derive(Debug, Error)]
pub enum Error {
    /// A parameter file was refused.
    #[error("{}: {source}", path.display())]
    ParamFile {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: ParamError,
    },
    /// A review file was refused.
    #[error("{}: {source}", path.display())]
    ReviewFile {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: ReviewError,
    },
    /// A parameter value was refused.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// A condition was refused.
    #[error(transparent)]
    Condition(#[from] ConditionError),
    /// A command was refused.
    #[error(transparent)]
    Command(#[from] CommandError),
    /// An integration failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// A calibration file was refused.
    #[error("{}: {source}", path.display())]
    CalibrationFile {
        /// The file.
        path: PathBuf,
        /// Why (boxed: it carries the TOML refusal and the data file's).
        #[source]
        source: Box<CalibrationError>,
    },
    /// A calibration (its data or its fit) was refused.
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    /// A raw file of a shard (`hhra global --shard`, `hhra review --shard`) that cannot be read.
    #[error("{}: {reason}", path.display())]
    RawFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// Shards of a sampled run (a global analysis, a review's Monte Carlo) that do not make one
    /// run.
    #[error("cannot merge the shards: {0}")]
    Merge(String),
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
}
