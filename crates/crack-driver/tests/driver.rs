//! End-to-end runs of the loading algorithms against independent references: the crack
//! path of every solver equals the direct solver's, runs are deterministic, resume after
//! SIGKILL continues the same path, bad input is rejected with a clear message.

use std::path::{Path, PathBuf};
use std::process::Command;

use crack_driver::config::{Algorithm, RunConfig};
use crack_driver::results::{StepRecord, read_results};
use crack_driver::run::{RunOptions, RunStatus, SolverChoice, run};
use krylov_recycle::{FillOrdering, ProjectorStorage, RitzChoice};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crack-driver-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// P0's boundary conditions on a smaller lattice.
fn small_p0(cells: u32, max_steps: usize) -> RunConfig {
    let mut c = RunConfig::builtin("p0").unwrap();
    c.scale_cells(&[cells, cells]).unwrap();
    c.loading.max_steps = max_steps;
    c
}

/// The bond broken at each step.
fn bonds(steps: &[StepRecord]) -> Vec<u32> {
    steps.iter().map(|s| s.broken_bond).collect()
}

fn run_with(config: &RunConfig, solver: &str, out: &Path) -> crack_driver::run::RunSummary {
    let options = RunOptions::new(solver.parse::<SolverChoice>().unwrap(), out.to_path_buf());
    run(config, &options).unwrap()
}

#[test]
fn every_solver_breaks_the_same_bonds_as_direct() {
    let config = small_p0(14, 40);
    let reference = tmp("direct.h5");
    run_with(&config, "direct", &reference);
    let (_, _, ref_steps, _) = read_results(&reference).unwrap();
    assert_eq!(ref_steps.len(), 40);
    for solver in [
        "pcg",
        "pcg-reortho",
        "girks",
        "srks",
        "srks-explicit",
        "direct-update",
    ] {
        let out = tmp(&format!("{solver}.h5"));
        let summary = run_with(&config, solver, &out);
        assert!(summary.max_rel_residual <= 1e-7, "{solver}: {summary:?}");
        let (_, _, steps, _) = read_results(&out).unwrap();
        assert_eq!(steps.len(), ref_steps.len(), "{solver}");
        for (k, (a, b)) in steps.iter().zip(&ref_steps).enumerate() {
            assert_eq!(
                a.broken_bond, b.broken_bond,
                "{solver}: step {k} broke another bond"
            );
            let rel = (a.force - b.force).abs() / b.force.abs();
            assert!(
                rel <= 1e-6,
                "{solver}: step {k} force {} vs {}",
                a.force,
                b.force
            );
        }
    }
}

#[test]
fn runs_are_deterministic_for_any_thread_count() {
    let config = small_p0(12, 30);
    for solver in ["srks-explicit", "direct-update"] {
        let a = tmp(&format!("det1-{solver}.h5"));
        let b = tmp(&format!("det2-{solver}.h5"));
        let mut options = RunOptions::new(solver.parse().unwrap(), a.clone());
        options.threads = 1;
        run(&config, &options).unwrap();
        options.out = b.clone();
        options.threads = 2;
        run(&config, &options).unwrap();
        let (ma, mesh_a, sa, fa) = read_results(&a).unwrap();
        let (mb, mesh_b, sb, fb) = read_results(&b).unwrap();
        assert_eq!(ma.seed, mb.seed);
        assert_eq!(mesh_a, mesh_b);
        assert_eq!(sa.len(), sb.len(), "{solver}");
        for (x, y) in sa.iter().zip(&sb) {
            // Everything but the wall-clock time must be identical bit for bit.
            assert_eq!(x.broken_bond, y.broken_bond, "{solver}");
            assert_eq!(x.load_factor.to_bits(), y.load_factor.to_bits(), "{solver}");
            assert_eq!(x.force.to_bits(), y.force.to_bits(), "{solver}");
            assert_eq!(x.iterations, y.iterations, "{solver}");
            assert_eq!(
                x.rel_residual.to_bits(),
                y.rel_residual.to_bits(),
                "{solver}"
            );
        }
        assert_eq!(fa.broken, fb.broken, "{solver}");
        assert!(
            fa.displacement
                .iter()
                .zip(&fb.displacement)
                .all(|(x, y)| x.to_bits() == y.to_bits()),
            "{solver}"
        );
    }
}

#[test]
fn monotonic_with_a_coarse_step_breaks_several_bonds_per_load() {
    let mut config = small_p0(12, 40);
    config.loading.algorithm = Algorithm::Monotonic;
    config.loading.increment = 0.5;
    let out = tmp("mono.h5");
    run_with(&config, "direct", &out);
    let (_, _, steps, _) = read_results(&out).unwrap();
    assert!(!steps.is_empty());
    // Load levels never decrease and are multiples of the increment.
    for w in steps.windows(2) {
        assert!(w[1].load_factor >= w[0].load_factor);
    }
    // The first level is the first critical factor λ₁ (a multiple of the increment
    // 0.5·λ₁); every later level is a multiple of the increment.
    let inc = steps[0].load_factor * config.loading.increment;
    for s in &steps {
        let m = s.load_factor / inc;
        assert!(
            (m - m.round()).abs() < 1e-9,
            "level {} not a multiple of {inc}",
            s.load_factor
        );
    }
    assert!(
        steps.iter().any(|s| s.n_broken > 1),
        "coarse steps should break bonds together"
    );
}

