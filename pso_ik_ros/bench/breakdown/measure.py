"""The run: start the mock controller and the node, then per Path length alternate a
``~/plan_path`` call over DDS (its stages from the node's debug log) with the same stages in this
process; stop."""
from __future__ import annotations

import gc
import os
import re
import time
from dataclasses import dataclass, field

import numpy as np

from ..common import SQUARE, tail
from ..loop.start import log_lines

NODE_NAME = "pso_ik_breakdown"
READY_TIMEOUT = 120.0          # [s] for the node's service and its first joint_states
CALL_TIMEOUT = 600.0           # [s] a 5000-pose call on a loaded machine
LOG_TIMEOUT = 10.0             # [s] for the node's log lines of a call after its answer
WARMUP_CALLS = 2               # uncounted calls of the shortest Path (the background kernels)
# [s] a spin waits at most: it returns as soon as the answer is in (a short one would poll,
# taking CPU from the node on a machine of few cores)
SPIN_TIMEOUT = 0.1
# path_pipeline.PathStages.text, logged after the answer
STAGES = re.compile(r"^path stages \[ms\]: (?P<stages>.*); rng (?P<rng>\d+); "
                    r"entered (?P<entered>[0-9.]+) s, answered (?P<answered>[0-9.]+) s")
MARKERS = re.compile(r"^path markers published: .* in ([0-9.]+) ms$")


@dataclass
class NodeCall:
    """One ~/plan_path call; wall times [s, epoch] (time.time here, the log's stamps there)."""

    sent: float
    received: float
    round_trip: float                       # [s], time.perf_counter here
    entered: float = float("nan")           # the node's callback began (its "path stages")
    answered: float = float("nan")          # ... and ended
    stages: dict = field(default_factory=dict)     # name -> [s]
    markers: float = float("nan")           # [s] building and publishing them, after the answer
    solved: int = 0
    points: int = 0
    seed_source: str = ""


@dataclass
class LocalCall:
    """The same stages in this process [s]."""

    stages: dict = field(default_factory=dict)
    solved: int = 0


@dataclass
class SizeRun:
    poses: int
    node: list = field(default_factory=list)       # NodeCall
    local: list = field(default_factory=list)      # LocalCall


@dataclass
class Result:
    sizes: list = field(default_factory=list)      # SizeRun
    notes: list = field(default_factory=list)
    died: bool = False
    executor: str = "events"


class NodeLog:
    """The node's log file, read on: its parsed lines since the last read."""

    def __init__(self, path: str):
        self.path, self._offset = path, 0
        self.lines: list[tuple[float, str]] = []

    def read(self) -> None:
        with open(self.path) as f:
            f.seek(self._offset)
            text = f.read()
        end = text.rfind("\n") + 1                 # a line being written is read next time
        self._offset += len(text[:end].encode())
        self.lines += [(stamp, line) for stamp, _, line in log_lines(text[:end])]

    def take(self, pattern: re.Pattern, timeout: float):
        """(time, match) of the first unread line matching ``pattern`` (lines before it are
        dropped), waiting up to ``timeout`` [s]; None if none came."""
        deadline = time.monotonic() + timeout
        while True:
            for i, (stamp, text) in enumerate(self.lines):
                m = pattern.match(text)
                if m:
                    del self.lines[:i + 1]
                    return stamp, m
            if time.monotonic() > deadline:
                return None
            time.sleep(0.01)
            self.read()


def parse_stages(text: str) -> dict:
    """'poses 0.81, planning 35.2, ...' -> {name: seconds}."""
    out = {}
    for item in text.split(","):
        name, value = item.strip().rsplit(" ", 1)
        out[name] = float(value) * 1e-3
    return out


def node_args(max_poses: int, executor: str) -> list[str]:
    return ["-r", f"__node:={NODE_NAME}", "-p", "rng_seed:=0", "-p", f"executor:={executor}",
            "-p", f"max_path_poses:={max_poses}", "--log-level", f"{NODE_NAME}:=debug"]


