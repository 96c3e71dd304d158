//! Updatable Cholesky on a 240 267-dof synthetic 2D spring network (nnz(K) = 5.0 M):
//! factor (`new`), numeric refactor, one solve (faer's supernodal solve and ours on the
//! same factor), one solve with the 6 dofs of one spring as right-hand side, and one spring
//! removal absorbed in the factor. After the criterion groups, a per-step summary prints
//! the medians (the three solves interleaved in one loop, so their ratios are measured
//! under the same load) and the deliverable ratio `(update + solve) / (refactor + solve)`,
//! also with the sparse correction `u ← u − K_new⁻¹ (ΔK u)` in place of the solve, plus
//! the drift of the updated factor after 100 successive removals.
//!
//! `cargo bench -p cholesky-updown --bench updown`
//! (`UPDOWN_N=100` for a quick 100 × 100 run.)

use std::hint::black_box;
use std::time::{Duration, Instant};

use cholesky_updown::CsrMatrix;
use cholesky_updown::UpdatableCholesky;
use cholesky_updown::reference::FaerCholesky;
use cholesky_updown::synthetic::{self, Network2d};
use criterion::{Criterion, criterion_group};

fn side() -> usize {
    std::env::var("UPDOWN_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(283)
}

fn lattice() -> Network2d {
    synthetic::spring_network_2d(side(), side(), 2009)
}

/// Interior springs (6 × 6 blocks) spread over the network, chosen by a fixed stride.
fn springs(lat: &Network2d, count: usize) -> Vec<usize> {
    let six: Vec<usize> = (0..lat.elements.len())
        .filter(|&e| lat.elements[e].dofs.len() == 6)
        .collect();
    (0..count)
        .map(|i| six[(i * 7919 + 13) % six.len()])
        .collect()
}

fn rhs(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| ((i * 37 % 101) as f64 - 50.0) / 50.0)
        .collect()
}

fn bench(c: &mut Criterion) {
    let lat = lattice();
    let k = &lat.matrix;
    let n = k.nrows;
    let b = rhs(n);
    let mut g = c.benchmark_group("updown");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    g.bench_function("new (AMD + symbolic + numeric)", |bch| {
        bch.iter(|| black_box(UpdatableCholesky::new(k).unwrap()))
    });
    let mut chol = UpdatableCholesky::new(k).unwrap();
    g.bench_function("refactor (numeric only)", |bch| {
        bch.iter(|| chol.refactor(k).unwrap())
    });
    let mut x = b.clone();
    let faer_chol = FaerCholesky::new(k).unwrap();
    g.bench_function("solve (faer)", |bch| {
        bch.iter(|| {
            x.copy_from_slice(&b);
            faer_chol.solve_in_place(&mut x).unwrap();
        })
    });
    g.bench_function("solve (own)", |bch| {
        bch.iter(|| {
            x.copy_from_slice(&b);
            chol.solve_in_place(&mut x).unwrap();
        })
    });
    let list = springs(&lat, 997);
    // One spring's dofs at a time, cycling through the list: the forward reach depends on
    // where the spring sits in the tree.
    let values: Vec<f64> = (0..6).map(|i| 1.0 + i as f64).collect();
    let mut next = 0;
    g.bench_function("solve_sparse (6 dofs of one spring)", |bch| {
        bch.iter(|| {
            let e = &lat.elements[list[next % list.len()]];
            next += 1;
            chol.solve_sparse(&e.dofs, &values, &mut x).unwrap();
        })
    });
    let mut next = 0;
    g.bench_function("update (one spring removal, rank 3)", |bch| {
        bch.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let e = &lat.elements[list[next % list.len()]];
                next += 1;
                let removal = synthetic::removal(e);
                let t0 = Instant::now();
                chol.update(&removal).unwrap();
                total += t0.elapsed();
                // Put the spring back (untimed) so the matrix stays K⁰.
                chol.update(e).unwrap();
            }
            total
        })
    });
    g.finish();
}

/// Rounds of the interleaved faer / own / sparse solve timings of the summary.
const SOLVE_ROUNDS: usize = 30;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t0 = Instant::now();
    let r = f();
    (r, t0.elapsed().as_secs_f64())
}

/// Seconds this thread has run on a CPU (Linux `schedstat`), or `None` elsewhere. On a
/// shared machine wall-clock times include the slices given to other processes, which
/// adds the same offset to every variant and compresses their ratios.
fn cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(s.split_whitespace().next()?.parse::<f64>().ok()? * 1e-9)
}

/// [`time`], plus the on-CPU seconds when available.
fn time_cpu<T>(f: impl FnOnce() -> T) -> (T, f64, Option<f64>) {
    let c0 = cpu_seconds();
    let (r, dt) = time(f);
    let cpu = c0.zip(cpu_seconds()).map(|(a, b)| b - a);
    (r, dt, cpu)
}

