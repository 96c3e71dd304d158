//! Every strategy against a dense Cholesky solve, recycling properties, error paths.
mod common;

use common::*;
use krylov_recycle::pcg::{CgWorkspace, PcgParams, pcg};
use krylov_recycle::{
    Certificate, CsrMatrix, IdentityPrecond, MatrixError, Params, ProjectorStorage, RitzChoice,
    SequenceSolver, SolveError, StopRule, Strategy, SymBlock,
};

const ALL: [Strategy; 6] = [
    Strategy::Pcg,
    Strategy::PcgReortho,
    Strategy::Girks,
    Strategy::Srks,
    Strategy::SrksExplicit,
    Strategy::Direct,
];

/// Runs `steps` systems breaking one edge per step; returns (iterations, infos ok).
fn run_sequence(strategy: Strategy, nx: usize, steps: usize, check_dense: bool) -> Vec<usize> {
    let (mut k, edges) = lattice(nx, nx, 1, 21);
    let n = k.nrows;
    let f = random_vec(n, 22);
    let mut s = SequenceSolver::new(Params {
        strategy,
        tol: 1e-10,
        ..Params::default()
    })
    .unwrap();
    let mut u = vec![0.0; n];
    let mut iters = Vec::new();
    for step in 0..steps {
        let ch = if step == 0 {
            None
        } else {
            let b = break_edge(edges[(step * 7919) % edges.len()]);
            k.add_sym_block(&b).unwrap();
            Some(vec![b])
        };
        let info = s.solve(&k, &f, ch.as_deref(), &mut u).unwrap();
        // Reported residual is the true one.
        let mut ku = vec![0.0; n];
        k.spmv(&u, &mut ku);
        let r: f64 = ku
            .iter()
            .zip(&f)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        let nf: f64 = f.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((info.rel_residual - r / nf).abs() <= 1e-3 * r / nf + 1e-15);
        assert!(
            info.rel_residual < 1e-9,
            "{strategy:?} step {step}: {}",
            info.rel_residual
        );
        if check_dense {
            let x = dense_solve(&k, &f);
            // Error ≤ κ·tol; κ ≈ 1e3 here (grounded lattice), tol 1e-10.
            let e = rel_err(&u, &x);
            assert!(e < 1e-6, "{strategy:?} step {step}: error {e}");
        }
        iters.push(info.iterations);
    }
    iters
}

#[test]
fn every_strategy_matches_dense_cholesky() {
    for st in ALL {
        let it = run_sequence(st, 16, 4, true);
        eprintln!("{st:?}: {it:?}");
    }
}

#[test]
fn recycling_reduces_iterations() {
    let pcg = run_sequence(Strategy::Pcg, 40, 6, false);
    let srks = run_sequence(Strategy::Srks, 40, 6, false);
    let expl = run_sequence(Strategy::SrksExplicit, 40, 6, false);
    let girks = run_sequence(Strategy::Girks, 40, 6, false);
    eprintln!("pcg {pcg:?}\nsrks {srks:?}\nexpl {expl:?}\ngirks {girks:?}");
    let tot = |v: &[usize]| v[1..].iter().sum::<usize>();
    assert!(tot(&srks) < tot(&pcg));
    assert!(tot(&girks) < tot(&pcg));
    // Explicit updates give the plain-SRKS iterations (±1).
    for (a, b) in srks.iter().zip(&expl) {
        assert!(a.abs_diff(*b) <= 1, "srks {srks:?} vs explicit {expl:?}");
    }
}

#[test]
fn explicit_equals_plain_srks_on_many_local_changes() {
    let (k0, edges) = lattice(30, 30, 1, 31);
    let n = k0.nrows;
    let f = random_vec(n, 32);
    let mut res = Vec::new();
    for st in [Strategy::Srks, Strategy::SrksExplicit] {
        let mut k = k0.clone();
        let mut s = SequenceSolver::new(Params {
            strategy: st,
            ..Params::default()
        })
        .unwrap();
        let mut u = vec![0.0; n];
        let mut it = Vec::new();
        let mut recomputed = 0;
        for step in 0..25 {
            let ch = if step == 0 {
                None
            } else {
                // Two random edges per step.
                let bs: Vec<_> = (0..2)
                    .map(|q| break_edge(edges[(step * 131 + q * 577) % edges.len()]))
                    .collect();
                for b in &bs {
                    k.add_sym_block(b).unwrap();
                }
                Some(bs)
            };
            let info = s.solve(&k, &f, ch.as_deref(), &mut u).unwrap();
            recomputed += info.recomputed_projector as usize;
            it.push(info.iterations);
        }
        if st == Strategy::SrksExplicit {
            assert_eq!(
                recomputed, 0,
                "explicit updates should not need recomputation"
            );
        }
        assert!(s.recycled() > 0);
        res.push(it);
    }
    for (a, b) in res[0].iter().zip(&res[1]) {
        assert!(a.abs_diff(*b) <= 1, "{:?} vs {:?}", res[0], res[1]);
    }
}

