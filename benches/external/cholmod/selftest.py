#!/usr/bin/env python3
"""Writes a small synthetic sequence that exercises every path of cholmod_replay.

A 2D 5-point grid matrix (random edge weights, diagonal shift) followed by changes of
every kind the driver handles: one removed edge (rank-1 downdate), an edge made stiffer
while its neighbour gets softer (update and downdate in one dK), two disjoint changes in
one dK (two components), a grounded spring added at many dofs at once (rank above
--max-rank: refactorisation), whole matrices with the same pattern (refactorisation) and
with a smaller pattern (re-analysis). The right-hand side repeats on some steps, so that
--updown-solve takes its cholmod_updown_solve path. Usage: selftest.py OUT [--n N].
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import scipy.sparse as sp


def write_sym(path: Path, a: sp.spmatrix, pattern: np.ndarray | None = None) -> None:
    """Writes the lower triangle of `a`; with `pattern` (a dense boolean mask), of the
    dense `a` on that pattern, stored zeros included."""
    if pattern is None:
        low = sp.tril(sp.csr_matrix(a)).tocoo()  # duplicates summed
    else:
        r, c = np.nonzero(np.tril(pattern))
        low = sp.coo_matrix((a[r, c], (r, c)), shape=a.shape)
    with open(path, "w") as fh:
        fh.write("%%MatrixMarket matrix coordinate real symmetric\n")
        fh.write(f"{a.shape[0]} {a.shape[1]} {low.nnz}\n")
        for i, j, x in zip(low.row, low.col, low.data):
            fh.write(f"{i + 1} {j + 1} {float(x)!r}\n")


def write_vec(path: Path, v: np.ndarray) -> None:
    with open(path, "w") as fh:
        fh.write("%%MatrixMarket matrix array real general\n")
        fh.write(f"{v.size} 1\n")
        fh.writelines(f"{float(x)!r}\n" for x in v)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--n", type=int, default=40, help="grid side (n^2 unknowns)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    side = args.n
    n = side * side
    edges = []
    for r in range(side):
        for c in range(side):
            i = r * side + c
            if c + 1 < side:
                edges.append((i, i + 1))
            if r + 1 < side:
                edges.append((i, i + side))
    w = {e: 0.5 + rng.random() for e in edges}

    def assemble(weights, shift=0.05):
        rows, cols, vals = [], [], []
        for (i, j), x in weights.items():
            rows += [i, j, i, j]
            cols += [i, j, j, i]
            vals += [x, x, -x, -x]
        a = sp.coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsr()
        return a + shift * sp.identity(n, format="csr")

    def edge_change(e, dx):
        i, j = e
        return sp.coo_matrix(([dx, dx, -dx, -dx], ([i, j, i, j], [i, j, j, i])), shape=(n, n))

    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    for p in out.glob("*.mtx"):
        p.unlink()
    k_mat = assemble(w).toarray()  # dense: the stored pattern is kept apart in `pattern`
    pattern = k_mat != 0
    write_sym(out / "K_0000.mtx", k_mat, pattern)
    f = rng.standard_normal(n)
    write_vec(out / "f_0000.mtx", f)
    alive = list(edges)
    k = 1
    plan = (["remove", "mixed", "two", "remove", "same-f-remove", "same-f-mixed", "whole", "ground",
             "remove", "whole-smaller", "remove", "mixed", "same-f-remove"] * 3)
    for kind in plan:
        if not kind.startswith("same-f"):
            f = rng.standard_normal(n)
        base = kind.removeprefix("same-f-")
        if base in ("remove", "mixed", "two"):
            dk = sp.coo_matrix((n, n))
            picks = 2 if base == "two" else 1
            for _ in range(picks):
                e = alive.pop(int(rng.integers(len(alive))))
                if base == "mixed":
                    # the edge gets stiffer, a neighbour of its first node softer
                    nb = [g for g in alive if e[0] in g and g != e][0]
                    dk = dk + edge_change(e, 0.7) + edge_change(nb, -0.5 * w[nb])
                    w[e] += 0.7
                    w[nb] *= 0.5
                    alive.append(e)
                else:
                    dk = dk + edge_change(e, -w[e])
                    w[e] = 0.0
            write_sym(out / f"dK_{k:04d}.mtx", dk)
            k_mat = k_mat + dk.toarray()
        elif base == "ground":
            idx = rng.choice(n, size=100, replace=False)
            dk = sp.coo_matrix((np.full(100, 0.3), (idx, idx)), shape=(n, n))
            write_sym(out / f"dK_{k:04d}.mtx", dk)
            k_mat = k_mat + dk.toarray()
        elif base == "whole":  # same pattern (stored zeros kept): refactorisation only
            write_sym(out / f"K_{k:04d}.mtx", k_mat, pattern)
        elif base == "whole-smaller":  # removed edges leave the pattern: re-analysis
            pattern &= k_mat != 0
            write_sym(out / f"K_{k:04d}.mtx", k_mat, pattern)
        write_vec(out / f"f_{k:04d}.mtx", f)
        k += 1
    print(f"{out}: {k} systems, n = {n}")


if __name__ == "__main__":
    main()
