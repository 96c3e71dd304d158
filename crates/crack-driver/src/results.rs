//! HDF5 result files of a fracture run: writing with crash-safe checkpoints, resuming, and
//! reading back.
//!
//! A run of the quasi-static breaking algorithm (elastic prediction, or monotonic loading)
//! removes one bond per step (several with monotonic loading) and can take hours. This module
//! stores everything needed to post-process it (with h5py, or ParaView through an XDMF
//! wrapper) and to resume it after the process was killed: the run metadata, the lattice
//! (nuclei, cell measures, bonds and their facets), one record per breaking step, and the
//! state at the last checkpoint (displacement, broken bonds, fragments).
//!
//! The module depends on `std`, `hdf5` and `serde` only: the driver converts its own mesh and
//! solver types into the plain structs [`RunMeta`], [`MeshData`], [`StepRecord`] and
//! [`FinalState`].
//!
//! # Layout
//!
//! The file layout is documented in full, with dtypes and shapes, in `docs/hdf5-layout.md`
//! (format version [`FORMAT_VERSION`]). In short, with `P` particles, `B` bonds, `S` steps,
//! `d` the dimension (2 or 3) and `q` the degrees of freedom per particle:
//!
//! | path                    | dtype | shape    |
//! |-------------------------|-------|----------|
//! | `/mesh/nuclei`          | f64   | `[P, d]` |
//! | `/mesh/cell_measure`    | f64   | `[P]`    |
//! | `/mesh/bonds`           | u32   | `[B, 2]` |
//! | `/mesh/facet_measure`   | f64   | `[B]`    |
//! | `/mesh/facet_centroid`  | f64   | `[B, d]` |
//! | `/mesh/facet_normal`    | f64   | `[B, d]` |
//! | `/mesh/strength_factor` | f64   | `[B]`    |
//! | `/steps/broken_bond`    | u32   | `[S]`    |
//! | `/steps/load_factor`    | f64   | `[S]`    |
//! | `/steps/force`          | f64   | `[S]`    |
//! | `/steps/displacement`   | f64   | `[S]`    |
//! | `/steps/iterations`     | u32   | `[S]`    |
//! | `/steps/solve_time`     | f64   | `[S]`    |
//! | `/steps/rel_residual`   | f64   | `[S]`    |
//! | `/steps/n_broken`       | u32   | `[S]`    |
//! | `/steps/update_time`    | f64   | `[S]`    |
//! | `/steps/criterion_time` | f64   | `[S]`    |
//! | `/steps/step_time`      | f64   | `[S]`    |
//! | `/final/displacement`   | f64   | `[P, q]` |
//! | `/final/broken`         | u8    | `[B]`    |
//! | `/final/fragments`      | u32   | `[K, 2]` |
//!
//! Root attributes: `problem`, `solver`, `version`, `algorithm`, `status`, `config` (the TOML
//! text of the run configuration) and every [`RunMeta::extra`] pair are variable-length UTF-8
//! strings (h5py returns `str`); `seed` and `checkpoint_every` are u64, `xi` and `delta` f64,
//! `dim` and `format_version` u32. Attribute creation order is tracked, so h5py lists the
//! attributes in the order written.
//!
//! `/mesh/strength_factor` (the factor of each bond on both breaking thresholds, see
//! `beam_fem::strength`) is written only for a run with strength disorder; without it every
//! factor is 1, and [`MeshData::strength_factor`] reads back empty.
//!
//! ```python
//! import h5py
//! with h5py.File("run.h5", "r") as f:
//!     print(f.attrs["status"], f.attrs["problem"], f.attrs["seed"])
//!     x = f["mesh/nuclei"][:]             # (P, d)
//!     bonds = f["mesh/bonds"][:]          # (B, 2), particle indices
//!     F = f["steps/force"][:]             # one value per breaking step
//!     u = f["steps/displacement"][:]
//!     broken = f["final/broken"][:].astype(bool)
//!     order = f["steps/broken_bond"][:]   # bonds in breaking order
//! ```
//!
//! # Crash safety
//!
//! HDF5 updates files in place and a process killed in the middle of a write can leave a file
//! the library no longer opens. This module therefore never modifies a result file in place.
//! Every checkpoint writes the *complete* file to `<path>.tmp` in the same directory, closes
//! it, `fsync`s it, renames it over `<path>` (atomic on POSIX file systems) and `fsync`s the
//! directory. Until the rename, the previous checkpoint stays intact; after it, the new one
//! is complete. A `SIGKILL` at any moment thus leaves a readable file that lacks at most the
//! steps pushed since the last checkpoint (fewer than `checkpoint_every`). A stale
//! `<path>.tmp` left by a killed writer is deleted by [`ResultWriter::create`] and
//! [`ResultWriter::resume`].
//!
//! Steps are accumulated in memory between checkpoints. Each checkpoint rewrites the mesh as
//! well: about `64·B + 32·P` bytes (`72·B` with strength factors) plus `8·q·P` for the
//! displacement, i.e. some 100 MB for a million bonds. Choose `checkpoint_every` so that this cost is small next to the solves
//! between two checkpoints.
//!
//! # Example
//!
//! ```
//! use crack_driver::results::{read_results, FinalState, MeshData, ResultWriter, RunMeta, StepRecord};
//!
//! let dir = std::env::temp_dir().join(format!("crack-results-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let path = dir.join("run.h5");
//!
//! let meta = RunMeta { problem: "tension".into(), dim: 2, algorithm: "elastic-prediction".into(), ..RunMeta::default() };
//! // Two particles and one bond between them.
//! let mesh = MeshData {
//!     nuclei: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
//!     cell_measure: vec![1.0, 1.0],
//!     bonds: vec![[0, 1]],
//!     facet_measure: vec![1.0],
//!     facet_centroid: vec![[0.5, 0.0, 0.0]],
//!     facet_normal: vec![[1.0, 0.0, 0.0]],
//!     strength_factor: vec![],
//! };
//! let state = |broken: u8| FinalState {
//!     displacement: vec![0.0; 2 * 3],
//!     broken: vec![broken],
//!     status: "running".into(),
//!     fragments: vec![],
//! };
//!
//! let mut writer = ResultWriter::create(&path, &meta, &mesh, 10).unwrap();
//! let step = StepRecord { broken_bond: 0, load_factor: 1.5, force: 2.0, n_broken: 1, ..StepRecord::default() };
//! writer.push(step.clone(), || state(1)).unwrap();
//! writer.finish(&FinalState { status: "force-drop".into(), ..state(1) }).unwrap();
//!
//! let (meta2, mesh2, steps, last) = read_results(&path).unwrap();
//! assert_eq!(meta2, meta);
//! assert_eq!(mesh2, mesh);
//! assert_eq!(steps, vec![step]);
//! assert_eq!(last.status, "force-drop");
//! std::fs::remove_dir_all(&dir).unwrap();
//! ```
//!
//! # References
//!
//! - Gavoille, Delaplace, Rey (2009), "Discrete element modelling of brittle fracture: the
//!   quasi-static breaking algorithm", European Journal of Computational Mechanics 18(3-4).
//!   The step records are the quantities of its elastic-prediction loop (one bond per step,
//!   the load factor at which it breaks).
//! - The HDF5 Group, *HDF5 User's Guide*, "File close degree" and "Data Storage Order".
//!
//! # Commentary
//!
//! The usual way to checkpoint HDF5 is to extend chunked datasets in place and flush; that is
//! not crash-safe (HDF5 1.10's SWMR mode only protects readers, and needs the latest file
//! format). Rewriting the whole file and renaming it costs more I/O but makes the crash
//! guarantee trivial to state and to test (see `tests/results.rs`, which kills a writer with
//! `SIGKILL` at random times).

