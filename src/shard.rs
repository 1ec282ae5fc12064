//! Shards of a sampled run and their raw files.
//!
//! Every sample of the review's Monte Carlo and every row of the global analysis's Saltelli
//! design is defined by (seed, index) alone and solved in fixed batches of [`LANES`]
//! ([`crate::sampling`]), so a run splits into slices K of N ([`Shard`]) of whole batches,
//! each solved on its own machine and written to a raw file, which merge into bitwise the
//! single run. A raw file is a text header (its format's magic line, `key = value` lines,
//! and list lines of the format's own, up to `end`) followed by little-endian f64 blocks:
//! numbers round-trip bit for bit. A fingerprint (`fingerprint_of`) of everything the
//! samples depend on keeps shards of different runs apart.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};

use crate::error::{Error, ReviewError};
use crate::sampling::LANES;

/// One slice K of N of a run (K from 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which slice, 1..=count.
    pub index: usize,
    /// How many slices.
    pub count: usize,
}

impl Shard {
    /// The whole run.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Parses `K/N` (1 ≤ K ≤ N ≤ 100000).
    pub fn parse(spec: &str) -> Result<Self, ReviewError> {
        let refuse = || ReviewError::OutOfRange {
            key: "--shard".into(),
            value: spec.to_string(),
            allowed: "K/N with 1 <= K <= N <= 100000, e.g. 2/8".into(),
            line: None,
        };
        let (k, n) = spec.split_once('/').ok_or_else(refuse)?;
        let (k, n): (usize, usize) = (
            k.trim().parse().map_err(|_| refuse())?,
            n.trim().parse().map_err(|_| refuse())?,
        );
        if !(1..=n).contains(&k) || n > 100_000 {
            return Err(refuse());
        }
        Ok(Shard { index: k, count: n })
    }

    /// This shard's part of `units` units: [⌊(K−1)u/N⌋, ⌊K u/N⌋).
    pub(crate) fn part(&self, units: usize) -> Range<usize> {
        let at = |k: usize| k * units / self.count;
        at(self.index - 1)..at(self.index)
    }

    /// This shard's part of `n` samples solved [`LANES`] at a time from 0: its whole
    /// batches, so that its samples are bitwise those of the single run
    /// ([`crate::sampling`]'s batches).
    pub fn batches(&self, n: usize) -> Range<usize> {
        let b = self.part(n.div_ceil(LANES));
        b.start * LANES..(b.end * LANES).min(n)
    }
}

