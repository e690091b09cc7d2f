"""The carried object: an object held by both tips at fixed grasps, moved along a 200-waypoint
path (a line or an arc), planned by issue 24's dual path planner (H4, ``core.dual_path``) and
judged by OUR FK.

The planner call this bench needs (:data:`PLANNER` names it)::

    plan_dual_path(tree, object_poses (W, 4, 4) [m], grasps (T, 4, 4) [m], seed (N,) [rad], *,
                   collision=None, timeout=None [s]) -> result
    result.q (W, N) [rad] or None, result.success (bool), result.message (str)

``grasps[k]``: tip k's pose in the object's frame, so tip k's target at waypoint i is
``object_poses[i] @ grasps[k]``, and tip b in tip a's frame is held at
``inv(grasps[a]) @ grasps[b]`` all along.

Cases: at a random configuration (collision-free with a model) the object's frame is put at the
middle of the tips' positions, turned as tip 0; the grasps follow. A **line** moves it by
0.2 m (LINE_LENGTH) along a random direction, its orientation fixed; an **arc** turns it by 60°
(ARC_ANGLE) about a random axis through a point 0.1 m (ARC_RADIUS) away, position and
orientation along. The
configuration is the planner's seed (it holds the object at the first waypoint).

Measured per path: completion (the planner's success with W rows of joints inside our limits
and every tip at its target within 1e-6 m / 1e-5 rad at every waypoint); the relative pose
error between the tips (tip b in tip a's frame against the grasps') at every waypoint and
between waypoints, along joint-linear interpolation sampled every 0.02 rad (SAMPLE_STEP) of
the largest joint motion; the largest joint step between waypoints [rad]; the plan time; the
smallest clearance at the waypoints and samples with a model.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ...core import pose_errors
from ...core.rotations import axis_angle_matrix
from ..common import ORIENTATION_TOLERANCE, POSITION_TOLERANCE
from ..peers.checks import LIMIT_SLACK
from .cases import collision_free

PLANNER = "pso_ik_ros.core.dual_path.plan_dual_path"
KINDS = ("line", "arc")
WAYPOINTS = 200
LINE_LENGTH = 0.2            # [m]
ARC_RADIUS = 0.1             # [m]
ARC_ANGLE = math.radians(60.0)
SAMPLE_STEP = 0.02           # [rad] joint-linear samples between waypoints, largest joint
HELD = (0.5e-3, math.radians(0.5))   # [m, rad] issue 24's "held within 0.5 mm / 0.5°"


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


def carry_cases(tree, count: int, seed: int, collision=None,
                waypoints: int = WAYPOINTS) -> list[CarryCase]:
    """``count`` paths per kind, from random grasps (stream ``seed + 2``)."""
    rng = np.random.default_rng(seed + 2)
    cases = []
    for kind in KINDS:
        starts, _ = collision_free(tree, count, rng, collision)
        for q in starts:
            tips = tree.fk(q)
            frame = np.array(tips[0])
            frame[:3, 3] = tips[:, :3, 3].mean(axis=0)
            grasps = np.linalg.solve(frame[None], tips)
            cases.append(CarryCase(kind, object_path(kind, frame, rng, waypoints), grasps, q))
    return cases


@dataclass
class CarryResult:
    """One planned path judged by our FK; errors in m and rad (NaN without joints)."""

    kind: str
    completed: bool
    plan_time: float                           # [s]
    message: str = ""
    point_relative: tuple = (math.nan, math.nan)     # largest at the waypoints
    between_relative: tuple = (math.nan, math.nan)   # largest at the samples between them
    tip_error: tuple = (math.nan, math.nan)          # largest of every tip to its target
    largest_step: float = math.nan             # [rad] between consecutive waypoints
    clearance: float = math.nan                # [m] smallest, waypoints and samples


def between(q: np.ndarray, step: float = SAMPLE_STEP) -> np.ndarray:
    """(S, N): joint-linear samples strictly between consecutive rows of q (W, N), each
    segment cut into ceil(largest joint motion / step) pieces."""
    samples = []
    for a, b in zip(q[:-1], q[1:]):
        pieces = max(1, math.ceil(float(np.max(np.abs(b - a))) / step))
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


def judge_path(tree, case: CarryCase, q, success: bool, plan_time: float, message: str = "",
               collision=None) -> CarryResult:
    """A planner's answer (q (W, N) or None) for ``case``, judged by our FK."""
    result = CarryResult(case.kind, False, plan_time, message)
    if q is None:
        return result
    q = np.asarray(q, dtype=float)
    if q.shape != (len(case.object_poses), tree.dof) or not np.all(np.isfinite(q)):
        result.message += f" (joints of shape {q.shape}, expected "\
                          f"{(len(case.object_poses), tree.dof)})"
        return result
    inside = bool(np.all(q >= tree.lower - LIMIT_SLACK) and np.all(q <= tree.upper + LIMIT_SLACK))
    position, angle = pose_errors(case.tip_targets(), tree.fk(q))
    result.tip_error = (float(np.max(position)), float(np.max(angle)))
    result.point_relative = tuple(float(np.max(e)) for e in relative_errors(tree, case, q))
    samples = between(q)
    if len(samples):
        result.between_relative = tuple(float(np.max(e))
                                        for e in relative_errors(tree, case, samples))
    result.largest_step = float(np.max(np.abs(np.diff(q, axis=0)))) if len(q) > 1 else 0.0
    if collision is not None:
        every = np.concatenate([q, samples])
        result.clearance = float(np.min(collision.clearance(every)[0]))
    result.completed = bool(success) and inside and \
        result.tip_error[0] <= POSITION_TOLERANCE and result.tip_error[1] <= ORIENTATION_TOLERANCE
    return result


def dual_path_planner() -> Callable:
    """H4's ``plan_dual_path``; ImportError while ``core.dual_path`` is not there."""
    from ...core.dual_path import plan_dual_path
    return plan_dual_path


@dataclass
class CarryRun:
    """The carried-object part: its status ("ok" or why not run) and one result per path."""

    status: str
    results: list = field(default_factory=list)


def run_carry(tree, count: int, seed: int, collision=None, timeout: float | None = None,
              planner: Callable | None = None, waypoints: int = WAYPOINTS) -> CarryRun:
    """``count`` paths per kind through ``planner`` (default: H4's), timed and judged."""
    if planner is None:
        try:
            planner = dual_path_planner()
        except ImportError as exc:
            return CarryRun(f"{PLANNER} does not import ({exc}); issue 24's dual path "
                            f"planner (H4) is not in this tree yet")
    run = CarryRun("ok")
    for case in carry_cases(tree, count, seed, collision, waypoints):
        start = time.perf_counter()
        answer = planner(tree, case.object_poses, case.grasps, case.start.copy(),
                         collision=collision, timeout=timeout)
        elapsed = time.perf_counter() - start
        run.results.append(judge_path(tree, case, getattr(answer, "q", None),
                                      bool(getattr(answer, "success", False)), elapsed,
                                      str(getattr(answer, "message", "")), collision))
    return run
