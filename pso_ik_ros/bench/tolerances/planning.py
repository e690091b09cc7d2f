"""The paths part: seam paths planned fixed and with a free spin, the Descartes-style spin grid
on the same seams, and the avoidance bench's box scenes fixed against free; every plan checked
by this module's own geometry.

The seams (:func:`.cases.seam_case`): the surface is the plane through the tool position of a
random configuration q* (uniform in the limits), normal to its tool z axis n; every pose has
its tool z along n, its position in the plane and the spin a seam program fixes: a **line** of
40 poses over 0.3 m along a random direction d in the plane, the tool x along d at the start
and turned by a ramp of a full turn (2 pi, either way) about n over the line; a **circle** of 48
poses, radius 60 mm, leaving q*'s tool position along d, the tool x along its tangent (a full
turn about n over the circle). The robot starts at q*. A seam is kept when each of its poses
alone is solved at its fixed spin (IkSolver, 20 ms, from q*): the rest are dropped as out of
reach (the last joint of both robots spans 2 pi, so a pose in reach at one spin is in reach at
every spin); a kept seam that fails is a failure of the path, not of a pose.

The planners, with the same targets, starts and budget (IkSolver of the default preset, the
node's 0.1 s timeout, a fresh solver per plan seeded from the seam, PlannerParams()):
- **ours-fixed**: `plan_path(solver, targets, seed=q*)`;
- **ours-free-spin**: the same with `tolerance=PoseTolerance.free_spin()`;
- **descartes-grid** (on the first seams of each family): every pose spun about its z by
  2 pi k / N, k < N (`--spin-grid`), each spun pose solved at its fixed spin by `solve_many`
  (`--grid-solutions` distinct solutions from q*, with the planner's own rung budget:
  anchor_timeout 50 ms, anchor_generations 3, distinct 0.3 rad); every solution a node, then the
  planner's own DP (`planner.ladder`) over them all, each chosen edge checked as the planner
  checks it (`edges.edge_deviation` outside the free spin), a straying edge dropped and the DP
  run again (3 rounds, as the planner). Times: wall clock around the whole plan. Memory: the
  first seams planned again, ours free and the grid, the peak of tracemalloc (numpy's arrays
  included; the compiled kernels' scratch is not traced) around the plan alone.

Checks, independent of what a plan reports about itself:
- every point: by our FK, the tool position's distance from the target [m] and the angle [rad]
  of the tool's z axis from the target's (free spin; fixed: the whole rotation's angle,
  acos((tr(R_target^T R) - 1) / 2)), inside to 1e-6 m and 1e-5 rad (:func:`point_errors`);
- every edge between points: joint-space samples every EDGE_STEP (0.02 rad, max over joints),
  the tool position's distance from the straight segment between the two targets' positions
  outside the box (the tolerance's position half-widths in the nearer target's frame; 0 here)
  and the angle of the tool's z axis from the targets' z axes interpolated along their great
  circle (the two z axes are equal on every path here), within the planner's
  max_cartesian_deviation (1 mm) and max_angular_deviation (0.02 rad) (:func:`edge_errors`);
- the joints inside the limits and every step within max_joint_step (0.5 rad);
- in a box scene: every point at least the margin clear, every edge sample (every 0.02 rad)
  clear (the avoidance bench's model with the box).
"""
from __future__ import annotations

import math
import re
import time
import tracemalloc
from dataclasses import dataclass, field

import numpy as np

from ...core import IkSolver, PoseTolerance, load_robot
from ...core.edges import edge_deviation, segment_clearance
from ...core.planner import DEVIATION_ROUNDS, PlannerParams, ladder, plan_path
from ...core.warmup import warm_up
from .. import avoidance
from ..common import progress_bar
from .cases import SEAM_FAMILIES, Seam, seam_case, spin_z

EDGE_STEP = 0.02                   # [rad] the checks' joint samples along an edge
POSITION_TOL, ANGLE_TOL = 1e-6, 1e-5   # [m], [rad] a point inside its tolerance
LIMIT_NEAR = 0.05                  # [rad] a joint this close to a limit is "at its limit"
TIMEOUT = avoidance.TIMEOUT        # [s] every solver's budget (the node's default)
GRID_SOLUTIONS = 4                 # solve_many's count per spun pose of the grid
FREE = PoseTolerance.free_spin()
OURS_FIXED, OURS_FREE, GRID = "ours-fixed", "ours-free-spin", "descartes-grid"
PLANNERS = (OURS_FIXED, OURS_FREE, GRID)
AROUND, FAILED, UNCHECKED, THROUGH = "around", "failed", "complete, a check failed", "through"


