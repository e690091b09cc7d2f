"""The Cartesian planner (a ladder graph over diverse IK): feasible-by-construction paths from
random starts on both arms, the graph search and its limits, the tool's deviation between
poses, the null-space smoothing, bad input, stop and progress, the paper preset's greedy way,
unreachable poses; self-motion and batched tracking.

Every plan is checked by our own forward kinematics, not by what the planner reports.
"""
import itertools
import re

import numpy as np
import pytest

from pso_ik_ros.bench.avoidance import line
from pso_ik_ros.bench.paths.cases import constructed_case
from pso_ik_ros.core import (IkSolver, PsoParams, line_path, load_robot, pose_errors,
                             square_path)
from pso_ik_ros.core import planner
from pso_ik_ros.core.collision import WORLD, Capsule, Element
from pso_ik_ros.core.collision_sources import collision_from_params
from pso_ik_ros.core.loading import flat_parameters
from pso_ik_ros.core.local import LocalParams
from pso_ik_ros.core.edges import segment_deviation
from pso_ik_ros.core.paths import TURN_LENGTH, jerks
from pso_ik_ros.core.planner import (BURST_MARGIN, BURST_RATIO, HUMP_MARGIN, PathPlan,
                                     PlanAborted, PlannerParams, _smooth, ladder, plan_path)
from pso_ik_ros.core.pose_tolerance import PoseTolerance
from pso_ik_ros.core.tolerances import Tolerances
from pso_ik_ros.core.tracking import Tracker, self_motion, track_rows

SIA = load_robot("sia20d")
SDA = load_robot("sda20d")
ROBOTS = {"sia20d": SIA, "sda20d": SDA}
BENT = np.radians([0, 30, 0, 60, 0, 40, 0])             # an ordinary SIA20D configuration


# ------------------------------------------------------------------------------- helpers


def track(solver, targets, start_q, start_index, direction, params, local):
    """A branch tracked as the planner tracks it (no collision model)."""
    tracker = Tracker(solver.robot, targets, local, solver.tolerances, params.max_joint_step)
    return tracker.track(start_q, start_index, direction, params.limit_gain)


def constructed_path(robot, trial, points=None, step=0.014):
    """Feasible by construction: FK of a straight joint-space segment inside 0.95 x the
    limits, ``points`` poses (40-80 when None), the largest joint step about ``step`` [rad].
    Returns (q (N, n), targets (N, 4, 4))."""
    rng = np.random.default_rng(trial)
    n = robot.dof
    lower, upper = 0.95 * robot.lower, 0.95 * robot.upper
    points = int(rng.integers(40, 81)) if points is None else points
    qa = lower + rng.random(n) * (upper - lower)
    direction = rng.normal(size=n)
    direction *= step * (points - 1) / np.abs(direction).max()
    qb = np.clip(qa + direction, lower, upper)
    q = qa + np.linspace(0.0, 1.0, points)[:, None] * (qb - qa)
    return q, robot.fk(q)


def old_constructed_path(trial, points=40):
    """The old file's SIA20D path: larger joint steps (a 0.6 rad normal spread over 40 poses)."""
    rng = np.random.default_rng(trial)
    qa = np.clip(SIA.lower + rng.random(7) * (SIA.upper - SIA.lower), SIA.lower * 0.95,
                 SIA.upper * 0.95)
    qb = np.clip(qa + rng.normal(size=7) * 0.6, SIA.lower * 0.95, SIA.upper * 0.95)
    q = qa + np.linspace(0.0, 1.0, points)[:, None] * (qb - qa)
    return q, SIA.fk(q)


def point_segment_distance(p, a, b):
    """Distance [m] of point p (3,) from the segment a-b (3,), written out plainly."""
    ab = b - a
    length2 = float(ab @ ab)
    if length2 == 0.0:
        return float(np.linalg.norm(p - a))
    s = min(max(float((p - a) @ ab) / length2, 0.0), 1.0)
    return float(np.linalg.norm(p - (a + s * ab)))


def numpy_deviation(robot, q, targets, samples):
    """Per edge of q (N, n): the largest tool distance from the segment between the requested
    positions, at ``samples`` evenly spaced interior joint-space interpolation points."""
    out = []
    for i in range(len(q) - 1):
        a, b = targets[i][:3, 3], targets[i + 1][:3, 3]
        worst = 0.0
        for k in range(1, samples + 1):
            t = k / (samples + 1)
            p = robot.fk(q[i] + t * (q[i + 1] - q[i]))[:3, 3]
            worst = max(worst, point_segment_distance(p, a, b))
        out.append(worst)
    return np.array(out)


def planner_samples(q, step):
    """The interpolation points per edge the planner uses: every ``step`` of the path's
    largest joint step, at least 3."""
    return int(max(3, np.ceil(np.abs(np.diff(q, axis=0)).max() / step)))


def check_poses(robot, q, targets, tolerance=(1e-6, 1e-5)):
    """Every row of q inside the limits and on its pose, by our own FK."""
    assert np.all(robot.within_limits(q))
    position, angle = pose_errors(targets, robot.fk(q).reshape(len(q), 4, 4))
    assert np.all(position <= tolerance[0]) and np.all(angle <= tolerance[1])


def check_plan(plan, targets, robot=SIA, params=None, complete=True):
    """A plan checked by our own FK: its prefix on the poses and within the limits, its steps
    and length from the answer, its bookkeeping consistent."""
    params = params or PlannerParams()
    assert isinstance(plan, PathPlan)
    q = plan.q
    solved = len(q)
    assert plan.poses == len(targets) and len(plan.results) == solved
    assert plan.fraction == solved / len(targets)
    assert plan.first_failed_index == (-1 if solved == len(targets) else solved)
    assert plan.complete == (solved == len(targets))
    if complete:
        assert plan.complete and plan.fraction == 1.0
    check_poses(robot, q, targets[:solved])
    assert all(r.success for r in plan.results)
    steps = np.abs(np.diff(q, axis=0)).max(axis=1) if solved > 1 else np.zeros(0)
    if solved > 1:                                          # from the answer, not the report
        assert steps.max() <= params.max_joint_step
    np.testing.assert_allclose(plan.joint_steps, steps)
    assert plan.joint_length == pytest.approx(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())
    assert np.isfinite(plan.max_deviation) and plan.max_deviation >= 0.0
    return steps


