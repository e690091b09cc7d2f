"""A stand-in for ros2_control's joint_trajectory_controller on mock hardware, for tests and demos.

ros2_control (controller_manager, the C++ joint_trajectory_controller, mock_components) is not
on PyPI and cannot be installed here. This node offers the same interfaces, so that a client
written against it (pso_ik_ros/execution.py) also runs against the real controller:

- action server ``~/follow_joint_trajectory`` (control_msgs/action/FollowJointTrajectory, the
  vendored Jazzy control_msgs, so the type hash is the real one's);
- subscription ``~/joint_trajectory`` (trajectory_msgs/JointTrajectory): replaces the current
  motion;
- publisher ``joint_states`` (sensor_msgs/JointState; a relative name, as
  joint_state_broadcaster's, so a namespace applies), at ``publish_rate``, stamped with the
  node clock.

With the default node name ``joint_trajectory_controller`` the action is
``/joint_trajectory_controller/follow_joint_trajectory``, as a controller of that name spawned by
controller_manager offers it.

What it does, as the real controller does: interpolates between points (quintic when positions,
velocities and accelerations are given, cubic with positions and velocities, linear with
positions only), from the state at acceptance to the first point when that point's
time_from_start is > 0; starts at header.stamp (now when zero); holds the last point at the end;
reorders a goal's joint_names (a permutation of ``joints``); a new goal or topic trajectory
preempts the running goal; a cancel holds the current position (velocity zero); feedback
(desired, actual, error) at ``action_monitor_rate``. The "hardware" is perfect and one cycle
late, as mock_components' GenericSystem: the state read at a cycle is the command written at the
cycle before.

Where it differs, on purpose:

- An invalid goal (unknown or missing joints: INVALID_JOINTS; no points, a wrong number of
  values, a NaN, non-increasing times, a stamped trajectory that ended in the past:
  INVALID_GOAL) is accepted and then aborted with that error_code and an error_string saying
  what is wrong, so that a client sees both. The real controller rejects such goals in its
  goal callback (the client only learns "rejected"; the reason is in the controller's log).
- A preempted goal is aborted (error_code INVALID_GOAL, "Current goal cancelled due to new
  incoming action.", the real controller's words); rclpy cannot mark an executing goal
  canceled without a cancel request, as the real one does.
- A trajectory on ``~/joint_trajectory`` also aborts the running goal (the real controller lets
  the goal run on against the new trajectory).

What it does not do: tolerances (path_tolerance, goal_tolerance, goal_time are ignored: the
mock tracks perfectly), multi_dof_trajectory (refused when it has points), effort, joint limits
(a point outside them is executed, with a warning), ``~/controller_state``, the
controller_manager services, partial-joint goals, continuous-joint wrapping.

Parameters (read-only, set at start): ``robot_config`` (a built-in robot or a params file: its
joint names, home and limits), ``joints``, ``initial_positions``, ``publish_rate`` [Hz],
``action_monitor_rate`` [Hz]. Run it with ``ros2 run pso_ik_ros
mock_joint_trajectory_controller`` or ``python -m pso_ik_ros.mock_controller``.
"""
from __future__ import annotations

import math
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np
import rclpy
from control_msgs.action import FollowJointTrajectory
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .core.loading import load_robot
from .core.robot import ConfigError

Result = FollowJointTrajectory.Result
PREEMPTED = "Current goal cancelled due to new incoming action."   # the real controller's words