#[test]
fn monotonic_without_equilibrium_raises_the_load_after_every_solve() {
    let mut config = small_p0(12, 40);
    config.loading.algorithm = Algorithm::Monotonic;
    config.loading.increment = 0.5;
    let breaking_loads = |config: &RunConfig, name: &str| -> Vec<f64> {
        let out = tmp(name);
        run_with(config, "direct", &out);
        let (_, _, steps, _) = read_results(&out).unwrap();
        steps
            .iter()
            .filter(|s| s.n_broken > 0)
            .map(|s| s.load_factor)
            .collect()
    };
    let equilibrated = breaking_loads(&config, "mono-eq.h5");
    config.loading.equilibrate = false;
    let paper = breaking_loads(&config, "mono-paper.h5");

    // The default re-solves at a load until nothing breaks there: some load breaks
    // bonds in more than one solve. The paper's algorithm never solves twice at a load.
    assert!(
        equilibrated.windows(2).any(|w| w[0] == w[1]),
        "{equilibrated:?}"
    );
    assert!(
        paper.windows(2).all(|w| w[1] > w[0]),
        "load repeated: {paper:?}"
    );
    // Both start from the same first solve.
    assert_eq!(paper[0].to_bits(), equilibrated[0].to_bits());
}

#[test]
fn a_run_to_failure_stops_and_says_so() {
    let config = small_p0(8, 2000);
    let out = tmp("fail.h5");
    let summary = run_with(&config, "direct", &out);
    assert!(summary.failed, "{summary:?}");
    let text = summary.status.to_string();
    assert!(
        matches!(summary.status, RunStatus::LoadedSetCut { .. })
            && text.contains("cut from the supports"),
        "{text}"
    );
    let (_, _, steps, finals) = read_results(&out).unwrap();
    assert_eq!(steps.len(), summary.steps);
    assert_eq!(finals.status, text);
    assert_eq!(
        finals.broken.iter().filter(|&&b| b != 0).count(),
        summary.broken_bonds
    );
}

#[test]
fn unwritable_output_fails_before_computing() {
    let config = small_p0(8, 5);
    let options = RunOptions::new(
        "direct".parse().unwrap(),
        PathBuf::from("/nonexistent-dir/sub/out.h5"),
    );
    let err = run(&config, &options).unwrap_err();
    assert!(
        format!("{err:#}").contains("/nonexistent-dir/sub/out.h5"),
        "{err:#}"
    );
}

#[test]
fn library_errors_say_what_failed() {
    use crack_driver::error::DriverError;
    fn send_sync<T: Send + Sync + 'static>() {}
    send_sync::<DriverError>();

    let config = small_p0(8, 5);
    let err = "cholmod".parse::<SolverChoice>().unwrap_err();
    assert!(matches!(&err, DriverError::UnknownSolver { name } if name == "cholmod"));
    assert!(err.to_string().contains("srks-explicit"), "{err}");

    let mut options = RunOptions::new("direct".parse().unwrap(), tmp("certify.h5"));
    options.certify = true;
    options.certify_load_tol = f64::NAN;
    let err = run(&config, &options).unwrap_err();
    assert!(matches!(err, DriverError::InvalidOptions(_)), "{err}");
    assert!(err.to_string().contains("--certify-load-tol"), "{err}");

    let missing = tmp("never-written.h5");
    let mut options = RunOptions::new("direct".parse().unwrap(), missing.clone());
    options.resume = true;
    let err = run(&config, &options).unwrap_err();
    assert!(
        matches!(&err, DriverError::Resume { path, .. } if path == &missing),
        "{err}"
    );
    assert!(err.to_string().contains("never-written.h5"), "{err}");

    let mut bad = config.clone();
    bad.problem.h = 1e-9;
    let err = crack_driver::model::Problem::build(&bad).unwrap_err();
    assert!(matches!(err, DriverError::Mesh(_)), "{err}");
    assert!(err.to_string().contains("h (cell size)"), "{err}");
}

fn crack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_crack"))
}

