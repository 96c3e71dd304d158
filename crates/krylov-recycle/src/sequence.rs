//! [`SequenceSolver`]: one object that keeps, between the systems `K^k u^k = f^k` of a
//! sequence, everything worth recycling — the IC(ξ) factor of `K⁰` (paper §3.1: computed
//! once, reused unless [`SequenceSolver::refresh_preconditioner`] is called), the state
//! of the strategy (GIRKS directions, SRKS Ritz vectors with `CᵀK`/`CᵀKC`, the Cholesky
//! factor of the direct strategies), and the CG workspace.
//!
//! The solver orchestrates: it validates the input, builds the preconditioner, sets the
//! stopping reference and the certificate of an early stop, and hands the system to the
//! state of the active strategy, kept in the module of its algorithm ([`crate::pcg`],
//! [`crate::reortho`], [`crate::girks`], [`crate::srks`], [`crate::adaptive`], and the
//! direct ones).
//!
//! The first system of every iterative strategy is a plain PCG (with re-orthogonalisation
//! for `PcgReortho` and `Girks`); what it leaves behind is used from the second system
//! on. A change of dimension starts a new sequence (as [`SequenceSolver::reset`]).

use std::time::Instant;

use crate::adaptive::AdaptiveStrategy;
use crate::direct::{DirectStrategy, DirectUpdateStrategy};
use crate::error::SolveError;
use crate::girks::GirksStrategy;
use crate::ic::{IcParams, IncompleteCholesky};
use crate::kernels::Exec;
use crate::params::{Params, SolveInfo, StopRule, Strategy};
use crate::pcg::{
    CgWorkspace, EarlyStop, PcgStrategy, check_vec, finish, true_rel_residual, validate_matrix,
    validate_shape,
};
use crate::reortho::ReorthoStrategy;
use crate::ritz::RitzSelection;
use crate::srks::SrksStrategy;
use crate::strategy::{Context, Recycled, SequenceStrategy, System, fault_error};
use cholesky_updown::ordering::Analysis;
use cholesky_updown::{CsrMatrix, RowFaults, SymBlock};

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
    /// The state of the active strategy, made by the first solve of a sequence.
    state: Option<Box<dyn SequenceStrategy>>,
    /// The strategy that runs: `params.strategy`, or the choice of `Auto`.
    active: Strategy,
    chosen: Option<(Strategy, String)>,
    observer: Option<Observer>,
    /// Smallest Ritz value of `M⁻¹K⁰` (first system), for [`SequenceSolver::solve_certified`].
    lambda_min: Option<f64>,
    /// A symbolic analysis for the first `DirectUpdate` factorisation.
    analysis: Option<Analysis>,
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
            state: None,
            active: params.strategy,
            chosen: None,
            observer: None,
            lambda_min: None,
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
        if is_direct(self.active) || self.ic.is_none() {
            return Ok(());
        }
        validate_matrix(&self.exec, k, self.n)?;
        let t = Instant::now();
        let ic = self.build_ic(k)?;
        let (s, attempts) = self.rebuilt_ic.unwrap_or((0.0, 0));
        self.rebuilt_ic = Some((s + t.elapsed().as_secs_f64(), attempts + ic.attempts()));
        self.ic = Some(ic);
        self.refresh_ic = false;
        // A new M: the Ritz pairs of the first system no longer describe M⁻¹K.
        self.lambda_min = None;
        if let Some(s) = self.state.as_mut() {
            s.preconditioner_rebuilt();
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
        self.state = None;
        self.active = self.params.strategy;
        self.chosen = None;
        self.lambda_min = None;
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
    pub fn reuse_analysis(&mut self, analysis: Analysis) {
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
        self.space().refreshes
    }

    /// Size of the recycled space (Ritz vectors for SRKS, directions for GIRKS).
    pub fn recycled(&self) -> usize {
        self.space().size
    }

    /// The Ritz analysis of the first system (SRKS strategies), or of the first after a
    /// [`rebuild_preconditioner`](Self::rebuild_preconditioner), once it exists.
    pub fn ritz(&self) -> Option<&RitzSelection> {
        self.space().ritz
    }

    /// Ritz values of the vectors in the SRKS recycled space (empty otherwise).
    pub fn kept_ritz_values(&self) -> &[f64] {
        self.space().kept_values
    }

    fn space(&self) -> Recycled<'_> {
        self.state
            .as_ref()
            .map_or_else(Recycled::default, |s| s.recycled())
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
        // Direct-update with a change reads K only for the residual after the update:
        // its rows are checked in that pass instead of one of their own.
        let defer_k = self.active == Strategy::DirectUpdate
            && self.state.is_some()
            && self.systems > 0
            && change.is_some()
            && k.nrows == self.n;
        if let Err(e) = self.validate(k, f, u, defer_k) {
            if let Some(s) = self.state.as_mut() {
                s.missed_change();
            }
            return Err(e);
        }
        if self.state.is_none() {
            // The dense kernels' workspace is reserved on first use and its allocation
            // aborts the process when it fails: refuse here instead.
            let threads = crate::auto::dense_threads(self.params.threads);
            crate::auto::check_address_space(&crate::auto::MemorySources::read(), threads)?;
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
        if self.state.is_none() {
            let analysis = match self.active {
                Strategy::DirectUpdate => self.analysis.take(),
                _ => None,
            };
            self.state = Some(new_state(self.active, analysis));
        }
        let sys = System { k, f, change };
        let mut info = SolveInfo::default();
        let res = self.dispatch(&sys, u, accept, &mut info, defer_k);
        let res = finish(res, info, u);
        if res.is_ok() {
            self.systems += 1;
        }
        res.map(|mut info| {
            info.strategy = Some(self.active);
            info
        })
    }

    /// Prepares what the iterative strategies share (preconditioner, stopping reference,
    /// certificate) and hands `sys` to the state of the active strategy.
    fn dispatch(
        &mut self,
        sys: &System<'_>,
        u: &mut [f64],
        accept: Option<&mut dyn FnMut(&Certificate<'_>) -> bool>,
        info: &mut SolveInfo,
        k_unchecked: bool,
    ) -> Result<(), SolveError> {
        let iterative = !is_direct(self.active);
        let (precond_built, tol_abs, mu) = if iterative {
            let built = self.prepare_preconditioner(sys.k, info)?;
            (built, self.tol_abs(sys, u), self.certify_mu())
        } else {
            (false, 0.0, None)
        };
        let mut certify;
        let early_stop: Option<EarlyStop<'_>> = match (accept, mu) {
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
        let state = self.state.as_mut().expect("made by solve_with");
        let mut cx = Context {
            exec: &self.exec,
            params: &self.params,
            ws: &mut self.ws,
            solved: self.systems,
            precond: if iterative { self.ic.as_ref() } else { None },
            precond_built,
            tol_abs,
            observer: self.observer.as_deref_mut(),
            early_stop,
            lambda_min: self.lambda_min,
            rebuild_precond: false,
            k_unchecked,
            k_faults: RowFaults::default(),
        };
        let mut res = state.solve(&mut cx, sys, u, info);
        if res.is_ok()
            && let Err(e) = fault_error(sys.k, cx.k_faults)
        {
            // The factor holds the change, but K does not describe it: start afresh
            // from the next valid K.
            state.missed_change();
            res = Err(e);
        }
        self.lambda_min = cx.lambda_min;
        if cx.rebuild_precond {
            self.refresh_ic = true;
        }
        res
    }

    /// Builds IC(ξ) on the first system, or after a refresh was asked for (paper §3.1:
    /// built on `K⁰`, reused along the sequence), and reports it in `info`. Returns
    /// whether it was built now.
    fn prepare_preconditioner(
        &mut self,
        k: &CsrMatrix,
        info: &mut SolveInfo,
    ) -> Result<bool, SolveError> {
        let built = self.ic.is_none() || self.refresh_ic;
        if let Some((s, attempts)) = self.rebuilt_ic.take() {
            info.precond_s = s;
            info.precond_attempts = attempts;
        }
        if built {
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
        Ok(built)
    }

    /// The absolute stopping threshold of [`StopRule`] for `sys` from the start `u`.
    fn tol_abs(&mut self, sys: &System<'_>, u: &[f64]) -> f64 {
        let p = &self.params;
        let exec = &self.exec;
        let nf = exec.norm(sys.f);
        let g_ref = match p.stop {
            StopRule::RelativeToRhs => nf,
            StopRule::RelativeToInitialResidual if p.use_initial_guess => {
                true_rel_residual(exec, sys.k, sys.f, u, &mut self.ws.t)
                    * if nf > 0.0 { nf } else { 1.0 }
            }
            StopRule::RelativeToInitialResidual => nf,
        };
        p.tol * g_ref
    }

    /// The lower estimate of `λ_min(M⁻¹K)` of a certified early stop, when there is one.
    fn certify_mu(&self) -> Option<f64> {
        self.lambda_min
            .filter(|_| self.systems > 0)
            .map(|t| t * self.params.certify_safety)
            .filter(|&mu| mu > 0.0 && mu.is_finite())
    }

    /// Checks the inputs; with `defer_k` only `K`'s shape and header (its rows are
    /// checked with the residual, [`Context::rel_residual`]).
    fn validate(
        &self,
        k: &CsrMatrix,
        f: &[f64],
        u: &[f64],
        defer_k: bool,
    ) -> Result<(), SolveError> {
        let n = k.nrows;
        if defer_k {
            validate_shape(k, n)?;
        } else {
            validate_matrix(&self.exec, k, n)?;
        }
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
}

fn is_direct(s: Strategy) -> bool {
    matches!(s, Strategy::Direct | Strategy::DirectUpdate)
}

/// The state of `strategy` for a new sequence (`Auto` already resolved).
fn new_state(strategy: Strategy, analysis: Option<Analysis>) -> Box<dyn SequenceStrategy> {
    match strategy {
        Strategy::Pcg => Box::<PcgStrategy>::default(),
        Strategy::PcgReortho => Box::<ReorthoStrategy>::default(),
        Strategy::Girks => Box::<GirksStrategy>::default(),
        Strategy::Srks => Box::new(SrksStrategy::new(false)),
        Strategy::SrksExplicit => Box::new(SrksStrategy::new(true)),
        Strategy::SrksAdaptive => Box::<AdaptiveStrategy>::default(),
        Strategy::Direct => Box::<DirectStrategy>::default(),
        Strategy::DirectUpdate => Box::new(DirectUpdateStrategy::new(analysis)),
        Strategy::Auto => unreachable!("Auto is resolved before the state is made"),
    }
}
