"""Collision geometry of a robot and its model, ROS-free: each link a set of capsules (a
segment with a radius; a sphere is a capsule whose segment has zero length) in its own frame.

The solver (:class:`.solver.IkSolver`) and the planner keep their answers at least a margin
clear of every checked pair; world obstacles (``body`` WORLD) join a model through
:meth:`CollisionModel.with_obstacles`.

- Shapes as capsules: a sphere; a cylinder (a capsule along its axis, as long as the cylinder,
  which it contains); a box (capsules along its longest axis, side by side, that cover it); a
  point cloud such as a mesh's vertices (the bounding capsule along its principal axis).
- Where a robot's geometry comes from (URDF, STL, SRDF, ``robot.collision`` parameters, a robot
  file) is :mod:`.collision_sources`'s.
- Units: metres.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .tree import RobotTree


@dataclass(frozen=True)
class Capsule:
    """A segment a -> b (3,) [m] in its link's frame, swept by a sphere of ``radius`` [m]."""

    a: np.ndarray
    b: np.ndarray
    radius: float

    @classmethod
    def sphere(cls, center, radius: float) -> "Capsule":
        c = np.asarray(center, dtype=float)
        return cls(c, c.copy(), float(radius))


def transformed(capsules: list[Capsule], pose: np.ndarray) -> list[Capsule]:
    """The capsules moved by a (4, 4) pose (a collision element's ``<origin>``)."""
    r, t = pose[:3, :3], pose[:3, 3]
    return [Capsule(r @ c.a + t, r @ c.b + t, c.radius) for c in capsules]


def cylinder_capsule(radius: float, length: float) -> Capsule:
    """A cylinder along z, centred at the origin, as the capsule of the same axis and radius: it
    contains the cylinder (and reaches ``radius`` beyond each end)."""
    half = 0.5 * float(length)
    return Capsule(np.array([0.0, 0.0, -half]), np.array([0.0, 0.0, half]), float(radius))


def box_capsules(size) -> list[Capsule]:
    """Capsules along the box's longest axis, side by side, whose union covers the box (size
    (3,) [m], centred at the origin): the two shorter sides are split into squares of side s,
    each covered by a capsule of radius s / sqrt(2)."""
    size = np.asarray(size, dtype=float)
    long_axis, u, w = np.argsort(size)[::-1]        # longest first
    nu, nw = _box_grid(size[u], size[w])
    su, sw = size[u] / nu, size[w] / nw
    radius = 0.5 * float(np.hypot(su, sw))
    half = 0.5 * size[long_axis]             # to the end faces: the caps then hold the corners
    capsules = []
    for i in range(nu):
        for j in range(nw):
            centre = np.zeros(3)
            centre[u] = -0.5 * size[u] + (i + 0.5) * su
            centre[w] = -0.5 * size[w] + (j + 0.5) * sw
            a, b = centre.copy(), centre.copy()
            a[long_axis], b[long_axis] = -half, half
            capsules.append(Capsule(a, b, radius))
    return capsules


def _box_grid(u: float, w: float) -> tuple[int, int]:
    """How many squares (as wide as the thinner side) each of a box's two shorter sides u, w
    [m] is split into (:func:`box_capsules`)."""
    side = min(u, w)
    return (max(1, int(np.ceil(u / side - 1e-9))), max(1, int(np.ceil(w / side - 1e-9))))


def box_capsule_count(size) -> int:
    """How many capsules :func:`box_capsules` covers a box of ``size`` (3,) [m] with, without
    building them (a very thin plate needs very many)."""
    _, u, w = sorted((float(v) for v in size), reverse=True)
    nu, nw = _box_grid(u, w)
    return nu * nw


