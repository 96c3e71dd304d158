//! Solver parameters ([`Params`], [`Strategy`], [`StopRule`], [`AdaptiveParams`],
//! [`AutoParams`]) and the per-solve report ([`SolveInfo`]).
//!
//! Every numeric parameter has a documented range, checked in one place,
//! [`Params::validate`], which [`SequenceSolver::new`](crate::SequenceSolver::new) calls:
//! a command line, a configuration file or a binding that fills a [`Params`] gets the
//! same [`ParamError`] naming the parameter, its value and the range.

use crate::error::ParamError;
use cholesky_updown::ordering::FillOrdering;

/// `Ok` when `ok`, otherwise the error naming the real parameter `name`.
pub(crate) fn real(
    name: &'static str,
    value: f64,
    expected: &'static str,
    ok: bool,
) -> Result<(), ParamError> {
    if ok {
        Ok(())
    } else {
        Err(ParamError::Real {
            name,
            value,
            expected,
        })
    }
}

/// `Ok` when `ok`, otherwise the error naming the count `name`.
pub(crate) fn count(
    name: &'static str,
    value: usize,
    expected: &'static str,
    ok: bool,
) -> Result<(), ParamError> {
    if ok {
        Ok(())
    } else {
        Err(ParamError::Count {
            name,
            value: value as u64,
            expected,
        })
    }
}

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

impl AdaptiveParams {
    /// Checks every field against its range: `grow ≥ 1` (∞ allowed), `every ≥ 1`,
    /// `refresh_delta > 0` (∞ allowed), `ic_grow ≥ 1` (∞ allowed); NaN is never
    /// accepted. The counts `per_refresh`, `max_total` and `fischer` take any value (0
    /// disables what they count).
    ///
    /// # Errors
    /// [`ParamError`] for the first field out of range, named `adaptive.<field>`.
    pub fn validate(&self) -> Result<(), ParamError> {
        // Comparisons with NaN are false, so `x >= a` also rejects NaN.
        real(
            "adaptive.grow",
            self.grow,
            "adaptive.grow >= 1 (inf disables the rule)",
            self.grow >= 1.0,
        )?;
        if let Some(e) = self.every {
            count("adaptive.every", e, "adaptive.every >= 1", e >= 1)?;
        }
        real(
            "adaptive.refresh_delta",
            self.refresh_delta,
            "adaptive.refresh_delta > 0",
            self.refresh_delta > 0.0,
        )?;
        if let Some(g) = self.ic_grow {
            real(
                "adaptive.ic_grow",
                g,
                "adaptive.ic_grow >= 1 (None keeps the first factor)",
                g >= 1.0,
            )?;
        }
        Ok(())
    }
}

/// Tuning of [`Strategy::Auto`]; see [`crate::auto`] for the cost model.
#[derive(Debug, Clone, PartialEq)]
pub struct AutoParams {
    /// Memory the Cholesky factor may use, in bytes. Default `None`: what this process
    /// may really allocate ([`crate::auto::default_memory_budget`]: half the physical
    /// memory, the available memory, the cgroup's `memory.max` and `RLIMIT_AS`, whichever
    /// is smallest).
    pub memory_budget: Option<u64>,
    /// Number of systems the factorisation is amortised over. Default `100`.
    pub expected_systems: usize,
    /// Iterations assumed per deflated Krylov solve. Default `None`: `4·n^{1/4}`
    /// (see [`crate::auto`]).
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

impl AutoParams {
    /// Checks every field against its range: `expected_systems ≥ 1`, finite
    /// `krylov_iterations ≥ 1`, finite `direct_bias ≥ 0`, finite `factor_rate > 0` and
    /// `bandwidth > 0`. `memory_budget` takes any value.
    ///
    /// # Errors
    /// [`ParamError`] for the first field out of range, named `auto.<field>`.
    pub fn validate(&self) -> Result<(), ParamError> {
        count(
            "auto.expected_systems",
            self.expected_systems,
            "auto.expected_systems >= 1",
            self.expected_systems >= 1,
        )?;
        if let Some(it) = self.krylov_iterations {
            real(
                "auto.krylov_iterations",
                it,
                "finite auto.krylov_iterations >= 1",
                it.is_finite() && it >= 1.0,
            )?;
        }
        real(
            "auto.direct_bias",
            self.direct_bias,
            "finite auto.direct_bias >= 0",
            self.direct_bias.is_finite() && self.direct_bias >= 0.0,
        )?;
        real(
            "auto.factor_rate",
            self.factor_rate,
            "finite auto.factor_rate > 0",
            self.factor_rate.is_finite() && self.factor_rate > 0.0,
        )?;
        real(
            "auto.bandwidth",
            self.bandwidth,
            "finite auto.bandwidth > 0",
            self.bandwidth.is_finite() && self.bandwidth > 0.0,
        )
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

/// Which of the converged Ritz vectors of the first system SRKS keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RitzChoice {
    /// Every Ritz vector whose value has converged to `δ` (Algorithm 3 as the paper
    /// writes it); with `max_recycled`, the best converged.
    Converged,
    /// Of the converged ones, those at the two ends of the spectrum whose deflation pays
    /// for the projector's cost by the CG bound ([`crate::ritz::keep_paying`]); with
    /// `max_recycled`, at most that many.
    #[default]
    Paying,
}

impl RitzChoice {
    /// Every choice, in the order of [`RitzChoice::name`]'s list.
    pub const ALL: [RitzChoice; 2] = [RitzChoice::Converged, RitzChoice::Paying];

