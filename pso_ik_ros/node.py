"""ROS 2 node ``pso_ik``: the core solver behind a SolveIK service and a Path -> JointTrajectory
topic pair. A thin adapter: all mathematics is in :mod:`pso_ik_ros.core`."""
from __future__ import annotations

import dataclasses
import sys
import threading
import traceback

import numpy as np
import rclpy
from nav_msgs.msg import Path
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from trajectory_msgs.msg import JointTrajectory

from pso_ik_interfaces.msg import PathStatus
from pso_ik_interfaces.srv import SolveIK

from .conversions import joint_state, joint_trajectory, pose_to_matrix, time_to_seconds
from .core import (ConfigError, IkSolver, PsoParams, peak_velocity_ratio, robot_from_params,
                   velocity_limited_times)
from .core.robot import flat_parameters

# robot.* parameters, as in config/<robot>.yaml (metres, radians, rad/s)
ROBOT_PARAMETERS = {
    "robot.name": Parameter.Type.STRING,
    "robot.base_frame": Parameter.Type.STRING,
    "robot.tool_frame": Parameter.Type.STRING,
    "robot.joint_names": Parameter.Type.STRING_ARRAY,
    "robot.dh.d": Parameter.Type.DOUBLE_ARRAY,
    "robot.dh.a": Parameter.Type.DOUBLE_ARRAY,
    "robot.dh.alpha": Parameter.Type.DOUBLE_ARRAY,
    "robot.dh.theta_offset": Parameter.Type.DOUBLE_ARRAY,
    "robot.lower": Parameter.Type.DOUBLE_ARRAY,
    "robot.upper": Parameter.Type.DOUBLE_ARRAY,
    "robot.max_velocity": Parameter.Type.DOUBLE_ARRAY,
    "robot.home": Parameter.Type.DOUBLE_ARRAY,
    "robot.tool_xyz": Parameter.Type.DOUBLE_ARRAY,
    "robot.tool_rpy": Parameter.Type.DOUBLE_ARRAY,
}
_PARAMETER_TYPES = {int: Parameter.Type.INTEGER, float: Parameter.Type.DOUBLE,
                    str: Parameter.Type.STRING, bool: Parameter.Type.BOOL}
# Node settings: name -> (default, description)
SETTINGS = {
    "robot_config": ("sia20d", "built-in robot or YAML path; robot.* parameters override it, "
                               "and replace it when they include robot.joint_names"),
    "position_tolerance": (1e-4, "success threshold on the position error [m]"),
    "orientation_tolerance": (1e-3, "success threshold on the orientation error [rad]"),
    "quaternion_norm_tolerance": (0.05, "quaternions within this of unit norm are normalised"),
    "max_path_poses": (2000, "longer Paths are refused"),
    "allow_partial_path": (False, "publish the solved prefix of a Path that fails part way"),
    "velocity_scaling": (1.0, "fraction (0, 1] of robot.max_velocity used to time trajectories"),
    "start_time": (0.5, "time_from_start of the first trajectory point [s]"),
    "rng_seed": (-1, "random seed of the swarm; -1 draws one"),
}


class StartupError(RuntimeError):
    """A parameter the node cannot start with; the message names it."""


