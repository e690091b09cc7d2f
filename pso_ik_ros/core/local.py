"""Local solver: damped least squares (Levenberg-Marquardt) on the pose error, inside the limits.

Not in the paper. The default preset uses it on the seed and many library starts in one batch
(every solve), on the swarm's best particles (the memetic step, pick_ik's gradient-then-memetic)
and to polish each swarm's best; the planner tracks a path's branches with it. The arithmetic
is one compiled kernel (:func:`.kernels.lm_run`); this module holds its settings
(:func:`lm_config`), its state and the one way to run it (:meth:`Rows.run`).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from . import kernels
from .pose_tolerance import EXACT, PoseTolerance
from .tolerances import Tolerances


@dataclass(frozen=True)
class LocalParams:
    """Parameters of the damped-least-squares polish."""

    max_iterations: int = 25         # Jacobian steps per row and call
    damping: float = 1e-2            # initial lambda of (J J^T + lambda^2 I) [m or rad]
    max_step: float = 0.2            # largest joint change per step [rad]
    rotation_scale: float = 0.5      # metres per radian of orientation error in the residual

    def __post_init__(self) -> None:
        if self.max_iterations < 0 or self.damping <= 0 or self.max_step <= 0 \
                or self.rotation_scale <= 0:
            raise ValueError("LocalParams: max_iterations >= 0, damping, max_step and "
                             "rotation_scale > 0")


def lm_config(params: LocalParams, tolerances: Tolerances, restart: bool = False,
              region: PoseTolerance = EXACT) -> np.ndarray:
    """The kernels' LM settings (kernels.C_SIZE,) from LocalParams and the solution test
    (``restart``: a row that stalls restarts from random joints); ``region``: the goal region
    about the target (:func:`set_region`)."""
    cfg = np.zeros(kernels.C_SIZE)
    set_region(cfg, region)
    cfg[kernels.C_DAMPING] = params.damping
    cfg[kernels.C_MAX_STEP] = params.max_step
    cfg[kernels.C_ROT_SCALE] = params.rotation_scale
    cfg[kernels.C_POS_TOL] = tolerances.position
    cfg[kernels.C_ORI_TOL] = tolerances.orientation
    cfg[kernels.C_POSITION_ONLY] = float(tolerances.position_only)
    cfg[kernels.C_RESTART] = float(restart)
    cfg[kernels.C_MAX_ITER] = params.max_iterations
    return cfg


def set_region(cfg: np.ndarray, region: PoseTolerance) -> None:
    """Write the goal region into LM settings ``cfg`` in place: EXACT is kernels.REGION_EXACT
    (the residual to the exact pose, the kernels' original path); any other makes every row's
    residual, errors (S_POSITION [m], S_ANGLE [rad]) and solved flag the distance outside the
    region (:func:`.kernels.region_residual`), the tolerances then applying to that distance."""
    cfg[kernels.C_REGION:kernels.C_CONE + 1] = _region_columns(region)


@functools.lru_cache(maxsize=64)
def _region_columns(region: PoseTolerance) -> np.ndarray:
    """cfg[C_REGION .. C_CONE] of a region (a solver writes them every solve: computed once)."""
    columns = np.zeros(kernels.C_CONE + 1 - kernels.C_REGION)
    if region.exact:
        columns[0] = kernels.REGION_EXACT
    else:
        columns[0] = kernels.REGION_CONE if region.cone > 0.0 else kernels.REGION_BOUNDS
        columns[kernels.C_BOX - kernels.C_REGION:][:3] = region.position
        columns[kernels.C_ROT_BOUND - kernels.C_REGION:][:3] = region.rotation
        columns[kernels.C_CONE - kernels.C_REGION] = region.cone
    columns.flags.writeable = False
    return columns


def region_errors(target: np.ndarray, pose: np.ndarray, region: PoseTolerance
                  ) -> tuple[float, float]:
    """The distance [m] of ``pose`` (4, 4) outside ``region``'s box about ``target`` (4, 4),
    and its distance [rad] outside the orientation bounds (or the cone) (the kernels'
    :func:`.kernels.region_residual`)."""
    cfg = np.zeros(kernels.C_SIZE)
    set_region(cfg, region)
    _, position, angle = kernels.region_residual(
        np.ascontiguousarray(target, dtype=float), np.ascontiguousarray(pose, dtype=float),
        cfg, 1.0, np.bool_(False), np.empty(6), np.empty((2, 3, 3)))
    return float(position), float(angle)


# a generator state for runs that never restart (the kernel draws only to restart a row)
NO_RESTARTS = np.zeros(1, np.uint64)
# row iterations of one kernel call when a deadline is checked between calls (about 0.1 ms)
LM_CHUNK = 64


class Rows:
    """The state of k Levenberg-Marquardt rows for the kernels: q (k, n) [rad], tips (k, 3, 4)
    [m], jac (k, 6, n), err (k, 6) weighted residuals, scal (k, kernels.S_SIZE)."""

    __slots__ = ("q", "tips", "jac", "err", "scal", "_robot", "_chain")

    def __init__(self, k: int, n: int):
        self.q, self.tips = np.empty((k, n)), np.empty((k, 3, 4))
        self.jac, self.err = np.empty((k, 6, n)), np.empty((k, 6))
        self.scal = np.empty((k, kernels.S_SIZE))
        self._robot = self._chain = None

    @property
    def kernel_args(self) -> tuple:
        """(q, tips, jac, err, scal): the rows as one kernel argument, the kernels.WS_Q ..
        WS_SCAL order (:func:`.kernels.modes_run`)."""
        return self.q, self.tips, self.jac, self.err, self.scal

    def _bind(self, robot) -> None:
        """Look up ``robot``'s (links, prismatic, limits) for the kernels once per robot, not
        per call: a tracked pose costs little more than its LM steps."""
        self._robot, self._chain = robot, (*robot.kernel_args, robot.limits)

    def init(self, robot, target, cfg, first: int, count: int, known: bool = False) -> None:
        """FK, Jacobians and residuals of rows first .. first + count (``known``: tips and jac
        are filled in already)."""
        if robot is not self._robot:
            self._bind(robot)
        links, prismatic, _ = self._chain
        kernels.lm_init(links, prismatic, target, cfg, self.q, self.tips, self.jac, self.err,
                        self.scal, first, count, known)

    def run(self, robot, target, cfg, rng, rows: int, mode: int, deadline=None,
            clock=None) -> int:
        """kernels.lm_run over rows 0 .. rows - 1 (started by :meth:`init`) until it ends, in
        chunks of LM_CHUNK row iterations when there is a ``deadline`` (``clock()`` seconds)
        to check between them. ``mode``: kernels.FIRST, EVERY or FAST (see the kernel);
        ``rng``: the (1,) uint64 generator state of the restarts, or None when ``cfg`` has
        none. Returns the kernel's answer (a row index, or kernels.EXHAUSTED / BUDGET_USED
        when the deadline came first)."""
        if rng is None:
            if cfg[kernels.C_RESTART] > 0.0:
                raise ValueError("Rows.run: restarts need a generator state (rng)")
            rng = NO_RESTARTS                    # never drawn from without restarts
        if robot is not self._robot:
            self._bind(robot)
        links, prismatic, limits = self._chain
        budget = rows * int(cfg[kernels.C_MAX_ITER]) + 1
        if deadline is None:
            return kernels.lm_run(links, prismatic, limits, target, cfg, self.q, self.tips,
                                  self.jac, self.err, self.scal, rng, rows, budget, mode)
        while True:
            answer = kernels.lm_run(links, prismatic, limits, target, cfg, self.q,
                                    self.tips, self.jac, self.err, self.scal, rng, rows,
                                    min(LM_CHUNK, budget), mode)
            if answer != kernels.BUDGET_USED or clock() > deadline:
                return answer

    def best(self, rows: int) -> int:
        """The row of lowest cost."""
        return int(np.argmin(self.scal[:rows, kernels.S_COST]))

    def tip(self, i: int) -> np.ndarray:
        """The (4, 4) tool pose of row i."""
        tip = np.zeros((4, 4))
        tip[:3] = self.tips[i]
        tip[3, 3] = 1.0
        return tip


@dataclass(frozen=True)
class BatchOutcome:
    """Best row of a batched local solve: joints (n,) [rad], its errors [m], [rad], whether it
    met the tolerances, row iterations run in all; ``rows`` (k, n): where every row ended; its
    ``tip``; ``solved`` (k,) bool: which rows are inside both tolerances."""

    q: np.ndarray
    position_error: float
    orientation_error: float
    success: bool
    iterations: int
    rows: np.ndarray
    tip: np.ndarray                  # (4, 4) tool pose of q [m]
    solved: np.ndarray


def solve_batch(robot, target: np.ndarray, q0: np.ndarray, params: LocalParams,
                tolerances: Tolerances, *, rng: np.ndarray | None = None,
                deadline: float | None = None, clock=None, every_row: bool = False,
                region: PoseTolerance = EXACT) -> BatchOutcome:
    """Levenberg-Marquardt on k starts q0 (k, n) [rad] (compiled: :func:`.kernels.lm_run`).
    Each row keeps its own damping; a row whose step made it worse stays and damps harder. With
    ``rng`` (a (1,) uint64 generator state), a row that stalls restarts from random joints.
    Rows step best-first and the first row inside ``tolerances`` ends it, unless
    ``every_row``: the rows are separate problems (branches of a path), each stepped until it
    is inside tolerance, and ``solved`` says which are. Each row takes ``max_iterations`` steps
    at most; ``deadline`` (``clock()`` seconds) ends it earlier. ``region``: the goal region
    about the target (:func:`set_region`)."""
    q0 = np.array(q0, dtype=float, ndmin=2)
    k, n = q0.shape
    rows = Rows(k, n)
    np.clip(q0, robot.lower, robot.upper, out=rows.q)
    target = np.ascontiguousarray(target, dtype=float)
    cfg = lm_config(params, tolerances, restart=rng is not None, region=region)
    rows.init(robot, target, cfg, 0, k)
    answer = rows.run(robot, target, cfg, rng, k, kernels.EVERY if every_row else kernels.FIRST,
                      deadline, clock)
    solved = rows.scal[:, kernels.S_SOLVED] > 0.0
    i = answer if answer >= 0 and not every_row else rows.best(k)
    if every_row and solved.any() and not solved[i]:
        i = int(np.argmax(solved))
    scal = rows.scal[i]
    return BatchOutcome(rows.q[i].copy(), float(scal[kernels.S_POSITION]),
                        float(scal[kernels.S_ANGLE]), bool(solved[i]),
                        int(rows.scal[:, kernels.S_ITERATIONS].sum()), rows.q, rows.tip(i),
                        solved)
