"""Robot files, forward kinematics and the Jacobian."""
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from pso_ik_ros.core import ConfigError, load_robot

CONFIG = Path(__file__).resolve().parents[2] / "config"


def dh_matrix(theta, d, a, alpha):
    """The paper's eq. (3), written out independently of the library."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -ca * st, sa * st, a * ct],
                     [st, ca * ct, -sa * ct, a * st],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def product_fk(robot, q):
    pose = np.eye(4)
    for i in range(robot.dof):
        pose = pose @ dh_matrix(q[i] + robot.theta_offset[i], robot.d[i], robot.a[i],
                                robot.alpha[i])
    return pose


@pytest.fixture(scope="module", params=["sia20d", "sda20d"])
def robot(request):
    return load_robot(request.param)


def test_builtin_robots_match_the_paper_tables():
    sia, sda = load_robot("sia20d"), load_robot("sda20d")
    assert (sia.dof, sda.dof) == (7, 8)
    np.testing.assert_allclose(sia.d, [0.41, 0, 0.49, 0, 0.42, 0, 0.18])
    np.testing.assert_allclose(np.degrees(sia.alpha), [-90, 90, -90, 90, -90, 90, 0])
    np.testing.assert_allclose(np.degrees(sia.upper), [180, 110, 170, 130, 180, 110, 180])
    np.testing.assert_allclose(sda.d, [1.2, 0.41, 0, 0.49, 0, 0.42, 0, 0.18])
    np.testing.assert_allclose(np.degrees(sda.alpha), [90, -90, 90, -90, 90, -90, 90, 0])
    np.testing.assert_allclose(np.degrees(sda.upper), [180, 180, 110, 170, 130, 180, 110, 180])
    np.testing.assert_allclose(sia.lower, -sia.upper)
    assert len(set(sia.joint_names)) == 7 and sia.base_frame == "base_link"


def test_sia20d_all_zero_flange_is_1500_mm_up():
    pose = load_robot("sia20d").fk(np.zeros(7))
    np.testing.assert_allclose(pose, [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 1.5], [0, 0, 0, 1]],
                               atol=1e-12)


def test_sia20d_shoulder_at_90_deg_points_the_arm_along_x():
    # Joint 2 turns about y (z1 = Rx(-90 deg) z0 = +y): +90 deg lays the 1.09 m arm along +x
    # from the shoulder at 0.41 m, and the tool z axis with it.
    q = np.zeros(7)
    q[1] = math.pi / 2
    pose = load_robot("sia20d").fk(q)
    np.testing.assert_allclose(pose[:3, 3], [1.09, 0.0, 0.41], atol=1e-12)
    np.testing.assert_allclose(pose[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)


def test_sda20d_all_zero_arm_reaches_along_minus_y_at_turntable_height():
    # Link 1 (alpha = 90 deg) turns the arm's z axis to -y at d1 = 1.2 m.
    pose = load_robot("sda20d").fk(np.zeros(8))
    np.testing.assert_allclose(pose[:3, 3], [0.0, -1.5, 1.2], atol=1e-12)
    np.testing.assert_allclose(pose[:3, 2], [0.0, -1.0, 0.0], atol=1e-12)


def test_sda20d_turntable_rotates_the_whole_arm_about_z():
    robot = load_robot("sda20d")
    q = np.zeros(8)
    q[0] = math.pi / 2
    np.testing.assert_allclose(robot.fk(q)[:3, 3], [1.5, 0.0, 1.2], atol=1e-12)


def test_fk_matches_an_independent_dh_product_on_random_configurations(robot):
    rng = np.random.default_rng(1)
    q = rng.uniform(robot.lower, robot.upper, (64, robot.dof))
    batch = robot.fk(q)
    assert batch.shape == (64, 4, 4)
    for i in range(64):
        np.testing.assert_allclose(batch[i], product_fk(robot, q[i]), atol=1e-12)
        np.testing.assert_allclose(robot.fk(q[i]), batch[i], atol=1e-14)
    rotations = batch[:, :3, :3]
    np.testing.assert_allclose(rotations @ np.swapaxes(rotations, 1, 2),
                               np.broadcast_to(np.eye(3), rotations.shape), atol=1e-12)


def test_jacobian_matches_finite_differences(robot):
    rng = np.random.default_rng(2)
    q = rng.uniform(robot.lower, robot.upper, (5, robot.dof)) * 0.9
    jac = robot.jacobian(q)
    assert jac.shape == (5, 6, robot.dof)
    eps = 1e-6
    for k in range(5):
        np.testing.assert_allclose(robot.jacobian(q[k]), jac[k], atol=1e-14)
        base = robot.fk(q[k])
        for j in range(robot.dof):
            dq = np.zeros(robot.dof)
            dq[j] = eps
            moved = robot.fk(q[k] + dq)
            np.testing.assert_allclose((moved[:3, 3] - base[:3, 3]) / eps, jac[k, :3, j],
                                       atol=1e-5)
            skew = (moved[:3, :3] - base[:3, :3]) / eps @ base[:3, :3].T   # [omega]_x
            omega = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
            np.testing.assert_allclose(omega, jac[k, 3:, j], atol=1e-5)


def test_any_dh_arm_loads_from_a_params_file(tmp_path):
    path = tmp_path / "two_link.yaml"
    path.write_text(yaml.safe_dump({"my_node": {"ros__parameters": {"robot": {
        "name": "planar", "joint_names": ["a", "b"],
        "dh": {"d": [0.0, 0.0], "a": [1.0, 0.5], "alpha": [0.0, 0.0]},
        "lower": [-1.0, -2.0], "upper": [1.0, 2.0]}}}}))
    robot = load_robot(path)
    assert robot.dof == 2 and robot.tool_frame == "tool0"
    np.testing.assert_allclose(robot.fk([0.0, math.pi / 2])[:3, 3], [1.0, 0.5, 0.0], atol=1e-12)


def _good():
    return yaml.safe_load((CONFIG / "sia20d.yaml").read_text())


def _write(tmp_path, data):
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _robot_block(data):
    return data["/**"]["ros__parameters"]["robot"]


@pytest.mark.parametrize("edit, field", [
    (lambda r: r["dh"].update(d=[0.41, 0.0]), "robot.dh.d"),                       # length
    (lambda r: r.update(lower=r["lower"][:-1]), "robot.lower"),                    # length
    (lambda r: r["upper"].__setitem__(2, r["lower"][2]), "robot.lower[2]"),        # lower >= upper
    (lambda r: r["upper"].__setitem__(0, -4.0), "robot.lower[0]"),                 # lower > upper
    (lambda r: r["dh"]["alpha"].__setitem__(1, "ninety"), "robot.dh.alpha[1]"),    # not a number
    (lambda r: r["dh"]["a"].__setitem__(3, float("nan")), "robot.dh.a[3]"),        # NaN
    (lambda r: r["lower"].__setitem__(0, True), "robot.lower[0]"),                 # bool
    (lambda r: r["dh"].pop("alpha"), "robot.dh.alpha"),                            # missing
    (lambda r: r.pop("joint_names"), "robot.joint_names"),                         # missing
    (lambda r: r.update(joint_names=["a", "a", "b", "c", "d", "e", "f"]), "robot.joint_names"),
    (lambda r: r.update(upper=3.0), "robot.upper"),                                # not a list
    (lambda r: r.update(max_velocity=[0.0] * 7), "robot.max_velocity[0]"),         # not > 0
    (lambda r: r.update(home=[4.0] * 7), "robot.home"),                            # outside limits
], ids=["d-length", "lower-length", "lower-equals-upper", "lower-above-upper", "string",
        "nan", "bool", "missing-alpha", "missing-names", "duplicate-names", "scalar",
        "zero-velocity", "home-outside"])
def test_bad_robot_file_is_refused_naming_the_field(tmp_path, edit, field):
    data = _good()
    edit(_robot_block(data))
    with pytest.raises(ConfigError) as info:
        load_robot(_write(tmp_path, data))
    assert field in str(info.value)


def test_files_that_are_not_robot_params_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_robot(tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="ros__parameters"):
        load_robot(_write(tmp_path, {"robot": {"name": "x"}}))
    bad = tmp_path / "broken.yaml"
    bad.write_text("robot: [unclosed")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_robot(bad)


def test_within_limits_is_batched(robot):
    q = np.stack([robot.mid, robot.upper + 0.1])
    assert robot.within_limits(q).tolist() == [True, False]


def test_a_tool_offset_moves_the_tool_point_and_its_jacobian(tmp_path):
    data = _good()
    _robot_block(data).update(tool_xyz=[0.0, 0.0, 0.1], tool_rpy=[0.0, math.pi / 2, 0.0])
    robot = load_robot(_write(tmp_path, data))
    flange = load_robot("sia20d")
    pose = robot.fk(np.zeros(7))
    np.testing.assert_allclose(pose[:3, 3], [0.0, 0.0, 1.6], atol=1e-12)    # 100 mm past 1.5 m
    np.testing.assert_allclose(pose[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)    # Ry(90 deg) z = x
    q = np.random.default_rng(4).uniform(robot.lower, robot.upper, (3, 7))
    np.testing.assert_allclose(robot.fk(q), flange.fk(q) @ robot.tool, atol=1e-12)
    jac, eps = robot.jacobian(q[0]), 1e-6
    for j in range(7):
        dq = np.zeros(7)
        dq[j] = eps
        np.testing.assert_allclose((robot.fk(q[0] + dq)[:3, 3] - robot.fk(q[0])[:3, 3]) / eps,
                                   jac[:3, j], atol=1e-5)
    np.testing.assert_allclose(jac[3:], flange.jacobian(q[0])[3:], atol=1e-12)
    _robot_block(data).update(tool_xyz=[0.0, 0.1])
    with pytest.raises(ConfigError, match="robot.tool_xyz has 2 values, expected 3"):
        load_robot(_write(tmp_path, data))