    /// The name used on command lines and in result files: `converged` or `paying`.
    pub fn name(self) -> &'static str {
        match self {
            RitzChoice::Converged => "converged",
            RitzChoice::Paying => "paying",
        }
    }

    /// The choice of a [`RitzChoice::name`], `None` for any other string.
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// How SRKS stores the `C` and `CᵀK` its projector reads every iteration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ProjectorStorage {
    /// `C` and `CᵀK` in `f64`: `2·r·n·8` bytes read per iteration.
    Double,
    /// `C` rounded to `f32` values when the Ritz vectors are formed (a basis of the
    /// same span to single precision, held exactly in `f32`), `CᵀK` computed from it
    /// and kept in `f64`: the iterations read `r·n·12` bytes, a quarter less, and the
    /// projector is as exact as with `Double` (see [`crate::srks`]).
    #[default]
    Single,
}

impl ProjectorStorage {
    /// Every storage, in the order of [`ProjectorStorage::name`]'s list.
    pub const ALL: [ProjectorStorage; 2] = [ProjectorStorage::Double, ProjectorStorage::Single];

    /// The name used on command lines and in result files: `f64` or `f32`.
    pub fn name(self) -> &'static str {
        match self {
            ProjectorStorage::Double => "f64",
            ProjectorStorage::Single => "f32",
        }
    }

    /// The storage of a [`ProjectorStorage::name`], `None` for any other string.
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }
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
    /// kept (see `ritz_choice`), for GIRKS the first directions of the first system.
    /// Default `None` (unbounded: GIRKS then stores every direction of the first solve,
    /// 2·r₁·n floats).
    pub max_recycled: Option<usize>,
    /// Which converged Ritz vectors SRKS and SRKS-explicit keep. Default
    /// [`RitzChoice::Paying`] (measured against [`RitzChoice::Converged`] on PA and PB in
    /// `docs/performance.md`, "Which Ritz vectors pay").
    pub ritz_choice: RitzChoice,
    /// How SRKS and SRKS-explicit store the projector's `C` and `CᵀK` for the
    /// iterations. Default [`ProjectorStorage::Single`] (`C` rounded to `f32` values, an
    /// exact basis of its own; `CᵀK` stays `f64`).
    pub projector_storage: ProjectorStorage,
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
            ritz_choice: RitzChoice::default(),
            projector_storage: ProjectorStorage::default(),
            adaptive: AdaptiveParams::default(),
            auto: AutoParams::default(),
            ordering: FillOrdering::Auto,
            lanczos_memory_mib: 2048,
            certify_safety: 0.5,
        }
    }
}

