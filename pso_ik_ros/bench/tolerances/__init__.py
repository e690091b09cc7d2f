"""pso-ik-bench tolerances: semi-constrained goals (issue 23), ours against TRAC-IK and ik_LM.

Single poses, on both robots, in one run. Two sets of targets per robot, each with a solution
inside its tolerance by construction: the tool pose of a random configuration in the limits,
then spun about the tool's z axis by a random angle in [-pi, pi) (**free-spin**: tolerance
`PoseTolerance.free_spin()`, the position and the tilt fixed), or tilted by up to 5° about a
random axis in the tool's x-y plane and offset by up to 1 mm on each axis (**cone**: tolerance
`PoseTolerance(position=(1e-3,) * 3, cone=5°)`, no spin added). Each target has its own seed, a
random configuration in the limits from a stream of its own, the same for every solver; the
solvers take turns per target in a seeded random order.

The solvers, each with the peers bench's budget of 5 ms per solve (TRAC-IK's default), each
solving one untimed pose (home) first:
- **ours-tolerance**: `IkSolver.solve(target, seed=, tolerance=)`, the default preset;
- **ours-fixed**: the same solver at the exact target (no tolerance);
- **trac-ik-fixed**: TRAC-IK (pytracik, Speed, eps 1e-6/√3 per twist component) at the exact
  target; the registry's pytracik takes no bounds;
- **trac-ik-grid**, Descartes' way: the target spun about its z axis by 360°/N steps
  (N = `--spin-grid`), solved in turn from the same seed until TRAC-IK reports an answer; its
  time per target is the sum up to that answer (all N when none answers). All N are solved,
  to time the worst case as well. Every spin of the target is inside both tolerances;
- **ik-lm-mask-base**: Robotics Toolbox `ik_LM` (tol E < 5e-13, as the peers bench) with
  `mask` (1, 1, 1, 1, 1, 0). Its error e = (p_target - p, rotation vector of R_target R^T) is
  in the BASE frame, so the mask frees the rotation about the base's z axis: the target turned
  about the base's z (its position fixed), which is the free spin only where the target's z
  axis is along the base's z;
- **ik-lm-mask-target**: the same mask in the target's frame, which expresses the free spin
  exactly: each solve runs on the chain with the constant rotation R_target^T put before its
  base (built per solve, its time included), so e is in the target's frame.
  No mask expresses a cone or a 1 mm box (a weight frees or fixes a component, none bounds
  it): ik_LM has no cone rows.

Every answer is judged by our FK against the set's tolerance: the distance outside its box [m]
and outside its rotation bounds or cone [rad] (`core.local.region_errors`); success: inside
to 1e-6 m and 1e-5 rad and inside our joint limits. The fixed solvers are judged in the same
tolerance (their exact pose is inside it). Times: wall clock (time.perf_counter) around each
call. "Outside": the distance outside the tolerance, median / max over the solved answers, and
over every answer with joints.

Paths (`--sets paths`): seam paths planned at the fixed spin and with it free, the
Descartes-style spin grid on the same seams, and the avoidance bench's box scenes; see the
paths section.

The modules: :mod:`.cases` (targets, seeds and seams), :mod:`.measure` (the single-pose solvers
and the timed run; the adaptors are the peers bench's), :mod:`.report`, :mod:`.planning` (the
paths part and its checks), :mod:`.paths_report`; this one is the command line.
"""
from __future__ import annotations

import argparse
import sys
import time

from ..common import ROBOTS, emit, names
from . import planning
from .cases import (CONE_ANGLE, CONE_BOX, POSE_SETS, SEAM_FAMILIES, SETS, TOLERANCES, Cases,
                    Seam, pose_cases, seam_case, seam_poses)
from .measure import SOLVERS, SPIN_GRID, SpinGrid, ToleranceRow, run_benchmark
from .planning import PLANNERS, PathsRun, edge_errors, grid_plan, point_errors, run_paths
from .report import done_when, markdown

__all__ = ["main", "CONE_ANGLE", "CONE_BOX", "POSE_SETS", "SEAM_FAMILIES", "SETS",
           "TOLERANCES", "Cases", "Seam", "pose_cases", "seam_case", "seam_poses", "SOLVERS",
           "SPIN_GRID", "SpinGrid", "ToleranceRow", "run_benchmark", "done_when", "markdown",
           "planning", "PLANNERS", "PathsRun", "edge_errors", "grid_plan", "point_errors",
           "run_paths"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso-ik-bench tolerances",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--targets", type=int, default=1000,
                        help="targets per robot and pose set (default 1000)")
    parser.add_argument("--spin-grid", type=int, default=SPIN_GRID,
                        help=f"spin angles of TRAC-IK's grid (default {SPIN_GRID}: every 10°)")
    parser.add_argument("--robots", default=",".join(ROBOTS), help="comma-separated")
    parser.add_argument("--sets", default=",".join(SETS),
                        help=f"comma-separated from: {', '.join(SETS)}")
    parser.add_argument("--seams", type=int, default=40,
                        help="seam paths per family and robot (default 40)")
    parser.add_argument("--grid-seams", type=int, default=20,
                        help="of those, the first this many also planned by the Descartes-style "
                             "grid (default 20)")
    parser.add_argument("--memory-seams", type=int, default=2,
                        help="of those, the first this many planned again under tracemalloc, "
                             "ours free and the grid (default 2)")
    parser.add_argument("--grid-solutions", type=int, default=planning.GRID_SOLUTIONS,
                        help="solutions per spun pose of the grid (default "
                             f"{planning.GRID_SOLUTIONS})")
    parser.add_argument("--boxes", type=int, default=40,
                        help="box scenes per robot (default 40, the avoidance bench's)")
    parser.add_argument("--solvers", default=",".join(SOLVERS),
                        help=f"comma-separated from: {', '.join(SOLVERS)}")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output", default="docs/tolerances.md",
                        help="markdown file ('' = none)")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    robots = names(parser, "robot", args.robots, ROBOTS, required=True)
    sets = names(parser, "set", args.sets, SETS, required=True)
    solvers = names(parser, "solver", args.solvers, SOLVERS, required=True)
    if args.targets < 1 or args.spin_grid < 1 or args.seams < 1 or args.grid_solutions < 1:
        parser.error(f"--targets, --spin-grid, --seams and --grid-solutions must be >= 1, got "
                     f"{args.targets}, {args.spin_grid}, {args.seams} and "
                     f"{args.grid_solutions}")
    if min(args.grid_seams, args.memory_seams, args.boxes) < 0:
        parser.error(f"--grid-seams, --memory-seams and --boxes must be >= 0, got "
                     f"{args.grid_seams}, {args.memory_seams} and {args.boxes}")
    command = "pso-ik-bench tolerances " + " ".join(sys.argv[1:] if argv is None else argv)
    started = time.perf_counter()
    rows, setups = [], []
    if "poses" in sets:
        rows, setups, _ = run_benchmark(robots, POSE_SETS, args.targets, args.spin_grid,
                                        args.seed, solvers, progress=not args.no_progress)
    paths = None
    if "paths" in sets:
        paths = run_paths(robots, args.seams, args.grid_seams, args.memory_seams, args.boxes,
                          args.spin_grid, args.grid_solutions, args.seed,
                          progress=not args.no_progress)
    emit(markdown(command, __doc__.split("\n", 2)[2], rows, setups, args.spin_grid,
                  time.perf_counter() - started, paths, planning.__doc__), args.output)
    return 0
