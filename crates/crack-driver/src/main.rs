//! `crack`: quasi-static brittle fracture of random beam lattices from the command line.
//!
//! ```text
//! crack mesh --problem p0 --json
//! crack run --problem p0 --solver srks-explicit --out p0.h5 --json
//! crack run --config my_problem.toml --solver direct --out my.h5
//! crack run --resume p0.h5
//! crack ensemble --problem p0 --cells 32,32 --seeds 1..=8 --jobs 2 --out p0-ensemble
//! crack plot --ensemble p0-ensemble --out figures
//! crack size-effect --config data/configs/size-effect-beam.toml --depths 8,16,32,64 \
//!     --seeds 1..=8 --jobs 2 --solver direct-update --out size-effect
//! crack config --problem pa > pa.toml
//! ```

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use crack_driver::config::{Algorithm, RunConfig};
use crack_driver::ensemble::{ENSEMBLE_FILE, EnsembleOptions, SeedRange};
use crack_driver::run::{RunOptions, SolverChoice};

#[derive(Parser, Debug)]
#[command(
    name = "crack",
    version,
    about = "Brittle fracture of random beam lattices (DEM)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Debug, Clone)]
struct ProblemArgs {
    /// Built-in problem: p0 (64x64 2D tension), pa (800x100 2D three-point bend),
    /// pb (40^3 3D tension).
    #[arg(long, default_value = "p0")]
    problem: String,
    /// TOML problem definition (overrides --problem; see `crack config`).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Random seed of the nuclei (and of the strength factors of a `strength_disorder`
    /// without its own seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Cells per axis, e.g. `32,32` (overrides the problem's size).
    #[arg(long, value_delimiter = ',')]
    cells: Option<Vec<u32>>,
    /// Disorder of the nuclei in [0, 1].
    #[arg(long)]
    disorder: Option<f64>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Generate the lattice and assemble K; print its features (paper Table 1).
    Mesh {
        #[command(flatten)]
        problem: ProblemArgs,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Also analyse the Cholesky factor of K under AMD and nested dissection
        /// (symbolic only: nnz(L), memory, flops).
        #[arg(long)]
        factor: bool,
        /// Also size `--solver dd` on this many parts (METIS k-way): per part its interior
        /// and interface dofs and its factors' entries and bytes (symbolic only), to plan a
        /// run on MPI ranks.
        #[arg(long)]
        parts: Option<usize>,
    },
    /// Print the configuration of a problem as TOML (a starting point for --config).
    ///
    /// Optional keys are printed only when set: `[[notch]]` pre-cuts (`from`, `to` in 2D;
    /// `corner`, `edges` in 3D); a `[geometry]` shape (`union`, `difference`: lists of
    /// primitives `{ type = "box" | "disc" | "cylinder" | "sphere" | "half-space" |
    /// "polygon", ... }`); `strength_disorder` in `[material]` (`{ law = "uniform",
    /// amplitude = 0.2 }` or `{ law = "weibull", modulus = 6 }`, with an optional `seed`)
    /// and `breaking = "tension"` (only tensile strain counts). A `[[boundary]]` selects
    /// with one of `face`, `nearest`, `near_point`, `near_plane`, `near_segment`, `inside`.
    /// See docs/model.md and data/configs/.
    Config {
        #[command(flatten)]
        problem: ProblemArgs,
    },
    /// Write VTK XML files (particles, intact bonds, cracks, a .pvd time series) that
    /// ParaView opens.
    Vtk {
        /// Result file.
        #[arg(long = "in")]
        input: PathBuf,
        /// Output directory (created).
        #[arg(long)]
        out: PathBuf,
        /// Only the state after this many steps.
        #[arg(long)]
        step: Option<usize>,
    },
    /// Draw PNG figures of result files: force-displacement, iterations per system
    /// (several files overlaid) and the crack pictures of the first file (3D: an
    /// isometric view and two cut planes). With --ensemble: the force-displacement curves
    /// of every seed with their mean and min-max envelope, and the Weibull plot of the
    /// peak forces.
    Plot {
        /// Result files.
        #[arg(long = "in", required_unless_present = "ensemble", num_args = 1..)]
        input: Vec<PathBuf>,
        /// The directory of `crack ensemble` (or its ensemble.h5).
        #[arg(long, conflicts_with = "input")]
        ensemble: Option<PathBuf>,
        /// Output directory (created).
        #[arg(long)]
        out: PathBuf,
    },
    /// Draw a Ritz-threshold sweep (paper Figs 8 and 10) from one value per run: Ritz
    /// vectors, total iterations and time against delta, PCG's as a dashed line.
    PlotSweep {
        /// Ritz thresholds delta, one per run, e.g. `1e-4,1e-6`.
        #[arg(long, value_delimiter = ',', required = true)]
        delta: Vec<f64>,
        /// Ritz vectors kept, one per run.
        #[arg(long, value_delimiter = ',', required = true)]
        ritz: Vec<f64>,
        /// Total iterations, one per run.
        #[arg(long, value_delimiter = ',', required = true)]
        iterations: Vec<f64>,
        /// Times in seconds, one per run.
        #[arg(long, value_delimiter = ',', required = true)]
        time: Vec<f64>,
        /// Total iterations of the PCG reference run.
        #[arg(long, requires = "pcg_time")]
        pcg_iterations: Option<f64>,
        /// Time in seconds of the PCG reference run.
        #[arg(long, requires = "pcg_iterations")]
        pcg_time: Option<f64>,
        /// Title of the figure.
        #[arg(long, default_value = "δ sweep")]
        title: String,
        /// PNG file.
        #[arg(long)]
        out: PathBuf,
    },
    /// Run the fracture simulation and write the HDF5 result file.
    Run(Box<RunArgs>),
    /// Run one simulation per seed of a range into a directory, then tabulate their peak
    /// forces.
    ///
    /// Seed S gives DIR/seed-NNNN.h5 (S zero-padded to 4 digits or more), the file `crack
    /// run --seed S --out DIR/seed-NNNN.h5` with the same options writes; the seed is
    /// problem.seed, and that of a strength_disorder without its own seed. A seed whose
    /// file is finished is skipped, an interrupted one resumed (as `crack run --resume`),
    /// so a killed ensemble continues where it stopped when run again. Then
    /// DIR/ensemble.h5 gets one row per seed (seed, peak force, displacement at the peak,
    /// steps, broken bonds, wall time, status; see docs/hdf5-layout.md) and
    /// DIR/ensemble.json the rows with the mean, sample standard deviation, minimum and
    /// maximum of the peak force. A seed that fails is reported with its error, the
    /// others' files are kept, and the command exits non-zero.
    ///
    /// Example: crack ensemble --problem p0 --cells 32,32 --seeds 1..=8 --jobs 2 --out ens
    Ensemble(Box<EnsembleArgs>),
    /// Run an ensemble of seeds at each of several depths of geometrically similar
    /// specimens, then fit Bažant's size-effect law to their nominal strengths.
    ///
    /// Depth D (in cells, along the last axis: y in 2D, z in 3D) resizes the
    /// configuration by D / `cells[last]` on every axis; its seeds go to DIR/depth-NNNN as
    /// `crack ensemble` writes them (finished seeds are skipped, killed ones resumed).
    /// The nominal strength of a seed is P_max / (b D), b the thickness (3D: the extent
    /// along y). Bažant's law sigma_N = B f_t / sqrt(1 + D/D0) is fitted by the linear
    /// regression of 1/sigma_N^2 on D over every seed. Writes DIR/size-effect.json (the
    /// strengths per depth and seed, their statistics and the fit) and
    /// DIR/size_effect.png (log-log: seeds, means with standard deviations, the law and
    /// its asymptotes).
    ///
    /// Example: crack size-effect --config data/configs/size-effect-beam.toml
    /// --depths 8,16,32,64 --seeds 1..=8 --jobs 2 --solver direct-update --out se
    SizeEffect(Box<SizeEffectArgs>),
}

