"""SolveIK's tolerance (pso_ik_interfaces/PoseTolerance, issue 23): the message converted and
refused by the core's checks under the request's field names; over real DDS, every bad one
refused by name with the node still serving, and all zeros the same answer as no tolerance.
The ~/path topic's region, the path_tolerance.* parameters, here; PlanPath and the action with a
tolerance: test_planning_node.py."""
import math

import numpy as np
import pytest

from pso_ik_interfaces.msg import PoseTolerance as PoseToleranceMsg
from pso_ik_ros.conversions import (matrix_to_pose, path_message, pose_to_matrix,
                                    pose_tolerance_from_msg)
from pso_ik_ros.core import pose_errors
from pso_ik_ros.core.pose_tolerance import EXACT, PoseTolerance
from pso_ik_ros.serving import SolveRequest

from checks import (SIA, assert_still_serving, check_solution, check_trajectory_in_region,
                    joint_positions, tolerance_msg, zigzag_line, ZIGZAG_JOINT_STEP)

PI = math.pi


# (message fields, the words the refusal must start with after "refused: "); each is refused by
# the core's PoseTolerance, re-worded with the request's field name
BAD = [
    (dict(position=(-1.0, 0.0, 0.0)), "tolerance.position.x must be >= 0"),
    (dict(position=(0.0, math.nan, 0.0)), "tolerance.position.y must be >= 0"),
    (dict(rotation=(0.0, 0.0, -0.1)), "tolerance.rotation.z must be >= 0"),
    (dict(cone=-0.1), "tolerance.cone must be in [0, pi]"),
    (dict(cone=4.0), "tolerance.cone must be in [0, pi]"),
    (dict(cone=math.nan), "tolerance.cone must be in [0, pi]"),
    (dict(rotation=(0.1, 0.0, 0.0), cone=0.2), "tolerance: give rotation bounds or a cone"),
    (dict(position=(math.inf,) * 3, rotation=(PI,) * 3), "tolerance: nothing is fixed"),
]
BAD_IDS = ["position.x<0", "position.y nan", "rotation.z<0", "cone<0", "cone>pi", "cone nan",
           "cone+rotation", "all free"]


# ------------------------------------------------------------------ the conversion

def test_all_zeros_is_the_exact_pose_and_the_fields_map_in_order():
    assert pose_tolerance_from_msg(PoseToleranceMsg()) == EXACT
    assert pose_tolerance_from_msg(PoseToleranceMsg()).exact
    converted = pose_tolerance_from_msg(tolerance_msg((0.01, math.inf, 0.03), (0.1, 0.2, PI)))
    assert converted == PoseTolerance(position=(0.01, math.inf, 0.03), rotation=(0.1, 0.2, PI))
    assert pose_tolerance_from_msg(tolerance_msg(cone=0.3)) == PoseTolerance(cone=0.3)


@pytest.mark.parametrize("fields, words", BAD, ids=BAD_IDS)
def test_a_bad_message_is_refused_naming_the_request_field(fields, words):
    with pytest.raises(ValueError) as raised:
        pose_tolerance_from_msg(tolerance_msg(**fields))
    assert str(raised.value).startswith(words), str(raised.value)
    assert "PoseTolerance:" not in str(raised.value)


def test_the_solver_gets_tolerance_only_when_it_is_not_exact():
    asked = SolveRequest(np.eye(4), EXACT, None, SIA.home, None, 1)
    assert asked.solver_options == {}
    loose = PoseTolerance.free_spin()
    assert asked._replace(tolerance=loose).solver_options == {"tolerance": loose}


# ------------------------------------------------------------------ over real DDS

@pytest.mark.parametrize("fields, words", BAD, ids=BAD_IDS)
def test_solve_ik_refuses_a_bad_tolerance_by_name_and_keeps_serving(sia, fields, words):
    _, client = sia
    response = client.solve(matrix_to_pose(SIA.fk(SIA.home)), tolerance=tolerance_msg(**fields))
    assert not response.success
    assert response.message.startswith(f"refused: {words}"), response.message
    assert len(response.solution.position) == 0
    assert_still_serving(client)


