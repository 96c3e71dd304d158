//! The decomposed solver on 1, 2 and 4 MPI ranks (`mpirun`, loopback only): the same
//! solutions as a direct solve, bitwise the same from run to run, and one failed rank
//! ends them all with its message; `crack run --solver dd` on 1, 2 and 4 ranks breaks
//! the bonds of `direct` (P0 and a small PB to failure), resumes, and ends every rank on
//! an error. Needs the `mpi` feature and OpenMPI (`cargo xtask deps`); `cargo xtask test`
//! runs it.
#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crack_driver::results::{StepRecord, read_results};

fn mpirun(np: usize, args: &[&str]) -> Output {
    mpirun_bin(np, env!("CARGO_BIN_EXE_dd-check"), args)
}

fn mpirun_bin(np: usize, bin: &str, args: &[&str]) -> Output {
    Command::new("mpirun")
        .args(["--oversubscribe", "--mca", "btl", "self,vader"])
        .args(["--mca", "oob_tcp_if_include", "lo"])
        .args(["-np", &np.to_string(), bin])
        .args(args)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .output()
        .expect("mpirun runs (install OpenMPI with `cargo xtask deps`)")
}

fn lines(out: &Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

#[test]
fn ranks_agree_with_the_direct_solve_and_with_themselves() {
    for np in [1, 2, 4] {
        let args = ["--nx", "30", "--ny", "24", "--systems", "8", "--parts", "4"];
        let (a, b) = (mpirun(np, &args), mpirun(np, &args));
        assert!(
            a.status.success(),
            "np {np}: {}",
            String::from_utf8_lossy(&a.stderr)
        );
        let (la, lb) = (lines(&a), lines(&b));
        assert_eq!(la.len(), 9, "np {np}: 8 systems and a summary");
        for (s, l) in la[..8].iter().enumerate() {
            let diff = l["diff"].as_f64().unwrap();
            let res = l["rel_residual"].as_f64().unwrap();
            assert!(diff < 1e-7 && res < 1.01e-10, "np {np} system {s}: {l}");
            assert_eq!(l["hash"], lb[s]["hash"], "np {np} system {s}: runs differ");
        }
        let summary = &la[8];
        assert_eq!(summary["ranks"], np);
        assert_eq!(summary["ok"], true);
        let held = summary["interior_dofs"].as_array().unwrap();
        assert_eq!(held.len(), np);
        assert!(held.iter().all(|x| x.as_f64().unwrap() > 0.0), "{summary}");
    }
}

#[test]
fn one_failed_rank_ends_every_rank_with_its_message() {
    let out = mpirun(2, &["--systems", "5", "--fail-on-rank", "1"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("rank 1: dd-check: system 2: failing on purpose"),
        "{err}"
    );
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crack-mpi-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// `crack run` on `np` ranks (a plain process for `np = 0`), which must succeed: its
/// steps and its JSON summary.
fn crack_json(np: usize, args: &[&str], out: &Path) -> (Vec<StepRecord>, serde_json::Value) {
    let out_arg = ["--out", out.to_str().unwrap(), "--json"];
    let all: Vec<&str> = args.iter().chain(&out_arg).copied().collect();
    let result = match np {
        0 => Command::new(env!("CARGO_BIN_EXE_crack"))
            .args(&all)
            .output()
            .unwrap(),
        np => mpirun_bin(np, env!("CARGO_BIN_EXE_crack"), &all),
    };
    assert!(
        result.status.success(),
        "np {np} {args:?}: {}",
        String::from_utf8_lossy(&result.stderr)
    );
    let summary = serde_json::from_slice(&result.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&result.stdout)));
    (read_results(out).unwrap().2, summary)
}

fn crack(np: usize, args: &[&str], out: &Path) -> Vec<StepRecord> {
    crack_json(np, args, out).0
}

fn bonds(steps: &[StepRecord]) -> Vec<u32> {
    steps.iter().map(|s| s.broken_bond).collect()
}

/// The run on `np` ranks breaks the bonds of `reference` in the same order, its forces
/// within 1e-6 relative, every `‖f − Ku‖/‖f‖ ≤ 1e-8`.
fn follows_direct(np: usize, steps: &[StepRecord], reference: &[StepRecord]) {
    assert_eq!(bonds(steps), bonds(reference), "np {np}");
    for (i, (s, r)) in steps.iter().zip(reference).enumerate() {
        let rel = (s.force - r.force).abs() / r.force.abs();
        assert!(rel <= 1e-6, "np {np}, system {i}: force off by {rel:e}");
        assert!(
            s.rel_residual <= 1e-8,
            "np {np}, system {i}: {}",
            s.rel_residual
        );
    }
}

#[test]
fn crack_run_on_ranks_breaks_the_bonds_of_direct() {
    let p0 = ["run", "--problem", "p0"];
    let reference = crack(
        0,
        &[&p0[..], &["--solver", "direct"]].concat(),
        &tmp("p0-direct.h5"),
    );
    assert!(reference.len() > 100, "P0 runs to failure");
    // At tol 1e-8 a late force (5 % of the peak) is off by 1.4e-6: the systems near
    // failure are ill-conditioned, so the runs solve to 1e-10.
    let dd = [
        &p0[..],
        &["--solver", "dd", "--parts", "4", "--tol", "1e-10"],
    ]
    .concat();
    for np in [1, 2, 4] {
        let (steps, summary) = crack_json(np, &dd, &tmp(&format!("p0-dd-{np}.h5")));
        let d = &summary["decomposition"];
        assert_eq!(summary["ranks"], np);
        assert_eq!(d["parts"], 4);
        for field in ["rank_factor_entries", "rank_interior_dofs", "rank_bytes"] {
            let per_rank = d[field].as_array().unwrap();
            assert_eq!(per_rank.len(), np, "{field}: {d}");
            // One rank sends nothing.
            let least = u64::from(field != "rank_bytes" || np > 1);
            assert!(
                per_rank.iter().all(|x| x.as_u64() >= Some(least)),
                "{field}: {d}"
            );
        }
        assert!(d["interface"].as_u64() > Some(0) && d["interface_products"].as_u64() > Some(200));
        follows_direct(np, &steps, &reference);
        let again = crack(np, &dd, &tmp(&format!("p0-dd-{np}-again.h5")));
        for (i, (a, b)) in steps.iter().zip(&again).enumerate() {
            assert_eq!(a.force.to_bits(), b.force.to_bits(), "np {np}, system {i}");
            assert_eq!(a.iterations, b.iterations, "np {np}, system {i}");
        }
    }
}

#[test]
fn a_small_pb_runs_to_failure_on_ranks_with_the_bonds_of_direct() {
    let pb = ["run", "--problem", "pb", "--cells", "6,6,6"];
    let (reference, summary) = crack_json(
        0,
        &[&pb[..], &["--solver", "direct"]].concat(),
        &tmp("pb6-direct.h5"),
    );
    assert_eq!(summary["failed"], true, "PB 6³ runs to failure: {summary}");
    let dd = [
        &pb[..],
        &["--solver", "dd", "--parts", "4", "--tol", "1e-10"],
    ]
    .concat();
    for np in [1, 2, 4] {
        let (steps, summary) = crack_json(np, &dd, &tmp(&format!("pb6-dd-{np}.h5")));
        assert_eq!(summary["failed"], true, "np {np}: {summary}");
        follows_direct(np, &steps, &reference);
    }
}

#[test]
fn a_run_on_ranks_resumes_on_as_many_ranks() {
    let pb = [
        "run",
        "--problem",
        "pb",
        "--cells",
        "5,5,5",
        "--solver",
        "dd",
    ];
    let pb = [
        &pb[..],
        &["--parts", "3", "--checkpoint-every", "10", "--tol", "1e-10"],
    ]
    .concat();
    let whole = crack(
        2,
        &[&pb[..], &["--max-steps", "60"]].concat(),
        &tmp("pb-whole.h5"),
    );
    let cut = tmp("pb-cut.h5");
    let first = crack(2, &[&pb[..], &["--max-steps", "25"]].concat(), &cut);
    assert_eq!(first.len(), 25);
    let cut_arg = cut.to_str().unwrap();
    let wrong = mpirun_bin(
        4,
        env!("CARGO_BIN_EXE_crack"),
        &["run", "--resume", cut_arg, "--max-steps", "60"],
    );
    assert!(!wrong.status.success());
    let err = String::from_utf8_lossy(&wrong.stderr);
    assert!(
        err.contains("made on 2 rank(s) and is resumed on 4"),
        "{err}"
    );
    let resumed = crack(2, &["run", "--resume", cut_arg, "--max-steps", "60"], &cut);
    assert_eq!(bonds(&resumed), bonds(&whole));
    for (i, (s, r)) in resumed.iter().zip(&whole).enumerate() {
        let rel = (s.force - r.force).abs() / r.force.abs();
        assert!(rel <= 1e-6, "system {i}: force off by {rel:e}");
    }
}

#[test]
fn an_error_on_one_rank_ends_the_run_with_its_message() {
    let out = mpirun_bin(
        2,
        env!("CARGO_BIN_EXE_crack"),
        &[
            "run",
            "--problem",
            "p0",
            "--solver",
            "dd",
            "--out",
            "/nonexistent-dir/x.h5",
        ],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("rank 0: error: output /nonexistent-dir/x.h5"),
        "{err}"
    );
    let seq = mpirun_bin(
        2,
        env!("CARGO_BIN_EXE_crack"),
        &[
            "run",
            "--problem",
            "p0",
            "--solver",
            "pcg",
            "--out",
            "/tmp/never.h5",
        ],
    );
    assert!(!seq.status.success());
    let err = String::from_utf8_lossy(&seq.stderr);
    assert!(err.contains("needs --solver dd, not pcg"), "{err}");
}