class PsoIkNode(Node):
    """Serves ``~/solve_ik`` (SolveIK), turns ``~/path`` (nav_msgs/Path) into
    ``~/joint_trajectory`` (trajectory_msgs/JointTrajectory) and ``~/path_status`` (PathStatus)."""

    def __init__(self, **kwargs):
        super().__init__("pso_ik", **kwargs)
        self.settings = {name: self._declare(name, default, text)
                         for name, (default, text) in SETTINGS.items()}
        self._check_settings()
        self.robot = self._load_robot()
        self.params = self._load_pso_params()
        seed = self.settings["rng_seed"]
        rng = np.random.default_rng(None if seed < 0 else seed)
        tolerances = dict(position_tolerance=self.settings["position_tolerance"],
                          orientation_tolerance=self.settings["orientation_tolerance"])
        # One solver per callback group: a numpy Generator must not be shared across threads.
        service_rng, path_rng = rng.spawn(2)
        self._service_solver = IkSolver(self.robot, self.params, service_rng, **tolerances)
        self._path_solver = IkSolver(self.robot, self.params, path_rng, **tolerances)
        self._last_solution = None
        self._lock = threading.Lock()

        self.create_service(SolveIK, "~/solve_ik", self._on_solve_ik,
                            callback_group=MutuallyExclusiveCallbackGroup())
        self.create_subscription(Path, "~/path", self._on_path, 10,
                                 callback_group=MutuallyExclusiveCallbackGroup())
        self._trajectory_pub = self.create_publisher(JointTrajectory, "~/joint_trajectory", 10)
        self._status_pub = self.create_publisher(PathStatus, "~/path_status", 10)
        self.get_logger().info(
            f"serving {self.robot.name} ({self.robot.dof} joints, base frame "
            f"'{self.robot.base_frame}'), PSO preset '{self.get_parameter('pso.preset').value}', "
            f"tolerances {tolerances['position_tolerance']:g} m / "
            f"{tolerances['orientation_tolerance']:g} rad")

    # ---------------------------------------------------------------- parameters

    def _declare(self, name, default, description="", read_only=True):
        descriptor = ParameterDescriptor(description=description, read_only=read_only)
        try:
            return self.declare_parameter(name, default, descriptor).value
        except Exception as exc:  # rclpy raises several types; all mean "bad parameter"
            kind = default.name.lower() if isinstance(default, Parameter.Type) else \
                type(default).__name__
            raise StartupError(f"parameter {name}: {exc} (expected type {kind}; write "
                               "floats with a decimal point, e.g. 0.0)") from exc

    def _check_settings(self):
        s = self.settings
        positive = ("position_tolerance", "orientation_tolerance", "quaternion_norm_tolerance",
                    "max_path_poses")
        for name in positive:
            if not s[name] > 0:
                raise StartupError(f"parameter {name} must be > 0, got {s[name]}")
        if not 0 < s["velocity_scaling"] <= 1:
            raise StartupError(f"parameter velocity_scaling must be in (0, 1], got "
                               f"{s['velocity_scaling']}")
        if s["start_time"] < 0:
            raise StartupError(f"parameter start_time must be >= 0 s, got {s['start_time']}")

    def _load_robot(self):
        given = {name: self._declare(name, kind, "robot model (see config/sia20d.yaml)")
                 for name, kind in ROBOT_PARAMETERS.items()}
        given = {name: value for name, value in given.items() if value is not None}
        try:
            if "robot.joint_names" in given:   # the parameters describe a whole robot
                robot = robot_from_params(given, source="parameters")
            else:                              # robot_config, with any robot.* set on top
                base = flat_parameters(self.settings["robot_config"])
                robot = robot_from_params({**base, **given}, source=f"robot_config "
                                          f"{self.settings['robot_config']!r} + parameters")
        except ConfigError as exc:
            raise StartupError(f"robot: {exc}") from exc
        if robot.max_velocity is None:
            raise StartupError("parameter robot.max_velocity is required by the node: it times "
                               "the published trajectories (rad/s, one per joint)")
        return robot

    def _load_pso_params(self):
        preset = self._declare("pso.preset", "default", "PSO preset: 'default' or 'paper'")
        overrides, defaults = {}, PsoParams()
        for field in dataclasses.fields(PsoParams):
            kind = _PARAMETER_TYPES[type(getattr(defaults, field.name))]
            value = self._declare(f"pso.{field.name}", kind, "overrides the preset's value")
            if value is not None:
                overrides[field.name] = value
        try:
            return PsoParams.preset(preset, **overrides)
        except ValueError as exc:
            raise StartupError(f"parameters pso.*: {exc}") from exc

    # ---------------------------------------------------------------- service

    def _seed(self, requested):
        """Requested seed, else the last solution, else mid-range (n,) [rad]."""
        if len(requested):
            return self._service_solver.check_seed(np.asarray(requested, dtype=float))
        with self._lock:
            last = self._last_solution
        return self.robot.mid if last is None else last

    def _on_solve_ik(self, request, response):
        log = self.get_logger()
        try:
            target = pose_to_matrix(request.target, self.settings["quaternion_norm_tolerance"],
                                    what="target")
            seed = self._seed(request.seed)
        except ValueError as exc:
            response.success, response.message = False, f"refused: {exc}"
            log.warning(f"solve_ik {response.message}")
            return response
        try:
            result = self._service_solver.solve(target, seed=seed)
        except Exception as exc:  # never let a request take the node down
            log.error(f"solve_ik failed: {exc}\n{traceback.format_exc()}")
            response.success, response.message = False, f"internal error: {exc}"
            return response
        if result.success:
            with self._lock:
                self._last_solution = result.q
        response.success = result.success
        response.message = (("solved" if result.success else "not solved within tolerance")
                            + f": {result.reason}")
        response.solution = joint_state(self.robot.joint_names, result.q,
                                        self.get_clock().now().to_msg())
        response.position_error = result.position_error
        response.orientation_error = result.orientation_error
        response.generations = result.generations
        response.solve_time = result.solve_time
        report = (f"solve_ik: {response.message}; errors {result.position_error:.3g} m, "
                  f"{result.orientation_error:.3g} rad; {result.generations} generations, "
                  f"{result.solve_time:.3f} s")
        if result.success:     # one severity per call site: rclpy raises on a second one
            log.info(report)
        else:
            log.warning(report)
        return response

    # ---------------------------------------------------------------- path

    def _on_path(self, msg: Path):
        status = PathStatus(poses=len(msg.poses), first_failed_index=-1)
        status.header.stamp = self.get_clock().now().to_msg()
        status.header.frame_id = msg.header.frame_id
        try:
            self._solve_path(msg, status)
        except Exception as exc:  # never let a message take the node down
            self.get_logger().error(f"path failed: {exc}\n{traceback.format_exc()}")
            status.message = f"internal error: {exc}"
        self._status_pub.publish(status)

    def _refuse(self, status, reason):
        status.message = f"refused: {reason}"
        self.get_logger().error(f"path {status.message}")

    def _solve_path(self, msg: Path, status: PathStatus):
        log = self.get_logger()
        frame = msg.header.frame_id
        if frame not in ("", self.robot.base_frame):
            return self._refuse(status, f"header.frame_id '{frame}' is not the robot's base "
                                        f"frame '{self.robot.base_frame}' (no TF lookup here)")
        if not msg.poses:
            return self._refuse(status, "the Path has no poses")
        if len(msg.poses) > self.settings["max_path_poses"]:
            return self._refuse(status, f"the Path has {len(msg.poses)} poses, more than "
                                        f"max_path_poses = {self.settings['max_path_poses']}")
        try:
            targets = [pose_to_matrix(p.pose, self.settings["quaternion_norm_tolerance"],
                                      what=f"poses[{i}].pose") for i, p in enumerate(msg.poses)]
        except ValueError as exc:
            return self._refuse(status, str(exc))
        for i, p in enumerate(msg.poses):
            if p.header.frame_id not in ("", frame, self.robot.base_frame):
                return self._refuse(status, f"poses[{i}].header.frame_id '{p.header.frame_id}'"
                                            f" differs from the Path's '{frame}'")

        with self._lock:
            seed = self.robot.mid if self._last_solution is None else self._last_solution
        solved, results = [], []
        for i, target in enumerate(targets):
            result = self._path_solver.solve(target, seed=seed)
            results.append(result)
            if not result.success:
                status.first_failed_index = i
                log.error(f"path pose {i} of {len(targets)} not solved within tolerance: "
                          f"errors {result.position_error:.3g} m, "
                          f"{result.orientation_error:.3g} rad ({result.reason})")
                break
            solved.append(result.q)
            seed = result.q
        status.solve_time = sum(r.solve_time for r in results)
        status.solved = len(solved)
        status.fraction = len(solved) / len(targets)
        if solved:
            status.max_position_error = max(r.position_error for r in results[:len(solved)])
            status.max_orientation_error = max(r.orientation_error for r in results[:len(solved)])
            with self._lock:
                self._last_solution = solved[-1]
        complete = len(solved) == len(targets)
        if not solved or not (complete or self.settings["allow_partial_path"]):
            status.message = (f"solved {len(solved)} of {len(targets)} poses; no trajectory "
                              "published (set allow_partial_path to publish the solved prefix)")
            log.error(f"path: {status.message}")
            return
        q = np.array(solved)
        times, timing = self._times(msg, q)
        self._trajectory_pub.publish(joint_trajectory(self.robot.joint_names, q, times,
                                                      self.robot.base_frame))
        status.published = True
        status.message = (f"solved {len(solved)} of {len(targets)} poses in "
                          f"{status.solve_time:.3f} s; published {len(q)} points over "
                          f"{times[-1]:.3f} s ({timing})")
        if complete:
            log.info(f"path: {status.message}")
        else:
            log.warning(f"path: {status.message}")

    def _times(self, msg: Path, q: np.ndarray):
        """time_from_start of each point [s], and how it was chosen."""
        start = self.settings["start_time"]
        stamps = np.array([time_to_seconds(p.header.stamp) for p in msg.poses[:len(q)]])
        vmax = self.robot.max_velocity
        if len(q) > 1 and np.all(np.diff(stamps) > 0):
            times = start + stamps - stamps[0]
            ratio = peak_velocity_ratio(q, times, vmax)
            if ratio > 1.0:
                self.get_logger().warning(
                    f"path: the pose stamps ask for {ratio:.2f}x the joint velocity limits")
            return times, f"from the pose stamps, peak {ratio:.2f} of the velocity limits"
        times = velocity_limited_times(q, vmax, start_time=start,
                                       scaling=self.settings["velocity_scaling"])
        return times, (f"velocity-limited at {self.settings['velocity_scaling']:g} of "
                       "robot.max_velocity")


def main(args=None):
    rclpy.init(args=args)
    try:
        node = PsoIkNode()
    except StartupError as exc:
        rclpy.logging.get_logger("pso_ik").fatal(f"cannot start: {exc}")
        rclpy.try_shutdown()
        sys.exit(1)
    executor = MultiThreadedExecutor(num_threads=3)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
