"""pso-ik-bench viewer: what the browser viewer (pso_ik_viewer) costs, in one run over real DDS.

A pso_ik node (SIA20D) in its own process; this process publishes the arm's ``joint_states`` at
100 Hz (a slow sine on every joint) for the whole run, so the node (which subscribes to them
too) has the same input in every phase, and sends ``~/solve_ik`` requests at a steady rate and
times their round trips. Phases, interleaved in ``--alternations`` rounds so that a drift of
the machine falls on all of them: **no viewer** (no viewer process), **viewer** (a pso_ik_viewer
process on the same joint_states, no page open), **viewer + browser** (one headless Chromium,
Debian's through playwright, on its page; software WebGL: swiftshader). The viewer's CPU (user +
system time over the phase / wall time) and resident memory, and the browser's CPU (all its
processes), are read from /proc through psutil. ``--figure PATH`` also writes the page's
screenshot with a square planned by ``~/plan_path`` and a box on ``~/collision_objects``.

    pso-ik-bench viewer [--alternations 4] [--seconds 6] [--rate 20] [--output docs/viewer.md]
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

RATE = 100.0                      # [Hz] joint_states, in every phase
VIEWPORT = {"width": 1200, "height": 800}
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"]
PHASES = ("no viewer", "viewer, no browser", "viewer + browser")
SETTLE = 2.0                      # [s] after a viewer or a page comes up, before measuring


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _paced_latencies(client, request, seconds: float, rate: float, spin) -> list[float]:
    """Round trips [s] of ``request``, one started every 1/``rate`` s (or when the last
    returns, if later) for ``seconds``."""
    times, start = [], time.monotonic()
    next_time = start
    while time.monotonic() - start < seconds:
        while time.monotonic() < next_time:
            spin()
        sent = time.perf_counter()
        future = client.call_async(request)
        while not future.done():
            spin()
        times.append(time.perf_counter() - sent)
        next_time += 1.0 / rate
    return times


def _cpu_seconds(processes) -> float:
    total = 0.0
    for process in processes:
        try:
            times = process.cpu_times()
            total += times.user + times.system
        except Exception:  # noqa: BLE001 - a process that ended counts no more
            pass
    return total


def _browser_processes(psutil) -> list:
    """This process's descendants that are Chromium (playwright's driver is not counted)."""
    return [p for p in psutil.Process().children(recursive=True)
            if "chrom" in p.name().lower()]


def _row(name: str, t, base) -> str:
    ms = 1e3 * np.asarray(t)
    ratio = np.median(t) / np.median(base)
    return (f"| {name} | {len(ms)} | {np.median(ms):.2f} | {ratio:.2f} | "
            f"{np.percentile(ms, 90):.2f} | {np.percentile(ms, 99):.2f} | {ms.max():.2f} |")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso-ik-bench viewer",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--alternations", type=int, default=4,
                        help="rounds of the three phases, interleaved")
    parser.add_argument("--seconds", type=float, default=6.0, help="each phase of a round [s]")
    parser.add_argument("--rate", type=float, default=20.0, help="solve_ik requests per second")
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
        rclpy.spin_once(node, timeout_sec=0.002)

    def pause(seconds):
        wait_for(lambda: False, seconds, spin)

    ik = NodeProcess(["-r", "__node:=pso_ik", "-p", "rng_seed:=5"], env=ros_environment(),
                     log_path=os.path.join(logs, "node.log"))
    viewer = None
    stop = threading.Event()
    publisher_thread = None
    latencies = {phase: [] for phase in PHASES}
    viewer_cpu = {phase: [0.0, 0.0] for phase in PHASES[1:]}     # cpu seconds, wall seconds
    browser_cpu = [0.0, 0.0]
    rss = {phase: [] for phase in PHASES[1:]}
    lines = []

    def start_viewer():
        port = _free_port()
        process = ChildProcess("pso_ik_ros.viewer", ["--ros-args", "-p", f"port:={port}",
                                                     "-p", "robot_config:=sia20d"],
                               env=ros_environment(), log_path=os.path.join(logs, "viewer.log"))
        url = f"http://localhost:{port}"
        # up: serving, and the robot loaded (its last log line at start)
        assert wait_for(lambda: _serves(url) and "serving the viewer" in process.log(), 120.0,
                        spin), process.log()
        pause(SETTLE)
        return process, url

    def measure(phase, processes=(), browser=()):
        before, browser_before, wall = _cpu_seconds(processes), _cpu_seconds(browser), \
            time.monotonic()
        latencies[phase] += _paced_latencies(solve, request, args.seconds, args.rate, spin)
        wall = time.monotonic() - wall
        if processes:
            viewer_cpu[phase][0] += _cpu_seconds(processes) - before
            viewer_cpu[phase][1] += wall
            rss[phase].append(processes[0].memory_info().rss)
        if browser:
            browser_cpu[0] += _cpu_seconds(browser) - browser_before
            browser_cpu[1] += wall

    try:
        solve = node.create_client(SolveIK, "/pso_ik/solve_ik")
        assert wait_for(solve.service_is_ready, 300.0, spin), ik.log()
        assert answered_once(solve, refused_solve_request, spin)
        home = robot.home if robot.home is not None else robot.mid
        request = SolveIK.Request(target=matrix_to_pose(robot.fk(home)), seed=list(home))
        publisher = node.create_publisher(JointState, "/joint_states", 10)
        phase_time = {"t": 0.0}

        def publish():                      # 100 Hz, on its own thread and clock
            period, next_time = 1.0 / RATE, time.monotonic()
            while not stop.is_set():
                phase_time["t"] += 1.0 / RATE
                q = home + 0.4 * np.sin(0.5 * phase_time["t"] + np.arange(robot.dof))
                publisher.publish(JointState(name=robot.joint_names,
                                             position=[float(v) for v in q]))
                next_time += period
                time.sleep(max(0.0, next_time - time.monotonic()))

        publisher_thread = threading.Thread(target=publish, daemon=True)
        publisher_thread.start()
        _paced_latencies(solve, request, 2.0, args.rate, spin)            # warm
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=chromium, headless=True,
                                                 args=CHROMIUM_ARGS)
            for _ in range(args.alternations):
                measure(PHASES[0])
                viewer, url = start_viewer()
                viewer_process = [psutil.Process(viewer.process.pid)]
                measure(PHASES[1], viewer_process)
                page = browser.new_page(viewport=VIEWPORT)
                page.goto(url)
                page.wait_for_selector("canvas", timeout=60_000)
                pause(SETTLE)
                measure(PHASES[2], viewer_process, _browser_processes(psutil))
                if args.figure and _ == args.alternations - 1:
                    _figure(node, robot, page, args.figure, spin, publisher, home, stop,
                            publisher_thread, PlanPath, CollisionObject, SolidPrimitive,
                            path_message, matrix_to_pose, square_path, wait_for)
                page.close()
                viewer.stop()
                viewer = None
            browser.close()
        base = latencies[PHASES[0]]
        lines = [
            "# The browser viewer's cost", "",
            "Generated by `pso-ik-bench viewer"
            + (f" --alternations {args.alternations}" if args.alternations != 4 else "")
            + (f" --seconds {args.seconds:g}" if args.seconds != 6.0 else "")
            + (f" --rate {args.rate:g}" if args.rate != 20.0 else "")
            + (f" --output {args.output}" if args.output else "")
            + (f" --figure {args.figure}" if args.figure else "") + "` "
            "(pso_ik_ros/bench/viewer.py): a pso_ik node (SIA20D) and joint_states at "
            f"{RATE:g} Hz from the bench in every phase; {args.alternations} rounds of the three "
            f"phases, {args.seconds:g} s each, interleaved (no viewer, viewer, viewer + browser; "
            "a new viewer process per round); ~/solve_ik of the home pose from the home seed, "
            f"{args.rate:g} requests a second. On this machine: 2 cores shared with the node, "
            "the viewer, the browser and the bench.", "",
            "The viewer takes joint_states at its redraw rate (max_rate, 10 Hz by default) and "
            "redraws only when a joint moved more than min_motion (1e-4 rad). The browser "
            "renders WebGL in software here (swiftshader): its CPU is this machine's way of "
            "drawing, not the viewer's, and on 2 cores it competes with the node.", "",
            "## CPU and memory (one core = 100 %)", "",
            "| process | phase | CPU | resident memory, median | max |",
            "| --- | --- | --- | --- | --- |",
            *(f"| pso_ik_viewer | {phase} | {100 * cpu / wall:.1f} % | "
              f"{np.median(rss[phase]) / 2**20:.0f} MiB | {max(rss[phase]) / 2**20:.0f} MiB |"
              for phase, (cpu, wall) in viewer_cpu.items()),
            f"| Chromium (all its processes) | viewer + browser | "
            f"{100 * browser_cpu[0] / browser_cpu[1]:.1f} % | | |", "",
            "## ~/solve_ik round trips, all rounds of a phase together", "",
            "| phase | requests | median [ms] | median / no viewer | p90 [ms] | p99 [ms] | "
            "max [ms] |",
            "| --- | --- | --- | --- | --- | --- | --- |",
            *(_row(phase, latencies[phase], base) for phase in PHASES), "",
        ]
    finally:
        stop.set()
        if publisher_thread is not None:
            publisher_thread.join()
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


def _figure(node, robot, page, path, spin, publisher, home, stop, publisher_thread, PlanPath,
            CollisionObject, SolidPrimitive, path_message, matrix_to_pose, square_path, wait_for):
    """The page with the arm at home, the square planned from there and a box beside it (the
    100 Hz joint_states stopped first)."""
    from sensor_msgs.msg import JointState

    stop.set()
    publisher_thread.join()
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
    dismiss_notices(page)
    page.mouse.move(10, 10)
    page.screenshot(path=path)


def dismiss_notices(page) -> None:
    """Close viser's notifications (here: "Software WebGL rendering detected", which
    swiftshader brings up) so that a screenshot shows the scene."""
    page.evaluate("() => document.querySelectorAll('.mantine-Notifications-root')"
                  ".forEach(root => root.replaceChildren())")
