//! An updatable sparse Cholesky factor for sequences of SPD systems that differ by small
//! symmetric changes `K ← K + Lᵀ B L` (the removal of one beam in a lattice fracture
//! simulation: `B = −Kₑ`, negative semi-definite, 6 × 6 of rank 3 in 2D).
//!
//! [`UpdatableCholesky`] factors `P K Pᵀ = L Lᵀ` once (AMD or METIS nested-dissection
//! ordering, by default whichever needs fewer flops, see [`crate::ordering`]; faer's
//! supernodal symbolic analysis, its supernodes cut into panels, [`crate::supernodes`];
//! our left-looking supernodal numeric factorisation on faer's dense kernels), then
//! absorbs each change *in the factor*: `B` is split into
//! rank-1 terms `B = Σ_q σ_q v_q v_qᵀ` (eigen-decomposition, `σ_q = ±1`, near-zero
//! eigenvalues dropped), and `L` is rewritten along the single elimination-tree path from
//! the first changed column to the root, all terms in one sweep. Solves then use the
//! modified factor with our own supernodal triangular solves on the same storage
//! ([`UpdatableCholesky::solve_in_place`]; [`crate::reference`] is faer's own sparse
//! Cholesky, the independent reference), and a right-hand side with a few
//! nonzeros — the correction `u ← u − K_new⁻¹ (ΔK u)` after a removal,
//! [`UpdatableCholesky::solve_change_in_place`] — only walks the elimination-tree paths of
//! its dofs in the forward pass ([`UpdatableCholesky::solve_sparse`]);
//! [`UpdatableCholesky::update_and_solve_change`] does that forward pass inside the
//! update's own sweep, so the path is read once. Nothing is refactorised unless a
//! downdate breaks down.
//!
//! # Why a sparse up/downdate rather than a Woodbury correction
//! A Woodbury / capacitance correction (Hager 1989) needs `rank` solves with the original
//! factor *per change* to form `K⁰⁻¹ U` (three per beam in 2D), and every later solve
//! grows by `O(n · accumulated rank)` until a refactorisation resets it. The up/downdate
//! has neither cost: the factor stays exact, its cost per change depends only on the
//! height of the changed columns in the elimination tree, and no refactorisation
//! schedule is needed. The measured figures (update, solve and refactor times on a
//! 240 267-dof network, and against faer's own solve) are in `docs/performance.md`, made
//! by `cargo bench -p cholesky-updown --bench updown`.
//!
//! # Threads
//! With [`UpdownParams::threads`] `> 1` the factorisation uses faer's parallel dense
//! kernels, the update sweep splits the rows below each block of 64 columns of a
//! supernode between the threads (the rotations of a row do not depend on other rows),
//! and the backward solve runs independent subtrees of the supernodal tree on separate
//! threads after the supernodes above them, whose long dot products it splits by
//! columns. The forward solve of a full right-hand side stays sequential (both sides of a
//! split add into the same ancestor rows). No sum changes order with the thread count,
//! so the results are bitwise the same for any count (tested). The rotation loop and the
//! long dot products are compiled for AVX-512, AVX2 and the baseline and picked at run
//! time ([`crate::simd`]); only the vector width differs, so that too leaves the bits
//! unchanged.
//!
//! # Commentary
//! * The sweep works directly on the supernodal storage (dense column-major blocks),
//!   treating each stored column as a simplicial column. Davis & Hager's algorithm
//!   needs only that the pattern be closed along the tree (the rows of a column are all
//!   ancestors of it), which holds for supernodal patterns, relaxed or not; it is checked
//!   once after each symbolic analysis.
//! * A removal never enlarges the pattern, and an addition on dofs that already couple
//!   (an element that was present when the pattern was built) does not either. Any other
//!   change is refused with [`UpdownError::PatternChange`]; refactor with the new pattern.
//! * Updates (`σ = +1`) are applied before downdates in each column, which is the stable
//!   order. A downdate whose new pivot satisfies `d'² ≤ min_pivot_ratio · d²` (the matrix
//!   became singular or indefinite, or nearly so) is refused: the factor is rolled back to
//!   its state before the call (the overwritten columns are backed up as the sweep goes)
//!   and [`UpdownError::NotPositiveDefinite`] names the pivot.
//!
//! # References
//! * T. A. Davis, W. W. Hager (1999), *Modifying a sparse Cholesky factorization*, SIAM J.
//!   Matrix Anal. Appl. 20(3):606–627, doi:10.1137/S0895479897321076 — Algorithm 5 and
//!   the path theorem (the columns that change are the tree path from the first nonzero
//!   of `w`).
//! * T. A. Davis, W. W. Hager (2001), *Multiple-rank modifications of a sparse Cholesky
//!   factorization*, SIAM J. Matrix Anal. Appl. 22(4):997–1013,
//!   doi:10.1137/S0895479899357346 — applying all rank-1 terms in one sweep.
//! * P. E. Gill, G. H. Golub, W. Murray, M. A. Saunders (1974), *Methods for modifying
//!   matrix factorizations*, Math. Comp. 28:505–535 — Method C1 (the rotation formulas).
//! * W. W. Hager (1989), *Updating the inverse of a matrix*, SIAM Review 31(2):221–239 —
//!   the Woodbury alternative discussed above.
//! * S. Gavoille, A. Delaplace, C. Rey (2009), EJCM 18, 647–667 — the lattice fracture
//!   sequences.
//!
//! The crate documentation opens with a complete example.

use std::time::Instant;

use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
use faer::{Mat, Par, Side};

