"""Collision-aware IK and Paths over real DDS (issue 16): world objects on ~/collision_objects,
avoided by ~/solve_ik and by Paths or refused by name, bad objects refused while the node keeps
serving, ~/collision_markers, ignore_collisions and the parameters avoid_collisions and
collision_margin. Every answer is checked with the core's own collision model, built here from
config/sda20d.yaml and the objects' shapes (not from the node's conversion code)."""
import math
import time

import numpy as np
import pytest
import yaml
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from shape_msgs.msg import SolidPrimitive
from visualization_msgs.msg import Marker, MarkerArray

from pso_ik_interfaces.msg import CollisionObject
from pso_ik_interfaces.srv import PlanPath, SolveIK
from pso_ik_ros.conversions import matrix_to_pose, path_message
from pso_ik_ros.core import (IkSolver, flat_parameters, line_path, matrix_from_quaternion,
                             robot_from_urdf)
from pso_ik_ros.core.collision import WORLD, Capsule, Element, box_capsules, transformed
from pso_ik_ros.core.collision_sources import (collision_from_params, collision_from_urdf,
                                               srdf_disabled_pairs)
from pso_ik_ros.core.loading import builtin_config_path
from pso_ik_ros.core.planner import plan_path
from pso_ik_ros.launching import wait_for
from pso_ik_ros.markers import capsule_markers, collision_markers
from pso_ik_ros.node import resolve_mesh

from checks import (SDA, SIA, box, check_solution, check_trajectory, collision_object,
                    joint_samples, path_points, pose_at, sphere)

MODEL = collision_from_params(SDA, flat_parameters("sda20d"))    # the robot's own, from the core
HOME = SDA.home
HOME_TARGET = SDA.fk(HOME)
MARGIN = 0.01                                                     # the node's default [m]
NAME = "pso_ik_collision"
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def capsule_at(name, q):
    """The (first) capsule of a robot element at q, in the base frame."""
    return dict(MODEL.world_capsules(q))[name]


def forearm_point(q):
    """The middle of the right forearm's (arm_right_link_e) capsule axis at q [m]."""
    capsule = capsule_at("arm_right_link_e", q)
    return 0.5 * (capsule.a + capsule.b)


# ------------------------------------------------------------------ messages and the core's view

def core_element(object_id, shapes):
    """The same object as the core sees it: spheres as spheres, boxes by box_capsules."""
    capsules = []
    for kind, dims, centre in shapes:
        pose = np.eye(4)
        pose[:3, 3] = centre
        if kind == SolidPrimitive.SPHERE:
            capsules.append(Capsule.sphere(np.asarray(centre, dtype=float), dims[0]))
        else:
            capsules += transformed(box_capsules(dims), pose)
    return Element(f"object '{object_id}'", WORLD, tuple(capsules))


def clearance(q, *objects):
    """The core's clearance [m] of joints q with the given core elements in the world."""
    world = MODEL.with_obstacles(list(objects))
    return float(world.clearance(np.atleast_2d(q))[0][0])


def clear_solutions(target, seed, *objects, margin=2 * MARGIN, count=8):
    """Solutions of target found here by the core without avoidance, that keep ``margin``
    from the robot and the objects by the core's own model: proof that a clear answer exists."""
    solver = IkSolver(SDA, rng=3, timeout=0.5)
    found = solver.solve_many(target, count, seed=seed, timeout=1.0, avoid_collisions=False)
    return [r.q for r in found if r.success and clearance(r.q, *objects) >= margin]


def marker_count(element):
    """Markers of an element's capsules: a CYLINDER and two SPHEREs, or one SPHERE."""
    return sum(3 if np.linalg.norm(c.b - c.a) > 1e-9 else 1 for c in element.capsules)


# ------------------------------------------------------------------ the node

