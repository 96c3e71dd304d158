//! The text of `docs/results.md`: one function per section, from the outcomes of the runs
//! of its step (gathered in [`super::steps`]) and the paper's numbers ([`Paper`]).
//!
//! Nothing here runs a command: every function is a pure rendering of what it is given,
//! so a section can be checked from fixed inputs.

use std::fmt::Write as _;

use super::{Invocation, Large, PA_SWEEP_FASTEST, RunResult, Section, XI};
use crate::paper::Paper;

/// STREAM triad bandwidth of this machine, measured once by hand (not by this task).
const STREAM: &str = "STREAM triad 14.8 GB/s with 1 thread, 28.6 GB/s with 2 threads";

/// The machine the report was made on, as the header describes it.
#[derive(Debug)]
pub(super) struct Machine {
    pub(super) cpu: String,
    pub(super) nproc: String,
    pub(super) mem_gib: String,
    /// `crack --version`.
    pub(super) crack: String,
}

/// The report's opening: what made it, on which machine, in which modes, and why our
/// numbers differ from the paper's.
pub(super) fn header(paper: &Paper, machine: &Machine, sections: &[Section]) -> String {
    let mut s = String::new();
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
        "- Machine: {}, `nproc` = {}, {} GiB; {STREAM}. The machine is shared \
         with other work, so wall times carry a few per cent of noise.",
        machine.cpu, machine.nproc, machine.mem_gib
    );
    let _ = writeln!(
        s,
        "- `crack` below is `target/release/crack` (`{}`), run from the workspace root, \
         one thread per run (`--threads 1`, the default) unless its command says \
         `--threads`.",
        machine.crack
    );
    let _ = writeln!(
        s,
        "- Every table gives the exact command beside its numbers; result files are in \
         `results/reproduce-quick/` (quick steps) and `results/reproduce/` (full steps), \
         not committed; figures in `docs/figures/`."
    );
    let _ = writeln!(
        s,
        "- SRKS and SRKS-explicit run the paper's Algorithm 3: every converged Ritz vector \
         kept, `C` in `f64` (`--ritz converged --projector f64`; `crack run` itself \
         defaults to `--ritz paying --projector f32`, see `docs/performance.md`). A \
         command below without these two options was run when they were the defaults."
    );
    modes(&mut s, paper, sections);
    differences(&mut s, paper);
    s
}

/// The header's list of the steps made in each mode.
fn modes(s: &mut String, paper: &Paper, sections: &[Section]) {
    let (quick, full): (Vec<&Section>, Vec<&Section>) = sections.iter().partition(|sec| sec.quick);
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
             first {} systems and PB for its first {}, as in the paper; the δ sweep \
             of PA on its first 40 systems, that of PB on its {}{}.",
            names(&full),
            paper.table3.systems,
            paper.table4.systems,
            paper.table4.systems,
            if full.iter().any(|sec| sec.name == "pb-failure") {
                "; `pb-failure` runs PB to failure"
            } else {
                ""
            }
        );
    }
    if !quick.is_empty() {
        let _ = writeln!(
            s,
            "- **Quick mode** ({}): P0 at 32×32 for 60 systems, PA at 200×25 for 40, PB \
             at 12×12×12 for 20, the Figs 2–3 specimen at 40×20, crack pictures at the \
             same reduced sizes, PB to failure at 10×10×10. Counts and times are therefore far below the paper's; \
             only ratios and trends are comparable. Table 1 always uses the paper's \
             sizes (meshing is cheap). Run `cargo xtask reproduce` for the full sizes \
             (hours).",
            names(&quick)
        );
    }
}

/// The header's "Why our numbers differ from the paper's", which sections cite by number.
fn differences(s: &mut String, paper: &Paper) {
    let xi = paper.table2.chosen_xi;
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
         The paper's ξ = {xi:e} is a threshold of another, unstated scaling; the same ξ \
         does not give the same factor. Compare preconditioners by nnz(L)/nnz(K), not by \
         ξ. Every iterative run after Table 2 uses ξ = {XI} (`--xi` in its command), \
         whose nnz(L)/nnz(K) on P0 is 0.93, as the paper uses its optimum {xi:e} ({:.2}).\n\
         4. **Hardware and code.** 2009 hardware and code (probably MATLAB) against Rust \
         on one core of this machine. Absolute times cannot be compared; ratios between \
         solvers on the same machine can.\n",
        paper.table2.chosen_size_ratio()
    );
}

