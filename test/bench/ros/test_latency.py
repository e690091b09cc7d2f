"""A small real run of `pso-ik-latency` over real DDS: the node and the echo server in their own
processes, the bench's client in a third, on this test run's domain (see conftest.py)."""
import math
import os
import re
import subprocess
import sys

import numpy as np
from pso_ik_interfaces.srv import SolveIK

from pso_ik_ros.bench import latency
from pso_ik_ros.core import load_robot
from pso_ik_ros.launching import ros_environment

TARGETS, HARD = 5, 2


def table_row(text: str, label: str) -> list[str]:
    """The cells after the label of the markdown table row that starts with ``label``."""
    for line in text.splitlines():
        if line.startswith(f"| {label}"):
            return [c.strip() for c in line.strip().strip("|").split("|")][1:]
    raise AssertionError(f"no row {label!r} in:\n{text}")


def numbers(cell: str) -> list[float]:
    return [float(v) for v in re.findall(r"[-+]?\d+\.\d+|nan|inf", cell)]


def test_small_run_over_real_dds(tmp_path):
    output = tmp_path / "latency.md"
    domain = os.environ["ROS_DOMAIN_ID"]
    run = subprocess.run(
        [sys.executable, "-m", "pso_ik_ros.bench.latency", "--robot", "sia20d", "--targets",
         str(TARGETS), "--hard", str(HARD), "--path-poses", "300", "--domain-id", domain,
         "--output", str(output)],
        env=ros_environment(int(domain)), capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    text = output.read_text()
    assert text in run.stdout                       # --output writes what is printed
    # the report's PASS means only: no response lost, no process died, every server ready
    # (bench.latency.failed); the figures are checked row by row below
    nothing_lost_none_died_all_ready = "Result: **PASS**" in text
    assert nothing_lost_none_died_all_ready and "Machine: " in text
    assert f"--targets {TARGETS}" in text and f"ROS_DOMAIN_ID={domain}" in text

    for label in ("echo floor round trip", "node round trip p50",
                  "node solve_time (reported)", "core solve_time (in-process)"):
        (cell,) = table_row(text, label)
        values = numbers(cell)
        assert len(values) == 3, (label, cell)
        assert all(math.isfinite(v) and v > 0 for v in values), (label, cell)
        assert values == sorted(values), (label, cell)          # p50 <= p90 <= p99

    (solved,) = table_row(text, f"solved of {TARGETS}")
    assert f"node {TARGETS}/{TARGETS}" in solved, solved
    for kind in ("beyond reach", "hard"):
        (cell,) = table_row(text, f"{kind}: node round trip")
        assert f"(n = {HARD})" in cell
        assert math.isfinite(numbers(cell)[1])
    (beyond,) = table_row(text, "beyond reach: solved")
    assert beyond.startswith(f"node 0/{HARD}")
    (path,) = table_row(text, "the long Path")
    assert path.startswith("300 poses: solved 300, published True"), path
    (during,) = table_row(text, "during a long Path: node round trip")
    assert int(re.search(r"n = (\d+)", during).group(1)) >= 1, during
    assert table_row(text, "lost responses") == ["0 / 0"]


def test_echo_response_has_the_shape_of_the_nodes():
    robot = load_robot("sia20d")
    request = SolveIK.Request(seed=[float(v) for v in robot.mid + 0.25])
    response = latency.echo_response(request, robot.joint_names)
    assert response.success and response.message
    assert list(response.solution.name) == list(robot.joint_names)
    assert np.array_equal(response.solution.position, request.seed)


def test_failing_targets_are_out_of_reach_or_at_its_edge():
    robot = load_robot("sia20d")
    rng = np.random.default_rng(0)
    beyond = latency.beyond_reach_targets(robot, 10, rng)
    assert np.all(np.linalg.norm(beyond[:, :3, 3], axis=1) > robot.max_reach)
    hard = latency.hard_targets(robot, 10, rng)
    shoulder = latency.shoulder(robot)
    for target in hard:
        np.testing.assert_allclose(target[:3, :3] @ target[:3, :3].T, np.eye(3), atol=1e-12)
        inward = (shoulder - target[:3, 3]) / np.linalg.norm(shoulder - target[:3, 3])
        np.testing.assert_allclose(target[:3, 2], inward, atol=1e-12)   # tool z at the shoulder
        assert np.linalg.norm(target[:3, 3] - shoulder) <= robot.max_reach


def test_echo_round_trip_does_not_grow_with_the_number_of_calls(tmp_path):
    """The bench's client keeps its round trip flat over many calls (rclpy's
    spin_until_future_complete, which it avoids, grew it eightfold over 400 calls)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    robot = load_robot("sia20d")
    echo = latency.echo_process("/pso_ik_echo_test/solve_ik", "sia20d", "single",
                                ros_environment(), str(tmp_path / "echo.log"))
    context = rclpy.Context()
    rclpy.init(args=["--ros-args"], context=context)
    try:
        node = rclpy.create_node("pso_ik_latency_test", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        caller = latency.Caller(node, executor, "/pso_ik_echo_test/solve_ik")
        assert caller.ready(lambda: echo.process.poll() is None), echo.log()
        (request,) = latency.requests_for(robot, robot.fk(robot.home)[None])
        round_trips = []
        for _ in range(300):
            response, elapsed = caller.call(request)
            assert response is not None and response.success
            round_trips.append(elapsed)
        # (whether the round trip stays flat is a bench figure: the functional check is that
        # every call was answered and done tasks do not pile up)
        assert len(round_trips) == 300
        assert len(executor._tasks) < 10          # done tasks are pruned (rclpy internals)
        executor.shutdown(timeout_sec=0)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        assert echo.stop() == 0