class World:
    """Publishes CollisionObjects to the node and keeps what ~/collision_markers shows."""

    def __init__(self, ros_node, client, process):
        self.client, self.process = client, process
        self.arrays = []
        self.publisher = ros_node.create_publisher(CollisionObject, f"/{NAME}/collision_objects",
                                                   10)
        ros_node.create_subscription(MarkerArray, f"/{NAME}/collision_markers",
                                     self.arrays.append, LATCHED)
        self.plan = ros_node.create_client(PlanPath, f"/{NAME}/plan_path")
        assert wait_for(lambda: self.publisher.get_subscription_count() > 0, 30.0, client.spin)
        assert wait_for(lambda: self.arrays, 30.0, client.spin), "no ~/collision_markers"
        assert wait_for(self.plan.service_is_ready, 30.0, client.spin), "no ~/plan_path"

    def objects(self, array=None):
        array = array if array is not None else self.arrays[-1]
        return [m for m in array.markers if m.ns.endswith("/objects") and m.action == Marker.ADD]

    def robot(self, array=None):
        array = array if array is not None else self.arrays[-1]
        return [m for m in array.markers if m.ns.endswith("/robot") and m.action == Marker.ADD]

    def publish(self, msg, expect_objects=None):
        """Publish; with expect_objects (the count of object markers), wait until the markers
        show the change: the node has swapped its world."""
        seen = len(self.arrays)
        self.publisher.publish(msg)
        if expect_objects is not None:
            assert wait_for(lambda: len(self.arrays) > seen
                            and len(self.objects()) == expect_objects, 30.0, self.client.spin), \
                f"the markers never showed {expect_objects} object markers:\n{self.log()}"

    def refused(self, msg, words):
        """Publish a message the node must refuse; wait for the log line that names why."""
        before = self.log().count("refused")
        self.publisher.publish(msg)
        line = f"collision object '{msg.id}' refused: "
        assert wait_for(lambda: self.log().count("refused") > before and any(
            line in row and words in row for row in self.log().splitlines()), 30.0,
            self.client.spin), f"no refusal naming {words!r}:\n{self.log()[-3000:]}"

    def clear(self):
        self.publish(collision_object("", operation=CollisionObject.REMOVE), expect_objects=0)

    def log(self):
        return self.process.log()

    def solve(self, target, seed=(), ignore_collisions=False, mode="", timeout=60.0):
        request = SolveIK.Request(target=matrix_to_pose(target), seed=list(seed), mode=mode,
                                  ignore_collisions=ignore_collisions)
        future = self.client.client.call_async(request)
        assert wait_for(future.done, timeout, self.client.spin), "no answer from ~/solve_ik"
        return future.result()

    def plan_path(self, targets, seed=(), timeout=120.0):
        future = self.plan.call_async(PlanPath.Request(path=path_message(targets, "base_link"),
                                                       seed=list(seed)))
        assert wait_for(future.done, timeout, self.client.spin), "no answer from ~/plan_path"
        return future.result()


@pytest.fixture(scope="module")
def world(ros_node, start_node):
    """An SDA20D node from config/sda20d.yaml (so robot.collision.* come as parameters), its
    world empty at the start of each test."""
    process, client = start_node(NAME, "--params-file", str(builtin_config_path("sda20d")),
                                 "-p", "rng_seed:=13", "-p", "allow_partial_path:=true")
    return World(ros_node, client, process)


@pytest.fixture
def empty(world):
    world.clear()
    for name, value in (("collision_margin", MARGIN), ("avoid_collisions", True)):
        [result] = world.client.set_parameters(**{name: value})
        assert result.successful, result.reason
    yield world
    world.clear()


class JointStates:
    """Publishes joint_states q (the SDA20D's joints) on the node's topic from this process, as
    a robot driver would, while the block runs (the node takes a state older than
    joint_state_timeout, 1 s, as gone: the next test is not affected)."""

    def __init__(self, world, q):
        self.world, self.q = world, np.asarray(q, dtype=float)

    def __enter__(self):
        node = self.world.client.node
        self.publisher = node.create_publisher(JointState, "/joint_states", 10)
        self.sent = 0
        self.timer = node.create_timer(0.02, self._publish)
        # matched, then ten messages out: the node has the state before the block's request
        assert wait_for(lambda: self.publisher.get_subscription_count() > 0 and self.sent >= 10,
                        30.0, self.world.client.spin), "the node never subscribed joint_states"
        return self

    def _publish(self):
        if self.publisher.get_subscription_count() > 0:
            self.publisher.publish(JointState(name=list(SDA.joint_names),
                                              position=[float(v) for v in self.q]))
            self.sent += 1

    def __exit__(self, *exc):
        node = self.world.client.node
        node.destroy_timer(self.timer)
        node.destroy_publisher(self.publisher)
        end = time.monotonic() + 1.5                 # past the node's joint_state_timeout
        while time.monotonic() < end:
            self.world.client.spin()


def assert_solved(response, target, *objects, margin=MARGIN):
    """Solved within tolerance, and clear by the margin in the core's own model."""
    assert response.success, response.message
    q, position, angle = check_solution(SDA, response, target)
    assert position <= 1e-6 and angle <= 1e-5
    distance = clearance(q, *objects)
    assert distance >= margin - 1e-9, (distance, response.message)
    assert response.clearance == pytest.approx(distance, abs=1e-9)
    return q


def assert_refused_naming(response, object_id):
    assert not response.success
    assert response.message.startswith("not solved: in collision: "), response.message
    assert f"object '{object_id}'" in response.message, response.message
    assert response.clearance < MARGIN


