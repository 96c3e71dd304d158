//! The loading algorithms (paper 2.2) and the run loop around them.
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

use std::path::PathBuf;
use std::str::FromStr;
use std::time::Instant;

use anyhow::Context;
use krylov_recycle::{
    Certificate, CsrMatrix, FillOrdering, Params, SequenceSolver, SolveInfo, Strategy, SymBlock,
};
use serde::Serialize;

use crate::certify::Certifier;
use crate::config::{Algorithm, RunConfig};
use crate::connectivity::{Connectivity, Cut};
use crate::model::Problem;
use crate::results::{FinalState, MeshData, ResultWriter, RunMeta, StepRecord};

const STOPPED_MAX_STEPS: &str = "stopped: max-steps";

/// IC(ξ) threshold of `crack` runs: the library default. On the scaled matrix it gives
/// nnz(L) = 0.93·nnz(K) and 57 first-system iterations on P0, the paper's optimum (0.90,
/// 45); P0 to failure with PCG takes 23.7 s, within 5 % of the fastest ξ of
/// `docs/results.md`'s Table 2.
pub const DEFAULT_XI: f64 = 1e-3;

/// The solver of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SolverChoice(pub Strategy);

impl SolverChoice {
    pub const NAMES: &'static str = "pcg, pcg-reortho, girks, srks, srks-explicit, direct, \
                                     direct-update, srks-adaptive, auto";

    pub fn name(&self) -> &'static str {
        self.0.name()
    }
}

impl FromStr for SolverChoice {
    type Err = anyhow::Error;

    fn from_str(s: &str) -> anyhow::Result<Self> {
        match Strategy::from_name(s) {
            Some(strategy) => Ok(Self(strategy)),
            None => anyhow::bail!("unknown solver `{s}` (expected one of {})", Self::NAMES),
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
        }
    }

