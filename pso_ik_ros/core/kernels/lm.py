"""Batched Levenberg-Marquardt with active-set limits, random restarts and best-first
scheduling (:mod:`..local`)."""
from __future__ import annotations

import numpy as np
from numba import njit

from .chain import lane_chain, chain_jacobian, chain_scratch, lane_tip
from .layout import (BUDGET_USED, C_DAMPING, C_MAX_ITER, C_MAX_STEP, C_POSITION_ONLY, C_REGION,
    C_RESTART, C_ROT_SCALE, EVERY, EXHAUSTED, FAST, FIRST, JIT, S_ANGLE, S_COST, S_DAMPING,
    S_ITERATIONS, S_POSITION, S_PRIORITY, S_SIZE, S_SLOW, S_SOLVED, ZERO_I64)
from .linalg import cholesky_solve, damped_gram
from .pose import pose_residual, project_rows, region_residual, within_tolerances
from .rng import uniform

# A row whose step cut its cost by less than this factor is slow: its priority grows by
# SLOW_PENALTY, so rows that converge take the next iterations (best-first scheduling).
SLOW_RATIO = 0.1
SLOW_PENALTY = 4.0
FAST_SEED_ITERATIONS = 8
# the damping of a row after a step: times DAMPING_DOWN (at least DAMPING_MIN) if it lowered
# the cost, else times DAMPING_UP; past RESTART_DAMPING (with cfg[C_RESTART]) the row restarts
DAMPING_DOWN = 0.3
DAMPING_MIN = 1e-6
DAMPING_UP = 10.0
RESTART_DAMPING = 1e2


@njit(**JIT)
def _evaluate(links, prismatic, target, cfg, q, tips, jac, err, scal, r, scratch):
    """FK, Jacobian and residual of row r into its state (cost, errors, solved flag)."""
    t, cs, fr = scratch
    lane_chain(links, prismatic, q[r:r + 1], t, cs, fr)
    lane_tip(t, ZERO_I64, tips[r])
    chain_jacobian(prismatic, fr, t, ZERO_I64, jac[r])
    _score(target, cfg, tips, err, scal, r)


@njit(**JIT)
def _score(target, cfg, tips, err, scal, r):
    """Residual, cost and solved flag of row r from its tip (with cfg[C_REGION], the
    distance outside the region: :func:`.pose.region_residual`)."""
    if cfg[C_REGION] > 0.0:
        cost, position, angle = region_residual(target, tips[r], cfg, cfg[C_ROT_SCALE],
                                                cfg[C_POSITION_ONLY] > 0.0, err[r],
                                                np.empty((2, 3, 3)))
    else:
        cost, position, angle = pose_residual(target, tips[r], cfg[C_ROT_SCALE],
                                              cfg[C_POSITION_ONLY] > 0.0, err[r])
    scal[r, S_COST], scal[r, S_POSITION], scal[r, S_ANGLE] = cost, position, angle
    scal[r, S_SOLVED] = 1.0 if within_tolerances(cfg, position, angle) else 0.0


@njit(**JIT)
def lm_init(links, prismatic, target, cfg, q, tips, jac, err, scal, first, count, known):
    """Start rows first .. first + count: clip q into the limits is the caller's; compute FK and
    Jacobian (unless ``known``: tips and jac hold them already), residuals, costs; damping
    cfg[C_DAMPING], priority = cost, no iterations yet."""
    lm_init_with(links, prismatic, target, cfg, q, tips, jac, err, scal, first, count, known,
                 chain_scratch(q.shape[1]))


@njit(**JIT)
def lm_init_with(links, prismatic, target, cfg, q, tips, jac, err, scal, first, count, known,
                 scratch):
    """:func:`lm_init` with the chain's scratch given (no allocation)."""
    for r in range(first, first + count):
        if known:
            _score(target, cfg, tips, err, scal, r)
        else:
            _evaluate(links, prismatic, target, cfg, q, tips, jac, err, scal, r, scratch)
        scal[r, S_DAMPING] = cfg[C_DAMPING]
        scal[r, S_PRIORITY] = scal[r, S_COST]
        scal[r, S_ITERATIONS] = 0.0
        scal[r, S_SLOW] = 0.0


