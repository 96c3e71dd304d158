//! Free-dof stiffness assembly, unit elastic load and bond-removal updates.
//!
//! The global stiffness is `K = Σ_ij L_ijᵀ K_ij L_ij` over intact bonds (paper section
//! 2.2, eq. \[2\]); breaking bond ij changes it by `−L_ijᵀ K_ij L_ij` (section 2.2.2, step
//! 5), i.e. `4·n_dof²` entries. The matrix is stored in CSR with **both triangles** (full
//! symmetric storage), restricted to the free dofs of a [`DofMap`], columns sorted in
//! every row. Its pattern is that of *all* bonds of the model, intact or not: a broken
//! bond leaves explicit zeros (or round-off) so [`CsrMatrix::add_sym_block`] can update
//! values in place and a symbolic factorisation or preconditioner pattern stays valid.
//!
//! Assembly walks particles in order; row `(p, a)` holds the blocks of `p`'s neighbours
//! and of `p` itself in increasing particle order, so the work is O(nnz) with no search
//! and no sort.

use crate::element::local_dofs;
use crate::{BeamModel, DofMap};
use cholesky_updown::{CsrMatrix, SymBlock};

#[track_caller]
fn check_sizes(model: &BeamModel, dofmap: &DofMap, intact: &[bool]) {
    assert_eq!(
        dofmap.dofs_per_particle,
        model.dofs_per_particle(),
        "dof map and model disagree on dofs per particle"
    );
    assert_eq!(
        dofmap.n_dofs(),
        model.n_dofs(),
        "dof map and model disagree on the number of dofs"
    );
    assert_eq!(
        intact.len(),
        model.n_bonds(),
        "intact must have one flag per bond"
    );
}

/// Assembles the free-dof stiffness of the intact bonds on the pattern of all bonds.
///
/// # Panics
///
/// If `dofmap` does not match the model's dof count or `intact.len() != n_bonds`.
///
/// # Example
///
/// ```
/// # use beam_fem::*;
/// # use lattice_mesh::{Bond, Lattice};
/// # let lattice = Lattice { dim: 2, extent: [2.0, 1.0, 0.0],
/// #     nuclei: vec![[0.5, 0.5, 0.0], [1.5, 0.5, 0.0]], cell_measure: vec![1.0; 2],
/// #     boundary: vec![0; 2], bonds: vec![Bond { i: 0, j: 1, length: 1.0,
/// #     facet_measure: 1.0, facet_centroid: [1.0, 0.5, 0.0], normal: [1.0, 0.0, 0.0] }] };
/// # let material = Material { young: 1.0, inertia_factor: 1.0, eps_cr: 1.0,
/// #     theta_cr: 1.0, thickness: 1.0 };
/// let model = BeamModel::new(&lattice, &material)?;
/// let dofs = DofMap::new(2, 2, &[])?;
/// let k = assemble(&model, &dofs, &[false]); // bond broken: explicit zeros
/// assert_eq!(k.nnz(), full_nnz(&model));
/// assert!(k.values.iter().all(|&v| v == 0.0));
/// # Ok::<(), FemError>(())
/// ```
#[track_caller]
pub fn assemble(model: &BeamModel, dofmap: &DofMap, intact: &[bool]) -> CsrMatrix {
    assemble_selected(model, dofmap, intact, |_| true)
}

/// [`assemble`] restricted to the rows of the particles with `rows[p]`: the other rows
/// are empty, so a process that holds some parts of a decomposition stores only their
/// rows (with the same values, bit for bit, as the whole matrix's).
///
/// # Panics
///
/// As [`assemble`], and if `rows.len()` is not the number of particles.
#[track_caller]
pub fn assemble_rows(
    model: &BeamModel,
    dofmap: &DofMap,
    intact: &[bool],
    rows: &[bool],
) -> CsrMatrix {
    assert_eq!(
        rows.len(),
        model.n_particles(),
        "rows must have one flag per particle"
    );
    assemble_selected(model, dofmap, intact, |p| rows[p])
}

/// The diagonal of [`assemble`]'s matrix, bit for bit, without the matrix.
///
/// # Panics
///
/// As [`assemble`].
#[track_caller]
pub fn stiffness_diagonal(model: &BeamModel, dofmap: &DofMap, intact: &[bool]) -> Vec<f64> {
    check_sizes(model, dofmap, intact);
    let dofs = local_dofs(model.dim());
    let dpp = dofs.len();
    let mut diag = vec![0.0; dofmap.n_free];
    for p in 0..model.n_particles() {
        let block = particle_diagonal(model, p, intact);
        for (r, &lr) in dofs.iter().enumerate() {
            if let Some(f) = dofmap.free_index[p * dpp + r] {
                diag[f as usize] = block[lr][lr];
            }
        }
    }
    diag
}