/// SRKS-explicit with the `f32` copy of its projector along a breaking sequence at a
/// tolerance below single precision: every solution is the dense solve's, and the
/// iterations are the `f64` projector's within a few.
#[test]
fn a_single_precision_projector_solves_as_the_double_one() {
    let (k0, edges) = lattice(30, 30, 1, 41);
    let n = k0.nrows;
    let f = random_vec(n, 42);
    let mut runs = Vec::new();
    for storage in ProjectorStorage::ALL {
        let mut k = k0.clone();
        let mut s = SequenceSolver::new(Params {
            strategy: Strategy::SrksExplicit,
            tol: 1e-10,
            projector_storage: storage,
            ..Params::default()
        })
        .unwrap();
        let mut u = vec![0.0; n];
        let mut it = Vec::new();
        for step in 0..20 {
            let ch = (step > 0).then(|| {
                let b = break_edge(edges[(step * 211) % edges.len()]);
                k.add_sym_block(&b).unwrap();
                vec![b]
            });
            let info = s.solve(&k, &f, ch.as_deref(), &mut u).unwrap();
            assert!(
                info.rel_residual < 1e-9,
                "{storage:?} step {step}: {info:?}"
            );
            let e = rel_err(&u, &dense_solve(&k, &f));
            assert!(e < 1e-6, "{storage:?} step {step}: error {e}");
            if step > 0 {
                assert!(
                    info.recycled > 0,
                    "{storage:?} step {step}: nothing recycled"
                );
            }
            it.push(info.iterations);
        }
        runs.push(it);
    }
    let (double, single) = (&runs[0], &runs[1]);
    for (a, b) in double.iter().zip(single) {
        assert!(
            a.abs_diff(*b) <= 2 + a / 20,
            "f64 {double:?} vs f32 {single:?}"
        );
    }
}

#[test]
fn srks_same_system_twice_converges_at_once() {
    let k = laplace2d(60, 60);
    let f = random_vec(k.nrows, 41);
    // Every Ritz vector of the first solve (δ = ∞, all kept, exact C): they span its
    // Krylov space, which holds the solution.
    let mut s = SequenceSolver::new(Params {
        strategy: Strategy::Srks,
        delta: f64::INFINITY,
        ritz_choice: RitzChoice::Converged,
        projector_storage: ProjectorStorage::Double,
        ..Params::default()
    })
    .unwrap();
    let mut u = vec![0.0; k.nrows];
    let first = s.solve(&k, &f, None, &mut u).unwrap();
    let second = s.solve(&k, &f, None, &mut u).unwrap();
    assert!(
        first.iterations > 10,
        "first solve took {}",
        first.iterations
    );
    assert!(
        second.iterations <= 3,
        "second solve took {}",
        second.iterations
    );
    assert!(second.rel_residual < 1e-7);
}

#[test]
fn ritz_values_match_dense_eigenvalues() {
    // ξ huge: L = diag(√a_ii), M = diag(K) = 4 I, so θ ≈ eig(K)/4.
    let k = laplace2d(12, 10);
    let f = random_vec(k.nrows, 51);
    let mut s = SequenceSolver::new(Params {
        strategy: Strategy::Srks,
        xi: 1e30,
        tol: 1e-12,
        ..Params::default()
    })
    .unwrap();
    let mut u = vec![0.0; k.nrows];
    s.solve(&k, &f, None, &mut u).unwrap();
    let theta = &s.ritz().unwrap().all_values;
    let mut eig = to_dense(&k)
        .self_adjoint_eigenvalues(faer::Side::Lower)
        .unwrap();
    eig.iter_mut().for_each(|x| *x /= 4.0);
    let (lmin, lmax) = (eig[0], *eig.last().unwrap());
    let (tmax, tmin) = (theta[0], *theta.last().unwrap());
    assert!((tmax - lmax).abs() <= 1e-8 * lmax, "{tmax} vs {lmax}");
    assert!((tmin - lmin).abs() <= 1e-6 * lmin, "{tmin} vs {lmin}");
    // The second largest too.
    assert!((theta[1] - eig[eig.len() - 2]).abs() <= 1e-6 * lmax);
    // Kept values are among the converged ones.
    assert!(!s.kept_ritz_values().is_empty());
    for t in s.kept_ritz_values() {
        let d = eig
            .iter()
            .map(|e| (e - t).abs())
            .fold(f64::INFINITY, f64::min);
        assert!(d <= 1e-5 * t, "kept Ritz value {t} not an eigenvalue ({d})");
    }
}

