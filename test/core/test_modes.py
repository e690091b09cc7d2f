"""Redundancy-resolution modes: every mode's answer is a solution and reports its own cost, the
search never returns worse than the first solution, custom weights, solve_many, the goals' table
(GOALS: the Goals fields, the weighted sum and its gradient), the kernels' goals against numpy,
the null-space step and the settings' checks."""
import dataclasses
import math

import numpy as np
import pytest

from pso_ik_ros.core import IkSolver, kernels, load_robot, pose_errors
from pso_ik_ros.core.costs import GOAL_NAMES, GOALS, goal_weights, make_goal_cost
from pso_ik_ros.core.local import LocalParams
from pso_ik_ros.core.modes import MODES, Goals, SearchParams, search
from pso_ik_ros.core.targets import random_configurations
from pso_ik_ros.core.tolerances import Tolerances

SEARCHING = ("distance", "manipulability", "limits")
SEED_OFFSET = 0.5                   # [rad] every joint of the seed this far from the solution


@pytest.fixture(scope="module", params=["sia20d", "sda20d"])
def robot(request):
    return load_robot(request.param)


@pytest.fixture(scope="module")
def sia():
    return load_robot("sia20d")


def cases(robot, count=3, rng=11):
    """(q_true (count, n), targets (count, 4, 4), seeds (count, n)): reachable targets, each
    seed SEED_OFFSET [rad] from its solution on every joint (the sign random, towards the inside
    where the limit is nearer than that)."""
    rng = np.random.default_rng(rng)
    q = random_configurations(robot, count, rng)
    sign = np.where(rng.random(q.shape) < 0.5, -1.0, 1.0)
    seeds = q + sign * SEED_OFFSET
    seeds = np.where((seeds < robot.lower) | (seeds > robot.upper), q - sign * SEED_OFFSET,
                     seeds)
    assert np.all(robot.within_limits(seeds, tol=0.0))
    return q, robot.fk(q), seeds


# --------------------------------------------------------------- numpy references


def np_manipulability(robot, q, position_only=False):
    """sqrt(det(J J^T)) of the geometric Jacobian (its 3 position rows if position_only)."""
    _, jac = robot.fk_and_jacobian(np.asarray(q, dtype=float))
    jac = jac[..., :3, :] if position_only else jac
    det = np.linalg.det(jac @ np.swapaxes(jac, -1, -2))
    return np.sqrt(np.maximum(det, 0.0))


def np_margin(robot, q):
    """The smallest distance of a joint to its nearer limit, as a fraction of its range."""
    q = np.asarray(q, dtype=float)
    span = robot.upper - robot.lower
    return np.min(np.minimum(q - robot.lower, robot.upper - q) / span, axis=-1)


def np_cost(robot, mode, ref, q, position_only=False):
    """The mode's cost of q (n,), lower is better, by numpy alone."""
    if mode == "speed":
        return 0.0
    if mode == "distance":
        return float(np.linalg.norm(np.asarray(q) - ref))
    if mode == "manipulability":
        return -float(np_manipulability(robot, q, position_only))
    return -float(np_margin(robot, q))


def factory_cost(robot, mode, ref, position_only=False):
    """The mode's cost from the costs module's goal factory."""
    if mode == "speed":
        return lambda q: 0.0
    return make_goal_cost(robot, mode, ref, position_only)


def assert_solution(solver, target, result):
    """An independent check of a successful result: its pose within the solver's tolerances,
    its joints inside the limits, its reported errors those of its q."""
    robot = solver.robot
    assert result.success, result.reason
    q = result.q
    assert q.shape == (robot.dof,) and np.all(np.isfinite(q))
    assert np.all(q >= robot.lower) and np.all(q <= robot.upper), q
    pose = robot.fk(q)
    position, angle = pose_errors(target, pose)
    tolerances = solver.tolerances
    assert np.linalg.norm(pose[:3, 3] - target[:3, 3]) <= tolerances.position
    assert position <= tolerances.position
    if not tolerances.position_only:
        assert angle <= tolerances.orientation
    assert result.position_error == pytest.approx(position, rel=1e-9, abs=1e-15)
    assert result.orientation_error == pytest.approx(angle, rel=1e-9, abs=1e-15)


