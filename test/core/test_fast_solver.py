"""Cold solves at 1 um: the multi-start local stage, the memetic step, the time budget,
position-only solving and the tool-down (180 degree) family."""
import dataclasses

import numpy as np
import pytest

from pso_ik_ros.core import (IkSolver, PsoParams, load_robot, pose_errors, random_targets,
                             tool_down_targets)
from pso_ik_ros.core import kernels
from pso_ik_ros.core.local import LM_CHUNK, NO_RESTARTS, LocalParams, Rows, lm_config, solve_batch
from pso_ik_ros.core.pso import run_swarm
from pso_ik_ros.core.tolerances import Tolerances
from pso_ik_ros.core.rotations import rotation_angle, quaternion_from_matrix


@pytest.fixture(scope="module", params=["sia20d", "sda20d"])
def robot(request):
    return load_robot(request.param)


def test_defaults_are_one_micrometre_and_1e_5_rad(robot):
    solver = IkSolver(robot)
    assert solver.tolerances == Tolerances(position=1e-6, orientation=1e-5, position_only=False)


def test_cold_solves_of_random_targets_meet_one_micrometre(robot):
    solver = IkSolver(robot, rng=0)
    targets = random_targets(robot, 40, 5)
    results = [solver.solve(t) for t in targets]
    assert sum(r.success for r in results) >= 39
    for target, result in zip(targets, results):
        position, angle = pose_errors(target, robot.fk(result.q))
        assert position == pytest.approx(result.position_error, abs=1e-12)
        assert angle == pytest.approx(result.orientation_error, abs=1e-9)
        if result.success:
            assert position <= 1e-6 and angle <= 1e-5 and robot.within_limits(result.q)
    # most are solved by the multi-start stage alone, without any swarm
    assert sum("starts" in r.reason and r.generations == 0 for r in results) >= 35


def test_residuals_match_pose_errors_up_to_half_a_turn(robot):
    rng = np.random.default_rng(1)
    q = np.concatenate([robot.lower + rng.random((50, robot.dof)) * (robot.upper - robot.lower),
                        [robot.mid]])
    target = robot.fk(robot.mid)
    target[:3, :3] = target[:3, :3] @ np.diag([1.0, -1.0, -1.0])      # half a turn away
    rows = Rows(len(q), robot.dof)
    rows.q[:] = q
    cfg = lm_config(LocalParams(rotation_scale=1.0), Tolerances(1e-6, 1e-5))
    rows.init(robot, target, cfg, 0, len(q))
    tips = robot.fk(q)
    for i, tip in enumerate(tips):
        p, a = pose_errors(target, tip)
        assert rows.scal[i, kernels.S_POSITION] == pytest.approx(p, abs=1e-12)
        assert rows.scal[i, kernels.S_ANGLE] == pytest.approx(a, abs=1e-9)
        assert np.allclose(rows.tips[i], tip[:3], atol=1e-12)
        assert np.allclose(rows.err[i, :3], target[:3, 3] - tip[:3, 3], atol=1e-12)
        if a < np.pi - 1e-3:     # at exactly half a turn the rotation vector has no direction
            assert np.linalg.norm(rows.err[i, 3:]) == pytest.approx(a, abs=1e-9)
    assert rows.scal[-1, kernels.S_ANGLE] == pytest.approx(np.pi)
    assert rows.scal[-1, kernels.S_POSITION] == 0.0


def test_batched_local_solver_stops_at_the_first_row_in_tolerance(robot):
    q_true = robot.mid + 0.3
    target = robot.fk(q_true)
    starts = np.stack([robot.lower + 0.05, q_true + 1e-3, robot.upper - 0.05])
    out = solve_batch(robot, target, starts, LocalParams(), Tolerances(1e-6, 1e-5))
    assert out.success and out.rows.shape == starts.shape
    assert np.allclose(out.q, q_true, atol=1e-3)         # the row started next to it
    assert out.iterations <= 5


def test_rows_follow_the_robot_they_are_given(robot):
    # the same rows for a second robot of as many joints (another tool): its own chain
    tool = np.eye(4)
    tool[:3, 3] = (0.0, 0.05, 0.2)
    longer = dataclasses.replace(robot, tool=tool)
    q = np.stack([robot.mid + 0.2, robot.mid - 0.1])
    cfg = lm_config(LocalParams(), Tolerances())
    rows = Rows(2, robot.dof)
    for arm in (robot, longer, robot):
        rows.q[:] = q
        rows.init(arm, arm.fk(q[0]), cfg, 0, 2)
        np.testing.assert_allclose(rows.tips, arm.fk(q)[:, :3], atol=1e-12)
        assert rows.scal[0, kernels.S_SOLVED] > 0.0
        target = arm.fk(q[1] + 0.01)
        rows.init(arm, target, cfg, 0, 2)
        row = rows.run(arm, target, cfg, None, 2, kernels.FIRST)
        assert row == 1                                  # the row next to it
        position, angle = pose_errors(target, arm.fk(rows.q[row]))
        assert Tolerances().met(position, angle)


