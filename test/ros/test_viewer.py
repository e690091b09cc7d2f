"""pso_ik_viewer (pso_ik_ros/viewer.py) against a real pso_ik node over DDS: the viewer node runs
in this process (its executor in a thread of its own) so that its viser scene can be read, the
pso_ik node in its own process (conftest's ``sia``). Without a browser: the scene graph at FK of
the published state, the markers drawn where the node's messages put them, a malformed marker
and URDF logged while serving goes on. In headless Chromium (Debian's, driven by playwright):
the page renders, a new joint state changes the picture, a gizmo move is answered and the ghost
goes to the answer. Every pose is judged by the test's own FK (robot.fk / robot.frames)."""
import shutil
import socket
import urllib.request

import numpy as np
import pytest

pytest.importorskip("viser")
pytest.importorskip("yourdfpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from checks import spun  # noqa: E402
from pso_ik_ros.core import load_robot  # noqa: E402
from pso_ik_ros.launching import wait_for  # noqa: E402
from pso_ik_ros.viewer import GHOST_MOVE, SPHERE_RADIUS, ViewerNode  # noqa: E402
from pso_ik_ros.viewer_requests import LatestSolve  # noqa: E402
from pso_ik_ros.viewer_scene import MarkerLayer, matrix_from_wxyz, wxyz_from_matrices  # noqa: E402

NAMESPACE = "/viewer_test"       # the viewer's joint_states stay off the shared sia node's
POSITION_TOL, ANGLE_TOL = 1e-6, 1e-5            # the solver's tolerances [m], [rad]
CHROMIUM = shutil.which("chromium")
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"]
VIEWPORT = {"width": 960, "height": 720}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def robot():
    return load_robot("sia20d")


@pytest.fixture(scope="module")
def viewer(sia, ros_node):
    """The viewer of the shared sia node, in NAMESPACE, spun in a thread; the test's own
    joint_states publisher on its topic."""
    _, client = sia
    node = ViewerNode(namespace=NAMESPACE, parameter_overrides=[
        Parameter("port", value=_free_port()), Parameter("ik_node", value=client.client
                                                         .srv_name.rsplit("/", 1)[0]),
        Parameter("robot_config", value="sia20d")])
    publisher = ros_node.create_publisher(JointState, f"{NAMESPACE}/joint_states", 10)
    with spun(node):
        yield node, publisher


def show(viewer, q, names, spin) -> None:
    """Publish joint_states q until the viewer's robot shows it (bounded)."""
    node, publisher = viewer

    def shown():
        publisher.publish(JointState(name=list(names), position=[float(v) for v in q]))
        return node.robot is not None and node.robot.q is not None and \
            np.allclose(node.robot.q, q, rtol=0, atol=1e-12)

    assert wait_for(shown, 30.0, spin), f"the viewer never showed {q}"


def frame_pose(handle) -> np.ndarray:
    return matrix_from_wxyz(handle.wxyz, handle.position)


def check_at_fk(display, robot, q) -> None:
    """Every moving link's frame at the joint frame's origin of our FK, the tool at robot.fk."""
    frames = robot.frames(q)
    links = display.model.links
    # urdf_from_robot: base, link_1 .. link_n, tool: link_k's origin is joint k-1's frame's
    for k in range(robot.dof):
        np.testing.assert_allclose(display.frames[links[k + 1]].position, frames[k][:3, 3],
                                   rtol=0, atol=POSITION_TOL, err_msg=links[k + 1])
    tool = frame_pose(display.frames[robot.tool_frame])
    expected = robot.fk(q)
    np.testing.assert_allclose(tool[:3, 3], expected[:3, 3], rtol=0, atol=POSITION_TOL)
    assert rotation_angle(tool, expected) < ANGLE_TOL


def rotation_angle(a, b) -> float:
    relative = a[:3, :3].T @ b[:3, :3]
    return float(np.arccos(np.clip((np.trace(relative) - 1.0) / 2.0, -1.0, 1.0)))


def serving(node) -> bool:
    with urllib.request.urlopen(node.url, timeout=10) as answer:
        return answer.status == 200 and b"<html" in answer.read(2000)


# ------------------------------------------------------------------ without a browser


def test_scene_at_fk_of_the_published_state(viewer, robot, sia):
    node, _ = viewer
    spin = sia[1].spin
    for q in (robot.mid + 0.3, robot.mid - np.linspace(0.2, 0.8, robot.dof)):
        show(viewer, q, robot.joint_names, spin)
        check_at_fk(node.robot, robot, q)
        # the visual meshes are children of the link frames: all of the URDF's loaded
        assert len(node.robot.meshes) == node.robot.model.visuals > 0


def test_a_state_moving_less_than_min_motion_is_not_redrawn_and_more_is(viewer, robot, sia):
    node, publisher = viewer
    spin = sia[1].spin
    q = robot.mid + 0.15
    show(viewer, q, robot.joint_names, spin)
    small = q.copy()
    small[2] += 0.5 * node.min_motion
    taken = node.joint_states

    def taken_twice():           # the second take is a later redraw than the first one's
        publisher.publish(JointState(name=list(robot.joint_names),
                                     position=[float(v) for v in small]))
        return node.joint_states >= taken + 2

    assert wait_for(taken_twice, 30.0, spin), "the viewer took no joint_states"
    assert np.array_equal(node.robot.q, q)
    check_at_fk(node.robot, robot, q)
    large = q.copy()
    large[2] += 3.0 * node.min_motion
    show(viewer, large, robot.joint_names, spin)
    check_at_fk(node.robot, robot, large)


def test_the_gizmo_starts_at_the_tool_of_the_first_joint_states(ros_node, robot):
    """Not at the tool of q = 0, where the robot is drawn when it loads, before any state."""
    node = ViewerNode(namespace="/viewer_gizmo", parameter_overrides=[
        Parameter("port", value=_free_port()), Parameter("robot_config", value="sia20d")])
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    publisher = ros_node.create_publisher(JointState, "/viewer_gizmo/joint_states", 10)

    def spin():
        executor.spin_once(timeout_sec=0.02)

    try:
        assert wait_for(lambda: node.robot is not None and node.robot.q is not None, 30.0, spin)
        assert not node.gizmo.visible                   # drawn at q = 0: no gizmo yet
        q = robot.mid + 0.3

        def placed():
            publisher.publish(JointState(name=list(robot.joint_names),
                                         position=[float(v) for v in q]))
            return node.gizmo.visible

        assert wait_for(placed, 30.0, spin), "the gizmo never showed"
        gizmo, expected = matrix_from_wxyz(node.gizmo.wxyz, node.gizmo.position), robot.fk(q)
        assert np.linalg.norm(gizmo[:3, 3] - expected[:3, 3]) < POSITION_TOL
        assert rotation_angle(gizmo, expected) < ANGLE_TOL
    finally:
        ros_node.destroy_publisher(publisher)
        node.stop()
        executor.shutdown(timeout_sec=0)
        node.destroy_node()


def test_collision_markers_drawn_where_the_node_puts_them(viewer, sia, ros_node):
    """The capsules of ~/collision_markers as the node sends them, and a sphere the viewer's
    "add sphere" put at the gizmo comes back from the node at the gizmo."""
    node, _ = viewer
    client = sia[1]
    received = []
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    subscription = ros_node.create_subscription(MarkerArray, f"{node.ik_name}/collision_markers",
                                                received.append, qos)
    try:
        target = np.eye(4)
        target[:3, 3] = (0.55, -0.35, 0.4)
        node.move_target(target)
        node.act("sphere", target)

        def sphere_drawn():
            return any(
                kind[0] == Marker.SPHERE and np.isclose(kind[1][0], 2 * SPHERE_RADIUS, atol=1e-9)
                and np.allclose(handle.position, target[:3, 3], atol=1e-9)
                for (ns, _), (kind, handle) in list(node.markers.handles.items())
                if ns.endswith("/objects"))

        assert wait_for(sphere_drawn, 30.0, client.spin), "the sphere never came back"
        assert wait_for(lambda: received and any(m.ns.endswith("/objects")
                                                 for m in received[-1].markers), 30.0,
                        client.spin)
        last = received[-1]
        wait_for(lambda: False, 0.5, client.spin)       # the viewer's copy of the same array
        drawn = {key: handle for key, (_, handle) in node.markers.handles.items()}
        shapes = [m for m in last.markers if m.action == Marker.ADD]
        assert any(m.ns.endswith("/robot") for m in shapes)
        for m in shapes:
            handle = drawn[(m.ns, m.id)]
            np.testing.assert_allclose(handle.position, (m.pose.position.x, m.pose.position.y,
                                                         m.pose.position.z), atol=1e-9)
    finally:
        node.act("clear", None)
        ros_node.destroy_subscription(subscription)
    assert wait_for(lambda: not any(ns.endswith("/objects") for ns, _ in node.markers.handles),
                    30.0, client.spin), "the objects were not cleared"


def test_a_deleteall_and_the_same_markers_again_move_them_and_alone_removes_them(viewer):
    """As ~/collision_markers comes, 5 times a second: DELETEALL of the namespace, then its
    shapes. The shapes drawn are moved (the same handles), not removed and drawn again; a
    DELETEALL with nothing after it removes them."""
    node, _ = viewer
    layer = MarkerLayer(node.server, root="test_layer")

    def sphere(x):
        m = Marker(ns="caps", id=1, type=Marker.SPHERE, action=Marker.ADD)
        m.pose.orientation.w = 1.0
        m.pose.position.x = x
        m.scale.x = m.scale.y = m.scale.z = 0.1
        m.color.a = 1.0
        return m

    clear = Marker(ns="caps", action=Marker.DELETEALL)
    assert layer.apply([clear, sphere(0.1)]) == []
    first = layer.handles[("caps", 1)][1]
    assert layer.apply([clear, sphere(0.3)]) == []
    assert layer.handles[("caps", 1)][1] is first
    np.testing.assert_allclose(first.position, (0.3, 0.0, 0.0), rtol=0, atol=1e-12)
    assert layer.apply([clear]) == []
    assert ("caps", 1) not in layer.handles


def test_malformed_marker_and_urdf_are_logged_and_serving_goes_on(viewer, robot, sia, ros_node):
    node, _ = viewer
    spin = sia[1].spin
    bad = Marker(ns="test_bad", id=1, type=Marker.SPHERE, action=Marker.ADD)
    bad.pose.position.x = float("nan")
    bad.scale.x = bad.scale.y = bad.scale.z = 0.1
    good = Marker(ns="test_good", id=2, type=Marker.CUBE, action=Marker.ADD)
    good.pose.orientation.w = 1.0
    good.pose.position.z = 1.25
    good.scale.x = good.scale.y = good.scale.z = 0.05
    markers = ros_node.create_publisher(MarkerArray, f"{node.ik_name}/path_markers", 10)
    description = ros_node.create_publisher(
        String, f"{NAMESPACE}/robot_description",
        QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    shown_before = node.robot
    try:
        def drawn():
            markers.publish(MarkerArray(markers=[bad, good]))
            return ("test_good", 2) in node.markers.handles

        assert wait_for(drawn, 30.0, spin), "the good marker beside a bad one was not drawn"
        assert ("test_bad", 1) not in node.markers.handles
        assert any("test_bad/1" in text and "not finite" in text for text in node.problems)
        description.publish(String(data="<robot name='broken'><link name='a'/><joint"))
        assert wait_for(lambda: any("robot_description topic" in text
                                    for text in node.problems), 30.0, spin), node.problems
        assert node.robot is shown_before                 # the robot shown is unchanged
        assert serving(node)
        q = robot.mid + 0.1
        show(viewer, q, robot.joint_names, spin)           # and it still follows the state
        check_at_fk(node.robot, robot, q)
    finally:
        clear = Marker(action=Marker.DELETEALL, ns="test_good")
        markers.publish(MarkerArray(markers=[clear]))
        ros_node.destroy_publisher(markers)
        ros_node.destroy_publisher(description)


def answer_q(answer, robot) -> np.ndarray:
    """The answer's solution in the robot's joint order [rad]."""
    by_name = dict(zip(answer.solution.name, answer.solution.position))
    return np.array([by_name[name] for name in robot.joint_names])


def test_ghost_shown_at_the_answer_and_hidden_once_the_state_reaches_it(viewer, robot, sia):
    node, _ = viewer
    spin = sia[1].spin
    q_now = robot.mid + 0.25
    show(viewer, q_now, robot.joint_names, spin)
    target = robot.fk(robot.mid - np.linspace(-0.3, 0.3, robot.dof))
    answers = node.answers
    node.move_target(target)
    assert wait_for(lambda: node.answers > answers, 60.0, spin), "no ~/solve_ik answer"
    answer = node.last_answer
    assert answer.success, answer.message
    q = answer_q(answer, robot)
    reached = robot.fk(q)
    assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < POSITION_TOL
    assert rotation_angle(reached, target) < ANGLE_TOL
    assert np.max(np.abs(q - q_now)) > 10 * GHOST_MOVE          # the answer is elsewhere
    assert wait_for(lambda: node.ghost.visible and node.ghost.q is not None
                    and np.array_equal(node.ghost.q, q), 30.0, spin), "the ghost never showed"
    check_at_fk(node.ghost, robot, q)
    # the arm arrives at the answer: nothing left to show
    show(viewer, q, robot.joint_names, spin)
    assert wait_for(lambda: not node.ghost.visible, 30.0, spin), "the ghost stayed on the arm"
    # and leaves it again: the ghost is back, still at the answer
    show(viewer, q + 0.05, robot.joint_names, spin)
    assert wait_for(lambda: node.ghost.visible, 30.0, spin), "the ghost did not come back"
    check_at_fk(node.ghost, robot, q)


def test_quaternions_of_many_rotations_at_once_give_the_rotations_back():
    """wxyz_from_matrices (one numpy pass, as the redraw sends) against viser's quaternion ->
    matrix, over random rotations and the half turns where a small w must not be divided by."""
    rng = np.random.default_rng(3)
    q = rng.normal(size=(500, 4))
    q[:4] = np.eye(4)                                   # identity and the three half turns
    q[4] = (1e-9, 0.6, 0.8, 0.0)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    rotations = np.stack([matrix_from_wxyz(w)[:3, :3] for w in q])
    wxyz = wxyz_from_matrices(rotations)
    np.testing.assert_allclose(np.linalg.norm(wxyz, axis=1), 1.0, rtol=0, atol=1e-12)
    back = np.stack([matrix_from_wxyz(w)[:3, :3] for w in wxyz])
    np.testing.assert_allclose(back, rotations, rtol=0, atol=1e-12)


class FakeSolveClient:
    """A SolveIK client whose answers the test gives: it records every request and the most
    requests ever out at once (sent, not yet answered)."""

    def __init__(self):
        self.requests, self.most_out = [], 0

    def service_is_ready(self) -> bool:
        return True

    def call_async(self, request):
        from rclpy.task import Future
        future = Future()
        self.requests.append((request, future))
        self.most_out = max(self.most_out, sum(not f.done() for _, f in self.requests))
        return future

    def remove_pending_request(self, future) -> None:
        future.cancel()


def _target(x: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = (x, 0.1, 0.5)
    return pose


def test_at_most_one_solve_in_flight_and_the_last_pose_wanted_goes_next():
    client, answers = FakeSolveClient(), []
    requests = LatestSolve(client, lambda: "", answers.append, answers.append)
    for x in (0.1, 0.2, 0.3, 0.4):                 # a drag: four poses while the first is out
        requests.want(_target(x))
    assert len(client.requests) == 1 and client.most_out == 1
    assert client.requests[0][0].target.position.x == 0.1
    client.requests[0][1].set_result("first")       # answered: the last pose wanted goes out
    assert answers == ["first"]
    assert len(client.requests) == 2 and client.requests[1][0].target.position.x == 0.4
    client.requests[1][1].set_result("second")     # nothing else was wanted: nothing sent
    assert answers == ["first", "second"] and len(client.requests) == 2
    assert client.most_out == 1


# ------------------------------------------------------------------ in a browser


@pytest.fixture(scope="module")
def page(viewer):
    if CHROMIUM is None:
        pytest.skip("Debian's chromium is not installed (.ci/run installs it)")
    sync_api = pytest.importorskip("playwright.sync_api")
    node, _ = viewer
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, headless=True,
                                             args=CHROMIUM_ARGS)
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(node.url)
        page.wait_for_selector("canvas", timeout=60_000)
        yield page
        browser.close()


def _screenshot(page) -> np.ndarray:
    import io

    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB"), dtype=int)


def settled(page, spin, tries: int = 40) -> np.ndarray:
    """A screenshot equal to the one before it (the page has drawn what it was sent);
    bounded."""
    before = _screenshot(page)
    for _ in range(tries):
        wait_for(lambda: False, 0.25, spin)
        now = _screenshot(page)
        if np.array_equal(now, before):
            return now
        before = now
    raise AssertionError("the page never settled")


def aim_camera(node, spin) -> None:
    assert wait_for(lambda: len(node.server.get_clients()) > 0, 60.0, spin), "no client"
    for client in node.server.get_clients().values():
        client.camera.up_direction = (0.0, 0.0, 1.0)
        client.camera.position = (2.0, -1.4, 1.3)
        client.camera.look_at = (0.2, 0.0, 0.7)


def changed(a, b) -> np.ndarray:
    return np.abs(a - b).sum(axis=2) > 30


def test_page_renders_and_follows_the_state_and_the_gizmo(viewer, page, robot, sia):
    node, _ = viewer
    spin = sia[1].spin
    q1 = robot.mid + 0.2
    show(viewer, q1, robot.joint_names, spin)
    aim_camera(node, spin)
    first = settled(page, spin)
    # not blank: the WebGL canvas has drawn the grid and the arm in many colours
    canvas = first[:, : VIEWPORT["width"] * 2 // 3]       # left of the GUI panel
    assert len(np.unique(canvas.reshape(-1, 3), axis=0)) > 50
    assert (canvas.sum(axis=2) < 600).mean() > 0.01       # not all near-white

    # a new joint state: the picture changes where the arm is (the middle of the view)
    q2 = robot.mid + np.array([0.9, -0.5, 0.0, 0.8, 0.0, 0.5, 0.0])[: robot.dof]
    show(viewer, q2, robot.joint_names, spin)
    second = settled(page, spin)
    diff = changed(first, second)
    height, width = diff.shape
    middle = diff[height // 6: 5 * height // 6, width // 6: 2 * width // 3]
    assert middle.mean() > 0.002, f"only {middle.mean():.4%} of the arm's region changed"
    check_at_fk(node.robot, robot, q2)

    # a gizmo move -> ~/solve_ik -> the ghost at the answer, which our FK puts at the target
    target = robot.fk(robot.mid + np.linspace(-0.4, 0.4, robot.dof))
    answers = node.answers
    node.move_target(target)
    assert wait_for(lambda: node.answers > answers, 60.0, spin), "no ~/solve_ik answer"
    answer = node.last_answer
    assert answer.success, answer.message
    q = np.array([dict(zip(answer.solution.name, answer.solution.position))[name]
                  for name in robot.joint_names])
    reached = robot.fk(q)
    assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < POSITION_TOL
    assert rotation_angle(reached, target) < ANGLE_TOL
    assert wait_for(lambda: node.ghost.q is not None and np.allclose(node.ghost.q, q, atol=0),
                    30.0, spin)
    check_at_fk(node.ghost, robot, q)
    assert node.ghost.visible                              # it differs from q2
    third = settled(page, spin)
    assert changed(second, third).mean() > 0.001, "the ghost did not show up on the page"


def test_launch_file_starts_the_viewer_with_viewer_true(monkeypatch):
    """launch/pso_ik.launch.py viewer:=true viewer_port:=8090 namespace:=right: the viewer node
    in the namespace, on the robot file the pso_ik node gets, at that port; none without."""
    import importlib.util
    import sys
    from pathlib import Path
    from types import SimpleNamespace

    from launch import LaunchContext

    monkeypatch.setenv("AMENT_PREFIX_PATH", sys.prefix)      # the venv: a ROS prefix
    path = Path(__file__).resolve().parents[2] / "launch" / "pso_ik.launch.py"
    spec = importlib.util.spec_from_file_location("pso_ik_launch_viewer", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    # the Node actions as the launch file makes them: their arguments, recorded
    monkeypatch.setattr(module, "Node", lambda **kwargs: SimpleNamespace(**kwargs))
    context = LaunchContext()
    context.launch_configurations.update(
        robot="sia20d", namespace="right", state_publisher="false", rviz="false",
        controller="mock", controller_action="joint_trajectory_controller/"
        "follow_joint_trajectory", joint_states="joint_states", execute="false",
        viewer="true", viewer_port="8090")
    viewers = [a for a in module._launch_setup(context)
               if getattr(a, "executable", None) == "pso_ik_viewer"]
    assert len(viewers) == 1
    viewer = viewers[0]
    assert viewer.package == "pso_ik_ros" and viewer.namespace == "right"
    (given,) = viewer.parameters
    assert given["port"] == 8090 and given["ik_node"] == "pso_ik"
    assert given["robot_config"].endswith("sia20d.yaml")
    context.launch_configurations["viewer"] = "false"
    assert not [a for a in module._launch_setup(context)
                if getattr(a, "executable", None) == "pso_ik_viewer"]
