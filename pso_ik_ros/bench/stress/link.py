"""The client side of one node over DDS: :class:`NodeLink` (service client, Path publisher,
what arrives), :func:`pump_requests` (a window of outstanding requests), :class:`PathTraffic`
and :class:`RequestChecker` (every answer checked and tallied), and the final home solve."""
from __future__ import annotations

import time
from typing import Callable, Iterable

from .paths import PathCase, check_path
from .report import NodeDied, Report, Tally
from .requests import IkRequest, quaternion_xyzw, check_response
from .settings import REFUSED


class NodeLink:
    """Client side of one pso_ik node in this process: service client, Path publisher, and
    the statuses and trajectories received (in arrival order)."""

    def __init__(self, node, namespace: str):
        from nav_msgs.msg import Path
        from rclpy.qos import QoSProfile
        from trajectory_msgs.msg import JointTrajectory

        from pso_ik_interfaces.msg import PathStatus
        from pso_ik_interfaces.srv import SolveIK
        self.node, self.namespace = node, namespace
        # as deep as the node's queue: a client loses answers beyond its own QoS depth
        self.client = node.create_client(SolveIK, f"{namespace}/solve_ik",
                                         qos_profile=QoSProfile(depth=100))
        self.path_pub = node.create_publisher(Path, f"{namespace}/path", 10)
        self.statuses: list = []
        self.trajectories: list = []
        self._subs = [
            node.create_subscription(PathStatus, f"{namespace}/path_status",
                                     lambda m: self.statuses.append((time.monotonic(), m)), 10),
            node.create_subscription(JointTrajectory, f"{namespace}/joint_trajectory",
                                     lambda m: self.trajectories.append((time.monotonic(), m)),
                                     10)]

    def spin(self, timeout: float = 0.005) -> None:
        import rclpy
        rclpy.spin_once(self.node, timeout_sec=timeout)

    def wait_ready(self, timeout: float = 30.0, alive: Callable[[], bool] = lambda: True) -> bool:
        deadline = time.monotonic() + timeout
        status_topic = f"{self.namespace}/path_status"
        while time.monotonic() < deadline and alive():
            if (self.client.service_is_ready() and self.path_pub.get_subscription_count() > 0
                    and self.node.count_publishers(status_topic) > 0):
                return self.warm_up(deadline - time.monotonic())
            self.spin(0.05)
        return False

    def warm_up(self, timeout: float = 30.0) -> bool:
        """One refused request answered before any counted one (see
        :func:`pso_ik_ros.launching.answered_once`): none is lost to discovery."""
        from ...launching import answered_once, refused_solve_request
        return answered_once(self.client, refused_solve_request, lambda: self.spin(0.02),
                             timeout)

    def destroy(self) -> None:
        for sub in self._subs:
            self.node.destroy_subscription(sub)
        self.node.destroy_publisher(self.path_pub)
        self.node.destroy_client(self.client)


RETRY_AFTER = 10.0     # [s] a request unanswered this long is sent once more, as a client would


def pump_requests(link: NodeLink, requests: Iterable[IkRequest], on_answer, on_lost, *,
                  window: int = 4, timeout: float = 60.0, alive=lambda: True, step=None,
                  step_done=lambda: True, on_retry=lambda request: None,
                  retry_after: float = RETRY_AFTER) -> None:
    """Send requests keeping at most ``window`` outstanding; on_answer(request, response,
    latency [s], sent) for each answer, on_lost(request) for one not answered within
    ``timeout`` [s]. A request unanswered after ``retry_after`` [s] is sent once more
    (on_retry(request)): a response that DDS loses now and then on loopback is not a node
    failure, while a node that never answers still shows as lost. ``step()`` runs every loop
    (Path traffic); the pump ends when the requests are all answered or lost and
    ``step_done()``. Raises NodeDied."""
    it = iter(requests)
    outstanding: dict = {}
    retried: set = set()
    exhausted = False
    while True:
        while not exhausted and len(outstanding) < window:
            request = next(it, None)
            if request is None:
                exhausted = True
                break
            outstanding[link.client.call_async(request.message())] = (request, time.monotonic())
        if exhausted and not outstanding and step_done():
            return
        link.spin()
        now = time.monotonic()
        for future in [f for f in outstanding if f.done()]:
            request, sent = outstanding.pop(future)
            on_answer(request, future.result(), now - sent, sent)
        for future in [f for f, (r, sent) in outstanding.items()
                       if now - sent > retry_after and id(r) not in retried]:
            request, sent = outstanding.pop(future)
            link.client.remove_pending_request(future)
            retried.add(id(request))
            on_retry(request)
            outstanding[link.client.call_async(request.message())] = (request, sent)
        for future in [f for f, (_, sent) in outstanding.items() if now - sent > timeout]:
            request, _ = outstanding.pop(future)
            link.client.remove_pending_request(future)
            on_lost(request)
        if step is not None:
            step()
        if not alive():
            raise NodeDied("the node process exited")


