//! Compressed sparse row matrices ([`CsrMatrix`]) and the explicit symmetric changes
//! applied to them ([`SymBlock`]).
//!
//! The pattern of a stiffness matrix is fixed along a sequence (a broken bond leaves
//! explicit zeros), so [`CsrMatrix::add_sym_block`] updates values in place and refuses
//! entries outside the pattern. Symmetric matrices store both triangles: the kernels
//! (SpMV) use the full matrix; the incomplete Cholesky reads the upper part of each row
//! (equivalently the lower part of each column), and [`UpdatableCholesky`] reads the
//! same arrays as the lower triangle of the CSC view.
//!
//! # Commentary
//! These two types are the one matrix type and the one change type of the lattice-crack
//! workspace: the beam assembly writes them, the Krylov sequence solvers and this crate's
//! factor read them, with no conversion in between. They live here, at the bottom of the
//! dependency graph, because the factor update is the first consumer of the pair. sprs's
//! `CsMatI` was not chosen as the shared type because a change on a fixed pattern is not
//! one of its operations, and the solvers' kernels index the three arrays directly with
//! `u32` columns; [`CsrMatrix::to_sprs`] and `From<&sprs::CsMatI>` convert for users of
//! sprs.
//!
//! [`UpdatableCholesky`]: crate::UpdatableCholesky

/// Why matrix data were rejected or a change could not be applied.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum MatrixError {
    /// Array lengths are inconsistent with the declared shape.
    #[error("invalid CSR structure: {0}")]
    Structure(String),
    /// Column indices of a row are not strictly increasing or out of range.
    #[error("row {row}: column indices not strictly increasing or out of range")]
    UnsortedRow { row: usize },
    /// A [`SymBlock`] touches an entry outside the fixed pattern.
    #[error("entry ({row}, {col}) is not in the sparsity pattern")]
    NotInPattern { row: usize, col: usize },
    /// A [`SymBlock`] is malformed.
    #[error("invalid block: {0}")]
    InvalidBlock(String),
}

/// What [`CsrMatrix::scan_rows`] found in a range of rows: the first row breaking the
/// row invariants and the index (into `values`) of the first non-finite value.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct RowFaults {
    pub structure: Option<usize>,
    pub non_finite: Option<usize>,
}

impl RowFaults {
    /// The faults of two row ranges together: the first of each kind (`Option::min`
    /// with `None` as absent), so the merge order does not change the result.
    pub fn merge(self, other: Self) -> Self {
        fn first(a: Option<usize>, b: Option<usize>) -> Option<usize> {
            match (a, b) {
                (Some(x), Some(y)) => Some(x.min(y)),
                (x, y) => x.or(y),
            }
        }
        Self {
            structure: first(self.structure, other.structure),
            non_finite: first(self.non_finite, other.non_finite),
        }
    }
}

crate::simd::multiversion!(fn rows_are_clean[](a: &CsrMatrix, rows: std::ops::Range<usize>) -> bool = rows_are_clean_body[]);

/// True when rows `rows` of `a` (header valid) hold no fault of [`CsrMatrix::scan_rows`],
/// in branch-free passes over whole arrays that the compiler vectorises: `row_ptr`
/// non-decreasing and bounded, no descent `col[k] ≥ col[k+1]` inside a row (all descents
/// of the range counted, minus those across a row end), every column `< ncols`, every
/// value finite (an all-ones exponent is NaN or ±∞).
#[inline(always)]
fn rows_are_clean_body(a: &CsrMatrix, rows: std::ops::Range<usize>) -> bool {
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    let ptr = &a.row_ptr[rows.start..=rows.end];
    let nnz = a.col_idx.len();
    let decreasing = ptr[..ptr.len() - 1]
        .iter()
        .zip(&ptr[1..])
        .fold(false, |bad, (x, y)| bad | (x > y));
    if decreasing || ptr[ptr.len() - 1] > nnz {
        return false;
    }
    let (lo, hi) = (ptr[0], ptr[ptr.len() - 1]);
    let cols = &a.col_idx[lo..hi];
    if cols.is_empty() {
        return true;
    }
    let descents = cols[..cols.len() - 1]
        .iter()
        .zip(&cols[1..])
        .fold(0usize, |d, (x, y)| d + usize::from(x >= y));
    // A nonempty row ending at `e` inside the range puts the pair (e − 1, e) across rows.
    let mut across = 0;
    for w in ptr.windows(2) {
        let (b, e) = (w[0], w[1]);
        if b < e && e < hi {
            across += usize::from(a.col_idx[e - 1] >= a.col_idx[e]);
        }
    }
    let max = cols.iter().fold(0u32, |m, &c| m.max(c));
    let bad_value = a.values[lo..hi]
        .iter()
        .fold(false, |bad, v| bad | (v.to_bits() & EXP == EXP));
    descents == across && (max as usize) < a.ncols && !bad_value
}