use std::fmt;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use hdf5::types::{H5Type, VarLenUnicode};
use hdf5::{File, Group, IterationOrder, Location};
use serde::{Deserialize, Serialize};

/// Version of the file layout written by this module, stored as the root attribute
/// `format_version`. Increase it on any incompatible change of `docs/hdf5-layout.md`.
pub const FORMAT_VERSION: u32 = 1;

/// The status of a run that has not ended yet. Checkpoints are always written with it, and a
/// file whose `status` attribute is anything else is a finished run.
pub const STATUS_RUNNING: &str = "running";

/// Root attributes written by this module; [`RunMeta::extra`] keys must differ from them.
pub const RESERVED_ATTRIBUTES: [&str; 12] = [
    "problem",
    "solver",
    "seed",
    "xi",
    "delta",
    "version",
    "dim",
    "algorithm",
    "status",
    "config",
    "checkpoint_every",
    "format_version",
];

/// Description of a run, stored as root attributes.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RunMeta {
    /// Name of the loading problem (e.g. `"tension"`).
    pub problem: String,
    /// Name of the linear solver used for the elastic solves.
    pub solver: String,
    /// Seed of the random lattice.
    pub seed: u64,
    /// IC(ξ) drop threshold of the preconditioner.
    pub xi: f64,
    /// Ritz-value selection threshold δ (paper Algorithm 3).
    pub delta: f64,
    /// Version of the program that wrote the file.
    pub version: String,
    /// Space dimension, 2 or 3. Sets the number of columns of the vector datasets.
    pub dim: u32,
    /// Full TOML text of the run configuration (root attribute `config`).
    pub config_toml: String,
    /// Breaking algorithm: `"elastic-prediction"` or `"monotonic"`.
    pub algorithm: String,
    /// Further string attributes, e.g. an automatically chosen strategy and the reason.
    /// Written in this order; keys must be distinct and not in [`RESERVED_ATTRIBUTES`].
    pub extra: Vec<(String, String)>,
}

/// The lattice, written once per file under `/mesh`.
///
/// Vectors are given as `[f64; 3]`; only the first [`RunMeta::dim`] components are written,
/// and the others read back as `0.0`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MeshData {
    /// Particle nuclei (Voronoi seeds), `/mesh/nuclei` `[particles, dim]`.
    pub nuclei: Vec<[f64; 3]>,
    /// Area (2D) or volume (3D) of each particle's cell, `/mesh/cell_measure` `[particles]`.
    pub cell_measure: Vec<f64>,
    /// Particle indices of each bond, `/mesh/bonds` `[bonds, 2]`.
    pub bonds: Vec<[u32; 2]>,
    /// Length (2D) or area (3D) of the facet shared by the bond's cells, `[bonds]`.
    pub facet_measure: Vec<f64>,
    /// Centroid of each facet, `/mesh/facet_centroid` `[bonds, dim]`.
    pub facet_centroid: Vec<[f64; 3]>,
    /// Unit normal of each facet, `/mesh/facet_normal` `[bonds, dim]`.
    pub facet_normal: Vec<[f64; 3]>,
    /// Factor of each bond on its breaking thresholds, `/mesh/strength_factor` `[bonds]`;
    /// empty (and no dataset) without strength disorder, where every factor is 1.
    pub strength_factor: Vec<f64>,
}

/// One breaking step, a row of the `/steps` datasets.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StepRecord {
    /// Index of the (first) bond broken at this step.
    pub broken_bond: u32,
    /// Load factor at which the step happened.
    pub load_factor: f64,
    /// Resultant force on the loaded boundary at that load.
    pub force: f64,
    /// Imposed displacement at that load.
    pub displacement: f64,
    /// Iterations of the linear solver for this step.
    pub iterations: u32,
    /// Wall time of the solve, in seconds.
    pub solve_time: f64,
    /// Relative residual reached by the solver.
    pub rel_residual: f64,
    /// Number of bonds broken at this step (`/steps/n_broken`): 1 with elastic prediction,
    /// possibly more with monotonic loading.
    pub n_broken: u32,
    /// Seconds of `solve_time` absorbing the broken bonds in the factor (`direct-update`:
    /// the up/downdate sweep with the forward substitution fused into it; 0 otherwise).
    pub update_time: f64,
    /// Seconds evaluating the breaking criterion over the intact bonds.
    pub criterion_time: f64,
    /// Wall time of the step from the start of its solve to its record: solve,
    /// reaction, criterion, breaking the bonds (and pinning fragments). The result file's
    /// writing and checkpoints are not in it.
    pub step_time: f64,
}

