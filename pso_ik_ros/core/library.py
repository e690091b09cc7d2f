"""The start library: configurations sampled once per robot, with their tool poses, pose
features and Jacobians, so that a cold solve starts from the ones whose poses lie nearest its
target without computing them (:meth:`.IkSolver.starts`; the nearest-row search is the kernel
:func:`.kernels.first_batch`)."""
from __future__ import annotations

import functools
import threading
import weakref
from dataclasses import dataclass

import numpy as np

from .robot import Robot
from .targets import random_configurations

# m^2 per unit of 3 - trace(R_t^T R) (4 at half a turn) when choosing library starts
START_ROTATION_WEIGHT = 0.3
_LIBRARIES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_LIBRARY_LOCK = threading.Lock()


@dataclass(frozen=True)
class StartLibrary:
    """Configurations q (size, n) [rad] sampled once per robot, with their tool poses
    (size, 3, 4) (the top rows), pose features (size, 13) and Jacobians (size, 6, n): a cold
    solve starts from the rows nearest its target without computing them."""

    q: np.ndarray
    tips: np.ndarray
    features: np.ndarray             # (size, 13): position, flattened rotation, |position|^2
    jacobians: np.ndarray

    @functools.cached_property
    def features_by_column(self) -> np.ndarray:
        """(13, size): the features as the kernels' nearest-row search reads them."""
        return np.ascontiguousarray(self.features.T, dtype=np.float32)


# no library: the first batch draws random starts
NO_LIBRARY = StartLibrary(np.zeros((0, 1)), np.zeros((0, 3, 4)), np.zeros((0, 13), np.float32),
                          np.zeros((0, 6, 1)))


def start_library(robot: Robot, size: int) -> StartLibrary:
    """The robot's library of ``size`` starts, drawn once (fixed seed, so solves repeat) and
    shared read-only by every solver of that robot, in any thread."""
    with _LIBRARY_LOCK:
        cached = _LIBRARIES.get(robot, {}).get(size)
        if cached is None:
            rng = np.random.default_rng(20210903)
            q = random_configurations(robot, size, rng)
            tips, jacobians = robot.fk_and_jacobian(q)
            position = tips[:, :3, 3]
            features = np.concatenate([position, tips[:, :3, :3].reshape(size, 9),
                                       np.einsum("ij,ij->i", position, position)[:, None]], 1)
            cached = StartLibrary(q, np.ascontiguousarray(tips[:, :3]), features,
                                  np.ascontiguousarray(jacobians))
            _LIBRARIES.setdefault(robot, {})[size] = cached
        return cached