/// A fingerprint of `text` (the Debug form of everything a sampled run depends on), so
/// that shards of different runs are never merged: FNV-1a, 64 bits.
pub(crate) fn fingerprint_of(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// A shard's slice `next` starts where the slices joined so far, `held`, end: refused
/// otherwise (a shard missing or given twice), naming `what` (e.g. `condition 9: samples`).
pub(crate) fn check_follows(
    what: &str,
    held: &Range<usize>,
    next: &Range<usize>,
) -> Result<(), Error> {
    if next.start == held.end {
        return Ok(());
    }
    Err(Error::Merge(format!(
        "{what} {next:?} do not follow {held:?} (a shard is missing or given twice)"
    )))
}

/// The joined slices `held` are the whole run, `0..total`: refused otherwise.
pub(crate) fn check_whole(what: &str, held: &Range<usize>, total: usize) -> Result<(), Error> {
    if *held == (0..total) {
        return Ok(());
    }
    Err(Error::Merge(format!(
        "{what} {held:?} of 0..{total} only; merge every shard"
    )))
}

/// A raw file read: its header's `key = value` pairs, its list lines (those starting with
/// the format's list prefix, in order) and its data.
pub(crate) struct RawParts {
    path: PathBuf,
    keys: HashMap<String, String>,
    /// The list lines, without their prefix.
    pub(crate) lines: Vec<String>,
    /// The numbers after the header.
    pub(crate) data: Vec<f64>,
}

impl RawParts {
    /// Reads a raw file whose first line is `magic` (written by `command`, for the message),
    /// keeping the header lines that start with `list` (if any) apart.
    pub(crate) fn read(
        path: &Path,
        magic: &str,
        command: &str,
        list: Option<&str>,
    ) -> Result<Self, Error> {
        let bad = |reason: String| Error::RawFile {
            path: path.to_path_buf(),
            reason,
        };
        let file = std::fs::File::open(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut r = BufReader::new(file);
        let mut next_line = || -> Result<String, Error> {
            let mut line = String::new();
            r.read_line(&mut line)
                .map_err(|e| bad(format!("unreadable header: {e}")))?;
            if line.is_empty() {
                return Err(bad("header without `end`".into()));
            }
            Ok(line.trim_end_matches('\n').to_string())
        };
        if next_line()? != magic {
            return Err(bad(format!(
                "not a raw file of `{command}` (no `{magic}` line)"
            )));
        }
        let (mut keys, mut lines) = (HashMap::new(), Vec::new());
        loop {
            let l = next_line()?;
            if l == "end" {
                break;
            }
            if let Some(item) = list.and_then(|p| l.strip_prefix(p)) {
                lines.push(item.to_string());
                continue;
            }
            let (k, v) = l
                .split_once(" = ")
                .ok_or_else(|| bad(format!("header line `{l}` is not `key = value`")))?;
            keys.insert(k.to_string(), v.to_string());
        }
        let mut bytes = Vec::new();
        r.read_to_end(&mut bytes)
            .map_err(|e| bad(format!("unreadable data: {e}")))?;
        if bytes.len() % 8 != 0 {
            return Err(bad(format!(
                "{} bytes of data, not whole numbers (a truncated file?)",
                bytes.len()
            )));
        }
        let data = bytes
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
            .collect();
        Ok(RawParts {
            path: path.to_path_buf(),
            keys,
            lines,
            data,
        })
    }

    /// The error of this file, for `reason`.
    pub(crate) fn bad(&self, reason: String) -> Error {
        Error::RawFile {
            path: self.path.clone(),
            reason,
        }
    }

    /// The value of `key`.
    pub(crate) fn get(&self, key: &str) -> Result<&str, Error> {
        self.keys
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| self.bad(format!("header lacks `{key}`")))
    }

    /// Whether the header has `key`.
    pub(crate) fn has(&self, key: &str) -> bool {
        self.keys.contains_key(key)
    }

    /// The value of `key` parsed.
    pub(crate) fn parse<T: std::str::FromStr>(&self, key: &str) -> Result<T, Error> {
        self.get(key)?
            .parse()
            .map_err(|_| self.bad(format!("`{key}` is malformed")))
    }

    /// The value of `key`, a range `a..b`.
    pub(crate) fn range(&self, key: &str) -> Result<Range<usize>, Error> {
        let v = self.get(key)?;
        v.split_once("..")
            .and_then(|(a, b)| Some(a.parse::<usize>().ok()?..b.parse::<usize>().ok()?))
            .filter(|r| r.start <= r.end)
            .ok_or_else(|| self.bad(format!("`{key}` is not a range")))
    }

    /// The data, checked to be the `n` numbers the header announces.
    pub(crate) fn take_data(&mut self, n: usize) -> Result<Vec<f64>, Error> {
        if self.data.len() != n {
            return Err(self.bad(format!(
                "{} bytes of data where the header announces {} (a truncated file?)",
                8 * self.data.len(),
                8 * n
            )));
        }
        Ok(std::mem::take(&mut self.data))
    }
}

/// Writes a raw file: `header` (its magic line to `end`, each line ending in a newline)
/// and the `blocks` of numbers after it.
pub(crate) fn write_raw(path: &Path, header: &str, blocks: &[&[f64]]) -> Result<(), Error> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut w = BufWriter::new(std::fs::File::create(path).map_err(io)?);
    w.write_all(header.as_bytes()).map_err(io)?;
    for block in blocks {
        for v in block.iter() {
            w.write_all(&v.to_le_bytes()).map_err(io)?;
        }
    }
    w.flush().map_err(io)
}

/// Whether two blocks hold the same numbers bit for bit (NaN included).
pub(crate) fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}
