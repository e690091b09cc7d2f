"""Where the node's robot comes from: DH parameters (robot_config, robot.* on top), a URDF params
file, or a URDF from the robot_description parameter or topic; its collision model (robot.collision
or the URDF's <collision> elements, the SRDF's disabled pairs on top).

:func:`load_robot` takes the declared parameter values and returns everything it loaded as one
:class:`LoadedRobot`; the node declares the parameters and passes in the two things that need
the Node API: declaring robot.collision.<element>.* and waiting for the robot_description topic
(:func:`wait_for_description` with its node bound).
"""
from __future__ import annotations

import dataclasses
import time
from typing import Callable, NamedTuple

import numpy as np
import rclpy
from ament_index_python.packages import get_package_share_directory
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_msgs.msg import String

from .core import ConfigError, collision_sources, robot_from_params, robot_from_urdf
from .core.collision import CollisionModel
from .core.collision_sources import collision_from_params, collision_from_urdf, \
    srdf_disabled_pairs
from .core.loading import flat_parameters, tree_from_params
from .core.tree import RobotTree
from .params import BY_NAME

ROBOT_SHOWN = ("robot.name", "robot.base_frame", "robot.tool_frame", "robot.joint_names",
               "robot.lower", "robot.upper", "robot.max_velocity", "robot.max_acceleration",
               "robot.home")


# robot.collision.<element>.<field>: (field, kind, description)
COLLISION_FIELDS = (
    ("body", "integer", "body of the collision element: 0 the base, j the body moved by joints "
     "0 .. j-1"),
    ("capsules", "floats", "capsules of the collision element, 7 numbers each: ax ay az bx by bz "
     "radius [m], in its body's frame"))


class StartupError(RuntimeError):
    """A parameter the node cannot start with; the message names it. ``log`` holds the
    (severity, text) lines of what was loaded before it."""

    def __init__(self, message: str, log=()):
        super().__init__(message)
        self.log = list(log)


class LoadedRobot(NamedTuple):
    """What :func:`load_robot` loaded. For a robot with several tips (``tree``, a
    :class:`.core.tree.RobotTree`), ``robot`` is its first tip's serial robot (``~/solve_ik`` and
    the Paths move it; the other tips' joints stay where they are) and ``collision`` that
    robot's own model; ``tree_collision`` is the whole tree's."""

    robot: object                          # core.Robot
    collision: CollisionModel | None       # the robot's own model, None: no geometry
    shown: dict                            # robot.* not given -> the loaded value (plain types)
    log: list                              # (severity, text): "info" or "warning"
    tree: RobotTree | None = None          # several tips: the whole robot
    tree_collision: CollisionModel | None = None


def resolve_mesh(filename: str) -> bytes:
    """A URDF mesh's bytes by the core's resolver
    (:func:`.core.collision_sources.resolve_mesh`) with ``package://`` looked up in the ament
    index (the package's share directory); its MeshNotFound says why a mesh cannot be found
    (the link then goes without that geometry, with a warning)."""
    return collision_sources.resolve_mesh(filename, get_package_share_directory)


def load_robot(values: dict, declare: Callable[[str, str, str], object],
               wait_for_description: Callable[[float], tuple]) -> LoadedRobot:
    """The robot from robot_description (parameter, or topic), else from DH parameters, with
    its collision model and the robot.* values to show. ``values``: the node's parameters by
    name; ``declare(name, kind, description)`` declares a read-only parameter (kind "integer"
    or "floats", :data:`COLLISION_FIELDS`) and returns its value;
    ``wait_for_description(timeout)`` returns (urdf, topic name) from the robot_description
    topic. StartupError naming what is wrong."""
    log: list = []
    if not values["robot_description"] and not (values["base_link"] or values["tip_link"]):
        tree = _tree(values["robot_config"], values, log)
        if tree is not None:
            return tree
    try:
        robot, source, srdf = _robot(values, declare, wait_for_description, log)
        collision = _collision(values, robot, source, srdf, log)
    except StartupError as exc:
        exc.log = log + exc.log
        raise
    return LoadedRobot(robot, collision, _shown(values, robot, source), log)


