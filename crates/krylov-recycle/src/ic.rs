//! Threshold incomplete Cholesky IC(ξ), `A ≈ L Lᵀ`, the preconditioner of Algorithm 1.
//!
//! # What ξ means
//! By default the factorisation works on the symmetrically scaled matrix
//! `Ã = D^{-1/2} A D^{-1/2}`, `D = diag(A)` (unit diagonal), and returns the factor of `A`
//! itself, `L = D^{1/2} L̃`. Column `j` of `L̃` is computed left-looking; an off-diagonal
//! entry is dropped when
//!
//! ```text
//! |L̃_ij| < ξ · ‖Ã(j:n, j)‖₁        (i > j)
//! ```
//!
//! with `Ã(j:n, j)` the lower part of column `j` of the (possibly shifted) scaled matrix:
//! the definition of MATLAB `ichol(A, struct('type','ict','droptol',ξ))` applied to `Ã`.
//! The scaling makes the factor independent of the units of the dofs: `IC(S A S) =
//! S IC(A)` for any positive diagonal `S`. It matters for beam lattices, whose rotation
//! and translation dofs differ in scale: on the paper's P0 the unscaled factor breaks
//! down for every ξ ≥ 3e-5 and only succeeds with a shift `α ≈ 1` (1 374 PCG iterations
//! at ξ = 3e-5), the scaled one needs no shift for ξ ≤ 1e-3 (57 iterations at ξ = 1e-3,
//! with nnz(L) = 0.93 nnz(K)). [`IcParams::scaling`] `= false` gives the unscaled rule on
//! `A`. The diagonal is never dropped. `ξ = 0` keeps every entry and gives the exact
//! Cholesky factor (natural ordering). An optional `fill_cap` keeps at most that many
//! off-diagonal entries per column, the largest in magnitude (Lin & Moré's memory bound).
//!
//! # Breakdown
//! A non-positive (or non-finite, or `≤ ε·|a_jj|`) pivot restarts the factorisation of
//! `A + α·diag(A)` with `α = initial_shift`, doubled on each further failure (Manteuffel
//! 1980); the shift used and the number of attempts are reported
//! ([`IncompleteCholesky::shift`], [`IncompleteCholesky::attempts`]). The factor never
//! contains NaN.
//!
//! # Algorithm
//! Left-looking, column by column (Jones & Plassmann 1995; Lin & Moré 1999): each
//! finished column `k` sits in a linked list keyed by the row of its next entry below the
//! current column, so column `j` is updated only by the columns `k` with `L_jk ≠ 0`; the
//! updates are gathered in a dense sparse accumulator with a marker array. Cost is
//! `Σ_j Σ_{k: L_jk≠0} |L(j:n, k)|`, memory `O(n + nnz(L))`. L is stored by columns (CSC,
//! `u32` row indices) with the diagonal apart; both triangular solves walk it by columns.
//!
//! # References
//! - M. T. Jones, P. E. Plassmann, "An improved incomplete Cholesky factorization",
//!   ACM TOMS 21 (1995) 5–17, doi:10.1145/200979.200981.
//! - C.-J. Lin, J. J. Moré, "Incomplete Cholesky factorizations with limited memory",
//!   SIAM J. Sci. Comput. 21 (1999) 24–45, doi:10.1137/S1064827597327334.
//! - T. A. Manteuffel, "An incomplete factorization technique for positive definite
//!   linear systems", Math. Comp. 34 (1980) 473–497, doi:10.2307/2006097.
//! - Y. Saad, *Iterative Methods for Sparse Linear Systems*, 2nd ed., SIAM 2003, §10.4.

use crate::error::{ParamError, SolveError};
use crate::kernels::positive;
use crate::op::Precond;
use crate::params::{count, real};
use cholesky_updown::CsrMatrix;
use cholesky_updown::simd::prefetch_entries;

const NONE: u32 = u32::MAX;
/// How far ahead (in entries of L) the triangular solves prefetch, as the SpMV does.
const PF: usize = 1024;

/// Parameters of [`IncompleteCholesky::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct IcParams {
    /// Drop threshold ξ (see the module doc). Default `1e-3`.
    pub xi: f64,
    /// Maximum off-diagonal entries per column. Default `None`.
    pub fill_cap: Option<usize>,
    /// First diagonal shift α tried after a failed pivot. Default `1e-3`.
    pub initial_shift: f64,
    /// Maximum factorisation attempts (the first is unshifted). Default `40`.
    pub max_attempts: usize,
    /// Factor the unit-diagonal scaling of the matrix (see the module doc). Default
    /// `true`.
    pub scaling: bool,
}

