//! Per-iteration kernels of the sequence solvers: SpMV, the IC(ξ) forward + backward
//! solve, and the SRKS projector `z ← z − C (CᵀKC)⁻¹ (CᵀK z)` (two dense `r × n`
//! products, `r` = 14 and 38, also timed apart), at 1 and 2 threads where the kernel is
//! parallel.
//!
//! Two sizes of a synthetic 2D triangular lattice of 3-dof nodes, each node coupled to
//! its 6 neighbours by a 3×3 block and made SPD by diagonal dominance (about 21 nonzeros
//! per row, as in the beam lattice of the paper):
//!
//! * `PA`: 283 × 283 nodes, 240 267 rows (the paper's problem A); its working sets
//!   (60–150 MB) fit in this host's 300 MiB L3 when the neighbours leave room, so its
//!   figures mix cache and DRAM. Criterion times this size.
//! * `DRAM`: 1000 × 1000 nodes, 3 million rows, working sets of 0.8–2 GB: every
//!   repetition streams from memory. The bandwidth targets are judged at this size.
//!
//! The table printed at the end counts the bytes each kernel must move at least:
//!
//! * SpMV: 12 B per nonzero (value + `u32` column), 8 B per row of `row_ptr`, `x` read
//!   once (8 B/row, a lower bound) and `y` written (8 B/row);
//! * IC solve: the off-diagonal of L (value + index) read twice (forward and back), its
//!   column pointers and diagonal twice (16 B/row per pass), `x` read and written in each
//!   pass (16 B/row per pass);
//! * projector: `CᵀK` and `C` (`2·r·n·8` B) plus `z` read twice and written once;
//!
//! and divides by STREAM's triad measured in the same process, alternated with the
//! kernel repetition by repetition (the host is shared and its bandwidth drifts by tens
//! of per cent within minutes), and also by the 14.8 / 28.6 GB/s quoted for the machine.
//! Run with `cargo bench -p krylov-recycle --bench kernels` (`-- none` skips criterion
//! and prints the table only).

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput};
use krylov_recycle::{CsrMatrix, Exec, IcParams, IncompleteCholesky};
use rayon::prelude::*;

/// Lattice side of the PA-sized matrix (240 267 rows): its working sets (60–150 MB) fit
/// in this host's 300 MiB L3 when the neighbours leave room, so its figures mix cache and
/// DRAM.
const SIDE_PA: usize = 283;
/// Lattice side of the matrix whose working sets (0.8–2.2 GB) are well beyond the L3, so
/// every repetition streams from DRAM: the size the bandwidth targets are judged at.
const SIDE_DRAM: usize = 1000;
const THREADS: [usize; 2] = [1, 2];

