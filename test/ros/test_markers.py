"""pso_ik_ros.markers: the MarkerArray of a Path's result, and its trip over real DDS."""

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker, MarkerArray

from pso_ik_ros import markers
from pso_ik_ros.core import square_path
from pso_ik_ros.launching import wait_for
from pso_ik_ros.markers import path_markers

from checks import SIA

FRAME = SIA.base_frame
STAMP = Time(sec=12, nanosec=345)


def square(points_per_side=25):
    """The paper's square from the home pose: (4 * points_per_side, 4, 4) [m]."""
    return square_path(SIA.fk(SIA.home), side=0.25, points_per_side=points_per_side)


def partly_solved(targets, n_solved):
    """(reached, solved): the solved prefix reached 1 mm off the requested positions."""
    reached = targets[:n_solved].copy()
    reached[:, 2, 3] += 1e-3
    solved = np.arange(len(targets)) < n_solved
    return reached, solved


def by_id(array):
    return {m.id: m for m in array.markers if m.action == Marker.ADD}


def xyz(points):
    return np.array([(p.x, p.y, p.z) for p in points])


def rgba(color):
    return (color.r, color.g, color.b, color.a)


def test_a_partly_solved_path_gives_delete_all_then_three_markers():
    targets = square()
    reached, solved = partly_solved(targets, 60)
    array = path_markers(targets, reached, solved, FRAME, STAMP)

    first, *rest = array.markers
    assert first.action == Marker.DELETEALL and first.ns == "pso_ik"
    assert [(m.id, m.type, m.action) for m in rest] == [
        (markers.REQUESTED_AXES_ID, Marker.LINE_LIST, Marker.ADD),
        (markers.REACHED_PATH_ID, Marker.LINE_STRIP, Marker.ADD),
        (markers.UNSOLVED_ID, Marker.SPHERE_LIST, Marker.ADD)]
    for m in array.markers:
        assert m.ns == "pso_ik"
        assert m.header.frame_id == FRAME and m.header.stamp == STAMP
        assert not m.frame_locked
        assert (m.lifetime.sec, m.lifetime.nanosec) == (0, 0)
        o = m.pose.orientation
        assert np.linalg.norm([o.w, o.x, o.y, o.z]) == pytest.approx(1.0, abs=1e-12)
        assert (m.pose.position.x, m.pose.position.y, m.pose.position.z) == (0.0, 0.0, 0.0)

    kinds = by_id(array)
    strip = kinds[markers.REACHED_PATH_ID]
    np.testing.assert_allclose(xyz(strip.points), reached[:, :3, 3])
    assert strip.scale.x == pytest.approx(0.003)
    assert rgba(strip.color)[3] == 1.0 and strip.color.g > 0.5 and strip.color.b > 0.5
    assert strip.color.r < 0.2                                     # green-cyan

    unsolved = kinds[markers.UNSOLVED_ID]
    np.testing.assert_allclose(xyz(unsolved.points), targets[60:, :3, 3])
    assert rgba(unsolved.color) == (1.0, 0.0, 0.0, 1.0)
    assert unsolved.scale.x == unsolved.scale.y == unsolved.scale.z
    assert 0.005 <= unsolved.scale.x <= 0.02


def test_requested_axes_are_3_cm_segments_along_the_pose_axes_coloured_x_red_y_green_z_blue():
    targets = square()
    array = path_markers(targets, targets, np.ones(len(targets), bool), FRAME)
    axes = by_id(array)[markers.REQUESTED_AXES_ID]
    assert axes.scale.x == pytest.approx(0.002)
    assert len(axes.points) == len(axes.colors) == 6 * len(targets)
    ends = xyz(axes.points).reshape(len(targets), 3, 2, 3)          # pose, axis, start / end
    np.testing.assert_allclose(ends[:, :, 0], np.repeat(targets[:, None, :3, 3], 3, 1))
    directions = (ends[:, :, 1] - ends[:, :, 0]) / markers.AXIS_LENGTH
    np.testing.assert_allclose(directions, np.swapaxes(targets[:, :3, :3], 1, 2), atol=1e-12)
    assert markers.AXIS_LENGTH == pytest.approx(0.03)
    colours = np.array([rgba(c) for c in axes.colors]).reshape(len(targets), 3, 2, 4)
    for axis, expected in enumerate([(1, 0, 0, 1), (0, 1, 0, 1), (0, 0, 1, 1)]):
        assert np.all(colours[:, axis] == expected)
    assert by_id(array).keys() == {markers.REQUESTED_AXES_ID, markers.REACHED_PATH_ID}


def test_a_slightly_non_orthonormal_pose_still_gets_unit_orthogonal_axes():
    target = SIA.fk(SIA.home)
    target[:3, :3] *= 1.01                                          # not a rotation any more
    axes = by_id(path_markers(target[None], np.empty((0, 4, 4)), [False], FRAME))[
        markers.REQUESTED_AXES_ID]
    ends = xyz(axes.points).reshape(3, 2, 3)
    directions = (ends[:, 1] - ends[:, 0]) / markers.AXIS_LENGTH
    np.testing.assert_allclose(directions @ directions.T, np.eye(3), atol=1e-12)


