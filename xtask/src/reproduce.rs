//! `cargo xtask reproduce [--quick] [--full STEPS] [--only STEPS] [--jobs N] [--fresh]`: the
//! paper's tables and figures, regenerated one step at a time into `docs/results.md` and
//! `docs/figures/*.png`.
//!
//! Every number comes from one invocation of the release `crack` binary, run from the
//! workspace root with relative paths, and the exact command stands beside the number it
//! produced. The one-line JSON that `crack run --json` and `crack mesh --json` print is
//! read with [`crate::parse_row`] and [`crate::json::json_num`]; the figures are drawn by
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
//!
//! `--quick` shrinks every run (sizes in [`Sizes`]) so the whole reproduction takes
//! minutes on two cores; without it the runs have the paper's sizes and take hours.
//! `--quick --full STEPS` runs the listed steps at the paper's sizes and the others
//! quick (e.g. `--full table2,p0,fig2-3`: P0 to failure takes minutes, PA and PB hours).
//!
//! Each finished run keeps its summary beside its result file ([`crate::run_cache`]), and a
//! later reproduction with the same code reuses it, so a stopped reproduction resumes
//! where it stopped and a report can be rebuilt without rerunning. A run killed part-way
//! (PA at full size takes hours) is continued from its last checkpoint, with the same
//! bits as an uninterrupted run. `--fresh` repeats every run. `--jobs N` first lets every step name its runs without running anything,
//! then runs the missing ones N at a time (one core each), then writes the report from
//! their summaries. No command depends on the outcome of another (ξ after Table 2 is
//! fixed, not the sweep's fastest), so the planned runs are exactly those the report needs.
//! Two runs at once on this 2-vCPU machine slowed each other unevenly: P0 to failure took
//! PCG 43.7 s and SRKS-explicit 28.3 s beside another run, against 24.2 s and 19.6 s alone.
//! So `--jobs 2` is for iteration counts and crack paths, which it does not change;
//! times to be compared come from `--jobs 1` (each section says how its runs went).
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

use crate::json::json_num;
use crate::run_cache::{Planned, RunCache, execute, run_all};
use crate::{Row, parse_row, root, stdout_of};

const STEPS: [&str; 8] = [
    "table1", "table2", "p0", "fig2-3", "pa", "pb", "timing", "cracks",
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

/// Ritz selection thresholds δ of the Figs 8 and 10 sweeps.
const DELTA_SWEEP: [&str; 7] = ["1e-4", "1e-5", "1e-6", "1e-7", "1e-8", "1e-10", "1e-12"];

/// δ of the fastest run of full-size PA's sweep over its first 40 systems (session 10),
/// which full mode also runs over the comparison's systems. Fixed rather than taken from
/// the sweep, so that what runs does not depend on earlier timings.
const PA_SWEEP_FASTEST: &str = "1e-8";

/// Monotonic increments of Figs 2–3, in units of the first critical load factor.
const FINE_INCREMENT: &str = "0.02";
const COARSE_INCREMENT: &str = "0.5";

/// The notched double-cantilever specimen of Figs 2–3.
const NOTCHED: &str = "data/configs/notched.toml";

/// STREAM triad bandwidth of this machine, measured once by hand (not by this task).
const STREAM: &str = "STREAM triad 14.8 GB/s with 1 thread, 28.6 GB/s with 2 threads";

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
};

/// The paper's Table 1: dofs, nonzeros, fill ratio (%).
const PAPER_TABLE1: [(&str, &str, &str, &str); 3] = [
    ("p0", "12288", "253 675", "0.1680"),
    ("pa", "240000", "5 010 095", "0.008698"),
    ("pb", "384000", "36 662 401", "0.02486"),
];

/// One `crack` invocation: the command as shown, its JSON line, or why it failed.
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

