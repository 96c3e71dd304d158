//! The direct strategies of a sequence, both on the sparse Cholesky factor
//! [`UpdatableCholesky`] of [`cholesky_updown`].
//!
//! - [`Strategy::Direct`]: a fresh numeric factorisation of every `K^k` (AMD ordering;
//!   the symbolic analysis is redone only when the pattern changes), the baseline the
//!   recycling strategies are compared with.
//! - [`Strategy::DirectUpdate`]: the factor of the first matrix follows the explicit
//!   changes `K ← K + Lᵀ B L` by sparse rank-k up/downdates (Davis & Hager 1999) and is
//!   refactorised only when that is expected to be cheaper, when no change is given,
//!   when an update fails or when round-off has made the solution inaccurate.
//!
//! # References
//! - T. A. Davis, W. W. Hager, "Modifying a sparse Cholesky factorization", SIAM J.
//!   Matrix Anal. Appl. 20 (1999) 606–627, doi:10.1137/S0895479897321076.

use std::time::Instant;

#[cfg(doc)]
use crate::Strategy;
use crate::error::SolveError;
use crate::params::{Params, SolveInfo};
use crate::strategy::{Context, SequenceStrategy, System};
use cholesky_updown::ordering::{Analysis, FillOrdering};
use cholesky_updown::{CsrMatrix, SymBlock};
use cholesky_updown::{UpdatableCholesky, UpdownError, UpdownParams};

/// [`Strategy::Direct`]: factor every system afresh.
#[derive(Debug, Default)]
pub(crate) struct DirectStrategy {
    factor: Option<UpdatableCholesky>,
}

impl SequenceStrategy for DirectStrategy {
    fn solve(
        &mut self,
        cx: &mut Context<'_>,
        sys: &System<'_>,
        u: &mut [f64],
        info: &mut SolveInfo,
    ) -> Result<(), SolveError> {
        let (k, f) = (sys.k, sys.f);
        let t = Instant::now();
        let c = match self.factor.as_mut() {
            Some(c) => {
                c.refactor(k).map_err(updown_error)?;
                c
            }
            None => {
                // Never updated, so nothing to roll back.
                let up = UpdownParams {
                    ordering: FillOrdering::Amd,
                    rollback: false,
                    ..UpdownParams::default()
                };
                self.factor
                    .insert(UpdatableCholesky::with_params(k, up).map_err(updown_error)?)
            }
        };
        let total = t.elapsed().as_secs_f64();
        let symbolic = c.stats().symbolic_seconds.min(total);
        info.setup_s = symbolic;
        info.precond_s = total - symbolic;
        info.precond_nnz = c.stats().nnz_l;
        let t = Instant::now();
        u.copy_from_slice(f);
        c.solve_in_place(u).map_err(updown_error)?;
        info.iter_s = t.elapsed().as_secs_f64();
        info.rel_residual = cx.rel_residual(sys, u);
        Ok(())
    }
}

/// [`Strategy::DirectUpdate`]: the factor follows the explicit changes.
#[derive(Debug, Default)]
pub(crate) struct DirectUpdateStrategy {
    factor: Option<UpdatableCholesky>,
    /// A symbolic analysis for the first factorisation.
    analysis: Option<Analysis>,
    /// The last solution and right-hand side.
    last_u: Vec<f64>,
    last_f: Vec<f64>,
}

impl DirectUpdateStrategy {
    /// Starts with a symbolic analysis made earlier of the first matrix's pattern (it is
    /// ignored if the pattern differs).
    pub fn new(analysis: Option<Analysis>) -> Self {
        Self {
            analysis,
            ..Self::default()
        }
    }

    /// Absorbs `changes` in the factor, or, with one block and the same `f` as the last
    /// solve, also solves: `u_new = u_old − K_new⁻¹ (ΔK u_old)` (`K_new u_new = f = K_old
    /// u_old`), in the update's own pass over the block's tree path (forward) plus one
    /// backward solve. Returns `(failed, solved)`.
    fn absorb(
        c: &mut UpdatableCholesky,
        changes: &[SymBlock],
        same_f: bool,
        last_u: &[f64],
        u: &mut [f64],
        update_s: &mut f64,
    ) -> (bool, bool) {
        match <&[SymBlock; 1]>::try_from(changes) {
            Ok([b]) if same_f => {
                u.copy_from_slice(last_u);
                let res = c.update_and_solve_change(b, u);
                *update_s = c.stats().last_update_seconds;
                match res {
                    Ok(()) => (false, true),
                    Err(_) => (true, false),
                }
            }
            _ => {
                let failed = changes.iter().any(|b| {
                    let res = c.update(b);
                    *update_s += c.stats().last_update_seconds;
                    res.is_err()
                });
                (failed, false)
            }
        }
    }