use crate::numeric::{self, Descendants};
use crate::ordering::{self, FillOrdering};
use crate::sparse::{CsrMatrix, SymBlock};
use crate::supernodes::{PANEL_COLS, Supernodes};
use crate::{solve, sweep as kernel};

/// Why a factorisation, update or solve failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum UpdownError {
    /// A pivot failed: the matrix (after the change, for an update) is not numerically
    /// positive definite. `dof` is the original row, `column` its position in the
    /// fill-reducing ordering.
    #[error(
        "matrix is not positive definite: pivot of dof {dof} (column {column} of the permuted factor) failed"
    )]
    NotPositiveDefinite { dof: usize, column: usize },
    #[error("dimension mismatch: {what} has {got}, expected {expected}")]
    DimensionMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("non-finite value in {what} at index {index}")]
    NonFinite { what: &'static str, index: usize },
    /// The change couples dofs that are not coupled in the factor's pattern; absorbing it
    /// would need new fill. Refactor with a pattern that contains it.
    #[error("the change couples dof {dof} outside the factor's sparsity pattern; refactor")]
    PatternChange { dof: usize },
    /// A previous [`UpdatableCholesky::refactor`] failed, or an update failed without
    /// rollback ([`UpdownParams::rollback`] off), and left no usable factor.
    #[error("no valid factor: the last refactorisation or update failed; refactor")]
    NoFactor,
    /// The symbolic analysis (fill-reducing ordering, elimination tree) failed.
    #[error(transparent)]
    Analysis(#[from] ordering::AnalysisError),
    /// An allocation of the factor failed: `bytes` is what was asked for (the process's
    /// limit, `RLIMIT_AS` or a cgroup's `memory.max`, or the machine's memory is smaller).
    #[error("cannot allocate {bytes} bytes ({:.2} GiB) for {what}", *bytes as f64 / (1u64 << 30) as f64)]
    OutOfMemory { bytes: u64, what: &'static str },
    /// faer reported a non-numerical failure (out of memory, index overflow).
    #[error("faer: {0}")]
    Faer(String),
}

/// Tolerances of [`UpdatableCholesky`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdownParams {
    /// A downdate fails when a pivot would shrink to `d'² ≤ min_pivot_ratio · d²`. Default
    /// `1e-12` (a pivot dropping by 10⁶ in one step): a removal that disconnects part of
    /// the structure gives `d'² ≈ 1e-16 d²` from round-off, far below, while a legitimate
    /// step that close to singular would leave a condition number above ~10¹².
    pub min_pivot_ratio: f64,
    /// Eigenvalues of `B` with `|λ| ≤ eig_drop · max|λ|` are dropped. Default `1e-13`:
    /// they are round-off of the null space (the rigid-body modes of a beam) and keeping
    /// them would only lengthen the sweep.
    pub eig_drop: f64,
    /// Fill-reducing ordering of the factor. Default [`FillOrdering::Auto`] (the cheaper
    /// of AMD and METIS nested dissection; see [`crate::ordering`]).
    pub ordering: FillOrdering,
    /// Back up the columns an update overwrites, so that a refused downdate leaves the
    /// factor as it was. Default `true`. Without it a refused downdate leaves no usable
    /// factor ([`UpdownError::NoFactor`] until [`UpdatableCholesky::refactor`]), and each
    /// update skips a copy of the columns it rewrites (0.3 s of a 2.9 s step on PB).
    pub rollback: bool,
    /// Threads for the factorisation (faer's), the update sweep and the backward solve.
    /// Default 1. Results are bitwise the same for every count: the sweep splits each
    /// supernode's rows, the backward solve independent subtrees, and faer's parallel
    /// dense kernels split output blocks, so no sum changes order (tested).
    pub threads: usize,
    /// Widest panel, in columns: supernodes are cut into panels of at most this many
    /// columns ([`crate::supernodes`]), which bounds the unused upper triangles of the
    /// stored diagonal blocks. Default [`PANEL_COLS`]; `0` keeps faer's supernodes whole.
    pub panel_cols: usize,
}

impl Default for UpdownParams {
    fn default() -> Self {
        Self {
            min_pivot_ratio: 1e-12,
            eig_drop: 1e-13,
            ordering: FillOrdering::Auto,
            rollback: true,
            threads: 1,
            panel_cols: PANEL_COLS,
        }
    }
}

/// Counters and timings of an [`UpdatableCholesky`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UpdownStats {
    /// Matrix dimension.
    pub n: usize,
    /// Entries of L stored below and on the diagonal (supernodal, including the explicit
    /// zeros of relaxed supernodes).
    pub nnz_l: usize,
    /// Number of supernodes.
    pub supernodes: usize,
    /// The ordering the last symbolic analysis used ([`FillOrdering::Amd`] or
    /// [`FillOrdering::NestedDissection`]).
    pub ordering: FillOrdering,
    /// Changes absorbed since the last (re)factorisation.
    pub updates_since_refactor: usize,
    /// Sum of the ranks of those changes (rank-1 sweeps done).
    pub rank_since_refactor: usize,
    /// Seconds of the last symbolic analysis (0 when it was reused).
    pub symbolic_seconds: f64,
    /// Seconds of the last numeric factorisation.
    pub numeric_seconds: f64,
    /// Seconds of the last update.
    pub last_update_seconds: f64,
    /// Columns of L rewritten by the last update.
    pub last_update_columns: usize,
    /// Entries of L rewritten by the last update.
    pub last_update_entries: usize,
    /// Column blocks of the last update whose rows were split between threads (0 with
    /// one thread).
    pub last_update_split_blocks: usize,
    /// Subtrees the backward solve runs on separate threads (0: it runs on one).
    pub backward_subtrees: usize,
    /// Seconds spent in updates since the last (re)factorisation.
    pub update_seconds_since_refactor: f64,
    /// Entries of L rewritten by the updates since the last (re)factorisation.
    pub update_entries_since_refactor: usize,
    /// Multiply-adds of the numeric factorisation, `Σ c²` over the columns of L (`c` =
    /// the column's entries), from the symbolic analysis.
    pub factor_flops: f64,
    /// Supernodes visited by the forward pass of the last sparse solve
    /// ([`UpdatableCholesky::solve_sparse`], [`UpdatableCholesky::solve_change_in_place`]).
    pub last_sparse_supernodes: usize,
    /// Entries of L read by that forward pass (the backward pass reads all `nnz_l`).
    pub last_sparse_entries: usize,
}

