//! Variance-based (Sobol) indices from the Saltelli design, with the estimators SALib uses
//! (`SALib.analyze.sobol`, calc_second_order = False).
//!
//! **Design** (Saltelli 2002; Saltelli et al. 2010, *Comput. Phys. Commun.* 181, 259–270,
//! §3). Two N × k matrices A and B of independent quasi-random points (the first and the
//! last k coordinates of one 2k-dimensional scrambled Sobol sequence), and for each factor
//! f the matrix A_B^(f): A with the columns of f taken from B. A factor is one input, or a
//! group of inputs that move together. Base sample j gives the rows
//! [A_j, A_B^(1)_j, …, A_B^(k)_j, A_B^(G1)_j, …, B_j] (SALib's layout, groups appended), so
//! N (k + g + 2) model runs.
//!
//! **Estimators** (Saltelli et al. 2010, Table 2 (b) and (f)), with f centred by the mean
//! m of all the design's outputs (as SALib does before estimating) and V the population
//! variance of f(A) ∪ f(B):
//! $$S_i = \frac{1}{V N}\sum_j \bigl(f(B)_j − m\bigr)\bigl(f(A_B^{(i)})_j − f(A)_j\bigr),
//! \qquad S_{T,i} = \frac{1}{2 V N}\sum_j \bigl(f(A)_j − f(A_B^{(i)})_j\bigr)^2$$
//! (the second is Jansen's, 1999). For a group G the same formulas give its closed index
//! S_G = V[E(f | x_G)]/V and its total index: they are the indices of SALib's grouped
//! problem whose groups are G and every other input alone.
//!
//! **Intervals.** R bootstrap resamples of the base samples (with replacement, from a
//! counter-based generator, so they are the same whatever the thread count); the 95%
//! interval is S ± z σ_boot with σ_boot the resamples' standard deviation (ddof 1) and
//! z = Φ⁻¹(0.975), SALib's `S1_conf`. A resample's sums are those above with base sample
//! j counted c_rj times (c_rj: how often it was drawn), so all R resamples' sums are one
//! product of the counts (R × N) and the base samples' terms, computed in cache-sized
//! tiles.
//!
//! A base sample whose outputs are not all finite at an output column (a failed solve, a
//! metric that does not exist) is left out of that column's estimates.
//! An output column whose f(A) ∪ f(B) does not vary (V zero within the rounding of its
//! second moment) has no indices: NaN, not a ratio of rounding errors.

use rayon::prelude::*;

use super::sequence::ScrambledSobol;
use crate::sampling::uniform;
use crate::stats::Z95;

/// The Saltelli design of `base` base samples over `inputs` unit-cube inputs with `groups`
/// (each a set of input positions, at least two) as extra factors.
///
/// The first `individual` inputs are factors alone; the others (a calibrated block's
/// whitened coordinates, [`super::Plan::design`]) enter only through the groups that hold
/// them, so they cost no matrix A_B of their own: N (k' + g + 2) runs with k' individual.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    /// Inputs k (unit-cube coordinates of a point).
    pub inputs: usize,
    /// The leading inputs that are factors alone, k' ≤ k (k without a block).
    pub individual: usize,
    /// Groups of inputs, each an extra factor after the k' individual ones.
    pub groups: Vec<Vec<usize>>,
    /// Base samples N.
    pub base: usize,
}

impl Design {
    /// The design of `inputs` inputs, each a factor alone, and `groups`.
    pub fn new(inputs: usize, groups: Vec<Vec<usize>>, base: usize) -> Self {
        Design {
            inputs,
            individual: inputs,
            groups,
            base,
        }
    }

    /// Rows per base sample: A, the k' + g matrices A_B, B.
    pub fn slots(&self) -> usize {
        self.individual + self.groups.len() + 2
    }

    /// Rows of the whole design, N (k' + g + 2).
    pub fn rows(&self) -> usize {
        self.base * self.slots()
    }

    /// Factors: the k' individual inputs, then the groups.
    pub fn factors(&self) -> usize {
        self.individual + self.groups.len()
    }

    /// Whether input `i` of row slot `slot` comes from B.
    fn takes_b(&self, slot: usize, i: usize) -> bool {
        let k = self.individual;
        slot == self.slots() - 1
            || (i < k && slot == 1 + i)
            || (slot > k && slot <= k + self.groups.len() && self.groups[slot - k - 1].contains(&i))
    }

