"""`ros2 launch pso_ik_ros pso_ik.launch.py` and `ros2 run pso_ik_ros pso_ik_node`, as a user types
them: the real ros2cli, launch and launch_ros of ROS 2 Jazzy (vendored in vendor/, installed by
scripts/setup_ros.sh), the package found through the venv's ament index (the venv is a ROS prefix
of pso_ik_ros, as after a colcon build). Each started node answers a real solve of the robot's
home pose over DDS, and stops on SIGINT.

robot_state_publisher and rviz2 are C++ packages that are not on PyPI and cannot be installed
here: the launch file's state_publisher:=true and rviz:=true branches are not run. What those
nodes would be given (the URDF, the rewritten RViz config) is checked without them below.

No command here starts the ros2 daemon (launch, run and pkg do not use it). DDS stays on
loopback, on this test run's domain (conftest.py sets ROS_AUTOMATIC_DISCOVERY_RANGE and
ROS_DOMAIN_ID).
"""
import importlib.util
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from launch import LaunchContext

from pso_ik_interfaces.srv import SolveIK
from pso_ik_ros.conversions import matrix_to_pose
from pso_ik_ros.core import flat_parameters, load_robot, urdf_from_robot
from pso_ik_ros.launching import answered_once, refused_solve_request, ros_environment, wait_for

PREFIX = Path(sys.prefix)                 # the venv: the ROS prefix setup_ros.sh makes
ROS2 = PREFIX / "bin" / "ros2"
SHARE = PREFIX / "share" / "pso_ik_ros"
LAUNCH_FILE = SHARE / "launch" / "pso_ik.launch.py"
START_TIMEOUT = 120.0                     # a cold numba cache compiles the kernels for ~60 s


def cli_environment():
    env = ros_environment(int(os.environ["ROS_DOMAIN_ID"]))
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(
        p for p in (str(PREFIX), env.get("AMENT_PREFIX_PATH", "")) if p)
    return env


class Cli:
    """A ``ros2 ...`` command in its own process group, its output in a log file."""

    def __init__(self, args, log_path):
        assert ROS2.exists(), f"{ROS2} missing: run scripts/setup_ros.sh"
        self.log_path = log_path
        self._log = open(log_path, "w")
        self.process = subprocess.Popen([str(ROS2), *args], env=cli_environment(),
                                        stdout=self._log, stderr=subprocess.STDOUT,
                                        start_new_session=True)

    def log(self):
        return Path(self.log_path).read_text()

    def interrupt(self, group=False, timeout=20.0):
        """SIGINT to the command (group: to its whole process group, as Ctrl-C in a terminal);
        its exit status, or None if it did not exit within ``timeout`` [s]."""
        if self.process.poll() is None:
            if group:
                os.killpg(self.process.pid, signal.SIGINT)
            else:
                self.process.send_signal(signal.SIGINT)
        try:
            return self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def kill(self):
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()
        self._log.close()


def solve_home_pose(ros_node, service, robot, cli):
    """Wait for ``service`` (failing with the command's log if the command exits or it never
    comes up), then solve the robot's home pose through it; the response."""
    import rclpy

    client = ros_node.create_client(SolveIK, service)

    def spin():
        rclpy.spin_once(ros_node, timeout_sec=0.02)

    try:
        up = wait_for(lambda: client.service_is_ready() or cli.process.poll() is not None,
                      START_TIMEOUT, spin)
        assert up and cli.process.poll() is None, \
            f"{service} did not come up (exit status {cli.process.poll()}):\n{cli.log()}"
        assert answered_once(client, refused_solve_request, spin, timeout=30.0), \
            f"{service} never answered:\n{cli.log()}"
        target = robot.fk(robot.home)
        future = client.call_async(SolveIK.Request(target=matrix_to_pose(target)))
        assert wait_for(future.done, 60.0, spin), f"no answer from {service}:\n{cli.log()}"
        response = future.result()
    finally:
        ros_node.destroy_client(client)
    assert response.success, response.message
    assert list(response.solution.name) == list(robot.joint_names)
    q = np.asarray(response.solution.position)
    reached = robot.fk(q)
    assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-5
    np.testing.assert_allclose(reached[:3, :3], target[:3, :3], atol=1e-4)
    return response


