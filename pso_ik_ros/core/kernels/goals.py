"""The redundancy modes' joint goals (:data:`GOALS`: distance, limit margin, manipulability),
their weighted sum and its gradient, and the mode search (:mod:`..modes`)."""
from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from .chain import lane_chain, chain_jacobian, chain_scratch
from .collision import add_clearance_gradient, clearance_scratch, clearance_penalty
from .layout import (C_MAX_ITER, C_POSITION_ONLY, C_REGION, CM_A, CM_FIRST, EVERY_I64, FALSE_B,
    GS_CS, GS_FRAMES, GS_GRAM, GS_JAC, GS_LANES, GS_T, JIT, M_C1, M_C2, M_DESCENT_STEPS,
    M_FIRST_ITER, M_INERTIA, M_MOVE, M_STEP_MAX, M_STEP_MIN, MS_BEST, MS_GENERATION, ONE_I64,
    S_SOLVED, SW_BEST_F, SW_BEST_X, SW_F_NOW, SW_GLOBAL_X, SW_STATE, SW_STEP, SW_V, SW_X, WS_CHAIN,
    WS_ERR, WS_JAC, WS_JW, WS_PROJ, WS_Q, WS_SCAL, WS_TIP, WS_Y, ZERO_I64)
from .linalg import cholesky, damped_gram, null_space
from .lm import lm_init_with, lm_run_with, lm_workspace
from .pose import region_jacobian
from .rng import uniforms

# temperature of the soft minimum over the joints' margins whose gradient steers the margin
LIMIT_SOFTNESS = 0.02
# joint change of the manipulability's finite differences [rad]
MANIPULABILITY_STEP = 1e-6


@njit(inline="always", **JIT)
def _manipulability(jac, m, n, a):
    """sqrt(det(J J^T)) of the first m rows of jac (6, n) (Yoshikawa's measure): the product of
    the Cholesky diagonal of J J^T; 0 at a singularity."""
    damped_gram(jac, m, n, 0.0, a)
    return cholesky(a, m)


@njit(inline="always", **JIT)
def _margin(q, limits):
    """The smallest distance of a joint of q (n,) to its nearer limit, as a fraction of its
    range (0 at a limit, 0.5 with every joint mid-range)."""
    lowest = np.inf
    for j in range(q.shape[0]):
        span = limits[1, j] - limits[0, j]
        lowest = min(lowest, min(q[j] - limits[0, j], limits[1, j] - q[j]) / span)
    return lowest


# A goal's cost: (q (n,) [rad], jac (6, n) the geometric Jacobian at q, limits (2, n), ref (n,)
# the distance's reference, m (6, or 3: the position rows), a (6, 6) scratch) -> float, lower
# is better. Its gradient: (links, prismatic, limits, q, ref, w, m, g (n,), scratch (see
# gradient_scratch)) adds w times the cost's gradient to g. Both inline="always", as the
# helpers above: the sums below compile as one function, as if written out by hand (a call
# left inside an inlined goal keeps numba's reference counts of its arrays, ~10 ns a call).


@njit(inline="always", **JIT)
def _distance(q, jac, limits, ref, m, a):
    """||q - ref||_2 [rad]."""
    s = 0.0
    for j in range(q.shape[0]):
        s += (q[j] - ref[j]) ** 2
    return math.sqrt(s)


@njit(inline="always", **JIT)
def _distance_gradient(links, prismatic, limits, q, ref, w, m, g, scratch):
    """Analytic: (q - ref) / ||q - ref|| (none at ref)."""
    s = _distance(q, scratch[GS_JAC], limits, ref, m, scratch[GS_GRAM])
    if s > 1e-12:
        for j in range(q.shape[0]):
            g[j] += w * (q[j] - ref[j]) / s


@njit(inline="always", **JIT)
def _limits_cost(q, jac, limits, ref, m, a):
    """-(the smallest joint margin, _margin)."""
    return -_margin(q, limits)


@njit(inline="always", **JIT)
def _limits_gradient(links, prismatic, limits, q, ref, w, m, g, scratch):
    """Of a soft minimum (temperature LIMIT_SOFTNESS) of the joints' margins: the kinked
    minimum has no gradient towards the other joints."""
    lanes = scratch[GS_LANES]
    n = q.shape[0]
    lowest = _margin(q, limits)
    total = 0.0
    for j in range(n):
        span = limits[1, j] - limits[0, j]
        below = (q[j] - limits[0, j]) / span
        above = (limits[1, j] - q[j]) / span
        weight = math.exp(-(min(below, above) - lowest) / LIMIT_SOFTNESS)
        total += weight
        lanes[0, j] = weight * ((1.0 if below < above else -1.0) / span)
    for j in range(n):
        g[j] -= w * lanes[0, j] / total          # d(-softmin)/dq_j


