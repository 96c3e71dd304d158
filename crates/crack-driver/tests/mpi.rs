//! The decomposed solver on 1, 2 and 4 MPI ranks (`mpirun`, loopback only): the same
//! solutions as a direct solve, bitwise the same from run to run, and one failed rank
//! ends them all with its message. Needs the `mpi` feature and OpenMPI
//! (`cargo xtask deps`); `cargo xtask test` runs it.
#![cfg(feature = "mpi")]

use std::process::{Command, Output};

fn mpirun(np: usize, args: &[&str]) -> Output {
    Command::new("mpirun")
        .args(["--oversubscribe", "--mca", "btl", "self,vader"])
        .args(["--mca", "oob_tcp_if_include", "lo"])
        .args(["-np", &np.to_string(), env!("CARGO_BIN_EXE_dd-check")])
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
