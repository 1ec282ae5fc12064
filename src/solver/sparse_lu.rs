//! The Newton matrix I − hγJ of the implicit method, as a `faer` sparse matrix.
//!
//! The sparsity pattern (that of J plus the diagonal) and its symbolic LU are computed once,
//! when the matrix is built; [`NewtonMatrix::factorize`] redoes only the numeric LU. The
//! scratch memory is allocated once and reused, so the hot loop allocates nothing.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::mat::MatMut;
use faer::sparse::linalg::lu::{NumericLu, SymbolicLu, factorize_symbolic_lu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, Par};

use crate::error::SolveError;

/// I − hγJ with a fixed pattern, its symbolic LU and its latest numeric LU.
pub struct NewtonMatrix {
    structure: SymbolicSparseColMat<usize>,
    values: Vec<f64>,
    /// Position in `values` of each Jacobian pattern entry.
    jac_pos: Vec<usize>,
    /// Position in `values` of each diagonal entry.
    diag_pos: Vec<usize>,
    symbolic: SymbolicLu<usize>,
    numeric: NumericLu<usize, f64>,
    factor_scratch: MemBuffer,
    solve_scratch: MemBuffer,
    solve_cols: usize,
    factorized: bool,
}

impl std::fmt::Debug for NewtonMatrix {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NewtonMatrix")
            .field("n", &self.diag_pos.len())
            .field("nnz", &self.values.len())
            .field("factorized", &self.factorized)
            .finish()
    }
}

/// The CSC pattern of (row, col) entries (duplicates merged), and the entries in storage
/// order, so that `values[k]` belongs to `entries[k]`.
pub(crate) fn csc_pattern(
    nrows: usize,
    ncols: usize,
    entries: &[(usize, usize)],
) -> (SymbolicSparseColMat<usize>, Vec<(usize, usize)>) {
    let mut by_col: Vec<(usize, usize)> = entries.iter().map(|&(r, c)| (c, r)).collect();
    by_col.sort_unstable();
    by_col.dedup();
    let mut col_ptr = vec![0usize; ncols + 1];
    for &(c, _) in &by_col {
        col_ptr[c + 1] += 1;
    }
    for c in 0..ncols {
        col_ptr[c + 1] += col_ptr[c];
    }
    let row_idx = by_col.iter().map(|&(_, r)| r).collect();
    let ordered = by_col.iter().map(|&(c, r)| (r, c)).collect();
    (
        SymbolicSparseColMat::new_checked(nrows, ncols, col_ptr, None, row_idx),
        ordered,
    )
}

impl NewtonMatrix {
    /// Builds the pattern of I − hγJ from J's pattern and computes its symbolic LU; a
    /// pattern entry outside the n × n matrix is refused.
    pub fn new(n: usize, jacobian_pattern: &[(usize, usize)]) -> Result<Self, SolveError> {
        if let Some(&(row, col)) = jacobian_pattern.iter().find(|&&(r, c)| r >= n || c >= n) {
            return Err(SolveError::JacobianPattern { row, col, dim: n });
        }
        let with_diagonal: Vec<(usize, usize)> = jacobian_pattern
            .iter()
            .copied()
            .chain((0..n).map(|i| (i, i)))
            .collect();
        let (structure, entries) = csc_pattern(n, n, &with_diagonal);
        // every entry was just put in the pattern, so the search always finds it
        let pos = |r: usize, c: usize| {
            entries
                .iter()
                .position(|e| *e == (r, c))
                .unwrap_or(usize::MAX)
        };
        let jac_pos = jacobian_pattern.iter().map(|&(r, c)| pos(r, c)).collect();
        let diag_pos = (0..n).map(|i| pos(i, i)).collect();
        let symbolic =
            factorize_symbolic_lu(structure.as_ref(), Default::default()).map_err(|e| {
                SolveError::SymbolicLu {
                    dim: n,
                    reason: format!("{e:?}"),
                }
            })?;
        let factor_scratch = MemBuffer::new(
            symbolic.factorize_numeric_lu_scratch::<f64>(Par::Seq, Default::default()),
        );
        let solve_scratch = MemBuffer::new(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq));
        Ok(Self {
            values: vec![0.0; entries.len()],
            structure,
            jac_pos,
            diag_pos,
            symbolic,
            numeric: NumericLu::new(),
            factor_scratch,
            solve_scratch,
            solve_cols: 1,
            factorized: false,
        })
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.values.len()
    }

    /// Sets the matrix to I − hγ·J (J given on its pattern) and factorizes it numerically.
    /// Returns `false` if the matrix is singular.
    pub fn factorize(&mut self, jacobian: &[f64], h_gamma: f64) -> bool {
        self.values.iter_mut().for_each(|v| *v = 0.0);
        for (&p, &j) in self.jac_pos.iter().zip(jacobian) {
            self.values[p] -= h_gamma * j;
        }
        for &p in &self.diag_pos {
            self.values[p] += 1.0;
        }
        let mat = SparseColMatRef::new(self.structure.as_ref(), &self.values);
        let ok = self
            .symbolic
            .factorize_numeric_lu(
                &mut self.numeric,
                mat,
                Par::Seq,
                MemStack::new(&mut self.factor_scratch),
                Default::default(),
            )
            .is_ok();
        self.factorized = ok;
        ok
    }

    /// Solves (I − hγJ) x = b in place.
    pub fn solve_in_place(&mut self, b: &mut [f64]) {
        self.solve_columns_in_place(b, 1);
    }

    /// Solves (I − hγJ) X = B in place for `ncols` right-hand sides stored column-major.
    pub fn solve_columns_in_place(&mut self, b: &mut [f64], ncols: usize) {
        assert!(self.factorized, "solve before a successful factorization");
        let n = self.diag_pos.len();
        if ncols > self.solve_cols {
            self.solve_scratch =
                MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(ncols, Par::Seq));
            self.solve_cols = ncols;
        }
        // `numeric` is the output of `factorize_numeric_lu` with `symbolic` (checked above).
        let lu = faer::sparse::linalg::lu::LuRef::new_unchecked(&self.symbolic, &self.numeric);
        lu.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(b, n, ncols),
            Par::Seq,
            MemStack::new(&mut self.solve_scratch),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_against_dense() {
        // J = [[-2, 1, 0], [0, -3, 4], [5, 0, -1]] on its pattern
        let pattern = [(0, 0), (0, 1), (1, 1), (1, 2), (2, 0), (2, 2)];
        let jac = [-2.0, 1.0, -3.0, 4.0, 5.0, -1.0];
        let mut m = NewtonMatrix::new(3, &pattern).unwrap();
        assert!(m.factorize(&jac, 0.5));
        let x_true = [1.0, -2.0, 3.0];
        // (I - 0.5 J) x
        let dense = [[2.0, -0.5, 0.0], [0.0, 2.5, -2.0], [-2.5, 0.0, 1.5]];
        let mut b: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| dense[i][j] * x_true[j]).sum())
            .collect();
        m.solve_in_place(&mut b);
        for i in 0..3 {
            assert!((b[i] - x_true[i]).abs() < 1e-14);
        }
    }
}
