"""The mock joint_trajectory_controller (pso_ik_ros/mock_controller.py) in its own process, over
real DDS, and the execution client (pso_ik_ros/execution.py) against it.

The controller runs in the namespace /mock_jtc; the test node lives there too, so that the
relative names (joint_states, joint_trajectory_controller/follow_joint_trajectory) of both meet.
The test node is spun by a MultiThreadedExecutor in a thread of its own, as the pso_ik node
spins the execution client; the tests wait on futures and events, never spin.
"""
import math
import threading

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Duration
from control_msgs.action import FollowJointTrajectory
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from pso_ik_ros.conversions import joint_trajectory
from pso_ik_ros.core import load_robot
from pso_ik_ros.execution import NO_SERVER, ThreadedActionClient, TrajectoryExecution
from pso_ik_ros.launching import ChildProcess, ros_environment, wait_for

NAMESPACE = "/mock_jtc"
ROBOT = load_robot("sia20d")
JOINTS = list(ROBOT.joint_names)
SHUFFLED = [JOINTS[i] for i in (3, 0, 6, 1, 5, 2, 4)]
Result = FollowJointTrajectory.Result


class JointStates:
    """joint_states as they arrive. The executor's threads may hand them over late and out of
    order, so "after" means by header.stamp (the controller's clock; both clocks are this
    machine's system time)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.messages = []

    def __call__(self, msg):
        with self.lock:
            self.messages.append(msg)

    def count(self):
        with self.lock:
            return len(self.messages)

    def stamped_after(self, t):
        """Messages stamped after t [ns], in stamp order."""
        with self.lock:
            later = [m for m in self.messages if _ns(m.header.stamp) > t]
        return sorted(later, key=lambda m: _ns(m.header.stamp))

    @staticmethod
    def positions(msg):
        """msg.position in JOINTS order."""
        index = [list(msg.name).index(j) for j in JOINTS]
        return np.asarray(msg.position)[index]

    def last(self):
        """The newest positions (by stamp)."""
        with self.lock:
            return self.positions(max(self.messages, key=lambda m: _ns(m.header.stamp)))

    def after(self, t, k, timeout=10.0):
        """The first k messages stamped after t [ns]."""
        assert wait_for(lambda: len(self.stamped_after(t)) >= k, timeout), "joint_states stopped"
        return self.stamped_after(t)[:k]


def _ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Side:
    """The test's side: a node in NAMESPACE spun in another thread, a FollowJointTrajectory
    client and the joint_states."""

    def __init__(self):
        self.node = Node("mock_controller_test", namespace=NAMESPACE)
        self.group = ReentrantCallbackGroup()
        self.states = JointStates()
        self.node.create_subscription(JointState, "joint_states", self.states, 100,
                                      callback_group=self.group)
        self.client = ThreadedActionClient(self.node, FollowJointTrajectory,
                                           "joint_trajectory_controller/follow_joint_trajectory",
                                           callback_group=self.group)
        self.topic = self.node.create_publisher(
            JointTrajectory, "joint_trajectory_controller/joint_trajectory", 10)
        # created once: rclpy cannot destroy an entity while another thread spins its node
        self.execution = TrajectoryExecution(self.node, callback_group=self.group)
        self.nowhere = TrajectoryExecution(self.node, "no_controller/follow_joint_trajectory",
                                           callback_group=self.group)
        self.executor = MultiThreadedExecutor(num_threads=4)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def now(self):
        """[ns] the test node's clock: joint_states stamped later were published later."""
        return self.node.get_clock().now().nanoseconds

    def current(self):
        """Positions (JOINTS order) published after now: settled, not a late message."""
        return self.states.positions(self.states.after(self.now(), 1)[0])

    def held_after(self, t, k=10):
        """Positions (JOINTS order) of the k messages stamped after t, and their velocities."""
        messages = self.states.after(t, k)
        return ([self.states.positions(m) for m in messages],
                [np.asarray(m.velocity) for m in messages])

    def send(self, trajectory, feedback=None, timeout=30.0):
        """Send a goal; (goal handle, result future)."""
        with self.client.lock:        # see ThreadedActionClient
            sent = self.client.send_goal_async(
                FollowJointTrajectory.Goal(trajectory=trajectory), feedback_callback=feedback)
        assert wait_for(sent.done, timeout), "no answer to the goal"
        handle = sent.result()
        assert handle.accepted, "the mock accepts every goal (and aborts invalid ones)"
        with self.client.lock:
            return handle, handle.get_result_async()

    def cancel(self, handle):
        with self.client.lock:
            return handle.cancel_goal_async()

    def run(self, trajectory, feedback=None, timeout=60.0):
        """Send a goal and wait for its result: (status, Result)."""
        _, result = self.send(trajectory, feedback)
        assert wait_for(result.done, timeout), "no result"
        return result.result().status, result.result().result

    def close(self):
        self.executor.shutdown(timeout_sec=5.0)
        self.thread.join(5.0)
        self.execution.destroy()
        self.nowhere.destroy()
        self.node.destroy_node()


