//! One run of the loading algorithms, as a [`Simulation`] with named phases:
//!
//! 1. [`Setup::resolve`]: the configuration and solver settings, from the command or, on
//!    resume, from the result file;
//! 2. [`Simulation::new`]: the problem `K^0`, `f^el` (paper 2.2.2, step 1), the solver
//!    (with the `auto` choice) and the result file;
//! 3. [`Simulation::replay`] (resume only): system 0 and the stored breaks again, so that
//!    the solver's preconditioner and recycled space are those of the interrupted run;
//! 4. [`Simulation::load`]: the loading loop, one solve per system, then the bonds that
//!    break at it — elastic prediction (paper 2.2.2, [`Simulation::elastic_prediction`])
//!    or monotonic loading (paper 2.2.1, [`Simulation::monotonic`]) — with fragment
//!    pinning and checkpoints ([`Simulation::record`]);
//! 5. [`Simulation::finish`]: the final file and the [`RunSummary`].
//!
//! # References
//! S. Gavoille, A. Delaplace, C. Rey, EJCM 18 (2009) 647–667, section 2.2.

use std::time::Instant;

use std::rc::Rc;

use indicatif::ProgressBar;
use krylov_recycle::dd::Exchange;
use krylov_recycle::{
    Certificate, FillOrdering, Params, ProjectorStorage, RitzChoice, SolveInfo, Strategy,
    auto::Decision,
};

use super::engine::{DecomposedSetup, Engine};
use super::output::{
    check_stored_strength, check_writable, dump_system, final_state, mesh_data, peak_rss_mib,
    peak_vm_mib, run_meta, start_dump,
};
use super::state::State;
use super::{DecompositionSummary, RunOptions, RunStatus, RunSummary, algorithm_name};
use crate::certify::Certifier;
use crate::config::{Algorithm, RunConfig};
use crate::error::DriverError;
use crate::model::Problem;
use crate::results::{ResultWriter, ResumeState, StepRecord, read_results};

/// The settings a run starts from, before the problem is built.
pub(super) struct Setup {
    config: RunConfig,
    params: Params,
    /// The solver as named by the user (`auto` stays `auto`).
    solver_name: String,
    /// Parts of the decomposition (`dd`); `None` for the sequence solver.
    parts: Option<usize>,
    /// The open result file of a resumed run.
    writer: Option<ResultWriter>,
    /// The ranks of the run (one process: [`krylov_recycle::dd::SingleProcess`]); rank 0
    /// writes the result file.
    exchange: Rc<dyn Exchange>,
    /// The steps stored by an earlier invocation (empty for a new run).
    done_steps: Vec<StepRecord>,
}

/// What [`Setup::resolve`] found.
pub(super) enum Start {
    /// A run to compute.
    Ready(Box<Setup>),
    /// A resumed run that had already ended: its summary.
    Finished(Box<RunSummary>),
}

impl Setup {
    /// The configuration and solver settings of a new run, or of the run stored in
    /// `options.out` when resuming (the stored ones, not those of this command line).
    pub(super) fn resolve(
        config: &RunConfig,
        options: &RunOptions,
        exchange: Rc<dyn Exchange>,
    ) -> Result<Start, DriverError> {
        let setup = if options.resume {
            match Self::resume(options, exchange)? {
                Start::Ready(s) => *s,
                finished @ Start::Finished(_) => return Ok(finished),
            }
        } else {
            Self {
                config: config.clone(),
                params: options.params(),
                solver_name: options.solver.name().to_string(),
                parts: options.solver.decomposed.then_some(options.parts),
                writer: None,
                exchange,
                done_steps: Vec::new(),
            }
        };
        // Before any mesh work: a bad --tol, --xi or --delta is reported by its name.
        setup.params.validate()?;
        let ranks = setup.exchange.ranks();
        if ranks > 1 && setup.parts.is_none() {
            return Err(DriverError::InvalidOptions(format!(
                "a run on {ranks} MPI ranks needs --solver dd, not {}",
                setup.solver_name
            )));
        }
        if setup.parts.is_some() && options.dump_systems.is_some() {
            return Err(DriverError::InvalidOptions(
                "--dump-systems needs a sequence solver: dd holds no global matrix".into(),
            ));
        }
        if options.certify && setup.config.loading.algorithm != Algorithm::ElasticPrediction {
            return Err(DriverError::InvalidOptions(
                "--certify needs the elastic-prediction algorithm".into(),
            ));
        }
        let tol = options.certify_load_tol;
        if options.certify && !(tol.is_finite() && tol > 0.0) {
            return Err(DriverError::InvalidOptions(format!(
                "--certify-load-tol = {tol} must be a positive number"
            )));
        }
        if !options.resume && setup.exchange.rank() == 0 {
            check_writable(&options.out)?;
        }
        Ok(Start::Ready(Box::new(setup)))
    }

