"""Time stamps for a joint path: the shortest timing within joint velocity limits (seconds)."""
from __future__ import annotations

import numpy as np


def velocity_limited_times(q: np.ndarray, max_velocity: np.ndarray, *, start_time: float = 0.0,
                           scaling: float = 1.0, min_step: float = 1e-3) -> np.ndarray:
    """Times [s] (N,) for joint points q (N, n) [rad]: each segment lasts as long as its slowest
    joint needs at ``scaling * max_velocity`` [rad/s], at least ``min_step`` [s], so the times
    strictly increase. The first point is at ``start_time``."""
    q = np.asarray(q, dtype=float)
    if not 0 < scaling <= 1:
        raise ValueError("scaling must be in (0, 1]")
    if min_step <= 0 or start_time < 0:
        raise ValueError("min_step must be > 0 s and start_time >= 0 s")
    steps = np.abs(np.diff(q, axis=0)) / (scaling * np.asarray(max_velocity, dtype=float))
    durations = np.maximum(steps.max(axis=1, initial=0.0), min_step)
    return start_time + np.concatenate([[0.0], np.cumsum(durations)])


def peak_velocity_ratio(q: np.ndarray, times: np.ndarray, max_velocity: np.ndarray) -> float:
    """Largest |dq/dt| / max_velocity over the segments of (q (N, n) [rad], times (N,) [s])."""
    q, times = np.asarray(q, dtype=float), np.asarray(times, dtype=float)
    if len(q) < 2:
        return 0.0
    dt = np.diff(times)[:, None]
    return float(np.max(np.abs(np.diff(q, axis=0)) / dt / np.asarray(max_velocity, dtype=float)))
