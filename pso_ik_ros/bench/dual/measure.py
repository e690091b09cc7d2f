"""The dual run: every solver on the same targets and seeds, timed call by call and judged by
OUR FK on every tip (both tolerances, inside our limits); the clearance of every answer when a
collision model is given."""
from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

from ...core import pose_errors
from ..common import ORIENTATION_TOLERANCE, POSITION_TOLERANCE, progress_bar
from ..peers.adapters import Unavailable
from ..peers.checks import FK_TOLERANCE, LIMIT_SLACK, Setup
from ..peers.measure import solver_seed
from .cases import DualCases, dual_cases
from .solvers import BUDGET, FACTORIES, SOLVERS, DualPeer
from .urdf import urdf_from_tree

WARM_OFFSET = 10.0               # [m] the unreachable warm-up target: the tips moved this far
FK_CHECKS = 5                    # random configurations of each peer's FK cross-check


@dataclass
class DualRow:
    """One solver: per target its time [s], success, and per tip the position [m] and
    orientation [rad] errors by our FK (NaN when no joints); clearance [m] (NaN without a
    model or an answer)."""

    solver: str
    tips: tuple[str, ...]
    status: str = "ok"
    times: list = field(default_factory=list)
    success: list = field(default_factory=list)
    position_errors: list = field(default_factory=list)      # (T,) per target
    orientation_errors: list = field(default_factory=list)   # (T,) per target
    clearance: list = field(default_factory=list)
    no_answer: int = 0
    outside_limits: int = 0
    unsolved_why: dict = field(default_factory=dict)          # the solver's word -> count

    @property
    def poses(self) -> int:
        return len(self.times)

    @property
    def solved(self) -> int:
        return int(sum(self.success))


def judge(tree, targets, q, collision=None) -> tuple[bool, np.ndarray, np.ndarray, bool, float]:
    """An answer q (N,) [rad] or None for targets (T, 4, 4), judged by our FK (``tree.fk``):
    (success, position errors (T,) [m], orientation errors (T,) [rad], inside our limits,
    clearance [m] by ``collision`` or NaN). Success: joints inside our limits and every tip
    within 1e-6 m and 1e-5 rad."""
    tips = len(tree.tips)
    nothing = (False, np.full(tips, np.nan), np.full(tips, np.nan), True, math.nan)
    if q is None:
        return nothing
    q = np.asarray(q, dtype=float)
    if q.shape != (tree.dof,) or not np.all(np.isfinite(q)):
        return nothing
    inside = bool(np.all(q >= tree.lower - LIMIT_SLACK) and np.all(q <= tree.upper + LIMIT_SLACK))
    position, angle = pose_errors(targets, tree.fk(q))
    clearance = math.nan if collision is None else float(collision.clearance(q[None])[0][0])
    ok = inside and bool(np.all(position <= POSITION_TOLERANCE)
                         and np.all(angle <= ORIENTATION_TOLERANCE))
    return ok, np.asarray(position), np.asarray(angle), inside, clearance


def record(tree, targets, q, elapsed, row: DualRow, collision=None, why: str = "") -> bool:
    """One answer judged by :func:`judge` into ``row`` (``why``: the solver's own word on an
    answer our judge fails, counted); whether it solved."""
    ok, position, angle, inside, clearance = judge(tree, targets, q, collision)
    row.times.append(elapsed)
    row.success.append(ok)
    row.position_errors.append(position)
    row.orientation_errors.append(angle)
    row.clearance.append(clearance)
    row.no_answer += q is None
    row.outside_limits += not inside
    if not ok and why:
        row.unsolved_why[why] = row.unsolved_why.get(why, 0) + 1
    return ok


def fk_disagreement(tree, fk, rng, count: int = FK_CHECKS) -> float:
    """Largest difference between a peer's FK of every tip and ours at ``count`` random
    configurations: position [m] and rotation-matrix entries, whichever is larger."""
    rng = np.random.default_rng(rng)
    worst = 0.0
    for q in tree.lower + rng.random((count, tree.dof)) * (tree.upper - tree.lower):
        theirs = np.asarray(fk(q), dtype=float)
        if theirs.shape != (len(tree.tips), 4, 4) or not np.all(np.isfinite(theirs)):
            return math.inf
        worst = max(worst, float(np.max(np.abs(theirs[:, :3, :4] - tree.fk(q)[:, :3, :4]))))
    return worst


def setup_peer(name, factory, tree, urdf, seed, workdir, budget, collision,
               check_seed) -> tuple[DualPeer | None, Setup]:
    """Build one peer, cross-check its FK against ours (excluded beyond FK_TOLERANCE) and
    solve two untimed targets from mid-range: home's tip poses, and the same moved 10 m away
    (unreachable: a solver's give-up path runs once before the timing too); the peer is None
    unless usable."""
    try:
        peer = factory(tree, urdf, seed, workdir, budget, collision)
    except Unavailable as exc:
        return None, Setup(name, tree.name, f"not available: {exc}")
    except Exception as exc:              # a peer that breaks on our URDF is a finding too
        first = str(exc).splitlines()[0] if str(exc) else ""
        return None, Setup(name, tree.name, f"not available: {type(exc).__name__}: {first}")
    gap = fk_disagreement(tree, peer.fk, check_seed)
    setup = Setup(name, tree.name, "ok", peer.version, peer.note, gap)
    if not gap <= FK_TOLERANCE:
        setup.status = f"excluded: its FK differs from ours by {gap:.3g} (> {FK_TOLERANCE:g})"
        return None, setup
    warm = tree.home if tree.home is not None else tree.mid
    far = tree.fk(warm)
    peer.solve(far.copy(), tree.mid.copy())
    far[:, :3, 3] += WARM_OFFSET
    peer.solve(far, tree.mid.copy())
    return peer, setup


def run_benchmark(tree, count: int, seed: int = 0, solvers=SOLVERS, budget: float = BUDGET,
                  collision=None, factories: dict | None = None, progress: bool = False,
                  cases: DualCases | None = None) -> tuple[list[DualRow], list[Setup], DualCases]:
    """Every solver on ``count`` dual targets (:func:`.cases.dual_cases`, or ``cases``), the
    same seeds for all, every solver on each target before the next, in a seeded random
    order. ``factories`` adds or replaces solvers by name."""
    factories = dict(FACTORIES, **(factories or {}))
    cases = cases if cases is not None else dual_cases(tree, count, seed, collision)
    urdf = urdf_from_tree(tree)
    rows = {name: DualRow(name, tree.tip_names) for name in solvers}
    setups, peers = [], {}
    with tempfile.TemporaryDirectory(prefix="pso-ik-dual-") as workdir:
        for k, name in enumerate(solvers):
            peer, setup = setup_peer(name, factories[name], tree, urdf,
                                     solver_seed(seed, tree.name, k), workdir, budget, collision,
                                     seed + 7)
            setups.append(setup)
            rows[name].status = setup.status
            if peer is not None:
                peers[name] = peer
        shuffle = np.random.default_rng(len(cases.targets))
        order = list(peers)
        for i in progress_bar(range(len(cases.targets)), tree.name, "target", progress):
            for name in shuffle.permutation(order) if order else ():
                start = time.perf_counter()
                q = peers[name].solve(cases.targets[i], cases.seeds[i].copy())
                elapsed = time.perf_counter() - start
                why = peers[name].why() if peers[name].why is not None else ""
                record(tree, cases.targets[i], q, elapsed, rows[name], collision, why)
    return [rows[name] for name in solvers], setups, cases