/// Sparse matrix in compressed sparse row form with `u32` column indices; symmetric
/// matrices store both triangles.
///
/// Invariants (checked by [`CsrMatrix::try_new`] / [`CsrMatrix::validate`]):
/// `row_ptr.len() == nrows + 1`, `row_ptr[0] == 0`, non-decreasing, last equals
/// `col_idx.len() == values.len()`; in each row the columns are strictly increasing and
/// `< ncols`.
#[derive(Debug, Clone, PartialEq)]
pub struct CsrMatrix {
    pub nrows: usize,
    pub ncols: usize,
    pub row_ptr: Vec<usize>,
    pub col_idx: Vec<u32>,
    pub values: Vec<f64>,
}

/// One explicit symmetric change `K ← K + Lᵀ B L` on the dofs `dofs`, with `block` the
/// row-major `dofs.len() × dofs.len()` symmetric matrix B (for a broken bond, B is minus
/// the bond stiffness).
#[derive(Debug, Clone, PartialEq)]
pub struct SymBlock {
    pub dofs: Vec<u32>,
    pub block: Vec<f64>,
}

impl SymBlock {
    /// Creates a change; `block` is row-major `dofs.len()²`.
    ///
    /// # Panics
    /// If `block.len() != dofs.len()²`.
    #[track_caller]
    pub fn new(dofs: Vec<u32>, block: Vec<f64>) -> Self {
        assert_eq!(
            block.len(),
            dofs.len() * dofs.len(),
            "block must be dofs.len()²"
        );
        Self { dofs, block }
    }

    /// Number of dofs touched.
    pub fn len(&self) -> usize {
        self.dofs.len()
    }

    /// True when no dof is touched.
    pub fn is_empty(&self) -> bool {
        self.dofs.is_empty()
    }
}

impl CsrMatrix {
    /// Builds a matrix after checking the CSR invariants.
    ///
    /// # Errors
    /// [`MatrixError::Structure`] for inconsistent lengths, [`MatrixError::UnsortedRow`]
    /// for unsorted, duplicated or out-of-range column indices.
    pub fn try_new(
        nrows: usize,
        ncols: usize,
        row_ptr: Vec<usize>,
        col_idx: Vec<u32>,
        values: Vec<f64>,
    ) -> Result<Self, MatrixError> {
        let m = Self {
            nrows,
            ncols,
            row_ptr,
            col_idx,
            values,
        };
        m.validate()?;
        Ok(m)
    }

    /// Checks the invariants listed on the type.
    ///
    /// # Errors
    /// As [`CsrMatrix::try_new`].
    pub fn validate(&self) -> Result<(), MatrixError> {
        self.validate_header()?;
        match self.scan_rows(0..self.nrows).structure {
            Some(row) => Err(self.row_fault(row)),
            None => Ok(()),
        }
    }

    /// The invariants that do not depend on the rows: the lengths of the three arrays,
    /// `row_ptr[0] == 0`, its last entry, and the column count. With these,
    /// [`CsrMatrix::scan_rows`] can check any range of rows on its own (a parallel
    /// validation splits the rows between threads).
    ///
    /// # Errors
    /// [`MatrixError::Structure`].
    pub fn validate_header(&self) -> Result<(), MatrixError> {
        if self.row_ptr.len() != self.nrows + 1 {
            return Err(MatrixError::Structure(format!(
                "row_ptr has {} entries, expected {}",
                self.row_ptr.len(),
                self.nrows + 1
            )));
        }
        if self.row_ptr[0] != 0 {
            return Err(MatrixError::Structure("row_ptr[0] != 0".into()));
        }
        if self.col_idx.len() != self.values.len() || self.row_ptr[self.nrows] != self.col_idx.len()
        {
            return Err(MatrixError::Structure(format!(
                "row_ptr ends at {}, col_idx has {}, values has {}",
                self.row_ptr[self.nrows],
                self.col_idx.len(),
                self.values.len()
            )));
        }
        if self.ncols > u32::MAX as usize {
            return Err(MatrixError::Structure("more than u32::MAX columns".into()));
        }
        Ok(())
    }

