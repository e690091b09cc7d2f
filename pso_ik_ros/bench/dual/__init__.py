"""pso-ik-bench dual: the whole SDA20D (torso + both arms, 15 joints) against placo and the
per-arm workaround (issue 24).

Targets: every tip's pose (``arm_right_tool0``, ``arm_left_tool0``) at a random 15-DOF
configuration in the limits (collision-free when a collision model is given); each target has
its own seed, another random configuration, the same for every solver; the solvers take turns
per target in a seeded random order, each solving two untimed targets first.

The solvers, each with the same budget per dual solve (``--budget``, default 20 ms):
- **ours**: ``core.multi.MultiIkSolver.solve(MultiGoals(tips=(TipGoal(tip, target), ...)),
  seed=)`` on the tree (issue 24's contract);
- **placo**: its ``KinematicsSolver`` on the tree's URDF, a frame task on each tip, joint
  limits on, one QP step (``solve(True)``) after another from the seed until both tips are
  within the tolerances by its own FK, 100 steps or the budget;
- **per-arm-ours** / **per-arm-trac-ik**, the workaround users report: the torso fixed at the
  seed, each arm solved alone as a 7-DOF chain in the torso frame (our IkSolver, default preset
  / TRAC-IK Speed on that chain's URDF) in half the budget each, the two arm answers merged.

Every solver's own FK is checked against ours at 5 random configurations (an FK more than
1e-9 off excludes it). Every answer is judged by OUR FK on both tips: success inside our joint
limits and within 1e-6 m and 1e-5 rad (geodesic) on every tip. Times: wall clock
(time.perf_counter) around each call, the merge included.

The modules: :mod:`.cases` (the tree, targets and seeds), :mod:`.solvers` (the adaptors),
:mod:`.measure` (the run and the judge), :mod:`.urdf` (the tree's URDF, until
``core.urdf.urdf_from_tree``), :mod:`.carry` (the carried object), :mod:`.report`; this one
is the command line.
"""
from __future__ import annotations

import argparse
import sys
import time

from ..common import emit, names
from . import carry
from .carry import CarryCase, CarryResult, CarryRun, carry_cases, judge_path, run_carry
from .cases import DualCases, dual_cases, dual_tree
from .measure import DualRow, judge, run_benchmark
from .report import done_when, markdown
from .solvers import BUDGET, FACTORIES, SOLVERS, DualPeer, multi_solver
from .urdf import arm_beyond_trunk, torso_transform, tree_urdf

__all__ = ["main", "carry", "CarryCase", "CarryResult", "CarryRun", "carry_cases", "judge_path",
           "run_carry", "DualCases", "dual_cases", "dual_tree", "DualRow", "judge",
           "run_benchmark", "done_when", "markdown", "BUDGET", "FACTORIES", "SOLVERS",
           "DualPeer", "multi_solver", "arm_beyond_trunk", "torso_transform", "tree_urdf"]

NO_COLLISION_MODEL = ("none: the tree's collision model (issue 24, H1) is not in this tree yet; "
                      "targets are not checked for collisions and no clearance is reported.")


def collision_model(tree):
    """The tree's collision model (anything with ``.clearance(Q)`` and ``.describe(q)``) and a
    line saying which; (None, why) while there is none."""
    try:
        from ...core.collision import tree_collision_model
    except ImportError:
        return None, NO_COLLISION_MODEL
    model = tree_collision_model(tree)
    return model, f"{type(model).__name__} (core.collision.tree_collision_model)."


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
        collision_model(tree)
    rows, setups, _ = run_benchmark(tree, args.targets, args.seed, solvers, 1e-3 * args.budget,
                                    model, progress=not args.no_progress)
    paths = run_carry(tree, args.paths, args.seed, model, waypoints=args.waypoints) \
        if args.paths else None
    emit(markdown(command, __doc__.split("\n", 2)[2], rows, setups,
                  time.perf_counter() - started, note, paths, carry.__doc__), args.output)
    return 0
