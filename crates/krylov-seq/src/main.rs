//! `krylov-seq`: solve a sequence of sparse SPD systems `K^k u^k = f^k` stored as Matrix
//! Market files, with any strategy of [`krylov_recycle::SequenceSolver`], and report
//! iterations, residuals and times (a table, or one JSON object with `--json`).
//!
//! # File layout
//!
//! A sequence is a directory holding, with `KKKK` the 4-digit zero-padded system number:
//!
//! * `K_0000.mtx`: the first matrix, `coordinate real symmetric` (lower triangle);
//! * `f_KKKK.mtx`: the right-hand side of system `k`, `array real general` `n × 1`, for
//!   `k = 0, 1, 2, …`: the sequence ends at the first missing `f` file;
//! * for every `k ≥ 1` exactly one of `K_KKKK.mtx` (the whole new matrix) or `dK_KKKK.mtx`
//!   (the change, `K^k = K^(k−1) + dK^k`, `coordinate real symmetric`). A change is added
//!   in place, so its entries must lie in the sparsity pattern of `K^(k−1)` (explicit zeros
//!   in `K_0000.mtx` reserve room for later changes).
//!
//! With `dK` files, `--solver srks-explicit` hands each change to the solver as explicit
//! symmetric blocks; with whole matrices it falls back to plain SRKS and says so on stderr.
//! The solver parameters are checked first ([`krylov_recycle::Params::validate`]), then
//! all file headers and sizes, all before the first solve.
//!
//! `krylov-seq generate` writes a synthetic sequence: a 2D 5-point Laplacian-like SPD
//! matrix (random edge stiffnesses, a small diagonal shift and a clamped left column) from
//! which each later system removes a few neighbouring edges, with random right-hand sides.
//!
//! # Example
//!
//! From the workspace, `cargo run --release -p krylov-seq -- ARGS` runs it with `ARGS`:
//!
//! ```text
//! krylov-seq generate --out /tmp/seq --n 10000 --systems 20 --seed 1
//! krylov-seq --dir /tmp/seq --solver srks-explicit --tol 1e-8 --delta 1e-7 --json
//! krylov-seq --dir /tmp/seq --solver direct --solutions /tmp/seq/direct
//! ```
//!
//! # References
//!
//! S. Gavoille, A. Delaplace, C. Rey, European Journal of Computational Mechanics 18
//! (2009), section 3: the PCG, GIRKS and SRKS algorithms this tool compares.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Args, Parser, Subcommand, ValueEnum};
use krylov_recycle::dd::{DdError, DdSolver, Decomposition};
use krylov_recycle::mtx::{self, Format, MtxError, MtxErrorKind, Symmetry};
use krylov_recycle::{
    CsrMatrix, FillOrdering, ParamError, Params, ProjectorStorage, RitzChoice, SequenceSolver,
    SolveError, SolveInfo, StopRule, Strategy, SymBlock,
};

const AFTER_HELP: &str = "\
FILE LAYOUT (KKKK = 4-digit system number):
  DIR/K_0000.mtx   first matrix, coordinate real symmetric (lower triangle)
  DIR/f_KKKK.mtx   right-hand sides, array real general n x 1; k = 0, 1, ... until one is missing
  DIR/K_KKKK.mtx   for k >= 1: the whole new matrix, or
  DIR/dK_KKKK.mtx  for k >= 1: the change, K^k = K^(k-1) + dK^k (entries inside K's pattern)

EXAMPLES:
  krylov-seq generate --out /tmp/seq --n 10000 --systems 20 --seed 1
  krylov-seq --dir /tmp/seq --solver srks-explicit --json
  krylov-seq --dir /tmp/seq --solver direct --solutions /tmp/seq/direct";

/// Solve a sequence of sparse SPD systems K^k u^k = f^k stored as Matrix Market files.
#[derive(Debug, Parser)]
#[command(name = "krylov-seq", version, after_help = AFTER_HELP)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    solve: SolveArgs,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Write a synthetic sequence: 2D 5-point Laplacian-like SPD matrix, local edge
    /// removals as dK (or whole K) files, random right-hand sides.
    Generate(GenerateArgs),
}

