"""Local solver: damped least squares (Levenberg-Marquardt) on the pose error, inside the limits.

Not in the paper. The default preset uses it to polish the swarm's best particle and, on a path,
to try the previous solution first, before any swarm is drawn (pick_ik's gradient-then-memetic).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rotations import quaternion_from_matrix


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


def pose_residual(target: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(p_d - p_c [m], rotation vector of R_d R_c^T [rad]) in the base frame: (6,)."""
    q = quaternion_from_matrix(target[:3, :3] @ pose[:3, :3].T)
    vector_norm = np.linalg.norm(q[1:])
    angle = 2.0 * np.arctan2(vector_norm, q[0])
    axis_angle = q[1:] * (angle / vector_norm) if vector_norm > 1e-300 else 2.0 * q[1:]
    return np.concatenate([target[:3, 3] - pose[:3, 3], axis_angle])


def refine(robot, target: np.ndarray, q0: np.ndarray, params: LocalParams,
           position_tolerance: float, orientation_tolerance: float) -> tuple[np.ndarray, int]:
    """Improve q0 (n,) [rad] towards ``target`` (4, 4); every iterate stays inside the limits.

    Stops at ``max_iterations`` or once position [m] and orientation [rad] errors are below a
    tenth of the given tolerances. Returns the best joints found and the steps taken.
    """
    weights = np.array([1.0, 1.0, 1.0] + [params.rotation_scale] * 3)
    q = np.clip(np.asarray(q0, dtype=float), robot.lower, robot.upper)
    residual = pose_residual(target, robot.fk(q))
    damping = params.damping
    steps = 0
    while steps < params.max_iterations:
        # |residual[:3]| is the position error [m], |residual[3:]| the geodesic angle [rad].
        if (np.linalg.norm(residual[:3]) < 0.1 * position_tolerance
                and np.linalg.norm(residual[3:]) < 0.1 * orientation_tolerance):
            break
        steps += 1
        jac = robot.jacobian(q) * weights[:, None]
        weighted = residual * weights
        step = jac.T @ np.linalg.solve(jac @ jac.T + damping ** 2 * np.eye(6), weighted)
        largest = np.max(np.abs(step))
        if largest > params.max_step:
            step *= params.max_step / largest
        candidate = np.clip(q + step, robot.lower, robot.upper)
        new_residual = pose_residual(target, robot.fk(candidate))
        if np.sum((new_residual * weights) ** 2) < np.sum(weighted ** 2):
            q, residual = candidate, new_residual
            damping = max(damping * 0.3, 1e-6)
        else:
            damping *= 10.0
            if damping > 1e3:
                break
    return q, steps
