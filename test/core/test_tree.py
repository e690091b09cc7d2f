"""The dual-arm SDA20D as one kinematic tree (issue 24): the built-in sda20d_dual, multi-tip FK
and Jacobians against the test's own DH product and mirror, the bodies the collision model
rides on, URDF trees (tip_links) both ways, and the refusals.

The test's own kinematics: the right arm is the paper's Table 2 (written below, not read from
the config); the left arm is its mirror image, left pose = K S K^-1 T_right N with K the frame
after the turntable (DH frame 1), S = diag(1, 1, -1, 1) in K (the sagittal plane) and
N = diag(1, -1, 1, 1) (each frame's own y flipped so it stays right-handed)."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from pso_ik_ros.core import load_robot
from pso_ik_ros.core.robot import ConfigError, Robot
from pso_ik_ros.core.tree import RobotTree, mirrored_robot
from pso_ik_ros.core.urdf import robot_from_urdf, tree_from_urdf, urdf_from_tree

# the paper's Table 2 (SDA20D turntable + right arm), standard DH, metres and radians
TABLE2_D = [1.2, 0.41, 0.0, 0.49, 0.0, 0.42, 0.0, 0.18]
TABLE2_ALPHA = np.radians([90, -90, 90, -90, 90, -90, 90, 0])
S = np.diag([1.0, 1.0, -1.0, 1.0])
N = np.diag([1.0, -1.0, 1.0, 1.0])
NAMES = ("torso_joint_b1",) + tuple(f"arm_right_joint_{j}" for j in
                                    ("1_s", "2_l", "3_e", "4_u", "5_r", "6_b", "7_t")) \
    + tuple(f"arm_left_joint_{j}" for j in ("1_s", "2_l", "3_e", "4_u", "5_r", "6_b", "7_t"))
RIGHT = list(range(8))                 # tree joints of the right tip
LEFT = [0] + list(range(8, 15))        # tree joints of the left tip


def dh(theta, d, alpha):
    """One standard DH row Rz(theta) Tz(d) Rx(alpha) (a = 0 in Table 2), (4, 4)."""
    c, s, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[c, -s * ca, s * sa, 0.0], [s, c * ca, -c * sa, 0.0],
                     [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]])


def own_right_frames(q8):
    """DH frames 0 .. 8 of the right chain (frame 8: the tool plate), (9, 4, 4)."""
    frames = [np.eye(4)]
    for i in range(8):
        frames.append(frames[-1] @ dh(q8[i], TABLE2_D[i], TABLE2_ALPHA[i]))
    return np.array(frames)


def own_mirror(q0):
    """K S K^-1 for turntable angle q0: the sagittal reflection in the base frame."""
    k = dh(q0, TABLE2_D[0], TABLE2_ALPHA[0])
    return k @ S @ np.linalg.inv(k)


def own_fk(q):
    """Both tips' poses (2, 4, 4) of a tree configuration q (15,), by the test's own product."""
    q = np.asarray(q, dtype=float)
    right = own_right_frames(q[RIGHT])[-1]
    left = own_mirror(q[0]) @ own_right_frames(q[LEFT])[-1] @ N
    return np.array([right, left])


TURN = np.diag([1.0, -1.0, -1.0, 1.0])   # half a turn about x: the mirrored axis -z to z


def own_body_poses(q):
    """The collision bodies (16, 4, 4) of a tree configuration q (15,), by the test's own FK:
    body 0 the base, 1 .. 8 the right arm's DH frames 1 .. 8 (8: the tool plate), 9 .. 15 the
    left arm's: the mirrored frames K S K^-1 F_i N (i = 2 .. 8), turned half a turn about x
    where the mirrored joint axis (-z) is turned to z (the chain frames' convention), not the
    tool frame."""
    q = np.asarray(q, dtype=float)
    right, left = own_right_frames(q[RIGHT]), own_right_frames(q[LEFT])
    m = own_mirror(q[0])
    mirrored = [m @ left[i] @ N @ (TURN if i < 8 else np.eye(4)) for i in range(2, 9)]
    return np.concatenate([np.eye(4)[None], right[1:], np.array(mirrored)])


def own_jacobian(q, tip, h=1e-6):
    """Tip's geometric Jacobian (6, 15) by central differences of :func:`own_fk`."""
    jac = np.zeros((6, 15))
    for j in range(15):
        plus, minus = np.array(q, float), np.array(q, float)
        plus[j] += h
        minus[j] -= h
        tp, tm = own_fk(plus)[tip], own_fk(minus)[tip]
        jac[:3, j] = (tp[:3, 3] - tm[:3, 3]) / (2 * h)
        w = tp[:3, :3] @ tm[:3, :3].T                 # a small rotation: (w - w^T) / 2 = [omega]x
        jac[3:, j] = np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]]) / (4 * h)
    return jac