# ------------------------------------------------------------------ the marker function

@pytest.mark.parametrize("axis", [(0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (1.0, 2.0, -0.5),
                                  (-0.3, 0.0, 0.0)])
def test_a_capsule_is_a_cylinder_along_its_axis_and_a_sphere_at_each_end(axis):
    a = np.array([0.1, -0.2, 0.3])
    b = a + np.array(axis)
    markers = capsule_markers([("link", Capsule(a, b, 0.05))], "base_link", "ns", (1, 0, 0, 1))
    cylinder, first, second = markers
    assert [m.type for m in markers] == [Marker.CYLINDER, Marker.SPHERE, Marker.SPHERE]
    assert [m.id for m in markers] == [0, 1, 2] and {m.ns for m in markers} == {"ns"}
    o = cylinder.pose.orientation
    z = matrix_from_quaternion(np.array([o.w, o.x, o.y, o.z]))[:, 2]
    np.testing.assert_allclose(z, (b - a) / np.linalg.norm(b - a), atol=1e-12)
    p = cylinder.pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], 0.5 * (a + b), atol=1e-12)
    assert (cylinder.scale.x, cylinder.scale.y) == (0.1, 0.1)
    assert cylinder.scale.z == pytest.approx(np.linalg.norm(b - a))
    for sphere_marker, end in ((first, a), (second, b)):
        q = sphere_marker.pose.position
        np.testing.assert_allclose([q.x, q.y, q.z], end, atol=1e-12)
        assert sphere_marker.scale.x == sphere_marker.scale.z == 0.1


def test_a_zero_length_capsule_is_one_sphere_and_a_nan_one_is_refused():
    [marker] = capsule_markers([("ball", Capsule.sphere((1.0, 2.0, 3.0), 0.2))], "base_link",
                               "ns", (0, 0, 1, 0.5))
    assert marker.type == Marker.SPHERE and marker.scale.x == pytest.approx(0.4)
    with pytest.raises(ValueError, match="'bad' is not finite"):
        capsule_markers([("bad", Capsule.sphere((math.nan, 0.0, 0.0), 0.1))], "b", "ns",
                        (0, 0, 0, 1))
    array = collision_markers([], [("ball", Capsule.sphere((1.0, 2.0, 3.0), 0.2))], "base")
    assert [(m.ns, m.action) for m in array.markers] == [
        ("pso_ik_collision/robot", Marker.DELETEALL),
        ("pso_ik_collision/objects", Marker.DELETEALL),
        ("pso_ik_collision/objects", Marker.ADD)]


# ------------------------------------------------------------------ tests over DDS

def test_start_up_loads_the_model_and_declares_its_parameters(world):
    log = world.log()
    assert ("collision model from robot.collision of parameters: 16 elements (1 on the base), "
            f"16 capsules, {len(MODEL.pairs)} element pairs checked") in log, log
    assert world.client.get_parameters("robot.collision.arm_right_link_e.body",
                                       "avoid_collisions", "collision_margin") == [4, True, MARGIN]
    capsules = world.client.get_parameters("robot.collision.arm_right_link_e.capsules")[0]
    [forearm] = [e for e in MODEL.elements if e.name == "arm_right_link_e"]
    expected = forearm.capsules[0]
    np.testing.assert_allclose(capsules, [*expected.a, *expected.b, expected.radius])
    # robot markers at start-up: every capsule of the model, at mid-range before any solution
    robot = world.robot(world.arrays[0])
    assert len(robot) == sum(marker_count(e) for e in MODEL.elements)
    assert {m.header.frame_id for m in world.arrays[0].markers} == {"base_link"}


def test_the_sia20d_from_robot_config_loads_its_model_too(sia):
    process, _ = sia
    assert "collision model from robot.collision of robot_config 'sia20d' + parameters: 8 " \
           "elements" in process.log()


