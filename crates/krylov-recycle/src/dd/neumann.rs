//! The Neumann–Neumann preconditioner of the interface problem, built from the elements
//! of `K⁰` (Le Tallec 1994), and the coarse space that balances it (Mandel 1993):
//!
//! ```text
//! M⁻¹ r = Σ_s R_sᵀ D_s (S⁽ˢ⁾ + ε Δ_s)⁻¹ D_sᵀ R_s r,
//! ```
//!
//! with `S⁽ˢ⁾` the Schur complement on its interface dofs `Γ_s` of the part's own
//! stiffness `K⁽ˢ⁾ = Σ_{e ∈ s} K_e` (its elements only, so `Σ_s K⁽ˢ⁾ = K`), `D_s` the
//! block weights `(Σ_j S̃⁽ʲ⁾_pp)⁻¹ S̃⁽ˢ⁾_pp` on the dofs of each interface group `p` (a
//! particle: its 3 or 6 dofs; `Σ_s D_s = I`), with `S̃⁽ˢ⁾_pp = K⁽ˢ⁾_pp − K_pN K_NN⁻¹
//! K_Np` the part's stiffness at `p` condensed on the interior dofs `N` of the part
//! coupled to `p`: an economic form of deluxe scaling (Dohrmann & Widlund), which
//! weighs each part by its Schur complement on the whole glob, so that a part touching
//! a particle only through a nearly degenerate beam barely counts, and `ε Δ_s` (`ε` =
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
//! - C. R. Dohrmann, O. B. Widlund (2016), *A BDDC algorithm with deluxe scaling for
//!   three-dimensional H(curl) problems*, Comm. Pure Appl. Math. 69:745–770 (deluxe
//!   scaling).

use std::cell::RefCell;

use cholesky_updown::{CsrMatrix, SymBlock, UpdatableCholesky, UpdownParams};

use super::DdError;
use super::decomposition::{Decomposition, Place};
use super::exchange::Exchange;
use super::subdomain::Subdomain;
use crate::op::Precond;
use crate::srks::{dense_cholesky, dense_cholesky_solve};

/// Shift of each part's Neumann matrix on its interface dofs, relative to the diagonal
/// of the assembled `K_ΓΓ`. On PB 16³, 4 parts, the first 50 systems (first / median
/// later interface iterations, with the per-dof weights `K⁽ˢ⁾_gg / K_gg`): 99 / 22 for
/// 1e-1, 63 / 16 for 1e-2, 36 / 17 for 1e-4, 33 / 15 for 1e-6 and 1e-8; 1e-10 leaves a
/// floating part's matrix too close to singular to factor. With weights by multiplicity
/// instead of stiffness, and the shift relative to each part's own diagonal, CG
/// stagnated on PB 8³.
pub(super) const NEUMANN_SHIFT: f64 = 1e-6;

/// One part's factored Neumann matrix.
#[derive(Debug)]
pub(super) struct LocalNeumann {
    n_i: usize,
    /// Interface indices of `Γ_s`, increasing: the whole groups (particles) its elements
    /// touch, one after the other.
    gamma: Vec<u32>,
    /// Where each group starts in `gamma`, and the end.
    block_start: Vec<usize>,
    /// Per group `p`, row-major: `S̃⁽ˢ⁾_pp` ([`condense_on_neighbours`]), then (after
    /// [`Neumann::new`]) the weight `D_s = (Σ_j S̃⁽ʲ⁾_pp)⁻¹ S̃⁽ˢ⁾_pp`.
    weight: Vec<f64>,
    factor: UpdatableCholesky,
    rhs: Vec<f64>,
    /// `|Γ_s|` values: the residual gathered, then the weighed correction.
    gathered: Vec<f64>,
}

impl LocalNeumann {
    /// The factored Neumann matrix of the part of `sub` ([`neumann_matrix`]); `blocks`
    /// holds where each group of interface dofs starts ([`interface_blocks`]).
    pub fn new(
        sub: &Subdomain,
        d: &Decomposition,
        elements: &[SymBlock],
        kgg_diag: &[f64],
        blocks: &[usize],
        params: UpdownParams,
    ) -> Result<Self, DdError> {
        let (kn, gamma, block_start, mut weight) = neumann_matrix(
            sub.part,
            (&sub.kii, &sub.kig),
            d,
            elements,
            kgg_diag,
            blocks,
        )?;
        let n_i = sub.n_interior();
        condense_on_neighbours(&kn, n_i, &block_start, &mut weight);
        let factor = UpdatableCholesky::with_params(&kn, params).map_err(|e| DdError::Factor {
            part: sub.part,
            source: e,
        })?;
        Ok(Self {
            n_i,
            rhs: vec![0.0; kn.nrows],
            gathered: vec![0.0; gamma.len()],
            gamma,
            block_start,
            weight,
            factor,
        })
    }

