"""The IK solver: a pose (or a path of poses) in, one :class:`IkResult` per pose out."""
from __future__ import annotations

import dataclasses
import functools
import math
import threading
import time
import weakref
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from .costs import make_cost_fn, position_error_mm
from .local import LocalParams, pose_residuals, solve_batch
from .pso import PsoParams, run_swarm
from .robot import Robot
from .targets import random_configurations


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
    a solution test separate from the cost (default 1 um and 1e-5 rad, TRAC-IK's 1e-5 order; the
    paper preset still stops by its own desired error). ``rng``: seed or
    ``numpy.random.Generator``. ``timeout`` [s]: the time budget of one solve (None: none);
    the best found so far is returned when it runs out, ``success`` saying whether it meets the
    tolerances. ``position_only``: ignore the orientation (a symmetric tool), in the search and
    in the success test.
    """

    def __init__(self, robot: Robot, params: PsoParams | None = None, rng=None, *,
                 local: LocalParams | None = None, position_tolerance: float = 1e-6,
                 orientation_tolerance: float = 1e-5, timeout: float | None = None,
                 position_only: bool = False):
        if not (position_tolerance > 0 and orientation_tolerance > 0):
            raise ValueError("IkSolver: tolerances must be > 0 (metres, radians)")
        if timeout is not None and not timeout > 0:
            raise ValueError("IkSolver: timeout must be > 0 s, or None")
        self.robot = robot
        self.params = params if params is not None else PsoParams.preset("default")
        self.local = local if local is not None else LocalParams()
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.position_tolerance = position_tolerance
        self.orientation_tolerance = orientation_tolerance
        self.timeout = timeout
        self.position_only = position_only
        # the robot's start library, built once per robot (not in a solve) and kept at hand
        p = self.params
        self._library = (start_library(robot, p.start_library)
                         if p.starts and p.start_library >= p.starts else None)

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
        if self.position_only:
            return lambda poses: position_error_mm(target, poses)
        return make_cost_fn(target, p.objective, quaternion_weight=p.quaternion_weight,
                            matrix_weight=p.matrix_weight,
                            quaternion_conversion=p.quaternion_conversion)

    def solve(self, target: np.ndarray, seed=None, timeout: float | None = None) -> IkResult:
        """Joints that put the tool at ``target`` (4, 4) [m]; ``seed`` (n,) [rad] or None;
        ``timeout`` [s] overrides the solver's budget for this call.

        Stages, each only if the one before did not meet the tolerances: the local solver from
        the seed (``refine``); ``starts`` Levenberg-Marquardt rows at once (``starts`` > 0);
        then up to 1 + ``restarts`` swarms, each best particle polished (``refine``)."""
        start = time.perf_counter()
        target = np.asarray(target, dtype=float)
        if target.shape != (4, 4) or not np.all(np.isfinite(target)):
            raise ValueError("target must be a finite (4, 4) homogeneous transform")
        seed = self.check_seed(seed)
        budget = self.timeout if timeout is None else timeout
        deadline = None if budget is None else start + budget
        params, robot = self.params, self.robot
        cost_fn = self.cost_fn(target)
        distance = math.sqrt(float(target[:3, 3] @ target[:3, 3]))
        if distance > robot.max_reach + self.position_tolerance:
            # No configuration gets there: answer at once instead of running every swarm.
            q = robot.mid if seed is None else seed
            return self._result(target, q, 0, start, f"out of reach: the target is "
                                f"{distance:.6g} m from the base origin, the arm reaches at most "
                                f"{robot.max_reach:.6g} m", cost_fn)
        best, generations = None, 0

        def keep(result):
            nonlocal best
            if best is None or (result.success, -result.cost) > (best.success, -best.cost):
                best = result
            return result.success

        def out_of_time():
            return deadline is not None and time.perf_counter() > deadline

        if params.refine and seed is not None:
            outcome = self._local(target, seed[None], self.local, deadline)
            if keep(self._result(target, outcome.q, 0, start, "local solver from the seed",
                                 cost_fn, outcome)):
                return best
        if params.starts > 0 and not out_of_time():
            starts, initial = self._starts(target, seed)
            outcome = self._local(target, starts, self._start_local, deadline, restart=True,
                                  initial=initial)
            if keep(self._result(target, outcome.q, 0, start, f"Levenberg-Marquardt from "
                                 f"{len(starts)} starts, {outcome.iterations} iterations",
                                 cost_fn, outcome)):
                return best
        def memetic(elite):
            """Local steps for the swarm's best particles, solved row first when one meets
            the tolerances."""
            outcome = self._local(target, elite, self._memetic_local, deadline)
            rows = outcome.rows.copy()
            if outcome.success:
                i = int(np.argmax(outcome.solved))
                rows[[0, i]] = rows[[i, 0]]
            return rows, outcome.success

        for attempt in range(1 + params.restarts):
            if out_of_time():
                break
            outcome = run_swarm(lambda x: cost_fn(robot.fk(x)), robot.lower, robot.upper,
                                params, self.rng, seed, deadline, time.perf_counter,
                                memetic)
            generations += outcome.generations
            reason = ("desired error reached" if outcome.cost < params.desired_error
                      else "maximum generations reached")
            q = outcome.q
            if params.refine:
                q = self._local(target, q[None], self.local, deadline).q
                reason += ", then local solver"
            if attempt:
                reason += f" (swarm {attempt + 1} of {1 + params.restarts})"
            if keep(self._result(target, q, generations, start, reason, cost_fn)):
                break
        if best is None:         # the budget ran out before anything ran
            best = self._result(target, robot.mid if seed is None else seed, 0, start,
                                "no time to search", cost_fn)
        reason = best.reason
        if out_of_time() and not best.success:
            reason = f"timeout after {budget:g} s; best: {reason}"
        return dataclasses.replace(best, generations=generations, reason=reason,
                                   solve_time=time.perf_counter() - start)

    @functools.cached_property
    def _start_local(self) -> LocalParams:
        """The local solver's settings in the multi-start stage."""
        return dataclasses.replace(self.local, max_iterations=self.params.start_iterations,
                                   max_step=self.params.start_max_step)

    @functools.cached_property
    def _memetic_local(self) -> LocalParams:
        """The local solver's settings in a memetic step."""
        return dataclasses.replace(self.local, max_iterations=self.params.memetic_iterations)

    def _local(self, target, starts, local, deadline, restart=False, initial=None):
        return solve_batch(self.robot, target, starts, local, self.position_tolerance,
                           self.orientation_tolerance, rng=self.rng if restart else None,
                           position_only=self.position_only, deadline=deadline,
                           clock=time.perf_counter, initial=initial)

    def _starts(self, target, seed):
        """(starts, n) joints and, for library starts, their (tips, Jacobians): the library
        configurations whose poses lie nearest the target (position [m^2] plus 0.3 m^2 per unit
        of 3 - trace(R_t^T R)), else random ones; the seed, if any, replaces the last row."""
        count, robot, library = self.params.starts, self.robot, self._library
        if library is None:
            starts = random_configurations(robot, count, self.rng)
            if seed is not None:
                starts[-1] = seed
            return starts, None
        # |p - p_t|^2 + 0.3 (3 - R : R_t), less what is the same for every row: one product
        probe = np.empty(13)
        probe[:3] = -2.0 * target[:3, 3]
        probe[3:12] = 0.0 if self.position_only else -START_ROTATION_WEIGHT * target[:3, :3].ravel()
        probe[12] = 1.0
        distance = library.features @ probe
        rows = np.argpartition(distance, count - 1)[:count]
        starts, tips, jac = library.q[rows], library.tips[rows], library.jacobians[rows]
        if seed is not None:
            starts[-1] = seed
            tips[-1], jac[-1] = robot.fk_and_jacobian(seed)
        return starts, (tips, jac)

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

    def _result(self, target, q, generations, start, reason, cost_fn, local=None) -> IkResult:
        """The IkResult of joints q; ``local``: the BatchOutcome that found them, whose pose
        and errors are then reused."""
        if local is not None:
            pose, position, angle = local.tip, local.position_error, local.orientation_error
        else:
            pose = self.robot.fk(q)
            _, position, angle = pose_residuals(target, pose[None], position_only=True)
            position, angle = position[0], angle[0]
        success = bool(position <= self.position_tolerance and
                       (self.position_only or angle <= self.orientation_tolerance))
        return IkResult(q=q, success=success, position_error=float(position),
                        orientation_error=float(angle), cost=float(cost_fn(pose[None])[0]),
                        generations=generations, solve_time=time.perf_counter() - start,
                        reason=reason)


