"""Time of each PB system along the run to failure, and the medians between resumes.

    python3 times.py pb.h5 out.png     # needs h5py, numpy, matplotlib

Draws `/steps/step_time` of every system (log scale; the first system of each piece
holds its factorisation and the replay of the breaks so far) with a running median of
101 systems, and prints the median step, update and solve time between resumes.
"""
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

f = h5py.File(sys.argv[1], "r", locking=False)
s = f["steps"]
step = s["step_time"][:]
update = s["update_time"][:]
solve = s["solve_time"][:]
n = len(step)
# A resumed piece's first system refactorises: its update time is 0 after system 0.
starts = [0] + [i for i in range(1, n) if update[i] == 0.0 and solve[i] > 20 * np.median(solve)]
bounds = starts + [n]
print("systems\tmedian step (s)\tupdate (s)\tsolve (s)")
for a, b in zip(bounds, bounds[1:]):
    lo = a + 1
    print(f"{a}-{b - 1}\t{np.median(step[lo:b]):.3f}\t{np.median(update[lo:b]):.3f}\t{np.median(solve[lo:b]):.3f}")
k = 101
run = np.array([np.median(step[max(0, i - k // 2):i + k // 2 + 1]) for i in range(n)])
fig, ax = plt.subplots(figsize=(10, 5.5))
ax.semilogy(np.arange(n), step, ",", color="0.6", label="each system")
ax.semilogy(np.arange(n), run, "-", color="C0", label=f"running median of {k}")
for a in starts[1:]:
    ax.axvline(a, color="C3", lw=0.8, ls="--")
ax.set_xlabel("system")
ax.set_ylabel("step time (s)")
ax.set_title("PB to failure: time of each system (dashed: a resumed piece)")
ax.grid(True, which="both", alpha=0.3)
ax.legend()
fig.tight_layout()
fig.savefig(sys.argv[2], dpi=100)
