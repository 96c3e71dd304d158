//! Solvers for sequences of sparse symmetric positive definite systems `K^k u^k = f^k`
//! with small, explicitly known changes of `K` between systems — the recycling Krylov
//! strategies of Gavoille, Delaplace & Rey (2009), section 3.
//!
//! | [`Strategy`] | Paper | What is recycled |
//! |---|---|---|
//! | `Pcg` | Algorithm 1, §3.1 | the IC(ξ) factor of `K⁰` |
//! | `PcgReortho` | end of §3.1 | idem; directions fully re-orthogonalised |
//! | `Girks` | §3.2 | the search directions of the first system and `K⁰W` |
//! | `Srks` | Algorithms 2–3, §3.3.1 | converged Ritz vectors `C` of the first system |
//! | `SrksExplicit` | §3.3.2 | idem, with `CᵀK`, `CᵀKC` updated from the changes |
//! | `Direct` | — | the symbolic Cholesky analysis |
//! | `DirectUpdate` | — | the Cholesky factor, up/downdated by the changes ([`cholesky_updown`]) |
//! | `SrksAdaptive` | beyond §3.2 | `SrksExplicit`, plus Ritz vectors of later systems, the last solutions, IC rebuilds ([`adaptive`]) |
//! | `Auto` | — | `DirectUpdate` or `SrksAdaptive`, chosen from the symbolic factor ([`auto`]) |
//!
//! [`SequenceSolver`] keeps that state between calls; every solve reports (in
//! [`SolveInfo`]) the iterations, the residual history, the *true* final relative
//! residual `‖f − Ku‖/‖f‖` and the time split between preconditioner, projector set-up
//! and iterations. The matrix and change types, [`CsrMatrix`] (with in-place symmetric
//! updates) and [`SymBlock`], come from [`cholesky_updown`], which also holds the
//! updatable sparse Cholesky factor [`cholesky_updown::UpdatableCholesky`], and are
//! re-exported here. For a sequence too large for one factor, [`dd`] solves it by
//! domain decomposition: METIS parts with interior factors that follow the changes, and
//! the same recycling on the interface problem. The building blocks are public too: the [`LinOp`]/[`Precond`]
//! traits, [`ic::IncompleteCholesky`] and the generic [`pcg::pcg`] with its
//! [`PcgParams`]. Kernels run on `Params::threads`
//! threads with results identical bit for bit to one thread ([`kernels`]).
//!
//! # Example
//! A chain of springs, fixed at one end, loaded at the other; the springs are weakened
//! one after the other and each new system is solved with explicit SRKS, which is told
//! the change.
//!
//! ```
//! use krylov_recycle::{CsrMatrix, Params, SequenceSolver, Strategy, SymBlock};
//!
//! let n = 200;
//! let mut trip = Vec::new();
//! for i in 0..n {
//!     trip.push((i, i, if i + 1 < n { 2.0 } else { 1.0 }));
//!     if i + 1 < n {
//!         trip.push((i, i + 1, -1.0));
//!         trip.push((i + 1, i, -1.0));
//!     }
//! }
//! trip.push((0, 0, 1.0)); // the support: diagonal 3 on the first dof
//! let mut k = CsrMatrix::from_triplets(n, n, &trip);
//! let f: Vec<f64> = (0..n).map(|i| if i == n - 1 { 1.0 } else { 0.0 }).collect();
//!
//! let mut solver = SequenceSolver::new(Params {
//!     strategy: Strategy::SrksExplicit,
//!     ..Params::default()
//! }).unwrap();
//! let mut u = vec![0.0; n];
//! let first = solver.solve(&k, &f, None, &mut u).unwrap();
//! assert!(first.rel_residual < 1e-7);
//! for s in 0..5 {
//!     // Halve the stiffness of spring (s, s + 1): K ← K + Lᵀ B L.
//!     let change = vec![SymBlock::new(vec![s, s + 1], vec![-0.5, 0.5, 0.5, -0.5])];
//!     for b in &change {
//!         k.add_sym_block(b).unwrap();
//!     }
//!     let info = solver.solve(&k, &f, Some(&change), &mut u).unwrap();
//!     assert!(info.rel_residual < 1e-7);
//!     println!("system {}: {} iterations, {} Ritz vectors", s + 1, info.iterations, info.recycled);
//! }
//! ```
//!
//! # When the changes are not small
//! Every iterative strategy preconditions with the IC(ξ) factor of `K⁰`, as the paper
//! does. That holds while `K^k` stays close to `K⁰`. A change that holds many dofs at
//! once breaks it; a typical case is a region cut loose and held by springs on its
//! diagonal. The factor of `K⁰` then gives `M⁻¹K` one large eigenvalue per smooth mode
//! of that region, and CG slows by a factor of ten. Call
//! [`SequenceSolver::rebuild_preconditioner`] with the new matrix after such a change.
//! GIRKS keeps its directions; SRKS and SRKS-explicit harvest new Ritz vectors from the
//! next solve, as from a first system. On a 120 × 15 three-point-bend lattice whose crack
//! cuts a fragment loose at system 56 of 123, this brought PCG from 163 701 to 9 665
//! iterations over the whole sequence.
//!
//! # References
//! - S. Gavoille, A. Delaplace, C. Rey, "Application of a recycling Krylov subspace
//!   strategy for discrete element method applied to brittle crack problems", European
//!   Journal of Computational Mechanics 18 (2009) 647–667, doi:10.3166/EJCM.18.647-667.
//! - Y. Saad, *Iterative Methods for Sparse Linear Systems*, 2nd ed., SIAM 2003.
//! - Y. Saad, M. Yeung, J. Erhel, F. Guyomarc'h, SIAM J. Sci. Comput. 21 (2000).
//! - F. Risler, C. Rey, Numer. Algorithms 23 (2000); C. Rey, F. Risler, Numer.
//!   Algorithms 17 (1998); P. Gosselet, C. Rey, DDM 2002.
//! - T. A. Manteuffel, Math. Comp. 34 (1980); C.-J. Lin, J. J. Moré, SIAM J. Sci.
//!   Comput. 21 (1999).

pub mod adaptive;
pub mod auto;
pub mod dd;
mod direct;
pub mod error;
pub mod girks;
pub mod ic;
pub mod kernels;
pub mod mtx;
pub mod op;
pub mod params;
pub mod pcg;
pub mod reortho;
pub mod ritz;
pub mod sequence;
pub mod srks;
mod strategy;

pub use cholesky_updown::{self, CsrMatrix, FillOrdering, MatrixError, SymBlock};
pub use error::{ParamError, SolveError};
pub use ic::{IcParams, IncompleteCholesky};
pub use kernels::Exec;
pub use op::{IdentityPrecond, JacobiPrecond, LinOp, Precond};
pub use params::{
    AdaptiveParams, AutoParams, Params, ProjectorStorage, RitzChoice, SolveInfo, StopRule, Strategy,
};
pub use pcg::{CgWorkspace, PcgParams};
pub use sequence::{Certificate, SequenceSolver};
