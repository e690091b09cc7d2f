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
from __future__ import annotations

import argparse
import math
import os
import shlex
import statistics
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ..core import IkSolver, circle_path, load_robot, pose_errors, square_path
from ..core.local import LocalParams
from ..core.planner import PlannerParams, plan_path, segment_deviation
from ..core.tracking import track_rows
from ..core.targets import random_configurations
from ..core.warmup import warm_up
from .common import (ORIENTATION_TOLERANCE, POSITION_TOLERANCE, ROBOTS, SQUARE, emit, machine_line,
                     run_time_line)

TRACKERS = ("graph", "previous", "greedy")
FAMILIES = ("constructed", "circle")
MAX_JOINT_STEP = 0.5                 # [rad], every tracker's
BUDGET = 0.05                        # [s] per solve
CONSTRUCTED_POSES = 80
CONSTRUCTED_STEP = 0.014             # [rad] the construction's largest joint step
LIMIT_SCALE = 0.95                   # the segment stays inside this x the limits
CIRCLE_RADIUS, CIRCLE_POSES = 0.08, 60
DEVIATION_STEP = 0.02                # [rad] interpolation points of the deviation measure
# the targets
STEP_RATIO, STEP_MARGIN = 3.0, 0.02  # largest step <= 3 x the construction's + 0.02 rad
MAX_DEVIATION = 0.5e-3               # [m]
SQUARE_MS = 0.2                      # [ms per pose] the paper's square, graph
LONG_POSES, LONG_SECONDS = 2000, 2.0
LONG_SQUARE = dict(SQUARE, points_per_side=500)

# The previous planner's own settings (its PlannerParams defaults)
B_MAX_JOINT_STEP, B_BRANCHES, B_DISTINCT = 0.5, 8, 0.3
B_LIMIT_GAIN, B_SEED_WEIGHT, B_ITERATIONS = 0.02, 1.0, 25


# --- the baseline -------------------------------------------------------------------------

def _previous_track(solver, targets, start_q, start_index, direction, local):
    """Branches (B, n) solved at pose ``start_index``, tracked pose by pose in ``direction``
    (+1 / -1), one batched Levenberg-Marquardt per pose after a self-motion step. Returns
    q (B, poses, n), NaN where a branch had failed, and the index each failed at (poses, or
    -1, when it reached the end)."""
    robot, count, poses = solver.robot, len(start_q), len(targets)
    q_all = np.full((count, poses, robot.dof), np.nan)
    q_all[:, start_index] = start_q
    alive = np.ones(count, bool)
    failed_at = np.full(count, poses if direction > 0 else -1)
    current = np.array(start_q, dtype=float)
    i = start_index + direction
    while 0 <= i < poses and alive.any():
        q, ok = track_rows(robot, targets[i], current[alive], local, solver.tolerances,
                           limit_gain=B_LIMIT_GAIN)
        ok &= np.max(np.abs(q - current[alive]), axis=1) <= B_MAX_JOINT_STEP
        index = np.flatnonzero(alive)
        current[index[ok]] = q[ok]
        q_all[index[ok], i] = q[ok]
        failed_at[index[~ok]] = i
        alive[index[~ok]] = False
        i += direction
    return q_all, failed_at


def _previous_solutions(solver, target, rng) -> np.ndarray:
    """Up to B_BRANCHES solutions of one pose, B_DISTINCT apart (max |dq|): the library's
    nearest starts and random ones, tracked to the pose at once."""
    robot = solver.robot
    starts = random_configurations(robot, 4 * B_BRANCHES, rng)
    if solver.params.starts:
        starts = np.concatenate([solver.starts(target, solver.params.starts), starts])
    q, ok = track_rows(robot, target, starts, LocalParams(max_iterations=30, max_step=0.5),
                       solver.tolerances, limit_gain=0.0)
    kept = []
    for row in q[ok]:
        if all(np.max(np.abs(row - other)) >= B_DISTINCT for other in kept):
            kept.append(row)
        if len(kept) == B_BRANCHES:
            break
    return np.array(kept).reshape(len(kept), robot.dof)


