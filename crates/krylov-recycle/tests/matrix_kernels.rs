//! CsrMatrix, kernels and IC(ξ) against independent truth.
mod common;

use common::*;
use faer::Side;
use krylov_recycle::pcg::{CgWorkspace, PcgParams, pcg};
use krylov_recycle::{
    CsrMatrix, Exec, IcParams, IncompleteCholesky, MatrixError, Params, SequenceSolver, Strategy,
    SymBlock,
};

#[test]
fn try_new_validates() {
    assert!(CsrMatrix::try_new(2, 2, vec![0, 1, 2], vec![0, 1], vec![1.0, 1.0]).is_ok());
    assert_eq!(
        CsrMatrix::try_new(2, 2, vec![0, 2, 2], vec![1, 0], vec![1.0, 1.0]),
        Err(MatrixError::UnsortedRow { row: 0 })
    );
    assert!(matches!(
        CsrMatrix::try_new(2, 2, vec![0, 1], vec![0], vec![1.0]),
        Err(MatrixError::Structure(_))
    ));
    assert!(CsrMatrix::try_new(2, 2, vec![0, 1, 2], vec![0, 2], vec![1.0, 1.0]).is_err());
}

#[test]
fn sym_block_in_place_and_pattern() {
    let mut a = laplace2d(3, 3);
    let before = a.clone();
    // (0, 8) is not in the pattern: error, matrix untouched.
    let err = a.add_sym_block(&SymBlock::new(vec![0, 8], vec![1.0, 0.0, 0.0, 1.0]));
    assert_eq!(err, Err(MatrixError::NotInPattern { row: 0, col: 8 }));
    assert_eq!(a, before);
    a.add_sym_block(&SymBlock::new(vec![0, 1], vec![-1.0, 1.0, 1.0, -1.0]))
        .unwrap();
    assert_eq!(a.get(0, 1), Some(0.0));
    assert_eq!(a.get(1, 0), Some(0.0));
    assert_eq!(a.get(0, 0), Some(3.0));
    assert!(a.is_symmetric(0.0));
    assert_eq!(a.diagonal()[1], 3.0);
    let l = a.lower_triangle();
    assert!(l.validate().is_ok());
    assert!((0..9).all(|i| l.row(i).0.iter().all(|&j| j as usize <= i)));
    assert_eq!(l.nnz() * 2 - 9, a.nnz());
}

#[test]
fn sprs_roundtrip_and_linop() {
    use krylov_recycle::LinOp;
    let a = random_spd(50, 3, 1);
    let s = a.to_sprs();
    let b = CsrMatrix::from(&s);
    assert_eq!(a, b);
    let csc = s.to_csc();
    assert_eq!(CsrMatrix::from(&csc), a);
    let x = random_vec(50, 2);
    let (mut y1, mut y2, mut y3) = (vec![0.0; 50], vec![0.0; 50], vec![0.0; 50]);
    a.apply(&x, &mut y1);
    s.apply(&x, &mut y2);
    csc.apply(&x, &mut y3);
    assert!(rel_err(&y2, &y1) < 1e-15 && rel_err(&y3, &y1) < 1e-15);
}

#[test]
fn kernels_bit_identical_across_threads() {
    let n = 300_007;
    let x = random_vec(n, 3);
    let y = random_vec(n, 4);
    let (e1, e2) = (Exec::new(1), Exec::new(2));
    assert_eq!(e1.dot(&x, &y).to_bits(), e2.dot(&x, &y).to_bits());
    let mut a1 = y.clone();
    let mut a2 = y.clone();
    e1.axpy(0.3, &x, &mut a1);
    e2.axpy(0.3, &x, &mut a2);
    assert_eq!(a1, a2);
    let (k, _) = lattice(120, 100, 2, 5);
    let xx = random_vec(k.nrows, 6);
    let (mut s1, mut s2) = (vec![0.0; k.nrows], vec![0.0; k.nrows]);
    e1.spmv(&k, &xx, &mut s1);
    e2.spmv(&k, &xx, &mut s2);
    assert!(s1.iter().zip(&s2).all(|(a, b)| a.to_bits() == b.to_bits()));
    // rows_dot / rows_sub (the projector products).
    let r = 5;
    let rows: Vec<f64> = random_vec(r * n, 7);
    let (mut o1, mut o2) = (vec![0.0; r], vec![0.0; r]);
    e1.rows_dot(&rows, &x, &mut o1);
    e2.rows_dot(&rows, &x, &mut o2);
    assert_eq!(o1, o2);
    let (mut z1, mut z2) = (y.clone(), y.clone());
    e1.rows_sub(&rows, &o1, &mut z1);
    e2.rows_sub(&rows, &o1, &mut z2);
    assert_eq!(z1, z2);
}

