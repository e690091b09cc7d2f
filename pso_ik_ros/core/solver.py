"""The IK solver: a pose (or a path of poses) in, one :class:`IkResult` per pose out."""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from .costs import make_cost_fn, pose_errors
from .local import LocalParams, refine
from .pso import PsoParams, run_swarm
from .robot import Robot


@dataclass(frozen=True)
class IkResult:
    """One IK solution (after Robotics Toolbox's ``IKSolution``).

    q: joints (n,) [rad], inside the limits; success: both errors within the solver's
    tolerances; position_error [m]; orientation_error [rad], geodesic angle; cost: the
    objective's value (paper units: mm + weighted orientation); generations: swarm generations
    run (0 when the seed already met the goal); solve_time [s]; reason: what ended the search.
    """

    q: np.ndarray
    success: bool
    position_error: float
    orientation_error: float
    cost: float
    generations: int
    solve_time: float
    reason: str


class IkSolver:
    """PSO inverse kinematics for one robot.

    ``position_tolerance`` [m] and ``orientation_tolerance`` [rad] decide ``success``; they are
    a solution test separate from the cost (default 0.1 mm, the repeatability the paper cites,
    and 1 mrad). ``rng``: seed or ``numpy.random.Generator``.
    """

    def __init__(self, robot: Robot, params: PsoParams | None = None, rng=None, *,
                 local: LocalParams | None = None, position_tolerance: float = 1e-4,
                 orientation_tolerance: float = 1e-3):
        if position_tolerance <= 0 or orientation_tolerance <= 0:
            raise ValueError("IkSolver: tolerances must be > 0 (metres, radians)")
        self.robot = robot
        self.params = params if params is not None else PsoParams.preset("default")
        self.local = local if local is not None else LocalParams()
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.position_tolerance = position_tolerance
        self.orientation_tolerance = orientation_tolerance

    def check_seed(self, seed) -> np.ndarray | None:
        """The seed as a (n,) float array, or None; ValueError saying what is wrong with it."""
        if seed is None:
            return None
        q = np.asarray(seed, dtype=float)
        if q.shape != (self.robot.dof,):
            raise ValueError(f"seed has {q.size} values, the robot has {self.robot.dof} joints")
        if not np.all(np.isfinite(q)):
            raise ValueError("seed contains NaN or inf")
        outside = np.flatnonzero(~((q >= self.robot.lower - 1e-9) & (q <= self.robot.upper + 1e-9)))
        if outside.size:
            i = int(outside[0])
            raise ValueError(f"seed[{i}] = {q[i]:.6g} rad is outside the limits of "
                             f"{self.robot.joint_names[i]} [{self.robot.lower[i]:.6g}, "
                             f"{self.robot.upper[i]:.6g}] rad")
        return np.clip(q, self.robot.lower, self.robot.upper)

    def cost_fn(self, target: np.ndarray):
        """The configured objective for ``target`` (4, 4): poses (P, 4, 4) -> costs (P,)."""
        p = self.params
        return make_cost_fn(target, p.objective, quaternion_weight=p.quaternion_weight,
                            matrix_weight=p.matrix_weight,
                            quaternion_conversion=p.quaternion_conversion)

    def solve(self, target: np.ndarray, seed=None) -> IkResult:
        """Joints that put the tool at ``target`` (4, 4) [m]; ``seed`` (n,) [rad] or None."""
        start = time.perf_counter()
        target = np.asarray(target, dtype=float)
        if target.shape != (4, 4) or not np.all(np.isfinite(target)):
            raise ValueError("target must be a finite (4, 4) homogeneous transform")
        seed = self.check_seed(seed)
        params = self.params
        cost_fn = self.cost_fn(target)
        distance = float(np.linalg.norm(target[:3, 3]))
        if distance > self.robot.max_reach + self.position_tolerance:
            # No configuration gets there: answer at once instead of running every swarm.
            q = self.robot.mid if seed is None else seed
            return self._result(target, q, 0, start, f"out of reach: the target is "
                                f"{distance:.6g} m from the base origin, the arm reaches at most "
                                f"{self.robot.max_reach:.6g} m", cost_fn)
        best, generations = None, 0
        if params.refine and seed is not None:
            q, _ = refine(self.robot, target, seed, self.local, self.position_tolerance,
                          self.orientation_tolerance)
            best = self._result(target, q, 0, start, "local solver from the seed", cost_fn)
            if best.success:
                return best
        robot = self.robot
        for attempt in range(1 + params.restarts):
            outcome = run_swarm(lambda x: cost_fn(robot.fk(x)), robot.lower, robot.upper,
                                params, self.rng, seed)
            generations += outcome.generations
            reason = ("desired error reached" if outcome.cost < params.desired_error
                      else "maximum generations reached")
            q = outcome.q
            if params.refine:
                q, _ = refine(robot, target, q, self.local, self.position_tolerance,
                              self.orientation_tolerance)
                reason += ", then local solver"
            if attempt:
                reason += f" (swarm {attempt + 1} of {1 + params.restarts})"
            result = self._result(target, q, generations, start, reason, cost_fn)
            if best is None or (result.success, -result.cost) > (best.success, -best.cost):
                best = result
            if result.success:
                break
        return dataclasses.replace(best, generations=generations,
                                   solve_time=time.perf_counter() - start)

    def solve_path(self, targets: Iterable[np.ndarray], seed=None) -> list[IkResult]:
        """Solve poses in order, each seeded with the previous solution (the paper's elitism),
        so that the joints move continuously along the path. ``seed`` seeds the first pose."""
        results: list[IkResult] = []
        previous = self.check_seed(seed)
        for target in targets:
            result = self.solve(target, seed=previous)
            results.append(result)
            previous = result.q
        return results

    def _result(self, target, q, generations, start, reason, cost_fn) -> IkResult:
        pose = self.robot.fk(q)
        position, angle = pose_errors(target, pose)
        success = bool(position <= self.position_tolerance and angle <= self.orientation_tolerance)
        return IkResult(q=q, success=success, position_error=float(position),
                        orientation_error=float(angle), cost=float(cost_fn(pose[None])[0]),
                        generations=generations, solve_time=time.perf_counter() - start,
                        reason=reason)


def path_joint_steps(results: Sequence[IkResult]) -> np.ndarray:
    """Largest joint change [rad] between consecutive solutions of a path: (len - 1,)."""
    q = np.array([r.q for r in results])
    return np.max(np.abs(np.diff(q, axis=0)), axis=1) if len(q) > 1 else np.zeros(0)
