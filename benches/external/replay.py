#!/usr/bin/env python3
"""Replay a dumped sequence of SPD systems K^k u^k = f^k with scipy / pyamg solvers.

The directory is the one `crack run --dump-systems DIR` writes and `krylov-seq --dir DIR`
reads (Matrix Market):

    K_0000.mtx   coordinate real symmetric, lower triangle: the first matrix
    f_KKKK.mtx   array real general, n x 1: right-hand side of system k (k = 0, 1, ...
                 until one is missing)
    dK_KKKK.mtx  for k >= 1, coordinate real symmetric, lower triangle:
                 K^k = K^(k-1) + dK^k   (a whole K_KKKK.mtx is accepted instead)

Methods (the "external anchors" of the performance comparison):

    superlu         scipy.sparse.linalg.splu of every K^k (symmetric mode: minimum degree
                    on A^T + A, no pivoting), one solve per system, no iterations.
    cg-factor-once  splu of K^0 once; then scipy CG on every K^k, preconditioned by the
                    K^0 factor, started from zero.
    pyamg           pyamg smoothed aggregation hierarchy built once on K^0 with pyamg's
                    default near-null space (a constant vector, since the dump carries no
                    dof map); then scipy CG on every K^k with one V-cycle as preconditioner,
                    started from zero.

CG stops when ||f - K u_i|| <= tol ||f|| (scipy's rule; with a zero start this is
krylov-seq's default `--stop initial`). Every reported residual ||f - K u|| / ||f|| is
recomputed from the returned u, outside the timed region.

Timing follows krylov-seq: `time_s` of a system is the solver's work on it (system 0
includes the one-off setup: factorisation or AMG hierarchy), `wall_s` is their sum, and
reading files and adding dK into K (`io_s`) is not counted. `setup_s` is the one-off part of
system 0. `peak_rss_mib` is the peak resident set size of this whole process
(getrusage), interpreter, file reading and matrices included.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np
import scipy
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import pyamg

METHODS = ("superlu", "cg-factor-once", "pyamg")


# --------------------------------------------------------------------------- Matrix Market


def _read_header(fh, path: Path) -> tuple[list[str], list[int]]:
    """Returns the banner's lower-case words and the size line of an open .mtx file."""
    banner = fh.readline().split()
    if len(banner) != 5 or banner[0] != "%%MatrixMarket":
        raise ValueError(f"{path}: not a Matrix Market file")
    line = fh.readline()
    while line.startswith("%"):
        line = fh.readline()
    return [w.lower() for w in banner[1:]], [int(x) for x in line.split()]


def read_sym_lower(path: Path) -> sp.csr_matrix:
    """Reads a `coordinate real symmetric` file holding the lower triangle.

    Returns the whole symmetric matrix A = L + L^T - diag(L). Refuses an entry above the
    diagonal (the Matrix Market rule for symmetric files) rather than guessing.
    """
    with open(path) as fh:
        banner, size = _read_header(fh, path)
        if banner != ["matrix", "coordinate", "real", "symmetric"]:
            raise ValueError(f"{path}: expected 'matrix coordinate real symmetric', got {banner}")
        n, m, nnz = size
        data = np.loadtxt(fh, dtype=np.float64, ndmin=2).reshape(-1, 3)
    if n != m or data.shape[0] != nnz:
        raise ValueError(f"{path}: size line {size} but {data.shape[0]} entries")
    rows = data[:, 0].astype(np.int64) - 1
    cols = data[:, 1].astype(np.int64) - 1
    if np.any(rows < cols):
        raise ValueError(f"{path}: entry above the diagonal in a symmetric file")
    lower = sp.csr_matrix((data[:, 2], (rows, cols)), shape=(n, n))
    return (lower + lower.T - sp.diags(lower.diagonal())).tocsr()


def read_vector(path: Path, n: int) -> np.ndarray:
    """Reads an `array real general` n x 1 file."""
    with open(path) as fh:
        banner, size = _read_header(fh, path)
        if banner != ["matrix", "array", "real", "general"]:
            raise ValueError(f"{path}: expected 'matrix array real general', got {banner}")
        values = np.loadtxt(fh, dtype=np.float64, ndmin=1)
    if size != [n, 1] or values.shape != (n,):
        raise ValueError(f"{path}: expected an {n} x 1 vector, size line {size}")
    return values