/// `crack size-effect`.
#[derive(clap::Args, Debug)]
struct SizeEffectArgs {
    #[command(flatten)]
    problem: ProblemArgs,
    #[command(flatten)]
    solve: SolveArgs,
    /// Depths in cells along the last axis, e.g. 8,16,32,64.
    #[arg(long, value_delimiter = ',', required = true)]
    depths: Vec<u32>,
    /// The seeds of every depth: A..=B, A..B or one seed A.
    #[arg(long, required = true)]
    seeds: String,
    /// Seeds run at once, each with --threads worker threads.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Directory of the study (created).
    #[arg(long)]
    out: PathBuf,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
    /// No log line per seed.
    #[arg(long)]
    quiet: bool,
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    #[command(flatten)]
    problem: ProblemArgs,
    #[command(flatten)]
    solve: SolveArgs,
    /// Result file (HDF5).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run stored in this file (and keep writing to it).
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Write the system sequence as Matrix Market files for `krylov-seq`, with
    /// `dofs.csv` (particle, component and nucleus of every free dof).
    #[arg(long)]
    dump_systems: Option<PathBuf>,
    /// Print one JSON summary object.
    #[arg(long)]
    json: bool,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
}

/// The options of how a run solves, shared by `crack run` and `crack ensemble`.
#[derive(clap::Args, Debug)]
struct SolveArgs {
    /// pcg, pcg-reortho, girks, srks, srks-explicit, direct, direct-update,
    /// srks-adaptive, auto, or dd (domain decomposition into --parts parts).
    #[arg(long, default_value = "srks-explicit")]
    solver: String,
    /// Parts of the domain decomposition of `--solver dd` (METIS k-way) [default: 2, or
    /// the number of MPI ranks under mpirun].
    #[arg(long)]
    parts: Option<usize>,
    /// elastic-prediction or monotonic.
    #[arg(long)]
    algorithm: Option<String>,
    /// Stop after this many solved systems.
    #[arg(long)]
    max_steps: Option<usize>,
    /// Stop when the force drops below this fraction of its peak.
    #[arg(long)]
    force_drop: Option<f64>,
    /// Monotonic load increment, in units of the first critical load factor.
    #[arg(long)]
    increment: Option<f64>,
    /// Monotonic: after bonds break, go on to the next increment instead of solving
    /// again at the same load (the paper's algorithm 2.2.1 as written).
    #[arg(long)]
    no_equilibrate: bool,
    /// IC(xi) drop threshold.
    #[arg(long)]
    xi: Option<f64>,
    /// Ritz selection threshold delta.
    #[arg(long)]
    delta: Option<f64>,
    /// Which converged Ritz vectors SRKS keeps: converged (all of them, the paper's
    /// Algorithm 3) or paying (those at the ends of the spectrum whose deflation pays for
    /// the projector's cost).
    #[arg(long, default_value = "paying")]
    ritz: String,
    /// How SRKS stores its projector's Ritz vectors C for the iterations: f64, or f32
    /// (C rounded to f32 values, an exact basis of its own; CᵀK stays f64): a quarter
    /// fewer bytes per iteration, the same projector.
    #[arg(long, default_value = "f32")]
    projector: String,
    /// Relative tolerance of the iterative solvers.
    #[arg(long)]
    tol: Option<f64>,
    /// Worker threads (results are identical for any count).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Checkpoint the result file every N steps.
    #[arg(long, default_value_t = 20)]
    checkpoint_every: usize,
    /// Stop each iterative solve as soon as the next bond to break is certified
    /// (elastic prediction; results then carry the certified, not the full, accuracy).
    #[arg(long)]
    certify: bool,
    /// With --certify: relative accuracy of each step's load factor.
    #[arg(long, default_value_t = crack_driver::certify::DEFAULT_LOAD_TOLERANCE)]
    certify_load_tol: f64,
    /// Fill-reducing ordering of the direct-update factor: amd, nd (METIS nested
    /// dissection) or auto (the one with the cheaper factorisation).
    #[arg(long, default_value = "auto")]
    ordering: String,
}

