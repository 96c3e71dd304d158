//! `cargo xtask reproduce [--quick] [--full STEPS] [--only STEPS] [--jobs N] [--fresh]`: the
//! paper's tables and figures, regenerated one step at a time into `docs/results.md` and
//! `docs/figures/*.png`.
//!
//! Every number comes from one invocation of the release `crack` binary, run from the
//! workspace root with relative paths, and the exact command stands beside the number it
//! produced. The one-line JSON that `crack run --json` and `crack mesh --json` print is
//! read with [`crate::bench::parse_row`] and [`crate::json::json_num`]; the figures are drawn by
//! `crack plot` and copied into `docs/figures/` under names that say which figure of the
//! paper they stand for, except the δ sweeps of Figs 8 and 10, which `crack plot-sweep`
//! draws from the numbers of the sweep's table straight into `docs/figures/`. Result files
//! go to `results/reproduce/` (`results/reproduce-quick/` with `--quick`), which git
//! ignores.
//!
//! Steps (`--only` takes a comma-separated subset and remakes those sections of
//! `docs/results.md`, keeping the others, each of which says what made it):
//!
//! | step | paper | what runs |
//! |---|---|---|
//! | `table1` | Table 1 | `crack mesh` of P0, PA, PB at the paper's sizes |
//! | `table2` | Table 2, Fig 6 | PCG on P0 for eight IC(ξ) thresholds |
//! | `p0` | Figs 6–7, §3.2–3.3 | the six solvers on P0 |
//! | `fig2-3` | Figs 2–3 | elastic prediction vs monotonic loading (fine and coarse) |
//! | `pa` | Table 3, Figs 8–9 | PCG, SRKS-explicit for a δ sweep, direct-update on PA |
//! | `pb` | Table 4, Fig 10 | the same on PB, first 100 systems |
//! | `timing` | Tables 3–4 (times) | PCG and SRKS-explicit alone on the first systems of PA, PB |
//! | `cracks` | Figs 4–5 | P0, PA, PB run to failure for their crack pictures |
//! | `pb-failure` | §2.3.3, §4.2, Fig 5 | PB to failure with `direct-update` on two threads, in pieces ([`failure`]) |
//!
//! `--quick` shrinks every run (sizes in [`Sizes`]) so the whole reproduction takes
//! minutes on two cores; without it the runs have the paper's sizes and take hours.
//! `--quick --full STEPS` runs the listed steps at the paper's sizes and the others
//! quick (e.g. `--full table2,p0,fig2-3`: P0 to failure takes minutes, PA and PB hours).
//! `--full STEPS` alone runs just the listed steps, at the paper's sizes:
//! `cargo xtask reproduce --full pb-failure` makes PB to failure (hours), and the same
//! command issued again after a stop continues that run from its last checkpoint.
//!
//! Each finished run keeps its summary beside its result file ([`crate::run_cache`]), and a
//! later reproduction with the same code reuses it, so a stopped reproduction resumes
//! where it stopped and a report can be rebuilt without rerunning. A run killed part-way
//! (PA at full size takes hours) is continued from its last checkpoint, with the same
//! broken bonds as an uninterrupted run (the iterative solvers' numbers bit for bit;
//! `direct-update`'s forces to rounding, about 1e-10 relative on PB at 8³, since a resumed
//! run does not reach its factor by the same updates). `--fresh` repeats every run.
//!
//! `--jobs N` first lets every step name its runs without running anything, then runs the
//! missing ones N at a time (one core each), then writes the report from their summaries.
//! No command depends on the outcome of another (ξ after Table 2 is fixed, not the
//! sweep's fastest), so the planned runs are exactly those the report needs. Runs that
//! share a machine share its memory bandwidth and last-level cache, which slows the
//! solvers unevenly (PCG by more than SRKS-explicit on P0). So
//! `--jobs 2` is for iteration counts and crack paths, which it does not change; times to
//! be compared come from `--jobs 1` (each section says how its runs went).
//!
//! The paper's numbers that the report sets beside ours are in `data/paper.toml`
//! ([`crate::paper`]). Each step gathers its runs in [`steps`] and hands them to one
//! function of [`sections`], which writes its section and runs nothing.
//!
//! # References
//! S. Gavoille, A. Delaplace, C. Rey, "Application of a recycling Krylov subspace strategy
//! for discrete element method applied to brittle crack problems", European Journal of
//! Computational Mechanics 18 (2009) 647–667, doi:10.3166/EJCM.18.647-667.
//!
//! # Commentary
//! A failed `crack` invocation does not stop the reproduction: its row says `failed` with
//! the last line of the error, and the other steps still run, so one broken solver costs
//! one row rather than the whole file.

