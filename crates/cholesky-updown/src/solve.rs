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
//! * The summation order is fixed, so solves are bitwise deterministic on a given machine (faer's dense kernels choose their SIMD width at
//!   run time, so another CPU may round differently); they agree with faer's supernodal
//!   solve to round-off only.
//! * With several threads the backward solve runs independent subtrees at once
//!   ([`Schedule`]): first the supernodes above them, one after the other, then each
//!   thread its own subtrees. A supernode reads only its ancestors' rows and writes only
//!   its own, so every entry is computed exactly as with one thread. (The forward solve
//!   adds into the ancestors' rows from both sides of a split, so it stays sequential.)
//! * The reach of a set of rows in the elimination tree is the union of their paths to
//!   the root; in the supernodal tree the parent of `s` is the supernode holding the first
//!   row of its pattern (the pattern is closed along the tree, [`crate::sweep::Layout`]).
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

use crate::supernodes::Supernodes;
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Accum, MatMut, MatRef, Par};

use crate::sweep::{Layout, Shared};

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
    /// How the backward solve is split between threads (`None`: one thread).
    schedule: Option<Schedule>,
    /// One gather buffer per thread of the schedule.
    gs: Vec<Vec<f64>>,
    /// Threads of the solves (1: sequential).
    threads: usize,
}

/// A split of the supernodal tree for the backward solve on several threads: the
/// supernodes of `top` (every ancestor of the subtrees, in decreasing order) first, then
/// each bin's subtrees on its own thread.
#[derive(Debug, Clone)]
struct Schedule {
    top: Vec<usize>,
    /// `bins[k]`: the supernodes of thread `k`'s subtrees, in decreasing order (parents
    /// have larger indices than their children, so that is a valid order; the subtrees
    /// need not be contiguous ranges, and with a given nested-dissection ordering they
    /// are not).
    bins: Vec<Vec<usize>>,
    /// Subtrees dealt to the bins.
    subtrees: usize,
}

impl Schedule {
    /// Splits the tree for `threads` threads: the heaviest subtree (by entries of L) is
    /// replaced by its children while it holds more than its share of what is left,
    /// then the subtrees are dealt to the least-loaded thread, heaviest first. `None`
    /// when the tree does not split (a chain).
    fn new(parent: &[usize], weight: &[usize], threads: usize) -> Option<Self> {
        let ns = parent.len();
        if threads <= 1 || ns == 0 {
            return None;
        }
        let mut subtree = weight.to_vec();
        let mut children = vec![Vec::new(); ns];
        let mut roots = Vec::new();
        for s in 0..ns {
            match parent[s] {
                usize::MAX => roots.push(s),
                p if p > s => {
                    subtree[p] += subtree[s];
                    children[p].push(s);
                }
                _ => return None,
            }
        }
        let mut frontier = roots;
        let mut top = Vec::new();
        // Bounded so that a pathological tree cannot make the top part large.
        for _ in 0..4 * ns.min(1024) {
            let total: usize = frontier.iter().map(|&s| subtree[s]).sum();
            let (at, &h) = frontier
                .iter()
                .enumerate()
                .max_by_key(|&(_, &s)| (subtree[s], std::cmp::Reverse(s)))?;
            if children[h].is_empty() || subtree[h] * threads * 10 <= total * 11 {
                break;
            }
            frontier.swap_remove(at);
            top.push(h);
            frontier.extend_from_slice(&children[h]);
        }
        if frontier.len() < 2 {
            return None;
        }
        frontier.sort_by_key(|&s| (std::cmp::Reverse(subtree[s]), s));
        let nbins = threads.min(frontier.len());
        let mut load = vec![0usize; nbins];
        // bin_of[s]: the bin of s's subtree; MAX for the top part.
        let mut bin_of = vec![usize::MAX; ns];
        let mut in_top = vec![false; ns];
        for &s in &top {
            in_top[s] = true;
        }
        for &s in &frontier {
            let k = (0..nbins).min_by_key(|&k| (load[k], k)).expect("≥ 1 bin");
            load[k] += subtree[s];
            bin_of[s] = k;
        }
        let mut bins = vec![Vec::new(); nbins];
        for s in (0..ns).rev() {
            if bin_of[s] == usize::MAX && parent[s] != usize::MAX && !in_top[s] {
                bin_of[s] = bin_of[parent[s]];
            }
            if bin_of[s] != usize::MAX {
                bins[bin_of[s]].push(s);
            }
        }
        top.sort_unstable_by(|a, b| b.cmp(a));
        Some(Self {
            top,
            bins,
            subtrees: frontier.len(),
        })
    }
}