@njit(inline="always", **JIT)
def _manipulability_cost(q, jac, limits, ref, m, a):
    """-sqrt(det(J J^T)) of the first m rows of jac."""
    return -_manipulability(jac, m, q.shape[0], a)


@njit(inline="always", **JIT)
def _manipulability_gradient(links, prismatic, limits, q, ref, w, m, g, scratch):
    """By forward differences (MANIPULABILITY_STEP, backwards at the upper limit), one chain
    pass over n + 1 lanes."""
    lanes, t, cs = scratch[GS_LANES], scratch[GS_T], scratch[GS_CS]
    fr, jac, a = scratch[GS_FRAMES], scratch[GS_JAC], scratch[GS_GRAM]
    n = q.shape[0]
    for k in range(n + 1):
        for j in range(n):
            lanes[k, j] = q[j]
    for k in range(n):
        h = MANIPULABILITY_STEP if q[k] + MANIPULABILITY_STEP <= limits[1, k] \
            else -MANIPULABILITY_STEP
        lanes[k + 1, k] += h
    lane_chain(links, prismatic, lanes, t, cs, fr)
    chain_jacobian(prismatic, fr, t, ZERO_I64, jac)
    base = _manipulability(jac, m, n, a)
    for k in range(n):
        chain_jacobian(prismatic, fr, t, k + 1, jac)
        g[k] -= w * (_manipulability(jac, m, n, a) - base) / (lanes[k + 1, k] - q[k])


class Goal(NamedTuple):
    """One joint goal of the redundancy modes (pick_ik's goals): a cost, lower is better."""

    name: str         # its mode's name, its Goals field, its goal_weights.<name> parameter
    meaning: str      # what the cost is, one line with its unit
    cost: Any         # compiled cost (see above)
    gradient: Any     # compiled gradient (see above)
    jacobian: bool    # whether the cost reads jac


# The goals, one entry each: the weight vectors of the kernels below list one weight per goal,
# in this order; :class:`..modes.Goals`, :mod:`..costs` and the node's parameters follow it.
# The kernels sum the goals' costs and gradients in this order too, which sets the last bits
# of a mix: the finite-difference manipulability last, as the search summed its gradient.
GOALS = (
    Goal("distance", "||q - ref||_2 [rad]: displacement from the seed (else mid-range)",
         _distance, _distance_gradient, False),
    Goal("limits", "-(min over joints of the distance to the nearer limit / range): 0 at a "
         "limit, -0.5 with every joint mid-range", _limits_cost, _limits_gradient, False),
    Goal("manipulability", "-sqrt(det(J J^T)), J the geometric Jacobian [m, rad] (its position "
         "rows with position_only): Yoshikawa's manipulability, negated",
         _manipulability_cost, _manipulability_gradient, True),
)
_JACOBIAN = tuple(goal.jacobian for goal in GOALS)


def _cost_sum(k=0):
    """A compiled (f, q, jac, limits, ref, weights, m, a) -> f + the weighted costs of goals
    k, k + 1, ... of GOALS, in order (a goal of weight 0 not evaluated): one inlined step per
    entry, so adding an entry adds its term."""
    if k == len(GOALS):
        @njit(inline="always")
        def done(f, q, jac, limits, ref, weights, m, a):
            return f
        return done
    cost, rest = GOALS[k].cost, _cost_sum(k + 1)

    @njit(inline="always")
    def step(f, q, jac, limits, ref, weights, m, a):
        if weights[k] != 0.0:
            f += weights[k] * cost(q, jac, limits, ref, m, a)
        return rest(f, q, jac, limits, ref, weights, m, a)
    return step


def _gradient_sum(k=0):
    """A compiled (links, prismatic, limits, q, ref, weights, m, g, scratch) that adds the
    weighted gradients of goals k, k + 1, ... of GOALS to g, in order (see _cost_sum)."""
    if k == len(GOALS):
        @njit(inline="always")
        def done(links, prismatic, limits, q, ref, weights, m, g, scratch):
            return None
        return done
    gradient, rest = GOALS[k].gradient, _gradient_sum(k + 1)

    @njit(inline="always")
    def step(links, prismatic, limits, q, ref, weights, m, g, scratch):
        if weights[k] != 0.0:
            gradient(links, prismatic, limits, q, ref, weights[k], m, g, scratch)
        rest(links, prismatic, limits, q, ref, weights, m, g, scratch)
    return step