use std::cell::{Cell, RefCell};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use crate::bench::{Row, parse_row};
use crate::json::json_num;
use crate::paper::{Best, Matrix, Paper};
use crate::run_cache::{Planned, RunCache, execute, run_all};
use crate::{root, stdout_of};

mod failure;
mod sections;
mod steps;

use sections::Machine;

const STEPS: [&str; 9] = [
    "table1",
    "table2",
    "p0",
    "fig2-3",
    "pa",
    "pb",
    "timing",
    "cracks",
    failure::STEP,
];

/// IC(ξ) thresholds of the Table 2 sweep (our ξ: MATLAB `ichol` 'ict' drop tolerance).
/// (1e-1 is left out: on the scaled matrix it needs a shift and 525 000 iterations on P0,
/// 7 minutes, for a point far from the optimum.)
const XI_SWEEP: [&str; 8] = [
    "3e-2", "1e-2", "3e-3", "1e-3", "3e-4", "1e-4", "3e-5", "1e-5",
];

/// ξ of every iterative run after Table 2: the library's default, whose factor on P0 has
/// nnz(L)/nnz(K) = 0.93, where the paper puts its optimum (0.90). Fixed rather than taken
/// from the fastest run of the sweep, whose rank among near-equal times is noise, so that
/// what runs does not depend on earlier timings.
const XI: &str = "1e-3";
/// SRKS as the paper writes it (Algorithm 3): keep every converged Ritz vector, `C` in
/// `f64` (`crack run` defaults to `--ritz paying --projector f32`).
const PAPER_RITZ: [&str; 4] = ["--ritz", "converged", "--projector", "f64"];

/// Ritz selection thresholds δ of the Figs 8 and 10 sweeps.
const DELTA_SWEEP: [&str; 7] = ["1e-4", "1e-5", "1e-6", "1e-7", "1e-8", "1e-10", "1e-12"];

/// δ of the fastest run of full-size PA's sweep over its first 40 systems, which full mode
/// also runs over the comparison's systems. Fixed rather than taken from the sweep, so
/// that what runs does not depend on earlier timings.
const PA_SWEEP_FASTEST: &str = "1e-8";

/// Monotonic increments of Figs 2–3, in units of the first critical load factor.
const FINE_INCREMENT: &str = "0.02";
const COARSE_INCREMENT: &str = "0.5";

/// The notched double-cantilever specimen of Figs 2–3.
const NOTCHED: &str = "data/configs/notched.toml";

/// Problem sizes and step limits of one mode.
struct Sizes {
    /// Extra `crack run` arguments of the solver comparisons on P0, PA, PB.
    p0: &'static [&'static str],
    pa: &'static [&'static str],
    pb: &'static [&'static str],
    /// Extra arguments of the δ sweeps of PA and PB when they run on other systems than
    /// the comparison (`None`: the sweep runs the comparison's systems), and their δs.
    sweep: [Option<&'static [&'static str]>; 2],
    deltas: &'static [&'static str],
    /// Extra arguments of the Figs 2–3 runs on the notched specimen.
    notched: &'static [&'static str],
    /// Extra arguments of the timing runs of PA and PB (their first systems).
    timing: [&'static [&'static str]; 2],
    /// Extra arguments and solver of the crack-picture runs (to failure).
    crack_p0: (&'static [&'static str], &'static str),
    crack_pa: (&'static [&'static str], &'static str),
    crack_pb: (&'static [&'static str], &'static str),
    /// Extra arguments of PB to failure, and its checkpoint interval (systems).
    pb_failure: (&'static [&'static str], &'static str),
}

/// The reduced PA and PB of quick mode.
const REDUCED_PA: &[&str] = &["--cells", "200,25", "--max-steps", "40"];
const REDUCED_PB: &[&str] = &["--cells", "12,12,12", "--max-steps", "20"];