# m^2 per unit of 3 - trace(R_t^T R) (4 at half a turn) when choosing library starts
START_ROTATION_WEIGHT = 0.3
_LIBRARIES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_LIBRARY_LOCK = threading.Lock()


@dataclass(frozen=True)
class StartLibrary:
    """Configurations q (size, n) [rad] sampled once per robot, with their tool poses
    (size, 4, 4), pose features (size, 13) and Jacobians (size, 6, n): a cold solve starts from
    the rows nearest its target without computing them."""

    q: np.ndarray
    tips: np.ndarray
    features: np.ndarray             # (size, 13): position, flattened rotation, |position|^2
    jacobians: np.ndarray


def start_library(robot: Robot, size: int) -> StartLibrary:
    """The robot's library of ``size`` starts, drawn once (fixed seed, so solves repeat) and
    shared read-only by every solver of that robot, in any thread."""
    with _LIBRARY_LOCK:
        cached = _LIBRARIES.get(robot, {}).get(size)
        if cached is None:
            rng = np.random.default_rng(20210903)
            q = random_configurations(robot, size, rng)
            tips, jacobians = robot.fk_and_jacobian(q)
            position = tips[:, :3, 3]
            features = np.concatenate([position, tips[:, :3, :3].reshape(size, 9),
                                       np.einsum("ij,ij->i", position, position)[:, None]], 1)
            cached = StartLibrary(q, np.ascontiguousarray(tips), features,
                                  np.ascontiguousarray(jacobians))
            _LIBRARIES.setdefault(robot, {})[size] = cached
        return cached


def path_joint_steps(results: Sequence[IkResult]) -> np.ndarray:
    """Largest joint change [rad] between consecutive solutions of a path: (len - 1,)."""
    q = np.array([r.q for r in results])
    return np.max(np.abs(np.diff(q, axis=0)), axis=1) if len(q) > 1 else np.zeros(0)