def test_venv_is_a_ros_prefix_of_the_package(tmp_path):
    """`ros2 pkg` finds pso_ik_ros in the venv, with its executables, as after colcon build."""
    env = cli_environment()
    prefix = subprocess.run([str(ROS2), "pkg", "prefix", "pso_ik_ros"], env=env,
                            capture_output=True, text=True, timeout=60)
    assert prefix.returncode == 0, prefix.stderr
    assert Path(prefix.stdout.strip()).resolve() == PREFIX.resolve()
    executables = subprocess.run([str(ROS2), "pkg", "executables", "pso_ik_ros"], env=env,
                                 capture_output=True, text=True, timeout=60)
    assert executables.returncode == 0, executables.stderr
    listed = set(executables.stdout.split())
    assert {"pso_ik_node", "pso-ik-urdf"} <= listed, executables.stdout
    for name in ("package.xml", "config/sda20d.yaml", "config/panda.yaml", "rviz/pso_ik.rviz"):
        assert (SHARE / name).is_file(), name
    assert LAUNCH_FILE.is_file()


def test_ros2_launch_starts_the_node_in_its_namespace(ros_node, tmp_path):
    launch = Cli(["launch", "pso_ik_ros", "pso_ik.launch.py", "robot:=sda20d",
                  "namespace:=right", "state_publisher:=false", "rviz:=false"],
                 tmp_path / "launch.log")
    try:
        response = solve_home_pose(ros_node, "/right/pso_ik/solve_ik", load_robot("sda20d"),
                                   launch)
        assert len(response.solution.position) == 8
        status = launch.interrupt()
        assert status is not None, f"ros2 launch did not exit on SIGINT:\n{launch.log()}"
        log = launch.log()
        assert "shutting down (SIGINT)" in log, log
        assert "process has finished cleanly" in log, log
    finally:
        launch.kill()


def test_ros2_launch_with_its_defaults_closes_the_loop(ros_node, tmp_path):
    """`ros2 launch pso_ik_ros pso_ik.launch.py`, nothing else: the node and the mock
    controller come up, robot_state_publisher is said to be missing, the node is seeded by the
    mock's joint_states, and a Path executed through the action moves them."""
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from pso_ik_interfaces.action import PlanCartesianPath
    from pso_ik_ros.conversions import path_message
    from pso_ik_ros.core import line_path

    robot = load_robot("sia20d")
    launch = Cli(["launch", "pso_ik_ros", "pso_ik.launch.py"], tmp_path / "launch.log")
    states = []
    subscription = ros_node.create_subscription(
        JointState, "/joint_states", lambda m: states.append(np.array(m.position)),
        qos_profile_sensor_data)
    action = ActionClient(ros_node, PlanCartesianPath, "/pso_ik/plan_cartesian_path")

    def spin():
        rclpy.spin_once(ros_node, timeout_sec=0.02)

    try:
        response = solve_home_pose(ros_node, "/pso_ik/solve_ik", robot, launch)
        # the node's subscription may match the mock's publisher after its service answers
        # (DDS discovery): once joint_states reach the test, a few more solves, bounded, until
        # one is seeded by them (the fresh clone's CI answered the first from mid-range)
        assert wait_for(lambda: states, 30.0, spin), "no joint_states reached the test"
        for _ in range(20):
            if response.seed_source == "joint_states":
                break
            wait_for(lambda: False, 0.25, spin)
            response = solve_home_pose(ros_node, "/pso_ik/solve_ik", robot, launch)
        assert response.seed_source == "joint_states", launch.log()
        assert "robot_state_publisher is not installed" in launch.log()
        assert wait_for(action.server_is_ready, 30.0, spin)
        assert wait_for(lambda: states, 30.0, spin), "no joint_states reached the test"
        start = states[-1].copy()
        targets = line_path(robot.fk(start), (0.0, 1.0, 0.0), length=0.05, points=10)
        goal = action.send_goal_async(PlanCartesianPath.Goal(
            path=path_message(targets, "base_link"), execute=True))
        assert wait_for(goal.done, 30.0, spin) and goal.result().accepted
        result = goal.result().get_result_async()
        assert wait_for(result.done, 60.0, spin), launch.log()
        status = result.result().result.status
        assert status.executed and status.execution_error_code == 0, status.execution_message
        last = np.array(result.result().result.trajectory.points[-1].positions)
        assert wait_for(lambda: np.max(np.abs(states[-1] - last)) <= 1e-4, 30.0, spin), \
            states[-1] - last
        assert np.max(np.abs(states[-1] - start)) > 1e-2                 # it moved
        assert launch.interrupt() is not None, launch.log()
    finally:
        action.destroy()
        ros_node.destroy_subscription(subscription)
        launch.kill()