def test_a_sphere_on_the_forearm_is_avoided_when_a_clear_solution_exists(empty):
    world = empty
    # 1. without obstacles the seed is the answer (q0 = home), clear of the robot itself
    response = world.solve(HOME_TARGET, seed=HOME)
    q0 = assert_solved(response, HOME_TARGET)
    np.testing.assert_allclose(q0, HOME, atol=1e-9)
    # 2. a sphere where q0 has its forearm; another solution B of the target keeps clear of
    #    it (found here by the core, checked by our own model): a clear answer exists
    shapes = [sphere(forearm_point(q0), 0.05)]
    ball = core_element("ball", shapes)
    assert clearance(q0, ball) < 0                                 # q0 is in collision now
    assert clear_solutions(HOME_TARGET, HOME, ball), "the scene needs a clear solution B"
    world.publish(collision_object("ball", shapes), expect_objects=1)
    assert world.objects()[0].type == Marker.SPHERE
    assert world.objects()[0].scale.x == pytest.approx(0.1)
    # 3. the same request: the node must answer with a solution clear of the ball
    response = world.solve(HOME_TARGET, seed=HOME)
    q = assert_solved(response, HOME_TARGET, ball)
    assert np.max(np.abs(q - q0)) > 1e-3
    # 4. the robot's markers show where it is (joint_states, else the last trajectory's end,
    #    else mid-range): a solve is not a motion, they do not move to its answer
    point = capsule_at("arm_right_link_e", q).a
    # an array published after the answer (a probe object added) shows the robot where it is
    world.publish(collision_object("probe", [sphere((3.0, 3.0, 3.0), 0.01)]),
                  expect_objects=len(world.objects()) + 1)
    assert not any(np.allclose([m.pose.position.x, m.pose.position.y, m.pose.position.z],
                               point, atol=1e-9) for m in world.robot())


def test_a_tool_point_inside_a_sphere_is_refused_naming_it(empty):
    """No clear answer exists when the target's tool point is inside the sphere."""
    world = empty
    shapes = [sphere(HOME_TARGET[:3, 3], 0.08)]
    world.publish(collision_object("ball", shapes), expect_objects=1)
    response = world.solve(HOME_TARGET, seed=HOME)
    assert_refused_naming(response, "ball")
    assert response.clearance < 0


def test_ignore_collisions_and_the_parameters_take_effect(empty):
    world = empty
    shapes = [sphere(forearm_point(HOME), 0.05)]
    ball = core_element("ball", shapes)
    world.publish(collision_object("ball", shapes), expect_objects=1)
    # ignore_collisions: the unconstrained answer, the seed itself, in collision with the ball
    response = world.solve(HOME_TARGET, seed=HOME, ignore_collisions=True)
    assert response.success, response.message
    q = np.array(response.solution.position)
    np.testing.assert_allclose(q, HOME, atol=1e-9)
    assert response.clearance == pytest.approx(clearance(q, ball), abs=1e-9) and \
        response.clearance < 0                                    # measured, not enforced
    # avoid_collisions false: the same for every request
    [result] = world.client.set_parameters(avoid_collisions=False)
    assert result.successful, result.reason
    response = world.solve(HOME_TARGET, seed=HOME)
    assert response.success and np.allclose(response.solution.position, HOME, atol=1e-9)
    assert response.clearance < 0
    [result] = world.client.set_parameters(avoid_collisions=True)
    assert result.successful, result.reason
    # collision_margin 5 cm: the answer keeps 5 cm from everything, or the refusal says why
    [result] = world.client.set_parameters(collision_margin=-0.01)
    assert not result.successful and "collision_margin" in result.reason
    [result] = world.client.set_parameters(collision_margin=0.05)
    assert result.successful, result.reason
    # a solution 6 cm clear exists (found here by the core): the node must find one
    assert clear_solutions(HOME_TARGET, HOME, ball, margin=0.06), "no 6 cm clear solution"
    response = world.solve(HOME_TARGET, seed=HOME)
    assert_solved(response, HOME_TARGET, ball, margin=0.05)
    assert world.client.get_parameters("collision_margin") == [0.05]


