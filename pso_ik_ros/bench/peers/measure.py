"""The run: every solver on the same targets of every robot, timed call by call and judged by
our FK (:mod:`.checks`): the cold sets interleaved per pose, the square tracked by each solver
in turn."""
from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

from ...core import load_robot, random_targets, square_path, tool_down_targets, urdf_from_robot
from ..common import ROBOTS, SQUARE, progress_bar
from .adapters import FACTORIES, SLOW_SOLVERS, SOLVERS, Peer
from .checks import Setup, judge, setup_peer

TARGET_SETS = ("random", "tool-down", "square")
SQUARE_ROUNDS = 3      # the tracked square is run this many times per solver, in turns


@dataclass
class Row:
    """One solver x robot x target set: counts, times [s], median errors [m, rad], status."""

    solver: str
    robot: str
    targets: str
    status: str = "ok"            # "ok", "not available: ...", "excluded: ..."
    times: list = field(default_factory=list)
    position_errors: list = field(default_factory=list)
    orientation_errors: list = field(default_factory=list)
    solved: int = 0
    no_answer: int = 0            # calls that returned no joints
    outside_limits: int = 0       # answers outside our joint limits (counted as failures)

    @property
    def poses(self) -> int:
        return len(self.times)


def target_sets(robot, count: int, square_poses: int, seed: int) -> dict[str, np.ndarray]:
    """The three target sets for one robot: (N, 4, 4) each, the same for every solver."""
    square = square_path(robot.fk(robot.home), **SQUARE)[:square_poses]
    return {"random": random_targets(robot, count, seed),
            "tool-down": tool_down_targets(robot, count, seed + 1),
            "square": square}


def solver_seed(seed: int, robot_name: str, k: int) -> int:
    """A seed for solver k's own randomness, independent of the target sets' streams (a solver
    seeded like the targets would draw the target's own joints as its first guess)."""
    entropy = (seed, sum(map(ord, robot_name)), k + 1)
    return int(np.random.SeedSequence(entropy).generate_state(1)[0])


def run_benchmark(robots=ROBOTS, solvers=SOLVERS, sets=TARGET_SETS, targets: int = 200,
                  slow_targets: int = 50, square_poses: int = 100, seed: int = 0,
                  factories: dict | None = None,
                  progress: bool = False) -> tuple[list[Row], list[Setup]]:
    """Every solver on every robot and target set, interleaved per target.

    Cold sets: ``targets`` poses (``slow_targets`` for the paper preset and pyswarms, the first
    of the same set), every solver seeded with the mid-range configuration, as the node seeds a
    request that carries none when it has no solution yet. The square (SQUARE_ROUNDS times):
    ``square_poses`` poses from the home pose, each solver seeded
    with its own previous answer (home for the first). ``factories`` adds or replaces adaptors
    by name. Returns the result rows and how each solver was set up.
    """
    factories = dict(FACTORIES, **(factories or {}))
    rows: list[Row] = []
    setups: list[Setup] = []
    for robot_name in robots:
        robot = load_robot(robot_name)
        urdf = urdf_from_robot(robot)
        peers: dict[str, Peer] = {}
        status: dict[str, str] = {}
        with tempfile.TemporaryDirectory(prefix="pso-ik-peers-") as workdir:
            for k, name in enumerate(solvers):
                peer, setup = setup_peer(name, factories[name], robot, urdf,
                                         solver_seed(seed, robot_name, k), workdir, seed + 7)
                setups.append(setup)
                status[name] = setup.status
                if peer is not None:
                    peers[name] = peer
            for set_name, poses in target_sets(robot, targets, square_poses, seed).items():
                if set_name not in sets:
                    continue
                table = {name: Row(name, robot_name, set_name, status=status[name])
                         for name in solvers}
                _run_set(robot, set_name, poses, peers, table, slow_targets, progress)
                rows += [table[name] for name in solvers]
    return rows, setups


def _run_set(robot, set_name, poses, peers, table, slow_targets, progress) -> None:
    """Cold sets: every solver on each pose before the next pose, in a seeded random order
    (machine noise and the caches' state fall on all alike). The square is tracking, which a user
    does in a loop of calls to
    one solver: each solver tracks the whole square, solvers in turns, SQUARE_ROUNDS times."""
    order = list(peers)
    if not order:
        return
    if set_name == "square":
        for k in range(SQUARE_ROUNDS * len(order)):
            name = order[k % len(order)] if (k // len(order)) % 2 == 0 else \
                order[::-1][k % len(order)]
            previous = robot.home
            for target in poses:
                q = _timed(robot, target, peers[name], previous, table[name])
                if q is not None:
                    previous = q
        return
    iterator = progress_bar(range(len(poses)), f"{robot.name} {set_name}", "pose", progress)
    shuffle = np.random.default_rng(len(poses))
    for i in iterator:
        # Interleave: every solver on this pose before the next pose, in a seeded random order,
        # so that each follows every other equally often (the one before leaves the caches cold
        # or warm: a fixed rotation made one solver always follow the same other one).
        for name in shuffle.permutation(order):
            if name in SLOW_SOLVERS and i >= slow_targets:
                continue
            # the node's cold seed: mid-range
            _timed(robot, poses[i], peers[name], robot.mid, table[name])


def record(robot, target, q, elapsed, row, region=None) -> tuple[bool, bool, bool]:
    """An answer q (n,) [rad] (or None) of a solve that took ``elapsed`` [s], judged by our FK
    (outside ``region``, a PoseTolerance, when given) into ``row``: (solved, inside the limits,
    whether it had errors to record)."""
    ok, position, angle, inside = judge(robot, target, q, region)
    row.times.append(elapsed)
    row.solved += ok
    row.no_answer += q is None
    row.outside_limits += not inside
    recorded = not math.isnan(position)
    if recorded:
        row.position_errors.append(position)
        row.orientation_errors.append(angle)
    return ok, inside, recorded


def _timed(robot, target, peer, seed, row) -> np.ndarray | None:
    """One timed solve judged by our FK into ``row``; the joints if usable as the next seed."""
    start = time.perf_counter()
    q = peer.solve(target, seed)
    _, inside, _ = record(robot, target, q, time.perf_counter() - start, row)
    if q is None or not inside:
        return None
    return np.clip(np.asarray(q, float), robot.lower, robot.upper)