    /// The unit-cube point of design row `row`.
    pub fn point(&self, seq: &ScrambledSobol, row: usize) -> Vec<f64> {
        let (j, slot) = (row / self.slots(), row % self.slots());
        (0..self.inputs)
            .map(|i| {
                let dim = if self.takes_b(slot, i) {
                    self.inputs + i
                } else {
                    i
                };
                seq.coordinate(j, dim)
            })
            .collect()
    }

    /// The row slots of the individual inputs' matrices A_B^(i), i = 0..k'.
    pub fn input_slots(&self) -> Vec<usize> {
        (1..=self.individual).collect()
    }

    /// The row slot of group `g`'s matrix A_B^(G).
    pub fn group_slot(&self, g: usize) -> usize {
        self.individual + 1 + g
    }

    /// The partition of the inputs into the groups and the ungrouped inputs, in the order
    /// of each part's first input (SALib's order of group names): each part's row slot.
    /// An input past the individual ones is always in a group.
    pub fn partition_slots(&self) -> Vec<usize> {
        let mut slots = Vec::new();
        for i in 0..self.inputs {
            let slot = match self.groups.iter().position(|g| g.contains(&i)) {
                Some(g) => self.group_slot(g),
                None => 1 + i,
            };
            if !slots.contains(&slot) {
                slots.push(slot);
            }
        }
        slots
    }
}

/// One factor's indices at one output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Index {
    /// First-order (closed, for a group) index.
    pub s1: f64,
    /// Its 95% interval.
    pub s1_lo: f64,
    /// Its 95% interval.
    pub s1_hi: f64,
    /// Total index.
    pub st: f64,
    /// Its 95% interval.
    pub st_lo: f64,
    /// Its 95% interval.
    pub st_hi: f64,
}

/// The indices of every output column for the factors of one problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimates {
    /// V of each column (the output's unit squared).
    pub variance: Vec<f64>,
    /// `indices[column][factor]`, factors in the order of the slots asked for.
    pub indices: Vec<Vec<Index>>,
    /// Base samples used at each column (all finite).
    pub used: Vec<usize>,
}

/// The bootstrap resamples: `count` lists of `base` base-sample positions drawn with
/// replacement, from `seed` alone.
pub fn resamples(seed: u64, base: usize, count: usize) -> Vec<Vec<u32>> {
    const STREAM: u64 = 0x5a17_b007;
    (0..count)
        .map(|b| {
            (0..base)
                .map(|m| {
                    let u = uniform(seed, m as u64, STREAM + b as u64);
                    ((u * base as f64) as usize).min(base - 1) as u32
                })
                .collect()
        })
        .collect()
}

/// Sums over base samples for every column: of f(A) − m, f(B) − m and their squares, and
/// per factor of (f(B) − m)(f(A_B) − f(A)) and (f(A) − f(A_B))².
struct Sums {
    n: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    aa: Vec<f64>,
    bb: Vec<f64>,
    first: Vec<Vec<f64>>,
    total: Vec<Vec<f64>>,
}

/// The model outputs of a design: `values[row * columns + column]`.
struct Outputs<'a> {
    design: &'a Design,
    values: &'a [f64],
    columns: usize,
}

