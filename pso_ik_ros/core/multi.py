"""Inverse kinematics of a kinematic tree (:class:`.tree.RobotTree`) with goals on several tips
at once (issue 24): a pose goal per tip (:class:`TipGoal`, each with a weight and optionally a
region, :class:`.pose_tolerance.PoseTolerance`) and a relative goal (:class:`RelativeGoal`: tip
b's pose in tip a's frame, a part held by both hands), solved as one problem over all the
tree's joints (the SDA20D's turntable and both arms: 15).

The search (:class:`MultiIkSolver`): compiled Levenberg-Marquardt on the stacked weighted
residuals of every goal (:func:`.kernels.multi_run`; the serial LM's residual, rotation scale,
region residual, active-set limits and damping), from the seed first (tracking a path: a seed
near its solution converges in a few steps), then from random configurations inside the
limits until every goal is met, clear of collisions with a model, or the budget ends. Units:
metres and radians.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from . import kernels
from .local import LocalParams, lm_config
from .pose_tolerance import EXACT, PoseTolerance
from .tolerances import Tolerances
from .robot import checked_seed
from .tree import RobotTree

MODES = ("speed", "distance", "manipulability", "limits")
# starts of one solve at most when it has no timeout (the seed's included)
DEFAULT_ATTEMPTS = 200
# solutions a mode other than speed compares (found within the budget; fewer at its end)
MODE_SOLUTIONS = 8
# starts per kernel call, between checks of the clock and of collisions
CHUNK = 4
# the LM of every start (LocalParams): 40 steps at most (then a random restart), steps of up
# to 0.8 rad (measured on 500 random dual targets: 0.2 rad needs 5.3 starts and 200 steps a
# solve, 0.5 rad 2.8 and 92, 0.8 rad 2.6 and 83, 1.0 rad 2.6 and 80 but slower per step)
MULTI_LOCAL = LocalParams(max_iterations=40, max_step=0.8)
# null-space descent of a mode's cost from its best solution: steps at most, first step [rad]
DESCENT_STEPS = 30
DESCENT_STEP = 0.2
# how far a target's rotation may be from orthonormal, its last row from (0, 0, 0, 1)
RIGID_TOLERANCE = 1e-6
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])
_EYE3 = np.eye(3)


def _rigid(what: str, pose) -> np.ndarray:
    """``pose`` as a contiguous (4, 4) float array; ValueError naming ``what`` unless it is a
    finite rigid transform (orthonormal rotation of determinant +1, last row (0, 0, 0, 1))."""
    try:
        t = np.array(pose, dtype=float, order="C")
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a (4, 4) homogeneous transform, got {pose!r}") from None
    if t.shape != (4, 4):
        raise ValueError(f"{what} must be a (4, 4) homogeneous transform, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{what} contains NaN or inf")
    r = t[:3, :3]
    det = (r[0, 0] * (r[1, 1] * r[2, 2] - r[1, 2] * r[2, 1])     # np.linalg.det: 10x slower
           - r[0, 1] * (r[1, 0] * r[2, 2] - r[1, 2] * r[2, 0])
           + r[0, 2] * (r[1, 0] * r[2, 1] - r[1, 1] * r[2, 0]))
    if (np.abs(t[3] - _LAST_ROW).max() > RIGID_TOLERANCE
            or np.abs(r.T @ r - _EYE3).max() > RIGID_TOLERANCE or det < 0.0):
        raise ValueError(f"{what} is not a rigid transform (its rotation must be orthonormal "
                         f"with determinant +1, its last row (0, 0, 0, 1))")
    return t


def _weight(what: str, weight) -> float:
    w = float(weight)
    if not (math.isfinite(w) and w > 0.0):
        raise ValueError(f"{what}: weight must be a finite number > 0, got {weight!r}")
    return w


@dataclass(frozen=True, eq=False)
class TipGoal:
    """Tip ``tip`` (a tip link of the tree) at ``target`` (4, 4) [m] in the base frame; its
    residual rows are ``weight`` times the serial LM's. ``tolerance``: the region about the
    target that counts as reached (None: the exact pose)."""

    tip: str
    target: np.ndarray
    weight: float = 1.0
    tolerance: PoseTolerance | None = None


@dataclass(frozen=True, eq=False)
class RelativeGoal:
    """Tip ``tip_b``'s pose in tip ``tip_a``'s frame is ``pose`` (4, 4) [m] (T_a^-1 T_b), with
    ``weight`` on its residual rows: two hands holding one part."""

    tip_a: str
    tip_b: str
    pose: np.ndarray
    weight: float = 1.0


@dataclass(frozen=True, eq=False)
class MultiGoals:
    """The goals of one solve: a pose goal per tip (each tip at most once; a tip without one
    is free) and at most one relative goal."""

    tips: tuple[TipGoal, ...] = ()
    relative: RelativeGoal | None = None


@dataclass(frozen=True)
class MultiIkResult:
    """One multi-tip solution. q (N,) [rad]: every joint of the tree, inside the limits;
    success: every goal within the solver's tolerances (and, with a collision model and
    avoidance, clearance >= collision_margin); position_errors, orientation_errors (G,) [m],
    [rad]: each tip goal's, in the goals' order (``tips`` names them; with a region: the
    distance outside it); relative_error: (position [m], angle [rad]) of tip b in tip a's
    frame against the relative goal, None without one; clearance [m] (inf unchecked);
    message: what was found, for a person; solve_time [s]; reason: what ended the search
    (``solved``, ``timeout``, ``starts``: DEFAULT_ATTEMPTS without a timeout); mode, and
    goal_cost: the mode's cost of q, lower is better (``distance``: ||q - seed|| [rad],
    ``manipulability``: -sum over tips of sqrt(det(J_k J_k^T)), ``limits``: -the smallest
    joint margin as a fraction of its range, ``speed``: 0)."""

    q: np.ndarray
    success: bool
    position_errors: np.ndarray
    orientation_errors: np.ndarray
    relative_error: tuple[float, float] | None
    clearance: float
    message: str
    solve_time: float
    reason: str
    mode: str = "speed"
    goal_cost: float = 0.0
    tips: tuple[str, ...] = field(default=())


@dataclass(frozen=True, eq=False)
class PackedGoals:
    """Goals checked by ``owner``'s :meth:`MultiIkSolver.pack`, as the kernel takes them (see
    :mod:`.kernels.multi`); its solve, solve_many and errors take them for a MultiGoals and skip
    the checks (a path's points packed once). ``far``: why a tip goal is out of reach, or ''."""

    goal_tip: np.ndarray
    targets: np.ndarray
    goal_cfg: np.ndarray
    weights: np.ndarray
    relative: np.ndarray
    rel_pose: np.ndarray
    names: tuple[str, ...]
    far: str = ""
    owner: object = None


class MultiIkSolver:
    """IK of a :class:`.tree.RobotTree` with goals on several tips (see the module).

    ``position_tolerance`` [m] and ``orientation_tolerance`` [rad]: every goal's solution test
    (the relative goal's too). ``rng``: seed or ``numpy.random.Generator`` (the restarts repeat
    for a given one). ``timeout`` [s]: the budget of one solve (None: DEFAULT_ATTEMPTS starts at
    most). ``collision``: any object with ``clearance(Q (P, N)) -> (clearance (P,) [m],
    closest (P,))`` and ``describe(q) -> str``; with it (and a solve's ``avoid_collisions``)
    an answer must keep ``collision_margin`` [m]: one that collides is not a success, the
    search goes on. ``local``: the LM of every start (its ``max_iterations``: the steps of
    one start; None: MULTI_LOCAL).
    """

    def __init__(self, tree: RobotTree, rng=None, *, position_tolerance: float = 1e-6,
                 orientation_tolerance: float = 1e-5, timeout: float | None = None,
                 collision=None, collision_margin: float = 0.01,
                 local: LocalParams | None = None):
        if not isinstance(tree, RobotTree):
            raise ValueError(f"MultiIkSolver: tree must be a RobotTree, got {type(tree).__name__}")
        if timeout is not None and not timeout > 0:
            raise ValueError(f"MultiIkSolver: timeout must be > 0 s, or None, got {timeout!r}")
        if not (math.isfinite(collision_margin) and collision_margin >= 0):
            raise ValueError(f"MultiIkSolver: collision_margin must be a finite number >= 0 "
                             f"[m], got {collision_margin!r}")
        self.tree = tree
        self.tolerances = Tolerances(position_tolerance, orientation_tolerance)
        self.timeout = timeout
        self.collision = collision
        self.collision_margin = float(collision_margin)
        self.local = local if local is not None else MULTI_LOCAL
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.kernel_rng = np.array([self.rng.integers(2 ** 63)], dtype=np.uint64)
        self._cfg = lm_config(self.local, self.tolerances)
        self._region_cfg: dict[PoseTolerance, np.ndarray] = {EXACT: self._cfg}
        # tips by name; the kernel's scratch per goal count (one solve at a time, as kernel_rng)
        self._tips = {name: k for k, name in enumerate(tree.tip_names)}
        self._scratch: dict[int, tuple] = {}

    # ------------------------------------------------------------------ checks

    def _goal_cfg(self, tolerance: PoseTolerance | None) -> np.ndarray:
        region = EXACT if tolerance is None or tolerance.exact else tolerance
        cfg = self._region_cfg.get(region)
        if cfg is None:
            cfg = lm_config(self.local, self.tolerances, region=region)
            self._region_cfg[region] = cfg
        return cfg

    def pack(self, goals: MultiGoals) -> PackedGoals:
        """The goals checked and packed for the kernel; ValueError naming a bad one (an
        unknown tip, a tip listed twice, a NaN or non-rigid target, a bad weight or
        tolerance, no goal at all). A PackedGoals of this solver is answered as it is."""
        if isinstance(goals, PackedGoals) and goals.owner is self:
            return goals
        if not isinstance(goals, MultiGoals):
            raise ValueError(f"goals must be a MultiGoals, got {type(goals).__name__}")
        tips = tuple(goals.tips)
        if not tips and goals.relative is None:
            raise ValueError("goals: no tip goal and no relative goal: nothing to solve")
        seen: list[str] = []
        count = len(tips)
        goal_tip = np.empty(count, dtype=np.int64)
        targets = np.empty((count, 4, 4))
        goal_cfg = np.empty((count, kernels.C_SIZE))
        weights = np.ones(count + 1)
        for g, goal in enumerate(tips):
            if not isinstance(goal, TipGoal):
                raise ValueError(f"goals.tips[{g}] must be a TipGoal, got "
                                 f"{type(goal).__name__}")
            if goal.tip in seen:
                raise ValueError(f"goals: tip {goal.tip!r} is listed twice")
            seen.append(goal.tip)
            goal_tip[g] = self._tip_index(goal.tip)
            targets[g] = _rigid(f"target of tip {goal.tip!r}", goal.target)
            weights[g] = _weight(f"goal of tip {goal.tip!r}", goal.weight)
            if goal.tolerance is not None and not isinstance(goal.tolerance, PoseTolerance):
                raise ValueError(f"tolerance of tip {goal.tip!r} must be a PoseTolerance or "
                                 f"None, got {goal.tolerance!r}")
            goal_cfg[g] = self._goal_cfg(goal.tolerance)
        relative = np.zeros(3, dtype=np.int64)
        rel_pose = np.eye(4)
        rel = goals.relative
        if rel is not None:
            if not isinstance(rel, RelativeGoal):
                raise ValueError(f"goals.relative must be a RelativeGoal or None, got "
                                 f"{type(rel).__name__}")
            if rel.tip_a == rel.tip_b:
                raise ValueError(f"relative goal: tip_a and tip_b are both {rel.tip_a!r}")
            relative[:] = (1, self._tip_index(rel.tip_a), self._tip_index(rel.tip_b))
            rel_pose = _rigid(f"relative pose of {rel.tip_b!r} in {rel.tip_a!r}", rel.pose)
            weights[count] = _weight("relative goal", rel.weight)
        far = self._out_of_reach(goals, goal_tip, targets)
        return PackedGoals(goal_tip, targets, goal_cfg, weights, relative, rel_pose, tuple(seen),
                           far, self)

    def _tip_index(self, name: str) -> int:
        k = self._tips.get(name)
        return self.tree.tip_index(name) if k is None else k   # unknown: the tree's error

    def check_seed(self, seed) -> np.ndarray | None:
        """The seed as a (N,) float array inside the limits, or None; ValueError saying what is
        wrong with it."""
        return checked_seed(seed, self.tree)

    # ------------------------------------------------------------------ solving

    def solve(self, goals: MultiGoals, seed=None, timeout: float | None = None,
              mode: str = "speed", avoid_collisions: bool = True) -> MultiIkResult:
        """Joints that meet every goal: LM from ``seed`` (N,) [rad] first, then from random
        starts. ``mode``: ``speed`` answers the first solution; ``distance`` (nearest the
        seed, or mid-range without one), ``manipulability`` and ``limits`` the best of up to
        MODE_SOLUTIONS solutions found within the budget. ``timeout`` [s] overrides the
        solver's. Without a solution: the closest configuration found, ``success`` false.
        ``goals``: a MultiGoals, or this solver's :meth:`pack` of one (checked once: a path's
        points solved many times). ValueError naming a bad goal, seed or mode."""
        return self.solve_many(goals, 1, seed, timeout, mode=mode,
                               avoid_collisions=avoid_collisions, distinct=0.0)[0]

    def solve_many(self, goals: MultiGoals, count: int, seed=None,
                   timeout: float | None = None, mode: str = "speed",
                   avoid_collisions: bool = True, distinct: float = 0.5
                   ) -> list[MultiIkResult]:
        """Up to ``count`` solutions, each pair at least ``distinct`` [rad] apart (max over
        joints), best first by the mode's goal cost (``speed``: in the order found, the seed's
        first); the search stops when ``count`` are found (other modes: at least
        MODE_SOLUTIONS) or the budget ends. None found: the one closest result."""
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r} (modes: {', '.join(MODES)})")
        if isinstance(count, bool) or not (isinstance(count, int) and count >= 1):
            raise ValueError(f"count must be an integer >= 1, got {count!r}")
        if not (math.isfinite(distinct) and distinct >= 0):
            raise ValueError(f"distinct must be a finite number >= 0 [rad], got {distinct!r}")
        if timeout is not None and not timeout > 0:
            raise ValueError(f"timeout must be > 0 s, or None, got {timeout!r}")
        start = time.perf_counter()
        packed = self.pack(goals)
        seed = self.check_seed(seed)
        budget = self.timeout if timeout is None else timeout
        deadline = None if budget is None else start + budget
        model = self.collision if avoid_collisions else None
        ref = self.tree.mid if seed is None else seed
        far = packed.far
        if far:
            q = ref.copy()
            return [self._result(packed, q, False, self._clearance(model, q), far,
                                 "out of reach", mode, ref, start)]
        wanted = count if mode == "speed" else max(count, MODE_SOLUTIONS)
        found, colliding, best_q, reason = self._search(packed, seed, deadline, model, wanted,
                                                        distinct)
        if not found:
            q = colliding[0] if colliding else best_q
            clear = colliding[1] if colliding else self._clearance(model, q)
            why = f"no solution ({reason})"
            if colliding:
                why = (f"every solution found collides ({reason}); closest: "
                       f"{model.describe(q)}, clearance {clear:.4g} m")
            return [self._result(packed, q, False, clear, why, reason, mode, ref, start)]
        if mode != "speed":
            found.sort(key=lambda item: self.goal_cost(mode, item[0], ref))
            found[0] = self._descend(packed, mode, ref, *found[0], model, deadline)
        chosen: list[tuple[np.ndarray, float]] = []
        for q, clear in found:
            if all(np.max(np.abs(q - other)) >= distinct for other, _ in chosen):
                chosen.append((q, clear))
            if len(chosen) == count:
                break
        what = f"{len(found)} solution{'s' if len(found) > 1 else ''} found ({reason})"
        return [self._result(packed, q, True, clear, what, reason, mode, ref, start)
                for q, clear in chosen]

    def _out_of_reach(self, goals: MultiGoals, goal_tip: np.ndarray,
                      targets: np.ndarray) -> str:
        """Why a tip goal cannot be reached (its target, less its region's box, farther from
        the base origin than the tip's reach, :attr:`.robot.Robot.max_reach`), or ''."""
        for goal, k, target in zip(goals.tips, goal_tip, targets):
            tip = self.tree.tips[k]
            region = EXACT if goal.tolerance is None else goal.tolerance
            distance = float(np.linalg.norm(target[:3, 3]))
            if distance - region.reach > tip.max_reach + self.tolerances.position:
                return (f"out of reach: the target of tip {goal.tip!r} is {distance:.6g} m from "
                        f"the base origin, the tip reaches at most {tip.max_reach:.6g} m")
        return ""

    def solve_path(self, goals: list[MultiGoals], seed=None, timeout: float | None = None,
                   avoid_collisions: bool = True) -> list[MultiIkResult]:
        """One ``speed`` solve per goal of a path, each seeded with the previous answer (the
        first with ``seed``): a tracked pose converges from its seed in a few LM steps."""
        results = []
        for g in goals:
            results.append(self.solve(g, seed, timeout, avoid_collisions=avoid_collisions))
            seed = results[-1].q
        return results

    def _search(self, packed: PackedGoals, seed, deadline, model, wanted: int, distinct: float):
        """The starts, in chunks of CHUNK per kernel call. Returns (solutions: [(q, clearance)]
        in the order found, clear of collisions with a model; the first colliding solution
        (q, clearance) or None; the lowest-cost configuration seen; what ended the search)."""
        tree = self.tree
        q = self.tree.mid.copy() if seed is None else seed.copy()
        best_q = q.copy()
        errors = np.empty((len(packed.names) + 1, 2))
        state = np.zeros(kernels.MU_SIZE)
        state[kernels.MU_BEST_COST] = np.inf
        found: list[tuple[np.ndarray, float]] = []
        colliding = None
        random_first = seed is None
        args = (tree.kernel_args, tree.limits, packed.goal_tip, packed.targets, packed.goal_cfg,
                packed.weights, packed.relative, packed.rel_pose, self._cfg)
        reason = "starts"
        while state[kernels.MU_ATTEMPTS] < DEFAULT_ATTEMPTS or deadline is not None:
            chunk = CHUNK if deadline is not None else int(
                min(CHUNK, DEFAULT_ATTEMPTS - state[kernels.MU_ATTEMPTS]))
            answer = kernels.multi_run(*args, q, best_q, errors, state, self.kernel_rng,
                                       np.int64(chunk), np.bool_(random_first))
            random_first = True
            if answer >= 0:
                clear = self._clearance(model, q)
                if clear >= self.collision_margin or model is None:
                    if all(np.max(np.abs(q - other)) >= max(distinct, 1e-6)
                           for other, _ in found):
                        found.append((q.copy(), clear))
                    if len(found) >= wanted:
                        reason = "solved"
                        break
                elif colliding is None:
                    colliding = (q.copy(), clear)
            if deadline is not None and time.perf_counter() > deadline:
                reason = "timeout"
                break
        return found, colliding, best_q, reason

    def _descend(self, packed: PackedGoals, mode: str, ref, q, clear, model, deadline):
        """Null-space descent of the mode's cost from solution q (N,): a step down its gradient
        (forward differences) projected onto the null space of the goals' stacked weighted
        Jacobian (with a region, its projected rows: the region's freedom is used), then LM
        back onto the goals from there (one start); kept if it is solved, clear and cheaper,
        the step grown x1.5, else halved. Returns the best (q, clearance)."""
        tree, count = self.tree, len(packed.names)
        scratch = kernels.multi_scratch(len(tree.tips), tree.dof, count)
        errors, state = np.empty((count + 1, 2)), np.zeros(kernels.MU_SIZE)
        spare = np.empty(tree.dof)
        args = (tree.kernel_args, tree.limits, packed.goal_tip, packed.targets, packed.goal_cfg,
                packed.weights, packed.relative, packed.rel_pose, self._cfg)
        h, step = 1e-6, DESCENT_STEP
        cost = self.goal_cost(mode, q, ref)
        for _ in range(DESCENT_STEPS):
            if step < 1e-4 or (deadline is not None and time.perf_counter() > deadline):
                break
            probe = q + h * np.vstack([np.zeros(tree.dof), np.eye(tree.dof)])
            costs = self.goal_costs(mode, probe, ref)
            g = (costs[1:] - costs[0]) / h
            _, m, _ = kernels.multi_evaluate(*args[:1], *args[2:], q, errors, scratch)
            jw = scratch[4][:m]
            g = g - jw.T @ np.linalg.solve(jw @ jw.T + 1e-9 * np.eye(m), jw @ g)
            largest = np.max(np.abs(g))
            if largest < 1e-9:
                break
            cand = np.clip(q - step * g / largest, tree.lower, tree.upper)
            state[kernels.MU_BEST_COST] = np.inf
            solved = kernels.multi_run(*args, cand, spare, errors, state, self.kernel_rng,
                                       np.int64(1), np.bool_(False)) >= 0
            c_clear = self._clearance(model, cand) if solved else -math.inf
            c_cost = self.goal_cost(mode, cand, ref) if solved else math.inf
            if solved and (model is None or c_clear >= self.collision_margin) and c_cost < cost:
                q, clear, cost, step = cand, c_clear, c_cost, step * 1.5
            else:
                step *= 0.5
        return q, clear

    def _clearance(self, model, q: np.ndarray) -> float:
        """The clearance [m] of q (N,) by ``model`` (inf without one)."""
        if model is None:
            return math.inf
        clearance, _ = model.clearance(q[None])
        return float(clearance[0])

    # ------------------------------------------------------------------ answers

    def goal_cost(self, mode: str, q: np.ndarray, ref: np.ndarray) -> float:
        """The mode's cost of q (N,), lower is better (see :class:`MultiIkResult`)."""
        return float(self.goal_costs(mode, np.asarray(q, dtype=float)[None], ref)[0])

    def goal_costs(self, mode: str, q: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """The mode's cost of configurations q (P, N) -> (P,); ``ref`` (N,): the distance's
        reference [rad]."""
        tree = self.tree
        if mode == "distance":
            return np.linalg.norm(q - ref, axis=1)
        if mode == "limits":
            span = tree.upper - tree.lower
            return -np.min(np.minimum(q - tree.lower, tree.upper - q) / span, axis=1)
        if mode == "manipulability":
            _, jac = tree.fk_and_jacobian(q)                    # (P, T, 6, N)
            det = np.linalg.det(jac @ np.swapaxes(jac, -1, -2))
            return -np.sqrt(np.maximum(det, 0.0)).sum(axis=1)
        return np.zeros(len(q))

    def errors(self, goals: MultiGoals, q) -> tuple[np.ndarray, np.ndarray,
                                                    tuple[float, float] | None]:
        """Each tip goal's (position [m], angle [rad]) errors at q (N,) of ``goals`` (or their
        PackedGoals), and the relative goal's (None without one), by the kernel's residual."""
        return self._errors(self.pack(goals), np.asarray(q, dtype=float))

    def _scratch_of(self, count: int) -> tuple:
        """The kernel's scratch for ``count`` tip goals (made once per count)."""
        scratch = self._scratch.get(count)
        if scratch is None:
            scratch = kernels.multi_scratch(len(self.tree.tips), self.tree.dof, count)
            self._scratch[count] = scratch
        return scratch

    def _errors(self, packed: PackedGoals, q: np.ndarray):
        count = len(packed.names)
        errors = np.empty((count + 1, 2))
        kernels.multi_evaluate(self.tree.kernel_args, packed.goal_tip, packed.targets,
                               packed.goal_cfg, packed.weights, packed.relative,
                               packed.rel_pose, self._cfg, np.ascontiguousarray(q), errors,
                               self._scratch_of(count))
        rel = (float(errors[count, 0]), float(errors[count, 1])) if packed.relative[0] else None
        return errors[:count, 0].copy(), errors[:count, 1].copy(), rel

    def _result(self, packed, q, success, clear, what, reason, mode, ref, start):
        position, angle, rel = self._errors(packed, q)
        parts = [f"{name}: {p:.3g} m, {a:.3g} rad" for name, p, a in
                 zip(packed.names, position, angle)]
        if rel is not None:
            parts.append(f"relative: {rel[0]:.3g} m, {rel[1]:.3g} rad")
        message = f"{what}; " + "; ".join(parts)
        if math.isfinite(clear):
            message += f"; clearance {clear:.4g} m"
        return MultiIkResult(q.copy(), bool(success), position, angle, rel, clear, message,
                             time.perf_counter() - start, reason, mode,
                             self.goal_cost(mode, q, ref), packed.names)
