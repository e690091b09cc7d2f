"""Collision geometry of a robot, ROS-free: each link a set of capsules (a segment with a
radius; a sphere is a capsule whose segment has zero length) in its own frame.

The solver (:class:`.solver.IkSolver`) and the planner keep their answers at least a margin
clear of every checked pair; world obstacles (``body`` WORLD) join a model through
:meth:`CollisionModel.with_obstacles`.

- From URDF ``<collision>``: ``sphere``; ``cylinder`` (a capsule along its axis, as long as the
  cylinder, which it contains); ``box`` (capsules along its longest axis, side by side, that
  cover it); ``mesh`` (STL, ASCII or binary, read with numpy: the bounding capsule along the
  principal axis of its vertices).
- Units: metres.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from . import kernels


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


def read_stl(data: bytes) -> np.ndarray:
    """The triangles' vertices (3 T, 3) [file units] of an STL file, ASCII or binary; ValueError
    when it is neither."""
    if data[:5].lower() == b"solid" and b"facet" in data[:1024]:
        words = data.split()
        vertices = [words[i + 1:i + 4] for i, w in enumerate(words) if w == b"vertex"]
        if not vertices:
            raise ValueError("ASCII STL without vertices")
        return np.array(vertices, dtype=float)
    if len(data) < 84:
        raise ValueError(f"not an STL file ({len(data)} bytes)")
    (count,) = struct.unpack_from("<I", data, 80)
    if len(data) < 84 + 50 * count:
        raise ValueError(f"binary STL: {count} triangles announced, {len(data)} bytes")
    records = np.frombuffer(data, dtype=np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)),
                                                  ("attr", "<u2")]), count=count, offset=84)
    return records["v"].reshape(-1, 3).astype(float)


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
    the last, in the tool frame), WORLD (-1) a world obstacle in the base frame."""

    name: str
    body: int
    capsules: tuple


class CollisionModel:
    """The capsules of a robot's elements and the pairs that are checked.

    Pairs of elements on the same body or on consecutive bodies (adjacent links) are never
    checked, nor two fixed ones (base, world); ``disabled`` names more (MoveIt's
    ``<disable_collisions>``). ``clearance(q)`` is the compiled :func:`.kernels.clearances`.
    """

    def __init__(self, robot, elements, disabled=()):
        self.robot = robot
        self.elements = tuple(elements)
        self.disabled = tuple(tuple(pair) for pair in disabled)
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
                if _skipped(ei.body, ej.body) or frozenset((ei.name, ej.name)) in off:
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
        frames = self.robot.frames(np.asarray(q, dtype=float)[None])[0]
        return np.concatenate([np.eye(4)[None], frames[1:]])

    def world_capsules(self, q: np.ndarray) -> list[tuple[str, Capsule]]:
        """Every capsule in the base frame for one configuration q (n,) [rad], with the name
        of its element (for markers)."""
        poses = self.body_poses(q)
        return [(e.name, c) for e in self.elements
                for c in transformed(list(e.capsules), poses[max(e.body, 0)])]


def _skipped(first: int, second: int) -> bool:
    """Whether a pair of bodies is never checked: the same or consecutive moving bodies (or
    base), or two fixed ones (base and world)."""
    if first <= 0 and second <= 0:
        return True
    if first == WORLD or second == WORLD:
        return False
    return abs(first - second) <= 1


NO_COLLISION = (np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0),
                np.zeros(0, np.int64), np.zeros(0, np.int64))


def _urdf_shape(geometry, resolve, where: str, warnings: list) -> list[Capsule]:
    """The capsules of one URDF <geometry>, in its element's frame (before its <origin>)."""
    from .urdf import parse_numbers
    shape = next(iter(geometry), None)
    if shape is None:
        return []
    if shape.tag == "sphere":
        return [Capsule.sphere(np.zeros(3), float(shape.get("radius", "0")))]
    if shape.tag == "cylinder":
        return [cylinder_capsule(float(shape.get("radius", "0")),
                                 float(shape.get("length", "0")))]
    if shape.tag == "box":
        return box_capsules(parse_numbers(shape.get("size"), 3, (0, 0, 0), f"{where} box size",
                                     "URDF"))
    if shape.tag == "mesh":
        filename = shape.get("filename", "")
        scale = parse_numbers(shape.get("scale"), 3, (1, 1, 1), f"{where} mesh scale", "URDF")
        data = resolve(filename) if resolve is not None else None
        if data is None:
            warnings.append(f"{where}: mesh {filename!r} cannot be resolved; the link goes "
                            f"without this geometry")
            return []
        try:
            vertices = read_stl(data) * scale
        except ValueError as exc:
            warnings.append(f"{where}: mesh {filename!r} is not a readable STL ({exc}); the "
                            f"link goes without this geometry")
            return []
        return [bounding_capsule(vertices)]
    warnings.append(f"{where}: <{shape.tag}> is not a URDF geometry; skipped")
    return []


