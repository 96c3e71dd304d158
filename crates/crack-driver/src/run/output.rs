//! What a run writes besides its steps: the result file's metadata and mesh, the final
//! state, the `--dump-systems` files and the early check that the output is writable.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use krylov_recycle::{CsrMatrix, SymBlock};

use super::{RunOptions, RunStatus, algorithm_name, state::State};
use crate::error::DriverError;
use crate::model::Problem;
use crate::results::{FinalState, MeshData, RunMeta};

/// The process's peak resident set size, from `/proc/self/status` (Linux only).
pub(super) fn peak_rss_mib() -> Option<f64> {
    status_mib("VmHWM:")
}

/// Peak address space of this process (MiB, Linux `VmPeak`): what counts against an
/// address-space limit (`ulimit -v`, `prlimit --as`).
pub(super) fn peak_vm_mib() -> Option<f64> {
    status_mib("VmPeak:")
}

/// A `kB` field of `/proc/self/status`, in MiB.
fn status_mib(field: &str) -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(field))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// Fails early, naming the path, when the result file cannot be written: before the
/// mesh is built, so a long run never starts with an unusable output.
pub(super) fn check_writable(path: &Path) -> Result<(), DriverError> {
    let output = |reason: String| DriverError::Output {
        path: path.to_path_buf(),
        reason,
    };
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if path.is_dir() {
        return Err(output("it is a directory".into()));
    }
    if !parent.is_dir() {
        return Err(output(format!(
            "directory {} does not exist",
            parent.display()
        )));
    }
    let probe = crate::results::tmp_path(path);
    std::fs::File::create(&probe).map_err(|e| output(format!("not writable: {e}")))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// The final state of the result file: the displacement `u_full` and the state's broken
/// bonds and fragments.
pub(super) fn final_state(state: &State, u_full: &[f64], status: &RunStatus) -> FinalState {
    FinalState {
        displacement: u_full.to_vec(),
        broken: state.intact.iter().map(|&i| u8::from(!i)).collect(),
        status: status.to_string(),
        fragments: state.fragments.clone(),
    }
}

/// The root attributes of a new result file.
pub(super) fn run_meta(problem: &Problem, options: &RunOptions) -> RunMeta {
    let params = options.params();
    let mut meta = RunMeta {
        problem: problem.config.problem.name.clone(),
        solver: options.solver.name().into(),
        seed: problem.config.problem.seed,
        xi: params.xi,
        delta: params.delta,
        version: env!("CARGO_PKG_VERSION").into(),
        dim: problem.lattice.dim as u32,
        config_toml: problem.config.to_toml(),
        algorithm: algorithm_name(problem.config.loading.algorithm).into(),
        extra: vec![
            ("tol".into(), params.tol.to_string()),
            ("threads".into(), params.threads.to_string()),
            ("ordering".into(), params.ordering.name().into()),
            ("ritz".into(), params.ritz_choice.name().into()),
            ("projector".into(), params.projector_storage.name().into()),
            ("certify".into(), options.certify.to_string()),
            (
                "certify_load_tol".into(),
                options.certify_load_tol.to_string(),
            ),
        ],
    };
    if options.solver.decomposed {
        meta.extra.push(("parts".into(), options.parts.to_string()));
        meta.extra
            .push(("interface".into(), params.strategy.name().into()));
    }
    meta
}

/// The `/mesh` group of a new result file.
pub(super) fn mesh_data(problem: &Problem) -> MeshData {
    let l = &problem.lattice;
    MeshData {
        nuclei: l.nuclei.clone(),
        cell_measure: l.cell_measure.clone(),
        bonds: l.bonds.iter().map(|b| [b.i, b.j]).collect(),
        facet_measure: l.bonds.iter().map(|b| b.facet_measure).collect(),
        facet_centroid: l.bonds.iter().map(|b| b.facet_centroid).collect(),
        facet_normal: l.bonds.iter().map(|b| b.normal).collect(),
        strength_factor: problem.strength.clone().unwrap_or_default(),
    }
}

/// Checks that the strength factors rebuilt from the stored configuration are those of the
/// result file being resumed, bit for bit (an error otherwise: the crack path would change).
pub(super) fn check_stored_strength(
    stored: &MeshData,
    problem: &Problem,
    path: &Path,
) -> Result<(), DriverError> {
    let rebuilt = problem.strength.as_deref().unwrap_or(&[]);
    let same = stored.strength_factor.len() == rebuilt.len()
        && stored
            .strength_factor
            .iter()
            .zip(rebuilt)
            .all(|(a, b)| a.to_bits() == b.to_bits());
    if same {
        return Ok(());
    }
    Err(DriverError::StoredRun {
        path: path.to_path_buf(),
        reason: format!(
            "its /mesh/strength_factor ({} values) differs from the {} factors rebuilt from \
             its configuration",
            stored.strength_factor.len(),
            rebuilt.len()
        ),
    })
}

/// Creates the `--dump-systems` directory `dir` with its `dofs.csv`.
pub(super) fn start_dump(dir: &Path, problem: &Problem) -> Result<(), DriverError> {
    std::fs::create_dir_all(dir).map_err(|source| DriverError::Io {
        what: "cannot create --dump-systems directory",
        path: dir.to_path_buf(),
        source,
    })?;
    write_dof_map(&dir.join("dofs.csv"), problem)
}

/// `dofs.csv` of a `--dump-systems` directory: for each free dof (the rows of the dumped
/// matrices, in order) its particle, component (0..dpp: translations, then rotations)
/// and the particle's nucleus, so that other tools can build the rigid-body modes (e.g.
/// an AMG near-null space).
fn write_dof_map(path: &Path, problem: &Problem) -> Result<(), DriverError> {
    let dpp = problem.dofmap.dofs_per_particle;
    let mut rows = vec![(0usize, 0usize); problem.dofmap.n_free];
    for (g, f) in problem.dofmap.free_index.iter().enumerate() {
        if let Some(f) = f {
            rows[*f as usize] = (g / dpp, g % dpp);
        }
    }
    let mut text = String::from("dof,particle,component,x,y,z\n");
    for (f, (p, c)) in rows.iter().enumerate() {
        let [x, y, z] = problem.lattice.nuclei[*p];
        let _ = writeln!(text, "{f},{p},{c},{x:e},{y:e},{z:e}");
    }
    std::fs::write(path, text).map_err(|source| DriverError::Io {
        what: "cannot write",
        path: path.to_path_buf(),
        source,
    })
}

/// Writes system `k` in the Matrix Market layout `krylov-seq` reads.
pub(super) fn dump_system(
    dir: &Path,
    k: usize,
    matrix: &CsrMatrix,
    change: Option<&[SymBlock]>,
    f: &[f64],
) -> Result<(), DriverError> {
    use krylov_recycle::mtx;
    match change {
        None => mtx::write_symmetric_lower(dir.join(format!("K_{k:04}.mtx")), matrix)?,
        Some(c) => mtx::write_sym_change(dir.join(format!("dK_{k:04}.mtx")), matrix.nrows, c)?,
    }
    mtx::write_vector(dir.join(format!("f_{k:04}.mtx")), f)?;
    Ok(())
}