def greedy_path(solver, targets, seed):
    """Each pose solved seeded with the previous answer (what IkSolver.solve_path did)."""
    q, previous = [], seed
    for target in targets:
        result = solver.solve(target, seed=previous)
        assert result.success
        q.append(result.q)
        previous = result.q
    return np.array(q)


# ------------------------------------------------------------------------------- whole plans


CASES = [("sia20d", trial) for trial in (0, 1, 2, 3)] + [("sda20d", trial) for trial in (0, 1, 2)]


@pytest.mark.parametrize("name, trial", CASES)
def test_feasible_by_construction_paths_complete_from_a_random_far_start(name, trial):
    robot = ROBOTS[name]
    q_true, targets = constructed_path(robot, trial)
    rng = np.random.default_rng(100 + trial)
    seed = robot.lower + rng.random(robot.dof) * (robot.upper - robot.lower)
    assert np.abs(seed - q_true[0]).max() > 0.5              # the robot starts far off
    params = PlannerParams()
    plan = plan_path(IkSolver(robot, rng=trial), targets, seed=seed, params=params)
    steps = check_plan(plan, targets, robot, params)
    construction_step = np.abs(np.diff(q_true, axis=0)).max()
    assert steps.max() <= 3.0 * construction_step + 0.02
    # the tool between poses, where a controller interpolating joints takes it
    assert plan.max_deviation <= 0.5e-3
    deviation = segment_deviation(robot, plan.q, targets, params.deviation_step)
    assert plan.max_deviation == pytest.approx(deviation.max(), rel=1e-9, abs=1e-12)
    ours = numpy_deviation(robot, plan.q, targets, planner_samples(plan.q, params.deviation_step))
    np.testing.assert_allclose(deviation, ours, rtol=1e-7, atol=1e-10)
    assert numpy_deviation(robot, plan.q, targets, 9).max() <= 0.5e-3   # denser: still close
    assert "ladder graph" in plan.reason and plan.branches_tried >= 1
    assert all(np.isnan(r.cost) and r.reason == "planned" for r in plan.results)


def bench_case(bench_seed, case, robot=SIA):
    """The path bench's constructed case (its --seed, the case's index): (targets (80, 4, 4)
    [m], start (n,) [rad], the construction's joints (80, n) [rad])."""
    draws = np.random.default_rng([bench_seed, list(ROBOTS.values()).index(robot), 0])
    for _ in range(case + 1):
        targets, start, q_true = constructed_case(robot, draws)
    return targets, start, q_true


def test_a_branch_through_a_nearly_singular_pose_goes_on():
    # the bench's constructed SDA20D case (0, 183): every solution of pose 50 is nearly
    # singular (the smallest singular value of the Jacobian 1e-3), Levenberg-Marquardt creeps
    # there; with 40 iterations a pose every branch ended at pose 49 and no rung's start
    # reached 1e-6 m (solver rng 1; 2 of rng 0-9 failed)
    targets, start, q_true = bench_case(0, 183, SDA)
    assert np.linalg.svd(SDA.jacobian(q_true[50]), compute_uv=False).min() < 2e-3
    plan = plan_path(IkSolver(SDA, rng=1, timeout=0.05), targets, seed=start)
    steps = check_plan(plan, targets, SDA)
    assert steps.max() <= 3.0 * np.abs(np.diff(q_true, axis=0)).max() + 0.02


@pytest.mark.parametrize("bench_seed, case, rng", [(0, 57, 0), (2, 0, 0), (2, 28, 0), (3, 4, 6),
                                                   (3, 4, 0), (3, 8, 1), (0, 84, 0)])
def test_a_branch_whose_steps_rise_near_a_singularity_gives_way_to_a_smooth_one(bench_seed, case,
                                                                               rng):
    # the path bench's constructed SIA20D cases where the graph kept a branch whose steps rise
    # to 4.4-11 x the construction's near a singularity (the seed's distance bought it, or no
    # smoother branch was in the rungs); the bound is the bench's. (3, 4) needs the jerky rungs'
    # random starts (the library's give one rung again and again); (3, 4, 0), (3, 8, 1) and
    # (0, 84, 0) gave 5.1, 9.1 and 11 x with one jerky rung at the worst pose alone, ranked
    # once without the seed ((3, 4, 0) still fails with no rungs either side, JERK_AROUND = 0);
    # (0, 84) crosses the wrist singularity (joint 5 through 0 near pose 8): every first-rung
    # branch ends there, and one rung at the jump joined a new branch 0.157 rad off
    targets, start, q_true = bench_case(bench_seed, case)
    plan = plan_path(IkSolver(SIA, rng=rng, timeout=0.05), targets, seed=start)
    steps = check_plan(plan, targets)
    assert steps.max() <= 3.0 * np.abs(np.diff(q_true, axis=0)).max() + 0.02


@pytest.mark.parametrize("bench_seed, case, rng", [(3, 8, 2), (3, 8, 5)])
def test_the_step_bound_holds_with_a_free_spin_too(bench_seed, case, rng):
    # the same construction planned with the tool free to spin about its z axis: the graph rode
    # a branch of 7.7-7.9 x the construction's steps with one rung at the worst pose alone
    targets, start, q_true = bench_case(bench_seed, case)
    plan = plan_path(IkSolver(SIA, rng=rng, timeout=0.05), targets, seed=start,
                     tolerance=PoseTolerance.free_spin())
    assert plan.complete and len(plan.q) == len(targets)
    reached = np.array([SIA.fk(q) for q in plan.q])       # our own FK: on the point, tool z on
    np.testing.assert_array_less(                         # the target's, any spin about it
        np.linalg.norm(reached[:, :3, 3] - targets[:, :3, 3], axis=1), 1e-6)
    tilt = np.arccos(np.clip(np.sum(reached[:, :3, 2] * targets[:, :3, 2], axis=1), -1, 1))
    np.testing.assert_array_less(tilt, 1e-5)
    assert np.all(SIA.lower <= plan.q) and np.all(plan.q <= SIA.upper)
    steps = np.abs(np.diff(plan.q, axis=0)).max()
    assert steps <= 3.0 * np.abs(np.diff(q_true, axis=0)).max() + 0.02


