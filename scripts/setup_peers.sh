#!/usr/bin/env bash
# Creates .venv-peers: the environment of `pso-ik-bench peers`, .venv-core's packages plus this
# package's "peers" extra (pytracik, roboticstoolbox-python, ikpy, pyswarms, coal, placo).
# ROS-free.
# Idempotent: a re-run with nothing changed returns at once.
set -euo pipefail
VENV_NAME=.venv-peers EXTRA=peers \
  CHECK="import pso_ik_ros.bench.peers, pytracik, roboticstoolbox, ikpy.chain, pyswarms, coal, placo" \
  exec bash "$(dirname "${BASH_SOURCE[0]}")/setup_core.sh"
