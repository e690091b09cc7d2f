"""PSO solver, paths and presets."""
import dataclasses
import math

import numpy as np
import pytest

from pso_ik_ros.core import (IkResult, IkSolver, PsoParams, Tolerances, circle_path, line_path,
                             load_robot, path_joint_steps, plan_path, pose_errors, square_path)
from pso_ik_ros.core import kernels
from pso_ik_ros.core.chain import Chain
from pso_ik_ros.core.local import LocalParams, Rows, lm_config
from pso_ik_ros.core.pso import pso_settings, run_swarm
from pso_ik_ros.core.robot import Robot

from hidden import run_hiding


@pytest.fixture(scope="module", params=["sia20d", "sda20d"])
def robot(request):
    return load_robot(request.param)


def test_paper_preset_reads_the_paper():
    p = PsoParams.preset("paper")
    assert (p.swarm_size, p.max_generations, p.c1, p.c2) == (50, 300, 2.0, 2.0)
    assert (p.inertia_start, p.inertia_step, p.velocity_limit) == (1.0, 0.01, 0.009)
    assert p.inertia_min == -math.inf                 # literal: w goes negative
    assert (p.objective, p.quaternion_weight, p.matrix_weight) == ("quaternion", 200.0, 60.0)
    assert p.quaternion_conversion == "paper" and p.elitism and not p.refine
    assert PsoParams.preset("paper", objective="matrix").objective == "matrix"


@pytest.mark.parametrize("bad", [dict(swarm_size=0), dict(velocity_limit=0.0),
                                 dict(objective="euler"), dict(random_coefficients="x"),
                                 dict(desired_error=-1.0), dict(c1=math.nan),
                                 dict(inertia_start=math.inf), dict(velocity_limit=math.nan),
                                 dict(quaternion_weight=0.0), dict(c2=-1.0)])
def test_bad_parameters_are_refused(bad):
    with pytest.raises(ValueError, match="PsoParams"):
        PsoParams(**bad)
    with pytest.raises(ValueError, match="unknown PSO preset"):
        PsoParams.preset("fast")


def _bowl() -> Robot:
    """Three slides along x, y, z in [-1, 1] m: the position cost is a bowl, 1000 |q - p| mm."""
    chain = Chain(base=np.eye(4), axes=np.eye(3), kinds=("prismatic",) * 3,
                  after=np.tile(np.eye(4), (3, 1, 1)))
    return Robot(name="xyz", joint_names=("x", "y", "z"), chain=chain, lower=np.full(3, -1.0),
                 upper=np.full(3, 1.0))


def test_swarm_follows_algorithm_1_on_a_bowl():
    # The swarm must stay in the box, stop below the desired error, and the velocity limit must
    # bound every step: one generation per kernel call, every position seen.
    robot, centre = _bowl(), np.array([0.3, -0.2, 0.5])
    target = np.eye(4)
    target[:3, 3] = centre
    params = PsoParams.preset("paper", desired_error=1e-3, inertia_min=0.4)
    rng = np.random.default_rng(0)
    x = robot.lower + rng.random((params.swarm_size, 3)) * 2.0
    v, cost = np.zeros_like(x), np.empty(len(x))
    links, prismatic = robot.kernel_args
    code = kernels.OBJ_POSITION
    kernels.swarm_costs(links, prismatic, target, code, 0, 1.0, x, cost)
    assert np.allclose(cost, 1000 * np.linalg.norm(x - centre, axis=1))
    best_x, best_cost = x.copy(), cost.copy()
    global_x = best_x[np.argmin(best_cost)].copy()
    state = np.array([0.0, 1.0, best_cost.min(), 0.0])
    positions, rows, kernel_rng = [x.copy()], Rows(1, 3), np.array([3], np.uint64)
    for _ in range(params.max_generations + 1):          # bounded: it stops by 300
        if not kernels.swarm_run(links, prismatic, robot.limits, target, code, 0, 1.0,
                                 pso_settings(params), 0.009 * (robot.upper - robot.lower), x,
                                 v, best_x, best_cost, global_x, state, kernel_rng, 1,
                                 np.zeros(kernels.C_SIZE), rows.q, rows.tips, rows.jac,
                                 rows.err, rows.scal):
            break
        positions.append(x.copy())
    else:
        pytest.fail(f"swarm_run still running after {params.max_generations + 1} generations")
    generations = int(state[kernels.G_GENERATION])
    assert state[kernels.G_COST] < 1e-3 and 0 < generations < 300
    assert len(positions) == generations + 1
    assert np.linalg.norm(global_x - centre) < 1e-6
    steps = np.abs(np.diff(np.array(positions), axis=0))
    assert steps.max() <= 0.009 * 2.0 + 1e-12
    assert all(np.all((p >= -1) & (p <= 1)) for p in positions)
    out = run_swarm(robot, target, params, np.random.default_rng(0), np.array([3], np.uint64),
                    position_only=True)
    assert out.generations == generations and np.allclose(out.q, global_x)