const QUICK: Sizes = Sizes {
    p0: &["--cells", "32,32", "--max-steps", "60"],
    pa: REDUCED_PA,
    pb: REDUCED_PB,
    sweep: [None, None],
    deltas: &DELTA_SWEEP,
    notched: &["--cells", "40,20"],
    timing: [REDUCED_PA, REDUCED_PB],
    crack_p0: (&["--cells", "32,32"], "direct-update"),
    crack_pa: (&["--cells", "200,25"], "direct-update"),
    crack_pb: (
        &["--cells", "12,12,12", "--max-steps", "1500"],
        "direct-update",
    ),
    pb_failure: (&["--cells", "10,10,10", "--max-steps", "5000"], "50"),
};

const FULL: Sizes = Sizes {
    p0: &[],
    // The paper's PA run is 250 systems long. Ours fails at system 362, after a fragment is
    // pinned at 276, an event the paper's run does not have; its whole run is the crack
    // picture's. The first 250 systems take about an hour per solver alone.
    pa: &["--max-steps", "250"],
    pb: &["--max-steps", "100"],
    // So one PA run per δ takes about an hour; PA's sweep runs at the paper's size over the
    // first 40 systems, 5–8 min per δ alone. One PB-100 run per δ takes 10–15 min, so its
    // sweep runs the comparison's 100 systems. The comparison uses the paper's best δ.
    sweep: [Some(&["--max-steps", "40"]), None],
    deltas: &DELTA_SWEEP,
    notched: &[],
    // A quarter-hour per solver at most: the time ratio of two runs alone, which the
    // pooled full-size runs of `pa` and `pb` cannot give.
    timing: [&["--max-steps", "40"], &["--max-steps", "20"]],
    crack_p0: (&[], "direct-update"),
    crack_pa: (&[], "direct-update"),
    // PB to failure is some 14 000 systems of 384 000 dofs. The updated factor (867 M
    // entries, built in 200 s) takes 1.5 s per system, SRKS-explicit 6 s: the first
    // 1 500 systems take about 40 min.
    crack_pb: (&["--max-steps", "1500"], "direct-update"),
    // To failure: some 14 000 systems, about 1.5 s each, so a checkpoint every 200 systems
    // (5 min) bounds what a stopped piece loses; the step limit is only a backstop, far
    // beyond the failure.
    pb_failure: (&["--max-steps", "60000"], "200"),
};

/// PA or PB, the two problems of the paper's Tables 3 and 4.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Large {
    Pa,
    Pb,
}

impl Large {
    /// The name `crack run --problem` takes.
    fn name(self) -> &'static str {
        match self {
            Large::Pa => "pa",
            Large::Pb => "pb",
        }
    }

    fn upper(self) -> String {
        self.name().to_uppercase()
    }

    /// The paper's table of best results.
    fn table(self) -> &'static str {
        match self {
            Large::Pa => "Table 3",
            Large::Pb => "Table 4",
        }
    }

    /// The paper's table and figures that the problem's section stands for.
    fn paper_items(self) -> &'static str {
        match self {
            Large::Pa => "Table 3, Figs 8–9",
            Large::Pb => "Table 4, Fig 10",
        }
    }

    /// The paper's figure of the δ sweep.
    fn sweep_figure(self) -> u32 {
        match self {
            Large::Pa => 8,
            Large::Pb => 10,
        }
    }

    /// The paper's figure of the iterations per system.
    fn iterations_figure_short(self) -> &'static str {
        match self {
            Large::Pa => "Fig 9",
            Large::Pb => "Fig 10",
        }
    }

    /// [`Large::iterations_figure_short`] as a caption says it (Fig 10 has the sweep too).
    fn iterations_figure(self) -> &'static str {
        match self {
            Large::Pa => "Fig 9",
            Large::Pb => "Fig 10 (per system)",
        }
    }

    /// The paper's best results on this problem.
    fn best(self, paper: &Paper) -> &Best {
        match self {
            Large::Pa => &paper.table3,
            Large::Pb => &paper.table4,
        }
    }

    /// The paper's lattice of this problem.
    fn lattice(self, paper: &Paper) -> &[u64] {
        match self {
            Large::Pa => &paper.lattice.pa,
            Large::Pb => &paper.lattice.pb,
        }
    }

    /// The paper's Table 1 row of this problem.
    fn matrix(self, paper: &Paper) -> &Matrix {
        match self {
            Large::Pa => &paper.table1.pa,
            Large::Pb => &paper.table1.pb,
        }
    }

    fn index(self) -> usize {
        usize::from(self == Large::Pb)
    }

    /// Extra arguments of the solver comparison.
    fn comparison(self, sizes: &Sizes) -> &'static [&'static str] {
        match self {
            Large::Pa => sizes.pa,
            Large::Pb => sizes.pb,
        }
    }

    /// Extra arguments of the δ sweep when it runs on other systems than the comparison.
    fn sweep(self, sizes: &Sizes) -> Option<&'static [&'static str]> {
        sizes.sweep[self.index()]
    }

    /// Extra arguments of the timing runs.
    fn timing(self, sizes: &Sizes) -> &'static [&'static str] {
        sizes.timing[self.index()]
    }
}

