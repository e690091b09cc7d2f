"""Cartesian paths for two tips of a :class:`.tree.RobotTree` at once (issue 24): an object held
by both hands at fixed grasps (tip 1's pose in tip 0's frame fixed: ``relative``), or two tip
paths synchronised point by point. One ladder graph over the joint solutions of both tips
together (every joint of the tree: the SDA20D's torso is shared, so it moves one way for both).

:func:`plan_dual_path`:

1. a rung of distinct solutions of the first point (:meth:`.multi.MultiIkSolver.solve_many` in
   distance mode near the seed, plus the solver's own answer from the seed), each tracked
   forward point by point (:meth:`~.multi.MultiIkSolver.solve` seeded with the previous point's
   solution: both tip goals and, for an object, the relative goal); a branch ends where its
   point is not solved or a joint moves more than ``max_joint_step``;
2. dynamic programming over the rungs (:func:`.planner.ladder`: squared joint steps plus the
   first point's distance from the seed);
3. where no path goes on, a new rung of that point near the path's last solution, tracked
   backward and forward, and the search runs again (``anchors`` times at most);
4. each edge of the chosen path is sampled joint-linearly (no joint moving more than
   ``sample_step`` between samples): for an object, tip 1's pose in tip 0's frame must stay
   within ``relative_position_tolerance`` / ``relative_orientation_tolerance`` of
   ``relative``; with a collision model on the solver, every sample must be clear (> 0 m).
   An edge that fails gets an intermediate point, solved at the interpolated targets (the
   object's midpoint frame, or each tip's pose, lerp and slerp) seeded with the joint midpoint
   (else, for an object, the relative goal alone from there), and both halves are checked
   again, ``insert_depth`` levels at most. An edge that still fails is dropped and the search
   runs again (``edge_rounds`` times); then the path ends before it.

Units: metres, radians, seconds.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from .multi import MultiGoals, MultiIkSolver, RelativeGoal, TipGoal
from .planner import ladder
from .rotations import matrix_from_quaternion, quaternion_from_matrix, rotation_angle, slerp

# two tracked solutions of one point closer than this (max over joints) [rad] are one branch
MERGED = 1e-3
RESCUE_SEED_WEIGHT = 1e6        # [1/rad] a rescue's halves, and FROM_START: the first row at q
FROM_START = {"rescues": 0, "seed_weight": RESCUE_SEED_WEIGHT}   # from the seed's own solution


@dataclass(frozen=True)
class DualPathParams:
    """Parameters of :func:`plan_dual_path`."""

    max_joint_step: float = 0.5          # largest joint change between consecutive rows [rad]
    branches: int = 4                    # distinct solutions of a rung, tracked together
    distinct: float = 0.3                # two rung solutions closer than this are one [rad]
    seed_weight: float = 0.05            # cost of the first point's distance from the seed
                                         # [1/rad] beside the squared steps [rad^2]
    anchors: int = 4                     # rungs added where the graph breaks
    rung_timeout: float = 0.05           # a cap on one rung's solve_many [s]
    track_timeout: float = 1e-4          # a cap on one tracked solve [s]: the seed's LM and
                                         # one chunk of restarts (a far restart is a jump)
    sample_step: float = 0.02            # joint motion between edge samples (max over joints)
                                         # [rad]
    relative_position_tolerance: float = 2.5e-4     # tip 1 in tip 0's frame at edge samples
    relative_orientation_tolerance: float = 4.4e-3  # [m], [rad] (half of 0.5 mm, 0.5 deg)
    insert_depth: int = 5                # levels of intermediate points per edge (<= 31)
    edge_rounds: int = 4                 # rounds of dropping failed edges and searching again
    rescues: int = 4                     # clear solutions from random starts where a plan
                                         # stops, each planned on to the end and back to 0
    rescue_timeout: float = 0.5          # a cap on the search for them [s]

    def __post_init__(self) -> None:
        for name in ("branches", "anchors", "insert_depth", "edge_rounds", "rescues"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"DualPathParams: {name} must be an integer >= 0, got "
                                 f"{value!r}")
        if self.branches < 1:
            raise ValueError(f"DualPathParams: branches must be >= 1, got {self.branches}")
        for name in ("max_joint_step", "rung_timeout", "track_timeout", "sample_step",
                     "rescue_timeout",
                     "relative_position_tolerance", "relative_orientation_tolerance"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"DualPathParams: {name} must be a finite number > 0, got "
                                 f"{value!r}")
        for name in ("distinct", "seed_weight"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"DualPathParams: {name} must be a finite number >= 0, got "
                                 f"{value!r}")
        if self.sample_step > 0.02:
            raise ValueError(f"DualPathParams: sample_step must be <= 0.02 rad, got "
                             f"{self.sample_step!r}")


@dataclass(frozen=True)
class DualPathPlan:
    """A planned two-tip path.

    q (M, N) [rad]: every joint of the tree at each solved point, in order, with the
    intermediate points inserted between them (``waypoint_rows`` (solved,): the row of each
    solved point); solved: points solved in order (the prefix q covers); points: P; fraction:
    solved / P; first_failed_index: -1 when complete; reason: ``complete``, ``failed`` or
    ``stopped`` (``stop()``: q empty, solved 0); message: what happened, for a person.
    Judged by FK over the tips, at the solved points: max_position_error [m],
    max_orientation_error [rad] (against each tip's target); at the rows and at the edge
    samples (joint-linear, no joint moving more than ``sample_step``):
    max_relative_position_error [m], max_relative_orientation_error [rad] (tip 1 in tip 0's
    frame against ``relative``; 0 without one), clearance [m] (the least; inf without a
    collision model). max_joint_step [rad]: the largest joint change between consecutive rows;
    first_step [rad]: from the seed to the first row (the approach's, not in
    max_joint_step); inserted: intermediate rows; solve_time [s].
    """

    q: np.ndarray
    waypoint_rows: np.ndarray
    solved: int
    points: int
    fraction: float
    first_failed_index: int
    reason: str
    message: str
    max_position_error: float
    max_orientation_error: float
    max_relative_position_error: float
    max_relative_orientation_error: float
    max_joint_step: float
    first_step: float
    clearance: float
    inserted: int
    solve_time: float

    @property
    def complete(self) -> bool:
        return self.first_failed_index < 0


def relative_errors(poses: np.ndarray, relative: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tip 1's pose in tip 0's frame against ``relative`` (4, 4): poses (..., 2, 4, 4) ->
    (position [m], angle [rad]) (...,)."""
    a, b = poses[..., 0, :, :], poses[..., 1, :, :]
    rot = np.swapaxes(a[..., :3, :3], -1, -2)
    r = rot @ b[..., :3, :3]
    p = np.einsum("...ij,...j->...i", rot, b[..., :3, 3] - a[..., :3, 3])
    position = np.linalg.norm(p - relative[:3, 3], axis=-1)
    angle = rotation_angle(quaternion_from_matrix(r),
                           np.broadcast_to(quaternion_from_matrix(relative[:3, :3]),
                                           r.shape[:-2] + (4,)))
    return position, angle


def edge_samples(qa: np.ndarray, qb: np.ndarray, step: float) -> np.ndarray:
    """Joint-linear samples strictly inside the edge qa -> qb (N,) [rad], no joint moving more
    than ``step`` [rad] between consecutive ones (ends included in that spacing): (S, N)."""
    segments = int(max(1, math.ceil(float(np.max(np.abs(qb - qa))) / step)))
    t = np.arange(1, segments) / segments
    return qa[None] + t[:, None] * (qb - qa)[None]


def _interpolated(ta: np.ndarray, tb: np.ndarray, t: float, relative) -> np.ndarray:
    """Both tips' targets (2, 4, 4) at fraction t between ta and tb (2, 4, 4): for an object,
    its frame at the tips' midpoint (tip 0's rotation) lerped and slerped, the tips at their
    fixed offsets from it; else each tip's pose lerped and slerped."""
    def blend(a, b):
        out = np.eye(4)
        out[:3, 3] = (1.0 - t) * a[:3, 3] + t * b[:3, 3]
        quat = slerp(quaternion_from_matrix(a[:3, :3]), quaternion_from_matrix(b[:3, :3]),
                     np.array([t]))[0]
        out[:3, :3] = matrix_from_quaternion(quat)
        return out
    if relative is None:
        return np.array([blend(ta[0], tb[0]), blend(ta[1], tb[1])])
    frames = []
    for pair in (ta, tb):
        frame = pair[0].copy()
        frame[:3, 3] = 0.5 * (pair[0][:3, 3] + pair[1][:3, 3])
        frames.append(frame)
    middle = blend(frames[0], frames[1])
    offsets = np.linalg.inv(frames[0]) @ ta
    return middle[None] @ offsets


def plan_dual_path(solver: MultiIkSolver, names, targets, seed, relative=None,
                   params: DualPathParams | None = None, stop=None,
                   progress=None) -> DualPathPlan:
    """Joints of the whole tree for every point of ``targets`` (P, 2, 4, 4) [m]: see
    :func:`_plan_once` (the arguments) and the module docstring. Where that plan stops at a
    point b, up to ``params.rescues`` clear solutions of b from random starts (another family:
    the one tracked from the seed ends there) are each planned on to the end and back to point
    0 (without rescues of their own); the first that completes both ways is the plan, the two
    halves joined at its row of b (its first row is then away from the seed: ``first_step``)."""
    started = time.perf_counter()
    plan = _plan_once(solver, names, targets, seed, relative, params, stop, progress)
    params = params or DualPathParams()
    b = plan.solved
    if plan.reason != "failed" or not b or not params.rescues:
        return plan
    # both halves start at the rescue's solution q (the first rung holds q itself; a heavy
    # seed_weight picks it over any other node that reaches as far)
    names, targets, inner = tuple(names), np.asarray(targets, dtype=float), \
        replace(params, rescues=0, seed_weight=RESCUE_SEED_WEIGHT)
    goals = MultiGoals(tuple(TipGoal(n, t) for n, t in zip(names, targets[b])),
                       None if relative is None else RelativeGoal(names[0], names[1], relative))
    found = solver.solve_many(goals, params.rescues, timeout=params.rescue_timeout,
                              distinct=params.distinct)
    for q in (r.q for r in found if r.success):
        back = _plan_once(solver, names, targets[:b + 1][::-1], q, relative, inner, stop)
        if not back.complete:
            continue
        # its row of b may be another solution of b than q (the ladder's choice): on from it
        ahead = _plan_once(solver, names, targets[b:], back.q[0], relative, inner, stop)
        if not ahead.complete or np.max(np.abs(back.q[0] - ahead.q[0])) > 0.0:
            continue            # both halves must hold the same row of b
        rows = list(back.q[::-1]) + list(ahead.q[1:])
        marks = list(len(back.q) - 1 - back.waypoint_rows[::-1]) + \
            [len(back.q) - 1 + m for m in ahead.waypoint_rows[1:]]
        tree = solver.tree
        tips = [tree.tip_index(n) for n in names]
        return _plan(tree, tips, targets, relative, solver.collision, solver.check_seed(seed),
                     params, rows, marks, len(targets), "complete",
                     f"{plan.message}; rescued: a clear solution of point {b} from random "
                     f"starts planned on to the end ({ahead.message}) and back to point 0 "
                     f"({back.message})", started)
    return plan


def _plan_once(solver: MultiIkSolver, names, targets, seed, relative=None,
               params: DualPathParams | None = None, stop=None,
               progress=None) -> DualPathPlan:
    """Joints of the whole tree for every point of ``targets`` (P, 2, 4, 4) [m] (each point's
    pose of tip ``names[0]`` and of tip ``names[1]`` in the base frame), starting from ``seed``
    (N,) [rad] (the robot's configuration: the first point's solutions are sought near it).
    ``relative`` (4, 4): tip 1's pose in tip 0's frame, held at every point and between them
    (an object held at fixed grasps), or None (two synchronised tip paths). ``stop()``: checked
    at every point tracked; true ends the plan (reason ``stopped``). ``progress(done, total)``:
    points planned so far. See the module docstring. ValueError naming a bad argument."""
    started = time.perf_counter()
    params = params or DualPathParams()
    if not isinstance(params, DualPathParams):
        raise ValueError(f"params must be a DualPathParams, got {type(params).__name__}")
    tree = solver.tree
    names = tuple(names)
    if len(names) != 2 or names[0] == names[1]:
        raise ValueError(f"names must be two distinct tips, got {names}")
    for name in names:
        if name not in tree.tip_names:
            raise ValueError(f"names: unknown tip {name!r} (tips: {', '.join(tree.tip_names)})")
    targets = np.asarray(targets, dtype=float)
    if targets.ndim != 4 or targets.shape[1:] != (2, 4, 4) or not len(targets):
        raise ValueError(f"targets must be a (P, 2, 4, 4) array with P >= 1, got shape "
                         f"{targets.shape}")
    if not np.all(np.isfinite(targets)):
        raise ValueError("targets contains NaN or inf")
    seed = solver.check_seed(seed)
    if seed is None:
        raise ValueError("seed is required (the robot's configuration, (N,) rad)")
    if relative is not None:
        relative = np.asarray(relative, dtype=float)
        if relative.shape != (4, 4) or not np.all(np.isfinite(relative)):
            raise ValueError(f"relative must be a finite (4, 4) transform or None, got "
                             f"{relative!r}")
    total = len(targets)
    model = solver.collision
    tips = [tree.tip_index(n) for n in names]

    def goals_of(pair) -> MultiGoals:
        rel = None if relative is None else RelativeGoal(names[0], names[1], relative)
        return MultiGoals((TipGoal(names[0], pair[0]), TipGoal(names[1], pair[1])), rel)

    goals = [goals_of(pair) for pair in targets]
    packed = [solver.pack(g) for g in goals]          # checked once, solved many times
    layers: list[list[np.ndarray]] = [[] for _ in range(total)]
    reported = [0]

    class Stopped(Exception):
        pass

    def report(done):
        if progress is not None and done > reported[0]:
            reported[0] = done
            progress(done, total)

    def add(i, q) -> bool:
        """Keep q as a node of point i; False if a node there is the same (merged)."""
        for other in layers[i]:
            if np.max(np.abs(other - q)) <= MERGED:
                return False
        layers[i].append(q)
        return True

    def track(q, start, direction):
        """Carry q (a node of point start) to the next points until it fails or merges."""
        end = total if direction > 0 else -1
        for i in range(start + direction, end, direction):
            if stop is not None and stop():
                raise Stopped(i)
            r = solver.solve(packed[i], seed=q, timeout=params.track_timeout)
            if not r.success or np.max(np.abs(r.q - q)) > params.max_joint_step:
                return
            if not add(i, r.q):
                return
            q = r.q
            if direction > 0:
                report(i + 1)

    def rung(i, near, first=False):
        found = solver.solve_many(packed[i], params.branches, seed=near,
                                  timeout=params.rung_timeout, mode="distance",
                                  distinct=params.distinct)
        rows = [r.q for r in found if r.success]
        if first:
            own = solver.solve(packed[i], seed=near, timeout=params.rung_timeout)
            if own.success:
                rows.insert(0, own.q)
        return [q for q in rows if add(i, q)]

    weights = np.ones(tree.dof)
    try:
        if stop is not None and stop():
            raise Stopped(0)
        for q in rung(0, seed, first=True):
            report(1)
            track(q, 0, +1)
        anchors, rounds, forbidden = 0, 0, {}
        bridges, best = {}, None      # (edge, node, node) -> rows between; the best prefix
        while True:
            stacked = [np.array(layer).reshape(-1, tree.dof) for layer in layers]
            path, _ = ladder(stacked, seed, params, weights, forbidden)
            reached = len(path)
            if 0 < reached < total and anchors < params.anchors:
                anchors += 1
                new = rung(reached, stacked[reached - 1][path[-1]])
                for q in new:
                    track(q, reached, -1)
                    track(q, reached, +1)
                if new:
                    continue
            if not reached:
                return _plan(tree, tips, targets, relative, model, seed, params, [], [],
                             0, "failed", f"point 0 not solved: {_why(solver, goals[0], seed)}",
                             started)
            nodes = [stacked[i][k] for i, k in enumerate(path)]
            rows, marks, cut, why = [nodes[0]], [0], reached, ""
            for e in range(reached - 1):
                if stop is not None and stop():
                    raise Stopped(e)
                key = (e, path[e], path[e + 1])
                if key not in bridges:
                    bridges[key] = _bridge(solver, goals_of, relative, model, params, nodes[e],
                                           nodes[e + 1], targets[e], targets[e + 1],
                                           params.insert_depth)
                between = bridges[key]
                if between is None:
                    cut, why = e + 1, _edge_words(tree, tips, relative, model, params,
                                                  nodes[e], nodes[e + 1], e)
                    break
                rows += between + [nodes[e + 1]]
                marks.append(len(rows) - 1)
            if best is None or cut > best[2]:
                best = (rows, marks, cut, why, reached, nodes)
            if cut < reached and rounds < params.edge_rounds:
                rounds += 1
                forbidden.setdefault(cut, set()).add((path[cut - 1], path[cut]))
                continue
            # the furthest prefix of any round (a dropped edge may leave a shorter one)
            rows, marks, cut, why, reached, nodes = best
            break
    except Stopped as stopped:
        return _plan(tree, tips, targets, relative, model, seed, params, [], [], 0, "stopped",
                     f"stopped at point {stopped.args[0]} of {total}", started,
                     first_failed=int(stopped.args[0]))
    how = (f"ladder graph over {sum(len(layer) for layer in layers)} solutions "
           f"({anchors} rungs added)")
    if cut < reached:
        message = f"{how}; {why}"
    elif reached < total:
        message = (f"{how}; no path goes on past point {reached - 1}: point {reached} is not "
                   f"solved within max_joint_step = {params.max_joint_step:g} rad of it: "
                   f"{_why(solver, goals[reached], nodes[reached - 1])}")
    else:
        message = how
    report(cut)
    return _plan(tree, tips, targets, relative, model, seed, params, rows, marks, cut,
                 "complete" if cut == total else "failed", message, started)


def _why(solver, goals, near) -> str:
    """What the solver says of one point's goals from ``near``; with a relative goal, whether
    the point's own targets disagree with it."""
    r = solver.solve(goals, seed=near, timeout=0.05)
    words = f"solved only by a far solution ({r.message})" if r.success else r.message
    rel = goals.relative
    if rel is not None:
        pair = np.array([goals.tips[0].target, goals.tips[1].target])
        position, angle = relative_errors(pair, rel.pose)
        if not solver.tolerances.met(float(position), float(angle)):
            words += (f"; its targets put {rel.tip_b} {float(position):.3g} m, "
                      f"{float(angle):.3g} rad from the relative pose in {rel.tip_a}'s frame")
    return words


def _edge_check(tree, tips, relative, model, params, qa, qb) -> bool:
    """True when the edge qa -> qb keeps the relative pose (with one) and is clear (with a
    model) at its samples."""
    samples = edge_samples(qa, qb, params.sample_step)
    if not len(samples):
        return True
    if relative is not None:
        position, angle = relative_errors(tree.fk(samples)[:, tips], relative)
        if (np.max(position) > params.relative_position_tolerance
                or np.max(angle) > params.relative_orientation_tolerance):
            return False
    if model is not None and np.min(model.clearance(samples)[0]) <= 0.0:
        return False
    return True


def _edge_words(tree, tips, relative, model, params, qa, qb, e) -> str:
    samples = edge_samples(qa, qb, params.sample_step)
    words = []
    if relative is not None and len(samples):
        position, angle = relative_errors(tree.fk(samples)[:, tips], relative)
        words.append(f"the relative pose strays {1e3 * np.max(position):.3g} mm, "
                     f"{np.degrees(np.max(angle)):.3g} deg")
    if model is not None and len(samples):
        clear = model.clearance(samples)[0]
        if np.min(clear) <= 0.0:
            words.append(f"it collides ({model.describe(samples[int(np.argmin(clear))])})")
    return (f"the edge between points {e} and {e + 1} fails even with "
            f"{params.insert_depth} levels of intermediate points: " + "; ".join(words))


def _bridge(solver, goals_of, relative, model, params, qa, qb, ta, tb, depth):
    """Intermediate rows between qa and qb (N,) (targets ta, tb (2, 4, 4)) so that every edge
    passes :func:`_edge_check`: [] when this one does, None when ``depth`` levels do not
    suffice."""
    tree = solver.tree
    tips = [tree.tip_index(g.tip) for g in goals_of(ta).tips]
    if _edge_check(tree, tips, relative, model, params, qa, qb):
        return []
    if depth <= 0:
        return None
    middle = 0.5 * (qa + qb)
    tm = _interpolated(ta, tb, 0.5, relative)
    tries = [goals_of(tm)]
    if relative is not None:
        tries.append(MultiGoals((), RelativeGoal(tries[0].relative.tip_a,
                                                 tries[0].relative.tip_b, relative)))
    for goals in tries:
        r = solver.solve(goals, seed=middle, timeout=params.track_timeout)
        if not r.success or max(np.max(np.abs(r.q - qa)),
                                np.max(np.abs(r.q - qb))) > params.max_joint_step:
            continue
        left = _bridge(solver, goals_of, relative, model, params, qa, r.q, ta, tm, depth - 1)
        if left is None:
            continue
        right = _bridge(solver, goals_of, relative, model, params, r.q, qb, tm, tb, depth - 1)
        if right is None:
            continue
        return left + [r.q] + right
    return None


def _plan(tree, tips, targets, relative, model, seed, params, rows, marks, solved, reason,
          message, started, first_failed=None) -> DualPathPlan:
    """The DualPathPlan of rows (M, N) whose ``marks`` are the solved points, judged by FK."""
    q = np.array(rows, dtype=float).reshape(-1, tree.dof)
    marks = np.array(marks, dtype=np.int64)
    total = len(targets)
    position = orientation = rel_position = rel_angle = 0.0
    step = first = 0.0
    clearance = math.inf
    if len(q):
        poses = tree.fk(q)[:, tips]
        reached = poses[marks]
        wanted = targets[:solved]
        position = float(np.max(np.linalg.norm(reached[..., :3, 3] - wanted[..., :3, 3],
                                               axis=-1)))
        orientation = float(np.max(rotation_angle(quaternion_from_matrix(reached[..., :3, :3]),
                                                  quaternion_from_matrix(wanted[..., :3, :3]))))
        samples = np.concatenate([q] + [edge_samples(q[i], q[i + 1], params.sample_step)
                                        for i in range(len(q) - 1)])
        if relative is not None:
            p, a = relative_errors(tree.fk(samples)[:, tips], relative)
            rel_position, rel_angle = float(np.max(p)), float(np.max(a))
        if model is not None:
            clearance = float(np.min(model.clearance(samples)[0]))
        if len(q) > 1:
            step = float(np.max(np.abs(np.diff(q, axis=0))))
        first = float(np.max(np.abs(q[0] - seed)))
    if first_failed is None:
        first_failed = -1 if solved == total else solved
    return DualPathPlan(q=q, waypoint_rows=marks, solved=solved, points=total,
                        fraction=solved / total, first_failed_index=first_failed,
                        reason=reason, message=message, max_position_error=position,
                        max_orientation_error=orientation,
                        max_relative_position_error=rel_position,
                        max_relative_orientation_error=rel_angle, max_joint_step=step,
                        first_step=first, clearance=clearance,
                        inserted=int(len(q) - len(marks)),
                        solve_time=time.perf_counter() - started)