def systems(directory: Path, max_systems: int | None = None) -> Iterator[tuple[sp.csr_matrix, np.ndarray, float]]:
    """Yields (K^k, f^k, seconds spent reading and updating) for k = 0, 1, ..."""
    t0 = time.perf_counter()
    k_mat = read_sym_lower(directory / "K_0000.mtx")
    n = k_mat.shape[0]
    k = 0
    while (directory / f"f_{k:04d}.mtx").exists() and (max_systems is None or k < max_systems):
        if k > 0:
            t0 = time.perf_counter()
            whole = directory / f"K_{k:04d}.mtx"
            change = directory / f"dK_{k:04d}.mtx"
            if whole.exists():
                k_mat = read_sym_lower(whole)
            elif change.exists():
                k_mat = (k_mat + read_sym_lower(change)).tocsr()
            else:
                raise ValueError(f"{directory}: f_{k:04d}.mtx has neither K_{k:04d}.mtx nor dK_{k:04d}.mtx")
            if k_mat.shape != (n, n):
                raise ValueError(f"{directory}: system {k} is not {n} x {n}")
        f = read_vector(directory / f"f_{k:04d}.mtx", n)
        yield k_mat, f, time.perf_counter() - t0
        k += 1


# --------------------------------------------------------------------------------- solvers


def superlu(matrix: sp.spmatrix) -> spla.SuperLU:
    """SuperLU in its symmetric mode: the right settings for an SPD matrix.

    Minimum degree on A^T + A keeps the factor about half the size of the default COLAMD
    ordering, and a zero pivot threshold keeps the diagonal pivots (no pivoting is stable
    for SPD matrices).
    """
    return spla.splu(
        matrix.tocsc(),
        permc_spec="MMD_AT_PLUS_A",
        diag_pivot_thresh=0.0,
        options={"SymmetricMode": True},
    )


@dataclass
class Solved:
    u: np.ndarray
    iterations: int
    converged: bool


class SuperLUEvery:
    """Factorises every K^k afresh."""

    def __init__(self) -> None:
        self.info: dict = {}

    def setup(self, k0: sp.csr_matrix) -> None:
        pass

    def solve(self, k_mat: sp.csr_matrix, f: np.ndarray) -> Solved:
        lu = superlu(k_mat)
        if not self.info:
            self.info = {"nnz_factor_K0": int(lu.L.nnz + lu.U.nnz)}
        return Solved(lu.solve(f), 0, True)


class PreconditionedCG:
    """scipy CG on every K^k from a zero start, with a preconditioner built once on K^0."""

    def __init__(self, method: str, tol: float, max_iter: int, dof_map: Path | None = None) -> None:
        self.method, self.tol, self.max_iter = method, tol, max_iter
        self.dof_map = dof_map
        self.preconditioner: spla.LinearOperator | None = None
        self.info: dict = {}

    def setup(self, k0: sp.csr_matrix) -> None:
        n = k0.shape[0]
        if self.method == "cg-factor-once":
            lu = superlu(k0)
            self.info = {"nnz_factor_K0": int(lu.L.nnz + lu.U.nnz)}
            self.preconditioner = spla.LinearOperator((n, n), matvec=lu.solve, dtype=np.float64)
        else:
            modes = rigid_body_modes(self.dof_map) if self.dof_map else None
            hierarchy = pyamg.smoothed_aggregation_solver(k0, B=modes, symmetry="hermitian")
            near_null = (
                f"rigid-body modes from {self.dof_map.name} ({modes.shape[1]} vectors)"
                if modes is not None
                else "pyamg default: one constant vector (no dofs.csv in the dump)"
            )
            self.info = {
                "pyamg_levels": len(hierarchy.levels),
                "pyamg_unknowns": [int(level.A.shape[0]) for level in hierarchy.levels],
                "pyamg_operator_complexity": float(hierarchy.operator_complexity()),
                "near_null_space": near_null,
            }
            self.preconditioner = hierarchy.aspreconditioner(cycle="V")

    def solve(self, k_mat: sp.csr_matrix, f: np.ndarray) -> Solved:
        count = 0

        def on_iteration(_xk: np.ndarray) -> None:
            nonlocal count
            count += 1

        u, status = spla.cg(
            k_mat,
            f,
            x0=np.zeros_like(f),
            rtol=self.tol,
            atol=0.0,
            maxiter=self.max_iter,
            M=self.preconditioner,
            callback=on_iteration,
        )
        return Solved(u, count, status == 0)


