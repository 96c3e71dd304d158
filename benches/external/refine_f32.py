"""Iterative refinement from a single-precision factor: how many f32 solves does a system
need for ||f - K u|| / ||f|| <= 1e-10 (residual in f64)? SuperLU in float32 and float64
(`replay.superlu`: symmetric mode, MMD on K + K^T) stands in for the factor.

Usage: .venv/bin/python refine_f32.py DIR [DIR...], each DIR a dump of
`crack run --dump-systems DIR --max-steps 1` (its K_0000.mtx and f_0000.mtx)."""
import sys
import time
from pathlib import Path

import numpy as np

from replay import read_sym_lower, read_vector, superlu

MAX_SOLVES = 40

for d in map(Path, sys.argv[1:]):
    K = read_sym_lower(d / "K_0000.mtx")
    f = read_vector(d / "f_0000.mtx", K.shape[0])
    nf = np.linalg.norm(f)
    for dtype in (np.float64, np.float32):
        t = time.time()
        lu = superlu(K.astype(dtype))
        tf = time.time() - t
        u, r, hist = np.zeros_like(f), f.copy(), []
        while len(hist) < MAX_SOLVES:
            u += lu.solve(r.astype(dtype)).astype(np.float64)
            r = f - K @ u
            hist.append(np.linalg.norm(r) / nf)
            # stop at the target, or when three more solves gained less than 10 %
            if hist[-1] <= 1e-10 or (len(hist) > 3 and hist[-1] > 0.9 * hist[-4]):
                break
        print(f"{d}: n={K.shape[0]} nnz(L+U)={lu.L.nnz + lu.U.nnz} {np.dtype(dtype).name}: "
              f"factor {tf:.1f} s, {len(hist)} solves to {hist[-1]:.2e}; residuals "
              + " ".join(f"{h:.1e}" for h in hist), flush=True)
