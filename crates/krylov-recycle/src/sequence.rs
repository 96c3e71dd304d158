//! [`SequenceSolver`]: one object that keeps, between the systems `K^k u^k = f^k` of a
//! sequence, everything worth recycling — the IC(ξ) factor of `K⁰` (paper §3.1: computed
//! once, reused unless [`SequenceSolver::refresh_preconditioner`] is called), the GIRKS
//! directions, the SRKS Ritz vectors with `CᵀK`/`CᵀKC`, the symbolic Cholesky analysis,
//! and the CG workspace.
//!
//! The first system of every iterative strategy is a plain PCG (with re-orthogonalisation
//! for `PcgReortho` and `Girks`); what it leaves behind is used from the second system
//! on. A change of dimension starts a new sequence (as [`SequenceSolver::reset`]).

use std::time::Instant;

use crate::adaptive::AdaptiveState;
use crate::csr::{CsrMatrix, SymBlock};
use crate::direct::DirectSolver;
use crate::error::SolveError;
use crate::girks::GirksBasis;
use crate::ic::{IcParams, IncompleteCholesky};
use crate::kernels::Exec;
use crate::op::Precond;
use crate::params::{Params, SolveInfo, StopRule, Strategy};
use crate::pcg::{
    CgWorkspace, DirStore, EarlyStop, Hooks, Lanczos, cg_core, check_vec, finish,
    true_rel_residual, validate_matrix,
};
use crate::ritz::{RitzSelection, ritz_values, select_ritz};
use crate::srks::Projector;
use crate::updown::{UpdatableCholesky, UpdownError, UpdownParams};

type Observer = Box<dyn FnMut(usize, f64) + Send>;

/// Keeps the state (preconditioner, recycled spaces, factor) between the systems of a
/// sequence.
pub struct SequenceSolver {
    params: Params,
    exec: Exec,
    ws: CgWorkspace,
    n: usize,
    systems: usize,
    ic: Option<IncompleteCholesky>,
    refresh_ic: bool,
    /// Time and attempts of a [`SequenceSolver::rebuild_preconditioner`] call, reported
    /// with the next solve.
    rebuilt_ic: Option<(f64, usize)>,
    direct: Option<DirectSolver>,
    updatable: Option<UpdatableCholesky>,
    projector: Option<Projector>,
    ritz: Option<RitzSelection>,
    girks: Option<GirksBasis>,
    dirs: DirStore,
    lanczos: Lanczos,
    adapt: AdaptiveState,
    last_iterations: usize,
    /// The strategy that runs: `params.strategy`, or the choice of `Auto`.
    active: Strategy,
    chosen: Option<(Strategy, String)>,
    observer: Option<Observer>,
    /// Smallest Ritz value of `M⁻¹K⁰` (first system), for [`SequenceSolver::solve_certified`].
    lambda_min: Option<f64>,
    /// `DirectUpdate`: the last solution and right-hand side.
    last_u: Vec<f64>,
    last_f: Vec<f64>,
    /// A symbolic analysis for the next `DirectUpdate` factorisation.
    analysis: Option<crate::ordering::Analysis>,
}

/// What the test of [`SequenceSolver::solve_certified`] sees after each iteration.
#[derive(Debug, Clone, Copy)]
pub struct Certificate<'a> {
    /// Iterations done.
    pub iteration: usize,
    /// The current iterate `u_i`.
    pub u: &'a [f64],
    /// Estimated upper bound of the energy norm of the error, `‖u − u_i‖_K`.
    pub energy_error: f64,
}

impl std::fmt::Debug for SequenceSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SequenceSolver")
            .field("params", &self.params)
            .field("n", &self.n)
            .field("systems", &self.systems)
            .field("precond_nnz", &self.ic.as_ref().map(|l| l.nnz()))
            .field("recycled", &self.recycled())
            .field("chosen", &self.chosen)
            .field("observer", &self.observer.is_some())
            .finish()
    }
}

