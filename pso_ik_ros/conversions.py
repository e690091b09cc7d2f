"""ROS message <-> numpy conversions, for the node side (core/ knows no message type)."""
from __future__ import annotations

import array
import math
from operator import attrgetter
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Pose, PoseStamped
from nav_msgs.msg import Path
from sensor_msgs.msg import JointState
from shape_msgs.msg import SolidPrimitive
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from pso_ik_interfaces.msg import CollisionObject
from pso_ik_interfaces.msg import PoseTolerance as PoseToleranceMsg

from .core import matrix_from_quaternion, quaternion_from_matrix
from .core.collision import (Capsule, box_capsule_count, box_capsules, cylinder_capsule,
                             transformed)
from .core.pose_tolerance import PoseTolerance


_POSE_FIELDS = ("position.x", "position.y", "position.z", "orientation.x", "orientation.y",
                "orientation.z", "orientation.w")


_position_orientation = attrgetter("position", "orientation")


def _pose_problem(values, norm_tolerance: float, what: str) -> str | None:
    """What is wrong with one pose's (x, y, z, qx, qy, qz, qw), naming the field, or None."""
    for name, value in zip(_POSE_FIELDS, values):
        if not math.isfinite(value):
            return f"{what}.{name} is {value}: every field must be finite"
    norm = math.hypot(*values[3:])                # no overflow for huge components
    if norm < 1e-9:
        return (f"{what}.orientation is the zero quaternion: no rotation is given "
                "(identity is x=y=z=0, w=1)")
    if abs(norm - 1.0) > norm_tolerance:
        return (f"{what}.orientation has norm {norm:.6g}: not a unit quaternion "
                f"(accepted and normalised within {norm_tolerance:g} of 1)")
    return None


def poses_to_matrices(poses: Sequence[Pose], norm_tolerance: float = 0.05,
                      what: str = "poses[{}].pose") -> np.ndarray:
    """geometry_msgs/Pose list [m] -> (N, 4, 4) transforms; ValueError naming the first bad
    pose and field (``what`` formatted with its index). The fields are read in one pass,
    checked and converted as arrays.

    A quaternion whose norm is within ``norm_tolerance`` of 1 is normalised; a zero one, or one
    further from unit length, is refused (it is most likely a bug in the caller).
    """
    # one pass over the messages' fields (twice as fast as a function call per pose)
    values = [(p.x, p.y, p.z, o.x, o.y, o.z, o.w)
              for p, o in map(_position_orientation, poses)]
    table = np.array(values, dtype=float).reshape(-1, 7)
    with np.errstate(over="ignore", invalid="ignore"):      # inf, NaN: looked at just below
        good = (np.isfinite(table[:, :3]).all(axis=1)
                & (np.abs(np.linalg.norm(table[:, 3:], axis=1) - 1.0) <= norm_tolerance))
    for i in np.flatnonzero(~good).tolist():      # the words, and the decision, per pose
        problem = _pose_problem(values[i], norm_tolerance, what.format(i))
        if problem is not None:
            raise ValueError(problem)
    matrices = np.zeros((len(table), 4, 4))
    matrices[:, :3, :3] = matrix_from_quaternion(table[:, [6, 3, 4, 5]])
    matrices[:, :3, 3] = table[:, :3]
    matrices[:, 3, 3] = 1.0
    return matrices


def pose_to_matrix(pose: Pose, norm_tolerance: float = 0.05, what: str = "pose") -> np.ndarray:
    """geometry_msgs/Pose [m] -> (4, 4) transform; ValueError naming the bad field (see
    :func:`poses_to_matrices`)."""
    return poses_to_matrices([pose], norm_tolerance, what)[0]


