//! `crack ensemble` against independent truth: every seed's file equals a single run of
//! that seed (for any job count), the table and the summary hold the values recomputed
//! from the seed files, finished seeds are skipped and interrupted ones resumed to the
//! same results (an ensemble killed by SIGKILL included), a failing seed is named, bad
//! input is rejected by name, and the ensemble figures are drawn.

use std::path::{Path, PathBuf};
use std::process::Command;

use crack_driver::config::RunConfig;
use crack_driver::ensemble::{
    ENSEMBLE_FILE, EnsembleOptions, SeedAction, read_table, seed_file_name,
};
use crack_driver::results::{FinalState, ResultWriter, StepRecord, read_results};
use crack_driver::run::{RunOptions, run};

const CELLS: u32 = 12;
const MAX_STEPS: usize = 60;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crack-ensemble-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    let _ = std::fs::remove_dir_all(&path);
    path
}

/// A file of the test directory, kept if it exists.
fn tmp_file(name: &str) -> PathBuf {
    std::env::temp_dir()
        .join(format!("crack-ensemble-tests-{}", std::process::id()))
        .join(name)
}

fn crack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_crack"))
}

/// P0's boundary conditions on a small lattice, as `--cells 12,12 --max-steps 60`.
fn small_p0() -> RunConfig {
    let mut c = RunConfig::builtin("p0").unwrap();
    c.scale_cells(&[CELLS, CELLS]).unwrap();
    c.loading.max_steps = MAX_STEPS;
    c
}

/// The run of `seed` alone, as `crack run --seed S --solver direct` makes it.
fn single_run(seed: u64, out: &Path) -> (Vec<StepRecord>, FinalState) {
    let mut config = small_p0();
    config.problem.seed = seed;
    let options = RunOptions::new("direct".parse().unwrap(), out.to_owned());
    run(&config, &options).unwrap();
    let (_, _, steps, last) = read_results(out).unwrap();
    (steps, last)
}

/// The steps agree bit for bit (timings aside), and so do the final states.
fn assert_same_run(
    a: &(Vec<StepRecord>, FinalState),
    b: &(Vec<StepRecord>, FinalState),
    what: &str,
) {
    assert_eq!(a.0.len(), b.0.len(), "{what}: step count");
    for (k, (x, y)) in a.0.iter().zip(&b.0).enumerate() {
        assert_eq!(x.broken_bond, y.broken_bond, "{what}: bond of step {k}");
        assert_eq!(x.n_broken, y.n_broken, "{what}: step {k}");
        assert_eq!(x.iterations, y.iterations, "{what}: step {k}");
        for (p, q) in [
            (x.force, y.force),
            (x.displacement, y.displacement),
            (x.load_factor, y.load_factor),
            (x.rel_residual, y.rel_residual),
        ] {
            assert_eq!(p.to_bits(), q.to_bits(), "{what}: step {k}: {p} vs {q}");
        }
    }
    assert_eq!(a.1, b.1, "{what}: final state");
}

fn ensemble_cli(seeds: &str, jobs: usize, out: &Path) -> std::process::Output {
    crack()
        .args([
            "ensemble",
            "--problem",
            "p0",
            "--cells",
            "12,12",
            "--solver",
            "direct",
        ])
        .args(["--max-steps", &MAX_STEPS.to_string(), "--seeds", seeds])
        .args(["--jobs", &jobs.to_string(), "--json", "--out"])
        .arg(out)
        .output()
        .unwrap()
}

/// Peak force and its displacement, recomputed: the first step of the largest force.
fn peak(steps: &[StepRecord]) -> (f64, f64) {
    let mut best = (0.0, 0.0);
    for s in steps {
        if s.force > best.0 {
            best = (s.force, s.displacement);
        }
    }
    best
}