/// Deterministic value in [0, 1) for a key (SplitMix64 finaliser): the matrix does not
/// depend on any RNG crate version.
fn hash01(mut z: u64) -> f64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// The lattice matrix described in the module doc, full storage, sorted columns.
fn lattice_matrix(side: usize) -> CsrMatrix {
    let nodes = side * side;
    let n = 3 * nodes;
    let neighbours = |a: usize| -> Vec<usize> {
        let (x, y) = ((a % side) as isize, (a / side) as isize);
        let mut v: Vec<usize> = [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1), (1, -1), (-1, 1)]
            .iter()
            .map(|&(dx, dy)| (x + dx, y + dy))
            .filter(|&(x, y)| x >= 0 && y >= 0 && x < side as isize && y < side as isize)
            .map(|(x, y)| y as usize * side + x as usize)
            .collect();
        v.sort_unstable();
        v
    };
    // Coupling K[3a+p, 3b+q] for a != b: symmetric by construction (keyed on the
    // unordered node pair and the matching dof pair), negative like a stiffness.
    let coupling = |a: usize, p: usize, b: usize, q: usize| -> f64 {
        let (lo, plo, hi, qhi) = if a < b { (a, p, b, q) } else { (b, q, a, p) };
        -(0.2 + hash01(((lo * nodes + hi) * 9 + plo * 3 + qhi) as u64))
    };
    let inner = |a: usize, p: usize, q: usize| -> f64 {
        let (p, q) = (p.min(q), p.max(q));
        0.1 * hash01((u64::MAX / 3).wrapping_add((a * 9 + p * 3 + q) as u64))
    };
    let mut row_ptr = Vec::with_capacity(n + 1);
    let mut col_idx = Vec::with_capacity(21 * n);
    let mut values = Vec::with_capacity(21 * n);
    row_ptr.push(0);
    for a in 0..nodes {
        let nb = neighbours(a);
        for p in 0..3 {
            let start = values.len();
            let mut diag_pos = 0;
            let mut off_sum = 0.0;
            for &b in &nb {
                for q in 0..3 {
                    col_idx.push((3 * b + q) as u32);
                    let v = if b != a {
                        coupling(a, p, b, q)
                    } else if p != q {
                        inner(a, p, q)
                    } else {
                        diag_pos = values.len();
                        0.0
                    };
                    off_sum += v.abs();
                    values.push(v);
                }
            }
            // Strict diagonal dominance with a margin: SPD, condition ~ 1e1.
            values[diag_pos] = off_sum + 1.0;
            debug_assert!(values.len() > start);
            row_ptr.push(values.len());
        }
    }
    CsrMatrix {
        nrows: n,
        ncols: n,
        row_ptr,
        col_idx,
        values,
    }
}

/// STREAM's triad `a = b + s·c` on `TRIAD_LEN`-element arrays (768 MiB in all, beyond the
/// host's L3), counted as STREAM counts it (24 B per element): the denominator of every
/// row of the table, measured in the same process just before the kernel.
struct Triad {
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
}

const TRIAD_LEN: usize = 1 << 25;

impl Triad {
    fn new() -> Self {
        Self {
            a: vec![0.0; TRIAD_LEN],
            b: (0..TRIAD_LEN).map(|i| hash01(i as u64)).collect(),
            c: (0..TRIAD_LEN).map(|i| hash01(i as u64 + 1)).collect(),
        }
    }

