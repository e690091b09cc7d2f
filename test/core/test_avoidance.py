"""Collision avoidance (issue 16): the built-in robots' models, clearance as a constraint of
the solver, world obstacles, and paths that keep clear, points and segments."""
import numpy as np
import pytest

from pso_ik_ros.bench.avoidance import line
from pso_ik_ros.core import IkSolver, load_robot
from pso_ik_ros.core.collision import (WORLD, Capsule, Element, box_capsules,
                                       collision_from_params, transformed)
from pso_ik_ros.core.loading import flat_parameters
from pso_ik_ros.core.planner import PlannerParams, plan_path, segment_clearance
from pso_ik_ros.core.targets import random_configurations

MARGIN = 0.01


@pytest.fixture(scope="module")
def sda():
    robot = load_robot("sda20d")
    return robot, collision_from_params(robot, flat_parameters("sda20d"))


@pytest.fixture(scope="module")
def sia():
    robot = load_robot("sia20d")
    return robot, collision_from_params(robot, flat_parameters("sia20d"))


def _clear_targets(robot, model, count, seed):
    """Poses of random configurations at least MARGIN clear: reachable without collision."""
    q = random_configurations(robot, 6 * count, np.random.default_rng(seed))
    q = q[model.clearance(q)[0] >= MARGIN][:count]
    assert len(q) == count
    return q, robot.fk(q)


def test_builtin_models_are_clear_at_home_and_hold_the_sda20d_torso_and_left_arm(sia, sda):
    for robot, model in (sia, sda):
        assert model is not None and model.pairs
        assert model.clearance(robot.home[None])[0][0] > MARGIN
    robot, model = sda
    bodies = {e.name: e.body for e in model.elements}
    assert bodies["base_link"] == 0
    assert bodies["torso"] == 1                  # turns with the turntable joint
    assert all(bodies[n] == 1 for n in bodies if n.startswith("arm_left_"))
    assert bodies["arm_right_link_t"] == robot.dof
    # the left arm turns with the torso: its capsules keep their distance to the torso
    q = robot.home.copy()
    q[0] = 1.0
    moved = dict(model.world_capsules(q))
    home = dict(model.world_capsules(robot.home))
    turn = np.array([[np.cos(1.0), -np.sin(1.0), 0], [np.sin(1.0), np.cos(1.0), 0], [0, 0, 1]])
    np.testing.assert_allclose(moved["arm_left_link_e"].a, turn @ home["arm_left_link_e"].a,
                               atol=1e-12)


def test_world_obstacles_are_checked_against_every_moving_body_but_not_the_base(sia):
    robot, model = sia
    ball = Element("ball", WORLD, (Capsule.sphere([0.0, 0.0, 0.5], 0.05),))
    world = model.with_obstacles([ball])
    pairs = {frozenset(p) for p in world.pairs}
    assert frozenset(("ball", "link_s")) in pairs          # body 1: next to the base
    assert frozenset(("ball", "base_link")) not in pairs   # two fixed bodies
    assert len(world.pairs) == len(model.pairs) + robot.dof
    # the ball sits inside link_s (the column above the base) at any configuration
    assert world.clearance(random_configurations(robot, 20, np.random.default_rng(0)))[0].max() < 0


def test_with_avoidance_no_answer_collides_over_500_sda20d_targets(sda):
    """The issue's core figure as a test: 500 targets from clear configurations; some answers
    collide with avoidance off, none with it on, and the solve rate keeps >= 90 %."""
    robot, model = sda
    _, targets = _clear_targets(robot, model, 500, seed=5)
    solver = IkSolver(robot, rng=1, timeout=0.05, collision=model, collision_margin=MARGIN)
    rates, colliding = {}, {}
    for avoid in (False, True):
        results = [solver.solve(t, avoid_collisions=avoid) for t in targets]
        pose_ok = np.array([r.position_error <= solver.position_tolerance
                            and r.orientation_error <= solver.orientation_tolerance
                            for r in results])
        success = np.array([r.success for r in results])
        clear = model.clearance(np.array([r.q for r in results]))[0]
        rates[avoid] = success.mean()
        colliding[avoid] = int(np.sum(success & (clear < 0.0)))
        if avoid:
            assert np.all(clear[success] >= MARGIN)
            np.testing.assert_allclose([r.clearance for r in results], clear)
        else:
            assert np.array_equal(success, pose_ok)      # off: the pose test alone
    assert colliding[False] > 0           # the problem exists
    assert colliding[True] == 0
    assert rates[True] >= 0.9 * rates[False]


