#!/usr/bin/env bash
# Build the isolated pyoomph environment for the cross-check (GPL-3; never imported by bifurc).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
py="${PYTHON:-python3}"
if [ ! -x "$here/.venv/bin/python" ]; then
  "$py" -m venv "$here/.venv"
fi
"$here/.venv/bin/python" -m pip install --upgrade pip
"$here/.venv/bin/python" -m pip install pyoomph numpy scipy
"$here/.venv/bin/python" -c "import pyoomph; print('pyoomph', getattr(pyoomph,'__version__','?'))"
touch "$here/.venv/.crosscheck-stamp"