    fn params(&self) -> Params {
        let mut p = Params {
            strategy: self.solver.0,
            threads: self.threads.max(1),
            ordering: self.ordering,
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
pub fn mesh_summary(config: &RunConfig, factor: bool) -> anyhow::Result<MeshSummary> {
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
    })
}

fn factor_summaries(k: &CsrMatrix) -> anyhow::Result<Vec<FactorSummary>> {
    let lower = (k.values.len() + k.nrows) / 2;
    [FillOrdering::Amd, FillOrdering::NestedDissection]
        .into_iter()
        .map(|ordering| {
            let t = Instant::now();
            let e = krylov_recycle::auto::estimate_factor(k, ordering)
                .map_err(|e| anyhow::anyhow!("symbolic analysis ({ordering}): {e}"))?;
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
    pub status: String,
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
    /// Peak resident memory of the process (MiB; Linux `VmHWM`, `null` elsewhere).
    pub peak_rss_mib: Option<f64>,
    pub out: String,
}

/// The evolving state of a run.
struct State {
    intact: Vec<bool>,
    k: CsrMatrix,
    /// Diagonal of K^0 per free dof: the stiffness used to pin fragments.
    k0_diag: Vec<f64>,
    conn: Connectivity,
    pinned: Vec<bool>,
    fragments: Vec<(u32, u32)>,
    /// Changes since the last solve.
    pending: Vec<SymBlock>,
    /// The unit load of the intact bonds; `None` after a break at a prescribed particle
    /// (no other break changes f^el = −K_fp u_p).
    load: Option<Vec<f64>>,
}

impl State {
    fn new(problem: &Problem) -> Self {
        let intact = vec![true; problem.lattice.bonds.len()];
        let k = problem.stiffness(&intact);
        let k0_diag = (0..k.nrows)
            .map(|r| {
                let (a, b) = (k.row_ptr[r], k.row_ptr[r + 1]);
                k.col_idx[a..b]
                    .iter()
                    .position(|&c| c as usize == r)
                    .map_or(0.0, |p| k.values[a + p])
            })
            .collect();
        let bonds: Vec<[u32; 2]> = problem.lattice.bonds.iter().map(|b| [b.i, b.j]).collect();
        let conn = Connectivity::new(problem.lattice.len(), &bonds, &intact);
        Self {
            intact,
            k,
            k0_diag,
            conn,
            pinned: vec![false; problem.lattice.len()],
            fragments: Vec::new(),
            pending: Vec::new(),
            load: None,
        }
    }

    /// Fills `load` with the unit load f^el of the current intact bonds if a break
    /// invalidated it.
    fn ensure_load(&mut self, problem: &Problem) {
        if self.load.is_none() {
            self.load = Some(problem.load(&self.intact));
        }
    }

    /// Breaks bond `b` at solved step `step`; `Err(reason)` when the specimen failed.
    fn break_bond(&mut self, problem: &Problem, b: usize, step: usize) -> Result<(), String> {
        self.intact[b] = false;
        let bond = &problem.lattice.bonds[b];
        if problem.constrained[bond.i as usize] || problem.constrained[bond.j as usize] {
            self.load = None;
        }
        let change = problem.removal(b);
        self.k
            .add_sym_block(&change)
            .expect("a bond's dofs are in the stiffness pattern");
        self.pending.push(change);
        let bond = problem.lattice.bonds[b];
        let Cut::Split {
            split,
            old_label,
            new_label: _,
        } = self.conn.cut(bond.i, bond.j, &self.intact)
        else {
            return Ok(());
        };
        let rest: Vec<u32> = (0..problem.lattice.len() as u32)
            .filter(|&p| problem.constrained[p as usize] && self.conn.label(p) == old_label)
            .collect();
        let split_constrained: Vec<u32> = split
            .iter()
            .copied()
            .filter(|&p| problem.constrained[p as usize])
            .collect();
        for (side, constrained) in [(None, rest), (Some(&split), split_constrained)] {
            if is_supported(problem, &constrained) {
                continue;
            }
            let members: Vec<u32> = match side {
                Some(s) => s.clone(),
                None => (0..problem.lattice.len() as u32)
                    .filter(|&p| self.conn.label(p) == old_label)
                    .collect(),
            };
            if members.iter().any(|&p| problem.loaded_particle[p as usize]) {
                return Err(format!(
                    "failed: the loaded set is cut from the supports at step {step}"
                ));
            }
            self.pin(problem, &members);
            self.fragments.push((step as u32, members.len() as u32));
            tracing::info!(
                step,
                particles = members.len(),
                "fragment removed from the system"
            );
        }
        Ok(())
    }

    fn pin(&mut self, problem: &Problem, members: &[u32]) {
        let dpp = problem.dofmap.dofs_per_particle;
        for &p in members {
            if self.pinned[p as usize] {
                continue;
            }
            self.pinned[p as usize] = true;
            for d in 0..dpp {
                if let Some(f) = problem.dofmap.free_index[p as usize * dpp + d] {
                    let change = SymBlock {
                        dofs: vec![f],
                        block: vec![self.k0_diag[f as usize]],
                    };
                    self.k
                        .add_sym_block(&change)
                        .expect("diagonal is in the pattern");
                    self.pending.push(change);
                }
            }
        }
    }
}

/// After a fragment is pinned at `step`: an IC factor of `K⁰` cannot follow springs on
/// so many diagonal entries (the smooth modes of `K⁰` on the fragment become stiff), so
/// the preconditioner is rebuilt from the pinned matrix, and SRKS harvests new Ritz
/// vectors from the next solve. Called at the same point of the sequence by a run and by
/// its resumption, which also solves that next system again, so both build the same
/// factor and the same recycled space.
fn rebuild_preconditioner(
    solver: &mut SequenceSolver,
    k: &CsrMatrix,
    step: usize,
) -> anyhow::Result<()> {
    solver.rebuild_preconditioner(k).with_context(|| {
        format!("rebuilding the preconditioner after the fragment of step {step}")
    })?;
    tracing::debug!(step, "preconditioner rebuilt after a fragment");
    Ok(())
}

/// Whether the prescribed dofs of `particles` remove every rigid-body mode.
fn is_supported(problem: &Problem, particles: &[u32]) -> bool {
    let dim = problem.lattice.dim;
    let dpp = problem.dofmap.dofs_per_particle;
    let modes = if dim == 2 { 3 } else { 6 };
    // Rows: rigid-body mode values at each prescribed dof; supported iff rank = modes.
    let mut rows: Vec<[f64; 6]> = Vec::new();
    for &p in particles {
        let x = problem.lattice.nuclei[p as usize];
        for d in 0..dpp {
            if problem.dofmap.free_index[p as usize * dpp + d].is_some() {
                continue;
            }
            rows.push(rigid_mode_row(dim, x, d));
        }
    }
    rank(&mut rows, modes) == modes
}

/// Values of the rigid-body modes (translations, then rotations about the origin) at
/// local dof `d` of a particle at `x`.
fn rigid_mode_row(dim: usize, x: [f64; 3], d: usize) -> [f64; 6] {
    let mut r = [0.0; 6];
    if dim == 2 {
        match d {
            0 => {
                r[0] = 1.0;
                r[2] = -x[1];
            }
            1 => {
                r[1] = 1.0;
                r[2] = x[0];
            }
            _ => r[2] = 1.0,
        }
    } else {
        // Rotation ω gives displacement ω × x and rotation ω.
        match d {
            0 => {
                r[0] = 1.0;
                r[4] = x[2];
                r[5] = -x[1];
            }
            1 => {
                r[1] = 1.0;
                r[3] = -x[2];
                r[5] = x[0];
            }
            2 => {
                r[2] = 1.0;
                r[3] = x[1];
                r[4] = -x[0];
            }
            _ => r[d] = 1.0,
        }
    }
    r
}

/// Rank of the row set (Gaussian elimination with partial pivoting, relative tolerance).
fn rank(rows: &mut [[f64; 6]], cols: usize) -> usize {
    let scale = rows
        .iter()
        .flat_map(|r| r[..cols].iter())
        .fold(1.0f64, |m, v| m.max(v.abs()));
    let tol = 1e-10 * scale;
    let mut r = 0;
    for c in 0..cols {
        let Some(pivot) = (r..rows.len())
            .filter(|&i| rows[i][c].abs() > tol)
            .max_by(|&a, &b| rows[a][c].abs().total_cmp(&rows[b][c].abs()))
        else {
            continue;
        };
        rows.swap(r, pivot);
        let pr = rows[r];
        for i in r + 1..rows.len() {
            let f = rows[i][c] / pr[c];
            if f != 0.0 {
                for k in c..cols {
                    rows[i][k] -= f * pr[k];
                }
            }
        }
        r += 1;
        if r == rows.len() {
            break;
        }
    }
    r
}

/// Accumulated solver statistics.
#[derive(Debug, Default)]
struct Totals {
    iterations: u64,
    first_iterations: u64,
    recycled: usize,
    solve_s: f64,
    precond_s: f64,
    setup_s: f64,
    max_rel_residual: f64,
    precond_nnz: usize,
}

impl Totals {
    fn add(&mut self, info: &SolveInfo, first: bool) {
        self.iterations += info.iterations as u64;
        if first {
            self.first_iterations = info.iterations as u64;
        }
        self.recycled = self.recycled.max(info.recycled);
        self.solve_s += info.precond_s + info.setup_s + info.iter_s;
        self.precond_s += info.precond_s;
        self.setup_s += info.setup_s;
        self.max_rel_residual = self.max_rel_residual.max(info.rel_residual);
        self.precond_nnz = self.precond_nnz.max(info.precond_nnz);
    }
}

/// Runs the fracture simulation of `config` and writes the result file.
///
/// # Errors
/// Unwritable output (before any computation), invalid problem, a solver failure, an
/// I/O error while checkpointing.
pub fn run(config: &RunConfig, options: &RunOptions) -> anyhow::Result<RunSummary> {
    let wall = Instant::now();
    let mut params = options.params();
    let mut solver_name = options.solver.name().to_string();
    let (config, mut writer, done_steps) = if options.resume {
        let (writer, resumed) = ResultWriter::resume(&options.out)
            .with_context(|| format!("cannot resume {}", options.out.display()))?;
        let mut stored: RunConfig =
            toml::from_str(&resumed.meta.config_toml).with_context(|| {
                format!("{}: stored configuration unreadable", options.out.display())
            })?;
        if let Some(m) = options.max_steps_override {
            stored.loading.max_steps = m;
        }
        if stored.loading.algorithm != Algorithm::ElasticPrediction {
            anyhow::bail!(
                "{}: resuming is supported for elastic-prediction runs only",
                options.out.display()
            );
        }
        let extendable = resumed.final_state.status == STOPPED_MAX_STEPS
            && stored.loading.max_steps > resumed.steps.len();
        if resumed.final_state.status != "running" && !extendable {
            tracing::info!(status = %resumed.final_state.status, "run already finished, nothing to do");
            return Ok(finished_summary(&stored, options, &resumed));
        }
        // The solver settings of the stored run, not those of this command line.
        let meta = &resumed.meta;
        let extra = |key: &str| meta.extra.iter().find(|(k, _)| k == key).map(|(_, v)| v);
        let name = extra("auto_strategy").unwrap_or(&meta.solver);
        params.strategy = Strategy::from_name(name).with_context(|| {
            format!("{}: unknown stored solver `{name}`", options.out.display())
        })?;
        params.xi = meta.xi;
        params.delta = meta.delta;
        solver_name = meta.solver.clone();
        if let Some(t) = extra("tol").and_then(|t| t.parse().ok()) {
            params.tol = t;
        }
        if let Some(o) = extra("ordering").and_then(|o| FillOrdering::parse(o)) {
            params.ordering = o;
        }
        (stored, Some(writer), resumed.steps)
    } else {
        (config.clone(), None, Vec::new())
    };
    // Before any mesh work: a bad --tol, --xi or --delta is reported by its name.
    params.validate()?;
    if options.certify && config.loading.algorithm != Algorithm::ElasticPrediction {
        anyhow::bail!("--certify needs the elastic-prediction algorithm");
    }
    let tol = options.certify_load_tol;
    if options.certify && !(tol.is_finite() && tol > 0.0) {
        anyhow::bail!("--certify-load-tol = {tol} must be a positive number");
    }
    if writer.is_none() {
        check_writable(&options.out)?;
    }
    let problem = Problem::build(&config)?;
    let mut state = State::new(&problem);
    let mut meta = run_meta(&problem, options);
    let mut auto_analysis = None;
    if params.strategy == Strategy::Auto {
        let krylov_recycle::auto::Decision {
            strategy: chosen,
            ordering,
            reason,
            analysis,
        } = krylov_recycle::auto::decide(&state.k, &params);
        auto_analysis = analysis;
        tracing::info!(strategy = chosen.name(), %reason, "auto strategy");
        params.strategy = chosen;
        if chosen == Strategy::DirectUpdate {
            // The analysis already picked the ordering: do not redo both.
            params.ordering = ordering;
        }
        meta.extra
            .push(("auto_strategy".into(), chosen.name().into()));
        meta.extra.push(("auto_reason".into(), reason));
    }
    if writer.is_none() {
        writer = Some(ResultWriter::create(
            &options.out,
            &meta,
            &mesh_data(&problem),
            options.checkpoint_every.max(1),
        )?);
    }
    let mut writer = writer.expect("created above");
    if let Some(dir) = &options.dump_systems {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create --dump-systems directory {}", dir.display()))?;
        write_dof_map(&dir.join("dofs.csv"), &problem)?;
    }
    tracing::info!(
        problem = %config.problem.name,
        particles = problem.lattice.len(),
        bonds = problem.lattice.bonds.len(),
        free_dofs = problem.dofmap.n_free,
        solver = params.strategy.name(),
        "problem built"
    );

    let strategy_used = params.strategy;
    let mut certifier = options
        .certify
        .then(|| Certifier::new(&problem, options.certify_load_tol));
    let mut certified_steps = 0;
    let mut solver = SequenceSolver::new(params)?;
    if let Some(a) = auto_analysis {
        solver.reuse_analysis(a);
    }
    let mut u = vec![0.0; problem.dofmap.n_free];
    let mut totals = Totals::default();
    let mut peak_force = done_steps.iter().fold(0.0f64, |m, s| m.max(s.force));
    let mut steps = done_steps.len();
    let mut records = done_steps.len();
    let mut last_force = 0.0;
    let stored_solve_s: f64 = done_steps.iter().map(|s| s.solve_time).sum();

    if !done_steps.is_empty() {
        // Rebuild the solver state exactly: system 0 first (preconditioner, recycled
        // space), then replay the recorded breaks in order.
        let f = problem.load(&state.intact);
        let info = solver.solve(&state.k, &f, None, &mut u)?;
        totals.add(&info, true);
        // The counts are those of the whole file: the stored solves, not the replay's.
        totals.iterations = done_steps.iter().map(|s| u64::from(s.iterations)).sum();
        totals.solve_s = stored_solve_s;
        totals.first_iterations = u64::from(done_steps[0].iterations);
        totals.max_rel_residual = done_steps.iter().fold(0.0, |m, s| m.max(s.rel_residual));
        let iterative = !matches!(
            solver.active_strategy(),
            Strategy::Direct | Strategy::DirectUpdate
        );
        for (k, s) in done_steps.iter().enumerate() {
            let fragments = state.fragments.len();
            if let Err(reason) = state.break_bond(&problem, s.broken_bond as usize, k) {
                anyhow::bail!("stored run is inconsistent at step {k}: {reason}");
            }
            if state.fragments.len() > fragments {
                rebuild_preconditioner(&mut solver, &state.k, k)?;
                if iterative && k + 1 < done_steps.len() {
                    // The system after a rebuild re-estimates λ_min and, for SRKS,
                    // harvests the new Ritz vectors: solve it again, as the run did.
                    state.ensure_load(&problem);
                    let f = state.load.as_deref().expect("filled above");
                    solver
                        .solve(&state.k, f, None, &mut u)
                        .with_context(|| format!("replaying system {}", k + 1))?;
                    state.pending.clear();
                }
            }
        }
        tracing::info!(steps, "resumed");
    }

    let progress = options.progress.then(|| {
        let bar = indicatif::ProgressBar::new(config.loading.max_steps as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} steps  {msg}  ETA {eta}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        bar.set_position(steps as u64);
        bar
    });

    let mut status = String::from("running");
    let mut last_u_full = vec![0.0; problem.lattice.len() * problem.dofmap.dofs_per_particle];
    let mut monotonic_level = 0.0f64;
    let mut first_lambda = None;
    while steps < config.loading.max_steps {
        state.ensure_load(&problem);
        let f = state.load.as_deref().expect("filled above");
        let change = (steps > 0).then_some(state.pending.as_slice());
        if let Some(dir) = &options.dump_systems {
            dump_system(dir, steps, &state.k, change, f)?;
        }
        let info = match certifier.as_mut() {
            Some(c) => {
                c.refresh(&problem, &state.k);
                let intact = &state.intact;
                let mut accept = |cert: &Certificate<'_>| c.accepts(&problem, intact, cert);
                solver.solve_certified(&state.k, f, change, &mut u, &mut accept)
            }
            None => solver.solve(&state.k, f, change, &mut u),
        }
        .with_context(|| format!("solving system {steps}"))?;
        certified_steps += usize::from(info.stopped_early);
        state.pending.clear();
        totals.add(&info, steps == 0 && done_steps.is_empty());
        let u_full = problem.full_displacement(&u, 1.0);
        let unit_force = problem.reaction(&u_full, &state.intact);

        // (load factor, bonds broken at it) per recorded point of this solve.
        let mut events: Vec<(f64, Vec<usize>)> = Vec::new();
        match config.loading.algorithm {
            Algorithm::ElasticPrediction => match problem.weakest(&u_full, &state.intact) {
                Some((b, lambda)) => events.push((lambda, vec![b])),
                None => {
                    status = "stopped: no breakable bond left".into();
                    break;
                }
            },
            Algorithm::Monotonic => {
                let factors = problem.critical_factors(&u_full, &state.intact);
                let min = factors.iter().copied().fold(f64::INFINITY, f64::min);
                if !min.is_finite() {
                    status = "stopped: no breakable bond left".into();
                    break;
                }
                let inc = config.loading.increment * *first_lambda.get_or_insert(min);
                if min > monotonic_level {
                    if monotonic_level > 0.0 {
                        // Equilibrium reached at this load: record it, then increase.
                        events.push((monotonic_level, Vec::new()));
                    }
                    monotonic_level = (min / inc).ceil() * inc;
                    if monotonic_level < min {
                        monotonic_level += inc;
                    }
                }
                let mut broken: Vec<usize> = (0..factors.len())
                    .filter(|&b| factors[b] <= monotonic_level)
                    .collect();
                broken.sort_by(|&a, &b| factors[a].total_cmp(&factors[b]).then(a.cmp(&b)));
                events.push((monotonic_level, broken));
                if !config.loading.equilibrate {
                    monotonic_level += inc;
                }
            }
        }
        let mut failure = None;
        let fragments = state.fragments.len();
        for (n, (load_factor, broken)) in events.into_iter().enumerate() {
            let force = load_factor * unit_force;
            peak_force = peak_force.max(force);
            let record = StepRecord {
                broken_bond: broken.first().map_or(u32::MAX, |&b| b as u32),
                load_factor,
                force,
                displacement: load_factor * problem.unit_displacement,
                iterations: if n == 0 { info.iterations as u32 } else { 0 },
                solve_time: if n == 0 {
                    info.precond_s + info.setup_s + info.iter_s
                } else {
                    0.0
                },
                rel_residual: info.rel_residual,
                n_broken: broken.len() as u32,
            };
            last_u_full = u_full.iter().map(|x| x * load_factor).collect();
            for &b in &broken {
                if let Err(reason) = state.break_bond(&problem, b, records) {
                    failure = Some(reason);
                    break;
                }
            }
            records += 1;
            last_force = force;
            writer.push(record, || final_state(&state, &last_u_full, "running"))?;
            if failure.is_some() {
                break;
            }
        }
        steps += 1;
        if failure.is_none() && state.fragments.len() > fragments {
            rebuild_preconditioner(&mut solver, &state.k, steps - 1)?;
        }
        if let Some(bar) = &progress {
            bar.set_position(steps as u64);
            bar.set_message(format!(
                "force {last_force:.4e}  iterations {}  residual {:.1e}",
                info.iterations, info.rel_residual
            ));
        } else if !options.quiet && (steps % 50 == 0 || steps == 1) {
            tracing::info!(
                step = steps,
                force = last_force,
                iterations = info.iterations,
                rel_residual = info.rel_residual,
                "step"
            );
        }
        if let Some(reason) = failure {
            status = reason;
            break;
        }
        if config.loading.force_drop > 0.0 && last_force < config.loading.force_drop * peak_force {
            status = format!(
                "stopped: force {last_force:.4e} below {} of the peak {peak_force:.4e}",
                config.loading.force_drop
            );
            break;
        }
    }
    if status == "running" {
        status = STOPPED_MAX_STEPS.into();
    }
    if let Some(bar) = progress {
        bar.finish_and_clear();
    }
    let finals = final_state(&state, &last_u_full, &status);
    writer.finish(&finals)?;
    tracing::info!(steps, %status, "run finished");
    Ok(RunSummary {
        problem: config.problem.name.clone(),
        solver: solver_name,
        strategy: strategy_used.name().into(),
        algorithm: algorithm_name(config.loading.algorithm).into(),
        steps,
        broken_bonds: state.intact.iter().filter(|&&i| !i).count(),
        failed: status.starts_with("failed"),
        status,
        total_iterations: totals.iterations,
        first_system_iterations: totals.first_iterations,
        ritz_vectors: totals.recycled,
        fragments: state.fragments.len(),
        wall_s: stored_solve_s + wall.elapsed().as_secs_f64(),
        solve_s: totals.solve_s,
        precond_s: totals.precond_s,
        setup_s: totals.setup_s,
        peak_force,
        max_rel_residual: totals.max_rel_residual,
        certified_steps,
        precond_nnz: totals.precond_nnz,
        nnz_k: state.k.values.len(),
        peak_rss_mib: peak_rss_mib(),
        out: options.out.display().to_string(),
    })
}

/// The process's peak resident set size, from `/proc/self/status` (Linux only).
fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// Fails early, naming the path, when the result file cannot be written: before the
/// mesh is built, so a long run never starts with an unusable output.
fn check_writable(path: &std::path::Path) -> anyhow::Result<()> {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if path.is_dir() {
        anyhow::bail!("output {} is a directory", path.display());
    }
    if !parent.is_dir() {
        anyhow::bail!(
            "output {}: directory {} does not exist",
            path.display(),
            parent.display()
        );
    }
    let probe = crate::results::tmp_path(path);
    std::fs::File::create(&probe)
        .with_context(|| format!("output {} is not writable", path.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

fn algorithm_name(a: Algorithm) -> &'static str {
    match a {
        Algorithm::ElasticPrediction => "elastic-prediction",
        Algorithm::Monotonic => "monotonic",
    }
}

fn final_state(state: &State, u_full: &[f64], status: &str) -> FinalState {
    FinalState {
        displacement: u_full.to_vec(),
        broken: state.intact.iter().map(|&i| u8::from(!i)).collect(),
        status: status.to_string(),
        fragments: state.fragments.clone(),
    }
}

fn finished_summary(
    config: &RunConfig,
    options: &RunOptions,
    resumed: &crate::results::ResumeState,
) -> RunSummary {
    let steps = &resumed.steps;
    let solve_s = steps.iter().map(|s| s.solve_time).sum();
    RunSummary {
        problem: config.problem.name.clone(),
        solver: resumed.meta.solver.clone(),
        strategy: resumed
            .meta
            .extra
            .iter()
            .find(|(k, _)| k == "auto_strategy")
            .map_or_else(|| resumed.meta.solver.clone(), |(_, v)| v.clone()),
        algorithm: resumed.meta.algorithm.clone(),
        steps: steps.len(),
        broken_bonds: resumed
            .final_state
            .broken
            .iter()
            .filter(|&&b| b != 0)
            .count(),
        failed: resumed.final_state.status.starts_with("failed"),
        status: resumed.final_state.status.clone(),
        total_iterations: steps.iter().map(|s| s.iterations as u64).sum(),
        first_system_iterations: steps.first().map_or(0, |s| s.iterations as u64),
        ritz_vectors: 0,
        fragments: resumed.final_state.fragments.len(),
        wall_s: solve_s,
        solve_s,
        precond_s: 0.0,
        setup_s: 0.0,
        peak_force: steps.iter().fold(0.0f64, |m, s| m.max(s.force)),
        max_rel_residual: steps.iter().fold(0.0f64, |m, s| m.max(s.rel_residual)),
        certified_steps: 0,
        precond_nnz: 0,
        nnz_k: 0,
        peak_rss_mib: None,
        out: options.out.display().to_string(),
    }
}

fn run_meta(problem: &Problem, options: &RunOptions) -> RunMeta {
    let params = options.params();
    RunMeta {
        problem: problem.config.problem.name.clone(),
        solver: options.solver.name().into(),
        seed: problem.config.problem.seed,
        xi: params.xi,
        delta: params.delta,
        version: env!("CARGO_PKG_VERSION").into(),
        dim: problem.lattice.dim as u32,
        config_toml: problem.config.to_toml(),
        algorithm: algorithm_name(problem.config.loading.algorithm).into(),
        extra: vec![
            ("tol".into(), params.tol.to_string()),
            ("threads".into(), params.threads.to_string()),
            ("ordering".into(), params.ordering.name().into()),
            ("certify".into(), options.certify.to_string()),
            (
                "certify_load_tol".into(),
                options.certify_load_tol.to_string(),
            ),
        ],
    }
}

fn mesh_data(problem: &Problem) -> MeshData {
    let l = &problem.lattice;
    MeshData {
        nuclei: l.nuclei.clone(),
        cell_measure: l.cell_measure.clone(),
        bonds: l.bonds.iter().map(|b| [b.i, b.j]).collect(),
        facet_measure: l.bonds.iter().map(|b| b.facet_measure).collect(),
        facet_centroid: l.bonds.iter().map(|b| b.facet_centroid).collect(),
        facet_normal: l.bonds.iter().map(|b| b.normal).collect(),
    }
}

/// `dofs.csv` of a `--dump-systems` directory: for each free dof (the rows of the dumped
/// matrices, in order) its particle, component (0..dpp: translations, then rotations)
/// and the particle's nucleus, so that other tools can build the rigid-body modes (e.g.
/// an AMG near-null space).
fn write_dof_map(path: &std::path::Path, problem: &Problem) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    let dpp = problem.dofmap.dofs_per_particle;
    let mut rows = vec![(0usize, 0usize); problem.dofmap.n_free];
    for (g, f) in problem.dofmap.free_index.iter().enumerate() {
        if let Some(f) = f {
            rows[*f as usize] = (g / dpp, g % dpp);
        }
    }
    let mut text = String::from("dof,particle,component,x,y,z\n");
    for (f, (p, c)) in rows.iter().enumerate() {
        let [x, y, z] = problem.lattice.nuclei[*p];
        let _ = writeln!(text, "{f},{p},{c},{x:e},{y:e},{z:e}");
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// Writes system `k` in the Matrix Market layout `krylov-seq` reads.
fn dump_system(
    dir: &std::path::Path,
    k: usize,
    matrix: &CsrMatrix,
    change: Option<&[SymBlock]>,
    f: &[f64],
) -> anyhow::Result<()> {
    use krylov_recycle::mtx;
    match change {
        None => mtx::write_symmetric_lower(dir.join(format!("K_{k:04}.mtx")), matrix)?,
        Some(c) => mtx::write_sym_change(dir.join(format!("dK_{k:04}.mtx")), matrix.nrows, c)?,
    }
    mtx::write_vector(dir.join(format!("f_{k:04}.mtx")), f)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small_problem() -> Problem {
        let mut c = RunConfig::builtin("p0").unwrap();
        c.scale_cells(&[8, 8]).unwrap();
        Problem::build(&c).unwrap()
    }

    #[test]
    fn an_isolated_particle_is_pinned_and_the_system_stays_solvable() {
        let problem = small_problem();
        let mut state = State::new(&problem);
        // An interior particle: not constrained, all its bonds broken one by one.
        let p = (0..problem.lattice.len() as u32)
            .find(|&p| {
                !problem.constrained[p as usize] && problem.lattice.boundary[p as usize] == 0
            })
            .unwrap();
        let own: Vec<usize> = (0..problem.lattice.bonds.len())
            .filter(|&b| problem.lattice.bonds[b].i == p || problem.lattice.bonds[b].j == p)
            .collect();
        for (k, &b) in own.iter().enumerate() {
            state.break_bond(&problem, b, k).unwrap();
        }
        assert_eq!(state.fragments.len(), 1);
        assert_eq!(state.fragments[0].1, 1);
        assert!(state.pinned[p as usize]);
        // K must still be SPD: a direct solve succeeds, and the pinned dofs stay at zero
        // because nothing loads them.
        let f = problem.load(&state.intact);
        let mut solver = SequenceSolver::new(Params {
            strategy: Strategy::Direct,
            ..Params::default()
        })
        .unwrap();
        let mut u = vec![0.0; f.len()];
        let info = solver.solve(&state.k, &f, None, &mut u).unwrap();
        assert!(info.rel_residual < 1e-10, "{info:?}");
        let dpp = problem.dofmap.dofs_per_particle;
        let umax = u.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for d in 0..dpp {
            if let Some(i) = problem.dofmap.free_index[p as usize * dpp + d] {
                assert!(
                    u[i as usize].abs() <= 1e-12 * umax,
                    "pinned dof moved: {}",
                    u[i as usize]
                );
            }
        }
        // The rest of the lattice still carries load.
        let u_full = problem.full_displacement(&u, 1.0);
        assert!(problem.reaction(&u_full, &state.intact) > 0.0);
    }

    #[test]
    fn support_rank_sees_missing_rigid_modes() {
        let problem = small_problem();
        let all: Vec<u32> = (0..problem.lattice.len() as u32)
            .filter(|&p| problem.constrained[p as usize])
            .collect();
        assert!(is_supported(&problem, &all));
        // The bottom face alone (y held) leaves the x translation free.
        let bottom: Vec<u32> = problem
            .lattice
            .face_particles(lattice_mesh::Face::YMin)
            .into_iter()
            .filter(|&p| {
                let dpp = problem.dofmap.dofs_per_particle;
                problem.dofmap.free_index[p as usize * dpp].is_some()
            })
            .collect();
        assert!(!is_supported(&problem, &bottom));
    }
}
