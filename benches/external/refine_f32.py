"""Iterative refinement from a single-precision factor: how many f32 solves does a system
need for ||f - K u|| / ||f|| <= 1e-10 (residual in f64)? SuperLU (scipy's splu, symmetric
mode, MMD on K + K^T) in float32 and float64 stands in for the factor.

Usage: .venv/bin/python refine_f32.py DIR [DIR...], each DIR a dump of
`crack run --dump-systems DIR --max-steps 1` (its K_0000.mtx and f_0000.mtx)."""
import sys, time, numpy as np, scipy.io, scipy.sparse as sp
from scipy.sparse.linalg import splu

def read_vec(path):
    v = scipy.io.mmread(path)
    return np.asarray(v.todense() if sp.issparse(v) else v, dtype=np.float64).ravel()

for d in sys.argv[1:]:
    K = sp.csc_matrix(scipy.io.mmread(f"{d}/K_0000.mtx"), dtype=np.float64)
    f = read_vec(f"{d}/f_0000.mtx")
    nf = np.linalg.norm(f)
    for dtype in (np.float64, np.float32):
        t = time.time()
        lu = splu(K.astype(dtype), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                  options=dict(SymmetricMode=True))
        tf = time.time() - t
        u = np.zeros_like(f); r = f.copy(); hist = []
        for it in range(1, 41):
            u += lu.solve(r.astype(dtype)).astype(np.float64)
            r = f - K @ u
            hist.append(np.linalg.norm(r) / nf)
            if hist[-1] <= 1e-10 or (len(hist) > 3 and hist[-1] > 0.9 * hist[-4]):
                break
        rates = [hist[i + 1] / hist[i] for i in range(len(hist) - 1) if hist[i] > 0]
        print(f"{d}: n={K.shape[0]} nnz(L+U)={lu.L.nnz + lu.U.nnz} {np.dtype(dtype).name}: "
              f"factor {tf:.1f} s, {len(hist)} solves to {hist[-1]:.2e}; residuals "
              + " ".join(f"{h:.1e}" for h in hist)
              + (f"; median contraction {np.median(rates):.2e}" if rates else ""), flush=True)