    /// Opens the result file of a run to continue (rank 0; the other ranks of an MPI run
    /// only read it).
    fn resume(options: &RunOptions, exchange: Rc<dyn Exchange>) -> Result<Start, DriverError> {
        let path = &options.out;
        let stored_run = |reason: String| DriverError::StoredRun {
            path: path.clone(),
            reason,
        };
        let resume_error = |source| DriverError::Resume {
            path: path.clone(),
            source,
        };
        let (writer, resumed) = if exchange.rank() == 0 {
            let (w, r) = ResultWriter::resume(path).map_err(resume_error)?;
            (Some(w), r)
        } else {
            let (meta, mesh, steps, final_state) = read_results(path).map_err(resume_error)?;
            let r = ResumeState {
                meta,
                mesh,
                steps,
                final_state,
            };
            (None, r)
        };
        let mut config: RunConfig = toml::from_str(&resumed.meta.config_toml)
            .map_err(|e| stored_run(format!("stored configuration unreadable: {e}")))?;
        if let Some(m) = options.max_steps_override {
            config.loading.max_steps = m;
        }
        if config.loading.algorithm != Algorithm::ElasticPrediction {
            return Err(stored_run(
                "resuming is supported for elastic-prediction runs only".into(),
            ));
        }
        let status: RunStatus = resumed.final_state.status.parse().map_err(stored_run)?;
        let extendable =
            status == RunStatus::MaxSteps && config.loading.max_steps > resumed.steps.len();
        if status != RunStatus::Running && !extendable {
            tracing::info!(%status, "run already finished, nothing to do");
            let summary = finished_summary(&config, options, &resumed, status);
            return Ok(Start::Finished(Box::new(summary)));
        }
        let meta = &resumed.meta;
        let extra = |key: &str| meta.extra.iter().find(|(k, _)| k == key).map(|(_, v)| v);
        let decomposed = meta.solver == "dd";
        let name = match decomposed {
            true => extra("interface").map_or("srks-explicit", |s| s.as_str()),
            false => extra("auto_strategy").unwrap_or(&meta.solver),
        };
        let mut params = options.params();
        params.strategy = Strategy::from_name(name)
            .ok_or_else(|| stored_run(format!("unknown stored solver `{name}`")))?;
        let parts = match decomposed {
            true => Some(
                extra("parts")
                    .and_then(|p| p.parse().ok())
                    .ok_or_else(|| stored_run("a dd run without its part count".into()))?,
            ),
            false => None,
        };
        let stored_ranks: usize = extra("ranks").and_then(|r| r.parse().ok()).unwrap_or(1);
        if decomposed && stored_ranks != exchange.ranks() {
            return Err(stored_run(format!(
                "the run was made on {stored_ranks} rank(s) and is resumed on {}: resume it \
                 on {stored_ranks} rank(s), which gives the same bits",
                exchange.ranks()
            )));
        }
        params.xi = meta.xi;
        params.delta = meta.delta;
        if let Some(t) = extra("tol").and_then(|t| t.parse().ok()) {
            params.tol = t;
        }
        if let Some(o) = extra("ordering").and_then(|o| FillOrdering::parse(o)) {
            params.ordering = o;
        }
        if let Some(r) = extra("ritz").and_then(|r| RitzChoice::parse(r)) {
            params.ritz_choice = r;
        }
        if let Some(s) = extra("projector").and_then(|s| ProjectorStorage::parse(s)) {
            params.projector_storage = s;
        }
        Ok(Start::Ready(Box::new(Self {
            config,
            params,
            solver_name: meta.solver.clone(),
            parts,
            writer,
            exchange,
            done_steps: resumed.steps,
        })))
    }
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

/// The load level of monotonic loading (paper 2.2.1).
#[derive(Debug, Default)]
struct Monotonic {
    /// The current load factor; 0 before the first solve.
    level: f64,
    /// The first critical factor: the unit of the increments.
    first_lambda: Option<f64>,
}

/// A load factor and the bonds that break at it: one recorded point of a solve.
type Event = (f64, Vec<usize>);

/// A run in progress: the problem, its evolving system, the solver and the result file.
pub(super) struct Simulation<'a> {
    options: &'a RunOptions,
    config: RunConfig,
    problem: Problem,
    state: State,
    solver: Engine,
    /// The result file; `None` on the ranks of an MPI run other than 0.
    writer: Option<ResultWriter>,
    exchange: Rc<dyn Exchange>,
    /// Parts of the decomposed solver (0 for a sequence solver).
    decomposed_parts: usize,
    solver_name: String,
    strategy_used: Strategy,
    certifier: Option<Certifier>,
    certified_steps: usize,
    /// The free-dof solution of the last solve (the initial guess of the next).
    u: Vec<f64>,
    /// The displacement of the last recorded point (all dofs, times its load factor).
    last_u_full: Vec<f64>,
    /// All dofs of the last solution under the unit load (reused from step to step).
    u_full: Vec<f64>,
    /// The threads of the criterion's evaluation (`None`: the calling thread).
    pool: Option<rayon::ThreadPool>,
    totals: Totals,
    /// Steps of an earlier invocation of a resumed run.
    done_steps: Vec<StepRecord>,
    stored_solve_s: f64,
    /// Systems solved (including those of `done_steps`).
    steps: usize,
    /// Steps recorded in the result file (a monotonic solve may record several).
    records: usize,
    peak_force: f64,
    last_force: f64,
    monotonic: Monotonic,
    status: RunStatus,
    progress: Option<ProgressBar>,
    wall: Instant,
}

