//! Solver parameters ([`Params`], [`Strategy`], [`StopRule`], [`AdaptiveParams`],
//! [`AutoParams`]) and the per-solve report ([`SolveInfo`]).

use cholesky_updown::ordering::FillOrdering;

/// Which algorithm the sequence solver runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Strategy {
    /// Preconditioned conjugate gradient, Algorithm 1 of the paper, no recycling.
    Pcg,
    /// Algorithm 1 with full re-orthogonalisation of the search directions (end of §3.1).
    PcgReortho,
    /// Generalised iterative reuse of Krylov subspaces (§3.2; Risler & Rey 2000).
    Girks,
    /// Augmented CG (Algorithm 2) on the Ritz vectors of the first system selected by
    /// Algorithm 3; `CᵀK` and `CᵀKC` recomputed for each system (§3.3.1).
    Srks,
    /// As [`Strategy::Srks`], with `CᵀK` and `CᵀKC` updated from the explicit changes of
    /// `K` (§3.3.2, the paper's contribution).
    SrksExplicit,
    /// Sparse Cholesky (faer), symbolic analysis once, numeric factorisation per system.
    Direct,
    /// Sparse Cholesky of the first matrix, then each explicit change absorbed by a sparse
    /// rank-k up/downdate of the factor ([`cholesky_updown`]); refactorises only when no
    /// change is given, an update fails, or a change has so many blocks that absorbing
    /// them is expected to cost more than a factorisation (Davis & Hager 1999). A step
    /// with one change block and the same `f` as the last is solved as `u ← u −
    /// K⁻¹(ΔK u)`, whose forward pass walks only the block's elimination-tree path.
    DirectUpdate,
    /// [`Strategy::SrksExplicit`] that keeps recycling along the sequence
    /// ([`crate::adaptive`]): Ritz vectors of later systems are appended to the recycled
    /// space when the iteration count grows, the last solutions give a Fischer (1998)
    /// initial guess, and IC(ξ) is rebuilt when iterations have grown since its build.
    /// Tuned by [`Params::adaptive`].
    SrksAdaptive,
    /// Chooses on the first system of each sequence between [`Strategy::DirectUpdate`] and
    /// [`Strategy::SrksAdaptive`] from the symbolic Cholesky factor (memory and flops, see
    /// [`crate::auto`] and [`Params::auto`]); the choice and its reason are reported by
    /// [`crate::SequenceSolver::chosen`].
    Auto,
}

impl Strategy {
    /// Every strategy, in declaration order.
    pub const ALL: [Strategy; 9] = [
        Strategy::Pcg,
        Strategy::PcgReortho,
        Strategy::Girks,
        Strategy::Srks,
        Strategy::SrksExplicit,
        Strategy::Direct,
        Strategy::DirectUpdate,
        Strategy::SrksAdaptive,
        Strategy::Auto,
    ];

    /// The kebab-case name used by the command-line tools (`srks-explicit`, `auto`, …).
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Pcg => "pcg",
            Strategy::PcgReortho => "pcg-reortho",
            Strategy::Girks => "girks",
            Strategy::Srks => "srks",
            Strategy::SrksExplicit => "srks-explicit",
            Strategy::Direct => "direct",
            Strategy::DirectUpdate => "direct-update",
            Strategy::SrksAdaptive => "srks-adaptive",
            Strategy::Auto => "auto",
        }
    }

    /// The strategy called `name` (see [`Strategy::name`]), if any.
    pub fn from_name(name: &str) -> Option<Strategy> {
        Strategy::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// Tuning of [`Strategy::SrksAdaptive`]; see [`crate::adaptive`] for the rules.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptiveParams {
    /// A Ritz refresh is planned when a system needs more than `grow` times the fewest
    /// iterations of a deflated system since the last refresh. Default `1.5`.
    /// `f64::INFINITY` disables the rule.
    pub grow: f64,
    /// Also plan a Ritz refresh every this many systems. Default `None`.
    pub every: Option<usize>,
    /// Ritz-value convergence threshold δ used to select the vectors of a refresh (the
    /// deflated runs are short, so fewer values meet the first system's `Params::delta`).
    /// Default `1e-3`.
    pub refresh_delta: f64,
    /// At most this many Ritz vectors are appended per refresh (the best converged).
    /// Default `16`.
    pub per_refresh: usize,
    /// No refresh appends beyond this many recycled vectors in total (the cost of an
    /// iteration grows by `4n` flops per vector). Default `None`: `max(2 r₁, r₁ + 32)`
    /// with `r₁` the size of the first system's selection.
    pub max_total: Option<usize>,
    /// Size `m` of the Fischer initial-guess space: the last solutions, K-orthonormalised,
    /// whose Galerkin projection starts each solve (restarted from the latest solution
    /// when full). `0` disables it. Default `0`: measured in [`crate::adaptive`], the
    /// projection (energy-optimal) raises `|g₀|` and does not shorten the runs.
    pub fischer: usize,
    /// IC(ξ) is rebuilt (on the next system) when a system needs more than `ic_grow`
    /// times the iterations of the first system solved with the current factor.
    /// Default `Some(1.5)` (measured best of 1.5 and 2 in [`crate::adaptive`]); `None`
    /// keeps the first factor.
    pub ic_grow: Option<f64>,
}