#[test]
fn indefinite_breaks_down() {
    let n = 10;
    let t: Vec<_> = (0..n)
        .map(|i| (i, i, if i % 2 == 0 { 1.0 } else { -1.0 }))
        .collect();
    let k = CsrMatrix::from_triplets(n, n, &t);
    let f = vec![1.0; n];
    let mut u = vec![0.0; n];
    let r = pcg(
        &k,
        &IdentityPrecond,
        &f,
        &mut u,
        &PcgParams::default(),
        &mut CgWorkspace::new(n),
    );
    assert!(
        matches!(r, Err(SolveError::Breakdown { curvature, .. }) if curvature <= 0.0),
        "{r:?}"
    );
}

#[test]
fn direct_not_spd() {
    let k = CsrMatrix::from_triplets(2, 2, &[(0, 0, 1.0), (0, 1, 2.0), (1, 0, 2.0), (1, 1, 1.0)]);
    let mut s = SequenceSolver::new(Params {
        strategy: Strategy::Direct,
        ..Params::default()
    })
    .unwrap();
    let mut u = vec![0.0; 2];
    let r = s.solve(&k, &[1.0, 1.0], None, &mut u);
    assert!(
        matches!(r, Err(SolveError::NotPositiveDefinite { .. })),
        "{r:?}"
    );
}

#[test]
fn nan_in_f_is_non_finite() {
    let k = laplace2d(4, 4);
    let mut f = vec![1.0; 16];
    f[5] = f64::NAN;
    for st in ALL {
        let mut s = SequenceSolver::new(Params {
            strategy: st,
            ..Params::default()
        })
        .unwrap();
        let mut u = vec![0.0; 16];
        let r = s.solve(&k, &f, None, &mut u);
        assert_eq!(
            r,
            Err(SolveError::NonFinite {
                what: "f",
                index: 5
            })
        );
    }
    let mut k2 = k.clone();
    k2.values[3] = f64::INFINITY;
    let mut s = SequenceSolver::new(Params::default()).unwrap();
    let mut u = vec![0.0; 16];
    assert!(matches!(
        s.solve(&k2, &[1.0; 16], None, &mut u),
        Err(SolveError::NonFinite {
            what: "K",
            index: 3
        })
    ));
}

#[test]
fn a_column_out_of_range_is_an_invalid_matrix_for_every_strategy() {
    let mut k = laplace2d(4, 4);
    // The last entry of the last row points past the last column.
    *k.col_idx.last_mut().unwrap() = 16;
    for st in ALL {
        let mut s = SequenceSolver::new(Params {
            strategy: st,
            ..Params::default()
        })
        .unwrap();
        let mut u = vec![0.0; 16];
        let r = s.solve(&k, &[1.0; 16], None, &mut u);
        assert_eq!(
            r,
            Err(SolveError::InvalidMatrix(MatrixError::UnsortedRow {
                row: 15
            })),
            "{st:?}"
        );
    }
}

