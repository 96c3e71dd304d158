//! How the ranks of a decomposed solve combine their contributions: the only
//! communication the [`DdSolver`](super::DdSolver) needs.
//!
//! Every interface vector is held whole by every rank (the interface is small beside
//! the subdomains), so one operator application ends with one elementwise sum over the
//! ranks. Sums are formed in rank order on every rank, so every rank holds bitwise the
//! same vector and a run is bitwise reproducible for a given rank count, whatever
//! reduction algorithm the transport uses. An MPI transport lives in the driver
//! (`crack-driver`, feature `mpi`); [`SingleProcess`] serves one process holding every
//! part.

/// The collective operations of a decomposed solve. Every rank calls each of them in the
/// same order with vectors of the same length.
pub trait Exchange {
    /// This rank, `0..ranks()`.
    fn rank(&self) -> usize;
    /// Number of ranks.
    fn ranks(&self) -> usize;
    /// `v ← Σ_ranks v`, summed in rank order, the result on every rank.
    fn sum(&self, v: &mut [f64]);
    /// `v ← v` of rank `root`, on every rank.
    fn broadcast(&self, root: usize, v: &mut [f64]);
    /// Messages and bytes this rank has sent so far.
    fn traffic(&self) -> Traffic {
        Traffic::default()
    }
}

/// Counters of an [`Exchange`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Traffic {
    /// Messages sent.
    pub messages: u64,
    /// Bytes sent.
    pub bytes: u64,
}

/// One process holding every part: nothing to exchange.
#[derive(Debug, Clone, Copy, Default)]
pub struct SingleProcess;

impl Exchange for SingleProcess {
    fn rank(&self) -> usize {
        0
    }
    fn ranks(&self) -> usize {
        1
    }
    fn sum(&self, _v: &mut [f64]) {}
    fn broadcast(&self, _root: usize, _v: &mut [f64]) {}
}

/// A shared exchange: the solver and its caller (a driver that also sums or broadcasts
/// its own values between the solves) use one transport.
impl<E: Exchange + ?Sized> Exchange for std::rc::Rc<E> {
    fn rank(&self) -> usize {
        (**self).rank()
    }
    fn ranks(&self) -> usize {
        (**self).ranks()
    }
    fn sum(&self, v: &mut [f64]) {
        (**self).sum(v);
    }
    fn broadcast(&self, root: usize, v: &mut [f64]) {
        (**self).broadcast(root, v);
    }
    fn traffic(&self) -> Traffic {
        (**self).traffic()
    }
}
