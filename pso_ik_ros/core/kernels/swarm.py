"""The particle swarm with its memetic LM step (:mod:`..pso`)."""
from __future__ import annotations

import numpy as np
from numba import njit

from .chain import lane_chain
from .first import nearest_rows
from .layout import (C_MAX_ITER, C_REGION, FALSE_B, FIRST_I64, G_COST, G_GENERATION, G_SOLVED,
    G_W, JIT, P_C1, P_C2, P_DESIRED, P_MAX_GEN, P_MEMETIC_ELITE, P_MEMETIC_EVERY, P_SCALAR_R,
    P_W_MIN, P_W_STEP, WS_CHAIN, ZERO_I64)
from .lm import lm_init_with, lm_run_with, lm_workspace
from .pose import lane_costs, region_lane_costs
from .rng import uniforms

@njit(**JIT)
def swarm_costs(links, prismatic, target, objective, conversion, weight, x, cost):
    """The objective (paper units) of every particle x (P, n) into cost (P,)."""
    count = x.shape[0]
    t, cs = np.empty((12, count)), np.empty((2, count))
    lane_chain(links, prismatic, x, t, cs, np.empty((0, 12, count)))
    lane_costs(target, t, count, objective, conversion, weight, cost)


@njit(**JIT)
def swarm_region_costs(links, prismatic, target, cfg, x, cost):
    """The cost with the region of LM settings cfg (cfg[C_REGION] > 0) of every particle
    x (P, n) into cost (P,): [m^2], -inf inside the region to the tolerances
    (:func:`.pose.region_lane_costs`)."""
    count = x.shape[0]
    t, cs = np.empty((12, count)), np.empty((2, count))
    lane_chain(links, prismatic, x, t, cs, np.empty((0, 12, count)))
    region_lane_costs(target, t, count, cfg, cost)


@njit(**JIT)
def swarm_run(links, prismatic, limits, target, objective, conversion, weight, pso, vmax,
              x, v, best_x, best_cost, global_x, state, rng, generations,
              cfg, mq, mtips, mjac, merr, mscal):
    """Up to ``generations`` generations of the paper's Algorithm 1 on the swarm x (P, n) with
    velocities v, personal bests best_x, best_cost (P,), global best global_x (n,) and
    state (G_*), all updated in place; stops early once the global best cost is below
    pso[P_DESIRED] or after pso[P_MAX_GEN] generations in all. Each generation: eq. (1) with
    r1, r2 ~ U[0, 1] per particle and joint (one pair per generation if pso[P_SCALAR_R]),
    |v_j| <= vmax_j, eq. (2), clamp to the limits, evaluate, personal and global bests, w
    lowered by pso[P_W_STEP] down to pso[P_W_MIN]. Every pso[P_MEMETIC_EVERY] generations the
    best pso[P_MEMETIC_ELITE] personal bests take cfg[C_MAX_ITER] LM steps (state rows mq ...);
    improved ones replace those particles; one inside tolerance ends the swarm (G_SOLVED).
    With a region in cfg (cfg[C_REGION] > 0) the cost is the distance outside it instead of
    the objective (:func:`.pose.region_lane_costs`, [m^2]), and a particle inside it to the
    tolerances (cost -inf) ends the swarm the same way (pso[P_DESIRED] is then the caller's
    0: no finite cost stops it). Returns the generations run in this call."""
    p_count, n = x.shape
    lower, upper = limits[0], limits[1]
    cost = np.empty(p_count)
    t, cs, none = np.empty((12, p_count)), np.empty((2, p_count)), np.empty((0, 12, p_count))
    c1, c2 = pso[P_C1], pso[P_C2]
    scalar = pso[P_SCALAR_R] > 0.0
    r = np.empty(2 * p_count * n)                # r1, r2 of each particle and joint
    every = int(pso[P_MEMETIC_EVERY])
    elite_count = min(int(pso[P_MEMETIC_ELITE]), p_count)
    elite = np.empty(elite_count, np.int64)
    work = lm_workspace(n)
    region = cfg[C_REGION] > 0.0
    ran = 0
    while ran < generations:
        if state[G_COST] < pso[P_DESIRED] or state[G_GENERATION] >= pso[P_MAX_GEN] \
                or state[G_SOLVED] > 0.0:
            break
        state[G_GENERATION] += 1.0
        ran += 1
        w = state[G_W]
        uniforms(rng, r[:2] if scalar else r)
        for p in range(p_count):
            for j in range(n):
                k = 0 if scalar else 2 * (p * n + j)
                vj = w * v[p, j] + c1 * r[k] * (best_x[p, j] - x[p, j]) \
                    + c2 * r[k + 1] * (global_x[j] - x[p, j])
                vj = min(max(vj, -vmax[j]), vmax[j])
                v[p, j] = vj
                x[p, j] = min(max(x[p, j] + vj, lower[j]), upper[j])
        lane_chain(links, prismatic, x, t, cs, none)
        if region:
            region_lane_costs(target, t, p_count, cfg, cost)
        else:
            lane_costs(target, t, p_count, objective, conversion, weight, cost)
        for p in range(p_count):
            if cost[p] < best_cost[p]:
                best_cost[p] = cost[p]
                for j in range(n):
                    best_x[p, j] = x[p, j]
        solved = -1
        if every > 0 and int(state[G_GENERATION]) % every == 0:
            nearest_rows(best_cost.reshape(1, p_count), np.ones(1), elite_count, elite)
            for k in range(elite_count):
                mq[k] = best_x[elite[k]]
            lm_init_with(links, prismatic, target, cfg, mq, mtips, mjac, merr, mscal, ZERO_I64,
                         elite_count, FALSE_B, work[WS_CHAIN])
            solved = lm_run_with(links, prismatic, limits, target, cfg, mq, mtips, mjac, merr,
                                 mscal, rng, elite_count, elite_count * int(cfg[C_MAX_ITER]),
                                 FIRST_I64, work)
            lane_chain(links, prismatic, mq, t, cs, none)
            if region:
                region_lane_costs(target, t, elite_count, cfg, cost)
            else:
                lane_costs(target, t, elite_count, objective, conversion, weight, cost)
            for k in range(elite_count):
                c = cost[k]
                if k == solved:              # the goal is met whatever the cost says
                    c = -np.inf
                if c < best_cost[elite[k]]:
                    best_cost[elite[k]] = c
                    best_x[elite[k]] = mq[k]
                    x[elite[k]] = mq[k]
        g = 0
        for p in range(1, p_count):
            if best_cost[p] < best_cost[g]:
                g = p
        if best_cost[g] < state[G_COST]:
            state[G_COST] = best_cost[g]
            global_x[:] = best_x[g]
        if state[G_COST] == -np.inf:     # a memetic row or (region) a particle met the goal
            state[G_SOLVED] = 1.0
            break
        state[G_W] = max(w - pso[P_W_STEP], pso[P_W_MIN])
    return ran
