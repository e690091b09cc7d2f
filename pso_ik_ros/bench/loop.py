"""The robot in the loop (issue 21), measured the way a user gets it: real processes over DDS.

    pso-ik-bench loop [--cold 1] [--warm 3] [--poses 100,2000] [--repeats 8] [--side 0.25]
                      [--domain-id N] [--output docs/loop.md]

Every process is started as a user starts it (:mod:`pso_ik_ros.launching`): the node
``python -m pso_ik_ros.node --ros-args -p rng_seed:=1`` (SIA20D, default preset), the mock
controller ``python -m pso_ik_ros.mock_controller`` (our joint_trajectory_controller), and one
client node in this process, spun in a thread of its own, that stamps what it receives with
``time.perf_counter`` in its callbacks. DDS stays on loopback
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) on a ROS_DOMAIN_ID of the run's own
(``--domain-id``, else the first of a few pid-derived ids on which no other node shows up).

1. **First start** (:func:`first_start`): the node alone; cold runs with ``NUMBA_CACHE_DIR`` a
   fresh temporary directory (so the shared cache under ``pso_ik_ros/core/kernels/__pycache__`` is
   never touched), warm runs without it. Timed from just before the process is spawned:
   ``~/solve_ik`` discovered (``service_is_ready``), the first *successful* answer to a
   ``~/solve_ik`` of the home pose (tries of ``SOLVE_TRY`` s each: Fast DDS may drop the first
   responses, see :func:`.launching.answered_once`), then a 10-pose line at home published on
   ``~/path`` and its PathStatus received (it may wait for the ``paths`` stage and says so);
   the node log's ``pso_ik.kernels`` lines with their own times.
2. **Path published -> controller goal accepted** (:func:`path_loop`): the node with
   ``execute:=true`` beside the mock controller. Each repeat reads ``/joint_states``, builds the
   paper's square (:func:`.core.square_path`) from the FK of it (forward on even repeats; on odd
   ones the same square run backwards, built to begin there, so the arm returns), publishes it
   on ``/pso_ik/path`` and takes the time until the first status of a new goal (ACCEPTED or
   EXECUTING) on the controller's ``_action/status`` topic is received here; also the goal's
   own ``goal_info.stamp`` (the controller's clock at acceptance; the machine's one system
   clock) against ``time.time()`` at publishing, and the arrival of ``~/joint_trajectory``.
3. **Tracking**: FK of every ``/joint_states`` received between publishing and the PathStatus
   (which the node sends once the controller's result is in): the tool's largest distance from
   the polyline of the requested positions, and from their orientation; the last joint_states
   (``SETTLE`` s after the status) against the trajectory's last point.

Progress goes to stderr, the report (markdown) to stdout and ``--output``. Exit status 0; 1 when
a process died, a path was not executed or an answer never came.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import re
import shlex
import shutil
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .common import emit, load_average, machine_line, percentiles_ms

ROBOT = "sia20d"
NODE_ARGS = ("-p", "rng_seed:=1")             # the node as the issue starts it
NODE_PREFIX = "/pso_ik"                        # the node's default name, no namespace
CONTROLLER_ACTION = "/joint_trajectory_controller/follow_joint_trajectory"
SIDE = 0.25                                    # the paper's square [m]
LINE_POSES, LINE_LENGTH = 10, 0.05             # the first Path of a start [poses, m]
WARMUP_LINE = 0.02                             # part 2's uncounted lines, out and back [m]
SOLVE_TRY = 1.0            # [s] one try of the first solve_ik; unanswered, it is sent again
START_TIMEOUT = 300.0      # [s] a cold start must answer within this
STAGES_TIMEOUT = 180.0     # [s] ... and log its background stages ready within this after
PATH_TIMEOUT = 120.0       # [s] a PathStatus must arrive within this plus the motion's length
SETTLE = 0.2               # [s] after a PathStatus, before the final joint_states is read
DOMAIN_PROBE = 1.5         # [s] listening for other nodes on a candidate ROS_DOMAIN_ID
POLL = 0.005               # [s] how often the main thread looks at what arrived
LOG_LINE = re.compile(r"^\[(?P<severity>[A-Z]+)\] \[(?P<time>\d+(?:\.\d+)?)\] "
                      r"\[(?P<logger>[^\]]+)\]: (?P<text>.*)$")
WAITED = re.compile(r"waited ([0-9.]+) s for the 'paths' kernels")


def progress(text: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {text}", file=sys.stderr, flush=True)


def wait_until(predicate: Callable[[], bool], timeout: float) -> bool:
    """Poll ``predicate`` every POLL s (the client spins in its own thread) for ``timeout``."""
    deadline = time.perf_counter() + timeout
    while not predicate():
        if time.perf_counter() >= deadline:
            return False
        time.sleep(POLL)
    return True


# =============================================================================== the client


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
        from ..launching import refused_solve_request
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
    from ..launching import ros_environment
    env = ros_environment(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("NUMBA_CACHE_DIR", None)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = cache
    return env


def log_lines(text: str) -> list[tuple[float, str, str]]:
    """(time [s, epoch], logger, text) of each rcutils line of a node's log."""
    out = []
    for line in text.splitlines():
        m = LOG_LINE.match(line.strip())
        if m:
            out.append((float(m["time"]), m["logger"], m["text"]))
    return out


