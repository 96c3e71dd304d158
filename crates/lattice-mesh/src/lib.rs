//! Grid-supported random Voronoi lattices in 2D and 3D (paper section 2.1).
//!
//! The discrete model of Gavoille, Delaplace & Rey (EJCM 18, 2009, section 2.1) represents
//! the material as rigid Voronoi particles joined by Euler–Bernoulli beams. The mesh is
//! built in two steps, which this crate implements:
//!
//! 1. one nucleus is drawn at random in each cell of a regular grid of `nx × ny (× nz)`
//!    square cells of side `h` — the *grid support* algorithm of Moukarzel & Herrmann
//!    (1992), which keeps the particle density uniform and makes the particles touching a
//!    box side easy to find for boundary conditions;
//! 2. the Voronoi tessellation of the nuclei is clipped to the box; two particles are
//!    bonded when their cells share a facet of positive measure (an edge in 2D, a polygon
//!    in 3D).
//!
//! [`generate`] returns a [`Lattice`] with, per particle, the nucleus, the cell
//! area/volume and the box sides the cell touches, and per bond the nucleus distance, the
//! facet measure, centroid and unit normal — what a beam or interface model needs. The
//! mean number of bonds per particle of interior cells is ≈ 6.0 in 2D and ≈ 15.4 in 3D
//! for disorder 1 (the paper quotes ≈ 6 and ≈ 16, section 2.3).
//!
//! Backends: 2D uses `voronator` (Delaunay dual), 3D uses `meshless_voronoi`; the latter's
//! 2D mode is available through [`generate_with`] and [`Backend::Meshless`] and is used as
//! an independent check of the former.
//!
//! The facet polygons themselves are not kept (in 3D about 130 bytes more per bond);
//! [`facet_polygons`] computes those of any set of bonds from the nuclei and the box.
//!
//! Facets whose measure is at most [`FACET_TOLERANCE`]` · h^(dim−1)` are point contacts
//! (e.g. diagonal neighbours of a regular grid, where four cells meet at a corner) and
//! give no bond.
//!
//! # References
//!
//! - C. Moukarzel, H. J. Herrmann, "A vectorizable random lattice", J. Stat. Phys. 68
//!   (1992) 911–923.
//! - S. Gavoille, A. Delaplace, C. Rey, "Application of a recycling Krylov subspace
//!   strategy for discrete element method applied to brittle crack problems", European
//!   Journal of Computational Mechanics 18 (2009), section 2.1 (mesh) and section 2.3
//!   (reference meshes P0 64×64, PA 800×100, PB 40×40×40).
//!
//! # Example
//!
//! ```
//! use lattice_mesh::{generate, BoxSpec, Face};
//!
//! let spec = BoxSpec { dim: 2, cells: [8, 4, 0], h: 1.0, disorder: 1.0, seed: 42 };
//! let lattice = generate(&spec)?;
//! assert_eq!(lattice.len(), 32);
//! let area: f64 = lattice.cell_measure.iter().sum();
//! assert!((area - 32.0).abs() < 1e-9);
//! assert!(lattice.face_particles(Face::XMin).len() >= 4);
//! # Ok::<(), lattice_mesh::MeshError>(())
//! ```

mod lattice;
mod meshless;
mod nuclei;
mod polygons;
mod shape;
mod spec;
mod voronoi2d;

pub use lattice::FACET_TOLERANCE;
pub use polygons::facet_polygons;
pub use shape::{Primitive, Shape, segment_distance};
pub use spec::H_RANGE;

use serde::{Deserialize, Serialize};

/// One face of the box; `XMin` is the face x = 0, `XMax` the face x = nx·h, etc.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Face {
    XMin,
    XMax,
    YMin,
    YMax,
    ZMin,
    ZMax,
}

/// What to generate: a box of `cells[0] × cells[1] (× cells[2])` square cells of side `h`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxSpec {
    /// 2 or 3.
    pub dim: usize,
    /// Cells per axis; `cells[2]` is ignored in 2D.
    pub cells: [u32; 3],
    /// Cell side length.
    pub h: f64,
    /// 0 = regular grid (nucleus at cell centre), 1 = nucleus anywhere in the cell.
    pub disorder: f64,
    pub seed: u64,
}

/// A bond between neighbouring particles `i < j` sharing a Voronoi facet.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bond {
    pub i: u32,
    pub j: u32,
    /// Distance between the two nuclei.
    pub length: f64,
    /// Edge length (2D) or face area (3D) of the shared facet.
    pub facet_measure: f64,
    /// Centroid of the shared facet (z = 0 in 2D).
    pub facet_centroid: [f64; 3],
    /// Unit normal of the facet, oriented from i to j.
    pub normal: [f64; 3],
}

/// The generated lattice. Coordinates are stored as `[f64; 3]` with z = 0 in 2D.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lattice {
    pub dim: usize,
    /// Box size per axis (`cells[d] as f64 * h`); `extent[2] = 0` in 2D.
    pub extent: [f64; 3],
    pub nuclei: Vec<[f64; 3]>,
    /// Cell area (2D) or volume (3D).
    pub cell_measure: Vec<f64>,
    /// Bit mask of the box faces each cell touches: bit `Face as u8`.
    pub boundary: Vec<u8>,
    /// Sorted by (i, j), i < j, no duplicates.
    pub bonds: Vec<Bond>,
}

