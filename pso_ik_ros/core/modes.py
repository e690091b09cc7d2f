"""Redundancy resolution: which of a redundant arm's many solutions a solve returns.

A 7- or 8-joint arm reaches most poses along a whole self-motion manifold (one or two
dimensions), often in several families (elbow up or down, wrist flipped). ``speed`` returns the
first solution within tolerance. The other modes search that solution set for the best one by
a weighted cost of named goals (:class:`Goals`; one entry each in :data:`.kernels.GOALS`,
their cost built by :func:`.costs.make_goal_cost`, as pick_ik weighs its goals), until the
budget ends:

- ``distance``: the smallest ||q - seed||_2 (TRAC-IK's Distance);
- ``manipulability``: the largest sqrt(det(J J^T)) (Yoshikawa; TRAC-IK's Manip1);
- ``limits``: the largest joint-limit margin, min over joints of the distance to the nearer
  limit / range (bio_ik's and pick_ik's "avoid joint limits").

The pose stays a constraint: every candidate is inside the solver's tolerances. The search is a
swarm over the solution set (:func:`.kernels.modes_run`): particles move by PSO, are projected
back onto the set by Levenberg-Marquardt (the memetic step), then take null-space steps down
the cost's gradient (the planner's self-motion), each projected again.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
import time
from dataclasses import dataclass

import numpy as np

from . import kernels
from .costs import GOAL_NAMES, GOALS, goal_weights, make_goal_cost
from .collision import NO_COLLISION
from .local import LocalParams, Rows, lm_config
from .pose_tolerance import EXACT, PoseTolerance
from .tolerances import Tolerances

# the penalty's slope below the collision margin [cost / m], on top of kernels.COLLISION_OFFSET
COLLISION_SLOPE = 100.0


class _GoalWeights:
    """What :class:`Goals` does with its weights; its fields come from :data:`.kernels.GOALS`."""

    def __post_init__(self) -> None:
        for name, value in self.by_name().items():
            if isinstance(value, bool) or not (isinstance(value, numbers.Real)
                                               and math.isfinite(value) and value >= 0):
                raise ValueError(f"Goals: {name} weight must be a finite number >= 0, "
                                 f"got {value!r}")

    @classmethod
    def of(cls, mode: "str | Goals") -> "Goals":
        """The goals of a mode name (one of :data:`MODES`) or the goals given; ValueError
        naming an unknown mode."""
        if isinstance(mode, cls):
            return mode
        if not isinstance(mode, str) or mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; modes: {', '.join(MODES)}")
        return MODES[mode]

    def by_name(self) -> dict[str, float]:
        """{goal name: weight}, every goal."""
        return {name: getattr(self, name) for name in GOAL_NAMES}

    @property
    def weights(self) -> np.ndarray:
        """(len(GOALS),) float64, the kernels' order."""
        return goal_weights(self.by_name())

    def cost_fn(self, robot, ref: np.ndarray, position_only: bool = False):
        """The weighted cost: joints (B, n) [rad] -> (B,) (:func:`.costs.make_goal_cost`)."""
        return make_goal_cost(robot, self.by_name(), ref, position_only)

    @property
    def searches(self) -> bool:
        """Whether any goal has weight (else the first solution is the answer)."""
        return any(weight > 0 for weight in self.by_name().values())

    @property
    def name(self) -> str:
        """The mode's name, or ``custom(distance=..., ...)`` for other weights."""
        for name, goals in MODES.items():
            if goals == self:
                return name
        weights = ", ".join(f"{goal}={weight:g}" for goal, weight in self.by_name().items()
                            if weight > 0)
        return f"custom({weights})"


# one weight field per goal of kernels.GOALS, in its order, each 0 by default
Goals = dataclasses.make_dataclass(
    "Goals", [(goal.name, float, dataclasses.field(default=0.0)) for goal in GOALS],
    bases=(_GoalWeights,), namespace={"__module__": __name__}, frozen=True)
Goals.__doc__ = ("Weights >= 0 of the joint goals a mode minimises (all 0: ``speed``, no "
                 "search), one field per goal:\n\n"
                 + "\n".join(f"- {goal.name}: weight of {goal.meaning}" for goal in GOALS))