def test_an_explicit_zero_tolerance_answers_as_a_request_without_one(sia):
    """The same node (rng_seed 7) and seed; the seed 0.1 rad off a solution, so the local solver
    from the seed answers (no random draw: the two calls are comparable)."""
    _, client = sia
    q_true = np.radians([20, 30, -10, 60, 15, -40, 5])
    target, seed = SIA.fk(q_true), (q_true + 0.1).tolist()
    without = client.solve(matrix_to_pose(target), seed=seed)
    zeros = client.solve(matrix_to_pose(target), seed=seed, tolerance=PoseToleranceMsg())
    for response in (without, zeros):
        assert response.success and response.generations == 0, response.message
        _, position, angle = check_solution(SIA, response, target)
        assert position <= 1e-6 and angle <= 1e-5
    np.testing.assert_array_equal(joint_positions(zeros), joint_positions(without))
    assert zeros.message == without.message


def test_a_free_spin_tolerance_is_solved_within_its_region(sia):
    """A target spun 1 rad about its z axis from a pose the seed reaches: free spin about z;
    the answer, judged by our FK, reaches the position and the tool's z axis."""
    _, client = sia
    home = SIA.fk(SIA.home)
    c, s = math.cos(1.0), math.sin(1.0)
    target = home.copy()
    target[:3, :3] = home[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    response = client.solve(matrix_to_pose(target), seed=SIA.home.tolist(),
                            tolerance=tolerance_msg(rotation=(0.0, 0.0, PI)))
    assert response.success, response.message
    reached = SIA.fk(joint_positions(response))
    position, _ = pose_errors(target, reached)
    tilt = math.acos(min(1.0, float(reached[:3, 2] @ target[:3, 2])))
    assert position <= 1e-6 and tilt <= 1e-5
    # the response says where in the region the answer is: the pose our FK gives its joints
    position, angle = pose_errors(reached, pose_to_matrix(response.reached))
    assert position <= 1e-9 and angle <= 1e-8, response.reached
    assert_still_serving(client)


@pytest.mark.parametrize("values, words", [
    (dict(path_tolerance__cone=4.0), "parameters path_tolerance.*: cone must be in [0, pi]"),
    (dict(path_tolerance__rotation=[0.0, -0.1, 0.0]),
     "parameters path_tolerance.*: rotation.y must be >= 0"),
    (dict(path_tolerance__position=[0.001, 0.0]),
     "parameters path_tolerance.*: position must be 3 numbers"),
], ids=["cone>pi", "rotation.y<0", "two values"])
def test_a_bad_path_tolerance_parameter_is_refused_by_name(sia, values, words):
    _, client = sia
    results = client.set_parameters(**values)
    assert not any(r.successful for r in results)
    assert all(words in r.reason for r in results), [r.reason for r in results]
    assert client.get_parameters("path_tolerance.cone", "path_tolerance.rotation") == [
        0.0, [0.0, 0.0, 0.0]]
    assert_still_serving(client)


def test_the_path_topic_plans_within_the_path_tolerance_parameters(sia):
    """path_tolerance.rotation [0, 0, pi], set at run time: the zigzag (checks.zigzag_line, out
    of reach at the fixed spins with max_joint_step 0.3 rad) on ~/path is planned with the spin
    free, every point inside by our FK, the status saying so; set back to zeros, the same Path
    fails at pose 1."""
    _, client = sia
    targets = zigzag_line()
    region = dict(rotation=(0.0, 0.0, PI))
    assert all(r.successful for r in client.set_parameters(
        path_tolerance__rotation=[0.0, 0.0, PI], max_joint_step=ZIGZAG_JOINT_STEP))
    try:
        status, trajectory = client.send_path(path_message(targets, "base_link"))
        assert status.published and status.fraction == 1.0, status.message
        check_trajectory_in_region(SIA, trajectory, targets, region, status)
        assert status.tolerance.rotation.z == pytest.approx(PI)
        assert all(r.successful for r in client.set_parameters(
            path_tolerance__rotation=[0.0, 0.0, 0.0]))
        status, trajectory = client.send_path(path_message(targets, "base_link"))
    finally:
        assert all(r.successful for r in client.set_parameters(
            path_tolerance__rotation=[0.0, 0.0, 0.0], max_joint_step=0.5))
    assert not status.published and status.first_failed_index == 1, status.message
    assert status.tolerance.rotation.z == 0.0 and trajectory is None
    assert not status.reached                  # the fixed poses are not repeated back
    assert_still_serving(client)