/// A sparse Cholesky factor `P K Pᵀ = L Lᵀ` that absorbs symmetric low-rank changes of
/// `K` in place. See the [module documentation](self).
pub struct UpdatableCholesky {
    pub(crate) n: usize,
    params: UpdownParams,
    pub(crate) supernodes: Supernodes,
    descendants: Descendants,
    factor_flops: f64,
    pub(crate) layout: kernel::Layout,
    pub(crate) values: Vec<f64>,
    perm_fwd: Vec<usize>,
    perm_inv: Vec<usize>,
    ordering_used: FillOrdering,
    /// Whether the symbolic structure above is that of the last analysed matrix (the
    /// numeric factorisation's workspace is sized from it on each factorisation and
    /// released after, so that the factors of many parts do not each keep one).
    analysed: bool,
    scratch: kernel::Scratch,
    pub(crate) work: solve::Work,
    valid: bool,
    stats: UpdownStats,
    /// Worker pool when `params.threads > 1`.
    pool: Option<rayon::ThreadPool>,
}

/// Runs `f` inside `pool` when there is one (so the Rayon calls in it use that pool).
fn in_pool<T: Send>(pool: Option<&rayon::ThreadPool>, f: impl FnOnce() -> T + Send) -> T {
    match pool {
        Some(p) => p.install(f),
        None => f(),
    }
}

impl std::fmt::Debug for UpdatableCholesky {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("UpdatableCholesky")
            .field("n", &self.n)
            .field("params", &self.params)
            .field("valid", &self.valid)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// Makes faer's matrix products reserve their packing workspace (two buffers the size of
/// the last-level cache per thread, on first use) on this thread and every thread of
/// `pool` now. That allocation aborts the process when it fails, so it is made before the
/// factor's: a limit that then leaves too little room fails on the factor's own
/// allocation, which is an error ([`UpdownError::OutOfMemory`]).
fn reserve_dense_workspace(pool: Option<&rayon::ThreadPool>) {
    let product = || {
        let a = Mat::<f64>::from_fn(64, 64, |i, j| (i + j) as f64);
        let mut c = Mat::<f64>::zeros(64, 64);
        faer::linalg::matmul::matmul(
            c.as_mut(),
            faer::Accum::Replace,
            a.as_ref(),
            a.as_ref(),
            1.0,
            Par::Seq,
        );
        std::hint::black_box(c);
    };
    product();
    if let Some(pool) = pool {
        pool.broadcast(|_| product());
    }
}

/// `len` zeros, or [`UpdownError::OutOfMemory`] naming `what` instead of aborting the
/// process when the allocation fails.
fn zeroed(len: usize, what: &'static str) -> Result<Vec<f64>, UpdownError> {
    let mut v = Vec::new();
    v.try_reserve_exact(len)
        .map_err(|_| UpdownError::OutOfMemory {
            bytes: (len as u64).saturating_mul(8),
            what,
        })?;
    v.resize(len, 0.0);
    Ok(v)
}

fn faer_err(e: impl std::fmt::Debug) -> UpdownError {
    UpdownError::Faer(format!("{e:?}"))
}

/// Checks the CSR arrays and returns the pattern with `usize` indices.
fn validate(k: &CsrMatrix) -> Result<(), UpdownError> {
    let n = k.nrows;
    if k.ncols != n {
        return Err(UpdownError::DimensionMismatch {
            what: "matrix columns",
            expected: n,
            got: k.ncols,
        });
    }
    if k.row_ptr.len() != n + 1 {
        return Err(UpdownError::DimensionMismatch {
            what: "row_ptr",
            expected: n + 1,
            got: k.row_ptr.len(),
        });
    }
    let nnz = k.row_ptr[n];
    if k.col_idx.len() != nnz || k.values.len() != nnz {
        return Err(UpdownError::DimensionMismatch {
            what: "col_idx/values",
            expected: nnz,
            got: k.col_idx.len().min(k.values.len()),
        });
    }
    if k.row_ptr.windows(2).any(|w| w[0] > w[1]) || k.row_ptr[0] != 0 {
        return Err(UpdownError::DimensionMismatch {
            what: "row_ptr (not nondecreasing from 0)",
            expected: 0,
            got: k.row_ptr[0],
        });
    }
    if let Some(&c) = k.col_idx.iter().find(|&&c| c as usize >= n) {
        return Err(UpdownError::DimensionMismatch {
            what: "column index bound",
            expected: n,
            got: c as usize,
        });
    }
    if let Some(index) = k.values.iter().position(|v| !v.is_finite()) {
        return Err(UpdownError::NonFinite {
            what: "matrix values",
            index,
        });
    }
    Ok(())
}

impl UpdatableCholesky {
    /// Factors `k` (full symmetric CSR; only the upper triangle of each row, i.e. the
    /// lower triangle of the CSC view, is read) with default [`UpdownParams`].
    ///
    /// # Errors
    /// [`UpdownError::DimensionMismatch`] for inconsistent CSR arrays,
    /// [`UpdownError::NonFinite`] for NaN/∞ values, [`UpdownError::NotPositiveDefinite`]
    /// naming the failing pivot, [`UpdownError::Faer`] if faer runs out of memory.
    pub fn new(k: &CsrMatrix) -> Result<Self, UpdownError> {
        Self::with_params(k, UpdownParams::default())
    }