@pytest.fixture(scope="module")
def tree():
    return load_robot("sda20d_dual")


def random_q(tree, count, seed):
    return np.random.default_rng(seed).uniform(tree.lower, tree.upper, (count, tree.dof))


def test_builtin_is_a_15_joint_tree(tree):
    assert isinstance(tree, RobotTree)
    assert tree.joint_names == NAMES
    assert tree.tip_names == ("arm_right_tool0", "arm_left_tool0")
    right = load_robot("sda20d")
    assert isinstance(right, Robot)              # serial robots load as before
    np.testing.assert_array_equal(tree.home[RIGHT], right.home)
    np.testing.assert_array_equal(tree.home[8:], right.home[1:])   # the arms mirror at home
    np.testing.assert_array_equal(tree.lower[LEFT], right.lower)
    np.testing.assert_array_equal(tree.upper[8:], right.upper[1:])
    poses = own_fk(tree.home)
    assert np.allclose(poses[0][:3, 3], [0.547, -0.773, 1.2], atol=1e-3)
    assert np.allclose(poses[1][:3, 3], [0.547, 0.773, 1.2], atol=1e-3)


def test_fk_of_both_tips_is_the_own_product(tree):
    q = np.vstack([tree.home, random_q(tree, 60, 1)])
    poses = tree.fk(q)
    assert poses.shape == (61, 2, 4, 4)
    for row, pose in zip(q, poses):
        np.testing.assert_allclose(pose, own_fk(row), rtol=0, atol=1e-12)
    np.testing.assert_allclose(tree.fk(q[3]), own_fk(q[3]), rtol=0, atol=1e-12)


def test_jacobian_by_finite_differences_and_zeros_off_each_path(tree):
    q = random_q(tree, 8, 2)
    poses, jac = tree.fk_and_jacobian(q)
    assert jac.shape == (8, 2, 6, 15)
    for p, row in enumerate(q):
        for tip in (0, 1):
            np.testing.assert_allclose(jac[p, tip], own_jacobian(row, tip), rtol=0, atol=1e-7)
    assert np.all(jac[:, 0, :, 8:] == 0.0)       # the right tool ignores the left arm
    assert np.all(jac[:, 1, :, 1:8] == 0.0)      # and the other way round
    assert np.all(np.abs(jac[:, :, :, 0]).max(axis=-1) > 1e-3)   # both follow the turntable


def test_mirror_at_equal_arm_values(tree):
    """At equal arm values the left tool is the right one reflected: position by the plane,
    z and x axes reflected, y the reflection negated (N)."""
    for row in random_q(tree, 20, 3):
        row[8:] = row[1:8]
        right, left = tree.fk(row)
        np.testing.assert_allclose(left, own_mirror(row[0]) @ right @ N, rtol=0, atol=1e-12)


def test_body_poses_are_the_links_each_joint_moves(tree):
    """Body 0 the base, body j + 1 the link tree joint j moves (a tip's last: its tool frame),
    as the test's own FK: the right arm's DH frames 1 .. 8; the left arm's are the mirrored
    frames K S K^-1 F N, turned half a turn about x where the mirrored joint axis (-z) is
    turned to z (the chain frames' convention), not for the tool frame."""
    q = random_q(tree, 5, 4)
    poses = tree.body_poses(q)
    assert poses.shape == (5, 16, 4, 4)
    for row, pose in zip(q, poses):
        np.testing.assert_allclose(pose, own_body_poses(row), rtol=0, atol=1e-12)
    np.testing.assert_allclose(tree.body_poses(q[0]), poses[0], atol=0)
    np.testing.assert_array_equal(tree.body_parent,
                                  [-1, 0, 1, 2, 3, 4, 5, 6, 7, 1, 9, 10, 11, 12, 13, 14])


def test_shared_joint_with_different_limits_is_refused(tree):
    right, left = tree.tips
    narrow = Robot(name="left", joint_names=left.joint_names, chain=left.chain,
                   lower=np.r_[-1.0, left.lower[1:]], upper=left.upper,
                   base_frame=left.base_frame, tool_frame=left.tool_frame, tool=left.tool)
    with pytest.raises(ConfigError, match="shared joint 'torso_joint_b1' has different limits"):
        RobotTree("bad", (right, narrow))
    RobotTree("good", (right, left))


def write_params(path, parameters):
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": parameters}}))
    return path


