#!/usr/bin/env bash
# Sets up whatever is missing (.venv-core without ROS, .venv with ROS 2 Jazzy + the interface
# package), then runs every test: the core's in .venv-core, the node's over real DDS in .venv.
# Usage: scripts/test.sh [pytest args]
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
cd "$ROOT"
bash scripts/setup_core.sh
bash scripts/setup_ros.sh
# Keep DDS on this machine, on a domain of this run's own.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((1 + $$ % 100))}
echo "== core tests (.venv-core: no ROS in the import path)"
.venv-core/bin/python -m pytest test/core "$@"
echo "== node tests (.venv: real rclpy over Fast DDS on loopback, ROS_DOMAIN_ID=$ROS_DOMAIN_ID)"
.venv/bin/python -m pytest test/ros "$@"