/// One `crack` invocation: the command as shown, its JSON line, or why it failed.
#[derive(Debug)]
struct Invocation {
    cmd: String,
    json: String,
    error: Option<String>,
}

impl Invocation {
    /// The invocation of `cmd` that printed `outcome`'s JSON line or failed with it.
    fn new(cmd: String, outcome: Result<String, String>) -> Self {
        match outcome {
            Ok(json) => Invocation {
                cmd,
                json,
                error: None,
            },
            Err(e) => Invocation {
                cmd,
                json: String::new(),
                error: Some(e),
            },
        }
    }

    /// [`Invocation::new`], saying on stderr when the run failed.
    fn reported(cmd: String, outcome: Result<String, String>) -> Self {
        if let Err(e) = &outcome {
            eprintln!("xtask:   FAILED: {e}");
        }
        Self::new(cmd, outcome)
    }

    /// The parsed summary; a failed run gets a row whose status is the error.
    fn row(&self, label: &str) -> Row {
        let mut row = parse_row(label, &self.json);
        if let Some(e) = &self.error {
            row.status = format!("failed: {e}");
        }
        row
    }

    fn num(&self, key: &str) -> f64 {
        json_num(&self.json, key)
    }
}

/// A finished `crack run`: its summary row, the whole JSON and the result file.
#[derive(Debug)]
struct RunResult {
    row: Row,
    inv: Invocation,
    h5: String,
}

impl RunResult {
    fn ok(&self) -> bool {
        self.inv.error.is_none()
    }
}

/// One reproduction: the `crack` binary, the paper's numbers, and what its runs did.
struct Repro {
    crack: PathBuf,
    paper: Paper,
    /// Mode of the step being run (set before each step).
    quick: Cell<bool>,
    /// Kept summaries of earlier runs, and why they may not be used.
    cache: RunCache,
    cache_note: String,
    /// `Some` during the planning pass of `--jobs N`: the runs still to do.
    plan: RefCell<Option<Vec<Planned>>>,
    /// Outcomes of the runs the pool did, by result file, until the report takes them.
    done: RefCell<HashMap<String, Result<String, String>>>,
    stats: RefCell<Stats>,
    /// Runs at a time in the pool (`--jobs`).
    jobs: usize,
}

/// What the report says about where its runs came from.
#[derive(Default)]
struct Stats {
    /// Runs done by this invocation (in the pool or one at a time).
    ran: usize,
    /// Runs whose kept summary was reused.
    reused: usize,
    /// Sum of the wall times of all successful runs, reused ones included.
    wall_s: f64,
    /// Most runs that were going at once when one of these ran.
    jobs: usize,
    /// Runs continued from a checkpoint after a kill (their `wall_s` is reconstructed).
    resumed: usize,
}

/// The options of `cargo xtask reproduce`.
#[derive(Debug, Default)]
struct Options {
    quick: bool,
    fresh: bool,
    jobs: usize,
    /// `--only`: the steps to remake (all when `None`).
    only: Option<Vec<String>>,
    /// `--full`: the steps that run at full size in quick mode.
    full: Vec<String>,
}

