//! GIRKS, the generalised iterative reuse of Krylov subspaces (§3.2 of the paper; Risler
//! & Rey 2000).
//!
//! The `r₁` search directions `W = [ω_0 … ω_{r₁−1}]` of the first system (computed with
//! full re-orthogonalisation, hence `K⁰`-conjugate: `WᵀK⁰W = D` diagonal) are kept with
//! `K⁰W`. For a later system `K^k`:
//!
//! ```text
//! u_0 = u_s + W D⁻¹ Wᵀ (f − K^k u_s),
//! z ← z + W D⁻¹ (Wᵀ g − (K⁰W)ᵀ z)     after z = M⁻¹ g,
//! ```
//!
//! i.e. `z = (I − W D⁻¹ WᵀK⁰) M⁻¹ g + W D⁻¹ Wᵀ g`: the preconditioned residual is
//! projected `K⁰`-orthogonally to `W` with the *first* operator and the `K⁰`-Galerkin
//! correction on `span W` is added — cheap (no product with `K^k`), but a non-symmetric
//! preconditioning of `K^k`, compensated by full `K^k`-re-orthogonalisation of the new
//! directions. For `K^k = K⁰` the residual is `⊥ W` and the added term vanishes
//! (deflation).
//!
//! # Commentary
//! The projection alone, `z ← z − W D⁻¹ (K⁰W)ᵀ z`, removes `span W` from the search
//! space for good; when `K^k ≠ K⁰` the error component that the initial guess leaves in
//! `span W` can then never be corrected and CG stalls (measured on a 40×40 lattice with
//! one broken bond per system: ≈2000 iterations against 19 for PCG). The additive
//! `W D⁻¹ Wᵀ g` term (a coarse correction with the first operator, as in Rey & Risler's
//! Rayleigh–Ritz preconditioner) restores convergence.
//!
//! # References
//! - F. Risler, C. Rey, "Iterative accelerating algorithms with Krylov subspaces for the
//!   solution to large-scale nonlinear problems", Numer. Algorithms 23 (2000) 1–30,
//!   doi:10.1023/A:1019187614377.
//! - C. Rey, "Développement d'algorithmes parallèles de résolution en calcul non
//!   linéaire de structures hétérogènes", PhD thesis, ENS Cachan, 1994/1996.

use std::time::Instant;

use crate::error::SolveError;
use crate::kernels::Exec;
use crate::params::SolveInfo;
use crate::pcg::{DirStore, Hooks, ZCorrection, residual};
use crate::strategy::{Context, Recycled, SequenceStrategy, System};

/// The directions of the first system.
#[derive(Debug, Clone, Default)]
pub(crate) struct GirksBasis {
    pub dirs: DirStore,
    s: Vec<f64>,
    t: Vec<f64>,
}

impl GirksBasis {
    pub fn new(dirs: DirStore) -> Self {
        let r = dirs.len();
        Self {
            dirs,
            s: vec![0.0; r],
            t: vec![0.0; r],
        }
    }

    pub fn len(&self) -> usize {
        self.dirs.len()
    }

    /// `u += W D⁻¹ Wᵀ g`.
    pub fn coarse(&mut self, exec: &Exec, g: &[f64], u: &mut [f64]) {
        if self.len() == 0 {
            return;
        }
        exec.rows_dot(&self.dirs.w, g, &mut self.s);
        for (s, d) in self.s.iter_mut().zip(&self.dirs.wkw) {
            *s = -*s / d;
        }
        exec.rows_sub(&self.dirs.w, &self.s, u);
    }
}

impl ZCorrection for GirksBasis {
    /// `z ← z + W D⁻¹ (Wᵀ g − (K⁰W)ᵀ z)`.
    fn correct(&mut self, exec: &Exec, g: &[f64], z: &mut [f64]) {
        if self.len() == 0 {
            return;
        }
        exec.rows_dot(&self.dirs.kw, z, &mut self.s);
        exec.rows_dot(&self.dirs.w, g, &mut self.t);
        for ((s, t), d) in self.s.iter_mut().zip(&self.t).zip(&self.dirs.wkw) {
            *s = (*s - t) / d;
        }
        exec.rows_sub(&self.dirs.w, &self.s, z);
    }
}

/// [`Strategy::Girks`](crate::Strategy::Girks) in a sequence: the first system is solved
/// with full re-orthogonalisation and its directions become the basis; every later one
/// starts from the basis's coarse correction and runs with its `z` correction.
#[derive(Debug, Default)]
pub(crate) struct GirksStrategy {
    /// The directions of the current system.
    dirs: DirStore,
    /// The first system's directions, once it is solved.
    basis: Option<GirksBasis>,
}

impl GirksStrategy {
    /// Keeps the directions of the first system, at most `cap` of them.
    fn keep_basis(&mut self, cap: Option<usize>) {
        let mut dirs = std::mem::take(&mut self.dirs);
        if let Some(cap) = cap {
            dirs.truncate(cap);
        }
        dirs.w.shrink_to_fit();
        dirs.kw.shrink_to_fit();
        self.basis = Some(GirksBasis::new(dirs));
    }
}

impl SequenceStrategy for GirksStrategy {
    fn solve(
        &mut self,
        cx: &mut Context<'_>,
        sys: &System<'_>,
        u: &mut [f64],
        info: &mut SolveInfo,
    ) -> Result<(), SolveError> {
        self.dirs.clear(sys.k.nrows);
        let Some(basis) = self.basis.as_mut() else {
            let hooks = Hooks {
                reortho: Some(&mut self.dirs),
                ..Default::default()
            };
            let r = cx.cg(sys, u, hooks, false, info);
            if r.is_ok() {
                self.keep_basis(cx.params.max_recycled);
            }
            return r;
        };
        let t = Instant::now();
        residual(cx.exec, sys.k, sys.f, u, &mut cx.ws.t);
        basis.coarse(cx.exec, &cx.ws.t, u);
        info.setup_s += t.elapsed().as_secs_f64();
        info.recycled = basis.len();
        let hooks = Hooks {
            reortho: Some(&mut self.dirs),
            correction: Some(basis),
            ..Default::default()
        };
        cx.cg(sys, u, hooks, false, info)
    }

    fn recycled(&self) -> Recycled<'_> {
        Recycled {
            size: self.basis.as_ref().map_or(0, |g| g.len()),
            ..Recycled::default()
        }
    }
}