#[test]
fn every_seed_equals_its_single_run_for_any_job_count() {
    let seeds = [1u64, 2, 3];
    let reference: Vec<_> = seeds
        .iter()
        .map(|&s| single_run(s, &tmp(&format!("single-{s}.h5"))))
        .collect();
    // Different seeds give different lattices: the test can tell seeds apart.
    assert_ne!(reference[0].0[0].force, reference[1].0[0].force);
    for jobs in [1, 2] {
        let dir = tmp(&format!("jobs-{jobs}"));
        let out = ensemble_cli("1..=3", jobs, &dir);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "jobs {jobs}: {stderr}");
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let file: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("ensemble.json")).unwrap())
                .unwrap();
        assert_eq!(json["rows"], file["rows"], "stdout and ensemble.json");
        let table = read_table(&dir.join(ENSEMBLE_FILE)).unwrap();
        assert_eq!(table.rows.len(), 3);
        assert!(table.failed.is_empty());
        for (k, &seed) in seeds.iter().enumerate() {
            let path = dir.join(format!("seed-000{seed}.h5"));
            let (meta, mesh, steps, last) = read_results(&path).unwrap();
            let single = read_results(&tmp_file(&format!("single-{seed}.h5"))).unwrap();
            let what = format!("jobs {jobs}, seed {seed}");
            assert_eq!(meta.seed, seed);
            assert_eq!(
                (&meta, &mesh),
                (&single.0, &single.1),
                "{what}: metadata, mesh"
            );
            assert_same_run(&(steps, last), &reference[k], &what);
            // The row holds the values recomputed from the reference run.
            let (steps, last) = &reference[k];
            let row = &table.rows[k];
            let (force, displacement) = peak(steps);
            assert_eq!(row.seed, seed);
            assert_eq!(row.action, SeedAction::Run);
            assert_eq!(row.peak_force.to_bits(), force.to_bits(), "{what}");
            assert_eq!(row.peak_displacement.to_bits(), displacement.to_bits());
            assert_eq!(row.steps, steps.len() as u64);
            let broken = last.broken.iter().filter(|&&b| b == 1).count() as u64;
            assert_eq!(row.broken_bonds, broken, "{what}");
            assert_eq!(row.status, last.status);
            assert!(row.wall_s > 0.0);
            let j = &json["rows"][k];
            assert_eq!(j["seed"], seed);
            assert_eq!(j["peak_force"].as_f64().unwrap().to_bits(), force.to_bits());
        }
        // The statistics of the rows, computed here.
        let peaks: Vec<f64> = reference.iter().map(|r| peak(&r.0).0).collect();
        let mean = (peaks[0] + peaks[1] + peaks[2]) / 3.0;
        let var = peaks.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / 2.0;
        let stats = &json["peak_force"];
        let close = |key: &str, want: f64| {
            let got = stats[key].as_f64().unwrap();
            assert!(
                (got - want).abs() <= 4.0 * f64::EPSILON * want.abs(),
                "{key}: {got} vs {want} (4 ulp)"
            );
        };
        close("mean", mean);
        close("std", var.sqrt());
        close("min", peaks.iter().copied().fold(f64::INFINITY, f64::min));
        close("max", peaks.iter().copied().fold(0.0, f64::max));
        assert_eq!(stats["n"], 3);
    }
}

fn mtime(path: &Path) -> std::time::SystemTime {
    std::fs::metadata(path).unwrap().modified().unwrap()
}

/// Rewrites `path` as a run killed after its checkpoint at `keep` steps: the same
/// metadata and mesh, the first steps, status `running`.
fn interrupt(path: &Path, keep: usize) {
    let (meta, mesh, steps, last) = read_results(path).unwrap();
    assert!(steps.len() > keep);
    let mut writer = ResultWriter::create(path, &meta, &mesh, 20).unwrap();
    let mut broken = vec![0u8; mesh.bonds.len()];
    for s in &steps[..keep] {
        broken[s.broken_bond as usize] = 1;
        writer.push(s.clone(), FinalState::default).unwrap();
    }
    let state = FinalState {
        displacement: vec![0.0; last.displacement.len()],
        broken,
        status: "running".into(),
        fragments: Vec::new(),
    };
    writer.checkpoint(&state).unwrap();
}

#[test]
fn finished_seeds_are_skipped_and_interrupted_ones_resumed() {
    let dir = tmp("restart");
    let options = EnsembleOptions {
        seeds: "1..4".parse().unwrap(),
        jobs: 2,
        dir: dir.clone(),
        run: RunOptions::new("direct".parse().unwrap(), PathBuf::new()),
    };
    let config = small_p0();
    let first = crack_driver::ensemble::run(&config, &options).unwrap();
    assert!(first.failed.is_empty());
    let files: Vec<PathBuf> = (1..=3).map(|s| dir.join(seed_file_name(s))).collect();
    let clean: Vec<_> = files
        .iter()
        .map(|f| {
            let (_, _, s, l) = read_results(f).unwrap();
            (s, l)
        })
        .collect();
    let kept = mtime(&files[0]);
    std::fs::remove_file(&files[1]).unwrap();
    interrupt(&files[2], 7);
    let (_, _, partial, last) = read_results(&files[2]).unwrap();
    assert_eq!((partial.len(), last.status.as_str()), (7, "running"));

    let again = crack_driver::ensemble::run(&config, &options).unwrap();
    assert!(again.failed.is_empty(), "{:?}", again.failed);
    let actions: Vec<SeedAction> = again.rows.iter().map(|r| r.action).collect();
    assert_eq!(
        actions,
        [SeedAction::Skipped, SeedAction::Run, SeedAction::Resumed]
    );
    assert_eq!(mtime(&files[0]), kept, "the finished seed was rewritten");
    for (k, f) in files.iter().enumerate() {
        let (_, _, s, l) = read_results(f).unwrap();
        assert_same_run(&(s, l), &clean[k], &format!("seed {}", k + 1));
    }
    // The skipped seed keeps the wall time of the first run.
    assert_eq!(again.rows[0].wall_s, first.rows[0].wall_s);
    // The table after the restart holds the clean run's values.
    for (a, b) in again.rows.iter().zip(&first.rows) {
        assert_eq!(a.peak_force.to_bits(), b.peak_force.to_bits());
        assert_eq!((a.steps, a.broken_bonds), (b.steps, b.broken_bonds));
    }
    assert_eq!(again.peak_force, first.peak_force);
    let table = read_table(&dir.join(ENSEMBLE_FILE)).unwrap();
    assert_eq!(table.rows, again.rows);
}