def test_a_path_crossing_a_box_goes_around_it_when_a_clear_path_exists(empty):
    world = empty
    targets = line_path(HOME_TARGET, (0.0, 0.0, -1.0), length=0.2, points=21)
    free = world.plan_path(targets, seed=HOME)
    assert free.status.fraction == 1.0, free.status.message
    q_free = path_points(free.trajectory, len(targets))
    # a 10 cm box where the obstacle-free solution has its forearm half-way
    shapes = [box(forearm_point(q_free[10]), (0.1, 0.1, 0.1))]
    crate = core_element("crate", shapes)
    assert min(clearance(q, crate) for q in q_free) < 0             # straight through it
    world.publish(collision_object("crate", shapes), expect_objects=marker_count(crate))
    # the arm at home is inside the box now: a Path from there is refused, naming it
    assert clearance(HOME, crate) < 0
    response = world.plan_path(targets, seed=HOME)
    assert not response.status.published and not response.trajectory.points
    assert "start in collision" in response.status.message
    assert "object 'crate'" in response.status.message, response.status.message
    # a clear path is known: a free plan of the core from another solution B0 of the first
    #    pose, clear of the crate by our own model at every point and every 0.02 rad sample;
    #    from B0 the node must plan the whole Path, clear of the crate
    free_solver = IkSolver(SDA, rng=4, timeout=0.2)
    known = None
    for b0 in clear_solutions(targets[0], HOME, crate):
        plan = plan_path(free_solver, targets, seed=b0)
        if plan.complete and min(clearance(q, crate) for q in plan.q) >= 2 * MARGIN and \
                min(clearance(q, crate) for q in joint_samples(np.vstack([b0, plan.q]))) > 0:
            known = b0
            break
    assert known is not None, "the scene needs a known clear path"
    response = world.plan_path(targets, seed=known)
    status = response.status
    assert status.fraction == 1.0 and status.first_failed_index == -1, status.message
    q, _ = check_trajectory(SDA, response.trajectory, targets)
    np.testing.assert_allclose(q[0], known, atol=1e-9)             # point 0: the seed
    for i, row in enumerate(q):                                     # never through it
        assert clearance(row, crate) >= MARGIN - 1e-9, i
    assert min(clearance(row, crate) for row in joint_samples(q)) >= 0.0
    # a small box on the tool's own way (pose 20 of a 30 cm line): no clear solution there, so
    # the Path fails at or before that pose, naming the box; the prefix is clear
    targets = line_path(HOME_TARGET, (0.0, 0.0, -1.0), length=0.3, points=31)
    shapes = [box(targets[20][:3, 3], (0.04, 0.04, 0.04))]
    wall = core_element("wall", shapes)
    world.publish(collision_object("crate", operation=CollisionObject.REMOVE), expect_objects=0)
    world.publish(collision_object("wall", shapes), expect_objects=marker_count(wall))
    response = world.plan_path(targets, seed=HOME)
    status = response.status
    assert 0 <= status.first_failed_index <= 20 and status.fraction < 1.0, status.message
    assert "object 'wall'" in status.message, status.message
    for row in np.array([p.positions for p in response.trajectory.points]).reshape(-1, SDA.dof):
        assert clearance(row, wall) >= MARGIN - 1e-9


def _rotation(axis, angle):
    """Our own rotation matrix and (x, y, z, w) quaternion of an axis-angle (Rodrigues)."""
    u = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    matrix = np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)
    return matrix, (*(math.sin(angle / 2) * u), math.cos(angle / 2))


@pytest.mark.parametrize("kind", ["cylinder", "capsule"])
def test_a_rotated_cylinder_and_capsule_are_drawn_and_measured_as_our_own_capsule(empty, kind):
    """CYLINDER [height, radius] and CAPSULE [length, radius] at a rotated primitive_pose: the
    markers and a solve's clearance match our own capsule, the segment of that length along the
    pose's z axis, centred at its position, of that radius."""
    world = empty
    rotation, quaternion = _rotation((1.0, 2.0, -0.5), 1.1)
    centre = forearm_point(HOME) + (0.0, 0.0, 0.15)              # across the forearm at home
    length, radius = 0.3, 0.04
    msg = CollisionObject(id=kind, operation=CollisionObject.ADD)
    msg.header.frame_id = "base_link"
    if kind == "cylinder":
        dims = [0.0, 0.0]
        dims[SolidPrimitive.CYLINDER_HEIGHT], dims[SolidPrimitive.CYLINDER_RADIUS] = \
            length, radius
        msg.primitives = [SolidPrimitive(type=SolidPrimitive.CYLINDER, dimensions=dims)]
    else:
        dims = [0.0, 0.0]
        dims[CollisionObject.CAPSULE_LENGTH], dims[CollisionObject.CAPSULE_RADIUS] = \
            length, radius
        msg.primitives = [SolidPrimitive(type=CollisionObject.CAPSULE, dimensions=dims)]
    msg.primitive_poses = [pose_at(centre, quaternion)]
    axis = rotation[:, 2]
    a, b = centre - 0.5 * length * axis, centre + 0.5 * length * axis
    ours = Element(f"object '{kind}'", WORLD, (Capsule(a, b, radius),))
    world.publish(msg, expect_objects=3)
    # the markers: a cylinder from a to b along our axis, a sphere at each end
    objects = world.objects()
    [cylinder] = [m for m in objects if m.type == Marker.CYLINDER]
    spheres = [m for m in objects if m.type == Marker.SPHERE]
    assert len(spheres) == 2
    position = lambda m: np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])  # noqa: E731
    np.testing.assert_allclose(position(cylinder), centre, atol=1e-9)
    assert cylinder.scale.z == pytest.approx(length, abs=1e-9)
    assert cylinder.scale.x == pytest.approx(2 * radius) == cylinder.scale.y
    o = cylinder.pose.orientation
    drawn = matrix_from_quaternion((o.w, o.x, o.y, o.z))[:, 2]            # (w, x, y, z)
    assert abs(float(drawn @ axis)) == pytest.approx(1.0, abs=1e-9)   # along our axis
    ends = sorted((tuple(position(m)) for m in spheres))
    np.testing.assert_allclose(ends, sorted((tuple(a), tuple(b))), atol=1e-9)
    assert all(m.scale.x == pytest.approx(2 * radius) for m in spheres)
    # a solve's clearance (measured, not enforced): the shape is the closest thing to the arm
    # at home, and the node's measure of it is ours
    assert clearance(HOME, ours) < clearance(HOME) - 0.01
    response = world.solve(HOME_TARGET, seed=HOME, ignore_collisions=True)
    assert response.success, response.message
    np.testing.assert_allclose(response.solution.position, HOME, atol=1e-9)
    assert response.clearance == pytest.approx(clearance(HOME, ours), abs=1e-9)


