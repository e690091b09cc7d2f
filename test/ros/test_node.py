"""The pso_ik node over real DDS: service, Path -> JointTrajectory, bad input, concurrency."""
import math
import subprocess
import sys
import time
from pathlib import Path as FilePath

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import Pose

from pso_ik_ros.conversions import matrix_to_pose, path_message
from pso_ik_ros.core import circle_path, pose_errors, square_path
from pso_ik_ros.core.timing import sample_quintic
from pso_ik_ros.launching import NodeProcess, ros_environment, wait_for

from checks import (SDA, SIA, assert_still_serving, check_solution, check_trajectory,
                    joint_positions)

ROOT = FilePath(__file__).resolve().parents[2]


def test_service_solves_a_reachable_pose(sia):
    _, client = sia
    q_true = np.radians([20, 30, -10, 60, 15, -40, 5])
    target = SIA.fk(q_true)
    response = client.solve(matrix_to_pose(target))
    assert response.success, response.message
    _, position, angle = check_solution(SIA, response, target)
    assert position <= 1e-6 and angle <= 1e-5
    assert response.solve_time > 0 and response.message.startswith("solved")


@pytest.mark.parametrize("executor", ["single_threaded", "events"])
def test_either_executor_serves_the_service_and_a_path(start_node, executor):
    # the main node's executor parameter: rclpy's SingleThreadedExecutor or its EventsExecutor
    process, client = start_node(f"pso_ik_{executor}", "-p", f"executor:={executor}",
                                 "--log-level", f"pso_ik_{executor}:=debug")
    try:
        assert client.get_parameters("executor") == [executor]
        kind = {"single_threaded": "SingleThreadedExecutor", "events": "EventsExecutor"}[executor]
        assert f"callbacks on rclpy's {kind}" in process.log(), process.log()
        target = SIA.fk(np.radians([20, 30, -10, 60, 15, -40, 5]))
        response = client.solve(matrix_to_pose(target))
        assert response.success, response.message
        _, position, angle = check_solution(SIA, response, target)
        assert position <= 1e-6 and angle <= 1e-5
        status, trajectory = client.send_path(path_message(square_path(SIA.fk(SIA.home))[:5],
                                                           "base_link"))
        assert status.published and len(trajectory.points) >= 5, status.message
    finally:
        # not kept for the session: on loopback, Fast DDS's discovery reaches a few
        # participants only, and nodes started later must still find each other
        process.stop()


def test_service_uses_the_given_seed(sia):
    _, client = sia
    target = SIA.fk(SIA.home)
    response = client.solve(matrix_to_pose(target), seed=SIA.home.tolist())
    assert response.success and response.generations == 0     # the seed already solves it
    np.testing.assert_allclose(joint_positions(response), SIA.home, atol=1e-6)


@pytest.mark.parametrize("field, value, words", [
    ("position.x", math.nan, "target.position.x is nan"),
    ("position.z", math.inf, "target.position.z is inf"),
    ("orientation.w", math.nan, "target.orientation.w is nan"),
])
def test_non_finite_poses_are_refused(sia, field, value, words):
    _, client = sia
    pose = matrix_to_pose(SIA.fk(SIA.home))
    part, name = field.split(".")
    setattr(getattr(pose, part), name, value)
    response = client.solve(pose)
    assert not response.success and words in response.message
    assert len(response.solution.position) == 0
    assert_still_serving(client)


def scaled_orientation(pose, factor):
    """The pose with its quaternion multiplied by factor (no longer unit for factor != 1)."""
    out = Pose(position=pose.position)
    o = pose.orientation
    out.orientation.x, out.orientation.y = factor * o.x, factor * o.y
    out.orientation.z, out.orientation.w = factor * o.z, factor * o.w
    return out


def test_quaternions_zero_refused_far_refused_near_unit_normalised(sia):
    _, client = sia
    pose = matrix_to_pose(SIA.fk(SIA.home))
    response = client.solve(scaled_orientation(pose, 0.0))
    assert not response.success and "zero quaternion" in response.message
    response = client.solve(scaled_orientation(pose, 2.0))
    assert not response.success and "not a unit quaternion" in response.message
    response = client.solve(scaled_orientation(pose, 1.01))
    assert response.success, response.message
    check_solution(SIA, response, SIA.fk(SIA.home))


