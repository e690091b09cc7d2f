"""pso-ik-bench dual: the whole SDA20D (torso + both arms, 15 joints) against placo and the
per-arm workaround (issue 24).

The robot: the built-in ``sda20d_dual`` (``load_robot``), its own collision model
(``load_collision_model(tree, "sda20d_dual")``: arm to arm, arm to torso and base).
Targets: both tips' poses (``arm_right_tool0``, ``arm_left_tool0``) at a random 15-DOF
configuration in the limits with a clearance of at least 0.01 m by that model (the node's
collision margin); each target has its own seed, another such configuration, the same for
every solver; the solvers take turns per target in a seeded random order, each solving two
untimed targets first.

The solvers, each with the same budget per dual solve (``--budget``, default 20 ms):
- **ours**: ``core.multi.MultiIkSolver(tree, collision=model, collision_margin=0.01)``, one
  ``solve(MultiGoals(tips=(TipGoal(tip, target), ...)), seed=)`` (speed mode);
- **placo**: its ``KinematicsSolver`` on the tree's URDF (``core.urdf.urdf_from_tree``), a
  frame task on each tip, joint limits on, one QP step (``solve(True)``) after another from
  the seed until both tips are within the tolerances by its own FK, 100 steps or the budget;
  no collision avoidance;
- **per-arm-ours** / **per-arm-trac-ik**, the workaround users report: the torso fixed at the
  seed, each arm solved alone as a 7-DOF chain in the torso frame (our IkSolver, default preset,
  no collision model / TRAC-IK Speed on that chain's URDF) in half the budget each, the two
  arm answers merged.

Every solver's own FK is checked against ours at 5 random configurations (an FK more than
1e-9 off excludes it). Every answer is judged by OUR FK on both tips: success inside our joint
limits and within 1e-6 m and 1e-5 rad (geodesic) on every tip. Clearance: of every answer by
our collision model; an answer at clearance <= 0 is in collision (counted, whether solved or
not; "solved and clear" also needs clearance > 0). Times: wall clock (time.perf_counter)
around each call, the merge included.

The modules: :mod:`.cases` (the tree, its collision model, targets and seeds),
:mod:`.solvers` (the adaptors), :mod:`.measure` (the run and the judge), :mod:`.urdf` (the
per-arm workaround's arms), :mod:`.carry` (the carried object), :mod:`.report`; this one is
the command line.
"""
from __future__ import annotations

import argparse
import sys
import time

from ..common import emit, names
from . import carry
from .carry import CarryCase, CarryResult, CarryRun, carry_cases, judge_path, run_carry
from .cases import DualCases, dual_cases, dual_collision_model, dual_tree
from .measure import DualRow, judge, run_benchmark
from .report import done_when, markdown
from .solvers import BUDGET, FACTORIES, SOLVERS, DualPeer, multi_solver
from .urdf import arm_beyond_trunk, torso_transform, urdf_from_tree

__all__ = ["main", "carry", "CarryCase", "CarryResult", "CarryRun", "carry_cases", "judge_path",
           "run_carry", "DualCases", "dual_cases", "dual_tree", "DualRow", "judge",
           "run_benchmark", "done_when", "markdown", "BUDGET", "FACTORIES", "SOLVERS",
           "DualPeer", "dual_collision_model", "multi_solver", "arm_beyond_trunk",
           "torso_transform", "urdf_from_tree"]

def carry_progress(kind: str, done: int, total: int) -> None:
    print(f"\rcarried object: {done}/{total} paths ({kind})", end="\n" if done == total else "",
          file=sys.stderr, flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso-ik-bench dual", description=__doc__.split("\n")[0])
    parser.add_argument("--targets", type=int, default=1000, help="dual targets (default 1000)")
    parser.add_argument("--paths", type=int, default=20,
                        help="carried-object paths per kind, line and arc (default 20; 0: none)")
    parser.add_argument("--waypoints", type=int, default=carry.WAYPOINTS,
                        help=f"waypoints per carried-object path (default {carry.WAYPOINTS})")
    parser.add_argument("--budget", type=float, default=1e3 * BUDGET,
                        help=f"time budget per dual solve [ms] (default {1e3 * BUDGET:g})")
    parser.add_argument("--solvers", default=",".join(SOLVERS),
                        help=f"comma-separated from: {', '.join(SOLVERS)}")
    parser.add_argument("--no-collision", action="store_true",
                        help="no collision model even when one is available")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output", default="docs/dual.md", help="markdown file ('' = none)")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    solvers = names(parser, "solver", args.solvers, SOLVERS, required=True)
    if args.targets < 1 or args.paths < 0 or args.waypoints < 2 or not args.budget > 0:
        parser.error(f"--targets must be >= 1, --paths >= 0, --waypoints >= 2 and --budget > 0, "
                     f"got {args.targets}, {args.paths}, {args.waypoints} and {args.budget}")
    command = "pso-ik-bench dual " + " ".join(sys.argv[1:] if argv is None else argv)
    started = time.perf_counter()
    tree = dual_tree()
    model, note = (None, "none (--no-collision).") if args.no_collision else \
        dual_collision_model(tree)
    rows, setups, _ = run_benchmark(tree, args.targets, args.seed, solvers, 1e-3 * args.budget,
                                    model, progress=not args.no_progress)
    paths = run_carry(tree, args.paths, args.seed, model, waypoints=args.waypoints,
                      progress=None if args.no_progress else carry_progress) \
        if args.paths else None
    emit(markdown(command, __doc__.split("\n", 2)[2], rows, setups,
                  time.perf_counter() - started, note, paths, carry.__doc__), args.output)
    return 0