    /// A fresh factorisation of `k`, analysing its pattern on the first call.
    fn factor_afresh(&mut self, k: &CsrMatrix, params: &Params) -> Result<(), SolveError> {
        match self.factor.as_mut() {
            Some(c) if c.n() == k.nrows => c.refactor(k).map_err(updown_error),
            _ => {
                // A failed update is followed by a refactorisation, so no rollback.
                let up = UpdownParams {
                    ordering: params.ordering,
                    rollback: false,
                    threads: params.threads,
                    ..UpdownParams::default()
                };
                let c = UpdatableCholesky::with_analysis(k, up, self.analysis.take())
                    .map_err(updown_error)?;
                self.factor = Some(c);
                Ok(())
            }
        }
    }
}

impl SequenceStrategy for DirectUpdateStrategy {
    /// A missing change, a failed update, a change expected to cost more than a
    /// refactorisation ([`refactor_is_cheaper`]) or a residual above `tol` triggers a
    /// refactorisation of `k`.
    fn solve(
        &mut self,
        cx: &mut Context<'_>,
        sys: &System<'_>,
        u: &mut [f64],
        info: &mut SolveInfo,
    ) -> Result<(), SolveError> {
        let (k, f) = (sys.k, sys.f);
        let mut solved = false;
        let fresh = match (self.factor.as_mut(), sys.change) {
            (Some(c), Some(changes))
                if c.n() == k.nrows
                    && cx.solved > 0
                    && !refactor_is_cheaper(c, changes, cx.params) =>
            {
                let t = Instant::now();
                let same_f = self.last_u.len() == f.len() && self.last_f == f;
                let failed;
                (failed, solved) =
                    Self::absorb(c, changes, same_f, &self.last_u, u, &mut info.update_s);
                // `setup_s` holds the update, and the solve when done with it.
                info.setup_s = t.elapsed().as_secs_f64();
                failed
            }
            _ => true,
        };
        if fresh {
            cx.check_matrix(k)?;
            let t = Instant::now();
            self.factor_afresh(k, cx.params)?;
            info.precond_s = t.elapsed().as_secs_f64();
            info.recomputed_projector = true;
        }
        let c = self.factor.as_mut().expect("built above");
        info.precond_nnz = c.stats().nnz_l;
        let t = Instant::now();
        if !solved {
            u.copy_from_slice(f);
            c.solve_in_place(u).map_err(updown_error)?;
        }
        info.iter_s = t.elapsed().as_secs_f64();
        info.rel_residual = cx.rel_residual(sys, u);
        if !fresh && info.rel_residual > cx.params.tol {
            // Round-off accumulated over many updates: start again from `k` (checked
            // by the residual's pass: a fault there makes the residual NaN).
            let t = Instant::now();
            c.refactor(k).map_err(updown_error)?;
            u.copy_from_slice(f);
            c.solve_in_place(u).map_err(updown_error)?;
            info.precond_s += t.elapsed().as_secs_f64();
            info.recomputed_projector = true;
            info.rel_residual = cx.rel_residual(sys, u);
        }
        self.last_u.clear();
        self.last_u.extend_from_slice(u);
        self.last_f.clear();
        self.last_f.extend_from_slice(f);
        Ok(())
    }
}

/// Whether absorbing `changes` one by one is expected to take longer than a numeric
/// factorisation. A fragment pinned in one step brings one block per dof (tens of
/// thousands when half a specimen is cut free), where a single refactorisation is far
/// cheaper.
///
/// The estimate uses counts only, never measured times, so the decision (and with it
/// every bit of the results) does not depend on the machine's load: a factorisation costs
/// `Σ c² / F` seconds, an update `16 B` per entry of L it rewrites (read and written) at
/// the bandwidth `B` (`F`, `B`: the [`AutoParams`](crate::AutoParams) constants), with
/// the entries counted over the updates absorbed so far; before any, an update is taken
/// as 1/64 of a factorisation (the ratio measured on a 240k-dof lattice).
fn refactor_is_cheaper(c: &UpdatableCholesky, changes: &[SymBlock], p: &Params) -> bool {
    let st = c.stats();
    let factor_s = st.factor_flops / p.auto.factor_rate;
    let per_update_s = if st.updates_since_refactor > 0 {
        16.0 * st.update_entries_since_refactor as f64
            / st.updates_since_refactor as f64
            / p.auto.bandwidth
    } else {
        factor_s / 64.0
    };
    changes.len() as f64 * per_update_s > factor_s
}

fn updown_error(e: UpdownError) -> SolveError {
    match e {
        UpdownError::NotPositiveDefinite { dof, .. } => {
            SolveError::NotPositiveDefinite { pivot: dof }
        }
        UpdownError::OutOfMemory { bytes, what } => SolveError::OutOfMemory { bytes, what },
        other => SolveError::Factorization(other.to_string()),
    }
}