def _previous_planner(solver, targets, seed, rng) -> np.ndarray:
    """The planner before the ladder graph, kept here only as the benchmark's baseline (the
    ``plan_path`` of ``pso_ik_ros/core/planner.py`` one commit before the rewrite, with its own
    settings): greedy tracking from the seed; if that fails, distinct solutions of the first
    pose (tracked forward) and of the pose where tracking failed (tracked backward and
    forward); the complete branch of least joint length + distance from the seed, else the one
    that got furthest. Returns the joints of the poses solved (M, n) [rad]."""
    robot, poses = solver.robot, len(targets)
    local = LocalParams(max_iterations=B_ITERATIONS, max_step=min(0.2, B_MAX_JOINT_STEP))
    first = solver.solve(targets[0], seed=seed)
    partial, failure = [], 0
    if first.success:
        q_all, failed_at = _previous_track(solver, targets, first.q[None], 0, +1, local)
        if failed_at[0] == poses:
            return q_all[0]
        failure = int(failed_at[0])
        partial.append((failure, q_all[0]))
    complete = []
    for anchor in dict.fromkeys([0, failure]):
        starts = _previous_solutions(solver, targets[anchor], rng)
        if not len(starts):
            continue
        forward, fail_f = _previous_track(solver, targets, starts, anchor, +1, local)
        if anchor > 0:
            backward, fail_b = _previous_track(solver, targets, starts, anchor, -1, local)
            both = np.where(np.isnan(forward), backward, forward)
            whole = (fail_f == poses) & (fail_b == -1)
            reach = np.where(fail_b == -1, fail_f, 0)     # broken before 0: no prefix
        else:
            both, whole, reach = forward, fail_f == poses, fail_f
        for k in range(len(starts)):
            if whole[k]:
                complete.append(both[k])
            else:
                partial.append((int(reach[k]), both[k]))
    if complete:
        return min(complete, key=lambda q: np.linalg.norm(np.diff(q, axis=0), axis=1).sum()
                   + B_SEED_WEIGHT * np.linalg.norm(q[0] - seed))
    if not partial:
        return np.zeros((0, robot.dof))
    reach, q = max(partial, key=lambda item: item[0])
    return q[:reach]


# --- the other two trackers ---------------------------------------------------------------

def _greedy(solver, targets, seed) -> np.ndarray:
    """Each pose solved seeded with the previous answer; ends at the first pose missed or
    reached by a step over MAX_JOINT_STEP. Returns the joints of the poses solved (M, n)."""
    q, previous = [], seed
    for target in targets:
        result = solver.solve(target, seed=previous)
        if not result.success or (q and np.max(np.abs(result.q - previous)) > MAX_JOINT_STEP):
            break
        q.append(result.q)
        previous = result.q
    return np.array(q).reshape(-1, solver.robot.dof)


def _graph(solver, targets, seed):
    """The ladder-graph planner, default parameters: (joints (M, n), its PathPlan)."""
    plan = plan_path(solver, targets, seed=seed, params=PlannerParams())
    return plan.q, plan


# --- cases and measures -------------------------------------------------------------------

def constructed_case(robot, rng):
    """(targets (80, 4, 4), start (n,), the construction's joints (80, n) [rad]): the FK of a
    straight joint segment inside LIMIT_SCALE x the limits, each joint step at most
    CONSTRUCTED_STEP, the largest exactly that; the start drawn uniformly inside the limits."""
    low, high = LIMIT_SCALE * robot.lower, LIMIT_SCALE * robot.upper
    direction = rng.normal(size=robot.dof)
    span = direction / np.max(np.abs(direction)) * CONSTRUCTED_STEP * (CONSTRUCTED_POSES - 1)
    # the first point uniform where the whole segment fits (every range is > 1.1 rad)
    first_low, first_high = low + np.maximum(0.0, -span), high - np.maximum(0.0, span)
    qa = first_low + rng.random(robot.dof) * (first_high - first_low)
    q = qa + np.linspace(0.0, 1.0, CONSTRUCTED_POSES)[:, None] * span
    start = random_configurations(robot, 1, rng)[0]
    return robot.fk(q), start, q


def circle_case(robot, rng):
    """(targets (60, 4, 4), start (n,), None): a circle in a random plane through the tool pose
    of a random configuration, started from it."""
    start = random_configurations(robot, 1, rng)[0]
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    first = np.cross(normal, rng.normal(size=3))
    return (circle_path(robot.fk(start), radius=CIRCLE_RADIUS, points=CIRCLE_POSES,
                        normal=normal, first_direction=first), start, None)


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


@dataclass
class Case:
    """One case and every tracker's outcome."""

    index: int
    start: np.ndarray                # (n,) [rad]
    construction: np.ndarray | None  # (N, n) [rad], None for a circle
    outcomes: dict = field(default_factory=dict)

    @property
    def construction_step(self) -> float:
        """The construction's largest joint step [rad] (NaN for a circle)."""
        if self.construction is None:
            return math.nan
        return float(np.max(np.abs(np.diff(self.construction, axis=0))))


