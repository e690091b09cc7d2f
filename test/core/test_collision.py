"""Collision geometry (issue 16, in progress): the compiled capsule distances against brute
force, the shapes' capsules cover their shapes, STL meshes become bounding capsules."""
import struct

import numpy as np
import pytest

from pso_ik_ros.core import kernels
from pso_ik_ros.core.collision import (Capsule, bounding_capsule, box_capsules,
                                       cylinder_capsule, transformed)
from pso_ik_ros.core.collision_sources import read_stl


def _brute(a0, a1, b0, b1, samples=801):
    """Distance between segments by dense sampling (an upper bound within the step)."""
    t = np.linspace(0.0, 1.0, samples)[:, None]
    pa, pb = a0 + t * (a1 - a0), b0 + t * (b1 - b0)
    d = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=2)
    return d.min()


def _distances(a0, a1, ra, b0, b1, rb):
    out = np.empty(len(a0))
    kernels.capsule_distances(*(np.ascontiguousarray(x, dtype=float)
                                for x in (a0, a1, ra, b0, b1, rb)), out)
    return out


def test_capsule_distances_match_brute_force_for_capsules_spheres_and_mixed_pairs():
    rng = np.random.default_rng(0)
    n = 300
    a0, a1, b0, b1 = (rng.normal(size=(n, 3)) * 0.3 for _ in range(4))
    a1[:50] = a0[:50]                    # spheres against capsules
    b1[25:75] = b0[25:75]                # and spheres against spheres (25..49)
    b0[100:120] = a0[100:120] + 0.5 * (a1[100:120] - a0[100:120])    # touching segments
    b1[120:140] = b0[120:140] + (a1[120:140] - a0[120:140])           # parallel segments
    ra, rb = rng.uniform(0.0, 0.1, n), rng.uniform(0.0, 0.1, n)
    got = _distances(a0, a1, ra, b0, b1, rb)
    for k in range(n):
        segment = _brute(a0[k], a1[k], b0[k], b1[k])
        assert got[k] <= segment - ra[k] - rb[k] + 1e-12             # never above a sample
        assert got[k] >= segment - ra[k] - rb[k] - 2e-3              # within the sampling step
    spheres = slice(25, 50)
    np.testing.assert_allclose(got[spheres], np.linalg.norm(a0[spheres] - b0[spheres], axis=1)
                               - ra[spheres] - rb[spheres], atol=1e-12)


def test_overlapping_capsules_have_negative_distance():
    a0, a1 = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]])
    b0, b1 = np.array([[0.5, -1.0, 0.05]]), np.array([[0.5, 1.0, 0.05]])
    d = _distances(a0, a1, [0.1], b0, b1, [0.1])
    assert d[0] == pytest.approx(0.05 - 0.2)


def test_a_cylinders_capsule_contains_the_cylinder():
    capsule = cylinder_capsule(0.05, 0.4)
    rng = np.random.default_rng(1)
    angle, z, r = rng.uniform(0, 2 * np.pi, 500), rng.uniform(-0.2, 0.2, 500), 0.05
    points = np.stack([r * np.cos(angle), r * np.sin(angle), z], axis=1)
    assert np.all(_inside(capsule, points))


def _inside(capsule, points, slack=1e-9):
    n = len(points)
    zero = np.zeros(n)
    d = _distances(np.tile(capsule.a, (n, 1)), np.tile(capsule.b, (n, 1)),
                   np.full(n, capsule.radius), points, points, zero)
    return d <= slack


@pytest.mark.parametrize("size", [(0.4, 0.1, 0.1), (0.3, 0.2, 0.05), (0.1, 0.1, 0.1)])
def test_a_boxs_capsules_cover_the_box(size):
    capsules = box_capsules(size)
    rng = np.random.default_rng(2)
    corners = np.array(np.meshgrid(*[[-s / 2, s / 2] for s in size])).reshape(3, -1).T
    points = np.concatenate([rng.uniform(-0.5, 0.5, (2000, 3)) * size, corners])
    covered = np.zeros(len(points), bool)
    for capsule in capsules:
        covered |= _inside(capsule, points)
    assert covered.all()