def rigid_body_modes(dof_map: Path) -> np.ndarray:
    """The rigid-body modes (2D: 3, 3D: 6) on the free dofs listed in `crack run
    --dump-systems`'s dofs.csv (dof, particle, component, x, y, z; components are the
    translations, then the rotations)."""
    table = np.loadtxt(dof_map, delimiter=",", skiprows=1, ndmin=2)
    comp = table[:, 2].astype(int)
    x, y, z = table[:, 3], table[:, 4], table[:, 5]
    one = np.ones_like(x)
    if comp.max() <= 2:  # 2D: ux, uy, θz
        columns = [
            np.where(comp == 0, one, 0.0),
            np.where(comp == 1, one, 0.0),
            np.select([comp == 0, comp == 1], [-y, x], one),
        ]
    else:  # 3D: ux, uy, uz, θx, θy, θz; rotation ω gives u = ω × r, θ = ω.
        columns = [np.where(comp == c, one, 0.0) for c in range(3)]
        for axis, (ua, ub) in enumerate([(-z, y), (z, -x), (-y, x)]):
            # ω = e_axis: u = e_axis × r, nonzero on the two other translations.
            others = [c for c in range(3) if c != axis]
            u = np.select([comp == others[0], comp == others[1], comp == 3 + axis], [ua, ub, one], 0.0)
            columns.append(u)
    return np.column_stack(columns)


def make_solver(method: str, tol: float, max_iter: int, directory: Path | None = None):
    if method == "superlu":
        return SuperLUEvery()
    dof_map = directory / "dofs.csv" if directory is not None else None
    use_map = method == "pyamg" and dof_map is not None and dof_map.is_file()
    return PreconditionedCG(method, tol, max_iter, dof_map if use_map else None)


# ------------------------------------------------------------------------------------ main


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def replay(directory: Path, method: str, tol: float, max_iter: int, max_systems: int | None, table: bool) -> dict:
    solver = make_solver(method, tol, max_iter, directory)
    per_system = []
    setup_s = io_s = 0.0
    n = 0
    if table:
        print(f"replay: {directory}, method {method}, tol {tol:e}")
        print(f"{'k':>5} {'iters':>7} {'rel_residual':>13} {'time_s':>10} {'converged':>10}")
    for k, (k_mat, f, read_s) in enumerate(systems(directory, max_systems)):
        io_s += read_s
        n = k_mat.shape[0]
        t0 = time.perf_counter()
        if k == 0:
            solver.setup(k_mat)
            setup_s = time.perf_counter() - t0
        solved = solver.solve(k_mat, f)
        time_s = time.perf_counter() - t0
        rel_residual = float(np.linalg.norm(f - k_mat @ solved.u) / np.linalg.norm(f))
        row = {
            "iterations": solved.iterations,
            "rel_residual": rel_residual,
            "time_s": time_s,
            "converged": solved.converged,
        }
        per_system.append(row)
        if table:
            print(f"{k:>5} {solved.iterations:>7} {rel_residual:>13.3e} {time_s:>10.4f} {str(solved.converged):>10}", flush=True)
    if not per_system:
        raise ValueError(f"{directory}: no system (f_0000.mtx missing)")
    return {
        "solver": method,
        "systems": len(per_system),
        "n": n,
        "total_iterations": sum(r["iterations"] for r in per_system),
        "wall_s": sum(r["time_s"] for r in per_system),
        "setup_s": setup_s,
        "io_s": io_s,
        "peak_rss_mib": peak_rss_mib(),
        "tol": tol,
        "initial_guess": "zero",
        "versions": {
            "python": sys.version.split()[0],
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "pyamg": pyamg.__version__,
        },
        "info": solver.info,
        "per_system": per_system,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dir", type=Path, help="directory written by `crack run --dump-systems`")
    parser.add_argument("--method", required=True, choices=METHODS)
    parser.add_argument("--tol", type=float, default=1e-8, help="CG relative tolerance (default 1e-8)")
    parser.add_argument("--max-iter", type=int, default=10000, help="CG iteration cap per system (default 10000, as krylov-seq)")
    parser.add_argument("--max-systems", type=int, help="replay only the first N systems")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    args = parser.parse_args()
    result = replay(args.dir, args.method, args.tol, args.max_iter, args.max_systems, table=not args.json)
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"total: {result['systems']} systems, {result['total_iterations']} iterations, "
            f"solve time {result['wall_s']:.3f} s (setup {result['setup_s']:.3f} s, file IO {result['io_s']:.3f} s), "
            f"peak RSS {result['peak_rss_mib']:.0f} MiB"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
