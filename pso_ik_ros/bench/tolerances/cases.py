"""The single-pose cases: targets with a solution inside their tolerance by construction, and a
seed per target, the same for every solver.

Each target is built from the tool pose P = FK(q*) of a random configuration q* inside the
limits: ``free-spin``: T = P Rz(s), s uniform in [-pi, pi) (P is the target spun back by -s:
inside the free spin); ``cone``: T = P C, C = [R_d, R_d d; 0, 1], R_d a tilt by t uniform in
[0, CONE_ANGLE] about an axis uniform in the tool's x-y plane, d uniform in the box
[-CONE_BOX, CONE_BOX]^3: P = T C^-1 is offset from T by -d in T's frame (inside the box) and its
z axis is t from T's (inside the cone). No spin is added in the cone set.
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
SETS = ("poses",)                  # --sets: "paths" (issue 23 item 5, second part) to come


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
