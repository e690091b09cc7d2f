"""ROS 2 node ``pso_ik``: the core solver behind a SolveIK service and a Path -> JointTrajectory
topic pair. A thin adapter: all mathematics is in :mod:`pso_ik_ros.core`, every parameter is
described in :mod:`pso_ik_ros.params`."""
from __future__ import annotations

import dataclasses
import functools
import gc
import math
import os
import queue
import signal
import sys
import threading
import time
import traceback
from typing import NamedTuple

import numpy as np
import rclpy
from nav_msgs.msg import Path
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from pso_ik_interfaces.msg import CollisionObject, PathStatus
from pso_ik_interfaces.srv import SolveIK

from .conversions import (collision_object_capsules, joint_state, joint_trajectory,
                          pose_to_matrix, poses_to_matrices, primitive_counts, time_to_seconds)
from .core import (ConfigError, IkSolver, robot_from_params, robot_from_urdf,
                   velocity_limited_times)
from .core.collision import (WORLD, CollisionModel, Element, collision_from_params,
                             collision_from_urdf, srdf_disabled_pairs)
from .core.approach import Approach, plan_approach
from .core.planner import PlanAborted, PlannerParams, plan_path
from .core.solver import COLLISION_REASONS
from .core.timing import TimedPath, time_from_stamps, time_within_deviation
from .core.warmup import STAGES, start_background, warm_up
from .markers import collision_markers, path_markers
from .planning import PlanningServer
from .execution import NOT_SENT_START
from .robot_state import FROM_JOINT_STATES, RobotState, Start
from .core.loading import flat_parameters
from .params import (BY_NAME, SPECS, NodeConfig, ParameterError, build_config, declaration,
                     descriptor)

# Bounded queues: a flood of Paths or requests is dropped by DDS beyond these depths instead of
# growing memory (all clients together should keep at most SERVICE_QUEUE_DEPTH requests waiting).
QUEUE_DEPTH = 10
SERVICE_QUEUE_DEPTH = 100          # requests waiting for the service; more are dropped by DDS
# (a client's own response queue is its QoS depth, 10 by default: a client that keeps more
# requests outstanding than that must create its client with a deeper QoS, or loses answers)
# Paths received while one is being solved wait here (bounded); more are refused with a status.
PATH_QUEUE_DEPTH = 10
# builtin_interfaces/Duration holds int32 seconds: a longer time_from_start would wrap negative.
MAX_TIME_FROM_START = 2.0 ** 31 - 1.0
# How long a thread may hold the interpreter while another waits [s] (Python's default is
# 5 ms): a Path being solved in its thread then delays a service request by a fraction of a
# millisecond at each hand-over, not by 5 ms.
SWITCH_INTERVAL = 2e-4
# ~/collision_markers is published at most this often while the robot moves [s] (at once at
# start-up and on every change of the world objects), when a joint moved more than MARKER_MOVE
MARKER_PERIOD = 0.2
MARKER_MOVE = 1e-3                 # [rad]
# the approach segment is collision-checked at this joint spacing [rad], as the Path's edges
APPROACH_CHECK_STEP = 0.02


class Serving(NamedTuple):
    """The parameters in force, the collision world and the solvers built from them, swapped
    as one value: a request takes it once at its start, so a parameter change or a new world
    object applies from the next request, never half-way through one."""

    config: NodeConfig
    service_solver: IkSolver
    path_solver: IkSolver
    # the robot's collision model with the world objects (None: the robot has no model); the
    # solvers check it when avoid_collisions is true
    world: CollisionModel | None = None


class Planned(NamedTuple):
    """A planned Path: its timed JointTrajectory and the joints of its last point [rad]."""

    trajectory: JointTrajectory
    last: np.ndarray


class StartupError(RuntimeError):
    """A parameter the node cannot start with; the message names it."""


class _InFlight:
    """Counts running callbacks, so that shutdown can wait for them (the executor does not)."""

    def __init__(self):
        self._count, self._idle = 0, threading.Condition()

    def __enter__(self):
        with self._idle:
            self._count += 1

    def __exit__(self, *exc):
        with self._idle:
            self._count -= 1
            self._idle.notify_all()

    def wait_idle(self, timeout: float) -> bool:
        with self._idle:
            return self._idle.wait_for(lambda: self._count == 0, timeout)


def guarded(what: str, on_error):
    """Decorate a callback so that no exception can end the node: the traceback is logged at
    error level and ``on_error(self, exc, *args)`` gives the callback's answer instead."""

    def decorate(callback):
        @functools.wraps(callback)
        def wrapper(self, *args):
            with self._in_flight:
                try:
                    return callback(self, *args)
                except Exception as exc:  # noqa: BLE001 - this is the last line of defence
                    self.get_logger().error(f"{what} failed: {exc!r}\n{traceback.format_exc()}")
                    try:
                        return on_error(self, exc, *args)
                    except Exception as inner:  # noqa: BLE001
                        self.get_logger().error(f"{what}: could not report the failure: "
                                                f"{inner!r}")
        return wrapper
    return decorate


def _service_error(node, exc, request, response):
    return SolveIK.Response(success=False, message=f"internal error: {exc!r}")


def _path_error(node, exc, msg):
    status = PathStatus(poses=len(msg.poses), first_failed_index=-1,
                        message=f"internal error: {exc!r}")
    status.header.frame_id = msg.header.frame_id
    node._status_pub.publish(status)


def _parameters_error(node, exc, parameters):
    return SetParametersResult(successful=False, reason=f"internal error: {exc!r}")


def object_element_name(object_id: str) -> str:
    """The collision element of a world object: what refusals and Path reasons name."""
    return f"object '{object_id}'"