@njit(**JIT)
def _lm_iterate(links, prismatic, limits, target, cfg, q, tips, jac, err, scal, rng, r, w):
    """One Levenberg-Marquardt step of row r. A joint held at a limit by the descent direction
    J^T e keeps still (its column goes: an active set). The step is accepted if it lowers the
    cost (damping x DAMPING_DOWN), else the row stays and damps harder (x DAMPING_UP); with
    cfg[C_RESTART] a row whose damping passes RESTART_DAMPING restarts from random joints
    (TRAC-IK's random restarts). With cfg[C_REGION] the step is on the residual outside the
    region, the weighted Jacobian's rows projected to match (jw only: jac stays the tool's).
    w: scratch (candidate q, tip, jac, err, scal rows at index 0; a, y, step, jw; the chain's;
    the region's projections)."""
    wq, wtip, wjac, werr, wscal, a, y, step, jw, scratch, proj = w
    n = q.shape[1]
    m = 3 if cfg[C_POSITION_ONLY] > 0.0 else 6
    lower, upper = limits[0], limits[1]
    rot = cfg[C_ROT_SCALE]
    for i in range(m):
        scale = 1.0 if i < 3 else rot
        for j in range(n):
            jw[i, j] = jac[r, i, j] * scale
    if cfg[C_REGION] > 0.0:
        region_residual(target, tips[r], cfg, rot, m == 3, y, proj)
        project_rows(proj, jw, m, n, jw)
    for j in range(n):
        qj = q[r, j]
        if qj <= lower[j] or qj >= upper[j]:
            descent = 0.0
            for i in range(m):
                descent += err[r, i] * jw[i, j]
            if (qj <= lower[j] and descent < 0.0) or (qj >= upper[j] and descent > 0.0):
                for i in range(m):
                    jw[i, j] = 0.0
    damped_gram(jw, m, n, scal[r, S_DAMPING] * scal[r, S_DAMPING], a)
    for i in range(m):
        y[i] = err[r, i]
    cholesky_solve(a, y, m)
    largest = 0.0
    for j in range(n):
        s = 0.0
        for i in range(m):
            s += jw[i, j] * y[i]
        step[j] = s
        largest = max(largest, abs(s))
    shrink = cfg[C_MAX_STEP] / largest if largest > cfg[C_MAX_STEP] else 1.0
    for j in range(n):
        wq[0, j] = min(max(q[r, j] + step[j] * shrink, lower[j]), upper[j])
    _evaluate(links, prismatic, target, cfg, wq, wtip, wjac, werr, wscal, ZERO_I64, scratch)
    old = scal[r, S_COST]
    better = wscal[0, S_COST] < old
    damping = scal[r, S_DAMPING]
    if better:
        damping = max(damping * DAMPING_DOWN, DAMPING_MIN)
    else:
        damping *= DAMPING_UP
        if cfg[C_RESTART] > 0.0 and damping > RESTART_DAMPING:   # a fresh random start, any cost
            for j in range(n):
                wq[0, j] = lower[j] + uniform(rng) * (upper[j] - lower[j])
            _evaluate(links, prismatic, target, cfg, wq, wtip, wjac, werr, wscal, ZERO_I64,
                      scratch)
            better = True
            damping = cfg[C_DAMPING]
            scal[r, S_SLOW] = -1.0            # counted up to 0 below: a new row
    if better:
        q[r] = wq[0]
        tips[r] = wtip[0]
        jac[r] = wjac[0]
        err[r] = werr[0]
        for c in (S_COST, S_POSITION, S_ANGLE, S_SOLVED):
            scal[r, c] = wscal[0, c]
    scal[r, S_DAMPING] = damping
    scal[r, S_ITERATIONS] += 1.0
    if scal[r, S_COST] > SLOW_RATIO * old or scal[r, S_SLOW] < 0.0:
        scal[r, S_SLOW] += 1.0
    scal[r, S_PRIORITY] = scal[r, S_COST] * SLOW_PENALTY ** scal[r, S_SLOW]
    return scal[r, S_COST] <= SLOW_RATIO * old


