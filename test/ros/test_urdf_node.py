"""The node built from a URDF: robot_description from a params file, from -p, from the
/robot_description topic; answers in the URDF's joint names, checked by FK; bad URDFs refused;
a package:// collision mesh found through the ament index."""
import os
import struct
import subprocess
import sys

import numpy as np
import pytest
import yaml
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from pso_ik_ros.conversions import matrix_to_pose, path_message
from pso_ik_ros.core import circle_path, load_robot, urdf_from_robot
from pso_ik_ros.core.loading import builtin_config_path
from pso_ik_ros.core.timing import sample_quintic
from pso_ik_ros.launching import NodeProcess, ros_environment, wait_for

from checks import SIA, check_solution, check_trajectory

PANDA_YAML = builtin_config_path("sia20d").parent / "panda.yaml"
PANDA = load_robot(PANDA_YAML)


def solve_random_targets(client, robot, count, seed):
    rng = np.random.default_rng(seed)
    solved = 0
    for _ in range(count):
        target = robot.fk(rng.uniform(robot.lower, robot.upper) * 0.9)
        response = client.solve(matrix_to_pose(target))
        if response.success:
            solved += 1
            _, position, angle = check_solution(robot, response, target)
            assert position <= 1e-6 and angle <= 1e-5
    return solved


def test_a_params_file_with_the_urdf_as_a_yaml_block_serves_the_panda(start_node):
    process, client = start_node("pso_ik_panda", "--params-file", str(PANDA_YAML),
                                 "-p", "rng_seed:=1")
    assert solve_random_targets(client, PANDA, 8, seed=0) >= 7
    response = client.solve(matrix_to_pose(PANDA.fk(PANDA.mid)))
    assert list(response.solution.name) == [f"panda_joint{i}" for i in range(1, 8)]
    targets = circle_path(PANDA.fk(PANDA.mid), radius=0.03, points=12)
    status, trajectory = client.send_path(path_message(targets, "panda_link0"))
    assert status.published, status.message
    check_trajectory(PANDA, trajectory, targets)
    assert "robot from parameter robot_description: 7 joints panda_link0 -> panda_link8" \
        in process.log()


def test_robot_description_on_the_command_line_with_a_velocity_override(start_node):
    urdf = urdf_from_robot(SIA).replace(' velocity="', ' speed="')     # no <limit velocity>
    process, client = start_node("pso_ik_urdf_arg", "-p", f"robot_description:={urdf}",
                                 "-p", "base_link:=base_link", "-p", "tip_link:=tool0",
                                 "-p", "robot.max_velocity:=[1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]",
                                 "-p",
                                 "robot.max_acceleration:=[2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0]",
                                 "-p", "rng_seed:=2")
    assert solve_random_targets(client, SIA, 4, seed=1) >= 3
    targets = circle_path(SIA.fk(SIA.home), radius=0.03, points=10)
    status, trajectory = client.send_path(path_message(targets, "base_link"))
    q, times = check_trajectory(SIA, trajectory, targets)
    v = np.array([p.velocities for p in trajectory.points])
    a = np.array([p.accelerations for p in trajectory.points])
    _, _, vs, acc = sample_quintic(q, times, v, a, samples=64)
    assert np.abs(vs).max() <= 1.0 + 1e-6                 # timed with the 1 rad/s override
    assert np.abs(acc).max() <= 2.0 + 1e-6                # and the 2 rad/s^2 one


def test_the_urdf_can_come_from_the_robot_description_topic(ros_node, start_node):
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    publisher = ros_node.create_publisher(String, "/robot_description", qos)
    publisher.publish(String(data=PANDA_YAML.with_suffix(".urdf").read_text()))
    process, client = start_node("pso_ik_topic", "-p", "base_link:=panda_link0",
                                 "-p", "tip_link:=panda_link8", "-p", "rng_seed:=3")
    assert solve_random_targets(client, PANDA, 3, seed=2) >= 2
    assert "robot from topic /robot_description" in process.log()
    ros_node.destroy_publisher(publisher)


@pytest.mark.parametrize("args, words", [
    (["-p", "tip_link:=panda_rightfinger"], "mimic"),
    (["-p", "tip_link:=panda_link_99"], "'panda_link_99'"),
    (["-p", "base_link:=panda_link5", "-p", "tip_link:=panda_link2"], "is not below"),
    (["-p", "base_link:=''"], "parameter base_link is empty"),
    (["-p", "robot_description:=<robot name='x'><link name='a'/>", "-p", "base_link:=a",
      "-p", "tip_link:=b"], "not well-formed"),
], ids=["mimic-in-chain", "unknown-link", "reversed", "empty-base", "malformed"])
def test_a_bad_urdf_or_link_stops_start_up_naming_it(tmp_path, args, words):
    log = tmp_path / "node.log"
    process = NodeProcess(["--params-file", str(PANDA_YAML), *args], env=ros_environment(),
                          log_path=str(log))
    try:
        code = process.process.wait(60)
    finally:
        process.stop()
    text = log.read_text()
    assert code == 1 and "cannot start" in text and words in text, text


def test_pso_ik_urdf_prints_a_urdf_the_node_serves(start_node):
    from checks import SDA
    out = subprocess.run([sys.executable, "-m", "pso_ik_ros.urdf_cli", "sda20d"],
                         capture_output=True, text=True, check=True)
    assert out.stdout.startswith("<?xml") and "<joint" in out.stdout
    process, client = start_node("pso_ik_urdf_cli", "-p", f"robot_description:={out.stdout}",
                                 "-p", f"base_link:={SDA.base_frame}",
                                 "-p", f"tip_link:={SDA.tool_frame}", "-p", "rng_seed:=4")
    assert "robot from parameter robot_description: 8 joints" in process.log(), process.log()
    assert solve_random_targets(client, SDA, 4, seed=3) >= 3      # in SDA20D's joint names