@dataclass
class PathOutcome:
    """One planner on one path: ``complete`` as the plan says, ``verified``: complete and
    every check passes; the largest joint step [rad], the points' largest distance outside
    the tolerance [m, rad], the edges' largest deviation [m, rad], the time [s], the plan's
    reason (empty when complete), the joint near a limit at the last point reached (1-based,
    0: none), the peak memory of a second, traced run [bytes] (None: not traced), for the
    grid the IK calls and the solutions found, in a box scene the clearances and the outcome;
    the joints planned."""

    planner: str
    robot: str
    family: str
    index: int
    poses: int
    reached: int
    complete: bool
    verified: bool
    seconds: float
    largest_step: float
    point_position: float
    point_angle: float
    edge_position: float
    edge_angle: float
    reason: str = ""
    at_limit: int = 0
    peak_bytes: int | None = None
    calls: int = 0
    nodes: int = 0
    clearance: float = math.inf      # box scenes: the points' least clearance [m]
    edge_clearance: float = math.inf  # box scenes: the edge samples' least clearance [m]
    outcome: str = ""                # box scenes: AROUND / FAILED / UNCHECKED / THROUGH
    q: np.ndarray | None = None      # (reached, n) [rad] the joints planned


@dataclass
class PathsRun:
    """Everything the paths part measured: the seam outcomes, the seams drawn and the ones
    dropped (some pose unreachable alone), the box-scene outcomes, and the settings."""

    seams: list[PathOutcome] = field(default_factory=list)
    drawn: dict = field(default_factory=dict)        # (robot, family) -> seams drawn
    dropped: dict = field(default_factory=dict)      # (robot, family) -> unreachable ones
    boxes: list[PathOutcome] = field(default_factory=list)
    settings: dict = field(default_factory=dict)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def point_errors(robot, targets: np.ndarray, q: np.ndarray, free: bool
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Per point of q (M, n) against targets[:M]: the tool's distance from the target's
    position [m] and the angle [rad] of its z axis from the target's (``free``; else the angle
    of the whole relative rotation). Our FK, this module's geometry."""
    tool = robot.fk(q).reshape(len(q), 4, 4)
    want = targets[:len(q)]
    position = np.linalg.norm(tool[:, :3, 3] - want[:, :3, 3], axis=1)
    if free:
        cosine = np.einsum("mi,mi->m", tool[:, :3, 2], want[:, :3, 2])
    else:
        trace = np.einsum("mij,mij->m", tool[:, :3, :3], want[:, :3, :3])
        cosine = 0.5 * (trace - 1.0)
    return position, np.arccos(np.clip(cosine, -1.0, 1.0))


def edge_errors(robot, q: np.ndarray, targets: np.ndarray, box=(0.0, 0.0, 0.0),
                step: float = EDGE_STEP) -> tuple[np.ndarray, np.ndarray]:
    """Per edge of q (M, n): at joint samples every ``step`` rad (max over joints; inside the
    edge, at least one), the tool position's largest distance [m] from the straight segment
    between the targets' positions outside ``box`` (half-widths [m] in the nearer target's
    frame), and the largest angle [rad] of its z axis from the targets' z axes interpolated
    along their great circle. Returns (M - 1,), (M - 1,)."""
    box = np.asarray(box, dtype=float)
    position, angle = np.zeros(max(len(q) - 1, 0)), np.zeros(max(len(q) - 1, 0))
    for e in range(len(q) - 1):
        dq = q[e + 1] - q[e]
        intervals = max(2, math.ceil(np.max(np.abs(dq)) / step))
        t = np.arange(1, intervals) / intervals
        tool = robot.fk(q[e] + t[:, None] * dq).reshape(len(t), 4, 4)
        a, b = targets[e, :3, 3], targets[e + 1, :3, 3]
        ab = b - a
        s = np.clip((tool[:, :3, 3] - a) @ ab / max(ab @ ab, 1e-300), 0.0, 1.0)
        offset = tool[:, :3, 3] - (a + s[:, None] * ab)
        frames = np.where((t <= 0.5)[:, None, None], targets[e, :3, :3],
                          targets[e + 1, :3, :3])
        local = np.einsum("sji,sj->si", frames, offset)
        position[e] = np.max(np.linalg.norm(np.maximum(np.abs(local) - box, 0.0), axis=1))
        za, zb = targets[e, :3, 2], targets[e + 1, :3, 2]
        between = math.acos(min(1.0, max(-1.0, float(za @ zb))))
        if between < 1e-12:
            wanted = np.repeat(za[None], len(t), axis=0)
        else:
            wanted = (np.sin((1 - t) * between)[:, None] * za
                      + np.sin(t * between)[:, None] * zb) / math.sin(between)
        cosine = np.einsum("si,si->s", tool[:, :3, 2], _unit(wanted))
        angle[e] = float(np.max(np.arccos(np.clip(cosine, -1.0, 1.0))))
    return position, angle


