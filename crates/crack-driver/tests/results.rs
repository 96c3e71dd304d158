//! Tests of the HDF5 result files (`crack_driver::results`): bit-for-bit round trips, the
//! documented layout and attribute types, refusal of unwritable paths before any write,
//! clear errors on foreign or corrupt files, and crash safety under `SIGKILL`.
//!
//! The crash test re-runs this test binary as a child process that writes a result file in a
//! loop (the `child_writer` test, active only when `CRACK_RESULTS_CHILD` is set), kills it
//! at random times, and checks that the file is readable and holds a prefix of the step
//! sequence. All data are synthetic and deterministic, so the file resumed after the kills
//! must equal a file written without interruption.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crack_driver::results::{
    FinalState, MeshData, ResultWriter, ResultsError, RunMeta, StepRecord, read_results, tmp_path,
};

/// A fresh, empty directory for one test under Cargo's per-target scratch directory.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("results-tests")
        .join(name);
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// SplitMix64: a deterministic stream of well-mixed bits for synthetic data.
fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D1_049B_B133_111B);
    x ^ (x >> 31)
}

/// A value in [0, 1) derived from `key`, with all 52 mantissa bits in use.
fn unit(key: u64) -> f64 {
    (mix(key) >> 11) as f64 / (1u64 << 53) as f64
}

fn meta(dim: u32) -> RunMeta {
    RunMeta {
        problem: "PA tension".into(),
        solver: "recycled-cg".into(),
        seed: u64::MAX - 7,
        xi: 0.1 + 0.2,
        delta: -1e-300,
        version: "0.1.0 (test)".into(),
        dim,
        config_toml: "[problem]\nname = \"PA\" # ξ, δ: Ünïcödé\n\n[solver]\ntol = 1e-10\n".into(),
        algorithm: "elastic-prediction".into(),
        extra: vec![
            ("strategy".into(), "girksm".into()),
            (
                "strategy_reason".into(),
                "auto: 12 000 bonds > 10 000".into(),
            ),
            (
                "a_note".into(),
                "listed after strategy_reason: creation order".into(),
            ),
        ],
    }
}

fn vec3(key: u64, dim: u32) -> [f64; 3] {
    let mut v = [unit(key), unit(key + 1) - 0.5, unit(key + 2) * 1e-3];
    if dim == 2 {
        v[2] = 0.0;
    }
    v
}

fn mesh(dim: u32, particles: usize, bonds: usize) -> MeshData {
    let p = particles as u64;
    MeshData {
        nuclei: (0..p).map(|i| vec3(10 * i, dim)).collect(),
        cell_measure: (0..p).map(|i| unit(7 + 3 * i) * 1e-2).collect(),
        bonds: (0..bonds as u64)
            .map(|k| [(mix(k) % p) as u32, (mix(k + 99) % p) as u32])
            .collect(),
        facet_measure: (0..bonds as u64).map(|k| unit(5 * k + 1)).collect(),
        facet_centroid: (0..bonds as u64)
            .map(|k| vec3(1_000_000 + 10 * k, dim))
            .collect(),
        facet_normal: (0..bonds as u64)
            .map(|k| vec3(2_000_000 + 10 * k, dim))
            .collect(),
        strength_factor: Vec::new(),
    }
}

/// The `i`-th step of the synthetic run.
fn step(i: usize, bonds: usize) -> StepRecord {
    let k = i as u64;
    StepRecord {
        broken_bond: (mix(k) % bonds as u64) as u32,
        load_factor: 1.0 + unit(k),
        force: -unit(k + 1) * 1e6,
        displacement: unit(k + 2) * 1e-4,
        iterations: (mix(k + 3) % 500) as u32,
        solve_time: unit(k + 4) * 0.1,
        rel_residual: unit(k + 5) * 1e-10,
        n_broken: 1 + (mix(k + 6) % 3) as u32,
        update_time: unit(k + 7) * 0.01,
        criterion_time: unit(k + 8) * 0.02,
        step_time: unit(k + 9) * 0.2,
    }
}