_COST_SUM, _GRADIENT_SUM = _cost_sum(), _gradient_sum()


@njit(**JIT)
def _goal_cost(q, jac, limits, ref, weights, m, a):
    """The weighted sum of the goals' costs at joints q (n,) with Jacobian jac (6, n); weights
    (len(GOALS),), a goal of weight 0 not evaluated."""
    return _COST_SUM(0.0, q, jac, limits, ref, weights, m, a)


@njit(**JIT)
def goal_costs(links, prismatic, limits, q, ref, weights, position_only, out):
    """The weighted goals' cost (weights (len(GOALS),)) of every row of q (B, n) [rad] into
    out (B,); ``ref`` (n,): the configuration the distance is measured from."""
    n = q.shape[1]
    m = 3 if position_only else 6
    jac, a = np.empty((6, n)), np.empty((6, 6))
    t, cs, fr = chain_scratch(n)
    needs_jacobian = False
    for i in range(len(_JACOBIAN)):
        needs_jacobian = needs_jacobian or (_JACOBIAN[i] and weights[i] != 0.0)
    for b in range(q.shape[0]):
        if needs_jacobian:
            lane_chain(links, prismatic, q[b:b + 1], t, cs, fr)
            chain_jacobian(prismatic, fr, t, ZERO_I64, jac)
        out[b] = _goal_cost(q[b], jac, limits, ref, weights, m, a)


@njit(**JIT)
def gradient_scratch(n):
    """The gradients' scratch: lanes (n + 1, n), the chain's t, cs, frames over n + 1 lanes,
    jac (6, n), a (6, 6)."""
    return (np.empty((n + 1, n)), np.empty((12, n + 1)), np.empty((2, n + 1)),
            np.empty((n, 12, n + 1)), np.empty((6, n)), np.empty((6, 6)))


@njit(**JIT)
def _goal_gradient(links, prismatic, limits, q, ref, weights, m, g, scratch):
    """The gradient g (n,) of the weighted goals' cost at q (n,) (scratch: gradient_scratch)."""
    for j in range(q.shape[0]):
        g[j] = 0.0
    _GRADIENT_SUM(links, prismatic, limits, q, ref, weights, m, g, scratch)


