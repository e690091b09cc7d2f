"""The array-filled message builders give the messages a plain one-field-at-a-time build gives:
``==`` on the messages, field by field, also once through serialization (the bytes themselves
differ: the CDR padding is not zeroed). The references are
written here, the way the builders were written before they were made fast (Python floats and
lists, one Duration and one ColorRGBA per element through their constructors)."""
import math

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Pose, Vector3
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import ColorRGBA
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from pso_ik_interfaces.srv import PlanPath
from pso_ik_ros import markers
from pso_ik_ros.conversions import joint_trajectory, poses_to_matrices
from pso_ik_ros.core import matrix_from_quaternion
from pso_ik_ros.markers import path_markers

SIZES = (0, 1, 2, 7)


def random_poses(rng, n):
    """(n, 4, 4) transforms [m] of random unit quaternions and positions."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    poses = np.zeros((n, 4, 4))
    poses[:, :3, :3] = matrix_from_quaternion(q)
    poses[:, :3, 3] = rng.normal(size=(n, 3))
    poses[:, 3, 3] = 1.0
    return poses


# ------------------------------------------------------------------ references

def ref_color(rgba):
    r, g, b, a = (float(v) for v in np.float32(rgba))
    return ColorRGBA(r=r, g=g, b=b, a=a)


def ref_points(xyz):
    return [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in xyz]


def ref_markers(targets, reached, solved, frame, stamp=None, namespace="pso_ik"):
    stamp = Time() if stamp is None else stamp

    def marker(**fields):
        m = Marker(ns=namespace, frame_locked=False, **fields)
        m.header.frame_id = frame
        m.header.stamp = Time(sec=stamp.sec, nanosec=stamp.nanosec)
        m.pose.orientation.w = 1.0
        return m

    out = [marker(action=Marker.DELETEALL)]
    n = len(targets)
    if n:
        from pso_ik_ros.core import quaternion_from_matrix
        rotations = matrix_from_quaternion(quaternion_from_matrix(targets))
        points, colors = [], []
        for pose, rotation in zip(targets, rotations):
            for axis, color in zip(range(3), markers.AXIS_COLORS):
                origin = pose[:3, 3]
                points += ref_points([origin, origin + markers.AXIS_LENGTH * rotation[:, axis]])
                colors += [ref_color(color), ref_color(color)]
        out.append(marker(id=markers.REQUESTED_AXES_ID, type=Marker.LINE_LIST,
                          action=Marker.ADD, scale=Vector3(x=markers.AXIS_WIDTH),
                          color=ref_color(markers.WHITE), points=points, colors=colors))
    if len(reached) >= 2:
        out.append(marker(id=markers.REACHED_PATH_ID, type=Marker.LINE_STRIP, action=Marker.ADD,
                          scale=Vector3(x=markers.PATH_WIDTH),
                          color=ref_color(markers.REACHED_COLOR),
                          points=ref_points(reached[:, :3, 3])))
    if n and not solved.all():
        d = markers.UNSOLVED_DIAMETER
        out.append(marker(id=markers.UNSOLVED_ID, type=Marker.SPHERE_LIST, action=Marker.ADD,
                          scale=Vector3(x=d, y=d, z=d), color=ref_color(markers.UNSOLVED_COLOR),
                          points=ref_points(targets[~solved, :3, 3])))
    return MarkerArray(markers=out)


def ref_trajectory(names, q, times, frame, velocities=None, accelerations=None):
    msg = JointTrajectory()
    msg.header.frame_id = frame
    msg.joint_names = list(names)
    for i, (row, t) in enumerate(zip(q, times)):
        whole = int(math.floor(float(t)))
        nanosec = min(int(round((float(t) - whole) * 1e9)), 999_999_999)
        point = JointTrajectoryPoint(positions=[float(x) for x in row],
                                     time_from_start=Duration(sec=whole, nanosec=nanosec))
        if velocities is not None:
            point.velocities = [float(x) for x in velocities[i]]
        if accelerations is not None:
            point.accelerations = [float(x) for x in accelerations[i]]
        msg.points.append(point)
    return msg


def pose_msg(values):
    pose = Pose()
    p, o = pose.position, pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = (float(v) for v in values)
    return pose


# ------------------------------------------------------------------ markers

@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("n_solved", ("none", "one", "all_but_one", "all"))
def test_path_markers_equal_the_plain_build(n, n_solved):
    rng = np.random.default_rng(100 * n + len(n_solved))
    targets = random_poses(rng, n)
    k = {"none": 0, "one": min(1, n), "all_but_one": max(n - 1, 0), "all": n}[n_solved]
    reached = targets[:k].copy()
    reached[:, :3, 3] += rng.normal(scale=1e-3, size=(k, 3))       # 1 mm off the targets
    solved = np.arange(n) < k
    stamp = Time(sec=3, nanosec=int(rng.integers(1e9)))
    built = path_markers(targets, reached, solved, "base", stamp, namespace="left")
    reference = ref_markers(targets, reached, solved, "base", stamp, namespace="left")
    assert [m.id for m in built.markers] == [m.id for m in reference.markers]
    for mine, theirs in zip(built.markers, reference.markers):
        assert mine.points == theirs.points
        assert mine.colors == theirs.colors
        assert mine == theirs
    assert built == reference
    assert deserialize_message(serialize_message(built), MarkerArray) == reference


def test_path_markers_round_axis_colours_to_float32_as_the_plain_build(monkeypatch):
    """Colours that float32 does not hold exactly (the axes' own are 0 and 1)."""
    monkeypatch.setattr(markers, "AXIS_COLORS", ((0.9, 0.1, 0.3, 0.7), (0.2, 0.6, 0.1, 1.0),
                                                 (0.3, 0.3, 0.7, 0.4)))
    targets = random_poses(np.random.default_rng(4), 3)
    solved = np.ones(3, bool)
    built = path_markers(targets, targets, solved, "base")
    assert built == ref_markers(targets, targets, solved, "base")
    assert built.markers[1].colors[0].r != 0.9                  # rounded, not the float64


def test_path_markers_hold_one_object_per_point_and_colour():
    """No Point or ColorRGBA shared between entries: a message holds the objects it is given,
    so a shared one would change everywhere it is used."""
    targets = random_poses(np.random.default_rng(3), 5)
    array = path_markers(targets, targets[:2], np.arange(5) < 2, "base")
    for m in array.markers:
        assert len({id(p) for p in m.points}) == len(m.points)
        assert len({id(c) for c in m.colors}) == len(m.colors)
    axes = array.markers[1]
    axes.colors[0].r = 0.5
    assert axes.colors[1].r == 1.0 and axes.colors[6].r == 1.0


# ------------------------------------------------------------------ trajectories

@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("derivatives", (False, True))
def test_joint_trajectory_equals_the_plain_build(n, derivatives):
    rng = np.random.default_rng(10 * n + derivatives)
    q = rng.normal(size=(n, 7))
    # times with whole seconds, values a hair below a whole second, and a .5 ns tie
    times = np.cumsum(rng.uniform(0.0, 1.5, n))
    if n >= 2:
        times[1] = 2.0 - 1e-12
    if n >= 3:
        times[2] = 3.0000000005
    v, a = (rng.normal(size=(n, 7)), rng.normal(size=(n, 7))) if derivatives else (None, None)
    names = [f"joint_{i}" for i in range(7)]
    built = joint_trajectory(names, q, times, "base", v, a)
    reference = ref_trajectory(names, q, times, "base", v, a)
    for mine, theirs in zip(built.points, reference.points):
        assert mine.time_from_start == theirs.time_from_start
        assert mine == theirs
    assert built == reference and len(built.points) == n
    response, expected = PlanPath.Response(), PlanPath.Response()
    response.trajectory, expected.trajectory = built, reference
    assert deserialize_message(serialize_message(response), PlanPath.Response) == expected


def test_joint_trajectory_points_hold_their_own_arrays():
    q = np.arange(6.0).reshape(3, 2)
    built = joint_trajectory(["a", "b"], q, np.arange(3.0), "", q, q)
    built.points[0].positions[0] = 99.0
    assert list(built.points[0].velocities) == [0.0, 1.0]
    assert list(built.points[1].positions) == [2.0, 3.0]
    assert q[0, 0] == 0.0


# ------------------------------------------------------------------ poses

@pytest.mark.parametrize("n", SIZES)
def test_poses_to_matrices_equals_one_pose_at_a_time(n):
    rng = np.random.default_rng(n)
    values = np.hstack([rng.normal(size=(n, 3)), rng.normal(size=(n, 4))])
    values[:, 3:] /= np.linalg.norm(values[:, 3:], axis=1, keepdims=True)
    values[:, 3:] *= rng.uniform(0.97, 1.03, size=(n, 1))        # within the 0.05 tolerance
    poses = [pose_msg(v) for v in values]
    matrices = poses_to_matrices(poses)
    assert matrices.shape == (n, 4, 4)
    for pose, matrix, v in zip(poses, matrices, values):
        w = np.array([v[6], v[3], v[4], v[5]])
        expected = matrix_from_quaternion(w[None])[0]
        np.testing.assert_array_equal(matrix[:3, :3], expected)
        np.testing.assert_array_equal(matrix[:3, 3], v[:3])
        np.testing.assert_array_equal(matrix[3], [0.0, 0.0, 0.0, 1.0])


@pytest.mark.parametrize("field, value, words", [
    (1, math.nan, r"poses\[2\]\.pose\.position\.y is nan"),
    (0, math.inf, r"poses\[2\]\.pose\.position\.x is inf"),
    (5, math.nan, r"poses\[2\]\.pose\.orientation\.z is nan"),
    (6, 1.2, r"poses\[2\]\.pose\.orientation has norm 1\.2"),
    ("zero", None, r"poses\[2\]\.pose\.orientation is the zero quaternion"),
])
def test_poses_to_matrices_names_the_first_bad_pose(field, value, words):
    values = np.tile([0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 1.0], (5, 1))
    if field == "zero":
        values[2, 3:] = 0.0
    else:
        values[2, field] = value
    values[4, 6] = 3.0                                    # a later bad pose: not the one named
    with pytest.raises(ValueError, match=words):
        poses_to_matrices([pose_msg(v) for v in values])