    /// [`new`](Self::new) with explicit tolerances.
    ///
    /// # Errors
    /// As [`new`](Self::new).
    pub fn with_params(k: &CsrMatrix, params: UpdownParams) -> Result<Self, UpdownError> {
        Self::with_analysis(k, params, None)
    }

    /// [`with_params`](Self::with_params) reusing a symbolic analysis of `k`'s pattern
    /// made earlier by [`ordering::analyse`] (for instance by a cost estimate that chose the ordering), so
    /// that it is not repeated (seconds on a large 3D problem). An analysis of another
    /// pattern (its [`ordering::Analysis::pattern`] fingerprint differs) is ignored and the
    /// pattern analysed afresh with `params.ordering`.
    ///
    /// # Errors
    /// As [`new`](Self::new).
    pub fn with_analysis(
        k: &CsrMatrix,
        params: UpdownParams,
        analysis: Option<ordering::Analysis>,
    ) -> Result<Self, UpdownError> {
        validate(k)?;
        let t0 = Instant::now();
        let pool = match params.threads {
            0 | 1 => None,
            t => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(t)
                    .build()
                    .map_err(faer_err)?,
            ),
        };
        reserve_dense_workspace(pool.as_ref());
        let mut this = Self {
            n: k.nrows,
            params,
            supernodes: Supernodes::default(),
            descendants: Descendants::default(),
            factor_flops: 0.0,
            layout: kernel::Layout::default(),
            values: Vec::new(),
            perm_fwd: Vec::new(),
            perm_inv: Vec::new(),
            ordering_used: params.ordering,
            analysed: false,
            scratch: kernel::Scratch::default(),
            work: solve::Work::default(),
            valid: false,
            stats: UpdownStats::default(),
            pool,
        };
        this.analyse(k, analysis)?;
        let symbolic_seconds = t0.elapsed().as_secs_f64();
        this.numeric(k)?;
        this.stats.symbolic_seconds = symbolic_seconds;
        Ok(this)
    }

    /// The symbolic analysis of `k`'s pattern (or `analysis`, if it is of that pattern),
    /// and everything sized by it: the supernodes cut into panels, the value array and
    /// the workspaces. The previous factor's memory is released first.
    fn analyse(
        &mut self,
        k: &CsrMatrix,
        analysis: Option<ordering::Analysis>,
    ) -> Result<(), UpdownError> {
        self.valid = false;
        self.values = Vec::new();
        self.analysed = false;
        let a = {
            let col_ptr = &k.row_ptr;
            let row_idx: Vec<usize> = k.col_idx.iter().map(|&c| c as usize).collect();
            let reusable = analysis.filter(|a| {
                a.symbolic.nrows() == k.nrows
                    && a.pattern == ordering::pattern_fingerprint(k.nrows, col_ptr, &row_idx)
            });
            match reusable {
                Some(a) => a,
                None => ordering::analyse(k.nrows, col_ptr, &row_idx, self.params.ordering)?,
            }
        };
        let SymbolicCholeskyRaw::Supernodal(sym) = a.symbolic.raw() else {
            return Err(UpdownError::Faer(
                "faer returned a simplicial analysis".into(),
            ));
        };
        self.n = k.nrows;
        self.supernodes = Supernodes::split(sym, self.params.panel_cols);
        self.factor_flops = a.factor_flops;
        self.perm_fwd = a.fwd;
        self.perm_inv = a.inv;
        self.ordering_used = a.used;
        self.layout = kernel::Layout::new(&self.supernodes).map_err(UpdownError::Faer)?;
        self.descendants = Descendants::new(&self.supernodes, &self.layout.super_of);
        self.values = zeroed(self.supernodes.len_val(), "the factor's values")?;
        self.analysed = true;
        self.scratch.w.clear();
        self.work = solve::Work::new(&self.supernodes, &self.layout, self.params.threads);
        Ok(())
    }

    /// faer's parallelism for the factorisation's dense kernels.
    fn par(&self) -> Par {
        match self.params.threads {
            0 | 1 => Par::Seq,
            t => Par::rayon(t),
        }
    }

    /// Numeric factorisation of `k` on the current structure. `Ok(false)`: `k` has an
    /// entry outside the factor's pattern (nothing usable is left; analyse again).
    fn try_numeric(&mut self, k: &CsrMatrix) -> Result<bool, UpdownError> {
        let t0 = Instant::now();
        self.valid = false;
        if k.nrows != self.n {
            return Ok(false);
        }
        if !self.analysed {
            return Err(UpdownError::NoFactor);
        }
        let par = self.par();
        let mut work =
            numeric::Workspace::new(&self.supernodes, &self.descendants, par).map_err(|bytes| {
                UpdownError::OutOfMemory {
                    bytes,
                    what: "the factorisation's workspace",
                }
            })?;
        let (sn, desc, fwd, inv, values) = (
            &self.supernodes,
            &self.descendants,
            &self.perm_fwd,
            &self.perm_inv,
            &mut self.values,
        );
        let res = in_pool(self.pool.as_ref(), || {
            numeric::factorize(sn, desc, k, fwd, inv, values, par, &mut work)
        });
        match res {
            Ok(()) => {}
            Err(numeric::Failure::Pivot(column)) => {
                return Err(UpdownError::NotPositiveDefinite {
                    dof: self.perm_fwd[column],
                    column,
                });
            }
            Err(numeric::Failure::OutsidePattern) => return Ok(false),
        }
        self.valid = true;
        let sn = &self.supernodes;
        let nnz_l = (0..sn.n_supernodes()).map(|s| solve::entries(sn, s)).sum();
        self.stats = UpdownStats {
            n: self.n,
            nnz_l,
            factor_flops: self.factor_flops,
            supernodes: sn.n_supernodes(),
            ordering: self.ordering_used,
            backward_subtrees: self.work.backward_subtrees(),
            symbolic_seconds: 0.0,
            numeric_seconds: t0.elapsed().as_secs_f64(),
            ..UpdownStats::default()
        };
        Ok(true)
    }

