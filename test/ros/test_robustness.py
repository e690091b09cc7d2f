"""The node never dies: mixed sequences on one long-lived node, faults forced inside its
callbacks, runtime parameters through the real parameter services, determinism, shutdown.
Everything over real DDS on loopback."""
import math
import random
import re
import signal
import threading
import time
from pathlib import Path as FilePath

import numpy as np
import pytest
from geometry_msgs.msg import Pose
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from shape_msgs.msg import SolidPrimitive
from visualization_msgs.msg import Marker, MarkerArray

from pso_ik_interfaces.msg import CollisionObject
from pso_ik_interfaces.srv import SolveIK
from pso_ik_ros import node as node_module
from pso_ik_ros.conversions import matrix_to_pose, path_message
from pso_ik_ros.core import (IkSolver, circle_path, flat_parameters, line_path, pose_errors,
                             square_path)
from pso_ik_ros.core.collision import WORLD, Capsule, Element
from pso_ik_ros.core.collision_sources import collision_from_params
from pso_ik_ros.core.timing import time_parameterize, time_within_deviation
from pso_ik_ros.launching import wait_for

from checks import (SIA, assert_still_serving, check_solution, check_trajectory,
                    collision_object, seconds, sphere)
from conftest import IkClient

# Out of reach along x, as a new user tried it (the README's home pose moved to x = 3 m).
OUT_OF_REACH = Pose()
OUT_OF_REACH.position.x, OUT_OF_REACH.position.z, OUT_OF_REACH.orientation.w = 3.0, 0.7727, 1.0