# --------------------------------------------------------------- every mode


@pytest.mark.parametrize("mode", list(MODES))
def test_every_mode_returns_a_solution_and_its_own_goal_cost(robot, mode):
    _, targets, seeds = cases(robot)
    solver = IkSolver(robot, rng=5)
    for target, seed in zip(targets, seeds):
        result = solver.solve(target, seed=seed, mode=mode)
        assert_solution(solver, target, result)
        assert result.mode == mode
        expected = factory_cost(robot, mode, seed)(result.q)
        assert result.goal_cost == pytest.approx(expected, rel=1e-12, abs=1e-15)
        assert result.goal_cost == pytest.approx(np_cost(robot, mode, seed, result.q),
                                                 rel=1e-9, abs=1e-12)
        if mode != "speed":
            assert result.reason.startswith(f"{mode} mode: best of "), result.reason


@pytest.mark.parametrize("mode", SEARCHING)
def test_the_search_never_returns_worse_than_the_first_solution(robot, mode):
    # The swarm's particle 0 starts at the first solution (already inside tolerance, so its
    # projection leaves it put) and a null-space step is kept only if it lowers the cost: the
    # best found can never cost more than the speed answer of an identically seeded solver.
    _, targets, seeds = cases(robot, rng=23)
    gains = []
    for k, (target, seed) in enumerate(zip(targets, seeds)):
        first = IkSolver(robot, rng=k).solve(target, seed=seed, timeout=None, mode="speed")
        assert first.success
        best = IkSolver(robot, rng=k).solve(target, seed=seed, timeout=None, mode=mode)
        assert_solution(IkSolver(robot), target, best)
        first_cost = factory_cost(robot, mode, seed)(first.q)
        assert best.goal_cost <= first_cost + 1e-12, (k, best.goal_cost, first_cost)
        gains.append(first_cost - best.goal_cost)
    # ... and the search does search: it improves on the first solution somewhere
    assert max(gains) > 1e-3, gains


@pytest.mark.parametrize("search", [SearchParams(max_generations=1),
                                    SearchParams(max_generations=3, particles=1),
                                    SearchParams(max_generations=3, swarm=False),
                                    SearchParams(max_generations=3, descent_steps=0),
                                    SearchParams(max_generations=3, near_ref=1.0),
                                    SearchParams(max_generations=3, near_ref=0.0)],
                         ids=["one-generation", "one-particle", "no-swarm", "no-descent",
                              "all-near-ref", "none-near-ref"])
def test_no_search_setting_returns_worse_than_the_first_solution(sia, search):
    _, targets, seeds = cases(sia, count=2, rng=31)
    for k, (target, seed) in enumerate(zip(targets, seeds)):
        first = IkSolver(sia, rng=k).solve(target, seed=seed, mode="speed")
        solver = IkSolver(sia, rng=k, search=search)
        for mode in SEARCHING:
            best = solver.solve(target, seed=seed, timeout=None, mode=mode)
            assert_solution(solver, target, best)
            assert best.goal_cost <= factory_cost(sia, mode, seed)(first.q) + 1e-12
            assert f"in {search.max_generations} generations" in best.reason, best.reason


def test_a_search_without_a_timeout_repeats(robot):
    _, targets, seeds = cases(robot, count=1, rng=41)
    for mode in SEARCHING:
        a = IkSolver(robot, rng=9).solve(targets[0], seed=seeds[0], timeout=None, mode=mode)
        b = IkSolver(robot, rng=9).solve(targets[0], seed=seeds[0], timeout=None, mode=mode)
        np.testing.assert_array_equal(a.q, b.q)
        assert a.goal_cost == b.goal_cost and a.reason == b.reason


