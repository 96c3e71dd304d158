//! The decomposed solver against a direct solve of the assembled system, along a
//! sequence of removals, for every recycling mode and part count.

use krylov_recycle::cholesky_updown::{CsrMatrix, SymBlock, UpdatableCholesky, synthetic};
use krylov_recycle::dd::{DdError, DdSolver, Decomposition, Place};
use krylov_recycle::{Params, Strategy};

fn params(strategy: Strategy) -> Params {
    Params {
        strategy,
        tol: 1e-10,
        ..Params::default()
    }
}

fn direct(k: &CsrMatrix, f: &[f64]) -> Vec<f64> {
    let mut u = f.to_vec();
    UpdatableCholesky::new(k)
        .unwrap()
        .solve_in_place(&mut u)
        .unwrap();
    u
}

fn rel_residual(k: &CsrMatrix, f: &[f64], u: &[f64]) -> f64 {
    let mut ku = vec![0.0; f.len()];
    k.spmv(u, &mut ku);
    let r: f64 = f.iter().zip(&ku).map(|(a, b)| (a - b).powi(2)).sum();
    (r / f.iter().map(|x| x * x).sum::<f64>()).sqrt()
}

fn max_rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// Elements whose dofs are all on the interface, and elements with interior dofs.
fn classify(d: &Decomposition, elements: &[SymBlock]) -> (Vec<usize>, Vec<usize>) {
    let (mut iface, mut inner) = (Vec::new(), Vec::new());
    for (e, b) in elements.iter().enumerate() {
        let all = b
            .dofs
            .iter()
            .all(|&x| matches!(d.place[x as usize], Place::Interface { .. }));
        if all { iface.push(e) } else { inner.push(e) }
    }
    (iface, inner)
}

#[test]
fn decomposed_solutions_equal_the_direct_ones_along_a_sequence() {
    let net = synthetic::spring_network_2d(24, 18, 5);
    let f: Vec<f64> = (0..net.matrix.nrows)
        .map(|i| ((i * 7) % 11) as f64 - 4.0)
        .collect();
    for parts in [1, 2, 4] {
        for strategy in [Strategy::Pcg, Strategy::Srks, Strategy::SrksExplicit] {
            let mut k = net.matrix.clone();
            let d = Decomposition::metis(&k, parts).unwrap();
            let (iface, inner) = classify(&d, &net.elements);
            if parts > 1 {
                assert!(!iface.is_empty(), "no element on the interface");
            }
            // Both kinds of removal, spread over the lattice.
            let mut removals: Vec<usize> = inner.iter().step_by(97).copied().take(8).collect();
            removals.extend(iface.iter().step_by(5).take(4));
            let mut dd = DdSolver::from_matrix(&k, d, params(strategy)).unwrap();
            let mut u = vec![0.0; k.nrows];
            let mut iterations = Vec::new();
            for step in 0..=removals.len() {
                if step > 0 {
                    let removal = synthetic::removal(&net.elements[removals[step - 1]]);
                    synthetic::add_block(&mut k, &removal, 1.0);
                    dd.apply_change(&removal).unwrap();
                }
                let info = dd.solve_global(&f, &mut u).unwrap();
                let exact = direct(&k, &f);
                let diff = max_rel_diff(&u, &exact);
                let res = rel_residual(&k, &f, &u);
                assert!(
                    diff < 1e-7 && res < 1e-10 * 1.01 && (info.rel_residual - res).abs() < 1e-12,
                    "p={parts} {strategy:?} system {step}: diff {diff:e}, residual {res:e} \
                     (reported {:e})",
                    info.rel_residual
                );
                iterations.push(info.iterations);
            }
            if strategy != Strategy::Pcg && parts > 1 {
                let later = iterations[1..].iter().max().unwrap();
                assert!(
                    *later < iterations[0],
                    "p={parts} {strategy:?}: recycling did not cut iterations: {iterations:?}"
                );
            }
        }
    }
}

#[test]
fn explicit_and_recomputed_projectors_give_the_same_iterates() {
    let net = synthetic::spring_network_2d(20, 16, 9);
    let f = vec![1.0; net.matrix.nrows];
    let run = |strategy| {
        let mut k = net.matrix.clone();
        let d = Decomposition::metis(&k, 3).unwrap();
        let mut dd = DdSolver::from_matrix(&k, d, params(strategy)).unwrap();
        let mut u = vec![0.0; k.nrows];
        let mut out = Vec::new();
        for step in 0..10 {
            if step > 0 {
                let removal = synthetic::removal(&net.elements[step * 53]);
                synthetic::add_block(&mut k, &removal, 1.0);
                dd.apply_change(&removal).unwrap();
            }
            let info = dd.solve_global(&f, &mut u).unwrap();
            out.push((info.iterations, u.clone()));
        }
        out
    };
    let (a, b) = (run(Strategy::Srks), run(Strategy::SrksExplicit));
    for (s, ((ia, ua), (ib, ub))) in a.iter().zip(&b).enumerate() {
        assert!(
            ia.abs_diff(*ib) <= 1,
            "system {s}: {ia} against {ib} iterations"
        );
        assert!(max_rel_diff(ub, ua) < 1e-8, "system {s}");
    }
}