def test_jerks_are_steps_over_the_median_or_over_the_best_rate_per_tool_motion():
    def path(steps, travel, turn=0.0):
        """A 7-joint path of these steps [rad] (all joints alike), its targets moving the tool
        by ``travel`` [m] along x and turning it by ``turn`` [rad] about z per edge."""
        q = np.concatenate([[0.0], np.cumsum(steps)])[:, None] * np.ones(7)
        angle = np.concatenate([[0.0], np.cumsum(np.full(len(steps), turn))])
        targets = np.repeat(np.eye(4)[None], len(q), axis=0)
        targets[:, 0, 3] = np.concatenate([[0.0], np.cumsum(travel)])
        targets[:, 0, 0] = targets[:, 1, 1] = np.cos(angle)
        targets[:, 1, 0], targets[:, 0, 1] = np.sin(angle), -np.sin(angle)
        return q, targets

    def expected(steps, motion):                         # by hand, the docstring's words
        rate = np.min(steps / motion)
        return steps - np.minimum(BURST_RATIO * np.median(steps) + BURST_MARGIN,
                                  BURST_RATIO * rate * motion + HUMP_MARGIN)

    def over(*args, **kwargs):
        return jerks(*path(*args, **kwargs), BURST_RATIO, BURST_MARGIN, HUMP_MARGIN)

    travel = np.array([0.02] * 5 + [0.005] * 15)         # [m]: the tool slows down 4 x
    even = np.full(20, 0.01)                             # even steps: the rate rises 4 x
    np.testing.assert_allclose(over(even, travel), expected(even, travel))
    assert np.all(over(even, travel) <= 0)               # 0.01 <= 3 x 0.0025 + 0.005: smooth
    rising = np.array([0.01] * 5 + [0.03] * 15)          # 12 x the best rate, the median 0.03
    np.testing.assert_allclose(over(rising, travel), expected(rising, travel))
    assert np.all(over(rising, travel)[5:] > 0) and np.all(over(rising, travel)[:5] <= 0)
    assert np.all(rising <= BURST_RATIO * np.median(rising) + BURST_MARGIN)   # not a burst
    # the bench's seed-0 SIA20D case 113 had this shape (its best rate above the construction's:
    # 4.55 x its step at the end) and was let through with the burst's margin of 0.02 rad
    assert over(np.linspace(0.0164, 0.0638, 79), np.full(79, 0.01)).max() > 0
    burst = np.array([0.01] * 19 + [0.06])               # one step over 3 x the median + 0.02
    travel = np.full(20, 0.005)
    assert np.flatnonzero(over(burst, travel) > 0).tolist() == [19]
    np.testing.assert_allclose(over(burst, travel, turn=0.1),     # a turn is TURN_LENGTH m/rad
                               expected(burst, travel + TURN_LENGTH * 0.1))
    assert len(over(burst[:0], travel[:0])) == 0         # a single point has no steps


@pytest.mark.parametrize("trial", [0, 6])
def test_a_path_whose_seed_branch_fails_is_completed_on_another(trial):
    solver = IkSolver(SIA, rng=0)
    q_true, targets = old_constructed_path(trial)
    params = PlannerParams()
    local = LocalParams(max_iterations=params.iterations, max_step=0.2)
    # a start on another branch of the first pose whose own track breaks before the end
    branches = [r.q for r in solver.solve_many(targets[0], 8, seed=q_true[0], timeout=0.05,
                                               distinct=0.3, mode="distance") if r.success]
    seed = None
    for q in branches:
        if np.abs(q - q_true[0]).max() > 0.3:
            tracked, failed = track(solver, targets, q[None], 0, +1, params, local)
            if failed[0] < len(targets):
                seed = q
                break
    assert seed is not None, "no branch of the first pose breaks when tracked alone"
    assert np.all(np.isnan(tracked[0, failed[0]:])) and np.all(np.isfinite(tracked[0, :failed[0]]))
    plan = plan_path(IkSolver(SIA, rng=1), targets, seed=seed)
    check_plan(plan, targets)
    assert plan.branches_tried > 1
    assert np.abs(plan.q[0] - seed).max() > 0.3             # it left the seed's branch


@pytest.mark.parametrize("position_only", [False, True])
def test_a_plan_is_judged_by_the_solver_s_tolerances(position_only):
    # loose tolerances: tracking stops inside them, so the answers show which test is in force
    solver = IkSolver(SIA, rng=0, position_tolerance=1e-3, orientation_tolerance=1e-2,
                      position_only=position_only)
    targets = line_path(SIA.fk(SIA.home), (0.0, 1.0, 0.0), length=0.1, points=11)
    plan = plan_path(solver, targets, seed=SIA.home)
    assert plan.complete and all(r.success for r in plan.results), plan.reason
    position, angle = pose_errors(targets, SIA.fk(plan.q))
    assert np.all(position <= 1e-3) and np.any(position > 1e-6)
    np.testing.assert_allclose([r.position_error for r in plan.results], position, atol=1e-12)
    if not position_only:
        assert np.all(angle <= 1e-2)


def test_no_jitter_on_a_straight_line_and_the_square():
    solver = IkSolver(SIA, rng=0)
    targets = line_path(SIA.fk(SIA.home), (0.0, 1.0, 0.0), length=0.25, points=26)
    plan = plan_path(solver, targets, seed=SIA.home)
    steps = check_plan(plan, targets)
    np.testing.assert_allclose(plan.q[0], SIA.home, atol=1e-3)   # the seed's own branch
    greedy = greedy_path(IkSolver(SIA, rng=0), targets, SIA.home)
    greedy_length = np.linalg.norm(np.diff(greedy, axis=0), axis=1).sum()
    assert plan.joint_length <= 1.02 * greedy_length
    assert steps.max() <= 1.5 * np.median(steps) + 1e-3       # even steps, no jitter
    square = square_path(SIA.fk(SIA.home))
    plan = plan_path(solver, square, seed=SIA.home)
    steps = check_plan(plan, square)
    assert steps.max() <= BURST_RATIO * np.median(steps) + BURST_MARGIN   # no burst left


