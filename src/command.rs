//! The command u(t) of a condition: the paper's step, or a ramp, a sine, a linear chirp or
//! a sampled profile.
//!
//! The command enters eq. (19) only through the valve's loop, ẋ4 = ω²K_pK_axv(u(t) − x1) −
//! 2ζω x4 − ω² x3, so the model needs u(t) alone, never its derivative; u does not depend
//! on α, so ∂u/∂α = 0 and the sensitivity equations (20b) are unchanged, with f evaluated
//! at u(t). With u(0) ≠ 0 every command starts with a jump at t = 0, like the step.
//!
//! | spec | u(t) (rad, from the degrees given) |
//! | --- | --- |
//! | `step` | a, the condition's amplitude, for t ≥ 0 |
//! | `ramp:rate_deg_s=R` | sign(a) min(R t, \|a\|): a rate-limited step to a |
//! | `sine:amp_deg=A,freq_hz=f,offset_deg=O` | O + A sin(2πf t) |
//! | `chirp:amp_deg=A,f0_hz=f0,f1_hz=f1,offset_deg=O[,duration_s=D]` | O + A sin θ(t), θ̇ = 2π(f0 + (f1 − f0) min(t, D)/D), D the horizon unless given |
//! | a CSV file `t_s,u_rad` | linear interpolation between the rows, held before the first and after the last |

use std::path::Path;
use std::sync::Arc;

use crate::error::CommandError;

/// The inputs of eq. (19) at one time: the command u(t) (rad) and the load torque's change
/// T_l(t) − T_l(0) (N·m) from the constant the coefficient D/A was computed with.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inputs {
    /// u(t) (rad).
    pub u: f64,
    /// T_l(t) − T_l(0) (N·m); 0 for a constant load.
    pub load_change: f64,
}

impl Inputs {
    /// The command `u` under a constant load.
    pub fn command(u: f64) -> Self {
        Self {
            u,
            load_change: 0.0,
        }
    }
}

/// A sampled command, `t_s,u_rad`: strictly increasing finite times, finite angles.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    t: Vec<f64>,
    u: Vec<f64>,
}

impl Profile {
    /// The header of a command profile file.
    pub const HEADER: &'static str = "t_s,u_rad";

    /// The time from which the profile holds its last value: the first row of its final
    /// run of equal values.
    pub fn settles_at(&self) -> f64 {
        let last = self.u[self.u.len() - 1];
        let k = self.u.iter().rposition(|&u| u != last).map_or(0, |k| k + 1);
        self.t[k]
    }
    /// The header of a load-torque profile file.
    pub const LOAD_HEADER: &'static str = "t_s,t_l_nm";

    /// A profile from its rows; refused unless there are at least two, every number is
    /// finite and the times strictly increase from t ≥ 0.
    pub fn new(t: Vec<f64>, u: Vec<f64>) -> Result<Self, CommandError> {
        // rows counted as in a file whose header is line 1
        Self::checked(t, u, |k| k + 2)
    }

    /// [`Profile::new`] with row k reported as line `line_of(k)`.
    fn checked(
        t: Vec<f64>,
        u: Vec<f64>,
        line_of: impl Fn(usize) -> usize,
    ) -> Result<Self, CommandError> {
        let bad = |line: usize, reason: String| CommandError::Profile {
            line: Some(line),
            reason,
        };
        if t.len() != u.len() || t.len() < 2 {
            return Err(CommandError::Profile {
                line: None,
                reason: format!(
                    "a profile needs at least two rows of `{}`, found {}",
                    Self::HEADER,
                    t.len().min(u.len())
                ),
            });
        }
        for (k, (&tk, &uk)) in t.iter().zip(&u).enumerate() {
            let line = line_of(k);
            if !tk.is_finite() || !uk.is_finite() {
                return Err(bad(
                    line,
                    format!("t_s = {tk}, u_rad = {uk}: both must be finite numbers"),
                ));
            }
            if k == 0 && tk < 0.0 {
                return Err(bad(
                    line,
                    format!("t_s = {tk} is negative: times start at ≥ 0"),
                ));
            }
            if k > 0 && tk <= t[k - 1] {
                return Err(bad(
                    line,
                    format!(
                        "t_s = {tk} does not follow {} : times must strictly increase",
                        t[k - 1]
                    ),
                ));
            }
        }
        Ok(Self { t, u })
    }

