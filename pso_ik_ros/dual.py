"""Several tips at once, for a robot with several tips (a :class:`.core.tree.RobotTree`, e.g. the
SDA20D's two arms on one torso): the ``~/solve_multi_ik`` service
(pso_ik_interfaces/srv/SolveMultiIK), the ``~/plan_dual_path`` service
(pso_ik_interfaces/srv/PlanDualPath) and the ``~/plan_dual_cartesian_path`` action
(pso_ik_interfaces/action/PlanDualPath: feedback as points are planned, cancel within a point).

They run on a helper node of the same process, ``<node>_dual`` (:mod:`.helper_node`, as
:mod:`.planning`'s), so ``~/solve_ik`` keeps answering while a dual path is planned. Each
thread has its own solver (:class:`.core.multi.MultiIkSolver`). The seed is the request's, else
the whole robot's current state from ``joint_states`` (every joint of the tree), else the end of
the last dual trajectory, else mid-range.
"""
from __future__ import annotations

import math
import threading
import time
from typing import NamedTuple

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup

from pso_ik_interfaces.action import PlanDualPath as PlanDualPathAction
from pso_ik_interfaces.msg import DualPathStatus
from pso_ik_interfaces.srv import PlanDualPath, SolveMultiIK

from .conversions import (joint_state, joint_trajectory, matrix_to_pose, pose_to_matrix,
                          pose_tolerance_from_msg, poses_to_matrices)
from .core.dual_path import FROM_START, DualPathParams, plan_dual_path
from .core.multi import MODES as MULTI_MODES
from .core.multi import MultiGoals, MultiIkSolver, RelativeGoal, TipGoal
from .core.robot import checked_seed
from .core.timing import time_parameterize
from .helper_node import HelperNode, end_goal
from .robot_state import RobotState

FEEDBACK_PERIOD = 0.05          # [s] between feedback messages of a goal


class MultiRequest(NamedTuple):
    """A SolveMultiIK request checked: the goals, the seed and where it came from."""

    goals: MultiGoals
    tip_links: tuple[str, ...]
    seed: np.ndarray
    source: str
    mode: str
    timeout: float


def _tips(tree, names, what: str = "tip_links") -> tuple[str, ...]:
    names = tuple(names)
    for name in names:
        if name not in tree.tip_names:
            raise ValueError(f"{what}: unknown tip {name!r} (the robot's tips: "
                             f"{', '.join(tree.tip_names)})")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"{what}: tip {twice[0]!r} is listed twice")
    return names


def _per_tip(values, count: int, what: str) -> list:
    values = list(values)
    if values and len(values) != count:
        raise ValueError(f"{what} has {len(values)} entries for {count} tip_links (one per tip, "
                         f"or none)")
    return values


def multi_request(request, tree, config, start) -> MultiRequest:
    """A SolveMultiIK request as goals; ``start(request)`` resolves its seed (a
    :class:`.robot_state.Start`). ValueError naming the field that is wrong."""
    norm = config["quaternion_norm_tolerance"]
    names = _tips(tree, request.tip_links)
    if len(request.targets) != len(names):
        raise ValueError(f"targets has {len(request.targets)} poses for {len(names)} tip_links "
                         f"(one per tip)")
    weights = _per_tip(request.weights, len(names), "weights")
    for i, w in enumerate(weights):
        if not (math.isfinite(w) and w > 0):
            raise ValueError(f"weights[{i}] = {w} must be a finite number > 0")
    tolerances = _per_tip(request.tolerances, len(names), "tolerances")
    goals = []
    for i, name in enumerate(names):
        goals.append(TipGoal(
            name, pose_to_matrix(request.targets[i], norm, what=f"targets[{i}]"),
            weight=float(weights[i]) if weights else 1.0,
            tolerance=(pose_tolerance_from_msg(tolerances[i], what=f"tolerances[{i}]")
                       if tolerances else None)))
    relative = None
    if request.relative_tip_a or request.relative_tip_b:
        pair = _tips(tree, (request.relative_tip_a, request.relative_tip_b),
                     "relative_tip_a/relative_tip_b")
        weight = request.relative_weight or 1.0
        if not (math.isfinite(weight) and weight > 0):
            raise ValueError(f"relative_weight = {request.relative_weight} must be > 0 (or 0: 1)")
        relative = RelativeGoal(*pair, pose_to_matrix(request.relative_pose, norm,
                                                      what="relative_pose"), weight=weight)
    if not goals and relative is None:
        raise ValueError("no goal: give tip_links with targets, or a relative goal")
    mode = request.mode or "speed"
    if mode not in MULTI_MODES:
        raise ValueError(f"mode {mode!r} is not one of {', '.join(MULTI_MODES)}")
    timeout = request.timeout or config["multi_timeout"]
    if not (math.isfinite(timeout) and timeout > 0):
        raise ValueError(f"timeout = {request.timeout} must be > 0 s (or 0: multi_timeout)")
    begun = start(request)
    return MultiRequest(MultiGoals(tuple(goals), relative), names, begun.q, begun.source, mode,
                        float(timeout))


