//! The loading algorithms of the paper (section 2.2) and the run around them.
//!
//! **Elastic prediction** (paper 2.2.2, the default): each step solves `K^k u = f^el`
//! under the unit elastic load, finds the intact bond with the smallest critical load
//! factor λ (the exact root of eq. \[1\], or the paper's 1/P), records `(λu, λf)`, breaks
//! that bond and passes its explicit change `ΔK = −Lᵀ K_ij L` to the solver.
//!
//! **Monotonic** (paper 2.2.1): the load factor grows by fixed increments (in units of
//! the first critical factor). Because the problem is linear between breaks, the unit
//! solution `u^el` of the current `K` gives every bond's critical factor at once: all
//! bonds with λ ≤ current load break together. By default the system is then re-solved
//! *at the same load* until no bond breaks, and only then is the load increased; with
//! `loading.equilibrate = false` (`--no-equilibrate`) the next solve is at the next
//! increment, literally the paper's steps 1–5. An increment that breaks nothing needs no
//! solve. Each solve is one system of the sequence.
//!
//! **Fragments.** When a break cuts a cluster off ([`crate::connectivity`]), each side is
//! checked for rigid-body modes left free by its constraints. A free side carrying a
//! loaded dof means the specimen has failed; any other free side is removed from the
//! system by pinning its free dofs (adding their initial diagonal stiffness, an explicit
//! change the recycling solvers absorb), which is elimination with the dimension kept.
//!
//! [`run`] drives a simulation through named phases: set-up (or resumption of a stored
//! run, whose breaks are replayed so that the solver's state is the interrupted run's),
//! the first solve, the loading loop of either algorithm with fragment pinning and
//! checkpoints, and the summary. Its end is a [`RunStatus`].
//!
//! # References
//! S. Gavoille, A. Delaplace, C. Rey, "Application of a recycling Krylov subspace strategy
//! for discrete element method applied to brittle crack problems", European Journal of
//! Computational Mechanics 18 (2009) 647–667, section 2.2.

mod engine;
mod output;
mod simulation;
mod state;

use std::path::PathBuf;
use std::rc::Rc;
use std::str::FromStr;
use std::time::Instant;

use krylov_recycle::dd::{Decomposition, Exchange, PartPlan, SingleProcess};
use krylov_recycle::{CsrMatrix, FillOrdering, Params, ProjectorStorage, RitzChoice, Strategy};
use serde::Serialize;

use crate::config::{Algorithm, RunConfig};
use crate::error::DriverError;
use crate::model::Problem;

/// IC(ξ) threshold of `crack` runs: the library default. On the scaled matrix it gives
/// nnz(L) = 0.93·nnz(K) and 57 first-system iterations on P0, the paper's optimum (0.90,
/// 45); P0 to failure with PCG takes 23.7 s, within 5 % of the fastest ξ of
/// `docs/results.md`'s Table 2.
pub const DEFAULT_XI: f64 = 1e-3;

/// The solver of a run: a strategy of the sequence solver, or (`dd`) the decomposed
/// solver on [`RunOptions::parts`] parts with SRKS-explicit on the interface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SolverChoice {
    /// The strategy (for `dd`: of the interface problem).
    pub strategy: Strategy,
    /// Domain decomposition ([`krylov_recycle::dd`]).
    pub decomposed: bool,
}

impl SolverChoice {
    pub const NAMES: &'static str = "pcg, pcg-reortho, girks, srks, srks-explicit, direct, \
                                     direct-update, srks-adaptive, auto, dd";

    /// A strategy of the sequence solver.
    pub fn sequence(strategy: Strategy) -> Self {
        Self {
            strategy,
            decomposed: false,
        }
    }

    pub fn name(&self) -> &'static str {
        if self.decomposed {
            "dd"
        } else {
            self.strategy.name()
        }
    }
}

impl FromStr for SolverChoice {
    type Err = DriverError;

    fn from_str(s: &str) -> Result<Self, DriverError> {
        if s == "dd" {
            return Ok(Self {
                strategy: Strategy::SrksExplicit,
                decomposed: true,
            });
        }
        match Strategy::from_name(s) {
            Some(strategy) => Ok(Self::sequence(strategy)),
            None => Err(DriverError::UnknownSolver { name: s.into() }),
        }
    }
}

