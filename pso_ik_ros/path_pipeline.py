"""The one planning pipeline of the ``~/path`` topic, the ``~/plan_path`` service and the
``~/plan_cartesian_path`` action: a Path checked, planned from a start state
(:func:`.core.plan_path`), an approach segment prepended when the first pose's solution is more
than start_tolerance away, timed (the pose stamps, else the joint limits), turned into a
JointTrajectory and, when asked, executed by the controller from a measured state. Every
refusal and outcome goes into a PathStatus with the words the log gives.
"""
from __future__ import annotations

import dataclasses
import threading
import time
from typing import Callable

import numpy as np
from nav_msgs.msg import Path

from pso_ik_interfaces.msg import PathStatus

from .conversions import (joint_trajectory, matrix_to_pose, pose_tolerance_to_msg,
                          poses_to_matrices, time_to_seconds)
from .core import IkSolver, velocity_limited_times
from .core.approach import Approach, plan_approach
from .core.pose_tolerance import PoseTolerance
from .core.planner import PlanAborted, PlannerParams, plan_path
from .core.timing import TimedPath, time_from_stamps, time_within_deviation
from .execution import NOT_SENT_START, ExecutionResult
from .markers import path_markers
from .params import NodeConfig
from .robot_state import FROM_JOINT_STATES, RobotState, Start
from .serving import Planned, Serving

# builtin_interfaces/Duration holds int32 seconds: a longer time_from_start would wrap negative.
MAX_TIME_FROM_START = 2.0 ** 31 - 1.0
# how a Path's message names its timing method (core.timing.METHODS)
TIMING_WORDS = {"compiled": "TOPP-RA (compiled)", "toppra": "TOPP-RA (toppra)",
                "spline": "our spline"}
# the approach segment is collision-checked at this joint spacing [rad], as the Path's edges
APPROACH_CHECK_STEP = 0.02


class AfterAnswer:
    """Work of one request that waits until its answer is out: the ~/path_markers of a planned
    Path, built and published after the ~/plan_path response was sent (:mod:`.planning`), after
    the ~/path trajectory was published (:mod:`.node`). The pipeline :meth:`add` s a job; the
    caller :meth:`run` s them once, when the answer has gone (or before an execution starts:
    the markers then show the Path while the arm moves). A job that raises is logged, never
    raised into the caller."""

    def __init__(self, log):
        self._log, self._jobs = log, []

    def add(self, what: str, job: Callable[[], None]) -> None:
        self._jobs.append((what, job))

    def run(self) -> None:
        """Run the jobs added so far, in order, each once."""
        jobs, self._jobs = self._jobs, []
        for what, job in jobs:
            try:
                job()
            except Exception as exc:  # noqa: BLE001 - logged, never raised into the executor
                self._log.error(f"{what} failed: {exc!r}")


class PathStages:
    """Wall time [s] of one Path's stages in the node (``time.perf_counter``), for the debug
    line ``path stages [ms]: poses .., planning .., timing .., trajectory .., callback ..;
    rng ..; entered .. s, answered .. s`` that ``pso-ik-bench breakdown`` reads: the poses'
    conversion and checks, ``plan_path``, the approach and timing, the JointTrajectory, the
    whole callback from its first line; the seed of its solver; when the callback began and
    ended (``time.time()``, the system clock [s])."""

    def __init__(self):
        self._last = time.perf_counter()
        self.entered, self.answered = time.time(), float("nan")
        self.rng: int | None = None
        self.seconds: dict[str, float] = {}

    def lap(self, name: str) -> None:
        """The time since the last lap (or skip) goes to stage ``name``."""
        now = time.perf_counter()
        self.seconds[name] = self.seconds.get(name, 0.0) + now - self._last
        self._last = now

    def skip(self) -> None:
        """The time since the last lap goes to no stage (it stays in the callback's)."""
        self._last = time.perf_counter()

    def text(self) -> str:
        """The debug line's text (after ``answered`` was set)."""
        total = self.answered - self.entered
        return (", ".join([*(f"{name} {1e3 * s:.3f}" for name, s in self.seconds.items()),
                           f"callback {1e3 * total:.3f}"])
                + f"; rng {self.rng}; entered {self.entered:.6f} s, answered "
                  f"{self.answered:.6f} s")


