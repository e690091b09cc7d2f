"""Round trip of the node's SolveIK against an rclpy echo floor, measured side by side in one run.

    pso-ik-latency [--robot sia20d|sda20d|all] [--targets 200] [--hard 20] [--seed 0]
                   [--timeout 0.1] [--echo-executor single|multi] [--path-poses 2000]
                   [--domain-id N] [--output FILE.md]

For each robot two child processes serve ``pso_ik_interfaces/srv/SolveIK``: the real node
(:class:`~pso_ik_ros.launching.NodeProcess`) and an echo server (``pso-ik-latency echo-server``,
:func:`run_echo_server`), a minimal rclpy node that answers every request at once with a
response of the node's shape (success, the robot's joint names, positions = the request's seed).
The echo round trip is the floor that rclpy and DDS on loopback set; the node's round trip above
it is what the node adds (its solve, its logging, its executor).

One client in this process calls one request at a time (``call_async``, then spin until done;
``time.perf_counter`` around both), alternating echo and node on every target so that machine
noise hits both alike. Targets: ``random_targets(robot, N, default_rng(seed))``, each request
with the robot's mid-range seed (cold IK, as a new user calls it). The core solver is timed
in-process on the same targets, with the node's tolerances and timeout (passed to the node
explicitly too). Targets beyond reach and hard ones (:func:`beyond_reach_targets`,
:func:`hard_targets`) show how far a failing solve's round trip overruns the ``timeout``
parameter (requirement: by at most 5 ms), beside a third child, an echo server that sleeps
``timeout`` before it answers: the floor of any callback that takes that long. Last, requests are
timed one at a time while the
node solves a ``--path-poses`` Path (its own thread: requirement p99 <= 20 ms).

Exit status: 0; 1 when a child died or a response was lost (no answer within 10 s); 2 when a
child did not come up. DDS stays on this machine: every process gets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and ``ROS_DOMAIN_ID`` (``--domain-id``, default:
the environment's, else 78).
"""
from __future__ import annotations

import argparse
import math
import os
import shlex
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .common import (ORIENTATION_TOLERANCE, POSITION_TOLERANCE, ROBOTS, domain_id, load_average,
                     machine_line, percentiles_ms, tail)

DEFAULT_DOMAIN_ID = 78
CALL_TIMEOUT = 10.0             # s: a request unanswered this long is lost
SPIN_WAIT = 0.05                # s: longest wait of one spin_once (a response ends it at once)
READY_TIMEOUT = 60.0            # s: a child's service must answer within this after start
TIMEOUT = 0.1                   # s   (the node's default solve budget)
TIMEOUT_SLACK = 0.005           # s: a failing solve's round trip may exceed the timeout by this
BEYOND_DISTANCE = 3.0           # m from the base origin, at least 1.5 max_reach
EDGE_SAMPLES = 20_000           # random configurations from which the hard targets are drawn
EDGE_FRACTION = 0.02            # the farthest fraction of them from the shoulder
WARMUP = 3                      # uncounted real solves per service and the core before timing
ECHO_MESSAGE = "solved: echo of the request seed"    # about the length of the node's message


# =============================================================================== echo server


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

    from ..core import load_robot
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
    from ..launching import ChildProcess
    return ChildProcess("pso_ik_ros.bench.latency",
                        ["echo-server", "--service", service, "--robot", robot, "--executor",
                         executor, "--delay", repr(delay), "--node-name",
                         service.strip("/").split("/")[0]], env, log_path)


# =============================================================================== targets


def _rotation(z_axis: np.ndarray, rng) -> np.ndarray:
    """(3, 3) rotation whose z column is the unit ``z_axis``, with a random roll about it."""
    z = z_axis / np.linalg.norm(z_axis)
    x = np.cross(z, rng.normal(size=3))
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _random_direction(rng) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def beyond_reach_targets(robot, count: int, rng, distance: float = BEYOND_DISTANCE) -> np.ndarray:
    """(count, 4, 4) poses ``max(distance, 1.5 max_reach)`` [m] from the base origin in random
    directions, random orientations: no joints reach them."""
    radius = max(distance, 1.5 * robot.max_reach)
    targets = np.tile(np.eye(4), (count, 1, 1))
    for target in targets:
        target[:3, :3] = _rotation(_random_direction(rng), rng)
        target[:3, 3] = radius * _random_direction(rng)
    return targets


