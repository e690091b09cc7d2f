"""A helper node of the main node's process, spun by a multi-threaded executor in a thread of its
own: the planning services (:mod:`.planning`) and the multi-tip ones (:mod:`.dual`) run on one
each, so that the main node's single-threaded executor keeps answering ``~/solve_ik`` while a
long path is planned (the kernels release the interpreter lock).

The helper node takes the process's command-line arguments (``-r`` remaps apply to its
services) with its own name ``<node>_<suffix>`` and the main node's namespace (local arguments
win over global ones, so a ``-r __node:=...`` of the main node stays off it).
"""
from __future__ import annotations

import threading

import rclpy
from rclpy.executors import MultiThreadedExecutor

THREADS = 4            # concurrent service calls and goals, cancel requests included


class HelperNode:
    """``node``: the helper node named ``<main node's name>_<suffix>``; once its services and
    actions are created, :meth:`start` spins it until ``stopping`` is set; :meth:`stop` ends
    it, destroying ``actions`` (their servers) with it. ``log``: where executor errors go."""

    def __init__(self, *, name: str, namespace: str, context, suffix: str, log,
                 stopping: threading.Event, threads: int = THREADS):
        base = name.rsplit("/", 1)[-1]
        self.node = rclpy.create_node(
            f"{base}_{suffix}", namespace=namespace, context=context,
            cli_args=["--ros-args", "-r", f"__node:={base}_{suffix}", "-r", f"__ns:={namespace}"],
            start_parameter_services=False)
        self._context, self._stopping, self._log, self._suffix = context, stopping, log, suffix
        self.actions: list = []
        self._executor = MultiThreadedExecutor(num_threads=threads, context=context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name=f"pso_ik {suffix}", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _spin(self):
        while self._context.ok() and not self._stopping.is_set():
            try:
                self._executor.spin_once(timeout_sec=0.1)
            except Exception as exc:  # noqa: BLE001 - never end the helper's thread
                self._log.error(f"{self._suffix} executor: {exc!r}")

    def stop(self, timeout: float = 1.5) -> bool:
        """End the thread (a call in progress stops at its next pose or point) [s]; True when
        it ended in time."""
        self._thread.join(timeout)
        alive = self._thread.is_alive()
        for action in self.actions:
            action.destroy()
        self._executor.shutdown(timeout_sec=0)
        self.node.destroy_node()
        return not alive


def end_goal(goal_handle, result, status, trajectory, failed: bool):
    """Finish an action goal with ``result`` (its ``status`` and, when planned, its
    ``trajectory``): canceled when a cancel was asked (the status message says so), aborted
    when ``failed``, else succeeded. Returns the result."""
    result.status = status
    if trajectory is not None:
        result.trajectory = trajectory
    if goal_handle.is_cancel_requested:
        status.message = f"canceled: {status.message}"
        goal_handle.canceled()
    elif failed:
        goal_handle.abort()
    else:
        goal_handle.succeed()
    return result
