"""Cost model of `crack run --solver dd` and `direct-update` per system, against the
number of ranks p and the specimen size, from costs measured on this machine
(docs/scaling.md, "A cost model").

    python3 benches/scaling/model.py            # the tables of docs/scaling.md
    python3 benches/scaling/model.py --check    # the model against the runs here
    python3 benches/scaling/model.py --plan plan.json   # a run sized by
        # `crack mesh --parts p --json > plan.json` (one part per rank)

A later system of `dd` on p ranks (one part per rank) costs

    T = it · (W_it / b + P_it / b + sums · (a · (p − 1) + 8 |Γ| (p − 1) / beta))
        + U / b + c0,

    W_it = 16 (F + N) / p · imbalance      the largest rank's interior factors (one
                                           product with S) and Neumann factors (one
                                           preconditioner), forward and backward
    P_it = 16 r |Γ|                        the projector, r = 6 p + ritz vectors, held
                                           whole by every rank
    U    = 16 (q + 2) F / p · imbalance    the broken bond's part: q solves for the
                                           explicit update of CᵀS, one product for the
                                           first residual, one for the interiors
                                           (on the critical path: the other ranks wait)

with b the memory bandwidth of one core while every core streams, a and beta the
interconnect's latency and bandwidth, sums the interface-vector sums per iteration
(each sends |Γ| values to each other rank), and F, N, |Γ|, it from the measured
anchors scaled as fitted below. `direct-update` per system: (1 + f_path) · 8 nnz(L) / B
(the backward solve reads L, the update rewrites the elimination-tree path, a fraction
f_path of L) with B the bandwidth of the whole machine.
"""
import json
import math
import sys

# Measured on this machine (docs/scaling.md): PB 40³, 4 parts, one process.
N0 = 384_000            # dofs of PB 40³
F0 = 387.3e6            # interior factor entries, all 4 parts
NN0 = 442.6e6           # Neumann factor entries, all 4 parts
G0 = 22_767             # interface dofs
IT0 = 7                 # median iterations of a later system (first 100 systems)
RITZ = 40               # Ritz vectors kept on top of the 6 p coarse vectors (bound)
Q = 6                   # rank of a 3D beam's stiffness: solves per explicit update
SUMS = 3                # interface sums per iteration
C0 = 0.3                # s per system outside the solves (criterion, residual, file)
IMBALANCE = 1.12        # largest part's factors over the mean (PB 40³, 4 parts: 233 / 208 M)

# Fitted on PB 16³ (2, 4, 8 parts), 24³ and 40³ (4 parts):
F_N_EXP = 1.5           # factor entries ∝ n^1.5 at fixed p (16³→24³ 1.58, 24³→40³ 1.52)
F_P_EXP = -0.65         # ... ∝ p^-0.65 at fixed n (16³: 8.9, 5.6, 3.6 M for 2, 4, 8)
G_N_EXP = 2 / 3         # interface ∝ n^(2/3) (16³→40³: 0.69)
G_P_EXP = 0.7           # interface ∝ p^0.7 (16³: 1 771, 3 413, 5 017)
IT_P_EXP = 0.45         # iterations ∝ p^0.45 (16³: 8, 12, 15 for 2, 4, 8 parts)

# direct-update, measured: PB 40³ nnz(L) = 867 M, 0.608 s per system on 2 cores here.
NNZ_L0 = 867e6
F_PATH = 0.5


def later_system(it, largest, interior, g, parts, ranks, b, a, beta, distributed=False):
    """Seconds per later system of dd: `it` iterations over the largest rank's factor
    entries `largest` (interior and Neumann), an interface of `g` dofs, the broken bond's
    part with `interior` interior entries. With `distributed`, each rank holds only its
    share of the interface vectors and of the projector and exchanges with its
    neighbouring ranks only (at most 26 in 3D): what the model says the next design step
    would buy."""
    w_it = 16 * largest
    p_it = 16 * (6 * parts + RITZ) * g
    others = ranks - 1
    if distributed:
        p_it /= ranks
        others = min(others, 26)
        comm = SUMS * (a * others + 8 * (g / ranks) * others / beta) + 2 * a * math.log2(max(ranks, 2))
    else:
        comm = SUMS * (a * others + 8 * g * others / beta)
    u = 16 * (Q + 2) * interior
    return it * ((w_it + p_it) / b + comm) + u / b + C0