# =============================================================================== 1. first start


@dataclass
class StartRun:
    """One start of the node; times [s] from just before its process was spawned."""

    cache: str                                 # "cold" or "warm"
    ready: float = float("nan")                # ~/solve_ik discovered
    first_solve: float = float("nan")          # first successful answer received
    tries: int = 0                             # solve_ik requests sent until then
    path: float = float("nan")                 # the first Path's PathStatus received
    path_latency: float = float("nan")         # ... from its publishing
    path_waited: float | None = None           # what its message says it waited for 'paths'
    path_message: str = ""
    serving_log: float = float("nan")          # the node's "serving ..." log line
    stages_ready: float = float("nan")         # its "background ..." kernels line
    summary: str = ""                          # its first kernels summary line
    kernel_lines: list = field(default_factory=list)   # (t [s], text) of pso_ik.kernels
    problem: str = ""                          # why a figure is missing


def home_request(robot):
    from pso_ik_interfaces.srv import SolveIK

    from ..conversions import matrix_to_pose
    return SolveIK.Request(target=matrix_to_pose(robot.fk(robot.home)))


def first_start(client: LoopClient, robot, cache: str, domain: int, log_dir: str,
                index: int) -> StartRun:
    """Start the node (cold: a fresh NUMBA_CACHE_DIR), time it as the module docstring says,
    stop it."""
    from ..conversions import path_message
    from ..core import line_path
    from ..launching import NodeProcess
    run = StartRun(cache)
    numba_dir = tempfile.mkdtemp(prefix="pso_ik_loop_numba_") if cache == "cold" else None
    log_path = os.path.join(log_dir, f"start_{cache}_{index}.log")
    request = home_request(robot)
    line = line_path(robot.fk(robot.home), (0.0, 1.0, 0.0), LINE_LENGTH, LINE_POSES)
    client.forget()
    wall0, t0 = time.time(), time.perf_counter()
    process = NodeProcess(list(NODE_ARGS), env=child_environment(domain, numba_dir),
                          log_path=log_path)
    alive = lambda: process.process.poll() is None  # noqa: E731
    try:
        if not wait_until(lambda: client.solve.service_is_ready() or not alive(),
                          START_TIMEOUT) or not alive():
            run.problem = "~/solve_ik never became ready" + ("" if alive() else
                                                             " (the node exited)")
            return run
        run.ready = time.perf_counter() - t0
        deadline = t0 + START_TIMEOUT
        while alive() and time.perf_counter() < deadline:
            run.tries += 1
            response = client.call(request, SOLVE_TRY)
            if response is not None and response.success:
                run.first_solve = time.perf_counter() - t0
                break
        if not np.isfinite(run.first_solve):
            run.problem = "no successful solve_ik answer"
            return run
        if not wait_until(lambda: (client.path.get_subscription_count() > 0
                                   and client.status_sub.get_publisher_count() > 0)
                          or not alive(), 30.0) or not alive():
            run.problem = "~/path or ~/path_status never matched"
            return run
        count = len(client.statuses)
        sent = time.perf_counter()
        client.path.publish(path_message(line, robot.base_frame))
        if wait_until(lambda: len(client.statuses) > count or not alive(), PATH_TIMEOUT) \
                and len(client.statuses) > count:
            received, status = client.statuses[count]
            run.path, run.path_latency = received - t0, received - sent
            run.path_message = status.message
            found = WAITED.search(status.message)
            run.path_waited = float(found[1]) if found else None
            if not status.published:
                run.problem = f"the first Path was not published: {status.message}"
        else:
            run.problem = "no PathStatus for the first Path"
        wait_until(lambda: any(lg == "pso_ik.kernels" and text.startswith("background ")
                               for _, lg, text in log_lines(process.log())) or not alive(),
                   STAGES_TIMEOUT)
    finally:
        code = process.stop()
        client.wait_gone()
        if code != 0:
            run.problem += f" (exit status {code} after SIGINT)"
        for stamp, logger, text in log_lines(process.log()):
            t = stamp - wall0
            if logger == "pso_ik" and text.startswith("serving ") and not \
                    np.isfinite(run.serving_log):
                run.serving_log = t
            if logger != "pso_ik.kernels" or text.startswith("still compiling"):
                continue
            run.kernel_lines.append((t, text))
            if text.startswith("background "):
                run.stages_ready = t
            elif not run.summary and (text.startswith("compiled ") or
                                      text.startswith("loaded ")):
                run.summary = text
        if numba_dir is not None:
            shutil.rmtree(numba_dir, ignore_errors=True)
        if run.problem:
            run.problem += "\n" + "\n".join(process.log().splitlines()[-20:])
    return run


