"""ROS message <-> numpy conversions. The only module besides the node that knows message types."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Pose, PoseStamped
from nav_msgs.msg import Path
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .core import matrix_from_quaternion, quaternion_from_matrix


_POSE_FIELDS = ("position.x", "position.y", "position.z", "orientation.x", "orientation.y",
                "orientation.z", "orientation.w")


def _pose_values(pose: Pose) -> tuple[float, ...]:
    p, o = pose.position, pose.orientation
    return p.x, p.y, p.z, o.x, o.y, o.z, o.w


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
    pose and field (``what`` formatted with its index). Each pose is checked in plain Python
    (microseconds), then all are converted by one compiled call.

    A quaternion whose norm is within ``norm_tolerance`` of 1 is normalised; a zero one, or one
    further from unit length, is refused (it is most likely a bug in the caller).
    """
    values = [_pose_values(pose) for pose in poses]
    finite = math.isfinite
    for i, (x, y, z, qx, qy, qz, qw) in enumerate(values):
        if not (finite(x) and finite(y) and finite(z)
                and abs(math.hypot(qx, qy, qz, qw) - 1.0) <= norm_tolerance):   # NaN: False
            raise ValueError(_pose_problem(values[i], norm_tolerance, what.format(i)))
    array = np.array(values, dtype=float).reshape(-1, 7)
    matrices = np.zeros((len(array), 4, 4))
    matrices[:, :3, :3] = matrix_from_quaternion(array[:, [6, 3, 4, 5]])
    matrices[:, :3, 3] = array[:, :3]
    matrices[:, 3, 3] = 1.0
    return matrices


def pose_to_matrix(pose: Pose, norm_tolerance: float = 0.05, what: str = "pose") -> np.ndarray:
    """geometry_msgs/Pose [m] -> (4, 4) transform; ValueError naming the bad field (see
    :func:`poses_to_matrices`)."""
    return poses_to_matrices([pose], norm_tolerance, what)[0]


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
    """Seconds -> {sec, nanosec} as builtin_interfaces Time and Duration hold them."""
    whole = int(math.floor(seconds))
    return dict(sec=whole, nanosec=min(int(round((seconds - whole) * 1e9)), 999_999_999))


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


def joint_trajectory(names: Sequence[str], q: np.ndarray, times: np.ndarray,
                     frame_id: str, velocities: np.ndarray | None = None,
                     accelerations: np.ndarray | None = None) -> JointTrajectory:
    """JointTrajectory with one point per row of q (N, n) [rad] at ``times`` (N,) [s], with
    velocities [rad/s] and accelerations [rad/s^2] (N, n) when given (a controller then
    interpolates a quintic spline through them).

    header.stamp stays zero: a joint_trajectory_controller then starts it on receipt.
    """
    msg = JointTrajectory()
    msg.header.frame_id = frame_id
    msg.joint_names = list(names)
    for i, (row, t) in enumerate(zip(q, times)):
        point = JointTrajectoryPoint(positions=[float(x) for x in row],
                                     time_from_start=seconds_to_duration(float(t)))
        if velocities is not None:
            point.velocities = [float(x) for x in velocities[i]]
        if accelerations is not None:
            point.accelerations = [float(x) for x in accelerations[i]]
        msg.points.append(point)
    return msg
