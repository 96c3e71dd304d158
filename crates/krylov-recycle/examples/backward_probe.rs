//! Probe: supernode statistics and backward-solve timing on a dumped K.
use cholesky_updown::{FillOrdering, UpdatableCholesky, UpdownParams};
use std::time::Instant;

fn main() {
    let path = std::env::args().nth(1).expect("K_0000.mtx");
    let k = krylov_recycle::mtx::read_symmetric(&path).unwrap();
    let n = k.nrows;
    for threads in [1usize, 2] {
        let exec = krylov_recycle::kernels::Exec::new(threads);
        let x = vec![1.0; n];
        let mut y = vec![0.0; n];
        let (mut ts, mut tm) = (Vec::new(), Vec::new());
        for _ in 0..21 {
            let t = Instant::now();
            std::hint::black_box(exec.scan_rows(&k));
            ts.push(t.elapsed().as_secs_f64());
            let t = Instant::now();
            exec.spmv(&k, &x, &mut y);
            tm.push(t.elapsed().as_secs_f64());
        }
        ts.sort_by(f64::total_cmp);
        tm.sort_by(f64::total_cmp);
        let mb = (k.values.len() * 12 + n * 8) as f64 * 1e-6;
        println!(
            "threads {threads}: scan {:.2} ms, spmv {:.2} ms ({mb:.0} MB of K)",
            ts[10] * 1e3,
            tm[10] * 1e3
        );
    }
    for threads in [1usize, 2] {
        let t = Instant::now();
        let mut c = UpdatableCholesky::with_params(
            &k,
            UpdownParams {
                threads,
                ordering: FillOrdering::NestedDissection,
                ..UpdownParams::default()
            },
        )
        .unwrap();
        let tf = t.elapsed().as_secs_f64();
        let st = c.stats().clone();
        println!(
            "threads {threads}: n {n} nnz_l {} supernodes {} factor {tf:.2}s",
            st.nnz_l, st.supernodes
        );
        let mut x = vec![0.0; n];
        let mut ts = Vec::new();
        let mut tb = Vec::new();
        for r in 0..15 {
            let mut b: Vec<f64> = (0..n)
                .map(|i| ((i * 37 % 101) as f64 - 50.0) / 50.0)
                .collect();
            let t = Instant::now();
            c.solve_in_place(&mut b).unwrap();
            ts.push(t.elapsed().as_secs_f64());
            let d = [(r * 7919 % n) as u32];
            let t = Instant::now();
            c.solve_sparse(&d, &[1.0], &mut x).unwrap();
            tb.push(t.elapsed().as_secs_f64());
        }
        ts.sort_by(f64::total_cmp);
        tb.sort_by(f64::total_cmp);
        println!(
            "  solve median {:.2} ms  sparse(≈backward) median {:.2} ms  (L {:.0} MB)",
            ts[7] * 1e3,
            tb[7] * 1e3,
            st.nnz_l as f64 * 8e-6
        );
        if threads == 1 {
            let shapes = c.supernode_shapes();
            let mut bins = [(0usize, 0usize, 0usize); 8];
            for &(w, p) in &shapes {
                let b = match w {
                    1..=3 => 0,
                    4..=6 => 1,
                    7..=12 => 2,
                    13..=31 => 3,
                    32..=63 => 4,
                    64..=127 => 5,
                    _ => 6,
                };
                bins[b].0 += 1;
                bins[b].1 += w * (w + 1) / 2 + w * p;
                bins[b].2 += p;
            }
            for (name, (cnt, e, p)) in
                ["1-3", "4-6", "7-12", "13-31", "32-63", "64-127", "128+", ""]
                    .iter()
                    .zip(bins)
            {
                if cnt > 0 {
                    println!(
                        "  width {name:>6}: {cnt:>7} supernodes, {:>5.1}% of entries, mean pattern {:.1}",
                        100.0 * e as f64 / st.nnz_l as f64,
                        p as f64 / cnt as f64
                    );
                }
            }
        }
    }
}
