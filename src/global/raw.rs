//! The raw outputs of a global analysis, or of one shard of it, and their file.
//!
//! A raw file is a text header (`key = value` lines between `hhra-global-raw 1` and
//! `end`) followed by little-endian f64 blocks: the rows' outputs (φ2 at each output time,
//! then the metrics), the DGSM points' gradients (time-major, then input), the output
//! times, the inputs' Poincaré constants, and the nominal shares of φ2 and of the metrics.
//! Numbers round-trip bit for bit, so merged shards are the single run's raw outputs.

use std::ops::Range;
use std::path::Path;

use super::sobol::Design;
use crate::error::Error;
use crate::metrics::Metric;
use crate::shard::{RawParts, same_bits, write_raw};

/// The raw outputs of a run's slice (all of it for a whole run or merged shards).
#[derive(Debug, Clone, PartialEq)]
pub struct Raw {
    /// Table 2's condition.
    pub condition: usize,
    /// [`super::Plan::fingerprint`] of the plan that computed it.
    pub fingerprint: u64,
    /// Output times of φ2 (s).
    pub t: Vec<f64>,
    /// The Saltelli design.
    pub design: Design,
    /// The factors' names.
    pub factors: Vec<String>,
    /// The design's rows held.
    pub rows: Range<usize>,
    /// `values[(row − rows.start) · columns + column]`, columns φ2(t) then the metrics;
    /// NaN for a failed row.
    pub values: Vec<f64>,
    /// Failed rows.
    pub failed: usize,
    /// DGSM points of the whole run.
    pub dgsm_points: usize,
    /// The DGSM points held.
    pub dgsm_rows: Range<usize>,
    /// ∂φ2/∂α_i, `[(point − dgsm_rows.start) · T · k + time · k + input]`; NaN for a
    /// failed point.
    pub gradients: Vec<f64>,
    /// Failed DGSM points.
    pub dgsm_failed: usize,
    /// Bootstrap resamples.
    pub resamples: usize,
    /// The seed (of the scramble and the resamples).
    pub seed: u64,
    /// Poincaré constants of the inputs.
    pub poincare: Vec<f64>,
    /// Nominal first-order shares of φ2, `[time][factor]`.
    pub phi2_share: Vec<Vec<f64>>,
    /// Nominal first-order shares of the metrics, `[metric][factor]`.
    pub metric_share: Vec<Vec<f64>>,
}

const MAGIC: &str = "hhra-global-raw 1";

impl Raw {
    /// Whether `other` holds bitwise the same raw outputs (NaN equal to itself, unlike
    /// `==`).
    pub fn same_bits(&self, other: &Raw) -> bool {
        let numbers = |r: &Raw| {
            [
                r.values.clone(),
                r.gradients.clone(),
                r.t.clone(),
                r.poincare.clone(),
                r.phi2_share.concat(),
                r.metric_share.concat(),
            ]
        };
        let (a, b) = (numbers(self), numbers(other));
        a.iter().zip(&b).all(|(x, y)| same_bits(x, y))
            && (
                self.condition,
                self.fingerprint,
                &self.design,
                &self.factors,
                &self.rows,
            ) == (
                other.condition,
                other.fingerprint,
                &other.design,
                &other.factors,
                &other.rows,
            )
            && (
                self.failed,
                self.dgsm_points,
                &self.dgsm_rows,
                self.dgsm_failed,
            ) == (
                other.failed,
                other.dgsm_points,
                &other.dgsm_rows,
                other.dgsm_failed,
            )
            && (self.resamples, self.seed) == (other.resamples, other.seed)
    }
}

impl Raw {
    /// Output columns per row: φ2 at each output time, then the metrics.
    pub fn columns(&self) -> usize {
        self.t.len() + Metric::COUNT
    }

    /// Whether this holds every row and every DGSM point of its run.
    pub fn is_complete(&self) -> bool {
        self.rows == (0..self.design.rows()) && self.dgsm_rows == (0..self.dgsm_points)
    }

    pub(crate) fn check_complete(&self) -> Result<(), Error> {
        if self.is_complete() {
            Ok(())
        } else {
            Err(Error::Merge(format!(
                "condition {}: rows {:?} of 0..{} and DGSM points {:?} of 0..{} only; merge every shard first",
                self.condition,
                self.rows,
                self.design.rows(),
                self.dgsm_rows,
                self.dgsm_points
            )))
        }
    }

    /// The file name of shard `k` of `n` of condition `condition`.
    pub fn file_name(condition: usize, k: usize, n: usize) -> String {
        format!("global_raw_{condition}_{k}of{n}.bin")
    }

