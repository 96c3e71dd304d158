#!/usr/bin/env bash
# Creates benches/external/.venv and installs the pinned numpy, scipy and pyamg into it.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
python3 -m venv "$here/.venv"
"$here/.venv/bin/python" -m pip install --quiet --upgrade pip
"$here/.venv/bin/python" -m pip install --quiet -r "$here/requirements.txt"
"$here/.venv/bin/python" -c 'import numpy, scipy, pyamg; print("numpy", numpy.__version__, "scipy", scipy.__version__, "pyamg", pyamg.__version__)'
