"""Paths planned with an answer over real DDS: the ~/plan_path service (complete, partial,
malformed, empty) and the ~/plan_cartesian_path action (feedback, cancel), and ~/solve_ik
answering while a long goal is planned. Every trajectory is checked by our FK."""
import math

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient

from pso_ik_interfaces.action import PlanCartesianPath
from pso_ik_interfaces.msg import PoseTolerance
from pso_ik_interfaces.srv import PlanPath
from pso_ik_ros.conversions import matrix_to_pose, path_message
from pso_ik_ros.core import line_path, square_path
from pso_ik_ros.launching import wait_for

from checks import (SIA, assert_still_serving, check_trajectory, check_trajectory_in_region,
                    spun_line, tolerance_msg, zigzag_line, ZIGZAG_JOINT_STEP)


@pytest.fixture(scope="module")
def planning(ros_node, start_node):
    """A node, its PlanPath client and its PlanCartesianPath action client, all ready."""
    name = "pso_ik_planning_test"
    process, client = start_node(name, "-p", "rng_seed:=5")
    plan = ros_node.create_client(PlanPath, f"/{name}/plan_path")
    action = ActionClient(ros_node, PlanCartesianPath, f"/{name}/plan_cartesian_path")
    assert wait_for(plan.service_is_ready, 30.0, client.spin), "no ~/plan_path"
    assert wait_for(action.server_is_ready, 30.0, client.spin), "no ~/plan_cartesian_path"
    return process, client, plan, action


def call(client, plan, path, seed=(), timeout=60.0, tolerance=None):
    request = PlanPath.Request(path=path, seed=list(seed))
    if tolerance is not None:
        request.tolerance = tolerance
    future = plan.call_async(request)
    assert wait_for(future.done, timeout, client.spin), "no answer from ~/plan_path"
    return future.result()


def square(points_per_side=25):
    return square_path(SIA.fk(SIA.home), side=0.25, points_per_side=points_per_side,
                       normal=(1.0, 0.0, 0.0), first_direction=(0.0, 1.0, 0.0))


def test_plan_path_answers_a_complete_path_with_a_trajectory_checked_by_fk(planning):
    _, client, plan, _ = planning
    targets = square()
    response = call(client, plan, path_message(targets, "base_link"), seed=SIA.home.tolist())
    status = response.status
    assert status.published and status.fraction == 1.0 and status.first_failed_index == -1
    assert status.solved == status.poses == len(targets), status.message
    q, _ = check_trajectory(SIA, response.trajectory, targets)
    assert np.max(np.abs(np.diff(q, axis=0))) < 0.1                  # 1 cm apart: no flips
    assert np.max(np.abs(q[0] - SIA.home)) < 1e-3                    # starts at the seed


def test_plan_path_answers_a_partial_path_with_its_solved_prefix(planning):
    _, client, plan, _ = planning
    targets = line_path(SIA.fk(SIA.home), (0.0, 1.0, 0.0), length=0.05, points=6)
    targets[3, :3, 3] = (4.0, 0.0, 0.0)                               # out of reach
    response = call(client, plan, path_message(targets, "base_link"), seed=SIA.home.tolist())
    status = response.status
    assert status.first_failed_index == 3 and status.solved == 3, status.message
    assert status.fraction == pytest.approx(0.5) and status.published
    check_trajectory(SIA, response.trajectory, targets[:3])


@pytest.mark.parametrize("case, words", [
    ("empty", "has no poses"),
    ("nan", "poses[2].pose.position.x is nan"),
    ("frame", "not the robot's base frame"),
    ("seed", "seed has 3 values"),
])
def test_plan_path_refuses_malformed_and_empty_paths_by_name(planning, case, words):
    _, client, plan, _ = planning
    targets = line_path(SIA.fk(SIA.home), (0.0, 1.0, 0.0), length=0.05, points=6)
    msg, seed = path_message(targets, "base_link"), ()
    if case == "empty":
        msg.poses = []
    elif case == "nan":
        msg.poses[2].pose.position.x = math.nan
    elif case == "frame":
        msg.header.frame_id = "world"
    else:
        seed = (0.0, 0.1, 0.2)
    response = call(client, plan, msg, seed=seed)
    assert response.status.message.startswith("refused") and words in response.status.message
    assert not response.status.published and not response.trajectory.points
    assert_still_serving(client)


