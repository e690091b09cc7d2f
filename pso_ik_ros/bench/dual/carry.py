"""The carried object: an object held by both tips at fixed grasps, moved along a 200-waypoint
path (a line or an arc), planned by issue 24's dual path planner and judged by OUR FK.

The planner call (:data:`PLANNER`)::

    plan_dual_path(MultiIkSolver(tree, collision=model, collision_margin=0.01), tree.tip_names,
                   targets (W, 2, 4, 4) [m], start (N,) [rad],
                   relative=inv(grasps[0]) @ grasps[1],
                   params=DualPathParams(**FROM_START))   # as the node plans: from the start
    -> DualPathPlan: q (M, N) [rad] (the waypoints' rows and intermediate rows between them),
       waypoint_rows (solved,), complete

``grasps[k]``: tip k's pose in the object's frame, so tip k's target at waypoint i is
``object_poses[i] @ grasps[k]``, and tip 1 in tip 0's frame is held at
``inv(grasps[0]) @ grasps[1]`` all along.

Cases (random grasps): a random configuration in the limits, clear by the collision model by
at least 0.01 m, whose tool points are HANDS_APART (0.2 to 0.6 m) apart; the object's frame is
at the middle of the tool points, turned as tip 0, and the grasps follow. A **line** moves it by
0.2 m (LINE_LENGTH) along a random direction, its orientation fixed; an **arc** turns it by
30° (ARC_ANGLE) about a random axis through a point 0.1 m (ARC_RADIUS) from the object's
origin, position and orientation along (60°, a first guess, more often leaves the clear
reachable set of a random grasp). The configuration is the planner's seed (it holds the object
at the first waypoint).

Measured per path, by our FK: completion (the plan complete, W waypoint rows inside our limits,
every tip at its target within 1e-6 m / 1e-5 rad at every waypoint, the first row within the
node's start_tolerance of the start: the node publishes it); the relative pose error
between the tips (tip 1 in tip 0's frame against the grasps') at every waypoint, and between
points: at the plan's intermediate rows and along joint-linear interpolation from the start
through the rows, sampled every 0.02 rad (SAMPLE_STEP) of the largest joint motion; the
largest joint step between consecutive rows [rad]; the plan time (wall clock around the call);
the smallest clearance at the rows and samples (a collision: clearance <= 0). Not the plan's
self-reported figures: the bench's own judge. Where a plan stops short, the bench looks at that
waypoint itself (:func:`stop_diagnosis`): clear solutions from random starts, and from each a
plan on to the end and back to waypoint 0: "completable" (a complete path exists in another
branch: the planner's miss), "dead end" (solutions, none of which goes through), or "no clear
solution"; and the planner's own words are classified.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ...core import pose_errors
from ...core.multi import MultiGoals, RelativeGoal, TipGoal
from ...core.rotations import axis_angle_matrix
from ..common import ORIENTATION_TOLERANCE, POSITION_TOLERANCE
from ..peers.checks import LIMIT_SLACK
from .cases import DRAWS, MARGIN
from .solvers import multi_solver

PLANNER = "pso_ik_ros.core.dual_path.plan_dual_path"
KINDS = ("line", "arc")
WAYPOINTS = 200
LINE_LENGTH = 0.2            # [m]
ARC_RADIUS = 0.1             # [m]
ARC_ANGLE = math.radians(30.0)
HANDS_APART = (0.2, 0.6)     # [m] the tool points' distance at a grasp's configuration
SAMPLE_STEP = 0.02           # [rad] joint-linear samples between rows, largest joint
START_TOLERANCE = 0.01       # [rad] the node's start_tolerance: a plan starts where it holds
HELD = (0.5e-3, math.radians(0.5))   # [m, rad] issue 24's "held within 0.5 mm / 0.5°"
FEASIBLE_S = 0.5             # [s] the search for clear solutions of a point a plan stops at
TRIED = 4                    # of them (0.3 rad apart at least), each planned on from there
# what the bench finds where a plan stopped (:func:`stop_diagnosis`)
NONE, DEAD_END, COMPLETABLE = "no clear solution", "dead end", "completable"


@dataclass
class CarryCase:
    """kind ("line" or "arc"), object_poses (W, 4, 4) [m], grasps (T, 4, 4) [m] (tip k in the
    object's frame), start (N,) [rad]: a configuration holding it at the first waypoint."""

    kind: str
    object_poses: np.ndarray
    grasps: np.ndarray
    start: np.ndarray

    def tip_targets(self) -> np.ndarray:
        """(W, T, 4, 4): every tip's target at every waypoint."""
        return self.object_poses[:, None] @ self.grasps[None]


def _unit(rng) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def object_path(kind: str, start: np.ndarray, rng, waypoints: int = WAYPOINTS) -> np.ndarray:
    """(waypoints, 4, 4): a line or an arc of the object's frame from ``start`` (4, 4) [m]."""
    s = np.linspace(0.0, 1.0, waypoints)
    poses = np.repeat(start[None], waypoints, axis=0)
    if kind == "line":
        poses[:, :3, 3] += s[:, None] * LINE_LENGTH * _unit(rng)
        return poses
    if kind != "arc":
        raise ValueError(f"object_path: kind must be one of {KINDS}, got {kind!r}")
    axis = _unit(rng)
    offset = np.cross(axis, _unit(rng))
    centre = start[:3, 3] + ARC_RADIUS * offset / np.linalg.norm(offset)
    for i, t in enumerate(s):
        turn = axis_angle_matrix(axis, t * ARC_ANGLE)
        poses[i, :3, :3] = turn @ start[:3, :3]
        poses[i, :3, 3] = centre + turn @ (start[:3, 3] - centre)
    return poses


def grasp_configurations(tree, count: int, rng, collision=None,
                         margin: float = MARGIN) -> np.ndarray:
    """``count`` random configurations (count, N) in the limits whose tool points are
    HANDS_APART apart, with clearance >= ``margin`` [m] by ``collision`` when given.
    RuntimeError after 100 draws of DRAWS without enough."""
    rng = np.random.default_rng(rng)
    kept = []
    for _ in range(100):
        draw = tree.lower + rng.random((DRAWS, tree.dof)) * (tree.upper - tree.lower)
        tips = tree.fk(draw)
        apart = np.linalg.norm(tips[:, 0, :3, 3] - tips[:, 1, :3, 3], axis=-1)
        draw = draw[(apart >= HANDS_APART[0]) & (apart <= HANDS_APART[1])]
        if collision is not None and len(draw):
            clear = np.asarray(collision.clearance(draw)[0], dtype=float)
            draw = draw[(clear > 0) & (clear >= margin)]
        kept.append(draw)
        if sum(len(k) for k in kept) >= count:
            return np.concatenate(kept)[:count]
    raise RuntimeError(f"grasp_configurations: fewer than {count} configurations with the "
                       f"hands {HANDS_APART} m apart in {100 * DRAWS} draws")


def carry_cases(tree, count: int, seed: int, collision=None,
                waypoints: int = WAYPOINTS) -> list[CarryCase]:
    """``count`` paths per kind, from random grasps (stream ``seed + 2``)."""
    rng = np.random.default_rng(seed + 2)
    cases = []
    for kind in KINDS:
        for q in grasp_configurations(tree, count, rng, collision):
            tips = tree.fk(q)
            frame = np.array(tips[0])
            frame[:3, 3] = tips[:, :3, 3].mean(axis=0)
            grasps = np.linalg.solve(frame[None], tips)
            cases.append(CarryCase(kind, object_path(kind, frame, rng, waypoints), grasps, q))
    return cases


@dataclass
class CarryResult:
    """One planned path judged by our FK; errors in m and rad (NaN without joints). solved:
    waypoints with a row, in order; inserted: rows between waypoints; collisions: rows and
    samples at clearance <= 0 by the model."""

    kind: str
    completed: bool
    plan_time: float                           # [s]
    message: str = ""
    solved: int = 0
    inserted: int = 0
    point_relative: tuple = (math.nan, math.nan)     # largest at the waypoints
    between_relative: tuple = (math.nan, math.nan)   # largest at rows and samples between them
    tip_error: tuple = (math.nan, math.nan)          # largest of every tip to its target
    largest_step: float = math.nan             # [rad] between consecutive rows
    first_step: float = math.nan               # [rad] from the start to the first row
    clearance: float = math.nan                # [m] smallest, rows and samples
    collisions: int = 0
    failed_point: int = -1                     # the first waypoint without a row
    failed_point_kind: str = ""                # stop_diagnosis of failed_point

    def held_rows(self) -> bool:
        """The relative pose within HELD at every planned waypoint and between them (the
        planned prefix of an incomplete plan; false without rows)."""
        return self.solved > 0 and all(e <= h for e, h in zip(self.point_relative, HELD)) and \
            all(e <= h for e, h in zip(self.between_relative, HELD))

    def held(self) -> bool:
        """Completed, and held at every waypoint and between them."""
        return self.completed and self.held_rows()


def between(q: np.ndarray, step: float = SAMPLE_STEP) -> np.ndarray:
    """(S, N): joint-linear samples strictly between consecutive rows of q (W, N), each
    segment cut into ceil(largest joint motion / step) pieces, at least 2 (its midpoint is
    always sampled: steps under ``step`` are judged too)."""
    samples = []
    for a, b in zip(q[:-1], q[1:]):
        pieces = max(2, math.ceil(float(np.max(np.abs(b - a))) / step))
        t = np.arange(1, pieces)[:, None] / pieces
        samples.append(a + t * (b - a))
    return np.concatenate(samples) if samples else np.empty((0, q.shape[1]))


def relative_errors(tree, case: CarryCase, q: np.ndarray, a: int = 0,
                    b: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Tip b's pose in tip a's frame at configurations q (P, N), against the grasps'
    ``inv(grasps[a]) @ grasps[b]``: position (P,) [m] and angle (P,) [rad], by our FK."""
    poses = tree.fk(q)
    relative = np.linalg.solve(poses[:, a], poses[:, b])
    return pose_errors(np.linalg.solve(case.grasps[a], case.grasps[b]), relative)


def _largest(errors) -> tuple[float, float]:
    return tuple(float(np.max(e)) if len(e) else 0.0 for e in errors)


def judge_path(tree, case: CarryCase, q, success: bool, plan_time: float, message: str = "",
               collision=None, waypoint_rows=None) -> CarryResult:
    """A planner's answer for ``case`` judged by our FK: rows q (M, N) [rad] or None, and
    which rows are the waypoints (``waypoint_rows`` (solved,), increasing; None: every row is
    one, in order). ``success``: the planner's own word, needed for completion beside ours. The
    motion from ``case.start`` (where the hands hold the object) to the first row is judged
    between points like every other segment."""
    result = CarryResult(case.kind, False, plan_time, message)
    if q is None:
        return result
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != tree.dof or not len(q) or not np.all(np.isfinite(q)):
        result.message += f" (joints of shape {q.shape}, expected (M, {tree.dof}))"
        return result
    rows = np.arange(len(q)) if waypoint_rows is None else np.asarray(waypoint_rows, dtype=int)
    if not len(rows) or len(rows) > len(case.object_poses) or rows[0] != 0 or \
            np.any(np.diff(rows) <= 0) or rows[-1] >= len(q):
        result.message += f" (waypoint rows {rows.tolist()[:5]}... do not index {len(q)} rows)"
        return result
    result.solved, result.inserted = len(rows), len(q) - len(rows)
    inside = bool(np.all(q >= tree.lower - LIMIT_SLACK) and np.all(q <= tree.upper + LIMIT_SLACK))
    position, angle = pose_errors(case.tip_targets()[:len(rows)], tree.fk(q[rows]))
    result.tip_error = (float(np.max(position)), float(np.max(angle)))
    result.point_relative = _largest(relative_errors(tree, case, q[rows]))
    # from the start on: the hands hold the object there, so the motion to the first row is
    # judged as every other (a plan that starts in another family lets go of it on the way)
    samples = between(np.concatenate([np.asarray(case.start, dtype=float)[None], q]))
    others = np.concatenate([np.delete(q, rows, axis=0), samples])
    result.between_relative = _largest(relative_errors(tree, case, others)) if len(others) \
        else (0.0, 0.0)
    result.largest_step = float(np.max(np.abs(np.diff(q, axis=0)))) if len(q) > 1 else 0.0
    result.first_step = float(np.max(np.abs(q[0] - case.start)))
    if collision is not None:
        clear = np.asarray(collision.clearance(np.concatenate([q, samples]))[0], dtype=float)
        result.clearance = float(np.min(clear))
        result.collisions = int(np.sum(clear <= 0))
    result.completed = bool(success) and inside and len(rows) == len(case.object_poses) and \
        result.tip_error[0] <= POSITION_TOLERANCE and \
        result.tip_error[1] <= ORIENTATION_TOLERANCE and result.first_step <= START_TOLERANCE
    return result


def node_params():
    """The planner's settings as the node's ~/plan_dual_path uses them (FROM_START): the first
    point's solution the start's own, no rescues (a plan from another family of solutions would
    not start where the hands hold the object)."""
    from ...core.dual_path import FROM_START, DualPathParams
    return DualPathParams(**FROM_START)


def dual_path_planner() -> Callable:
    """``core.dual_path.plan_dual_path`` (issue 24)."""
    from ...core.dual_path import plan_dual_path
    return plan_dual_path


@dataclass
class CarryRun:
    """The carried-object part: its status ("ok" or why not run) and one result per path."""

    status: str
    results: list = field(default_factory=list)


def plan_case(tree, case: CarryCase, collision=None, rng=0, planner: Callable | None = None):
    """``planner`` (default: ``plan_dual_path``) on one case, with a fresh MultiIkSolver
    (:func:`.solvers.multi_solver`, seeded ``rng``, the model, no timeout of its own: the
    planner's timeouts bound every solve). Returns (rows (M, N) or None, waypoint rows or
    None, the planner's success, its message)."""
    planner = planner or dual_path_planner()
    solver = multi_solver(tree, rng, None, collision)
    relative = np.linalg.solve(case.grasps[0], case.grasps[1])
    plan = planner(solver, tree.tip_names, case.tip_targets(), case.start.copy(),
                   relative=relative, params=node_params())
    return (getattr(plan, "q", None), getattr(plan, "waypoint_rows", None),
            bool(getattr(plan, "complete", False)), str(getattr(plan, "message", "")))


def stop_diagnosis(tree, case: CarryCase, i: int, collision=None, rng=0,
                   planner: Callable | None = None) -> str:
    """What is at waypoint i of ``case``, where a plan stopped: up to TRIED distinct clear
    solutions (both tips at their targets, tip 1 in tip 0's frame at the grasps', the margin
    kept) by a MultiIkSolver from random starts (no seed) in FEASIBLE_S; from each, ``planner``
    on to the last waypoint and back to waypoint 0. NONE: no clear solution found (the path most
    likely leaves the clear reachable set there); DEAD_END: solutions, but no plan from any of
    them reaches the end and point 0 (the path is not completable through the branches found);
    COMPLETABLE: one does (a complete path exists, in another branch: the planner's miss)."""
    planner = planner or dual_path_planner()
    solver = multi_solver(tree, rng, FEASIBLE_S, collision)
    targets = case.tip_targets()
    relative = np.linalg.solve(case.grasps[0], case.grasps[1])
    goals = MultiGoals(tuple(TipGoal(n, t) for n, t in zip(tree.tip_names, targets[i])),
                       RelativeGoal(tree.tip_names[0], tree.tip_names[1], relative))
    found = [r.q for r in solver.solve_many(goals, TRIED, distinct=0.3) if r.success]
    if not found:
        return NONE
    for q in found:
        ahead = planner(multi_solver(tree, rng, None, collision), tree.tip_names, targets[i:],
                        q, relative=relative, params=node_params())
        if not getattr(ahead, "complete", False):
            continue
        back = planner(multi_solver(tree, rng, None, collision), tree.tip_names,
                       targets[:i + 1][::-1], q, relative=relative, params=node_params())
        if getattr(back, "complete", False):
            return COMPLETABLE
    return DEAD_END


def run_carry(tree, count: int, seed: int, collision=None, planner: Callable | None = None,
              waypoints: int = WAYPOINTS, progress=None) -> CarryRun:
    """``count`` paths per kind through ``planner`` (default: ``plan_dual_path``), timed
    (the solver's construction included) and judged. ``progress(kind, done, total)``."""
    run = CarryRun("ok")
    cases = carry_cases(tree, count, seed, collision, waypoints)
    for i, case in enumerate(cases):
        start = time.perf_counter()
        q, rows, success, message = plan_case(tree, case, collision, seed + 100 + i, planner)
        elapsed = time.perf_counter() - start
        result = judge_path(tree, case, q, success, elapsed, message, collision, rows)
        if not result.completed and result.solved < len(case.object_poses):
            result.failed_point = result.solved
            result.failed_point_kind = stop_diagnosis(tree, case, result.solved, collision,
                                                      seed + 100 + i, planner)
        run.results.append(result)
        if progress is not None:
            progress(case.kind, i + 1, len(cases))
    return run
