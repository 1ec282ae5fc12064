//! The Monte Carlo samples of a frequency review, or of one shard of them, and their file
//! (`hhra frequency --review … --shard K/N`, joined by `hhra frequency merge`).
//!
//! A sample is defined by the seed and its index alone ([`crate::sampling::draw`]) and
//! solved on its own, so a shard holds any contiguous slice ([`crate::shard::Shard`]'s
//! part of the samples) and its values are bitwise the single run's. The merge recomputes
//! the nominal response, its sensitivities and the first-order band (a few dozen sine
//! solves) and reads the samples. A raw file is a text header (`key = value` lines between
//! `hhra-frequency-raw 1` and `end`, with a `fail <sample>` line per sample whose solve
//! failed) followed by little-endian f64: each sample's judged metrics
//! ([`super::review::JUDGED`]'s order; NaN where it failed or its crossing left the grid).

use std::ops::Range;
use std::path::Path;

use super::review::JUDGED;
use crate::error::Error;
use crate::shard::{RawParts, check_follows, check_whole, same_bits, write_raw};

/// The frequency review's Monte Carlo samples of a run's slice (all of it for a whole run
/// or merged shards).
#[derive(Debug, Clone, PartialEq)]
pub struct FrequencySamples {
    /// [`super::review::FrequencyPlan::fingerprint`] of the plan that drew them.
    pub fingerprint: u64,
    /// The samples of the whole run.
    pub total: usize,
    /// The samples held.
    pub samples: Range<usize>,
    /// Each sample's judged metrics, in order; NaN where it has none.
    pub values: Vec<[f64; 3]>,
    /// The samples whose solve failed (index in the whole run), in order.
    pub failed: Vec<usize>,
}

const MAGIC: &str = "hhra-frequency-raw 1";
/// The prefix of a failed sample's header line.
const FAIL: &str = "fail ";

impl FrequencySamples {
    /// The file name of shard `k` of `n`.
    pub fn file_name(k: usize, n: usize) -> String {
        format!("frequency_raw_{k}of{n}.bin")
    }

    /// Each sample's metrics, `None` where its solve failed.
    pub fn solved(&self) -> Vec<Option<[f64; 3]>> {
        let mut failed = self.failed.iter().copied().peekable();
        self.samples
            .clone()
            .zip(&self.values)
            .map(|(s, v)| failed.next_if_eq(&s).is_none().then_some(*v))
            .collect()
    }

    /// Whether `other` holds bitwise the same samples (NaN equal to itself).
    pub fn same_bits(&self, other: &FrequencySamples) -> bool {
        (self.fingerprint, self.total, &self.samples, &self.failed)
            == (
                other.fingerprint,
                other.total,
                &other.samples,
                &other.failed,
            )
            && same_bits(self.values.as_flattened(), other.values.as_flattened())
    }

    /// Joins the shards of one run (any order) into all its samples: refused unless they
    /// have one fingerprint and hold every sample exactly once.
    pub fn merge(mut parts: Vec<FrequencySamples>) -> Result<FrequencySamples, Error> {
        parts.sort_by_key(|p| p.samples.start);
        let mut it = parts.into_iter();
        let mut all = it.next().ok_or(Error::Merge("no shards given".into()))?;
        for p in it {
            if (p.fingerprint, p.total) != (all.fingerprint, all.total) {
                return Err(Error::Merge(
                    "the frequency shards come from different runs (parameters, review file, \
                     settings or hhra version differ)"
                        .into(),
                ));
            }
            check_follows("frequency samples", &all.samples, &p.samples)?;
            all.samples.end = p.samples.end;
            all.values.extend(p.values);
            all.failed.extend(p.failed);
        }
        check_whole("frequency samples", &all.samples, all.total)?;
        Ok(all)
    }

    /// Writes the raw file.
    pub fn write(&self, path: &Path) -> Result<(), Error> {
        let mut header = format!(
            "{MAGIC}\nfingerprint = {}\ntotal = {}\nsamples = {}..{}\nmetrics = {}\nfailed = {}\n",
            self.fingerprint,
            self.total,
            self.samples.start,
            self.samples.end,
            JUDGED.join(","),
            self.failed.len(),
        );
        for s in &self.failed {
            header += &format!("{FAIL}{s}\n");
        }
        header += "end\n";
        write_raw(path, &header, &[self.values.as_flattened()])
    }

    /// Reads a raw file written by [`FrequencySamples::write`].
    pub fn read(path: &Path) -> Result<FrequencySamples, Error> {
        let mut raw = RawParts::read(path, MAGIC, "hhra frequency --shard", Some(FAIL))?;
        let failed = raw
            .lines
            .iter()
            .map(|l| {
                l.parse::<usize>()
                    .map_err(|_| raw.bad(format!("`{FAIL}{l}` is not a sample")))
            })
            .collect::<Result<Vec<_>, Error>>()?;
        let samples = raw.range("samples")?;
        let (total, announced) = (raw.parse::<usize>("total")?, raw.parse::<usize>("failed")?);
        if samples.end > total {
            return Err(raw.bad(format!("samples {samples:?} are not inside 0..{total}")));
        }
        if raw.get("metrics")? != JUDGED.join(",") {
            return Err(raw.bad(format!(
                "its metrics are `{}`, not {}",
                raw.get("metrics")?,
                JUDGED.join(",")
            )));
        }
        if announced != failed.len()
            || failed.windows(2).any(|w| w[0] >= w[1])
            || failed.iter().any(|s| !samples.contains(s))
        {
            return Err(raw.bad(format!(
                "the `fail` lines are not the {announced} failed samples of {samples:?}, in order"
            )));
        }
        let fingerprint = raw.parse("fingerprint")?;
        let data = raw.take_data(samples.len() * JUDGED.len())?;
        let values = data
            .chunks_exact(JUDGED.len())
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        Ok(FrequencySamples {
            fingerprint,
            total,
            samples,
            values,
            failed,
        })
    }
}