impl<'a> Simulation<'a> {
    /// Builds the problem, chooses the `auto` strategy, creates the result file (a new
    /// run) and the solver.
    pub(super) fn new(
        setup: Setup,
        options: &'a RunOptions,
        wall: Instant,
    ) -> Result<Self, DriverError> {
        let Setup {
            config,
            mut params,
            solver_name,
            parts,
            writer,
            exchange,
            done_steps,
        } = setup;
        let problem = Problem::build(&config)?;
        if let Some(w) = writer.as_ref().filter(|_| options.resume) {
            check_stored_strength(w.mesh(), &problem, &options.out)?;
        }
        let state = State::new(&problem, parts.is_none());
        let mut meta = run_meta(&problem, options);
        if parts.is_some() {
            meta.extra
                .push(("ranks".into(), exchange.ranks().to_string()));
        }
        let auto_analysis = if params.strategy == Strategy::Auto {
            choose_auto(&state, &mut params, &mut meta.extra).analysis
        } else {
            None
        };
        let writer = match writer {
            Some(w) => Some(w),
            None if exchange.rank() == 0 && !options.resume => Some(ResultWriter::create(
                &options.out,
                &meta,
                &mesh_data(&problem),
                options.checkpoint_every.max(1),
            )?),
            None => None,
        };
        if let Some(dir) = &options.dump_systems {
            start_dump(dir, &problem)?;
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
        let threads = params.threads;
        let certifier = options
            .certify
            .then(|| Certifier::new(&problem, options.certify_load_tol));
        let decomposed = parts.map(|parts| DecomposedSetup {
            parts,
            exchange: exchange.clone(),
        });
        let mut solver = Engine::new(params, decomposed, &problem)?;
        if let Some(a) = auto_analysis {
            solver.reuse_analysis(a);
        }
        let stored_solve_s = done_steps.iter().map(|s| s.solve_time).sum();
        let pool = (threads > 1)
            .then(|| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .ok()
            })
            .flatten();
        let n_dofs = problem.dofmap.n_dofs();
        Ok(Self {
            options,
            u: vec![0.0; problem.dofmap.n_free],
            last_u_full: vec![0.0; n_dofs],
            u_full: vec![0.0; n_dofs],
            pool,
            peak_force: done_steps.iter().fold(0.0f64, |m, s| m.max(s.force)),
            steps: done_steps.len(),
            records: done_steps.len(),
            config,
            problem,
            state,
            solver,
            writer,
            exchange,
            decomposed_parts: parts.unwrap_or(0),
            solver_name,
            strategy_used,
            certifier,
            certified_steps: 0,
            totals: Totals::default(),
            done_steps,
            stored_solve_s,
            last_force: 0.0,
            monotonic: Monotonic::default(),
            status: RunStatus::Running,
            progress: None,
            wall,
        })
    }

