"""Where the arm is: the node's current state from ``joint_states``, with its fallbacks.

The state is read from ``joint_states`` (sensor_msgs/JointState, a relative name: it resolves in
the node's namespace and follows ``-r joint_states:=...``), matched by joint name; joints that
are not in the chain are ignored. A message missing one of the chain's joints is not a state:
the log names the missing joint, once for each set of missing joints.

A state is fresh for ``joint_state_timeout`` seconds after it arrived (the node's steady clock:
the stamps of a simulator or another machine may run on another clock). Without a fresh state
the node falls back to the end of the last trajectory it executed or published, then to
mid-range; every answer says which it used (``seed_source``).
"""
from __future__ import annotations

import threading
import time
from typing import NamedTuple

import numpy as np
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

from .conversions import positions_by_name

# the seed_source words of SolveIK and PathStatus
FROM_SEED, FROM_SEED_STATE = "seed", "seed_state"
FROM_JOINT_STATES, FROM_TRAJECTORY, FROM_MID_RANGE = ("joint_states", "last trajectory",
                                                      "mid-range")


class Start(NamedTuple):
    """A start configuration q (n,) [rad] and where it came from (a seed_source word)."""

    q: np.ndarray
    source: str


class RobotState:
    """The latest complete ``joint_states`` of the chain's joints, and the fallback."""

    def __init__(self, node, joint_names, mid: np.ndarray, callback_group=None):
        self._names = list(joint_names)
        self._mid = np.asarray(mid, dtype=float)
        self._log = node.get_logger()
        self._lock = threading.Lock()
        self._latest: np.ndarray | None = None
        self._received = -np.inf                 # time.monotonic() of the latest state [s]
        self._trajectory_end: np.ndarray | None = None
        self._warned: set[str] = set()
        self.messages = 0                        # complete states received
        # sensor-data QoS (best effort) matches reliable publishers and best-effort ones alike
        self.subscription = node.create_subscription(
            JointState, "joint_states", self._on_joint_state, qos_profile_sensor_data,
            callback_group=callback_group)

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            q = positions_by_name(msg, self._names, extra_allowed=True, what="joint_states")
        except ValueError as exc:
            text = str(exc)
            if text not in self._warned:         # once per kind of fault, not at 100 Hz
                self._warned.add(text)
                self._log.warning(f"{text}: not used as the current state (this is logged once)")
            return
        with self._lock:
            self._latest, self._received = q, time.monotonic()
            self.messages += 1

    def trajectory_ended_at(self, q: np.ndarray) -> None:
        """The end of a trajectory the node executed or published: the fallback state."""
        with self._lock:
            self._trajectory_end = np.array(q, dtype=float)

    def current(self, timeout: float) -> Start:
        """The current state: joint_states received within ``timeout`` [s], else the last
        trajectory's end, else mid-range."""
        with self._lock:
            if self._latest is not None and time.monotonic() - self._received <= timeout:
                return Start(self._latest.copy(), FROM_JOINT_STATES)
            if self._trajectory_end is not None:
                return Start(self._trajectory_end.copy(), FROM_TRAJECTORY)
        return Start(self._mid.copy(), FROM_MID_RANGE)

    def start(self, seed, seed_state: JointState, timeout: float, check) -> Start:
        """Where a request starts: its ``seed`` (robot.joint_names order), else its
        ``seed_state`` by name (every chain joint, no other), else :meth:`current`. ``check``
        validates a configuration (the solver's check_seed: limits, shape) and returns it.
        ValueError naming what is wrong with the request's seed."""
        if len(seed):
            if len(seed_state.name):
                raise ValueError("give seed or seed_state, not both")
            return Start(check(np.asarray(seed, dtype=float)), FROM_SEED)
        if len(seed_state.name) or len(seed_state.position):
            q = positions_by_name(seed_state, self._names, extra_allowed=False,
                                  what="seed_state")
            return Start(check(q), FROM_SEED_STATE)
        return self.current(timeout)
