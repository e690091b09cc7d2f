"""Trajectory timing (core/timing.py): limits on the controller's quintic, waypoints, rest,
input."""
from pathlib import Path

import numpy as np
import pytest

from pso_ik_ros.core import (ConfigError, IkSolver, load_robot, plan_path, robot_from_params,
                             square_path,
                             TimedPath, sample_quintic, time_from_stamps, time_parameterize)
from pso_ik_ros.core.loading import flat_parameters

from hidden import run_hiding

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def sia20d():
    return load_robot("sia20d")


@pytest.fixture(scope="module")
def square_q(sia20d):
    plan = plan_path(IkSolver(sia20d, rng=0), square_path(sia20d.fk(sia20d.home)),
                     seed=sia20d.home)
    assert plan.complete and all(r.success for r in plan.results)
    return plan.q


def dense_peaks(q, timed, vmax, amax, samples=400):
    _, pos, v, a = sample_quintic(q, timed.times, timed.velocities, timed.accelerations, samples)
    return np.max(np.abs(v) / vmax), np.max(np.abs(a) / amax), pos


@pytest.mark.parametrize("method", ["toppra", "spline"])
def test_limits_hold_on_the_quintic_between_points_and_every_waypoint_is_kept(sia20d, square_q,
                                                                             method):
    vmax, amax = sia20d.max_velocity, sia20d.max_acceleration
    timed = time_parameterize(square_q, vmax, amax, start_time=0.5, method=method)
    assert isinstance(timed, TimedPath) and timed.method == method
    n = len(square_q)
    assert timed.times.shape == (n,) and timed.velocities.shape == square_q.shape
    assert timed.accelerations.shape == square_q.shape
    assert timed.times[0] == 0.5 and np.all(np.diff(timed.times) > 0)
    v_ratio, a_ratio, pos = dense_peaks(square_q, timed, vmax, amax)
    assert v_ratio <= 1.0 and a_ratio <= 1.0
    # what it reports of itself agrees with the quintic sampled here
    assert timed.peak_velocity_ratio == pytest.approx(v_ratio, rel=1e-2)
    assert timed.peak_acceleration_ratio == pytest.approx(a_ratio, rel=1e-2)
    assert np.all(np.abs(timed.velocities) <= vmax) and np.all(np.abs(timed.accelerations) <= amax)
    # the spline passes through every IK point (a JointTrajectory point per pose)
    np.testing.assert_allclose(pos[::400], square_q[:-1], atol=1e-12)
    np.testing.assert_allclose(pos[-1], square_q[-1], atol=1e-12)
    for arr in (timed.velocities, timed.accelerations):   # at rest at both ends
        assert np.all(arr[0] == 0) and np.all(arr[-1] == 0)


def test_toppra_is_near_a_limit_somewhere_and_beats_our_spline(sia20d, square_q):
    vmax, amax = sia20d.max_velocity, sia20d.max_acceleration
    fast = time_parameterize(square_q, vmax, amax)
    slow = time_parameterize(square_q, vmax, amax, method="spline")
    v_ratio, a_ratio, _ = dense_peaks(square_q, fast, vmax, amax)     # sampled here
    assert max(v_ratio, a_ratio) > 0.99
    assert fast.duration < slow.duration


def test_scaling_slows_the_trajectory_down_within_the_scaled_limits(sia20d, square_q):
    vmax, amax = sia20d.max_velocity, sia20d.max_acceleration
    full = time_parameterize(square_q, vmax, amax)
    half = time_parameterize(square_q, vmax, amax, velocity_scaling=0.5, acceleration_scaling=0.25)
    v_ratio, a_ratio, _ = dense_peaks(square_q, half, vmax, amax)
    assert v_ratio <= 0.5 and a_ratio <= 0.25
    assert half.duration > 1.5 * full.duration


def test_the_quintic_sampler_matches_its_end_conditions():
    rng = np.random.default_rng(0)
    q, v, a = rng.normal(size=(3, 2)), rng.normal(size=(3, 2)), rng.normal(size=(3, 2))
    times = np.array([0.0, 0.7, 1.9])
    t, pos, vel, acc = sample_quintic(q, times, v, a, samples=11)
    for seg in range(2):
        first, last = seg * 11, seg * 11 + 10
        np.testing.assert_allclose([pos[first], vel[first], acc[first]], [q[seg], v[seg], a[seg]])
        np.testing.assert_allclose([pos[last], vel[last], acc[last]],
                                   [q[seg + 1], v[seg + 1], a[seg + 1]], atol=1e-12)
    np.testing.assert_allclose(np.gradient(pos[:11], t[:11], axis=0)[3:8], vel[3:8], rtol=0.05)


