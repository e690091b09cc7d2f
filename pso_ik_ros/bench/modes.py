"""pso-ik-bench modes: redundancy resolution, ours in each mode beside TRAC-IK's solve types.

Per robot: random reachable targets (the FK of random configurations q*), each with a seed 0.5
rad from q* in every joint (the sign drawn at random, turned inward at a limit). Every solver
gets the same targets, seeds and budget (5 ms and 20 ms), interleaved per target in a seeded
random order, and is judged the same way: success by our FK (1e-6 m, 1e-5 rad, inside our
limits); ||q - seed||_2; sqrt(det(J J^T)) with J by central differences of our FK (not the
solver's own Jacobian); the joint-limit margin (min over joints of the distance to the nearer
limit / range). Medians are over solved targets. "no swarm" is our search with its PSO moves
off: the same starting particles each descend along the solution set, in the same budget.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..core import IkSolver, load_robot, urdf_from_robot
from ..core.modes import SearchParams
from ..core.targets import random_configurations
from .common import (ORIENTATION_TOLERANCE, POSITION_TOLERANCE, ROBOTS, emit, machine_line,
                     run_time_line)
from .peers import TRAC_IK_EPS, Unavailable, trac_ik_with
from .peers import judge as peers_judge

SEED_OFFSET = 0.5                   # [rad] in every joint, from the known solution
BUDGETS = (0.005, 0.02)             # [s]
OUR_MODES = ("speed", "distance", "manipulability", "limits")
NO_SWARM = ("distance", "manipulability", "limits")
TRAC_TYPES = ("Speed", "Distance", "Manip1", "Manip2")
FD_STEP = 1e-6                      # [rad] central differences of the judging Jacobian


@dataclass
class Row:
    """One solver x robot x budget: times [s] and, over solved targets, the three measures."""

    solver: str
    robot: str
    budget: float
    solved: int = 0
    targets: int = 0
    times: list = field(default_factory=list)
    distance: list = field(default_factory=list)
    manipulability: list = field(default_factory=list)
    margin: list = field(default_factory=list)

    def median(self, name: str) -> float:
        values = getattr(self, name)
        return statistics.median(values) if values else math.nan


def seeds_near(robot, q: np.ndarray, rng) -> np.ndarray:
    """Seeds (N, n): each joint SEED_OFFSET from q, the sign random, turned inward at a limit."""
    sign = np.where(rng.random(q.shape) < 0.5, -1.0, 1.0)
    seed = q + sign * SEED_OFFSET
    outside = (seed < robot.lower) | (seed > robot.upper)
    seed = np.where(outside, q - sign * SEED_OFFSET, seed)
    return np.clip(seed, robot.lower, robot.upper)


def fd_manipulability(robot, q: np.ndarray) -> float:
    """sqrt(det(J J^T)) with J (6, n) by central differences of our FK: linear rows from the
    positions, angular rows from the rotation vector of R(q + h) R(q - h)^T / 2h."""
    n = robot.dof
    plus, minus = np.tile(q, (n, 1)), np.tile(q, (n, 1))
    plus[np.arange(n), np.arange(n)] += FD_STEP
    minus[np.arange(n), np.arange(n)] -= FD_STEP
    a, b = robot.fk(plus), robot.fk(minus)
    jac = np.empty((6, n))
    jac[:3] = ((a[:, :3, 3] - b[:, :3, 3]) / (2 * FD_STEP)).T
    for j in range(n):
        r = a[j, :3, :3] @ b[j, :3, :3].T
        angle = math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2)))
        axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
        scale = angle / (2 * math.sin(angle)) if angle > 1e-12 else 0.5
        jac[3:, j] = axis * scale / (2 * FD_STEP)
    return math.sqrt(max(np.linalg.det(jac @ jac.T), 0.0))


def margin(robot, q: np.ndarray) -> float:
    """The limit margin: min over joints of the distance to the nearer limit / range."""
    span = robot.upper - robot.lower
    return float(np.min(np.minimum(q - robot.lower, robot.upper - q) / span))


def judge(robot, target, q) -> bool:
    """Success by our FK, as ``pso-ik-bench peers`` judges: both tolerances, inside our
    limits."""
    return peers_judge(robot, target, q)[0]


def our_solvers(robot, budget: float, seed: int) -> dict[str, Callable]:
    """Our modes (and the search without its swarm) behind solve(target, seed) -> q or None."""
    solvers = {}
    with_swarm = IkSolver(robot, rng=seed, position_tolerance=POSITION_TOLERANCE,
                          orientation_tolerance=ORIENTATION_TOLERANCE)
    no_swarm = IkSolver(robot, rng=seed, position_tolerance=POSITION_TOLERANCE,
                        orientation_tolerance=ORIENTATION_TOLERANCE,
                        search=SearchParams(swarm=False))

    def make(solver, mode):
        def solve(target, q0):
            result = solver.solve(target, seed=q0, timeout=budget, mode=mode)
            return result.q if result.success else None
        return solve

    for mode in OUR_MODES:
        solvers[f"ours {mode}"] = make(with_swarm, mode)
    for mode in NO_SWARM:
        solvers[f"ours {mode}, no swarm"] = make(no_swarm, mode)
    return solvers


def _joints_of(solve: Callable) -> Callable:
    """A peer's solve returning joints as a float array (or None)."""
    def joints(target, q0):
        q = solve(target, q0)
        return None if q is None else np.asarray(q, dtype=float)
    return joints


