//! The Neumann–Neumann preconditioner of the interface problem, built from the elements
//! of `K⁰` (Le Tallec 1994), and the coarse space that balances it (Mandel 1993):
//!
//! ```text
//! M⁻¹ r = Σ_s R_sᵀ D_s (S⁽ˢ⁾ + ε Δ_s)⁻¹ D_s R_s r,
//! ```
//!
//! with `S⁽ˢ⁾` the Schur complement on its interface dofs `Γ_s` of the part's own
//! stiffness `K⁽ˢ⁾ = Σ_{e ∈ s} K_e` (its elements only, so `Σ_s K⁽ˢ⁾ = K`), `D_s` the
//! stiffness weights `K⁽ˢ⁾_gg / K_gg` of each interface dof (`Σ_s D_s = I`; a part that
//! touches a dof only through a nearly degenerate beam barely counts), and `ε Δ_s` (`ε` =
//! `1e-6` times the diagonal of the assembled `K_ΓΓ` on `Γ_s`) the shift that makes the
//! local problem of a floating part (one without supports) non-singular. A floating
//! part's rigid-body modes then give `M⁻¹S` large eigenvalues. Balancing
//! Neumann–Neumann removes them with a coarse problem on those modes; here they are
//! found without coordinates, as the vectors each part's shifted inverse amplifies most
//! ([`Neumann::coarse_space`]), and deflate every solve together with the Ritz vectors
//! of the first system. `(S⁽ˢ⁾ + ε Δ_s)⁻¹ v` is the interface part of the solve of
//! `K⁽ˢ⁾ + ε Δ_s` with `[0; v]`, one factor per part, of `K⁰`: the preconditioner stays
//! that of the first system, as the paper's IC(ξ) of `K⁰` does.
//!
//! An element belongs to the part of its interior dofs or, when all its dofs are on the
//! interface, to the lowest part among them ([`Decomposition::part_of`]).
//!
//! # References
//! - P. Le Tallec (1994), *Domain decomposition methods in computational mechanics*,
//!   Comput. Mech. Adv. 1:121–220.
//! - J. Mandel (1993), *Balancing domain decomposition*, Commun. Numer. Methods Eng.
//!   9:233–241, doi:10.1002/cnm.1640090307.

use std::cell::RefCell;

use cholesky_updown::{CsrMatrix, SymBlock, UpdatableCholesky, UpdownParams};

use super::DdError;
use super::decomposition::{Decomposition, Place};
use super::exchange::Exchange;
use crate::op::Precond;

/// Shift of each part's Neumann matrix on its interface dofs, relative to the diagonal
/// of the assembled `K_ΓΓ`. On PB 16³, 4 parts, the first 50 systems (first / median
/// later interface iterations): 99 / 22 for 1e-1, 63 / 16 for 1e-2, 36 / 17 for 1e-4,
/// 33 / 15 for 1e-6 and 1e-8; 1e-10 leaves a floating part's matrix too close to
/// singular to factor. With weights by multiplicity instead of stiffness, and the shift
/// relative to each part's own diagonal, CG stagnated on PB 8³.
pub(super) const NEUMANN_SHIFT: f64 = 1e-6;

/// One part's factored Neumann matrix.
#[derive(Debug)]
pub(super) struct LocalNeumann {
    n_i: usize,
    /// Interface indices of `Γ_s`, increasing.
    gamma: Vec<u32>,
    /// The diagonal of `K⁽ˢ⁾` on `Γ_s`, then (after [`Neumann::new`]) the weights `D_s`.
    weight: Vec<f64>,
    factor: UpdatableCholesky,
    rhs: Vec<f64>,
}

impl LocalNeumann {
    /// The Neumann matrix of part `part` from the elements assigned to it.
    pub fn new(
        part: u32,
        d: &Decomposition,
        elements: &[SymBlock],
        kgg_diag: &[f64],
        params: UpdownParams,
    ) -> Result<Self, DdError> {
        let n_i = d.interiors[part as usize].len();
        let mut local_of_gamma = vec![u32::MAX; d.n_interface()];
        let mut gamma = Vec::new();
        let mine: Vec<&SymBlock> = elements
            .iter()
            .filter(|e| d.part_of(&e.dofs).ok() == Some(part))
            .collect();
        for e in &mine {
            for &x in &e.dofs {
                if let Place::Interface { index } = d.place[x as usize]
                    && local_of_gamma[index as usize] == u32::MAX
                {
                    local_of_gamma[index as usize] = 0;
                    gamma.push(index);
                }
            }
        }
        gamma.sort_unstable();
        for (k, &g) in gamma.iter().enumerate() {
            local_of_gamma[g as usize] = (n_i + k) as u32;
        }
        let local = |x: u32| match d.place[x as usize] {
            Place::Interior { index, .. } => index as usize,
            Place::Interface { index } => local_of_gamma[index as usize] as usize,
        };
        let m = n_i + gamma.len();
        let mut trip = Vec::new();
        let mut weight = vec![0.0; gamma.len()];
        for e in &mine {
            let k = e.dofs.len();
            for (a, &x) in e.dofs.iter().enumerate() {
                let la = local(x);
                for (b, &y) in e.dofs.iter().enumerate() {
                    trip.push((la, local(y), e.block[a * k + b]));
                }
                if la >= n_i {
                    weight[la - n_i] += e.block[a * k + a];
                }
            }
        }
        for (k, &g) in gamma.iter().enumerate() {
            trip.push((n_i + k, n_i + k, NEUMANN_SHIFT * kgg_diag[g as usize]));
        }
        let kn = CsrMatrix::from_triplets(m, m, &trip);
        let factor = UpdatableCholesky::with_params(&kn, params)
            .map_err(|e| DdError::Factor { part, source: e })?;
        Ok(Self {
            n_i,
            gamma,
            weight,
            factor,
            rhs: vec![0.0; m],
        })
    }

