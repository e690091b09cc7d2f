"""The echo server: a minimal rclpy node that answers every SolveIK at once with a response of the
node's shape (the floor that rclpy and DDS on loopback set), and how the bench starts it as a
child (``python -m pso_ik_ros.bench.latency echo-server ...``)."""
from __future__ import annotations

import argparse
import os
import time
from typing import Sequence

from ..common import ROBOTS

ECHO_MESSAGE = "solved: echo of the request seed"    # about the length of the node's message


def echo_response(request, joint_names: Sequence[str], stamp=None):
    """The echo server's answer: success, ``joint_names`` with positions = the request's seed
    [rad], zero errors and times; a SolveIK.Response of the node's shape and size."""
    from pso_ik_interfaces.srv import SolveIK
    response = SolveIK.Response(success=True, message=ECHO_MESSAGE)
    if stamp is not None:
        response.solution.header.stamp = stamp
    response.solution.name = list(joint_names)
    response.solution.position = request.seed
    return response


def run_echo_server(argv: Sequence[str]) -> int:
    """``echo-server --service NAME --robot ROBOT [--executor single|multi]``: serve SolveIK
    at NAME with :func:`echo_response` until SIGINT or until its parent is gone (checked once
    a second, so that a bench that crashed leaves no server behind); exit status 0."""
    parser = argparse.ArgumentParser(prog="pso-ik-latency echo-server")
    parser.add_argument("--service", required=True, help="full service name, /ns/solve_ik")
    parser.add_argument("--robot", default=ROBOTS[0], help="joint names of this robot")
    parser.add_argument("--executor", choices=("single", "multi"), default="single")
    parser.add_argument("--node-name", default="pso_ik_echo")
    parser.add_argument("--delay", type=float, default=0.0,
                        help="sleep this long [s] before answering: the floor of a callback "
                             "that takes that long")
    args = parser.parse_args(argv)

    import rclpy
    from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor,
                                 SingleThreadedExecutor)
    from rclpy.qos import QoSProfile

    from pso_ik_interfaces.srv import SolveIK

    from ...core import load_robot
    names = load_robot(args.robot).joint_names
    rclpy.init(args=["--ros-args"])
    node = rclpy.create_node(args.node_name)

    def on_request(request, _response):
        if args.delay > 0:
            time.sleep(args.delay)
        return echo_response(request, names, node.get_clock().now().to_msg())

    node.create_service(SolveIK, args.service, on_request,
                        qos_profile=QoSProfile(depth=100))    # the node's service queue depth
    executor = SingleThreadedExecutor() if args.executor == "single" else \
        MultiThreadedExecutor()
    parent = os.getppid()
    node.create_timer(1.0, lambda: os.getppid() != parent and rclpy.try_shutdown())
    executor.add_node(node)
    node.get_logger().info(f"echo server at {args.service}, {len(names)} joints, "
                           f"{type(executor).__name__}")
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown(timeout_sec=0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def echo_process(service: str, robot: str, executor: str, env: dict, log_path: str,
                 delay: float = 0.0):
    """``python -m pso_ik_ros.bench.latency echo-server ...`` as a child (stop() ends it by
    SIGINT)."""
    from ...launching import ChildProcess
    return ChildProcess("pso_ik_ros.bench.latency",
                        ["echo-server", "--service", service, "--robot", robot, "--executor",
                         executor, "--delay", repr(delay), "--node-name",
                         service.strip("/").split("/")[0]], env, log_path)
