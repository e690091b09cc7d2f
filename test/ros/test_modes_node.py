"""Redundancy modes over real DDS: each mode and max_solutions through ~/solve_ik, every answer
checked by our FK and its goal cost by the core's cost factory; modes refused by name."""
import numpy as np
import pytest

from pso_ik_ros.conversions import matrix_to_pose
from pso_ik_ros.core.costs import GOALS, make_goal_cost, pose_errors
from pso_ik_ros.core.modes import MODES, Goals
from pso_ik_ros.core.targets import random_configurations

from checks import SIA, assert_still_serving, check_solution


@pytest.fixture(scope="module")
def modes_node(start_node):
    """A node with a 20 ms search budget (the issue's solve_many budget)."""
    return start_node("pso_ik_modes", "-p", "rng_seed:=11", "-p", "search_timeout:=0.02")


def _case(index):
    q = random_configurations(SIA, 1, np.random.default_rng(100 + index))[0]
    seed = np.clip(q + 0.5 * np.where(np.arange(SIA.dof) % 2, 1.0, -1.0), SIA.lower, SIA.upper)
    return SIA.fk(q), seed


def _cost(mode, seed):
    return None if mode == "speed" else make_goal_cost(SIA, mode, seed)


@pytest.mark.parametrize("mode", ["speed", "distance", "manipulability", "limits"])
def test_each_mode_answers_within_tolerance_with_its_goal_cost(modes_node, mode):
    _, client = modes_node
    for index in range(3):
        target, seed = _case(index)
        response = client.solve(matrix_to_pose(target), seed=seed.tolist(), mode=mode)
        assert response.success, response.message
        q, position, angle = check_solution(SIA, response, target)
        assert position <= 1e-6 and angle <= 1e-5
        assert len(response.solutions) == 1
        np.testing.assert_array_equal(response.solutions[0].position, q)
        cost = _cost(mode, seed)
        if cost is None:
            assert response.goal_cost == 0.0
        else:
            assert f"{mode} mode" in response.message
            assert response.goal_cost == pytest.approx(cost(q), abs=1e-9)


def test_the_modes_beat_speed_on_their_own_goals(modes_node):
    """Over a few targets each search mode's median goal cost is better than speed's answer's
    (same targets and seeds): what the search is for."""
    _, client = modes_node
    better = {mode: [] for mode in ("distance", "manipulability", "limits")}
    for index in range(6):
        target, seed = _case(index)
        fast = check_solution(SIA, client.solve(matrix_to_pose(target), seed=seed.tolist(),
                                                mode="speed"), target)[0]
        for mode in better:
            response = client.solve(matrix_to_pose(target), seed=seed.tolist(), mode=mode)
            assert response.success, response.message
            q = check_solution(SIA, response, target)[0]
            better[mode].append(_cost(mode, seed)(fast) - _cost(mode, seed)(q))
    for mode, gains in better.items():
        assert min(gains) >= -1e-9, (mode, gains)        # never worse than the first solution
        assert np.median(gains) > 0, (mode, gains)


@pytest.mark.parametrize("mode", ["speed", "distance"])
def test_max_solutions_returns_distinct_solutions_best_first(modes_node, mode):
    _, client = modes_node
    target, seed = _case(7)
    response = client.solve(matrix_to_pose(target), seed=seed.tolist(), mode=mode,
                            max_solutions=4)
    assert response.success, response.message
    q = np.array([s.position for s in response.solutions])
    assert len(q) == 4, response.message
    assert all(list(s.name) == list(SIA.joint_names) for s in response.solutions)
    np.testing.assert_array_equal(q[0], response.solution.position)
    for i, row in enumerate(q):
        position, angle = pose_errors(target, SIA.fk(row))
        assert position <= 1e-6 and angle <= 1e-5
        assert SIA.within_limits(row)
        for other in q[i + 1:]:
            assert np.max(np.abs(row - other)) >= 0.5 - 1e-12
    if mode == "distance":
        distances = np.linalg.norm(q - seed, axis=1)
        assert np.all(np.diff(distances) >= -1e-12)     # best first
        assert response.goal_cost == pytest.approx(distances[0], abs=1e-9)


def test_modes_and_counts_are_refused_by_name_and_the_node_keeps_serving(modes_node):
    _, client = modes_node
    target, _ = _case(0)
    response = client.solve(matrix_to_pose(target), mode="fastest")
    assert not response.success and "unknown mode 'fastest'" in response.message
    assert "distance" in response.message
    response = client.solve(matrix_to_pose(target), max_solutions=1000)
    assert not response.success and "max_solutions = 1000" in response.message
    response = client.solve(matrix_to_pose(target), mode="custom")
    assert not response.success and "goal_weights" in response.message
    assert_still_serving(client)


def test_mode_parameter_and_weights_apply_and_bad_values_are_refused(modes_node):
    _, client = modes_node
    [result] = client.set_parameters(mode="fastest")
    assert not result.successful and "mode" in result.reason and "fastest" in result.reason
    [result] = client.set_parameters(goal_weights__limits=-1.0)
    assert not result.successful and "goal_weights.limits" in result.reason
    [result] = client.set_parameters(mode="custom")          # all weights 0: refused
    assert not result.successful and "goal_weights" in result.reason
    assert client.get_parameters("mode") == ["speed"]
    try:
        results = client.set_parameters(goal_weights__limits=1.0,
                                        goal_weights__distance=0.1, mode="custom")
        assert all(r.successful for r in results), results
        target, seed = _case(3)
        response = client.solve(matrix_to_pose(target), seed=seed.tolist())   # mode '' -> custom
        assert response.success and "custom(" in response.message, response.message
        q = check_solution(SIA, response, target)[0]
        expected = 0.1 * make_goal_cost(SIA, "distance", seed)(q) \
            + make_goal_cost(SIA, "limits")(q)
        assert response.goal_cost == pytest.approx(expected, abs=1e-9)
        assert client.set_parameters(mode="limits")[0].successful
        response = client.solve(matrix_to_pose(target), seed=seed.tolist())
        assert response.success and "limits mode" in response.message, response.message
    finally:
        assert client.set_parameters(mode="speed")[0].successful


def test_every_goal_has_a_weight_parameter_that_mode_custom_takes():
    # no node: the parameter specs follow the goals' table, one goal_weights.<name> an entry
    from pso_ik_ros.params import BY_NAME, ParameterError, build_config
    names = [name for name in BY_NAME if name.startswith("goal_weights.")]
    assert names == [f"goal_weights.{goal.name}" for goal in GOALS]
    for goal in GOALS:
        spec = BY_NAME[f"goal_weights.{goal.name}"]
        assert spec.default == 0.0 and goal.meaning in spec.description
    assert not any("objective_weights" in name for name in BY_NAME)
    config = build_config({"mode": "custom", "goal_weights.limits": 0.5})
    assert config.goals() == Goals(limits=0.5) and config.goals("distance") == MODES["distance"]
    with pytest.raises(ParameterError, match=", ".join(names)):
        build_config({"mode": "custom"})
