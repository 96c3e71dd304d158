//! The numeric supernodal Cholesky factorisation `P K Pᵀ = L Lᵀ` on a [`Supernodes`]
//! structure (left-looking, as CHOLMOD's `cholmod_super_numeric` and faer's supernodal
//! `factorize_supernodal_numeric_llt`).
//!
//! Supernodes are factored in column order. For supernode `s` with columns `b..e`:
//! 1. its block is cleared and the entries `K[P⁻¹(i), P⁻¹(j)]`, `i ≥ j`, of its columns
//!    are added in, read from the full symmetric CSR of `K` through the permutation (no
//!    permuted copy of `K` is made);
//! 2. every *descendant* `d` (a supernode with pattern rows in `b..e`; the list is made
//!    once per structure, [`Descendants`]) subtracts `L_d[r, :] L_d[c, :]ᵀ` for its rows
//!    `r ≥ b` and its rows `c` in `b..e`: one dense product. When those rows are
//!    consecutive rows of `s`'s block (always so for the panels of one split supernode,
//!    where most of the work is) the product is accumulated straight into the block;
//!    otherwise into a scratch matrix whose lower part is then scattered;
//! 3. the diagonal block is factored in place (faer's dense Cholesky) and the rows below
//!    it become `L₂₁ = A₂₁ L₁₁⁻ᵀ` (faer's triangular solve).
//!
//! The strict upper triangle of a diagonal block is neither read nor kept meaningful.
//!
//! # Determinism
//! The order of every sum is fixed by the structure: descendants are applied in
//! increasing order, and faer's parallel dense kernels split output blocks between
//! threads, not sums. So the factor is bitwise the same for any thread count (tested).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltError, cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Accum, MatMut, MatRef, Par};

use crate::sparse::CsrMatrix;
use crate::supernodes::Supernodes;

/// Products of at most this many multiply-adds run on one thread.
const SEQ_PRODUCT: usize = 128 * 128 * 128;

/// For each supernode, the supernodes whose patterns have rows among its columns.
#[derive(Debug, Clone, Default)]
pub struct Descendants {
    ptr: Vec<usize>,
    list: Vec<usize>,
    /// Largest `rows × cols` of a descendant's product (the scratch it may need).
    max_product: usize,
    /// Widest supernode.
    max_cols: usize,
}

impl Descendants {
    /// The lists of `sn`, each increasing.
    pub fn new(sn: &Supernodes, super_of: &[usize]) -> Self {
        let ns = sn.n_supernodes();
        let mut count = vec![0usize; ns + 1];
        let mut max_product = 0;
        let for_each_target = |d: usize, f: &mut dyn FnMut(usize, usize, usize)| {
            let pat = sn.pattern(d);
            let mut p = 0;
            while p < pat.len() {
                let t = super_of[pat[p]];
                let end = sn.supernode_end()[t];
                let q = p + pat[p..].partition_point(|&i| i < end);
                f(t, pat.len() - p, q - p);
                p = q;
            }
        };
        for d in 0..ns {
            for_each_target(d, &mut |t, rows, cols| {
                count[t + 1] += 1;
                max_product = max_product.max(rows * cols);
            });
        }
        for t in 0..ns {
            count[t + 1] += count[t];
        }
        let mut next = count.clone();
        let mut list = vec![0; count[ns]];
        for d in 0..ns {
            for_each_target(d, &mut |t, _, _| {
                list[next[t]] = d;
                next[t] += 1;
            });
        }
        let max_cols = (0..ns)
            .map(|s| sn.supernode_end()[s] - sn.supernode_begin()[s])
            .max()
            .unwrap_or(0);
        Self {
            ptr: count,
            list,
            max_product,
            max_cols,
        }
    }

    fn of(&self, s: usize) -> &[usize] {
        &self.list[self.ptr[s]..self.ptr[s + 1]]
    }
}

/// Scratch of the factorisation, sized for one structure.
pub struct Workspace {
    /// `map[i]`: row of the current supernode's block holding matrix row `i`.
    map: Vec<usize>,
    product: Vec<f64>,
    stack: MemBuffer,
}

impl Workspace {
    /// Scratch for factoring on `sn` with `par`, or `None` if it cannot be allocated
    /// (the bytes asked for are returned).
    pub fn new(sn: &Supernodes, desc: &Descendants, par: Par) -> Result<Self, u64> {
        let req = cholesky_in_place_scratch::<f64>(desc.max_cols, par, Default::default());
        let stack = MemBuffer::try_new(req).map_err(|_| req.size_bytes() as u64)?;
        let mut product = Vec::new();
        product
            .try_reserve_exact(desc.max_product)
            .map_err(|_| 8 * desc.max_product as u64)?;
        product.resize(desc.max_product, 0.0);
        Ok(Self {
            map: vec![0; sn.nrows()],
            product,
            stack,
        })
    }
}

/// Why [`factorize`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// The pivot of this (permuted) column is not positive.
    Pivot(usize),
    /// The matrix has an entry outside the structure's pattern.
    OutsidePattern,
}