impl Work {
    /// Subtrees the backward solve runs on separate threads (0 without a schedule).
    pub fn backward_subtrees(&self) -> usize {
        self.schedule.as_ref().map_or(0, |s| s.subtrees)
    }

    pub fn new(sym: &Supernodes, layout: &Layout, threads: usize) -> Self {
        let ns = sym.n_supernodes();
        let mut max_ld = 0;
        let parent: Vec<usize> = (0..ns)
            .map(|s| {
                let pat = sym.pattern(s);
                let w = sym.supernode_end()[s] - sym.supernode_begin()[s];
                max_ld = max_ld.max(w + pat.len());
                pat.first().map_or(usize::MAX, |&i| layout.super_of[i])
            })
            .collect();
        let weight: Vec<usize> = (0..ns).map(|s| entries(sym, s)).collect();
        let schedule = Schedule::new(&parent, &weight, threads);
        let gs = match &schedule {
            Some(sc) => vec![vec![0.0; max_ld]; sc.bins.len()],
            None => Vec::new(),
        };
        Self {
            y: vec![0.0; sym.nrows()],
            g: vec![0.0; max_ld],
            parent,
            reach: Vec::with_capacity(ns),
            mark: vec![false; ns],
            rhs: Vec::with_capacity(64),
            schedule,
            gs,
            threads: threads.max(1),
        }
    }
}

/// Entries of L in supernode `s`: the lower triangle of its diagonal block and its
/// pattern rows.
pub(super) fn entries(sym: &Supernodes, s: usize) -> usize {
    let w = sym.supernode_end()[s] - sym.supernode_begin()[s];
    w * (w + 1) / 2 + w * sym.pattern(s).len()
}

/// Column range, pattern and value block of supernode `s`.
#[inline(always)]
fn supernode<'a>(
    sym: &'a Supernodes,
    values: &'a [f64],
    s: usize,
) -> (usize, usize, &'a [usize], &'a [f64]) {
    let begin = sym.supernode_begin()[s];
    let w = sym.supernode_end()[s] - begin;
    let pattern = sym.pattern(s);
    let base = sym.col_ptr_for_val()[s];
    let blk = &values[base..base + (w + pattern.len()) * w];
    (begin, w, pattern, blk)
}