def trac_solvers(robot, urdf: str, budget: float) -> tuple[dict[str, Callable], str]:
    """TRAC-IK in each solve type (the adaptor of ``pso-ik-bench peers``), or none and the
    reason it is unavailable."""
    solvers = {}
    try:
        for kind in TRAC_TYPES:
            peer = trac_ik_with(budget, kind)(robot, urdf, 0, "")
            solvers[f"TRAC-IK {kind}"] = _joints_of(peer.solve)
    except Unavailable as exc:                     # not installed: say so in the report
        return {}, f"TRAC-IK not available ({exc})"
    return solvers, f"{peer.version}, eps {TRAC_IK_EPS:.2g} per twist component"


def run(robots=ROBOTS, targets: int = 200, budgets=BUDGETS, seed: int = 0,
        progress: bool = False) -> tuple[list[Row], str]:
    """Every solver on every robot, target and budget; the rows and TRAC-IK's setup line."""
    rows: list[Row] = []
    note = ""
    for robot_name in robots:
        robot = load_robot(robot_name)
        urdf = urdf_from_robot(robot)
        rng = np.random.default_rng([seed, len(robot_name)])
        known = random_configurations(robot, targets, rng)
        poses = robot.fk(known)
        seeds = seeds_near(robot, known, rng)
        for budget in budgets:
            solvers = our_solvers(robot, budget, seed + 1)
            peers, note = trac_solvers(robot, urdf, budget)
            solvers.update(peers)
            table = {name: Row(name, robot_name, budget) for name in solvers}
            order = np.random.default_rng([seed, 7])
            iterator = range(targets)
            if progress:
                from tqdm import tqdm
                iterator = tqdm(iterator, desc=f"{robot_name} {1000 * budget:g} ms",
                                unit="target", file=sys.stderr)
            for i in iterator:
                for name in order.permutation(list(solvers)):
                    row = table[name]
                    start = time.perf_counter()
                    q = solvers[name](poses[i], seeds[i])
                    row.times.append(time.perf_counter() - start)
                    row.targets += 1
                    if judge(robot, poses[i], q):
                        row.solved += 1
                        row.distance.append(float(np.linalg.norm(q - seeds[i])))
                        row.manipulability.append(fd_manipulability(robot, q))
                        row.margin.append(margin(robot, q))
            rows += list(table.values())
    return rows, note


