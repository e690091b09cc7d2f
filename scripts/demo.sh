#!/usr/bin/env bash
# The main job: set up if needed (the venv, then the compiled kernels, with progress), start the
# pso_ik node with the SIA20D and a mock joint_trajectory_controller, plan the paper's square
# from where the arm is, execute it through the controller and print what the arm did. Extra
# args go to the demo (e.g. --robot sda20d, --preset paper).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
cd "$ROOT"
bash scripts/setup_ros.sh
echo "[demo] compiled kernels (a fresh install compiles them once, with progress; later a load)"
.venv/bin/python -m pso_ik_ros.core.warmup
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((1 + $$ % 100))}
exec .venv/bin/python -m pso_ik_ros.demo "$@"
