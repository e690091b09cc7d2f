"""The per-arm workaround's 7-DOF arms: each tip of a :class:`~pso_ik_ros.core.tree.RobotTree`
beyond its trunk (the torso), the frame the torso moves it in, and the trunk check. The whole
tree's URDF (placo reads it) is core's :func:`~pso_ik_ros.core.urdf.urdf_from_tree`; each
arm's (TRAC-IK reads it) :func:`~pso_ik_ros.core.urdf.urdf_from_robot` of
:func:`arm_beyond_trunk`. Metres and radians.
"""
from __future__ import annotations

import numpy as np

from ...core.chain import Chain
from ...core.robot import Robot
from ...core.urdf import urdf_from_tree

__all__ = ["arm_beyond_trunk", "torso_transform", "trunk_length", "urdf_from_tree"]


def trunk_length(tree, k: int) -> int:
    """How many leading joints tip k shares with tip 0 (by name); ValueError when tip k has a
    joint of tip 0 after one of its own (not a tree hung on tip 0's trunk)."""
    first, tip = tree.tips[0], tree.tips[k]
    shared = [name in first.joint_names for name in tip.joint_names]
    m = shared.index(False) if False in shared else len(shared)
    if any(shared[m:]) or tuple(tip.joint_names[:m]) != tuple(first.joint_names[:m]):
        raise ValueError(f"trunk_length: tip {tip.tool_frame!r} shares joints with tip 0 "
                         f"{first.tool_frame!r} other than as a common leading trunk: "
                         f"{tip.joint_names}")
    return m


def torso_transform(tip: Robot, q_trunk: float) -> np.ndarray:
    """(4, 4) [m]: the frame after ``tip``'s first joint at ``q_trunk`` [rad] in the base
    frame, i.e. base @ M_1(q_trunk); the arm beyond it is :func:`arm_beyond_trunk`."""
    chain = tip.chain
    one = Chain(base=chain.base, axes=chain.axes[:1], kinds=chain.kinds[:1],
                after=np.eye(4)[None])
    return one.fk(np.array([q_trunk], dtype=float))


def arm_beyond_trunk(tip: Robot, base_frame: str) -> Robot:
    """``tip`` without its first joint: the serial arm in the frame that joint moves (named
    ``base_frame``), so that tip.fk(q) == torso_transform(tip, q[0]) @ arm.fk(q[1:]). The
    per-arm workaround's 7-DOF chain with the torso fixed: a target T is solved as
    torso_transform(tip, q_torso)^-1 @ T."""
    chain = tip.chain
    velocity = None if tip.max_velocity is None else tip.max_velocity[1:]
    acceleration = None if tip.max_acceleration is None else tip.max_acceleration[1:]
    return Robot(name=f"{tip.tool_frame}_arm",
                 joint_names=tip.joint_names[1:],
                 chain=Chain(base=chain.after[0], axes=chain.axes[1:], kinds=chain.kinds[1:],
                             after=chain.after[1:]),
                 lower=tip.lower[1:], upper=tip.upper[1:], max_velocity=velocity,
                 max_acceleration=acceleration,
                 home=None if tip.home is None else tip.home[1:], base_frame=base_frame,
                 tool_frame=tip.tool_frame, tool=tip.tool)