impl Outputs<'_> {
    fn row(&self, j: usize, slot: usize) -> &[f64] {
        let r = j * self.design.slots() + slot;
        &self.values[r * self.columns..(r + 1) * self.columns]
    }

    fn sums(
        &self,
        slots: &[usize],
        centre: &[f64],
        valid: &Validity,
        samples: impl Iterator<Item = usize>,
    ) -> Sums {
        let c = self.columns;
        let last = self.design.slots() - 1;
        let mut s = Sums {
            n: vec![0.0; c],
            a: vec![0.0; c],
            b: vec![0.0; c],
            aa: vec![0.0; c],
            bb: vec![0.0; c],
            first: vec![vec![0.0; c]; slots.len()],
            total: vec![vec![0.0; c]; slots.len()],
        };
        let mut db = vec![0.0; c];
        for j in samples {
            let (ya, yb) = (self.row(j, 0), self.row(j, last));
            // a base sample valid at every column (the common case) takes the loops
            // without a test per column, which the compiler vectorises
            let ok = (!valid.full[j]).then(|| &valid.mask[j * c..(j + 1) * c]);
            let keep = |col: usize| ok.is_none_or(|m| m[col]);
            for col in 0..c {
                let w = if keep(col) { 1.0 } else { 0.0 };
                // an invalid column's NaN must not reach the sums: zero its deviations
                let (a, b) = if w == 1.0 {
                    (ya[col] - centre[col], yb[col] - centre[col])
                } else {
                    (0.0, 0.0)
                };
                db[col] = b;
                s.n[col] += w;
                s.a[col] += a;
                s.b[col] += b;
                s.aa[col] += a * a;
                s.bb[col] += b * b;
            }
            for (f, &slot) in slots.iter().enumerate() {
                let yab = self.row(j, slot);
                let (first, total) = (&mut s.first[f], &mut s.total[f]);
                match ok {
                    None => {
                        // iterators rather than indices: no bounds checks, so it vectorises
                        let terms = yab.iter().zip(ya).zip(&db);
                        for ((f, t), ((y, x), b)) in
                            first.iter_mut().zip(total.iter_mut()).zip(terms)
                        {
                            let d = y - x;
                            *f += b * d;
                            *t += d * d;
                        }
                    }
                    Some(m) => {
                        for col in 0..c {
                            if m[col] {
                                let d = yab[col] - ya[col];
                                first[col] += db[col] * d;
                                total[col] += d * d;
                            }
                        }
                    }
                }
            }
        }
        s
    }

    /// [`Outputs::sums`] of every resample of `resamples` at once, by counts: base sample
    /// j drawn c_rj times into resample r adds c_rj times its terms (its f(A) − m, f(B) − m,
    /// their squares and its factors' products), so the sums of all resamples are the
    /// product of the counts (resamples × N) and the base samples' terms (N × terms).
    ///
    /// The product runs in tiles: the terms of a few columns at a time (a block, built
    /// once), [`TILE`] of them by [`ROWS`] base samples at a time, while every resample adds
    /// its counts' share of the tile. A tile is read from the cache by all the resamples,
    /// where a resample's own pass read every row of the design in a random order (measured:
    /// `hhra global --condition 9 --base-samples 4096`, 100 resamples). Each block of
    /// columns is one task: the sums are the same whatever the number of threads. They
    /// differ from a resample's own pass in the order of the additions only (rounding).
    fn resampled_sums(
        &self,
        slots: &[usize],
        centre: &[f64],
        valid: &Validity,
        resamples: &[Vec<u32>],
    ) -> Vec<Sums> {
        let (n, c, r) = (self.design.base, self.columns, resamples.len());
        let terms = 5 + 2 * slots.len();
        let mut counts = vec![0.0; r * n];
        for (counts, drawn) in counts.chunks_exact_mut(n.max(1)).zip(resamples) {
            for &j in drawn {
                counts[j as usize] += 1.0;
            }
        }
        let per_block = (BLOCK_BYTES / (8 * n * terms).max(1)).clamp(1, c.max(1));
        let blocks: Vec<(usize, Vec<f64>)> = (0..c.div_ceil(per_block))
            .into_par_iter()
            .map(|b| {
                let columns = b * per_block..((b + 1) * per_block).min(c);
                (
                    columns.len(),
                    self.block_sums(slots, centre, valid, &counts, columns),
                )
            })
            .collect();
        let f = slots.len();
        (0..r)
            .map(|ri| {
                let mut s = Sums {
                    n: Vec::with_capacity(c),
                    a: Vec::with_capacity(c),
                    b: Vec::with_capacity(c),
                    aa: Vec::with_capacity(c),
                    bb: Vec::with_capacity(c),
                    first: vec![Vec::with_capacity(c); f],
                    total: vec![Vec::with_capacity(c); f],
                };
                for (width, sums) in &blocks {
                    let tiles = (width * terms).div_ceil(TILE);
                    let row = &sums[ri * tiles * TILE..(ri + 1) * tiles * TILE];
                    let term = |k: usize| &row[k * width..(k + 1) * width];
                    s.n.extend_from_slice(term(0));
                    s.a.extend_from_slice(term(1));
                    s.b.extend_from_slice(term(2));
                    s.aa.extend_from_slice(term(3));
                    s.bb.extend_from_slice(term(4));
                    for fi in 0..f {
                        s.first[fi].extend_from_slice(term(5 + fi));
                        s.total[fi].extend_from_slice(term(5 + f + fi));
                    }
                }
                s
            })
            .collect()
    }

    /// The sums of the columns `columns` for every resample (`counts`, resamples × N):
    /// resample r's term k of column c at `[r · tiles · TILE + k · width + c]`.
    fn block_sums(
        &self,
        slots: &[usize],
        centre: &[f64],
        valid: &Validity,
        counts: &[f64],
        columns: std::ops::Range<usize>,
    ) -> Vec<f64> {
        let (n, f, last) = (self.design.base, slots.len(), self.design.slots() - 1);
        let width = columns.len();
        let tiles = (width * (5 + 2 * f)).div_ceil(TILE);
        // the terms, tile after tile, each N rows of TILE (the last padded with zeros)
        let mut t = vec![0.0; tiles * n * TILE];
        for j in 0..n {
            let (ya, yb) = (self.row(j, 0), self.row(j, last));
            let mut put = |k: usize, ci: usize, v: f64| {
                let w = k * width + ci;
                t[((w / TILE) * n + j) * TILE + w % TILE] = v;
            };
            for (ci, col) in columns.clone().enumerate() {
                if !(valid.full[j] || valid.mask[j * self.columns + col]) {
                    continue;
                }
                let (a, b) = (ya[col] - centre[col], yb[col] - centre[col]);
                for (k, v) in [1.0, a, b, a * a, b * b].into_iter().enumerate() {
                    put(k, ci, v);
                }
                for (fi, &slot) in slots.iter().enumerate() {
                    let d = self.row(j, slot)[col] - ya[col];
                    put(5 + fi, ci, b * d);
                    put(5 + f + fi, ci, d * d);
                }
            }
        }
        let resamples = counts.len() / n.max(1);
        let mut sums = vec![0.0; resamples * tiles * TILE];
        for tile in 0..tiles {
            let t = &t[tile * n * TILE..(tile + 1) * n * TILE];
            for j0 in (0..n).step_by(ROWS) {
                let rows = &t[j0 * TILE..(j0 + ROWS).min(n) * TILE];
                for (ri, counts) in counts.chunks_exact(n).enumerate() {
                    let counts = &counts[j0..(j0 + ROWS).min(n)];
                    let at = (ri * tiles + tile) * TILE;
                    let mut acc: [f64; TILE] = sums[at..at + TILE].try_into().expect("a tile");
                    for (&cj, row) in counts.iter().zip(rows.chunks_exact(TILE)) {
                        for (acc, v) in acc.iter_mut().zip(row) {
                            *acc = cj.mul_add(*v, *acc);
                        }
                    }
                    sums[at..at + TILE].copy_from_slice(&acc);
                }
            }
        }
        sums
    }
}