/// `crack ensemble`: one run per seed into a directory, then the table of their peaks.
#[derive(clap::Args, Debug)]
struct EnsembleArgs {
    #[command(flatten)]
    problem: ProblemArgs,
    #[command(flatten)]
    solve: SolveArgs,
    /// The seeds: A..=B (B included), A..B (B excluded) or one seed A, e.g. 1..=8.
    #[arg(long, required = true)]
    seeds: String,
    /// Seeds run at once, each with --threads worker threads (results are identical for
    /// any count).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Directory of the seed files `seed-NNNN.h5`, `ensemble.h5` and `ensemble.json`
    /// (created).
    #[arg(long)]
    out: PathBuf,
    /// Print the summary as one JSON object.
    #[arg(long)]
    json: bool,
    /// No log line per seed.
    #[arg(long)]
    quiet: bool,
}

fn load_config(p: &ProblemArgs) -> anyhow::Result<RunConfig> {
    let mut config = match &p.config {
        Some(path) => RunConfig::from_file(path)?,
        None => RunConfig::builtin(&p.problem)?,
    };
    if let Some(s) = p.seed {
        config.problem.seed = s;
    }
    if let Some(c) = &p.cells {
        config.scale_cells(c)?;
    }
    if let Some(d) = p.disorder {
        config.problem.disorder = d;
    }
    config.validate()?;
    Ok(config)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match real_main(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes joined by `: `, leaving out a cause whose text the message
/// already holds (the library's messages quote their source).
fn error_chain(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string();
        if text.contains(&part) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&part);
    }
    text
}

