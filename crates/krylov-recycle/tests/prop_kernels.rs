//! Property tests of the CSR and vector kernels ([`krylov_recycle::kernels`]) against a
//! dense reference, on one and two threads.
//!
//! Tolerances: a sum of `m` products computed in two different orders differs by at most
//! `2 γ_m Σ|aᵢbᵢ|` with `γ_m = m ε / (1 − m ε)` (Higham, *Accuracy and Stability of
//! Numerical Algorithms*, 2nd ed., §3.1); the tests allow `2 (m + 1) ε Σ|aᵢbᵢ|` per
//! dot product or SpMV row. The element-wise kernels (`axpy`, `xpby`) and `rows_sub`, whose
//! order is fixed by their contract, must give the reference's bits exactly. Whatever the
//! thread count, every kernel must give the same bits: the sizes drawn include vectors
//! longer than one reduction block (4 096) and matrices with more rows than one parallel
//! SpMV task (2 048), so that the two-thread runs really split the work.

use krylov_recycle::{CsrMatrix, Exec};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A value in `±[0, 1) · 10^e`, `e ∈ [−3, 3]`: several magnitudes in one vector, so
/// that cancellation occurs.
fn value(r: &mut ChaCha8Rng) -> f64 {
    let e = r.random_range(-3i32..=3);
    (2.0 * r.random::<f64>() - 1.0) * 10f64.powi(e)
}

fn vector(n: usize, seed: u64) -> Vec<f64> {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| value(&mut r)).collect()
}

/// A random `nrows × ncols` CSR matrix with up to `per_row` entries per row (sorted,
/// distinct columns; some rows empty).
fn matrix(nrows: usize, ncols: usize, per_row: usize, seed: u64) -> CsrMatrix {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let mut row_ptr = vec![0];
    let (mut col_idx, mut values) = (Vec::new(), Vec::new());
    for _ in 0..nrows {
        let mut cols: Vec<u32> = (0..r.random_range(0..=per_row))
            .map(|_| r.random_range(0..ncols.max(1)) as u32)
            .collect();
        if ncols == 0 {
            cols.clear();
        }
        cols.sort_unstable();
        cols.dedup();
        for c in cols {
            col_idx.push(c);
            values.push(value(&mut r));
        }
        row_ptr.push(col_idx.len());
    }
    CsrMatrix {
        nrows,
        ncols,
        row_ptr,
        col_idx,
        values,
    }
}

/// The dense `nrows × ncols` array of `a`, row-major.
fn dense(a: &CsrMatrix) -> Vec<f64> {
    let mut d = vec![0.0; a.nrows * a.ncols];
    for i in 0..a.nrows {
        for p in a.row_ptr[i]..a.row_ptr[i + 1] {
            d[i * a.ncols + a.col_idx[p] as usize] = a.values[p];
        }
    }
    d
}