    /// One pass over rows `rows` (of a matrix whose [header](CsrMatrix::validate_header)
    /// is valid): the first row that breaks the row invariants (`row_ptr` decreasing,
    /// columns not strictly increasing or out of range) and the index of the first
    /// non-finite value. The values of a row after a structural fault are not searched.
    ///
    /// # Panics
    /// If `rows` is not within `0..nrows`.
    pub fn scan_rows(&self, rows: std::ops::Range<usize>) -> RowFaults {
        if rows_are_clean(self, rows.clone()) {
            RowFaults::default()
        } else {
            self.scan_rows_one_by_one(rows)
        }
    }

    /// [`CsrMatrix::scan_rows`] row after row, stopping at the first structural fault.
    fn scan_rows_one_by_one(&self, rows: std::ops::Range<usize>) -> RowFaults {
        let mut faults = RowFaults::default();
        for i in rows {
            let (a, b) = (self.row_ptr[i], self.row_ptr[i + 1]);
            // The header bounds the last entry, so `b ≤ nnz` once `a ≤ b` holds for
            // every row before it.
            if a > b || b > self.col_idx.len() {
                faults.structure = Some(i);
                return faults;
            }
            let cols = &self.col_idx[a..b];
            if cols.windows(2).any(|w| w[0] >= w[1])
                || cols.last().is_some_and(|&c| c as usize >= self.ncols)
            {
                faults.structure = Some(i);
                return faults;
            }
            if faults.non_finite.is_none() {
                faults.non_finite = self.values[a..b]
                    .iter()
                    .position(|v| !v.is_finite())
                    .map(|k| a + k);
            }
        }
        faults
    }

    /// The error for a row [`CsrMatrix::scan_rows`] reported as `structure`.
    pub fn row_fault(&self, row: usize) -> MatrixError {
        let (a, b) = (self.row_ptr[row], self.row_ptr[row + 1]);
        if a > b {
            MatrixError::Structure(format!("row_ptr decreases at row {row}"))
        } else if b > self.col_idx.len() {
            MatrixError::Structure(format!(
                "row_ptr[{}] = {b} is past the {} entries",
                row + 1,
                self.col_idx.len()
            ))
        } else {
            MatrixError::UnsortedRow { row }
        }
    }

    /// Builds a matrix from `(row, col, value)` triplets, summing duplicates.
    ///
    /// # Panics
    /// If an index is out of range.
    ///
    /// ```
    /// use cholesky_updown::CsrMatrix;
    /// let a = CsrMatrix::from_triplets(2, 2, &[(0, 0, 2.0), (0, 1, -1.0), (1, 0, -1.0), (1, 1, 2.0), (1, 1, 1.0)]);
    /// assert_eq!(a.get(1, 1), Some(3.0));
    /// ```
    #[track_caller]
    pub fn from_triplets(nrows: usize, ncols: usize, triplets: &[(usize, usize, f64)]) -> Self {
        let mut counts = vec![0usize; nrows + 1];
        for &(i, j, _) in triplets {
            assert!(i < nrows && j < ncols, "triplet ({i}, {j}) out of range");
            counts[i + 1] += 1;
        }
        for i in 0..nrows {
            counts[i + 1] += counts[i];
        }
        let mut next = counts.clone();
        let mut cols = vec![0u32; triplets.len()];
        let mut vals = vec![0.0; triplets.len()];
        for &(i, j, v) in triplets {
            cols[next[i]] = j as u32;
            vals[next[i]] = v;
            next[i] += 1;
        }
        let mut row_ptr = Vec::with_capacity(nrows + 1);
        let mut col_idx = Vec::with_capacity(triplets.len());
        let mut values = Vec::with_capacity(triplets.len());
        row_ptr.push(0);
        let mut perm: Vec<usize> = Vec::new();
        for i in 0..nrows {
            perm.clear();
            perm.extend(counts[i]..counts[i + 1]);
            perm.sort_by_key(|&p| cols[p]);
            for &p in &perm {
                if col_idx.len() > row_ptr[i] && *col_idx.last().unwrap() == cols[p] {
                    *values.last_mut().unwrap() += vals[p];
                } else {
                    col_idx.push(cols[p]);
                    values.push(vals[p]);
                }
            }
            row_ptr.push(col_idx.len());
        }
        Self {
            nrows,
            ncols,
            row_ptr,
            col_idx,
            values,
        }
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.values.len()
    }

