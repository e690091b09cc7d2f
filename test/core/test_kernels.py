"""The compiled kernels' own promises: their trigonometry and random numbers, the best-first
schedule, the warm-up that loads them before serving."""
import math

import numpy as np
import pytest
from numba import njit

from pso_ik_ros.core import IkSolver, kernels, load_robot
from pso_ik_ros.core.local import LocalParams, Rows, lm_config
from pso_ik_ros.core.tolerances import Tolerances
from pso_ik_ros.core.warmup import warm_up


@njit(cache=True)
def _sincos_many(x, out):
    for i in range(x.shape[0]):
        out[0, i], out[1, i] = kernels.sincos(x[i])


def test_sincos_is_within_one_ulp_of_libm_over_every_joint_range():
    x = np.concatenate([np.linspace(-2 * math.pi - 1, 2 * math.pi + 1, 200_001),
                        [0.0, -0.0, math.pi / 4, math.pi / 2, math.pi, 1e-300]])
    out = np.empty((2, len(x)))
    _sincos_many(x, out)
    assert np.max(np.abs(out[0] - np.sin(x))) <= 2.3e-16
    assert np.max(np.abs(out[1] - np.cos(x))) <= 2.3e-16


@njit(cache=True)
def _scalar_draws(rng, count):
    out = np.empty(count)
    for i in range(count):
        out[i] = kernels.uniform(rng)
    return out


def test_the_vector_draws_are_the_scalar_stream():
    a, b = np.array([12345], np.uint64), np.array([12345], np.uint64)
    vector = np.empty(1000)
    kernels.uniforms(a, vector)
    assert np.array_equal(vector, _scalar_draws(b, 1000)) and a[0] == b[0]
    assert 0.0 <= vector.min() and vector.max() < 1.0
    assert abs(vector.mean() - 0.5) < 0.03          # 1000 draws: sigma of the mean ~ 0.009


def test_best_first_steps_the_row_next_to_its_solution_and_leaves_the_others():
    robot = load_robot("sia20d")
    q_true = robot.mid + 0.3
    target = robot.fk(q_true)
    rows = Rows(4, robot.dof)
    rows.q[:] = [robot.lower + 0.05, robot.upper - 0.05, q_true + 1e-3, robot.mid]
    cfg = lm_config(LocalParams(), Tolerances(1e-6, 1e-5))
    rows.init(robot, target, cfg, 0, 4)
    answer = rows.run(robot, target, cfg, np.zeros(1, np.uint64), 4, kernels.FIRST)
    assert answer == 2
    steps = rows.scal[:, kernels.S_ITERATIONS]
    assert steps[2] <= 3 and steps[[0, 1, 3]].sum() == 0, steps


def test_a_seed_at_its_solution_ends_the_solve_without_a_step():
    robot = load_robot("sda20d")
    q = robot.mid + 0.1
    result = IkSolver(robot, rng=0).solve(robot.fk(q), seed=q)
    assert result.success and result.reason == "local solver from the seed"
    np.testing.assert_array_equal(result.q, q)


def test_warm_up_loads_every_kernel_once_and_then_nothing():
    robot = load_robot("sia20d")
    warm_up(robot)                                  # whatever the session did before
    again = warm_up(robot)
    assert again.compiled == 0 and again.loaded == 0
    assert "loaded 0 compiled kernels" in again.summary()
    assert again.cache.endswith("__pycache__")


@pytest.mark.parametrize("name", ["sia20d", "sda20d"])
def test_kernel_fk_matches_a_product_of_dh_matrices(name):
    robot = load_robot(name)
    rng = np.random.default_rng(2)
    q = robot.lower + rng.random((70, robot.dof)) * (robot.upper - robot.lower)   # > LANES
    expected = []
    for row in q:
        pose = np.eye(4)
        for theta, d, a, alpha, offset in zip(row, robot.d, robot.a, robot.alpha,
                                              robot.theta_offset):
            ct, st = math.cos(theta + offset), math.sin(theta + offset)
            ca, sa = math.cos(alpha), math.sin(alpha)
            pose = pose @ np.array([[ct, -st * ca, st * sa, a * ct],
                                    [st, ct * ca, -ct * sa, a * st],
                                    [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]])
        expected.append(pose @ (robot.tool if robot.tool is not None else np.eye(4)))
    assert np.allclose(robot.fk(q), np.array(expected), atol=1e-12)