def test_a_single_pose_is_a_complete_plan_of_one_point():
    plan = plan_path(IkSolver(SIA, rng=0), SIA.fk(BENT)[None], seed=BENT)
    check_plan(plan, SIA.fk(BENT)[None])
    assert len(plan.q) == 1 and plan.joint_steps.shape == (0,) and plan.joint_length == 0.0
    assert plan.max_deviation == 0.0


def test_max_joint_step_fails_a_forced_flip():
    solver = IkSolver(SIA, rng=0)
    flipped = BENT.copy()
    flipped[0] = np.radians(150)                            # the arm turned 150 deg about S
    targets = np.stack([SIA.fk(BENT), SIA.fk(flipped)])
    plan = plan_path(solver, targets, seed=BENT)
    check_plan(plan, targets, complete=False)
    assert plan.first_failed_index == 1 and plan.fraction == 0.5
    assert "max_joint_step" in plan.reason and "pose 1" in plan.reason
    # a large step allowed, and the swing of the tool along the arc (far from the chord)
    params = PlannerParams(max_joint_step=4.0, max_cartesian_deviation=2.0)
    loose = plan_path(IkSolver(SIA, rng=0), targets, seed=BENT, params=params)
    check_plan(loose, targets, params=params)
    assert np.abs(np.diff(loose.q, axis=0)).max() > 2.0
    assert loose.max_deviation > 0.1                        # the arc bows far from the chord


# ------------------------------------------------------------------------------- deviation


def test_segment_deviation_matches_numpy_and_the_arc_of_a_base_turn():
    # joint S only: the tool runs on a horizontal circle about the base z axis, the requested
    # segments are its chords; at an edge's midpoint the distance is the sagitta
    q = np.tile(BENT, (5, 1))
    q[:, 0] = np.linspace(0.0, 0.6, 5)
    targets = SIA.fk(q)
    tool = targets[:, :3, 3]
    radius = np.hypot(tool[:, 0], tool[:, 1])
    np.testing.assert_allclose(radius, radius[0], rtol=1e-12)
    np.testing.assert_allclose(tool[:, 2], tool[0, 2], rtol=1e-12)
    for step in (1.0, 0.02, 0.007):
        deviation = segment_deviation(SIA, q, targets, step)
        assert deviation.shape == (4,) and np.all(deviation > 0.0)
        ours = numpy_deviation(SIA, q, targets, planner_samples(q, step))
        np.testing.assert_allclose(deviation, ours, rtol=1e-9, atol=1e-12)
    # three points per edge (a coarse step): t = 1/4, 1/2, 3/4, the midpoint among them
    sagitta = radius[0] * (1.0 - np.cos(0.15 / 2))
    np.testing.assert_allclose(segment_deviation(SIA, q, targets, 1.0), sagitta, rtol=1e-9)
    # a path of identical points: the tool never moves
    still = np.tile(BENT, (4, 1))
    np.testing.assert_array_equal(segment_deviation(SIA, still, SIA.fk(still), 0.02),
                                  np.zeros(3))
    # fewer than two points: no edge
    assert segment_deviation(SIA, BENT[None], SIA.fk(BENT)[None], 0.02).shape == (0,)


def test_segment_deviation_on_uneven_edges_against_a_dense_numpy_check():
    q_true, targets = constructed_path(SIA, 3, points=6, step=0.2)
    q = q_true.copy()
    q[2] += 0.1                                              # uneven edges; targets kept
    targets = SIA.fk(q)
    deviation = segment_deviation(SIA, q, targets, 0.02)
    ours = numpy_deviation(SIA, q, targets, planner_samples(q, 0.02))
    np.testing.assert_allclose(deviation, ours, rtol=1e-9, atol=1e-12)
    dense = numpy_deviation(SIA, q, targets, 60)
    assert np.all(deviation <= dense * 1.01 + 1e-9)          # samples of the same curve


def two_poses_20_cm_apart(extra_before=0):
    """BENT's pose and one 20 cm along +y (joint interpolation bows the tool ~7 mm), after
    ``extra_before`` poses 1 cm apart on the same line."""
    start = SIA.fk(BENT)
    targets = line_path(start, (0.0, 1.0, 0.0), length=0.01 * max(extra_before, 1),
                        points=max(extra_before, 1) + 1)[:extra_before + 1]
    far = targets[-1].copy()
    far[1, 3] += 0.2
    return np.concatenate([targets, far[None]])


@pytest.mark.parametrize("extra_before", [0, 9])
def test_an_edge_whose_tool_strays_is_dropped_and_the_path_ends_before_it(extra_before):
    targets = two_poses_20_cm_apart(extra_before)
    last = len(targets) - 1
    params = PlannerParams(max_cartesian_deviation=1e-3)
    plan = plan_path(IkSolver(SIA, rng=0), targets, seed=BENT, params=params)
    check_plan(plan, targets, params=params, complete=False)
    assert plan.first_failed_index == last and plan.fraction == last / len(targets)
    assert "strays" in plan.reason and f"between poses {last - 1} and {last}" in plan.reason
    assert "max_cartesian_deviation 1 mm" in plan.reason
    strayed = float(re.search(r"strays ([0-9.e+-]+) mm", plan.reason).group(1))
    assert strayed > 1.0                                    # over the limit, in mm
    # the edges kept are within the limit, and the plan says how far they went (sampled
    # where the whole path's largest step put the points: close to the prefix's own figure)
    assert plan.max_deviation <= 1e-3
    kept = segment_deviation(SIA, plan.q, targets[:last], params.deviation_step)
    assert plan.max_deviation == pytest.approx(kept.max(initial=0.0), rel=0.05, abs=1e-9)
    if last > 1:
        dense = numpy_deviation(SIA, plan.q, targets[:last], 60).max()
        assert plan.max_deviation <= 1.001 * dense + 1e-12
    # allowed to stray: the same path completes, and the bow is real
    params = PlannerParams(max_cartesian_deviation=0.05)
    plan = plan_path(IkSolver(SIA, rng=0), targets, seed=BENT, params=params)
    check_plan(plan, targets, params=params)
    deviation = segment_deviation(SIA, plan.q, targets, params.deviation_step)
    assert 1e-3 < plan.max_deviation <= 0.05
    assert plan.max_deviation == pytest.approx(deviation.max(), rel=1e-9)


