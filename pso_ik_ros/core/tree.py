"""A kinematic tree: several tips whose chains share joints (a trunk), as one robot.

Each tip is a serial :class:`~.robot.Robot` from the base to that tip (its chain, names, limits
and tool). The tree's joints are the union of the tips' joints by name, in order of first
appearance (tip 0's joints, then the new joints of tip 1, ...). A shared joint must have the
same limits in every tip. FK and Jacobians of all tips run in one compiled pass
(:func:`.kernels.tips_fk_jacobian`); tip k's Jacobian has zeros in the columns of the joints off
its path. Serial robots do not pass through here: a tree is a separate value.

:func:`mirrored_robot` builds an arm that is another's mirror image (a dual-arm robot's left arm
from its right one). Units: metres and radians.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from . import kernels
from .chain import PRISMATIC, Chain
from .robot import ConfigError, Robot


@dataclass(frozen=True, eq=False)
class RobotTree:
    """A robot with several tips that share joints.

    ``tips`` (T,): the serial sub-robot from the base to each tip; ``tip_names`` (T,): their
    tool frames (``tips[k].tool_frame``). Joint arrays (N,) of the tree: ``lower``, ``upper``,
    ``home``, ``max_velocity`` [rad/s], ``max_acceleration`` [rad/s^2] (None where a tip has
    none). ``index[k]`` (n_k,): the tree's joint of tip k's joint i.

    Bodies (the collision model's, :meth:`body_poses`): body 0 is the base, body j + 1 the
    link that tree joint j moves (for a tip's last joint: that tip's tool frame);
    ``body_parent`` (N + 1,): the body each body hangs from (-1 for the base), by the joints'
    parents in the tips. A shared joint's link is the one of the first tip that has it.
    """

    name: str
    tips: tuple[Robot, ...]
    home: np.ndarray | None = None
    base_frame: str = "base_link"
    joint_names: tuple[str, ...] = field(init=False)
    lower: np.ndarray = field(init=False)
    upper: np.ndarray = field(init=False)
    max_velocity: np.ndarray | None = field(init=False)
    max_acceleration: np.ndarray | None = field(init=False)
    index: tuple[np.ndarray, ...] = field(init=False)
    body_parent: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        tips = tuple(self.tips)
        if not tips:
            raise ConfigError(f"robot {self.name!r}: a tree needs at least one tip")
        names: list[str] = []
        for tip in tips:
            names += [j for j in tip.joint_names if j not in names]
        tip_names = [t.tool_frame for t in tips]
        if len(set(tip_names)) != len(tip_names):
            raise ConfigError(f"robot {self.name!r}: tip links must be distinct, got {tip_names}")
        index = tuple(np.array([names.index(j) for j in t.joint_names], dtype=np.int64)
                      for t in tips)
        n = len(names)
        lower, upper = np.full(n, np.nan), np.full(n, np.nan)
        velocity = np.full(n, np.nan)
        acceleration = np.full(n, np.nan)
        for tip, idx in zip(tips, index):
            for column, values in ((lower, tip.lower), (upper, tip.upper),
                                   (velocity, tip.max_velocity),
                                   (acceleration, tip.max_acceleration)):
                if values is None:
                    continue
                seen = ~np.isnan(column[idx])
                if np.any(seen & (np.abs(column[idx] - values) > 1e-12)):
                    j = names[int(idx[np.flatnonzero(seen & (column[idx] != values))[0]])]
                    raise ConfigError(f"robot {self.name!r}: shared joint {j!r} has different "
                                      f"limits in tips {tip_names}")
                column[idx] = values
        home = None if self.home is None else np.asarray(self.home, dtype=float)
        if home is not None and home.shape != (n,):
            raise ConfigError(f"robot {self.name!r}: home has {home.size} values, expected {n} "
                              f"(one per joint: {names})")
        for attr, value in (("tips", tips), ("joint_names", tuple(names)), ("lower", lower),
                            ("upper", upper), ("index", index), ("home", home),
                            ("max_velocity", None if np.isnan(velocity).any() else velocity),
                            ("max_acceleration",
                             None if np.isnan(acceleration).any() else acceleration)):
            object.__setattr__(self, attr, value)
        if home is not None and not self.within_limits(home):
            raise ConfigError(f"robot {self.name!r}: home lies outside the joint limits")
        links = [t.kernel_args[0] for t in tips]
        args = (np.ascontiguousarray(np.concatenate(links)),
                np.cumsum([0] + [len(x) for x in links]).astype(np.int64),
                np.ascontiguousarray(np.concatenate([t.kernel_args[1] for t in tips])),
                np.ascontiguousarray(np.concatenate(index)),
                np.cumsum([0] + [len(i) for i in index]).astype(np.int64))
        object.__setattr__(self, "_args", args)
        # body j + 1 rides on tree joint j: tip k's frame i + 1 in the first tip k that has it
        # (i its place there; i + 1 == n_k: that tip's tool frame); body 0 is the base
        body_tip, body_frame = np.full(n + 1, -1, np.int64), np.zeros(n + 1, np.int64)
        parent = np.zeros(n + 1, np.int64)
        for k in reversed(range(len(tips))):
            for i, j in enumerate(index[k]):
                body_tip[j + 1], body_frame[j + 1] = k, i + 1
                parent[j + 1] = 0 if i == 0 else index[k][i - 1] + 1
        parent[0] = -1
        object.__setattr__(self, "_bodies", (body_tip, body_frame))
        object.__setattr__(self, "body_parent", parent)

    @property
    def dof(self) -> int:
        """Number of joints N of the tree."""
        return len(self.joint_names)

    @property
    def tip_names(self) -> tuple[str, ...]:
        """The tips' link names (each sub-robot's ``tool_frame``), in tip order."""
        return tuple(t.tool_frame for t in self.tips)

    def tip_index(self, name: str) -> int:
        """The tip whose link is ``name``; ConfigError naming the known tips."""
        if name not in self.tip_names:
            raise ConfigError(f"unknown tip link {name!r} (tips: {', '.join(self.tip_names)})")
        return self.tip_names.index(name)

    @property
    def kernel_args(self) -> tuple:
        """(links, link_start, prismatic, index, index_start): the tree as
        :func:`.kernels.tips_fk_jacobian` takes it."""
        return self._args

    @functools.cached_property
    def limits(self) -> np.ndarray:
        """(2, N) lower and upper limits, contiguous."""
        return np.ascontiguousarray(np.stack([self.lower, self.upper]))

    @property
    def mid(self) -> np.ndarray:
        """Mid-range configuration (N,) [rad]."""
        return 0.5 * (self.lower + self.upper)

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """True where every joint of q (N,) or (P, N) lies inside [lower, upper] (+ tol)."""
        q = np.asarray(q, dtype=float)
        return np.all((q >= self.lower - tol) & (q <= self.upper + tol), axis=-1)

    def fk_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every tip's pose and Jacobian: q (N,) -> ((T, 4, 4), (T, 6, N)), or (P, N) ->
        ((P, T, 4, 4), (P, T, 6, N)); metres, base frame."""
        return self._run(q, True)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """Every tip's pose in the base frame: q (N,) -> (T, 4, 4), or (P, N) -> (P, T, 4, 4)."""
        return self._run(q, False)[0]

    def _run(self, q, with_jacobian: bool):
        q = np.asarray(q, dtype=float)
        single = q.ndim == 1
        flat = np.ascontiguousarray(q.reshape(-1, self.dof))
        count, tips = len(flat), len(self.tips)
        poses = np.empty((count, tips, 4, 4))
        jac = np.empty((count if with_jacobian else 0, tips, 6, self.dof))
        kernels.tips_fk_jacobian(*self._args, flat, poses, jac)
        if single:
            return poses[0], (jac[0] if with_jacobian else None)
        batch = q.shape[:-1]
        return (poses.reshape(batch + poses.shape[1:]),
                jac.reshape(batch + jac.shape[1:]) if with_jacobian else None)

    @property
    def body_args(self) -> tuple[np.ndarray, np.ndarray]:
        """(body_tip, body_frame) (N + 1,) int64: body b is frame ``body_frame[b]`` of tip
        ``body_tip[b]``'s :meth:`.Robot.frames` (its tool frame when that is n_k); body 0 (tip
        -1) is the base. As :func:`.kernels.tree_clearances` takes them."""
        return self._bodies

    def body_poses(self, q: np.ndarray) -> np.ndarray:
        """Every body's pose in the base frame: q (N,) -> (N + 1, 4, 4), or (P, N) ->
        (P, N + 1, 4, 4); body 0 the base (identity), body j + 1 the link tree joint j moves
        (its frame before the next joint moves, turned so that z is that joint's axis, as
        :meth:`.Robot.frames`; a tip's tool frame after its last joint). Metres."""
        q = np.asarray(q, dtype=float)
        flat = q.reshape(-1, self.dof)
        out = np.tile(np.eye(4), (len(flat), self.dof + 1, 1, 1))
        body_tip, body_frame = self._bodies
        for k, tip in enumerate(self.tips):
            frames = tip.frames(flat[:, self.index[k]])
            mine = np.flatnonzero(body_tip == k)
            out[:, mine] = frames[:, body_frame[mine]]
        return out[0] if q.ndim == 1 else out.reshape(q.shape[:-1] + out.shape[1:])

    def tip_configuration(self, q: np.ndarray, k: int) -> np.ndarray:
        """Tip k's joints of tree configurations q (..., N) -> (..., n_k)."""
        return np.asarray(q, dtype=float)[..., self.index[k]]

    def with_tip_configuration(self, q: np.ndarray, k: int, qk: np.ndarray) -> np.ndarray:
        """A copy of tree configuration q (N,) with tip k's joints set to qk (n_k,)."""
        out = np.array(q, dtype=float)
        out[..., self.index[k]] = qk
        return out