fn init_logging(quiet: bool) {
    init_logging_with(if quiet { "warn" } else { "info" });
}

/// Log lines to stderr as `RUST_LOG` says, or else as `directives` (an `EnvFilter`).
fn init_logging_with(directives: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(directives));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .try_init();
}

fn real_main(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Mesh {
            problem,
            json,
            factor,
            parts,
        } => {
            init_logging(json);
            let config = load_config(&problem)?;
            let summary = crack_driver::run::mesh_summary(&config, factor, parts)?;
            print_json(&summary, json)?;
        }
        Command::Config { problem } => {
            let config = load_config(&problem)?;
            print!("{}", config.to_toml());
        }
        Command::Vtk { input, out, step } => {
            let s = crack_driver::vtk::write_vtk(&input, &out, step)?;
            println!(
                "wrote {} files to {} ({} particles, {} intact and {} broken bonds, {} frames)",
                s.files.len(),
                out.display(),
                s.particles,
                s.intact_bonds,
                s.broken_bonds,
                s.frames
            );
            if let crack_driver::facets::FacetShape::StandIn { reason } = &s.facets {
                println!("crack facets drawn as stand-in hexagons: {reason}");
            }
        }
        Command::Plot {
            input,
            ensemble: None,
            out,
        } => plot(&input, &out)?,
        Command::Plot {
            ensemble: Some(dir),
            out,
            ..
        } => plot_ensemble(&dir, &out)?,
        Command::PlotSweep {
            delta,
            ritz,
            iterations,
            time,
            pcg_iterations,
            pcg_time,
            title,
            out,
        } => {
            let sweep = Sweep {
                delta,
                ritz,
                iterations,
                time,
            };
            plot_sweep(&sweep, pcg_iterations.zip(pcg_time), &title, &out)?;
        }
        Command::Run(args) => run(*args)?,
        Command::Ensemble(args) => ensemble(*args)?,
        Command::SizeEffect(args) => size_effect(*args)?,
    }
    Ok(())
}

/// `value` as one line of JSON (`json`) or pretty-printed.
fn print_json(value: &impl serde::Serialize, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string(value)?);
    } else {
        println!("{}", serde_json::to_string_pretty(value)?);
    }
    Ok(())
}

/// The values of `crack plot-sweep`, one per run each.
struct Sweep {
    delta: Vec<f64>,
    ritz: Vec<f64>,
    iterations: Vec<f64>,
    time: Vec<f64>,
}

/// `crack plot-sweep`: checks that every list has one value per run and draws the figure.
fn plot_sweep(
    sweep: &Sweep,
    reference: Option<(f64, f64)>,
    title: &str,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    let n = sweep.delta.len();
    let lengths = [sweep.ritz.len(), sweep.iterations.len(), sweep.time.len()];
    if lengths != [n; 3] {
        anyhow::bail!(
            "--delta, --ritz, --iterations and --time need one value per run each \
             (got {n}, {}, {}, {})",
            lengths[0],
            lengths[1],
            lengths[2]
        );
    }
    let runs: Vec<crack_driver::plot::SweepPoint> = (0..n)
        .map(|i| crack_driver::plot::SweepPoint {
            delta: sweep.delta[i],
            ritz_vectors: sweep.ritz[i],
            total_iterations: sweep.iterations[i],
            time_s: sweep.time[i],
        })
        .collect();
    crack_driver::plot::delta_sweep(&runs, reference, "PCG", out, title)?;
    println!("wrote {}", out.display());
    Ok(())
}

