//! `dd-check`: the decomposed solver across MPI ranks, checked against a direct solve.
//!
//! Every rank builds the same seeded spring network ([`synthetic::spring_network_2d`])
//! and its METIS decomposition, keeps only the rows of its own parts (and uses only the
//! elements of its parts, for Neumann–Neumann), and solves a
//! sequence of systems, one element removed before each. Rank 0 compares every solution
//! with a direct solve of the assembled matrix and prints one JSON line per system
//! (iterations, relative residual, relative difference, a hash of the solution's bits),
//! then one with every rank's sizes and traffic. It exits non-zero when a solution is
//! off by more than `--max-diff`; any error ends every rank (`MPI_Abort`).
//!
//! ```text
//! mpirun --mca btl self,vader --mca oob_tcp_if_include lo -np 2 dd-check --nx 40 --ny 30
//! ```

use std::process::ExitCode;

use clap::Parser;
use crack_driver::mpi_exchange::MpiExchange;
use krylov_recycle::cholesky_updown::{CsrMatrix, UpdatableCholesky, synthetic};
use krylov_recycle::dd::{DdSolver, DdVectors, Decomposition, Exchange};
use krylov_recycle::{Params, Strategy};
use mpi::traits::Communicator;

/// Checks the decomposed solver across MPI ranks against a direct solve.
#[derive(Debug, Parser)]
#[command(name = "dd-check")]
struct Cli {
    /// Nodes of the network along x.
    #[arg(long, default_value_t = 40)]
    nx: usize,
    /// Nodes along y.
    #[arg(long, default_value_t = 30)]
    ny: usize,
    /// Seed of the network.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Parts of the decomposition [default: the number of ranks].
    #[arg(long)]
    parts: Option<usize>,
    /// Systems solved (one element removed before each after the first).
    #[arg(long, default_value_t = 12)]
    systems: usize,
    /// Interface method: pcg, srks or srks-explicit.
    #[arg(long, default_value = "srks-explicit")]
    solver: String,
    /// Threads per rank.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Make this rank fail before system 2 (checks that one failed rank ends them all).
    #[arg(long, value_name = "RANK")]
    fail_on_rank: Option<usize>,
    /// Largest accepted relative difference from the direct solution.
    #[arg(long, default_value_t = 1e-7)]
    max_diff: f64,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let Some(universe) = mpi::initialize() else {
        eprintln!("dd-check: MPI could not be initialised");
        return ExitCode::FAILURE;
    };
    let exchange = MpiExchange::new(universe.world());
    match run(&cli, exchange) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err((exchange, msg)) => exchange.abort(&format!("dd-check: {msg}"), 2),
    }
}

type Failure = (MpiExchange, String);

/// The rows of `k` of the parts held by `rank`; the others empty.
fn own_rows(k: &CsrMatrix, d: &Decomposition, rank: usize, ranks: usize) -> CsrMatrix {
    let mine = |dof: usize| d.rank_of_part(d.part[dof] as usize, ranks) == rank;
    let mut row_ptr = vec![0];
    let (mut col_idx, mut values) = (Vec::new(), Vec::new());
    for i in 0..k.nrows {
        if mine(i) {
            let (c, v) = k.row(i);
            col_idx.extend_from_slice(c);
            values.extend_from_slice(v);
        }
        row_ptr.push(col_idx.len());
    }
    CsrMatrix {
        nrows: k.nrows,
        ncols: k.ncols,
        row_ptr,
        col_idx,
        values,
    }
}

