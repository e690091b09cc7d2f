"""Path results and collision geometry -> visualization_msgs/MarkerArray for RViz (beside
conversions.py; no node code).

One array per Path, always the same few markers whatever the Path's length:

    id  kind                 type         what
    --  DELETEALL            -            clears this namespace's markers of the previous Path
    0   REQUESTED_AXES_ID    LINE_LIST    x / y / z axes of every requested pose (red, green, blue)
    1   REACHED_PATH_ID      LINE_STRIP   the tool path actually reached, in order
    2   UNSOLVED_ID          SPHERE_LIST  the requested positions that were not solved (red)

All in one ``ns`` so that the DELETEALL (which carries it) clears only these markers even when
several publishers share a display. A marker with nothing to show is left out rather than sent
empty (the DELETEALL has removed its old version). Frame-locked false, lifetime 0 (forever).

The collision geometry (:func:`collision_markers`, ``~/collision_markers``): the robot's
capsules at one configuration and the world objects' capsules, each capsule a CYLINDER (its
segment, the capsule's diameter) and a SPHERE at each end (a SPHERE alone for a zero-length
capsule), in two namespaces of their own, each cleared by its own DELETEALL first:

    ns                          colour               what
    <namespace>/robot           translucent blue     every robot link's capsules
    <namespace>/objects         translucent orange   every world object's capsules
"""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, Vector3
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from .core import matrix_from_quaternion, quaternion_from_matrix

REQUESTED_AXES_ID = 0
REACHED_PATH_ID = 1
UNSOLVED_ID = 2

AXIS_LENGTH = 0.03        # length of each requested pose's axis [m]
AXIS_WIDTH = 0.002        # line width of the axes [m]
PATH_WIDTH = 0.003        # line width of the reached tool path [m]
UNSOLVED_DIAMETER = 0.012  # diameter of an unsolved pose's sphere [m]

# RGBA in [0, 1]; the axes as RViz draws its own: x red, y green, z blue
AXIS_COLORS = ((1.0, 0.0, 0.0, 1.0), (0.0, 1.0, 0.0, 1.0), (0.0, 0.0, 1.0, 1.0))
REACHED_COLOR = (0.0, 0.9, 0.7, 1.0)      # green-cyan
UNSOLVED_COLOR = (1.0, 0.0, 0.0, 1.0)     # red
# Per-point colours decide a LINE_LIST's colour; the marker's own is left opaque white.
WHITE = (1.0, 1.0, 1.0, 1.0)
ROBOT_CAPSULE_COLOR = (0.2, 0.5, 1.0, 0.45)     # translucent blue
OBJECT_CAPSULE_COLOR = (1.0, 0.5, 0.0, 0.6)     # translucent orange
COLLISION_NAMESPACE = "pso_ik_collision"


def path_markers(targets: np.ndarray, reached: np.ndarray, solved: np.ndarray, frame_id: str,
                 stamp: Time | None = None, namespace: str = "pso_ik") -> MarkerArray:
    """Markers of one Path's result, in ``frame_id`` (the robot's base frame).

    targets: (N, 4, 4) requested tool poses [m]. reached: (M, 4, 4) tool poses reached, in path
    order, 0 <= M <= N: the forward kinematics of the solved prefix (M = solved count) or one per
    requested pose (M = N). solved: (N,) bool, per requested pose. stamp: builtin_interfaces/Time
    of every marker's header (None: zero, i.e. RViz uses the latest transform). ValueError on a
    bad shape, a non-boolean ``solved`` or a non-finite pose (RViz cannot draw NaN).
    """
    targets = _poses(targets, "targets")
    reached = _poses(reached, "reached")
    solved = np.asarray(solved)
    n = len(targets)
    if solved.shape != (n,) or not (solved.dtype == bool or n == 0):
        raise ValueError(f"solved must be an ({n},) bool array (one per target), "
                         f"got shape {solved.shape} of {solved.dtype}")
    if len(reached) > n:
        raise ValueError(f"reached has {len(reached)} poses, more than the {n} targets")
    stamp = Time() if stamp is None else stamp

    def marker(**fields) -> Marker:
        m = Marker(ns=namespace, frame_locked=False, **fields)
        _header(m, frame_id, stamp)
        m.pose.orientation.w = 1.0                   # points are in the frame itself
        return m

    markers = [marker(action=Marker.DELETEALL)]
    if n:
        markers.append(_requested_axes(marker, targets))
    if len(reached) >= 2:                            # a LINE_STRIP needs two points
        markers.append(marker(id=REACHED_PATH_ID, type=Marker.LINE_STRIP, action=Marker.ADD,
                              scale=_scale(PATH_WIDTH), color=_color(REACHED_COLOR),
                              points=_points(reached[:, :3, 3])))
    if n and not solved.all():
        markers.append(marker(id=UNSOLVED_ID, type=Marker.SPHERE_LIST, action=Marker.ADD,
                              scale=_scale(UNSOLVED_DIAMETER, UNSOLVED_DIAMETER,
                                           UNSOLVED_DIAMETER),
                              color=_color(UNSOLVED_COLOR),
                              points=_points(targets[~solved, :3, 3])))
    return MarkerArray(markers=markers)


