"""The robot in the loop, over real DDS: the node's current state from joint_states (seeds,
stale states, seed_state by name), trajectories that begin where the arm is (point 0, the
approach segment, refused without it), and execution through a FollowJointTrajectory
controller (our mock of ros2_control's joint_trajectory_controller, pso_ik_ros.mock_controller)
with cancel, and without a controller.

Every answer is judged here: joints by our own FK, approaches by our own sampling of the
quintic the controller interpolates and our own clearance of the robot's collision model.
"""
import random

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from pso_ik_interfaces.action import PlanCartesianPath
from pso_ik_interfaces.srv import PlanPath, SolveIK
from pso_ik_ros.conversions import matrix_to_pose, path_message
from pso_ik_ros.core import line_path, pose_errors, sample_quintic
from pso_ik_ros.core.collision_sources import load_collision_model
from pso_ik_ros.execution import NOT_SENT_START
from pso_ik_ros.launching import ChildProcess, NodeProcess, ros_environment, wait_for

from checks import SIA, collision_object, seconds, sphere
from conftest import IkClient

NAMESPACE = "/loop"
MODEL, _ = load_collision_model(SIA, "sia20d")
MARGIN = 0.01                           # the node's default collision_margin [m]
CHECK_STEP = 0.02                       # the approach is checked at this joint spacing [rad]
STATE_TIMEOUT = 1.0                     # the node's default joint_state_timeout [s]


class States:
    """Publishes joint_states into the namespace from this process (a robot driver's
    joint_state_broadcaster), names in a shuffled order; off by default."""

    def __init__(self, node, namespace=NAMESPACE):
        self.publisher = node.create_publisher(JointState, f"{namespace}/joint_states", 10)
        self.q = None
        self.timer = node.create_timer(0.02, self._publish)
        self.names = list(SIA.joint_names)
        random.Random(4).shuffle(self.names)
        self.extra = True                   # a joint that is not in the chain, ignored
        self.sent = 0                       # messages the node's subscription was matched for

    def _publish(self):
        if self.q is None:
            return
        if self.publisher.get_subscription_count() > 0:
            self.sent += 1
        index = [SIA.joint_names.index(n) for n in self.names]
        msg = JointState(name=self.names + (["gripper_finger"] if self.extra else []),
                         position=[float(self.q[i]) for i in index]
                         + ([0.01] if self.extra else []))
        self.publisher.publish(msg)


@pytest.fixture(scope="module")
def loop(ros_node, tmp_path_factory):
    """A node in NAMESPACE reading joint_states published by this test (no controller)."""
    log = tmp_path_factory.mktemp("loop") / "node.log"
    process = NodeProcess(["-r", f"__ns:={NAMESPACE}", "-p", "rng_seed:=11",
                           "-p", "controller_timeout:=1.0"],
                          env=ros_environment(), log_path=str(log))
    client = IkClient(ros_node, f"{NAMESPACE}/pso_ik")
    assert client.ready(), f"node did not come up:\n{process.log()}"
    plan = ros_node.create_client(PlanPath, f"{NAMESPACE}/pso_ik/plan_path")
    action = ActionClient(ros_node, PlanCartesianPath, f"{NAMESPACE}/pso_ik/plan_cartesian_path")
    assert wait_for(plan.service_is_ready, 30.0, client.spin)
    assert wait_for(action.server_is_ready, 30.0, client.spin)
    states = States(ros_node)
    yield process, client, plan, action, states
    ros_node.destroy_timer(states.timer)
    process.stop()


def random_clear_state(rng, near=None, spread=None):
    """A configuration inside the limits (within the middle 80 % of each range), clear of the
    robot's own links by 3 cm, by the test's own collision model."""
    for _ in range(1000):
        if near is None:
            q = SIA.lower + (0.1 + 0.8 * rng.random(SIA.dof)) * (SIA.upper - SIA.lower)
        else:
            q = np.clip(near + rng.uniform(-spread, spread, SIA.dof), SIA.lower, SIA.upper)
        if MODEL.clearance(q[None])[0][0] > 0.03:
            return q
    raise AssertionError("no clear configuration found")


