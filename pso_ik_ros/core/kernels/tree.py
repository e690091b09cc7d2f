"""The tree kernel: the poses and Jacobians of several tips that share joints (a trunk), each
tip's chain run by the chain kernel (:func:`.chain.lane_chain`) over its own joints and its
Jacobian scattered into the columns of the tree's joints (zeros for the joints off its path)."""
from __future__ import annotations

import numpy as np
from numba import njit

from .chain import LANES, chain_jacobian, lane_chain, lane_tip
from .layout import JIT


@njit(**JIT)
def tips_fk_jacobian(links, link_start, prismatic, index, index_start, q, poses, jac):
    """Tip poses (P, T, 4, 4) and Jacobians (P, T, 6, N) of tree configurations q (P, N), in
    place; jac with no rows: the poses alone.

    Tip k's chain is ``links[link_start[k]:link_start[k + 1]]`` (n_k + 1, 3, 4) with
    ``prismatic[index_start[k]:index_start[k + 1]]`` (n_k,); its joint i is the tree's joint
    ``index[index_start[k] + i]``. Jacobian rows (v [m/s], omega [rad/s]) per unit joint speed,
    in the base frame."""
    count, n_all = q.shape
    tips = link_start.shape[0] - 1
    with_jacobian = jac.shape[0] > 0
    widest = 0
    for k in range(tips):
        widest = max(widest, index_start[k + 1] - index_start[k])
    t, cs = np.empty((12, LANES)), np.empty((2, LANES))
    fr = np.empty((widest if with_jacobian else 0, 12, LANES))
    own = np.empty((6, widest))
    for k in range(tips):
        lk = links[link_start[k]:link_start[k + 1]]
        i0, i1 = index_start[k], index_start[k + 1]
        nk = i1 - i0
        pk = prismatic[i0:i1]
        ik = index[i0:i1]
        qk = np.empty((LANES, nk))
        frk = fr[:nk] if with_jacobian else fr[:0]
        jk = own[:, :nk]
        for first in range(0, count, LANES):
            m = min(LANES, count - first)
            for p in range(m):
                for i in range(nk):
                    qk[p, i] = q[first + p, ik[i]]
            lane_chain(lk, pk, qk[:m], t, cs, frk)
            for p in range(m):
                pose = poses[first + p, k]
                lane_tip(t, p, pose)
                pose[3, 0] = pose[3, 1] = pose[3, 2] = 0.0
                pose[3, 3] = 1.0
                if with_jacobian:
                    chain_jacobian(pk, frk, t, p, jk)
                    out = jac[first + p, k]
                    for r in range(6):
                        for c in range(n_all):
                            out[r, c] = 0.0
                        for i in range(nk):
                            out[r, ik[i]] = jk[r, i]