struct Repro {
    crack: PathBuf,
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

/// Parses the options, builds `crack`, runs the selected steps and writes the report.
pub(crate) fn reproduce(args: &[String]) -> Result<(), String> {
    let mut quick = false;
    let mut fresh = false;
    let mut jobs = 1usize;
    let mut only: Option<Vec<String>> = None;
    let mut full: Vec<String> = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--quick" => quick = true,
            "--fresh" => fresh = true,
            "--jobs" => {
                let v = it.next().ok_or("--jobs needs a value")?;
                jobs = v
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
                    only = Some(steps);
                } else {
                    full = steps;
                }
            }
            other => return Err(format!("reproduce: unknown option {other}")),
        }
    }
    if !full.is_empty() && !quick {
        return Err("--full STEPS goes with --quick (without it every step is full)".into());
    }
    let command = format!("cargo xtask reproduce {}", args.join(" "))
        .trim_end()
        .to_string();
    let start = Instant::now();
    let (cache, cache_note) = RunCache::new(fresh);
    let r = Repro {
        crack: crate::build_crack()?,
        quick: Cell::new(quick),
        cache,
        cache_note,
        plan: RefCell::new(None),
        done: Default::default(),
        stats: Default::default(),
        jobs,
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
    let steps: Vec<(&str, bool)> = STEPS
        .iter()
        .filter(|step| only.as_ref().is_none_or(|o| o.iter().any(|s| s == *step)))
        .map(|&step| (step, quick && !full.iter().any(|s| s == step)))
        .collect();
    if jobs > 1 {
        // Planning pass: every step issues its commands, nothing runs, and the runs without
        // a kept summary are collected; the pool then does them `jobs` at a time and the
        // report pass below finds them all done.
        *r.plan.borrow_mut() = Some(Vec::new());
        for &(step, step_quick) in &steps {
            r.quick.set(step_quick);
            let _ = r.step(step);
        }
        let planned = r.plan.borrow_mut().take().unwrap_or_default();
        eprintln!("xtask: {} runs to do, {jobs} at a time", planned.len());
        let outcomes = run_all(&r.crack, &r.cache, &planned, jobs);
        r.done.borrow_mut().extend(outcomes);
    }
    let path = root().join("docs/results.md");
    let mut sections = parse_sections(&std::fs::read_to_string(&path).unwrap_or_default());
    let rev = git_revision();
    for &(step, step_quick) in &steps {
        r.quick.set(step_quick);
        eprintln!(
            "xtask: === {step} ({}) ===",
            if step_quick { "quick" } else { "full" }
        );
        *r.stats.borrow_mut() = Stats::default();
        let t = Instant::now();
        let text = r.step(step);
        let made = r.provenance(&command, &rev, step_quick, t.elapsed().as_secs_f64());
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
    let mut report = r.header(&sections);
    for sec in &sections {
        let _ = writeln!(
            report,
            "{SECTION_MARK}{} {} -->\n{}",
            sec.name,
            if sec.quick { "quick" } else { "full" },
            sec.text.trim_end()
        );
        report.push('\n');
    }
    std::fs::write(&path, &report).map_err(|e| format!("{}: {e}", path.display()))?;
    eprintln!(
        "xtask: wrote {} and docs/figures/ in {:.1} min",
        path.display(),
        start.elapsed().as_secs_f64() / 60.0
    );
    Ok(())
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
    /// The section of `docs/results.md` of one step.
    fn step(&self, step: &str) -> String {
        match step {
            "table1" => self.table1(),
            "table2" => self.table2(),
            "p0" => self.p0_solvers(),
            "fig2-3" => self.fig2_3(),
            "pa" => self.large("pa"),
            "pb" => self.large("pb"),
            "timing" => self.timing(),
            _ => self.cracks(),
        }
    }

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

    /// `crack plot-sweep` of the successful runs of a δ sweep, with the PCG run (if any)
    /// as the reference line, drawn to `docs/figures/FILE`. Returns the command, or why it failed.
    fn plot_sweep(
        &self,
        pcg: Option<&RunResult>,
        sweep: &[(&str, RunResult)],
        title: &str,
        file: &str,
    ) -> Result<String, String> {
        let ok: Vec<&(&str, RunResult)> = sweep.iter().filter(|(_, r)| r.ok()).collect();
        if ok.is_empty() {
            return Err("no SRKS-explicit run succeeded".into());
        }
        let list = |f: &dyn Fn(&RunResult) -> String| -> String {
            ok.iter().map(|(_, r)| f(r)).collect::<Vec<_>>().join(",")
        };
        let mut args: Vec<String> = vec![
            "plot-sweep".into(),
            "--delta".into(),
            ok.iter().map(|(d, _)| *d).collect::<Vec<_>>().join(","),
            "--ritz".into(),
            list(&|r| int(r.row.ritz_vectors)),
            "--iterations".into(),
            list(&|r| int(r.row.total_iterations)),
            "--time".into(),
            list(&|r| format!("{:.2}", r.row.wall_s)),
        ];
        if let Some(pcg) = pcg.filter(|p| p.ok()) {
            args.extend([
                "--pcg-iterations".into(),
                int(pcg.row.total_iterations),
                "--pcg-time".into(),
                format!("{:.2}", pcg.row.wall_s),
            ]);
        }
        args.extend([
            "--title".into(),
            title.to_string(),
            "--out".into(),
            format!("docs/figures/{file}"),
        ]);
        let inv = self.crack(&args);
        match inv.error {
            None => {
                eprintln!("xtask:   docs/figures/{file}");
                Ok(inv.cmd)
            }
            Some(e) => Err(format!("`{}` failed: {e}", inv.cmd)),
        }
    }

    fn mode_note(&self, full: &str) -> String {
        if self.quick.get() {
            "quick mode".into()
        } else {
            full.into()
        }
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
                 (`crack run --resume`, same bits), whose wall time is the per-step solve times \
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

    fn header(&self, sections: &[Section]) -> String {
        let mut s = String::new();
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
        let _ = writeln!(
            s,
            "# Reproduction of Gavoille, Delaplace & Rey, EJCM 18 (2009) 647–667\n"
        );
        let _ = writeln!(
            s,
            "Written by `cargo xtask reproduce`. Each section says which command made it, \
             from which code revision, when, and how its runs were scheduled; \
             `cargo xtask reproduce --only STEPS` remakes those sections and keeps the \
             others.\n"
        );
        let _ = writeln!(
            s,
            "- Machine: {cpu}, `nproc` = {}, {mem_gib} GiB; {STREAM}. The machine is shared \
             with other work, so wall times carry a few per cent of noise.",
            sh("nproc", &[])
        );
        let _ = writeln!(
            s,
            "- `crack` below is `target/release/crack` (`{}`), run from the workspace root, \
             one thread per run (`--threads 1`, the default).",
            sh("target/release/crack", &["--version"])
        );
        let _ = writeln!(
            s,
            "- Every table gives the exact command beside its numbers; result files are in \
             `results/reproduce-quick/` (quick steps) and `results/reproduce/` (full steps), \
             not committed; figures in `docs/figures/`."
        );
        let (quick, full): (Vec<&Section>, Vec<&Section>) =
            sections.iter().partition(|sec| sec.quick);
        let names = |v: &[&Section]| {
            v.iter()
                .map(|sec| sec.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        if !full.is_empty() {
            let _ = writeln!(
                s,
                "- **Full mode** ({}): the paper's sizes; P0 runs to failure, PA for its \
                 first 250 systems and PB for its first 100, as in the paper; the δ sweep \
                 of PA on its first 40 systems, that of PB on its 100.",
                names(&full)
            );
        }
        if !quick.is_empty() {
            let _ = writeln!(
                s,
                "- **Quick mode** ({}): P0 at 32×32 for 60 systems, PA at 200×25 for 40, PB \
                 at 12×12×12 for 20, the Figs 2–3 specimen at 40×20, crack pictures at the \
                 same reduced sizes. Counts and times are therefore far below the paper's; \
                 only ratios and trends are comparable. Table 1 always uses the paper's \
                 sizes (meshing is cheap). Run `cargo xtask reproduce` for the full sizes \
                 (hours).",
                names(&quick)
            );
        }
        let _ = writeln!(
            s,
            "\n## Why our numbers differ from the paper's\n\n\
             1. **Random mesh.** Nuclei are drawn at random, one per cell; our generator and \
             seed (1) give another realisation than the authors'. Counts of bonds and \
             nonzeros differ by a fraction of a per cent, crack paths and the number of \
             systems to failure by more.\n\
             2. **Material.** The paper gives no beam modulus, inertia or thresholds. We use \
             E_b = 1, inertia factor 0.74 (2D) / 0.34 (3D) calibrated to ν ≈ 0.2, \
             ε_cr = 1e-3, θ_cr = 1e-2 (`crack config --problem p0`). The sequence of broken \
             bonds, hence every iteration count after the first system, depends on them.\n\
             3. **ξ.** Our IC(ξ) factors the unit-diagonal scaling D^(-1/2) K D^(-1/2) and \
             drops |L̃_ij| < ξ‖Ã(j:n,j)‖₁ there (MATLAB `ichol` 'ict' on the scaled matrix). \
             The paper's ξ = 1e-8 is a threshold of another, unstated scaling; the same ξ \
             does not give the same factor. Compare preconditioners by nnz(L)/nnz(K), not by \
             ξ. Every iterative run after Table 2 uses ξ = 1e-3 (`--xi` in its command), \
             whose nnz(L)/nnz(K) on P0 is 0.93, as the paper uses its optimum 1e-8 (0.90).\n\
             4. **Hardware and code.** 2009 hardware and code (probably MATLAB) against Rust \
             on one core of this machine. Absolute times cannot be compared; ratios between \
             solvers on the same machine can.\n"
        );
        s
    }

    // ---------------------------------------------------------------- Table 1

    fn table1(&self) -> String {
        let mut s = String::from("## Table 1: stiffness matrix features\n\n");
        s.push_str(
            "| problem | dofs | nnz | fill ratio | paper: dofs | paper: nnz | paper: fill ratio \
             | nnz ours/paper | particles | bonds | mean connectivity | mesh + assembly (s) | command |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for (p, pd, pn, pf) in PAPER_TABLE1 {
            let inv = self.crack(&["mesh".into(), "--problem".into(), p.into(), "--json".into()]);
            let paper_nnz: f64 = pn.replace(' ', "").parse().unwrap_or(f64::NAN);
            let (dofs, nnz, fill) = (inv.num("dofs"), inv.num("nnz"), inv.num("fill_ratio"));
            if inv.error.is_none() {
                eprintln!(
                    "xtask:   {dofs} dofs, {nnz} nonzeros, fill {:.4} %",
                    100.0 * fill
                );
            }
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} % | {pd} | {pn} | {pf} % | {} | {} | {} | {:.2} | {:.1} | `{}` |",
                p.to_uppercase(),
                int(dofs),
                int(nnz),
                sig4(100.0 * fill),
                ratio(nnz, paper_nnz, 4),
                int(inv.num("particles")),
                int(inv.num("bonds")),
                inv.num("mean_connectivity"),
                inv.num("mesh_s") + inv.num("assembly_s"),
                cmd_cell(&inv),
            );
        }
        s.push_str(
            "\nnnz counts both triangles of the all-dof stiffness, one dofs-per-particle² \
             block per particle and two per bond, as the paper's count evidently does \
             (fill ratio = nnz/dofs²). The dofs match exactly (they are particles × dofs per \
             particle); the nonzeros differ because the bond count of a random Voronoi \
             tessellation depends on the realisation (difference 1 above). The paper's \
             counts are not multiples of 9 or 36, so it probably also dropped a few \
             entries that happen to be zero; we count the pattern.\n",
        );
        s
    }

    // ---------------------------------------------------------------- Table 2

    fn table2(&self) -> String {
        let mut s = String::from("## Table 2: IC(ξ) preconditioner on P0 (PCG)\n\n");
        let _ = writeln!(
            s,
            "PCG on P0 ({}) for eight thresholds ξ. nnz(L) counts the stored entries of the IC \
             factor, nnz(K) those of the free-dof stiffness (both triangles), as the paper's \
             \"ICP size/K size\". IC time is the time spent building the factor (on K⁰, \
             then reused along the sequence, as in the paper's §3.1).\n",
            self.mode_note("64×64, to failure")
        );
        s.push_str(
            "| ξ | nnz(L) | nnz(L)/nnz(K) | IC time (s) | 1st-system iterations | total iterations \
             | systems | wall (s) | status | command |\n|---|---|---|---|---|---|---|---|---|---|\n",
        );
        let mut best: Option<(f64, &'static str, f64)> = None;
        for xi in XI_SWEEP {
            let mut extra = vec!["--xi", xi];
            extra.extend_from_slice(self.sizes().p0);
            let r = self.run(
                &["--problem", "p0"],
                "pcg",
                &extra,
                "table2",
                &format!("xi-{xi}"),
            );
            let (nl, nk) = (r.inv.num("precond_nnz"), r.inv.num("nnz_k"));
            let nl = if nl > 0.0 { nl } else { f64::NAN };
            if r.ok() && best.is_none_or(|(t, _, _)| r.row.wall_s < t) {
                best = Some((r.row.wall_s, xi, nl / nk));
            }
            let _ = writeln!(
                s,
                "| {xi} | {} | {} | {:.2} | {} | {} | {} | {:.2} | {} | `{}` |",
                int(nl),
                ratio(nl, nk, 3),
                r.row.precond_s,
                int(r.row.first_system_iterations),
                int(r.row.total_iterations),
                int(r.row.steps),
                r.row.wall_s,
                r.row.status,
                r.inv.cmd
            );
        }
        s.push_str(
            "\nThe paper's Table 2 (P0, 212 systems to failure, 2009 machine):\n\n\
             | ξ (paper's scaling) | 1e-7 | 5e-8 | 2.5e-8 | 1e-8 | 5e-9 | 1e-9 |\n\
             |---|---|---|---|---|---|---|\n\
             | nnz(ICP) | 101582 | 132715 | 167980 | 228813 | 291409 | 523943 |\n\
             | ICP size/K size | 0.400 | 0.523 | 0.662 | 0.902 | 1.15 | 2.07 |\n\
             | ICP time (s) | 8.0 | 9.7 | 11.5 | 14.2 | 17.4 | 29.7 |\n\
             | 1st-system iterations | 138 | 94 | 67 | 45 | 36 | 20 |\n\
             | total time (s) | 156 | 146 | 140 | 131 | 146 | 165 |\n\n",
        );
        match best {
            Some((t, xi, q)) => {
                let _ = writeln!(
                    s,
                    "**Finding.** The paper's optimum is where the factor is about as large as K \
                     (ξ = 1e-8, nnz(L)/nnz(K) = 0.90): a smaller ξ cuts iterations but the \
                     factorisation costs more than it saves. Our fastest run is ξ = {xi} \
                     ({t:.2} s, nnz(L)/nnz(K) = {}). Every later iterative run uses ξ = {XI} \
                     (`--xi {XI}`), the library's default, whose factor has nnz(L)/nnz(K) = 0.93 \
                     on P0, where the paper puts its optimum; it is fixed rather than taken \
                     from this table so that what runs never depends on which of near-equal \
                     times came out lowest. {}",
                    if q.is_finite() {
                        format!("{q:.2}")
                    } else {
                        "–".into()
                    },
                    if self.quick.get() {
                        "In quick mode the runs are short (60 systems of a 32×32 lattice) and \
                         the factor is built once, so where the optimum falls is only indicative; \
                         the full run to failure is the comparable one."
                    } else {
                        ""
                    }
                );
            }
            None => s.push_str("**Finding.** No run succeeded.\n"),
        }
        s.push_str(
            "\nWhere we differ: ξ has another scaling (difference 3), so the columns to compare \
             are nnz(L)/nnz(K) and the iterations, not ξ itself; times are of another machine \
             (difference 4).\n",
        );
        s
    }

    // ---------------------------------------------------------------- P0 solvers

    fn p0_solvers(&self) -> String {
        let mut s = String::from("## Figs 6–7 and §3.2–3.3: the solvers on P0\n\n");
        let _ = writeln!(
            s,
            "P0 ({}), IC(ξ = {XI}), δ = 1e-7, tolerance 1e-8. Ratios are PCG/solver (above 1: the \
             solver needs fewer iterations or less time). Recycled vectors: Ritz vectors kept \
             for SRKS, search directions of system 0 for GIRKS.\n",
            self.mode_note("64×64, to failure")
        );
        let solvers = [
            "pcg",
            "girks",
            "srks",
            "srks-explicit",
            "direct",
            "direct-update",
        ];
        let results: Vec<RunResult> = solvers
            .iter()
            .map(|solver| self.run(&["--problem", "p0"], solver, self.sizes().p0, "p0", solver))
            .collect();
        s.push_str(&solver_table(&results));
        let pcg = results.iter().find(|r| r.row.solver == "pcg" && r.ok());
        let girks = results.iter().find(|r| r.row.solver == "girks" && r.ok());
        if let (Some(p), Some(g)) = (pcg, girks) {
            let _ = writeln!(
                s,
                "\nPaper (P0 to failure, IC(1e-8)): GIRKS 8139 against PCG 12367 total \
                 iterations, ratio 1.52, with no gain in CPU time; SRKS also cuts iterations \
                 but not time. Ours: GIRKS {} against PCG {}, ratio {}; time ratio {}.",
                int(g.row.total_iterations),
                int(p.row.total_iterations),
                ratio(p.row.total_iterations, g.row.total_iterations, 2),
                ratio(p.row.wall_s, g.row.wall_s, 2)
            );
        }
        if results
            .iter()
            .any(|r| r.ok() && r.row.solver.starts_with("srks") && r.row.ritz_vectors == 0.0)
        {
            s.push('\n');
            s.push_str(ZERO_RITZ);
        }
        let iterative: Vec<&str> = results
            .iter()
            .filter(|r| r.ok() && !r.row.solver.starts_with("direct"))
            .map(|r| r.h5.as_str())
            .collect();
        figure(
            &mut s,
            self.plot(&iterative, "p0", &[("iterations.png", "p0_iterations.png")]),
            "p0_iterations.png",
            "Figs 6–7 (top): iterations per system on P0",
        );
        s.push_str(
            "\nWhere we differ: another ξ scaling and preconditioner density (difference 3), \
             another sequence of broken bonds (differences 1–2), and the paper's GIRKS figures \
             are for its IC(1e-8) factor. `direct` and `direct-update` (sparse Cholesky, \
             refactorised or up/downdated per broken bond) are not in the paper; they are the \
             exact reference.\n",
        );
        s
    }

    // ---------------------------------------------------------------- Figs 2–3

    fn fig2_3(&self) -> String {
        let mut s = String::from("## Figs 2–3: elastic prediction against monotonic loading\n\n");
        s.push_str(
            "The paper uses a notched DCB specimen, and so does `data/configs/notched.toml`: a \
             2:1 plate with a straight notch from the left face at mid-height, a quarter of the \
             length deep (`[[notch]]`: every bond whose nucleus-to-nucleus segment the notch \
             crosses is removed before the run). The two arms are pulled apart at their left \
             ends by two groups of five particles (u_y = +1 on the upper arm, −1 on the lower \
             one) and the right end is pinned at mid-height. Bonds within 1.5 h of a \
             prescribed particle may not break (`protect_radius = 1.5`); with 0.75 h, bonds next \
             to the load groups break too, a second damage zone beside the notch crack. The crack \
             starts at the notch tip but does not stay on the mid-plane: a DCB crack with \
             nothing to guide it is directionally unstable (laboratory specimens have side \
             grooves for this), and in these small lattices it turns into one arm and cuts it \
             through, which ends the run (\"the loaded set is cut from the supports\"). With \
             seed 1 the elastic-prediction crack runs a few cells along the mid-plane before \
             turning at 64×32 and turns at once at the quick size 40×20. In the crack pictures \
             the notch is the gap in the lattice at mid-height on the left (its bonds are not \
             drawn). The solver does not change the physics \
             (the crack path is solver-independent, a tested property), so each curve uses \
             another one only so that `crack plot`, which labels curves by solver, tells them \
             apart: **direct-update = elastic prediction**, **direct = monotonic, increment \
             0.02**, **pcg = monotonic, increment 0.5**, **srks = monotonic, increment 0.5, \
             one solve per increment** (increments in units of the first critical load \
             factor). Our monotonic algorithm re-solves at the same load after bonds break \
             until none breaks; the paper's steps 1–5 (§2.2.1) go on to the next, higher load \
             after one solve, which `--no-equilibrate` does: the last run.\n\n",
        );
        let cfg = ["--config", NOTCHED];
        let mut fine = vec!["--algorithm", "monotonic", "--increment", FINE_INCREMENT];
        fine.extend_from_slice(self.sizes().notched);
        let mut coarse = vec!["--algorithm", "monotonic", "--increment", COARSE_INCREMENT];
        coarse.extend_from_slice(self.sizes().notched);
        let mut literal = coarse.clone();
        literal.push("--no-equilibrate");
        let runs = [
            (
                "elastic prediction",
                self.run(
                    &cfg,
                    "direct-update",
                    self.sizes().notched,
                    "fig2-3",
                    "elastic",
                ),
            ),
            (
                "monotonic, increment 0.02",
                self.run(&cfg, "direct", &fine, "fig2-3", "monotonic-fine"),
            ),
            (
                "monotonic, increment 0.5",
                self.run(&cfg, "pcg", &coarse, "fig2-3", "monotonic-coarse"),
            ),
            (
                "monotonic, increment 0.5, one solve per increment (paper §2.2.1)",
                self.run(&cfg, "srks", &literal, "fig2-3", "monotonic-coarse-paper"),
            ),
        ];
        s.push_str(
            "| algorithm | curve label | systems solved | broken bonds | peak force | status | command |\n\
             |---|---|---|---|---|---|---|\n",
        );
        for (name, r) in &runs {
            let _ = writeln!(
                s,
                "| {name} | {} | {} | {} | {:.4e} | {} | `{}` |",
                r.row.solver,
                int(r.row.steps),
                int(r.inv.num("broken_bonds")),
                r.inv.num("peak_force"),
                r.row.status,
                r.inv.cmd
            );
        }
        let files: Vec<&str> = runs
            .iter()
            .filter(|(_, r)| r.ok())
            .map(|(_, r)| r.h5.as_str())
            .collect();
        figure(
            &mut s,
            self.plot(
                &files,
                "fig2",
                &[("force_displacement.png", "fig2_force_displacement.png")],
            ),
            "fig2_force_displacement.png",
            "Fig 2: force–displacement (direct-update = elastic prediction, direct = monotonic 0.02, pcg = monotonic 0.5, srks = monotonic 0.5 with one solve per increment)",
        );
        for ((name, r), file) in runs.iter().zip([
            "fig3_crack_elastic.png",
            "fig3_crack_monotonic_fine.png",
            "fig3_crack_monotonic_coarse.png",
            "fig3_crack_monotonic_coarse_paper.png",
        ]) {
            if r.ok() {
                let dir = file.trim_end_matches(".png");
                figure(
                    &mut s,
                    self.plot(&[r.h5.as_str()], dir, &[("crack.png", file)]),
                    file,
                    &format!("Fig 3: crack, {name}"),
                );
            }
        }
        s.push_str(
            "\nWhat to look for (paper): the elastic prediction follows the snap-back (force \
             and displacement both fall after the peak); the fine monotonic curve stays close \
             to it up to the peak and then drops at fixed displacement; the coarse one \
             overshoots the peak, breaks many bonds per system and may give an unphysical crack \
             pattern (the paper's Fig 3 shows two cracks where the elastic prediction has one). \
             With seed 1 at 64×32, our coarse run (re-solving at each load) branches at the \
             notch tip and cuts the other arm than the elastic prediction. The paper's \
             algorithm as written (one solve per increment, the last run) overshoots further: \
             about twice the broken bonds of the elastic prediction, two cracks from the notch \
             tip (one through the upper arm, one into the lower arm) \
             and scattered damage beside them, the unphysical pattern of the paper's Fig 3. \
             Where we differ: a specimen small enough for its crack to turn into an arm (see \
             above), our own material (difference 2).\n",
        );
        s
    }

    // ---------------------------------------------------------------- PA, PB

    fn large(&self, problem: &str) -> String {
        let (table, figs, paper) = if problem == "pa" {
            (
                "Table 3, Figs 8–9",
                "pa",
                Paper {
                    pcg_first: "258",
                    pcg_min: "133",
                    pcg_its: "69077",
                    srks_ritz: "14",
                    srks_min: "51",
                    srks_its: "21253",
                    time_ratio: "2.61",
                    its_ratio: "3.25",
                    delta: "1e-10",
                    scope: "PA to failure (250 systems of 240 000 dofs)",
                },
            )
        } else {
            (
                "Table 4, Fig 10",
                "pb",
                Paper {
                    pcg_first: "253",
                    pcg_min: "383",
                    pcg_its: "22963",
                    srks_ritz: "38",
                    srks_min: "174",
                    srks_its: "8014",
                    time_ratio: "2.20",
                    its_ratio: "2.87",
                    delta: "1e-5",
                    scope: "PB, first 100 systems of 384 000 dofs",
                },
            )
        };
        let sizes = if problem == "pa" {
            self.sizes().pa
        } else {
            self.sizes().pb
        };
        let upper = problem.to_uppercase();
        let mut s = format!("## {table}: {upper}, PCG against SRKS with explicit updates\n\n");
        let _ = writeln!(
            s,
            "{upper} ({}), IC(ξ = {XI}), tolerance 1e-8. SRKS-explicit for δ from 1e-4 to 1e-12 \
             ({}); `direct-update` as the exact reference. Ratios are PCG/solver.\n",
            if self.quick.get() {
                if problem == "pa" {
                    "quick mode: 200×25 cells, 40 systems"
                } else {
                    "quick mode: 12×12×12 cells, 20 systems"
                }
            } else if problem == "pa" {
                "800×100 cells, first 250 systems, the length of the paper's run"
            } else {
                "40×40×40 cells, first 100 systems"
            },
            match (
                self.quick.get(),
                self.sizes().sweep[usize::from(problem == "pb")]
            ) {
                (_, Some(_)) => "the comparison at the paper's best δ, the sweep on a shorter run",
                (false, None) => "the comparison at the paper's best δ",
                (true, None) => "the comparison at the fastest δ",
            }
        );
        let full_pa = problem == "pa" && !self.quick.get();
        if full_pa {
            s.push_str(
                "Our PA breaks at system 362, and a fragment is cut loose and pinned at system \
                 276, an event the paper's run does not have; the comparison stops at the \
                 paper's 250 systems. The run to failure is that of the crack picture \
                 (*Crack pictures* below).\n\n",
            );
        }
        let pb = ["--problem", problem];
        let pcg = self.run(&pb, "pcg", sizes, problem, "pcg");
        let direct = self.run(&pb, "direct-update", sizes, problem, "direct-update");
        let srks = |delta: &str, extra: &[&str], name: String| -> RunResult {
            let mut args = vec!["--delta", delta];
            args.extend_from_slice(extra);
            self.run(&pb, "srks-explicit", &args, problem, &name)
        };
        let prefix = self.sizes().sweep[usize::from(problem == "pb")];
        let main = prefix.map(|_| {
            srks(
                paper.delta,
                sizes,
                format!("srks-explicit-delta-{}", paper.delta),
            )
        });
        let fastest = full_pa.then(|| {
            srks(
                PA_SWEEP_FASTEST,
                sizes,
                format!("srks-explicit-delta-{PA_SWEEP_FASTEST}"),
            )
        });
        let prefix_pcg = prefix.map(|extra| self.run(&pb, "pcg", extra, problem, "pcg-sweep"));
        let sweep: Vec<(&str, RunResult)> = self
            .sizes()
            .deltas
            .iter()
            .map(|d| {
                let r = match prefix {
                    Some(extra) => srks(d, extra, format!("srks-explicit-sweep-delta-{d}")),
                    None => srks(d, sizes, format!("srks-explicit-delta-{d}")),
                };
                (*d, r)
            })
            .collect();
        let best = match &main {
            Some(m) => Some((paper.delta, m)),
            None if !self.quick.get() => sweep
                .iter()
                .find(|(d, _)| *d == paper.delta)
                .map(|(d, r)| (*d, r)),
            None => sweep
                .iter()
                .filter(|(_, r)| r.ok())
                .min_by(|a, b| a.1.row.wall_s.total_cmp(&b.1.row.wall_s))
                .map(|(d, r)| (*d, r)),
        };

        // The paper's best-result table, ours beside it.
        let _ = writeln!(s, "### Best results (as the paper's {})\n", &table[..7]);
        s.push_str(
            "| | ours: 1st-system iterations / Ritz vectors | ours: time (s) | ours: total iterations \
             | paper: 1st-system iterations / Ritz vectors | paper: time (min) | paper: total iterations | command |\n\
             |---|---|---|---|---|---|---|---|\n",
        );
        let _ = writeln!(
            s,
            "| PCG | {} iterations (first system) | {:.2} | {} | {} iterations (first system) | {} | {} | `{}` |",
            int(pcg.row.first_system_iterations),
            pcg.row.wall_s,
            int(pcg.row.total_iterations),
            paper.pcg_first,
            paper.pcg_min,
            paper.pcg_its,
            pcg.inv.cmd
        );
        if let Some((d, b)) = best {
            let _ = writeln!(
                s,
                "| SRKS-explicit (δ = {d}; paper δ = {}) | {} Ritz vectors | {:.2} | {} | {} Ritz vectors | {} | {} | `{}` |",
                paper.delta,
                int(b.row.ritz_vectors),
                b.row.wall_s,
                int(b.row.total_iterations),
                paper.srks_ritz,
                paper.srks_min,
                paper.srks_its,
                b.inv.cmd
            );
            let _ = writeln!(
                s,
                "| Ratio | {} (PCG 1st-system iterations / Ritz vectors) | {} | {} | {:.1} | {} | {} | |",
                ratio(pcg.row.first_system_iterations, b.row.ritz_vectors, 1),
                ratio(pcg.row.wall_s, b.row.wall_s, 2),
                ratio(pcg.row.total_iterations, b.row.total_iterations, 2),
                paper.pcg_first.parse::<f64>().unwrap_or(f64::NAN)
                    / paper.srks_ritz.parse::<f64>().unwrap_or(f64::NAN),
                paper.time_ratio,
                paper.its_ratio
            );
        }
        let _ = writeln!(s, "\nPaper: {}.\n", paper.scope);
        let shared = {
            let st = self.stats.borrow();
            st.jobs > 1 || st.resumed > 0
        };
        if shared {
            s.push_str(
                "**These times are not for comparing solvers**: the runs went two at a time \
                 or were continued after a kill (see the line under the title). The section \
                 *Times of PCG and SRKS-explicit alone* below has the timed comparison.\n\n",
            );
        }
        let pinned = [&pcg, &direct]
            .into_iter()
            .chain(best.map(|(_, b)| b))
            .any(|r| r.inv.num("fragments") > 0.0);
        if pinned {
            let _ = write!(
                s,
                "**A fragment was cut loose during this run** and pinned (its particles held \
                 by springs of their K⁰ diagonal; `/final/fragments` of a result file gives \
                 the step and the particle count). From that system on, both iterative \
                 solvers precondition with IC(ξ) of the pinned matrix \
                 (`SequenceSolver::rebuild_preconditioner`); without it SRKS-explicit needed 25 \
                 times more iterations per system after PA's pin at the paper's size. SRKS \
                 then drops the Ritz vectors of the first system, which describe the pinned \
                 matrix poorly, and harvests new ones from the system after the pin, which it \
                 solves as PCG does ({}). The paper's runs show no such event.\n\n",
                if problem == "pa" { "Fig 9" } else { "Fig 10" }
            );
        }
        if !sweep.is_empty()
            && sweep
                .iter()
                .all(|(_, r)| r.ok() && r.row.ritz_vectors == 0.0)
        {
            s.push_str(ZERO_RITZ);
        }

        let best_h5 = best.filter(|(_, b)| b.ok()).map(|(_, b)| b.h5.clone());
        let pcg_h5 = pcg.ok().then(|| pcg.h5.clone());
        let fig = if problem == "pa" { 8 } else { 10 };
        let sweep_png = format!("{figs}_delta_sweep.png");
        let label = |r: &RunResult| {
            if r.row.solver == "srks-explicit" {
                r.h5.rsplit("delta-")
                    .next()
                    .map(|d| format!("srks-explicit δ = {}", d.trim_end_matches(".h5")))
                    .unwrap_or_else(|| r.row.solver.clone())
            } else {
                r.row.solver.clone()
            }
        };
        let caption = format!(
            "Fig {fig}: Ritz vectors kept, total iterations and wall time of SRKS-explicit \
             against the Ritz threshold δ (the δ rows of the table above)"
        );
        match (prefix, main, prefix_pcg) {
            (Some(extra), Some(main), Some(prefix_pcg)) => {
                s.push_str("### Every run\n\n");
                if fastest.is_some() {
                    let _ = writeln!(
                        s,
                        "The last row is SRKS-explicit at δ = {PA_SWEEP_FASTEST}, the fastest δ \
                         of the sweep below (fixed in the code from an earlier run of it); the \
                         table above has the paper's δ.\n"
                    );
                }
                let mut runs = vec![pcg, direct, main];
                runs.extend(fastest);
                s.push_str(&solver_table_with(&runs, label));
                let _ = writeln!(
                    s,
                    "\n### δ sweep (Fig {fig}) on a shorter run (`{}`)\n\n\
                     One run per δ over the comparison's systems would take about as long as \
                     the comparison above, most of an hour each; the sweep runs the first \
                     systems of the same problem, with PCG on the same systems as the \
                     reference.\n",
                    extra.join(" ")
                );
                let sweep_plot = self.plot_sweep(
                    Some(&prefix_pcg),
                    &sweep,
                    &format!("{upper}: δ sweep ({})", extra.join(" ")),
                    &sweep_png,
                );
                let mut runs = vec![prefix_pcg];
                runs.extend(sweep.into_iter().map(|(_, r)| r));
                s.push_str(&solver_table_with(&runs, label));
                figure(
                    &mut s,
                    sweep_plot,
                    &sweep_png,
                    &format!("{caption}; dashed: PCG on the same systems"),
                );
            }
            (_, main, _) => {
                let _ = writeln!(s, "### Every run (δ sweep: Fig {fig})\n");
                let sweep_plot = self.plot_sweep(
                    Some(&pcg),
                    &sweep,
                    &format!("{upper}: δ sweep ({})", self.mode_note("paper sizes")),
                    &sweep_png,
                );
                let mut all: Vec<RunResult> = vec![pcg, direct];
                all.extend(main);
                all.extend(sweep.into_iter().map(|(_, r)| r));
                s.push_str(&solver_table_with(&all, label));
                figure(
                    &mut s,
                    sweep_plot,
                    &sweep_png,
                    &format!("{caption}; dashed: PCG"),
                );
            }
        }

        let files: Vec<&str> = pcg_h5
            .iter()
            .chain(best_h5.iter())
            .map(String::as_str)
            .collect();
        let name = format!("{figs}_iterations.png");
        figure(
            &mut s,
            self.plot(&files, figs, &[("iterations.png", &name)]),
            &name,
            &format!(
                "{}: iterations per system, PCG against SRKS-explicit of the table above",
                if problem == "pa" {
                    "Fig 9"
                } else {
                    "Fig 10 (per system)"
                }
            ),
        );
        let _ = writeln!(
            s,
            "\nWhere we differ: our IC(ξ) is not the paper's IC(1e-8) (difference 3), so \
             PCG's first-system count and the cost of one iteration against one \
             preconditioner application differ; the broken-bond sequence is ours \
             (differences 1–2); times are of this machine (difference 4).{}",
            if self.quick.get() {
                " In quick mode the lattice is far smaller and the run far shorter than the \
                 paper's, so the first-system count, the Ritz vectors kept and the ratios are \
                 smaller; the trend over δ is what to compare."
            } else {
                ""
            }
        );
        s
    }

    // ---------------------------------------------------------------- timing

    /// PCG against SRKS-explicit (at the paper's δ) on the first systems of PA and PB,
    /// for times to compare: with `--jobs 1` each run has the machine to itself.
    fn timing(&self) -> String {
        let mut s = String::from(
            "## Times of PCG and SRKS-explicit alone: PA and PB, first systems

",
        );
        s.push_str(
            "The full-size runs of Tables 3 and 4 take hours; those that ran beside other \
             runs say so under their title, and their times are not comparable. These runs \
             are the first systems of the same problems with the same settings; run with \
             `--jobs 1`, each has the machine to itself. Per iteration = solve time / total \
             iterations (it includes each system's set-up).\n\n",
        );
        s.push_str(
            "| problem | solver | systems | total iterations | Ritz vectors | wall (s) | solve (s) \
             | per iteration (ms) | iterations PCG/solver | time PCG/solver | paper: iterations | paper: time | command |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for (i, (problem, delta, paper)) in [
            ("pa", "1e-10", ("3.25", "2.61")),
            ("pb", "1e-5", ("2.87", "2.20")),
        ]
        .into_iter()
        .enumerate()
        {
            let extra = self.sizes().timing[i];
            let pb = ["--problem", problem];
            let pcg = self.run(&pb, "pcg", extra, "timing", &format!("{problem}-pcg"));
            let mut args = vec!["--delta", delta];
            args.extend_from_slice(extra);
            let srks = self.run(
                &pb,
                "srks-explicit",
                &args,
                "timing",
                &format!("{problem}-srks-explicit"),
            );
            let srks_label = format!("SRKS-explicit δ = {delta}");
            for (r, label, paper) in [(&pcg, "PCG", ("", "")), (&srks, srks_label.as_str(), paper)]
            {
                let row = &r.row;
                let both = pcg.ok() && r.ok();
                let vs_pcg = |a: f64, b: f64| if both { ratio(a, b, 2) } else { "–".into() };
                let _ = writeln!(
                    s,
                    "| {} | {label} | {} | {} | {} | {:.2} | {:.2} | {} | {} | {} | {} | {} | `{}` |",
                    problem.to_uppercase(),
                    int(row.steps),
                    int(row.total_iterations),
                    int(row.ritz_vectors),
                    row.wall_s,
                    row.solve_s,
                    sig4(1e3 * row.solve_s / row.total_iterations),
                    vs_pcg(pcg.row.total_iterations, row.total_iterations),
                    vs_pcg(pcg.row.wall_s, row.wall_s),
                    paper.0,
                    paper.1,
                    r.inv.cmd
                );
            }
        }
        s.push_str(
            "\nThe paper's ratios are over whole runs (PA to failure, PB's first 100 \
             systems); over a run's first systems the first solve, which SRKS cannot \
             shorten, weighs more.\n",
        );
        s
    }

    // ---------------------------------------------------------------- crack pictures

    fn cracks(&self) -> String {
        let mut s = String::from("## Crack pictures (Figs 4–5)\n\n");
        s.push_str(
            "Each problem run until the specimen fails (or the step limit in the command), \
             with the cheapest exact solver; the picture is the final state drawn by \
             `crack plot` (3D: an x–z side view of the broken facets).\n\n",
        );
        s.push_str(
            "| problem | solver | systems | broken bonds | wall (s) | status | command |\n|---|---|---|---|---|---|---|\n",
        );
        let mut pictures = Vec::new();
        for (p, (extra, solver)) in [
            ("p0", self.sizes().crack_p0),
            ("pa", self.sizes().crack_pa),
            ("pb", self.sizes().crack_pb),
        ] {
            let r = self.run(&["--problem", p], solver, extra, "cracks", p);
            let _ = writeln!(
                s,
                "| {} | {solver} | {} | {} | {:.2} | {} | `{}` |",
                p.to_uppercase(),
                int(r.row.steps),
                int(r.inv.num("broken_bonds")),
                r.row.wall_s,
                r.row.status,
                r.inv.cmd
            );
            pictures.push((p, r));
        }
        for (p, r) in &pictures {
            if !r.ok() {
                continue;
            }
            let crack = format!("{p}_crack.png");
            let fd = format!("{p}_force_displacement.png");
            let res = self.plot(
                &[r.h5.as_str()],
                &format!("{p}-crack"),
                &[("crack.png", &crack), ("force_displacement.png", &fd)],
            );
            let ok = res.is_ok();
            figure(
                &mut s,
                res,
                &crack,
                &format!("{}: crack at the end of the run", p.to_uppercase()),
            );
            if ok {
                let _ = writeln!(
                    s,
                    "![{}: force–displacement](figures/{fd})\n",
                    p.to_uppercase()
                );
            }
        }
        s.push_str(
            "Where we differ: the paper shows PA's final crack from the bottom of the beam \
             and PB's macrocrack initiation; our crack paths are those of our mesh \
             realisation and material (differences 1–2).\n",
        );
        s
    }
}

/// Said when no SRKS run of a problem kept a Ritz vector.
const ZERO_RITZ: &str = "**Warning: SRKS kept no Ritz vector** in the SRKS runs of this problem \
     (recycled vectors = 0), so SRKS-explicit here is PCG plus the cost of its Ritz \
     analysis and its iteration ratio is 1. This is a defect of the Ritz selection in \
     `krylov-recycle` at this revision, not the paper's behaviour (it keeps 14 vectors on PA, \
     38 on PB); the comparison is to be rerun once it is fixed.\n\n";

/// The paper's best results for one of PA, PB.
struct Paper {
    pcg_first: &'static str,
    pcg_min: &'static str,
    pcg_its: &'static str,
    srks_ritz: &'static str,
    srks_min: &'static str,
    srks_its: &'static str,
    time_ratio: &'static str,
    its_ratio: &'static str,
    delta: &'static str,
    scope: &'static str,
}

fn solver_table(results: &[RunResult]) -> String {
    solver_table_with(results, |r| r.row.solver.clone())
}

/// Solver rows with ratios to the first successful PCG row.
fn solver_table_with(results: &[RunResult], label: impl Fn(&RunResult) -> String) -> String {
    let mut s = String::from(
        "| solver | systems | total iterations | 1st-system iterations | recycled vectors | wall (s) \
         | solve (s) | IC (s) | max ‖f−Ku‖/‖f‖ | iterations PCG/solver | time PCG/solver | status | command |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let pcg = results.iter().find(|r| r.row.solver == "pcg" && r.ok());
    for r in results {
        let row = &r.row;
        let (ir, tr) = match pcg {
            Some(p) if r.ok() => (
                if row.total_iterations > 0.0 {
                    ratio(p.row.total_iterations, row.total_iterations, 2)
                } else {
                    "–".into()
                },
                ratio(p.row.wall_s, row.wall_s, 2),
            ),
            _ => ("–".into(), "–".into()),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.1e} | {ir} | {tr} | {} | `{}` |",
            label(r),
            int(row.steps),
            int(row.total_iterations),
            int(row.first_system_iterations),
            int(row.ritz_vectors),
            row.wall_s,
            row.solve_s,
            row.precond_s,
            row.max_rel_residual,
            row.status,
            r.inv.cmd
        );
    }
    s
}

/// Appends a figure (or the reason it is missing) with the command that drew it.
fn figure(s: &mut String, plot: Result<String, String>, file: &str, caption: &str) {
    match plot {
        Ok(cmd) => {
            let _ = writeln!(
                s,
                "\n![{caption}](figures/{file})\n\n*{caption}* — `{cmd}`\n"
            );
        }
        Err(e) => {
            let _ = writeln!(s, "\n*{caption}: not drawn ({e}).*\n");
        }
    }
}

/// The command cell of a table; a failed command says so.
fn cmd_cell(inv: &Invocation) -> String {
    match &inv.error {
        None => inv.cmd.clone(),
        Some(e) => format!("{}` failed: `{e}", inv.cmd),
    }
}

/// `crack ARGS` as shown in the report, each word quoted as the shell needs it.
fn command_line(args: &[String]) -> String {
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

/// Four significant digits, as the paper prints its fill ratios (0.1680, 0.008698).
fn sig4(x: f64) -> String {
    if !(x.is_finite() && x > 0.0) {
        return "–".into();
    }
    let digits = (3 - x.log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

/// An integer-valued count, or `–` when missing.
fn int(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.0}")
    } else {
        "–".into()
    }
}

/// `a / b` with `digits` decimals, or `–` when undefined.
fn ratio(a: f64, b: f64, digits: usize) -> String {
    let q = a / b;
    if q.is_finite() && b != 0.0 {
        format!("{q:.digits$}")
    } else {
        "–".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_ratios_format_missing_values_as_dashes() {
        assert_eq!(int(12288.0), "12288");
        assert_eq!(int(f64::NAN), "–");
        assert_eq!(ratio(12367.0, 8139.0, 2), "1.52");
        assert_eq!(ratio(1.0, 0.0, 2), "–");
        assert_eq!(ratio(f64::NAN, 2.0, 2), "–");
        assert_eq!(sig4(0.16798), "0.1680");
        assert_eq!(sig4(0.0086966), "0.008697");
        assert_eq!(sig4(f64::NAN), "–");
    }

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
