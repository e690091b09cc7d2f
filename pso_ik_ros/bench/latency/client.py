"""The bench's client: SolveIK calls through this process's bench node, one request at a time,
timed with ``time.perf_counter`` around the call and its spinning."""
from __future__ import annotations

import time
from typing import Callable

import numpy as np

CALL_TIMEOUT = 10.0             # s: a request unanswered this long is lost
SPIN_WAIT = 0.05                # s: longest wait of one spin_once (a response ends it at once)
READY_TIMEOUT = 60.0            # s: a child's service must answer within this after start


class Caller:
    """A SolveIK client of this process's bench node: one request at a time, timed."""

    def __init__(self, node, executor, service: str):
        from pso_ik_interfaces.srv import SolveIK
        self.node, self.executor, self.service = node, executor, service
        self.client = node.create_client(SolveIK, service)

    def spin(self) -> None:
        self.executor.spin_once(timeout_sec=SPIN_WAIT)

    def ready(self, alive: Callable[[], bool], timeout: float = READY_TIMEOUT) -> bool:
        """The service is discovered and has answered a refused request (so that no timed
        request is lost to discovery: see launching.answered_once) while ``alive()``."""
        from ...launching import answered_once, refused_solve_request, wait_for
        deadline = time.monotonic() + timeout
        if not wait_for(lambda: self.client.service_is_ready() or not alive(), timeout,
                        self.spin) or not alive():
            return False
        return answered_once(self.client, refused_solve_request, self.spin,
                             max(0.0, deadline - time.monotonic())) and alive()

    def call(self, request, timeout: float = CALL_TIMEOUT):
        """(response or None when lost, round trip [s]): call_async, then spin_once until done.

        Not ``Executor.spin_until_future_complete``: in this rclpy (Jazzy 7.1) each of its calls
        makes a fresh wait generator that is dropped after one callback, so the executor's done
        tasks are never pruned (about 4 more per call) and every spin walks them all: its round
        trip grew from 1.5 ms to 12 ms over 400 calls to the echo server here. ``spin_once``
        with the same ``SPIN_WAIT`` every time keeps one generator, and the round trip flat."""
        start = time.perf_counter()
        future = self.client.call_async(request)
        deadline = start + timeout
        while not future.done() and time.perf_counter() < deadline:
            self.executor.spin_once(timeout_sec=SPIN_WAIT)
        elapsed = time.perf_counter() - start
        if not future.done():
            self.client.remove_pending_request(future)
            return None, elapsed
        return future.result(), elapsed

    def destroy(self) -> None:
        self.node.destroy_client(self.client)


def requests_for(robot, targets: np.ndarray) -> list:
    """SolveIK requests of (N, 4, 4) targets, each with the robot's mid-range seed [rad]."""
    from pso_ik_interfaces.srv import SolveIK

    from ...conversions import matrix_to_pose
    seed = [float(v) for v in robot.mid]
    return [SolveIK.Request(target=matrix_to_pose(t), seed=seed) for t in targets]