impl Options {
    fn parse(args: &[String]) -> Result<Options, String> {
        let mut o = Options {
            jobs: 1,
            ..Options::default()
        };
        let mut it = args.iter();
        while let Some(a) = it.next() {
            match a.as_str() {
                "--quick" => o.quick = true,
                "--fresh" => o.fresh = true,
                "--jobs" => {
                    let v = it.next().ok_or("--jobs needs a value")?;
                    o.jobs = v
                        .parse()
                        .ok()
                        .filter(|&n| n >= 1)
                        .ok_or(format!("--jobs: `{v}` is not a whole number ≥ 1"))?;
                }
                flag @ ("--only" | "--full") => {
                    let v = it.next().ok_or(format!("{flag} needs a value"))?;
                    let steps: Vec<String> = v.split(',').map(String::from).collect();
                    if let Some(bad) = steps.iter().find(|s| !STEPS.contains(&s.as_str())) {
                        return Err(format!(
                            "{flag}: unknown step `{bad}` ({})",
                            STEPS.join(", ")
                        ));
                    }
                    if flag == "--only" {
                        o.only = Some(steps);
                    } else {
                        o.full = steps;
                    }
                }
                other => return Err(format!("reproduce: unknown option {other}")),
            }
        }
        Ok(o)
    }

    /// The steps to run, in report order, each with whether it runs quick.
    /// Without `--quick`, `--full STEPS` (and no `--only`) runs just those steps.
    fn steps(&self) -> Vec<(&'static str, bool)> {
        let full_only = (!self.quick && !self.full.is_empty()).then_some(&self.full);
        let only = self.only.as_ref().or(full_only);
        STEPS
            .iter()
            .filter(|step| only.is_none_or(|o| o.iter().any(|s| s == *step)))
            .map(|&step| (step, self.quick && !self.full.iter().any(|s| s == step)))
            .collect()
    }
}

/// Parses the options, builds `crack`, runs the selected steps and writes the report.
pub(crate) fn reproduce(args: &[String]) -> Result<(), String> {
    let opts = Options::parse(args)?;
    let command = format!("cargo xtask reproduce {}", args.join(" "))
        .trim_end()
        .to_string();
    let start = Instant::now();
    let paper = Paper::load()?;
    let (cache, cache_note) = RunCache::new(opts.fresh);
    let r = Repro {
        crack: crate::build_crack()?,
        paper,
        quick: Cell::new(opts.quick),
        cache,
        cache_note,
        plan: RefCell::new(None),
        done: Default::default(),
        stats: Default::default(),
        jobs: opts.jobs,
    };
    for dir in [
        "results/reproduce-quick",
        "results/reproduce",
        "docs/figures",
    ] {
        let d = root().join(dir);
        std::fs::create_dir_all(&d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    if !r.cache_note.is_empty() {
        eprintln!("xtask: {}", r.cache_note);
    }
    let steps = opts.steps();
    if r.jobs > 1 {
        r.run_pool(&steps);
    }
    let path = root().join("docs/results.md");
    let mut sections = parse_sections(&std::fs::read_to_string(&path).unwrap_or_default());
    r.make_sections(&steps, &command, &mut sections);
    let report = r.report(&sections);
    std::fs::write(&path, &report).map_err(|e| format!("{}: {e}", path.display()))?;
    eprintln!(
        "xtask: wrote {} and docs/figures/ in {:.1} min",
        path.display(),
        start.elapsed().as_secs_f64() / 60.0
    );
    Ok(())
}

impl Repro {
    /// Planning pass of `--jobs N`: every step issues its commands, nothing runs, and the
    /// runs without a kept summary are collected; the pool then does them `jobs` at a
    /// time, so that the report pass finds them all done.
    fn run_pool(&self, steps: &[(&str, bool)]) {
        *self.plan.borrow_mut() = Some(Vec::new());
        for &(step, step_quick) in steps {
            self.quick.set(step_quick);
            let _ = self.step(step);
        }
        let planned = self.plan.borrow_mut().take().unwrap_or_default();
        eprintln!(
            "xtask: {} runs to do, {} at a time",
            planned.len(),
            self.jobs
        );
        let outcomes = run_all(&self.crack, &self.cache, &planned, self.jobs);
        self.done.borrow_mut().extend(outcomes);
    }

    /// Runs `steps` and puts their sections into `sections` (replacing earlier ones), in
    /// report order, each with the line that says what made it.
    fn make_sections(&self, steps: &[(&str, bool)], command: &str, sections: &mut Vec<Section>) {
        let rev = git_revision();
        for &(step, step_quick) in steps {
            self.quick.set(step_quick);
            eprintln!(
                "xtask: === {step} ({}) ===",
                if step_quick { "quick" } else { "full" }
            );
            *self.stats.borrow_mut() = Stats::default();
            let t = Instant::now();
            let text = self.step(step);
            let made = self.provenance(command, &rev, step_quick, t.elapsed().as_secs_f64());
            let text = match text.split_once("\n\n") {
                Some((title, rest)) => format!("{title}\n\n{made}\n\n{rest}"),
                None => format!("{text}\n{made}\n"),
            };
            sections.retain(|sec| sec.name != step);
            sections.push(Section {
                name: step.to_string(),
                quick: step_quick,
                text,
            });
        }
        sections.sort_by_key(|sec| STEPS.iter().position(|s| *s == sec.name));
    }

    /// The whole of `docs/results.md`: the header, then each section behind its marker.
    fn report(&self, sections: &[Section]) -> String {
        let mut report = sections::header(&self.paper, &Machine::probe(), sections);
        for sec in sections {
            let _ = writeln!(
                report,
                "{SECTION_MARK}{} {} -->\n{}",
                sec.name,
                if sec.quick { "quick" } else { "full" },
                sec.text.trim_end()
            );
            report.push('\n');
        }
        report
    }
}

impl Machine {
    /// This machine's CPU, core count and memory, and the `crack` binary's version.
    fn probe() -> Machine {
        let sh = |prog: &str, args: &[&str]| stdout_of(prog, args).unwrap_or_else(|| "?".into());
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split(':').nth(1))
                    .map(|m| m.trim().to_string())
            })
            .unwrap_or_else(|| "unknown CPU".into());
        let mem_gib = std::fs::read_to_string("/proc/meminfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("MemTotal"))
                    .and_then(|l| l.split_whitespace().nth(1))
                    .and_then(|kb| kb.parse::<f64>().ok())
            })
            .map_or("?".into(), |kb| format!("{:.1}", kb / 1024.0 / 1024.0));
        Machine {
            cpu,
            nproc: sh("nproc", &[]),
            mem_gib,
            crack: sh("target/release/crack", &["--version"]),
        }
    }
}