@pytest.mark.parametrize("case, words", [
    ("nan", "primitive_poses[0].position.x is nan"),
    ("inf", "primitive_poses[1].orientation.w is inf"),
    ("zero quaternion", "primitive_poses[0].orientation is the zero quaternion"),
    ("zero-size box", "primitives[0].dimensions[2] = 0: a BOX's [x, y, z] [m] must be finite"),
    ("negative sphere", "primitives[0].dimensions[0] = -0.1: a SPHERE's"),
    ("cone", "primitives[0].type = 4 (CONE) is not supported"),
    ("unknown type", "primitives[0].type = 42 (unknown) is not supported"),
    ("wrong frame", "header.frame_id 'world' is not the robot's base frame 'base_link'"),
    ("counts", "2 primitives but 1 primitive_poses"),
    ("dimensions", "a CYLINDER has 2 dimensions [height, radius] [m], got 3"),
    ("no id", "ADD needs a non-empty id"),
    ("operation", "operation = 3 is not ADD (0) or REMOVE (1)"),
    ("thin plate", "capsules, more than 100 an object"),
])
def test_bad_objects_are_refused_by_name_and_the_node_keeps_serving(empty, case, words):
    world = empty
    keep = [sphere((0.0, 0.9, 2.0), 0.1)]                 # far from the right arm
    world.publish(collision_object("keep", keep), expect_objects=1)
    arrays = len(world.arrays)
    shapes = [box((0.5, -0.5, 0.5), (0.1, 0.1, 0.1))]
    msg = collision_object(f"bad-{case.replace(' ', '-')}", shapes)
    if case == "nan":
        msg.primitive_poses[0].position.x = math.nan
    elif case == "inf":
        msg = collision_object("bad-inf", shapes + [sphere((0.5, 0.5, 0.5), 0.1)])
        msg.primitive_poses[1].orientation.w = math.inf
    elif case == "zero quaternion":
        msg.primitive_poses[0].orientation.w = 0.0
    elif case == "zero-size box":
        msg.primitives[0].dimensions = [0.1, 0.1, 0.0]
    elif case == "negative sphere":
        msg = collision_object("bad-negative-sphere", [sphere((0.5, 0.5, 0.5), -0.1)])
    elif case == "cone":
        msg.primitives[0].type, msg.primitives[0].dimensions = SolidPrimitive.CONE, [0.2, 0.1]
    elif case == "unknown type":
        msg.primitives[0].type = 42
    elif case == "wrong frame":
        msg.header.frame_id = "world"
    elif case == "counts":
        msg.primitives.append(SolidPrimitive(type=SolidPrimitive.SPHERE, dimensions=[0.1]))
    elif case == "dimensions":
        msg.primitives[0].type = SolidPrimitive.CYLINDER
    elif case == "no id":
        msg.id = ""
    elif case == "operation":
        msg.operation = 3                                  # MoveIt's MOVE
    elif case == "thin plate":
        msg.primitives[0].dimensions = [2.0, 2.0, 0.001]
    world.refused(msg, words)
    # nothing changed: no new markers, the one object still there, and the node serves
    response = world.solve(HOME_TARGET, seed=HOME)
    assert_solved(response, HOME_TARGET, core_element("keep", keep))
    assert len(world.objects()) == 1
    assert all(len(world.objects(a)) == 1 for a in world.arrays[arrays:])