# =============================================================================== 2., 3. the loop


@dataclass
class Execution:
    """One Path through the node to the controller; times [s] from publishing the Path."""

    poses: int
    direction: str                             # "forward" or "backward"
    accepted: float = float("nan")             # first status of the new goal received here
    accepted_stamp: float = float("nan")       # the goal's goal_info.stamp - time.time() at
                                               # publishing (the controller's clock)
    trajectory: float = float("nan")           # ~/joint_trajectory received here
    status: float = float("nan")               # PathStatus received here (after the result)
    solve_time: float = float("nan")           # PathStatus.solve_time (the node's plan)
    published: bool = False
    executed: bool = False
    message: str = ""
    seed_source: str = ""
    approach: float = 0.0                      # PathStatus.approach_duration [s]
    points: int = 0                            # trajectory points
    duration: float = float("nan")             # its last time_from_start [s]
    states: int = 0                            # joint_states received meanwhile
    deviation: float = float("nan")            # tool's largest distance from the polyline [m]
    straight: float = float("nan")             # ... where the nearest requested pose is more
                                               # than one pose from a corner [m]
    worst_corner: int = -1                     # poses from the largest distance's nearest
                                               # requested pose to the nearest corner
    orientation: float = float("nan")          # ... from the requested orientation [rad]
    final_joint: float = float("nan")          # last joint_states - last point, max |.| [rad]
    final_tool: float = float("nan")           # tool there - last requested position [m]


def corners(polyline: np.ndarray) -> np.ndarray:
    """Indices of the vertices where a polyline (N, 3) turns (more than 1e-6 rad)."""
    d = np.diff(polyline, axis=0)
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    turn = np.einsum("ij,ij->i", d[:-1], d[1:]) < np.cos(1e-6)
    return np.flatnonzero(turn) + 1 if turn.any() else np.array([0])


def current_q(client: LoopClient, robot) -> np.ndarray | None:
    """The latest /joint_states in the robot's joint order, or None."""
    if not client.joint_states:
        return None
    _, names, q = client.joint_states[-1]
    return np.array([q[names.index(n)] for n in robot.joint_names])