def shoulder(robot) -> np.ndarray:
    """(3,) origin of the first joint's frame at mid range [m] (the SIA20D's shoulder; on the
    SDA20D the torso joint's frame)."""
    return robot.frames(robot.mid[None])[0, 1, :3, 3]


def hard_targets(robot, count: int, rng, samples: int = EDGE_SAMPLES,
                 fraction: float = EDGE_FRACTION) -> np.ndarray:
    """(count, 4, 4) hard poses: reachable positions at the edge of the reached set (forward
    kinematics of ``samples`` random configurations, among the farthest ``fraction`` from
    :func:`shoulder`), with the tool z axis pointing back at the shoulder (random roll). The
    wrist would have to lie farther out than the arm reaches; not proven unreachable (hence
    "hard"), but in a check while this was written the core solver found none of 20 with a 1 s
    budget on either robot."""
    from ..core import random_targets
    positions = random_targets(robot, samples, rng)[:, :3, 3]
    origin = shoulder(robot)
    distance = np.linalg.norm(positions - origin, axis=1)
    edge = np.argsort(distance)[::-1][:max(count, int(samples * fraction))]
    chosen = rng.choice(edge, count, replace=False)
    targets = np.tile(np.eye(4), (count, 1, 1))
    for target, index in zip(targets, chosen):
        target[:3, :3] = _rotation(origin - positions[index], rng)
        target[:3, 3] = positions[index]
    return targets


# =============================================================================== figures


def _ms(values: Sequence[float]) -> str:
    return " / ".join(f"{v:.2f}" for v in values)


@dataclass
class FailingSet:
    """Round trips [s] and solves of one set of targets the node is expected to miss."""

    name: str
    round_trips: list = field(default_factory=list)
    node_solve: list = field(default_factory=list)
    node_solved: int = 0
    core_solve: list = field(default_factory=list)
    core_solved: int = 0

    def timed_out(self, timeout: float) -> int:
        """How many node solves ran into the timeout (reported solve_time >= timeout [s])."""
        return sum(t >= timeout for t in self.node_solve)

    def overrun(self, timeout: float) -> float:
        """Longest round trip minus the node's timeout [s]; NaN when there was none."""
        return max(self.round_trips) - timeout if self.round_trips else math.nan


@dataclass
class RobotRun:
    """What one robot's run measured; times in seconds."""

    robot: str
    targets: int
    echo: list = field(default_factory=list)          # echo round trips
    node: list = field(default_factory=list)          # node round trips
    node_solve: list = field(default_factory=list)    # the node's response.solve_time
    core_solve: list = field(default_factory=list)    # in-process result.solve_time
    node_solved: int = 0
    core_solved: int = 0
    failing: list = field(default_factory=list)       # FailingSet per kind
    delayed_echo: list = field(default_factory=list)  # round trips of the echo that sleeps
                                                      # ``timeout`` first (beside "hard")
    during_path: list = field(default_factory=list)   # node round trips while a Path is solved
    path_outcome: str = ""                            # that Path's status, as a table cell
    lost: int = 0
    died: list = field(default_factory=list)          # names of children that exited early
    not_ready: list = field(default_factory=list)     # names of children that never answered
    notes: list = field(default_factory=list)

    @property
    def overhead(self) -> list:
        """Per call: node round trip minus the solve time the node reported [s]."""
        return [rt - st for rt, st in zip(self.node, self.node_solve)]