def test_remove_unknown_warns_and_remove_all_clears_every_object(empty):
    world = empty
    ball = [sphere(forearm_point(HOME), 0.05)]
    crate = [box((0.6, -0.6, 0.4), (0.2, 0.2, 0.2))]
    world.publish(collision_object("ball", ball), expect_objects=1)
    expected = 1 + marker_count(core_element("crate", crate))
    world.publish(collision_object("crate", crate), expect_objects=expected)
    assert "collision object 'crate' added: 1 box, as 1 capsule; 2 objects in the world" \
        in world.log()
    # ADD with an existing id replaces the object (MoveIt's behaviour): still two objects
    moved = [sphere((0.0, 0.9, 2.0), 0.05)]
    world.publish(collision_object("ball", moved))
    assert wait_for(lambda: any(np.isclose(m.pose.position.z, 2.0) for m in world.objects()),
                    30.0, world.client.spin)
    assert len(world.objects()) == expected
    assert "collision object 'ball' replaced" in world.log()
    world.publish(collision_object("ghost", operation=CollisionObject.REMOVE))
    assert wait_for(lambda: "collision object 'ghost': REMOVE of an unknown id" in world.log(),
                    30.0, world.client.spin)
    world.publish(collision_object("", operation=CollisionObject.REMOVE), expect_objects=0)
    assert "all 2 removed (REMOVE with an empty id)" in world.log()
    # the first target solves as before: the seed itself
    response = world.solve(HOME_TARGET, seed=HOME)
    q = assert_solved(response, HOME_TARGET)
    np.testing.assert_allclose(q, HOME, atol=1e-9)


def test_a_late_subscriber_gets_the_current_markers(ros_node, empty):
    world = empty
    shapes = [box((0.6, -0.6, 0.4), (0.2, 0.2, 0.2))]
    crate = core_element("crate", shapes)
    world.publish(collision_object("crate", shapes), expect_objects=marker_count(crate))
    late = []
    subscription = ros_node.create_subscription(MarkerArray, f"/{NAME}/collision_markers",
                                                late.append, LATCHED)
    try:
        assert wait_for(lambda: late, 30.0, world.client.spin), "no latched markers"
        objects = world.objects(late[-1])
        assert len(objects) == marker_count(crate)
        cylinders = [m for m in objects if m.type == Marker.CYLINDER]
        expected = sorted(float(np.linalg.norm(c.b - c.a)) for c in crate.capsules)
        assert sorted(m.scale.z for m in cylinders) == pytest.approx(expected)
        assert {m.color.r for m in objects} != {m.color.r for m in world.robot(late[-1])}
    finally:
        ros_node.destroy_subscription(subscription)


def test_a_mixed_sequence_on_one_long_lived_node(empty):
    """solve, unsolvable, object add, topic Path, parameter change, distance mode, remove."""
    world, client = empty, empty.client
    assert_solved(world.solve(HOME_TARGET, seed=HOME), HOME_TARGET)
    far = HOME_TARGET.copy()
    far[:3, 3] = (4.0, 0.0, 1.0)
    response = world.solve(far)
    assert not response.success and "out of reach" in response.message
    shapes = [sphere(forearm_point(HOME), 0.05)]
    ball = core_element("ball", shapes)
    world.publish(collision_object("ball", shapes), expect_objects=1)
    # the topic Path starts where the arm is (joint_states): from HOME, inside the ball, it is
    # refused naming the ball; from a solution known clear of it, a one-pose Path is published
    # (that solution is already on the pose: no approach) and every point is clear
    clear = clear_solutions(HOME_TARGET, HOME, ball)
    assert clear, "no clear solution of the home pose"
    targets = [HOME_TARGET]
    with JointStates(world, HOME):
        status, trajectory = client.send_path(path_message(targets, "base_link"))
    assert status.seed_source == "joint_states", status.seed_source
    assert trajectory is None and not status.published, status.message
    assert "start in collision" in status.message and "object 'ball'" in status.message, \
        status.message
    with JointStates(world, clear[0]):
        status, trajectory = client.send_path(path_message(targets, "base_link"))
    assert status.seed_source == "joint_states" and status.published, status.message
    check_trajectory(SDA, trajectory, targets)
    rows = np.array([p.positions for p in trajectory.points])
    np.testing.assert_allclose(rows[0], clear[0], atol=1e-9)       # point 0: the state
    for row in joint_samples(rows):
        assert clearance(row, ball) >= 0.0
    for row in rows[1:]:
        assert clearance(row, ball) >= MARGIN - 1e-9
    [result] = client.set_parameters(collision_margin=0.02)
    assert result.successful, result.reason
    assert clear_solutions(HOME_TARGET, HOME, ball, margin=0.03), "no 3 cm clear solution"
    response = world.solve(HOME_TARGET, seed=HOME, mode="distance")
    assert "distance mode" in response.message, response.message
    q = assert_solved(response, HOME_TARGET, ball, margin=0.02)
    assert response.goal_cost == pytest.approx(np.linalg.norm(q - HOME), abs=1e-9)
    world.publish(collision_object("ball", operation=CollisionObject.REMOVE), expect_objects=0)
    assert "collision object 'ball' removed; 0 objects in the world" in world.log()
    q = assert_solved(world.solve(HOME_TARGET, seed=HOME), HOME_TARGET, margin=0.02)
    np.testing.assert_allclose(q, HOME, atol=1e-9)