/// How to run (everything that is not the physical problem).
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub solver: SolverChoice,
    pub xi: Option<f64>,
    pub delta: Option<f64>,
    pub tol: Option<f64>,
    pub threads: usize,
    pub out: PathBuf,
    /// Continue the run stored in `out`.
    pub resume: bool,
    /// On resume: a new step limit (otherwise the stored one).
    pub max_steps_override: Option<usize>,
    pub checkpoint_every: usize,
    pub dump_systems: Option<PathBuf>,
    /// Draw a progress bar (terminal only).
    pub progress: bool,
    /// No log lines below warnings.
    pub quiet: bool,
    /// Stop each iterative solve once the weakest bond is certified ([`crate::certify`]);
    /// elastic prediction only.
    pub certify: bool,
    /// Relative accuracy of the load factor a certified step needs.
    pub certify_load_tol: f64,
    /// Fill-reducing ordering of the updatable Cholesky factor (`direct-update`, `auto`).
    pub ordering: FillOrdering,
    /// Parts of the decomposition (`dd`).
    pub parts: usize,
    /// Which converged Ritz vectors SRKS keeps.
    pub ritz_choice: RitzChoice,
    /// How SRKS stores its projector's `C`.
    pub projector_storage: ProjectorStorage,
}

impl RunOptions {
    /// Defaults for a quiet run of `solver` writing to `out`.
    pub fn new(solver: SolverChoice, out: PathBuf) -> Self {
        Self {
            solver,
            xi: None,
            delta: None,
            tol: None,
            threads: 1,
            out,
            resume: false,
            max_steps_override: None,
            checkpoint_every: 20,
            dump_systems: None,
            progress: false,
            quiet: true,
            certify: false,
            certify_load_tol: crate::certify::DEFAULT_LOAD_TOLERANCE,
            ordering: FillOrdering::Auto,
            parts: 2,
            ritz_choice: RitzChoice::default(),
            projector_storage: ProjectorStorage::default(),
        }
    }

    pub(crate) fn params(&self) -> Params {
        let mut p = Params {
            strategy: self.solver.strategy,
            threads: self.threads.max(1),
            ordering: self.ordering,
            ritz_choice: self.ritz_choice,
            projector_storage: self.projector_storage,
            ..Params::default()
        };
        p.xi = self.xi.unwrap_or(DEFAULT_XI);
        if let Some(d) = self.delta {
            p.delta = d;
        }
        if let Some(t) = self.tol {
            p.tol = t;
        }
        p
    }
}

/// Features of the problem's matrix (paper Table 1) and the set-up times.
#[derive(Debug, Clone, Serialize)]
pub struct MeshSummary {
    pub problem: String,
    pub dim: usize,
    pub particles: usize,
    pub bonds: usize,
    /// All particle dofs, as in the paper's Table 1.
    pub dofs: usize,
    pub free_dofs: usize,
    /// Non-zeros of the all-dof stiffness, both triangles (the paper's count).
    pub nnz: usize,
    /// Non-zeros of the free-dof stiffness actually solved.
    pub nnz_free: usize,
    /// nnz / dofs².
    pub fill_ratio: f64,
    pub mean_connectivity: f64,
    pub mesh_s: f64,
    pub assembly_s: f64,
    /// With `factor`: the sparse Cholesky factor of the free-dof stiffness under each
    /// fill-reducing ordering (symbolic analysis only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub factor: Vec<FactorSummary>,
    /// With `--parts`: what `--solver dd` would hold, part by part.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decomposition: Option<DecompositionPlan>,
}

/// The sizes of the decomposed solver for a number of parts (symbolic analyses only).
/// A rank holding one part needs about its `factor_bytes`, plus the lattice and state
/// every rank holds and the set-up's transient (docs/scaling.md measures both).
#[derive(Debug, Clone, Serialize)]
pub struct DecompositionPlan {
    pub parts: usize,
    /// Interface dofs.
    pub interface: usize,
    /// Bytes of the largest part's factors.
    pub largest_factor_bytes: u64,
    pub part: Vec<PartPlan>,
    /// Seconds of the partition and the symbolic analyses.
    pub analysis_s: f64,
}

