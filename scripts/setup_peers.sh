#!/usr/bin/env bash
# Creates .venv-peers: the environment of `pso-ik-bench peers` (numpy, PyYAML, matplotlib, tqdm,
# pytest, this package in editable mode, and its "peers" extra: pytracik, roboticstoolbox-python,
# ikpy, pyswarms). ROS-free. Idempotent: a re-run with nothing changed returns at once.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
VENV="$ROOT/.venv-peers"
PYTHON=${PYTHON:-python3}
PACKAGES=(numpy pyyaml matplotlib tqdm pytest)
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE

stamp_value=$( { printf '%s\n' "${PACKAGES[@]}"; cat "$ROOT/setup.py" "$ROOT/setup.cfg";
                 cd "$ROOT" && find pso_ik_ros -name __init__.py | LC_ALL=C sort; } | sha256sum | cut -d' ' -f1)
if [ "$(cat "$VENV/.setup-stamp" 2>/dev/null)" = "$stamp_value" ] && [ -x "$VENV/bin/python" ]; then
  exit 0
fi
echo "[setup_peers] creating $VENV"
[ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
# (this machine's pip config names missing local indexes: drop that noise)
"$VENV/bin/python" -m pip install -q "${PACKAGES[@]}" 2>&1 | { grep -v "^WARNING: Location '.*' is ignored" || true; }
"$VENV/bin/python" -m pip install -q -e "$ROOT[peers]" 2>&1 | { grep -v "^WARNING: Location '.*' is ignored" || true; }
"$VENV/bin/python" -c "import pso_ik_ros.peers, pytracik, roboticstoolbox, ikpy.chain, pyswarms"
echo "$stamp_value" > "$VENV/.setup-stamp"
echo "[setup_peers] ready: $VENV"
