#!/usr/bin/env bash
# Regenerates every table and figure under docs/ (about 15 minutes on 2 cores).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
cd "$ROOT"
bash scripts/setup_core.sh
B=.venv-core/bin/pso-ik-bench
$B --all --preset paper --runs 30 --seed 0 --plots docs/figures --output docs/results-paper.md
$B --all --preset default --runs 30 --seed 0 --plots docs/figures --output docs/results-default.md
# The desired error is not in the paper: what it does to generations and errors.
for e in 1.0 0.1 0.01 0.001; do
  $B --robot sia20d --preset paper --runs 5 --seed 100 --desired-error "$e" --no-progress \
     --output "docs/sweep/desired-error-$e.md" > /dev/null
done
# Readings of the text that are not the literal one (not the paper preset).
$B --robot sia20d --preset paper --runs 5 --seed 100 --set inertia_min=0.0 --no-progress --output docs/sweep/reading-w-floor-0.md > /dev/null
$B --robot sia20d --preset paper --runs 5 --seed 100 --set inertia_min=0.4 --no-progress --output docs/sweep/reading-w-floor-0.4.md > /dev/null
$B --robot sia20d --preset paper --runs 5 --seed 100 --set random_coefficients=scalar --no-progress --output docs/sweep/reading-scalar-r.md > /dev/null