@pytest.fixture(scope="module")
def side(ros_node, tmp_path_factory):
    """The mock controller in its own process (default parameters) and the test's side."""
    log = tmp_path_factory.mktemp("logs") / "mock_controller.log"
    process = ChildProcess("pso_ik_ros.mock_controller",
                           ["--ros-args", "-r", f"__ns:={NAMESPACE}"], env=ros_environment(),
                           log_path=str(log))
    side = Side()
    try:
        assert wait_for(side.client.server_is_ready, 30.0) and \
            wait_for(lambda: side.states.count() > 0, 30.0), \
            f"the mock controller did not come up:\n{process.log()}"
        yield side
    finally:
        side.close()
        assert process.stop() == 0, process.log()


def move(names, start, goal, duration, n=5, smooth=False):
    """A trajectory from ``start`` to ``goal`` (JOINTS order) over ``duration`` [s], its joints
    in the order ``names``; quintic (zero velocity and acceleration at the ends) if smooth."""
    order = [JOINTS.index(j) for j in names]
    s = np.linspace(0.0, 1.0, n)[1:]                          # the start is the current state
    if smooth:
        shape = 10 * s**3 - 15 * s**4 + 6 * s**5
        dshape = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
        ddshape = (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    else:
        shape, dshape, ddshape = s, None, None
    delta = (np.asarray(goal) - np.asarray(start))[order]
    q = np.asarray(start)[order] + shape[:, None] * delta
    return joint_trajectory(names, q, s * duration, "",
                            None if dshape is None else dshape[:, None] * delta,
                            None if ddshape is None else ddshape[:, None] * delta)


def test_joint_states_at_the_publish_rate_from_the_initial_positions(side):
    messages = side.states.after(side.now(), 50)
    assert all(list(m.name) == JOINTS for m in messages)
    for m in messages:
        np.testing.assert_allclose(side.states.positions(m), ROBOT.home, atol=1e-12)
        assert np.all(np.asarray(m.velocity) == 0.0)
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in messages])
    period = np.median(np.diff(stamps))                      # the node clock, not ours
    assert 0.008 < period < 0.0125, f"joint_states every {period:.4f} s, expected 0.01 s"


def test_shuffled_goal_executes_to_its_last_point(side):
    start = side.current()
    goal = start + np.array([0.2, -0.1, 0.15, -0.2, 0.1, 0.05, -0.3])
    trajectory = move(SHUFFLED, start, goal, 1.0, smooth=True)
    feedback = []
    sent = side.now()
    status, result = side.run(trajectory, feedback.append)
    assert (status, result.error_code) == (GoalStatus.STATUS_SUCCEEDED, Result.SUCCESSFUL), \
        result.error_string
    done = side.now()
    for q in side.held_after(done, 3)[0]:
        np.testing.assert_allclose(q, goal, atol=1e-4)
    # the arm went there smoothly, each joint monotonic (a quintic with zero end velocities)
    path = np.array([side.states.positions(m) for m in side.states.stamped_after(sent)])
    steps = np.diff(path, axis=0) * np.sign(goal - start)
    assert np.all(steps >= -1e-9), "a joint moved backwards"
    assert feedback, "no feedback while moving"
    last = feedback[-1].feedback
    assert list(last.joint_names) == JOINTS
    assert len(last.desired.positions) == len(last.actual.positions) == len(JOINTS)
    assert len(last.error.positions) == len(JOINTS)
    assert last.header.stamp.sec > 0


def test_positions_only_goal_is_linear(side):
    start = side.current()
    goal = start + 0.1
    trajectory = move(JOINTS, start, goal, 0.6, n=2)         # one segment, positions only
    sent = side.now()
    status, result = side.run(trajectory)
    assert status == GoalStatus.STATUS_SUCCEEDED, result.error_string
    path = np.array([side.states.positions(m) for m in side.states.stamped_after(sent)])
    moving = path[(path[:, 0] > start[0] + 1e-6) & (path[:, 0] < goal[0] - 1e-6)]
    assert len(moving) > 3
    # linear in every joint alike: the same fraction of the way for each
    fraction = (moving - start) / (goal - start)
    np.testing.assert_allclose(fraction, fraction[:, :1].repeat(len(JOINTS), 1), atol=1e-9)


def test_wrong_joint_name_is_invalid_joints(side):
    start = side.current()
    trajectory = move(SHUFFLED, start, start + 0.1, 0.5)
    trajectory.joint_names = ["joint_x" if j == "joint_e" else j for j in SHUFFLED]
    status, result = side.run(trajectory)
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == Result.INVALID_JOINTS
    assert "joint_x" in result.error_string and "joint_e" in result.error_string
    np.testing.assert_allclose(side.current(), start, atol=1e-12)


def test_trajectory_stamped_in_the_past_is_invalid_goal(side):
    start = side.current()
    trajectory = move(JOINTS, start, start + 0.1, 0.5)
    now = side.node.get_clock().now().nanoseconds - 10_000_000_000     # 10 s ago
    trajectory.header.stamp.sec, trajectory.header.stamp.nanosec = divmod(now, 1_000_000_000)
    status, result = side.run(trajectory)
    assert (status, result.error_code) == (GoalStatus.STATUS_ABORTED, Result.INVALID_GOAL)
    assert "past" in result.error_string
    np.testing.assert_allclose(side.current(), start, atol=1e-12)


