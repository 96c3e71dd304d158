//! Supernodal triangular solves `L y = b` and `Lᵀ x = y` on faer's supernodal value
//! storage, and the forward solve restricted to the elimination-tree reach of a sparse
//! right-hand side (Gilbert & Peierls 1988).
//!
//! Supernode `s` holds columns `begin..end` (`w = end − begin` of them) as one dense
//! column-major block of `ld = w + p` rows: the `w × w` diagonal block (lower triangle
//! read only), then the `p` rows of `pattern(s)`, all larger than `end − 1`.
//!
//! # Commentary
//! * Most supernodes of a 2D lattice are tiny (three columns for one node at the leaves),
//!   too small for a generic dense kernel's dispatch to pay off. A supernode
//!   of fewer than [`DENSE_COLS`] columns is solved with one contiguous pass per column
//!   over a gathered copy `g` of its rows (`g = [x_top; x_pattern]`): the forward pass is
//!   `g[k+1..] −= L[k+1.., k] g[k]` (an axpy), the backward pass
//!   `g[k] = (g[k] − L[k+1.., k] · g[k+1..]) / L[k, k]` (a dot product with four fixed
//!   partial sums). Wider supernodes (near the root) use faer's dense triangular solve
//!   and matrix–vector product: on the 240 k-dof benchmark lattice they were at least as
//!   fast as the loops there (clearly faster for the transposed product of the backward
//!   pass), and 32 beat 64, 128 and 256 as the threshold. Both are memory-bound; the
//!   measurements are in the [parent module](super).
//! * Everything is sequential and the summation order is fixed, so solves are bitwise
//!   deterministic on a given machine (faer's dense kernels choose their SIMD width at
//!   run time, so another CPU may round differently); they agree with faer's supernodal
//!   solve to round-off only.
//! * The reach of a set of rows in the elimination tree is the union of their paths to
//!   the root; in the supernodal tree the parent of `s` is the supernode holding the first
//!   row of its pattern (the pattern is closed along the tree, [`super::kernel::Layout`]).
//!   Parents have larger indices than children, so visiting the reach in increasing order
//!   is a topological order.
//!
//! # References
//! * J. R. Gilbert, T. Peierls (1988), *Sparse partial pivoting in time proportional to
//!   arithmetic operations*, SIAM J. Sci. Stat. Comput. 9(5):862–874,
//!   doi:10.1137/0909058 — the reach of a sparse right-hand side.
//! * T. A. Davis (2006), *Direct Methods for Sparse Linear Systems*, SIAM,
//!   doi:10.1137/1.9780898718881 — §3.2 (`cs_reach`, `cs_spsolve`) and Ch. 4 (for a
//!   Cholesky factor the reach is a union of elimination-tree paths).

use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::{Accum, MatMut, MatRef, Par};

use super::kernel::Layout;

/// Supernodes with at least this many columns go through faer's dense kernels.
pub(super) const DENSE_COLS: usize = 32;

/// Per-factor workspace of the solves, sized once per symbolic analysis.
#[derive(Debug, Default, Clone)]
pub(super) struct Work {
    /// The permuted right-hand side / solution.
    pub y: Vec<f64>,
    /// Gathered rows of one supernode (`ld` of the largest one).
    g: Vec<f64>,
    /// `parent[s]`: parent supernode, `usize::MAX` for a root.
    parent: Vec<usize>,
    /// Reach of the current sparse right-hand side (capacity: all supernodes).
    reach: Vec<usize>,
    /// `mark[s]`: supernode `s` is in `reach`. All false between solves.
    mark: Vec<bool>,
    /// Values of a sparse right-hand side built by the caller (room for 64 dofs; grown
    /// only for larger changes).
    pub rhs: Vec<f64>,
}

impl Work {
    pub fn new(sym: &SymbolicSupernodalCholesky<usize>, layout: &Layout) -> Self {
        let ns = sym.n_supernodes();
        let mut max_ld = 0;
        let parent = (0..ns)
            .map(|s| {
                let pat = sym.supernode(s).pattern();
                let w = sym.supernode_end()[s] - sym.supernode_begin()[s];
                max_ld = max_ld.max(w + pat.len());
                pat.first().map_or(usize::MAX, |&i| layout.super_of[i])
            })
            .collect();
        Self {
            y: vec![0.0; sym.nrows()],
            g: vec![0.0; max_ld],
            parent,
            reach: Vec::with_capacity(ns),
            mark: vec![false; ns],
            rhs: Vec::with_capacity(64),
        }
    }
}

/// Column range, pattern and value block of supernode `s`.
#[inline(always)]
fn supernode<'a>(
    sym: &'a SymbolicSupernodalCholesky<usize>,
    values: &'a [f64],
    s: usize,
) -> (usize, usize, &'a [usize], &'a [f64]) {
    let begin = sym.supernode_begin()[s];
    let w = sym.supernode_end()[s] - begin;
    let pattern = sym.supernode(s).pattern();
    let base = sym.col_ptr_for_val()[s];
    let blk = &values[base..base + (w + pattern.len()) * w];
    (begin, w, pattern, blk)
}

