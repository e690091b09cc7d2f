"""The node's parameters, described once: name, type, default, range, description, read-only.

Declaration, validation (at start-up and for ``ros2 param set``) and the README's table are all
derived from :data:`SPECS`, as generate_parameter_library does for C++ nodes. The only ROS piece
is the mapping from a spec's Python type to ``rcl_interfaces`` parameter types.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Callable, Mapping

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import Parameter

from .core import PRESETS, PsoParams
from .core.costs import GOAL_NAMES, GOALS
from .core.modes import MODES, Goals
from .core.pose_tolerance import EXACT, PoseTolerance


class ParameterError(ValueError):
    """A parameter value the node cannot use; the message names the parameter."""


def _positive(value):
    return None if math.isfinite(value) and value > 0 else "must be a finite number > 0"


def _non_negative(value):
    return None if math.isfinite(value) and value >= 0 else "must be a finite number >= 0"


def _fraction(value):
    return None if 0 < value <= 1 else "must be in (0, 1]"


def _below_one(value):
    return None if 0 < value < 1 else "must be in (0, 1)"


def _at_least(low):
    return lambda value: None if value >= low else f"must be >= {low}"


EXECUTORS = ("events", "single_threaded")


def _one_of(choices):
    return lambda value: None if value in choices else f"must be one of {', '.join(choices)}"


# the service's modes: the core's, and custom (the goal_weights.* parameters)
NODE_MODES = (*MODES, "custom")


@dataclass(frozen=True)
class Spec:
    """One node parameter. ``kind``: float, int, bool, str, list[str] or list[float];
    ``default`` None means "not set" (a ``pso.*`` override, or a ``robot.*`` value taken from
    ``robot_config``); ``check`` returns what is wrong with a value, or None."""

    name: str
    kind: Any
    default: Any
    description: str
    read_only: bool = False
    check: Callable[[Any], str | None] | None = None
    range: str = ""                      # the allowed range, for the README table


_ROBOT_NOTE = ("read-only: the kinematic model is fixed for the node's life (restart it to "
               "change the robot)")
_ROBOT = [
    ("robot.name", str, "robot name, for logs"),
    ("robot.base_frame", str, "frame of targets, Paths and trajectories"),
    ("robot.tool_frame", str, "the solved tool frame"),
    ("robot.joint_names", list[str], "joint order of every message"),
    ("robot.dh.d", list[float], "standard DH offsets along z [m]"),
    ("robot.dh.a", list[float], "standard DH lengths along x [m]"),
    ("robot.dh.alpha", list[float], "standard DH twists [rad]"),
    ("robot.dh.theta_offset", list[float], "added to each joint value [rad] (default 0)"),
    ("robot.lower", list[float], "lower joint limits [rad]"),
    ("robot.upper", list[float], "upper joint limits [rad]"),
    ("robot.max_velocity", list[float], "joint velocity limits [rad/s], time the trajectories"),
    ("robot.max_acceleration", list[float], "joint acceleration limits [rad/s^2] (URDF has "
     "none: set them here for a URDF robot); without them trajectories are timed by velocity"),
    ("robot.home", list[float], "start configuration of the square (bench, demo) [rad]"),
    ("robot.tool_xyz", list[float], "tool (TCP) translation in the flange frame [m]"),
    ("robot.tool_rpy", list[float], "tool roll, pitch, yaw in the flange frame [rad]"),
    ("robot.collision.elements", list[str], "names of the DH robot's collision elements; "
     "each has robot.collision.<name>.body (int: 0 the base, j the body moved by joints "
     "0 .. j-1) and robot.collision.<name>.capsules (7 numbers a capsule, ax ay az bx by bz "
     "radius [m], in that body's frame), declared from these names. Not set: robot_config's "
     "(config/sia20d.yaml and config/sda20d.yaml have one)"),
    ("robot.collision.disabled_pairs", list[str], "collision element names two by two: pairs "
     "never checked (adjacent bodies never are)"),
]
_PSO_DEFAULTS = PsoParams()

SPECS: tuple[Spec, ...] = (
    Spec("robot_config", str, "sia20d", "built-in robot (sia20d, sda20d, sda20d_dual: both arms "
         "and the torso) or params-file path; robot.* parameters override a serial one, and "
         "replace it when they include robot.joint_names", read_only=True),
    Spec("robot_description", str, "", "the robot's URDF (expanded XML, as robot_state_publisher "
         "takes it); when set it defines the robot and robot_config and the DH robot.* are not "
         "used. Empty with base_link and tip_link set: read from the robot_description topic "
         "(relative: <namespace>/robot_description)",
         read_only=True),
    Spec("base_link", str, "", "root link of the IK chain in robot_description", read_only=True),
    Spec("tip_link", str, "", "tool link of the IK chain in robot_description", read_only=True),
    Spec("robot_description_semantic", str, "", "the robot's SRDF (MoveIt's convention): its "
         "<disable_collisions> link pairs are never checked for collisions. Empty: none",
         read_only=True),
    Spec("robot_description_timeout", float, 10.0, "how long start-up waits for the "
         "robot_description topic [s]", read_only=True, check=_positive, range="> 0"),
    Spec("rng_seed", int, -1, "random seed of the swarms; -1 draws one. Read-only: a fixed seed "
         "makes a node's answers repeat for the same request sequence", read_only=True,
         check=_at_least(-1), range=">= -1"),
    Spec("position_tolerance", float, 1e-6, "success threshold on the position error [m]",
         check=_positive, range="> 0"),
    Spec("orientation_tolerance", float, 1e-5, "success threshold on the orientation error "
         "[rad]", check=_positive, range="> 0"),
    Spec("timeout", float, 0.1, "time budget of one pose's solve [s] (MoveIt's "
         "kinematics_solver_timeout): the best found is returned when it runs out",
         check=_positive, range="> 0"),
    Spec("mode", str, "speed", "redundancy resolution of the service when a request names none: "
         "speed (the first solution within tolerance), distance (nearest the seed), "
         "manipulability, limits (largest joint-limit margin), custom (goal_weights.*). "
         "A Path does not use it: its rungs and repairs search in distance mode",
         check=_one_of(NODE_MODES), range=" / ".join(NODE_MODES)),
    *(Spec(f"goal_weights.{goal.name}", float, 0.0, f"weight in mode custom of the "
           f"{goal.name} goal, {goal.meaning}", check=_non_negative, range=">= 0")
      for goal in GOALS),
    Spec("multi_timeout", float, 0.02, "time budget of a ~/solve_multi_ik solve, and of each "
         "point of a dual path, when the request gives none [s] (robots with several tips)",
         check=_positive, range="> 0"),
    Spec("search_timeout", float, 0.005, "time budget of a solve in a mode other than speed, "
         "or with max_solutions > 1 [s] (TRAC-IK's default 5 ms): the search uses all of it",
         check=_positive, range="> 0"),
    Spec("solutions_distinct", float, 0.5, "least distance between two returned solutions "
         "[rad] (max over joints)", check=_non_negative, range=">= 0"),
    Spec("max_solutions_limit", int, 32, "requests asking for more solutions are refused",
         check=_at_least(1), range=">= 1"),
    Spec("avoid_collisions", bool, True, "keep every answer of the service and every Path "
         "point collision_margin clear of the robot's own links and the world objects "
         "(~/collision_objects), and the joint-space segments between Path points clear; no "
         "effect when the robot has no collision model. A request's ignore_collisions skips "
         "it for that request"),
    Spec("collision_margin", float, 0.01, "least clearance between checked collision pairs "
         "[m] when avoid_collisions is true", check=_non_negative, range=">= 0"),
    Spec("position_only", bool, False, "ignore the tool orientation (a symmetric tool): "
         "solve and test the position only"),
    Spec("quaternion_norm_tolerance", float, 0.05, "quaternions within this of unit norm are "
         "normalised; others are refused", check=_below_one, range="(0, 1)"),
    Spec("executor", str, "events", "how the node's own callbacks (~/solve_ik, joint_states, "
         "~/path, parameters) are dispatched: events (rclpy's EventsExecutor, from C++: a "
         "joint_states message takes less of the interpreter a Path being planned needs) or "
         "single_threaded (rclpy's SingleThreadedExecutor, its wait set rebuilt in Python at "
         "every message)",
         read_only=True, check=_one_of(EXECUTORS), range=" / ".join(EXECUTORS)),
    Spec("max_path_poses", int, 2000, "longer Paths are refused", check=_at_least(1),
         range=">= 1"),
    Spec("allow_partial_path", bool, False, "publish the solved prefix of a Path that fails "
         "part way"),
    Spec("velocity_scaling", float, 1.0, "fraction of robot.max_velocity used to time "
         "trajectories", check=_fraction, range="(0, 1]"),
    Spec("acceleration_scaling", float, 1.0, "fraction of robot.max_acceleration used to "
         "time trajectories", check=_fraction, range="(0, 1]"),
    Spec("max_joint_step", float, 0.5, "largest joint change between consecutive Path poses "
         "[rad] (MoveIt's jump threshold): a larger one fails the Path at that pose",
         check=_positive, range="> 0"),
    Spec("max_cartesian_deviation", float, 1e-3, "largest distance of the tool from the "
         "requested segment between consecutive Path poses, checked at joint-space "
         "interpolation points (where the controller goes) [m]; an edge that strays more is "
         "dropped from the planner's graph", check=_positive, range="> 0"),
    Spec("path_tolerance.position", list[float], [0.0, 0.0, 0.0], "the region about every pose "
         "of a Path from the ~/path topic (nav_msgs/Path has no tolerance field; PlanPath and "
         "the action bring their own): box half-widths along the pose's x, y, z [m], 0 fixed, "
         ".inf free (PoseTolerance.msg)", range="3 values >= 0"),
    Spec("path_tolerance.rotation", list[float], [0.0, 0.0, 0.0], "the ~/path topic's bounds "
         "on the rotation vector of R_pose^T R_tool [rad] (TRAC-IK's model): 0 fixed, pi free; "
         "[0, 0, 3.1416] leaves the spin about the tool's z axis free", range="3 values >= 0"),
    Spec("path_tolerance.cone", float, 0.0, "the ~/path topic's cone instead of rotation "
         "bounds: the tool's z axis within this half-angle of the pose's [rad], any spin",
         check=_non_negative, range="[0, pi]"),
    Spec("start_time", float, 0.5, "time_from_start of the first pose's point when it is "
         "within start_tolerance of the start state (point 0, at time 0) [s]",
         check=_non_negative, range=">= 0"),
    Spec("joint_state_timeout", float, 1.0, "a joint_states message older than this is not "
         "the current state [s]: empty seeds and Paths then start from the last executed or "
         "published trajectory's end, else mid-range", check=_positive, range="> 0"),
    Spec("start_tolerance", float, 0.01, "largest joint difference [rad] between the start "
         "state and the first pose's solution that needs no approach segment",
         check=_non_negative, range=">= 0"),
    Spec("approach", bool, True, "prepend an approach segment in joint space (collision-"
         "checked, timed by TOPP-RA) when the first pose's solution is more than "
         "start_tolerance from the start state; false: such a Path is refused"),
    Spec("approach_timeout", float, 0.5, "time budget of the approach's way around an "
         "obstacle [s]", check=_positive, range="> 0"),
    Spec("execute", bool, False, "send each trajectory planned from the ~/path topic to "
         "controller_action (PlanPath and the action have their own execute field)"),
    Spec("controller_action", str, "joint_trajectory_controller/follow_joint_trajectory",
         "control_msgs/action/FollowJointTrajectory server that executes trajectories "
         "(relative names resolve in the node's namespace)", read_only=True),
    Spec("controller_timeout", float, 2.0, "how long an execution waits for controller_action "
         "to be available [s]", check=_positive, range="> 0"),
    Spec("pso.preset", str, "default", "PSO preset; pso.<field> values override it",
         check=_one_of(tuple(PRESETS)), range=" / ".join(PRESETS)),
    *(Spec(f"pso.{f.name}", type(getattr(_PSO_DEFAULTS, f.name)), None,
           "overrides the preset's PsoParams." + f.name + " (not set: the preset's; " +
           ", ".join(f"{name} {getattr(preset, f.name)!r}" for name, preset in PRESETS.items())
           + ")")
      for f in dataclasses.fields(PsoParams)),
    *(Spec(name, kind, None, f"{text}; {_ROBOT_NOTE}", read_only=True)
      for name, kind, text in _ROBOT),
)
BY_NAME: Mapping[str, Spec] = MappingProxyType({s.name: s for s in SPECS})

_ROS_TYPES = {float: Parameter.Type.DOUBLE, int: Parameter.Type.INTEGER,
              bool: Parameter.Type.BOOL, str: Parameter.Type.STRING,
              list[str]: Parameter.Type.STRING_ARRAY, list[float]: Parameter.Type.DOUBLE_ARRAY}


def descriptor(spec: Spec) -> ParameterDescriptor:
    """The rcl_interfaces descriptor: description, read-only flag, and dynamic typing for
    doubles (and double arrays with a default) so that ``ros2 param set ...
    position_tolerance 1`` (an integer) or ``path_tolerance.position [0, 0, 1]`` is accepted."""
    text = spec.description + (f" (range {spec.range})" if spec.range else "")
    return ParameterDescriptor(description=text, read_only=spec.read_only,
                               dynamic_typing=spec.kind is float or (
                                   spec.kind == list[float] and spec.default is not None))


def declaration(spec: Spec):
    """What ``Node.declare_parameter`` takes as its value: the default, or the type when unset."""
    if spec.default is not None:
        return spec.default
    return None if spec.kind is float else _ROS_TYPES[spec.kind]


def coerce(spec: Spec, value: Any) -> Any:
    """``value`` as the spec's Python type, checked against its range; ParameterError naming
    the parameter when it is of the wrong type or out of range. None (not set) passes."""
    if value is None:
        return None
    kind = spec.kind
    ok = {float: isinstance(value, (int, float)) and not isinstance(value, bool),
          int: isinstance(value, int) and not isinstance(value, bool),
          bool: isinstance(value, bool), str: isinstance(value, str)}.get(kind)
    if ok is None:                                    # list types (robot.*), checked by the core
        return list(value)
    if not ok:
        raise ParameterError(f"parameter {spec.name}: expected {kind.__name__}, got "
                             f"{type(value).__name__} {value!r}")
    value = kind(value)
    problem = spec.check(value) if spec.check else None
    if kind is float and problem is None and math.isnan(value):
        problem = "must not be NaN"
    if problem:
        raise ParameterError(f"parameter {spec.name} {problem}, got {value!r}")
    return value


@dataclass(frozen=True)
class NodeConfig:
    """Everything a request is solved with, as one immutable snapshot: a request takes it once
    at its start, so a parameter change applies from the next request and never half-way."""

    values: Mapping[str, Any]            # every parameter, coerced (None where not set)
    pso: PsoParams
    weights: Goals = Goals()             # goal_weights.*: mode custom
    path_tolerance: PoseTolerance = EXACT    # path_tolerance.*: the ~/path topic's region

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def goals(self, mode: str = "") -> Goals:
        """The goals of a request's ``mode`` ('' : the mode parameter); ValueError
        naming an unknown mode."""
        mode = mode or self.values["mode"]
        if mode == "custom":
            if not self.weights.searches:
                raise ValueError("mode custom needs a goal_weights.* parameter > 0 "
                                 "(all are 0)")
            return self.weights
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; modes: {', '.join(NODE_MODES)}")
        return MODES[mode]


def build_config(values: Mapping[str, Any]) -> NodeConfig:
    """Validate every parameter and build the snapshot; ParameterError naming the first bad
    one. The same function checks start-up parameters and every ``ros2 param set``."""
    unknown = sorted(set(values) - set(BY_NAME))
    if unknown:
        raise ParameterError(f"unknown parameter {unknown[0]}")
    coerced = {name: coerce(BY_NAME[name], values.get(name, BY_NAME[name].default))
               for name in BY_NAME}
    overrides = {name[4:]: value for name, value in coerced.items()
                 if name.startswith("pso.") and name != "pso.preset" and value is not None}
    try:
        pso = PsoParams.preset(coerced["pso.preset"], **overrides)
    except ValueError as exc:
        set_names = ", ".join(f"pso.{k}" for k in overrides) or "none"
        raise ParameterError(f"parameters pso.* (preset {coerced['pso.preset']!r}, overrides: "
                             f"{set_names}): {exc}") from exc
    weights = Goals(**{name: coerced[f"goal_weights.{name}"] for name in GOAL_NAMES})
    if coerced["mode"] == "custom" and not weights.searches:
        raise ParameterError("parameter mode custom needs a goal_weights.* > 0 "
                             f"({', '.join(f'goal_weights.{n}' for n in GOAL_NAMES)} are all 0)")
    try:
        path_tolerance = PoseTolerance(position=coerced["path_tolerance.position"],
                                       rotation=coerced["path_tolerance.rotation"],
                                       cone=coerced["path_tolerance.cone"])
    except ValueError as exc:
        raise ParameterError(f"parameters path_tolerance.*: "
                             f"{str(exc).removeprefix('PoseTolerance: ')}") from exc
    return NodeConfig(values=MappingProxyType(coerced), pso=pso, weights=weights,
                      path_tolerance=path_tolerance)


# the parameters the README's short table shows (docs/parameters.md has every one)
KEY_PARAMETERS = ("robot_config", "robot_description", "timeout", "mode", "avoid_collisions",
                  "collision_margin", "joint_state_timeout", "start_tolerance", "approach",
                  "execute", "controller_action", "max_cartesian_deviation", "velocity_scaling")
TABLE_HEADER = "| Parameter | Type | Default | Range | Settable at run time | Meaning |"


def markdown_table(names=None) -> str:
    """The parameter table, from :data:`SPECS`: every parameter, or those of ``names``."""
    rows = [TABLE_HEADER, "|---|---|---|---|---|---|"]
    for spec in SPECS if names is None else [BY_NAME[name] for name in names]:
        kind = {list[str]: "string[]", list[float]: "double[]", float: "double", int: "int",
                bool: "bool", str: "string"}[spec.kind]
        default = "not set" if spec.default is None else f"`{spec.default!r}`".replace("'", "")
        text = spec.description.replace("|", "\\|")         # a norm's bars end no cell
        rows.append(f"| `{spec.name}` | {kind} | {default} | {spec.range} | "
                    f"{'no' if spec.read_only else 'yes'} | {text} |")
    return "\n".join(rows)


def update_table(path: str, names=None) -> None:
    """Replace the parameter table in the markdown file at ``path`` by
    :func:`markdown_table` of ``names``."""
    with open(path) as f:
        text = f.read()
    start = text.index(TABLE_HEADER)
    end = text.index("\n\n", start)
    with open(path, "w") as f:
        f.write(text[:start] + markdown_table(names) + text[end:])


if __name__ == "__main__":   # python -m pso_ik_ros.params --update: README.md and docs/
    import sys
    if sys.argv[1:2] == ["--update"]:
        update_table("README.md", KEY_PARAMETERS)
        update_table("docs/parameters.md")
    else:
        print(markdown_table())
