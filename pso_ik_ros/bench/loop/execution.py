"""2. Path published -> controller goal accepted, and 3. tracking: the node with execute:=true
beside the mock controller, squares out and back, each execution measured from its publishing
to the controller's goal, the trajectory, the PathStatus, and the FK of every joint_states."""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from ..common import progress, tail
from .client import LoopClient, child_environment, home_request, wait_until
from .settings import LINE_POSES, NODE_ARGS, PATH_TIMEOUT, SETTLE, WARMUP_LINE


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
    from ...core import square_path
    forward = square_path(start, side=side, points_per_side=poses // 4)
    if not backward:
        return forward
    origin = start.copy()
    origin[:3, 3] -= forward[-1, :3, 3] - start[:3, 3]       # the forward square's last step
    return square_path(origin, side=side, points_per_side=poses // 4)[::-1]


def execute_path(client: LoopClient, robot, targets: np.ndarray, label: str,
                 alive: Callable[[], bool]) -> Execution:
    """Publish ``targets`` as a Path and measure one execution (see the module docstring)."""
    from ...conversions import path_message
    from ...core import pose_errors
    from ...core.paths import polyline_distance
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
    time.sleep(SETTLE)                                      # the arm at rest, its state in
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
    from ...core import line_path
    from ...launching import ChildProcess, NodeProcess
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
                + tail(p.log(), 15) for name, p in processes.items())
    return result