    /// Entries of the factor.
    pub fn factor_entries(&self) -> usize {
        self.factor.stats().nnz_l
    }
}

/// The parts' Neumann factors and the multiplicity scaling, applied with one sum over
/// the ranks.
#[derive(Debug)]
pub(super) struct Neumann {
    pub parts: Vec<LocalNeumann>,
    pub n_interface: usize,
}

impl Neumann {
    /// The preconditioner of the parts held here (`parts`) from the elements of `K⁰`.
    pub fn new(
        parts: &[u32],
        d: &Decomposition,
        elements: &[SymBlock],
        kgg_diag: &[f64],
        params: UpdownParams,
        exchange: &dyn Exchange,
    ) -> Result<Self, DdError> {
        let locals = parts
            .iter()
            .map(|&p| LocalNeumann::new(p, d, elements, kgg_diag, params))
            .collect::<Result<Vec<_>, _>>()?;
        let mut total = vec![0.0; d.n_interface()];
        for l in &locals {
            for (&g, &w) in l.gamma.iter().zip(&l.weight) {
                total[g as usize] += w;
            }
        }
        exchange.sum(&mut total);
        if let Some(g) = total.iter().position(|&c| !crate::kernels::positive(c)) {
            return Err(DdError::Partition(format!(
                "no element stiffens interface dof {}",
                d.interface[g]
            )));
        }
        let mut locals = locals;
        for l in &mut locals {
            for (&g, w) in l.gamma.iter().zip(l.weight.iter_mut()) {
                *w /= total[g as usize];
            }
        }
        Ok(Self {
            parts: locals,
            n_interface: d.n_interface(),
        })
    }
}

impl Neumann {
    /// The coarse space of balancing Neumann–Neumann, computed without coordinates:
    /// for every part, the `modes` vectors of its Neumann matrix with the largest
    /// `(K⁽ˢ⁾ + ε Δ_s)⁻¹` response (its rigid-body modes when it floats, its softest
    /// modes when supported; found by three steps of subspace iteration), restricted to
    /// `Γ_s` and scaled by `D_s`. Rows `modes × parts` of length `|Γ|`, the same on
    /// every rank.
    pub fn coarse_space(
        &mut self,
        parts: &[u32],
        n_parts: usize,
        modes: usize,
        exchange: &dyn Exchange,
    ) -> Vec<f64> {
        let n_gamma = self.n_interface;
        let mut z = vec![0.0; n_parts * modes * n_gamma];
        for (l, &p) in self.parts.iter_mut().zip(parts) {
            let m = l.rhs.len();
            let mut x = vec![0.0; modes * m];
            let mut state = 0x9E37_79B9_7F4A_7C15u64 ^ u64::from(p);
            for v in x.iter_mut() {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1);
                *v = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            }
            for _ in 0..3 {
                for j in 0..modes {
                    let xj = &mut x[j * m..(j + 1) * m];
                    l.factor
                        .solve_in_place(xj)
                        .expect("the Neumann factor is never changed");
                }
                orthonormalise(&mut x, m);
            }
            for j in 0..modes {
                let row = (p as usize * modes + j) * n_gamma;
                for (k, &g) in l.gamma.iter().enumerate() {
                    z[row + g as usize] = l.weight[k] * x[j * m + l.n_i + k];
                }
            }
        }
        exchange.sum(&mut z);
        z
    }
}

/// Modified Gram–Schmidt on the rows of `x` (length `m`); a row that vanishes stays 0.
fn orthonormalise(x: &mut [f64], m: usize) {
    let rows = x.len() / m;
    for j in 0..rows {
        for i in 0..j {
            let (a, b) = x.split_at_mut(j * m);
            let xi = &a[i * m..(i + 1) * m];
            let xj = &mut b[..m];
            let d: f64 = xi.iter().zip(xj.iter()).map(|(p, q)| p * q).sum();
            for (q, p) in xj.iter_mut().zip(xi) {
                *q -= d * p;
            }
        }
        let xj = &mut x[j * m..(j + 1) * m];
        let norm = xj.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm > 0.0 {
            xj.iter_mut().for_each(|v| *v /= norm);
        }
    }
}

/// [`Neumann`] as a [`Precond`] for one solve.
pub(super) struct NeumannOp<'a> {
    pub parts: RefCell<&'a mut [LocalNeumann]>,
    pub exchange: &'a dyn Exchange,
}

impl Precond for NeumannOp<'_> {
    fn apply(&self, r: &[f64], z: &mut [f64]) {
        z.fill(0.0);
        for l in self.parts.borrow_mut().iter_mut() {
            let n_i = l.n_i;
            l.rhs[..n_i].fill(0.0);
            for (k, &g) in l.gamma.iter().enumerate() {
                l.rhs[n_i + k] = l.weight[k] * r[g as usize];
            }
            l.factor
                .solve_in_place(&mut l.rhs)
                .expect("the Neumann factor is never changed");
            for (k, &g) in l.gamma.iter().enumerate() {
                z[g as usize] += l.weight[k] * l.rhs[n_i + k];
            }
        }
        self.exchange.sum(z);
    }
}