def test_the_search_takes_its_settings_not_a_solver(sia):
    # the values alone: a robot, tolerances, local settings, generators and a source of starts
    q_true, targets, seeds = cases(sia, count=1, rng=45)
    loose = Tolerances(position=1e-3, orientation=1e-2)
    drawn = []

    def starts(target, count):
        drawn.append(count)
        return random_configurations(sia, count, np.random.default_rng(3))

    def run():
        return search(sia, targets[0], q_true[0], MODES["distance"], seeds[0], None,
                      SearchParams(max_generations=4), local=LocalParams(), tolerances=loose,
                      rng=np.random.default_rng(1), kernel_rng=np.array([2], np.uint64),
                      starts=starts)

    found = run()
    assert len(found.q) and found.generations == 4 and drawn == [SearchParams().particles - 4]
    position, angle = pose_errors(targets[0], sia.fk(found.q))
    assert np.all(position <= loose.position) and np.all(angle <= loose.orientation)
    assert np.any(position > 1e-6)                 # inside the loose test, not the default one
    again = run()                                  # the same generators: the same answers
    np.testing.assert_array_equal(found.q, again.q)
    np.testing.assert_array_equal(found.cost, again.cost)
    # a solver passes its own (IkSolver.search_solutions): its tolerances, not the defaults
    solver = IkSolver(sia, rng=0, position_tolerance=1e-3, orientation_tolerance=1e-2)
    candidates = solver.search_solutions(targets[0], q_true[0], MODES["distance"], seeds[0],
                                         None, params=SearchParams(max_generations=4))
    position, angle = pose_errors(targets[0], sia.fk(candidates.q))
    assert solver.tolerances.met(position, angle).all() and np.any(position > 1e-6)
    # and its answers are judged by them
    results = solver.solve_many(targets[0], 3, seed=seeds[0], mode="distance", generations=4,
                                distinct=0.0)
    assert all(r.success for r in results)
    assert max(r.position_error for r in results) > 1e-6


def test_without_a_seed_the_distance_is_measured_from_mid_range(sia):
    _, targets, _ = cases(sia, count=1, rng=43)
    result = IkSolver(sia, rng=0).solve(targets[0], mode="distance")
    assert_solution(IkSolver(sia), targets[0], result)
    assert result.goal_cost == pytest.approx(np.linalg.norm(result.q - sia.mid), rel=1e-12)


def test_position_only_manipulability_uses_the_position_rows(sia):
    _, targets, seeds = cases(sia, count=2, rng=47)
    solver = IkSolver(sia, rng=1, position_only=True,
                      search=SearchParams(max_generations=5))
    for target, seed in zip(targets, seeds):
        result = solver.solve(target, seed=seed, mode="manipulability")
        assert_solution(solver, target, result)
        assert result.goal_cost == pytest.approx(
            -np_manipulability(sia, result.q, position_only=True), rel=1e-9)
        assert result.goal_cost == pytest.approx(
            make_goal_cost(sia, "manipulability", position_only=True)(result.q), rel=1e-12)
        assert not math.isclose(result.goal_cost, -np_manipulability(sia, result.q), rel_tol=1e-3)


# --------------------------------------------------------------- Goals


def test_custom_goals_report_the_weighted_sum_of_the_goals(robot):
    goals = Goals(distance=1, limits=0.5)
    assert goals.name.startswith("custom(")
    assert goals.name == "custom(distance=1, limits=0.5)"
    assert goals.searches
    _, targets, seeds = cases(robot, count=2, rng=53)
    solver = IkSolver(robot, rng=2, search=SearchParams(max_generations=10))
    for target, seed in zip(targets, seeds):
        result = solver.solve(target, seed=seed, mode=goals)
        assert_solution(solver, target, result)
        assert result.mode == goals.name
        expected = make_goal_cost(robot, "distance", seed)(result.q) \
            + 0.5 * make_goal_cost(robot, "limits")(result.q)
        assert result.goal_cost == pytest.approx(expected, rel=1e-12, abs=1e-15)
        assert result.goal_cost == pytest.approx(
            np.linalg.norm(result.q - seed) - 0.5 * np_margin(robot, result.q), rel=1e-9)
        assert result.goal_cost == pytest.approx(goals.cost_fn(robot, seed)(result.q),
                                                 rel=1e-12, abs=1e-15)