    /// [`try_numeric`](Self::try_numeric), where an entry outside the pattern (which a
    /// fresh analysis of `k` cannot have) is an internal error.
    fn numeric(&mut self, k: &CsrMatrix) -> Result<(), UpdownError> {
        if self.try_numeric(k)? {
            Ok(())
        } else {
            Err(UpdownError::Faer(
                "the matrix has entries outside its own symbolic analysis".into(),
            ))
        }
    }

    fn supernodal(&self) -> &Supernodes {
        &self.supernodes
    }

    /// Replaces the factor by a fresh factorisation of `k`. The symbolic analysis is
    /// reused when `k` has no entry outside the factor's pattern (for instance the matrix
    /// given to [`new`](Self::new) after changes on its pattern), otherwise it is redone.
    ///
    /// # Errors
    /// As [`new`](Self::new). After an error no factor is held: [`update`](Self::update)
    /// and [`solve_in_place`](Self::solve_in_place) return [`UpdownError::NoFactor`] until
    /// a refactor succeeds.
    pub fn refactor(&mut self, k: &CsrMatrix) -> Result<(), UpdownError> {
        validate(k)?;
        if self.analysed && self.try_numeric(k)? {
            return Ok(());
        }
        let t0 = Instant::now();
        self.analyse(k, None)?;
        let symbolic_seconds = t0.elapsed().as_secs_f64();
        self.numeric(k)?;
        self.stats.symbolic_seconds = symbolic_seconds;
        Ok(())
    }

    /// Absorbs `K ← K + Lᵀ B L` in the factor (`B = change.block`, symmetrised as
    /// `(B + Bᵀ)/2`; repeated dofs add up).
    ///
    /// # Errors
    /// * [`UpdownError::NotPositiveDefinite`] if `K + Lᵀ B L` is not (numerically)
    ///   positive definite; the factor is left exactly as before the call (without
    ///   [`UpdownParams::rollback`]: no factor is left, refactor).
    /// * [`UpdownError::PatternChange`] if the dofs are not coupled in the pattern.
    /// * [`UpdownError::DimensionMismatch`] for a block of the wrong size or a dof ≥ n;
    ///   [`UpdownError::NonFinite`] for NaN/∞ in the block; [`UpdownError::NoFactor`].
    pub fn update(&mut self, change: &SymBlock) -> Result<(), UpdownError> {
        self.update_impl(change, false).map(|_| ())
    }

    /// [`update`](Self::update); with `forward`, the last sweep also does the forward
    /// substitution of `work.y` (set by the caller, nonzero on the change's rows only).
    /// Returns whether it did (not when the change has rank 0).
    fn update_impl(&mut self, change: &SymBlock, forward: bool) -> Result<bool, UpdownError> {
        if !self.valid {
            return Err(UpdownError::NoFactor);
        }
        let t0 = Instant::now();
        self.stats.last_update_seconds = 0.0;
        self.check_change(change)?;
        let m = change.dofs.len();
        if m == 0 {
            return Ok(false);
        }
        // Factor B = Σ σ_q w_q w_qᵀ from its eigen-decomposition.
        let b = Mat::<f64>::from_fn(m, m, |i, j| {
            0.5 * (change.block[i * m + j] + change.block[j * m + i])
        });
        let evd = b.self_adjoint_eigen(Side::Lower).map_err(faer_err)?;
        let lambda = evd.S().column_vector();
        let vecs = evd.U();
        let max = (0..m).map(|q| lambda[q].abs()).fold(0.0, f64::max);
        let mut terms: Vec<usize> = (0..m)
            .filter(|&q| lambda[q].abs() > self.params.eig_drop * max)
            .collect();
        // Positive terms first: updates before downdates is the stable order.
        terms.sort_by(|&a, &b| lambda[b].total_cmp(&lambda[a]));
        let rank = terms.len();
        if rank == 0 {
            return Ok(false);
        }
        let perm: Vec<usize> = change
            .dofs
            .iter()
            .map(|&d| self.perm_inv[d as usize])
            .collect();
        let start = *perm.iter().min().expect("m > 0");
        {
            let sym = self.supernodal();
            if let Some(i) = perm
                .iter()
                .position(|&p| p != start && !self.layout.contains(sym, p, start))
            {
                return Err(UpdownError::PatternChange {
                    dof: change.dofs[i] as usize,
                });
            }
        }
        let chunk_len = rank.min(kernel::MAX_CHUNK);
        if self.scratch.w.len() < self.n * chunk_len {
            self.scratch.w.resize(self.n * chunk_len, 0.0);
        }
        let sym = &self.supernodes;
        self.scratch.begin(self.params.rollback);
        let mut sweep = (0, 0, 0);
        let chunks = rank.div_ceil(kernel::MAX_CHUNK);
        for (c, chunk) in terms.chunks(kernel::MAX_CHUNK).enumerate() {
            let r = chunk.len();
            for (t, &q) in chunk.iter().enumerate() {
                let scale = lambda[q].abs().sqrt();
                for (i, &p) in perm.iter().enumerate() {
                    self.scratch.w[p * r + t] += scale * vecs[(i, q)];
                }
            }
            let sigma: Vec<f64> = chunk.iter().map(|&q| lambda[q].signum()).collect();
            let (layout, values, scratch) = (&self.layout, &mut self.values, &mut self.scratch);
            let y = (forward && c + 1 == chunks).then_some(&mut self.work.y[..]);
            let (min_pivot_ratio, threads) = (self.params.min_pivot_ratio, self.params.threads);
            let swept = in_pool(self.pool.as_ref(), || {
                kernel::rank_update(
                    sym,
                    layout,
                    values,
                    start,
                    &sigma,
                    min_pivot_ratio,
                    scratch,
                    y,
                    threads,
                )
            });
            match swept {
                Ok(sw) => {
                    sweep.0 += sw.columns;
                    sweep.1 += sw.entries;
                    sweep.2 += sw.split_blocks;
                }
                Err(column) => {
                    if self.params.rollback {
                        self.scratch.rollback(&mut self.values);
                    } else {
                        self.scratch.w.fill(0.0);
                        self.valid = false;
                    }
                    return Err(UpdownError::NotPositiveDefinite {
                        dof: self.perm_fwd[column],
                        column,
                    });
                }
            }
        }
        let dt = t0.elapsed().as_secs_f64();
        let st = &mut self.stats;
        st.updates_since_refactor += 1;
        st.rank_since_refactor += rank;
        st.last_update_seconds = dt;
        st.last_update_columns = sweep.0;
        st.last_update_entries = sweep.1;
        st.last_update_split_blocks = sweep.2;
        st.update_seconds_since_refactor += dt;
        st.update_entries_since_refactor += sweep.1;
        Ok(forward)
    }