def farthest_joint(q: np.ndarray, reference: np.ndarray) -> tuple[int, float]:
    """The joint where q (n,) differs most from ``reference`` (n,), and by how much [rad]."""
    gap = np.abs(np.asarray(q, dtype=float) - reference)
    joint = int(np.argmax(gap))
    return joint, float(gap[joint])


class PathPipeline:
    """Plans and executes Paths for one robot. ``serving()`` gives the snapshot in force;
    ``now()`` a builtin_interfaces/Time; ``wait_for_kernels(stage, what)`` waits for a warm-up
    stage (the words for the message); ``stopping`` is set at shutdown; ``rng`` draws the
    approach's seeds; ``execution`` (:class:`.execution.TrajectoryExecution`) reaches the
    controller."""

    def __init__(self, robot, state: RobotState, serving: Callable[[], Serving], log,
                 markers_pub, now: Callable, wait_for_kernels: Callable[[str, str], str],
                 stopping: threading.Event, rng, execution):
        self.robot, self.state = robot, state
        self._serving, self._log, self._markers_pub, self._now = serving, log, markers_pub, now
        self._wait_for_kernels, self._stopping, self._rng = wait_for_kernels, stopping, rng
        self.execution = execution
        # a robot with several tips: (names, points, velocities, accelerations) of a trajectory
        # of this robot's joints widened to every joint, the others held (DualServer.widen)
        self.widen = None

    def start_of(self, request, config: NodeConfig) -> Start:
        """Where a request starts (its seed, its seed_state, else the current state; see
        :class:`.robot_state.RobotState`); ValueError naming what is wrong with its seed."""
        return self.state.start(request.seed, request.seed_state, config["joint_state_timeout"],
                                self._inside_limits)

    def _inside_limits(self, q) -> np.ndarray:
        return self._serving().service_solver.check_seed(q)

    def seed_of(self, start: Start) -> np.ndarray:
        """The solver's seed of a start (n,) [rad]: a measured state a hair outside a limit
        (an encoder at its stop) is moved onto it."""
        return np.clip(start.q, self.robot.lower, self.robot.upper)

    def path_status(self, msg: Path) -> PathStatus:
        """A fresh PathStatus for a Path: its pose count, stamped now, in its frame."""
        status = PathStatus(poses=len(msg.poses), first_failed_index=-1)
        status.header.stamp = self._now()
        status.header.frame_id = msg.header.frame_id
        return status

    def refuse(self, status, reason):
        """Fill status with a refusal and log it."""
        status.message = f"refused: {reason}"
        self._log.error(f"path {status.message}")

    def execute(self, planned: Planned, status: PathStatus, cancelled, feedback=None) -> None:
        """Send a planned trajectory to controller_action and wait for the controller's answer
        (``cancelled()`` true cancels its goal); fills status.executed and execution_*."""
        log = self._log
        config = self._serving().config

        def start_checked():
            problem = self._start_problem(planned, config)
            return None if problem is None else ExecutionResult(
                False, NOT_SENT_START, f"not executed: {problem}", "not_sent")

        outcome = self.execution.execute(planned.trajectory, feedback=feedback,
                                         cancelled=cancelled,
                                         server_timeout=config["controller_timeout"],
                                         before_send=start_checked)
        status.executed = outcome.executed
        status.execution_error_code = outcome.error_code
        status.execution_message = outcome.message
        if outcome.executed and outcome.error_code == 0:
            self.state.trajectory_ended_at(planned.last)
            log.info(f"path executed: {outcome.message}")
        else:
            log.error(f"path not executed: {outcome.message.removeprefix('not executed: ')}")

    def _start_problem(self, planned: Planned, config: NodeConfig) -> str | None:
        """Why a planned trajectory must not be sent to the controller, or None: the arm's
        state must be measured (fresh joint_states) and within start_tolerance of point 0, as
        MoveIt's trajectory execution checks (else the controller would jump to point 0)."""
        now = self.state.current(config["joint_state_timeout"])
        if now.source != FROM_JOINT_STATES:
            return (f"no joint_states within joint_state_timeout = "
                    f"{config['joint_state_timeout']:g} s: the arm's state is unknown (the "
                    f"trajectory was planned from the {now.source} state)")
        names = list(planned.trajectory.joint_names)     # widened: every joint of a tree
        first = np.asarray(planned.trajectory.points[0].positions)
        first = first[[names.index(j) for j in self.robot.joint_names]]
        joint, gap = farthest_joint(first, now.q)
        if gap > config["start_tolerance"]:
            return (f"the trajectory starts {gap:.4g} rad from the arm's state in "
                    f"{self.robot.joint_names[joint]}, more than start_tolerance = "
                    f"{config['start_tolerance']:g} rad (the arm moved since it was planned)")
        return None

    def plan_message(self, msg: Path, status: PathStatus, config: NodeConfig, solver: IkSolver,
                     start: Start, partial: bool, stop, progress=None,
                     tolerance: PoseTolerance | None = None, *, later: AfterAnswer,
                     stages: PathStages | None = None) -> "Planned | None":
        """The one planning function of the ~/path topic, the ~/plan_path service and the
        ~/plan_cartesian_path action: checks the Path, plans it from ``start`` (the robot's
        state, (n,) [rad]) within ``tolerance`` about every pose (None: the path_tolerance.*
        parameters, the topic's) (:func:`.core.plan_path`), fills ``status`` (with a tolerance,
        the tool poses reached), publishes the markers whenever planning ran (by ``later``, the
        caller running them after its answer), and returns the timed trajectory
        from ``start`` (point 0, at time 0), through an approach segment when the first pose's
        solution is more than start_tolerance away, to the solved points (all of them, or with
        ``partial`` the solved prefix of an incomplete plan), or None. ``stop()`` ends planning
        within one pose (PlanAborted); ``progress(poses)`` reports poses planned; ``stages``
        times the stages (:class:`PathStages`)."""
        log = self._log
        stages = PathStages() if stages is None else stages
        status.seed_source = start.source
        tolerance = config.path_tolerance if tolerance is None else tolerance
        status.tolerance = pose_tolerance_to_msg(tolerance)
        seed = self.seed_of(start)
        frame = msg.header.frame_id
        if frame not in ("", self.robot.base_frame):
            return self.refuse(status, f"header.frame_id '{frame}' is not the robot's base "
                                        f"frame '{self.robot.base_frame}' (no TF lookup here)")
        if not msg.poses:
            return self.refuse(status, "the Path has no poses")
        if len(msg.poses) > config["max_path_poses"]:
            return self.refuse(status, f"the Path has {len(msg.poses)} poses, more than "
                                        f"max_path_poses = {config['max_path_poses']}")
        try:
            target_array = poses_to_matrices([p.pose for p in msg.poses],
                                             config["quaternion_norm_tolerance"])
        except ValueError as exc:
            return self.refuse(status, str(exc))
        for i, p in enumerate(msg.poses):
            if p.header.frame_id not in ("", frame, self.robot.base_frame):
                return self.refuse(status, f"poses[{i}].header.frame_id '{p.header.frame_id}'"
                                            f" differs from the Path's '{frame}'")
        stages.lap("poses")
        params = PlannerParams(max_joint_step=config["max_joint_step"],
                               max_cartesian_deviation=config["max_cartesian_deviation"])
        waited = self._wait_for_kernels("paths", "a Path")
        within = "" if tolerance.exact else (
            f" within position {tolerance.position} m, "
            + (f"cone {tolerance.cone:g} rad" if tolerance.cone else
               f"rotation {tolerance.rotation} rad"))
        log.info(f"path: planning {len(target_array)} poses from the {start.source} state"
                 f"{within}")
        stages.skip()
        try:
            plan = plan_path(solver, target_array, seed, params, stop=stop, progress=progress,
                             tolerance=tolerance)
        except PlanAborted as exc:
            status.first_failed_index = 0
            why = "the node is shutting down" if self._stopping.is_set() else "canceled"
            status.message = f"aborted ({exc}): {why}"
            log.warning(f"path {status.message}")
            return None
        stages.lap("planning")
        results, failed, how = list(plan.results), plan.first_failed_index, plan.reason
        solved = [r.q for r in results]
        if failed >= 0:
            status.first_failed_index = failed
            log.error(f"path pose {failed} of {len(target_array)} not reached within tolerance, "
                      f"max_joint_step, max_cartesian_deviation or clear of collisions: {how}")
        status.solve_time = plan.solve_time
        status.solved = len(solved)
        status.fraction = len(solved) / len(target_array)
        if solved:
            status.max_position_error = max(r.position_error for r in results)
            status.max_orientation_error = max(r.orientation_error for r in results)
        reached = self.robot.fk(np.array(solved)) if solved else np.zeros((0, 4, 4))
        if not tolerance.exact:          # the fixed poses are the requested ones: not repeated
            status.reached = [matrix_to_pose(pose) for pose in reached]
        flags = np.arange(len(target_array)) < len(solved)
        later.add("path markers", lambda: self._publish_markers(target_array, reached, flags))
        complete = len(solved) == len(target_array)
        if not solved or not (complete or partial):
            status.message = (f"solved {len(solved)} of {len(target_array)} poses ({how}); no "
                              "trajectory published (set allow_partial_path to publish the "
                              "solved prefix)")
            log.error(f"path: {status.message}")
            return None
        q = np.array(solved)
        stages.skip()
        try:
            approach = self._approach(start.q, q[0], config, solver)
            begin = config["start_time"] if approach is None else approach.duration
            timed, timing = path_timing(self.robot, msg, q, config, begin, self._log.warning)
            points, timed = from_start(start.q, approach, q, timed)
        except ValueError as exc:                   # core.approach.ApproachRefused included
            return self.refuse(status, str(exc))
        stages.lap("timing")
        names, velocities, accelerations = (self.robot.joint_names, timed.velocities,
                                            timed.accelerations)
        if self.widen is not None:
            names, points, velocities, accelerations = self.widen(points, velocities,
                                                                  accelerations)
        trajectory = joint_trajectory(names, points, timed.times, self.robot.base_frame,
                                      velocities, accelerations)
        stages.lap("trajectory")
        if approach is not None:
            status.approach_max_joint_move = approach.max_joint_move
            status.approach_duration = approach.duration
            timing += (f"; approach from the {start.source} state: largest joint move "
                       f"{approach.max_joint_move:.3f} rad in {approach.duration:.3f} s"
                       + (" around an obstacle" if approach.detour else ""))
        status.published = True
        status.message = (f"solved {len(solved)} of {len(target_array)} poses in "
                          f"{status.solve_time:.3f} s ({how}); {len(points)} points over "
                          f"{timed.times[-1]:.3f} s ({timing}); largest tool deviation "
                          f"{1e3 * plan.max_deviation:.3g} mm{waited}")
        if complete:
            log.info(f"path: {status.message}")
        else:
            log.warning(f"path: {status.message}")
        return Planned(trajectory, q[-1])

    def _publish_markers(self, targets: np.ndarray, reached: np.ndarray,
                         solved: np.ndarray) -> None:
        """~/path_markers of one planned Path (see :func:`.markers.path_markers`)."""
        started = time.perf_counter()
        array = path_markers(targets, reached, solved, self.robot.base_frame)
        self._markers_pub.publish(array)
        self._log.debug(f"path markers published: {len(targets)} poses, "
                        f"{len(array.markers)} markers in "
                        f"{1e3 * (time.perf_counter() - started):.3f} ms")

    def _approach(self, start: np.ndarray, first: np.ndarray, config: NodeConfig,
                  solver: IkSolver) -> "Approach | None":
        """The approach segment from the start state to the first pose's solution (n,) [rad],
        or None when they are within start_tolerance. ValueError naming the distance when the
        approach parameter is false, or why no approach was found (ApproachRefused)."""
        joint, gap = farthest_joint(first, start)
        if gap <= config["start_tolerance"]:
            return None
        if not config["approach"]:
            raise ValueError(f"the first pose's solution is {gap:.4g} rad from the start "
                             f"state in {self.robot.joint_names[joint]}, more than "
                             f"start_tolerance = {config['start_tolerance']:g} rad, and approach "
                             "is false (set it true to prepend an approach segment)")
        if self.robot.max_acceleration is None:
            raise ValueError("an approach segment needs robot.max_acceleration (TOPP-RA times "
                             "it): set it, or start the Path within start_tolerance")
        return plan_approach(self.robot, self.seed_of(Start(start, "")), first,
                             model=solver.collision_checks(True),
                             margin=solver.collision_margin, check_step=APPROACH_CHECK_STEP,
                             timeout=config["approach_timeout"],
                             rng=self._rng.integers(2 ** 63),
                             max_velocity=self.robot.max_velocity,
                             max_acceleration=self.robot.max_acceleration,
                             velocity_scaling=config["velocity_scaling"],
                             acceleration_scaling=config["acceleration_scaling"])