def test_elitism_keeps_the_seed_when_nothing_is_better():
    robot = _bowl()
    seed = np.array([0.25, 0.75, -0.5])
    target = np.eye(4)
    target[:3, 3] = seed
    out = run_swarm(robot, target, PsoParams.preset("paper", max_generations=5, desired_error=0.0),
                    np.random.default_rng(0), np.array([1], np.uint64), seed, position_only=True)
    np.testing.assert_array_equal(out.q, seed)


def test_reachable_poses_are_solved_inside_the_limits(robot):
    rng = np.random.default_rng(3)
    solver = IkSolver(robot, PsoParams.preset("default"), rng=4)
    for _ in range(5):
        q_true = rng.uniform(robot.lower, robot.upper) * 0.8
        result = solver.solve(robot.fk(q_true))
        assert isinstance(result, IkResult)
        assert result.success, result
        assert result.position_error <= 1e-6 and result.orientation_error <= 1e-5
        assert robot.within_limits(result.q)
        check = robot.fk(result.q)
        assert np.linalg.norm(check[:3, 3] - robot.fk(q_true)[:3, 3]) == pytest.approx(
            result.position_error, abs=1e-12)
        assert result.solve_time > 0


def test_paper_preset_improves_on_its_seed_and_stays_in_the_limits():
    robot = load_robot("sia20d")
    start = robot.fk(robot.home)
    target = square_path(start)[1]                    # 10 mm from the seed's pose
    solver = IkSolver(robot, PsoParams.preset("paper"), rng=0)
    seed_cost = float(solver.cost_fn(target)(start[None])[0])
    result = solver.solve(target, seed=robot.home)
    assert result.cost < seed_cost
    assert robot.within_limits(result.q)
    assert 0 < result.generations <= 300


@pytest.mark.parametrize("preset", ["paper", "default"])
def test_path_results_never_leave_the_limits(preset):
    robot = load_robot("sda20d")
    targets = square_path(robot.fk(robot.home))[:12]
    solver, results, previous = IkSolver(robot, PsoParams.preset(preset), rng=1), [], robot.home
    for target in targets:                       # each pose seeded with the previous answer
        results.append(solver.solve(target, seed=previous))
        previous = results[-1].q
    assert len(results) == 12
    q = np.array([r.q for r in results])
    assert np.all(robot.within_limits(q))
    assert results[0].generations == 0               # the home pose is its own seed
    # Continuity: 10 mm steps move no joint by more than a few degrees.
    assert np.abs(np.diff(np.vstack([robot.home, q]), axis=0)).max() < 0.2
    np.testing.assert_allclose(path_joint_steps(results),
                               np.abs(np.diff(q, axis=0)).max(axis=1))   # what it reports


def test_default_preset_solves_the_whole_square_continuously(robot):
    targets = square_path(robot.fk(robot.home))
    results = list(plan_path(IkSolver(robot, rng=0), targets, seed=robot.home).results)
    from pso_ik_ros.core import pose_errors
    assert all(r.success for r in results)
    q = np.array([r.q for r in results])
    for target, pose in zip(targets, robot.fk(q)):            # by FK, not by the report
        position, angle = pose_errors(target, pose)
        assert position <= 1e-6 and angle <= 1e-5
    assert np.abs(np.diff(np.vstack([robot.home, q]), axis=0)).max() < 0.1


