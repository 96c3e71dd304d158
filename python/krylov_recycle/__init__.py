"""Solvers for sequences of sparse SPD systems ``K^k u^k = f^k`` with small, known changes
of ``K`` between systems: the recycling Krylov strategies of Gavoille, Delaplace & Rey
(2009) and sparse Cholesky with factor updates, from the Rust library ``krylov-recycle``.

>>> import numpy as np, scipy.sparse as sp
>>> from krylov_recycle import SequenceSolver
>>> K = sp.diags([-np.ones(9), 2 * np.ones(10), -np.ones(9)], [-1, 0, 1], format="csr")
>>> solver = SequenceSolver(K, strategy="srks-explicit")
>>> u, info = solver.solve(np.ones(10))
>>> bool(info.residual < 1e-8)
True
"""

import numpy as np
import scipy.sparse as sp

from ._native import SolveInfo, Solver as _Solver, SolverError, strategies

__all__ = ["SequenceSolver", "SolveInfo", "SolverError", "STRATEGIES"]

#: The names ``strategy=`` accepts.
STRATEGIES = tuple(strategies())


def _csr_arrays(name, m):
    """``(shape, indptr, indices, data)`` of the sparse matrix ``m`` in canonical CSR form
    (sorted indices, no duplicates, ``float64`` values). A canonical CSR matrix of
    ``float64`` gives its own arrays; anything else is converted first.
    """
    if not sp.issparse(m):
        raise TypeError(f"{name} must be a scipy.sparse matrix or array, got {type(m).__name__}")
    if m.ndim != 2:
        raise ValueError(f"{name} must be 2-D, got shape {m.shape}")
    if np.issubdtype(m.dtype, np.complexfloating):
        raise ValueError(f"{name} must be real, got dtype {m.dtype}")
    csr = m.tocsr()
    if csr.dtype != np.float64:
        csr = csr.astype(np.float64)
    if not csr.has_canonical_format:
        # Never reorder the caller's arrays in place.
        csr = csr.copy() if csr is m else csr
        csr.sum_duplicates()
    return csr.shape, csr.indptr, csr.indices, csr.data


class SequenceSolver:
    """Solves the systems of a sequence ``K^0, K^1, ...`` one after the other, keeping what
    the strategy recycles (preconditioner, Ritz vectors, factor) between them.

    Parameters
    ----------
    K0 : scipy.sparse matrix or array
        The first matrix: square, symmetric positive definite, both triangles stored.
        It is copied; later changes go through :meth:`update` or :meth:`set_matrix`.
    strategy : str
        One of :data:`STRATEGIES`: ``pcg``, ``pcg-reortho``, ``girks``, ``srks``,
        ``srks-explicit`` (default), ``direct``, ``direct-update``, ``srks-adaptive``,
        ``auto``.
    xi : float
        Drop threshold of the IC(xi) preconditioner (0 keeps every entry).
    delta : float
        Ritz-value convergence threshold of the SRKS vector selection.
    tol : float
        Stopping tolerance ``|f - K u| < tol |f|`` (iterative strategies).
    max_iter : int
        Iteration limit per system.

    Raises
    ------
    ValueError
        For a matrix that is not square, not symmetric, holds NaN or infinity, or has an
        invalid CSR structure; an unknown strategy; a parameter out of range.
    """

    def __init__(self, K0, strategy="srks-explicit", xi=1e-3, delta=1e-7, tol=1e-8, max_iter=10_000):
        self._native = _Solver(*_csr_arrays("K", K0), strategy, xi, delta, tol, max_iter)

    @property
    def n(self):
        """Number of unknowns."""
        return self._native.n

    @property
    def strategy(self):
        """The strategy asked for (``info.strategy`` tells what ``auto`` chose)."""
        return self._native.strategy

    @property
    def systems_solved(self):
        """Systems solved successfully since the start of the sequence."""
        return self._native.systems_solved

    def solve(self, f):
        """Solves ``K u = f`` with the current matrix.

        ``f`` is read without a copy when it is a contiguous ``float64`` array.

        Returns
        -------
        u : numpy.ndarray
        info : SolveInfo
            ``iterations``, ``residual`` (true relative residual of ``u``),
            ``residuals`` (per iteration), ``ritz_vectors`` (size of the recycled space),
            ``strategy`` (the one that ran), ``times`` (seconds: ``precond``, ``setup``,
            ``solve``, ``total``).

        Raises
        ------
        ValueError
            ``f`` of the wrong length or shape, or holding NaN or infinity.
        SolverError
            The matrix is not SPD (CG breakdown, failed factorisation), no convergence
            within ``max_iter``, not enough memory.
        """
        f = np.ascontiguousarray(f, dtype=np.float64)
        if f.ndim != 1:
            raise ValueError(f"f must be 1-D, got shape {f.shape}")
        return self._native.solve(f)

    def update(self, dK):
        """Adds the sparse symmetric change ``dK`` to the current matrix: ``K <- K + dK``.

        The entries of ``dK`` must lie in the sparsity pattern of ``K`` (a removed element
        leaves explicit zeros). ``srks-explicit`` and ``direct-update`` use the change
        itself at the next solve; the other strategies read the updated matrix.

        Raises
        ------
        ValueError
            ``dK`` of another shape, not symmetric, holding NaN or infinity, or with an
            entry outside the pattern of ``K``; the matrix is then unchanged.
        """
        self._native.update(*_csr_arrays("dK", dK))

    def set_matrix(self, K):
        """Replaces the current matrix by ``K`` (any pattern); the next solve recomputes
        what the strategy recycles from ``K`` (preconditioner kept for the iterative
        strategies, factor rebuilt for the direct ones).

        Raises
        ------
        ValueError
            As for ``K0``.
        """
        self._native.set_matrix(*_csr_arrays("K", K))

    def __repr__(self):
        return f"SequenceSolver(n={self.n}, strategy='{self.strategy}', systems_solved={self.systems_solved})"