#[derive(Debug, Args)]
struct SolveArgs {
    /// Directory holding the sequence (see FILE LAYOUT below).
    #[arg(long, required = true)]
    dir: Option<PathBuf>,
    /// Solution strategy.
    #[arg(long, required = true, value_parser = parse_strategy)]
    solver: Option<Strategy>,
    /// Stopping tolerance on the residual (paper: 1e-8) [default: Params::default(), 1e-8].
    #[arg(long)]
    tol: Option<f64>,
    /// IC(xi) drop threshold, applied to the unit-diagonal scaling of K: |L_ij| <
    /// xi·‖A(j:n,j)‖₁ is dropped there [default: Params::default(), 1e-3; see
    /// krylov_recycle::ic for why not the paper's 1e-8].
    #[arg(long)]
    xi: Option<f64>,
    /// Ritz-value convergence threshold delta of SRKS (paper's generic value 1e-7)
    /// [default: Params::default(), 1e-7].
    #[arg(long)]
    delta: Option<f64>,
    /// Iteration cap per system [default: Params::default(), 10000].
    #[arg(long)]
    max_iter: Option<usize>,
    /// Upper bound on the recycled space (SRKS Ritz vectors, GIRKS directions).
    #[arg(long)]
    max_recycled: Option<usize>,
    /// Which converged Ritz vectors SRKS keeps: all of them (the paper), or those at the
    /// ends of the spectrum that pay for the projector's cost.
    #[arg(long, value_enum, default_value_t = RitzArg::Paying)]
    ritz: RitzArg,
    /// How SRKS stores the projector's Ritz vectors C for the iterations: f64, or f32 (C
    /// rounded to f32 values, an exact basis of its own; CᵀK stays f64): a quarter fewer
    /// bytes per iteration, the same projector.
    #[arg(long, value_enum, default_value_t = ProjectorArg::F32)]
    projector: ProjectorArg,
    /// srks-explicit: recompute CᵀK and CᵀKC from K every this many systems.
    #[arg(long)]
    srks_refresh_every: Option<usize>,
    /// Cap on the off-diagonal entries kept per column of the IC factor.
    #[arg(long)]
    fill_cap: Option<usize>,
    /// What the tolerance is relative to.
    #[arg(long, value_enum, default_value_t = StopArg::Initial)]
    stop: StopArg,
    /// Start each solve from the previous solution instead of zero.
    #[arg(long)]
    warm_start: bool,
    /// Worker threads for SpMV, projectors and reductions (results are identical).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Fill-reducing ordering of the direct-update factor: amd, nd (METIS nested
    /// dissection) or auto (the cheaper of the two).
    #[arg(long, default_value = "auto", value_parser = parse_ordering)]
    ordering: FillOrdering,
    /// Solve by domain decomposition into this many parts (METIS k-way): CG on the
    /// interface Schur complement, interior factors up/downdated by each change;
    /// --solver is then the interface method (pcg, srks or srks-explicit). Needs dK files.
    #[arg(long, value_name = "P")]
    parts: Option<usize>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Write each solution as OUT/u_KKKK.mtx (array real); OUT is created.
    #[arg(long, value_name = "OUT")]
    solutions: Option<PathBuf>,
}

/// Parses a solver name with [`Strategy::from_name`], listing the names on error.
fn parse_ordering(name: &str) -> Result<FillOrdering, String> {
    FillOrdering::parse(name)
        .ok_or_else(|| format!("unknown ordering `{name}` (expected amd, nd or auto)"))
}

