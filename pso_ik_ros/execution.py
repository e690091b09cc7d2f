"""Trajectory execution: a JointTrajectory sent to a controller's FollowJointTrajectory action
(ros2_control's joint_trajectory_controller, or pso_ik_ros/mock_controller.py in tests), and one
:class:`ExecutionResult` back.

The node side of execution. :meth:`TrajectoryExecution.execute` blocks its caller, so the node
that owns the action client must be spun by an executor in another thread (a
MultiThreadedExecutor, the client in a ReentrantCallbackGroup when ``execute`` is called from a
callback). It waits on the action's futures with threading events, never by spinning.

The action name is relative (default ``joint_trajectory_controller/follow_joint_trajectory``):
it resolves in the node's namespace, so a node in ``/right`` talks to
``/right/joint_trajectory_controller/follow_joint_trajectory``. Another controller is named by
the name given here (the pso_ik node's ``controller_action`` parameter), relative or absolute
(``/arm_controller/follow_joint_trajectory``). A remap rule (``--ros-args -r
joint_trajectory_controller/follow_joint_trajectory:=...``) does not work for it: Jazzy's
rcl_action does not apply remap rules to action names (ros2/ros2#1312; ros2/rcl#1170 added that
after Jazzy), as tried here: the goal still went to the default name.
"""
from __future__ import annotations

import threading
import time
import uuid
from dataclasses import dataclass
from typing import Callable

from action_msgs.msg import GoalStatus
from control_msgs.action import FollowJointTrajectory
from rclpy.action import ActionClient
from rclpy.action.client import ClientGoalHandle
from trajectory_msgs.msg import JointTrajectory
from unique_identifier_msgs.msg import UUID

DEFAULT_ACTION = "joint_trajectory_controller/follow_joint_trajectory"

# Our error codes, beside FollowJointTrajectory.Result's (SUCCESSFUL 0, INVALID_GOAL -1, ...):
NO_SERVER = -1000          # no action server answered within server_timeout
GOAL_REJECTED = -1001      # the controller rejected the goal (a real controller's invalid goal)
NO_ANSWER = -1002          # the controller did not answer the goal, the cancel or the result
NOT_SENT = -1003           # the goal could not be sent (an rclpy error, the context shut down)
CANCELED_BEFORE_START = -1004   # cancelled() was true before the goal was sent
NOT_SENT_START = -1005     # not sent by the node: the arm's state is unknown, or not where the
                           # trajectory starts (path_pipeline.PathPipeline.execute)

_STATUS_NAMES = {GoalStatus.STATUS_SUCCEEDED: "succeeded", GoalStatus.STATUS_ABORTED: "aborted",
                 GoalStatus.STATUS_CANCELED: "canceled", GoalStatus.STATUS_UNKNOWN: "unknown"}
_POLL = 0.02               # [s] how often cancelled() is asked while waiting


