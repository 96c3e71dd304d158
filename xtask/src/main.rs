//! Project tasks: `cargo xtask <task>`.
//!
//! ```text
//! cargo xtask deps                 install the system libraries a fresh machine lacks (HDF5, OpenMPI)
//! cargo xtask test                 deps, then the whole test suite (what CI runs), the
//!                                  Python package's pytest suite included
//! cargo xtask test-python          only the Python package's tests (python/, see `python`)
//! cargo xtask bench-p0 [options]   run P0 with the paper's solvers side by side (to failure)
//! cargo xtask bench-pa [options]   the same for PA (the paper's 250 systems unless --full)
//! cargo xtask bench-pb [options]   the same for PB (first 100 systems unless --full)
//! cargo xtask reproduce [--quick] [--full STEPS] [--only STEPS] [--jobs N] [--fresh]
//!                                  the paper's tables and figures into docs/results.md
//! cargo xtask size-effect [--quick] [--jobs N]
//!                                  the size-effect study into docs/size-effect.md
//!
//! options: --solvers pcg,girks,srks-explicit,...  --max-steps N  --full  --seed S
//!          --cells 32,32  --threads N  --xi X  --delta D  --no-estimate
//!          (the bench first says what it runs and, from each solver's first systems,
//!          how long it should take; the fast solvers run first)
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

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

mod bench;
mod json;
mod paper;
mod pieces;
mod python;
#[cfg(test)]
mod repo_checks;
mod reproduce;
mod run_cache;
mod size_effect;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("deps") => ensure_deps(),
        Some("test") => ensure_deps().and_then(|()| run_tests(&args[1..])),
        Some("test-python") => python::test(),
        Some(task @ ("bench-p0" | "bench-pa" | "bench-pb")) => {
            ensure_deps().and_then(|()| bench::bench(&task[6..], &args[1..]))
        }
        Some("reproduce") => ensure_deps().and_then(|()| reproduce::reproduce(&args[1..])),
        Some("size-effect") => ensure_deps().and_then(|()| size_effect::size_effect(&args[1..])),
        _ => {
            eprintln!(
                "usage: cargo xtask <deps | test | test-python | bench-p0 | bench-pa | bench-pb | reproduce |\n\
                 \u{20}                  size-effect> [options]\n\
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

pub(crate) fn root() -> PathBuf {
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

/// Installs what a fresh machine lacks: HDF5 (results), OpenMPI and libclang (the `mpi`
/// feature's transport and its bindings), and Python's `venv` where `python3` lacks it
/// (the Python package's tests, [`python`]).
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
    packages.extend(python::missing_packages());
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
    // The Python package (python/, its own cargo workspace).
    python::test()
}

/// Builds `crack` in release mode; returns the path of the binary.
pub(crate) fn build_crack() -> Result<PathBuf, String> {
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
