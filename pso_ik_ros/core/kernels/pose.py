"""Pose residuals and errors, quaternions and rotation matrices, the paper's pose costs
(:mod:`..costs`, :mod:`..rotations`)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .chain import LANES
from .layout import (C_BOX, C_CONE, C_ORI_TOL, C_POS_TOL, C_POSITION_ONLY, C_REGION,
    C_ROT_BOUND, C_ROT_SCALE, CONV_PAPER, JIT, OBJ_INVARIANT, OBJ_MATRIX, OBJ_QUATERNION,
    REGION_CONE, TRUE_B)

# ------------------------------------------------------------------------------- residuals


@njit(**JIT)
def pose_residual(target, tip, rot_scale, position_only, err):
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


@njit(**JIT)
def rotation_vector(m):
    """The rotation vector (x, y, z) [rad] of the rotation matrix m (3+, 3+) and its angle
    [rad], exact from 0 to pi (past 90 degrees the axis comes from the symmetric part)."""
    v0 = 0.5 * (m[2, 1] - m[1, 2])
    v1 = 0.5 * (m[0, 2] - m[2, 0])
    v2 = 0.5 * (m[1, 0] - m[0, 1])
    sine = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    cosine = 0.5 * (m[0, 0] + m[1, 1] + m[2, 2] - 1.0)
    angle = math.atan2(sine, cosine)
    if cosine > 0.0:
        scale = angle / sine if sine > 1e-12 else 1.0
        return v0 * scale, v1 * scale, v2 * scale, angle
    # symmetric part = cos I + (1 - cos) a a^T: the axis a from its largest diagonal's column
    k = 0
    for i in range(1, 3):
        if m[i, i] > m[k, k]:
            k = i
    a = np.empty(3)
    for i in range(3):
        a[i] = 0.5 * (m[i, k] + m[k, i]) - (cosine if i == k else 0.0)
    norm = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    if a[0] * v0 + a[1] * v1 + a[2] * v2 < 0.0:
        norm = -norm
    return a[0] * angle / norm, a[1] * angle / norm, a[2] * angle / norm, angle


@njit(**JIT)
def _outside(value, half_width):
    """(the part of ``value`` beyond +-half_width, 1.0 if the row stays in the step: outside,
    or a zero half-width; else 0.0). Continuous at the boundary."""
    excess = abs(value) - half_width
    if excess > 0.0:
        return (excess if value > 0.0 else -excess), 1.0
    return 0.0, (1.0 if half_width == 0.0 else 0.0)


@njit(**JIT)
def region_residual(target, tip, cfg, rot_scale, position_only, err, proj):
    """The weighted residual of tip (3+, 4) outside the region cfg[C_REGION] about target
    (4, 4), into err (6,), base frame as :func:`pose_residual`'s: zero inside, continuous at
    the boundary. Position: e = R_d^T (p_d - p) per target axis, minus the half-width
    cfg[C_BOX + i] toward 0 (sign(e) max(|e| - h, 0)); err = R_d of that. Orientation:
    REGION_BOUNDS: the rotation vector phi of R_d^T R (target frame) per component, minus
    cfg[C_ROT_BOUND + i] the same way, err = -rot_scale R_d of it; REGION_CONE: the angle
    between the z axes beyond cfg[C_CONE], about u = z_tool x z_target (rot_scale times).
    proj (2, 3, 3): the matrices that turn the Jacobian's linear and angular rows into this
    residual's (base frame): R_d D R_d^T, D the rows outside (or of zero half-width);
    R_d D J_l^-1(phi) R_d^T (J_l^-1 the rotation vector's inverse left Jacobian); the cone's
    u u^T. Returns (cost = |err|^2, distance outside the box [m], outside the orientation
    bounds [rad])."""
    d = np.empty(3)
    for a in range(3):
        d[a] = target[a, 3] - tip[a, 3]
    r = np.empty(3)
    sel = np.empty(3)
    for i in range(3):
        e = target[0, i] * d[0] + target[1, i] * d[1] + target[2, i] * d[2]
        r[i], sel[i] = _outside(e, cfg[C_BOX + i])
    pos2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    for a in range(3):
        err[a] = target[a, 0] * r[0] + target[a, 1] * r[1] + target[a, 2] * r[2]
        for b in range(3):
            proj[0, a, b] = (target[a, 0] * sel[0] * target[b, 0]
                             + target[a, 1] * sel[1] * target[b, 1]
                             + target[a, 2] * sel[2] * target[b, 2])
    if cfg[C_REGION] == REGION_CONE:
        z0, z1, z2 = tip[0, 2], tip[1, 2], tip[2, 2]
        c0 = z1 * target[2, 2] - z2 * target[1, 2]
        c1 = z2 * target[0, 2] - z0 * target[2, 2]
        c2 = z0 * target[1, 2] - z1 * target[0, 2]
        sine = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        beta = math.atan2(sine, z0 * target[0, 2] + z1 * target[1, 2] + z2 * target[2, 2])
        angle = max(beta - cfg[C_CONE], 0.0)
        if sine > 1e-12:
            u0, u1, u2 = c0 / sine, c1 / sine, c2 / sine
        else:                   # the z axes (anti)parallel: any axis across the target's z
            u0, u1, u2 = target[0, 0], target[1, 0], target[2, 0]
        on = 1.0 if angle > 0.0 else 0.0
        u = (u0, u1, u2)
        for a in range(3):
            err[3 + a] = rot_scale * angle * u[a]
            for b in range(3):
                proj[1, a, b] = on * u[a] * u[b]
    else:
        m = np.empty((3, 3))           # R_d^T R
        for a in range(3):
            for b in range(3):
                m[a, b] = (target[0, a] * tip[0, b] + target[1, a] * tip[1, b]
                           + target[2, a] * tip[2, b])
        phi0, phi1, phi2, theta = rotation_vector(m)
        phi = (phi0, phi1, phi2)
        for i in range(3):
            r[i], sel[i] = _outside(phi[i], cfg[C_ROT_BOUND + i])
        angle = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        for a in range(3):
            err[3 + a] = -rot_scale * (target[a, 0] * r[0] + target[a, 1] * r[1]
                                       + target[a, 2] * r[2])
        # J_l^-1(phi) = I - [phi]/2 + c [phi]^2, [phi]^2 = phi phi^T - theta^2 I
        if theta < 1e-4:
            c = 1.0 / 12.0
        else:
            c = (1.0 / (theta * theta) - (1.0 + math.cos(theta))
                 / (2.0 * theta * max(math.sin(theta), 1e-3)))
        for a in range(3):              # m = D J_l^-1 (target frame), row a selected
            for b in range(3):
                jl = c * phi[a] * phi[b] + ((1.0 - c * theta * theta) if a == b else 0.0)
                skew = 0.0
                if (a + 1) % 3 == b:
                    skew = -phi[3 - a - b]
                elif (b + 1) % 3 == a:
                    skew = phi[3 - a - b]
                m[a, b] = sel[a] * (jl - 0.5 * skew)
        for a in range(3):              # R_d m R_d^T
            for b in range(3):
                s = 0.0
                for i in range(3):
                    for j in range(3):
                        s += target[a, i] * m[i, j] * target[b, j]
                proj[1, a, b] = s
    if position_only:
        err[3] = err[4] = err[5] = 0.0
        return pos2, math.sqrt(pos2), angle
    return (pos2 + err[3] * err[3] + err[4] * err[4] + err[5] * err[5], math.sqrt(pos2),
            angle)


@njit(**JIT)
def within_tolerances(cfg, position, angle):
    """The solution test of LM settings cfg: position [m] <= cfg[C_POS_TOL] and angle [rad]
    <= cfg[C_ORI_TOL] (the angle not tested with cfg[C_POSITION_ONLY])."""
    return position <= cfg[C_POS_TOL] and (cfg[C_POSITION_ONLY] > 0.0 or angle <= cfg[C_ORI_TOL])


@njit(**JIT)
def region_lane_costs(target, t, count, cfg, out):
    """The swarm's cost with a region (cfg[C_REGION] > 0): for lanes 0 .. count of t (12, P),
    into out, the cost of :func:`region_residual` (|err|^2 [m^2], the orientation weighted by
    cfg[C_ROT_SCALE] [m/rad]: the distance outside the region that the memetic LM step
    minimises), or -inf for a lane inside the region to the tolerances
    (:func:`within_tolerances`): solved, as a memetic row that meets them."""
    tip, err, proj = np.empty((3, 4)), np.empty(6), np.empty((2, 3, 3))
    rot_scale, position_only = cfg[C_ROT_SCALE], cfg[C_POSITION_ONLY] > 0.0
    for p in range(count):
        for e in range(12):
            tip[e // 4, e % 4] = t[e, p]
        cost, position, angle = region_residual(target, tip, cfg, rot_scale, position_only, err,
                                                proj)
        out[p] = -np.inf if within_tolerances(cfg, position, angle) else cost


@njit(**JIT)
def region_jacobian(target, tip, cfg, jac, m, n, err, proj, out):
    """The first m rows of the Jacobian jac (6, n) projected as :func:`region_residual`'s
    residual (its proj) at tip (3+, 4), into out (6, n); err (6,), proj (2, 3, 3): scratch."""
    region_residual(target, tip, cfg, 1.0, m == 3, err, proj)
    project_rows(proj, jac, m, n, out)


@njit(**JIT)
def project_rows(proj, rows, m, n, out):
    """Each block of three of the first m rows of rows (6, n) times its 3 x 3 projection
    proj (2, 3, 3) (linear rows, then angular), into out (6, n); out may be rows."""
    for j in range(n):
        for block in range(m // 3):
            a0, a1, a2 = rows[3 * block, j], rows[3 * block + 1, j], rows[3 * block + 2, j]
            for i in range(3):
                out[3 * block + i, j] = (proj[block, i, 0] * a0 + proj[block, i, 1] * a1
                                         + proj[block, i, 2] * a2)


@njit(**JIT)
def pose_errors(targets, poses, position, angle):
    """Position error [m] and geodesic angle [rad] of poses (P, 4, 4) against targets (P, 4, 4)
    (or one (1, 4, 4) target for every pose), into position (P,) and angle (P,)."""
    err = np.empty(6)
    one = targets.shape[0] == 1
    for p in range(poses.shape[0]):
        _, position[p], angle[p] = pose_residual(targets[0] if one else targets[p], poses[p], 1.0,
                                                 TRUE_B, err)


# ------------------------------------------------------------------------------- quaternions


@njit(inline="always", **JIT)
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


@njit(**JIT)
def quaternions(matrices, conversion, out):
    """Quaternions (P, 4) of rotations (P, 3+, 3+) into out; see _quaternion."""
    for p in range(matrices.shape[0]):
        r = matrices[p]
        out[p, 0], out[p, 1], out[p, 2], out[p, 3] = _quaternion(
            r[0, 0], r[0, 1], r[0, 2], r[1, 0], r[1, 1], r[1, 2], r[2, 0], r[2, 1], r[2, 2],
            conversion)


@njit(**JIT)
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


@njit(**JIT)
def lane_costs(target, t, count, objective, conversion, weight, out):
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


@njit(**JIT)
def pose_costs(target, poses, objective, conversion, weight, out):
    """The objective of poses (P, 3+, 4) against target (4, 4) into out (P,) [paper units]."""
    t = np.empty((12, LANES))
    for first in range(0, poses.shape[0], LANES):
        count = min(LANES, poses.shape[0] - first)
        for p in range(count):
            for e in range(12):
                t[e, p] = poses[first + p, e // 4, e % 4]
        lane_costs(target, t, count, objective, conversion, weight, out[first:first + count])