@njit(**JIT)
def lm_workspace(n):
    """Scratch of the LM step (see _lm_iterate), allocated once per kernel call."""
    return (np.empty((1, n)), np.empty((1, 3, 4)), np.empty((1, 6, n)), np.empty((1, 6)),
            np.empty((1, S_SIZE)), np.empty((6, 6)), np.empty(6), np.empty(n), np.empty((6, n)),
            chain_scratch(n), np.empty((2, 3, 3)))


@njit(**JIT)
def lm_run(links, prismatic, limits, target, cfg, q, tips, jac, err, scal, rng, rows, budget,
           mode):
    """Levenberg-Marquardt on rows 0 .. rows - 1 (started by :func:`lm_init`), at most
    ``budget`` row iterations in this call, each row at most cfg[C_MAX_ITER] in all.

    mode FIRST: best-first, the row of lowest priority (cost, times SLOW_PENALTY for each slow
    step) steps next; returns the first row inside both tolerances. EVERY: the rows are separate
    problems (branches of a path), stepped in turn until every one is solved (a solved row stays
    put); returns 0 when all are. FAST: row 0 alone while each step cuts its cost tenfold (a
    seed near its solution), FAST_SEED_ITERATIONS at most; returns 0 when it is solved.
    Otherwise BUDGET_USED (call again) or EXHAUSTED (every row at its cap, or FAST ended)."""
    return lm_run_with(links, prismatic, limits, target, cfg, q, tips, jac, err, scal, rng, rows,
                       budget, mode, lm_workspace(q.shape[1]))


@njit(**JIT)
def lm_run_with(links, prismatic, limits, target, cfg, q, tips, jac, err, scal, rng, rows, budget,
                mode, w):
    """:func:`lm_run` with its workspace given (no allocation)."""
    cap = cfg[C_MAX_ITER]
    for r in range(rows):
        if scal[r, S_SOLVED] > 0.0 and mode != EVERY:
            return r
    if mode == FAST:
        for _ in range(min(budget, FAST_SEED_ITERATIONS)):
            if scal[0, S_ITERATIONS] >= cap:
                break
            fast = _lm_iterate(links, prismatic, limits, target, cfg, q, tips, jac, err, scal,
                               rng, ZERO_I64, w)
            if scal[0, S_SOLVED] > 0.0:
                return 0
            if not fast:
                break
        return EXHAUSTED
    used = 0
    turn = 0
    while used < budget:
        best = -1
        if mode == FIRST:
            lowest = np.inf
            for r in range(rows):
                if scal[r, S_ITERATIONS] < cap and scal[r, S_PRIORITY] < lowest:
                    lowest, best = scal[r, S_PRIORITY], r
        else:
            unsolved = False
            for k in range(rows):
                r = (turn + k) % rows
                if scal[r, S_SOLVED] == 0.0:
                    unsolved = True
                    if scal[r, S_ITERATIONS] < cap:
                        best = r
                        break
            if not unsolved:
                return 0
            turn = best + 1
        if best < 0:
            return EXHAUSTED
        _lm_iterate(links, prismatic, limits, target, cfg, q, tips, jac, err, scal, rng, best, w)
        used += 1
        if mode == FIRST and scal[best, S_SOLVED] > 0.0:
            return best
    if mode == EVERY:
        for r in range(rows):
            if scal[r, S_SOLVED] == 0.0:
                return BUDGET_USED
        return 0
    return BUDGET_USED
