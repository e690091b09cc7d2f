"""Real rclpy over real DDS: the node runs in its own process, the tests talk to it from a client
node in this process. DDS stays on loopback, on a domain of this test run's own."""
import os
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))

import pytest  # noqa: E402
import rclpy  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402
from rclpy.parameter import Parameter, parameter_value_to_python  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from pso_ik_interfaces.msg import PathStatus  # noqa: E402
from pso_ik_interfaces.srv import SolveIK  # noqa: E402
from pso_ik_ros.core.loading import builtin_config_path  # noqa: E402
from pso_ik_ros.launching import (NodeProcess, answered_once, refused_solve_request,  # noqa: E402
                                  ros_environment, wait_for)


CLIENT_QUEUE_DEPTH = 100          # as the node's SERVICE_QUEUE_DEPTH


class IkClient:
    """Client side of one pso_ik node: service calls, Path publishing, collected outputs."""

    def __init__(self, node, namespace):
        self.node = node
        self.trajectories, self.statuses = [], []
        # The client's own queues (request writer, response reader) hold CLIENT_QUEUE_DEPTH:
        # at the default depth of 10, a burst of 64 outstanding requests lost a few.
        self.client = node.create_client(SolveIK, f"{namespace}/solve_ik",
                                         qos_profile=QoSProfile(depth=CLIENT_QUEUE_DEPTH))
        self.set_client = node.create_client(SetParameters, f"{namespace}/set_parameters")
        self.get_client = node.create_client(GetParameters, f"{namespace}/get_parameters")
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
                    self.spin)
                and wait_for(self.get_client.service_is_ready, timeout, self.spin)
                and (self.warm_up() or True))

    def warm_up(self, timeout=30.0):
        """Each service answers once, and a Path status arrives, before any test request
        (Fast DDS may drop the first responses: see launching.answered_once). The requests
        change nothing: a refused SolveIK, a GetParameters, an empty Path."""
        deadline = time.monotonic() + timeout
        for client, make in ((self.client, refused_solve_request),
                             (self.get_client, lambda: GetParameters.Request(names=["rng_seed"]))):
            assert answered_once(client, make, self.spin, timeout), \
                f"{client.srv_name} never answered"
        n_status = len(self.statuses)            # the same for topics: an empty Path is refused
        for _ in range(int(timeout / 2.0) + 1):  # bounded: one try per 2 s of the timeout
            self.publisher.publish(Path())
            if wait_for(lambda: len(self.statuses) > n_status, 2.0, self.spin):
                break
            assert time.monotonic() < deadline, "~/path_status never arrived"
        else:
            raise AssertionError("~/path_status never arrived")

    def solve(self, target, seed=(), timeout=60.0, mode="", max_solutions=0, tolerance=None):
        """One SolveIK call; ``tolerance`` a pso_ik_interfaces/PoseTolerance (None: the
        request's default, all zeros)."""
        request = SolveIK.Request(target=target, seed=list(seed), mode=mode,
                                  max_solutions=max_solutions)
        if tolerance is not None:
            request.tolerance = tolerance
        future = self.client.call_async(request)
        assert wait_for(future.done, timeout, self.spin), "no answer from ~/solve_ik"
        return future.result()

    def _call(self, client, request, timeout=30.0):
        assert wait_for(client.service_is_ready, timeout, self.spin), "parameter service down"
        future = client.call_async(request)
        assert wait_for(future.done, timeout, self.spin), f"no answer from {client.srv_name}"
        return future.result()

    def set_parameters(self, **values):
        """Set parameters through the node's real rcl_interfaces/srv/SetParameters service;
        one SetParametersResult per parameter. A value may be a Parameter (to force a type)."""
        parameters = [(v if isinstance(v, Parameter) else Parameter(name.replace("__", "."),
                                                                     value=v)).to_parameter_msg()
                      for name, v in values.items()]
        return self._call(self.set_client, SetParameters.Request(parameters=parameters)).results

    def get_parameters(self, *names):
        """Current values through rcl_interfaces/srv/GetParameters (None where not set)."""
        response = self._call(self.get_client, GetParameters.Request(names=list(names)))
        return [parameter_value_to_python(v) for v in response.values]

    def send_path(self, msg, timeout=120.0, stray=0.2):
        """Publish a Path; return (status, trajectory or None) for it. A status that says
        published is followed by waiting (up to 30 s) for its trajectory: a published
        status with no trajectory fails here. An unpublished one gets `stray` [s] of spinning
        so that a trajectory published against the status still shows up."""
        n_status, n_traj = len(self.statuses), len(self.trajectories)
        self.publisher.publish(msg)
        assert wait_for(lambda: len(self.statuses) > n_status, timeout, self.spin), \
            "no PathStatus for the Path"
        status = self.statuses[n_status]
        if status.published:
            assert wait_for(lambda: len(self.trajectories) > n_traj, 30.0, self.spin), \
                f"the status says published, no trajectory arrived: {status.message}"
        else:
            wait_for(lambda: len(self.trajectories) > n_traj, stray, self.spin)
        trajectory = self.trajectories[n_traj] if len(self.trajectories) > n_traj else None
        return status, trajectory


@pytest.fixture(scope="session")
def ros_node():
    rclpy.init()
    node = rclpy.create_node("pso_ik_test_client")
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


@pytest.fixture(scope="session")
def start_node(ros_node, tmp_path_factory):
    """A function start(name, *ros_args) -> (NodeProcess, IkClient) for a node named `name`."""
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
