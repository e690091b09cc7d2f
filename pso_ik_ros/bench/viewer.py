"""pso-ik-bench viewer: what the browser viewer (pso_ik_viewer) costs, in one run over real DDS.

A pso_ik node (SIA20D) in its own process; ``~/solve_ik`` round trips measured from a client in
this process, first with no viewer, then with a pso_ik_viewer process attached and one headless
Chromium (Debian's, through playwright) showing its page, while this process publishes the arm's
``joint_states`` at 100 Hz (a slow sine on every joint). The viewer's CPU (user + system time
over the window / wall time) and resident memory are read from /proc through psutil.
``--figure PATH`` also writes the page's screenshot with a square planned by ``~/plan_path`` and
a box on ``~/collision_objects`` (docs/figures/viewer.png).

    pso-ik-bench viewer [--seconds 20] [--requests 200] [--output docs/viewer.md]
                        [--figure docs/figures/viewer.png]
"""
from __future__ import annotations

import argparse
import os
import shutil
import socket
import sys
import tempfile
import threading
import time

import numpy as np

RATE = 100.0                      # [Hz] joint_states while the viewer is measured
VIEWPORT = {"width": 1200, "height": 800}
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _latencies(node, client, request, count: int, spin) -> np.ndarray:
    """``count`` sequential round trips of ``request`` [s]."""
    times = []
    for _ in range(count):
        start = time.perf_counter()
        future = client.call_async(request)
        while not future.done():
            spin()
        times.append(time.perf_counter() - start)
    return np.array(times)


def _row(name: str, t: np.ndarray) -> str:
    ms = 1e3 * t
    return (f"| {name} | {len(t)} | {np.median(ms):.2f} | {np.percentile(ms, 90):.2f} | "
            f"{np.percentile(ms, 99):.2f} | {ms.max():.2f} |")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso-ik-bench viewer",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0,
                        help="joint_states at 100 Hz for this long with the viewer [s]")
    parser.add_argument("--requests", type=int, default=200, help="solve_ik calls per phase")
    parser.add_argument("--output", help="write the Markdown page here (else stdout)")
    parser.add_argument("--figure", help="write the page's screenshot (PNG) here")
    args = parser.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(30 + os.getpid() % 70))
    import psutil
    import rclpy
    from sensor_msgs.msg import JointState
    from shape_msgs.msg import SolidPrimitive

    from pso_ik_interfaces.msg import CollisionObject
    from pso_ik_interfaces.srv import PlanPath, SolveIK

    from ..conversions import matrix_to_pose, path_message
    from ..core import load_robot, square_path
    from ..launching import (ChildProcess, NodeProcess, answered_once, refused_solve_request,
                             ros_environment, wait_for)

    chromium = shutil.which("chromium")
    if chromium is None:
        print("pso-ik-bench viewer: Debian's chromium is not installed", file=sys.stderr)
        return 1
    from playwright.sync_api import sync_playwright

    robot = load_robot("sia20d")
    logs = tempfile.mkdtemp(prefix="pso_ik_viewer_bench_")
    rclpy.init()
    node = rclpy.create_node("pso_ik_viewer_bench")

    def spin():
        rclpy.spin_once(node, timeout_sec=0.01)

    ik = NodeProcess(["-r", "__node:=pso_ik", "-p", "rng_seed:=5"], env=ros_environment(),
                     log_path=os.path.join(logs, "node.log"))
    viewer = None
    lines = []
    try:
        solve = node.create_client(SolveIK, "/pso_ik/solve_ik")
        assert wait_for(solve.service_is_ready, 300.0, spin), ik.log()
        assert answered_once(solve, refused_solve_request, spin)
        home = robot.home if robot.home is not None else robot.mid
        request = SolveIK.Request(target=matrix_to_pose(robot.fk(home)), seed=list(home))
        _latencies(node, solve, request, 20, spin)                  # warm
        without = _latencies(node, solve, request, args.requests, spin)

        port = _free_port()
        viewer = ChildProcess("pso_ik_ros.viewer", ["--ros-args", "-p", f"port:={port}",
                                                    "-p", "robot_config:=sia20d"],
                              env=ros_environment(), log_path=os.path.join(logs, "viewer.log"))
        publisher = node.create_publisher(JointState, "/joint_states", 10)
        stop = threading.Event()
        phase = {"t": 0.0}

        def publish():                      # 100 Hz, on its own thread and clock
            period, next_time = 1.0 / RATE, time.monotonic()
            while not stop.is_set():
                phase["t"] += 1.0 / RATE
                q = home + 0.4 * np.sin(0.5 * phase["t"] + np.arange(robot.dof))
                publisher.publish(JointState(name=robot.joint_names,
                                             position=[float(v) for v in q]))
                next_time += period
                time.sleep(max(0.0, next_time - time.monotonic()))

        process = psutil.Process(viewer.process.pid)
        url = f"http://localhost:{port}"
        assert wait_for(lambda: _serves(url), 120.0, spin), viewer.log()
        publisher_thread = threading.Thread(target=publish, daemon=True)
        publisher_thread.start()
        wait_for(lambda: False, 2.0, spin)                          # settle
        no_browser = _latencies(node, solve, request, args.requests, spin)
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=chromium, headless=True,
                                                 args=CHROMIUM_ARGS)
            page = browser.new_page(viewport=VIEWPORT)
            page.goto(url)
            page.wait_for_selector("canvas", timeout=60_000)
            wait_for(lambda: False, 2.0, spin)                      # settle
            cpu0, wall0 = process.cpu_times(), time.monotonic()
            rss = []
            with_viewer = _latencies(node, solve, request, args.requests, spin)
            while time.monotonic() - wall0 < args.seconds:
                rss.append(process.memory_info().rss)
                wait_for(lambda: False, 0.5, spin)
            cpu1, wall1 = process.cpu_times(), time.monotonic()
            stop.set()
            publisher_thread.join()
            cpu = (cpu1.user + cpu1.system - cpu0.user - cpu0.system) / (wall1 - wall0)
            if args.figure:
                _figure(node, robot, page, args.figure, spin, publisher, home,
                        PlanPath, CollisionObject, SolidPrimitive, path_message, matrix_to_pose,
                        square_path, wait_for)
            browser.close()
        lines = [
            "# The browser viewer's cost", "",
            "Generated by `pso-ik-bench viewer"
            + (f" --seconds {args.seconds:g}" if args.seconds != 20.0 else "")
            + (f" --requests {args.requests}" if args.requests != 200 else "")
            + (f" --output {args.output}" if args.output else "")
            + (f" --figure {args.figure}" if args.figure else "") + "` "
            "(pso_ik_ros/bench/viewer.py): a pso_ik node (SIA20D), a pso_ik_viewer process with "
            "one headless Chromium (swiftshader) on its page, joint_states at "
            f"{RATE:g} Hz from the bench; on this machine (2 cores shared with the node, the "
            "browser and the bench).", "",
            "The viewer redraws at most 30 times a second whatever the joint_states rate; the "
            "browser renders WebGL in software here (swiftshader), so on these 2 cores the "
            "third row's latency includes the browser's rendering competing with the node.", "",
            "## The viewer process", "",
            "| measured over | CPU (one core = 100 %) | resident memory, median | max |",
            "| --- | --- | --- | --- |",
            f"| {wall1 - wall0:.1f} s at {RATE:g} Hz | {100 * cpu:.1f} % | "
            f"{np.median(rss) / 2**20:.0f} MiB | {max(rss) / 2**20:.0f} MiB |", "",
            "## ~/solve_ik round trips (home pose from the home seed), without and with the "
            "viewer", "",
            "| phase | requests | median [ms] | p90 [ms] | p99 [ms] | max [ms] |",
            "| --- | --- | --- | --- | --- | --- |",
            _row("no viewer", without),
            _row("viewer, no browser, joint_states at 100 Hz", no_browser),
            _row("viewer + browser, joint_states at 100 Hz", with_viewer), "",
        ]
    finally:
        if viewer is not None:
            viewer.stop()
        ik.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    text = "\n".join(lines)
    if args.output:
        with open(args.output, "w") as f:
            f.write(text)
    print(text)
    return 0


