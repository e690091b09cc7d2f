"""Capsule distances, the clearance of configurations (:mod:`..collision`) and the penalty of
the modes' search."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .chain import lane_chain, chain_scratch
from .layout import CM_A, JIT, K_MARGIN, K_WEIGHT

# ------------------------------------------------------------------------------- collision


@njit(inline="always", **JIT)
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


@njit(**JIT)
def capsule_distances(a0, a1, ra, b0, b1, rb, out):
    """Signed distances [m] of capsule pairs into out (N,): capsule k of a runs a0[k] -> a1[k]
    ((N, 3) each) with radius ra[k], of b likewise; negative: the depth of the overlap along
    the closest points' line. Spheres are capsules with a0 == a1."""
    for k in range(out.shape[0]):
        out[k] = _segment_distance(a0[k], a1[k], b0[k], b1[k]) - ra[k] - rb[k]


@njit(**JIT)
def _clearance(links, prismatic, q, collision, t, cs, fr, wa, wb, pose):
    """(clearance [m], closest pair k or -1) of one configuration q (1, n); see clearances.
    Scratch: t, cs, fr (chain_scratch), wa, wb (C, 3), pose (12,)."""
    body, a, b, radius, first, second = collision
    n = q.shape[1]
    if first.shape[0] == 0:
        return np.inf, -1
    lane_chain(links, prismatic, q, t, cs, fr)
    for c in range(a.shape[0]):
        j = body[c]
        for e in range(12):
            if j <= 0:
                pose[e] = 1.0 if e in (0, 5, 10) else 0.0
            elif j < n:
                pose[e] = fr[j, e, 0]
            else:
                pose[e] = t[e, 0]
        _place(pose, a, b, c, wa, wb)
    return _closest(wa, wb, radius, first, second)


@njit(inline="always", **JIT)
def _place(pose, a, b, c, wa, wb):
    """Capsule c's end points a[c], b[c] (in its body's frame) moved by pose (12,) (the top
    three rows of its body's pose, row by row) into wa[c], wb[c] [m]."""
    for r in range(3):
        wa[c, r] = pose[4 * r] * a[c, 0] + pose[4 * r + 1] * a[c, 1] \
            + pose[4 * r + 2] * a[c, 2] + pose[4 * r + 3]
        wb[c, r] = pose[4 * r] * b[c, 0] + pose[4 * r + 1] * b[c, 1] \
            + pose[4 * r + 2] * b[c, 2] + pose[4 * r + 3]


@njit(inline="always", **JIT)
def _closest(wa, wb, radius, first, second):
    """(smallest signed distance [m], its pair k or -1) over the capsule pairs (first[k],
    second[k]) of capsules already placed in the base frame (wa, wb (C, 3))."""
    lowest, which = np.inf, -1
    for k in range(first.shape[0]):
        i, j = first[k], second[k]
        d = _segment_distance(wa[i], wb[i], wa[j], wb[j]) - radius[i] - radius[j]
        if d < lowest:
            lowest, which = d, k
    return lowest, which


@njit(**JIT)
def clearance_scratch(n, capsules):
    t, cs, fr = chain_scratch(n)
    return t, cs, fr, np.empty((capsules, 3)), np.empty((capsules, 3)), np.empty(12)


@njit(**JIT)
def clearances(links, prismatic, q, collision, out, closest):
    """The clearance of every configuration q (P, n) [rad] into out (P,) [m]: the smallest
    signed distance over the capsule pairs (first[k], second[k]) (K,), and that pair's index
    k into closest (P,) (-1 with no pairs: out is inf). collision = (body, a, b, radius,
    first, second): capsule c runs a[c] -> b[c] ((C, 3), in its body's frame) with radius[c];
    body[c] is 0 for the base and -1 for the world (both fixed), j in 1 .. n - 1 for the body
    moved by joints 0 .. j - 1 (the frame of joint j before it moves), n for the last one (the
    tool frame)."""
    t, cs, fr, wa, wb, pose = clearance_scratch(q.shape[1], collision[CM_A].shape[0])
    for p in range(q.shape[0]):
        out[p], closest[p] = _clearance(links, prismatic, q[p:p + 1], collision, t, cs, fr, wa,
                                        wb, pose)


@njit(**JIT)
def tree_clearances(tree, bodies, q, collision, out, closest):
    """:func:`clearances` of a kinematic tree's configurations q (P, N) [rad]: tree = (links,
    link_start, prismatic, index, index_start) (:attr:`..tree.RobotTree.kernel_args`, tip k's
    chain and its joints in the tree), bodies = (body_tip, body_frame) (N + 1,)
    (:attr:`..tree.RobotTree.body_args`): body b > 0 rides on frame body_frame[b] of tip
    body_tip[b]'s chain (its tool frame when that is n_k); body 0 (the base) and -1 (the world)
    are fixed. out (P,) [m], closest (P,) as :func:`clearances`."""
    links, link_start, prismatic, index, index_start = tree
    body_tip, body_frame = bodies
    body, a, b, radius, first, second = collision
    widest = 0
    for k in range(link_start.shape[0] - 1):
        widest = max(widest, index_start[k + 1] - index_start[k])
    t, cs, fr = chain_scratch(widest)
    wa, wb, pose = np.empty((a.shape[0], 3)), np.empty((a.shape[0], 3)), np.empty(12)
    qk = np.empty((1, widest))
    for p in range(q.shape[0]):
        if first.shape[0] == 0:
            out[p], closest[p] = np.inf, -1
            continue
        for c in range(a.shape[0]):
            if body[c] <= 0:
                for e in range(12):
                    pose[e] = 1.0 if e in (0, 5, 10) else 0.0
                _place(pose, a, b, c, wa, wb)
        for k in range(link_start.shape[0] - 1):
            i0, i1 = index_start[k], index_start[k + 1]
            nk = i1 - i0
            for i in range(nk):
                qk[0, i] = q[p, index[i0 + i]]
            lane_chain(links[link_start[k]:link_start[k + 1]], prismatic[i0:i1], qk[:, :nk], t,
                       cs, fr[:nk])
            for c in range(a.shape[0]):
                j = body[c]
                if j <= 0 or body_tip[j] != k:
                    continue
                f = body_frame[j]
                for e in range(12):
                    pose[e] = fr[f, e, 0] if f < nk else t[e, 0]
                _place(pose, a, b, c, wa, wb)
        out[p], closest[p] = _closest(wa, wb, radius, first, second)


# cost added to any configuration closer than the margin: a clear one always ranks first
COLLISION_OFFSET = 1e3
# joint change of the clearance's finite differences [rad]
CLEARANCE_STEP = 1e-4


@njit(**JIT)
def clearance_penalty(links, prismatic, q, collision, cset, cscratch):
    """(penalty, clearance [m]) of one configuration q (1, n): 0 when clear of the margin,
    else COLLISION_OFFSET + cset[K_WEIGHT] * (margin - clearance)."""
    t, cs, fr, wa, wb, pose = cscratch
    c, _ = _clearance(links, prismatic, q, collision, t, cs, fr, wa, wb, pose)
    if c >= cset[K_MARGIN]:
        return 0.0, c
    return COLLISION_OFFSET + cset[K_WEIGHT] * (cset[K_MARGIN] - c), c


@njit(**JIT)
def add_clearance_gradient(links, prismatic, q, collision, cset, cscratch, c, g, probe):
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
