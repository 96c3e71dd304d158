#!/usr/bin/env bash
# Dumps P0 (to failure) and PA (first 50 systems), runs our solvers and the scipy/pyamg
# anchors on them one after the other, and writes benches/external/results.md.
# Extra arguments go to compare.py (see `compare.py --help`: --pa-systems, --pa-amg-systems,
# --data). Takes about an hour on 2 cores.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
[[ -x "$here/.venv/bin/python" ]] || bash "$here/setup.sh"
if [[ ! -x "$repo/target/release/crack" || ! -x "$repo/target/release/krylov-seq" ]]; then
    (cd "$repo" && cargo build --release -p crack-driver -p krylov-seq --bins)
fi
[[ -x /usr/bin/time ]] || apt-get install -y time
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
exec "$here/.venv/bin/python" "$here/compare.py" "$@"