/// `crack run`: the configuration with the command line's loading overrides, the run
/// options, the run and its summary.
fn run(args: RunArgs) -> anyhow::Result<()> {
    let ranks = mpi_launch::ranks();
    if ranks > 1 {
        return mpi_launch::run(args, ranks);
    }
    let (json, quiet) = (args.json, args.quiet);
    init_logging(quiet || json);
    let config = run_config(&args.problem, &args.solve)?;
    let options = run_options(args, 1)?;
    let summary = crack_driver::run::run(&config, &options)?;
    if json || !quiet {
        print_json(&summary, json)?;
    }
    Ok(())
}

/// `crack run` started by `mpirun` on several ranks.
mod mpi_launch {
    use super::RunArgs;

    /// The ranks `mpirun` started (its environment; 1 without it).
    pub(super) fn ranks() -> usize {
        ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE"]
            .iter()
            .find_map(|v| std::env::var(v).ok()?.parse().ok())
            .unwrap_or(1)
    }

    /// Every rank runs the decomposed solver on its parts; rank 0 writes the file and the
    /// summary. An error on any rank ends them all with its message (`MPI_Abort`).
    #[cfg(feature = "mpi")]
    pub(super) fn run(args: RunArgs, ranks: usize) -> anyhow::Result<()> {
        use std::rc::Rc;

        use crack_driver::mpi_exchange::MpiExchange;
        use krylov_recycle::dd::Exchange;

        use super::{error_chain, init_logging, print_json, run_config, run_options};

        let Some(universe) = mpi::initialize() else {
            anyhow::bail!("MPI could not be initialised on one of {ranks} ranks");
        };
        let exchange = Rc::new(MpiExchange::new(universe.world()));
        let root = exchange.rank() == 0;
        let (json, quiet) = (args.json, args.quiet);
        init_logging(quiet || json || !root);
        let outcome = run_config(&args.problem, &args.solve).and_then(|config| {
            let mut options = run_options(args, exchange.ranks())?;
            options.progress &= root;
            options.quiet |= !root;
            let shared: Rc<dyn Exchange> = exchange.clone();
            Ok(crack_driver::run::run_on(&config, &options, shared)?)
        });
        match outcome {
            Ok(summary) if root && (json || !quiet) => print_json(&summary, json),
            Ok(_) => Ok(()),
            Err(e) => exchange.abort(&format!("error: {}", error_chain(&e)), 1),
        }
    }

    #[cfg(not(feature = "mpi"))]
    pub(super) fn run(_args: RunArgs, ranks: usize) -> anyhow::Result<()> {
        anyhow::bail!(
            "crack was started on {ranks} MPI ranks, but this build has no MPI: build it \
             with `cargo build --release -p crack-driver --features mpi`"
        )
    }
}

/// The problem of `crack run` or `crack ensemble` with `--algorithm`, `--max-steps`,
/// `--force-drop`, `--increment` and `--no-equilibrate` applied, validated.
fn run_config(problem: &ProblemArgs, args: &SolveArgs) -> anyhow::Result<RunConfig> {
    let mut config = load_config(problem)?;
    let loading = &mut config.loading;
    if let Some(a) = &args.algorithm {
        loading.algorithm = match a.as_str() {
            "elastic-prediction" => Algorithm::ElasticPrediction,
            "monotonic" => Algorithm::Monotonic,
            other => anyhow::bail!(
                "unknown algorithm `{other}` (expected elastic-prediction or monotonic)"
            ),
        };
    }
    if let Some(m) = args.max_steps {
        loading.max_steps = m;
    }
    if let Some(f) = args.force_drop {
        loading.force_drop = f;
    }
    if let Some(i) = args.increment {
        loading.increment = i;
    }
    if args.no_equilibrate {
        loading.equilibrate = false;
    }
    config.validate()?;
    Ok(config)
}

/// The run options of `crack run`: solver, ordering, output (or the resumed file).
fn run_options(args: RunArgs, ranks: usize) -> anyhow::Result<RunOptions> {
    let out = match (args.out, &args.resume) {
        (Some(o), Some(r)) if &o != r => anyhow::bail!(
            "--out {} differs from --resume {}: a resumed run keeps writing to its own file",
            o.display(),
            r.display()
        ),
        (Some(o), _) => o,
        (None, Some(r)) => r.clone(),
        (None, None) => anyhow::bail!("--out F.h5 is required"),
    };
    let (json, quiet) = (args.json, args.quiet);
    let mut options = solve_options(&args.solve, ranks, out)?;
    options.resume = args.resume.is_some();
    options.dump_systems = args.dump_systems;
    options.progress = !quiet && !json && std::io::stderr().is_terminal();
    options.quiet = quiet || json;
    Ok(options)
}

