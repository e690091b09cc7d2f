"""Regenerate the built-in robots' ``robot.collision`` sections (config/sia20d.yaml,
config/sda20d.yaml) from ROS-Industrial's Motoman SIA20D description.

    python scripts/collision_models.py /path/to/ros-industrial/motoman
    python scripts/collision_models.py --dual      # config/sda20d_dual.yaml, from sda20d.yaml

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

``--dual`` writes the block of the 15-joint ``sda20d_dual`` (:func:`sda20d_dual`) from
config/sda20d.yaml's: pedestal, torso and right arm as they are, and a moving left arm whose
capsules are the right arm's mirrored in the torso's sagittal plane, on the left arm's bodies.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from pso_ik_ros.core import load_robot
from pso_ik_ros.core.collision import Capsule, CollisionModel, Element, transformed
from pso_ik_ros.core.collision_sources import (collision_from_params, collision_from_urdf,
                                               srdf_disabled_pairs)
from pso_ik_ros.core.loading import flat_parameters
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


def sda20d_dual(tree=None):
    """The dual-arm SDA20D's elements and disabled pairs, from config/sda20d.yaml's model:
    ``base_link`` (body 0) and ``torso`` (body 1) as they are, the right arm on bodies 2 .. 8
    as it is, and the left arm on its own bodies (9 .. 15): each right capsule mirrored in the
    plane z = 0 of DH frame 1 (the frame after the turntable, where the mirror of
    :func:`pso_ik_ros.core.tree.mirrored_robot` lies), moved into the left body's frame. The
    transform is constant (checked here on random configurations to 1e-9 m); it negates the
    local z of the joint-frame bodies (the mirrored chain's joint axes are -z, turned to z by
    half a turn about x) and y of the tool body. Disabled pairs: the right arm's and their
    left copies. The fixed left arm of sda20d.yaml (body 1) is dropped: it moves now."""
    single = load_robot("sda20d")
    tree = tree or load_robot("sda20d_dual")
    model = collision_from_params(single, flat_parameters("sda20d"))
    right_tip, left_tip = tree.index
    kept = [e for e in model.elements if e.body == 0 or e.name == "torso"
            or e.name.startswith("arm_right_")]
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])

    def world_mirror(q):            # K S K^-1, K = DH frame 1 (after the turntable)
        k = tree.tips[0].frames(tree.tip_configuration(q, 0))[1]
        return k @ mirror @ np.linalg.inv(k)

    def left_body(e):
        return int(left_tip[int(np.flatnonzero(right_tip == e.body - 1)[0])]) + 1

    home = tree.home
    poses = tree.body_poses(home)
    left = []
    for e in kept:
        if not e.name.startswith("arm_right_"):
            continue
        body = left_body(e)
        move = np.linalg.inv(poses[body]) @ world_mirror(home) @ poses[e.body]
        left.append(Element(e.name.replace("arm_right_", "arm_left_"), body,
                            tuple(transformed(list(e.capsules), move))))
    rng = np.random.default_rng(0)
    for q in rng.uniform(tree.lower, tree.upper, (20, tree.dof)):
        q[left_tip[1:]] = q[right_tip[1:]]             # equal arm values: mirror images
        p = tree.body_poses(q)
        for r, lf in zip([e for e in kept if e.name.startswith("arm_right_")], left):
            for cr, cl in zip(transformed(list(r.capsules), world_mirror(q) @ p[r.body]),
                              transformed(list(lf.capsules), p[lf.body])):
                assert np.allclose([cr.a, cr.b], [cl.a, cl.b], atol=1e-9), (r.name, lf.name)
    pairs = [pair for pair in model.disabled if all(n.startswith("arm_right_") for n in pair)]
    pairs += [tuple(n.replace("arm_right_", "arm_left_") for n in pair) for pair in pairs]
    return [*kept[:2], *left, *kept[2:]], pairs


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
    if sys.argv[1:] == ["--dual"]:
        print("# --- config/sda20d_dual.yaml")
        print(section(*sda20d_dual()))
        return
    root = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
    arm, disabled = sia20d(root)
    names = {e.name for e in arm}
    print("# --- config/sia20d.yaml")
    print(section(arm, [p for p in disabled if set(p) <= names]))
    print("# --- config/sda20d.yaml")
    print(section(*sda20d(arm, disabled)))


if __name__ == "__main__":
    main()