def publish_state(client, states, q):
    """Publish q on joint_states until ten messages have gone out to the node's subscription
    (the answers' seed_source then shows whether the node took it)."""
    states.q = np.array(q, dtype=float)
    sent = states.sent
    assert wait_for(lambda: states.sent >= sent + 10, 30.0, client.spin), "joint_states unheard"


def solve(client, target, **fields):
    request = SolveIK.Request(target=matrix_to_pose(target), **fields)
    future = client.client.call_async(request)
    assert wait_for(future.done, 60.0, client.spin), "no answer from ~/solve_ik"
    return future.result()


def fk_checked(response, target):
    q = np.array(response.solution.position)
    position, angle = pose_errors(target, SIA.fk(q))
    assert position <= 1e-6 and angle <= 1e-5, response.message
    return q


def plan(client, plan_client, targets, timeout=120.0, **fields):
    future = plan_client.call_async(PlanPath.Request(path=path_message(targets, "base_link"),
                                                     **fields))
    assert wait_for(future.done, timeout, client.spin), "no answer from ~/plan_path"
    return future.result()


def trajectory_arrays(trajectory):
    q = np.array([p.positions for p in trajectory.points])
    t = np.array([seconds(p.time_from_start) for p in trajectory.points])
    v = np.array([p.velocities for p in trajectory.points])
    a = np.array([p.accelerations for p in trajectory.points])
    return q, t, v, a


def controller_samples(trajectory):
    """The joints the controller goes through: the trajectory's quintic (positions, velocities,
    accelerations at each point), sampled here at most CHECK_STEP / 4 apart in every joint."""
    q, t, v, a = trajectory_arrays(trajectory)
    step = np.max(np.abs(np.diff(q, axis=0)))
    samples = max(8, int(np.ceil(4 * step / CHECK_STEP)) + 1)
    _, pos, vel, acc = sample_quintic(q, t, v, a, samples=samples)
    return pos, vel, acc


def check_path_part(trajectory, targets):
    """The last len(targets) points reach the targets (our FK); returns their joints."""
    q = np.array([p.positions for p in trajectory.points[-len(targets):]])
    for target, pose in zip(targets, SIA.fk(q)):
        position, angle = pose_errors(target, pose)
        assert position <= 1e-6 and angle <= 1e-5
    return q


# ------------------------------------------------------------------ the current state


def test_an_empty_seed_solves_near_the_published_joint_states(loop):
    _, client, _, _, states = loop
    rng = np.random.default_rng(3)
    for _ in range(5):
        state = random_clear_state(rng)
        publish_state(client, states, state)
        near = random_clear_state(rng, near=state, spread=0.05)
        target = SIA.fk(near)
        response = solve(client, target)
        assert response.success, response.message
        assert response.seed_source == "joint_states"
        q = fk_checked(response, target)
        # a solution 0.05 rad from the state exists: the answer is that near one, not a far one
        assert np.max(np.abs(q - state)) < 0.15, (q - state)


def test_a_stale_state_falls_back_and_the_answer_says_so(loop):
    _, client, _, _, states = loop
    publish_state(client, states, SIA.home)
    assert solve(client, SIA.fk(SIA.home)).seed_source == "joint_states"
    states.q = None                                    # the driver stops publishing
    # solves until the node takes the state as stale (joint_state_timeout), bounded
    answers = []
    assert wait_for(lambda: answers.append(solve(client, SIA.fk(SIA.home)))
                    or answers[-1].seed_source != "joint_states", 10 * STATE_TIMEOUT,
                    client.spin), "the state never went stale"
    response = answers[-1]
    assert response.success, response.message
    assert response.seed_source in ("last trajectory", "mid-range")


def test_a_state_missing_a_chain_joint_is_not_used_and_is_logged_by_name(loop):
    process, client, _, _, states = loop
    states.names = [n for n in SIA.joint_names if n != "joint_e"]
    states.q = SIA.home.copy()
    try:
        # until the node has said so (the log names the joint), then past any earlier state
        assert wait_for(lambda: "lacks joint 'joint_e'" in process.log(), 30.0, client.spin)
        answers = []
        assert wait_for(lambda: answers.append(solve(client, SIA.fk(SIA.home)))
                        or answers[-1].seed_source != "joint_states", 10 * STATE_TIMEOUT,
                        client.spin), "a state without joint_e was used"
    finally:
        states.names = list(SIA.joint_names)
        random.Random(4).shuffle(states.names)
        states.q = None