def _binary_stl(triangles):
    data = bytearray(80) + struct.pack("<I", len(triangles))
    for tri in triangles:
        data += struct.pack("<3f", 0, 0, 0) + struct.pack("<9f", *np.ravel(tri)) + b"\0\0"
    return bytes(data)


def _ascii_stl(triangles):
    lines = ["solid test"]
    for tri in triangles:
        lines += ["facet normal 0 0 0", " outer loop"]
        lines += [f"  vertex {x} {y} {z}" for x, y, z in tri]
        lines += [" endloop", "endfacet"]
    return ("\n".join(lines + ["endsolid test"]) + "\n").encode()


def _rod(length=0.5, radius=0.04, segments=16):
    """Triangles of a closed cylinder along a tilted axis."""
    angle = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([radius * np.cos(angle), radius * np.sin(angle)], 1)
    bottom = np.c_[ring, np.full(segments, -length / 2)]
    top = np.c_[ring, np.full(segments, length / 2)]
    tris = []
    for i in range(segments):
        j = (i + 1) % segments
        tris += [(bottom[i], bottom[j], top[i]), (top[i], bottom[j], top[j])]
    c, s = np.cos(0.7), np.sin(0.7)
    tilt = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return np.array(tris) @ tilt.T + np.array([0.1, 0.2, 0.3])


@pytest.mark.parametrize("encode", [_binary_stl, _ascii_stl])
def test_an_stl_mesh_becomes_a_capsule_along_its_axis_that_holds_every_vertex(encode):
    triangles = _rod()
    vertices = read_stl(encode(triangles))
    np.testing.assert_allclose(vertices, triangles.reshape(-1, 3), atol=1e-6)   # float32
    capsule = bounding_capsule(vertices)
    assert np.all(_inside(capsule, vertices, slack=1e-7))
    assert capsule.radius == pytest.approx(0.04, rel=1e-3)
    axis = (capsule.b - capsule.a) / np.linalg.norm(capsule.b - capsule.a)
    expected = np.array([0.0, -np.sin(0.7), np.cos(0.7)])
    assert abs(abs(axis @ expected) - 1.0) < 1e-6
    assert np.linalg.norm(capsule.b - capsule.a) < 0.5       # the end caps hold the rims


def test_bad_stl_data_is_refused():
    with pytest.raises(ValueError, match="not an STL"):
        read_stl(b"short")
    with pytest.raises(ValueError, match="announced"):
        read_stl(bytes(80) + struct.pack("<I", 10))


def test_capsules_move_with_their_origin():
    pose = np.eye(4)
    pose[:3, 3] = (1.0, 2.0, 3.0)
    [moved] = transformed([Capsule.sphere((0.0, 0.0, 0.1), 0.2)], pose)
    np.testing.assert_allclose(moved.a, (1.0, 2.0, 3.1))
    assert moved.radius == 0.2


# ------------------------------------------------------------------------------- a robot's model

from pso_ik_ros.core import load_robot  # noqa: E402
from pso_ik_ros.core.collision import CollisionModel, Element  # noqa: E402
from pso_ik_ros.core.targets import random_configurations  # noqa: E402

SIA = load_robot("sia20d")


def _link_model(disabled=()):
    """A capsule along each link of the SIA20D (from its frame's origin to the next joint's),
    and a sphere obstacle on the base."""
    frames = SIA.frames(SIA.mid[None])[0]                   # (n + 1, 4, 4)
    elements = [Element("obstacle", 0, (Capsule.sphere((0.5, 0.3, 0.6), 0.1),))]
    for j in range(1, SIA.dof + 1):
        inverse = np.linalg.inv(frames[j])
        end = frames[j + 1][:3, 3] if j < SIA.dof else frames[j][:3, 3] + 0.05 * frames[j][:3, 2]
        local = inverse[:3, :3] @ end + inverse[:3, 3]
        elements.append(Element(f"link{j}", j, (Capsule(np.zeros(3), local, 0.05),)))
    return CollisionModel(SIA, elements, disabled)