def square_targets(robot, poses: int) -> np.ndarray:
    """The paper's square (side 0.25 m, from the home pose) of ``poses`` poses."""
    from ...core import square_path
    return square_path(robot.fk(robot.home), **{**SQUARE, "points_per_side": poses // 4})


class Local:
    """The node's stages in this process, with the node's parameters and collision model."""

    def __init__(self, robot):
        from ...core.collision_sources import load_collision_model
        from ...params import build_config
        self.robot = robot
        self.config = build_config({})
        self.world = load_collision_model(robot, "sia20d")[0]
        self.rng = np.random.default_rng(1)

    def call(self, request_bytes: bytes, rng: int | None = None) -> LocalCall:
        """The stages of one request; ``rng``: the seed of the node's solver for it (the same
        plan), None: one drawn here."""
        from rclpy.serialization import deserialize_message, serialize_message

        from pso_ik_interfaces.msg import PathStatus
        from pso_ik_interfaces.srv import PlanPath

        from ...conversions import joint_trajectory, poses_to_matrices
        from ...core.planner import PlannerParams, plan_path
        from ...markers import path_markers
        from ...path_pipeline import from_start, path_timing
        from ...serving import make_solver
        robot, config = self.robot, self.config
        out = LocalCall()
        clock = [time.perf_counter()]

        def lap(name):
            now = time.perf_counter()
            out.stages[name] = now - clock[0]
            clock[0] = now

        request = deserialize_message(request_bytes, PlanPath.Request)
        lap("request")
        targets = poses_to_matrices([p.pose for p in request.path.poses],
                                    config["quaternion_norm_tolerance"])
        lap("poses")
        solver = make_solver(robot, config, self.rng.integers(2 ** 63) if rng is None else rng,
                             self.world)
        clock[0] = time.perf_counter()
        plan = plan_path(solver, targets, robot.home,
                         PlannerParams(max_joint_step=config["max_joint_step"],
                                       max_cartesian_deviation=config[
                                           "max_cartesian_deviation"]))
        lap("planning")
        out.solved = len(plan.results)
        q = plan.q
        if not plan.complete:                    # the node answers it without a trajectory
            return out
        timed, _ = path_timing(robot, request.path, q, config, config["start_time"])
        points, timed = from_start(robot.home, None, q, timed)
        lap("timing")
        trajectory = joint_trajectory(robot.joint_names, points, timed.times, robot.base_frame,
                                      timed.velocities, timed.accelerations)
        lap("trajectory")
        response_bytes = serialize_message(PlanPath.Response(status=PathStatus(),
                                                             trajectory=trajectory))
        lap("response")
        path_markers(targets, robot.fk(q), np.ones(len(targets), dtype=bool),
                     robot.base_frame)
        lap("markers")
        # what the client's rclpy adds: the request's serialization, the response's
        # deserialization
        serialize_message(request)
        lap("client_request")
        deserialize_message(response_bytes, PlanPath.Response)
        lap("client_response")
        return out


def run(sizes, repeats: int, domain: int, log_dir: str, progress,
        executor: str = "events") -> Result:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.serialization import serialize_message

    from pso_ik_interfaces.srv import PlanPath

    from ...conversions import path_message
    from ...core import load_robot
    from ...launching import ChildProcess, NodeProcess, answered_once, ros_environment, \
        wait_for
    result = Result(executor=executor)
    robot = load_robot("sia20d")
    env = ros_environment(domain)
    env["RCUTILS_LOGGING_BUFFERED_STREAM"] = "0"
    log_path = os.path.join(log_dir, "node.log")
    controller = ChildProcess("pso_ik_ros.mock_controller", ["--ros-args"], env,
                              os.path.join(log_dir, "controller.log"))
    node = NodeProcess(node_args(max(sizes), executor), env=env, log_path=log_path)
    context = rclpy.Context()
    rclpy.init(args=["--ros-args"], context=context, domain_id=domain)
    client_node = rclpy.create_node("pso_ik_breakdown_client", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(client_node)
    client = client_node.create_client(PlanPath, f"/{NODE_NAME}/plan_path")
    alive = lambda: node.process.poll() is None and controller.process.poll() is None  # noqa

    def spin():
        executor.spin_once(timeout_sec=SPIN_TIMEOUT)

    def call(request) -> tuple:
        sent, t0 = time.time(), time.perf_counter()
        future = client.call_async(request)
        if not wait_for(lambda: future.done() or not alive(), CALL_TIMEOUT, spin) or \
                not future.done():
            raise RuntimeError("no answer from the node")
        return sent, time.time(), time.perf_counter() - t0, future.result()

    try:
        log = NodeLog(log_path)
        if not wait_for(lambda: client.service_is_ready() or not alive(), READY_TIMEOUT, spin) \
                or not alive():
            raise RuntimeError("the node did not come up")
        local = Local(robot)
        warm = PlanPath.Request(path=path_message(square_targets(robot, 100), robot.base_frame))
        if not answered_once(client, lambda: warm, spin):
            raise RuntimeError("the node's ~/plan_path does not answer")
        for _ in range(WARMUP_CALLS):
            call(warm)
            local.call(serialize_message(warm))
        log.read()
        log.lines.clear()
        for poses in sizes:
            size = SizeRun(poses)
            result.sizes.append(size)
            request = PlanPath.Request(path=path_message(square_targets(robot, poses),
                                                         robot.base_frame))
            request_bytes = serialize_message(request)
            # as the node does at its start (node.main): what lives on stays out of the
            # collector's passes, which would otherwise walk it at every large allocation
            gc.collect()
            gc.freeze()
            for k in range(repeats):
                progress(f"breakdown: {poses} poses, call {k + 1} of {repeats}")
                sent, received, round_trip, response = call(request)
                record = NodeCall(sent, received, round_trip, solved=response.status.solved,
                                  points=len(response.trajectory.points),
                                  seed_source=response.status.seed_source)
                markers = log.take(MARKERS, LOG_TIMEOUT)
                stages = log.take(STAGES, LOG_TIMEOUT)
                seed = None
                if stages:
                    m = stages[1]
                    record.entered, record.answered = float(m["entered"]), float(m["answered"])
                    record.stages, seed = parse_stages(m["stages"]), int(m["rng"])
                if markers:
                    record.markers = float(markers[1][1]) * 1e-3
                size.node.append(record)
                size.local.append(local.call(request_bytes, seed))
    except RuntimeError as exc:
        result.notes.append(f"stopped: {exc}")
    finally:
        result.died = not alive()
        if result.died or result.notes:
            result.notes.append("node log tail:\n" + tail(node.log(), 30))
        client_node.destroy_node()
        rclpy.try_shutdown(context=context)
        node.stop()
        controller.stop()
    return result