# (tolerance fields, the words the refusal must say), by the core's checks
PATH_TOLERANCES = [
    (dict(position=(-1.0, 0.0, 0.0)), "refused: tolerance.position.x must be >= 0"),
    (dict(cone=4.0), "refused: tolerance.cone must be in [0, pi]"),
    (dict(position=(math.inf,) * 3, rotation=(math.pi,) * 3), "refused: tolerance: nothing is"),
]


@pytest.mark.parametrize("fields, words", PATH_TOLERANCES, ids=["position.x<0", "cone>pi",
                                                                  "all free"])
def test_plan_path_refuses_a_bad_tolerance_by_name_and_keeps_serving(planning, fields, words):
    _, client, plan, _ = planning
    targets = line_path(SIA.fk(SIA.home), (0.0, 1.0, 0.0), length=0.05, points=6)
    response = call(client, plan, path_message(targets, "base_link"), seed=SIA.home.tolist(),
                    tolerance=tolerance_msg(**fields))
    status = response.status
    assert status.message.startswith(words), status.message
    assert not status.published and not response.trajectory.points and status.solved == 0
    assert_still_serving(client)


def test_a_path_out_of_reach_at_the_fixed_spin_is_planned_with_it_free(planning):
    """The zigzag (checks.zigzag_line) with max_joint_step 0.3 rad: provably no path at the
    fixed spins (refused at pose 1), a complete one inside the region with the spin free."""
    _, client, plan, _ = planning
    targets = zigzag_line()
    msg = path_message(targets, "base_link")
    assert all(r.successful for r in client.set_parameters(max_joint_step=ZIGZAG_JOINT_STEP))
    try:
        fixed = call(client, plan, msg, seed=SIA.home.tolist()).status
        region = dict(rotation=(0.0, 0.0, math.pi))
        free = call(client, plan, msg, seed=SIA.home.tolist(), tolerance=tolerance_msg(**region))
    finally:
        assert all(r.successful for r in client.set_parameters(max_joint_step=0.5))
    assert fixed.first_failed_index == 1 and fixed.solved == 1, fixed.message
    assert free.status.fraction == 1.0 and free.status.published, free.status.message
    q = check_trajectory_in_region(SIA, free.trajectory, targets, region, free.status)
    assert np.max(np.abs(np.diff(q, axis=0))) <= ZIGZAG_JOINT_STEP
    assert_still_serving(client)


def test_plan_path_with_a_free_spin_plans_inside_the_region_and_says_where(planning):
    """Free spin about the tool z: every point inside the region by our FK (position and tool
    z axis), status.reached is our FK of the points, status.tolerance the request's."""
    _, client, plan, _ = planning
    targets = spun_line()
    region = dict(rotation=(0.0, 0.0, math.pi))
    response = call(client, plan, path_message(targets, "base_link"), seed=SIA.home.tolist(),
                    tolerance=tolerance_msg(**region))
    status = response.status
    assert status.published and status.fraction == 1.0, status.message
    check_trajectory_in_region(SIA, response.trajectory, targets, region, status)
    assert status.tolerance.rotation.z == pytest.approx(math.pi)
    assert status.max_position_error <= 1e-6 and status.max_orientation_error <= 1e-5
    assert_still_serving(client)


