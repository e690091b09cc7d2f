"""The whole SDA20D over real DDS (robot_config sda20d_dual: the torso and both arms, 15 joints):
~/solve_multi_ik, ~/plan_dual_path and the ~/plan_dual_cartesian_path action, their refusals,
and ~/solve_ik and ~/path moving one tip with the other arm held. Every answer is judged by
the test's own forward kinematics: each tip's serial chain (the model the core tests check
against the paper's DH table) and the relative pose computed here."""
import math

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient

from pso_ik_interfaces.action import PlanDualPath as PlanDualPathAction
from pso_ik_interfaces.srv import PlanDualPath, SolveMultiIK
from pso_ik_ros.conversions import matrix_to_pose, path_message
from pso_ik_ros.core import line_path, load_robot, pose_errors
from pso_ik_ros.core.collision_sources import load_collision_model
from pso_ik_ros.launching import wait_for

from checks import seconds

TREE = load_robot("sda20d_dual")
MODEL = load_collision_model(TREE, "sda20d_dual")[0]
RIGHT, LEFT = TREE.tip_names
TOL = (1e-6, 1e-5)                     # the node's position / orientation tolerance
BETWEEN = (5e-4, math.radians(0.5))    # the relative pose between points: 0.5 mm, 0.5 deg
MARGIN = 0.01                          # the node's collision_margin [m]


def tips_fk(q):
    """Both tips' poses by their serial chains (the test's judge)."""
    q = np.asarray(q, dtype=float)
    return [tip.fk(q[..., index]) for tip, index in zip(TREE.tips, TREE.index)]


def relative(q):
    """Tip 1's pose in tip 0's frame, computed here: (..., 4, 4)."""
    right, left = tips_fk(q)
    return np.linalg.inv(right) @ left


def clear_configurations(count, seed):
    """Random configurations with at least 5 cm of clearance (the test's draw)."""
    rng = np.random.default_rng(seed)
    found = []
    while len(found) < count:
        q = rng.uniform(TREE.lower, TREE.upper)
        if MODEL.clearance(q[None])[0][0] > 0.05:
            found.append(q)
    return found


@pytest.fixture(scope="module")
def dual(ros_node, start_node):
    name = "pso_ik_dual_test"
    process, client = start_node(name, "-p", "robot_config:=sda20d_dual", "-p", "rng_seed:=11")
    multi = ros_node.create_client(SolveMultiIK, f"/{name}/solve_multi_ik")
    plan = ros_node.create_client(PlanDualPath, f"/{name}/plan_dual_path")
    action = ActionClient(ros_node, PlanDualPathAction, f"/{name}/plan_dual_cartesian_path")
    for ready in (multi.service_is_ready, plan.service_is_ready, action.server_is_ready):
        assert wait_for(ready, 60.0, client.spin), f"the dual services did not come up:\n" \
                                                   f"{process.log()}"
    return process, client, multi, plan, action


def call(client, service, request, timeout=60.0):
    future = service.call_async(request)
    assert wait_for(future.done, timeout, client.spin), f"no answer from {service.srv_name}"
    return future.result()


def multi_request(targets=None, seed=None, **fields):
    request = SolveMultiIK.Request(**fields)
    if targets is not None:
        request.tip_links = [RIGHT, LEFT][:len(targets)]
        request.targets = [matrix_to_pose(t) for t in targets]
    if seed is not None:
        request.seed = [float(x) for x in seed]
    return request


def check_answer(response, targets, names=(RIGHT, LEFT)):
    """The solution's joints, with both tips on their targets by our FK and clear."""
    assert response.success, response.message
    assert list(response.solution.name) == list(TREE.joint_names)
    q = np.array(response.solution.position)
    assert TREE.within_limits(q)
    poses = dict(zip(TREE.tip_names, tips_fk(q)))
    for name, target in zip(names, targets):
        position, angle = pose_errors(target, poses[name])
        assert position <= TOL[0] and angle <= TOL[1], (name, position, angle)
    assert MODEL.clearance(q[None])[0][0] >= MARGIN - 1e-9
    return q


