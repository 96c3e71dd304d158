//! Domain decomposition for sequences of SPD systems: the primal Schur complement
//! (iterative substructuring) solved by CG on the interface, with local direct factors
//! that follow each change by up/downdates, and the paper's recycling on the interface
//! problem.
//!
//! The dofs are split into the interiors `I_s` of `p` parts and an interface `Γ`
//! ([`Decomposition`]). Eliminating the interiors leaves
//!
//! ```text
//! S x = b,   S = K_ΓΓ − Σ_s K_ΓI_s K_II_s⁻¹ K_I_sΓ,   b = f_Γ − Σ_s K_ΓI_s K_II_s⁻¹ f_I_s,
//! u_I_s = K_II_s⁻¹ (f_I_s − K_I_sΓ x),
//! ```
//!
//! and with exact interior solves the residual of `K u = f` is that of `S x = b` on the
//! interface rows, so CG on `S` stopped at `‖b − S x‖ ≤ tol·‖f‖` gives
//! `‖f − K u‖ ≤ tol·‖f‖`. Each product `S x` costs one forward and one backward solve
//! with every interior factor ([`Subdomain`]), done by the rank holding the part, and
//! one sum over the ranks ([`Exchange`]); interface vectors are held whole by every
//! rank.
//!
//! The recycling is that of Gavoille, Delaplace & Rey (2009), §3.3, on `S`: the
//! converged Ritz vectors `C` of the first interface solve (preconditioned with the
//! diagonal of `K⁰_ΓΓ`) give the augmented-CG projector of Algorithm 2 for every later
//! system, and `CᵀS`, `CᵀSC` follow each change explicitly (§3.3.2) without any product
//! with `S`. A change `ΔK = E B Eᵀ` confined to one part changes `S` by a term of the
//! same rank: with `B = V Λ Vᵀ` (rank `q`), `E' = E V`,
//!
//! ```text
//! ΔS = Wᵀ G W,   W = E'_Γ − K_ΓI K_II⁻¹ E'_I,   G = (Λ⁻¹ + E'_Iᵀ K_II⁻¹ E'_I)⁻¹,
//! ```
//!
//! (Woodbury on `K_II + E'_I Λ E'_Iᵀ`), so the update costs `q` sparse solves with the
//! part's factor and `O(r·q·|Γ|)` for the projector.
//!
//! # Example
//! Two parts of a spring network, one spring removed after the other.
//! ```
//! use krylov_recycle::dd::{Decomposition, DdSolver};
//! use krylov_recycle::{cholesky_updown::synthetic, Params};
//!
//! let net = synthetic::spring_network_2d(12, 10, 1);
//! let mut k = net.matrix.clone();
//! let decomposition = Decomposition::metis(&k, 2)?;
//! let mut dd = DdSolver::from_matrix(&k, decomposition, Params::default())?;
//! let f = vec![1.0; k.nrows];
//! let mut u = vec![0.0; k.nrows];
//! let first = dd.solve_global(&f, &mut u)?;
//! assert!(first.rel_residual < 1e-8);
//! for e in [3, 40, 77] {
//!     let removal = synthetic::removal(&net.elements[e]);
//!     synthetic::add_block(&mut k, &removal, 1.0);
//!     dd.apply_change(&removal)?;
//!     let info = dd.solve_global(&f, &mut u)?;
//!     assert!(info.rel_residual < 1e-8);
//! }
//! # Ok::<(), krylov_recycle::dd::DdError>(())
//! ```
//!
//! # References
//! - P. Le Tallec (1994), *Domain decomposition methods in computational mechanics*,
//!   Comput. Mech. Adv. 1:121–220 (the primal Schur complement method).
//! - P. Gosselet, C. Rey (2006), *Non-overlapping domain decomposition methods in
//!   structural mechanics*, Arch. Comput. Methods Eng. 13:515–572,
//!   doi:10.1007/BF02905857 (Krylov recycling on the interface problem).
//! - W. W. Hager (1989), *Updating the inverse of a matrix*, SIAM Rev. 31(2):221–239.
//! - Gavoille, Delaplace, Rey, EJCM 18 (2009), Algorithms 2–3, §3.3.

mod decomposition;
mod exchange;
mod neumann;
mod plan;
mod precond;
mod solver;
mod subdomain;

pub use decomposition::{Decomposition, Place};
pub use exchange::{Exchange, SingleProcess, Traffic};
pub use plan::{PartPlan, plan};
pub use solver::{DdSolver, DdStats, DdVectors};
pub use subdomain::Subdomain;

use crate::SolveError;
use cholesky_updown::UpdownError;

/// Why a decomposed solve could not be set up or go on.
#[derive(Debug, thiserror::Error)]
pub enum DdError {
    /// The partition could not be made or does not fit the matrix.
    #[error("domain decomposition: partition: {0}")]
    Partition(String),
    /// A row of an interior couples to the interior of another part.
    #[error(
        "domain decomposition: dof {dof} (part {}) is coupled to dof {other} inside part {}: the interface does not separate them",
        parts.0, parts.1
    )]
    NotSeparated {
        dof: usize,
        other: usize,
        parts: (u32, u32),
    },
    /// A change couples the interiors of two parts.
    #[error("domain decomposition: a change couples the interiors of parts {0} and {1}")]
    ChangeAcrossParts(u32, u32),
    /// A change has an entry outside the pattern of the decomposed matrix.
    #[error(
        "domain decomposition: a change of part {part} has an entry outside the matrix pattern"
    )]
    Pattern { part: u32 },
    /// The factor of a part's interior failed or refused a change.
    #[error("domain decomposition: the interior factor of part {part}: {source}")]
    Factor {
        part: u32,
        #[source]
        source: UpdownError,
    },
    /// A change makes the interior matrix of a part singular.
    #[error("domain decomposition: a change makes the interior matrix of part {part} singular")]
    SingularChange { part: u32 },
    /// The rank holding a part refused a change of it (that rank reports why).
    #[error("domain decomposition: the rank holding part {part} refused the change")]
    Refused { part: u32 },
    /// The interface solve failed.
    #[error("domain decomposition: interface solve: {0}")]
    Solve(#[from] SolveError),
}