def test_goals_weights_and_names():
    weights = Goals(distance=1.0, manipulability=2.0, limits=3.0).weights
    assert weights.shape == (len(GOALS),)
    for value, goal in zip((1.0, 2.0, 3.0), ("distance", "manipulability", "limits")):
        assert weights[GOAL_NAMES.index(goal)] == value
    for name, goals in MODES.items():
        assert goals.name == name
        assert Goals.of(name) is goals
        assert goals.searches == (name != "speed")
    assert Goals(distance=1).name == "distance"         # an int weight is the mode
    custom = Goals(manipulability=0.25)
    assert Goals.of(custom) is custom and custom.name == "custom(manipulability=0.25)"


@pytest.mark.parametrize("goal", ["distance", "manipulability", "limits"])
@pytest.mark.parametrize("bad", [-1.0, -1e-12, math.nan, math.inf, "1"])
def test_goals_refuse_a_bad_weight_naming_the_goal(goal, bad):
    with pytest.raises(ValueError, match=f"Goals: {goal} weight"):
        Goals(**{goal: bad})


def test_the_goals_table_gives_the_goals_fields_weights_and_factory():
    # one entry a goal: Goals has one weight field per entry, in the table's order, each 0
    # by default, and its docstring gives each goal's meaning
    # the three modes' goals first, in the order the search has always summed them
    assert GOAL_NAMES[:3] == ("distance", "limits", "manipulability")
    assert [(f.name, f.default) for f in dataclasses.fields(Goals)] == \
        [(goal.name, 0.0) for goal in GOALS]
    for goal in GOALS:
        assert f"- {goal.name}: weight of {goal.meaning}" in Goals.__doc__
    with pytest.raises(TypeError):
        Goals(bogus=1.0)
    # the kernels' weight vector lists the goals in the table's order; unknown names refused
    weights = goal_weights({"manipulability": 3, "distance": 1})
    assert weights.shape == (len(GOALS),) and weights[:3].tolist() == [1.0, 0.0, 3.0]
    assert not weights[3:].any()
    with pytest.raises(ValueError, match="unknown goal 'bogus'; goals: distance, "):
        goal_weights({"bogus": 1.0})
    with pytest.raises(ValueError, match="unknown goal 'bogus'"):
        make_goal_cost(load_robot("sia20d"), "bogus")


def test_an_unknown_mode_is_refused_naming_it_and_the_modes(sia):
    with pytest.raises(ValueError, match="'bogus'") as error:
        Goals.of("bogus")
    for name in MODES:
        assert name in str(error.value)
    solver = IkSolver(sia, rng=0)
    target = sia.fk(sia.mid + 0.1)
    with pytest.raises(ValueError, match="bogus"):
        solver.solve(target, mode="bogus")
    with pytest.raises(ValueError, match="bogus"):
        solver.solve_many(target, 2, mode="bogus")


# --------------------------------------------------------------- solve_many


@pytest.mark.parametrize("mode", ["distance", "limits"])
def test_solve_many_returns_distinct_solutions_best_first(sia, mode):
    _, targets, seeds = cases(sia, count=1, rng=59)
    target, seed = targets[0], seeds[0]
    solver = IkSolver(sia, rng=3)
    results = solver.solve_many(target, 4, seed=seed, timeout=0.02, distinct=0.5, mode=mode)
    assert len(results) == 4
    cost = factory_cost(sia, mode, seed)
    for result in results:
        assert_solution(solver, target, result)
        assert result.mode == mode
        assert result.goal_cost == pytest.approx(cost(result.q), rel=1e-12, abs=1e-15)
    for i in range(4):
        for k in range(i):
            assert np.max(np.abs(results[i].q - results[k].q)) >= 0.5, (i, k)
    costs = [r.goal_cost for r in results]
    assert costs == sorted(costs), costs