def test_ros2_run_starts_the_node(ros_node, tmp_path):
    run = Cli(["run", "pso_ik_ros", "pso_ik_node", "--ros-args", "-r", "__ns:=/runtest"],
              tmp_path / "run.log")
    try:
        solve_home_pose(ros_node, "/runtest/pso_ik/solve_ik", load_robot("sia20d"), run)
        status = run.interrupt(group=True)      # Ctrl-C: ros2 run waits for its child
        assert status == 0, f"ros2 run exit status {status}:\n{run.log()}"
        assert "shutting down (SIGINT)" in run.log()
    finally:
        run.kill()


def _launch_module():
    spec = importlib.util.spec_from_file_location("pso_ik_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("robot", ["sda20d", "panda"])
def test_launch_file_gives_state_publisher_and_rviz_the_robot(robot, monkeypatch, tmp_path):
    """The actions the launch file makes with state_publisher:=true rviz:=true (not run: no
    robot_state_publisher or rviz2 here): the node gets the params file, robot_state_publisher
    the URDF (pso-ik-urdf's output for a DH robot, the file's own for a URDF robot), rviz2 a
    config with the namespaced topics and the robot's base frame."""
    monkeypatch.setenv("AMENT_PREFIX_PATH", cli_environment()["AMENT_PREFIX_PATH"])
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))   # the rewritten RViz configs
    module = _launch_module()
    context = LaunchContext()
    params_file = str(SHARE / "config" / f"{robot}.yaml")
    context.launch_configurations.update(
        robot=robot if robot in module.BUILTIN_ROBOTS else params_file, namespace="left",
        state_publisher="true", rviz="true", controller="mock",
        controller_action="joint_trajectory_controller/follow_joint_trajectory",
        joint_states="joint_states", execute="false")
    # as where both are installed
    monkeypatch.setattr(module, "_installed", lambda package: True)
    actions = module._launch_setup(context)
    nodes = [a for a in actions if hasattr(a, "node_package")]
    assert [(n.node_package, n.node_executable) for n in nodes] == [
        ("pso_ik_ros", "pso_ik_node"), ("pso_ik_ros", "mock_joint_trajectory_controller"),
        ("robot_state_publisher", "robot_state_publisher"), ("rviz2", "rviz2")]
    # where they are not (here), one log line each and no node
    monkeypatch.setattr(module, "_installed", lambda package: False)
    actions = module._launch_setup(context)
    nodes = [a for a in actions if hasattr(a, "node_package")]
    assert [n.node_executable for n in nodes] == ["pso_ik_node",
                                                  "mock_joint_trajectory_controller"]
    said = " ".join(s.perform(context) for a in actions if hasattr(a, "msg") for s in a.msg)
    assert "robot_state_publisher is not installed" in said and "rviz2 is not installed" in said

    urdf, base_frame = module._robot_description(params_file)
    model = load_robot(params_file)
    assert base_frame == model.base_frame
    if robot == "panda":
        assert base_frame == "panda_link0"
        assert urdf == flat_parameters(params_file)["robot_description"]
    else:
        assert base_frame == "base_link"
        printed = subprocess.run([str(PREFIX / "lib" / "pso_ik_ros" / "pso-ik-urdf"), robot],
                                 capture_output=True, text=True, timeout=120, check=True)
        assert urdf == printed.stdout == urdf_from_robot(model)

    rviz = Path(module._rviz_config(str(SHARE), "left", base_frame)).read_text()
    assert "Value: /left/robot_description" in rviz
    assert "Value: /left/pso_ik/path_markers" in rviz
    assert f"Fixed Frame: {base_frame}" in rviz
    assert module._rviz_config(str(SHARE), "", "base_link") == str(SHARE / "rviz" / "pso_ik.rviz")
