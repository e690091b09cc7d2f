"""The first answer of a solve in one call (:mod:`..solver`): the checks of target and seed,
the nearest library starts, the seed's fast steps and the first batch of LM rows."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .layout import (C_POSITION_ONLY, FALSE_B, FAST_I64, FIRST_I64, JIT, O_ANSWER, O_COST,
    O_DISTANCE, O_ITERATIONS, O_JOINT, O_ROW, O_STARTED, O_STATUS, ONE_I64, OUT_OF_REACH, RAN,
    S_COST, S_ITERATIONS, SEED_NOT_FINITE, SEED_OUTSIDE, TARGET_NOT_FINITE, TRUE_B, WS_CHAIN,
    ZERO_I64)
from .lm import lm_init_with, lm_run_with, lm_workspace
from .pose import lane_costs
from .rng import uniform

@njit(**JIT)
def nearest_rows(features, probe, count, out):
    """Indices (count,) of the ``count`` columns of features (F, N) with the smallest
    probe @ features, into out, nearest first: one pass per feature over contiguous rows
    (vectorised; float32 features rank as well as float64 and stream twice as fast), then a
    selection loop, no sort of all N."""
    size = features.shape[1]
    d = np.zeros(size, dtype=features.dtype)
    for f in range(features.shape[0]):
        pf = features.dtype.type(probe[f])
        row = features[f]
        for i in range(size):
            d[i] += pf * row[i]
    best = np.full(count, np.inf)
    for i in range(size):
        di = d[i]
        if di < best[count - 1]:
            k = count - 1
            while k > 0 and best[k - 1] > di:
                best[k] = best[k - 1]
                out[k] = out[k - 1]
                k -= 1
            best[k] = di
            out[k] = i


@njit(**JIT)
def target_distance(target):
    """Distance [m] of a (4, 4) target's position from the base origin; NaN when any entry of
    the target is not finite."""
    for a in range(4):
        for b in range(4):
            if not math.isfinite(target[a, b]):
                return np.nan
    return math.sqrt(target[0, 3] ** 2 + target[1, 3] ** 2 + target[2, 3] ** 2)


@njit(**JIT)
def check_seed(seed, limits, slack, out):
    """Copy seed (n,) clipped into the limits into out; returns -1 when it was inside them
    (within ``slack``), -2 when a value is not finite, else the first joint outside."""
    for j in range(seed.shape[0]):
        x = seed[j]
        if not math.isfinite(x):
            return -2
        if x < limits[0, j] - slack or x > limits[1, j] + slack:
            return j
        out[j] = min(max(x, limits[0, j]), limits[1, j])
    return -1


@njit(**JIT)
def solve_first(links, prismatic, limits, target, seed, seeded, reach, cfg, features,
                library_q, library_tips, library_jac, rotation_weight, q, tips, jac, err, scal,
                rng, k, budget, objective, out):
    """A solve's checks and its first LM batch in one call (every Python-level step costs
    microseconds, tens when the caches are cold): the target must be finite and within
    ``reach`` [m] of the base origin, the seed (n,) (if ``seeded``) finite and inside the limits
    (1e-9 rad of slack; clipped into q[0]); then :func:`first_batch`. ``out`` (O_SIZE,) gets the
    status (RAN, or the check that failed, with the distance or the seed's first bad joint)
    and first_batch's answer, rows started, iterations, answer row and its cost."""
    out[O_DISTANCE] = target_distance(target)
    if math.isnan(out[O_DISTANCE]):
        out[O_STATUS] = TARGET_NOT_FINITE
        return
    if seeded:
        status = check_seed(seed, limits, 1e-9, q[0])
        if status != -1:
            out[O_STATUS] = SEED_NOT_FINITE if status == -2 else SEED_OUTSIDE
            out[O_JOINT] = status
            return
    if out[O_DISTANCE] > reach:
        out[O_STATUS] = OUT_OF_REACH
        return
    answer, started, iterations, row, cost = first_batch(
        links, prismatic, limits, target, cfg, seeded, features, library_q, library_tips,
        library_jac, rotation_weight, q, tips, jac, err, scal, rng, k, budget, objective)
    out[O_STATUS], out[O_ANSWER], out[O_STARTED] = RAN, answer, started
    out[O_ITERATIONS], out[O_ROW], out[O_COST] = iterations, row, cost


@njit(**JIT)
def first_batch(links, prismatic, limits, target, cfg, seeded, features, library_q,
                library_tips, library_jac, rotation_weight, q, tips, jac, err, scal, rng, k,
                budget, objective):
    """See _first_batch; also returns the row iterations run and the objective (paper units)
    of the answer's row (of the lowest-cost row when none is solved); objective: (code,
    conversion, weight)."""
    answer, started = _first_batch(links, prismatic, limits, target, cfg, seeded, features,
                                   library_q, library_tips, library_jac, rotation_weight, q,
                                   tips, jac, err, scal, rng, k, budget)
    iterations = 0
    best = 0
    for r in range(started):
        iterations += int(scal[r, S_ITERATIONS])
        if scal[r, S_COST] < scal[best, S_COST]:
            best = r
    i = answer if answer >= 0 else best
    t, cost = np.empty((12, 1)), np.empty(1)
    for e in range(12):
        t[e, 0] = tips[i, e // 4, e % 4]
    lane_costs(target, t, ONE_I64, objective[0], objective[1], objective[2], cost)
    return answer, started, iterations, i, cost[0]


@njit(**JIT)
def _first_batch(links, prismatic, limits, target, cfg, seeded, features, library_q,
                 library_tips, library_jac, rotation_weight, q, tips, jac, err, scal, rng, k,
                 budget):
    """The solver's first batch of k LM rows, in one call. Row 0 is the seed when ``seeded``
    (q[0] holds it): it steps alone first while each step cuts its cost tenfold (FAST). Then
    the other rows are the library configurations (columns of features (13, N), library_q
    (N, n), library_tips (N, 3, 4), library_jac (N, 6, n)) whose poses lie nearest the target,
    |p - p_t|^2 + rotation_weight (3 - R : R_t) [m^2] (random joints when N = 0), and every
    row steps best-first (FIRST) for at most ``budget`` row iterations.
    Returns (lm_run's answer, rows started)."""
    first = 0
    w = lm_workspace(q.shape[1])
    scratch = w[WS_CHAIN]
    if seeded:
        lm_init_with(links, prismatic, target, cfg, q, tips, jac, err, scal, ZERO_I64, ONE_I64,
                     FALSE_B, scratch)
        if lm_run_with(links, prismatic, limits, target, cfg, q, tips, jac, err, scal, rng,
                       ONE_I64, budget, FAST_I64, w) == 0:
            return 0, 1
        first = 1
    count = k - first
    if count == 0:
        return lm_run_with(links, prismatic, limits, target, cfg, q, tips, jac, err, scal, rng, k,
                           budget, FIRST_I64, w), k
    n = q.shape[1]
    if features.shape[1] == 0:
        for r in range(first, k):
            for j in range(n):
                q[r, j] = limits[0, j] + uniform(rng) * (limits[1, j] - limits[0, j])
        lm_init_with(links, prismatic, target, cfg, q, tips, jac, err, scal, first, count, FALSE_B,
                     scratch)
    else:
        probe = np.zeros(13)       # |p - p_t|^2 + w (3 - R : R_t), less the constant terms
        for a in range(3):
            probe[a] = -2.0 * target[a, 3]
            if cfg[C_POSITION_ONLY] == 0.0:
                for b in range(3):
                    probe[3 + 3 * a + b] = -rotation_weight * target[a, b]
        probe[12] = 1.0
        index = np.empty(count, np.int64)
        nearest_rows(features, probe, count, index)
        for c in range(count):
            r, i = first + c, index[c]
            q[r] = library_q[i]
            tips[r] = library_tips[i]
            jac[r] = library_jac[i]
        lm_init_with(links, prismatic, target, cfg, q, tips, jac, err, scal, first, count, TRUE_B,
                     scratch)
    return lm_run_with(links, prismatic, limits, target, cfg, q, tips, jac, err, scal, rng, k,
                       budget, FIRST_I64, w), k