def dd_per_system(n, parts, ranks, b, a, beta, distributed=False):
    """Seconds per later system of dd with `parts` parts on `ranks` ranks, the sizes
    scaled from the 40³ anchor (see later_system)."""
    s = n / N0
    f = F0 * s**F_N_EXP * (parts / 4) ** F_P_EXP
    nn = NN0 * s**F_N_EXP * (parts / 4) ** F_P_EXP
    g = G0 * s**G_N_EXP * (parts / 4) ** G_P_EXP
    it = IT0 * (parts / 4) ** IT_P_EXP
    held = math.ceil(parts / ranks) / parts * (IMBALANCE if ranks > 1 else 1.0)
    interior = f / parts * (IMBALANCE if parts > 1 else 1.0)
    t = later_system(it, (f + nn) * held, interior, g, parts, ranks, b, a, beta, distributed)
    return t, it, f, nn, g


def direct_per_system(n, bw):
    """Seconds per system of direct-update with the factor in one machine's memory."""
    nnz = NNZ_L0 * (n / N0) ** (4 / 3)
    return (1 + F_PATH) * 8 * nnz / bw, nnz


def check():
    """The model with this machine's constants against the runs of docs/scaling.md."""
    for ranks, b in [(1, 16.6e9), (2, 14.3e9), (4, 7.2e9)]:
        t, *_ = dd_per_system(N0, 4, ranks, b, 1e-6, 5e9)
        print(f"PB 40³, 4 parts, {ranks} rank(s): model {t:.2f} s per later system")


# A rank's memory beyond its factors' bytes (PB 40³, 4 ranks: 2 504 MiB peak for
# 1 861 MiB of factors): the lattice and state every rank holds (about 0.2 GiB, ∝ the
# dofs), and its rows of K with the set-up's transient (the rest, ∝ its part's entries).
REPLICATED = 0.2 * 2**30
PER_PART = 0.45 * 2**30
PART0 = 232.5e6         # the largest part's factor entries of that run
FREE0 = 380_972         # free dofs of PB 40³


def from_plan(path, b=5e9, a=2e-6, beta=10e9):
    """Seconds per later system and memory per rank of the run `crack mesh --parts p
    --json` sized (`path`), on p ranks of one part each: the measured factor entries and
    interface instead of the fitted scaling, the iterations from the fitted law."""
    with open(path) as f:
        mesh = json.load(f)
    plan = dict(mesh["decomposition"], free_dofs=mesh["free_dofs"])
    parts = plan["parts"]
    sizes = plan["part"]
    largest = max(x["interior_entries"] + x["neumann_entries"] for x in sizes)
    interior = max(x["interior_entries"] for x in sizes)
    g = plan["interface"]
    it = IT0 * (parts / 4) ** IT_P_EXP
    t = later_system(it, largest, interior, g, parts, parts, b, a, beta)
    memory = (plan["largest_factor_bytes"] + REPLICATED * plan["free_dofs"] / FREE0
              + PER_PART * largest / PART0)
    print(f"{parts} ranks: interface {g:,}, largest part {largest / 1e6:.1f} M factor entries, "
          f"{it:.0f} iterations, {t:.2f} s per later system, "
          f"about {memory / 2**30:.1f} GiB on the largest rank")


def main():
    if "--check" in sys.argv:
        check()
        return
    if "--plan" in sys.argv:
        from_plan(sys.argv[sys.argv.index("--plan") + 1])
        return
    cluster = dict(b=5e9, a=2e-6, beta=10e9)  # per core with all cores busy; 100 Gb/s
    print("| specimen | ranks = parts | iterations | interface | factor entries per rank "
          "| s per later system | with the interface distributed |")
    print("|---|---|---|---|---|---|---|")
    for cells in (40, 80):
        n = N0 * (cells / 40) ** 3
        for p in (4, 8, 16, 32, 64, 128, 256):
            t, it, f, nn, g = dd_per_system(n, p, p, **cluster)
            td, *_ = dd_per_system(n, p, p, distributed=True, **cluster)
            per_rank = (f + nn) / p
            print(f"| {cells}³ | {p} | {it:.0f} | {g:,.0f} | {per_rank / 1e6:.1f} M "
                  f"| {t:.3f} | {td:.3f} |")
    for cells, systems in ((40, 17_000), (80, 100)):
        n = N0 * (cells / 40) ** 3
        for bw in (100e9, 200e9):
            t, nnz = direct_per_system(n, bw)
            print(f"direct-update {cells}³ at {bw / 1e9:.0f} GB/s: {t:.3f} s per system, "
                  f"{systems} systems {systems * t / 3600:.2f} h, factor {8 * nnz / 1e9:.0f} GB")


if __name__ == "__main__":
    main()