@pytest.mark.parametrize("spoil, words", [
    (lambda t: t.points.clear(), "no points"),
    (lambda t: setattr(t.points[1], "time_from_start", Duration(sec=0, nanosec=100)),
     "increasing"),
    (lambda t: t.points[0].positions.__setitem__(2, math.nan), "finite"),
    (lambda t: setattr(t.points[0], "positions", [0.0] * 3), "3 values for 7 joints"),
])
def test_bad_trajectories_are_invalid_goal(side, spoil, words):
    start = side.current()
    trajectory = move(JOINTS, start, start + 0.1, 0.5)
    trajectory.points[0].positions = list(trajectory.points[0].positions)
    spoil(trajectory)
    status, result = side.run(trajectory)
    assert (status, result.error_code) == (GoalStatus.STATUS_ABORTED, Result.INVALID_GOAL)
    assert words in result.error_string
    np.testing.assert_allclose(side.current(), start, atol=1e-12)


def test_cancel_mid_motion_holds_where_it_is(side):
    start = side.current()
    goal = start + 0.5
    handle, result = side.send(move(JOINTS, start, goal, 5.0))
    assert wait_for(lambda: abs(side.states.last()[0] - start[0]) > 0.02, 10.0), "not moving"
    cancel = side.cancel(handle)
    assert wait_for(cancel.done, 10.0) and len(cancel.result().goals_canceling) == 1
    assert wait_for(result.done, 10.0)
    assert result.result().status == GoalStatus.STATUS_CANCELED
    held, velocities = side.held_after(side.now())
    for q in held:
        np.testing.assert_array_equal(q, held[0])
    assert np.all(held[0] < goal - 0.05), "it ran on to the end"
    assert np.all(np.array(velocities) == 0.0)


def test_new_goal_preempts_the_running_one(side):
    start = side.current()
    _, first = side.send(move(JOINTS, start, start + 0.5, 5.0))
    assert wait_for(lambda: abs(side.states.last()[0] - start[0]) > 0.01, 10.0), "not moving"
    status, result = side.run(move(JOINTS, start, start - 0.1, 1.0))
    assert status == GoalStatus.STATUS_SUCCEEDED, result.error_string
    assert wait_for(first.done, 10.0)
    assert first.result().status == GoalStatus.STATUS_ABORTED
    assert first.result().result.error_code == Result.INVALID_GOAL
    assert "new incoming action" in first.result().result.error_string
    np.testing.assert_allclose(side.held_after(side.now(), 1)[0][0], start - 0.1, atol=1e-4)


def test_topic_trajectory_replaces_the_motion(side):
    start = side.current()
    goal = start + 0.05
    trajectory = move(SHUFFLED, start, goal, 0.3, n=2)
    assert wait_for(lambda: side.topic.get_subscription_count() > 0, 10.0)
    side.topic.publish(trajectory)
    assert wait_for(lambda: np.allclose(side.states.last(), goal, atol=1e-4), 10.0), \
        f"joint_states {side.states.last()} never reached {goal}"


def test_execution_client_succeeds_with_feedback(side):
    execution = side.execution
    start = side.current()
    goal = start - 0.1
    feedback = []
    result = execution.execute(move(SHUFFLED, start, goal, 0.8, smooth=True),
                               feedback=feedback.append)
    assert result.executed and result.status == "succeeded" and result.error_code == 0, result
    assert feedback and isinstance(feedback[0], FollowJointTrajectory.Feedback)
    np.testing.assert_allclose(side.held_after(side.now(), 1)[0][0], goal, atol=1e-4)


def test_execution_client_reports_the_controllers_error(side):
    execution = side.execution
    start = side.current()
    trajectory = move(JOINTS, start, start, 0.5)
    trajectory.joint_names[0] = "joint_q"
    result = execution.execute(trajectory)
    assert not result.executed and result.status == "aborted"
    assert result.error_code == Result.INVALID_JOINTS
    assert "joint_q" in result.message


def test_execution_client_cancels(side):
    execution = side.execution
    start = side.current()
    goal = start + 0.5
    feedback = []
    result = execution.execute(move(JOINTS, start, goal, 5.0), feedback=feedback.append,
                               cancelled=lambda: len(feedback) >= 5)
    assert not result.executed and result.status == "canceled", result
    held, _ = side.held_after(side.now())
    for q in held:
        np.testing.assert_array_equal(q, held[0])
    assert np.all(held[0] < goal - 0.05)


def test_execution_client_without_a_server_says_so(side):
    execution = side.nowhere
    result = execution.execute(move(JOINTS, ROBOT.home, ROBOT.home, 0.5), server_timeout=0.3)
    assert (result.executed, result.error_code, result.status) == (False, NO_SERVER, "no_server")
    assert f"'{NAMESPACE}/no_controller/follow_joint_trajectory'" in result.message
    assert "is a controller running?" in result.message
