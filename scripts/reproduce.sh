#!/usr/bin/env bash
# Regenerates every generated page under docs/ (each one's first line is the command that wrote
# it) and every figure: the paper's tables and sweeps, peers, modes, paths, collision distances,
# avoidance, the robot in the loop, latency, stress, the first start, trajectory timing, and the
# parameter tables. Not docs/demo-output.md: that is the demo's output on a fresh clone, captured
# from CI (`CI=true bash .ci/run`); nor docs/speed-before-after.md: a comparison of two commits,
# `bash scripts/speed_before_after.sh REV`. Run it on a quiet machine: the times are wall-clock.
#
# Time: the pages record 691 s (about 12 minutes) of it, the sum of peers.md's, modes.md's,
# paths.md's, tolerances.md's and dual.md's "Run time" lines (60 + 100 + 28 + 260 + 56 s), the
# stress pages' wall times (17 + 43 + 13 s), cold-start.md's four processes (74 s) and the
# per-run times of results-*.md and sweep/ (40 s).
# On top of that, unmeasured: setting up the three venvs on a first run and compiling the kernels
# once (45 s in docs/demo-output.md), and the pages that record no run time: loop.md, latency.md,
# latency-timeout.md, avoidance.md, collision-distances.md, breakdown.md (about 2 minutes),
# timing-comparison.md,
# random-poses-*.md, the plots, and the start-up of every node the ROS benches launch.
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
# Cartesian paths: the planner against greedy tracking.
$B paths --no-progress --output docs/paths.md
# The first start: kernels compiled in fresh processes, each with its own empty numba cache.
.venv-core/bin/python scripts/cold_start.py --robot sda20d --output docs/cold-start.md > /dev/null
# Trajectory timing: our compiled TOPP-RA against toppra, ruckig (the version docs/timing.md
# describes) and our numpy spline.
.venv-core/bin/pip install -q ruckig==0.19.4
.venv-core/bin/python scripts/compare_timing.py --output docs/timing-comparison.md > /dev/null
# Against the peers (TRAC-IK, Robotics Toolbox ik_LM, ikpy, pyswarms) on the same targets, in one run.
bash scripts/setup_peers.sh
.venv-peers/bin/pso-ik-bench peers --no-progress --output docs/peers.md --plot docs/figures/peers.png
# Redundancy modes against TRAC-IK's solve types, same targets, seeds and budgets.
.venv-peers/bin/pso-ik-bench modes --no-progress --output docs/modes.md --plot docs/figures/modes.png
# Semi-constrained goals: single poses (free spin, cone) against TRAC-IK fixed and over a spin
# grid and ik_LM's mask; seams and box scenes free against fixed, and a Descartes-style grid.
.venv-peers/bin/pso-ik-bench tolerances --no-progress --output docs/tolerances.md
# The whole SDA20D as one 15-DOF tree (issue 24): 1000 dual targets, ours against placo and the
# per-arm workaround (our IkSolver, TRAC-IK), and 40 carried-object paths by plan_dual_path (56 s).
.venv-peers/bin/pso-ik-bench dual --no-progress --output docs/dual.md
# Our capsule distances against coal on the same primitives.
.venv-peers/bin/pso-ik-bench collision --output docs/collision-distances.md
# Through the node over DDS (the ROS venv), on loopback, in a domain of this run's own.
bash scripts/setup_ros.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((1 + $$ % 100))}
# Collision avoidance off against on: 500 targets a row, paths around a box, 200 requests.
.venv/bin/pso-ik-bench avoidance --node 200 --output docs/avoidance.md
# First start, Path to controller and tracking, with the mock controller.
.venv/bin/pso-ik-bench loop --output docs/loop.md
# SolveIK round trips against an rclpy echo server; then a 10 ms timeout against its floor.
.venv/bin/pso-ik-latency --robot all --output docs/latency.md > /dev/null
.venv/bin/pso-ik-latency --robot all --targets 50 --hard 20 --timeout 0.01 --path-poses 0 --output docs/latency-timeout.md > /dev/null
# A ~/plan_path call's round trip split into its stages, beside the same stages in process (issue
# 26): the paper's square of 100, 1000 and 5000 poses, 9 calls each.
.venv/bin/pso-ik-bench breakdown --output docs/breakdown.md > /dev/null
# ... and with the main node on rclpy's SingleThreadedExecutor (the executor parameter)
.venv/bin/pso-ik-bench breakdown --executor single_threaded --output docs/breakdown-single-threaded.md > /dev/null
# Fuzzed input, load and memory (each starts its own node, exits non-zero on a crash or a lost
# or wrong answer).
.venv/bin/pso-ik-stress --seed 0 --output docs/stress-fuzz.md fuzz --requests 10000 --paths 500
.venv/bin/pso-ik-stress --seed 0 --output docs/stress-load.md load --clients 4 --requests 500 --path-poses 2000
.venv/bin/pso-ik-stress --seed 0 --output docs/stress-memory.md memory --solves 10000
# The parameter tables (docs/parameters.md and README.md's) from pso_ik_ros/params.py.
.venv/bin/python -m pso_ik_ros.params --update
# What ~/collision_markers holds, drawn offline (the SDA20D at home, a table and a ball).
.venv/bin/python scripts/render_collision_markers.py docs/figures/collision_markers.png
