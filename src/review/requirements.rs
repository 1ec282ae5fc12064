//! The requirements a design review judges: limits on the step metrics for every
//! condition, and per-condition overrides (the review file's `[requirements]`).
//!
//! ```toml
//! [requirements]          # limits on the step metrics, for every condition
//! rise_time_ms = { max = 125 }
//!
//! [requirements.condition-9]            # per-condition overrides
//! rise_time_ms = { max = 130 }
//! ```

use crate::error::ReviewError;
use crate::metrics::Metric;
use crate::params::closest_key;
use crate::section::{Lines, parse_limit};
use crate::verdict::Limit;

/// The limits on the step metrics.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Requirements {
    /// Limits for every condition, by [`Metric::index`].
    pub limits: [Limit; Metric::COUNT],
    /// Per-condition overrides (condition number 1-9, metric, limit), in file order.
    pub overrides: Vec<(usize, Metric, Limit)>,
}

impl Requirements {
    /// The limit on `metric` at Table 2's condition `condition` (an override if any).
    pub fn limit(&self, condition: usize, metric: Metric) -> Limit {
        self.overrides
            .iter()
            .rev()
            .find(|(c, m, _)| *c == condition && *m == metric)
            .map_or(self.limits[metric.index()], |(_, _, l)| *l)
    }

    /// Reads `[requirements]` and its `[requirements.condition-N]` tables.
    pub(crate) fn parse(table: &toml::Table, lines: &Lines) -> Result<Self, ReviewError> {
        let mut requirements = Self::default();
        parse_requirements(table, lines, &mut requirements)?;
        Ok(requirements)
    }
}

fn parse_requirements(
    table: &toml::Table,
    lines: &Lines,
    review: &mut Requirements,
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
        review.limits[metric.index()] = parse_limit(key, "[requirements]", value, line)?;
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