    /// [`update`](Self::update) followed by
    /// [`solve_change_in_place`](Self::solve_change_in_place) with the same change, in one
    /// pass over the elimination-tree path: the sweep that rewrites the path's columns
    /// also does the forward substitution on them, so they are read once instead of
    /// twice. `u` is the solution for the matrix before the change (`K u = f`); on return
    /// it solves `(K + ΔK) u = f`. The result equals the two calls' up to rounding (the
    /// substitution is done column by column rather than by faer's dense blocks).
    ///
    /// # Errors
    /// As [`update`](Self::update) and [`solve_change_in_place`](Self::solve_change_in_place);
    /// `u` is left unchanged on error.
    ///
    /// # Example
    /// ```
    /// use cholesky_updown::{synthetic, UpdatableCholesky};
    ///
    /// let lattice = synthetic::spring_network_2d(6, 5, 1);
    /// let mut chol = UpdatableCholesky::new(&lattice.matrix)?;
    /// let f = vec![1.0; lattice.matrix.nrows];
    /// let mut u = f.clone();
    /// chol.solve_in_place(&mut u)?;
    /// let removal = synthetic::removal(&lattice.elements[20]);
    /// chol.update_and_solve_change(&removal, &mut u)?;
    /// let mut u_new = f.clone();
    /// chol.solve_in_place(&mut u_new)?;
    /// let diff = u.iter().zip(&u_new).map(|(a, c)| (a - c).abs()).fold(0.0, f64::max);
    /// assert!(diff <= 1e-10 * u_new.iter().map(|v| v.abs()).fold(0.0, f64::max));
    /// # Ok::<(), cholesky_updown::UpdownError>(())
    /// ```
    pub fn update_and_solve_change(
        &mut self,
        change: &SymBlock,
        u: &mut [f64],
    ) -> Result<(), UpdownError> {
        self.check_solve(u.len(), "solution")?;
        self.check_change(change)?;
        let rhs = self.change_rhs(change, u);
        self.place_sparse(&change.dofs, &rhs);
        let fused = match self.update_impl(change, true) {
            Ok(f) => f,
            Err(e) => {
                self.work.rhs = rhs;
                return Err(e);
            }
        };
        if fused {
            let sym = &self.supernodes;
            solve::backward(sym, &self.values, &mut self.work, self.pool.as_ref());
        } else {
            self.sparse_solve(&change.dofs, &rhs);
        }
        self.work.rhs = rhs;
        for (ui, &i) in u.iter_mut().zip(&self.perm_inv) {
            *ui -= self.work.y[i];
        }
        Ok(())
    }

    /// `sym(B) u[dofs]`, in the buffer `work.rhs` (taken; give it back after use).
    fn change_rhs(&mut self, change: &SymBlock, u: &[f64]) -> Vec<f64> {
        let m = change.dofs.len();
        let mut rhs = std::mem::take(&mut self.work.rhs);
        rhs.clear();
        rhs.extend((0..m).map(|i| {
            (0..m)
                .map(|j| {
                    0.5 * (change.block[i * m + j] + change.block[j * m + i])
                        * u[change.dofs[j] as usize]
                })
                .sum::<f64>()
        }));
        rhs
    }

