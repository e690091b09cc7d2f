"""Paths planned with an answer: the ``~/plan_path`` service (pso_ik_interfaces/srv/PlanPath,
MoveIt's GetCartesianPath) and the ``~/plan_cartesian_path`` action
(pso_ik_interfaces/action/PlanCartesianPath: feedback as poses are planned, cancel honoured
within one pose).

Both run on a helper node of the same process, ``<node>_planning``, spun by a multi-threaded
executor in a thread of its own, so that the main node's single-threaded executor keeps
answering ``~/solve_ik`` while a long Path is planned (the kernels release the interpreter
lock). Both call the one planning pipeline, :class:`.path_pipeline.PathPipeline`, which this
server holds and the ``~/path`` topic shares, from the request's seed, else the robot's
current state. With ``execute`` they send the trajectory to the node's ``controller_action``
and answer when the controller has finished; the action's feedback then says "executing" and
carries the controller's. The FollowJointTrajectory client lives on this helper node too.

The helper node takes the process's command-line arguments (``-r`` remaps apply to its
services) with its own name; it logs through the main node's logger (``pso_ik.planning``), so
``--log-level pso_ik:=debug`` reaches it.
"""
from __future__ import annotations

import threading
import time

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup

from pso_ik_interfaces.action import PlanCartesianPath
from pso_ik_interfaces.msg import PathStatus
from pso_ik_interfaces.srv import PlanPath

from .conversions import pose_tolerance_from_msg
from .core import IkSolver
from .execution import TrajectoryExecution
from .helper_node import HelperNode, end_goal
from .path_pipeline import AfterAnswer, PathPipeline, PathStages
from .serving import make_solver

FEEDBACK_PERIOD = 0.05          # [s] between feedback messages of a goal (and at its end)
PLANNING_THREADS = 4            # concurrent service calls and goals, cancel requests included