# ------------------------------------------------------------------------------- the ladder


def brute_force(layers, seed, params, weights, forbidden=None):
    """The furthest-reaching path of least cost, over every combination of nodes."""
    forbidden = forbidden or {}
    for reach in range(len(layers), 0, -1):
        best, best_cost = None, np.inf
        for path in itertools.product(*(range(len(layer)) for layer in layers[:reach])):
            cost = params.seed_weight * np.linalg.norm(layers[0][path[0]] - seed)
            for i in range(1, reach):
                d = layers[i][path[i]] - layers[i - 1][path[i - 1]]
                if np.abs(d).max() > params.max_joint_step \
                        or (path[i - 1], path[i]) in forbidden.get(i, ()):
                    cost = np.inf
                    break
                cost += (d * d) @ weights
            if cost < best_cost:
                best, best_cost = list(path), cost
        if best is not None:
            return best, best_cost
    return [], np.inf


def hand_layers(last=((0.8, 0.0), (1.2, 0.0))):
    """Two branches along joint 0: node 0 starts at the seed and steps 0.4, node 1 starts 1 rad
    away and steps 0.1."""
    return [np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[0.4, 0.0], [1.1, 0.0]]),
            np.array(last, dtype=float)]


def test_ladder_takes_the_least_cost_path_steps_against_the_seed_distance():
    seed, weights = np.zeros(2), np.ones(2)
    # the smooth branch: 0.05 * 1 + 2 * 0.1^2 = 0.07 against 2 * 0.4^2 = 0.32 from the seed
    path, cost = ladder(hand_layers(), seed, PlannerParams(seed_weight=0.05), weights, {})
    assert path == [1, 1, 1] and cost == pytest.approx(0.07)
    # the seed's distance weighs more: the near but jerky branch
    path, cost = ladder(hand_layers(), seed, PlannerParams(seed_weight=1.0), weights, {})
    assert path == [0, 0, 0] and cost == pytest.approx(0.32)
    # joint weights: steps of joint 0 weigh nothing, so only the seed distance counts
    path, cost = ladder(hand_layers(), seed, PlannerParams(seed_weight=0.05),
                         np.array([0.0, 1.0]), {})
    assert path == [0, 0, 0] and cost == pytest.approx(0.0)


def test_ladder_respects_max_joint_step_and_stops_where_no_edge_goes_on():
    seed, weights = np.zeros(2), np.ones(2)
    # steps of 0.4 are too big: only the smooth branch, whatever the seed is worth
    path, _ = ladder(hand_layers(), seed, PlannerParams(max_joint_step=0.3, seed_weight=1.0),
                      weights, {})
    assert path == [1, 1, 1]
    # every node of the last pose out of reach: the path ends at pose 1
    path, cost = ladder(hand_layers(last=((3.0, 0.0), (4.0, 0.0))), seed,
                         PlannerParams(seed_weight=0.05), weights, {})
    assert path == [1, 1] and cost == pytest.approx(0.06)
    # a pose without nodes ends it too; a first pose without nodes gives no path
    path, _ = ladder(hand_layers(last=np.zeros((0, 2))), seed, PlannerParams(), weights, {})
    assert len(path) == 2
    path, cost = ladder([np.zeros((0, 2))] + hand_layers()[1:], seed, PlannerParams(),
                         weights, {})
    assert path == [] and cost == np.inf


def test_ladder_honours_forbidden_edges():
    seed, weights, params = np.zeros(2), np.ones(2), PlannerParams(seed_weight=0.05)
    # the best edge into pose 2 forbidden: 1.1 -> 0.8 (0.05 + 0.01 + 0.09 = 0.15 < 0.32)
    path, cost = ladder(hand_layers(), seed, params, weights, {2: {(1, 1)}})
    assert path == [1, 1, 0] and cost == pytest.approx(0.15)
    path, cost = ladder(hand_layers(), seed, params, weights, {2: {(1, 1), (1, 0)}})
    assert path == [0, 0, 0] and cost == pytest.approx(0.32)
    # the one edge left (0.4 -> 1.2) is over max_joint_step: the path ends at pose 1
    path, cost = ladder(hand_layers(), seed, params, weights, {2: {(1, 1), (1, 0), (0, 0)}})
    assert path == [1, 1] and cost == pytest.approx(0.06)
    everything = {2: {(a, b) for a in range(2) for b in range(2)}}
    path, cost = ladder(hand_layers(), seed, params, weights, everything)
    assert path == [1, 1] and cost == pytest.approx(0.06)


def test_ladder_matches_a_brute_force_search_on_random_layers():
    rng = np.random.default_rng(7)
    for trial in range(30):
        n = int(rng.integers(1, 4))
        sizes = rng.integers(1, 4, size=int(rng.integers(2, 5)))
        layers = [rng.normal(scale=0.4, size=(int(m), n)) for m in sizes]
        seed = rng.normal(size=n)
        weights = rng.random(n) + 0.1
        params = PlannerParams(max_joint_step=float(rng.uniform(0.3, 1.2)),
                               seed_weight=float(rng.uniform(0.0, 0.5)))
        forbidden = {}
        for i in range(1, len(layers)):
            for a in range(len(layers[i - 1])):
                for b in range(len(layers[i])):
                    if rng.random() < 0.2:
                        forbidden.setdefault(i, set()).add((a, b))
        path, cost = ladder(layers, seed, params, weights, forbidden)
        expected, expected_cost = brute_force(layers, seed, params, weights, forbidden)
        assert len(path) == len(expected), trial
        assert cost == pytest.approx(expected_cost, rel=1e-12, abs=1e-12), trial


# ------------------------------------------------------------------------------- smoothing


