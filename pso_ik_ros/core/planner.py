"""Cartesian paths over the arm's branches: many solutions tracked together, self-motion used to
stay away from the joint limits, no step larger than ``max_joint_step``.

A 7- or 8-joint arm has a whole family of solutions for each pose. The greedy tracker (each pose
seeded with the previous answer) follows one of them; when that one runs into a joint limit the
path fails although another branch would go through. The planner, after ROS-Industrial
Descartes' ladder graph and MoveIt's ``compute_cartesian_path``:

1. tracks greedily from the seed (the robot's current configuration); a complete path ends it;
2. else collects diverse solutions of the first pose and of the pose where tracking failed, and
   tracks all of them at once (one batched Levenberg-Marquardt per pose over every branch) —
   the first-pose set forward, the failure-pose set backward to the start and forward to the end;
3. keeps the complete branch with the least joint motion plus distance from the seed, else the
   branch that got furthest (``fraction``, ``first_failed_index``, as today).

Every tracking step adds a null-space motion that pulls the joints towards mid-range (it does
not move the tool), so paths that pass near a limit keep room to complete. Units: metres,
radians.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import kernels
from .costs import pose_errors
from .local import LocalParams, solve_batch
from .solver import IkResult, IkSolver
from .targets import random_configurations


@dataclass(frozen=True)
class PlannerParams:
    """Parameters of :func:`plan_path`."""

    max_joint_step: float = 0.5          # largest joint change between consecutive poses [rad]
                                         # (MoveIt's jump threshold); a larger one fails the pose
    branches: int = 8                    # diverse solutions tracked together when greedy fails
    distinct: float = 0.3                # two solutions closer than this (max |dq|) are one [rad]
    limit_gain: float = 0.02             # null-space pull per pose on a joint at its limit,
                                         # as a fraction of its range (0 in the middle 60 %)
    seed_weight: float = 1.0             # cost of distance from the seed vs joint motion
    iterations: int = 25                 # Levenberg-Marquardt iterations per pose and branch

    def __post_init__(self) -> None:
        if not (self.max_joint_step > 0 and self.branches >= 1 and self.distinct >= 0
                and self.limit_gain >= 0 and self.seed_weight >= 0 and self.iterations >= 1):
            raise ValueError("PlannerParams: max_joint_step > 0, branches >= 1, iterations >= 1, "
                             "distinct, limit_gain, seed_weight >= 0")


@dataclass(frozen=True)
class PathPlan:
    """A planned path: one IkResult per pose solved (the solved prefix when incomplete).

    q (solved, n) [rad]; fraction: solved / poses; first_failed_index: -1 when complete;
    joint_steps (solved - 1,): largest joint change between consecutive poses [rad];
    joint_length: sum over steps of the Euclidean joint change [rad]; branches_tried: 1 when
    greedy tracking completed; solve_time [s]; reason: how it ended. The results' ``cost`` is
    NaN (the planner tracks by local steps, not by the swarm's objective) and their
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

    @property
    def q(self) -> np.ndarray:
        return np.array([r.q for r in self.results]).reshape(len(self.results), -1)

    @property
    def complete(self) -> bool:
        return self.first_failed_index < 0


def track_rows(robot, target: np.ndarray, q_prev: np.ndarray, local: LocalParams,
               position_tolerance: float, orientation_tolerance: float, *,
               limit_gain: float = 0.02, position_only: bool = False):
    """Move every row of q_prev (B, n) [rad] to ``target`` (4, 4): first a self-motion step
    away from the joint limits, then batched Levenberg-Marquardt, each row on its own.
    Returns (q (B, n), success (B,))."""
    q = np.clip(np.array(q_prev, dtype=float, ndmin=2), robot.lower, robot.upper)
    if limit_gain > 0:
        q = self_motion(robot, q, limit_gain, position_only)
    out = solve_batch(robot, target, q, local, position_tolerance, orientation_tolerance,
                      position_only=position_only, every_row=True)
    return out.rows, out.solved


def self_motion(robot, q: np.ndarray, gain: float, position_only: bool = False) -> np.ndarray:
    """One null-space step (I - J^+ J) for rows q (B, n) [rad] (compiled:
    :func:`.kernels.self_motion`): joints in the outer 20 % of their range are pulled towards
    mid-range, harder the closer they are to a limit (``gain``: the pull at the limit, as a
    fraction of the range); the tool does not move to first order, and joints in the middle of
    their range feel nothing, so an ordinary path has no jitter. Returns a new array."""
    out = np.array(q, dtype=float, ndmin=2, order="C")
    links, prismatic = robot.kernel_args
    kernels.self_motion(links, prismatic, robot.limits, out, float(gain), bool(position_only))
    return out


def _distinct(candidates: np.ndarray, count: int, spacing: float) -> np.ndarray:
    """Up to ``count`` rows of candidates (K, n), each at least ``spacing`` (max |dq|) from the
    ones kept before it."""
    kept = []
    for row in candidates:
        if all(np.max(np.abs(row - other)) >= spacing for other in kept):
            kept.append(row)
        if len(kept) == count:
            break
    return np.array(kept).reshape(len(kept), candidates.shape[1])


def diverse_solutions(solver: IkSolver, target: np.ndarray, count: int, spacing: float,
                      rng: np.random.Generator) -> np.ndarray:
    """Up to ``count`` distinct solutions (K, n) of one pose: the library's nearest starts and
    random ones, all tracked to the pose at once; those inside tolerance, most distinct kept."""
    robot = solver.robot
    starts = random_configurations(robot, 4 * count, rng)
    if solver.params.starts:
        starts = np.concatenate([solver.starts(target, solver.params.starts), starts])
    local = LocalParams(max_iterations=30, max_step=0.5)
    q, ok = track_rows(robot, target, starts, local, solver.position_tolerance,
                       solver.orientation_tolerance, limit_gain=0.0,
                       position_only=solver.position_only)
    return _distinct(q[ok], count, spacing)


def _track(solver, targets, start_q, start_index, direction, params, local, stop=None):
    """Track branches (B, n), solved at pose ``start_index``, pose by pose in ``direction``
    (+1 / -1). Returns q (B, poses, n) with NaN where a branch had failed, the index each
    branch failed at (poses or -1 when it reached the end), and whether it failed by a step
    over ``max_joint_step`` (B,)."""
    robot, count = solver.robot, len(start_q)
    poses = len(targets)
    q_all = np.full((count, poses, robot.dof), np.nan)
    q_all[:, start_index] = start_q
    alive = np.ones(count, bool)
    failed_at = np.full(count, poses if direction > 0 else -1)
    jumped = np.zeros(count, bool)          # failed by a step over max_joint_step
    current = start_q.copy()
    i = start_index + direction
    while 0 <= i < poses and alive.any():
        if stop is not None and stop():
            raise PlanAborted(f"stopped at pose {i} of {poses}")
        q, ok = track_rows(robot, targets[i], current[alive], local,
                           solver.position_tolerance, solver.orientation_tolerance,
                           limit_gain=params.limit_gain, position_only=solver.position_only)
        jump = np.max(np.abs(q - current[alive]), axis=1) > params.max_joint_step
        index = np.flatnonzero(alive)
        jumped[index[ok & jump]] = True
        ok &= ~jump
        current[index[ok]] = q[ok]
        q_all[index[ok], i] = q[ok]
        failed_at[index[~ok]] = i
        alive[index[~ok]] = False
        i += direction
    return q_all, failed_at, jumped


class PlanAborted(RuntimeError):
    """``stop()`` asked the planner to end (the node is shutting down)."""


def plan_path(solver: IkSolver, targets, seed=None, params: PlannerParams | None = None,
              rng=None, stop=None) -> PathPlan:
    """Joints for every pose of ``targets`` (N, 4, 4) [m], starting near ``seed`` (n,) [rad]
    (the robot's current configuration; None: mid-range), in the solver's tolerances; see the
    module docstring. ``rng``: seed or Generator for the diverse solutions; ``stop()``: checked
    before every pose, raises :class:`PlanAborted` when true."""
    started = time.perf_counter()
    params = params or PlannerParams()
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    targets = np.asarray(targets, dtype=float)
    if targets.ndim != 3 or targets.shape[1:] != (4, 4) or not np.all(np.isfinite(targets)):
        raise ValueError("targets must be a finite (N, 4, 4) array of poses")
    robot = solver.robot
    poses = len(targets)
    seed = solver.check_seed(seed)
    seed = robot.mid if seed is None else seed
    local = LocalParams(max_iterations=params.iterations, max_step=min(0.2, params.max_joint_step))

    # 1. greedy from the seed: the first pose by the full solver, then tracking
    first = solver.solve(targets[0], seed=seed)
    best_q, best_failed, tried = None, 0, 1
    if first.success:
        q_all, failed_at, jumped = _track(solver, targets, first.q[None], 0, +1, params, local,
                                          stop)
        best_q, best_failed, best_jumped = q_all[0], int(failed_at[0]), bool(jumped[0])
    if best_failed == poses:
        return _plan(solver, targets, best_q, poses, tried, started, "tracked from the seed")

    # 2. branches: diverse solutions of the first pose, and of the pose where tracking failed
    failure = best_failed if first.success else 0
    complete, partial = [], []
    if best_q is not None:
        partial.append((best_failed, best_q, best_jumped))
    for anchor in dict.fromkeys([0, failure]):
        starts = diverse_solutions(solver, targets[anchor], params.branches, params.distinct, rng)
        tried += len(starts)
        if not len(starts):
            continue
        forward, fail_f, jump_f = _track(solver, targets, starts, anchor, +1, params, local,
                                         stop)
        if anchor > 0:
            backward, fail_b, jump_b = _track(solver, targets, starts, anchor, -1, params, local,
                                              stop)
            both = np.where(np.isnan(forward), backward, forward)
            whole = (fail_f == poses) & (fail_b == -1)
            reach = np.where(fail_b == -1, fail_f, 0)     # a branch broken before 0 has no prefix
        else:
            both, whole, reach = forward, fail_f == poses, fail_f
        for k in range(len(starts)):
            if whole[k]:
                complete.append(both[k])
            else:
                partial.append((int(reach[k]), both[k], bool(jump_f[k])))
    if complete:
        def cost(q):
            steps = np.linalg.norm(np.diff(q, axis=0), axis=1).sum()
            return steps + params.seed_weight * np.linalg.norm(q[0] - seed)
        choice = min(complete, key=cost)
        return _plan(solver, targets, choice, poses, tried, started,
                     f"greedy tracking failed at pose {failure}; completed on another branch "
                     f"({len(complete)} of {tried} complete)")
    if not partial:
        return _plan(solver, targets, np.zeros((0, robot.dof)), poses, tried, started,
                     "no solution of the first pose")
    reach, q, jumped = max(partial, key=lambda item: item[0])
    why = (f"; it stops at a joint step over max_joint_step = {params.max_joint_step:g} rad"
           if jumped else "")
    return _plan(solver, targets, q[:reach], poses, tried, started,
                 f"no branch completes; the furthest reaches pose {reach} of {poses}{why}")


def _plan(solver, targets, q, poses, tried, started, reason) -> PathPlan:
    """The PathPlan of the solved prefix q (M, n)."""
    q = np.asarray(q, dtype=float).reshape(-1, solver.robot.dof)
    solved = len(q)
    position, angle = pose_errors(targets[:solved], solver.robot.fk(q).reshape(solved, 4, 4))
    ok = position <= solver.position_tolerance
    if not solver.position_only:
        ok &= angle <= solver.orientation_tolerance
    elapsed = time.perf_counter() - started
    results = tuple(IkResult(q=q[i], success=bool(ok[i]), position_error=float(position[i]),
                             orientation_error=float(angle[i]), cost=float("nan"), generations=0,
                             solve_time=elapsed, reason="planned") for i in range(solved))
    steps = np.max(np.abs(np.diff(q, axis=0)), axis=1) if solved > 1 else np.zeros(0)
    length = float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum()) if solved > 1 else 0.0
    return PathPlan(results=results, poses=poses, fraction=solved / poses if poses else 0.0,
                    first_failed_index=-1 if solved == poses else solved, joint_steps=steps,
                    joint_length=length, branches_tried=tried,
                    solve_time=time.perf_counter() - started, reason=reason)
