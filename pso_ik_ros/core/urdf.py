"""URDF text <-> robot: read the chain between two links, write a URDF of any :class:`Robot`.

Read with the standard library's ``xml.etree.ElementTree``: the chain needs only each joint's
type, parent, child, ``<origin>``, ``<axis>``, ``<limit>`` and ``<mimic>``, so a URDF library
(yourdfpy, urdf_parser_py) would add lxml and more for nothing the solver uses. Meshes,
inertials, materials, ``<gazebo>``, ``<transmission>`` and links off the chain are ignored. No
xacro: pass the expanded URDF (``xacro robot.urdf.xacro`` prints it).
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from typing import Any, Mapping

import numpy as np

from .chain import PRISMATIC, REVOLUTE, Chain
from .robot import ConfigError, FieldReader, Robot, flatten_parameters
from .rotations import matrix_from_rpy, rpy_from_matrix

# A continuous joint has no limits in URDF; the solver needs a box, and one turn covers every
# orientation of the joint, so it searches [-pi, pi] rad.
CONTINUOUS_LIMITS = (-math.pi, math.pi)
MOVING = {"revolute": REVOLUTE, "continuous": REVOLUTE, "prismatic": PRISMATIC}


def robot_from_urdf(urdf_xml: str | bytes, base_link: str, tip_link: str, *,
                    name: str | None = None, source: str = "URDF") -> Robot:
    """The serial chain from ``base_link`` down to ``tip_link`` of a URDF document, as a Robot.

    Joints are read as URDF defines them: ``<origin xyz rpy>`` (metres; fixed-axis roll, pitch,
    yaw in radians, R = Rz(yaw) Ry(pitch) Rx(roll)), then the motion about or along ``<axis
    xyz>`` (normalised; 1 0 0 when absent). ``revolute`` and ``prismatic`` joints take their
    ``<limit lower upper>`` (rad or m); ``continuous`` joints get :data:`CONTINUOUS_LIMITS`
    = [-pi, pi] rad. ``max_velocity`` comes from ``<limit velocity>`` (rad/s or m/s), None when a
    moving joint has none (or 0). ``fixed`` joints are folded into their neighbours' transforms;
    fixed joints after the last moving one become ``tool`` (None when there are none). The robot's
    ``base_frame`` is ``base_link``, its ``tool_frame`` ``tip_link``, ``home`` None.

    Raises :class:`ConfigError` naming the problem: XML that is not well-formed, a link not in
    the file, a tip not below the base, a ``mimic``, ``floating`` or ``planar`` joint in the
    chain, a revolute or prismatic joint without lower/upper limits, lower > upper.
    """
    if not isinstance(urdf_xml, (str, bytes)):
        raise ConfigError(f"{source}: the URDF must be XML text, got {type(urdf_xml).__name__}")
    try:
        root = ET.fromstring(urdf_xml)
    except ET.ParseError as exc:
        raise ConfigError(f"{source}: not well-formed XML ({exc})") from exc
    if root.tag != "robot":
        raise ConfigError(f"{source}: the root element is <{root.tag}>, a URDF has <robot>")
    links = [link.get("name") for link in root.findall("link")]
    for role, link in (("base_link", base_link), ("tip_link", tip_link)):
        if link not in links:
            raise ConfigError(f"{source}: {role} {link!r} is not a link of the URDF (links: "
                              f"{', '.join(str(x) for x in links)})")
    path = chain_joints(root, base_link, tip_link, source)

    joint_names, kinds, axes, lower, upper, velocity, after = [], [], [], [], [], [], []
    # fixed: the product of fixed joints since the last moving one
    base, fixed = None, np.eye(4)
    for joint in path:
        jname, jtype = joint.get("name"), joint.get("type")
        origin = fixed @ origin_transform(joint, source)
        if jtype == "fixed":
            fixed = origin
            continue
        if jtype not in MOVING:
            raise ConfigError(f"{source}: joint {jname!r} between {base_link!r} and {tip_link!r} "
                              f"is {jtype!r}; only revolute, continuous, prismatic and fixed "
                              f"joints can be solved for")
        if joint.find("mimic") is not None:
            raise ConfigError(f"{source}: joint {jname!r} in the chain is a mimic joint (it "
                              f"follows another joint); mimic joints are not supported")
        if base is None:
            base = origin
        else:
            after.append(origin)
        fixed = np.eye(4)
        low, high, speed = _limits(joint, jtype, source)
        joint_names.append(jname)
        kinds.append(MOVING[jtype])
        axes.append(_axis(joint, source))
        lower.append(low)
        upper.append(high)
        velocity.append(speed)
    if base is None:
        raise ConfigError(f"{source}: no moving joint between {base_link!r} and {tip_link!r} "
                          f"(only fixed ones)")
    after.append(np.eye(4))
    trailing_fixed = path[-1].get("type") == "fixed"
    known = all(v is not None for v in velocity)
    return Robot(name=name or root.get("name") or "robot", joint_names=tuple(joint_names),
                 chain=Chain(base=base, axes=np.array(axes), kinds=tuple(kinds),
                             after=np.array(after)),
                 lower=np.array(lower), upper=np.array(upper),
                 max_velocity=np.array(velocity, dtype=float) if known else None,
                 base_frame=base_link, tool_frame=tip_link,
                 tool=fixed if trailing_fixed else None)


def robot_from_description(params: Mapping[str, Any], source: str = "parameters") -> Robot:
    """A Robot from ROS parameters ``robot_description`` (the URDF text), ``base_link`` and
    ``tip_link`` (nested or flat mapping, as a params file or the node has them)."""
    get = FieldReader(flatten_parameters(params), source)
    return robot_from_urdf(get.string("robot_description"), get.string("base_link"),
                           get.string("tip_link"), source=f"{source}: robot_description")


def chain_joints(root: ET.Element, base_link: str, tip_link: str, source: str) -> list:
    """The <joint> elements of a URDF's root from base_link down to tip_link, in order;
    ConfigError (naming ``source``) when a joint lacks its links or the tip is not below the
    base."""
    parent_joint: dict[str, ET.Element] = {}
    for joint in root.findall("joint"):
        name = joint.get("name")
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None or not parent.get("link") or not child.get("link"):
            raise ConfigError(f"{source}: joint {name!r} needs <parent link=...> and "
                              f"<child link=...>")
        child_link = child.get("link")
        if child_link in parent_joint:
            raise ConfigError(f"{source}: link {child_link!r} is the child of two joints "
                              f"({parent_joint[child_link].get('name')!r} and {name!r})")
        parent_joint[child_link] = joint
    if tip_link == base_link:
        raise ConfigError(f"{source}: tip_link and base_link are both {tip_link!r}; there are no "
                          f"joints to solve for")
    path, link = [], tip_link
    while link != base_link:
        joint = parent_joint.get(link)
        if joint is None or len(path) > len(parent_joint):
            raise ConfigError(f"{source}: tip_link {tip_link!r} is not below base_link "
                              f"{base_link!r} (going up from the tip ends at {link!r})")
        path.append(joint)
        link = joint.find("parent").get("link")
    return path[::-1]


def parse_numbers(text: str | None, count: int, default: tuple, what: str,
                  source: str) -> np.ndarray:
    """``count`` finite numbers from a URDF attribute's text (``default`` when it is absent);
    ConfigError naming ``source`` and ``what`` otherwise."""
    if text is None:
        return np.array(default, dtype=float)
    parts = text.split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(v) for v in values):
        hint = " (unexpanded xacro? pass the output of xacro)" if "$" in text else ""
        raise ConfigError(f"{source}: {what} must be {count} finite numbers, got {text!r}{hint}")
    return np.array(values)


def origin_transform(joint: ET.Element, source: str) -> np.ndarray:
    """The <origin> of a <joint> (or of a link's <collision>) as a (4, 4) transform [m];
    identity when absent."""
    element = joint.find("origin")
    get = (lambda key: None) if element is None else element.get
    what = f"joint {joint.get('name')!r} <origin"
    transform = np.eye(4)
    transform[:3, :3] = matrix_from_rpy(*parse_numbers(get("rpy"), 3, (0, 0, 0),
                                                       what + " rpy>", source))
    transform[:3, 3] = parse_numbers(get("xyz"), 3, (0, 0, 0), what + " xyz>", source)
    return transform


def _axis(joint: ET.Element, source: str) -> np.ndarray:
    element = joint.find("axis")
    text = None if element is None else element.get("xyz")
    axis = parse_numbers(text, 3, (1, 0, 0), f"joint {joint.get('name')!r} <axis xyz>", source)
    length = float(np.linalg.norm(axis))
    if length < 1e-9:
        raise ConfigError(f"{source}: joint {joint.get('name')!r} has a zero <axis xyz={text!r}>")
    return axis / length


def _limits(joint: ET.Element, jtype: str, source: str) -> tuple[float, float, float | None]:
    """(lower, upper, velocity or None) of a moving joint; rad or m, rad/s or m/s."""
    name = joint.get("name")
    limit = joint.find("limit")
    get = (lambda key: None) if limit is None else limit.get
    velocity = None
    if get("velocity") is not None:
        velocity = float(parse_numbers(get("velocity"), 1, (),
                                       f"joint {name!r} <limit velocity>", source)[0])
        if velocity < 0:
            raise ConfigError(f"{source}: joint {name!r} <limit velocity={velocity}> is negative")
        velocity = velocity or None                  # 0: not given (the URDF writer's placeholder)
    if jtype == "continuous":
        return CONTINUOUS_LIMITS[0], CONTINUOUS_LIMITS[1], velocity
    if get("lower") is None or get("upper") is None:
        raise ConfigError(f"{source}: {jtype} joint {name!r} has no limits: it needs "
                          f"<limit lower=... upper=...> (or type continuous)")
    lower, upper = (float(parse_numbers(get(k), 1, (), f"joint {name!r} <limit {k}>", source)[0])
                    for k in ("lower", "upper"))
    if lower > upper:
        raise ConfigError(f"{source}: joint {name!r} has lower limit {lower} > upper limit "
                          f"{upper}")
    return lower, upper, velocity


# ---------------------------------------------------------------------------------------------
# Writing


def urdf_from_robot(robot: Robot, radius: float = 0.04) -> str:
    """A URDF document of ``robot``'s kinematic chain, for robot_state_publisher and RViz.

    Links: ``robot.base_frame``, one per joint (``<name>_link_<i>``), then ``robot.tool_frame``
    after fixed joints (the last link's offset, and the tool). Joints carry their names, axes,
    limits and ``max_velocity``; every link a cylinder (``radius`` [m]) from its origin to the
    next joint, and one along its joint axis. No inertia, no collision geometry. Effort is 0
    (the model has none), and velocity is 0 when ``max_velocity`` is None: both placeholders
    that :func:`robot_from_urdf` reads back as "not given".
    """
    chain, n = robot.chain, robot.dof
    root = ET.Element("robot", name=robot.name)
    root.append(ET.Comment(f" {robot.name}, kinematics written by pso-ik-urdf (pso_ik_ros); "
                           f"visuals are plain cylinders, effort=0 means unknown "))
    material = ET.SubElement(root, "material", name="pso_ik_grey")
    ET.SubElement(material, "color", rgba="0.65 0.67 0.7 1")

    # Fixed joints after the last moving one: its link's own offset (a DH row's), then the tool.
    fixed = [(t, f"{robot.name}_{what}_joint") for t, what in ((chain.after[-1], "flange"),
                                                               (robot.tool, "tool"))
             if t is not None and not np.allclose(t, np.eye(4), rtol=0, atol=1e-15)]
    trailing = [t for t, _ in fixed]
    names = [robot.base_frame] + [f"{robot.name}_link_{i}" for i in range(1, n + 1)]
    names += [f"{robot.name}_flange"] * (len(trailing) == 2)
    if trailing:
        names.append(robot.tool_frame)
    else:
        names[-1] = robot.tool_frame
    if len(set(names)) != len(names):
        raise ValueError(f"urdf_from_robot: link names collide: {names}")

    # The fixed transform that leads out of each link: link 0 -> joint 1, ..., then the tip.
    outgoing = [chain.base] + list(chain.after[:-1]) + trailing
    for k, link_name in enumerate(names):
        link = ET.SubElement(root, "link", name=link_name)
        if k < len(outgoing):
            _cylinder(link, np.zeros(3), outgoing[k][:3, 3], radius)
        if 1 <= k <= n:                                      # the joint that moves this link
            axis = chain.axes[k - 1]
            _cylinder(link, -radius * axis, radius * axis, 1.25 * radius)
    for i in range(n):
        kind = "prismatic" if chain.kinds[i] == PRISMATIC else "revolute"
        joint = ET.SubElement(root, "joint", name=robot.joint_names[i], type=kind)
        _write_origin(joint, outgoing[i])
        ET.SubElement(joint, "parent", link=names[i])
        ET.SubElement(joint, "child", link=names[i + 1])
        ET.SubElement(joint, "axis", xyz=_text(chain.axes[i]))
        speed = 0.0 if robot.max_velocity is None else robot.max_velocity[i]
        ET.SubElement(joint, "limit", lower=_text([robot.lower[i]]), upper=_text([robot.upper[i]]),
                      effort="0", velocity=_text([speed]))
    for j, (transform, jname) in enumerate(fixed):
        joint = ET.SubElement(root, "joint", name=jname, type="fixed")
        _write_origin(joint, transform)
        ET.SubElement(joint, "parent", link=names[n + j])
        ET.SubElement(joint, "child", link=names[n + j + 1])
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _text(values) -> str:
    # repr keeps every digit (the round trip is exact to 1e-12 m); dust below 1e-15 reads as 0.
    return " ".join(repr(0.0 if abs(v) < 1e-15 else float(v)) for v in values)


def _write_origin(parent: ET.Element, transform: np.ndarray) -> None:
    ET.SubElement(parent, "origin", xyz=_text(transform[:3, 3]),
                  rpy=_text(rpy_from_matrix(transform[:3, :3])))


def _cylinder(link: ET.Element, start: np.ndarray, end: np.ndarray, radius: float) -> None:
    """A cylinder visual from ``start`` to ``end`` (3,) [m] in the link frame; none if shorter
    than a millimetre. URDF cylinders lie along their own z axis, centred on the origin."""
    vector = np.asarray(end) - np.asarray(start)
    length = float(np.linalg.norm(vector))
    if length < 1e-3:
        return
    x, y, z = vector / length
    visual = ET.SubElement(link, "visual")
    # Rz(yaw) Ry(pitch) takes z to the segment's direction.
    ET.SubElement(visual, "origin", xyz=_text(0.5 * (np.asarray(start) + np.asarray(end))),
                  rpy=_text([0.0, math.atan2(math.hypot(x, y), z), math.atan2(y, x)]))
    geometry = ET.SubElement(visual, "geometry")
    ET.SubElement(geometry, "cylinder", radius=_text([radius]), length=_text([length]))
    ET.SubElement(visual, "material", name="pso_ik_grey")
