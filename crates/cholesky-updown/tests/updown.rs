//! Tests of the updatable Cholesky factor against independent truth: a fresh faer
//! factorisation through faer's own high-level API, and dense Cholesky / dense solves
//! written here.
//!
//! Tolerances: solves must agree to a relative error of 1e-10 in the 2-norm, factors
//! entrywise to 1e-10 relative to max|L|. The lattices have condition numbers around
//! 10⁵–10⁶, so round-off of a backward-stable solve is ~1e-10 · cond · ε ≪ 1e-10; the
//! bound leaves room for the growth of sixty successive downdates.
//!
//! The own supernodal solves are compared with faer's solve *on the same factor*, where
//! only the summation order differs: relative 1e-12.

use cholesky_updown::synthetic::{self, Network2d};
use cholesky_updown::{CsrMatrix, FillOrdering, SymBlock};
use cholesky_updown::{UpdatableCholesky, UpdownError, UpdownParams};
use faer::linalg::solvers::SolveCore;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, MatMut, Side};

/// xorshift64*: a seeded generator so the tests need no rand API.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn f64(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

fn dense(k: &CsrMatrix) -> Vec<f64> {
    let n = k.nrows;
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        for p in k.row_ptr[i]..k.row_ptr[i + 1] {
            a[i * n + k.col_idx[p] as usize] += k.values[p];
        }
    }
    a
}

/// Dense lower Cholesky, row-major; None if a pivot is not positive.
fn dense_cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for j in 0..n {
        let d = a[j * n + j] - (0..j).map(|k| l[j * n + k] * l[j * n + k]).sum::<f64>();
        if d <= 0.0 {
            return None;
        }
        let d = d.sqrt();
        l[j * n + j] = d;
        for i in j + 1..n {
            let s = a[i * n + j] - (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>();
            l[i * n + j] = s / d;
        }
    }
    Some(l)
}

fn dense_solve(a: &[f64], n: usize, b: &[f64]) -> Vec<f64> {
    let l = dense_cholesky(a, n).expect("SPD");
    let mut y = b.to_vec();
    for i in 0..n {
        for k in 0..i {
            y[i] -= l[i * n + k] * y[k];
        }
        y[i] /= l[i * n + i];
    }
    for i in (0..n).rev() {
        for k in i + 1..n {
            y[i] -= l[k * n + i] * y[k];
        }
        y[i] /= l[i * n + i];
    }
    y
}

/// A fresh factorisation and solve through faer's high-level sparse API.
fn faer_solve(k: &CsrMatrix, b: &[f64]) -> Vec<f64> {
    let n = k.nrows;
    let mut trip = Vec::with_capacity(k.values.len());
    for i in 0..n {
        for p in k.row_ptr[i]..k.row_ptr[i + 1] {
            trip.push(Triplet::new(i, k.col_idx[p] as usize, k.values[p]));
        }
    }
    let a = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &trip).unwrap();
    let llt = a.sp_cholesky(Side::Lower).expect("SPD");
    let mut x = b.to_vec();
    llt.solve_in_place_with_conj(Conj::No, MatMut::from_column_major_slice_mut(&mut x, n, 1));
    x
}

fn rel_err(x: &[f64], y: &[f64]) -> f64 {
    let num: f64 = x.iter().zip(y).map(|(a, b)| (a - b).powi(2)).sum();
    let den: f64 = y.iter().map(|b| b * b).sum();
    (num / den).sqrt()
}

fn solve(chol: &mut UpdatableCholesky, b: &[f64]) -> Vec<f64> {
    let mut x = b.to_vec();
    chol.solve_in_place(&mut x).unwrap();
    x
}

/// Whether every node is still connected to the clamp through unbroken elements: then
/// the network is stable and K is SPD.
fn connected(lat: &Network2d, alive: &[bool]) -> bool {
    let mut adj = vec![Vec::new(); lat.n_nodes];
    for (e, &[a, b]) in lat.ends.iter().enumerate() {
        if alive[e] {
            adj[a].push(b);
            adj[b].push(a);
        }
    }
    let mut seen = lat.clamped.clone();
    let mut stack: Vec<usize> = (0..lat.n_nodes).filter(|&v| seen[v]).collect();
    while let Some(v) = stack.pop() {
        for &u in &adj[v] {
            if !seen[u] {
                seen[u] = true;
                stack.push(u);
            }
        }
    }
    seen.iter().all(|&s| s)
}

/// Picks a random element whose removal keeps the lattice connected to the clamp.
fn pick_removal(lat: &Network2d, alive: &mut [bool], rng: &mut Rng) -> usize {
    loop {
        let e = rng.below(alive.len());
        if !alive[e] {
            continue;
        }
        alive[e] = false;
        if connected(lat, alive) {
            return e;
        }
        alive[e] = true;
    }
}

