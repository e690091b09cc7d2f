"""The compiled TOPP-RA (core/kernels/timing.py, time_parameterize's method "compiled"): the
limits on the controller's quintic sampled here, a case solved by hand, toppra's durations,
input, and the warm-up that compiles it."""
import os
import subprocess
import sys

import numpy as np
import pytest

from pso_ik_ros.core import kernels, sample_quintic, time_parameterize
from pso_ik_ros.core.timing import time_within_deviation

import test_timing

sia20d, square_q = test_timing.sia20d, test_timing.square_q    # its fixtures: SIA20D, square


def smooth_random_path(robot, points=60, seed=0):
    """Joint rows along a sum of random sines about home, within about 0.6 rad."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, points)[:, None]
    shape = (3, robot.dof)
    amp, freq = rng.uniform(0.1, 0.3, shape), rng.uniform(0.5, 2.0, shape)
    phase = rng.uniform(0, 2 * np.pi, shape)
    wave = sum(amp[k] * np.sin(2 * np.pi * freq[k] * s + phase[k]) for k in range(3))
    return robot.home + wave - wave[0]


def quintic_check(q, timed, vmax, amax, samples=400):
    """(peak |v| / vmax, peak |a| / amax) sampled here, and the positions at the knots."""
    _, pos, v, a = sample_quintic(q, timed.times, timed.velocities, timed.accelerations, samples)
    np.testing.assert_allclose(pos[::samples], q[:-1], atol=1e-12)
    np.testing.assert_allclose(pos[-1], q[-1], atol=1e-12)
    return np.max(np.abs(v) / vmax), np.max(np.abs(a) / amax)


def test_the_limits_hold_on_the_dense_quintic(sia20d, square_q):
    vmax, amax = sia20d.max_velocity, sia20d.max_acceleration
    base = smooth_random_path(sia20d)
    repeated = np.concatenate([base[:20], base[19:20], base[19:]])     # point 19 twice
    cases = [(square_q, ()), (base, ()), (repeated, ()), (base, (10, 33, 34))]
    for q, stops in cases:
        timed = time_parameterize(q, vmax, amax, stops=stops)
        assert timed.method == "compiled" and np.all(np.diff(timed.times) > 0)
        v, a = quintic_check(q, timed, vmax, amax)
        assert v <= 1.0 and a <= 1.0
        assert max(v, a) > 0.99                      # and near a limit: not merely slow
        for i in (0, len(q) - 1, *stops):            # at rest at the ends and at the stops
            assert not timed.velocities[i].any() and not timed.accelerations[i].any()
    timed = time_parameterize(repeated, vmax, amax)
    assert not timed.velocities[19:21].any()         # stops at the repeated point
    half = time_parameterize(base, vmax, amax, velocity_scaling=0.5, acceleration_scaling=0.3)
    v, a = quintic_check(base, half, vmax, amax)
    assert v <= 0.5 and a <= 0.3


@pytest.mark.parametrize("distance, vmax, amax", [(0.2, 2.0, 1.0),      # never at vmax
                                                  (3.0, 1.0, 2.0)])     # cruises at vmax
def test_one_joint_from_rest_to_rest_takes_the_bang_bang_time(distance, vmax, amax):
    q = np.linspace(0.0, distance, 41)[:, None]
    if distance < vmax ** 2 / amax:
        optimal = 2 * np.sqrt(distance / amax)
    else:
        optimal = distance / vmax + vmax / amax
    limits = np.array([vmax]), np.array([amax])
    # the kernel's TOPP-RA: the bang-bang time, up to the grid's discretisation (a straight
    # path, so u <= amax on every stage is the limit everywhere: never faster than optimal)
    times, vel, acc = np.empty(len(q)), np.empty_like(q), np.empty_like(q)
    assert kernels.topp_run(q, *limits, 4, times, vel, acc) == kernels.TOPP_OK
    assert optimal * (1 - 1e-9) <= times[-1] <= optimal * 1.02
    # time_parameterize keeps the limits on the quintic too: its stretch for the segments at
    # rest (their accelerations at the ends are 0) only slows it down
    timed = time_parameterize(q, *limits)
    v, a = quintic_check(q, timed, *limits)
    assert v <= 1.0 and a <= 1.0
    assert timed.duration >= times[-1]


def test_within_two_percent_of_toppra_on_the_same_grid(sia20d, square_q):
    pytest.importorskip("toppra")
    vmax, amax = sia20d.max_velocity, sia20d.max_acceleration
    for q in (square_q, smooth_random_path(sia20d, seed=3)):
        ours = time_parameterize(q, vmax, amax, method="compiled")
        theirs = time_parameterize(q, vmax, amax, method="toppra")
        assert theirs.method == "toppra"
        assert ours.duration == pytest.approx(theirs.duration, rel=0.02)


def test_the_spline_is_scipys_not_a_knot_cubic():
    interpolate = pytest.importorskip("scipy.interpolate")
    rng = np.random.default_rng(2)
    for points in (2, 3, 4, 9):
        ss = np.cumsum(np.concatenate([[0.0], rng.uniform(0.05, 1.0, points - 1)]))
        q = rng.normal(size=(points, 3))
        slopes = np.empty_like(q)
        kernels.spline_slopes(ss, q, slopes)
        np.testing.assert_allclose(slopes, interpolate.CubicSpline(ss, q)(ss, 1), atol=1e-9)


def test_the_peaks_and_positions_are_the_sampled_quintics(sia20d, square_q):
    vmax, amax = sia20d.max_velocity, sia20d.max_acceleration
    for scaling in (1.0, 0.4):                       # unstretched / stretched
        timed = time_parameterize(square_q, vmax, amax, acceleration_scaling=scaling)
        _, pos, v, a = sample_quintic(square_q, timed.times, timed.velocities,
                                      timed.accelerations, 128)
        assert timed.peak_velocity_ratio == pytest.approx(np.max(np.abs(v) / vmax), rel=1e-9)
        assert timed.peak_acceleration_ratio == pytest.approx(np.max(np.abs(a) / amax),
                                                              rel=1e-9)
        out = np.empty_like(pos)
        kernels.quintic_positions(square_q, timed.times, timed.velocities, timed.accelerations,
                                  128, out)
        np.testing.assert_allclose(out, pos, atol=1e-12)


def test_bad_input_is_refused_with_its_name(sia20d, square_q):
    vmax, amax = sia20d.max_velocity, sia20d.max_acceleration
    q = square_q[:6]
    cases = [({"method": "fast"}, "method"), ({"grid": 0}, "grid"), ({"grid": 2.5}, "grid"),
             ({"velocity_scaling": -1.0}, "velocity_scaling")]
    for kwargs, words in cases:
        with pytest.raises(ValueError, match=words):
            time_parameterize(q, vmax, amax, **kwargs)
    with pytest.raises(ValueError, match="method"):
        time_within_deviation(q, lambda rows: sia20d.fk(rows)[:, :3, 3], 1e-3, vmax, amax,
                              method="fast")
    for kwargs, words in (({"samples": 1}, "samples"), ({"rounds": -1}, "rounds")):
        with pytest.raises(ValueError, match=words):
            time_within_deviation(q, lambda rows: sia20d.fk(rows)[:, :3, 3], 1e-3, vmax, amax,
                                  **kwargs)
    bad = q.copy()
    bad[3, 1] = np.inf
    with pytest.raises(ValueError, match="NaN or inf"):
        time_parameterize(bad, vmax, amax)


def test_the_paths_stage_compiles_the_timing():
    """In a fresh process (the session's cache): stage "paths", then time_within_deviation of
    a planned path compiles and loads nothing more (the node's first Path compiles nothing)."""
    code = (
        "from pso_ik_ros.core import IkSolver, load_robot, plan_path, square_path, warmup\n"
        "from pso_ik_ros.core.timing import time_within_deviation\n"
        "r = load_robot('sia20d')\n"
        "warmup.warm_up(r, stages=['paths'])\n"
        "q = plan_path(IkSolver(r, rng=0), square_path(r.fk(r.home), points_per_side=5),\n"
        "              seed=r.home).q\n"
        "before = warmup.compile_counts()\n"
        "time_within_deviation(q, lambda rows: r.fk(rows)[:, :3, 3], 1e-3, r.max_velocity,\n"
        "                      r.max_acceleration)\n"
        "print(warmup.compile_counts() == before)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=dict(os.environ), timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "True"
