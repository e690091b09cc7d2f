"""Cartesian paths of tool poses with the orientation held at the start pose's (metres).

Each generator takes a start pose (4, 4), a plane (its unit normal, and an in-plane direction)
and a size, and returns a (N, 4, 4) array whose first pose is the start pose.
"""
from __future__ import annotations

import numpy as np

from .costs import pose_errors

TURN_LENGTH = 0.3                    # [m/rad] a turn of the tool as tool motion (:func:`jerks`)


def _plane_axes(normal, first_direction) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal in-plane axes (u, v) with u along first_direction and v = normal x u."""
    normal = np.asarray(normal, dtype=float)
    first = np.asarray(first_direction, dtype=float)
    if normal.shape != (3,) or first.shape != (3,):
        raise ValueError("normal and first_direction must be 3-vectors")
    if np.linalg.norm(normal) < 1e-12:
        raise ValueError("normal must be non-zero")
    normal = normal / np.linalg.norm(normal)
    u = first - (first @ normal) * normal
    if np.linalg.norm(u) < 1e-9:
        raise ValueError("first_direction must not be parallel to the plane normal")
    u /= np.linalg.norm(u)
    return u, np.cross(normal, u)


def _poses(start: np.ndarray, positions: np.ndarray) -> np.ndarray:
    start = np.asarray(start, dtype=float)
    if start.shape != (4, 4):
        raise ValueError("start must be a (4, 4) homogeneous transform")
    poses = np.repeat(start[None], len(positions), axis=0)
    poses[:, :3, 3] = positions
    return poses


def square_path(start: np.ndarray, side: float = 0.25, points_per_side: int = 25,
                normal=(1.0, 0.0, 0.0), first_direction=(0.0, 1.0, 0.0)) -> np.ndarray:
    """The paper's square: ``4 * points_per_side`` poses (100 by default), side ``side`` [m].

    Starts at the start pose's position, runs along ``first_direction`` and then turns towards
    ``normal x first_direction``; each side holds the corner it starts from and not the one it
    ends at, so the path closes on the start without repeating it.
    """
    if side <= 0 or points_per_side < 1:
        raise ValueError("side must be > 0 m and points_per_side >= 1")
    u, v = _plane_axes(normal, first_direction)
    steps = np.arange(points_per_side) / points_per_side * side
    corner = np.asarray(start, dtype=float)[:3, 3]
    positions = []
    for direction in (u, v, -u, -v):
        positions.append(corner + steps[:, None] * direction)
        corner = corner + side * direction
    return _poses(start, np.concatenate(positions))


def line_path(start: np.ndarray, direction=(0.0, 1.0, 0.0), length: float = 0.25,
              points: int = 26) -> np.ndarray:
    """A straight line of ``points`` poses from the start, ``length`` [m] along ``direction``."""
    direction = np.asarray(direction, dtype=float)
    if direction.shape != (3,) or np.linalg.norm(direction) < 1e-12:
        raise ValueError("direction must be a non-zero 3-vector")
    if length <= 0 or points < 2:
        raise ValueError("length must be > 0 m and points >= 2")
    direction = direction / np.linalg.norm(direction)
    s = np.linspace(0.0, length, points)
    return _poses(start, np.asarray(start, dtype=float)[:3, 3] + s[:, None] * direction)


def circle_path(start: np.ndarray, radius: float = 0.1, points: int = 100,
                normal=(1.0, 0.0, 0.0), first_direction=(0.0, 1.0, 0.0)) -> np.ndarray:
    """A closed circle of ``points`` poses, radius ``radius`` [m], through the start position.

    The circle lies in the plane through the start with the given normal; it leaves the start
    along ``first_direction`` (its tangent there) and turns counter-clockwise about ``normal``.
    """
    if radius <= 0 or points < 3:
        raise ValueError("radius must be > 0 m and points >= 3")
    u, v = _plane_axes(normal, first_direction)
    centre = np.asarray(start, dtype=float)[:3, 3] + radius * v
    phi = np.arange(points) / points * 2.0 * np.pi
    positions = centre + radius * (np.sin(phi)[:, None] * u - np.cos(phi)[:, None] * v)
    return _poses(start, positions)


def segment_offset(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The offset [m] (..., 3) of ``points`` (..., 3) from the nearest point of the straight
    segments ``a`` -> ``b`` (..., 3), broadcast against each other (a segment of zero length:
    its point)."""
    ab = b - a
    t = np.clip(np.sum((points - a) * ab, axis=-1)
                / np.maximum(np.sum(ab * ab, axis=-1), 1e-300), 0.0, 1.0)
    return points - (a + t[..., None] * ab)


def segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The distance [m] of ``points`` (..., 3) from the straight segments ``a`` -> ``b``
    (..., 3) (the norm of :func:`segment_offset`)."""
    return np.linalg.norm(segment_offset(points, a, b), axis=-1)


def polyline_distance(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """The distance [m] of each of ``points`` (M, 3) from the polyline through ``polyline``
    (N, 3) (its segments between consecutive vertices; one vertex: that point)."""
    points, polyline = np.asarray(points, dtype=float), np.asarray(polyline, dtype=float)
    if len(polyline) == 1:
        return np.linalg.norm(points - polyline[0], axis=1)
    return np.min(segment_distance(points[:, None], polyline[None, :-1], polyline[None, 1:]),
                  axis=1)


def jerks(q: np.ndarray, targets: np.ndarray, ratio: float, margin: float,
          hump_margin: float) -> np.ndarray:
    """How far each step of the joint path q (N, n) [rad] (max over joints) is over ``ratio`` x
    the path's median step + ``margin`` (a burst) or ``ratio`` x the step its edge's tool motion
    takes at the path's best rate [rad/m] + ``hump_margin`` (a hump: near a singularity the
    rate rises) [rad]; > 0 is jerky. Tool motion between targets (N, 4, 4): the distance [m] +
    TURN_LENGTH x the turn [rad]. Returns (N - 1,) [rad]."""
    if len(q) < 2:
        return np.zeros(0)
    steps = np.max(np.abs(np.diff(q, axis=0)), axis=1)
    position, turn = pose_errors(targets[1:], targets[:-1])
    motion = position + TURN_LENGTH * turn
    moving = motion > 0
    rate = np.min(steps[moving] / motion[moving], initial=np.inf)
    hump = np.multiply(rate, motion, out=np.full_like(motion, np.inf), where=moving)
    return steps - np.minimum(ratio * np.median(steps) + margin,
                              ratio * hump + hump_margin)
