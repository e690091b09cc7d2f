"""Tracking a path's branches: solutions carried from pose to pose, all branches in one batched
Levenberg-Marquardt per pose (:class:`.local.Rows`), with a self-motion step away from the
joint limits (:func:`self_motion`). The planner (:func:`.planner.plan_path`) builds its ladder
graph from what :class:`Tracker` returns. Units: metres, radians.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from . import kernels
from .local import LocalParams, Rows, lm_config, solve_batch
from .pose_tolerance import EXACT, PoseTolerance
from .tolerances import Tolerances


class PlanAborted(RuntimeError):
    """``stop()`` asked the planner to end (a cancelled goal, or the node shutting down)."""


def track_rows(robot, target: np.ndarray, q_prev: np.ndarray, local: LocalParams,
               tolerances: Tolerances, *, limit_gain: float = 0.02,
               region: PoseTolerance = EXACT):
    """Move every row of q_prev (B, n) [rad] to ``target`` (4, 4) (anywhere inside ``region``
    about it): first a self-motion step away from the joint limits, then batched
    Levenberg-Marquardt, each row on its own. Returns (q (B, n), success (B,))."""
    q = np.clip(np.array(q_prev, dtype=float, ndmin=2), robot.lower, robot.upper)
    if limit_gain > 0:
        q = self_motion(robot, q, limit_gain, tolerances.position_only)
    out = solve_batch(robot, target, q, local, tolerances, every_row=True, region=region)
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


class Tracker:
    """Tracks branches along ``targets`` (N, 4, 4) [m]: each pose reached within
    ``tolerances`` (anywhere inside ``region`` about it: the LM's residual is the distance
    outside, :func:`.local.set_region`) by Levenberg-Marquardt with ``local``'s settings, by a
    joint step of at most ``max_joint_step`` [rad] (max over joints). With a collision
    ``model``, a branch that comes closer than ``margin`` [m] is handed to ``repair(target, q,
    previous)`` -> clear joints (n,) or None (``repairs`` branches at most per pose; the rest
    end), and :attr:`blocked` gets pose -> what the first colliding branch there hit.
    ``stop()``: checked before every pose, raises :class:`PlanAborted` when true."""

    def __init__(self, robot, targets: np.ndarray, local: LocalParams, tolerances: Tolerances,
                 max_joint_step: float, *, model=None, margin: float = 0.0, repairs: int = 0,
                 repair: Callable | None = None, stop: Callable[[], bool] | None = None,
                 region: PoseTolerance = EXACT):
        self.robot, self.targets, self.max_joint_step = robot, targets, max_joint_step
        self.position_only = tolerances.position_only
        self.cfg = lm_config(local, tolerances, region=region)
        self.model, self.margin, self.repairs, self.repair = model, margin, repairs, repair
        self.stop = stop
        self.blocked: dict = {}

    def track(self, start_q: np.ndarray, start_index: int, direction: int,
              limit_gain: float = 0.0, progress=None) -> tuple[np.ndarray, np.ndarray]:
        """Track branches start_q (B, n), solved at pose ``start_index``, pose by pose in
        ``direction`` (+1 / -1), each pose after a self-motion step of ``limit_gain``
        (:func:`self_motion`; 0: none). Returns q (B, poses, n), NaN where a branch had failed
        (a pose missed, a step over ``max_joint_step``, or closer than the margin), and the
        index each branch failed at (poses, or -1, when it reached the end).
        ``progress(poses)``: called as a forward track reaches poses."""
        robot, targets, model, margin = self.robot, self.targets, self.model, self.margin
        cfg, stop, step = self.cfg, self.stop, self.max_joint_step
        count, poses = len(start_q), len(targets)
        q_all = np.full((count, poses, robot.dof), np.nan)
        q_all[:, start_index] = start_q
        alive = np.ones(count, bool)
        failed_at = np.full(count, poses if direction > 0 else -1)
        current = np.array(start_q, dtype=float)
        # one LM state for the whole track: a pose costs little more than its LM steps
        # (solve_batch per pose spent most of its time setting up)
        rows = Rows(count, robot.dof)
        i = start_index + direction
        while 0 <= i < poses and alive.any():
            if stop is not None and stop():
                raise PlanAborted(f"stopped at pose {i} of {poses}")
            index = np.flatnonzero(alive)
            k = len(index)
            previous = current[index]
            rows.q[:k] = previous
            if limit_gain > 0:
                rows.q[:k] = self_motion(robot, rows.q[:k], limit_gain, self.position_only)
            target = targets[i]
            rows.init(robot, target, cfg, 0, k)
            rows.run(robot, target, cfg, None, k, kernels.EVERY)
            q = rows.q[:k]
            ok = (rows.scal[:k, kernels.S_SOLVED] > 0.0) & (
                np.abs(q - previous).max(axis=1) <= step)
            if model is not None and ok.any():
                clear = np.full(k, np.inf)
                clear[ok] = model.clearance(q[ok])[0]
                hit = ok & (clear < margin)
                if hit.any() and i not in self.blocked:
                    self.blocked[i] = model.describe(q[np.argmax(hit)], margin)
                for r in np.flatnonzero(hit)[:self.repairs]:
                    repaired = self.repair(target, q[r], previous[r])
                    if repaired is not None:
                        q[r] = repaired
                        hit[r] = False
                ok &= ~hit
            current[index[ok]] = q[ok]
            q_all[index[ok], i] = q[ok]
            failed_at[index[~ok]] = i
            alive[index[~ok]] = False
            if progress is not None and direction > 0 and ok.any():
                progress(i + 1)
            i += direction
        return q_all, failed_at