MODES: dict[str, Goals] = {
    "speed": Goals(),
    "distance": Goals(distance=1.0),
    "manipulability": Goals(manipulability=1.0),
    "limits": Goals(limits=1.0),
}


@dataclass(frozen=True)
class SearchParams:
    """Parameters of the search over the solution set (:func:`search`)."""

    particles: int = 10                  # particles of the swarm over the solution set
    max_generations: int = 40            # generations when a solve has no timeout
    inertia: float = 0.5                 # w of eq. (1), constant
    c1: float = 1.5                      # acceleration towards each particle's own best
    c2: float = 1.0                      # acceleration towards the swarm's best
    velocity_limit: float = 0.15         # |V_j| <= velocity_limit * range_j [rad/generation]
    swarm: bool = True                   # False: no PSO moves, each starting particle only
                                         # descends (measures what the swarm adds)
    projection_iterations: int = 10      # LM steps projecting a moved particle onto the set
    first_iterations: int = 40           # LM steps projecting the starting particles
    near_ref: float = 0.3                # particles drawn around ref, as a fraction of the swarm
    ref_spread: float = 0.3              # their spread about ref [rad], Gaussian per joint
    descent_steps: int = 3               # null-space steps per particle and generation
    descent_iterations: int = 4          # LM steps projecting each null-space step
    step_max: float = 0.4                # largest null-space step [rad] (max over joints)
    step_min: float = 2e-3               # smallest one: below it a particle stops descending

    def __post_init__(self) -> None:
        if not (self.particles >= 1 and self.max_generations >= 1
                and self.projection_iterations >= 1 and self.first_iterations >= 1
                and 0 <= self.near_ref <= 1 and self.ref_spread >= 0 and self.descent_steps >= 0
                and self.descent_iterations >= 1):
            raise ValueError("SearchParams: particles, max_generations, projection_iterations, "
                             "first_iterations, descent_iterations >= 1, descent_steps >= 0, "
                             "0 <= near_ref <= 1, ref_spread >= 0")
        if not (self.inertia >= 0 and self.c1 >= 0 and self.c2 >= 0
                and self.velocity_limit > 0 and 0 < self.step_min <= self.step_max):
            raise ValueError("SearchParams: inertia, c1, c2 >= 0, velocity_limit > 0, "
                             "0 < step_min <= step_max")


@dataclass(frozen=True)
class Candidates:
    """What a search found: solutions q (k, n) [rad], all inside tolerance, with their costs
    (k,), sorted best first (cost, then order found); generations run."""

    q: np.ndarray
    cost: np.ndarray
    generations: int

    def distinct(self, count: int, spacing: float) -> np.ndarray:
        """Indices of up to ``count`` candidates, best first, each at least ``spacing`` [rad]
        (max over joints) from every one taken before it."""
        return distinct_rows(self.q, count, spacing)


def distinct_rows(q: np.ndarray, count: int, spacing: float) -> np.ndarray:
    """Indices of up to ``count`` rows of q (K, n), in order, each at least ``spacing`` [rad]
    (max over joints) from every row taken before it."""
    taken: list[int] = []
    nearest = np.full(len(q), np.inf)            # each row's distance to those taken
    for i in range(len(q)):
        if len(taken) == count:
            break
        if nearest[i] >= spacing:
            taken.append(i)
            nearest = np.minimum(nearest, np.max(np.abs(q - q[i]), axis=1))
    return np.array(taken, dtype=int)


