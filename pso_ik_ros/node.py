"""ROS 2 node ``pso_ik``: the core solver behind a SolveIK service and a Path -> JointTrajectory
topic pair. The node only wires: it declares the parameters (:mod:`pso_ik_ros.params`), and
hands each role to its module: the robot to :mod:`.robot_source`, where the arm is to
:mod:`.robot_state`, the world objects to :mod:`.world`, Paths to :mod:`.path_pipeline` (shared
with the planning service and action of :mod:`.planning`), execution to :mod:`.execution`. All
mathematics is in :mod:`pso_ik_ros.core`."""
from __future__ import annotations

import dataclasses
import functools
import gc
import math
import queue
import signal
import sys
import threading
import traceback

import numpy as np
import rclpy
from nav_msgs.msg import Path
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.signals import SignalHandlerOptions
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from pso_ik_interfaces.msg import CollisionObject, PathStatus
from pso_ik_interfaces.srv import SolveIK

from .conversions import joint_state, matrix_to_pose
from .dual import DualServer
from .core.collision import CollisionModel
from .core.solver import COLLISION_REASONS
from .core.warmup import STAGES, start_background, warm_up
from .path_pipeline import AfterAnswer
from .params import (BY_NAME, SPECS, NodeConfig, ParameterError, build_config, declaration,
                     descriptor)
from .planning import PlanningServer
from .robot_source import StartupError, load_robot, resolve_mesh, wait_for_description
from .robot_state import RobotState
from .serving import InFlight, Serving, guarded, make_solver, solve_request, wait_for_kernels
from .world import World, object_element_name

__all__ = ["PsoIkNode", "StartupError", "main", "object_element_name", "resolve_mesh", "spin"]

# Bounded queues: a flood of Paths or requests is dropped by DDS beyond these depths instead of
# growing memory (all clients together should keep at most SERVICE_QUEUE_DEPTH requests waiting).
QUEUE_DEPTH = 10
SERVICE_QUEUE_DEPTH = 100          # requests waiting for the service; more are dropped by DDS
# (a client's own response queue is its QoS depth, 10 by default: a client that keeps more
# requests outstanding than that must create its client with a deeper QoS, or loses answers)
# Paths received while one is being solved wait here (bounded); more are refused with a status.
PATH_QUEUE_DEPTH = 10
# How long a thread may hold the interpreter while another waits [s] (Python's default is
# 5 ms): a Path being solved in its thread then delays a service request by a fraction of a
# millisecond at each hand-over, not by 5 ms.
SWITCH_INTERVAL = 2e-4
# ~/collision_markers is published at most this often while the robot moves [s] (at once at
# start-up and on every change of the world objects), when a joint moved more than MARKER_MOVE
MARKER_PERIOD = 0.2
MARKER_MOVE = 1e-3                 # [rad]


def _service_error(node, exc, request, response):
    return SolveIK.Response(success=False, message=f"internal error: {exc!r}")


def _path_error(node, exc, msg):
    status = PathStatus(poses=len(msg.poses), first_failed_index=-1,
                        message=f"internal error: {exc!r}")
    status.header.frame_id = msg.header.frame_id
    node.status_pub.publish(status)


def _parameters_error(node, exc, parameters):
    return SetParametersResult(successful=False, reason=f"internal error: {exc!r}")


def _emit(log, lines) -> None:
    """Log (severity, text) lines, as a module returned them (one call site per severity:
    rclpy refuses a second one)."""
    for severity, text in lines:
        if severity == "warning":
            log.warning(text)
        else:
            log.info(text)