def judge_path(robot, planner, seam_like, targets, q, complete, seconds, reason, free,
               params: PlannerParams) -> PathOutcome:
    """The outcome of joints q (M, n) planned for ``targets``: the checks of the module's
    docstring (points, edges, limits, steps); ``seam_like``: (robot, family, index)."""
    q = np.asarray(q, dtype=float).reshape(-1, robot.dof)
    name, family, index = seam_like
    position, angle = point_errors(robot, targets, q, free) if len(q) else (np.zeros(0),) * 2
    edge_p, edge_a = edge_errors(robot, q, targets)
    steps = np.max(np.abs(np.diff(q, axis=0)), axis=1) if len(q) > 1 else np.zeros(0)
    verified = bool(complete and len(q) == len(targets)
                    and np.all(position <= POSITION_TOL) and np.all(angle <= ANGLE_TOL)
                    and np.all(edge_p <= params.max_cartesian_deviation)
                    and np.all(edge_a <= params.max_angular_deviation)
                    and np.all(robot.within_limits(q))
                    and np.all(steps <= params.max_joint_step))
    at_limit = 0
    if len(q):
        near = np.minimum(q[-1] - robot.lower, robot.upper - q[-1]) <= LIMIT_NEAR
        at_limit = int(np.argmax(near)) + 1 if near.any() else 0
    return PathOutcome(planner, name, family, index, len(targets), len(q), bool(complete),
                       verified, seconds, float(np.max(steps, initial=0.0)),
                       float(np.max(position, initial=0.0)), float(np.max(angle, initial=0.0)),
                       float(np.max(edge_p, initial=0.0)), float(np.max(edge_a, initial=0.0)),
                       "" if complete else reason, at_limit, q=q)