/// The state of the synthetic run after `n` steps.
fn state(n: usize, mesh: &MeshData, dofs: usize) -> FinalState {
    let bonds = mesh.bonds.len();
    let mut broken = vec![0u8; bonds];
    for i in 0..n {
        broken[step(i, bonds).broken_bond as usize] = 1;
    }
    FinalState {
        displacement: (0..mesh.nuclei.len() * dofs)
            .map(|j| unit((n as u64) << 32 | j as u64) - 0.5)
            .collect(),
        broken,
        status: "running".into(),
        fragments: (0..n as u32)
            .filter(|s| s % 7 == 6)
            .map(|s| (s, s * 3 + 1))
            .collect(),
    }
}

fn steps(n: usize, bonds: usize) -> Vec<StepRecord> {
    (0..n).map(|i| step(i, bonds)).collect()
}

/// Every floating-point value and integer of a result, as bits, so that comparisons are bit
/// for bit (NaN payloads and the sign of zero included).
fn fingerprint(
    meta: &RunMeta,
    mesh: &MeshData,
    steps: &[StepRecord],
    state: &FinalState,
) -> (String, Vec<u64>) {
    let mut b: Vec<u64> = vec![
        meta.seed,
        meta.xi.to_bits(),
        meta.delta.to_bits(),
        meta.dim.into(),
    ];
    let v3 = |v: &[[f64; 3]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
    let f = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    b.extend(v3(&mesh.nuclei));
    b.extend(f(&mesh.cell_measure));
    b.extend(mesh.bonds.iter().flatten().map(|&x| u64::from(x)));
    b.extend(f(&mesh.facet_measure));
    b.extend(v3(&mesh.facet_centroid));
    b.extend(v3(&mesh.facet_normal));
    b.push(mesh.strength_factor.len() as u64);
    b.extend(f(&mesh.strength_factor));
    for s in steps {
        b.extend([
            s.broken_bond.into(),
            s.load_factor.to_bits(),
            s.force.to_bits(),
            s.displacement.to_bits(),
            s.iterations.into(),
            s.solve_time.to_bits(),
            s.rel_residual.to_bits(),
            s.n_broken.into(),
        ]);
    }
    b.extend(f(&state.displacement));
    b.extend(state.broken.iter().map(|&x| u64::from(x)));
    b.extend(
        state
            .fragments
            .iter()
            .flat_map(|&(a, c)| [u64::from(a), u64::from(c)]),
    );
    let text = format!(
        "{:?} {:?} {:?} {:?} {:?} {:?} {} {} {}",
        meta.problem,
        meta.solver,
        meta.version,
        meta.config_toml,
        meta.algorithm,
        meta.extra,
        state.status,
        steps.len(),
        state.displacement.len()
    );
    (text, b)
}

/// Asserts that two fingerprints are equal, reporting the first difference only (a full
/// `assert_eq!` would print megabytes).
#[track_caller]
fn assert_same(a: &(String, Vec<u64>), b: &(String, Vec<u64>), what: &str) {
    assert_eq!(a.0, b.0, "{what}: strings differ");
    assert_eq!(a.1.len(), b.1.len(), "{what}: numbers of values differ");
    if let Some(i) = (0..a.1.len()).find(|&i| a.1[i] != b.1[i]) {
        panic!("{what}: value {i} differs: {:#x} != {:#x}", a.1[i], b.1[i]);
    }
}

fn read_fingerprint(path: &Path) -> (String, Vec<u64>) {
    let (m, g, s, f) = read_results(path).unwrap();
    fingerprint(&m, &g, &s, &f)
}

/// Writes the synthetic run of `n` steps without interruption.
fn write_uninterrupted(path: &Path, dim: u32, mesh: &MeshData, every: usize, n: usize) {
    let dofs = if dim == 2 { 3 } else { 6 };
    let bonds = mesh.bonds.len();
    let mut w = ResultWriter::create(path, &meta(dim), mesh, every).unwrap();
    for i in 0..n {
        w.push(step(i, bonds), || state(i + 1, mesh, dofs)).unwrap();
    }
    w.finish(&FinalState {
        status: "max-steps".into(),
        ..state(n, mesh, dofs)
    })
    .unwrap();
}

#[test]
fn round_trip_is_bit_for_bit() {
    let dir = scratch("round_trip");
    for dim in [2, 3] {
        let path = dir.join(format!("run{dim}d.h5"));
        let mut g = mesh(dim, 40, 90);
        // Values that a lossy or converting write would alter.
        g.cell_measure[0] = f64::from_bits(0x7FF8_0000_DEAD_BEEF); // NaN with a payload
        g.cell_measure[1] = -0.0;
        g.cell_measure[2] = f64::MIN_POSITIVE / 3.0; // subnormal
        g.facet_measure[0] = f64::INFINITY;
        g.facet_measure[1] = f64::MAX;
        // Strength factors in 3D only: the dataset is optional.
        if dim == 3 {
            g.strength_factor = (0..90).map(|k| 0.5 + unit(3 * k + 11)).collect();
            g.strength_factor[7] = f64::MIN_POSITIVE / 5.0;
        }
        let m = meta(dim);
        let dofs = if dim == 2 { 3 } else { 6 };
        let mut st = steps(23, 90);
        st[4].rel_residual = f64::NAN;
        st[5].broken_bond = u32::MAX;
        st[6].iterations = u32::MAX;
        let mut w = ResultWriter::create(&path, &m, &g, 5).unwrap();
        for (i, s) in st.iter().enumerate() {
            w.push(s.clone(), || state(i + 1, &g, dofs)).unwrap();
        }
        let last = FinalState {
            status: "failed: ünïcödé reason".into(),
            ..state(23, &g, dofs)
        };
        w.finish(&last).unwrap();
        assert!(
            !tmp_path(&path).exists(),
            "the temporary file must be gone after a checkpoint"
        );

        let (m2, g2, st2, last2) = read_results(&path).unwrap();
        let (a, b) = (
            fingerprint(&m2, &g2, &st2, &last2),
            fingerprint(&m, &g, &st, &last),
        );
        assert_same(&a, &b, "read back");
    }
}

#[test]
fn empty_run_round_trips() {
    // A file killed before its first checkpoint: no step, zero displacement, no fragment.
    let dir = scratch("empty_run");
    let path = dir.join("run.h5");
    let g = mesh(2, 5, 4);
    ResultWriter::create(&path, &meta(2), &g, 10).unwrap();
    let (m, g2, st, f) = read_results(&path).unwrap();
    assert_eq!(m, meta(2));
    assert_eq!(g2, g);
    assert!(st.is_empty());
    assert_eq!(
        f,
        FinalState {
            displacement: vec![0.0; 5 * 3],
            broken: vec![0; 4],
            status: "running".into(),
            fragments: vec![],
        }
    );

    // And a mesh without particles or bonds at all.
    let path = dir.join("nothing.h5");
    ResultWriter::create(&path, &meta(3), &MeshData::default(), 1).unwrap();
    let (_, g2, st, f) = read_results(&path).unwrap();
    assert_eq!(g2, MeshData::default());
    assert!(st.is_empty() && f.displacement.is_empty() && f.broken.is_empty());
}

#[test]
fn layout_and_attributes_are_as_documented() {
    use hdf5::types::{IntSize, TypeDescriptor as T};
    let dir = scratch("layout");
    let path = dir.join("run.h5");
    let g = mesh(3, 12, 30);
    write_uninterrupted(&path, 3, &g, 4, 9);

    let file = hdf5::File::open(&path).unwrap();
    let (p, b, s, k) = (12, 30, 9, 1);
    let u32_ = T::Unsigned(IntSize::U4);
    let f64_ = T::Float(hdf5::types::FloatSize::U8);
    let expected: Vec<(&str, T, Vec<usize>)> = vec![
        ("mesh/nuclei", f64_.clone(), vec![p, 3]),
        ("mesh/cell_measure", f64_.clone(), vec![p]),
        ("mesh/bonds", u32_.clone(), vec![b, 2]),
        ("mesh/facet_measure", f64_.clone(), vec![b]),
        ("mesh/facet_centroid", f64_.clone(), vec![b, 3]),
        ("mesh/facet_normal", f64_.clone(), vec![b, 3]),
        ("steps/broken_bond", u32_.clone(), vec![s]),
        ("steps/load_factor", f64_.clone(), vec![s]),
        ("steps/force", f64_.clone(), vec![s]),
        ("steps/displacement", f64_.clone(), vec![s]),
        ("steps/iterations", u32_.clone(), vec![s]),
        ("steps/solve_time", f64_.clone(), vec![s]),
        ("steps/rel_residual", f64_.clone(), vec![s]),
        ("steps/n_broken", u32_.clone(), vec![s]),
        ("final/displacement", f64_.clone(), vec![p, 6]),
        ("final/broken", T::Unsigned(IntSize::U1), vec![b]),
        ("final/fragments", u32_.clone(), vec![k, 2]),
    ];
    // Written for a run with strength disorder only.
    assert!(!file.link_exists("mesh/strength_factor"));
    for (name, dtype, shape) in expected {
        let ds = file.dataset(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(
            ds.dtype().unwrap().to_descriptor().unwrap(),
            dtype,
            "{name}"
        );
        assert_eq!(ds.shape(), shape, "{name}");
    }
    // A spot check of the row-major layout against the input.
    let nuclei = file
        .dataset("mesh/nuclei")
        .unwrap()
        .read_raw::<f64>()
        .unwrap();
    assert_eq!(nuclei[3 * 5 + 1].to_bits(), g.nuclei[5][1].to_bits());
    let bonds = file
        .dataset("mesh/bonds")
        .unwrap()
        .read_raw::<u32>()
        .unwrap();
    assert_eq!([bonds[2 * 7], bonds[2 * 7 + 1]], g.bonds[7]);

    let m = meta(3);
    let strings = [
        ("problem", m.problem.as_str()),
        ("solver", &m.solver),
        ("version", &m.version),
        ("algorithm", &m.algorithm),
        ("status", "max-steps"),
        ("config", &m.config_toml),
        ("strategy", "girksm"),
    ];
    for (name, value) in strings {
        let a = file
            .attr(name)
            .unwrap_or_else(|e| panic!("attribute {name}: {e}"));
        // Variable-length UTF-8 is what h5py returns as `str`.
        assert_eq!(
            a.dtype().unwrap().to_descriptor().unwrap(),
            T::VarLenUnicode,
            "{name}"
        );
        assert_eq!(
            a.read_scalar::<hdf5::types::VarLenUnicode>()
                .unwrap()
                .as_str(),
            value
        );
    }
    let scalar = |name: &str| {
        file.attr(name)
            .unwrap()
            .dtype()
            .unwrap()
            .to_descriptor()
            .unwrap()
    };
    assert_eq!(scalar("seed"), T::Unsigned(IntSize::U8));
    assert_eq!(scalar("checkpoint_every"), T::Unsigned(IntSize::U8));
    assert_eq!(scalar("xi"), f64_);
    assert_eq!(scalar("delta"), f64_);
    assert_eq!(scalar("dim"), u32_);
    assert_eq!(scalar("format_version"), u32_);
    assert_eq!(
        file.attr("seed").unwrap().read_scalar::<u64>().unwrap(),
        m.seed
    );
    assert_eq!(
        file.attr("checkpoint_every")
            .unwrap()
            .read_scalar::<u64>()
            .unwrap(),
        4
    );

    // h5py lists attributes in creation order, which is the order of `extra`.
    let names = file
        .attr_names_by(
            hdf5::IndexType::CreationOrder,
            hdf5::IterationOrder::Increasing,
        )
        .unwrap();
    let extra: Vec<&str> = names.iter().map(String::as_str).skip(12).collect();
    assert_eq!(extra, ["strategy", "strategy_reason", "a_note"]);
}

#[test]
fn identical_runs_give_identical_bytes() {
    // No timestamps are stored, so a file is a function of its contents alone.
    let dir = scratch("identical_bytes");
    let g = mesh(2, 30, 70);
    write_uninterrupted(&dir.join("a.h5"), 2, &g, 3, 11);
    std::thread::sleep(Duration::from_millis(1100));
    write_uninterrupted(&dir.join("b.h5"), 2, &g, 3, 11);
    assert!(fs::read(dir.join("a.h5")).unwrap() == fs::read(dir.join("b.h5")).unwrap());
}

fn assert_not_writable(err: ResultsError, path: &Path) {
    let msg = err.to_string();
    assert!(
        matches!(err, ResultsError::NotWritable { .. }),
        "wrong error: {msg}"
    );
    assert!(
        msg.contains(&path.display().to_string()),
        "error does not name the path: {msg}"
    );
}

#[test]
fn unwritable_paths_fail_before_writing() {
    let dir = scratch("unwritable");
    let g = mesh(2, 4, 3);

    let missing = dir.join("no-such-dir").join("run.h5");
    let err = ResultWriter::create(&missing, &meta(2), &g, 1).unwrap_err();
    assert_not_writable(err, &missing);
    assert!(!dir.join("no-such-dir").exists());

    let is_dir = dir.join("a-directory");
    fs::create_dir(&is_dir).unwrap();
    let err = ResultWriter::create(&is_dir, &meta(2), &g, 1).unwrap_err();
    assert_not_writable(err, &is_dir);
    assert_eq!(fs::read_dir(&is_dir).unwrap().count(), 0);
    assert_eq!(
        fs::read_dir(&dir).unwrap().count(),
        1,
        "nothing but the directory itself"
    );

    let under_file = dir.join("a-file");
    fs::write(&under_file, "x").unwrap();
    let path = under_file.join("run.h5");
    assert_not_writable(
        ResultWriter::create(&path, &meta(2), &g, 1).unwrap_err(),
        &path,
    );

    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let ro = dir.join("read-only");
        fs::create_dir(&ro).unwrap();
        fs::set_permissions(&ro, fs::Permissions::from_mode(0o555)).unwrap();
        // Root (and CAP_DAC_OVERRIDE) ignores permissions: then the case cannot be tested.
        let privileged = fs::write(ro.join("probe"), "x").is_ok();
        if privileged {
            eprintln!(
                "unwritable_paths_fail_before_writing: privileged user, read-only case skipped"
            );
        } else {
            let path = ro.join("run.h5");
            assert_not_writable(
                ResultWriter::create(&path, &meta(2), &g, 1).unwrap_err(),
                &path,
            );
            assert_eq!(fs::read_dir(&ro).unwrap().count(), 0);
        }
        fs::set_permissions(&ro, fs::Permissions::from_mode(0o755)).unwrap();
    }
}

#[test]
fn invalid_metadata_is_refused_before_writing() {
    let dir = scratch("invalid_meta");
    let path = dir.join("run.h5");
    let g = mesh(2, 4, 3);
    let bad = [
        vec![("status".to_owned(), "x".to_owned())],
        vec![
            ("k".to_owned(), "a".to_owned()),
            ("k".to_owned(), "b".to_owned()),
        ],
        vec![("k".to_owned(), "nul\0".to_owned())],
    ];
    for extra in bad {
        let m = RunMeta { extra, ..meta(2) };
        let err = ResultWriter::create(&path, &m, &g, 1).unwrap_err();
        assert!(matches!(err, ResultsError::InvalidMeta(_)), "{err}");
        assert!(!path.exists());
    }
}

#[test]
fn foreign_and_corrupt_files_give_clear_errors() {
    let dir = scratch("corrupt");
    let name = |p: &Path, e: &ResultsError| {
        assert!(
            e.to_string().contains(&p.display().to_string()),
            "path missing in: {e}"
        );
    };

    let missing = dir.join("missing.h5");
    let e = ResultWriter::resume(&missing).unwrap_err();
    assert!(matches!(e, ResultsError::NotFound { .. }), "{e}");
    name(&missing, &e);

    let text = dir.join("text.h5");
    fs::write(&text, "this is not HDF5\n".repeat(100)).unwrap();
    let e = ResultWriter::resume(&text).unwrap_err();
    assert!(matches!(e, ResultsError::NotHdf5 { .. }), "{e}");
    name(&text, &e);

    let empty = dir.join("empty.h5");
    fs::write(&empty, "").unwrap();
    assert!(matches!(
        ResultWriter::resume(&empty).unwrap_err(),
        ResultsError::NotHdf5 { .. }
    ));

    let truncated = dir.join("truncated.h5");
    write_uninterrupted(&truncated, 2, &mesh(2, 50, 120), 3, 10);
    let bytes = fs::read(&truncated).unwrap();
    fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let e = ResultWriter::resume(&truncated).unwrap_err();
    assert!(
        matches!(
            e,
            ResultsError::NotHdf5 { .. } | ResultsError::BadLayout { .. }
        ),
        "{e}"
    );
    name(&truncated, &e);

    let foreign = dir.join("foreign.h5");
    hdf5::File::create(&foreign)
        .unwrap()
        .create_group("something")
        .unwrap();
    let e = ResultWriter::resume(&foreign).unwrap_err();
    assert!(matches!(e, ResultsError::BadLayout { .. }), "{e}");
    assert!(e.to_string().contains("format_version"), "{e}");

    // A dataset of the wrong shape is named in the error.
    let shaped = dir.join("shaped.h5");
    write_uninterrupted(&shaped, 2, &mesh(2, 6, 5), 1, 3);
    {
        let f = hdf5::File::open_rw(&shaped).unwrap();
        f.unlink("steps/force").unwrap();
        f.new_dataset::<f64>()
            .shape([2])
            .create("steps/force")
            .unwrap();
    }
    let e = read_results(&shaped).unwrap_err();
    assert!(matches!(e, ResultsError::BadLayout { .. }), "{e}");
    assert!(e.to_string().contains("/steps/force"), "{e}");
}

#[test]
fn resume_of_a_finished_run_reports_it() {
    let dir = scratch("finished");
    let path = dir.join("run.h5");
    let g = mesh(2, 20, 40);
    write_uninterrupted(&path, 2, &g, 4, 13);
    let (w, r) = ResultWriter::resume(&path).unwrap();
    assert!(r.is_finished());
    assert_eq!(r.final_state.status, "max-steps");
    assert_eq!(r.steps, steps(13, 40));
    assert_eq!(w.saved_steps(), 13);
    assert_eq!(w.checkpoint_every(), 4);
    assert_eq!(r.meta, meta(2));
    assert_eq!(r.mesh, g);
}

#[test]
fn state_is_computed_only_at_checkpoints_and_resume_continues() {
    let dir = scratch("resume");
    let path = dir.join("run.h5");
    let g = mesh(3, 25, 60);
    let mut calls = 0;
    let mut w = ResultWriter::create(&path, &meta(3), &g, 3).unwrap();
    for i in 0..8 {
        w.push(step(i, 60), || {
            calls += 1;
            state(i + 1, &g, 6)
        })
        .unwrap();
    }
    assert_eq!(calls, 2, "checkpoints after steps 3 and 6 only");
    assert_eq!(w.saved_steps(), 6);
    // The process dies here: the writer is dropped without `finish`, and a checkpoint was
    // interrupted, leaving a stale temporary file.
    drop(w);
    fs::write(tmp_path(&path), "half-written garbage").unwrap();

    let (mut w, r) = ResultWriter::resume(&path).unwrap();
    assert!(!r.is_finished());
    assert!(
        !tmp_path(&path).exists(),
        "stale temporary file deleted by resume"
    );
    assert_eq!(r.steps, steps(6, 60));
    assert_eq!(r.final_state, state(6, &g, 6));
    for i in r.steps.len()..17 {
        w.push(step(i, 60), || state(i + 1, &g, 6)).unwrap();
    }
    w.finish(&FinalState {
        status: "max-steps".into(),
        ..state(17, &g, 6)
    })
    .unwrap();

    let reference = dir.join("reference.h5");
    write_uninterrupted(&reference, 3, &g, 3, 17);
    assert_same(
        &read_fingerprint(&path),
        &read_fingerprint(&reference),
        "resumed run",
    );
}

/// Environment variable that turns `child_writer` into the writer process of
/// `sigkill_at_random_times_leaves_a_readable_prefix`: `<path>;<checkpoint_every>`.
const CHILD_ENV: &str = "CRACK_RESULTS_CHILD";

/// Size of the crash-test mesh: large enough that a checkpoint takes a few milliseconds, so
/// that kills land in the middle of writes.
const CRASH_MESH: (usize, usize) = (3000, 9000);

/// The writer process of the crash test, which runs it with `--ignored`; not a test of
/// its own.
#[test]
#[ignore = "the writer process of sigkill_at_random_times_leaves_a_readable_prefix"]
fn child_writer() {
    let Ok(spec) = std::env::var(CHILD_ENV) else {
        panic!("{CHILD_ENV} is not set: this is the crash test's writer process");
    };
    let (path, every) = spec.split_once(';').unwrap();
    let (path, every): (&Path, usize) = (Path::new(path), every.parse().unwrap());
    let g = mesh(2, CRASH_MESH.0, CRASH_MESH.1);
    let mut w = if path.exists() {
        let (w, r) = ResultWriter::resume(path).unwrap();
        assert!(!r.is_finished());
        w
    } else {
        ResultWriter::create(path, &meta(2), &g, every).unwrap()
    };
    // Runs until killed.
    for i in w.steps().len().. {
        w.push(step(i, CRASH_MESH.1), || state(i + 1, &g, 3))
            .unwrap();
    }
}

#[test]
fn sigkill_at_random_times_leaves_a_readable_prefix() {
    let dir = scratch("sigkill");
    let exe = std::env::current_exe().unwrap();
    let g = mesh(2, CRASH_MESH.0, CRASH_MESH.1);
    let bonds = CRASH_MESH.1;
    let mut rng = 0x5EED_u64;
    let (mut kills, mut mid_write) = (0, 0);
    for every in [1, 2, 3, 5] {
        let path = dir.join(format!("every{every}.h5"));
        let mut saved = 0;
        for round in 0..6 {
            let mut child = Command::new(&exe)
                .args([
                    "--exact",
                    "child_writer",
                    "--ignored",
                    "--test-threads=1",
                    "--nocapture",
                ])
                .env(CHILD_ENV, format!("{};{every}", path.display()))
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            // The first round may kill the child before it has created the file; the others
            // wait until it writes checkpoints.
            if round > 0 {
                let start = Instant::now();
                while read_results(&path).map_or(0, |r| r.2.len()) <= saved {
                    assert!(
                        start.elapsed() < Duration::from_secs(60),
                        "child makes no progress"
                    );
                    if let Some(status) = child.try_wait().unwrap() {
                        panic!("child writer exited with {status}");
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
            rng = mix(rng);
            std::thread::sleep(Duration::from_micros(rng % 80_000));
            child.kill().unwrap(); // SIGKILL
            child.wait().unwrap();
            kills += 1;
            mid_write += usize::from(tmp_path(&path).exists());

            if !path.exists() {
                assert_eq!(round, 0, "the file disappeared after round {round}");
                continue;
            }
            let (m, g2, st, f) = read_results(&path)
                .unwrap_or_else(|e| panic!("unreadable after SIGKILL (every {every}): {e}"));
            let n = st.len();
            assert!(n >= saved, "checkpoint went back from {saved} to {n} steps");
            assert_eq!(n % every, 0, "only whole checkpoints are saved");
            // Before the first checkpoint the file holds the initial, zero state.
            let expected_state = if n == 0 {
                FinalState {
                    displacement: vec![0.0; g.nuclei.len() * 3],
                    ..state(0, &g, 3)
                }
            } else {
                state(n, &g, 3)
            };
            assert_same(
                &fingerprint(&m, &g2, &st, &f),
                &fingerprint(&meta(2), &g, &steps(n, bonds), &expected_state),
                &format!("file after SIGKILL (every {every}, {n} steps)"),
            );
            saved = n;
        }

        // Resume after the last kill, run to a fixed end, compare with an uninterrupted run.
        let end = saved + 2 * every + 1;
        let (mut w, r) = ResultWriter::resume(&path).unwrap();
        assert!(!tmp_path(&path).exists());
        assert_eq!(r.steps.len(), saved);
        for i in saved..end {
            w.push(step(i, bonds), || state(i + 1, &g, 3)).unwrap();
        }
        w.finish(&FinalState {
            status: "max-steps".into(),
            ..state(end, &g, 3)
        })
        .unwrap();
        let reference = dir.join(format!("reference{every}.h5"));
        write_uninterrupted(&reference, 2, &g, every, end);
        assert_same(
            &read_fingerprint(&path),
            &read_fingerprint(&reference),
            "resumed run",
        );
        assert!(
            fs::read(&path).unwrap() == fs::read(&reference).unwrap(),
            "files differ in bytes"
        );
    }
    eprintln!("{kills} kills, {mid_write} of them left a partial temporary file");
}

#[test]
fn types_work_with_anyhow_and_threads() {
    fn send_sync<T: Send + Sync + 'static>() {}
    send_sync::<ResultsError>();
    send_sync::<ResultWriter>();
    let e: Box<dyn std::error::Error + Send + Sync> =
        Box::new(ResultsError::InvalidMeta("x".into()));
    assert_eq!(e.to_string(), "invalid run metadata: x");
}