def test_a_sphere_on_a_known_solutions_forearm_is_avoided_or_named(sia):
    robot, model = sia
    q0 = robot.home.copy()
    q0[2] = 0.6
    target = robot.fk(q0)
    elbow = dict(model.world_capsules(q0))["link_u"]        # the forearm
    centre = 0.5 * (elbow.a + elbow.b)
    ball = Element("ball", WORLD, (Capsule.sphere(centre, 0.05),))
    world = model.with_obstacles([ball])
    assert world.clearance(q0[None])[0][0] < 0                # q0 goes through it
    solver = IkSolver(robot, rng=2, timeout=0.2, collision=world, collision_margin=MARGIN)
    result = solver.solve(target, seed=q0)
    if result.success:
        assert result.clearance >= MARGIN
        assert world.clearance(result.q[None])[0][0] >= MARGIN
        assert result.position_error <= solver.position_tolerance
    else:
        assert "ball" in result.reason
    # without avoidance the seed itself is the answer, through the ball
    free = solver.solve(target, seed=q0, avoid_collisions=False)
    assert free.success and world.clearance(free.q[None])[0][0] < 0


def test_a_target_inside_an_obstacle_fails_naming_the_pair(sia):
    robot, model = sia
    target = robot.fk(robot.home)
    block = Element("block", WORLD, (Capsule.sphere(target[:3, 3], 0.15),))
    solver = IkSolver(robot, rng=3, timeout=0.05, collision=model.with_obstacles([block]))
    result = solver.solve(target)
    assert not result.success
    assert result.position_error <= solver.position_tolerance    # the pose was reached
    assert "block" in result.reason and "inside" in result.reason
    assert result.clearance < 0


def test_every_solution_of_a_search_mode_is_clear(sda):
    robot, model = sda
    q, targets = _clear_targets(robot, model, 20, seed=7)
    solver = IkSolver(robot, rng=4, collision=model, collision_margin=MARGIN)
    for target in targets:
        for r in solver.solve_many(target, 4, seed=robot.mid, timeout=0.02, mode="distance"):
            if r.success:
                assert r.clearance >= MARGIN
                assert model.clearance(r.q[None])[0][0] >= MARGIN


def test_margin_must_be_a_finite_non_negative_length(sia):
    robot, model = sia
    for bad in (-0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="collision_margin"):
            IkSolver(robot, collision=model, collision_margin=bad)
    with pytest.raises(ValueError, match="collision_step"):
        PlannerParams(collision_step=0.05)


def test_segment_clearance_takes_the_smallest_sample_of_each_edge(sia):
    robot, model = sia
    q = random_configurations(robot, 4, np.random.default_rng(8))
    lowest, where = segment_clearance(model, q, 0.02)
    for e in range(3):
        samples = int(np.ceil(np.max(np.abs(q[e + 1] - q[e])) / 0.02)) - 1
        t = np.arange(1, samples + 1)[:, None] / (samples + 1)
        brute = model.clearance(q[e] + t * (q[e + 1] - q[e]))[0]
        assert lowest[e] == pytest.approx(brute.min())
        assert model.clearance(where[e][None])[0][0] == pytest.approx(lowest[e])


def test_a_path_whose_free_plan_crosses_a_box_goes_around_it_or_fails_naming_it(sia):
    robot, model = sia
    start = robot.home.copy()
    end = start.copy()
    end[0] = 0.8
    targets = line(robot, start, end, 30)
    solver = IkSolver(robot, rng=5, timeout=0.05)
    free = plan_path(solver, targets, seed=start)
    assert free.complete
    # a box across the upper arm's sweep in the free plan
    middle = free.q[len(free.q) // 2]
    elbow = dict(model.world_capsules(middle))["link_e"]
    pose = np.eye(4)
    pose[:3, 3] = 0.5 * (elbow.a + elbow.b)
    box = Element("box", WORLD, tuple(transformed(box_capsules([0.12, 0.12, 0.12]), pose)))
    world = model.with_obstacles([box])
    assert world.clearance(free.q)[0].min() < 0                # the free plan goes through it
    solver = IkSolver(robot, rng=5, timeout=0.05, collision=world, collision_margin=MARGIN)
    plan = plan_path(solver, targets, seed=start)
    if len(plan.q):
        assert world.clearance(plan.q)[0].min() >= MARGIN      # every point
        edges, _ = segment_clearance(world, plan.q, 0.02)
        assert edges.min(initial=np.inf) >= 0.0                 # and every segment
    if not plan.complete:
        assert "box" in plan.reason or "clear" in plan.reason
    # and with no model the planner goes through it as before
    solver.collision = None
    again = plan_path(solver, targets, seed=start)
    assert again.complete and world.clearance(again.q)[0].min() < 0


def test_the_collision_matrix_command_lists_pairs_and_suggests_disabled_ones(capsys):
    from pso_ik_ros.core.collision import main
    assert main(["sda20d", "--samples", "200"]) == 0
    out = capsys.readouterr().out
    assert "57 pairs checked" in out
    lines = dict(line.split(": ", 1) for line in out.splitlines() if not line.startswith("#"))
    assert set(lines) == {"at home", "always", "never", "disabled_pairs"}
    assert lines["at home"] == "none"          # the built-in model is clear at home
    assert "arm_left_link_t-arm_right_link_t" in lines["never"]
    assert main(["config/panda.yaml"]) == 1    # a URDF with visuals only: no geometry
