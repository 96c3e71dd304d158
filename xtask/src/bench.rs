//! `cargo xtask bench-p0 | bench-pa | bench-pb`: one problem with several solvers side by
//! side, the paper's Tables 3 and 4.
//!
//! A run of every solver on PA to failure takes hours (PCG and SRKS about 1.5 h each), so
//! the task says what it will run before it starts and how long each solver should take:
//! it times the first one and five systems of each solver (two short runs) and
//! extrapolates, the later systems at the cost of the second to fifth. The estimate is a
//! floor: as the crack grows, the iterative solvers' systems take more iterations (on P0
//! to failure, PCG's later systems cost about four times its first ones). The fast solvers
//! run first, and `results/<problem>/summary.md` is rewritten after each solver, so a run
//! stopped part way keeps the rows it made. PA stops at the paper's 250 systems and PB at
//! 100 unless `--full`; P0 runs to failure.

use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

use crate::json::{json_num, json_text};
use crate::{build_crack, root};

/// The default side-by-side set, fastest first: our updated factor, the direct
/// reference, and the paper's SRKS variants and PCG. GIRKS (with its full
/// re-orthogonalisation, several times slower per iteration) and `pcg-reortho`,
/// `srks-adaptive`, `auto` run with `--solvers`.
pub const PAPER_SOLVERS: &str = "direct-update,direct,srks-explicit,srks,pcg";

/// Options of the bench tasks.
#[derive(Debug)]
struct BenchArgs {
    solvers: Vec<String>,
    max_steps: Option<usize>,
    full: bool,
    estimate: bool,
    pass: Vec<String>,
}

fn parse_bench(args: &[String]) -> Result<BenchArgs, String> {
    let mut out = BenchArgs {
        solvers: PAPER_SOLVERS.split(',').map(String::from).collect(),
        max_steps: None,
        full: false,
        estimate: true,
        pass: Vec::new(),
    };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().cloned().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--solvers" => out.solvers = value()?.split(',').map(String::from).collect(),
            "--max-steps" => {
                out.max_steps = Some(value()?.parse().map_err(|e| format!("--max-steps: {e}"))?)
            }
            "--full" => out.full = true,
            "--no-estimate" => out.estimate = false,
            "--seed" | "--cells" | "--threads" | "--xi" | "--delta" | "--tol" => {
                let v = value()?;
                out.pass.extend([a.clone(), v]);
            }
            other => return Err(format!("unknown option {other}")),
        }
    }
    Ok(out)
}

/// The systems a bench of `problem` stops at: `--max-steps`, else the paper's 250 for PA
/// and 100 for PB unless `--full`; P0 (and `--full`) to failure.
fn systems(problem: &str, max_steps: Option<usize>, full: bool) -> Option<usize> {
    max_steps.or(match (problem, full) {
        ("pa", false) => Some(250),
        ("pb", false) => Some(100),
        _ => None,
    })
}

/// One solver's JSON summary, the fields the table needs.
#[derive(Debug, Default, Clone)]
pub(crate) struct Row {
    pub(crate) solver: String,
    pub(crate) steps: f64,
    pub(crate) total_iterations: f64,
    pub(crate) first_system_iterations: f64,
    pub(crate) ritz_vectors: f64,
    pub(crate) wall_s: f64,
    pub(crate) solve_s: f64,
    pub(crate) precond_s: f64,
    pub(crate) max_rel_residual: f64,
    pub(crate) peak_rss_mib: f64,
    pub(crate) strategy: String,
    pub(crate) status: String,
}

/// `crack run` of `problem` with `solver` (`NAME`, `NAME@ORDERING`, `NAME+certify`),
/// writing `out`, for at most `max_steps` systems; the JSON summary's row.
fn run_solver(
    crack: &Path,
    problem: &str,
    solver: &str,
    opts: &BenchArgs,
    max_steps: Option<usize>,
    out: &Path,
) -> Result<Row, String> {
    let _ = std::fs::remove_file(out);
    let (name, ordering) = match solver.split_once('@') {
        Some((n, o)) => (n, Some(o)),
        None => (solver, None),
    };
    let (name, certify) = match name.strip_suffix("+certify") {
        Some(n) => (n, true),
        None => (name, false),
    };
    let mut cmd = Command::new(crack);
    cmd.args([
        "run",
        "--problem",
        problem,
        "--solver",
        name,
        "--json",
        "--out",
    ])
    .arg(out)
    .args(&opts.pass);
    if certify {
        cmd.arg("--certify");
    }
    if let Some(o) = ordering {
        cmd.args(["--ordering", o]);
    }
    if let Some(m) = max_steps {
        cmd.args(["--max-steps", &m.to_string()]);
    }
    let output = cmd.output().map_err(|e| format!("cannot run crack: {e}"))?;
    if !output.status.success() {
        return Err(format!(
            "crack run --solver {solver} failed:\n{}",
            String::from_utf8_lossy(&output.stderr)
        ));
    }
    Ok(parse_row(solver, &String::from_utf8_lossy(&output.stdout)))
}

