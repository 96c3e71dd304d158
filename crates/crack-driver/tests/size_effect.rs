//! `crack size-effect` against independent truth: each seed's nominal strength is the
//! peak force of a single `crack run` of the resized specimen divided by `b D`, the fit
//! is Bažant's regression recomputed from those strengths, the report and the figure are
//! written, a study run again skips its finished seeds, and bad input is rejected by name
//! before any run.

use std::path::{Path, PathBuf};
use std::process::Command;

use crack_driver::results::read_results;
use crack_driver::size_effect::{REPORT_FILE, SUMMARY_FILE, bazant_fit, depth_dir, read_summary};

const CONFIG: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../data/configs/size-effect-beam.toml"
);

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crack-size-effect-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    let _ = std::fs::remove_dir_all(&path);
    path
}

fn size_effect(out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_crack"))
        .args([
            "size-effect",
            "--config",
            CONFIG,
            "--solver",
            "direct-update",
        ])
        .args([
            "--depths", "12,16", "--seeds", "1..=2", "--jobs", "2", "--quiet",
        ])
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// The peak force of seed `seed` at depth `depth` run alone, as `crack run --cells
/// 4D,D --seed S` makes it.
fn single_peak(depth: u32, seed: u64, out: &Path) -> f64 {
    let o = Command::new(env!("CARGO_BIN_EXE_crack"))
        .args([
            "run",
            "--config",
            CONFIG,
            "--solver",
            "direct-update",
            "--quiet",
        ])
        .args(["--cells", &format!("{},{depth}", 4 * depth)])
        .args(["--seed", &seed.to_string()])
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, _, steps, _) = read_results(out).unwrap();
    steps.iter().map(|s| s.force).fold(f64::MIN, f64::max)
}

#[test]
fn strengths_are_single_runs_over_b_d_and_the_fit_is_their_regression() {
    let out = tmp("study");
    let o = size_effect(&out, &[]);
    // Two tiny depths need not show a size effect: the fit may be absent, nothing else.
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success() || stderr.contains("no size effect that Bažant's law fits"),
        "{stderr}"
    );
    let summary = read_summary(&out).unwrap();
    assert_eq!(summary.rows.len(), 2);
    let mut points = Vec::new();
    for (row, depth) in summary.rows.iter().zip([12u32, 16]) {
        assert_eq!(row.depth, f64::from(depth));
        assert_eq!(row.cells, vec![4 * depth, depth]);
        assert_eq!(row.seeds, vec![1, 2]);
        assert!(row.failed.is_empty());
        for (&seed, &sigma) in row.seeds.iter().zip(&row.nominal_strength) {
            let alone = tmp(&format!("alone-{depth}-{seed}.h5"));
            let peak = single_peak(depth, seed, &alone);
            // b = thickness 1, D = depth · h (h = 1).
            assert_eq!(sigma, peak / f64::from(depth), "depth {depth} seed {seed}");
            points.push((row.depth, sigma));
            assert!(out.join(depth_dir(depth)).join("ensemble.h5").is_file());
        }
    }
    assert_eq!(summary.fit, bazant_fit(&points));
    let md = std::fs::read_to_string(out.join(REPORT_FILE)).unwrap();
    assert!(md.contains("| 16 | 64×16 | 2 |"), "{md}");
    let png = std::fs::read(out.join("size_effect.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // Run again: every seed is finished, so nothing runs and the summary is the same.
    let before = std::fs::read_to_string(out.join(SUMMARY_FILE)).unwrap();
    size_effect(&out, &[]);
    let again = read_summary(&out).unwrap();
    assert_eq!(again.rows.len(), 2);
    for (a, b) in again.rows.iter().zip(&summary.rows) {
        assert_eq!(a.nominal_strength, b.nominal_strength);
    }
    assert!(before.contains("nominal_strength"));
}

#[test]
fn bad_input_is_rejected_by_name_before_any_run() {
    let cases: [(&[&str], &str); 2] = [
        (
            &["--cells", "8,2"],
            "--seed and --cells are set for each run",
        ),
        (&["--seed", "3"], "--seed and --cells are set for each run"),
    ];
    for (extra, expected) in cases {
        let out = tmp("bad");
        let o = size_effect(&out, extra);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && stderr.contains(expected), "{stderr}");
        assert!(!out.join(SUMMARY_FILE).exists());
    }
    let out = tmp("bad-depths");
    let o = Command::new(env!("CARGO_BIN_EXE_crack"))
        .args([
            "size-effect",
            "--config",
            CONFIG,
            "--depths",
            "8,8",
            "--seeds",
            "1",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && stderr.contains("expected distinct depths"),
        "{stderr}"
    );
    assert!(!out.exists() || std::fs::read_dir(&out).unwrap().next().is_none());
}