def _poses(q):
    """Each body's pose (n + 1, 4, 4) of one configuration, from the robot's own frames."""
    frames = SIA.frames(q[None])[0]
    poses = [np.eye(4)] + [frames[j] for j in range(1, SIA.dof)] + [frames[SIA.dof]]
    return poses


def test_clearance_matches_a_numpy_check_of_every_pair():
    model = _link_model()
    q = random_configurations(SIA, 40, np.random.default_rng(3))
    got, closest = model.clearance(q)
    for p in range(len(q)):
        poses = _poses(q[p])
        world = [transformed(list(e.capsules), poses[e.body]) for e in model.elements]
        best = np.inf
        for name_a, name_b in model.pairs:
            ca = world[[e.name for e in model.elements].index(name_a)][0]
            cb = world[[e.name for e in model.elements].index(name_b)][0]
            best = min(best, _brute(ca.a, ca.b, cb.a, cb.b) - ca.radius - cb.radius)
        assert got[p] <= best + 1e-12 and got[p] >= best - 2e-3
        assert closest[p] >= 0


def test_adjacent_bodies_are_never_paired_and_disabled_pairs_are_skipped():
    model = _link_model()
    bodies = {e.name: e.body for e in model.elements}
    assert all(abs(bodies[a] - bodies[b]) > 1 for a, b in model.pairs)
    assert ("obstacle", "link2") in model.pairs and ("link1", "link3") in model.pairs
    fewer = _link_model(disabled=[("link1", "link3"), ("obstacle", "link2")])
    assert ("link1", "link3") not in fewer.pairs and ("obstacle", "link2") not in fewer.pairs
    assert len(fewer.pairs) == len(model.pairs) - 2
    with pytest.raises(ValueError, match="unknown element 'nope'"):
        _link_model(disabled=[("link1", "nope")])


def test_a_configuration_through_the_obstacle_is_named_with_its_depth():
    model = _link_model()
    q = SIA.mid.copy()
    tool = SIA.fk(q)[:3, 3]
    elements = list(model.elements)
    elements[0] = Element("table", 0, (Capsule.sphere(tool, 0.1),))    # on the last link
    hit = CollisionModel(SIA, elements)
    distance, closest = hit.clearance(q)
    assert distance[0] < 0
    first, second = hit.closest_pair(int(closest[0]))
    assert "table" in (first, second)
    text = hit.describe(q)
    assert "mm inside" in text and "table" in text


# ------------------------------------------------------------------------------- from URDF, SRDF

import xml.etree.ElementTree as ET  # noqa: E402

from pso_ik_ros.core.collision_sources import collision_from_urdf, srdf_disabled_pairs  # noqa: E402
from pso_ik_ros.core.rotations import axis_angle_matrix, matrix_from_rpy  # noqa: E402
from pso_ik_ros.core.urdf import robot_from_urdf, urdf_from_robot  # noqa: E402

# pso-ik-urdf's cylinders, read as collision geometry
SIA_URDF = urdf_from_robot(SIA).replace("<visual>", "<collision>").replace("</visual>",
                                                                          "</collision>")
SIA_TIP = SIA.tool_frame


def _independent_ends(urdf, q):
    """Each link's cylinder ends (world) by walking the URDF with numpy, joint by joint."""
    root = ET.fromstring(urdf)
    frame, k = {root.find("link").get("name"): np.eye(4)}, 0
    for joint in root.findall("joint"):
        o = joint.find("origin")
        t = np.eye(4)
        t[:3, :3] = matrix_from_rpy(*map(float, o.get("rpy").split()))
        t[:3, 3] = list(map(float, o.get("xyz").split()))
        if joint.get("type") != "fixed":
            axis = np.array(list(map(float, joint.find("axis").get("xyz").split())))
            t[:3, :3] = t[:3, :3] @ axis_angle_matrix(axis, q[k])
            k += 1
        frame[joint.find("child").get("link")] = frame[joint.find("parent").get("link")] @ t
    ends = {}
    for link in root.findall("link"):
        for c in link.findall("collision"):
            o, cyl = c.find("origin"), c.find("geometry/cylinder")
            local = np.eye(4)
            local[:3, :3] = matrix_from_rpy(*map(float, o.get("rpy").split()))
            local[:3, 3] = list(map(float, o.get("xyz").split()))
            half = 0.5 * float(cyl.get("length"))
            pose = frame[link.get("name")] @ local
            ends.setdefault(link.get("name"), []).append(
                (pose[:3, :3] @ (0, 0, -half) + pose[:3, 3], pose[:3, :3] @ (0, 0, half)
                 + pose[:3, 3], float(cyl.get("radius"))))
    return ends


