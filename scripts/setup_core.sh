#!/usr/bin/env bash
# Creates .venv-core: the ROS-free environment (numpy, PyYAML, matplotlib, tqdm, toppra, pytest) with
# this package installed in editable mode, and ruff. The core tests run here, with no ROS importable.
# Idempotent: a re-run with nothing changed returns in well under a second.
# The same script makes other ROS-free environments (scripts/setup_peers.sh): VENV_NAME names the
# folder, EXTRA an extra of setup.py installed with its dependencies, CHECK the import that
# proves the environment works.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
VENV_NAME=${VENV_NAME:-.venv-core}
EXTRA=${EXTRA:-}
CHECK=${CHECK:-import pso_ik_ros.core, matplotlib, tqdm, pytest}
VENV="$ROOT/$VENV_NAME"
TAG="setup_${VENV_NAME#.venv-}"
PYTHON=${PYTHON:-python3}
PACKAGES=(numpy pyyaml matplotlib tqdm toppra "numba>=0.60" pytest ruff)
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE

# What the install depends on: the package list, the extra, the setup files and the Python
# packages' layout.
stamp_value=$( { printf '%s\n' "${PACKAGES[@]}" "$EXTRA"; cat "$ROOT/setup.py" "$ROOT/setup.cfg";
                 cd "$ROOT" && find pso_ik_ros -name __init__.py | LC_ALL=C sort; } | sha256sum | cut -d' ' -f1)
if [ "$(cat "$VENV/.setup-stamp" 2>/dev/null)" = "$stamp_value" ] && [ -x "$VENV/bin/python" ]; then
  exit 0
fi
echo "[$TAG] creating $VENV"
[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
# (this machine's pip config names missing local indexes: drop that noise)
quiet_pip() { "$VENV/bin/python" -m pip install -q "$@" 2>&1 | { grep -v "^WARNING: Location '.*' is ignored" || true; }; }
quiet_pip "${PACKAGES[@]}"
if [ -n "$EXTRA" ]; then
  quiet_pip -e "$ROOT[$EXTRA]"
else
  quiet_pip --no-deps -e "$ROOT"
fi
"$VENV/bin/python" -c "$CHECK"
echo "$stamp_value" > "$VENV/.setup-stamp"
echo "[$TAG] ready: $VENV"