def _serves(url: str) -> bool:
    import urllib.request
    try:
        with urllib.request.urlopen(url, timeout=2) as answer:
            return answer.status == 200
    except OSError:
        return False


def _figure(node, robot, page, path, spin, publisher, home, PlanPath, CollisionObject,
            SolidPrimitive, path_message, matrix_to_pose, square_path, wait_for):
    """The page with the arm at home, the square planned from there and a box beside it."""
    from sensor_msgs.msg import JointState

    start = robot.fk(home)
    for _ in range(20):
        publisher.publish(JointState(name=robot.joint_names, position=[float(v) for v in home]))
        wait_for(lambda: False, 0.05, spin)
    objects = node.create_publisher(CollisionObject, "/pso_ik/collision_objects", 10)
    box = np.eye(4)
    box[:3, 3] = start[:3, 3] + np.array([0.05, -0.3, -0.25])
    wait_for(lambda: objects.get_subscription_count() > 0, 10.0, spin)
    objects.publish(CollisionObject(
        id="box", operation=CollisionObject.ADD, primitive_poses=[matrix_to_pose(box)],
        primitives=[SolidPrimitive(type=SolidPrimitive.BOX, dimensions=[0.15, 0.15, 0.15])]))
    plan = node.create_client(PlanPath, "/pso_ik/plan_path")
    assert wait_for(plan.service_is_ready, 30.0, spin)
    future = plan.call_async(PlanPath.Request(path=path_message(square_path(start), ""),
                                              seed=list(home)))
    assert wait_for(future.done, 300.0, spin)
    for _ in range(60):         # the node's capsules follow joint_states only while fresh
        publisher.publish(JointState(name=robot.joint_names, position=[float(v) for v in home]))
        wait_for(lambda: False, 0.05, spin)
    page.mouse.move(10, 10)
    page.screenshot(path=path)