def run_case(robot, solvers, targets, start, rng) -> dict:
    """Every tracker on one case, in a fixed order."""
    outcomes = {}
    t0 = time.perf_counter()
    q, plan = _graph(solvers["graph"], targets, start)
    outcomes["graph"] = judge(robot, targets, q, time.perf_counter() - t0, plan.reason)
    t0 = time.perf_counter()
    q = _previous_planner(solvers["previous"], targets, start, rng)
    outcomes["previous"] = judge(robot, targets, q, time.perf_counter() - t0)
    t0 = time.perf_counter()
    q = _greedy(solvers["greedy"], targets, start)
    outcomes["greedy"] = judge(robot, targets, q, time.perf_counter() - t0)
    return outcomes


def timed(function, repeats: int) -> float:
    """The median wall time of ``repeats`` calls [s]."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        function()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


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
            iterator = range(counts[family])
            if progress:
                from tqdm import tqdm
                iterator = tqdm(iterator, desc=f"{name} {family}", unit="path", file=sys.stderr)
            for k in iterator:
                targets, start, construction = makers[family](robot, rng)
                case = Case(k, start, construction)
                case.outcomes = run_case(robot, solvers, targets, start,
                                         np.random.default_rng([seed, r, f, k]))
                cases.append(case)
            results["cases"][(name, family)] = cases
        # the paper's square from home: ms per pose, median of 5
        square = square_path(robot.fk(robot.home))
        home = robot.home
        calls = {"graph": lambda: _graph(solvers["graph"], square, home),
                 "previous": lambda: _previous_planner(solvers["previous"], square, home,
                                                       np.random.default_rng(seed)),
                 "greedy": lambda: _greedy(solvers["greedy"], square, home)}
        results["square"][name] = {
            t: (1e3 * timed(call, 5) / len(square),
                judge(robot, square, np.asarray(_q(call())), 0.0).complete)
            for t, call in calls.items()}
        # a 2000-pose square: the graph's plan time, median of 3
        long = square_path(robot.fk(robot.home), **LONG_SQUARE)
        plans = []

        def plan_long():
            plans.append(plan_path(solvers["graph"], long, seed=home))
        seconds = timed(plan_long, 3)
        outcome = judge(robot, long, plans[-1].q, seconds, plans[-1].reason)
        results["long"][name] = outcome
        if progress:
            print(f"{name}: square and {len(long)}-pose path done", file=sys.stderr, flush=True)
    return results


def _q(answer):
    """The joints of a tracker's answer (the graph's comes with its plan)."""
    return answer[0] if isinstance(answer, tuple) else answer


# --- the report ---------------------------------------------------------------------------

def _f(value: float, digits: int = 3) -> str:
    return "–" if value is None or math.isnan(value) else f"{value:.{digits}g}"


def _median(values) -> float:
    return statistics.median(values) if values else math.nan


def _max(values) -> float:
    return max(values) if values else math.nan


def within_step_bound(case: Case, outcome: Outcome) -> bool:
    """Complete, with the largest step <= STEP_RATIO x the construction's + STEP_MARGIN."""
    return outcome.complete and outcome.largest_step <= (
        STEP_RATIO * case.construction_step + STEP_MARGIN)


def within_deviation(outcome: Outcome) -> bool:
    """Complete, the tool within MAX_DEVIATION of the segments everywhere."""
    return outcome.complete and not outcome.deviation > MAX_DEVIATION


