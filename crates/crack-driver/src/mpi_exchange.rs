//! The MPI transport of the decomposed solver ([`krylov_recycle::dd`]): its
//! [`Exchange`] over an MPI communicator (rsmpi over the system's OpenMPI; feature
//! `mpi`).
//!
//! A sum over the ranks is an all-gather of every rank's vector followed by a sum in rank
//! order on every rank: every rank then holds bitwise the same result, and a run is
//! bitwise reproducible for a given rank count whatever algorithm the MPI library picks
//! for its collectives (an `MPI_Allreduce` may change its summation order with the
//! message size or the process placement). The interface vectors are small beside the
//! subdomains, so the `p`-fold volume of the gather is cheap at the rank counts of one
//! machine; [`Traffic`] counts it as `p − 1` messages of the vector per sum.
//!
//! On any error the caller ends every rank with [`MpiExchange::abort`] (`MPI_Abort`),
//! so that no rank waits forever in a collective its failed peer will never join.

use std::cell::{Cell, RefCell};

use krylov_recycle::dd::{Exchange, Traffic};
use mpi::topology::{Communicator, SimpleCommunicator};
use mpi::traits::{CommunicatorCollectives, Root};

/// [`Exchange`] over an MPI communicator.
pub struct MpiExchange {
    comm: SimpleCommunicator,
    /// Gather buffer, `ranks × len` of the largest vector summed so far.
    gathered: RefCell<Vec<f64>>,
    traffic: Cell<Traffic>,
}

impl std::fmt::Debug for MpiExchange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MpiExchange")
            .field("rank", &self.comm.rank())
            .field("ranks", &self.comm.size())
            .finish_non_exhaustive()
    }
}

impl MpiExchange {
    /// The exchange over `comm` (typically the world communicator).
    pub fn new(comm: SimpleCommunicator) -> Self {
        Self {
            comm,
            gathered: RefCell::new(Vec::new()),
            traffic: Cell::new(Traffic::default()),
        }
    }

    /// Ends every rank (`MPI_Abort`) with `code`, after `message` on stderr, written in
    /// one call so that `mpirun`'s own report of the abort cannot land inside it.
    pub fn abort(&self, message: &str, code: i32) -> ! {
        use std::io::Write as _;
        let line = format!("rank {}: {message}\n", self.comm.rank());
        let _ = std::io::stderr().lock().write_all(line.as_bytes());
        self.comm.abort(code)
    }

    fn count(&self, messages: u64, bytes: u64) {
        let t = self.traffic.get();
        self.traffic.set(Traffic {
            messages: t.messages + messages,
            bytes: t.bytes + bytes,
        });
    }
}

impl Exchange for MpiExchange {
    fn rank(&self) -> usize {
        self.comm.rank() as usize
    }

    fn ranks(&self) -> usize {
        self.comm.size() as usize
    }

    fn sum(&self, v: &mut [f64]) {
        let p = self.ranks();
        if p == 1 || v.is_empty() {
            return;
        }
        let n = v.len();
        let mut all = self.gathered.borrow_mut();
        if all.len() < p * n {
            all.resize(p * n, 0.0);
        }
        let all = &mut all[..p * n];
        self.comm.all_gather_into(&*v, all);
        v.copy_from_slice(&all[..n]);
        for r in 1..p {
            for (x, y) in v.iter_mut().zip(&all[r * n..(r + 1) * n]) {
                *x += y;
            }
        }
        self.count((p - 1) as u64, ((p - 1) * n * 8) as u64);
    }

    fn broadcast(&self, root: usize, v: &mut [f64]) {
        let p = self.ranks();
        if p == 1 || v.is_empty() {
            return;
        }
        self.comm.process_at_rank(root as i32).broadcast_into(v);
        if self.rank() == root {
            self.count((p - 1) as u64, ((p - 1) * v.len() * 8) as u64);
        }
    }

    fn traffic(&self) -> Traffic {
        self.traffic.get()
    }
}