def robot_rows(run: RobotRun, timeout: float) -> list[tuple[str, str]]:
    """(figure, value) rows of one robot's table column."""
    echo, node = percentiles_ms(run.echo), percentiles_ms(run.node)
    node_solve, core_solve = percentiles_ms(run.node_solve), percentiles_ms(run.core_solve)
    rows = [
        ("echo floor round trip p50 / p90 / p99 [ms]", _ms(echo)),
        ("node round trip p50 / p90 / p99 [ms]", _ms(node)),
        ("node - echo p50 / p90 / p99 [ms]", _ms(n - e for n, e in zip(node, echo))),
        ("node round trip - its solve_time, per call, p50 / p90 / p99 [ms]",
         _ms(percentiles_ms(run.overhead))),
        ("node solve_time (reported) p50 / p90 / p99 [ms]", _ms(node_solve)),
        ("core solve_time (in-process) p50 / p90 / p99 [ms]", _ms(core_solve)),
        ("node / core solve_time median ratio", f"{node_solve[0] / core_solve[0]:.2f}"),
        (f"solved of {run.targets}: node / core",
         f"node {run.node_solved}/{run.targets}, core {run.core_solved}/{run.targets}"),
    ]
    for s in run.failing:
        n = len(s.round_trips)
        overrun = s.overrun(timeout) * 1e3
        verdict = "met" if overrun <= TIMEOUT_SLACK * 1e3 else "NOT met"
        rows += [
            (f"{s.name}: node round trip p50 / max [ms]",
             f"{percentiles_ms(s.round_trips, [50])[0]:.2f} / "
             f"{max(s.round_trips, default=math.nan) * 1e3:.2f} (n = {n})"),
            (f"{s.name}: max round trip - timeout [ms] (<= {TIMEOUT_SLACK * 1e3:g})",
             f"{overrun:+.2f} ({verdict})"),
            (f"{s.name}: node solves that ran into the timeout",
             f"{s.timed_out(timeout)}/{n}"),
            (f"{s.name}: solve_time max, node / core [ms]",
             f"{max(s.node_solve, default=math.nan) * 1e3:.2f} / "
             f"{max(s.core_solve, default=math.nan) * 1e3:.2f}"),
            (f"{s.name}: solved, node / core", f"node {s.node_solved}/{n}, core "
                                              f"{s.core_solved}/{n}"),
        ]
    if run.path_outcome:
        during = percentiles_ms(run.during_path)
        rows += [("during a long Path: node round trip p50 / p90 / p99 [ms] (n)",
                  f"{_ms(during)} (n = {len(run.during_path)})"),
                 ("during a long Path: max round trip [ms]",
                  f"{max(run.during_path, default=math.nan) * 1e3:.2f}"),
                 ("the long Path", run.path_outcome)]
    if run.delayed_echo:
        floor = [(t - timeout) * 1e3 for t in run.delayed_echo]
        rows += [("floor: an echo that sleeps timeout, round trip - timeout p50 / max [ms]",
                  f"{np.median(floor):.2f} / {max(floor):.2f} (n = {len(floor)})")]
    rows += [("lost responses / children died", f"{run.lost} / {len(run.died)}")]
    return rows


def markdown_table(runs: Sequence[RobotRun], timeout: float) -> str:
    """One row per figure, one column per robot."""
    columns = [dict(robot_rows(run, timeout)) for run in runs]
    labels = [label for label, _ in robot_rows(runs[0], timeout)] if runs else []
    out = ["| figure | " + " | ".join(run.robot for run in runs) + " |",
           "|---|" + "---|" * len(runs)]
    out += [f"| {label} | " + " | ".join(c.get(label, "-") for c in columns) + " |"
            for label in labels]
    return "\n".join(out)


# =============================================================================== client


class Caller:
    """A SolveIK client of this process's bench node: one request at a time, timed."""

    def __init__(self, node, executor, service: str):
        from pso_ik_interfaces.srv import SolveIK
        self.node, self.executor, self.service = node, executor, service
        self.client = node.create_client(SolveIK, service)

    def spin(self) -> None:
        self.executor.spin_once(timeout_sec=SPIN_WAIT)

    def ready(self, alive: Callable[[], bool], timeout: float = READY_TIMEOUT) -> bool:
        """The service is discovered and has answered a refused request (so that no timed
        request is lost to discovery: see launching.answered_once) while ``alive()``."""
        from ..launching import answered_once, refused_solve_request, wait_for
        deadline = time.monotonic() + timeout
        if not wait_for(lambda: self.client.service_is_ready() or not alive(), timeout,
                        self.spin) or not alive():
            return False
        return answered_once(self.client, refused_solve_request, self.spin,
                             max(0.0, deadline - time.monotonic())) and alive()

    def call(self, request, timeout: float = CALL_TIMEOUT):
        """(response or None when lost, round trip [s]): call_async, then spin_once until done.

        Not ``Executor.spin_until_future_complete``: in this rclpy (Jazzy 7.1) each of its calls
        makes a fresh wait generator that is dropped after one callback, so the executor's done
        tasks are never pruned (about 4 more per call) and every spin walks them all: its round
        trip grew from 1.5 ms to 12 ms over 400 calls to the echo server here. ``spin_once``
        with the same ``SPIN_WAIT`` every time keeps one generator, and the round trip flat."""
        start = time.perf_counter()
        future = self.client.call_async(request)
        deadline = start + timeout
        while not future.done() and time.perf_counter() < deadline:
            self.executor.spin_once(timeout_sec=SPIN_WAIT)
        elapsed = time.perf_counter() - start
        if not future.done():
            self.client.remove_pending_request(future)
            return None, elapsed
        return future.result(), elapsed

    def destroy(self) -> None:
        self.node.destroy_client(self.client)