def test_urdf_cylinders_become_capsules_that_move_with_their_links():
    robot = robot_from_urdf(SIA_URDF, SIA.base_frame, SIA_TIP)
    model, warnings = collision_from_urdf(SIA_URDF, robot, SIA.base_frame, SIA_TIP)
    assert not warnings and len(model.elements) >= robot.dof
    for q in random_configurations(robot, 5, np.random.default_rng(4)):
        expected = _independent_ends(SIA_URDF, q)
        got = {}
        for name, capsule in model.world_capsules(q):
            got.setdefault(name, []).append(capsule)
        assert set(got) == set(expected)
        for name, ends in expected.items():
            for (a, b, r), capsule in zip(ends, got[name]):
                np.testing.assert_allclose(capsule.a, a, atol=1e-9)
                np.testing.assert_allclose(capsule.b, b, atol=1e-9)
                assert capsule.radius == r
        # the compiled clearance sees the same capsules
        distance, _ = model.clearance(q)
        assert np.isfinite(distance[0])


def test_a_mesh_is_read_through_the_resolver_and_an_unresolved_one_is_named():
    mesh = _binary_stl(_rod(length=0.3, radius=0.03))
    link = SIA.tool_frame
    urdf = SIA_URDF.replace(f'<link name="{link}" />', f'''<link name="{link}">
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><mesh filename="package://gripper/meshes/finger.stl"/></geometry></collision>
    <collision><geometry><mesh filename="package://missing/thing.stl"/></geometry></collision>
    </link>''')
    assert urdf != SIA_URDF
    robot = robot_from_urdf(urdf, SIA.base_frame, link)
    files = {"package://gripper/meshes/finger.stl": mesh}
    model, warnings = collision_from_urdf(urdf, robot, SIA.base_frame, link, resolve=files.get)
    assert len(warnings) == 1 and "package://missing/thing.stl" in warnings[0]
    assert link in warnings[0]
    [tool] = [e for e in model.elements if e.name == link]
    assert len(tool.capsules) >= 1
    assert any(c.radius == pytest.approx(0.03, rel=1e-3) for c in tool.capsules)


def test_srdf_disabled_pairs_are_honoured():
    srdf = f"""<robot name="sia20d">
      <disable_collisions link1="{SIA.base_frame}" link2="sia20d_link_2" reason="Adjacent"/>
      <disable_collisions link1="sia20d_link_1" link2="sia20d_link_4" reason="Never"/>
      <disable_collisions link1="sia20d_link_1" link2="not_a_link" reason="Never"/>
    </robot>"""
    pairs = srdf_disabled_pairs(srdf)
    assert ("sia20d_link_1", "sia20d_link_4") in pairs and len(pairs) == 3
    robot = robot_from_urdf(SIA_URDF, SIA.base_frame, SIA_TIP)
    full, _ = collision_from_urdf(SIA_URDF, robot, SIA.base_frame, SIA_TIP)
    fewer, _ = collision_from_urdf(SIA_URDF, robot, SIA.base_frame, SIA_TIP, disabled=pairs)
    assert ("sia20d_link_1", "sia20d_link_4") in full.pairs
    assert ("sia20d_link_1", "sia20d_link_4") not in fewer.pairs
    assert (SIA.base_frame, "sia20d_link_2") not in fewer.pairs


