#!/usr/bin/env bash
# Creates .venv-core: the ROS-free environment (numpy, PyYAML, matplotlib, tqdm, toppra, pytest) with
# this package installed in editable mode. The core tests run here, with no ROS importable.
# Idempotent: a re-run with nothing changed returns in well under a second.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
VENV="$ROOT/.venv-core"
PYTHON=${PYTHON:-python3}
PACKAGES=(numpy pyyaml matplotlib tqdm toppra pytest)
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE

# What the install depends on: the package list, the setup files and the Python packages' layout.
stamp_value=$( { printf '%s\n' "${PACKAGES[@]}"; cat "$ROOT/setup.py" "$ROOT/setup.cfg";
                 cd "$ROOT" && find pso_ik_ros -name __init__.py | LC_ALL=C sort; } | sha256sum | cut -d' ' -f1)
if [ "$(cat "$VENV/.setup-stamp" 2>/dev/null)" = "$stamp_value" ] && [ -x "$VENV/bin/python" ]; then
  exit 0
fi
echo "[setup_core] creating $VENV"
[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
# (this machine's pip config names missing local indexes: drop that noise)
"$VENV/bin/python" -m pip install -q "${PACKAGES[@]}" 2>&1 | { grep -v "^WARNING: Location '.*' is ignored" || true; }
"$VENV/bin/python" -m pip install -q --no-deps -e "$ROOT" 2>&1 | { grep -v "^WARNING: Location '.*' is ignored" || true; }
"$VENV/bin/python" -c "import pso_ik_ros.core, matplotlib, tqdm, pytest" 
echo "$stamp_value" > "$VENV/.setup-stamp"
echo "[setup_core] ready: $VENV"
