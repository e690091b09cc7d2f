"""Regenerate the built-in robots' ``robot.collision`` sections (config/sia20d.yaml,
config/sda20d.yaml) from ROS-Industrial's Motoman SIA20D description.

    python scripts/collision_models.py /path/to/ros-industrial/motoman

Source: ``motoman_sia20d_support`` (github.com/ros-industrial/motoman, BSD): its URDF, its
collision STL meshes (Yaskawa's CAD, simplified) and the SRDF of ``motoman_sia20d_moveit_config``.
Each mesh becomes its bounding capsule along the principal axis
(:func:`pso_ik_ros.core.collision.bounding_capsule`), moved from the URDF link frame to the DH
body frame it rides on (the two chains agree: same tool position for joint signs
(+, +, +, -, -, -, +)). The SRDF's disabled pairs are kept.

The SDA20D right arm has the SIA20D's joint chain (the paper's Tables 1 and 2 list the same
d and alpha after the turntable), so it takes the same capsules one body further down the chain.
Its base pedestal, torso and the left arm are not in any stored description: the pedestal and
torso sizes are OUR ESTIMATES, written below with the reasoning, and the left arm is the right
arm's capsules at its home configuration mirrored through the torso's middle plane, fixed to
the torso (it turns with the turntable).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from pso_ik_ros.core import load_robot
from pso_ik_ros.core.collision import Capsule, CollisionModel, Element, transformed
from pso_ik_ros.core.collision_sources import collision_from_urdf, srdf_disabled_pairs
from pso_ik_ros.core.urdf import robot_from_urdf

SIA_SIGNS = np.array([1, 1, 1, -1, -1, -1, 1.0])   # URDF joint = sign * DH joint
# SDA20D pedestal and torso: OUR ESTIMATES (no SDA20D drawing or mesh is stored here), chosen
# to hold the parts the DH table implies: the turntable axis is the base z axis, the shoulders
# sit 1.2 m up and 0.41 m either side of it.
PEDESTAL = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.85), 0.2)          # a column on the floor [m]
TORSO = ((0.0, 0.0, 1.0), (0.0, 0.0, 1.3), 0.2)              # the torso between the shoulders


def sia20d(root: Path):
    """The SIA20D's elements on DH bodies and its SRDF's disabled pairs."""
    support = root / "motoman_sia20d_support"
    urdf = (support / "urdf" / "sia20d.urdf").read_text()
    srdf = (root / "motoman_sia20d_moveit_config" / "config" / "motoman_sia20d.srdf").read_text()

    def resolve(filename):
        path = support / filename.split("motoman_sia20d_support/", 1)[-1]
        return path.read_bytes() if path.exists() else None

    urdf_robot = robot_from_urdf(urdf, "base_link", "link_t")
    dh = load_robot("sia20d")
    model, warnings = collision_from_urdf(urdf, urdf_robot, "base_link", "link_t", resolve)
    if warnings:
        raise SystemExit("\n".join(warnings))
    zero = np.zeros(dh.dof)
    dh_poses = CollisionModel(dh, []).body_poses(zero)
    urdf_poses = CollisionModel(urdf_robot, []).body_poses(zero)
    to_dh = [np.linalg.inv(a) @ b for a, b in zip(dh_poses, urdf_poses)]
    elements = [Element(e.name, e.body, tuple(transformed(list(e.capsules), to_dh[e.body])))
                for e in model.elements]
    check = CollisionModel(dh, elements)
    q = np.random.default_rng(0).uniform(-1, 1, (20, dh.dof))
    worst = max(np.abs(a.a - b.a).max() for row in q for (_, a), (_, b) in
                zip(check.world_capsules(row), model.world_capsules(row * SIA_SIGNS)))
    print(f"# SIA20D: URDF and DH capsules agree within {1e3 * worst:.2f} mm over 20 "
          f"configurations", file=sys.stderr)
    return elements, srdf_disabled_pairs(srdf)


def sda20d(arm: list[Element], disabled):
    """The SDA20D's elements: pedestal (base), torso and left arm (turntable body), right arm."""
    robot = load_robot("sda20d")
    right = [Element(f"arm_right_{e.name}", e.body + 1, e.capsules) for e in arm if e.body > 0]
    poses = CollisionModel(robot, []).body_poses(np.zeros(robot.dof))
    to_torso = np.linalg.inv(poses[1])
    torso = Element("torso", 1, tuple(transformed([Capsule(np.array(TORSO[0]), np.array(TORSO[1]),
                                                           TORSO[2])], to_torso)))
    pedestal = Element("base_link", 0, (Capsule(np.array(PEDESTAL[0]), np.array(PEDESTAL[1]),
                                                PEDESTAL[2]),))
    # the left arm: the right arm at home, in the torso's frame, mirrored through its middle
    # plane (z = 0 of the torso frame, the plane between the shoulders)
    home = CollisionModel(robot, right).body_poses(robot.home)
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])
    left = []
    for e in right:
        if e.body < 2:
            continue
        capsules = transformed(list(e.capsules), mirror @ np.linalg.inv(home[1]) @ home[e.body])
        left.append(Element(e.name.replace("arm_right_", "arm_left_"), 1, tuple(capsules)))
    pairs = [(f"arm_right_{a}", f"arm_right_{b}") for a, b in disabled
             if a != "base_link" and b != "base_link"]
    return [pedestal, torso, *left, *right], pairs


def section(elements, disabled) -> str:
    """The ``robot.collision`` YAML block of a params file."""
    lines = ["      collision:", "        elements: [" + ", ".join(e.name for e in elements) + "]"]
    for e in elements:
        numbers = [round(float(x), 4) for c in e.capsules
                   for x in (*c.a, *c.b, c.radius)]
        lines += [f"        {e.name}:", f"          body: {e.body}",
                  f"          capsules: {numbers}"]
    flat = [name for pair in disabled for name in pair]
    lines.append("        disabled_pairs: [" + ", ".join(flat) + "]")
    return "\n".join(lines)


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
    arm, disabled = sia20d(root)
    names = {e.name for e in arm}
    print("# --- config/sia20d.yaml")
    print(section(arm, [p for p in disabled if set(p) <= names]))
    print("# --- config/sda20d.yaml")
    print(section(*sda20d(arm, disabled)))


if __name__ == "__main__":
    main()