/// Opens each step's section of `docs/results.md`: `<!-- step: NAME quick|full -->`.
const SECTION_MARK: &str = "<!-- step: ";

/// One step's part of `docs/results.md`.
#[derive(Debug, PartialEq)]
struct Section {
    name: String,
    quick: bool,
    /// From its `## ` title to the next section, without the marker.
    text: String,
}

/// The sections of an earlier `docs/results.md`, so that `--only` replaces its own and
/// keeps the others (a file without markers has none to keep).
fn parse_sections(report: &str) -> Vec<Section> {
    report
        .split(SECTION_MARK)
        .skip(1)
        .filter_map(|part| {
            let (mark, text) = part.split_once(" -->\n")?;
            let (name, mode) = mark.split_once(' ')?;
            STEPS.contains(&name).then(|| Section {
                name: name.to_string(),
                quick: mode == "quick",
                text: text.trim_end().to_string() + "\n",
            })
        })
        .collect()
}

/// `git rev-parse --short HEAD`, marked when the code (not this command's output) has
/// uncommitted changes.
fn git_revision() -> String {
    let git = |args: &[&str]| stdout_of("git", args).unwrap_or_else(|| "?".into());
    let status = git(&[
        "status",
        "--porcelain",
        "--",
        ".",
        ":!docs/results.md",
        ":!docs/figures",
    ]);
    let rev = git(&["rev-parse", "--short", "HEAD"]);
    if status.is_empty() {
        rev
    } else {
        format!("{rev} with uncommitted changes")
    }
}