def test_seed_state_by_name_in_any_order_and_refused_by_name(loop):
    _, client, _, _, _ = loop
    rng = np.random.default_rng(8)
    state = random_clear_state(rng)
    target = SIA.fk(random_clear_state(rng, near=state, spread=0.05))
    names = list(reversed(SIA.joint_names))
    seed_state = JointState(name=names, position=[float(state[SIA.joint_names.index(n)])
                                                  for n in names])
    response = solve(client, target, seed_state=seed_state)
    assert response.success and response.seed_source == "seed_state", response.message
    assert np.max(np.abs(fk_checked(response, target) - state)) < 0.15
    missing = JointState(name=names[1:], position=list(seed_state.position[1:]))
    response = solve(client, target, seed_state=missing)
    assert not response.success and f"'{names[0]}'" in response.message
    assert response.message.startswith("refused")
    unknown = JointState(name=names + ["gripper_finger"],
                         position=list(seed_state.position) + [0.0])
    response = solve(client, target, seed_state=unknown)
    assert not response.success and "'gripper_finger'" in response.message
    # the same for a Path
    answer = plan(client, loop[2], line_path(target, (0.0, 1.0, 0.0), 0.02, 3),
                  seed_state=missing)
    assert not answer.status.published and f"'{names[0]}'" in answer.status.message


# ------------------------------------------------------------------ trajectories from the state


@pytest.mark.parametrize("via", ["topic", "service", "action"])
def test_a_path_starts_at_the_published_state(loop, via):
    _, client, plan_client, action, states = loop
    state = random_clear_state(np.random.default_rng(5))
    publish_state(client, states, state)
    targets = line_path(SIA.fk(state), (0.0, 0.0, 1.0), length=0.03, points=10)
    if via == "topic":
        status, trajectory = client.send_path(path_message(targets, "base_link"))
    elif via == "service":
        answer = plan(client, plan_client, targets)
        status, trajectory = answer.status, answer.trajectory
    else:
        goal = action.send_goal_async(PlanCartesianPath.Goal(
            path=path_message(targets, "base_link")))
        assert wait_for(goal.done, 30.0, client.spin) and goal.result().accepted
        result = goal.result().get_result_async()
        assert wait_for(result.done, 120.0, client.spin)
        status, trajectory = result.result().result.status, result.result().result.trajectory
    assert status.published, status.message
    assert status.seed_source == "joint_states"
    q, t, _, _ = trajectory_arrays(trajectory)
    assert np.array_equal(q[0], state) and t[0] == 0.0            # point 0 is the state
    assert status.approach_duration == 0.0                        # the first pose is at it
    assert len(q) == len(targets) + 1
    check_path_part(trajectory, targets)


def far_first_pose(client, states):
    """(state, first): the arm published at a clear state, and a clear configuration up to
    0.8 rad from it in every joint, whose tool pose starts the Path."""
    rng = np.random.default_rng(6)
    state = random_clear_state(rng)
    first = random_clear_state(rng, near=state, spread=0.8)
    publish_state(client, states, state)
    return state, first


def test_a_far_first_pose_gets_an_approach_checked_by_fk_and_clearance(loop):
    _, client, plan_client, _, states = loop
    state, first = far_first_pose(client, states)
    targets = line_path(SIA.fk(first), (0.0, 0.0, 1.0), length=0.03, points=10)
    answer = plan(client, plan_client, targets)
    status, trajectory = answer.status, answer.trajectory
    assert status.published and status.fraction == 1.0, status.message
    q, t, v, a = trajectory_arrays(trajectory)
    path_q = check_path_part(trajectory, targets)
    assert np.array_equal(q[0], state) and t[0] == 0.0
    assert np.all(np.diff(t) > 0)
    assert status.approach_duration > 0.0
    assert status.approach_max_joint_move == pytest.approx(np.max(np.abs(path_q[0] - state)),
                                                           abs=1e-9)
    approach_end = len(q) - len(targets)
    assert t[approach_end] == pytest.approx(status.approach_duration, abs=1e-9)
    pos, vel, acc = controller_samples(trajectory)
    assert np.all(np.abs(vel) <= SIA.max_velocity * (1 + 1e-3))
    assert np.all(np.abs(acc) <= SIA.max_acceleration * (1 + 1e-3))
    clearance, _ = MODEL.clearance(pos)
    assert clearance.min() >= MARGIN - 1e-4


