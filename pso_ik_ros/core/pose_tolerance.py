"""A semi-constrained goal: the region of tool poses, about a target and in the target's frame,
that all count as the target (issue 23). TRAC-IK's per-axis bounds, plus a cone.

- ``position`` (3,): half-widths of a box along the target's x, y, z [m]; ``inf``: that axis is
  free.
- ``rotation`` (3,): half-widths [rad] of the tool's rotation relative to the target, as the
  rotation vector of R_target^T R_tool (the target's frame), per component, TRAC-IK's model:
  (0, 0, pi) leaves the spin about the tool's z axis free; pi (or more) frees that component.
- ``cone`` [rad]: instead of ``rotation``, the tool's z axis within this angle of the target's
  z axis, with any spin about it; 0: no cone.

Position-only is ``rotation=(pi, pi, pi)`` (or ``cone=pi``); orientation-only is
``position=(inf, inf, inf)``. The zero tolerance (:data:`EXACT`, the default) is the fixed
pose, exactly as without one.

Distinct from :class:`.tolerances.Tolerances`: that is how close a solution must come to the
region (1 µm / 1e-5 rad by default), this is the region.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def _triple(name: str, value) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in np.asarray(value, dtype=float).reshape(-1))
    except (TypeError, ValueError):
        raise ValueError(f"PoseTolerance: {name} must be 3 numbers, got {value!r}") from None
    if len(values) != 3:
        raise ValueError(f"PoseTolerance: {name} must be 3 numbers (x, y, z), got "
                         f"{len(values)}")
    return values


@dataclass(frozen=True)
class PoseTolerance:
    """The region about a target, in its frame (see the module's docstring). Refused by name
    (ValueError): a NaN or negative half-width, a cone over pi or NaN, a cone together with
    rotation bounds, and a region that fixes nothing (every position axis and the whole
    orientation free)."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)   # box half-widths [m]; inf: free
    rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)   # rotation-vector bounds [rad]
    cone: float = 0.0                                        # tool z cone half-angle [rad]

    def __post_init__(self) -> None:
        position, rotation = _triple("position", self.position), _triple("rotation", self.rotation)
        for name, values in (("position", position), ("rotation", rotation)):
            for axis, v in zip("xyz", values):
                if math.isnan(v) or v < 0.0:
                    raise ValueError(f"PoseTolerance: {name}.{axis} must be >= 0 (a half-width; "
                                     f"{'inf' if name == 'position' else 'pi'}: free), got {v}")
        try:
            cone = float(self.cone)
        except (TypeError, ValueError):
            raise ValueError(f"PoseTolerance: cone must be a number [rad], got "
                             f"{self.cone!r}") from None
        if math.isnan(cone) or not 0.0 <= cone <= math.pi:
            raise ValueError(f"PoseTolerance: cone must be in [0, pi] rad (a half-angle), got "
                             f"{cone}")
        if cone > 0.0 and any(v > 0.0 for v in rotation):
            raise ValueError("PoseTolerance: give rotation bounds or a cone, not both (cone "
                             f"{cone} rad, rotation {rotation})")
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "rotation", tuple(min(v, math.pi) for v in rotation))
        object.__setattr__(self, "cone", cone)
        if self.position_free and self.orientation_free:
            raise ValueError("PoseTolerance: nothing is fixed (every position axis free and the "
                             "orientation free): no pose to solve for")

    @property
    def exact(self) -> bool:
        """The fixed pose: every half-width 0 and no cone."""
        return not any(self.position) and not any(self.rotation) and self.cone == 0.0

    @property
    def reach(self) -> float:
        """How far [m] a position inside the box may lie from the target's: the length of the
        half-widths (inf with a free axis, 0 for the exact pose)."""
        return math.hypot(*self.position)

    @property
    def position_free(self) -> bool:
        """Every position axis free (orientation-only)."""
        return all(math.isinf(v) for v in self.position)

    @property
    def orientation_free(self) -> bool:
        """Any orientation is inside (position-only)."""
        return self.cone >= math.pi or all(v >= math.pi for v in self.rotation)

    @property
    def spin_free(self) -> bool:
        """Any spin about the tool's z axis is inside (a cone, or rotation.z = pi)."""
        return self.cone > 0.0 or self.rotation[2] >= math.pi

    @classmethod
    def free_spin(cls, position: float = 0.0) -> "PoseTolerance":
        """The tool may spin freely about its z axis (a torch, a spindle, a suction cup);
        ``position``: the same box half-width on every axis [m]."""
        return cls(position=(position,) * 3, rotation=(0.0, 0.0, math.pi))


EXACT = PoseTolerance()