def _tree(config: str, values: dict, log: list) -> LoadedRobot | None:
    """A robot_config with several tips (``robot.tree``, e.g. sda20d_dual), or None: the tree,
    its first tip as the serial robot, and both collision models. The robot.* parameters do not
    apply to a tree (its file defines it); StartupError naming what is wrong."""
    try:
        flat = flat_parameters(config)
        if "robot.tree.first" not in flat:
            return None
        tree = tree_from_params(flat, source=f"robot_config {config!r}")
        first = tree.tips[0]
        own = collision_from_params(first, flat_parameters(flat["robot.tree.first"]),
                                    source=f"robot_config {flat['robot.tree.first']!r}")
        whole = collision_from_params(tree, flat, source=f"robot_config {config!r}")
    except (ConfigError, ValueError) as exc:
        raise StartupError(f"robot: {exc}") from exc
    given = sorted(name for name, value in values.items()
                   if name.startswith("robot.") and value is not None)
    if given:
        raise StartupError(f"parameters {', '.join(given)} do not apply to robot_config "
                           f"{config!r}, a robot with several tips (its file defines it)")
    log.append(("info", f"robot {tree.name} from robot_config {config!r}: {tree.dof} joints, "
                        f"tips {', '.join(tree.tip_names)}; ~/solve_ik, ~/path and ~/plan_path "
                        f"move tip {first.tool_frame} ({first.dof} joints: "
                        f"{', '.join(first.joint_names)}), the other joints stay where they "
                        f"are; ~/solve_multi_ik and ~/plan_dual_path move all of them"))
    for name, model in ((f"{first.name} ({first.tool_frame})", own), (tree.name, whole)):
        if model is not None:
            log.append(("info", f"collision model of {name}: {len(model.elements)} elements, "
                                f"{len(model.pairs)} element pairs checked"))
    return LoadedRobot(first, own, _shown(values, first, ("tree",)), log, tree, whole)


def _robot(values, declare, wait_for_description, log):
    """(robot, collision source, the SRDF of a URDF params file or '')."""
    given = {name: value for name, value in values.items()
             if name.startswith("robot.") and value is not None}
    srdf = ""
    try:
        urdf = _urdf_source(values, wait_for_description)
        if urdf is not None:
            *urdf, srdf = urdf
            robot = _robot_from_urdf(*urdf, given, log)
            source = ("urdf", *urdf[:3])
        elif "robot.joint_names" in given:   # the parameters describe a whole robot
            flat = {**given, **_declare_collision(declare, given, {})}
            robot = robot_from_params(flat, source="parameters")
            source = ("dh", flat, "parameters")
        else:                                # robot_config, with any robot.* set on top
            config = values["robot_config"]
            base = flat_parameters(config)
            flat = {**base, **given, **_declare_collision(declare, given, base)}
            where = f"robot_config {config!r} + parameters"
            robot = robot_from_params(flat, source=where)
            source = ("dh", flat, where)
    except ConfigError as exc:
        raise StartupError(f"robot: {exc}") from exc
    if robot.max_velocity is None:
        raise StartupError("parameter robot.max_velocity is required by the node: it times "
                           "the published trajectories (rad/s, one per joint; a URDF gives "
                           "them as <limit velocity=...>)")
    return robot, source, srdf


def _declare_collision(declare, given, base) -> dict:
    """Declare robot.collision.<name>.body and .capsules for the element names of
    robot.collision.elements (the parameter, else ``base``'s: robot_config's); the ones that
    are set, by name."""
    names = given.get("robot.collision.elements") or base.get("robot.collision.elements")
    if not isinstance(names, (list, tuple)):
        return {}
    found = {}
    for name in names:
        for field, kind, text in COLLISION_FIELDS:
            parameter = f"robot.collision.{name}.{field}"
            value = declare(parameter, kind, text)
            if value is not None:
                found[parameter] = list(value) if field == "capsules" else value
    return found


def wait_for_description(node, timeout: float) -> tuple:
    """The URDF from robot_description (std_msgs/String, transient local, as
    robot_state_publisher publishes it; a relative name: <namespace>/robot_description),
    waited for by ``node`` at start-up: (urdf, the topic's name)."""
    received = []
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    subscription = node.create_subscription(String, "robot_description",
                                            lambda msg: received.append(msg.data), qos)
    topic = subscription.topic_name
    node.get_logger().info(f"waiting up to {timeout:g} s for {topic}")
    deadline = time.monotonic() + timeout
    while not received and time.monotonic() < deadline and node.context.ok():
        rclpy.spin_once(node, timeout_sec=0.1)
    node.destroy_subscription(subscription)
    if not received:
        raise StartupError(f"parameter robot_description is empty and nothing arrived on "
                           f"{topic} within robot_description_timeout = {timeout:g} s")
    return received[0], topic