def test_an_approach_goes_around_an_obstacle_placed_between(loop):
    """The arm reaching out and swung about joint_s; a ball where its forearm is half way along
    the straight joint-space line to the first pose's solution. A way around is known to
    exist (half way, leaning back on joint_l passes behind the ball: checked here)."""
    from pso_ik_interfaces.msg import CollisionObject
    from pso_ik_ros.core.collision import WORLD, Capsule, Element

    process, client, plan_client, _, states = loop
    ros_node = client.node
    reach = np.array([0.0, 0.7, 0.0, 0.9, 0.0, 0.6, 0.0])
    state, first = reach.copy(), reach.copy()
    state[0], first[0] = -0.9, 0.9
    publish_state(client, states, state)
    targets = line_path(SIA.fk(first), (0.0, 0.0, 1.0), length=0.02, points=5)
    free = plan(client, plan_client, targets)            # where the first pose is solved
    assert free.status.published, free.status.message
    goal = check_path_part(free.trajectory, targets)[0]
    middle = 0.5 * (state + goal)
    forearm = next(e for e in MODEL.elements if e.name.endswith("link_u"))
    pose, capsule = MODEL.body_poses(middle)[forearm.body], forearm.capsules[0]
    centre, radius = pose[:3, :3] @ (0.5 * (capsule.a + capsule.b)) + pose[:3, 3], 0.03
    world = MODEL.with_obstacles([Element("object 'ball'", WORLD,
                                          (Capsule.sphere(centre, radius),))])
    line = state + np.linspace(0.0, 1.0, 201)[:, None] * (goal - state)
    assert world.clearance(line)[0].min() < 0.0          # the straight line hits the ball

    def around(joint, lean):     # half way, one joint moved by `lean` [rad]
        via = middle.copy()
        via[joint] = np.clip(via[joint] + lean, SIA.lower[joint], SIA.upper[joint])
        legs = np.concatenate([state + np.linspace(0, 1, 101)[:, None] * (via - state),
                               via + np.linspace(0, 1, 101)[:, None] * (goal - via)])
        return world.clearance(legs)[0].min()

    # and a way around exists
    assert max(around(joint, lean) for joint in range(SIA.dof)
               for lean in (-1.2, -0.8, -0.5, 0.5, 0.8, 1.2)) >= MARGIN

    publisher = ros_node.create_publisher(CollisionObject,
                                          f"{NAMESPACE}/pso_ik/collision_objects", 10)
    assert wait_for(lambda: publisher.get_subscription_count() > 0, 10.0, client.spin)
    added = process.log().count("collision object 'ball' added")
    publisher.publish(collision_object("ball", [sphere(centre, radius)]))
    assert wait_for(lambda: process.log().count("collision object 'ball' added") > added, 30.0,
                    client.spin), process.log()
    try:
        answer = plan(client, plan_client, targets)
        status, trajectory = answer.status, answer.trajectory
        assert status.published, status.message
        q, _, _, _ = trajectory_arrays(trajectory)
        assert np.array_equal(q[0], state)
        goal = check_path_part(trajectory, targets)[0]
        line = state + np.linspace(0.0, 1.0, 201)[:, None] * (goal - state)
        assert world.clearance(line)[0].min() < 0.0      # still a case that needs going around
        pos, _, _ = controller_samples(trajectory)
        assert world.clearance(pos)[0].min() >= MARGIN - 1e-3
        assert "around an obstacle" in status.message
    finally:
        removed = process.log().count("collision object 'ball' removed")
        publisher.publish(CollisionObject(id="ball", operation=CollisionObject.REMOVE))
        assert wait_for(lambda: process.log().count("collision object 'ball' removed")
                        > removed, 30.0, client.spin), process.log()
        ros_node.destroy_publisher(publisher)


