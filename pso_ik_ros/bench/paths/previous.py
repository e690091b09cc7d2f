"""The baseline: the Path planner as it was before the ladder graph, copied into this benchmark
with its own settings (the ``plan_path`` of ``pso_ik_ros/core/planner.py`` one commit before the
rewrite)."""
from __future__ import annotations

import numpy as np

from ...core.local import LocalParams
from ...core.tracking import track_rows
from ...core.targets import random_configurations

# The previous planner's own settings (its PlannerParams defaults)
B_MAX_JOINT_STEP, B_BRANCHES, B_DISTINCT = 0.5, 8, 0.3
B_LIMIT_GAIN, B_SEED_WEIGHT, B_ITERATIONS = 0.02, 1.0, 25


def _track(solver, targets, start_q, start_index, direction, local):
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


def _solutions(solver, target, rng) -> np.ndarray:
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


def previous_planner(solver, targets, seed, rng) -> np.ndarray:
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
        q_all, failed_at = _track(solver, targets, first.q[None], 0, +1, local)
        if failed_at[0] == poses:
            return q_all[0]
        failure = int(failed_at[0])
        partial.append((failure, q_all[0]))
    complete = []
    for anchor in dict.fromkeys([0, failure]):
        starts = _solutions(solver, targets[anchor], rng)
        if not len(starts):
            continue
        forward, fail_f = _track(solver, targets, starts, anchor, +1, local)
        if anchor > 0:
            backward, fail_b = _track(solver, targets, starts, anchor, -1, local)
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
