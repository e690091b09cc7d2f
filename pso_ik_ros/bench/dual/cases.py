"""The dual bench's robot and targets: the 15-DOF SDA20D tree, random dual targets (every tip's
pose at random configurations, collision-free when a model is given) and their seeds (other
random configurations), the same for every solver."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...core import load_robot
from ...core.collision_sources import load_collision_model
from ...core.targets import random_configurations
from ...core.tree import RobotTree

TREE = "sda20d_dual"
DRAWS = 1000          # configurations drawn per try when a collision model rejects some
MARGIN = 0.01         # [m] the clearance a drawn configuration keeps: the node's (and
                      # MultiIkSolver's default) collision_margin, so a target's own
                      # configuration is an answer the solver may give


def dual_tree() -> RobotTree:
    """The SDA20D as one 15-DOF tree: the built-in ``load_robot("sda20d_dual")`` (the paper's
    right arm with the turntable, and its mirror image in the torso's sagittal plane)."""
    tree = load_robot(TREE)
    if not isinstance(tree, RobotTree):
        raise TypeError(f"dual_tree: load_robot({TREE!r}) gave a {type(tree).__name__}, "
                        f"not a RobotTree")
    return tree


def dual_collision_model(tree):
    """The tree's own collision model, ``load_collision_model(tree, "sda20d_dual")`` (arm to
    arm, arm to torso and base), and a line for the page saying which; ValueError when the
    built-in file has none (it must: the bench judges clearance by it)."""
    model, warnings = load_collision_model(tree, TREE)
    if model is None:
        raise ValueError(f"dual_collision_model: {TREE!r} has no collision model")
    note = (f"{type(model).__name__} of the built-in {TREE} (core.collision_sources."
            f"load_collision_model(tree, {TREE!r}))")
    return model, note + (f"; warnings: {'; '.join(warnings)}." if warnings else ".")


@dataclass
class DualCases:
    """configurations (M, N) [rad] whose tip poses are the targets (M, T, 4, 4) [m]; seeds
    (M, N) [rad], another random configuration per target; clearance (M,) [m] of the
    configurations (NaN without a collision model)."""

    configurations: np.ndarray
    targets: np.ndarray
    seeds: np.ndarray
    clearance: np.ndarray


def collision_free(tree, count: int, rng, collision=None,
                   margin: float = MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """``count`` random configurations (count, N) in the limits, with clearance >= ``margin``
    [m] (and > 0) by ``collision.clearance`` when a model is given, and their clearances
    (count,) [m] (NaN without a model). RuntimeError after 100 draws of DRAWS without
    enough."""
    rng = np.random.default_rng(rng)
    if collision is None:
        return random_configurations(tree, count, rng), np.full(count, np.nan)
    kept, clear = [], []
    for _ in range(100):
        draw = random_configurations(tree, DRAWS, rng)
        distance = np.asarray(collision.clearance(draw)[0], dtype=float)
        keep = (distance > 0) & (distance >= margin)
        kept.append(draw[keep])
        clear.append(distance[keep])
        if sum(len(k) for k in kept) >= count:
            return np.concatenate(kept)[:count], np.concatenate(clear)[:count]
    raise RuntimeError(f"collision_free: fewer than {count} collision-free configurations in "
                       f"{100 * DRAWS} draws")


def dual_cases(tree, count: int, seed: int, collision=None) -> DualCases:
    """``count`` dual targets and seeds, both random configurations clear by ``collision``
    (:func:`collision_free`); targets from stream ``seed``, seeds from ``seed + 1`` (a seed
    never is the target's own configuration)."""
    q, clearance = collision_free(tree, count, seed, collision)
    seeds, _ = collision_free(tree, count, seed + 1, collision)
    return DualCases(q, tree.fk(q), seeds, clearance)
