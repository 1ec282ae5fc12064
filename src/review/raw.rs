//! The Monte Carlo samples of one condition's step review, or of one shard of them, and
//! their file (`hhra review --shard K/N`, joined by `hhra review merge`).
//!
//! A shard solves whole batches of [`crate::sampling::LANES`] samples
//! ([`crate::sampling::Shard::batches`]), so each sample is bitwise the single run's, and
//! the merged samples give the single run's review: its nominal, first- and second-order
//! and worst-case parts are recomputed by the merge (they cost a few solves), the samples
//! are read. A raw file is a text header (`key = value` lines between `hhra-review-raw 1`
//! and `end`, with a `fail <sample> <reason>` line per failed sample) followed by
//! little-endian f64 blocks: each sample's φ2 at the output times then its metrics (NaN
//! for a failed sample), and the output times.

use std::ops::Range;
use std::path::Path;

use crate::error::Error;
use crate::metrics::Metric;
use crate::sampling::Samples;
use crate::shard::{RawParts, check_follows, check_whole, same_bits, write_raw};

/// The Monte Carlo samples of a run's slice (all of it for a whole run or merged shards).
#[derive(Debug, Clone, PartialEq)]
pub struct RawSamples {
    /// The condition's id ([`crate::condition::Condition::id`]: its Table 2 number, or
    /// `user`).
    pub condition: String,
    /// [`super::Plan::fingerprint`] of the plan and condition that drew them.
    pub fingerprint: u64,
    /// The samples of the whole run.
    pub total: usize,
    /// The samples held.
    pub samples: Range<usize>,
    /// The output times of φ2 (s).
    pub t: Vec<f64>,
    /// `values[(sample − samples.start) · columns + column]`, columns φ2(t) then the
    /// metrics; NaN for a failed sample.
    pub values: Vec<f64>,
    /// The failed samples (index in the whole run, why), in order.
    pub failed: Vec<(usize, String)>,
}

const MAGIC: &str = "hhra-review-raw 1";
/// The prefix of a failed sample's header line.
const FAIL: &str = "fail ";

impl RawSamples {
    /// The raw samples of `samples`, the solved samples of `range` of a run of `total`.
    pub fn of(
        condition: String,
        fingerprint: u64,
        total: usize,
        range: Range<usize>,
        samples: &Samples,
    ) -> Self {
        let columns = samples.t.len() + Metric::COUNT;
        let mut values = Vec::with_capacity(range.len() * columns);
        let mut solved = samples.phi2.iter().zip(&samples.metrics);
        let mut failed = samples.failed.iter().map(|(s, _)| *s).peekable();
        for s in range.clone() {
            if failed.next_if_eq(&s).is_some() {
                values.extend(std::iter::repeat_n(f64::NAN, columns));
            } else if let Some((phi, m)) = solved.next() {
                values.extend_from_slice(phi);
                values.extend_from_slice(m);
            }
        }
        RawSamples {
            condition,
            fingerprint,
            total,
            samples: range,
            t: samples.t.clone(),
            values,
            failed: samples.failed.clone(),
        }
    }

    /// Output columns per sample: φ2 at each output time, then the metrics.
    pub fn columns(&self) -> usize {
        self.t.len() + Metric::COUNT
    }

    /// The samples as [`crate::sampling::run`] returns them.
    pub fn to_samples(&self) -> Samples {
        let (nt, columns) = (self.t.len(), self.columns());
        let mut samples = Samples {
            t: self.t.clone(),
            phi2: Vec::new(),
            metrics: Vec::new(),
            failed: self.failed.clone(),
        };
        let mut failed = self.failed.iter().map(|(s, _)| *s).peekable();
        for (row, s) in self.values.chunks_exact(columns).zip(self.samples.clone()) {
            if failed.next_if_eq(&s).is_none() {
                samples.phi2.push(row[..nt].to_vec());
                samples.metrics.push(std::array::from_fn(|i| row[nt + i]));
            }
        }
        samples
    }

    /// Whether `other` holds bitwise the same samples (NaN equal to itself).
    pub fn same_bits(&self, other: &RawSamples) -> bool {
        (
            &self.condition,
            self.fingerprint,
            self.total,
            &self.samples,
            &self.failed,
        ) == (
            &other.condition,
            other.fingerprint,
            other.total,
            &other.samples,
            &other.failed,
        ) && same_bits(&self.t, &other.t)
            && same_bits(&self.values, &other.values)
    }

    /// The file name of shard `k` of `n` of the condition with id `condition`.
    pub fn file_name(condition: &str, k: usize, n: usize) -> String {
        format!("review_raw_{condition}_{k}of{n}.bin")
    }

    /// The condition id in a name that [`RawSamples::file_name`] wrote (`None` for any
    /// other name), so that a merge reads only the conditions it is asked for.
    pub fn condition_of(path: &std::path::Path) -> Option<String> {
        let name = path.file_name()?.to_str()?;
        let (condition, shard) = name
            .strip_prefix("review_raw_")?
            .strip_suffix(".bin")?
            .rsplit_once('_')?;
        let (k, n) = shard.split_once("of")?;
        let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
        (!condition.is_empty() && digits(k) && digits(n)).then(|| condition.to_string())
    }

