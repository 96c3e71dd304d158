//! The extension module `krylov_recycle._native`: [`krylov_recycle::SequenceSolver`] for
//! Python. `krylov_recycle/__init__.py` wraps it, turning any `scipy.sparse` matrix into
//! the CSR arrays read here and the right-hand side into a contiguous `float64` array.
//!
//! The matrix is copied once into the library's [`CsrMatrix`] (it owns its arrays and
//! stores `u32` column indices); a change `dK` is added to that copy in place. The
//! right-hand side is borrowed from numpy without a copy, and the solution is a vector
//! handed to numpy without a copy. Solves run with the interpreter detached (the GIL
//! released).
//!
//! Errors: invalid input (shape, CSR structure, NaN or infinity, asymmetry, parameters,
//! unknown strategy) is a `ValueError`; a numerical failure of the solve (the matrix is
//! not SPD, no convergence, not enough memory) is a `krylov_recycle.SolverError`, a
//! subclass of `RuntimeError`. Both carry the library's message.

mod convert;

use std::sync::{Mutex, PoisonError};
use std::time::Instant;

use convert::{Indices, change_blocks, csr_from_arrays};
use krylov_recycle::{CsrMatrix, Params, SolveError, Strategy, SymBlock};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

create_exception!(
    krylov_recycle,
    SolverError,
    PyRuntimeError,
    "A solve failed numerically: the matrix is not SPD (breakdown, failed factorisation), \
     no convergence within max_iter, or not enough memory. The message is the library's."
);

/// The Python exception for a library error: `ValueError` for invalid input,
/// [`SolverError`] for a numerical failure.
fn to_py(e: &SolveError) -> PyErr {
    match e {
        SolveError::DimensionMismatch { .. }
        | SolveError::NonFinite { .. }
        | SolveError::InvalidMatrix(_)
        | SolveError::InvalidParameter(_) => PyValueError::new_err(e.to_string()),
        _ => SolverError::new_err(e.to_string()),
    }
}

/// What one solve did (`krylov_recycle.SolveInfo`).
#[pyclass(module = "krylov_recycle", frozen, get_all)]
#[derive(Debug)]
struct SolveInfo {
    /// Conjugate-gradient iterations (0 for the direct strategies).
    iterations: usize,
    /// True relative residual `‖f − K u‖ / ‖f‖` of the returned solution.
    residual: f64,
    /// `|g_i|` per iteration, from `|g_0|`.
    residuals: Vec<f64>,
    /// Size of the recycled space in use: Ritz vectors kept (SRKS strategies), directions
    /// (GIRKS), 0 otherwise.
    ritz_vectors: usize,
    /// The strategy that ran (what `auto` chose, for `auto`).
    strategy: String,
    /// Seconds: `precond` (preconditioner or factor), `setup` (projectors, factor
    /// updates), `solve` (iterations or triangular solves), `total` (the whole call).
    times: std::collections::BTreeMap<&'static str, f64>,
}

#[pymethods]
impl SolveInfo {
    fn __repr__(&self) -> String {
        format!(
            "SolveInfo(strategy='{}', iterations={}, residual={:e}, ritz_vectors={}, total={:.3e} s)",
            self.strategy, self.iterations, self.residual, self.ritz_vectors, self.times["total"]
        )
    }
}

/// The state kept between the systems of a sequence: the current matrix, the change
/// added since the last solve and the library's solver.
#[pyclass(module = "krylov_recycle._native", name = "Solver")]
struct Solver {
    /// In a mutex only because a Python class must be `Sync`, which the solver's boxed
    /// strategy state is not; the methods take `&mut self` and never lock it.
    solver: Mutex<krylov_recycle::SequenceSolver>,
    k: CsrMatrix,
    /// The blocks added since the last solve; `None` when the matrix was replaced
    /// (`set_matrix`, or a failed solve): the next solve then recomputes what it recycles
    /// from `K`.
    change: Option<Vec<SymBlock>>,
}

impl Solver {
    fn solver(&mut self) -> &mut krylov_recycle::SequenceSolver {
        self.solver
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner)
    }
}

/// The parameters of a new solver, checked.
fn params(strategy: &str, xi: f64, delta: f64, tol: f64, max_iter: usize) -> PyResult<Params> {
    let strategy = Strategy::from_name(strategy).ok_or_else(|| {
        let names: Vec<&str> = Strategy::ALL.iter().map(|s| s.name()).collect();
        PyValueError::new_err(format!(
            "unknown strategy '{strategy}': expected one of {}",
            names.join(", ")
        ))
    })?;
    let p = Params {
        strategy,
        xi,
        delta,
        tol,
        max_iter,
        ..Params::default()
    };
    p.validate()
        .map_err(|e| PyValueError::new_err(format!("invalid parameter: {e}")))?;
    Ok(p)
}

