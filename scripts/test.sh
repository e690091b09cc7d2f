#!/usr/bin/env bash
# Sets up what is missing, then runs every test. Usage: scripts/test.sh [pytest args]
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
cd "$ROOT"
bash scripts/setup_core.sh
echo "== core tests (no ROS in the import path: .venv-core)"
.venv-core/bin/python -m pytest test/core "$@"