/// Size of the Cholesky factor of `K` under one ordering.
#[derive(Debug, Clone, Serialize)]
pub struct FactorSummary {
    pub ordering: String,
    pub nnz_l: usize,
    /// nnz(L) / nnz of the lower triangle of K.
    pub fill_factor: f64,
    /// Memory of the factor (values, as stored, and indices).
    pub bytes: u64,
    /// Σ c_j² over the column counts: the numeric factorisation's multiply-adds.
    pub factor_flops: f64,
    /// Seconds of the ordering and symbolic analysis.
    pub analysis_s: f64,
}

/// Builds the problem and reports its matrix features; with `factor`, also the Cholesky
/// factor sizes under AMD and nested dissection.
///
/// # Errors
/// Invalid configuration or mesh; a failed symbolic analysis.
pub fn mesh_summary(
    config: &RunConfig,
    factor: bool,
    parts: Option<usize>,
) -> Result<MeshSummary, DriverError> {
    let problem = Problem::build(config)?;
    let t = Instant::now();
    let intact = vec![true; problem.lattice.bonds.len()];
    let k = problem.stiffness(&intact);
    let assembly_s = problem.assembly_s + t.elapsed().as_secs_f64();
    let dpp = problem.dofmap.dofs_per_particle;
    let n = problem.lattice.len();
    let dofs = n * dpp;
    let nnz = (n + 2 * problem.lattice.bonds.len()) * dpp * dpp;
    Ok(MeshSummary {
        problem: config.problem.name.clone(),
        dim: config.problem.dim,
        particles: n,
        bonds: problem.lattice.bonds.len(),
        dofs,
        free_dofs: problem.dofmap.n_free,
        nnz,
        nnz_free: k.values.len(),
        fill_ratio: nnz as f64 / (dofs as f64 * dofs as f64),
        mean_connectivity: 2.0 * problem.lattice.bonds.len() as f64 / n as f64,
        mesh_s: problem.mesh_s,
        assembly_s,
        factor: if factor {
            factor_summaries(&k)?
        } else {
            Vec::new()
        },
        decomposition: parts
            .map(|p| decomposition_plan(&problem, &k, p))
            .transpose()?,
    })
}

/// The sizes of `--solver dd --parts parts` on this problem, from symbolic analyses.
fn decomposition_plan(
    problem: &Problem,
    k: &CsrMatrix,
    parts: usize,
) -> Result<DecompositionPlan, DriverError> {
    if parts == 0 {
        return Err(DriverError::InvalidOptions(
            "--parts 0: a decomposition needs one part or more".into(),
        ));
    }
    let t = Instant::now();
    let d = Decomposition::metis_groups(&problem.particle_graph(), parts)
        .map_err(DriverError::decomposed("partitioning the particle graph"))?;
    let held = vec![true; problem.lattice.len()];
    let elements = engine::interface_elements(problem, &d, &held);
    let part = krylov_recycle::dd::plan(k, &d, &elements, Params::default().ordering)
        .map_err(DriverError::decomposed("planning the decomposed solver"))?;
    Ok(DecompositionPlan {
        parts,
        interface: d.n_interface(),
        largest_factor_bytes: part.iter().map(|p| p.factor_bytes).max().unwrap_or(0),
        part,
        analysis_s: t.elapsed().as_secs_f64(),
    })
}

fn factor_summaries(k: &CsrMatrix) -> Result<Vec<FactorSummary>, DriverError> {
    let lower = (k.values.len() + k.nrows) / 2;
    [FillOrdering::Amd, FillOrdering::NestedDissection]
        .into_iter()
        .map(|ordering| {
            let t = Instant::now();
            let e = krylov_recycle::auto::estimate_factor(k, ordering).map_err(|e| {
                DriverError::Analysis {
                    ordering: ordering.to_string(),
                    message: e.to_string(),
                }
            })?;
            Ok(FactorSummary {
                ordering: ordering.name().to_string(),
                nnz_l: e.nnz_l,
                fill_factor: e.nnz_l as f64 / lower as f64,
                bytes: e.bytes,
                factor_flops: e.factor_flops,
                analysis_s: t.elapsed().as_secs_f64(),
            })
        })
        .collect()
}