def test_solve_multi_ik_puts_both_tips_on_targets_from_clear_configurations(dual):
    _, client, multi, _, _ = dual
    for q_target in clear_configurations(6, seed=1):
        targets = tips_fk(q_target)
        response = call(client, multi, multi_request(targets, seed=TREE.home))
        check_answer(response, targets)
        assert list(response.tip_links) == [RIGHT, LEFT]
        assert max(response.position_errors) <= TOL[0]
        assert response.seed_source == "seed"


def test_a_target_for_a_turned_torso_is_solved_from_a_seed_facing_forward(dual):
    """Both hands' targets from the torso turned by 1.5 rad and the arms at home; the seed faces
    forward (torso 0). The torso must turn: the answer's FK is on both targets."""
    _, client, multi, _, _ = dual
    q_target = TREE.home.copy()
    q_target[0] = 1.5
    targets = tips_fk(q_target)
    response = call(client, multi, multi_request(targets, seed=TREE.home))
    q = check_answer(response, targets)
    assert abs(q[0]) > 0.5                     # the torso turned


def test_a_relative_goal_holds_the_left_hand_in_the_right_hand_frame(dual):
    _, client, multi, _, _ = dual
    q_target = clear_configurations(1, seed=2)[0]
    right, _ = tips_fk(q_target)
    wanted = relative(q_target)
    request = multi_request([right], seed=TREE.home, relative_tip_a=RIGHT,
                            relative_tip_b=LEFT, relative_pose=matrix_to_pose(wanted))
    response = call(client, multi, request)
    q = check_answer(response, [right], names=(RIGHT,))
    position, angle = pose_errors(wanted, relative(q))
    assert position <= TOL[0] and angle <= TOL[1]


@pytest.mark.parametrize("change, named", [
    (lambda r: setattr(r, "targets", r.targets[:1]), "targets has 1 poses for 2 tip_links"),
    (lambda r: setattr(r, "tip_links", [RIGHT, "arm_middle_tool0"]), "unknown tip"),
    (lambda r: setattr(r, "tip_links", [RIGHT, RIGHT]), "listed twice"),
    (lambda r: setattr(r.targets[1].position, "x", float("nan")), "targets[1]"),
    (lambda r: setattr(r, "seed", [0.0] * 8), "seed has 8 values, the robot has 15 joints"),
    (lambda r: setattr(r, "weights", [1.0, -1.0]), "weights[1]"),
    (lambda r: setattr(r, "mode", "fastest"), "mode 'fastest'"),
])
def test_bad_multi_requests_are_refused_by_name_and_the_node_keeps_serving(dual, change, named):
    _, client, multi, _, _ = dual
    targets = tips_fk(TREE.home)
    request = multi_request(targets, seed=TREE.home)
    change(request)
    response = call(client, multi, request)
    assert not response.success and response.message.startswith("refused: ")
    assert named in response.message, response.message
    assert not response.solution.name
    check_answer(call(client, multi, multi_request(targets, seed=TREE.home)), targets)


def carried_line(q_start, points=60, travel=(0.0, 0.0, 0.12)):
    """An object held by both hands at q_start (its frame midway between the tips, the right
    tip's orientation), moved in a straight line: (object Path poses (P, 4, 4), grasps)."""
    right, left = tips_fk(q_start)
    start = right.copy()
    start[:3, 3] = 0.5 * (right[:3, 3] + left[:3, 3])
    grasps = np.linalg.inv(start) @ np.stack([right, left])
    end = start.copy()
    end[:3, 3] += travel
    objects = np.repeat(start[None], points, axis=0)
    objects[:, :3, 3] = np.linspace(start[:3, 3], end[:3, 3], points)
    return objects, grasps


# both hands on a box 0.36 m wide in front of the torso, palms facing: at equal joint values
# the arms are mirror images (the core's dual-path tests start here too)
HELD_ARM = [-0.285, 0.928, -0.055, 1.605, 0.077, 0.611, -1.952]


def held_start():
    q = np.array([0.0] + HELD_ARM + HELD_ARM)
    assert MODEL.clearance(q[None])[0][0] > MARGIN
    return q