    /// Parses the text of a `t_s,u_rad` file.
    pub fn parse(text: &str) -> Result<Self, CommandError> {
        Self::parse_with(text, Self::HEADER)
    }

    /// Parses the text of a two-column file with the header `header` (e.g.
    /// [`Profile::LOAD_HEADER`]).
    pub fn parse_with(text: &str, header: &str) -> Result<Self, CommandError> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        match lines.next() {
            Some((_, h)) if h.trim() == header => {}
            other => {
                return Err(CommandError::Profile {
                    line: Some(other.map_or(1, |(i, _)| i + 1)),
                    reason: format!(
                        "the header must be `{header}`, found `{}`",
                        other.map_or("", |(_, l)| l.trim())
                    ),
                });
            }
        }
        let (mut t, mut u, mut at) = (Vec::new(), Vec::new(), Vec::new());
        for (i, line) in lines {
            at.push(i + 1);
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let number = |s: &str| {
                s.parse::<f64>().map_err(|_| CommandError::Profile {
                    line: Some(i + 1),
                    reason: format!("`{s}` is not a number"),
                })
            };
            if fields.len() != 2 {
                return Err(CommandError::Profile {
                    line: Some(i + 1),
                    reason: format!("expected two fields `{header}`, found {}", fields.len()),
                });
            }
            t.push(number(fields[0])?);
            u.push(number(fields[1])?);
        }
        Self::checked(t, u, |k| at[k])
    }

    /// Reads a `t_s,u_rad` profile file.
    pub fn load(path: &Path) -> Result<Self, CommandError> {
        Self::load_with(path, Self::HEADER)
    }

    /// Reads a profile file with the header `header`.
    pub fn load_with(path: &Path, header: &str) -> Result<Self, CommandError> {
        let text = std::fs::read_to_string(path).map_err(|e| CommandError::Spec {
            spec: path.display().to_string(),
            reason: format!("cannot read the profile: {e}"),
        })?;
        Self::parse_with(&text, header)
    }

    /// u(t), interpolated linearly, held outside the rows.
    pub fn at(&self, t: f64) -> f64 {
        let k = self.t.partition_point(|&tk| tk <= t);
        if k == 0 {
            return self.u[0];
        }
        if k == self.t.len() {
            return self.u[k - 1];
        }
        let w = (t - self.t[k - 1]) / (self.t[k] - self.t[k - 1]);
        self.u[k - 1] + w * (self.u[k] - self.u[k - 1])
    }

    /// The smallest and largest angle (rad).
    pub fn range(&self) -> (f64, f64) {
        self.u
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            })
    }

    /// The last angle (rad).
    pub fn last(&self) -> f64 {
        self.u[self.u.len() - 1]
    }

    /// The rows' times (s).
    pub fn times(&self) -> &[f64] {
        &self.t
    }
}

/// What the valve's loop is commanded to follow; see the module docs.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Command {
    /// The paper's step to the condition's amplitude.
    #[default]
    Step,
    /// A step to the condition's amplitude, rate-limited to `rate_deg_s` (°/s).
    Ramp {
        /// The rate (°/s), > 0.
        rate_deg_s: f64,
    },
    /// offset + amplitude sin(2πf t).
    Sine {
        /// Amplitude (°).
        amplitude_deg: f64,
        /// Frequency (Hz).
        freq_hz: f64,
        /// Offset (°).
        offset_deg: f64,
    },
    /// A linear sweep from f0 to f1 over `duration_s`, then on at f1.
    Chirp {
        /// Amplitude (°).
        amplitude_deg: f64,
        /// Start frequency (Hz).
        f0_hz: f64,
        /// End frequency (Hz).
        f1_hz: f64,
        /// Offset (°).
        offset_deg: f64,
        /// Sweep time (s).
        duration_s: f64,
    },
    /// A sampled profile.
    Profile(Arc<Profile>),
}

