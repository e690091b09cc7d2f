"""The node built from a URDF: robot_description from a params file, from -p, from the
/robot_description topic; answers in the URDF's joint names, checked by FK; bad URDFs refused."""
import subprocess
import sys

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import String

from pso_ik_ros.conversions import matrix_to_pose, path_message
from pso_ik_ros.core import circle_path, load_robot, urdf_from_robot
from pso_ik_ros.core.loading import builtin_config_path
from pso_ik_ros.core.timing import sample_quintic
from pso_ik_ros.launching import NodeProcess, ros_environment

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