def _requested_axes(marker, targets: np.ndarray) -> Marker:
    """One LINE_LIST: three segments per pose, origin -> origin + AXIS_LENGTH * axis."""
    # Through the unit quaternion: a slightly non-orthonormal input still gives three
    # orthogonal axes of exactly AXIS_LENGTH.
    rotations = matrix_from_quaternion(quaternion_from_matrix(targets))      # (N, 3, 3)
    origins = targets[:, :3, 3]
    tips = origins[:, None, :] + AXIS_LENGTH * np.swapaxes(rotations, 1, 2)  # (N, 3 axes, 3)
    segments = np.stack([np.broadcast_to(origins[:, None, :], tips.shape), tips], axis=2)
    return marker(id=REQUESTED_AXES_ID, type=Marker.LINE_LIST, action=Marker.ADD,
                  scale=_scale(AXIS_WIDTH), color=_color(WHITE),
                  points=_points(segments.reshape(-1, 3)),
                  colors=_colors(AXIS_COLORS, 2, len(targets)))


def _poses(poses, what: str) -> np.ndarray:
    array = np.asarray(poses, dtype=float)
    if array.size == 0:
        array = array.reshape(0, 4, 4)               # [] or any empty list: no poses
    if array.ndim != 3 or array.shape[1:] != (4, 4):
        raise ValueError(f"{what} must be an (N, 4, 4) array of transforms, got shape "
                         f"{array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what} holds a non-finite value")
    return array


def _points(xyz: np.ndarray) -> list[Point]:
    """(K, 3) [m] -> K distinct geometry_msgs/Point. One object each (a message holds the
    objects it is given: a shared one would change with any of its uses), filled through the
    fields' setters without the constructor's keyword handling (the cheapest public way:
    about 1 us a point, against 2 for Point(x=, y=, z=))."""
    points = []
    append = points.append
    for x, y, z in xyz.tolist():
        point = Point()
        point.x, point.y, point.z = x, y, z
        append(point)
    return points


def _colors(colors, repeat: int, count: int) -> list[ColorRGBA]:
    """Distinct ColorRGBA of ``colors`` (RGBA in [0, 1]), each ``repeat`` times in a row, the
    whole sequence ``count`` times: the per-point colours of a LINE_LIST. Rounded to float32
    once per colour, as :func:`_color`; one object per point (see :func:`_points`)."""
    values = [tuple(float(v) for v in np.float32(rgba)) for rgba in colors]
    pattern = [rgba for rgba in values for _ in range(repeat)]
    out = []
    append = out.append
    for r, g, b, a in pattern * count:
        color = ColorRGBA()
        color.r, color.g, color.b, color.a = r, g, b, a
        append(color)
    return out


def _header(marker: Marker, frame_id: str, stamp: Time | None) -> None:
    """Set a marker's frame and stamp (a copy of ``stamp``: no field shared between markers;
    None leaves it zero)."""
    marker.header.frame_id = frame_id
    if stamp is not None:
        marker.header.stamp = Time(sec=stamp.sec, nanosec=stamp.nanosec)