def test_without_approach_a_far_path_is_refused_with_the_distance(loop):
    _, client, plan_client, _, states = loop
    _, first = far_first_pose(client, states)
    assert all(r.successful for r in client.set_parameters(approach=False))
    try:
        answer = plan(client, plan_client,
                      line_path(SIA.fk(first), (0.0, 0.0, 1.0), length=0.03, points=10))
        assert not answer.status.published
        assert "start_tolerance" in answer.status.message
        assert "rad from the start state" in answer.status.message
    finally:
        assert all(r.successful for r in client.set_parameters(approach=True))


# ------------------------------------------------------------------ execution


@pytest.fixture(scope="module")
def cell(ros_node, tmp_path_factory):
    """A node and the mock controller in namespace /cell: the loop closed."""
    logs = tmp_path_factory.mktemp("cell")
    controller = ChildProcess("pso_ik_ros.mock_controller", ["--ros-args", "-r", "__ns:=/cell"],
                              env=ros_environment(), log_path=str(logs / "controller.log"))
    process = NodeProcess(["-r", "__ns:=/cell", "-p", "rng_seed:=13"], env=ros_environment(),
                          log_path=str(logs / "node.log"))
    client = IkClient(ros_node, "/cell/pso_ik")
    assert client.ready(), f"node did not come up:\n{process.log()}"
    received = []
    ros_node.create_subscription(JointState, "/cell/joint_states",
                                 lambda m: received.append(np.array(m.position)),
                                 QoSProfile(depth=100))
    plan_client = ros_node.create_client(PlanPath, "/cell/pso_ik/plan_path")
    action = ActionClient(ros_node, PlanCartesianPath, "/cell/pso_ik/plan_cartesian_path")
    assert wait_for(plan_client.service_is_ready, 30.0, client.spin)
    assert wait_for(action.server_is_ready, 30.0, client.spin)
    assert wait_for(lambda: len(received) > 10, 30.0, client.spin), controller.log()
    yield process, client, plan_client, action, received
    process.stop()
    controller.stop()


def settled(client, received, count=10):
    """The arm's state once the controller's last ``count`` joint_states are all the same
    (bounded wait)."""
    start = len(received)
    assert wait_for(lambda: len(received) >= start + count and all(
        np.array_equal(r, received[-1]) for r in received[-count:]), 30.0, client.spin), \
        "the arm never came to rest"
    return received[-1].copy()


def arrives(client, received, q, tolerance=1e-4):
    """True once the controller's joint_states are within tolerance [rad] of q (bounded)."""
    return wait_for(lambda: np.max(np.abs(received[-1] - q)) <= tolerance, 30.0, client.spin)


def test_execute_moves_the_arm_to_the_last_point(cell):
    _, client, plan_client, _, received = cell
    start = received[-1].copy()
    target = SIA.fk(start)
    targets = line_path(target, (0.0, 1.0, 0.0), length=0.05, points=20)
    answer = plan(client, plan_client, targets, execute=True)
    status = answer.status
    assert status.executed and status.execution_error_code == 0, status.execution_message
    assert status.seed_source == "joint_states"
    last = np.array(answer.trajectory.points[-1].positions)
    assert arrives(client, received, last), received[-1] - last
    assert np.array_equal(np.array(answer.trajectory.points[0].positions), start) or \
        np.max(np.abs(np.array(answer.trajectory.points[0].positions) - start)) < 1e-12