def test_bad_seeds_are_refused(sia):
    _, client = sia
    pose = matrix_to_pose(SIA.fk(SIA.home))
    response = client.solve(pose, seed=[0.0] * 6)
    assert not response.success and "6 values, the robot has 7 joints" in response.message
    response = client.solve(pose, seed=[0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0])
    assert not response.success and "seed[3]" in response.message and "joint_u" in response.message
    response = client.solve(pose, seed=[0.0, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert not response.success and "NaN" in response.message
    assert_still_serving(client)


def test_square_path_yields_a_trajectory_within_velocity_and_acceleration_limits(sia):
    _, client = sia
    targets = square_path(SIA.fk(SIA.home))
    status, trajectory = client.send_path(path_message(targets, "base_link"))
    assert status.published and status.fraction == 1.0 and status.solved == 100, status.message
    assert status.first_failed_index == -1 and status.max_position_error <= 1e-6
    assert trajectory is not None and trajectory.header.frame_id == "base_link"
    q, times = check_trajectory(SIA, trajectory, targets)
    # point 0 is the start state at 0 s; the square follows at once or after an approach
    first = len(q) - len(targets)
    if status.approach_duration > 0:
        assert times[first] == pytest.approx(status.approach_duration, abs=1e-9)
    else:
        assert times[first] == pytest.approx(0.5)               # start_time
    v = np.array([p.velocities for p in trajectory.points])
    a = np.array([p.accelerations for p in trajectory.points])
    assert v.shape == a.shape == q.shape
    assert np.all(v[[0, -1]] == 0.0) and np.all(a[[0, -1]] == 0.0)      # at rest at both ends
    # what joint_trajectory_controller replays: the quintic through positions, velocities and
    # accelerations, sampled densely, stays within the limits
    _, _, vs, acc = sample_quintic(q, times, v, a, samples=64)
    assert np.all(np.abs(vs) <= SIA.max_velocity * (1 + 1e-6))
    assert np.all(np.abs(acc) <= SIA.max_acceleration * (1 + 1e-6))
    assert np.max(np.abs(vs) / SIA.max_velocity) > 0.5 or \
        np.max(np.abs(acc) / SIA.max_acceleration) > 0.9           # and uses them


def test_increasing_pose_stamps_set_the_timing(sia):
    _, client = sia
    targets = square_path(SIA.fk(SIA.home))[:10]
    stamps = 100.0 + 0.2 * np.arange(10)
    status, trajectory = client.send_path(path_message(targets, "", stamps=stamps))
    assert status.published, status.message
    _, times = check_trajectory(SIA, trajectory, targets)
    begin = status.approach_duration if status.approach_duration > 0 else 0.5
    np.testing.assert_allclose(times[-10:], begin + 0.2 * np.arange(10), atol=1e-6)


@pytest.mark.parametrize("case, words", [
    ("frame", "header.frame_id 'world' is not the robot's base frame 'base_link'"),
    ("empty", "the Path has no poses"),
    ("huge", "10000 poses, more than max_path_poses = 2000"),
    ("nan", "poses[3].pose.position.y is nan"),
    ("zero", "poses[0].pose.orientation is the zero quaternion"),
])
def test_bad_paths_are_refused_and_the_node_keeps_serving(sia, case, words):
    _, client = sia
    start = SIA.fk(SIA.home)
    if case == "frame":
        msg = path_message(square_path(start)[:5], "world")
    elif case == "empty":
        msg = path_message(np.zeros((0, 4, 4)), "base_link")
    elif case == "huge":
        msg = path_message(np.repeat(start[None], 10_000, axis=0), "base_link")
    else:
        msg = path_message(square_path(start)[:5], "base_link")
        if case == "nan":
            msg.poses[3].pose.position.y = math.nan
        else:
            o = msg.poses[0].pose.orientation
            o.x = o.y = o.z = o.w = 0.0
    n_traj = len(client.trajectories)
    status, trajectory = client.send_path(msg)
    assert words in status.message
    assert not status.published and trajectory is None and len(client.trajectories) == n_traj
    assert status.fraction == 0.0
    assert_still_serving(client)
    good = square_path(start)[:3]
    status, trajectory = client.send_path(path_message(good, "base_link"))
    assert status.published, status.message
    check_trajectory(SIA, trajectory, good)


def test_unreachable_pose_publishes_the_solved_prefix_and_reports_the_fraction(sda):
    _, client = sda
    targets = square_path(SDA.fk(SDA.home))[:6]
    targets[4, :3, 3] += (5.0, 0.0, 0.0)                       # 5 m away: out of reach
    status, trajectory = client.send_path(path_message(targets, "base_link"))
    assert status.solved == 4 and status.first_failed_index == 4
    assert status.fraction == pytest.approx(4 / 6) and status.published
    check_trajectory(SDA, trajectory, targets[:4])


def test_sda20d_config_serves_eight_joints(sda):
    _, client = sda
    target = SDA.fk(np.radians([30, -20, 40, 10, 70, -30, 45, 10]))
    response = client.solve(matrix_to_pose(target))
    assert response.success, response.message
    q, _, _ = check_solution(SDA, response, target)
    assert len(q) == 8 and response.solution.name[0] == "torso_joint_b1"


def test_service_answers_while_a_long_path_is_solved(start_node):
    # The paper preset with no desired error runs all 300 generations a pose (a few ms), so
    # 1500 poses keep the path thread busy for seconds; loose tolerances let it go on to the
    # end instead of stopping at its first miss.
    _, client = start_node("pso_ik_busy", "-p", "pso.preset:=paper", "-p", "rng_seed:=1",
                           "-p", "pso.desired_error:=0.0",
                           "-p", "position_tolerance:=0.5", "-p", "orientation_tolerance:=3.2",
                           "-p", "max_joint_step:=10.0")   # the paper swarm jumps
    start = SIA.fk(SIA.home)
    long_path = circle_path(start, radius=0.1, points=1500)
    n_status = len(client.statuses)
    client.publisher.publish(path_message(long_path, "base_link"))
    # Solves right after the Path, until the Path's status arrives (at most 200): each notes
    # when it was asked (wall clock, as the node's stamps) and whether the Path's status had
    # arrived when it was answered.
    answers = []
    for _ in range(200):
        asked = time.time()
        response = client.solve(matrix_to_pose(start), seed=SIA.home.tolist(), timeout=60.0)
        assert response.success, response.message
        check_solution(SIA, response, start)
        answers.append((asked, len(client.statuses) == n_status))
        if not answers[-1][1]:
            break
    assert wait_for(lambda: len(client.statuses) > n_status, 300, client.spin), "no PathStatus"
    status = client.statuses[n_status]
    assert status.poses == 1500, status.message
    solving_since = status.header.stamp.sec + 1e-9 * status.header.stamp.nanosec
    # Answered while the Path was being solved: asked after its solve began (the status stamp
    # is taken when the path thread takes the Path), answered before its status arrived.
    during = [asked for asked, before_status in answers if asked > solving_since and before_status]
    assert len(during) >= 3, ("the Path finished first: make it longer", len(answers),
                              status.message)


def bad_params_file(tmp_path, edit):
    data = yaml.safe_load((ROOT / "config" / "sia20d.yaml").read_text())
    edit(data["/**"]["ros__parameters"])
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("edit, words", [
    (lambda p: p["robot"]["upper"].__setitem__(2, -3.0), "robot.lower[2]"),
    (lambda p: p["robot"]["dh"].update(d=[0.41, 0.0, 0.49]), "robot.dh.d has 3 values"),
    (lambda p: p["robot"]["dh"].update(a=[0, 0, 0, 0, 0, 0, 0]), "parameter robot.dh.a"),
    (lambda p: p.update(pso={"preset": "paper", "swarm_size": 0}), "swarm_size must be >= 1"),
    (lambda p: p.update(velocity_scaling=1.5), "velocity_scaling must be in (0, 1]"),
    (lambda p: p.update(executor="threads"), "executor must be one of events, single_threaded"),
], ids=["lower-above-upper", "length", "int-array", "pso", "scaling", "executor"])
def test_invalid_parameter_file_stops_start_up_naming_the_parameter(tmp_path, edit, words):
    log = tmp_path / "node.log"
    process = NodeProcess(["--params-file", str(bad_params_file(tmp_path, edit))],
                          env=ros_environment(), log_path=str(log))
    try:
        code = process.process.wait(60)
    finally:
        process.stop()
    assert code == 1
    assert "cannot start" in log.read_text() and words in log.read_text(), log.read_text()


def test_the_demo_runs_end_to_end():
    out = subprocess.run([sys.executable, "-m", "pso_ik_ros.demo"], capture_output=True,
                         text=True, env=ros_environment(), cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "seeded from joint_states" in out.stdout
    assert "solved 100/100, seeded from joint_states; executed=True, controller error_code 0" \
        in out.stdout
    assert "strictly increasing: True" in out.stdout
    assert "every point inside the joint limits: True" in out.stdout
    assert "point 0 at 0.000 s is 0.00e+00 rad from the arm's state" in out.stdout


def test_a_tool_offset_parameter_moves_the_solved_tool_point(start_node):
    _, client = start_node("pso_ik_tcp", "-p", "robot.tool_xyz:=[0.0, 0.0, 0.15]",
                           "-p", "rng_seed:=2")
    tcp = np.eye(4)
    tcp[2, 3] = 0.15
    target = SIA.fk(SIA.home) @ tcp                    # the TCP 150 mm beyond the flange
    response = client.solve(matrix_to_pose(target))
    assert response.success, response.message
    q = joint_positions(response)
    position, angle = pose_errors(target, SIA.fk(q) @ tcp)
    assert position <= 1e-6 and angle <= 1e-5
