//! Error types: numerical failures of a solve ([`SolveError`]), invalid matrix data
//! ([`MatrixError`]) and solver parameters outside their range ([`ParamError`]).
//!
//! Contract violations that are the caller's bug (a right-hand side of the wrong length)
//! are still reported as [`SolveError::DimensionMismatch`] rather than a panic, because the
//! sequence solver is driven by long simulations that should be able to log and stop.

/// Why a solve failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SolveError {
    /// A vector or matrix has the wrong size.
    #[error("dimension mismatch: {what} has {got}, expected {expected}")]
    DimensionMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// NaN or infinity in the input (`what` is `"f"`, `"u"` or `"K"`; `index` is the
    /// position in the vector or in `K.values`).
    #[error("non-finite value in {what} at index {index}")]
    NonFinite { what: &'static str, index: usize },
    /// `(ω, Kω) ≤ 0` in a conjugate-gradient iteration: the operator (or the
    /// preconditioned operator) is not SPD.
    #[error(
        "breakdown at iteration {iteration}: curvature {curvature:e} <= 0, the operator is not SPD"
    )]
    Breakdown { iteration: usize, curvature: f64 },
    /// A Cholesky factorisation (direct solver, or the incomplete factor after all its
    /// diagonal shifts) met a non-positive pivot.
    #[error("sparse factorisation failed: {0}")]
    Factorization(String),
    #[error("matrix is not positive definite (pivot {pivot} failed)")]
    NotPositiveDefinite { pivot: usize },
    /// `K` breaks an invariant of [`CsrMatrix`](crate::CsrMatrix) (see
    /// [`CsrMatrix::validate`](crate::CsrMatrix::validate)).
    #[error("invalid matrix K: {0}")]
    InvalidMatrix(MatrixError),
    /// Memory for a factor could not be allocated: `bytes` were asked for `what`.
    #[error("cannot allocate {bytes} bytes ({:.2} GiB) for {what}", *bytes as f64 / (1u64 << 30) as f64)]
    OutOfMemory { bytes: u64, what: &'static str },
    /// The address-space limit (`RLIMIT_AS`) leaves less room than the dense kernels
    /// reserve on their first use (a workspace per thread, [`crate::auto::dense_kernel_workspace`]);
    /// the process would abort in the allocator instead.
    #[error(
        "the address-space limit (RLIMIT_AS) leaves {room} bytes ({:.2} GiB), and the dense \
         kernels reserve {needed} bytes ({:.2} GiB) for {threads} thread(s): raise the limit \
         (`prlimit --as`, `ulimit -v`) or use fewer threads",
        *room as f64 / (1u64 << 30) as f64,
        *needed as f64 / (1u64 << 30) as f64
    )]
    AddressSpace {
        room: u64,
        needed: u64,
        threads: usize,
    },
    /// A parameter of the solve is out of range (see [`ParamError`]).
    #[error("invalid parameter: {0}")]
    InvalidParameter(#[from] ParamError),
    /// `max_iter` was reached. `solution` is the last iterate, `rel_residual` its true
    /// `‖f − K u‖ / ‖f‖`.
    #[error("no convergence after {iterations} iterations (relative residual {rel_residual:e})")]
    NoConvergence {
        iterations: usize,
        rel_residual: f64,
        solution: Vec<f64>,
    },
}

pub use cholesky_updown::MatrixError;

/// A solver parameter outside its range ([`Params::validate`](crate::Params::validate),
/// [`IcParams::validate`](crate::IcParams::validate)). `name` is the field's path in
/// [`Params`](crate::Params) (`"tol"`, `"adaptive.grow"`, ...), `expected` the allowed
/// range written with that name, e.g. `tol = 2 is out of range: expected 0 < tol < 1`.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ParamError {
    /// A real parameter that is NaN, infinite where a finite value is needed, or outside
    /// its interval.
    #[error("{name} = {} is out of range: expected {expected}", show(*value))]
    Real {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// A count (iterations, threads, systems, ...) outside its range.
    #[error("{name} = {value} is out of range: expected {expected}")]
    Count {
        name: &'static str,
        value: u64,
        expected: &'static str,
    },
}

/// `x` in positional notation where it is short (`2`, `-1`, `NaN`, `0.001`), otherwise
/// in scientific notation (`1e-7`, `1e300`).
fn show(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || !a.is_finite() || (1e-4..1e16).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

impl ParamError {
    /// The parameter's name, as in the message.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Real { name, .. } | Self::Count { name, .. } => name,
        }
    }
}