/// Per-step costs of a removal sequence, and the drift after 100 successive removals.
fn summary(lat: &Network2d) {
    let mut k: CsrMatrix = lat.matrix.clone();
    let n = k.nrows;
    let b = rhs(n);
    let (chol, t_new) = time(|| UpdatableCholesky::new(&k).unwrap());
    let mut chol = chol;
    let st = chol.stats().clone();
    let mut fresh = UpdatableCholesky::new(&k).unwrap();
    let faer_chol = FaerCholesky::new(&k).unwrap();
    let mut x = b.clone();
    let (mut t_ref, mut t_solve, mut t_upd) = (vec![], vec![], vec![]);
    let (mut t_faer, mut t_sparse, mut t_change) = (vec![], vec![], vec![]);
    let (mut reach_s, mut reach_e) = (vec![], vec![]);
    let (mut cols, mut entries) = (vec![], vec![]);
    for _ in 0..5 {
        t_ref.push(time(|| fresh.refactor(&k).unwrap()).1);
    }
    // Interleaved, so the three see the same machine load; the sparse solve takes the
    // dofs of a different spring each time.
    let (mut xf, mut xs) = (b.clone(), b.clone());
    let mut own_vs_faer = 0.0f64;
    let values: Vec<f64> = (0..6).map(|i| 1.0 + i as f64).collect();
    let mut cpu: [Vec<f64>; 3] = Default::default();
    for &e in &springs(lat, SOLVE_ROUNDS) {
        xf.copy_from_slice(&b);
        let ((), dt, c) = time_cpu(|| faer_chol.solve_in_place(&mut xf).unwrap());
        t_faer.push(dt);
        cpu[0].extend(c);
        x.copy_from_slice(&b);
        let ((), dt, c) = time_cpu(|| chol.solve_in_place(&mut x).unwrap());
        t_solve.push(dt);
        cpu[1].extend(c);
        let num: f64 = x.iter().zip(&xf).map(|(a, c)| (a - c).powi(2)).sum();
        let den: f64 = xf.iter().map(|c| c * c).sum();
        own_vs_faer = own_vs_faer.max((num / den).sqrt());
        let dofs = &lat.elements[e].dofs;
        let ((), dt, c) = time_cpu(|| chol.solve_sparse(dofs, &values, &mut xs).unwrap());
        t_sparse.push(dt);
        cpu[2].extend(c);
        reach_s.push(chol.stats().last_sparse_supernodes as f64);
        reach_e.push(chol.stats().last_sparse_entries as f64);
    }
    // The solution of the current system, carried through the removals below.
    let mut u = b.clone();
    chol.solve_in_place(&mut u).unwrap();
    let mut skipped = 0;
    for &e in &springs(lat, 100) {
        let removal = synthetic::removal(&lat.elements[e]);
        let (r, dt) = time(|| chol.update(&removal));
        match r {
            Ok(()) => {
                t_upd.push(dt);
                t_change.push(time(|| chol.solve_change_in_place(&removal, &mut u).unwrap()).1);
                cols.push(chol.stats().last_update_columns as f64);
                entries.push(chol.stats().last_update_entries as f64);
                synthetic::add_block(&mut k, &removal, 1.0);
            }
            Err(_) => skipped += 1,
        }
    }
    let mut xu = b.clone();
    chol.solve_in_place(&mut xu).unwrap();
    fresh.refactor(&k).unwrap();
    let mut xr = b.clone();
    fresh.solve_in_place(&mut xr).unwrap();
    let num: f64 = xu.iter().zip(&xr).map(|(a, c)| (a - c).powi(2)).sum();
    let den: f64 = xr.iter().map(|c| c * c).sum();
    let num_u: f64 = u.iter().zip(&xr).map(|(a, c)| (a - c).powi(2)).sum();
    let (m_ref, m_solve, m_upd) = (median(t_ref), median(t_solve), median(t_upd.clone()));
    let (m_faer, m_sparse, m_change) = (median(t_faer), median(t_sparse), median(t_change));
    println!(
        "updown summary: n = {n}, nnz(K) = {}, nnz(L) = {}, supernodes = {}",
        k.values.len(),
        st.nnz_l,
        st.supernodes
    );
    println!("  new {t_new:.3} s | refactor (numeric) median {m_ref:.4} s");
    println!(
        "  solve medians ({SOLVE_ROUNDS} rounds, interleaved): faer {m_faer:.4} s | own {m_solve:.4} s (faer/own {:.2}x, max relative difference {own_vs_faer:.1e})",
        m_faer / m_solve
    );
    println!(
        "  solve_sparse (6 dofs of one spring, same rounds) median {m_sparse:.4} s = {:.2} own solve; forward reach median {} supernodes / {} entries of L ({:.1} % of nnz(L))",
        m_sparse / m_solve,
        median(reach_s),
        median(reach_e.clone()),
        100.0 * median(reach_e) / st.nnz_l as f64
    );
    if cpu.iter().all(|c| c.len() == SOLVE_ROUNDS) {
        let [cf, co, cs] = cpu.map(median);
        println!(
            "  on-CPU medians of the same rounds: faer {cf:.4} s | own {co:.4} s | sparse {cs:.4} s (faer/own {:.2}x, sparse/own {:.2})",
            cf / co,
            cs / co
        );
    }
    println!(
        "  update median {m_upd:.5} s (min {:.5}, max {:.5}) over {} successive removals ({skipped} refused), median columns / entries of L rewritten {} / {}",
        t_upd.iter().cloned().fold(f64::INFINITY, f64::min),
        t_upd.iter().cloned().fold(0.0, f64::max),
        t_upd.len(),
        median(cols),
        median(entries)
    );
    println!(
        "  per step: update+solve {:.4} s vs refactor+solve {:.4} s -> ratio {:.2} (speed-up {:.1}x)",
        m_upd + m_solve,
        m_ref + m_solve,
        (m_upd + m_solve) / (m_ref + m_solve),
        (m_ref + m_solve) / (m_upd + m_solve)
    );
    println!(
        "  per step with the correction u -= K_new^-1 (dK u): update+solve_change {:.4} s (solve_change median {m_change:.4} s) -> {:.1}x faster than refactor+solve",
        m_upd + m_change,
        (m_ref + m_solve) / (m_upd + m_change)
    );
    println!(
        "  after 100 successive removals: |x_updated - x_refactored| / |x_refactored| = {:.2e}, corrected u: {:.2e}",
        (num / den).sqrt(),
        (num_u / den).sqrt()
    );
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    summary(&lattice());
}