    /// Resume: rebuilds the solver state exactly, system 0 first (preconditioner,
    /// recycled space), then the recorded breaks in order. Nothing to do for a new run.
    pub(super) fn replay(&mut self) -> Result<(), DriverError> {
        if self.done_steps.is_empty() {
            return Ok(());
        }
        let done = &self.done_steps;
        let state = &mut self.state;
        let f = self.problem.load(&state.intact);
        let info =
            self.solver
                .solve(state.k.as_ref(), &f, None, &mut self.u, "solving system 0")?;
        self.totals.add(&info, true);
        // The counts are those of the whole file: the stored solves, not the replay's.
        self.totals.iterations = done.iter().map(|s| u64::from(s.iterations)).sum();
        self.totals.solve_s = self.stored_solve_s;
        self.totals.first_iterations = u64::from(done[0].iterations);
        self.totals.max_rel_residual = done.iter().fold(0.0, |m, s| m.max(s.rel_residual));
        let iterative = self.solver.renews_after_rebuild();
        for (k, s) in done.iter().enumerate() {
            let fragments = state.fragments.len();
            if let Err(reason) = state.break_bond(&self.problem, s.broken_bond as usize, k) {
                return Err(DriverError::StoredRun {
                    path: self.options.out.clone(),
                    reason: format!("stored run is inconsistent at step {k}: {reason}"),
                });
            }
            if state.fragments.len() > fragments {
                rebuild_preconditioner(&mut self.solver, state, k)?;
                if iterative && k + 1 < done.len() {
                    // The system after a rebuild re-estimates λ_min and, for SRKS,
                    // harvests the new Ritz vectors: solve it again, as the run did.
                    state.ensure_load(&self.problem);
                    let f = state.load.as_deref().expect("filled above");
                    let context = format!("replaying system {}", k + 1);
                    let k = state.k.as_ref();
                    self.solver.solve(k, f, None, &mut self.u, context)?;
                    state.pending.clear();
                }
            }
        }
        tracing::info!(steps = self.steps, "resumed");
        Ok(())
    }

    /// The loading loop: solves system after system until the run stops (failure, no
    /// breakable bond, force drop) or reaches `loading.max_steps`.
    pub(super) fn load(&mut self) -> Result<(), DriverError> {
        self.progress = self
            .options
            .progress
            .then(|| progress_bar(self.config.loading.max_steps, self.steps));
        while self.steps < self.config.loading.max_steps {
            let start = Instant::now();
            let info = self.solve_system()?;
            let mut u_full = std::mem::take(&mut self.u_full);
            self.problem
                .full_displacement_into(&self.u, 1.0, &mut u_full);
            let unit_force = self.problem.reaction(&u_full, &self.state.intact);
            let t = Instant::now();
            let events = match self.config.loading.algorithm {
                Algorithm::ElasticPrediction => self.elastic_prediction(&u_full),
                Algorithm::Monotonic => self.monotonic(&u_full),
            };
            let timing = StepTiming {
                start,
                criterion_s: t.elapsed().as_secs_f64(),
            };
            let Some(events) = events else {
                self.status = RunStatus::NoBreakableBond;
                break;
            };
            let fragments = self.state.fragments.len();
            let failure = self.record(events, &u_full, unit_force, &info, timing);
            self.u_full = u_full;
            let failure = failure?;
            self.steps += 1;
            if failure.is_none() && self.state.fragments.len() > fragments {
                rebuild_preconditioner(&mut self.solver, &self.state, self.steps - 1)?;
            }
            self.report_progress(&info);
            if let Some(status) = failure {
                self.status = status;
                break;
            }
            if let Some(status) = self.force_drop() {
                self.status = status;
                break;
            }
        }
        if self.status == RunStatus::Running {
            self.status = RunStatus::MaxSteps;
        }
        Ok(())
    }

