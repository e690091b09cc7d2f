"""What a solve answers: :class:`IkResult`, and a path's joint steps."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np


@dataclass(frozen=True)
class IkResult:
    """One IK solution (after Robotics Toolbox's ``IKSolution``).

    q: joints (n,) [rad], inside the limits; success: both errors within the solver's
    tolerances; position_error [m]; orientation_error [rad], geodesic angle (with a solve's
    ``tolerance``: the distance outside its box [m], outside its rotation bounds or cone
    [rad]); pose (4, 4): the tool pose reached, FK of q (the spin chosen in a region), computed
    on access from ``robot``, the robot of q (kept by reference: a solve does not pay for the
    pose; None, and pose None, when built without one); cost: the objective's value against
    the exact target (paper units: mm + weighted orientation); generations: swarm generations
    run (0 when the seed already met the goal); solve_time [s]; reason: what ended the search;
    mode: the redundancy-resolution mode that chose q (:mod:`.modes`); goal_cost: that mode's
    weighted cost of q, lower is better (``distance``: ||q - seed|| [rad]; ``manipulability``:
    -sqrt(det(J J^T)); ``limits``: -margin; ``speed``: 0). clearance [m]: the smallest distance
    between the checked collision pairs at q (negative: overlap depth; inf when the solve
    checks no collisions); with collision avoidance, ``success`` also needs clearance >= the
    solver's ``collision_margin``.
    """

    q: np.ndarray
    success: bool
    position_error: float
    orientation_error: float
    cost: float
    generations: int
    solve_time: float
    reason: str
    mode: str = "speed"
    goal_cost: float = 0.0
    clearance: float = math.inf
    robot: object = field(default=None, repr=False, compare=False)

    @property
    def pose(self) -> np.ndarray | None:
        """The tool pose (4, 4) [m] of q: FK by :attr:`robot` (None without one)."""
        return None if self.robot is None else self.robot.fk(self.q)


def path_joint_steps(results: Sequence[IkResult]) -> np.ndarray:
    """Largest joint change [rad] between consecutive solutions of a path: (len - 1,)."""
    q = np.array([r.q for r in results])
    return np.max(np.abs(np.diff(q, axis=0)), axis=1) if len(q) > 1 else np.zeros(0)
