"""The chain kernel: FK, geometric Jacobians and joint frames of batches of configurations
(:mod:`..chain`), in lanes of LANES configurations."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .layout import JIT

# ------------------------------------------------------------------------------- chain

LANES = 64      # configurations per pass of the chain kernel in fk / fk_jacobian / frames


@njit(inline="always", **JIT)
def sincos(x):
    """(sin x, cos x) to 1 ulp for |x| < 2^20 (the joint limits keep it far inside): Cody-Waite
    reduction by pi/2 and fdlibm's minimax polynomials on [-pi/4, pi/4], branch-free so that a
    pass over many configurations vectorises (libm's sin and cos do not)."""
    k = math.floor(x * 0.6366197723675814 + 0.5)
    r = (x - k * 1.57079632673412561417) - k * 6.07710050650619224932e-11
    z = r * r
    s = r + r * z * (-1.66666666666666324348e-01 + z * (8.33333333332248946124e-03 + z * (
        -1.98412698298579493134e-04 + z * (2.75573137070700676789e-06 + z * (
            -2.50507602534068634195e-08 + z * 1.58969099521155010221e-10)))))
    c = 1.0 - 0.5 * z + z * z * (4.16666666666666019037e-02 + z * (
        -1.38888888888741095749e-03 + z * (2.48015872894767294178e-05 + z * (
            -2.75573143513906633035e-07 + z * (2.08757232129817482790e-09
                                               - z * 1.13596475577881948265e-11)))))
    quadrant = k - 4.0 * math.floor(k * 0.25)
    odd = quadrant == 1.0 or quadrant == 3.0
    sine = c if odd else s
    cosine = s if odd else c
    return (-sine if quadrant >= 2.0 else sine,
            -cosine if quadrant == 1.0 or quadrant == 2.0 else cosine)


@njit(**JIT)
def lane_chain(links, prismatic, q, t, cs, frames):
    """Tool poses of configurations q (P, n) into t (12, P), lane p holding the top three rows
    of pose p row by row; cs (2, P) scratch. Each joint is one pass over the lanes, so the
    passes vectorise across configurations (the swarm, a batch of poses) and a single row
    costs no more than scalar code. With frames (n, 12, P) (no rows: skipped), each joint's
    frame before it moves, same layout: z axis = entries 2, 6, 10; origin = 3, 7, 11."""
    count, n = q.shape
    keep = frames.shape[0] > 0
    for e in range(12):
        v = links[0, e // 4, e % 4]
        for p in range(count):
            t[e, p] = v
    for i in range(n):
        if keep:
            for e in range(12):
                for p in range(count):
                    frames[i, e, p] = t[e, p]
        if prismatic[i]:
            for p in range(count):
                qi = q[p, i]
                t[3, p] += qi * t[2, p]
                t[7, p] += qi * t[6, p]
                t[11, p] += qi * t[10, p]
        else:
            for p in range(count):
                cs[1, p], cs[0, p] = sincos(q[p, i])
            for o in range(0, 12, 4):               # T <- T Rz(q): columns 0 and 1 turn
                for p in range(count):
                    c, s_ = cs[0, p], cs[1, p]
                    x, y = t[o, p], t[o + 1, p]
                    t[o, p] = c * x + s_ * y
                    t[o + 1, p] = c * y - s_ * x
        a = links[i + 1]
        a00, a01, a02, a03 = a[0, 0], a[0, 1], a[0, 2], a[0, 3]
        a10, a11, a12, a13 = a[1, 0], a[1, 1], a[1, 2], a[1, 3]
        a20, a21, a22, a23 = a[2, 0], a[2, 1], a[2, 2], a[2, 3]
        for o in range(0, 12, 4):                   # T <- T A
            for p in range(count):
                f0, f1, f2 = t[o, p], t[o + 1, p], t[o + 2, p]
                t[o + 3, p] += f0 * a03 + f1 * a13 + f2 * a23
                t[o, p] = f0 * a00 + f1 * a10 + f2 * a20
                t[o + 1, p] = f0 * a01 + f1 * a11 + f2 * a21
                t[o + 2, p] = f0 * a02 + f1 * a12 + f2 * a22


@njit(**JIT)
def lane_tip(t, p, tip):
    """Lane p of t (12, P) into tip (3+, 4)."""
    for e in range(12):
        tip[e // 4, e % 4] = t[e, p]


@njit(**JIT)
def chain_jacobian(prismatic, frames, t, p, jac):
    """Geometric Jacobian (6, n) of lane p from the joint frames (n, 12, P) and tips t."""
    for i in range(frames.shape[0]):
        z0, z1, z2 = frames[i, 2, p], frames[i, 6, p], frames[i, 10, p]
        if prismatic[i]:
            jac[0, i], jac[1, i], jac[2, i] = z0, z1, z2
            jac[3, i] = jac[4, i] = jac[5, i] = 0.0
        else:
            d0 = t[3, p] - frames[i, 3, p]
            d1 = t[7, p] - frames[i, 7, p]
            d2 = t[11, p] - frames[i, 11, p]
            jac[0, i] = z1 * d2 - z2 * d1
            jac[1, i] = z2 * d0 - z0 * d2
            jac[2, i] = z0 * d1 - z1 * d0
            jac[3, i], jac[4, i], jac[5, i] = z0, z1, z2


@njit(**JIT)
def _last_row(pose):
    pose[3, 0] = pose[3, 1] = pose[3, 2] = 0.0
    pose[3, 3] = 1.0


@njit(**JIT)
def fk(links, prismatic, q, tips):
    """Tool poses of configurations q (P, n) into tips (P, 4, 4)."""
    fk_jacobian(links, prismatic, q, tips, np.empty((0, 6, q.shape[1])))


@njit(**JIT)
def fk_jacobian(links, prismatic, q, tips, jac):
    """Tool poses (P, 4, 4) and geometric Jacobians (P, 6, n) of q (P, n), in place; jac with
    no rows: the poses alone."""
    n = q.shape[1]
    with_jacobian = jac.shape[0] > 0
    t, cs = np.empty((12, LANES)), np.empty((2, LANES))
    fr = np.empty((n if with_jacobian else 0, 12, LANES))
    for first in range(0, q.shape[0], LANES):
        block = q[first:first + LANES]
        lane_chain(links, prismatic, block, t, cs, fr)
        for p in range(block.shape[0]):
            lane_tip(t, p, tips[first + p])
            _last_row(tips[first + p])
            if with_jacobian:
                chain_jacobian(prismatic, fr, t, p, jac[first + p])


@njit(**JIT)
def frames(links, prismatic, q, out):
    """Every joint's frame before it moves (z along its axis), then the tool: q (P, n) ->
    out (P, n + 1, 4, 4)."""
    n = q.shape[1]
    t, cs, fr = np.empty((12, LANES)), np.empty((2, LANES)), np.empty((n, 12, LANES))
    for first in range(0, q.shape[0], LANES):
        block = q[first:first + LANES]
        lane_chain(links, prismatic, block, t, cs, fr)
        for p in range(block.shape[0]):
            for i in range(n):
                for e in range(12):
                    out[first + p, i, e // 4, e % 4] = fr[i, e, p]
                _last_row(out[first + p, i])
            lane_tip(t, p, out[first + p, n])
            _last_row(out[first + p, n])


@njit(**JIT)
def chain_scratch(n):
    """Scratch of the chain for one row: t (12, 1), cs (2, 1), frames (n, 12, 1)."""
    return np.empty((12, 1)), np.empty((2, 1)), np.empty((n, 12, 1))