/// State of the run at the last checkpoint, or at its end, written under `/final`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FinalState {
    /// All degrees of freedom, particle by particle (`particles × dofs per particle`),
    /// `/final/displacement` `[particles, dofs per particle]`.
    pub displacement: Vec<f64>,
    /// 1 for a broken bond, 0 otherwise, `/final/broken` `[bonds]`.
    pub broken: Vec<u8>,
    /// `"running"` ([`STATUS_RUNNING`]) until the run ends, then why it ended (root
    /// attribute `status`): the text of a [`RunStatus`](crate::run::RunStatus) for the
    /// runs of [`crate::run`], e.g. `"stopped: max-steps"` or `"failed: ..."`.
    pub status: String,
    /// `(step, particles)` pairs: at `step`, a fragment of `particles` particles came loose,
    /// `/final/fragments` `[k, 2]`.
    pub fragments: Vec<(u32, u32)>,
}

/// What [`ResultWriter::resume`] found in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct ResumeState {
    /// Metadata of the run.
    pub meta: RunMeta,
    /// The lattice, to check against the one the caller rebuilt from the configuration.
    pub mesh: MeshData,
    /// Steps saved at the last checkpoint, in order.
    pub steps: Vec<StepRecord>,
    /// State at the last checkpoint. Before the first checkpoint it is the initial state
    /// written by [`ResultWriter::create`]: zero displacement, no broken bond.
    pub final_state: FinalState,
}

impl ResumeState {
    /// True if the run had ended (its status is not `"running"`): the caller has nothing to
    /// compute and can return at once.
    pub fn is_finished(&self) -> bool {
        self.final_state.status != STATUS_RUNNING
    }
}

/// Errors of writing or reading a result file. Each names the file concerned.
#[derive(Debug)]
pub enum ResultsError {
    /// The result file cannot be created at this path: missing directory, a directory in the
    /// way, no permission. Returned by [`ResultWriter::create`] before any computation.
    NotWritable {
        /// The result file path.
        path: PathBuf,
        /// What is wrong, in words.
        reason: String,
        /// The underlying I/O error, when there is one.
        source: Option<io::Error>,
    },
    /// No file at this path (resume or read).
    NotFound {
        /// The result file path.
        path: PathBuf,
    },
    /// The file exists but is not an HDF5 file, or is truncated or corrupt.
    NotHdf5 {
        /// The result file path.
        path: PathBuf,
        /// What the HDF5 library or the signature check said.
        reason: String,
    },
    /// The file is HDF5 but not a result file of this layout (missing or ill-shaped dataset
    /// or attribute, unknown format version).
    BadLayout {
        /// The result file path.
        path: PathBuf,
        /// The dataset or attribute at fault and what is wrong with it.
        reason: String,
    },
    /// Metadata that cannot be stored: an extra key clashing with a reserved attribute or
    /// repeated, or a string containing a NUL character.
    InvalidMeta(String),
    /// An I/O error while writing, syncing or renaming the file.
    Io {
        /// The file or directory concerned.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// An error of the HDF5 library while writing or reading.
    Hdf5 {
        /// The file concerned.
        path: PathBuf,
        /// The HDF5 error.
        source: hdf5::Error,
    },
}

impl fmt::Display for ResultsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotWritable {
                path,
                reason,
                source,
            } => {
                write!(f, "cannot write results file {}: {reason}", path.display())?;
                if let Some(e) = source {
                    write!(f, " ({e})")?;
                }
                Ok(())
            }
            Self::NotFound { path } => write!(f, "no results file at {}", path.display()),
            Self::NotHdf5 { path, reason } => write!(
                f,
                "{} is not a readable HDF5 file (not HDF5, truncated or corrupt): {reason}",
                path.display()
            ),
            Self::BadLayout { path, reason } => {
                write!(
                    f,
                    "{} is not a crack-driver results file: {reason}",
                    path.display()
                )
            }
            Self::InvalidMeta(reason) => write!(f, "invalid run metadata: {reason}"),
            Self::Io { path, source } => write!(f, "I/O error on {}: {source}", path.display()),
            Self::Hdf5 { path, source } => write!(f, "HDF5 error on {}: {source}", path.display()),
        }
    }
}

