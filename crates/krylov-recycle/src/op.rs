//! Operator and preconditioner traits, with implementations for the sparse matrix types
//! users already have ([`CsrMatrix`], sprs `CsMatI`, faer `SparseRowMat`) and the
//! identity / Jacobi preconditioners.
//!
//! Modelled on faer's `matrix_free::LinOp` / `Precond`, without the workspace argument:
//! every operator here is a plain SpMV.

use crate::kernels::Exec;
use cholesky_updown::CsrMatrix;

/// A square linear operator `y = A x`.
pub trait LinOp {
    /// Dimension.
    fn nrows(&self) -> usize;
    /// `y = A x` (overwrites `y`).
    fn apply(&self, x: &[f64], y: &mut [f64]);
    /// `y = A x` using the executor's threads when the operator supports it; the result
    /// must not depend on the thread count. Defaults to [`LinOp::apply`].
    fn apply_exec(&self, x: &[f64], y: &mut [f64], exec: &Exec) {
        let _ = exec;
        self.apply(x, y)
    }
}

/// A preconditioner `z = M⁻¹ r`, M symmetric positive definite.
pub trait Precond {
    /// `z = M⁻¹ r` (overwrites `z`).
    fn apply(&self, r: &[f64], z: &mut [f64]);
}

impl<T: LinOp + ?Sized> LinOp for &T {
    fn nrows(&self) -> usize {
        (**self).nrows()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        (**self).apply(x, y)
    }
    fn apply_exec(&self, x: &[f64], y: &mut [f64], exec: &Exec) {
        (**self).apply_exec(x, y, exec)
    }
}

impl<T: Precond + ?Sized> Precond for &T {
    fn apply(&self, r: &[f64], z: &mut [f64]) {
        (**self).apply(r, z)
    }
}

impl LinOp for CsrMatrix {
    fn nrows(&self) -> usize {
        self.nrows
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.ncols, "x has the wrong length");
        assert_eq!(y.len(), self.nrows, "y has the wrong length");
        crate::kernels::spmv_rows(self, 0, x, y)
    }
    fn apply_exec(&self, x: &[f64], y: &mut [f64], exec: &Exec) {
        exec.spmv(self, x, y)
    }
}

impl<I: sprs::SpIndex, Iptr: sprs::SpIndex> LinOp for sprs::CsMatI<f64, I, Iptr> {
    fn nrows(&self) -> usize {
        self.rows()
    }
    /// CSR: row dots; CSC: column scatter.
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let ip = self.indptr();
        let ip = ip.to_proper();
        let (idx, val) = (self.indices(), self.data());
        if self.is_csr() {
            for (i, yi) in y.iter_mut().enumerate() {
                let mut s = 0.0;
                for p in ip[i].index()..ip[i + 1].index() {
                    s += val[p] * x[idx[p].index()];
                }
                *yi = s;
            }
        } else {
            y.fill(0.0);
            for (j, &xj) in x.iter().enumerate() {
                for p in ip[j].index()..ip[j + 1].index() {
                    y[idx[p].index()] += val[p] * xj;
                }
            }
        }
    }
}

impl<I: faer::Index> LinOp for faer::sparse::SparseRowMatRef<'_, I, f64> {
    fn nrows(&self) -> usize {
        self.symbolic().nrows()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let sym = self.symbolic();
        let (cols, vals) = (sym.col_idx(), self.val());
        for (i, yi) in y.iter_mut().enumerate() {
            let mut s = 0.0;
            for p in sym.row_range(i) {
                s += vals[p] * x[cols[p].zx()];
            }
            *yi = s;
        }
    }
}

impl<I: faer::Index> LinOp for faer::sparse::SparseRowMat<I, f64> {
    fn nrows(&self) -> usize {
        self.symbolic().nrows()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        LinOp::apply(&self.as_ref(), x, y)
    }
}

/// `M = I`.
#[derive(Debug, Clone, Copy, Default)]
pub struct IdentityPrecond;

impl Precond for IdentityPrecond {
    fn apply(&self, r: &[f64], z: &mut [f64]) {
        z.copy_from_slice(r)
    }
}

/// `M = diag(A)`.
#[derive(Debug, Clone)]
pub struct JacobiPrecond {
    inv_diag: Vec<f64>,
}

impl JacobiPrecond {
    /// # Errors
    /// [`crate::SolveError::NotPositiveDefinite`] at the first diagonal entry `≤ 0`.
    pub fn new(a: &CsrMatrix) -> Result<Self, crate::SolveError> {
        let d = a.diagonal();
        Self::from_diagonal(&d)
    }

    /// `M = diag(d)`.
    ///
    /// # Errors
    /// [`crate::SolveError::NotPositiveDefinite`] at the first entry `≤ 0` (or NaN).
    pub fn from_diagonal(d: &[f64]) -> Result<Self, crate::SolveError> {
        if let Some(p) = d.iter().position(|&x| !crate::kernels::positive(x)) {
            return Err(crate::SolveError::NotPositiveDefinite { pivot: p });
        }
        Ok(Self {
            inv_diag: d.iter().map(|x| 1.0 / x).collect(),
        })
    }
}

impl Precond for JacobiPrecond {
    fn apply(&self, r: &[f64], z: &mut [f64]) {
        for ((zi, ri), di) in z.iter_mut().zip(r).zip(&self.inv_diag) {
            *zi = ri * di;
        }
    }
}
