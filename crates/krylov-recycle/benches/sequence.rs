//! Whole-operation timings printed to stderr: the IC(ξ) build and apply on two 240 000-row
//! matrices, and a 20-system sequence per strategy on a 120 000-row lattice, with one and
//! two threads. `cargo bench -p krylov-recycle --bench sequence`.
#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::*;
use krylov_recycle::{IcParams, IncompleteCholesky, Params, SequenceSolver, Strategy};

fn ic_build_240k() {
    for (name, k) in [
        ("5-point Laplacian 490x490", laplace2d(490, 490)),
        ("25-point lattice 490x490", lattice(490, 490, 2, 1).0),
    ] {
        for xi in [1e-2, 1e-3, 1e-4] {
            let t = Instant::now();
            let l = IncompleteCholesky::new(
                &k,
                &IcParams {
                    xi,
                    ..Default::default()
                },
            )
            .unwrap();
            let dt = t.elapsed().as_secs_f64();
            let mut x = random_vec(k.nrows, 2);
            let t = Instant::now();
            l.solve_in_place(&mut x);
            eprintln!(
                "{name}: n {} nnz(K) {} xi {xi:e}: IC {dt:.3} s, nnz(L) {} ({:.2} nnz(K)), shift {}, solve {:.4} s",
                k.nrows,
                k.nnz(),
                l.nnz(),
                l.nnz() as f64 / k.nnz() as f64,
                l.shift(),
                t.elapsed().as_secs_f64()
            );
        }
    }
}

fn sample_sequence_per_strategy() {
    let (k0, edges) = lattice(200, 200, 1, 3);
    let f = random_vec(k0.nrows, 4);
    for threads in [1, 2] {
        for st in [
            Strategy::Pcg,
            Strategy::PcgReortho,
            Strategy::Girks,
            Strategy::Srks,
            Strategy::SrksExplicit,
            Strategy::Direct,
        ] {
            if threads == 2 && matches!(st, Strategy::PcgReortho | Strategy::Girks) {
                continue;
            }
            let mut k = k0.clone();
            let mut s = SequenceSolver::new(Params {
                strategy: st,
                threads,
                ..Params::default()
            })
            .unwrap();
            let mut u = vec![0.0; k.nrows];
            let mut its = Vec::new();
            let (mut pre, mut setup, mut iter) = (0.0, 0.0, 0.0);
            let t = Instant::now();
            for step in 0..20 {
                let ch = if step == 0 {
                    None
                } else {
                    let b = break_edge(edges[(step * 7919) % edges.len()]);
                    k.add_sym_block(&b).unwrap();
                    Some(vec![b])
                };
                let info = s.solve(&k, &f, ch.as_deref(), &mut u).unwrap();
                its.push(info.iterations);
                pre += info.precond_s;
                setup += info.setup_s;
                iter += info.iter_s;
            }
            eprintln!(
                "{st:?} threads {threads}: n {} recycled {} total {:.2} s (precond {pre:.2}, setup {setup:.2}, iter {iter:.2}); iterations {} {:?}",
                k.nrows,
                s.recycled(),
                t.elapsed().as_secs_f64(),
                its.iter().sum::<usize>(),
                its
            );
        }
    }
}

fn main() {
    ic_build_240k();
    sample_sequence_per_strategy();
}
