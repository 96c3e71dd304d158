//! PB to failure (`pb-failure`): the paper's 3D tension test run until the specimen breaks,
//! made in as many pieces as it takes ([`crate::pieces`]), and its section of
//! `docs/results.md`.
//!
//! At the paper's size the run is some 14 000 systems of 384 000 dofs, hours on two threads,
//! so it outlasts a sitting: a stopped reproduction leaves the result file at its last
//! checkpoint and the journal of its pieces beside it, and the same command continues it.
//! Every number of the section comes from the finished result file (read by
//! `examples/result_steps.rs`, since xtask itself does not link HDF5) or from the journal,
//! so it is the same whatever the number of pieces, except the wall time and the memory,
//! which are the sum and the largest of the pieces' own.
//!
//! [`collect`] runs the pieces and the commands that draw and export the result;
//! [`section`] writes the section from what they gave, and runs nothing.
//!
//! # References
//! S. Gavoille, A. Delaplace, C. Rey, "Application of a recycling Krylov subspace strategy
//! for discrete element method applied to brittle crack problems", European Journal of
//! Computational Mechanics 18 (2009) 647–667, doi:10.3166/EJCM.18.647-667: §2.3.3 and Fig 5
//! (the test and its crack), §4.2 (the number of systems to failure).

use std::fmt::Write as _;
use std::path::Path;

use super::command_line;
use super::sections::{figure, grouped, mode_note};
use crate::json::{json_num, json_text};
use crate::paper::Paper;
use crate::pieces::{Journal, Outcome, PieceRun, finished};
use crate::run_cache::execute;

/// The step's name, as `--only` and `--full` take it.
pub(super) const STEP: &str = "pb-failure";

/// §4.2: "The failure of the cube is obtained after n_rupt ≈ 14000 ruptures of bonds, so one
/// has to solve around 14000 linear systems of 384 000 dof before failure."
const PAPER_SYSTEMS: f64 = 14_000.0;

/// §2.3.3: "Total failure is obtained with a large number of broken fibers
/// (n_rupt ≈ 1600 × n̄c/2, where n̄c ≈ 16 is the average number of connections per
/// particle in 3D)": the particles of one cross-section (40 × 40) times half a particle's
/// bonds.
const PAPER_CONNECTIVITY: f64 = 16.0;

/// Names of the section's figures in `docs/figures/`.
const FD_PNG: &str = "pb_failure_force_displacement.png";
const TIME_PNG: &str = "pb_failure_time_per_system.png";

/// One row of `/steps`: the fields the section uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Step {
    pub(super) force: f64,
    pub(super) displacement: f64,
    pub(super) iterations: f64,
    pub(super) solve_time: f64,
    /// Of `solve_time`: absorbing the broken bond in the factor (`/steps/update_time`).
    pub(super) update_time: f64,
    /// `/steps/criterion_time` and `/steps/step_time`.
    pub(super) criterion_time: f64,
    pub(super) step_time: f64,
}

/// What `result_steps` printed about a result file.
#[derive(Debug, Default, Clone, PartialEq)]
pub(super) struct Records {
    meta: Vec<(String, String)>,
    pub(super) steps: Vec<Step>,
    /// Of each broken bond of `/final/broken`: its facet centroid along the loading axis
    /// and the normal's absolute component along it.
    pub(super) broken: Vec<(f64, f64)>,
}

impl Records {
    /// Reads `result_steps`' output.
    ///
    /// # Errors
    /// A line that is not one of its three kinds, or a value that is not a number.
    pub(super) fn parse(text: &str) -> Result<Records, String> {
        let mut r = Records::default();
        for (n, line) in text.lines().enumerate() {
            let f: Vec<&str> = line.split('\t').collect();
            let num = |i: usize| -> Result<f64, String> {
                f.get(i)
                    .and_then(|v| v.parse().ok())
                    .ok_or_else(|| format!("line {}: `{line}`: field {i} is not a number", n + 1))
            };
            match f[0] {
                "meta" if f.len() == 3 => r.meta.push((f[1].into(), f[2].into())),
                "step" if f.len() == 10 => r.steps.push(Step {
                    force: num(2)?,
                    displacement: num(3)?,
                    iterations: num(4)?,
                    solve_time: num(5)?,
                    update_time: num(7)?,
                    criterion_time: num(8)?,
                    step_time: num(9)?,
                }),
                "broken" if f.len() == 4 => r.broken.push((num(2)?, num(3)?)),
                _ => return Err(format!("line {}: unexpected `{line}`", n + 1)),
            }
        }
        Ok(r)
    }

