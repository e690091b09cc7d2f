"""Cartesian paths as a search over the arm's whole solution set: a ladder graph.

A 7- or 8-joint arm has a whole family of solutions for each pose. :func:`plan_path` builds
ROS-Industrial Descartes' ladder graph over fast, diverse IK:

1. a rung of distinct solutions of the first pose (:meth:`.IkSolver.solve_many`, the one
   nearest the seed first), tracked all at once pose by pose (one batched Levenberg-Marquardt
   per pose, :class:`.tracking.Tracker`): every tracked solution is a node of its pose's rung;
2. edges join consecutive rungs wherever every joint step is within ``max_joint_step``;
   dynamic programming finds the path of least cost, the sum of squared joint steps weighted
   by joint plus the distance of the first point from the seed (the robot's current
   configuration);
3. where no path goes on, a new rung of distinct solutions of that pose is tracked backward
   to the start and forward to the end, and the search runs again (``anchors`` times at most);
   a jerky path (:func:`.paths.jerks`: a burst, or a hump near a singularity) is ranked by its
   steps alone (unless jerkier so), then gets such rungs at its worst pose and either side;
4. a smoothing pass moves each point of the chosen path in its pose's null space towards its
   neighbours (:func:`.kernels.smooth_path`), keeping every pose;
5. each edge is checked where a controller goes, at joint-space interpolation points: the
   tool must stay within ``max_cartesian_deviation`` of the requested segment. An edge that
   strays is dropped and the search runs again; if nothing else gets through, the path ends
   before it (:mod:`.edges`).

With a ``tolerance`` (:class:`.PoseTolerance`), every step works inside its region about each
pose: the rungs and the tracking land anywhere inside, the smoothing spends its freedom, the
edges are checked outside it and the results judged so (:func:`plan_path`).

With a collision model on the solver (:attr:`.IkSolver.collision`), every node of the graph
keeps the solver's ``collision_margin`` (a tracked solution that comes closer ends its
branch), every chosen edge is sampled every ``collision_step`` rad (max over joints) and must
be clear (above 0 m; a colliding edge is dropped like a straying one), and a smoothed point
that loses its margin is put back.

When no complete path exists, the plan is the path to the furthest pose reached
(``fraction``, ``first_failed_index``). A preset without the local solver (the paper's) tracks
greedily instead: each pose solved by the full solver seeded with the previous answer (the
paper's elitism). Units: metres, radians.
"""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass, replace

import numpy as np

from . import kernels
from .costs import pose_errors
from .edges import edge_crossing, edge_deviation
from .local import LocalParams, lm_config, region_errors
from .modes import Goals, SearchParams, distinct_rows
from .pose_tolerance import EXACT, PoseTolerance
from .paths import jerks
from .solver import IkResult, IkSolver
from .targets import random_configurations
from .tolerances import Tolerances
from .tracking import PlanAborted, Tracker, track_rows