def test_tree_params_refusals_name_the_field(tmp_path):
    good = {"first": "sda20d", "mirror": {"trunk": 1, "normal": [0, 0, 1],
                                          "rename": ["arm_right_", "arm_left_"]}}
    cases = [({"trunk": "one"}, "robot.tree.mirror.trunk"),
             ({"trunk": 0}, "trunk must leave joints"),
             ({"normal": [0, 0, 0]}, "robot.tree.mirror.normal"),
             ({"rename": ["arm_right_"]}, "robot.tree.mirror.rename")]
    for change, words in cases:
        tree = {**good, "mirror": {**good["mirror"], **change}}
        path = write_params(tmp_path / "t.yaml", {"robot": {"name": "t", "tree": tree}})
        with pytest.raises(ConfigError, match=words):
            load_robot(path)
    path = write_params(tmp_path / "t.yaml", {"robot": {"tree": good, "home": [0.0] * 14}})
    with pytest.raises(ConfigError, match="robot.home has 14 values, expected 15"):
        load_robot(path)


def test_urdf_of_the_tree_gives_each_tip_back(tree):
    """urdf_from_tree writes one document (the torso link once, both arms on it);
    robot_from_urdf of each tip reproduces the test's own FK of that tip."""
    text = urdf_from_tree(tree)
    assert text.count('name="torso_joint_b1"') == 1
    q = random_q(tree, 30, 5)
    for k, tip in enumerate(tree.tip_names):
        chain = robot_from_urdf(text, "base_link", tip)
        assert chain.joint_names == tuple(NAMES[j] for j in (RIGHT, LEFT)[k])
        for row in q:
            np.testing.assert_allclose(chain.fk(row[(RIGHT, LEFT)[k]]), own_fk(row)[k],
                                       rtol=0, atol=1e-9)


def test_urdf_params_with_tip_links_give_a_tree(tree, tmp_path):
    text = urdf_from_tree(tree)
    path = write_params(tmp_path / "u.yaml", {"robot_description": text,
                                              "base_link": "base_link",
                                              "tip_links": ["arm_right_tool0",
                                                            "arm_left_tool0"]})
    loaded = load_robot(path)
    assert isinstance(loaded, RobotTree)
    assert loaded.joint_names == NAMES and loaded.tip_names == tree.tip_names
    for row in random_q(tree, 20, 6):
        np.testing.assert_allclose(loaded.fk(row), own_fk(row), rtol=0, atol=1e-9)
    single = write_params(tmp_path / "s.yaml", {"robot_description": text,
                                                "base_link": "base_link",
                                                "tip_link": "arm_left_tool0"})
    one = load_robot(single)
    assert isinstance(one, Robot) and one.tool_frame == "arm_left_tool0"


def test_urdf_tip_links_refusals_name_the_tip(tree):
    text = urdf_from_tree(tree)
    with pytest.raises(ConfigError, match="tip_links\\[1\\] 'arm_left_hand'.*not a link"):
        tree_from_urdf(text, "base_link", ["arm_right_tool0", "arm_left_hand"])
    with pytest.raises(ConfigError, match="lists 'arm_right_tool0' twice"):
        tree_from_urdf(text, "base_link", ["arm_right_tool0", "arm_right_tool0"])
    # the left tool is not below the right arm's first link: no shared base
    right_s = f"{tree.name}_link_2"
    with pytest.raises(ConfigError, match="tip_links\\[1\\] 'arm_left_tool0'.*not below"):
        tree_from_urdf(text, right_s, ["arm_right_tool0", "arm_left_tool0"])
    with pytest.raises(ConfigError, match="two or more"):
        tree_from_urdf(text, "base_link", ["arm_right_tool0"])


def test_mirrored_robot_of_the_builtin_is_tip_1(tree):
    left = mirrored_robot(load_robot("sda20d"), 1, [0, 0, 1], ("arm_right_", "arm_left_"))
    q = random_q(tree, 10, 7)
    np.testing.assert_allclose(left.fk(q[:, LEFT]), tree.fk(q)[:, 1], rtol=0, atol=0)


def test_a_shared_joints_body_is_the_first_tips_link(tree):
    """A mirror in another plane (normal x of frame 1): the two tips' frames after the shared
    turntable differ; its body (1) is tip 0's, DH frame 1, and the other arm hangs from it."""
    right = tree.tips[0]
    other = mirrored_robot(right, 1, [1, 0, 0], ("arm_right_", "arm_left_"))
    skew = RobotTree("skew", (right, other))
    q = random_q(tree, 5, 8)
    assert not np.allclose(other.frames(q[:, LEFT])[:, 1], right.frames(q[:, RIGHT])[:, 1])
    poses = skew.body_poses(q)
    for row, pose in zip(q, poses):
        np.testing.assert_allclose(pose[1], own_right_frames(row[RIGHT])[1], rtol=0, atol=1e-12)
    assert skew.body_parent[9] == 1
