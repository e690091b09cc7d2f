"""Timing a joint path (seconds): velocity-limited stamps, and trajectories within joint velocity
and acceleration limits with a velocity and an acceleration at every point.

:func:`time_parameterize` times a joint path as fast as the limits allow, through every point,
at rest at both ends (time-optimal path parameterisation, TOPP-RA: our compiled kernel
:func:`.kernels.topp_run` by default, the toppra library, imported only there, on request; why
TOPP-RA and not ruckig: ``docs/timing.md``). :func:`time_from_stamps` keeps given times and gives
the velocities and accelerations that go with them, and how far they exceed the limits. Both
return a :class:`TimedPath` whose points are ready for a ``trajectory_msgs/JointTrajectory``:
joint_trajectory_controller joins points that carry positions, velocities and accelerations with
the quintic Hermite spline of :func:`sample_quintic`, and the limits are checked on that spline.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .paths import segment_distance

METHODS = ("compiled", "toppra", "spline")


@dataclass(frozen=True)
class TimedPath:
    """A joint path with times: point i of the path is reached at ``times[i]`` with
    ``velocities[i]`` and ``accelerations[i]``.

    ``times`` (N,) [s], strictly increasing, the first ``start_time``; ``velocities`` (N, n)
    [rad/s or m/s] and ``accelerations`` (N, n) [rad/s^2 or m/s^2], zero at both ends (at rest).
    ``method``: what chose the times ("compiled", "toppra", "spline", "stamps", "still": a
    path that does not move). ``peak_velocity_ratio`` and ``peak_acceleration_ratio``: the
    largest |velocity| / max_velocity and |acceleration| / max_acceleration on the quintic
    spline between the points (the limits unscaled; nan when no limit was given): at most the
    scalings for :func:`time_parameterize`, anything for :func:`time_from_stamps`.
    """

    times: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    method: str
    peak_velocity_ratio: float = float("nan")
    peak_acceleration_ratio: float = float("nan")

    @property
    def duration(self) -> float:
        """Time [s] from the first point to the last."""
        return float(self.times[-1] - self.times[0])


def velocity_limited_times(q: np.ndarray, max_velocity: np.ndarray, *, start_time: float = 0.0,
                           scaling: float = 1.0, min_step: float = 1e-3) -> np.ndarray:
    """Times [s] (N,) for joint points q (N, n) [rad]: each segment lasts as long as its slowest
    joint needs at ``scaling * max_velocity`` [rad/s], at least ``min_step`` [s], so the times
    strictly increase. The first point is at ``start_time``."""
    q = np.asarray(q, dtype=float)
    if not 0 < scaling <= 1:
        raise ValueError("scaling must be in (0, 1]")
    if min_step <= 0 or start_time < 0:
        raise ValueError("min_step must be > 0 s and start_time >= 0 s")
    steps = np.abs(np.diff(q, axis=0)) / (scaling * np.asarray(max_velocity, dtype=float))
    durations = np.maximum(steps.max(axis=1, initial=0.0), min_step)
    return start_time + np.concatenate([[0.0], np.cumsum(durations)])


def peak_velocity_ratio(q: np.ndarray, times: np.ndarray, max_velocity: np.ndarray) -> float:
    """Largest |dq/dt| / max_velocity over the segments of (q (N, n) [rad], times (N,) [s])."""
    q, times = np.asarray(q, dtype=float), np.asarray(times, dtype=float)
    if len(q) < 2:
        return 0.0
    dt = np.diff(times)[:, None]
    return float(np.max(np.abs(np.diff(q, axis=0)) / dt / np.asarray(max_velocity, dtype=float)))


# ---------------------------------------------------------------------------------------------
# Trajectories with velocities and accelerations


def time_parameterize(q: np.ndarray, max_velocity: np.ndarray, max_acceleration: np.ndarray, *,
                      velocity_scaling: float = 1.0, acceleration_scaling: float = 1.0,
                      start_time: float = 0.0, method: str = "compiled",
                      grid: int = 4, min_step: float = 1e-3, stops=()) -> TimedPath:
    """The fastest timing found of joint path q (N, n) [rad] through every point, at rest at both
    ends, within ``velocity_scaling * max_velocity`` (n,) [rad/s] and ``acceleration_scaling *
    max_acceleration`` (n,) [rad/s^2] on the quintic spline between the points (the scalings are
    fractions in (0, 1], as MoveIt's). The first point is at ``start_time`` [s].

    ``method="compiled"``: our compiled TOPP-RA (:func:`.kernels.topp_run`: a not-a-knot cubic
    spline through the points against their chord length, ``grid`` stages per segment, the
    acceleration limits at both ends of each stage); ``"toppra"``: the toppra library's on the
    same spline and grid; ``"spline"``: our own, numpy only (a
    C2 spline through velocity-limited times, slow segments stretched until the limits hold),
    slower trajectories. Either way, when the quintic between the points still exceeds a limit
    (toppra checks only its grid), the whole timing is stretched by the factor that brings it
    within. A point equal to the one before (the path stops there) is held for ``min_step`` [s]
    at rest, and so is every point whose index is in ``stops`` (the path is timed in pieces
    between them). Raises ValueError on NaN, wrong shapes, fewer than 2 points, limits that are
    not > 0, scalings outside (0, 1].
    """
    q, vmax, amax = _check_path(q, max_velocity, max_acceleration)
    for name, value in (("velocity_scaling", velocity_scaling),
                        ("acceleration_scaling", acceleration_scaling)):
        if not 0 < value <= 1:
            raise ValueError(f"{name} must be in (0, 1], got {value}")
    if not (np.isfinite(start_time) and start_time >= 0) or not min_step > 0:
        raise ValueError("start_time must be >= 0 s and min_step > 0 s")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if not isinstance(grid, int) or grid < 1:
        raise ValueError(f"grid must be an int >= 1, got {grid!r}")
    vlim, alim = velocity_scaling * vmax, acceleration_scaling * amax

    n_points, dof = q.shape
    moves = np.any(q[1:] != q[:-1], axis=1)             # segment i moves from point i to i + 1
    rest = np.zeros(n_points, dtype=bool)                # where a moving run must end at rest
    rest[[int(i) for i in stops if 0 <= int(i) < n_points]] = True
    times, vel, acc = np.zeros(n_points), np.zeros((n_points, dof)), np.zeros((n_points, dof))
    # Runs of moving segments are timed one by one, each from rest to rest; a repeated point is
    # a stop of min_step.
    timer = {"compiled": _compiled_run, "toppra": _toppra_run, "spline": _spline_run}[method]
    start, t = 0, 0.0
    while start < n_points - 1:
        if not moves[start]:
            times[start + 1] = t = t + min_step
            start += 1
            continue
        end = start
        while end < n_points - 1 and moves[end]:
            end += 1                                     # points start..end move
            if rest[end]:
                break
        part = slice(start, end + 1)
        run_t, vel[part], acc[part] = timer(q[part], vlim, alim, grid)
        times[part] = t + run_t
        t = times[end]
        start = end
    if not moves.any():
        return TimedPath(start_time + times, vel, acc, "still", 0.0, 0.0)

    # Guard: the controller's quintic between the points must keep the limits, not only the grid.
    # (toppra's acceleration next to the rest states at the ends is what the quintic misses
    # most)
    v_ratio, a_ratio = _peak_ratios(q, times, vel, acc, vlim, alim)
    # (a margin of 1e-4 covers what the samples miss between them)
    stretch = max(1.0, v_ratio * (1 + 1e-4), np.sqrt(a_ratio * (1 + 1e-4)))
    if stretch > 1.0:
        times, vel, acc = times * stretch, vel / stretch, acc / stretch**2
    # against the unscaled limits: the quintic of times * c, vel / c, acc / c^2 is the same
    # curve, its velocities / c and accelerations / c^2 (no second sampling)
    v_ratio *= velocity_scaling / stretch
    a_ratio *= acceleration_scaling / stretch**2
    return TimedPath(start_time + times, vel, acc, method, v_ratio, a_ratio)


def time_within_deviation(q: np.ndarray, tool_positions, max_deviation: float,
                          max_velocity: np.ndarray, max_acceleration: np.ndarray, *,
                          velocity_scaling: float = 1.0,
                          acceleration_scaling: float = 1.0, start_time: float = 0.0,
                          samples: int = 16, rounds: int = 4, method: str = "compiled"
                          ) -> tuple[TimedPath, list[int]]:
    """:func:`time_parameterize` of joint path q (N, n), with stops added where the tool, along
    the quintic the controller follows, strays more than ``max_deviation`` [m] from the straight
    segment between its positions at consecutive points (a sharp corner taken at speed
    overshoots it). ``tool_positions(Q)``: tool positions (P, 3) [m] of joints (P, n) (the
    robot's FK). Each round samples every segment ``samples`` times, and a segment that strays
    gets stops at both its ends; a segment from rest to rest follows the straight joint-space
    line, which the planner has already checked. ``method``: :func:`time_parameterize`'s.
    Returns the timing and the stop indices. Raises ValueError as time_parameterize, and on
    ``samples`` < 2 or ``rounds`` < 0."""
    q = np.ascontiguousarray(q, dtype=float)
    if not isinstance(samples, int) or samples < 2:
        raise ValueError(f"samples must be an int >= 2, got {samples!r}")
    if not isinstance(rounds, int) or rounds < 0:
        raise ValueError(f"rounds must be an int >= 0, got {rounds!r}")
    targets = tool_positions(q)
    stops: set[int] = set()
    for _ in range(rounds + 1):
        timed = time_parameterize(q, max_velocity, max_acceleration,
                                  velocity_scaling=velocity_scaling,
                                  acceleration_scaling=acceleration_scaling,
                                  start_time=start_time, stops=sorted(stops), method=method)
        if len(q) < 3:
            break
        pos = np.empty(((len(q) - 1) * samples, q.shape[1]))
        kernels.quintic_positions(q, timed.times, timed.velocities, timed.accelerations,
                                  samples, pos)
        segment = np.repeat(np.arange(len(q) - 1), samples)
        worst = segment_distance(tool_positions(pos), targets[segment],
                                 targets[segment + 1]).reshape(-1, samples).max(axis=1)
        bad = [int(s) for s in np.flatnonzero(worst > max_deviation)
               if not {int(s), int(s) + 1} <= stops | {0, len(q) - 1}]
        if not bad:
            break
        stops.update(i for s in bad for i in (s, s + 1))
    return timed, sorted(stops)


def time_from_stamps(q: np.ndarray, times: np.ndarray, max_velocity: np.ndarray | None = None,
                     max_acceleration: np.ndarray | None = None) -> TimedPath:
    """Velocities and accelerations for joint path q (N, n) [rad] at the given ``times`` (N,) [s]
    (strictly increasing, kept as they are): the C2 cubic spline through the points at rest at
    both ends, its accelerations at the ends set to 0. With limits (n,) [rad/s, rad/s^2],
    ``peak_velocity_ratio`` / ``peak_acceleration_ratio`` of the result say how far the quintic
    between the points exceeds them (> 1: the stamps ask for more than the robot can do; the
    caller decides whether to warn or to retime). Raises ValueError on NaN, wrong shapes, fewer
    than 2 points, times that do not strictly increase, limits that are not > 0."""
    q, _, _ = _check_path(q, max_velocity, max_acceleration, limits_required=False)
    times = np.asarray(times, dtype=float)
    if times.shape != (len(q),):
        raise ValueError(f"times has shape {times.shape}, expected ({len(q)},): one per point")
    if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
        raise ValueError("times must be finite and strictly increasing")
    vel, acc = _clamped_spline(q, times)
    acc[0] = acc[-1] = 0.0
    v_ratio, a_ratio = _peak_ratios(q, times, vel, acc,
                                    None if max_velocity is None
                                    else np.asarray(max_velocity, float),
                                    None if max_acceleration is None
                                    else np.asarray(max_acceleration, float))
    return TimedPath(times.copy(), vel, acc, "stamps", v_ratio, a_ratio)


def sample_quintic(q: np.ndarray, times: np.ndarray, velocities: np.ndarray,
                   accelerations: np.ndarray, samples: int = 32
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The quintic Hermite spline through points q (N, n) with their ``velocities`` and
    ``accelerations`` at ``times`` (N,) [s] (what joint_trajectory_controller interpolates when
    all three are given), sampled at ``samples`` instants per segment (both ends included):
    (t (S,), positions (S, n), velocities (S, n), accelerations (S, n)), S = (N - 1) * samples."""
    q, times = np.asarray(q, dtype=float), np.asarray(times, dtype=float)
    v, a = np.asarray(velocities, dtype=float), np.asarray(accelerations, dtype=float)
    h = np.diff(times)[:, None, None]                                     # (N-1, 1, 1)
    c0, c1, c2 = q[:-1, None], v[:-1, None] * h, 0.5 * a[:-1, None] * h**2
    d = q[1:, None] - c0 - c1 - c2
    e = (v[1:, None] - v[:-1, None]) * h - 2 * c2
    f = (a[1:, None] - a[:-1, None]) * h**2
    c3, c4, c5 = 10 * d - 4 * e + 0.5 * f, -15 * d + 7 * e - f, 6 * d - 3 * e + 0.5 * f
    s = np.linspace(0.0, 1.0, samples)[None, :, None]                     # (1, M, 1)
    pos = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    vel = (c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))) / h
    acc = (2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))) / h**2
    t = times[:-1, None] + s[..., 0] * h[..., 0]
    dof = q.shape[1]
    return t.ravel(), pos.reshape(-1, dof), vel.reshape(-1, dof), acc.reshape(-1, dof)


