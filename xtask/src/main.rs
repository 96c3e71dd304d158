//! Project tasks: `cargo xtask <task>`.
//!
//! ```text
//! cargo xtask deps                 install the system libraries a fresh machine lacks (HDF5, OpenMPI)
//! cargo xtask test                 deps, then the whole test suite (what CI runs)
//! cargo xtask bench-p0 [options]   run P0 with the paper's solvers side by side
//! cargo xtask bench-pa [options]   the same for PA
//! cargo xtask bench-pb [options]   the same for PB (first 100 systems unless --full)
//! cargo xtask reproduce [--quick] [--full STEPS] [--only STEPS] [--jobs N] [--fresh]
//!                                  the paper's tables and figures into docs/results.md
//!
//! options: --solvers pcg,girks,srks-explicit,...  --max-steps N  --full  --seed S
//!          --cells 32,32  --threads N  --xi X  --delta D
//!          (a solver written NAME+certify runs with `crack run --certify`, one written
//!          NAME@ORDERING with `crack run --ordering ORDERING`, e.g. direct-update@amd)
//! ```
//!
//! Results go to `results/<problem>/<solver>.h5` with a `summary.md` table like the
//! paper's Tables 3 and 4 (time, total iterations, first-system iterations, Ritz vectors,
//! ratios to PCG). xtask spawns cargo and the `crack` binary; its only dependencies are
//! serde and toml, to read the paper's numbers from `data/paper.toml`. Result files are
//! read through `examples/result_steps.rs`, which xtask builds when it needs it (feature
//! `result-steps`: crack-driver, hence HDF5, stays out of xtask's own build).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

mod json;
mod paper;
mod pieces;
#[cfg(test)]
mod repo_checks;
mod reproduce;
mod run_cache;

use json::{json_num, json_text};

/// The default side-by-side set: the paper's PCG and SRKS variants, the direct reference
/// and our updated factor. GIRKS (with its full re-orthogonalisation, several times slower
/// per iteration) and `pcg-reortho`, `srks-adaptive`, `auto` run with `--solvers`.
const PAPER_SOLVERS: &str = "pcg,srks,srks-explicit,direct,direct-update";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("deps") => ensure_deps(),
        Some("test") => ensure_deps().and_then(|()| run_tests(&args[1..])),
        Some(task @ ("bench-p0" | "bench-pa" | "bench-pb")) => {
            ensure_deps().and_then(|()| bench(&task[6..], &args[1..]))
        }
        Some("reproduce") => ensure_deps().and_then(|()| reproduce::reproduce(&args[1..])),
        _ => {
            eprintln!(
                "usage: cargo xtask <deps | test | bench-p0 | bench-pa | bench-pb | reproduce> [options]\n\
                 bench options: --solvers a,b,c  --max-steps N  --full  --seed S  --cells nx,ny[,nz]\n\
                 \u{20}              --threads N  --xi X  --delta D"
            );
            Err("no task given".into())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives in the workspace root")
        .to_path_buf()
}

/// The trimmed standard output of `prog ARGS` run from the workspace root, if it succeeded.
fn stdout_of(prog: &str, args: &[&str]) -> Option<String> {
    Command::new(prog)
        .args(args)
        .current_dir(root())
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

fn cargo() -> Command {
    let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(root());
    c
}

/// Installs the HDF5 development files (found by pkg-config) when missing.
/// Installs what a fresh machine lacks: HDF5 (results), OpenMPI and libclang (the `mpi`
/// feature's transport and its bindings).
fn ensure_deps() -> Result<(), String> {
    let have_pkg = |pkg: &str| {
        Command::new("pkg-config")
            .args(["--exists", pkg])
            .status()
            .is_ok_and(|s| s.success())
    };
    let have_mpi = || {
        have_pkg("ompi")
            && Command::new("mpirun")
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success())
    };
    let mut packages = Vec::new();
    if !have_pkg("hdf5") {
        packages.extend(["libhdf5-dev", "pkg-config"]);
    }
    if !have_mpi() {
        packages.extend([
            "libopenmpi-dev",
            "openmpi-bin",
            "libclang-dev",
            "pkg-config",
        ]);
    }
    if packages.is_empty() {
        return Ok(());
    }
    packages.dedup();
    let is_root = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    let install = format!(
        "apt-get update && apt-get install -y --no-install-recommends {}",
        packages.join(" ")
    );
    if !is_root {
        return Err(format!(
            "system libraries are missing; install them with:\n  sudo sh -c '{install}'"
        ));
    }
    eprintln!("xtask: installing {}", packages.join(" "));
    let ok = Command::new("sh")
        .args([
            "-c",
            &format!("DEBIAN_FRONTEND=noninteractive {install} >&2"),
        ])
        .status()
        .is_ok_and(|s| s.success());
    if !ok || !have_pkg("hdf5") || !have_mpi() {
        return Err(format!("`{install}` failed; a library is still missing"));
    }
    Ok(())
}

