"""The multi-tip kernel (:mod:`..multi`): Levenberg-Marquardt over the stacked residuals of
several tip goals of a tree (and of one tip's pose in another's frame), with active-set joint
limits and random restarts.

Goals: ``goal_tip`` (G,) int64, each goal's tip; ``targets`` (G, 4, 4); ``goal_cfg`` (G, C_SIZE)
each goal's LM settings (its region in C_REGION .. C_CONE: :func:`.pose.region_residual`);
``weights`` (G + 1,) each goal's weight, then the relative goal's. ``relative`` (3,) int64:
(1 if there is a relative goal, tip a, tip b), ``rel_pose`` (4, 4): tip b in tip a's frame.
Residual rows, 6 per goal (then 6 for the relative goal), each the weight times the serial
LM's residual (p_d - p [m], rot_scale times the rotation vector of R_d R^T [rad], or the
distance outside the region): the relative goal's is tip b's against the virtual target
T_a P, which moves with tip a. ``cfg`` (C_SIZE,): damping, step, rotation scale, tolerances
and the iterations of one start (C_MAX_ITER). ``errors`` (G + 1, 2): each goal's position [m]
and angle [rad] error (with a region: outside it); ``state`` (MU_SIZE,).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .layout import (C_DAMPING, C_MAX_ITER, C_MAX_STEP, C_REGION, C_ROT_SCALE, FALSE_B, JIT,
    MU_ATTEMPTS, MU_BEST_COST, MU_ITERATIONS, MU_SOLVED)
from .linalg import cholesky_solve, damped_gram
from .lm import DAMPING_DOWN, DAMPING_MIN, DAMPING_UP, RESTART_DAMPING
from .pose import pose_residual, project_rows, region_residual, within_tolerances
from .rng import uniform
from .tree import tips_fk_jacobian


@njit(**JIT)
def multi_scratch(tips, n, goals):
    """Scratch of :func:`multi_evaluate`: (q (1, n), poses (1, T, 4, 4), jac (1, T, 6, n),
    err (6 (G + 1),), jw (6 (G + 1), n), proj (2, 3, 3), virtual target (4, 4))."""
    rows = 6 * (goals + 1)
    return (np.empty((1, n)), np.empty((1, tips, 4, 4)), np.empty((1, tips, 6, n)),
            np.empty(rows), np.empty((rows, n)), np.empty((2, 3, 3)), np.empty((4, 4)))


@njit(**JIT)
def multi_evaluate(tree, goal_tip, targets, goal_cfg, weights, relative, rel_pose, cfg, q,
                   errors, scratch):
    """FK and Jacobians of q (n,) (copied into scratch's q), the stacked weighted residual into
    scratch's err and its Jacobian rows into jw (rows 0 .. m), each goal's errors into errors.
    Returns (cost = |err|^2, m rows, solved: every goal within cfg's tolerances)."""
    links, link_start, prismatic, index, index_start = tree
    q1, poses, jac, err, jw, proj, virtual = scratch
    n = q.shape[0]
    for j in range(n):
        q1[0, j] = q[j]
    tips_fk_jacobian(links, link_start, prismatic, index, index_start, q1, poses, jac)
    rot = cfg[C_ROT_SCALE]
    goals = goal_tip.shape[0]
    cost = 0.0
    solved = True
    m = 0
    for g in range(goals + relative[0]):
        e = err[m:m + 6]
        rows = jw[m:m + 6]
        if g < goals:
            k = goal_tip[g]
            pose, ja = poses[0, k], jac[0, k]
            for i in range(6):
                for j in range(n):
                    rows[i, j] = ja[i, j] * (1.0 if i < 3 else rot)
            if goal_cfg[g, C_REGION] > 0.0:
                _, position, angle = region_residual(targets[g], pose, goal_cfg[g], rot, FALSE_B,
                                                     e, proj)
                project_rows(proj, rows, 6, n, rows)
            else:
                _, position, angle = pose_residual(targets[g], pose, rot, FALSE_B, e)
        else:
            a, b = relative[1], relative[2]
            pa, pb = poses[0, a], poses[0, b]
            for r in range(3):
                for c in range(4):
                    s = pa[r, 3] if c == 3 else 0.0
                    for i in range(3):
                        s += pa[r, i] * rel_pose[i, c]
                    virtual[r, c] = s
            # the virtual target T_a P moves with tip a: e = p_v - p_b changes by
            # (J_a,lin - [d]x J_a,ang - J_b,lin) dq, d = p_v - p_a; its rotation by J_a,ang - J_b
            _, position, angle = pose_residual(virtual, pb, rot, FALSE_B, e)
            ja, jb = jac[0, a], jac[0, b]
            d0 = virtual[0, 3] - pa[0, 3]
            d1 = virtual[1, 3] - pa[1, 3]
            d2 = virtual[2, 3] - pa[2, 3]
            for j in range(n):
                w0, w1, w2 = ja[3, j], ja[4, j], ja[5, j]
                rows[0, j] = jb[0, j] - ja[0, j] + (d1 * w2 - d2 * w1)
                rows[1, j] = jb[1, j] - ja[1, j] + (d2 * w0 - d0 * w2)
                rows[2, j] = jb[2, j] - ja[2, j] + (d0 * w1 - d1 * w0)
                for i in range(3, 6):
                    rows[i, j] = (jb[i, j] - ja[i, j]) * rot
        w = weights[g]
        for i in range(6):
            e[i] *= w
            cost += e[i] * e[i]
            for j in range(n):
                rows[i, j] *= w
        errors[g, 0], errors[g, 1] = position, angle
        solved = solved and within_tolerances(cfg, position, angle)
        m += 6
    return cost, m, solved


@njit(**JIT)
def multi_run(tree, limits, goal_tip, targets, goal_cfg, weights, relative, rel_pose, cfg, q,
              best_q, errors, state, rng, attempts, random_first):
    """Up to ``attempts`` Levenberg-Marquardt starts: q (n,) first (unless ``random_first``),
    then random joints inside ``limits`` (2, n) drawn from ``rng`` (1,) uint64; each start
    takes cfg[C_MAX_ITER] steps at most and ends early when its damping passes
    RESTART_DAMPING (stalled). A step: J^T (J J^T + lambda^2 I)^-1 e on the stacked rows, a
    joint held at a limit by the descent direction J^T e dropped (the serial LM's active set),
    at most cfg[C_MAX_STEP] per joint, clamped into the limits; accepted if it lowers the cost.
    Returns the attempt that met every goal (q holds it, errors its errors), or -1 (q holds
    the last start's end). best_q (n,): the lowest-cost configuration seen, its cost in
    state[MU_BEST_COST] (inf before any: the caller's to set); state[MU_ITERATIONS],
    state[MU_ATTEMPTS] count up."""
    n = q.shape[0]
    goals = goal_tip.shape[0]
    scratch = multi_scratch(tip_count(tree), n, goals)
    cand_scratch = multi_scratch(tip_count(tree), n, goals)
    jw, err = scratch[4], scratch[3]
    rows = 6 * (goals + relative[0])
    a = np.empty((rows, rows))
    y = np.empty(rows)
    step = np.empty(n)
    cand = np.empty(n)
    cand_errors = np.empty_like(errors)
    lower, upper = limits[0], limits[1]
    for attempt in range(attempts):
        if attempt > 0 or random_first:
            for j in range(n):
                q[j] = lower[j] + uniform(rng) * (upper[j] - lower[j])
        state[MU_ATTEMPTS] += 1.0
        cost, m, solved = multi_evaluate(tree, goal_tip, targets, goal_cfg, weights, relative,
                                         rel_pose, cfg, q, errors, scratch)
        damping = cfg[C_DAMPING]
        for _ in range(int(cfg[C_MAX_ITER])):
            if solved or damping > RESTART_DAMPING:
                break
            for j in range(n):
                qj = q[j]
                if qj <= lower[j] or qj >= upper[j]:
                    descent = 0.0
                    for i in range(m):
                        descent += err[i] * jw[i, j]
                    if (qj <= lower[j] and descent < 0.0) or (qj >= upper[j] and descent > 0.0):
                        for i in range(m):
                            jw[i, j] = 0.0
            damped_gram(jw, m, n, damping * damping, a)
            for i in range(m):
                y[i] = err[i]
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
                cand[j] = min(max(q[j] + step[j] * shrink, lower[j]), upper[j])
            state[MU_ITERATIONS] += 1.0
            c_cost, _, c_solved = multi_evaluate(tree, goal_tip, targets, goal_cfg, weights,
                                                 relative, rel_pose, cfg, cand, cand_errors,
                                                 cand_scratch)
            if c_cost < cost:
                damping = max(damping * DAMPING_DOWN, DAMPING_MIN)
                q[:] = cand
                errors[:] = cand_errors
                cost, solved = c_cost, c_solved
                scratch, cand_scratch = cand_scratch, scratch
                jw, err = scratch[4], scratch[3]
            else:
                damping *= DAMPING_UP
        if cost < state[MU_BEST_COST]:
            state[MU_BEST_COST] = cost
            best_q[:] = q
        if solved:
            state[MU_SOLVED] = 1.0
            return attempt
    return -1


@njit(inline="always", **JIT)
def tip_count(tree):
    """The number of tips T of a tree's kernel arguments (links, link_start, ...)."""
    return tree[1].shape[0] - 1