impl std::error::Error for ResultsError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::NotWritable { source, .. } => source.as_ref().map(|e| e as _),
            Self::Io { source, .. } => Some(source),
            Self::Hdf5 { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Writes a result file: created at the start of a run, checkpointed every
/// `checkpoint_every` steps, finished at the end. See the [module documentation](self) for
/// the layout, the crash guarantee and an example.
#[derive(Debug)]
pub struct ResultWriter {
    path: PathBuf,
    meta: RunMeta,
    mesh: MeshData,
    steps: Vec<StepRecord>,
    checkpoint_every: usize,
    /// Number of steps in the file on disk.
    saved_steps: usize,
}

impl ResultWriter {
    /// Creates (or overwrites) the result file at `path` and writes the metadata, the mesh, no
    /// step, and the initial state: zero displacement with 3 dofs per particle in 2D and 6 in
    /// 3D (see [`default_dofs_per_particle`]), no broken bond, status `"running"`.
    ///
    /// Call it before any computation: it is the check that the results can be saved.
    /// `checkpoint_every` is the number of steps between two checkpoints, stored in the file
    /// for [`resume`](Self::resume); 0 means no checkpoint before [`finish`](Self::finish).
    ///
    /// # Errors
    ///
    /// [`ResultsError::NotWritable`], naming the path, if its directory does not exist, the
    /// path is a directory, or the directory is not writable; [`ResultsError::InvalidMeta`]
    /// if `meta.extra` has a reserved or repeated key or a string holds a NUL character;
    /// [`ResultsError::Io`] or [`ResultsError::Hdf5`] if writing fails later on.
    ///
    /// # Panics
    ///
    /// If `meta.dim` is not 2 or 3, or the lengths of the `mesh` arrays disagree (particle
    /// arrays of different lengths, bond arrays of different lengths, a bond naming a
    /// particle that does not exist).
    #[track_caller]
    pub fn create(
        path: &Path,
        meta: &RunMeta,
        mesh: &MeshData,
        checkpoint_every: usize,
    ) -> Result<Self, ResultsError> {
        check_mesh(meta, mesh);
        check_meta(meta)?;
        check_writable(path)?;
        let q = default_dofs_per_particle(meta.dim);
        let initial = FinalState {
            displacement: vec![0.0; mesh.nuclei.len() * q],
            broken: vec![0; mesh.bonds.len()],
            status: STATUS_RUNNING.to_owned(),
            fragments: Vec::new(),
        };
        let writer = Self {
            path: path.to_owned(),
            meta: meta.clone(),
            mesh: mesh.clone(),
            steps: Vec::new(),
            checkpoint_every,
            saved_steps: 0,
        };
        writer.write_snapshot(&initial)?;
        Ok(writer)
    }

    /// Opens the result file of an interrupted run to continue it: returns a writer holding
    /// the saved steps (the next [`push`](Self::push) appends after them) and what was saved.
    /// A stale `<path>.tmp` from a killed checkpoint is deleted.
    ///
    /// If [`ResumeState::is_finished`], the run had ended: the caller can stop at once, or
    /// extend the run (e.g. a larger step limit) by pushing more steps; the next checkpoint
    /// then marks the file as running again.
    ///
    /// # Errors
    ///
    /// [`ResultsError::NotFound`] if there is no file, [`ResultsError::NotHdf5`] if it is not
    /// a readable HDF5 file, [`ResultsError::BadLayout`] if it is HDF5 but not of this layout,
    /// [`ResultsError::Io`] if the stale temporary file cannot be deleted.
    pub fn resume(path: &Path) -> Result<(Self, ResumeState), ResultsError> {
        remove_stale_tmp(path)?;
        let contents = read_contents(path)?;
        let writer = Self {
            path: path.to_owned(),
            meta: contents.meta.clone(),
            mesh: contents.mesh.clone(),
            steps: contents.steps.clone(),
            checkpoint_every: contents.checkpoint_every,
            saved_steps: contents.steps.len(),
        };
        let state = ResumeState {
            meta: contents.meta,
            mesh: contents.mesh,
            steps: contents.steps,
            final_state: contents.final_state,
        };
        Ok((writer, state))
    }

    /// Appends a step. When `checkpoint_every` steps have been pushed since the last
    /// checkpoint, calls `state` for the current state and writes a checkpoint; `state` is
    /// not called otherwise, so it may be costly. The checkpoint's status is always
    /// `"running"`, whatever `state` returns.
    ///
    /// # Errors
    ///
    /// Those of a failed checkpoint ([`ResultsError::Io`], [`ResultsError::Hdf5`]). The step
    /// is kept in memory and the file on disk is the previous checkpoint, intact; the next
    /// push or [`finish`](Self::finish) tries again.
    ///
    /// # Panics
    ///
    /// If the state returned by `state` does not fit the mesh (see [`checkpoint`](Self::checkpoint)).
    #[track_caller]
    pub fn push(
        &mut self,
        step: StepRecord,
        state: impl FnOnce() -> FinalState,
    ) -> Result<(), ResultsError> {
        self.steps.push(step);
        if self.checkpoint_every > 0 && self.steps.len() - self.saved_steps >= self.checkpoint_every
        {
            let mut s = state();
            STATUS_RUNNING.clone_into(&mut s.status);
            self.checkpoint(&s)?;
        }
        Ok(())
    }

    /// Writes a checkpoint now with all pushed steps and `state` (its status as given), e.g.
    /// before stopping on a signal.
    ///
    /// # Errors
    ///
    /// [`ResultsError::Io`] or [`ResultsError::Hdf5`]; the file on disk is then unchanged.
    ///
    /// # Panics
    ///
    /// If `state.broken` does not have one entry per bond, or `state.displacement` is not a
    /// whole number of values per particle.
    #[track_caller]
    pub fn checkpoint(&mut self, state: &FinalState) -> Result<(), ResultsError> {
        self.write_snapshot(state)?;
        self.saved_steps = self.steps.len();
        Ok(())
    }

    /// Writes the final file: all steps, `state`, and `state.status` as the run's status
    /// (e.g. `"stopped: max-steps"`). With status `"running"` the file stays resumable.
    ///
    /// # Errors
    ///
    /// As [`checkpoint`](Self::checkpoint); the last checkpoint is then left intact.
    ///
    /// # Panics
    ///
    /// As [`checkpoint`](Self::checkpoint).
    #[track_caller]
    pub fn finish(mut self, state: &FinalState) -> Result<(), ResultsError> {
        self.checkpoint(state)
    }

    /// The lattice written to the file (read back from it on resume).
    pub fn mesh(&self) -> &MeshData {
        &self.mesh
    }

    /// The result file path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// All steps pushed so far, saved or not.
    pub fn steps(&self) -> &[StepRecord] {
        &self.steps
    }

    /// Number of steps in the file on disk (at the last checkpoint).
    pub fn saved_steps(&self) -> usize {
        self.saved_steps
    }

    /// Steps between two checkpoints (0: none before `finish`).
    pub fn checkpoint_every(&self) -> usize {
        self.checkpoint_every
    }

    /// Changes the checkpoint interval; stored in the file at the next checkpoint.
    pub fn set_checkpoint_every(&mut self, checkpoint_every: usize) {
        self.checkpoint_every = checkpoint_every;
    }

    /// Writes the whole file to `<path>.tmp`, syncs it and renames it over `path`.
    #[track_caller]
    fn write_snapshot(&self, state: &FinalState) -> Result<(), ResultsError> {
        let q = check_state(&self.mesh, state);
        write_atomically(&self.path, |file| {
            write_contents(
                file,
                &self.meta,
                &self.mesh,
                &self.steps,
                state,
                q,
                self.checkpoint_every,
            )
        })
    }
}

/// Writes an HDF5 file with `contents` to `<path>.tmp`, syncs it and renames it over
/// `path` (the crash guarantee of the [module documentation](self)): a reader of `path`
/// sees the previous file or the new one, never a part of it.
pub(crate) fn write_atomically(
    path: &Path,
    contents: impl FnOnce(&File) -> hdf5::Result<()>,
) -> Result<(), ResultsError> {
    let tmp = tmp_path(path);
    remove_stale_tmp(path)?;
    let h5 = |source| ResultsError::Hdf5 {
        path: tmp.clone(),
        source,
    };
    let file = File::with_options()
        .with_fapl(|p| {
            p.fclose_degree(hdf5::file::FileCloseDegree::Strong)
                .file_locking(false)
        })
        .with_fcpl(|p| {
            p.obj_track_times(false)
                .attr_creation_order(hdf5::file::AttrCreationOrder::Tracked)
        })
        .create(&tmp)
        .map_err(h5)?;
    contents(&file).map_err(h5)?;
    file.close().map_err(h5)?;
    let io_err = |path: &Path| {
        let path = path.to_owned();
        move |source| ResultsError::Io { path, source }
    };
    fs::File::open(&tmp)
        .and_then(|f| f.sync_all())
        .map_err(io_err(&tmp))?;
    fs::rename(&tmp, path).map_err(io_err(path))?;
    // Syncing the directory makes the rename durable across a power loss; a killed
    // process needs no more than the rename. Some file systems refuse to sync a
    // directory, so this is best effort rather than a reason to stop a long run.
    if let Ok(dir) = fs::File::open(parent_dir(path)) {
        let _ = dir.sync_all();
    }
    Ok(())
}

/// Reads a result file written by [`ResultWriter`]: metadata, mesh, saved steps and the
/// state at the last checkpoint (or at the end, see [`FinalState::status`]). Values read
/// back are bit-for-bit those written.
///
/// # Errors
///
/// [`ResultsError::NotFound`], [`ResultsError::NotHdf5`] or [`ResultsError::BadLayout`].
///
/// # Examples
///
/// See the [module documentation](self).
pub fn read_results(
    path: &Path,
) -> Result<(RunMeta, MeshData, Vec<StepRecord>, FinalState), ResultsError> {
    let c = read_contents(path)?;
    Ok((c.meta, c.mesh, c.steps, c.final_state))
}

/// Degrees of freedom per particle of a beam lattice: 3 in 2D (two translations, one
/// rotation), 6 in 3D. Used only for the zero displacement of a file before its first
/// checkpoint; checkpoints take the number from the state's displacement length.
///
/// # Panics
///
/// If `dim` is not 2 or 3.
#[track_caller]
pub fn default_dofs_per_particle(dim: u32) -> usize {
    match dim {
        2 => 3,
        3 => 6,
        _ => panic!("results: dimension must be 2 or 3, got {dim}"),
    }
}

/// The temporary file a checkpoint writes before renaming it over `path`: `<path>.tmp`.
pub fn tmp_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".tmp");
    PathBuf::from(name)
}

fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

fn remove_stale_tmp(path: &Path) -> Result<(), ResultsError> {
    let tmp = tmp_path(path);
    match fs::remove_file(&tmp) {
        Err(e) if e.kind() != io::ErrorKind::NotFound => Err(ResultsError::Io {
            path: tmp,
            source: e,
        }),
        _ => Ok(()),
    }
}

/// Checks, with plain file system calls whose errors are clearer than HDF5's, that the file
/// and its temporary can be created.
pub(crate) fn check_writable(path: &Path) -> Result<(), ResultsError> {
    let not_writable = |reason: &str, source| ResultsError::NotWritable {
        path: path.to_owned(),
        reason: reason.to_owned(),
        source,
    };
    if path.as_os_str().is_empty() {
        return Err(not_writable("empty path", None));
    }
    if path.to_str().is_none() {
        return Err(not_writable("the HDF5 library needs a UTF-8 path", None));
    }
    if path.is_dir() {
        return Err(not_writable("the path is a directory", None));
    }
    let dir = parent_dir(path);
    match fs::metadata(dir) {
        Err(e) => {
            let reason = format!(
                "its directory {} does not exist or is not accessible",
                dir.display()
            );
            return Err(not_writable(&reason, Some(e)));
        }
        Ok(m) if !m.is_dir() => {
            let reason = format!("{} is not a directory", dir.display());
            return Err(not_writable(&reason, None));
        }
        Ok(_) => {}
    }
    let tmp = tmp_path(path);
    if tmp.is_dir() {
        let reason = format!("its temporary file {} is a directory", tmp.display());
        return Err(not_writable(&reason, None));
    }
    fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .open(&tmp)
        .map_err(|e| {
            let reason = format!("cannot create {} in its directory", tmp.display());
            not_writable(&reason, Some(e))
        })?;
    // A checkpoint replaces `path` by renaming, which a read-only file does not prevent, but
    // a run is pointless if the user cannot read what it writes.
    if path.exists() && fs::OpenOptions::new().read(true).open(path).is_err() {
        return Err(not_writable("the existing file is not readable", None));
    }
    Ok(())
}