    /// [`update`](Self::update), falling back to [`refactor`](Self::refactor) with
    /// `k_new` (the matrix *after* the change) when the update is refused for a failed
    /// pivot or a pattern change. Returns whether it refactorised.
    ///
    /// # Errors
    /// Errors of [`update`](Self::update) other than the two handled ones, and errors of
    /// [`refactor`](Self::refactor) (a truly non-SPD `k_new` ends here).
    pub fn update_or_refactor(
        &mut self,
        change: &SymBlock,
        k_new: &CsrMatrix,
    ) -> Result<bool, UpdownError> {
        match self.update(change) {
            Ok(()) => Ok(false),
            Err(UpdownError::NotPositiveDefinite { .. } | UpdownError::PatternChange { .. }) => {
                self.refactor(k_new)?;
                Ok(true)
            }
            Err(e) => Err(e),
        }
    }

    /// Solves `K x = rhs` in place with the current factor, without allocating: our
    /// supernodal forward and backward solves on the factor's storage. Deterministic:
    /// on a given machine the same factor and `rhs` give bitwise the same `x`.
    ///
    /// # Errors
    /// [`UpdownError::DimensionMismatch`] if `rhs.len() != n`, [`UpdownError::NoFactor`]
    /// after a failed refactor.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), UpdownError> {
        self.check_solve(rhs.len(), "rhs")?;
        let sym = &self.supernodes;
        let work = &mut self.work;
        for (y, &d) in work.y.iter_mut().zip(&self.perm_fwd) {
            *y = rhs[d];
        }
        solve::forward(sym, &self.values, work);
        solve::backward(sym, &self.values, work, self.pool.as_ref());
        for (x, &i) in rhs.iter_mut().zip(&self.perm_inv) {
            *x = work.y[i];
        }
        Ok(())
    }

    /// `x = K⁻¹ b` for a right-hand side `b` with nonzeros only on `dofs` (`b[dofs[i]] =
    /// values[i]`; repeated dofs add up), writing the full solution into `x`, without
    /// allocating.
    ///
    /// The forward solve visits only the supernodes on the elimination-tree paths from
    /// the dofs to the root (Gilbert–Peierls; one path for the dofs of one beam, which are
    /// coupled in the factor), the backward solve is full. For the dofs of one beam of
    /// the 240 k-dof benchmark lattice the forward pass reads 9 % of L and the whole
    /// costs 0.55–0.6 of a full solve.
    ///
    /// # Errors
    /// [`UpdownError::DimensionMismatch`] if `dofs` and `values` differ in length, a dof
    /// is `≥ n` or `x.len() != n`; [`UpdownError::NoFactor`] after a failed refactor.
    ///
    /// # Example
    /// ```
    /// use cholesky_updown::{synthetic, UpdatableCholesky};
    ///
    /// let k = synthetic::spring_network_2d(6, 5, 1).matrix;
    /// let mut chol = UpdatableCholesky::new(&k)?;
    /// let mut x = vec![0.0; k.nrows];
    /// chol.solve_sparse(&[4, 7], &[1.0, -2.0], &mut x)?;
    /// let mut b = vec![0.0; k.nrows];
    /// (b[4], b[7]) = (1.0, -2.0);
    /// chol.solve_in_place(&mut b)?;
    /// let diff = x.iter().zip(&b).map(|(a, c)| (a - c).abs()).fold(0.0, f64::max);
    /// assert!(diff <= 1e-12 * b.iter().map(|v| v.abs()).fold(0.0, f64::max));
    /// # Ok::<(), cholesky_updown::UpdownError>(())
    /// ```
    pub fn solve_sparse(
        &mut self,
        dofs: &[u32],
        values: &[f64],
        x: &mut [f64],
    ) -> Result<(), UpdownError> {
        self.check_solve(x.len(), "solution")?;
        self.check_sparse(dofs, values.len())?;
        self.sparse_solve(dofs, values);
        for (xi, &i) in x.iter_mut().zip(&self.perm_inv) {
            *xi = self.work.y[i];
        }
        Ok(())
    }

    /// After [`update`](Self::update)`(change)` (or a refactor of the changed matrix),
    /// turns the solution `u` of the old system `K u = f` into that of the new one,
    /// `(K + ΔK) u' = f` with `ΔK = Lᵀ B L` the change: `u ← u − (K + ΔK)⁻¹ (ΔK u)`.
    ///
    /// `ΔK u` is nonzero only on the dofs of the change, so this is
    /// [`solve_sparse`](Self::solve_sparse) with its cost (a partial forward and a full
    /// backward solve), and `f` is not needed. Repeated dofs add up, as in `update`. The
    /// residual `f − (K + ΔK) u'` is the old residual of `u`, since `(K + ΔK) u' = K u`
    /// in exact arithmetic.
    ///
    /// # Errors
    /// [`UpdownError::DimensionMismatch`] for a block of the wrong size, a dof `≥ n` or
    /// `u.len() != n`; [`UpdownError::NonFinite`] for NaN/∞ in the block;
    /// [`UpdownError::NoFactor`] after a failed refactor.
    ///
    /// # Example
    /// ```
    /// use cholesky_updown::{synthetic, UpdatableCholesky};
    ///
    /// let lattice = synthetic::spring_network_2d(6, 5, 1);
    /// let mut chol = UpdatableCholesky::new(&lattice.matrix)?;
    /// let f = vec![1.0; lattice.matrix.nrows];
    /// let mut u = f.clone();
    /// chol.solve_in_place(&mut u)?;
    /// // Break one beam, then correct u instead of solving again with f.
    /// let removal = synthetic::removal(&lattice.elements[20]);
    /// chol.update(&removal)?;
    /// chol.solve_change_in_place(&removal, &mut u)?;
    /// let mut u_new = f.clone();
    /// chol.solve_in_place(&mut u_new)?;
    /// let diff = u.iter().zip(&u_new).map(|(a, c)| (a - c).abs()).fold(0.0, f64::max);
    /// assert!(diff <= 1e-10 * u_new.iter().map(|v| v.abs()).fold(0.0, f64::max));
    /// # Ok::<(), cholesky_updown::UpdownError>(())
    /// ```
    pub fn solve_change_in_place(
        &mut self,
        change: &SymBlock,
        u: &mut [f64],
    ) -> Result<(), UpdownError> {
        self.check_solve(u.len(), "solution")?;
        self.check_change(change)?;
        // b = sym(B) u[dofs]; the buffer only grows for blocks larger than any before.
        let rhs = self.change_rhs(change, u);
        self.sparse_solve(&change.dofs, &rhs);
        self.work.rhs = rhs;
        for (ui, &i) in u.iter_mut().zip(&self.perm_inv) {
            *ui -= self.work.y[i];
        }
        Ok(())
    }

    /// `work.y ← (P K Pᵀ)⁻¹ P b` for the sparse `b` of [`solve_sparse`](Self::solve_sparse)
    /// (arguments checked).
    fn sparse_solve(&mut self, dofs: &[u32], values: &[f64]) {
        self.place_sparse(dofs, values);
        let sym = &self.supernodes;
        let work = &mut self.work;
        let rows = dofs.iter().map(|&d| self.perm_inv[d as usize]);
        let (supernodes, entries) =
            solve::forward_sparse(sym, &self.layout, &self.values, rows, work);
        solve::backward(sym, &self.values, work, self.pool.as_ref());
        self.stats.last_sparse_supernodes = supernodes;
        self.stats.last_sparse_entries = entries;
    }

    /// `work.y ← P b` for the sparse `b` with `values` at `dofs` (repeated dofs add up).
    fn place_sparse(&mut self, dofs: &[u32], values: &[f64]) {
        self.work.y.fill(0.0);
        for (&d, &v) in dofs.iter().zip(values) {
            self.work.y[self.perm_inv[d as usize]] += v;
        }
    }

    fn check_solve(&self, len: usize, what: &'static str) -> Result<(), UpdownError> {
        if !self.valid {
            return Err(UpdownError::NoFactor);
        }
        if len != self.n {
            return Err(UpdownError::DimensionMismatch {
                what,
                expected: self.n,
                got: len,
            });
        }
        Ok(())
    }

    /// A square, finite block on dofs below `n`.
    fn check_change(&self, change: &SymBlock) -> Result<(), UpdownError> {
        let m = change.dofs.len();
        if change.block.len() != m * m {
            return Err(UpdownError::DimensionMismatch {
                what: "change block",
                expected: m * m,
                got: change.block.len(),
            });
        }
        if let Some(&d) = change.dofs.iter().find(|&&d| d as usize >= self.n) {
            return Err(UpdownError::DimensionMismatch {
                what: "change dof bound",
                expected: self.n,
                got: d as usize,
            });
        }
        if let Some(index) = change.block.iter().position(|v| !v.is_finite()) {
            return Err(UpdownError::NonFinite {
                what: "change block",
                index,
            });
        }
        Ok(())
    }

    fn check_sparse(&self, dofs: &[u32], values: usize) -> Result<(), UpdownError> {
        if values != dofs.len() {
            return Err(UpdownError::DimensionMismatch {
                what: "sparse right-hand side values",
                expected: dofs.len(),
                got: values,
            });
        }
        if let Some(&d) = dofs.iter().find(|&&d| d as usize >= self.n) {
            return Err(UpdownError::DimensionMismatch {
                what: "right-hand side dof bound",
                expected: self.n,
                got: d as usize,
            });
        }
        Ok(())
    }

    /// Dimension of the system.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Counters and timings.
    pub fn stats(&self) -> &UpdownStats {
        &self.stats
    }

    /// The fill-reducing ordering: row `i` of the factor is dof `permutation()[i]`.
    pub fn permutation(&self) -> &[usize] {
        &self.perm_fwd
    }

    /// `(columns, pattern rows below them)` of every supernode (panel) of the factor, in
    /// elimination order. For inspection; allocates.
    pub fn supernode_shapes(&self) -> Vec<(usize, usize)> {
        let sym = self.supernodal();
        (0..sym.n_supernodes())
            .map(|s| {
                let w = sym.supernode_end()[s] - sym.supernode_begin()[s];
                (w, sym.pattern(s).len())
            })
            .collect()
    }

    /// The factor L of `P K Pᵀ` in compressed sparse column form: `(col_ptr, row_idx,
    /// values)` with the diagonal first in each column and sorted rows. Explicit zeros of
    /// relaxed supernodes are included. For tests and inspection; allocates.
    pub fn factor_csc(&self) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
        let sym = self.supernodal();
        let mut col_ptr = Vec::with_capacity(self.n + 1);
        col_ptr.push(0);
        let mut rows = Vec::with_capacity(self.stats.nnz_l);
        let mut vals = Vec::with_capacity(self.stats.nnz_l);
        for s in 0..sym.n_supernodes() {
            let (begin, end) = (sym.supernode_begin()[s], sym.supernode_end()[s]);
            let ncols = end - begin;
            let pattern = sym.pattern(s);
            let ld = ncols + pattern.len();
            let base = sym.col_ptr_for_val()[s];
            for jj in 0..ncols {
                let col = &self.values[base + jj * ld..base + (jj + 1) * ld];
                for r in jj..ncols {
                    rows.push(begin + r);
                    vals.push(col[r]);
                }
                for (t, &i) in pattern.iter().enumerate() {
                    rows.push(i);
                    vals.push(col[ncols + t]);
                }
                col_ptr.push(rows.len());
            }
        }
        (col_ptr, rows, vals)
    }
}