def test_namespace_is_used_by_every_marker_and_the_delete_all():
    targets = square(5)
    array = path_markers(targets, targets[:3], np.arange(20) < 3, FRAME, namespace="left_arm")
    assert {m.ns for m in array.markers} == {"left_arm"}


def test_no_poses_gives_only_the_delete_all():
    for targets, reached, solved in ((np.empty((0, 4, 4)), np.empty((0, 4, 4)),
                                      np.empty(0, bool)), ([], [], [])):
        array = path_markers(targets, reached, solved, FRAME)
        assert len(array.markers) == 1
        assert array.markers[0].action == Marker.DELETEALL
        assert array.markers[0].header.frame_id == FRAME


def test_one_reached_pose_draws_no_line_strip():
    targets = square(5)
    reached, solved = partly_solved(targets, 1)
    kinds = by_id(path_markers(targets, reached, solved, FRAME))
    assert kinds.keys() == {markers.REQUESTED_AXES_ID, markers.UNSOLVED_ID}
    assert len(kinds[markers.UNSOLVED_ID].points) == 19


def test_a_2000_pose_path_gives_a_handful_of_markers():
    targets = square(500)
    reached, solved = partly_solved(targets, 1500)
    array = path_markers(targets, reached, solved, FRAME)
    assert len(array.markers) <= 4
    assert sum(len(m.points) for m in array.markers) == 6 * 2000 + 1500 + 500


POSES = square(5)                                                   # 20 poses


@pytest.mark.parametrize("targets, reached, solved, message", [
    (POSES[:, :3, :3], POSES, np.ones(20, bool), "targets must be an"),
    (POSES[0], POSES[:1], [True], "targets must be an"),
    (POSES, POSES[:, :3], np.ones(20, bool), "reached must be an"),
    (POSES, POSES, np.ones(19, bool), r"solved must be an \(20,\) bool"),
    (POSES, POSES, np.ones(20), r"solved must be an \(20,\) bool"),
    (POSES, POSES, np.ones((20, 1), bool), r"solved must be an \(20,\) bool"),
    (POSES[:5], POSES, np.ones(5, bool), "more than the 5 targets"),
    (np.where(np.arange(16).reshape(4, 4) == 3, np.nan, POSES), POSES, np.ones(20, bool),
     "targets holds a non-finite"),
])
def test_bad_input_is_refused(targets, reached, solved, message):
    with pytest.raises(ValueError, match=message):
        path_markers(targets, reached, solved, FRAME)


def test_the_node_publishes_the_markers_of_a_paths_result(ros_node, sda):
    """A Path with one pose out of reach, sent to a real node (the SDA20D one publishes the
    solved prefix): its ~/path_markers show the requested axes of every pose, the reached
    strip through our own FK of the published joints, and the unsolved poses."""
    from checks import SDA, check_trajectory, path_points
    from pso_ik_ros.conversions import path_message
    _, client = sda
    received = []
    subscription = ros_node.create_subscription(MarkerArray, "/pso_ik_sda/path_markers",
                                                received.append, 10)
    try:
        assert wait_for(lambda: ros_node.count_publishers("/pso_ik_sda/path_markers") > 0
                        and subscription.get_publisher_count() > 0, 30.0, client.spin)
        targets = square_path(SDA.fk(SDA.home))[:6]
        targets[4, :3, 3] += (5.0, 0.0, 0.0)                   # 5 m away: out of reach
        n_markers = len(received)
        status, trajectory = client.send_path(path_message(targets, "base_link"))
        assert status.solved == 4 and status.published, status.message
        check_trajectory(SDA, trajectory, targets[:4])
        q = path_points(trajectory, 4)
        assert wait_for(lambda: len(received) > n_markers, 30.0, client.spin), \
            "no MarkerArray from the node"
        array = received[n_markers]
        first, *rest = array.markers
        assert first.action == Marker.DELETEALL
        assert {m.header.frame_id for m in array.markers} == {SDA.base_frame}
        kinds = by_id(array)
        assert kinds.keys() == {markers.REQUESTED_AXES_ID, markers.REACHED_PATH_ID,
                                markers.UNSOLVED_ID}
        axes = xyz(kinds[markers.REQUESTED_AXES_ID].points).reshape(6, 3, 2, 3)
        np.testing.assert_allclose(axes[:, :, 0], np.repeat(targets[:, None, :3, 3], 3, 1),
                                   atol=1e-9)
        ends = targets[:, None, :3, 3] + markers.AXIS_LENGTH * np.swapaxes(targets[:, :3, :3],
                                                                          1, 2)
        np.testing.assert_allclose(axes[:, :, 1], ends, atol=1e-9)
        np.testing.assert_allclose(xyz(kinds[markers.REACHED_PATH_ID].points),
                                   SDA.fk(q)[:, :3, 3], atol=1e-9)    # our FK of its answer
        np.testing.assert_allclose(xyz(kinds[markers.UNSOLVED_ID].points), targets[4:, :3, 3],
                                   atol=1e-9)
    finally:
        ros_node.destroy_subscription(subscription)