    /// Column indices and values of row `i`.
    #[inline]
    pub fn row(&self, i: usize) -> (&[u32], &[f64]) {
        let r = self.row_ptr[i]..self.row_ptr[i + 1];
        (&self.col_idx[r.clone()], &self.values[r])
    }

    /// Position of entry `(i, j)` in `values`, if it is in the pattern.
    #[inline]
    pub fn find(&self, i: usize, j: usize) -> Option<usize> {
        let (a, b) = (self.row_ptr[i], self.row_ptr[i + 1]);
        self.col_idx[a..b]
            .binary_search(&(j as u32))
            .ok()
            .map(|p| a + p)
    }

    /// Value of entry `(i, j)`, `None` when outside the pattern.
    pub fn get(&self, i: usize, j: usize) -> Option<f64> {
        self.find(i, j).map(|p| self.values[p])
    }

    /// The diagonal (0 where the diagonal is not in the pattern).
    pub fn diagonal(&self) -> Vec<f64> {
        (0..self.nrows.min(self.ncols))
            .map(|i| self.get(i, i).unwrap_or(0.0))
            .collect()
    }

    /// The lower triangle (`j ≤ i`) as a new matrix.
    pub fn lower_triangle(&self) -> CsrMatrix {
        self.filter(|i, j| j <= i)
    }

    /// The upper triangle (`j ≥ i`) as a new matrix.
    pub fn upper_triangle(&self) -> CsrMatrix {
        self.filter(|i, j| j >= i)
    }

    fn filter(&self, keep: impl Fn(usize, usize) -> bool) -> CsrMatrix {
        let mut row_ptr = vec![0];
        let mut col_idx = Vec::new();
        let mut values = Vec::new();
        for i in 0..self.nrows {
            let (c, v) = self.row(i);
            for (&j, &x) in c.iter().zip(v) {
                if keep(i, j as usize) {
                    col_idx.push(j);
                    values.push(x);
                }
            }
            row_ptr.push(col_idx.len());
        }
        CsrMatrix {
            nrows: self.nrows,
            ncols: self.ncols,
            row_ptr,
            col_idx,
            values,
        }
    }

    /// True when the pattern is structurally symmetric and `|a_ij − a_ji| ≤
    /// rel_tol·max(|a_ij|, |a_ji|)` for every stored entry (an entry missing on one side
    /// must be zero on the other).
    pub fn is_symmetric(&self, rel_tol: f64) -> bool {
        if self.nrows != self.ncols {
            return false;
        }
        for i in 0..self.nrows {
            let (c, v) = self.row(i);
            for (&j, &x) in c.iter().zip(v) {
                let y = self.get(j as usize, i).unwrap_or(0.0);
                if (x - y).abs() > rel_tol * x.abs().max(y.abs()) {
                    return false;
                }
            }
        }
        true
    }

    /// Index of the first non-finite value, if any.
    pub fn first_non_finite(&self) -> Option<usize> {
        // Called on every system of a sequence: test blocks with a branch-free loop that
        // vectorises (an all-ones exponent is NaN or ±∞), and search only a bad block.
        const EXP: u64 = 0x7ff0_0000_0000_0000;
        const BLOCK: usize = 4096;
        self.values
            .chunks(BLOCK)
            .enumerate()
            .find(|(_, c)| {
                c.iter()
                    .fold(false, |bad, v| bad | (v.to_bits() & EXP == EXP))
            })
            .and_then(|(b, c)| c.iter().position(|v| !v.is_finite()).map(|i| b * BLOCK + i))
    }