impl Command {
    /// Parses `step`, `ramp:…`, `sine:…`, `chirp:…` (module docs) or the path of a
    /// `t_s,u_rad` file. A chirp without `duration_s` sweeps over `horizon_s`.
    pub fn parse(spec: &str, horizon_s: f64) -> Result<Self, CommandError> {
        let spec = spec.trim();
        let (kind, rest) = spec.split_once(':').unwrap_or((spec, ""));
        let allowed: &[&str] = match kind {
            "step" => &[],
            "ramp" => &["rate_deg_s"],
            "sine" => &["amp_deg", "freq_hz", "offset_deg"],
            "chirp" => &["amp_deg", "f0_hz", "f1_hz", "offset_deg", "duration_s"],
            _ => {
                let path = Path::new(spec);
                if path.is_file() {
                    return Ok(Self::Profile(Arc::new(Profile::load(path)?)));
                }
                return Err(CommandError::Spec {
                    spec: spec.to_string(),
                    reason: "not `step`, `ramp:rate_deg_s=R`, `sine:amp_deg=A,freq_hz=F,offset_deg=O`, `chirp:amp_deg=A,f0_hz=F0,f1_hz=F1,offset_deg=O[,duration_s=D]` nor an existing `t_s,u_rad` CSV file".into(),
                });
            }
        };
        let mut values: Vec<(&str, f64)> = Vec::new();
        for item in rest.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let err = |reason: String| CommandError::Spec {
                spec: spec.to_string(),
                reason,
            };
            let (key, value) = item
                .split_once('=')
                .ok_or_else(|| err(format!("`{item}` is not `key=value`")))?;
            let key = key.trim();
            let Some(&key) = allowed.iter().find(|k| **k == key) else {
                return Err(err(format!(
                    "unknown key `{key}` for `{kind}`; keys are {}",
                    if allowed.is_empty() {
                        "none".to_string()
                    } else {
                        allowed.join(", ")
                    }
                )));
            };
            if values.iter().any(|(k, _)| *k == key) {
                return Err(err(format!("`{key}` given twice")));
            }
            let v: f64 = value
                .trim()
                .parse()
                .map_err(|_| err(format!("`{key}` = `{}` is not a number", value.trim())))?;
            values.push((key, v));
        }
        let get = |key: &'static str| {
            values
                .iter()
                .find(|(k, _)| *k == key)
                .map(|(_, v)| *v)
                .ok_or_else(|| CommandError::Spec {
                    spec: spec.to_string(),
                    reason: format!("`{kind}` needs `{key}`"),
                })
        };
        let command = match kind {
            "step" => Self::Step,
            "ramp" => Self::Ramp {
                rate_deg_s: get("rate_deg_s")?,
            },
            "sine" => Self::Sine {
                amplitude_deg: get("amp_deg")?,
                freq_hz: get("freq_hz")?,
                offset_deg: get("offset_deg")?,
            },
            _ => Self::Chirp {
                amplitude_deg: get("amp_deg")?,
                f0_hz: get("f0_hz")?,
                f1_hz: get("f1_hz")?,
                offset_deg: get("offset_deg")?,
                duration_s: get("duration_s").unwrap_or(horizon_s),
            },
        };
        command.validate()?;
        Ok(command)
    }

    /// A sine command (°, Hz, °).
    pub fn sine(amplitude_deg: f64, freq_hz: f64, offset_deg: f64) -> Self {
        Self::Sine {
            amplitude_deg,
            freq_hz,
            offset_deg,
        }
    }

    /// Checks the numbers on their own.
    pub fn validate(&self) -> Result<(), CommandError> {
        type Check = (&'static str, f64, bool, &'static str);
        let angle =
            |field, v: f64| -> Check { (field, v, v.is_finite(), "a finite angle in degrees") };
        let positive =
            |field, v: f64, allowed| -> Check { (field, v, v.is_finite() && v > 0.0, allowed) };
        let checks: Vec<Check> = match *self {
            Self::Step | Self::Profile(_) => vec![],
            Self::Ramp { rate_deg_s } => vec![positive("rate_deg_s", rate_deg_s, "(0, ∞) °/s")],
            Self::Sine {
                amplitude_deg,
                freq_hz,
                offset_deg,
            } => vec![
                angle("amp_deg", amplitude_deg),
                positive("freq_hz", freq_hz, "(0, ∞) Hz"),
                angle("offset_deg", offset_deg),
            ],
            Self::Chirp {
                amplitude_deg,
                f0_hz,
                f1_hz,
                offset_deg,
                duration_s,
            } => vec![
                angle("amp_deg", amplitude_deg),
                positive("f0_hz", f0_hz, "(0, ∞) Hz"),
                positive("f1_hz", f1_hz, "(0, ∞) Hz"),
                angle("offset_deg", offset_deg),
                positive("duration_s", duration_s, "(0, ∞) s"),
            ],
        };
        match checks.into_iter().find(|c| !c.2) {
            Some((field, value, _, allowed)) => Err(CommandError::OutOfRange {
                field,
                value,
                allowed: allowed.to_string(),
            }),
            None => Ok(()),
        }
    }

    /// u(t) in rad, `step_rad` being the condition's amplitude (used by step and ramp).
    #[inline]
    pub fn at(&self, t: f64, step_rad: f64) -> f64 {
        match self {
            Self::Step => step_rad,
            Self::Ramp { rate_deg_s } => {
                step_rad.signum() * (rate_deg_s.to_radians() * t).min(step_rad.abs())
            }
            Self::Sine {
                amplitude_deg,
                freq_hz,
                offset_deg,
            } => {
                offset_deg.to_radians()
                    + amplitude_deg.to_radians() * (std::f64::consts::TAU * freq_hz * t).sin()
            }
            Self::Chirp {
                amplitude_deg,
                f0_hz,
                f1_hz,
                offset_deg,
                duration_s,
            } => {
                let s = t.min(*duration_s);
                let cycles =
                    f0_hz * s + (f1_hz - f0_hz) * s * s / (2.0 * duration_s) + f1_hz * (t - s);
                offset_deg.to_radians()
                    + amplitude_deg.to_radians() * (std::f64::consts::TAU * cycles).sin()
            }
            Self::Profile(p) => p.at(t),
        }
    }

    /// The smallest and largest u (°) over any horizon, `step_deg` being the condition's
    /// amplitude.
    pub fn range_deg(&self, step_deg: f64) -> (f64, f64) {
        match self {
            Self::Step | Self::Ramp { .. } => (step_deg.min(0.0), step_deg.max(0.0)),
            Self::Sine {
                amplitude_deg,
                offset_deg,
                ..
            }
            | Self::Chirp {
                amplitude_deg,
                offset_deg,
                ..
            } => (
                offset_deg - amplitude_deg.abs(),
                offset_deg + amplitude_deg.abs(),
            ),
            Self::Profile(p) => {
                let (lo, hi) = p.range();
                (lo.to_degrees(), hi.to_degrees())
            }
        }
    }

    /// When the command reaches the value it holds from then on (s), `step_deg` being the
    /// condition's amplitude: 0 for the step, |a|/R for a ramp, the first row of a
    /// profile's final constant run; `None` for a sine or a chirp, which hold none.
    pub fn final_time_s(&self, step_deg: f64) -> Option<f64> {
        match self {
            Self::Step => Some(0.0),
            Self::Ramp { rate_deg_s } => Some(step_deg.abs() / rate_deg_s),
            Self::Sine { .. } | Self::Chirp { .. } => None,
            Self::Profile(p) => Some(p.settles_at()),
        }
    }

    /// The highest frequency the command holds (Hz), 0 for step, ramp and profile.
    pub fn max_frequency_hz(&self) -> f64 {
        match *self {
            Self::Sine { freq_hz, .. } => freq_hz,
            Self::Chirp { f0_hz, f1_hz, .. } => f0_hz.max(f1_hz),
            _ => 0.0,
        }
    }

    /// The angle the command settles about (°), for labels and the condition's amplitude:
    /// the step's for step and ramp, the offset of a sine or chirp, a profile's last row.
    pub fn reference_deg(&self, step_deg: f64) -> f64 {
        match self {
            Self::Step | Self::Ramp { .. } => step_deg,
            Self::Sine { offset_deg, .. } | Self::Chirp { offset_deg, .. } => *offset_deg,
            Self::Profile(p) => p.last().to_degrees(),
        }
    }

    /// Whether the command may reverse the valve repeatedly (a sine, a chirp, and any
    /// profile): then the second-order columns want
    /// [`crate::sensitivity::second_order::SecondOrderOptions::REVERSING_STEP`].
    pub fn may_reverse(&self) -> bool {
        matches!(
            self,
            Self::Sine { .. } | Self::Chirp { .. } | Self::Profile(_)
        )
    }

    /// Whether this is the paper's step.
    pub fn is_step(&self) -> bool {
        matches!(self, Self::Step)
    }

    /// A short description, e.g. `sine 2° at 5 Hz about 45°`.
    pub fn describe(&self, step_deg: f64) -> String {
        match self {
            Self::Step => format!("{step_deg}° step"),
            Self::Ramp { rate_deg_s } => format!("ramp to {step_deg}° at {rate_deg_s}°/s"),
            Self::Sine {
                amplitude_deg,
                freq_hz,
                offset_deg,
            } => format!("sine {amplitude_deg}° at {freq_hz} Hz about {offset_deg}°"),
            Self::Chirp {
                amplitude_deg,
                f0_hz,
                f1_hz,
                offset_deg,
                duration_s,
            } => format!(
                "chirp {amplitude_deg}° from {f0_hz} to {f1_hz} Hz in {duration_s} s about {offset_deg}°"
            ),
            Self::Profile(p) => format!(
                "profile of {} rows to {:.4}°",
                p.times().len(),
                p.last().to_degrees()
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_to_their_signals() {
        let s = Command::parse("sine:amp_deg=2,freq_hz=5,offset_deg=45", 0.3).unwrap();
        assert_eq!(s, Command::sine(2.0, 5.0, 45.0));
        // a quarter period: the crest
        let crest = s.at(0.05, 0.0);
        assert!((crest - 47f64.to_radians()).abs() < 1e-15, "{crest}");
        let r = Command::parse("ramp:rate_deg_s=450", 0.3).unwrap();
        let a = 45f64.to_radians();
        assert!((r.at(0.05, a) - 22.5f64.to_radians()).abs() < 1e-15);
        assert_eq!(r.at(0.2, a), a);
        assert_eq!(r.at(0.05, -a), -r.at(0.05, a));
        let c = Command::parse("chirp:amp_deg=1,f0_hz=2,f1_hz=4,offset_deg=0", 1.0).unwrap();
        // θ(1) = 2π(2 + 1) : three whole cycles, then on at 4 Hz
        assert!(c.at(1.0, 0.0).abs() < 1e-12);
        assert!((c.at(1.0625, 0.0) - 1f64.to_radians()).abs() < 1e-12);
        assert_eq!(Command::parse("step", 0.3).unwrap(), Command::Step);
    }

    #[test]
    fn bad_specs_are_refused_by_name() {
        let e = |s: &str| Command::parse(s, 0.3).unwrap_err().to_string();
        assert!(e("sine:amp_deg=2,freq_hz=5").contains("needs `offset_deg`"));
        assert!(e("sine:amp_deg=2,freq=5,offset_deg=0").contains("unknown key `freq`"));
        assert!(e("sine:amp_deg=2,freq_hz=-5,offset_deg=0").contains("`freq_hz` = -5"));
        assert!(e("sine:amp_deg=x,freq_hz=5,offset_deg=0").contains("`amp_deg` = `x`"));
        assert!(e("sine:amp_deg=NaN,freq_hz=5,offset_deg=0").contains("`amp_deg` = NaN"));
        assert!(e("square:amp_deg=2").contains("nor an existing"));
        assert!(e("ramp:rate_deg_s=0").contains("(0, ∞)"));
        assert!(e("sine:amp_deg=2,amp_deg=3,freq_hz=5,offset_deg=0").contains("twice"));
    }

    #[test]
    fn profiles_interpolate_and_refuse_bad_rows() {
        let p = Profile::parse("t_s,u_rad\n0,0\n0.1,1\n0.3,1\n").unwrap();
        assert_eq!(p.at(-1.0), 0.0);
        assert!((p.at(0.05) - 0.5).abs() < 1e-15);
        assert_eq!(p.at(0.2), 1.0);
        assert_eq!(p.at(9.0), 1.0);
        let e = |s: &str| Profile::parse(s).unwrap_err().to_string();
        assert!(e("t_s,u_rad\n0,0\n0.2,1\n0.1,1\n").contains("line 4"));
        assert!(e("t_s,u_rad\n0,0\n0.2,1\n0.1,1\n").contains("strictly increase"));
        assert!(e("t_s,u_rad\n0,0\n0.1,NaN\n").contains("finite"));
        assert!(e("t,u\n0,0\n0.1,1\n").contains("header"));
        assert!(e("t_s,u_rad\n0,0\n").contains("at least two rows"));
        assert!(e("t_s,u_rad\n0,0\n0.1,1,2\n").contains("two fields"));
        assert!(e("t_s,u_rad\n-1,0\n0.1,1\n").contains("negative"));
    }
}