def test_solve_many_in_speed_mode_starts_with_the_first_solution(sia):
    _, targets, seeds = cases(sia, count=1, rng=61)
    target, seed = targets[0], seeds[0]
    first = IkSolver(sia, rng=4).solve(target, seed=seed)
    solver = IkSolver(sia, rng=4)
    results = solver.solve_many(target, 3, seed=seed, distinct=0.3)
    assert len(results) == 3
    np.testing.assert_array_equal(results[0].q, first.q)
    for i, result in enumerate(results):
        assert_solution(solver, target, result)
        assert result.mode == "speed" and result.goal_cost == 0.0
        for k in range(i):
            assert np.max(np.abs(result.q - results[k].q)) >= 0.3


@pytest.mark.parametrize("count", [0, -1, 1.0, 2.5, "2", None])
def test_solve_many_refuses_a_bad_count(sia, count):
    with pytest.raises(ValueError, match="count"):
        IkSolver(sia, rng=0).solve_many(sia.fk(sia.mid), count)


@pytest.mark.parametrize("distinct", [-0.1, math.nan, math.inf])
def test_solve_many_refuses_a_bad_spacing(sia, distinct):
    with pytest.raises(ValueError, match="distinct"):
        IkSolver(sia, rng=0).solve_many(sia.fk(sia.mid), 2, distinct=distinct)


def test_an_unreachable_target_fails_in_distance_mode_without_an_exception(sia):
    target = np.eye(4)
    target[:3, 3] = [5.0, 0.0, 0.0]
    assert np.linalg.norm(target[:3, 3]) > sia.max_reach
    solver = IkSolver(sia, rng=0, timeout=0.05)
    seed = sia.mid + 0.1
    result = solver.solve(target, seed=seed, mode="distance")
    assert not result.success and result.mode == "distance"
    assert result.position_error > 1.0
    assert result.goal_cost == pytest.approx(np.linalg.norm(result.q - seed), abs=1e-12)
    many = solver.solve_many(target, 3, seed=seed, mode="manipulability")
    assert len(many) == 1 and not many[0].success and many[0].mode == "manipulability"


# --------------------------------------------------------------- kernels


def test_the_goals_match_numpy(robot):
    q = random_configurations(robot, 40, 67)
    q[0] = robot.lower                          # at a limit: margin 0
    q[1] = robot.mid                            # mid-range: margin 0.5
    ref = robot.mid + 0.2
    manipulability = np_manipulability(robot, q)
    # mid-range (every joint at 0) is singular on both arms: compared alone, absolutely
    regular = np.arange(len(q)) != 1
    assert np.all(manipulability[regular] > 0)
    np.testing.assert_allclose(make_goal_cost(robot, "manipulability")(q[regular]),
                               -manipulability[regular], rtol=1e-9)
    np.testing.assert_allclose(
        make_goal_cost(robot, "manipulability", position_only=True)(q[regular]),
        -np_manipulability(robot, q[regular], position_only=True), rtol=1e-9)
    assert make_goal_cost(robot, "manipulability")(q[1]) == pytest.approx(0.0, abs=1e-7)
    margin = np_margin(robot, q)
    assert margin[0] == 0.0 and margin[1] == pytest.approx(0.5)
    limits = make_goal_cost(robot, "limits")
    assert limits(robot.mid) == pytest.approx(-0.5, abs=1e-15)
    assert limits(robot.upper) == 0.0
    np.testing.assert_allclose(limits(q), -margin, rtol=1e-12, atol=1e-15)
    distance = np.linalg.norm(q - ref, axis=1)
    np.testing.assert_allclose(make_goal_cost(robot, "distance", ref)(q), distance, rtol=1e-12)
    np.testing.assert_allclose(make_goal_cost(robot, "distance")(q),         # no ref: mid-range
                               np.linalg.norm(q - robot.mid, axis=1), rtol=1e-12)
    # the weighted sum, straight from the kernel, the weights in the table's order
    weights = goal_weights({"distance": 0.7, "manipulability": 2.0, "limits": 3.0})
    out = np.empty(len(q))
    links, prismatic = robot.kernel_args
    kernels.goal_costs(links, prismatic, robot.limits, q, ref, weights, False, out)
    np.testing.assert_allclose(out, 0.7 * distance - 2.0 * manipulability - 3.0 * margin,
                               rtol=1e-9, atol=1e-12)
    # one row in, a float out; a batch in, an array out
    cost = make_goal_cost(robot, {"distance": 0.7, "manipulability": 2.0, "limits": 3.0}, ref)
    assert isinstance(cost(q[3]), float) and cost(q[3]) == pytest.approx(out[3], rel=1e-12)
    assert cost(q[:5]).shape == (5,)