def bounding_capsule(points: np.ndarray) -> Capsule:
    """A capsule containing every point (P, 3), along their principal axis: the segment spans
    the points' extent along it, the radius is the largest distance from the axis line (so it
    contains them all)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    axis = vt[0]
    along = (points - centre) @ axis
    off = points - centre - along[:, None] * axis
    radius = float(np.max(np.linalg.norm(off, axis=1)))
    # the shortest segment whose capsule still holds every point: a point at axial t and
    # distance d from the axis is inside when the segment reaches within sqrt(r^2 - d^2) of t
    slack = np.sqrt(np.maximum(radius ** 2 - np.sum(off ** 2, axis=1), 0.0))
    a_t, b_t = float(np.min(along + slack)), float(np.max(along - slack))
    if a_t > b_t:                    # one sphere on the axis holds them all
        a_t = b_t = 0.5 * (a_t + b_t)
    return Capsule(centre + a_t * axis, centre + b_t * axis, radius)


WORLD = -1          # the body of world obstacles: fixed, in the base frame, checked against
                    # every moving body (the base's own body 0 is fixed too, but adjacent to 1)


@dataclass(frozen=True)
class Element:
    """Named collision geometry on one body of the chain: ``body`` 0 is the base (fixed; a
    dual-arm robot's pedestal lives here), j >= 1 the body moved by joints 0 .. j - 1 (j = n:
    the last, in the tool frame), WORLD (-1) a world obstacle in the base frame. On a
    :class:`.tree.RobotTree`, body j + 1 is the link tree joint j moves (a tip's last joint:
    its tool frame; :meth:`.tree.RobotTree.body_poses`)."""

    name: str
    body: int
    capsules: tuple


class CollisionModel:
    """The capsules of a robot's elements and the pairs that are checked.

    ``robot`` is a serial :class:`.robot.Robot` or a :class:`.tree.RobotTree` (several tips on
    a shared trunk; q then holds the tree's N joints). Pairs of elements on the same body or on
    adjacent bodies (a body and the one it hangs from: consecutive bodies of a chain, a joint's
    parent and child links in a tree) are never checked, nor two fixed ones (base, world);
    ``disabled`` names more (MoveIt's ``<disable_collisions>``). ``clearance(q)`` is the
    compiled :func:`.kernels.clearances` of a chain, :func:`.kernels.tree_clearances` of a
    tree.
    """

    def __init__(self, robot, elements, disabled=()):
        self.robot = robot
        self.elements = tuple(elements)
        self.disabled = tuple(tuple(pair) for pair in disabled)
        self.tree = isinstance(robot, RobotTree)
        # the body each body hangs from (-1: none): a chain's previous one, a tree's by joints
        parent = (robot.body_parent if self.tree
                  else np.arange(-1, robot.dof, dtype=np.int64))
        names = [e.name for e in self.elements]
        if len(set(names)) != len(names):
            raise ValueError("collision elements must have distinct names")
        for e in self.elements:
            if not WORLD <= e.body <= robot.dof:
                raise ValueError(f"collision element {e.name!r}: body {e.body} is not 0 .. "
                                 f"{robot.dof} (or WORLD, -1)")
        off = {frozenset(pair) for pair in disabled}
        unknown = sorted({n for pair in off for n in pair} - set(names))
        if unknown:
            raise ValueError(f"disabled pair names unknown element {unknown[0]!r}")
        owner, body, a, b, radius = [], [], [], [], []
        for index, e in enumerate(self.elements):
            for c in e.capsules:
                owner.append(index)
                body.append(e.body)
                a.append(c.a)
                b.append(c.b)
                radius.append(c.radius)
        self._owner = np.array(owner, dtype=np.int64)
        self._body = np.array(body, dtype=np.int64)
        self._a = np.array(a, dtype=float).reshape(-1, 3)
        self._b = np.array(b, dtype=float).reshape(-1, 3)
        self._radius = np.array(radius, dtype=float)
        first, second = [], []
        for i in range(len(owner)):
            for j in range(i + 1, len(owner)):
                ei, ej = self.elements[owner[i]], self.elements[owner[j]]
                if _skipped(ei.body, ej.body, parent) or frozenset((ei.name, ej.name)) in off:
                    continue
                first.append(i)
                second.append(j)
        self._first = np.array(first, dtype=np.int64)
        self._second = np.array(second, dtype=np.int64)
        self.kernel_args = (self._body, self._a, self._b, self._radius, self._first,
                            self._second)

    def with_obstacles(self, obstacles) -> "CollisionModel":
        """This model plus world obstacles (Elements on body WORLD; their names must be new)."""
        return CollisionModel(self.robot, self.elements + tuple(obstacles), self.disabled)

    @property
    def obstacles(self) -> tuple:
        """The world obstacles (elements on body WORLD)."""
        return tuple(e for e in self.elements if e.body == WORLD)

    @property
    def pair_count(self) -> int:
        """How many capsule pairs a clearance check computes (0: it checks nothing)."""
        return len(self._first)

    @property
    def pairs(self) -> list[tuple[str, str]]:
        """The element pairs checked, by name."""
        seen = []
        for i, j in zip(self._first, self._second):
            pair = (self.elements[self._owner[i]].name, self.elements[self._owner[j]].name)
            if pair not in seen:
                seen.append(pair)
        return seen

    def clearance(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clearance [m] of configurations q (P, n) (negative: overlap depth) and the index of
        the closest capsule pair (-1: none checked). (P,), (P,)."""
        q = np.ascontiguousarray(np.atleast_2d(q), dtype=float)
        out, closest = np.empty(len(q)), np.empty(len(q), dtype=np.int64)
        if self.tree:
            kernels.tree_clearances(self.robot.kernel_args, self.robot.body_args, q,
                                    self.kernel_args, out, closest)
            return out, closest
        links, prismatic = self.robot.kernel_args
        kernels.clearances(links, prismatic, q, self.kernel_args, out, closest)
        return out, closest

    def closest_pair(self, k: int) -> tuple[str, str]:
        """The element names of capsule pair k (as :meth:`clearance` returns it)."""
        return (self.elements[self._owner[self._first[k]]].name,
                self.elements[self._owner[self._second[k]]].name)

    def describe(self, q: np.ndarray, margin: float = 0.0) -> str:
        """What a refusal says of one configuration: the closest pair and its distance."""
        distance, closest = self.clearance(q)
        return self.words(int(closest[0]), float(distance[0]), margin)

    def words(self, k: int, d: float, margin: float = 0.0) -> str:
        """:meth:`describe` of a clearance already computed: capsule pair k, distance d [m]."""
        if k < 0:
            return "no collision pairs are checked"
        first, second = self.closest_pair(k)
        where = (f"{1e3 * -d:.3g} mm inside" if d < 0 else f"{1e3 * d:.3g} mm from")
        return (f"{first} is {where} {second}" + (f" (margin {1e3 * margin:g} mm)"
                                                  if margin else ""))

    def body_poses(self, q: np.ndarray) -> np.ndarray:
        """Each body's pose (n + 1, 4, 4) in the base frame for one configuration q (n,)."""
        if self.tree:
            return self.robot.body_poses(np.asarray(q, dtype=float))
        frames = self.robot.frames(np.asarray(q, dtype=float)[None])[0]
        return np.concatenate([np.eye(4)[None], frames[1:]])

    def world_capsules(self, q: np.ndarray) -> list[tuple[str, Capsule]]:
        """Every capsule in the base frame for one configuration q (n,) [rad], with the name
        of its element (for markers)."""
        poses = self.body_poses(q)
        return [(e.name, c) for e in self.elements
                for c in transformed(list(e.capsules), poses[max(e.body, 0)])]


def _skipped(first: int, second: int, parent: np.ndarray) -> bool:
    """Whether a pair of bodies is never checked: the same body, adjacent ones (one hangs from
    the other: ``parent`` (n + 1,), -1 for the base), or two fixed ones (base and world)."""
    if first <= 0 and second <= 0:
        return True
    if first == WORLD or second == WORLD:
        return False
    return first == second or parent[first] == second or parent[second] == first


NO_COLLISION = (np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0),
                np.zeros(0, np.int64), np.zeros(0, np.int64))


def collision_matrix(model: CollisionModel, samples: int = 1000, seed: int = 0,
                     home=None) -> dict[str, list[tuple[str, str]]]:
    """Which checked element pairs are in contact at ``home`` (default mid-range), in every
    one of ``samples`` random configurations, or in none of them, as MoveIt Setup Assistant
    builds its collision matrix: candidates for ``disabled_pairs`` (a pair always in contact
    is part of the arm's build; one never in contact costs checks for nothing)."""
    from .targets import random_configurations
    robot = model.robot
    q = random_configurations(robot, samples, np.random.default_rng(seed))
    home = robot.mid if home is None else np.asarray(home, dtype=float)
    names = model.pairs
    contact = np.array([_pair_contacts(model, row, names) for row in q]).reshape(-1, len(names))
    at_home = _pair_contacts(model, home, names)
    return {"at home": [names[k] for k in np.flatnonzero(at_home)],
            "always": [names[k] for k in np.flatnonzero(contact.all(axis=0))],
            "never": [names[k] for k in np.flatnonzero(~contact.any(axis=0))]}


def _pair_contacts(model: CollisionModel, q: np.ndarray, names) -> np.ndarray:
    """Whether each element pair of ``names`` overlaps at q (n,): one batched distance call
    over every capsule pair of those elements."""
    world = {}
    for name, capsule in model.world_capsules(q):
        world.setdefault(name, []).append(capsule)
    rows, owner = [], []
    for k, (first, second) in enumerate(names):
        for a in world[first]:
            for b in world[second]:
                rows.append((a, b))
                owner.append(k)
    out = np.empty(len(rows))
    kernels.capsule_distances(np.array([a.a for a, _ in rows]).reshape(-1, 3),
                              np.array([a.b for a, _ in rows]).reshape(-1, 3),
                              np.array([a.radius for a, _ in rows]),
                              np.array([b.a for _, b in rows]).reshape(-1, 3),
                              np.array([b.b for _, b in rows]).reshape(-1, 3),
                              np.array([b.radius for _, b in rows]), out)
    hit = np.zeros(len(names), bool)
    np.logical_or.at(hit, np.array(owner, dtype=int), out < 0.0)
    return hit
