//! The seam between [`SequenceSolver`](crate::SequenceSolver) and the algorithms it runs.
//!
//! Each [`Strategy`](crate::Strategy) keeps its between-system state in a type of the
//! module of its algorithm — [`PcgStrategy`](crate::pcg) (Algorithm 1),
//! [`ReorthoStrategy`](crate::reortho) (end of §3.1), [`GirksStrategy`](crate::girks)
//! (§3.2), [`SrksStrategy`](crate::srks) (Algorithms 2–3, §3.3),
//! [`AdaptiveStrategy`](crate::adaptive) and the direct solvers of `direct.rs` — behind
//! [`SequenceStrategy`]. The sequence solver does what every strategy shares: input
//! validation, the IC(ξ) preconditioner of §3.1, the stopping reference, the
//! certificates of early stopping, timing, and the report.
//!
//! What a strategy may use of that shared state for one system is lent to it in a
//! [`Context`]; the iterative strategies run CG through [`Context::cg`], so that the
//! stopping test, the observer and the early stop are the same for all of them.

use crate::error::SolveError;
use crate::ic::IncompleteCholesky;
use crate::kernels::Exec;
use crate::params::{Params, SolveInfo};
use crate::pcg::{
    CgWorkspace, EarlyStop, Hooks, cg_core, rel_residual_of_product, true_rel_residual,
};
use crate::ritz::RitzSelection;
use cholesky_updown::{CsrMatrix, SymBlock};

/// One system `K^k u = f^k` of the sequence.
#[derive(Clone, Copy)]
pub(crate) struct System<'a> {
    /// `K^k`, already updated by the caller.
    pub k: &'a CsrMatrix,
    /// `f^k`.
    pub f: &'a [f64],
    /// The explicit change `K^k − K^(k−1)`, when the caller knows it.
    pub change: Option<&'a [SymBlock]>,
}

/// What the sequence solver lends a strategy for one solve.
pub(crate) struct Context<'a> {
    pub exec: &'a Exec,
    pub params: &'a Params,
    pub ws: &'a mut CgWorkspace,
    /// Systems solved successfully before this one in the sequence (0: the first).
    pub solved: usize,
    /// The IC(ξ) factor in use; `Some` for every iterative strategy.
    pub precond: Option<&'a IncompleteCholesky>,
    /// True when `precond` was built for this solve.
    pub precond_built: bool,
    /// Absolute stopping threshold on `‖g‖`.
    pub tol_abs: f64,
    pub observer: Option<&'a mut (dyn FnMut(usize, f64) + Send + 'static)>,
    /// The caller's acceptance test, when a certified solve can stop early.
    pub early_stop: Option<EarlyStop<'a>>,
    /// Smallest Ritz value of `M⁻¹K` for the preconditioner in use, once estimated. A
    /// strategy that can estimate it sets it when it is `None`.
    pub lambda_min: Option<f64>,
    /// Set by a strategy to have IC(ξ) rebuilt from the next system's matrix.
    pub rebuild_precond: bool,
    /// `K`'s rows have not been checked yet ([`CsrMatrix::scan_rows`]): a strategy that
    /// reads `K` only for the residual leaves the check to it
    /// ([`Context::rel_residual`]); one that reads more calls
    /// [`Context::check_matrix`] first.
    pub k_unchecked: bool,
    /// The faults the residual's check found (none when it passed or did not run).
    pub k_faults: cholesky_updown::RowFaults,
}

