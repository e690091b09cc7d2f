"""Real rclpy over real DDS: the node runs in its own process, the tests talk to it from a client
node in this process. DDS stays on loopback, on a domain of this test run's own."""
import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))

import pytest  # noqa: E402
import rclpy  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from pso_ik_interfaces.msg import PathStatus  # noqa: E402
from pso_ik_interfaces.srv import SolveIK  # noqa: E402
from pso_ik_ros.core.robot import builtin_config_path  # noqa: E402
from pso_ik_ros.launching import NodeProcess, ros_environment, wait_for  # noqa: E402


class IkClient:
    """Client side of one pso_ik node: service calls, Path publishing, collected outputs."""

    def __init__(self, node, namespace):
        self.node = node
        self.trajectories, self.statuses = [], []
        self.client = node.create_client(SolveIK, f"{namespace}/solve_ik")
        self.publisher = node.create_publisher(Path, f"{namespace}/path", 10)
        node.create_subscription(JointTrajectory, f"{namespace}/joint_trajectory",
                                 self.trajectories.append, 10)
        node.create_subscription(PathStatus, f"{namespace}/path_status", self.statuses.append, 10)

    def spin(self):
        rclpy.spin_once(self.node, timeout_sec=0.02)

    def ready(self, timeout=30.0):
        return (wait_for(self.client.service_is_ready, timeout, self.spin)
                and wait_for(lambda: self.publisher.get_subscription_count() > 0, timeout,
                             self.spin)
                and wait_for(lambda: self.node.count_publishers(
                    self.publisher.topic_name.replace("/path", "/path_status")) > 0, timeout,
                    self.spin))

    def solve(self, target, seed=(), timeout=60.0):
        future = self.client.call_async(SolveIK.Request(target=target, seed=list(seed)))
        assert wait_for(future.done, timeout, self.spin), "no answer from ~/solve_ik"
        return future.result()

    def send_path(self, msg, timeout=120.0):
        """Publish a Path; return (status, trajectory or None) for it."""
        n_status, n_traj = len(self.statuses), len(self.trajectories)
        self.publisher.publish(msg)
        assert wait_for(lambda: len(self.statuses) > n_status, timeout, self.spin), \
            "no PathStatus for the Path"
        wait_for(lambda: len(self.trajectories) > n_traj, 0.5, self.spin)
        trajectory = self.trajectories[n_traj] if len(self.trajectories) > n_traj else None
        return self.statuses[n_status], trajectory


@pytest.fixture(scope="session")
def ros_node():
    rclpy.init()
    node = rclpy.create_node("pso_ik_test_client")
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


@pytest.fixture(scope="session")
def start_node(ros_node, tmp_path_factory):
    """start_node(name, *ros_args) -> (NodeProcess, IkClient) for a node named `name`."""
    started = []

    def start(name, *ros_args, wait=True):
        log = tmp_path_factory.mktemp("logs") / f"{name}.log"
        process = NodeProcess(["-r", f"__node:={name}", *ros_args], env=ros_environment(),
                              log_path=str(log))
        started.append(process)
        client = IkClient(ros_node, f"/{name}")
        if wait:
            assert client.ready(), f"node {name} did not come up:\n{process.log()}"
        return process, client

    yield start
    for process in started:
        process.stop()


@pytest.fixture(scope="session")
def sia(start_node):
    """The node as run with no arguments: SIA20D, default preset."""
    return start_node("pso_ik_sia", "-p", "rng_seed:=7")


@pytest.fixture(scope="session")
def sda(start_node):
    """The 8-DOF node from config/sda20d.yaml, publishing the solved prefix of failed Paths."""
    return start_node("pso_ik_sda", "--params-file", str(builtin_config_path("sda20d")),
                      "-p", "allow_partial_path:=true", "-p", "rng_seed:=3")
