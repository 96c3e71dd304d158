//! The error type of the library: what failed in building a problem, running it or
//! writing its results, with the file, step or field concerned named in the message.
//!
//! Errors of the other crates keep their own type inside a variant ([`ConfigError`],
//! [`MeshError`], [`FemError`], [`SolveError`], [`ResultsError`], [`MtxError`]), so a
//! caller can match on the cause; the variant's message adds the context (which system
//! was being solved, which file was being resumed).

use std::io;
use std::path::PathBuf;

use beam_fem::FemError;
use krylov_recycle::SolveError;
use krylov_recycle::mtx::MtxError;
use lattice_mesh::MeshError;

use crate::config::ConfigError;
use crate::results::ResultsError;

/// Why a problem could not be built, run or written.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    /// An invalid configuration value, an unreadable configuration file or an unknown
    /// built-in problem.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The lattice could not be generated from the configured box.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// The beam model, the dof map or the material calibration could not be built.
    #[error(transparent)]
    Model(#[from] FemError),
    /// A boundary condition whose selection matches no particle of the lattice.
    #[error("boundary[{index}]: the selection {selection} matches no particle")]
    EmptySelection {
        /// Index of the condition in `boundary`.
        index: usize,
        /// The selection, as written in the configuration (debug form).
        selection: String,
    },
    /// The notches cut the lattice into several pieces.
    #[error(
        "notch: the notches cut the lattice into {} pieces of {sizes:?} particles; a notch \
         must leave the specimen in one piece",
        sizes.len()
    )]
    NotchSplitsLattice {
        /// Particles per piece, largest first.
        sizes: Vec<usize>,
    },
    /// The `[geometry]` shape holds no nucleus of the box lattice.
    #[error(
        "geometry: the shape holds none of the {particles} nuclei of the box; check its \
         coordinates against the box [0, cells·h]"
    )]
    EmptyShape {
        /// Particles of the box lattice.
        particles: usize,
    },
    /// The `[geometry]` shape leaves the lattice in several pieces.
    #[error(
        "geometry: the shape leaves the lattice in {} pieces of {sizes:?} particles; a \
         specimen must be one piece (a neck narrower than a cell parts it)",
        sizes.len()
    )]
    ShapeSplitsLattice {
        /// Particles per piece, largest first.
        sizes: Vec<usize>,
    },
    /// The Dirichlet conditions leave a rigid-body motion of the specimen free.
    #[error(
        "boundary: the conditions leave {free} of the {modes} rigid-body motions free \
         ({what}); K would be singular: prescribe more dofs"
    )]
    FreeRigidModes {
        /// Motions not fixed (the rank deficiency).
        free: usize,
        /// Rigid-body motions of the dimension (3 in 2D, 6 in 3D).
        modes: usize,
        /// The free motions, named when a single one is unconstrained.
        what: String,
    },
    /// A solver name that is none of [`crate::run::SolverChoice::NAMES`].
    #[error(
        "unknown solver `{name}` (expected one of {})",
        crate::run::SolverChoice::NAMES
    )]
    UnknownSolver {
        /// The name given.
        name: String,
    },
    /// Run options that cannot be used together or a value out of range.
    #[error("{0}")]
    InvalidOptions(String),
    /// A solver parameter (`--tol`, `--xi`, `--delta`, ...) outside its range, as checked
    /// by [`krylov_recycle::Params::validate`].
    #[error(transparent)]
    InvalidParameter(#[from] krylov_recycle::ParamError),
    /// The output path cannot take the result file (checked before any computation).
    #[error("output {}: {reason}", path.display())]
    Output {
        /// The result file path.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A linear solve or a preconditioner (re)build of the sequence failed.
    #[error("{context}: {source}")]
    Solver {
        /// What was being solved or built, e.g. `solving system 12`.
        context: String,
        /// The solver's error.
        source: SolveError,
    },
    /// The decomposed solver failed (`dd`).
    #[error("{context}: {source}")]
    Decomposed {
        /// What was being solved, e.g. `solving system 12`.
        context: String,
        /// The decomposed solver's error.
        source: krylov_recycle::dd::DdError,
    },
    /// A factor did not fit in the memory this process may use.
    #[error(
        "{context}: {source}; the process may not use that much memory (RLIMIT_AS, the \
         cgroup's memory.max or the machine's memory): use `--solver srks-adaptive`, which \
         keeps no factor, or fewer cells (`--cells`)"
    )]
    OutOfMemory {
        /// What was being solved or built.
        context: String,
        /// The solver's error, [`SolveError::OutOfMemory`].
        source: SolveError,
    },
    /// The symbolic analysis of the Cholesky factor failed.
    #[error("symbolic analysis ({ordering}): {message}")]
    Analysis {
        /// The fill-reducing ordering analysed.
        ordering: String,
        /// What the analysis reported.
        message: String,
    },
    /// Writing or reading the result file failed.
    #[error(transparent)]
    Results(#[from] ResultsError),
    /// The result file to resume cannot be opened as a result file.
    #[error("cannot resume {}: {source}", path.display())]
    Resume {
        /// The result file path.
        path: PathBuf,
        /// Why it cannot be read.
        source: ResultsError,
    },
    /// The result file to resume is readable but its run cannot be continued.
    #[error("{}: {reason}", path.display())]
    StoredRun {
        /// The result file path.
        path: PathBuf,
        /// What is wrong with the stored run.
        reason: String,
    },
    /// A file or directory of `--dump-systems` cannot be written.
    #[error("{what} {}: {source}", path.display())]
    Io {
        /// What was being done, e.g. `cannot write`.
        what: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// A Matrix Market file of `--dump-systems` cannot be written.
    #[error(transparent)]
    Dump(#[from] MtxError),
}

impl DriverError {
    /// A [`DriverError::Solver`] with its context ([`DriverError::OutOfMemory`] when a
    /// factor could not be allocated).
    pub(crate) fn decomposed(
        context: impl Into<String>,
    ) -> impl FnOnce(krylov_recycle::dd::DdError) -> Self {
        let context = context.into();
        move |source| Self::Decomposed { context, source }
    }

    pub(crate) fn solver(context: impl Into<String>) -> impl FnOnce(SolveError) -> Self {
        let context = context.into();
        move |source| match source {
            SolveError::OutOfMemory { .. } => Self::OutOfMemory { context, source },
            source => Self::Solver { context, source },
        }
    }
}