/// The systems of the longer probe run.
const PROBE: usize = 5;

/// The wall time of `systems` systems (to failure: `None`, the cost per system) from the
/// walls of the first one and the first [`PROBE`].
fn extrapolate(first: f64, probe: f64, systems: Option<usize>) -> (f64, Option<f64>) {
    let later = ((probe - first) / (PROBE - 1) as f64).max(0.0);
    let total = systems.map(|n| first + later * n.saturating_sub(1) as f64);
    (later, total)
}

/// `h min s` of a duration in seconds.
fn duration(s: f64) -> String {
    let s = s.round() as u64;
    match (s / 3600, (s % 3600) / 60, s % 60) {
        (0, 0, sec) => format!("{sec} s"),
        (0, m, sec) => format!("{m} min {sec} s"),
        (h, m, _) => format!("{h} h {m} min"),
    }
}

/// Says what the bench will run and, from two short runs of each solver, how long.
fn announce(crack: &Path, problem: &str, opts: &BenchArgs, max_steps: Option<usize>) {
    let extent = max_steps.map_or("to failure".to_string(), |m| {
        format!("at most {m} systems each")
    });
    eprintln!(
        "xtask: bench-{problem} runs {} on {}, {extent}, into results/{problem}/ (summary.md \
         rewritten after each solver)",
        opts.solvers.join(", "),
        problem.to_uppercase()
    );
    if !opts.estimate {
        return;
    }
    let probe = std::env::temp_dir().join(format!("xtask-probe-{}.h5", std::process::id()));
    let mut sum = Some(0.0);
    for solver in &opts.solvers {
        let walls = [1, PROBE].map(|m| {
            run_solver(crack, problem, solver, opts, Some(m), &probe).map(|r| (r.wall_s, r.steps))
        });
        match walls {
            [Ok((first, _)), Ok((probe, steps))] if steps >= PROBE as f64 => {
                let (later, total) = extrapolate(first, probe, max_steps);
                let t = total.map_or(String::new(), |t| format!(" ≈ {}", duration(t)));
                eprintln!(
                    "xtask:   {solver}{t} (first system {first:.2} s, then {later:.2e} s per system)"
                );
                sum = sum.zip(total).map(|(a, b)| a + b);
            }
            _ => {
                eprintln!("xtask:   {solver}: no estimate (its first systems did not run)");
                sum = None;
            }
        }
    }
    let _ = std::fs::remove_file(&probe);
    match sum {
        Some(t) => eprintln!(
            "xtask:   all ≈ {} (from the first systems: a growing crack makes later ones dearer)",
            duration(t)
        ),
        None => eprintln!("xtask:   (to failure: the total depends on the systems to failure)"),
    }
}

