"""Load every compiled kernel before a robot is served: from numba's on-disk cache, or compiled
the first time after an install (seconds), so that no request pays for it.

    python -m pso_ik_ros.core.warmup [robot ...]    # compiles once; prints what it did

The cache lives beside :mod:`.kernels` (``__pycache__``); every process of one install shares
it, so the tests and CI compile at most once per run.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
from numba.core.registry import CPUDispatcher

from . import kernels


@dataclass(frozen=True)
class WarmUp:
    """What :func:`warm_up` did: seconds taken; kernel signatures compiled now (0: every one
    came from the cache) and loaded from the cache; where the cache is."""

    seconds: float
    compiled: int
    loaded: int
    cache: str

    def summary(self) -> str:
        if self.compiled:
            return (f"compiled {self.compiled} kernel signatures in {self.seconds:.1f} s (first "
                    f"start after an install; cached in {self.cache}, later starts load them)")
        return f"loaded {self.loaded} compiled kernels from {self.cache} in {self.seconds:.2f} s"


def _dispatchers() -> list:
    return [value for value in vars(kernels).values() if isinstance(value, CPUDispatcher)]


def _counts() -> tuple[int, int]:
    compiled = loaded = 0
    for dispatcher in _dispatchers():
        stats = dispatcher.stats
        loaded += sum(stats.cache_hits.values())
        compiled += sum(stats.cache_misses.values())
    return compiled, loaded


def warm_up(robot) -> WarmUp:
    """Run every public path into the kernels once for ``robot``, with the argument types that
    serving uses: FK, frames, Jacobians, errors, quaternions, costs, a cold and a seeded solve,
    a swarm with its memetic step and polish, the planner's tracking and self-motion, the
    redundancy modes' search, collision avoidance."""
    from .planner import track_rows              # planner -> solver -> here: import late
    from .pso import PsoParams
    from .rotations import (matrix_from_quaternion, quaternion_from_matrix,
                            quaternion_from_matrix_paper)
    from .solver import IkSolver
    from .costs import make_cost_fn, pose_errors

    before = _counts()
    start = time.perf_counter()
    mid = robot.mid
    batch = np.stack([mid, 0.5 * (mid + robot.upper)])
    poses = robot.fk(batch)
    robot.fk(mid)
    robot.frames(batch)
    robot.fk_and_jacobian(batch)
    pose_errors(poses[0], poses)
    matrix_from_quaternion(quaternion_from_matrix(poses))
    quaternion_from_matrix_paper(poses)
    make_cost_fn(poses[0], "quaternion")(poses)
    target = poses[1]
    for preset in ("default", "paper"):
        solver = IkSolver(robot, PsoParams.preset(preset, max_generations=3), rng=0, timeout=1.0)
        solver.solve(target, seed=mid)
        solver.solve(target)
        solver.starts(target, 2)
    # a target no start reaches within its cap: the swarm, the memetic step and the polish run
    swarm = IkSolver(robot, PsoParams.preset("default", max_generations=10, restarts=0,
                                             start_iterations=1), rng=0, timeout=1.0)
    far = target.copy()
    far[:3, 3] *= 0.999 * robot.max_reach / max(np.linalg.norm(far[:3, 3]), 1e-9)
    swarm.solve(far, seed=mid)
    track_rows(robot, target, batch, swarm.local, 1e-6, 1e-5)
    # the ladder-graph planner: rungs, tracking, smoothing, the deviation check
    from .planner import plan_path
    plan_path(IkSolver(robot, rng=0), np.stack([poses[0], poses[0]]), seed=mid)
    # the redundancy modes' search and its joint costs (every term in use once)
    from .modes import MODES, Objectives, SearchParams
    modes = IkSolver(robot, rng=0, search=SearchParams(max_generations=2))
    for mode in MODES:
        modes.solve(target, seed=mid, mode=mode)
    modes.solve_many(target, 2, mode=Objectives(distance=1.0, manipulability=1.0, limits=1.0))
    # collision avoidance: a target inside an obstacle runs the clearance checks, the rows'
    # restarts, the penalised search and the planner's edge checks
    from .collision import WORLD, Capsule, CollisionModel, Element
    tool = Element("tool", robot.dof, (Capsule.sphere(np.zeros(3), 0.01),))
    block = Element("block", WORLD, (Capsule.sphere(target[:3, 3], 0.05),))
    model = CollisionModel(robot, [tool, block])
    avoid = IkSolver(robot, rng=0, timeout=0.01, collision=model,
                     search=SearchParams(max_generations=2))
    avoid.solve(target, seed=mid)
    avoid.solve(target, seed=mid, mode="distance")
    plan_path(avoid, np.stack([poses[0], poses[0]]), seed=mid)
    compiled, loaded = (now - then for now, then in zip(_counts(), before))
    cache = _dispatchers()[0].stats.cache_path
    return WarmUp(time.perf_counter() - start, compiled, loaded, cache)


def main(argv=None) -> int:
    from .loading import BUILTIN_ROBOTS, load_robot
    names = (argv if argv is not None else sys.argv[1:]) or list(BUILTIN_ROBOTS)
    for name in names:
        print(f"[warmup] {name}: {warm_up(load_robot(name)).summary()}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