# how long shutdown waits for a background warm-up stage in progress [s] (a warm cache loads
# one in well under a second; exiting while it compiles or imports can hang the interpreter)
WARMUP_JOIN_TIMEOUT = 30.0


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
        self._in_flight = InFlight()
        self._stopping = threading.Event()      # set on shutdown: a long Path ends early
        self._lock = threading.Lock()           # guards _serving
        log = self.get_logger()
        values = {spec.name: self._declare(spec) for spec in SPECS}
        try:
            config = build_config(values)
        except ParameterError as exc:
            raise StartupError(str(exc)) from exc
        try:
            loaded = load_robot(values, self._declare_read_only,
                                functools.partial(wait_for_description, self))
        except StartupError as exc:
            _emit(log, exc.log)
            raise
        _emit(log, loaded.log)
        self.robot, self.collision = loaded.robot, loaded.collision   # collision None: no model
        self._show_robot(loaded.shown)
        self.world = World(self.collision, self.robot.base_frame, log)   # ~/collision_objects
        # where the arm is: joint_states, else the last trajectory's end, else mid-range
        self.state = RobotState(self, self.robot.joint_names, self.robot.mid)
        self._markers_q = None                   # the joints ~/collision_markers last showed
        # One generator per thread: a numpy Generator must not be shared by threads.
        self._service_rng, self._path_rng, planning_rng = np.random.default_rng(
            None if config["rng_seed"] < 0 else config["rng_seed"]).spawn(3)
        # Before anything is advertised, only what a default ~/solve_ik needs (all would take a
        # minute from a cold cache); the rest, Paths first, in a thread while the service
        # answers. A request that needs a stage still warming waits and says so.
        first = ["solve", "paper"] if config["pso.preset"] == "paper" else ["solve"]
        progress = log.get_child("kernels").info
        warm_up(self.robot, stages=first, progress=progress)      # logs its own summary
        later = [s for s in STAGES if s not in first and (s != "multi" or loaded.tree)]
        warming = self._warming = start_background(self.robot, later, progress,
                                                   stop=self._stopping)
        self._wait_for_kernels = functools.partial(wait_for_kernels, warming, log, self._stopping)
        self._serving = self._build(config, self.collision)   # builds the start library now
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self._trajectory_pub = self.create_publisher(JointTrajectory, "~/joint_trajectory",
                                                     QUEUE_DEPTH)
        self.status_pub = self.create_publisher(PathStatus, "~/path_status", QUEUE_DEPTH)
        markers_pub = self.create_publisher(MarkerArray, "~/path_markers", QUEUE_DEPTH)
        # transient local: RViz started later still gets the last array
        self._collision_markers_pub = self.create_publisher(
            MarkerArray, "~/collision_markers",
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._paths: queue.Queue = queue.Queue(maxsize=PATH_QUEUE_DEPTH)
        self.create_service(SolveIK, "~/solve_ik", self._on_solve_ik,
                            qos_profile=QoSProfile(depth=SERVICE_QUEUE_DEPTH))
        self.create_subscription(Path, "~/path", self._on_path, QUEUE_DEPTH)
        self.create_subscription(CollisionObject, "~/collision_objects",
                                 self._on_collision_object, QUEUE_DEPTH)
        # ~/plan_path, ~/plan_cartesian_path, and the Path pipeline the ~/path topic shares
        self._planning = PlanningServer(
            name=self.get_fully_qualified_name(), namespace=self.get_namespace(),
            context=self.context, log=log, robot=self.robot, state=self.state,
            serving=self.serving, markers_pub=markers_pub, now=lambda: self.get_clock().now()
            .to_msg(), wait_for_kernels=self._wait_for_kernels, stopping=self._stopping,
            in_flight=self._in_flight, rng=planning_rng)
        self.paths = self._planning.pipeline
        # a robot with several tips: ~/solve_multi_ik and the dual paths, on a helper node
        self._dual = None if loaded.tree is None else DualServer(
            name=self.get_fully_qualified_name(), namespace=self.get_namespace(),
            context=self.context, log=log, tree=loaded.tree, collision=loaded.tree_collision,
            serving=self.serving, now=lambda: self.get_clock().now().to_msg(),
            stopping=self._stopping, in_flight=self._in_flight, rng=planning_rng.spawn(1)[0],
            wait_for_kernels=self._wait_for_kernels)
        if self._dual is not None:
            self.paths.widen = self._dual.widen        # trajectories over every joint
        self._path_thread = threading.Thread(target=self._path_worker, name="pso_ik paths",
                                             daemon=True)
        self._path_thread.start()
        self._publish_collision_markers()
        self.create_timer(MARKER_PERIOD, self._on_marker_timer)
        log.info(f"serving {self.robot.name} ({self.robot.dof} joints, base frame "
                 f"'{self.robot.base_frame}'), PSO preset '{config['pso.preset']}', tolerances "
                 f"{config['position_tolerance']:g} m / {config['orientation_tolerance']:g} rad, "
                 f"mode {config['mode']} (search {1e3 * config['search_timeout']:g} ms)")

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

    def _show_robot(self, shown: dict) -> None:
        """Show the loaded robot in the robot.* not given (refused once the callbacks exist)."""
        try:
            self.set_parameters([Parameter(name, value=value) for name, value in shown.items()])
        except Exception as exc:  # noqa: BLE001 - informative only: never stop start-up
            self.get_logger().warning(f"robot.* parameters not filled in: {exc!r}")

    def _declare_read_only(self, name: str, kind: str, text: str):
        """Declare a read-only parameter outside SPECS (robot.collision.<element>.*)."""
        types = {"integer": Parameter.Type.INTEGER, "floats": Parameter.Type.DOUBLE_ARRAY}
        try:
            return self.declare_parameter(name, types[kind], ParameterDescriptor(
                description=f"{text}; read-only", read_only=True)).value
        except Exception as exc:  # noqa: BLE001 - rclpy raises several types
            raise StartupError(f"parameter {name}: {exc} (expected "
                               f"{'an integer' if kind == 'integer' else 'floats'})") from exc

    # ---------------------------------------------------------------- parameters

    def serving(self) -> Serving:
        """The parameters and solvers in force, taken once per request."""
        with self._lock:
            return self._serving

    def _build(self, config: NodeConfig, world: CollisionModel | None) -> Serving:
        """The solvers of a parameter snapshot and a world (once per change, not per request)."""
        return Serving(config, make_solver(self.robot, config, self._service_rng, world),
                       make_solver(self.robot, config, self._path_rng, world), world)

    def _proposed(self, parameters) -> NodeConfig:
        values = dict(self.serving().config.values)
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

    @guarded("solve_ik", _service_error)
    def _on_solve_ik(self, request, response):
        log = self.get_logger()
        serving = self.serving()
        config, solver = serving.config, serving.service_solver
        try:
            asked = solve_request(request, config, self.paths)
        except ValueError as exc:
            response.success, response.message = False, f"refused: {exc}"
            log.warning(f"solve_ik {response.message}")
            return response
        avoid, count, goals = not request.ignore_collisions, asked.count, asked.goals
        waited = ("" if count == 1 and not goals.searches
                  else self._wait_for_kernels("modes", "a solve_ik search"))
        if count == 1 and not goals.searches:      # tolerance= only when not exact
            results = [solver.solve(asked.target, seed=asked.seed, avoid_collisions=avoid,
                                    **asked.solver_options)]
        else:
            results = solver.solve_many(asked.target, count, seed=asked.seed,
                                        timeout=config["search_timeout"],
                                        distinct=config["solutions_distinct"], mode=goals,
                                        avoid_collisions=avoid, **asked.solver_options)
        result = results[0]
        response.seed_source = asked.start.source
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
        for field in ("goal_cost", "position_error", "orientation_error", "generations",
                      "solve_time"):
            setattr(response, field, getattr(result, field))
        response.reached = matrix_to_pose(result.pose)
        # Debug, as MoveIt's kinematics plugins log each solve: a client calling hundreds of
        # times a second must not flood /rosout; the response carries the same text.
        log.debug(f"solve_ik ({result.mode}): {response.message}; errors "
                  f"{result.position_error:.3g} m, {result.orientation_error:.3g} rad; "
                  f"clearance {clearance:.4g} m; "
                  f"goal cost {result.goal_cost:.6g}; {result.generations} generations, "
                  f"{result.solve_time * 1e3:.3f} ms")
        return response

    # ---------------------------------------------------------------- collision objects

    @guarded("collision object", lambda node, exc, msg: None)
    def _on_collision_object(self, msg: CollisionObject):
        """ADD, replace or REMOVE a world object (:class:`.world.World`); new solvers for the
        new world in one step (in-flight solves and Paths keep theirs)."""
        if not self.world.apply(msg, self.serving().config["quaternion_norm_tolerance"]):
            return
        serving = self._build(self.serving().config, self.world.model())
        with self._lock:
            self._serving = serving
        self._publish_collision_markers()

    @guarded("collision markers", lambda node, exc: None)
    def _on_marker_timer(self):
        q = self.state.current(self.serving().config["joint_state_timeout"]).q
        if self._markers_q is None or np.max(np.abs(q - self._markers_q)) > MARKER_MOVE:
            self._publish_collision_markers()

    def _publish_collision_markers(self):
        """~/collision_markers: the robot's capsules at its current state (joint_states, else
        the last trajectory's end, else mid-range) and the world objects."""
        q = self.state.current(self.serving().config["joint_state_timeout"]).q
        self._markers_q = q
        self._collision_markers_pub.publish(self.world.markers(
            q, self.get_clock().now().to_msg()))

    # ---------------------------------------------------------------- path

    @guarded("path", _path_error)
    def _on_path(self, msg: Path):
        """Queue the Path for the path thread; refuse it when PATH_QUEUE_DEPTH are waiting."""
        try:
            self._paths.put_nowait(msg)
        except queue.Full:
            status = self.paths.path_status(msg)
            self.paths.refuse(status, f"{PATH_QUEUE_DEPTH} Paths are already waiting to be "
                                      "solved")
            self.status_pub.publish(status)

    def _path_worker(self):
        """The path thread: solves queued Paths one after another until shutdown."""
        while not self._stopping.is_set():
            try:
                msg = self._paths.get(timeout=0.1)
            except queue.Empty:
                continue
            self._answer_path(msg)

    @guarded("path", _path_error)
    def _answer_path(self, msg: Path):
        """A Path from the topic: planned from the current state; the trajectory published
        when complete (or, with allow_partial_path, its solved prefix), and with the execute
        parameter sent to controller_action; its end is then the fallback state. The
        ~/path_markers (whenever planning ran) follow the status (before an execution: the
        trajectory, then the markers, then the execution and its status)."""
        paths = self.paths
        status = paths.path_status(msg)
        serving = self.serving()
        config = serving.config
        start = self.state.current(config["joint_state_timeout"])
        later = AfterAnswer(self.get_logger())      # the markers, once the answer is out
        try:
            planned = paths.plan_message(msg, status, config, serving.path_solver, start,
                                         config["allow_partial_path"], self._stopping.is_set,
                                         later=later)
            if planned is not None:
                self._trajectory_pub.publish(planned.trajectory)
                if config["execute"]:
                    later.run()                     # the markers show the Path as it moves
                    paths.execute(planned, status, self._stopping.is_set)
                else:
                    self.state.trajectory_ended_at(planned.last)
            self.status_pub.publish(status)
        finally:
            later.run()                             # after the status; also when one raised

    # ---------------------------------------------------------------- life cycle

    def stop(self, timeout: float = 1.5) -> bool:
        """Ask running callbacks to end (a Path stops at its next pose) and wait for them [s]."""
        self._stopping.set()
        idle = self._in_flight.wait_idle(timeout)
        self._path_thread.join(timeout)
        planning = self._planning.stop(timeout)
        if self._dual is not None:
            planning = self._dual.stop(timeout) and planning
        warmed = self._warming.join(WARMUP_JOIN_TIMEOUT)    # the stage loading now, if any
        return idle and planning and warmed and not self._path_thread.is_alive()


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
    executor = (EventsExecutor() if node.get_parameter("executor").value == "events"
                else SingleThreadedExecutor())
    executor.add_node(node)
    node.get_logger().debug(f"callbacks on rclpy's {type(executor).__name__}")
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