    /// A `meta` value ("" when absent).
    pub(super) fn meta(&self, key: &str) -> &str {
        self.meta
            .iter()
            .find(|(k, _)| k == key)
            .map_or("", |(_, v)| v.as_str())
    }

    fn meta_num(&self, key: &str) -> f64 {
        self.meta(key).parse().unwrap_or(f64::NAN)
    }

    /// Index (0-based) of the step with the largest force.
    fn peak(&self) -> Option<usize> {
        let mut best: Option<usize> = None;
        for (i, st) in self.steps.iter().enumerate() {
            if best.is_none_or(|b| st.force > self.steps[b].force) {
                best = Some(i);
            }
        }
        best
    }
}

/// Median and quartiles of `values`: linear interpolation between the order statistics
/// (Hyndman & Fan's type 7, numpy's default). `None` when empty.
pub(super) fn quartiles(values: &[f64]) -> Option<[f64; 3]> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let at = |p: f64| {
        let h = p * (v.len() - 1) as f64;
        let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
        v[lo] + (h - lo as f64) * (v[hi] - v[lo])
    };
    Some([at(0.25), at(0.5), at(0.75)])
}

/// Where a reproduction keeps the step's files.
#[derive(Debug)]
pub(super) struct Layout<'a> {
    /// `crack` and `result_steps`.
    pub(super) crack: &'a Path,
    pub(super) result_steps: &'a Path,
    /// Directory of the result file, its plots and VTK files, relative to the root.
    pub(super) dir: String,
    /// Where the section's PNGs are copied (`docs/figures/`).
    pub(super) figures: &'a Path,
    /// Code key of the pieces' journal.
    pub(super) key: Option<&'a str>,
}

/// Everything the section shows, from the commands of [`collect`].
#[derive(Debug)]
pub(super) struct FailureReport {
    pub(super) quick: bool,
    /// `cells` of the run, as `40×40×40`, and their values.
    pub(super) cells: Vec<u64>,
    pub(super) checkpoint_every: String,
    /// The run's command and result file.
    pub(super) cmd: String,
    pub(super) h5: String,
    /// The pieces, or why the run could not be made.
    pub(super) journal: Result<Journal, String>,
    /// The last piece ended the run (not a failed piece, not one stopped short of it).
    pub(super) ended: bool,
    /// The result file's records, or why they could not be read.
    pub(super) records: Result<Records, String>,
    /// `crack plot`'s command and the crack PNGs kept (in `docs/figures/`), or the error.
    pub(super) plot: Result<(String, Vec<String>), String>,
    /// `result_steps`' command that drew the time per system.
    pub(super) time_plot: Result<String, String>,
    /// `crack vtk`'s command, what it printed, and its directory.
    pub(super) vtk: Result<(String, String, String), String>,
}

