"""The targets the node is expected to miss: beyond reach, and hard ones at the edge of the
reached set with the tool pointing back at the shoulder."""
from __future__ import annotations

import numpy as np

BEYOND_DISTANCE = 3.0           # m from the base origin, at least 1.5 max_reach
EDGE_SAMPLES = 20_000           # random configurations from which the hard targets are drawn
EDGE_FRACTION = 0.02            # the farthest fraction of them from the shoulder


def _rotation(z_axis: np.ndarray, rng) -> np.ndarray:
    """(3, 3) rotation whose z column is the unit ``z_axis``, with a random roll about it."""
    z = z_axis / np.linalg.norm(z_axis)
    x = np.cross(z, rng.normal(size=3))
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _random_direction(rng) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def beyond_reach_targets(robot, count: int, rng, distance: float = BEYOND_DISTANCE) -> np.ndarray:
    """(count, 4, 4) poses ``max(distance, 1.5 max_reach)`` [m] from the base origin in random
    directions, random orientations: no joints reach them."""
    radius = max(distance, 1.5 * robot.max_reach)
    targets = np.tile(np.eye(4), (count, 1, 1))
    for target in targets:
        target[:3, :3] = _rotation(_random_direction(rng), rng)
        target[:3, 3] = radius * _random_direction(rng)
    return targets


def shoulder(robot) -> np.ndarray:
    """(3,) origin of the first joint's frame at mid range [m] (the SIA20D's shoulder; on the
    SDA20D the torso joint's frame)."""
    return robot.frames(robot.mid[None])[0, 1, :3, 3]


def hard_targets(robot, count: int, rng, samples: int = EDGE_SAMPLES,
                 fraction: float = EDGE_FRACTION) -> np.ndarray:
    """(count, 4, 4) hard poses: reachable positions at the edge of the reached set (forward
    kinematics of ``samples`` random configurations, among the farthest ``fraction`` from
    :func:`shoulder`), with the tool z axis pointing back at the shoulder (random roll). The
    wrist would have to lie farther out than the arm reaches; not proven unreachable (hence
    "hard"), but in a check while this was written the core solver found none of 20 with a 1 s
    budget on either robot."""
    from ...core import random_targets
    positions = random_targets(robot, samples, rng)[:, :3, 3]
    origin = shoulder(robot)
    distance = np.linalg.norm(positions - origin, axis=1)
    edge = np.argsort(distance)[::-1][:max(count, int(samples * fraction))]
    chosen = rng.choice(edge, count, replace=False)
    targets = np.tile(np.eye(4), (count, 1, 1))
    for target, index in zip(targets, chosen):
        target[:3, :3] = _rotation(origin - positions[index], rng)
        target[:3, 3] = positions[index]
    return targets
