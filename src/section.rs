//! Reading one section of an input file (TOML) with the line of every key, for refusals
//! that name the key, the value and the line: the review file's `[tolerances]`
//! ([`crate::tolerance`]), `[monte-carlo]` ([`crate::sampling`]), `[requirements]`
//! ([`crate::review`]), `[global]` ([`crate::global`]) and `[frequency]`
//! ([`crate::frequency`]) are each read by the module they configure, with these helpers.

use crate::error::ReviewError;
use crate::params::closest_key;
use crate::verdict::Limit;

/// The line (1-based) of byte `offset` of `text`.
pub(crate) fn line_at(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// Finds the line of a key in its section by reading the text (the TOML parser keeps no
/// spans below the top level): the first `key =` line after the section's header.
pub(crate) struct Lines<'a>(pub(crate) &'a str);

impl Lines<'_> {
    /// The line of a top-level key (before the first section).
    pub(crate) fn top_level(&self, key: &str) -> Option<usize> {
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

    /// The line of `key` in `section` (`None`: a section header named `key`), else the
    /// section's header.
    pub(crate) fn key(&self, section: Option<&str>, key: &str) -> Option<usize> {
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

/// `value` as a number (an integer read as one), if it is one.
pub(crate) fn number(value: &toml::Value) -> Option<f64> {
    match value {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// `value` as a number, or the refusal naming `key`.
pub(crate) fn expect_number(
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

/// `value` as a whole number, or the refusal naming `key`.
pub(crate) fn expect_integer(
    key: String,
    value: &toml::Value,
    line: Option<usize>,
) -> Result<i64, ReviewError> {
    match value {
        toml::Value::Integer(i) => Ok(*i),
        other => Err(ReviewError::WrongType {
            key,
            expected: "a whole number",
            found: other.type_str(),
            line,
        }),
    }
}

/// A limit `{ min = a, max = b }` (either or both) on the metric `key` of `section`.
pub(crate) fn parse_limit(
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