@njit(**JIT)
def modes_run(links, prismatic, limits, target, cfg, descent_cfg, weights, ref, settings, vmax,
              swarm, rng, generations, rows, one, collision, cset, clear_now):
    """Up to ``generations`` generations of the swarm over a redundant arm's solution set, for
    the weighted goals' cost (weights (len(GOALS),); ``ref``: the distance's reference).
    ``swarm``, the tuple SW_* of :mod:`.layout`: particles x (P, n) [rad], velocities v,
    personal bests best_x, best_f (P,) (inf: none yet), global best global_x (n,), state
    [generation, global best cost], step (P,) each particle's null-space step [rad] and
    f_now (P,), all updated in place. ``rows`` (P rows) and ``one`` (one row): LM rows, each
    the tuple WS_Q .. WS_SCAL (q, tips, jac, err, scal). Each generation:

    1. (from the second one, if settings[M_MOVE]) the PSO move, eq. (1) with constant inertia,
       |v_j| <= vmax_j, clamped to the limits;
    2. every particle projected back onto the solution set by Levenberg-Marquardt (cfg,
       ``rows``: at most cfg[C_MAX_ITER] steps, settings[M_FIRST_ITER] in the first generation,
       which starts from afar; no restarts);
    3. each particle inside tolerance takes up to settings[M_DESCENT_STEPS] null-space steps
       down the cost's gradient, largest joint change step[p] (at least M_STEP_MAX / 4 at the
       start of a generation), each projected again
       (descent_cfg, ``one``) and kept only if it stays inside tolerance and lowers the
       cost; with a region (cfg[C_REGION]) the null space is that of the Jacobian's rows
       projected as the residual's (:func:`.pose.region_jacobian`): the region's freedom
       (the step then grows x 1.5, else halves, within [M_STEP_MIN, M_STEP_MAX]);
    4. f_now (P,): the cost of each particle, inf when outside tolerance; bests updated.

    With collision pairs (collision: see clearances; cset: K_*), a particle closer than the
    margin costs COLLISION_OFFSET + slope x depth more, and its null-space steps follow that
    term's gradient too (finite differences); clear_now (P,) gets each particle's clearance
    [m] (inf: no pairs, or outside tolerance).
    """
    x, v, best_x, best_f = swarm[SW_X], swarm[SW_V], swarm[SW_BEST_X], swarm[SW_BEST_F]
    global_x, state, step = swarm[SW_GLOBAL_X], swarm[SW_STATE], swarm[SW_STEP]
    f_now = swarm[SW_F_NOW]
    mq, mtips, mjac = rows[WS_Q], rows[WS_TIP], rows[WS_JAC]
    merr, mscal = rows[WS_ERR], rows[WS_SCAL]
    dq, dtips, djac, derr, dscal = one[WS_Q], one[WS_TIP], one[WS_JAC], one[WS_ERR], one[WS_SCAL]
    p_count, n = x.shape
    lower, upper = limits[0], limits[1]
    m = 3 if cfg[C_POSITION_ONLY] > 0.0 else 6
    work = lm_workspace(n)
    scratch = gradient_scratch(n)
    a, y, g, pg = np.empty((6, 6)), np.empty(6), np.empty(n), np.empty(n)
    r = np.empty(2 * n)
    inertia, c1, c2 = settings[M_INERTIA], settings[M_C1], settings[M_C2]
    descent = int(settings[M_DESCENT_STEPS])
    small, large = settings[M_STEP_MIN], settings[M_STEP_MAX]
    colliding = collision[CM_FIRST].shape[0] > 0
    any_cost = colliding
    for i in range(weights.shape[0]):
        any_cost = any_cost or weights[i] != 0.0
    cscratch = clearance_scratch(n, collision[CM_A].shape[0])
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
        lm_init_with(links, prismatic, target, project, mq, mtips, mjac, merr, mscal, ZERO_I64,
                     p_count, FALSE_B, work[WS_CHAIN])
        lm_run_with(links, prismatic, limits, target, project, mq, mtips, mjac, merr, mscal,
                    rng, p_count, p_count * int(project[C_MAX_ITER]), EVERY_I64, work)
        for p in range(p_count):
            x[p] = mq[p]
            clear_now[p] = np.inf
            if mscal[p, S_SOLVED] == 0.0:
                f_now[p] = np.inf
                continue
            f = _goal_cost(mq[p], mjac[p], limits, ref, weights, m, a)
            pen, c = 0.0, np.inf
            if colliding:
                pen, c = clearance_penalty(links, prismatic, mq[p:p + 1], collision, cset,
                                           cscratch)
                f += pen
            step[p] = max(step[p], 0.25 * large)         # a moved particle may go far again
            for _s in range(descent if any_cost else 0):
                _goal_gradient(links, prismatic, limits, mq[p], ref, weights, m, g, scratch)
                if pen > 0.0:
                    add_clearance_gradient(links, prismatic, mq[p:p + 1], collision, cset,
                                           cscratch, c, g, probe)
                if cfg[C_REGION] > 0.0:    # the region's freedom: the projected rows' null space
                    region_jacobian(target, mtips[p], cfg, mjac[p], m, n, work[WS_Y],
                                    work[WS_PROJ], work[WS_JW])
                    null_space(work[WS_JW], m, n, g, a, y, pg)
                else:
                    null_space(mjac[p], m, n, g, a, y, pg)
                largest = 0.0
                for j in range(n):
                    largest = max(largest, abs(pg[j]))
                if largest < 1e-12:
                    break
                for j in range(n):
                    dq[0, j] = min(max(mq[p, j] - step[p] * pg[j] / largest, lower[j]),
                                   upper[j])
                lm_init_with(links, prismatic, target, descent_cfg, dq, dtips, djac, derr, dscal,
                             ZERO_I64, ONE_I64, FALSE_B, work[WS_CHAIN])
                lm_run_with(links, prismatic, limits, target, descent_cfg, dq, dtips, djac,
                            derr, dscal, rng, ONE_I64, int(descent_cfg[C_MAX_ITER]), EVERY_I64,
                            work)
                fd, cd, pend = np.inf, np.inf, 0.0
                if dscal[0, S_SOLVED] > 0.0:
                    fd = _goal_cost(dq[0], djac[0], limits, ref, weights, m, a)
                    if colliding:
                        pend, cd = clearance_penalty(links, prismatic, dq[0:1], collision,
                                                     cset, cscratch)
                        fd += pend
                if fd < f:
                    f, pen, c = fd, pend, cd
                    mq[p] = dq[0]
                    mjac[p] = djac[0]
                    mtips[p] = dtips[0]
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
