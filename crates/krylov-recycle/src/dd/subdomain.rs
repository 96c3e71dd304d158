//! One subdomain: the rows of its interior, split into `K_II` (factored, and kept
//! factored through every change by the up/downdates of [`UpdatableCholesky`]) and
//! `K_IΓ`, with the three local products the interface problem is made of.

use cholesky_updown::{CsrMatrix, SymBlock, UpdatableCholesky, UpdownParams};

use super::DdError;
use super::decomposition::Place;

/// The interior of one part and its coupling to the interface.
#[derive(Debug)]
pub struct Subdomain {
    pub(super) part: u32,
    /// Global dofs of the interior, increasing.
    pub(super) interior: Vec<u32>,
    /// `K_II` (interior numbering).
    pub(super) kii: CsrMatrix,
    /// `K_IΓ`: interior rows, interface columns.
    pub(super) kig: CsrMatrix,
    /// The factor of `K_II`; `None` for an empty interior.
    pub(super) factor: Option<UpdatableCholesky>,
    /// Interior-sized work vector.
    t: Vec<f64>,
}

/// `K_II` (interior numbering) and `K_IΓ` (interface columns) of part `part` from the
/// rows of its interior dofs (`rows`, one row per entry of `interior`, global columns).
///
/// # Errors
/// [`DdError::NotSeparated`] when a row couples to the interior of another part.
pub(super) fn split_rows(
    part: u32,
    interior: &[u32],
    rows: &CsrMatrix,
    place: &[Place],
    n_interface: usize,
) -> Result<(CsrMatrix, CsrMatrix), DdError> {
    let n_i = interior.len();
    debug_assert_eq!(rows.nrows, n_i);
    let mut tii = Vec::with_capacity(rows.nnz());
    let mut tig = Vec::new();
    for r in 0..n_i {
        let (cols, vals) = rows.row(r);
        for (&j, &v) in cols.iter().zip(vals) {
            match place[j as usize] {
                Place::Interior { part: q, index } if q == part => tii.push((r, index as usize, v)),
                Place::Interface { index } => tig.push((r, index as usize, v)),
                Place::Interior { part: q, .. } => {
                    return Err(DdError::NotSeparated {
                        dof: interior[r] as usize,
                        other: j as usize,
                        parts: (part, q),
                    });
                }
            }
        }
    }
    let kii = CsrMatrix::from_triplets(n_i, n_i, &tii);
    drop(tii);
    let kig = CsrMatrix::from_triplets(n_i, n_interface, &tig);
    Ok((kii, kig))
}

impl Subdomain {
    /// The subdomain of part `part` from the rows of its interior dofs (`rows`, one row
    /// per entry of `interior`, global columns).
    ///
    /// # Errors
    /// [`DdError::NotSeparated`] when a row couples to the interior of another part,
    /// [`DdError::Factor`] when `K_II` does not factor.
    pub fn new(
        part: u32,
        interior: Vec<u32>,
        rows: &CsrMatrix,
        place: &[Place],
        n_interface: usize,
        params: UpdownParams,
    ) -> Result<Self, DdError> {
        let n_i = interior.len();
        let (kii, kig) = split_rows(part, &interior, rows, place, n_interface)?;
        let factor = if n_i == 0 {
            None
        } else {
            Some(
                UpdatableCholesky::with_params(&kii, params)
                    .map_err(|e| DdError::Factor { part, source: e })?,
            )
        };
        Ok(Self {
            part,
            interior,
            kii,
            kig,
            factor,
            t: vec![0.0; n_i],
        })
    }

    /// Interior size.
    pub fn n_interior(&self) -> usize {
        self.interior.len()
    }

    /// Entries of the factor of `K_II`.
    pub fn factor_entries(&self) -> usize {
        self.factor.as_ref().map_or(0, |f| f.stats().nnz_l)
    }

    fn solve_t(&mut self) {
        if let Some(f) = self.factor.as_mut() {
            f.solve_in_place(&mut self.t)
                .expect("the factor is kept through every change (rollback on)");
        }
    }

    /// `y[j] −= Σ_r K_IΓ[r, j] t[r]`.
    fn scatter_transpose(kig: &CsrMatrix, t: &[f64], y: &mut [f64]) {
        for (r, &tr) in t.iter().enumerate() {
            let (cols, vals) = kig.row(r);
            for (&j, &v) in cols.iter().zip(vals) {
                y[j as usize] -= v * tr;
            }
        }
    }

