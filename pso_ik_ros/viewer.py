"""ROS 2 node ``pso_ik_viewer``: the pso_ik node's robot, paths and obstacles, live in a browser
(viser), with a target gizmo to drag; for installs without RViz (the ros-jazzy-* wheels).

    ros2 run pso_ik_ros pso_ik_viewer                       # then open the URL it prints
    ros2 run pso_ik_ros pso_ik_viewer --ros-args -r __ns:=/right -p port:=8081

It is a client of the pso_ik node ``ik_node`` (relative: in the viewer's namespace) like any
other; nothing it does blocks that node, and nothing in the page blocks the viewer's executor
(service calls are asynchronous; page callbacks only queue work for the executor's thread).

Shown, in the robot's base frame:
- the robot at ``joint_states`` (relative topic), from its URDF: the viewer's
  ``robot_description`` parameter, else the ``robot_description`` topic (transient local), else
  ``robot_config`` (a built-in robot or params file, as the pso_ik node takes it; its URDF as
  ``pso-ik-urdf`` writes it), else the pso_ik node's own ``robot_description`` /
  ``robot_config`` parameters; visual meshes where ``package://`` resolves (ament index), and
  always the collision capsules of ``<ik_node>/collision_markers`` (the robot alone when its
  URDF has no visual that loaded);
- a ghost (translucent) at the last answer when it differs from the current state;
- the last Path's markers from ``<ik_node>/path_markers`` and the world objects from
  ``<ik_node>/collision_markers``;
- a status line: the last answer, solved or refused and why.

Interaction: the gizmo calls ``<ik_node>/solve_ik`` (at most one request in flight; the last
pose moved to while one is out is sent when it returns); a mode dropdown; "plan a square here"
(``<ik_node>/plan_path``); "execute" it (plan_path with execute, enabled while the controller's
FollowJointTrajectory server is there); "add box" / "add sphere" at the gizmo and "clear
objects" (``<ik_node>/collision_objects``).
"""
from __future__ import annotations

import itertools
import queue
import signal
import sys
import threading

import numpy as np
import rclpy
from control_msgs.action import FollowJointTrajectory
from rcl_interfaces.srv import GetParameters
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from pso_ik_interfaces.msg import CollisionObject, PathStatus
from pso_ik_interfaces.srv import PlanPath, SolveIK

from .core import MODES
from .viewer_requests import (SPHERE_RADIUS, LatestSolve, clear_message, obstacle_message,
                              path_request, square_request)
from .viewer_scene import (MarkerLayer, RobotDisplay, UrdfModel, matrix_from_wxyz,
                           mesh_filename_handler, wxyz_from_matrix)
from .viewer_sources import JointStatesTaker, resolve_name, share_directory, urdf_of_config

__all__ = ["SPHERE_RADIUS", "ViewerNode", "main", "urdf_of_config"]

MAX_RATE = 10.0                   # [Hz] default: the robot is redrawn at most this often
MIN_MOTION = 1e-4                 # [rad] default: a joint moved less than this is not redrawn
CONTROLLER_CHECK_PERIOD = 1.0     # [s] between checks whether the controller is there (and
                                  # retries of a solve_ik waiting for the service)
GHOST_MOVE = 1e-3                 # [rad] the ghost shows when the answer is this far from q
GHOST_COLOR, GHOST_OPACITY = (1.0, 0.55, 0.1), 0.45
GIZMO_SCALE = 0.2


def _declare(node: Node, name: str, default, description: str):
    from rcl_interfaces.msg import ParameterDescriptor
    return node.declare_parameter(name, default, ParameterDescriptor(description=description)
                                  ).value


