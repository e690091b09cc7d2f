"""Small runs of the stress benches (pso_ik_ros.bench.stress) over real DDS, and the checks
they rely on: the same seeded generators as `pso-ik-stress fuzz / load / memory`, a few
hundred inputs."""
import math

import numpy as np
from pso_ik_interfaces.srv import SolveIK

from pso_ik_ros.bench import stress
from pso_ik_ros.conversions import path_message
from pso_ik_ros.core import load_robot

SIA = load_robot("sia20d")


def assert_clean(report):
    assert not report.failed, report.text()
    assert report.counts.get("crashes") == 0 and report.counts.get("wrong") == 0
    assert report.counts.get("lost") == 0


# ---------------------------------------------------------------- generators and checks (no node)


def test_generators_repeat_with_their_seed_and_cover_every_kind():
    def draw(seed):
        rng = np.random.default_rng(seed)
        fuzzer = stress.RequestFuzzer(SIA, stress.FUZZ_SETTINGS, rng)
        return [fuzzer.request() for _ in range(400)]

    def key(requests):      # repr: NaN != NaN
        return [repr((r.category, r.position, r.orientation, r.seed)) for r in requests]

    a, b, c = draw(3), draw(3), draw(4)
    assert key(a) == key(b) and key(a) != key(c)
    assert {r.category for r in a} == set(stress.RequestFuzzer.CATEGORIES)
    refusals = {r.refusal.split(":")[0] for r in a if r.refusal}
    assert refusals == {"target", "seed"}
    assert sum(r.refusal is None for r in a) > 100
    seeds = {len(r.seed) for r in a}
    assert 0 in seeds and 7 in seeds and max(seeds) >= 15
    values = [v for r in a for v in (*r.position, *r.orientation, *r.seed)]
    assert any(math.isnan(v) for v in values) and any(math.isinf(v) for v in values)
    assert any(v != 0 and abs(v) < 2.3e-308 for v in values)          # subnormals
    assert any(abs(v) >= 1e308 and math.isfinite(v) for v in values)

    pather = stress.PathFuzzer(SIA, stress.FUZZ_SETTINGS, np.random.default_rng(0))
    cases = [pather.path(malformed=i % 5 != 4) for i in range(200)]
    assert {c.category for c in cases} == set(stress.PathFuzzer.MALFORMED
                                              + stress.PathFuzzer.VALID)
    assert {c.refusal for c in cases} == {None, "frame", "empty", "too long", "non-finite pose",
                                          "quaternion", "pose frame"}


def test_expected_refusals_follow_the_documented_contract():
    ok = ((0.5, 0.0, 0.8), (0.0, 0.0, 0.0, 1.0))
    def refusal(position, orientation, seed=()):
        return stress.request_refusal(SIA, stress.FUZZ_SETTINGS, position, orientation, seed)

    assert refusal(*ok) is None
    assert refusal((math.nan, 0, 0), ok[1]).startswith("target")
    assert refusal(ok[0], (0.0, 0.0, 0.0, 0.0)) == "target: zero quaternion"
    assert refusal(ok[0], (0.0, 0.0, 0.0, 1.049)) is None                 # normalised
    assert refusal(ok[0], (0.0, 0.0, 0.0, 1.051)).startswith("target")
    assert refusal(ok[0], (0.0, 0.0, 0.0, 1e308)).startswith("target")  # norm overflows
    assert refusal((1e308, 0, 0), ok[1]) is None                         # finite: out of reach
    assert refusal(*ok, list(SIA.upper)) is None                         # on the limits
    assert refusal(*ok, list(SIA.upper + 1e-6)).startswith("seed")
    assert refusal(*ok, [0.0] * 6).startswith("seed")
    assert refusal(*ok, [0.0] * 6 + [math.inf]).startswith("seed")


def fake_response(success, message, q=None, position_error=0.0, orientation_error=0.0):
    response = SolveIK.Response(success=success, message=message,
                                position_error=position_error,
                                orientation_error=orientation_error, solve_time=0.01)
    if q is not None:
        response.solution.name = list(SIA.joint_names)
        response.solution.position = [float(v) for v in q]
    return response


def test_the_response_check_catches_wrong_answers():
    fuzzer = stress.RequestFuzzer(SIA, stress.FUZZ_SETTINGS, np.random.default_rng(0))
    q = np.radians([20, 30, -10, 60, 15, -40, 5])
    target = SIA.fk(q)
    request = fuzzer.make("reachable", target[:3, 3], stress.quaternion_xyzw(target), [])
    def check(response, request=request):
        return stress.check_response(SIA, stress.FUZZ_SETTINGS, request, response)

    from pso_ik_ros.core import pose_errors
    p, a = (float(v) for v in pose_errors(target, SIA.fk(q)))
    assert check(fake_response(True, "solved", q, p, a)) == []
    assert check(fake_response(True, "solved", q + 0.01, p, a))           # misses the target
    assert check(fake_response(True, "solved", q, p + 1e-3, a))           # reported != FK
    assert check(fake_response(False, "", q + 0.1, 0.0, 0.0))             # empty message
    assert check(fake_response(False, "not solved", q, p, a))             # joints do solve it
    assert check(fake_response(True, "solved"))                           # no joints
    outside = q.copy()
    outside[3] = 3.0
    assert check(fake_response(False, "not solved", outside, 1.0, 1.0))   # outside the limits
    assert check(fake_response(False, "internal error: boom"))
    bad = fuzzer.make("seed", target[:3, 3], stress.quaternion_xyzw(target), [0.0] * 3)
    def check_bad(response):
        return check(response, bad)

    assert check_bad(fake_response(False, "refused: seed has 3 values")) == []
    assert check_bad(fake_response(False, "not solved"))                  # not "refused"
    assert check_bad(fake_response(True, "refused: seed has 3 values", q, p, a))


