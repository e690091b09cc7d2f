"""``pso-ik-bench paths``: the planner against the greedy tracker on Cartesian paths.

Circles, lines and squares in several planes, each through the tool pose of a random start
configuration (the robot's current one), and paths feasible by construction (the FK of a straight
joint-space segment inside the limits, started from another random configuration): completion
rate, ms per pose, largest joint step, joint-space length. The greedy tracker is
``IkSolver.solve_path`` (each pose seeded with the previous answer, as before the planner); a
path counts as complete for it when every pose is solved and no step exceeds max_joint_step.
ROS-free.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core import IkSolver, circle_path, line_path, load_robot, square_path
from ..core.planner import PlannerParams, plan_path
from ..core.targets import random_configurations

FAMILIES = ("circle", "line", "square", "constructed")


@dataclass
class Tally:
    """One (robot, family, tracker) cell."""

    paths: int = 0
    complete: int = 0
    ms_per_pose: list = field(default_factory=list)
    largest_step: list = field(default_factory=list)      # over complete paths [rad]
    length: list = field(default_factory=list)            # joint-space length, complete [rad]


def make_path(robot, family: str, rng: np.random.Generator):
    """(targets (N, 4, 4), seed (n,)) for one random case of ``family``."""
    start = random_configurations(robot, 1, rng)[0]
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    first = np.cross(normal, rng.normal(size=3))
    pose = robot.fk(start)
    if family == "circle":
        return (circle_path(pose, radius=0.08, points=60, normal=normal,
                            first_direction=first), start)
    if family == "line":
        return line_path(pose, first, length=0.2, points=40), start
    if family == "square":
        return square_path(pose, side=0.15, points_per_side=15, normal=normal,
                           first_direction=first), start
    # constructed: a straight joint segment inside the limits, started from elsewhere
    low, high = robot.lower * 0.95, robot.upper * 0.95
    qa = np.clip(start, low, high)
    qb = np.clip(qa + rng.normal(size=robot.dof) * 0.6, low, high)
    q = qa + np.linspace(0.0, 1.0, 40)[:, None] * (qb - qa)
    return robot.fk(q), random_configurations(robot, 1, rng)[0]


def greedy(solver, targets, seed, max_joint_step):
    started = time.perf_counter()
    results = solver.solve_path(targets, seed=seed)
    elapsed = time.perf_counter() - started
    q = np.array([r.q for r in results])
    steps = np.max(np.abs(np.diff(np.vstack([seed, q]), axis=0)), axis=1)[1:]
    complete = all(r.success for r in results) and (steps.max(initial=0.0) <= max_joint_step)
    return complete, elapsed, q


def run(robots, paths: int, seed: int, progress=True):
    params = PlannerParams()
    table = {}
    square = {}
    for name in robots:
        robot = load_robot(name)
        solver = IkSolver(robot, rng=seed, timeout=0.05)
        rng = np.random.default_rng(seed)
        for family in FAMILIES:
            cells = {"greedy": Tally(), "planner": Tally()}
            for k in range(paths):
                targets, start = make_path(robot, family, rng)
                complete, elapsed, q = greedy(solver, targets, start, params.max_joint_step)
                _add(cells["greedy"], complete, elapsed, len(targets), q)
                t0 = time.perf_counter()
                plan = plan_path(solver, targets, seed=start, params=params, rng=seed + k)
                _add(cells["planner"], plan.complete, time.perf_counter() - t0, len(targets),
                     plan.q)
            table[(name, family)] = cells
            if progress:
                print(f"{name} {family}: greedy {cells['greedy'].complete}/{paths}, planner "
                      f"{cells['planner'].complete}/{paths}", file=sys.stderr, flush=True)
        # the paper's square from home: both trackers, ms per pose, median of 5
        targets = square_path(robot.fk(robot.home))
        times = {"greedy": [], "planner": []}
        for _ in range(5):
            t0 = time.perf_counter()
            solver.solve_path(targets, seed=robot.home)
            times["greedy"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            plan_path(solver, targets, seed=robot.home, params=params)
            times["planner"].append(time.perf_counter() - t0)
        square[name] = {k: 1000 * statistics.median(v) / len(targets) for k, v in times.items()}
    return table, square


def _add(tally, complete, elapsed, poses, q):
    tally.paths += 1
    tally.ms_per_pose.append(1000 * elapsed / poses)
    if complete:
        tally.complete += 1
        if len(q) > 1:
            d = np.diff(q, axis=0)
            tally.largest_step.append(float(np.max(np.abs(d))))
            tally.length.append(float(np.linalg.norm(d, axis=1).sum()))


def report(table, square, command, paths) -> str:
    lines = [f"`{command}`", "",
             f"Each cell: {paths} random cases. Greedy: `IkSolver.solve_path` (default preset, "
             "50 ms budget a pose), complete when every pose is solved within 1 µm / "
             "1e-5 rad and no step exceeds max_joint_step = 0.5 rad. Planner: "
             "`pso_ik_ros.core.planner.plan_path`, same tolerances. Steps and lengths: over "
             "the complete paths [rad]; ms per pose: median over all paths.", "",
             "| Robot | Paths | Greedy complete | Planner complete | ms / pose greedy / planner "
             "| Largest step greedy / planner | Joint length greedy / planner (median) |",
             "|---|---|---|---|---|---|---|"]
    for (robot, family), cells in table.items():
        g, p = cells["greedy"], cells["planner"]

        def med(values):
            return f"{statistics.median(values):.3g}" if values else "–"
        lines.append(f"| {robot} | {family} | {g.complete}/{g.paths} | {p.complete}/{p.paths} | "
                     f"{med(g.ms_per_pose)} / {med(p.ms_per_pose)} | "
                     f"{max(g.largest_step, default=float('nan')):.3g} / "
                     f"{max(p.largest_step, default=float('nan')):.3g} | "
                     f"{med(g.length)} / {med(p.length)} |")
    lines += ["", "The paper's square from `home` (100 poses), ms per pose, median of 5 runs:", "",
              "| Robot | greedy | planner |", "|---|---|---|"]
    for robot, cell in square.items():
        lines.append(f"| {robot} | {cell['greedy']:.3f} | {cell['planner']:.3f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso-ik-bench paths", description=__doc__.split("\n")[0])
    parser.add_argument("--robots", default="sia20d,sda20d")
    parser.add_argument("--paths", type=int, default=12, help="random cases per family")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output", default=None, help="also write the markdown here")
    args = parser.parse_args(argv)
    command = "pso-ik-bench paths " + " ".join(sys.argv[2:] if argv is None else argv)
    table, square = run(args.robots.split(","), args.paths, args.seed)
    text = report(table, square, command, args.paths)
    print(text)
    if args.output:
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)
        Path(args.output).write_text(text)
    return 0
