"""Start the node in its own process and wait for its interfaces (``launch`` is not on PyPI).

Used by the demo and the tests. DDS stays on loopback: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
is set in the child's environment unless the caller set it.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time


def ros_environment(domain_id: int | None = None) -> dict:
    """os.environ with DDS kept on this machine, and ROS_DOMAIN_ID set if given."""
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


class ChildProcess:
    """``python -m MODULE ARGS...`` as a child process, its output in ``log_path`` (or
    dropped); stop() ends it with SIGINT, as Ctrl-C would, and kills it if it hangs."""

    def __init__(self, module: str, args=(), env=None, log_path=None):
        self.log_path = log_path
        self._log = open(log_path, "w") if log_path else subprocess.DEVNULL
        self.process = subprocess.Popen(
            [sys.executable, "-m", module, *args],
            env=env if env is not None else ros_environment(), stdout=self._log,
            stderr=subprocess.STDOUT)

    def log(self) -> str:
        if not self.log_path:
            return ""
        with open(self.log_path) as f:
            return f.read()

    def stop(self, timeout: float = 10.0) -> int:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self._log is not subprocess.DEVNULL:
            self._log.close()
        return self.process.returncode


class NodeProcess(ChildProcess):
    """``python -m pso_ik_ros.node --ros-args ...`` as a child process; stop() ends it cleanly."""

    def __init__(self, ros_args=(), env=None, log_path=None):
        super().__init__("pso_ik_ros.node", ["--ros-args", *ros_args], env, log_path)


def answered_once(client, make_request, spin, timeout: float = 30.0, attempt: float = 2.0) -> bool:
    """Call ``client`` with ``make_request()`` (a request that changes nothing on the server)
    until one answer arrives, each try given ``attempt`` [s]; False after ``timeout`` [s].

    Fast DDS drops a response when the server has not yet matched the client's response reader
    (it waits 100 ms: "failed to send response ... client will not receive response"), which
    happens right after ``service_is_ready()`` on a loaded machine: a client that must not lose
    a counted request warms up with this first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        future = client.call_async(make_request())
        if wait_for(future.done, min(attempt, max(0.0, deadline - time.monotonic())), spin):
            return True
        client.remove_pending_request(future)
    return False


def refused_solve_request():
    """A SolveIK request the node refuses at once (the zero quaternion): it changes nothing."""
    from pso_ik_interfaces.srv import SolveIK
    request = SolveIK.Request()
    request.target.orientation.w = 0.0
    return request


def wait_for(predicate, timeout: float, spin=None, period: float = 0.05) -> bool:
    """Call spin() (if given) until predicate() is true or timeout [s] passes."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        if spin is not None:
            spin()
        else:
            time.sleep(period)
    return bool(predicate())
