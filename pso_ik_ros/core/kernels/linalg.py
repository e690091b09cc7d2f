"""Small dense linear algebra of the LM step and the null-space projection: Cholesky factor and
solve, the damped Gram matrix J J^T + d^2 I."""
from __future__ import annotations

import math

from numba import njit

from .layout import JIT

@njit(**JIT)
def cholesky(a, m):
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


@njit(**JIT)
def cholesky_solve(a, b, m):
    """Solve a y = b in place (b becomes y) for the SPD leading (m, m) block of a (destroyed)."""
    cholesky(a, m)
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


@njit(**JIT)
def damped_gram(j, m, n, damping2, a):
    """a[:m, :m] = J J^T + damping2 I for the first m rows of j (m, n)."""
    for i in range(m):
        for k in range(i + 1):
            s = 0.0
            for c in range(n):
                s += j[i, c] * j[k, c]
            a[i, k] = s
            a[k, i] = s
        a[i, i] += damping2


@njit(**JIT)
def null_space(jac, m, n, g, a, y, out):
    """Set out = (I - J^+ J) g for the first m rows of jac (6, n), J^+ = J^T (J J^T + 1e-6 I)^-1:
    the part of a joint motion g (n,) that leaves the tool where it is (to first order)."""
    damped_gram(jac, m, n, 1e-6, a)
    for i in range(m):
        s = 0.0
        for j in range(n):
            s += jac[i, j] * g[j]
        y[i] = s
    cholesky_solve(a, y, m)
    for j in range(n):
        s = g[j]
        for i in range(m):
            s -= jac[i, j] * y[i]
        out[j] = s
