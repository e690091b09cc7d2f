#!/usr/bin/env bash
# Speed before and after a change, in one run on this machine: `pso-ik-bench peers --sets
# random,square --solvers default,trac-ik,rtb-lm`, ROUNDS times, the two trees alternating (each
# first in every other round), then
# scripts/cold_start.py (cold and warm first starts) once for each; a summary page of medians
# and after/before ratios (scripts/speed_summary.py).
#
#     bash scripts/speed_before_after.sh REV [ROUNDS] [OUTPUT]
#
# REV: the commit to compare with (checked out in a temporary worktree); the "after" tree is
# this checkout as it is. ROUNDS: 6. OUTPUT: docs/speed-before-after.md. Needs .venv-peers
# (scripts/setup_peers.sh); both trees run in it, the before tree first on PYTHONPATH. Each
# tree's kernels are compiled first (python -m pso_ik_ros.core.warmup), so no round compiles.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
REV=${1:?usage: speed_before_after.sh REV [ROUNDS] [OUTPUT]}
ROUNDS=${2:-6}
OUTPUT=${3:-docs/speed-before-after.md}
PY="$ROOT/.venv-peers/bin/python"
[ -x "$PY" ] || bash "$ROOT/scripts/setup_peers.sh"
WORK=$(mktemp -d)
BEFORE="$WORK/before"
trap 'git -C "$ROOT" worktree remove --force "$BEFORE" >/dev/null 2>&1 || true; rm -rf "$WORK"' EXIT
git -C "$ROOT" worktree add -q --detach "$BEFORE" "$REV"
cd "$ROOT"
began=$(date +%s)
run() {   # run TREE_DIR ARGS...: python in that tree, its package first on the path
  local dir=$1; shift
  (cd "$dir" && PYTHONPATH="$dir" "$PY" "$@")
}
for tree in "$BEFORE" "$ROOT"; do
  echo "[speed] compiling the kernels of $tree"
  run "$tree" -m pso_ik_ros.core.warmup > /dev/null
done
for i in $(seq 1 "$ROUNDS"); do
  # ABBA: odd rounds run the before tree first, even rounds the after tree, so that a bias of
  # the order (the second of two runs is slower or faster) falls on both trees alike
  order="before after"; [ $((i % 2)) = 0 ] && order="after before"
  for side in $order; do
    dir=$ROOT; [ "$side" = before ] && dir=$BEFORE
    echo "[speed] round $i/$ROUNDS: $side (load $(cut -d' ' -f1 /proc/loadavg))"
    run "$dir" -m pso_ik_ros.bench peers --sets random,square \
      --solvers default,trac-ik,rtb-lm --output "$WORK/peers-$side-$i.md" --plot '' \
      --no-progress > /dev/null
  done
done
for side in before after; do
  dir=$ROOT; [ "$side" = before ] && dir=$BEFORE
  echo "[speed] cold and warm first starts: $side"
  run "$dir" scripts/cold_start.py --robot sda20d > "$WORK/cold-$side.md"
done
"$PY" "$ROOT/scripts/speed_summary.py" "$WORK" --before "$(git -C "$ROOT" rev-parse --short "$REV")" \
  --after "$(git -C "$ROOT" rev-parse --short HEAD)$(git -C "$ROOT" diff --quiet HEAD || echo '+changes')" \
  --command "bash scripts/speed_before_after.sh $REV $ROUNDS $OUTPUT" \
  --seconds $(( $(date +%s) - began )) --output "$OUTPUT"
echo "[speed] wrote $OUTPUT"