def check_dual_trajectory(trajectory, status, q_start, tip_targets, held=None):
    """The trajectory over every joint from q_start, through every point's targets in order
    (by our FK), timed; with ``held`` (4, 4) the relative pose at every point and between."""
    assert list(trajectory.joint_names) == list(TREE.joint_names)
    q = np.array([p.positions for p in trajectory.points])
    times = np.array([seconds(p.time_from_start) for p in trajectory.points])
    assert np.all(np.diff(times) > 0)
    assert np.max(np.abs(q[0] - q_start)) < 1e-9
    assert np.all(TREE.within_limits(q))
    velocities = np.array([p.velocities for p in trajectory.points])
    assert np.all(np.abs(velocities) <= TREE.max_velocity * (1 + 1e-6))
    poses = tips_fk(q)
    cursor = 1
    for i, targets in enumerate(tip_targets):       # each point reached, in order
        while cursor < len(q):
            errors = [pose_errors(t, p[cursor]) for t, p in zip(targets, poses)]
            cursor += 1
            if all(e[0] <= TOL[0] and e[1] <= TOL[1] for e in errors):
                break
        else:
            raise AssertionError(f"point {i} is not reached ({status.message})")
    if held is not None:
        steps = np.maximum(1, np.ceil(np.max(np.abs(np.diff(q[1:], axis=0)), axis=1) / 0.02))
        samples = np.concatenate([a + (b - a) * np.linspace(0, 1, int(k) + 1)[:, None]
                                  for a, b, k in zip(q[1:-1], q[2:], steps)])
        errors = np.array([pose_errors(held, r) for r in relative(samples)])
        assert np.max(errors[:, 0]) <= BETWEEN[0] and np.max(errors[:, 1]) <= BETWEEN[1]
        assert np.min(MODEL.clearance(samples)[0]) >= 0.0
    return q


def test_plan_dual_path_carries_an_object_with_the_hands_relative_pose_held(dual):
    _, client, _, plan, _ = dual
    q_start = held_start()
    objects, grasps = carried_line(q_start)
    request = PlanDualPath.Request(
        tip_links=[RIGHT, LEFT], object_path=path_message(objects, "base_link"),
        grasps=[matrix_to_pose(g) for g in grasps], seed=[float(x) for x in q_start])
    response = call(client, plan, request, timeout=120.0)
    status = response.status
    assert status.fraction == 1.0 and status.first_failed_index == -1, status.message
    assert status.solved == status.poses == len(objects)
    tip_targets = np.einsum("pij,kjl->pkil", objects, grasps)
    check_dual_trajectory(response.trajectory, status, q_start, tip_targets,
                          held=np.linalg.inv(grasps[0]) @ grasps[1])


def test_plan_dual_path_follows_two_synchronized_paths(dual):
    _, client, _, plan, _ = dual
    q_start = held_start()
    right, left = tips_fk(q_start)
    paths = [line_path(right, (0.0, 0.0, 1.0), 0.06, 20),      # the hands apart: up, forward
             line_path(left, (1.0, 0.0, 0.0), 0.06, 20)]
    request = PlanDualPath.Request(tip_links=[RIGHT, LEFT],
                                   tip_paths=[path_message(p, "base_link") for p in paths],
                                   seed=[float(x) for x in q_start])
    response = call(client, plan, request, timeout=120.0)
    assert response.status.fraction == 1.0, response.status.message
    check_dual_trajectory(response.trajectory, response.status, q_start,
                          np.stack(paths, axis=1))


