#!/usr/bin/env bash
# PB 40³ with `--solver dd`, 4 parts, on 1, 2, 4 MPI ranks: docs/scaling.md, "PB at the
# paper's size". Needs `cargo build --release -p crack-driver --features mpi`. Loopback only.
set -euo pipefail
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
N=${N:-100}
for r in ${RANKS:-1 2 4}; do
    mpirun --mca btl self,vader --mca oob_tcp_if_include lo --oversubscribe -np "$r" \
        /usr/bin/time -f "%M KB %e s" target/release/crack run --problem pb --max-steps "$N" \
        --solver dd --parts 4 --threads 1 --quiet --json --out "pb40_r$r.h5" \
        > "pb40_r$r.json" 2> "pb40_r$r.time"
done