#[test]
fn a_failing_seed_is_named_and_the_others_are_kept() {
    let dir = tmp("failing");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(seed_file_name(2)), b"not an HDF5 file").unwrap();
    let out = ensemble_cli("1..=3", 2, &dir);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("1 of 3 seeds failed"), "{err}");
    assert!(err.contains("seed 2: cannot resume"), "{err}");
    assert!(err.contains("seed-0002.h5"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let table = read_table(&dir.join(ENSEMBLE_FILE)).unwrap();
    let seeds: Vec<u64> = table.rows.iter().map(|r| r.seed).collect();
    assert_eq!(seeds, [1, 3]);
    assert_eq!(table.failed.len(), 1);
    assert_eq!(table.failed[0].seed, 2);
    for s in [1, 3] {
        assert!(read_results(&dir.join(seed_file_name(s))).is_ok());
    }
}

#[test]
fn bad_input_is_rejected_by_name() {
    let file = tmp("a-file");
    std::fs::write(&file, b"x").unwrap();
    let under_file = file.join("sub");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["--seeds".into(), "5..2".into()],
            "the first seed 5 is greater than the last 2",
        ),
        (
            vec!["--seeds".into(), "5..=2".into()],
            "the first seed 5 is greater than the last 2",
        ),
        (
            vec!["--seeds".into(), "x".into()],
            "--seeds `x`: expected A..=B",
        ),
        (vec!["--seeds".into(), "1..x".into()], "--seeds `1..x`"),
        (
            vec!["--seeds".into(), "3..3".into()],
            "--seeds `3..3` is empty",
        ),
        (
            vec![
                "--seeds".into(),
                "1..=2".into(),
                "--jobs".into(),
                "0".into(),
            ],
            "--jobs must be at least 1",
        ),
        (
            vec![
                "--seeds".into(),
                "1..=2".into(),
                "--seed".into(),
                "4".into(),
            ],
            "--seed is set for each run by --seeds",
        ),
    ];
    let ok_dir = tmp("never-run");
    for (args, needle) in cases {
        let out = crack()
            .args(["ensemble", "--cells", "8,8", "--out"])
            .arg(&ok_dir)
            .args(&args)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    for (out_dir, needle) in [
        (&file, "exists and is not a directory"),
        (&under_file, "cannot create the ensemble directory"),
    ] {
        let out = crack()
            .args(["ensemble", "--cells", "8,8", "--seeds", "1..=2", "--out"])
            .arg(out_dir)
            .output()
            .unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{err}");
        assert!(err.contains(&*out_dir.to_string_lossy()), "{err}");
    }
    // No seed ran for a rejected command.
    assert!(!ok_dir.join(seed_file_name(1)).exists());
}

#[test]
fn plot_draws_the_band_and_the_weibull_plot() {
    let dir = tmp("plotted");
    let options = EnsembleOptions {
        seeds: "1..=3".parse().unwrap(),
        jobs: 1,
        dir: dir.clone(),
        run: RunOptions::new("direct".parse().unwrap(), PathBuf::new()),
    };
    let mut config = small_p0();
    config.loading.max_steps = 25;
    crack_driver::ensemble::run(&config, &options).unwrap();
    let figures = tmp("figures");
    let out = crack()
        .args(["plot", "--ensemble"])
        .arg(&dir)
        .arg("--out")
        .arg(&figures)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in ["ensemble_force_displacement.png", "ensemble_weibull.png"] {
        let bytes = std::fs::read(figures.join(name)).unwrap();
        assert!(bytes.len() > 1000, "{name}: {} bytes", bytes.len());
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{name}");
    }
    // A result file of one run is not an ensemble table.
    let out = crack()
        .args(["plot", "--ensemble"])
        .arg(dir.join(seed_file_name(1)))
        .arg("--out")
        .arg(&figures)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("kind"), "{err}");
}