/// The run options of the solver arguments, for a quiet run writing to `out`.
fn solve_options(args: &SolveArgs, ranks: usize, out: PathBuf) -> anyhow::Result<RunOptions> {
    let solver: SolverChoice = args.solver.parse()?;
    let parts = args.parts.unwrap_or(ranks.max(2));
    if solver.decomposed && parts == 0 {
        anyhow::bail!("--parts must be at least 1");
    }
    if solver.decomposed && args.certify {
        anyhow::bail!("--certify needs one of the sequence solvers, not dd");
    }
    let ordering = krylov_recycle::FillOrdering::parse(&args.ordering).with_context(|| {
        format!(
            "unknown ordering `{}` (expected amd, nd or auto)",
            args.ordering
        )
    })?;
    let ritz_choice = krylov_recycle::RitzChoice::parse(&args.ritz).with_context(|| {
        format!(
            "unknown --ritz `{}` (expected converged or paying)",
            args.ritz
        )
    })?;
    let projector_storage =
        krylov_recycle::ProjectorStorage::parse(&args.projector).with_context(|| {
            format!(
                "unknown --projector `{}` (expected f64 or f32)",
                args.projector
            )
        })?;
    Ok(RunOptions {
        solver,
        parts,
        ritz_choice,
        projector_storage,
        xi: args.xi,
        delta: args.delta,
        tol: args.tol,
        threads: args.threads,
        out,
        resume: false,
        max_steps_override: args.max_steps,
        checkpoint_every: args.checkpoint_every,
        dump_systems: None,
        progress: false,
        quiet: true,
        certify: args.certify,
        certify_load_tol: args.certify_load_tol,
        ordering,
    })
}

/// `crack ensemble`: every seed's run as `crack run --seed S` would make it, the table,
/// the summary; a failed seed makes the command fail after the others have run.
fn ensemble(args: EnsembleArgs) -> anyhow::Result<()> {
    if mpi_launch::ranks() > 1 {
        anyhow::bail!("crack ensemble runs in one process: start it without mpirun");
    }
    if args.problem.seed.is_some() {
        anyhow::bail!("--seed is set for each run by --seeds; leave it out");
    }
    let (json, quiet) = (args.json, args.quiet);
    // Only the ensemble's own line per seed: the runs' logs would interleave.
    init_logging_with(if quiet || json {
        "warn"
    } else {
        "warn,crack_driver::ensemble=info"
    });
    let seeds: SeedRange = args.seeds.parse().map_err(anyhow::Error::msg)?;
    let config = run_config(&args.problem, &args.solve)?;
    let run = solve_options(&args.solve, 1, PathBuf::new())?;
    let options = EnsembleOptions {
        seeds,
        jobs: args.jobs,
        dir: args.out,
        run,
    };
    let summary = crack_driver::ensemble::run(&config, &options)?;
    if json || !quiet {
        print_json(&summary, json)?;
    }
    if !summary.failed.is_empty() {
        let list: Vec<String> = summary
            .failed
            .iter()
            .map(|f| format!("seed {}: {}", f.seed, f.error))
            .collect();
        anyhow::bail!(
            "{} of {} seeds failed (the others are in {}): {}",
            summary.failed.len(),
            seeds.len(),
            options.dir.join(ENSEMBLE_FILE).display(),
            list.join("; ")
        );
    }
    Ok(())
}

