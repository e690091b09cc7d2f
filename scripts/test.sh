#!/usr/bin/env bash
# Sets up whatever is missing (.venv-core without ROS, .venv with ROS 2 Jazzy + the interface
# package), then runs ruff and every test: the core's and the ROS-free benches' in .venv-core,
# the node's and the ROS benches' over real DDS in .venv.
# Usage: scripts/test.sh [pytest args]
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
cd "$ROOT"
bash scripts/setup_core.sh
bash scripts/setup_ros.sh
# Keep DDS on this machine, on a domain of this run's own.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((1 + $$ % 100))}
# Compile the numba kernels once (about 45 s after a fresh clone; a cache load, under 2 s, after
# that): both venvs and every node the tests start then load them from
# pso_ik_ros/core/kernels/__pycache__.
echo "== ruff (configuration: ruff.toml)"
.venv-core/bin/ruff check "$ROOT"
echo "== compiled kernels"
.venv-core/bin/python -m pso_ik_ros.core.warmup
echo "== core tests and ROS-free bench tests (.venv-core: no ROS in the import path)"
.venv-core/bin/python -m pytest test/core test/bench/core "$@"
echo "== node tests (.venv: real rclpy over Fast DDS on loopback, ROS_DOMAIN_ID=$ROS_DOMAIN_ID)"
.venv/bin/python -m pytest test/ros "$@"
# A run of its own: its conftest reuses test/ros's fixtures, and rclpy initialises once a run.
echo "== ROS bench tests (.venv, the same DDS set-up)"
.venv/bin/python -m pytest test/bench/ros "$@"
