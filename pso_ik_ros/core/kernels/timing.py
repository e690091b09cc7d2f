"""Time-optimal timing of a joint path and the peaks of the controller's quintic
(:mod:`..timing`).

:func:`topp_run` times one run of moving points from rest to rest: a cubic spline q(s) through
the points against their chord length s [rad] (not-a-knot ends, as scipy's CubicSpline that
toppra uses), then TOPP-RA (Pham & Pham 2018) on ``grid`` stages per segment: x = sdot^2,
u = sddot constant per stage, x_{i+1} = x_i + 2 ds_i u_i, per joint |q'_j| sqrt(x) <= vmax_j at
the grid points and |q''_j x + q'_j u| <= amax_j at both ends of each stage (toppra's
"interpolation" discretisation: with the limits at the stage's start only, "collocation", the
controller's acceleration at a point, the mean of the two stages beside it, exceeds the limit
where the path switches from accelerating to braking). For a fixed x the feasible u is an
interval [max l(x), min h(x)] of lines in x, and x = 0, u = 0 is always feasible, so the
largest controllable x of a stage is the smallest of the bounds every (lower, upper) pair of
lines gives: no LP, O(n^2) per stage.
:func:`quintic_peaks` is the largest |v| / vmax and |a| / amax on the quintic Hermite spline
through the points (:func:`..timing.sample_quintic`, the same formulas), sampled in a loop.
:func:`quintic_positions` samples its positions (the tool's deviation along it:
:func:`..timing.time_within_deviation`).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .layout import JIT, TOPP_OK, TOPP_STALLED


@njit(**JIT)
def spline_slopes(ss, q, slopes):
    """Slopes q'(s) (M, n) at the knots of the C2 cubic spline through q (M, n) at the strictly
    increasing ``ss`` (M,), written into ``slopes``: not-a-knot at both ends (for M = 3 the
    parabola through the points, for M = 2 the line), as scipy's CubicSpline."""
    m, n = q.shape
    h = np.empty(m - 1)
    for i in range(m - 1):
        h[i] = ss[i + 1] - ss[i]
    delta = np.empty((m - 1, n))
    for i in range(m - 1):
        for j in range(n):
            delta[i, j] = (q[i + 1, j] - q[i, j]) / h[i]
    if m == 2:
        for j in range(n):
            slopes[0, j] = slopes[1, j] = delta[0, j]
        return
    if m == 3:
        for j in range(n):
            c = (delta[1, j] - delta[0, j]) / (h[0] + h[1])
            slopes[0, j] = delta[0, j] - c * h[0]
            slopes[1, j] = delta[0, j] + c * h[0]
            slopes[2, j] = delta[0, j] + c * (h[0] + 2.0 * h[1])
        return
    # rows 1 .. m-2: h_i m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_{i-1} m_{i+1}
    #                  = 3 (h_i delta_{i-1} + h_{i-1} delta_i);
    # the not-a-knot rows give m_0 and m_{m-1} from their neighbours, substituted into rows 1
    # and m-2 (which stay diagonally dominant); Thomas algorithm on the m-2 inner slopes.
    last = m - 1
    d0, dl = h[0] + h[1], h[last - 2] + h[last - 1]
    b0, bl = np.empty(n), np.empty(n)
    for j in range(n):
        b0[j] = ((h[0] + 2.0 * d0) * h[1] * delta[0, j] + h[0] ** 2 * delta[1, j]) / d0
        bl[j] = (h[last - 1] ** 2 * delta[last - 2, j]
                 + (2.0 * dl + h[last - 1]) * h[last - 2] * delta[last - 1, j]) / dl
    cp = np.empty(m)
    dp = np.empty((m, n))
    for i in range(1, last):
        lower, diag, upper = h[i], 2.0 * (h[i - 1] + h[i]), h[i - 1]
        if i == 1:                                   # m_0 eliminated
            lower, diag = 0.0, d0
        if i == last - 1:                            # m_{m-1} eliminated (i > 1 as m >= 4)
            upper, diag = 0.0, dl
        denom = diag - (lower * cp[i - 1] if i > 1 else 0.0)
        cp[i] = upper / denom
        for j in range(n):
            r = 3.0 * (h[i] * delta[i - 1, j] + h[i - 1] * delta[i, j])
            if i == 1:
                r -= b0[j]
            if i == last - 1:
                r -= bl[j]
            dp[i, j] = (r - (lower * dp[i - 1, j] if i > 1 else 0.0)) / denom
    for j in range(n):
        slopes[last - 1, j] = dp[last - 1, j]
    for i in range(last - 2, 0, -1):
        for j in range(n):
            slopes[i, j] = dp[i, j] - cp[i] * slopes[i + 1, j]
    for j in range(n):
        slopes[0, j] = (b0[j] - d0 * slopes[1, j]) / h[1]
        slopes[last, j] = (bl[j] - dl * slopes[last - 1, j]) / h[last - 2]