    /// The groups of `Γ_s`: (position in `gamma`, size, offset of the weight).
    fn groups(&self) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        groups(&self.block_start)
    }

    /// Entries of the factor.
    pub fn factor_entries(&self) -> usize {
        self.factor.stats().nnz_l
    }
}

/// The Neumann matrix `K⁽ˢ⁾ + ε Δ_s` of part `part` on its interior then `Γ_s`
/// (the groups its elements touch, whole, in increasing order), with `Γ_s`, where each
/// group starts in it, and per group the block `K⁽ˢ⁾_pp` (row-major, one after the
/// other). The interior rows are those of `K` (the part's `K_II`, `K_IΓ`: every element
/// at an interior dof is the part's); only the part's share of `K_ΓΓ` is assembled
/// from its elements, so the elements away from the interface are not read.
///
/// # Errors
/// [`DdError::Partition`] when `K_IΓ` couples to an interface dof that no element of
/// the part touches (`elements` do not sum to `K`).
#[allow(clippy::type_complexity)]
pub(super) fn neumann_matrix(
    part: u32,
    (kii, kig): (&CsrMatrix, &CsrMatrix),
    d: &Decomposition,
    elements: &[SymBlock],
    kgg_diag: &[f64],
    blocks: &[usize],
) -> Result<(CsrMatrix, Vec<u32>, Vec<usize>, Vec<f64>), DdError> {
    let n_i = kii.nrows;
    let block_of = block_of_index(blocks);
    let on_interface = |e: &SymBlock| {
        e.dofs
            .iter()
            .any(|&x| matches!(d.place[x as usize], Place::Interface { .. }))
    };
    let mine: Vec<&SymBlock> = elements
        .iter()
        .filter(|e| on_interface(e) && d.part_of(&e.dofs).ok() == Some(part))
        .collect();
    let mut touched = vec![false; blocks.len() - 1];
    for e in &mine {
        for &x in &e.dofs {
            if let Place::Interface { index } = d.place[x as usize] {
                touched[block_of[index as usize]] = true;
            }
        }
    }
    let mut local_of_gamma = vec![u32::MAX; d.n_interface()];
    let mut gamma = Vec::new();
    let mut block_start = vec![0];
    let mut weight_start = vec![0];
    for (b, _) in touched.iter().enumerate().filter(|(_, t)| **t) {
        for g in blocks[b]..blocks[b + 1] {
            local_of_gamma[g] = gamma.len() as u32;
            gamma.push(g as u32);
        }
        block_start.push(gamma.len());
        let m = blocks[b + 1] - blocks[b];
        weight_start.push(weight_start.last().copied().unwrap_or(0) + m * m);
    }
    let local_block = block_of_index(&block_start);
    let mut weight = vec![0.0; *weight_start.last().expect("starts at 0")];
    // The rows of Γ_s (from 0; columns as in the Neumann matrix): K_ΓI, then the share
    // of K_ΓΓ and the shift.
    let mut trip = Vec::new();
    for r in 0..n_i {
        let (cols, vals) = kig.row(r);
        for (&j, &v) in cols.iter().zip(vals) {
            let g = local_of_gamma[j as usize];
            if g == u32::MAX {
                return Err(DdError::Partition(format!(
                    "part {part}: interface dof {} is coupled to the interior but no element \
                     of the part touches it",
                    d.interface[j as usize]
                )));
            }
            trip.push((g as usize, r, v));
        }
    }
    for e in &mine {
        let k = e.dofs.len();
        for (a, &x) in e.dofs.iter().enumerate() {
            let Place::Interface { index: gx } = d.place[x as usize] else {
                continue;
            };
            let la = local_of_gamma[gx as usize] as usize;
            for (c, &y) in e.dofs.iter().enumerate() {
                let Place::Interface { index: gy } = d.place[y as usize] else {
                    continue;
                };
                let lc = local_of_gamma[gy as usize] as usize;
                let v = e.block[a * k + c];
                trip.push((la, n_i + lc, v));
                if local_block[la] == local_block[lc] {
                    let j = local_block[la];
                    let (lo, w) = (block_start[j], block_start[j + 1] - block_start[j]);
                    weight[weight_start[j] + (la - lo) * w + (lc - lo)] += v;
                }
            }
        }
    }
    for (k, &g) in gamma.iter().enumerate() {
        trip.push((k, n_i + k, NEUMANN_SHIFT * kgg_diag[g as usize]));
    }
    let m = n_i + gamma.len();
    let gg = CsrMatrix::from_triplets(gamma.len(), m, &trip);
    drop(trip);
    let kn = stack_rows(kii, kig, &local_of_gamma, &gg);
    Ok((kn, gamma, block_start, weight))
}

