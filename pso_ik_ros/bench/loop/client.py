"""The bench's side of DDS: one client node in an rclpy context of its own, spun in a thread,
that stamps what it receives with ``time.perf_counter`` in its callbacks; the ROS domain it
takes; the children's environment."""
from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ...launching import wait_for
from ..common import progress
from .settings import CONTROLLER_ACTION, DOMAIN_PROBE, NODE_PREFIX, POLL


def wait_until(predicate: Callable[[], bool], timeout: float) -> bool:
    """Poll ``predicate`` every POLL s (the client spins in its own thread) for ``timeout``."""
    return wait_for(predicate, timeout, period=POLL)


@dataclass(frozen=True)
class GoalSeen:
    """A controller goal's first status (ACCEPTED or EXECUTING) as received here."""

    received: float        # time.perf_counter() in the callback [s]
    stamp: float           # goal_info.stamp: the controller's clock at acceptance [s, epoch]


class LoopClient:
    """The bench's node, in an rclpy context of its own on ``domain``, spun in a thread; every
    callback appends what it got with its ``time.perf_counter()`` reception time."""

    def __init__(self, domain: int):
        import rclpy
        from action_msgs.msg import GoalStatusArray
        from nav_msgs.msg import Path as PathMsg
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, qos_profile_action_status_default
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory

        from pso_ik_interfaces.msg import PathStatus
        from pso_ik_interfaces.srv import SolveIK

        self.domain = domain
        self.context = rclpy.Context()
        rclpy.init(args=["--ros-args"], context=self.context, domain_id=domain)
        self.node = rclpy.create_node("pso_ik_loop_bench", context=self.context)
        node = self.node
        self.solve = node.create_client(SolveIK, f"{NODE_PREFIX}/solve_ik")
        self.path = node.create_publisher(PathMsg, f"{NODE_PREFIX}/path", 10)
        self.statuses: list = []           # (received, PathStatus)
        self.trajectories: list = []       # (received, JointTrajectory)
        self.joint_states: list = []       # (received, names, positions (n,))
        self.goals: list[GoalSeen] = []
        self._known_goals: set = set()
        self.status_sub = node.create_subscription(
            PathStatus, f"{NODE_PREFIX}/path_status",
            lambda m: self.statuses.append((time.perf_counter(), m)), 10)
        self.trajectory_sub = node.create_subscription(
            JointTrajectory, f"{NODE_PREFIX}/joint_trajectory",
            lambda m: self.trajectories.append((time.perf_counter(), m)), 10)
        self.state_sub = node.create_subscription(
            JointState, "/joint_states", self._on_joint_state, QoSProfile(depth=200))
        self.goal_sub = node.create_subscription(
            GoalStatusArray, f"{CONTROLLER_ACTION}/_action/status", self._on_goal_status,
            qos_profile_action_status_default)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="loop-bench-spin", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def _on_joint_state(self, msg) -> None:
        self.joint_states.append((time.perf_counter(), list(msg.name),
                                  np.array(msg.position, dtype=float)))

    def _on_goal_status(self, msg) -> None:
        from action_msgs.msg import GoalStatus
        received = time.perf_counter()
        for status in msg.status_list:
            key = bytes(status.goal_info.goal_id.uuid)
            if key in self._known_goals:
                continue
            self._known_goals.add(key)
            if status.status in (GoalStatus.STATUS_ACCEPTED, GoalStatus.STATUS_EXECUTING):
                stamp = status.goal_info.stamp
                self.goals.append(GoalSeen(received, stamp.sec + stamp.nanosec * 1e-9))

    def other_nodes(self) -> list[str]:
        """Nodes on this domain besides this one."""
        return sorted(f"{ns.rstrip('/')}/{name}" for name, ns in
                      self.node.get_node_names_and_namespaces() if name != self.node.get_name())

    def call(self, request, timeout: float):
        """The SolveIK response, or None when none came within ``timeout`` [s] (the pending
        request is dropped)."""
        future = self.solve.call_async(request)
        if not wait_until(future.done, timeout):
            self.solve.remove_pending_request(future)
            return None
        return future.result()

    def wait_gone(self, timeout: float = 15.0) -> bool:
        """Wait until the graph no longer shows a node's interfaces (a stopped node's service
        would otherwise read as ready at the next start)."""
        return wait_until(lambda: not self.solve.service_is_ready()
                          and self.path.get_subscription_count() == 0
                          and self.status_sub.get_publisher_count() == 0, timeout)

    def answered(self, timeout: float = 30.0) -> bool:
        """A refused SolveIK answered (the first responses may be dropped: see
        launching.answered_once), tries of 2 s."""
        from ...launching import refused_solve_request
        deadline = time.perf_counter() + timeout
        while time.perf_counter() < deadline:
            if self.call(refused_solve_request(), 2.0) is not None:
                return True
        return False

    def forget(self) -> None:
        """Drop what was received (between processes of different parts)."""
        self.statuses.clear()
        self.trajectories.clear()
        self.joint_states.clear()
        self.goals.clear()

    def close(self) -> None:
        import rclpy
        self._stop.set()
        self._thread.join(2.0)
        self.executor.shutdown(timeout_sec=0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def open_client(domain: int | None, notes: list) -> LoopClient:
    """The client on ``domain``; with None, on the first of a few ids derived from the pid on
    which no other node shows up within DOMAIN_PROBE s (the machine is shared)."""
    candidates = [domain] if domain is not None else \
        [1 + (os.getpid() + 37 * i) % 100 for i in range(6)]
    for i, candidate in enumerate(candidates):
        client = LoopClient(candidate)
        time.sleep(DOMAIN_PROBE)
        others = client.other_nodes()
        if not others or domain is not None or i == len(candidates) - 1:
            if others:
                notes.append(f"other nodes were on ROS_DOMAIN_ID {candidate} at the start: "
                             f"{', '.join(others)}")
            return client
        progress(f"ROS_DOMAIN_ID {candidate} has other nodes ({', '.join(others)}); next")
        client.close()
    raise AssertionError("unreachable")


def child_environment(domain: int, cache: str | None) -> dict:
    """The children's environment: loopback, ``domain``; NUMBA_CACHE_DIR ``cache`` (None: the
    shared cache beside the kernels)."""
    from ...launching import ros_environment
    env = ros_environment(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("NUMBA_CACHE_DIR", None)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = cache
    return env


def home_request(robot):
    """A SolveIK request of the home pose, with no seed."""
    from pso_ik_interfaces.srv import SolveIK

    from ...conversions import matrix_to_pose
    return SolveIK.Request(target=matrix_to_pose(robot.fk(robot.home)))