class GoalError(ValueError):
    """A trajectory the controller refuses; ``code`` is a FollowJointTrajectory error_code."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class Waypoint:
    """One point of a motion, in the controller's joint order: time [ns, node clock], positions
    (n,) [rad], velocities and accelerations (n,) or None where the message gave none."""

    t: int
    q: np.ndarray
    v: np.ndarray | None = None
    a: np.ndarray | None = None


def interpolate(p0: Waypoint, p1: Waypoint, t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions, velocities, accelerations) at time t [ns] between p0 and p1, as
    joint_trajectory_controller: quintic when both have velocities and accelerations, cubic
    when both have velocities, else linear (clamped to [p0.t, p1.t])."""
    h = (p1.t - p0.t) * 1e-9
    if h <= 0.0:
        return p1.q.copy(), _or_zero(p1.v, p1.q), _or_zero(p1.a, p1.q)
    s = min(max((t - p0.t) * 1e-9, 0.0), h) / h            # normalised time in [0, 1]
    dq = p1.q - p0.q
    if p0.v is None or p1.v is None:                         # linear
        return p0.q + s * dq, dq / h, np.zeros_like(dq)
    v0, v1 = p0.v * h, p1.v * h                              # in normalised time
    if p0.a is None or p1.a is None:                         # cubic Hermite
        c2, c3 = 3 * dq - 2 * v0 - v1, -2 * dq + v0 + v1
        return (p0.q + s * (v0 + s * (c2 + s * c3)), (v0 + s * (2 * c2 + 3 * s * c3)) / h,
                (2 * c2 + 6 * s * c3) / h**2)
    # quintic Hermite, as core.timing.sample_quintic
    c2 = 0.5 * p0.a * h**2
    d, e, f = dq - v0 - c2, v1 - v0 - 2 * c2, (p1.a - p0.a) * h**2
    c3, c4, c5 = 10 * d - 4 * e + 0.5 * f, -15 * d + 7 * e - f, 6 * d - 3 * e + 0.5 * f
    return (p0.q + s * (v0 + s * (c2 + s * (c3 + s * (c4 + s * c5)))),
            (v0 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))) / h,
            (2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))) / h**2)


def _or_zero(x, like):
    return np.zeros_like(like) if x is None else x.copy()


@dataclass(frozen=True)
class Motion:
    """A trajectory being executed: ``before`` (the state it starts from, at max(acceptance,
    start)) and its points at absolute times [ns]."""

    before: Waypoint
    points: tuple[Waypoint, ...]

    @property
    def end(self) -> int:
        return self.points[-1].t

    def sample(self, t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, v, a) at time t [ns]: held at ``before`` until it starts, the last point
        (velocity zero) after its end."""
        if t >= self.end:
            last = self.points[-1]
            return last.q.copy(), np.zeros_like(last.q), np.zeros_like(last.q)
        if t <= self.before.t:
            return self.before.q.copy(), np.zeros_like(self.before.q), np.zeros_like(self.before.q)
        times = [p.t for p in self.points]
        i = int(np.searchsorted(times, t, side="right"))    # points[i - 1].t <= t < points[i].t
        if i == 0:                    # before the first point: from the state at acceptance
            first = self.points[0]
            start = Waypoint(self.before.t, self.before.q,
                             None if first.v is None else self.before.v,
                             None if first.a is None else self.before.a)
            return interpolate(start, first, t)
        return interpolate(self.points[i - 1], self.points[i], t)


def parse_trajectory(msg: JointTrajectory, joints: list[str], now: int) -> tuple[int, list]:
    """Check a trajectory against the controller's ``joints``; (start [ns], [(t [ns], q, v, a)])
    in the controller's joint order, or GoalError saying what is wrong."""
    names = list(msg.joint_names)
    unknown = [name for name in names if name not in joints]
    missing = [name for name in joints if name not in names]
    duplicated = sorted({name for name in names if names.count(name) > 1})
    if unknown or missing or duplicated:
        words = []
        if unknown:
            words.append(f"unknown joints {unknown}")
        if missing:
            words.append(f"missing joints {missing}")
        if duplicated:
            words.append(f"joints named twice {duplicated}")
        raise GoalError(Result.INVALID_JOINTS,
                        f"{'; '.join(words)} (the controller's joints: {joints})")
    if not msg.points:
        raise GoalError(Result.INVALID_GOAL, "the trajectory has no points")
    order = [names.index(name) for name in joints]
    n = len(joints)
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    start = stamp if stamp != 0 else now
    rows, previous = [], None
    for i, point in enumerate(msg.points):
        t = point.time_from_start.sec * 1_000_000_000 + point.time_from_start.nanosec
        if t < 0 or (previous is not None and t <= previous):
            before = "" if previous is None else f" (the point before: {previous * 1e-9:.9g} s)"
            raise GoalError(Result.INVALID_GOAL,
                            f"points[{i}].time_from_start = {t * 1e-9:.9g} s: times must be "
                            f"non-negative and increasing{before}")
        previous = t
        values = []
        for field in ("positions", "velocities", "accelerations"):
            x = np.asarray(getattr(point, field), dtype=float)
            if field != "positions" and len(x) == 0:
                values.append(None)
                continue
            if len(x) != n:
                raise GoalError(Result.INVALID_GOAL,
                                f"points[{i}].{field} has {len(x)} values for {n} joints")
            bad = np.flatnonzero(~np.isfinite(x))
            if len(bad):
                raise GoalError(Result.INVALID_GOAL,
                                f"points[{i}].{field}[{bad[0]}] ({names[bad[0]]}) is "
                                f"{x[bad[0]]}: every value must be finite")
            values.append(x[order])
        rows.append((start + t, *values))
    if stamp != 0 and rows[-1][0] < now:
        raise GoalError(Result.INVALID_GOAL,
                        f"the trajectory ended in the past: header.stamp + the last "
                        f"time_from_start is {(now - rows[-1][0]) * 1e-9:.3f} s before now "
                        "(a zero stamp means: start on receipt)")
    return start, rows