def square(robot, start: np.ndarray, poses: int, side: float, backward: bool) -> np.ndarray:
    """(poses, 4, 4) of the paper's square (``poses // 4`` per side, side [m]) beginning at
    ``start``; ``backward``: the square run the other way, built so that it begins at
    ``start`` (and ends where the forward one began), so that forward and backward alternate
    in place."""
    from ..core import square_path
    forward = square_path(start, side=side, points_per_side=poses // 4)
    if not backward:
        return forward
    origin = start.copy()
    origin[:3, 3] -= forward[-1, :3, 3] - start[:3, 3]       # the forward square's last step
    return square_path(origin, side=side, points_per_side=poses // 4)[::-1]


def execute_path(client: LoopClient, robot, targets: np.ndarray, label: str,
                 alive: Callable[[], bool]) -> Execution:
    """Publish ``targets`` as a Path and measure one execution (see the module docstring)."""
    from ..conversions import path_message
    from ..core import pose_errors
    from ..core.paths import polyline_distance
    run = Execution(len(targets), label)
    message = path_message(targets, robot.base_frame)
    n_status, n_traj, n_goal = len(client.statuses), len(client.trajectories), len(client.goals)
    n_state = len(client.joint_states)
    wall, sent = time.time(), time.perf_counter()
    client.path.publish(message)
    if not wait_until(lambda: len(client.statuses) > n_status or not alive(), PATH_TIMEOUT):
        run.message = "no PathStatus"
        return run
    if len(client.statuses) <= n_status:
        run.message = "a process exited"
        return run
    received, status = client.statuses[n_status]
    wait_until(lambda: False, SETTLE)                       # the arm at rest, its state in
    run.status = received - sent
    run.solve_time = status.solve_time
    run.published, run.executed = status.published, status.executed
    run.message = status.execution_message or status.message
    run.seed_source, run.approach = status.seed_source, status.approach_duration
    if len(client.goals) > n_goal:
        goal = client.goals[n_goal]
        run.accepted, run.accepted_stamp = goal.received - sent, goal.stamp - wall
    if len(client.trajectories) > n_traj:
        at, trajectory = client.trajectories[n_traj]
        run.trajectory = at - sent
        run.points = len(trajectory.points)
        last_time = trajectory.points[-1].time_from_start
        run.duration = last_time.sec + last_time.nanosec * 1e-9
        last = dict(zip(trajectory.joint_names, trajectory.points[-1].positions))
        last = np.array([last[n] for n in robot.joint_names])
    else:
        last = None
    states = [(t, names, q) for t, names, q in client.joint_states[n_state:] if t <= received]
    run.states = len(states)
    if states:
        order = [states[0][1].index(n) for n in robot.joint_names]
        q = np.array([s[2][order] for s in states])
        poses = robot.fk(q)
        polyline = targets[:, :3, 3]
        tool = poses[:, :3, 3]
        distance = np.concatenate([polyline_distance(tool[i:i + 200], polyline)
                                   for i in range(0, len(tool), 200)])
        nearest = np.array([int(np.argmin(np.linalg.norm(polyline - p, axis=1))) for p in tool])
        from_corner = np.min(np.abs(nearest[:, None] - corners(polyline)[None]), axis=1)
        run.deviation = float(np.max(distance))
        run.worst_corner = int(from_corner[np.argmax(distance)])
        away = distance[from_corner > 1]
        run.straight = float(np.max(away)) if len(away) else float("nan")
        run.orientation = float(np.max(pose_errors(targets[0], poses)[1]))
    final = current_q(client, robot)
    if final is not None and last is not None:
        run.final_joint = float(np.max(np.abs(final - last)))
        run.final_tool = float(np.linalg.norm(robot.fk(final)[:3, 3] - targets[-1, :3, 3]))
    return run


@dataclass
class LoopRun:
    """Part 2 and 3: every execution, the uncounted warm-up ones apart."""

    warmup: list = field(default_factory=list)
    executions: list = field(default_factory=list)
    problem: str = ""


def path_loop(client: LoopClient, robot, sizes: Sequence[int], repeats: int, side: float,
              domain: int, log_dir: str) -> LoopRun:
    """The node with execute:=true beside the mock controller; two uncounted lines (out and
    back), then ``repeats`` squares per size in ``sizes``, alternating forward and backward."""
    from ..core import line_path
    from ..launching import ChildProcess, NodeProcess
    result = LoopRun()
    client.forget()
    env = child_environment(domain, None)
    controller = ChildProcess("pso_ik_ros.mock_controller", ["--ros-args"], env,
                              os.path.join(log_dir, "controller.log"))
    node = NodeProcess([*NODE_ARGS, "-p", "execute:=true"], env=env,
                       log_path=os.path.join(log_dir, "node_execute.log"))
    processes = {"node": node, "mock controller": controller}
    alive = lambda: all(p.process.poll() is None for p in processes.values())  # noqa: E731
    try:
        ready = (wait_until(lambda: (len(client.joint_states) > 10
                                     and client.solve.service_is_ready()
                                     and client.path.get_subscription_count() > 0
                                     and client.status_sub.get_publisher_count() > 0
                                     and client.trajectory_sub.get_publisher_count() > 0
                                     and client.goal_sub.get_publisher_count() > 0)
                            or not alive(), 120.0) and alive() and client.answered())
        # the node must have the arm's state too: before its first joint_states it plans from
        # mid-range (and the trajectory's point 0, at time 0, is mid-range)
        deadline = time.perf_counter() + 30.0
        while ready and time.perf_counter() < deadline:
            answer = client.call(home_request(robot), 2.0)
            if answer is not None and answer.seed_source == "joint_states":
                break
            time.sleep(0.1)
        else:
            ready = False
        if not ready:
            result.problem = "the node or the controller did not come up (or the node never " \
                             "reported seed_source joint_states)"
            return result
        progress("loop: node and controller up; two uncounted lines (warm-up)")
        for direction in ((0.0, 1.0, 0.0), (0.0, -1.0, 0.0)):
            start = robot.fk(current_q(client, robot))
            result.warmup.append(execute_path(
                client, robot, line_path(start, direction, WARMUP_LINE, LINE_POSES), "line",
                alive))
        for poses in sizes:
            for k in range(repeats):
                if not alive():
                    result.problem = "a process exited"
                    return result
                backward = k % 2 == 1
                targets = square(robot, robot.fk(current_q(client, robot)), poses, side,
                                 backward)
                run = execute_path(client, robot, targets,
                                   "backward" if backward else "forward", alive)
                result.executions.append(run)
                progress(f"loop: {poses} poses, repeat {k + 1}/{repeats}: accepted "
                         f"{run.accepted * 1e3:.0f} ms after publishing, executed "
                         f"{run.executed}, largest deviation {run.deviation * 1e3:.3f} mm")
                if not np.isfinite(run.status):
                    result.problem = f"{poses} poses: {run.message}"
                    return result
    finally:
        codes = {name: p.stop() for name, p in processes.items()}
        client.wait_gone()
        if result.problem or any(codes.values()):
            result.problem += "".join(
                f"\n{name} (exit status {codes[name]}) log tail:\n"
                + "\n".join(p.log().splitlines()[-15:]) for name, p in processes.items())
    return result


# =============================================================================== report


def _s(value: float, digits: int = 2) -> str:
    return "-" if value is None or not np.isfinite(value) else f"{value:.{digits}f}"


def _median(values) -> float:
    values = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.median(values)) if values else float("nan")


def start_rows(runs: Sequence[StartRun]) -> list[str]:
    """One table row per cache (the median over its runs)."""
    rows = []
    for cache in ("cold", "warm"):
        group = [r for r in runs if r.cache == cache]
        if not group:
            continue
        what = ("cold: fresh NUMBA_CACHE_DIR" if cache == "cold" else
                "warm: the shared cache") + (f", median of {len(group)}" if len(group) > 1
                                             else ", 1 run")
        waited = [r.path_waited for r in group if r.path_waited is not None]
        rows.append(
            f"| {what} | {_s(_median(r.ready for r in group))} | "
            f"{_s(_median(r.serving_log for r in group))} | "
            f"{_s(_median(r.first_solve for r in group))} | "
            f"{max(r.tries for r in group)} | {_s(_median(r.path for r in group))} | "
            f"{_s(_median(r.path_latency for r in group))} | "
            f"{_s(_median(waited)) if waited else 'no'} "
            f"({len(waited)} of {len(group)}) | {_s(_median(r.stages_ready for r in group))} |")
    return rows


def loop_rows(executions: Sequence[Execution], sizes: Sequence[int]) -> list[str]:
    """(figure | one column per size) rows of parts 2 and 3."""
    by = {n: [e for e in executions if e.poses == n] for n in sizes}

    def ms(attr):
        cells = []
        for n in sizes:
            values = [getattr(e, attr) for e in by[n] if np.isfinite(getattr(e, attr))]
            if values:
                p50, p90 = percentiles_ms(values, (50, 90))
                cells.append(f"{p50:.0f} / {p90:.0f}")
            else:
                cells.append("-")
        return cells

    def stat(attr, scale, digits, how=("median", "max")):
        cells = []
        for n in sizes:
            values = [getattr(e, attr) * scale for e in by[n] if np.isfinite(getattr(e, attr))]
            parts = [f"{(np.median(values) if h == 'median' else max(values)):.{digits}g}"
                     for h in how] if values else ["-"]
            cells.append(" / ".join(parts))
        return cells

    remainder = []
    for n in sizes:
        values = [e.accepted - e.solve_time for e in by[n]
                  if np.isfinite(e.accepted) and np.isfinite(e.solve_time)]
        remainder.append(f"{percentiles_ms(values, (50,))[0]:.0f}" if values else "-")
    rows = [
        ("repeats executed (controller result SUCCESSFUL) / run",
         [f"{sum(e.executed for e in by[n])} / {len(by[n])}" for n in sizes]),
        ("**Path published -> controller goal accepted, status received here**, median / p90 "
         "[ms]", ms("accepted")),
        ("Path published -> goal_info.stamp (the controller's clock at acceptance), median / "
         "p90 [ms]", ms("accepted_stamp")),
        ("Path published -> ~/joint_trajectory received here, median / p90 [ms]",
         ms("trajectory")),
        ("the node's PathStatus.solve_time (plan_path), median / p90 [ms]", ms("solve_time")),
        ("goal accepted - solve_time (timing, messages, goal), median [ms]", remainder),
        ("trajectory points, duration [s] (median)",
         [f"{int(np.median([e.points for e in by[n]]))}, "
          f"{_s(_median(e.duration for e in by[n]))}" if by[n] else "-" for n in sizes]),
        ("repeats with an approach segment / seed_source",
         [f"{sum(e.approach > 0 for e in by[n])} / "
          f"{', '.join(sorted({e.seed_source for e in by[n]})) or '-'}" for n in sizes]),
        ("joint_states received per execution (median)",
         [f"{int(np.median([e.states for e in by[n]]))}" if by[n] else "-" for n in sizes]),
        ("**tool's largest distance from the requested polyline** (FK of joint_states), "
         "median / max over repeats [mm] (aim <= 1 mm)", stat("deviation", 1e3, 3)),
        ("... where the nearest requested pose is more than one pose from a corner, median / "
         "max [mm]", stat("straight", 1e3, 3)),
        ("... the largest distance's nearest requested pose: poses from a corner (median)",
         [f"{int(np.median([e.worst_corner for e in by[n]]))}" if by[n] else "-"
          for n in sizes]),
        ("tool's largest orientation error (against the requested one), median / max [mrad]",
         stat("orientation", 1e3, 3)),
        ("final joint_states - trajectory's last point, max over joints: median / max [rad]",
         stat("final_joint", 1.0, 2)),
        ("final tool position - last requested position, median / max [mm]",
         stat("final_tool", 1e3, 3)),
    ]
    return [f"| {label} | " + " | ".join(cells) + " |" for label, cells in rows]


def report(starts: Sequence[StartRun], loop: LoopRun | None, settings: "Settings",
           command: str, domain: int, load: tuple[str, str], started: str,
           notes: Sequence[str]) -> str:
    import numba
    out = ["# The robot in the loop (issue 21): first start, Path to controller, tracking", "",
           "Generated by:", "", f"    {command}", "",
           f"- {started}; {machine_line()}, numba {numba.__version__} "
           f"({platform.python_implementation()}); load average (1 min) {load[0]} at the start, "
           f"{load[1]} at the end",
           f"- ROS_DOMAIN_ID={domain}, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; the node "
           f"`python -m pso_ik_ros.node --ros-args {' '.join(NODE_ARGS)}` ({ROBOT}, default "
           "preset), the mock controller `python -m pso_ik_ros.mock_controller`, and this "
           "bench's client node in a thread of its own (reception times taken in its callbacks)",
           "- The machine is shared: wall-clock figures vary between runs (by up to 2x), "
           "medians are quoted; the load averages above say how busy it was (2 cores: above 2 "
           "the bench shared them with other work).", ""]
    if starts:
        out += ["## 1. First start through the node", "",
                "Times in seconds from just before the node's process was spawned. "
                "\"service ready\": `~/solve_ik` discovered by the client; \"first solve\": "
                "the first *successful* `~/solve_ik` answer for the home pose received "
                f"(tries of {SOLVE_TRY:g} s each, sent again when unanswered); \"first Path\": "
                f"a {LINE_POSES}-pose line at home ({LINE_LENGTH * 1e3:g} mm along y) "
                "published right after that solve, its PathStatus received (the node has no "
                "joint_states here: it starts from mid-range, with an approach segment); "
                "\"log\" columns: the time stamps of the node's own log lines.", "",
                "| start | service ready | \"serving\" (log) | first solve answered | "
                "solve tries (max) | first Path status | publish -> status | Path waited "
                "for 'paths' [s] | all background stages ready (log) |",
                "|---|---|---|---|---|---|---|---|---|", *start_rows(starts), ""]
        for run in starts:
            if run.cache == "cold" and run.kernel_lines:
                out += ["The cold run's `pso_ik.kernels` log lines (\"still compiling\" "
                        "ticks left out), with their times from process start:", "",
                        "| t [s] | line |", "|---|---|"]
                out += [f"| {t:.1f} | {text.replace('|', '/')} |" for t, text in
                        run.kernel_lines]
                out += [""]
                break
        warm = [r.summary for r in starts if r.cache == "warm"]
        if warm:
            out += [f"Warm runs' first kernels line: {warm[0]}", ""]
    if loop is not None:
        sizes = settings.poses
        out += ["## 2. Path published -> controller goal accepted, and 3. tracking", "",
                "The node with `-p execute:=true` beside the mock controller (SIA20D, starting "
                "at home). Per repeat: the latest `/joint_states`, FK of it, the paper's square "
                f"(`square_path(start, side={settings.side:g}, points_per_side=poses // 4)`) "
                "beginning there, published on `/pso_ik/path`; on odd repeats the same square "
                "backwards, built to begin where the arm is, so the arm comes back (no "
                "approach segment is needed; the table says whether one was made). Timed from "
                "`publish()`: the first `action_msgs/GoalStatusArray` on "
                f"`{CONTROLLER_ACTION}/_action/status` holding a goal id not seen before, "
                "ACCEPTED or EXECUTING, as received in this process; beside it the goal's "
                "`goal_info.stamp` (set by the controller's action server at acceptance) "
                "against `time.time()` at publishing (one system clock, one machine). p90 is "
                f"numpy's linear interpolation over {settings.repeats} repeats. Tracking: FK "
                "of every `/joint_states` (the mock publishes at 100 Hz) received between "
                "publishing and the PathStatus (sent once the controller's result is in), "
                "against the polyline of the requested positions; the final state is the "
                f"latest `/joint_states` {SETTLE:g} s after the PathStatus. Two uncounted "
                f"{LINE_POSES}-pose lines ({WARMUP_LINE * 1e3:g} mm, out and back) come first.",
                "", "| figure | " + " | ".join(f"{n} poses" for n in sizes) + " |",
                "|---|" + "---|" * len(sizes), *loop_rows(loop.executions, sizes), ""]
        for n in sizes:
            values = [f"{e.accepted * 1e3:.0f}" for e in loop.executions if e.poses == n]
            if values:
                out += [f"- {n} poses, accepted per repeat [ms]: {', '.join(values)}"]
        out += [""]
        if loop.problem:
            out += ["Problem: " + loop.problem.splitlines()[0], "", "```",
                    *loop.problem.splitlines()[1:], "```", ""]
    for run in starts:
        if run.problem:
            out += [f"Problem ({run.cache} start): " + run.problem.splitlines()[0], "", "```",
                    *run.problem.splitlines()[1:], "```", ""]
    out += [f"- {n}" for n in notes]
    return "\n".join(out).rstrip() + "\n"


# =============================================================================== CLI


@dataclass(frozen=True)
class Settings:
    """What one run does: start counts, square sizes [poses], repeats, the square's side [m]."""

    cold: int = 1
    warm: int = 3
    poses: tuple = (100, 2000)
    repeats: int = 8
    side: float = SIDE


def measure(settings: Settings, domain: int | None = None, log_dir: str | None = None):
    """Everything: (starts, loop or None, domain, notes). ``domain`` None: chosen here."""
    from ..core import load_robot
    robot = load_robot(ROBOT)
    robot.fk(robot.home)                        # this process's kernels, before any child
    log_dir = log_dir or tempfile.mkdtemp(prefix="pso_ik_loop_")
    notes: list = []
    client = open_client(domain, notes)
    domain = client.domain
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    progress(f"ROS_DOMAIN_ID={domain}, loopback; child logs in {log_dir}")
    starts: list = []
    loop = None
    try:
        for cache, count in (("cold", settings.cold), ("warm", settings.warm)):
            for i in range(count):
                progress(f"start {cache} {i + 1}/{count}")
                starts.append(first_start(client, robot, cache, domain, log_dir, i))
                s = starts[-1]
                progress(f"start {cache} {i + 1}/{count}: ready {s.ready:.2f} s, first solve "
                         f"{s.first_solve:.2f} s, first Path {s.path:.2f} s, stages "
                         f"{s.stages_ready:.2f} s" + (f"; {s.problem.splitlines()[0]}"
                                                     if s.problem else ""))
            compiled = [s for s in starts if s.cache == "warm"
                        and s.summary.startswith("compiled ")]
            if cache == "warm" and compiled:
                notes.append(f"{len(compiled)} warm start(s) compiled kernels (the shared "
                             f"cache was not current): {compiled[0].summary}")
        if settings.poses and settings.repeats:
            loop = path_loop(client, robot, settings.poses, settings.repeats, settings.side,
                             domain, log_dir)
    finally:
        client.close()
    return starts, loop, domain, notes


def failed(starts: Sequence[StartRun], loop: LoopRun | None) -> bool:
    return any(s.problem for s in starts) or (loop is not None and (
        bool(loop.problem) or not all(e.executed for e in loop.warmup + loop.executions)))


def command_line(args: Sequence[str]) -> str:
    """The command as typed (the console script, else ``python -m pso_ik_ros.bench``)."""
    prog = sys.argv[0] if os.path.basename(sys.argv[0]) == "pso-ik-bench" else \
        "python -m pso_ik_ros.bench"
    return " ".join([prog, "loop", *map(shlex.quote, args)])


def _sizes(text: str) -> tuple:
    sizes = tuple(int(v) for v in text.split(",") if v.strip())
    if any(n < 4 for n in sizes):
        raise argparse.ArgumentTypeError("each size must be >= 4 poses (4 sides)")
    return sizes


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog="pso-ik-bench loop",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--cold", type=int, default=1, help="cold starts (0: none)")
    parser.add_argument("--warm", type=int, default=3, help="warm starts (0: none)")
    parser.add_argument("--poses", type=_sizes, default=(100, 2000),
                        help="square sizes, comma-separated (poses // 4 per side)")
    parser.add_argument("--repeats", type=int, default=8, help="executions per size")
    parser.add_argument("--side", type=float, default=SIDE, help="the square's side [m]")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID (default: a free one derived from the pid)")
    parser.add_argument("--output", default="", help="also write the report here")
    args = parser.parse_args(args_list)
    if min(args.cold, args.warm, args.repeats) < 0 or not args.side > 0:
        parser.error("--cold, --warm, --repeats must be >= 0 and --side > 0")
    settings = Settings(args.cold, args.warm, args.poses, args.repeats, args.side)
    started = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    load_start = load_average()
    starts, loop, domain, notes = measure(settings, args.domain_id)
    text = report(starts, loop, settings, command_line(args_list), domain,
                  (load_start, load_average()), started, notes)
    emit(text, args.output)
    if args.output:
        progress(f"wrote {Path(args.output)}")
    return 1 if failed(starts, loop) else 0


if __name__ == "__main__":
    sys.exit(main())