def test_the_collision_matrix_lists_pairs_in_contact_always_never_and_at_home():
    from pso_ik_ros.core.collision import collision_matrix
    model = _link_model()
    tool = SIA.fk(SIA.mid)[:3, 3]
    elements = list(model.elements)
    # a sphere on the base around the home tool point, and one far away: at home the first
    # touches the last link; the second never touches anything
    elements[0] = Element("fixture", 0, (Capsule.sphere(tool, 0.05),))
    elements.append(Element("far", 0, (Capsule.sphere((5.0, 5.0, 5.0), 0.1),)))
    matrix = collision_matrix(CollisionModel(SIA, elements), samples=200, seed=1)
    assert ("fixture", f"link{SIA.dof}") in matrix["at home"]
    far_pairs = {pair for pair in CollisionModel(SIA, elements).pairs if "far" in pair}
    assert len(far_pairs) == SIA.dof - 1                                   # all but link1
    assert {pair for pair in matrix["never"] if "far" in pair} == far_pairs   # every one
    assert not any("far" in pair for pair in (*matrix["always"], *matrix["at home"]))
    assert not matrix["always"] or all(pair in CollisionModel(SIA, elements).pairs
                                       for pair in matrix["always"])


def test_a_dh_robots_collision_section_is_read_and_bad_fields_are_named():
    from pso_ik_ros.core import ConfigError
    from pso_ik_ros.core.collision_sources import collision_from_params
    params = {"robot": {"collision": {
        "elements": ["table", "forearm", "wrist"],
        "table": {"body": 0, "capsules": [0.0, 0.0, -0.05, 0.0, 0.0, -0.05, 0.3]},
        "forearm": {"body": 3, "capsules": [0.0, 0.0, 0.0, 0.0, 0.0, 0.4, 0.06]},
        "wrist": {"body": 6, "capsules": [0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.05,
                                          0.0, 0.0, 0.1, 0.0, 0.0, 0.1, 0.05]},
        "disabled_pairs": ["table", "forearm"]}}}
    model = collision_from_params(SIA, params)
    assert [e.name for e in model.elements] == ["table", "forearm", "wrist"]
    assert len(model.elements[2].capsules) == 2
    assert ("table", "forearm") not in model.pairs and ("table", "wrist") in model.pairs
    assert collision_from_params(SIA, {"robot": {"name": "x"}}) is None
    bad = {"robot": {"collision": {"elements": ["a"], "a": {"body": 9, "capsules": [0] * 7}}}}
    with pytest.raises(ConfigError, match="robot.collision.a.body"):
        collision_from_params(SIA, bad)
    bad["robot"]["collision"]["a"] = {"body": 1, "capsules": [0.0] * 6}
    with pytest.raises(ConfigError, match="7 numbers a capsule"):
        collision_from_params(SIA, bad)
    bad["robot"]["collision"]["a"] = {"body": 1, "capsules": [0.0] * 7}
    bad["robot"]["collision"]["disabled_pairs"] = ["a", "ghost"]
    with pytest.raises(ConfigError, match="unknown element 'ghost'"):
        collision_from_params(SIA, bad)


# ------------------------------------------------------------------------------ meshes by name

from pso_ik_ros.core.collision_sources import (MeshNotFound, load_collision_model,  # noqa: E402
                                               resolve_mesh)


def _stl_points(data):
    """The vertices (3 T, 3) of a binary STL, read here with struct (not with read_stl)."""
    (count,) = struct.unpack_from("<I", data, 80)
    return np.array([struct.unpack_from("<9f", data, 84 + 50 * k + 12)
                     for k in range(count)]).reshape(-1, 3)