    /// Solves the current system `K^k u = f^el`, the changes since the last solve given
    /// to the solver; dumps it first with `--dump-systems`.
    fn solve_system(&mut self) -> Result<SolveInfo, DriverError> {
        let steps = self.steps;
        let state = &mut self.state;
        state.ensure_load(&self.problem);
        let f = state.load.as_deref().expect("filled above");
        let change = (steps > 0).then_some(state.pending.as_slice());
        if let (Some(dir), Some(k)) = (&self.options.dump_systems, &state.k) {
            dump_system(dir, steps, k, change, f)?;
        }
        let info = match self.certifier.as_mut() {
            Some(c) => {
                if let Some(k) = &state.k {
                    c.refresh(&self.problem, k);
                }
                let (problem, intact) = (&self.problem, &state.intact);
                let mut accept = |cert: &Certificate<'_>| c.accepts(problem, intact, cert);
                let context = format!("solving system {steps}");
                self.solver.solve_certified(
                    state.k.as_ref(),
                    f,
                    change,
                    &mut self.u,
                    &mut accept,
                    context,
                )
            }
            None => {
                let context = format!("solving system {steps}");
                self.solver
                    .solve(state.k.as_ref(), f, change, &mut self.u, context)
            }
        }?;
        self.certified_steps += usize::from(info.stopped_early);
        state.pending.clear();
        self.totals
            .add(&info, steps == 0 && self.done_steps.is_empty());
        Ok(info)
    }

    /// Elastic prediction (paper 2.2.2, step 2): the intact bond with the smallest
    /// critical load factor breaks at that factor; `None` if no bond can break.
    fn elastic_prediction(&self, u_full: &[f64]) -> Option<Vec<Event>> {
        let (b, lambda) = self
            .problem
            .weakest(u_full, &self.state.intact, self.pool.as_ref())?;
        Some(vec![(lambda, vec![b])])
    }

    /// Monotonic loading (paper 2.2.1): the load level rises by fixed increments (in units
    /// of the first critical factor) past the smallest critical factor, and every bond
    /// whose factor it reaches breaks at once, weakest first. With `equilibrate`, the
    /// level stays until a solve breaks nothing (that equilibrium is recorded too);
    /// without, it rises after every solve. `None` if no bond can break.
    fn monotonic(&mut self, u_full: &[f64]) -> Option<Vec<Event>> {
        let factors = self
            .problem
            .critical_factors(u_full, &self.state.intact, self.pool.as_ref());
        let min = factors.iter().copied().fold(f64::INFINITY, f64::min);
        if !min.is_finite() {
            return None;
        }
        let m = &mut self.monotonic;
        let inc = self.config.loading.increment * *m.first_lambda.get_or_insert(min);
        let mut events = Vec::new();
        if min > m.level {
            if m.level > 0.0 {
                // Equilibrium reached at this load: record it, then increase.
                events.push((m.level, Vec::new()));
            }
            m.level = (min / inc).ceil() * inc;
            if m.level < min {
                m.level += inc;
            }
        }
        let mut broken: Vec<usize> = (0..factors.len())
            .filter(|&b| factors[b] <= m.level)
            .collect();
        broken.sort_by(|&a, &b| factors[a].total_cmp(&factors[b]).then(a.cmp(&b)));
        events.push((m.level, broken));
        if !self.config.loading.equilibrate {
            m.level += inc;
        }
        Some(events)
    }

    /// Records the points of one solve (scaled by their load factors), breaks their
    /// bonds, pinning any fragment cut off, and pushes each step to the result file,
    /// which checkpoints every `checkpoint_every` steps. Returns the failed status if a
    /// break cut the loaded set from the supports (the remaining points are dropped).
    fn record(
        &mut self,
        events: Vec<Event>,
        u_full: &[f64],
        unit_force: f64,
        info: &SolveInfo,
        timing: StepTiming,
    ) -> Result<Option<RunStatus>, DriverError> {
        for (n, (load_factor, broken)) in events.into_iter().enumerate() {
            let force = load_factor * unit_force;
            self.peak_force = self.peak_force.max(force);
            let first = n == 0;
            let mut record = StepRecord {
                broken_bond: broken.first().map_or(u32::MAX, |&b| b as u32),
                load_factor,
                force,
                displacement: load_factor * self.problem.unit_displacement,
                iterations: if n == 0 { info.iterations as u32 } else { 0 },
                solve_time: if n == 0 {
                    info.precond_s + info.setup_s + info.iter_s
                } else {
                    0.0
                },
                rel_residual: info.rel_residual,
                n_broken: broken.len() as u32,
                update_time: if first { info.update_s } else { 0.0 },
                criterion_time: if first { timing.criterion_s } else { 0.0 },
                step_time: 0.0,
            };
            for (last, x) in self.last_u_full.iter_mut().zip(u_full) {
                *last = x * load_factor;
            }
            let mut failure = None;
            for &b in &broken {
                if let Err(status) = self.state.break_bond(&self.problem, b, self.records) {
                    failure = Some(status);
                    break;
                }
            }
            if first {
                record.step_time = timing.start.elapsed().as_secs_f64();
            }
            self.records += 1;
            self.last_force = force;
            let (state, last_u_full) = (&self.state, &self.last_u_full);
            if let Some(w) = self.writer.as_mut() {
                w.push(record, || {
                    final_state(state, last_u_full, &RunStatus::Running)
                })?;
            }
            if failure.is_some() {
                return Ok(failure);
            }
        }
        Ok(None)
    }