class PathTraffic:
    """Sends Path cases one at a time, interleaved with service traffic, and checks the one
    PathStatus (and the JointTrajectory, if published) of each."""

    def __init__(self, link: NodeLink, robot, settings, cases: list[PathCase], report: Report,
                 tallies: dict, pace: Callable[[int], bool] = lambda i: True,
                 timeout: float = 60.0):
        self.link, self.robot, self.settings, self.cases = link, robot, settings, cases
        self.report, self.tallies, self.pace, self.timeout = report, tallies, pace, timeout
        self.next = 0
        self.pending = None            # (case, sent)
        self.awaiting = None           # (case, status, sent, arrival): needs its trajectory
        self.n_status = len(link.statuses)
        self.n_traj = len(link.trajectories)
        self.stray: list = []          # trajectories nobody asked for
        self.lost = self.wrong = self.unexpected_status = 0

    def done(self) -> bool:
        return self.next >= len(self.cases) and self.pending is None and self.awaiting is None

    def _tally(self, case) -> Tally:
        return self.tallies.setdefault(case.category, Tally())

    def _finish(self, case, status, trajectory, sent, arrival) -> None:
        tally = self._tally(case)
        tally.answered += 1
        tally.latencies.append(arrival - sent)
        tally.solved += bool(status.published)
        tally.refused += status.message.startswith(REFUSED)
        problems = check_path(self.robot, self.settings, case, status, trajectory)
        if problems:
            tally.wrong += 1
            self.wrong += 1
            self.report.problem(f"path #{case.ident} ({case.category}, {len(case.msg.poses)} "
                                f"poses, frame {case.msg.header.frame_id[:40]!r}): "
                                f"{'; '.join(problems)}; status: {status.message[:200]!r}")

    def step(self) -> None:
        link, now = self.link, time.monotonic()
        new_traj = link.trajectories[self.n_traj:]
        self.n_traj = len(link.trajectories)
        self.stray += new_traj
        if self.awaiting is not None:
            case, status, sent, arrival = self.awaiting
            if self.stray:
                self.awaiting = None
                self._finish(case, status, self.stray.pop(0)[1], sent, arrival)
            elif now - arrival > self.timeout:
                self.awaiting = None
                self._finish(case, status, None, sent, arrival)
        for arrival, status in link.statuses[self.n_status:]:
            self.n_status += 1
            if self.pending is None:
                self.unexpected_status += 1
                self.report.problem(f"a PathStatus for no Path: {status.message[:200]!r}")
                continue
            case, sent = self.pending
            self.pending = None
            if status.published:
                if self.stray:
                    self._finish(case, status, self.stray.pop(0)[1], sent, arrival)
                else:
                    self.awaiting = (case, status, sent, arrival)
            else:
                self._finish(case, status, None, sent, arrival)
        if self.pending is not None and now - self.pending[1] > self.timeout:
            case, _ = self.pending
            self.pending = None
            self.lost += 1
            self._tally(case).lost += 1
            self.report.problem(f"path #{case.ident} ({case.category}): no PathStatus within "
                                f"{self.timeout:g} s")
        if (self.pending is None and self.awaiting is None and self.next < len(self.cases)
                and self.pace(self.next)):
            case = self.cases[self.next]
            self.next += 1
            self._tally(case).sent += 1
            link.path_pub.publish(case.msg)
            self.pending = (case, time.monotonic())

    def drain(self, seconds: float = 1.0) -> None:
        """Wait a little for late messages; every trajectory left over is a wrong answer."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.link.spin(0.02)
        self.step()
        self.stray += self.link.trajectories[self.n_traj:]
        self.n_traj = len(self.link.trajectories)
        for _, trajectory in self.stray:
            self.wrong += 1
            self.report.problem(f"a JointTrajectory ({len(trajectory.points)} points) that no "
                                "published PathStatus accounts for")
        self.stray = []


class RequestChecker:
    """on_answer / on_lost for pump_requests: tallies per category, checks every answer."""

    def __init__(self, robot, settings, report: Report | None, tallies: dict | None = None):
        self.robot, self.settings, self.report = robot, settings, report
        self.tallies = tallies if tallies is not None else {}
        self.wrong = self.lost = self.retried = 0
        self.records: list = []      # (sent, latency, category)
        self.problems: list = []

    def _tally(self, request) -> Tally:
        return self.tallies.setdefault(request.category, Tally())

    def sent(self, requests: Iterable[IkRequest]):
        for request in requests:
            self._tally(request).sent += 1
            yield request

    def on_answer(self, request, response, latency, sent) -> None:
        tally = self._tally(request)
        tally.answered += 1
        tally.latencies.append(latency)
        tally.solved += bool(response.success)
        tally.refused += response.message.startswith(REFUSED)
        self.records.append((sent, latency, request.category))
        problems = check_response(self.robot, self.settings, request, response)
        if problems:
            tally.wrong += 1
            self.wrong += 1
            self._problem(f"request #{request.ident} ({request.category}) position="
                          f"{request.position} orientation={request.orientation} "
                          f"seed={request.seed}: {'; '.join(problems)}")

    def on_retry(self, request) -> None:
        self.retried += 1
        if self.report is not None:
            self.report.counts["sent again (no answer in 10 s)"] = self.retried

    def on_lost(self, request) -> None:
        self._tally(request).lost += 1
        self.lost += 1
        self._problem(f"request #{request.ident} ({request.category}) lost: no answer "
                      f"position={request.position} orientation={request.orientation} "
                      f"seed={request.seed}")

    def _problem(self, text):
        if self.report is not None:
            self.report.problem(text)
        elif len(self.problems) < 30:
            self.problems.append(text)


def solve_home(link: NodeLink, robot, timeout: float = 30.0):
    """SolveIK of the home pose from the home seed (the node's last solution is then home);
    the response, or None without an answer within ``timeout`` [s]."""
    from ...conversions import matrix_to_pose
    from pso_ik_interfaces.srv import SolveIK
    future = link.client.call_async(SolveIK.Request(target=matrix_to_pose(robot.fk(robot.home)),
                                                    seed=[float(v) for v in robot.home]))
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        link.spin(0.02)
    if not future.done():
        link.client.remove_pending_request(future)
        return None
    return future.result()


def final_check(link: NodeLink, process, robot, settings, report: Report) -> None:
    """The node process is alive and solves its home pose (from the home seed) correctly."""
    alive = process.process.poll() is None
    answer = "node process exited"
    if alive:
        target = robot.fk(robot.home)
        response = solve_home(link, robot)
        if response is None:
            answer = "no answer within 30 s"
        else:
            request = IkRequest("final", tuple(target[:3, 3]), quaternion_xyzw(target),
                                list(robot.home), None, target)
            problems = check_response(robot, settings, request, response)
            answer = "solved, checked by FK" if response.success and not problems else \
                f"{response.message!r} {problems}"
    ok = alive and answer == "solved, checked by FK"
    report.figures.append(("node process alive at the end", "yes" if alive else "NO"))
    report.figures.append(("final valid solve (home pose)", answer))
    report.counts["crashes"] = report.counts.get("crashes", 0) + (0 if ok else 1)