def jittery_path(points=30, noise=0.03, trial=3):
    """Targets of a straight joint path, and a solution of each that jitters in the null space
    (LM from a perturbed copy of the path)."""
    rng = np.random.default_rng(trial)
    qa = np.radians([20, 30, 10, 60, -10, 40, 5])
    q_true = qa + np.linspace(0.0, 1.0, points)[:, None] * 0.3
    targets = SIA.fk(q_true)
    noisy = q_true + rng.normal(size=q_true.shape) * noise
    q = np.empty_like(q_true)
    for i in range(points):
        rows, ok = track_rows(SIA, targets[i], noisy[i], LocalParams(), Tolerances(),
                              limit_gain=0.0)
        assert ok[0]
        q[i] = rows[0]
    assert np.abs(q - q_true).max() > 0.01                   # off the straight path
    return q, targets


def squared_steps(q, weights=None):
    d = np.diff(q, axis=0)
    return float(((d * d) @ (np.ones(q.shape[1]) if weights is None else weights)).sum())


@pytest.mark.parametrize("seed_weight", [0.0, 0.05])
def test_smoothing_keeps_every_pose_and_lowers_the_squared_steps(seed_weight):
    q0, targets = jittery_path()
    check_poses(SIA, q0, targets)
    solver = IkSolver(SIA, rng=0)
    params = PlannerParams(seed_weight=seed_weight)
    seed = q0[0] + 0.2                                       # the robot somewhere near
    weights = np.ones(SIA.dof)
    q = q0.copy()
    moves = _smooth(SIA, solver.tolerances, targets, q, weights, seed, params)
    assert moves > 0
    check_poses(SIA, q, targets)                            # no pose moved off its target
    assert np.abs(np.diff(q, axis=0)).max() <= params.max_joint_step

    def cost(path):
        return squared_steps(path, weights) + seed_weight * np.linalg.norm(path[0] - seed)

    assert cost(q) <= cost(q0)                              # each move lowers it
    if seed_weight == 0.0:
        assert squared_steps(q) < 0.5 * squared_steps(q0)    # and the jitter mostly goes
    # no sweeps: nothing moves
    still = q0.copy()
    assert _smooth(SIA, solver.tolerances, targets, still, weights, seed,
                   PlannerParams(smoothing_sweeps=0)) == 0
    np.testing.assert_array_equal(still, q0)


def test_smoothing_with_joint_weights_and_a_tight_max_joint_step():
    q0, targets = jittery_path(trial=4)
    solver = IkSolver(SIA, rng=0)
    weights = np.array([4.0, 4.0, 1.0, 1.0, 0.5, 0.5, 0.1])
    steps0 = np.abs(np.diff(q0, axis=0)).max()
    params = PlannerParams(seed_weight=0.0, max_joint_step=steps0)
    q = q0.copy()
    _smooth(SIA, solver.tolerances, targets, q, weights, q0[0], params)
    check_poses(SIA, q, targets)
    assert np.abs(np.diff(q, axis=0)).max() <= steps0 + 1e-12
    assert squared_steps(q, weights) <= squared_steps(q0, weights)


def test_plans_with_and_without_smoothing_are_both_valid():
    _, targets = constructed_path(SIA, 11)
    for params in (PlannerParams(smoothing_sweeps=0), PlannerParams()):
        plan = plan_path(IkSolver(SIA, rng=3), targets, seed=SIA.home, params=params)
        check_plan(plan, targets, params=params)


# ------------------------------------------------------------------------------- bad input


def test_bad_targets_are_refused():
    solver = IkSolver(SIA, rng=0)
    good = line_path(SIA.fk(SIA.home), points=4)
    nan = good.copy()
    nan[2, 0, 3] = np.nan
    inf = good.copy()
    inf[1, 1, 1] = np.inf
    for bad in (nan, inf, np.zeros((3, 4)), np.zeros((3, 3, 3)), good[0], np.zeros((0, 4, 4))):
        with pytest.raises(ValueError, match="targets"):
            plan_path(solver, bad, seed=SIA.home)


def test_bad_joint_weights_and_seeds_are_refused():
    solver = IkSolver(SIA, rng=0)
    targets = line_path(SIA.fk(SIA.home), length=0.02, points=3)
    for weights in ((1.0,) * 6, (1.0,) * 8):
        with pytest.raises(ValueError, match="joint_weights has"):
            plan_path(solver, targets, seed=SIA.home, params=PlannerParams(joint_weights=weights))
    with pytest.raises(ValueError, match="seed"):
        plan_path(solver, targets, seed=np.zeros(6))
    with pytest.raises(ValueError, match="seed"):
        plan_path(solver, targets, seed=SIA.upper + 0.5)
    # right length: accepted, and the plan valid
    params = PlannerParams(joint_weights=(2.0, 2.0, 1.0, 1.0, 1.0, 0.5, 0.0))
    check_plan(plan_path(solver, targets, seed=SIA.home, params=params), targets, params=params)


@pytest.mark.parametrize("field, value", [
    ("max_joint_step", 0.0), ("max_joint_step", np.nan), ("branches", 0), ("distinct", -0.1),
    ("limit_gain", -0.01), ("seed_weight", -1.0), ("iterations", 0), ("anchors", -1),
    ("anchor_timeout", 0.0), ("smoothing_sweeps", -1), ("max_cartesian_deviation", 0.0),
    ("max_cartesian_deviation", -1e-3), ("max_cartesian_deviation", np.nan),
    ("deviation_step", 0.0), ("joint_weights", ()), ("joint_weights", (1.0,) * 6 + (np.nan,)),
    ("joint_weights", (1.0,) * 6 + (-1.0,)), ("joint_weights", (np.inf,) * 7)])
def test_planner_parameters_are_checked(field, value):
    with pytest.raises(ValueError, match="PlannerParams"):
        PlannerParams(**{field: value})


def test_planner_parameters_at_their_bounds_are_accepted():
    PlannerParams(anchors=0, smoothing_sweeps=0, seed_weight=0.0, distinct=0.0, limit_gain=0.0,
                  branches=1, iterations=1, joint_weights=(0.0,) * 7)


# ------------------------------------------------------------------------------- stop, progress