# ------------------------------------------------------------------ a URDF robot

def _binary_stl(vertices):
    """A binary STL of triangles (T, 3, 3) [m]."""
    records = np.zeros(len(vertices), dtype=np.dtype([("normal", "<f4", 3),
                                                      ("v", "<f4", (3, 3)), ("attr", "<u2")]))
    records["v"] = vertices
    return b"\0" * 80 + np.uint32(len(vertices)).tobytes() + records.tobytes()


def test_a_urdf_robot_gets_its_model_from_collision_elements_and_the_srdf(start_node,
                                                                          tmp_path):
    """The Panda with collision geometry: primitives, an STL by file:// and by absolute path,
    a package:// mesh that cannot be resolved (a warning; that link goes without it), and an
    SRDF's disabled pair. The node's clearance matches the core's model of the same URDF."""
    params = yaml.safe_load((builtin_config_path("sia20d").parent / "panda.yaml").read_text())
    inner = params["/**"]["ros__parameters"]
    urdf = inner["robot_description"]
    stl = tmp_path / "link6.stl"
    stl.write_bytes(_binary_stl(np.array([[[0, 0, 0], [0.1, 0, 0], [0, 0.05, 0]],
                                          [[0, 0, 0], [0, 0.05, 0], [0, 0, 0.08]]])))

    def collide(link, geometry):
        nonlocal urdf
        tag = f'<link name="{link}">'
        assert tag in urdf
        urdf = urdf.replace(tag, f"{tag}<collision><geometry>{geometry}</geometry></collision>")

    collide("panda_link0", '<cylinder radius="0.07" length="0.3"/>')
    collide("panda_link2", '<sphere radius="0.06"/>')
    collide("panda_link3", '<mesh filename="package://pso_ik_no_such_package/link3.stl"/>')
    collide("panda_link4", '<box size="0.08 0.08 0.2"/>')
    collide("panda_link6", f'<mesh filename="file://{stl}"/>')
    collide("panda_link7", f'<mesh filename="{stl}"/>')
    srdf = ('<robot name="panda"><disable_collisions link1="panda_link2" link2="panda_link7" '
            'reason="Never"/></robot>')
    inner["robot_description"], inner["robot_description_semantic"] = urdf, srdf
    path = tmp_path / "panda_collision.yaml"
    path.write_text(yaml.safe_dump(params))
    process, client = start_node("pso_ik_panda_collision", "--params-file", str(path),
                                 "-p", "rng_seed:=4")
    log = process.log()
    assert "mesh 'package://pso_ik_no_such_package/link3.stl' cannot be resolved; the link " \
           "goes without this geometry" in log, log
    assert "collision model from the URDF's <collision> elements: 5 elements" in log, log
    assert "(1 of the SRDF's 1 disabled pairs apply)" in log, log
    robot = robot_from_urdf(urdf, "panda_link0", "panda_link8")
    model, warnings = collision_from_urdf(urdf, robot, "panda_link0", "panda_link8",
                                          resolve=resolve_mesh,
                                          disabled=srdf_disabled_pairs(srdf))
    assert len(warnings) == 1 and len(model.elements) == 5
    assert ("panda_link2", "panda_link7") not in model.pairs
    rng = np.random.default_rng(2)
    for _ in range(3):
        target = robot.fk(rng.uniform(robot.lower, robot.upper) * 0.8)
        response = client.solve(matrix_to_pose(target))
        q = np.array(response.solution.position)
        assert response.clearance == pytest.approx(float(model.clearance(q[None])[0][0]),
                                                   abs=1e-9)
        if response.success:
            assert response.clearance >= MARGIN - 1e-9


def test_a_robot_without_a_model_serves_with_infinite_clearance(start_node):
    """A DH robot given by parameters without robot.collision: no model, clearance inf, and
    avoid_collisions changes nothing (an info line says so)."""
    flat = flat_parameters("sia20d")
    args = []
    for name in ("robot.name", "robot.joint_names", "robot.dh.d", "robot.dh.a",
                 "robot.dh.alpha", "robot.lower", "robot.upper", "robot.max_velocity"):
        args += ["-p", f"{name}:={flat[name]}"]
    process, client = start_node("pso_ik_bare", *args, "-p", "rng_seed:=8")
    assert "no collision model" in process.log()
    response = client.solve(matrix_to_pose(SIA.fk(SIA.home)))
    assert response.success and math.isinf(response.clearance), response.message
    [result] = client.set_parameters(avoid_collisions=False)
    assert result.successful, result.reason
    assert wait_for(lambda: "have no effect: the robot has no collision model" in process.log(),
                    30.0, client.spin)
