"""The dual bench's URDF of a :class:`~pso_ik_ros.core.tree.RobotTree` (placo reads it), and the
per-arm workaround's 7-DOF arm (TRAC-IK reads its URDF).

:func:`tree_urdf` is the ONE place this bench writes a tree's URDF: it stands in for H1's
``core.urdf.urdf_from_tree`` (issue 24), which replaces it when it lands (one import). It is
built from :func:`~pso_ik_ros.core.urdf.urdf_from_robot` of each tip: tip 0's document as it
is, then each further tip's joints beyond the ones it shares with tip 0 (its trunk), hung on
tip 0's trunk links. Metres and radians.
"""
from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET

import numpy as np

from ...core.chain import Chain
from ...core.robot import Robot
from ...core.urdf import urdf_from_robot

SAME = 1e-12          # [m, and rotation entries] trunk transforms this close count as one


def _named(robot: Robot, name: str) -> Robot:
    """``robot`` under another name (its URDF's link names follow it)."""
    return dataclasses.replace(robot, name=name)


def trunk_length(tree, k: int) -> int:
    """How many leading joints tip k shares with tip 0 (by name); ValueError when tip k has a
    joint of tip 0 after one of its own (not a tree hung on tip 0's trunk)."""
    first, tip = tree.tips[0], tree.tips[k]
    shared = [name in first.joint_names for name in tip.joint_names]
    m = shared.index(False) if False in shared else len(shared)
    if any(shared[m:]) or tuple(tip.joint_names[:m]) != tuple(first.joint_names[:m]):
        raise ValueError(f"tree_urdf: tip {tip.tool_frame!r} shares joints with tip 0 "
                         f"{first.tool_frame!r} other than as a common leading trunk: "
                         f"{tip.joint_names}")
    return m


def tree_urdf(tree) -> str:
    """A URDF document of ``tree``'s kinematics (every tip's chain, the trunk once).

    Link names: ``<tree.name>_<tip link>_link_<i>`` for tip k's i-th moving link, the trunk's
    links those of tip 0; the base is ``tree.base_frame`` (every tip's ``base_frame`` must be
    it), each tip's last link its ``tool_frame``. ValueError when the tips' trunk joints differ
    in name, transform or axis (a shared joint must be the same joint in every tip).
    """
    docs = []
    for k, tip in enumerate(tree.tips):
        if tip.base_frame != tree.base_frame:
            raise ValueError(f"tree_urdf: tip {tip.tool_frame!r} starts at {tip.base_frame!r}, "
                             f"the tree at {tree.base_frame!r}")
        docs.append(ET.fromstring(urdf_from_robot(_named(tip, f"{tree.name}_{tip.tool_frame}"))))
    root = docs[0]
    root.set("name", tree.name)
    first = tree.tips[0]
    for k in range(1, len(tree.tips)):
        tip, doc = tree.tips[k], docs[k]
        m = trunk_length(tree, k)
        same = np.allclose(tip.chain.base, first.chain.base, rtol=0, atol=SAME) and all(
            np.allclose(tip.chain.after[i], first.chain.after[i], rtol=0, atol=SAME)
            for i in range(m - 1)) and np.allclose(tip.chain.axes[:m], first.chain.axes[:m],
                                                    rtol=0, atol=SAME)
        if not same:
            raise ValueError(f"tree_urdf: the trunk {tip.joint_names[:m]} of tip "
                             f"{tip.tool_frame!r} is not the same as tip 0's")
        # tip k's trunk links (its base and the links moved by its first m joints) are tip 0's
        rename = {f"{tree.name}_{tip.tool_frame}_link_{i}": f"{tree.name}_{first.tool_frame}"
                                                             f"_link_{i}" for i in range(1, m + 1)}
        trunk = set(tip.joint_names[:m])
        for element in doc:
            if element.tag == "link" and (element.get("name") in rename
                                          or element.get("name") == tree.base_frame):
                continue
            if element.tag == "joint" and element.get("name") in trunk:
                continue
            if element.tag == "material":
                continue
            for end in element.findall("parent") + element.findall("child"):
                end.set("link", rename.get(end.get("link"), end.get("link")))
            root.append(element)
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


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