# =============================================================================== bench


@dataclass(frozen=True)
class Settings:
    """What one run measures with; lengths [m], angles [rad], times [s]."""

    targets: int = 200
    hard: int = 20
    seed: int = 0
    timeout: float = TIMEOUT
    echo_executor: str = "single"
    path_poses: int = 2000               # poses of the Path solved while requests are timed
    position_tolerance: float = POSITION_TOLERANCE
    orientation_tolerance: float = ORIENTATION_TOLERANCE


def _yaml_float(value: float) -> str:
    """A float as a -p value with a decimal point (1e-06 would not read as a double)."""
    return np.format_float_positional(value, trim="0")


def node_ros_args(name: str, robot: str, settings: Settings) -> list[str]:
    """--ros-args of the node: its name, robot, seed, preset, tolerances and timeout."""
    params = [f"rng_seed:={settings.seed}", f"robot_config:={robot}", "pso.preset:=default",
              f"position_tolerance:={_yaml_float(settings.position_tolerance)}",
              f"orientation_tolerance:={_yaml_float(settings.orientation_tolerance)}",
              f"timeout:={_yaml_float(settings.timeout)}"]
    return ["-r", f"__node:={name}", *(a for p in params for a in ("-p", p))]


def core_solver(robot, settings: Settings):
    """The in-process solver with the node's preset, tolerances and timeout."""
    from ..core import IkSolver, PsoParams
    return IkSolver(robot, PsoParams.preset("default"), rng=0,
                    position_tolerance=settings.position_tolerance,
                    orientation_tolerance=settings.orientation_tolerance,
                    timeout=settings.timeout)


def requests_for(robot, targets: np.ndarray) -> list:
    """SolveIK requests of (N, 4, 4) targets, each with the robot's mid-range seed [rad]."""
    from pso_ik_interfaces.srv import SolveIK

    from ..conversions import matrix_to_pose
    seed = [float(v) for v in robot.mid]
    return [SolveIK.Request(target=matrix_to_pose(t), seed=seed) for t in targets]


class Children:
    """The node and the echo server of one robot, with their logs."""

    def __init__(self, robot: str, settings: Settings, env: dict, log_dir: str):
        from ..launching import NodeProcess
        self.node_name, self.echo_name = f"pso_ik_latency_{robot}", f"pso_ik_echo_{robot}"
        self.node = NodeProcess(node_ros_args(self.node_name, robot, settings), env=env,
                                log_path=os.path.join(log_dir, f"{self.node_name}.log"))
        self.echo = echo_process(f"/{self.echo_name}/solve_ik", robot, settings.echo_executor,
                                env, os.path.join(log_dir, f"{self.echo_name}.log"))
        self.delayed_name = f"pso_ik_echo_delayed_{robot}"
        self.delayed = echo_process(f"/{self.delayed_name}/solve_ik", robot,
                                   settings.echo_executor, env,
                                   os.path.join(log_dir, f"{self.delayed_name}.log"),
                                   delay=settings.timeout)

    def by_name(self) -> dict:
        return {"node": self.node, "echo server": self.echo, "delayed echo server": self.delayed}

    def dead(self) -> list[str]:
        return [name for name, p in self.by_name().items() if p.process.poll() is not None]

    def stop(self) -> dict:
        return {name: p.stop() for name, p in self.by_name().items()}


