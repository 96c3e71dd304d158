//! Euler-Bernoulli beam lattices (paper section 2.1, eq. \[1\]).
//!
//! Particles are rigid; every pair of neighbours (a [`lattice_mesh::Bond`]) is joined by an
//! Euler-Bernoulli beam running between the two nuclei. This crate turns a
//! [`lattice_mesh::Lattice`] and a [`Material`] into
//!
//! * a [`BeamModel`]: per-bond closed-form element stiffness in global axes
//!   ([`element`], sections in [`section`]);
//! * a [`DofMap`] eliminating prescribed dofs ([`dirichlet`]);
//! * the free-dof stiffness in CSR with a pattern that never changes when bonds break,
//!   the unit elastic load `f = −K_fp·u_p`, and the [`SymBlock`] change of a bond removal
//!   (paper section 2.2.2, step 5) ([`assembly`]); the matrix and change types are
//!   those of [`cholesky_updown`], which the solvers read;
//! * bond strains and relative rotations, the breaking criterion of eq. \[1\] and the
//!   elastic-prediction search `α_min` (paper section 2.2.2, step 3) ([`criterion`]);
//! * bounds on how far a bond's strain and relative rotation move per unit energy of a
//!   displacement change, over the beams of its patch ([`patch`]);
//! * per-bond random factors on the breaking thresholds, uniform or Weibull of unit mean
//!   ([`strength`]);
//! * a calibration of `(E_b, inertia_factor)` against macroscopic `(E, ν)` from a
//!   simulated uniaxial tension test ([`calibration`]), using the sparse Cholesky factor of
//!   [`cholesky_updown`].
//!
//! Dof order per particle: 2D `(ux, uy, θz)`, 3D `(ux, uy, uz, θx, θy, θz)`; the global
//! dof of local dof `a` of particle `p` is `p·dpp + a`.
//!
//! # Example
//!
//! ```
//! use beam_fem::{assemble, load_vector, BeamModel, DofMap, Material, Prescribed};
//! use lattice_mesh::{Bond, Lattice};
//!
//! // Two particles, one beam of length 1 along x, in 2D.
//! let lattice = Lattice {
//!     dim: 2,
//!     extent: [2.0, 1.0, 0.0],
//!     nuclei: vec![[0.5, 0.5, 0.0], [1.5, 0.5, 0.0]],
//!     cell_measure: vec![1.0, 1.0],
//!     boundary: vec![0, 0],
//!     bonds: vec![Bond {
//!         i: 0,
//!         j: 1,
//!         length: 1.0,
//!         facet_measure: 1.0,
//!         facet_centroid: [1.0, 0.5, 0.0],
//!         normal: [1.0, 0.0, 0.0],
//!     }],
//! };
//! let material = Material {
//!     young: 1.0,
//!     inertia_factor: 1.0,
//!     eps_cr: 1e-3,
//!     theta_cr: 1e-2,
//!     thickness: 1.0,
//! };
//! let model = BeamModel::new(&lattice, &material)?;
//! // Clamp particle 0, pull particle 1 by 0.1 along x.
//! let mut bc: Vec<Prescribed> = (0..3)
//!     .map(|a| Prescribed { particle: 0, local_dof: a, value: 0.0 })
//!     .collect();
//! bc.push(Prescribed { particle: 1, local_dof: 0, value: 0.1 });
//! let dofs = DofMap::new(lattice.len(), 2, &bc)?;
//! let intact = vec![true; lattice.bonds.len()];
//! let k = assemble(&model, &dofs, &intact);
//! assert_eq!(k.nrows, 2); // uy and θz of particle 1
//! let f = load_vector(&model, &dofs, &intact);
//! assert!(f.iter().all(|v| v.abs() < 1e-15)); // axial pull: no transverse load
//! # Ok::<(), beam_fem::FemError>(())
//! ```
//!
//! # References
//!
//! * S. Gavoille, A. Delaplace, C. Rey (2009), "Application of a recycling Krylov subspace
//!   strategy for discrete element method applied to brittle crack problems", European
//!   Journal of Computational Mechanics 18, 647–667, DOI 10.3166/EJCM.18.647-667:
//!   section 2.1 (model, eq. \[1\]), 2.2 (elastic prediction), 2.3 and Table 1 (sizes).
//! * J. S. Przemieniecki (1968), *Theory of Matrix Structural Analysis*, McGraw-Hill,
//!   chapter 5 (beam element stiffness).
//! * W. McGuire, R. H. Gallagher, R. D. Ziemian (2000), *Matrix Structural Analysis*,
//!   2nd ed., Wiley, ch. 4 (12×12 space-frame element).