@dataclass(frozen=True)
class PlannerParams:
    """Parameters of :func:`plan_path`."""

    max_joint_step: float = 0.5          # largest joint change between consecutive poses [rad]
                                         # (MoveIt's jump threshold); a larger one fails the pose
    branches: int = 8                    # distinct solutions of a rung's pose, tracked together
    distinct: float = 0.3                # two solutions closer than this (max |dq|) are one [rad]
    limit_gain: float = 0.0              # null-space pull per tracked pose on a joint near its
                                         # limit, as a fraction of its range (0: none; the graph
                                         # and the smoothing keep the path smooth without it)
    seed_weight: float = 0.05            # cost of the first point's distance from the seed
                                         # [1/rad] beside the squared steps [rad^2]: 1 rad
                                         # nearer the seed is worth one 0.22 rad step, so a
                                         # smooth branch wins over a near but jerky one
    joint_weights: tuple | None = None   # weight of each joint's squared step (None: all 1)
    iterations: int = 80                 # Levenberg-Marquardt iterations per pose and branch
                                         # (a nearly singular pose needs many; 40 ended all)
    anchors: int = 4                     # rungs of new solutions added where the graph breaks
    anchor_generations: int = 3          # search generations of one rung's solve_many (a count,
                                         # not a time: plans repeat for a given rng)
    anchor_timeout: float = 0.05         # a cap on one rung's solve_many [s]
    smoothing_sweeps: int = 8            # null-space smoothing sweeps over the chosen path
    max_cartesian_deviation: float = 1e-3   # tool distance from the requested segment at the
                                         # joint-space interpolation points of each edge [m]
                                         # (with a tolerance: outside its box)
    max_angular_deviation: float = 0.02  # with a tolerance: the tool's angle outside its
                                         # rotation bounds or cone about the slerped targets at
                                         # those points [rad] (0.02 rad tilts a point 50 mm
                                         # along the tool by max_cartesian_deviation)
    deviation_step: float = 0.02         # interpolation points every this much joint motion
                                         # (max over joints) [rad], at least 3 per edge
    collision_step: float = 0.02         # collision samples along an edge every this much
                                         # joint motion (max over joints) [rad]
    collision_repairs: int = 4           # tracked solutions a pose that came too close and are
                                         # moved clear by the penalised search (the rest end)
    repair_timeout: float = 0.005        # a cap on one repair [s]

    def __post_init__(self) -> None:
        for name in ("branches", "iterations", "anchors", "smoothing_sweeps",
                     "anchor_generations", "collision_repairs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"PlannerParams: {name} must be an integer, got {value!r}")
        if not (self.max_joint_step > 0 and self.branches >= 1 and self.distinct >= 0
                and self.limit_gain >= 0 and self.seed_weight >= 0 and self.iterations >= 1
                and self.anchors >= 0 and self.anchor_timeout > 0
                and self.anchor_generations >= 1 and self.smoothing_sweeps >= 0
                and self.max_cartesian_deviation > 0 and self.deviation_step > 0
                and self.max_angular_deviation > 0
                and 0 < self.collision_step <= 0.02 and self.collision_repairs >= 0
                and self.repair_timeout > 0):
            raise ValueError("PlannerParams: max_joint_step, anchor_timeout, "
                             "max_cartesian_deviation, max_angular_deviation, "
                             "deviation_step, repair_timeout > 0; 0 < "
                             "collision_step <= 0.02 rad; branches, iterations >= 1; distinct, "
                             "limit_gain, seed_weight, anchors, smoothing_sweeps, "
                             "collision_repairs >= 0")
        if self.joint_weights is not None and (
                len(self.joint_weights) == 0
                or not all(isinstance(w, (int, float, np.floating, np.integer))
                           and np.isfinite(w) and w >= 0 for w in self.joint_weights)):
            raise ValueError("PlannerParams: joint_weights must be finite numbers >= 0, one "
                             "per joint")


@dataclass(frozen=True)
class PathPlan:
    """A planned path: one IkResult per pose solved (the solved prefix when incomplete).

    q (solved, n) [rad]; fraction: solved / poses; first_failed_index: -1 when complete;
    joint_steps (solved - 1,): largest joint change between consecutive poses [rad];
    joint_length: sum over steps of the Euclidean joint change [rad]; branches_tried:
    solutions the rungs started from; max_deviation: the largest tool distance from the
    requested segments at the interpolation points checked [m] (with a tolerance: outside its
    box), max_angular_deviation the largest angle outside its rotation bounds or cone [rad];
    solve_time [s]; reason: how it ended; tolerance: the region about every pose the plan
    used (:class:`.PoseTolerance`; EXACT: none), the results' success and errors judged as the
    distance outside it, their ``pose`` the tool pose reached (the spin chosen). The results'
    ``cost`` is NaN (the planner tracks by local steps, not by the swarm's objective) and their
    ``solve_time`` the whole plan's.
    """

    results: tuple[IkResult, ...]
    poses: int
    fraction: float
    first_failed_index: int
    joint_steps: np.ndarray
    joint_length: float
    branches_tried: int
    solve_time: float
    reason: str
    max_deviation: float = 0.0
    dof: int = 0                         # joints of the robot (the width of q)
    tolerance: PoseTolerance = EXACT     # the region about every pose
    max_angular_deviation: float = 0.0   # [rad], with a tolerance

    @property
    def q(self) -> np.ndarray:
        """The joints (solved, n) [rad]; (0, n) when nothing was solved."""
        return np.array([r.q for r in self.results]).reshape(len(self.results), self.dof)

    @property
    def complete(self) -> bool:
        return self.first_failed_index < 0


# the pull away from the joint limits (limit_gain) of the extra pulled branches
GREEDY_PULL = 0.02
# the LM settings that bring a rung's far starts to its pose
FAR_START_STEPS = LocalParams(max_iterations=30, max_step=0.5)
# a step over BURST_RATIO x the path's median step + BURST_MARGIN [rad], or over that x what
# its tool motion takes at the path's best rate + HUMP_MARGIN (:func:`.paths.jerks`), is jerky
BURST_RATIO, BURST_MARGIN, HUMP_MARGIN = 3.0, 0.02, 0.005
JERK_AROUND = 4                      # a jerky path's rungs: its worst pose and 4 either side
JERK_SMALL = 0.01                    # [rad] a jerk this small gets no rungs (a square's corner)
# the repair of a tracked solution that came too close: nearest the previous point, clear
REPAIR_GOALS = Goals(distance=1.0)
REPAIR_SEARCH = SearchParams(particles=6, max_generations=3)
# rounds of dropping bad edges and searching again (3 for straying edges alone; colliding
# edges get more, since a detour may need several)
DEVIATION_ROUNDS, COLLISION_ROUNDS = 3, 6


def ladder(layers, seed, params, weights, forbidden):
    """Dynamic programming over the rungs: layers[i] (M_i, n) the nodes of pose i. Returns
    the node index of the least-cost path at every pose it reaches (from pose 0 on) and its
    cost; the path stops where no edge (every joint step within max_joint_step, not in
    ``forbidden``: pose -> set of (node before, node)) goes on."""
    if not len(layers[0]):
        return [], np.inf
    cost = params.seed_weight * np.linalg.norm(layers[0] - seed, axis=1)
    back = []
    for i in range(1, len(layers)):
        before, here = layers[i - 1], layers[i]
        if not len(here):
            break
        d = here[None, :, :] - before[:, None, :]
        ok = np.max(np.abs(d), axis=2) <= params.max_joint_step
        for a, b in forbidden.get(i, ()):
            ok[a, b] = False
        total = np.where(ok, cost[:, None] + (d * d) @ weights, np.inf)
        arg = np.argmin(total, axis=0)
        new = total[arg, np.arange(len(here))]
        if not np.isfinite(new).any():
            break
        back.append(arg)
        cost = new
    node = int(np.argmin(cost))
    path = [node]
    for arg in reversed(back):
        node = int(arg[node])
        path.append(node)
    return path[::-1], float(np.min(cost))


def _repair(solver, model, params, region, target, q, previous) -> np.ndarray | None:
    """A clear solution of ``target`` (inside ``region``) near ``previous`` (n,) [rad] for a
    tracked one q (n,) that came too close: the swarm over the solution set in distance mode
    from q and the previous point, with the collision penalty (its null-space steps move the
    arm away), a few generations; None unless one is found within max_joint_step of
    ``previous``."""
    found = solver.search_solutions(target, q, REPAIR_GOALS, previous,
                                    time.perf_counter() + params.repair_timeout,
                                    params=REPAIR_SEARCH,
                                    generations=REPAIR_SEARCH.max_generations, model=model,
                                    margin=solver.collision_margin, region=region)
    for candidate in found.q:
        if np.max(np.abs(candidate - previous)) <= params.max_joint_step:
            return candidate
    return None


def _anchor(solver, target, seed, params, region=EXACT, library=True) -> np.ndarray:
    """A rung: up to ``branches`` solutions of one pose (inside ``region`` about it: they span
    its freedom too), ``distinct`` apart. Half are the nearest to ``seed``
    (:meth:`.IkSolver.solve_many` in distance mode, the nearest first); the rest come from
    far: the library's starts (unless not ``library``: they give the same rung each time) and
    random ones, all tracked to the pose at once, so that the rung also holds branches of
    other families."""
    robot = solver.robot
    near = solver.solve_many(target, max(1, params.branches // 2), seed=seed,
                             timeout=params.anchor_timeout, distinct=params.distinct,
                             mode="distance", generations=params.anchor_generations,
                             tolerance=region)
    kept = [r.q for r in near if r.success]
    count = params.branches - len(kept)
    if count > 0:
        starts = random_configurations(robot, 2 * count, solver.rng)
        if solver.params.starts and library:
            starts = np.concatenate([solver.starts(target, solver.params.starts), starts])
        q, ok = track_rows(robot, target, starts, FAR_START_STEPS, solver.tolerances,
                           limit_gain=0.0, region=region)
        model = solver.collision_checks()
        if model is not None and ok.any():
            ok[ok] = model.clearance(q[ok])[0] >= solver.collision_margin
        rows = np.concatenate([np.array(kept).reshape(-1, robot.dof), q[ok]])
        return rows[distinct_rows(rows, params.branches, params.distinct)]
    return np.array(kept).reshape(-1, robot.dof)


def plan_path(solver: IkSolver, targets, seed=None, params: PlannerParams | None = None,
              stop=None, progress=None, tolerance: PoseTolerance | None = None) -> PathPlan:
    """Joints for every pose of ``targets`` (N, 4, 4) [m], starting near ``seed`` (n,) [rad]
    (the robot's current configuration; None: mid-range), in the solver's tolerances; see the
    module docstring. ``stop()``: checked before every pose, raises :class:`PlanAborted` when
    true. ``progress(poses)``: called as poses are planned. The solver's own generators draw
    everything: a plan repeats for a given solver rng. ``tolerance``: one region about every
    pose, in its frame (:class:`.PoseTolerance`; None or EXACT: the exact poses): every point
    anywhere inside (the rungs, the tracking, the repairs and the smoothing range over its
    freedom), each edge checked outside it (:func:`.edges.edge_deviation`)."""
    started = time.perf_counter()
    params = params or PlannerParams()
    targets = np.asarray(targets, dtype=float)
    if targets.ndim != 3 or targets.shape[1:] != (4, 4) or not np.all(np.isfinite(targets)):
        raise ValueError("targets must be a finite (N, 4, 4) array of poses")
    robot = solver.robot
    poses = len(targets)
    if not poses:
        raise ValueError("targets must hold at least one pose")
    seed = solver.check_seed(seed)
    seed = robot.mid if seed is None else seed
    weights = np.ones(robot.dof) if params.joint_weights is None else np.asarray(
        params.joint_weights, dtype=float)
    if weights.shape != (robot.dof,):
        raise ValueError(f"joint_weights has {weights.size} values, the robot has {robot.dof} "
                         f"joints")
    region = EXACT if tolerance is None else tolerance
    if not isinstance(region, PoseTolerance):
        raise ValueError(f"tolerance must be a PoseTolerance or None, got {tolerance!r}")
    region = EXACT if region.exact else region
    if not solver.params.refine:
        return _greedy(solver, targets, seed, params, started, stop, progress, region)
    local = LocalParams(max_iterations=params.iterations, max_step=min(0.2, params.max_joint_step))
    layers = [[] for _ in range(poses)]
    model, margin = solver.collision_checks(), solver.collision_margin
    tracker = Tracker(robot, targets, local, solver.tolerances, params.max_joint_step,
                      model=model, margin=margin, repairs=params.collision_repairs,
                      repair=functools.partial(_repair, solver, model, params, region),
                      stop=stop, region=region)
    blocked = tracker.blocked            # pose -> what a branch tracked there collided with
    reported = [0]

    def report(done):
        if progress is not None and done > reported[0]:
            reported[0] = done
            progress(done)

    def track(start_q, index, direction, limit_gain=params.limit_gain, report=None):
        return tracker.track(start_q, index, direction, limit_gain, report)[0]

    def add(q_all):
        for branch in q_all:
            for i in np.flatnonzero(np.isfinite(branch[:, 0])):
                layers[i].append(branch[i])

    def grow(pose, near, library=True):  # a new rung about near (n,) [rad], tracked both ways
        nonlocal tried
        new = _anchor(solver, targets[pose], near, params, region, library)
        tried += len(new)
        if len(new):
            add(track(new, pose, -1))
            add(track(new, pose, +1, report=report))
        return len(new)

    # 1. the first rung, tracked forward
    rung = _anchor(solver, targets[0], seed, params, region)
    tried = len(rung)
    if not len(rung) and model is not None:
        blocked.setdefault(0, "no solution of it is clear")
    if len(rung):
        add(track(rung, 0, +1, report=report))
        # the greedy tracker's own branch (the solver's first answer from the seed), and it
        # and the nearest solution pulled away from the limits as they go: in the graph, the
        # plan is never worse than either by its cost
        first = solver.solve(targets[0], seed=seed, tolerance=region)
        own = [first.q] if first.success else []
        if own:
            add(track(np.array(own), 0, +1))
        add(track(np.array(own + [rung[0]]), 0, +1, GREEDY_PULL))
    anchors, forbidden, rounds, ranking, seeded = 0, {}, 0, params, None
    while True:
        stacked = [np.array(layer).reshape(-1, robot.dof) for layer in layers]
        path, _ = ladder(stacked, seed, ranking, weights, forbidden)
        reached = len(path)
        if reached < poses and anchors < params.anchors and reached > 0:
            # 3. a new rung where the graph breaks, tracked both ways
            anchors += 1
            if grow(reached, stacked[reached - 1][path[-1]]):
                continue
        if not reached:
            why = "no solution of the first pose"
            if 0 in blocked:
                why += f" clear of collisions by {1e3 * margin:g} mm ({blocked[0]})"
            return _plan(robot, solver.tolerances, targets, np.zeros((0, robot.dof)), poses,
                         tried, started, why, 0.0, region)
        # 4. smoothing along the chosen branch, every pose kept
        q = np.array([stacked[i][k] for i, k in enumerate(path)])
        rough = q.copy()
        _smooth(robot, solver.tolerances, targets[:reached], q, weights, seed, params, region)
        if model is not None:            # a smoothed point that lost its margin goes back
            lost = model.clearance(q)[0] < margin
            q[lost] = rough[lost]
        # jerky: ranked by its steps alone (unless jerkier so), then rungs about its worst pose
        over = jerks(q, targets[:reached], BURST_RATIO, BURST_MARGIN, HUMP_MARGIN)
        if over.max(initial=0.0) > 0 and seeded is None and params.seed_weight > 0:
            ranking, seeded = replace(params, seed_weight=0.0), over.max()
            continue
        if ranking is not params and over.max(initial=0.0) > seeded:
            ranking = params
            continue
        if over.max(initial=0.0) > JERK_SMALL and anchors < params.anchors:
            # (and both rankings again: the new branches may be near the seed)
            anchors, at, ranking, seeded = anchors + 1, int(np.argmax(over)) + 1, params, None
            if sum(grow(i, q[i], library=False) for i in sorted(
                    {min(max(at + k, 0), reached - 1) for k in (-JERK_AROUND, 0, JERK_AROUND)})):
                continue
        # 5. where the controller goes: edges whose tool strays are dropped
        deviation, angular = edge_deviation(robot, q, targets[:reached], params.deviation_step,
                                            region)
        strays = (deviation > params.max_cartesian_deviation) | (
            angular > params.max_angular_deviation)
        crossing, first_crossing = np.zeros(len(deviation), bool), None
        if model is not None:            # and edges that pass through something
            first_crossing, edges = edge_crossing(model, q, params.collision_step)
            crossing = edges < 0.0
        bad = np.flatnonzero(strays | crossing)
        if len(bad) and rounds < (DEVIATION_ROUNDS if model is None else COLLISION_ROUNDS):
            rounds += 1
            for e in bad:
                forbidden.setdefault(int(e) + 1, set()).add((path[e], path[e + 1]))
            continue
        break
    how = (f"ladder graph over {sum(len(layer) for layer in stacked)} solutions "
           f"({tried} rung starts, {anchors} rungs added)")
    if len(bad):
        cut = int(bad[0]) + 1
        if crossing[cut - 1]:
            what = first_crossing[1]
        elif deviation[cut - 1] <= params.max_cartesian_deviation:
            what = (f"the tool turns {angular[cut - 1]:.3g} rad outside the tolerance between "
                    f"poses {cut - 1} and {cut} (max_angular_deviation "
                    f"{params.max_angular_deviation:g} rad)")
        else:
            what = (f"the tool strays {1e3 * deviation[cut - 1]:.3g} mm from the segment "
                    f"between poses {cut - 1} and {cut} (max_cartesian_deviation "
                    f"{1e3 * params.max_cartesian_deviation:g} mm)")
        return _plan(robot, solver.tolerances, targets, q[:cut], poses, tried, started,
                     f"{how}; {what}", float(np.max(deviation[:cut - 1], initial=0.0)), region,
                     float(np.max(angular[:cut - 1], initial=0.0)))
    report(reached)
    if reached < poses:
        how += (f"; no path goes on past pose {reached - 1}: pose {reached} is not solved "
                f"within tolerance and max_joint_step = {params.max_joint_step:g} rad of it")
        if reached in blocked:
            how += (f" clear of collisions by {1e3 * margin:g} mm (a branch there: "
                    f"{blocked[reached]})")
    return _plan(robot, solver.tolerances, targets, q, poses, tried, started, how,
                 float(np.max(deviation, initial=0.0)), region,
                 float(np.max(angular, initial=0.0)))


def _smooth(robot, tolerances: Tolerances, targets, q, weights, seed, params,
            region=EXACT) -> int:
    """The null-space smoothing pass (:func:`.kernels.smooth_path`) on q (N, n), in place,
    every pose kept within ``tolerances`` of ``region`` about it (its freedom spent on
    smoothness)."""
    if not params.smoothing_sweeps or len(q) < 2:
        return 0
    cfg = lm_config(LocalParams(max_iterations=6, max_step=0.2), tolerances, region=region)
    links, prismatic = robot.kernel_args
    return kernels.smooth_path(links, prismatic, robot.limits, np.ascontiguousarray(targets), cfg,
                               q, weights, np.ascontiguousarray(seed, dtype=float),
                               float(params.seed_weight), float(params.max_joint_step),
                               int(params.smoothing_sweeps))


def _greedy(solver, targets, seed, params, started, stop, progress, region) -> PathPlan:
    """Each pose solved by the full solver seeded with the previous answer (the paper's
    elitism), for presets without the local solver; ends at the first pose missed or reached
    by a step over max_joint_step. ``region``: each solve's tolerance."""
    q, why = [], ""
    previous = seed
    for i, target in enumerate(targets):
        if stop is not None and stop():
            raise PlanAborted(f"stopped at pose {i} of {len(targets)}")
        result = solver.solve(target, seed=previous, tolerance=region)
        if not result.success:
            why = f"; pose {i} not solved: {result.reason}"
            break
        step = float(np.max(np.abs(result.q - previous))) if q else 0.0
        if step > params.max_joint_step:
            why = (f"; pose {i}: a joint step of {step:.3g} rad, more than max_joint_step = "
                   f"{params.max_joint_step:g} rad")
            break
        q.append(result.q)
        previous = result.q
        if progress is not None:
            progress(i + 1)
    q = np.array(q).reshape(-1, solver.robot.dof)
    model = solver.collision_checks()
    if model is not None:
        first_crossing, _ = edge_crossing(model, q, params.collision_step)
        if first_crossing is not None:
            cut, words = first_crossing
            why, q = f"; {words}", q[:cut]
    deviation, angular = edge_deviation(solver.robot, q, targets[:len(q)],
                                        params.deviation_step, region)
    return _plan(solver.robot, solver.tolerances, targets, q, len(targets), 1, started,
                 "greedy, each pose from the previous one" + why,
                 float(np.max(deviation, initial=0.0)), region,
                 float(np.max(angular, initial=0.0)))


def _plan(robot, tolerances: Tolerances, targets, q, poses, tried, started, reason,
          deviation, region=EXACT, angular=0.0) -> PathPlan:
    """The PathPlan of the solved prefix q (M, n), each result's ``success`` by
    ``tolerances``, its errors the distances outside ``region`` (:func:`.local.region_errors`;
    EXACT: from the pose)."""
    q = np.asarray(q, dtype=float).reshape(-1, robot.dof)
    solved = len(q)
    reached = robot.fk(q).reshape(solved, 4, 4)
    if region.exact:
        position, angle = pose_errors(targets[:solved], reached)
    else:
        position, angle = np.array([region_errors(targets[i], reached[i], region)
                                    for i in range(solved)]).reshape(solved, 2).T
    ok = tolerances.met(position, angle)
    elapsed = time.perf_counter() - started
    results = tuple(IkResult(q=q[i], success=bool(ok[i]), position_error=float(position[i]),
                             orientation_error=float(angle[i]), cost=float("nan"), generations=0,
                             solve_time=elapsed, reason="planned", robot=robot)
                    for i in range(solved))
    steps = np.max(np.abs(np.diff(q, axis=0)), axis=1) if solved > 1 else np.zeros(0)
    length = float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum()) if solved > 1 else 0.0
    return PathPlan(results=results, poses=poses, fraction=solved / poses if poses else 0.0,
                    first_failed_index=-1 if solved == poses else solved, joint_steps=steps,
                    joint_length=length, branches_tried=tried,
                    solve_time=time.perf_counter() - started, reason=reason,
                    max_deviation=deviation, dof=robot.dof, tolerance=region,
                    max_angular_deviation=angular)