def solve_many_rate(robot_name: str = "sia20d", targets: int = 200, count: int = 4,
                    timeout: float = 0.02, distinct: float = 0.5, seed: int = 0) -> dict:
    """How often solve_many(target, count, timeout, distinct) returns ``count`` solutions, each
    within tolerance by our FK and each pair ``distinct`` apart, for random reachable targets."""
    robot = load_robot(robot_name)
    solver = IkSolver(robot, rng=seed, position_tolerance=POSITION_TOLERANCE,
                      orientation_tolerance=ORIENTATION_TOLERANCE)
    poses = robot.fk(random_configurations(robot, targets, np.random.default_rng([seed, 99])))
    full, times, found = 0, [], []
    for target in poses:
        start = time.perf_counter()
        results = solver.solve_many(target, count, timeout=timeout, distinct=distinct)
        times.append(time.perf_counter() - start)
        q = [r.q for r in results if judge(robot, target, r.q)]
        apart = all(np.max(np.abs(a - b)) >= distinct - 1e-12
                    for i, a in enumerate(q) for b in q[i + 1:])
        found.append(len(q))
        full += len(q) == count and apart
    return dict(robot=robot_name, targets=targets, count=count, full=full,
                median_found=statistics.median(found), median_ms=1000 * statistics.median(times))


def _fmt(value: float, digits: int = 3) -> str:
    return "—" if math.isnan(value) else f"{value:.{digits}f}"


def table(rows: list[Row]) -> str:
    lines = ["| robot | budget | solver | solved | median ‖q − seed‖ [rad] | median √det(J Jᵀ) | "
             "median margin | median time [ms] |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.robot} | {1000 * r.budget:g} ms | {r.solver} | {r.solved}/{r.targets}"
                     f" | {_fmt(r.median('distance'))} | {_fmt(r.median('manipulability'))} | "
                     f"{_fmt(r.median('margin'))} | {_fmt(1000 * r.median('times'), 2)} |")
    return "\n".join(lines)


def checks(rows: list[Row], budget: float = 0.005) -> str:
    """The issue's targets at ``budget``: ours against TRAC-IK, pass or not."""
    by = {(r.robot, r.budget, r.solver): r for r in rows}
    lines = ["| robot | check | ours | TRAC-IK | pass |", "|---|---|---|---|---|"]
    for robot in dict.fromkeys(r.robot for r in rows):
        def get(name):
            return by.get((robot, budget, name))
        pairs = [("distance: solved ≥, median ‖q − seed‖ below", "ours distance",
                  "TRAC-IK Distance", "distance", lambda x, y: x < y),
                 ("manipulability: solved ≥, median √det above", "ours manipulability",
                  "TRAC-IK Manip1", "manipulability", lambda x, y: x > y)]
        for label, mine, theirs, measure, better in pairs:
            a, b = get(mine), get(theirs)
            if a is None or b is None:
                continue
            ok = a.solved >= b.solved and better(a.median(measure), b.median(measure))
            lines.append(f"| {robot} | {label} | {a.solved}, {_fmt(a.median(measure))} | "
                         f"{b.solved}, {_fmt(b.median(measure))} | {'yes' if ok else 'NO'} |")
        a, b = get("ours limits"), get("TRAC-IK Speed")
        if a is not None and b is not None:
            ok = a.median("margin") >= b.median("margin") + 0.05
            lines.append(f"| {robot} | limits: median margin ≥ TRAC-IK Speed's + 0.05 | "
                         f"{_fmt(a.median('margin'))} | {_fmt(b.median('margin'))} | "
                         f"{'yes' if ok else 'NO'} |")
    return "\n".join(lines)


def swarm_gain(rows: list[Row]) -> str:
    """What the swarm adds: each search mode with and without its PSO moves, same budget."""
    by = {(r.robot, r.budget, r.solver): r for r in rows}
    lines = ["| robot | budget | mode | measure | with the swarm | without (descent from the "
             "same starts) |", "|---|---|---|---|---|---|"]
    measures = {"distance": "distance", "manipulability": "manipulability", "limits": "margin"}
    for (robot, budget, name), r in by.items():
        mode = name.removeprefix("ours ")
        if mode not in measures:
            continue
        other = by.get((robot, budget, f"ours {mode}, no swarm"))
        if other is None:
            continue
        m = measures[mode]
        lines.append(f"| {robot} | {1000 * budget:g} ms | {mode} | median {m} | "
                     f"{_fmt(r.median(m))} ({r.solved} solved) | {_fmt(other.median(m))} "
                     f"({other.solved} solved) |")
    return "\n".join(lines)


