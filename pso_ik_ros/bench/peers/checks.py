"""How every peer is judged by OUR forward kinematics: its own FK against ours when it is set up
(a peer that disagrees is excluded, never timed), and each answer it gives (both tolerances,
inside our limits)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ...core import PoseTolerance, pose_errors
from ...core.local import region_errors
from ...core.targets import random_configurations
from ..common import ORIENTATION_TOLERANCE, POSITION_TOLERANCE
from .adapters import Peer, Unavailable

LIMIT_SLACK = 1e-9               # [rad] joints this far outside our limits still count as inside
FK_TOLERANCE = 1e-9              # [m, and unitless on rotation entries] peer FK vs ours
FK_CHECKS = 5                    # random configurations of the FK cross-check


def fk_disagreement(robot, fk: Callable, rng, count: int = FK_CHECKS) -> float:
    """Largest difference between a peer's FK and ours at ``count`` random configurations:
    position [m] and rotation-matrix entries, whichever is larger."""
    rng = np.random.default_rng(rng)
    worst = 0.0
    for q in random_configurations(robot, count, rng):
        theirs = np.asarray(fk(q), dtype=float)
        if theirs.shape != (4, 4) or not np.all(np.isfinite(theirs)):
            return math.inf
        worst = max(worst, float(np.max(np.abs(theirs[:3, :4] - robot.fk(q)[:3, :4]))))
    return worst


def judge(robot, target, q, region: PoseTolerance | None = None
          ) -> tuple[bool, float, float, bool]:
    """(success, position error [m], orientation error [rad], inside limits) by our FK;
    ``region``: the errors are the distances outside that region about ``target``
    (:func:`.core.local.region_errors`: outside its box [m], outside its rotation bounds or
    cone [rad])."""
    if q is None:
        return False, math.nan, math.nan, True
    q = np.asarray(q, dtype=float)
    if q.shape != (robot.dof,) or not np.all(np.isfinite(q)):
        return False, math.nan, math.nan, True
    inside = bool(np.all(q >= robot.lower - LIMIT_SLACK)
                  and np.all(q <= robot.upper + LIMIT_SLACK))
    if region is None:
        position, angle = (float(e) for e in pose_errors(target, robot.fk(q)))
    else:
        position, angle = region_errors(target, robot.fk(q), region)
    ok = inside and position <= POSITION_TOLERANCE and angle <= ORIENTATION_TOLERANCE
    return ok, position, angle, inside


@dataclass
class Setup:
    """How one solver was set up for one robot: version, settings, FK check [m], status."""

    solver: str
    robot: str
    status: str                   # "ok", "not available: ...", "excluded: ..."
    version: str = ""
    note: str = ""
    fk_gap: float | None = None   # largest FK difference from ours (None: not checked)


def setup_peer(name: str, factory: Callable, robot, urdf: str, seed: int, workdir: str,
               check_seed: int) -> tuple[Peer | None, Setup]:
    """Build one peer and cross-check its FK against ours; the Peer is None unless usable."""
    try:
        peer = factory(robot, urdf, seed, workdir)
    except Unavailable as exc:
        return None, Setup(name, robot.name, f"not available: {exc}")
    except Exception as exc:              # a peer that breaks on our URDF is a finding too
        first = str(exc).splitlines()[0] if str(exc) else ""
        return None, Setup(name, robot.name, f"not available: {type(exc).__name__}: {first}")
    try:
        gap = fk_disagreement(robot, peer.fk, check_seed)
    except Exception as exc:
        gap = math.inf
        peer.note += f" (its FK raised {type(exc).__name__})"
    setup = Setup(name, robot.name, "ok", peer.version, peer.note, gap)
    if not gap <= FK_TOLERANCE:
        setup.status = f"excluded: its FK differs from ours by {gap:.3g} (> {FK_TOLERANCE:g})"
        return None, setup
    return peer, setup
