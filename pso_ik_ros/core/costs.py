"""Pose objectives, each a plain function of a batch of tool poses built by a small factory;
and the redundancy modes' joint goals, whose weighted sum :func:`make_goal_cost` builds.

Every pose cost function maps poses (P, 4, 4) [m] to costs (P,); the arithmetic is the compiled
:func:`.kernels.pose_costs`, the very code the swarm evaluates its particles with. The paper's
costs are in its own
units: position error in millimetres plus a weighted orientation term (eqs. 10-14). The solution
test (is the pose reached?) lives apart from the costs, in SI units: :func:`pose_errors`.
"""
from __future__ import annotations

from typing import Callable, Mapping

import numpy as np

from . import kernels
from .kernels import GOALS
from .rotations import quaternion_from_matrix

CostFn = Callable[[np.ndarray], np.ndarray]

OBJECTIVES = ("quaternion", "matrix", "quaternion_invariant")


def _flat_poses(poses: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(poses, dtype=float).reshape(-1, 4, 4))


def kernel_objective(objective: str, conversion: str = "paper") -> tuple[int, int]:
    """(objective, conversion) codes of :func:`.kernels.pose_costs` and the swarm."""
    codes = {"quaternion": kernels.OBJ_QUATERNION, "matrix": kernels.OBJ_MATRIX,
             "quaternion_invariant": kernels.OBJ_INVARIANT, "position": kernels.OBJ_POSITION}
    if objective not in codes:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    return codes[objective], kernels.CONV_PAPER if conversion == "paper" else kernels.CONV_SHEPPERD


def kernel_cost_fn(target: np.ndarray, code: int, conversion: int, weight: float) -> CostFn:
    """The objective given by its kernel codes (:func:`kernel_objective`) and weight for one
    target (4, 4): poses (..., 4, 4) -> costs (...)."""
    target = np.ascontiguousarray(target, dtype=float)

    def cost(poses: np.ndarray) -> np.ndarray:
        flat = _flat_poses(poses)
        out = np.empty(len(flat))
        kernels.pose_costs(target, flat, code, conversion, weight, out)
        return out.reshape(np.shape(poses)[:-2])

    return cost


def _kernel_cost(target: np.ndarray, objective: str, weight: float,
                 conversion: str = "paper") -> CostFn:
    return kernel_cost_fn(target, *kernel_objective(objective, conversion), weight)


