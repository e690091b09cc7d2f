"""Robots read from URDF (and written to it): real-shaped chains, refusals, the Panda, round trips."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from pso_ik_ros.core import (ConfigError, IkSolver, PsoParams, load_robot, robot_from_description,
                             robot_from_urdf, urdf_from_robot)
from pso_ik_ros.core.urdf import CONTINUOUS_LIMITS
from pso_ik_ros.urdf_cli import main as urdf_main

CONFIG = Path(__file__).resolve().parents[2] / "config"
PI = math.pi

# ---------------------------------------------------------------------------------------------
# A test arm of real shape, described once as data: the URDF text and the reference FK below are
# both built from it. Joint: name, type, parent, child, xyz, rpy, axis (None: no <axis>), limits.
ARM = [
    ("mount", "fixed", "world", "base_link", (0.1, -0.2, 0.05), (0.0, 0.0, 0.7), None, None),
    ("j1", "revolute", "base_link", "l1", (0, 0, 0.2), (0, 0, 0.3), (0, 0, 1), (-2.9, 2.9, 2.0)),
    ("j2", "revolute", "l1", "l2", (0, 0.05, 0.1), (0.1, -0.2, 0.4), (0, -1, 0), (-2.0, 2.0, 1.5)),
    ("j3", "continuous", "l2", "l3", (0.0, 0.0, 0.35), (PI / 2, 0, 0), (0, 0, -1), (None, None, 3.0)),
    ("j4", "prismatic", "l3", "l4", (0.02, 0.0, 0.1), (0, PI / 2, 0), (1, 1, 0), (0.0, 0.3, 0.5)),
    ("elbow_cover", "fixed", "l4", "l4b", (0.0, 0.1, 0.0), (-0.3, 0.2, 0.1), None, None),
    ("j5", "revolute", "l4b", "l5", (0.0, 0.0, 0.3), (0, 0, 0), None, (-1.5, 2.5, 2.5)),
    ("j6", "revolute", "l5", "l6", (0.1, 0.0, 0.0), (-PI / 2, 0, PI), (0.3, -0.5, 0.8),
     (-3.0, 1.0, 2.5)),
    ("j7", "revolute", "l6", "l7", (0.0, 0.0, 0.08), (0, 0, 0), (0, 0, 1), (-3.0, 3.0, 4.0)),
    ("flange_joint", "fixed", "l7", "flange", (0, 0, 0.05), (0, 0, 0), None, None),
    ("tool_joint", "fixed", "flange", "tcp", (0.0, 0.03, 0.12), (PI / 2, 0.0, PI / 4), None, None),
]
# Off the chain: a gripper finger branch (with a mimic joint), a camera on a floating joint.
BRANCHES = [
    ("finger_left_joint", "prismatic", "flange", "finger_left", (0, 0.01, 0.05), (0, 0, 0),
     (0, 1, 0), (0.0, 0.04, 0.2)),
    ("finger_right_joint", "prismatic", "flange", "finger_right", (0, -0.01, 0.05), (0, 0, 0),
     (0, -1, 0), (0.0, 0.04, 0.2)),
]
MOVING = [j for j in ARM if j[1] != "fixed"]


def arm_urdf(joints=ARM, branches=BRANCHES, extra_joint_xml: dict | None = None) -> str:
    """URDF text of ``joints`` + ``branches``, with the clutter real files carry."""
    extra_joint_xml = extra_joint_xml or {}
    links = ["world"] + [j[3] for j in joints + branches] + ["camera"]
    parts = ['<?xml version="1.0"?>', '<robot name="test_arm" xmlns:xacro="http://www.ros.org/wiki/xacro">',
             '  <material name="blue"><color rgba="0 0 1 1"/></material>']
    for link in links:
        parts.append(f'''  <link name="{link}">
    <inertial><mass value="1.2"/><origin xyz="0 0 0.1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://test_arm_description/meshes/{link}.dae"/></geometry>
      <material name="blue"/></visual>
    <collision><geometry><mesh filename="package://test_arm_description/meshes/{link}.stl"
    scale="0.001 0.001 0.001"/></geometry></collision>
  </link>''')
    for name, kind, parent, child, xyz, rpy, axis, limits in joints + branches:
        body = [f'    <parent link="{parent}"/>', f'    <child link="{child}"/>',
                f'    <origin xyz="{" ".join(map(repr, map(float, xyz)))}" '
                f'rpy="{" ".join(map(repr, map(float, rpy)))}"/>']
        if axis is not None:
            body.append(f'    <axis xyz="{" ".join(map(str, axis))}"/>')
        if limits is not None:
            lower, upper, velocity = limits
            bounds = "" if lower is None else f'lower="{lower}" upper="{upper}" '
            body.append(f'    <limit {bounds}effort="50" velocity="{velocity}"/>')
            body.append('    <dynamics damping="0.5" friction="0.1"/>')
        if name == "finger_right_joint":
            body.append('    <mimic joint="finger_left_joint" multiplier="1" offset="0"/>')
        body.append(extra_joint_xml.get(name, ""))
        parts.append(f'  <joint name="{name}" type="{kind}">\n' + "\n".join(body) + "\n  </joint>")
    parts += ['  <joint name="camera_joint" type="floating"><parent link="world"/>'
              '<child link="camera"/></joint>',
              '  <transmission name="j1_trans"><type>transmission_interface/SimpleTransmission</type>'
              '<joint name="j1"><hardwareInterface>hardware_interface/PositionJointInterface'
              '</hardwareInterface></joint></transmission>',
              '  <gazebo reference="l1"><material>Gazebo/Orange</material></gazebo>',
              '  <gazebo><plugin name="ros2_control" filename="libgazebo_ros2_control.so"/></gazebo>',
              "</robot>"]
    return "\n".join(parts) + "\n"


# Reference kinematics, written out joint by joint (no code shared with the library).
def rot_x(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def homogeneous(rotation=np.eye(3), translation=(0, 0, 0)):
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, translation
    return out


def about_axis(axis, angle):
    """Rotation about a unit axis from the unit quaternion (cos a/2, sin a/2 axis)."""
    w, (x, y, z) = math.cos(angle / 2), np.asarray(axis) * math.sin(angle / 2)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def reference_fk(joints, q):
    """Tip pose of ``joints`` (the ARM rows from the base down) at q: origin, then motion."""
    pose, k = np.eye(4), 0
    for name, kind, parent, child, xyz, rpy, axis, limits in joints:
        roll, pitch, yaw = rpy
        pose = pose @ homogeneous(rot_z(yaw) @ rot_y(pitch) @ rot_x(roll), xyz)
        if kind == "fixed":
            continue
        unit = np.array(axis if axis is not None else (1, 0, 0), dtype=float)
        unit /= np.linalg.norm(unit)
        if kind == "prismatic":
            pose = pose @ homogeneous(translation=q[k] * unit)
        else:
            pose = pose @ homogeneous(about_axis(unit, q[k]))
        k += 1
    return pose


def chain_rows(base, tip):
    """The ARM rows from below ``base`` down to ``tip``."""
    start = next(i for i, j in enumerate(ARM) if j[2] == base)
    end = next(i for i, j in enumerate(ARM) if j[3] == tip)
    return ARM[start:end + 1]


@pytest.fixture(scope="module")
def arm():
    return robot_from_urdf(arm_urdf(), "base_link", "tcp")


def random_q(robot, count, seed):
    return np.random.default_rng(seed).uniform(robot.lower, robot.upper, (count, robot.dof))


def finite_difference_jacobian(robot, q, eps=1e-6):
    base = robot.fk(q)
    out = np.zeros((6, robot.dof))
    for j in range(robot.dof):
        dq = np.zeros(robot.dof)
        dq[j] = eps
        moved = robot.fk(q + dq)
        out[:3, j] = (moved[:3, 3] - base[:3, 3]) / eps
        skew = (moved[:3, :3] - base[:3, :3]) / eps @ base[:3, :3].T     # [omega]_x
        out[3:, j] = [skew[2, 1], skew[0, 2], skew[1, 0]]
    return out


# ---------------------------------------------------------------------------------------------
# Reading


def test_the_chain_is_read_as_urdf_defines_it(arm):
    assert arm.name == "test_arm" and arm.dof == 7
    assert arm.joint_names == tuple(j[0] for j in MOVING)
    assert (arm.base_frame, arm.tool_frame) == ("base_link", "tcp")
    limits = [j[7] for j in MOVING]
    np.testing.assert_array_equal(arm.lower, [CONTINUOUS_LIMITS[0] if lim[0] is None else lim[0]
                                              for lim in limits])
    np.testing.assert_array_equal(arm.upper, [CONTINUOUS_LIMITS[1] if lim[1] is None else lim[1]
                                              for lim in limits])
    assert CONTINUOUS_LIMITS == (-PI, PI)
    np.testing.assert_array_equal(arm.max_velocity, [lim[2] for lim in limits])
    np.testing.assert_allclose(arm.mid, 0.5 * (arm.lower + arm.upper))
    assert arm.home is None and arm.tool is not None


def test_fk_matches_an_independent_per_joint_product(arm):
    q = random_q(arm, 64, 1)
    batch = arm.fk(q)
    assert batch.shape == (64, 4, 4)
    rows = chain_rows("base_link", "tcp")
    for i in range(64):
        np.testing.assert_allclose(batch[i], reference_fk(rows, q[i]), atol=1e-12)
        np.testing.assert_allclose(arm.fk(q[i]), batch[i], atol=1e-14)


def test_jacobian_matches_finite_differences_including_the_slide(arm):
    q = random_q(arm, 4, 2)
    jac = arm.jacobian(q)
    assert jac.shape == (4, 6, 7)
    for k in range(4):
        np.testing.assert_allclose(jac[k], finite_difference_jacobian(arm, q[k]), atol=1e-5)
    prismatic = arm.joint_names.index("j4")
    np.testing.assert_array_equal(jac[:, 3:, prismatic], 0.0)         # a slide never turns
    np.testing.assert_allclose(np.linalg.norm(jac[:, :3, prismatic], axis=1), 1.0)


def test_fused_call_and_frames_agree_with_fk_and_jacobian(arm):
    q = random_q(arm, 9, 3)
    pose, jac = arm.fk_and_jacobian(q)
    np.testing.assert_allclose(pose, arm.fk(q), atol=1e-14)
    np.testing.assert_allclose(jac, arm.jacobian(q), atol=1e-14)
    single_pose, single_jac = arm.fk_and_jacobian(q[0])
    assert single_pose.shape == (4, 4) and single_jac.shape == (6, 7)
    frames = arm.frames(q)
    assert frames.shape == (9, 8, 4, 4)
    np.testing.assert_allclose(frames[:, -1], pose, atol=1e-14)
    # Frame 1 is joint j2's frame: where the reference product stands just before j2 moves,
    # with z along j2's axis (0 -1 0 in that frame).
    rows = chain_rows("base_link", "tcp")
    j2_fixed = rows[1][:1] + ("fixed",) + rows[1][2:]
    before_j2 = reference_fk(rows[:1] + [j2_fixed], q[0, :1])
    np.testing.assert_allclose(frames[0, 1, :3, 3], before_j2[:3, 3], atol=1e-12)
    np.testing.assert_allclose(frames[0, 1, :3, 2], -before_j2[:3, 1], atol=1e-12)


def test_max_reach_bounds_every_tool_position(arm):
    q = random_q(arm, 2000, 4)
    assert np.max(np.linalg.norm(arm.fk(q)[:, :3, 3], axis=1)) <= arm.max_reach


def test_a_sub_chain_between_inner_links(arm):
    # Base below the mount and the tip at the last moving link: no tool, six joints.
    inner = robot_from_urdf(arm_urdf(), "l1", "l7")
    assert inner.joint_names == arm.joint_names[1:] and inner.tool is None
    q = random_q(inner, 16, 5)
    rows = chain_rows("l1", "l7")
    for i in range(16):
        np.testing.assert_allclose(inner.fk(q[i]), reference_fk(rows, q[i]), atol=1e-12)
    # The tip below fixed joints only: the tool is their product, the chain the same.
    flange = robot_from_urdf(arm_urdf(), "l1", "flange")
    np.testing.assert_allclose(flange.fk(q), reference_fk_batch(chain_rows("l1", "flange"), q),
                               atol=1e-12)


def reference_fk_batch(rows, q):
    return np.array([reference_fk(rows, qi) for qi in q])


def test_a_joint_without_velocity_leaves_max_velocity_unknown():
    text = arm_urdf().replace('effort="50" velocity="2.5"', 'effort="50"')
    assert robot_from_urdf(text, "base_link", "tcp").max_velocity is None


def test_a_continuous_joint_without_a_limit_tag_is_accepted():
    rows = [r if r[0] != "j3" else r[:7] + (None,) for r in ARM]
    robot = robot_from_urdf(arm_urdf(rows), "base_link", "tcp")
    assert robot.max_velocity is None
    assert (robot.lower[2], robot.upper[2]) == CONTINUOUS_LIMITS


def _replace_joint(name, **changes):
    fields = ("name", "kind", "parent", "child", "xyz", "rpy", "axis", "limits")
    return [tuple(changes.get(f, v) for f, v in zip(fields, row)) if row[0] == name else row
            for row in ARM]


@pytest.mark.parametrize("text, base, tip, message", [
    ("<robot name='x'><link name='a'/><joint name='j'", "a", "a", "not well-formed XML"),
    ("<sdf version='1.6'/>", "a", "b", "a URDF has <robot>"),
    (arm_urdf(), "base", "tcp", "base_link 'base' is not a link of the URDF (links: world, base_link"),
    (arm_urdf(), "base_link", "tool0", "tip_link 'tool0' is not a link"),
    (arm_urdf(), "tcp", "base_link", "tip_link 'base_link' is not below base_link 'tcp'"),
    (arm_urdf(), "finger_left", "tcp", "tip_link 'tcp' is not below base_link 'finger_left'"),
    (arm_urdf(), "l2", "l2", "no joints to solve for"),
    (arm_urdf(), "flange", "tcp", "no moving joint between 'flange' and 'tcp'"),
    (arm_urdf(), "flange", "finger_right", "'finger_right_joint' in the chain is a mimic joint"),
    (arm_urdf(), "world", "camera", "joint 'camera_joint' between 'world' and 'camera' is 'floating'"),
    (arm_urdf(_replace_joint("j5", kind="planar")), "base_link", "tcp", "joint 'j5' between"),
    (arm_urdf(_replace_joint("j2", limits=None)), "base_link", "tcp",
     "revolute joint 'j2' has no limits"),
    (arm_urdf(_replace_joint("j4", limits=(None, None, 0.5))), "base_link", "tcp",
     "prismatic joint 'j4' has no limits"),
    (arm_urdf(_replace_joint("j6", limits=(1.0, -1.0, 1.0))), "base_link", "tcp",
     "joint 'j6' has lower limit 1.0 > upper limit -1.0"),
    (arm_urdf(_replace_joint("j1", axis=(0, 0, 0))), "base_link", "tcp", "joint 'j1' has a zero <axis"),
    (arm_urdf(_replace_joint("j1", kind="spherical")), "base_link", "tcp", "'spherical'"),
    (arm_urdf(_replace_joint("j2", limits=(-1.0, 1.0, -2.0))), "base_link", "tcp",
     "joint 'j2' <limit velocity=-2.0> is negative"),
    (arm_urdf().replace('xyz="0.0 0.0 0.35"', 'xyz="0 0 ${arm_length}"'), "base_link", "tcp",
     "joint 'j3' <origin xyz> must be 3 finite numbers, got '0 0 ${arm_length}' (unexpanded xacro"),
    (arm_urdf().replace('rpy="0.1 -0.2 0.4"', 'rpy="0.1 -0.2"'), "base_link", "tcp",
     "joint 'j2' <origin rpy> must be 3 finite numbers"),
    (arm_urdf().replace('<child link="l3"/>', '<child link="l2"/>', 1), "base_link", "tcp",
     "link 'l2' is the child of two joints"),
], ids=["malformed-xml", "not-urdf", "unknown-base", "unknown-tip", "tip-above-base",
        "tip-on-another-branch", "tip-is-base", "fixed-only", "mimic", "floating", "planar",
        "revolute-no-limits", "prismatic-no-limits", "lower-above-upper", "zero-axis",
        "unknown-type", "negative-velocity", "xacro", "short-rpy", "two-parents"])
def test_bad_urdf_is_refused_naming_the_problem(text, base, tip, message):
    with pytest.raises(ConfigError) as info:
        robot_from_urdf(text, base, tip)
    assert message in str(info.value)


def test_an_entity_expansion_bomb_is_refused_not_expanded():
    entities = '<!ENTITY e0 "lol">' + "".join(
        f'<!ENTITY e{i} "{f"&e{i - 1};" * 10}">' for i in range(1, 10))
    bomb = f'<?xml version="1.0"?><!DOCTYPE robot [{entities}]><robot name="&e9;"/>'
    with pytest.raises(ConfigError, match="not well-formed XML"):
        robot_from_urdf(bomb, "a", "b")


def test_a_mimic_or_floating_joint_off_the_chain_is_ignored(arm):
    # ARM's URDF has both (the right finger, the camera); it loaded. Without them: the same FK.
    plain = robot_from_urdf(arm_urdf(branches=[]).replace("floating", "fixed"), "base_link", "tcp")
    q = random_q(arm, 8, 6)
    np.testing.assert_allclose(plain.fk(q), arm.fk(q), atol=1e-15)


def test_a_description_params_mapping_builds_the_robot(arm):
    params = {"robot_description": arm_urdf(), "base_link": "base_link", "tip_link": "tcp"}
    robot = robot_from_description(params)
    q = random_q(arm, 4, 7)
    np.testing.assert_allclose(robot.fk(q), arm.fk(q), atol=1e-15)
    with pytest.raises(ConfigError, match="missing field 'tip_link'"):
        robot_from_description({"robot_description": arm_urdf(), "base_link": "base_link"})


def test_the_solver_handles_slides_and_continuous_joints(arm):
    solver = IkSolver(arm, PsoParams.preset("default"), rng=8)
    for q_true in random_q(arm, 3, 9) * 0.9:
        result = solver.solve(arm.fk(q_true))
        assert result.success, result
        assert arm.within_limits(result.q)
        target, reached = arm.fk(q_true), arm.fk(result.q)    # the solver's tolerances
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) <= 1e-6
        cos_angle = (np.trace(reached[:3, :3].T @ target[:3, :3]) - 1) / 2
        assert math.acos(min(1.0, cos_angle)) <= 1e-5


# ---------------------------------------------------------------------------------------------
# Writing, and the round trip


@pytest.mark.parametrize("name", ["sia20d", "sda20d"])
@pytest.mark.parametrize("with_tool", [False, True], ids=["flange", "tool"])
def test_dh_robot_round_trips_through_urdf(name, with_tool):
    robot = load_robot(name)
    if with_tool:
        tool = np.eye(4)
        tool[:3, :3], tool[:3, 3] = rot_z(0.4) @ rot_x(PI / 2), (0.01, -0.02, 0.15)
        robot = dataclasses.replace(robot, tool=tool)
    back = robot_from_urdf(urdf_from_robot(robot), robot.base_frame, robot.tool_frame)
    assert back.joint_names == robot.joint_names and back.name == robot.name
    np.testing.assert_array_equal(back.lower, robot.lower)
    np.testing.assert_array_equal(back.upper, robot.upper)
    np.testing.assert_array_equal(back.max_velocity, robot.max_velocity)
    q = random_q(robot, 200, 10)
    assert np.max(np.abs(back.fk(q) - robot.fk(q))) <= 1e-12
    assert np.max(np.abs(back.jacobian(q) - robot.jacobian(q))) <= 1e-12
    assert back.max_reach == pytest.approx(robot.max_reach, abs=1e-12)


def test_urdf_robots_round_trip_too(arm):
    back = robot_from_urdf(urdf_from_robot(arm), "base_link", "tcp")
    q = random_q(arm, 50, 11)
    np.testing.assert_allclose(back.fk(q), arm.fk(q), atol=1e-12)
    np.testing.assert_allclose(back.jacobian(q), arm.jacobian(q), atol=1e-12)


def test_the_written_urdf_has_what_rviz_needs():
    import xml.etree.ElementTree as ET

    robot = load_robot("sia20d")
    root = ET.fromstring(urdf_from_robot(robot))
    links = [link.get("name") for link in root.findall("link")]
    assert links[0] == "base_link" and links[-1] == "tool0" and len(set(links)) == len(links)
    joints = root.findall("joint")
    moving = [j for j in joints if j.get("type") != "fixed"]
    assert [j.get("name") for j in moving] == list(robot.joint_names)
    for joint, vmax, low, high in zip(moving, robot.max_velocity, robot.lower, robot.upper):
        limit = joint.find("limit")
        assert float(limit.get("velocity")) == vmax and float(limit.get("effort")) == 0.0
        assert (float(limit.get("lower")), float(limit.get("upper"))) == (low, high)
    # Every link with a joint ahead of it shows a cylinder of that length.
    lengths = [float(c.get("length")) for c in root.iter("cylinder")]
    for length in (0.41, 0.49, 0.42, 0.18):
        assert any(abs(x - length) < 1e-12 for x in lengths)
    # A tree: every link but the base is the child of exactly one joint.
    children = [j.find("child").get("link") for j in joints]
    assert sorted(children) == sorted(links[1:])


def test_pso_ik_urdf_prints_or_writes_the_urdf(capsys, tmp_path):
    assert urdf_main(["sda20d"]) == 0
    text = capsys.readouterr().out
    robot = robot_from_urdf(text, "base_link", load_robot("sda20d").tool_frame)
    assert robot.dof == 8
    out = tmp_path / "sia20d.urdf"
    assert urdf_main(["sia20d", "--output", str(out)]) == 0
    assert robot_from_urdf(out.read_text(), "base_link", "tool0").dof == 7
    assert urdf_main([str(tmp_path / "missing.yaml")]) == 2
    assert "does not exist" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# The Franka Emika Panda (config/panda.urdf, config/panda.yaml)


def modified_dh(a, d, alpha, theta):
    """Craig's convention, as Franka publishes the Panda: Rx(alpha) Tx(a) Rz(theta) Tz(d)."""
    return homogeneous(rot_x(alpha), (a, 0, 0)) @ homogeneous(rot_z(theta), (0, 0, d))