def _segment_distance(points, a, b):
    """Each point's distance (P,) [m] from the segment a -> b, by numpy."""
    ab = b - a
    t = np.clip((points - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


def _package(tmp_path, name, files):
    """A package's share directory holding ``files`` {relative path: bytes}, and a package
    lookup that knows only it (name -> share directory, KeyError otherwise: as the ament
    index's get_package_share_directory does)."""
    share = tmp_path / "share" / name
    for relative, data in files.items():
        (share / relative).parent.mkdir(parents=True, exist_ok=True)
        (share / relative).write_bytes(data)
    return {name: str(share)}.__getitem__


def test_the_mesh_resolver_reads_package_file_and_absolute_names_and_says_why_it_cannot(
        tmp_path):
    data = _binary_stl(_rod())
    find = _package(tmp_path, "gripper", {"meshes/finger.stl": data})
    path = tmp_path / "share" / "gripper" / "meshes" / "finger.stl"
    assert resolve_mesh("package://gripper/meshes/finger.stl", find) == data
    assert resolve_mesh(f"file://{path}") == data and resolve_mesh(str(path)) == data
    for filename, lookup, why in [
            ("package://gripper/meshes/finger.stl", None, "no package lookup .* 'gripper'"),
            ("package://missing/finger.stl", find, "lookup failed for 'missing'"),
            ("package://gripper/meshes/thumb.stl", find, "thumb.stl: No such file"),
            ("meshes/finger.stl", find, "not a package://, file:// or absolute path"),
            (f"file://{tmp_path}/nothing.stl", find, "nothing.stl: No such file")]:
        with pytest.raises(MeshNotFound, match=why):
            resolve_mesh(filename, lookup)


def test_a_package_mesh_of_a_robot_file_becomes_the_capsule_that_holds_its_points(tmp_path):
    """A URDF params file whose base link's <collision> is a package:// STL in millimetres, of
    a package this test makes findable: load_collision_model with that lookup gives a capsule
    that holds every point of the STL (as this test reads and places them) and is as thin as
    the rod they are; a mesh of a package the lookup does not know is named, with why."""
    import yaml
    data = _binary_stl(_rod(length=300.0, radius=30.0))                      # millimetres
    find = _package(tmp_path, "pso_ik_test_meshes", {"meshes/rod.stl": data})
    urdf = urdf_from_robot(SIA).replace(f'<link name="{SIA.base_frame}" />', f'''<link
    name="{SIA.base_frame}"><collision><origin xyz="0.5 0 0.2" rpy="0 0 1.5707963267948966"/>
    <geometry><mesh filename="package://pso_ik_test_meshes/meshes/rod.stl"
    scale="0.001 0.001 0.001"/></geometry></collision></link>''').replace(
        '<link name="sia20d_link_3">', '''<link name="sia20d_link_3"><collision><geometry>
    <mesh filename="package://pso_ik_unknown/meshes/link3.stl"/></geometry></collision>''')
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": {
        "robot_description": urdf, "base_link": SIA.base_frame, "tip_link": SIA.tool_frame}}}))
    robot = robot_from_urdf(urdf, SIA.base_frame, SIA.tool_frame)
    model, warnings = load_collision_model(robot, path, find_package=find)
    assert len(warnings) == 1 and "'package://pso_ik_unknown/meshes/link3.stl' cannot be " \
        "resolved" in warnings[0] and "lookup failed for 'pso_ik_unknown'" in warnings[0]
    [element] = model.elements
    assert (element.name, element.body) == (SIA.base_frame, 0)
    [(name, capsule)] = model.world_capsules(SIA.mid)
    quarter_turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # rpy 0 0 pi/2
    points = 0.001 * _stl_points(data) @ quarter_turn.T + (0.5, 0.0, 0.2)
    assert np.all(_segment_distance(points, capsule.a, capsule.b) <= capsule.radius + 1e-9)
    assert capsule.radius == pytest.approx(0.030, rel=1e-3)                   # the rod's
    rod_axis = quarter_turn @ (0.0, -np.sin(0.7), np.cos(0.7))               # _rod's tilt
    axis = capsule.b - capsule.a
    assert np.linalg.norm(axis) <= 0.3 + 1e-9                          # no longer than the rod
    assert abs(abs(axis @ rod_axis) / np.linalg.norm(axis) - 1.0) < 1e-6
    # without a package lookup, neither mesh is found: no geometry, and the warning says why
    none, warnings = load_collision_model(robot, path)
    assert none is None and len(warnings) == 2 and "no package lookup" in warnings[0]
