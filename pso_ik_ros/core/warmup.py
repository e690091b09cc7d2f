"""Load the compiled kernels before a robot is served: from numba's on-disk cache, or compiled
the first time after an install (tens of seconds on a small machine), so that no request pays
for it.

    python -m pso_ik_ros.core.warmup [robot ...] [--stages solve,paths]   # what set-up runs

The cache lives beside each module of :mod:`.kernels` (``__pycache__``, or ``NUMBA_CACHE_DIR``);
every process of one install shares it, so the tests and CI compile at most once per run.

The warm-up runs in named stages, in this order (:data:`STAGES`); together they cover every
kernel signature serving uses:

- ``"solve"``: a default ``~/solve_ik`` (``IkSolver(robot, PsoParams.preset("default"))``,
  seeded and unseeded, with a collision model: the clearance check, and the kernels of the
  restarts of colliding rows), and the pose conversions;
- ``"paths"``: a Path (:func:`.planner.plan_path` with collision: tracking, self-motion,
  smoothing, edge checks; a pose inside an obstacle, so the penalised search of the modes is
  compiled here, the largest kernel after the solve's) and its timing
  (:func:`.timing.time_within_deviation`: the compiled TOPP-RA and the quintic's kernels);
- ``"modes"``: the redundancy modes' search (``mode`` other than ``speed``, ``solve_many`` /
  ``max_solutions``), also the last resort of a default solve whose restarted rows all collide;
- ``"swarm"``: the swarm with its memetic step and polish (a target no library start reaches);
- ``"paper"``: the paper preset (no library, the paper's cost);
- ``"multi"``: several tips at once (:class:`.multi.MultiIkSolver` on a tree, with its collision
  model, a relative goal, a region, a mode; a short :func:`.dual_path.plan_dual_path`). The
  kernels' signatures do not depend on the robot, so a serial robot warms it on the built-in
  ``sda20d_dual``; only a node serving a tree runs it in the background.

The node's contract:

1. ``warm_up(robot, stages=["solve"], progress=log)`` before anything is advertised;
2. ``handle = start_background(robot, [s for s in STAGES if s != "solve"], log)``;
3. a request that needs a stage (a Path: ``"paths"``; a mode or several solutions: ``"modes"``)
   calls ``handle.ready(stage)``; if false it says so (log or feedback) and
   ``handle.wait(stage, timeout)``; ``handle.error`` holds an exception of the thread.

Nothing breaks if a request comes first: numba compiles a missing kernel in the call. Numba
compiles under one global lock, so such a request waits for the background compile to let go;
a request that calls kernels already compiled (or loaded) does not take the lock, and the
kernels release the GIL, so the ``"solve"`` path keeps answering while the rest compiles.
"""
from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass

import numpy as np
from numba.core.registry import CPUDispatcher

from . import kernels

STAGES = ("solve", "paths", "modes", "swarm", "paper", "multi")
# the kernels a stage's cold compile is told by (cache index present and current), and about
# how long it compiles on a 2-core machine [s] (docs/cold-start.md), for the first-start line
STAGE_KERNELS = {"solve": ("solve_first", "clearances", "lm_run"),
                 "paths": ("smooth_path", "self_motion", "topp_run"),
                 "modes": ("modes_run", "goal_costs"),
                 "swarm": ("swarm_run", "swarm_costs", "swarm_region_costs"),
                 "paper": ("target_distance",),
                 "multi": ("tips_fk_jacobian", "multi_run", "tree_clearances")}
STAGE_SECONDS = {"solve": 30, "paths": 12, "modes": 2, "swarm": 4, "paper": 1, "multi": 15}
# seconds between the "still compiling" lines
TICK = 5.0


@dataclass(frozen=True)
class WarmUp:
    """What :func:`warm_up` did: seconds taken; kernel signatures compiled now (0: every one
    came from the cache) and loaded from the cache; where the cache is; the stages run."""

    seconds: float
    compiled: int
    loaded: int
    cache: str
    stages: tuple = STAGES

    def summary(self) -> str:
        which = "all stages" if tuple(self.stages) == STAGES else \
            "stage" + ("s " if len(self.stages) != 1 else " ") + ", ".join(self.stages)
        if self.compiled:
            return (f"compiled {self.compiled} kernel signatures ({which}) in "
                    f"{self.seconds:.1f} s (first start after an install; cached in "
                    f"{self.cache}, later starts load them)")
        return (f"loaded {self.loaded} compiled kernels ({which}) from {self.cache} in "
                f"{self.seconds:.2f} s")