def grid_plan(solver: IkSolver, targets: np.ndarray, start: np.ndarray, params: PlannerParams,
              grid: int, solutions: int = GRID_SOLUTIONS, tolerance: PoseTolerance = FREE
              ) -> tuple[np.ndarray, str, int, int]:
    """Descartes' way with a free spin: every pose spun about its z axis by 2 pi k / ``grid``,
    each spun pose solved at its fixed spin by :meth:`.IkSolver.solve_many` (``solutions``
    distinct solutions, from ``start``, with the planner's own rung budget: anchor_timeout,
    anchor_generations, distinct), every solution found a node; then the planner's DP
    (:func:`.planner.ladder`) over all of them, each chosen edge checked as the planner checks
    it (:func:`.edges.edge_deviation` outside ``tolerance``), a straying edge dropped and the DP
    run again (DEVIATION_ROUNDS times at most). Returns (q (M, n) [rad], the reason when M <
    N or an edge strays ('' when complete), IK calls, nodes)."""
    robot = solver.robot
    spins = [spin_z(2.0 * math.pi * k / grid) for k in range(grid)]
    layers, calls = [], 0
    for target in targets:
        found = []
        for spin in spins:
            calls += 1
            found += [r.q for r in solver.solve_many(
                target @ spin, solutions, seed=start, timeout=params.anchor_timeout,
                distinct=params.distinct, mode="speed", generations=params.anchor_generations)
                if r.success]
        layers.append(np.array(found).reshape(-1, robot.dof))
    nodes = sum(len(layer) for layer in layers)
    weights = np.ones(robot.dof)
    forbidden: dict = {}
    for attempt in range(DEVIATION_ROUNDS + 1):
        path, _ = ladder(layers, start, params, weights, forbidden)
        q = np.array([layers[i][k] for i, k in enumerate(path)]).reshape(-1, robot.dof)
        deviation, angular = edge_deviation(robot, q, targets[:len(q)], params.deviation_step,
                                            tolerance)
        bad = np.flatnonzero((deviation > params.max_cartesian_deviation)
                             | (angular > params.max_angular_deviation))
        if not len(bad) or attempt == DEVIATION_ROUNDS:
            break
        for e in bad:
            forbidden.setdefault(int(e) + 1, set()).add((path[e], path[e + 1]))
    if len(bad):
        cut = int(bad[0]) + 1
        return (q[:cut], f"the edge between poses {cut - 1} and {cut} strays outside the "
                f"tolerance", calls, nodes)
    if not len(q):
        return q, "no solution of the first pose at any spin of the grid", calls, nodes
    if len(q) < len(targets):
        return (q, f"no path goes on past pose {len(q) - 1} within max_joint_step", calls,
                nodes)
    return q, "", calls, nodes


def traced(function):
    """(function's value, its peak of traced memory [bytes]: tracemalloc, numpy's arrays
    included), tracing only around the call."""
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        value = function()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return value, peak


def pointwise(solver: IkSolver, seam: Seam) -> bool:
    """Every pose of the seam solved alone at its fixed spin (a generous budget, from the
    start): the seam's poses are all in reach. (The last joint of both robots spans 2 pi, so
    a pose in reach at one spin is in reach at every spin.)"""
    return all(solver.solve(t, seed=seam.start).success for t in seam.targets)


def kept_seams(robot, family: str, count: int, seed: int, drawn: list):
    """The seams of ``family`` in reach at every pose (:func:`pointwise`), ``count`` of them
    (fewer when 20 x count draws do not give them); ``drawn``: a one-item list, the seams
    drawn so far (in place)."""
    check = IkSolver(robot, rng=seed, timeout=0.02)
    kept = 0
    while kept < count and drawn[0] < 20 * count:
        seam = seam_case(robot, family, drawn[0], seed)
        drawn[0] += 1
        if pointwise(check, seam):
            kept += 1
            yield seam


def run_seams(robot, seams: int, grid_seams: int, memory_seams: int, grid: int,
              solutions: int, seed: int, out: PathsRun, show: bool) -> None:
    """The seams of every family for ``robot`` (:func:`kept_seams`), each planned by ours fixed
    and free (a fresh solver each, its rng from the seam), the first ``grid_seams`` also by the
    grid; the first ``memory_seams`` of those planned again by ours free and the grid under
    tracemalloc."""
    params = PlannerParams()
    for family in SEAM_FAMILIES:
        drawn = [0]
        kept = 0
        for seam in progress_bar(kept_seams(robot, family, seams, seed, drawn),
                                 f"{robot.name} {family} seams", "seam", show):
            kept += 1
            _plan_seam(robot, seam, kept <= grid_seams, kept <= memory_seams, grid, solutions,
                       seed, params, out)
        out.drawn[robot.name, family] = drawn[0]
        out.dropped[robot.name, family] = drawn[0] - kept