def from_start(start: np.ndarray, approach, q: np.ndarray, timed: TimedPath):
    """The trajectory's points and timing: the start state (n,) at time 0, the approach (which
    ends at q[0] at rest when the path begins; None: none), then the path's points q (N, n)."""
    if approach is not None:
        points = np.vstack([start[None], approach.q[1:], q[1:]])
        times = np.concatenate([approach.times, timed.times[1:]])
        joined = [None if timed.velocities is None else
                  np.vstack([a, p[1:]]) for a, p in ((approach.velocities, timed.velocities),
                                                     (approach.accelerations,
                                                      timed.accelerations))]
    else:
        if timed.times[0] <= 0.0:               # start_time 0: the path starts at once
            points, times = np.vstack([start[None], q[1:]]), timed.times
            return points, dataclasses.replace(timed, times=times)
        points = np.vstack([start[None], q])
        times = np.concatenate([[0.0], timed.times])
        rest = np.zeros((1, q.shape[1]))
        joined = [None if v is None else np.vstack([rest, v])
                  for v in (timed.velocities, timed.accelerations)]
    return points, dataclasses.replace(timed, times=times, velocities=joined[0],
                                       accelerations=joined[1])


def path_timing(robot, msg: Path, q: np.ndarray, config: NodeConfig, start: float,
                warn: Callable[[str], None] = lambda text: None):
    """TimedPath of the solved points q (N, n) [rad] of Path ``msg`` (times [s] from ``start``,
    velocities, accelerations), and how it was chosen: the pose stamps when they strictly
    increase, else the fastest timing within velocity_scaling and acceleration_scaling of the
    robot's limits (velocity only when the robot has no max_acceleration), coming to rest where
    the controller's spline would take the tool more than max_cartesian_deviation off the
    segment between two points' tool positions (a sharp corner). ``warn(text)``: a warning for
    the log. ValueError when the trajectory would outlast a Duration."""
    stamps = np.array([time_to_seconds(p.header.stamp) for p in msg.poses[:len(q)]])
    vmax, amax = robot.max_velocity, robot.max_acceleration
    if len(q) > 1 and np.all(np.diff(stamps) > 0):
        times = start + stamps - stamps[0]
        if times[-1] < MAX_TIME_FROM_START:
            timed = time_from_stamps(q, times, vmax, amax)
            ratio = float(np.nanmax([timed.peak_velocity_ratio,
                                     timed.peak_acceleration_ratio]))
            if ratio > 1.0:
                warn(f"path: the pose stamps ask for {ratio:.2f}x the joint limits")
            return timed, f"from the pose stamps, peak {ratio:.2f} of the limits"
        warn(f"path: the pose stamps span {times[-1]:.6g} s, beyond what a Duration holds; "
            "timed by the limits instead")
    if len(q) > 1 and amax is not None:
        timed, stops = time_within_deviation(
            q, lambda joints: robot.fk(joints)[:, :3, 3],
            config["max_cartesian_deviation"], vmax, amax,
            velocity_scaling=config["velocity_scaling"],
            acceleration_scaling=config["acceleration_scaling"], start_time=start)
        how = (f"{TIMING_WORDS.get(timed.method, timed.method)}, within "
               f"{config['velocity_scaling']:g} of the velocity and "
               f"{config['acceleration_scaling']:g} of the acceleration limits"
               + (f", at rest at {len(stops)} points where the spline would leave the "
                  f"requested segments by more than max_cartesian_deviation"
                  if stops else ""))
    else:
        times = velocity_limited_times(q, vmax, start_time=start,
                                       scaling=config["velocity_scaling"])
        timed = TimedPath(times, None, None, "velocity-limited")
        how = f"velocity-limited at {config['velocity_scaling']:g} of robot.max_velocity"
    if timed.times[-1] >= MAX_TIME_FROM_START:
        raise ValueError(f"the trajectory would last {timed.times[-1]:.6g} s, more than a "
                         "Duration holds (raise velocity_scaling)")
    return timed, how