class ViewerNode(Node):
    """The viewer (module docstring). ``server``: the viser server it serves (started here);
    :attr:`robot` / :attr:`ghost` the :class:`.viewer_scene.RobotDisplay` of the current state
    and of the last answer (None until a URDF is loaded); :attr:`markers` the
    :class:`.viewer_scene.MarkerLayer`; :attr:`answers` counts solve_ik answers received and
    :attr:`last_answer` holds the latest (SolveIK.Response), :attr:`last_plan` the latest
    plan_path answer of "plan a square here" / "execute" (PlanPath.Response)."""

    def __init__(self, **kwargs):
        super().__init__("pso_ik_viewer", **kwargs)
        import viser

        self.host = _declare(self, "host", "127.0.0.1", "address the page is served on "
                             "(loopback unless told otherwise; 0.0.0.0: every interface)")
        self.port = _declare(self, "port", 8080, "TCP port of the page")
        ik_node = _declare(self, "ik_node", "pso_ik", "the pso_ik node shown and driven "
                           "(relative names resolve in the viewer's namespace)")
        self._description = _declare(self, "robot_description", "", "the robot's URDF; empty: "
                                     "the robot_description topic, robot_config, or the "
                                     "pso_ik node's")
        self._config = _declare(self, "robot_config", "", "built-in robot or params file (as "
                                "the pso_ik node's robot_config); empty: see robot_description")
        controller = _declare(self, "controller_action",
                              "joint_trajectory_controller/follow_joint_trajectory",
                              "the FollowJointTrajectory action execute needs (as the pso_ik "
                              "node's controller_action)")
        self.max_rate = float(_declare(self, "max_rate", MAX_RATE, "the robot is redrawn at "
                                       "most this often [Hz], whatever the joint_states rate"))
        self.min_motion = float(_declare(self, "min_motion", MIN_MOTION, "joint_states that "
                                         "move no joint more than this [rad] are not redrawn"))
        if not (np.isfinite(self.max_rate) and self.max_rate > 0):
            raise ValueError(f"max_rate must be a finite rate > 0 [Hz], got {self.max_rate}")
        if not (np.isfinite(self.min_motion) and self.min_motion >= 0):
            raise ValueError(f"min_motion must be finite and >= 0 [rad], got {self.min_motion}")
        self.ik_name = resolve_name(self.get_namespace(), ik_node)
        log = self.get_logger()
        self._actions: queue.Queue = queue.Queue()
        self._lock = threading.Lock()
        self._q_by_name: dict[str, float] = {}
        self._state_changed = False
        self.robot: RobotDisplay | None = None
        self.ghost: RobotDisplay | None = None
        self.answers = 0
        self.last_answer = None
        self.last_plan = None
        self.redraws = 0                           # times the robot was redrawn
        self._last_square: np.ndarray | None = None
        self._object_ids = itertools.count(1)
        self._warned: set[str] = set()
        self.status_text = ""
        self.problems: list[str] = []              # every warning and error logged, in order

        self.server = viser.ViserServer(host=self.host, port=self.port, verbose=False)
        self.url = f"http://{'localhost' if self.host in ('127.0.0.1', '::1') else self.host}" \
                   f":{self.server.get_port()}"
        self.server.scene.set_up_direction("+z")
        self.server.scene.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1,
                                   plane="xy")
        self.markers = MarkerLayer(self.server)
        self.server.on_client_connect(self._aim_camera)
        self.gizmo = self.server.scene.add_transform_controls("/target", scale=GIZMO_SCALE,
                                                              visible=False)
        self.gizmo.on_update(lambda _event: self.act("solve", self._gizmo_pose()))
        self._build_gui(viser)

        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.solve_requests = LatestSolve(
            self.create_client(SolveIK, f"{self.ik_name}/solve_ik"),
            lambda: "" if self.mode.value == "node default" else self.mode.value,
            self._on_solved, lambda exc: self._set_status(f"solve_ik failed: {exc!r}"))
        self._plan = self.create_client(PlanPath, f"{self.ik_name}/plan_path")
        self._parameters = self.create_client(GetParameters,
                                              f"{self.ik_name}/get_parameters")
        self._objects = self.create_publisher(CollisionObject,
                                              f"{self.ik_name}/collision_objects", 10)
        self._controller = ActionClient(self, FollowJointTrajectory, controller)
        self._states = JointStatesTaker(self, self.resolve_topic_name("joint_states"))
        self.create_subscription(String, "robot_description", self._on_description, qos)
        self.create_subscription(MarkerArray, f"{self.ik_name}/path_markers",
                                 self._on_markers, 10)
        self.create_subscription(MarkerArray, f"{self.ik_name}/collision_markers",
                                 self._on_markers, qos)
        self.create_subscription(PathStatus, f"{self.ik_name}/path_status",
                                 self._on_path_status, 10)
        self.create_timer(1.0 / self.max_rate, self._on_render)
        # page actions wake the executor through this (no polling timer)
        self._wake = self.create_guard_condition(self._on_actions)
        self.create_timer(CONTROLLER_CHECK_PERIOD, self._on_controller_check)
        if self._description:
            self._load(self._description, "the robot_description parameter")
        elif self._config:
            self._load_config(self._config, "the robot_config parameter")
        else:
            self._ask_ik_node()
        log.info(f"serving the viewer of {self.ik_name} at {self.url}")

    # ---------------------------------------------------------------- page

    def _build_gui(self, viser) -> None:
        gui = self.server.gui
        self.status = gui.add_markdown("**status:** waiting for the robot")
        self.mode = gui.add_dropdown("mode", ("node default",) + tuple(MODES) + ("custom",),
                                     initial_value="node default")
        square = gui.add_button("plan a square here")
        square.on_click(lambda _event: self.act("square", self._gizmo_pose()))
        self.execute = gui.add_button("execute", disabled=True)
        self.execute.on_click(lambda _event: self.act("execute"))
        box = gui.add_button("add box")
        box.on_click(lambda _event: self.act("box", self._gizmo_pose()))
        sphere = gui.add_button("add sphere")
        sphere.on_click(lambda _event: self.act("sphere", self._gizmo_pose()))
        clear = gui.add_button("clear objects")
        clear.on_click(lambda _event: self.act("clear"))
        self.show_capsules = gui.add_checkbox("capsules", initial_value=True)
        self.show_capsules.on_update(lambda _event: self._show_capsules())

    def act(self, kind: str, pose: np.ndarray | None = None) -> None:
        """Queue a page action for the executor's thread, as its button does: "square",
        "execute", "box", "sphere" (at ``pose`` (4, 4) [m]), "clear", or "solve" (``pose``,
        as a gizmo move)."""
        self._actions.put((kind, pose))
        self._wake.trigger()

    def _aim_camera(self, client) -> None:
        """A new page looks at the robot from the front-right, above (its links at q = 0)."""
        robot = self.robot
        if robot is None:
            return
        origins = np.array([pose[:3, 3] for pose in robot.model.link_poses(
            np.zeros(len(robot.model.joint_names))).values()])
        centre = 0.5 * (origins.min(axis=0) + origins.max(axis=0))
        size = max(float(np.ptp(origins, axis=0).max()), 0.5)
        client.camera.up_direction = (0.0, 0.0, 1.0)
        # position first: viser's position setter moves the look-at point along with it
        client.camera.position = tuple(centre + size * np.array([1.4, -1.0, 0.5]))
        client.camera.look_at = tuple(centre)

    def _gizmo_pose(self) -> np.ndarray:
        return matrix_from_wxyz(self.gizmo.wxyz, self.gizmo.position)

    def move_target(self, pose: np.ndarray) -> None:
        """Put the gizmo at ``pose`` (4, 4) [m] and ask for its solution, as dragging it does."""
        self.gizmo.position = np.asarray(pose)[:3, 3]
        self.gizmo.wxyz = wxyz_from_matrix(pose)
        self.act("solve", np.array(pose, dtype=float))

    def _set_status(self, text: str) -> None:
        self.status_text = text
        self.status.content = f"**status:** {text}"

    # ---------------------------------------------------------------- robot

    def _warn_once(self, text: str) -> None:
        if text not in self._warned:
            self._warned.add(text)
            self.problems.append(text)
            self.get_logger().warning(text)

    def _error(self, text: str) -> None:
        self.problems.append(text)
        self.get_logger().error(text)

    def _load(self, urdf: str, source: str) -> bool:
        """Show the robot of ``urdf`` (replacing the one shown); a bad URDF is logged and the
        robot shown stays."""
        try:
            model = UrdfModel(urdf, mesh_filename_handler(share_directory))
            ghost_model = UrdfModel(urdf, mesh_filename_handler(share_directory))
        except ValueError as exc:
            self._error(f"{source}: {exc}; the robot shown is unchanged")
            return False
        with self._lock:
            for display in (self.robot, self.ghost):
                if display is not None:
                    display.remove()
            self.robot = RobotDisplay(self.server, model, "robot")
            self.ghost = RobotDisplay(self.server, ghost_model, "ghost", color=GHOST_COLOR,
                                      opacity=GHOST_OPACITY)
            self.ghost.visible = False
            self._state_changed = True
        missing = model.visuals - len(model.geometry)
        self.get_logger().info(
            f"robot {model.name} from {source}: {len(model.joint_names)} joints, "
            f"{len(model.geometry)} of {model.visuals} visuals loaded"
            + (f" ({missing} missing: their meshes could not be found)" if missing else ""))
        self._set_status(f"robot {model.name}")
        return True

    def _load_config(self, config: str, source: str) -> bool:
        try:
            urdf = urdf_of_config(config)
        except Exception as exc:  # noqa: BLE001 - ConfigError, OSError, ValueError
            self._error(f"{source} {config!r}: {exc}")
            return False
        return self._load(urdf, f"{source} {config!r}")

    def _ask_ik_node(self) -> None:
        """The pso_ik node's robot_description, else its robot_config (asynchronously)."""
        def answered(future):
            try:
                values = [parameter_value_to_python(v) for v in future.result().values]
            except Exception as exc:  # noqa: BLE001
                self._error(f"{self.ik_name}/get_parameters: {exc!r}")
                return
            description, config = (values + ["", ""])[:2]
            if description:
                self._load(description, f"{self.ik_name}'s robot_description")
            elif config:
                self._load_config(config, f"{self.ik_name}'s robot_config")

        def ask():
            if self.robot is not None:
                return
            if not self._parameters.service_is_ready():
                return
            timer.cancel()
            self._parameters.call_async(GetParameters.Request(
                names=["robot_description", "robot_config"])).add_done_callback(answered)

        timer = self.create_timer(0.2, ask)

    def _on_description(self, msg: String) -> None:
        if not self._description:
            self._load(msg.data, "the robot_description topic")

    def _on_joint_states(self, msg: JointState) -> None:
        if len(msg.name) != len(msg.position):
            self._warn_once(f"joint_states with {len(msg.name)} names and {len(msg.position)} "
                            f"positions: not shown (logged once)")
            return
        values = dict(zip(msg.name, msg.position))
        if not all(np.isfinite(v) for v in values.values()):
            self._warn_once("joint_states with a non-finite position: not shown (logged once)")
            return
        with self._lock:
            self._q_by_name.update(values)
            self._state_changed = True

    def current_q(self) -> np.ndarray | None:
        """The current state in the URDF's joint order [rad] (None: no robot yet)."""
        with self._lock:
            if self.robot is None:
                return None
            return self.robot.model.configuration(self._q_by_name)

    def _on_render(self) -> None:
        """At most max_rate: the joint_states arrived since, then the robot redrawn when a
        joint moved more than min_motion since it was last drawn (the links that moved)."""
        latest = self._states.take()
        if latest is not None:
            self._on_joint_states(latest)
        with self._lock:
            if self.robot is None or not self._state_changed:
                return
            self._state_changed = False
            robot, q = self.robot, self.robot.model.configuration(self._q_by_name)
        if robot.q is not None and np.max(np.abs(q - robot.q), initial=0.0) <= self.min_motion:
            return
        try:
            with self.server.atomic():
                robot.show(q)
            self.redraws += 1
        except ValueError as exc:
            self._warn_once(f"robot not drawn: {exc}")
            return
        if not self.gizmo.visible and self._q_by_name:   # it starts at the tool of a real
            # state (not the q = 0 the robot is first drawn at, before any joint_states)
            self.gizmo.position, self.gizmo.wxyz = self._tool_pose(robot, q)
            self.gizmo.visible = True
        self._update_ghost()

    def _tool_pose(self, display: RobotDisplay, q):
        frame = display.frames[display.model.tips[0]]
        return np.array(frame.position), np.array(frame.wxyz)

    def _update_ghost(self) -> None:
        ghost, answer = self.ghost, self.last_answer
        if ghost is None or answer is None or not len(answer.solution.name):
            return
        q_now = self.current_q()
        q = ghost.model.configuration(dict(zip(answer.solution.name,
                                               answer.solution.position)))
        if ghost.q is None or np.max(np.abs(ghost.q - q)) > 0:
            ghost.show(q)
        ghost.visible = bool(np.max(np.abs(q - q_now)) > GHOST_MOVE)

    # ---------------------------------------------------------------- markers

    def _on_markers(self, msg: MarkerArray) -> None:
        problems = self.markers.apply(msg.markers)
        for problem in problems:
            self._warn_once(f"marker not drawn: {problem}")
        self._show_capsules()

    def _show_capsules(self) -> None:
        shown = self.show_capsules.value
        for (ns, _), (_, handle) in self.markers.handles.items():
            if ns.endswith("/robot"):
                handle.visible = shown

    def _on_path_status(self, msg: PathStatus) -> None:
        self._set_status(f"path: {msg.message or ('planned' if msg.published else 'refused')}"
                         f" ({msg.poses} poses)")

    # ---------------------------------------------------------------- actions

    def _on_actions(self) -> None:
        """Page actions, in this (the executor's) thread; service calls never wait here."""
        latest_solve = None
        while True:
            try:
                kind, value = self._actions.get_nowait()
            except queue.Empty:
                break
            if kind == "solve":
                latest_solve = value            # only the last pose moved to counts
            else:
                self._do(kind, value)
        if latest_solve is not None:
            self.solve_requests.want(latest_solve)

    def _on_solved(self, answer) -> None:
        self.answers += 1
        self.last_answer = answer
        self._set_status(answer.message if answer.success else f"not solved: {answer.message}")
        self._update_ghost()

    def _do(self, kind: str, pose) -> None:
        if kind in ("square", "execute"):
            if kind == "square":
                self._last_square, request = square_request(pose, execute=False)
            elif self._last_square is None:
                self._set_status("execute: plan a square first")
                return
            else:
                request = path_request(self._last_square, execute=True)
            if not self._plan.service_is_ready():
                self._set_status(f"{self.ik_name}/plan_path is not there")
                return
            self._set_status(f"{'executing' if kind == 'execute' else 'planning'} a square")
            self._plan.call_async(request).add_done_callback(self._on_planned)
        elif kind in ("box", "sphere"):
            name = f"viewer_{kind}_{next(self._object_ids)}"
            self._objects.publish(obstacle_message(kind, pose, name))
            self._set_status(f"added {name}")
        elif kind == "clear":
            self._objects.publish(clear_message())
            self._set_status("objects cleared")

    def _on_planned(self, future) -> None:
        try:
            self.last_plan = future.result()
            status = self.last_plan.status
        except Exception as exc:  # noqa: BLE001
            self._set_status(f"plan_path failed: {exc!r}")
            return
        self._set_status(f"square: {status.message}")

    def _on_controller_check(self) -> None:
        self.execute.disabled = not self._controller.server_is_ready()
        self.solve_requests.send()              # one waiting for the service, or timed out

    @property
    def joint_states(self) -> int:
        """joint_states messages taken (shown or not; at most one per redraw period)."""
        return self._states.taken

    def stop(self) -> None:
        self.server.stop()
        self._states.destroy()


def main(args=None):
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001
        print(f"[FATAL] [pso_ik_viewer]: cannot start: {exc}", file=sys.stderr)
        sys.exit(1)
    stop = threading.Event()
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda *_: stop.set())
    try:
        node = ViewerNode()
    except OSError as exc:                      # the port is taken
        rclpy.logging.get_logger("pso_ik_viewer").fatal(f"cannot serve the page: {exc}")
        rclpy.try_shutdown()
        sys.exit(1)
    print(f"pso_ik_viewer: open {node.url}", flush=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        node.stop()
        executor.shutdown(timeout_sec=0)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