impl Repro {
    /// Problem sizes of the step being run.
    fn sizes(&self) -> &'static Sizes {
        if self.quick.get() { &QUICK } else { &FULL }
    }

    /// Result files of the step being run, relative to the root.
    fn out(&self) -> &'static str {
        if self.quick.get() {
            "results/reproduce-quick"
        } else {
            "results/reproduce"
        }
    }

    /// Runs `crack ARGS` from the root; the command is printed before it runs. In the
    /// planning pass nothing runs and the invocation fails as `planned`.
    fn crack(&self, args: &[String]) -> Invocation {
        let cmd = command_line(args);
        if self.plan.borrow().is_some() {
            return planned(cmd);
        }
        eprintln!("$ {cmd}");
        Invocation::reported(cmd, execute(&self.crack, args))
    }

    /// `crack run PROBLEM --solver S EXTRA --json --out OUT/SUB/NAME.h5`.
    fn run(
        &self,
        problem: &[&str],
        solver: &str,
        extra: &[&str],
        sub: &str,
        name: &str,
    ) -> RunResult {
        let dir = format!("{}/{sub}", self.out());
        let _ = std::fs::create_dir_all(root().join(&dir));
        let h5 = format!("{dir}/{name}.h5");
        let mut args: Vec<String> = vec!["run".into()];
        args.extend(problem.iter().map(|s| s.to_string()));
        args.extend(["--solver".into(), solver.into()]);
        if !solver.starts_with("direct") && !extra.contains(&"--xi") {
            args.extend(["--xi".into(), XI.into()]);
        }
        if solver.starts_with("srks") && !extra.contains(&"--ritz") {
            // The paper's Algorithm 3: every converged Ritz vector, C in f64.
            args.extend(PAPER_RITZ.iter().map(|s| s.to_string()));
        }
        args.extend(extra.iter().map(|s| s.to_string()));
        args.extend(["--json".into(), "--out".into(), h5.clone()]);
        let cmd = command_line(&args);
        let ran = self.done.borrow_mut().remove(&h5);
        let inv = if let Some(outcome) = ran {
            eprintln!("$ {cmd}  (ran in this invocation's pool)");
            let mut st = self.stats.borrow_mut();
            st.ran += 1;
            st.jobs = st.jobs.max(self.jobs);
            Invocation::new(cmd, outcome)
        } else if let Some((json, jobs)) = self.cache.lookup(&h5, &cmd) {
            if self.plan.borrow().is_none() {
                eprintln!("$ {cmd}  (reused: {h5}.run)");
                let mut st = self.stats.borrow_mut();
                st.reused += 1;
                st.jobs = st.jobs.max(jobs);
            }
            Invocation::new(cmd, Ok(json))
        } else if let Some(plan) = self.plan.borrow_mut().as_mut() {
            plan.push(Planned {
                cmd: cmd.clone(),
                args,
                h5: h5.clone(),
            });
            let inv = planned(cmd);
            return RunResult {
                row: inv.row(solver),
                inv,
                h5,
            };
        } else {
            eprintln!("$ {cmd}");
            let outcome = self.cache.run(&self.crack, &h5, &cmd, &args, 1);
            let inv = Invocation::reported(cmd, outcome);
            let mut st = self.stats.borrow_mut();
            st.ran += 1;
            st.jobs = st.jobs.max(1);
            inv
        };
        if inv.error.is_none() {
            let mut st = self.stats.borrow_mut();
            st.wall_s += json_num(&inv.json, "wall_s");
            st.resumed += usize::from(inv.json.contains("\"resumed\":true"));
        }
        let row = inv.row(solver);
        if inv.error.is_none() {
            eprintln!(
                "xtask:   {} systems, {} iterations ({} first), {} recycled, {:.2} s, {}",
                row.steps,
                row.total_iterations,
                row.first_system_iterations,
                row.ritz_vectors,
                row.wall_s,
                row.status
            );
        }
        RunResult { row, inv, h5 }
    }

    /// `crack plot --in FILES --out DIR`, then copies `(drawn, kept)` PNGs into
    /// `docs/figures/`. Returns the plot command and the kept names, or why it failed.
    fn plot(&self, files: &[&str], dir: &str, keep: &[(&str, &str)]) -> Result<String, String> {
        if files.is_empty() {
            return Err("no result file to plot".into());
        }
        let out = format!("{}/plots/{dir}", self.out());
        let mut args: Vec<String> = vec!["plot".into(), "--in".into()];
        args.extend(files.iter().map(|s| s.to_string()));
        args.extend(["--out".into(), out.clone()]);
        let inv = self.crack(&args);
        if let Some(e) = inv.error {
            return Err(format!("`{}` failed: {e}", inv.cmd));
        }
        for (drawn, kept) in keep {
            let from = root().join(&out).join(drawn);
            let to = root().join("docs/figures").join(kept);
            std::fs::copy(&from, &to)
                .map_err(|e| format!("{} -> {}: {e}", from.display(), to.display()))?;
            eprintln!("xtask:   docs/figures/{kept}");
        }
        Ok(inv.cmd)
    }

    /// The line under a section's title: what made it, from which code, when.
    fn provenance(&self, command: &str, rev: &str, quick: bool, seconds: f64) -> String {
        let st = self.stats.borrow();
        let date = stdout_of("date", &["-u", "+%Y-%m-%d %H:%M UTC"]).unwrap_or_else(|| "?".into());
        let runs = if st.ran + st.reused == 0 {
            String::new()
        } else {
            format!(
                "; {} `crack run`s done by this command and {} reused from an earlier one with \
                 the same code (`NAME.h5.run` beside each result file holds its summary and \
                 original times), {:.1} min of runs in all, {}",
                st.ran,
                st.reused,
                st.wall_s / 60.0,
                if st.jobs > 1 {
                    format!(
                        "up to {} at a time, one core each: each run shared the memory \
                         bandwidth and last-level cache with another, which slowed solvers \
                         unevenly (on P0 PCG ×1.8, SRKS-explicit ×1.4), so the times of this \
                         section are not timing-grade; iteration counts are unaffected",
                        st.jobs
                    )
                } else {
                    "one at a time".into()
                }
            )
        };
        let runs = if st.resumed > 0 {
            format!(
                "{runs}; {} of them killed part-way and continued from a checkpoint \
                 (`crack run --resume`, the same broken bonds), whose wall time is the per-step solve times \
                 plus the last invocation's set-up",
                st.resumed
            )
        } else {
            runs
        };
        format!(
            "*Made by `{command}` at git {rev} on {date}, {} mode, in {seconds:.0} s{runs}.*",
            if quick { "quick" } else { "full" }
        )
    }
}