# ---------------------------------------------------------------------------------------------


def _check_path(q, max_velocity, max_acceleration, limits_required: bool = True):
    q = np.ascontiguousarray(q, dtype=float)
    if q.ndim != 2 or q.shape[0] < 2 or q.shape[1] < 1:
        raise ValueError(f"q must have shape (N, n) with N >= 2 points, got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError("q contains NaN or inf")
    limits = []
    for name, value in (("max_velocity", max_velocity), ("max_acceleration", max_acceleration)):
        if value is None and not limits_required:
            limits.append(None)
            continue
        if value is None:
            raise ValueError(f"{name} is required")
        value = np.asarray(value, dtype=float)
        if value.shape != (q.shape[1],):
            raise ValueError(f"{name} has shape {value.shape}, expected ({q.shape[1]},): one "
                             f"per joint")
        if not np.all(np.isfinite(value)) or np.any(value <= 0):
            raise ValueError(f"{name} must be finite and > 0 for every joint, got {value}")
        limits.append(value)
    return q, limits[0], limits[1]


def _peak_ratios(q, times, vel, acc, vmax, amax, samples: int = 128) -> tuple[float, float]:
    """(largest |v| / vmax, |a| / amax) on the quintic through the points, ``samples`` per
    segment (:func:`.kernels.quintic_peaks`); nan for a limit that is None."""
    dof = q.shape[1]
    c = np.ascontiguousarray                         # one compiled signature for every caller
    v_ratio, a_ratio = kernels.quintic_peaks(
        c(q, dtype=float), c(times, dtype=float), c(vel, dtype=float), c(acc, dtype=float),
        np.ones(dof) if vmax is None else vmax, np.ones(dof) if amax is None else amax, samples)
    return (float("nan") if vmax is None else float(v_ratio),
            float("nan") if amax is None else float(a_ratio))


def _clamped_spline(q: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocities and accelerations (N, n) at the knots of the C2 cubic spline through q (N, n)
    at times (N,) with zero velocity at both ends (tridiagonal system, Thomas algorithm)."""
    n_points = len(q)
    h = np.diff(times)
    slope = np.diff(q, axis=0) / h[:, None]
    vel = np.zeros_like(q)
    if n_points > 2:
        # h[i] v[i-1] + 2 (h[i-1] + h[i]) v[i] + h[i-1] v[i+1] = 3 (h[i] s[i-1] + h[i-1] s[i])
        lower, upper = h[1:], h[:-1]                     # rows i = 1 .. N-2
        diag = 2 * (h[:-1] + h[1:])
        rhs = 3 * (h[1:, None] * slope[:-1] + h[:-1, None] * slope[1:])
        m = len(diag)
        c, d = np.zeros(m), np.zeros_like(rhs)
        c[0], d[0] = upper[0] / diag[0], rhs[0] / diag[0]
        for i in range(1, m):
            denom = diag[i] - lower[i] * c[i - 1]
            c[i] = upper[i] / denom
            d[i] = (rhs[i] - lower[i] * d[i - 1]) / denom
        x = np.zeros_like(rhs)
        x[-1] = d[-1]
        for i in range(m - 2, -1, -1):
            x[i] = d[i] - c[i] * x[i + 1]
        vel[1:-1] = x
    acc = np.empty_like(q)
    acc[:-1] = (6 * slope - 4 * vel[:-1] - 2 * vel[1:]) / h[:, None]
    acc[-1] = (-6 * slope[-1] + 2 * vel[-2] + 4 * vel[-1]) / h[-1]
    return vel, acc


def _compiled_run(q, vlim, alim, grid):
    """:func:`.kernels.topp_run` on one run of moving points q (M, n): (times from 0,
    velocities, accelerations)."""
    times, vel, acc = np.empty(len(q)), np.empty_like(q), np.empty_like(q)
    code = kernels.topp_run(np.ascontiguousarray(q), vlim, alim, grid, times, vel, acc)
    if code != kernels.TOPP_OK:
        raise RuntimeError(f"the compiled timing could not time the path: stalled ({code})")
    return times, vel, acc


def _toppra_run(q, vlim, alim, grid):
    """Toppra on one run of moving points q (M, n): (times from 0, velocities, accelerations)."""
    import logging

    import toppra                                     # only here: the rest of the core is numpy
    import toppra.algorithm
    import toppra.constraint

    logging.getLogger("toppra").setLevel(logging.WARNING)
    chord = np.linalg.norm(np.diff(q, axis=0), axis=1)
    ss = np.concatenate([[0.0], np.cumsum(chord)])
    path = toppra.SplineInterpolator(ss, q)
    frac = np.arange(grid) / grid
    gridpoints = np.concatenate([(ss[:-1, None] + frac * chord[:, None]).ravel(), ss[-1:]])
    constraints = [toppra.constraint.JointVelocityConstraint(np.stack([-vlim, vlim], axis=1)),
                   toppra.constraint.JointAccelerationConstraint(np.stack([-alim, alim], axis=1))]
    algo = toppra.algorithm.TOPPRA(constraints, path, gridpoints=gridpoints)
    algo.compute_parameterization(0.0, 0.0)
    data = algo.problem_data
    if data.return_code != toppra.algorithm.ParameterizationReturnCode.Ok:
        raise RuntimeError(f"toppra could not time the path: {data.return_code}")
    sd = np.maximum(np.asarray(data.sd_vec, dtype=float), 0.0)
    ds = np.diff(gridpoints)
    sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2 * ds)       # constant per stage
    t_grid = np.concatenate([[0.0], np.cumsum(2 * ds / (sd[:-1] + sd[1:]))])
    knot = np.arange(0, len(gridpoints), grid)          # the waypoints among the gridpoints
    sdd_knot = np.zeros(len(gridpoints))
    sdd_knot[1:-1] = 0.5 * (sdd[:-1] + sdd[1:])         # the controller's acceleration: the mean
    sdd_knot[0], sdd_knot[-1] = sdd[0], sdd[-1]
    dq, ddq = path(ss, 1), path(ss, 2)
    sd_k, sdd_k = sd[knot][:, None], sdd_knot[knot][:, None]
    vel = dq * sd_k
    acc = ddq * sd_k**2 + dq * sdd_k
    vel[[0, -1]] = 0.0
    acc[[0, -1]] = 0.0
    return t_grid[knot], vel, acc


def _spline_run(q, vlim, alim, grid, iterations: int = 60):
    """Our own timing of one run of moving points q (M, n), numpy only: velocity- and
    acceleration-bounded segment durations, then the C2 spline through them with the segments
    whose quintic exceeds a limit stretched, until none does (or ``iterations``)."""
    dq = np.abs(np.diff(q, axis=0))
    h = np.maximum((dq / vlim).max(axis=1), np.sqrt(2 * dq / alim).max(axis=1))
    h = np.maximum(h, 1e-6)
    samples = 16
    for _ in range(iterations):
        times = np.concatenate([[0.0], np.cumsum(h)])
        vel, acc = _clamped_spline(q, times)
        acc[0] = acc[-1] = 0.0
        _, _, v, a = sample_quintic(q, times, vel, acc, samples)
        seg = lambda x: x.reshape(len(h), samples, -1).max(axis=(1, 2))   # noqa: E731
        ratio = np.maximum(seg(np.abs(v) / vlim), np.sqrt(seg(np.abs(a) / alim)))
        if ratio.max() <= 1.0:
            break
        h = h * np.where(ratio > 1.0, np.minimum(ratio, 1.5), 1.0)
    return times, vel, acc
