"""The splitmix64 generator of every kernel: ``rng`` (1,) uint64, the state, owned by the caller
(:mod:`..local`, :mod:`..pso`)."""
from __future__ import annotations

import numpy as np
from numba import njit

from .layout import JIT

# ------------------------------------------------------------------------------- random


_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_MIX1, _MIX2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)


@njit(inline="always", **JIT)
def _mix(z):
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(**JIT)
def uniforms(rng, out):
    """Fill out (m,) with the next m draws of :func:`uniform`, in a loop that vectorises
    (splitmix64 is counter-based: draw i mixes state + (i + 1) * gamma)."""
    base = rng[0]
    m = out.shape[0]
    for i in range(m):
        out[i] = _mix(base + np.uint64(i + 1) * _GAMMA)
    rng[0] = base + np.uint64(m) * _GAMMA


@njit(inline="always", **JIT)
def uniform(rng):
    """One double in [0, 1) from the splitmix64 state rng (1,) uint64, advanced in place."""
    z = rng[0] + _GAMMA
    rng[0] = z
    return _mix(z)
