"""Benchmark and test targets: seeded sets of tool poses (4, 4) in the base frame [m].

The same generator feeds our tests, ``pso-ik-bench`` and the peer benchmark, so every solver
is measured on the same poses.
"""
from __future__ import annotations

import numpy as np

TOOL_DOWN = np.diag([1.0, -1.0, -1.0])     # tool z axis along -z of the base: pointing down


def random_configurations(robot, count: int, rng) -> np.ndarray:
    """(count, n) joints drawn uniformly inside the limits [rad]."""
    rng = np.random.default_rng(rng)
    return robot.lower + rng.random((count, robot.dof)) * (robot.upper - robot.lower)


def random_targets(robot, count: int, rng) -> np.ndarray:
    """(count, 4, 4) reachable poses: forward kinematics of random joints inside the limits."""
    return robot.fk(random_configurations(robot, count, rng))


def tool_down_targets(robot, count: int, rng) -> np.ndarray:
    """(count, 4, 4) poses with the tool pointing straight down (the 180-degree family:
    Rz(yaw) diag(1, -1, -1), yaw uniform), at positions the arm reaches with some orientation.
    Not every one need be reachable pointing down; every solver gets the same set."""
    rng = np.random.default_rng(rng)
    poses = random_targets(robot, count, rng)
    yaw = rng.uniform(-np.pi, np.pi, count)
    c, s = np.cos(yaw), np.sin(yaw)
    rz = np.zeros((count, 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1.0
    poses[:, :3, :3] = rz @ TOOL_DOWN
    return poses
