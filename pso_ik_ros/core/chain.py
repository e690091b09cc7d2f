"""One serial chain: fixed transforms and joint axes; batched forward kinematics and Jacobian.

Every robot, whether read from DH rows or from a URDF, is one :class:`Chain`::

    T(q) = base @ M_1(q_1) @ after_1 @ M_2(q_2) @ after_2 @ ... @ M_n(q_n) @ after_n

``M_i`` is the motion of joint i about (revolute) or along (prismatic) its unit ``axis`` in the
joint frame; ``base`` and ``after_i`` are constant. Each link ``M_i(q) @ after_i``, flattened to
16 entries, is linear in the basis ``[cos q, sin q, 1, q]`` (Rodrigues' formula for rotation, a
translation ``q * axis`` for a slide), so one (B, 4) @ (4, 16) product per joint builds that link
for every configuration at once; the functions loop over joints, never over configurations.
Internally each joint frame is turned so that its axis is z (as in DH), which keeps the Jacobian
a column read-out. Lengths are metres, angles radians (prismatic joint values are metres).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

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
    _base: np.ndarray = field(init=False, repr=False)
    _terms: np.ndarray = field(init=False, repr=False)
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
            raise ValueError(f"Chain: joint kinds must be 'revolute' or 'prismatic', got {unknown}")
        norms = np.linalg.norm(axes, axis=1)
        if np.any(norms < 1e-12):
            raise ValueError("Chain: a joint axis has zero length")
        axes = axes / norms[:, None]
        for name, value in (("base", base), ("axes", axes), ("kinds", kinds), ("after", after)):
            object.__setattr__(self, name, value)
        # Computed on an equivalent chain whose joints all move about / along their frame's z
        # axis (each joint frame turned by S_i, z -> axis_i): as in DH, z_i is then the axis.
        turn = np.array([_z_to(axis) for axis in axes]).reshape(-1, 3, 3)
        s = np.tile(np.eye(4), (len(axes) + 1, 1, 1))
        s[:-1, :3, :3] = turn
        z_base = base @ s[0]
        z_after = np.swapaxes(s[:-1], 1, 2) @ after @ s[1:]
        z_axes = np.tile([0.0, 0.0, 1.0], (len(axes), 1))
        object.__setattr__(self, "_base", z_base)
        object.__setattr__(self, "_terms", link_terms(z_base, z_axes, kinds, z_after))
        object.__setattr__(self, "_prismatic", np.array([k == PRISMATIC for k in kinds], bool))

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return len(self.kinds)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """Tip pose in the base frame: q (n,) -> (4, 4), or Q (P, n) -> (P, 4, 4); metres."""
        links = link_matrices(self._terms, np.asarray(q, dtype=float))
        pose = links[0]
        for link in links[1:]:
            pose = pose @ link
        return pose

    def frames(self, q: np.ndarray) -> np.ndarray:
        """Frame i < n: joint i + 1's frame before it moves, turned so that its z axis is the
        joint axis (origin as in ``base``/``after``); frame n: the tip (what :meth:`fk` returns).
        (n,) -> (n + 1, 4, 4) or (P, n) -> (P, n + 1, 4, 4)."""
        return np.moveaxis(self._frames(np.asarray(q, dtype=float)), 0, -3)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian of the tip in the base frame, rows (v [m/s], omega [rad/s]) per unit
        joint speed (rad/s or m/s): (n,) -> (6, n) or (P, n) -> (P, 6, n)."""
        return self.fk_and_jacobian(q)[1]

    def fk_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`fk` and :meth:`jacobian` from one pass over the links: ((..., 4, 4), (..., 6, n))."""
        frames = self._frames(np.asarray(q, dtype=float))          # (n + 1, ..., 4, 4)
        tip = frames[-1]
        z = frames[:-1, ..., :3, 2]                                 # joint axes, base frame
        d = tip[..., :3, 3] - frames[:-1, ..., :3, 3]               # joint origin -> tip
        jac = np.empty((6,) + z.shape[:-1])                         # (6, n, ...)
        # z x d by components: np.cross costs about three times as much on these small arrays
        np.subtract(z[..., 1] * d[..., 2], z[..., 2] * d[..., 1], out=jac[0])
        np.subtract(z[..., 2] * d[..., 0], z[..., 0] * d[..., 2], out=jac[1])
        np.subtract(z[..., 0] * d[..., 1], z[..., 1] * d[..., 0], out=jac[2])
        jac[3:] = z.transpose((z.ndim - 1,) + tuple(range(z.ndim - 1)))
        if self._prismatic.any():                                   # a slide moves, never turns
            jac[:3, self._prismatic] = jac[3:, self._prismatic]
            jac[3:, self._prismatic] = 0.0
        batch = tuple(range(2, jac.ndim))                           # transpose: moveaxis is slow
        return tip, jac.transpose(batch + (0, 1))                   # (..., 6, n)

    def _frames(self, q: np.ndarray) -> np.ndarray:
        links = link_matrices(self._terms, q)
        out = np.empty((links.shape[0] + 1,) + links.shape[1:])
        out[0] = self._base
        out[1] = links[0]                   # link 0 already carries the base transform
        for i in range(1, len(links)):
            np.matmul(out[i], links[i], out=out[i + 1])
        return out

    def max_reach(self, lower: np.ndarray, upper: np.ndarray) -> float:
        """Upper bound [m] on the tip's distance from the base origin, for joint limits (n,):
        joints only turn the fixed translations, so their lengths add up, plus each slide's
        longest travel max(|lower|, |upper|) [m]."""
        fixed = np.linalg.norm(self.base[:3, 3]) + np.sum(np.linalg.norm(self.after[:, :3, 3], axis=1))
        travel = np.maximum(np.abs(lower), np.abs(upper))[self._prismatic]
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


def link_terms(base: np.ndarray, axes: np.ndarray, kinds, after: np.ndarray) -> np.ndarray:
    """Constant part of the link matrices: (n, 4, 16), the basis ``[cos q, sin q, 1, q]``.

    Link i, flattened, is ``[cos q_i, sin q_i, 1, q_i] @ terms[i]``. Revolute about unit k with
    K = [k]x: R = I + sin K + (1 - cos) K^2; prismatic along k: translation q k. The base
    transform is folded into link 0, so the chain product needs no extra matrix product.
    """
    n = len(kinds)
    terms = np.zeros((n, 4, 4, 4))       # joint, basis function, 4 x 4 coefficient matrix
    for i, (axis, kind) in enumerate(zip(axes, kinds)):
        x, y, z = axis
        if kind == REVOLUTE:
            skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
            square = skew @ skew
            terms[i, 0, :3, :3] = -square                   # cos q
            terms[i, 1, :3, :3] = skew                      # sin q
            terms[i, 2, :3, :3] = np.eye(3) + square        # 1
            terms[i, 2, 3, 3] = 1.0
        else:
            terms[i, 2] = np.eye(4)                         # 1
            terms[i, 3, :3, 3] = axis                       # q
        terms[i] = terms[i] @ after[i]
    if n:
        terms[0] = base @ terms[0]
    return terms.reshape(n, 4, 16)


def link_matrices(terms: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Every link ``M_i(q_i) @ after_i``, joint-major: q (..., n) -> (n, ..., 4, 4).

    Joint-major so that each link's batch is one contiguous block: the chain of matrix
    products runs about a quarter faster than on strided slices.
    """
    q = q.transpose((q.ndim - 1,) + tuple(range(q.ndim - 1)))    # joint-major (moveaxis is slow)
    n, batch = q.shape[0], q.shape[1:]
    flat = q.reshape(n, -1)
    basis = np.empty((n, flat.shape[1], 4))      # one (B, 4) @ (4, 16) product per joint
    np.cos(flat, out=basis[..., 0])
    np.sin(flat, out=basis[..., 1])
    basis[..., 2] = 1.0
    basis[..., 3] = flat
    return (basis @ terms).reshape((n,) + batch + (4, 4))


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