def _dispatchers() -> list:
    """Every kernel of every module of :mod:`.kernels` (private ones too), once each."""
    return [value for module in kernels.MODULES for value in vars(module).values()
            if isinstance(value, CPUDispatcher) and value.__module__ == module.__name__]


def compile_counts() -> tuple[int, int]:
    """(signatures compiled, loaded from the cache) by every kernel so far in this process."""
    compiled = loaded = 0
    for dispatcher in _dispatchers():
        try:
            stats = dispatcher.stats
            loaded += sum(stats.cache_hits.values())
            compiled += sum(stats.cache_misses.values())
        except RuntimeError:         # a compile in another thread changed a dict: skip it
            pass
    return compiled, loaded


def cache_is_cold(stage: str) -> bool | None:
    """Whether ``stage`` will compile (its kernels have no current entry in numba's cache
    index), None when that cannot be told (then it may load or compile)."""
    try:
        for name in STAGE_KERNELS[stage]:
            dispatcher = getattr(kernels, name)
            if dispatcher.signatures:
                continue                             # in memory already
            # numba's own check: an index written for another source stamp reads as empty
            # numba has no public call for this; guarded by the except below
            if not dispatcher._cache._cache_file._load_index():  # noqa: SLF001
                return True
        return False
    except Exception:                                # numba internals moved: say both
        return None


# ------------------------------------------------------------------------------- stages


def _scene(robot):
    """(mid, a batch of two configurations, their poses, a reachable target)."""
    mid = robot.mid
    batch = np.stack([mid, 0.5 * (mid + robot.upper)])
    poses = robot.fk(batch)
    return mid, batch, poses, poses[1]


def _collision(robot, target, radius=0.05):
    """A tool sphere and a world ball of ``radius`` at ``target``: a solution there collides."""
    from .collision import WORLD, Capsule, CollisionModel, Element
    tool = Element("tool", robot.dof, (Capsule.sphere(np.zeros(3), 0.01),))
    block = Element("block", WORLD, (Capsule.sphere(target[:3, 3], radius),))
    return CollisionModel(robot, [tool, block])


def _stage_solve(robot) -> None:
    """What a default ``~/solve_ik`` runs: the checks and the first batch, the clearance of the
    answer, the pose conversions; and the restarts of colliding rows (clearances of a batch,
    rows started again and stepped) without the search that follows them (``"modes"``)."""
    from .costs import make_cost_fn, pose_errors
    from .local import LocalParams, solve_batch
    from .pso import PsoParams
    from .rotations import (matrix_from_quaternion, quaternion_from_matrix,
                            quaternion_from_matrix_paper)
    from .solver import IkSolver
    from .tolerances import Tolerances
    mid, batch, poses, target = _scene(robot)
    robot.fk(mid)
    robot.frames(batch)
    robot.fk_and_jacobian(batch)
    pose_errors(poses[0], poses)
    matrix_from_quaternion(quaternion_from_matrix(poses))
    quaternion_from_matrix_paper(poses)
    make_cost_fn(poses[0], "quaternion")(poses)
    far = target.copy()
    far[:3, 3] += 10.0 * robot.max_reach                 # out of reach: answered in the kernel
    model = _collision(robot, far)                       # pairs to check, nothing in the way
    solver = IkSolver(robot, PsoParams.preset("default"), rng=0, timeout=1.0, collision=model)
    solver.solve(target, seed=mid)
    solver.solve(target)
    solver.solve(far)
    solver.check_seed(mid)
    # the restart path of a colliding answer: a batch's clearances, rows started and stepped
    model.clearance(batch)
    solve_batch(robot, target, batch, LocalParams(), Tolerances(),
                rng=np.array([1], dtype=np.uint64), deadline=time.perf_counter() + 1.0,
                clock=time.perf_counter)