def collision_from_urdf(urdf_xml, robot, base_link: str, tip_link: str, resolve=None,
                        disabled=()) -> tuple[CollisionModel, list[str]]:
    """The collision model of the chain base_link -> tip_link of a URDF, for ``robot`` (the
    same chain, :func:`.urdf.robot_from_urdf`), and the warnings met (meshes that cannot be
    resolved or read: those links go without that geometry). ``resolve(filename)`` returns a
    mesh file's bytes, or None (``package://`` paths need the caller's package lookup).
    Links fixed to a chain link (a gripper on the flange) join that link's body."""
    import xml.etree.ElementTree as ET

    from .urdf import chain_joints, origin_transform
    root = ET.fromstring(urdf_xml)
    path = chain_joints(root, base_link, tip_link, "URDF")
    # each chain link's body, and its frame at q = 0 (the URDF's own convention)
    body, frame, moving = {base_link: 0}, {base_link: np.eye(4)}, 0
    for joint in path:
        parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
        if joint.get("type") != "fixed":
            moving += 1
        body[child] = moving
        frame[child] = frame[parent] @ origin_transform(joint, "URDF")
    # links hanging off the chain by fixed joints ride on their parent's body
    children = {}
    for joint in root.findall("joint"):
        children.setdefault(joint.find("parent").get("link"), []).append(joint)
    stack = list(body)
    while stack:
        link = stack.pop()
        for joint in children.get(link, []):
            child = joint.find("child").get("link")
            if child in body or joint.get("type") != "fixed":
                continue
            body[child] = body[link]
            frame[child] = frame[link] @ origin_transform(joint, "URDF")
            stack.append(child)
    model = CollisionModel(robot, [])
    poses = model.body_poses(np.zeros(robot.dof))
    warnings, elements = [], []
    for element in root.findall("link"):
        name = element.get("name")
        if name not in body:
            continue
        # URDF link frame -> its body's frame, constant: compare them at q = 0
        to_body = np.linalg.inv(poses[body[name]]) @ frame[name]
        capsules = []
        for k, collision in enumerate(element.findall("collision")):
            geometry = collision.find("geometry")
            if geometry is None:
                continue
            where = f"link {name!r} <collision> {k}"
            shapes = _urdf_shape(geometry, resolve, where, warnings)
            capsules += transformed(shapes, to_body @ origin_transform(collision, "URDF"))
        if capsules:
            elements.append(Element(name, body[name], tuple(capsules)))
    names = {e.name for e in elements}
    kept = [pair for pair in disabled if set(pair) <= names]
    return CollisionModel(robot, elements, kept), warnings


def srdf_disabled_pairs(srdf_xml: str) -> list[tuple[str, str]]:
    """The link pairs of an SRDF's ``<disable_collisions link1= link2=/>`` (MoveIt's
    ``robot_description_semantic``)."""
    import xml.etree.ElementTree as ET
    root = ET.fromstring(srdf_xml)
    return [(e.get("link1"), e.get("link2")) for e in root.iter("disable_collisions")
            if e.get("link1") and e.get("link2")]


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


