"""Checks shared by the node tests: every answer is confirmed by our own forward kinematics."""
import contextlib
import math
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from geometry_msgs.msg import Pose, Vector3
from rclpy.executors import SingleThreadedExecutor
from shape_msgs.msg import SolidPrimitive

from pso_ik_interfaces.msg import CollisionObject, PoseTolerance
from pso_ik_ros.conversions import matrix_to_pose, pose_to_matrix
from pso_ik_ros.core import PoseTolerance as Region, line_path, load_robot, pose_errors

# the region's geometry written once for the tests, in the core's test file
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from reuse import module_of  # noqa: E402

OWN_GEOMETRY = module_of("core", "test_tolerance_solve")

SIA = load_robot("sia20d")
SDA = load_robot("sda20d")


def joint_positions(response):
    return np.array(response.solution.position)


def seconds(duration):
    return duration.sec + duration.nanosec * 1e-9


def check_solution(robot, response, target):
    """The answer's joints, checked by our own forward kinematics."""
    q = joint_positions(response)
    assert list(response.solution.name) == list(robot.joint_names)
    assert robot.within_limits(q)
    position, angle = pose_errors(target, robot.fk(q))
    assert position == pytest.approx(response.position_error, abs=1e-9)
    assert angle == pytest.approx(response.orientation_error, abs=1e-7)
    return q, float(position), float(angle)


def assert_still_serving(client, robot=SIA):
    target = robot.fk(robot.home)
    response = client.solve(matrix_to_pose(target))
    assert response.success, response.message
    check_solution(robot, response, target)


def tolerance_msg(position=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0), cone=0.0):
    """A pso_ik_interfaces/PoseTolerance: box half-widths [m], rotation bounds, cone [rad]."""
    return PoseTolerance(position=Vector3(x=position[0], y=position[1], z=position[2]),
                         rotation=Vector3(x=rotation[0], y=rotation[1], z=rotation[2]),
                         cone=float(cone))


def check_trajectory(robot, trajectory, targets, tolerance=(1e-6, 1e-5)):
    """A trajectory from the start state: point 0 at time 0, then (when the first pose is far
    from it) an approach segment, then one point per target, each reaching its target by our
    FK. Returns the joints (N, n) and times (N,) of every point."""
    assert list(trajectory.joint_names) == list(robot.joint_names)
    assert len(trajectory.points) >= len(targets) + 1
    q = np.array([p.positions for p in trajectory.points])
    times = np.array([seconds(p.time_from_start) for p in trajectory.points])
    assert times[0] == 0.0
    assert np.all(np.diff(times) > 0)
    assert np.all(robot.within_limits(q))
    reached = robot.fk(q[len(q) - len(targets):])
    for target, pose in zip(targets, reached):
        position, angle = pose_errors(target, pose)
        assert position <= tolerance[0] and angle <= tolerance[1]
    return q, times


def region_distance(target, pose, **region):
    """How far the tool pose (4, 4) is outside the region (PoseTolerance fields) about
    ``target``, by the core tests' own geometry (test/core/test_tolerance_solve.py's
    own_outside: no code of the node's): [m] outside the box, [rad] outside the bounds or cone."""
    return OWN_GEOMETRY.own_outside(Region(**region), target, pose)


def check_trajectory_in_region(robot, trajectory, targets, region, status=None,
                               tolerance=(1e-6, 1e-5)):
    """As :func:`check_trajectory`, each point judged inside ``region`` (dict of position,
    rotation, cone) by :func:`region_distance`; with ``status`` (a PathStatus), its reached
    poses must be our FK of the points. Returns the joints of the Path's points (N, n)."""
    assert list(trajectory.joint_names) == list(robot.joint_names)
    q = path_points(trajectory, len(targets))
    assert np.all(robot.within_limits(q))
    reached = robot.fk(q)
    for i, (target, pose) in enumerate(zip(targets, reached)):
        position, angle = region_distance(target, pose, **region)
        assert position <= tolerance[0] and angle <= tolerance[1], (i, position, angle)
    if status is not None:
        assert len(status.reached) == len(targets)
        for pose, told in zip(reached, status.reached):
            position, angle = pose_errors(pose, pose_to_matrix(told))
            assert position <= 1e-9 and angle <= 1e-7
    return q