/// The rows `[K_II, K_IΓ_s]` (interior rows; `K_IΓ`'s interface columns renumbered by
/// `local_of_gamma` after the interior ones) above the rows of `Γ_s` (`gg`, columns
/// already local): the Neumann matrix.
fn stack_rows(
    kii: &CsrMatrix,
    kig: &CsrMatrix,
    local_of_gamma: &[u32],
    gg: &CsrMatrix,
) -> CsrMatrix {
    let (n_i, m) = (kii.nrows, kii.nrows + gg.nrows);
    let nnz = kii.nnz() + kig.nnz() + gg.nnz();
    let mut kn = CsrMatrix {
        nrows: m,
        ncols: m,
        row_ptr: Vec::with_capacity(m + 1),
        col_idx: Vec::with_capacity(nnz),
        values: Vec::with_capacity(nnz),
    };
    kn.row_ptr.push(0);
    let mut row = Vec::new();
    for r in 0..n_i {
        let (cols, vals) = kii.row(r);
        kn.col_idx.extend_from_slice(cols);
        kn.values.extend_from_slice(vals);
        let (cols, vals) = kig.row(r);
        row.clear();
        row.extend(
            cols.iter()
                .zip(vals)
                .map(|(&j, &v)| (n_i as u32 + local_of_gamma[j as usize], v)),
        );
        row.sort_unstable_by_key(|&(j, _)| j);
        kn.col_idx.extend(row.iter().map(|&(j, _)| j));
        kn.values.extend(row.iter().map(|&(_, v)| v));
        kn.row_ptr.push(kn.col_idx.len());
    }
    for k in 0..gg.nrows {
        let (cols, vals) = gg.row(k);
        kn.col_idx.extend_from_slice(cols);
        kn.values.extend_from_slice(vals);
        kn.row_ptr.push(kn.col_idx.len());
    }
    kn
}

/// The parts' Neumann factors and the multiplicity scaling, applied with one sum over
/// the ranks.
#[derive(Debug)]
pub(super) struct Neumann {
    pub parts: Vec<LocalNeumann>,
    pub n_interface: usize,
}

impl Neumann {
    /// The preconditioner of the parts held here (`subs`) from the elements of `K⁰`
    /// (only those touching the interface are read).
    pub fn new(
        subs: &[Subdomain],
        d: &Decomposition,
        elements: &[SymBlock],
        kgg_diag: &[f64],
        params: UpdownParams,
        exchange: &dyn Exchange,
    ) -> Result<Self, DdError> {
        let blocks = interface_blocks(d);
        let locals = subs
            .iter()
            .map(|s| LocalNeumann::new(s, d, elements, kgg_diag, &blocks, params))
            .collect::<Result<Vec<_>, _>>()?;
        let mut offset = vec![0];
        for w in blocks.windows(2) {
            offset.push(offset.last().copied().unwrap_or(0) + (w[1] - w[0]).pow(2));
        }
        let block_of = block_of_index(&blocks);
        let mut total = vec![0.0; *offset.last().expect("starts at 0")];
        for l in &locals {
            for (lo, m, off) in l.groups() {
                let b = block_of[l.gamma[lo] as usize];
                for (t, w) in total[offset[b]..offset[b + 1]]
                    .iter_mut()
                    .zip(&l.weight[off..off + m * m])
                {
                    *t += w;
                }
            }
        }
        exchange.sum(&mut total);
        for b in 0..blocks.len() - 1 {
            let m = blocks[b + 1] - blocks[b];
            if !dense_cholesky(&mut total[offset[b]..offset[b + 1]], m) {
                return Err(DdError::Partition(format!(
                    "the elements do not stiffen the group of interface dof {}",
                    d.interface[blocks[b]]
                )));
            }
        }
        let mut locals = locals;
        let mut column = Vec::new();
        for l in &mut locals {
            let groups: Vec<_> = l.groups().collect();
            for (lo, m, off) in groups {
                let b = block_of[l.gamma[lo] as usize];
                let t = &total[offset[b]..offset[b + 1]];
                let w = &mut l.weight[off..off + m * m];
                // D = T⁻¹ S̃ column by column; S̃ is symmetric, so column c is row c.
                let ks = w.to_vec();
                for c in 0..m {
                    column.clear();
                    column.extend_from_slice(&ks[c * m..(c + 1) * m]);
                    dense_cholesky_solve(t, m, &mut column);
                    for a in 0..m {
                        w[a * m + c] = column[a];
                    }
                }
            }
        }
        Ok(Self {
            parts: locals,
            n_interface: d.n_interface(),
        })
    }
}