    /// One timed triad on `pool`, in GB/s.
    fn gbs(&mut self, pool: &rayon::ThreadPool) -> f64 {
        let (a, b, c) = (&mut self.a, &self.b, &self.c);
        let chunk = TRIAD_LEN / pool.current_num_threads();
        let t = Instant::now();
        pool.install(|| {
            a.par_chunks_mut(chunk)
                .zip(b.par_chunks(chunk).zip(c.par_chunks(chunk)))
                .for_each(|(a, (b, c))| {
                    for ((a, b), c) in a.iter_mut().zip(b).zip(c) {
                        *a = b + 3.0 * c;
                    }
                })
        });
        (24 * TRIAD_LEN) as f64 / t.elapsed().as_secs_f64() / 1e9
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Rows of the bandwidth table, with the triad measured just before each.
struct Table {
    triad: Triad,
    rows: Vec<Row>,
}

struct Row {
    kernel: String,
    size: &'static str,
    threads: usize,
    bytes: f64,
    gbs: f64,
    triad_gbs: f64,
    /// Median over the repetitions of kernel GB/s / triad GB/s.
    ratio: f64,
}

impl Table {
    /// Times `f` and the triad alternately, `REPS` times each after one untimed run of
    /// both, so each kernel time has a triad measured next to it; the noise of the shared
    /// host then cancels in the ratio.
    fn measure(
        &mut self,
        kernel: &str,
        size: &'static str,
        threads: usize,
        bytes: f64,
        mut f: impl FnMut(),
    ) {
        const REPS: usize = 11;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        self.triad.gbs(&pool);
        f();
        let (mut kernel_gbs, mut triad_gbs, mut ratio) = (vec![], vec![], vec![]);
        for _ in 0..REPS {
            let triad = self.triad.gbs(&pool);
            let t = Instant::now();
            f();
            let gbs = bytes / t.elapsed().as_secs_f64() / 1e9;
            kernel_gbs.push(gbs);
            triad_gbs.push(triad);
            ratio.push(gbs / triad);
        }
        self.rows.push(Row {
            kernel: kernel.to_string(),
            size,
            threads,
            bytes,
            gbs: median(kernel_gbs),
            triad_gbs: median(triad_gbs),
            ratio: median(ratio),
        });
    }

    fn print(&self) {
        println!(
            "\neffective bandwidth, medians of 11 repetitions alternated with a triad \
             (STREAM's a = b + s·c, 768 MiB)"
        );
        println!(
            "{:<16} {:<5} {:>7} {:>9} {:>8} {:>11} {:>8} {:>12}",
            "kernel",
            "size",
            "threads",
            "MB moved",
            "GB/s",
            "triad GB/s",
            "% triad",
            "% of 14.8/28.6"
        );
        for r in &self.rows {
            let stream = if r.threads == 1 { 14.8 } else { 28.6 };
            println!(
                "{:<16} {:<5} {:>7} {:>9.1} {:>8.2} {:>11.2} {:>7.0}% {:>11.0}%",
                r.kernel,
                r.size,
                r.threads,
                r.bytes / 1e6,
                r.gbs,
                r.triad_gbs,
                100.0 * r.ratio,
                100.0 * r.gbs / stream
            );
        }
    }
}

/// One problem size: its matrix, and whether criterion also times it (the DRAM size is
/// only measured for the table, criterion's repetitions at that size take minutes).
struct Size<'a> {
    name: &'static str,
    k: &'a CsrMatrix,
    criterion: Option<&'a mut Criterion>,
}

fn bench_spmv(table: &mut Table, size: &mut Size) {
    let k = size.k;
    let n = k.nrows;
    let x: Vec<f64> = (0..n).map(|i| hash01(i as u64) - 0.5).collect();
    let mut y = vec![0.0; n];
    let bytes = (k.values.len() * 12 + n * (8 + 8 + 8)) as f64;
    for t in THREADS {
        let exec = Exec::new(t);
        table.measure("SpMV", size.name, t, bytes, || exec.spmv(k, &x, &mut y));
    }
    if let Some(c) = size.criterion.as_deref_mut() {
        let mut g = c.benchmark_group("spmv");
        g.throughput(Throughput::BytesDecimal(bytes as u64));
        for t in THREADS {
            let exec = Exec::new(t);
            g.bench_function(format!("threads={t}"), |b| {
                b.iter(|| exec.spmv(black_box(k), &x, &mut y))
            });
        }
        g.finish();
    }
}

fn bench_ic(table: &mut Table, size: &mut Size) {
    let k = size.k;
    let n = k.nrows;
    let t0 = Instant::now();
    let ic = IncompleteCholesky::new(k, &IcParams::default()).expect("lattice matrix is SPD");
    eprintln!(
        "{}: IC(xi = {:e}): nnz(L) = {} ({:.2} x nnz of the lower triangle of K), factored in {:.2} s",
        size.name,
        IcParams::default().xi,
        ic.nnz(),
        ic.nnz() as f64 / ((k.values.len() + n) / 2) as f64,
        t0.elapsed().as_secs_f64()
    );
    let off = ic.nnz() - n;
    let bytes = (2 * (off * 12 + n * 16) + 2 * n * 16) as f64;
    let r: Vec<f64> = (0..n).map(|i| hash01(i as u64 + 7) - 0.5).collect();
    let mut x = r.clone();
    // The triangular solves are sequential in krylov-recycle (Params::threads does not
    // apply to them), so only one thread count is measured.
    table.measure("IC fwd+back", size.name, 1, bytes, || {
        x.copy_from_slice(&r);
        ic.solve_in_place(&mut x)
    });
    if let Some(c) = size.criterion.as_deref_mut() {
        let mut g = c.benchmark_group("ic_solve");
        g.throughput(Throughput::BytesDecimal(bytes as u64));
        g.bench_function("threads=1", |b| {
            b.iter(|| {
                x.copy_from_slice(&r);
                ic.solve_in_place(black_box(&mut x))
            })
        });
        g.finish();
    }
}

fn bench_projector(table: &mut Table, size: &mut Size) {
    let n = size.k.nrows;
    for r in [14usize, 38] {
        // Row-major r × n blocks, as srks::Projector stores C and CᵀK.
        let cmat: Vec<f64> = (0..r * n).map(|i| hash01(i as u64 + 11) - 0.5).collect();
        let ck: Vec<f64> = (0..r * n).map(|i| hash01(i as u64 + 13) - 0.5).collect();
        let cmat32: Vec<f32> = cmat.iter().map(|&v| v as f32).collect();
        let z0: Vec<f64> = (0..n).map(|i| hash01(i as u64 + 17) - 0.5).collect();
        let mut z = z0.clone();
        let mut s = vec![0.0; r];
        let bytes = (2 * r * n * 8 + 3 * n * 8) as f64;
        for t in THREADS {
            let exec = Exec::new(t);
            // Its two halves: CᵀK z (rows_dot) and z -= C s (rows_sub).
            let half = (r * n * 8 + n * 8) as f64;
            table.measure(&format!("  CtK z r={r}"), size.name, t, half, || {
                exec.rows_dot(&ck, &z, &mut s)
            });
            table.measure(
                &format!("  z-=C s r={r}"),
                size.name,
                t,
                half + (n * 8) as f64,
                || exec.rows_sub(&cmat, &s, &mut z),
            );
            // With C in f32 (ProjectorStorage::Single): half the bytes of that half.
            let quarter = (r * n * 4 + 2 * n * 8) as f64;
            table.measure(
                &format!("  z-=C s r={r} f32"),
                size.name,
                t,
                quarter,
                || exec.rows_sub(&cmat32, &s, &mut z),
            );
            z.copy_from_slice(&z0);
            let bytes32 = (r * n * 12 + 3 * n * 8) as f64;
            let name = format!("projector r={r} f32 C");
            table.measure(&name, size.name, t, bytes32, || {
                exec.rows_dot(&ck, &z, &mut s);
                for v in s.iter_mut() {
                    *v *= 1e-9;
                }
                exec.rows_sub(&cmat32, &s, &mut z);
            });
            z.copy_from_slice(&z0);
            // The r × r Cholesky solve between the two products is O(r²) and left out.
            let mut apply = |z: &mut [f64]| {
                exec.rows_dot(&ck, z, &mut s);
                // Scale so z stays bounded over many repetitions.
                for v in s.iter_mut() {
                    *v *= 1e-9;
                }
                exec.rows_sub(&cmat, &s, z);
            };
            let name = format!("projector r={r}");
            table.measure(&name, size.name, t, bytes, || apply(&mut z));
            z.copy_from_slice(&z0);
            if let Some(c) = size.criterion.as_deref_mut() {
                let mut g = c.benchmark_group("projector");
                g.throughput(Throughput::BytesDecimal(bytes as u64));
                g.bench_function(format!("r={r}/threads={t}"), |b| {
                    b.iter(|| apply(black_box(&mut z)))
                });
                g.finish();
            }
        }
    }
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .configure_from_args();
    let mut table = Table {
        triad: Triad::new(),
        rows: Vec::new(),
    };
    for (name, side) in [("PA", SIDE_PA), ("DRAM", SIDE_DRAM)] {
        let t0 = Instant::now();
        let k = lattice_matrix(side);
        eprintln!(
            "{name}: lattice matrix: {} rows, {} nonzeros ({:.1} per row), built in {:.2} s",
            k.nrows,
            k.values.len(),
            k.values.len() as f64 / k.nrows as f64,
            t0.elapsed().as_secs_f64()
        );
        let mut size = Size {
            name,
            k: &k,
            criterion: (name == "PA").then_some(&mut c),
        };
        bench_spmv(&mut table, &mut size);
        bench_ic(&mut table, &mut size);
        bench_projector(&mut table, &mut size);
    }
    c.final_summary();
    table.print();
}