def _stage_paths(robot) -> None:
    """A Path with collision checks and its timing (the compiled TOPP-RA, the quintic's peaks,
    the tool's deviation)."""
    from .modes import SearchParams
    from .planner import plan_path
    from .solver import IkSolver
    from .timing import time_within_deviation
    from .tracking import track_rows
    mid, batch, poses, target = _scene(robot)
    solver = IkSolver(robot, rng=0)
    track_rows(robot, target, batch, solver.local, solver.tolerances)
    plan = plan_path(IkSolver(robot, rng=0), np.stack([poses[0], poses[0]]), seed=mid)
    avoid = IkSolver(robot, rng=0, timeout=0.01, collision=_collision(robot, target),
                     search=SearchParams(max_generations=2))
    plan_path(avoid, np.stack([poses[0], poses[0]]), seed=mid)
    if robot.max_velocity is not None and robot.max_acceleration is not None:
        q = plan.q if len(plan.q) else batch
        time_within_deviation(np.stack([q[0], 0.5 * (q[0] + batch[1]), batch[1]]),
                              lambda rows: robot.fk(rows)[:, :3, 3], 1e-3,
                              robot.max_velocity, robot.max_acceleration)


def _stage_modes(robot) -> None:
    """The redundancy modes' search with every joint goal, and with collision penalties."""
    from .modes import MODES, Goals, SearchParams
    from .solver import IkSolver
    mid, _, _, target = _scene(robot)
    modes = IkSolver(robot, rng=0, search=SearchParams(max_generations=2))
    for mode in MODES:
        modes.solve(target, seed=mid, mode=mode)
    modes.solve_many(target, 2, mode=Goals(distance=1.0, manipulability=1.0, limits=1.0))
    # a target inside an obstacle: the restarts, then the penalised search
    avoid = IkSolver(robot, rng=0, timeout=0.01, collision=_collision(robot, target),
                     search=SearchParams(max_generations=2))
    avoid.solve(target, seed=mid)
    avoid.solve(target, seed=mid, mode="distance")


def _stage_swarm(robot) -> None:
    """A target no start reaches within its cap: the swarm, its memetic step, the polish; then
    the same into a region (the swarm's region cost)."""
    from .pose_tolerance import PoseTolerance
    from .pso import PsoParams
    from .solver import IkSolver
    mid, _, _, target = _scene(robot)
    swarm = IkSolver(robot, PsoParams.preset("default", max_generations=10, restarts=0,
                                             start_iterations=1), rng=0, timeout=1.0)
    far = target.copy()
    far[:3, 3] *= 0.999 * robot.max_reach / max(np.linalg.norm(far[:3, 3]), 1e-9)
    swarm.solve(far, seed=mid)
    swarm.solve(far, seed=mid, tolerance=PoseTolerance(cone=0.1))


def _stage_paper(robot) -> None:
    """The paper preset (no library: random starts, the paper's cost and conversion)."""
    from .pso import PsoParams
    from .solver import IkSolver
    mid, _, _, target = _scene(robot)
    for preset in ("default", "paper"):
        solver = IkSolver(robot, PsoParams.preset(preset, max_generations=3), rng=0, timeout=1.0)
        solver.solve(target, seed=mid)
        solver.solve(target)
        solver.starts(target, 2)


def _stage_multi(robot) -> None:
    """Both tips of a tree at once: a solve with its collision model (the seed, and restarts
    from a seed far off), a relative goal with a region, a mode, solve_many, and a 4-point
    carried object; a serial robot warms the built-in sda20d_dual."""
    from .collision_sources import load_collision_model
    from .dual_path import plan_dual_path
    from .loading import load_robot
    from .multi import MultiGoals, MultiIkSolver, RelativeGoal, TipGoal
    from .pose_tolerance import PoseTolerance
    from .tree import RobotTree
    tree = robot if isinstance(robot, RobotTree) else load_robot("sda20d_dual")
    try:
        model = load_collision_model(tree, "sda20d_dual")[0] if tree.name == "sda20d_dual" \
            else None
    except Exception:  # noqa: BLE001 - the kernels warm without geometry too
        model = None
    home = tree.home if tree.home is not None else tree.mid
    poses = tree.fk(home)
    names = tree.tip_names
    goals = MultiGoals(tuple(TipGoal(n, p) for n, p in zip(names, poses)))
    solver = MultiIkSolver(tree, 0, timeout=0.5, collision=model)
    solver.solve(goals, seed=home)
    solver.solve(goals, seed=tree.mid + 0.3 * (tree.upper - tree.mid))
    solver.solve(goals, seed=home, mode="distance")
    solver.solve_many(goals, 2, seed=home)
    if len(names) > 1:
        held = MultiGoals((TipGoal(names[0], poses[0], tolerance=PoseTolerance(cone=0.1)),),
                          RelativeGoal(names[0], names[1],
                                       np.linalg.inv(poses[0]) @ poses[1]))
        solver.solve(held, seed=home)
        targets = np.repeat(poses[None, :2], 4, axis=0)
        targets[:, :, 2, 3] += np.linspace(0.0, 0.01, 4)[:, None]
        plan_dual_path(solver, names[:2], targets, home,
                       relative=np.linalg.inv(poses[0]) @ poses[1])


