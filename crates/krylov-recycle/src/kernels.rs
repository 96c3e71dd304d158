//! Vector and sparse kernels (SpMV, dot, axpy) on one or several threads, with results
//! identical bit for bit whatever the thread count.
//!
//! # Commentary
//! Floating-point addition is not associative, so a parallel reduction whose tree depends
//! on the number of threads (or on work stealing) changes the last bits of every dot
//! product and, through CG, the iteration counts. Here every reduction is over *fixed*
//! blocks whose boundaries depend only on the vector length ([`dot_block_len`]); each
//! block is summed sequentially (with the same four-way unrolled loop on every thread
//! count) and the block sums are added in index order. SpMV rows are independent and
//! axpy is elementwise, so chunking them cannot change any bit. Nothing here allocates:
//! the block sums live in a fixed-size stack array.

use rayon::prelude::*;

use crate::csr::CsrMatrix;

/// Maximum number of blocks of a reduction (the block sums live on the stack).
const MAX_BLOCKS: usize = 256;
/// Minimum block length of a reduction.
const MIN_BLOCK: usize = 4096;
/// Rows per parallel SpMV task.
const SPMV_ROWS: usize = 2048;
/// Elements per parallel axpy task.
const AXPY_CHUNK: usize = 16384;

/// Block length used by every reduction on vectors of length `n`: a function of `n`
/// only, never of the thread count.
#[inline]
pub fn dot_block_len(n: usize) -> usize {
    MIN_BLOCK.max(n.div_ceil(MAX_BLOCKS))
}

/// `x > 0` (false for NaN): the curvature and pivot tests.
#[inline]
pub fn positive(x: f64) -> bool {
    x > 0.0
}

crate::simd::multiversion!(fn dot_seq[](x: &[f64], y: &[f64]) -> f64 = dot_seq_body[]);

/// Sequential dot product of one block, four-way unrolled (fixed order); called through
/// `dot_seq`, compiled for the CPU's vector width ([`crate::simd`]).
#[inline(always)]
fn dot_seq_body(x: &[f64], y: &[f64]) -> f64 {
    let mut s = [0.0f64; 4];
    let xc = x.chunks_exact(4);
    let yc = y.chunks_exact(4);
    let (xr, yr) = (xc.remainder(), yc.remainder());
    for (a, b) in xc.zip(yc) {
        s[0] += a[0] * b[0];
        s[1] += a[1] * b[1];
        s[2] += a[2] * b[2];
        s[3] += a[3] * b[3];
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for (a, b) in xr.iter().zip(yr) {
        t += a * b;
    }
    t
}

crate::simd::multiversion!(fn accumulate[](acc: &mut [f64], c: f64, row: &[f64]) = accumulate_body[]);

/// `acc += c · row` (through `accumulate`, like `dot_seq`).
#[inline(always)]
fn accumulate_body(acc: &mut [f64], c: f64, row: &[f64]) {
    for (a, r) in acc.iter_mut().zip(row) {
        *a += c * r;
    }
}

/// `y[i] = (A x)[i]` for the rows `row0 .. row0 + y.len()`.
#[inline]
pub(crate) fn spmv_rows(a: &CsrMatrix, row0: usize, x: &[f64], y: &mut [f64]) {
    for (k, yi) in y.iter_mut().enumerate() {
        let i = row0 + k;
        let (lo, hi) = (a.row_ptr[i], a.row_ptr[i + 1]);
        let cols = &a.col_idx[lo..hi];
        let vals = &a.values[lo..hi];
        // Four interleaved sums cut the dependent-add chain (rows hold ~20 entries; the
        // chain, not memory, bounded the one-sum loop); the order is fixed all the same.
        let (cp, vp) = (cols.chunks_exact(4), vals.chunks_exact(4));
        let (cr, vr) = (cp.remainder(), vp.remainder());
        let mut s = [0.0f64; 4];
        for (c, v) in cp.zip(vp) {
            s[0] += v[0] * x[c[0] as usize];
            s[1] += v[1] * x[c[1] as usize];
            s[2] += v[2] * x[c[2] as usize];
            s[3] += v[3] * x[c[3] as usize];
        }
        let mut t = (s[0] + s[1]) + (s[2] + s[3]);
        for (&c, &v) in cr.iter().zip(vr) {
            t += v * x[c as usize];
        }
        *yi = t;
    }
}

/// Where kernels run: the calling thread, or a private rayon pool of fixed size.
pub struct Exec {
    pool: Option<rayon::ThreadPool>,
    threads: usize,
}

impl std::fmt::Debug for Exec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Exec")
            .field("threads", &self.threads)
            .finish()
    }
}