impl Default for AdaptiveParams {
    fn default() -> Self {
        Self {
            grow: 1.5,
            every: None,
            refresh_delta: 1e-3,
            per_refresh: 16,
            max_total: None,
            fischer: 0,
            ic_grow: Some(1.5),
        }
    }
}

/// Tuning of [`Strategy::Auto`]; see [`crate::auto`] for the cost model.
#[derive(Debug, Clone, PartialEq)]
pub struct AutoParams {
    /// Memory the Cholesky factor may use, in bytes. Default `None`: half the physical
    /// memory (`MemTotal` of `/proc/meminfo`), or 8 GiB when that cannot be read.
    pub memory_budget: Option<u64>,
    /// Number of systems the factorisation is amortised over. Default `100`.
    pub expected_systems: usize,
    /// Iterations assumed per deflated Krylov solve. Default `None`: `4·n^{1/4}`
    /// (measured on the synthetic beam lattices, see [`crate::auto`]).
    pub krylov_iterations: Option<f64>,
    /// Krylov is chosen within the memory budget only when its estimated cost is below
    /// `direct_bias` times the direct one. Default `1.0`.
    pub direct_bias: f64,
    /// Strategy used when Krylov is chosen. Default [`Strategy::SrksAdaptive`].
    pub krylov: Strategy,
    /// Multiply-adds per second of the numeric sparse Cholesky factorisation (dense
    /// supernodal kernels). Default `3e10` (faer, one core of this project's 2-core
    /// AVX-512 test machine: 6.1·10¹² in 200 s on PB).
    pub factor_rate: f64,
    /// Bytes per second of the memory-bound kernels (triangular solves, SpMV). Default
    /// `1e10` (one core of the same machine).
    pub bandwidth: f64,
}

impl Default for AutoParams {
    fn default() -> Self {
        Self {
            memory_budget: None,
            expected_systems: 100,
            krylov_iterations: None,
            direct_bias: 1.0,
            krylov: Strategy::SrksAdaptive,
            factor_rate: 3e10,
            bandwidth: 1e10,
        }
    }
}

/// When the iteration stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopRule {
    /// `|g_i| < tol·|g_0|` (the paper). `g_0 = f − K u_start` is the residual of the
    /// caller's starting point (zero, or `u` when `use_initial_guess`), taken *before* any
    /// recycled initial correction (SRKS coarse solve, GIRKS projection): recycling makes
    /// the first residual smaller and must not make the test stricter, so that iteration
    /// counts are comparable across strategies. With a zero start this equals
    /// [`StopRule::RelativeToRhs`].
    RelativeToInitialResidual,
    /// `|g_i| < tol·|f|`.
    RelativeToRhs,
}