@njit(**JIT)
def _acceleration_lines(dq, ddq, alim, g, two_ds, lo_a, lo_b, hi_a, hi_b, best):
    """The acceleration limits of stage g as bounds of u linear in x, u in
    [lo_a + lo_b x, hi_a + hi_b x], written from row 0: each joint's |q'' x + q' u| <= amax at
    the stage's start (x, u) and at its end (x + two_ds u, u), toppra's "interpolation"
    discretisation (the mean u of the two stages beside a point then keeps the limit there).
    A joint whose coefficient of u is 0 bounds x alone: min(best, that bound). Returns (lines
    written, best)."""
    lines = 0
    for end in range(2):
        for j in range(dq.shape[1]):
            b = ddq[g + end, j]
            a = dq[g + end, j] + (two_ds * b if end else 0.0)
            if a == 0.0:
                if b != 0.0:
                    best = min(best, alim[j] / abs(b))
                continue
            reach, slope = alim[j] / abs(a), -b / a
            lo_a[lines], lo_b[lines] = -reach, slope
            hi_a[lines], hi_b[lines] = reach, slope
            lines += 1
    return lines, best


@njit(**JIT)
def topp_run(q, vlim, alim, grid, times, vel, acc):
    """Time-optimal timing of one run of moving points q (M, n) [rad] (no two consecutive
    equal) from rest to rest within ``vlim`` (n,) [rad/s] and ``alim`` (n,) [rad/s^2] at the
    ``grid`` stages per segment's grid points: writes ``times`` (M,) [s] from 0, the knot
    velocities ``vel`` (M, n) = q'(s) sdot and accelerations ``acc`` (M, n) =
    q''(s) sdot^2 + q'(s) sddot (sddot the mean of the two stages beside the point), both zero
    at the ends. Returns TOPP_OK or TOPP_STALLED."""
    m, n = q.shape
    ss = np.empty(m)
    ss[0] = 0.0
    chord = np.empty(m - 1)
    for i in range(m - 1):
        total = 0.0
        for j in range(n):
            total += (q[i + 1, j] - q[i, j]) ** 2
        chord[i] = math.sqrt(total)
        ss[i + 1] = ss[i] + chord[i]
    slopes = np.empty((m, n))
    spline_slopes(ss, q, slopes)
    # the path's first and second derivatives at the grid points
    count = (m - 1) * grid + 1
    s_grid = np.empty(count)
    dq, ddq = np.empty((count, n)), np.empty((count, n))
    for i in range(m - 1):
        h = chord[i]
        for k in range(grid + 1 if i == m - 2 else grid):
            t = k / grid * h
            g = i * grid + k
            s_grid[g] = ss[i] + t if k < grid else ss[m - 1]
            for j in range(n):
                slope = (q[i + 1, j] - q[i, j]) / h
                c2 = (3.0 * slope - 2.0 * slopes[i, j] - slopes[i + 1, j]) / h
                c3 = (slopes[i, j] + slopes[i + 1, j] - 2.0 * slope) / (h * h)
                dq[g, j] = slopes[i, j] + t * (2.0 * c2 + 3.0 * c3 * t)
                ddq[g, j] = 2.0 * c2 + 6.0 * c3 * t
    # backward pass: the largest controllable x of each grid point (the smallest is 0)
    big = np.empty(count)
    big[count - 1] = 0.0
    size = 2 * n + 1
    lo_a, lo_b = np.empty(size), np.empty(size)       # lower bounds of u: lo_a + lo_b x
    hi_a, hi_b = np.empty(size), np.empty(size)       # upper bounds of u
    for g in range(count - 2, -1, -1):
        two_ds = 2.0 * (s_grid[g + 1] - s_grid[g])
        best = np.inf
        for j in range(n):
            if dq[g, j] != 0.0:
                best = min(best, (vlim[j] / dq[g, j]) ** 2)
        lines, best = _acceleration_lines(dq, ddq, alim, g, two_ds, lo_a, lo_b, hi_a, hi_b,
                                          best)
        lo_a[lines], lo_b[lines] = 0.0, -1.0 / two_ds              # x_{g+1} >= 0
        hi_a[lines], hi_b[lines] = big[g + 1] / two_ds, -1.0 / two_ds   # x_{g+1} <= K_{g+1}
        lines += 1
        for p in range(lines):
            for r in range(lines):
                rise = lo_b[p] - hi_b[r]
                if rise > 0.0:
                    best = min(best, (hi_a[r] - lo_a[p]) / rise)
        big[g] = max(best, 0.0)
    # forward pass: the largest u keeping x_{g+1} controllable
    x = np.empty(count)
    x[0] = 0.0
    for g in range(count - 1):
        two_ds = 2.0 * (s_grid[g + 1] - s_grid[g])
        lines, _ = _acceleration_lines(dq, ddq, alim, g, two_ds, lo_a, lo_b, hi_a, hi_b, 0.0)
        u = (big[g + 1] - x[g]) / two_ds
        for r in range(lines):
            u = min(u, hi_a[r] + hi_b[r] * x[g])
        x[g + 1] = min(max(x[g] + two_ds * u, 0.0), big[g + 1])
    # times, and the states at the knots
    t_now = 0.0
    times[0] = 0.0
    sd_prev = 0.0
    for g in range(count - 1):
        sd_next = math.sqrt(x[g + 1])
        speed = sd_prev + sd_next
        if not speed > 0.0:
            return TOPP_STALLED
        t_now += 2.0 * (s_grid[g + 1] - s_grid[g]) / speed
        if (g + 1) % grid == 0:
            times[(g + 1) // grid] = t_now
        sd_prev = sd_next
    for j in range(n):
        vel[0, j] = vel[m - 1, j] = acc[0, j] = acc[m - 1, j] = 0.0
    for i in range(1, m - 1):
        g = i * grid
        sd2 = x[g]
        sdd = 0.5 * ((x[g] - x[g - 1]) / (2.0 * (s_grid[g] - s_grid[g - 1]))
                     + (x[g + 1] - x[g]) / (2.0 * (s_grid[g + 1] - s_grid[g])))
        sd = math.sqrt(sd2)
        for j in range(n):
            vel[i, j] = dq[g, j] * sd
            acc[i, j] = ddq[g, j] * sd2 + dq[g, j] * sdd
    return TOPP_OK


@njit(**JIT)
def _quintic(q, times, vel, acc, i, j):
    """(h [s], c0 .. c5) of segment i, joint j of the quintic Hermite spline through q with
    ``vel`` and ``acc`` at ``times``: position c0 + s (c1 + s (c2 + ...)) at s = (t - t_i) / h
    (:func:`..timing.sample_quintic`'s formulas)."""
    h = times[i + 1] - times[i]
    c0, c1 = q[i, j], vel[i, j] * h
    c2 = 0.5 * acc[i, j] * h ** 2
    d = q[i + 1, j] - c0 - c1 - c2
    e = (vel[i + 1, j] - vel[i, j]) * h - 2 * c2
    f = (acc[i + 1, j] - acc[i, j]) * h ** 2
    return h, c0, c1, c2, 10 * d - 4 * e + 0.5 * f, -15 * d + 7 * e - f, 6 * d - 3 * e + 0.5 * f


@njit(**JIT)
def quintic_peaks(q, times, vel, acc, vlim, alim, samples):
    """(largest |v| / vlim, largest |a| / alim) over ``samples`` instants per segment (both ends
    included) of the quintic Hermite spline through q (N, n) [rad] with ``vel`` (N, n) and
    ``acc`` (N, n) at ``times`` (N,) [s]: :func:`..timing.sample_quintic`'s formulas."""
    count, n = q.shape
    v_peak = a_peak = 0.0
    step = 1.0 / (samples - 1)
    for i in range(count - 1):
        for j in range(n):
            h, _, c1, c2, c3, c4, c5 = _quintic(q, times, vel, acc, i, j)
            v_scale, a_scale = 1.0 / (h * vlim[j]), 1.0 / (h ** 2 * alim[j])
            for k in range(samples):
                s = k * step if k < samples - 1 else 1.0
                v = c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))
                a = 2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))
                v_peak = max(v_peak, abs(v) * v_scale)
                a_peak = max(a_peak, abs(a) * a_scale)
    return v_peak, a_peak


@njit(**JIT)
def quintic_positions(q, times, vel, acc, samples, out):
    """Positions (written into ``out``, ((N - 1) * samples, n)) at ``samples`` instants per
    segment (both ends included) of the quintic Hermite spline through q (N, n) with ``vel``
    and ``acc`` at ``times`` (N,) [s]: :func:`..timing.sample_quintic`'s positions."""
    count, n = q.shape
    step = 1.0 / (samples - 1)
    for i in range(count - 1):
        for j in range(n):
            _, c0, c1, c2, c3, c4, c5 = _quintic(q, times, vel, acc, i, j)
            for k in range(samples):
                s = k * step if k < samples - 1 else 1.0
                out[i * samples + k, j] = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