fn run_tests(extra: &[String]) -> Result<(), String> {
    let status = cargo()
        .args(["test", "--workspace", "--all-targets"])
        .args(extra)
        .status()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if !status.success() {
        return Err("tests failed".into());
    }
    let status = cargo()
        .args(["test", "--workspace", "--doc"])
        .status()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if !status.success() {
        return Err("doc tests failed".into());
    }
    // The decomposed solver across MPI ranks (mpirun -np 1, 2, 4; loopback only).
    let status = cargo()
        .args([
            "test",
            "-p",
            "crack-driver",
            "--features",
            "mpi",
            "--test",
            "mpi",
        ])
        .status()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if !status.success() {
        return Err("MPI tests failed".into());
    }
    Ok(())
}

/// Options of the bench tasks.
#[derive(Debug)]
struct BenchArgs {
    solvers: Vec<String>,
    max_steps: Option<usize>,
    full: bool,
    pass: Vec<String>,
}

fn parse_bench(args: &[String]) -> Result<BenchArgs, String> {
    let mut out = BenchArgs {
        solvers: PAPER_SOLVERS.split(',').map(String::from).collect(),
        max_steps: None,
        full: false,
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
            "--seed" | "--cells" | "--threads" | "--xi" | "--delta" | "--tol" => {
                let v = value()?;
                out.pass.extend([a.clone(), v]);
            }
            other => return Err(format!("unknown option {other}")),
        }
    }
    Ok(out)
}

/// One solver's JSON summary, the fields the table needs.
#[derive(Debug, Default, Clone)]
struct Row {
    solver: String,
    steps: f64,
    total_iterations: f64,
    first_system_iterations: f64,
    ritz_vectors: f64,
    wall_s: f64,
    solve_s: f64,
    precond_s: f64,
    max_rel_residual: f64,
    peak_rss_mib: f64,
    strategy: String,
    status: String,
}

/// Builds `crack` in release mode; returns the path of the binary.
fn build_crack() -> Result<PathBuf, String> {
    let status = cargo()
        .args(["build", "--release", "-p", "crack-driver", "--bin", "crack"])
        .status()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if !status.success() {
        return Err("building crack failed".into());
    }
    Ok(root().join("target/release/crack"))
}

/// Builds `examples/result_steps.rs` (the per-step records of a result file, which xtask
/// reads through it rather than linking HDF5) in release mode, with the feature that
/// brings in crack-driver; returns its path.
fn build_result_steps() -> Result<PathBuf, String> {
    let status = cargo()
        .args([
            "build",
            "--release",
            "-p",
            "xtask",
            "--example",
            "result_steps",
            "--features",
            "result-steps",
        ])
        .status()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if !status.success() {
        return Err("building the result_steps example failed".into());
    }
    Ok(root().join("target/release/examples/result_steps"))
}

fn bench(problem: &str, args: &[String]) -> Result<(), String> {
    let opts = parse_bench(args)?;
    let crack = build_crack()?;
    let dir = root().join("results").join(problem);
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let max_steps = opts
        .max_steps
        .or((problem == "pb" && !opts.full).then_some(100));
    let mut rows = Vec::new();
    for solver in &opts.solvers {
        let out = dir.join(format!("{solver}.h5"));
        let _ = std::fs::remove_file(&out);
        // `NAME@ORDERING`: the solver with that fill-reducing ordering.
        let (name, ordering) = match solver.split_once('@') {
            Some((n, o)) => (n, Some(o)),
            None => (solver.as_str(), None),
        };
        // `NAME+certify`: the solver with certified early stopping.
        let (name, certify) = match name.strip_suffix("+certify") {
            Some(n) => (n, true),
            None => (name, false),
        };
        let mut cmd = Command::new(&crack);
        cmd.args([
            "run",
            "--problem",
            problem,
            "--solver",
            name,
            "--json",
            "--out",
        ])
        .arg(&out)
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
        eprintln!("xtask: {problem} with {solver} ...");
        let output = cmd.output().map_err(|e| format!("cannot run crack: {e}"))?;
        if !output.status.success() {
            return Err(format!(
                "crack run --solver {solver} failed:\n{}",
                String::from_utf8_lossy(&output.stderr)
            ));
        }
        let json = String::from_utf8_lossy(&output.stdout);
        let row = parse_row(solver, &json);
        eprintln!(
            "xtask:   {} steps, {} iterations, {:.2} s",
            row.steps, row.total_iterations, row.wall_s
        );
        rows.push(row);
    }
    let table = summary_table(problem, &rows, max_steps);
    let path = dir.join("summary.md");
    std::fs::write(&path, &table).map_err(|e| format!("{}: {e}", path.display()))?;
    println!("{table}");
    eprintln!("xtask: wrote {}", path.display());
    Ok(())
}

/// Reads the numeric and string fields of crack's one-line JSON summary.
fn parse_row(solver: &str, json: &str) -> Row {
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

fn summary_table(problem: &str, rows: &[Row], max_steps: Option<usize>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# {} — solvers side by side{}\n",
        problem.to_uppercase(),
        max_steps.map_or(String::new(), |m| format!(" (at most {m} systems)"))
    );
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