/// The largest share of a second moment that rounding may leave of a zero variance: the
/// sums' relative error is about N·ε (7e-12 at the largest N, 65,536).
const ROUNDING: f64 = 1e-10;

/// The terms a tile of the resamples' sums holds side by side ([`Outputs::resampled_sums`]).
const TILE: usize = 32;

/// The base samples a tile holds: 32 KiB of terms, read from the L1/L2 cache by every
/// resample in turn.
const ROWS: usize = 128;

/// The bytes of terms a block of columns keeps (each block one task).
#[cfg(not(test))]
const BLOCK_BYTES: usize = 8 << 20;
// small enough that the tests' designs span several blocks
#[cfg(test)]
const BLOCK_BYTES: usize = 128 << 10;

/// Which base samples count at which column.
struct Validity {
    /// `mask[j * columns + c]`: all of the problem's rows of base sample j finite at c.
    mask: Vec<bool>,
    /// Whether base sample j counts at every column.
    full: Vec<bool>,
}

impl Sums {
    /// V and the indices (s1, st) per factor and column.
    ///
    /// A variance within the rounding of the second moment it is taken from (a resample
    /// that drew one base sample again and again, a column where one base sample counts)
    /// is no variance: the indices there are NaN, not a ratio of rounding errors.
    fn indices(&self) -> (Vec<f64>, Vec<Vec<(f64, f64)>>) {
        let (var, defined): (Vec<f64>, Vec<bool>) = (0..self.n.len())
            .map(|c| {
                let m = 2.0 * self.n[c];
                let mean = (self.a[c] + self.b[c]) / m;
                let second = (self.aa[c] + self.bb[c]) / m;
                let var = second - mean * mean;
                (var, var > ROUNDING * second)
            })
            .unzip();
        let idx = (0..self.first.len())
            .map(|f| {
                (0..self.n.len())
                    .map(|c| {
                        if !defined[c] {
                            return (f64::NAN, f64::NAN);
                        }
                        let n = self.n[c];
                        (
                            self.first[f][c] / n / var[c],
                            0.5 * self.total[f][c] / n / var[c],
                        )
                    })
                    .collect()
            })
            .collect();
        (var, idx)
    }
}

