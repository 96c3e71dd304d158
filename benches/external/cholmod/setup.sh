#!/usr/bin/env bash
# Installs CHOLMOD (SuiteSparse 5.12, Debian package libsuitesparse-dev), unpacks
# OpenBLAS next to this script, and builds cholmod_replay. Idempotent.
#
# OpenBLAS: Debian's libsuitesparse-dev pulls in the reference BLAS only. Installing
# libopenblas0-pthread system-wide would switch the libblas.so.3 alternative for every
# program on the machine, so the package is only downloaded (apt-get download) and
# unpacked into .openblas/; run.sh puts it first on LD_LIBRARY_PATH for its own runs.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
sudo_=""
[ "$(id -u)" -ne 0 ] && sudo_="sudo"
if ! dpkg -s libsuitesparse-dev >/dev/null 2>&1; then
    $sudo_ apt-get update
    DEBIAN_FRONTEND=noninteractive $sudo_ apt-get install -y --no-install-recommends libsuitesparse-dev
fi
dpkg -s libsuitesparse-dev | sed -n 's/^Version: /libsuitesparse-dev /p'
ob="$here/.openblas/usr/lib/x86_64-linux-gnu/openblas-pthread"
if [ ! -e "$ob/libblas.so.3" ]; then
    tmp="$(mktemp -d)"
    chmod 755 "$tmp"  # readable by apt's _apt user
    (cd "$tmp" && apt-get download libopenblas0-pthread)
    dpkg-deb -x "$tmp"/libopenblas0-pthread_*.deb "$here/.openblas"
    ls "$tmp"/libopenblas0-pthread_*.deb | sed 's|.*/||' > "$here/.openblas/VERSION"
    rm -rf "$tmp"
fi
echo "OpenBLAS: $(cat "$here/.openblas/VERSION") in $ob"
nice -n 10 make -C "$here" --no-print-directory