impl Params {
    /// Checks every numeric field, and those of [`Params::adaptive`] and
    /// [`Params::auto`], against its range:
    ///
    /// | field | range |
    /// |---|---|
    /// | `tol` | `0 < tol < 1` |
    /// | `max_iter` | `≥ 1` |
    /// | `threads` | `≥ 1` |
    /// | `xi` | finite, `≥ 0` |
    /// | `delta` | `> 0` (∞ keeps every Ritz vector) |
    /// | `srks_refresh_every` | `≥ 1` when given |
    /// | `lanczos_memory_mib` | `lanczos_memory_mib · 2²⁰` bytes fit in `usize` |
    /// | `certify_safety` | `0 < certify_safety ≤ 1` |
    /// | `adaptive`, `auto` | [`AdaptiveParams::validate`], [`AutoParams::validate`] |
    ///
    /// NaN is never accepted. `fill_cap` and `max_recycled` take any value (0 keeps no
    /// off-diagonal entry, no recycled vector).
    ///
    /// ```
    /// use krylov_recycle::Params;
    /// assert!(Params::default().validate().is_ok());
    /// let e = Params { tol: 2.0, ..Params::default() }.validate().unwrap_err();
    /// assert_eq!(e.to_string(), "tol = 2 is out of range: expected 0 < tol < 1");
    /// ```
    ///
    /// # Errors
    /// [`ParamError`] for the first field out of range, in the order of the table.
    pub fn validate(&self) -> Result<(), ParamError> {
        // The fields the CG loop reads (tol, max_iter, threads) are PCG's own parameters.
        crate::pcg::PcgParams::from(self).validate()?;
        // Comparisons with NaN are false, so each `ok` below also rejects NaN.
        real(
            "xi",
            self.xi,
            "finite xi >= 0",
            self.xi.is_finite() && self.xi >= 0.0,
        )?;
        real(
            "delta",
            self.delta,
            "delta > 0 (inf keeps every Ritz vector)",
            self.delta > 0.0,
        )?;
        if let Some(e) = self.srks_refresh_every {
            count("srks_refresh_every", e, "srks_refresh_every >= 1", e >= 1)?;
        }
        count(
            "lanczos_memory_mib",
            self.lanczos_memory_mib,
            "lanczos_memory_mib * 2^20 <= usize::MAX",
            self.lanczos_memory_mib <= usize::MAX >> 20,
        )?;
        real(
            "certify_safety",
            self.certify_safety,
            "0 < certify_safety <= 1",
            self.certify_safety > 0.0 && self.certify_safety <= 1.0,
        )?;
        self.adaptive.validate()?;
        self.auto.validate()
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
    /// [`Strategy::DirectUpdate`]: seconds of `setup_s` spent absorbing the changes in
    /// the factor (the up/downdate sweeps, with the forward substitution of the correction
    /// fused into the last one); 0 for the other strategies.
    pub update_s: f64,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Applies `set` to the defaults and returns the validation message.
    fn rejected(set: impl FnOnce(&mut Params)) -> String {
        let mut p = Params::default();
        set(&mut p);
        p.validate().unwrap_err().to_string()
    }

    #[test]
    fn defaults_are_valid() {
        Params::default().validate().unwrap();
        AdaptiveParams::default().validate().unwrap();
        AutoParams::default().validate().unwrap();
    }

    #[test]
    fn documented_special_values_are_valid() {
        let p = Params {
            xi: 0.0,
            delta: f64::INFINITY,
            fill_cap: Some(0),
            max_recycled: Some(0),
            lanczos_memory_mib: 0,
            certify_safety: 1.0,
            srks_refresh_every: Some(1),
            adaptive: AdaptiveParams {
                grow: f64::INFINITY,
                refresh_delta: f64::INFINITY,
                ic_grow: None,
                every: Some(1),
                ..AdaptiveParams::default()
            },
            auto: AutoParams {
                direct_bias: 0.0,
                krylov_iterations: Some(1.0),
                ..AutoParams::default()
            },
            ..Params::default()
        };
        p.validate().unwrap();
    }

    #[test]
    fn every_invalid_value_is_named() {
        type Set = Box<dyn Fn(&mut Params)>;
        let nan = f64::NAN;
        let cases: Vec<(&str, Set)> = vec![
            ("tol = 2 ", Box::new(|p| p.tol = 2.0)),
            ("tol = 1 ", Box::new(|p| p.tol = 1.0)),
            ("tol = 0 ", Box::new(|p| p.tol = 0.0)),
            ("tol = -0.1 ", Box::new(|p| p.tol = -0.1)),
            ("tol = NaN ", Box::new(move |p| p.tol = nan)),
            ("max_iter = 0 ", Box::new(|p| p.max_iter = 0)),
            ("xi = -1 ", Box::new(|p| p.xi = -1.0)),
            ("xi = NaN ", Box::new(move |p| p.xi = nan)),
            ("xi = inf ", Box::new(|p| p.xi = f64::INFINITY)),
            ("delta = NaN ", Box::new(move |p| p.delta = nan)),
            ("delta = 0 ", Box::new(|p| p.delta = 0.0)),
            ("delta = -1 ", Box::new(|p| p.delta = -1.0)),
            ("delta = -1e-7 ", Box::new(|p| p.delta = -1e-7)),
            ("xi = -1e300 ", Box::new(|p| p.xi = -1e300)),
            ("threads = 0 ", Box::new(|p| p.threads = 0)),
            (
                "srks_refresh_every = 0 ",
                Box::new(|p| p.srks_refresh_every = Some(0)),
            ),
            (
                "lanczos_memory_mib = ",
                Box::new(|p| p.lanczos_memory_mib = usize::MAX),
            ),
            ("certify_safety = 0 ", Box::new(|p| p.certify_safety = 0.0)),
            (
                "certify_safety = 1.5 ",
                Box::new(|p| p.certify_safety = 1.5),
            ),
            (
                "certify_safety = NaN ",
                Box::new(move |p| p.certify_safety = nan),
            ),
            ("adaptive.grow = 0.5 ", Box::new(|p| p.adaptive.grow = 0.5)),
            (
                "adaptive.grow = NaN ",
                Box::new(move |p| p.adaptive.grow = nan),
            ),
            (
                "adaptive.every = 0 ",
                Box::new(|p| p.adaptive.every = Some(0)),
            ),
            (
                "adaptive.refresh_delta = 0 ",
                Box::new(|p| p.adaptive.refresh_delta = 0.0),
            ),
            (
                "adaptive.refresh_delta = NaN ",
                Box::new(move |p| p.adaptive.refresh_delta = nan),
            ),
            (
                "adaptive.ic_grow = NaN ",
                Box::new(move |p| p.adaptive.ic_grow = Some(nan)),
            ),
            (
                "adaptive.ic_grow = 0.9 ",
                Box::new(|p| p.adaptive.ic_grow = Some(0.9)),
            ),
            (
                "auto.expected_systems = 0 ",
                Box::new(|p| p.auto.expected_systems = 0),
            ),
            (
                "auto.krylov_iterations = inf ",
                Box::new(|p| p.auto.krylov_iterations = Some(f64::INFINITY)),
            ),
            (
                "auto.krylov_iterations = 0 ",
                Box::new(|p| p.auto.krylov_iterations = Some(0.0)),
            ),
            (
                "auto.direct_bias = -1 ",
                Box::new(|p| p.auto.direct_bias = -1.0),
            ),
            (
                "auto.direct_bias = NaN ",
                Box::new(move |p| p.auto.direct_bias = nan),
            ),
            (
                "auto.factor_rate = 0 ",
                Box::new(|p| p.auto.factor_rate = 0.0),
            ),
            (
                "auto.factor_rate = inf ",
                Box::new(|p| p.auto.factor_rate = f64::INFINITY),
            ),
            (
                "auto.bandwidth = -1 ",
                Box::new(|p| p.auto.bandwidth = -1.0),
            ),
            (
                "auto.bandwidth = NaN ",
                Box::new(move |p| p.auto.bandwidth = nan),
            ),
        ];
        for (prefix, set) in cases {
            let msg = rejected(set);
            assert!(msg.starts_with(prefix), "{prefix:?}: got {msg:?}");
            assert!(msg.contains("is out of range: expected"), "{msg}");
            // The range is stated with the parameter's own name.
            let name = prefix.split(' ').next().unwrap();
            assert!(msg.matches(name).count() >= 2, "{msg}");
        }
    }

    #[test]
    fn ic_params_are_checked() {
        use crate::ic::IcParams;
        IcParams::default().validate().unwrap();
        let cases = [
            (
                IcParams {
                    xi: -1.0,
                    ..IcParams::default()
                },
                "xi = -1 ",
            ),
            (
                IcParams {
                    xi: f64::NAN,
                    ..IcParams::default()
                },
                "xi = NaN ",
            ),
            (
                IcParams {
                    initial_shift: 0.0,
                    ..IcParams::default()
                },
                "initial_shift = 0 ",
            ),
            (
                IcParams {
                    initial_shift: f64::INFINITY,
                    ..IcParams::default()
                },
                "initial_shift = inf ",
            ),
            (
                IcParams {
                    max_attempts: 0,
                    ..IcParams::default()
                },
                "max_attempts = 0 ",
            ),
        ];
        for (p, prefix) in cases {
            let msg = p.validate().unwrap_err().to_string();
            assert!(msg.starts_with(prefix), "{prefix:?}: got {msg:?}");
        }
    }

    #[test]
    fn first_invalid_field_is_reported() {
        let p = Params {
            tol: f64::NAN,
            threads: 0,
            ..Params::default()
        };
        assert_eq!(p.validate().unwrap_err().name(), "tol");
    }
}