/// The `crack run` arguments of the step: PB with `direct-update` on two threads.
pub(super) fn run_args(extra: &[&str], checkpoint_every: &str, h5: &str) -> Vec<String> {
    let mut args: Vec<String> = [
        "run",
        "--problem",
        "pb",
        "--solver",
        "direct-update",
        "--threads",
        "2",
        "--checkpoint-every",
        checkpoint_every,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    args.extend(extra.iter().map(|s| s.to_string()));
    args.extend(["--json".into(), "--out".into(), h5.into()]);
    args
}

/// Runs (or continues) the run of `args` and, once it is over, draws and exports it.
/// `limit` stops this piece after that many systems (tests); `fresh` starts over.
pub(super) fn collect(
    layout: &Layout,
    args: &[String],
    quick: bool,
    fresh: bool,
    limit: Option<usize>,
) -> FailureReport {
    let h5 = args
        .iter()
        .position(|a| a == "--out")
        .and_then(|i| args.get(i + 1))
        .cloned()
        .unwrap_or_default();
    let value = |flag: &str| {
        let i = args.iter().position(|a| a == flag)?;
        args.get(i + 1).cloned()
    };
    let cells = value("--cells")
        .map(|c| c.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_default();
    let cmd = command_line(args);
    let run = PieceRun {
        crack: layout.crack,
        h5: &h5,
        cmd: &cmd,
        args,
        key: layout.key,
    };
    let journal = run.run(fresh, limit);
    let target = run.target();
    let ended = journal
        .as_ref()
        .is_ok_and(|j| j.last_json().is_some_and(|json| finished(json, target)));
    let not_run = |what: &str| format!("{what}: the run has not ended");
    let mut report = FailureReport {
        quick,
        cells,
        checkpoint_every: value("--checkpoint-every").unwrap_or_default(),
        cmd,
        h5: h5.clone(),
        journal,
        ended,
        records: Err(not_run("no records")),
        plot: Err(not_run("not drawn")),
        time_plot: Err(not_run("not drawn")),
        vtk: Err(not_run("not written")),
    };
    if ended {
        match records(layout, &h5) {
            Ok((rec, cmd)) => {
                report.records = Ok(rec);
                report.time_plot = Ok(cmd);
            }
            Err(e) => {
                report.time_plot = Err(e.clone());
                report.records = Err(e);
            }
        }
        report.plot = plot(layout, &h5);
        report.vtk = vtk(layout, &h5);
    }
    report
}

/// `result_steps` on the result file: its records, and the time per system drawn.
fn records(layout: &Layout, h5: &str) -> Result<(Records, String), String> {
    let png = layout.figures.join(TIME_PNG);
    let args: Vec<String> = vec![
        "--in".into(),
        h5.into(),
        "--time-png".into(),
        png.display().to_string(),
        "--title".into(),
        "PB to failure: solve time per system".into(),
    ];
    let shown = format!(
        "cargo run --release -p xtask --example result_steps --features result-steps -- \
         --in {h5} --time-png docs/figures/{TIME_PNG}"
    );
    eprintln!("$ {shown}");
    let out = std::process::Command::new(layout.result_steps)
        .args(&args)
        .current_dir(crate::root())
        .output()
        .map_err(|e| format!("cannot run {}: {e}", layout.result_steps.display()))?;
    if !out.status.success() {
        return Err(format!(
            "`{shown}` failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    let records = Records::parse(&String::from_utf8_lossy(&out.stdout))?;
    Ok((records, shown))
}

/// `crack plot` of the result file; keeps its force–displacement curve and every
/// `crack*.png` it drew (3D: the picture of the broken facets and any cuts through it).
fn plot(layout: &Layout, h5: &str) -> Result<(String, Vec<String>), String> {
    let dir = format!("{}/plots", layout.dir);
    let args: Vec<String> = ["plot", "--in", h5, "--out", &dir]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let cmd = command_line(&args);
    eprintln!("$ {cmd}");
    execute(layout.crack, &args).map_err(|e| format!("`{cmd}` failed: {e}"))?;
    let from = crate::root().join(&dir);
    let copy = |drawn: &str, kept: &str| {
        std::fs::copy(from.join(drawn), layout.figures.join(kept))
            .map(|_| ())
            .map_err(|e| format!("{}/{drawn}: {e}", from.display()))
    };
    copy("force_displacement.png", FD_PNG)?;
    let mut cracks: Vec<String> = std::fs::read_dir(&from)
        .map_err(|e| format!("{}: {e}", from.display()))?
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with("crack") && n.ends_with(".png"))
        .collect();
    cracks.sort();
    let mut kept = Vec::new();
    for drawn in cracks {
        let name = format!("pb_failure_{drawn}");
        copy(&drawn, &name)?;
        kept.push(name);
    }
    Ok((cmd, kept))
}

/// `crack vtk` of the result file: its command, its report line and its directory.
fn vtk(layout: &Layout, h5: &str) -> Result<(String, String, String), String> {
    let dir = format!("{}/vtk", layout.dir);
    let args: Vec<String> = ["vtk", "--in", h5, "--out", &dir]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let cmd = command_line(&args);
    eprintln!("$ {cmd}");
    let line = execute(layout.crack, &args).map_err(|e| format!("`{cmd}` failed: {e}"))?;
    Ok((cmd, line, dir))
}

/// `x` with five significant digits in scientific notation, `–` when not finite.
fn sci(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.4e}")
    } else {
        "–".into()
    }
}

/// Seconds with `decimals` decimals, `–` when not finite.
fn secs(x: f64, decimals: usize) -> String {
    if x.is_finite() {
        format!("{x:.decimals$}")
    } else {
        "–".into()
    }
}

/// The section `## PB to failure` from what [`collect`] gathered.
pub(super) fn section(paper: &Paper, r: &FailureReport) -> String {
    let mut s = String::from("## PB to failure\n\n");
    intro(&mut s, paper, r);
    let journal = match &r.journal {
        Ok(j) => j,
        Err(e) => {
            let _ = writeln!(s, "**The run could not be made:** {e}\n");
            return s;
        }
    };
    match (&r.records, journal.last_json().filter(|_| r.ended)) {
        (Ok(rec), Some(json)) => {
            table(&mut s, r, journal, rec, json);
            pieces(&mut s, journal);
            figures(&mut s, r);
            paraview(&mut s, r);
            against_paper(&mut s, paper, r, rec);
        }
        (Err(e), Some(_)) => {
            pieces(&mut s, journal);
            let _ = writeln!(s, "**The result file could not be read:** {e}\n");
        }
        (_, None) => {
            pieces(&mut s, journal);
            let status = journal.last_json().map(|j| json_text(j, "status"));
            let why = match (journal.last_error(), status) {
                (Some(e), _) => format!("the last piece failed: {e}"),
                (None, Some(st)) => format!("the last piece ended with `{st}`"),
                (None, None) => "the last piece was stopped".into(),
            };
            let _ = writeln!(
                s,
                "**The run has not ended:** {why}. The same command continues it.\n"
            );
        }
    }
    s
}

/// What ran, and the commands that make and continue it.
fn intro(s: &mut String, paper: &Paper, r: &FailureReport) {
    let sides = if r.cells.is_empty() {
        paper.lattice.pb.clone()
    } else {
        r.cells.clone()
    };
    let size = super::sections::cells(&sides);
    let _ = writeln!(
        s,
        "PB, the paper's tension test on a cube (§2.3.3, Fig 5: the top face z = max pulled \
         along z, the bottom face held), {size} cells ({}), loaded by elastic prediction until \
         the specimen fails, with `direct-update` (the sparse Cholesky factor of K⁰, updated \
         for each broken bond: every system solved exactly) on two threads:\n\n`{}`\n",
        mode_note(r.quick, "the paper's size"),
        r.cmd
    );
    let _ = writeln!(
        s,
        "To make it: `cargo xtask reproduce --full {STEP}` (the paper's size: hours, and \
         several GiB for the factor; the table gives what this run took); \
         `cargo xtask reproduce --quick --only {STEP}` makes it at the quick size in seconds. \
         A stopped reproduction (Ctrl-C, a closed terminal, a killed process) loses at most \
         the systems since the result file's last checkpoint (every {} systems): issuing \
         the same command again continues the run from there with `crack run --resume {}`, \
         as often as it takes, and `{}.pieces` beside it lists the pieces. `--fresh` \
         starts the run over. Every count, force and per-system time below is read from \
         the finished result file: the same bonds break in the same order for any number \
         of pieces, and the forces agree to rounding (a resumed `direct-update` piece does \
         not reach the factor by the same updates: about 1e-10 relative on PB at 8³); the \
         wall time is \
         the sum of the pieces' own times (each includes its own set-up: a resumed piece \
         factorises K again and replays the stored breaks) and the peak memory the largest \
         of the pieces'.\n",
        r.checkpoint_every, r.h5, r.h5
    );
}

/// Medians over the systems after the first (whose solve is the factorisation) of the
/// step's parts: the factor's update (sweep and fused forward substitution), the rest of
/// the solve (the backward substitution), the criterion, and the rest of the step.
fn split(steps: &[Step]) -> String {
    let later = steps.get(1..).unwrap_or_default();
    let med = |f: &dyn Fn(&Step) -> f64| {
        let v: Vec<f64> = later.iter().map(f).collect();
        quartiles(&v).map_or(f64::NAN, |q| q[1])
    };
    format!(
        "update {} s + rest of the solve {} s + criterion {} s + other {} s; step {} s",
        secs(med(&|s| s.update_time), 4),
        secs(med(&|s| s.solve_time - s.update_time), 4),
        secs(med(&|s| s.criterion_time), 4),
        secs(med(&|s| s.step_time - s.solve_time - s.criterion_time), 4),
        secs(med(&|s| s.step_time), 4),
    )
}

/// The table of the run's numbers.
fn table(s: &mut String, r: &FailureReport, journal: &Journal, rec: &Records, json: &str) {
    let n = rec.steps.len();
    let times: Vec<f64> = rec.steps.iter().map(|st| st.solve_time).collect();
    let q = quartiles(&times).unwrap_or([f64::NAN; 3]);
    let peak = rec.peak();
    let p = peak.map(|i| rec.steps[i]);
    let last = rec.steps.last();
    let wall = journal.wall_s();
    let _ = writeln!(
        s,
        "| quantity | ours | paper |\n|---|---|---|\n\
         | systems to failure | {n} | ≈{} (§4.2) |\n\
         | how the run ended | {} | |\n\
         | broken bonds | {} | |\n\
         | peak force | {} at system {} (imposed displacement {}) | |\n\
         | force at the last system | {} | |\n\
         | wall time | {} s ({} h): the sum of {} own times{} | |\n\
         | solve time per system | median {} s, quartiles {} s and {} s; {} s in all | |\n\
         | time per system, split (medians) | {} | |\n\
         | iterations per system | {} in all (0 for an exact solve) | |\n\
         | peak memory | {} MiB (the largest of the pieces') | |\n",
        grouped(PAPER_SYSTEMS as u64),
        rec.meta("status"),
        rec.broken.len(),
        sci(p.map_or(f64::NAN, |p| p.force)),
        peak.map_or("–".into(), |i| (i + 1).to_string()),
        sci(p.map_or(f64::NAN, |p| p.displacement)),
        sci(last.map_or(f64::NAN, |l| l.force)),
        secs(wall, 1),
        secs(wall / 3600.0, 2),
        match journal.pieces.len() {
            1 => "the one piece's".to_string(),
            k => format!("the {k} pieces'"),
        },
        if journal.redone_s() > 0.0 {
            format!(
                ", {} s of them redone after interruptions",
                secs(journal.redone_s(), 1)
            )
        } else {
            String::new()
        },
        secs(q[1], 4),
        secs(q[0], 4),
        secs(q[2], 4),
        secs(times.iter().sum(), 1),
        split(&rec.steps),
        rec.steps.iter().map(|st| st.iterations).sum::<f64>(),
        secs(journal.peak_mib(), 0),
    );
    let _ = writeln!(
        s,
        "Systems, broken bonds, forces and solve times: the result file `{}` (`/steps`, \
         `/final/broken`); the last piece's summary says {} systems, status `{}`.\n",
        r.h5,
        json_num(json, "steps"),
        json_text(json, "status")
    );
}

/// The table of the pieces.
fn pieces(s: &mut String, journal: &Journal) {
    s.push_str(
        "| piece | command | ended | own wall time (s) | redone (s) | peak memory (MiB) |\n\
         |---|---|---|---|---|---|\n",
    );
    for (i, p) in journal.pieces.iter().enumerate() {
        let (ended, redone) = match &p.outcome {
            Outcome::Running => ("still running".to_string(), 0.0),
            Outcome::Interrupted { redone_s } => ("interrupted".to_string(), *redone_s),
            Outcome::Done { json } => (json_text(json, "status"), 0.0),
            Outcome::Failed { error } => (format!("failed: {error}"), 0.0),
        };
        let _ = writeln!(
            s,
            "| {} | `{}` | {ended} | {} | {} | {} |",
            i + 1,
            p.cmd,
            secs(p.own_s, 1),
            secs(redone, 1),
            secs(p.peak_mib(), 0)
        );
    }
    s.push('\n');
}

/// The force–displacement curve, the time per system and the crack pictures.
fn figures(s: &mut String, r: &FailureReport) {
    let plot_cmd = r
        .plot
        .as_ref()
        .map(|(c, _)| c.clone())
        .map_err(Clone::clone);
    figure(
        s,
        plot_cmd,
        FD_PNG,
        "PB to failure: force against imposed displacement",
    );
    figure(
        s,
        r.time_plot.clone(),
        TIME_PNG,
        "PB to failure: solve time of each system (`/steps/solve_time`)",
    );
    if let Ok((cmd, cracks)) = &r.plot {
        for png in cracks {
            let what = png
                .trim_start_matches("pb_failure_")
                .trim_end_matches(".png");
            figure(
                s,
                Ok(cmd.clone()),
                png,
                &format!("PB to failure: the final crack ({what})"),
            );
        }
    }
}

/// The VTK series and how to open it.
fn paraview(s: &mut String, r: &FailureReport) {
    s.push_str("### The final crack in ParaView\n\n");
    match &r.vtk {
        Ok((cmd, line, dir)) => {
            let _ = writeln!(
                s,
                "`{cmd}`: {line}. In ParaView, *File → Open* `{dir}/crack.pvd` and *Apply*: \
                 each broken bond is a facet (a hexagon of the facet's area in its plane), \
                 and the time slider steps through the crack's growth (frame K: the bonds \
                 broken in the first K systems; the last frame is the final crack, also in \
                 `cracks.vtu`). Colour by `break_step` to see the order of the breaks. Open \
                 `bonds.vtu` (the intact bonds) or `particles.vtu` beside it, with a low \
                 opacity, for the specimen around the crack; `particles.vtu` has the final \
                 `displacement` (*Warp By Vector*) and `fragment` (0: the largest piece).\n"
            );
        }
        Err(e) => {
            let _ = writeln!(s, "*Not written: {e}.*\n");
        }
    }
}

/// Particles of one cross-section normal to the last axis (one per cell), NaN without one.
fn cross_section(sides: &[u64]) -> f64 {
    match sides.split_last() {
        Some((_, rest)) if !rest.is_empty() => rest.iter().product::<u64>() as f64,
        _ => f64::NAN,
    }
}

/// The comparison with the paper's description of PB, from the measured numbers.
fn against_paper(s: &mut String, paper: &Paper, r: &FailureReport, rec: &Records) {
    let n = rec.steps.len() as f64;
    let (particles, bonds) = (rec.meta_num("particles"), rec.meta_num("bonds"));
    let connectivity = 2.0 * bonds / particles;
    let sides = if r.cells.is_empty() {
        &paper.lattice.pb
    } else {
        &r.cells
    };
    let section = cross_section(sides);
    let paper_section = cross_section(&paper.lattice.pb);
    let peak = rec.peak().map_or(f64::NAN, |i| (i + 1) as f64);
    let z: Vec<f64> = rec.broken.iter().map(|b| b.0).collect();
    let band = quartiles(&z).unwrap_or([f64::NAN; 3]);
    let height = rec.meta_num("axis_max") - rec.meta_num("axis_min");
    let normal = rec.broken.iter().map(|b| b.1).sum::<f64>() / rec.broken.len() as f64;
    let _ = writeln!(
        s,
        "### Against the paper\n\n\
         The paper (§2.3.3, Fig 5): after a first stage of distributed damage, a macrocrack \
         appears through the sample, perpendicular to the loading direction; failure comes \
         after n_rupt ≈ {} broken bonds (§4.2), near its estimate {} × n̄c/2 = {} with \
         n̄c ≈ {PAPER_CONNECTIVITY} bonds per particle (one cross-section's particles times \
         half a particle's bonds).\n\n\
         Ours: {} systems to failure, {} times the paper's count{}. Our lattice has \
         n̄c = {:.2} bonds per particle, so the paper's estimate for it is {} × {:.2}/2 = {:.0} \
         ({:.2} times our count). The peak force comes at system {} of {} ({:.0} % of the \
         run). The broken facets' normals have a mean |n_z| of {:.2} (1 for \
         facets perpendicular to the load, 0.5 for normals spread evenly over the sphere). \
         Half of the broken facets lie between z = {:.2} and z = {:.2}, a band {:.2} cells \
         thick in a specimen whose nuclei span {:.2} cells (damage spread evenly along z \
         would give half of it, {:.2}).\n",
        grouped(PAPER_SYSTEMS as u64),
        paper_section,
        paper_section * PAPER_CONNECTIVITY / 2.0,
        n,
        secs(n / PAPER_SYSTEMS, 2),
        if r.quick {
            " (quick mode: a far smaller lattice, so far fewer systems)"
        } else {
            ""
        },
        connectivity,
        section,
        connectivity,
        section * connectivity / 2.0,
        section * connectivity / 2.0 / n,
        peak,
        n,
        100.0 * peak / n,
        normal,
        band[0],
        band[2],
        band[2] - band[0],
        height,
        height / 2.0,
    );
    s.push_str(
        "Where we differ: our lattice realisation and material (differences 1–2) give \
         another sequence of broken bonds. The paper does not say how it tells that the cube \
         has failed; our run ends with the status of the table above (`failed: ...`: a \
         break has cut the loaded face from the supports).\n",
    );
}

impl super::Repro {
    /// The `pb-failure` step: PB run to failure in pieces, drawn, exported and described.
    pub(super) fn pb_failure(&self) -> String {
        let (extra, every) = self.sizes().pb_failure;
        let dir = format!("{}/{STEP}", self.out());
        let h5 = format!("{dir}/pb.h5");
        let args = run_args(extra, every, &h5);
        if self.plan.borrow().is_some() {
            // Its pieces run on two threads and outlast any pool: the report pass runs them.
            return String::from("## PB to failure\n\nplanned\n");
        }
        let _ = std::fs::create_dir_all(crate::root().join(&dir));
        let result_steps = match crate::build_result_steps() {
            Ok(p) => p,
            Err(e) => return format!("## PB to failure\n\n**Not made:** {e}.\n"),
        };
        let figures = crate::root().join("docs/figures");
        let layout = Layout {
            crack: &self.crack,
            result_steps: &result_steps,
            dir,
            figures: &figures,
            key: self.cache.key(),
        };
        let before = crate::pieces::Journal::load(&h5).map_or(0, |j| j.pieces.len());
        let report = collect(&layout, &args, self.quick.get(), self.cache.fresh(), None);
        if let Ok(j) = &report.journal {
            let mut st = self.stats.borrow_mut();
            if j.pieces.len() > before || self.cache.fresh() {
                st.ran += 1;
            } else {
                st.reused += 1;
            }
            st.wall_s += j.wall_s();
            st.jobs = st.jobs.max(1);
        }
        section(&self.paper, &report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::root;

    #[test]
    fn quartiles_interpolate_between_order_statistics() {
        // numpy.percentile([4, 1, 3, 2], [25, 50, 75]) = 1.75, 2.5, 3.25.
        assert_eq!(quartiles(&[4.0, 1.0, 3.0, 2.0]), Some([1.75, 2.5, 3.25]));
        assert_eq!(quartiles(&[7.0]), Some([7.0; 3]));
        assert_eq!(quartiles(&[]), None);
    }

    #[test]
    fn records_that_are_not_result_steps_output_are_an_error() {
        let good = "meta\tstatus\tfailed: x\nstep\t0\t1.5\t0.25\t0\t0.01\t1\t0.0\t0.002\t0.02\nbroken\t3\t2.5\t0.75\n";
        let r = Records::parse(good).unwrap();
        assert_eq!(r.meta("status"), "failed: x");
        assert_eq!(r.steps[0].force, 1.5);
        assert_eq!(r.steps[0].criterion_time, 0.002);
        assert_eq!(r.broken, vec![(2.5, 0.75)]);
        let bad = Records::parse("step\t0\tforce?\t0.25\t0\t0.01\t1\t0\t0\t0\n").unwrap_err();
        assert!(
            bad.contains("line 1") && bad.contains("not a number"),
            "{bad}"
        );
        assert!(Records::parse("garbage\n").is_err());
    }

    /// The release `crack` and `result_steps`, built once for the tests.
    fn tools() -> &'static (std::path::PathBuf, std::path::PathBuf) {
        static TOOLS: std::sync::OnceLock<(std::path::PathBuf, std::path::PathBuf)> =
            std::sync::OnceLock::new();
        TOOLS.get_or_init(|| {
            let crack = crate::build_crack().expect("crack builds");
            let steps = crate::build_result_steps().expect("result_steps builds");
            (crack, steps)
        })
    }

    /// PB at 8×8×8 to failure in `name`, with this piece stopped after `limit` systems.
    fn quick_run(name: &str, limit: Option<usize>, fresh: bool) -> FailureReport {
        let (crack, steps) = tools();
        let dir = format!("target/xtask-pb-failure-test/{name}");
        std::fs::create_dir_all(root().join(&dir)).unwrap();
        let figures = root().join(&dir);
        let layout = Layout {
            crack,
            result_steps: steps,
            dir: dir.clone(),
            figures: &figures,
            key: Some("test-key"),
        };
        let args = run_args(
            &["--cells", "8,8,8", "--max-steps", "5000"],
            "10",
            &format!("{dir}/pb.h5"),
        );
        collect(&layout, &args, true, fresh, limit)
    }

    /// A 1-D dataset of a result file, read with the hdf5 crate (not with crack-driver).
    fn dataset<T: hdf5::H5Type>(h5: &str, name: &str) -> Vec<T> {
        let file = hdf5::File::open(root().join(h5)).unwrap();
        file.dataset(name).unwrap().read_raw::<T>().unwrap()
    }

    fn paper() -> Paper {
        Paper::load().unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn the_section_of_a_quick_run_has_the_numbers_of_its_file() {
        let r = quick_run("whole", None, true);
        let text = section(&paper(), &r);
        let force: Vec<f64> = dataset(&r.h5, "steps/force");
        let times: Vec<f64> = dataset(&r.h5, "steps/solve_time");
        let broken: Vec<u8> = dataset(&r.h5, "final/broken");
        let n = force.len();
        assert!(
            n > 10,
            "PB at 8³ breaks more than 10 bonds before failing ({n})"
        );
        assert!(
            text.contains(&format!("| systems to failure | {n} |")),
            "{text}"
        );
        let broken = broken.iter().filter(|&&b| b != 0).count();
        assert!(
            text.contains(&format!("| broken bonds | {broken} |")),
            "{text}"
        );
        let last = format!("| force at the last system | {:.4e} |", force[n - 1]);
        assert!(text.contains(&last), "{last} in {text}");
        let (k, peak) =
            force.iter().enumerate().fold(
                (0, f64::MIN),
                |(k, m), (i, &f)| if f > m { (i, f) } else { (k, m) },
            );
        let peak = format!("| peak force | {peak:.4e} at system {} ", k + 1);
        assert!(text.contains(&peak), "{peak} in {text}");
        // Quartiles by rank: with n values sorted, the p-quantile sits at rank p(n−1).
        let mut sorted = times.clone();
        sorted.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let rank = |p: f64| {
            let x = p * (n - 1) as f64;
            let i = x as usize;
            let next = sorted.get(i + 1).copied().unwrap_or(sorted[i]);
            sorted[i] * (1.0 - x.fract()) + next * x.fract()
        };
        let per_system = format!(
            "median {:.4} s, quartiles {:.4} s and {:.4} s; {:.1} s in all",
            rank(0.5),
            rank(0.25),
            rank(0.75),
            times.iter().sum::<f64>()
        );
        assert!(text.contains(&per_system), "{per_system} in {text}");
        let j = r.journal.as_ref().unwrap();
        assert_eq!(j.pieces.len(), 1);
        let json = j.last_json().unwrap();
        let rss = json_num(json, "peak_rss_mib");
        assert!(rss > 0.0, "{json}");
        assert!(
            text.contains(&format!("| peak memory | {rss:.0} MiB")),
            "{text}"
        );
        for png in [FD_PNG, TIME_PNG] {
            assert!(
                text.contains(&format!("](figures/{png})")),
                "{png} in {text}"
            );
        }
        assert!(text.contains("](figures/pb_failure_crack.png)"), "{text}");
        assert!(text.contains("crack.pvd"), "{text}");
        assert!(root().join(&r.h5).with_file_name("vtk/crack.pvd").is_file());
    }

    #[test]
    fn a_run_stopped_and_continued_ends_as_a_run_in_one_piece() {
        let whole = quick_run("reference", None, true);
        let n = dataset::<f64>(&whole.h5, "steps/force").len();
        let first = quick_run("pieces", Some(n / 2), true);
        let j = first.journal.as_ref().unwrap();
        assert_eq!(j.pieces.len(), 1);
        assert_eq!(
            json_text(j.last_json().unwrap(), "status"),
            "stopped: max-steps"
        );
        assert!(
            !first.ended && first.records.is_err(),
            "no numbers before the end"
        );
        let text = section(&paper(), &first);
        assert!(text.contains("**The run has not ended:**"), "{text}");
        let done = quick_run("pieces", None, false);
        let j = done.journal.as_ref().unwrap();
        assert_eq!(j.pieces.len(), 2, "{j:?}");
        assert!(j.pieces[1].cmd.contains("--resume"), "{}", j.pieces[1].cmd);
        let (a, b): (Vec<f64>, Vec<f64>) = (
            dataset(&whole.h5, "steps/force"),
            dataset(&done.h5, "steps/force"),
        );
        assert_eq!(b.len(), n, "systems to failure");
        let bonds = |r: &FailureReport| dataset::<u32>(&r.h5, "steps/broken_bond");
        assert_eq!(
            bonds(&done),
            bonds(&whole),
            "the same bonds break in the same order"
        );
        // The resumed piece's direct-update factor is not the one the whole run reached by
        // updates (its forces differ from the first resumed system on, by 1e-10 relative at
        // 8³), so the final forces agree to rounding, here 1e-8 relative.
        let rel = (b[n - 1] - a[n - 1]).abs() / a[n - 1].abs();
        assert!(
            rel < 1e-8,
            "final force {} against {}: {rel:e}",
            b[n - 1],
            a[n - 1]
        );
        let text = section(&paper(), &done);
        assert!(
            text.contains(&format!("| systems to failure | {n} |")),
            "{text}"
        );
        let own: f64 = j.pieces.iter().map(|p| p.own_s).sum();
        let wall = format!("| wall time | {own:.1} s");
        assert!(text.contains(&wall), "{wall} in {text}");
        assert!(
            text.contains("the sum of the 2 pieces' own times"),
            "{text}"
        );
        // Issued again, the finished run is not run a third time.
        let again = quick_run("pieces", None, false);
        assert_eq!(again.journal.unwrap().pieces.len(), 2);
    }
}
