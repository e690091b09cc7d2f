"""Compiled kernels (numba) for every hot loop: chain FK and Jacobian, pose residuals and costs,
batched Levenberg-Marquardt with active-set limits and restarts, the swarm, self-motion.

Each kernel is the one implementation of its idea: the numpy-level functions in ``chain``,
``costs``, ``rotations``, ``local``, ``pso`` and ``planner`` call these and keep only set-up.
All are ``@njit(cache=True, nogil=True)``: compiled once per machine (cached beside this file),
and they release the GIL, so the node's service and a Path run in parallel on two cores.

Shapes and units (metres, radians; prismatic joint values in metres):

- a chain is ``links`` (n + 1, 3, 4): ``links[0]`` the first joint's frame in the base frame,
  ``links[i + 1]`` the next joint's frame (for the last joint, the tool) in the moved frame of
  joint i, every joint frame turned so that the joint moves about / along its z axis; and
  ``prismatic`` (n,) int64, 1 for a slide. ``limits`` (2, n): lower, upper.
- a target is a (4, 4) pose; the residual of a pose is (p_d - p [m], rotation vector of
  R_d R^T [rad]), the orientation part weighted by ``rotation_scale`` [m/rad] in the LM cost.
- LM state of k rows: ``q`` (k, n); ``tips`` (k, 3, 4); ``jac`` (k, 6, n) geometric Jacobians
  (v [m/s], omega [rad/s] per unit joint speed); ``err`` (k, 6) weighted residuals; ``scal``
  (k, 8), see the ``S_*`` column names below. ``cfg`` (C_SIZE,) float64, see ``C_*``.
- ``rng`` (1,) uint64: the state of a splitmix64 generator owned by the caller.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

_JIT = dict(cache=True, nogil=True)

# cfg columns (LM settings, float64)
C_DAMPING, C_MAX_STEP, C_ROT_SCALE, C_POS_TOL, C_ORI_TOL, C_POSITION_ONLY, C_RESTART, \
    C_MAX_ITER = range(8)
C_SIZE = 8
# scal columns (per-row LM state)
S_COST, S_DAMPING, S_POSITION, S_ANGLE, S_PRIORITY, S_ITERATIONS, S_SLOW, S_SOLVED = range(8)
S_SIZE = 8
# lm_run modes
FIRST, EVERY, FAST = 0, 1, 2
# lm_run results besides a row index
BUDGET_USED, EXHAUSTED = -1, -2
# objectives of pose_costs / the swarm
OBJ_QUATERNION, OBJ_MATRIX, OBJ_INVARIANT, OBJ_POSITION = 0, 1, 2, 3
CONV_PAPER, CONV_SHEPPERD = 0, 1
# A row whose step cut its cost by less than this factor is slow: its priority grows by
# SLOW_PENALTY, so rows that converge take the next iterations (best-first scheduling).
SLOW_RATIO = 0.1
SLOW_PENALTY = 4.0
FAST_SEED_ITERATIONS = 8
# Constants that kernels pass to other kernels, typed as serving passes them (int64, bool): a
# Python literal (0, False, FIRST) would compile the callee once more for Literal[int](0), and
# each extra signature of the LM costs seconds of the first start. numpy scalars are not
# literals, so every caller shares one signature.
_ZERO, _ONE = np.int64(0), np.int64(1)
_FALSE, _TRUE = np.bool_(False), np.bool_(True)
_FIRST, _EVERY, _FAST = np.int64(FIRST), np.int64(EVERY), np.int64(FAST)


# ------------------------------------------------------------------------------- random


_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_MIX1, _MIX2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)


@njit(inline="always", **_JIT)
def _mix(z):
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(**_JIT)
def uniforms(rng, out):
    """Fill out (m,) with the next m draws of :func:`uniform`, in a loop that vectorises
    (splitmix64 is counter-based: draw i mixes state + (i + 1) * gamma)."""
    base = rng[0]
    m = out.shape[0]
    for i in range(m):
        out[i] = _mix(base + np.uint64(i + 1) * _GAMMA)
    rng[0] = base + np.uint64(m) * _GAMMA


@njit(inline="always", **_JIT)
def uniform(rng):
    """One double in [0, 1) from the splitmix64 state rng (1,) uint64, advanced in place."""
    z = rng[0] + _GAMMA
    rng[0] = z
    return _mix(z)


# ------------------------------------------------------------------------------- chain

LANES = 64      # configurations per pass of the chain kernel in fk / fk_jacobian / frames


@njit(inline="always", **_JIT)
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


@njit(**_JIT)
def _chain(links, prismatic, q, t, cs, frames):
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


@njit(**_JIT)
def _tip(t, p, tip):
    """Lane p of t (12, P) into tip (3+, 4)."""
    for e in range(12):
        tip[e // 4, e % 4] = t[e, p]


@njit(**_JIT)
def _jacobian(prismatic, frames, t, p, jac):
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


@njit(**_JIT)
def _last_row(pose):
    pose[3, 0] = pose[3, 1] = pose[3, 2] = 0.0
    pose[3, 3] = 1.0


@njit(**_JIT)
def fk(links, prismatic, q, tips):
    """Tool poses of configurations q (P, n) into tips (P, 4, 4)."""
    fk_jacobian(links, prismatic, q, tips, np.empty((0, 6, q.shape[1])))


@njit(**_JIT)
def fk_jacobian(links, prismatic, q, tips, jac):
    """Tool poses (P, 4, 4) and geometric Jacobians (P, 6, n) of q (P, n), in place; jac with
    no rows: the poses alone."""
    n = q.shape[1]
    with_jacobian = jac.shape[0] > 0
    t, cs = np.empty((12, LANES)), np.empty((2, LANES))
    fr = np.empty((n if with_jacobian else 0, 12, LANES))
    for first in range(0, q.shape[0], LANES):
        block = q[first:first + LANES]
        _chain(links, prismatic, block, t, cs, fr)
        for p in range(block.shape[0]):
            _tip(t, p, tips[first + p])
            _last_row(tips[first + p])
            if with_jacobian:
                _jacobian(prismatic, fr, t, p, jac[first + p])


@njit(**_JIT)
def frames(links, prismatic, q, out):
    """Every joint's frame before it moves (z along its axis), then the tool: q (P, n) ->
    out (P, n + 1, 4, 4)."""
    n = q.shape[1]
    t, cs, fr = np.empty((12, LANES)), np.empty((2, LANES)), np.empty((n, 12, LANES))
    for first in range(0, q.shape[0], LANES):
        block = q[first:first + LANES]
        _chain(links, prismatic, block, t, cs, fr)
        for p in range(block.shape[0]):
            for i in range(n):
                for e in range(12):
                    out[first + p, i, e // 4, e % 4] = fr[i, e, p]
                _last_row(out[first + p, i])
            _tip(t, p, out[first + p, n])
            _last_row(out[first + p, n])


# ------------------------------------------------------------------------------- residuals


@njit(**_JIT)
def _residual(target, tip, rot_scale, position_only, err):
    """Weighted residual of tip (3+, 4) against target (4, 4) into err (6,): p_d - p [m], then
    rot_scale * the rotation vector of R_d R^T. Returns (cost = |err|^2, position error [m],
    geodesic angle [rad], exact from 0 to 180 degrees)."""
    d0 = target[0, 3] - tip[0, 3]
    d1 = target[1, 3] - tip[1, 3]
    d2 = target[2, 3] - tip[2, 3]
    err[0], err[1], err[2] = d0, d1, d2
    pos2 = d0 * d0 + d1 * d1 + d2 * d2
    # M = R_d R^T: M[a, b] = sum_j R_d[a, j] R[b, j]; only its skew part and trace are needed
    m = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            m[a, b] = (target[a, 0] * tip[b, 0] + target[a, 1] * tip[b, 1]
                       + target[a, 2] * tip[b, 2])
    v0 = 0.5 * (m[2, 1] - m[1, 2])
    v1 = 0.5 * (m[0, 2] - m[2, 0])
    v2 = 0.5 * (m[1, 0] - m[0, 1])
    sine = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    angle = math.atan2(sine, 0.5 * (m[0, 0] + m[1, 1] + m[2, 2] - 1.0))
    if position_only:
        err[3] = err[4] = err[5] = 0.0
        return pos2, math.sqrt(pos2), angle
    scale = rot_scale * (angle / sine if sine > 1e-12 else 1.0)
    err[3], err[4], err[5] = v0 * scale, v1 * scale, v2 * scale
    return pos2 + err[3] * err[3] + err[4] * err[4] + err[5] * err[5], math.sqrt(pos2), angle


@njit(**_JIT)
def pose_errors(targets, poses, position, angle):
    """Position error [m] and geodesic angle [rad] of poses (P, 4, 4) against targets (P, 4, 4)
    (or one (1, 4, 4) target for every pose), into position (P,) and angle (P,)."""
    err = np.empty(6)
    one = targets.shape[0] == 1
    for p in range(poses.shape[0]):
        _, position[p], angle[p] = _residual(targets[0] if one else targets[p], poses[p], 1.0,
                                             _TRUE, err)


# ------------------------------------------------------------------------------- quaternions


@njit(inline="always", **_JIT)
def _quaternion(m00, m01, m02, m10, m11, m12, m20, m21, m22, conversion):
    """Unit quaternion (w, x, y, z) of a rotation given by its entries. CONV_SHEPPERD: exact
    for every rotation, w >= 0. CONV_PAPER: the paper's eqs. (7)-(9) with eq. (8) corrected,
    sgn(0) = +1; its signs are arbitrary at 180 degrees."""
    if conversion == CONV_PAPER:
        w = 0.5 * math.sqrt(max(m00 + m11 + m22 + 1.0, 0.0))
        x = 0.5 * math.sqrt(max(m00 - m11 - m22 + 1.0, 0.0))
        y = 0.5 * math.sqrt(max(m11 - m00 - m22 + 1.0, 0.0))
        z = 0.5 * math.sqrt(max(m22 - m00 - m11 + 1.0, 0.0))
        # -0.0 counts as +0: sgn(0) = +1
        return (w, x if m21 - m12 >= 0.0 else -x, y if m02 - m20 >= 0.0 else -y,
                z if m10 - m01 >= 0.0 else -z)
    t0 = 1.0 + m00 + m11 + m22
    t1 = 1.0 + m00 - m11 - m22
    t2 = 1.0 - m00 + m11 - m22
    t3 = 1.0 - m00 - m11 + m22
    if t0 >= t1 and t0 >= t2 and t0 >= t3:
        w, x, y, z = t0, m21 - m12, m02 - m20, m10 - m01
    elif t1 >= t2 and t1 >= t3:
        w, x, y, z = m21 - m12, t1, m01 + m10, m02 + m20
    elif t2 >= t3:
        w, x, y, z = m02 - m20, m01 + m10, t2, m12 + m21
    else:
        w, x, y, z = m10 - m01, m02 + m20, m12 + m21, t3
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        norm = -norm
    return w / norm, x / norm, y / norm, z / norm


@njit(**_JIT)
def quaternions(matrices, conversion, out):
    """Quaternions (P, 4) of rotations (P, 3+, 3+) into out; see _quaternion."""
    for p in range(matrices.shape[0]):
        r = matrices[p]
        out[p, 0], out[p, 1], out[p, 2], out[p, 3] = _quaternion(
            r[0, 0], r[0, 1], r[0, 2], r[1, 0], r[1, 1], r[1, 2], r[2, 0], r[2, 1], r[2, 2],
            conversion)


@njit(**_JIT)
def rotation_matrices(q, out):
    """Rotation matrices (P, 3, 3) of quaternions q (P, 4) (w, x, y, z; normalised here) into
    out."""
    for p in range(q.shape[0]):
        w, x, y, z = q[p, 0], q[p, 1], q[p, 2], q[p, 3]
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / norm, x / norm, y / norm, z / norm
        r = out[p]
        r[0, 0], r[0, 1] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z)
        r[0, 2], r[1, 0] = 2 * (x * z + w * y), 2 * (x * y + w * z)
        r[1, 1], r[1, 2] = 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
        r[2, 0], r[2, 1] = 2 * (x * z - w * y), 2 * (y * z + w * x)
        r[2, 2] = 1 - 2 * (x * x + y * y)


# ------------------------------------------------------------------------------- costs


@njit(**_JIT)
def _costs(target, t, count, objective, conversion, weight, out):
    """The swarm's objective of lanes 0 .. count of t (12, P) into out: position error [mm]
    plus ``weight`` times the orientation term of ``objective`` (the paper's units, eqs.
    10-14). One pass over the lanes per objective, so it vectorises like the chain."""
    qd = _quaternion(target[0, 0], target[0, 1], target[0, 2], target[1, 0], target[1, 1],
                     target[1, 2], target[2, 0], target[2, 1], target[2, 2], conversion)
    px, py, pz = target[0, 3], target[1, 3], target[2, 3]
    for p in range(count):
        d0, d1, d2 = px - t[3, p], py - t[7, p], pz - t[11, p]
        out[p] = 1000.0 * math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if objective == OBJ_QUATERNION:
        for p in range(count):
            w, x, y, z = _quaternion(t[0, p], t[1, p], t[2, p], t[4, p], t[5, p], t[6, p],
                                     t[8, p], t[9, p], t[10, p], conversion)
            e1, e2, e3 = qd[1] - x, qd[2] - y, qd[3] - z
            out[p] += weight * (abs(qd[0] - w) + math.sqrt(e1 * e1 + e2 * e2 + e3 * e3))
    elif objective == OBJ_MATRIX:
        for p in range(count):
            total = 0.0
            for e in range(12):
                if e % 4 != 3:
                    total += abs(target[e // 4, e % 4] - t[e, p])
            out[p] += weight * total
    elif objective == OBJ_INVARIANT:
        # |R_d - R|_F = 2 sqrt(2) sin(theta / 2): arcsin of it is theta / 2, the distance of
        # q_d to the nearer of +-q on the unit sphere, full precision near 0
        for p in range(count):
            total = 0.0
            for e in range(12):
                if e % 4 != 3:
                    diff = target[e // 4, e % 4] - t[e, p]
                    total += diff * diff
            out[p] += weight * math.asin(min(math.sqrt(total) / (2.0 * math.sqrt(2.0)), 1.0))


@njit(**_JIT)
def pose_costs(target, poses, objective, conversion, weight, out):
    """The objective of poses (P, 3+, 4) against target (4, 4) into out (P,) [paper units]."""
    t = np.empty((12, LANES))
    for first in range(0, poses.shape[0], LANES):
        count = min(LANES, poses.shape[0] - first)
        for p in range(count):
            for e in range(12):
                t[e, p] = poses[first + p, e // 4, e % 4]
        _costs(target, t, count, objective, conversion, weight, out[first:first + count])


# ------------------------------------------------------------------------------- LM


@njit(**_JIT)
def _cholesky(a, m):
    """The lower Cholesky factor of the SPD leading (m, m) block of a, in place (a pivot that is
    not positive becomes 1e-300). Returns the product of the pivots, sqrt(det), 0 when one
    was not positive."""
    product = 1.0
    for j in range(m):
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        if s > 0.0:
            d = math.sqrt(s)
            product *= d
        else:
            d = 1e-300
            product = 0.0
        a[j, j] = d
        for i in range(j + 1, m):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d
    return product


@njit(**_JIT)
def _chol_solve(a, b, m):
    """Solve a y = b in place (b becomes y) for the SPD leading (m, m) block of a (destroyed)."""
    _cholesky(a, m)
    for i in range(m):
        s = b[i]
        for k in range(i):
            s -= a[i, k] * b[k]
        b[i] = s / a[i, i]
    for i in range(m - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, m):
            s -= a[k, i] * b[k]
        b[i] = s / a[i, i]


@njit(**_JIT)
def _row_scratch(n):
    """Scratch of the chain for one row: t (12, 1), cs (2, 1), frames (n, 12, 1)."""
    return np.empty((12, 1)), np.empty((2, 1)), np.empty((n, 12, 1))


@njit(**_JIT)
def _damped_gram(j, m, n, damping2, a):
    """a[:m, :m] = J J^T + damping2 I for the first m rows of j (m, n)."""
    for i in range(m):
        for k in range(i + 1):
            s = 0.0
            for c in range(n):
                s += j[i, c] * j[k, c]
            a[i, k] = s
            a[k, i] = s
        a[i, i] += damping2


@njit(**_JIT)
def _evaluate(links, prismatic, target, cfg, q, tips, jac, err, scal, r, scratch):
    """FK, Jacobian and residual of row r into its state (cost, errors, solved flag)."""
    t, cs, fr = scratch
    _chain(links, prismatic, q[r:r + 1], t, cs, fr)
    _tip(t, _ZERO, tips[r])
    _jacobian(prismatic, fr, t, _ZERO, jac[r])
    _score(target, cfg, tips, err, scal, r)


@njit(**_JIT)
def _score(target, cfg, tips, err, scal, r):
    """Residual, cost and solved flag of row r from its tip."""
    cost, position, angle = _residual(target, tips[r], cfg[C_ROT_SCALE],
                                      cfg[C_POSITION_ONLY] > 0.0, err[r])
    scal[r, S_COST], scal[r, S_POSITION], scal[r, S_ANGLE] = cost, position, angle
    ok = position <= cfg[C_POS_TOL] and (cfg[C_POSITION_ONLY] > 0.0 or angle <= cfg[C_ORI_TOL])
    scal[r, S_SOLVED] = 1.0 if ok else 0.0


@njit(**_JIT)
def lm_init(links, prismatic, target, cfg, q, tips, jac, err, scal, first, count, known):
    """Start rows first .. first + count: clip q into the limits is the caller's; compute FK and
    Jacobian (unless ``known``: tips and jac hold them already), residuals, costs; damping
    cfg[C_DAMPING], priority = cost, no iterations yet."""
    _lm_init(links, prismatic, target, cfg, q, tips, jac, err, scal, first, count, known,
             _row_scratch(q.shape[1]))


@njit(**_JIT)
def _lm_init(links, prismatic, target, cfg, q, tips, jac, err, scal, first, count, known,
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


@njit(**_JIT)
def _lm_iterate(links, prismatic, limits, target, cfg, q, tips, jac, err, scal, rng, r, w):
    """One Levenberg-Marquardt step of row r. A joint held at a limit by the descent direction
    J^T e keeps still (its column goes: an active set). The step is accepted if it lowers the
    cost (damping / 0.3), else the row stays and damps harder (x 10); with cfg[C_RESTART] a
    row whose damping passes 1e2 restarts from random joints (TRAC-IK's random restarts).
    w: scratch (candidate q, tip, jac, err, scal rows at index 0; a, y, step, jw; the chain's)."""
    wq, wtip, wjac, werr, wscal, a, y, step, jw, scratch = w
    n = q.shape[1]
    m = 3 if cfg[C_POSITION_ONLY] > 0.0 else 6
    lower, upper = limits[0], limits[1]
    rot = cfg[C_ROT_SCALE]
    for i in range(m):
        scale = 1.0 if i < 3 else rot
        for j in range(n):
            jw[i, j] = jac[r, i, j] * scale
    for j in range(n):
        qj = q[r, j]
        if qj <= lower[j] or qj >= upper[j]:
            descent = 0.0
            for i in range(m):
                descent += err[r, i] * jw[i, j]
            if (qj <= lower[j] and descent < 0.0) or (qj >= upper[j] and descent > 0.0):
                for i in range(m):
                    jw[i, j] = 0.0
    _damped_gram(jw, m, n, scal[r, S_DAMPING] * scal[r, S_DAMPING], a)
    for i in range(m):
        y[i] = err[r, i]
    _chol_solve(a, y, m)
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
    _evaluate(links, prismatic, target, cfg, wq, wtip, wjac, werr, wscal, _ZERO, scratch)
    old = scal[r, S_COST]
    better = wscal[0, S_COST] < old
    damping = scal[r, S_DAMPING]
    if better:
        damping = max(damping * 0.3, 1e-6)
    else:
        damping *= 10.0
        if cfg[C_RESTART] > 0.0 and damping > 1e2:     # a fresh random start, whatever its cost
            for j in range(n):
                wq[0, j] = lower[j] + uniform(rng) * (upper[j] - lower[j])
            _evaluate(links, prismatic, target, cfg, wq, wtip, wjac, werr, wscal, _ZERO, scratch)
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


@njit(**_JIT)
def _workspace(n):
    """Scratch of the LM step (see _lm_iterate), allocated once per kernel call."""
    return (np.empty((1, n)), np.empty((1, 3, 4)), np.empty((1, 6, n)), np.empty((1, 6)),
            np.empty((1, S_SIZE)), np.empty((6, 6)), np.empty(6), np.empty(n), np.empty((6, n)),
            _row_scratch(n))


@njit(**_JIT)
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
    return _lm_run(links, prismatic, limits, target, cfg, q, tips, jac, err, scal, rng, rows,
                   budget, mode, _workspace(q.shape[1]))


@njit(**_JIT)
def _lm_run(links, prismatic, limits, target, cfg, q, tips, jac, err, scal, rng, rows, budget,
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
                               rng, _ZERO, w)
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


@njit(**_JIT)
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


@njit(**_JIT)
def target_distance(target):
    """Distance [m] of a (4, 4) target's position from the base origin; NaN when any entry of
    the target is not finite."""
    for a in range(4):
        for b in range(4):
            if not math.isfinite(target[a, b]):
                return np.nan
    return math.sqrt(target[0, 3] ** 2 + target[1, 3] ** 2 + target[2, 3] ** 2)


@njit(**_JIT)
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


# solve_first: what ``out`` holds, and its status codes
O_STATUS, O_ANSWER, O_STARTED, O_ITERATIONS, O_ROW, O_COST, O_DISTANCE, O_JOINT = range(8)
O_SIZE = 8
RAN, TARGET_NOT_FINITE, OUT_OF_REACH, SEED_NOT_FINITE, SEED_OUTSIDE = range(5)


@njit(**_JIT)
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


@njit(**_JIT)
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
    _costs(target, t, _ONE, objective[0], objective[1], objective[2], cost)
    return answer, started, iterations, i, cost[0]


@njit(**_JIT)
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
    w = _workspace(q.shape[1])
    scratch = w[9]
    if seeded:
        _lm_init(links, prismatic, target, cfg, q, tips, jac, err, scal, _ZERO, _ONE, _FALSE,
                 scratch)
        if _lm_run(links, prismatic, limits, target, cfg, q, tips, jac, err, scal, rng, _ONE,
                   budget, _FAST, w) == 0:
            return 0, 1
        first = 1
    count = k - first
    if count == 0:
        return _lm_run(links, prismatic, limits, target, cfg, q, tips, jac, err, scal, rng, k,
                       budget, _FIRST, w), k
    n = q.shape[1]
    if features.shape[1] == 0:
        for r in range(first, k):
            for j in range(n):
                q[r, j] = limits[0, j] + uniform(rng) * (limits[1, j] - limits[0, j])
        _lm_init(links, prismatic, target, cfg, q, tips, jac, err, scal, first, count, _FALSE,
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
        _lm_init(links, prismatic, target, cfg, q, tips, jac, err, scal, first, count, _TRUE,
                 scratch)
    return _lm_run(links, prismatic, limits, target, cfg, q, tips, jac, err, scal, rng, k,
                   budget, _FIRST, w), k


# ------------------------------------------------------------------------------- self-motion


@njit(**_JIT)
def _null_space(jac, m, n, g, a, y, out):
    """Set out = (I - J^+ J) g for the first m rows of jac (6, n), J^+ = J^T (J J^T + 1e-6 I)^-1:
    the part of a joint motion g (n,) that leaves the tool where it is (to first order)."""
    _damped_gram(jac, m, n, 1e-6, a)
    for i in range(m):
        s = 0.0
        for j in range(n):
            s += jac[i, j] * g[j]
        y[i] = s
    _chol_solve(a, y, m)
    for j in range(n):
        s = g[j]
        for i in range(m):
            s -= jac[i, j] * y[i]
        out[j] = s


@njit(**_JIT)
def self_motion(links, prismatic, limits, q, gain, position_only):
    """One null-space step (I - J^+ J) for rows q (B, n) [rad], in place: joints in the outer
    20 % of their range are pulled towards mid-range, harder the closer to a limit (``gain``:
    the pull at the limit, a fraction of the range); the tool does not move to first order."""
    n = q.shape[1]
    m = 3 if position_only else 6
    lower, upper = limits[0], limits[1]
    jac = np.empty((6, n))
    t, cs, fr = _row_scratch(n)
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
        _chain(links, prismatic, q[b:b + 1], t, cs, fr)
        _jacobian(prismatic, fr, t, _ZERO, jac)
        _null_space(jac, m, n, pull, a, y, step)
        for j in range(n):
            q[b, j] = min(max(q[b, j] + step[j], lower[j]), upper[j])


@njit(**_JIT)
def smooth_path(links, prismatic, limits, targets, cfg, q, weights, seed, seed_weight, max_step,
                sweeps):
    """Smooth a path q (N, n) [rad], one solution per pose of targets (N, 4, 4), in place:
    Gauss-Seidel sweeps in which each point moves in its pose's null space towards the midpoint
    of its neighbours (an end point towards its one neighbour; the first also towards ``seed``
    with ``seed_weight``), is projected back onto its pose by LM (cfg, no restarts), and keeps
    the move only if it stays within tolerance, no joint step to a neighbour exceeds
    ``max_step`` [rad] and its cost falls by 0.1 % at least: sum_j weights_j dq_j^2 over its
    two steps, plus
    seed_weight ||q_0 - seed|| for the first point. Stops after ``sweeps`` sweeps or one with
    no move kept; returns the moves kept."""
    count, n = q.shape
    m = 3 if cfg[C_POSITION_ONLY] > 0.0 else 6
    lower, upper = limits[0], limits[1]
    work = _workspace(n)
    rq, rtips, rjac = np.empty((1, n)), np.empty((1, 3, 4)), np.empty((1, 6, n))
    rerr, rscal = np.empty((1, 6)), np.empty((1, S_SIZE))
    t, cs, fr = _row_scratch(n)
    jac, a, y = np.empty((6, n)), np.empty((6, 6)), np.empty(6)
    g, pg = np.empty(n), np.empty(n)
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
            _chain(links, prismatic, q[i:i + 1], t, cs, fr)
            _jacobian(prismatic, fr, t, _ZERO, jac)
            _null_space(jac, m, n, g, a, y, pg)
            for j in range(n):
                rq[0, j] = min(max(q[i, j] + pg[j], lower[j]), upper[j])
            _lm_init(links, prismatic, targets[i], cfg, rq, rtips, rjac, rerr, rscal, _ZERO, _ONE,
                     _FALSE, work[9])
            _lm_run(links, prismatic, limits, targets[i], cfg, rq, rtips, rjac, rerr, rscal,
                    no_restarts, _ONE, int(cfg[C_MAX_ITER]), _EVERY, work)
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


# ------------------------------------------------------------------------------- redundancy

# weights of the mode search's terms, (W_SIZE,) float64, each term a cost (lower is better):
# ||q - ref||_2 [rad], -sqrt(det(J J^T)) (manipulability), -min over joints of the distance to
# the nearer limit / range (limit margin)
W_DISTANCE, W_MANIPULABILITY, W_LIMITS = range(3)
W_SIZE = 3
# mode search settings (float64), see modes.SearchParams
M_INERTIA, M_C1, M_C2, M_MOVE, M_DESCENT_STEPS, M_STEP_MIN, M_STEP_MAX, M_FIRST_ITER = range(8)
M_SIZE = 8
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
    colliding = collision[4].shape[0] > 0
    any_cost = weights[W_DISTANCE] != 0.0 or weights[W_MANIPULABILITY] != 0.0 \
        or weights[W_LIMITS] != 0.0 or colliding
    cscratch = _clearance_scratch(n, collision[1].shape[0])
    probe = np.empty((1, n))
    for _ in range(generations):
        if state[0] > 0.0 and settings[M_MOVE] > 0.0:
            for p in range(p_count):
                uniforms(rng, r)
                personal = best_f[p] < np.inf
                social = state[1] < np.inf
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
        if state[0] == 0.0:
            project = cfg.copy()
            project[C_MAX_ITER] = settings[M_FIRST_ITER]
        state[0] += 1.0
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
            if f < state[1]:
                state[1] = f
                global_x[:] = x[p]


# ------------------------------------------------------------------------------- collision


@njit(inline="always", **_JIT)
def _segment_distance(p1, q1, p2, q2):
    """The distance [m] between segments p1 -> q1 and p2 -> q2 ((3,) each; a point is a
    segment of zero length): Ericson's closest points (Real-Time Collision Detection 5.1.9)."""
    d1x, d1y, d1z = q1[0] - p1[0], q1[1] - p1[1], q1[2] - p1[2]
    d2x, d2y, d2z = q2[0] - p2[0], q2[1] - p2[1], q2[2] - p2[2]
    rx, ry, rz = p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    s = 0.0
    t = 0.0
    if a <= 1e-18 and e <= 1e-18:
        pass
    elif a <= 1e-18:
        t = min(max(f / e, 0.0), 1.0)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= 1e-18:
            s = min(max(-c / a, 0.0), 1.0)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            denom = a * e - b * b
            s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-18 * a * e else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((b - c) / a, 0.0), 1.0)
    x = rx + d1x * s - d2x * t
    y = ry + d1y * s - d2y * t
    z = rz + d1z * s - d2z * t
    return math.sqrt(x * x + y * y + z * z)


@njit(**_JIT)
def capsule_distances(a0, a1, ra, b0, b1, rb, out):
    """Signed distances [m] of capsule pairs into out (N,): capsule k of a runs a0[k] -> a1[k]
    ((N, 3) each) with radius ra[k], of b likewise; negative: the depth of the overlap along
    the closest points' line. Spheres are capsules with a0 == a1."""
    for k in range(out.shape[0]):
        out[k] = _segment_distance(a0[k], a1[k], b0[k], b1[k]) - ra[k] - rb[k]


@njit(**_JIT)
def _clearance(links, prismatic, q, collision, t, cs, fr, wa, wb, pose):
    """(clearance [m], closest pair k or -1) of one configuration q (1, n); see clearances.
    Scratch: t, cs, fr (_row_scratch), wa, wb (C, 3), pose (12,)."""
    body, a, b, radius, first, second = collision
    n = q.shape[1]
    if first.shape[0] == 0:
        return np.inf, -1
    _chain(links, prismatic, q, t, cs, fr)
    for c in range(a.shape[0]):
        j = body[c]
        for e in range(12):
            if j <= 0:
                pose[e] = 1.0 if e in (0, 5, 10) else 0.0
            elif j < n:
                pose[e] = fr[j, e, 0]
            else:
                pose[e] = t[e, 0]
        for r in range(3):
            wa[c, r] = pose[4 * r] * a[c, 0] + pose[4 * r + 1] * a[c, 1] \
                + pose[4 * r + 2] * a[c, 2] + pose[4 * r + 3]
            wb[c, r] = pose[4 * r] * b[c, 0] + pose[4 * r + 1] * b[c, 1] \
                + pose[4 * r + 2] * b[c, 2] + pose[4 * r + 3]
    lowest, which = np.inf, -1
    for k in range(first.shape[0]):
        i, j = first[k], second[k]
        d = _segment_distance(wa[i], wb[i], wa[j], wb[j]) - radius[i] - radius[j]
        if d < lowest:
            lowest, which = d, k
    return lowest, which


@njit(**_JIT)
def _clearance_scratch(n, capsules):
    t, cs, fr = _row_scratch(n)
    return t, cs, fr, np.empty((capsules, 3)), np.empty((capsules, 3)), np.empty(12)


@njit(**_JIT)
def clearances(links, prismatic, q, collision, out, closest):
    """The clearance of every configuration q (P, n) [rad] into out (P,) [m]: the smallest
    signed distance over the capsule pairs (first[k], second[k]) (K,), and that pair's index
    k into closest (P,) (-1 with no pairs: out is inf). collision = (body, a, b, radius,
    first, second): capsule c runs a[c] -> b[c] ((C, 3), in its body's frame) with radius[c];
    body[c] is 0 for the base and -1 for the world (both fixed), j in 1 .. n - 1 for the body
    moved by joints 0 .. j - 1 (the frame of joint j before it moves), n for the last one (the
    tool frame)."""
    t, cs, fr, wa, wb, pose = _clearance_scratch(q.shape[1], collision[1].shape[0])
    for p in range(q.shape[0]):
        out[p], closest[p] = _clearance(links, prismatic, q[p:p + 1], collision, t, cs, fr, wa,
                                        wb, pose)


# collision settings of modes_run (float64): the margin [m] and the penalty's slope [1/m]
K_MARGIN, K_WEIGHT = range(2)
K_SIZE = 2
# cost added to any configuration closer than the margin: a clear one always ranks first
COLLISION_OFFSET = 1e3
# joint change of the clearance's finite differences [rad]
CLEARANCE_STEP = 1e-4


@njit(**_JIT)
def _penalty(links, prismatic, q, collision, cset, cscratch):
    """(penalty, clearance [m]) of one configuration q (1, n): 0 when clear of the margin,
    else COLLISION_OFFSET + cset[K_WEIGHT] * (margin - clearance)."""
    t, cs, fr, wa, wb, pose = cscratch
    c, _ = _clearance(links, prismatic, q, collision, t, cs, fr, wa, wb, pose)
    if c >= cset[K_MARGIN]:
        return 0.0, c
    return COLLISION_OFFSET + cset[K_WEIGHT] * (cset[K_MARGIN] - c), c


@njit(**_JIT)
def _add_clearance_gradient(links, prismatic, q, collision, cset, cscratch, c, g, probe):
    """Add to g (n,) the gradient of the penalty's slope term at q (1, n), clearance c, by forward
    differences (probe: (1, n) scratch)."""
    t, cs, fr, wa, wb, pose = cscratch
    n = q.shape[1]
    for k in range(n):
        for j in range(n):
            probe[0, j] = q[0, j]
        probe[0, k] += CLEARANCE_STEP
        ck, _ = _clearance(links, prismatic, probe, collision, t, cs, fr, wa, wb, pose)
        g[k] -= cset[K_WEIGHT] * (ck - c) / CLEARANCE_STEP


# ------------------------------------------------------------------------------- swarm

# pso settings (float64), see PsoParams
P_W_STEP, P_W_MIN, P_C1, P_C2, P_SCALAR_R, P_DESIRED, P_MAX_GEN, P_MEMETIC_EVERY, \
    P_MEMETIC_ELITE = range(9)
P_SIZE = 9
# swarm state (float64): generation, inertia w, global best cost, stop flag (1 goal met by a
# memetic step)
G_GENERATION, G_W, G_COST, G_SOLVED = range(4)


@njit(**_JIT)
def swarm_costs(links, prismatic, target, objective, conversion, weight, x, cost):
    """The objective (paper units) of every particle x (P, n) into cost (P,)."""
    count = x.shape[0]
    t, cs = np.empty((12, count)), np.empty((2, count))
    _chain(links, prismatic, x, t, cs, np.empty((0, 12, count)))
    _costs(target, t, count, objective, conversion, weight, cost)


@njit(**_JIT)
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
    Returns the generations run in this call."""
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
    work = _workspace(n)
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
        _chain(links, prismatic, x, t, cs, none)
        _costs(target, t, p_count, objective, conversion, weight, cost)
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
            _lm_init(links, prismatic, target, cfg, mq, mtips, mjac, merr, mscal, _ZERO,
                     elite_count, _FALSE, work[9])
            solved = _lm_run(links, prismatic, limits, target, cfg, mq, mtips, mjac, merr, mscal,
                             rng, elite_count, elite_count * int(cfg[C_MAX_ITER]), _FIRST, work)
            _chain(links, prismatic, mq, t, cs, none)
            _costs(target, t, elite_count, objective, conversion, weight, cost)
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
        if solved >= 0:
            state[G_SOLVED] = 1.0
            break
        state[G_W] = max(w - pso[P_W_STEP], pso[P_W_MIN])
    return ran
