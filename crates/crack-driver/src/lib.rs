//! Quasi-static brittle fracture of random beam lattices (Gavoille, Delaplace & Rey 2009).
//!
//! This crate ties the lattice generator ([`lattice_mesh`]), the beam mechanics
//! ([`beam_fem`]) and the sequence solvers ([`krylov_recycle`]) into the runs users make:
//! the elastic-prediction and monotonic loading algorithms (paper 2.2), the benchmark
//! problems P0, PA and PB (paper 2.3), HDF5 result files and the `crack` CLI.
//!
//! - [`config`]: problems, materials, boundary conditions, loading (TOML).
//! - [`model`]: a configured lattice with its free-dof system.
//! - [`connectivity`]: incremental detection of fragments cut off by a break.
//! - [`run`]: the loading algorithms and the run loop.
//! - [`ensemble`]: one run per lattice seed of a range, and the statistics of their peak
//!   forces.
//! - [`size_effect`]: ensembles of geometrically similar specimens of several depths, and
//!   Bažant's size-effect law fitted to their nominal strengths.
//! - [`rigid`]: whether the Dirichlet conditions fix every rigid-body motion.
//! - [`certify`]: certified early stopping of the elastic-prediction solves.
//! - [`results`]: the HDF5 result file, crash-safe checkpoints and resume.
//! - [`error`]: [`error::DriverError`], what failed in building, running or writing a run.
//! - [`vtk`], [`plot`]: ParaView files and PNG figures of result files; [`facets`]: the
//!   crack facets they draw, as polygons.
//!
//! # References
//! S. Gavoille, A. Delaplace, C. Rey, "Application of a recycling Krylov subspace strategy
//! for discrete element method applied to brittle crack problems", European Journal of
//! Computational Mechanics 18 (2009) 647–667, doi:10.3166/ejcm.18.647-667.

pub mod certify;
pub mod config;
pub mod connectivity;
pub mod ensemble;
pub mod error;
pub mod facets;
pub mod model;
#[cfg(feature = "mpi")]
pub mod mpi_exchange;
pub mod plot;
pub mod results;
pub mod rigid;
pub mod run;
pub mod size_effect;
pub mod vtk;