/// What a run did.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    pub problem: String,
    pub solver: String,
    /// The strategy that ran (differs from `solver` for `auto`).
    pub strategy: String,
    pub algorithm: String,
    /// Systems solved (this invocation and any earlier one of a resumed run).
    pub steps: usize,
    pub broken_bonds: usize,
    pub failed: bool,
    /// Why the run ended (the text of the result file's `status` attribute).
    pub status: RunStatus,
    /// Iterations, solve time, largest residual: over every system of the result file,
    /// those of an earlier invocation of a resumed run included.
    pub total_iterations: u64,
    pub first_system_iterations: u64,
    /// Recycled vectors (Ritz vectors for SRKS, directions for GIRKS) after system 0.
    pub ritz_vectors: usize,
    pub fragments: usize,
    /// Wall time of the run. For a resumed run: this invocation's, plus the stored solve
    /// time of the systems solved before it (the earlier invocations' other time, mesh and
    /// preconditioner set-up, is not stored).
    pub wall_s: f64,
    pub solve_s: f64,
    /// Preconditioner and setup time of this invocation (a resumed run rebuilds them).
    pub precond_s: f64,
    pub setup_s: f64,
    pub peak_force: f64,
    pub max_rel_residual: f64,
    /// Solves stopped early by the certified test ([`crate::certify`]).
    pub certified_steps: usize,
    /// Entries of the preconditioner (IC factor L) or of the Cholesky factor.
    pub precond_nnz: usize,
    /// Entries of the free-dof stiffness K (both triangles).
    pub nnz_k: usize,
    /// Peak resident memory of the process (MiB; Linux `VmHWM`, `null` elsewhere); on
    /// MPI ranks, that of rank 0.
    pub peak_rss_mib: Option<f64>,
    /// Peak address space of the process (MiB; Linux `VmPeak`), what an address-space
    /// limit (`ulimit -v`) must leave room for.
    pub peak_vm_mib: Option<f64>,
    /// MPI ranks of the run (1 for one process).
    pub ranks: usize,
    /// Peak resident memory of every rank (MiB), for a run on more than one rank.
    pub rank_peak_rss_mib: Vec<f64>,
    /// What the ranks of a `dd` run held and sent (this invocation).
    pub decomposition: Option<DecompositionSummary>,
    pub out: String,
}

/// Sizes and traffic of a decomposed run, one entry per rank in the `rank_` fields.
#[derive(Debug, Clone, Default, Serialize)]
pub struct DecompositionSummary {
    pub parts: usize,
    /// Interface dofs (held whole by every rank).
    pub interface: usize,
    /// Products with the interface operator `S` (every rank takes part in each).
    pub interface_products: u64,
    pub rank_interior_dofs: Vec<u64>,
    /// Entries of the interior factors of the rank's parts.
    pub rank_factor_entries: Vec<u64>,
    /// Entries of the rank's Neumann–Neumann factors.
    pub rank_neumann_entries: Vec<u64>,
    /// Messages and bytes the rank sent: every sum and broadcast, those of the solution
    /// gathered once per system included.
    pub rank_messages: Vec<u64>,
    pub rank_bytes: Vec<u64>,
}

/// How a run ended, or that it has not yet. Its text (`Display`) is the result file's
/// `status` attribute and the summary's `status`; [`FromStr`] reads it back.
#[derive(Debug, Clone, PartialEq)]
pub enum RunStatus {
    /// Not ended: the status of every checkpoint (`running`).
    Running,
    /// `loading.max_steps` systems solved (`stopped: max-steps`); a resumed run with a
    /// larger limit continues.
    MaxSteps,
    /// No intact bond can break any more (`stopped: no breakable bond left`).
    NoBreakableBond,
    /// The force fell below `fraction` of its peak (`loading.force_drop`).
    ForceDrop {
        /// The force of the last recorded step.
        force: f64,
        /// `loading.force_drop`.
        fraction: f64,
        /// The peak force of the run.
        peak: f64,
    },
    /// The specimen failed: a break at `step` cut the loaded set from the supports.
    LoadedSetCut {
        /// The recorded step whose break did it.
        step: usize,
    },
}

impl RunStatus {
    /// Whether the specimen failed (the status text starts with `failed`).
    pub fn is_failure(&self) -> bool {
        matches!(self, Self::LoadedSetCut { .. })
    }
}

const STOPPED_FORCE: &str = "stopped: force ";
const FAILED_CUT: &str = "failed: the loaded set is cut from the supports at step ";