def test_the_dual_action_plans_with_feedback(dual):
    _, client, _, _, action = dual
    q_start = held_start()
    objects, grasps = carried_line(q_start, points=40, travel=(0.08, 0.0, 0.0))
    goal = PlanDualPathAction.Goal(
        tip_links=[RIGHT, LEFT], object_path=path_message(objects, "base_link"),
        grasps=[matrix_to_pose(g) for g in grasps], seed=[float(x) for x in q_start])
    feedback = []
    sent = action.send_goal_async(goal, feedback_callback=lambda msg: feedback.append(
        msg.feedback))
    assert wait_for(sent.done, 30.0, client.spin)
    handle = sent.result()
    assert handle.accepted
    result = handle.get_result_async()
    assert wait_for(result.done, 120.0, client.spin)
    assert result.result().status == GoalStatus.STATUS_SUCCEEDED
    answer = result.result().result
    assert answer.status.fraction == 1.0, answer.status.message
    assert feedback and feedback[-1].poses == len(objects)
    check_dual_trajectory(answer.trajectory, answer.status, q_start,
                          np.einsum("pij,kjl->pkil", objects, grasps),
                          held=np.linalg.inv(grasps[0]) @ grasps[1])


@pytest.mark.parametrize("change, named", [
    (lambda r: setattr(r, "tip_links", [RIGHT]), "tip_links must name 2 tips"),
    (lambda r: setattr(r, "grasps", r.grasps[:1]), "grasps has 1 poses, expected 2"),
    (lambda r: setattr(r, "tip_paths", [r.object_path, r.object_path]), "not both"),
    (lambda r: setattr(r.object_path.poses[3].pose.orientation, "w", float("nan")),
     "object_path.poses"),
    (lambda r: setattr(r, "tip_links", [LEFT, LEFT]), "listed twice"),
])
def test_bad_dual_path_requests_are_refused_by_name(dual, change, named):
    _, client, multi, plan, _ = dual
    objects, grasps = carried_line(TREE.home, points=10)
    request = PlanDualPath.Request(
        tip_links=[RIGHT, LEFT], object_path=path_message(objects, "base_link"),
        grasps=[matrix_to_pose(g) for g in grasps], seed=[float(x) for x in TREE.home])
    change(request)
    response = call(client, plan, request)
    assert response.status.message.startswith("refused: "), response.status.message
    assert named in response.status.message, response.status.message
    assert not response.trajectory.points
    targets = tips_fk(TREE.home)
    check_answer(call(client, multi, multi_request(targets, seed=TREE.home)), targets)


def test_solve_ik_moves_the_first_tip_and_paths_hold_the_other_arm(dual):
    """~/solve_ik on the whole robot: the first tip's 8 joints; a ~/path trajectory names all
    15 joints, the left arm held where it is (mid-range without joint_states)."""
    _, client, _, _, _ = dual
    first = TREE.tips[0]
    target = first.fk(first.home)
    response = client.solve(matrix_to_pose(target), seed=first.home)
    assert response.success, response.message
    assert list(response.solution.name) == list(first.joint_names)
    position, angle = pose_errors(target, first.fk(np.array(response.solution.position)))
    assert position <= TOL[0] and angle <= TOL[1]
    targets = line_path(target, (0.0, 0.0, 1.0), 0.05, 10)
    status, trajectory = client.send_path(path_message(targets, "base_link"))
    assert status.published, status.message
    assert list(trajectory.joint_names) == list(TREE.joint_names)
    q = np.array([p.positions for p in trajectory.points])
    others = np.setdiff1d(np.arange(TREE.dof), TREE.index[0])
    assert np.all(q[:, others] == q[0, others])
    poses = first.fk(q[:, TREE.index[0]])
    assert max(pose_errors(targets[-1], poses[-1])) <= TOL[1]


def test_a_dual_path_whose_first_point_is_away_from_the_start_is_not_published(dual):
    """The seed (home) does not hold the box: its first point's solution is far from the start,
    and no approach is planned for two tips, so no trajectory, and the message says why."""
    _, client, _, plan, _ = dual
    objects, grasps = carried_line(held_start(), points=10)
    request = PlanDualPath.Request(
        tip_links=[RIGHT, LEFT], object_path=path_message(objects, "base_link"),
        grasps=[matrix_to_pose(g) for g in grasps], seed=[float(x) for x in TREE.home])
    response = call(client, plan, request, timeout=120.0)
    assert response.status.message.startswith("not published: the first point's solution is"), \
        response.status.message
    assert "more than start_tolerance" in response.status.message
    assert not response.trajectory.points