/// The indices of the factors whose matrices A_B are row slots `slots` (see
/// [`Design::input_slots`], [`Design::partition_slots`]), at every column of `values`
/// (`values[row * columns + column]`, the design's rows in order), with intervals from
/// `resamples` ([`resamples`]).
pub fn estimate(
    design: &Design,
    values: &[f64],
    columns: usize,
    slots: &[usize],
    resamples: &[Vec<u32>],
) -> Estimates {
    estimate_within(design, values, columns, slots, slots, resamples)
}

/// [`estimate`] of the factors `slots` of the problem whose matrices A_B are
/// `problem_slots` (a superset): the problem's rows set the centre m and which base
/// samples count, so the indices are those of that problem (the groups' of the
/// partition, without estimating its single parameters again).
pub fn estimate_within(
    design: &Design,
    values: &[f64],
    columns: usize,
    problem_slots: &[usize],
    slots: &[usize],
    resamples: &[Vec<u32>],
) -> Estimates {
    assert!(
        slots.iter().all(|s| problem_slots.contains(s)),
        "the factors belong to the problem"
    );
    assert_eq!(
        values.len(),
        design.rows() * columns,
        "one value per row and column"
    );
    let out = Outputs {
        design,
        values,
        columns,
    };
    let last = design.slots() - 1;
    let problem: Vec<usize> = std::iter::once(0)
        .chain(problem_slots.iter().copied())
        .chain(std::iter::once(last))
        .collect();
    // a base sample counts at a column where all of the problem's rows are finite
    let mut valid = vec![true; design.base * columns];
    let mut centre = vec![0.0; columns];
    let mut count = vec![0usize; columns];
    for j in 0..design.base {
        let ok = &mut valid[j * columns..(j + 1) * columns];
        for &s in &problem {
            for (v, y) in ok.iter_mut().zip(out.row(j, s)) {
                *v &= y.is_finite();
            }
        }
        for &s in &problem {
            let y = out.row(j, s);
            for c in 0..columns {
                if valid[j * columns + c] {
                    centre[c] += y[c];
                }
            }
        }
        for c in 0..columns {
            count[c] += usize::from(valid[j * columns + c]);
        }
    }
    for c in 0..columns {
        centre[c] /= (count[c] * problem.len()) as f64;
    }
    let full = (0..design.base)
        .map(|j| valid[j * columns..(j + 1) * columns].iter().all(|&v| v))
        .collect();
    let valid = Validity { mask: valid, full };
    let (variance, point) = out.sums(slots, &centre, &valid, 0..design.base).indices();
    let boot: Vec<Vec<Vec<(f64, f64)>>> = out
        .resampled_sums(slots, &centre, &valid, resamples)
        .iter()
        .map(|s| s.indices().1)
        .collect();
    let spread = |f: usize, c: usize, pick: fn(&(f64, f64)) -> f64| {
        let v: Vec<f64> = boot.iter().map(|b| pick(&b[f][c])).collect();
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    };
    let indices = (0..columns)
        .map(|c| {
            (0..slots.len())
                .map(|f| {
                    let (s1, st) = point[f][c];
                    let h1 = Z95 * spread(f, c, |x| x.0);
                    let ht = Z95 * spread(f, c, |x| x.1);
                    Index {
                        s1,
                        s1_lo: s1 - h1,
                        s1_hi: s1 + h1,
                        st,
                        st_lo: st - ht,
                        st_hi: st + ht,
                    }
                })
                .collect()
        })
        .collect();
    Estimates {
        variance,
        indices,
        used: count,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An output whose f(A) and f(B) do not vary (here the same at every base sample, its
    /// f(A_B) another value: V = 0, so no share of it exists) has no indices: NaN, where
    /// the rounding of its sums gave ±1e15 (and at a metric of a small run ±inf and 1e17,
    /// which the figures could not draw), while a varying output beside it keeps finite
    /// ones.
    #[test]
    fn an_output_that_does_not_vary_has_no_indices() {
        let design = Design::new(3, vec![], 64);
        let columns = 2;
        let slots = design.slots();
        let c = 0.1;
        let values: Vec<f64> = (0..design.rows() * columns)
            .map(|i| {
                let (row, col) = (i / columns, i % columns);
                let slot = row % slots;
                if col == 0 {
                    uniform(5, i as u64, 2)
                } else if slot == 0 || slot == slots - 1 {
                    c
                } else {
                    c + 0.5
                }
            })
            .collect();
        let e = estimate(
            &design,
            &values,
            columns,
            &design.input_slots(),
            &resamples(1, 64, 20),
        );
        for i in &e.indices[1] {
            let all = [i.s1, i.s1_lo, i.s1_hi, i.st, i.st_lo, i.st_hi];
            assert!(all.iter().all(|v| v.is_nan()), "{i:?}");
        }
        for i in &e.indices[0] {
            let all = [i.s1, i.s1_lo, i.s1_hi, i.st, i.st_lo, i.st_hi];
            assert!(all.iter().all(|v| v.is_finite()), "{i:?}");
        }
    }

    /// The resamples' sums by counts against each resample's own pass over its draws
    /// (with repeats), on a design whose outputs have failed rows and NaN metrics at some
    /// columns, more base samples than a tile's rows and more columns than a block holds:
    /// a term in the wrong tile, column or resample, a padding read as a term, a count
    /// lost, or an invalid sample counted would each show.
    #[test]
    fn resampled_sums_by_counts_are_each_resamples_own() {
        let design = Design::new(5, vec![vec![1, 3]], 300);
        let columns = 7;
        let mut values: Vec<f64> = (0..design.rows() * columns)
            .map(|i| uniform(9, i as u64, 1) * 3.0 - 1.0)
            .collect();
        // a failed row (every column), and NaN at a few (row, column)s
        let slots = design.slots();
        for c in 0..columns {
            values[(17 * slots + 2) * columns + c] = f64::NAN;
        }
        for (row, c) in [
            (40 * slots, 3),
            (41 * slots + slots - 1, 0),
            (250 * slots + 4, 6),
        ] {
            values[row * columns + c] = f64::NAN;
        }
        let out = Outputs {
            design: &design,
            values: &values,
            columns,
        };
        let slots_asked = [1, 2, 4, design.group_slot(0)];
        let centre: Vec<f64> = (0..columns).map(|c| 0.1 * c as f64).collect();
        let mut mask = vec![true; design.base * columns];
        for j in 0..design.base {
            for c in 0..columns {
                mask[j * columns + c] = (0..slots).all(|s| out.row(j, s)[c].is_finite());
            }
        }
        let full = (0..design.base)
            .map(|j| mask[j * columns..(j + 1) * columns].iter().all(|&v| v))
            .collect();
        let valid = Validity { mask, full };
        let boot = resamples(4, design.base, 13);
        let by_counts = out.resampled_sums(&slots_asked, &centre, &valid, &boot);
        assert_eq!(by_counts.len(), boot.len());
        let close = |a: &[f64], b: &[f64], what: &str| {
            assert_eq!(a.len(), columns, "{what}");
            for (x, y) in a.iter().zip(b) {
                assert!(
                    (x - y).abs() <= 1e-12 * (1.0 + y.abs()),
                    "{what}: {x} against {y}"
                );
            }
        };
        for (r, (s, drawn)) in by_counts.iter().zip(&boot).enumerate() {
            let own = out.sums(
                &slots_asked,
                &centre,
                &valid,
                drawn.iter().map(|&j| j as usize),
            );
            close(&s.n, &own.n, &format!("resample {r}: n"));
            close(&s.a, &own.a, &format!("resample {r}: a"));
            close(&s.b, &own.b, &format!("resample {r}: b"));
            close(&s.aa, &own.aa, &format!("resample {r}: aa"));
            close(&s.bb, &own.bb, &format!("resample {r}: bb"));
            for f in 0..slots_asked.len() {
                close(
                    &s.first[f],
                    &own.first[f],
                    &format!("resample {r}: first {f}"),
                );
                close(
                    &s.total[f],
                    &own.total[f],
                    &format!("resample {r}: total {f}"),
                );
            }
        }
    }
}