/// The groups of a [`LocalNeumann`]'s `Γ_s` from their starts: (position, size, offset
/// of the weight).
fn groups(block_start: &[usize]) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
    block_start.windows(2).scan(0, |off, w| {
        let m = w[1] - w[0];
        let item = (w[0], m, *off);
        *off += m * m;
        Some(item)
    })
}

/// `out += D x` group by group (`Dᵀ x` with `transpose`), `D` the weights of
/// [`LocalNeumann`] and `x`, `out` on its `Γ_s`.
fn weigh(weight: &[f64], block_start: &[usize], x: &[f64], out: &mut [f64], transpose: bool) {
    for (lo, m, off) in groups(block_start) {
        let d = &weight[off..off + m * m];
        for a in 0..m {
            let mut s = 0.0;
            for c in 0..m {
                let dac = if transpose {
                    d[c * m + a]
                } else {
                    d[a * m + c]
                };
                s += dac * x[lo + c];
            }
            out[lo + a] += s;
        }
    }
}

/// Replaces each group's `K⁽ˢ⁾_pp` in `weight` by its Schur complement after eliminating
/// the interior dofs `N` of the part coupled to it, the others held fixed:
/// `K_pp − K_pN K_NN⁻¹ K_Np` (a one-layer patch of the part's Schur complement on `p`).
fn condense_on_neighbours(kn: &CsrMatrix, n_i: usize, block_start: &[usize], weight: &mut [f64]) {
    let mut pos = vec![usize::MAX; n_i];
    let mut nbr: Vec<usize> = Vec::new();
    for (lo, m, off) in groups(block_start) {
        nbr.clear();
        for a in 0..m {
            let (cols, _) = kn.row(n_i + lo + a);
            nbr.extend(cols.iter().map(|&c| c as usize).filter(|&c| c < n_i));
        }
        nbr.sort_unstable();
        nbr.dedup();
        let q = nbr.len();
        if q == 0 {
            continue;
        }
        for (k, &c) in nbr.iter().enumerate() {
            pos[c] = k;
        }
        let mut knn = vec![0.0; q * q];
        let mut knp = vec![0.0; m * q];
        for (k, &c) in nbr.iter().enumerate() {
            let (cols, vals) = kn.row(c);
            for (&j, &v) in cols.iter().zip(vals) {
                let j = j as usize;
                if j < n_i && pos[j] != usize::MAX {
                    knn[k * q + pos[j]] = v;
                } else if j >= n_i + lo && j < n_i + lo + m {
                    knp[(j - n_i - lo) * q + k] = v;
                }
            }
        }
        for &c in &nbr {
            pos[c] = usize::MAX;
        }
        if !dense_cholesky(&mut knn, q) {
            continue;
        }
        let w = &mut weight[off..off + m * m];
        for a in 0..m {
            let mut x = knp[a * q..(a + 1) * q].to_vec();
            dense_cholesky_solve(&knn, q, &mut x);
            for c in 0..m {
                let y = &knp[c * q..(c + 1) * q];
                w[c * m + a] -= y.iter().zip(&x).map(|(p, q)| p * q).sum::<f64>();
            }
        }
    }
}

/// Where each group of interface dofs (a particle's dofs) starts in the interface, and
/// its end: runs of equal [`Decomposition::group`].
pub(super) fn interface_blocks(d: &Decomposition) -> Vec<usize> {
    let mut start = vec![0];
    for g in 1..d.interface.len() {
        let group = |k: usize| d.group[d.interface[k] as usize];
        if group(g) != group(g - 1) {
            start.push(g);
        }
    }
    start.push(d.interface.len());
    start
}

