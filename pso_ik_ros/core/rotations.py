"""Rotation matrix <-> unit quaternion, batched. Quaternions are (..., 4) arrays (w, x, y, z):
scalar part eta first, vector part epsilon after, as in the paper's eq. (5).
"""
from __future__ import annotations

import numpy as np

from . import kernels


def _quaternions(matrix: np.ndarray, conversion: int) -> np.ndarray:
    m = np.asarray(matrix, dtype=float)
    shape = m.shape[:-2]
    flat = np.ascontiguousarray(m[..., :3, :3].reshape(-1, 3, 3))
    out = np.empty((len(flat), 4))
    kernels.quaternions(flat, conversion, out)
    return out.reshape(shape + (4,))


def quaternion_from_matrix(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternion of a rotation, exact for every rotation including 180 deg (trace R = -1).

    matrix: (..., 3, 3) or (..., 4, 4) (only the rotation block is read). Returns (..., 4) with
    w >= 0 (the representative of the pair q, -q). Shepperd's method: the largest of the four
    squared components is taken from the diagonal, the other three from off-diagonal sums, so no
    square root of a value near zero decides a sign.
    """
    return _quaternions(matrix, kernels.CONV_SHEPPERD)


def quaternion_from_matrix_paper(matrix: np.ndarray) -> np.ndarray:
    """The paper's conversion, eqs. (7)-(9), with eq. (8) corrected (one component per row).

    eta = 1/2 sqrt(n_x + s_y + a_z + 1); eps_x = 1/2 sgn(s_z - a_y) sqrt(n_x - s_y - a_z + 1),
    eps_y = 1/2 sgn(a_x - n_z) sqrt(s_y - n_x - a_z + 1), eps_z = 1/2 sgn(n_y - s_x)
    sqrt(a_z - n_x - s_y + 1), with sgn(0) = +1 (eq. 9). Correct while eta > 0; at 180 deg
    (eta = 0) every sgn() sees 0 +- rounding, so signs are arbitrary and q may come out as -q, or
    as another rotation's quaternion. Kept for the paper preset only. (..., 3+, 3+) -> (..., 4).
    """
    return _quaternions(matrix, kernels.CONV_PAPER)


def matrix_from_quaternion(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion (w, x, y, z): (..., 4) -> (..., 3, 3); q is normalised."""
    q = np.asarray(q, dtype=float)
    flat = np.ascontiguousarray(q.reshape(-1, 4))
    out = np.empty((len(flat), 3, 3))
    kernels.rotation_matrices(flat, out)
    return out.reshape(q.shape[:-1] + (3, 3))


def rotation_angle(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Geodesic angle [rad] in [0, pi] between the rotations of unit quaternions (..., 4).

    Uses 4 atan2(|q1 - q2|, |q1 + q2|) on the nearer of q2, -q2: accurate for tiny angles too,
    where 2 arccos(|q1 . q2|) loses half its digits.
    """
    q1, q2 = np.asarray(q1, dtype=float), np.asarray(q2, dtype=float)
    q2 = np.where(np.sum(q1 * q2, axis=-1, keepdims=True) < 0, -q2, q2)
    return 4.0 * np.arctan2(np.linalg.norm(q1 - q2, axis=-1), np.linalg.norm(q1 + q2, axis=-1))


def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) of ``angle`` [rad] about ``axis`` (3,) (normalised here)."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    half = 0.5 * angle
    return matrix_from_quaternion(np.concatenate([[np.cos(half)], np.sin(half) * axis]))


def matrix_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation (3, 3) of fixed-axis roll, pitch, yaw [rad], URDF's convention:
    R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def rpy_from_matrix(rotation: np.ndarray) -> tuple[float, float, float]:
    """Fixed-axis (roll, pitch, yaw) [rad] of a rotation (3, 3), the inverse of
    :func:`matrix_from_rpy`; pitch in [-pi/2, pi/2]. At pitch = +-pi/2 only roll -+ yaw is
    defined: yaw is then 0."""
    r = np.asarray(rotation, dtype=float)
    cos_pitch = float(np.hypot(r[0, 0], r[1, 0]))
    pitch = float(np.arctan2(-r[2, 0], cos_pitch))
    if cos_pitch > 1e-9:
        return float(np.arctan2(r[2, 1], r[2, 2])), pitch, float(np.arctan2(r[1, 0], r[0, 0]))
    # Gimbal lock: with yaw = 0 the middle row of R is (0, cos roll, -sin roll).
    return float(np.arctan2(-r[1, 2], r[1, 1])), pitch, 0.0


def slerp(q1: np.ndarray, q2: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions (w, x, y, z): q1 (4,) at t = 0 to q2
    (4,) at t = 1 (the shorter way, through the nearer of q2, -q2), at each t (S,) -> (S, 4)."""
    q1, q2 = np.asarray(q1, dtype=float), np.asarray(q2, dtype=float)
    if q1 @ q2 < 0.0:
        q2 = -q2
    half = 2.0 * np.arctan2(np.linalg.norm(q1 - q2), np.linalg.norm(q1 + q2))  # angle / 2
    t = np.asarray(t, dtype=float)[:, None]
    if half < 1e-9:
        out = (1.0 - t) * q1 + t * q2
    else:
        out = (np.sin((1.0 - t) * half) * q1 + np.sin(t * half) * q2) / np.sin(half)
    return out / np.linalg.norm(out, axis=1, keepdims=True)
