"""Global solver: particle swarm optimisation over joint space, as the paper's Algorithm 1.

The swarm is one (P, n) array drawn here; its generations run in one compiled kernel
(:func:`.kernels.swarm_run`), with no Python between particles or generations.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import kernels
from .costs import OBJECTIVES, kernel_objective
from .local import Rows


@dataclass(frozen=True)
class PsoParams:
    """Parameters of the swarm and of its objective. ``PsoParams.preset("paper")`` is the paper."""

    swarm_size: int = 50                 # particles per pose (paper: 50)
    max_generations: int = 300           # generations per pose before giving up (paper: 300)
    inertia_start: float = 1.0           # w in the first generation (paper: 1)
    inertia_step: float = 0.01           # w decrease per generation (paper: 0.01)
    # floor on w; -inf reads the paper literally: w < 0 after 101
    inertia_min: float = -math.inf
    c1: float = 2.0                      # acceleration towards each particle's own best (paper: 2)
    c2: float = 2.0                      # acceleration towards the swarm's best (paper: 2)
    random_coefficients: str = "per_joint"  # "per_joint": fresh r1, r2 ~ U[0,1] per particle and
                                         # joint each generation (eq. 1 read as standard PSO);
                                         # "scalar": one r1, r2 per generation for the whole swarm
    velocity_limit: float = 0.009        # |V_j| <= velocity_limit * (upper_j - lower_j) [rad/gen]
    desired_error: float = 0.1           # stop once the best cost is below this [cost units, ~mm].
                                         # Not in the paper: cost < 0.1 means < 0.1 mm (the cited
                                         # repeatability) and < ~1 mrad, the default success test
    # "quaternion" (eqs. 10-14), "matrix", "quaternion_invariant"
    objective: str = "quaternion"
    quaternion_conversion: str = "paper"  # "paper" (eqs. 7-9) or "shepperd" (exact at 180 deg)
    quaternion_weight: float = 200.0     # weight of |d eta| + |d eps| in the cost (paper: 200)
    matrix_weight: float = 60.0          # weight of sum |R_d - R_c| in the matrix cost (paper: 60)
    elitism: bool = True                 # put the seed (previous solution on a path) in the swarm
    seed_spread: float = 0.0             # 0: other particles uniform in the limits (paper); > 0:
                                         # Gaussian around the seed, sigma = spread * joint range
    restarts: int = 0                    # new swarms drawn when a solve ends outside tolerance
    # local solver: from the seed first, then on the swarm's best
    refine: bool = False
                                         # (not in the paper)
    starts: int = 0                      # Levenberg-Marquardt rows solved together before any
                                         # swarm, stalled rows restarting at random (0: none)
    start_iterations: int = 40           # iterations of that multi-start stage at most
    start_library: int = 0               # configurations sampled once per robot: the starts are
                                         # the ones whose poses lie nearest the target (0: random)
    start_max_step: float = 0.5          # largest joint change of one multi-start step [rad]
    memetic_every: int = 0               # every this many generations the best particles take
                                         # Levenberg-Marquardt steps (0: never, as the paper)
    memetic_elite: int = 4               # how many of the best personal bests take them
    memetic_iterations: int = 3          # local iterations per memetic step

    def __post_init__(self) -> None:
        checks = [
            (self.swarm_size >= 1, "swarm_size must be >= 1"),
            (self.max_generations >= 0, "max_generations must be >= 0"),
            (self.velocity_limit > 0, "velocity_limit must be > 0"),
            (self.desired_error >= 0, "desired_error must be >= 0"),
            (self.seed_spread >= 0, "seed_spread must be >= 0"),
            (self.restarts >= 0, "restarts must be >= 0"),
            (self.start_max_step > 0, "start_max_step must be > 0"),
            (self.starts >= 0 and self.start_iterations >= 0 and self.start_library >= 0,
             "starts, start_iterations and start_library must be >= 0"),
            (self.memetic_every >= 0 and self.memetic_elite >= 1
             and self.memetic_iterations >= 1,
             "memetic_every must be >= 0, memetic_elite and memetic_iterations >= 1"),
            (self.c1 >= 0 and self.c2 >= 0, "c1 and c2 must be >= 0"),
            (self.inertia_step >= 0, "inertia_step must be >= 0"),
            (self.quaternion_weight > 0 and self.matrix_weight > 0,
             "quaternion_weight and matrix_weight must be > 0"),
            (self.random_coefficients in ("scalar", "per_joint"),
             "random_coefficients must be 'scalar' or 'per_joint'"),
            (self.objective in OBJECTIVES, f"objective must be one of {OBJECTIVES}"),
            (self.quaternion_conversion in ("paper", "shepperd"),
             "quaternion_conversion must be 'paper' or 'shepperd'"),
        ]
        for f in dataclasses.fields(self):          # NaN passes no comparison: say so by name
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value) and not (
                    f.name == "inertia_min" and value == -math.inf):
                checks.append((False, f"{f.name} must be finite, got {value}"))
        for ok, message in checks:
            if not ok:
                raise ValueError(f"PsoParams: {message}")

    @classmethod
    def preset(cls, name: str = "default", **overrides) -> "PsoParams":
        """A named preset (``"paper"``, ``"default"``) with optional field overrides."""
        if name not in PRESETS:
            raise ValueError(f"unknown PSO preset {name!r}; presets: {', '.join(PRESETS)}")
        return dataclasses.replace(PRESETS[name], **overrides)


PRESETS: dict[str, PsoParams] = {
    # The text read literally: w = 1 - 0.01 (g - 1) with no floor (w < 0 after generation 101,
    # w < -1 from 201, where the swarm diverges to the velocity limit), the paper's quaternion
    # conversion, a uniform swarm in the limits plus the previous solution as elite particle.
    "paper": PsoParams(),
    # Ours: the local solver from the seed first (on a path it almost always succeeds, so no
    # swarm is drawn); then the multi-start stage below; else shorter swarms with w floored at 0.4
    # (it never diverges) and the
    # sign-invariant objective, each best particle polished by the local solver, and up to
    # nine new swarms while the result is outside tolerance (100 % of random reachable poses
    # solved, against 98 % with four).
    # Only if those fail: 8 Levenberg-Marquardt starts at once, taken from 2000 sampled
    # configurations whose poses lie nearest the target (most poses: 4 iterations, < 1 ms).
    "default": PsoParams(max_generations=100, inertia_min=0.4, objective="quaternion_invariant",
                         quaternion_conversion="shepperd", restarts=9, refine=True, starts=8,
                         start_library=2000, memetic_every=10),
}


@dataclass(frozen=True)
class SwarmOutcome:
    """What one swarm run found: best joints (n,) [rad], their cost, generations run, and whether
    a memetic step (or, with a region, a particle) met the solution test (the swarm then
    stopped at once; its cost is -inf)."""

    q: np.ndarray
    cost: float
    generations: int
    solved: bool = False
    region: bool = False         # the cost was the distance outside a region [m^2]

    def reason(self, desired_error: float) -> str:
        """What ended the swarm, in words (``desired_error``: the params' own)."""
        if self.region:
            return ("the swarm reached the region" if self.solved
                    else "maximum generations reached outside the region")
        return ("desired error reached" if self.cost < desired_error
                else "a memetic step met the tolerances" if self.solved
                else "maximum generations reached")


# the LM settings' columns that make the swarm's region cost: the solution test, rotation scale
# and the region (memetic and region settings must agree on them)
REGION_COLUMNS = [kernels.C_ROT_SCALE, kernels.C_POS_TOL, kernels.C_ORI_TOL,
                  kernels.C_POSITION_ONLY, *range(kernels.C_REGION, kernels.C_SIZE)]


def pso_settings(params: PsoParams) -> np.ndarray:
    """The kernel's swarm settings (kernels.P_SIZE,) from PsoParams."""
    pso = np.empty(kernels.P_SIZE)
    pso[kernels.P_W_STEP] = params.inertia_step
    pso[kernels.P_W_MIN] = params.inertia_min
    pso[kernels.P_C1], pso[kernels.P_C2] = params.c1, params.c2
    pso[kernels.P_SCALAR_R] = float(params.random_coefficients == "scalar")
    pso[kernels.P_DESIRED] = params.desired_error
    pso[kernels.P_MAX_GEN] = params.max_generations
    pso[kernels.P_MEMETIC_EVERY] = params.memetic_every
    pso[kernels.P_MEMETIC_ELITE] = params.memetic_elite
    return pso


def run_swarm(robot, target: np.ndarray, params: PsoParams, rng: np.random.Generator,
              kernel_rng: np.ndarray, seed: np.ndarray | None = None,
              deadline: float | None = None, clock: Callable[[], float] | None = None,
              memetic: np.ndarray | None = None, position_only: bool = False,
              chunk: int = 8, region: np.ndarray | None = None) -> SwarmOutcome:
    """Minimise the objective of ``params`` (position only if ``position_only``) for ``target``
    (4, 4) [m] over the robot's joints inside its limits.

    Algorithm 1: random swarm in the limits (plus the seed as an elite particle), zero velocity;
    each generation (compiled: :func:`.kernels.swarm_run`) updates velocity by eq. (1), limits
    it, moves by eq. (2), clamps to the joint limits, re-evaluates, updates personal and global
    bests, stops when the global best cost is below ``desired_error``, and lowers w by
    ``inertia_step``. The swarm is drawn from ``rng``; r1 and r2 from ``kernel_rng`` ((1,)
    uint64 state). ``deadline``: a time (``clock()`` seconds) after which no new generation
    starts (checked every ``chunk`` generations). ``memetic``: the LM settings
    (:func:`.local.lm_config`) of the memetic step, every ``memetic_every`` generations on the
    best ``memetic_elite`` personal bests; one inside tolerance stops the swarm at once.

    ``region``: LM settings (:func:`.local.lm_config`) holding a goal region
    (:func:`.local.set_region`; None: ``memetic``'s; REGION_EXACT: the exact pose, the
    paper's objective).
    Each particle's cost is then its distance outside the region, the squared weighted
    residual that LM minimises there (:func:`.kernels.region_lane_costs`: [m^2], the
    orientation weighted by the settings' rotation scale [m/rad]): the paper's objective and
    ``desired_error`` are in its own units (mm plus weighted quaternion) of an exact pose and
    do not apply. The swarm then stops when a particle (or a memetic row) is inside the
    region to the settings' tolerances, the solver's success test, and ``cost`` is -inf;
    ``position_only`` is the settings' own. ``memetic`` must hold the same region.
    """
    lower, upper = robot.lower, robot.upper
    p, n = params.swarm_size, robot.dof
    span = upper - lower
    if seed is not None and params.seed_spread > 0:
        x = np.clip(seed + rng.normal(0.0, params.seed_spread, (p, n)) * span, lower, upper)
    else:
        x = lower + rng.random((p, n)) * span
    if seed is not None and params.elitism:
        x[0] = seed
    links, prismatic = robot.kernel_args
    target = np.ascontiguousarray(target, dtype=float)
    code, conversion = kernel_objective("position" if position_only else params.objective,
                                        params.quaternion_conversion)
    weight = params.matrix_weight if params.objective == "matrix" else params.quaternion_weight
    cost = np.empty(p)
    settings = pso_settings(params)
    if region is None:
        region = memetic
    if region is not None and region[kernels.C_REGION] == kernels.REGION_EXACT:
        region = None
    if region is None:
        kernels.swarm_costs(links, prismatic, target, code, conversion, weight, x, cost)
    else:
        if memetic is not None and not np.array_equal(memetic[REGION_COLUMNS],
                                                      region[REGION_COLUMNS]):
            raise ValueError("run_swarm: memetic and region settings differ in the region, "
                             "rotation scale or tolerances")
        kernels.swarm_region_costs(links, prismatic, target, region, x, cost)
        settings[kernels.P_DESIRED] = 0.0   # no finite cost stops it: only inside (-inf)
    best_x, best_cost = x.copy(), cost
    g = int(np.argmin(best_cost))
    global_x = best_x[g].copy()
    state = np.array([0.0, params.inertia_start, best_cost[g],
                      float(best_cost[g] == -math.inf)])
    if memetic is None:
        settings[kernels.P_MEMETIC_EVERY] = 0.0
        memetic = np.zeros(kernels.C_SIZE) if region is None else region
    rows = Rows(min(params.memetic_elite, p), n)
    v = np.zeros_like(x)
    vmax = params.velocity_limit * span
    step = params.max_generations + 1 if deadline is None else chunk
    while True:
        ran = kernels.swarm_run(links, prismatic, robot.limits, target, code, conversion, weight,
                                settings, vmax, x, v, best_x, best_cost, global_x, state,
                                kernel_rng, step, memetic, rows.q, rows.tips, rows.jac, rows.err,
                                rows.scal)
        if ran < step or (deadline is not None and clock() > deadline):
            break
    return SwarmOutcome(global_x, float(state[kernels.G_COST]), int(state[kernels.G_GENERATION]),
                        bool(state[kernels.G_SOLVED]), region is not None)