#[track_caller]
fn check_mesh(meta: &RunMeta, mesh: &MeshData) {
    default_dofs_per_particle(meta.dim);
    let p = mesh.nuclei.len();
    let b = mesh.bonds.len();
    assert_eq!(
        mesh.cell_measure.len(),
        p,
        "results: cell_measure.len() != nuclei.len()"
    );
    assert_eq!(
        mesh.facet_measure.len(),
        b,
        "results: facet_measure.len() != bonds.len()"
    );
    assert_eq!(
        mesh.facet_centroid.len(),
        b,
        "results: facet_centroid.len() != bonds.len()"
    );
    assert_eq!(
        mesh.facet_normal.len(),
        b,
        "results: facet_normal.len() != bonds.len()"
    );
    assert!(
        mesh.strength_factor.is_empty() || mesh.strength_factor.len() == b,
        "results: strength_factor.len() is neither 0 nor bonds.len()"
    );
    assert!(
        u32::try_from(p).is_ok(),
        "results: more than u32::MAX particles"
    );
    if let Some(bad) = mesh
        .bonds
        .iter()
        .find(|b| b[0] as usize >= p || b[1] as usize >= p)
    {
        panic!("results: bond {bad:?} names a particle >= {p}");
    }
}

/// Returns the number of dofs per particle.
#[track_caller]
fn check_state(mesh: &MeshData, state: &FinalState) -> usize {
    let p = mesh.nuclei.len();
    let b = mesh.bonds.len();
    assert_eq!(
        state.broken.len(),
        b,
        "results: FinalState.broken.len() != number of bonds"
    );
    if p == 0 {
        assert!(
            state.displacement.is_empty(),
            "results: displacement given for no particle"
        );
        return 0;
    }
    assert_eq!(
        state.displacement.len() % p,
        0,
        "results: FinalState.displacement.len() = {} is not a multiple of {p} particles",
        state.displacement.len()
    );
    state.displacement.len() / p
}