def test_the_weighted_sum_and_its_gradient_run_over_every_entry_of_the_table(robot):
    # goal i's weight multiplies goal i's own compiled cost and gradient, each goal once:
    # compared exactly with each entry called alone, in the table's order
    n = robot.dof
    links, prismatic = robot.kernel_args
    ref = robot.mid + 0.1
    scratch = kernels.goals.gradient_scratch(n)
    a = np.empty((6, 6))
    rng = np.random.default_rng(79)
    for q in random_configurations(robot, 5, rng):
        _, jac = robot.fk_and_jacobian(q)
        jac = np.ascontiguousarray(jac)
        for m in (6, 3):
            for weights in (rng.uniform(0.5, 2.0, len(GOALS)), np.eye(len(GOALS))[-1]):
                expected, g_expected = 0.0, np.zeros(n)
                for w, goal in zip(weights, GOALS):
                    if w != 0.0:
                        expected += w * goal.cost(q, jac, robot.limits, ref, m, a)
                        goal.gradient(links, prismatic, robot.limits, q, ref, w, m, g_expected,
                                      scratch)
                assert kernels.goals._goal_cost(q, jac, robot.limits, ref, weights, m,
                                                a) == expected
                out = np.empty(1)              # its own Jacobian, by the chain kernels
                kernels.goal_costs(links, prismatic, robot.limits, q[None], ref, weights,
                                   m == 3, out)
                assert out[0] == pytest.approx(expected, rel=1e-12, abs=1e-15)
                g = np.full(n, np.nan)
                kernels.goals._goal_gradient(links, prismatic, robot.limits, q, ref, weights, m,
                                             g, scratch)
                np.testing.assert_array_equal(g, g_expected)
    # a goal of weight 0 costs nothing: no Jacobian needed, none read
    out = np.empty(1)
    kernels.goal_costs(links, prismatic, robot.limits, robot.mid[None], ref,
                       np.zeros(len(GOALS)), False, out)
    assert out[0] == 0.0


def test_the_manipulability_of_a_singular_jacobian_is_zero(robot):
    # every joint at 0: the arm stands straight up, J has rank 3
    _, jac = robot.fk_and_jacobian(robot.mid)
    assert np.linalg.matrix_rank(jac, tol=1e-9) < 6
    for position_only in (False, True):
        assert make_goal_cost(robot, "manipulability", position_only=position_only)(
            robot.mid) == pytest.approx(0.0, abs=1e-7)
    # and regular a little away from it
    assert make_goal_cost(robot, "manipulability")(robot.mid + 0.3) < -1e-3


