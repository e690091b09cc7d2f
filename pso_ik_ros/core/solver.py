"""The IK solver: a pose (or a path of poses) in, one :class:`IkResult` per pose out."""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from . import kernels
from .costs import kernel_cost_fn, kernel_objective, pose_errors
from .library import NO_LIBRARY, START_ROTATION_WEIGHT, start_library
from .local import LM_CHUNK, LocalParams, Rows, lm_config, region_errors, set_region, solve_batch
from .modes import Candidates, Goals, SearchParams, search
from .pose_tolerance import EXACT, PoseTolerance
from .pso import PsoParams, run_swarm
from .results import IkResult
from .robot import Robot, checked_seed
from .tolerances import Tolerances


class IkSolver:
    """PSO inverse kinematics for one robot.

    ``position_tolerance`` [m], ``orientation_tolerance`` [rad] and ``position_only`` (ignore
    the orientation: a symmetric tool, in the search and in the test) make the solver's
    :attr:`tolerances`, the solution test that decides ``success``, separate from the cost
    (default 1 um and 1e-5 rad, TRAC-IK's 1e-5 order; the paper preset still stops by its own
    desired error, in a region by these). ``rng``: seed or ``numpy.random.Generator``.
    ``timeout`` [s]: the time budget of one solve (None: none); the best found so far is
    returned when it runs out, ``success`` saying whether it meets the tolerances.
    ``search``: the settings of the modes' search over the solution set. ``collision``: a
    :class:`.collision.CollisionModel` (None: geometry is ignored); with it every answer keeps
    ``collision_margin`` [m] of clearance (a solve's ``avoid_collisions`` false skips that).
    Both are attributes the caller may replace between solves (new world obstacles:
    :meth:`.collision.CollisionModel.with_obstacles`).
    """

    def __init__(self, robot: Robot, params: PsoParams | None = None, rng=None, *,
                 local: LocalParams | None = None, position_tolerance: float = 1e-6,
                 orientation_tolerance: float = 1e-5, timeout: float | None = None,
                 position_only: bool = False, search: SearchParams | None = None,
                 collision=None, collision_margin: float = 0.01):
        self._tolerances = Tolerances(position_tolerance, orientation_tolerance, position_only)
        if timeout is not None and not timeout > 0:
            raise ValueError("IkSolver: timeout must be > 0 s, or None")
        if not (math.isfinite(collision_margin) and collision_margin >= 0):
            raise ValueError("IkSolver: collision_margin must be a finite number >= 0 [m]")
        self.robot = robot
        self.collision = collision
        self.collision_margin = float(collision_margin)
        self.params = params if params is not None else PsoParams.preset("default")
        self.local = local if local is not None else LocalParams()
        self.search = search if search is not None else SearchParams()
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        # the kernels' own generator (restarts, r1 and r2), seeded from rng: solves repeat;
        # public, for the searches that share the solver's stream (modes.search)
        self.kernel_rng = np.array([self.rng.integers(2 ** 63)], dtype=np.uint64)
        self.timeout = timeout
        # the robot's start library, built once per robot (not in a solve) and kept at hand
        p = self.params
        self._library = (start_library(robot, p.start_library)
                         if p.starts and p.start_library >= p.starts else None)
        # the kernels' settings, fixed for the solver's life (make a new solver to change them)
        tolerances = self._tolerances
        batch = (dataclasses.replace(self.local, max_iterations=p.start_iterations,
                                     max_step=p.start_max_step) if p.starts else self.local)
        self._batch_cfg = lm_config(batch, tolerances, restart=p.starts > 0)
        self._local_cfg = lm_config(self.local, tolerances)
        self._memetic_cfg = lm_config(dataclasses.replace(self.local,
                                                          max_iterations=p.memetic_iterations),
                                      tolerances)
        # the first batch's kernel arguments and state, gathered once and reused by every solve
        # (one solver per thread, as its rng): a solve from cold caches pays for every lookup
        rows, k = Rows(max(p.starts, 1), robot.dof), max(p.starts, 1)
        cfg = self._batch_cfg if p.starts else self._local_cfg
        library = self._library or NO_LIBRARY
        self._batch = (k, cfg, rows, np.empty(kernels.O_SIZE))
        self._batch_head = (*robot.kernel_args, robot.limits)
        self._batch_middle = (robot.max_reach + tolerances.position, cfg,
                              library.features_by_column, library.q, library.tips,
                              library.jacobians, START_ROTATION_WEIGHT, rows.q, rows.tips,
                              rows.jac, rows.err, rows.scal, self.kernel_rng)
        self._batch_cap = k * int(cfg[kernels.C_MAX_ITER]) + 1
        self._no_seed = np.zeros(robot.dof)
        self._batch_started = 0
        self._clear_out, self._clear_pair = np.empty(1), np.empty(1, np.int64)
        objective = "position" if tolerances.position_only else p.objective
        weight = p.matrix_weight if p.objective == "matrix" else p.quaternion_weight
        self._objective = (*kernel_objective(objective, p.quaternion_conversion), weight)
        self._region = EXACT            # the last solve's region, in the cfgs (_use_region);
        # EXACT is the one object for every exact region, so `is EXACT` tests it (fast)

    def _use_region(self, tolerance: PoseTolerance | None) -> None:
        """Put a solve's region (None: EXACT) in the kernels' settings (the first batch's, the
        local solver's, the memetic step's; the swarm's cost takes the local solver's). It
        stays there until a solve with another: written only when it changes."""
        region = EXACT if tolerance is None else tolerance
        if region is self._region:
            return
        if not isinstance(region, PoseTolerance):
            raise ValueError(f"tolerance must be a PoseTolerance or None, got {tolerance!r}")
        region = EXACT if region.exact else region
        if region != self._region:
            self._region = region
            for cfg in (self._batch_cfg, self._local_cfg, self._memetic_cfg):
                set_region(cfg, region)

    @property
    def tolerances(self) -> Tolerances:
        """The solution test of every answer (fixed for the solver's life: the kernels'
        settings are built from it)."""
        return self._tolerances

    def check_seed(self, seed) -> np.ndarray | None:
        """The seed as a (n,) float array inside the limits, or None; ValueError saying what is
        wrong with it."""
        return checked_seed(seed, self.robot)

    def cost_fn(self, target: np.ndarray):
        """The configured objective for ``target`` (4, 4): poses (P, 4, 4) -> costs (P,)."""
        return kernel_cost_fn(target, *self._objective)

    def _cost(self, target: np.ndarray, tip: np.ndarray) -> float:
        """The objective (paper units) of one tool pose (4, 4)."""
        return float(self.cost_fn(target)(tip[None])[0])

    def solve(self, target: np.ndarray, seed=None, timeout: float | None = None,
              mode: str | Goals = "speed", avoid_collisions: bool = True,
              tolerance: PoseTolerance | None = None) -> IkResult:
        """Joints that put the tool at ``target`` (4, 4) [m]; ``seed`` (n,) [rad] or None;
        ``timeout`` [s] overrides the solver's budget for this call. ``mode``: a name of
        :data:`.modes.MODES` or :class:`.modes.Goals`; ``speed`` returns the first
        solution within tolerance, the others search the solution set from it until the budget
        ends (:meth:`solve_many`). ``avoid_collisions``: keep the answer clear of collisions
        when the solver has a model (:meth:`_clear_first`). ``tolerance``: the region about
        the target that counts as reached (:class:`.PoseTolerance`; None: the exact pose); the
        search ranges over its freedom. ValueError naming a bad target, seed or mode."""
        if mode == "speed" or not Goals.of(mode).searches:    # the common case, at once
            model = self.collision_checks(avoid_collisions)
            if (tolerance is not None and tolerance is not EXACT) or self._region is not EXACT:
                self._use_region(tolerance)
                return self._speed(target, seed, timeout, model)
            if model is None:                                 # _speed, one call fewer
                return self._solve(target, seed, timeout)
            return self._clear_first(target, seed, timeout, model, time.perf_counter())
        return self.solve_many(target, 1, seed, timeout, distinct=0.0, mode=mode,
                               avoid_collisions=avoid_collisions, tolerance=tolerance)[0]

    def _speed(self, target, seed, timeout, model) -> IkResult:
        """The first solution, clear of collisions with a model."""
        if model is None:
            return self._solve(target, seed, timeout)
        return self._clear_first(target, seed, timeout, model, time.perf_counter())

    def solve_many(self, target: np.ndarray, count: int, seed=None,
                   timeout: float | None = None, distinct: float = 0.5,
                   mode: str | Goals = "speed",
                   generations: int | None = None, avoid_collisions: bool = True,
                   tolerance: PoseTolerance | None = None) -> list[IkResult]:
        """Up to ``count`` solutions of ``target`` (4, 4) [m], each within tolerance, each pair
        at least ``distinct`` [rad] apart (max over joints), best first by the mode's goal cost
        (``speed``: in the order found). The first solution comes as :meth:`solve` finds it;
        the swarm over the solution set (:func:`.modes.search`) then runs until the budget
        ends (``speed``: until ``count`` are found; no budget: ``search.max_generations``).
        ``generations``: run exactly this many generations of the search instead (the budget
        still ends it if it comes first): the answers then repeat for a given rng.
        When no solution is found, the one best result (``success`` false) comes back.
        ``avoid_collisions``: every solution keeps the margin (with the solver's model).
        ``tolerance``: every solution inside that region (see :meth:`solve`)."""
        self._use_region(tolerance)
        return self._solve_many(target, count, seed, timeout, distinct, mode, generations,
                                avoid_collisions)

    def _solve_many(self, target, count, seed, timeout, distinct, mode, generations,
                    avoid_collisions) -> list[IkResult]:
        if isinstance(count, bool) or not (isinstance(count, int) and count >= 1):
            raise ValueError(f"count must be an integer >= 1, got {count!r}")
        if not (math.isfinite(distinct) and distinct >= 0):
            raise ValueError(f"distinct must be a finite number >= 0 [rad], got {distinct!r}")
        goals = Goals.of(mode)
        start = time.perf_counter()
        budget = self.timeout if timeout is None else timeout
        deadline = None if budget is None else start + budget
        model = self.collision_checks(avoid_collisions)
        first = (self._solve(target, seed, budget) if model is None
                 else self._clear_first(target, seed, budget, model, start))
        robot, name = self.robot, goals.name
        ref = robot.mid if seed is None else self.check_seed(seed)
        cost = goals.cost_fn(robot, ref, self.tolerances.position_only)
        if not first.success or (count == 1 and not goals.searches):
            return [dataclasses.replace(first, mode=name, goal_cost=cost(first.q),
                                        solve_time=time.perf_counter() - start)]
        target = np.array(target, dtype=float, order="C")
        found = self.search_solutions(target, first.q, goals, ref, deadline, count=count,
                                      spacing=distinct, generations=generations, model=model,
                                      margin=self.collision_margin)
        chosen = found.distinct(count, distinct)
        if not len(chosen):                  # no time left to search: the first solution
            return [dataclasses.replace(first, mode=name, goal_cost=cost(first.q),
                                        solve_time=time.perf_counter() - start)]
        what = (f"{len(chosen)} distinct of {len(found.q)} solutions" if not goals.searches
                else f"best of {len(found.q)} solutions")
        reason = (f"{name} mode: {what} found in {found.generations} generations of the "
                  f"search after {first.reason}")
        results = [dataclasses.replace(self._result(target, found.q[i].copy(), first.generations,
                                                    start, reason, model),
                                       mode=name, goal_cost=float(found.cost[i]))
                   for i in chosen]
        elapsed = time.perf_counter() - start
        return [dataclasses.replace(r, solve_time=elapsed) for r in results]

    def search_solutions(self, target: np.ndarray, first: np.ndarray, goals: Goals,
                         ref: np.ndarray, deadline: float | None, *,
                         params: SearchParams | None = None, count: int = 1,
                         spacing: float = 0.0, generations: int | None = None, model=None,
                         margin: float = 0.0, region: PoseTolerance | None = None) -> Candidates:
        """The swarm over the solution set of ``target`` from the solution ``first`` (its
        arguments: :func:`.modes.search`) with this solver's robot, tolerances, local settings,
        generators and starts; ``params`` None: the solver's ``search``; ``model``: a collision
        model, each candidate ``margin`` [m] clear; ``region`` None: the solve's region."""
        return search(self.robot, target, first, goals, ref, deadline,
                      self.search if params is None else params, local=self.local,
                      tolerances=self.tolerances, rng=self.rng, kernel_rng=self.kernel_rng,
                      starts=self.starts, count=count, spacing=spacing, generations=generations,
                      collision=model, margin=margin,
                      region=self._region if region is None else region)

    def collision_checks(self, avoid_collisions: bool = True):
        """The collision model a solve (or a plan) checks, or None: none given, avoidance off,
        or no pair to check."""
        model = self.collision
        if not avoid_collisions or model is None or not model.pair_count:
            return None
        return model

    def _clearance(self, model, q: np.ndarray) -> float:
        """The clearance [m] of joints q (n,) (one kernel call into the solver's buffers; the
        closest pair stays in ``_clear_pair``)."""
        links, prismatic = self.robot.kernel_args
        kernels.clearances(links, prismatic, q[None], model.kernel_args, self._clear_out,
                           self._clear_pair)
        return float(self._clear_out[0])

    def _clear_first(self, target, seed, timeout, model, start) -> IkResult:
        """The first solution clear of collisions by ``collision_margin``: the speed answer
        when it is clear (one compiled clearance check); else the first batch's rows that
        end in collision are restarted from random joints and stepped on, up to
        COLLISION_RESTARTS times; then the swarm over the solution set runs with a collision
        penalty from the colliding solution (:func:`.modes.search`). ``success`` false, and a
        reason naming the closest pair, when the budget ends first."""
        budget = self.timeout if timeout is None else timeout
        deadline = None if budget is None else start + budget
        margin = self.collision_margin
        first = self._solve(target, seed, budget)
        clearance = self._clearance(model, first.q)
        if not first.success or clearance >= margin:
            return dataclasses.replace(first, clearance=clearance)
        blocked = model.words(int(self._clear_pair[0]), clearance, margin)
        state = IN_COLLISION if clearance < 0 else TOO_CLOSE
        q = self._restart_rows(target, model, deadline) if self.params.starts > 0 else None
        reason = f"{first.reason}; it was {state} ({blocked}): "
        if q is not None:
            reason += "a restarted row is clear"
        else:
            ref = self.robot.mid if seed is None else self.check_seed(seed)
            found = self.search_solutions(np.ascontiguousarray(target, dtype=float), first.q,
                                          Goals(), ref, deadline, model=model,
                                          margin=margin)
            if len(found.q):
                q = found.q[0].copy()
                reason += (f"the swarm over the solution set found a clear one in "
                           f"{found.generations} generation"
                           + ("s" if found.generations != 1 else ""))
        if q is None:
            why = ("timeout" if deadline is not None and time.perf_counter() > deadline
                   else "no clear solution found")
            return dataclasses.replace(first, success=False, clearance=clearance,
                                       reason=f"{state}: {blocked}; {why} "
                                              f"(after {first.reason})",
                                       solve_time=time.perf_counter() - start)
        return self._result(target, q, first.generations, start, reason, model)

    def _restart_rows(self, target, model, deadline) -> np.ndarray | None:
        """Continue the first batch's rows: a row solved in collision restarts from random
        joints; returns the first clear solution, or None (restarts or budget used up)."""
        k, cfg, rows, _ = self._batch
        robot, margin = self.robot, self.collision_margin
        target = np.ascontiguousarray(target, dtype=float)
        started = self._batch_started
        if started < k:                 # the seed alone answered: start the other rows too
            rows.q[started:k] = self.rng.uniform(robot.lower, robot.upper,
                                                 (k - started, robot.dof))
            rows.init(robot, target, cfg, started, k - started)
            self._batch_started = k
        for _ in range(COLLISION_RESTARTS):
            if deadline is not None and time.perf_counter() > deadline:
                return None
            solved = np.flatnonzero(rows.scal[:k, kernels.S_SOLVED] > 0.0)
            if len(solved):
                clear, _ = model.clearance(rows.q[solved])
                if np.any(clear >= margin):
                    return rows.q[solved[int(np.argmax(clear >= margin))]].copy()
                for r in solved:                         # restart each colliding row
                    rows.q[r] = self.rng.uniform(robot.lower, robot.upper)
                    rows.init(robot, target, cfg, int(r), 1)
            answer = rows.run(robot, target, cfg, self.kernel_rng, k, kernels.FIRST, deadline,
                              time.perf_counter)
            if answer < 0 and answer != kernels.BUDGET_USED:
                return None                              # every row at its cap
        return None

    def _solve(self, target: np.ndarray, seed=None, timeout: float | None = None) -> IkResult:
        """The first solution (``speed`` mode). Stages, each only if the one before did not
        meet the tolerances:
        1. one batch of Levenberg-Marquardt rows (``starts`` > 0, or a seed with ``refine``):
           the seed, then the library configurations nearest the target (random ones without
           a library), stepped best-first with random restarts; a seed near its solution
           steps alone first while each step cuts its error tenfold (tracking: 2-3 steps);
        2. up to 1 + ``restarts`` swarms, each best particle polished (``refine``)."""
        start = time.perf_counter()
        target = np.array(target, dtype=float, order="C")      # own, writable, contiguous
        if target.shape != (4, 4):
            raise ValueError("target must be a finite (4, 4) homogeneous transform")
        budget = self.timeout if timeout is None else timeout
        deadline = None if budget is None else start + budget
        params, robot = self.params, self.robot
        best = None
        if params.starts > 0 or (params.refine and seed is not None):
            best, answered = self._solve_batch(target, seed, start, deadline)
            if answered:
                return best
            seed = self.check_seed(seed)
        else:
            distance = kernels.target_distance(target)
            if math.isnan(distance):
                raise ValueError("target must be a finite (4, 4) homogeneous transform")
            seed = self.check_seed(seed)
            if distance > robot.max_reach + self.tolerances.position + self._region.reach:
                return self._out_of_reach(target, seed, distance, start)
        generations = 0
        exact, w = self._region is EXACT, self.local.rotation_scale

        def rank(r):    # with a region: by the distance outside it (the swarm's cost)
            return r.success, -(r.cost if exact else r.position_error ** 2
                                + (w * r.orientation_error) ** 2)

        def keep(result):
            nonlocal best
            if best is None or rank(result) > rank(best):
                best = result
            return result.success

        def out_of_time():
            return deadline is not None and time.perf_counter() > deadline

        memetic = self._memetic_cfg if params.memetic_every else None
        region = None if exact else self._local_cfg    # the swarm's region cost: run_swarm
        for attempt in range(1 + params.restarts):
            if out_of_time():
                break
            outcome = run_swarm(robot, target, params, self.rng, self.kernel_rng, seed,
                                deadline, time.perf_counter, memetic,
                                self.tolerances.position_only, region=region)
            generations += outcome.generations
            reason = outcome.reason(params.desired_error)
            q = outcome.q
            if params.refine:
                polish = solve_batch(robot, target, q[None], self.local, self.tolerances,
                                     deadline=deadline, clock=time.perf_counter,
                                     region=self._region)
                q = polish.q
                reason += ", then local solver"
            if attempt:
                reason += f" (swarm {attempt + 1} of {1 + params.restarts})"
            if keep(self._result(target, q, generations, start, reason)):
                break
        if best is None:         # the budget ran out before anything ran
            best = self._result(target, robot.mid if seed is None else seed, 0, start,
                                "no time to search")
        reason = best.reason
        if out_of_time() and not best.success:
            reason = f"timeout after {budget:g} s; best: {reason}"
        return dataclasses.replace(best, generations=generations, reason=reason,
                                   solve_time=time.perf_counter() - start)

    def _out_of_reach(self, target, seed, distance, start) -> IkResult:
        """No configuration gets there: answered at once instead of running every swarm."""
        robot = self.robot
        return self._result(target, robot.mid if seed is None else seed, 0, start,
                            f"out of reach: the target is {distance:.6g} m from the base "
                            f"origin, the arm reaches at most {robot.max_reach:.6g} m")

    def _solve_batch(self, target, seed, start, deadline) -> tuple[IkResult, bool]:
        """Stage 1 of :meth:`solve`: the checks, then the seed and the starts in one best-first
        LM batch, all in one kernel call (:func:`.kernels.solve_first`), continued in chunks
        until the deadline if needed. Returns (the best row's result, whether that is the
        answer: solved, or out of reach); ValueError for a bad target or seed."""
        robot = self.robot
        seeded = seed is not None
        if seeded:
            seed = np.array(seed, dtype=float)
            if seed.shape != (robot.dof,):
                raise ValueError(f"seed has {seed.size} values, the robot has {robot.dof} "
                                 f"joints")
        k, cfg, rows, out = self._batch
        middle = self._batch_middle
        if self._region is not EXACT:   # the box reaches farther by its half-widths
            middle = (middle[0] + self._region.reach, *middle[1:])
        kernels.solve_first(*self._batch_head, target, seed if seeded else self._no_seed, seeded,
                            *middle, k, self._batch_cap if deadline is None
                            else LM_CHUNK, self._objective, out)
        # one conversion of the kernel's answer to Python numbers (each numpy index costs)
        status, answer, started, iterations, i, cost, distance, _ = out.tolist()
        if status != kernels.RAN:
            if status == kernels.TARGET_NOT_FINITE:
                raise ValueError("target must be a finite (4, 4) homogeneous transform")
            if status == kernels.OUT_OF_REACH:
                return self._out_of_reach(target, self.check_seed(seed), distance, start), True
            self.check_seed(seed)                   # raises, naming what is wrong
        answer, started, i, iterations = int(answer), int(started), int(i), int(iterations)
        self._batch_started = started
        if answer == kernels.BUDGET_USED and time.perf_counter() < deadline:
            answer = rows.run(robot, target, cfg, self.kernel_rng, k, kernels.FIRST, deadline,
                              time.perf_counter)
            i = answer if answer >= 0 else rows.best(k)
            iterations = int(rows.scal[:k, kernels.S_ITERATIONS].sum())
            cost = self._cost(target, rows.tip(i))
        if started == 1 and seeded and answer == 0:
            reason = "local solver from the seed"
        else:
            count = k - int(seeded)
            what = (f"the seed and {count} library starts" if seeded
                    else f"{count} library starts") if self._library else f"{k} starts"
            reason = f"Levenberg-Marquardt from {what}, {iterations} steps"
        _, _, position, angle, _, _, _, solved = rows.scal[i].tolist()
        success = solved > 0.0
        return IkResult(q=rows.q[i].copy(), success=success, position_error=position,
                        orientation_error=angle, cost=cost, generations=0,
                        solve_time=time.perf_counter() - start, reason=reason,
                        robot=self.robot), success

    def starts(self, target: np.ndarray, count: int) -> np.ndarray:
        """``count`` cold starts (count, n) [rad] for ``target`` (4, 4): the library's nearest
        configurations (random ones without a library), as the solver's first batch takes them."""
        library = self._library or NO_LIBRARY
        rows = Rows(count, self.robot.dof)
        cfg = self._batch_cfg.copy()
        cfg[kernels.C_MAX_ITER] = 0                     # start the rows, step none
        links, prismatic = self.robot.kernel_args
        kernels.first_batch(links, prismatic, self.robot.limits,
                            np.ascontiguousarray(target, dtype=float), cfg, False,
                            library.features_by_column, library.q, library.tips,
                            library.jacobians, START_ROTATION_WEIGHT, rows.q, rows.tips,
                            rows.jac, rows.err, rows.scal, self.kernel_rng, count, 0,
                            self._objective)
        return rows.q

    def _result(self, target, q, generations, start, reason, model=None) -> IkResult:
        """The IkResult of joints q (with its clearance when a collision model is given)."""
        pose = self.robot.fk(q)
        position, angle = (pose_errors(target, pose) if self._region is EXACT
                           else region_errors(target, pose, self._region))
        success = self.tolerances.met(position, angle)
        clearance = math.inf
        if model is not None:
            clearance = self._clearance(model, q)
            success = success and clearance >= self.collision_margin
        return IkResult(q=q, success=success, position_error=float(position),
                        orientation_error=float(angle), cost=self._cost(target, pose),
                        generations=generations, solve_time=time.perf_counter() - start,
                        reason=reason, clearance=clearance, robot=self.robot)


# rounds of restarting the first batch's colliding rows before the penalised swarm takes over
COLLISION_RESTARTS = 4
# how an IkResult's reason starts when the pose was reached but not clear of collisions
IN_COLLISION, TOO_CLOSE = "in collision", "closer than the margin"
COLLISION_REASONS = (IN_COLLISION, TOO_CLOSE)