def _time_reachable(run, robot, echo, node, solver, targets, alive) -> None:
    """Per target: echo and node (in alternating order) over DDS, then the core in-process."""
    for i, (request, target) in enumerate(zip(requests_for(robot, targets), targets)):
        if not alive():
            return
        order = ((echo, run.echo), (node, run.node))
        for caller, round_trips in (order if i % 2 == 0 else order[::-1]):
            response, elapsed = caller.call(request)
            if response is None:
                run.lost += 1
                if not alive():
                    return
                continue
            round_trips.append(elapsed)
            if caller is node:
                run.node_solve.append(response.solve_time)
                run.node_solved += bool(response.success)
        result = solver.solve(target, seed=robot.mid)
        run.core_solve.append(result.solve_time)
        run.core_solved += bool(result.success)


def _time_failing(run, robot, node, solver, name, targets, alive, delayed=None) -> None:
    """Node round trips and core solves of targets the node should miss (it runs to timeout);
    with ``delayed``, that echo server (it sleeps ``timeout`` first) is called after each."""
    failing = FailingSet(name)
    run.failing.append(failing)
    for request, target in zip(requests_for(robot, targets), targets):
        if not alive():
            return
        if delayed is not None:
            response, elapsed = delayed.call(request)
            if response is None:
                run.lost += 1
            else:
                run.delayed_echo.append(elapsed)
        response, elapsed = node.call(request)
        if response is None:
            run.lost += 1
            if not alive():
                return
        else:
            failing.round_trips.append(elapsed)
            failing.node_solve.append(response.solve_time)
            failing.node_solved += bool(response.success)
        result = solver.solve(target, seed=robot.mid)
        failing.core_solve.append(result.solve_time)
        failing.core_solved += bool(result.success)


def _time_during_path(run, robot, node, node_name: str, targets, poses: int, alive) -> None:
    """Publish a ``poses``-pose Path (stress.long_path: a circle through home, repeated) to the
    node and time requests, one at a time, until its PathStatus arrives."""
    from nav_msgs.msg import Path

    from pso_ik_interfaces.msg import PathStatus

    from ..conversions import path_message
    from ..launching import wait_for
    from .stress.paths import long_path
    statuses = []
    bench_node = node.node
    publisher = bench_node.create_publisher(Path, f"/{node_name}/path", 10)
    subscription = bench_node.create_subscription(PathStatus, f"/{node_name}/path_status",
                                                  statuses.append, 10)
    try:
        if not wait_for(lambda: publisher.get_subscription_count() > 0, READY_TIMEOUT,
                        node.spin):
            run.path_outcome = "the node never subscribed to ~/path"
            return
        time.sleep(0.5)                          # let the status publisher match as well
        requests = requests_for(robot, targets)
        sent = time.perf_counter()
        publisher.publish(path_message(long_path(robot, poses), robot.base_frame))
        i = 0
        while not statuses and alive() and time.perf_counter() - sent < 300.0:
            response, elapsed = node.call(requests[i % len(requests)])
            i += 1
            if response is None:
                run.lost += 1
            elif not statuses:                   # only requests answered while it was solved
                run.during_path.append(elapsed)
        wait_for(lambda: bool(statuses), 5.0, node.spin)
        if statuses:
            status = statuses[0]
            run.path_outcome = (f"{poses} poses: solved {status.solved}, published "
                                f"{status.published}, {time.perf_counter() - sent:.2f} s from "
                                f"publish to status (solve {status.solve_time:.2f} s)")
        else:
            run.path_outcome = f"{poses} poses: no PathStatus"
            run.lost += 1
    finally:
        bench_node.destroy_publisher(publisher)
        bench_node.destroy_subscription(subscription)


def _warm_up(robot, echo, node, solver, count: int = WARMUP) -> None:
    """``count`` uncounted solves of the home pose by each service and the core."""
    target = robot.fk(robot.home)[None]
    for request in requests_for(robot, np.repeat(target, count, axis=0)):
        echo.call(request)
        node.call(request)
        solver.solve(target[0], seed=robot.mid)