impl Default for IcParams {
    fn default() -> Self {
        Self {
            xi: 1e-3,
            fill_cap: None,
            initial_shift: 1e-3,
            max_attempts: 40,
            scaling: true,
        }
    }
}

impl IcParams {
    /// Checks the numeric fields: finite `xi ≥ 0`, finite `initial_shift > 0`,
    /// `max_attempts ≥ 1`; NaN is never accepted. `fill_cap` takes any value.
    ///
    /// # Errors
    /// [`ParamError`] for the first field out of range.
    pub fn validate(&self) -> Result<(), ParamError> {
        real(
            "xi",
            self.xi,
            "finite xi >= 0",
            self.xi.is_finite() && self.xi >= 0.0,
        )?;
        real(
            "initial_shift",
            self.initial_shift,
            "finite initial_shift > 0",
            self.initial_shift.is_finite() && self.initial_shift > 0.0,
        )?;
        count(
            "max_attempts",
            self.max_attempts,
            "max_attempts >= 1",
            self.max_attempts >= 1,
        )
    }
}

/// The factor L of IC(ξ), applied as `z = (L Lᵀ)⁻¹ r`.
#[derive(Debug, Clone)]
pub struct IncompleteCholesky {
    n: usize,
    /// Off-diagonal part of L by columns.
    col_ptr: Vec<usize>,
    row_idx: Vec<u32>,
    values: Vec<f64>,
    diag: Vec<f64>,
    shift: f64,
    attempts: usize,
}

impl IncompleteCholesky {
    /// Factors the symmetric matrix `a` (only the upper part of each row, `A(j, j:n)` =
    /// `A(j:n, j)ᵀ`, is read).
    ///
    /// # Errors
    /// [`SolveError::InvalidParameter`] for parameters out of range
    /// ([`IcParams::validate`]), [`SolveError::DimensionMismatch`] for a non-square matrix,
    /// [`SolveError::NonFinite`] for a NaN/inf entry, [`SolveError::NotPositiveDefinite`]
    /// when every shift of `max_attempts` failed (e.g. a non-positive diagonal).
    ///
    /// ```
    /// use krylov_recycle::{CsrMatrix, ic::{IcParams, IncompleteCholesky}};
    /// let a = CsrMatrix::from_triplets(2, 2, &[(0, 0, 4.0), (0, 1, 2.0), (1, 0, 2.0), (1, 1, 5.0)]);
    /// let l = IncompleteCholesky::new(&a, &IcParams { xi: 0.0, ..Default::default() }).unwrap();
    /// assert_eq!(l.diagonal(), &[2.0, 2.0]);
    /// ```
    pub fn new(a: &CsrMatrix, params: &IcParams) -> Result<Self, SolveError> {
        params.validate()?;
        if a.nrows != a.ncols {
            return Err(SolveError::DimensionMismatch {
                what: "K columns",
                expected: a.nrows,
                got: a.ncols,
            });
        }
        if let Some(index) = a.first_non_finite() {
            return Err(SolveError::NonFinite { what: "K", index });
        }
        let scale = if params.scaling {
            let d = a.diagonal();
            if let Some(pivot) = d.iter().position(|&v| !positive(v)) {
                return Err(SolveError::NotPositiveDefinite { pivot });
            }
            d.iter().map(|v| 1.0 / v.sqrt()).collect()
        } else {
            Vec::new()
        };
        let mut ws = Workspace::new(a.nrows);
        let mut shift = 0.0;
        let mut last_pivot = 0;
        for attempt in 1..=params.max_attempts.max(1) {
            match factor(a, &scale, params, shift, &mut ws) {
                Ok(mut l) => {
                    l.shift = shift;
                    l.attempts = attempt;
                    l.unscale(&scale);
                    return Ok(l);
                }
                Err(p) => last_pivot = p,
            }
            shift = if shift == 0.0 {
                params.initial_shift
            } else {
                2.0 * shift
            };
        }
        Err(SolveError::NotPositiveDefinite { pivot: last_pivot })
    }