use serde::{Deserialize, Serialize};

pub mod assembly;
pub mod calibration;
pub mod criterion;
pub mod dirichlet;
pub mod element;
pub mod model;
pub mod patch;
pub mod section;
pub mod strength;

pub use assembly::{
    assemble, assemble_rows, bond_removal, element_forces, full_nnz, load_vector,
    stiffness_diagonal,
};
pub use cholesky_updown::{CsrMatrix, SymBlock};
pub use criterion::{
    AxialRule, BondKinematics, CriterionMode, KinematicSensitivity, PaperCriterion,
    bond_kinematics, bond_kinematics_free, critical_factors, kinematic_sensitivity,
};
pub use dirichlet::full_displacement;
pub use element::BeamElement;
pub use model::{BeamModel, BeamOptions, Neighbour};
pub use patch::{Patch, patch_sensitivity};
pub use strength::{StrengthLaw, strength_factors};

/// Beam material, the same for all beams (paper 2.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Beam Young's modulus E_b.
    pub young: f64,
    /// Multiplier on the section's second moment of area (see the section docs).
    pub inertia_factor: f64,
    /// Critical longitudinal strain ε_cr of eq. \[1\].
    pub eps_cr: f64,
    /// Critical relative rotation θ_cr of eq. \[1\].
    pub theta_cr: f64,
    /// Out-of-plane thickness used for 2D sections.
    pub thickness: f64,
}

impl Material {
    /// Checks that every field is usable.
    ///
    /// # Errors
    ///
    /// [`FemError::InvalidMaterial`] when `young`, `inertia_factor` or `thickness` is not a
    /// positive finite number, or when `eps_cr` / `theta_cr` is not positive (`+∞` is
    /// accepted for the critical values: it switches that term of eq. \[1\] off).
    pub fn validate(&self) -> Result<(), FemError> {
        let finite_positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(FemError::InvalidMaterial(format!(
                    "{name} must be positive and finite, got {v}"
                )))
            }
        };
        finite_positive("young", self.young)?;
        finite_positive("inertia_factor", self.inertia_factor)?;
        finite_positive("thickness", self.thickness)?;
        for (name, v) in [("eps_cr", self.eps_cr), ("theta_cr", self.theta_cr)] {
            if v.is_nan() || v <= 0.0 {
                return Err(FemError::InvalidMaterial(format!(
                    "{name} must be positive (or +inf), got {v}"
                )));
            }
        }
        Ok(())
    }
}

/// One prescribed dof: particle, local dof (0..3 in 2D: u, v, θ; 0..6 in 3D:
/// ux, uy, uz, θx, θy, θz) and the value it takes under the unit load.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Prescribed {
    pub particle: u32,
    pub local_dof: u8,
    pub value: f64,
}

/// Numbering of dofs: `dofs_per_particle` per particle, global dof g = p·dpp + local;
/// prescribed dofs are eliminated, the others numbered 0..n_free in increasing g.
#[derive(Debug, Clone, PartialEq)]
pub struct DofMap {
    pub dofs_per_particle: usize,
    /// For each global dof: `Some(free index)` or `None` if prescribed.
    pub free_index: Vec<Option<u32>>,
    /// Prescribed value per global dof (0 for free dofs).
    pub prescribed_value: Vec<f64>,
    pub n_free: usize,
}

/// A pluggable breaking rule evaluated from the bond's strain and relative rotation.
pub trait BreakingCriterion: Send + Sync {
    /// P_ij for the given longitudinal strain and relative-rotation magnitude.
    fn value(&self, strain: f64, rotation: f64) -> f64;
    /// The λ > 0 such that the bond breaks exactly under λ·(this load); `f64::INFINITY`
    /// when no positive λ exists.
    fn critical_factor(&self, strain: f64, rotation: f64) -> f64;
}

/// Why a model, a dof map, a solve or a calibration could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FemError {
    #[error("invalid material: {0}")]
    InvalidMaterial(String),
    #[error("invalid lattice: {0}")]
    InvalidLattice(String),
    #[error("invalid prescribed dofs: {0}")]
    InvalidPrescription(String),
    #[error("linear solve failed: {0}")]
    Solver(String),
    #[error("calibration failed: {0}")]
    Calibration(String),
}

/// Dofs per particle for a dimension: 3 in 2D, 6 in 3D.
///
/// # Panics
///
/// If `dim` is neither 2 nor 3.
#[track_caller]
pub fn dofs_per_particle(dim: usize) -> usize {
    match dim {
        2 => 3,
        3 => 6,
        _ => panic!("dimension must be 2 or 3, got {dim}"),
    }
}
