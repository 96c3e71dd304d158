//! `crack run` refuses out-of-range solver parameters (`--xi`, `--delta`, `--tol`) with
//! a message naming the parameter, before any other work: even before the check that the
//! output file can be written, which itself comes before the mesh is built.

use std::process::Command;

#[test]
fn out_of_range_solver_parameters_are_refused_by_name() {
    // An unwritable output: had the run gone past the parameters, the error would name it.
    let out_file = "/nonexistent-dir/sub/out.h5";
    let cases = [
        (
            "pcg",
            "--xi=-1",
            "xi = -1 is out of range: expected finite xi >= 0",
        ),
        (
            "srks",
            "--delta=nan",
            "delta = NaN is out of range: expected delta > 0",
        ),
        (
            "pcg",
            "--tol=2",
            "tol = 2 is out of range: expected 0 < tol < 1",
        ),
        ("pcg", "--tol=0", "tol = 0 is out of range"),
        (
            "srks-explicit",
            "--delta=-1e-7",
            "delta = -1e-7 is out of range",
        ),
    ];
    for (solver, arg, needle) in cases {
        let out = Command::new(env!("CARGO_BIN_EXE_crack"))
            .args(["run", "--problem", "p0", "--solver", solver, arg, "--quiet"])
            .args(["--out", out_file])
            .output()
            .expect("run crack");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{solver} {arg}: {stderr}");
        assert!(stderr.contains(needle), "{solver} {arg}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!stderr.contains(out_file), "{solver} {arg}: {stderr}");
    }
}