def bench_robot(robot_name: str, settings: Settings, bench_node, executor, env: dict,
                log_dir: str, progress=print) -> RobotRun:
    """Start the node and the echo server for ``robot_name``, time them and the core, stop."""
    from ..core import load_robot, random_targets
    robot = load_robot(robot_name)
    targets = random_targets(robot, settings.targets, np.random.default_rng(settings.seed))
    rng = np.random.default_rng([settings.seed, 1])
    failing_sets = [("beyond reach", beyond_reach_targets(robot, settings.hard, rng)),
                    ("hard", hard_targets(robot, settings.hard, rng))]
    run = RobotRun(robot_name, settings.targets)
    children = Children(robot_name, settings, env, log_dir)
    callers = []
    try:
        alive = lambda: not children.dead()  # noqa: E731
        callers = [Caller(bench_node, executor, f"/{children.echo_name}/solve_ik"),
                   Caller(bench_node, executor, f"/{children.node_name}/solve_ik"),
                   Caller(bench_node, executor, f"/{children.delayed_name}/solve_ik")]
        echo, node, delayed = callers
        for name, caller in (("echo server", echo), ("node", node),
                             ("delayed echo server", delayed)):
            if not caller.ready(alive):
                run.not_ready.append(name)
        if run.not_ready:
            return run
        solver = core_solver(robot, settings)
        progress(f"{robot_name}: both services answer; warming up, then timing "
                 f"{settings.targets} targets")
        _warm_up(robot, echo, node, solver)
        _time_reachable(run, robot, echo, node, solver, targets, alive)
        for name, failing in failing_sets:
            if alive() and settings.hard > 0:
                progress(f"{robot_name}: {settings.hard} targets {name}")
                _time_failing(run, robot, node, solver, name, failing, alive,
                              delayed if name == "hard" else None)
        if alive() and settings.path_poses > 0:
            progress(f"{robot_name}: requests during a {settings.path_poses}-pose Path")
            _time_during_path(run, robot, node, children.node_name, targets,
                              settings.path_poses, alive)
    finally:
        run.died = children.dead()
        for caller in callers:
            caller.destroy()
        codes = children.stop()
        run.notes.append(f"{robot_name}: exit codes after SIGINT: " + ", ".join(
            f"{name} {code}" for name, code in codes.items()))
        for name in set(run.died) | set(run.not_ready):
            run.notes.append(f"{robot_name}: {name} log tail:\n"
                             + tail(children.by_name()[name].log(), 30))
    return run


# =============================================================================== report


def command_line(argv: Sequence[str] | None) -> str:
    """The command as typed: the console script's name, else ``python -m``."""
    args = list(sys.argv[1:] if argv is None else argv)
    prog = os.path.basename(sys.argv[0]) if argv is None else ""
    prog = prog if prog == "pso-ik-latency" else "python -m pso_ik_ros.bench.latency"
    return " ".join([prog, *map(shlex.quote, args)])


def report(runs: Sequence[RobotRun], settings: Settings, domain: int, command: str,
           failed: bool, load: tuple[str, str]) -> str:
    """The whole report in markdown: machine, command, settings, table, notes, result;
    ``load``: the 1-minute load average at start and end."""
    out = ["### SolveIK round trip: node vs rclpy echo floor", "",
           f"- {machine_line()}; load average (1 min) {load[0]} at start, {load[1]} at end",
           f"- command: `{command}` (ROS_DOMAIN_ID={domain}, "
           "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)",
           f"- {settings.targets} reachable targets per robot (random_targets, seed "
           f"{settings.seed}), seed = robot.mid in every request; echo and node alternate on "
           f"each target, one request at a time; {WARMUP} uncounted warm-up solves first",
           f"- node: default preset, rng_seed {settings.seed}, position_tolerance "
           f"{settings.position_tolerance:g} m, orientation_tolerance "
           f"{settings.orientation_tolerance:g} rad, timeout {settings.timeout:g} s; core: "
           "IkSolver(rng=0) in this process with the same; echo server: "
           f"{settings.echo_executor}-threaded executor",
           f"- per robot {settings.hard} targets beyond reach (max({BEYOND_DISTANCE:g} m, "
           "1.5 max_reach) from the base, random orientation) and as many hard ones "
           f"(positions among the {EDGE_FRACTION:.0%} farthest from the shoulder of "
           f"{EDGE_SAMPLES} random configurations, tool z axis pointing back at the shoulder): "
           "round trip vs timeout",
           f"- a lost response = no answer within {CALL_TIMEOUT:g} s",
           "", markdown_table(runs, settings.timeout), ""]
    notes = [n for run in runs for n in run.notes]
    out += [*(f"- {n}" if "\n" not in n else f"- {n.splitlines()[0]}\n\n```\n"
              + "\n".join(n.splitlines()[1:]) + "\n```" for n in notes), ""]
    out += ["Result: **" + ("FAIL" if failed else "PASS") + "**"]
    return "\n".join(out) + "\n"