    /// `L = D^{1/2} L̃` from the factor `L̃` of the scaled matrix (`scale` = the
    /// diagonal of `D^{-1/2}`, empty when unscaled).
    fn unscale(&mut self, scale: &[f64]) {
        if scale.is_empty() {
            return;
        }
        for j in 0..self.n {
            self.diag[j] /= scale[j];
            let (lo, hi) = (self.col_ptr[j], self.col_ptr[j + 1]);
            for (v, &i) in self.values[lo..hi].iter_mut().zip(&self.row_idx[lo..hi]) {
                *v /= scale[i as usize];
            }
        }
    }

    /// Dimension.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Nonzeros of L including the diagonal.
    pub fn nnz(&self) -> usize {
        self.values.len() + self.n
    }

    /// The diagonal shift α that succeeded (`A + α·diag(A)` was factored).
    pub fn shift(&self) -> f64 {
        self.shift
    }

    /// Factorisation attempts used (1 when no shift was needed).
    pub fn attempts(&self) -> usize {
        self.attempts
    }

    /// The diagonal of L.
    pub fn diagonal(&self) -> &[f64] {
        &self.diag
    }

    /// L (lower triangular, diagonal included) as a CSR matrix.
    pub fn to_lower_csr(&self) -> CsrMatrix {
        let mut trip = Vec::with_capacity(self.nnz());
        for j in 0..self.n {
            trip.push((j, j, self.diag[j]));
            for p in self.col_ptr[j]..self.col_ptr[j + 1] {
                trip.push((self.row_idx[p] as usize, j, self.values[p]));
            }
        }
        CsrMatrix::from_triplets(self.n, self.n, &trip)
    }

    /// `x ← (L Lᵀ)⁻¹ x`.
    ///
    /// # Panics
    /// If `x.len() != n`.
    #[track_caller]
    pub fn solve_in_place(&self, x: &mut [f64]) {
        assert_eq!(x.len(), self.n);
        // Forward L y = x, by columns (scatter).
        for j in 0..self.n {
            let yj = x[j] / self.diag[j];
            x[j] = yj;
            let (lo, hi) = (self.col_ptr[j], self.col_ptr[j + 1]);
            prefetch_entries(&self.values, &self.row_idx, lo + PF, hi + PF);
            for (&i, &v) in self.row_idx[lo..hi].iter().zip(&self.values[lo..hi]) {
                x[i as usize] -= v * yj;
            }
        }
        // Backward Lᵀ z = y: row j of Lᵀ is column j of L (gather).
        for j in (0..self.n).rev() {
            let (lo, hi) = (self.col_ptr[j], self.col_ptr[j + 1]);
            prefetch_entries(
                &self.values,
                &self.row_idx,
                lo.saturating_sub(PF),
                hi.saturating_sub(PF),
            );
            let mut s = x[j];
            for (&i, &v) in self.row_idx[lo..hi].iter().zip(&self.values[lo..hi]) {
                s -= v * x[i as usize];
            }
            x[j] = s / self.diag[j];
        }
    }
}

impl Precond for IncompleteCholesky {
    fn apply(&self, r: &[f64], z: &mut [f64]) {
        z.copy_from_slice(r);
        self.solve_in_place(z);
    }
}

struct Workspace {
    w: Vec<f64>,
    mark: Vec<u32>,
    list: Vec<u32>,
    cand: Vec<(u32, f64)>,
    head: Vec<u32>,
    next: Vec<u32>,
    pos: Vec<usize>,
}

impl Workspace {
    fn new(n: usize) -> Self {
        Self {
            w: vec![0.0; n],
            mark: vec![NONE; n],
            list: Vec::new(),
            cand: Vec::new(),
            head: vec![NONE; n],
            next: vec![NONE; n],
            pos: vec![0; n],
        }
    }
}

/// The columns of the factor finished so far.
struct Columns {
    col_ptr: Vec<usize>,
    row_idx: Vec<u32>,
    values: Vec<f64>,
    diag: Vec<f64>,
}

