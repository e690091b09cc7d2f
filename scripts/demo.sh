#!/usr/bin/env bash
# The main job: set up if needed, start the pso_ik node with the SIA20D, send the paper's square
# as a nav_msgs/Path and print the JointTrajectory that comes back. Extra args go to the demo
# (e.g. --robot sda20d, --preset paper).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
cd "$ROOT"
bash scripts/setup_ros.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((1 + $$ % 100))}
exec .venv/bin/python -m pso_ik_ros.demo "$@"
