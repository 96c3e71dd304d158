//! A factor that does not fit in the memory the process may use ends the run with an error
//! naming the bytes needed and the alternatives, not with an allocator abort.
//!
//! The limit is an address-space limit (`prlimit --as`, util-linux), as a cluster's job
//! scheduler sets one: 600 MB lets a 20³ lattice of the PB kind be built (mesh, matrix,
//! symbolic analysis) but not hold its 0.4 GB Cholesky factor.

use std::process::Command;

#[test]
fn a_factor_over_the_address_space_limit_is_a_clear_error() {
    if Command::new("prlimit").arg("--version").output().is_err() {
        panic!("prlimit (util-linux) is needed by this test");
    }
    let dir = std::env::temp_dir().join(format!("crack-memory-limit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out_file = dir.join("pb20.h5");
    let out = Command::new("prlimit")
        .arg("--as=600000000")
        .arg(env!("CARGO_BIN_EXE_crack"))
        .args(["run", "--problem", "pb", "--cells", "20,20,20"])
        .args(["--solver", "direct-update", "--max-steps", "2", "--quiet"])
        .arg("--out")
        .arg(&out_file)
        .output()
        .expect("run crack under prlimit");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "exit status; stderr:\n{stderr}");
    assert!(
        !stderr.contains("memory allocation of") && !stderr.contains("stack backtrace"),
        "an allocator abort instead of an error:\n{stderr}"
    );
    for needle in [
        "cannot allocate",
        "bytes",
        "for the factor's values",
        "--solver srks-adaptive",
        "--cells",
    ] {
        assert!(
            stderr.contains(needle),
            "`{needle}` missing from:\n{stderr}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