def impossible_orientation(rng):
    """Within reach, but with the tool pointing back at the shoulder from 1.05 m: the wrist
    centre would be 1.23 m from the shoulder, the arm reaches 0.91 m. No solution exists."""
    shoulder = np.array([0.0, 0.0, SIA.d[0]])
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    target = np.eye(4)
    target[:3, 3] = shoulder + 1.05 * direction
    z = -direction
    x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    target[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    return target


def random_reachable(rng):
    q = rng.uniform(SIA.lower, SIA.upper) * 0.9
    return q, SIA.fk(q)


def test_unsolved_after_solved_then_path_then_parameter_keeps_serving(start_node):
    # The sequence that once killed the node: solved, then unsolved (a second log severity from
    # one call site raised inside the callback), then a Path and a parameter change.
    _, client = start_node("pso_ik_sequence", "-p", "rng_seed:=5")
    home = SIA.fk(SIA.home)
    assert client.solve(matrix_to_pose(home)).success
    for pose in (OUT_OF_REACH, matrix_to_pose(impossible_orientation(np.random.default_rng(0)))):
        response = client.solve(pose)
        assert not response.success and response.message.startswith("not solved"), \
            response.message
    assert "out of reach" in client.solve(OUT_OF_REACH).message
    status, trajectory = client.send_path(path_message(square_path(home)[:10], "base_link"))
    assert status.published, status.message
    check_trajectory(SIA, trajectory, square_path(home)[:10])
    # 2 mm beyond the straight-up arm: the best answer misses by 2 mm, between the default
    # 1e-6 and a loosened 1e-2, so the outcome shows which tolerance is in force.
    near = SIA.fk(np.zeros(SIA.dof))
    near[2, 3] += 2e-3
    response = client.solve(matrix_to_pose(near))
    assert not response.success, response.message
    [result] = client.set_parameters(position_tolerance=1e-2)
    assert result.successful, result.reason
    response = client.solve(matrix_to_pose(near))
    assert response.success, response.message
    _, position, _ = check_solution(SIA, response, near)
    assert 1e-6 < position <= 1e-2
    [result] = client.set_parameters(position_tolerance=5e-7)
    assert result.successful, result.reason
    assert not client.solve(matrix_to_pose(near)).success              # tight again
    response = client.solve(matrix_to_pose(home))
    assert response.success and response.position_error <= 5e-7
    assert not client.solve(OUT_OF_REACH).success
    assert_still_serving(client)


# ------------------------------------------------------------------ faults forced in-process


@pytest.fixture
def in_process_node(ros_node):
    """A PsoIkNode in this process, spun by the node module's own spin loop in a thread, so a
    test can force exceptions inside it; the client reaches it over DDS like any other."""
    node = node_module.PsoIkNode(namespace="/in_process",
                                 parameter_overrides=[Parameter("rng_seed", value=11)])
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop = threading.Event()
    thread = threading.Thread(target=node_module.spin, args=(node, executor, stop), daemon=True)
    thread.start()
    client = IkClient(ros_node, "/in_process/pso_ik")
    assert client.ready()
    yield node, client
    stop.set()
    thread.join(5)
    node.stop()
    executor.shutdown(timeout_sec=0)
    node.destroy_node()


def _boom(*args, **kwargs):
    raise RuntimeError("injected fault")


def test_an_exception_in_the_solver_is_answered_and_the_next_request_served(
        in_process_node, monkeypatch):
    _, client = in_process_node
    home = matrix_to_pose(SIA.fk(SIA.home))
    with monkeypatch.context() as patch:
        patch.setattr(IkSolver, "solve", _boom)
        patch.setattr(IkSolver, "solve_many", _boom)        # what the planner's rungs call
        response = client.solve(home)
        assert not response.success
        assert response.message == "internal error: RuntimeError('injected fault')"
        status, trajectory = client.send_path(path_message(square_path(SIA.fk(SIA.home))[:3],
                                                           "base_link"))
        assert "internal error" in status.message and trajectory is None
    assert_still_serving(client)
    status, _ = client.send_path(path_message(square_path(SIA.fk(SIA.home))[:3], "base_link"))
    assert status.published, status.message


def test_an_exception_outside_the_solver_is_answered_too(in_process_node, monkeypatch):
    _, client = in_process_node
    with monkeypatch.context() as patch:
        patch.setattr(node_module, "joint_state", _boom)         # building the response
        response = client.solve(matrix_to_pose(SIA.fk(SIA.home)))
        assert not response.success and "injected fault" in response.message
        patch.setattr(node_module, "build_config", _boom)        # the parameter callback
        [result] = client.set_parameters(velocity_scaling=0.5)
        assert not result.successful and "injected fault" in result.reason
    assert client.get_parameters("velocity_scaling") == [1.0]   # nothing changed
    assert_still_serving(client)


def test_an_exception_escaping_a_callback_does_not_end_the_spin_loop(in_process_node):
    node, client = in_process_node
    fired = []

    def unguarded_timer():
        fired.append(time.monotonic())
        raise RuntimeError("injected fault in a timer")

    timer = node.create_timer(0.05, unguarded_timer)
    # The executor re-raises each one into the spin loop; the loop goes on spinning, so the
    # timer fires again after each exception.
    assert wait_for(lambda: len(fired) >= 3, 30.0), f"the timer fired {len(fired)} times"
    timer.cancel()
    assert_still_serving(client)


# ------------------------------------------------------------------ parameters over DDS


def test_runtime_parameters_are_validated_like_start_up_and_change_nothing_when_refused(sia):
    _, client = sia
    settable = ["position_tolerance", "velocity_scaling", "pso.preset", "pso.swarm_size",
                "max_path_poses", "start_time", "allow_partial_path", "pso.c1"]
    before = client.get_parameters(*settable)
    refused = {
        "pso__swarm_size": (-5, "swarm_size must be >= 1"),
        "position_tolerance": (0.0, "position_tolerance must be a finite number > 0"),
        "orientation_tolerance": (Parameter("orientation_tolerance", Parameter.Type.DOUBLE,
                                            math.nan), "must be a finite number > 0"),
        "pso__preset": ("fast", "pso.preset must be one of paper, default"),
        "velocity_scaling": (1.5, "velocity_scaling must be in (0, 1]"),
        "pso__c1": (Parameter("pso.c1", Parameter.Type.DOUBLE, math.nan),
                    "pso.c1 must not be NaN"),
        "max_path_poses": (0, "max_path_poses must be >= 1"),
        "start_time": ("soon", "start_time: expected float, got str"),
    }
    for name, (value, words) in refused.items():
        [result] = client.set_parameters(**{name: value})
        assert not result.successful and words in result.reason, (name, result.reason)
    assert client.get_parameters(*settable) == before
    # Every read-only parameter of pso_ik_ros.params is refused, even set to its own value
    # or to another value of its type, and keeps its value.
    from pso_ik_ros.params import SPECS
    read_only = [spec for spec in SPECS if spec.read_only]
    robot = ["name", "base_frame", "tool_frame", "joint_names", "dh.d", "dh.a", "dh.alpha",
             "dh.theta_offset", "lower", "upper", "max_velocity", "max_acceleration", "home",
             "tool_xyz", "tool_rpy", "collision.elements", "collision.disabled_pairs"]
    assert {spec.name for spec in read_only} == {
        "robot_config", "robot_description", "base_link", "tip_link",
        "robot_description_semantic", "robot_description_timeout", "rng_seed",
        "controller_action", "executor", *(f"robot.{name}" for name in robot)}
    names = [spec.name for spec in read_only]
    values = client.get_parameters(*names)
    others = {str: "other", int: 3, float: 2.5, bool: True, list[str]: ["a"] * 7,
              list[float]: [0.0] * 7}
    for spec, value in zip(read_only, values):
        for proposed in ([value] if value is not None else []) + [others[spec.kind]]:
            [result] = client.set_parameters(**{spec.name.replace(".", "__"): proposed})
            assert not result.successful and "read-only" in result.reason, \
                (spec.name, proposed, result.reason)
    assert client.get_parameters(*names) == values
    assert client.get_parameters(*settable) == before
    assert_still_serving(client)


def test_valid_runtime_parameters_apply_from_the_next_request(start_node):
    _, client = start_node("pso_ik_params", "-p", "rng_seed:=4")
    home = SIA.fk(SIA.home)
    targets = square_path(home)[:8]
    assert client.send_path(path_message(targets, "base_link"))[0].published
    results = client.set_parameters(max_path_poses=5, velocity_scaling=0.5, start_time=2)
    assert all(r.successful for r in results), [r.reason for r in results]
    assert client.get_parameters("start_time", "max_path_poses") == [2, 5]
    status, _ = client.send_path(path_message(targets, "base_link"))
    assert "more than max_path_poses = 5" in status.message
    # back along the square from where the last trajectory ended: no approach, start_time
    back = targets[7:3:-1]
    status, trajectory = client.send_path(path_message(back, "base_link"))
    assert status.published and status.approach_duration == 0.0, status.message
    q, times = check_trajectory(SIA, trajectory, back)
    assert times[1] == pytest.approx(2.0)
    np.testing.assert_allclose(times[1:], time_parameterize(
        q[1:], SIA.max_velocity, SIA.max_acceleration, velocity_scaling=0.5,
        start_time=2.0).times, atol=1e-6)
    # The paper preset runs a swarm from mid-range (no local solver, no restarts).
    results = client.set_parameters(pso__preset="paper", pso__swarm_size=20)
    assert all(r.successful for r in results), [r.reason for r in results]
    response = client.solve(matrix_to_pose(SIA.fk(np.radians([10, 20, 0, 50, 0, 30, 0]))),
                            seed=SIA.mid.tolist())
    assert response.generations > 0 and "local solver" not in response.message
    assert client.set_parameters(pso__preset="default")[0].successful
    assert_still_serving(client)


def test_more_paths_than_the_queue_holds_while_one_is_solved_are_refused_naming_it(start_node):
    # A long Path keeps the path thread busy (the paper preset, every generation a pose); one
    # at a time, with a service round trip after each (the Path, published before it, has then
    # reached the node), 13 short Paths follow: PATH_QUEUE_DEPTH (10) wait, the rest are
    # refused at once with a status naming the queue; the waiting ones are all solved later.
    _, client = start_node("pso_ik_queue", "-p", "pso.preset:=paper", "-p", "rng_seed:=1",
                           "-p", "pso.desired_error:=0.0", "-p", "max_path_poses:=3000",
                           "-p", "position_tolerance:=0.5", "-p", "orientation_tolerance:=3.2",
                           "-p", "max_joint_step:=10.0")   # the paper swarm jumps
    depth = node_module.PATH_QUEUE_DEPTH
    assert depth == 10
    home = SIA.fk(SIA.home)
    n_status = len(client.statuses)
    client.publisher.publish(path_message(circle_path(home, radius=0.05, points=3000),
                                          "base_link"))
    assert client.solve(matrix_to_pose(home), seed=SIA.home.tolist()).success
    short = line_path(home, (0.0, 0.0, -1.0), length=0.01, points=2)
    for _ in range(depth + 3):
        client.publisher.publish(path_message(short, "base_link"))
        assert client.solve(matrix_to_pose(home), seed=SIA.home.tolist()).success
    refusal = f"refused: {depth} Paths are already waiting to be solved"
    assert wait_for(lambda: sum(refusal in m.message for m in client.statuses[n_status:]) >= 3,
                    60.0, client.spin), [m.message for m in client.statuses[n_status:]]
    # the race is checked, not assumed: the long Path was still being solved meanwhile
    first = client.statuses[n_status:][:3]
    assert all(refusal in m.message and not m.published for m in first), \
        [m.message for m in client.statuses[n_status:]]
    # then the long one and the 10 that waited are all answered, none refused
    assert wait_for(lambda: len(client.statuses) >= n_status + 3 + 1 + depth, 600.0,
                    client.spin), len(client.statuses) - n_status
    rest = client.statuses[n_status + 3:]
    assert len(rest) == 1 + depth
    assert rest[0].solved == 3000 and rest[0].published, rest[0].message
    assert all(m.published and m.solved == 2 for m in rest[1:]), [m.message for m in rest]


def world_topics(client, name):
    """(the node's ~/collision_objects publisher, the ~/collision_markers arrays received),
    both matched."""
    objects = client.node.create_publisher(CollisionObject, f"/{name}/collision_objects", 10)
    markers = []
    client.node.create_subscription(MarkerArray, f"/{name}/collision_markers", markers.append,
                                    QoSProfile(depth=1,
                                               durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert wait_for(lambda: objects.get_subscription_count() > 0 and markers, 30.0, client.spin)
    return objects, markers


def test_a_solve_in_progress_keeps_the_world_it_started_with(start_node):
    # An impossible target runs a paper swarm's whole budget (5 s); once it has begun, a ball
    # around the arm is added: the answer's clearance is measured in the world the solve
    # started with (our own model, without the ball), and the next solve sees the ball.
    process, client = start_node("pso_ik_kept_world", "-p", "timeout:=5.0",
                                 "-p", "rng_seed:=3", "-p", "pso.preset:=paper",
                                 "-p", "pso.desired_error:=0.0",
                                 "-p", "pso.max_generations:=100000000",   # the whole budget
                                 "--log-level", "pso_ik_kept_world:=debug")
    objects, markers = world_topics(client, "pso_ik_kept_world")
    target = impossible_orientation(np.random.default_rng(4))
    taken = process.log().count("solve_ik: taken")      # the readiness probe's solves
    future = client.client.call_async(SolveIK.Request(target=matrix_to_pose(target)))
    # the node's debug line as this request's callback begins: the solve has the world it has
    # now (counted: a line from an earlier solve would let the ball in before this one)
    assert wait_for(lambda: process.log().count("solve_ik: taken") > taken, 30.0,
                    client.spin), process.log()
    assert not future.done()
    model = Model()
    msg = CollisionObject(id="dome", operation=CollisionObject.ADD)
    msg.header.frame_id = "base_link"
    msg.primitives = [SolidPrimitive(type=SolidPrimitive.SPHERE, dimensions=[0.5])]
    pose = Pose()
    pose.position.z, pose.orientation.w = float(SIA.d[0]) + 0.3, 1.0
    msg.primitive_poses = [pose]
    objects.publish(msg)
    model.apply(msg)
    expected = sorted(tuple(np.round(c, 9)) for c in model.balls.values())
    assert wait_for(lambda: _object_centres(markers[-1]) == expected, 30.0, client.spin)
    # (the node may apply the object only after the solve: then too the solve ran in the
    # world it started with, and the answer below must say so)
    assert wait_for(future.done, 60.0, client.spin), "no answer from ~/solve_ik"
    response = future.result()
    assert not response.success
    q = np.array(response.solution.position)
    before = float(ROBOT_MODEL.clearance(q[None])[0][0])
    after = float(model.world().clearance(q[None])[0][0])
    assert after < 0 < before or after < before - 0.05, (before, after)   # the ball matters
    assert response.clearance == pytest.approx(before, abs=1e-9), (before, after)
    # the next solve measures in the new world
    home = SIA.fk(SIA.home)
    response = _solve_ignoring_collisions(client, matrix_to_pose(home), SIA.home.tolist(), "", 0)
    assert response.clearance == pytest.approx(
        float(model.world().clearance(SIA.home[None])[0][0]), abs=1e-9)


LONG_PATH = "path: planning 1500 poses"     # the node's log line once the long Path is taken


def _long_path_node(start_node, name):
    """A node on the paper preset with no desired error (all 300 generations a pose), whose
    1500-pose Paths keep its path thread busy for seconds: (process, client)."""
    return start_node(name, "-p", "pso.preset:=paper", "-p", "rng_seed:=1",
                      "-p", "pso.desired_error:=0.0", "-p", "position_tolerance:=0.5",
                      "-p", "orientation_tolerance:=3.2",
                      "-p", "max_joint_step:=10.0")   # the paper swarm jumps


def _start_long_path(process, client):
    """Publish a 1500-pose circle about home; return once the node's log says it is being
    planned: the targets and the counts of statuses and trajectories before it."""
    targets = circle_path(SIA.fk(SIA.home), radius=0.05, points=1500)
    n_status, n_traj = len(client.statuses), len(client.trajectories)
    client.publisher.publish(path_message(targets, "base_link"))
    assert wait_for(lambda: LONG_PATH in process.log(), 120, client.spin), process.log()
    return targets, n_status, n_traj


def test_a_path_in_progress_keeps_the_world_it_started_with(start_node):
    # A 1500-pose circle keeps the path thread busy for seconds (the paper preset, every
    # generation a pose); while it is solved (checked: by the node's log), a ball is put around
    # the tool points of its last 300 poses, and the markers show the node has it. The Path
    # was planned in the empty world it started with: its last points put the tool inside
    # the ball (our own model). The next Path sees the ball.
    process, client = _long_path_node(start_node, "pso_ik_path_world")
    objects, markers = world_topics(client, "pso_ik_path_world")
    targets, n_status, n_traj = _start_long_path(process, client)
    tail = targets[1200:, :3, 3]
    centre = tail.mean(axis=0)
    radius = float(np.max(np.linalg.norm(tail - centre, axis=1))) + 0.03
    msg = collision_object("late", [sphere(centre, radius)])
    model = Model()
    objects.publish(msg)
    model.apply(msg)
    expected = sorted(tuple(np.round(c, 9)) for c in model.balls.values())
    assert wait_for(lambda: _object_centres(markers[-1]) == expected, 30.0, client.spin)
    assert wait_for(lambda: len(client.statuses) > n_status, 300, client.spin)
    status = client.statuses[n_status]
    assert status.published and status.solved == 1500, status.message
    # the order of events in the node's own log: the Path taken, the ball added, the Path's end
    log = process.log()
    added = log.index("collision object 'late' added", log.index(LONG_PATH))
    assert added < log.index("path: solved 1500 of 1500", added), log
    assert wait_for(lambda: len(client.trajectories) > n_traj, 60, client.spin)
    q = np.array([p.positions for p in client.trajectories[n_traj].points])[-1500:]
    world = model.world()
    assert world.clearance(q[1200:])[0].min() < 0        # planned in the world it started with
    assert ROBOT_MODEL.clearance(q)[0].min() >= MARGIN - 1e-9
    # the next Path: planned in the new world, never through the ball
    n_status, n_traj = len(client.statuses), len(client.trajectories)
    # (its tool points are inside the ball: no clear path exists, the refusal must name it)
    status, trajectory = client.send_path(path_message(targets[1200:1210], "base_link"))
    assert trajectory is None and not status.published, status.message
    assert "object 'late'" in status.message, status.message


def test_a_parameter_change_during_a_path_never_applies_half_way(start_node):
    # The paper preset with no desired error (all 300 generations a pose) keeps a 1500-pose
    # path busy for seconds; velocity_scaling changes while it is solved, and the whole
    # trajectory is still timed with the value it started with.
    process, client = _long_path_node(start_node, "pso_ik_torn")
    targets, n_status, n_traj = _start_long_path(process, client)
    asked = time.time()
    assert all(r.successful for r in client.set_parameters(velocity_scaling=0.25,
                                                           position_tolerance=1e-9))
    assert wait_for(lambda: len(client.statuses) > n_status, 300, client.spin)
    # the order of events in the node's own log: the Path taken, the change applied, then the
    # Path's end (so the change did land while it was being solved)
    log = process.log()
    changed = log.index("parameters set: ", log.index(LONG_PATH))
    assert changed < log.index("path: solved 1500 of 1500", changed), log
    status = client.statuses[n_status]
    # The status stamp is taken when the path thread takes the Path: before the change.
    began = status.header.stamp.sec + 1e-9 * status.header.stamp.nanosec
    assert began < asked, ("the Path was taken after the parameter change", began, asked)
    assert status.published and status.solved == 1500, status.message
    assert wait_for(lambda: len(client.trajectories) > n_traj, 60, client.spin)
    trajectory = client.trajectories[n_traj]
    q = np.array([p.positions for p in trajectory.points])[-1500:]        # the Path's part
    times = np.array([seconds(p.time_from_start) for p in trajectory.points])[-1500:]
    expected, _ = time_within_deviation(      # the node's timing, with the scaling it started
        q, lambda joints: SIA.fk(joints)[:, :3, 3], 1e-3, SIA.max_velocity,
        SIA.max_acceleration, velocity_scaling=1.0, start_time=times[0])
    np.testing.assert_allclose(times, expected.times, atol=1e-6)
    assert status.max_position_error > 1e-9        # solved with the tolerance it started with


# ------------------------------------------------------------------ one long-lived node


class Model:
    """What the test expects of the node: the parameters it has set."""

    def __init__(self):
        self.tolerance = (1e-6, 1e-5)
        self.max_path_poses = 2000
        self.allow_partial = False
        self.preset = "default"
        self.balls = {}                  # the world's objects: id -> centre [m]
        self.radii = {}                  # and id -> radius [m]

    def world(self):
        """Our own collision model of the node's world: the robot's, plus the balls."""
        return ROBOT_MODEL.with_obstacles([Element(f"object '{name}'", WORLD,
                                                   (Capsule.sphere(centre, self.radii[name]),))
                                           for name, centre in self.balls.items()])

    def apply(self, msg):
        """What the node does with a CollisionObject of _collision_object."""
        if msg.operation == CollisionObject.REMOVE:
            if msg.id:
                self.balls.pop(msg.id, None)
            else:
                self.balls.clear()
        elif msg.primitives[0].dimensions[0] > 0:
            p = msg.primitive_poses[0].position
            self.balls[msg.id] = np.array([p.x, p.y, p.z])
            self.radii[msg.id] = float(msg.primitives[0].dimensions[0])


ROBOT_MODEL = collision_from_params(SIA, flat_parameters("sia20d"))
MARGIN = 0.01                            # the node's default collision_margin [m]


def _object_centres(array):
    return sorted(tuple(np.round([m.pose.position.x, m.pose.position.y, m.pose.position.z], 9))
                  for m in array.markers if m.ns.endswith("/objects") and m.action == Marker.ADD)


IN_COLLISION = "not solved: in collision: "


def _solve_ignoring_collisions(client, pose, seed, mode, max_solutions, timeout=60.0):
    future = client.client.call_async(SolveIK.Request(target=pose, seed=list(seed), mode=mode,
                                                      max_solutions=max_solutions,
                                                      ignore_collisions=True))
    assert wait_for(future.done, timeout, client.spin), "no answer from ~/solve_ik"
    return future.result()


def _collision_object(rng, pick):
    """A random change of the world: a ball added or moved in the arm's reach, one removed,
    all removed, or a zero-size ball the node refuses."""
    kind = pick.choice(["add", "add", "remove", "clear", "bad"])
    msg = CollisionObject(id=pick.choice(["ball", "post"]))
    msg.header.frame_id = "base_link"
    if kind in ("remove", "clear"):
        msg.operation = CollisionObject.REMOVE
        msg.id = "" if kind == "clear" else msg.id
        return msg
    msg.primitives = [SolidPrimitive(type=SolidPrimitive.SPHERE,
                                     dimensions=[0.0 if kind == "bad" else 0.05])]
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (
        float(v) for v in rng.uniform(-0.7, 0.7, 3) + (0.0, 0.0, SIA.d[0]))
    pose.orientation.w = 1.0
    msg.primitive_poses = [pose]
    return msg


def _malformed_request(rng):
    pose = matrix_to_pose(SIA.fk(SIA.home))
    kind = rng.integers(4)
    if kind == 0:
        pose.position.y = [math.nan, math.inf, -math.inf][rng.integers(3)]
        return pose, [], "refused: target.position.y is"
    if kind == 1:
        pose.orientation.x = pose.orientation.y = pose.orientation.z = pose.orientation.w = 0.0
        return pose, [], "zero quaternion"
    if kind == 2:
        return pose, [0.0] * int(rng.integers(0, 3) * 4 + 1), "values, the robot has 7 joints"
    return pose, [0.0, 0.0, 0.0, 9.0, 0.0, 0.0, 0.0], "outside the limits of joint_u"


def test_random_interleavings_on_one_long_lived_node(start_node):
    """Seeded random mixes of every kind of input against one node: each request answered,
    each success confirmed by FK within the tolerance in force, the node serving at the end."""
    process, client = start_node("pso_ik_stateful", "-p", "rng_seed:=9")
    objects = client.node.create_publisher(CollisionObject, "/pso_ik_stateful/collision_objects",
                                           10)
    markers = []
    client.node.create_subscription(MarkerArray, "/pso_ik_stateful/collision_markers",
                                    markers.append, QoSProfile(
                                        depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert wait_for(lambda: objects.get_subscription_count() > 0 and markers, 30.0, client.spin)
    rng = np.random.default_rng(2026)
    pick = random.Random(2026)
    # the world objects and ignore_collisions draw from generators of their own: the sequence
    # of the other kinds stays the one this test has always run
    world_rng, world_pick = np.random.default_rng(16), random.Random(16)
    model, counts = Model(), {}
    home = SIA.fk(SIA.home)
    for step in range(70):
        if world_pick.random() < 0.2:                  # the world changes between requests
            msg = _collision_object(world_rng, world_pick)
            objects.publish(msg)
            model.apply(msg)
            counts["object"] = counts.get("object", 0) + 1
            # wait until the node's markers show our world: it has swapped to it
            expected = sorted(tuple(np.round(c, 9)) for c in model.balls.values())
            assert wait_for(lambda: _object_centres(markers[-1]) == expected, 30.0,
                            client.spin), (step, expected, _object_centres(markers[-1]))
        kind = pick.choice(["solvable", "solvable", "solvable", "out_of_reach", "impossible",
                            "malformed", "path", "path_partial", "path_bad", "parameter",
                            "parameter_bad"])
        counts[kind] = counts.get(kind, 0) + 1
        if kind == "solvable":
            q, target = random_reachable(rng)
            seed = rng.uniform(SIA.lower, SIA.upper).tolist() if pick.random() < 0.3 else []
            # a third of the requests name a mode of their own and ask for several solutions
            mode, wanted = (pick.choice(["speed", "distance", "manipulability", "limits"]),
                            pick.choice([0, 1, 3])) if pick.random() < 0.33 else ("", 0)
            # a quarter ignore the collision model (and the balls of "object")
            ignore = world_pick.random() < 0.25
            if ignore:
                response = _solve_ignoring_collisions(client, matrix_to_pose(target), seed,
                                                      mode, wanted)
            else:
                response = client.solve(matrix_to_pose(target), seed=seed, mode=mode,
                                        max_solutions=wanted)
            assert response.message
            # judged by our own collision model of the world: a reachable target may have no
            # clear solution; then the answer is under the margin and the refusal names it
            world = model.world()
            own = float(world.clearance(np.array(response.solution.position)[None])[0][0])
            assert response.clearance == pytest.approx(own, abs=1e-9), response.message
            collided = not ignore and own < MARGIN - 1e-9
            if response.message.startswith(IN_COLLISION):
                assert not ignore and own < 0, (own, response.message)
            if collided:
                assert not response.success, (own, response.message)
                counts["in collision"] = counts.get("in collision", 0) + 1
            if response.success:
                assert 1 <= len(response.solutions) <= max(wanted, 1)
                assert list(response.solutions[0].position) == list(response.solution.position)
                for solution in response.solutions:
                    position, angle = pose_errors(target, SIA.fk(np.array(solution.position)))
                    assert position <= model.tolerance[0] and angle <= model.tolerance[1]
                    if not ignore:
                        assert world.clearance(np.array(solution.position)[None])[0][0] \
                            >= MARGIN - 1e-9
            # FK of known joints: reachable, so the default preset (multi-start local solver)
            # must solve it; the paper preset (a plain swarm) may miss at these tolerances.
            if model.preset == "default":
                assert response.success or collided, (step, response.message)
            _, position, angle = check_solution(SIA, response, target)
            if response.success:
                assert position <= model.tolerance[0] and angle <= model.tolerance[1]
                counts["solved"] = counts.get("solved", 0) + 1
            else:
                assert position > model.tolerance[0] or angle > model.tolerance[1] or collided
        elif kind in ("out_of_reach", "impossible"):
            target = impossible_orientation(rng) if kind == "impossible" else None
            pose = OUT_OF_REACH if target is None else matrix_to_pose(target)
            response = client.solve(pose)
            assert not response.success and response.message.startswith("not solved")
            if target is not None:
                check_solution(SIA, response, target)
        elif kind == "malformed":
            pose, seed, words = _malformed_request(rng)
            response = client.solve(pose, seed=seed)
            assert not response.success and words in response.message, response.message
        elif kind.startswith("path"):
            _, start = random_reachable(rng) if pick.random() < 0.5 else (None, home)
            targets = line_path(start, rng.normal(size=3), length=0.05, points=6)
            frame = "base_link"
            if kind == "path_partial":
                targets[3, :3, 3] = (4.0, 0.0, 0.0)
            msg = path_message(targets, frame)
            if kind == "path_bad":
                bad = pick.choice(["frame", "empty", "nan", "pose_frame", "long"])
                if bad == "frame":
                    msg.header.frame_id = "world"
                elif bad == "empty":
                    msg.poses = []
                elif bad == "nan":
                    msg.poses[2].pose.orientation.z = math.nan
                elif bad == "pose_frame":
                    msg.poses[1].header.frame_id = "camera"
                else:
                    msg = path_message(np.repeat(targets, model.max_path_poses // 6 + 1, axis=0),
                                       frame)
            status, trajectory = client.send_path(msg)
            assert status.message
            if kind == "path_bad":
                assert status.message.startswith("refused") and trajectory is None
                assert not status.published and status.fraction == 0.0
            else:
                if kind == "path_partial":
                    assert status.solved <= 3 and status.first_failed_index >= 0
                assert status.published == (trajectory is not None)
                assert status.published == (status.solved == 6 or (
                    model.allow_partial and status.solved > 0)), status.message
                if trajectory is not None:
                    check_trajectory(SIA, trajectory, targets[:status.solved], model.tolerance)
        elif kind == "parameter":
            choice = pick.choice(["tolerance", "partial", "poses", "preset", "swarm", "mode"])
            if choice == "tolerance":
                model.tolerance = (float(10 ** rng.uniform(-6, -4)),
                                   float(10 ** rng.uniform(-5, -3)))
                values = dict(position_tolerance=model.tolerance[0],
                              orientation_tolerance=model.tolerance[1])
            elif choice == "partial":
                model.allow_partial = not model.allow_partial
                values = dict(allow_partial_path=model.allow_partial)
            elif choice == "poses":
                model.max_path_poses = pick.choice([6, 50, 2000])
                values = dict(max_path_poses=model.max_path_poses)
            elif choice == "preset":
                model.preset = pick.choice(["default", "default", "paper"])
                values = dict(pso__preset=model.preset)
            elif choice == "mode":
                values = dict(mode=pick.choice(["speed", "distance", "limits"]))
            else:
                values = dict(pso__swarm_size=pick.choice([20, 50, 80]))
            assert all(r.successful for r in client.set_parameters(**values)), values
        else:
            name, value = pick.choice([("pso__swarm_size", 0), ("velocity_scaling", 0.0),
                                       ("position_tolerance", -1.0), ("pso__preset", "x"),
                                       ("robot__name", "other"), ("mode", "fastest"),
                                       ("goal_weights__limits", -1.0)])
            [result] = client.set_parameters(**{name: value})
            assert not result.successful and result.reason
    assert process.process.poll() is None, "the node died"
    assert all(r.successful for r in client.set_parameters(
        pso__preset="default", position_tolerance=1e-6, orientation_tolerance=1e-5))
    # the random balls rarely touch an answer: one more on the forearm of a known solution A
    # of a target whose other solution B (found here by the core) keeps clear of everything;
    # the node's answer must be clear by our own model
    q_a = SIA.home.copy()
    q_a[2] = 0.6
    forearm = dict(ROBOT_MODEL.world_capsules(q_a))["link_u"]
    msg = CollisionObject(id="on_a", operation=CollisionObject.ADD)
    msg.header.frame_id = "base_link"
    msg.primitives = [SolidPrimitive(type=SolidPrimitive.SPHERE, dimensions=[0.05])]
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in
                                                         0.5 * (forearm.a + forearm.b))
    pose.orientation.w = 1.0
    msg.primitive_poses = [pose]
    objects.publish(msg)
    model.apply(msg)
    expected = sorted(tuple(np.round(c, 9)) for c in model.balls.values())
    assert wait_for(lambda: _object_centres(markers[-1]) == expected, 30.0, client.spin)
    world = model.world()
    target = SIA.fk(q_a)
    assert world.clearance(q_a[None])[0][0] < 0
    others = IkSolver(SIA, rng=2, timeout=0.2).solve_many(target, 8, seed=q_a, timeout=0.5,
                                                          avoid_collisions=False)
    assert any(r.success and world.clearance(r.q[None])[0][0] >= 2 * MARGIN for r in others)
    response = client.solve(matrix_to_pose(target), seed=q_a.tolist())
    assert response.success, response.message
    q, position, angle = check_solution(SIA, response, target)
    assert position <= 1e-6 and angle <= 1e-5
    assert world.clearance(q[None])[0][0] >= MARGIN - 1e-9, response.message
    objects.publish(CollisionObject(operation=CollisionObject.REMOVE))        # remove all
    assert wait_for(lambda: not any(m.ns.endswith("/objects") and m.action == Marker.ADD
                                    for m in markers[-1].markers), 30.0, client.spin)
    assert_still_serving(client)
    assert set(counts) >= {"solvable", "malformed", "path", "parameter", "object"}, counts
    assert counts.get("solved", 0) >= counts["solvable"] // 2, counts


def test_a_burst_of_64_outstanding_requests_from_one_client_is_answered_in_full(start_node):
    # At a service queue depth of 10, 22 of 32 requests sent at once were lost (no answer
    # ever came); every one of these must be answered, each success checked by FK.
    from pso_ik_interfaces.srv import SolveIK
    _, client = start_node("pso_ik_burst", "-p", "rng_seed:=8")
    rng = np.random.default_rng(64)
    targets = [random_reachable(rng)[1] for _ in range(64)]
    futures = [client.client.call_async(SolveIK.Request(target=matrix_to_pose(t)))
               for t in targets]
    assert wait_for(lambda: all(f.done() for f in futures), 180, client.spin), \
        f"{sum(not f.done() for f in futures)} of 64 requests never answered"
    solved = 0
    for target, future in zip(targets, futures):
        response = future.result()
        assert response is not None and response.message
        assert response.success, response.message        # FK of known joints: reachable
        _, position, angle = check_solution(SIA, response, target)
        assert position <= 1e-6 and angle <= 1e-5
        solved += 1
    assert solved == 64
    assert_still_serving(client)


# ------------------------------------------------------------------ determinism, shutdown


def _sequence(client):
    rng = np.random.default_rng(42)
    answers = []
    for _ in range(6):
        _, target = random_reachable(rng)
        response = client.solve(matrix_to_pose(target))
        answers.append((response.success, tuple(response.solution.position),
                        response.generations))
    answers.append(client.solve(matrix_to_pose(impossible_orientation(rng))).solution.position)
    status, trajectory = client.send_path(path_message(square_path(SIA.fk(SIA.home))[:5], ""))
    answers.append(tuple(tuple(p.positions) for p in trajectory.points))
    return answers


def test_a_fixed_rng_seed_repeats_the_answers(start_node):
    # A solve cut short by its time budget depends on the machine's speed: give it room.
    first = _sequence(start_node("pso_ik_det_a", "-p", "rng_seed:=123", "-p", "timeout:=30.0")[1])
    second = _sequence(start_node("pso_ik_det_b", "-p", "rng_seed:=123", "-p", "timeout:=30.0")[1])
    other = _sequence(start_node("pso_ik_det_c", "-p", "rng_seed:=124", "-p", "timeout:=30.0")[1])
    assert first == second
    assert first != other


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_ends_the_node_cleanly_while_a_long_path_is_solved(start_node, sig):
    process, client = start_node(f"pso_ik_{sig.name.lower()}", "-p", "pso.preset:=paper",
                                 "-p", "position_tolerance:=0.5",
                                 "-p", "orientation_tolerance:=3.2",
                                 "-p", "max_joint_step:=10.0")   # the paper swarm jumps
    n_status = len(client.statuses)
    client.publisher.publish(path_message(circle_path(SIA.fk(SIA.home), 0.05, 2000), ""))
    # the node's log says it took the Path; "path aborted (stopped at pose ...)" below shows
    # it was still being solved when the signal came
    assert wait_for(lambda: "path: planning 2000 poses" in process.log(), 120, client.spin), \
        process.log()
    process.process.send_signal(sig)
    code = process.process.wait(60)          # a bound on a hang, not a timing figure
    log = process.log()
    assert code == 0, (code, log)
    assert "Traceback" not in log and f"shutting down ({sig.name})" in log, log
    assert "path aborted (stopped at pose" in log and "the node is shutting down" in log, log
    # the order of events: the signal, then the Path aborted at a pose before its end
    assert log.index(f"shutting down ({sig.name})") < log.index("path aborted (stopped at pose")
    stopped = int(re.search(r"path aborted \(stopped at pose (\d+)", log).group(1))
    assert stopped < 2000, log
    assert len(client.statuses) <= n_status + 1


def test_the_parameter_tables_are_the_ones_the_node_declares():
    from pso_ik_ros.params import KEY_PARAMETERS, markdown_table
    root = FilePath(__file__).resolve().parents[2]
    hint = "run python -m pso_ik_ros.params --update"
    assert markdown_table() in (root / "docs" / "parameters.md").read_text(), hint
    assert markdown_table(KEY_PARAMETERS) in (root / "README.md").read_text(), hint
