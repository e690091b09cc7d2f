"""What a request takes once at its start, and the guard around every callback of the node.

:class:`Serving` is the parameter snapshot with its solvers and collision world, swapped as
one value; :class:`Planned` a planned Path; :func:`solve_request` a SolveIK request checked;
:func:`guarded` keeps an exception from ending the
node; :func:`wait_for_kernels` waits for a warm-up stage still loading in the background.
"""
from __future__ import annotations

import functools
import threading
import time
import traceback
from typing import NamedTuple

import numpy as np
from trajectory_msgs.msg import JointTrajectory

from .conversions import pose_to_matrix, pose_tolerance_from_msg
from .core import IkSolver
from .core.collision import CollisionModel
from .core.modes import Goals
from .core.pose_tolerance import PoseTolerance
from .params import NodeConfig
from .robot_state import Start


class Serving(NamedTuple):
    """The parameters in force, the collision world and the solvers built from them, swapped
    as one value: a request takes it once at its start, so a parameter change or a new world
    object applies from the next request, never half-way through one."""

    config: NodeConfig
    service_solver: IkSolver
    path_solver: IkSolver
    # the robot's collision model with the world objects (None: the robot has no model); the
    # solvers check it when avoid_collisions is true
    world: CollisionModel | None = None


class Planned(NamedTuple):
    """A planned Path: its timed JointTrajectory and the joints of its last point [rad]."""

    trajectory: JointTrajectory
    last: np.ndarray


class SolveRequest(NamedTuple):
    """A SolveIK request checked: what the solver is asked."""

    target: np.ndarray              # (4, 4) desired tool pose [m]
    tolerance: PoseTolerance        # the region about target; EXACT for all zeros
    start: Start                    # where the seed came from
    seed: np.ndarray                # (n,) [rad], inside the joint limits
    goals: Goals                    # the mode's goals
    count: int                      # solutions asked for, >= 1

    @property
    def solver_options(self) -> dict:
        """The solver's ``tolerance=`` when the tolerance is not exact; nothing otherwise, so
        that a request without one is solved exactly as before tolerances existed."""
        return {} if self.tolerance.exact else {"tolerance": self.tolerance}


def solve_request(request, config: NodeConfig, paths) -> SolveRequest:
    """A SolveIK request checked against the parameters in force (``paths``: the node's
    :class:`.path_pipeline.PathPipeline`, which resolves seeds); ValueError naming the field
    that is wrong (target, tolerance, seed, seed_state, mode, max_solutions)."""
    target = pose_to_matrix(request.target, config["quaternion_norm_tolerance"], what="target")
    tolerance = pose_tolerance_from_msg(request.tolerance)
    start = paths.start_of(request, config)
    goals = config.goals(request.mode)
    count = max(1, request.max_solutions)
    if count > config["max_solutions_limit"]:
        raise ValueError(f"max_solutions = {request.max_solutions} is more than the node's "
                         f"max_solutions_limit {config['max_solutions_limit']}")
    return SolveRequest(target, tolerance, start, paths.seed_of(start), goals, count)


def make_solver(robot, config: NodeConfig, rng, world: CollisionModel | None) -> IkSolver:
    """A solver of a parameter snapshot, keeping clear of ``world`` when avoid_collisions is
    true (one per thread: the service's, the path thread's, each planning call's)."""
    return IkSolver(robot, config.pso, rng,
                    position_tolerance=config["position_tolerance"],
                    orientation_tolerance=config["orientation_tolerance"],
                    timeout=config["timeout"], position_only=config["position_only"],
                    collision=world if config["avoid_collisions"] else None,
                    collision_margin=config["collision_margin"])


class InFlight:
    """Counts running callbacks, so that shutdown can wait for them (the executor does not)."""

    def __init__(self):
        self._count, self._idle = 0, threading.Condition()

    def __enter__(self):
        with self._idle:
            self._count += 1

    def __exit__(self, *exc):
        with self._idle:
            self._count -= 1
            self._idle.notify_all()

    def wait_idle(self, timeout: float) -> bool:
        with self._idle:
            return self._idle.wait_for(lambda: self._count == 0, timeout)


def guarded(what: str, on_error):
    """Decorate a node callback so that no exception can end the node: the traceback is logged
    at error level and ``on_error(self, exc, *args)`` gives the callback's answer instead. The
    node counts the callback in its ``_in_flight`` (:class:`InFlight`) and logs, at debug level,
    ``<what>: taken`` as it begins."""

    def decorate(callback):
        @functools.wraps(callback)
        def wrapper(self, *args):
            with self._in_flight:
                self.get_logger().debug(f"{what}: taken")
                try:
                    return callback(self, *args)
                except Exception as exc:  # noqa: BLE001 - this is the last line of defence
                    self.get_logger().error(f"{what} failed: {exc!r}\n{traceback.format_exc()}")
                    try:
                        return on_error(self, exc, *args)
                    except Exception as inner:  # noqa: BLE001
                        self.get_logger().error(f"{what}: could not report the failure: "
                                                f"{inner!r}")
        return wrapper
    return decorate


def wait_for_kernels(warming, log, stopping: threading.Event, stage: str, what: str) -> str:
    """Wait until the kernels of warm-up ``stage`` are loaded (at once after start-up; ``warming``
    is :func:`.core.warmup.start_background`'s handle); the words for an answer's message when
    it had to wait, else ''."""
    if warming.ready(stage):
        return ""
    log.info(f"{what} waits for the '{stage}' kernels, still loading (or, on "
             f"a first start after an install, compiling) in the background")
    began = time.perf_counter()
    while not warming.wait(stage, 0.1) and not stopping.is_set():
        if warming.error is not None and stage in warming.errors:
            break                          # compiled in the call instead (and logged)
    return (f"; waited {time.perf_counter() - began:.1f} s for the '{stage}' kernels, "
            "loaded in the background after start-up")
