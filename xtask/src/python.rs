//! The Python package's step of `cargo xtask test`: a virtual environment in
//! `target/python-venv`, `pip install ./python pytest` into it (the package builds with
//! maturin, fetched from PyPI with numpy and scipy), then pytest on `python/tests`.
//!
//! The package needs a Python interpreter with `venv`, not Python's development headers
//! (PyO3 declares the C API itself). A machine without `python3` or without its `venv`
//! module skips the step with a message; `cargo xtask deps` installs Debian's
//! `python3-venv` where the system's `python3` lacks it. pip builds the package in place,
//! with its Rust build in `python/target`, so a second run recompiles only what changed.

use std::path::Path;
use std::process::Command;

use crate::root;

/// True when `python -c code` runs and succeeds.
fn python_runs(python: &Path, code: &str) -> bool {
    Command::new(python)
        .args(["-c", code])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// `python3 -m venv` and `pip` work (`ensurepip` is what Debian's `python3-venv` adds).
fn has_venv() -> bool {
    python_runs(Path::new("python3"), "import venv, ensurepip")
}

/// The Debian package to install for the Python step, if the system's `python3` lacks
/// `venv` (none when there is no `python3` at all: the step is then skipped).
pub(crate) fn missing_packages() -> Vec<&'static str> {
    if python_runs(Path::new("python3"), "pass") && !has_venv() {
        vec!["python3-venv"]
    } else {
        Vec::new()
    }
}

/// Runs `cmd`, naming `what` in the error.
fn run(cmd: &mut Command, what: &str) -> Result<(), String> {
    let status = cmd
        .current_dir(root())
        .status()
        .map_err(|e| format!("cannot run {what}: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{what} failed ({status})"))
    }
}

/// Checks the formatting of the package's crate, builds and installs the package in
/// `target/python-venv` and runs its tests; skips the last two (with a message) where
/// `python3` or its `venv` module is missing.
pub(crate) fn test() -> Result<(), String> {
    // `cargo fmt --all` of the root workspace does not reach this crate.
    run(
        crate::cargo().args(["fmt", "--check", "--manifest-path", "python/Cargo.toml"]),
        "cargo fmt --check --manifest-path python/Cargo.toml",
    )?;
    if !has_venv() {
        eprintln!(
            "xtask: skipping the Python package's tests: no `python3` with `venv` \
             (`cargo xtask deps` installs python3-venv on Debian)"
        );
        return Ok(());
    }
    let venv = root().join("target/python-venv");
    let python = venv.join("bin/python");
    if !python_runs(&python, "import pip") {
        run(
            Command::new("python3")
                .args(["-m", "venv", "--clear"])
                .arg(&venv),
            "python3 -m venv target/python-venv",
        )?;
    }
    // pip rebuilds and reinstalls a package given as a folder on every install.
    run(
        Command::new(&python).args(["-m", "pip", "install", "--quiet", "./python", "pytest"]),
        "pip install ./python pytest",
    )?;
    run(
        Command::new(&python).args(["-m", "pytest", "python/tests", "-q"]),
        "pytest python/tests",
    )
}
