#!/usr/bin/env bash
# CHOLMOD (cholmod_updown on a simplicial LDL' factor) against our direct-update on the
# dumped P0 and PA sequences, end to end: set-up, release binaries, dumps, verification
# of every solution, three alternating timing rounds, results.md.
#
#   bash benches/external/cholmod/run.sh [--reps N] [--problems "p0 pa"] [--configs "NAME ..."]
#
# Raw output (JSON, /usr/bin/time -v, load averages) goes to benches/external/data/cholmod/
# (git-ignored); report.py turns it into results.md next to this script. Everything runs
# under `nice -n 10`, one process at a time.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ext="$(dirname "$here")"
repo="$(cd "$ext/../.." && pwd)"
reps=3
problems="p0 pa"
# one timing round, in this order (ours and CHOLMOD alternate first)
configs="ours-t2 cholmod-simplicial-b2 ours-t1 cholmod-updownsolve-b2 cholmod-simplicial-b1
         cholmod-supernodal-b2 cholmod-supernodal-b1 cholmod-amd-b2 cholmod-supernodal-updownsolve-b1"
# configurations whose solutions are written and checked once before the rounds
verify="cholmod-simplicial-b2 cholmod-updownsolve-b2 cholmod-supernodal-b2
        cholmod-supernodal-updownsolve-b1 ours-t2"
while [ $# -gt 0 ]; do
    case "$1" in
        --reps) reps="$2"; shift 2 ;;
        --problems) problems="$2"; shift 2 ;;
        --configs) configs="$2"; verify="$2"; shift 2 ;;
        *) echo "usage: run.sh [--reps N] [--problems \"p0 pa\"] [--configs \"NAME ...\"]" >&2; exit 2 ;;
    esac
done
data="$ext/data"
raw="$data/cholmod"
mkdir -p "$raw"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$repo/target}"
bin="$CARGO_TARGET_DIR/release"
ob="$here/.openblas/usr/lib/x86_64-linux-gnu/openblas-pthread"

# ---------------------------------------------------------------- set-up and binaries
bash "$here/setup.sh"
[ -x "$ext/.venv/bin/python" ] || bash "$ext/setup.sh"
py="$ext/.venv/bin/python"
if [ ! -x "$bin/crack" ] || [ ! -x "$bin/krylov-seq" ]; then
    (cd "$repo" && nice -n 10 cargo build --release -p crack-driver -p krylov-seq)
fi
"$bin/krylov-seq" --version > "$raw/versions.txt"
"$bin/crack" --version >> "$raw/versions.txt" 2>/dev/null || true
(cd "$repo" && git rev-parse HEAD) >> "$raw/versions.txt"
dpkg -s libsuitesparse-dev | sed -n 's/^Version: /libsuitesparse-dev /p' >> "$raw/versions.txt"
cat "$here/.openblas/VERSION" >> "$raw/versions.txt"
{ cc --version | head -1; uname -srm; echo "cpus $(nproc)"; grep -m1 "model name" /proc/cpuinfo | sed "s/.*: //"; } >> "$raw/versions.txt"

# ------------------------------------------------------------------------- the dumps
for p in $problems; do
    dir="$data/$p-full"
    if [ ! -e "$dir/f_0000.mtx" ]; then
        rm -rf "$dir" "$data/$p-full.h5"
        nice -n 10 "$bin/crack" run --problem "$p" --solver direct-update \
            --dump-systems "$dir" --quiet --json --out "$data/$p-full.h5" > "$data/$p-full.json"
    fi
done

# ----------------------------------------------------------------------------- runs
# configuration name -> command, run under /usr/bin/time -v (so no shell functions)
cholmod_env=(env "LD_LIBRARY_PATH=$ob${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}")
cholmod() { # threads: prints the command prefix of a CHOLMOD run with that many threads
    cmd=("${cholmod_env[@]}" "OPENBLAS_NUM_THREADS=$1" "OMP_NUM_THREADS=$1" "OMP_THREAD_LIMIT=$1"
         nice -n 10 "$here/cholmod_replay")
}
run_config() { # problem, config, rep, extra args (e.g. --solutions DIR)
    local p="$1" c="$2" r="$3"; shift 3
    local d="$data/$p-full" out="$raw/$p.$c.$r"
    cut -d' ' -f1-3 /proc/loadavg > "$out.load"
    local ours=(nice -n 10 "$bin/krylov-seq" --dir "$d" --solver direct-update --json --threads)
    case "$c" in
        ours-t2)                cmd=("${ours[@]}" 2) ;;
        ours-t1)                cmd=("${ours[@]}" 1) ;;
        cholmod-simplicial-b2)  cholmod 2; cmd+=("$d" --json) ;;
        cholmod-simplicial-b1)  cholmod 1; cmd+=("$d" --json) ;;
        cholmod-updownsolve-b2) cholmod 2; cmd+=("$d" --json --updown-solve) ;;
        cholmod-supernodal-b2)  cholmod 2; cmd+=("$d" --json --factor supernodal) ;;
        cholmod-supernodal-b1)  cholmod 1; cmd+=("$d" --json --factor supernodal) ;;
        cholmod-amd-b2)         cholmod 2; cmd+=("$d" --json --ordering amd) ;;
        cholmod-supernodal-updownsolve-b1) cholmod 1; cmd+=("$d" --json --factor supernodal --updown-solve) ;;
        *) echo "unknown configuration $c" >&2; exit 1 ;;
    esac
    /usr/bin/time -v -o "$out.time" "${cmd[@]}" "$@" > "$out.json"
    cut -d' ' -f1-3 /proc/loadavg >> "$out.load"
    echo "$(date +%T) $p $c rep $r: $(grep -o '"wall_s":[0-9.e+-]*' "$out.json" | head -1), load $(head -1 "$out.load")"
}

for p in $problems; do
    # verification: every solution written and recomputed by check_solutions.py
    for c in $verify; do
        sol="$data/$p-full-solutions-$c"
        rm -rf "$sol"
        run_config "$p" "$c" verify --solutions "$sol"
        nice -n 10 "$py" "$ext/check_solutions.py" "$data/$p-full" "$sol" --json > "$raw/$p.$c.check.json"
        "$py" -c "import json,sys; d=json.load(open(sys.argv[1])); print('  check_solutions:', d['systems'], 'systems, max', d['max_rel_residual'])" "$raw/$p.$c.check.json"
        rm -rf "$sol"
    done
done
for r in $(seq 1 "$reps"); do
    for p in $problems; do
        for c in $configs; do
            run_config "$p" "$c" "$r"
        done
    done
done
python3 "$here/report.py" --raw "$raw" --data "$data" --problems $problems --out "$here/results.md"
echo "wrote $here/results.md"