/// The forward step of supernode `s`: solves its diagonal block for its own rows of `y`
/// and subtracts their contribution from the rows of its pattern.
#[inline(always)]
fn forward_supernode(
    sym: &SymbolicSupernodalCholesky<usize>,
    values: &[f64],
    s: usize,
    y: &mut [f64],
    g: &mut [f64],
) {
    let (begin, w, pattern, blk) = supernode(sym, values, s);
    let p = pattern.len();
    let ld = w + p;
    if w >= DENSE_COLS {
        let l = MatRef::from_column_major_slice(blk, ld, w);
        let (top, bot) = l.split_at_row(w);
        let xt = &mut y[begin..begin + w];
        solve_lower_triangular_in_place(
            top,
            MatMut::from_column_major_slice_mut(xt, w, 1),
            Par::Seq,
        );
        let tmp = &mut g[..p];
        matmul(
            MatMut::from_column_major_slice_mut(tmp, p, 1),
            Accum::Replace,
            bot,
            MatRef::from_column_major_slice(xt, w, 1),
            1.0,
            Par::Seq,
        );
        for (&i, &t) in pattern.iter().zip(tmp.iter()) {
            y[i] -= t;
        }
        return;
    }
    let g = &mut g[..ld];
    g[..w].copy_from_slice(&y[begin..begin + w]);
    g[w..].fill(0.0);
    for (k, col) in blk.chunks_exact(ld).enumerate() {
        let xk = g[k] / col[k];
        g[k] = xk;
        for (gi, &l) in g[k + 1..].iter_mut().zip(&col[k + 1..]) {
            *gi -= l * xk;
        }
    }
    y[begin..begin + w].copy_from_slice(&g[..w]);
    for (&i, &t) in pattern.iter().zip(&g[w..]) {
        y[i] += t;
    }
}

/// The backward step of supernode `s`: its rows of `Lᵀ x = y`, given the solution on its
/// pattern.
#[inline(always)]
fn backward_supernode(
    sym: &SymbolicSupernodalCholesky<usize>,
    values: &[f64],
    s: usize,
    y: &mut [f64],
    g: &mut [f64],
) {
    let (begin, w, pattern, blk) = supernode(sym, values, s);
    let p = pattern.len();
    let ld = w + p;
    if w >= DENSE_COLS {
        let l = MatRef::from_column_major_slice(blk, ld, w);
        let (top, bot) = l.split_at_row(w);
        let tmp = &mut g[..p];
        for (t, &i) in tmp.iter_mut().zip(pattern) {
            *t = y[i];
        }
        let xt = &mut y[begin..begin + w];
        matmul(
            MatMut::from_column_major_slice_mut(xt, w, 1),
            Accum::Add,
            bot.transpose(),
            MatRef::from_column_major_slice(tmp, p, 1),
            -1.0,
            Par::Seq,
        );
        let xt = MatMut::from_column_major_slice_mut(xt, w, 1);
        solve_upper_triangular_in_place(top.transpose(), xt, Par::Seq);
        return;
    }
    let g = &mut g[..ld];
    g[..w].copy_from_slice(&y[begin..begin + w]);
    for (gi, &i) in g[w..].iter_mut().zip(pattern) {
        *gi = y[i];
    }
    for (k, col) in blk.chunks_exact(ld).enumerate().rev() {
        g[k] = (g[k] - dot(&col[k + 1..], &g[k + 1..])) / col[k];
    }
    y[begin..begin + w].copy_from_slice(&g[..w]);
}

/// `a · b` over the common length with four fixed partial sums (vectorisable, and the
/// same result on every machine).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let mut tail = 0.0;
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        tail += x * y;
    }
    let mut acc = [0.0; 4];
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `y ← L⁻¹ y`, all supernodes.
pub(super) fn forward(sym: &SymbolicSupernodalCholesky<usize>, values: &[f64], work: &mut Work) {
    for s in 0..sym.n_supernodes() {
        forward_supernode(sym, values, s, &mut work.y, &mut work.g);
    }
}

/// `y ← L⁻ᵀ y`, all supernodes.
pub(super) fn backward(sym: &SymbolicSupernodalCholesky<usize>, values: &[f64], work: &mut Work) {
    for s in (0..sym.n_supernodes()).rev() {
        backward_supernode(sym, values, s, &mut work.y, &mut work.g);
    }
}

