"""The approach: a timed joint-space move from where the arm is to where a planned path begins.

:func:`plan_approach` tries the straight line in joint space first. With a collision model
(which may hold world obstacles) the line is checked as the planner checks its edges
(:func:`.edges.segment_clearance`: samples every ``check_step`` rad, max over joints); when it
is blocked, a small RRT-Connect in joint space within the limits goes around, its path then
shortened by random shortcuts. The waypoints are timed by :func:`.timing.time_parameterize`
(the compiled TOPP-RA, at rest at both ends) and the controller's quintic spline between them
(:func:`.timing.sample_quintic`) is checked too, since the arm follows the spline, not the
straight segments. Units: radians, seconds, metres.

Rules:

- **Start below the margin.** The arm may already be closer to something than ``margin`` (or
  the request's margin may be larger than the one it was planned with). Every checked sample
  after the start must then keep ``floor = min(margin, clearance at the start)``: the approach
  never goes closer to anything than the arm already is, and moves at the margin otherwise. A
  start in collision (clearance < 0) is refused; so is a goal closer than ``margin`` (it is
  the first point of a path that keeps the margin).
- **Spline check.** Around a corner of a detour the quintic cuts or bulges beyond the checked
  segments. Its samples (consecutive ones at most ``check_step`` apart in joint space) must keep
  the floor and the joint limits. When they do not, the waypoints are densified along their
  segments (at most ``DENSIFY_STEPS`` rad apart, then finer: short segments leave the spline
  little room to stray) and retimed; as a last resort the arm stops at every corner (each
  segment is then timed from rest to rest, and a rest-to-rest quintic is the straight segment
  itself). Refused by name if even that fails.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .edges import segment_clearance
from .timing import sample_quintic, time_parameterize

EXTEND_STEP = 0.3              # [rad] max joint move of one RRT extension (max over joints)
SHORTCUT_TRIES = 64            # random shortcuts tried on a detour
DENSIFY_STEPS = (8.0, 2.0)     # spline retries: waypoints at most this many check_steps apart
SAME = 1e-12                   # [rad] a start this close to the goal is already there


class ApproachRefused(ValueError):
    """No clear approach: the start or goal collides, or neither the straight line nor a way
    around is clear. The message names the pair with :meth:`.CollisionModel.words`; the margin
    it quotes is the floor kept (the start's own clearance when that is below the margin)."""


@dataclass(frozen=True)
class Approach:
    """A timed joint-space move from a start to a goal, ready for a ``JointTrajectory``.

    ``q`` (K, n) [rad] the waypoints, ``q[0]`` the start and ``q[-1]`` the goal exactly (a
    point repeated, 1 ms apart, where the arm stops at a corner); ``times`` (K,) [s] from 0,
    strictly increasing; ``velocities`` (K, n) [rad/s] and ``accelerations`` (K, n)
    [rad/s^2], zero at both ends. K = 1 (``q`` = [start], duration 0) when the start is within
    1e-12 rad of the goal: the caller has nothing to send. ``max_joint_move`` [rad] max over
    joints of |goal - start|; ``clearance`` [m] the smallest clearance on the checked samples
    of the controller's spline, the start included (inf without a model); ``detour``: the
    straight line was blocked and this goes around; ``checked``: how many configurations'
    clearance was computed (straight line, search, spline checks).
    """

    q: np.ndarray
    times: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    max_joint_move: float
    clearance: float
    detour: bool
    checked: int

    @property
    def duration(self) -> float:
        """Time [s] from the start to the goal."""
        return float(self.times[-1])


def plan_approach(robot, start, goal, *, model=None, margin: float = 0.0,
                  check_step: float = 0.02, timeout: float = 0.5, rng=None,
                  max_velocity=None, max_acceleration=None, velocity_scaling: float = 1.0,
                  acceleration_scaling: float = 1.0) -> Approach:
    """A clear, timed approach from ``start`` (n,) [rad] to ``goal`` (n,) [rad], both within
    the robot's joint limits (1e-9 rad of slack; ValueError naming the joint otherwise).

    ``model``: a :class:`.collision.CollisionModel` (None: no collision check); ``margin`` [m]
    the clearance to keep (see the module's rules for a start below it); ``check_step`` [rad]
    the largest joint-space gap between checked samples (max over joints); ``timeout`` [s] for
    the search of a way around (the timing and checks after it come on top, a few ms);
    ``rng`` a ``np.random.Generator`` or seed for that search (None: fresh entropy).
    ``max_velocity`` (n,) [rad/s] and ``max_acceleration`` (n,) [rad/s^2] default to the
    robot's (required: ValueError when neither is given), scaled by ``velocity_scaling`` and
    ``acceleration_scaling`` in (0, 1], as for paths. Raises :class:`ApproachRefused`.
    """
    start, goal = _within_limits(robot, start, "start"), _within_limits(robot, goal, "goal")
    vmax = _limit(max_velocity, robot.max_velocity, "max_velocity", robot.dof)
    amax = _limit(max_acceleration, robot.max_acceleration, "max_acceleration", robot.dof)
    if not check_step > 0 or not timeout >= 0 or not margin >= 0:
        raise ValueError("check_step must be > 0 rad, timeout >= 0 s and margin >= 0 m")
    model = None if model is None else _Counted(model)
    floor, lowest = -np.inf, np.inf
    if model is not None:
        (c_start, c_goal), (k_start, k_goal) = model.clearance(np.stack([start, goal]))
        if c_start < 0:
            raise ApproachRefused("approach start in collision: "
                                  + model.words(int(k_start), float(c_start)))
        if c_goal < margin:
            raise ApproachRefused("approach goal too close: "
                                  + model.words(int(k_goal), float(c_goal), margin))
        floor, lowest = min(margin, float(c_start)), min(float(c_start), float(c_goal))
    move = float(np.max(np.abs(goal - start)))
    if move <= SAME:
        zero = np.zeros((1, robot.dof))
        return Approach(start[None], np.zeros(1), zero, zero.copy(), move, lowest, False,
                        0 if model is None else model.count)

    path, detour = np.stack([start, goal]), False
    if model is not None:
        edges, where = segment_clearance(model, path, check_step)
        if edges[0] < floor:
            found = _rrt_connect(model, robot, start, goal, floor, check_step,
                                 np.random.default_rng(rng), time.perf_counter() + timeout)
            if found is None:
                d = goal - start
                at = float((where[0] - start) @ d / (d @ d))
                raise ApproachRefused(f"approach blocked: {_words(model, where[0], floor)} at "
                                      f"{at:.2f} of the straight line; no way around found in "
                                      f"{timeout:g} s")
            path, detour = found, True
    timed, lowest = _timed_and_checked(robot, model, path, floor, lowest, check_step, vmax,
                                       amax, velocity_scaling, acceleration_scaling)
    q, times, vel, acc = timed
    return Approach(q, times, vel, acc, move, lowest, detour, 0 if model is None else model.count)


# ---------------------------------------------------------------------------------------------


def _within_limits(robot, q, what: str) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (robot.dof,) or not np.all(np.isfinite(q)):
        raise ValueError(f"approach {what} must be {robot.dof} finite joint positions, got "
                         f"{q.shape}")
    outside = np.flatnonzero((q < robot.lower - 1e-9) | (q > robot.upper + 1e-9))
    if len(outside):
        i = int(outside[0])
        raise ValueError(f"approach {what}: {robot.joint_names[i]} = {q[i]:.4g} rad is outside "
                         f"its limits [{robot.lower[i]:.4g}, {robot.upper[i]:.4g}] rad")
    return q


def _limit(given, robots, name: str, dof: int) -> np.ndarray:
    value = robots if given is None else given
    if value is None:
        raise ValueError(f"{name} is required: the robot has none")
    return np.asarray(value, dtype=float).reshape(dof)


class _Counted:
    """A collision model that counts the configurations whose clearance it computes."""

    def __init__(self, model):
        self.model, self.count = model, 0

    def clearance(self, q):
        q = np.atleast_2d(q)
        self.count += len(q)
        return self.model.clearance(q)

    def words(self, k: int, d: float, margin: float = 0.0) -> str:
        return self.model.words(k, d, margin)


def _words(model, q: np.ndarray, floor: float) -> str:
    """A refusal's words for configuration q (n,) against the floor [m]."""
    d, k = model.clearance(q)
    return model.words(int(k[0]), float(d[0]), max(floor, 0.0))


def _clear(model, a: np.ndarray, b: np.ndarray, floor: float, step: float) -> bool:
    """Whether the edge a -> b (n,) keeps the floor at its samples and at b."""
    edge, _ = segment_clearance(model, np.stack([a, b]), step)
    return edge[0] >= floor and model.clearance(b)[0][0] >= floor


class _Tree:
    """An RRT: nodes (M, n) [rad] and each one's parent (-1: the root)."""

    def __init__(self, root: np.ndarray):
        self.nodes, self.parent, self.size = np.empty((64, len(root))), [-1], 1
        self.nodes[0] = root

    def nearest(self, q: np.ndarray) -> int:
        return int(np.argmin(np.sum((self.nodes[:self.size] - q) ** 2, axis=1)))

    def add(self, q: np.ndarray, parent: int) -> int:
        if self.size == len(self.nodes):
            self.nodes = np.concatenate([self.nodes, np.empty_like(self.nodes)])
        self.nodes[self.size] = q
        self.parent.append(parent)
        self.size += 1
        return self.size - 1

    def branch(self, i: int) -> list:
        """The nodes from i up to the root."""
        out = []
        while i >= 0:
            out.append(self.nodes[i].copy())
            i = self.parent[i]
        return out


def _extend(tree: _Tree, target: np.ndarray, clear) -> tuple[int, bool]:
    """One step of at most EXTEND_STEP from the node nearest ``target`` towards it: (the new
    node, -1 when blocked; whether it is ``target``)."""
    near = tree.nearest(target)
    q = tree.nodes[near]
    gap = float(np.max(np.abs(target - q)))
    reached = gap <= EXTEND_STEP
    new = target if reached else q + (EXTEND_STEP / gap) * (target - q)
    if not clear(q, new):
        return -1, False
    return tree.add(new, near), reached


def _rrt_connect(model, robot, start, goal, floor, step, rng, deadline) -> np.ndarray | None:
    """RRT-Connect (Kuffner and LaValle 2000) from start to goal (n,) within the joint limits,
    every edge keeping the floor; the path shortened by random shortcuts. (K, n) or None."""
    def clear(a, b):
        return _clear(model, a, b, floor, step)

    trees = [_Tree(start), _Tree(goal)]          # trees[0] grows from the start
    grow = 0
    path = None
    while path is None and time.perf_counter() < deadline:
        a, b = trees[grow], trees[1 - grow]
        new, _ = _extend(a, rng.uniform(robot.lower, robot.upper), clear)
        if new >= 0:                             # pull the other tree towards the new node
            target = a.nodes[new]
            while True:
                other, reached = _extend(b, target, clear)
                if other < 0 or reached:
                    break
            if reached:
                ends = (new, other) if grow == 0 else (other, new)
                path = trees[0].branch(ends[0])[::-1] + trees[1].branch(ends[1])[1:]
        grow = 1 - grow
    if path is None:
        return None
    for _ in range(SHORTCUT_TRIES):
        i, j = sorted(rng.choice(len(path), 2, replace=False))
        if j - i > 1 and clear(path[i], path[j]):
            path = path[:i + 1] + path[j:]
    path[0], path[-1] = start, goal              # exactly (the trees hold copies)
    return np.array(path)


def _densified(path: np.ndarray, step: float) -> np.ndarray:
    """The path with points inserted along each segment, at most ``step`` rad apart."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        pieces = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
        out.append(a + np.arange(1, pieces + 1)[:, None] / pieces * (b - a))
    out = np.concatenate(out)
    out[-1] = path[-1]
    return out


def _stopping(path: np.ndarray) -> np.ndarray:
    """The path with each corner repeated: the timing stops there, each segment is straight."""
    return np.concatenate([path[:1], np.repeat(path[1:-1], 2, axis=0), path[-1:]])


def _timed_and_checked(robot, model, path, floor, lowest, step, vmax, amax, v_scale, a_scale):
    """Time the path and check the controller's spline through it; densify, then stop at the
    corners, when the spline strays. ((q, times, velocities, accelerations), the smallest
    clearance [m] on the spline), or ApproachRefused."""
    tries = [path] + [_densified(path, f * step) for f in DENSIFY_STEPS] + [_stopping(path)]
    for q in tries:
        timed = time_parameterize(q, vmax, amax, velocity_scaling=v_scale,
                                  acceleration_scaling=a_scale)
        t, points = _spline_samples(q, timed, step)
        outside = ~robot.within_limits(points)
        d, k = (model.clearance(points) if model is not None
                else (np.full(len(points), np.inf), None))
        low = (d < floor) | outside
        if not low.any():
            return (q, timed.times, timed.velocities, timed.accelerations), \
                min(lowest, float(d.min()))
    i = int(np.argmax(low))
    if outside[i]:
        j = int(np.argmax((points[i] < robot.lower) | (points[i] > robot.upper)))
        what = f"{robot.joint_names[j]} leaves its limits"
    else:
        what = model.words(int(k[i]), float(d[i]), max(floor, 0.0))
    raise ApproachRefused(f"approach refused: the timed trajectory strays at t = {t[i]:.3g} s "
                          f"of {timed.duration:.3g} s ({what}), even stopping at each corner")


def _spline_samples(q, timed, step: float) -> tuple[np.ndarray, np.ndarray]:
    """The controller's quintic through the timed path, sampled so that consecutive samples are
    at most ``step`` rad apart (max over joints): (t (S,), positions (S, n))."""
    samples = 2 + int(np.ceil(np.max(np.abs(np.diff(q, axis=0))) / step))
    while True:
        t, points, _, _ = sample_quintic(q, timed.times, timed.velocities, timed.accelerations,
                                         samples)
        if np.max(np.abs(np.diff(points, axis=0))) <= step:
            return t, points
        samples *= 2