_RUNNERS = {"solve": _stage_solve, "paths": _stage_paths, "modes": _stage_modes,
            "swarm": _stage_swarm, "paper": _stage_paper, "multi": _stage_multi}


def _check(stages) -> tuple:
    stages = STAGES if stages is None else tuple(stages)
    unknown = [s for s in stages if s not in _RUNNERS]
    if unknown:
        raise ValueError(f"unknown warm-up stage(s) {unknown}; stages: {', '.join(STAGES)}")
    return stages


class _Ticker:
    """Calls progress every TICK seconds while a stage runs (a daemon thread)."""

    def __init__(self, stage: str, progress, before: int, tick: float = TICK):
        self._stage, self._progress, self._before, self._tick = stage, progress, before, tick
        self._stop = threading.Event()
        self._start = time.perf_counter()
        self._thread = threading.Thread(target=self._run, name=f"warmup-{stage}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(self._tick):
            count = compile_counts()[0] - self._before
            self._progress(f"still compiling stage {self._stage!r}: "
                           f"{time.perf_counter() - self._start:.0f} s, {count} signatures "
                           f"so far")

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def run_stage(robot, stage: str, progress=None, tick: float = TICK) -> tuple[int, int, float]:
    """Run one stage; returns (signatures compiled, loaded, seconds). ``progress(line)`` gets
    the first-start line (before a cold stage), the ticks and the stage's end if it
    compiled."""
    _check([stage])
    before = compile_counts()
    start = time.perf_counter()
    ticker = None
    if progress is not None:
        cold = cache_is_cold(stage)
        if cold is None:
            progress(f"loading or compiling kernels (stage {stage!r})")
        elif cold:
            progress(f"compiling kernels for this machine (stage {stage!r}): first start after "
                     f"an install, about {STAGE_SECONDS[stage]} s")
        ticker = _Ticker(stage, progress, before[0], tick)
    try:
        _RUNNERS[stage](robot)
    finally:
        if ticker is not None:
            ticker.stop()
    seconds = time.perf_counter() - start
    compiled, loaded = (now - then for now, then in zip(compile_counts(), before))
    if progress is not None and compiled:
        progress(f"stage {stage!r} ready: compiled {compiled} kernel signatures in "
                 f"{seconds:.1f} s")
    return compiled, loaded, seconds


def warm_up(robot, stages=None, progress=None) -> WarmUp:
    """Run the kernels of ``stages`` (names of :data:`STAGES`, in that order; None: all) once
    for ``robot`` with the argument types serving uses. ``progress(line)``: see
    :func:`run_stage`, then one summary line (the only one on a warm cache)."""
    stages = _check(stages)
    start = time.perf_counter()
    compiled = loaded = 0
    for stage in STAGES:
        if stage in stages:
            c, loaded_now, _ = run_stage(robot, stage, progress)
            compiled, loaded = compiled + c, loaded + loaded_now
    cache = _dispatchers()[0].stats.cache_path
    result = WarmUp(time.perf_counter() - start, compiled, loaded, cache,
                    tuple(s for s in STAGES if s in stages))
    if progress is not None:
        progress(result.summary())
    return result


class Background:
    """Stages warmed in a daemon thread (:func:`start_background`). ``ready(stage)``,
    ``wait(stage, timeout)``; a stage this handle was not given counts as ready (the caller
    warmed it, or it was never asked for). ``error``: the first exception a stage raised (it
    is also reported through progress; the other stages still run); ``errors``: by stage."""

    def __init__(self, robot, stages, progress=None, runner=None, stop=None):
        self.stages = _check(stages) if runner is None else tuple(stages)
        self._stop = stop                      # a threading.Event: no further stage once set
        self.errors: dict = {}
        self.result: WarmUp | None = None
        self._progress = progress
        self._real = runner is None
        self._runner = runner or (lambda stage: run_stage(robot, stage, progress))
        self._done: set = set()
        self._finished = False
        self._condition = threading.Condition()
        self._thread = threading.Thread(target=self._run, name="warmup", daemon=True)
        self._thread.start()

    @property
    def error(self) -> BaseException | None:
        return next(iter(self.errors.values()), None)

    def _run(self) -> None:
        start = time.perf_counter()
        compiled = loaded = 0
        try:
            for stage in self.stages:
                if self._stop is not None and self._stop.is_set():
                    break                              # shutting down: the rest is not needed
                try:
                    outcome = self._runner(stage)
                    if outcome:
                        compiled, loaded = compiled + outcome[0], loaded + outcome[1]
                except BaseException as error:     # kept for the node; the next stage runs
                    self.errors[stage] = error
                    if self._progress is not None:
                        self._progress(f"warm-up stage {stage!r} failed: "
                                       f"{type(error).__name__}: {error}")
                with self._condition:
                    self._done.add(stage)
                    self._condition.notify_all()
            if self._real and not self.errors:
                cache = _dispatchers()[0].stats.cache_path
                self.result = WarmUp(time.perf_counter() - start, compiled, loaded, cache,
                                     self.stages)
                if self._progress is not None:
                    self._progress(f"background {self.result.summary()}")
        finally:
            with self._condition:
                self._finished = True
                self._condition.notify_all()

    def ready(self, stage: str) -> bool:
        """Whether ``stage``'s kernels are compiled or loaded (False if it failed)."""
        if stage not in self.stages:
            _check([stage])
            return True
        with self._condition:
            return stage in self._done and stage not in self.errors

    def wait(self, stage: str, timeout: float | None = None) -> bool:
        """Block until ``stage`` is ready (True), it failed or the thread ended (False), or
        ``timeout`` [s] passed (False)."""
        if stage not in self.stages:
            return self.ready(stage)
        with self._condition:
            self._condition.wait_for(lambda: stage in self._done or self._finished, timeout)
            return stage in self._done and stage not in self.errors

    def join(self, timeout: float | None = None) -> bool:
        """Wait for every stage; True when the thread has ended."""
        self._thread.join(timeout)
        return not self._thread.is_alive()


def start_background(robot, stages=None, progress=None, stop=None) -> Background:
    """Warm ``stages`` (None: every stage) in a daemon thread; see :class:`Background`. Once
    ``stop`` (a threading.Event) is set, no further stage starts: a process that is shutting
    down joins the thread (:meth:`Background.join`) instead of exiting while it compiles or
    imports (a daemon thread holding numba's or the import machinery's locks at interpreter
    exit can hang it)."""
    return Background(robot, STAGES if stages is None else stages, progress, stop=stop)


def main(argv=None) -> int:
    import argparse
    from .loading import BUILTIN_ROBOTS, load_robot
    parser = argparse.ArgumentParser(prog="python -m pso_ik_ros.core.warmup",
                                     description="compile (or load) the kernels once")
    parser.add_argument("robots", nargs="*", help=f"default: {' '.join(BUILTIN_ROBOTS)}")
    parser.add_argument("--stages", default=",".join(STAGES),
                        help=f"comma-separated, of {','.join(STAGES)} (default: all)")
    args = parser.parse_args(argv)
    stages = [s for s in args.stages.split(",") if s]
    for name in args.robots or list(BUILTIN_ROBOTS):
        def say(line, name=name):
            print(f"[warmup] {name}: {line}", flush=True)
        robot = load_robot(name)
        serial = [s for s in stages if s != "multi"]
        for part in getattr(robot, "tips", (robot,)):     # a RobotTree: each tip's chain
            if serial:
                warm_up(part, serial, say)
        if "multi" in stages and hasattr(robot, "tips"):  # and the tree itself
            warm_up(robot, ["multi"], say)
    return 0


if __name__ == "__main__":
    sys.exit(main())
