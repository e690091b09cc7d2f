"""What the browser viewer (:mod:`.viewer`) asks of the pso_ik node: the gizmo's ``~/solve_ik``
requests, at most one in flight, and the messages of its buttons ("plan a square here",
"execute", "add box" / "add sphere", "clear objects").

Nothing here waits: requests go out through ``call_async`` and come back in the executor's
thread. Poses are (4, 4) transforms in the robot's base frame [m].
"""
from __future__ import annotations

import time
from typing import Callable

import numpy as np
from shape_msgs.msg import SolidPrimitive

from pso_ik_interfaces.msg import CollisionObject
from pso_ik_interfaces.srv import PlanPath, SolveIK

from .conversions import matrix_to_pose, path_message
from .core import square_path

REQUEST_TIMEOUT = 30.0            # [s] a solve_ik answer not back by then is given up
SQUARE_SIDE = 0.25                # [m] "plan a square here": the demo's square
BOX_SIDE, SPHERE_RADIUS = 0.1, 0.05   # [m] the obstacles "add box" / "add sphere" put down


class LatestSolve:
    """The gizmo's ``~/solve_ik`` requests: at most one in flight; a pose wanted while one is
    out waits, and only the last pose wanted is sent when the answer comes back (or after
    ``timeout`` [s], when the request is given up). ``client``: an rclpy SolveIK client;
    ``mode``: called at send time, the request's mode ("" the node's default);
    ``on_answer(response)`` / ``on_error(exception)`` in the executor's thread.
    :attr:`sent` counts requests sent, :attr:`most_in_flight` the most ever out at once."""

    def __init__(self, client, mode: Callable[[], str], on_answer, on_error,
                 timeout: float = REQUEST_TIMEOUT):
        self._client, self._mode = client, mode
        self._on_answer, self._on_error, self._timeout = on_answer, on_error, timeout
        self._in_flight = None                     # (future, time sent [s, monotonic])
        self._pending: np.ndarray | None = None
        self.sent = 0
        self.most_in_flight = 0
        self._out = 0

    def want(self, target: np.ndarray) -> None:
        """Ask for ``target`` (4, 4) [m], replacing any pose not yet sent; sends if free."""
        self._pending = np.array(target, dtype=float)
        self.send()

    def send(self) -> None:
        """Send the pending pose if none is in flight (or the one out timed out) and the
        service is there; else nothing (called again on the answer and periodically)."""
        if self._in_flight is not None:
            future, sent = self._in_flight
            if not future.done() and time.monotonic() - sent < self._timeout:
                return
            if not future.done():
                self._client.remove_pending_request(future)
                self._out -= 1
            self._in_flight = None
        if self._pending is None or not self._client.service_is_ready():
            return
        target, self._pending = self._pending, None
        future = self._client.call_async(SolveIK.Request(target=matrix_to_pose(target),
                                                         mode=self._mode()))
        self._in_flight = (future, time.monotonic())
        self.sent += 1
        self._out += 1
        self.most_in_flight = max(self.most_in_flight, self._out)
        future.add_done_callback(self._answered)

    def _answered(self, future) -> None:
        if self._in_flight is None or self._in_flight[0] is not future:
            return                                  # one given up after its timeout
        self._out -= 1
        self._in_flight = None
        try:
            answer = future.result()
        except Exception as exc:  # noqa: BLE001 - whatever the call raised is reported
            self._on_error(exc)
        else:
            self._on_answer(answer)
        self.send()                                 # the pose wanted meanwhile


def square_request(pose: np.ndarray, execute: bool) -> tuple[np.ndarray, PlanPath.Request]:
    """The demo's square (side :data:`SQUARE_SIDE`) from ``pose`` (4, 4) [m] and its plan_path
    request (``execute``: the node sends it to the controller); returns (poses (n, 4, 4),
    request)."""
    poses = square_path(pose, side=SQUARE_SIDE)
    return poses, path_request(poses, execute)


def path_request(poses: np.ndarray, execute: bool) -> PlanPath.Request:
    """A plan_path request of poses (n, 4, 4) [m] in the base frame."""
    return PlanPath.Request(path=path_message(poses, ""), execute=bool(execute))


def obstacle_message(kind: str, pose: np.ndarray, name: str) -> CollisionObject:
    """A CollisionObject ADD of a box (side :data:`BOX_SIDE`) or a sphere (radius
    :data:`SPHERE_RADIUS`) at ``pose`` (4, 4) [m]. ValueError for another ``kind``."""
    if kind == "box":
        primitive = SolidPrimitive(type=SolidPrimitive.BOX, dimensions=[BOX_SIDE] * 3)
    elif kind == "sphere":
        primitive = SolidPrimitive(type=SolidPrimitive.SPHERE, dimensions=[SPHERE_RADIUS])
    else:
        raise ValueError(f"kind must be 'box' or 'sphere', got {kind!r}")
    return CollisionObject(id=name, primitives=[primitive], primitive_poses=[matrix_to_pose(pose)],
                           operation=CollisionObject.ADD)


def clear_message() -> CollisionObject:
    """A CollisionObject REMOVE of every object (empty id)."""
    return CollisionObject(operation=CollisionObject.REMOVE)