def _failed(runs: Sequence[RobotRun]) -> bool:
    return any(run.lost or run.died or run.not_ready for run in runs)


# =============================================================================== CLI


def parse_args(argv):
    parser = argparse.ArgumentParser(prog="pso-ik-latency", description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", choices=(*ROBOTS, "all"), default="all")
    parser.add_argument("--targets", type=int, default=200, help="reachable targets per robot")
    parser.add_argument("--hard", type=int, default=20,
                        help="targets beyond reach, and as many hard ones, per robot")
    parser.add_argument("--seed", type=int, default=0, help="targets and the node's rng_seed")
    parser.add_argument("--timeout", type=float, default=TIMEOUT,
                        help="the node's (and the core's) solve budget [s]")
    parser.add_argument("--echo-executor", choices=("single", "multi"), default="single")
    parser.add_argument("--path-poses", type=int, default=2000,
                        help="poses of the Path solved while requests are timed (0: none)")
    parser.add_argument("--domain-id", type=int, default=None,
                        help=f"ROS_DOMAIN_ID (default: the environment's, else "
                             f"{DEFAULT_DOMAIN_ID})")
    parser.add_argument("--output", type=Path, help="also write the report as markdown")
    args = parser.parse_args(argv)
    if args.targets < 1 or args.hard < 0 or not args.timeout > 0 or args.path_poses < 0:
        parser.error("--targets must be >= 1, --hard >= 0, --path-poses >= 0, --timeout > 0")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    raw = list(sys.argv[1:] if argv is None else argv)
    if raw[:1] == ["echo-server"]:
        return run_echo_server(raw[1:])
    args = parse_args(raw)
    domain = domain_id(args.domain_id, DEFAULT_DOMAIN_ID)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from ..launching import ros_environment
    env = ros_environment(domain)
    settings = Settings(targets=args.targets, hard=args.hard, seed=args.seed,
                        timeout=args.timeout, echo_executor=args.echo_executor,
                        path_poses=args.path_poses)
    robots = ROBOTS if args.robot == "all" else (args.robot,)
    log_dir = tempfile.mkdtemp(prefix="pso_ik_latency_")

    def progress(text):
        print(f"[{time.strftime('%H:%M:%S')}] {text}", file=sys.stderr, flush=True)

    progress(f"ROS_DOMAIN_ID={domain}, loopback; child logs in {log_dir}")
    load_at_start = load_average()
    runs = _run_robots(robots, settings, env, log_dir, progress)
    failed = _failed(runs)
    text = report(runs, settings, domain, command_line(argv), failed,
                  (load_at_start, load_average()))
    print(text)
    if args.output:
        args.output.write_text(text)
        progress(f"wrote {args.output}")
    if any(run.not_ready for run in runs):
        return 2
    return 1 if failed else 0


def _run_robots(robots, settings, env, log_dir, progress) -> list[RobotRun]:
    """Each robot in turn, with a bench node of this process's own rclpy context."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    rclpy.init(args=["--ros-args"], context=context)
    node = rclpy.create_node("pso_ik_latency_client", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    runs = []
    try:
        for name in robots:
            runs.append(bench_robot(name, settings, node, executor, env, log_dir, progress))
            if runs[-1].not_ready:
                break
    finally:
        executor.shutdown(timeout_sec=0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return runs


if __name__ == "__main__":
    sys.exit(main())