def test_one_runner_runs_in_chunks_of_lm_chunk_until_the_deadline(robot):
    target = robot.fk(robot.mid + 0.2)
    target[:3, 3] += 3.0 * robot.max_reach                  # out of reach: never solved
    cfg = lm_config(LocalParams(max_iterations=10_000), Tolerances(), restart=True)
    for chunks in (1, 3):
        rows = Rows(4, robot.dof)
        rows.q[:] = np.linspace(robot.lower + 0.1, robot.upper - 0.1, 4)
        rows.init(robot, target, cfg, 0, 4)
        calls = iter(range(10))          # clock() reads 0, 1, 2 ...: past it at call `chunks`
        answer = rows.run(robot, target, cfg, np.array([5], np.uint64), 4, kernels.FIRST,
                          deadline=chunks - 1.5, clock=lambda: next(calls))
        assert answer == kernels.BUDGET_USED
        assert rows.scal[:, kernels.S_ITERATIONS].sum() == chunks * LM_CHUNK
    # restarts draw from a generator state: none given is refused, not a shared one
    with pytest.raises(ValueError, match="generator state"):
        rows.run(robot, target, cfg, None, 4, kernels.FIRST)
    still = lm_config(LocalParams(max_iterations=50), Tolerances())
    rows.init(robot, target, still, 0, 4)
    assert rows.run(robot, target, still, None, 4, kernels.FIRST) == kernels.EXHAUSTED
    assert rows.scal[:, kernels.S_ITERATIONS].sum() == 200 and NO_RESTARTS[0] == 0


def test_the_memetic_step_runs_every_few_generations_and_stops_the_swarm_when_solved(robot):
    target = robot.fk(robot.mid + 0.2)
    params = PsoParams.preset("default", memetic_every=5, memetic_elite=3, desired_error=0.0)
    memetic = lm_config(LocalParams(max_iterations=3), Tolerances(1e-6, 1e-5))
    kernel_rng = np.array([7], dtype=np.uint64)
    out = run_swarm(robot, target, params, np.random.default_rng(0), kernel_rng,
                    memetic=memetic)
    assert out.solved and out.generations % 5 == 0 and out.generations < params.max_generations
    position, angle = pose_errors(target, robot.fk(out.q))
    assert position <= 1e-6 and angle <= 1e-5
    plain = run_swarm(robot, target, dataclasses.replace(params, max_generations=out.generations),
                      np.random.default_rng(0), kernel_rng)
    assert not plain.solved and plain.generations == out.generations
    assert pose_errors(target, robot.fk(plain.q))[0] > 1e-6


def test_the_memetic_swarm_solves_what_the_plain_swarm_does_not(robot):
    targets = random_targets(robot, 6, 8)
    plain = PsoParams.preset("default", starts=0, restarts=0, refine=False, memetic_every=0)
    memetic = PsoParams.preset("default", starts=0, restarts=0, refine=False, memetic_every=10)
    solved = {}
    for name, params in (("plain", plain), ("memetic", memetic)):
        solver = IkSolver(robot, params, rng=3)
        solved[name] = sum(solver.solve(t).success for t in targets)
    assert solved["plain"] == 0 and solved["memetic"] >= 3, solved


def test_a_time_budget_returns_the_best_in_time(robot):
    target = tool_down_targets(robot, 1, 0)[0]
    target[:3, 3] = (0.05, 0.0, 0.1)                     # inside the reach, not solvable
    # every stage together takes about 20 ms here: 5 ms cuts them short
    # (how far past the budget a solve ends is a figure of the benches, not of this test)
    solver = IkSolver(robot, rng=0, timeout=0.005)
    result = solver.solve(target)
    assert not result.success and "timeout after 0.005 s" in result.reason
    assert robot.within_limits(result.q)
    assert "timeout after 0.002 s" in solver.solve(target, timeout=0.002).reason
    assert IkSolver(robot, rng=0, timeout=0.5).solve(robot.fk(robot.mid + 0.2)).success
    with pytest.raises(ValueError, match="timeout"):
        IkSolver(robot, timeout=0.0)


def test_position_only_ignores_the_orientation(robot):
    q = robot.mid + 0.25
    target = robot.fk(q)
    target[:3, :3] = target[:3, :3] @ np.diag([1.0, -1.0, -1.0])     # tool flipped
    target[:3, 3] = robot.fk(robot.mid + 0.4)[:3, 3]
    loose = IkSolver(robot, rng=0, position_only=True).solve(target)
    position, angle = pose_errors(target, robot.fk(loose.q))
    assert loose.success and position <= 1e-6
    assert angle == pytest.approx(loose.orientation_error) and angle > 1e-3   # not pursued


def test_the_tool_down_family_is_solved(robot):
    # Feasible by selection: tool_down_targets gives positions the arm reaches with some
    # orientation and the exact 180-degree rotation Rz(yaw) diag(1, -1, -1); of these, the
    # first 12 that one full-pose solve (position and orientation) reaches are kept, from a
    # bounded number of draws.
    rng = np.random.default_rng(4)
    targets, solver = [], IkSolver(robot, rng=1)
    for _ in range(200):
        down = tool_down_targets(robot, 1, rng)[0]
        result = solver.solve(down)
        if result.success:
            position, angle = pose_errors(down, robot.fk(result.q))
            assert position <= 1e-6 and angle <= 1e-5
            targets.append(down)
        if len(targets) == 12:
            break
    else:
        pytest.fail(f"only {len(targets)} of 200 tool-down targets solved: 12 needed")
    assert all(np.array_equal(t[:3, 2], [0.0, 0.0, -1.0]) for t in targets)
    fresh = IkSolver(robot, rng=9)
    for target in targets:
        result = fresh.solve(target)
        position, angle = pose_errors(target, robot.fk(result.q))
        assert result.success and position <= 1e-6 and angle <= 1e-5, result.reason
    # the paper's quaternion conversion is exactly where this family breaks (eta = 0)
    q = quaternion_from_matrix(targets[0][:3, :3])
    assert abs(q[0]) < 1e-12 and rotation_angle(q, -q) == pytest.approx(0.0, abs=1e-12)