def position_error_mm(target: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Euclidean distance (eq. 10) between target (4, 4) and poses (P, 4, 4), in millimetres."""
    return _kernel_cost(target, "position", 1.0)(poses)


def make_quaternion_cost(target: np.ndarray, weight: float = 200.0,
                         conversion: str = "paper") -> CostFn:
    """The paper's quaternion objective, eqs. (10)-(14): mm + weight * (|d eta| + |d eps|).

    ``conversion`` is ``"paper"`` (eqs. 7-9, sign ambiguous at 180 deg) or ``"shepperd"``.
    Not invariant to q -> -q: near a 180 deg target rotation the paper's conversion can flip the
    sign of one side and report a large error for the same rotation.
    """
    return _kernel_cost(target, "quaternion", weight, conversion)


def make_matrix_cost(target: np.ndarray, weight: float = 60.0) -> CostFn:
    """The paper's rotation-matrix objective: mm + weight * sum over the nine entries of
    |R_d - R_c|."""
    return _kernel_cost(target, "matrix", weight)


def make_invariant_quaternion_cost(target: np.ndarray, weight: float = 200.0) -> CostFn:
    """A sign-invariant quaternion objective: mm + weight * arccos(|q_d . q_c|).

    arccos(|q_d . q_c|) is the distance on the unit-quaternion sphere between q_d and the nearer
    of +-q_c, i.e. half the rotation angle theta, so it is the same for q and -q and scales like
    the paper's s + v (~ theta / 2 for small errors). It is computed without extracting
    quaternions: |R_d - R_c|_F = 2 sqrt(2) sin(theta / 2), which keeps full precision near 0.
    """
    return _kernel_cost(target, "quaternion_invariant", weight)


def make_cost_fn(target: np.ndarray, objective: str, *, quaternion_weight: float = 200.0,
                 matrix_weight: float = 60.0, quaternion_conversion: str = "paper") -> CostFn:
    """The cost function named by ``objective`` (one of :data:`OBJECTIVES`) for one target pose."""
    if objective == "quaternion":
        return make_quaternion_cost(target, quaternion_weight, quaternion_conversion)
    if objective == "matrix":
        return make_matrix_cost(target, matrix_weight)
    if objective == "quaternion_invariant":
        return make_invariant_quaternion_cost(target, quaternion_weight)
    raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")


# The joint goals of the redundancy modes (pick_ik's goals), one entry each in
# kernels.GOALS: name, meaning, compiled cost and gradient. Every goal is a cost, lower is better.
GOAL_NAMES = tuple(goal.name for goal in GOALS)


def goal_weights(weights: Mapping[str, float]) -> np.ndarray:
    """The kernels' weight vector (len(GOALS),) of {goal name: weight} (a goal not named: 0);
    ValueError naming an unknown goal."""
    unknown = sorted(set(weights) - set(GOAL_NAMES))
    if unknown:
        raise ValueError(f"unknown goal {unknown[0]!r}; goals: {', '.join(GOAL_NAMES)}")
    return np.array([float(weights.get(name, 0.0)) for name in GOAL_NAMES])


def make_goal_cost(robot, goals: str | Mapping[str, float], ref=None,
                   position_only: bool = False) -> CostFn:
    """The weighted sum of joint goals (:data:`GOALS`): ``goals`` is {goal name: weight}, or
    one goal's name (weight 1). Joints (B, n) or (n,) [rad] -> costs (B,) or a float; ``ref``
    (n,): the distance's reference (None: mid-range); ``position_only``: the manipulability of
    the 3 position rows of J. The arithmetic is the search's own (:func:`.kernels.goal_costs`)."""
    links, prismatic = robot.kernel_args
    weights = goal_weights({goals: 1.0} if isinstance(goals, str) else goals)
    ref = np.ascontiguousarray(robot.mid if ref is None else ref, dtype=float)

    def cost(q: np.ndarray):
        q = np.asarray(q, dtype=float)
        rows = np.ascontiguousarray(q.reshape(-1, robot.dof))
        out = np.empty(len(rows))
        kernels.goal_costs(links, prismatic, robot.limits, rows, ref, weights,
                           bool(position_only), out)
        return float(out[0]) if q.ndim == 1 else out

    return cost


def pose_errors(target: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position error [m] and geodesic orientation error [rad] of poses (..., 4, 4) to target
    (4, 4), or pose by pose to targets (..., 4, 4). Scalars for one pose."""
    poses = np.asarray(poses, dtype=float)
    flat = _flat_poses(poses)
    targets = _flat_poses(target)
    if len(targets) not in (1, len(flat)):
        raise ValueError("pose_errors: one target, or one per pose")
    position, angle = np.empty(len(flat)), np.empty(len(flat))
    kernels.pose_errors(targets, flat, position, angle)
    shape = poses.shape[:-2]
    if not shape:
        return position[0], angle[0]
    return position.reshape(shape), angle.reshape(shape)


def paper_orientation_error(target: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """The paper's unweighted orientation error s + v (eqs. 11-12) on sign-consistent quaternions,
    as quoted in its tables: (..., 4, 4) -> (...). About half the rotation angle for small
    errors."""
    qd = quaternion_from_matrix(np.asarray(target, dtype=float))
    qc = quaternion_from_matrix(poses)
    qc = np.where(np.sum(qd * qc, axis=-1, keepdims=True) < 0, -qc, qc)
    dq = qd - qc
    return np.abs(dq[..., 0]) + np.linalg.norm(dq[..., 1:], axis=-1)
