//! End-to-end tests of the `krylov-seq` binary: every solver on generated sequences in
//! both layouts (changes `dK` and whole matrices), checked against the direct solver and
//! against residuals recomputed here from the files; malformed inputs must fail cleanly
//! with a message naming the file (and line).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use krylov_recycle::{CsrMatrix, Params, SequenceSolver, Strategy, mtx};

const BIN: &str = env!("CARGO_BIN_EXE_krylov-seq");
const SOLVERS: [&str; 6] = [
    "pcg",
    "pcg-reortho",
    "girks",
    "srks",
    "srks-explicit",
    "direct",
];
/// Iterative tolerance used in the agreement tests.
const TOL: f64 = 1e-10;
/// Generated matrices have κ ≲ 1.5e3 (eigenvalues in [1e-2, 13]), so an iterative solution
/// with relative residual `TOL` is within κ·TOL ≈ 1.5e-7 of the exact one.
const AGREE: f64 = 1e-6;

fn tmp(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("cli-tests")
        .join(name);
    if d.exists() {
        std::fs::remove_dir_all(&d).unwrap();
    }
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("run krylov-seq")
}

fn generate(dir: &Path, n: usize, systems: usize, layout: &str) {
    let out = run(&[
        "generate",
        "--out",
        dir.to_str().unwrap(),
        "--n",
        &n.to_string(),
        "--systems",
        &systems.to_string(),
        "--seed",
        "7",
        "--removals",
        "3",
        "--layout",
        layout,
        "--force",
    ]);
    assert!(
        out.status.success(),
        "generate failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn spmv(a: &CsrMatrix, x: &[f64]) -> Vec<f64> {
    (0..a.nrows)
        .map(|i| {
            (a.row_ptr[i]..a.row_ptr[i + 1])
                .map(|p| a.values[p] * x[a.col_idx[p] as usize])
                .sum()
        })
        .collect()
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    norm(&d) / norm(b)
}

/// The matrices of the sequence in `dir`, rebuilt here by dense-free accumulation
/// independently of the binary (whole K files, or K_0000 plus the changes).
fn matrices(dir: &Path, systems: usize) -> Vec<CsrMatrix> {
    let mut k = mtx::read_symmetric(dir.join("K_0000.mtx")).unwrap();
    let mut all = vec![k.clone()];
    for s in 1..systems {
        let whole = dir.join(format!("K_{s:04}.mtx"));
        if whole.exists() {
            k = mtx::read_symmetric(whole).unwrap();
        } else {
            let dk = mtx::read_change(dir.join(format!("dK_{s:04}.mtx"))).unwrap();
            for i in 0..dk.nrows {
                for p in dk.row_ptr[i]..dk.row_ptr[i + 1] {
                    let j = dk.col_idx[p];
                    let row = k.row_ptr[i]..k.row_ptr[i + 1];
                    let q = row.start + k.col_idx[row].binary_search(&j).unwrap();
                    k.values[q] += dk.values[p];
                }
            }
        }
        all.push(k.clone());
    }
    all
}

struct Run {
    json: serde_json::Value,
    stderr: String,
    solutions: Vec<Vec<f64>>,
}

fn solve(dir: &Path, solver: &str, systems: usize) -> Run {
    solve_with(dir, solver, &[], systems)
}

/// [`solve`] with more command-line arguments (they also name the solutions' directory).
fn solve_with(dir: &Path, solver: &str, extra: &[&str], systems: usize) -> Run {
    let out_dir = dir.join(format!("u-{solver}{}", extra.concat()));
    let tol = TOL.to_string();
    let mut args = vec![
        "--dir",
        dir.to_str().unwrap(),
        "--solver",
        solver,
        "--tol",
        &tol,
        "--json",
        "--solutions",
        out_dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = run(&args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        out.status.success(),
        "{solver} on {}: {stderr}",
        dir.display()
    );
    let json: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    let solutions = (0..systems)
        .map(|s| mtx::read_vector(out_dir.join(format!("u_{s:04}.mtx"))).unwrap())
        .collect();
    Run {
        json,
        stderr,
        solutions,
    }
}

/// Iterations per system of `solver` called through the library on `ks` (with the changes
/// as explicit blocks for `srks-explicit` when `dir` holds `dK` files, plain SRKS
/// otherwise, as the binary documents).
fn library_iterations(dir: &Path, ks: &[CsrMatrix], fs: &[Vec<f64>], solver: &str) -> Vec<u64> {
    let changes = dir.join("dK_0001.mtx").exists();
    let strategy = match Strategy::from_name(solver).unwrap() {
        Strategy::SrksExplicit if !changes => Strategy::Srks,
        s => s,
    };
    let mut s = SequenceSolver::new(Params {
        strategy,
        tol: TOL,
        ..Params::default()
    })
    .unwrap();
    let mut u = vec![0.0; ks[0].nrows];
    (0..ks.len())
        .map(|k| {
            let blocks = (k > 0 && changes && strategy == Strategy::SrksExplicit).then(|| {
                mtx::change_to_blocks(
                    &mtx::read_change(dir.join(format!("dK_{k:04}.mtx"))).unwrap(),
                )
            });
            let info = s.solve(&ks[k], &fs[k], blocks.as_deref(), &mut u).unwrap();
            info.iterations as u64
        })
        .collect()
}

fn check_sequence(dir: &Path, layout: &str, n: usize, systems: usize) -> Vec<(String, Run)> {
    generate(dir, n, systems, layout);
    let ks = matrices(dir, systems);
    let fs: Vec<Vec<f64>> = (0..systems)
        .map(|s| mtx::read_vector(dir.join(format!("f_{s:04}.mtx"))).unwrap())
        .collect();
    let runs: Vec<(String, Run)> = SOLVERS
        .iter()
        .map(|s| (s.to_string(), solve(dir, s, systems)))
        .collect();
    let direct = &runs.iter().find(|(s, _)| s == "direct").unwrap().1;
    for (solver, r) in &runs {
        let j = &r.json;
        assert_eq!(j["solver"], solver.as_str());
        assert_eq!(j["systems"], systems);
        assert_eq!(j["n"], n);
        let per = j["per_system"].as_array().unwrap();
        assert_eq!(per.len(), systems);
        let total: u64 = per.iter().map(|p| p["iterations"].as_u64().unwrap()).sum();
        assert_eq!(j["total_iterations"].as_u64().unwrap(), total);
        // The total time is the sum of the systems' times (to rounding of the sum).
        let wall = j["wall_s"].as_f64().unwrap();
        let sum: f64 = per.iter().map(|p| p["time_s"].as_f64().unwrap()).sum();
        assert!(
            (wall - sum).abs() <= 1e-9 * sum + 1e-12,
            "{layout} {solver}: wall_s {wall} != Σ time_s {sum}"
        );
        // Independent truth for the iteration counts: the library on the same matrices.
        let expected = library_iterations(dir, &ks, &fs, solver);
        let reported: Vec<u64> = per
            .iter()
            .map(|p| p["iterations"].as_u64().unwrap())
            .collect();
        assert_eq!(
            reported, expected,
            "{layout} {solver}: iterations differ from a direct call of the library"
        );
        for (s, p) in per.iter().enumerate() {
            // Independent truth: the residual recomputed from the files.
            let ku = spmv(&ks[s], &r.solutions[s]);
            let res: Vec<f64> = fs[s].iter().zip(&ku).map(|(f, k)| f - k).collect();
            let rel = norm(&res) / norm(&fs[s]);
            let bound = if solver == "direct" {
                1e-12
            } else {
                10.0 * TOL
            };
            assert!(
                rel <= bound,
                "{layout} {solver} system {s}: ‖f−Ku‖/‖f‖ = {rel:e} > {bound:e}"
            );
            let reported = p["rel_residual"].as_f64().unwrap();
            assert!(
                (reported - rel).abs() <= 1e-3 * rel + 1e-13,
                "{layout} {solver} system {s}: reported rel_residual {reported:e}, recomputed {rel:e}"
            );
            let d = rel_diff(&r.solutions[s], &direct.solutions[s]);
            assert!(
                d <= AGREE,
                "{layout} {solver} system {s}: ‖u − u_direct‖/‖u_direct‖ = {d:e} > {AGREE:e}"
            );
        }
    }
    runs
}

#[test]
fn all_solvers_agree_in_both_layouts() {
    let (n, systems) = (900, 6);
    let dk_runs = check_sequence(&tmp("seq-dk"), "dk", n, systems);
    let whole_dir = tmp("seq-whole");
    let whole_runs = check_sequence(&whole_dir, "whole", n, systems);
    for ((solver, a), (_, b)) in dk_runs.iter().zip(&whole_runs) {
        if solver == "srks-explicit" {
            // With whole matrices it runs as plain SRKS, with changes as explicit SRKS.
            assert!(
                b.stderr.contains("falling back to plain srks"),
                "{}",
                b.stderr
            );
            for s in 0..systems {
                let d = rel_diff(&a.solutions[s], &b.solutions[s]);
                assert!(d <= AGREE, "srks-explicit dK vs whole, system {s}: {d:e}");
            }
        } else {
            // Both layouts give bit-identical matrices, so deterministic solvers agree
            // bit for bit.
            assert_eq!(
                a.solutions, b.solutions,
                "{solver}: dK and whole layouts differ"
            );
        }
    }
}

#[test]
fn human_table_and_help() {
    let dir = tmp("table");
    generate(&dir, 100, 3, "dk");
    let out = run(&[
        "--dir",
        dir.to_str().unwrap(),
        "--solver",
        "pcg",
        "--threads",
        "2",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("rel_residual") && text.contains("total: 3 systems"),
        "{text}"
    );
    let help = run(&["--help"]);
    let help = String::from_utf8_lossy(&help.stdout);
    for word in ["generate", "dK_KKKK.mtx", "f_KKKK.mtx", "srks-explicit"] {
        assert!(help.contains(word), "--help lacks {word}: {help}");
    }
}

/// Runs the solver on `dir` expecting a clean failure whose message contains every needle.
fn expect_failure(dir: &Path, needles: &[&str]) {
    let out = run(&["--dir", dir.to_str().unwrap(), "--solver", "srks-explicit"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "expected failure on {}, got success",
        dir.display()
    );
    assert_eq!(
        out.status.code(),
        Some(1),
        "a clean error exit, not a panic: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "message should contain {n:?}: {stderr}");
    }
}

/// A fresh small sequence (n = 50, 4 systems, dK layout) to corrupt.
fn fresh(name: &str) -> PathBuf {
    let d = tmp(name);
    generate(&d, 50, 4, "dk");
    d
}

fn replace_line(path: &Path, line: usize, text: &str) {
    let body = std::fs::read_to_string(path).unwrap();
    let mut lines: Vec<String> = body.lines().map(str::to_string).collect();
    lines[line - 1] = text.to_string();
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
}

#[test]
fn malformed_inputs_fail_with_file_and_line() {
    // Bad header.
    let d = fresh("bad-header");
    replace_line(
        &d.join("K_0000.mtx"),
        1,
        "%%MatrixMarket matrix coordinate complex symmetric",
    );
    expect_failure(&d, &["K_0000.mtx:1:", "complex"]);

    // Missing first right-hand side.
    let d = fresh("missing-f");
    std::fs::remove_file(d.join("f_0000.mtx")).unwrap();
    expect_failure(&d, &["f_0000.mtx", "missing"]);

    // A right-hand side without its matrix.
    let d = fresh("missing-dk");
    std::fs::remove_file(d.join("dK_0002.mtx")).unwrap();
    expect_failure(&d, &["f_0002.mtx", "dK_0002.mtx"]);

    // Both a whole matrix and a change for the same system.
    let d = fresh("both");
    std::fs::copy(d.join("K_0000.mtx"), d.join("K_0001.mtx")).unwrap();
    expect_failure(&d, &["K_0001.mtx", "dK_0001.mtx", "both"]);

    // Size mismatch in a later right-hand side: found before any solve.
    let d = fresh("size");
    mtx::write_vector(d.join("f_0003.mtx"), &[1.0; 49]).unwrap();
    expect_failure(&d, &["f_0003.mtx:2:", "49", "50"]);
    let d = fresh("size-dk");
    replace_line(&d.join("dK_0002.mtx"), 3, "51 51 0");
    expect_failure(&d, &["dK_0002.mtx:3:", "51"]);

    // Non-symmetric general matrix where a symmetric one is required.
    let d = fresh("nonsym");
    let mut k = mtx::read_symmetric(d.join("K_0000.mtx")).unwrap();
    // Perturb one off-diagonal entry of row 1 only.
    let p = (k.row_ptr[1]..k.row_ptr[2])
        .find(|&p| k.col_idx[p] != 1)
        .unwrap();
    k.values[p] *= 2.0;
    let mut body = String::from("%%MatrixMarket matrix coordinate real general\n");
    body += &format!("50 50 {}\n", k.values.len());
    for i in 0..50 {
        for p in k.row_ptr[i]..k.row_ptr[i + 1] {
            body += &format!("{} {} {:e}\n", i + 1, k.col_idx[p] + 1, k.values[p]);
        }
    }
    std::fs::write(d.join("K_0000.mtx"), body).unwrap();
    expect_failure(&d, &["K_0000.mtx:", "not symmetric"]);

    // NaN in a right-hand side (line 5 = third value) and in a change.
    let d = fresh("nan-f");
    replace_line(&d.join("f_0000.mtx"), 5, "NaN");
    expect_failure(&d, &["f_0000.mtx:5:", "non-finite"]);
    let d = fresh("nan-dk");
    replace_line(&d.join("dK_0001.mtx"), 4, "1 1 nan");
    expect_failure(&d, &["dK_0001.mtx:4:", "non-finite"]);

    // A change outside the sparsity pattern of K.
    let d = fresh("pattern");
    let body = "%%MatrixMarket matrix coordinate real symmetric\n50 50 2\n1 1 -0.5\n50 1 0.25\n";
    std::fs::write(d.join("dK_0002.mtx"), body).unwrap();
    expect_failure(&d, &["dK_0002.mtx:4:", "(50, 1)", "sparsity pattern"]);

    // A missing directory.
    expect_failure(
        &tmp("gone").join("nothing"),
        &["nothing", "not a directory"],
    );
}

#[test]
fn direct_update_orderings_agree_and_a_bad_ordering_is_refused() {
    let dir = tmp("orderings");
    generate(&dir, 400, 4, "dk");
    let amd = solve_with(&dir, "direct-update", &["--ordering", "amd"], 4);
    let nd = solve_with(&dir, "direct-update", &["--ordering", "nd"], 4);
    for s in 0..4 {
        let d = rel_diff(&amd.solutions[s], &nd.solutions[s]);
        assert!(d <= 1e-10, "system {s}: amd vs nd differ by {d:e}");
    }
    let out = run(&[
        "--dir",
        dir.to_str().unwrap(),
        "--solver",
        "direct-update",
        "--ordering",
        "rcm",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown ordering `rcm`"), "{err}");
}

#[test]
fn out_of_range_parameters_are_refused_before_reading_files() {
    // The directory does not exist: the parameter must be reported first.
    let dir = tmp("bad-params").join("missing");
    let dir = dir.to_str().unwrap();
    for (flag, value, needle) in [
        (
            "--tol",
            "2",
            "tol = 2 is out of range: expected 0 < tol < 1",
        ),
        ("--tol", "0", "tol = 0 is out of range"),
        (
            "--xi",
            "-1",
            "xi = -1 is out of range: expected finite xi >= 0",
        ),
        ("--delta", "nan", "delta = NaN is out of range"),
        ("--threads", "0", "threads = 0 is out of range"),
        ("--max-iter", "0", "max_iter = 0 is out of range"),
        (
            "--srks-refresh-every",
            "0",
            "srks_refresh_every = 0 is out of range",
        ),
    ] {
        let arg = format!("{flag}={value}");
        let out = run(&["--dir", dir, "--solver", "srks", &arg]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{flag} {value}: {stderr}");
        assert!(stderr.contains(needle), "{flag} {value}: {stderr}");
        assert!(!stderr.contains("not a directory"), "{stderr}");
    }
}