    /// Adds the symmetric block in place: `K[d_a, d_b] += B[a, b]`.
    ///
    /// All positions are checked before anything is written, so on error the matrix is
    /// unchanged.
    ///
    /// # Errors
    /// [`MatrixError::InvalidBlock`] for a block of the wrong size or a dof out of range,
    /// [`MatrixError::NotInPattern`] when an entry is outside the fixed pattern.
    ///
    /// ```
    /// use cholesky_updown::{CsrMatrix, SymBlock};
    /// let mut a = CsrMatrix::from_triplets(2, 2, &[(0, 0, 2.0), (0, 1, -1.0), (1, 0, -1.0), (1, 1, 2.0)]);
    /// // Remove the spring between dofs 0 and 1.
    /// a.add_sym_block(&SymBlock::new(vec![0, 1], vec![-1.0, 1.0, 1.0, -1.0])).unwrap();
    /// assert_eq!(a.get(0, 1), Some(0.0));
    /// assert_eq!(a.get(0, 0), Some(1.0));
    /// ```
    pub fn add_sym_block(&mut self, b: &SymBlock) -> Result<(), MatrixError> {
        let m = b.dofs.len();
        if b.block.len() != m * m {
            return Err(MatrixError::InvalidBlock(format!(
                "block has {} values for {m} dofs",
                b.block.len()
            )));
        }
        if let Some(&d) = b
            .dofs
            .iter()
            .find(|&&d| d as usize >= self.nrows.min(self.ncols))
        {
            return Err(MatrixError::InvalidBlock(format!("dof {d} out of range")));
        }
        for &da in &b.dofs {
            for &db in &b.dofs {
                if self.find(da as usize, db as usize).is_none() {
                    return Err(MatrixError::NotInPattern {
                        row: da as usize,
                        col: db as usize,
                    });
                }
            }
        }
        for (a, &da) in b.dofs.iter().enumerate() {
            for (c, &db) in b.dofs.iter().enumerate() {
                let p = self.find(da as usize, db as usize).expect("checked above");
                self.values[p] += b.block[a * m + c];
            }
        }
        Ok(())
    }

    /// Converts to a sprs matrix (CSR, `u32` indices).
    pub fn to_sprs(&self) -> sprs::CsMatI<f64, u32, usize> {
        sprs::CsMatI::new(
            (self.nrows, self.ncols),
            self.row_ptr.clone(),
            self.col_idx.clone(),
            self.values.clone(),
        )
    }

    /// `y = A x`, sequential, one plain sum per row in column order (a reference; solvers
    /// use their own blocked and threaded kernels).
    ///
    /// # Panics
    /// On length mismatch.
    #[track_caller]
    pub fn spmv(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.ncols);
        assert_eq!(y.len(), self.nrows);
        for (i, yi) in y.iter_mut().enumerate() {
            let (cols, vals) = self.row(i);
            *yi = cols
                .iter()
                .zip(vals)
                .map(|(&c, &v)| v * x[c as usize])
                .sum();
        }
    }
}

impl<I: sprs::SpIndex, Iptr: sprs::SpIndex> From<&sprs::CsMatI<f64, I, Iptr>> for CsrMatrix {
    /// Converts any sprs matrix (CSR or CSC, any index types); column indices are
    /// sorted, duplicates summed.
    fn from(m: &sprs::CsMatI<f64, I, Iptr>) -> Self {
        let csr;
        let m = if m.is_csr() {
            m
        } else {
            csr = m.to_csr();
            &csr
        };
        let ip = m.indptr();
        let ip = ip.to_proper();
        let mut trip = Vec::with_capacity(m.nnz());
        for i in 0..m.rows() {
            for p in ip[i].index()..ip[i + 1].index() {
                trip.push((i, m.indices()[p].index(), m.data()[p]));
            }
        }
        CsrMatrix::from_triplets(m.rows(), m.cols(), &trip)
    }
}

