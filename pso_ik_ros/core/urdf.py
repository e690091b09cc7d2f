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
from .tree import RobotTree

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


def robot_from_description(params: Mapping[str, Any],
                           source: str = "parameters") -> Robot | RobotTree:
    """A Robot from ROS parameters ``robot_description`` (the URDF text), ``base_link`` and
    ``tip_link`` (nested or flat mapping, as a params file or the node has them); with
    ``tip_links`` (a list of links) instead, a :class:`~.tree.RobotTree`
    (:func:`tree_from_urdf`)."""
    flat = flatten_parameters(params)
    get = FieldReader(flat, source)
    if "tip_links" in flat:
        if "tip_link" in flat:
            raise ConfigError(f"{source}: give tip_link (one chain) or tip_links (a tree), "
                              f"not both")
        return tree_from_urdf(get.string("robot_description"), get.string("base_link"),
                              get.names("tip_links"), source=f"{source}: robot_description")
    return robot_from_urdf(get.string("robot_description"), get.string("base_link"),
                           get.string("tip_link"), source=f"{source}: robot_description")


def tree_from_urdf(urdf_xml: str | bytes, base_link: str, tip_links, *, name: str | None = None,
                   source: str = "URDF") -> RobotTree:
    """A :class:`~.tree.RobotTree` of a URDF: tip k's chain is ``robot_from_urdf(urdf_xml,
    base_link, tip_links[k])``, the tree's joints their union by name (a shared trunk once).

    :class:`ConfigError` naming the tip: fewer than two tips, a tip listed twice, a link not in
    the URDF, a tip not below ``base_link`` (the tips share no base); and whatever
    :func:`robot_from_urdf` refuses in a chain."""
    tips = list(tip_links)
    if len(tips) < 2:
        raise ConfigError(f"{source}: tip_links needs two or more links, got {tips!r} (one "
                          f"chain: tip_link)")
    twice = sorted({t for t in tips if tips.count(t) > 1})
    if twice:
        raise ConfigError(f"{source}: tip_links lists {twice[0]!r} twice ({tips!r})")
    chains = []
    for k, tip in enumerate(tips):
        try:
            chains.append(robot_from_urdf(urdf_xml, base_link, tip, name=name, source=source))
        except ConfigError as exc:
            raise ConfigError(f"tip_links[{k}] {tip!r}: {exc}") from exc
    return RobotTree(name or chains[0].name, tuple(chains), base_frame=base_link)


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
    names = [robot.base_frame] + [f"{robot.name}_link_{i}" for i in range(1, n + 1)]
    fixed, names = _trailing(robot, names, robot.name, f"{robot.name}_flange")
    outgoing = [chain.base] + list(chain.after[:-1]) + [t for t, _ in fixed]
    links = [(name, [outgoing[k]] if k < len(outgoing) else [],
              chain.axes[k - 1] if 1 <= k <= n else None) for k, name in enumerate(names)]
    moving = [(robot.joint_names[i], chain.kinds[i], outgoing[i], names[i], names[i + 1],
               chain.axes[i], robot.lower[i], robot.upper[i],
               0.0 if robot.max_velocity is None else robot.max_velocity[i]) for i in range(n)]
    fixed_joints = [(jname, transform, names[n + j], names[n + j + 1])
                    for j, (transform, jname) in enumerate(fixed)]
    return _write_urdf(robot.name, links, moving, fixed_joints, radius, "urdf_from_robot")


