"""~/plan_path over real DDS: the ~/path_markers of each call arrive, equal to what
:func:`pso_ik_ros.markers.path_markers` gives for the requested poses and our own FK of the
answered trajectory, and the node published them after it had sent the answer (its debug log,
written by the one thread that does both, says so in order for every call)."""
import numpy as np
import pytest
from visualization_msgs.msg import MarkerArray

from pso_ik_interfaces.srv import PlanPath
from pso_ik_ros.conversions import path_message, poses_to_matrices
from pso_ik_ros.core import square_path
from pso_ik_ros.launching import wait_for
from pso_ik_ros.markers import path_markers
from pso_ik_ros.path_pipeline import AfterAnswer

from checks import SIA, path_points

NAME = "pso_ik_after_answer"
ANSWERED = "plan_path: answered"
PUBLISHED = "path markers published"


@pytest.fixture(scope="module")
def node(ros_node, start_node):
    process, client = start_node(NAME, "-p", "rng_seed:=5", "--log-level", f"{NAME}:=debug")
    plan = ros_node.create_client(PlanPath, f"/{NAME}/plan_path")
    received = []
    subscription = ros_node.create_subscription(MarkerArray, f"/{NAME}/path_markers",
                                                received.append, 10)
    assert wait_for(plan.service_is_ready, 30.0, client.spin), "no ~/plan_path"
    assert wait_for(lambda: subscription.get_publisher_count() > 0, 30.0, client.spin)
    yield process, client, plan, received
    ros_node.destroy_subscription(subscription)


def order_in_log(process):
    """The node's ANSWERED and PUBLISHED lines, in the order it wrote them."""
    return [word for line in process.log().splitlines()
            for word in (ANSWERED, PUBLISHED) if word in line]


def assert_markers_equal(array, expected):
    assert [(m.id, m.type, m.action, m.ns) for m in array.markers] == \
        [(m.id, m.type, m.action, m.ns) for m in expected.markers]
    for mine, theirs in zip(array.markers, expected.markers):
        assert mine.header == theirs.header and mine.colors == theirs.colors
        assert (mine.scale, mine.color, mine.pose) == (theirs.scale, theirs.color, theirs.pose)
        assert len(mine.points) == len(theirs.points)
        np.testing.assert_allclose(np.reshape([(p.x, p.y, p.z) for p in mine.points], (-1, 3)),
                                   np.reshape([(p.x, p.y, p.z) for p in theirs.points], (-1, 3)),
                                   atol=1e-9)


def test_plan_path_markers_arrive_after_each_answer_and_show_it(node):
    process, client, plan, received = node
    square = square_path(SIA.fk(SIA.home), side=0.25, points_per_side=25,
                         normal=(1.0, 0.0, 0.0), first_direction=(0.0, 1.0, 0.0))
    out_of_reach = square.copy()
    out_of_reach[60:, :3, 3] += (5.0, 0.0, 0.0)           # 5 m away: the last 40 are not solved
    calls = [(square, len(square)), (out_of_reach, 60), (square[:30], 30)]
    for i, (targets, solved) in enumerate(calls):
        before = len(received)
        path = path_message(targets, "base_link")
        future = plan.call_async(PlanPath.Request(path=path, seed=SIA.home.tolist()))
        assert wait_for(future.done, 60.0, client.spin), "no answer from ~/plan_path"
        response = future.result()
        assert response.status.solved == solved and response.status.published, \
            response.status.message
        assert wait_for(lambda: len(received) > before, 30.0, client.spin), \
            "no MarkerArray after the answer"
        # the node's own targets: the Path's poses as it reads them
        requested = poses_to_matrices([p.pose for p in path.poses])
        reached = SIA.fk(path_points(response.trajectory, solved))      # our FK of the answer
        assert_markers_equal(received[before], path_markers(
            requested, reached, np.arange(len(targets)) < solved, SIA.base_frame))
        assert wait_for(lambda: len(order_in_log(process)) >= 2 * (i + 1), 10.0, client.spin)
    assert order_in_log(process) == [ANSWERED, PUBLISHED] * len(calls), process.log()


class Log:
    def __init__(self):
        self.errors = []

    def error(self, text):
        self.errors.append(text)


def test_after_answer_runs_each_job_once_in_order_and_logs_a_failure():
    log, ran = Log(), []

    def fails():
        ran.append("fails")
        raise RuntimeError("publisher gone")

    later = AfterAnswer(log)
    later.add("first", lambda: ran.append("first"))
    later.add("path markers", fails)
    later.add("last", lambda: ran.append("last"))
    later.run()                                   # does not raise
    later.run()                                   # nothing left: each job once
    assert ran == ["first", "fails", "last"]
    assert log.errors == ["path markers failed: RuntimeError('publisher gone')"]