    /// Joins the shards of one condition's run (any order) into all its samples: refused
    /// unless they have one fingerprint and hold every sample exactly once.
    pub fn merge(mut parts: Vec<RawSamples>) -> Result<RawSamples, Error> {
        parts.sort_by_key(|p| p.samples.start);
        let mut it = parts.into_iter();
        let mut all = it.next().ok_or(Error::Merge("no shards given".into()))?;
        for p in it {
            let same = p.fingerprint == all.fingerprint
                && p.condition == all.condition
                && p.total == all.total
                && p.t
                    .iter()
                    .map(|x| x.to_bits())
                    .eq(all.t.iter().map(|x| x.to_bits()));
            if !same {
                return Err(Error::Merge(format!(
                    "condition {}: the shards come from different runs (parameters, review \
                     file, settings or hhra version differ)",
                    all.condition
                )));
            }
            check_follows(
                &format!("condition {}: samples", all.condition),
                &all.samples,
                &p.samples,
            )?;
            all.samples.end = p.samples.end;
            all.values.extend(p.values);
            all.failed.extend(p.failed);
        }
        check_whole(
            &format!("condition {}: samples", all.condition),
            &all.samples,
            all.total,
        )?;
        Ok(all)
    }

    /// Writes the raw file.
    pub fn write(&self, path: &Path) -> Result<(), Error> {
        let mut header = format!(
            "{MAGIC}\ncondition = {}\nfingerprint = {}\ntotal = {}\nsamples = {}..{}\ntimes = {}\nfailed = {}\n",
            self.condition,
            self.fingerprint,
            self.total,
            self.samples.start,
            self.samples.end,
            self.t.len(),
            self.failed.len(),
        );
        for (s, why) in &self.failed {
            header += &format!("{FAIL}{s} {}\n", escape(why));
        }
        header += "end\n";
        write_raw(path, &header, &[&self.values, &self.t])
    }

    /// Reads a raw file written by [`RawSamples::write`].
    pub fn read(path: &Path) -> Result<RawSamples, Error> {
        let mut raw = RawParts::read(path, MAGIC, "hhra review --shard", Some(FAIL))?;
        let failed = raw
            .lines
            .iter()
            .map(|l| {
                let (s, why) = l.split_once(' ').unwrap_or((l, ""));
                let s = s
                    .parse::<usize>()
                    .map_err(|_| raw.bad(format!("`{FAIL}{l}` does not start with a sample")))?;
                Ok((s, unescape(why)))
            })
            .collect::<Result<Vec<_>, Error>>()?;
        let samples = raw.range("samples")?;
        let (total, nt, announced) = (
            raw.parse::<usize>("total")?,
            raw.parse::<usize>("times")?,
            raw.parse::<usize>("failed")?,
        );
        if samples.end > total {
            return Err(raw.bad(format!("samples {samples:?} are not inside 0..{total}")));
        }
        if announced != failed.len()
            || failed.windows(2).any(|w| w[0].0 >= w[1].0)
            || failed.iter().any(|(s, _)| !samples.contains(s))
        {
            return Err(raw.bad(format!(
                "the `fail` lines are not the {announced} failed samples of {samples:?}, in order"
            )));
        }
        let (condition, fingerprint) =
            (raw.get("condition")?.to_string(), raw.parse("fingerprint")?);
        let mut values = raw.take_data(samples.len() * (nt + Metric::COUNT) + nt)?;
        let t = values.split_off(samples.len() * (nt + Metric::COUNT));
        Ok(RawSamples {
            condition,
            fingerprint,
            total,
            samples,
            t,
            values,
            failed,
        })
    }
}

/// A reason on one header line: `\` and line breaks escaped.
fn escape(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace('\n', "\\n")
        .replace('\r', "\\r")
}

/// The inverse of [`escape`].
fn unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('n') => out.push('\n'),
            Some('r') => out.push('\r'),
            Some(other) => out.push(other),
            None => out.push('\\'),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reasons_round_trip_through_the_header() {
        for s in ["plain", "a\nb", "back\\slash\\n", "tail\\", "\r\n"] {
            assert_eq!(unescape(&escape(s)), s);
            assert!(!escape(s).contains('\n'));
        }
    }

    #[test]
    fn the_condition_is_read_back_from_the_file_name() {
        for (c, k, n) in [("9", 1, 3), ("user", 12, 12), ("a_b", 2, 40)] {
            let name = RawSamples::file_name(c, k, n);
            let got = RawSamples::condition_of(std::path::Path::new("dir").join(&name).as_path());
            assert_eq!(got.as_deref(), Some(c), "{name}");
        }
        for name in [
            "review_raw_9.bin",
            "review_raw__1of2.bin",
            "review_raw_9_1of.bin",
            "global_raw_9_1of2.bin",
            "review_raw_9_xof2.bin",
        ] {
            assert_eq!(
                RawSamples::condition_of(std::path::Path::new(name)),
                None,
                "{name}"
            );
        }
    }
}