def _color(rgba) -> ColorRGBA:
    # ColorRGBA holds float32: round here so that the message equals what a subscriber receives
    r, g, b, a = (float(v) for v in np.float32(rgba))
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _scale(x: float, y: float = 0.0, z: float = 0.0) -> Vector3:
    """Marker.scale [m]: lines use x only (the width); spheres x, y, z (the diameters)."""
    return Vector3(x=x, y=y, z=z)


def capsule_markers(capsules, frame_id: str, namespace: str, color,
                    stamp: Time | None = None) -> list[Marker]:
    """Markers of capsules [(name, Capsule)] in ``frame_id`` [m]: for each, a CYLINDER from a to
    b (scale x = y = the diameter, z = the length) and a SPHERE at a and at b (the diameter);
    a zero-length capsule (a sphere) gives the SPHERE alone. Ids 0, 1, ... in order; ``color``
    RGBA in [0, 1]. ValueError on a non-finite capsule (RViz cannot draw NaN)."""
    markers = []
    rgba = _color(color)

    def marker(**fields):
        m = Marker(ns=namespace, id=len(markers), action=Marker.ADD, color=rgba, **fields)
        _header(m, frame_id, stamp)
        markers.append(m)

    for name, capsule in capsules:
        a = np.asarray(capsule.a, dtype=float)
        b = np.asarray(capsule.b, dtype=float)
        radius = float(capsule.radius)
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b)) and np.isfinite(radius)):
            raise ValueError(f"capsule of {name!r} is not finite")
        diameter = 2.0 * radius
        length = float(np.linalg.norm(b - a))
        if length > 1e-9:
            marker(type=Marker.CYLINDER, pose=_axis_pose(a, b),
                   scale=_scale(diameter, diameter, length))
            ends = (a, b)
        else:
            ends = (a,)
        for end in ends:
            marker(type=Marker.SPHERE, pose=_axis_pose(end, end),
                   scale=_scale(diameter, diameter, diameter))
    return markers


def collision_markers(robot_capsules, object_capsules, frame_id: str,
                      stamp: Time | None = None,
                      namespace: str = COLLISION_NAMESPACE) -> MarkerArray:
    """The ``~/collision_markers`` array: a DELETEALL for ``<namespace>/robot`` and one for
    ``<namespace>/objects``, then the robot's capsules (blue) and the world objects' (orange),
    each [(name, Capsule)] in ``frame_id`` (:meth:`.core.collision.CollisionModel.world_capsules`
    gives both, in the base frame)."""
    markers = []
    for part, capsules, color in (("robot", robot_capsules, ROBOT_CAPSULE_COLOR),
                                  ("objects", object_capsules, OBJECT_CAPSULE_COLOR)):
        ns = f"{namespace}/{part}"
        clear = Marker(ns=ns, action=Marker.DELETEALL)
        _header(clear, frame_id, stamp)
        markers.append(clear)
        markers += capsule_markers(capsules, frame_id, ns, color, stamp)
    return MarkerArray(markers=markers)


def _axis_pose(a: np.ndarray, b: np.ndarray) -> Pose:
    """The pose at the middle of a -> b whose z axis points from a to b (identity when a = b)."""
    pose = Pose()
    middle = 0.5 * (a + b)
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in middle)
    axis = b - a
    length = np.linalg.norm(axis)
    if length <= 1e-9:
        pose.orientation.w = 1.0
        return pose
    axis = axis / length
    # the shortest rotation z -> axis: q = (1 + z.axis, z x axis), normalised
    w = 1.0 + axis[2]
    if w < 1e-9:                                    # axis = -z: half a turn about x
        x, y, z, w = 1.0, 0.0, 0.0, 0.0
    else:
        x, y, z = -axis[1], axis[0], 0.0
        norm = float(np.sqrt(w * w + x * x + y * y))
        x, y, w = x / norm, y / norm, w / norm
    pose.orientation.x, pose.orientation.y = float(x), float(y)
    pose.orientation.z, pose.orientation.w = float(z), float(w)
    return pose