impl Context<'_> {
    /// Runs CG on `sys` from `u` with the shared preconditioner, stopping test and
    /// observer, plus the strategy's `hooks`; `certified` lends it the caller's early
    /// stop (once per solve). Fills `info.iterations`, `residuals`, `iter_s` and the true
    /// `rel_residual` of the final `u`.
    ///
    /// # Panics
    /// Without a preconditioner (the sequence solver builds one for every iterative
    /// strategy).
    pub fn cg<'h>(
        &'h mut self,
        sys: &System<'_>,
        u: &mut [f64],
        mut hooks: Hooks<'h>,
        certified: bool,
        info: &mut SolveInfo,
    ) -> Result<(), SolveError> {
        let m = self
            .precond
            .expect("the sequence solver builds IC(ξ) for every iterative strategy");
        hooks.observer = self.observer.as_deref_mut();
        if certified && let Some(stop) = self.early_stop.take() {
            hooks.early_stop = Some(stop);
        }
        let res = cg_core(
            self.exec,
            sys.k,
            m,
            sys.f,
            u,
            self.ws,
            self.tol_abs,
            self.params.max_iter,
            hooks,
            info,
        );
        info.rel_residual = true_rel_residual(self.exec, sys.k, sys.f, u, &mut self.ws.t);
        res
    }

    /// `‖f − K u‖ / ‖f‖`. With `k_unchecked`, the rows of `K` are checked in the same
    /// pass ([`Exec::checked_spmv`]); a fault is kept in `k_faults` for the sequence
    /// solver to report, and the residual is then NaN.
    pub fn rel_residual(&mut self, sys: &System<'_>, u: &[f64]) -> f64 {
        if !self.k_unchecked {
            return true_rel_residual(self.exec, sys.k, sys.f, u, &mut self.ws.t);
        }
        let t = &mut self.ws.t;
        let faults = self.exec.checked_spmv(sys.k, u, t);
        self.k_unchecked = false;
        if faults != cholesky_updown::RowFaults::default() {
            self.k_faults = faults;
            return f64::NAN;
        }
        rel_residual_of_product(self.exec, sys.f, t)
    }

    /// Checks `K` now if it has not been ([`Context::k_unchecked`]), before a strategy
    /// reads more of it than the residual.
    ///
    /// # Errors
    /// [`SolveError::InvalidMatrix`] or [`SolveError::NonFinite`] for `K`.
    pub fn check_matrix(&mut self, k: &CsrMatrix) -> Result<(), SolveError> {
        if self.k_unchecked {
            self.k_unchecked = false;
            fault_error(k, self.exec.scan_rows(k))?;
        }
        Ok(())
    }
}

/// The error for the faults of `k`'s rows, structure first ([`SolveError::InvalidMatrix`],
/// then [`SolveError::NonFinite`]); `Ok` for none.
pub(crate) fn fault_error(
    k: &CsrMatrix,
    faults: cholesky_updown::RowFaults,
) -> Result<(), SolveError> {
    if let Some(row) = faults.structure {
        return Err(SolveError::InvalidMatrix(k.row_fault(row)));
    }
    if let Some(index) = faults.non_finite {
        return Err(SolveError::NonFinite { what: "K", index });
    }
    Ok(())
}

/// What a strategy recycles, for the accessors of the sequence solver.
#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct Recycled<'a> {
    /// Size of the recycled space (Ritz vectors, GIRKS directions).
    pub size: usize,
    /// The Ritz analysis of the first system.
    pub ritz: Option<&'a RitzSelection>,
    /// Ritz values of the vectors in use.
    pub kept_values: &'a [f64],
    /// Ritz refreshes done along the sequence.
    pub refreshes: usize,
}

/// The between-system state of one strategy.
pub(crate) trait SequenceStrategy: Send {
    /// Solves `sys`, leaving the solution in `u` (zeroed, or the caller's start) and
    /// filling `info`, including the true `rel_residual` of `u` (also on error).
    fn solve(
        &mut self,
        cx: &mut Context<'_>,
        sys: &System<'_>,
        u: &mut [f64],
        info: &mut SolveInfo,
    ) -> Result<(), SolveError>;

    /// The IC(ξ) preconditioner was rebuilt on request: drops what described `M⁻¹K`
    /// for the old `M`.
    fn preconditioner_rebuilt(&mut self) {}

    /// A system was refused before solving: state that follows `K` through the
    /// explicit changes can no longer be chained.
    fn missed_change(&mut self) {}

    /// What is recycled now.
    fn recycled(&self) -> Recycled<'_> {
        Recycled::default()
    }
}
