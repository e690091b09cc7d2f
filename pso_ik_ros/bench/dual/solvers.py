"""The dual bench's solvers behind one face (:class:`DualPeer`): ours on the whole tree
(``core.multi.MultiIkSolver``), placo on the whole tree, and the per-arm workaround (each arm
alone with the torso fixed at the seed, then merged) with our IkSolver and with TRAC-IK.

Each factory takes (tree, tree URDF text, seed, scratch folder, budget [s], collision) and
returns a :class:`DualPeer`, or raises :class:`~..peers.adapters.Unavailable` with the reason.
Peers are imported inside their factories, so this module imports without them.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ...core import IkSolver, PsoParams, pose_errors, urdf_from_robot
from ...core.multi import MultiGoals, MultiIkSolver, TipGoal
from ..common import ORIENTATION_TOLERANCE, POSITION_TOLERANCE
from ..peers.adapters import Unavailable, distribution_version, import_peer, trac_ik_with
from .urdf import arm_beyond_trunk, torso_transform, trunk_length

OURS, PLACO, ARM_OURS, ARM_TRAC_IK = "ours", "placo", "per-arm-ours", "per-arm-trac-ik"
SOLVERS = (OURS, PLACO, ARM_OURS, ARM_TRAC_IK)
BUDGET = 0.020               # [s] per dual solve, every solver (the per-arm ones split it)
PLACO_ITERATIONS = 100       # placo's QP steps per solve at most (besides the budget)
COLLISION_MARGIN = 0.01      # [m] ours keeps this clearance with a model: the node's default


@dataclass
class DualPeer:
    """One dual solver behind a common face.

    fk: tree joints (N,) [rad] -> every tip's pose (T, 4, 4) [m] by the solver's OWN model
    (checked against ours); solve(targets (T, 4, 4), seed (N,)) -> tree joints (N,) or None when
    it gives no answer.
    """

    name: str
    fk: Callable[[np.ndarray], np.ndarray]
    solve: Callable[[np.ndarray, np.ndarray], np.ndarray | None]
    version: str
    note: str = ""
    why: Callable[[], str] | None = None     # what ended its last solve, when it says


def multi_solver(tree, seed, budget: float | None, collision=None) -> MultiIkSolver:
    """``core.multi.MultiIkSolver`` on ``tree`` at the bench's tolerances, timeout ``budget``
    [s] (None: its own bound on starts), ``collision`` with COLLISION_MARGIN (the node's). The
    ONE place the bench builds it (the dual targets and the carried object)."""
    return MultiIkSolver(tree, rng=seed, position_tolerance=POSITION_TOLERANCE,
                         orientation_tolerance=ORIENTATION_TOLERANCE, timeout=budget,
                         collision=collision, collision_margin=COLLISION_MARGIN)


def ours(tree, urdf, seed, workdir, budget, collision=None) -> DualPeer:
    solver = multi_solver(tree, seed, budget, collision)
    last = [""]

    def solve(targets, q0):
        goals = MultiGoals(tips=tuple(TipGoal(name, target) for name, target
                                      in zip(tree.tip_names, targets)))
        result = solver.solve(goals, seed=q0)
        last[0] = result.reason + (", every solution found collides" if "collides" in
                                   result.message else "")
        return np.asarray(result.q, dtype=float)

    model = "no collision model" if collision is None else \
        f"the collision model, margin {1e3 * COLLISION_MARGIN:g} mm"
    return DualPeer(OURS, tree.fk, solve, "",
                    f"MultiIkSolver, speed mode, tolerances 1e-6 m / 1e-5 rad, timeout "
                    f"{1e3 * budget:g} ms, {model}; uses our FK", lambda: last[0])


def placo_peer(tree, urdf, seed, workdir, budget, collision=None,
               iterations: int = PLACO_ITERATIONS) -> DualPeer:
    """The placo KinematicsSolver on the tree's URDF (``urdf``, core's ``urdf_from_tree``):
    floating base masked, joint limits on, a
    soft frame task (weights 1, 1) per tip; from the seed, ``solve(True)`` (one QP step,
    applied) until every tip is within the tolerances by placo's own FK, ``iterations`` steps
    or ``budget`` [s]."""
    placo = import_peer("placo", "placo")
    path = os.path.join(workdir, "dual.urdf")
    Path(path).write_text(urdf)
    robot = placo.RobotWrapper(path, placo.Flags.ignore_collisions)
    solver = placo.KinematicsSolver(robot)
    solver.mask_fbase(True)
    solver.enable_joint_limits(True)
    tasks = []
    for name in tree.tip_names:
        task = solver.add_frame_task(name, np.eye(4))
        task.configure(name, "soft", 1.0, 1.0)
        tasks.append(task)
    joints = tree.joint_names

    def set_q(q):
        for name, value in zip(joints, q):
            robot.set_joint(name, float(value))
        robot.update_kinematics()

    def poses():
        return np.array([robot.get_T_world_frame(name) for name in tree.tip_names])

    def fk(q):
        set_q(q)
        return poses()

    def solve(targets, q0):
        start = time.perf_counter()
        set_q(q0)
        for task, target in zip(tasks, targets):
            task.T_world_frame = target
        for _ in range(iterations):
            position, angle = pose_errors(targets, poses())
            if np.all(position <= POSITION_TOLERANCE) and np.all(angle <= ORIENTATION_TOLERANCE):
                break
            if time.perf_counter() - start > budget:
                break
            solver.solve(True)
            robot.update_kinematics()
        return np.array([robot.get_joint(name) for name in joints])

    return DualPeer(PLACO, fk, solve, distribution_version("placo"),
                    f"KinematicsSolver, floating base masked, joint limits on, soft frame task "
                    f"per tip (position and orientation weight 1), solve(True) until both tips "
                    f"are within 1e-6 m / 1e-5 rad by its own FK, at most {iterations} steps "
                    f"or {1e3 * budget:g} ms")


def _check_trunk(tree) -> None:
    """The per-arm workaround fixes exactly one shared joint (the torso): each tip must share
    exactly its first joint with tip 0."""
    for k in range(1, len(tree.tips)):
        if trunk_length(tree, k) != 1:
            raise Unavailable(f"the per-arm workaround needs a one-joint trunk; tip "
                              f"{tree.tip_names[k]!r} shares {trunk_length(tree, k)} joints")


def per_arm(inner: str) -> Callable:
    """The per-arm workaround with ``inner`` = "ours" (IkSolver, default preset) or "trac-ik"
    (pytracik, Speed) on each arm's 7-DOF chain beyond the torso (:func:`.urdf.arm_beyond_trunk`):
    the torso stays at the seed, each arm is solved alone for its target brought into the
    torso frame at that angle, from the seed's arm joints, in budget / T each; the arm answers
    are merged into one tree configuration (None when any arm gives none)."""
    def make(tree, urdf, seed, workdir, budget, collision=None) -> DualPeer:
        _check_trunk(tree)
        share = budget / len(tree.tips)
        arms, solvers, fks = [], [], []
        for k, tip in enumerate(tree.tips):
            arm = arm_beyond_trunk(tip, f"{tree.name}_trunk")
            arms.append(arm)
            if inner == "ours":
                solver = IkSolver(arm, PsoParams.preset("default"), rng=seed + k,
                                  position_tolerance=POSITION_TOLERANCE,
                                  orientation_tolerance=ORIENTATION_TOLERANCE, timeout=share)
                solvers.append(lambda target, q0, s=solver: s.solve(target, seed=q0).q)
                fks.append(arm.fk)
            else:
                folder = os.path.join(workdir, f"arm{k}")
                os.makedirs(folder, exist_ok=True)
                peer = trac_ik_with(share, "Speed")(arm, urdf_from_robot(arm), seed + k, folder)
                solvers.append(peer.solve)
                fks.append(peer.fk)

        def fk(q):
            q = np.asarray(q, dtype=float)
            return np.array([torso_transform(tip, q[idx[0]]) @ f(q[idx[1:]])
                             for tip, idx, f in zip(tree.tips, tree.index, fks)])

        def solve(targets, q0):
            q = np.array(q0, dtype=float)
            for tip, idx, arm_solve, target in zip(tree.tips, tree.index, solvers, targets):
                local = np.linalg.solve(torso_transform(tip, q0[idx[0]]), target)
                answer = arm_solve(local, q0[idx[1:]])
                if answer is None:
                    return None
                q[idx[1:]] = answer
            return q

        if inner == "ours":
            name, version, how = ARM_OURS, "", "IkSolver (default preset); uses our FK"
        else:
            name, version = ARM_TRAC_IK, distribution_version("pytracik")
            how = "TRAC-IK Speed, eps 1e-6/sqrt(3) per twist component, on each arm's URDF"
        return DualPeer(name, fk, solve, version,
                        f"torso fixed at the seed, each arm alone: {how}, timeout "
                        f"{1e3 * share:g} ms per arm ({1e3 * budget:g} ms in all), merged")
    return make


FACTORIES: dict[str, Callable] = {OURS: ours, PLACO: placo_peer, ARM_OURS: per_arm("ours"),
                                  ARM_TRAC_IK: per_arm("trac-ik")}