def pose_tolerance_from_msg(msg: PoseToleranceMsg, what: str = "tolerance") -> PoseTolerance:
    """pso_ik_interfaces/PoseTolerance (box half-widths [m], rotation-vector bounds [rad], cone
    [rad]) -> :class:`.core.pose_tolerance.PoseTolerance`; all zeros is the exact pose. The
    checks are the core's: its ValueError is re-worded to name the request's field,
    ``<what>.position.x must be >= 0 ...``, ``<what>.cone ...``, ``<what>: nothing is fixed``."""
    try:
        return PoseTolerance(position=(msg.position.x, msg.position.y, msg.position.z),
                             rotation=(msg.rotation.x, msg.rotation.y, msg.rotation.z),
                             cone=msg.cone)
    except ValueError as exc:
        text = str(exc).removeprefix("PoseTolerance: ")
        field = text.split(" ", 1)[0].split(".", 1)[0]
        joint = "." if field in ("position", "rotation", "cone") else ": "
        raise ValueError(f"{what}{joint}{text}") from None


def pose_tolerance_to_msg(tolerance: PoseTolerance) -> PoseToleranceMsg:
    """:class:`.core.pose_tolerance.PoseTolerance` -> pso_ik_interfaces/PoseTolerance (a free
    rotation component is pi, a free position axis inf)."""
    msg = PoseToleranceMsg(cone=float(tolerance.cone))
    msg.position.x, msg.position.y, msg.position.z = (float(v) for v in tolerance.position)
    msg.rotation.x, msg.rotation.y, msg.rotation.z = (float(v) for v in tolerance.rotation)
    return msg


def matrix_to_pose(matrix: np.ndarray) -> Pose:
    """(4, 4) transform [m] -> geometry_msgs/Pose."""
    w, x, y, z = quaternion_from_matrix(matrix)
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in matrix[:3, 3])
    pose.orientation.w, pose.orientation.x = float(w), float(x)
    pose.orientation.y, pose.orientation.z = float(y), float(z)
    return pose


def path_message(targets: np.ndarray, frame_id: str,
                 stamps: Sequence[float] | None = None) -> Path:
    """nav_msgs/Path of (N, 4, 4) targets; pose stamps [s] if given, else zero."""
    msg = Path()
    msg.header.frame_id = frame_id
    for i, target in enumerate(targets):
        stamped = PoseStamped(pose=matrix_to_pose(target))
        stamped.header.frame_id = frame_id
        if stamps is not None:
            stamped.header.stamp = Time(**_split_seconds(stamps[i]))
        msg.poses.append(stamped)
    return msg


def _split_seconds(seconds: float) -> dict:
    """Seconds -> {sec, nanosec} as builtin_interfaces Time and Duration hold them
    (:func:`_split_all` of one)."""
    (sec,), (nanosec,) = _split_all(np.array([seconds], dtype=float))
    return dict(sec=sec, nanosec=nanosec)


def seconds_to_duration(seconds: float) -> Duration:
    return Duration(**_split_seconds(seconds))


def time_to_seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def joint_state(names: Sequence[str], q: np.ndarray, stamp: Time) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = [float(x) for x in q]
    return msg


def positions_by_name(msg: JointState, joint_names: Sequence[str], *, extra_allowed: bool,
                      what: str = "joint state") -> np.ndarray:
    """The positions [rad] of ``msg`` (sensor_msgs/JointState, names in any order) in
    ``joint_names`` order. ValueError naming what is wrong: a chain joint missing, a name
    given twice, a position count that differs from the name count, a non-finite position,
    or (unless ``extra_allowed``) a name that is not a chain joint."""
    names, positions = list(msg.name), list(msg.position)
    if len(positions) != len(names):
        raise ValueError(f"{what} has {len(names)} names but {len(positions)} positions")
    index = {}
    for i, name in enumerate(names):
        if name in index:
            raise ValueError(f"{what} names joint '{name}' twice")
        index[name] = i
    missing = [name for name in joint_names if name not in index]
    if missing:
        raise ValueError(f"{what} lacks joint{'s' * (len(missing) > 1)} "
                         f"{', '.join(map(repr, missing))} of the chain "
                         f"({', '.join(joint_names)})")
    if not extra_allowed:
        unknown = [name for name in names if name not in set(joint_names)]
        if unknown:
            raise ValueError(f"{what} names joint{'s' * (len(unknown) > 1)} "
                             f"{', '.join(map(repr, unknown))}, not in the chain "
                             f"({', '.join(joint_names)})")
    q = np.array([positions[index[name]] for name in joint_names], dtype=float)
    bad = [name for name, value in zip(joint_names, q) if not math.isfinite(value)]
    if bad:
        raise ValueError(f"{what} has a non-finite position for {', '.join(map(repr, bad))}")
    return q