/// Factors `k` (full symmetric CSR, `fwd[i]`: original row of permuted row `i`, `inv` its
/// inverse) into `values` on the structure `sn`.
#[allow(clippy::too_many_arguments)]
pub fn factorize(
    sn: &Supernodes,
    desc: &Descendants,
    k: &CsrMatrix,
    fwd: &[usize],
    inv: &[usize],
    values: &mut [f64],
    par: Par,
    work: &mut Workspace,
) -> Result<(), Failure> {
    let vp = sn.col_ptr_for_val();
    for s in 0..sn.n_supernodes() {
        let (b, e) = (sn.supernode_begin()[s], sn.supernode_end()[s]);
        let w = e - b;
        let pat = sn.pattern(s);
        let ld = w + pat.len();
        for r in 0..w {
            work.map[b + r] = r;
        }
        for (t, &i) in pat.iter().enumerate() {
            work.map[i] = w + t;
        }
        let (head, tail) = values.split_at_mut(vp[s]);
        let blk = &mut tail[..ld * w];
        blk.fill(0.0);
        for j in b..e {
            let col = &mut blk[(j - b) * ld..(j - b + 1) * ld];
            let orig = fwd[j];
            for p in k.row_ptr[orig]..k.row_ptr[orig + 1] {
                let i = inv[k.col_idx[p] as usize];
                if i < j {
                    continue;
                }
                if i >= e && pat.get(work.map[i].wrapping_sub(w)) != Some(&i) {
                    return Err(Failure::OutsidePattern);
                }
                col[work.map[i]] += k.values[p];
            }
        }
        let list = desc.of(s);
        let mut at = 0;
        while at < list.len() {
            // The panels of one uncut supernode other than s's share their rows in s.
            let f = sn.family(list[at]);
            let mut end = at + 1;
            if f != sn.family(s) {
                while end < list.len() && sn.family(list[end]) == f {
                    end += 1;
                }
            }
            subtract_descendants(sn, head, &list[at..end], (b, e), blk, ld, par, work);
            at = end;
        }
        let l = MatMut::from_column_major_slice_mut(blk, ld, w);
        let (mut top, bot) = l.split_at_row_mut(w);
        match cholesky_in_place(
            top.as_mut(),
            Default::default(),
            par,
            MemStack::new(&mut work.stack),
            Default::default(),
        ) {
            Ok(_) => {}
            Err(LltError::NonPositivePivot { index }) => return Err(Failure::Pivot(b + index)),
        }
        solve_lower_triangular_in_place(top.as_ref(), bot.transpose_mut(), par);
    }
    Ok(())
}

/// Step 2 of the module doc for the descendants `group` (one, or panels of one uncut
/// supernode, which have the same rows in `b..e` and below) of the supernode with columns
/// `b..e` whose block is `blk` (leading dimension `ld`; `work.map` set for it). A group's
/// products are summed in the scratch before one scatter, so the scatter costs as for an
/// uncut supernode.
#[allow(clippy::too_many_arguments)]
#[inline]
fn subtract_descendants(
    sn: &Supernodes,
    done: &[f64],
    group: &[usize],
    (b, e): (usize, usize),
    blk: &mut [f64],
    ld: usize,
    par: Par,
    work: &mut Workspace,
) {
    let w = blk.len() / ld;
    let mut scattered: Option<(&[usize], usize)> = None;
    for (g, &d) in group.iter().enumerate() {
        let dw = sn.supernode_end()[d] - sn.supernode_begin()[d];
        let dpat = sn.pattern(d);
        let dld = dw + dpat.len();
        let base = sn.col_ptr_for_val()[d];
        let ld_mat = MatRef::from_column_major_slice(&done[base..base + dld * dw], dld, dw);
        let p0 = dpat.partition_point(|&i| i < b);
        let p1 = p0 + dpat[p0..].partition_point(|&i| i < e);
        let rows = &dpat[p0..];
        let (m, kk) = (rows.len(), p1 - p0);
        let a = ld_mat.subrows(dw + p0, m);
        let bt = ld_mat.subrows(dw + p0, kk).transpose();
        let par = if m * kk * dw > SEQ_PRODUCT {
            par
        } else {
            Par::Seq
        };
        let r0 = work.map[rows[0]];
        if work.map[rows[m - 1]] - r0 == m - 1 {
            let c0 = rows[0] - b;
            let target =
                MatMut::from_column_major_slice_mut(blk, ld, w).submatrix_mut(r0, c0, m, kk);
            matmul(target, Accum::Add, a, bt, -1.0, par);
            continue;
        }
        let prod = MatMut::from_column_major_slice_mut(&mut work.product[..m * kk], m, kk);
        let accum = if g == 0 { Accum::Replace } else { Accum::Add };
        matmul(prod, accum, a, bt, 1.0, par);
        scattered = Some((rows, kk));
    }
    let Some((rows, kk)) = scattered else { return };
    let m = rows.len();
    for (c, pc) in work.product[..m * kk].chunks_exact(m).enumerate() {
        let col = &mut blk[(rows[c] - b) * ld..(rows[c] - b + 1) * ld];
        for (&i, &v) in rows[c..].iter().zip(&pc[c..]) {
            col[work.map[i]] -= v;
        }
    }
}