def collision_from_params(robot, params, source: str = "parameters") -> CollisionModel | None:
    """The collision model of a DH robot from its ``robot.collision`` parameters (nested or
    flat, as a params file or the node has them), or None when there are none:

    - ``robot.collision.elements``: element names;
    - ``robot.collision.<name>.body``: 0 for the base (fixed), j for the body moved by joints
      0 .. j - 1 (the frame of joint j before it moves; n: the tool frame);
    - ``robot.collision.<name>.capsules``: 7 numbers a capsule, ax ay az bx by bz radius [m],
      in that body's frame (a == b: a sphere);
    - ``robot.collision.disabled_pairs``: element names, two by two.

    :class:`.robot.ConfigError` names the field that is wrong."""
    from .robot import ConfigError, flatten_parameters, FieldReader
    flat = flatten_parameters(params)
    prefix = "robot.collision."
    if not any(key.startswith(prefix) for key in flat):
        return None
    get = FieldReader(flat, source)
    elements = []
    for name in get.names(prefix + "elements"):
        body = flat.get(f"{prefix}{name}.body")
        if isinstance(body, bool) or not isinstance(body, int) or not 0 <= body <= robot.dof:
            raise ConfigError(f"{source}: {prefix}{name}.body must be an integer 0 .. "
                              f"{robot.dof}, got {body!r}")
        values = flat.get(f"{prefix}{name}.capsules")
        if not isinstance(values, (list, tuple)) or not values or len(values) % 7:
            raise ConfigError(f"{source}: {prefix}{name}.capsules must hold 7 numbers a capsule "
                              f"(ax ay az bx by bz radius [m]), got {values!r}")
        numbers = get.vector(f"{prefix}{name}.capsules", len(values),
                             what="7 a capsule").reshape(-1, 7)
        if np.any(numbers[:, 6] < 0):
            raise ConfigError(f"{source}: {prefix}{name}.capsules has a negative radius")
        elements.append(Element(name, body, tuple(Capsule(row[:3], row[3:6], float(row[6]))
                                                  for row in numbers)))
    pairs = flat.get(prefix + "disabled_pairs", [])
    if not isinstance(pairs, (list, tuple)) or len(pairs) % 2:
        raise ConfigError(f"{source}: {prefix}disabled_pairs must hold element names two by "
                          f"two, got {pairs!r}")
    try:
        return CollisionModel(robot, elements, list(zip(pairs[::2], pairs[1::2])))
    except ValueError as exc:
        raise ConfigError(f"{source}: robot.collision: {exc}") from exc


def load_collision_model(robot, name_or_path):
    """The robot's own collision model from the same file :func:`.loading.load_robot` reads: the
    ``robot.collision`` section of a DH file, or a URDF's ``<collision>`` elements (meshes by
    absolute or ``file://`` path; the SRDF of ``robot_description_semantic``, if any), with the
    warnings met. (None, []) when the file has no geometry."""
    import os
    from pathlib import Path

    from .loading import read_ros_parameters, robot_file
    from .robot import flatten_parameters
    params = read_ros_parameters(robot_file(name_or_path))
    if "robot_description" not in params:
        return collision_from_params(robot, flatten_parameters(params), str(name_or_path)), []

    def resolve(filename: str):
        path = filename[len("file://"):] if filename.startswith("file://") else filename
        try:
            return Path(path).read_bytes() if os.path.isabs(path) else None
        except OSError:
            return None
    srdf = params.get("robot_description_semantic") or ""
    model, warnings = collision_from_urdf(params["robot_description"], robot,
                                          params["base_link"], params["tip_link"], resolve,
                                          srdf_disabled_pairs(srdf) if srdf else ())
    return (model if model.elements else None), warnings


def main(argv=None) -> int:
    """pso-ik-collision-matrix ROBOT [--samples N] [--seed S]: the element pairs of a robot's
    collision model (a built-in name or a params file) in contact at home, always or never over
    random configurations, and a ``disabled_pairs`` line for the pairs always or never in
    contact, as MoveIt Setup Assistant suggests them."""
    import argparse
    import sys

    from .loading import load_robot
    parser = argparse.ArgumentParser(prog="pso-ik-collision-matrix",
                                     description=main.__doc__.split("\n")[0])
    parser.add_argument("robot", help="sia20d, sda20d or a params file")
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    robot = load_robot(args.robot)
    model, warnings = load_collision_model(robot, args.robot)
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if model is None:
        print(f"{args.robot}: no collision geometry", file=sys.stderr)
        return 1
    matrix = collision_matrix(model, args.samples, args.seed, robot.home)
    print(f"# {args.robot}: {len(model.elements)} elements, {len(model.pairs)} pairs checked, "
          f"{args.samples} random configurations (seed {args.seed})")
    for what, pairs in matrix.items():
        print(f"{what}: " + (", ".join(f"{a}-{b}" for a, b in pairs) or "none"))
    suggested = matrix["always"] + matrix["never"]
    print("disabled_pairs: [" + ", ".join(f"{a}, {b}" for a, b in suggested) + "]")
    return 0
