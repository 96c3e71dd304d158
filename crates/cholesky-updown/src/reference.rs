//! A reference sparse Cholesky of `K`: faer's own (its symbolic analysis, numeric
//! factorisation and triangular solves), independent of this crate's panels, factor,
//! up/downdates and solves. The crate's tests and benchmark compare against it; it is
//! public so that users can do the same.

use faer::MatMut;
use faer::linalg::solvers::SolveCore;
use faer::sparse::linalg::solvers::Llt;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};

use crate::factor::UpdownError;
use crate::sparse::CsrMatrix;

/// faer's sparse Cholesky factor of a matrix.
pub struct FaerCholesky {
    n: usize,
    llt: Llt<usize, f64>,
}

impl std::fmt::Debug for FaerCholesky {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FaerCholesky")
            .field("n", &self.n)
            .finish_non_exhaustive()
    }
}

impl FaerCholesky {
    /// Factors `k` (full symmetric CSR, read as the lower triangle of its CSC view).
    ///
    /// # Errors
    /// [`UpdownError::Faer`] when faer's factorisation fails (not positive definite, out
    /// of memory).
    pub fn new(k: &CsrMatrix) -> Result<Self, UpdownError> {
        let n = k.nrows;
        let row_idx: Vec<usize> = k.col_idx.iter().map(|&c| c as usize).collect();
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(n, n, &k.row_ptr, None, &row_idx),
            &k.values,
        );
        let llt = a
            .sp_cholesky(faer::Side::Lower)
            .map_err(|e| UpdownError::Faer(format!("{e:?}")))?;
        Ok(Self { n, llt })
    }

    /// Solves `K x = b` in place.
    ///
    /// # Errors
    /// [`UpdownError::DimensionMismatch`] when `b` has the wrong length.
    pub fn solve_in_place(&self, b: &mut [f64]) -> Result<(), UpdownError> {
        if b.len() != self.n {
            return Err(UpdownError::DimensionMismatch {
                what: "rhs",
                expected: self.n,
                got: b.len(),
            });
        }
        self.llt.solve_in_place_with_conj(
            faer::Conj::No,
            MatMut::from_column_major_slice_mut(b, self.n, 1),
        );
        Ok(())
    }
}

/// Solves `k x = b` in place with a fresh [`FaerCholesky`].
///
/// # Errors
/// As [`FaerCholesky::new`] and [`FaerCholesky::solve_in_place`].
pub fn solve(k: &CsrMatrix, b: &mut [f64]) -> Result<(), UpdownError> {
    FaerCholesky::new(k)?.solve_in_place(b)
}