impl std::fmt::Display for RunStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Running => f.write_str(crate::results::STATUS_RUNNING),
            Self::MaxSteps => f.write_str("stopped: max-steps"),
            Self::NoBreakableBond => f.write_str("stopped: no breakable bond left"),
            Self::ForceDrop {
                force,
                fraction,
                peak,
            } => write!(
                f,
                "{STOPPED_FORCE}{force:.4e} below {fraction} of the peak {peak:.4e}"
            ),
            Self::LoadedSetCut { step } => write!(f, "{FAILED_CUT}{step}"),
        }
    }
}

impl FromStr for RunStatus {
    type Err = String;

    /// Reads the text [`Display`](std::fmt::Display) writes; a [`RunStatus::ForceDrop`]
    /// read back shows the same text (its forces are those of the text, 5 digits).
    fn from_str(s: &str) -> Result<Self, String> {
        let unknown = || format!("unknown run status `{s}`");
        for status in [Self::Running, Self::MaxSteps, Self::NoBreakableBond] {
            if s == status.to_string() {
                return Ok(status);
            }
        }
        if let Some(step) = s.strip_prefix(FAILED_CUT) {
            let step = step.parse().map_err(|_| unknown())?;
            return Ok(Self::LoadedSetCut { step });
        }
        let rest = s.strip_prefix(STOPPED_FORCE).ok_or_else(unknown)?;
        let (force, rest) = rest.split_once(" below ").ok_or_else(unknown)?;
        let (fraction, peak) = rest.split_once(" of the peak ").ok_or_else(unknown)?;
        let number = |t: &str| t.parse::<f64>().map_err(|_| unknown());
        Ok(Self::ForceDrop {
            force: number(force)?,
            fraction: number(fraction)?,
            peak: number(peak)?,
        })
    }
}

impl Serialize for RunStatus {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

/// Runs the fracture simulation of `config` and writes the result file.
///
/// With `options.resume`, continues the run stored in `options.out` with its stored
/// configuration and solver settings (`config` is then unused); a stored run that had
/// ended returns its summary without computing.
///
/// # Errors
/// Unwritable output (before any computation), invalid problem, a solver failure, an
/// I/O error while checkpointing, a result file that cannot be resumed.
pub fn run(config: &RunConfig, options: &RunOptions) -> Result<RunSummary, DriverError> {
    simulation::run(config, options, Rc::new(SingleProcess))
}

/// [`run`] on the ranks of `exchange` (an MPI run: every rank calls it with the same
/// configuration and options). The solver must be `dd`: each rank holds the rows of its
/// parts, every rank takes the same breaks, and rank 0 alone writes the result file.
///
/// # Errors
/// As [`run`], and [`DriverError::InvalidOptions`] for a sequence solver on several
/// ranks or a resumed run whose rank count differs. An error on one rank may leave the
/// others waiting in a collective: the caller ends them all (`MPI_Abort`).
pub fn run_on(
    config: &RunConfig,
    options: &RunOptions,
    exchange: Rc<dyn Exchange>,
) -> Result<RunSummary, DriverError> {
    simulation::run(config, options, exchange)
}

pub(crate) fn algorithm_name(a: Algorithm) -> &'static str {
    match a {
        Algorithm::ElasticPrediction => "elastic-prediction",
        Algorithm::Monotonic => "monotonic",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_status_reads_back_from_its_text() {
        let all = [
            RunStatus::Running,
            RunStatus::MaxSteps,
            RunStatus::NoBreakableBond,
            RunStatus::ForceDrop {
                force: 1.234_56e-3,
                fraction: 0.25,
                peak: 9.876_54e-2,
            },
            RunStatus::LoadedSetCut { step: 417 },
        ];
        for status in all {
            let text = status.to_string();
            let back: RunStatus = text.parse().unwrap();
            assert_eq!(back.to_string(), text);
            assert_eq!(back.is_failure(), text.starts_with("failed"), "{text}");
        }
        assert_eq!(
            RunStatus::ForceDrop {
                force: 1.234_56e-3,
                fraction: 0.25,
                peak: 9.876_54e-2
            }
            .to_string(),
            "stopped: force 1.2346e-3 below 0.25 of the peak 9.8765e-2"
        );
        for bad in [
            "",
            "stopped",
            "failed: x",
            "stopped: force x below 1 of the peak 2",
        ] {
            assert!(bad.parse::<RunStatus>().is_err(), "{bad}");
        }
    }
}