    /// Joins the shards of one run (any order) into its complete raw outputs: refused
    /// unless they have one fingerprint and cover every row and DGSM point exactly once.
    pub fn merge(mut parts: Vec<Raw>) -> Result<Raw, Error> {
        parts.sort_by_key(|p| (p.rows.start, p.dgsm_rows.start));
        let mut it = parts.into_iter();
        let mut all = it.next().ok_or(Error::Merge("no shards given".into()))?;
        for p in it {
            let same = p.fingerprint == all.fingerprint
                && p.condition == all.condition
                && p.design == all.design
                && p.dgsm_points == all.dgsm_points;
            if !same {
                return Err(Error::Merge(format!(
                    "condition {} and {}: the shards come from different runs (parameters, review file, settings or hhra version differ)",
                    all.condition, p.condition
                )));
            }
            let nominal = same_bits(&p.t, &all.t)
                && same_bits(&p.poincare, &all.poincare)
                && same_bits(&p.phi2_share.concat(), &all.phi2_share.concat())
                && same_bits(&p.metric_share.concat(), &all.metric_share.concat());
            if !nominal {
                return Err(Error::Merge(format!(
                    "condition {}: the shards' nominal results differ (computed on different machines' arithmetic?)",
                    all.condition
                )));
            }
            if p.rows.start != all.rows.end || p.dgsm_rows.start != all.dgsm_rows.end {
                return Err(Error::Merge(format!(
                    "condition {}: rows {:?} do not follow {:?} (a shard is missing or given twice)",
                    all.condition, p.rows, all.rows
                )));
            }
            all.rows.end = p.rows.end;
            all.dgsm_rows.end = p.dgsm_rows.end;
            all.values.extend(p.values);
            all.gradients.extend(p.gradients);
            all.failed += p.failed;
            all.dgsm_failed += p.dgsm_failed;
        }
        all.check_complete()?;
        Ok(all)
    }

    /// Writes the raw file.
    pub fn write(&self, path: &Path) -> Result<(), Error> {
        let d = &self.design;
        let groups: Vec<String> = d
            .groups
            .iter()
            .map(|g| g.iter().map(usize::to_string).collect::<Vec<_>>().join(","))
            .collect();
        // only a design with a calibrated block says how many inputs are factors alone
        let individual = if d.individual == d.inputs {
            String::new()
        } else {
            format!("individual = {}\n", d.individual)
        };
        let header = format!(
            "{MAGIC}\ncondition = {}\nfingerprint = {}\nbase = {}\ninputs = {}\n{individual}groups = {}\nfactors = {}\nrows = {}..{}\nfailed = {}\ndgsm_points = {}\ndgsm_rows = {}..{}\ndgsm_failed = {}\nresamples = {}\nseed = {}\ntimes = {}\nend\n",
            self.condition,
            self.fingerprint,
            d.base,
            d.inputs,
            groups.join(";"),
            self.factors.join(","),
            self.rows.start,
            self.rows.end,
            self.failed,
            self.dgsm_points,
            self.dgsm_rows.start,
            self.dgsm_rows.end,
            self.dgsm_failed,
            self.resamples,
            self.seed,
            self.t.len(),
        );
        let (phi2_share, metric_share) = (self.phi2_share.concat(), self.metric_share.concat());
        write_raw(
            path,
            &header,
            &[
                &self.values,
                &self.gradients,
                &self.t,
                &self.poincare,
                &phi2_share,
                &metric_share,
            ],
        )
    }

    /// Reads a raw file written by [`Raw::write`].
    pub fn read(path: &Path) -> Result<Raw, Error> {
        let mut raw = RawParts::read(path, MAGIC, "hhra global --shard", None)?;
        let bad = |reason: String| raw.bad(reason);
        let num = |k: &str| raw.parse::<usize>(k);
        let get = |k: &str| raw.get(k);
        let range = |k: &str| raw.range(k);
        let groups: Vec<Vec<usize>> = get("groups")?
            .split(';')
            .filter(|g| !g.is_empty())
            .map(|g| {
                g.split(',')
                    .map(|i| i.parse().map_err(|_| bad("`groups` is malformed".into())))
                    .collect()
            })
            .collect::<Result<_, _>>()?;
        let inputs = num("inputs")?;
        let individual = if raw.has("individual") {
            num("individual")?
        } else {
            inputs
        };
        if individual > inputs || groups.iter().flatten().any(|&i| i >= inputs) {
            return Err(bad(format!(
                "`individual` or `groups` name inputs past the {inputs} there are"
            )));
        }
        let design = Design {
            inputs,
            individual,
            groups,
            base: num("base")?,
        };
        let factors: Vec<String> = get("factors")?.split(',').map(str::to_string).collect();
        let (rows, dgsm_rows, nt) = (range("rows")?, range("dgsm_rows")?, num("times")?);
        let columns = nt + Metric::COUNT;
        // the DGSM's inputs are the individual ones
        let k = design.individual;
        let f = factors.len();
        let sizes = [
            rows.len() * columns,
            dgsm_rows.len() * nt * k,
            nt,
            k,
            nt * f,
            Metric::COUNT * f,
        ];
        let total: usize = sizes.iter().sum();
        let (condition, fingerprint, failed) =
            (num("condition")?, raw.parse("fingerprint")?, num("failed")?);
        let (dgsm_points, dgsm_failed) = (num("dgsm_points")?, num("dgsm_failed")?);
        let (resamples, seed) = (num("resamples")?, raw.parse("seed")?);
        let mut numbers = raw.take_data(total)?.into_iter();
        let mut block = |n: usize| numbers.by_ref().take(n).collect::<Vec<f64>>();
        let values = block(sizes[0]);
        let gradients = block(sizes[1]);
        let t = block(sizes[2]);
        let poincare = block(sizes[3]);
        let phi2_share = block(sizes[4])
            .chunks(f.max(1))
            .map(<[f64]>::to_vec)
            .collect();
        let metric_share = block(sizes[5])
            .chunks(f.max(1))
            .map(<[f64]>::to_vec)
            .collect();
        Ok(Raw {
            condition,
            fingerprint,
            t,
            design,
            factors,
            rows,
            values,
            failed,
            dgsm_points,
            dgsm_rows,
            gradients,
            dgsm_failed,
            resamples,
            seed,
            poincare,
            phi2_share,
            metric_share,
        })
    }
}