def mirrored_robot(robot: Robot, trunk: int, normal, rename: tuple[str, str],
                   tool_frame: str | None = None) -> Robot:
    """The mirror image of ``robot``'s arm beyond its first ``trunk`` joints: a second arm on the
    same trunk, reflected in the plane through the origin of the frame after the trunk (where
    joint ``trunk`` sits) with unit ``normal`` (3,) in that frame.

    Each mirrored joint frame is the original one reflected in the plane and then in its own
    x-z plane (y flipped), so that it stays right-handed and its z axis is the mirror of the
    original z axis. A revolute joint then turns the other way (its axis is negated), a prismatic
    one slides along the mirrored axis: at the same joint values the new arm's tool is the
    mirror image of the original one's (position reflected, z and x axes reflected, y the
    reflection negated). As ROS-Industrial's dual-arm Motomans do (``reflect`` flips every
    joint's axis). Joint and tool names are renamed by ``rename = (old, new)`` substring.
    """
    chain = robot.chain
    if not 0 < trunk < chain.dof:
        raise ConfigError(f"mirrored_robot: trunk must leave joints of {robot.name!r} to mirror "
                          f"(1 .. {chain.dof - 1}), got {trunk}")
    n_vec = np.asarray(normal, dtype=float)
    n_vec = n_vec / np.linalg.norm(n_vec)
    plane = np.eye(4)
    plane[:3, :3] -= 2.0 * np.outer(n_vec, n_vec)
    flip = np.diag([1.0, -1.0, 1.0, 1.0])              # a frame's own y
    after = chain.after.copy()
    axes = chain.axes.copy()
    after[trunk - 1] = after[trunk - 1] @ plane @ flip
    for i in range(trunk, chain.dof):
        after[i] = flip @ after[i] @ flip
        mirrored = flip[:3, :3] @ axes[i]
        axes[i] = mirrored if chain.kinds[i] == PRISMATIC else -mirrored
    old, new = rename
    tool = None if robot.tool is None else flip @ robot.tool @ flip
    return Robot(
        name=f"{robot.name} mirrored", chain=Chain(base=chain.base, axes=axes, kinds=chain.kinds,
                                                   after=after),
        joint_names=tuple(j if i < trunk else j.replace(old, new)
                          for i, j in enumerate(robot.joint_names)),
        lower=robot.lower, upper=robot.upper, max_velocity=robot.max_velocity,
        max_acceleration=robot.max_acceleration,
        home=robot.home, base_frame=robot.base_frame,
        tool_frame=tool_frame or robot.tool_frame.replace(old, new), tool=tool)