def test_stop_aborts_the_plan():
    _, targets = constructed_path(SIA, 1, points=40)
    with pytest.raises(PlanAborted, match="stopped at pose"):
        plan_path(IkSolver(SIA, rng=0), targets, seed=SIA.home, stop=lambda: True)
    calls = []

    def later():                                            # true once a few poses are done
        calls.append(1)
        return len(calls) > 5

    with pytest.raises(PlanAborted):
        plan_path(IkSolver(SIA, rng=0), targets, seed=SIA.home, stop=later)
    assert issubclass(PlanAborted, RuntimeError)
    # a stop that never asks: the plan as without one
    plan = plan_path(IkSolver(SIA, rng=0), targets, seed=SIA.home, stop=lambda: False)
    check_plan(plan, targets)


def test_progress_counts_up_to_every_pose_of_a_complete_plan():
    _, targets = constructed_path(SIA, 2, points=50)
    counts = []
    plan = plan_path(IkSolver(SIA, rng=0), targets, seed=SIA.home, progress=counts.append)
    check_plan(plan, targets)
    assert counts and all(isinstance(c, int) for c in counts)
    assert all(b >= a for a, b in zip(counts, counts[1:]))
    assert 1 <= counts[0] and counts[-1] == len(targets)


# ------------------------------------------------------------------------------- greedy, failures


@pytest.mark.parametrize("tolerance", [(1e-6, 1e-5), (1e-3, 1e-2)])
def test_the_paper_preset_plans_greedily_and_reports_consistently(tolerance):
    solver = IkSolver(SIA, PsoParams.preset("paper", max_generations=60), rng=0,
                      position_tolerance=tolerance[0], orientation_tolerance=tolerance[1])
    assert not solver.params.refine
    targets = line_path(SIA.fk(SIA.home), (0.0, 1.0, 0.0), length=0.02, points=4)
    counts = []
    plan = plan_path(solver, targets, seed=SIA.home, progress=counts.append)
    assert plan.reason.startswith("greedy")
    assert plan.branches_tried == 1
    solved = len(plan.q)
    assert plan.fraction == solved / len(targets)
    assert plan.first_failed_index == (-1 if solved == len(targets) else solved)
    assert counts == list(range(1, solved + 1))
    # what it solved is within the solver's tolerances and steps, by our own FK
    check_poses(SIA, plan.q, targets[:solved], tolerance)
    steps = np.abs(np.diff(plan.q, axis=0)).max(axis=1) if solved > 1 else np.zeros(0)
    np.testing.assert_allclose(plan.joint_steps, steps)
    assert np.all(steps <= PlannerParams().max_joint_step)
    deviation = segment_deviation(SIA, plan.q, targets[:solved], PlannerParams().deviation_step)
    assert plan.max_deviation == pytest.approx(deviation.max(initial=0.0), abs=1e-12)
    if not plan.complete:
        assert f"pose {solved}" in plan.reason
    with pytest.raises(PlanAborted):
        plan_path(solver, targets, seed=SIA.home, stop=lambda: True)


def test_an_unreachable_pose_in_the_middle_ends_the_plan_there():
    targets = line_path(SIA.fk(SIA.home), (0.0, 1.0, 0.0), length=0.1, points=10)
    targets[5, :3, 3] += (4.0, 0.0, 0.0)                    # 4 m away: out of reach
    plan = plan_path(IkSolver(SIA, rng=0), targets, seed=SIA.home)
    check_plan(plan, targets, complete=False)
    assert plan.first_failed_index == 5 and plan.fraction == 5 / 10 and len(plan.q) == 5
    assert "pose 5 is not solved" in plan.reason and "past pose 4" in plan.reason


def unreachable_first_pose():
    targets = line_path(SIA.fk(SIA.home), (0.0, 1.0, 0.0), length=0.1, points=4)
    targets[0, :3, 3] += (4.0, 0.0, 0.0)
    return targets


@pytest.mark.parametrize("preset", ["default", "paper"])
def test_an_unreachable_first_pose_gives_an_empty_plan(preset):
    solver = IkSolver(SIA, PsoParams.preset(preset, max_generations=5), rng=0)
    plan = plan_path(solver, unreachable_first_pose(), seed=SIA.home)
    assert len(plan.results) == 0 and plan.poses == 4
    assert plan.first_failed_index == 0 and plan.fraction == 0.0 and not plan.complete
    assert plan.joint_steps.shape == (0,) and plan.joint_length == 0.0
    assert ("first pose" in plan.reason) if preset == "default" else ("pose 0" in plan.reason)


def test_the_joints_of_an_empty_plan_are_an_empty_array():
    plan = plan_path(IkSolver(SIA, rng=0), unreachable_first_pose(), seed=SIA.home)
    assert plan.q.shape == (0, SIA.dof)


# ------------------------------------------------------------------------------- tracking


def test_track_follows_a_path_both_ways_and_marks_where_a_branch_fails():
    solver = IkSolver(SIA, rng=0)
    q_true, targets = constructed_path(SIA, 5, points=30)
    params = PlannerParams()
    local = LocalParams(max_iterations=params.iterations, max_step=0.2)
    q_all, failed = track(solver, targets, q_true[-1][None], len(targets) - 1, -1, params, local)
    assert q_all.shape == (1, 30, SIA.dof) and failed[0] == -1    # back to the start
    check_poses(SIA, q_all[0], targets)
    q_all, failed = track(solver, targets, q_true[:1], 0, +1, params, local)
    assert failed[0] == 30
    check_poses(SIA, q_all[0], targets)
    # a pose out of reach: the branch ends there, NaN from it on
    broken = targets.copy()
    broken[12, :3, 3] += (4.0, 0.0, 0.0)
    q_all, failed = track(solver, broken, q_true[:1], 0, +1, params, local)
    assert failed[0] == 12
    assert np.all(np.isnan(q_all[0, 12:])) and np.all(np.isfinite(q_all[0, :12]))


def test_a_tracked_branch_ends_at_a_step_over_max_joint_step():
    q_true, targets = constructed_path(SIA, 5, points=10)
    local = LocalParams(max_iterations=40, max_step=0.2)
    free = Tracker(SIA, targets, local, Tolerances(), max_joint_step=0.5)
    q_all, failed = free.track(q_true[:1], 0, +1)
    assert failed[0] == 10 and np.all(np.isfinite(q_all))
    tight = Tracker(SIA, targets, local, Tolerances(), max_joint_step=1e-4)  # the tool moves
    q_all, failed = tight.track(q_true[:1], 0, +1)
    assert failed[0] == 1 and np.all(np.isnan(q_all[0, 1:]))