def test_bad_seeds_and_targets_are_refused():
    robot = load_robot("sia20d")
    solver = IkSolver(robot, rng=0)
    target = robot.fk(robot.home)
    with pytest.raises(ValueError, match="7 joints"):
        solver.solve(target, seed=[0.0] * 6)
    with pytest.raises(ValueError, match="outside the limits of joint_l"):
        solver.solve(target, seed=[0.0, 2.5, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="NaN"):
        solver.solve(target, seed=[0.0, math.nan, 0, 0, 0, 0, 0])
    bad = target.copy()
    bad[0, 3] = math.inf
    with pytest.raises(ValueError, match="finite"):
        solver.solve(bad)


def test_square_line_and_circle_paths():
    start = np.eye(4)
    start[:3, 3] = (0.5, 0.0, 0.8)
    square = square_path(start)
    assert square.shape == (100, 4, 4)
    np.testing.assert_allclose(square[:, :3, :3], np.broadcast_to(np.eye(3), (100, 3, 3)))
    np.testing.assert_allclose(square[0], start)
    corners = square[[0, 25, 50, 75], :3, 3]
    np.testing.assert_allclose(corners, [[0.5, 0, 0.8], [0.5, 0.25, 0.8], [0.5, 0.25, 1.05],
                                         [0.5, 0, 1.05]], atol=1e-12)
    steps = np.linalg.norm(np.diff(np.vstack([square[:, :3, 3], square[:1, :3, 3]]), axis=0),
                           axis=1)
    np.testing.assert_allclose(steps, 0.01, atol=1e-12)     # 250 mm / 25
    line = line_path(start, direction=(0, 0, 2.0), length=0.3, points=4)
    np.testing.assert_allclose(line[:, 2, 3], [0.8, 0.9, 1.0, 1.1])
    circle = circle_path(start, radius=0.1, points=40, normal=(0, 0, 1), first_direction=(1, 0, 0))
    np.testing.assert_allclose(circle[0], start)
    centre = np.array([0.5, 0.1, 0.8])
    np.testing.assert_allclose(np.linalg.norm(circle[:, :3, 3] - centre, axis=1), 0.1)
    np.testing.assert_allclose(circle[:, 2, 3], 0.8)
    with pytest.raises(ValueError, match="parallel"):
        square_path(start, normal=(0, 1, 0), first_direction=(0, 2, 0))


def test_solver_arguments_are_checked():
    with pytest.raises(ValueError, match="tolerances"):
        IkSolver(load_robot("sia20d"), position_tolerance=0.0)
    params = dataclasses.replace(PsoParams.preset("default"), swarm_size=10)
    assert IkSolver(load_robot("sia20d"), params).params.swarm_size == 10


def test_tolerances_are_the_one_success_test_on_floats_and_arrays():
    tol = Tolerances(position=1e-3, orientation=1e-2)
    assert tol.met(1e-3, 1e-2) is True                   # the bounds are inside
    assert tol.met(1.1e-3, 0.0) is False and tol.met(0.0, 1.1e-2) is False
    assert tol.met(math.nan, 0.0) is False and tol.met(0.0, math.nan) is False
    position = np.array([[0.0, 2e-3], [5e-4, 1e-3]])
    angle = np.array([[0.5, 0.0], [1e-2, 2e-2]])
    np.testing.assert_array_equal(tol.met(position, angle), [[False, False], [True, False]])
    free = Tolerances(position=1e-3, orientation=1e-2, position_only=True)
    assert free.met(1e-3, math.pi) is True and free.met(2e-3, 0.0) is False
    np.testing.assert_array_equal(free.met(position, angle), [[True, False], [True, True]])
    for bad in ({"position": 0.0}, {"orientation": -1.0}, {"position": math.nan}):
        with pytest.raises(ValueError, match="tolerances must be > 0"):
            Tolerances(**bad)


@pytest.mark.parametrize("position_only", [False, True])
def test_the_kernels_apply_the_same_test_as_tolerances(position_only):
    # every LM row's solved flag (written by the kernels from lm_config) is Tolerances.met of
    # that row's errors, for rows on both sides of each bound
    robot = load_robot("sia20d")
    q0 = robot.mid + 0.2
    target = robot.fk(q0)
    tol = Tolerances(position=2e-4, orientation=3e-3, position_only=position_only)
    rng = np.random.default_rng(4)
    q = q0 + rng.normal(size=(200, robot.dof)) * np.geomspace(1e-6, 1e-2, 200)[:, None]
    q[100:, :-1] = q0[:-1]                   # the tool's roll alone: the position stays
    rows = Rows(len(q), robot.dof)
    rows.q[:] = np.clip(q, robot.lower, robot.upper)
    rows.init(robot, target, lm_config(LocalParams(), tol), 0, len(q))
    position, angle = rows.scal[:, kernels.S_POSITION], rows.scal[:, kernels.S_ANGLE]
    solved = rows.scal[:, kernels.S_SOLVED] > 0.0
    assert 0 < solved.sum() < len(q)
    assert np.any((position <= tol.position) & (angle > tol.orientation))   # a case that splits
    np.testing.assert_array_equal(solved, tol.met(position, angle))


def test_the_solver_holds_its_tolerances_and_judges_success_by_them():
    robot = load_robot("sia20d")
    solver = IkSolver(robot, rng=0, position_tolerance=2e-4, orientation_tolerance=3e-3,
                      position_only=True)
    assert solver.tolerances == Tolerances(2e-4, 3e-3, True)
    with pytest.raises(AttributeError):
        solver.tolerances = Tolerances()          # fixed: the kernels' settings come from it
    target = robot.fk(robot.mid + 0.2)
    target[:3, :3] = target[:3, :3] @ np.diag([1.0, -1.0, -1.0])     # half a turn away
    result = solver.solve(target, seed=robot.mid)
    position, angle = pose_errors(target, robot.fk(result.q))
    # position only: the orientation stays wherever the position's solution leaves it
    assert result.success and position <= 2e-4 and angle > 3e-3
    strict = IkSolver(robot, position_tolerance=2e-4, orientation_tolerance=3e-3)
    assert not strict.tolerances.met(result.position_error, result.orientation_error)


def test_core_runs_with_rclpy_absent():
    # In a fresh interpreter that cannot import any ROS module, the core imports and solves.
    out = run_hiding(
        ("rclpy", "geometry_msgs", "nav_msgs", "sensor_msgs", "trajectory_msgs", "std_msgs",
         "pso_ik_interfaces"),
        "from pso_ik_ros.core import load_robot, IkSolver\n"
        "r = load_robot('sia20d')\n"
        "res = IkSolver(r, rng=0).solve(r.fk(r.home))\n"
        "assert res.success, res\n"
        "assert not any(m.split('.')[0] == 'rclpy' for m in sys.modules)\n"
        "print('ok')\n")
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_velocity_limited_times_keep_every_joint_within_its_limit():
    from pso_ik_ros.core import peak_velocity_ratio, velocity_limited_times
    q = np.array([[0.0, 0.0], [0.2, 0.1], [0.2, 0.1], [0.2, -0.5]])
    vmax = np.array([1.0, 2.0])
    times = velocity_limited_times(q, vmax, start_time=0.5, min_step=0.01)
    np.testing.assert_allclose(times, [0.5, 0.7, 0.71, 1.01])
    assert np.all(np.diff(times) > 0)
    def peak(times):                       # |dq| / dt of each segment over its limit
        return np.max(np.abs(np.diff(q, axis=0)) / np.diff(times)[:, None] / vmax)
    assert peak(times) == pytest.approx(1.0)
    assert peak_velocity_ratio(q, times, vmax) == pytest.approx(peak(times))
    half = velocity_limited_times(q, vmax, scaling=0.5, min_step=0.01)
    assert peak(half) == pytest.approx(0.5)
    assert peak_velocity_ratio(q, half, vmax) == pytest.approx(peak(half))
    with pytest.raises(ValueError):
        velocity_limited_times(q, vmax, scaling=0.0)


def test_targets_beyond_the_reach_are_answered_at_once(robot):
    solver = IkSolver(robot, PsoParams.preset("default"), rng=0)
    target = robot.fk(robot.mid)
    target[:3, 3] *= (robot.max_reach + 0.01) / np.linalg.norm(target[:3, 3])
    result = solver.solve(target)
    assert not result.success and result.generations == 0 and "out of reach" in result.reason
    assert result.position_error > 0.01 - 1e-9 and robot.within_limits(result.q)
    # the bound holds: no random configuration gets beyond it
    span = robot.upper - robot.lower
    q = robot.lower + np.random.default_rng(0).random((2000, robot.dof)) * span
    assert np.linalg.norm(robot.fk(q)[:, :3, 3], axis=1).max() <= robot.max_reach
