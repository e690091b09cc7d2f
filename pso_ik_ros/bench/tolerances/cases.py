"""The single-pose cases: targets with a solution inside their tolerance by construction, and a
seed per target, the same for every solver.

Each target is built from the tool pose P = FK(q*) of a random configuration q* inside the
limits: ``free-spin``: T = P Rz(s), s uniform in [-pi, pi) (P is the target spun back by -s:
inside the free spin); ``cone``: T = P C, C = [R_d, R_d d; 0, 1], R_d a tilt by t uniform in
[0, CONE_ANGLE] about an axis uniform in the tool's x-y plane, d uniform in the box
[-CONE_BOX, CONE_BOX]^3: P = T C^-1 is offset from T by -d in T's frame (inside the box) and its
z axis is t from T's (inside the cone). No spin is added in the cone set.

The seam paths (:func:`seam_case`): the surface is the plane through the tool position of a
random configuration q*, normal to its tool z axis n; every pose has its tool z along n and
its position in the plane, and the spin a seam program would fix: ``line``: SEAM_LINE_POSES
poses over SEAM_LINE_LENGTH along a random direction d in the plane from q*'s tool position,
the tool x along d at the start and turned about n by a ramp of +-SEAM_SPIN_RAMP over the line
(a torch turned as it goes); ``circle``: SEAM_CIRCLE_POSES poses round a circle of radius
SEAM_RADIUS through q*'s tool position, leaving it along d, the tool x along the tangent (a
full turn of the tool about n over the circle). The robot starts at q* (its tool at the first
point, along the normal, at its own spin).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...core import PoseTolerance
from ...core.rotations import axis_angle_matrix
from ...core.targets import random_configurations

CONE_ANGLE = math.radians(5.0)     # [rad] the cone's half-angle
CONE_BOX = 1e-3                    # [m] the position box's half-width on every axis
POSE_SETS = ("free-spin", "cone")
TOLERANCES = {"free-spin": PoseTolerance.free_spin(),
              "cone": PoseTolerance(position=(CONE_BOX,) * 3, cone=CONE_ANGLE)}
SETS = ("poses", "paths")          # --sets
SEAM_FAMILIES = ("line", "circle")
SEAM_LINE_LENGTH, SEAM_LINE_POSES = 0.3, 40      # [m], poses
SEAM_SPIN_RAMP = 2.0 * math.pi                   # [rad] the line's turn of the tool about n
SEAM_RADIUS, SEAM_CIRCLE_POSES = 0.06, 48        # [m], poses


@dataclass
class Cases:
    """One robot x pose set: targets (N, 4, 4) [m], the configurations q* (N, n) [rad] whose
    tool poses lie inside ``tolerance`` about them, seeds (N, n) [rad], and the tolerance."""

    robot: str
    name: str
    tolerance: PoseTolerance
    targets: np.ndarray
    construction: np.ndarray
    seeds: np.ndarray


def spin_z(angle: float) -> np.ndarray:
    """The pose (4, 4) turned by ``angle`` [rad] about z."""
    pose = np.eye(4)
    pose[:3, :3] = axis_angle_matrix(np.array([0.0, 0.0, 1.0]), angle)
    return pose


def pose_cases(robot, name: str, count: int, seed: int) -> Cases:
    """``count`` targets of the set ``name`` (:data:`POSE_SETS`) for ``robot``, and their seeds:
    random configurations in the limits drawn from a stream of their own (the node, given no
    seed and no earlier solution, would start every solver at one start; here each target has
    its own, the same for every solver)."""
    if name not in POSE_SETS:
        raise ValueError(f"pose_cases: name must be one of {', '.join(POSE_SETS)}, got {name!r}")
    entropy = [seed, sum(map(ord, robot.name)), POSE_SETS.index(name)]
    rng = np.random.default_rng(entropy)
    known = random_configurations(robot, count, rng)
    poses = robot.fk(known).reshape(count, 4, 4)
    targets = np.empty_like(poses)
    for i, pose in enumerate(poses):
        if name == "free-spin":
            targets[i] = pose @ spin_z(rng.uniform(-math.pi, math.pi))
        else:
            direction = rng.uniform(0.0, 2.0 * math.pi)
            change = np.eye(4)
            change[:3, :3] = axis_angle_matrix(
                np.array([math.cos(direction), math.sin(direction), 0.0]),
                rng.uniform(0.0, CONE_ANGLE))
            change[:3, 3] = change[:3, :3] @ rng.uniform(-CONE_BOX, CONE_BOX, 3)
            targets[i] = pose @ change
    seeds = random_configurations(robot, count, np.random.default_rng(entropy + [1]))
    return Cases(robot.name, name, TOLERANCES[name], targets, known, seeds)


@dataclass
class Seam:
    """One seam path: targets (N, 4, 4) [m] (tool z along ``normal`` (3,), positions in the
    plane through ``origin`` (3,) [m] normal to it), the start q* (n,) [rad] (its tool at the
    first point)."""

    robot: str
    family: str
    index: int
    targets: np.ndarray
    start: np.ndarray
    normal: np.ndarray
    origin: np.ndarray


def seam_poses(family: str, origin, normal, direction, turn: float = 0.0) -> np.ndarray:
    """The poses (N, 4, 4) of a seam of ``family`` (:data:`SEAM_FAMILIES`) from ``origin`` (3,)
    [m] in the plane normal to the unit ``normal`` (3,), leaving along the unit in-plane
    ``direction`` (3,): every tool z along ``normal``; the line's tool x along ``direction``
    turned about ``normal`` by a ramp from 0 to ``turn`` [rad], the circle's along its tangent."""
    n, d = np.asarray(normal, dtype=float), np.asarray(direction, dtype=float)
    w = np.cross(n, d)                                  # in the plane, a right angle from d
    if family == "line":
        s = np.linspace(0.0, SEAM_LINE_LENGTH, SEAM_LINE_POSES)
        positions = np.asarray(origin, dtype=float) + s[:, None] * d
        spin = np.linspace(0.0, turn, SEAM_LINE_POSES)
    elif family == "circle":
        spin = np.arange(SEAM_CIRCLE_POSES) / SEAM_CIRCLE_POSES * 2.0 * math.pi
        centre = np.asarray(origin, dtype=float) + SEAM_RADIUS * w
        positions = centre + SEAM_RADIUS * (np.sin(spin)[:, None] * d
                                            - np.cos(spin)[:, None] * w)
    else:
        raise ValueError(f"seam_poses: family must be one of {', '.join(SEAM_FAMILIES)}, got "
                         f"{family!r}")
    x = np.cos(spin)[:, None] * d + np.sin(spin)[:, None] * w    # the circle's tangent
    poses = np.repeat(np.eye(4)[None], len(positions), axis=0)
    poses[:, :3, 0], poses[:, :3, 1] = x, np.cross(n, x)
    poses[:, :3, 2], poses[:, :3, 3] = n, positions
    return poses


def seam_case(robot, family: str, index: int, seed: int) -> Seam:
    """The seam ``index`` of ``family`` for ``robot``: q* uniform in the limits, a random
    in-plane direction, the line's ramp's sign random; from a stream of its own (robot, family,
    index)."""
    if family not in SEAM_FAMILIES:
        raise ValueError(f"seam_case: family must be one of {', '.join(SEAM_FAMILIES)}, got "
                         f"{family!r}")
    rng = np.random.default_rng([seed, sum(map(ord, robot.name)), 10 + SEAM_FAMILIES.index(
        family), index])
    start = random_configurations(robot, 1, rng)[0]
    pose = robot.fk(start)
    normal, origin = pose[:3, 2], pose[:3, 3]
    across = np.cross(normal, rng.normal(size=3))
    across /= np.linalg.norm(across)
    angle = rng.uniform(0.0, 2.0 * math.pi)
    direction = math.cos(angle) * across + math.sin(angle) * np.cross(normal, across)
    turn = rng.choice((-1.0, 1.0)) * SEAM_SPIN_RAMP
    return Seam(robot.name, family, index, seam_poses(family, origin, normal, direction, turn),
                start, normal, origin)