def test_unparsable_command_line_arguments_stop_start_up_without_a_traceback(tmp_path):
    log = tmp_path / "node.log"
    process = NodeProcess(["-p", "robot_description:=<robot>a: b</robot>"],
                          env=ros_environment(), log_path=str(log))
    try:
        code = process.process.wait(60)
    finally:
        process.stop()
    text = log.read_text()
    assert code == 1 and "cannot start" in text and "Traceback" not in text, text


def _rod_stl(length, radius, segments=16):
    """A binary STL of a closed cylinder's side along z (length, radius in its own units), and
    its axis."""
    angle = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([radius * np.cos(angle), radius * np.sin(angle)], 1)
    bottom, top = (np.c_[ring, np.full(segments, z)] for z in (-length / 2, length / 2))
    triangles = []
    for i in range(segments):
        j = (i + 1) % segments
        triangles += [(bottom[i], bottom[j], top[i]), (top[i], bottom[j], top[j])]
    data = bytearray(80) + struct.pack("<I", len(triangles))
    for triangle in triangles:
        data += struct.pack("<3f", 0, 0, 0) + struct.pack("<9f", *np.ravel(triangle)) + b"\0\0"
    return bytes(data)


def _stl_points(data):
    """The vertices (3 T, 3) of a binary STL, read here with struct."""
    (count,) = struct.unpack_from("<I", data, 80)
    return np.array([struct.unpack_from("<9f", data, 84 + 50 * k + 12)
                     for k in range(count)]).reshape(-1, 3)


def test_a_package_mesh_found_through_the_ament_index_becomes_the_capsule_of_its_points(
        ros_node, start_node, tmp_path, monkeypatch):
    """The Panda whose base link's <collision> is a package:// STL in millimetres, of a package
    this test makes findable (an ament prefix of its own on AMENT_PREFIX_PATH): the node loads
    it, and ~/collision_markers shows a capsule that holds every point of the STL (as this
    test reads and places them) and is as thin as the rod they are. A mesh of a package the
    index does not know is named in a warning that says why."""
    prefix, package = tmp_path / "prefix", "pso_ik_test_meshes"
    index = prefix / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True)
    (index / package).write_text("")                   # what the ament index looks for
    (prefix / "share" / package / "meshes").mkdir(parents=True)
    data = _rod_stl(length=300.0, radius=30.0)         # millimetres
    (prefix / "share" / package / "meshes" / "rod.stl").write_bytes(data)
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.pathsep.join(
        p for p in (str(prefix), os.environ.get("AMENT_PREFIX_PATH", "")) if p))
    params = yaml.safe_load(PANDA_YAML.read_text())
    inner = params["/**"]["ros__parameters"]
    for link, collision in [
            ("panda_link0", f'<origin xyz="0.4 0 0.1" rpy="1.5707963267948966 0 0"/><geometry>'
                            f'<mesh filename="package://{package}/meshes/rod.stl" '
                            f'scale="0.001 0.001 0.001"/></geometry>'),
            ("panda_link3", '<geometry><mesh filename="package://pso_ik_unknown/link3.stl"/>'
                            '</geometry>')]:
        tag = f'<link name="{link}">'
        assert tag in inner["robot_description"]
        inner["robot_description"] = inner["robot_description"].replace(
            tag, f"{tag}<collision>{collision}</collision>")
    path = tmp_path / "panda_mesh.yaml"
    path.write_text(yaml.safe_dump(params))
    arrays = []
    ros_node.create_subscription(MarkerArray, "/pso_ik_mesh/collision_markers", arrays.append,
                                 QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    process, client = start_node("pso_ik_mesh", "--params-file", str(path), "-p", "rng_seed:=5")
    log = process.log()
    assert "collision model from the URDF's <collision> elements: 1 elements (1 on the base), " \
           "1 capsules" in log, log
    assert "mesh 'package://pso_ik_unknown/link3.stl' cannot be resolved; the link goes " \
           "without this geometry (the package lookup failed for 'pso_ik_unknown'" in log, log
    assert f"package://{package}" not in log, log
    assert wait_for(lambda: arrays, 30.0, client.spin), "no ~/collision_markers"
    robot = [m for m in arrays[-1].markers if m.ns.endswith("/robot") and m.action == Marker.ADD]
    assert [m.type for m in robot] == [Marker.CYLINDER, Marker.SPHERE, Marker.SPHERE]
    a, b = (np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
            for m in robot[1:])
    radius = 0.5 * robot[1].scale.x
    quarter_turn = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # roll pi/2
    points = 0.001 * _stl_points(data) @ quarter_turn.T + (0.4, 0.0, 0.1)
    ab = b - a
    t = np.clip((points - a) @ ab / (ab @ ab), 0.0, 1.0)
    assert np.all(np.linalg.norm(points - (a + t[:, None] * ab), axis=1) <= radius + 1e-6)
    assert radius == pytest.approx(0.030, rel=1e-3)                 # the rod's, not more
    assert np.linalg.norm(ab) <= 0.3 + 1e-9                         # no longer than the rod
    assert abs(abs(ab[1]) / np.linalg.norm(ab) - 1.0) < 1e-6        # along its axis, now y