def urdf_from_tree(tree: RobotTree, radius: float = 0.04) -> str:
    """A URDF document of a :class:`~.tree.RobotTree`: every tree joint once (a shared trunk's
    link carries both arms), each tip's chain ending at its ``tool_frame`` as
    :func:`urdf_from_robot` writes one chain, so that ``robot_from_urdf(text, base_frame,
    tip)`` gives each tip's kinematics back (placo and TRAC-IK read it).

    Links: the base, ``<tree name>_link_<j + 1>`` for tree joint j (a tip's last link: its
    ``tool_frame`` when nothing fixed follows), then each tip's flange and tool links. ValueError
    when two tips disagree on a shared joint (its parent, origin or axis)."""
    base = tree.base_frame
    first: dict[int, tuple] = {}
    for k, tip in enumerate(tree.tips):
        chain = tip.chain
        for i, j in enumerate(tree.index[k]):
            j = int(j)
            parent = -1 if i == 0 else int(tree.index[k][i - 1])
            origin = chain.base if i == 0 else chain.after[i - 1]
            seen = first.setdefault(j, (k, i, parent, origin, chain.axes[i], chain.kinds[i]))
            if seen[2] != parent or not np.allclose(seen[3], origin, rtol=0, atol=1e-12) \
                    or not np.allclose(seen[4], chain.axes[i], rtol=0, atol=1e-12):
                raise ValueError(f"urdf_from_tree: tips {seen[0]} and {k} disagree on shared "
                                 f"joint {tree.joint_names[j]!r} (parent, origin or axis)")
    link = [f"{tree.name}_link_{j + 1}" for j in range(tree.dof)]
    trailing = []
    for k, tip in enumerate(tree.tips):
        last = int(tree.index[k][-1])
        names = [link[last]]
        fixed, names = _trailing(tip, names, tip.tool_frame, f"{tip.tool_frame}_flange")
        link[last] = names[0]
        trailing.append((fixed, names))
    outgoing: dict[str, list] = {base: []}
    for j in range(tree.dof):
        k, i, parent, origin, axis, kind = first[j]
        outgoing.setdefault(base if parent < 0 else link[parent], []).append(origin)
        outgoing.setdefault(link[j], [])
    for fixed, names in trailing:
        for (transform, _), name in zip(fixed, names):
            outgoing.setdefault(name, []).append(transform)
    axes = {link[j]: first[j][4] for j in range(tree.dof)}
    order = [base] + link + [name for _, names in trailing for name in names[1:]]
    links = [(name, outgoing.get(name, []), axes.get(name)) for name in order]
    speed = tree.max_velocity
    moving = [(tree.joint_names[j], first[j][5], first[j][3],
               base if first[j][2] < 0 else link[first[j][2]], link[j], first[j][4],
               tree.lower[j], tree.upper[j], 0.0 if speed is None else speed[j])
              for j in range(tree.dof)]
    fixed_joints = [(jname, transform, names[m], names[m + 1]) for fixed, names in trailing
                    for m, (transform, jname) in enumerate(fixed)]
    return _write_urdf(tree.name, links, moving, fixed_joints, radius, "urdf_from_tree")


def _trailing(robot: Robot, names: list[str], prefix: str, flange: str):
    """The fixed joints after a chain's last moving one ((transform, joint name): the last
    link's own offset, a DH row's, then the tool; identities left out) and the link names
    ``names`` (ending at the last moving joint's link) extended to the tool frame."""
    fixed = [(t, f"{prefix}_{what}_joint") for t, what in ((robot.chain.after[-1], "flange"),
                                                          (robot.tool, "tool"))
             if t is not None and not np.allclose(t, np.eye(4), rtol=0, atol=1e-15)]
    names = names + [flange] * (len(fixed) == 2)
    if fixed:
        names.append(robot.tool_frame)
    else:
        names[-1] = robot.tool_frame
    return fixed, names


def _write_urdf(name: str, links, moving, fixed, radius: float, caller: str) -> str:
    """The URDF text of links (name, outgoing transforms (4, 4) to the joints that leave it,
    its joint axis (3,) or None), moving joints (name, kind, origin, parent, child, axis,
    lower, upper, velocity) and fixed joints (name, origin, parent, child)."""
    names = [link for link, _, _ in links]
    if len(set(names)) != len(names):
        raise ValueError(f"{caller}: link names collide: {names}")
    root = ET.Element("robot", name=name)
    root.append(ET.Comment(f" {name}, kinematics written by pso-ik-urdf (pso_ik_ros); "
                           f"visuals are plain cylinders, effort=0 means unknown "))
    material = ET.SubElement(root, "material", name="pso_ik_grey")
    ET.SubElement(material, "color", rgba="0.65 0.67 0.7 1")
    for link_name, outgoing, axis in links:
        link = ET.SubElement(root, "link", name=link_name)
        for transform in outgoing:
            _cylinder(link, np.zeros(3), transform[:3, 3], radius)
        if axis is not None:                                 # the joint that moves this link
            _cylinder(link, -radius * axis, radius * axis, 1.25 * radius)
    for jname, kind, origin, parent, child, axis, lower, upper, speed in moving:
        joint = ET.SubElement(root, "joint", name=jname,
                              type="prismatic" if kind == PRISMATIC else "revolute")
        _write_origin(joint, origin)
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "axis", xyz=_text(axis))
        ET.SubElement(joint, "limit", lower=_text([lower]), upper=_text([upper]),
                      effort="0", velocity=_text([speed]))
    for jname, transform, parent, child in fixed:
        joint = ET.SubElement(root, "joint", name=jname, type="fixed")
        _write_origin(joint, transform)
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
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
