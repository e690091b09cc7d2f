"""One serial chain: fixed transforms and joint axes; forward kinematics and Jacobian.

Every robot, whether read from DH rows or from a URDF, is one :class:`Chain`::

    T(q) = base @ M_1(q_1) @ after_1 @ M_2(q_2) @ after_2 @ ... @ M_n(q_n) @ after_n

``M_i`` is the motion of joint i about (revolute) or along (prismatic) its unit ``axis`` in the
joint frame; ``base`` and ``after_i`` are constant. Internally each joint frame is turned so
that its axis is z (as in DH), which keeps the Jacobian a column read-out; the compiled kernels
of :mod:`.kernels` do the arithmetic, one configuration after another. Lengths are metres,
angles radians (prismatic joint values are metres).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import kernels

REVOLUTE, PRISMATIC = "revolute", "prismatic"


@dataclass(frozen=True, eq=False)
class Chain:
    """A serial chain of n revolute or prismatic joints.

    base (4, 4): the first joint's frame in the base frame; axes (n, 3): unit joint axes, each in
    its joint frame; kinds (n,): ``"revolute"`` or ``"prismatic"``; after (n, 4, 4): the next
    joint's frame (for the last joint, the tip frame) in the moved frame of joint i. Metres.
    """

    base: np.ndarray
    axes: np.ndarray
    kinds: tuple[str, ...]
    after: np.ndarray
    _links: np.ndarray = field(init=False, repr=False)
    _prismatic: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        base = np.array(self.base, dtype=float)
        axes = np.array(self.axes, dtype=float).reshape(-1, 3)
        after = np.array(self.after, dtype=float).reshape(-1, 4, 4)
        kinds = tuple(self.kinds)
        if not kinds:
            raise ValueError("Chain: at least one joint")
        if base.shape != (4, 4) or len(kinds) != len(axes) or len(after) != len(axes):
            raise ValueError("Chain: base (4, 4), and one axis, kind and after (4, 4) per joint")
        unknown = set(kinds) - {REVOLUTE, PRISMATIC}
        if unknown:
            raise ValueError(f"Chain: joint kinds must be 'revolute' or 'prismatic', "
                             f"got {unknown}")
        norms = np.linalg.norm(axes, axis=1)
        if np.any(norms < 1e-12):
            raise ValueError("Chain: a joint axis has zero length")
        axes = axes / norms[:, None]
        for name, value in (("base", base), ("axes", axes), ("kinds", kinds), ("after", after)):
            object.__setattr__(self, name, value)
        # The kernels work on an equivalent chain whose joints all move about / along their
        # frame's z axis (each joint frame turned by S_i, z -> axis_i): z_i is then the axis.
        turn = np.array([_z_to(axis) for axis in axes]).reshape(-1, 3, 3)
        s = np.tile(np.eye(4), (len(axes) + 1, 1, 1))
        s[:-1, :3, :3] = turn
        links = np.concatenate([(base @ s[0])[None], np.swapaxes(s[:-1], 1, 2) @ after @ s[1:]])
        object.__setattr__(self, "_links", np.ascontiguousarray(links[:, :3, :]))
        object.__setattr__(self, "_prismatic",
                           np.array([k == PRISMATIC for k in kinds], dtype=np.int64))

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return len(self.kinds)

    @property
    def kernel_args(self) -> tuple[np.ndarray, np.ndarray]:
        """(links (n + 1, 3, 4), prismatic (n,) int64): the chain as :mod:`.kernels` takes it."""
        return self._links, self._prismatic

    def _batch(self, q) -> tuple[np.ndarray, bool]:
        q = np.asarray(q, dtype=float)
        single = q.ndim == 1
        flat = np.ascontiguousarray(q.reshape(-1, self.dof))
        return flat, single

    def fk(self, q: np.ndarray) -> np.ndarray:
        """Tip pose in the base frame: q (n,) -> (4, 4), or Q (..., n) -> (..., 4, 4); metres."""
        flat, single = self._batch(q)
        tips = np.empty((len(flat), 4, 4))
        kernels.fk(self._links, self._prismatic, flat, tips)
        return tips[0] if single else tips.reshape(np.shape(q)[:-1] + (4, 4))

    def frames(self, q: np.ndarray) -> np.ndarray:
        """Frame i < n: joint i + 1's frame before it moves, turned so that its z axis is the
        joint axis (origin as in ``base``/``after``); frame n: the tip (what :meth:`fk` returns).
        (n,) -> (n + 1, 4, 4) or (P, n) -> (P, n + 1, 4, 4)."""
        flat, single = self._batch(q)
        out = np.empty((len(flat), self.dof + 1, 4, 4))
        kernels.frames(self._links, self._prismatic, flat, out)
        return out[0] if single else out.reshape(np.shape(q)[:-1] + out.shape[1:])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian of the tip in the base frame, rows (v [m/s], omega [rad/s]) per unit
        joint speed (rad/s or m/s): (n,) -> (6, n) or (P, n) -> (P, 6, n)."""
        return self.fk_and_jacobian(q)[1]

    def fk_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`fk` and :meth:`jacobian` from one pass over the links:
        ((..., 4, 4), (..., 6, n))."""
        flat, single = self._batch(q)
        tips, jac = np.empty((len(flat), 4, 4)), np.empty((len(flat), 6, self.dof))
        kernels.fk_jacobian(self._links, self._prismatic, flat, tips, jac)
        if single:
            return tips[0], jac[0]
        batch = np.shape(q)[:-1]
        return tips.reshape(batch + (4, 4)), jac.reshape(batch + (6, self.dof))

    def max_reach(self, lower: np.ndarray, upper: np.ndarray) -> float:
        """Upper bound [m] on the tip's distance from the base origin, for joint limits (n,):
        joints only turn the fixed translations, so their lengths add up, plus each slide's
        longest travel max(|lower|, |upper|) [m]."""
        fixed = (np.linalg.norm(self.base[:3, 3])
                 + np.sum(np.linalg.norm(self.after[:, :3, 3], axis=1)))
        travel = np.maximum(np.abs(lower), np.abs(upper))[self._prismatic.astype(bool)]
        return float(fixed + np.sum(travel))

    def followed_by(self, transform: np.ndarray | None) -> "Chain":
        """The same chain with a fixed (4, 4) transform (a tool) after the tip; None: itself."""
        if transform is None:
            return self
        after = self.after.copy()
        after[-1] = after[-1] @ transform
        return Chain(base=self.base, axes=self.axes, kinds=self.kinds, after=after)


def _z_to(axis: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) that takes the z axis to the unit vector ``axis``."""
    x, y, z = axis
    if z > 1.0 - 1e-15:
        return np.eye(3)
    if z < -1.0 + 1e-15:
        return np.diag([1.0, -1.0, -1.0])               # half a turn about x
    # Rodrigues about z x axis = (-y, x, 0), by the angle whose cosine is z.
    k = np.array([[0.0, 0.0, x], [0.0, 0.0, y], [-x, -y, 0.0]])
    return np.eye(3) + k + k @ k / (1.0 + z)


def dh_chain(d, a, alpha, theta_offset) -> Chain:
    """Standard-DH rows as a chain: link i = Rz(theta_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
    is a revolute z axis followed by the fixed Rz(offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)."""
    d, a, alpha, offset = (np.asarray(x, dtype=float) for x in (d, a, alpha, theta_offset))
    n = len(d)
    co, so, ca, sa = np.cos(offset), np.sin(offset), np.cos(alpha), np.sin(alpha)
    after = np.zeros((n, 4, 4))
    after[:, 0] = np.stack([co, -so * ca, so * sa, a * co], -1)
    after[:, 1] = np.stack([so, co * ca, -co * sa, a * so], -1)
    after[:, 2] = np.stack([np.zeros(n), sa, ca, d], -1)
    after[:, 3, 3] = 1.0
    return Chain(base=np.eye(4), axes=np.tile([0.0, 0.0, 1.0], (n, 1)),
                 kinds=(REVOLUTE,) * n, after=after)
