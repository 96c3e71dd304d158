"""The Python package against scipy: every strategy on a finite element sequence (not a
lattice) compared with ``scipy.sparse.linalg.spsolve``, and each error it reports."""

import threading
import time

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

import krylov_recycle
from krylov_recycle import SequenceSolver, SolverError
from krylov_recycle.examples import poisson_crack_sequence

# Solutions must match a direct solve to this relative error. The iterative strategies
# run to tol = 1e-12: the error is at most cond(K) * tol, and cond(K) ~ 1e3 here.
MATCH = 1e-8
TOL = 1e-12


@pytest.fixture(scope="module")
def sequence():
    K0, changes, f = poisson_crack_sequence(nx=24, ny=24, steps=8, seed=1)
    matrices = [K0]
    for dk in changes:
        matrices.append(matrices[-1] + dk)
    references = [spsolve(sp.csc_matrix(K), f) for K in matrices]
    return K0, changes, f, matrices, references


def rel_error(u, ref):
    return np.linalg.norm(u - ref) / np.linalg.norm(ref)


@pytest.mark.parametrize("strategy", krylov_recycle.STRATEGIES)
def test_every_strategy_matches_spsolve_along_the_sequence(sequence, strategy):
    K0, changes, f, _, references = sequence
    solver = SequenceSolver(K0, strategy=strategy, tol=TOL)
    infos = []
    for k, ref in enumerate(references):
        if k > 0:
            solver.update(changes[k - 1])
        u, info = solver.solve(f)
        assert u.shape == f.shape and u.dtype == np.float64
        err = rel_error(u, ref)
        assert err < MATCH, f"{strategy}, system {k}: relative error {err:e} >= {MATCH:e}"
        assert info.residual < 1e-10, f"{strategy}, system {k}: residual {info.residual:e}"
        infos.append(info)
    assert solver.systems_solved == len(references)
    ran = infos[0].strategy
    assert ran == strategy or (strategy == "auto" and ran in ("direct-update", "srks-adaptive"))
    if ran in ("direct", "direct-update"):
        assert all(i.iterations == 0 for i in infos)
    else:
        assert all(i.iterations > 0 or k > 0 for k, i in enumerate(infos))
        assert len(infos[0].residuals) == infos[0].iterations + 1
    if ran.startswith("srks"):
        assert infos[-1].ritz_vectors > 0, f"{strategy} kept no Ritz vector"
    assert set(infos[0].times) == {"precond", "setup", "solve", "total"}
    assert all(t >= 0.0 for t in infos[0].times.values())


def test_recycling_saves_iterations_over_pcg(sequence):
    """srks-explicit deflates with the Ritz vectors of the first system: each later
    system needs fewer iterations than plain PCG with the same preconditioner."""
    K0, changes, f, _, _ = sequence
    counts = {}
    for strategy in ("pcg", "srks-explicit"):
        solver = SequenceSolver(K0, strategy=strategy)
        counts[strategy] = [solver.solve(f)[1].iterations]
        for dk in changes:
            solver.update(dk)
            counts[strategy].append(solver.solve(f)[1].iterations)
    pcg, srks = counts["pcg"], counts["srks-explicit"]
    assert srks[0] == pcg[0], counts  # the first system is a plain PCG for both
    assert all(s < p for s, p in zip(srks[1:], pcg[1:])), counts


@pytest.mark.parametrize("strategy", ["srks-explicit", "direct-update", "pcg"])
def test_set_matrix_gives_the_same_solutions_as_update(sequence, strategy):
    K0, _, f, matrices, references = sequence
    solver = SequenceSolver(K0, strategy=strategy, tol=TOL)
    for K, ref in zip(matrices, references):
        solver.set_matrix(K)
        u, _ = solver.solve(f)
        assert rel_error(u, ref) < MATCH


def test_any_sparse_format_and_integer_rhs(sequence):
    K0, changes, f, matrices, references = sequence
    solver = SequenceSolver(sp.csc_matrix(K0), strategy="srks-explicit", tol=TOL)
    solver.solve(f)
    solver.update(sp.coo_matrix(changes[0]))
    u, _ = solver.solve(list(f))
    assert rel_error(u, references[1]) < MATCH
    ones = np.ones(K0.shape[0], dtype=np.int64)
    u, _ = solver.solve(ones)
    assert rel_error(u, spsolve(sp.csc_matrix(matrices[1]), ones.astype(float))) < MATCH


def test_a_change_on_many_dofs_is_cut_into_blocks_that_fit_the_pattern(sequence):
    """A change whose component is larger than one dense block (a whole row of the grid
    stiffened) must give the same solution as scipy on the summed matrix."""
    K0, _, f, _, _ = sequence
    rows = np.arange(0, 200)
    mask = sp.diags_array(np.isin(np.arange(K0.shape[0]), rows).astype(float))
    dk = 0.5 * (mask @ K0 @ mask)  # symmetric PSD, on the pattern of K0, 200 coupled dofs
    K1 = sp.csr_array(K0 + dk)
    for strategy in ("srks-explicit", "direct-update"):
        solver = SequenceSolver(K0, strategy=strategy, tol=TOL)
        solver.solve(f)
        solver.update(dk)
        u, _ = solver.solve(f)
        assert rel_error(u, spsolve(sp.csc_matrix(K1), f)) < MATCH, strategy