class Wall:
    """A stand-in collision model: configurations with joint 0 above ``at`` [rad] collide."""

    def __init__(self, at):
        self.at = at

    def clearance(self, q):
        return np.where(q[:, 0] > self.at, -1.0, 1.0), None

    def describe(self, q, margin):
        return f"the wall at {self.at} rad"


def test_a_colliding_branch_is_repaired_up_to_repairs_per_pose_and_the_rest_end():
    q_true = np.radians([0, 30, 0, 60, 0, 40, 0]) + np.linspace(0.0, 0.2, 10)[:, None]
    targets = SIA.fk(q_true)
    wall = Wall(0.5 * (q_true[4, 0] + q_true[5, 0]))        # from pose 5 on
    calls = []

    def repair(target, q, previous):          # says each colliding solution is clear
        calls.append((target, previous.copy()))
        return q

    tracker = Tracker(SIA, targets, LocalParams(max_iterations=40, max_step=0.2), Tolerances(),
                      0.5, model=wall, margin=0.01, repairs=1, repair=repair)
    q_all, failed = tracker.track(np.stack([q_true[0], q_true[0]]), 0, +1)
    assert list(failed) == [10, 5]                       # one repaired at every pose, one ends
    assert np.all(np.isfinite(q_all[0])) and np.all(np.isnan(q_all[1, 5:]))
    check_poses(SIA, q_all[0], targets)
    assert tracker.blocked == {i: f"the wall at {wall.at} rad" for i in range(5, 10)}
    assert len(calls) == 5
    for i, (target, previous) in zip(range(5, 10), calls):
        np.testing.assert_array_equal(target, targets[i])
        np.testing.assert_array_equal(previous, q_all[0, i - 1])


def test_the_planner_hands_branches_that_come_too_close_to_the_repair(monkeypatch):
    # a small ball by the wrist of a swing's free plan: tracked branches come too close there,
    # and the penalised search (planner._repair) moves them clear
    start = SIA.home.copy()
    end = start.copy()
    end[0] = 0.8
    targets = line(SIA, start, end, 30)
    free = plan_path(IkSolver(SIA, rng=5), targets, seed=start)
    model = collision_from_params(SIA, flat_parameters("sia20d"))
    wrist = dict(model.world_capsules(free.q[15]))["link_r"]
    world = model.with_obstacles(
        [Element("ball", WORLD, (Capsule.sphere(wrist.b + (0.0, 0.0, 0.06), 0.02),))])
    repaired, original = [], planner._repair

    def spy(solver, model, params, region, target, q, previous):
        clear = original(solver, model, params, region, target, q, previous)
        repaired.append(clear is not None)
        if clear is not None:                       # the repair's contract, checked here
            assert world.clearance(clear[None])[0][0] >= solver.collision_margin
            assert np.abs(clear - previous).max() <= params.max_joint_step
            check_poses(SIA, clear[None], target[None])
        return clear

    monkeypatch.setattr(planner, "_repair", spy)
    fixed = PlannerParams(anchors=0, anchor_timeout=100.0, repair_timeout=100.0)  # by count
    plan = plan_path(IkSolver(SIA, rng=5, collision=world), targets, seed=start, params=fixed)
    assert plan.complete, plan.reason
    assert sum(repaired) > 0                        # repairs ran, and some moved a branch clear
    assert world.clearance(plan.q)[0].min() >= 0.01
    repaired.clear()
    none = PlannerParams(anchors=0, anchor_timeout=100.0, collision_repairs=0)
    plan_path(IkSolver(SIA, rng=5, collision=world), targets, seed=start, params=none)
    assert not repaired


def test_self_motion_moves_a_joint_away_from_its_limit_and_not_the_tool():
    q0 = np.radians([10, 40, 20, 60, 10, 30, 0])
    q0[2] = SIA.upper[2] - 0.05          # joint E (upper-arm roll: it takes part in self-motion)
    target = SIA.fk(q0)
    target[:3, 3] += (0.0, 0.002, 0.0)                    # the next pose, 2 mm on
    local = LocalParams()
    plain, ok0 = track_rows(SIA, target, q0[None], local, Tolerances(), limit_gain=0.0)
    pulled, ok1 = track_rows(SIA, target, q0[None], local, Tolerances(), limit_gain=0.05)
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


def test_track_rows_moves_every_row_on_its_own():
    q_true, targets = constructed_path(SIA, 8, points=3)
    rows = np.stack([q_true[0], q_true[0] + 0.01, q_true[0] - 0.01])
    q, ok = track_rows(SIA, targets[1], rows, LocalParams(), Tolerances(), limit_gain=0.0)
    assert q.shape == (3, SIA.dof) and ok.shape == (3,) and np.all(ok)
    check_poses(SIA, q, np.repeat(targets[1][None], 3, axis=0))
    assert len({tuple(np.round(row, 9)) for row in q}) == 3        # each its own solution
    # rows outside the limits are clipped in first
    outside = q_true[0].copy()
    outside[0] = SIA.upper[0] + 1.0
    q, ok = track_rows(SIA, targets[0], outside[None], LocalParams(), Tolerances(),
                       limit_gain=0.0)
    assert np.all(SIA.within_limits(q))


def test_a_small_jerk_gets_no_rungs_the_paper_square_from_home():
    """The SIA20D's square from home has a corner 0.007 rad over the hump threshold (3x the
    path's best rate): under JERK_SMALL it gets no rungs (they found nothing smoother and cost
    10x the plan), and the plan starts at home, every step within 0.1 rad, by our FK."""
    robot = load_robot("sia20d")
    targets = square_path(robot.fk(robot.home))
    plan = plan_path(IkSolver(robot, rng=0), targets, seed=robot.home)
    assert plan.complete and "0 rungs added" in plan.reason, plan.reason
    q = plan.q
    assert np.abs(np.diff(np.vstack([robot.home, q]), axis=0)).max() < 0.1
    position, angle = pose_errors(targets, robot.fk(q))
    assert position.max() <= 1e-6 and angle.max() <= 1e-5