    /// `y −= K_ΓI K_II⁻¹ K_IΓ x`: this subdomain's part of `S x` beyond `K_ΓΓ x`.
    pub(super) fn schur_apply(&mut self, x: &[f64], y: &mut [f64]) {
        if self.interior.is_empty() {
            return;
        }
        self.kig.spmv(x, &mut self.t);
        self.solve_t();
        Self::scatter_transpose(&self.kig, &self.t, y);
    }

    /// `y −= K_ΓI K_II⁻¹ f_I`: this subdomain's part of the condensed right side.
    pub(super) fn condense(&mut self, f_i: &[f64], y: &mut [f64]) {
        if self.interior.is_empty() {
            return;
        }
        self.t.copy_from_slice(f_i);
        self.solve_t();
        Self::scatter_transpose(&self.kig, &self.t, y);
    }

    /// `u_I = K_II⁻¹ (f_I − K_IΓ x)`.
    pub(super) fn interior_solution(&mut self, f_i: &[f64], x: &[f64], u_i: &mut [f64]) {
        if self.interior.is_empty() {
            return;
        }
        self.kig.spmv(x, &mut self.t);
        for (t, f) in self.t.iter_mut().zip(f_i) {
            *t = f - *t;
        }
        self.solve_t();
        u_i.copy_from_slice(&self.t);
    }

    /// The interior rows of `f − K u`, returned as their squared norm, and the
    /// subdomain's part `−K_ΓI u_I` of the interface rows, subtracted from `y`.
    pub(super) fn residual(&mut self, f_i: &[f64], u_i: &[f64], x: &[f64], y: &mut [f64]) -> f64 {
        if self.interior.is_empty() {
            return 0.0;
        }
        self.kig.spmv(x, &mut self.t);
        let mut sum = 0.0;
        for r in 0..self.interior.len() {
            let (cols, vals) = self.kii.row(r);
            let ku: f64 = cols
                .iter()
                .zip(vals)
                .map(|(&j, &v)| v * u_i[j as usize])
                .sum();
            let g = f_i[r] - ku - self.t[r];
            sum += g * g;
        }
        Self::scatter_transpose(&self.kig, u_i, y);
        sum
    }

    /// The change of `S` from `ΔK = Σ_q λ_q e_q e_qᵀ` (vectors `e_q` over the change's
    /// dofs, at `places`; rows of `vecs`, `q × m`) with the current `K_II`:
    /// `ΔS = Wᵀ G W`, `W = E_Γ − K_ΓI K_II⁻¹ E_I` (`q × n_Γ`, row-major) and
    /// `G = (Λ⁻¹ + E_Iᵀ K_II⁻¹ E_I)⁻¹` (the Woodbury form of the Schur complement of
    /// `K + ΔK`). Costs one sparse solve per term.
    ///
    /// # Errors
    /// [`DdError::SingularChange`] when `Λ⁻¹ + E_Iᵀ K_II⁻¹ E_I` is singular, i.e. when
    /// the change makes `K_II` singular.
    pub(super) fn schur_change(
        &mut self,
        places: &[Place],
        vecs: &[f64],
        lambda: &[f64],
        n_interface: usize,
    ) -> Result<(Vec<f64>, Vec<f64>), DdError> {
        let q = lambda.len();
        let m = places.len();
        let mut w = vec![0.0; q * n_interface];
        let mut z = vec![0.0; q * q];
        let interior = interior_entries(places);
        let dofs: Vec<u32> = interior.iter().map(|&(_, i)| i).collect();
        let mut y = vec![0.0; self.interior.len()];
        let mut vals = vec![0.0; dofs.len()];
        for p in 0..q {
            let e = &vecs[p * m..(p + 1) * m];
            let wp = &mut w[p * n_interface..(p + 1) * n_interface];
            for (a, place) in places.iter().enumerate() {
                if let Place::Interface { index } = *place {
                    wp[index as usize] += e[a];
                }
            }
            if dofs.is_empty() {
                continue;
            }
            for (v, &(a, _)) in vals.iter_mut().zip(&interior) {
                *v = e[a];
            }
            let factor = self.factor.as_mut().expect("an interior dof has a factor");
            factor
                .solve_sparse(&dofs, &vals, &mut y)
                .expect("the factor is kept through every change (rollback on)");
            for r in 0..q {
                let er = &vecs[r * m..(r + 1) * m];
                z[r * q + p] = interior.iter().map(|&(a, i)| er[a] * y[i as usize]).sum();
            }
            Self::scatter_transpose(&self.kig, &y, wp);
        }
        for r in 0..q {
            for p in 0..r {
                let s = 0.5 * (z[r * q + p] + z[p * q + r]);
                z[r * q + p] = s;
                z[p * q + r] = s;
            }
            z[r * q + r] += 1.0 / lambda[r];
        }
        let g = invert(&z, q).ok_or(DdError::SingularChange { part: self.part })?;
        Ok((w, g))
    }

