"""The paths every tracker gets: feasible by construction (the FK of a straight joint-space
segment), circles in random planes, and the long square of the planning-time check."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...core import circle_path
from ...core.targets import random_configurations
from ..common import SQUARE

FAMILIES = ("constructed", "circle")
CONSTRUCTED_POSES = 80
CONSTRUCTED_STEP = 0.014             # [rad] the construction's largest joint step
LIMIT_SCALE = 0.95                   # the segment stays inside this x the limits
CIRCLE_RADIUS, CIRCLE_POSES = 0.08, 60
LONG_POSES = 2000
LONG_SQUARE = dict(SQUARE, points_per_side=500)      # LONG_POSES poses


def constructed_case(robot, rng):
    """(targets (80, 4, 4), start (n,), the construction's joints (80, n) [rad]): the FK of a
    straight joint segment inside LIMIT_SCALE x the limits, each joint step at most
    CONSTRUCTED_STEP, the largest exactly that; the start drawn uniformly inside the limits."""
    low, high = LIMIT_SCALE * robot.lower, LIMIT_SCALE * robot.upper
    direction = rng.normal(size=robot.dof)
    span = direction / np.max(np.abs(direction)) * CONSTRUCTED_STEP * (CONSTRUCTED_POSES - 1)
    # the first point uniform where the whole segment fits (every range is > 1.1 rad)
    first_low, first_high = low + np.maximum(0.0, -span), high - np.maximum(0.0, span)
    qa = first_low + rng.random(robot.dof) * (first_high - first_low)
    q = qa + np.linspace(0.0, 1.0, CONSTRUCTED_POSES)[:, None] * span
    start = random_configurations(robot, 1, rng)[0]
    return robot.fk(q), start, q


def circle_case(robot, rng):
    """(targets (60, 4, 4), start (n,), None): a circle in a random plane through the tool pose
    of a random configuration, started from it."""
    start = random_configurations(robot, 1, rng)[0]
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    first = np.cross(normal, rng.normal(size=3))
    return (circle_path(robot.fk(start), radius=CIRCLE_RADIUS, points=CIRCLE_POSES,
                        normal=normal, first_direction=first), start, None)


@dataclass
class Case:
    """One case and every tracker's outcome."""

    index: int
    start: np.ndarray                # (n,) [rad]
    construction: np.ndarray | None  # (N, n) [rad], None for a circle
    outcomes: dict = field(default_factory=dict)

    @property
    def construction_step(self) -> float:
        """The construction's largest joint step [rad] (NaN for a circle)."""
        if self.construction is None:
            return math.nan
        return float(np.max(np.abs(np.diff(self.construction, axis=0))))


def len_of(case: Case, family: str) -> int:
    """The poses of a case of ``family``."""
    return CONSTRUCTED_POSES if family == "constructed" else CIRCLE_POSES