fn parse_strategy(name: &str) -> Result<Strategy, String> {
    Strategy::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = Strategy::ALL.iter().map(|s| s.name()).collect();
        format!(
            "unknown solver `{name}` (expected one of {})",
            names.join(", ")
        )
    })
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum RitzArg {
    /// Every converged Ritz vector (Algorithm 3).
    Converged,
    /// The converged ones whose deflation pays for its cost (krylov_recycle::ritz::keep_paying).
    Paying,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ProjectorArg {
    /// C and CᵀK in f64.
    F64,
    /// An f32 copy of C and CᵀK for the iterations.
    F32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum StopArg {
    /// |g_i| < tol |g_0| (the paper's rule).
    Initial,
    /// |g_i| < tol |f|.
    Rhs,
}

#[derive(Debug, Args)]
struct GenerateArgs {
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Number of unknowns (nodes of a near-square grid, filled row by row).
    #[arg(long, default_value_t = 400)]
    n: usize,
    /// Number of systems in the sequence.
    #[arg(long, default_value_t = 10)]
    systems: usize,
    /// Seed of the (portable SplitMix64) random generator.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Edges removed per system after the first (chosen next to each other).
    #[arg(long, default_value_t = 1)]
    removals: usize,
    /// Store later matrices as changes (dK_KKKK.mtx) or whole (K_KKKK.mtx).
    #[arg(long, value_enum, default_value_t = Layout::Dk)]
    layout: Layout,
    /// Replace an existing sequence in OUT (deletes its K_*, dK_*, f_* files).
    #[arg(long)]
    force: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Layout {
    Dk,
    Whole,
}

#[derive(Debug, thiserror::Error)]
enum CliError {
    #[error(transparent)]
    Mtx(#[from] MtxError),
    #[error("{0}")]
    Msg(String),
    #[error("invalid parameter: {0}")]
    Param(#[from] ParamError),
    #[error("system {k} ({f}): {source}")]
    Solve {
        k: usize,
        f: String,
        source: SolveError,
    },
    #[error("system {k} ({f}): {source}")]
    Dd {
        k: usize,
        f: String,
        source: DdError,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Generate(g)) => generate(&g),
        None => solve(&cli.solve),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("krylov-seq: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn file(dir: &Path, stem: &str, k: usize) -> PathBuf {
    dir.join(format!("{stem}_{k:04}.mtx"))
}

/// Where system `k`'s matrix comes from.
#[derive(Debug)]
enum MatrixSource {
    First(PathBuf),
    Whole(PathBuf),
    Change(PathBuf),
}

#[derive(Debug)]
struct Step {
    k: usize,
    matrix: MatrixSource,
    f: PathBuf,
}

fn size_error(path: &Path, line: usize, msg: String) -> CliError {
    MtxError {
        path: path.to_path_buf(),
        line: Some(line),
        kind: MtxErrorKind::SizeMismatch(msg),
    }
    .into()
}

/// Finds the systems in `dir` and checks every header and size, so that a bad file is
/// reported before hours of solving. Returns the steps and `n`.
fn discover(dir: &Path) -> Result<(Vec<Step>, usize), CliError> {
    if !dir.is_dir() {
        return Err(CliError::Msg(format!("{}: not a directory", dir.display())));
    }
    let k0 = file(dir, "K", 0);
    if !k0.is_file() {
        return Err(CliError::Msg(format!(
            "{}: missing (the first matrix)",
            k0.display()
        )));
    }
    let h = mtx::read_header(&k0)?;
    if h.format != Format::Coordinate || h.nrows != h.ncols {
        return Err(size_error(
            &k0,
            h.size_line,
            "K_0000 must be a square coordinate matrix".into(),
        ));
    }
    let n = h.nrows;
    let f0 = file(dir, "f", 0);
    if !f0.is_file() {
        return Err(CliError::Msg(format!(
            "{}: missing (no right-hand side)",
            f0.display()
        )));
    }
    let mut steps = vec![Step {
        k: 0,
        matrix: MatrixSource::First(k0),
        f: f0,
    }];
    for k in 1.. {
        let f = file(dir, "f", k);
        let (whole, change) = (file(dir, "K", k), file(dir, "dK", k));
        if !f.is_file() {
            for m in [&whole, &change] {
                if m.is_file() {
                    eprintln!(
                        "krylov-seq: note: {} is missing, so the sequence ends at k = {}; {} is ignored",
                        f.display(),
                        k - 1,
                        m.display()
                    );
                }
            }
            break;
        }
        let matrix = match (whole.is_file(), change.is_file()) {
            (true, true) => {
                return Err(CliError::Msg(format!(
                    "{} and {} both exist; keep one",
                    whole.display(),
                    change.display()
                )));
            }
            (true, false) => MatrixSource::Whole(whole),
            (false, true) => MatrixSource::Change(change),
            (false, false) => {
                return Err(CliError::Msg(format!(
                    "{} exists but neither {} nor {} does",
                    f.display(),
                    whole.display(),
                    change.display()
                )));
            }
        };
        steps.push(Step { k, matrix, f });
    }
    for s in &steps {
        let m = match &s.matrix {
            MatrixSource::First(p) | MatrixSource::Whole(p) | MatrixSource::Change(p) => p,
        };
        let h = mtx::read_header(m)?;
        if h.format != Format::Coordinate {
            return Err(MtxError {
                path: m.clone(),
                line: Some(1),
                kind: MtxErrorKind::BadHeader("expected a coordinate (sparse) matrix".into()),
            }
            .into());
        }
        if h.nrows != n || h.ncols != n {
            return Err(size_error(
                m,
                h.size_line,
                format!(
                    "matrix is {} x {}, expected {n} x {n} (size of K_0000.mtx)",
                    h.nrows, h.ncols
                ),
            ));
        }
        let h = mtx::read_header(&s.f)?;
        if h.format != Format::Array || h.symmetry != Symmetry::General {
            return Err(MtxError {
                path: s.f.clone(),
                line: Some(1),
                kind: MtxErrorKind::BadHeader(
                    "a right-hand side must be `array real general`".into(),
                ),
            }
            .into());
        }
        if h.nrows != n || h.ncols != 1 {
            return Err(size_error(
                &s.f,
                h.size_line,
                format!(
                    "vector is {} x {}, expected {n} x 1 (size of K_0000.mtx)",
                    h.nrows, h.ncols
                ),
            ));
        }
    }
    Ok((steps, n))
}

/// Position of entry `(i, j)` in `k`, whose rows have sorted columns.
fn position(k: &CsrMatrix, i: usize, j: u32) -> Option<usize> {
    let (s, e) = (k.row_ptr[i], k.row_ptr[i + 1]);
    k.col_idx[s..e].binary_search(&j).ok().map(|p| s + p)
}

/// `k += dk` in place for a full-storage `dk` whose pattern lies in `k`'s. `what` names
/// the change in the error; every position receives exactly one addition, in the same
/// order as [`add_change_file`], so both paths give bit-identical matrices.
fn add_in_place(k: &mut CsrMatrix, dk: &CsrMatrix, what: &str) -> Result<(), CliError> {
    for i in 0..dk.nrows {
        for p in dk.row_ptr[i]..dk.row_ptr[i + 1] {
            let j = dk.col_idx[p];
            let q = position(k, i, j).ok_or_else(|| {
                CliError::Msg(format!(
                    "{what}: entry ({}, {}) lies outside the sparsity pattern of the previous matrix",
                    i + 1,
                    j + 1
                ))
            })?;
            k.values[q] += dk.values[p];
        }
    }
    Ok(())
}

/// Reads `dK_KKKK.mtx`, adds it to `k` in place and returns the change as full CSR.
fn add_change_file(k: &mut CsrMatrix, path: &Path, k_index: usize) -> Result<CsrMatrix, CliError> {
    let coo = mtx::read_coordinate(path)?;
    let dk = coo.to_symmetric_csr()?;
    if coo.header.symmetry == Symmetry::Symmetric {
        // Check the whole pattern first so a failure leaves `k` untouched, naming the line.
        for e in &coo.entries {
            let (i, j) = (e.row as usize, e.col);
            if position(k, i, j).is_none() || position(k, j as usize, i as u32).is_none() {
                return Err(CliError::Msg(format!(
                    "{}:{}: entry ({}, {}) lies outside the sparsity pattern of K^{} (store it, \
                     an explicit zero is enough, in the earlier matrix)",
                    path.display(),
                    e.line,
                    i + 1,
                    j + 1,
                    k_index - 1
                )));
            }
        }
    }
    add_in_place(k, &dk, &path.display().to_string())?;
    Ok(dk)
}

#[derive(Debug)]
struct SystemReport {
    iterations: usize,
    rel_residual: f64,
    time_s: f64,
    info: SolveInfo,
}

/// The solver parameters of the command line, checked by [`Params::validate`] before
/// any file is read.
fn params(a: &SolveArgs, strategy: Strategy) -> Result<Params, CliError> {
    let defaults = Params::default();
    // `..defaults` keeps this compiling when Params gains fields.
    #[allow(clippy::needless_update)]
    let params = Params {
        strategy,
        tol: a.tol.unwrap_or(defaults.tol),
        max_iter: a.max_iter.unwrap_or(defaults.max_iter),
        xi: a.xi.unwrap_or(defaults.xi),
        fill_cap: a.fill_cap,
        delta: a.delta.unwrap_or(defaults.delta),
        stop: match a.stop {
            StopArg::Initial => StopRule::RelativeToInitialResidual,
            StopArg::Rhs => StopRule::RelativeToRhs,
        },
        use_initial_guess: a.warm_start,
        threads: a.threads,
        srks_refresh_every: a.srks_refresh_every,
        max_recycled: a.max_recycled,
        ritz_choice: match a.ritz {
            RitzArg::Converged => RitzChoice::Converged,
            RitzArg::Paying => RitzChoice::Paying,
        },
        projector_storage: match a.projector {
            ProjectorArg::F64 => ProjectorStorage::Double,
            ProjectorArg::F32 => ProjectorStorage::Single,
        },
        ordering: a.ordering,
        ..defaults
    };
    params.validate()?;
    Ok(params)
}

/// The strategy that runs: `srks-explicit` falls back to plain SRKS on a sequence of
/// whole matrices, which carries no explicit change (said on stderr).
fn effective_strategy(requested: Strategy, steps: &[Step], dir: &Path) -> Strategy {
    let has = |whole: bool| {
        steps.iter().any(|s| match s.matrix {
            MatrixSource::Whole(_) => whole,
            MatrixSource::Change(_) => !whole,
            MatrixSource::First(_) => false,
        })
    };
    if requested != Strategy::SrksExplicit || !has(true) {
        return requested;
    }
    if has(false) {
        eprintln!(
            "krylov-seq: note: srks-explicit: systems given as whole K_KKKK.mtx matrices have no \
             explicit change and are solved as plain SRKS"
        );
        requested
    } else {
        eprintln!(
            "krylov-seq: note: srks-explicit needs dK_KKKK.mtx changes; {} holds whole matrices, \
             falling back to plain srks",
            dir.display()
        );
        Strategy::Srks
    }
}

/// Reads system `s`: its matrix into `k_mat` (whole, or the change added in place) and
/// its right-hand side. Returns the change as explicit blocks when `explicit` and the
/// system is given by a change.
fn read_system(
    s: &Step,
    n: usize,
    k_mat: &mut Option<CsrMatrix>,
    explicit: bool,
) -> Result<(Option<Vec<SymBlock>>, Vec<f64>), CliError> {
    let mut change = None;
    match &s.matrix {
        MatrixSource::First(p) | MatrixSource::Whole(p) => {
            *k_mat = Some(mtx::read_symmetric(p)?);
        }
        MatrixSource::Change(p) => {
            let k = k_mat.as_mut().expect("K_0000 is read first");
            let dk = add_change_file(k, p, s.k)?;
            if explicit {
                change = Some(mtx::change_to_blocks(&dk));
            }
        }
    }
    Ok((change, mtx::read_vector_of_len(&s.f, n)?))
}

/// Column titles of the human-readable table.
fn print_table_header(steps: usize, n: usize, solver: Strategy, p: &Params) {
    println!(
        "krylov-seq: {steps} systems, n = {n}, solver {}, tol {:e}, xi {:e}, delta {:e}, threads {}",
        solver.name(),
        p.tol,
        p.xi,
        p.delta,
        p.threads
    );
    println!(
        "{:>5} {:>7} {:>13} {:>10} {:>10} {:>10} {:>9}",
        "k", "iters", "rel_residual", "time_s", "precond_s", "setup_s", "recycled"
    );
}

/// The summary: one JSON object with `json`, otherwise the table's last line.
fn print_summary(json: bool, solver: Strategy, n: usize, reports: &[SystemReport], io_s: f64) {
    let total_iterations: usize = reports.iter().map(|r| r.iterations).sum();
    let wall_s: f64 = reports.iter().map(|r| r.time_s).sum();
    if json {
        let per_system: Vec<_> = reports
            .iter()
            .map(|r| {
                serde_json::json!({
                    "iterations": r.iterations,
                    "rel_residual": r.rel_residual,
                    "time_s": r.time_s,
                })
            })
            .collect();
        let out = serde_json::json!({
            "solver": solver.name(),
            "systems": reports.len(),
            "n": n,
            "total_iterations": total_iterations,
            "wall_s": wall_s,
            "per_system": per_system,
        });
        println!("{out}");
    } else {
        println!(
            "total: {} systems, {total_iterations} iterations, solve time {wall_s:.3} s (file IO {io_s:.3} s)",
            reports.len()
        );
    }
}

/// The solver of a run: the sequence solver, or the decomposed one (built on `K⁰`).
enum Engine {
    Sequence(Box<SequenceSolver>),
    Decomposed {
        parts: usize,
        params: Box<Params>,
        solver: Option<Box<DdSolver>>,
    },
}

impl Engine {
    fn solve(
        &mut self,
        k: &CsrMatrix,
        f: &[f64],
        change: Option<&[SymBlock]>,
        u: &mut [f64],
    ) -> Result<SolveInfo, Failure> {
        match self {
            Self::Sequence(s) => s.solve(k, f, change, u).map_err(Failure::Solve),
            Self::Decomposed {
                parts,
                params,
                solver,
            } => {
                let dd = match solver {
                    Some(dd) => {
                        dd.apply_changes(change.unwrap_or_default())
                            .map_err(Failure::Dd)?;
                        dd
                    }
                    None => {
                        let d = Decomposition::metis(k, *parts).map_err(Failure::Dd)?;
                        let dd =
                            DdSolver::from_matrix(k, d, (**params).clone()).map_err(Failure::Dd)?;
                        let st = dd.stats();
                        eprintln!(
                            "krylov-seq: {parts} parts, interface {} dofs, interiors {:?}, factor entries {:?}",
                            st.interface, st.interior_dofs, st.factor_entries
                        );
                        solver.insert(Box::new(dd))
                    }
                };
                dd.solve_global(f, u).map_err(Failure::Dd)
            }
        }
    }
}

/// Why a solve failed, before the system's name is attached.
enum Failure {
    Solve(SolveError),
    Dd(DdError),
}

fn solve(a: &SolveArgs) -> Result<(), CliError> {
    let dir = a.dir.as_deref().expect("clap enforces --dir");
    let solver_arg = a.solver.expect("clap enforces --solver");
    let mut params = params(a, solver_arg)?;
    let (steps, n) = discover(dir)?;
    params.strategy = effective_strategy(solver_arg, &steps, dir);
    if let Some(out) = &a.solutions {
        std::fs::create_dir_all(out)
            .map_err(|e| CliError::Msg(format!("{}: cannot create: {e}", out.display())))?;
    }
    let explicit = a.parts.is_some()
        || matches!(
            params.strategy,
            Strategy::SrksExplicit
                | Strategy::DirectUpdate
                | Strategy::SrksAdaptive
                | Strategy::Auto
        );
    if let Some(parts) = a.parts {
        if steps
            .iter()
            .any(|s| matches!(s.matrix, MatrixSource::Whole(_)))
        {
            return Err(CliError::Msg(format!(
                "--parts needs the changes: {} holds whole matrices K_KKKK.mtx, not dK files",
                dir.display()
            )));
        }
        if parts == 0 {
            return Err(CliError::Msg("--parts must be at least 1".into()));
        }
    }
    if !a.json {
        print_table_header(steps.len(), n, solver_arg, &params);
    }
    let mut engine = match a.parts {
        Some(parts) => Engine::Decomposed {
            parts,
            params: Box::new(params),
            solver: None,
        },
        None => Engine::Sequence(Box::new(SequenceSolver::new(params)?)),
    };
    let mut u = vec![0.0; n];
    let mut k_mat: Option<CsrMatrix> = None;
    let mut reports = Vec::with_capacity(steps.len());
    let mut io_s = 0.0;
    for s in &steps {
        let t_io = Instant::now();
        let (change, f) = read_system(s, n, &mut k_mat, explicit)?;
        io_s += t_io.elapsed().as_secs_f64();
        let k = k_mat.as_ref().expect("matrix read above");
        let t = Instant::now();
        let info = engine
            .solve(k, &f, change.as_deref(), &mut u)
            .map_err(|failure| {
                let (k, f) = (s.k, s.f.display().to_string());
                match failure {
                    Failure::Solve(source) => CliError::Solve { k, f, source },
                    Failure::Dd(source) => CliError::Dd { k, f, source },
                }
            })?;
        let time_s = t.elapsed().as_secs_f64();
        if let Some(out) = &a.solutions {
            let t_io = Instant::now();
            mtx::write_vector(file(out, "u", s.k), &u)?;
            io_s += t_io.elapsed().as_secs_f64();
        }
        let r = SystemReport {
            iterations: info.iterations,
            rel_residual: info.rel_residual,
            time_s,
            info,
        };
        if !a.json {
            println!(
                "{:>5} {:>7} {:>13.3e} {:>10.4} {:>10.4} {:>10.4} {:>9}",
                s.k,
                r.iterations,
                r.rel_residual,
                r.time_s,
                r.info.precond_s,
                r.info.setup_s,
                r.info.recycled
            );
        }
        reports.push(r);
    }
    print_summary(a.json, solver_arg, n, &reports, io_s);
    Ok(())
}

/// SplitMix64 (Steele, Lea & Flood 2014): tiny, portable, and fixed forever, so a seed
/// names the same sequence on every platform.
#[derive(Debug)]
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 53 random bits.
    fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in 0..n (n > 0); the modulo bias is irrelevant here.
    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

fn is_sequence_file(name: &str) -> bool {
    let Some(stem) = name.strip_suffix(".mtx") else {
        return false;
    };
    let Some((prefix, num)) = stem.split_once('_') else {
        return false;
    };
    matches!(prefix, "K" | "dK" | "f") && num.len() == 4 && num.bytes().all(|b| b.is_ascii_digit())
}

fn generate(g: &GenerateArgs) -> Result<(), CliError> {
    if g.n == 0 || g.systems == 0 {
        return Err(CliError::Msg("--n and --systems must be at least 1".into()));
    }
    if g.n > u32::MAX as usize {
        return Err(CliError::Msg("--n exceeds the u32 index range".into()));
    }
    let io = |p: &Path, e: std::io::Error| CliError::Msg(format!("{}: {e}", p.display()));
    std::fs::create_dir_all(&g.out).map_err(|e| io(&g.out, e))?;
    let existing: Vec<PathBuf> = std::fs::read_dir(&g.out)
        .map_err(|e| io(&g.out, e))?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_str().is_some_and(is_sequence_file))
        .map(|e| e.path())
        .collect();
    if !existing.is_empty() {
        if !g.force {
            return Err(CliError::Msg(format!(
                "{} already holds a sequence ({} files); pass --force to replace it",
                g.out.display(),
                existing.len()
            )));
        }
        for p in &existing {
            std::fs::remove_file(p).map_err(|e| io(p, e))?;
        }
    }

    let n = g.n;
    let nx = ((n as f64).sqrt().round() as usize).max(1);
    let mut rng = SplitMix64(g.seed);
    // Edges of the 5-point stencil over the first n nodes of an nx-wide grid.
    let mut edges: Vec<(u32, u32, f64)> = Vec::new();
    for id in 0..n {
        if id % nx + 1 < nx && id + 1 < n {
            edges.push((id as u32, id as u32 + 1, 0.5 + rng.next_f64()));
        }
        if id + nx < n {
            edges.push((id as u32, (id + nx) as u32, 0.5 + rng.next_f64()));
        }
    }
    let edge_block = |&(i, j, w): &(u32, u32, f64), sign: f64| SymBlock {
        dofs: vec![i, j],
        block: vec![sign * w, -sign * w, -sign * w, sign * w],
    };
    let mut blocks: Vec<SymBlock> = edges.iter().map(|e| edge_block(e, 1.0)).collect();
    // A small shift keeps every matrix SPD however many edges go; the clamped left
    // column plays the role of the lattice's Dirichlet boundary.
    for id in 0..n {
        let s = if id % nx == 0 { 1.0 } else { 1e-2 };
        blocks.push(SymBlock {
            dofs: vec![id as u32],
            block: vec![s],
        });
    }
    let mut k = mtx::sym_blocks_to_csr(n, &blocks);
    mtx::write_symmetric_lower(file(&g.out, "K", 0), &k)?;

    let mut alive = vec![true; edges.len()];
    let mut n_alive = edges.len();
    for step in 0..g.systems {
        if step > 0 {
            // Remove `removals` edges next to each other: a random one, then edges touching
            // the nodes already hit, like a crack growing by a few bonds.
            let mut hit: Vec<u32> = Vec::new();
            let mut removed = Vec::new();
            for _ in 0..g.removals {
                if n_alive == 0 {
                    return Err(CliError::Msg(format!(
                        "no edges left to remove at system {step}; use fewer --systems or --removals"
                    )));
                }
                let near: Vec<usize> = (0..edges.len())
                    .filter(|&e| {
                        alive[e] && (hit.contains(&edges[e].0) || hit.contains(&edges[e].1))
                    })
                    .collect();
                let e = if near.is_empty() {
                    let r = rng.below(n_alive);
                    (0..edges.len()).filter(|&e| alive[e]).nth(r)
                } else {
                    Some(near[rng.below(near.len())])
                }
                .expect("an alive edge exists");
                alive[e] = false;
                n_alive -= 1;
                hit.extend([edges[e].0, edges[e].1]);
                removed.push(edge_block(&edges[e], -1.0));
            }
            let dk = mtx::sym_blocks_to_csr(n, &removed);
            match g.layout {
                Layout::Dk => mtx::write_symmetric_lower(file(&g.out, "dK", step), &dk)?,
                Layout::Whole => {}
            }
            add_in_place(&mut k, &dk, "generated change")?;
            if g.layout == Layout::Whole {
                mtx::write_symmetric_lower(file(&g.out, "K", step), &k)?;
            }
        }
        let f: Vec<f64> = (0..n).map(|_| 2.0 * rng.next_f64() - 1.0).collect();
        mtx::write_vector(file(&g.out, "f", step), &f)?;
    }
    eprintln!(
        "krylov-seq: wrote {} systems of {n} unknowns ({nx}-wide grid, {} edges, {} removed per system) to {}",
        g.systems,
        edges.len(),
        g.removals,
        g.out.display()
    );
    Ok(())
}