    /// Adds the interior rows of `ΔK` (the change's entries `block`, `m × m`, on the
    /// dofs at `places`) to `K_II`, its factor and `K_IΓ`.
    ///
    /// # Errors
    /// [`DdError::Factor`] when the factor refuses the change (not positive definite;
    /// the factor and the matrices are then as before), [`DdError::Pattern`] for an
    /// entry outside the pattern.
    pub(super) fn apply_change(&mut self, places: &[Place], block: &[f64]) -> Result<(), DdError> {
        let m = places.len();
        let interior = interior_entries(places);
        if interior.is_empty() {
            return Ok(());
        }
        let mi = interior.len();
        let mut b = vec![0.0; mi * mi];
        for (x, &(a, _)) in interior.iter().enumerate() {
            for (y, &(c, _)) in interior.iter().enumerate() {
                b[x * mi + y] = block[a * m + c];
            }
        }
        let local = SymBlock::new(interior.iter().map(|&(_, i)| i).collect(), b);
        // Pattern first: a refused entry leaves everything unchanged.
        let mut kig_slots = Vec::new();
        for &(a, i) in &interior {
            for (c, place) in places.iter().enumerate() {
                if let Place::Interface { index } = *place {
                    let slot = self
                        .kig
                        .find(i as usize, index as usize)
                        .ok_or(DdError::Pattern { part: self.part })?;
                    kig_slots.push((slot, block[a * m + c]));
                }
            }
        }
        if let Some(f) = self.factor.as_mut() {
            f.update(&local).map_err(|e| DdError::Factor {
                part: self.part,
                source: e,
            })?;
        }
        self.kii
            .add_sym_block(&local)
            .map_err(|_| DdError::Pattern { part: self.part })?;
        for (slot, v) in kig_slots {
            self.kig.values[slot] += v;
        }
        Ok(())
    }
}

/// `(position in the change, interior index)` of the change's interior dofs.
fn interior_entries(places: &[Place]) -> Vec<(usize, u32)> {
    places
        .iter()
        .enumerate()
        .filter_map(|(a, p)| match *p {
            Place::Interior { index, .. } => Some((a, index)),
            Place::Interface { .. } => None,
        })
        .collect()
}

/// The inverse of the `q × q` matrix `a` by Gauss–Jordan elimination with partial
/// pivoting; `None` when a pivot vanishes against the matrix's scale.
pub(super) fn invert(a: &[f64], q: usize) -> Option<Vec<f64>> {
    let scale = a.iter().fold(0.0f64, |s, x| s.max(x.abs()));
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    let mut m = a.to_vec();
    let mut inv = vec![0.0; q * q];
    for i in 0..q {
        inv[i * q + i] = 1.0;
    }
    for c in 0..q {
        let p = (c..q).max_by(|&x, &y| m[x * q + c].abs().total_cmp(&m[y * q + c].abs()))?;
        if m[p * q + c].abs() <= 1e-14 * scale {
            return None;
        }
        for j in 0..q {
            m.swap(c * q + j, p * q + j);
            inv.swap(c * q + j, p * q + j);
        }
        let d = 1.0 / m[c * q + c];
        for j in 0..q {
            m[c * q + j] *= d;
            inv[c * q + j] *= d;
        }
        for r in 0..q {
            if r != c {
                let f = m[r * q + c];
                if f != 0.0 {
                    for j in 0..q {
                        m[r * q + j] -= f * m[c * q + j];
                        inv[r * q + j] -= f * inv[c * q + j];
                    }
                }
            }
        }
    }
    Some(inv)
}