def test_cancelling_the_goal_stops_the_arm_short_of_the_last_point(cell):
    _, client, _, action, received = cell
    start = received[-1].copy()
    targets = line_path(SIA.fk(start), (0.0, -1.0, 0.0), length=0.2, points=40)
    stamps = np.linspace(0.0, 8.0, len(targets))      # slow: 8 s, by the pose stamps
    path = path_message(targets, "base_link", stamps=list(stamps))
    feedback = []
    goal = action.send_goal_async(PlanCartesianPath.Goal(path=path, execute=True),
                                  feedback_callback=lambda f: feedback.append(f.feedback))
    assert wait_for(goal.done, 30.0, client.spin) and goal.result().accepted
    handle = goal.result()
    # the arm is on its way (the controller's own feedback says it moved), then the cancel
    assert wait_for(lambda: any(f.stage == "executing" and np.max(np.abs(
        np.array(f.actual.positions) - start)) > 1e-3 for f in feedback), 60.0, client.spin)
    cancel = handle.cancel_goal_async()
    assert wait_for(cancel.done, 10.0, client.spin)
    result = handle.get_result_async()
    assert wait_for(result.done, 30.0, client.spin)
    assert result.result().status == GoalStatus.STATUS_CANCELED
    first = settled(client, received)
    count = len(received)
    assert wait_for(lambda: len(received) >= count + 25, 30.0, client.spin)
    assert np.max(np.abs(np.array(received[count:]) - first)) < 1e-9   # stopped, and stays
    last = np.array(result.result().result.trajectory.points[-1].positions)
    assert np.max(np.abs(received[-1] - last)) > 1e-3               # short of the end
    executing = [f for f in feedback if f.stage == "executing"]
    assert executing and len(executing[-1].actual.positions) == SIA.dof


def test_after_a_cancel_the_next_path_starts_where_the_arm_stopped(cell):
    """One long-lived node and controller, a mixed sequence: execute, cancel part-way, solve,
    then a Path back to the first pose: it starts at the stopped state (point 0), approaches
    the first pose and ends there."""
    _, client, plan_client, action, received = cell
    home = received[-1].copy()
    out = line_path(SIA.fk(home), (0.0, 0.0, -1.0), length=0.15, points=30)
    stamps = list(np.linspace(0.0, 6.0, len(out)))
    goal = action.send_goal_async(PlanCartesianPath.Goal(
        path=path_message(out, "base_link", stamps=stamps), execute=True),
        feedback_callback=lambda f: None)
    assert wait_for(goal.done, 30.0, client.spin) and goal.result().accepted
    assert wait_for(lambda: np.max(np.abs(received[-1] - home)) > 1e-3, 60.0, client.spin)
    handle = goal.result()
    cancel = handle.cancel_goal_async()
    assert wait_for(cancel.done, 10.0, client.spin)
    result = handle.get_result_async()
    assert wait_for(result.done, 30.0, client.spin)
    stopped = settled(client, received)
    assert np.max(np.abs(stopped - home)) > 1e-3                    # it had moved
    response = solve(client, SIA.fk(stopped))                       # a solve between
    assert response.success and response.seed_source == "joint_states", response.message
    back = line_path(SIA.fk(home), (0.0, 1.0, 0.0), length=0.02, points=5)
    answer = plan(client, plan_client, back, execute=True)
    status = answer.status
    assert status.executed and status.execution_error_code == 0, status.execution_message
    q, t, _, _ = trajectory_arrays(answer.trajectory)
    assert np.max(np.abs(q[0] - stopped)) < 1e-6 and t[0] == 0.0     # from where it stopped
    check_path_part(answer.trajectory, back)
    assert arrives(client, received, q[-1]), received[-1] - q[-1]


def test_with_a_controller_but_no_joint_states_nothing_is_sent(cell, ros_node, tmp_path):
    """A node that reaches the cell's controller but hears no joint_states (its own namespace
    has none): the Path is planned and published from mid-range, not sent (the arm's state is
    unknown: NOT_SENT_START, named), and the arm does not move."""
    _, cell_client, _, _, received = cell
    process = NodeProcess(["-r", "__ns:=/blind", "-p", "rng_seed:=5", "-p",
                           "controller_action:=/cell/joint_trajectory_controller/"
                           "follow_joint_trajectory"],
                          env=ros_environment(), log_path=str(tmp_path / "node.log"))
    try:
        client = IkClient(ros_node, "/blind/pso_ik")
        assert client.ready(), f"node did not come up:\n{process.log()}"
        plan_client = ros_node.create_client(PlanPath, "/blind/pso_ik/plan_path")
        assert wait_for(plan_client.service_is_ready, 30.0, client.spin)
        before = len(received)
        assert wait_for(lambda: len(received) > before, 10.0, client.spin)
        still = received[-1].copy()
        targets = line_path(SIA.fk(SIA.home), (0.0, 1.0, 0.0), length=0.02, points=5)
        answer = plan(client, plan_client, targets, execute=True)
        status = answer.status
        assert status.published and status.seed_source == "mid-range", status.message
        assert not status.executed and status.execution_error_code == NOT_SENT_START
        assert status.execution_message.startswith("not executed: no joint_states within "
                                                    "joint_state_timeout"), \
            status.execution_message
        count = len(received)
        assert wait_for(lambda: len(received) > count + 10, 10.0, client.spin)
        assert max(np.max(np.abs(r - still)) for r in received[before:]) == 0.0   # not moved
        assert "path not executed: no joint_states within joint_state_timeout" in process.log()
        ros_node.destroy_client(plan_client)
    finally:
        process.stop()


