"""The redundancy modes' goals (distance, manipulability, limit margin), their gradient and the
mode search (:mod:`..modes`)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .chain import _chain, _jacobian, _row_scratch
from .collision import _add_clearance_gradient, _clearance_scratch, _penalty
from .layout import (C_MAX_ITER, C_POSITION_ONLY, CM_A, CM_FIRST, _EVERY, _FALSE, _JIT, M_C1,
    M_C2, M_DESCENT_STEPS, M_FIRST_ITER, M_INERTIA, M_MOVE, M_STEP_MAX, M_STEP_MIN, MS_BEST,
    MS_GENERATION, _ONE, S_SOLVED, W_DISTANCE, W_LIMITS, W_MANIPULABILITY, _ZERO)
from .linalg import _cholesky, _damped_gram, _null_space
from .lm import _lm_init, _lm_run, _workspace
from .rng import uniforms

# temperature of the soft minimum over the joints' margins whose gradient steers the margin
LIMIT_SOFTNESS = 0.02
# joint change of the manipulability's finite differences [rad]
MANIPULABILITY_STEP = 1e-6


@njit(**_JIT)
def _manipulability(jac, m, n, a):
    """sqrt(det(J J^T)) of the first m rows of jac (6, n) (Yoshikawa's measure): the product of
    the Cholesky diagonal of J J^T; 0 at a singularity."""
    _damped_gram(jac, m, n, 0.0, a)
    return _cholesky(a, m)


@njit(**_JIT)
def _margin(q, limits):
    """The smallest distance of a joint of q (n,) to its nearer limit, as a fraction of its
    range (0 at a limit, 0.5 with every joint mid-range)."""
    lowest = np.inf
    for j in range(q.shape[0]):
        span = limits[1, j] - limits[0, j]
        lowest = min(lowest, min(q[j] - limits[0, j], limits[1, j] - q[j]) / span)
    return lowest


@njit(**_JIT)
def _objective(q, jac, limits, ref, weights, m, a):
    """The weighted cost of joints q (n,) with Jacobian jac (6, n); see W_*."""
    n = q.shape[0]
    f = 0.0
    if weights[W_DISTANCE] != 0.0:
        s = 0.0
        for j in range(n):
            s += (q[j] - ref[j]) ** 2
        f += weights[W_DISTANCE] * math.sqrt(s)
    if weights[W_MANIPULABILITY] != 0.0:
        f -= weights[W_MANIPULABILITY] * _manipulability(jac, m, n, a)
    if weights[W_LIMITS] != 0.0:
        f -= weights[W_LIMITS] * _margin(q, limits)
    return f


@njit(**_JIT)
def objective_values(links, prismatic, limits, q, ref, weights, position_only, out):
    """The weighted cost (see W_*) of every row of q (B, n) [rad] into out (B,); ``ref`` (n,):
    the configuration the distance is measured from."""
    n = q.shape[1]
    m = 3 if position_only else 6
    jac, a = np.empty((6, n)), np.empty((6, 6))
    t, cs, fr = _row_scratch(n)
    for b in range(q.shape[0]):
        if weights[W_MANIPULABILITY] != 0.0:
            _chain(links, prismatic, q[b:b + 1], t, cs, fr)
            _jacobian(prismatic, fr, t, _ZERO, jac)
        out[b] = _objective(q[b], jac, limits, ref, weights, m, a)


@njit(**_JIT)
def _gradient(links, prismatic, limits, q, ref, weights, m, g, scratch):
    """The gradient g (n,) of the weighted cost at q (n,): analytic for the distance, of a soft
    minimum (LIMIT_SOFTNESS) for the margin, by finite differences (one chain pass over n + 1
    lanes) for the manipulability."""
    lanes, t, cs, fr, jac, a = scratch
    n = q.shape[0]
    lower, upper = limits[0], limits[1]
    for j in range(n):
        g[j] = 0.0
    w = weights[W_DISTANCE]
    if w != 0.0:
        s = 0.0
        for j in range(n):
            s += (q[j] - ref[j]) ** 2
        s = math.sqrt(s)
        if s > 1e-12:
            for j in range(n):
                g[j] += w * (q[j] - ref[j]) / s
    w = weights[W_LIMITS]
    if w != 0.0:
        lowest = _margin(q, limits)
        total = 0.0
        for j in range(n):
            span = upper[j] - lower[j]
            below = (q[j] - lower[j]) / span
            above = (upper[j] - q[j]) / span
            weight = math.exp(-(min(below, above) - lowest) / LIMIT_SOFTNESS)
            total += weight
            lanes[0, j] = weight * ((1.0 if below < above else -1.0) / span)
        for j in range(n):
            g[j] -= w * lanes[0, j] / total          # d(-softmin)/dq_j
    w = weights[W_MANIPULABILITY]
    if w != 0.0:
        for k in range(n + 1):
            for j in range(n):
                lanes[k, j] = q[j]
        for k in range(n):
            h = MANIPULABILITY_STEP if q[k] + MANIPULABILITY_STEP <= upper[k] \
                else -MANIPULABILITY_STEP
            lanes[k + 1, k] += h
        _chain(links, prismatic, lanes, t, cs, fr)
        _jacobian(prismatic, fr, t, _ZERO, jac)
        base = _manipulability(jac, m, n, a)
        for k in range(n):
            _jacobian(prismatic, fr, t, k + 1, jac)
            g[k] -= w * (_manipulability(jac, m, n, a) - base) / (lanes[k + 1, k] - q[k])


@njit(**_JIT)
def modes_run(links, prismatic, limits, target, cfg, descent_cfg, weights, ref, settings, vmax,
              x, v, best_x, best_f, global_x, state, step, f_now, rng, generations,
              mq, mtips, mjac, merr, mscal, dq, dtips, djac, derr, dscal, collision, cset,
              clear_now):
    """Up to ``generations`` generations of the swarm over a redundant arm's solution set, for
    the weighted cost (weights, W_*; ``ref``: the distance's reference). Particles x (P, n)
    [rad], velocities v, personal bests best_x, best_f (P,) (inf: none yet), global best
    global_x (n,), state [generation, global best cost], step (P,) each particle's null-space
    step [rad], all updated in place. Each generation:

    1. (from the second one, if settings[M_MOVE]) the PSO move, eq. (1) with constant inertia,
       |v_j| <= vmax_j, clamped to the limits;
    2. every particle projected back onto the solution set by Levenberg-Marquardt (cfg, rows
       mq ...: at most cfg[C_MAX_ITER] steps, settings[M_FIRST_ITER] in the first generation,
       which starts from afar; no restarts);
    3. each particle inside tolerance takes up to settings[M_DESCENT_STEPS] null-space steps
       down the cost's gradient, largest joint change step[p] (at least M_STEP_MAX / 4 at the
       start of a generation), each projected again
       (descent_cfg, row dq ...) and kept only if it stays inside tolerance and lowers the
       cost (the step then grows x 1.5, else halves, within [M_STEP_MIN, M_STEP_MAX]);
    4. f_now (P,): the cost of each particle, inf when outside tolerance; bests updated.

    With collision pairs (collision: see clearances; cset: K_*), a particle closer than the
    margin costs COLLISION_OFFSET + slope x depth more, and its null-space steps follow that
    term's gradient too (finite differences); clear_now (P,) gets each particle's clearance
    [m] (inf: no pairs, or outside tolerance).
    """
    p_count, n = x.shape
    lower, upper = limits[0], limits[1]
    m = 3 if cfg[C_POSITION_ONLY] > 0.0 else 6
    work = _workspace(n)
    scratch = (np.empty((n + 1, n)), np.empty((12, n + 1)), np.empty((2, n + 1)),
               np.empty((n, 12, n + 1)), np.empty((6, n)), np.empty((6, 6)))
    a, y, g, pg = np.empty((6, 6)), np.empty(6), np.empty(n), np.empty(n)
    r = np.empty(2 * n)
    inertia, c1, c2 = settings[M_INERTIA], settings[M_C1], settings[M_C2]
    descent = int(settings[M_DESCENT_STEPS])
    small, large = settings[M_STEP_MIN], settings[M_STEP_MAX]
    colliding = collision[CM_FIRST].shape[0] > 0
    any_cost = weights[W_DISTANCE] != 0.0 or weights[W_MANIPULABILITY] != 0.0 \
        or weights[W_LIMITS] != 0.0 or colliding
    cscratch = _clearance_scratch(n, collision[CM_A].shape[0])
    probe = np.empty((1, n))
    for _ in range(generations):
        if state[MS_GENERATION] > 0.0 and settings[M_MOVE] > 0.0:
            for p in range(p_count):
                uniforms(rng, r)
                personal = best_f[p] < np.inf
                social = state[MS_BEST] < np.inf
                for j in range(n):
                    vj = inertia * v[p, j]
                    if personal:
                        vj += c1 * r[2 * j] * (best_x[p, j] - x[p, j])
                    if social:
                        vj += c2 * r[2 * j + 1] * (global_x[j] - x[p, j])
                    vj = min(max(vj, -vmax[j]), vmax[j])
                    v[p, j] = vj
                    x[p, j] = min(max(x[p, j] + vj, lower[j]), upper[j])
        project = cfg
        if state[MS_GENERATION] == 0.0:
            project = cfg.copy()
            project[C_MAX_ITER] = settings[M_FIRST_ITER]
        state[MS_GENERATION] += 1.0
        for p in range(p_count):
            mq[p] = x[p]
        _lm_init(links, prismatic, target, project, mq, mtips, mjac, merr, mscal, _ZERO, p_count,
                 _FALSE, work[9])
        _lm_run(links, prismatic, limits, target, project, mq, mtips, mjac, merr, mscal, rng,
                p_count, p_count * int(project[C_MAX_ITER]), _EVERY, work)
        for p in range(p_count):
            x[p] = mq[p]
            clear_now[p] = np.inf
            if mscal[p, S_SOLVED] == 0.0:
                f_now[p] = np.inf
                continue
            f = _objective(mq[p], mjac[p], limits, ref, weights, m, a)
            pen, c = 0.0, np.inf
            if colliding:
                pen, c = _penalty(links, prismatic, mq[p:p + 1], collision, cset, cscratch)
                f += pen
            step[p] = max(step[p], 0.25 * large)         # a moved particle may go far again
            for _s in range(descent if any_cost else 0):
                _gradient(links, prismatic, limits, mq[p], ref, weights, m, g, scratch)
                if pen > 0.0:
                    _add_clearance_gradient(links, prismatic, mq[p:p + 1], collision, cset,
                                            cscratch, c, g, probe)
                _null_space(mjac[p], m, n, g, a, y, pg)
                largest = 0.0
                for j in range(n):
                    largest = max(largest, abs(pg[j]))
                if largest < 1e-12:
                    break
                for j in range(n):
                    dq[0, j] = min(max(mq[p, j] - step[p] * pg[j] / largest, lower[j]),
                                   upper[j])
                _lm_init(links, prismatic, target, descent_cfg, dq, dtips, djac, derr, dscal,
                         _ZERO, _ONE, _FALSE, work[9])
                _lm_run(links, prismatic, limits, target, descent_cfg, dq, dtips, djac, derr,
                        dscal, rng, _ONE, int(descent_cfg[C_MAX_ITER]), _EVERY, work)
                fd, cd, pend = np.inf, np.inf, 0.0
                if dscal[0, S_SOLVED] > 0.0:
                    fd = _objective(dq[0], djac[0], limits, ref, weights, m, a)
                    if colliding:
                        pend, cd = _penalty(links, prismatic, dq[0:1], collision, cset,
                                            cscratch)
                        fd += pend
                if fd < f:
                    f, pen, c = fd, pend, cd
                    mq[p] = dq[0]
                    mjac[p] = djac[0]
                    step[p] = min(step[p] * 1.5, large)
                else:
                    step[p] = max(step[p] * 0.5, small)
                    if step[p] <= small:
                        break
            x[p] = mq[p]
            f_now[p] = f
            clear_now[p] = c
            if f < best_f[p]:
                best_f[p] = f
                best_x[p] = x[p]
            if f < state[MS_BEST]:
                state[MS_BEST] = f
                global_x[:] = x[p]