impl<I: sprs::SpIndex, Iptr: sprs::SpIndex> From<sprs::CsMatI<f64, I, Iptr>> for CsrMatrix {
    fn from(m: sprs::CsMatI<f64, I, Iptr>) -> Self {
        CsrMatrix::from(&m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The vectorised check agrees with the row-by-row scan on random matrices with
    /// empty rows and random faults (a swapped pair, a duplicated column, a column out of
    /// range, a non-finite value, a decreasing `row_ptr`), over random row ranges.
    #[test]
    fn the_bulk_check_agrees_with_the_row_by_row_scan() {
        let mut seed = 12345u64;
        let mut next = |m: usize| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 33) as usize) % m.max(1)
        };
        for case in 0..400 {
            let n = 1 + next(30);
            let mut t = Vec::new();
            for i in 0..n {
                for j in 0..n {
                    if next(3) == 0 {
                        t.push((i, j, 1.0));
                    }
                }
            }
            let mut m = CsrMatrix::from_triplets(n, n, &t);
            let nnz = m.values.len();
            if nnz > 1 {
                let k = next(nnz);
                match next(6) {
                    0 => m.col_idx.swap(k, (k + 1) % nnz),
                    1 => m.col_idx[k] = m.col_idx[(k + 1) % nnz],
                    2 => m.col_idx[k] = n as u32 + next(3) as u32,
                    3 => m.values[k] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][next(3)],
                    4 => {
                        let i = 1 + next(n - 1).min(n - 2);
                        m.row_ptr[i] = m.row_ptr[i + 1] + 1;
                    }
                    _ => {}
                }
            }
            for _ in 0..5 {
                let lo = next(n + 1);
                let hi = lo + next(n + 1 - lo);
                assert_eq!(
                    m.scan_rows(lo..hi),
                    m.scan_rows_one_by_one(lo..hi),
                    "case {case}, rows {lo}..{hi}"
                );
            }
        }
    }

    #[test]
    fn row_scans_of_any_split_merge_to_the_whole_scan() {
        let n: usize = 40;
        let mut t = Vec::new();
        for i in 0..n {
            for j in i.saturating_sub(2)..(i + 3).min(n) {
                t.push((i, j, 1.0 + (i * n + j) as f64));
            }
        }
        let a = CsrMatrix::from_triplets(n, n, &t);
        assert_eq!(a.scan_rows(0..n), RowFaults::default());
        let (r1, r2) = (a.row_ptr[7], a.row_ptr[30] + 1);
        let mut b = a.clone();
        b.values[r1 + 1] = f64::NAN;
        b.values[r2] = f64::INFINITY;
        let whole = b.scan_rows(0..n);
        assert_eq!(whole.non_finite, Some(r1 + 1));
        assert_eq!(whole.structure, None);
        // Rows 25 and 33 unsorted: the first is reported, and the values after it are
        // not searched (the NaN of row 7 still is).
        let mut c = b.clone();
        for row in [25, 33] {
            let p = c.row_ptr[row];
            c.col_idx.swap(p, p + 1);
        }
        assert_eq!(c.scan_rows(0..n).structure, Some(25));
        assert_eq!(c.validate(), Err(MatrixError::UnsortedRow { row: 25 }));
        for m in [&b, &c] {
            let whole = m.scan_rows(0..n);
            for cut in 0..=n {
                let (lo, hi) = (m.scan_rows(0..cut), m.scan_rows(cut..n));
                assert_eq!(lo.merge(hi), whole, "cut at {cut}");
                assert_eq!(hi.merge(lo), whole, "cut at {cut}, merged the other way");
            }
        }
        let mut d = a.clone();
        d.row_ptr[10] = d.row_ptr[9] - 1;
        assert_eq!(d.scan_rows(0..n).structure, Some(9));
        assert!(matches!(d.validate(), Err(MatrixError::Structure(m)) if m.contains("row 9")));
    }

    /// The blocked search finds the first NaN or ±∞ wherever it sits (inside a block, at
    /// a block's first or last entry, in the short last block), and nothing in a finite
    /// matrix, including one holding the largest finite values and subnormals.
    #[test]
    fn first_non_finite_finds_the_first_bad_entry_anywhere() {
        let n = 3 * 4096 + 17;
        let triplets: Vec<_> = (0..n).map(|i| (i, i, 1.0 + i as f64)).collect();
        let mut a = CsrMatrix::from_triplets(n, n, &triplets);
        a.values[5] = f64::MAX;
        a.values[6] = -f64::MIN_POSITIVE / 4.0;
        assert_eq!(a.first_non_finite(), None);
        for (pos, bad) in [
            (0, f64::NAN),
            (4095, f64::INFINITY),
            (4096, f64::NEG_INFINITY),
            (2 * 4096 + 100, f64::NAN),
            (n - 1, f64::INFINITY),
        ] {
            let mut b = a.clone();
            b.values[pos] = bad;
            b.values[n - 1 - (n - 1 - pos) / 2] = f64::NAN; // a later one
            assert_eq!(b.first_non_finite(), Some(pos), "{bad} at {pos}");
        }
    }
}