#[test]
fn the_seed_also_sets_the_strength_factors_without_their_own_seed() {
    use crack_driver::config::StrengthDisorder;
    let mut config = small_p0();
    config.loading.max_steps = 10;
    config.material.strength_disorder = Some(StrengthDisorder {
        law: beam_fem::StrengthLaw::Weibull { modulus: 6.0 },
        seed: None,
    });
    let dir = tmp("disorder");
    let options = EnsembleOptions {
        seeds: "4..=5".parse().unwrap(),
        jobs: 2,
        dir: dir.clone(),
        run: RunOptions::new("direct".parse().unwrap(), PathBuf::new()),
    };
    crack_driver::ensemble::run(&config, &options).unwrap();
    let mut factors = Vec::new();
    for seed in [4, 5] {
        let mut single = config.clone();
        single.problem.seed = seed;
        let out = tmp_file(&format!("disorder-single-{seed}.h5"));
        run(
            &single,
            &RunOptions::new("direct".parse().unwrap(), out.clone()),
        )
        .unwrap();
        let (_, mesh, steps, _) = read_results(&dir.join(seed_file_name(seed))).unwrap();
        let (_, reference, ref_steps, _) = read_results(&out).unwrap();
        assert!(!mesh.strength_factor.is_empty());
        assert_eq!(mesh, reference, "seed {seed}");
        let bonds = |s: &[StepRecord]| s.iter().map(|r| r.broken_bond).collect::<Vec<_>>();
        assert_eq!(bonds(&steps), bonds(&ref_steps), "seed {seed}");
        factors.push(mesh.strength_factor);
    }
    assert_ne!(factors[0], factors[1], "the factors follow the seed");
}

#[test]
fn an_ensemble_killed_part_way_continues_to_the_same_results() {
    let steps = 150;
    let dir = tmp("killed");
    let ensemble = || {
        let mut c = crack();
        c.args([
            "ensemble",
            "--problem",
            "p0",
            "--cells",
            "20,20",
            "--solver",
            "pcg",
        ])
        .args([
            "--checkpoint-every",
            "3",
            "--quiet",
            "--seeds",
            "1..=2",
            "--jobs",
            "2",
        ])
        .args(["--max-steps", &steps.to_string(), "--out"])
        .arg(&dir);
        c
    };
    let mut child = ensemble().spawn().unwrap();
    let start = std::time::Instant::now();
    let first = dir.join(seed_file_name(1));
    loop {
        std::thread::sleep(std::time::Duration::from_millis(10));
        if let Ok((_, _, s, _)) = read_results(&first)
            && s.len() >= 6
        {
            break;
        }
        assert!(start.elapsed().as_secs() < 120, "no checkpoint appeared");
    }
    child.kill().unwrap();
    assert!(!child.wait().unwrap().success());
    assert!(
        !dir.join(ENSEMBLE_FILE).exists(),
        "the table is written at the end"
    );
    let (_, _, partial, last) = read_results(&first).unwrap();
    assert_eq!(last.status, "running", "seed 1 finished before the kill");
    assert!(partial.len() < steps);
    let out = ensemble().output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let table = read_table(&dir.join(ENSEMBLE_FILE)).unwrap();
    assert_eq!(table.rows.len(), 2);
    assert_eq!(table.rows[0].action, SeedAction::Resumed);
    for seed in [1u64, 2] {
        let mut config = RunConfig::builtin("p0").unwrap();
        config.scale_cells(&[20, 20]).unwrap();
        config.loading.max_steps = steps;
        config.problem.seed = seed;
        let single = tmp_file(&format!("killed-single-{seed}.h5"));
        run(
            &config,
            &RunOptions::new("pcg".parse().unwrap(), single.clone()),
        )
        .unwrap();
        let (_, _, want, last) = read_results(&single).unwrap();
        let (_, _, got, got_last) = read_results(&dir.join(seed_file_name(seed))).unwrap();
        assert_eq!(got.len(), want.len(), "seed {seed}");
        for (k, (a, b)) in got.iter().zip(&want).enumerate() {
            assert_eq!(a.broken_bond, b.broken_bond, "seed {seed}, step {k}");
            assert_eq!(
                a.force.to_bits(),
                b.force.to_bits(),
                "seed {seed}, step {k}"
            );
        }
        assert_eq!(got_last.broken, last.broken);
        let row = &table.rows[(seed - 1) as usize];
        assert_eq!(row.peak_force.to_bits(), peak(&want).0.to_bits());
    }
}
