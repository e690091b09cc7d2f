"""The run, per robot: start the node, the echo server and the delayed echo server; time the echo
and the node alternately on reachable targets, the node on targets it should miss, requests
while it solves a long Path, and the core solver in-process on the same targets; stop."""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from ..common import ORIENTATION_TOLERANCE, POSITION_TOLERANCE, tail
from .client import READY_TIMEOUT, Caller, requests_for
from .echo import echo_process
from .targets import beyond_reach_targets, hard_targets

TIMEOUT = 0.1                   # s   (the node's default solve budget)
WARMUP = 3                      # uncounted real solves per service and the core before timing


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
    from ...core import IkSolver, PsoParams
    return IkSolver(robot, PsoParams.preset("default"), rng=0,
                    position_tolerance=settings.position_tolerance,
                    orientation_tolerance=settings.orientation_tolerance,
                    timeout=settings.timeout)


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


class Children:
    """The node and the echo server of one robot, with their logs."""

    def __init__(self, robot: str, settings: Settings, env: dict, log_dir: str):
        from ...launching import NodeProcess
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

    from ...conversions import path_message
    from ...launching import wait_for
    from ..stress.paths import long_path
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
    from ...core import load_robot, random_targets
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


def run_robots(robots, settings, env, log_dir, progress) -> list[RobotRun]:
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