class PlanningServer:
    """The planning service and action of one :class:`.node.PsoIkNode`, and the Path pipeline
    they share with its ``~/path`` topic (:attr:`pipeline`).

    ``name``, ``namespace``, ``context``: the main node's fully qualified name, namespace and
    context; ``log`` its logger; ``robot``, ``state`` (:class:`.robot_state.RobotState`),
    ``serving()`` (the snapshot in force), ``markers_pub`` (~/path_markers), ``now()`` (a
    builtin_interfaces/Time), ``wait_for_kernels(stage, what)`` go to the pipeline;
    ``stopping`` is set at shutdown, ``in_flight`` counts running work for it; ``rng`` draws
    the seeds of each call's solver and of approaches."""

    def __init__(self, *, name: str, namespace: str, context, log, robot, state, serving,
                 markers_pub, now, wait_for_kernels, stopping: threading.Event, in_flight, rng):
        self._stopping, self._in_flight = stopping, in_flight
        self._robot, self._serving, self._rng = robot, serving, rng
        self.log = log.get_child("planning")
        self._helper = HelperNode(name=name, namespace=namespace, context=context,
                                  suffix="planning", log=self.log, stopping=stopping,
                                  threads=PLANNING_THREADS)
        self.node = self._helper.node
        group = ReentrantCallbackGroup()
        # the controller's client, on this node: its answers arrive while a Path thread or a
        # planning call waits for them
        self.execution = TrajectoryExecution(
            self.node, serving().config["controller_action"], callback_group=group)
        self.pipeline = PathPipeline(robot, state, serving, log, markers_pub, now,
                                     wait_for_kernels, stopping, rng, self.execution)
        # a call's markers wait for its response: the executor sends the response the callback
        # returned by the service's send_response, wrapped to run that call's AfterAnswer next
        self._after_response = {}                  # id(response) -> AfterAnswer, while in flight
        service = self.node.create_service(PlanPath, f"{name}/plan_path", self._on_plan_path,
                                           callback_group=group)
        service.send_response = self._sending_then_after(service.send_response)
        self._action = ActionServer(self.node, PlanCartesianPath, f"{name}/plan_cartesian_path",
                                    execute_callback=self._execute, goal_callback=self._on_goal,
                                    cancel_callback=lambda goal: CancelResponse.ACCEPT,
                                    callback_group=group)
        self._helper.actions.append(self._action)
        self._rng_lock = threading.Lock()
        self._helper.start()

    def stop(self, timeout: float = 1.5) -> bool:
        """End the planning thread (a goal or call in progress stops at its next pose)."""
        return self._helper.stop(timeout)

    def _solver(self, serving, stages: PathStages) -> IkSolver:
        """A solver of its own for one call or goal (a solver belongs to one thread), its seed
        kept in ``stages`` (for the debug line: ``core.plan_path`` with a solver of that seed
        plans the same Path)."""
        with self._rng_lock:
            stages.rng = int(self._rng.integers(2 ** 63))
        return make_solver(self._robot, serving.config, stages.rng, serving.world)

    def _sending_then_after(self, send):
        """``send_response(response, header)`` that sends, then runs the AfterAnswer that
        :meth:`_on_plan_path` left for that response (also when sending raised: the markers of a
        planned Path are never lost)."""
        def send_response(response, header):
            later = self._after_response.pop(id(response), None)
            try:
                send(response, header)
                self.log.debug("plan_path: answered")
            finally:
                if later is not None:
                    later.run()
        return send_response

    def _plan(self, request, stop, later: AfterAnswer, progress=None, feedback=None):
        """(trajectory or None, status) of one request's Path, by the Path pipeline, executed by
        the controller when the request says so; the markers go to ``later``
        (:class:`.path_pipeline.AfterAnswer`), which runs before an execution starts."""
        stages = PathStages()
        pipeline = self.pipeline
        path = request.path
        status = pipeline.path_status(path)
        serving = self._serving()
        try:
            tolerance = pose_tolerance_from_msg(request.tolerance)   # before the seed, as SolveIK
            start = pipeline.start_of(request, serving.config)
        except ValueError as exc:
            status.message = f"refused: {exc}"
            self.log.error(f"path {status.message}")
            return None, status
        with self._in_flight:
            planned = pipeline.plan_message(path, status, serving.config,
                                            self._solver(serving, stages), start, True, stop,
                                            progress, tolerance, later=later, stages=stages)
            if planned is not None and request.execute:
                later.run()                         # the markers show the Path as it is executed
                if status.fraction < 1.0:
                    status.execution_message = ("not executed: the Path was not solved "
                                                "completely")
                else:
                    pipeline.execute(planned, status, stop, feedback)
        stages.answered = time.time()
        # logged after the answer: an rclpy log line costs a third of a millisecond
        later.add("path stages", lambda: self.log.debug(
            f"path stages [ms]: {stages.text()}" + (", then execute" if request.execute else "")))
        return (None if planned is None else planned.trajectory), status

    def _on_plan_path(self, request, response):
        later = AfterAnswer(self.log)               # run by send_response, once this is sent
        self._after_response[id(response)] = later
        try:
            trajectory, status = self._plan(request, self._stopping.is_set, later)
        except Exception as exc:  # noqa: BLE001 - answered, never raised into the executor
            self.log.error(f"plan_path failed: {exc!r}")
            status = PathStatus(poses=len(request.path.poses), first_failed_index=-1,
                                message=f"internal error: {exc!r}")
            trajectory = None
        response.status = status
        if trajectory is not None:
            response.trajectory = trajectory
        return response

    def _on_goal(self, goal):
        return GoalResponse.ACCEPT

    def _execute(self, goal_handle):
        request = goal_handle.request
        poses = len(request.path.poses)
        last = [0.0]

        def progress(done):
            now = time.monotonic()
            if now - last[0] >= FEEDBACK_PERIOD or done == poses:
                last[0] = now
                goal_handle.publish_feedback(PlanCartesianPath.Feedback(
                    poses_planned=int(done), poses=poses,
                    fraction=float(done) / poses if poses else 0.0, stage="planning"))

        def executing(controller):
            """The controller's FollowJointTrajectory feedback, passed on."""
            goal_handle.publish_feedback(PlanCartesianPath.Feedback(
                poses_planned=poses, poses=poses, fraction=1.0, stage="executing",
                joint_names=list(controller.joint_names), desired=controller.desired,
                actual=controller.actual, error=controller.error))

        def stop():
            return goal_handle.is_cancel_requested or self._stopping.is_set()

        result = PlanCartesianPath.Result()
        # the markers when the goal has ended (the result is sent when the client asks for it,
        # by the action server: no hook there), or before an execution starts
        later = AfterAnswer(self.log)
        try:
            trajectory, status = self._plan(request, stop, later, progress, executing)
        except Exception as exc:  # noqa: BLE001
            self.log.error(f"plan_cartesian_path failed: {exc!r}")
            status = PathStatus(poses=poses, first_failed_index=-1,
                                message=f"internal error: {exc!r}")
            trajectory = None
        failed = status.message.startswith(("refused", "internal error")) or (
            request.execute and not (status.executed and status.execution_error_code == 0))
        try:
            return end_goal(goal_handle, result, status, trajectory, failed)
        finally:
            later.run()

