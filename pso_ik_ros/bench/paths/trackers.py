"""The three trackers on one path, each (solver, targets (N, 4, 4), seed (n,)) -> joints of the
poses solved (M, n) [rad]: the ladder graph (:func:`graph`, with its plan), the planner before
it (:func:`.previous.previous_planner`), and pose-by-pose greedy (:func:`greedy`)."""
from __future__ import annotations

import numpy as np

from ...core.planner import PlannerParams, plan_path
from .previous import previous_planner

TRACKERS = ("graph", "previous", "greedy")
MAX_JOINT_STEP = 0.5                 # [rad], every tracker's

__all__ = ["TRACKERS", "MAX_JOINT_STEP", "graph", "greedy", "previous_planner"]


def greedy(solver, targets, seed) -> np.ndarray:
    """Each pose solved seeded with the previous answer; ends at the first pose missed or
    reached by a step over MAX_JOINT_STEP. Returns the joints of the poses solved (M, n)."""
    q, previous = [], seed
    for target in targets:
        result = solver.solve(target, seed=previous)
        if not result.success or (q and np.max(np.abs(result.q - previous)) > MAX_JOINT_STEP):
            break
        q.append(result.q)
        previous = result.q
    return np.array(q).reshape(-1, solver.robot.dof)


def graph(solver, targets, seed):
    """The ladder-graph planner, default parameters: (joints (M, n), its PathPlan)."""
    plan = plan_path(solver, targets, seed=seed, params=PlannerParams())
    return plan.q, plan