fn check_meta(meta: &RunMeta) -> Result<(), ResultsError> {
    let strings = [
        ("problem", &meta.problem),
        ("solver", &meta.solver),
        ("version", &meta.version),
        ("config", &meta.config_toml),
        ("algorithm", &meta.algorithm),
    ];
    for (name, s) in strings {
        if s.contains('\0') {
            return Err(ResultsError::InvalidMeta(format!(
                "{name} contains a NUL character"
            )));
        }
    }
    for (i, (k, v)) in meta.extra.iter().enumerate() {
        if k.is_empty() || k.contains('\0') || k.contains('/') || k == "." {
            return Err(ResultsError::InvalidMeta(format!(
                "bad extra attribute name {k:?}"
            )));
        }
        if RESERVED_ATTRIBUTES.contains(&k.as_str()) {
            return Err(ResultsError::InvalidMeta(format!(
                "extra attribute {k:?} clashes with a reserved attribute"
            )));
        }
        if meta.extra[..i].iter().any(|(k2, _)| k2 == k) {
            return Err(ResultsError::InvalidMeta(format!(
                "extra attribute {k:?} given twice"
            )));
        }
        if v.contains('\0') {
            return Err(ResultsError::InvalidMeta(format!(
                "extra attribute {k:?} contains a NUL character"
            )));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------

pub(crate) fn vlen(s: &str) -> hdf5::Result<VarLenUnicode> {
    VarLenUnicode::from_str(s).map_err(|e| hdf5::Error::from(e.to_string()))
}

pub(crate) fn attr_str(loc: &Location, name: &str, value: &str) -> hdf5::Result<()> {
    loc.new_attr::<VarLenUnicode>()
        .create(name)?
        .write_scalar(&vlen(value)?)
}

pub(crate) fn attr_scalar<T: H5Type>(loc: &Location, name: &str, value: T) -> hdf5::Result<()> {
    loc.new_attr::<T>().create(name)?.write_scalar(&value)
}

pub(crate) fn dataset<T: H5Type>(
    g: &Group,
    name: &str,
    shape: &[usize],
    data: &[T],
) -> hdf5::Result<()> {
    debug_assert_eq!(shape.iter().product::<usize>(), data.len());
    let ds = g
        .new_dataset::<T>()
        .obj_track_times(false)
        .shape(shape)
        .create(name)?;
    if !data.is_empty() {
        ds.write_raw(data)?;
    }
    Ok(())
}

fn group(file: &File, name: &str) -> hdf5::Result<Group> {
    file.create_group_builder()
        .obj_track_times(false)
        .create(name)
}

fn vectors(v: &[[f64; 3]], dim: usize) -> Vec<f64> {
    v.iter().flat_map(|x| x[..dim].iter().copied()).collect()
}

fn column<T, U>(steps: &[T], f: impl Fn(&T) -> U) -> Vec<U> {
    steps.iter().map(f).collect()
}

fn write_contents(
    file: &File,
    meta: &RunMeta,
    mesh: &MeshData,
    steps: &[StepRecord],
    state: &FinalState,
    dofs_per_particle: usize,
    checkpoint_every: usize,
) -> hdf5::Result<()> {
    let d = meta.dim as usize;
    let p = mesh.nuclei.len();
    let b = mesh.bonds.len();
    let s = steps.len();

    attr_str(file, "problem", &meta.problem)?;
    attr_str(file, "solver", &meta.solver)?;
    attr_scalar(file, "seed", meta.seed)?;
    attr_scalar(file, "xi", meta.xi)?;
    attr_scalar(file, "delta", meta.delta)?;
    attr_str(file, "version", &meta.version)?;
    attr_scalar(file, "dim", meta.dim)?;
    attr_str(file, "algorithm", &meta.algorithm)?;
    attr_str(file, "status", &state.status)?;
    attr_str(file, "config", &meta.config_toml)?;
    attr_scalar(file, "checkpoint_every", checkpoint_every as u64)?;
    attr_scalar(file, "format_version", FORMAT_VERSION)?;
    for (k, v) in &meta.extra {
        attr_str(file, k, v)?;
    }

    let g = group(file, "mesh")?;
    dataset(&g, "nuclei", &[p, d], &vectors(&mesh.nuclei, d))?;
    dataset(&g, "cell_measure", &[p], &mesh.cell_measure)?;
    let bonds: Vec<u32> = mesh.bonds.iter().flatten().copied().collect();
    dataset(&g, "bonds", &[b, 2], &bonds)?;
    dataset(&g, "facet_measure", &[b], &mesh.facet_measure)?;
    dataset(
        &g,
        "facet_centroid",
        &[b, d],
        &vectors(&mesh.facet_centroid, d),
    )?;
    dataset(&g, "facet_normal", &[b, d], &vectors(&mesh.facet_normal, d))?;
    if !mesh.strength_factor.is_empty() {
        dataset(&g, "strength_factor", &[b], &mesh.strength_factor)?;
    }

    let g = group(file, "steps")?;
    dataset(&g, "broken_bond", &[s], &column(steps, |r| r.broken_bond))?;
    dataset(&g, "load_factor", &[s], &column(steps, |r| r.load_factor))?;
    dataset(&g, "force", &[s], &column(steps, |r| r.force))?;
    dataset(&g, "displacement", &[s], &column(steps, |r| r.displacement))?;
    dataset(&g, "iterations", &[s], &column(steps, |r| r.iterations))?;
    dataset(&g, "solve_time", &[s], &column(steps, |r| r.solve_time))?;
    dataset(&g, "rel_residual", &[s], &column(steps, |r| r.rel_residual))?;
    dataset(&g, "n_broken", &[s], &column(steps, |r| r.n_broken))?;
    dataset(&g, "update_time", &[s], &column(steps, |r| r.update_time))?;
    dataset(
        &g,
        "criterion_time",
        &[s],
        &column(steps, |r| r.criterion_time),
    )?;
    dataset(&g, "step_time", &[s], &column(steps, |r| r.step_time))?;

    let g = group(file, "final")?;
    dataset(
        &g,
        "displacement",
        &[p, dofs_per_particle],
        &state.displacement,
    )?;
    dataset(&g, "broken", &[b], &state.broken)?;
    let fragments: Vec<u32> = state.fragments.iter().flat_map(|&(a, c)| [a, c]).collect();
    dataset(&g, "fragments", &[state.fragments.len(), 2], &fragments)?;
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------------------

struct Contents {
    meta: RunMeta,
    mesh: MeshData,
    steps: Vec<StepRecord>,
    final_state: FinalState,
    checkpoint_every: usize,
}

/// The first bytes of an HDF5 file without user block.
const HDF5_SIGNATURE: &[u8; 8] = b"\x89HDF\r\n\x1a\n";

pub(crate) fn open_for_reading(path: &Path) -> Result<File, ResultsError> {
    match fs::metadata(path) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Err(ResultsError::NotFound {
                path: path.to_owned(),
            });
        }
        Err(e) => {
            return Err(ResultsError::Io {
                path: path.to_owned(),
                source: e,
            });
        }
        Ok(m) if m.is_dir() => {
            return Err(ResultsError::NotHdf5 {
                path: path.to_owned(),
                reason: "it is a directory".to_owned(),
            });
        }
        Ok(_) => {}
    }
    // No HDF5 file locking: the file at `path` is never modified in place (checkpoints
    // replace it by an atomic rename), so a reader cannot see a half-written file, and
    // HDF5's locks would only make concurrent readers in one process fail spuriously.
    File::with_options()
        .with_fapl(|p| p.file_locking(false))
        .open(path)
        .map_err(|e| {
            let mut head = [0u8; 8];
            let signed = fs::File::open(path)
                .and_then(|mut f| io::Read::read_exact(&mut f, &mut head))
                .is_ok()
                && &head == HDF5_SIGNATURE;
            let reason = if signed {
                format!("HDF5 signature present but the file cannot be opened: {e}")
            } else {
                "no HDF5 signature at the start of the file".to_owned()
            };
            ResultsError::NotHdf5 {
                path: path.to_owned(),
                reason,
            }
        })
}

fn read_contents(path: &Path) -> Result<Contents, ResultsError> {
    let file = open_for_reading(path)?;
    let bad = |reason: String| ResultsError::BadLayout {
        path: path.to_owned(),
        reason,
    };
    read_layout(&file).map_err(bad)
}

/// Reads everything; errors are messages naming the dataset or attribute at fault.
fn read_layout(file: &File) -> Result<Contents, String> {
    let version: u32 = get_attr(file, "format_version")?;
    if version != FORMAT_VERSION {
        return Err(format!(
            "format_version {version}, this program reads version {FORMAT_VERSION}"
        ));
    }
    let dim: u32 = get_attr(file, "dim")?;
    if dim != 2 && dim != 3 {
        return Err(format!("attribute dim = {dim}, expected 2 or 3"));
    }
    let d = dim as usize;

    // Extras are the root attributes not written from a named field, in creation order.
    let names = file
        .attr_names_by(hdf5::IndexType::CreationOrder, IterationOrder::Increasing)
        .or_else(|_| file.attr_names())
        .map_err(|e| format!("cannot list root attributes: {e}"))?;
    let mut extra = Vec::new();
    for name in names
        .into_iter()
        .filter(|n| !RESERVED_ATTRIBUTES.contains(&n.as_str()))
    {
        let value = get_str(file, &name)?;
        extra.push((name, value));
    }
    let meta = RunMeta {
        problem: get_str(file, "problem")?,
        solver: get_str(file, "solver")?,
        seed: get_attr(file, "seed")?,
        xi: get_attr(file, "xi")?,
        delta: get_attr(file, "delta")?,
        version: get_str(file, "version")?,
        dim,
        config_toml: get_str(file, "config")?,
        algorithm: get_str(file, "algorithm")?,
        extra,
    };
    let status = get_str(file, "status")?;
    let checkpoint_every: u64 = get_attr(file, "checkpoint_every")?;

    let g = get_group(file, "mesh")?;
    let (nuclei, p) = get_vectors(&g, "nuclei", None, d)?;
    let (cell_measure, _) = get_data::<f64>(&g, "cell_measure", &[Some(p)])?;
    let (bonds, s) = get_data::<u32>(&g, "bonds", &[None, Some(2)])?;
    let bonds: Vec<[u32; 2]> = bonds.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    let b = s[0];
    if let Some(bad) = bonds
        .iter()
        .find(|x| x[0] as usize >= p || x[1] as usize >= p)
    {
        return Err(format!("/mesh/bonds: bond {bad:?} names a particle >= {p}"));
    }
    let (facet_measure, _) = get_data::<f64>(&g, "facet_measure", &[Some(b)])?;
    let (facet_centroid, _) = get_vectors(&g, "facet_centroid", Some(b), d)?;
    let (facet_normal, _) = get_vectors(&g, "facet_normal", Some(b), d)?;
    let strength_factor = match g.link_exists("strength_factor") {
        true => get_data::<f64>(&g, "strength_factor", &[Some(b)])?.0,
        false => Vec::new(),
    };
    let mesh = MeshData {
        nuclei,
        cell_measure,
        bonds,
        facet_measure,
        facet_centroid,
        facet_normal,
        strength_factor,
    };

    let steps = read_steps(&get_group(file, "steps")?)?;

    let g = get_group(file, "final")?;
    let (displacement, _) = get_data::<f64>(&g, "displacement", &[Some(p), None])?;
    let (broken, _) = get_data::<u8>(&g, "broken", &[Some(b)])?;
    let (fragments, _) = get_data::<u32>(&g, "fragments", &[None, Some(2)])?;
    let fragments = fragments.chunks_exact(2).map(|c| (c[0], c[1])).collect();
    let final_state = FinalState {
        displacement,
        broken,
        status,
        fragments,
    };

    Ok(Contents {
        meta,
        mesh,
        steps,
        final_state,
        checkpoint_every: usize::try_from(checkpoint_every).unwrap_or(usize::MAX),
    })
}

/// The `/steps` records; the time split of a step (`update_time`, `criterion_time`,
/// `step_time`) reads as 0 from files written without it.
fn read_steps(g: &Group) -> Result<Vec<StepRecord>, String> {
    let (broken_bond, s) = get_data::<u32>(g, "broken_bond", &[None])?;
    let n = Some(s[0]);
    let (load_factor, _) = get_data::<f64>(g, "load_factor", &[n])?;
    let (force, _) = get_data::<f64>(g, "force", &[n])?;
    let (displacement, _) = get_data::<f64>(g, "displacement", &[n])?;
    let (iterations, _) = get_data::<u32>(g, "iterations", &[n])?;
    let (solve_time, _) = get_data::<f64>(g, "solve_time", &[n])?;
    let (rel_residual, _) = get_data::<f64>(g, "rel_residual", &[n])?;
    let (n_broken, _) = get_data::<u32>(g, "n_broken", &[n])?;
    let timing = |name: &str| -> Result<Vec<f64>, String> {
        if g.link_exists(name) {
            Ok(get_data::<f64>(g, name, &[n])?.0)
        } else {
            Ok(vec![0.0; s[0]])
        }
    };
    let (update_time, criterion_time, step_time) = (
        timing("update_time")?,
        timing("criterion_time")?,
        timing("step_time")?,
    );
    Ok((0..s[0])
        .map(|i| StepRecord {
            broken_bond: broken_bond[i],
            load_factor: load_factor[i],
            force: force[i],
            displacement: displacement[i],
            iterations: iterations[i],
            solve_time: solve_time[i],
            rel_residual: rel_residual[i],
            n_broken: n_broken[i],
            update_time: update_time[i],
            criterion_time: criterion_time[i],
            step_time: step_time[i],
        })
        .collect())
}

pub(crate) fn get_attr<T: H5Type>(file: &File, name: &str) -> Result<T, String> {
    file.attr(name)
        .and_then(|a| a.read_scalar::<T>())
        .map_err(|e| format!("root attribute {name:?}: {e}"))
}

pub(crate) fn get_str(file: &File, name: &str) -> Result<String, String> {
    get_attr::<VarLenUnicode>(file, name).map(|s| s.as_str().to_owned())
}

fn get_group(file: &File, name: &str) -> Result<Group, String> {
    file.group(name).map_err(|e| format!("group /{name}: {e}"))
}

/// Reads a dataset whose shape must match `shape` (`None`: any extent), returning the data
/// in row-major order and the actual shape.
pub(crate) fn get_data<T: H5Type>(
    g: &Group,
    name: &str,
    shape: &[Option<usize>],
) -> Result<(Vec<T>, Vec<usize>), String> {
    let path = format!("{}/{name}", g.name());
    let ds = g
        .dataset(name)
        .map_err(|e| format!("dataset {path}: {e}"))?;
    let actual = ds.shape();
    let fits = actual.len() == shape.len()
        && actual
            .iter()
            .zip(shape)
            .all(|(a, s)| s.is_none_or(|s| s == *a));
    if !fits {
        let expected: Vec<String> = shape
            .iter()
            .map(|s| s.map_or("*".to_owned(), |s| s.to_string()))
            .collect();
        return Err(format!(
            "dataset {path} has shape {actual:?}, expected [{}]",
            expected.join(", ")
        ));
    }
    if actual.iter().product::<usize>() == 0 {
        return Ok((Vec::new(), actual));
    }
    let data = ds
        .read_raw::<T>()
        .map_err(|e| format!("dataset {path}: {e}"))?;
    Ok((data, actual))
}

/// Reads a `[n, dim]` dataset into 3-vectors padded with zeros; returns them and `n`.
fn get_vectors(
    g: &Group,
    name: &str,
    n: Option<usize>,
    dim: usize,
) -> Result<(Vec<[f64; 3]>, usize), String> {
    let (data, shape) = get_data::<f64>(g, name, &[n, Some(dim)])?;
    let v = data
        .chunks_exact(dim)
        .map(|c| {
            let mut x = [0.0; 3];
            x[..dim].copy_from_slice(c);
            x
        })
        .collect();
    Ok((v, shape[0]))
}