#[test]
fn results_are_bitwise_the_same_for_one_and_two_threads() {
    let net = synthetic::spring_network_2d(30, 20, 4);
    let f = vec![1.0; net.matrix.nrows];
    let run = |threads| {
        let mut k = net.matrix.clone();
        let d = Decomposition::metis(&k, 4).unwrap();
        let p = Params {
            threads,
            ..params(Strategy::SrksExplicit)
        };
        let mut dd = DdSolver::from_matrix(&k, d, p).unwrap();
        let mut u = vec![0.0; k.nrows];
        let mut out = Vec::new();
        for step in 0..6 {
            if step > 0 {
                let removal = synthetic::removal(&net.elements[step * 211]);
                synthetic::add_block(&mut k, &removal, 1.0);
                dd.apply_change(&removal).unwrap();
            }
            dd.solve_global(&f, &mut u).unwrap();
            out.extend(u.iter().map(|x| x.to_bits()));
        }
        out
    };
    assert!(run(1) == run(2), "1 and 2 threads differ");
}

#[test]
fn a_refused_change_leaves_the_solver_as_it_was() {
    let net = synthetic::spring_network_2d(12, 10, 2);
    let k = net.matrix.clone();
    let d = Decomposition::metis(&k, 2).unwrap();
    let (_, inner) = classify(&d, &net.elements);
    let mut dd = DdSolver::from_matrix(&k, d, params(Strategy::SrksExplicit)).unwrap();
    let f = vec![1.0; k.nrows];
    let mut u = vec![0.0; k.nrows];
    dd.solve_global(&f, &mut u).unwrap();
    // Ten times an element's stiffness taken away: K_II is no longer positive definite.
    let element = &net.elements[inner[inner.len() / 2]];
    let mut crush = synthetic::removal(element);
    crush.block.iter_mut().for_each(|x| *x *= 10.0);
    let err = dd.apply_change(&crush).unwrap_err();
    assert!(
        matches!(err, DdError::Factor { .. } | DdError::SingularChange { .. }),
        "{err}"
    );
    let info = dd.solve_global(&f, &mut u).unwrap();
    assert!(max_rel_diff(&u, &direct(&k, &f)) < 1e-7 && info.rel_residual < 1e-10 * 1.01);
}

#[test]
fn bad_input_is_a_clear_error() {
    let net = synthetic::spring_network_2d(12, 10, 2);
    let k = net.matrix.clone();
    let d = Decomposition::metis(&k, 2).unwrap();
    let a = d.interiors[0][0];
    let b = d.interiors[1][0];
    let mut dd = DdSolver::from_matrix(&k, d, params(Strategy::SrksExplicit)).unwrap();
    let across = SymBlock::new(vec![a, b], vec![1.0, -1.0, -1.0, 1.0]);
    let err = dd.apply_change(&across).unwrap_err().to_string();
    assert!(
        err.contains("couples the interiors of parts 0 and 1"),
        "{err}"
    );
    let mut f = vec![1.0; k.nrows];
    f[3] = f64::NAN;
    let mut u = vec![0.0; k.nrows];
    let err = dd.solve_global(&f, &mut u).unwrap_err().to_string();
    assert!(err.contains("non-finite value in f"), "{err}");
    let err = dd.solve_global(&f[1..], &mut u).unwrap_err().to_string();
    assert!(err.contains("dimension mismatch: f"), "{err}");
    let gmres = Params {
        strategy: Strategy::Girks,
        ..Params::default()
    };
    let d = Decomposition::metis(&k, 2).unwrap();
    let err = DdSolver::from_matrix(&k, d, gmres).unwrap_err().to_string();
    assert!(err.contains("pcg, srks or srks-explicit"), "{err}");
}

#[test]
fn neumann_neumann_solves_the_same_systems_in_fewer_iterations() {
    let net = synthetic::spring_network_2d(40, 30, 6);
    let f: Vec<f64> = (0..net.matrix.nrows)
        .map(|i| ((i * 5) % 7) as f64 - 3.0)
        .collect();
    let run = |neumann: bool| {
        let mut k = net.matrix.clone();
        let d = Decomposition::metis(&k, 4).unwrap();
        let p = params(Strategy::SrksExplicit);
        let mut dd = if neumann {
            DdSolver::from_elements(&k, &net.elements, d, p).unwrap()
        } else {
            DdSolver::from_matrix(&k, d, p).unwrap()
        };
        let mut u = vec![0.0; k.nrows];
        let mut iterations = Vec::new();
        for step in 0..8 {
            if step > 0 {
                let removal = synthetic::removal(&net.elements[step * 331]);
                synthetic::add_block(&mut k, &removal, 1.0);
                dd.apply_change(&removal).unwrap();
            }
            let info = dd.solve_global(&f, &mut u).unwrap();
            let diff = max_rel_diff(&u, &direct(&k, &f));
            assert!(
                diff < 1e-7,
                "neumann {neumann} system {step}: diff {diff:e}"
            );
            iterations.push(info.iterations);
        }
        iterations
    };
    let (blocks, nn) = (run(false), run(true));
    eprintln!("block Jacobi {blocks:?}, Neumann–Neumann {nn:?}");
    let total = |v: &[usize]| v.iter().sum::<usize>();
    assert!(2 * total(&nn) < total(&blocks), "{nn:?} against {blocks:?}");
}