impl Lattice {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.nuclei.len()
    }

    /// Mean number of bonds per particle, `2 · bonds / particles` (0 if empty).
    pub fn mean_connectivity(&self) -> f64 {
        if self.is_empty() {
            0.0
        } else {
            2.0 * self.bonds.len() as f64 / self.len() as f64
        }
    }

    /// Number of bonds of each particle.
    pub fn degrees(&self) -> Vec<u32> {
        let mut deg = vec![0u32; self.len()];
        for b in &self.bonds {
            deg[b.i as usize] += 1;
            deg[b.j as usize] += 1;
        }
        deg
    }

    /// Whether the lattice has no particle (never the case for a generated one).
    pub fn is_empty(&self) -> bool {
        self.nuclei.is_empty()
    }

    /// Indices (ascending) of the particles whose cell touches `face`.
    pub fn face_particles(&self, face: Face) -> Vec<u32> {
        let bit = 1u8 << (face as u8);
        (0..self.len() as u32)
            .filter(|&p| self.boundary[p as usize] & bit != 0)
            .collect()
    }
}

/// Why a lattice could not be generated.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MeshError {
    #[error("invalid mesh specification: {0}")]
    InvalidSpec(String),
    #[error("Voronoi tessellation failed: {0}")]
    Tessellation(String),
}

/// Which Voronoi library tessellates the nuclei.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Backend {
    /// `voronator` (Delaunay triangulation and its dual); 2D only. The default in 2D.
    /// A box one cell thick (`cells[0]` or `cells[1]` equal to 1) is passed to
    /// [`Backend::Meshless`], because voronator's far helper points would intrude into it.
    Voronator,
    /// `meshless_voronoi` (cell-by-cell clipping, exact predicates); 2D and 3D. The
    /// default in 3D.
    Meshless,
}

impl Backend {
    /// The backend [`generate`] uses for dimension `dim`.
    pub fn default_for(dim: usize) -> Self {
        if dim == 2 {
            Backend::Voronator
        } else {
            Backend::Meshless
        }
    }
}

/// Generates the lattice described by `spec`, with the default backend for its dimension.
///
/// Particle `p` is the cell `p = ix + nx·(iy + ny·iz)` (x fastest). The same `spec`
/// (seed included) gives the same lattice bit for bit.
///
/// # Errors
///
/// - [`MeshError::InvalidSpec`] if `spec` fails [`BoxSpec::validate`] (bad `dim`, `h`,
///   `cells` or `disorder`, or too many particles for a `u32` index);
/// - [`MeshError::Tessellation`] if the Voronoi library fails or returns an inconsistent
///   tessellation (cell measures not summing to the box measure, invalid facets).
///
/// # Example
///
/// ```
/// use lattice_mesh::{generate, BoxSpec};
///
/// // Disorder 0: the regular square grid, 4-connected.
/// let spec = BoxSpec { dim: 2, cells: [3, 2, 0], h: 0.5, disorder: 0.0, seed: 0 };
/// let lattice = generate(&spec)?;
/// assert_eq!(lattice.bonds.len(), 3 * 1 + 2 * 2);
/// assert!(lattice.bonds.iter().all(|b| (b.length - 0.5).abs() < 1e-12));
/// # Ok::<(), lattice_mesh::MeshError>(())
/// ```
pub fn generate(spec: &BoxSpec) -> Result<Lattice, MeshError> {
    generate_with(spec, Backend::default_for(spec.dim))
}

/// The nuclei of the lattice of `spec` (those [`generate`] tessellates), without the
/// tessellation: what the facets of a lattice cut from the box by a [`Shape`] are
/// recomputed with.
///
/// # Errors
/// [`MeshError::InvalidSpec`] if `spec` fails [`BoxSpec::validate`].
pub fn box_nuclei(spec: &BoxSpec) -> Result<Vec<[f64; 3]>, MeshError> {
    let count = spec.validate()?;
    Ok(nuclei::grid_nuclei(spec, count))
}

/// Like [`generate`], with an explicit tessellation backend.
///
/// # Errors
///
/// As [`generate`]; also [`MeshError::InvalidSpec`] for [`Backend::Voronator`] with
/// `dim = 3`.
pub fn generate_with(spec: &BoxSpec, backend: Backend) -> Result<Lattice, MeshError> {
    let count = spec.validate()?;
    let nuclei = nuclei::grid_nuclei(spec, count);
    let raw = match backend {
        Backend::Voronator if spec.dim != 2 => {
            return Err(MeshError::InvalidSpec(format!(
                "dim = {}: the voronator backend is 2D only",
                spec.dim
            )));
        }
        Backend::Voronator => voronoi2d::tessellate(spec, &nuclei)?,
        Backend::Meshless => meshless::tessellate(spec, &nuclei)?,
    };
    lattice::assemble(spec, nuclei, raw)
}
