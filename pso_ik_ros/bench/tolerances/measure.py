"""The run: every solver on the same targets and seeds of every robot and pose set, interleaved
per target in a seeded random order, each answer judged by our FK against the target's
tolerance (:func:`..peers.judge` with the region)."""
from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

from ...core import load_robot, urdf_from_robot
from ..common import ROBOTS, progress_bar
from ..peers import Peer, Row, setup_peer, trac_ik_with
from ..peers.adapters import TRAC_IK_TIMEOUT, ours, rtb_lm_with
from ..peers.checks import Setup
from ..peers.measure import record, solver_seed
from .cases import POSE_SETS, TOLERANCES, Cases, pose_cases, spin_z

SPIN_GRID = 36                     # spin angles of the Descartes-style grid (every 10 degrees)
FREE_Z = (1.0, 1.0, 1.0, 1.0, 1.0, 0.0)     # ik_LM mask: the error's rotation about z free
OURS_TOLERANCE, OURS_FIXED = "ours-tolerance", "ours-fixed"
TRAC_FIXED, TRAC_GRID = "trac-ik-fixed", "trac-ik-grid"
LM_BASE, LM_TARGET = "ik-lm-mask-base", "ik-lm-mask-target"
SOLVERS = (OURS_TOLERANCE, OURS_FIXED, TRAC_FIXED, TRAC_GRID, LM_BASE, LM_TARGET)
FIXED = (OURS_FIXED, TRAC_FIXED)   # solved at the exact target, judged in its tolerance
NO_MASK = ("not expressible: a mask weight frees an error component (0) or fixes it (> 0); "
           "no weight bounds the tilt to a cone or the position to a 1 mm box")


@dataclass
class ToleranceRow(Row):
    """A peers :class:`..peers.Row` (``targets``: the pose set; ``times`` [s] per target;
    ``position_errors``, ``orientation_errors``: the distances outside the tolerance [m, rad]
    of each answer with joints) plus: ``success`` per such answer, and for the spin grid the
    solves until the first success (``tries``, all N when none succeeds) and the time of all N
    (``all_times`` [s])."""

    success: list = field(default_factory=list)
    tries: list = field(default_factory=list)
    all_times: list = field(default_factory=list)


class SpinGrid:
    """Descartes' way with a free spin, for one pose: the target spun about its z axis by
    2 pi k / ``count``, k = 0 .. count - 1, each solved in turn by ``peer`` from the same seed;
    the first answer the peer reports is the grid's answer."""

    def __init__(self, peer: Peer, count: int):
        if count < 1:
            raise ValueError(f"SpinGrid: count must be >= 1, got {count}")
        self.peer, self.count = peer, count
        self.spins = [spin_z(2.0 * math.pi * k / count) for k in range(count)]

    def run(self, target: np.ndarray, seed: np.ndarray
            ) -> tuple[np.ndarray | None, int, float, float]:
        """(first answer or None, solves until it (count when none), the time until it [s],
        the time of all count solves [s]): all are solved, the first answer's time and the
        worst case, every angle, both from the same run."""
        first, tries, until = None, self.count, math.nan
        elapsed = 0.0
        for k, spin in enumerate(self.spins):
            start = time.perf_counter()
            q = self.peer.solve(target @ spin, seed)
            elapsed += time.perf_counter() - start
            if first is None and q is not None:
                first, tries, until = q, k + 1, elapsed
        return first, tries, (elapsed if first is None else until), elapsed


def factories(tolerance) -> dict:
    """The adaptors by solver name; ours with ``tolerance`` solves into the set's region."""
    return {OURS_TOLERANCE: ours("default", tolerance), OURS_FIXED: ours("default"),
            TRAC_FIXED: trac_ik_with(TRAC_IK_TIMEOUT), TRAC_GRID: trac_ik_with(TRAC_IK_TIMEOUT),
            LM_BASE: rtb_lm_with(FREE_Z), LM_TARGET: rtb_lm_with(FREE_Z, target_frame=True)}


def expressible(solver: str, set_name: str) -> str:
    """'ok', or why ``solver`` cannot be given the set's tolerance (a table row)."""
    return NO_MASK if solver in (LM_BASE, LM_TARGET) and set_name != "free-spin" else "ok"


def run_benchmark(robots=ROBOTS, sets=POSE_SETS, targets: int = 1000, grid: int = SPIN_GRID,
                  seed: int = 0, solvers=SOLVERS, progress: bool = False
                  ) -> tuple[list[ToleranceRow], list[Setup], list[Cases]]:
    """Every solver on every robot and pose set; the rows, how each solver was set up, and the
    cases (targets, construction configurations, seeds)."""
    rows: list[ToleranceRow] = []
    setups: list[Setup] = []
    all_cases: list[Cases] = []
    for robot_name in robots:
        robot = load_robot(robot_name)
        urdf = urdf_from_robot(robot)
        with tempfile.TemporaryDirectory(prefix="pso-ik-tolerances-") as workdir:
            def set_up(name, factory):
                peer, setup = setup_peer(name, factory, robot, urdf,
                                         solver_seed(seed, robot_name, SOLVERS.index(name)),
                                         workdir, seed + 7)
                setups.append(setup)
                return peer, setup.status

            # one of each per robot; ours with a tolerance once per set (its region)
            made = factories(None)
            shared = {name: set_up(name, made[name]) for name in solvers
                      if name != OURS_TOLERANCE}
            for set_name in sets:
                built = dict(shared)
                if OURS_TOLERANCE in solvers:
                    built[OURS_TOLERANCE] = set_up(
                        OURS_TOLERANCE, factories(TOLERANCES[set_name])[OURS_TOLERANCE])
                peers: dict[str, Peer] = {}
                table: dict[str, ToleranceRow] = {}
                for name in solvers:
                    peer, status = built[name]
                    if expressible(name, set_name) != "ok":
                        peer, status = None, expressible(name, set_name)
                    if peer is not None:
                        peers[name] = peer
                    table[name] = ToleranceRow(name, robot_name, set_name, status=status)
                chosen = pose_cases(robot, set_name, targets, seed)
                all_cases.append(chosen)
                _run_set(robot, chosen, peers, table, grid, progress)
                rows += [table[name] for name in solvers]
    return rows, setups, all_cases


def _run_set(robot, chosen: Cases, peers: dict[str, Peer], table, grid: int,
             progress: bool) -> None:
    """Each target solved by every solver (the grid: :class:`SpinGrid`) before the next, in a
    seeded random order, timed and judged into ``table``."""
    order = list(peers)
    if not order:
        return
    spin_grid = SpinGrid(peers[TRAC_GRID], grid) if TRAC_GRID in peers else None
    # untimed: one solve each at the home pose first (the kernels' first call in a process
    # loads or compiles them; a peer's first call allocates)
    for peer in peers.values():
        peer.solve(robot.fk(robot.home), robot.mid)
    shuffle = np.random.default_rng(len(chosen.targets))
    iterator = progress_bar(range(len(chosen.targets)), f"{robot.name} {chosen.name}",
                            "target", progress)
    for i in iterator:
        target, q0 = chosen.targets[i], chosen.seeds[i]
        for name in shuffle.permutation(order):
            row = table[name]
            if name == TRAC_GRID:
                q, tries, elapsed, every = spin_grid.run(target, q0)
                row.tries.append(tries)
                row.all_times.append(every)
            else:
                start = time.perf_counter()
                q = peers[name].solve(target, q0)
                elapsed = time.perf_counter() - start
            ok, _, recorded = record(robot, target, q, elapsed, row, chosen.tolerance)
            if recorded:
                row.success.append(ok)