def _plan_seam(robot, seam: Seam, with_grid: bool, with_memory: bool, grid: int,
               solutions: int, seed: int, params: PlannerParams, out: PathsRun) -> None:
    """One seam by every planner (ours fixed, ours free, the grid), in that order."""
    label = (robot.name, seam.family, seam.index)
    entropy = [seed, seam.index, SEAM_FAMILIES.index(seam.family)]

    def ours(tolerance):
        solver = IkSolver(robot, rng=entropy, timeout=TIMEOUT)
        return lambda: plan_path(solver, seam.targets, seed=seam.start, params=params,
                                 tolerance=tolerance)

    for name, tolerance in ((OURS_FIXED, None), (OURS_FREE, FREE)):
        began = time.perf_counter()
        plan = ours(tolerance)()
        seconds = time.perf_counter() - began
        outcome = judge_path(robot, name, label, seam.targets, plan.q, plan.complete, seconds,
                             plan.reason, tolerance is not None, params)
        if with_memory and name == OURS_FREE:
            outcome.peak_bytes = traced(ours(tolerance))[1]
        out.seams.append(outcome)
    if not with_grid:
        return

    def by_grid():
        solver = IkSolver(robot, rng=entropy, timeout=TIMEOUT)
        return grid_plan(solver, seam.targets, seam.start, params, grid, solutions)

    began = time.perf_counter()
    q, reason, calls, nodes = by_grid()
    seconds = time.perf_counter() - began
    outcome = judge_path(robot, GRID, label, seam.targets, q, not reason, seconds, reason, True,
                         params)
    outcome.calls, outcome.nodes = calls, nodes
    if with_memory:
        outcome.peak_bytes = traced(by_grid)[1]
    out.seams.append(outcome)


def run_boxes(name: str, count: int, seed: int, out: PathsRun, show: bool) -> None:
    """The avoidance bench's box scenes (:func:`..avoidance.box_scenes`) of robot ``name``,
    each planned with avoidance at the fixed orientation and with a free spin (the same
    settings: :data:`..avoidance.TIMEOUT`, margin :data:`..avoidance.MARGIN`), judged: through
    (a point or a 0.02 rad edge sample in collision), around (complete, every point the margin
    clear, every check passes), failed (the plan ends at a named pose) or complete with a check
    failed."""
    params = PlannerParams()
    scenes = avoidance.box_scenes(name, count, seed)
    for index, (robot, world, targets, start) in enumerate(
            progress_bar(scenes, f"{name} box scenes", "scene", show)):
        for planner, tolerance in ((OURS_FIXED, None), (OURS_FREE, FREE)):
            solver = IkSolver(robot, rng=seed, timeout=avoidance.TIMEOUT, collision=world,
                              collision_margin=avoidance.MARGIN)
            began = time.perf_counter()
            plan = plan_path(solver, targets, seed=start, params=params, tolerance=tolerance)
            seconds = time.perf_counter() - began
            outcome = judge_path(robot, planner, (name, "box", index), targets, plan.q,
                                 plan.complete, seconds, plan.reason, tolerance is not None,
                                 params)
            q = plan.q
            outcome.clearance = float(world.clearance(q)[0].min(initial=np.inf)) if len(q) \
                else math.inf
            outcome.edge_clearance = float(segment_clearance(world, q, EDGE_STEP)[0].min(
                initial=np.inf))
            if outcome.clearance < 0.0 or outcome.edge_clearance < 0.0:
                outcome.outcome = THROUGH
            elif not plan.complete:
                outcome.outcome = FAILED
                outcome.reason = plan.reason
            elif outcome.verified and outcome.clearance >= avoidance.MARGIN:
                outcome.outcome = AROUND
            else:
                outcome.outcome = UNCHECKED
            out.boxes.append(outcome)


def reason_kind(reason: str) -> str:
    """A plan's reason with its numbers as '#', the ladder's counts left out: the kind of
    failure."""
    tail = reason.split("); ", 1)[1] if "); " in reason else reason
    return re.sub(r"-?\d+(\.\d+)?(e-?\d+)?", "#", tail)


def run_paths(robots, seams: int = 40, grid_seams: int = 20, memory_seams: int = 2,
              boxes: int = 40, grid: int = 36, solutions: int = GRID_SOLUTIONS, seed: int = 0,
              progress: bool = False) -> PathsRun:
    """The paths part on every robot: the kernels warmed up first (untimed), then the seams
    (:func:`run_seams`) and the box scenes (:func:`run_boxes`)."""
    out = PathsRun(settings=dict(seams=seams, grid_seams=grid_seams, memory_seams=memory_seams,
                                 boxes=boxes, grid=grid, solutions=solutions))
    for name in robots:
        robot = load_robot(name)
        warm_up(robot)
        run_seams(robot, seams, grid_seams, memory_seams, grid, solutions, seed, out, progress)
        if boxes:
            run_boxes(name, boxes, seed, out, progress)
    return out
