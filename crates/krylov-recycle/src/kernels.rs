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

use cholesky_updown::{CsrMatrix, RowFaults};

/// Maximum number of blocks of a reduction (the block sums live on the stack).
const MAX_BLOCKS: usize = 256;
/// Minimum block length of a reduction.
const MIN_BLOCK: usize = 4096;
/// Rows per parallel SpMV task.
const SPMV_ROWS: usize = 2048;
/// How far ahead (in entries) the SpMV prefetches values and columns: with the hardware
/// prefetcher alone one core read 74 % of the triad's bandwidth, with this hint 93–100 %
/// (`kernels` bench, 3 million rows).
const PF: usize = 1024;
/// Stretch length and prefetch distance of the projector's row dot products.
const DOT_STRETCH: usize = 512;
const DOT_PF: usize = 1024;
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

/// The entry type of a stored dense matrix the kernels read as `f64`: `f64` itself, or
/// `f32` for a matrix kept at half the bytes (the SRKS projector's single-precision
/// copy, [`crate::params::ProjectorStorage`]). Arithmetic is in `f64` either way.
pub trait Stored: Copy + Send + Sync + 'static {
    /// The value as an `f64` (exact for both types).
    fn wide(self) -> f64;
}

impl Stored for f64 {
    #[inline(always)]
    fn wide(self) -> f64 {
        self
    }
}

impl Stored for f32 {
    #[inline(always)]
    fn wide(self) -> f64 {
        f64::from(self)
    }
}

cholesky_updown::multiversion!(fn dot_seq[](x: &[f64], y: &[f64]) -> f64 = dot_seq_body[]);

/// Sequential dot product of one block, four-way unrolled (fixed order); called through
/// `dot_seq`, compiled for the CPU's vector width ([`cholesky_updown::simd`]).
#[inline(always)]
fn dot_seq_body(x: &[f64], y: &[f64]) -> f64 {
    let m = x.len().min(y.len()) / 4 * 4;
    let mut s = [0.0f64; 4];
    dot_lanes_body(&mut s, &x[..m], &y[..m]);
    dot_finish(s, &x[m..], &y[m..])
}

cholesky_updown::multiversion!(fn dot_lanes[T: Stored](s: &mut [f64; 4], x: &[T], y: &[f64]) = dot_lanes_body[T]);

/// The body of [`dot_seq_body`] on a stretch whose length is a multiple of 4: entry `k`
/// goes into the partial sum `s[k mod 4]`. A dot product split into such stretches
/// (then [`dot_finish`]) gives the bits of `dot_seq` on the whole.
#[inline(always)]
fn dot_lanes_body<T: Stored>(s: &mut [f64; 4], x: &[T], y: &[f64]) {
    debug_assert_eq!(x.len() % 4, 0);
    for (a, b) in x.chunks_exact(4).zip(y.chunks_exact(4)) {
        s[0] += a[0].wide() * b[0];
        s[1] += a[1].wide() * b[1];
        s[2] += a[2].wide() * b[2];
        s[3] += a[3].wide() * b[3];
    }
}

/// Adds up the partial sums of [`dot_lanes_body`] and the last `len mod 4` products.
#[inline(always)]
fn dot_finish<T: Stored>(s: [f64; 4], xr: &[T], yr: &[f64]) -> f64 {
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for (a, b) in xr.iter().zip(yr) {
        t += a.wide() * b;
    }
    t
}

cholesky_updown::multiversion!(fn accumulate[T: Stored](acc: &mut [f64], c: f64, row: &[T]) = accumulate_body[T]);

/// `acc += c · row` (through `accumulate`, like `dot_seq`).
#[inline(always)]
fn accumulate_body<T: Stored>(acc: &mut [f64], c: f64, row: &[T]) {
    for (a, r) in acc.iter_mut().zip(row) {
        *a += c * r.wide();
    }
}

/// `y[i] = (A x)[i]` for the rows `row0 .. row0 + y.len()`.
///
/// Each row is summed in four interleaved partial sums (entry `k` into sum `k mod 4`),
/// added as `(s0 + s1) + (s2 + s3)`, then the last `len mod 4` entries in order. With
/// AVX2 the four sums are the lanes of one register fed by a gather of `x`; the
/// arithmetic is the same, so both paths give the same bits.
#[inline]
pub(crate) fn spmv_rows(a: &CsrMatrix, row0: usize, x: &[f64], y: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if x.len() <= i32::MAX as usize && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2; the gathers' indices fit in an i32.
        unsafe { spmv_rows_avx2(a, row0, x, y) };
        return;
    }
    spmv_rows_scalar(a, row0, x, y);
}

