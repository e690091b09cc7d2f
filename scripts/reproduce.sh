#!/usr/bin/env bash
# Regenerates every table and figure under docs/ (about 17 minutes on 2 cores). Run it on a quiet
# machine: the times are wall-clock.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
cd "$ROOT"
bash scripts/setup_core.sh
B=.venv-core/bin/pso-ik-bench
rm -rf docs/figures docs/sweep
# The paper's experiment: 30 runs of the square, both robots, both objectives (Tables 3-10).
$B --all --preset paper --runs 30 --seed 0 --plots docs/figures --output docs/results-paper.md
# Ours, on the same square, at the solver's own success test (1 um, 1e-5 rad).
$B --all --preset default --runs 30 --seed 0 --plots docs/figures --output docs/results-default.md --tolerances 1e-6 1e-5
# Single poses with no seed: the swarm's own work.
$B --all --preset paper --random-poses 100 --seed 0 --objective quaternion --output docs/random-poses-paper.md
$B --all --preset default --random-poses 100 --seed 0 --output docs/random-poses-default.md --tolerances 1e-6 1e-5
# The desired error is not in the paper: what it does to generations and errors.
for e in 1.0 0.1 0.01 0.001; do
  $B --robot sia20d --preset paper --runs 5 --seed 100 --desired-error "$e" --no-progress \
     --output "docs/sweep/desired-error-$e.md" > /dev/null
done
# Readings of the text other than the literal one (none of them is the paper preset).
$B --robot sia20d --preset paper --runs 5 --seed 100 --set inertia_min=0.0 --no-progress --output docs/sweep/reading-w-floor-0.md > /dev/null
$B --robot sia20d --preset paper --runs 5 --seed 100 --set inertia_min=0.4 --no-progress --output docs/sweep/reading-w-floor-0.4.md > /dev/null
$B --robot sia20d --preset paper --runs 5 --seed 100 --set random_coefficients=scalar --no-progress --output docs/sweep/reading-scalar-r.md > /dev/null
# Against the peers (TRAC-IK, Robotics Toolbox ik_LM, ikpy, pyswarms) on the same targets, in one run.
bash scripts/setup_peers.sh
.venv-peers/bin/pso-ik-bench peers --no-progress --output docs/peers.md --plot docs/figures/peers.png
# Redundancy modes against TRAC-IK's solve types, same targets, seeds and budgets (about 2 min).
.venv-peers/bin/pso-ik-bench modes --no-progress --output docs/modes.md --plot docs/figures/modes.png
# Cartesian paths: the planner against greedy tracking.
$B paths --no-progress --output docs/paths.md
# Our capsule distances against coal on the same primitives.
.venv-peers/bin/pso-ik-bench collision --output docs/collision-distances.md
# Collision avoidance off against on: 500 targets a row, paths around a box, and 200 requests
# through the node over DDS (the ROS venv).
bash scripts/setup_ros.sh
.venv/bin/pso-ik-bench avoidance --node 200 --output docs/avoidance.md
.venv/bin/pso-ik-bench loop --output docs/loop.md
# What ~/collision_markers holds, drawn offline (the SDA20D at home, a table and a ball).
.venv/bin/python scripts/render_collision_markers.py docs/figures/collision_markers.png