/// Figures of one or more result files, labelled by their solver.
fn plot(inputs: &[PathBuf], out: &std::path::Path) -> anyhow::Result<()> {
    use crack_driver::plot;
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", out.display()))?;
    let mut labels = Vec::new();
    let mut curves = Vec::new();
    let mut iterations = Vec::new();
    let mut problem = String::new();
    for path in inputs {
        let (meta, _, steps, _) = crack_driver::results::read_results(path)?;
        problem = meta.problem.clone();
        labels.push(meta.solver.clone());
        curves.push(
            steps
                .iter()
                .map(|s| (s.displacement, s.force))
                .collect::<Vec<_>>(),
        );
        iterations.push(
            steps
                .iter()
                .map(|s| s.iterations as f64)
                .collect::<Vec<_>>(),
        );
    }
    let fd: Vec<(&str, &[(f64, f64)])> = labels
        .iter()
        .zip(&curves)
        .map(|(l, c)| (l.as_str(), c.as_slice()))
        .collect();
    let it: Vec<(&str, &[f64])> = labels
        .iter()
        .zip(&iterations)
        .map(|(l, c)| (l.as_str(), c.as_slice()))
        .collect();
    let title = problem.to_uppercase();
    plot::force_displacement(&fd, &out.join("force_displacement.png"), &title)?;
    plot::per_system(
        &it,
        &out.join("iterations.png"),
        &format!("{title}: iterations per system"),
        "iterations",
    )?;
    let pictures = plot::crack_pictures(&inputs[0], out)?;
    let names: Vec<String> = pictures
        .iter()
        .filter_map(|p| p.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .collect();
    println!(
        "wrote force_displacement.png, iterations.png, {} to {}",
        names.join(", "),
        out.display()
    );
    Ok(())
}

/// The figures of an ensemble: its directory, or its `ensemble.h5` in it.
fn plot_ensemble(path: &std::path::Path, out: &std::path::Path) -> anyhow::Result<()> {
    let table = if path.is_dir() {
        path.join(ENSEMBLE_FILE)
    } else {
        path.to_owned()
    };
    let written = crack_driver::plot::ensemble_figures(&table, out)?;
    let names: Vec<String> = written
        .iter()
        .filter_map(|p| p.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .collect();
    println!("wrote {} to {}", names.join(", "), out.display());
    Ok(())
}

/// `crack size-effect`: the ensembles, the fit, the summary and the figure; a failed seed
/// makes the command fail after the others have run.
fn size_effect(args: SizeEffectArgs) -> anyhow::Result<()> {
    use crack_driver::size_effect::{SUMMARY_FILE, SizeEffectOptions};
    if mpi_launch::ranks() > 1 {
        anyhow::bail!("crack size-effect runs in one process: start it without mpirun");
    }
    if args.problem.seed.is_some() || args.problem.cells.is_some() {
        anyhow::bail!(
            "--seed and --cells are set for each run by --seeds and --depths; leave them out"
        );
    }
    let (json, quiet) = (args.json, args.quiet);
    init_logging_with(if quiet || json {
        "warn"
    } else {
        "warn,crack_driver::ensemble=info,crack_driver::size_effect=info"
    });
    let options = SizeEffectOptions {
        depths: args.depths,
        seeds: args.seeds.parse().map_err(anyhow::Error::msg)?,
        jobs: args.jobs,
        dir: args.out,
        run: solve_options(&args.solve, 1, PathBuf::new())?,
    };
    let config = run_config(&args.problem, &args.solve)?;
    let summary = crack_driver::size_effect::run(&config, &options)?;
    let png = options
        .dir
        .join(crack_driver::plot::size_effect::SIZE_EFFECT_FILE);
    crack_driver::plot::size_effect_plot(&summary, &png)?;
    if json || !quiet {
        print_json(&summary, json)?;
    }
    let failed: Vec<String> = summary
        .rows
        .iter()
        .flat_map(|r| {
            r.failed
                .iter()
                .map(move |f| format!("depth {}, seed {}: {}", r.depth, f.seed, f.error))
        })
        .collect();
    if !failed.is_empty() {
        anyhow::bail!(
            "{} seeds failed (the others are in {}): {}",
            failed.len(),
            options.dir.join(SUMMARY_FILE).display(),
            failed.join("; ")
        );
    }
    if summary.fit.is_none() && summary.rows.len() < 2 {
        anyhow::bail!("Bažant's law needs at least two depths to fit: give more --depths");
    }
    if summary.fit.is_none() {
        anyhow::bail!(
            "the nominal strengths in {} show no size effect that Bažant's law fits (they do \
             not fall with the depth, or fall faster than D^(-1/2)); see {}",
            options.dir.join(SUMMARY_FILE).display(),
            png.display()
        );
    }
    Ok(())
}