def test_the_null_space_step_is_numpy_s_damped_projection(robot):
    rng = np.random.default_rng(71)
    n = robot.dof
    for q in random_configurations(robot, 5, rng):
        _, jac = robot.fk_and_jacobian(q)
        g = rng.normal(size=n)
        for m in (6, 3):
            out, a, y = np.empty(n), np.empty((6, 6)), np.empty(6)
            kernels.linalg.null_space(np.ascontiguousarray(jac), m, n, g, a, y, out)
            j = jac[:m]
            expected = g - j.T @ np.linalg.solve(j @ j.T + 1e-6 * np.eye(m), j @ g)
            np.testing.assert_allclose(out, expected, rtol=1e-7, atol=1e-10)
            # the tool keeps still to first order: J out is the damping's residue only
            assert np.linalg.norm(j @ out) <= 1e-3 * np.linalg.norm(j @ g)
            assert np.linalg.norm(out) > 1e-3            # a redundant arm has room to move


def np_softmin_gradient(robot, q):
    """The gradient of -(the soft minimum of the joints' limit margins), temperature
    kernels.LIMIT_SOFTNESS: what the search descends instead of the kinked -margin."""
    span = robot.upper - robot.lower
    below, above = (q - robot.lower) / span, (robot.upper - q) / span
    near = np.minimum(below, above)
    weight = np.exp(-(near - near.min()) / kernels.LIMIT_SOFTNESS)
    return -weight * np.where(below < above, 1.0, -1.0) / span / weight.sum()


def test_the_search_gradient_matches_finite_differences(robot):
    rng = np.random.default_rng(73)
    n = robot.dof
    links, prismatic = robot.kernel_args
    ref = robot.mid + 0.1
    scratch = kernels.goals.gradient_scratch(n)
    span = robot.upper - robot.lower
    q_all = robot.lower + (0.15 + 0.7 * rng.random((4, n))) * span
    for term in GOAL_NAMES:
        weights = goal_weights({term: 1.0})
        cost = make_goal_cost(robot, term, ref)
        for i, q in enumerate(q_all):
            if term == "limits":        # one joint clearly nearest a limit: softmin ~ min
                q = q.copy()
                q[2] = (robot.lower[2] + 0.05 * span[2]) if i % 2 else \
                    (robot.upper[2] - 0.05 * span[2])
            g = np.empty(n)
            kernels.goals._goal_gradient(links, prismatic, robot.limits, q, ref, weights, 6, g,
                                         scratch)
            h = 1e-6
            numeric = np.array([(cost(q + h * e) - cost(q - h * e)) / (2 * h)
                                for e in np.eye(n)])
            if term == "limits":
                np.testing.assert_allclose(g, np_softmin_gradient(robot, q), rtol=1e-9,
                                           atol=1e-15)
                # the soft minimum's weight on the other joints is at most exp(-5) each
                np.testing.assert_allclose(g, numeric, rtol=0.0,
                                           atol=0.01 * np.abs(numeric).max())
                assert np.argmax(np.abs(g)) == 2 and np.sign(g[2]) == np.sign(numeric[2])
                continue
            np.testing.assert_allclose(g, numeric, rtol=1e-4, atol=1e-5 * np.abs(numeric).max(),
                                       err_msg=term)
            assert np.abs(numeric).max() > 1e-3


# --------------------------------------------------------------- SearchParams


@pytest.mark.parametrize("bad", [dict(particles=0), dict(max_generations=0),
                                 dict(projection_iterations=0), dict(first_iterations=0),
                                 dict(descent_iterations=0), dict(descent_steps=-1),
                                 dict(near_ref=1.5), dict(near_ref=-0.1), dict(ref_spread=-1.0),
                                 dict(inertia=-0.1), dict(c1=-1.0), dict(c2=math.nan),
                                 dict(velocity_limit=0.0), dict(step_min=0.0),
                                 dict(step_min=0.5, step_max=0.4)])
def test_bad_search_parameters_are_refused(bad):
    with pytest.raises(ValueError, match="SearchParams"):
        SearchParams(**bad)