def test_without_a_controller_execute_is_refused_by_name_and_solving_goes_on(loop):
    _, client, plan_client, _, states = loop
    publish_state(client, states, SIA.home)
    targets = line_path(SIA.fk(SIA.home), (0.0, 1.0, 0.0), length=0.02, points=5)
    answer = plan(client, plan_client, targets, execute=True)
    status = answer.status
    assert status.published and not status.executed
    assert "joint_trajectory_controller/follow_joint_trajectory" in status.execution_message
    response = solve(client, SIA.fk(SIA.home))
    assert response.success, response.message


# ------------------------------------------------------------------ names


def test_a_namespaced_urdf_robot_reads_its_robot_description_topic(ros_node, tmp_path):
    from rclpy.qos import DurabilityPolicy
    from std_msgs.msg import String

    from pso_ik_ros.core import urdf_from_robot

    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    publisher = ros_node.create_publisher(String, "/right/robot_description", qos)
    publisher.publish(String(data=urdf_from_robot(SIA)))
    process = NodeProcess(["-r", "__ns:=/right", "-p", "base_link:=base_link",
                           "-p", f"tip_link:={SIA.tool_frame}", "-p", "rng_seed:=3",
                           "-p", "robot.max_acceleration:="
                           + str([float(x) for x in SIA.max_acceleration])],
                          env=ros_environment(), log_path=str(tmp_path / "node.log"))
    try:
        client = IkClient(ros_node, "/right/pso_ik")
        assert client.ready(), process.log()
        target = SIA.fk(SIA.home)
        response = solve(client, target)
        assert response.success, response.message
        fk_checked(response, target)
        assert "topic /right/robot_description" in process.log()
        names, frame = client.get_parameters("robot.joint_names", "robot.base_frame")
        assert list(names) == list(SIA.joint_names) and frame == "base_link"
    finally:
        process.stop()
        ros_node.destroy_publisher(publisher)


def test_the_planning_helper_honours_remaps_and_the_log_level(ros_node, tmp_path):
    process = NodeProcess(["-r", "__node:=pso_ik_remap", "-r",
                           "/pso_ik_remap/plan_path:=/renamed/plan_path",
                           "--log-level", "pso_ik_remap:=debug", "-p", "rng_seed:=3"],
                          env=ros_environment(), log_path=str(tmp_path / "node.log"))
    try:
        client = IkClient(ros_node, "/pso_ik_remap")
        assert client.ready(), process.log()
        renamed = ros_node.create_client(PlanPath, "/renamed/plan_path")
        assert wait_for(renamed.service_is_ready, 30.0, client.spin), process.log()
        targets = line_path(SIA.fk(SIA.home), (0.0, 1.0, 0.0), length=0.02, points=5)
        answer = plan(client, renamed, targets, seed=list(SIA.home))
        assert answer.status.published, answer.status.message
        # the helper's debug line, shown only at the level set for the node's logger
        assert wait_for(lambda: "[pso_ik_remap.planning]: plan_path" in process.log(), 5.0), \
            process.log()
    finally:
        process.stop()


def test_robot_parameters_are_readable_when_the_robot_comes_from_robot_config(loop):
    _, client, _, _, _ = loop
    names, frame, lower = client.get_parameters("robot.joint_names", "robot.base_frame",
                                                "robot.lower")
    assert list(names) == list(SIA.joint_names) and frame == SIA.base_frame
    assert np.allclose(lower, SIA.lower)
    result = client.set_parameters(robot__base_frame="world")
    assert not result[0].successful and "read-only" in result[0].reason