def test_the_gil_is_released_during_a_solve():
    """Another Python thread keeps running while a solve is in progress."""
    K0, _, f = poisson_crack_sequence(nx=120, ny=120, steps=1, seed=2)
    solver = SequenceSolver(K0, strategy="pcg", xi=0.1, tol=1e-12)
    inside = threading.Event()
    ticks_during_solve = []

    def ticker():
        inside.wait()
        ticks = 0
        while not done.is_set():
            ticks += 1
            time.sleep(0.001)
        ticks_during_solve.append(ticks)

    done = threading.Event()
    t = threading.Thread(target=ticker)
    t.start()
    inside.set()
    start = time.perf_counter()
    _, info = solver.solve(f)
    elapsed = time.perf_counter() - start
    done.set()
    t.join()
    # With the GIL held for the whole solve the ticker could not run until it ends.
    assert elapsed > 0.05, f"solve too short ({elapsed:.3f} s) to tell"
    assert ticks_during_solve[0] >= 10, (ticks_during_solve, elapsed, info)


# --- errors -------------------------------------------------------------------------


def laplacian_1d(n, shift=0.0):
    main = (2.0 - shift) * np.ones(n)
    return sp.diags_array([-np.ones(n - 1), main, -np.ones(n - 1)], offsets=[-1, 0, 1], format="csr")


def test_non_square_matrix():
    with pytest.raises(ValueError, match=r"K must be square, got shape \(3, 4\)"):
        SequenceSolver(sp.csr_array(np.ones((3, 4))))


def test_not_sparse_or_not_real():
    with pytest.raises(TypeError, match="scipy.sparse"):
        SequenceSolver(np.eye(3))
    with pytest.raises(ValueError, match="must be real"):
        SequenceSolver(sp.lil_array(np.eye(3) * (1 + 1j)))


def test_non_symmetric_matrix():
    K = laplacian_1d(5).tolil()
    K[0, 1] = -0.5
    with pytest.raises(ValueError, match="K is not symmetric"):
        SequenceSolver(K.tocsr())


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_matrix(bad):
    K = laplacian_1d(5)
    K.data[3] = bad
    with pytest.raises(ValueError, match="non-finite value in K at index 3"):
        SequenceSolver(K)


@pytest.mark.parametrize("bad", [np.nan, -np.inf])
def test_non_finite_rhs(bad):
    solver = SequenceSolver(laplacian_1d(5))
    f = np.ones(5)
    f[2] = bad
    with pytest.raises(ValueError, match="non-finite value in f at index 2"):
        solver.solve(f)


def test_rhs_of_wrong_length_or_shape():
    solver = SequenceSolver(laplacian_1d(5))
    with pytest.raises(ValueError, match="dimension mismatch: f has 4, expected 5"):
        solver.solve(np.ones(4))
    with pytest.raises(ValueError, match="f must be 1-D"):
        solver.solve(np.ones((5, 1)))


def test_unknown_strategy_and_parameter_out_of_range():
    K = laplacian_1d(5)
    with pytest.raises(ValueError, match="unknown strategy 'cg': expected one of pcg, pcg-reortho"):
        SequenceSolver(K, strategy="cg")
    with pytest.raises(ValueError, match="tol = 2 is out of range: expected 0 < tol < 1"):
        SequenceSolver(K, tol=2.0)
    with pytest.raises(ValueError, match="xi = -1 is out of range"):
        SequenceSolver(K, xi=-1.0)


def test_rejected_changes_leave_the_matrix_unchanged():
    K = laplacian_1d(6)
    f = np.arange(1.0, 7.0)
    solver = SequenceSolver(K, strategy="srks-explicit", tol=TOL)
    u0, _ = solver.solve(f)
    asym = sp.lil_array((6, 6))
    asym[1, 2] = 0.1
    with pytest.raises(ValueError, match="dK is not symmetric"):
        solver.update(asym.tocsr())
    outside = sp.lil_array((6, 6))
    outside[0, 0], outside[0, 3], outside[3, 0] = 1.0, 0.2, 0.2
    with pytest.raises(ValueError, match=r"dK: entry \(0, 3\) is not in the sparsity pattern of K"):
        solver.update(outside.tocsr())
    with pytest.raises(ValueError, match=r"dK has shape \(5, 5\), K has \(6, 6\)"):
        solver.update(laplacian_1d(5))
    nan = sp.csr_array(([np.nan], ([2], [2])), shape=(6, 6))
    with pytest.raises(ValueError, match="non-finite value in dK at index 0"):
        solver.update(nan)
    u1, _ = solver.solve(f)
    assert rel_error(u1, u0) < 1e-12
    assert rel_error(u1, spsolve(sp.csc_matrix(K), f)) < MATCH


@pytest.mark.parametrize("strategy", ["pcg", "srks-explicit", "direct", "direct-update"])
def test_indefinite_matrix_is_a_solver_error(strategy):
    K = laplacian_1d(50, shift=1.0)  # eigenvalues in (-1, 3)
    f = np.random.default_rng(0).standard_normal(50)
    solver = SequenceSolver(K, strategy=strategy, xi=0.0)
    with pytest.raises(SolverError, match="not SPD|not positive definite|factorisation failed") as e:
        solver.solve(f)
    assert isinstance(e.value, RuntimeError)


def test_no_convergence_is_a_solver_error():
    K0, _, f = poisson_crack_sequence(nx=10, ny=10, steps=1)
    solver = SequenceSolver(K0, strategy="pcg", max_iter=2)
    with pytest.raises(SolverError, match="no convergence after 2 iterations"):
        solver.solve(f)


def test_a_failed_solve_does_not_lose_the_next_change(sequence):
    """After a rejected right-hand side, the change given before it is still in K."""
    K0, changes, f, _, references = sequence
    solver = SequenceSolver(K0, strategy="srks-explicit", tol=TOL)
    solver.solve(f)
    solver.update(changes[0])
    with pytest.raises(ValueError):
        solver.solve(np.full_like(f, np.nan))
    u, _ = solver.solve(f)
    assert rel_error(u, references[1]) < MATCH