/// Table 1: our stiffness matrices against the paper's, from `crack mesh` of P0, PA, PB.
pub(super) fn table1(paper: &Paper, meshes: &[(&str, Invocation)]) -> String {
    let mut s = String::from("## Table 1: stiffness matrix features\n\n");
    s.push_str(
        "| problem | dofs | nnz | fill ratio | paper: dofs | paper: nnz | paper: fill ratio \
         | nnz ours/paper | particles | bonds | mean connectivity | mesh + assembly (s) | command |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let t = &paper.table1;
    for ((p, inv), m) in meshes.iter().zip([&t.p0, &t.pa, &t.pb]) {
        let (dofs, nnz, fill) = (inv.num("dofs"), inv.num("nnz"), inv.num("fill_ratio"));
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} % | {} | {} | {} % | {} | {} | {} | {:.2} | {:.1} | `{}` |",
            p.to_uppercase(),
            int(dofs),
            int(nnz),
            sig(100.0 * fill, 4),
            m.dofs,
            grouped(m.nnz),
            sig(m.fill_percent, 4),
            ratio(nnz, m.nnz as f64, 4),
            int(inv.num("particles")),
            int(inv.num("bonds")),
            inv.num("mean_connectivity"),
            inv.num("mesh_s") + inv.num("assembly_s"),
            cmd_cell(inv),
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

/// Table 2: PCG on P0 for each IC(ξ) threshold of `runs` (ξ, run), then the paper's table.
pub(super) fn table2(paper: &Paper, quick: bool, runs: &[(&str, RunResult)]) -> String {
    let mut s = String::from("## Table 2: IC(ξ) preconditioner on P0 (PCG)\n\n");
    let _ = writeln!(
        s,
        "PCG on P0 ({}) for eight thresholds ξ. nnz(L) counts the stored entries of the IC \
         factor, nnz(K) those of the free-dof stiffness (both triangles), as the paper's \
         \"ICP size/K size\". IC time is the time spent building the factor (on K⁰, \
         then reused along the sequence, as in the paper's §3.1).\n",
        mode_note(quick, &to_failure(&paper.lattice.p0))
    );
    s.push_str(
        "| ξ | nnz(L) | nnz(L)/nnz(K) | IC time (s) | 1st-system iterations | total iterations \
         | systems | wall (s) | status | command |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut best: Option<(f64, &str, f64)> = None;
    for (xi, r) in runs {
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
    paper_table2(&mut s, paper);
    let chosen = format!(
        "(ξ = {:e}, nnz(L)/nnz(K) = {:.2})",
        paper.table2.chosen_xi,
        paper.table2.chosen_size_ratio()
    );
    match best {
        Some((t, xi, q)) => {
            let _ = writeln!(
                s,
                "**Finding.** The paper's optimum is where the factor is about as large as K \
                 {chosen}: a smaller ξ cuts iterations but the \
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
                if quick {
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

/// The paper's Table 2, one row per quantity and one column per ξ.
fn paper_table2(s: &mut String, paper: &Paper) {
    let t = &paper.table2;
    let row = |s: &mut String, name: &str, cells: Vec<String>| {
        let _ = writeln!(s, "| {name} | {} |", cells.join(" | "));
    };
    let _ = write!(
        s,
        "\nThe paper's Table 2 (P0, {} systems to failure, 2009 machine):\n\n",
        t.systems
    );
    row(
        s,
        "ξ (paper's scaling)",
        t.xi.iter().map(|x| format!("{x:e}")).collect(),
    );
    let _ = writeln!(s, "{}|", "|---".repeat(t.xi.len() + 1));
    row(s, "nnz(ICP)", t.nnz.iter().map(u64::to_string).collect());
    row(
        s,
        "ICP size/K size",
        t.size_ratio.iter().map(|&x| sig(x, 3)).collect(),
    );
    row(
        s,
        "ICP time (s)",
        t.ic_time_s.iter().map(|x| format!("{x:.1}")).collect(),
    );
    row(
        s,
        "1st-system iterations",
        t.first_iterations.iter().map(u64::to_string).collect(),
    );
    row(
        s,
        "total time (s)",
        t.total_time_s.iter().map(u64::to_string).collect(),
    );
    s.push('\n');
}

/// Figs 6–7 and §3.2–3.3: the six solvers on P0, with the iterations plot `plot`.
pub(super) fn p0_solvers(
    paper: &Paper,
    quick: bool,
    results: &[RunResult],
    plot: Result<String, String>,
) -> String {
    let mut s = String::from("## Figs 6–7 and §3.2–3.3: the solvers on P0\n\n");
    let _ = writeln!(
        s,
        "P0 ({}), IC(ξ = {XI}), δ = 1e-7, tolerance 1e-8. Ratios are PCG/solver (above 1: the \
         solver needs fewer iterations or less time). Recycled vectors: Ritz vectors kept \
         for SRKS, search directions of system 0 for GIRKS.\n",
        mode_note(quick, &to_failure(&paper.lattice.p0))
    );
    s.push_str(&solver_table(results.iter()));
    let pcg = results.iter().find(|r| r.row.solver == "pcg" && r.ok());
    let girks = results.iter().find(|r| r.row.solver == "girks" && r.ok());
    if let (Some(p), Some(g)) = (pcg, girks) {
        let paper_girks = &paper.girks;
        let _ = writeln!(
            s,
            "\nPaper (P0 to failure, IC({:e})): GIRKS {} against PCG {} total \
             iterations, ratio {}, with no gain in CPU time; SRKS also cuts iterations \
             but not time. Ours: GIRKS {} against PCG {}, ratio {}; time ratio {}.",
            paper.table2.chosen_xi,
            paper_girks.girks_iterations,
            paper_girks.pcg_iterations,
            ratio(
                paper_girks.pcg_iterations as f64,
                paper_girks.girks_iterations as f64,
                2
            ),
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
        s.push_str(&zero_ritz(paper));
    }
    figure(
        &mut s,
        plot,
        "p0_iterations.png",
        "Figs 6–7 (top): iterations per system on P0",
    );
    let _ = writeln!(
        s,
        "\nWhere we differ: another ξ scaling and preconditioner density (difference 3), \
         another sequence of broken bonds (differences 1–2), and the paper's GIRKS figures \
         are for its IC({:e}) factor. `direct` and `direct-update` (sparse Cholesky, \
         refactorised or up/downdated per broken bond) are not in the paper; they are the \
         exact reference.",
        paper.table2.chosen_xi
    );
    s
}

/// Names of the Fig 3 crack pictures, one per run of the Figs 2–3 step.
pub(super) const FIG3_FILES: [&str; 4] = [
    "fig3_crack_elastic.png",
    "fig3_crack_monotonic_fine.png",
    "fig3_crack_monotonic_coarse.png",
    "fig3_crack_monotonic_coarse_paper.png",
];

/// Name of the Fig 2 force–displacement picture.
pub(super) const FIG2_FILE: &str = "fig2_force_displacement.png";

/// What the Figs 2–3 section says before its table: the specimen and the four runs.
const FIG2_3_SETUP: &str = "The paper uses a notched DCB specimen, and so does `data/configs/notched.toml`: a \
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
     after one solve, which `--no-equilibrate` does: the last run.\n\n";

/// What the Figs 2–3 section says after its figures: what to compare with the paper.
const FIG2_3_FINDING: &str = "\nWhat to look for (paper): the elastic prediction follows the snap-back (force \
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
     above), our own material (difference 2).\n";

/// Figs 2–3: the runs on the notched specimen (algorithm, run), the force–displacement
/// plot `fig2`, and for each run its crack picture's plot (`None`: the run failed).
pub(super) fn fig2_3(
    runs: &[(&str, RunResult)],
    fig2: Result<String, String>,
    fig3: Vec<Option<Result<String, String>>>,
) -> String {
    let mut s = String::from("## Figs 2–3: elastic prediction against monotonic loading\n\n");
    s.push_str(FIG2_3_SETUP);
    s.push_str(
        "| algorithm | curve label | systems solved | broken bonds | peak force | status | command |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for (name, r) in runs {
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
    figure(
        &mut s,
        fig2,
        FIG2_FILE,
        "Fig 2: force–displacement (direct-update = elastic prediction, direct = monotonic 0.02, pcg = monotonic 0.5, srks = monotonic 0.5 with one solve per increment)",
    );
    for (((name, _), file), plot) in runs.iter().zip(FIG3_FILES).zip(fig3) {
        if let Some(plot) = plot {
            figure(&mut s, plot, file, &format!("Fig 3: crack, {name}"));
        }
    }
    s.push_str(FIG2_3_FINDING);
    s
}

/// The runs of PA's or PB's step: the comparison, the δ sweep and what they ran as.
#[derive(Debug)]
pub(super) struct LargeRuns {
    pub(super) problem: Large,
    pub(super) quick: bool,
    /// Extra arguments of the δ sweep when it runs on fewer systems than the comparison.
    pub(super) prefix: Option<&'static [&'static str]>,
    pub(super) pcg: RunResult,
    pub(super) direct: RunResult,
    /// SRKS-explicit at the paper's δ over the comparison's systems, when the sweep is
    /// shorter.
    pub(super) main: Option<RunResult>,
    /// Full-size PA only: SRKS-explicit at [`PA_SWEEP_FASTEST`] over the comparison's
    /// systems.
    pub(super) fastest: Option<RunResult>,
    /// PCG on the sweep's systems, when the sweep is shorter.
    pub(super) prefix_pcg: Option<RunResult>,
    /// (δ, SRKS-explicit run) of the sweep.
    pub(super) sweep: Vec<(&'static str, RunResult)>,
    /// The runs went several at a time or were continued after a kill.
    pub(super) shared: bool,
    /// The paper's best δ, as `--delta` takes it.
    pub(super) paper_delta: String,
}

impl LargeRuns {
    /// The SRKS-explicit run set against PCG in the best-results table, and its δ: the
    /// paper's δ at full size, the fastest of the sweep in quick mode.
    pub(super) fn best(&self) -> Option<(&str, &RunResult)> {
        match &self.main {
            Some(m) => Some((self.paper_delta.as_str(), m)),
            None if !self.quick => self
                .sweep
                .iter()
                .find(|(d, _)| *d == self.paper_delta)
                .map(|(d, r)| (*d, r)),
            None => self
                .sweep
                .iter()
                .filter(|(_, r)| r.ok())
                .min_by(|a, b| a.1.row.wall_s.total_cmp(&b.1.row.wall_s))
                .map(|(d, r)| (*d, r)),
        }
    }
}

/// The two figures of PA's or PB's section: the δ sweep and the iterations per system.
#[derive(Debug)]
pub(super) struct LargePlots {
    pub(super) sweep: Result<String, String>,
    pub(super) iterations: Result<String, String>,
}

/// Tables 3–4 and Figs 8–10: PCG against SRKS-explicit on PA or PB.
pub(super) fn large(paper: &Paper, runs: &LargeRuns, plots: LargePlots) -> String {
    let problem = runs.problem;
    let mut s = format!(
        "## {}: {}, PCG against SRKS with explicit updates\n\n",
        problem.paper_items(),
        problem.upper()
    );
    large_intro(&mut s, paper, runs);
    large_best(&mut s, paper, runs);
    large_notes(&mut s, paper, runs);
    large_every_run(&mut s, runs, plots.sweep);
    let name = format!("{}_iterations.png", problem.name());
    figure(
        &mut s,
        plots.iterations,
        &name,
        &format!(
            "{}: iterations per system, PCG against SRKS-explicit of the table above",
            problem.iterations_figure()
        ),
    );
    let _ = writeln!(
        s,
        "\nWhere we differ: our IC(ξ) is not the paper's IC({:e}) (difference 3), so \
         PCG's first-system count and the cost of one iteration against one \
         preconditioner application differ; the broken-bond sequence is ours \
         (differences 1–2); times are of this machine (difference 4).{}",
        paper.table2.chosen_xi,
        if runs.quick {
            " In quick mode the lattice is far smaller and the run far shorter than the \
             paper's, so the first-system count, the Ritz vectors kept and the ratios are \
             smaller; the trend over δ is what to compare."
        } else {
            ""
        }
    );
    s
}

/// What ran for PA's or PB's section, and at which size.
fn large_intro(s: &mut String, paper: &Paper, runs: &LargeRuns) {
    let problem = runs.problem;
    let best = problem.best(paper);
    let size = match (runs.quick, problem) {
        (true, Large::Pa) => "quick mode: 200×25 cells, 40 systems".to_string(),
        (true, Large::Pb) => "quick mode: 12×12×12 cells, 20 systems".to_string(),
        (false, Large::Pa) => format!(
            "{} cells, first {} systems, the length of the paper's run",
            cells(problem.lattice(paper)),
            best.systems
        ),
        (false, Large::Pb) => format!(
            "{} cells, first {} systems",
            cells(problem.lattice(paper)),
            best.systems
        ),
    };
    let _ = writeln!(
        s,
        "{} ({size}), IC(ξ = {XI}), tolerance 1e-8. SRKS-explicit for δ from 1e-4 to 1e-12 \
         ({}); `direct-update` as the exact reference. Ratios are PCG/solver.\n",
        problem.upper(),
        match (runs.quick, runs.prefix) {
            (_, Some(_)) => "the comparison at the paper's best δ, the sweep on a shorter run",
            (false, None) => "the comparison at the paper's best δ",
            (true, None) => "the comparison at the fastest δ",
        }
    );
    if problem == Large::Pa && !runs.quick {
        let _ = write!(
            s,
            "Our PA breaks at system 362, and a fragment is cut loose and pinned at system \
             276, an event the paper's run does not have; the comparison stops at the \
             paper's {} systems. The run to failure is that of the crack picture \
             (*Crack pictures* below).\n\n",
            best.systems
        );
    }
}

/// The best-results table, as the paper's Table 3 or 4, ours beside the paper's.
fn large_best(s: &mut String, paper: &Paper, runs: &LargeRuns) {
    let problem = runs.problem;
    let p = problem.best(paper);
    let pcg = &runs.pcg;
    let _ = writeln!(s, "### Best results (as the paper's {})\n", problem.table());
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
        p.pcg_first_iterations,
        p.pcg_time_min,
        p.pcg_iterations,
        pcg.inv.cmd
    );
    if let Some((d, b)) = runs.best() {
        let _ = writeln!(
            s,
            "| SRKS-explicit (δ = {d}; paper δ = {}) | {} Ritz vectors | {:.2} | {} | {} Ritz vectors | {} | {} | `{}` |",
            runs.paper_delta,
            int(b.row.ritz_vectors),
            b.row.wall_s,
            int(b.row.total_iterations),
            p.srks_ritz_vectors,
            p.srks_time_min,
            p.srks_iterations,
            b.inv.cmd
        );
        let _ = writeln!(
            s,
            "| Ratio | {} (PCG 1st-system iterations / Ritz vectors) | {} | {} | {:.1} | {:.2} | {:.2} | |",
            ratio(pcg.row.first_system_iterations, b.row.ritz_vectors, 1),
            ratio(pcg.row.wall_s, b.row.wall_s, 2),
            ratio(pcg.row.total_iterations, b.row.total_iterations, 2),
            p.pcg_first_iterations as f64 / p.srks_ritz_vectors as f64,
            p.time_ratio,
            p.iteration_ratio
        );
    }
    let dofs = grouped(problem.matrix(paper).dofs);
    let upper = problem.upper();
    let scope = if p.to_failure {
        format!("{upper} to failure ({} systems of {dofs} dofs)", p.systems)
    } else {
        format!("{upper}, first {} systems of {dofs} dofs", p.systems)
    };
    let _ = writeln!(s, "\nPaper: {scope}.\n");
}

/// Warnings under the best-results table: shared times, a pinned fragment, no Ritz vector.
fn large_notes(s: &mut String, paper: &Paper, runs: &LargeRuns) {
    if runs.shared {
        s.push_str(
            "**These times are not for comparing solvers**: the runs went two at a time \
             or were continued after a kill (see the line under the title). The section \
             *Times of PCG and SRKS-explicit alone* below has the timed comparison.\n\n",
        );
    }
    let pinned = [&runs.pcg, &runs.direct]
        .into_iter()
        .chain(runs.best().map(|(_, b)| b))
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
            runs.problem.iterations_figure_short()
        );
    }
    if !runs.sweep.is_empty()
        && runs
            .sweep
            .iter()
            .all(|(_, r)| r.ok() && r.row.ritz_vectors == 0.0)
    {
        s.push_str(&zero_ritz(paper));
    }
}

/// Every run of PA's or PB's step, with the δ sweep's figure `sweep_plot`.
fn large_every_run(s: &mut String, runs: &LargeRuns, sweep_plot: Result<String, String>) {
    let fig = runs.problem.sweep_figure();
    let sweep_png = format!("{}_delta_sweep.png", runs.problem.name());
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
    let sweep = runs.sweep.iter().map(|(_, r)| r);
    match (runs.prefix, &runs.main, &runs.prefix_pcg) {
        (Some(extra), Some(main), Some(prefix_pcg)) => {
            s.push_str("### Every run\n\n");
            if runs.fastest.is_some() {
                let _ = writeln!(
                    s,
                    "The last row is SRKS-explicit at δ = {PA_SWEEP_FASTEST}, the fastest δ \
                     of the sweep below (fixed in the code from an earlier run of it); the \
                     table above has the paper's δ.\n"
                );
            }
            let comparison = [&runs.pcg, &runs.direct, main]
                .into_iter()
                .chain(runs.fastest.as_ref());
            s.push_str(&solver_table_with(comparison, label));
            let _ = writeln!(
                s,
                "\n### δ sweep (Fig {fig}) on a shorter run (`{}`)\n\n\
                 One run per δ over the comparison's systems would take about as long as \
                 the comparison above, most of an hour each; the sweep runs the first \
                 systems of the same problem, with PCG on the same systems as the \
                 reference.\n",
                extra.join(" ")
            );
            s.push_str(&solver_table_with(
                std::iter::once(prefix_pcg).chain(sweep),
                label,
            ));
            figure(
                s,
                sweep_plot,
                &sweep_png,
                &format!("{caption}; dashed: PCG on the same systems"),
            );
        }
        (_, main, _) => {
            let _ = writeln!(s, "### Every run (δ sweep: Fig {fig})\n");
            let all = [&runs.pcg, &runs.direct]
                .into_iter()
                .chain(main.as_ref())
                .chain(sweep);
            s.push_str(&solver_table_with(all, label));
            figure(
                s,
                sweep_plot,
                &sweep_png,
                &format!("{caption}; dashed: PCG"),
            );
        }
    }
}

/// PCG and SRKS-explicit at the paper's δ on the first systems of one problem.
#[derive(Debug)]
pub(super) struct TimingRuns {
    pub(super) problem: Large,
    pub(super) pcg: RunResult,
    pub(super) srks: RunResult,
}

/// Times of PCG and SRKS-explicit alone on the first systems of PA and PB.
pub(super) fn timing(paper: &Paper, problems: &[TimingRuns]) -> String {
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
    for t in problems {
        let best = t.problem.best(paper);
        let srks_label = format!("SRKS-explicit δ = {}", best.delta_arg());
        let srks_paper = (
            format!("{:.2}", best.iteration_ratio),
            format!("{:.2}", best.time_ratio),
        );
        let pcg_paper = (String::new(), String::new());
        for (r, label, paper) in [
            (&t.pcg, "PCG", &pcg_paper),
            (&t.srks, srks_label.as_str(), &srks_paper),
        ] {
            let row = &r.row;
            let both = t.pcg.ok() && r.ok();
            let vs_pcg = |a: f64, b: f64| if both { ratio(a, b, 2) } else { "–".into() };
            let _ = writeln!(
                s,
                "| {} | {label} | {} | {} | {} | {:.2} | {:.2} | {} | {} | {} | {} | {} | `{}` |",
                t.problem.upper(),
                int(row.steps),
                int(row.total_iterations),
                int(row.ritz_vectors),
                row.wall_s,
                row.solve_s,
                sig(1e3 * row.solve_s / row.total_iterations, 4),
                vs_pcg(t.pcg.row.total_iterations, row.total_iterations),
                vs_pcg(t.pcg.row.wall_s, row.wall_s),
                paper.0,
                paper.1,
                r.inv.cmd
            );
        }
    }
    let _ = writeln!(
        s,
        "\nThe paper's ratios are over whole runs (PA to failure, PB's first {} \
         systems); over a run's first systems the first solve, which SRKS cannot \
         shorten, weighs more.",
        paper.table4.systems
    );
    s
}

/// One problem's run to failure for the crack pictures: (problem, solver, run).
pub(super) type CrackRun = (&'static str, &'static str, RunResult);

/// Crack pictures (Figs 4–5): each problem's run, and the plot of each successful one.
pub(super) fn cracks(runs: &[CrackRun], plots: Vec<Option<Result<String, String>>>) -> String {
    let mut s = String::from("## Crack pictures (Figs 4–5)\n\n");
    s.push_str(
        "Each problem run until the specimen fails (or the step limit in the command), \
         with the cheapest exact solver; the picture is the final state drawn by \
         `crack plot` (3D: an isometric view of the broken facets, coloured by the step at \
         which they broke).\n\n",
    );
    s.push_str(
        "| problem | solver | systems | broken bonds | wall (s) | status | command |\n|---|---|---|---|---|---|---|\n",
    );
    for (p, solver, r) in runs {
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
    }
    for ((p, _, _), plot) in runs.iter().zip(plots) {
        let Some(res) = plot else { continue };
        let (crack, fd) = crack_files(p);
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

/// The crack picture and force–displacement curve of problem `p` in `docs/figures/`.
pub(super) fn crack_files(p: &str) -> (String, String) {
    (
        format!("{p}_crack.png"),
        format!("{p}_force_displacement.png"),
    )
}

/// Said when no SRKS run of a problem kept a Ritz vector.
fn zero_ritz(paper: &Paper) -> String {
    format!(
        "**Warning: SRKS kept no Ritz vector** in the SRKS runs of this problem \
         (recycled vectors = 0), so SRKS-explicit here is PCG plus the cost of its Ritz \
         analysis and its iteration ratio is 1. This is a defect of the Ritz selection in \
         `krylov-recycle` at this revision, not the paper's behaviour (it keeps {} vectors on PA, \
         {} on PB); the comparison is to be rerun once it is fixed.\n\n",
        paper.table3.srks_ritz_vectors, paper.table4.srks_ritz_vectors
    )
}

fn solver_table<'a>(results: impl Iterator<Item = &'a RunResult> + Clone) -> String {
    solver_table_with(results, |r| r.row.solver.clone())
}

/// Solver rows with ratios to the first successful PCG row.
fn solver_table_with<'a>(
    results: impl Iterator<Item = &'a RunResult> + Clone,
    label: impl Fn(&RunResult) -> String,
) -> String {
    let mut s = String::from(
        "| solver | systems | total iterations | 1st-system iterations | recycled vectors | wall (s) \
         | solve (s) | IC (s) | max ‖f−Ku‖/‖f‖ | iterations PCG/solver | time PCG/solver | status | command |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let pcg = results.clone().find(|r| r.row.solver == "pcg" && r.ok());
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
pub(super) fn figure(s: &mut String, plot: Result<String, String>, file: &str, caption: &str) {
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

/// `quick mode`, or `full` when the step runs at the paper's size.
pub(super) fn mode_note(quick: bool, full: &str) -> String {
    if quick {
        "quick mode".into()
    } else {
        full.into()
    }
}

/// A lattice's sides as the report writes them: `800×100`.
pub(super) fn cells(sides: &[u64]) -> String {
    sides
        .iter()
        .map(u64::to_string)
        .collect::<Vec<_>>()
        .join("×")
}

/// `64×64, to failure`: a full-size P0 run.
fn to_failure(sides: &[u64]) -> String {
    format!("{}, to failure", cells(sides))
}

/// `digits` significant digits, as the paper prints its fill ratios (0.1680, 0.008698).
fn sig(x: f64, digits: i32) -> String {
    if !(x.is_finite() && x > 0.0) {
        return "–".into();
    }
    let decimals = (digits - 1 - x.log10().floor() as i32).max(0) as usize;
    format!("{x:.decimals$}")
}

/// A count with its digits in groups of three, as the paper prints large ones (5 010 095).
pub(super) fn grouped(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(' ');
        }
        out.push(c);
    }
    out
}

/// An integer-valued count, or `–` when missing.
pub(super) fn int(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.0}")
    } else {
        "–".into()
    }
}

/// `a / b` with `digits` decimals, or `–` when undefined.
pub(super) fn ratio(a: f64, b: f64, digits: usize) -> String {
    let q = a / b;
    if q.is_finite() && b != 0.0 {
        format!("{q:.digits$}")
    } else {
        "–".into()
    }
}

#[cfg(test)]
mod tests {
    use super::super::{DELTA_SWEEP, FULL, Sizes};
    use super::*;
    use crate::paper::PAPER_TOML;
    use crate::root;

    #[test]
    fn counts_and_ratios_format_missing_values_as_dashes() {
        assert_eq!(int(12288.0), "12288");
        assert_eq!(int(f64::NAN), "–");
        assert_eq!(ratio(12367.0, 8139.0, 2), "1.52");
        assert_eq!(ratio(1.0, 0.0, 2), "–");
        assert_eq!(ratio(f64::NAN, 2.0, 2), "–");
        assert_eq!(sig(0.16798, 4), "0.1680");
        assert_eq!(sig(0.0086966, 4), "0.008697");
        assert_eq!(sig(0.4, 3), "0.400");
        assert_eq!(sig(1.15, 3), "1.15");
        assert_eq!(sig(f64::NAN, 4), "–");
        assert_eq!(grouped(36662401), "36 662 401");
        assert_eq!(grouped(240000), "240 000");
        assert_eq!(grouped(12), "12");
        assert_eq!(cells(&[40, 40, 40]), "40×40×40");
    }

    /// A successful run whose numbers are all far from the paper's.
    fn run(solver: &str, h5: &str, seed: u32) -> RunResult {
        let json = format!(
            r#"{{"steps":{},"total_iterations":{},"first_system_iterations":{},"ritz_vectors":{},"wall_s":{}.5,"solve_s":{}.25,"precond_s":0.75,"max_rel_residual":3e-9,"precond_nnz":{},"nnz_k":{},"broken_bonds":7,"peak_force":0.5,"fragments":0,"dofs":5,"nnz":7,"fill_ratio":0.5,"particles":3,"bonds":9,"mean_connectivity":6.5,"mesh_s":0.5,"assembly_s":0.25}}"#,
            3001 + seed,
            7_000_001 + 13 * seed,
            5003 + seed,
            901 + seed,
            7777 + seed,
            6666 + seed,
            800_007 + seed,
            700_001 + seed,
        );
        let inv = Invocation {
            cmd: format!("crack run --solver {solver} --out {h5}"),
            json,
            error: None,
        };
        RunResult {
            row: inv.row(solver),
            inv,
            h5: h5.into(),
        }
    }

    fn drawn() -> Result<String, String> {
        Ok("crack plot".into())
    }

    /// The runs of PA's or PB's step in full mode.
    fn large_runs(paper: &Paper, problem: Large) -> LargeRuns {
        let prefix = problem.sweep(&FULL);
        let delta = problem.best(paper).delta_arg();
        let srks = |d: &str, seed| run("srks-explicit", &format!("x/srks-delta-{d}.h5"), seed);
        LargeRuns {
            problem,
            quick: false,
            prefix,
            pcg: run("pcg", "x/pcg.h5", 1),
            direct: run("direct-update", "x/direct.h5", 2),
            main: prefix.map(|_| srks(&delta, 3)),
            fastest: (problem == Large::Pa).then(|| srks(PA_SWEEP_FASTEST, 4)),
            prefix_pcg: prefix.map(|_| run("pcg", "x/pcg-sweep.h5", 5)),
            sweep: DELTA_SWEEP
                .iter()
                .zip(10..)
                .map(|(d, seed)| (*d, srks(d, seed)))
                .collect(),
            shared: false,
            paper_delta: delta,
        }
    }

    /// Every section in full mode from fixed runs, by step name (and `header`).
    fn render_all(paper: &Paper) -> Vec<(&'static str, String)> {
        let meshes: Vec<(&str, Invocation)> = ["p0", "pa", "pb"]
            .into_iter()
            .map(|p| (p, run("mesh", p, 0).inv))
            .collect();
        let xi_runs: Vec<(&str, RunResult)> = ["3e-2", "1e-3"]
            .into_iter()
            .zip(20..)
            .map(|(xi, seed)| (xi, run("pcg", xi, seed)))
            .collect();
        let p0: Vec<RunResult> = ["pcg", "girks", "srks-explicit", "direct"]
            .into_iter()
            .zip(30..)
            .map(|(solver, seed)| run(solver, solver, seed))
            .collect();
        let timing: Vec<TimingRuns> = [Large::Pa, Large::Pb]
            .into_iter()
            .map(|problem| TimingRuns {
                problem,
                pcg: run("pcg", "t/pcg.h5", 40),
                srks: run("srks-explicit", "t/srks.h5", 41),
            })
            .collect();
        let large = |problem| {
            let plots = LargePlots {
                sweep: drawn(),
                iterations: drawn(),
            };
            super::large(paper, &large_runs(paper, problem), plots)
        };
        let sections = [Section {
            name: "pa".into(),
            quick: false,
            text: String::new(),
        }];
        let machine = Machine {
            cpu: "cpu".into(),
            nproc: "2".into(),
            mem_gib: "1.5".into(),
            crack: "crack".into(),
        };
        vec![
            ("header", header(paper, &machine, &sections)),
            ("table1", table1(paper, &meshes)),
            ("table2", table2(paper, false, &xi_runs)),
            ("p0", p0_solvers(paper, false, &p0, drawn())),
            ("pa", large(Large::Pa)),
            ("pb", large(Large::Pb)),
            ("timing", super::timing(paper, &timing)),
        ]
    }

    /// The numbers written in `text`, digit groups of the paper's style (`240 000`) read as
    /// one number.
    fn numbers(text: &str) -> Vec<f64> {
        let c: Vec<char> = text.chars().collect();
        let digit = |i: usize| c.get(i).is_some_and(char::is_ascii_digit);
        let mut out = Vec::new();
        let mut i = 0;
        while i < c.len() {
            let starts = digit(i) && (i == 0 || !(c[i - 1].is_alphanumeric() || c[i - 1] == '.'));
            if !starts {
                i += 1;
                continue;
            }
            let mut s = String::new();
            loop {
                while digit(i) {
                    s.push(c[i]);
                    i += 1;
                }
                let group =
                    c.get(i) == Some(&' ') && (1..=3).all(|k| digit(i + k)) && !digit(i + 4);
                if !group {
                    break;
                }
                i += 1;
            }
            if c.get(i) == Some(&'.') && digit(i + 1) {
                s.push('.');
                i += 1;
                while digit(i) {
                    s.push(c[i]);
                    i += 1;
                }
            }
            if c.get(i) == Some(&'e')
                && (digit(i + 1) || (c.get(i + 1) == Some(&'-') && digit(i + 2)))
            {
                s.push('e');
                i += 1;
                if c[i] == '-' {
                    s.push('-');
                    i += 1;
                }
                while digit(i) {
                    s.push(c[i]);
                    i += 1;
                }
            }
            out.extend(s.parse::<f64>().ok());
        }
        out
    }

    /// Every number of a TOML value, with its dotted path.
    fn leaves(path: &str, value: &toml::Value, out: &mut Vec<(String, f64)>) {
        match value {
            toml::Value::Integer(n) => out.push((path.to_string(), *n as f64)),
            toml::Value::Float(x) => out.push((path.to_string(), *x)),
            toml::Value::Array(a) => a.iter().for_each(|v| leaves(path, v, out)),
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    leaves(&p, v, out);
                }
            }
            _ => {}
        }
    }

    /// The sections where the value at `path` of `data/paper.toml` must appear.
    fn sections_for(path: &str) -> Vec<&'static str> {
        let mut s = match path.split('.').next().unwrap_or("") {
            "lattice" => vec![match path {
                "lattice.p0" => "p0",
                "lattice.pa" => "pa",
                _ => "pb",
            }],
            "table1" => vec!["table1"],
            "table2" => vec!["table2"],
            "girks" => vec!["p0"],
            "table3" => vec!["pa"],
            "table4" => vec!["pb"],
            other => panic!("no section for [{other}] of {PAPER_TOML}"),
        };
        let field = path.rsplit('.').next().unwrap_or("");
        if matches!(field, "delta" | "time_ratio" | "iteration_ratio") {
            s.push("timing");
        }
        if matches!(
            path,
            "table3.systems" | "table4.systems" | "table2.chosen_xi"
        ) {
            s.push("header");
        }
        s
    }

    /// The numbers of `toml_text` that do not appear in the sections rendered from it.
    fn missing(toml_text: &str, rendered: &[(&str, String)]) -> Vec<String> {
        let table: toml::Value = toml::from_str(toml_text).expect("the paper file is TOML");
        let mut values = Vec::new();
        leaves("", &table, &mut values);
        assert!(values.len() > 50, "the paper file has its numbers");
        let mut missing = Vec::new();
        for (path, v) in values {
            for section in sections_for(&path) {
                let text = &rendered
                    .iter()
                    .find(|(n, _)| *n == section)
                    .expect("rendered")
                    .1;
                if !numbers(text).contains(&v) {
                    missing.push(format!("{path} = {v} not in section {section}"));
                }
            }
        }
        missing
    }

    #[test]
    fn every_number_of_the_paper_file_is_in_its_section() {
        let text = std::fs::read_to_string(root().join(PAPER_TOML)).unwrap();
        let paper = Paper::parse(&text).unwrap_or_else(|e| panic!("{e}"));
        let missing = missing(&text, &render_all(&paper));
        assert!(missing.is_empty(), "{missing:#?}");
    }

    #[test]
    fn the_sections_take_the_papers_counts_from_the_file() {
        // Every whole number of the file replaced by one that appears nowhere else: each
        // must show up where the original did, so none is written in the code.
        let text = std::fs::read_to_string(root().join(PAPER_TOML)).unwrap();
        let mut table: toml::Table = toml::from_str(&text).unwrap();
        let mut next = 90_001;
        fn renumber(v: &mut toml::Value, next: &mut i64) {
            match v {
                toml::Value::Integer(n) => {
                    *n = *next;
                    *next += 1;
                }
                toml::Value::Array(a) => a.iter_mut().for_each(|v| renumber(v, next)),
                toml::Value::Table(t) => t.iter_mut().for_each(|(_, v)| renumber(v, next)),
                _ => {}
            }
        }
        table.iter_mut().for_each(|(_, v)| renumber(v, &mut next));
        assert!(next > 90_040, "the file has its counts");
        let changed = toml::to_string(&table).unwrap();
        let paper = Paper::parse(&changed).unwrap_or_else(|e| panic!("{e}"));
        let rendered = render_all(&paper);
        let missing = missing(&changed, &rendered);
        assert!(missing.is_empty(), "{missing:#?}");
        // And the original counts are gone (the paper's 69077 PCG iterations on PA).
        let pa = &rendered.iter().find(|(n, _)| *n == "pa").unwrap().1;
        assert!(!pa.contains("69077"), "{pa}");
    }

    #[test]
    fn the_full_runs_are_as_long_as_the_papers() {
        let paper = Paper::load().unwrap_or_else(|e| panic!("{e}"));
        let max_steps = |args: &[&str]| {
            args.iter()
                .position(|a| *a == "--max-steps")
                .and_then(|k| args.get(k + 1)?.parse::<u64>().ok())
        };
        let full: &Sizes = &FULL;
        assert_eq!(
            max_steps(full.pa),
            Some(paper.table3.systems),
            "PA's comparison"
        );
        assert_eq!(
            max_steps(full.pb),
            Some(paper.table4.systems),
            "PB's comparison"
        );
        for problem in [Large::Pa, Large::Pb] {
            let d = problem.best(&paper).delta_arg();
            assert!(
                DELTA_SWEEP.contains(&d.as_str()),
                "the sweep runs the paper's δ {d}"
            );
        }
    }
}