#[test]
fn cli_rejects_bad_input_with_clear_messages() {
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["run", "--solver", "cholmod", "--out", "x.h5"],
            "unknown solver `cholmod`",
        ),
        (
            vec!["run", "--problem", "p7", "--out", "x.h5"],
            "unknown problem `p7`",
        ),
        (
            vec!["mesh", "--config", "/no/such/file.toml"],
            "/no/such/file.toml",
        ),
        (vec!["mesh", "--cells", "0,4"], "cells"),
        (vec!["mesh", "--disorder", "1.5"], "problem.disorder"),
        (
            vec!["run", "--ordering", "rcm", "--out", "x.h5"],
            "unknown ordering `rcm`",
        ),
        (vec!["mesh", "--parts", "0"], "--parts 0"),
    ];
    for (args, needle) in cases {
        let out = crack().args(&args).output().unwrap();
        assert!(!out.status.success(), "{args:?} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    // A config file with a NaN material value.
    let mut c = RunConfig::builtin("p0").unwrap();
    c.scale_cells(&[8, 8]).unwrap();
    let text = c.to_toml().replace("eps_cr = 0.001", "eps_cr = nan");
    assert!(text.contains("eps_cr = nan"));
    let path = tmp("nan.toml");
    std::fs::write(&path, text).unwrap();
    let out = crack()
        .args(["mesh", "--config"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("material.eps_cr"));
}

#[test]
fn mesh_json_reports_the_matrix_features() {
    let out = crack()
        .args(["mesh", "--problem", "p0", "--cells", "16,16", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["particles"], 256);
    assert_eq!(v["dofs"], 768);
    let bonds = v["bonds"].as_u64().unwrap() as usize;
    assert_eq!(v["nnz"].as_u64().unwrap() as usize, (256 + 2 * bonds) * 9);
    for key in [
        "problem",
        "dim",
        "free_dofs",
        "mean_connectivity",
        "mesh_s",
        "assembly_s",
    ] {
        assert!(!v[key].is_null(), "missing {key}");
    }
}

#[test]
fn mesh_parts_sizes_the_decomposed_run() {
    let json = |args: &[&str]| -> serde_json::Value {
        let out = crack().args(args).output().unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let pb = ["--problem", "pb", "--cells", "7,7,7"];
    let plan = json(&[&["mesh", "--parts", "3", "--json"][..], &pb[..]].concat());
    let plan = &plan["decomposition"];
    let parts = plan["part"].as_array().unwrap();
    assert_eq!(parts.len(), 3);
    let out = tmp("pb7-dd.h5");
    let run = json(
        &[
            &[
                "run",
                "--solver",
                "dd",
                "--parts",
                "3",
                "--max-steps",
                "1",
                "--json",
            ][..],
            &["--out", out.to_str().unwrap()][..],
            &pb[..],
        ]
        .concat(),
    );
    let run = &run["decomposition"];
    assert_eq!(plan["interface"], run["interface"]);
    let sum = |key: &str| parts.iter().map(|p| p[key].as_u64().unwrap()).sum::<u64>();
    assert_eq!(
        sum("interior_dofs"),
        run["rank_interior_dofs"][0].as_u64().unwrap()
    );
    assert_eq!(
        sum("interior_entries"),
        run["rank_factor_entries"][0].as_u64().unwrap()
    );
    assert_eq!(
        sum("neumann_entries"),
        run["rank_neumann_entries"][0].as_u64().unwrap()
    );
    let largest = parts
        .iter()
        .map(|p| p["factor_bytes"].as_u64().unwrap())
        .max();
    assert_eq!(plan["largest_factor_bytes"].as_u64(), largest);
}

#[test]
fn resume_after_sigkill_continues_the_same_crack_path() {
    let steps = 150;
    let reference = tmp("uninterrupted.h5");
    let killed = tmp("killed.h5");
    let base_args = |out: &Path| {
        let mut c = crack();
        c.args([
            "run",
            "--problem",
            "p0",
            "--cells",
            "20,20",
            "--solver",
            "pcg",
            "--checkpoint-every",
            "3",
            "--quiet",
            "--max-steps",
        ])
        .arg(steps.to_string())
        .arg("--out")
        .arg(out);
        c
    };
    assert!(base_args(&reference).status().unwrap().success());
    let (_, _, ref_steps, _) = read_results(&reference).unwrap();

    // Kill a real run part-way, once at least one checkpoint exists.
    let mut child = base_args(&killed).spawn().unwrap();
    let start = std::time::Instant::now();
    loop {
        std::thread::sleep(std::time::Duration::from_millis(20));
        if let Ok((_, _, s, _)) = read_results(&killed)
            && s.len() >= 10
        {
            break;
        }
        assert!(start.elapsed().as_secs() < 120, "no checkpoint appeared");
    }
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success());
    let (_, _, partial, finals) = read_results(&killed).unwrap();
    assert_eq!(finals.status, "running");
    assert!(partial.len() < steps, "the run finished before the kill");
    for (a, b) in partial.iter().zip(&ref_steps) {
        assert_eq!(a.broken_bond, b.broken_bond);
    }

    let out = crack()
        .args(["run", "--resume"])
        .arg(&killed)
        .args(["--quiet", "--max-steps", &steps.to_string()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (_, _, resumed, _) = read_results(&killed).unwrap();
    assert_eq!(bonds(&resumed), bonds(&ref_steps));
    for (x, y) in resumed.iter().zip(&ref_steps) {
        assert_eq!(x.force.to_bits(), y.force.to_bits());
    }
    // A finished run resumes as a no-op.
    let again = crack()
        .args(["run", "--resume"])
        .arg(&killed)
        .args(["--quiet", "--json"])
        .output()
        .unwrap();
    assert!(again.status.success());
    let (_, _, after, _) = read_results(&killed).unwrap();
    assert_eq!(after.len(), resumed.len());
}

/// A long first solve loses the orthogonality of its Lanczos vectors and yields ghost
/// copies of converged Ritz vectors; SRKS must drop the duplicates and still recycle
/// (before that was handled it kept no vector at all on lattices of this size).
#[test]
fn srks_recycles_after_a_long_first_solve() {
    let config = small_p0(40, 2);
    let mut options = RunOptions::new("srks-explicit".parse().unwrap(), tmp("long.h5"));
    // A weak preconditioner: the (scaled) IC(ξ) factor of a 40×40 lattice at ξ = 1e-3
    // converges in ~30 iterations, too few to lose orthogonality.
    options.xi = Some(1e-1);
    let s = run(&config, &options).unwrap();
    assert!(s.first_system_iterations > 150, "{s:?}");
    assert!(s.ritz_vectors > 0, "{s:?}");
    let later = s.total_iterations - s.first_system_iterations;
    assert!(later < s.first_system_iterations, "{s:?}");
}

/// With a weak preconditioner the first solve is long and its Ritz set holds a ghost
/// pair that still factors (relative pivot ~1e-14); kept, it made CG diverge on the next
/// system. Both SRKS variants must follow `direct` step by step.
#[test]
fn srks_with_a_weak_preconditioner_follows_direct() {
    let config = small_p0(16, 30);
    let reference = tmp("weak-direct.h5");
    run_with(&config, "direct", &reference);
    let (_, _, ref_steps, _) = read_results(&reference).unwrap();
    for solver in ["srks", "srks-explicit", "srks-adaptive"] {
        let out = tmp(&format!("weak-{solver}.h5"));
        let mut options = RunOptions::new(solver.parse().unwrap(), out.clone());
        options.xi = Some(1e-3);
        let s = run(&config, &options).unwrap();
        assert!(s.max_rel_residual <= 1e-8, "{solver}: {s:?}");
        assert!(s.ritz_vectors > 0, "{solver}: {s:?}");
        let (_, _, steps, _) = read_results(&out).unwrap();
        assert_eq!(bonds(&steps), bonds(&ref_steps), "{solver}");
    }
}

/// Keeping only the Ritz vectors that pay for themselves (`--ritz paying`) keeps fewer of
/// them than all converged ones, follows `direct`, and a resumed run keeps the choice:
/// it ends as the whole run does.
#[test]
fn srks_keeping_paying_ritz_vectors_follows_direct() {
    let config = small_p0(24, 30);
    let reference = tmp("paying-direct.h5");
    run_with(&config, "direct", &reference);
    let (_, _, ref_steps, _) = read_results(&reference).unwrap();
    let solve = |choice: RitzChoice, name: &str, max_steps: Option<usize>| {
        let out = tmp(&format!("ritz-{name}.h5"));
        let mut options = RunOptions::new("srks-explicit".parse().unwrap(), out.clone());
        // A weak preconditioner: a long first solve, many converged Ritz values.
        options.xi = Some(1e-1);
        options.ritz_choice = choice;
        let mut short = config.clone();
        if let Some(m) = max_steps {
            short.loading.max_steps = m;
        }
        (run(&short, &options).unwrap(), out, options)
    };
    let (all, _, _) = solve(RitzChoice::Converged, "converged", None);
    let (paying, out, _) = solve(RitzChoice::Paying, "paying", None);
    assert!(
        paying.ritz_vectors > 0 && paying.ritz_vectors < all.ritz_vectors,
        "paying {} vectors, converged {}",
        paying.ritz_vectors,
        all.ritz_vectors
    );
    assert!(paying.max_rel_residual <= 1e-8, "{paying:?}");
    let (meta, _, steps, _) = read_results(&out).unwrap();
    assert!(
        meta.extra.contains(&("ritz".into(), "paying".into())),
        "{meta:?}"
    );
    assert_eq!(bonds(&steps), bonds(&ref_steps));
    for (a, b) in steps.iter().zip(&ref_steps) {
        assert!((a.force - b.force).abs() <= 1e-6 * b.force.abs());
    }

    // Stopped after 12 systems and resumed (with the default choice in the options: the
    // file's choice wins), the run ends with the whole run's iterations, one for one.
    let (_, cut, mut options) = solve(RitzChoice::Paying, "paying-cut", Some(12));
    options.ritz_choice = RitzChoice::Converged;
    resume_gives_the_whole_run(&config, options, &cut, &steps);
}

/// Resumes the run of `options` stopped in `cut` up to `config`'s steps and checks that
/// it breaks the bonds of the uninterrupted `whole` with its iterations after the resume.
fn resume_gives_the_whole_run(
    config: &RunConfig,
    mut options: RunOptions,
    cut: &Path,
    whole: &[StepRecord],
) {
    options.resume = true;
    options.max_steps_override = Some(config.loading.max_steps);
    run(config, &options).unwrap();
    let (_, _, resumed, _) = read_results(cut).unwrap();
    assert_eq!(bonds(&resumed), bonds(whole));
    let later = |s: &[StepRecord]| s[13..].iter().map(|x| x.iterations).collect::<Vec<_>>();
    assert_eq!(later(&resumed), later(whole), "iterations after the resume");
}

/// SRKS-explicit with its Ritz vectors stored in `f32` follows `direct`, records the
/// storage, and a resumed run keeps it: it ends with the whole run's iterations.
#[test]
fn srks_with_an_f32_projector_follows_direct() {
    let config = small_p0(24, 30);
    let reference = tmp("f32-direct.h5");
    run_with(&config, "direct", &reference);
    let (_, _, ref_steps, _) = read_results(&reference).unwrap();
    let solve = |name: &str, max_steps: Option<usize>| {
        let out = tmp(&format!("projector-{name}.h5"));
        let mut options = RunOptions::new("srks-explicit".parse().unwrap(), out.clone());
        options.xi = Some(1e-1);
        options.projector_storage = ProjectorStorage::Single;
        let mut short = config.clone();
        if let Some(m) = max_steps {
            short.loading.max_steps = m;
        }
        (run(&short, &options).unwrap(), out, options)
    };
    let (whole, out, _) = solve("f32", None);
    assert!(
        whole.ritz_vectors > 0 && whole.max_rel_residual <= 1e-8,
        "{whole:?}"
    );
    let (meta, _, steps, _) = read_results(&out).unwrap();
    assert!(
        meta.extra.contains(&("projector".into(), "f32".into())),
        "{meta:?}"
    );
    assert_eq!(bonds(&steps), bonds(&ref_steps));
    for (a, b) in steps.iter().zip(&ref_steps) {
        assert!((a.force - b.force).abs() <= 1e-6 * b.force.abs());
    }
    let (_, cut, mut options) = solve("f32-cut", Some(12));
    options.projector_storage = ProjectorStorage::Double;
    resume_gives_the_whole_run(&config, options, &cut, &steps);
}

/// Certified early stopping saves iterations and keeps the crack path of `direct`.
#[test]
fn certified_solves_follow_direct_with_fewer_iterations() {
    for (problem, cells, steps) in [("p0", vec![16, 16], 40), ("pa", vec![120, 15], 25)] {
        let mut config = RunConfig::builtin(problem).unwrap();
        config.scale_cells(&cells).unwrap();
        config.loading.max_steps = steps;
        let reference = tmp(&format!("cert-direct-{problem}.h5"));
        run_with(&config, "direct", &reference);
        let (_, _, ref_steps, _) = read_results(&reference).unwrap();
        for solver in ["pcg", "srks-explicit"] {
            let full = run_with(
                &config,
                solver,
                &tmp(&format!("full-{problem}-{solver}.h5")),
            );
            let out = tmp(&format!("cert-{problem}-{solver}.h5"));
            let mut options = RunOptions::new(solver.parse().unwrap(), out.clone());
            options.certify = true;
            let s = run(&config, &options).unwrap();
            let (_, _, got, _) = read_results(&out).unwrap();
            assert_eq!(bonds(&got), bonds(&ref_steps), "{problem} {solver}");
            assert!(s.certified_steps > 0, "{problem} {solver}: {s:?}");
            assert!(
                s.total_iterations < full.total_iterations,
                "{problem} {solver}: {} vs {}",
                s.total_iterations,
                full.total_iterations
            );
            for (a, b) in got.iter().zip(&ref_steps) {
                let rel = (a.force - b.force).abs() / b.force.abs();
                assert!(
                    rel < 3.0 * options.certify_load_tol,
                    "{problem} {solver}: force {} vs {}",
                    a.force,
                    b.force
                );
            }
        }
    }
}

/// `--dump-systems` writes the sequence and a dof map whose rows match the matrix: the
/// rigid-body modes built from `dofs.csv` are in the null space of every dumped row that
/// does not touch a prescribed particle.
#[test]
fn dumped_dof_map_gives_the_rigid_body_modes() {
    let config = small_p0(10, 3);
    let dir = tmp("dump");
    let mut options = RunOptions::new("direct".parse().unwrap(), tmp("dump.h5"));
    options.dump_systems = Some(dir.clone());
    run(&config, &options).unwrap();
    for f in [
        "K_0000.mtx",
        "dK_0001.mtx",
        "dK_0002.mtx",
        "f_0002.mtx",
        "dofs.csv",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let k = krylov_recycle::mtx::read_symmetric(dir.join("K_0000.mtx")).unwrap();
    let csv = std::fs::read_to_string(dir.join("dofs.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), k.nrows);
    let problem = crack_driver::model::Problem::build(&config).unwrap();
    // Particles with a prescribed dof and their neighbours: their rows see the supports.
    let mut near = problem.constrained.clone();
    for b in &problem.lattice.bonds {
        if problem.constrained[b.i as usize] || problem.constrained[b.j as usize] {
            near[b.i as usize] = true;
            near[b.j as usize] = true;
        }
    }
    let modes: [fn(&[f64]) -> f64; 3] = [
        |r| f64::from(u8::from(r[2] == 0.0)),
        |r| f64::from(u8::from(r[2] == 1.0)),
        // In-plane rotation: (−y, x, 1).
        |r| match r[2] as usize {
            0 => -r[4],
            1 => r[3],
            _ => 1.0,
        },
    ];
    let scale = k.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut checked = 0;
    for mode in modes {
        let v: Vec<f64> = rows.iter().map(|r| mode(r)).collect();
        let mut kv = vec![0.0; k.nrows];
        k.spmv(&v, &mut kv);
        for (f, r) in rows.iter().enumerate() {
            assert_eq!(r[0] as usize, f);
            if !near[r[1] as usize] {
                assert!(kv[f].abs() <= 1e-9 * scale * 10.0, "dof {f}: {}", kv[f]);
                checked += 1;
            }
        }
    }
    assert!(checked > 100, "{checked}");
}

#[test]
fn direct_update_follows_direct_in_3d_with_either_ordering() {
    let mut config = RunConfig::builtin("pb").unwrap();
    config.scale_cells(&[6, 6, 6]).unwrap();
    config.loading.max_steps = 15;
    let reference = tmp("pb-direct.h5");
    run_with(&config, "direct", &reference);
    let (_, _, ref_steps, _) = read_results(&reference).unwrap();
    assert_eq!(ref_steps.len(), 15);
    for ordering in [FillOrdering::Amd, FillOrdering::NestedDissection] {
        let out = tmp(&format!("pb-direct-update-{ordering}.h5"));
        let mut options = RunOptions::new("direct-update".parse().unwrap(), out.clone());
        options.ordering = ordering;
        let summary = run(&config, &options).unwrap();
        assert!(summary.max_rel_residual <= 1e-10, "{ordering}: {summary:?}");
        let (_, _, steps, _) = read_results(&out).unwrap();
        assert_eq!(bonds(&steps), bonds(&ref_steps), "{ordering}");
    }
}

#[test]
fn mesh_factor_reports_both_orderings() {
    let out = crack()
        .args([
            "mesh",
            "--problem",
            "pb",
            "--cells",
            "6,6,6",
            "--factor",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let factor = v["factor"].as_array().expect("factor rows");
    let names: Vec<&str> = factor
        .iter()
        .map(|f| f["ordering"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["amd", "nd"]);
    let nnz_free = v["nnz_free"].as_u64().unwrap();
    let free = v["free_dofs"].as_u64().unwrap();
    for f in factor {
        // L holds at least the lower triangle of K.
        let nnz_l = f["nnz_l"].as_u64().unwrap();
        assert!(nnz_l >= (nnz_free + free) / 2, "{f}");
        assert!(f["bytes"].as_u64().unwrap() >= 8 * nnz_l, "{f}");
        assert!(f["factor_flops"].as_f64().unwrap() > 0.0, "{f}");
    }
}

/// The three-point bend on a small lattice: at step 65 the crack cuts a fragment of 84
/// particles loose from the supports, and the run pins it (springs on its diagonal).
fn small_pa_with_fragment() -> RunConfig {
    let mut c = RunConfig::builtin("pa").unwrap();
    c.scale_cells(&[80, 10]).unwrap();
    c.problem.seed = 2;
    c
}

/// An IC factor of K⁰ cannot follow the springs of a pinned fragment: the iterations of
/// every system after the pin used to be 6× those before it (PA at full size: 20×). The
/// driver rebuilds the preconditioner from the pinned matrix; the crack path must stay
/// the direct solver's, the iterations near their level before the pin, and a run
/// resumed after the pin must rebuild the same factor (bit-identical forces). SRKS
/// harvests new Ritz vectors from the system after the pin, and they must deflate: from
/// the next system on it takes fewer iterations than PCG.
#[test]
fn a_pinned_fragment_keeps_the_iterations_and_the_crack_path() {
    let config = small_pa_with_fragment();
    let reference = tmp("pa-fragment-direct.h5");
    run_with(&config, "direct", &reference);
    let (_, _, ref_steps, ref_final) = read_results(&reference).unwrap();
    assert_eq!(ref_final.fragments.len(), 1, "{:?}", ref_final.fragments);
    let (pin_step, particles) = ref_final.fragments[0];
    assert!(particles >= 50, "fragment of {particles} particles");
    let pin = pin_step as usize;
    assert!(pin + 5 < ref_steps.len(), "too few systems after the pin");
    let mut after_harvest = Vec::new();
    for solver in ["pcg", "srks-explicit"] {
        let out = tmp(&format!("pa-fragment-{solver}.h5"));
        let whole = run_with(&config, solver, &out);
        let (_, _, steps, finals) = read_results(&out).unwrap();
        assert_eq!(bonds(&steps), bonds(&ref_steps), "{solver}");
        assert_eq!(finals.fragments, ref_final.fragments, "{solver}");
        let before = steps[..=pin].iter().map(|s| s.iterations).max().unwrap();
        let after = steps[pin + 1..].iter().map(|s| s.iterations).max().unwrap();
        assert!(
            2 * after <= 3 * before,
            "{solver}: up to {after} iterations per system after the pin, {before} before"
        );
        after_harvest.push(steps[pin + 2..].iter().map(|s| s.iterations).sum::<u32>());
        for s in &steps {
            assert!(
                s.rel_residual <= 1e-8,
                "{solver}: residual {}",
                s.rel_residual
            );
        }

        // Stop a few systems after the pin, then resume: the replay pins the fragment
        // again and must rebuild the same preconditioner.
        let cut = tmp(&format!("pa-fragment-{solver}-resumed.h5"));
        let mut short = config.clone();
        short.loading.max_steps = pin + 3;
        run_with(&short, solver, &cut);
        let mut options = RunOptions::new(solver.parse::<SolverChoice>().unwrap(), cut.clone());
        options.resume = true;
        options.max_steps_override = Some(config.loading.max_steps);
        let (_, _, stored, _) = read_results(&cut).unwrap();
        let stored_solve_s: f64 = stored.iter().map(|s| s.solve_time).sum();
        let summary = run(&config, &options).unwrap();
        let (_, _, resumed, _) = read_results(&cut).unwrap();
        let whole_solve_s: f64 = resumed.iter().map(|s| s.solve_time).sum();
        assert!(
            (summary.solve_s - whole_solve_s).abs() <= 1e-9 * whole_solve_s,
            "{solver}: solve time {} of {whole_solve_s} s",
            summary.solve_s
        );
        // Its wall time holds the earlier invocation's solves and this one's.
        let this_solve_s = whole_solve_s - stored_solve_s;
        assert!(
            summary.wall_s >= stored_solve_s + this_solve_s * (1.0 - 1e-9),
            "{solver}: wall {} s, stored solves {stored_solve_s} s, this invocation's {this_solve_s} s",
            summary.wall_s
        );
        assert_eq!(resumed.len(), steps.len(), "{solver}");
        // The resumed run's summary counts the whole file, as the uninterrupted run's.
        assert_eq!(summary.steps, whole.steps, "{solver}");
        assert_eq!(summary.total_iterations, whole.total_iterations, "{solver}");
        assert_eq!(
            summary.first_system_iterations, whole.first_system_iterations,
            "{solver}"
        );
        assert_eq!(
            summary.max_rel_residual.to_bits(),
            whole.max_rel_residual.to_bits(),
            "{solver}"
        );
        assert_eq!(summary.broken_bonds, whole.broken_bonds, "{solver}");
        for (k, (x, y)) in resumed.iter().zip(&steps).enumerate() {
            assert_eq!(x.broken_bond, y.broken_bond, "{solver}: step {k}");
            assert_eq!(x.force.to_bits(), y.force.to_bits(), "{solver}: step {k}");
            assert_eq!(x.iterations, y.iterations, "{solver}: step {k}");
        }
    }
    let [pcg, srks] = after_harvest[..] else {
        unreachable!()
    };
    assert!(
        4 * srks <= 3 * pcg,
        "from two systems after the pin: SRKS-explicit {srks} iterations, PCG {pcg}"
    );
}

/// The per-step time split adds up: the update is part of the solve, and the step holds
/// the solve and the criterion; only direct-update has an update, and every step after
/// the first absorbs its bond in the factor.
#[test]
fn step_times_split_the_step() {
    let config = small_p0(16, 12);
    for solver in ["direct-update", "pcg"] {
        let out = tmp(&format!("split-{solver}.h5"));
        run_with(&config, solver, &out);
        let (_, _, steps, _) = read_results(&out).unwrap();
        assert_eq!(steps.len(), 12);
        for (i, s) in steps.iter().enumerate() {
            assert!(
                s.update_time >= 0.0 && s.update_time <= s.solve_time,
                "{solver} {i}"
            );
            assert!(s.criterion_time > 0.0, "{solver} {i}");
            assert!(
                s.step_time >= s.solve_time + s.criterion_time,
                "{solver} {i}: {s:?}"
            );
            let updated = solver == "direct-update" && i > 0;
            assert_eq!(s.update_time > 0.0, updated, "{solver} {i}: {s:?}");
        }
    }
}

/// PB's boundary conditions on an 8³ lattice, to failure: `direct-update` (nested
/// dissection, whose top separators are cut into several panels at this size) breaks the
/// same bonds in the same order as `direct` (a fresh factorisation per system) with forces
/// within 1e-9 relative, and gives bitwise the same results on one and two threads.
#[test]
fn direct_update_follows_direct_to_failure_in_3d() {
    let mut config = RunConfig::builtin("pb").unwrap();
    config.scale_cells(&[8, 8, 8]).unwrap();
    config.loading.max_steps = 100_000;
    let reference = tmp("pb8-direct.h5");
    let summary = run_with(&config, "direct", &reference);
    assert!(summary.failed, "{summary:?}");
    let (_, _, ref_steps, _) = read_results(&reference).unwrap();
    assert!(ref_steps.len() > 50, "{}", ref_steps.len());
    let mut runs = Vec::new();
    for threads in [1, 2] {
        let out = tmp(&format!("pb8-direct-update-{threads}.h5"));
        let mut options = RunOptions::new("direct-update".parse().unwrap(), out.clone());
        options.ordering = FillOrdering::NestedDissection;
        options.threads = threads;
        let summary = run(&config, &options).unwrap();
        assert!(summary.max_rel_residual <= 1e-10, "{summary:?}");
        let (_, _, steps, fin) = read_results(&out).unwrap();
        assert_eq!(bonds(&steps), bonds(&ref_steps), "{threads} threads");
        for (i, (s, r)) in steps.iter().zip(&ref_steps).enumerate() {
            let rel = (s.force - r.force).abs() / r.force.abs().max(f64::MIN_POSITIVE);
            assert!(
                rel <= 1e-9,
                "{threads} threads, system {i}: force off by {rel:e}"
            );
        }
        runs.push((steps, fin));
    }
    let ((s1, f1), (s2, f2)) = (&runs[0], &runs[1]);
    for (a, b) in s1.iter().zip(s2) {
        assert_eq!(a.force.to_bits(), b.force.to_bits());
        assert_eq!(a.load_factor.to_bits(), b.load_factor.to_bits());
        assert_eq!(a.rel_residual.to_bits(), b.rel_residual.to_bits());
    }
    assert!(
        f1.displacement
            .iter()
            .zip(&f2.displacement)
            .all(|(x, y)| x.to_bits() == y.to_bits())
    );
}

/// The decomposed solver (`dd`) follows `direct` in 2D (with a pinned fragment) and in
/// 3D to failure, with bitwise the same results for 1 and 2 threads, and a dd run
/// resumed half-way ends as the uninterrupted one. Near failure the force is a small
/// fraction of its peak and its relative error grows: at the default tolerance 1e-8 a
/// late force of PB 8³ was off by 1.09e-6, at 1e-9 one of PB 6³ by 9.2e-7; the runs use
/// 1e-10 (1.1e-7 on PB 6³).
#[test]
fn dd_follows_direct_in_2d_and_3d() {
    let mut pb = RunConfig::builtin("pb").unwrap();
    pb.scale_cells(&[6, 6, 6]).unwrap();
    pb.loading.max_steps = 100_000;
    for (name, config, parts) in [("pa-fragment", small_pa_with_fragment(), 3), ("pb6", pb, 4)] {
        let reference = tmp(&format!("dd-{name}-direct.h5"));
        run_with(&config, "direct", &reference);
        let (_, _, ref_steps, ref_final) = read_results(&reference).unwrap();
        let mut runs = Vec::new();
        for threads in [1, 2] {
            let out = tmp(&format!("dd-{name}-{threads}.h5"));
            let mut options = RunOptions::new("dd".parse().unwrap(), out.clone());
            options.parts = parts;
            options.threads = threads;
            options.tol = Some(1e-10);
            let summary = run(&config, &options).unwrap();
            assert!(summary.max_rel_residual <= 1e-8, "{name}: {summary:?}");
            let (meta, _, steps, fin) = read_results(&out).unwrap();
            assert_eq!(meta.solver, "dd");
            assert_eq!(
                bonds(&steps),
                bonds(&ref_steps),
                "{name}, {threads} threads"
            );
            assert_eq!(fin.fragments, ref_final.fragments, "{name}");
            for (i, (s, r)) in steps.iter().zip(&ref_steps).enumerate() {
                let rel = (s.force - r.force).abs() / r.force.abs().max(f64::MIN_POSITIVE);
                assert!(rel <= 1e-6, "{name}, system {i}: force off by {rel:e}");
            }
            runs.push(steps);
        }
        for (a, b) in runs[0].iter().zip(&runs[1]) {
            assert_eq!(a.force.to_bits(), b.force.to_bits(), "{name}");
            assert_eq!(a.iterations, b.iterations, "{name}");
        }
        // Stop half-way, resume: the same bonds and forces as the whole run.
        let half = ref_steps.len() / 2;
        let cut = tmp(&format!("dd-{name}-resumed.h5"));
        let mut short = config.clone();
        short.loading.max_steps = half;
        let mut options = RunOptions::new("dd".parse().unwrap(), cut.clone());
        options.parts = parts;
        options.tol = Some(1e-10);
        run(&short, &options).unwrap();
        options.resume = true;
        options.max_steps_override = Some(config.loading.max_steps);
        run(&config, &options).unwrap();
        let (_, _, resumed, _) = read_results(&cut).unwrap();
        assert_eq!(bonds(&resumed), bonds(&ref_steps), "{name} resumed");
        for (i, (s, r)) in resumed.iter().zip(&runs[0]).enumerate() {
            let rel = (s.force - r.force).abs() / r.force.abs().max(f64::MIN_POSITIVE);
            assert!(
                rel <= 1e-6,
                "{name} resumed, system {i}: force off by {rel:e}"
            );
        }
    }
}