def test_the_path_check_catches_wrong_answers():
    from pso_ik_interfaces.msg import PathStatus
    from trajectory_msgs.msg import JointTrajectory
    msg = path_message(SIA.fk(SIA.home)[None].repeat(3, axis=0), "world")
    case = stress.PathCase("wrong_frame", msg, None, stress.path_refusal(SIA, stress.FUZZ_SETTINGS,
                                                                         msg))
    assert case.refusal == "frame"
    status = PathStatus(poses=3, first_failed_index=-1, message="refused: header.frame_id")
    assert stress.check_path(SIA, stress.FUZZ_SETTINGS, case, status, None) == []
    assert stress.check_path(SIA, stress.FUZZ_SETTINGS, case, status, JointTrajectory())
    status.published = True
    assert stress.check_path(SIA, stress.FUZZ_SETTINGS, case, status, None)


# ---------------------------------------------------------------- small runs against the node


def test_small_fuzz_run_leaves_the_node_alive_with_no_wrong_answer(ros_node, start_node):
    name = "pso_ik_stress_fuzz"
    process, _ = start_node(name, *stress.FUZZ_SETTINGS.parameters())
    report = stress.run_fuzz(ros_node, f"/{name}", process, stress.FUZZ_SETTINGS,
                             requests=300, paths=30, seed=1)
    assert_clean(report)
    v = report.values
    assert v["sent"] == v["answered"] == 300
    assert v["paths_sent"] == v["statuses"] == 33 and v["malformed_sent"] == 30
    assert set(v["categories"]) == set(stress.RequestFuzzer.CATEGORIES)
    assert process.process.poll() is None


def test_small_load_run_matches_every_answer_to_its_request(ros_node, start_node):
    name = "pso_ik_stress_load"
    process, _ = start_node(name, *stress.LOAD_SETTINGS.parameters())
    report = stress.run_load(ros_node, f"/{name}", process, stress.LOAD_SETTINGS, clients=2,
                             requests=25, path_poses=600, seed=2)
    assert_clean(report)
    for phase in ("phase1", "phase2"):
        assert report.values[phase]["sent"] == report.values[phase]["answered"] == 50
    long_path = report.values["long_path"]
    assert long_path["published"] and long_path["solved"] == long_path["poses"] == 600
    assert long_path["problems"] == []


def test_small_memory_run_reads_the_node_rss(ros_node, start_node):
    name = "pso_ik_stress_memory"
    process, _ = start_node(name, *stress.MEMORY_SETTINGS.parameters())
    report = stress.run_memory(ros_node, f"/{name}", process, stress.MEMORY_SETTINGS,
                               solves=200, warmup=50, seed=3, max_growth_mib=20.0)
    assert_clean(report)
    v = report.values
    assert v["answered"] == 200 and v["solved"] >= 190
    assert 10_000 < v["rss_before_kib"] < 2_000_000 and v["rss_after_kib"] > 0


def test_pose_stamps_spanning_more_than_int32_seconds_never_publish_negative_times(ros_node,
                                                                                 start_node):
    # The stamps span 2^32 - 1 s, more than a Duration's int32 seconds: the node warns and
    # times the trajectory by the joint limits instead (node._times); it must publish it.
    from builtin_interfaces.msg import Time
    from pso_ik_ros.core import line_path
    name = "pso_ik_stress_stamps"
    process, client = start_node(name, *stress.FUZZ_SETTINGS.parameters())
    targets = line_path(SIA.fk(SIA.home), length=0.01, points=2)
    msg = path_message(targets, "base_link")
    msg.poses[0].header.stamp = Time(sec=-2 ** 31, nanosec=0)
    msg.poses[1].header.stamp = Time(sec=2 ** 31 - 1, nanosec=0)
    status, trajectory = client.send_path(msg, timeout=60.0)
    assert status.published, status.message
    assert trajectory is not None and len(trajectory.points) >= 3       # the start, 2 poses
    times = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec
                      for p in trajectory.points])
    assert all(p.time_from_start.sec >= 0 for p in trajectory.points), times
    assert np.all(times >= 0) and np.all(np.diff(times) > 0), times
    assert times[-1] < 60.0, times          # timed by the limits, not by the 2^32 s stamps
    assert "from the pose stamps" not in status.message and "limits" in status.message, \
        status.message
    expected = "beyond what a Duration holds; timed by the limits instead"
    from pso_ik_ros.launching import wait_for
    assert wait_for(lambda: expected in process.log(), 10.0), process.log()
    assert process.process.poll() is None
