"""Path bench (``pso-ik-bench paths``): the ladder graph, the planner before it, greedy.

The three trackers on the same Cartesian paths.

Per robot, every tracker gets the same cases, start configurations and tolerances (1 µm,
1e-5 rad, the solver's defaults), each its own ``IkSolver(robot, rng=seed, timeout=0.05)``
(default preset):

- **graph**: :func:`pso_ik_ros.core.planner.plan_path`, default ``PlannerParams``;
- **previous**: the planner as it was before the ladder graph (greedy tracking from the
  start; when that fails, 8 distinct solutions of the first pose and of the pose where it
  failed, all tracked at once with a null-space pull away from the limits; the complete branch
  of least joint length plus distance from the start), copied into this benchmark;
- **greedy**: each pose solved by ``IkSolver.solve`` seeded with the previous answer (what
  ``IkSolver.solve_path`` did), ending at the first pose missed.

A path counts as complete for any tracker when it has every pose, each within both tolerances
by our FK and inside the limits, and no joint step exceeds max_joint_step = 0.5 rad (the step
from the start configuration to the first pose is not a path step). Families:

- **constructed**: feasible by construction, the FK of a straight joint-space segment of 80
  poses inside 0.95 x the limits, every joint step at most 0.014 rad (the largest exactly that),
  started from a random configuration (drawn uniformly inside the limits);
- **circle**: a circle of radius 0.08 m, 60 poses, in a random plane through the tool pose of
  a random configuration, started from that configuration.

Tool deviation: the largest distance of the tool from the requested straight segment at
joint-space interpolation points every 0.02 rad (``segment_deviation``), the same measure for
every tracker. Steps, deviations and lengths are over the complete paths; ms per pose over all
paths (a greedy path ends at its first failure). The graph's rungs (``solve_many``, 2 ms each)
and every solve run against the clock, so a loaded machine changes some answers from run to
run, not only the times. ROS-free.
"""
# The modules: .cases (the paths), .trackers and .previous (the three trackers), .measure (every
# tracker on every case, judged and timed), .report (checks and tables); this one is the
# command line, and its docstring's body is the report's description of the method.
from __future__ import annotations

import argparse
import shlex
import sys
import time

from ..common import ROBOTS, emit, load_average, names
from .measure import run
from .report import markdown

__all__ = ["main", "markdown", "run"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso-ik-bench paths",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--robots", default=",".join(ROBOTS), help="comma-separated")
    parser.add_argument("--constructed", type=int, default=200,
                        help="feasible-by-construction paths per robot (200)")
    parser.add_argument("--circles", type=int, default=100, help="circles per robot (100)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output", default="docs/paths.md", help="markdown file ('' = none)")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    robots = names(parser, "robot", args.robots, ROBOTS, required=True)
    if args.constructed < 0 or args.circles < 0:
        parser.error("--constructed and --circles >= 0")
    command = "pso-ik-bench paths " + shlex.join(sys.argv[1:] if argv is None else argv)
    started = time.perf_counter()
    before = load_average()
    results = run(robots, args.constructed, args.circles, args.seed,
                  progress=not args.no_progress)
    load = f"; load average {before} before the run, {load_average()} after"
    text = markdown(results, command.strip(), time.perf_counter() - started, load,
                  __doc__.split("\n", 2)[2].strip())
    emit(text, args.output)
    return 0