class ThreadedActionClient(ActionClient):
    """An rclpy ActionClient whose requests may be sent from a thread other than the
    executor's: hold ``lock`` around send_goal_async, get_result_async and cancel_goal_async.

    rclpy's client registers a request's future only after sending it; an executor thread that
    takes the answer in between drops it ("Ignoring unexpected goal response"), and the goal
    then runs with its client waiting forever (seen here under load). Its execute() waits for
    a send in progress before it looks the answer up."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.lock = threading.Lock()

    async def execute(self, taken_data):
        with self.lock:       # an answer in taken_data belongs to a request sent before this
            pass
        await super().execute(taken_data)


@dataclass(frozen=True)
class ExecutionResult:
    """What became of one trajectory sent to the controller."""

    executed: bool       # the controller ran it to its end (succeeded, error_code SUCCESSFUL)
    error_code: int      # FollowJointTrajectory.Result.error_code, or one of ours (NO_SERVER, ...)
    message: str         # for people: what happened, with the controller's error_string
    status: str          # succeeded, aborted, canceled, rejected, no_server, no_answer, not_sent


class TrajectoryExecution:
    """A FollowJointTrajectory client of ``node`` (spun elsewhere): ``execute(trajectory)``."""

    def __init__(self, node, action_name: str = DEFAULT_ACTION, *, callback_group=None,
                 answer_timeout: float = 5.0, result_grace: float = 10.0):
        """``answer_timeout`` [s]: how long the controller may take to answer a goal or a cancel;
        ``result_grace`` [s]: how long past the trajectory's end its result may take."""
        self.node = node
        self.answer_timeout = answer_timeout
        self.result_grace = result_grace
        self._client = ThreadedActionClient(node, FollowJointTrajectory, action_name,
                                            callback_group=callback_group)
        # as rcl_action resolves it in Jazzy: the namespace expanded, no remap rules
        self.action_name = node.resolve_topic_name(action_name, only_expand=True)

    def destroy(self) -> None:
        """Destroy the action client; only once no executor spins the node any more (rclpy
        raises InvalidHandle in the spinning thread otherwise)."""
        self._client.destroy()

    def server_ready(self) -> bool:
        return self._client.server_is_ready()

    def execute(self, trajectory: JointTrajectory, *,
                feedback: Callable[[FollowJointTrajectory.Feedback], None] | None = None,
                cancelled: Callable[[], bool] = lambda: False,
                server_timeout: float = 2.0,
                before_send: Callable[[], ExecutionResult | None] | None = None
                ) -> ExecutionResult:
        """Send ``trajectory`` and block until the controller's result (never raises on what the
        controller does). ``feedback(msg)`` gets each FollowJointTrajectory.Feedback (from the
        executor's thread); ``cancelled()`` is asked every 20 ms, and once true the goal is
        canceled and the controller's answer awaited (``answer_timeout``). ``before_send()``,
        asked once the server is there: a result that stops the goal from being sent (e.g. the
        arm is not where the trajectory starts), or None to send it."""
        try:
            return self._execute(trajectory, feedback, cancelled, server_timeout, before_send)
        except Exception as exc:  # noqa: BLE001 - rclpy errors become a result, never raise
            return ExecutionResult(False, NOT_SENT, f"trajectory not executed: "
                                   f"{type(exc).__name__}: {exc}", "not_sent")

    def _execute(self, trajectory, feedback, cancelled, server_timeout,
                 before_send) -> ExecutionResult:
        deadline = time.monotonic() + server_timeout
        while not self._client.server_is_ready():
            if cancelled():
                return ExecutionResult(False, CANCELED_BEFORE_START,
                                       "canceled before the goal was sent", "canceled")
            if time.monotonic() >= deadline or not self.node.context.ok():
                return ExecutionResult(
                    False, NO_SERVER,
                    f"no FollowJointTrajectory action server on '{self.action_name}' (is a "
                    "controller running? see controller_action)", "no_server")
            time.sleep(_POLL)
        refused = None if before_send is None else before_send()
        if refused is not None:
            return refused

        goal_id = UUID(uuid=list(uuid.uuid4().bytes))
        on_feedback = None if feedback is None else self._feedback_relay(feedback)
        with self._client.lock:
            sent = self._client.send_goal_async(
                FollowJointTrajectory.Goal(trajectory=trajectory), feedback_callback=on_feedback,
                goal_uuid=goal_id)
        answered, was_cancelled = _wait(sent, self.answer_timeout, cancelled)
        if not answered:
            # the answer may be lost while the goal runs: stop it by its id
            self._cancel(ClientGoalHandle(self._client, goal_id,
                                          FollowJointTrajectory.Impl.SendGoalService.Response(
                                              accepted=True)))
            return ExecutionResult(False, NO_ANSWER, f"the controller on '{self.action_name}' "
                                   f"did not answer the goal within {self.answer_timeout:g} s "
                                   "(a cancel was sent)", "no_answer")
        handle = sent.result()
        if handle is None or not handle.accepted:
            return ExecutionResult(False, GOAL_REJECTED, "controller rejected the goal "
                                   f"('{self.action_name}'; its log says why)", "rejected")

        with self._client.lock:
            result = handle.get_result_async()
        end = _duration(trajectory, self.node.get_clock().now().nanoseconds) + self.result_grace
        done, was_cancelled = _wait(result, end, cancelled)
        if not done and was_cancelled:
            answer = self._cancel(handle)
            done, _ = _wait(result, self.answer_timeout, lambda: False)
            if not done:
                return ExecutionResult(False, NO_ANSWER, "cancel requested"
                                       f"{'' if answer else ' (not acknowledged)'}, but the "
                                       f"controller sent no result within "
                                       f"{self.answer_timeout:g} s", "no_answer")
        elif not done:
            self._cancel(handle)
            return ExecutionResult(False, NO_ANSWER, f"no result from the controller within "
                                   f"{end:g} s (the trajectory's duration + {self.result_grace:g}"
                                   " s); a cancel was sent", "no_answer")
        return _outcome(result.result())

    def _cancel(self, handle) -> bool:
        """Cancel ``handle``'s goal; True when the controller acknowledged it in time."""
        try:
            with self._client.lock:
                future = handle.cancel_goal_async()
        except Exception:  # noqa: BLE001
            return False
        done, _ = _wait(future, self.answer_timeout, lambda: False)
        return done and future.result() is not None and bool(future.result().goals_canceling)

    def _feedback_relay(self, feedback):
        logger = self.node.get_logger()

        def relay(message):
            try:
                feedback(message.feedback)
            except Exception as exc:  # noqa: BLE001 - the caller's bug must not stop execution
                logger.error(f"execution feedback callback failed: {type(exc).__name__}: {exc}",
                             throttle_duration_sec=5.0)
        return relay


def _wait(future, timeout: float, cancelled) -> tuple[bool, bool]:
    """Wait for ``future`` up to ``timeout`` [s] or until ``cancelled()``: (done, cancelled)."""
    event = threading.Event()
    future.add_done_callback(lambda _: event.set())
    deadline = time.monotonic() + timeout
    while not future.done():
        if cancelled():
            return future.done(), True
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return False, False
        event.wait(min(_POLL, remaining))
    return True, False


def _duration(trajectory: JointTrajectory, now_ns: int) -> float:
    """Seconds from now (``now_ns``, node clock) to the trajectory's end (it starts at
    header.stamp, or on receipt when that is zero)."""
    if not trajectory.points:
        return 0.0
    last = trajectory.points[-1].time_from_start
    stamp = trajectory.header.stamp.sec * 1_000_000_000 + trajectory.header.stamp.nanosec
    delay = (stamp - now_ns) * 1e-9 if stamp else 0.0
    return max(0.0, delay + last.sec + last.nanosec * 1e-9)


def _outcome(response) -> ExecutionResult:
    if response is None:
        return ExecutionResult(False, NO_ANSWER, "the controller sent no result", "no_answer")
    status = _STATUS_NAMES.get(response.status, f"status {response.status}")
    code, text = response.result.error_code, response.result.error_string
    executed = response.status == GoalStatus.STATUS_SUCCEEDED and code == 0
    if executed:
        message = "trajectory executed"
    elif response.status == GoalStatus.STATUS_CANCELED:
        message = "execution canceled: the controller holds the arm where it stopped"
    else:
        message = f"the controller {status} the goal (error_code {code})"
    return ExecutionResult(executed, code, f"{message}: {text}" if text else message, status)