#[pymethods]
impl Solver {
    #[new]
    #[pyo3(signature = (shape, indptr, indices, data, strategy, xi, delta, tol, max_iter))]
    fn new(
        shape: (usize, usize),
        indptr: Indices<'_>,
        indices: Indices<'_>,
        data: PyReadonlyArray1<'_, f64>,
        strategy: &str,
        xi: f64,
        delta: f64,
        tol: f64,
        max_iter: usize,
    ) -> PyResult<Self> {
        let p = params(strategy, xi, delta, tol, max_iter)?;
        let k = csr_from_arrays("K", shape, &indptr, &indices, &data)?;
        let solver = krylov_recycle::SequenceSolver::new(p)
            .map_err(|e| PyValueError::new_err(format!("invalid parameter: {e}")))?;
        Ok(Self {
            solver: Mutex::new(solver),
            k,
            change: Some(Vec::new()),
        })
    }

    /// Number of unknowns.
    #[getter]
    fn n(&self) -> usize {
        self.k.nrows
    }

    /// The strategy asked for.
    #[getter]
    fn strategy(&mut self) -> &'static str {
        self.solver().params().strategy.name()
    }

    /// Systems solved successfully since the start of the sequence.
    #[getter]
    fn systems_solved(&mut self) -> usize {
        self.solver().systems_solved()
    }

    /// Adds the symmetric change `dK` (CSR arrays) to the current matrix. Nothing is
    /// changed when it is rejected.
    fn update(
        &mut self,
        shape: (usize, usize),
        indptr: Indices<'_>,
        indices: Indices<'_>,
        data: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<()> {
        let dk = csr_from_arrays("dK", shape, &indptr, &indices, &data)?;
        let blocks = change_blocks(&self.k, &dk)?;
        for b in &blocks {
            self.k
                .add_sym_block(b)
                .map_err(|e| PyValueError::new_err(format!("dK: {e}")))?;
        }
        if let Some(c) = self.change.as_mut() {
            c.extend(blocks);
        }
        Ok(())
    }

    /// Replaces the current matrix; the next solve recomputes what it recycles from it.
    fn set_matrix(
        &mut self,
        shape: (usize, usize),
        indptr: Indices<'_>,
        indices: Indices<'_>,
        data: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<()> {
        self.k = csr_from_arrays("K", shape, &indptr, &indices, &data)?;
        self.change = None;
        Ok(())
    }

    /// Solves `K u = f` with the current matrix; returns `(u, info)`.
    fn solve<'py>(
        &mut self,
        py: Python<'py>,
        f: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, SolveInfo)> {
        let f = f
            .as_slice()
            .map_err(|e| PyValueError::new_err(format!("f: {e}")))?;
        let mut u = vec![0.0; self.k.nrows];
        let change = self.change.take();
        let solver = self
            .solver
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner);
        let k = &self.k;
        let t = Instant::now();
        let res = py.detach(|| solver.solve(k, f, change.as_deref(), &mut u));
        let total = t.elapsed().as_secs_f64();
        // After a failure the state may or may not hold the change: recompute next time.
        self.change = res.is_ok().then(Vec::new);
        let info = res.map_err(|e| to_py(&e))?;
        let info = SolveInfo {
            iterations: info.iterations,
            residual: info.rel_residual,
            ritz_vectors: info.recycled,
            strategy: info.strategy.map_or("", Strategy::name).to_string(),
            times: [
                ("precond", info.precond_s),
                ("setup", info.setup_s),
                ("solve", info.iter_s),
                ("total", total),
            ]
            .into(),
            residuals: info.residuals,
        };
        Ok((PyArray1::from_vec(py, u), info))
    }
}

/// The names of the strategies, as `strategy=` takes them.
#[pyfunction]
fn strategies() -> Vec<&'static str> {
    Strategy::ALL.iter().map(|s| s.name()).collect()
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Solver>()?;
    m.add_class::<SolveInfo>()?;
    m.add_function(wrap_pyfunction!(strategies, m)?)?;
    m.add("SolverError", m.py().get_type::<SolverError>())?;
    Ok(())
}