fn run(cli: &Cli, exchange: MpiExchange) -> Result<bool, Failure> {
    let (rank, ranks) = (exchange.rank(), exchange.ranks());
    let strategy = match Strategy::from_name(&cli.solver) {
        Some(s) => s,
        None => return Err((exchange, format!("unknown solver `{}`", cli.solver))),
    };
    let net = synthetic::spring_network_2d(cli.nx, cli.ny, cli.seed);
    let mut k = net.matrix.clone();
    let n = k.nrows;
    let parts = cli.parts.unwrap_or(ranks);
    let d = match Decomposition::metis(&k, parts) {
        Ok(d) => d,
        Err(e) => return Err((exchange, e.to_string())),
    };
    let rows = own_rows(&k, &d, rank, ranks);
    let params = Params {
        strategy,
        tol: 1e-10,
        threads: cli.threads,
        ..Params::default()
    };
    // The solver owns the exchange; a second one on a duplicate communicator carries
    // the checks' gathers and the abort.
    let check = MpiExchange::new(mpi::topology::SimpleCommunicator::world().duplicate());
    let mut dd = match DdSolver::new(&rows, d, Some(&net.elements), Box::new(exchange), params) {
        Ok(dd) => dd,
        Err(e) => return Err((check, e.to_string())),
    };
    drop(rows);
    let f: Vec<f64> = (0..n).map(|i| ((i * 7) % 11) as f64 - 4.0).collect();
    let fv = dd.split(&f);
    let mut uv = dd.zeros();
    let mut ok = true;
    for s in 0..cli.systems {
        if s == 2 && cli.fail_on_rank == Some(rank) {
            return Err((
                check,
                format!("system {s}: failing on purpose (--fail-on-rank)"),
            ));
        }
        if s > 0 {
            let e = (s * 7919) % net.elements.len();
            let removal = synthetic::removal(&net.elements[e]);
            synthetic::add_block(&mut k, &removal, 1.0);
            if let Err(err) = dd.apply_change(&removal) {
                return Err((check, format!("system {s}: {err}")));
            }
        }
        let info = match dd.solve(&fv, &mut uv) {
            Ok(info) => info,
            Err(err) => return Err((check, format!("system {s}: {err}"))),
        };
        let u = whole_solution(&dd, &uv, &check);
        if rank == 0 {
            let mut exact = f.clone();
            let solved = UpdatableCholesky::new(&k).and_then(|mut c| c.solve_in_place(&mut exact));
            if let Err(err) = solved {
                return Err((check, format!("direct solve of system {s}: {err}")));
            }
            let scale = exact.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let diff = u
                .iter()
                .zip(&exact)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
                / scale;
            let hash = u.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, x| {
                (h ^ x.to_bits()).wrapping_mul(0x0100_0000_01b3)
            });
            ok &= diff <= cli.max_diff && info.rel_residual <= 1.01 * 1e-10;
            println!(
                "{}",
                serde_json::json!({
                    "system": s,
                    "iterations": info.iterations,
                    "rel_residual": info.rel_residual,
                    "diff": diff,
                    "hash": format!("{hash:016x}"),
                })
            );
        }
    }
    report(&dd, &check, parts, ok);
    Ok(ok)
}

/// The whole solution on every rank: interiors from their holders, the interface (held
/// by all) from rank 0.
fn whole_solution(dd: &DdSolver, uv: &DdVectors, check: &MpiExchange) -> Vec<f64> {
    let d = dd.decomposition();
    let mut u = vec![0.0; d.n()];
    for (p, ui) in dd.local_parts().iter().zip(&uv.interiors) {
        for (&dof, &x) in d.interiors[*p as usize].iter().zip(ui) {
            u[dof as usize] = x;
        }
    }
    if check.rank() == 0 {
        for (&dof, &x) in d.interface.iter().zip(&uv.interface) {
            u[dof as usize] = x;
        }
    }
    check.sum(&mut u);
    u
}

/// Rank 0 prints every rank's sizes and traffic.
fn report(dd: &DdSolver, check: &MpiExchange, parts: usize, ok: bool) {
    let (rank, ranks) = (check.rank(), check.ranks());
    let st = dd.stats();
    let mut per_rank = vec![0.0; 4 * ranks];
    let interior: usize = st.interior_dofs.iter().sum();
    let entries: usize = st.factor_entries.iter().sum();
    let values = [
        interior as f64,
        entries as f64,
        st.traffic.messages as f64,
        st.traffic.bytes as f64,
    ];
    for (j, v) in values.into_iter().enumerate() {
        per_rank[j * ranks + rank] = v;
    }
    check.sum(&mut per_rank);
    if rank == 0 {
        let col = |j: usize| per_rank[j * ranks..(j + 1) * ranks].to_vec();
        println!(
            "{}",
            serde_json::json!({
                "ranks": ranks,
                "parts": parts,
                "interface": st.interface,
                "applications": st.applications,
                "interior_dofs": col(0),
                "factor_entries": col(1),
                "messages": col(2),
                "bytes": col(3),
                "ok": ok,
            })
        );
    }
}