def joint_trajectory(names: Sequence[str], q: np.ndarray, times: np.ndarray,
                     frame_id: str, velocities: np.ndarray | None = None,
                     accelerations: np.ndarray | None = None) -> JointTrajectory:
    """JointTrajectory with one point per row of q (N, n) [rad] at ``times`` (N,) [s], with
    velocities [rad/s] and accelerations [rad/s^2] (N, n) when given (a controller then
    interpolates a quintic spline through them).

    header.stamp stays zero: a joint_trajectory_controller then starts it on receipt.

    Filled from arrays: each row is a slice of one ``array.array('d')`` of all the rows (the
    float64 values as they are, what the field's setter stores for a list of floats, without
    its per-element checks), the Durations split for all points at once (:func:`_split_all`).
    """
    msg = JointTrajectory()
    msg.header.frame_id = frame_id
    msg.joint_names = list(names)
    count = min(len(q), len(times))
    rows = [_rows(values, count) for values in (q, velocities, accelerations)]
    sec, nanosec = _split_all(np.asarray(times, dtype=float)[:count])
    fields = [(field, row) for field, row in zip(("positions", "velocities", "accelerations"),
                                                 rows) if row is not None]
    points = []
    append = points.append
    for i in range(count):
        append(JointTrajectoryPoint(time_from_start=Duration(sec=sec[i], nanosec=nanosec[i]),
                                    **{field: row(i) for field, row in fields}))
    msg.points = points
    return msg


def _rows(values: np.ndarray | None, count: int):
    """``row(i)``: row i of the (>= count, n) array ``values`` as an array.array('d') (a slice
    of one array of all ``count`` rows), or None for None."""
    if values is None:
        return None
    values = np.asarray(values, dtype=float)[:count]
    width = values.shape[1] if values.ndim == 2 else 0
    flat = array.array("d", np.ascontiguousarray(values).tobytes())
    return lambda i: flat[i * width:(i + 1) * width]


def _split_all(seconds: np.ndarray) -> tuple[list[int], list[int]]:
    """(N,) [s] -> ([sec], [nanosec]) as builtin_interfaces Time and Duration hold them: the
    floor, then the rest rounded half to even to ns, at most 999_999_999."""
    whole = np.floor(seconds)
    nanosec = np.minimum(np.round((seconds - whole) * 1e9), 999_999_999)
    return whole.astype(np.int64).tolist(), nanosec.astype(np.int64).tolist()


# The primitives of a CollisionObject the node covers with capsules: type -> (name, number of
# dimensions, their meaning). CAPSULE is ours (shape_msgs has none).
PRIMITIVES = {
    SolidPrimitive.SPHERE: ("SPHERE", 1, "[radius]"),
    SolidPrimitive.BOX: ("BOX", 3, "[x, y, z]"),
    SolidPrimitive.CYLINDER: ("CYLINDER", 2, "[height, radius]"),
    CollisionObject.CAPSULE: ("CAPSULE", 2, "[length, radius]"),
}
_OTHER_PRIMITIVES = {SolidPrimitive.CONE: "CONE", SolidPrimitive.PRISM: "PRISM"}
# Capsules one object may need: each costs a distance per moving link in every clearance check
# (a thin wide box needs many, see core.collision.box_capsules)
MAX_OBJECT_CAPSULES = 100