def test_a_path_that_does_not_move_and_repeated_points(sia20d):
    vmax, amax = sia20d.max_velocity, sia20d.max_acceleration
    still = np.repeat(sia20d.home[None], 4, axis=0)
    timed = time_parameterize(still, vmax, amax, start_time=0.5)
    assert timed.method == "still" and np.all(np.diff(timed.times) > 0)
    assert not timed.velocities.any() and not timed.accelerations.any()
    # a point repeated half-way: the robot stops there, then goes on
    q = np.array([sia20d.home, sia20d.home + 0.1, sia20d.home + 0.1, sia20d.home + 0.3])
    timed = time_parameterize(q, vmax, amax)
    assert np.all(np.diff(timed.times) > 0)
    assert not timed.velocities[1:3].any() and not timed.accelerations[1:3].any()
    v_ratio, a_ratio, _ = dense_peaks(q, timed, vmax, amax)
    assert v_ratio <= 1.0 and a_ratio <= 1.0


def test_bad_input_is_refused(sia20d, square_q):
    vmax, amax = sia20d.max_velocity, sia20d.max_acceleration
    q = square_q[:5]
    bad_q = q.copy()
    bad_q[2, 3] = np.nan
    cases = [
        ((bad_q, vmax, amax), {}, "NaN"),
        ((q[:1], vmax, amax), {}, "N >= 2"),
        ((q[:, :3], vmax, amax), {}, "one per joint"),
        ((q[0], vmax, amax), {}, "shape"),
        ((q, vmax[:3], amax), {}, "max_velocity"),
        ((q, vmax, -amax), {}, "max_acceleration"),
        ((q, vmax, amax * 0), {}, "max_acceleration"),
        ((q, vmax * np.nan, amax), {}, "max_velocity"),
        ((q, vmax, None), {}, "max_acceleration"),
        ((q, vmax, amax), {"velocity_scaling": 0.0}, "velocity_scaling"),
        ((q, vmax, amax), {"acceleration_scaling": 1.5}, "acceleration_scaling"),
        ((q, vmax, amax), {"start_time": -1.0}, "start_time"),
        ((q, vmax, amax), {"method": "magic"}, "method"),
    ]
    for args, kwargs, words in cases:
        with pytest.raises(ValueError, match=words):
            time_parameterize(*args, **kwargs)


def test_stamps_are_kept_and_their_demand_is_measured(sia20d, square_q):
    vmax, amax = sia20d.max_velocity, sia20d.max_acceleration
    fast = time_parameterize(square_q, vmax, amax)
    stamps = 0.5 + 3 * (fast.times - fast.times[0])          # 3 times slower: within the limits
    timed = time_from_stamps(square_q, stamps, vmax, amax)
    assert timed.method == "stamps"
    np.testing.assert_array_equal(timed.times, stamps)
    assert not timed.velocities[[0, -1]].any() and not timed.accelerations[[0, -1]].any()
    v_ratio, a_ratio, pos = dense_peaks(square_q, timed, vmax, amax)
    assert v_ratio < 1 and a_ratio < 1                          # sampled here
    assert v_ratio == pytest.approx(timed.peak_velocity_ratio, rel=1e-3)
    assert a_ratio == pytest.approx(timed.peak_acceleration_ratio, rel=1e-2)
    np.testing.assert_allclose(pos[::400], square_q[:-1], atol=1e-12)
    # stamps 5 times faster than toppra's fastest: they ask for too much, and it is measured
    rushed = time_from_stamps(square_q, 0.5 + (fast.times - fast.times[0]) / 5, vmax, amax)
    v_rushed, a_rushed, _ = dense_peaks(square_q, rushed, vmax, amax)
    assert v_rushed > 1 or a_rushed > 1                             # sampled here
    assert rushed.peak_velocity_ratio == pytest.approx(v_rushed, rel=1e-2)
    assert np.isnan(time_from_stamps(square_q, stamps).peak_velocity_ratio)   # no limits given
    for times in (stamps[:-1], stamps[::-1], np.where(stamps > 3, np.nan, stamps)):
        with pytest.raises(ValueError, match="times"):
            time_from_stamps(square_q, times, vmax, amax)