    /// The progress bar, or a log line every 50 steps.
    fn report_progress(&self, info: &SolveInfo) {
        if let Some(bar) = &self.progress {
            bar.set_position(self.steps as u64);
            bar.set_message(format!(
                "force {:.4e}  iterations {}  residual {:.1e}",
                self.last_force, info.iterations, info.rel_residual
            ));
        } else if !self.options.quiet && (self.steps.is_multiple_of(50) || self.steps == 1) {
            tracing::info!(
                step = self.steps,
                force = self.last_force,
                iterations = info.iterations,
                rel_residual = info.rel_residual,
                "step"
            );
        }
    }

    /// The force-drop stop (`loading.force_drop`), when the last force fell below it.
    fn force_drop(&self) -> Option<RunStatus> {
        let fraction = self.config.loading.force_drop;
        (fraction > 0.0 && self.last_force < fraction * self.peak_force).then_some(
            RunStatus::ForceDrop {
                force: self.last_force,
                fraction,
                peak: self.peak_force,
            },
        )
    }

    /// The peak resident memory of every rank of an MPI run (MiB; empty for one process).
    fn rank_peaks(&self) -> Vec<f64> {
        let ranks = self.exchange.ranks();
        if ranks == 1 {
            return Vec::new();
        }
        let mut peaks = vec![0.0; ranks];
        peaks[self.exchange.rank()] = peak_rss_mib().unwrap_or(f64::NAN);
        self.exchange.sum(&mut peaks);
        peaks
    }

    /// Every rank's sizes and traffic of a decomposed run, gathered on every rank.
    fn decomposition(&self) -> Option<DecompositionSummary> {
        let st = self.solver.dd_stats()?;
        let (rank, ranks) = (self.exchange.rank(), self.exchange.ranks());
        let total = |v: &[usize]| v.iter().sum::<usize>() as f64;
        let mine = [
            total(&st.interior_dofs),
            total(&st.factor_entries),
            total(&st.neumann_entries),
            st.traffic.messages as f64,
            st.traffic.bytes as f64,
        ];
        let mut all = vec![0.0; ranks * mine.len()];
        all[rank * mine.len()..(rank + 1) * mine.len()].copy_from_slice(&mine);
        self.exchange.sum(&mut all);
        let column =
            |c: usize| -> Vec<u64> { all.chunks(mine.len()).map(|r| r[c] as u64).collect() };
        Some(DecompositionSummary {
            parts: self.decomposed_parts,
            interface: st.interface,
            interface_products: st.applications,
            rank_interior_dofs: column(0),
            rank_factor_entries: column(1),
            rank_neumann_entries: column(2),
            rank_messages: column(3),
            rank_bytes: column(4),
        })
    }

