"""The approach from the current state to a path's first point (core/approach.py), judged with the
test's own samples of the controller's spline and the collision model's clearance, never with
what the approach reports about itself."""
import numpy as np
import pytest

from pso_ik_ros.core.approach import ApproachRefused, plan_approach
from pso_ik_ros.core.collision import WORLD, Capsule, Element
from pso_ik_ros.core.collision_sources import load_collision_model
from pso_ik_ros.core.loading import load_robot
from pso_ik_ros.core.timing import sample_quintic

MARGIN = 0.01          # [m]
TOL = 1e-3             # [m] what the approach's samples (every 0.02 rad) may miss between them
STEP = 0.02            # [rad] the approach's check step
# an arm reaching out, swung about joint_s: the forearm sweeps an arc in front of the robot
REACH = np.array([0.0, 0.7, 0.0, 0.9, 0.0, 0.6, 0.0])


@pytest.fixture(scope="module")
def robot():
    return load_robot("sia20d")


@pytest.fixture(scope="module")
def model(robot):
    model, _ = load_collision_model(robot, "sia20d")
    return model


def swing(swing_to: float = 0.9):
    start, goal = REACH.copy(), REACH.copy()
    start[0], goal[0] = -swing_to, swing_to
    return start, goal


def capsule_centre(model, q, element: str) -> np.ndarray:
    """The centre (3,) [m] in the base frame of an element's first capsule at q."""
    e = next(e for e in model.elements if e.name == element)
    pose = model.body_poses(q)[e.body]
    c = e.capsules[0]
    return pose[:3, :3] @ (0.5 * (c.a + c.b)) + pose[:3, 3]


def with_ball(model, centre, radius: float):
    return model.with_obstacles([Element("ball", WORLD, (Capsule.sphere(centre, radius),))])


def line_clearance(model, points: np.ndarray, step: float = STEP / 8) -> np.ndarray:
    """The clearance along the straight segments between points (K, n), sampled every ``step``
    rad (max over joints)."""
    dense = [points[:1]]
    for a, b in zip(points[:-1], points[1:]):
        count = max(2, int(np.ceil(np.max(np.abs(b - a)) / step)) + 1)
        dense.append(a + np.linspace(0, 1, count)[1:, None] * (b - a))
    return model.clearance(np.concatenate(dense))[0]


def spline(approach, step: float = STEP / 8):
    """The controller's quintic through the approach, sampled at least every ``step`` rad:
    (positions, velocities, accelerations), each (S, n)."""
    move = np.max(np.abs(np.diff(approach.q, axis=0)))
    samples = 4 * (2 + int(np.ceil(move / step)))
    _, q, v, a = sample_quintic(approach.q, approach.times, approach.velocities,
                                approach.accelerations, samples)
    assert np.max(np.abs(np.diff(q, axis=0))) <= step
    return q, v, a


def check_trajectory(robot, approach, start, goal):
    """What every approach must be: from start to goal exactly, times from 0 increasing, the
    spline within the joint, velocity and acceleration limits."""
    assert np.array_equal(approach.q[0], start) and np.array_equal(approach.q[-1], goal)
    assert approach.times[0] == 0.0 and np.all(np.diff(approach.times) > 0)
    q, v, a = spline(approach)
    assert np.all(robot.within_limits(q))
    assert np.max(np.abs(v) / robot.max_velocity) <= 1 + 1e-3
    assert np.max(np.abs(a) / robot.max_acceleration) <= 1 + 1e-3
    return q


def test_straight_approach_without_obstacle(robot, model):
    start, goal = swing()
    approach = plan_approach(robot, start, goal, model=model, margin=MARGIN, rng=0)
    q = check_trajectory(robot, approach, start, goal)
    assert model.clearance(q)[0].min() >= MARGIN - TOL
    assert not approach.detour and len(approach.q) == 2
    assert np.isclose(approach.max_joint_move, 1.8)
    # the spline of a rest-to-rest segment is the straight line in joint space
    along = (q - start) @ (goal - start) / np.sum((goal - start) ** 2)
    assert np.allclose(q, start + along[:, None] * (goal - start), atol=1e-9)


def test_scaled_limits_are_kept(robot):
    start, goal = swing()
    approach = plan_approach(robot, start, goal, velocity_scaling=0.5,
                             acceleration_scaling=0.25)
    _, v, a = spline(approach)
    assert np.max(np.abs(v) / robot.max_velocity) <= 0.5 * (1 + 1e-3)
    assert np.max(np.abs(a) / robot.max_acceleration) <= 0.25 * (1 + 1e-3)


# (the link whose capsule centre half way holds the ball, its radius [m], the margin [m], a via
# half way known to lead around it: joint_l leaning back by this much [rad])
BALLS = {"forearm": ("link_u", 0.05, MARGIN, -1.0), "wrist": ("link_r", 0.1, 0.05, -0.8)}