/// One factorisation attempt of `S A S + shift·diag(S A S)`, `S = diag(scale)` (the
/// identity when `scale` is empty); `Err(j)` at a failed pivot `j`.
fn factor(
    a: &CsrMatrix,
    scale: &[f64],
    params: &IcParams,
    shift: f64,
    ws: &mut Workspace,
) -> Result<IncompleteCholesky, usize> {
    let n = a.nrows;
    let xi = params.xi.max(0.0);
    let cap = params.fill_cap.unwrap_or(usize::MAX);
    ws.mark.fill(NONE);
    ws.head.fill(NONE);
    let est = a.nnz() / 2 + n;
    let mut l = Columns {
        col_ptr: Vec::with_capacity(n + 1),
        row_idx: Vec::with_capacity(est),
        values: Vec::with_capacity(est),
        diag: vec![0.0; n],
    };
    l.col_ptr.push(0);
    for j in 0..n {
        let (ajj, norm1) = load_column(a, scale, shift, j, ws);
        update_column(j, &l, ws);
        let d = ws.w[j];
        if !(d.is_finite() && d > f64::EPSILON * ajj.abs() && d > 0.0) {
            return Err(j);
        }
        let ljj = d.sqrt();
        l.diag[j] = ljj;
        store_column(j, ljj, xi * norm1, cap, &mut l, ws)?;
    }
    Ok(IncompleteCholesky {
        n,
        col_ptr: l.col_ptr,
        row_idx: l.row_idx,
        values: l.values,
        diag: l.diag,
        shift,
        attempts: 0,
    })
}

/// Loads column `j` of the scaled, shifted matrix, `A(j:n, j) = A(j, j:n)ᵀ`, into the
/// accumulator; returns its (shifted) diagonal and its 1-norm.
fn load_column(
    a: &CsrMatrix,
    scale: &[f64],
    shift: f64,
    j: usize,
    ws: &mut Workspace,
) -> (f64, f64) {
    let Workspace { w, mark, list, .. } = ws;
    let ju = j as u32;
    list.clear();
    let (cols, vals) = a.row(j);
    let start = cols.partition_point(|&c| c < ju);
    let mut ajj = 0.0;
    let mut norm1 = 0.0;
    mark[j] = ju;
    w[j] = 0.0;
    let sj = scale.get(j).copied();
    for (&c, &v) in cols[start..].iter().zip(&vals[start..]) {
        let v = match sj {
            Some(sj) => sj * v * scale[c as usize],
            None => v,
        };
        if c == ju {
            ajj = v * (1.0 + shift);
            w[j] = ajj;
            norm1 += ajj.abs();
        } else {
            mark[c as usize] = ju;
            w[c as usize] = v;
            list.push(c);
            norm1 += v.abs();
        }
    }
    (ajj, norm1)
}

/// Left-looking update of column `j` by the finished columns `k` with `L_jk ≠ 0` (the
/// list of `head[j]`), each of which then moves to the list of its next row.
fn update_column(j: usize, l: &Columns, ws: &mut Workspace) {
    let Workspace {
        w,
        mark,
        list,
        head,
        next,
        pos,
        ..
    } = ws;
    let ju = j as u32;
    let mut k = head[j];
    while k != NONE {
        let ku = k as usize;
        let nk = next[ku];
        let p = pos[ku];
        let end = l.col_ptr[ku + 1];
        let ljk = l.values[p];
        for q in p..end {
            let i = l.row_idx[q];
            let iu = i as usize;
            if mark[iu] != ju {
                mark[iu] = ju;
                w[iu] = 0.0;
                list.push(i);
            }
            w[iu] -= l.values[q] * ljk;
        }
        if p + 1 < end {
            pos[ku] = p + 1;
            let r = l.row_idx[p + 1] as usize;
            next[ku] = head[r];
            head[r] = k;
        }
        k = nk;
    }
}

/// Divides the off-diagonal entries of column `j` by its pivot `ljj`, drops those below
/// `thr`, keeps the `cap` largest, stores them by row and links the column to the list
/// of its first row. `Err(j)` for a non-finite entry.
fn store_column(
    j: usize,
    ljj: f64,
    thr: f64,
    cap: usize,
    l: &mut Columns,
    ws: &mut Workspace,
) -> Result<(), usize> {
    let Workspace {
        w,
        list,
        cand,
        head,
        next,
        pos,
        ..
    } = ws;
    cand.clear();
    for &i in list.iter() {
        let v = w[i as usize] / ljj;
        if !v.is_finite() {
            return Err(j);
        }
        if v.abs() >= thr {
            cand.push((i, v));
        }
    }
    if cand.len() > cap {
        cand.select_nth_unstable_by(cap, |x, y| y.1.abs().total_cmp(&x.1.abs()));
        cand.truncate(cap);
    }
    cand.sort_unstable_by_key(|x| x.0);
    let s = l.row_idx.len();
    for &(i, v) in cand.iter() {
        l.row_idx.push(i);
        l.values.push(v);
    }
    l.col_ptr.push(l.row_idx.len());
    if !cand.is_empty() {
        pos[j] = s;
        let r = cand[0].0 as usize;
        next[j] = head[r];
        head[r] = j as u32;
    }
    Ok(())
}