def primitive_capsules(primitive: SolidPrimitive, pose: np.ndarray,
                       what: str = "primitive") -> list[Capsule]:
    """The capsules [m] covering one shape_msgs/SolidPrimitive at ``pose`` (4, 4) (the
    primitive's centre): SPHERE [radius], BOX [x, y, z] (capsules along its longest side),
    CYLINDER [height, radius] (the capsule of the same axis and radius), CAPSULE [length,
    radius] (CollisionObject.CAPSULE). ValueError naming ``what`` and the field when the type is
    not one of these or a dimension is missing, not finite, or not > 0 (a capsule's length may
    be 0: a sphere)."""
    kind = primitive.type
    if kind not in PRIMITIVES:
        name = _OTHER_PRIMITIVES.get(kind, "unknown")
        raise ValueError(f"{what}.type = {kind} ({name}) is not supported: SPHERE (2), BOX (1), "
                         f"CYLINDER (3) or CAPSULE ({CollisionObject.CAPSULE})")
    name, count, meaning = PRIMITIVES[kind]
    dims = [float(v) for v in primitive.dimensions]
    if len(dims) != count:
        raise ValueError(f"{what}: a {name} has {count} dimension{'s' * (count > 1)} {meaning} "
                         f"[m], got {len(dims)}")
    for i, value in enumerate(dims):
        may_be_zero = kind == CollisionObject.CAPSULE and i == CollisionObject.CAPSULE_LENGTH
        if not math.isfinite(value) or value < 0 or (value == 0 and not may_be_zero):
            raise ValueError(f"{what}.dimensions[{i}] = {value:g}: a {name}'s {meaning} [m] "
                             f"must be finite and > 0" + (" (its length >= 0)" if kind ==
                                                         CollisionObject.CAPSULE else ""))
    if kind == SolidPrimitive.SPHERE:
        local = [Capsule.sphere(np.zeros(3), dims[SolidPrimitive.SPHERE_RADIUS])]
    elif kind == SolidPrimitive.BOX:
        count = box_capsule_count(dims)
        if count > MAX_OBJECT_CAPSULES:          # before building them: a 1 nm plate needs 1e9
            raise ValueError(_too_many(count))
        local = box_capsules(dims)
    elif kind == SolidPrimitive.CYLINDER:
        local = [cylinder_capsule(dims[SolidPrimitive.CYLINDER_RADIUS],
                                  dims[SolidPrimitive.CYLINDER_HEIGHT])]
    else:                                  # a capsule is the one a cylinder of its size gets
        local = [cylinder_capsule(dims[CollisionObject.CAPSULE_RADIUS],
                                  dims[CollisionObject.CAPSULE_LENGTH])]
    return transformed(local, pose)


def collision_object_capsules(msg: CollisionObject,
                              norm_tolerance: float = 0.05) -> list[Capsule]:
    """The capsules [m] of an ADD CollisionObject's primitives, in its header's frame;
    ValueError naming the field when a pose or primitive is bad (see
    :func:`primitive_capsules`, :func:`poses_to_matrices`), when the counts of primitives and
    primitive_poses differ, when there are none, or when the object needs more than
    MAX_OBJECT_CAPSULES."""
    primitives, poses = list(msg.primitives), list(msg.primitive_poses)
    if len(primitives) != len(poses):
        raise ValueError(f"{len(primitives)} primitives but {len(poses)} primitive_poses: "
                         f"each primitive needs its pose")
    if not primitives:
        raise ValueError("no primitives: an object needs at least one shape")
    matrices = poses_to_matrices(poses, norm_tolerance, what="primitive_poses[{}]")
    capsules = []
    for i, (primitive, pose) in enumerate(zip(primitives, matrices)):
        capsules += primitive_capsules(primitive, pose, f"primitives[{i}]")
    if len(capsules) > MAX_OBJECT_CAPSULES:
        raise ValueError(_too_many(len(capsules)))
    return capsules


def _too_many(count: int) -> str:
    return (f"its primitives need {count} capsules, more than {MAX_OBJECT_CAPSULES} an object "
            f"(a box is covered by capsules as thick as its thinnest side: make it thicker, or "
            f"split the object)")


def primitive_counts(msg: CollisionObject) -> str:
    """'1 box, 2 spheres': what an object is made of, for logs."""
    counts = {}
    for primitive in msg.primitives:
        name = PRIMITIVES.get(primitive.type, ("shape",))[0].lower()
        counts[name] = counts.get(name, 0) + 1
    return ", ".join(f"{n} {name}{'es' if name == 'box' and n > 1 else 's' if n > 1 else ''}"
                     for name, n in counts.items())