@pytest.fixture(scope="module", params=sorted(BALLS))
def ball_case(request, robot, model):
    """A ball on the straight line: at a link's capsule centre half way."""
    link, radius, margin, lean = BALLS[request.param]
    start, goal = swing()
    mid = 0.5 * (start + goal)
    world = with_ball(model, capsule_centre(model, mid, link), radius)
    # the case needs a detour: start and goal are clear, the straight line is not ...
    assert world.clearance(np.stack([start, goal]))[0].min() >= margin
    assert line_clearance(world, np.stack([start, goal])).min() < 0
    # ... and one exists: half way, the arm leaning back (joint_l) passes behind the ball
    via = mid.copy()
    via[1] += lean
    assert line_clearance(world, np.stack([start, via, goal])).min() >= margin
    return world, margin, link, start, goal


@pytest.mark.parametrize("seed", range(12))
def test_blocked_line_goes_around(robot, ball_case, seed):
    world, margin, _, start, goal = ball_case
    approach = plan_approach(robot, start, goal, model=world, margin=margin, rng=seed,
                             timeout=10.0)
    assert approach.detour
    q = check_trajectory(robot, approach, start, goal)
    assert world.clearance(q)[0].min() >= margin - TOL


def test_detour_repeats_with_a_seed(robot, ball_case):
    world, margin, _, start, goal = ball_case
    first, second = (plan_approach(robot, start, goal, model=world, margin=margin,
                                   rng=np.random.default_rng(3), timeout=10.0)
                     for _ in range(2))
    assert np.array_equal(first.q, second.q) and np.array_equal(first.times, second.times)


def test_no_way_around_in_time_names_the_ball(robot, ball_case):
    world, margin, link, start, goal = ball_case
    with pytest.raises(ApproachRefused, match=rf"approach blocked: {link} is .* inside ball "
                                              rf"\(margin {1e3 * margin:g} mm\) at 0\.\d\d of "
                                              r"the straight line; no way around found in 0 s"):
        plan_approach(robot, start, goal, model=world, margin=margin, rng=0, timeout=0.0)


def test_goal_inside_an_obstacle_is_refused(robot, model):
    start, goal = swing()
    world = with_ball(model, capsule_centre(model, goal, "link_b"), 0.03)
    assert world.clearance(goal)[0][0] < 0                 # the case: the goal collides
    with pytest.raises(ApproachRefused, match="goal.*link_b is .* inside ball"):
        plan_approach(robot, start, goal, model=world, margin=MARGIN, rng=0)


def test_start_in_collision_is_refused(robot, model):
    start, goal = swing()
    world = with_ball(model, capsule_centre(model, start, "link_r"), 0.03)
    assert world.clearance(start)[0][0] < 0
    with pytest.raises(ApproachRefused, match="start in collision.*link_r is .* inside ball"):
        plan_approach(robot, start, goal, model=world, margin=MARGIN, rng=0)


def test_start_below_the_margin_gets_no_closer(robot, model):
    """A start 4 mm from a ball (margin 10 mm) is accepted; the approach never comes closer
    than the start is."""
    start, goal = swing(0.4)
    e = next(e for e in model.elements if e.name == "link_b")
    pose = model.body_poses(start)[e.body]
    c = e.capsules[0]
    axis = pose[:3, :3] @ (c.b - c.a)
    side = np.cross([1.0, 0.0, 0.0], axis)
    side /= np.linalg.norm(side)
    radius = 0.04
    centre = capsule_centre(model, start, "link_b") + (c.radius + radius + 0.004) * side
    world = with_ball(model, centre, radius)
    at_start = world.clearance(start)[0][0]
    assert 0 < at_start < MARGIN
    for seed in range(3):
        approach = plan_approach(robot, start, goal, model=world, margin=MARGIN, rng=seed,
                                 timeout=10.0)
        q = check_trajectory(robot, approach, start, goal)
        assert world.clearance(q)[0].min() >= at_start - TOL


def test_start_at_the_goal_is_a_single_point(robot, model):
    start, _ = swing()
    approach = plan_approach(robot, start, start.copy(), model=model, margin=MARGIN)
    assert approach.q.shape == (1, robot.dof) and np.array_equal(approach.q[0], start)
    assert approach.duration == 0.0 and approach.max_joint_move == 0.0


def test_outside_the_limits_names_the_joint(robot):
    start, goal = swing()
    goal[3] = robot.upper[3] + 0.1
    with pytest.raises(ValueError, match="goal: joint_u"):
        plan_approach(robot, start, goal)
    assert not issubclass(ValueError, ApproachRefused) and issubclass(ApproachRefused,
                                                                      ValueError)