impl Exec {
    /// `threads ≤ 1` runs on the calling thread; otherwise a private pool of `threads`
    /// workers is built (falls back to sequential if the pool cannot be created).
    pub fn new(threads: usize) -> Self {
        if threads <= 1 {
            return Self::seq();
        }
        match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
            Ok(pool) => Self {
                pool: Some(pool),
                threads,
            },
            Err(_) => Self::seq(),
        }
    }

    /// Sequential execution.
    pub fn seq() -> Self {
        Self {
            pool: None,
            threads: 1,
        }
    }

    /// Number of threads.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Dot product with a thread-count independent reduction order.
    ///
    /// # Panics
    /// On length mismatch.
    #[track_caller]
    pub fn dot(&self, x: &[f64], y: &[f64]) -> f64 {
        assert_eq!(x.len(), y.len());
        let n = x.len();
        let bl = dot_block_len(n);
        let nb = n.div_ceil(bl);
        let mut sums = [0.0f64; MAX_BLOCKS];
        let sums = &mut sums[..nb];
        match &self.pool {
            Some(pool) if nb > 1 => pool.install(|| {
                sums.par_iter_mut()
                    .zip(x.par_chunks(bl).zip(y.par_chunks(bl)))
                    .for_each(|(s, (a, b))| *s = dot_seq(a, b));
            }),
            _ => {
                for (s, (a, b)) in sums.iter_mut().zip(x.chunks(bl).zip(y.chunks(bl))) {
                    *s = dot_seq(a, b);
                }
            }
        }
        let mut t = 0.0;
        for s in sums.iter() {
            t += s;
        }
        t
    }

    /// Euclidean norm, `sqrt(dot(x, x))`.
    pub fn norm(&self, x: &[f64]) -> f64 {
        self.dot(x, x).sqrt()
    }

    /// `y += a·x`.
    ///
    /// # Panics
    /// On length mismatch.
    #[track_caller]
    pub fn axpy(&self, a: f64, x: &[f64], y: &mut [f64]) {
        self.zip_chunks(x, y, |yc, xc| {
            for (yi, xi) in yc.iter_mut().zip(xc) {
                *yi += a * xi;
            }
        });
    }

    /// `y = x + b·y`.
    ///
    /// # Panics
    /// On length mismatch.
    #[track_caller]
    pub fn xpby(&self, x: &[f64], b: f64, y: &mut [f64]) {
        self.zip_chunks(x, y, |yc, xc| {
            for (yi, xi) in yc.iter_mut().zip(xc) {
                *yi = xi + b * *yi;
            }
        });
    }

    /// Applies the element-wise `f(y_chunk, x_chunk)` over fixed chunks, in parallel
    /// when a pool exists (element-wise, so the result does not depend on the split).
    #[track_caller]
    fn zip_chunks(&self, x: &[f64], y: &mut [f64], f: impl Fn(&mut [f64], &[f64]) + Sync + Send) {
        assert_eq!(x.len(), y.len());
        match &self.pool {
            Some(pool) if y.len() > AXPY_CHUNK => pool.install(|| {
                y.par_chunks_mut(AXPY_CHUNK)
                    .zip(x.par_chunks(AXPY_CHUNK))
                    .for_each(|(yc, xc)| f(yc, xc))
            }),
            _ => f(y, x),
        }
    }

    /// `y = A x`, rows split in fixed chunks across the pool.
    ///
    /// # Panics
    /// On dimension mismatch.
    #[track_caller]
    pub fn spmv(&self, a: &CsrMatrix, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), a.ncols);
        assert_eq!(y.len(), a.nrows);
        match &self.pool {
            Some(pool) if a.nrows > SPMV_ROWS => pool.install(|| {
                y.par_chunks_mut(SPMV_ROWS)
                    .enumerate()
                    .for_each(|(c, yc)| spmv_rows(a, c * SPMV_ROWS, x, yc));
            }),
            _ => spmv_rows(a, 0, x, y),
        }
    }

    /// `out[j] = (rows[j], x)` for the `out.len()` rows of the row-major `out.len() × n`
    /// matrix `rows`, each equal bit for bit to [`Exec::dot`] of that row.
    ///
    /// Works block by block (the blocks of [`dot_block_len`]) over groups of rows, so a
    /// block of `x` is read from memory once per group instead of once per row.
    pub fn rows_dot(&self, rows: &[f64], x: &[f64], out: &mut [f64]) {
        const GROUP: usize = 16;
        let n = x.len();
        assert_eq!(rows.len(), out.len() * n);
        if n == 0 {
            out.fill(0.0);
            return;
        }
        let bl = dot_block_len(n);
        let nb = n.div_ceil(bl);
        let mut sums = [[0.0f64; GROUP]; MAX_BLOCKS];
        for (g, outg) in out.chunks_mut(GROUP).enumerate() {
            let j0 = g * GROUP;
            let block = |(b, sb): (usize, &mut [f64; GROUP])| {
                let (lo, hi) = (b * bl, ((b + 1) * bl).min(n));
                for (q, s) in sb[..outg.len()].iter_mut().enumerate() {
                    let row = &rows[(j0 + q) * n..(j0 + q + 1) * n];
                    *s = dot_seq(&row[lo..hi], &x[lo..hi]);
                }
            };
            match &self.pool {
                Some(pool) if nb > 1 => {
                    pool.install(|| sums[..nb].par_iter_mut().enumerate().for_each(block))
                }
                _ => sums[..nb].iter_mut().enumerate().for_each(block),
            }
            for (q, o) in outg.iter_mut().enumerate() {
                let mut t = 0.0;
                for sb in &sums[..nb] {
                    t += sb[q];
                }
                *o = t;
            }
        }
    }

    /// `z[i] -= Σ_j coef[j]·rows[j][i]` (sum over `j` in increasing order, then
    /// subtracted), for the row-major `coef.len() × n` matrix `rows`.
    pub fn rows_sub(&self, rows: &[f64], coef: &[f64], z: &mut [f64]) {
        let n = z.len();
        assert_eq!(rows.len(), coef.len() * n);
        if coef.is_empty() {
            return;
        }
        let f = |(c, zc): (usize, &mut [f64])| {
            let off = c * AXPY_CHUNK;
            // Accumulate in a small stack buffer so each z[i] gets one fixed-order sum.
            let mut acc = [0.0f64; 512];
            for (s, zs) in zc.chunks_mut(512).enumerate() {
                let base = off + s * 512;
                let acc = &mut acc[..zs.len()];
                acc.fill(0.0);
                for (j, &cj) in coef.iter().enumerate() {
                    let row = &rows[j * n + base..j * n + base + zs.len()];
                    accumulate(acc, cj, row);
                }
                for (zi, a) in zs.iter_mut().zip(acc.iter()) {
                    *zi -= a;
                }
            }
        };
        match &self.pool {
            Some(pool) if n > AXPY_CHUNK => {
                pool.install(|| z.par_chunks_mut(AXPY_CHUNK).enumerate().for_each(f))
            }
            _ => {
                for (c, zc) in z.chunks_mut(AXPY_CHUNK).enumerate() {
                    f((c, zc));
                }
            }
        }
    }
}