/// The block of every index of `starts` (block starts and the end).
fn block_of_index(starts: &[usize]) -> Vec<usize> {
    let mut of = vec![0; starts.last().copied().unwrap_or(0)];
    for (b, w) in starts.windows(2).enumerate() {
        of[w[0]..w[1]].fill(b);
    }
    of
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
                let mut weighed = vec![0.0; l.gamma.len()];
                let xj = &x[j * m + l.n_i..(j + 1) * m];
                weigh(&l.weight, &l.block_start, xj, &mut weighed, false);
                for (&g, &v) in l.gamma.iter().zip(&weighed) {
                    z[row + g as usize] = v;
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
            for (k, &g) in l.gamma.iter().enumerate() {
                l.gathered[k] = r[g as usize];
            }
            l.rhs.fill(0.0);
            weigh(
                &l.weight,
                &l.block_start,
                &l.gathered,
                &mut l.rhs[n_i..],
                true,
            );
            l.factor
                .solve_in_place(&mut l.rhs)
                .expect("the Neumann factor is never changed");
            l.gathered.fill(0.0);
            weigh(
                &l.weight,
                &l.block_start,
                &l.rhs[n_i..],
                &mut l.gathered,
                false,
            );
            for (k, &g) in l.gamma.iter().enumerate() {
                z[g as usize] += l.gathered[k];
            }
        }
        self.exchange.sum(z);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dd::SingleProcess;
    use crate::dd::solver::select_rows;
    use cholesky_updown::synthetic;

    fn preconditioner(parts: usize) -> (Decomposition, Neumann) {
        let net = synthetic::spring_network_2d(14, 11, 3);
        let d = Decomposition::metis(&net.matrix, parts).unwrap();
        let diag: Vec<f64> = d
            .interface
            .iter()
            .map(|&x| net.matrix.get(x as usize, x as usize).unwrap_or(0.0))
            .collect();
        let params = UpdownParams::default();
        let subs = subdomains(&net.matrix, &d);
        let nn = Neumann::new(&subs, &d, &net.elements, &diag, params, &SingleProcess).unwrap();
        (d, nn)
    }

    fn subdomains(k: &CsrMatrix, d: &Decomposition) -> Vec<Subdomain> {
        (0..d.parts)
            .map(|p| {
                let interior = d.interiors[p].clone();
                let rows = select_rows(k, &interior);
                let params = UpdownParams::default();
                Subdomain::new(p as u32, interior, &rows, &d.place, d.n_interface(), params)
                    .unwrap()
            })
            .collect()
    }

    #[test]
    fn the_neumann_matrix_is_the_sum_of_the_parts_elements_and_the_shift() {
        let net = synthetic::spring_network_2d(13, 10, 5);
        let d = Decomposition::metis(&net.matrix, 3).unwrap();
        let diag: Vec<f64> = d
            .interface
            .iter()
            .map(|&x| net.matrix.get(x as usize, x as usize).unwrap())
            .collect();
        let blocks = interface_blocks(&d);
        for sub in subdomains(&net.matrix, &d) {
            let blocks_of_sub = (&sub.kii, &sub.kig);
            let (kn, gamma, _, _) =
                neumann_matrix(sub.part, blocks_of_sub, &d, &net.elements, &diag, &blocks).unwrap();
            let n_i = sub.n_interior();
            let mut local = vec![usize::MAX; net.matrix.nrows];
            for (r, &x) in sub.interior.iter().enumerate() {
                local[x as usize] = r;
            }
            for (k, &g) in gamma.iter().enumerate() {
                local[d.interface[g as usize] as usize] = n_i + k;
            }
            let m = kn.nrows;
            let mut want = vec![0.0; m * m];
            for e in net
                .elements
                .iter()
                .filter(|e| d.part_of(&e.dofs).ok() == Some(sub.part))
            {
                let q = e.dofs.len();
                for (a, &x) in e.dofs.iter().enumerate() {
                    for (c, &y) in e.dofs.iter().enumerate() {
                        want[local[x as usize] * m + local[y as usize]] += e.block[a * q + c];
                    }
                }
            }
            for (k, &g) in gamma.iter().enumerate() {
                want[(n_i + k) * (m + 1)] += NEUMANN_SHIFT * diag[g as usize];
            }
            let scale = want.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            for i in 0..m {
                for j in 0..m {
                    let got = kn.get(i, j).unwrap_or(0.0);
                    assert!(
                        (got - want[i * m + j]).abs() <= 1e-13 * scale,
                        "part {}: entry ({i}, {j}) is {got}, the elements sum to {}",
                        sub.part,
                        want[i * m + j]
                    );
                }
            }
        }
    }

    #[test]
    fn the_weights_of_a_group_sum_to_the_identity() {
        let (d, nn) = preconditioner(3);
        let blocks = interface_blocks(&d);
        let block_of = block_of_index(&blocks);
        let mut sum: Vec<Vec<f64>> = blocks
            .windows(2)
            .map(|w| vec![0.0; (w[1] - w[0]).pow(2)])
            .collect();
        let mut shared = 0;
        for l in &nn.parts {
            for (lo, m, off) in l.groups() {
                let b = block_of[l.gamma[lo] as usize];
                let w = &l.weight[off..off + m * m];
                shared += usize::from(w.iter().any(|&v| v != 0.0 && v != 1.0));
                sum[b].iter_mut().zip(w).for_each(|(s, v)| *s += v);
            }
        }
        assert!(shared > 0, "no group is shared between parts");
        for s in &sum {
            let m = s.len().isqrt();
            for a in 0..m {
                for c in 0..m {
                    let want = if a == c { 1.0 } else { 0.0 };
                    assert!((s[a * m + c] - want).abs() < 1e-12, "{s:?}");
                }
            }
        }
    }

    #[test]
    fn the_preconditioner_is_symmetric_and_positive_definite() {
        let (_, mut nn) = preconditioner(4);
        let n = nn.n_interface;
        let op = NeumannOp {
            parts: RefCell::new(&mut nn.parts),
            exchange: &SingleProcess,
        };
        let x: Vec<f64> = (0..n).map(|i| ((i * 7) % 11) as f64 - 5.0).collect();
        let y: Vec<f64> = (0..n).map(|i| ((i * 3) % 5) as f64 - 2.0).collect();
        let (mut mx, mut my) = (vec![0.0; n], vec![0.0; n]);
        op.apply(&x, &mut mx);
        op.apply(&y, &mut my);
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
        let (xmy, ymx) = (dot(&x, &my), dot(&y, &mx));
        assert!(
            (xmy - ymx).abs() <= 1e-10 * xmy.abs().max(ymx.abs()),
            "{xmy} {ymx}"
        );
        assert!(dot(&x, &mx) > 0.0 && dot(&y, &my) > 0.0);
    }

    #[test]
    fn a_group_is_condensed_on_its_interior_neighbours_only() {
        // Interior dofs 0..4 (a chain 0–1–2–3), the group of dofs 4, 5 coupled to 2 and 3.
        let trip = [
            (0, 0, 4.0),
            (0, 1, -1.0),
            (1, 1, 4.0),
            (1, 2, -1.0),
            (2, 2, 4.0),
            (2, 3, -1.0),
            (3, 3, 5.0),
            (2, 4, -1.5),
            (3, 5, -2.0),
            (3, 4, 0.5),
            (4, 4, 6.0),
            (4, 5, 1.0),
            (5, 5, 7.0),
        ];
        let mut sym = Vec::new();
        for &(i, j, v) in &trip {
            sym.push((i, j, v));
            if i != j {
                sym.push((j, i, v));
            }
        }
        let kn = CsrMatrix::from_triplets(6, 6, &sym);
        let dense = |i: usize, j: usize| kn.get(i, j).unwrap_or(0.0);
        let mut weight: Vec<f64> = (4..6)
            .flat_map(|a| (4..6).map(move |c| (a, c)))
            .map(|(a, c)| dense(a, c))
            .collect();
        condense_on_neighbours(&kn, 4, &[0, 2], &mut weight);
        // Eliminate dofs 2 and 3 (dofs 0, 1 are not coupled to the group) by Gauss.
        let mut a = [[0.0; 4]; 4];
        for (r, &i) in [2, 3, 4, 5].iter().enumerate() {
            for (c, &j) in [2, 3, 4, 5].iter().enumerate() {
                a[r][c] = dense(i, j);
            }
        }
        for k in 0..2 {
            for r in k + 1..4 {
                let l = a[r][k] / a[k][k];
                for c in k..4 {
                    a[r][c] -= l * a[k][c];
                }
            }
        }
        let want = [a[2][2], a[2][3], a[3][2], a[3][3]];
        for (w, v) in weight.iter().zip(want) {
            assert!((w - v).abs() < 1e-13, "{weight:?} against {want:?}");
        }
    }
}
