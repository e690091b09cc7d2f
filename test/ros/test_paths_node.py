"""Paths on the node: the planner completes from another branch, a forced flip is refused by
max_joint_step, the trajectory is within the limits, RViz markers arrive over DDS."""
import sys
from pathlib import Path as FilePath

import numpy as np
from visualization_msgs.msg import Marker, MarkerArray

from pso_ik_ros.conversions import matrix_to_pose, path_message
from pso_ik_ros.core import IkSolver
from pso_ik_ros.core.planner import PlannerParams
from pso_ik_ros.core.tracking import Tracker
from pso_ik_ros.core.local import LocalParams
from pso_ik_ros.launching import wait_for

from checks import SIA, check_trajectory

sys.path.insert(0, str(FilePath(__file__).resolve().parents[1] / "core"))
from test_planner import constructed_path  # noqa: E402


def markers_of(ros_node, client, name):
    received = []
    ros_node.create_subscription(MarkerArray, f"/{name}/path_markers", received.append, 10)
    return received


def test_a_path_from_another_branch_completes_and_draws_its_markers(ros_node, start_node):
    name = "pso_ik_planner"
    _, client = start_node(name, "-p", "rng_seed:=3")
    markers = markers_of(ros_node, client, name)
    _, targets = constructed_path(SIA, 0, points=40, step=0.05)
    solver = IkSolver(SIA, rng=0)
    starts = [r.q for r in solver.solve_many(targets[0], 8, distinct=0.3, timeout=None)]
    fails = []
    for seed in starts:
        tracker = Tracker(SIA, targets, LocalParams(), solver.tolerances,
                          PlannerParams().max_joint_step)
        _, failed = tracker.track(seed[None], 0, +1)
        fails.append(failed[0] < len(targets))
    assert any(fails), "no start whose own branch fails"
    seed = starts[fails.index(True)]                       # greedy tracking from it fails
    # put the node's last solution on that branch, as three unrelated calls might
    response = client.solve(matrix_to_pose(targets[0]), seed=seed.tolist())
    assert response.success and np.allclose(response.solution.position, seed, atol=1e-3)
    status, trajectory = client.send_path(path_message(targets, "base_link"))
    assert status.published and status.solved == len(targets), status.message
    assert "ladder graph" in status.message
    check_trajectory(SIA, trajectory, targets)
    assert wait_for(lambda: markers, 30.0, client.spin)
    array = markers[-1]
    assert array.markers[0].action == Marker.DELETEALL
    kinds = {m.type: m for m in array.markers[1:]}
    assert len(kinds[Marker.LINE_STRIP].points) == len(targets)        # the reached tool path
    assert Marker.SPHERE_LIST not in kinds                             # nothing unsolved
    assert all(m.header.frame_id == "base_link" for m in array.markers[1:])


def test_a_forced_flip_fails_the_path_at_that_pose(ros_node, start_node):
    name = "pso_ik_flip"
    _, client = start_node(name, "-p", "rng_seed:=4", "-p", "allow_partial_path:=true")
    markers = markers_of(ros_node, client, name)
    q_a = np.radians([0, 30, 0, 60, 0, 40, 0])
    a, b = SIA.fk(q_a), SIA.fk(np.radians([150, 30, 0, 60, 0, 40, 0]))
    assert client.solve(matrix_to_pose(a), seed=q_a.tolist()).success
    status, trajectory = client.send_path(path_message(np.stack([a, b]), "base_link"))
    assert status.solved == 1 and status.first_failed_index == 1 and status.fraction == 0.5
    assert "max_joint_step" in status.message and status.published
    assert trajectory is not None and len(trajectory.points) >= 2     # the solved prefix
    assert wait_for(lambda: markers, 30.0, client.spin)
    unsolved = [m for m in markers[-1].markers if m.type == Marker.SPHERE_LIST]
    assert len(unsolved) == 1 and len(unsolved[0].points) == 1
    assert unsolved[0].color.r == 1.0 and unsolved[0].color.g == 0.0
    # with a loose jump threshold the flip's edge is still dropped: joint interpolation swings
    # the tool far off the straight segment between the two poses
    assert client.set_parameters(max_joint_step=4.0)[0].successful
    assert client.solve(matrix_to_pose(a), seed=q_a.tolist()).success
    status, trajectory = client.send_path(path_message(np.stack([a, b]), "base_link"))
    assert status.solved == 1 and "strays" in status.message, status.message
    # with a loose deviation too, the same Path goes through, flip and all
    assert client.set_parameters(max_cartesian_deviation=2.0)[0].successful
    assert client.solve(matrix_to_pose(a), seed=q_a.tolist()).success
    status, trajectory = client.send_path(path_message(np.stack([a, b]), "base_link"))
    assert status.published and status.solved == 2, status.message