def plot(rows: list[Row], path: Path) -> None:
    """Median of each mode's measure, ours beside TRAC-IK, per robot and budget."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robots = list(dict.fromkeys(r.robot for r in rows))
    measures = (("distance", "median ‖q − seed‖ [rad] (lower is better)"),
                ("manipulability", "median √det(J Jᵀ) (higher is better)"),
                ("margin", "median limit margin (higher is better)"))
    fig, axes = plt.subplots(len(robots), 3, figsize=(14, 4.2 * len(robots)), squeeze=False)
    for i, robot in enumerate(robots):
        mine = [r for r in rows if r.robot == robot]
        names = list(dict.fromkeys(r.solver for r in mine))
        budgets = sorted({r.budget for r in mine})
        for k, (measure, title) in enumerate(measures):
            ax = axes[i, k]
            width = 0.8 / len(budgets)
            for b, budget in enumerate(budgets):
                values = [next(r for r in mine if r.solver == n and r.budget == budget)
                          .median(measure) for n in names]
                ax.barh(np.arange(len(names)) + b * width, values, height=width,
                        label=f"{1000 * budget:g} ms")
            ax.set_yticks(np.arange(len(names)) + 0.4 - width / 2, names, fontsize=7)
            ax.invert_yaxis()
            ax.set_title(f"{robot}: {title}", fontsize=9)
            ax.grid(axis="x", alpha=0.3)
            if k == 0:
                ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso-ik-bench modes", description=__doc__.split("\n")[0])
    parser.add_argument("--targets", type=int, default=200, help="targets per robot (200)")
    parser.add_argument("--robots", default=",".join(ROBOTS), help="comma-separated")
    parser.add_argument("--budgets", default=",".join(f"{b:g}" for b in BUDGETS),
                        help="comma-separated seconds (0.005,0.02)")
    parser.add_argument("--many-targets", type=int, default=200,
                        help="SIA20D targets of the solve_many check (200; 0: skip)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output", default="docs/modes.md", help="markdown file ('' = none)")
    parser.add_argument("--plot", default="docs/figures/modes.png", help="PNG file ('' = none)")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    robots = [r for r in args.robots.split(",") if r]
    unknown = [r for r in robots if r not in ROBOTS]
    if unknown:
        parser.error(f"unknown robot {', '.join(unknown)}; choose from {', '.join(ROBOTS)}")
    try:
        budgets = tuple(float(b) for b in args.budgets.split(",") if b)
    except ValueError:
        parser.error(f"--budgets: comma-separated seconds, got {args.budgets!r}")
    if args.targets < 1 or not budgets or min(budgets) <= 0:
        parser.error("--targets >= 1 and every budget > 0")
    command = "pso-ik-bench modes " + " ".join(sys.argv[1:] if argv is None else argv)
    started = time.perf_counter()
    rows, note = run(robots, args.targets, budgets, args.seed, progress=not args.no_progress)
    text = [f"`{command}`", "", machine_line() + f"; {note}.", "", __doc__.split("\n", 2)[2]
            .strip(), "", f"Checks at {1000 * min(budgets):g} ms:", "",
            checks(rows, min(budgets)), "", "What the swarm adds:", "", swarm_gain(rows), "",
            "All rows:", "", table(rows)]
    if args.many_targets:
        many = solve_many_rate(targets=args.many_targets, seed=args.seed)
        text += ["", f"solve_many(target, {many['count']}, timeout=0.02, distinct=0.5) on the "
                 f"{many['robot'].upper()}, {many['targets']} random reachable targets, no seed: "
                 f"{many['full']}/{many['targets']} ({100 * many['full'] / many['targets']:.1f} %)"
                 f" returned {many['count']} solutions within tolerance and 0.5 rad apart; "
                 f"median found {many['median_found']:g}, median time {many['median_ms']:.1f} ms."]
    text += ["", run_time_line(time.perf_counter() - started)]
    emit("\n".join(text) + "\n", args.output)
    if args.plot:
        plot(rows, Path(args.plot))
    return 0


if __name__ == "__main__":
    sys.exit(main())