def test_max_acceleration_is_read_from_the_config_and_validated(sia20d):
    assert sia20d.max_acceleration.shape == (7,) and np.all(sia20d.max_acceleration > 0)
    assert load_robot("sda20d").max_acceleration.shape == (8,)
    flat = flat_parameters("sia20d")
    del flat["robot.max_acceleration"]
    assert robot_from_params(flat).max_acceleration is None          # optional
    for value, words in (([1.0] * 6, "robot.max_acceleration has 6 values"),
                         ([1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0], r"robot.max_acceleration\[2\]"),
                         ([1.0, -2.0, 1.0, 1.0, 1.0, 1.0, 1.0], r"robot.max_acceleration\[1\]"),
                         ([1.0] * 6 + [float("nan")], r"robot.max_acceleration\[6\]"),
                         ("fast", "robot.max_acceleration must be a list")):
        with pytest.raises(ConfigError, match=words):
            robot_from_params({**flat, "robot.max_acceleration": value})


def test_urdf_robots_have_no_acceleration_until_one_is_set():
    import dataclasses
    from pso_ik_ros.core import robot_from_urdf
    robot = robot_from_urdf((ROOT / "config" / "panda.urdf").read_text(), "panda_link0",
                            "panda_link8")
    assert robot.max_acceleration is None
    with_accel = dataclasses.replace(robot, max_acceleration=[10.0] * robot.dof)
    assert with_accel.max_acceleration.shape == (robot.dof,)
    with pytest.raises(ConfigError, match="max_acceleration"):
        dataclasses.replace(robot, max_acceleration=[10.0] * (robot.dof - 1))
    with pytest.raises(ConfigError, match="max_acceleration"):
        dataclasses.replace(robot, max_acceleration=[0.0] * robot.dof)


def test_the_core_imports_without_toppra():
    # toppra is imported inside time_parameterize only: the rest of the core works without it.
    out = run_hiding(
        ("toppra", "scipy"),
        "import numpy as np\n"
        "from pso_ik_ros.core import load_robot, time_parameterize, time_from_stamps\n"
        "r = load_robot('sia20d')\n"
        "q = np.array([r.home, r.home + 0.2])\n"
        "time_from_stamps(q, [0.0, 1.0], r.max_velocity, r.max_acceleration)\n"
        "time_parameterize(q, r.max_velocity, r.max_acceleration, method='spline')\n"
        "print('ok')\n", timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def tool_deviation(robot, q, timed, samples=200):
    """Largest distance [m] of the tool, along the quintic the controller follows (sampled
    here), from the straight segment between consecutive points' tool positions."""
    from pso_ik_ros.core.paths import polyline_distance
    _, pos, _, _ = sample_quintic(q, timed.times, timed.velocities, timed.accelerations, samples)
    segment = np.repeat(np.arange(len(q) - 1), samples)
    vertices = robot.fk(q)[:, :3, 3]
    tool = robot.fk(pos)[:, :3, 3]
    return max(polyline_distance(tool[segment == s], vertices[s:s + 2]).max()
               for s in range(len(q) - 1))


def test_stops_at_the_corners_keep_the_spline_on_the_requested_segments(sia20d, square_q):
    """The paper's square at 1 cm spacing: timed at speed through its corners, the controller's
    quintic overshoots them by more than 1 mm; time_within_deviation stops at them, and the
    tool then stays within 1 mm of every segment, still within the limits and through every
    point."""
    from pso_ik_ros.core.timing import time_within_deviation
    vmax, amax = sia20d.max_velocity, sia20d.max_acceleration
    plain = time_parameterize(square_q, vmax, amax)
    assert tool_deviation(sia20d, square_q, plain) > 1e-3          # the case needs stops
    timed, stops = time_within_deviation(square_q, lambda q: sia20d.fk(q)[:, :3, 3], 1e-3,
                                         vmax, amax)
    assert stops and tool_deviation(sia20d, square_q, timed) <= 1e-3
    assert np.all(timed.velocities[stops] == 0.0) and np.all(timed.accelerations[stops] == 0.0)
    v, a, pos = dense_peaks(square_q, timed, vmax, amax)
    assert v <= 1 + 1e-6 and a <= 1 + 1e-6
    np.testing.assert_allclose(pos[::400], square_q[:-1], atol=1e-12)
    # a straight line needs none
    line = square_q[:25]
    timed, stops = time_within_deviation(line, lambda q: sia20d.fk(q)[:, :3, 3], 1e-3, vmax,
                                         amax)
    assert stops == []