/// `y ← L⁻¹ y` for a `y` that is zero outside the permuted `rows`: only the supernodes of
/// the reach of `rows` are visited. Returns the number of supernodes visited and of
/// entries of L read.
pub(super) fn forward_sparse(
    sym: &SymbolicSupernodalCholesky<usize>,
    layout: &Layout,
    values: &[f64],
    rows: impl Iterator<Item = usize>,
    work: &mut Work,
) -> (usize, usize) {
    let Work {
        y,
        g,
        parent,
        reach,
        mark,
        ..
    } = work;
    reach.clear();
    // Each path stops at the first supernode already reached, so every supernode of the
    // union is pushed once: O(|reach|) in all.
    let mut sorted = true;
    for i in rows {
        let mut s = layout.super_of[i];
        while s != usize::MAX && !mark[s] {
            mark[s] = true;
            sorted &= reach.last().is_none_or(|&r| r < s);
            reach.push(s);
            s = parent[s];
        }
    }
    // A later path joining the union below its top appends smaller indices.
    if !sorted {
        reach.sort_unstable();
    }
    let mut entries = 0;
    for &s in reach.iter() {
        mark[s] = false;
        forward_supernode(sym, values, s, y, g);
        let w = sym.supernode_end()[s] - sym.supernode_begin()[s];
        entries += w * (w + 1) / 2 + w * sym.supernode(s).pattern().len();
    }
    (reach.len(), entries)
}

#[cfg(test)]
mod tests {
    use super::super::{UpdatableCholesky, synthetic};
    use super::*;
    use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;

    fn sym(
        symbolic: &faer::sparse::linalg::cholesky::SymbolicCholesky<usize>,
    ) -> &SymbolicSupernodalCholesky<usize> {
        match symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(s) => s,
            SymbolicCholeskyRaw::Simplicial(_) => unreachable!(),
        }
    }

    /// The 40 × 40 lattice has supernodes on both sides of [`DENSE_COLS`], so the own
    /// kernel and faer's dense kernels both run, and the solve must still match faer's.
    #[test]
    fn both_kernels_run_and_match_faer() {
        let lat = synthetic::beam_lattice_2d(40, 40, 7);
        let mut chol = UpdatableCholesky::new(&lat.matrix).unwrap();
        let sy = sym(&chol.symbolic);
        let widths: Vec<usize> = (0..sy.n_supernodes())
            .map(|s| sy.supernode_end()[s] - sy.supernode_begin()[s])
            .collect();
        assert!(widths.iter().any(|&w| w >= DENSE_COLS));
        assert!(widths.iter().any(|&w| w < DENSE_COLS));
        let b: Vec<f64> = (0..lat.matrix.nrows)
            .map(|i| (i as f64 * 0.37).sin())
            .collect();
        let (mut x, mut xf) = (b.clone(), b.clone());
        chol.solve_in_place(&mut x).unwrap();
        chol.solve_in_place_faer(&mut xf).unwrap();
        let num: f64 = x.iter().zip(&xf).map(|(a, c)| (a - c).powi(2)).sum();
        let den: f64 = xf.iter().map(|c| c * c).sum();
        let rel = (num / den).sqrt();
        assert!(
            rel <= 1e-12,
            "own vs faer solve: relative difference {rel:e}"
        );
    }

    /// The restricted forward solve gives the full forward solve of the same sparse
    /// right-hand side exactly (the skipped supernodes only add zeros), and visits exactly
    /// the union of the tree paths of the rows.
    #[test]
    fn sparse_forward_is_full_forward_on_the_union_of_paths() {
        let lat = synthetic::beam_lattice_2d(30, 25, 12);
        let mut chol = UpdatableCholesky::new(&lat.matrix).unwrap();
        let n = chol.n;
        let cases: [&[usize]; 4] = [
            &[n / 2],
            &[3, 4, 5, n - 7],
            &[n - 1, 0, n / 3, n / 3, 2 * n / 3],
            &[],
        ];
        for rows in cases {
            let sy = sym(&chol.symbolic);
            let mut y0 = vec![0.0; n];
            for (q, &i) in rows.iter().enumerate() {
                y0[i] += 1.0 + q as f64;
            }
            let work = &mut chol.work;
            work.y.copy_from_slice(&y0);
            forward(sy, &chol.values, work);
            let full = work.y.clone();
            work.y.copy_from_slice(&y0);
            let (visited, _) =
                forward_sparse(sy, &chol.layout, &chol.values, rows.iter().copied(), work);
            assert!(
                full.iter().zip(&work.y).all(|(a, c)| a == c),
                "rows {rows:?}"
            );
            assert!(work.mark.iter().all(|&m| !m), "marks cleared");
            // The union of paths, walked independently through the column patterns.
            let mut expect = std::collections::BTreeSet::new();
            for &i in rows {
                let mut s = chol.layout.super_of[i];
                loop {
                    expect.insert(s);
                    match sy.supernode(s).pattern().first() {
                        Some(&r) => s = chol.layout.super_of[r],
                        None => break,
                    }
                }
            }
            assert_eq!(visited, expect.len(), "rows {rows:?}");
            assert_eq!(work.reach, expect.into_iter().collect::<Vec<_>>());
        }
    }
}