/// [`spmv_rows`] without vector instructions.
fn spmv_rows_scalar(a: &CsrMatrix, row0: usize, x: &[f64], y: &mut [f64]) {
    for (k, yi) in y.iter_mut().enumerate() {
        let i = row0 + k;
        let (lo, hi) = (a.row_ptr[i], a.row_ptr[i + 1]);
        let (cols, vals) = (&a.col_idx[lo..hi], &a.values[lo..hi]);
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

/// [`spmv_rows`] with the four partial sums in one AVX2 register.
///
/// # Safety
/// The CPU must have AVX2 and `x.len()` must fit in an `i32`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn spmv_rows_avx2(a: &CsrMatrix, row0: usize, x: &[f64], y: &mut [f64]) {
    use std::arch::x86_64::*;
    for (k, yi) in y.iter_mut().enumerate() {
        let i = row0 + k;
        let (lo, hi) = (a.row_ptr[i], a.row_ptr[i + 1]);
        let (cols, vals) = (&a.col_idx[lo..hi], &a.values[lo..hi]);
        // One bounds check per row, on its largest column, instead of one per entry.
        let max = cols.iter().fold(0u32, |m, &c| m.max(c));
        assert!(
            cols.is_empty() || (max as usize) < x.len(),
            "column {max} of row {i} is out of range for a vector of length {}",
            x.len()
        );
        let m = cols.len() / 4 * 4;
        cholesky_updown::simd::prefetch_entries(&a.values, &a.col_idx, lo + PF, hi + PF);
        let mut acc = _mm256_setzero_pd();
        for q in (0..m).step_by(4) {
            // SAFETY: q + 4 <= m <= cols.len() = vals.len(); every gathered column is
            // at most `max` < x.len().
            unsafe {
                let idx = _mm_loadu_si128(cols.as_ptr().add(q).cast());
                let xv = _mm256_i32gather_pd::<8>(x.as_ptr(), idx);
                let v = _mm256_loadu_pd(vals.as_ptr().add(q));
                acc = _mm256_add_pd(acc, _mm256_mul_pd(v, xv));
            }
        }
        let mut s = [0.0f64; 4];
        // SAFETY: `s` holds four f64.
        unsafe { _mm256_storeu_pd(s.as_mut_ptr(), acc) };
        let mut t = (s[0] + s[1]) + (s[2] + s[3]);
        for (&c, &v) in cols[m..].iter().zip(&vals[m..]) {
            // SAFETY: c <= max < x.len().
            t += v * unsafe { *x.get_unchecked(c as usize) };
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

    /// [`CsrMatrix::scan_rows`] over all rows, the rows split in fixed chunks across
    /// the pool (the merge keeps the first fault of each kind, so the result does not
    /// depend on the split). The header must be valid
    /// ([`CsrMatrix::validate_header`]).
    pub fn scan_rows(&self, a: &CsrMatrix) -> RowFaults {
        match &self.pool {
            Some(pool) if a.nrows > SPMV_ROWS => pool.install(|| {
                (0..a.nrows.div_ceil(SPMV_ROWS))
                    .into_par_iter()
                    .map(|c| a.scan_rows(c * SPMV_ROWS..((c + 1) * SPMV_ROWS).min(a.nrows)))
                    .reduce(RowFaults::default, RowFaults::merge)
            }),
            _ => a.scan_rows(0..a.nrows),
        }
    }

    /// `y = A x` with [`CsrMatrix::scan_rows`] of the same rows, chunk by chunk: each
    /// chunk of rows is checked just before it is multiplied, while it is in cache, so
    /// the matrix is read from memory once for both. A chunk with a fault is not
    /// multiplied (its rows of `y` are left as they were) and the faults are returned,
    /// merged as by [`Exec::scan_rows`]. The header must be valid
    /// ([`CsrMatrix::validate_header`]).
    ///
    /// # Panics
    /// On dimension mismatch.
    #[track_caller]
    pub fn checked_spmv(&self, a: &CsrMatrix, x: &[f64], y: &mut [f64]) -> RowFaults {
        assert_eq!(x.len(), a.ncols);
        assert_eq!(y.len(), a.nrows);
        let chunk = |(c, yc): (usize, &mut [f64])| {
            let row0 = c * SPMV_ROWS;
            let faults = a.scan_rows(row0..row0 + yc.len());
            if faults == RowFaults::default() {
                spmv_rows(a, row0, x, yc);
            }
            faults
        };
        match &self.pool {
            Some(pool) if a.nrows > SPMV_ROWS => pool.install(|| {
                y.par_chunks_mut(SPMV_ROWS)
                    .enumerate()
                    .map(chunk)
                    .reduce(RowFaults::default, RowFaults::merge)
            }),
            _ => y
                .chunks_mut(SPMV_ROWS)
                .enumerate()
                .map(chunk)
                .fold(RowFaults::default(), RowFaults::merge),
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
    pub fn rows_dot<T: Stored>(&self, rows: &[T], x: &[f64], out: &mut [f64]) {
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
                let (len, xs) = (hi - lo, &x[lo..hi]);
                let m = len / 4 * 4;
                for (q, s) in sb[..outg.len()].iter_mut().enumerate() {
                    let start = (j0 + q) * n + lo;
                    let seg = &rows[start..start + len];
                    let mut lanes = [0.0f64; 4];
                    // In stretches, each with a prefetch hint PF entries ahead in the
                    // order the rows are read: this row's segment, then the next's.
                    for c in (0..m).step_by(DOT_STRETCH) {
                        let ahead = if c + DOT_PF < len {
                            start + c + DOT_PF
                        } else {
                            start + n + c + DOT_PF - len
                        };
                        cholesky_updown::simd::prefetch(rows, ahead, ahead + DOT_STRETCH);
                        let e = (c + DOT_STRETCH).min(m);
                        dot_lanes(&mut lanes, &seg[c..e], &xs[c..e]);
                    }
                    *s = dot_finish(lanes, &seg[m..], &xs[m..]);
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
    pub fn rows_sub<T: Stored>(&self, rows: &[T], coef: &[f64], z: &mut [f64]) {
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
                    let lo = j * n + base;
                    accumulate(acc, cj, &rows[lo..lo + zs.len()]);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A matrix whose rows hold 0 to 12 entries (every remainder mod 4), with values and
    /// columns from a fixed pseudo-random sequence.
    fn ragged_matrix(n: usize) -> CsrMatrix {
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut triplets = Vec::new();
        for i in 0..n {
            for _ in 0..i % 13 {
                let j = (next() % n as u64) as usize;
                let v = (next() >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                triplets.push((i, j, v));
            }
        }
        CsrMatrix::from_triplets(n, n, &triplets)
    }

    #[test]
    fn vector_spmv_gives_the_bits_of_the_scalar_loop() {
        let a = ragged_matrix(500);
        let x: Vec<f64> = (0..500).map(|i| (i as f64 * 0.37).sin()).collect();
        let (mut y, mut y_scalar) = (vec![0.0; 500], vec![0.0; 500]);
        spmv_rows(&a, 0, &x, &mut y);
        spmv_rows_scalar(&a, 0, &x, &mut y_scalar);
        assert!(
            y.iter()
                .zip(&y_scalar)
                .all(|(p, q)| p.to_bits() == q.to_bits())
        );
        // And against a plain sum in another order, to a rounding tolerance.
        for i in 0..500 {
            let (cols, vals) = a.row(i);
            let exact: f64 = cols.iter().zip(vals).map(|(&c, v)| v * x[c as usize]).sum();
            assert!(
                (y[i] - exact).abs() <= 1e-14 * (1.0 + exact.abs()),
                "row {i}"
            );
        }
        // Rows past the first, as the parallel chunks call it.
        let mut tail = vec![0.0; 300];
        spmv_rows(&a, 200, &x, &mut tail);
        assert_eq!(&tail[..], &y[200..]);
    }

    #[test]
    #[should_panic(expected = "out of range")]
    fn spmv_refuses_a_column_outside_the_vector() {
        let mut a = ragged_matrix(20);
        *a.col_idx.last_mut().unwrap() = 20;
        let mut y = vec![0.0; 20];
        spmv_rows(&a, 0, &[1.0; 20], &mut y);
    }

    #[test]
    fn split_dot_products_give_the_bits_of_one() {
        let x: Vec<f64> = (0..5003).map(|i| (i as f64 * 0.11).cos()).collect();
        let y: Vec<f64> = (0..5003).map(|i| (i as f64 * 0.07).sin()).collect();
        let m = 5000;
        let mut lanes = [0.0; 4];
        for c in (0..m).step_by(DOT_STRETCH) {
            let e = (c + DOT_STRETCH).min(m);
            dot_lanes(&mut lanes, &x[c..e], &y[c..e]);
        }
        let split = dot_finish(lanes, &x[m..], &y[m..]);
        assert_eq!(split.to_bits(), dot_seq(&x, &y).to_bits());
    }
}
