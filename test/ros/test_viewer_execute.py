"""pso_ik_viewer's "plan a square here" and "execute" against the loop closed: a pso_ik node and
the mock controller (pso_ik_ros.mock_controller, as the launch's controller:=mock) in namespace
/viewer_cell, each in its own process, the viewer in this process (its executor in a thread).
The buttons lead to ~/plan_path (execute false, then true) and the arm, as the controller's
joint_states say, goes round the square; judged by our FK of those joint_states."""
import socket

import numpy as np
import pytest

pytest.importorskip("viser")
pytest.importorskip("yourdfpy")

from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from checks import spun  # noqa: E402
from conftest import IkClient  # noqa: E402
from pso_ik_ros.core import load_robot, square_path  # noqa: E402
from pso_ik_ros.launching import ChildProcess, NodeProcess, ros_environment, wait_for  # noqa: E402
from pso_ik_ros.viewer import ViewerNode  # noqa: E402
from pso_ik_ros.viewer_requests import SQUARE_SIDE  # noqa: E402

NAMESPACE = "/viewer_cell"
POSITION_TOL = 1e-6               # the solver's [m]
ARRIVAL_TOL = 1e-4                # [rad] the controller's last state at the trajectory's end


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cell(ros_node, tmp_path_factory):
    logs = tmp_path_factory.mktemp("viewer_cell")
    controller = ChildProcess("pso_ik_ros.mock_controller", ["--ros-args", "-r",
                                                             f"__ns:={NAMESPACE}"],
                              env=ros_environment(), log_path=str(logs / "controller.log"))
    process = NodeProcess(["-r", f"__ns:={NAMESPACE}", "-p", "rng_seed:=17"],
                          env=ros_environment(), log_path=str(logs / "node.log"))
    client = IkClient(ros_node, f"{NAMESPACE}/pso_ik")
    assert client.ready(), f"node did not come up:\n{process.log()}"
    received = []
    subscription = ros_node.create_subscription(
        JointState, f"{NAMESPACE}/joint_states",
        lambda m: received.append(np.array(m.position)), QoSProfile(depth=100))
    assert wait_for(lambda: len(received) > 10, 30.0, client.spin), controller.log()
    node = ViewerNode(namespace=NAMESPACE, parameter_overrides=[
        Parameter("port", value=_free_port()), Parameter("robot_config", value="sia20d")])
    with spun(node):
        yield node, client, received
    ros_node.destroy_subscription(subscription)
    process.stop()
    controller.stop()


def at_rest(client, received, count=10) -> np.ndarray:
    """The arm's state once the controller's last ``count`` joint_states are equal (bounded)."""
    start = len(received)
    assert wait_for(lambda: len(received) >= start + count and all(
        np.array_equal(r, received[-1]) for r in received[-count:]), 30.0, client.spin), \
        "the arm never came to rest"
    return received[-1].copy()


def test_plan_a_square_then_execute_moves_the_arm_round_it(cell):
    node, client, received = cell
    robot = load_robot("sia20d")
    start = at_rest(client, received)
    assert wait_for(lambda: not node.execute.disabled, 30.0, client.spin), \
        "execute stayed disabled with the controller there"
    corner = robot.fk(start)
    square = square_path(corner, side=SQUARE_SIDE)

    node.act("square", corner)                     # planned only: the arm stays
    assert wait_for(lambda: node.last_plan is not None, 120.0, client.spin), node.status_text
    planned = node.last_plan
    assert planned.status.published and not planned.status.executed, planned.status.message
    assert np.array_equal(at_rest(client, received), start)

    first = len(received)
    node.act("execute")
    assert wait_for(lambda: node.last_plan is not planned, 300.0, client.spin), node.status_text
    status = node.last_plan.status
    assert status.executed and status.execution_error_code == 0, status.execution_message
    end = np.array(node.last_plan.trajectory.points[-1].positions)
    assert wait_for(lambda: np.max(np.abs(received[-1] - end)) <= ARRIVAL_TOL, 60.0,
                    client.spin), received[-1] - end
    # our FK: the arm went round the square (its far corner) and stopped at its last pose
    tool = np.array([robot.fk(q)[:3, 3] for q in received[first:]])
    far = square[len(square) // 2][:3, 3]          # the corner opposite the start
    assert np.min(np.linalg.norm(tool - far, axis=1)) < 0.01, "the arm missed the far corner"
    np.testing.assert_allclose(robot.fk(end)[:3, 3], square[-1][:3, 3], rtol=0,
                               atol=POSITION_TOL)
    # and the viewer drew it moving: its robot is at the controller's last state
    assert wait_for(lambda: node.robot.q is not None
                    and np.max(np.abs(node.robot.q - received[-1])) <= node.min_motion, 30.0,
                    client.spin)