def resolve_mesh(filename: str) -> bytes | None:
    """A URDF mesh's bytes: ``package://pkg/path`` through the ament index (the package's share
    directory), ``file://`` and absolute paths as they are; None when it cannot be found or
    read (the link then goes without that geometry, with a warning)."""
    if filename.startswith("package://"):
        package, _, relative = filename[len("package://"):].partition("/")
        try:
            from ament_index_python.packages import get_package_share_directory
            path = os.path.join(get_package_share_directory(package), relative)
        except (LookupError, OSError, ValueError):  # unknown package, no AMENT_PREFIX_PATH
            return None
    elif filename.startswith("file://"):
        path = filename[len("file://"):]
    elif os.path.isabs(filename):
        path = filename
    else:
        return None
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError:
        return None


class PsoIkNode(Node):
    """Serves ``~/solve_ik`` (SolveIK), turns ``~/path`` (nav_msgs/Path) into
    ``~/joint_trajectory`` (trajectory_msgs/JointTrajectory) and ``~/path_status`` (PathStatus).
    Parameters not marked read-only in :mod:`pso_ik_ros.params` can be set at run time.
    ``~/collision_objects`` (CollisionObject) adds and removes world obstacles, which the
    service and Paths keep clear of with the robot's own collision model;
    ``~/collision_markers`` shows them.

    Service requests and parameter changes run in the executor's thread; Paths are solved one
    after another in a thread of their own, so a long Path never holds up a request (the
    kernels release the interpreter while they compute)."""

    def __init__(self, **kwargs):
        super().__init__("pso_ik", **kwargs)
        self._in_flight = _InFlight()
        self._stopping = threading.Event()      # set on shutdown: a long Path ends early
        self._lock = threading.Lock()           # guards _serving
        values = {spec.name: self._declare(spec) for spec in SPECS}
        try:
            config = build_config(values)
        except ParameterError as exc:
            raise StartupError(str(exc)) from exc
        self._collision_source = None            # set by _load_robot: what the model comes from
        self.robot = self._load_robot(values)
        self.collision = self._load_collision(values)   # the robot's own, None: no model
        self._show_robot(values)
        # the world objects of ~/collision_objects by id, in the order added (executor thread)
        self._objects: dict[str, Element] = {}
        # where the arm is: joint_states, else the last trajectory's end, else mid-range
        self.state = RobotState(self, self.robot.joint_names, self.robot.mid)
        self._markers_q = None                   # the joints ~/collision_markers last showed
        seed = config["rng_seed"]
        # One generator per thread: a numpy Generator must not be shared by threads.
        self._service_rng, self._path_rng, self.planning_rng = np.random.default_rng(
            None if seed < 0 else seed).spawn(3)
        # Before anything is advertised, only what a default ~/solve_ik needs (the whole set
        # would take a minute from a cold cache); the rest, Paths (and the toppra import)
        # first, in a thread of its own while the service answers. A request that needs a
        # stage still warming waits for it and says so (wait_for_kernels).
        first = ["solve", "paper"] if config["pso.preset"] == "paper" else ["solve"]
        progress = self.get_logger().get_child("kernels").info
        warm_up(self.robot, stages=first, progress=progress)      # logs its own summary
        self._warming = start_background(self.robot, [s for s in STAGES if s not in first],
                                         progress)
        self._serving = self._build(config, self.collision)   # builds the start library now
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self._trajectory_pub = self.create_publisher(JointTrajectory, "~/joint_trajectory",
                                                     QUEUE_DEPTH)
        self._status_pub = self.create_publisher(PathStatus, "~/path_status", QUEUE_DEPTH)
        self._markers_pub = self.create_publisher(MarkerArray, "~/path_markers", QUEUE_DEPTH)
        # transient local: RViz started later still gets the last array
        self._collision_markers_pub = self.create_publisher(
            MarkerArray, "~/collision_markers",
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._paths: queue.Queue = queue.Queue(maxsize=PATH_QUEUE_DEPTH)
        self._path_thread = threading.Thread(target=self._path_worker, name="pso_ik paths",
                                             daemon=True)
        self._path_thread.start()
        self.create_service(SolveIK, "~/solve_ik", self._on_solve_ik,
                            qos_profile=QoSProfile(depth=SERVICE_QUEUE_DEPTH))
        self.create_subscription(Path, "~/path", self._on_path, QUEUE_DEPTH)
        self.create_subscription(CollisionObject, "~/collision_objects",
                                 self._on_collision_object, QUEUE_DEPTH)
        self._planning = PlanningServer(self)          # ~/plan_path, ~/plan_cartesian_path
        self._publish_collision_markers()
        self.create_timer(MARKER_PERIOD, self._on_marker_timer)
        self.get_logger().info(
            f"serving {self.robot.name} ({self.robot.dof} joints, base frame "
            f"'{self.robot.base_frame}'), PSO preset '{config['pso.preset']}', tolerances "
            f"{config['position_tolerance']:g} m / {config['orientation_tolerance']:g} rad, "
            f"mode {config['mode']} (search {1e3 * config['search_timeout']:g} ms; Paths: speed)")

    # ---------------------------------------------------------------- parameters

    def _declare(self, spec):
        # robot.* are filled in from the loaded robot (_show_robot) and refused by
        # _on_set_parameters afterwards: their descriptors cannot be read-only for that
        described = (dataclasses.replace(spec, read_only=False)
                     if spec.name.startswith("robot.") else spec)
        try:
            return self.declare_parameter(spec.name, declaration(spec),
                                          descriptor(described)).value
        except Exception as exc:  # rclpy raises several types; all mean "bad parameter"
            raise StartupError(f"parameter {spec.name}: {exc} (expected {spec.kind}; write "
                               "floats with a decimal point, e.g. 0.0)") from exc

    def _load_robot(self, values):
        """The robot from robot_description (parameter, or topic), else from DH parameters."""
        given = {name: value for name, value in values.items()
                 if name.startswith("robot.") and value is not None}
        try:
            urdf = self._urdf_source(values)
            if urdf is not None:
                robot = self._robot_from_urdf(*urdf, given)
                self._collision_source = ("urdf", *urdf[:3])
            elif "robot.joint_names" in given:   # the parameters describe a whole robot
                flat = {**given, **self._declare_collision(given, {})}
                robot = robot_from_params(flat, source="parameters")
                self._collision_source = ("dh", flat, "parameters")
            else:                                # robot_config, with any robot.* set on top
                config = values["robot_config"]
                base = flat_parameters(config)
                flat = {**base, **given, **self._declare_collision(given, base)}
                source = f"robot_config {config!r} + parameters"
                robot = robot_from_params(flat, source=source)
                self._collision_source = ("dh", flat, source)
        except ConfigError as exc:
            raise StartupError(f"robot: {exc}") from exc
        if robot.max_velocity is None:
            raise StartupError("parameter robot.max_velocity is required by the node: it times "
                               "the published trajectories (rad/s, one per joint; a URDF gives "
                               "them as <limit velocity=...>)")
        return robot

    def _show_robot(self, values) -> None:
        """Set the robot.* parameters that were not given to the loaded robot's values, so that
        a client can read joint_names, base_frame and the limits whatever the robot came from
        (before the set-parameters callbacks exist: afterwards they are refused)."""
        robot = self.robot
        loaded = {"robot.name": robot.name, "robot.base_frame": robot.base_frame,
                  "robot.tool_frame": robot.tool_frame,
                  "robot.joint_names": list(robot.joint_names),
                  "robot.lower": robot.lower, "robot.upper": robot.upper,
                  "robot.max_velocity": robot.max_velocity,
                  "robot.max_acceleration": robot.max_acceleration, "robot.home": robot.home}
        kind, *source = self._collision_source
        if kind == "dh":                                   # the DH table as it was read
            loaded.update({k: v for k, v in source[0].items()
                           if k.startswith("robot.dh.") or k.startswith("robot.tool_")})
        shown = []
        for name, value in loaded.items():
            if value is None or values.get(name) is not None or name not in BY_NAME:
                continue
            if isinstance(value, np.ndarray) or BY_NAME[name].kind is list[float]:
                value = [float(v) for v in value]
            shown.append(Parameter(name, value=value))
        try:
            self.set_parameters(shown)
        except Exception as exc:  # noqa: BLE001 - informative only: never stop start-up
            self.get_logger().warning(f"robot.* parameters not filled in: {exc!r}")

    def _declare_collision(self, given, base) -> dict:
        """Declare robot.collision.<name>.body and .capsules (read-only) for the element names
        of robot.collision.elements (the parameter, else ``base``'s: robot_config's); the ones
        that are set, by name."""
        names = given.get("robot.collision.elements") or base.get("robot.collision.elements")
        if not isinstance(names, (list, tuple)):
            return {}
        found = {}
        for name in names:
            for field, kind, text in (
                    ("body", Parameter.Type.INTEGER, "body of the collision element: 0 the "
                     "base, j the body moved by joints 0 .. j-1"),
                    ("capsules", Parameter.Type.DOUBLE_ARRAY, "capsules of the collision "
                     "element, 7 numbers each: ax ay az bx by bz radius [m], in its body's "
                     "frame")):
                parameter = f"robot.collision.{name}.{field}"
                try:
                    value = self.declare_parameter(parameter, kind, ParameterDescriptor(
                        description=f"{text}; read-only", read_only=True)).value
                except Exception as exc:  # noqa: BLE001 - rclpy raises several types
                    raise StartupError(f"parameter {parameter}: {exc} (expected "
                                       f"{'an integer' if field == 'body' else 'floats'})") \
                        from exc
                if value is not None:
                    found[parameter] = list(value) if field == "capsules" else value
        return found

    def _load_collision(self, values) -> CollisionModel | None:
        """The robot's own collision model (links, and for the SDA20D its torso and fixed left
        arm): from robot.collision.* for a DH robot, from the URDF's <collision> elements for a
        URDF robot; the SRDF's disabled pairs on top. None when the robot has no geometry."""
        log = self.get_logger()
        srdf = values["robot_description_semantic"] or self._srdf_from_config
        try:
            disabled = srdf_disabled_pairs(srdf) if srdf else []
        except Exception as exc:  # noqa: BLE001 - ElementTree.ParseError and friends
            raise StartupError(f"parameter robot_description_semantic: not a readable SRDF "
                               f"({exc})") from exc
        kind, *source = self._collision_source
        try:
            if kind == "urdf":
                urdf, base, tip = source
                model, warnings = collision_from_urdf(urdf, self.robot, base, tip,
                                                      resolve=resolve_mesh, disabled=disabled)
                for warning in warnings:
                    log.warning(f"collision model: {warning}")
                where = "the URDF's <collision> elements"
            else:
                flat, where = source
                model = collision_from_params(self.robot, flat, source=where)
                if model is not None and disabled:
                    names = {e.name for e in model.elements}
                    kept = [pair for pair in disabled if set(pair) <= names]
                    model = CollisionModel(self.robot, model.elements,
                                           list(model.disabled) + kept)
                where = f"robot.collision of {where}"
        except (ConfigError, ValueError) as exc:
            raise StartupError(f"collision model: {exc}") from exc
        if model is None or not model.elements:
            log.info(f"no collision model (no geometry in {where}): only the world objects' "
                     f"markers are shown, and avoid_collisions has no effect")
            return None
        fixed = sum(e.body == 0 for e in model.elements)
        names = {e.name for e in model.elements}
        applied = sum(set(pair) <= names for pair in disabled)
        log.info(f"collision model from {where}: {len(model.elements)} elements "
                 f"({fixed} on the base), {sum(len(e.capsules) for e in model.elements)} "
                 f"capsules, {len(model.pairs)} element pairs checked"
                 + (f" ({applied} of the SRDF's {len(disabled)} disabled pairs apply)"
                    if disabled else "")
                 + f"; avoid_collisions {str(values['avoid_collisions']).lower()}, margin "
                 f"{1e3 * values['collision_margin']:g} mm")
        return model

    def _urdf_source(self, values):
        """(urdf, base_link, tip_link, where from), or None for a DH robot."""
        urdf, base, tip = (values[k] for k in ("robot_description", "base_link", "tip_link"))
        self._srdf_from_config = ""
        if not urdf and not (base or tip):
            config = flat_parameters(values["robot_config"])   # a URDF params file?
            if "robot_description" not in config:
                return None
            urdf, base, tip = (config.get(k, "") for k in ("robot_description", "base_link",
                                                           "tip_link"))
            self._srdf_from_config = config.get("robot_description_semantic", "") or ""
            where = f"robot_config {values['robot_config']!r}"
        else:
            where = "parameter robot_description"
        for name, link in (("base_link", base), ("tip_link", tip)):
            if not link:
                raise StartupError(f"parameter {name} is empty: a URDF robot needs base_link "
                                   "and tip_link, the ends of the chain to solve")
        if not urdf:
            urdf = self._wait_for_description(values["robot_description_timeout"])
            where = f"topic {self.resolve_topic_name('robot_description')}"
        return urdf, base, tip, where

    def _wait_for_description(self, timeout):
        """The URDF from robot_description (std_msgs/String, transient local, as
        robot_state_publisher publishes it; a relative name: <namespace>/robot_description),
        waited for at start-up."""
        received = []
        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        subscription = self.create_subscription(String, "robot_description",
                                                lambda msg: received.append(msg.data), qos)
        topic = subscription.topic_name
        self.get_logger().info(f"waiting up to {timeout:g} s for {topic}")
        deadline = time.monotonic() + timeout
        while not received and time.monotonic() < deadline and self.context.ok():
            rclpy.spin_once(self, timeout_sec=0.1)
        self.destroy_subscription(subscription)
        if not received:
            raise StartupError(f"parameter robot_description is empty and nothing arrived on "
                               f"{topic} within robot_description_timeout = {timeout:g} s")
        return received[0]

    def _robot_from_urdf(self, urdf, base, tip, where, given):
        robot = robot_from_urdf(urdf, base, tip, source=where)
        limits = ("robot.max_velocity", "robot.max_acceleration")
        ignored = sorted(set(given) - set(limits))
        for name, unit in zip(limits, ("rad/s", "rad/s^2")):   # URDF has no accelerations
            if name in given:
                values = np.asarray(given[name], dtype=float)
                if values.shape != (robot.dof,) or not np.all(values > 0):
                    raise StartupError(f"parameter {name} must hold {robot.dof} values > 0 "
                                       f"{unit}, one per joint of the URDF chain")
                robot = dataclasses.replace(robot, **{name.split(".")[1]: values})
        self.get_logger().info(
            f"robot from {where}: {robot.dof} joints {base} -> {tip} "
            f"({', '.join(robot.joint_names)}); robot_config and the DH robot.* parameters "
            f"are not used (robot.max_velocity and robot.max_acceleration apply)"
            + (f" (ignored: {', '.join(ignored)})" if ignored else ""))
        return robot

    def config(self) -> NodeConfig:
        """The parameters in force: one immutable snapshot, taken once per request."""
        return self.serving().config

    def serving(self) -> Serving:
        """The parameters and solvers in force, taken once per request."""
        with self._lock:
            return self._serving

    def make_solver(self, config: NodeConfig, rng, world: CollisionModel | None) -> IkSolver:
        """A solver of a parameter snapshot, keeping clear of ``world`` when avoid_collisions
        is true (one per thread: the service's, the path thread's, each planning call's)."""
        return IkSolver(self.robot, config.pso, rng,
                        position_tolerance=config["position_tolerance"],
                        orientation_tolerance=config["orientation_tolerance"],
                        timeout=config["timeout"], position_only=config["position_only"],
                        collision=world if config["avoid_collisions"] else None,
                        collision_margin=config["collision_margin"])

    def _build(self, config: NodeConfig, world: CollisionModel | None) -> Serving:
        """The solvers of a parameter snapshot and a world (built once per change of either,
        not per request: a fraction of a millisecond)."""
        return Serving(config, self.make_solver(config, self._service_rng, world),
                       self.make_solver(config, self._path_rng, world), world)

    def _proposed(self, parameters) -> NodeConfig:
        values = dict(self.config().values)
        for parameter in parameters:
            values[parameter.name] = parameter.value
        return build_config(values)

    @guarded("set parameters", _parameters_error)
    def _on_set_parameters(self, parameters):
        """Refuse, with a reason, any change that start-up would refuse; change nothing then."""
        for parameter in parameters:
            spec = BY_NAME.get(parameter.name)
            if spec is not None and spec.read_only:
                return SetParametersResult(successful=False, reason=(
                    f"parameter {spec.name} is read-only after start-up"))
        try:
            self._proposed(parameters)
        except ParameterError as exc:
            self.get_logger().warning(f"parameters refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    @guarded("apply parameters", lambda node, exc, parameters: None)
    def _on_parameters_set(self, parameters):
        """Called once the new values are stored: swap the snapshot in one step."""
        serving = self._build(self._proposed(parameters), self.serving().world)
        with self._lock:
            self._serving = serving
        changes = ", ".join(f"{p.name} = {p.value!r}" for p in parameters)
        self.get_logger().info(f"parameters set: {changes}; applies from the next request")
        names = {p.name for p in parameters}
        if self.collision is None and names & {"avoid_collisions", "collision_margin"}:
            self.get_logger().info("avoid_collisions and collision_margin have no effect: the "
                                   "robot has no collision model")

    # ---------------------------------------------------------------- service

    def wait_for_kernels(self, stage: str, what: str) -> str:
        """Wait until the kernels of warm-up ``stage`` are loaded (at once after start-up);
        the words for an answer's message when it had to wait, else ''."""
        if self._warming.ready(stage):
            return ""
        self.get_logger().info(f"{what} waits for the '{stage}' kernels, still loading (or, on "
                               f"a first start after an install, compiling) in the background")
        began = time.perf_counter()
        while not self._warming.wait(stage, 0.1) and not self._stopping.is_set():
            if self._warming.error is not None and stage in self._warming.errors:
                break                          # compiled in the call instead (and logged)
        return (f"; waited {time.perf_counter() - began:.1f} s for the '{stage}' kernels, "
                "loaded in the background after start-up")

    def start_of(self, request, config: NodeConfig) -> Start:
        """Where a request starts (its seed, its seed_state, else the current state; see
        :class:`.robot_state.RobotState`); ValueError naming what is wrong with its seed."""
        return self.state.start(request.seed, request.seed_state, config["joint_state_timeout"],
                                self._inside_limits)

    def _inside_limits(self, q) -> np.ndarray:
        return self.serving().service_solver.check_seed(q)

    def seed_of(self, start: Start) -> np.ndarray:
        """The solver's seed of a start (n,) [rad]: a measured state a hair outside a limit
        (an encoder at its stop) is moved onto it."""
        return np.clip(start.q, self.robot.lower, self.robot.upper)

    @guarded("solve_ik", _service_error)
    def _on_solve_ik(self, request, response):
        log = self.get_logger()
        serving = self.serving()
        config, solver = serving.config, serving.service_solver
        try:
            target = pose_to_matrix(request.target, config["quaternion_norm_tolerance"],
                                    what="target")
            start = self.start_of(request, config)
            seed = self.seed_of(start)
            objectives = config.objectives(request.mode)
            count = max(1, request.max_solutions)
            if count > config["max_solutions_limit"]:
                raise ValueError(f"max_solutions = {request.max_solutions} is more than the "
                                 f"node's max_solutions_limit {config['max_solutions_limit']}")
        except ValueError as exc:
            response.success, response.message = False, f"refused: {exc}"
            log.warning(f"solve_ik {response.message}")
            return response
        avoid = not request.ignore_collisions
        waited = ("" if count == 1 and not objectives.searches
                  else self.wait_for_kernels("modes", "a solve_ik search"))
        if count == 1 and not objectives.searches:
            results = [solver.solve(target, seed=seed, avoid_collisions=avoid)]
        else:
            results = solver.solve_many(target, count, seed=seed,
                                        timeout=config["search_timeout"],
                                        distinct=config["solutions_distinct"], mode=objectives,
                                        avoid_collisions=avoid)
        result = results[0]
        response.seed_source = start.source
        stamp = self.get_clock().now().to_msg()
        response.success = result.success
        outcome = ("solved" if result.success
                   else "not solved" if result.reason.startswith(COLLISION_REASONS)
                   else "not solved within tolerance")
        response.message = f"{outcome}: {result.reason}"
        clearance = result.clearance
        if math.isinf(clearance) and serving.world is not None:   # measured, not enforced
            clearance = float(serving.world.clearance(result.q[None])[0][0])
        response.clearance = clearance
        if count > 1:
            response.message += f"; {len(results) if result.success else 0} of {count} " \
                                f"solutions found"
        response.message += waited
        response.solution = joint_state(self.robot.joint_names, result.q, stamp)
        if result.success:
            response.solutions = [joint_state(self.robot.joint_names, r.q, stamp)
                                  for r in results]
        response.objective = result.objective
        response.position_error = result.position_error
        response.orientation_error = result.orientation_error
        response.generations = result.generations
        response.solve_time = result.solve_time
        # Debug, as MoveIt's kinematics plugins log each solve: a client calling hundreds of
        # times a second must not flood /rosout; the response carries the same text.
        log.debug(f"solve_ik ({result.mode}): {response.message}; errors "
                  f"{result.position_error:.3g} m, {result.orientation_error:.3g} rad; "
                  f"clearance {clearance:.4g} m; "
                  f"objective {result.objective:.6g}; {result.generations} generations, "
                  f"{result.solve_time * 1e3:.3f} ms")
        return response

    # ---------------------------------------------------------------- collision objects

    @guarded("collision object", lambda node, exc, msg: None)
    def _on_collision_object(self, msg: CollisionObject):
        """ADD (or replace) or REMOVE a world object; a message the node cannot use is refused
        whole, with an error naming the field, and changes nothing. The solvers of the new
        world replace the old ones in one step (in-flight solves and Paths keep theirs)."""
        log = self.get_logger()
        label = f"collision object '{msg.id}'"
        if msg.operation == CollisionObject.REMOVE:
            if not msg.id:
                count = len(self._objects)
                self._objects.clear()
                log.info(f"collision objects: all {count} removed (REMOVE with an empty id); "
                         f"0 objects in the world")
            elif msg.id not in self._objects:
                log.warning(f"{label}: REMOVE of an unknown id, nothing removed; objects in the "
                            f"world: {', '.join(map(repr, self._objects)) or 'none'}")
                return
            else:
                del self._objects[msg.id]
                log.info(f"{label} removed; {self._world_count()} in the world")
        elif msg.operation == CollisionObject.ADD:
            problem = None
            frame = msg.header.frame_id
            if not msg.id:
                problem = "ADD needs a non-empty id"
            elif frame not in ("", self.robot.base_frame):
                problem = (f"header.frame_id '{frame}' is not the robot's base frame "
                           f"'{self.robot.base_frame}' (no TF lookup here)")
            else:
                try:
                    capsules = collision_object_capsules(
                        msg, self.config()["quaternion_norm_tolerance"])
                except ValueError as exc:
                    problem = str(exc)
            if problem is not None:
                log.error(f"{label} refused: {problem}; the world is unchanged "
                          f"({self._world_count()})")
                return
            replaced = msg.id in self._objects
            self._objects.pop(msg.id, None)          # a replaced object goes to the end
            self._objects[msg.id] = Element(object_element_name(msg.id), WORLD,
                                            tuple(capsules))
            log.info(f"{label} {'replaced' if replaced else 'added'}: {primitive_counts(msg)}, "
                     f"as {len(capsules)} capsule{'s' * (len(capsules) > 1)}; "
                     f"{self._world_count()} in the world"
                     + ("" if self.collision is not None else
                        "; the robot has no collision model: nothing is checked against it"))
        else:
            log.error(f"{label} refused: operation = {msg.operation} is not ADD (0) or REMOVE "
                      f"(1); the world is unchanged ({self._world_count()})")
            return
        self._swap_world()

    def _world_count(self) -> str:
        count = len(self._objects)
        return f"{count} object{'s' * (count != 1)}"

    def _swap_world(self):
        """The robot's model with the current objects, and new solvers for it, in one step."""
        world = (None if self.collision is None
                 else self.collision.with_obstacles(self._objects.values()))
        serving = self._build(self.config(), world)
        with self._lock:
            self._serving = serving
        self._publish_collision_markers()

    @guarded("collision markers", lambda node, exc: None)
    def _on_marker_timer(self):
        q = self.state.current(self.config()["joint_state_timeout"]).q
        if self._markers_q is None or np.max(np.abs(q - self._markers_q)) > MARKER_MOVE:
            self._publish_collision_markers()

    def _publish_collision_markers(self):
        """~/collision_markers: the robot's capsules at its current state (joint_states, else
        the last trajectory's end, else mid-range) and the world objects."""
        q = self.state.current(self.config()["joint_state_timeout"]).q
        self._markers_q = q
        robot = [] if self.collision is None else self.collision.world_capsules(q)
        objects = [(e.name, c) for e in self._objects.values() for c in e.capsules]
        self._collision_markers_pub.publish(collision_markers(
            robot, objects, self.robot.base_frame, self.get_clock().now().to_msg()))

    # ---------------------------------------------------------------- path

    @guarded("path", _path_error)
    def _on_path(self, msg: Path):
        """Queue the Path for the path thread; refuse it when PATH_QUEUE_DEPTH are waiting."""
        try:
            self._paths.put_nowait(msg)
        except queue.Full:
            status = self.path_status(msg)
            self._refuse(status, f"{PATH_QUEUE_DEPTH} Paths are already waiting to be solved")
            self._status_pub.publish(status)

    def _path_worker(self):
        """The path thread: solves queued Paths one after another until shutdown."""
        while not self._stopping.is_set():
            try:
                msg = self._paths.get(timeout=0.1)
            except queue.Empty:
                continue
            self._answer_path(msg)

    @property
    def stopping(self) -> threading.Event:
        """Set at shutdown: planning ends at its next pose."""
        return self._stopping

    @property
    def in_flight(self) -> "_InFlight":
        """Counts running work, so that shutdown can wait for it."""
        return self._in_flight

    def path_start(self, request, config: NodeConfig) -> Start:
        """Where a Path of the service or the action starts: its seed, its seed_state, else the
        current state (ValueError naming what is wrong with its seed)."""
        return self.start_of(request, config)

    def path_status(self, msg: Path) -> PathStatus:
        """A fresh PathStatus for a Path: its pose count, stamped now, in its frame."""
        status = PathStatus(poses=len(msg.poses), first_failed_index=-1)
        status.header.stamp = self.get_clock().now().to_msg()
        status.header.frame_id = msg.header.frame_id
        return status

    @guarded("path", _path_error)
    def _answer_path(self, msg: Path):
        """A Path from the topic: planned from the current state; the trajectory published
        when complete (or, with allow_partial_path, its solved prefix), and with the execute
        parameter sent to controller_action; its end is then the fallback state."""
        status = self.path_status(msg)
        serving = self.serving()
        config = serving.config
        start = self.state.current(config["joint_state_timeout"])
        planned = self.plan_message(msg, status, config, serving.path_solver, start,
                                    config["allow_partial_path"], self._stopping.is_set)
        if planned is not None:
            self._trajectory_pub.publish(planned.trajectory)
            if config["execute"]:
                self.execute(planned, status, self._stopping.is_set)
            else:
                self.state.trajectory_ended_at(planned.last)
        self._status_pub.publish(status)

    def execute(self, planned: Planned, status: PathStatus, cancelled, feedback=None) -> None:
        """Send a planned trajectory to controller_action and wait for the controller's answer
        (``cancelled()`` true cancels its goal); fills status.executed and execution_*."""
        log = self.get_logger()
        config = self.config()
        execution = self._planning.execution
        deadline = time.monotonic() + config["controller_timeout"]
        while not execution.server_ready() and time.monotonic() < deadline and not cancelled():
            time.sleep(0.02)
        problem = self._start_problem(planned, config) if execution.server_ready() else None
        if problem is not None:
            status.executed, status.execution_error_code = False, NOT_SENT_START
            status.execution_message = f"not executed: {problem}"
            log.error(f"path {status.execution_message}")
            return
        outcome = execution.execute(planned.trajectory, feedback=feedback, cancelled=cancelled,
                                    server_timeout=max(0.0, deadline - time.monotonic()))
        status.executed = outcome.executed
        status.execution_error_code = outcome.error_code
        status.execution_message = outcome.message
        if outcome.executed and outcome.error_code == 0:
            self.state.trajectory_ended_at(planned.last)
            log.info(f"path executed: {outcome.message}")
        else:
            log.error(f"path not executed: {outcome.message}")

    def _start_problem(self, planned: Planned, config: NodeConfig) -> str | None:
        """Why a planned trajectory must not be sent to the controller, or None: the arm's
        state must be measured (fresh joint_states) and within start_tolerance of point 0, as
        MoveIt's trajectory execution checks (else the controller would jump to point 0)."""
        now = self.state.current(config["joint_state_timeout"])
        if now.source != FROM_JOINT_STATES:
            return (f"no joint_states within joint_state_timeout = "
                    f"{config['joint_state_timeout']:g} s: the arm's state is unknown (the "
                    f"trajectory was planned from the {now.source} state)")
        gap = np.abs(np.asarray(planned.trajectory.points[0].positions) - now.q)
        joint = int(np.argmax(gap))
        if gap[joint] > config["start_tolerance"]:
            return (f"the trajectory starts {gap[joint]:.4g} rad from the arm's state in "
                    f"{self.robot.joint_names[joint]}, more than start_tolerance = "
                    f"{config['start_tolerance']:g} rad (the arm moved since it was planned)")
        return None

    def _refuse(self, status, reason):
        status.message = f"refused: {reason}"
        self.get_logger().error(f"path {status.message}")

    def plan_message(self, msg: Path, status: PathStatus, config: NodeConfig, solver: IkSolver,
                     start: Start, partial: bool, stop, progress=None) -> "Planned | None":
        """The one planning function of the ~/path topic, the ~/plan_path service and the
        ~/plan_cartesian_path action: checks the Path, plans it from ``start`` (the robot's
        state, (n,) [rad]) (:func:`.core.plan_path`), fills ``status``, publishes the markers,
        and returns the timed trajectory from ``start`` (point 0, at time 0), through an
        approach segment when the first pose's solution is more than start_tolerance away, to
        the solved points (all of them, or with ``partial`` the solved prefix of an incomplete
        plan), or None. ``stop()`` ends planning within one pose (PlanAborted);
        ``progress(poses)`` reports poses planned."""
        log = self.get_logger()
        status.seed_source = start.source
        seed = self.seed_of(start)
        frame = msg.header.frame_id
        if frame not in ("", self.robot.base_frame):
            return self._refuse(status, f"header.frame_id '{frame}' is not the robot's base "
                                        f"frame '{self.robot.base_frame}' (no TF lookup here)")
        if not msg.poses:
            return self._refuse(status, "the Path has no poses")
        if len(msg.poses) > config["max_path_poses"]:
            return self._refuse(status, f"the Path has {len(msg.poses)} poses, more than "
                                        f"max_path_poses = {config['max_path_poses']}")
        try:
            target_array = poses_to_matrices([p.pose for p in msg.poses],
                                             config["quaternion_norm_tolerance"])
        except ValueError as exc:
            return self._refuse(status, str(exc))
        for i, p in enumerate(msg.poses):
            if p.header.frame_id not in ("", frame, self.robot.base_frame):
                return self._refuse(status, f"poses[{i}].header.frame_id '{p.header.frame_id}'"
                                            f" differs from the Path's '{frame}'")
        params = PlannerParams(max_joint_step=config["max_joint_step"],
                               max_cartesian_deviation=config["max_cartesian_deviation"])
        waited = self.wait_for_kernels("paths", "a Path")
        try:
            plan = plan_path(solver, target_array, seed, params, stop=stop, progress=progress)
        except PlanAborted as exc:
            status.first_failed_index = 0
            why = "the node is shutting down" if self._stopping.is_set() else "canceled"
            status.message = f"aborted ({exc}): {why}"
            log.warning(f"path {status.message}")
            return None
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
        flags = np.arange(len(target_array)) < len(solved)
        self._markers_pub.publish(path_markers(target_array, reached, flags,
                                               self.robot.base_frame))
        complete = len(solved) == len(target_array)
        if not solved or not (complete or partial):
            status.message = (f"solved {len(solved)} of {len(target_array)} poses ({how}); no "
                              "trajectory published (set allow_partial_path to publish the "
                              "solved prefix)")
            log.error(f"path: {status.message}")
            return None
        q = np.array(solved)
        try:
            approach = self._approach(start.q, q[0], config, solver)
            begin = config["start_time"] if approach is None else approach.duration
            timed, timing = self._times(msg, q, config, begin)
            points, timed = self._from_start(start.q, approach, q, timed)
        except ValueError as exc:                   # core.approach.ApproachRefused included
            return self._refuse(status, str(exc))
        trajectory = joint_trajectory(self.robot.joint_names, points, timed.times,
                                      self.robot.base_frame, timed.velocities,
                                      timed.accelerations)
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

    def _approach(self, start: np.ndarray, first: np.ndarray, config: NodeConfig,
                  solver: IkSolver) -> "Approach | None":
        """The approach segment from the start state to the first pose's solution (n,) [rad],
        or None when they are within start_tolerance. ValueError naming the distance when the
        approach parameter is false, or why no approach was found (ApproachRefused)."""
        gap = np.abs(first - start)
        joint = int(np.argmax(gap))
        if gap[joint] <= config["start_tolerance"]:
            return None
        if not config["approach"]:
            raise ValueError(f"the first pose's solution is {gap[joint]:.4g} rad from the start "
                             f"state in {self.robot.joint_names[joint]}, more than "
                             f"start_tolerance = {config['start_tolerance']:g} rad, and approach "
                             "is false (set it true to prepend an approach segment)")
        if self.robot.max_acceleration is None:
            raise ValueError("an approach segment needs robot.max_acceleration (toppra times "
                             "it): set it, or start the Path within start_tolerance")
        return plan_approach(self.robot, self.seed_of(Start(start, "")), first,
                             model=solver.collision_checks(True),
                             margin=solver.collision_margin, check_step=APPROACH_CHECK_STEP,
                             timeout=config["approach_timeout"],
                             rng=self.planning_rng.integers(2 ** 63),
                             max_velocity=self.robot.max_velocity,
                             max_acceleration=self.robot.max_acceleration,
                             velocity_scaling=config["velocity_scaling"],
                             acceleration_scaling=config["acceleration_scaling"])

    def _from_start(self, start: np.ndarray, approach, q: np.ndarray, timed: TimedPath):
        """The trajectory's points and timing: the start state at time 0, the approach (which
        ends at q[0] at rest when the path begins), then the path's points q (N, n)."""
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

    def _times(self, msg: Path, q: np.ndarray, config: NodeConfig, start: float):
        """TimedPath of the points (times [s] from ``start``, velocities, accelerations), and
        how it was chosen: the pose stamps when they strictly increase, else the fastest timing
        within velocity_scaling and acceleration_scaling of the robot's limits (velocity only
        when the robot has no max_acceleration), coming to rest where the controller's spline
        would take the tool more than max_cartesian_deviation off the segment between two
        points' tool positions (a sharp corner)."""
        stamps = np.array([time_to_seconds(p.header.stamp) for p in msg.poses[:len(q)]])
        vmax, amax = self.robot.max_velocity, self.robot.max_acceleration
        if len(q) > 1 and np.all(np.diff(stamps) > 0):
            times = start + stamps - stamps[0]
            if times[-1] < MAX_TIME_FROM_START:
                timed = time_from_stamps(q, times, vmax, amax)
                ratio = float(np.nanmax([timed.peak_velocity_ratio,
                                         timed.peak_acceleration_ratio]))
                if ratio > 1.0:
                    self.get_logger().warning(
                        f"path: the pose stamps ask for {ratio:.2f}x the joint limits")
                return timed, f"from the pose stamps, peak {ratio:.2f} of the limits"
            self.get_logger().warning(
                f"path: the pose stamps span {times[-1]:.6g} s, beyond what a Duration holds; "
                "timed by the limits instead")
        if len(q) > 1 and amax is not None:
            timed, stops = time_within_deviation(
                q, lambda joints: self.robot.fk(joints)[:, :3, 3],
                config["max_cartesian_deviation"], vmax, amax,
                velocity_scaling=config["velocity_scaling"],
                acceleration_scaling=config["acceleration_scaling"], start_time=start)
            how = (f"{timed.method}, within {config['velocity_scaling']:g} of the velocity and "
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

    # ---------------------------------------------------------------- life cycle

    def stop(self, timeout: float = 1.5) -> bool:
        """Ask running callbacks to end (a Path stops at its next pose) and wait for them [s]."""
        self._stopping.set()
        idle = self._in_flight.wait_idle(timeout)
        self._path_thread.join(timeout)
        planning = self._planning.stop(timeout)
        return idle and planning and not self._path_thread.is_alive()


def spin(node: Node, executor, stop: threading.Event, period: float = 0.1) -> None:
    """Spin until ``stop`` is set or the context shuts down. An exception that escapes a
    callback despite its guard is logged and serving goes on: it never ends the node."""
    while not stop.is_set() and node.context.ok():
        try:
            executor.spin_once(timeout_sec=period)
        except Exception as exc:  # noqa: BLE001
            node.get_logger().error(f"executor: {exc!r}\n{traceback.format_exc()}")


def main(args=None):
    # Our own SIGINT / SIGTERM handlers: both end the node cleanly with exit status 0 (the
    # `ros2 run` and launch convention), also while a long Path is being solved.
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl could not parse the --ros-args
        print(f"[FATAL] [pso_ik]: cannot start: the command-line ROS arguments could not be "
              f"parsed ({type(exc).__name__}: {str(exc)[:300]}); a -p value is read as YAML, so "
              f"a URDF containing ': ' must come from a params file or the /robot_description "
              f"topic instead", file=sys.stderr)
        sys.exit(1)
    stop = threading.Event()
    received = []

    def on_signal(number, _frame):
        received.append(signal.Signals(number).name)
        stop.set()

    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, on_signal)
    try:
        node = PsoIkNode()
    except StartupError as exc:
        rclpy.logging.get_logger("pso_ik").fatal(f"cannot start: {exc}")
        rclpy.try_shutdown()
        sys.exit(1)
    sys.setswitchinterval(SWITCH_INTERVAL)
    # Everything loaded so far (numba, rclpy, the kernels) lives as long as the node: keep it out
    # of the collector's full passes, which otherwise walk it all and stall a request for a
    # hundred milliseconds or more when a long Path allocates its many message objects.
    gc.freeze()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        spin(node, executor, stop)
    finally:
        reason = received[0] if received else "context shut down"
        node.get_logger().info(f"shutting down ({reason})")
        if not node.stop():
            node.get_logger().warning("a callback was still running at shutdown")
        executor.shutdown(timeout_sec=0)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
