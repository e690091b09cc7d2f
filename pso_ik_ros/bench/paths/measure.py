"""The run: every tracker on every case of every robot, judged the same way (:func:`judge`), then
the paper's square from home and the long square, timed."""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from ...core import IkSolver, load_robot, pose_errors, square_path
from ...core.edges import segment_deviation
from ...core.planner import plan_path
from ...core.warmup import warm_up
from ..common import (ORIENTATION_TOLERANCE, POSITION_TOLERANCE, ROBOTS, median_time,
                      progress_bar)
from .cases import FAMILIES, LONG_SQUARE, Case, circle_case, constructed_case
from .trackers import MAX_JOINT_STEP, TRACKERS, graph, greedy, previous_planner

BUDGET = 0.05                        # [s] per solve
DEVIATION_STEP = 0.02                # [rad] interpolation points of the deviation measure


@dataclass
class Outcome:
    """One tracker on one case."""

    complete: bool
    poses: int                       # solved
    seconds: float
    largest_step: float = math.nan   # [rad]
    deviation: float = math.nan      # [m]
    length: float = math.nan         # [rad]
    note: str = ""
    q: np.ndarray | None = None      # (poses, n) [rad]


def judge(robot, targets, q, seconds, note="") -> Outcome:
    """Complete: every pose, within tolerance by our FK, inside the limits, no step over
    MAX_JOINT_STEP. Steps, deviation and length of whatever was solved (two poses or more)."""
    q = np.asarray(q, dtype=float).reshape(-1, robot.dof)
    out = Outcome(False, len(q), seconds, note=note, q=q)
    if not len(q) or not np.all(np.isfinite(q)):
        return out
    position, angle = pose_errors(targets[:len(q)], robot.fk(q).reshape(-1, 4, 4))
    within = np.all((position <= POSITION_TOLERANCE) & (angle <= ORIENTATION_TOLERANCE))
    if len(q) > 1:
        d = np.diff(q, axis=0)
        out.largest_step = float(np.max(np.abs(d)))
        out.length = float(np.linalg.norm(d, axis=1).sum())
        out.deviation = float(np.max(segment_deviation(robot, q, targets[:len(q)],
                                                       DEVIATION_STEP)))
    out.complete = bool(len(q) == len(targets) and within and np.all(robot.within_limits(q))
                        and not out.largest_step > MAX_JOINT_STEP)
    return out


def run_case(robot, solvers, targets, start, rng) -> dict:
    """Every tracker on one case, in a fixed order."""
    outcomes = {}
    t0 = time.perf_counter()
    q, plan = graph(solvers["graph"], targets, start)
    outcomes["graph"] = judge(robot, targets, q, time.perf_counter() - t0, plan.reason)
    t0 = time.perf_counter()
    q = previous_planner(solvers["previous"], targets, start, rng)
    outcomes["previous"] = judge(robot, targets, q, time.perf_counter() - t0)
    t0 = time.perf_counter()
    q = greedy(solvers["greedy"], targets, start)
    outcomes["greedy"] = judge(robot, targets, q, time.perf_counter() - t0)
    return outcomes


def run(robots=ROBOTS, constructed: int = 200, circles: int = 100, seed: int = 0,
        progress: bool = False) -> dict:
    """Every tracker on every case of every robot; the square from home; the long path."""
    counts = {"constructed": constructed, "circle": circles}
    makers = {"constructed": constructed_case, "circle": circle_case}
    results = {"cases": {}, "square": {}, "long": {}}
    for r, name in enumerate(robots):
        robot = load_robot(name)
        warm_up(robot)
        solvers = {t: IkSolver(robot, rng=seed, timeout=BUDGET) for t in TRACKERS}
        for f, family in enumerate(FAMILIES):
            rng = np.random.default_rng([seed, r, f])
            cases = []
            for k in progress_bar(range(counts[family]), f"{name} {family}", "path", progress):
                targets, start, construction = makers[family](robot, rng)
                case = Case(k, start, construction)
                case.outcomes = run_case(robot, solvers, targets, start,
                                         np.random.default_rng([seed, r, f, k]))
                cases.append(case)
            results["cases"][(name, family)] = cases
        # the paper's square from home: ms per pose, median of 5
        square = square_path(robot.fk(robot.home))
        home = robot.home
        calls = {"graph": lambda: graph(solvers["graph"], square, home),
                 "previous": lambda: previous_planner(solvers["previous"], square, home,
                                                      np.random.default_rng(seed)),
                 "greedy": lambda: greedy(solvers["greedy"], square, home)}
        results["square"][name] = {
            t: (1e3 * median_time(call, 5) / len(square),
                judge(robot, square, np.asarray(_q(call())), 0.0).complete)
            for t, call in calls.items()}
        # a 2000-pose square: the graph's plan time, median of 3
        long = square_path(robot.fk(robot.home), **LONG_SQUARE)
        plans = []

        def plan_long():
            plans.append(plan_path(solvers["graph"], long, seed=home))
        seconds = median_time(plan_long, 3)
        outcome = judge(robot, long, plans[-1].q, seconds, plans[-1].reason)
        results["long"][name] = outcome
        if progress:
            print(f"{name}: square and {len(long)}-pose path done", file=sys.stderr, flush=True)
    return results


def _q(answer):
    """The joints of a tracker's answer (the graph's comes with its plan)."""
    return answer[0] if isinstance(answer, tuple) else answer
