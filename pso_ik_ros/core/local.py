"""Local solver: damped least squares (Levenberg-Marquardt) on the pose error, inside the limits.

Not in the paper. The default preset uses it on a path to try the previous solution first, then
on many starts at once (cold solves), and to polish each swarm's best particle (pick_ik's
gradient-then-memetic). One batched implementation serves all three.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np



@dataclass(frozen=True)
class LocalParams:
    """Parameters of the damped-least-squares polish."""

    max_iterations: int = 25         # Jacobian steps per call
    damping: float = 1e-2            # initial lambda of (J J^T + lambda^2 I) [m or rad]
    max_step: float = 0.2            # largest joint change per step [rad]
    rotation_scale: float = 0.5      # metres per radian of orientation error in the residual

    def __post_init__(self) -> None:
        if self.max_iterations < 0 or self.damping <= 0 or self.max_step <= 0 \
                or self.rotation_scale <= 0:
            raise ValueError("LocalParams: max_iterations >= 0, damping, max_step and "
                             "rotation_scale > 0")


def pose_residuals(target: np.ndarray, tips: np.ndarray, position_only: bool = False):
    """Residuals of a batch of tip poses (k, 4, 4) against ``target`` (4, 4).

    Returns (residual (k, 6) or (k, 3): p_d - p_c [m] then the rotation vector of R_d R_c^T
    [rad]; position errors (k,) [m]; geodesic angles (k,) [rad]). The angle is atan2 of the
    half-difference vector's norm and the half trace, exact from 0 to 180 degrees.
    """
    dp = target[:3, 3] - tips[:, :3, 3]
    position = np.sqrt(np.einsum("ij,ij->i", dp, dp))
    rel = (target[:3, :3] @ tips[:, :3, :3].transpose(0, 2, 1)).reshape(-1, 9)
    v = rel[:, [7, 2, 3]]                                        # sin(angle) * axis, below
    v -= rel[:, [5, 6, 1]]
    v *= 0.5
    sine = np.sqrt(np.einsum("ij,ij->i", v, v))
    angle = np.arctan2(sine, 0.5 * (rel[:, 0] + rel[:, 4] + rel[:, 8] - 1.0))
    if position_only:
        return dp, position, angle
    scale = np.divide(angle, sine, out=np.ones_like(angle), where=sine > 1e-12)
    return np.concatenate([dp, v * scale[:, None]], axis=1), position, angle


@dataclass(frozen=True)
class BatchOutcome:
    """Best row of a batched local solve: joints (n,) [rad], its errors [m], [rad], whether it
    met the tolerances, iterations run; ``rows`` (k, n): where every row ended."""

    q: np.ndarray
    position_error: float
    orientation_error: float
    success: bool
    iterations: int
    rows: np.ndarray


def solve_batch(robot, target: np.ndarray, q0: np.ndarray, params: LocalParams,
                position_tolerance: float, orientation_tolerance: float, *,
                rng: np.random.Generator | None = None, position_only: bool = False,
                deadline: float | None = None, clock=None) -> BatchOutcome:
    """Levenberg-Marquardt on k starts at once, q0 (k, n) [rad]: one batched FK + Jacobian and
    one (k, 6, 6) solve per iteration, no loop over rows. Each row keeps its own damping; a row
    whose step made it worse goes back (the Jacobian of its last accepted point is kept, so no
    extra FK) and damps harder. With ``rng``, a row that stalls restarts from random joints
    (TRAC-IK's random restarts). Stops at the first row inside both tolerances, after
    ``max_iterations``, or at ``deadline`` (``clock()`` seconds)."""
    lower, upper = robot.lower, robot.upper
    q = np.clip(np.array(q0, dtype=float, ndmin=2), lower, upper)
    k = len(q)
    rows = 3 if position_only else 6
    weights = np.array([1.0, 1.0, 1.0] + [params.rotation_scale] * 3)[:rows]
    eye = np.eye(rows)
    tips, jac = robot.fk_and_jacobian(q)
    residual, position, angle = pose_residuals(target, tips, position_only)
    damping = np.full(k, params.damping)
    iterations = 0

    def finish(i):
        return BatchOutcome(q[i].copy(), float(position[i]), float(angle[i]), bool(ok[i]),
                            iterations, q)

    while True:
        ok = position <= position_tolerance
        if not position_only:
            ok &= angle <= orientation_tolerance
        if ok.any():
            return finish(int(np.argmax(ok)))
        if iterations >= params.max_iterations or (deadline is not None and clock() > deadline):
            best = np.einsum("ij,ij->i", residual * weights, residual * weights)
            return finish(int(np.argmin(best)))
        iterations += 1
        jw = jac[:, :rows] * weights[:, None]
        ew = residual * weights
        jwt = jw.transpose(0, 2, 1)
        normal = jw @ jwt
        normal += (damping ** 2)[:, None, None] * eye
        step = (jwt @ np.linalg.solve(normal, ew[..., None]))[..., 0]
        largest = np.abs(step).max(axis=1)
        step *= np.minimum(1.0, params.max_step / np.maximum(largest, 1e-300))[:, None]
        candidate = np.clip(q + step, lower, upper)
        tips_c, jac_c = robot.fk_and_jacobian(candidate)
        residual_c, position_c, angle_c = pose_residuals(target, tips_c, position_only)
        cost = np.einsum("ij,ij->i", ew, ew)
        ew_c = residual_c * weights
        better = np.einsum("ij,ij->i", ew_c, ew_c) < cost
        damping = np.where(better, np.maximum(damping * 0.3, 1e-6), damping * 10.0)
        if rng is not None:
            stalled = damping > 1e2
            if stalled.any():        # a fresh random start, taken whatever its cost
                candidate[stalled] = lower + rng.random((int(stalled.sum()), len(lower))) * (
                    upper - lower)
                tips_c, jac_c = robot.fk_and_jacobian(candidate)
                residual_c, position_c, angle_c = pose_residuals(target, tips_c, position_only)
                better |= stalled
                damping[stalled] = params.damping
        np.copyto(q, candidate, where=better[:, None])
        np.copyto(jac, jac_c, where=better[:, None, None])
        np.copyto(residual, residual_c, where=better[:, None])
        np.copyto(position, position_c, where=better)
        np.copyto(angle, angle_c, where=better)