#[test]
fn whole_solves_bit_identical_across_threads() {
    let (mut k, edges) = lattice(80, 80, 1, 8);
    let f = random_vec(k.nrows, 9);
    let mut runs = Vec::new();
    for threads in [1, 2] {
        let mut k = k.clone();
        let mut s = SequenceSolver::new(Params {
            strategy: Strategy::SrksExplicit,
            threads,
            ..Params::default()
        })
        .unwrap();
        let mut u = vec![0.0; k.nrows];
        let mut hist = Vec::new();
        for step in 0..3 {
            let ch = if step == 0 {
                None
            } else {
                let b = break_edge(edges[step * 97]);
                k.add_sym_block(&b).unwrap();
                Some(vec![b])
            };
            let info = s.solve(&k, &f, ch.as_deref(), &mut u).unwrap();
            hist.push((info.residuals.clone(), u.clone()));
        }
        runs.push(hist);
    }
    for (a, b) in runs[0].iter().zip(&runs[1]) {
        assert!(
            a.0.iter()
                .zip(&b.0)
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
        assert!(
            a.1.iter()
                .zip(&b.1)
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
    }
    k.values[0] += 0.0;
}

#[test]
fn ic_xi_zero_is_exact_cholesky() {
    for (seed, a) in [(0, random_spd(80, 3, 11)), (1, laplace2d(7, 9))] {
        let l = IncompleteCholesky::new(
            &a,
            &IcParams {
                xi: 0.0,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(l.attempts(), 1);
        assert_eq!(l.shift(), 0.0);
        let dense = to_dense(&a).llt(Side::Lower).unwrap();
        let ld = dense.L();
        let lc = to_dense(&l.to_lower_csr());
        let n = a.nrows;
        let scale = (0..n).map(|i| ld[(i, i)].abs()).fold(0.0, f64::max);
        for i in 0..n {
            for j in 0..n {
                let d = (lc[(i, j)] - ld[(i, j)]).abs();
                assert!(
                    d <= 1e-12 * scale,
                    "seed {seed} L[{i},{j}]: {} vs {}",
                    lc[(i, j)],
                    ld[(i, j)]
                );
            }
        }
    }
}

#[test]
fn ic_drops_and_caps() {
    let ic = |a: &CsrMatrix, xi| {
        IncompleteCholesky::new(
            a,
            &IcParams {
                xi,
                ..Default::default()
            },
        )
        .unwrap()
    };
    let a = laplace2d(30, 30);
    let exact = ic(&a, 0.0);
    let ict = ic(&a, 1e-2);
    let capped = IncompleteCholesky::new(
        &a,
        &IcParams {
            xi: 0.0,
            fill_cap: Some(2),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(ict.nnz() < exact.nnz());
    assert!(capped.nnz() <= a.nrows * 3);
    // Dropping rule, on the unit-diagonal scaling Ã = D^{-1/2} A D^{-1/2} and its factor
    // L̃ = D^{-1/2} L: every kept off-diagonal satisfies |L̃_ij| ≥ ξ‖Ã(j:n,j)‖₁.
    let a = scaled(&laplace2d(30, 30), |i| 10f64.powi(i as i32 % 7 - 3));
    let d = a.diagonal();
    let ict = ic(&a, 1e-2);
    let lt = to_dense(&ict.to_lower_csr());
    let mut kept = 0;
    for j in 0..a.nrows {
        let norm1: f64 = (j..a.nrows)
            .map(|i| a.get(i, j).unwrap_or(0.0).abs() / (d[i] * d[j]).sqrt())
            .sum();
        for i in j + 1..a.nrows {
            let v = lt[(i, j)] / d[i].sqrt();
            assert!(v == 0.0 || v.abs() >= 1e-2 * norm1, "L[{i},{j}] = {v}");
            kept += usize::from(v != 0.0);
        }
    }
    assert!(kept > a.nrows, "the rule kept only {kept} entries");
}

/// `S A S` with `S = diag(s(i))`.
fn scaled(a: &CsrMatrix, s: impl Fn(usize) -> f64) -> CsrMatrix {
    let mut b = a.clone();
    for i in 0..b.nrows {
        for p in b.row_ptr[i]..b.row_ptr[i + 1] {
            b.values[p] *= s(i) * s(b.col_idx[p] as usize);
        }
    }
    b
}

/// The scaled factor does not depend on the units of the dofs, IC(S A S) = S IC(A):
/// the same entries are kept, PCG takes the same number of iterations, and no shift is
/// needed however wide the scales. Without scaling the factor of the badly scaled matrix
/// drops other entries.
#[test]
fn scaled_ic_is_invariant_under_a_diagonal_change_of_units() {
    let a = laplace2d(20, 20);
    let s = |i: usize| 10f64.powi((i * 7 % 9) as i32 - 4);
    let b = scaled(&a, s);
    let params = IcParams {
        xi: 3e-2,
        ..Default::default()
    };
    let la = IncompleteCholesky::new(&a, &params).unwrap();
    let lb = IncompleteCholesky::new(&b, &params).unwrap();
    assert_eq!((la.shift(), lb.shift()), (0.0, 0.0));
    assert_eq!(la.nnz(), lb.nnz());
    let (da, db) = (to_dense(&la.to_lower_csr()), to_dense(&lb.to_lower_csr()));
    for i in 0..a.nrows {
        for j in 0..=i {
            let want = s(i) * da[(i, j)];
            assert!(
                (db[(i, j)] - want).abs() <= 1e-12 * want.abs().max(s(i)),
                "L[{i},{j}]"
            );
        }
    }
    let iterations = |k: &CsrMatrix, m: &IncompleteCholesky| {
        let f: Vec<f64> = (0..k.nrows)
            .map(|i| s(i) * ((i % 5) as f64 - 2.0))
            .collect();
        let mut u = vec![0.0; k.nrows];
        let info = pcg(
            k,
            m,
            &f,
            &mut u,
            &PcgParams::default(),
            &mut CgWorkspace::default(),
        );
        info.unwrap().iterations
    };
    let (ia, ib) = (iterations(&a, &la), iterations(&b, &lb));
    assert!(ia.abs_diff(ib) <= 1, "{ia} vs {ib} iterations");
    let unscaled = IncompleteCholesky::new(
        &b,
        &IcParams {
            scaling: false,
            ..params
        },
    )
    .unwrap();
    assert_ne!(unscaled.nnz(), lb.nnz());
}

#[test]
fn ic_shift_on_indefinite_never_nan() {
    // Symmetric, positive diagonal, indefinite: the exact factor fails at pivot 1.
    let a = CsrMatrix::from_triplets(2, 2, &[(0, 0, 1.0), (0, 1, 2.0), (1, 0, 2.0), (1, 1, 1.0)]);
    let l = IncompleteCholesky::new(
        &a,
        &IcParams {
            xi: 0.0,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(l.attempts() > 1);
    assert!(l.shift() > 1.0, "(1+α)² > 4 needs α > 1, got {}", l.shift());
    assert!(l.diagonal().iter().all(|d| d.is_finite() && *d > 0.0));
    // A negative diagonal cannot be shifted away.
    let b = CsrMatrix::from_triplets(1, 1, &[(0, 0, -1.0)]);
    assert!(IncompleteCholesky::new(&b, &IcParams::default()).is_err());
}

/// `rows_dot` (blocked over groups of rows) equals `dot` of each row bit for bit, for
/// any thread count, across a group boundary and with a ragged last block.
#[test]
fn rows_dot_equals_dot_of_each_row_bit_for_bit() {
    let n = 3 * 4096 + 1234;
    let r = 21;
    let x = random_vec(n, 31);
    let rows = random_vec(r * n, 32);
    for threads in [1, 2] {
        let exec = krylov_recycle::Exec::new(threads);
        let mut out = vec![0.0; r];
        exec.rows_dot(&rows, &x, &mut out);
        for (j, o) in out.iter().enumerate() {
            let want = exec.dot(&rows[j * n..(j + 1) * n], &x);
            assert_eq!(o.to_bits(), want.to_bits(), "threads {threads}, row {j}");
        }
    }
}