def cell_table(results) -> str:
    lines = ["| Robot | Family | Tracker | Completed | Complete, within the step bound | "
             "Within 0.5 mm | Largest step / construction's (median, max) | Tool deviation "
             "[mm] (median, max) | Joint length [rad] (median) | ms / pose (median) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for (robot, family), cases in results["cases"].items():
        for tracker in TRACKERS:
            done = [(c, c.outcomes[tracker]) for c in cases if c.outcomes[tracker].complete]
            n = len(cases)
            built = family == "constructed"
            ratio = [o.largest_step / c.construction_step for c, o in done] if built else []
            deviation = [1e3 * o.deviation for _, o in done]
            bound = (f"{sum(within_step_bound(c, o) for c, o in done)}/{n}" if built
                     else "–")
            near = f"{sum(within_deviation(o) for _, o in done)}/{n}"
            steps = (f"{_f(_median(ratio))}, {_f(_max(ratio))}" if built else
                     f"({_f(_median([o.largest_step for _, o in done]))}, "
                     f"{_f(_max([o.largest_step for _, o in done]))} rad)")
            ms = [1e3 * c.outcomes[tracker].seconds / len_of(c, family) for c in cases]
            lines.append(f"| {robot} | {family} | {tracker} | {len(done)}/{n} | {bound} | "
                         f"{near} | {steps} | {_f(_median(deviation))}, "
                         f"{_f(_max(deviation))} | "
                         f"{_f(_median([o.length for _, o in done]))} | "
                         f"{_f(_median(ms))} |")
    return "\n".join(lines)


def len_of(case: Case, family: str) -> int:
    """The poses of a case of ``family``."""
    return CONSTRUCTED_POSES if family == "constructed" else CIRCLE_POSES


def circle_violations(cases, other: str) -> tuple[int, int, int, int, float, float]:
    """(cases ``other`` completed, of them the graph did not; cases both completed, of them the
    graph's largest step > the other's + 1e-9; the largest excess [rad] and ratio - 1)."""
    done = [c for c in cases if c.outcomes[other].complete]
    missed = [c for c in done if not c.outcomes["graph"].complete]
    both = [c for c in done if c.outcomes["graph"].complete]
    larger = [c for c in both if c.outcomes["graph"].largest_step
              > c.outcomes[other].largest_step + 1e-9]
    excess = [c.outcomes["graph"].largest_step - c.outcomes[other].largest_step for c in larger]
    ratio = [c.outcomes["graph"].largest_step / c.outcomes[other].largest_step - 1
             for c in larger]
    return len(done), len(missed), len(both), len(larger), _max(excess), _max(ratio)


def checks(results) -> str:
    lines = ["| Robot | Target | Measured | Pass |", "|---|---|---|---|"]

    def add(robot, target, measured, ok):
        lines.append(f"| {robot} | {target} | {measured} | {'yes' if ok else 'NO'} |")

    for (robot, family), cases in results["cases"].items():
        n = len(cases)
        graph = [(c, c.outcomes["graph"]) for c in cases]
        if family == "constructed":
            done = sum(o.complete for _, o in graph)
            add(robot, "constructed: graph completes 100 %", f"{done}/{n}", done == n)
            bound = sum(within_step_bound(c, o) for c, o in graph)
            worst = _max([o.largest_step / c.construction_step for c, o in graph if o.complete])
            add(robot, "constructed: largest step <= 3 x the construction's + 0.02 rad",
                f"{bound}/{n} (worst {_f(worst)} x)", bound == n)
            near = sum(within_deviation(o) for _, o in graph)
            worst = _max([1e3 * o.deviation for _, o in graph if o.complete])
            add(robot, "constructed: tool within 0.5 mm of the segment", f"{near}/{n} (worst "
                f"{_f(worst)} mm)", near == n)
        else:
            for other in ("greedy", "previous"):
                done, missed, both, larger, excess, ratio = circle_violations(cases, other)
                add(robot, f"circle: every case {other} completes, graph completes",
                    f"{missed} of {done} missed", missed == 0)
                by = (f" (by {excess:.2g} rad, +{100 * ratio:.2g} % at most)" if larger
                      else "")
                add(robot, f"circle: graph's largest step <= {other}'s (+ 1e-9 rad)",
                    f"{larger} of {both} larger{by}", larger == 0)
    for robot, cell in results["square"].items():
        ms, complete = cell["graph"]
        add(robot, f"paper's square from home: graph <= {SQUARE_MS:g} ms / pose",
            f"{ms:.3f} ms{'' if complete else ' (incomplete)'}", ms <= SQUARE_MS and complete)
    for robot, outcome in results["long"].items():
        add(robot, f"{LONG_POSES}-pose square: graph plans in <= {LONG_SECONDS:g} s",
            f"{outcome.seconds:.2f} s{'' if outcome.complete else ' (incomplete)'}",
            outcome.seconds <= LONG_SECONDS and outcome.complete)
    return "\n".join(lines)


def misses(results, limit: int = 40) -> str:
    """The graph's cases that missed a target: its path, where its largest step is, and the
    other trackers' largest steps."""
    lines = []
    for (robot, family), cases in results["cases"].items():
        for c in cases:
            o = c.outcomes["graph"]
            if family == "constructed":
                bad = not (within_step_bound(c, o) and within_deviation(o))
            else:
                bad = any((c.outcomes[x].complete and not o.complete) or (
                    o.complete and c.outcomes[x].complete
                    and o.largest_step > c.outcomes[x].largest_step + 1e-9)
                    for x in ("greedy", "previous"))
            if bad:
                lines.append(f"- {robot} {family} #{c.index}: {_describe(c, o)}")
    if len(lines) > limit:
        lines = lines[:limit] + [f"- … and {len(lines) - limit} more"]
    return "\n".join(lines) if lines else "None."


def _describe(c: Case, o: Outcome) -> str:
    """One missed case in words."""
    others = "; ".join(f"{x} {_state(c.outcomes[x])}" for x in ("previous", "greedy"))
    text = f"graph {_state(o)}"
    if o.q is not None and len(o.q) > 1:
        steps = np.max(np.abs(np.diff(o.q, axis=0)), axis=1)
        text += (f", largest step at edge {int(np.argmax(steps))} of {len(steps)}, median "
                 f"step {_f(float(np.median(steps)))} rad")
        if c.construction is not None:
            ratio = o.largest_step / c.construction_step
            gap = np.max(np.abs(o.q - c.construction[:len(o.q)]))
            text += (f" ({_f(ratio)} x the construction's); the path is up to {_f(gap)} rad "
                     f"from the construction's, which starts "
                     f"{_f(float(np.max(np.abs(c.construction[0] - c.start))))} rad from the "
                     f"start")
    return f"{text}; {others}. Graph: {o.note}"


def _state(o: Outcome) -> str:
    """Complete or not, the largest step and the tool deviation of one outcome."""
    what = "complete" if o.complete else f"incomplete ({o.poses} poses)"
    return (f"{what}, largest step {_f(o.largest_step)} rad, deviation "
            f"{_f(1e3 * o.deviation)} mm")


def square_table(results) -> str:
    lines = ["| Robot | " + " | ".join(TRACKERS) + " |", "|---" * (len(TRACKERS) + 1) + "|"]
    for robot, cell in results["square"].items():
        lines.append(f"| {robot} | " + " | ".join(
            f"{cell[t][0]:.3f}{'' if cell[t][1] else ' (incomplete)'}" for t in TRACKERS) + " |")
    return "\n".join(lines)


def long_table(results) -> str:
    lines = ["| Robot | Plan time [s] | ms / pose | Complete | Largest step [rad] | Tool "
             "deviation [mm] |", "|---|---|---|---|---|---|"]
    for robot, o in results["long"].items():
        lines.append(f"| {robot} | {o.seconds:.2f} | {1e3 * o.seconds / LONG_POSES:.3f} | "
                     f"{'yes' if o.complete else f'no ({o.poses} poses)'} | "
                     f"{_f(o.largest_step)} | {_f(1e3 * o.deviation)} |")
    return "\n".join(lines)


def report(results, command: str, seconds: float, load: str = "") -> str:
    text = [f"`{command}`", "", machine_line() + load, "", __doc__.split("\n", 2)[2].strip(), "",
            "Checks (the issue's targets, for the graph):", "", checks(results), "",
            "Per robot, family and tracker (for a circle the step column is the largest step "
            "itself, in rad):", "", cell_table(results), "",
            "The paper's square from `home` (100 poses), ms per pose, median of 5 runs:", "",
            square_table(results), "",
            f"A {LONG_POSES}-pose square from `home` (side 0.25 m, 500 poses a side), the graph, "
            "median of 3 plans:", "", long_table(results), "",
            "The graph's cases that missed a target:", "", misses(results), "",
            run_time_line(seconds)]
    return "\n".join(text) + "\n"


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
    robots = [r for r in args.robots.split(",") if r]
    unknown = [r for r in robots if r not in ROBOTS]
    if unknown or not robots:
        parser.error(f"unknown robot {', '.join(unknown)}; choose from {', '.join(ROBOTS)}")
    if args.constructed < 0 or args.circles < 0:
        parser.error("--constructed and --circles >= 0")
    command = "pso-ik-bench paths " + shlex.join(sys.argv[1:] if argv is None else argv)
    started = time.perf_counter()
    before = os.getloadavg()[0]
    results = run(robots, args.constructed, args.circles, args.seed,
                  progress=not args.no_progress)
    load = f"; load average {before:.2f} before the run, {os.getloadavg()[0]:.2f} after"
    text = report(results, command.strip(), time.perf_counter() - started, load)
    emit(text, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