# Franka's published modified-DH table (a, d, alpha) of joints 1-7, then the flange (d = 0.107).
PANDA_DH = [(0, 0.333, 0), (0, 0, -PI / 2), (0, 0.316, PI / 2), (0.0825, 0, PI / 2),
            (-0.0825, 0.384, -PI / 2), (0, 0, PI / 2), (0.088, 0, PI / 2)]


@pytest.fixture(scope="module")
def panda():
    return load_robot(CONFIG / "panda.yaml")


def test_panda_yaml_carries_panda_urdf():
    params = yaml.safe_load((CONFIG / "panda.yaml").read_text())["/**"]["ros__parameters"]
    assert params["robot_description"] == (CONFIG / "panda.urdf").read_text()
    assert (params["base_link"], params["tip_link"]) == ("panda_link0", "panda_link8")


def test_panda_matches_the_published_dh_table_and_limits(panda):
    assert panda.dof == 7 and panda.name == "panda"
    assert panda.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    np.testing.assert_allclose(panda.fk(np.zeros(7))[:3, 3], [0.088, 0.0, 0.926], atol=1e-12)
    np.testing.assert_allclose(panda.fk(np.zeros(7))[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)
    for q in random_q(panda, 32, 12):
        pose = np.eye(4)
        for (a, d, alpha), theta in zip(PANDA_DH, q):
            pose = pose @ modified_dh(a, d, alpha, theta)
        pose = pose @ modified_dh(0, 0.107, 0, 0)
        np.testing.assert_allclose(panda.fk(q), pose, atol=1e-12)
    np.testing.assert_allclose(panda.upper, [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
    np.testing.assert_allclose(panda.lower, [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175,
                                             -2.8973])
    np.testing.assert_allclose(panda.max_velocity, [2.175] * 4 + [2.61] * 3)
    # The hand's finger joints (prismatic, one a mimic) are a branch and stay out of the chain.
    assert all("finger" not in name for name in panda.joint_names)


def test_panda_solves_random_reachable_targets(panda):
    solver = IkSolver(panda, PsoParams.preset("default"), rng=13)
    for q_true in random_q(panda, 5, 14):
        target = panda.fk(q_true)
        result = solver.solve(target)
        assert result.success, result
        assert panda.within_limits(result.q)
        reached = panda.fk(result.q)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) <= 1e-6    # the solver's
        cos_angle = (np.trace(reached[:3, :3].T @ target[:3, :3]) - 1) / 2   # tolerances
        assert math.acos(min(1.0, cos_angle)) <= 1e-5


def test_written_urdfs_can_be_passed_as_a_command_line_parameter():
    # rcl reads `-p robot_description:=...` as YAML: ": " anywhere would make it a mapping.
    for name in ("sia20d", "sda20d"):
        assert ": " not in urdf_from_robot(load_robot(name))
