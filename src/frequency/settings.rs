//! The frequency review's settings and requirements (the review file's `[frequency]`).
//!
//! ```toml
//! [frequency]
//! amplitude_deg = 2         # the sine's amplitude (°), > 0
//! offset_deg = 45           # the angle it is measured about (°)
//! load_nm = 0
//! freqs = "0.5:200:40"      # LO:HI:N, N frequencies spaced logarithmically, or "2,5,10" (Hz)
//! samples = 256             # Monte Carlo samples
//! bandwidth_hz = { min = 4.0 }   # limits on the frequency metrics, as in [requirements]
//! phase_90_hz = { min = 5.0 }
//! peak_gain_db = { max = 0.5 }
//! ```

use crate::error::ReviewError;
use crate::params::closest_key;
use crate::section::{Lines, expect_number, parse_limit};
use crate::verdict::Limit;

/// The `[frequency]` section: the sine the response is measured with, the grid, the
/// Monte Carlo samples and the limits on the frequency metrics
/// ([`super::review::JUDGED`]).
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
            freqs: super::parse_freqs("0.5:200:40").unwrap_or_default(),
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

impl FrequencyRequirements {
    /// Reads `[frequency]`.
    pub(crate) fn parse(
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
                    f.freqs = super::parse_freqs(spec).map_err(|e| ReviewError::OutOfRange {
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
}