/// `cargo xtask bench-<problem> [options]`.
pub fn bench(problem: &str, args: &[String]) -> Result<(), String> {
    let opts = parse_bench(args)?;
    let crack = build_crack()?;
    let dir = root().join("results").join(problem);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let max_steps = systems(problem, opts.max_steps, opts.full);
    announce(&crack, problem, &opts, max_steps);
    let path = dir.join("summary.md");
    let mut rows = Vec::new();
    for solver in &opts.solvers {
        eprintln!("xtask: {problem} with {solver} ...");
        let out = dir.join(format!("{solver}.h5"));
        let row = run_solver(&crack, problem, solver, &opts, max_steps, &out)?;
        eprintln!(
            "xtask:   {} steps, {} iterations, {:.2} s",
            row.steps, row.total_iterations, row.wall_s
        );
        rows.push(row);
        let table = summary_table(problem, &rows, opts.solvers.len(), max_steps);
        std::fs::write(&path, &table).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let table = summary_table(problem, &rows, opts.solvers.len(), max_steps);
    println!("{table}");
    eprintln!("xtask: wrote {}", path.display());
    Ok(())
}

/// Reads the numeric and string fields of crack's one-line JSON summary.
pub(crate) fn parse_row(solver: &str, json: &str) -> Row {
    let num = |key: &str| json_num(json, key);
    Row {
        solver: solver.to_string(),
        steps: num("steps"),
        total_iterations: num("total_iterations"),
        first_system_iterations: num("first_system_iterations"),
        ritz_vectors: num("ritz_vectors"),
        wall_s: num("wall_s"),
        solve_s: num("solve_s"),
        precond_s: num("precond_s"),
        max_rel_residual: num("max_rel_residual"),
        peak_rss_mib: num("peak_rss_mib"),
        strategy: json_text(json, "strategy"),
        status: json_text(json, "status"),
    }
}

/// The table of the solvers run so far (`rows`, of `planned`).
fn summary_table(problem: &str, rows: &[Row], planned: usize, max_steps: Option<usize>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# {} — solvers side by side{}\n",
        problem.to_uppercase(),
        max_steps.map_or(String::new(), |m| format!(" (at most {m} systems)"))
    );
    if rows.len() < planned {
        let _ = writeln!(s, "{} of {planned} solvers run so far.\n", rows.len());
    }
    let _ = writeln!(
        s,
        "| solver | ran as | systems | total iterations | 1st system iterations | recycled vectors | wall (s) | solve (s) | precond (s) | peak memory (MiB) | max ‖f−Ku‖/‖f‖ | time ratio PCG/solver | iteration ratio PCG/solver | status |"
    );
    let _ = writeln!(
        s,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let pcg = rows.iter().find(|r| r.solver == "pcg");
    for r in rows {
        let (tr, ir) = match pcg {
            Some(p) => (
                format!("{:.2}", p.wall_s / r.wall_s),
                if r.total_iterations > 0.0 {
                    format!("{:.2}", p.total_iterations / r.total_iterations)
                } else {
                    "–".into()
                },
            ),
            None => ("–".into(), "–".into()),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.0} | {:.1e} | {} | {} | {} |",
            r.solver,
            r.strategy,
            r.steps,
            r.total_iterations,
            r.first_system_iterations,
            r.ritz_vectors,
            r.wall_s,
            r.solve_s,
            r.precond_s,
            r.peak_rss_mib,
            r.max_rel_residual,
            tr,
            ir,
            r.status
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pa_and_pb_stop_at_the_papers_systems_unless_full() {
        assert_eq!(systems("pa", None, false), Some(250));
        assert_eq!(systems("pb", None, false), Some(100));
        assert_eq!(systems("p0", None, false), None);
        assert_eq!(systems("pa", None, true), None);
        assert_eq!(systems("pa", Some(7), false), Some(7));
        assert_eq!(systems("p0", Some(7), true), Some(7));
    }

    #[test]
    fn the_defaults_run_the_fast_solvers_first() {
        let opts = parse_bench(&[]).unwrap();
        assert_eq!(
            opts.solvers.first().map(String::as_str),
            Some("direct-update")
        );
        assert_eq!(opts.solvers.last().map(String::as_str), Some("pcg"));
        assert!(parse_bench(&["--bogus".into()]).is_err());
        assert!(!parse_bench(&["--no-estimate".into()]).unwrap().estimate);
    }

    #[test]
    fn the_estimate_takes_later_systems_at_the_cost_of_the_probed_ones() {
        // 2 s for the first system, 0.5 s for each of the next four.
        let (later, total) = extrapolate(2.0, 4.0, Some(250));
        assert_eq!(later, 0.5);
        assert_eq!(total, Some(2.0 + 0.5 * 249.0));
        assert_eq!(extrapolate(2.0, 4.0, None).1, None);
        assert_eq!(extrapolate(2.0, 1.9, Some(9)), (0.0, Some(2.0)));
        assert_eq!(duration(59.6), "1 min 0 s");
        assert_eq!(duration(3.0 * 3600.0 + 125.0), "3 h 2 min");
    }

    #[test]
    fn a_partial_table_says_how_many_solvers_it_holds() {
        let row = Row {
            solver: "direct-update".into(),
            steps: 250.0,
            wall_s: 14.0,
            ..Row::default()
        };
        let partial = summary_table("pa", std::slice::from_ref(&row), 5, Some(250));
        assert!(partial.contains("1 of 5 solvers run so far"), "{partial}");
        assert!(partial.contains("| direct-update |"), "{partial}");
        let whole = summary_table("pa", &[row], 1, Some(250));
        assert!(!whole.contains("so far"), "{whole}");
    }
}