/// The diagonal block of particle `p`: the sum of its intact bonds' `p`–`p` blocks, in
/// neighbour order.
fn particle_diagonal(model: &BeamModel, p: usize, intact: &[bool]) -> [[f64; 6]; 6] {
    let mut diag = [[0.0; 6]; 6];
    for nb in model.neighbours(p) {
        let b = nb.bond as usize;
        if intact[b] {
            let e = model.element(b);
            let p_is_j = e.j as usize == p;
            let kd = e.block3(p_is_j, p_is_j);
            for r in 0..6 {
                for c in 0..6 {
                    diag[r][c] += kd[r][c];
                }
            }
        }
    }
    diag
}

#[track_caller]
fn assemble_selected(
    model: &BeamModel,
    dofmap: &DofMap,
    intact: &[bool],
    keep: impl Fn(usize) -> bool,
) -> CsrMatrix {
    check_sizes(model, dofmap, intact);
    let dofs = local_dofs(model.dim());
    let dpp = dofs.len();
    let np = model.n_particles();
    let free = &dofmap.free_index;
    let n_free_of = |q: usize| {
        free[q * dpp..(q + 1) * dpp]
            .iter()
            .filter(|k| k.is_some())
            .count()
    };
    let n_free_p: Vec<usize> = (0..np).map(n_free_of).collect();

    let mut indptr = Vec::with_capacity(dofmap.n_free + 1);
    indptr.push(0usize);
    let mut nnz = 0usize;
    for p in 0..np {
        let row_len = if keep(p) {
            n_free_p[p]
                + model
                    .neighbours(p)
                    .iter()
                    .map(|n| n_free_p[n.particle as usize])
                    .sum::<usize>()
        } else {
            0
        };
        for _ in 0..n_free_p[p] {
            nnz += row_len;
            indptr.push(nnz);
        }
    }
    let mut indices: Vec<u32> = Vec::with_capacity(nnz);
    let mut data: Vec<f64> = Vec::with_capacity(nnz);
    let mut blocks: Vec<[[f64; 6]; 6]> = Vec::new();

    for p in 0..np {
        if n_free_p[p] == 0 || !keep(p) {
            continue;
        }
        let nbrs = model.neighbours(p);
        blocks.clear();
        let diag = particle_diagonal(model, p, intact);
        for nb in nbrs {
            let b = nb.bond as usize;
            if intact[b] {
                let e = model.element(b);
                let p_is_j = e.j as usize == p;
                blocks.push(e.block3(p_is_j, !p_is_j));
            } else {
                blocks.push([[0.0; 6]; 6]);
            }
        }
        let split = nbrs.partition_point(|n| (n.particle as usize) < p);
        let mut push_block = |q: usize, blk: &[[f64; 6]; 6], lr: usize| {
            for (c, &lc) in dofs.iter().enumerate() {
                if let Some(col) = free[q * dpp + c] {
                    indices.push(col);
                    data.push(blk[lr][lc]);
                }
            }
        };
        for (r, &lr) in dofs.iter().enumerate() {
            if free[p * dpp + r].is_none() {
                continue;
            }
            for k in 0..split {
                push_block(nbrs[k].particle as usize, &blocks[k], lr);
            }
            push_block(p, &diag, lr);
            for k in split..nbrs.len() {
                push_block(nbrs[k].particle as usize, &blocks[k], lr);
            }
        }
    }
    debug_assert_eq!(indices.len(), nnz);
    CsrMatrix {
        nrows: dofmap.n_free,
        ncols: dofmap.n_free,
        row_ptr: indptr,
        col_idx: indices,
        values: data,
    }
}

/// Number of stored entries of the full (all dofs, no Dirichlet) symmetric matrix:
/// `Σ_p (1 + neighbours(p))·dpp²`. This is what paper Table 1 tabulates.
pub fn full_nnz(model: &BeamModel) -> usize {
    let dpp = model.dofs_per_particle();
    (0..model.n_particles())
        .map(|p| (1 + model.neighbours(p).len()) * dpp * dpp)
        .sum()
}

