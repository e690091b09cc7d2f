"""Collision avoidance (issue 16): the built-in robots' models, clearance as a constraint of
the solver, world obstacles, and paths that keep clear, points and segments."""
import numpy as np
import pytest

from pso_ik_ros.bench.avoidance import line
from pso_ik_ros.core import IkSolver, load_robot
from pso_ik_ros.core.collision import WORLD, Capsule, Element, box_capsules, transformed
from pso_ik_ros.core.collision_sources import collision_from_params
from pso_ik_ros.core.loading import flat_parameters
from pso_ik_ros.core.edges import segment_clearance
from pso_ik_ros.core.planner import PlannerParams, plan_path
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
        pose_ok = np.array([r.position_error <= solver.tolerances.position
                            and r.orientation_error <= solver.tolerances.orientation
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


def test_a_target_inside_an_obstacle_fails_naming_the_pair(sia):
    robot, model = sia
    target = robot.fk(robot.home)
    block = Element("block", WORLD, (Capsule.sphere(target[:3, 3], 0.15),))
    solver = IkSolver(robot, rng=3, timeout=0.05, collision=model.with_obstacles([block]))
    result = solver.solve(target)
    assert not result.success
    assert result.position_error <= solver.tolerances.position   # the pose was reached
    assert "block" in result.reason and "inside" in result.reason
    assert result.clearance < 0


def test_every_solution_of_a_search_mode_is_clear(sda):
    robot, model = sda
    q, targets = _clear_targets(robot, model, 20, seed=7)
    solver = IkSolver(robot, rng=4, collision=model, collision_margin=MARGIN)
    solved = 0
    for target in targets:
        results = solver.solve_many(target, 4, seed=robot.mid, timeout=0.02, mode="distance")
        good = [r for r in results if r.success]
        assert good, "each target comes from a clear configuration: one clear answer exists"
        solved += len(good)
        for r in good:
            assert r.clearance >= MARGIN
            assert model.clearance(r.q[None])[0][0] >= MARGIN
    assert solved >= len(targets)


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


def swing_line(robot):
    """(home, 30 tool poses from home's to those of home swung to joint_s = 0.8 rad)."""
    start = robot.home.copy()
    end = start.copy()
    end[0] = 0.8
    return start, line(robot, start, end, 30)


def test_a_path_whose_free_plan_crosses_a_box_goes_around_it_or_fails_naming_it(sia):
    robot, model = sia
    start, targets = swing_line(robot)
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
    if not plan.complete:                    # a failure names the box, past pose 0
        assert "box" in plan.reason, plan.reason
        assert plan.first_failed_index > 0
    # and with no model the planner goes through it as before
    solver.collision = None
    again = plan_path(solver, targets, seed=start)
    assert again.complete and world.clearance(again.q)[0].min() < 0


def _pose_error(robot, q, target):
    """The test's own pose error of q against target: metres, radians (the rotation angle)."""
    reached = robot.fk(np.asarray(q, dtype=float))
    position = float(np.linalg.norm(reached[:3, 3] - target[:3, 3]))
    cos = (np.trace(target[:3, :3].T @ reached[:3, :3]) - 1.0) / 2.0
    return position, float(np.arccos(np.clip(cos, -1.0, 1.0)))


def _joint_samples(q, step=0.02):
    """The points of a joint path q (N, n) and samples every ``step`` rad (max over joints)
    between consecutive points: what a controller sweeps."""
    out = [q[0]]
    for a, b in zip(q[:-1], q[1:]):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
        out.extend(a + (np.arange(1, n + 1)[:, None] / n) * (b - a))
    return np.array(out)


def _ball(centre, radius, name="ball"):
    return Element(name, WORLD, (Capsule.sphere(centre, radius),))


def test_a_ball_on_solution_a_forearm_is_avoided_when_a_clear_solution_b_exists(sia):
    """Solution A of a target has a ball on its forearm; another solution B of the same target,
    found here with the core and checked with the world's own clearance, keeps the margin: the
    avoiding solver must succeed, and its answer is judged by the test's own FK and clearance."""
    robot, model = sia
    q_a = robot.home.copy()
    q_a[2] = 0.6
    target = robot.fk(q_a)
    forearm = dict(model.world_capsules(q_a))["link_u"]
    world = model.with_obstacles([_ball(0.5 * (forearm.a + forearm.b), 0.05)])
    assert world.clearance(q_a[None])[0][0] < 0                  # A goes through the ball
    free = IkSolver(robot, rng=2, timeout=0.2)
    others = free.solve_many(target, 8, seed=q_a, timeout=0.5, avoid_collisions=False)
    clear_b = [r.q for r in others if r.success
               and world.clearance(r.q[None])[0][0] >= 2 * MARGIN]
    assert clear_b, "the scene needs a clear solution B"
    solver = IkSolver(robot, rng=2, timeout=0.2, collision=world, collision_margin=MARGIN)
    for seed in (q_a, None):
        result = solver.solve(target, seed=seed)
        assert result.success, result.reason
        position, angle = _pose_error(robot, result.q, target)
        assert position <= 1e-6 and angle <= 1e-5
        assert world.clearance(result.q[None])[0][0] >= MARGIN
    # without avoidance the seed itself is the answer, through the ball
    through = solver.solve(target, seed=q_a, avoid_collisions=False)
    assert through.success and world.clearance(through.q[None])[0][0] < 0


def test_a_path_goes_around_a_ball_when_a_clear_path_is_known(sia):
    """A 30-pose tool line; its free plan P1 sweeps a link through a ball put at P1's middle,
    while another complete plan P2 of the same poses (from another solution of pose 0, found
    here) keeps the margin at every point and every 0.02 rad sample: the avoiding planner must
    complete, and its plan is judged by the test's own FK and clearance samples."""
    robot, model = sia
    start, targets = swing_line(robot)
    free_solver = IkSolver(robot, rng=5, timeout=0.05)
    p1 = plan_path(free_solver, targets, seed=start)
    assert p1.complete
    world = None
    for other in free_solver.solve_many(targets[0], 8, seed=start, timeout=0.2,
                                        avoid_collisions=False):
        p2 = plan_path(free_solver, targets, seed=other.q) if other.success else None
        if p2 is None or not p2.complete:
            continue
        sweep = _joint_samples(p2.q)
        middle = dict(model.world_capsules(p1.q[len(p1.q) // 2]))
        for name in ("link_u", "link_e"):
            capsule = middle[name]
            for centre in (0.5 * (capsule.a + capsule.b), capsule.a, capsule.b):
                candidate = model.with_obstacles([_ball(centre, 0.05)])
                if (candidate.clearance(p1.q)[0].min() < 0
                        and candidate.clearance(sweep)[0].min() >= 2 * MARGIN):
                    world = candidate
                    break
            if world is not None:
                break
        if world is not None:
            break
    assert world is not None, "the scene needs a clear path P2 and a colliding P1"
    solver = IkSolver(robot, rng=5, timeout=0.05, collision=world, collision_margin=MARGIN)
    plan = plan_path(solver, targets, seed=start)
    assert plan.complete, plan.reason
    assert len(plan.q) == len(targets)
    for q, target in zip(plan.q, targets):
        position, angle = _pose_error(robot, q, target)
        assert position <= 1e-6 and angle <= 1e-5
    assert world.clearance(plan.q)[0].min() >= MARGIN            # every point
    assert world.clearance(_joint_samples(plan.q))[0].min() >= 0.0   # every 0.02 rad sample


def test_a_path_whose_last_tool_point_is_inside_a_ball_fails_at_that_pose_naming_it(sia):
    """No clear path exists when the last pose's tool point is inside the ball: the plan ends
    before it, naming the ball."""
    robot, model = sia
    start = robot.home.copy()
    end = start.copy()
    end[0] = 0.8
    targets = line(robot, start, end, 30)
    world = model.with_obstacles([_ball(targets[-1][:3, 3], 0.08)])
    assert world.clearance(start[None])[0][0] >= MARGIN
    solver = IkSolver(robot, rng=5, timeout=0.05, collision=world, collision_margin=MARGIN)
    plan = plan_path(solver, targets, seed=start)
    assert not plan.complete
    assert 0 < plan.first_failed_index <= len(targets) - 1
    assert "ball" in plan.reason
    if len(plan.q):
        assert world.clearance(plan.q)[0].min() >= MARGIN
        assert world.clearance(_joint_samples(plan.q))[0].min() >= 0.0


def test_the_collision_matrix_command_lists_pairs_and_suggests_disabled_ones(capsys):
    from pso_ik_ros.collision_cli import main
    assert main(["sda20d", "--samples", "200"]) == 0
    out = capsys.readouterr().out
    assert "57 pairs checked" in out
    lines = dict(line.split(": ", 1) for line in out.splitlines() if not line.startswith("#"))
    assert set(lines) == {"at home", "always", "never", "disabled_pairs"}
    assert lines["at home"] == "none"          # the built-in model is clear at home
    assert "arm_left_link_t-arm_right_link_t" in lines["never"]
    assert main(["config/panda.yaml"]) == 1    # a URDF with visuals only: no geometry
