"""Self-motion (null-space steps) and the smoothing of a path's joint rows (:mod:`..planner`)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .chain import lane_chain, chain_jacobian, chain_scratch
from .layout import (C_MAX_ITER, C_POSITION_ONLY, C_REGION, EVERY_I64, FALSE_B, JIT, ONE_I64,
    S_SIZE, S_SOLVED, WS_CHAIN, ZERO_I64)
from .linalg import null_space
from .lm import lm_init_with, lm_run_with, lm_workspace
from .pose import region_jacobian

@njit(**JIT)
def self_motion(links, prismatic, limits, q, gain, position_only):
    """One null-space step (I - J^+ J) for rows q (B, n) [rad], in place: joints in the outer
    20 % of their range are pulled towards mid-range, harder the closer to a limit (``gain``:
    the pull at the limit, a fraction of the range); the tool does not move to first order."""
    n = q.shape[1]
    m = 3 if position_only else 6
    lower, upper = limits[0], limits[1]
    jac = np.empty((6, n))
    t, cs, fr = chain_scratch(n)
    pull, a, y, step = np.empty(n), np.empty((6, 6)), np.empty(6), np.empty(n)
    for b in range(q.shape[0]):
        any_near = False
        for j in range(n):
            span = upper[j] - lower[j]
            offset = 2.0 * (q[b, j] - 0.5 * (lower[j] + upper[j])) / span
            near = min(max((abs(offset) - 0.8) / 0.2, 0.0), 1.0)
            pull[j] = -gain * near * span * (1.0 if offset > 0 else -1.0 if offset < 0 else 0.0)
            any_near = any_near or near > 0.0
        if not any_near:
            continue
        lane_chain(links, prismatic, q[b:b + 1], t, cs, fr)
        chain_jacobian(prismatic, fr, t, ZERO_I64, jac)
        null_space(jac, m, n, pull, a, y, step)
        for j in range(n):
            q[b, j] = min(max(q[b, j] + step[j], lower[j]), upper[j])


@njit(**JIT)
def smooth_path(links, prismatic, limits, targets, cfg, q, weights, seed, seed_weight, max_step,
                sweeps):
    """Smooth a path q (N, n) [rad], one solution per pose of targets (N, 4, 4), in place:
    Gauss-Seidel sweeps in which each point moves in its pose's null space towards the midpoint
    of its neighbours (an end point towards its one neighbour; the first also towards ``seed``
    with ``seed_weight``; with a region, cfg[C_REGION], the null space of the Jacobian's rows
    projected as the residual's, :func:`.pose.region_jacobian`: the region's freedom is spent
    on smoothness too), is projected back onto its pose by LM (cfg, no restarts), and keeps
    the move only if it stays within tolerance, no joint step to a neighbour exceeds
    ``max_step`` [rad] and its cost falls by 0.1 % at least: sum_j weights_j dq_j^2 over its
    two steps, plus
    seed_weight ||q_0 - seed|| for the first point. Stops after ``sweeps`` sweeps or one with
    no move kept; returns the moves kept."""
    count, n = q.shape
    m = 3 if cfg[C_POSITION_ONLY] > 0.0 else 6
    lower, upper = limits[0], limits[1]
    work = lm_workspace(n)
    rq, rtips, rjac = np.empty((1, n)), np.empty((1, 3, 4)), np.empty((1, 6, n))
    rerr, rscal = np.empty((1, 6)), np.empty((1, S_SIZE))
    t, cs, fr = chain_scratch(n)
    jac, a, y = np.empty((6, n)), np.empty((6, 6)), np.empty(6)
    g, pg = np.empty(n), np.empty(n)
    tip, rerr6, proj = np.zeros((3, 4)), np.empty(6), np.empty((2, 3, 3))
    no_restarts = np.zeros(1, np.uint64)          # cfg has no restarts: never drawn from
    kept = 0
    for _ in range(sweeps):
        moved = 0
        for i in range(count):
            for j in range(n):
                g[j] = 0.0
            if i > 0:
                for j in range(n):
                    g[j] += 0.5 * (q[i - 1, j] - q[i, j])
            if i < count - 1:
                for j in range(n):
                    g[j] += 0.5 * (q[i + 1, j] - q[i, j])
            if i == 0 and seed_weight > 0.0:
                for j in range(n):
                    g[j] += 0.5 * seed_weight * (seed[j] - q[0, j])
            lane_chain(links, prismatic, q[i:i + 1], t, cs, fr)
            chain_jacobian(prismatic, fr, t, ZERO_I64, jac)
            if cfg[C_REGION] > 0.0:     # the region's freedom: the projected rows' null space
                for e in range(12):
                    tip[e // 4, e % 4] = t[e, 0]
                region_jacobian(targets[i], tip, cfg, jac, m, n, rerr6, proj, jac)
            null_space(jac, m, n, g, a, y, pg)
            for j in range(n):
                rq[0, j] = min(max(q[i, j] + pg[j], lower[j]), upper[j])
            lm_init_with(links, prismatic, targets[i], cfg, rq, rtips, rjac, rerr, rscal,
                         ZERO_I64, ONE_I64, FALSE_B, work[WS_CHAIN])
            lm_run_with(links, prismatic, limits, targets[i], cfg, rq, rtips, rjac, rerr, rscal,
                        no_restarts, ONE_I64, int(cfg[C_MAX_ITER]), EVERY_I64, work)
            if rscal[0, S_SOLVED] == 0.0:
                continue
            old = 0.0
            new = 0.0
            ok = True
            for k in (i - 1, i + 1):
                if k < 0 or k >= count:
                    continue
                for j in range(n):
                    d_old = q[i, j] - q[k, j]
                    d_new = rq[0, j] - q[k, j]
                    old += weights[j] * d_old * d_old
                    new += weights[j] * d_new * d_new
                    ok = ok and abs(d_new) <= max_step
            if i == 0 and seed_weight > 0.0:
                s_old = 0.0
                s_new = 0.0
                for j in range(n):
                    s_old += (q[0, j] - seed[j]) ** 2
                    s_new += (rq[0, j] - seed[j]) ** 2
                old += seed_weight * math.sqrt(s_old)
                new += seed_weight * math.sqrt(s_new)
            if ok and new < old * (1.0 - 1e-3) - 1e-12:     # a real gain, not round-off
                q[i] = rq[0]
                moved += 1
        kept += moved
        if moved == 0:
            break
    return kept