    /// Writes the final result file and summarises the run.
    pub(super) fn finish(self) -> Result<RunSummary, DriverError> {
        if let Some(bar) = &self.progress {
            bar.finish_and_clear();
        }
        let finals = final_state(&self.state, &self.last_u_full, &self.status);
        let rank_peak_rss_mib = self.rank_peaks();
        let decomposition = self.decomposition();
        if let Some(w) = self.writer {
            w.finish(&finals)?;
        }
        let (steps, status) = (self.steps, &self.status);
        tracing::info!(steps, %status, "run finished");
        let totals = &self.totals;
        Ok(RunSummary {
            problem: self.config.problem.name.clone(),
            solver: self.solver_name,
            strategy: self.strategy_used.name().into(),
            algorithm: algorithm_name(self.config.loading.algorithm).into(),
            steps,
            broken_bonds: self.state.intact.iter().filter(|&&i| !i).count(),
            failed: self.status.is_failure(),
            status: self.status,
            total_iterations: totals.iterations,
            first_system_iterations: totals.first_iterations,
            ritz_vectors: totals.recycled,
            fragments: self.state.fragments.len(),
            wall_s: self.stored_solve_s + self.wall.elapsed().as_secs_f64(),
            solve_s: totals.solve_s,
            precond_s: totals.precond_s,
            setup_s: totals.setup_s,
            peak_force: self.peak_force,
            max_rel_residual: totals.max_rel_residual,
            certified_steps: self.certified_steps,
            precond_nnz: totals.precond_nnz,
            nnz_k: self.problem.stiffness_nnz(),
            peak_rss_mib: peak_rss_mib(),
            peak_vm_mib: peak_vm_mib(),
            ranks: self.exchange.ranks(),
            rank_peak_rss_mib,
            decomposition,
            out: self.options.out.display().to_string(),
        })
    }
}

/// The `auto` strategy: decides from the symbolic analysis of `K^0`, sets it in
/// `params` and records the choice and its reason in the run's metadata `extra`. The
/// decision's analysis is for the factorisation.
fn choose_auto(state: &State, params: &mut Params, extra: &mut Vec<(String, String)>) -> Decision {
    let k = state
        .k
        .as_ref()
        .expect("auto runs a sequence solver, which keeps K");
    let decision = krylov_recycle::auto::decide(k, params);
    let chosen = decision.strategy;
    tracing::info!(strategy = chosen.name(), reason = %decision.reason, "auto strategy");
    params.strategy = chosen;
    if chosen == Strategy::DirectUpdate {
        // The analysis already picked the ordering: do not redo both.
        params.ordering = decision.ordering;
    }
    extra.push(("auto_strategy".into(), chosen.name().into()));
    extra.push(("auto_reason".into(), decision.reason.clone()));
    decision
}

/// After a fragment is pinned at `step`: an IC factor of `K⁰` cannot follow springs on
/// so many diagonal entries (the smooth modes of `K⁰` on the fragment become stiff), so
/// the preconditioner is rebuilt from the pinned matrix, and SRKS harvests new Ritz
/// vectors from the next solve. Called at the same point of the sequence by a run and by
/// its resumption, which also solves that next system again, so both build the same
/// factor and the same recycled space.
fn rebuild_preconditioner(
    solver: &mut Engine,
    state: &State,
    step: usize,
) -> Result<(), DriverError> {
    let context = format!("rebuilding the preconditioner after the fragment of step {step}");
    solver.rebuild_preconditioner(state.k.as_ref(), context)?;
    tracing::debug!(step, "preconditioner rebuilt after a fragment");
    Ok(())
}

/// The progress bar of a terminal run, at `steps` of `max_steps`.
fn progress_bar(max_steps: usize, steps: usize) -> ProgressBar {
    let bar = ProgressBar::new(max_steps as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} steps  {msg}  ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_position(steps as u64);
    bar
}

/// The summary of a resumed run that had already ended, from its result file alone.
fn finished_summary(
    config: &RunConfig,
    options: &RunOptions,
    resumed: &ResumeState,
    status: RunStatus,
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
        failed: status.is_failure(),
        status,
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
        peak_vm_mib: None,
        ranks: 1,
        rank_peak_rss_mib: Vec::new(),
        decomposition: None,
        out: options.out.display().to_string(),
    }
}

/// Runs `config` with `options`: the phases above in order.
pub(super) fn run(
    config: &RunConfig,
    options: &RunOptions,
    exchange: Rc<dyn Exchange>,
) -> Result<RunSummary, DriverError> {
    let wall = Instant::now();
    let setup = match Setup::resolve(config, options, exchange)? {
        Start::Ready(setup) => *setup,
        Start::Finished(summary) => return Ok(*summary),
    };
    let mut simulation = Simulation::new(setup, options, wall)?;
    simulation.replay()?;
    simulation.load()?;
    simulation.finish()
}

/// When a step's solve started and how long its criterion took (see [`StepRecord`]).
#[derive(Debug, Clone, Copy)]
struct StepTiming {
    start: Instant,
    criterion_s: f64,
}
