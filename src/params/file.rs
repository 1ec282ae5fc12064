//! Parameter files: TOML, one `key = value` per parameter, in Table 1's units.
//!
//! A file gives any subset of the keys; the rest keep the paper's values, so "my actuator
//! differs in S1 and d1" is a file of two lines. Every error names the key, the value, the
//! allowed range and the line. Saving writes every key with the shortest decimal that
//! round-trips, so `load(save(p)) == p` exactly.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use toml::Spanned;

use super::{AUX, AuxId, N_AUX, N_PARAMS, PARAMS, ParamId, Params};
use crate::error::{Error, ParamError};

impl Params {
    /// Parses a parameter file's text on top of the paper's set.
    pub fn from_toml_str(text: &str) -> Result<Self, ParamError> {
        Self::paper().overlay_toml_str(text)
    }

    /// Parses a parameter file's text on top of `self`.
    pub fn overlay_toml_str(&self, text: &str) -> Result<Self, ParamError> {
        let line_at = |offset: usize| text[..offset.min(text.len())].matches('\n').count() + 1;
        let table: BTreeMap<Spanned<String>, Spanned<toml::Value>> =
            toml::from_str(text).map_err(|e| ParamError::Syntax {
                message: e.message().trim().to_string(),
                line: e.span().map(|s| line_at(s.start)),
            })?;

        let mut alpha: [f64; N_PARAMS] = std::array::from_fn(|i| self.get(PARAMS_IDS[i]));
        let mut aux: [f64; N_AUX] = self.aux_si();
        let mut lines: BTreeMap<&'static str, usize> = BTreeMap::new();
        // Iterate in file order so that the first bad line is the one reported.
        let mut entries: Vec<_> = table.iter().collect();
        entries.sort_by_key(|(k, _)| k.span().start);
        for (key, value) in entries {
            let line = line_at(key.span().start);
            let name = key.get_ref().as_str();
            let slot: (&'static str, &mut f64) = if let Some(id) = ParamId::from_key(name) {
                (id.info().key, &mut alpha[id.index()])
            } else if let Some(id) = AuxId::from_key(name) {
                (id.info().key, &mut aux[id as usize])
            } else {
                return Err(ParamError::UnknownKey {
                    key: name.to_string(),
                    line: Some(line),
                    suggestion: suggest(name),
                });
            };
            let number = match value.get_ref() {
                toml::Value::Float(f) => *f,
                toml::Value::Integer(i) => *i as f64,
                other => {
                    return Err(ParamError::WrongType {
                        key: name.to_string(),
                        found: other.type_str(),
                        line: Some(line),
                    });
                }
            };
            *slot.1 = number;
            lines.insert(slot.0, line);
        }
        let params = Params::from_raw(alpha, aux);
        params.validate_with(&|k| lines.get(k).copied())?;
        Ok(params)
    }

    /// Reads a parameter file (on top of the paper's set).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, Error> {
        let path = path.as_ref();
        let text = crate::io::read_text(path)?;
        Self::from_toml_str(&text).map_err(|source| Error::ParamFile {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Writes every parameter, grouped as Table 1, with units in comments.
    pub fn to_toml_string(&self) -> String {
        let mut s = String::from(
            "# hhra parameter file: Table 1 of Zhang et al. in its units (angles in degrees),\n\
             # then the auxiliary parameters of MODEL.md (SI units).\n",
        );
        let mut group = None;
        for id in ParamId::ALL {
            let info = id.info();
            if group != Some(info.group) {
                group = Some(info.group);
                let _ = write!(s, "\n# {} parameters\n", info.group.name());
            }
            let _ = writeln!(
                s,
                "{} = {}  # α{} {}, {} [{}]",
                info.key,
                format_exact(self.get(id)),
                id.number(),
                info.symbol,
                info.description,
                info.unit
            );
        }
        s.push_str("\n# auxiliary parameters\n");
        for id in AuxId::ALL {
            let info = id.info();
            let _ = writeln!(
                s,
                "{} = {}  # {}, {} [{}]",
                info.key,
                format_exact(self.aux(id)),
                info.symbol,
                info.description,
                info.unit
            );
        }
        s
    }

    /// Writes [`Params::to_toml_string`] to a file.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), Error> {
        let path = path.as_ref();
        std::fs::write(path, self.to_toml_string()).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })
    }
}

const PARAMS_IDS: [ParamId; N_PARAMS] = ParamId::ALL;

/// Shortest decimal that parses back to exactly `v`, always a TOML float.
fn format_exact(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || (1e-3..1e6).contains(&a) {
        format!("{v:?}")
    } else {
        format!("{v:e}")
    }
}

/// The known key closest to a misspelt one, if any is close.
fn suggest(name: &str) -> Option<String> {
    let keys = PARAMS
        .iter()
        .map(|p| p.key)
        .chain(AUX.iter().map(|a| a.key));
    closest_key(name, keys)
}

/// The key of `keys` closest to `name` (case-insensitive): at most two edits away, or one
/// that `name` (three letters or more) begins (`rise_time` for `rise_time_ms`).
pub(crate) fn closest_key<'a>(name: &str, keys: impl Iterator<Item = &'a str>) -> Option<String> {
    let lower = name.to_lowercase();
    let letters = lower.chars().count();
    keys.map(|k| {
        let key = k.to_lowercase();
        let prefix = letters >= 3 && key.starts_with(&lower);
        // two lengths more than two apart are more than two edits apart
        let far = letters.abs_diff(key.chars().count()) > 2;
        let distance = if prefix {
            0
        } else if far {
            usize::MAX
        } else {
            edit_distance(&lower, &key)
        };
        (distance, k)
    })
    .filter(|(d, _)| *d <= 2)
    .min()
    .map(|(_, k)| k.to_string())
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_exact_round_trips() {
        for v in [
            0.0,
            8.368e-4,
            0.12,
            29.324,
            178.5,
            6.85e8,
            3e-14,
            18e6,
            1.0 / 3.0,
        ] {
            assert_eq!(format_exact(v).parse::<f64>().unwrap(), v);
        }
    }

    #[test]
    fn suggestions() {
        assert_eq!(suggest("Ap").as_deref(), Some("A_p"));
        assert_eq!(suggest("zzzzzz"), None);
    }

    #[test]
    fn edit_distances_of_known_pairs() {
        // Levenshtein's textbook pairs, with insertions, deletions and substitutions
        for (a, b, d) in [
            ("kitten", "sitting", 3),
            ("flaw", "lawn", 2),
            ("", "abc", 3),
            ("abc", "", 3),
            ("abc", "abc", 0),
            ("a_p", "ap", 1),
            ("saturday", "sunday", 3),
        ] {
            assert_eq!(edit_distance(a, b), d, "{a} -> {b}");
            assert_eq!(edit_distance(b, a), d, "{b} -> {a}");
        }
    }

    #[test]
    fn keys_two_letters_apart_are_still_suggested() {
        // the length test that skips the distance must not drop a key two edits away
        let keys = ["abcde", "abcdefgh"];
        assert_eq!(
            closest_key("abcdefg", keys.into_iter()).as_deref(),
            Some("abcdefgh")
        );
        assert_eq!(closest_key("ab", ["abcde"].into_iter()), None);
        assert_eq!(
            closest_key("abcdefgh", ["abcdef"].into_iter()).as_deref(),
            Some("abcdef")
        );
        assert_eq!(closest_key("abcdefghi", ["abcdef"].into_iter()), None);
    }
}