def spun_line(points=20, turn=0.1):
    """A line of tool poses from home along y, 1 cm apart, each spun ``turn`` rad more about
    its own z axis than the one before (a seam whose torch may spin)."""
    targets = line_path(SIA.fk(SIA.home), (0.0, 1.0, 0.0), length=0.01 * (points - 1),
                        points=points)
    for i, target in enumerate(targets):
        c, s = math.cos(turn * i), math.sin(turn * i)
        target[:3, :3] = target[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0, 0, 1.0]])
    return targets


# with max_joint_step this small, the zigzag's fixed spins are out of reach (zigzag_line)
ZIGZAG_JOINT_STEP = 0.3


def zigzag_line(robot=SIA, points=10, spin=1.5):
    """A line from home along y, 1 cm apart, the poses spun about their own z by +spin and
    -spin in turn. At the fixed spins consecutive tool orientations are 2 spin = 3 rad apart;
    the geodesic angle between two FK orientations is at most the sum of |joint changes| (each
    joint turns the tool about a unit axis), so a plan needs a joint step of at least
    3 / dof = 0.43 rad (SIA20D), more than ZIGZAG_JOINT_STEP: the fixed path fails at pose 1.
    With the spin free the unspun line, 1 cm steps, is a path."""
    targets = spun_line(points, 0.0)
    for i, target in enumerate(targets):
        angle = spin if i % 2 == 0 else -spin
        c, s = math.cos(angle), math.sin(angle)
        target[:3, :3] = target[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0, 0, 1.0]])
    assert 2 * spin / robot.dof > ZIGZAG_JOINT_STEP
    return targets


def path_points(trajectory, count):
    """The joints (count, n) of a trajectory's last ``count`` points: the Path's poses."""
    return np.array([p.positions for p in trajectory.points[len(trajectory.points) - count:]])


def joint_samples(q, step=0.02):
    """The points of a joint path q (N, n) [rad] and samples every ``step`` rad (max over
    joints) between consecutive points: what a controller sweeps, for our own clearance."""
    q = np.asarray(q, dtype=float)
    out = [q[0]]
    for a, b in zip(q[:-1], q[1:]):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
        out.extend(a + (np.arange(1, n + 1)[:, None] / n) * (b - a))
    return np.array(out)


# ------------------------------------------------------------------ collision objects

def pose_at(centre, quaternion=(0.0, 0.0, 0.0, 1.0)):
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in centre)
    (pose.orientation.x, pose.orientation.y, pose.orientation.z,
     pose.orientation.w) = (float(v) for v in quaternion)
    return pose


def collision_object(object_id, shapes=(), operation=CollisionObject.ADD, frame="base_link"):
    """A CollisionObject of (type, dimensions, centre) shapes, axis-aligned."""
    msg = CollisionObject(id=object_id, operation=operation)
    msg.header.frame_id = frame
    msg.primitives = [SolidPrimitive(type=kind, dimensions=[float(d) for d in dims])
                      for kind, dims, _ in shapes]
    msg.primitive_poses = [pose_at(centre) for _, _, centre in shapes]
    return msg


def sphere(centre, radius):
    return SolidPrimitive.SPHERE, [radius], centre


def box(centre, size):
    return SolidPrimitive.BOX, list(size), centre


@contextlib.contextmanager
def spun(node):
    """``node`` spun by a single-threaded executor in a thread of its own while the block runs;
    then stopped (its ``stop()``), the executor shut down and the node destroyed."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    try:
        yield node
    finally:
        stop.set()
        thread.join(10.0)
        node.stop()
        executor.shutdown(timeout_sec=0)
        node.destroy_node()
