//! A sparse Cholesky factor that follows a sequence of symmetric low-rank changes of its
//! matrix, `K ← K + Lᵀ B L`, by modifying the factor in place instead of refactorising.
//!
//! A sequence of sparse SPD systems in which each matrix differs from the last by a small,
//! explicitly known symmetric term is common: a beam or spring removed from a lattice, an
//! element added to a mesh, a constraint switched on or off. [`UpdatableCholesky`] factors
//! `P K Pᵀ = L Lᵀ` once (faer's supernodal Cholesky, AMD or METIS nested dissection,
//! [`ordering`]), then absorbs each [`SymBlock`] change with the multiple-rank
//! up/downdate of Davis & Hager: the columns that change are those on the
//! elimination-tree path of the change's first column, and all rank-1 terms go through
//! them in one sweep. The factor stays exact (not a correction on top of the old one), so
//! later solves cost what a solve with a fresh factor costs.
//!
//! # Example
//! Factor a matrix, remove a rank-3 term (one spring of a 2D network, whose stiffness
//! block is positive semi-definite of rank 3), solve, and compare with a fresh
//! factorisation of the changed matrix.
//!
//! ```
//! use cholesky_updown::{synthetic, CsrMatrix, SymBlock, UpdatableCholesky};
//!
//! // A 2D network of three-dof springs, clamped along one side: 1 200 dofs.
//! let network = synthetic::spring_network_2d(20, 20, 7);
//! let mut k: CsrMatrix = network.matrix.clone();
//! let mut chol = UpdatableCholesky::new(&k)?;
//!
//! // Remove spring 300: K ← K − Kₑ, a rank-3 downdate of the factor.
//! let kе = &network.elements[300];
//! let removal = SymBlock::new(kе.dofs.clone(), kе.block.iter().map(|v| -v).collect());
//! chol.update(&removal)?;
//! k.add_sym_block(&removal)?; // the same change on the matrix itself
//!
//! let f: Vec<f64> = (0..k.nrows).map(|i| (i % 7) as f64 - 3.0).collect();
//! let mut u = f.clone();
//! chol.solve_in_place(&mut u)?;
//!
//! // A fresh factorisation of the changed matrix gives the same solution.
//! let mut fresh = f.clone();
//! UpdatableCholesky::new(&k)?.solve_in_place(&mut fresh)?;
//! let diff = u.iter().zip(&fresh).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
//! let norm = fresh.iter().map(|b| b * b).sum::<f64>().sqrt();
//! assert!(diff <= 1e-10 * norm, "relative difference {}", diff / norm);
//!
//! // And the residual of the changed system is at round-off.
//! let mut ku = vec![0.0; k.nrows];
//! k.spmv(&u, &mut ku);
//! let r = ku.iter().zip(&f).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
//! assert!(r <= 1e-10 * f.iter().map(|b| b * b).sum::<f64>().sqrt());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Contents
//! - [`sparse`]: [`CsrMatrix`], a CSR matrix with a fixed pattern whose values take
//!   symmetric changes in place, and the change itself, [`SymBlock`] (`K[d_a, d_b] +=
//!   B[a, b]` on a set of dofs `d`). These are the matrix and change types of the whole
//!   lattice-crack workspace: the assembly writes them, the Krylov solvers and this factor
//!   read them.
//! - [`factor`]: [`UpdatableCholesky`] (the algorithm, its contract and commentary in the
//!   module doc): factor, [`update`](UpdatableCholesky::update),
//!   [`refactor`](UpdatableCholesky::refactor), full and sparse right-hand-side solves;
//!   [`UpdownParams`] its tolerances, [`UpdownError`] its failures, [`UpdownStats`] its
//!   counters.
//! - [`ordering`]: fill-reducing orderings and the symbolic analysis (factor size and
//!   flops before any numeric work).
//! - [`synthetic`]: a seeded test problem for tests, benches and examples.
//! - [`simd`]: run-time choice of the vector width for loops with a fixed operation order.
//!
//! # References
//! * T. A. Davis, W. W. Hager (1999), *Modifying a sparse Cholesky factorization*, SIAM J.
//!   Matrix Anal. Appl. 20(3):606–627, doi:10.1137/S0895479897321076.
//! * T. A. Davis, W. W. Hager (2001), *Multiple-rank modifications of a sparse Cholesky
//!   factorization*, SIAM J. Matrix Anal. Appl. 22(4):997–1013,
//!   doi:10.1137/S0895479899357346.

pub mod simd;

pub mod factor;
mod numeric;
pub mod ordering;
pub mod partition;
pub mod reference;
mod solve;
pub mod sparse;
pub mod supernodes;
mod sweep;
pub mod synthetic;

pub use factor::{UpdatableCholesky, UpdownError, UpdownParams, UpdownStats};
pub use ordering::{AnalysisError, FillOrdering};
pub use sparse::{CsrMatrix, MatrixError, RowFaults, SymBlock};
