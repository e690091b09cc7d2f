"""Where a robot's collision model (:mod:`.collision`) comes from, ROS-free:

- a URDF's ``<collision>`` elements (:func:`collision_from_urdf`): ``sphere``, ``cylinder``,
  ``box``, and ``mesh``: an STL file (ASCII or binary, :func:`read_stl`) found by
  :func:`resolve_mesh` (``package://``, ``file://`` and absolute paths; the package lookup is
  the caller's: the node passes the ament index's);
- an SRDF's ``<disable_collisions>`` (:func:`srdf_disabled_pairs`);
- a DH robot's ``robot.collision`` parameters (:func:`collision_from_params`);
- a robot file of either kind, the one :func:`.loading.load_robot` reads
  (:func:`load_collision_model`).

Units: metres (an STL's vertices are in its own units until the URDF's ``scale``).
"""
from __future__ import annotations

import os
import struct
import xml.etree.ElementTree as ET
from typing import Callable

import numpy as np

from .collision import (Capsule, CollisionModel, Element, bounding_capsule, box_capsules,
                        cylinder_capsule, transformed)
from .loading import read_ros_parameters, robot_file
from .robot import ConfigError, FieldReader, flatten_parameters
from .urdf import chain_joints, origin_transform, parse_numbers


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


class MeshNotFound(LookupError):
    """A URDF mesh file that cannot be found or read; the message says why."""


def resolve_mesh(filename: str, find_package: Callable[[str], str] | None = None) -> bytes:
    """The bytes of a URDF mesh file: ``package://<package>/<path>`` under
    ``find_package(package)`` (that package's share directory; the node passes the ament
    index's lookup, None knows no package), ``file://<path>`` and absolute paths as they are.

    Raises :class:`MeshNotFound` saying why: no package lookup, an unknown package (the
    lookup's LookupError, OSError or ValueError), a relative path, a file that cannot be read.
    """
    if filename.startswith("package://"):
        package, _, relative = filename[len("package://"):].partition("/")
        if find_package is None:
            raise MeshNotFound(f"no package lookup was given to find package {package!r}")
        try:
            path = os.path.join(find_package(package), relative)
        except (LookupError, OSError, ValueError) as exc:  # unknown package, no AMENT_PREFIX_PATH
            reason = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
            raise MeshNotFound(f"the package lookup failed for {package!r}: {reason}") from exc
    elif filename.startswith("file://"):
        path = filename[len("file://"):]
    elif os.path.isabs(filename):
        path = filename
    else:
        raise MeshNotFound("not a package://, file:// or absolute path")
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as exc:
        raise MeshNotFound(f"{path}: {exc.strerror or exc}") from exc


def _urdf_shape(geometry, resolve, where: str, warnings: list) -> list[Capsule]:
    """The capsules of one URDF <geometry>, in its element's frame (before its <origin>)."""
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
        why = ""
        try:
            data = resolve(filename) if resolve is not None else None
        except MeshNotFound as exc:
            data, why = None, f" ({exc})"
        if data is None:
            warnings.append(f"{where}: mesh {filename!r} cannot be resolved; the link goes "
                            f"without this geometry{why}")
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
    mesh file's bytes, or None, or raises :class:`MeshNotFound` saying why
    (:func:`resolve_mesh` with the caller's package lookup); None reads no mesh.
    Links fixed to a chain link (a gripper on the flange) join that link's body."""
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
    root = ET.fromstring(srdf_xml)
    return [(e.get("link1"), e.get("link2")) for e in root.iter("disable_collisions")
            if e.get("link1") and e.get("link2")]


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


def load_collision_model(robot, name_or_path, find_package: Callable[[str], str] | None = None):
    """The robot's own collision model from the same file :func:`.loading.load_robot` reads: the
    ``robot.collision`` section of a DH file, or a URDF's ``<collision>`` elements (meshes by
    :func:`resolve_mesh`: absolute or ``file://`` paths, ``package://`` ones through
    ``find_package`` if given; the SRDF of ``robot_description_semantic``, if any), with the
    warnings met. (None, []) when the file has no geometry."""
    params = read_ros_parameters(robot_file(name_or_path))
    if "robot_description" not in params:
        return collision_from_params(robot, flatten_parameters(params), str(name_or_path)), []
    if "tip_links" in params:
        raise ConfigError(f"{name_or_path}: the collision model of a URDF with tip_links (a "
                          f"tree) is not read yet; give robot.collision elements or none")
    srdf = params.get("robot_description_semantic") or ""
    model, warnings = collision_from_urdf(params["robot_description"], robot,
                                          params["base_link"], params["tip_link"],
                                          lambda filename: resolve_mesh(filename, find_package),
                                          srdf_disabled_pairs(srdf) if srdf else ())
    return (model if model.elements else None), warnings
