//! A factor that does not fit in the memory the process may use ends the run with an error
//! naming the bytes needed and the alternatives, not with an allocator abort.
//!
//! The limit is an address-space limit (`prlimit --as`, util-linux), as a cluster's job
//! scheduler sets one. faer's dense kernels reserve twice the last-level cache of address
//! space per thread on first use (960 MiB here); the limits are set from that.

use std::process::Command;

/// The dense kernels' workspace on this machine (twice the last-level cache).
fn dense_kernel_workspace() -> u64 {
    let l3 = std::fs::read_to_string("/sys/devices/system/cpu/cpu0/cache/index3/size")
        .unwrap_or_default();
    krylov_recycle::auto::dense_kernel_workspace(&krylov_recycle::auto::MemorySources {
        l3_cache: Some(l3),
        ..Default::default()
    })
}

/// Runs 2 systems of a 20³ PB lattice with `solver` under `prlimit --as=limit` in a
/// fresh directory named `tag`, and returns its stderr and whether it succeeded; a run
/// that fails without an allocator abort must exit with status 1.
fn run_under_limit(tag: &str, limit: u64, solver: &str) -> (String, bool) {
    let dir = std::env::temp_dir().join(format!("crack-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = Command::new("prlimit")
        .arg(format!("--as={limit}"))
        .arg(env!("CARGO_BIN_EXE_crack"))
        .args(["run", "--problem", "pb", "--cells", "20,20,20"])
        .args(["--solver", solver, "--max-steps", "2", "--quiet"])
        .arg("--out")
        .arg(dir.join("pb20.h5"))
        .output()
        .expect("run crack under prlimit");
    std::fs::remove_dir_all(&dir).ok();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let ok = out.status.success();
    if !ok && !stderr.contains("memory allocation of") {
        assert_eq!(out.status.code(), Some(1), "exit status; stderr:\n{stderr}");
    }
    (stderr, ok)
}

/// [`run_under_limit`], which must end with exit status 1 and no allocator abort.
fn failed_run_under_limit(tag: &str, limit: u64, solver: &str) -> String {
    let (stderr, ok) = run_under_limit(tag, limit, solver);
    assert!(!ok, "the run passed under --as={limit}");
    assert!(
        !stderr.contains("memory allocation of") && !stderr.contains("stack backtrace"),
        "an allocator abort instead of an error:\n{stderr}"
    );
    stderr
}

#[test]
fn a_factor_over_the_address_space_limit_is_a_clear_error() {
    if Command::new("prlimit").arg("--version").output().is_err() {
        panic!("prlimit (util-linux) is needed by this test");
    }
    // Room for the mesh, matrix and analysis (≈ 0.25 GB of address space) and for the
    // dense kernels' workspace, reserved before the factor, but not for the factor.
    let limit = 500_000_000 + dense_kernel_workspace();
    let stderr = failed_run_under_limit("memory-limit", limit, "direct-update");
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
}

/// Under an address-space limit that leaves less room than faer's dense kernels reserve
/// on their first use (twice the last-level cache per thread), `auto` picks a Krylov
/// solver and the first solve refuses to start with an error naming the limit, instead of
/// the allocator aborting the process in the middle of a matrix product.
#[test]
fn too_little_address_space_for_the_dense_kernels_is_a_clear_error() {
    let workspace = dense_kernel_workspace();
    // Room for the mesh, matrix and analysis of a 20³ lattice, not for one workspace more.
    // What the set-up needs depends on the machine (its libraries, its last-level cache):
    // the limit grows from 300 MB in steps of an eighth of the workspace until the run
    // gets past the set-up (no allocator abort). From there on the run must end with the
    // error or, once the workspace fits, succeed; on a machine whose set-up needs more
    // transient room than the workspace (a 32 MiB L3: 64 MiB of workspace, less than the
    // orderings' peak) no limit leaves room for one and not the other, and the first
    // limit past the set-up runs to the end.
    let step = (workspace / 8).max(4_000_000);
    let mut limit = 300_000_000 + workspace / 2;
    let (stderr, ran) = loop {
        let (stderr, ok) = run_under_limit("address-space", limit, "auto");
        if ok || !stderr.contains("memory allocation of") {
            break (stderr, ok);
        }
        assert!(
            limit < 4_000_000_000,
            "no limit under 4 GB gets past the set-up"
        );
        limit += step;
    };
    if ran {
        eprintln!("the set-up needs more than the {workspace}-byte workspace: nothing to refuse");
        return;
    }
    assert!(
        !stderr.contains("stack backtrace"),
        "a panic instead of an error:\n{stderr}"
    );
    for needle in ["address-space limit", "RLIMIT_AS", "fewer threads"] {
        assert!(
            stderr.contains(needle),
            "`{needle}` missing from:\n{stderr}"
        );
    }
}