#[test]
fn max_iter_gives_partial_solution() {
    let k = laplace2d(30, 30);
    let f = random_vec(k.nrows, 61);
    let mut s = SequenceSolver::new(Params {
        max_iter: 3,
        ..Params::default()
    })
    .unwrap();
    let mut u = vec![0.0; k.nrows];
    match s.solve(&k, &f, None, &mut u) {
        Err(SolveError::NoConvergence {
            iterations,
            rel_residual,
            solution,
        }) => {
            assert_eq!(iterations, 3);
            assert!(rel_residual.is_finite() && rel_residual < 1.0 && rel_residual > 1e-8);
            assert_eq!(solution, u);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn observer_and_stop_rules() {
    use std::sync::{Arc, Mutex};
    let k = laplace2d(15, 15);
    let f = random_vec(k.nrows, 71);
    let seen = Arc::new(Mutex::new(Vec::new()));
    let seen2 = seen.clone();
    let mut s = SequenceSolver::new(Params {
        stop: StopRule::RelativeToRhs,
        ..Params::default()
    })
    .unwrap();
    s.set_observer(move |i, r| seen2.lock().unwrap().push((i, r)));
    let mut u = vec![0.0; k.nrows];
    let info = s.solve(&k, &f, None, &mut u).unwrap();
    let seen = seen.lock().unwrap();
    assert_eq!(seen.len(), info.iterations + 1);
    assert_eq!(seen.iter().map(|x| x.1).collect::<Vec<_>>(), info.residuals);
    // Warm start from the solution: RelativeToInitialResidual needs a further 1e-8.
    let mut s2 = SequenceSolver::new(Params {
        use_initial_guess: true,
        ..Params::default()
    })
    .unwrap();
    let info2 = s2.solve(&k, &f, None, &mut u).unwrap();
    assert!(info2.rel_residual < info.rel_residual);
}

#[test]
fn explicit_refresh_and_missing_change_recompute() {
    let (mut k, edges) = lattice(20, 20, 1, 81);
    let f = random_vec(k.nrows, 82);
    let mut s = SequenceSolver::new(Params {
        strategy: Strategy::SrksExplicit,
        srks_refresh_every: Some(3),
        ..Params::default()
    })
    .unwrap();
    let mut u = vec![0.0; k.nrows];
    let mut flags = Vec::new();
    for step in 0..8 {
        let b = break_edge(edges[step * 13]);
        if step > 0 {
            k.add_sym_block(&b).unwrap();
        }
        // Step 5 withholds the change: must recompute.
        let ch = (step > 0 && step != 5).then(|| vec![b]);
        let info = s.solve(&k, &f, ch.as_deref(), &mut u).unwrap();
        assert!(info.rel_residual < 1e-7);
        flags.push(info.recomputed_projector);
    }
    // Refresh on the 3rd system after the last recomputation; step 5 has no change.
    assert_eq!(
        flags,
        [false, false, false, true, false, true, false, false]
    );
}

/// One step pinning a whole region (one diagonal block per dof, as a lattice run does
/// for a fragment cut free) is refactorised rather than absorbed block by block; a single
/// edge removal is absorbed. Both solutions match a dense solve.
#[test]
fn direct_update_refactors_when_a_change_has_many_blocks() {
    let (mut k, edges) = lattice(30, 30, 1, 5);
    let n = k.nrows;
    let f = random_vec(n, 6);
    let mut s = SequenceSolver::new(Params {
        strategy: Strategy::DirectUpdate,
        ..Params::default()
    })
    .unwrap();
    let mut u = vec![0.0; n];
    s.solve(&k, &f, None, &mut u).unwrap();

    let b = break_edge(edges[100]);
    k.add_sym_block(&b).unwrap();
    let info = s.solve(&k, &f, Some(&[b]), &mut u).unwrap();
    assert!(!info.recomputed_projector, "one edge must be absorbed");
    assert!(rel_err(&u, &dense_solve(&k, &f)) < 1e-8);

    let pins: Vec<SymBlock> = (n / 2..n)
        .map(|d| SymBlock::new(vec![d as u32], vec![2.0]))
        .collect();
    for p in &pins {
        k.add_sym_block(p).unwrap();
    }
    let info = s.solve(&k, &f, Some(&pins), &mut u).unwrap();
    assert!(
        info.recomputed_projector,
        "{} blocks must refactor",
        pins.len()
    );
    assert!(rel_err(&u, &dense_solve(&k, &f)) < 1e-8);
}

/// `solve_certified` hands the test the current iterate with an energy-norm error bound
/// that holds (checked against a dense solve) and stops where the test accepts.
#[test]
fn certified_solve_bounds_the_error_and_stops_when_accepted() {
    for strategy in [Strategy::Pcg, Strategy::SrksExplicit] {
        let (mut k, edges) = lattice(20, 20, 1, 9);
        let n = k.nrows;
        let f = random_vec(n, 10);
        let mut s = SequenceSolver::new(Params {
            strategy,
            xi: 1e-2,
            ..Params::default()
        })
        .unwrap();
        let mut u = vec![0.0; n];
        s.solve(&k, &f, None, &mut u).unwrap();
        let b = break_edge(edges[333]);
        k.add_sym_block(&b).unwrap();
        let exact = dense_solve(&k, &f);
        let mut seen = 0;
        let mut accept = |c: &Certificate<'_>| {
            let e: Vec<f64> = c.u.iter().zip(&exact).map(|(a, b)| a - b).collect();
            let mut ke = vec![0.0; n];
            k.spmv(&e, &mut ke);
            let energy = e.iter().zip(&ke).map(|(a, b)| a * b).sum::<f64>().sqrt();
            assert!(
                energy <= c.energy_error,
                "{strategy:?} it {}: ‖e‖_K = {energy} > bound {}",
                c.iteration,
                c.energy_error
            );
            seen += 1;
            c.iteration == 6
        };
        let info = s
            .solve_certified(&k, &f, Some(&[b]), &mut u, &mut accept)
            .unwrap();
        assert!(info.stopped_early, "{strategy:?}");
        assert_eq!((info.iterations, seen), (6, 6), "{strategy:?}");
        assert!(
            info.rel_residual > 1e-8,
            "{strategy:?}: stopped before the tolerance"
        );
    }
}

/// With no memory for Lanczos vectors, SRKS records one step, keeps no Ritz vector and
/// still solves every system to the tolerance.
#[test]
fn srks_within_a_lanczos_memory_cap_still_solves() {
    let (mut k, edges) = lattice(16, 16, 1, 3);
    let n = k.nrows;
    let f = random_vec(n, 4);
    let mut s = SequenceSolver::new(Params {
        strategy: Strategy::SrksExplicit,
        lanczos_memory_mib: 0,
        ..Params::default()
    })
    .unwrap();
    let mut u = vec![0.0; n];
    let info = s.solve(&k, &f, None, &mut u).unwrap();
    assert!(info.iterations > 1);
    assert_eq!(s.recycled(), 0);
    let b = break_edge(edges[50]);
    k.add_sym_block(&b).unwrap();
    let info = s.solve(&k, &f, Some(&[b]), &mut u).unwrap();
    assert!(info.rel_residual <= 1e-8);
    assert!(rel_err(&u, &dense_solve(&k, &f)) < 1e-5);
}

/// `DirectUpdate` along 30 removals with a fixed `f` (each step solved by the sparse
/// correction of the previous solution) matches a dense solve at every step.
#[test]
fn direct_update_corrections_track_a_removal_sequence() {
    run_sequence(Strategy::DirectUpdate, 12, 30, true);
}

/// A grounded lattice cut in two along `x = nx/2`; the loose half is then held by
/// springs equal to its `K⁰` diagonal (how a fracture code pins a fragment). Returns
/// `K⁰`, the pinned matrix and the whole change.
fn cut_and_pin(nx: usize, ny: usize) -> (CsrMatrix, CsrMatrix, Vec<SymBlock>) {
    let (k0, edges) = lattice(nx, ny, 1, 31);
    let mut k = k0.clone();
    let loose = |p: usize| p / ny >= nx / 2;
    let mut change: Vec<SymBlock> = edges
        .iter()
        .filter(|&&(p, q, _)| loose(p) != loose(q))
        .map(|&e| break_edge(e))
        .collect();
    let diag = to_dense(&k0);
    change.extend(
        (0..k0.nrows)
            .filter(|&p| loose(p))
            .map(|p| SymBlock::new(vec![p as u32], vec![diag[(p, p)]])),
    );
    for b in &change {
        k.add_sym_block(b).unwrap();
    }
    (k0, k, change)
}

/// After a large constrained region, an IC factor of `K⁰` is a poor preconditioner;
/// `rebuild_preconditioner` replaces it by the factor of the given matrix (the same as a
/// new sequence starting there would build), and the next solve reports the rebuild.
/// SRKS-explicit drops its Ritz vectors of `K⁰` and harvests new ones from that solve.
#[test]
fn rebuilding_the_preconditioner_after_a_pinned_region() {
    let (k0, k, change) = cut_and_pin(40, 20);
    let n = k0.nrows;
    let f = random_vec(n, 32);
    let exact = dense_solve(&k, &f);
    for strategy in [Strategy::Pcg, Strategy::SrksExplicit] {
        let params = Params {
            strategy,
            tol: 1e-10,
            ..Params::default()
        };
        let mut iterations = Vec::new();
        for rebuild in [false, true] {
            let mut s = SequenceSolver::new(params.clone()).unwrap();
            let mut u = vec![0.0; n];
            s.solve(&k0, &f, None, &mut u).unwrap();
            let recycled = s.recycled();
            if rebuild {
                s.rebuild_preconditioner(&k).unwrap();
            }
            let info = s.solve(&k, &f, Some(&change), &mut u).unwrap();
            assert!(rel_err(&u, &exact) < 1e-6, "{strategy:?} rebuild {rebuild}");
            assert_eq!(info.precond_attempts > 0, rebuild, "{strategy:?}");
            if rebuild && strategy == Strategy::SrksExplicit {
                assert_eq!(
                    info.recycled, 0,
                    "the system after a rebuild deflates nothing"
                );
                assert!(s.recycled() > 0, "new Ritz vectors harvested");
            } else {
                assert_eq!(s.recycled(), recycled, "{strategy:?}: recycled space kept");
            }
            iterations.push(info.iterations);
            if rebuild {
                // The same factor (and for SRKS the same harvest) as a sequence that
                // starts at the pinned matrix.
                let mut fresh = SequenceSolver::new(params.clone()).unwrap();
                let mut v = vec![0.0; n];
                let first = fresh.solve(&k, &f, None, &mut v).unwrap();
                assert_eq!(first.iterations, info.iterations);
                assert!(u.iter().zip(&v).all(|(a, b)| a.to_bits() == b.to_bits()));
            }
        }
        assert!(
            3 * iterations[1] <= iterations[0],
            "{strategy:?}: {} iterations with the factor of K⁰, {} rebuilt",
            iterations[0],
            iterations[1]
        );
    }
}

/// From a rebuild on, SRKS-explicit is a new sequence whose first matrix is the pinned
/// one (bit for bit), and its new Ritz vectors deflate: the system after the harvest
/// takes fewer iterations than PCG with the same rebuilt factor.
#[test]
fn after_a_rebuild_srks_recycles_ritz_vectors_of_the_new_matrix() {
    let (k0, k, change) = cut_and_pin(60, 30);
    let n = k0.nrows;
    let (f1, f2) = (random_vec(n, 35), random_vec(n, 36));
    // A coarse IC(ξ), so that the grounded half keeps a spectrum worth deflating.
    let solver = |strategy| {
        SequenceSolver::new(Params {
            strategy,
            xi: 0.1,
            tol: 1e-10,
            ..Params::default()
        })
        .unwrap()
    };
    let mut s = solver(Strategy::SrksExplicit);
    let mut u = vec![0.0; n];
    s.solve(&k0, &f1, None, &mut u).unwrap();
    let stale = s.kept_ritz_values().to_vec();
    s.rebuild_preconditioner(&k).unwrap();
    s.solve(&k, &f1, Some(&change), &mut u).unwrap();
    assert_ne!(s.kept_ritz_values(), &stale[..], "Ritz values of K⁰ kept");
    let second = s.solve(&k, &f2, None, &mut u).unwrap();
    assert!(rel_err(&u, &dense_solve(&k, &f2)) < 1e-6);

    let mut fresh = solver(Strategy::SrksExplicit);
    let mut v = vec![0.0; n];
    fresh.solve(&k, &f1, None, &mut v).unwrap();
    let fresh_second = fresh.solve(&k, &f2, None, &mut v).unwrap();
    assert_eq!(second.iterations, fresh_second.iterations);
    assert_eq!(second.recycled, fresh_second.recycled);
    assert!(u.iter().zip(&v).all(|(a, b)| a.to_bits() == b.to_bits()));

    let mut pcg = solver(Strategy::Pcg);
    pcg.solve(&k, &f1, None, &mut v).unwrap();
    let pcg_second = pcg.solve(&k, &f2, None, &mut v).unwrap();
    assert!(
        4 * second.iterations <= 3 * pcg_second.iterations,
        "SRKS-explicit {} iterations with {} Ritz vectors, PCG {}",
        second.iterations,
        second.recycled,
        pcg_second.iterations
    );
}

#[test]
fn rebuilding_the_preconditioner_checks_its_matrix() {
    let (k0, _, _) = cut_and_pin(12, 6);
    let n = k0.nrows;
    let f = random_vec(n, 33);
    let mut s = SequenceSolver::new(Params::default()).unwrap();
    // Before the first solve there is nothing to rebuild.
    s.rebuild_preconditioner(&laplace2d(3, 3)).unwrap();
    let mut u = vec![0.0; n];
    s.solve(&k0, &f, None, &mut u).unwrap();
    let e = s.rebuild_preconditioner(&laplace2d(3, 3)).unwrap_err();
    assert!(matches!(e, SolveError::DimensionMismatch { .. }), "{e}");
    let mut bad = k0.clone();
    bad.values[0] = f64::NAN;
    let e = s.rebuild_preconditioner(&bad).unwrap_err();
    assert!(matches!(e, SolveError::NonFinite { what: "K", .. }), "{e}");
    // The previous factor is kept: the same system solves as before.
    let info = s.solve(&k0, &f, None, &mut u).unwrap();
    assert_eq!(info.precond_attempts, 0);
    assert!(rel_err(&u, &dense_solve(&k0, &f)) < 1e-6);
}

/// After a rebuilt preconditioner the old `λ_min(M⁻¹K⁰)` is not used for certificates:
/// PCG and SRKS-explicit solve the next system to the tolerance while they estimate the
/// new one (SRKS from the Lanczos run that harvests its new Ritz vectors), then certify
/// again with a bound that holds.
#[test]
fn a_rebuilt_preconditioner_is_certified_only_with_its_own_estimate() {
    let (k0, k, change) = cut_and_pin(30, 15);
    let n = k0.nrows;
    let f = random_vec(n, 34);
    let exact = dense_solve(&k, &f);
    for strategy in [Strategy::Pcg, Strategy::SrksExplicit] {
        let mut s = SequenceSolver::new(Params {
            strategy,
            ..Params::default()
        })
        .unwrap();
        let mut u = vec![0.0; n];
        s.solve(&k0, &f, None, &mut u).unwrap();
        s.rebuild_preconditioner(&k).unwrap();
        let mut changes = Some(&change[..]);
        for system in 1..=3 {
            u.iter_mut().for_each(|x| *x = 0.0);
            let mut calls = 0;
            let mut accept = |c: &Certificate<'_>| {
                let e: Vec<f64> = c.u.iter().zip(&exact).map(|(a, b)| a - b).collect();
                let mut ke = vec![0.0; n];
                k.spmv(&e, &mut ke);
                let energy = e.iter().zip(&ke).map(|(a, b)| a * b).sum::<f64>().sqrt();
                assert!(energy <= c.energy_error, "{strategy:?} system {system}");
                calls += 1;
                c.iteration == 3
            };
            let info = s
                .solve_certified(&k, &f, changes.take(), &mut u, &mut accept)
                .unwrap();
            let certifies = system > 1;
            assert_eq!(
                info.stopped_early, certifies,
                "{strategy:?} system {system}"
            );
            assert_eq!(calls > 0, certifies, "{strategy:?} system {system}");
            if !certifies {
                assert!(info.rel_residual <= 1e-8, "{strategy:?} system {system}");
            }
        }
    }
}

/// The generic PCG and the IC(ξ) factor check their own parameters: a NaN or
/// out-of-range value is an error naming it, before any arithmetic.
#[test]
fn pcg_and_ic_refuse_parameters_out_of_range() {
    use krylov_recycle::{IcParams, IncompleteCholesky};
    let a = CsrMatrix::from_triplets(2, 2, &[(0, 0, 4.0), (0, 1, 1.0), (1, 0, 1.0), (1, 1, 3.0)]);
    let f = vec![1.0, 2.0];
    for (params, name) in [
        (
            PcgParams {
                tol: 2.0,
                ..PcgParams::default()
            },
            "tol",
        ),
        (
            PcgParams {
                tol: f64::NAN,
                ..PcgParams::default()
            },
            "tol",
        ),
        (
            PcgParams {
                max_iter: 0,
                ..PcgParams::default()
            },
            "max_iter",
        ),
        (
            PcgParams {
                threads: 0,
                ..PcgParams::default()
            },
            "threads",
        ),
    ] {
        let mut u = vec![0.0; 2];
        match pcg(
            &a,
            &IdentityPrecond,
            &f,
            &mut u,
            &params,
            &mut CgWorkspace::new(2),
        ) {
            Err(SolveError::InvalidParameter(e)) => assert_eq!(e.name(), name),
            other => panic!("{name}: expected InvalidParameter, got {other:?}"),
        }
        assert_eq!(u, [0.0, 0.0], "{name}: u was touched");
    }
    for (params, name) in [
        (
            IcParams {
                xi: -1.0,
                ..IcParams::default()
            },
            "xi",
        ),
        (
            IcParams {
                xi: f64::NAN,
                ..IcParams::default()
            },
            "xi",
        ),
        (
            IcParams {
                max_attempts: 0,
                ..IcParams::default()
            },
            "max_attempts",
        ),
    ] {
        match IncompleteCholesky::new(&a, &params) {
            Err(SolveError::InvalidParameter(e)) => assert_eq!(e.name(), name),
            other => panic!("{name}: expected InvalidParameter, got {other:?}"),
        }
    }
}

/// A direct-update sequence solver on `threads` threads.
fn direct_update(threads: usize) -> SequenceSolver {
    SequenceSolver::new(Params {
        strategy: Strategy::DirectUpdate,
        threads,
        ..Params::default()
    })
    .unwrap()
}

#[test]
fn a_matrix_fault_is_the_same_error_whatever_the_thread_count() {
    // 3 600 rows: more than one chunk of the parallel row scan.
    let k = laplace2d(60, 60);
    let n = k.nrows;
    let mut nan = k.clone();
    let (in_row_2500, in_row_300) = (k.row_ptr[2500] + 1, k.row_ptr[300]);
    nan.values[in_row_2500] = f64::NAN;
    nan.values[in_row_300] = f64::INFINITY;
    let mut unsorted = nan.clone();
    let p = unsorted.row_ptr[3000];
    unsorted.col_idx.swap(p, p + 1);
    let cases = [
        (
            nan,
            SolveError::NonFinite {
                what: "K",
                index: in_row_300,
            },
        ),
        (
            unsorted,
            SolveError::InvalidMatrix(MatrixError::UnsortedRow { row: 3000 }),
        ),
    ];
    for (bad, expected) in cases {
        for threads in [1, 2, 3] {
            let mut s = direct_update(threads);
            let mut u = vec![0.0; n];
            assert_eq!(
                s.solve(&bad, &vec![1.0; n], None, &mut u),
                Err(expected.clone()),
                "{threads} threads"
            );
        }
    }
}

/// After the first system, direct-update checks K's rows in the residual's pass: a
/// fault of K there is the same error as the up-front check gives (for 1 and 2 threads),
/// and the next system with a valid K is solved afresh, to the direct solution.
#[test]
fn direct_update_checks_k_with_the_residual_after_a_change() {
    let k0 = laplace2d(60, 60);
    let n = k0.nrows;
    let f = random_vec(n, 5);
    let spring = |i: u32, j: u32| SymBlock::new(vec![i, j], vec![-0.5, 0.5, 0.5, -0.5]);
    let first_fault = k0.row_ptr[2800] + 2;
    for threads in [1, 2] {
        let mut s = direct_update(threads);
        let mut u = vec![0.0; n];
        s.solve(&k0, &f, None, &mut u).unwrap();
        let mut k1 = k0.clone();
        let c1 = [spring(10, 11)];
        k1.add_sym_block(&c1[0]).unwrap();
        let mut bad = k1.clone();
        bad.values[first_fault] = f64::NAN;
        bad.values[k0.row_ptr[3500]] = f64::INFINITY;
        assert_eq!(
            s.solve(&bad, &f, Some(&c1), &mut u),
            Err(SolveError::NonFinite {
                what: "K",
                index: first_fault,
            }),
            "{threads} threads"
        );
        let p = k1.row_ptr[1234];
        let c2 = [spring(20, 21)];
        let mut k2 = k1.clone();
        k2.add_sym_block(&c2[0]).unwrap();
        let mut unsorted2 = k2.clone();
        unsorted2.col_idx.swap(p, p + 1);
        assert_eq!(
            s.solve(&unsorted2, &f, Some(&c2), &mut u),
            Err(SolveError::InvalidMatrix(MatrixError::UnsortedRow {
                row: 1234
            })),
            "{threads} threads"
        );
        // The factor cannot be trusted after a rejected K: the next valid system is
        // factored afresh, whatever change comes with it.
        let c3 = [spring(30, 31)];
        let mut k3 = k2.clone();
        k3.add_sym_block(&c3[0]).unwrap();
        let info = s.solve(&k3, &f, Some(&c3), &mut u).unwrap();
        assert!(info.rel_residual <= 1e-12, "{}", info.rel_residual);
        let mut direct = SequenceSolver::new(Params {
            strategy: Strategy::Direct,
            ..Params::default()
        })
        .unwrap();
        let mut v = vec![0.0; n];
        direct.solve(&k3, &f, None, &mut v).unwrap();
        let diff = u
            .iter()
            .zip(&v)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let scale = v.iter().map(|x| x.abs()).fold(0.0, f64::max);
        assert!(diff <= 1e-12 * scale, "{diff:e} against {scale:e}");
    }
}