def test_plan_path_with_an_explicit_zero_tolerance_plans_as_without_one(planning):
    _, client, plan, _ = planning
    targets = line_path(SIA.fk(SIA.home), (0.0, 1.0, 0.0), length=0.05, points=6)
    response = call(client, plan, path_message(targets, "base_link"), seed=SIA.home.tolist(),
                    tolerance=PoseTolerance())
    assert response.status.published and response.status.fraction == 1.0, \
        response.status.message
    check_trajectory(SIA, response.trajectory, targets)


def send_goal(client, action, targets, seed=(), tolerance=None):
    feedback = []
    goal = PlanCartesianPath.Goal(path=path_message(targets, "base_link"), seed=list(seed))
    if tolerance is not None:
        goal.tolerance = tolerance
    future = action.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback))
    assert wait_for(future.done, 30.0, client.spin), "goal not answered"
    handle = future.result()
    assert handle.accepted
    return handle, feedback


def test_the_action_reports_feedback_and_its_result_is_checked_by_fk(planning):
    _, client, _, action = planning
    targets = square(points_per_side=250)                             # 1000 poses
    handle, feedback = send_goal(client, action, targets, SIA.home.tolist())
    result = handle.get_result_async()
    assert wait_for(result.done, 60.0, client.spin), "no result"
    assert result.result().status == GoalStatus.STATUS_SUCCEEDED
    answer = result.result().result
    assert answer.status.fraction == 1.0, answer.status.message
    check_trajectory(SIA, answer.trajectory, targets)
    assert feedback, "no feedback"
    planned = [f.poses_planned for f in feedback]
    assert planned == sorted(planned) and all(f.poses == len(targets) for f in feedback)
    assert planned[-1] == len(targets) and feedback[-1].fraction == 1.0


def test_the_action_plans_within_a_cone_and_a_box(planning):
    """A cone of 0.1 rad and a 1 mm box about every pose: the result's points inside the
    region by our FK, reached said."""
    _, client, _, action = planning
    targets = spun_line(turn=0.05)
    region = dict(position=(0.001, 0.001, 0.001), cone=0.1)
    handle, _ = send_goal(client, action, targets, SIA.home.tolist(),
                          tolerance=tolerance_msg(**region))
    result = handle.get_result_async()
    assert wait_for(result.done, 60.0, client.spin), "no result"
    assert result.result().status == GoalStatus.STATUS_SUCCEEDED
    answer = result.result().result
    assert answer.status.fraction == 1.0, answer.status.message
    check_trajectory_in_region(SIA, answer.trajectory, targets, region, answer.status)
    assert answer.status.tolerance.cone == pytest.approx(0.1)
    assert_still_serving(client)


def test_a_cancelled_goal_stops_and_the_service_keeps_answering_meanwhile(planning):
    _, client, _, action = planning
    targets = square(points_per_side=500)                             # 2000 poses
    seed = SIA.home.tolist()
    # 1. while a long goal is planned, ~/solve_ik answers
    handle, _ = send_goal(client, action, targets, seed)
    result = handle.get_result_async()
    answered_during = 0
    for _ in range(10000):                   # a bound: each pass is one service round trip
        if result.done():
            break
        response = client.solve(matrix_to_pose(SIA.fk(SIA.home)))
        assert response.success, response.message
        answered_during += not result.done()
    assert wait_for(result.done, 120.0, client.spin), "no result"
    assert answered_during >= 1, "no ~/solve_ik answer arrived while the goal was planned"
    assert result.result().status == GoalStatus.STATUS_SUCCEEDED
    # 2. a goal cancelled at once ends within a pose: canceled, with the prefix planned so far
    handle, _ = send_goal(client, action, targets, seed)
    cancel = handle.cancel_goal_async()
    assert wait_for(cancel.done, 30.0, client.spin)
    result = handle.get_result_async()
    assert wait_for(result.done, 30.0, client.spin)
    assert result.result().status == GoalStatus.STATUS_CANCELED
    status = result.result().result.status
    assert status.message.startswith("canceled") and "stopped at pose" in status.message
    assert status.fraction < 1.0 and not result.result().result.trajectory.points
    assert_still_serving(client)