/// The change of the free-dof stiffness when bond `bond` is removed:
/// `ΔK = −L_ijᵀ K_ij L_ij` restricted to the free dofs (paper section 2.2.2, step 5).
/// `dofs` are increasing (particle i's free dofs, then j's); `block` is row-major.
///
/// # Panics
///
/// If `bond >= n_bonds` or `dofmap` does not match the model.
#[track_caller]
pub fn bond_removal(model: &BeamModel, dofmap: &DofMap, bond: usize) -> SymBlock {
    assert_eq!(
        dofmap.n_dofs(),
        model.n_dofs(),
        "dof map does not match the model"
    );
    let e = model.element(bond);
    let dpp = model.dofs_per_particle();
    let m = 2 * dpp;
    let ke = e.stiffness(model.dim());
    let globals = element_dofs(e.i as usize, e.j as usize, dpp);
    let kept: Vec<usize> = (0..m)
        .filter(|&r| dofmap.free_index[globals[r]].is_some())
        .collect();
    let dofs = kept
        .iter()
        .map(|&r| dofmap.free_index[globals[r]].unwrap_or(0))
        .collect();
    let mut block = Vec::with_capacity(kept.len() * kept.len());
    for &r in &kept {
        for &c in &kept {
            block.push(-ke[r * m + c]);
        }
    }
    SymBlock { dofs, block }
}

/// Global dofs of an element (i's then j's), padded to 12.
#[inline]
pub(crate) fn element_dofs(i: usize, j: usize, dpp: usize) -> [usize; 12] {
    let mut g = [0usize; 12];
    for a in 0..dpp {
        g[a] = i * dpp + a;
        g[dpp + a] = j * dpp + a;
    }
    g
}

/// The unit elastic load on the free dofs, `f = −K_fp·u_p` with `u_p` the prescribed
/// values (paper section 2.2.2, step 1). Only intact bonds touching a particle with a
/// non-zero prescribed value contribute.
///
/// # Panics
///
/// If `dofmap` does not match the model's dof count or `intact.len() != n_bonds`.
#[track_caller]
pub fn load_vector(model: &BeamModel, dofmap: &DofMap, intact: &[bool]) -> Vec<f64> {
    check_sizes(model, dofmap, intact);
    let dpp = model.dofs_per_particle();
    let m = 2 * dpp;
    let loaded: Vec<bool> = (0..model.n_particles())
        .map(|p| {
            (0..dpp).any(|a| {
                let g = p * dpp + a;
                dofmap.free_index[g].is_none() && dofmap.prescribed_value[g] != 0.0
            })
        })
        .collect();
    let mut f = vec![0.0; dofmap.n_free];
    let mut ke = vec![0.0; m * m];
    for (b, e) in model.elements().iter().enumerate() {
        if !intact[b] || !(loaded[e.i as usize] || loaded[e.j as usize]) {
            continue;
        }
        e.stiffness_into(model.dim(), &mut ke);
        let g = element_dofs(e.i as usize, e.j as usize, dpp);
        for r in 0..m {
            let Some(fr) = dofmap.free_index[g[r]] else {
                continue;
            };
            let mut s = 0.0;
            for c in 0..m {
                if dofmap.free_index[g[c]].is_none() {
                    s += ke[r * m + c] * dofmap.prescribed_value[g[c]];
                }
            }
            f[fr as usize] -= s;
        }
    }
    f
}

/// End forces and moments `K_ij·u_ij` of bond `bond` in global axes (i's dofs then j's),
/// from the full displacement `u_full`, written into `out` (length `2·dpp`).
///
/// # Panics
///
/// If `bond` is out of range, `u_full.len() != n_dofs` or `out.len() != 2·dpp`.
#[track_caller]
pub fn element_forces(model: &BeamModel, u_full: &[f64], bond: usize, out: &mut [f64]) {
    let dpp = model.dofs_per_particle();
    let m = 2 * dpp;
    assert_eq!(u_full.len(), model.n_dofs(), "u_full has the wrong length");
    assert_eq!(out.len(), m, "out has the wrong length");
    let e = model.element(bond);
    let dofs = local_dofs(model.dim());
    let (i, j) = (e.i as usize, e.j as usize);
    out.fill(0.0);
    for (ai, a_is_j) in [false, true].into_iter().enumerate() {
        for b_is_j in [false, true] {
            let blk = e.block3(a_is_j, b_is_j);
            let q = if b_is_j { j } else { i };
            for (r, &lr) in dofs.iter().enumerate() {
                let mut s = 0.0;
                for (c, &lc) in dofs.iter().enumerate() {
                    s += blk[lr][lc] * u_full[q * dpp + c];
                }
                out[ai * dpp + r] += s;
            }
        }
    }
}