/// Max entrywise difference between two factors with the same pattern, relative to
/// max|L_ref|.
fn factor_diff(a: &UpdatableCholesky, b: &UpdatableCholesky) -> f64 {
    let (pa, ra, va) = a.factor_csc();
    let (pb, rb, vb) = b.factor_csc();
    assert_eq!(pa, pb, "same pattern");
    assert_eq!(ra, rb, "same pattern");
    let scale = vb.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    va.iter()
        .zip(&vb)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

#[test]
fn many_removals_match_fresh_factor() {
    many_removals_match_fresh_factor_with(FillOrdering::Amd);
}

#[test]
fn many_removals_match_fresh_factor_with_nested_dissection() {
    many_removals_match_fresh_factor_with(FillOrdering::NestedDissection);
}

fn many_removals_match_fresh_factor_with(ordering: FillOrdering) {
    let lat = synthetic::spring_network_2d(24, 20, 3);
    let mut k = lat.matrix.clone();
    let n = k.nrows;
    let mut rng = Rng(0x1234_5678);
    let b: Vec<f64> = (0..n).map(|_| rng.f64()).collect();
    let params = UpdownParams {
        ordering,
        ..UpdownParams::default()
    };
    let mut chol = UpdatableCholesky::with_params(&k, params).unwrap();
    assert_eq!(chol.stats().ordering, ordering);
    let mut alive = vec![true; lat.elements.len()];
    for step in 0..60 {
        let e = pick_removal(&lat, &mut alive, &mut rng);
        let change = synthetic::removal(&lat.elements[e]);
        chol.update(&change).unwrap();
        synthetic::add_block(&mut k, &change, 1.0);
        let x = solve(&mut chol, &b);
        let err = rel_err(&x, &faer_solve(&k, &b));
        assert!(
            err <= 1e-10,
            "step {step}: relative solve error {err:e} > 1e-10"
        );
        if step % 10 == 9 {
            // Same pattern (explicit zeros kept), so the ordering is the same.
            let fresh = UpdatableCholesky::with_params(&k, params).unwrap();
            assert_eq!(fresh.permutation(), chol.permutation());
            let d = factor_diff(&chol, &fresh);
            assert!(
                d <= 1e-10,
                "step {step}: factor differs by {d:e} > 1e-10 (relative)"
            );
        }
    }
    assert_eq!(chol.stats().updates_since_refactor, 60);
    assert_eq!(
        chol.stats().rank_since_refactor % 3,
        0,
        "springs have rank 3"
    );
}

#[test]
fn factor_equals_dense_cholesky_of_permuted_matrix() {
    let lat = synthetic::spring_network_2d(7, 6, 11);
    let mut k = lat.matrix.clone();
    let n = k.nrows;
    let mut chol = UpdatableCholesky::new(&k).unwrap();
    let mut alive = vec![true; lat.elements.len()];
    let mut rng = Rng(99);
    for _ in 0..25 {
        let e = pick_removal(&lat, &mut alive, &mut rng);
        let change = synthetic::removal(&lat.elements[e]);
        chol.update(&change).unwrap();
        synthetic::add_block(&mut k, &change, 1.0);
    }
    let a = dense(&k);
    let p = chol.permutation().to_vec();
    let ap: Vec<f64> = (0..n * n).map(|ij| a[p[ij / n] * n + p[ij % n]]).collect();
    let l_ref = dense_cholesky(&ap, n).unwrap();
    let (col_ptr, rows, vals) = chol.factor_csc();
    let mut l = vec![0.0; n * n];
    for j in 0..n {
        for q in col_ptr[j]..col_ptr[j + 1] {
            l[rows[q] * n + j] = vals[q];
        }
    }
    let scale = l_ref.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    // Entries outside the stored pattern are compared too: they must be zero in L_ref.
    let diff = l
        .iter()
        .zip(&l_ref)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale;
    assert!(
        diff <= 1e-10,
        "factor differs from dense Cholesky of P K Pᵀ by {diff:e}"
    );
}

#[test]
fn solve_matches_dense_solve_small() {
    let lat = synthetic::spring_network_2d(5, 4, 5);
    let mut k = lat.matrix.clone();
    let n = k.nrows;
    let mut chol = UpdatableCholesky::new(&k).unwrap();
    let mut rng = Rng(7);
    let b: Vec<f64> = (0..n).map(|_| rng.f64()).collect();
    let err = rel_err(&solve(&mut chol, &b), &dense_solve(&dense(&k), n, &b));
    assert!(err <= 1e-10, "initial solve error {err:e}");
    let mut alive = vec![true; lat.elements.len()];
    for step in 0..10 {
        let e = pick_removal(&lat, &mut alive, &mut rng);
        let change = synthetic::removal(&lat.elements[e]);
        chol.update(&change).unwrap();
        synthetic::add_block(&mut k, &change, 1.0);
        let err = rel_err(&solve(&mut chol, &b), &dense_solve(&dense(&k), n, &b));
        assert!(
            err <= 1e-10,
            "step {step}: solve error vs dense {err:e} > 1e-10"
        );
    }
}

#[test]
fn remove_then_readd_restores_solution() {
    let lat = synthetic::spring_network_2d(12, 10, 2);
    let k = lat.matrix.clone();
    let n = k.nrows;
    let mut chol = UpdatableCholesky::new(&k).unwrap();
    let b = vec![1.0; n];
    let x0 = solve(&mut chol, &b);
    for e in [5, 40, 77, 150] {
        chol.update(&synthetic::removal(&lat.elements[e])).unwrap();
    }
    for e in [77, 5, 150, 40] {
        chol.update(&lat.elements[e]).unwrap();
    }
    let err = rel_err(&solve(&mut chol, &b), &x0);
    assert!(err <= 1e-10, "after removing and re-adding: {err:e}");
}

/// Removing every spring of one node leaves it floating: the last removal must be refused
/// with a pivot of that node, and the factor must be the one before the call.
#[test]
fn disconnecting_removal_is_refused_and_rolled_back() {
    let lat = synthetic::spring_network_2d(8, 8, 4);
    let mut k = lat.matrix.clone();
    let n = k.nrows;
    let node = 4 * 8 + 3; // interior node
    let beams: Vec<usize> = (0..lat.ends.len())
        .filter(|&e| lat.ends[e].contains(&node))
        .collect();
    assert_eq!(beams.len(), 6);
    let mut chol = UpdatableCholesky::new(&k).unwrap();
    for &e in &beams[..5] {
        let change = synthetic::removal(&lat.elements[e]);
        chol.update(&change).unwrap();
        synthetic::add_block(&mut k, &change, 1.0);
    }
    let b: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
    let before = solve(&mut chol, &b);
    let last = synthetic::removal(&lat.elements[beams[5]]);
    match chol.update(&last) {
        Err(UpdownError::NotPositiveDefinite { dof, .. }) => {
            let free_id = node - 8; // one clamped row of 8 nodes precedes it
            assert_eq!(
                dof / 3,
                free_id,
                "the failing pivot belongs to the floating node"
            );
        }
        other => panic!("expected NotPositiveDefinite, got {other:?}"),
    }
    let after = solve(&mut chol, &b);
    assert!(after.iter().all(|v| v.is_finite()));
    assert_eq!(
        before, after,
        "the refused update left the factor untouched"
    );
    assert!(rel_err(&after, &faer_solve(&k, &b)) <= 1e-10);
    // update_or_refactor cannot save an indefinite matrix either, and then holds no factor.
    let mut k_bad = k.clone();
    k_bad.values.iter_mut().for_each(|v| *v = -*v);
    assert!(matches!(
        chol.update_or_refactor(&last, &k_bad),
        Err(UpdownError::NotPositiveDefinite { .. })
    ));
    assert!(matches!(
        chol.solve_in_place(&mut vec![0.0; n]),
        Err(UpdownError::NoFactor)
    ));
    chol.refactor(&k).unwrap();
    assert!(rel_err(&solve(&mut chol, &b), &before) <= 1e-10);
}

/// Ten times the removal of spring 30: leaves `K` indefinite.
fn indefinite_removal(lat: &Network2d) -> SymBlock {
    let mut change = synthetic::removal(&lat.elements[30]);
    change.block.iter_mut().for_each(|v| *v *= 10.0);
    change
}

#[test]
fn indefinite_downdate_is_an_error_not_nan() {
    let lat = synthetic::spring_network_2d(8, 8, 6);
    let mut chol = UpdatableCholesky::new(&lat.matrix).unwrap();
    let change = indefinite_removal(&lat);
    assert!(matches!(
        chol.update(&change),
        Err(UpdownError::NotPositiveDefinite { .. })
    ));
    let b = vec![1.0; lat.matrix.nrows];
    let err = rel_err(&solve(&mut chol, &b), &faer_solve(&lat.matrix, &b));
    assert!(
        err <= 1e-10,
        "factor unchanged after refused update: {err:e}"
    );
}

#[test]
fn refused_downdate_without_rollback_leaves_no_factor_until_refactor() {
    let lat = synthetic::spring_network_2d(8, 8, 6);
    let params = UpdownParams {
        rollback: false,
        ..UpdownParams::default()
    };
    let mut chol = UpdatableCholesky::with_params(&lat.matrix, params).unwrap();
    let change = indefinite_removal(&lat);
    assert!(matches!(
        chol.update(&change),
        Err(UpdownError::NotPositiveDefinite { .. })
    ));
    let b = vec![1.0; lat.matrix.nrows];
    let mut x = b.clone();
    assert_eq!(chol.solve_in_place(&mut x), Err(UpdownError::NoFactor));
    assert_eq!(chol.update(&change), Err(UpdownError::NoFactor));
    chol.refactor(&lat.matrix).unwrap();
    let err = rel_err(&solve(&mut chol, &b), &faer_solve(&lat.matrix, &b));
    assert!(err <= 1e-10, "refactored: {err:e}");
    // And the sweeps after a refactorisation are right again.
    let removal = synthetic::removal(&lat.elements[30]);
    chol.update(&removal).unwrap();
    let mut k = lat.matrix.clone();
    synthetic::add_block(&mut k, &removal, 1.0);
    let err = rel_err(&solve(&mut chol, &b), &faer_solve(&k, &b));
    assert!(err <= 1e-10, "updated after refactor: {err:e}");
}

#[test]
fn input_errors() {
    let lat = synthetic::spring_network_2d(6, 5, 8);
    let n = lat.matrix.nrows;
    let mut chol = UpdatableCholesky::new(&lat.matrix).unwrap();
    assert!(matches!(
        chol.solve_in_place(&mut vec![0.0; n + 1]),
        Err(UpdownError::DimensionMismatch { .. })
    ));
    let bad_size = SymBlock {
        dofs: vec![0, 1],
        block: vec![1.0; 3],
    };
    assert!(matches!(
        chol.update(&bad_size),
        Err(UpdownError::DimensionMismatch { .. })
    ));
    let out_of_range = SymBlock {
        dofs: vec![n as u32],
        block: vec![1.0],
    };
    assert!(matches!(
        chol.update(&out_of_range),
        Err(UpdownError::DimensionMismatch { .. })
    ));
    let nan = SymBlock {
        dofs: vec![0],
        block: vec![f64::NAN],
    };
    assert!(matches!(
        chol.update(&nan),
        Err(UpdownError::NonFinite { .. })
    ));
    // Dofs of two distant nodes are not coupled: absorbing it would need new fill.
    let far = SymBlock {
        dofs: vec![0, (n - 1) as u32],
        block: vec![1.0, 0.5, 0.5, 1.0],
    };
    assert!(matches!(
        chol.update(&far),
        Err(UpdownError::PatternChange { .. })
    ));
    let mut neg = lat.matrix.clone();
    neg.values.iter_mut().for_each(|v| *v = -*v);
    assert!(matches!(
        UpdatableCholesky::new(&neg),
        Err(UpdownError::NotPositiveDefinite { .. })
    ));
    let mut inf = lat.matrix.clone();
    inf.values[3] = f64::INFINITY;
    assert!(matches!(
        UpdatableCholesky::new(&inf),
        Err(UpdownError::NonFinite { .. })
    ));
    let mut short = lat.matrix.clone();
    short.row_ptr.pop();
    assert!(matches!(
        UpdatableCholesky::new(&short),
        Err(UpdownError::DimensionMismatch { .. })
    ));
}

#[test]
fn refactor_with_new_pattern_and_stats() {
    let lat = synthetic::spring_network_2d(10, 9, 9);
    let mut chol = UpdatableCholesky::new(&lat.matrix).unwrap();
    let st = chol.stats().clone();
    assert_eq!(st.n, lat.matrix.nrows);
    assert!(st.nnz_l >= lat.matrix.values.len() / 2);
    chol.update(&synthetic::removal(&lat.elements[3])).unwrap();
    assert_eq!(chol.stats().updates_since_refactor, 1);
    assert!(chol.stats().last_update_columns > 0);
    // A different (smaller) system: the symbolic analysis is redone.
    let small = synthetic::spring_network_2d(4, 3, 1);
    chol.refactor(&small.matrix).unwrap();
    assert_eq!(chol.n(), small.matrix.nrows);
    assert_eq!(chol.stats().updates_since_refactor, 0);
    let b = vec![1.0; small.matrix.nrows];
    let err = rel_err(
        &solve(&mut chol, &b),
        &dense_solve(&dense(&small.matrix), small.matrix.nrows, &b),
    );
    assert!(err <= 1e-10);
}

/// A random symmetric 9 × 9 block with eigenvalues `lambda` on the 9 dofs of a network
/// triangle (three mutually coupled nodes).
fn triangle_block(lat: &Network2d, lambda: &[f64; 9], rng: &mut Rng) -> SymBlock {
    // Free nodes 0, 1 and nx + 1 of the first free row: edges (0,1), (1, nx+1), (0, nx+1).
    let free_nx = lat.clamped.iter().filter(|&&c| c).count();
    let nodes = [0, 1, free_nx + 1];
    let dofs: Vec<u32> = nodes
        .iter()
        .flat_map(|&f| (0..3).map(move |c| (3 * f + c) as u32))
        .collect();
    // Orthonormal V by Gram–Schmidt on random vectors.
    let mut v: Vec<[f64; 9]> = Vec::new();
    while v.len() < 9 {
        let mut x = [0.0; 9];
        x.iter_mut().for_each(|e| *e = rng.f64());
        for u in &v {
            let d: f64 = (0..9).map(|i| x[i] * u[i]).sum();
            (0..9).for_each(|i| x[i] -= d * u[i]);
        }
        let nrm = x.iter().map(|e| e * e).sum::<f64>().sqrt();
        if nrm > 1e-3 {
            x.iter_mut().for_each(|e| *e /= nrm);
            v.push(x);
        }
    }
    let mut block = vec![0.0; 81];
    for i in 0..9 {
        for j in 0..9 {
            block[i * 9 + j] = (0..9).map(|q| v[q][i] * lambda[q] * v[q][j]).sum();
        }
    }
    SymBlock { dofs, block }
}

/// Ranks above the sweep width (8) are applied in chunks; a failure in a later chunk must
/// still roll back the earlier ones.
#[test]
fn rank_nine_change_in_chunks_and_rollback() {
    let lat = synthetic::spring_network_2d(9, 7, 21);
    let mut k = lat.matrix.clone();
    let n = k.nrows;
    let mut rng = Rng(2024);
    let b: Vec<f64> = (0..n).map(|_| rng.f64()).collect();
    let mut chol = UpdatableCholesky::new(&k).unwrap();
    let plus = triangle_block(
        &lat,
        &[0.3, 0.1, 0.05, 0.2, 0.7, 0.01, 0.4, 0.9, 0.6],
        &mut rng,
    );
    chol.update(&plus).unwrap();
    assert_eq!(chol.stats().rank_since_refactor, 9);
    synthetic::add_block(&mut k, &plus, 1.0);
    let x = solve(&mut chol, &b);
    let err = rel_err(&x, &dense_solve(&dense(&k), n, &b));
    assert!(err <= 1e-10, "rank-9 update: solve error {err:e}");
    // Eight small updates (first chunk) succeed, then a huge downdate (second chunk) fails.
    let bad = triangle_block(
        &lat,
        &[1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, -1e3],
        &mut rng,
    );
    assert!(matches!(
        chol.update(&bad),
        Err(UpdownError::NotPositiveDefinite { .. })
    ));
    assert_eq!(solve(&mut chol, &b), x, "both chunks rolled back");
}

/// The own factor and solves along a sequence of removals against faer's sparse Cholesky
/// of each changed matrix, factored afresh: equal to within `1e-10` relative (two
/// different factors, each backward stable, of a matrix with cond(K) ≈ 10⁶), and bitwise
/// deterministic.
#[test]
fn own_solve_matches_faer_solve_to_round_off() {
    for (nx, ny, seed) in [(5, 4, 5), (24, 20, 3), (45, 40, 17)] {
        let lat = synthetic::spring_network_2d(nx, ny, seed);
        let mut k = lat.matrix.clone();
        let mut chol = UpdatableCholesky::new(&k).unwrap();
        let n = k.nrows;
        let mut rng = Rng(seed ^ 0xABCD);
        let b: Vec<f64> = (0..n).map(|_| rng.f64()).collect();
        let mut alive = vec![true; lat.elements.len()];
        for step in 0..6 {
            let x = solve(&mut chol, &b);
            let err = rel_err(&x, &faer_solve(&k, &b));
            assert!(
                err <= 1e-10,
                "{nx}x{ny}, {step} removals: own vs faer solve differ by {err:e} > 1e-10"
            );
            assert_eq!(x, solve(&mut chol, &b), "deterministic");
            let e = pick_removal(&lat, &mut alive, &mut rng);
            let removal = synthetic::removal(&lat.elements[e]);
            chol.update(&removal).unwrap();
            synthetic::add_block(&mut k, &removal, 1.0);
        }
    }
}

/// Sparse right-hand sides against a dense solve: the dofs of one spring (one tree path),
/// dofs of distant nodes (a union of paths), a repeated dof, and no dof at all.
#[test]
fn sparse_rhs_solve_matches_dense_solve() {
    let lat = synthetic::spring_network_2d(7, 6, 11);
    let mut k = lat.matrix.clone();
    let n = k.nrows;
    let mut chol = UpdatableCholesky::new(&k).unwrap();
    let mut alive = vec![true; lat.elements.len()];
    let mut rng = Rng(31);
    for _ in 0..5 {
        let e = pick_removal(&lat, &mut alive, &mut rng);
        let change = synthetic::removal(&lat.elements[e]);
        chol.update(&change).unwrap();
        synthetic::add_block(&mut k, &change, 1.0);
    }
    let a = dense(&k);
    let beam = lat.elements[40].dofs.clone();
    let cases: Vec<Vec<u32>> = vec![
        beam,
        vec![0, 1, (n - 1) as u32, (n / 2) as u32],
        vec![(n - 5) as u32, 7, 7, 2],
        vec![],
    ];
    for dofs in cases {
        let values: Vec<f64> = (0..dofs.len()).map(|_| rng.f64()).collect();
        let mut b = vec![0.0; n];
        for (&d, &v) in dofs.iter().zip(&values) {
            b[d as usize] += v;
        }
        let mut x = vec![f64::NAN; n];
        chol.solve_sparse(&dofs, &values, &mut x).unwrap();
        if dofs.is_empty() {
            assert!(x.iter().all(|&v| v == 0.0), "no dofs: x = 0");
            continue;
        }
        let err = rel_err(&x, &dense_solve(&a, n, &b));
        assert!(err <= 1e-10, "dofs {dofs:?}: error vs dense solve {err:e}");
        let err = rel_err(&x, &solve(&mut chol, &b));
        assert!(err <= 1e-12, "dofs {dofs:?}: sparse vs full solve {err:e}");
        assert!(chol.stats().last_sparse_supernodes > 0);
    }
}

/// `u ← u − K_new⁻¹ (ΔK u)` after each update carries the solution through a removal
/// sequence; the forward pass of one spring reads a fraction of L.
#[test]
fn solve_change_tracks_a_removal_sequence() {
    let lat = synthetic::spring_network_2d(24, 20, 3);
    let mut k = lat.matrix.clone();
    let n = k.nrows;
    let mut rng = Rng(77);
    let f: Vec<f64> = (0..n).map(|_| rng.f64()).collect();
    let mut chol = UpdatableCholesky::new(&k).unwrap();
    let mut u = solve(&mut chol, &f);
    let mut alive = vec![true; lat.elements.len()];
    let mut fractions = Vec::new();
    for step in 0..30 {
        let e = pick_removal(&lat, &mut alive, &mut rng);
        let change = synthetic::removal(&lat.elements[e]);
        chol.update(&change).unwrap();
        synthetic::add_block(&mut k, &change, 1.0);
        chol.solve_change_in_place(&change, &mut u).unwrap();
        let err = rel_err(&u, &faer_solve(&k, &f));
        assert!(
            err <= 1e-10,
            "step {step}: corrected solution off by {err:e} > 1e-10"
        );
        let st = chol.stats();
        fractions.push(st.last_sparse_entries as f64 / st.nnz_l as f64);
    }
    fractions.sort_by(f64::total_cmp);
    let median = fractions[fractions.len() / 2];
    assert!(
        median < 0.5,
        "forward pass of one spring reads a median {median} of L"
    );
}

#[test]
fn sparse_solve_input_errors() {
    let lat = synthetic::spring_network_2d(6, 5, 8);
    let n = lat.matrix.nrows;
    let mut chol = UpdatableCholesky::new(&lat.matrix).unwrap();
    let mut x = vec![0.0; n];
    assert!(matches!(
        chol.solve_sparse(&[0, 1], &[1.0], &mut x),
        Err(UpdownError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        chol.solve_sparse(&[n as u32], &[1.0], &mut x),
        Err(UpdownError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        chol.solve_sparse(&[0], &[1.0], &mut x[1..]),
        Err(UpdownError::DimensionMismatch { .. })
    ));
    let bad = SymBlock {
        dofs: vec![0, 1],
        block: vec![1.0; 3],
    };
    assert!(matches!(
        chol.solve_change_in_place(&bad, &mut x),
        Err(UpdownError::DimensionMismatch { .. })
    ));
    let nan = SymBlock {
        dofs: vec![0],
        block: vec![f64::NAN],
    };
    assert!(matches!(
        chol.solve_change_in_place(&nan, &mut x),
        Err(UpdownError::NonFinite { .. })
    ));
    assert!(matches!(
        chol.solve_in_place(&mut x[1..]),
        Err(UpdownError::DimensionMismatch { .. })
    ));
}

/// `update_and_solve_change` (one pass over the path) against `update` followed by
/// `solve_change_in_place`, along a sequence of removals, for both orderings, and against
/// a fresh faer solve of the changed matrix.
#[test]
fn fused_update_and_solve_matches_the_two_calls() {
    for ordering in [FillOrdering::Amd, FillOrdering::NestedDissection] {
        let lat = synthetic::spring_network_2d(20, 16, 5);
        let mut k = lat.matrix.clone();
        let n = k.nrows;
        let params = UpdownParams {
            ordering,
            ..UpdownParams::default()
        };
        let mut fused = UpdatableCholesky::with_params(&k, params).unwrap();
        let mut split = UpdatableCholesky::with_params(&k, params).unwrap();
        let mut rng = Rng(0x9e37_79b9);
        let f: Vec<f64> = (0..n).map(|_| rng.f64() - 0.5).collect();
        let mut u_fused = solve(&mut fused, &f);
        let mut u_split = u_fused.clone();
        let mut alive = vec![true; lat.elements.len()];
        for step in 0..40 {
            let e = pick_removal(&lat, &mut alive, &mut rng);
            let change = synthetic::removal(&lat.elements[e]);
            fused
                .update_and_solve_change(&change, &mut u_fused)
                .unwrap();
            split.update(&change).unwrap();
            split.solve_change_in_place(&change, &mut u_split).unwrap();
            synthetic::add_block(&mut k, &change, 1.0);
            let d = rel_err(&u_fused, &u_split);
            assert!(d <= 1e-12, "{ordering}, step {step}: fused vs split {d:e}");
            let e = rel_err(&u_fused, &faer_solve(&k, &f));
            assert!(e <= 1e-9, "{ordering}, step {step}: vs fresh solve {e:e}");
        }
        assert!(
            factor_diff(&fused, &split) <= 1e-14,
            "{ordering}: factors differ"
        );
    }
}

#[test]
fn fused_update_refused_leaves_u_unchanged() {
    let lat = synthetic::spring_network_2d(8, 8, 6);
    let mut chol = UpdatableCholesky::new(&lat.matrix).unwrap();
    let b = vec![1.0; lat.matrix.nrows];
    let mut u = solve(&mut chol, &b);
    let before = u.clone();
    let change = indefinite_removal(&lat);
    assert!(matches!(
        chol.update_and_solve_change(&change, &mut u),
        Err(UpdownError::NotPositiveDefinite { .. })
    ));
    assert_eq!(u, before);
    let mut short = vec![0.0; 3];
    assert!(matches!(
        chol.update_and_solve_change(&synthetic::removal(&lat.elements[30]), &mut short),
        Err(UpdownError::DimensionMismatch { .. })
    ));
}

/// Threads change nothing: with 1 and 3 threads (an odd count, so the row splits are
/// uneven) the factor, the factor after each update and every solution are bitwise
/// equal, for both orderings. The lattice is large enough that the sweep splits the rows
/// of its wider supernodes and the backward solve runs subtrees apart (both asserted
/// through the stats, so the parallel code is known to have run).
#[test]
fn threads_give_bitwise_the_same_factor_updates_and_solves() {
    for ordering in [FillOrdering::Amd, FillOrdering::NestedDissection] {
        let lat = synthetic::spring_network_2d(90, 80, 8);
        let k = lat.matrix.clone();
        let n = k.nrows;
        let params = |threads| UpdownParams {
            ordering,
            threads,
            ..UpdownParams::default()
        };
        let mut one = UpdatableCholesky::with_params(&k, params(1)).unwrap();
        let mut three = UpdatableCholesky::with_params(&k, params(3)).unwrap();
        assert_eq!(one.stats().backward_subtrees, 0);
        assert!(three.stats().backward_subtrees >= 2, "{ordering}: no split");
        assert_eq!(
            one.factor_csc().2,
            three.factor_csc().2,
            "{ordering}: factor"
        );
        let mut rng = Rng(0x51ed_270b);
        let f: Vec<f64> = (0..n).map(|_| rng.f64()).collect();
        let mut u1 = solve(&mut one, &f);
        let mut u3 = solve(&mut three, &f);
        assert_eq!(u1, u3, "{ordering}: first solve");
        let mut alive = vec![true; lat.elements.len()];
        let mut split = 0;
        for step in 0..12 {
            let e = pick_removal(&lat, &mut alive, &mut rng);
            let change = synthetic::removal(&lat.elements[e]);
            if step % 2 == 0 {
                one.update_and_solve_change(&change, &mut u1).unwrap();
                three.update_and_solve_change(&change, &mut u3).unwrap();
            } else {
                one.update(&change).unwrap();
                three.update(&change).unwrap();
                one.solve_change_in_place(&change, &mut u1).unwrap();
                three.solve_change_in_place(&change, &mut u3).unwrap();
            }
            assert_eq!(one.stats().last_update_split_blocks, 0);
            split += three.stats().last_update_split_blocks;
            assert_eq!(u1, u3, "{ordering}, step {step}: solutions");
        }
        assert!(split > 0, "{ordering}: no sweep was split between threads");
        assert_eq!(
            one.factor_csc().2,
            three.factor_csc().2,
            "{ordering}: updated"
        );
        let mut x1 = f.clone();
        let mut x3 = f.clone();
        one.solve_in_place(&mut x1).unwrap();
        three.solve_in_place(&mut x3).unwrap();
        assert_eq!(x1, x3, "{ordering}: full solve after the updates");
    }
}

/// An analysis handed on (as `auto::decide` does) gives bitwise the factor of a fresh
/// analysis; one of another pattern of the same size is recognised by its fingerprint
/// and ignored.
#[test]
fn a_reused_analysis_gives_the_same_factor_and_a_foreign_one_is_ignored() {
    use cholesky_updown::ordering;
    let analyse = |k: &CsrMatrix, o| {
        let row_idx: Vec<usize> = k.col_idx.iter().map(|&c| c as usize).collect();
        ordering::analyse(k.nrows, &k.row_ptr, &row_idx, o).unwrap()
    };
    let k = synthetic::spring_network_2d(20, 18, 4).matrix;
    let other = synthetic::spring_network_2d(18, 20, 4).matrix;
    assert_eq!(k.nrows, other.nrows, "same size, other pattern");
    for o in [FillOrdering::Amd, FillOrdering::NestedDissection] {
        let params = UpdownParams {
            ordering: o,
            ..UpdownParams::default()
        };
        let fresh = UpdatableCholesky::with_params(&k, params).unwrap();
        let reused = UpdatableCholesky::with_analysis(&k, params, Some(analyse(&k, o))).unwrap();
        assert_eq!(reused.permutation(), fresh.permutation(), "{o}");
        assert_eq!(reused.factor_csc(), fresh.factor_csc(), "{o}");
        // The foreign analysis is of the other ordering: were it used, the
        // permutation would differ.
        let foreign = match o {
            FillOrdering::Amd => FillOrdering::NestedDissection,
            _ => FillOrdering::Amd,
        };
        let ignored =
            UpdatableCholesky::with_analysis(&k, params, Some(analyse(&other, foreign))).unwrap();
        assert_eq!(ignored.stats().ordering, o);
        assert_eq!(ignored.permutation(), fresh.permutation(), "{o}");
        assert_eq!(ignored.factor_csc(), fresh.factor_csc(), "{o}");
    }
}

/// Cutting supernodes into panels changes where the values are stored and the order of
/// the factorisation's sums, not `L`: for every panel width the factor has the same
/// pattern as with whole supernodes and the same values to round-off, and it follows
/// removals and solves like a fresh faer factorisation. Widths 1 and 3 make every
/// descendant product go through the scatter path, 0 and the default through the direct
/// one on the big separators.
#[test]
fn panels_of_any_width_give_the_same_factor() {
    let lat = synthetic::spring_network_2d(60, 50, 21);
    let params = |panel_cols| UpdownParams {
        ordering: FillOrdering::NestedDissection,
        panel_cols,
        ..UpdownParams::default()
    };
    let whole = UpdatableCholesky::with_params(&lat.matrix, params(0)).unwrap();
    let (p0, r0, v0) = whole.factor_csc();
    let widest = (0..p0.len() - 1).filter(|&j| p0[j + 1] - p0[j] > 1).count();
    assert!(widest > 0);
    let scale = v0.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let mut rng = Rng(77);
    let b: Vec<f64> = (0..lat.matrix.nrows).map(|_| rng.f64()).collect();
    for width in [1, 3, 16, 100, UpdownParams::default().panel_cols] {
        let mut chol = UpdatableCholesky::with_params(&lat.matrix, params(width)).unwrap();
        assert!(chol.stats().supernodes >= whole.stats().supernodes);
        let (p, r, v) = chol.factor_csc();
        assert_eq!((&p, &r), (&p0, &r0), "width {width}: pattern");
        let diff = v
            .iter()
            .zip(&v0)
            .map(|(a, c)| (a - c).abs())
            .fold(0.0, f64::max);
        assert!(
            diff <= 1e-13 * scale,
            "width {width}: values differ by {diff:e}"
        );
        let mut k = lat.matrix.clone();
        let mut alive = vec![true; lat.elements.len()];
        for _ in 0..4 {
            let e = pick_removal(&lat, &mut alive, &mut rng);
            let removal = synthetic::removal(&lat.elements[e]);
            chol.update(&removal).unwrap();
            synthetic::add_block(&mut k, &removal, 1.0);
        }
        let err = rel_err(&solve(&mut chol, &b), &faer_solve(&k, &b));
        assert!(err <= 1e-10, "width {width}: {err:e}");
    }
}

/// A matrix with an entry outside the factor's pattern cannot reuse its analysis:
/// `refactor` analyses it afresh and solves it; one inside the pattern reuses it.
#[test]
fn refactor_reanalyses_only_a_matrix_outside_the_pattern() {
    let lat = synthetic::spring_network_2d(8, 7, 4);
    let mut chol = UpdatableCholesky::new(&lat.matrix).unwrap();
    let mut k = lat.matrix.clone();
    synthetic::add_block(&mut k, &synthetic::removal(&lat.elements[5]), 1.0);
    chol.refactor(&k).unwrap();
    assert_eq!(
        chol.stats().symbolic_seconds,
        0.0,
        "same pattern: analysis reused"
    );
    let n = k.nrows;
    // Couple the first and the last dof, which the lattice does not couple.
    let far = SymBlock {
        dofs: vec![0, (n - 1) as u32],
        block: vec![1.0, -1.0, -1.0, 1.0],
    };
    let mut trip = Vec::new();
    for i in 0..n {
        let (cols, vals) = k.row(i);
        trip.extend(cols.iter().zip(vals).map(|(&j, &v)| (i, j as usize, v)));
    }
    trip.extend([
        (0, 0, 1.0),
        (0, n - 1, -1.0),
        (n - 1, 0, -1.0),
        (n - 1, n - 1, 1.0),
    ]);
    let grown = CsrMatrix::from_triplets(n, n, &trip);
    assert!(matches!(
        chol.update(&far),
        Err(UpdownError::PatternChange { .. })
    ));
    chol.refactor(&grown).unwrap();
    assert!(
        chol.stats().symbolic_seconds > 0.0,
        "new pattern: analysed again"
    );
    let mut rng = Rng(3);
    let b: Vec<f64> = (0..n).map(|_| rng.f64()).collect();
    let err = rel_err(&solve(&mut chol, &b), &faer_solve(&grown, &b));
    assert!(err <= 1e-10, "{err:e}");
}
