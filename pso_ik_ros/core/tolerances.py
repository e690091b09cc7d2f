"""The solution test: when a pose counts as reached, kept apart from any cost (pick_ik's
``make_is_solution_test_fn``: "good enough" is a threshold on the pose error, not on a weighted
sum)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tolerances:
    """A pose is reached when its position error is within ``position`` [m] and its orientation
    error (the geodesic angle) within ``orientation`` [rad]; ``position_only``: the orientation
    is free (a symmetric tool), in the test and in the search.

    :meth:`met` is the test on errors computed in Python; the kernels apply the same test to
    every Levenberg-Marquardt row (:func:`.local.lm_config` writes these fields into their
    settings). A new kind of tolerance (a box or a cone about the target) is a field here, read
    by both.
    """

    position: float = 1e-6               # largest position error of a solution [m]
    orientation: float = 1e-5            # largest orientation error, geodesic angle [rad]
    position_only: bool = False          # ignore the orientation (a symmetric tool)

    def __post_init__(self) -> None:
        if not (self.position > 0 and self.orientation > 0):
            raise ValueError("Tolerances: the position and orientation tolerances must be > 0 "
                             "(metres, radians)")

    def met(self, position_error, orientation_error):
        """Whether errors [m], [rad] are within the tolerances: floats give a bool, arrays (any
        shape, broadcast) a bool array. NaN is never within."""
        ok = np.less_equal(position_error, self.position)
        if not self.position_only:
            ok = ok & np.less_equal(orientation_error, self.orientation)
        return bool(ok) if np.ndim(ok) == 0 else ok