/// Solver parameters. Every field is public; start from [`Params::default`].
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// Algorithm. Default [`Strategy::Pcg`].
    pub strategy: Strategy,
    /// Stopping tolerance on the Euclidean residual norm (paper: 1e-8). Default `1e-8`.
    pub tol: f64,
    /// Iteration limit per system. Default `10_000`.
    pub max_iter: usize,
    /// IC(ξ) drop threshold: an off-diagonal `L̃_ij` of the factor of the unit-diagonal
    /// scaling `Ã = D^{-1/2} K D^{-1/2}` is dropped when `|L̃_ij| < ξ·‖Ã(j:n, j)‖₁`
    /// (MATLAB `ichol` type `'ict'` on `Ã`); `ξ = 0` keeps everything and gives the
    /// exact Cholesky factor. Default `1e-3`: `nnz(L) = 0.93 nnz(K)` and 57 PCG
    /// iterations on the paper's P0, near its optimum (0.90, 45 iterations); the paper's
    /// own "ξ = 1e-8" uses an undocumented scaling. See [`crate::ic`].
    pub xi: f64,
    /// Optional cap on the number of off-diagonal entries kept per column of L (the
    /// largest in magnitude are kept). Default `None`.
    pub fill_cap: Option<usize>,
    /// Ritz-value convergence threshold δ of Algorithm 3 (paper: 1e-7). Default `1e-7`.
    /// `f64::INFINITY` keeps every Ritz vector.
    pub delta: f64,
    /// Stopping rule. Default [`StopRule::RelativeToInitialResidual`].
    pub stop: StopRule,
    /// Start from the `u` given to `solve` instead of zero. Default `false`.
    pub use_initial_guess: bool,
    /// Worker threads for SpMV / projector / reductions; results are identical bit for
    /// bit whatever the count (fixed chunking, fixed reduction order). The incomplete
    /// Cholesky and its triangular solves are sequential. `DirectUpdate` gives them to
    /// its factor ([`cholesky_updown::UpdownParams::threads`]: factorisation, update
    /// sweep, backward solve). Default `1`.
    pub threads: usize,
    /// `SrksExplicit`: recompute `CᵀK` and `CᵀKC` from `K` on the `e`-th system after the
    /// last recomputation (instead of updating) to bound the drift of the accumulated
    /// updates. Default `None` (never; the
    /// updates are exact up to rounding, see [`crate::srks`]).
    pub srks_refresh_every: Option<usize>,
    /// Upper bound on the recycled space: for SRKS the best-converged Ritz vectors are
    /// kept, for GIRKS the first directions of the first system. Default `None`
    /// (unbounded: GIRKS then stores every direction of the first solve, 2·r₁·n floats).
    pub max_recycled: Option<usize>,
    /// [`Strategy::SrksAdaptive`] rules. Default [`AdaptiveParams::default`].
    pub adaptive: AdaptiveParams,
    /// [`Strategy::Auto`] cost model. Default [`AutoParams::default`].
    pub auto: AutoParams,
    /// Fill-reducing ordering of the updatable Cholesky factor ([`Strategy::DirectUpdate`]
    /// and the estimate of [`Strategy::Auto`]; [`Strategy::Direct`], faer's own solver as
    /// a baseline, always uses AMD). Default
    /// [`FillOrdering::Auto`]: the cheaper of AMD and METIS nested dissection.
    pub ordering: FillOrdering,
    /// SRKS variants: memory for the Lanczos vectors of the first system, and of the
    /// first after a `rebuild_preconditioner` (Algorithm 3 needs them to form the Ritz
    /// vectors). Past it, the Ritz pairs are those of the
    /// first `lanczos_memory_mib / (8 n)` steps. Default 2048 MiB (P0 records all its
    /// steps; a 381 000-dof system at most 704).
    pub lanczos_memory_mib: usize,
    /// [`crate::SequenceSolver::solve_certified`]: the lower estimate of `λ_min(M⁻¹K^k)`
    /// is this fraction of the smallest Ritz value of the first system. Default 0.5.
    pub certify_safety: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            strategy: Strategy::Pcg,
            tol: 1e-8,
            max_iter: 10_000,
            xi: 1e-3,
            fill_cap: None,
            delta: 1e-7,
            stop: StopRule::RelativeToInitialResidual,
            use_initial_guess: false,
            threads: 1,
            srks_refresh_every: None,
            max_recycled: None,
            adaptive: AdaptiveParams::default(),
            auto: AutoParams::default(),
            ordering: FillOrdering::Auto,
            lanczos_memory_mib: 2048,
            certify_safety: 0.5,
        }
    }
}

/// What one solve did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SolveInfo {
    /// Conjugate-gradient iterations (0 for [`Strategy::Direct`]).
    pub iterations: usize,
    /// |g_i| per iteration (preconditioner-independent Euclidean norm), starting with
    /// |g_0| (the residual after any recycled initial correction).
    pub residuals: Vec<f64>,
    /// True final ‖f − K u‖ / ‖f‖, recomputed from u (0 when f = 0).
    pub rel_residual: f64,
    /// Seconds spent building or refreshing the preconditioner / factor in this solve.
    pub precond_s: f64,
    /// Seconds spent setting up projectors (CᵀK, CᵀKC, their factorisation, GIRKS set-up,
    /// Ritz extraction after the first system).
    pub setup_s: f64,
    /// Seconds spent in the iterations.
    pub iter_s: f64,
    /// Size of the recycled space in use (Ritz vectors for SRKS, directions for GIRKS).
    pub recycled: usize,
    /// Diagonal shift α of the incomplete Cholesky in use (`K + α·diag(K)` was
    /// factored; 0 when no shift was needed).
    pub precond_shift: f64,
    /// Factorisation attempts of the incomplete Cholesky built in this solve (0 when the
    /// factor was reused).
    pub precond_attempts: usize,
    /// Nonzeros of the preconditioner factor L (including the diagonal).
    pub precond_nnz: usize,
    /// `SrksExplicit` could not use its updated `CᵀKC` (Cholesky failed, no change given,
    /// or periodic refresh) and recomputed `CᵀK`, `CᵀKC` from `K`.
    pub recomputed_projector: bool,
    /// `SrksAdaptive`: Ritz vectors appended to the recycled space after this solve.
    pub ritz_added: usize,
    /// `SrksAdaptive`: size of the Fischer initial-guess space used for this solve.
    pub initial_space: usize,
    /// The strategy that actually ran (differs from `Params::strategy` for `Auto`).
    pub strategy: Option<Strategy>,
    /// [`crate::SequenceSolver::solve_certified`]: the caller's test accepted the iterate
    /// before the tolerance was reached (`rel_residual` is then above `tol`).
    pub stopped_early: bool,
}