impl SequenceSolver {
    /// A solver for a new sequence. Builds the thread pool when `params.threads > 1`.
    ///
    /// # Errors
    /// [`ParamError`](crate::ParamError) when a parameter is out of range
    /// ([`Params::validate`]).
    pub fn new(params: Params) -> Result<Self, crate::ParamError> {
        params.validate()?;
        Ok(Self {
            exec: Exec::new(params.threads),
            ws: CgWorkspace::default(),
            n: 0,
            systems: 0,
            ic: None,
            refresh_ic: false,
            rebuilt_ic: None,
            direct: None,
            updatable: None,
            projector: None,
            ritz: None,
            girks: None,
            dirs: DirStore::default(),
            lanczos: Lanczos::default(),
            adapt: AdaptiveState::default(),
            last_iterations: 0,
            active: params.strategy,
            chosen: None,
            observer: None,
            lambda_min: None,
            last_u: Vec::new(),
            last_f: Vec::new(),
            analysis: None,
            params,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Calls `f(iteration, |g_i|)` after each iteration (and with iteration 0 for
    /// `|g_0|`) of every later solve.
    pub fn set_observer(&mut self, f: impl FnMut(usize, f64) + Send + 'static) {
        self.observer = Some(Box::new(f));
    }

    /// Removes the observer.
    pub fn clear_observer(&mut self) {
        self.observer = None;
    }

    /// Rebuilds the IC(ξ) preconditioner from the matrix of the next solve.
    pub fn refresh_preconditioner(&mut self) {
        self.refresh_ic = true;
    }

    /// Builds the IC(ξ) preconditioner of `k` now; the solves that follow use it
    /// instead of the factor of `K⁰` (its time is reported in the next
    /// `SolveInfo::precond_s`). GIRKS keeps its directions, which stay valid for any
    /// preconditioner.
    ///
    /// `Srks` and `SrksExplicit` drop their Ritz vectors, and the next solve harvests new
    /// ones as the first system did: a plain PCG with the new factor whose Lanczos run
    /// gives Ritz vectors of `M⁻¹K`. The old ones approximate eigenvectors of `M⁻¹K⁰`;
    /// after a change this large they deflate next to nothing (PA at the paper's size:
    /// 296 iterations per system after the pin with them, PCG 310). From the rebuild on,
    /// these strategies therefore behave exactly as a new sequence whose first matrix is
    /// `k`. `SrksAdaptive` keeps its space, which it refreshes by its own rule.
    ///
    /// Call it when a change makes `K` far from `K⁰` in a way an incomplete factor of
    /// `K⁰` cannot follow. The typical case is constraining many dofs at once, e.g. a
    /// fragment cut loose and held by springs on its diagonal: the smooth modes of `K⁰`
    /// on that region then have a much larger energy in `K`, `M⁻¹K` gets one large
    /// eigenvalue per such mode, and CG needs ten times more iterations (measured on
    /// the three-point bend PA). Unlike [`refresh_preconditioner`](Self::refresh_preconditioner),
    /// which waits for the next solve's matrix, the factor is of `k` as given, so a
    /// caller that replays a sequence (to resume it) rebuilds exactly the same factor.
    ///
    /// Does nothing for the direct strategies (their factor follows `K` already) or
    /// before the first solve (which builds the factor of its own matrix).
    ///
    /// The `λ_min(M⁻¹K)` estimate of [`solve_certified`](Self::solve_certified) belongs
    /// to the old `M` and is dropped. `Pcg`, `Srks` and `SrksExplicit` estimate it again
    /// during the next solve, which runs to the tolerance; `SrksAdaptive` solves every
    /// later system to the tolerance: still correct, but without the early stop.
    ///
    /// # Errors
    /// As the first solve's factorisation ([`SolveError::InvalidMatrix`],
    /// [`SolveError::NonFinite`], [`SolveError::NotPositiveDefinite`]...); the previous
    /// preconditioner is then kept.
    pub fn rebuild_preconditioner(&mut self, k: &CsrMatrix) -> Result<(), SolveError> {
        let direct = matches!(self.active, Strategy::Direct | Strategy::DirectUpdate);
        if direct || self.ic.is_none() {
            return Ok(());
        }
        validate_matrix(k, self.n)?;
        let t = Instant::now();
        let ic = self.build_ic(k)?;
        let (s, attempts) = self.rebuilt_ic.unwrap_or((0.0, 0));
        self.rebuilt_ic = Some((s + t.elapsed().as_secs_f64(), attempts + ic.attempts()));
        self.ic = Some(ic);
        self.refresh_ic = false;
        // A new M: the Ritz pairs of the first system no longer describe M⁻¹K.
        self.lambda_min = None;
        if matches!(self.active, Strategy::Srks | Strategy::SrksExplicit) {
            self.projector = None;
            self.ritz = None;
        }
        Ok(())
    }

    fn build_ic(&self, k: &CsrMatrix) -> Result<IncompleteCholesky, SolveError> {
        IncompleteCholesky::new(
            k,
            &IcParams {
                xi: self.params.xi,
                fill_cap: self.params.fill_cap,
                ..Default::default()
            },
        )
    }

    /// Forgets everything (preconditioner, recycled spaces, factor): the next solve is
    /// the first of a new sequence.
    pub fn reset(&mut self) {
        self.n = 0;
        self.systems = 0;
        self.ic = None;
        self.refresh_ic = false;
        self.rebuilt_ic = None;
        self.direct = None;
        self.updatable = None;
        self.projector = None;
        self.ritz = None;
        self.girks = None;
        self.dirs = DirStore::default();
        self.lanczos = Lanczos::default();
        self.adapt = AdaptiveState::default();
        self.active = self.params.strategy;
        self.chosen = None;
        self.lambda_min = None;
        self.last_u.clear();
        self.last_f.clear();
    }

    /// Systems solved successfully since the start of the sequence.
    pub fn systems_solved(&self) -> usize {
        self.systems
    }

    /// Gives the first `DirectUpdate` factorisation a symbolic analysis made earlier of
    /// the first matrix's pattern (typically [`crate::auto::Decision::analysis`], when
    /// the caller ran [`crate::auto::decide`] itself to log the choice), so that it is
    /// not repeated. It is checked against the matrix's pattern and ignored if it does
    /// not match.
    pub fn reuse_analysis(&mut self, analysis: crate::ordering::Analysis) {
        self.analysis = Some(analysis);
    }

    /// What [`Strategy::Auto`] chose for the current sequence and why (the reason names
    /// nnz(L), the factor memory against the budget and the cost estimates); `None`
    /// before the first solve or for any other strategy.
    pub fn chosen(&self) -> Option<(Strategy, String)> {
        self.chosen.clone()
    }

    /// The strategy in use: `params.strategy`, or what [`Strategy::Auto`] chose.
    pub fn active_strategy(&self) -> Strategy {
        self.active
    }

    /// Ritz refreshes done by [`Strategy::SrksAdaptive`] in the current sequence.
    pub fn ritz_refreshes(&self) -> usize {
        self.adapt.refreshes
    }

    /// Size of the recycled space (Ritz vectors for SRKS, directions for GIRKS).
    pub fn recycled(&self) -> usize {
        match self.active {
            Strategy::Srks | Strategy::SrksExplicit | Strategy::SrksAdaptive => {
                self.projector.as_ref().map_or(0, |p| p.r)
            }
            Strategy::Girks => self.girks.as_ref().map_or(0, |g| g.len()),
            _ => 0,
        }
    }

    /// The Ritz analysis of the first system (SRKS strategies), or of the first after a
    /// [`rebuild_preconditioner`](Self::rebuild_preconditioner), once it exists.
    pub fn ritz(&self) -> Option<&RitzSelection> {
        self.ritz.as_ref()
    }

    /// Ritz values of the vectors in the SRKS recycled space (empty otherwise).
    pub fn kept_ritz_values(&self) -> &[f64] {
        self.projector.as_ref().map_or(&[], |p| &p.values)
    }

    /// The incomplete Cholesky preconditioner in use, once built.
    pub fn preconditioner(&self) -> Option<&IncompleteCholesky> {
        self.ic.as_ref()
    }

    /// Solves `K^k u = f`. `k` is the current matrix (already updated by the caller);
    /// `change`, when given, is the explicit change `K^k − K^(k−1)` used by
    /// `SrksExplicit` (others ignore it; `SrksExplicit` without it recomputes like `Srks`).
    ///
    /// `u` receives the solution; it is read as the starting point only when
    /// `params.use_initial_guess`.
    ///
    /// # Errors
    /// [`SolveError::DimensionMismatch`], [`SolveError::NonFinite`] (in `f`, `u` or `K`),
    /// [`SolveError::Breakdown`] when `K` (or the preconditioned operator) is not SPD,
    /// [`SolveError::NotPositiveDefinite`] from the factorisations,
    /// [`SolveError::NoConvergence`] with the partial solution (also left in `u`).
    pub fn solve(
        &mut self,
        k: &CsrMatrix,
        f: &[f64],
        change: Option<&[SymBlock]>,
        u: &mut [f64],
    ) -> Result<SolveInfo, SolveError> {
        self.solve_with(k, f, change, u, None)
    }

    /// [`solve`](Self::solve) that stops as soon as `accept` says the iterate is good
    /// enough for the caller's purpose (`SolveInfo::stopped_early`), or at the
    /// tolerance. `accept` is called after every iteration with the iterate and an
    /// estimated bound of its error in the energy norm,
    ///
    /// ```text
    /// ‖u − u_i‖²_K = g_iᵀ K⁻¹ g_i ≤ (g_i, M⁻¹ g_i) / λ_min(M⁻¹K),
    /// ```
    ///
    /// with `λ_min(M⁻¹K^k)` estimated by `params.certify_safety` times the smallest Ritz
    /// value of the first system's Lanczos tridiagonal (converged to the tolerance, so
    /// accurate for `K⁰`). The bound is an estimate, not a proof: it holds while the
    /// changes along the sequence lower `λ_min` by less than that factor. The first
    /// system is always solved to the tolerance; so is every system of a strategy
    /// without that Ritz value (`PcgReortho`, `Girks`, the direct ones, and `SrksAdaptive`
    /// once it has rebuilt its preconditioner or after a
    /// [`rebuild_preconditioner`](Self::rebuild_preconditioner)). After a rebuild, the
    /// next system of `Pcg`, `Srks` and `SrksExplicit` is solved to the tolerance and
    /// gives the estimate for the new preconditioner.
    ///
    /// An elastic-prediction fracture run uses it to stop once the bond with the
    /// smallest critical load factor provably cannot change.
    ///
    /// # Errors
    /// As [`solve`](Self::solve).
    pub fn solve_certified(
        &mut self,
        k: &CsrMatrix,
        f: &[f64],
        change: Option<&[SymBlock]>,
        u: &mut [f64],
        accept: &mut dyn FnMut(&Certificate<'_>) -> bool,
    ) -> Result<SolveInfo, SolveError> {
        self.solve_with(k, f, change, u, Some(accept))
    }

    fn solve_with(
        &mut self,
        k: &CsrMatrix,
        f: &[f64],
        change: Option<&[SymBlock]>,
        u: &mut [f64],
        accept: Option<&mut dyn FnMut(&Certificate<'_>) -> bool>,
    ) -> Result<SolveInfo, SolveError> {
        if let Err(e) = self.validate(k, f, u) {
            // The explicit updates can no longer be chained from the stored CᵀK.
            if let Some(p) = self.projector.as_mut() {
                p.valid = false;
            }
            return Err(e);
        }
        let n = k.nrows;
        if n != self.n {
            self.reset();
            self.n = n;
        }
        self.ws.resize(n);
        if !self.params.use_initial_guess {
            u.fill(0.0);
        }
        if self.params.strategy == Strategy::Auto && self.chosen.is_none() {
            let d = crate::auto::decide(k, &self.params);
            self.active = d.strategy;
            if d.strategy == Strategy::DirectUpdate {
                // The analysis already picked the ordering: do not redo both.
                self.params.ordering = d.ordering;
            }
            self.chosen = Some((d.strategy, d.reason));
            self.analysis = d.analysis;
        }
        let res = match self.active {
            Strategy::Direct => self.solve_direct(k, f, u),
            Strategy::DirectUpdate => self.solve_direct_update(k, f, change, u),
            _ => self.solve_iterative(k, f, change, u, accept),
        };
        if res.is_ok() {
            self.systems += 1;
        }
        res.map(|mut info| {
            info.strategy = Some(self.active);
            info
        })
    }

    fn validate(&self, k: &CsrMatrix, f: &[f64], u: &[f64]) -> Result<(), SolveError> {
        let n = k.nrows;
        validate_matrix(k, n)?;
        check_vec("f", f, n)?;
        if u.len() != n {
            return Err(SolveError::DimensionMismatch {
                what: "u",
                expected: n,
                got: u.len(),
            });
        }
        if self.params.use_initial_guess {
            check_vec("u", u, n)?;
        }
        Ok(())
    }

    fn solve_direct(
        &mut self,
        k: &CsrMatrix,
        f: &[f64],
        u: &mut [f64],
    ) -> Result<SolveInfo, SolveError> {
        let mut info = SolveInfo::default();
        let t = Instant::now();
        if !self.direct.as_ref().is_some_and(|d| d.matches(k)) {
            self.direct = Some(DirectSolver::new(k)?);
        }
        info.setup_s = t.elapsed().as_secs_f64();
        let d = self.direct.as_mut().expect("built above");
        let t = Instant::now();
        d.factor(k)?;
        info.precond_s = t.elapsed().as_secs_f64();
        info.precond_nnz = d.nnz_l();
        let t = Instant::now();
        u.copy_from_slice(f);
        d.solve_in_place(u);
        info.iter_s = t.elapsed().as_secs_f64();
        info.rel_residual = true_rel_residual(&self.exec, k, f, u, &mut self.ws.t);
        Ok(info)
    }

    /// [`Strategy::DirectUpdate`]: the factor follows the explicit changes; a missing
    /// change, a failed update, a change expected to cost more than a refactorisation
    /// ([`refactor_is_cheaper`]) or a residual above `tol` triggers a refactorisation of
    /// `k`.
    fn solve_direct_update(
        &mut self,
        k: &CsrMatrix,
        f: &[f64],
        change: Option<&[SymBlock]>,
        u: &mut [f64],
    ) -> Result<SolveInfo, SolveError> {
        let mut info = SolveInfo::default();
        // One block and the same f as the last solve: u_new = u_old − K_new⁻¹ (ΔK u_old)
        // (K_new u_new = f = K_old u_old), done in the update's own pass over the block's
        // tree path (forward) plus one backward solve; `setup_s` then holds both.
        let single = change.and_then(|ch| <&[SymBlock; 1]>::try_from(ch).ok());
        let mut corrected = false;
        let fresh = match (self.updatable.as_mut(), change) {
            (Some(c), Some(changes))
                if c.n() == k.nrows
                    && self.systems > 0
                    && !refactor_is_cheaper(c, changes, &self.params) =>
            {
                let t = Instant::now();
                let mut failed = false;
                match single {
                    Some([b]) if self.last_u.len() == f.len() && self.last_f == f => {
                        u.copy_from_slice(&self.last_u);
                        match c.update_and_solve_change(b, u) {
                            Ok(()) => corrected = true,
                            Err(_) => failed = true,
                        }
                    }
                    _ => {
                        for b in changes {
                            if c.update(b).is_err() {
                                failed = true;
                                break;
                            }
                        }
                    }
                }
                info.setup_s = t.elapsed().as_secs_f64();
                failed
            }
            _ => true,
        };
        if fresh {
            let t = Instant::now();
            match self.updatable.as_mut() {
                Some(c) if c.n() == k.nrows => c.refactor(k).map_err(updown_error)?,
                _ => {
                    // A failed update is followed by a refactorisation, so no rollback.
                    let up = UpdownParams {
                        ordering: self.params.ordering,
                        rollback: false,
                        threads: self.params.threads,
                        ..UpdownParams::default()
                    };
                    self.updatable = Some(
                        UpdatableCholesky::with_analysis(k, up, self.analysis.take())
                            .map_err(updown_error)?,
                    );
                }
            }
            info.precond_s = t.elapsed().as_secs_f64();
            info.recomputed_projector = true;
        }
        let c = self.updatable.as_mut().expect("built above");
        info.precond_nnz = c.stats().nnz_l;
        let t = Instant::now();
        if !corrected {
            u.copy_from_slice(f);
            c.solve_in_place(u).map_err(updown_error)?;
        }
        info.iter_s = t.elapsed().as_secs_f64();
        info.rel_residual = true_rel_residual(&self.exec, k, f, u, &mut self.ws.t);
        let accurate = info.rel_residual <= self.params.tol;
        if !fresh && !accurate {
            // Round-off accumulated over many updates: start again from `k`.
            let t = Instant::now();
            c.refactor(k).map_err(updown_error)?;
            u.copy_from_slice(f);
            c.solve_in_place(u).map_err(updown_error)?;
            info.precond_s += t.elapsed().as_secs_f64();
            info.recomputed_projector = true;
            info.rel_residual = true_rel_residual(&self.exec, k, f, u, &mut self.ws.t);
        }
        self.last_u.clear();
        self.last_u.extend_from_slice(u);
        self.last_f.clear();
        self.last_f.extend_from_slice(f);
        Ok(info)
    }

    fn solve_iterative(
        &mut self,
        k: &CsrMatrix,
        f: &[f64],
        change: Option<&[SymBlock]>,
        u: &mut [f64],
        accept: Option<&mut dyn FnMut(&Certificate<'_>) -> bool>,
    ) -> Result<SolveInfo, SolveError> {
        let n = k.nrows;
        let p = &self.params;
        let mut info = SolveInfo::default();
        let strategy = self.active;
        let adaptive = strategy == Strategy::SrksAdaptive;
        let ic_built = self.ic.is_none() || self.refresh_ic;
        // Preconditioner (paper §3.1: built on K⁰, reused along the sequence).
        if let Some((s, attempts)) = self.rebuilt_ic.take() {
            info.precond_s = s;
            info.precond_attempts = attempts;
        }
        if ic_built {
            let t = Instant::now();
            let ic = self.build_ic(k)?;
            info.precond_attempts += ic.attempts();
            self.ic = Some(ic);
            self.refresh_ic = false;
            // A new M: the Ritz value of the first system no longer describes M⁻¹K.
            if self.systems > 0 {
                self.lambda_min = None;
            }
            info.precond_s += t.elapsed().as_secs_f64();
        }
        let ic = self.ic.as_ref().expect("built above");
        info.precond_shift = ic.shift();
        info.precond_nnz = ic.nnz();
        let m: &dyn Precond = ic;
        let exec = &self.exec;
        let nf = exec.norm(f);
        let g_ref = match p.stop {
            StopRule::RelativeToRhs => nf,
            StopRule::RelativeToInitialResidual if p.use_initial_guess => {
                true_rel_residual(exec, k, f, u, &mut self.ws.t) * if nf > 0.0 { nf } else { 1.0 }
            }
            StopRule::RelativeToInitialResidual => nf,
        };
        let tol_abs = p.tol * g_ref;
        let max_iter = p.max_iter;
        let observer = self.observer.as_deref_mut();
        let mu = self
            .lambda_min
            .filter(|_| self.systems > 0)
            .map(|t| t * p.certify_safety)
            .filter(|&mu| mu > 0.0 && mu.is_finite());
        let mut certify;
        let mut early_stop: Option<EarlyStop<'_>> = match (accept, mu) {
            (Some(accept), Some(mu)) => {
                certify = move |iteration: usize, u: &[f64], gz: f64| {
                    accept(&Certificate {
                        iteration,
                        u,
                        energy_error: (gz.max(0.0) / mu).sqrt(),
                    })
                };
                Some(&mut certify)
            }
            _ => None,
        };
        let first = self.systems == 0;
        let res = match strategy {
            Strategy::Pcg => {
                // The first system's Lanczos coefficients give λ_min(M⁻¹K⁰) (no vectors);
                // after a rebuilt preconditioner, the next system's give it for the new M.
                let estimate = first || self.lambda_min.is_none();
                if estimate {
                    self.lanczos.clear(n);
                    self.lanczos.v_limit = Some(0);
                    self.lanczos.alpha.reserve(max_iter.min(1 << 16));
                    self.lanczos.beta.reserve(max_iter.min(1 << 16));
                }
                let r = cg_core(
                    exec,
                    k,
                    m,
                    f,
                    u,
                    &mut self.ws,
                    tol_abs,
                    max_iter,
                    Hooks {
                        observer,
                        early_stop: early_stop.take(),
                        lanczos: if estimate {
                            Some(&mut self.lanczos)
                        } else {
                            None
                        },
                        ..Default::default()
                    },
                    &mut info,
                );
                if r.is_ok() && estimate {
                    let lz = &self.lanczos;
                    self.lambda_min = ritz_values(&lz.alpha, &lz.beta, lz.alpha.len())
                        .last()
                        .copied();
                }
                r
            }
            Strategy::PcgReortho => {
                self.dirs.clear(n);
                cg_core(
                    exec,
                    k,
                    m,
                    f,
                    u,
                    &mut self.ws,
                    tol_abs,
                    max_iter,
                    Hooks {
                        observer,
                        reortho: Some(&mut self.dirs),
                        ..Default::default()
                    },
                    &mut info,
                )
            }
            Strategy::Girks => {
                self.dirs.clear(n);
                if let Some(basis) = self.girks.as_mut() {
                    let t = Instant::now();
                    residual(exec, k, f, u, &mut self.ws.t);
                    basis.coarse(exec, &self.ws.t, u);
                    info.setup_s += t.elapsed().as_secs_f64();
                    info.recycled = basis.len();
                    cg_core(
                        exec,
                        k,
                        m,
                        f,
                        u,
                        &mut self.ws,
                        tol_abs,
                        max_iter,
                        Hooks {
                            observer,
                            reortho: Some(&mut self.dirs),
                            correction: Some(basis),
                            ..Default::default()
                        },
                        &mut info,
                    )
                } else {
                    let r = cg_core(
                        exec,
                        k,
                        m,
                        f,
                        u,
                        &mut self.ws,
                        tol_abs,
                        max_iter,
                        Hooks {
                            observer,
                            reortho: Some(&mut self.dirs),
                            ..Default::default()
                        },
                        &mut info,
                    );
                    if r.is_ok() {
                        let mut dirs = std::mem::take(&mut self.dirs);
                        if let Some(cap) = p.max_recycled {
                            dirs.truncate(cap);
                        }
                        dirs.w.shrink_to_fit();
                        dirs.kw.shrink_to_fit();
                        self.girks = Some(GirksBasis::new(dirs));
                    }
                    r
                }
            }
            Strategy::Srks | Strategy::SrksExplicit | Strategy::SrksAdaptive => {
                let explicit = strategy != Strategy::Srks;
                if let Some(proj) = self.projector.as_mut() {
                    let t = Instant::now();
                    let mut recomputed = false;
                    if explicit {
                        let refresh = p
                            .srks_refresh_every
                            .is_some_and(|e| proj.systems_since_refresh + 1 >= e.max(1));
                        let updated = match change {
                            Some(ch) if proj.valid && !refresh => proj.update(ch),
                            _ => false,
                        };
                        if !updated {
                            proj.recompute(exec, k);
                            recomputed = true;
                        } else {
                            proj.systems_since_refresh += 1;
                        }
                    } else {
                        proj.recompute(exec, k);
                    }
                    if !proj.factor() && explicit && !recomputed {
                        proj.recompute(exec, k);
                        recomputed = true;
                        proj.factor();
                    }
                    info.recomputed_projector = explicit && recomputed;
                    if adaptive {
                        self.adapt
                            .initial_guess(exec, k, change, f, u, &mut self.ws.t, &mut info);
                    }
                    residual(exec, k, f, u, &mut self.ws.t);
                    proj.coarse(exec, &self.ws.t, u);
                    let record = adaptive && self.adapt.plan_refresh;
                    if record {
                        // Reserved here so that recording allocates nothing in the loop.
                        let last = self.last_iterations;
                        let limit = self.adapt.record_limit(last, max_iter);
                        self.lanczos.clear(n);
                        self.lanczos.v_limit = Some(limit);
                        self.lanczos.v.reserve(limit * n);
                        self.lanczos.alpha.reserve(max_iter.min(4 * limit));
                        self.lanczos.beta.reserve(max_iter.min(4 * limit));
                    }
                    info.setup_s += t.elapsed().as_secs_f64();
                    info.recycled = if proj.usable { proj.r } else { 0 };
                    let r = cg_core(
                        exec,
                        k,
                        m,
                        f,
                        u,
                        &mut self.ws,
                        tol_abs,
                        max_iter,
                        Hooks {
                            observer,
                            early_stop: early_stop.take(),
                            correction: Some(&mut *proj),
                            lanczos: if record {
                                Some(&mut self.lanczos)
                            } else {
                                None
                            },
                            ..Default::default()
                        },
                        &mut info,
                    );
                    if r.is_ok() && adaptive {
                        let t = Instant::now();
                        info.ritz_added = self.adapt.after_deflated(
                            exec,
                            k,
                            proj,
                            &mut self.lanczos,
                            info.iterations,
                            &p.adaptive,
                        );
                        info.setup_s += t.elapsed().as_secs_f64();
                    }
                    r
                } else {
                    self.lanczos.clear(n);
                    let limit = (p.lanczos_memory_mib << 20) / (8 * n.max(1));
                    self.lanczos.v_limit = Some(limit.max(1));
                    let r = cg_core(
                        exec,
                        k,
                        m,
                        f,
                        u,
                        &mut self.ws,
                        tol_abs,
                        max_iter,
                        Hooks {
                            observer,
                            lanczos: Some(&mut self.lanczos),
                            ..Default::default()
                        },
                        &mut info,
                    );
                    if r.is_ok() {
                        let t = Instant::now();
                        let lz = &self.lanczos;
                        // Ritz pairs of the recorded steps only (all of them unless the
                        // memory cap stopped the recording).
                        let steps = lz.recorded().min(lz.alpha.len());
                        let sel =
                            select_ritz(&lz.alpha[..steps], &lz.beta, p.delta, p.max_recycled);
                        let mut proj = Projector::from_ritz(lz, &sel);
                        if explicit {
                            proj.recompute(exec, k);
                        }
                        self.adapt.r1 = proj.r;
                        self.lambda_min = sel.all_values.last().copied();
                        self.projector = Some(proj);
                        self.ritz = Some(sel);
                        // The Lanczos vectors (p × n) are no longer needed.
                        self.lanczos = Lanczos::default();
                        info.setup_s += t.elapsed().as_secs_f64();
                    }
                    r
                }
            }
            Strategy::Direct | Strategy::DirectUpdate | Strategy::Auto => {
                unreachable!("handled by solve_direct and solve_direct_update; Auto resolved")
            }
        };
        info.rel_residual = true_rel_residual(exec, k, f, u, &mut self.ws.t);
        if res.is_ok() {
            self.last_iterations = info.iterations;
            if adaptive {
                let t = Instant::now();
                let ap = &self.params.adaptive;
                self.adapt.push_solution(exec, k, u, ap.fischer);
                if self.adapt.ic_rule(info.iterations, ic_built, ap) {
                    self.refresh_ic = true;
                }
                info.setup_s += t.elapsed().as_secs_f64();
            }
        }
        finish(res, info, u)
    }
}

/// `t = f − K u`.
fn residual(exec: &Exec, k: &CsrMatrix, f: &[f64], u: &[f64], t: &mut [f64]) {
    exec.spmv(k, u, t);
    for (ti, fi) in t.iter_mut().zip(f) {
        *ti = fi - *ti;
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
        other => SolveError::Factorization(other.to_string()),
    }
}