/// The allowed difference between two orders of summing the products `a_k b_k`.
fn dot_tol(a: &[f64], b: &[f64]) -> f64 {
    let m = a.len() as f64;
    let abs: f64 = a.iter().zip(b).map(|(x, y)| (x * y).abs()).sum();
    2.0 * (m + 1.0) * f64::EPSILON * abs
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// Lengths around the reduction and chunk boundaries, and random ones.
fn length() -> impl Strategy<Value = usize> {
    prop_oneof![
        0usize..64,
        Just(4095usize),
        Just(4096usize),
        Just(4097usize),
        4000usize..40_000,
    ]
}

fn execs() -> [Exec; 2] {
    [Exec::new(1), Exec::new(2)]
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 48,
        // Failing cases are kept in `tests/<file>.proptest-regressions`, next to the test.
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn dot_and_norm_match_the_reference(n in length(), seed in any::<u64>()) {
        let (x, y) = (vector(n, seed), vector(n, seed ^ 1));
        let reference: f64 = x.iter().zip(&y).map(|(a, b)| a * b).sum();
        let [one, two] = execs();
        let d = one.dot(&x, &y);
        prop_assert!((d - reference).abs() <= dot_tol(&x, &y), "{d} vs {reference}");
        prop_assert_eq!(d.to_bits(), two.dot(&x, &y).to_bits());
        let nx = one.norm(&x);
        let reference = x.iter().map(|a| a * a).sum::<f64>().sqrt();
        prop_assert!((nx - reference).abs() <= dot_tol(&x, &x) / reference.max(f64::MIN_POSITIVE) + 2.0 * f64::EPSILON * reference);
        prop_assert_eq!(nx.to_bits(), two.norm(&x).to_bits());
    }

    #[test]
    fn axpy_and_xpby_give_the_bits_of_the_loop(
        n in length(),
        seed in any::<u64>(),
        a in -1e3f64..1e3,
    ) {
        let (x, y0) = (vector(n, seed), vector(n, seed ^ 2));
        let axpy: Vec<f64> = y0.iter().zip(&x).map(|(y, x)| y + a * x).collect();
        let xpby: Vec<f64> = y0.iter().zip(&x).map(|(y, x)| x + a * y).collect();
        for exec in execs() {
            let mut y = y0.clone();
            exec.axpy(a, &x, &mut y);
            prop_assert_eq!(bits(&y), bits(&axpy));
            let mut y = y0.clone();
            exec.xpby(&x, a, &mut y);
            prop_assert_eq!(bits(&y), bits(&xpby));
        }
    }

    #[test]
    fn small_spmv_matches_the_dense_product(
        nrows in 0usize..40,
        ncols in 0usize..40,
        per_row in 0usize..12,
        seed in any::<u64>(),
    ) {
        let a = matrix(nrows, ncols, per_row, seed);
        prop_assert!(a.validate().is_ok());
        let x = vector(ncols, seed ^ 3);
        let d = dense(&a);
        for exec in execs() {
            let mut y = vec![f64::NAN; nrows];
            exec.spmv(&a, &x, &mut y);
            for i in 0..nrows {
                let row = &d[i * ncols..(i + 1) * ncols];
                let reference: f64 = row.iter().zip(&x).map(|(a, b)| a * b).sum();
                prop_assert!(
                    (y[i] - reference).abs() <= dot_tol(row, &x),
                    "row {}: {} vs {}", i, y[i], reference
                );
            }
        }
    }

    #[test]
    fn large_spmv_is_thread_independent(
        nrows in 2000usize..6000,
        per_row in 1usize..20,
        seed in any::<u64>(),
    ) {
        let ncols = nrows;
        let a = matrix(nrows, ncols, per_row, seed);
        let x = vector(ncols, seed ^ 4);
        let [one, two] = execs();
        let (mut y1, mut y2) = (vec![0.0; nrows], vec![0.0; nrows]);
        one.spmv(&a, &x, &mut y1);
        two.spmv(&a, &x, &mut y2);
        prop_assert_eq!(bits(&y1), bits(&y2));
        // The reference, row by row from the stored entries.
        for i in 0..nrows {
            let (lo, hi) = (a.row_ptr[i], a.row_ptr[i + 1]);
            let xs: Vec<f64> = a.col_idx[lo..hi].iter().map(|&c| x[c as usize]).collect();
            let reference: f64 = a.values[lo..hi].iter().zip(&xs).map(|(v, x)| v * x).sum();
            prop_assert!((y1[i] - reference).abs() <= dot_tol(&a.values[lo..hi], &xs));
        }
    }

    #[test]
    fn rows_dot_equals_dot_and_rows_sub_the_loop(
        rows in 0usize..20,
        n in length(),
        seed in any::<u64>(),
    ) {
        let m = vector(rows * n, seed);
        let x = vector(n, seed ^ 5);
        let coef = vector(rows, seed ^ 6);
        let z0 = vector(n, seed ^ 7);
        // rows_sub's contract: z[i] -= Σ_j coef[j]·m[j][i], summed over increasing j.
        let sub: Vec<f64> = (0..n)
            .map(|i| {
                let mut s = 0.0;
                for j in 0..rows {
                    s += coef[j] * m[j * n + i];
                }
                if rows == 0 { z0[i] } else { z0[i] - s }
            })
            .collect();
        for exec in execs() {
            let mut out = vec![f64::NAN; rows];
            exec.rows_dot(&m, &x, &mut out);
            for j in 0..rows {
                let row = &m[j * n..(j + 1) * n];
                prop_assert_eq!(out[j].to_bits(), exec.dot(row, &x).to_bits());
                let reference: f64 = row.iter().zip(&x).map(|(a, b)| a * b).sum();
                prop_assert!((out[j] - reference).abs() <= dot_tol(row, &x));
            }
            let mut z = z0.clone();
            exec.rows_sub(&m, &coef, &mut z);
            prop_assert_eq!(bits(&z), bits(&sub));
        }
    }
}
