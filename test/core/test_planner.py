"""The Cartesian planner: branches when the seed's branch fails, self-motion away from the
limits, max_joint_step, feasible-by-construction paths from random starts."""
import numpy as np
import pytest

from pso_ik_ros.core import IkSolver, line_path, load_robot, pose_errors, square_path
from pso_ik_ros.core.local import LocalParams
from pso_ik_ros.core.planner import (PlannerParams, _track, diverse_solutions, plan_path,
                                     self_motion, track_rows)

SIA = load_robot("sia20d")


def constructed_path(trial, points=40):
    """Feasible by construction: FK of a straight joint-space segment inside the limits."""
    rng = np.random.default_rng(trial)
    qa = np.clip(SIA.lower + rng.random(7) * (SIA.upper - SIA.lower), SIA.lower * 0.95,
                 SIA.upper * 0.95)
    qb = np.clip(qa + rng.normal(size=7) * 0.6, SIA.lower * 0.95, SIA.upper * 0.95)
    q = qa + np.linspace(0.0, 1.0, points)[:, None] * (qb - qa)
    return q, SIA.fk(q)


def check_plan(plan, targets, tolerance=(1e-6, 1e-5)):
    q = plan.q
    assert len(q) == len(targets) and plan.complete and plan.fraction == 1.0
    assert np.all(SIA.within_limits(q))
    for target, pose in zip(targets, SIA.fk(q)):
        position, angle = pose_errors(target, pose)
        assert position <= tolerance[0] and angle <= tolerance[1]
    steps = np.abs(np.diff(q, axis=0)).max(axis=1)          # from the answer, not the report
    assert steps.max() <= PlannerParams().max_joint_step
    np.testing.assert_allclose(plan.joint_steps, steps)
    assert plan.joint_length == pytest.approx(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())


@pytest.mark.parametrize("trial, branch", [(0, 1), (6, 1)])
def test_a_path_whose_seed_branch_runs_into_a_limit_is_completed_on_another(trial, branch):
    solver = IkSolver(SIA, rng=0)
    q_true, targets = constructed_path(trial)
    # a start on another branch of the first pose (the robot happens to be there)
    seed = diverse_solutions(solver, targets[0], 8, 0.3, np.random.default_rng(1))[branch]
    assert np.max(np.abs(seed - q_true[0])) > 0.3
    tracked, failed, _ = _track(solver, targets, seed[None], 0, +1, PlannerParams(),
                                LocalParams())
    assert failed[0] < len(targets)                        # greedy tracking from it fails
    last = tracked[0, failed[0] - 1]
    assert np.min(np.minimum(last - SIA.lower, SIA.upper - last)) < 0.05   # at a limit
    plan = plan_path(solver, targets, seed=seed, rng=2)
    check_plan(plan, targets)
    assert "another branch" in plan.reason and plan.branches_tried > 1


def test_feasible_by_construction_paths_complete_from_random_starts():
    solver = IkSolver(SIA, rng=0)
    rng = np.random.default_rng(5)
    for trial in range(20, 26):
        _, targets = constructed_path(trial)
        seed = SIA.lower + rng.random(7) * (SIA.upper - SIA.lower)
        check_plan(plan_path(solver, targets, seed=seed, rng=trial), targets)


def test_self_motion_moves_a_joint_away_from_its_limit_and_not_the_tool():
    q0 = SIA.mid.copy()
    q0[:] = np.radians([10, 40, 20, 60, 10, 30, 0])
    q0[2] = SIA.upper[2] - 0.05          # joint E (upper-arm roll: it takes part in self-motion)
    target = SIA.fk(q0)
    target[:3, 3] += (0.0, 0.002, 0.0)                    # the next pose, 2 mm on
    local = LocalParams()
    plain, ok0 = track_rows(SIA, target, q0[None], local, 1e-6, 1e-5, limit_gain=0.0)
    pulled, ok1 = track_rows(SIA, target, q0[None], local, 1e-6, 1e-5, limit_gain=0.05)
    assert ok0[0] and ok1[0]                              # both reach the pose
    assert SIA.upper[2] - pulled[0, 2] > SIA.upper[2] - plain[0, 2] + 0.003
    position, angle = pose_errors(target, SIA.fk(pulled[0]))
    assert position <= 1e-6 and angle <= 1e-5
    # the step itself: the joint leaves its limit, the tool stays (to first order)
    moved = self_motion(SIA, q0[None], 0.05)[0]
    assert moved[2] < q0[2] - 0.005
    position, angle = pose_errors(SIA.fk(q0), SIA.fk(moved))
    assert position < 0.05 * np.abs(moved - q0).max() and angle < 0.05 * np.abs(moved - q0).max()
    middle = SIA.mid + 0.1                                # nothing near a limit: no motion
    np.testing.assert_array_equal(self_motion(SIA, middle[None], 0.05)[0], middle)


def test_no_self_motion_jitter_on_a_straight_line_and_the_square_as_before():
    solver = IkSolver(SIA, rng=0)
    targets = line_path(SIA.fk(SIA.home), (0.0, 1.0, 0.0), length=0.25, points=26)
    plan = plan_path(solver, targets, seed=SIA.home)
    greedy = np.array([r.q for r in solver.solve_path(targets, seed=SIA.home)])
    check_plan(plan, targets)
    greedy_length = np.linalg.norm(np.diff(greedy, axis=0), axis=1).sum()
    assert np.linalg.norm(np.diff(plan.q, axis=0), axis=1).sum() <= 1.02 * greedy_length
    steps = np.abs(np.diff(plan.q, axis=0)).max(axis=1)
    assert steps.max() <= 1.5 * np.median(steps) + 1e-3   # even steps, no jitter
    square = square_path(SIA.fk(SIA.home))
    plan = plan_path(solver, square, seed=SIA.home)
    check_plan(plan, square)
    assert plan.branches_tried == 1 and plan.reason == "tracked from the seed"


def test_max_joint_step_fails_a_forced_flip():
    solver = IkSolver(SIA, rng=0)
    a = SIA.fk(np.radians([0, 30, 0, 60, 0, 40, 0]))
    b = SIA.fk(np.radians([150, 30, 0, 60, 0, 40, 0]))   # the arm turned 150 deg about S
    plan = plan_path(solver, np.stack([a, b]), seed=np.radians([0, 30, 0, 60, 0, 40, 0]), rng=0)
    assert not plan.complete and plan.first_failed_index == 1 and plan.fraction == 0.5
    assert "max_joint_step" in plan.reason
    loose = plan_path(solver, np.stack([a, b]), seed=np.radians([0, 30, 0, 60, 0, 40, 0]),
                      params=PlannerParams(max_joint_step=4.0), rng=0)
    assert loose.complete and np.abs(np.diff(loose.q, axis=0)).max() > 2.0
    for target, pose in zip((a, b), SIA.fk(loose.q)):
        position, angle = pose_errors(target, pose)
        assert position <= 1e-6 and angle <= 1e-5


def test_planner_parameters_are_checked():
    with pytest.raises(ValueError, match="PlannerParams"):
        PlannerParams(max_joint_step=0.0)
    with pytest.raises(ValueError, match="targets"):
        plan_path(IkSolver(SIA), np.zeros((3, 4)))