/// The forward step of supernode `s`: solves its diagonal block for its own rows of `y`
/// and subtracts their contribution from the rows of its pattern.
#[inline(always)]
fn forward_supernode(sym: &Supernodes, values: &[f64], s: usize, y: &mut [f64], g: &mut [f64]) {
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

/// The backward step of supernode `s`: its rows of `Lᵀ x = y` (`own`, the rows
/// `begin..begin + w` of `y`), given the solution on its pattern (`above(i)`: row `i` of
/// `y`, an ancestor's).
#[inline(always)]
fn backward_supernode(
    sym: &Supernodes,
    values: &[f64],
    s: usize,
    own: &mut [f64],
    above: impl Fn(usize) -> f64,
    g: &mut [f64],
    threads: usize,
) {
    let (_, w, pattern, blk) = supernode(sym, values, s);
    let p = pattern.len();
    let ld = w + p;
    let g = &mut g[..ld];
    g[..w].copy_from_slice(own);
    for (gi, &i) in g[w..].iter_mut().zip(pattern) {
        *gi = above(i);
    }
    if w < DENSE_COLS {
        backward_narrow(blk, ld, w, g);
    } else {
        backward_wide(blk, ld, w, g, threads);
    }
    own.copy_from_slice(&g[..w]);
}

crate::simd::multiversion!(fn backward_narrow[](blk: &[f64], ld: usize, w: usize, g: &mut [f64]) = backward_narrow_body[]);

/// `g[..w] ← L_top⁻ᵀ (g[..w] − L_botᵀ g[w..])` for a supernode of `w < DENSE_COLS`
/// columns (through `backward_narrow`, compiled for the CPU's vector width): first every
/// column's dot product with the pattern rows (independent of each other, so they
/// overlap in the pipeline), then the back substitution in the small triangle.
#[inline(always)]
fn backward_narrow_body(blk: &[f64], ld: usize, w: usize, g: &mut [f64]) {
    let (top, below) = g[..ld].split_at_mut(w);
    let mut part = [0.0; DENSE_COLS];
    for (k, p) in part[..w].iter_mut().enumerate() {
        *p = dot(&blk[k * ld + w..(k + 1) * ld], below);
    }
    for k in (0..w).rev() {
        let col = &blk[k * ld..k * ld + w];
        top[k] = (top[k] - part[k] - dot(&col[k + 1..], &top[k + 1..])) / col[k];
    }
}

/// Columns of a wide supernode whose dot products with the rows below them are formed
/// together in [`backward_wide`].
const WIDE_BLOCK: usize = 64;

/// Dot products (columns × rows) from which [`backward_wide`] splits a block's between
/// threads.
const PAR_MIN_DOT: usize = 1 << 15;

/// `g[..w] ← L_top⁻ᵀ (g[..w] − L_botᵀ g[w..])` for a supernode of `w ≥ DENSE_COLS`
/// columns (`blk`, `ld` rows, column-major), by blocks of [`WIDE_BLOCK`] columns from the
/// last: first each column's dot product with the rows below the block (long, one
/// stream per column, split between `threads` when large), then the block's own
/// triangle. The blocks do not depend on the thread count, so neither does the result.
fn backward_wide(blk: &[f64], ld: usize, w: usize, g: &mut [f64], threads: usize) {
    let mut partial = [0.0; WIDE_BLOCK];
    let mut c1 = w;
    while c1 > 0 {
        let c0 = c1.saturating_sub(WIDE_BLOCK);
        let below = &g[c1..ld];
        let part = &mut partial[..c1 - c0];
        let dots = |part: &mut [f64], first: usize| {
            for (k, d) in part.iter_mut().enumerate() {
                let col = &blk[(first + k) * ld..(first + k + 1) * ld];
                *d = dot_long(&col[c1..], below);
            }
        };
        if threads > 1 && part.len() * below.len() >= PAR_MIN_DOT {
            let chunk = part.len().div_ceil(threads);
            rayon::scope(|sc| {
                let mut chunks = part.chunks_mut(chunk).enumerate();
                let (_, head) = chunks.next().expect("a nonempty block");
                for (q, c) in chunks {
                    sc.spawn(move |_| dots(c, c0 + q * chunk));
                }
                dots(head, c0);
            });
        } else {
            dots(part, c0);
        }
        for k in (c0..c1).rev() {
            let col = &blk[k * ld..(k + 1) * ld];
            g[k] = (g[k] - partial[k - c0] - dot(&col[k + 1..c1], &g[k + 1..c1])) / col[k];
        }
        c1 = c0;
    }
}

crate::simd::multiversion!(fn dot_long[](a: &[f64], b: &[f64]) -> f64 = dot_long_body[]);

/// `a · b` with sixteen fixed partial sums, for long streams (through `dot_long`,
/// compiled for the CPU's vector width, [`crate::simd`]).
#[inline(always)]
fn dot_long_body(a: &[f64], b: &[f64]) -> f64 {
    const L: usize = 16;
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let (ca, cb) = (a.chunks_exact(L), b.chunks_exact(L));
    let mut tail = 0.0;
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        tail += x * y;
    }
    let mut acc = [0.0; L];
    for (x, y) in ca.zip(cb) {
        for l in 0..L {
            acc[l] += x[l] * y[l];
        }
    }
    let mut width = L;
    while width > 1 {
        width /= 2;
        for l in 0..width {
            acc[l] += acc[l + width];
        }
    }
    acc[0] + tail
}

