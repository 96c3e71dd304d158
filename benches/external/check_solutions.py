#!/usr/bin/env python3
"""Recompute ||f - K u|| / ||f|| for solutions written by `krylov-seq --solutions OUT`.

An independent check of the residuals krylov-seq reports: the systems are rebuilt from the
dump directory by replay.py's reader (K^0 plus the accumulated dK^k), the solutions
OUT/u_KKKK.mtx are read back, and the residual of each is computed with numpy.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from replay import read_vector, systems


def check(directory: Path, solutions: Path) -> dict:
    residuals = []
    for k, (k_mat, f, _) in enumerate(systems(directory)):
        path = solutions / f"u_{k:04d}.mtx"
        if not path.exists():
            break
        u = read_vector(path, k_mat.shape[0])
        residuals.append(float(np.linalg.norm(f - k_mat @ u) / np.linalg.norm(f)))
    if not residuals:
        raise ValueError(f"{solutions}: no u_0000.mtx")
    return {"systems": len(residuals), "max_rel_residual": max(residuals), "rel_residuals": residuals}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dir", type=Path, help="directory written by `crack run --dump-systems`")
    parser.add_argument("solutions", type=Path, help="directory written by `krylov-seq --solutions`")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a summary line")
    args = parser.parse_args()
    result = check(args.dir, args.solutions)
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{result['systems']} solutions, max ||f - Ku|| / ||f|| = {result['max_rel_residual']:.3e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