/// `crack ARGS` as shown in the report, each word quoted as the shell needs it.
pub(crate) fn command_line(args: &[String]) -> String {
    let words: Vec<String> = args.iter().map(|a| shell_word(a)).collect();
    format!("crack {}", words.join(" "))
}

/// The stand-in result of a command during the planning pass.
fn planned(cmd: String) -> Invocation {
    Invocation::new(cmd, Err("planned".into()))
}

/// `arg` as a shell reads it back: quoted when it holds a space or a shell character.
fn shell_word(arg: &str) -> String {
    if arg.is_empty()
        || arg.contains(|c: char| c.is_whitespace() || "'\"$`\\;&|()<>*?!#~".contains(c))
    {
        format!("'{}'", arg.replace('\'', r"'\''"))
    } else {
        arg.to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_report_splits_back_into_its_sections() {
        let report = "# Title\n\nheader text\n\n<!-- step: table1 full -->\n## Table 1\n\n\
                      rows\n\n<!-- step: pa quick -->\n## PA\n\nmore\n<!-- step: bogus full -->\nx\n";
        let sections = parse_sections(report);
        assert_eq!(
            sections,
            vec![
                Section {
                    name: "table1".into(),
                    quick: false,
                    text: "## Table 1\n\nrows\n".into()
                },
                Section {
                    name: "pa".into(),
                    quick: true,
                    text: "## PA\n\nmore\n".into()
                },
            ]
        );
        assert!(parse_sections("# an old report without markers\n## Table 1\n").is_empty());
    }

    #[test]
    fn shown_commands_quote_what_the_shell_would_split() {
        assert_eq!(shell_word("--delta"), "--delta");
        assert_eq!(shell_word("1e-4,1e-5"), "1e-4,1e-5");
        assert_eq!(shell_word("PA: δ sweep"), "'PA: δ sweep'");
        assert_eq!(shell_word("it's"), r"'it'\''s'");
        assert_eq!(shell_word(""), "''");
    }

    #[test]
    fn a_run_summary_line_fills_the_row() {
        let json = r#"{"problem":"p0","solver":"pcg","steps":60,"total_iterations":1234,"first_system_iterations":40,"ritz_vectors":0,"wall_s":1.5,"status":"stopped: max-steps","precond_nnz":5000,"nnz_k":9000}"#;
        let inv = Invocation {
            cmd: "crack run".into(),
            json: json.into(),
            error: None,
        };
        let row = inv.row("pcg");
        assert_eq!(row.total_iterations, 1234.0);
        assert_eq!(row.status, "stopped: max-steps");
        assert_eq!(inv.num("precond_nnz"), 5000.0);
        let failed = Invocation {
            cmd: "crack run".into(),
            json: String::new(),
            error: Some("boom".into()),
        };
        assert_eq!(failed.row("pcg").status, "failed: boom");
        assert!(failed.row("pcg").wall_s.is_nan());
    }
}