/// Lines of a block [`prefetch_supernode`] asks for at most: the start of a wide block is
/// enough for the hardware prefetcher to follow, and asking for all of a 3D panel (up to
/// megabytes) would evict what is being read.
const PREFETCH_LINES: usize = 256;

/// Asks for the start of supernode `s`'s values and pattern one step ahead of its
/// backward step: the blocks of a 2D factor are short (most under 1 KB) and visited in
/// decreasing address order, so the hardware prefetcher alone meets each one too late.
/// (On the PA factor the backward solve took 0.85 of its time with this hint for the
/// next supernode; the first 2 KB of the third next gained less.)
#[inline(always)]
fn prefetch_supernode(sym: &Supernodes, values: &[f64], s: usize) {
    let w = sym.supernode_end()[s] - sym.supernode_begin()[s];
    let pattern = sym.pattern(s);
    let base = sym.col_ptr_for_val()[s];
    let len = ((w + pattern.len()) * w).min(8 * PREFETCH_LINES);
    crate::simd::prefetch(values, base, base + len);
    crate::simd::prefetch(pattern, 0, pattern.len().min(8 * PREFETCH_LINES));
}

/// [`backward_supernode`] on the whole of `y`.
#[inline(always)]
fn backward_in(
    sym: &Supernodes,
    values: &[f64],
    s: usize,
    y: &mut [f64],
    g: &mut [f64],
    threads: usize,
) {
    let (begin, end) = (sym.supernode_begin()[s], sym.supernode_end()[s]);
    // The pattern rows are all at or after `end`.
    let (head, tail) = y.split_at_mut(end);
    backward_supernode(
        sym,
        values,
        s,
        &mut head[begin..],
        |i| tail[i - end],
        g,
        threads,
    );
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
pub(super) fn forward(sym: &Supernodes, values: &[f64], work: &mut Work) {
    for s in 0..sym.n_supernodes() {
        forward_supernode(sym, values, s, &mut work.y, &mut work.g);
    }
}

/// `y ← L⁻ᵀ y`, all supernodes. With a `pool` (of `work`'s thread count) the wide
/// supernodes above the split of the work's [`Schedule`] share their dot products
/// between the threads, and the subtrees below it run on one thread each.
pub(super) fn backward(
    sym: &Supernodes,
    values: &[f64],
    work: &mut Work,
    pool: Option<&rayon::ThreadPool>,
) {
    let Some(pool) = pool else {
        for s in (0..sym.n_supernodes()).rev() {
            if s > 0 {
                prefetch_supernode(sym, values, s - 1);
            }
            backward_in(sym, values, s, &mut work.y, &mut work.g, 1);
        }
        return;
    };
    let Work {
        y,
        g,
        schedule,
        gs,
        threads,
        ..
    } = work;
    let threads = *threads;
    pool.install(|| {
        let Some(schedule) = schedule else {
            for s in (0..sym.n_supernodes()).rev() {
                if s > 0 {
                    prefetch_supernode(sym, values, s - 1);
                }
                backward_in(sym, values, s, y, g, threads);
            }
            return;
        };
        for &s in &schedule.top {
            backward_in(sym, values, s, y, g, threads);
        }
        let y = Shared(y.as_mut_ptr());
        rayon::scope(|sc| {
            for (bin, g) in schedule.bins.iter().zip(gs.iter_mut()) {
                sc.spawn(move |_| {
                    let y = y;
                    for (q, &s) in bin.iter().enumerate() {
                        if let Some(&next) = bin.get(q + 1) {
                            prefetch_supernode(sym, values, next);
                        }
                        let (begin, end) = (sym.supernode_begin()[s], sym.supernode_end()[s]);
                        // SAFETY: rows begin..end belong to supernode s of this thread's
                        // subtree: no other thread reads or writes them while it runs
                        // (other subtrees' patterns hold only their own ancestors), and
                        // `above` reads rows of s's ancestors, final before this thread
                        // reaches s (they are in `top`, or earlier in this subtree).
                        let own =
                            unsafe { std::slice::from_raw_parts_mut(y.0.add(begin), end - begin) };
                        let above = |i: usize| unsafe { *y.0.add(i) };
                        backward_supernode(sym, values, s, own, above, g, 1);
                    }
                });
            }
        });
    });
}

/// `y ← L⁻¹ y` for a `y` that is zero outside the permuted `rows`: only the supernodes of
/// the reach of `rows` are visited. Returns the number of supernodes visited and of
/// entries of L read.
pub(super) fn forward_sparse(
    sym: &Supernodes,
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
    let mut read = 0;
    for &s in reach.iter() {
        mark[s] = false;
        forward_supernode(sym, values, s, y, g);
        read += entries(sym, s);
    }
    (reach.len(), read)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{UpdatableCholesky, synthetic};

    /// The blocked backward step of a wide supernode: the same bits with 1 and 3 threads
    /// (blocks large enough to be split), and the dense back substitution
    /// `x = L_topᵀ⁻¹ (y − L_botᵀ z)` written out here to round-off.
    #[test]
    fn wide_backward_splits_between_threads_with_the_same_bits() {
        let (w, p) = (200, 700);
        let ld = w + p;
        let mut state = 0x2545_f491_u64;
        let mut rnd = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        // Column-major block, diagonally dominant lower triangle on top.
        let mut blk: Vec<f64> = (0..ld * w).map(|_| rnd()).collect();
        for k in 0..w {
            blk[k * ld + k] = 4.0 + w as f64 * 0.01;
        }
        let g0: Vec<f64> = (0..ld).map(|_| rnd()).collect();
        assert!(WIDE_BLOCK * p >= PAR_MIN_DOT, "the test must split");
        let mut one = g0.clone();
        backward_wide(&blk, ld, w, &mut one, 1);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let mut three = g0.clone();
        pool.install(|| backward_wide(&blk, ld, w, &mut three, 3));
        assert_eq!(one, three);
        let mut x = g0.clone();
        for k in (0..w).rev() {
            let mut acc = x[k];
            for i in k + 1..ld {
                acc -= blk[k * ld + i] * x[i];
            }
            x[k] = acc / blk[k * ld + k];
        }
        let err = (0..w).map(|k| (x[k] - one[k]).abs()).fold(0.0, f64::max);
        let scale = x[..w].iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(err <= 1e-12 * scale, "error {err:e} vs scale {scale:e}");
        assert_eq!(&one[w..], &g0[w..], "rows below are inputs only");
    }

    /// The 40 × 40 lattice has supernodes on both sides of [`DENSE_COLS`], so the own
    /// kernel and faer's dense kernels both run, and the solve must still match faer's
    /// own sparse Cholesky of the same matrix.
    #[test]
    fn both_kernels_run_and_match_faer() {
        let lat = synthetic::spring_network_2d(40, 40, 7);
        let mut chol = UpdatableCholesky::new(&lat.matrix).unwrap();
        let sy = &chol.supernodes;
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
        crate::reference::solve(&lat.matrix, &mut xf).unwrap();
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
        let lat = synthetic::spring_network_2d(30, 25, 12);
        let mut chol = UpdatableCholesky::new(&lat.matrix).unwrap();
        let n = chol.n;
        let cases: [&[usize]; 4] = [
            &[n / 2],
            &[3, 4, 5, n - 7],
            &[n - 1, 0, n / 3, n / 3, 2 * n / 3],
            &[],
        ];
        for rows in cases {
            let sy = &chol.supernodes;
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
                    match sy.pattern(s).first() {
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