class DualServer:
    """The multi-tip service, dual path service and action of one :class:`.node.PsoIkNode`
    whose robot is a tree (``tree``). ``name``/``namespace``/``context``: the main node's;
    ``serving()`` the snapshot in force (its config and world); ``collision`` the tree's
    collision model (None: none); ``stopping`` set at shutdown; ``rng`` seeds the solvers."""

    def __init__(self, *, name: str, namespace: str, context, log, tree, collision, serving,
                 now, stopping: threading.Event, in_flight, rng, wait_for_kernels=None):
        self.tree, self.collision = tree, collision
        self._serving, self._now, self._stopping = serving, now, stopping
        self._in_flight, self._rng = in_flight, rng
        self._wait_for_kernels = wait_for_kernels or (lambda stage, what: "")
        self._rng_lock = threading.Lock()
        self._local = threading.local()
        self.log = log.get_child("dual")
        self._helper = HelperNode(name=name, namespace=namespace, context=context,
                                  suffix="dual", log=self.log, stopping=stopping)
        self.node = self._helper.node
        group = ReentrantCallbackGroup()
        self.state = RobotState(self.node, tree.joint_names, tree.mid, callback_group=group)
        self.node.create_service(SolveMultiIK, f"{name}/solve_multi_ik", self._on_solve,
                                 callback_group=group)
        self.node.create_service(PlanDualPath, f"{name}/plan_dual_path", self._on_plan,
                                 callback_group=group)
        self._action = ActionServer(
            self.node, PlanDualPathAction, f"{name}/plan_dual_cartesian_path",
            execute_callback=self._execute, goal_callback=lambda goal: GoalResponse.ACCEPT,
            cancel_callback=lambda goal: CancelResponse.ACCEPT, callback_group=group)
        self._helper.actions.append(self._action)
        self._helper.start()
        self.log.info(f"{tree.name}: {len(tree.tips)} tips ({', '.join(tree.tip_names)}), "
                      f"{tree.dof} joints: {name}/solve_multi_ik, {name}/plan_dual_path, "
                      f"{name}/plan_dual_cartesian_path")

    def stop(self, timeout: float = 1.5) -> bool:
        """End the dual thread (a path in progress stops at its next point)."""
        return self._helper.stop(timeout)

    # ------------------------------------------------------------------ solvers and seeds

    def _solver(self) -> MultiIkSolver:
        """This thread's solver for the snapshot in force (rebuilt when it changes)."""
        serving = self._serving()
        kept = getattr(self._local, "solver", None)
        if kept is not None and self._local.serving is serving:
            return kept
        config = serving.config
        with self._rng_lock:
            rng = self._rng.integers(2 ** 63)
        world = self.collision
        if world is not None and serving.world is not None and serving.world.obstacles:
            world = world.with_obstacles(serving.world.obstacles)
        solver = MultiIkSolver(
            self.tree, rng, position_tolerance=config["position_tolerance"],
            orientation_tolerance=config["orientation_tolerance"],
            timeout=config["multi_timeout"],
            collision=world if config["avoid_collisions"] else None,
            collision_margin=config["collision_margin"])
        self._local.solver, self._local.serving = solver, serving
        return solver

    def _start(self, request):
        config = self._serving().config
        return self.state.start(request.seed, request.seed_state, config["joint_state_timeout"],
                                lambda q: checked_seed(q, self.tree))


    def widen(self, points: np.ndarray, velocities: np.ndarray, accelerations: np.ndarray):
        """A trajectory of the first tip's joints (M, n_0) over every joint of the tree: the
        other joints held where they are now (velocity and acceleration 0), so that a
        controller of all the robot's joints takes it. (names, points, velocities,
        accelerations), each (M, N)."""
        tree = self.tree
        now = self.state.current(self._serving().config["joint_state_timeout"]).q
        index = tree.index[0]
        out = []
        for values, rest in ((points, now), (velocities, np.zeros(tree.dof)),
                             (accelerations, np.zeros(tree.dof))):
            full = np.tile(rest, (len(points), 1))
            full[:, index] = values
            out.append(full)
        return (tree.joint_names, *out)

    # ------------------------------------------------------------------ ~/solve_multi_ik

    def _on_solve(self, request, response):
        try:
            return self._solve(request, response)
        except Exception as exc:  # noqa: BLE001 - answered, never raised into the executor
            self.log.error(f"solve_multi_ik failed: {exc!r}")
            return SolveMultiIK.Response(success=False, message=f"internal error: {exc!r}")

    def _solve(self, request, response):
        try:
            asked = multi_request(request, self.tree, self._serving().config, self._start)
        except ValueError as exc:
            response.success, response.message = False, f"refused: {exc}"
            self.log.warning(f"solve_multi_ik {response.message}")
            return response
        waited = self._wait_for_kernels("multi", "a solve_multi_ik")
        with self._in_flight:
            result = self._solver().solve(asked.goals, seed=asked.seed, timeout=asked.timeout,
                                          mode=asked.mode,
                                          avoid_collisions=not request.ignore_collisions)
        tree = self.tree
        response.success = bool(result.success)
        response.message = (("solved" if result.success else "not solved")
                            + f": {result.message}{waited}")
        response.solution = joint_state(tree.joint_names, result.q, self._now())
        poses = tree.fk(result.q)
        response.tip_links = list(asked.tip_links)
        order = [tree.tip_index(n) for n in asked.tip_links]
        response.position_errors = [float(result.position_errors[k]) for k in range(len(order))]
        response.orientation_errors = [float(result.orientation_errors[k])
                                       for k in range(len(order))]
        response.reached = [matrix_to_pose(poses[k]) for k in order]
        if result.relative_error is not None:
            response.relative_position_error = float(result.relative_error[0])
            response.relative_orientation_error = float(result.relative_error[1])
        response.clearance = float(result.clearance)
        response.solve_time = float(result.solve_time)
        response.seed_source = asked.source
        self.log.debug(f"solve_multi_ik ({asked.mode}): {response.message}; "
                       f"{1e3 * result.solve_time:.3f} ms")
        return response

    # ------------------------------------------------------------------ dual paths

    def _targets(self, request):
        """(targets (P, 2, 4, 4), relative (4, 4) or None, tip names): the request's points.
        ValueError naming the field that is wrong."""
        norm = self._serving().config["quaternion_norm_tolerance"]
        names = _tips(self.tree, request.tip_links)
        if len(names) != 2:
            raise ValueError(f"tip_links must name 2 tips, got {len(names)}")
        has_object = bool(request.object_path.poses) or bool(request.grasps)
        if has_object == bool(request.tip_paths):
            raise ValueError("give object_path with grasps, or tip_paths, not both nor neither")
        limit = self._serving().config["max_path_poses"]
        if has_object:
            if len(request.grasps) != 2:
                raise ValueError(f"grasps has {len(request.grasps)} poses, expected 2 (one per "
                                 f"tip_links entry)")
            if not request.object_path.poses:
                raise ValueError("object_path has no poses")
            if len(request.object_path.poses) > limit:
                raise ValueError(f"object_path has {len(request.object_path.poses)} poses, more "
                                 f"than the node's max_path_poses {limit}")
            objects = poses_to_matrices([p.pose for p in request.object_path.poses], norm,
                                        what="object_path.poses")
            grasps = np.array([pose_to_matrix(g, norm, what=f"grasps[{i}]")
                               for i, g in enumerate(request.grasps)])
            targets = np.einsum("pij,kjl->pkil", objects, grasps)
            relative = np.linalg.inv(grasps[0]) @ grasps[1]
            return targets, relative, names
        if len(request.tip_paths) != 2:
            raise ValueError(f"tip_paths has {len(request.tip_paths)} Paths, expected 2 (one per "
                             f"tip_links entry)")
        lengths = [len(p.poses) for p in request.tip_paths]
        if lengths[0] != lengths[1] or not lengths[0]:
            raise ValueError(f"tip_paths must have the same number of poses (> 0), got {lengths}")
        if lengths[0] > limit:
            raise ValueError(f"tip_paths have {lengths[0]} poses, more than the node's "
                             f"max_path_poses {limit}")
        each = [poses_to_matrices([p.pose for p in path.poses], norm, what=f"tip_paths[{i}]")
                for i, path in enumerate(request.tip_paths)]
        return np.stack(each, axis=1), None, names

    def _plan(self, request, stop, progress=None):
        """(trajectory or None, DualPathStatus) of one request."""
        points = len(request.object_path.poses) or (len(request.tip_paths[0].poses)
                                                    if request.tip_paths else 0)
        status = DualPathStatus(poses=points, first_failed_index=-1)
        config = self._serving().config
        try:
            targets, relative, names = self._targets(request)
            start = self._start(request)
        except ValueError as exc:
            status.message = f"refused: {exc}"
            self.log.warning(f"plan_dual_path {status.message}")
            return None, status
        status.seed_source = start.source
        waited = self._wait_for_kernels("multi", "a dual path")
        begun = time.perf_counter()
        with self._in_flight:
            # FROM_START: the first point's solution is the start's own, no rescues (a plan
            # from another family would not start where the robot is: with an object held,
            # the move there would let go of it)
            plan = plan_dual_path(self._solver(), names, targets, start.q, relative=relative,
                                  params=DualPathParams(max_joint_step=config["max_joint_step"],
                                                        **FROM_START),
                                  stop=stop, progress=progress)
        status.solve_time = time.perf_counter() - begun
        for field in ("solved", "fraction", "first_failed_index", "max_position_error",
                      "max_orientation_error", "max_relative_position_error",
                      "max_relative_orientation_error", "max_joint_step", "clearance"):
            setattr(status, field, type(getattr(status, field))(getattr(plan, field)))
        status.message = plan.message + waited
        if not plan.solved:
            return None, status
        tree = self.tree
        gap = np.abs(plan.q[0] - start.q)
        if gap.max() > config["start_tolerance"]:
            joint = int(np.argmax(gap))
            status.message = (f"not published: the first point's solution is {gap[joint]:.4g} "
                              f"rad from the {start.source} state in {tree.joint_names[joint]}, "
                              f"more than start_tolerance = {config['start_tolerance']:g} rad; "
                              f"no approach segment is planned for two tips (move the robot to "
                              f"the first point first); {status.message}")
            self.log.warning(f"plan_dual_path: {status.message}")
            return None, status
        q = np.concatenate([start.q[None], plan.q])
        timed = time_parameterize(q, tree.max_velocity * config["velocity_scaling"],
                                  tree.max_acceleration * config["acceleration_scaling"],
                                  start_time=0.0)
        status.duration = timed.duration
        trajectory = joint_trajectory(tree.joint_names, q, timed.times, tree.base_frame,
                                      timed.velocities, timed.accelerations)
        self.state.trajectory_ended_at(q[-1])
        return trajectory, status

    def _answer(self, request, stop, progress=None, what="plan_dual_path"):
        """:meth:`_plan`, an exception answered as an internal error (never raised into the
        executor)."""
        try:
            return self._plan(request, stop, progress)
        except Exception as exc:  # noqa: BLE001
            self.log.error(f"{what} failed: {exc!r}")
            return None, DualPathStatus(first_failed_index=-1, message=f"internal error: {exc!r}")

    def _on_plan(self, request, response):
        trajectory, status = self._answer(request, self._stopping.is_set)
        response.status = status
        if trajectory is not None:
            response.trajectory = trajectory
        return response

    def _execute(self, goal_handle):
        request = goal_handle.request
        last = [0.0]

        def progress(done, total):
            now = time.monotonic()
            if now - last[0] >= FEEDBACK_PERIOD or done == total:
                last[0] = now
                goal_handle.publish_feedback(PlanDualPathAction.Feedback(
                    poses_planned=int(done), poses=int(total),
                    fraction=float(done) / total if total else 0.0))

        def stop():
            return goal_handle.is_cancel_requested or self._stopping.is_set()

        trajectory, status = self._answer(request, stop, progress, "plan_dual_cartesian_path")
        return end_goal(goal_handle, PlanDualPathAction.Result(), status, trajectory,
                        status.message.startswith(("refused", "internal error")))