def _urdf_source(values, wait_for_description):
    """(urdf, base_link, tip_link, where from, SRDF of a URDF params file), or None for a DH
    robot."""
    urdf, base, tip = (values[k] for k in ("robot_description", "base_link", "tip_link"))
    srdf = ""
    if not urdf and not (base or tip):
        config = flat_parameters(values["robot_config"])   # a URDF params file?
        if "robot_description" not in config:
            return None
        urdf, base, tip = (config.get(k, "") for k in ("robot_description", "base_link",
                                                       "tip_link"))
        srdf = config.get("robot_description_semantic", "") or ""
        where = f"robot_config {values['robot_config']!r}"
    else:
        where = "parameter robot_description"
    for name, link in (("base_link", base), ("tip_link", tip)):
        if not link:
            raise StartupError(f"parameter {name} is empty: a URDF robot needs base_link "
                               "and tip_link, the ends of the chain to solve")
    if not urdf:
        urdf, topic = wait_for_description(values["robot_description_timeout"])
        where = f"topic {topic}"
    return urdf, base, tip, where, srdf


def _robot_from_urdf(urdf, base, tip, where, given, log):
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
    log.append(("info",
                f"robot from {where}: {robot.dof} joints {base} -> {tip} "
                f"({', '.join(robot.joint_names)}); robot_config and the DH robot.* parameters "
                f"are not used (robot.max_velocity and robot.max_acceleration apply)"
                + (f" (ignored: {', '.join(ignored)})" if ignored else "")))
    return robot


def _collision(values, robot, source, srdf_from_config, log) -> CollisionModel | None:
    """The robot's own collision model (links, and for the SDA20D its torso and fixed left
    arm): from robot.collision.* for a DH robot, from the URDF's <collision> elements for a
    URDF robot; the SRDF's disabled pairs on top. None when the robot has no geometry."""
    srdf = values["robot_description_semantic"] or srdf_from_config
    try:
        disabled = srdf_disabled_pairs(srdf) if srdf else []
    except Exception as exc:  # noqa: BLE001 - ElementTree.ParseError and friends
        raise StartupError(f"parameter robot_description_semantic: not a readable SRDF "
                           f"({exc})") from exc
    kind, *source = source
    try:
        if kind == "urdf":
            urdf, base, tip = source
            model, warnings = collision_from_urdf(urdf, robot, base, tip,
                                                  resolve=resolve_mesh, disabled=disabled)
            log.extend(("warning", f"collision model: {warning}") for warning in warnings)
            where = "the URDF's <collision> elements"
        else:
            flat, where = source
            model = collision_from_params(robot, flat, source=where)
            if model is not None and disabled:
                names = {e.name for e in model.elements}
                kept = [pair for pair in disabled if set(pair) <= names]
                model = CollisionModel(robot, model.elements, list(model.disabled) + kept)
            where = f"robot.collision of {where}"
    except (ConfigError, ValueError) as exc:
        raise StartupError(f"collision model: {exc}") from exc
    if model is None or not model.elements:
        log.append(("info", f"no collision model (no geometry in {where}): only the world "
                            f"objects' markers are shown, and avoid_collisions has no effect"))
        return None
    fixed = sum(e.body == 0 for e in model.elements)
    names = {e.name for e in model.elements}
    applied = sum(set(pair) <= names for pair in disabled)
    log.append(("info",
                f"collision model from {where}: {len(model.elements)} elements "
                f"({fixed} on the base), {sum(len(e.capsules) for e in model.elements)} "
                f"capsules, {len(model.pairs)} element pairs checked"
                + (f" ({applied} of the SRDF's {len(disabled)} disabled pairs apply)"
                   if disabled else "")
                + f"; avoid_collisions {str(values['avoid_collisions']).lower()}, margin "
                f"{1e3 * values['collision_margin']:g} mm"))
    return model


def _shown(values, robot, source) -> dict:
    """The robot.* parameters that were not given, set to the loaded robot's values (plain
    floats, lists), so that a client can read joint_names, base_frame and the limits whatever
    the robot came from; for a DH robot the DH table as it was read."""
    loaded = {name: getattr(robot, name.split(".", 1)[1]) for name in ROBOT_SHOWN}
    loaded["robot.joint_names"] = list(robot.joint_names)
    kind, *rest = source
    if kind == "dh":
        loaded.update({k: v for k, v in rest[0].items()
                       if k.startswith("robot.dh.") or k.startswith("robot.tool_")})
    shown = {}
    for name, value in loaded.items():
        if value is None or values.get(name) is not None or name not in BY_NAME:
            continue
        if isinstance(value, np.ndarray) or BY_NAME[name].kind is list[float]:
            value = [float(v) for v in value]
        shown[name] = value
    return shown