def search(robot, target: np.ndarray, first: np.ndarray, goals: Goals,
           ref: np.ndarray, deadline: float | None, params: SearchParams, *,
           local: LocalParams, tolerances: Tolerances, rng: np.random.Generator,
           kernel_rng: np.ndarray, starts, count: int = 1, spacing: float = 0.0,
           generations: int | None = None, collision=None, margin: float = 0.0,
           region: PoseTolerance = EXACT) -> Candidates:
    """Search the solution set of ``target`` (4, 4) [m] from the first solution ``first`` (n,)
    for the lowest weighted cost of ``goals`` (``ref`` (n,): the distance's reference)
    until ``deadline`` (perf_counter seconds; None: ``params.max_generations``): a generation
    starts only if one as long as the last still ends before it. The swarm starts at
    ``first``, around ``ref`` (drawn from ``rng``) and at cold starts, ``starts(target, count)``
    -> (count, n) (:meth:`.IkSolver.starts`); every particle is projected onto the set within
    ``tolerances`` by Levenberg-Marquardt with ``local``'s settings; ``kernel_rng``: the
    kernels' (1,) uint64 generator state. :meth:`.IkSolver.search_solutions` passes a solver's.
    With no cost (``speed``) it ends once ``count`` solutions ``spacing`` apart are found.
    ``generations``: exactly that many (the deadline still ends it first, if it comes first).
    ``collision``: a :class:`.collision.CollisionModel`; then a candidate must be ``margin``
    [m] clear, and the swarm's cost carries a penalty below it (:func:`.kernels.modes_run`).
    ``region``: the solution set is the poses inside that region about the target (its
    freedom is the search's too)."""
    p, n = params.particles, robot.dof
    x = np.empty((p, n))
    x[0] = first
    near = min(p - 1, round(params.near_ref * p))
    if near:
        x[1] = ref
        noise = rng.normal(0.0, params.ref_spread, (near - 1, n))
        x[2:near + 1] = np.clip(ref + noise, robot.lower, robot.upper)
    if p > near + 1:
        x[near + 1:] = starts(target, p - near - 1)
    target = np.ascontiguousarray(target, dtype=float)
    cfg = lm_config(dataclasses.replace(local, max_iterations=params.projection_iterations),
                    tolerances, region=region)
    descent_cfg = lm_config(dataclasses.replace(local,
                                                max_iterations=params.descent_iterations),
                            tolerances, region=region)
    settings = np.empty(kernels.M_SIZE)
    settings[kernels.M_INERTIA] = params.inertia
    settings[kernels.M_C1], settings[kernels.M_C2] = params.c1, params.c2
    settings[kernels.M_MOVE] = float(params.swarm)
    settings[kernels.M_DESCENT_STEPS] = params.descent_steps
    settings[kernels.M_STEP_MIN], settings[kernels.M_STEP_MAX] = params.step_min, params.step_max
    settings[kernels.M_FIRST_ITER] = params.first_iterations
    vmax = params.velocity_limit * (robot.upper - robot.lower)
    v = np.zeros((p, n))
    best_x, best_f = x.copy(), np.full(p, np.inf)
    global_x = first.copy()
    state = np.array([0.0, np.inf])
    step = np.full(p, params.step_max)
    f_now = np.empty(p)
    rows, one = Rows(p, n), Rows(1, n)
    swarm = (x, v, best_x, best_f, global_x, state, step, f_now)     # kernels.SW_* order
    links, prismatic = robot.kernel_args
    weights = goals.weights
    ref = np.ascontiguousarray(ref, dtype=float)
    pack = collision.kernel_args if collision is not None else NO_COLLISION
    cset = np.empty(kernels.K_SIZE)
    cset[kernels.K_MARGIN], cset[kernels.K_WEIGHT] = margin, COLLISION_SLOPE
    clear_now = np.empty(p)
    found_q, found_f = [], []
    generations, cap = 0, generations
    last = 0.0                      # the last generation's duration [s]
    while deadline is None or time.perf_counter() + last < deadline:   # no overrun by one more
        began = time.perf_counter()
        kernels.modes_run(links, prismatic, robot.limits, target, cfg, descent_cfg, weights,
                          ref, settings, vmax, swarm, kernel_rng, 1, rows.kernel_args,
                          one.kernel_args, pack, cset, clear_now)
        last = time.perf_counter() - began
        generations += 1
        inside = (f_now < np.inf) & (clear_now >= margin)
        if inside.any():
            found_q.append(x[inside].copy())
            found_f.append(f_now[inside].copy())
        if generations >= (params.max_generations if cap is None else cap) and (
                deadline is None or cap is not None):
            break
        if not goals.searches and found_q:
            so_far = _sorted(found_q, found_f, generations)
            if len(so_far.distinct(count, spacing)) >= count:
                break
    return _sorted(found_q, found_f, generations)


def _sorted(found_q, found_f, generations) -> Candidates:
    if not found_q:
        return Candidates(np.zeros((0, 0)), np.zeros(0), generations)
    q, f = np.concatenate(found_q), np.concatenate(found_f)
    order = np.argsort(f, kind="stable")
    return Candidates(q[order], f[order], generations)
