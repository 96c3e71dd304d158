//! Direct solver: faer sparse Cholesky `L Lᵀ` with AMD ordering. The symbolic analysis
//! is done once (the pattern is fixed along the sequence) and only the numeric
//! factorisation is redone for each system; `Par::Seq`, which is faster than faer's
//! rayon path on these matrices.
//!
//! The upper triangle (by columns) of the symmetric CSR matrix is gathered through a
//! position map built once, so a refactorisation costs one gather plus faer's numeric
//! work.

use faer::Par;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};

use crate::error::SolveError;
use cholesky_updown::CsrMatrix;

/// A sparse Cholesky factorisation reused along a sequence of matrices with one pattern.
pub struct DirectSolver {
    n: usize,
    nnz_k: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    map: Vec<usize>,
    vals: Vec<f64>,
    symbolic: SymbolicCholesky<usize>,
    l_vals: Vec<f64>,
    factor_mem: MemBuffer,
    solve_mem: MemBuffer,
    factored: bool,
}

impl std::fmt::Debug for DirectSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DirectSolver")
            .field("n", &self.n)
            .field("nnz_l", &self.l_vals.len())
            .field("factored", &self.factored)
            .finish()
    }
}

impl DirectSolver {
    /// Symbolic analysis of the pattern of `k` (square, symmetric pattern).
    ///
    /// # Errors
    /// [`SolveError::DimensionMismatch`] for a non-square matrix;
    /// [`SolveError::NotPositiveDefinite`] (pivot 0) if faer's analysis fails.
    pub fn new(k: &CsrMatrix) -> Result<Self, SolveError> {
        let n = k.nrows;
        if k.ncols != n {
            return Err(SolveError::DimensionMismatch {
                what: "K columns",
                expected: n,
                got: k.ncols,
            });
        }
        // Upper triangle by columns: column j holds K(i, j), i ≤ j, which by symmetry is
        // the lower part (columns i ≤ j) of CSR row j.
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        let mut map = Vec::new();
        col_ptr.push(0);
        for j in 0..n {
            let (lo, hi) = (k.row_ptr[j], k.row_ptr[j + 1]);
            for p in lo..hi {
                let i = k.col_idx[p] as usize;
                if i <= j {
                    row_idx.push(i);
                    map.push(p);
                }
            }
            col_ptr.push(row_idx.len());
        }
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let symbolic = factorize_symbolic_cholesky(
            sym,
            faer::Side::Upper,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|_| SolveError::NotPositiveDefinite { pivot: 0 })?;
        let factor_mem = MemBuffer::new(
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        );
        let solve_mem = MemBuffer::new(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq));
        let l_vals = vec![0.0; symbolic.len_val()];
        let vals = vec![0.0; map.len()];
        Ok(Self {
            n,
            nnz_k: k.nnz(),
            col_ptr,
            row_idx,
            map,
            vals,
            symbolic,
            l_vals,
            factor_mem,
            solve_mem,
            factored: false,
        })
    }

    /// True when `k` has the pattern analysed by [`DirectSolver::new`] (cheap check on
    /// sizes only).
    pub fn matches(&self, k: &CsrMatrix) -> bool {
        k.nrows == self.n && k.nnz() == self.nnz_k
    }

    /// Nonzeros of L.
    pub fn nnz_l(&self) -> usize {
        self.l_vals.len()
    }

    /// Numeric factorisation of `k` (same pattern).
    ///
    /// # Errors
    /// [`SolveError::NotPositiveDefinite`] with the failed (permuted) pivot.
    pub fn factor(&mut self, k: &CsrMatrix) -> Result<(), SolveError> {
        for (v, &p) in self.vals.iter_mut().zip(&self.map) {
            *v = k.values[p];
        }
        let sym = SymbolicSparseColMatRef::new_checked(
            self.n,
            self.n,
            &self.col_ptr,
            None,
            &self.row_idx,
        );
        let a = SparseColMatRef::new(sym, &self.vals);
        self.factored = false;
        self.symbolic
            .factorize_numeric_llt(
                &mut self.l_vals,
                a,
                faer::Side::Upper,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut self.factor_mem),
                Default::default(),
            )
            .map_err(|e| match e {
                faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => {
                    SolveError::NotPositiveDefinite { pivot: index }
                }
            })?;
        self.factored = true;
        Ok(())
    }

    /// `x ← K⁻¹ x` with the last factorisation.
    ///
    /// # Panics
    /// If no factorisation succeeded or `x.len() != n`.
    #[track_caller]
    pub fn solve_in_place(&mut self, x: &mut [f64]) {
        assert!(self.factored, "DirectSolver::factor must succeed first");
        assert_eq!(x.len(), self.n);
        let llt = LltRef::new(&self.symbolic, &self.l_vals);
        let rhs = faer::MatMut::from_column_major_slice_mut(x, self.n, 1);
        llt.solve_in_place_with_conj(
            faer::Conj::No,
            rhs,
            Par::Seq,
            MemStack::new(&mut self.solve_mem),
        );
    }
}
