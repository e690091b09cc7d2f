"""Rotation matrix <-> unit quaternion, batched. Quaternions are (..., 4) arrays (w, x, y, z):
scalar part eta first, vector part epsilon after, as in the paper's eq. (5).
"""
from __future__ import annotations

import numpy as np


def quaternion_from_matrix(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternion of a rotation, exact for every rotation including 180 deg (trace R = -1).

    matrix: (..., 3, 3) or (..., 4, 4) (only the rotation block is read). Returns (..., 4) with
    w >= 0 (the representative of the pair q, -q). Shepperd's method: the largest of the four
    squared components is taken from the diagonal, the other three from off-diagonal sums, so no
    square root of a value near zero decides a sign.
    """
    m = np.asarray(matrix, dtype=float)[..., :3, :3]
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    # Each row is 4*q_k times the quaternion, for k = w, x, y, z.
    candidates = np.stack([
        np.stack([1 + m00 + m11 + m22, m21 - m12, m02 - m20, m10 - m01], -1),
        np.stack([m21 - m12, 1 + m00 - m11 - m22, m01 + m10, m02 + m20], -1),
        np.stack([m02 - m20, m01 + m10, 1 - m00 + m11 - m22, m12 + m21], -1),
        np.stack([m10 - m01, m02 + m20, m12 + m21, 1 - m00 - m11 + m22], -1),
    ], -2)
    diag = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22,
                     1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1)
    best = np.argmax(diag, axis=-1)[..., None, None]
    q = np.take_along_axis(candidates, best, axis=-2)[..., 0, :]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


# eta^2, eps_x^2, eps_y^2, eps_z^2 (times 4, minus 1) as combinations of the diagonal (n_x, s_y, a_z)
_PAPER_DIAGONAL = np.array([[1.0, 1.0, -1.0, -1.0], [1.0, -1.0, 1.0, -1.0], [1.0, -1.0, -1.0, 1.0]])


def quaternion_from_matrix_paper(matrix: np.ndarray) -> np.ndarray:
    """The paper's conversion, eqs. (7)-(9), with eq. (8) corrected (one component per row).

    eta = 1/2 sqrt(n_x + s_y + a_z + 1); eps_x = 1/2 sgn(s_z - a_y) sqrt(n_x - s_y - a_z + 1),
    eps_y = 1/2 sgn(a_x - n_z) sqrt(s_y - n_x - a_z + 1), eps_z = 1/2 sgn(n_y - s_x)
    sqrt(a_z - n_x - s_y + 1), with sgn(0) = +1 (eq. 9). Correct while eta > 0; at 180 deg
    (eta = 0) every sgn() sees 0 +- rounding, so signs are arbitrary and q may come out as -q, or
    as another rotation's quaternion. Kept for the paper preset only. (..., 4, 4) -> (..., 4).
    """
    m = np.asarray(matrix, dtype=float)
    if m.shape[-2:] != (4, 4):
        m = np.concatenate([np.concatenate([m, np.zeros(m.shape[:-1] + (1,))], -1),
                            np.zeros(m.shape[:-2] + (1, 4))], -2)
    flat = m.reshape(m.shape[:-2] + (16,))
    roots = np.diagonal(m[..., :3, :3], axis1=-2, axis2=-1) @ _PAPER_DIAGONAL
    roots += 1.0
    np.sqrt(np.maximum(roots, 0.0, out=roots), out=roots)
    # (s_z - a_y, a_x - n_z, n_y - s_x); "+ 0.0" turns -0.0 into +0.0 so that sgn(0) = +1
    signs = flat[..., [9, 2, 4]] - flat[..., [6, 8, 1]] + 0.0
    np.copysign(roots[..., 1:], signs, out=roots[..., 1:])
    roots *= 0.5
    return roots


def matrix_from_quaternion(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion (w, x, y, z): (..., 4) -> (..., 3, 3); q is normalised."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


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