class _Goal:
    """A goal being executed: its handle, and its outcome once the control loop decides."""

    def __init__(self, handle):
        self.handle = handle
        self.done = threading.Event()
        self.outcome: tuple[str, int, str] | None = None    # (succeed/abort/canceled, code, text)
        self.last_feedback = 0

    def finish(self, how: str, code: int = Result.SUCCESSFUL, text: str = "") -> None:
        if self.outcome is None:
            self.outcome = (how, code, text)
            self.done.set()


class MockJointTrajectoryController(Node):
    """joint_trajectory_controller + mock hardware for one arm (see the module docstring)."""

    def __init__(self, node_name: str = "joint_trajectory_controller", **kwargs):
        super().__init__(node_name, **kwargs)
        fixed = ParameterDescriptor(read_only=True)
        robot_config = self.declare_parameter("robot_config", "sia20d", fixed).value
        robot = load_robot(robot_config)                     # ConfigError names what is wrong
        self.joints = [str(x) for x in self.declare_parameter(
            "joints", list(robot.joint_names), fixed).value]
        if not self.joints or len(set(self.joints)) != len(self.joints):
            raise ConfigError(f"joints must be distinct names, got {self.joints}")
        home = robot.home if robot.home is not None else robot.mid
        by_name = dict(zip(robot.joint_names, home))
        self.lower = np.array([dict(zip(robot.joint_names, robot.lower)).get(j, -np.inf)
                               for j in self.joints])
        self.upper = np.array([dict(zip(robot.joint_names, robot.upper)).get(j, np.inf)
                               for j in self.joints])
        initial = self.declare_parameter(
            "initial_positions", [float(by_name.get(j, 0.0)) for j in self.joints], fixed).value
        initial = np.asarray(initial, dtype=float)
        if initial.shape != (len(self.joints),) or not np.all(np.isfinite(initial)):
            raise ConfigError(f"initial_positions must be {len(self.joints)} finite values "
                              f"(one per joint of {self.joints}), got {list(initial)}")
        rate = float(self.declare_parameter("publish_rate", 100.0, fixed).value)
        monitor_rate = float(self.declare_parameter("action_monitor_rate", 20.0, fixed).value)
        if not (math.isfinite(rate) and rate > 0 and math.isfinite(monitor_rate)
                and monitor_rate > 0):
            raise ConfigError(f"publish_rate ({rate}) and action_monitor_rate ({monitor_rate}) "
                              "must be positive [Hz]")
        self._monitor_period = int(1e9 / monitor_rate)

        self._lock = threading.Lock()
        zeros = np.zeros(len(self.joints))
        self._state = (initial.copy(), zeros.copy(), zeros.copy())       # what the hardware reads
        self._command = (initial.copy(), zeros.copy(), zeros.copy())     # what was written last
        self._motion: Motion | None = None
        self._goal: _Goal | None = None
        self._stopping = False

        reentrant = ReentrantCallbackGroup()
        self._action = ActionServer(
            self, FollowJointTrajectory, "~/follow_joint_trajectory",
            execute_callback=self._execute, goal_callback=self._on_goal,
            cancel_callback=self._on_cancel, callback_group=reentrant)
        self.create_subscription(JointTrajectory, "~/joint_trajectory", self._on_topic, 10,
                                 callback_group=reentrant)
        self._joint_states = self.create_publisher(JointState, "joint_states", 10)
        self.create_timer(1.0 / rate, self._update,
                          callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info(
            f"mock joint_trajectory_controller for {self.joints} (robot_config "
            f"{robot_config!r}) at {rate:g} Hz, initial positions "
            f"{np.round(initial, 4).tolist()}; "
            f"action {self._action_name()}, joint_states on "
            f"{self._joint_states.topic_name}")

    def _action_name(self) -> str:
        return self.resolve_service_name("~/follow_joint_trajectory", only_expand=True)

    def _now(self) -> int:
        return self.get_clock().now().nanoseconds

    # --- the control loop ---------------------------------------------------------------------

    def _update(self) -> None:
        """One cycle: the hardware reads the last command, the trajectory is sampled at now and
        written, joint_states and feedback go out, a goal at its end succeeds."""
        try:
            with self._lock:
                now = self._now()
                self._state = self._command
                if self._motion is not None:
                    self._command = self._motion.sample(now)
                self._publish_state(now)
                goal = self._goal
                if goal is not None and self._motion is not None:
                    if now - goal.last_feedback >= self._monitor_period:
                        goal.last_feedback = now
                        self._publish_feedback(goal, now)
                motion = self._motion
                if motion is not None and now >= motion.end \
                        and np.array_equal(self._state[0], motion.points[-1].q):
                    self._motion = None                      # holding the last point
                    if goal is not None:
                        goal.finish("succeed")
                        self._goal = None
                        self.get_logger().info("goal succeeded: at the last point")
        except Exception as exc:  # noqa: BLE001 - the loop must go on
            self.get_logger().error(f"control cycle failed: {type(exc).__name__}: {exc}")

    def _publish_state(self, now: int) -> None:
        q, v, _ = self._state
        msg = JointState(name=self.joints, position=q.tolist(), velocity=v.tolist())
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
        self._joint_states.publish(msg)

    def _publish_feedback(self, goal: _Goal, now: int) -> None:
        feedback = FollowJointTrajectory.Feedback(joint_names=self.joints)
        feedback.header.stamp.sec, feedback.header.stamp.nanosec = divmod(now, 1_000_000_000)
        since = max(0, now - self._motion.before.t)
        points = []
        for q, v, a in (self._command, self._state,
                        tuple(x - y for x, y in zip(self._command, self._state))):
            point = JointTrajectoryPoint(positions=q.tolist(), velocities=v.tolist(),
                                         accelerations=a.tolist())
            point.time_from_start.sec, point.time_from_start.nanosec = divmod(since,
                                                                              1_000_000_000)
            points.append(point)
        feedback.desired, feedback.actual, feedback.error = points
        goal.handle.publish_feedback(feedback)

    def _hold(self) -> None:
        """Stop where the arm is: hold the current state, velocity zero (lock held)."""
        q = self._state[0].copy()
        zeros = np.zeros_like(q)
        self._command = (q, zeros, zeros.copy())
        self._motion = None

    def _start(self, start: int, rows: list, now: int) -> Motion:
        """Replace the current motion by one through ``rows`` that starts at ``start`` [ns]
        from the current command (lock held)."""
        q, v, a = self._command
        points = tuple(Waypoint(t, q_, v_, a_) for t, q_, v_, a_ in rows)
        self._motion = Motion(Waypoint(max(now, start), q.copy(), v.copy(), a.copy()), points)
        outside = [self.joints[j] for j in range(len(self.joints))
                   if any(not (self.lower[j] <= p.q[j] <= self.upper[j]) for p in points)]
        if outside:
            self.get_logger().warning(f"the trajectory leaves the joint limits of {outside} "
                                      "(executed anyway, as the real controller does)")
        return self._motion

    # --- the action and the topic -------------------------------------------------------------

    def _on_goal(self, goal_request) -> GoalResponse:
        trajectory = goal_request.trajectory
        self.get_logger().info(f"goal received: {len(trajectory.points)} points for "
                               f"{list(trajectory.joint_names)} (checked on execution)")
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle) -> CancelResponse:
        with self._lock:
            goal = self._goal
            if goal is not None and goal.handle is goal_handle:
                self._hold()
                goal.finish("canceled")
                self._goal = None
                self.get_logger().info("goal canceled: holding position "
                                       f"{np.round(self._command[0], 4).tolist()}")
        return CancelResponse.ACCEPT

    def _execute(self, goal_handle):
        """Check the goal, preempt the running one, then wait until the control loop, a cancel,
        a preemption or shutdown decides (this callback's executor thread waits)."""
        goal = _Goal(goal_handle)
        try:
            with self._lock:
                now = self._now()
                start, rows = parse_trajectory(goal_handle.request.trajectory, self.joints, now)
                if goal_handle.request.multi_dof_trajectory.points:
                    raise GoalError(Result.INVALID_GOAL,
                                    "multi_dof_trajectory is not supported (it has points)")
                if self._stopping:
                    raise GoalError(Result.INVALID_GOAL, "the controller is shutting down")
                if self._goal is not None:
                    self._goal.finish("abort", Result.INVALID_GOAL, PREEMPTED)
                    self.get_logger().info("running goal preempted by a new one")
                motion = self._start(start, rows, now)
                self._goal = goal
                self.get_logger().info(
                    f"executing {len(rows)} points over {(motion.end - now) * 1e-9:.3f} s")
        except GoalError as exc:
            self.get_logger().error(f"goal aborted: {exc}")
            goal.finish("abort", exc.code, str(exc))
        except Exception as exc:  # noqa: BLE001 - a bad message must not end the node
            self.get_logger().error(f"goal aborted: {type(exc).__name__}: {exc}")
            goal.finish("abort", Result.INVALID_GOAL, f"{type(exc).__name__}: {exc}")
        while not goal.done.wait(0.1):
            if not rclpy.ok():
                goal.finish("abort", Result.INVALID_GOAL, "the controller is shutting down")
        how, code, text = goal.outcome
        if how == "canceled":
            # the server marks the goal CANCELING only after our cancel callback has returned
            for _ in range(200):
                if goal_handle.is_cancel_requested:
                    break
                time.sleep(0.005)
        try:
            if how == "succeed":
                goal_handle.succeed()
            elif how == "canceled" and goal_handle.is_cancel_requested:
                goal_handle.canceled()
            else:
                goal_handle.abort()
        except Exception as exc:  # noqa: BLE001 - e.g. a goal that is no longer active
            self.get_logger().warning(f"could not set the goal's state ({how}): {exc}")
        return Result(error_code=code, error_string=text)

    def _on_topic(self, msg: JointTrajectory) -> None:
        try:
            with self._lock:
                now = self._now()
                start, rows = parse_trajectory(msg, self.joints, now)
                if self._goal is not None:
                    self._goal.finish("abort", Result.INVALID_GOAL,
                                      "preempted by a trajectory on ~/joint_trajectory")
                    self._goal = None
                self._start(start, rows, now)
            self.get_logger().info(f"executing {len(rows)} points from ~/joint_trajectory")
        except GoalError as exc:
            self.get_logger().error(f"trajectory on ~/joint_trajectory ignored: {exc}")
        except Exception as exc:  # noqa: BLE001
            self.get_logger().error(f"trajectory on ~/joint_trajectory ignored: "
                                    f"{type(exc).__name__}: {exc}")

    def stop(self) -> None:
        """Abort the running goal (shutdown) so that its waiting callback returns."""
        with self._lock:
            self._stopping = True
            if self._goal is not None:
                self._goal.finish("abort", Result.INVALID_GOAL, "the controller is shutting down")
                self._goal = None


def main(args=None) -> int:
    rclpy.init(args=args)
    try:
        node = MockJointTrajectoryController()
    except ConfigError as exc:
        rclpy.logging.get_logger("joint_trajectory_controller").fatal(f"cannot start: {exc}")
        rclpy.try_shutdown()
        return 1
    executor = MultiThreadedExecutor(num_threads=8)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.stop()
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
